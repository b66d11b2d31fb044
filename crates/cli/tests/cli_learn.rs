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
        "altitude.svg",
        "policy.svg",
        "hold.svg",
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
    // 80 s of learning: a row at every decision time of the default
    // period, from 0 to 80 s.
    let period_s = blimp_learn::LearnConfig::default().control_period_s;
    let decisions = (80.0 / period_s).round() as usize;
    assert_eq!(
        reader.records().count(),
        decisions + 1,
        "one row per {period_s} s decision"
    );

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
        "hold_settled_rms_error_m",
        "pd2t2_hold_settled_rms_error_m",
        "dp_hold_rms_error_m",
        "hold_ratio_to_dp",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    let number = |key: &str| summary[key].as_f64().expect(key);
    assert!(number("dp_hold_rms_error_m") > 0.0);
    // Where it flew is part of the grid, so its error is a policy error too.
    let where_flown = number("policy_error_visit_weighted");
    assert!(
        (0.0..=403.0 * 1.6 * 1.6).contains(&where_flown),
        "{where_flown}"
    );
    assert_eq!(
        number("hold_decision_period_s"),
        blimp_learn::LearnConfig::default().hold_decision_period_s,
        "the hold's decision period is reported"
    );
    assert_eq!(
        number("target_trim_time_s"),
        blimp_learn::LearnConfig::default().target_trim_time_s,
        "the trim's time constant is reported"
    );
    assert!(
        (number("hold_ratio_to_dp") - number("hold_rms_error_m") / number("dp_hold_rms_error_m"))
            .abs()
            < 1e-12
    );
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

#[test]
fn a_seed_study_reports_medians_the_worst_and_the_count_within_1_2x() {
    let dir = fresh_dir("learn-seeds");
    write_quick_config(&dir);
    let out = dir.join("study");
    // Seeds 3, 4, 5 into `out`, with `extra` flags.
    let study_of = |out: &std::path::Path, extra: &[&str]| {
        let (cache, quick) = (dir.join("cache"), dir.join("quick.toml"));
        let mut args = vec![
            "learn",
            "--seconds",
            "40",
            "--hold-seconds",
            "20",
            "--seed",
            "3",
            "--seeds",
            "3",
            "--quiet",
            "--out",
            out.to_str().expect("utf-8"),
            "--cache",
            cache.to_str().expect("utf-8"),
            "--config",
            quick.to_str().expect("utf-8"),
        ];
        args.extend_from_slice(extra);
        let o = blimp(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o
    };
    let o = study_of(&out, &[]);
    let study: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("seeds.json")).expect("seeds.json"))
            .expect("json");
    let per_seed = study["per_seed"].as_array().expect("per seed");
    assert_eq!(study["seeds"], serde_json::json!([3, 4, 5]));
    assert_eq!(per_seed.len(), 3);
    let ratios: Vec<f64> = per_seed
        .iter()
        .map(|s| s["hold_ratio_to_pd2t2"].as_f64().expect("ratio"))
        .collect();
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    assert_eq!(
        study["median_hold_ratio_to_pd2t2"].as_f64(),
        Some(sorted[1])
    );
    assert_eq!(study["worst_hold_ratio_to_pd2t2"].as_f64(), Some(sorted[2]));
    let within = ratios.iter().filter(|r| **r <= 1.2).count() as u64;
    assert_eq!(study["seeds_within_1_2x"].as_u64(), Some(within));
    for s in per_seed {
        for key in ["hold_ratio_to_dp", "dp_hold_rms_error_m"] {
            assert!(s[key].as_f64().is_some(), "{key} missing in {s}");
        }
        // A 20 s hold has no settled part (it starts after 60 s): null, not 0.
        assert!(s["hold_settled_rms_error_m"].is_null(), "{s}");
    }
    // A summary for people on stdout; with --json, seeds.json itself.
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("median") && text.contains("seed 4"), "{text}");
    let again = dir.join("again");
    let o = study_of(&again, &["--json"]);
    let printed: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON document");
    let written: serde_json::Value =
        serde_json::from_slice(&std::fs::read(again.join("seeds.json")).expect("seeds.json"))
            .expect("json");
    assert_eq!(printed, written, "stdout is seeds.json");
    assert_eq!(
        printed["median_hold_ratio_to_pd2t2"], study["median_hold_ratio_to_pd2t2"],
        "the same seeds, the same figures"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
