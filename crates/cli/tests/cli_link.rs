//! `blimp sim-server` and `blimp fly` end to end over real UDP sockets on
//! 127.0.0.1, at 20x real time: a whole learning flight, a server killed
//! mid-flight and a resume against its restart, a lossy link, and a damaged
//! checkpoint.

mod common;

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use common::{
    blimp, fly_over, free_port, fresh_dir, sim_server, truth, write_key, Commanded, TruthRow,
};

const SPEED: &str = "20";

/// The link key both ends of every flight here share.
fn key() -> &'static str {
    static KEY: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    KEY.get_or_init(|| write_key(&fresh_dir("link-key")))
}

fn server(port: u16, truth: &Path, seconds: &str) -> Child {
    sim_server(port, SPEED, truth, seconds, key(), &[])
}

fn fly(port: u16, out: &Path, cache: &Path, extra: &[&str]) -> std::process::Output {
    fly_over(
        &format!("udp://127.0.0.1:{port}"),
        SPEED,
        out,
        cache,
        key(),
        extra,
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json")
}

/// Send SIGTERM, as a service manager or Ctrl-C would.
fn sigterm(child: &Child) {
    use nix::sys::signal::{kill, Signal};
    use nix::unistd::Pid;
    let pid = i32::try_from(child.id()).expect("a pid fits i32");
    kill(Pid::from_raw(pid), Signal::SIGTERM).expect("SIGTERM sent");
}

/// Stop a server as Ctrl-C would (it then flushes its truth log).
fn terminate(mut child: Child) {
    if child.try_wait().ok().flatten().is_none() {
        sigterm(&child);
    }
    let _ = child.wait();
}

#[test]
fn a_served_blimp_is_flown_and_learns_over_udp() {
    let dir = fresh_dir("link-flight");
    let port = free_port();
    let truth_path = dir.join("truth.csv");
    // 300 s of learning and a 60 s hold, at 20x: 18 s of wall time.
    let srv = server(port, &truth_path, "380");
    let out = dir.join("run");
    let o = fly(
        port,
        &out,
        &dir.join("cache"),
        // A generous link timeout (5 flight seconds = 250 ms of wall time)
        // so a test machine busy with other tests does not fake an outage.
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
    terminate(srv);
    let summary = json(&out.join("summary.json"));
    // An outage is 5 flight seconds (250 ms of wall time at 20x) without a
    // reading; a CI machine busy with the other link tests can stall a
    // process that long once. A broken link loses far more.
    let outages = summary["link_health"]["outages"]
        .as_u64()
        .unwrap_or(u64::MAX);
    let lost_s = summary["link_health"]["seconds_lost"]
        .as_f64()
        .unwrap_or(f64::MAX);
    assert!(outages <= 1 && lost_s < 10.0, "{summary}");
    assert!(summary["samples"].as_u64().unwrap_or(0) > 200, "{summary}");
    assert!(summary["link_health"]["readings"].as_u64().unwrap_or(0) > 3000);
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
    // Every reading the link delivered is in readings.csv, in whole rows.
    let mut readings = csv::Reader::from_path(out.join("readings.csv")).expect("readings.csv");
    assert_eq!(
        readings
            .headers()
            .expect("header")
            .iter()
            .collect::<Vec<_>>(),
        ["vehicle_t_s", "flight_t_s", "range_m", "echo", "outcome"]
    );
    let rows: Vec<csv::StringRecord> = readings
        .records()
        .map(|r| r.expect("a whole row"))
        .collect();
    assert_eq!(
        rows.len() as u64,
        summary["link_health"]["readings"].as_u64().unwrap_or(0),
        "one row per reading the link delivered"
    );
    assert!(rows.iter().any(|r| &r[4] == "accepted"));
    // The server's own record. Over a live link the flight is not
    // reproducible (background fits finish at wall-clock times, late ticks
    // move readings), so the learner's quality is measured by
    // `blimp learn --seeds` on the simulator, not here: one run in four on
    // the landed main had a floor contact or a hold RMS above 0.35 m. What
    // the link must deliver is checked: the gondola applied the controller's
    // commands (not its failsafe) almost all the time, and the blimp it flew
    // holds off floor and ceiling: sitting on the floor is an RMS of 2 m,
    // at the ceiling 2.25 m. The bound is the learner's own worst case, not
    // its typical hold (0.1-0.2 m here): its worst seeds on the simulator
    // hold at 4-5x PD^2-T_2, about 1 m (`blimp learn --seeds 20`, issue
    // 12), and a CI run once drew such a policy (0.86 m).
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
    let collisions = rows.last().map_or(0, |r| r.collisions);
    eprintln!("link flight: hold RMS {rms:.3} m (true), {collisions} contacts");
    assert!(
        rms < 1.25,
        "hold RMS {rms} m (true, from the server), {collisions} contacts"
    );
}

#[test]
fn a_killed_server_means_failsafe_and_a_checkpoint_and_resume_continues() {
    let dir = fresh_dir("link-kill");
    let port = free_port();
    let mut srv = server(port, &dir.join("truth-1.csv"), "1000");
    let out = dir.join("run");
    let cache = dir.join("cache");
    let flight = {
        let (out, cache) = (out.clone(), cache.clone());
        std::thread::spawn(move || {
            fly(
                port,
                &out,
                &cache,
                &["--seconds", "120", "--checkpoint-every", "10"],
            )
        })
    };
    // Kill it about 60 s (flight time) in: no goodbye, as a crash.
    std::thread::sleep(Duration::from_millis(3300));
    srv.kill().expect("kill");
    let _ = srv.wait();
    // Killed mid-flight, its truth log still ends in a whole line (the
    // landed server left a torn one); `truth` parses every row.
    let rows = truth(&dir.join("truth-1.csv"));
    assert!(rows.len() > 300, "{} rows before the kill", rows.len());
    let o = flight.join().expect("fly thread");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = json(&out.join("summary.json"));
    assert!(
        summary["link_health"]["outages"].as_u64() >= Some(1),
        "{summary}"
    );
    assert!(
        summary["link_health"]["seconds_lost"].as_f64() > Some(20.0),
        "{summary}"
    );
    let events = summary["events"].to_string();
    assert!(events.contains("link lost"), "{events}");
    let checkpoint = json(&out.join("checkpoint.json"));
    // One target per sample (each has 3 or 4 inputs).
    let saved = checkpoint["model"]["gp"]["targets"]
        .as_array()
        .map_or(0, |a| a.len());
    assert!(saved > 20, "samples learned before the kill: {saved}");

    // A restarted server, and fly --resume: the same samples to start with,
    // written to a new folder (the first flight's files stay as they were)
    // whose summary names the one it resumed from.
    let first_trace = std::fs::read(out.join("trace.csv")).expect("first trace");
    let mut srv = server(port, &dir.join("truth-2.csv"), "1000");
    let again = dir.join("resumed");
    let o = fly(
        port,
        &again,
        &cache,
        &["--resume", out.to_str().expect("utf-8"), "--seconds", "30"],
    );
    let _ = srv.kill();
    let _ = srv.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(out.join("trace.csv")).expect("first trace"),
        first_trace,
        "the resumed flight leaves the first one's files alone"
    );
    let resumed = json(&again.join("summary.json"));
    assert_eq!(
        resumed["resumed_from"]["dir"].as_str(),
        out.to_str(),
        "{resumed}"
    );
    assert_eq!(
        resumed["resumed_from"]["samples"].as_u64(),
        Some(saved as u64)
    );
    assert!(resumed["samples"].as_u64() >= Some(saved as u64));
    assert!(
        resumed["learning_seconds_total"].as_f64() > checkpoint["learning_s"].as_f64(),
        "{resumed}"
    );
}

/// Forwards datagrams between a client and a server, dropping, duplicating,
/// reordering and delaying some (deterministically: every n-th).
fn lossy_relay(server: SocketAddr, stop: Arc<AtomicBool>) -> SocketAddr {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("relay");
    let addr = socket.local_addr().expect("addr");
    socket
        .set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    std::thread::spawn(move || {
        let mut client: Option<SocketAddr> = None;
        let mut held: Option<(Vec<u8>, SocketAddr)> = None;
        let mut buf = [0u8; 2048];
        let mut count = 0u64;
        while !stop.load(Ordering::Relaxed) {
            let Ok((n, from)) = socket.recv_from(&mut buf) else {
                continue;
            };
            let to = if from == server {
                match client {
                    Some(c) => c,
                    None => continue,
                }
            } else {
                client = Some(from);
                server
            };
            count += 1;
            let data = buf[..n].to_vec();
            match count % 10 {
                3 => {} // lost
                5 => {
                    let _ = socket.send_to(&data, to); // duplicated
                    let _ = socket.send_to(&data, to);
                }
                7 => held = Some((data, to)), // sent after the next one
                9 => {
                    std::thread::sleep(Duration::from_millis(3)); // delayed
                    let _ = socket.send_to(&data, to);
                }
                _ => {
                    let _ = socket.send_to(&data, to);
                    if let Some((d, t)) = held.take() {
                        let _ = socket.send_to(&d, t);
                    }
                }
            }
        }
    });
    addr
}

#[test]
fn a_lossy_link_is_counted_not_fatal() {
    let dir = fresh_dir("link-lossy");
    let port = free_port();
    let mut srv = server(port, &dir.join("truth.csv"), "1000");
    let stop = Arc::new(AtomicBool::new(false));
    let relay = lossy_relay(([127, 0, 0, 1], port).into(), Arc::clone(&stop));
    let out = dir.join("run");
    let o = fly(
        relay.port(),
        &out,
        &dir.join("cache"),
        &["--seconds", "60", "--link-timeout", "5"],
    );
    stop.store(true, Ordering::Relaxed);
    let _ = srv.kill();
    let _ = srv.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = json(&out.join("summary.json"));
    let counters = &summary["link_health"]["counters"];
    for key in ["lost", "duplicates", "out_of_order"] {
        assert!(counters[key].as_u64() > Some(0), "{key}: {counters}");
    }
    assert!(
        summary["samples"].as_u64() > Some(20),
        "it still learned: {summary}"
    );
}

#[test]
fn a_damaged_checkpoint_is_refused_and_left_alone() {
    let dir = fresh_dir("link-damaged");
    let path = dir.join("checkpoint.json");
    for (content, says) in [
        ("{\"format\": \"blimp-rl fly ch", "damaged"),
        (
            "{\"format\": \"blimp-rl fly checkpoint\", \"version\": 99}",
            "version 99",
        ),
        (
            "{\"format\": \"blimp-rl fly checkpoint\", \"version\": 1}",
            "incomplete",
        ),
    ] {
        std::fs::write(&path, content).expect("write");
        let o = blimp(&[
            "fly",
            "--link",
            "udp://127.0.0.1:9",
            "--resume",
            dir.to_str().expect("utf-8"),
        ]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{err}");
        assert_eq!(
            std::fs::read_to_string(&path).expect("read"),
            content,
            "untouched"
        );
    }
    let o = blimp(&["fly", "--link", "tcp://somewhere:1"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("tcp://somewhere:1"));
}

#[test]
fn sigterm_stops_a_flight_cleanly() {
    let dir = fresh_dir("link-sigterm");
    let port = free_port();
    let srv = server(port, &dir.join("truth.csv"), "2000");
    let out = dir.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_blimp"))
        .args([
            "fly",
            "--link",
            &format!("udp://127.0.0.1:{port}"),
            "--speed",
            SPEED,
            "--seconds",
            "600",
            "--quiet",
            "--cache",
            dir.join("cache").to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
            "--key-file",
            key(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("fly starts");
    std::thread::sleep(Duration::from_millis(2500));
    sigterm(&child);
    let status = child.wait().expect("fly ends");
    std::thread::sleep(Duration::from_millis(100));
    terminate(srv);
    assert_eq!(
        status.code(),
        Some(143),
        "a clean stop, reported as 128 + SIGTERM"
    );
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["stopped_by_signal"], true, "{summary}");
    let flown = summary["seconds_flown"].as_f64().unwrap_or(0.0);
    assert!(flown > 10.0 && flown < 600.0, "stopped early: {flown} s");
    assert!(out.join("checkpoint.json").exists());
    assert!(out.join("model.json").exists());
    // The last command the gondola applied before its own failsafe timer ran
    // out was the controller's parting failsafe command: motors off.
    let rows = truth(&dir.join("truth.csv"));
    let last = rows
        .iter()
        .rposition(|r| !r.failsafe)
        .expect("commanded rows");
    assert_eq!(rows[last].command, 0.0);
}

#[test]
fn no_gondola_is_a_clear_error() {
    let dir = fresh_dir("link-nobody");
    // Nothing listens on this port: the handshake gives up after 5 s.
    let o = fly(
        free_port(),
        &dir.join("run"),
        &dir.join("cache"),
        &["--seconds", "5"],
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no hello from the gondola"), "{err}");
    assert!(
        !dir.join("run").join("checkpoint.json").exists(),
        "nothing learned, nothing saved"
    );
}

/// Sim-to-real: a policy learned by `blimp learn` (on the simulator) is the
/// start of a flight over the link, which learns on from its samples.
#[test]
fn a_flight_resumes_from_a_model_learned_on_the_simulator() {
    let dir = fresh_dir("link-from-learn");
    let cache = dir.join("cache");
    let learned = learned_on_the_simulator(&dir, &cache, "60");
    let model = json(&learned.join("model.json"));
    let samples = model["gp"]["targets"].as_array().map_or(0, |a| a.len());
    assert!(samples > 10, "{samples}");

    let port = free_port();
    let mut srv = server(port, &dir.join("truth.csv"), "1000");
    let out = dir.join("fly");
    let o = fly(
        port,
        &out,
        &cache,
        &[
            "--resume",
            learned.to_str().expect("utf-8"),
            "--seconds",
            "30",
        ],
    );
    let _ = srv.kill();
    let _ = srv.wait();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = json(&out.join("summary.json"));
    assert_eq!(
        summary["resumed_from"]["samples"].as_u64(),
        Some(samples as u64),
        "{summary}"
    );
    assert_eq!(
        summary["resumed_from"]["learning_s"].as_f64(),
        Some(60.0),
        "{summary}"
    );
    assert!(
        summary["samples"].as_u64() >= Some(samples as u64),
        "{summary}"
    );
}

/// A fixed controller flies the gondola: PD^2-T_2, and a model learned on
/// the simulator, flown without learning. The server's record shows the
/// blimp held near the target under the controller's commands.
#[test]
fn fixed_controllers_fly_the_gondola() {
    let dir = fresh_dir("link-fixed");
    let cache = dir.join("cache");
    let learned = learned_on_the_simulator(&dir, &cache, "120");
    let model = format!("model:{}", learned.join("model.json").display());
    for (name, controller, bound_m) in [("pd2t2", "pd2t2", 0.15), ("model", model.as_str(), 0.6)] {
        let port = free_port();
        let truth_path = dir.join(format!("truth-{name}.csv"));
        let srv = server(port, &truth_path, "1000");
        let out = dir.join(name);
        let o = fly(
            port,
            &out,
            &cache,
            &["--controller", controller, "--seconds", "90"],
        );
        terminate(srv);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let summary = json(&out.join("summary.json"));
        assert_eq!(summary["controller"], controller, "{summary}");
        // A fixed controller's flight is plotted too (height, command beneath).
        for file in ["readings.csv", "altitude.png", "altitude.svg"] {
            assert!(out.join(file).exists(), "{name}: {file} missing");
        }
        let rows = truth(&truth_path);
        let late: Vec<&TruthRow> = rows
            .iter()
            .filter(|r| r.t_s > 60.0 && !r.failsafe)
            .collect();
        assert!(
            late.len() > 100,
            "{name}: commanded rows after 60 s: {}",
            late.len()
        );
        let rms = (late.iter().map(|r| (r.height_m - 2.0).powi(2)).sum::<f64>()
            / late.len() as f64)
            .sqrt();
        assert!(rms < bound_m, "{name}: true RMS after 60 s {rms} m");
    }
    // --resume continues learning: not with a fixed controller.
    let o = fly(
        free_port(),
        &dir.join("bad"),
        &cache,
        &[
            "--controller",
            "pd2t2",
            "--resume",
            learned.to_str().expect("utf-8"),
        ],
    );
    assert_eq!(o.status.code(), Some(64));
}

/// `blimp learn` for `seconds` on the simulator into `dir/learned` (quick
/// DP grid): a model to fly or go on learning from over the link.
fn learned_on_the_simulator(dir: &Path, cache: &Path, seconds: &str) -> std::path::PathBuf {
    common::write_quick_config(dir);
    let learned = dir.join("learned");
    let o = blimp(&[
        "learn",
        "--seconds",
        seconds,
        "--hold-seconds",
        "10",
        "--quiet",
        "--out",
        learned.to_str().expect("utf-8"),
        "--cache",
        cache.to_str().expect("utf-8"),
        "--config",
        dir.join("quick.toml").to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    learned
}

/// Stop a server as Ctrl-C would and return what it printed.
fn terminate_with_output(mut child: Child) -> String {
    if child.try_wait().ok().flatten().is_none() {
        sigterm(&child);
    }
    let output = child.wait_with_output().expect("the server ends");
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The count before `what` in the server's summary line ("12 unauthenticated").
fn count_before(summary: &str, what: &str) -> u64 {
    let at = summary
        .find(what)
        .unwrap_or_else(|| panic!("no `{what}` in {summary}"));
    summary[..at]
        .split_whitespace()
        .last()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count before `{what}` in {summary}"))
}

/// A stranger on the network: from a socket of its own, `lines` to the
/// gondola every 20 ms of wall time until `stop`; returns how many it sent.
fn stranger(
    gondola: SocketAddr,
    lines: Vec<Vec<u8>>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let socket = UdpSocket::bind("127.0.0.1:0").expect("stranger socket");
        let mut sent = 0u64;
        // Once the controller has a session (1 s of wall time, 20 s of flight).
        std::thread::sleep(Duration::from_millis(1000));
        while !stop.load(Ordering::Relaxed) {
            for line in &lines {
                if socket.send_to(line, gondola).is_ok() {
                    sent += 1;
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        sent
    })
}

/// Fly PD^2-T_2 for 90 s while `lines` come from a stranger; check that the
/// controller kept control: no outage, the gondola never in failsafe or on
/// the floor once flying, the stranger's command never applied, and every
/// stranger's line counted as unauthenticated by the gondola.
fn keeps_control_against(name: &str, lines: Vec<Vec<u8>>, forbidden_command: Option<f64>) {
    let dir = fresh_dir(name);
    let port = free_port();
    let truth_path = dir.join("truth.csv");
    // Both ends wait 5 flight seconds (250 ms of wall time at 20x) before
    // calling the link down: a test machine busy with other tests can stall
    // a process for tens of milliseconds, which is not the stranger's doing
    // (a CI run lost the readings for 1 flight second here, 50 ms of wall
    // time, from a stall alone). The attacks these
    // flights guard against lock the controller out or steer the blimp for
    // the rest of the flight, far beyond 5 s.
    let srv = sim_server(
        port,
        SPEED,
        &truth_path,
        "1000",
        key(),
        &["--failsafe-timeout", "5"],
    );
    let stop = Arc::new(AtomicBool::new(false));
    let attacker = stranger(([127, 0, 0, 1], port).into(), lines, Arc::clone(&stop));
    let out = dir.join("run");
    let o = fly(
        port,
        &out,
        &dir.join("cache"),
        &[
            "--controller",
            "pd2t2",
            "--seconds",
            "90",
            "--link-timeout",
            "5",
        ],
    );
    stop.store(true, Ordering::Relaxed);
    let sent = attacker.join().expect("the stranger ends");
    let served = terminate_with_output(srv);
    assert!(
        o.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(sent > 100, "{name}: the stranger sent only {sent} lines");
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["link_health"]["outages"], 0, "{name}: {summary}");
    let rows = truth(&truth_path);
    let flying: Vec<&TruthRow> = rows
        .iter()
        .filter(|r| r.t_s > 10.0 && r.t_s < 85.0)
        .collect();
    assert!(flying.len() > 500, "{name}: {} rows", flying.len());
    let failsafe = flying.iter().filter(|r| r.failsafe).count();
    assert_eq!(
        failsafe, 0,
        "{name}: {failsafe} ticks in failsafe while commanded"
    );
    assert_eq!(
        rows.last().map_or(0, |r| r.collisions),
        0,
        "{name}: collisions"
    );
    if let Some(bad) = forbidden_command {
        assert!(
            rows.iter().all(|r| (r.command - bad).abs() > 1e-9),
            "{name}: the stranger's command {bad} was applied"
        );
    }
    let refused = count_before(&served, "unauthenticated");
    assert!(
        refused >= sent,
        "{name}: {refused} unauthenticated of {sent} sent: {served}"
    );
    assert_eq!(count_before(&served, "session(s)"), 1, "{name}: {served}");
}

/// The landed v1 server kept one sequence counter for every sender: one
/// datagram numbered 2^64 - 1 made it drop the controller's lines for the
/// rest of the flight (2,084 of 2,527 ticks in failsafe, 25 floor contacts).
#[test]
fn one_forged_datagram_no_longer_locks_the_controller_out() {
    keeps_control_against(
        "attack-lockout",
        vec![b"$HB,18446744073709551615*27\n".to_vec()],
        None,
    );
}

/// The landed v1 server obeyed whoever said hello last: a stranger's `CH`
/// and then `CM` lines with high numbers steered the blimp (-0.555 applied
/// for 319 ticks) and the real controller never regained control.
#[test]
fn a_stranger_can_no_longer_take_control() {
    use blimp_link::auth::{Direction, LinkKey};
    use blimp_link::protocol::checksum;
    // Four decimals: the controller sends three, so a command of -0.5555 in
    // the truth log can only be the stranger's.
    let mut lines = vec![b"$CH,0,1*0A\n".to_vec()];
    for k in 0..5u64 {
        let body = format!("CM,{},-0.5555", 1_000_000 + k);
        // A valid v1 checksum, and a v2 seal under a guessed key.
        lines.push(format!("${body}*{:02X}\n", checksum(body.as_bytes())).into_bytes());
        let guess = LinkKey::from_bytes([k as u8; 32]).hello_key(Direction::ToGondola);
        let tag: String = guess
            .tag(body.as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        lines.push(format!("${body}#{tag}\n").into_bytes());
    }
    // Valid-checksum garbage.
    lines.push(b"$ZZ,1,2,3*1C\n".to_vec());
    keeps_control_against("attack-hijack", lines, Some(-0.5555));
}

/// A controller with another key is not answered, and says what to check.
#[test]
fn a_controller_with_another_key_is_not_answered() {
    let dir = fresh_dir("link-wrong-key");
    let port = free_port();
    let srv = server(port, &dir.join("truth.csv"), "1000");
    let other = write_key(&dir);
    let link = format!("udp://127.0.0.1:{port}");
    let run = dir.join("run");
    let o = blimp(&[
        "fly",
        "--link",
        &link,
        "--speed",
        SPEED,
        "--seconds",
        "5",
        "--quiet",
        "--out",
        run.to_str().expect("utf-8"),
        "--key-file",
        &other,
    ]);
    let served = terminate_with_output(srv);
    assert_eq!(
        o.status.code(),
        Some(69),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("no hello from the gondola"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(count_before(&served, "unauthenticated") >= 10, "{served}");
    assert_eq!(count_before(&served, "session(s)"), 0, "{served}");
}

/// A full disk at the end of a flight: the landed fly lost everything (no
/// summary, no trace) when one file could not be written. Now each file is
/// tried, the summary names the one that failed, and the exit code is 74.
/// One file cannot be written: a folder stands where `trace.csv` goes (a
/// full disk fails the same way: files are written to a temporary beside
/// them and renamed, and either step can fail; a link to /dev/full would
/// just be replaced by the rename).
#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_loses_only_the_file_that_could_not_be_written() {
    let dir = fresh_dir("link-full");
    let port = free_port();
    let srv = server(port, &dir.join("truth.csv"), "1000");
    let out = dir.join("run");
    std::fs::create_dir_all(&out).expect("out");
    std::fs::create_dir_all(out.join("trace.csv").join("in-the-way")).expect("a folder");
    let o = fly(
        port,
        &out,
        &dir.join("cache"),
        &["--seconds", "30", "--force"],
    );
    terminate(srv);
    assert_eq!(
        o.status.code(),
        Some(74),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("trace.csv"), "{err}");
    for written in [
        "model.json",
        "checkpoint.json",
        "readings.csv",
        "summary.json",
        "policy.csv",
    ] {
        assert!(out.join(written).exists(), "{written} was not written");
    }
    let summary = json(&out.join("summary.json"));
    let missing = summary["outputs_not_written"].as_array().expect("a list");
    assert_eq!(missing.len(), 1, "{summary}");
    assert!(
        missing[0].as_str().unwrap_or("").starts_with("trace.csv"),
        "{summary}"
    );
}
