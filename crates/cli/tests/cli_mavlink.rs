//! `blimp sim-server --protocol mavlink` and `blimp fly --link mavlink+...`
//! end to end over UDP on 127.0.0.1 at 20x real time: a whole learning
//! flight with signing on while strangers send to the vehicle, the override
//! released when fly stops, and the errors a user meets first.

mod common;

use std::net::UdpSocket;
use std::path::Path;
use std::process::Child;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use blimp_link::auth::LinkKey;
use blimp_link::mav::dialect::{MavMessage, RC_CHANNELS_OVERRIDE_DATA};
use blimp_link::mav::FrameWriter;
use common::{blimp, fly_over, free_port, fresh_dir, sim_server, truth, write_key, Commanded};

const SPEED: &str = "20";

fn vehicle(port: u16, truth: &Path, seconds: &str, key: &str, failsafe_timeout: &str) -> Child {
    let extra = [
        "--protocol",
        "mavlink",
        "--failsafe-timeout",
        failsafe_timeout,
        "--json",
    ];
    sim_server(port, SPEED, truth, seconds, key, &extra)
}

/// `blimp fly` over MAVLink to the vehicle on `port`, at SPEED, quietly.
fn fly(port: u16, out: &Path, cache: &Path, key: &str, extra: &[&str]) -> std::process::Output {
    fly_over(
        &format!("mavlink+udp://127.0.0.1:{port}"),
        SPEED,
        out,
        cache,
        key,
        extra,
    )
}

fn json(bytes: &[u8]) -> serde_json::Value {
    serde_json::from_slice(bytes).expect("json")
}

fn override_of(pwm: u16) -> MavMessage {
    MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
        chan1_raw: u16::MAX,
        chan2_raw: u16::MAX,
        chan3_raw: pwm,
        chan4_raw: u16::MAX,
        chan5_raw: u16::MAX,
        chan6_raw: u16::MAX,
        chan7_raw: u16::MAX,
        chan8_raw: u16::MAX,
        target_system: 1,
        target_component: 1,
    })
}

/// Strangers at the vehicle every 20 ms of wall time until `stop`: an
/// unsigned override, one signed with another key, one signed with the
/// right key from another system id (a second ground station), and noise.
/// Returns how many rounds were sent.
fn strangers(port: u16, key: [u8; 32], stop: Arc<AtomicBool>) -> Arc<AtomicU64> {
    let rounds = Arc::new(AtomicU64::new(0));
    let counted = Arc::clone(&rounds);
    std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let mut unsigned = FrameWriter::new(255, 190, None);
        let mut wrong_key = FrameWriter::new(255, 190, Some([0x5a; 32]));
        let mut other_system = FrameWriter::new(42, 190, Some(key));
        while !stop.load(Ordering::Relaxed) {
            for frame in [
                unsigned.encode(&override_of(1100)),
                wrong_key.encode(&override_of(1100)),
                other_system.encode(&override_of(1100)),
                b"\xfd\x09garbage that is not a frame".to_vec(),
            ] {
                let _ = socket.send_to(&frame, ("127.0.0.1", port));
            }
            counted.fetch_add(1, Ordering::Relaxed);
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    rounds
}

#[test]
fn a_mavlink_vehicle_is_flown_and_learns_while_strangers_are_dropped() {
    let dir = fresh_dir("mavlink-flight");
    let key = write_key(&dir);
    let port = free_port();
    let truth_path = dir.join("truth.csv");
    // 300 s of learning and a 60 s hold at 20x (18 s of wall time); the
    // vehicle runs 40 s longer. Its override timeout is 60 s, so only
    // fly's release can put it in failsafe before it stops.
    let server = vehicle(port, &truth_path, "400", &key, "60");
    let stop = Arc::new(AtomicBool::new(false));
    let secret = LinkKey::load(Path::new(&key))
        .expect("the key")
        .mavlink_secret();
    let rounds = strangers(port, secret, Arc::clone(&stop));
    let out = dir.join("run");
    let o = fly(
        port,
        &out,
        &dir.join("cache"),
        &key,
        // As over the text protocol: 5 flight seconds (250 ms of wall
        // time) so a busy test machine does not fake an outage.
        &[
            "--seconds",
            "300",
            "--hold-seconds",
            "60",
            "--link-timeout",
            "5",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let server = server.wait_with_output().expect("the server ends");
    stop.store(true, Ordering::Relaxed);
    let report = json(&server.stdout);
    let summary = json(&std::fs::read(out.join("summary.json")).expect("summary"));
    // What the text protocol's flight must deliver (cli_link.rs), the same bounds.
    let health = &summary["link_health"];
    assert!(
        health["outages"].as_u64().unwrap_or(u64::MAX) <= 1
            && health["seconds_lost"].as_f64().unwrap_or(f64::MAX) < 10.0,
        "{summary}"
    );
    assert!(summary["samples"].as_u64().unwrap_or(0) > 200, "{summary}");
    assert!(health["readings"].as_u64().unwrap_or(0) > 3000, "{summary}");
    assert_eq!(health["vehicle"]["mode"], "MANUAL", "{summary}");
    assert_eq!(health["mavlink"]["unsigned"], 0, "{summary}");
    for file in [
        "model.json",
        "checkpoint.json",
        "trace.csv",
        "readings.csv",
        "policy.png",
        "altitude.png",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    let rows = truth(&truth_path);
    let Commanded {
        end,
        commanded,
        hold_rms_m: rms,
    } = common::commanded(&rows);
    assert!(
        commanded as f64 >= 0.95 * (end + 1) as f64,
        "only {commanded} of {} ticks commanded",
        end + 1
    );
    let t_end = rows[end].t_s;
    // fly's flight clock lags the vehicle's by its start-up and by late
    // ticks on a busy machine: a few seconds of flight time.
    assert!(
        t_end >= 355.0 && rows.last().is_some_and(|r| r.failsafe && r.t_s > t_end),
        "commanded until {t_end} s, then failsafe to the end: the release, since the 60 s timeout would have held the last command past the vehicle's 400 s"
    );
    let collisions = rows[end].collisions;
    eprintln!("mavlink flight: hold RMS {rms:.3} m (true), {collisions} contacts");
    assert!(rms < 1.25, "hold RMS {rms} m (true, from the server)");
    assert_eq!(collisions, 0, "contacts in the server's truth log");
    // The strangers: every kind counted and dropped, none obeyed (the
    // vehicle applied fly's overrides only: one per tick at most).
    let sent = rounds.load(Ordering::Relaxed);
    let frames = &report["mavlink"];
    assert!(sent > 100, "{sent} stranger rounds");
    let at_least = |name: &str| frames[name].as_u64().unwrap_or(0) as f64 >= 0.5 * sent as f64;
    for name in ["unsigned", "bad_signatures", "other_systems", "malformed"] {
        assert!(at_least(name), "{name}: {frames} after {sent} rounds");
    }
    assert!(
        report["commands"].as_u64().unwrap_or(u64::MAX) <= 3601,
        "{report}"
    );
    // A vehicle's report speaks MAVLink: heartbeats, not the text protocol's
    // hellos, sessions and line counters.
    assert!(report["heartbeats"].as_u64() > Some(0), "{report}");
    for text_only in ["hellos", "sessions", "hellos_refused", "counters"] {
        assert!(report.get(text_only).is_none(), "{text_only} in {report}");
    }
}

#[test]
fn no_vehicle_is_a_clear_error_and_a_bad_address_names_itself() {
    let dir = fresh_dir("mavlink-none");
    let key = write_key(&dir);
    let port = free_port();
    let link = format!("mavlink+udp://127.0.0.1:{port}");
    let o = blimp(&[
        "fly",
        "--link",
        &link,
        "--quiet",
        "--key-file",
        &key,
        "--out",
        dir.join("run").to_str().expect("utf-8"),
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("no HEARTBEAT from a flight controller"),
        "{stderr}"
    );
    let o = blimp(&[
        "fly",
        "--link",
        "mavlink+udp://127.0.0.1:1?channel=12",
        "--key-file",
        &key,
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("channel `12` must be an RC channel 1-8"),
        "{stderr}"
    );
}

#[test]
fn a_vehicle_that_dies_and_comes_back_is_an_outage_then_flown_again() {
    let dir = fresh_dir("mavlink-kill");
    let key = write_key(&dir);
    let port = free_port();
    let mut first = vehicle(port, &dir.join("truth-1.csv"), "1000", &key, "2");
    let out = dir.join("run");
    let flight = {
        let (out, cache, key) = (out.clone(), dir.join("cache"), key.clone());
        std::thread::spawn(move || fly(port, &out, &cache, &key, &["--seconds", "140"]))
    };
    // Killed about 40 s (flight time) in, without a word; back about 30 s
    // later: a new vehicle, its boot clock started anew.
    std::thread::sleep(Duration::from_millis(2300));
    first.kill().expect("kill");
    let _ = first.wait();
    std::thread::sleep(Duration::from_millis(1500));
    // It outlives the flight (which ends 140 s in) by a little.
    let second = vehicle(port, &dir.join("truth-2.csv"), "100", &key, "2");
    let o = flight.join().expect("fly thread");
    let _ = second.wait_with_output();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = json(&std::fs::read(out.join("summary.json")).expect("summary"));
    let health = &summary["link_health"];
    assert!(health["outages"].as_u64() >= Some(1), "{summary}");
    assert!(health["seconds_lost"].as_f64() > Some(15.0), "{summary}");
    let events = summary["events"].to_string();
    assert!(events.contains("link lost"), "{events}");
    assert!(events.contains("link back"), "{events}");
    // Learning went on after the vehicle came back.
    let mut trace = csv::Reader::from_path(out.join("trace.csv")).expect("trace");
    let samples: Vec<(f64, f64)> = trace
        .records()
        .map(|r| {
            let r = r.expect("row");
            (r[0].parse().expect("t"), r[6].parse().expect("samples"))
        })
        .collect();
    let at = |t: f64| {
        samples
            .iter()
            .rev()
            .find(|(s, _)| *s <= t)
            .map_or(0.0, |(_, n)| *n)
    };
    assert!(
        at(139.0) > at(80.0),
        "no samples after the vehicle came back"
    );
    // And the second vehicle was commanded by fly (not left in failsafe).
    let rows = truth(&dir.join("truth-2.csv"));
    assert!(
        rows.iter().filter(|r| !r.failsafe).count() > 200,
        "second vehicle hardly commanded"
    );
}
