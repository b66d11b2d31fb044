//! Every command that prints results prints a summary for people by
//! default and exactly one JSON document with `--json` (progress and logs
//! go to stderr).

mod common;

use common::{blimp, fresh_dir, write_quick_config};

fn one_document(args: &[&str]) -> serde_json::Value {
    let o = blimp(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{args:?}: not one JSON document ({e}): {}",
            String::from_utf8_lossy(&o.stdout)
        )
    })
}

fn not_json(args: &[&str]) {
    let o = blimp(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!o.stdout.is_empty(), "{args:?} prints a summary");
    assert!(
        serde_json::from_slice::<serde_json::Value>(&o.stdout).is_err(),
        "{args:?}: a summary, not JSON"
    );
}

#[test]
fn results_are_one_json_document_with_json_and_a_summary_without() {
    let dir = fresh_dir("json");
    write_quick_config(&dir);
    let cache = dir.join("cache");
    let quick = dir.join("quick.toml");
    let (cache, quick) = (
        cache.to_str().expect("utf-8"),
        quick.to_str().expect("utf-8"),
    );
    let out = |name: &str| dir.join(name).to_str().expect("utf-8").to_string();

    let (a, b) = (out("sim-a"), out("sim-b"));
    let sim = ["sim", "--controller", "constant:0.3", "--seconds", "5"];
    not_json(&[&sim[..], &["--out", &a]].concat());
    let v = one_document(&[&sim[..], &["--out", &b, "--json"]].concat());
    assert_eq!(v["controller"], "constant:0.3");

    let eval = [
        "eval",
        "--controller",
        "pd2t2",
        "--seconds",
        "20",
        "--seeds",
        "1",
    ];
    not_json(&eval);
    assert!(one_document(&[&eval[..], &["--json"]].concat())["per_seed"].is_array());

    let (a, b) = (out("learn-a"), out("learn-b"));
    let learn = [
        "learn",
        "--seconds",
        "20",
        "--hold-seconds",
        "10",
        "--quiet",
        "--cache",
        cache,
        "--config",
        quick,
    ];
    not_json(&[&learn[..], &["--out", &a]].concat());
    assert!(
        one_document(&[&learn[..], &["--out", &b, "--json"]].concat())["hold_ratio_to_pd2t2"]
            .is_number()
    );

    let (a, b) = (out("dp-a"), out("dp-b"));
    let dp = ["baseline", "dp", "--cache", cache, "--config", quick];
    not_json(&[&dp[..], &["--out", &a]].concat());
    assert!(one_document(&[&dp[..], &["--out", &b, "--json"]].concat())["sweeps"].is_number());

    let (a, b) = (out("exp-a"), out("exp-b"));
    let experiment = [
        "experiment",
        "fig4",
        "--runs",
        "1",
        "--seconds",
        "30",
        "--quiet",
        "--cache",
        cache,
        "--config",
        quick,
    ];
    not_json(&[&experiment[..], &["--out", &a]].concat());
    let v = one_document(&[&experiment[..], &["--out", &b, "--json"]].concat());
    assert_eq!(v["experiments"][0]["experiment"], "fig4");

    let bench = ["bench", "--sizes", "50", "--repeats", "10"];
    not_json(&bench);
    assert!(one_document(&[&bench[..], &["--json"]].concat())["sizes"].is_array());

    let server = [
        "sim-server",
        "--listen",
        "127.0.0.1:0",
        "--seconds",
        "5",
        "--speed",
        "100",
        "--insecure",
    ];
    let (a, b) = (out("truth-a.csv"), out("truth-b.csv"));
    not_json(&[&server[..], &["--truth", &a]].concat());
    assert!(
        one_document(&[&server[..], &["--truth", &b, "--json"]].concat())["commands"].is_number()
    );
}
