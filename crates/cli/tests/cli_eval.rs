//! `blimp eval` and `blimp baseline dp` end to end.

mod common;

use common::{blimp, fresh_dir};

#[test]
fn eval_prints_the_documented_json() {
    let out = blimp(&[
        "eval",
        "--controller",
        "pd2t2",
        "--seconds",
        "90",
        "--seeds",
        "2",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["controller"], "pd2t2");
    let metrics = [
        "rms_error_m",
        "rms_error_settled_m",
        "settling_time_s",
        "overshoot_m",
        "collisions",
        "mean_abs_action",
    ];
    for m in metrics {
        assert!(v["mean"].get(m).is_some(), "mean lacks {m}");
    }
    let per_seed = v["per_seed"].as_array().expect("array");
    assert_eq!(per_seed.len(), 2);
    assert_eq!(per_seed[1]["seed"], 1);
    assert_eq!(per_seed[0]["collisions"], 0);
    // The same seeds give the same numbers.
    let again = blimp(&[
        "eval",
        "--controller",
        "pd2t2",
        "--seconds",
        "90",
        "--seeds",
        "2",
        "--json",
    ]);
    assert_eq!(out.stdout, again.stdout);
    // A constant command far from hover is scored the same way, and worse.
    let constant = blimp(&[
        "eval",
        "--controller",
        "constant:0.1",
        "--seconds",
        "90",
        "--seeds",
        "2",
        "--json",
    ]);
    let c: serde_json::Value = serde_json::from_slice(&constant.stdout).expect("json");
    assert!(c["mean"]["rms_error_m"].as_f64() > v["mean"]["rms_error_m"].as_f64());
    // Settling: the count that settled and the mean over those, even when
    // some never do (a constant command never settles).
    assert_eq!(v["mean"]["settled_flights"], 2);
    assert!(v["mean"]["settling_time_s"].as_f64().is_some());
    assert_eq!(c["mean"]["settled_flights"], 0);
    assert!(c["mean"]["settling_time_s"].is_null());
}

#[test]
fn eval_scores_any_seed_range_and_speaks_to_people_without_json() {
    let run = |extra: &[&str]| {
        let mut args = vec!["eval", "--controller", "pd2t2", "--seconds", "30"];
        args.extend_from_slice(extra);
        blimp(&args)
    };
    let shifted = run(&["--seed", "5", "--seeds", "2", "--json"]);
    assert!(
        shifted.status.success(),
        "{}",
        String::from_utf8_lossy(&shifted.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&shifted.stdout).expect("one JSON document");
    let seeds: Vec<u64> = v["per_seed"]
        .as_array()
        .expect("flights")
        .iter()
        .filter_map(|s| s["seed"].as_u64())
        .collect();
    assert_eq!(seeds, [5, 6]);
    let text = run(&["--seed", "5", "--seeds", "2"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("RMS error") && text.contains("seed 6"),
        "{text}"
    );
    assert!(
        serde_json::from_str::<serde_json::Value>(&text).is_err(),
        "a summary, not JSON"
    );
    let past = run(&["--seed", "18446744073709551615", "--seeds", "2"]);
    assert_eq!(past.status.code(), Some(64));
}

#[test]
fn eval_rejects_impossible_requests() {
    let out = blimp(&["eval", "--controller", "pd2t2", "--target", "9"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("target_m = 9"));
    let out = blimp(&["eval", "--controller", "pd2t2", "--seeds", "0"]);
    assert!(!out.status.success());
}

#[test]
fn baseline_dp_writes_policy_csv_and_png_and_dp_flies() {
    let dir = fresh_dir("dp");
    // A coarse grid keeps the test quick; the defaults are checked in blimp-learn's tests.
    let config = dir.join("coarse.toml");
    std::fs::write(
        &config,
        "[dp]\nd_step_m = 0.2\nv_step_mps = 0.05\naction_count = 17\n",
    )
    .expect("write");
    let (out, cache) = (dir.join("out"), dir.join("cache"));
    let o = blimp(&[
        "baseline",
        "dp",
        "--out",
        out.to_str().expect("utf-8"),
        "--cache",
        cache.to_str().expect("utf-8"),
        "--config",
        config.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(out.join("policy.png")).expect("png");
    assert_eq!(&png[1..4], b"PNG");
    let mut reader = csv::Reader::from_path(out.join("policy.csv")).expect("csv");
    assert_eq!(
        reader.headers().expect("header"),
        vec!["d_m", "v_mps", "action"]
    );
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("row")).collect();
    assert!(rows.len() > 1000);
    for r in &rows {
        let a: f64 = r[2].parse().expect("number");
        assert!((-0.8..=0.8).contains(&a));
    }
    let e = blimp(&[
        "eval",
        "--controller",
        "dp",
        "--seconds",
        "90",
        "--seeds",
        "1",
        "--json",
        "--cache",
        cache.to_str().expect("utf-8"),
        "--config",
        config.to_str().expect("utf-8"),
    ]);
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let v: serde_json::Value = serde_json::from_slice(&e.stdout).expect("json");
    assert_eq!(v["per_seed"][0]["collisions"], 0);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Width and height of a PNG, from its IHDR chunk.
fn png_size(path: &std::path::Path) -> (u32, u32) {
    let bytes = std::fs::read(path).expect("png");
    assert_eq!(&bytes[1..4], b"PNG", "{} is not a PNG", path.display());
    let word =
        |at: usize| u32::from_be_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    (word(16), word(20))
}

#[test]
fn figures_come_at_print_resolution_with_an_svg_beside_and_a_bad_dpi_is_refused() {
    let dir = fresh_dir("dpi");
    let config = dir.join("coarse.toml");
    std::fs::write(
        &config,
        "[dp]\nd_step_m = 0.2\nv_step_mps = 0.05\naction_count = 17\n",
    )
    .expect("write");
    let cache = dir.join("cache");
    let dp = |out: &std::path::Path, dpi: &str| {
        blimp(&[
            "baseline",
            "dp",
            "--dpi",
            dpi,
            "--out",
            out.to_str().expect("utf-8"),
            "--cache",
            cache.to_str().expect("utf-8"),
            "--config",
            config.to_str().expect("utf-8"),
        ])
    };
    let (screen, print) = (dir.join("screen"), dir.join("print"));
    for (out, dpi) in [(&screen, "100"), (&print, "300")] {
        let o = dp(out, dpi);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let svg = std::fs::read_to_string(out.join("policy.svg")).expect("svg beside the png");
        assert!(svg.contains("<svg"), "policy.svg is not an SVG");
    }
    let (w, h) = png_size(&screen.join("policy.png"));
    assert_eq!(png_size(&print.join("policy.png")), (3 * w, 3 * h));
    for bad in ["20", "1000", "x"] {
        let o = dp(&dir.join(format!("bad-{bad}")), bad);
        assert_eq!(o.status.code(), Some(64), "--dpi {bad}");
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("--dpi"),
            "--dpi {bad}"
        );
        assert!(
            !dir.join(format!("bad-{bad}")).exists(),
            "--dpi {bad} wrote a folder"
        );
    }
}
