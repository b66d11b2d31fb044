"""blimp-rl's MAVLink side against pymavlink, the reference implementation,
as the real other end: a client of `blimp sim-server --protocol mavlink`,
and a scripted flight controller for `blimp fly --link mavlink+udp://`.
Every link is signed with a `blimp keygen` key (MAVLink 2 signing) and
talks only to 127.0.0.1; every wait is bounded."""

import json
import math
import os
import signal
import subprocess
import time

import pytest

from conftest import free_port

# pymavlink speaks MAVLink 1 unless told otherwise before it is imported;
# signing needs MAVLink 2.
os.environ["MAVLINK20"] = "1"
if os.environ.get("BLIMP_REQUIRE_PYMAVLINK"):
    from pymavlink import mavutil  # CI installs it: a missing one fails there instead of skipping
else:
    mavutil = pytest.importorskip(
        "pymavlink.mavutil", reason="pymavlink is not installed here (pip install pymavlink); CI installs it"
    )

mavlink = mavutil.mavlink
QUICK = "[dp]\nd_step_m = 0.2\nv_step_mps = 0.05\naction_count = 17\n"
SPEED = 5.0
# What docs/mavlink.md states: ArduPilot's default RC calibration, 400 us
# from trim to full stick; fly's commands are within [-0.8, 0.8].
TRIM_US, HALF_RANGE_US = 1500, 400
PWM_LOWEST, PWM_HIGHEST = TRIM_US - 0.8 * HALF_RANGE_US, TRIM_US + 0.8 * HALF_RANGE_US
# fly releases the override once the vehicle's HEARTBEAT is 3 flight
# seconds old (docs/mavlink.md); at SPEED that is 0.6 s of wall time.
VEHICLE_TIMEOUT_S = 3.0


@pytest.fixture
def key(link_key):
    return link_key, bytes.fromhex(link_key.read_text().strip())


def connect(device, secret, system, component):
    conn = mavutil.mavlink_connection(
        device, source_system=system, source_component=component, dialect="ardupilotmega"
    )
    if secret is not None:
        conn.setup_signing(secret, sign_outgoing=True)
    return conn


def drain(conn, seconds, on_message):
    """Read for `seconds` of wall time, handing each message on; stops early
    if `on_message` returns True."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        message = conn.recv_match(blocking=True, timeout=0.05)
        if message is not None and message.get_type() != "BAD_DATA" and on_message(message):
            return True
    return False


def override(conn, pwm):
    conn.mav.rc_channels_override_send(1, 1, 65535, 65535, pwm, 65535, 65535, 65535, 65535, 65535)


def test_the_served_vehicle_streams_at_its_rates_and_obeys_only_the_signed_override(tmp_path, key, blimp_binary):
    key_path, secret = key
    port = free_port()
    server = subprocess.Popen(
        [
            str(blimp_binary), "sim-server", "--protocol", "mavlink", "--listen", f"127.0.0.1:{port}",
            "--speed", str(SPEED), "--seconds", "200", "--truth", str(tmp_path / "truth.csv"),
            "--key-file", str(key_path), "--json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(0.3)
        conn = connect(f"udpout:127.0.0.1:{port}", secret, 255, 190)
        conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        seen = {"HEARTBEAT": [], "DISTANCE_SENSOR": []}

        def collect(m):
            if m.get_type() in seen:
                seen[m.get_type()].append(m)
            if m.get_type() == "DISTANCE_SENSOR":
                seen.setdefault("last_ms", m.time_boot_ms)
                seen["last_ms"] = m.time_boot_ms
                seen.setdefault("first_ms", m.time_boot_ms)

        drain(conn, 4.0, collect)
        span_s = (seen["last_ms"] - seen["first_ms"]) / 1000.0
        assert span_s > 10.0
        distance_hz = (len(seen["DISTANCE_SENSOR"]) - 1) / span_s
        heartbeat_hz = len(seen["HEARTBEAT"]) / span_s
        assert 9.0 <= distance_hz <= 11.0, distance_hz
        assert 0.8 <= heartbeat_hz <= 1.3, heartbeat_hz
        beat = seen["HEARTBEAT"][-1]
        assert beat.get_srcSystem() == 1 and beat.type == mavlink.MAV_TYPE_AIRSHIP
        assert beat.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and beat.custom_mode == 1
        assert beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        sensor = seen["DISTANCE_SENSOR"][-1]
        assert sensor.orientation == mavlink.MAV_SENSOR_ROTATION_PITCH_270
        start_cm = sensor.current_distance

        # An unsigned stranger's full-up override is dropped: the vehicle
        # stays in its failsafe (no override yet), RC_CHANNELS shows 0.
        stranger = connect(f"udpout:127.0.0.1:{port}", None, 255, 190)
        for _ in range(40):
            override(stranger, 1900)
            time.sleep(0.02)
        channels = []
        drain(conn, 1.0, lambda m: m.get_type() == "RC_CHANNELS" and channels.append(m.chan3_raw))
        assert channels and all(c == 0 for c in channels), channels

        # The signed override, full up (0.8): applied, and the blimp climbs.
        applied = []
        heights = []

        def watch(m):
            if m.get_type() == "RC_CHANNELS":
                applied.append(m.chan3_raw)
            if m.get_type() == "DISTANCE_SENSOR":
                heights.append(m.current_distance)

        end = time.monotonic() + 2.5
        while time.monotonic() < end:
            override(conn, int(PWM_HIGHEST))
            drain(conn, 0.05, watch)
        assert int(PWM_HIGHEST) in applied, applied
        assert heights[-1] > start_cm + 20, (start_cm, heights[-10:])

        # Overrides stop: after its failsafe timeout the vehicle says so.
        states = []
        drain(conn, 2.0, lambda m: m.get_type() == "HEARTBEAT" and states.append(m.system_status))
        assert states and states[-1] == mavlink.MAV_STATE_CRITICAL, states
    finally:
        server.send_signal(signal.SIGTERM)
        out, _ = server.communicate(timeout=20)
    report = json.loads(out)
    assert report["mavlink"]["unsigned"] >= 40


class ScriptedVehicle:
    """A flight controller played by pymavlink: ArduPilot Blimp in MANUAL,
    armed, its range finder reading a scripted height h(t) = 1.5 + 0.5
    sin(0.2 t) m, and the overrides it gets recorded."""

    def __init__(self, port, secret):
        self.conn = connect(f"udpin:127.0.0.1:{port}", secret, 1, 1)
        self.started = time.monotonic()
        self.last_heartbeat = -math.inf
        self.heartbeating = True
        self.overrides = []  # (wall time, chan3, the other channels)
        self.others = []  # every message from fly, by type
        self.texts = []
        self.values = set()

    def sim_s(self):
        return (time.monotonic() - self.started) * SPEED

    def run(self, seconds, until=None):
        """Stream for `seconds` of wall time (or until `until()` is true)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            t = self.sim_s()
            if self.heartbeating and t - self.last_heartbeat >= 1.0:
                self.conn.mav.heartbeat_send(
                    mavlink.MAV_TYPE_AIRSHIP, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                    mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    1, mavlink.MAV_STATE_ACTIVE,
                )
                self.last_heartbeat = t
            height_cm = round(100 * (1.5 + 0.5 * math.sin(0.2 * t)))
            self.conn.mav.distance_sensor_send(
                int(t * 1000), 3, 600, height_cm, mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, 0,
                mavlink.MAV_SENSOR_ROTATION_PITCH_270, 1,
            )
            tick_end = time.monotonic() + 0.1 / SPEED
            while time.monotonic() < tick_end:
                m = self.conn.recv_match(blocking=True, timeout=max(0.001, tick_end - time.monotonic()))
                if m is not None:
                    self.note(m)
            if until is not None and until():
                return True
        return False

    def note(self, m):
        kind = m.get_type()
        self.others.append(kind)
        if kind == "RC_CHANNELS_OVERRIDE":
            rest = [getattr(m, f"chan{i}_raw") for i in (1, 2, 4, 5, 6, 7, 8)]
            self.overrides.append((time.monotonic(), m.chan3_raw, rest))
        elif kind == "STATUSTEXT":
            self.texts.append(m.text)
        elif kind == "NAMED_VALUE_FLOAT":
            self.values.add(m.name)
        elif kind == "HEARTBEAT":
            assert m.get_srcSystem() == 255 and m.get_srcComponent() == 191
            assert m.type == mavlink.MAV_TYPE_ONBOARD_CONTROLLER

    def drain(self, seconds, until):
        """Read what is already on its way, sending nothing (the other end
        may be gone), for up to `seconds` of wall time or until `until()`."""
        end = time.monotonic() + seconds
        while not until() and time.monotonic() < end:
            m = self.conn.recv_match(blocking=True, timeout=max(0.001, end - time.monotonic()))
            if m is not None:
                self.note(m)
        return until()

    def released_since(self, wall):
        return any(t >= wall and c == 0 for t, c, _ in self.overrides)

    def assert_commands_in_range(self):
        assert self.overrides
        for _, chan3, rest in self.overrides:
            assert chan3 == 0 or PWM_LOWEST <= chan3 <= PWM_HIGHEST, chan3
            assert all(c == 65535 for c in rest), rest


def start_fly(tmp_path, blimp_binary, port, key_path, name):
    config = tmp_path / "quick.toml"
    config.write_text(QUICK)
    return subprocess.Popen(
        [
            str(blimp_binary), "fly", "--link", f"mavlink+udp://127.0.0.1:{port}", "--speed", str(SPEED),
            "--seconds", "600", "--quiet", "--config", str(config), "--cache", str(tmp_path / "cache"),
            "--out", str(tmp_path / name), "--key-file", str(key_path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def flying(tmp_path, blimp_binary, key, name):
    """A scripted vehicle, and fly started against it and overriding."""
    key_path, secret = key
    port = free_port()
    vehicle = ScriptedVehicle(port, secret)
    fly = start_fly(tmp_path, blimp_binary, port, key_path, name)
    if not vehicle.run(10.0, until=lambda: len(vehicle.overrides) > 100):
        fly.kill()
        pytest.fail(f"fly sent no overrides: {fly.communicate(timeout=10)[1].decode()}")
    return vehicle, fly


def test_fly_commands_in_range_and_releases_the_override_when_it_stops(tmp_path, key, blimp_binary):
    vehicle, fly = flying(tmp_path, blimp_binary, key, "signal")
    try:
        # Frames fly must count and drop: noise, and readings (absurd ones)
        # from another system id.
        vehicle.conn.write(b"\xfd\x05\x00not a frame at all\xfe\x02")
        vehicle.conn.mav.srcSystem = 7
        for _ in range(5):
            vehicle.conn.mav.distance_sensor_send(
                int(vehicle.sim_s() * 1000), 3, 600, 599, mavlink.MAV_DISTANCE_SENSOR_ULTRASOUND, 0,
                mavlink.MAV_SENSOR_ROTATION_PITCH_270, 1,
            )
        vehicle.conn.mav.srcSystem = 1
        vehicle.run(3.0)
        stopped = time.monotonic()
        fly.send_signal(signal.SIGTERM)
        # Released within one tick of fly stopping (0.1 flight s), allowing
        # 1 s of wall time for a busy machine.
        assert vehicle.run(1.0, until=lambda: vehicle.released_since(stopped)), vehicle.overrides[-3:]
        fly.wait(timeout=30)
    finally:
        if fly.poll() is None:
            fly.kill()
    vehicle.assert_commands_in_range()
    assert any("connected" in t for t in vehicle.texts), vehicle.texts
    # The text follows the released overrides; on a busy machine it can
    # arrive after the tick in which the vehicle saw them.
    said = lambda: any("RC override released" in t for t in vehicle.texts)
    assert vehicle.drain(2.0, until=said), vehicle.texts
    assert {"epsilon", "samples", "d", "action"} <= vehicle.values, vehicle.values
    summary = json.loads((tmp_path / "signal" / "summary.json").read_text())
    frames = summary["link_health"]["mavlink"]
    assert frames["other_systems"] >= 5 and frames["malformed"] + frames["junk_bytes"] > 0, frames
    # No reading of the other system reached the filter (599 cm never flew).
    readings = (tmp_path / "signal" / "readings.csv").read_text()
    assert ",5.99," not in readings
    # The telemetry log holds every frame both ways, as pymavlink reads a tlog.
    tlog = summary["link_health"]["tlog"]
    log = mavutil.mavlink_connection(str(tmp_path / "signal" / "flight.tlog"))
    logged = {"sent": 0, "received": 0}
    kinds = set()
    while (m := log.recv_match()) is not None:
        if m.get_type() == "BAD_DATA":
            continue
        kinds.add(m.get_type())
        ours = (m.get_srcSystem(), m.get_srcComponent()) == (255, 191)
        logged["sent" if ours else "received"] += 1
        assert m._timestamp > 1.7e9, m._timestamp
    assert logged == {"sent": tlog["frames_sent"], "received": tlog["frames_received"]}, (logged, tlog)
    assert tlog["frames_sent"] == summary["link_health"]["sent"]
    assert tlog["frames_received"] == frames["accepted"]
    assert {"RC_CHANNELS_OVERRIDE", "HEARTBEAT", "DISTANCE_SENSOR", "STATUSTEXT"} <= kinds, kinds


def test_fly_releases_the_override_when_the_vehicle_stops_heartbeating(tmp_path, key, blimp_binary):
    vehicle, fly = flying(tmp_path, blimp_binary, key, "silent")
    try:
        vehicle.heartbeating = False
        silent = time.monotonic()
        # The stated time: VEHICLE_TIMEOUT_S of flight time after the last
        # heartbeat (at most 1 s before `silent`), plus a tick, plus 1 s of
        # wall time for a busy machine.
        bound = (VEHICLE_TIMEOUT_S + 0.1) / SPEED + 1.0
        assert vehicle.run(bound, until=lambda: vehicle.released_since(silent)), vehicle.overrides[-3:]
        released = max(t for t, c, _ in vehicle.overrides if c == 0)
        # And no override after the release while the vehicle stays silent.
        vehicle.run(1.0)
        assert all(c == 0 for t, c, _ in vehicle.overrides if t > released), vehicle.overrides[-5:]
        assert any("no HEARTBEAT" in t for t in vehicle.texts), vehicle.texts
    finally:
        fly.send_signal(signal.SIGTERM)
        try:
            fly.wait(timeout=30)
        except subprocess.TimeoutExpired:
            fly.kill()
    vehicle.assert_commands_in_range()
