"""``blimp_rl.fly``: the learner flown over a link from Python, against the
simulator served by ``blimp sim-server`` on loopback (the same library call
``blimp fly`` makes), and settings refused before anything flies."""

import subprocess
import time

import pytest

from conftest import free_port

import blimp_rl

# A coarse DP grid: the policy-error yardstick solves in a second.
QUICK = {"dp": {"d_step_m": 0.2, "v_step_mps": 0.05, "action_count": 17}}
SPEED = 20.0
SECONDS = 30.0


def test_fly_learns_on_the_served_simulator_and_writes_its_files(tmp_path, link_key, blimp_binary):
    key = link_key
    port = free_port()
    server = subprocess.Popen(
        [
            str(blimp_binary), "sim-server", "--listen", f"127.0.0.1:{port}", "--speed", str(SPEED),
            "--seconds", "120", "--truth", str(tmp_path / "truth.csv"), "--key-file", str(key),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        time.sleep(0.3)
        out = tmp_path / "flight"
        summary = blimp_rl.fly(
            f"udp://127.0.0.1:{port}", seconds=SECONDS, speed=SPEED, seed=2, out=out,
            key_file=key, config=QUICK, cache=tmp_path / "cache",
        )
    finally:
        server.kill()
        server.wait(timeout=10)
    assert summary["seconds_flown"] == pytest.approx(SECONDS, abs=0.11)
    assert summary["samples"] > 0
    assert summary["link_health"]["readings"] > 0
    assert summary["policy_error_vs_dp"] >= 0.0
    for name in ["model.json", "trace.csv", "readings.csv", "summary.json", "checkpoint.json"]:
        assert (out / name).is_file(), name


def test_fly_refuses_settings_that_cannot_work(tmp_path):
    with pytest.raises(ValueError, match="--speed must be a number"):
        blimp_rl.fly("udp://127.0.0.1:9", speed=0.0, insecure=True, out=tmp_path / "a")
    with pytest.raises(ValueError, match="--resume continues learning"):
        blimp_rl.fly("udp://127.0.0.1:9", controller="pd2t2", resume=tmp_path, insecure=True)
    # An address that is not one is a bad argument; its message lists every scheme.
    with pytest.raises(ValueError, match=r"mavlink\+udp://"):
        blimp_rl.fly("http://nowhere", insecure=True, out=tmp_path / "b")
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_the_hold_protocol_is_the_native_modules():
    from blimp_rl.hold import HOLD_SECONDS, HOLD_START_M

    assert (HOLD_SECONDS, HOLD_START_M) == (blimp_rl._native.HOLD_SECONDS, blimp_rl._native.HOLD_START_M)
    assert (HOLD_SECONDS, HOLD_START_M) == (180.0, 0.5)
