//! The `blimp` binary end to end: `sim` and `config`.

mod common;

use std::path::Path;
use std::process::Output;

use common::{blimp, fresh_dir as temp_dir};

fn sim(out: &Path, seed: &str) -> Output {
    blimp(&[
        "sim",
        "--controller",
        "constant:0.3",
        "--seconds",
        "60",
        "--seed",
        seed,
        "--out",
        out.to_str().expect("utf-8 path"),
    ])
}

#[test]
fn sim_writes_trace_and_summary_reproducibly() {
    let dir = temp_dir("sim");
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    for (out, seed) in [(&a, "7"), (&b, "7"), (&c, "8")] {
        let o = sim(out, seed);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let trace_a = std::fs::read(a.join("trace.csv")).expect("trace");
    assert_eq!(trace_a, std::fs::read(b.join("trace.csv")).expect("trace"));
    assert_ne!(trace_a, std::fs::read(c.join("trace.csv")).expect("trace"));

    let mut reader = csv::Reader::from_path(a.join("trace.csv")).expect("csv");
    let header: Vec<String> = reader
        .headers()
        .expect("header")
        .iter()
        .map(str::to_owned)
        .collect();
    for column in [
        "t_s",
        "true_height_m",
        "true_velocity_mps",
        "reading_m",
        "est_height_m",
        "est_velocity_mps",
        "action",
    ] {
        assert!(
            header.iter().any(|h| h == column),
            "missing column {column}"
        );
    }
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("row")).collect();
    assert_eq!(rows.len(), 600, "one row per 0.1 s sensor period");
    let reading = header
        .iter()
        .position(|h| h == "reading_m")
        .expect("column");
    assert!(
        rows.iter().any(|r| r[reading].is_empty()),
        "dropouts leave the field empty"
    );

    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("summary.json")).expect("summary"))
            .expect("json");
    for key in [
        "seconds",
        "seed",
        "collisions",
        "reading_rmse_m",
        "est_height_rmse_m",
        "est_velocity_rmse_mps",
        "rejected_readings",
    ] {
        assert!(summary.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(summary["seconds"], 60.0);
    assert_eq!(summary["seed"], 7);
    let est = summary["est_height_rmse_m"].as_f64().expect("number");
    let raw = summary["reading_rmse_m"].as_f64().expect("number");
    assert!(est <= raw, "filter {est} vs raw {raw}");
}

#[test]
fn config_prints_documented_toml_that_loads_back() {
    let o = blimp(&["config"]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).expect("utf-8");
    assert!(text.contains("[sim.hull]") && text.contains("# Envelope length, metres"));
    let dir = temp_dir("config");
    let path = dir.join("full.toml");
    std::fs::write(&path, &text).expect("write");
    let o = blimp(&["config", "--config", path.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(String::from_utf8(o.stdout).expect("utf-8"), text);
}

#[test]
fn bad_config_and_bad_controller_exit_non_zero_naming_the_problem() {
    let dir = temp_dir("bad");
    let cases = [
        ("[sim.hull]\nmass_kg = 1.0\n", "mass_kg"),
        ("[sim.sensor]\nrate_hz = \"fast\"\n", "rate_hz"),
        (
            "[sim.sensor]\nrate_hz = -10.0\n",
            "sim.sensor.rate_hz = -10",
        ),
        ("[sim.hall]\nceiling_m = 0.5\n", "sim.hall.ceiling_m = 0.5"),
        (
            "[sim.hull]\ndiameter_m = -0.6\n",
            "sim.hull.diameter_m = -0.6",
        ),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, text).expect("write");
        let out = dir.join(format!("out{i}"));
        let o = blimp(&[
            "sim",
            "--seconds",
            "1",
            "--out",
            out.to_str().expect("utf-8"),
            "--config",
            path.to_str().expect("utf-8"),
        ]);
        assert!(!o.status.success(), "{text} was accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(needle),
            "{text}: message `{err}` lacks `{needle}`"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    let o = blimp(&["sim", "--controller", "constant:2", "--seconds", "1"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("constant:2"));
    let o = blimp(&["config", "--config", "/nonexistent/blimp.toml"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/blimp.toml"));
}
