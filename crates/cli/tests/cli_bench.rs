//! `blimp bench` prints the figures a user needs, in JSON when asked.

mod common;

use common::blimp;

#[test]
fn bench_json_has_the_documented_fields_per_size() {
    let out = blimp(&["bench", "--sizes", "40,80", "--repeats", "10", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let value: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let sizes = value["sizes"].as_array().expect("sizes array");
    assert_eq!(sizes.len(), 2);
    for (entry, n) in sizes.iter().zip([40, 80]) {
        assert_eq!(entry["n"], n);
        for key in [
            "decision_p50_ms",
            "decision_p99_ms",
            "add_sample_ms",
            "choose_p50_ms",
            "choose_p99_ms",
            "policy_dv_p50_ms",
            "policy_dv_p99_ms",
            "refit_ms",
        ] {
            let v = entry[key].as_f64().unwrap_or(f64::NAN);
            assert!(v.is_finite() && v >= 0.0, "{key} = {v}");
        }
        assert!(entry["decision_p99_ms"].as_f64() >= entry["decision_p50_ms"].as_f64());
        assert!(entry["policy_dv_p99_ms"].as_f64() >= entry["policy_dv_p50_ms"].as_f64());
    }
}

#[test]
fn bench_rejects_bad_sizes() {
    let out = blimp(&["bench", "--sizes", "100,lots"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("lots"));
}
