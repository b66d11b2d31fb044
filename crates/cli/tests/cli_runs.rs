//! Runs that explain themselves: every refusal exits with the README's
//! code and leaves nothing behind; every JSON a run writes says what made
//! it; the folder's config.toml flies the same run again; logs are written
//! as the flight goes (whole lines after `kill -9`); presets, completions
//! and the manual come from the binary alone; the DP cache is shared by
//! every working folder.

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{free_port, fresh_dir, sim_server, write_key, write_quick_config};

/// `blimp ARGS` run in `dir`, with its DP cache in `dir/cache` unless the
/// test says otherwise by `cache_home`.
fn blimp_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_blimp"))
        .current_dir(dir)
        .env("BLIMP_CACHE", dir.join("cache"))
        .args(args)
        .output()
        .expect("the blimp binary runs")
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json")
}

#[test]
fn each_refusal_exits_with_its_code_and_leaves_no_file() {
    let dir = fresh_dir("runs-refusals");
    let cases: [(&[&str], i32, &str); 12] = [
        (&["eval", "--controller", "foo"], 64, "unknown controller"),
        (
            &["eval", "--controller", "constant:5"],
            64,
            "outside [-0.8, 0.8]",
        ),
        (
            &["sim", "--seconds", "1e12", "--out", "t-sim"],
            64,
            "--seconds",
        ),
        (
            &["learn", "--hold-start", "99", "--out", "X"],
            64,
            "--hold-start",
        ),
        (
            &["learn", "--seconds", "-5", "--out", "Y"],
            64,
            "--seconds must be a number in (0,",
        ),
        (
            &["experiment", "fig3", "--runs", "0"],
            64,
            "--runs must be at least 1",
        ),
        (
            &["experiment", "fig3", "--seconds", "1e300", "--out", "E"],
            64,
            "not 1e300",
        ),
        (
            &["experiment", "fig2", "--fig2-refit-every", "0"],
            64,
            "--fig2-refit-every must be at least 1",
        ),
        (
            &["learn", "--config", "preset:papr"],
            64,
            "no preset `papr`",
        ),
        (
            &["fly", "--link", "http://x:1", "--insecure", "--out", "F"],
            64,
            "mavlink+udp://",
        ),
        (
            &[
                "sim-server",
                "--listen",
                "999.0.0.1:9110",
                "--insecure",
                "--seconds",
                "1",
            ],
            64,
            "--listen",
        ),
        (
            &[
                "sim-server",
                "--listen",
                "127.0.0.1:0",
                "--insecure",
                "--failsafe-command",
                "0.9",
            ],
            64,
            "--failsafe-command",
        ),
    ];
    for (args, code, says) in cases {
        let o = blimp_in(&dir, args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?} should say {says:?}: {err}");
        assert!(!err.contains("NaN"), "{args:?}: {err}");
        assert_eq!(names_in(&dir), Vec::<String>::new(), "{args:?} left files");
    }
}

#[test]
fn every_json_of_a_run_says_what_made_it_and_its_config_flies_it_again() {
    let dir = fresh_dir("runs-provenance");
    write_quick_config(&dir);
    let learn = |out: &str, config: &str| {
        let o = blimp_in(
            &dir,
            &[
                "learn",
                "--seconds",
                "40",
                "--hold-seconds",
                "20",
                "--seed",
                "5",
                "--quiet",
                "--config",
                config,
                "--out",
                out,
            ],
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let said = learn("first", "quick.toml");
    assert!(!said.contains("NaN"), "{said}");
    let first = dir.join("first");
    for name in names_in(&first).iter().filter(|n| n.ends_with(".json")) {
        let file = json(&first.join(name));
        for field in ["format", "version", "blimp_version", "commit"] {
            assert!(
                file.get(field).is_some_and(|v| !v.is_null() && v != ""),
                "{name} has no {field}"
            );
        }
        assert_eq!(file["blimp_version"], env!("CARGO_PKG_VERSION"), "{name}");
    }
    let summary = json(&first.join("summary.json"));
    assert_eq!(summary["format"], "blimp-rl learn summary");
    assert_eq!(summary["target_m"], 2.0);
    let command = std::fs::read_to_string(first.join("command.txt")).expect("command.txt");
    assert!(command.contains("learn --seconds 40"), "{command}");
    // The folder's config.toml is every setting: it flies the same run.
    learn("again", "first/config.toml");
    let trace = |run: &str| std::fs::read(dir.join(run).join("trace.csv")).expect("trace");
    assert_eq!(trace("first"), trace("again"), "the same trace");
    // The streamed logs of the learning flight.
    let events = std::fs::read_to_string(first.join("events.jsonl")).expect("events");
    let lines: Vec<serde_json::Value> = events
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    assert_eq!(
        lines.first().map(|e| e["event"].clone()),
        Some("flight_started".into())
    );
    assert_eq!(
        lines.last().map(|e| e["event"].clone()),
        Some("flight_ended".into())
    );
    assert!(lines.iter().any(|e| e["event"] == "fit"), "{events}");
    // Every figure drawn again from the folder alone, at half the resolution.
    // A PNG's width is at bytes 16-19.
    let width = |stem: &str| {
        let png = std::fs::read(first.join(format!("{stem}.png"))).expect("a figure");
        u32::from_be_bytes(png[16..20].try_into().expect("4 bytes"))
    };
    let stems = ["altitude", "policy", "hold"];
    let at_100: Vec<u32> = stems.iter().map(|stem| width(stem)).collect();
    for stem in stems {
        std::fs::remove_file(first.join(format!("{stem}.png"))).expect("a figure to remove");
    }
    let o = blimp_in(&dir, &["plot", "first", "--dpi", "50"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (stem, before) in stems.iter().zip(&at_100) {
        assert_eq!(width(stem), before / 2, "{stem}.png at 50 dpi");
    }
    assert_eq!(at_100[0], 900, "a 9 in time series at 100 dpi");
    let hold = std::fs::read_to_string(first.join("hold.csv")).expect("hold.csv");
    assert!(hold.starts_with("t_s,learned_height_m,learned_command,pd2t2_height_m,pd2t2_command\n"));
    assert_eq!(hold.lines().count(), 1 + 200, "20 s at 10 Hz");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    assert_eq!(blimp_in(&dir, &["plot", "empty"]).status.code(), Some(66));
    std::fs::remove_dir(&empty).expect("removed");
    let scalars = std::fs::read_to_string(first.join("scalars.csv")).expect("scalars");
    assert!(
        scalars.starts_with("t_s,reward,action,epsilon,samples,l_d,l_v"),
        "{scalars}"
    );
    // 40 s at 0.5 s: a row per decision, one at switch-on.
    assert_eq!(scalars.lines().count(), 1 + 81);
}

#[test]
fn presets_completions_and_the_manual_come_from_the_binary() {
    let dir = fresh_dir("runs-conventions");
    let o = blimp_in(&dir, &["config", "--preset", "paper"]);
    assert!(o.status.success());
    let file = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../presets/paper.toml"
    ))
    .expect("presets/paper.toml");
    assert_eq!(
        o.stdout, file,
        "config --preset paper is presets/paper.toml"
    );
    for shell in ["bash", "zsh", "fish"] {
        let o = blimp_in(&dir, &["completions", shell]);
        assert!(o.status.success(), "{shell}");
        let script = String::from_utf8_lossy(&o.stdout);
        assert!(
            script.contains("sim-server") && script.contains("hold-seconds"),
            "{shell}"
        );
    }
    let o = blimp_in(&dir, &["man"]);
    assert!(o.status.success());
    let page = String::from_utf8_lossy(&o.stdout);
    assert!(
        page.starts_with(".ie") || page.starts_with(".TH"),
        "{}",
        &page[..80]
    );
    assert!(page.contains("BLIMP LEARN") && page.contains("hold\\-seconds"));
    let o = blimp_in(&dir, &["--version"]);
    let version = String::from_utf8_lossy(&o.stdout);
    assert!(version.contains("(commit "), "{version}");
    assert_eq!(names_in(&dir), Vec::<String>::new(), "nothing written");
}

#[test]
fn a_new_working_folder_finds_the_dp_already_solved() {
    let home = fresh_dir("runs-cache-home");
    write_quick_config(&home);
    let config = home.join("quick.toml");
    let solve_in = |name: &str| {
        let dir = home.join(name);
        std::fs::create_dir_all(&dir).expect("dir");
        let o = Command::new(env!("CARGO_BIN_EXE_blimp"))
            .current_dir(&dir)
            .env_remove("BLIMP_CACHE")
            .env("XDG_CACHE_HOME", home.join("xdg"))
            .args([
                "baseline",
                "dp",
                "--json",
                "--config",
                config.to_str().expect("utf-8"),
            ])
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            !dir.join("runs").join("cache").exists(),
            "no cache in the working folder"
        );
    };
    solve_in("a");
    let cached = names_in(&home.join("xdg").join("blimp-rl"));
    assert_eq!(cached.len(), 1, "{cached:?}");
    let entry = home.join("xdg").join("blimp-rl").join(&cached[0]);
    let solved = std::fs::metadata(&entry)
        .and_then(|m| m.modified())
        .expect("time");
    solve_in("b");
    let after = std::fs::metadata(&entry)
        .and_then(|m| m.modified())
        .expect("time");
    assert_eq!(
        solved, after,
        "the second folder read the entry, not solved it again"
    );
}

/// `kill -9` in the middle of a flight: the logs hold whole lines, up to
/// the last flush (at most 0.2 s of wall time, 2 s of flight at 10x).
#[test]
fn a_killed_flight_leaves_whole_lines_up_to_the_kill() {
    let dir = fresh_dir("runs-kill");
    let key = write_key(&dir);
    let port = free_port();
    let mut server = sim_server(port, "10", &dir.join("truth.csv"), "1000", &key, &[]);
    let out = dir.join("run");
    let mut fly = Command::new(env!("CARGO_BIN_EXE_blimp"))
        .env("BLIMP_CACHE", dir.join("cache"))
        .args([
            "fly",
            "--link",
            &format!("udp://127.0.0.1:{port}"),
            "--speed",
            "10",
        ])
        .args(["--seconds", "300", "--quiet", "--key-file", &key])
        .args(["--out", out.to_str().expect("utf-8")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("fly starts");
    // Wait for the first reading on disk, then let it fly 3 s of wall time.
    let readings = out.join("readings.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&readings).map_or(true, |t| t.lines().count() < 2) {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no reading logged"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let first_logged = Instant::now();
    std::thread::sleep(Duration::from_secs(3));
    let flown_s = first_logged.elapsed().as_secs_f64() * 10.0;
    fly.kill().expect("kill -9");
    fly.wait().expect("reaped");
    let _ = server.kill();
    let _ = server.wait();
    for (name, columns) in [("readings.csv", 5), ("trace.csv", 7)] {
        let text = std::fs::read_to_string(out.join(name)).expect(name);
        assert!(text.ends_with('\n'), "{name} ends in a whole line");
        for line in text.lines() {
            assert_eq!(line.split(',').count(), columns, "{name}: {line:?}");
        }
    }
    let text = std::fs::read_to_string(&readings).expect("readings");
    let last_t: f64 = text
        .lines()
        .last()
        .and_then(|l| l.split(',').nth(1))
        .and_then(|t| t.parse().ok())
        .expect("a reading's flight time");
    // The flush interval (2 s of flight) and the start's slack (3 s).
    assert!(
        last_t >= flown_s - 5.0,
        "logged to {last_t} s of {flown_s} s"
    );
    let events = std::fs::read_to_string(out.join("events.jsonl")).expect("events");
    let events: Vec<serde_json::Value> = events
        .lines()
        .map(|line| serde_json::from_str(line).expect("whole JSON lines"))
        .collect();
    assert_eq!(events[0]["event"], "flight_started");
    assert_eq!(events[0]["t_s"], 0.0);
}

/// A fly that cannot start tells why it suspects: a closed port, a
/// gondola with another key, an old gondola speaking version 1.
#[test]
fn a_silent_gondola_is_told_apart_from_another_key_and_an_old_version() {
    let dir = fresh_dir("runs-diagnosis");
    let key = write_key(&dir);
    let other_dir = dir.join("other");
    std::fs::create_dir_all(&other_dir).expect("dir");
    let other = write_key(&other_dir);
    let fly = |port: u16, key_args: &[&str]| {
        let mut args = vec!["fly", "--speed", "10", "--seconds", "5", "--quiet"];
        let link = format!("udp://127.0.0.1:{port}");
        args.extend(["--link", link.as_str()]);
        args.extend_from_slice(key_args);
        let o = blimp_in(&dir, &args);
        assert_eq!(o.status.code(), Some(69));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let nobody = fly(free_port(), &["--key-file", &key]);
    assert!(nobody.contains("Nothing listens there"), "{nobody}");
    let port = free_port();
    let mut keyed = sim_server(port, "10", &dir.join("t1.csv"), "60", &key, &[]);
    let wrong_key = fly(port, &["--key-file", &other]);
    let _ = keyed.kill();
    let _ = keyed.wait();
    assert!(wrong_key.contains("another link key"), "{wrong_key}");
    let port = free_port();
    let mut old = Command::new(env!("CARGO_BIN_EXE_blimp"))
        .args([
            "sim-server",
            "--listen",
            &format!("127.0.0.1:{port}"),
            "--insecure",
        ])
        .args(["--speed", "10", "--seconds", "60"])
        .args(["--truth", dir.join("t2.csv").to_str().expect("utf-8")])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("server");
    std::thread::sleep(Duration::from_millis(300));
    let version_1 = fly(port, &["--key-file", &key]);
    let _ = old.kill();
    let _ = old.wait();
    assert!(version_1.contains("protocol version 1"), "{version_1}");
    let runs = dir.join("runs");
    let left = if runs.exists() {
        names_in(&runs)
    } else {
        Vec::new()
    };
    assert_eq!(
        left,
        Vec::<String>::new(),
        "no folder of a flight that never started"
    );
}

#[test]
fn eval_flies_several_controllers_on_the_same_seeds_side_by_side() {
    let dir = fresh_dir("runs-eval");
    write_quick_config(&dir);
    let o = blimp_in(
        &dir,
        &[
            "eval",
            "--controller",
            "pd2t2",
            "--controller",
            "constant:0.3",
            "--seeds",
            "2",
            "--seconds",
            "60",
            "--json",
            "--config",
            "quick.toml",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let both: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let reports = both["controllers"].as_array().expect("an array");
    assert_eq!(reports.len(), 2);
    assert_eq!(reports[0]["controller"], "pd2t2");
    let rms = |r: &serde_json::Value| r["mean"]["rms_error_m"].as_f64().expect("rms");
    assert!(
        rms(&reports[0]) < rms(&reports[1]),
        "PD^2-T_2 holds better than a constant"
    );
    let alone = blimp_in(
        &dir,
        &[
            "eval",
            "--controller",
            "pd2t2",
            "--seeds",
            "2",
            "--seconds",
            "60",
            "--json",
            "--config",
            "quick.toml",
        ],
    );
    let alone: serde_json::Value = serde_json::from_slice(&alone.stdout).expect("json");
    assert_eq!(
        alone["mean"], reports[0]["mean"],
        "the same flights as alone"
    );
    let table = blimp_in(
        &dir,
        &[
            "eval",
            "--controller",
            "pd2t2",
            "--controller",
            "dp-dv",
            "--seeds",
            "1",
            "--seconds",
            "30",
            "--config",
            "quick.toml",
        ],
    );
    let text = String::from_utf8_lossy(&table.stdout);
    assert!(text.starts_with("controller"), "{text}");
    assert!(text.contains("dp-dv"), "{text}");
}

/// In a batch log (stderr not a terminal) a learning run says how far it
/// is, that the DP is being solved, and each hold as it begins.
#[test]
fn a_batch_log_follows_the_run_through_the_dp_the_learning_and_the_holds() {
    let dir = fresh_dir("runs-batch-log");
    write_quick_config(&dir);
    let o = blimp_in(
        &dir,
        &[
            "learn",
            "--seconds",
            "20",
            "--hold-seconds",
            "5",
            "--config",
            "quick.toml",
            "--out",
            "run",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(
        log.contains("DP baseline") && log.contains(": done in"),
        "{log}"
    );
    assert!(
        log.contains("learn: 100% of 20 simulated s (20 s)"),
        "{log}"
    );
    assert!(log.trim_end().ends_with("after learning began"), "{log}");
    let holds: Vec<&str> = log.lines().filter(|l| l.starts_with("hold ")).collect();
    assert_eq!(
        holds,
        [
            "hold 1/3: learned, 5 s",
            "hold 2/3: PD^2-T_2, 5 s",
            "hold 3/3: DP, 5 s"
        ],
        "{log}"
    );
}
