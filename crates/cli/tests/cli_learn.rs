//! `blimp learn` end to end: outputs, reproducibility, the saved model.

mod common;

use std::path::Path;

use common::{blimp, fresh_dir, write_quick_config};

fn learn(dir: &Path, name: &str, seed: &str) -> std::process::Output {
    blimp(&[
        "learn",
        "--seconds",
        "80",
        "--hold-seconds",
        "40",
        "--seed",
        seed,
        "--quiet",
        "--out",
        dir.join(name).to_str().expect("utf-8"),
        "--cache",
        dir.join("cache").to_str().expect("utf-8"),
        "--config",
        dir.join("quick.toml").to_str().expect("utf-8"),
    ])
}

#[test]
fn learn_writes_everything_reproducibly_and_its_model_flies() {
    let dir = fresh_dir("learn");
    write_quick_config(&dir);
    for (name, seed) in [("a", "5"), ("b", "5"), ("c", "6")] {
        let o = learn(&dir, name, seed);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for file in [
        "trace.csv",
        "learning_curve.csv",
        "model.json",
        "policy.csv",
        "summary.json",
        "altitude.png",
        "policy.png",
        "hold.png",
    ] {
        assert!(dir.join("a").join(file).exists(), "{file} missing");
    }
    let trace = |n: &str| std::fs::read(dir.join(n).join("trace.csv")).expect("trace");
    assert_eq!(trace("a"), trace("b"), "the same seed gives the same run");
    assert_ne!(trace("a"), trace("c"));
    let mut reader = csv::Reader::from_path(dir.join("a").join("trace.csv")).expect("csv");
    let header: Vec<String> = reader
        .headers()
        .expect("header")
        .iter()
        .map(str::to_owned)
        .collect();
    for column in [
        "t_s",
        "true_height_m",
        "est_height_m",
        "action",
        "epsilon",
        "random",
        "samples",
    ] {
        assert!(header.iter().any(|h| h == column), "trace lacks {column}");
    }
    assert_eq!(reader.records().count(), 81, "one row per 1 s decision");

    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.join("a").join("summary.json")).expect("summary"),
    )
    .expect("json");
    for key in [
        "seconds",
        "seed",
        "samples",
        "collisions",
        "hold_rms_error_m",
        "pd2t2_hold_rms_error_m",
        "policy_error_vs_dp",
        "decision_p99_ms",
        "hyperparameters",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    let curve = std::fs::read_to_string(dir.join("a").join("learning_curve.csv")).expect("curve");
    assert!(curve.lines().count() >= 4, "a point every 30 s: {curve}");

    let model = dir.join("a").join("model.json");
    let o = blimp(&[
        "eval",
        "--controller",
        &format!("model:{}", model.display()),
        "--seconds",
        "40",
        "--seeds",
        "1",
        "--json",
        "--cache",
        dir.join("cache").to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The same 40 s hold from 0.5 m on seed 0 vs the learn command's own hold
    // on seed 5 differ; what must hold is that the saved model flies.
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(v["mean"]["rms_error_m"]
        .as_f64()
        .is_some_and(f64::is_finite));

    std::fs::write(&model, b"not a model").expect("write");
    let o = blimp(&[
        "eval",
        "--controller",
        &format!("model:{}", model.display()),
        "--seconds",
        "10",
        "--seeds",
        "1",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a blimp-rl model file"));
    let _ = std::fs::remove_dir_all(&dir);
}
