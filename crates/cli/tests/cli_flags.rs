//! Numbers on the command line that used to panic, hang or silently do
//! nothing (issue 13, "Flags"): each now stops at once with a message that
//! names the flag, and never panics.
//!
//! * `--speed 1e-300` panicked converting a tick to a `Duration` (sim-server,
//!   fly); `--speed 1e-12` made a tick last days, so SIGTERM waited for ever.
//! * `--failsafe-timeout 1e300` switched the server's failsafe off.
//! * `learn --seed 18446744073709551615 --seeds 2` overflowed: no seed ran and
//!   it exited 0 (a panic in a debug build).
//! * `bench --sizes 100000` panicked allocating an 80 GB matrix.
//! * A duration of 1e300 s ran for ever.

mod common;

use common::{blimp, fresh_dir};

fn refused(args: &[&str], names: &str) {
    let o = blimp(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} was accepted");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(
        err.contains(names),
        "{args:?}: the message should name {names}: {err}"
    );
}

#[test]
fn out_of_range_numbers_are_refused_with_the_flag_named() {
    let server = ["sim-server", "--listen", "127.0.0.1:0", "--truth"];
    let dir = fresh_dir("flags");
    let truth = dir.join("truth.csv");
    let truth = truth.to_str().expect("utf-8");
    let sim_out = dir.join("sim");
    let sim_out = sim_out.to_str().expect("utf-8");
    for speed in ["1e-300", "1e-12", "0", "NaN", "1e9"] {
        let mut args = server.to_vec();
        args.extend([truth, "--speed", speed]);
        refused(&args, "--speed");
        refused(
            &["fly", "--link", "udp://127.0.0.1:9", "--speed", speed],
            "--speed",
        );
    }
    for timeout in ["1e300", "0", "NaN"] {
        let mut args = server.to_vec();
        args.extend([truth, "--failsafe-timeout", timeout]);
        refused(&args, "--failsafe-timeout");
    }
    refused(
        &[
            "fly",
            "--link",
            "udp://127.0.0.1:9",
            "--link-timeout",
            "1e300",
        ],
        "--link-timeout",
    );
    refused(
        &["learn", "--seed", "18446744073709551615", "--seeds", "2"],
        "--seed",
    );
    refused(
        &[
            "experiment",
            "fig3",
            "--seed",
            "18446744073709551615",
            "--runs",
            "2",
        ],
        "--seed",
    );
    refused(&["bench", "--sizes", "100000"], "--sizes");
    refused(&["bench", "--repeats", "1000000000"], "--repeats");
    refused(&["learn", "--seconds", "1e300"], "--seconds");
    refused(&["learn", "--hold-seconds", "0"], "--hold-seconds");
    refused(
        &["eval", "--controller", "pd2t2", "--seconds", "1e300"],
        "--seconds",
    );
    refused(&["experiment", "fig3", "--seconds", "1e300"], "--seconds");
    refused(
        &["fly", "--link", "udp://127.0.0.1:9", "--seconds", "1e300"],
        "--seconds",
    );
    // The library refuses too, for callers that skip the command line.
    refused(&["sim", "--seconds", "1e300", "--out", sim_out], "seconds");
    let _ = std::fs::remove_dir_all(&dir);
}
