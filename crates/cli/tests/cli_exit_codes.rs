//! Each class of failure ends `blimp` with its own documented exit code
//! (sysexits.h, and 128 + N after signal N), as scripts and service
//! managers expect; the README lists them.

mod common;

use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{blimp, fresh_dir};

fn code(args: &[&str]) -> (Option<i32>, String) {
    let o = blimp(args);
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn expect(args: &[&str], want: i32, mentions: &str) {
    let (got, stderr) = code(args);
    assert_eq!(got, Some(want), "{args:?}: {stderr}");
    assert!(
        stderr.contains(mentions),
        "{args:?} should mention `{mentions}`: {stderr}"
    );
}

#[test]
fn usage_errors_exit_64_and_help_exits_0() {
    expect(&["learn", "--no-such-flag"], 64, "--no-such-flag");
    expect(&["learn", "--seeds", "0"], 64, "--seeds");
    expect(
        &["eval", "--controller", "pd2t2", "--seeds", "0"],
        64,
        "--seeds",
    );
    expect(&["experiment", "fig3", "--runs", "0"], 64, "--runs");
    expect(&["bench", "--sizes", "ten"], 64, "--sizes");
    assert_eq!(code(&["--help"]).0, Some(0));
    assert_eq!(code(&["learn", "--help"]).0, Some(0));
}

#[test]
fn bad_data_exits_65_and_a_missing_input_66() {
    let dir = fresh_dir("exit-data");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[learn]\ngamma = 2.0\n").expect("write");
    expect(
        &["config", "--config", bad.to_str().expect("utf-8")],
        65,
        "gamma",
    );
    let model = dir.join("model.json");
    std::fs::write(&model, "{ not a model").expect("write");
    // `blimp eval` of the model in `path`.
    let eval_model = |path: &std::path::Path, want: i32, mentions: &str| {
        let spec = format!("model:{}", path.display());
        let args = [
            "eval",
            "--controller",
            &spec,
            "--seconds",
            "5",
            "--seeds",
            "1",
        ];
        expect(&args, want, mentions);
    };
    eval_model(&model, 65, "model");
    let missing = dir.join("missing.toml");
    expect(
        &["config", "--config", missing.to_str().expect("utf-8")],
        66,
        "missing.toml",
    );
    eval_model(&dir.join("missing.json"), 66, "missing.json");
}

#[test]
fn an_output_that_cannot_be_written_exits_74() {
    // A folder cannot be made under a regular file.
    let dir = fresh_dir("exit-io");
    let file = dir.join("a-file");
    std::fs::write(&file, "x").expect("write");
    let out = file.join("run");
    expect(
        &[
            "sim",
            "--controller",
            "constant:0.3",
            "--seconds",
            "2",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        74,
        "a-file",
    );
}

/// The landed `blimp config > /dev/full` panicked (exit 101) in
/// `println!`; a full standard output is an I/O failure like any other.
#[cfg(target_os = "linux")]
#[test]
fn a_full_standard_output_exits_74_with_a_message() {
    for args in [&["config"][..], &["--help"][..], &["config", "--help"][..]] {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let o = Command::new(env!("CARGO_BIN_EXE_blimp"))
            .args(args)
            .stdout(Stdio::from(full))
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(74), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

#[test]
fn an_unreachable_gondola_exits_69() {
    // A port nobody listens on (bound, then released).
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port");
    let dir = fresh_dir("exit-link");
    let link = format!("udp://127.0.0.1:{port}");
    let out = dir.join("fly");
    expect(
        &[
            "fly",
            "--link",
            &link,
            "--seconds",
            "5",
            "--link-timeout",
            "1",
            "--quiet",
            "--out",
            out.to_str().expect("utf-8"),
            "--insecure",
        ],
        69,
        "gondola",
    );
}

#[test]
fn a_clean_stop_by_signal_exits_128_plus_the_signal() {
    use nix::sys::signal::{kill, Signal};
    use nix::unistd::Pid;
    let dir = fresh_dir("exit-signal");
    for (signal, want) in [(Signal::SIGINT, 130), (Signal::SIGTERM, 143)] {
        let child = Command::new(env!("CARGO_BIN_EXE_blimp"))
            .args([
                "sim-server",
                "--listen",
                "127.0.0.1:0",
                "--seconds",
                "600",
                "--insecure",
                "--truth",
            ])
            .arg(dir.join(format!("truth-{want}.csv")))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("sim-server starts");
        std::thread::sleep(Duration::from_millis(500));
        let pid = Pid::from_raw(i32::try_from(child.id()).expect("a pid fits i32"));
        kill(pid, signal).expect("signal sent");
        let output = child.wait_with_output().expect("it ends");
        assert_eq!(output.status.code(), Some(want), "after {signal}");
    }
}

#[test]
fn a_link_needs_a_key_that_is_one() {
    let dir = fresh_dir("exit-key");
    let link = [
        "fly",
        "--link",
        "udp://127.0.0.1:9",
        "--seconds",
        "5",
        "--quiet",
        "--out",
    ];
    let out = dir.join("fly");
    let out = out.to_str().expect("utf-8");
    // No key, no --insecure: say how to get one, and write nothing.
    expect(&[&link[..], &[out]].concat(), 64, "blimp keygen");
    assert!(
        !dir.join("fly").exists(),
        "a folder was made for a flight that cannot start"
    );
    // A file that is not a key, one others can read, one that is missing.
    let bad = dir.join("bad.key");
    std::fs::write(&bad, "not a key\n").expect("write");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(&bad, std::fs::Permissions::from_mode(0o600)).expect("chmod");
    }
    let bad = bad.to_str().expect("utf-8");
    expect(
        &[&link[..], &[out, "--key-file", bad]].concat(),
        65,
        "not a link key",
    );
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        let open = dir.join("open.key");
        std::fs::write(&open, format!("{}\n", "ab".repeat(32))).expect("write");
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o644)).expect("chmod");
        let open = open.to_str().expect("utf-8");
        expect(
            &[&link[..], &[out, "--key-file", open]].concat(),
            65,
            "chmod 600",
        );
    }
    let missing = dir.join("missing.key");
    let missing = missing.to_str().expect("utf-8");
    expect(
        &[&link[..], &[out, "--key-file", missing]].concat(),
        66,
        "missing.key",
    );
    // A key and --insecure together are a contradiction.
    expect(
        &[&link[..], &[out, "--key-file", missing, "--insecure"]].concat(),
        64,
        "--insecure",
    );
    // keygen never overwrites.
    let key = dir.join("k.key");
    let key = key.to_str().expect("utf-8");
    let o = blimp(&["keygen", "--out", key]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    expect(&["keygen", "--out", key], 64, "never overwritten");
}

/// The landed `blimp learn` saved nothing on Ctrl-C. Now it stops learning,
/// writes the model, trace and policy with a summary marked interrupted (no
/// hold is flown), and exits 130.
#[test]
fn learn_stopped_by_ctrl_c_writes_what_it_learned() {
    use nix::sys::signal::{kill, Signal};
    use nix::unistd::Pid;
    let dir = fresh_dir("exit-learn-signal");
    common::write_quick_config(&dir);
    let out = dir.join("run");
    let child = Command::new(env!("CARGO_BIN_EXE_blimp"))
        .args([
            "learn",
            "--seconds",
            "20000",
            "--quiet",
            "--json",
            "--config",
        ])
        .arg(dir.join("quick.toml"))
        .arg("--cache")
        .arg(dir.join("cache"))
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("learn starts");
    // Past the DP solve (a coarse grid: well under a second), into learning.
    std::thread::sleep(Duration::from_millis(3000));
    let pid = Pid::from_raw(i32::try_from(child.id()).expect("a pid fits i32"));
    kill(pid, Signal::SIGINT).expect("SIGINT sent");
    let output = child.wait_with_output().expect("it ends");
    assert_eq!(
        output.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(summary["interrupted"], true, "{summary}");
    let learned = summary["seconds"].as_f64().expect("seconds");
    assert!(learned > 0.0 && learned < 20000.0, "{learned}");
    assert!(
        summary["hold_rms_error_m"].is_null(),
        "no hold was flown: {summary}"
    );
    assert_eq!(summary["hold_seconds"], 0.0);
    for file in [
        "model.json",
        "trace.csv",
        "learning_curve.csv",
        "policy.csv",
    ] {
        assert!(out.join(file).exists(), "{file} missing");
    }
    // The model it wrote flies.
    let model = format!("model:{}", out.join("model.json").display());
    let o = blimp(&[
        "eval",
        "--controller",
        &model,
        "--seconds",
        "20",
        "--seeds",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
