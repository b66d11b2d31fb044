//! `blimp experiment` in its quick version: every figure's outputs exist,
//! the CSV and the JSON hold the same numbers, nothing is NaN, and the same
//! command gives the same numbers.

mod common;

use std::path::Path;

use common::{blimp, fresh_dir, write_quick_config};

const FIGURES: [&str; 10] = [
    "fig2", "fig3", "fig4", "fig5", "fig6", "parity", "variants", "faults", "lifelong", "ladder",
];
/// Experiments with a table but no drawing.
const UNDRAWN: [&str; 2] = ["variants", "faults"];

fn quick(dir: &Path, name: &str) {
    let o = blimp(&[
        "experiment",
        "all",
        "--runs",
        "2",
        "--seconds",
        "120",
        "--jobs",
        "2",
        "--quiet",
        "--out",
        dir.join(name).to_str().expect("utf-8"),
        "--cache",
        dir.join("cache").to_str().expect("utf-8"),
        "--config",
        dir.join("quick.toml").to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).expect("read json")).expect("valid json")
}

/// The CSV's rows, an empty field read as None.
fn csv_rows(path: &Path) -> (Vec<String>, Vec<Vec<Option<f64>>>) {
    let mut reader = csv::Reader::from_path(path).expect("csv");
    let header = reader
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let rows = reader
        .records()
        .map(|r| {
            r.expect("record")
                .iter()
                .map(|f| {
                    assert!(!f.eq_ignore_ascii_case("nan"), "NaN in {}", path.display());
                    (!f.is_empty()).then(|| f.parse::<f64>().expect("a number"))
                })
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn every_experiment_writes_consistent_outputs_reproducibly() {
    let dir = fresh_dir("experiment");
    write_quick_config(&dir);
    quick(&dir, "a");
    quick(&dir, "b");
    let out = dir.join("a");
    for name in FIGURES {
        for ext in ["csv", "json", "png", "svg"] {
            if UNDRAWN.contains(&name) && (ext == "png" || ext == "svg") {
                continue;
            }
            let file = out.join(format!("{name}.{ext}"));
            let size = std::fs::metadata(&file).map(|m| m.len()).unwrap_or(0);
            assert!(size > 0, "{} missing or empty", file.display());
        }
        let summary = json(&out.join(format!("{name}.json")));
        assert_eq!(summary["format"], "blimp-rl experiment", "{name}");
        assert_eq!(summary["version"], 1, "{name}");
        let (header, rows) = csv_rows(&out.join(format!("{name}.csv")));
        let columns: Vec<String> = summary["columns"]
            .as_array()
            .expect("columns")
            .iter()
            .map(|c| c.as_str().expect("a name").to_string())
            .collect();
        assert_eq!(header, columns, "{name}: CSV header vs JSON columns");
        let json_rows = summary["rows"].as_array().expect("rows");
        assert!(!rows.is_empty(), "{name}: no rows");
        assert_eq!(rows.len(), json_rows.len(), "{name}: row counts");
        for (r, j) in rows.iter().zip(json_rows) {
            let j = j.as_array().expect("a row");
            assert_eq!(r.len(), j.len(), "{name}: row widths");
            for (a, b) in r.iter().zip(j) {
                match (a, b.as_f64()) {
                    (Some(a), Some(b)) => assert!(
                        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                        "{name}: {a} vs {b}"
                    ),
                    (None, None) => {}
                    other => panic!("{name}: CSV and JSON disagree: {other:?}"),
                }
            }
        }
        let again = json(&dir.join("b").join(format!("{name}.json")));
        assert_eq!(
            summary["rows"], again["rows"],
            "{name}: the same command gives the same numbers"
        );
    }

    // fig2 has what the issue asks for, one entry per checkpoint, and the
    // two learners' errors are real policy errors (>= 0, at most the grid's
    // 403 states times the largest squared difference 1.6^2).
    let fig2 = json(&out.join("fig2.json"));
    let checkpoints = fig2["checkpoints_s"].as_array().expect("checkpoints").len();
    assert_eq!(checkpoints, 2, "100 s and the end at 120 s");
    for key in [
        "gp_mean_error",
        "tabular_mean_error",
        "p_values",
        "gp_significantly_better",
    ] {
        assert_eq!(
            fig2[key].as_array().map(Vec::len),
            Some(checkpoints),
            "{key}"
        );
    }
    for key in ["gp_mean_error", "tabular_mean_error"] {
        for e in fig2[key].as_array().expect("errors") {
            let e = e.as_f64().expect("a number");
            assert!((0.0..=403.0 * 2.56).contains(&e), "{key}: {e}");
        }
    }
    for p in fig2["p_values"].as_array().expect("p") {
        let p = p.as_f64().expect("two runs give a p-value");
        assert!((0.0..=1.0).contains(&p));
    }
    // fig6 compares each run's hold with PD^2-T_2's: the ratio column is the quotient.
    let (_, rows) = csv_rows(&out.join("fig6.csv"));
    assert_eq!(rows.len(), 2, "one row per run");
    for r in &rows {
        let (learned, pd, ratio) = (r[1].expect("rms"), r[2].expect("rms"), r[3].expect("ratio"));
        assert!((learned / pd - ratio).abs() < 1e-9);
    }
    // parity: one row per learning time up to the run length, each learner's
    // median inside its band; the runs are the paper preset's and the
    // default learner's, and the report shows both.
    let (header, rows) = csv_rows(&out.join("parity.csv"));
    assert_eq!(header.len(), 13);
    let times: Vec<f64> = rows.iter().map(|r| r[0].expect("t")).collect();
    assert_eq!(times, [30.0, 60.0, 90.0, 120.0]);
    for r in &rows {
        for learner in 0..3 {
            let (m, lo, hi) = (
                r[1 + 4 * learner].expect("median"),
                r[2 + 4 * learner].expect("q25"),
                r[3 + 4 * learner].expect("q75"),
            );
            assert!(lo <= m && m <= hi && lo > 0.0, "{r:?}");
        }
    }
    // variants: one row per variant and run, the ratios the quotients.
    let (_, rows) = csv_rows(&out.join("variants.csv"));
    assert_eq!(rows.len(), 3 * 2);
    for r in &rows {
        let (learned, pd, tuned) = (r[2].expect("rms"), r[3].expect("rms"), r[4].expect("rms"));
        assert!((learned / pd - r[6].expect("ratio")).abs() < 1e-9);
        assert!((learned / tuned - r[7].expect("ratio")).abs() < 1e-9);
    }
    let variants = json(&out.join("variants.json"));
    assert_eq!(variants["variants"].as_array().map(Vec::len), Some(3));
    // adapt: one row per change and run, before and after the change each
    // against PD^2-T_2 over the same window.
    let (header, rows) = csv_rows(&out.join("adapt.csv"));
    assert_eq!(
        header[2..7],
        [
            "learned_before_rms_m",
            "pd2t2_before_rms_m",
            "ratio_before",
            "learned_after_rms_m",
            "pd2t2_after_rms_m"
        ]
    );
    assert_eq!(rows.len(), 2 * 2);
    for r in &rows {
        let before = r[2].expect("rms") / r[3].expect("rms");
        let after = r[5].expect("rms") / r[6].expect("rms");
        assert!((before - r[4].expect("ratio")).abs() < 1e-9);
        assert!((after - r[7].expect("ratio")).abs() < 1e-9);
    }
    let adapt = json(&out.join("adapt.json"));
    for case in adapt["cases"].as_array().expect("cases") {
        assert!(case["median_ratio_before"].as_f64().expect("ratio") > 0.0);
    }
    let report = std::fs::read_to_string(out.join("report.md")).expect("report");
    for name in ["fig2", "fig3", "fig6"] {
        assert!(
            report.contains(&format!("(default-learner/{name}.png)")),
            "report shows the default learner's {name}"
        );
        assert!(out
            .join("default-learner")
            .join(format!("{name}.json"))
            .exists());
    }
    for name in FIGURES.iter().filter(|n| !UNDRAWN.contains(n)) {
        assert!(
            report.contains(&format!("({name}.png)")),
            "report embeds {name}"
        );
    }
    assert!(report.contains("commit"), "report names the commit");
    assert!(!report.contains("NaN"), "no NaN in the report");
    assert!(
        !report.contains("after 180 s"),
        "no checkpoint past the 120 s runs in the report"
    );
    // Policy errors cannot be negative, nor their bands.
    for (name, columns) in [("fig2", [2usize, 5]), ("fig3", [2, 2])] {
        let (_, rows) = csv_rows(&out.join(format!("{name}.csv")));
        for r in &rows {
            for c in columns {
                assert!(r[c].expect("a lower bound") >= 0.0, "{name}: {r:?}");
            }
        }
    }
    assert!(report.contains("[gp]"), "report includes the configuration");
    // lifelong: at 120 s, the one learning time is the run's length.
    let (header, rows) = csv_rows(&out.join("lifelong.csv"));
    assert_eq!(header.len(), 19);
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0][0], Some(120.0));
    // ladder: the paper's learner, then every step of presets/ladder/ in
    // order, each named in the report with the fields it changes.
    let ladder = json(&out.join("ladder.json"));
    let steps = ladder["steps"].as_array().expect("steps");
    assert_eq!(steps.len(), 14);
    assert_eq!(steps[0]["file"], "presets/paper.toml");
    assert_eq!(steps[1]["changes"][0], "gp.prior_mean");
    assert_eq!(steps[11]["name"], "trim");
    assert_eq!(steps[12]["name"], "champion");
    assert_eq!(steps[13]["name"], "budget");
    let flights = ladder["flights"].as_array().expect("flights");
    assert!(flights
        .iter()
        .all(|runs| runs.as_array().is_some_and(|r| r.len() == 2)));
    let (header, rows) = csv_rows(&out.join("ladder.csv"));
    let column = |name: &str| header.iter().position(|h| h == name).expect(name);
    let steps_in_order: Vec<f64> = rows.iter().map(|r| r[0].expect("step")).collect();
    assert_eq!(steps_in_order, (0..14).map(f64::from).collect::<Vec<_>>());
    for r in &rows {
        for name in ["fig3_uniform", "fig3_weighted", "fig2_gp", "fig2_tabular"] {
            let e = r[column(name)].expect(name);
            assert!((0.0..=403.0 * 1.6 * 1.6).contains(&e), "{name}: {r:?}");
        }
        let (q25, median, q75) = (
            r[column("hold_q25")].expect("q25"),
            r[column("hold_median")].expect("median"),
            r[column("hold_q75")].expect("q75"),
        );
        assert!(0.0 < q25 && q25 <= median && median <= q75, "{r:?}");
    }
    assert!(
        report.contains("| step | changes from the step before")
            && report.contains("| 1 prior-mean | `gp.prior_mean` |"),
        "the report shows the ladder's table"
    );
    assert!(out.join("ladder-hold.png").exists());
}

/// `experiment lifelong` with a budget the learner under test fills early:
/// a hold at every learning time below the run's length and one at its
/// end, each learner's worst at least its median, the runs' holds in the
/// JSON, the report's line naming the limit cycles, and the limit's holds.
#[test]
fn learning_for_hours_holds_at_every_learning_time() {
    let dir = fresh_dir("lifelong");
    write_quick_config(&dir);
    std::fs::write(dir.join("small.toml"), "[gp]\nbudget = 100\n").expect("write small.toml");
    let out = dir.join("out");
    let o = blimp(&[
        "experiment",
        "lifelong",
        "--runs",
        "2",
        "--seconds",
        "400",
        "--quiet",
        "--json",
        "--out",
        out.to_str().expect("utf-8"),
        "--cache",
        dir.join("cache").to_str().expect("utf-8"),
        "--config",
        dir.join("quick.toml").to_str().expect("utf-8"),
        "--learner",
        dir.join("small.toml").to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, rows) = csv_rows(&out.join("lifelong.csv"));
    let times: Vec<f64> = rows.iter().map(|r| r[0].expect("t")).collect();
    assert_eq!(times, [120.0, 300.0, 400.0]);
    for r in &rows {
        for learner in 0..2 {
            let at = |k: usize| r[1 + 9 * learner + k].expect("a number");
            let (median, q25, q75, worst) = (at(0), at(1), at(2), at(3));
            assert!(
                q25 <= median && median <= q75 && q75 <= worst && q25 > 0.0,
                "{r:?}"
            );
            assert!(at(4) <= 2.0 && at(6) <= 2.0, "at most the two runs: {r:?}");
        }
    }
    let summary = json(&out.join("lifelong.json"));
    let holds = summary["holds"].as_array().expect("holds");
    assert_eq!(holds.len(), 2, "two learners");
    for learner in holds {
        let by_time = learner.as_array().expect("by time");
        assert_eq!(by_time.len(), 3);
        for (hold, t) in by_time.iter().zip(&times) {
            let runs = hold.as_array().expect("runs");
            assert_eq!(runs.len(), 2);
            for run in runs {
                assert_eq!(run["t_s"].as_f64(), Some(*t));
                assert!(
                    run["oscillation"]["amplitude_m"]
                        .as_f64()
                        .expect("amplitude")
                        >= 0.0
                );
            }
        }
    }
    assert_eq!(summary["limit_cycle_amplitude_m"].as_f64(), Some(0.05));
    // The limit holds each seed at least as well as PD^2-T_2, and settles
    // closer: it is the yardstick below the baseline.
    let limit = summary["limit"].as_array().expect("limit");
    assert_eq!(limit.len(), 2, "one limit hold per run");
    for hold in limit {
        let number = |k: &str| hold[k].as_f64().expect(k);
        assert!(number("ratio") > 0.9 && number("ratio") < 1.0, "{hold}");
        assert!(
            number("settled_rms_m") < number("pd2t2_settled_rms_m"),
            "{hold}"
        );
        assert_eq!(hold["collisions"].as_u64(), Some(0), "{hold}");
    }
    // The learning-on flight lists what its champion guard did, each event
    // inside the flight.
    let on = &summary["learning_on"];
    let seconds = on["seconds"].as_f64().expect("seconds");
    for event in on["guard_events"].as_array().expect("guard_events") {
        let t = event["t_s"].as_f64().expect("t_s");
        assert!((0.0..=seconds).contains(&t), "{event}");
        let code = event["code"].as_str().expect("code");
        assert!(["rolled_back", "guard_reset"].contains(&code), "{event}");
    }
}

#[test]
fn bad_arguments_are_refused_with_a_reason() {
    let o = blimp(&["experiment", "fig9"]);
    assert!(!o.status.success());
    let o = blimp(&["experiment", "fig2", "--runs", "0"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--runs"));
    let o = blimp(&["experiment", "fig3", "--seconds", "0"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--seconds"));
}

/// Into a batch log (stderr not a terminal, as here) progress comes as
/// lines: runs done, share, elapsed, time left, and the finding at the end.
#[test]
fn progress_into_a_log_is_lines_with_runs_done_and_time_left() {
    let dir = fresh_dir("experiment-log");
    write_quick_config(&dir);
    let o = blimp(&[
        "experiment",
        "fig3",
        "--runs",
        "2",
        "--seconds",
        "120",
        "--out",
        dir.join("out").to_str().expect("utf-8"),
        "--cache",
        dir.join("cache").to_str().expect("utf-8"),
        "--config",
        dir.join("quick.toml").to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(
        log.lines().any(
            |l| l.starts_with("fig3: 2/2 runs done, 100% of 240 simulated s, ")
                && l.contains(" elapsed, about ")
        ),
        "{log}"
    );
    assert!(log.contains("fig3: mean policy error"), "{log}");
    // No bar drawing reaches the log.
    assert!(!log.contains('\u{1b}'), "{log}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The fault campaign keeps the configuration of its worst holds, and
/// `blimp learn` with one of them flies that very run again: the same hold
/// ratio as the campaign's row.
#[test]
fn a_fault_campaign_replay_flies_its_worst_run_again() {
    let dir = fresh_dir("faults-replay");
    write_quick_config(&dir);
    let cache = dir.join("cache");
    let out = dir.join("campaign");
    let o = blimp(&[
        "experiment",
        "faults",
        "--runs",
        "4",
        "--seed",
        "20",
        "--seconds",
        "60",
        "--quiet",
        "--out",
        out.to_str().expect("utf-8"),
        "--cache",
        cache.to_str().expect("utf-8"),
        "--config",
        dir.join("quick.toml").to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let faults = json(&out.join("faults.json"));
    let columns: Vec<&str> = faults["columns"]
        .as_array()
        .expect("columns")
        .iter()
        .map(|c| c.as_str().expect("a name"))
        .collect();
    let at = |name: &str| columns.iter().position(|c| *c == name).expect(name);
    let (seed_at, ratio_at) = (at("seed"), at("ratio_to_pd2t2"));
    let mut runs: Vec<(u64, f64)> = faults["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            (
                r[seed_at].as_f64().expect("a seed") as u64,
                r[ratio_at].as_f64().expect("a ratio"),
            )
        })
        .collect();
    runs.sort_by(|a, b| b.1.total_cmp(&a.1));
    // The three worst are kept, the best is not.
    for (seed, _) in &runs[..3] {
        assert!(
            out.join(format!("faults-seed-{seed}.toml")).exists(),
            "{seed}"
        );
    }
    let (best, _) = runs[3];
    assert!(!out.join(format!("faults-seed-{best}.toml")).exists());
    let (worst, ratio) = runs[0];
    let seed = worst.to_string();
    let replay = dir.join("replay");
    let o = blimp(&[
        "learn",
        "--config",
        out.join(format!("faults-seed-{worst}.toml"))
            .to_str()
            .expect("utf-8"),
        "--seed",
        &seed,
        "--seconds",
        "60",
        "--quiet",
        "--out",
        replay.to_str().expect("utf-8"),
        "--cache",
        cache.to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = json(&replay.join("summary.json"));
    let replayed = summary["hold_ratio_to_pd2t2"].as_f64().expect("a ratio");
    assert!(
        (replayed - ratio).abs() <= 1e-9 * ratio,
        "the campaign's run {worst} held {ratio}, its replay {replayed}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The experiments beyond the paper fly `--learner`'s learner on
/// `--config`'s blimp: a lever passed through `--config` is dropped, and
/// the command says so (a fault campaign once came back as the default's,
/// run for run, without a word).
#[test]
fn a_learner_passed_to_a_campaign_through_config_is_named_as_unread() {
    let dir = fresh_dir("faults-unread-learner");
    write_quick_config(&dir);
    let quick = dir.join("quick.toml");
    let lever = dir.join("lever.toml");
    let mut text = std::fs::read_to_string(&quick).expect("read quick.toml");
    text.push_str("[epsilon]\ndecay_s = 77.0\n");
    std::fs::write(&lever, text).expect("write lever.toml");
    let cache = dir.join("cache");
    let campaign = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let mut args = vec![
            "experiment",
            "faults",
            "--runs",
            "1",
            "--seed",
            "20",
            "--seconds",
            "30",
            "--quiet",
            "--out",
            out.to_str().expect("utf-8"),
            "--cache",
            cache.to_str().expect("utf-8"),
        ];
        args.extend_from_slice(extra);
        let o = blimp(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let faults = json(&out.join("faults.json"));
        (
            String::from_utf8_lossy(&o.stderr).into_owned(),
            faults["rows"].clone(),
        )
    };
    let (warned, dropped) = campaign(
        "through-config",
        &["--config", lever.to_str().expect("utf-8")],
    );
    assert!(
        warned.contains("warning: [epsilon] of") && warned.contains("--learner"),
        "{warned}"
    );
    let (quiet, default) = campaign("default", &["--config", quick.to_str().expect("utf-8")]);
    assert!(!quiet.contains("warning"), "{quiet}");
    assert_eq!(dropped, default, "the lever was not flown");
    let (quiet, flown) = campaign(
        "through-learner",
        &[
            "--config",
            quick.to_str().expect("utf-8"),
            "--learner",
            lever.to_str().expect("utf-8"),
        ],
    );
    assert!(!quiet.contains("warning"), "{quiet}");
    assert_ne!(flown, default, "the lever was flown");
    let _ = std::fs::remove_dir_all(&dir);
}
