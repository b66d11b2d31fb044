//! Experiments cut into slices (`--shard K/N`) and merged back
//! (`blimp experiment merge`): the merge writes the rows the unsharded run
//! writes, and refuses slices that do not make one experiment, naming why.

mod common;

use std::path::{Path, PathBuf};

use common::{blimp, fresh_dir, write_quick_config};

fn text(path: &Path) -> String {
    path.to_str().expect("utf-8").to_string()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).expect("read json")).expect("valid json")
}

/// `blimp experiment NAME --runs 3 --seconds 120 --config quick.toml` into
/// `out`, with `more` flags (a `--runs`, `--seconds` or `--config` among
/// them replaces the default's).
fn experiment(dir: &Path, name: &str, out: &Path, more: &[&str]) -> std::process::Output {
    let quick = text(&dir.join("quick.toml"));
    let defaults = [
        ("--runs", "3"),
        ("--seconds", "120"),
        ("--config", quick.as_str()),
    ];
    let mut args = vec![
        "experiment".to_string(),
        name.into(),
        "--jobs".into(),
        "2".into(),
        "--quiet".into(),
        "--force".into(),
        "--out".into(),
        text(out),
        "--cache".into(),
        text(&dir.join("cache")),
    ];
    for (flag, value) in defaults {
        if !more.contains(&flag) {
            args.extend([flag.to_string(), value.to_string()]);
        }
    }
    args.extend(more.iter().map(|s| s.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    blimp(&args)
}

fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn refused(o: &std::process::Output, says: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "accepted; expected: {says}");
    assert!(err.contains(says), "expected `{says}` in: {err}");
}

fn merge(dirs: &[&PathBuf], out: &Path) -> std::process::Output {
    let mut args = vec!["experiment".to_string(), "merge".into()];
    args.extend(dirs.iter().map(|d| text(d)));
    args.extend([
        "--quiet".into(),
        "--force".into(),
        "--out".into(),
        text(out),
    ]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    blimp(&args)
}

/// Every field of NAME.json but the wall time (which no two runs share).
fn without_wall_time(mut v: serde_json::Value) -> serde_json::Value {
    v.as_object_mut().expect("object").remove("wall_seconds");
    v
}

#[test]
fn three_slices_of_fig2_fig3_and_fig6_merge_to_the_unsharded_outputs() {
    let dir = fresh_dir("shard");
    write_quick_config(&dir);
    let whole = dir.join("whole");
    let slices: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("slice-{k}"))).collect();
    for name in ["fig2", "fig3", "fig6"] {
        ok(&experiment(&dir, name, &whole, &[]));
        for (k, slice) in slices.iter().enumerate() {
            let shard = format!("{}/3", k + 1);
            ok(&experiment(&dir, name, slice, &["--shard", &shard]));
            // A slice writes its runs, not the figure.
            assert!(slice.join(format!("{name}.shard.json")).exists());
            assert!(!slice.join(format!("{name}.json")).exists());
        }
    }
    let merged = dir.join("merged");
    ok(&merge(&slices.iter().collect::<Vec<_>>(), &merged));
    for name in ["fig2", "fig3", "fig6"] {
        let a = json(&whole.join(format!("{name}.json")));
        let b = json(&merged.join(format!("{name}.json")));
        assert_eq!(a["rows"], b["rows"], "{name} rows");
        assert_eq!(without_wall_time(a), without_wall_time(b), "{name}");
        assert_eq!(
            std::fs::read(whole.join(format!("{name}.csv"))).expect("csv"),
            std::fs::read(merged.join(format!("{name}.csv"))).expect("csv"),
            "{name}.csv"
        );
        for ending in ["png", "svg"] {
            assert!(
                merged.join(format!("{name}.{ending}")).exists(),
                "{name}.{ending}"
            );
        }
    }

    // The refusals on fig3's slices alone.
    let slices: Vec<PathBuf> = slices
        .iter()
        .enumerate()
        .map(|(k, slice)| {
            let only = dir.join(format!("fig3-slice-{}", k + 1));
            std::fs::create_dir_all(&only).expect("dir");
            std::fs::copy(slice.join("fig3.shard.json"), only.join("fig3.shard.json"))
                .expect("copy");
            only
        })
        .collect();
    ok(&merge(&slices.iter().collect::<Vec<_>>(), &dir.join("m0")));
    // An incomplete set: the missing slice is named; bad input data exits 65.
    let o = merge(&[&slices[0], &slices[1]], &dir.join("m1"));
    refused(&o, "shard(s) 3/3 missing");
    assert_eq!(o.status.code(), Some(65));
    // A slice given twice.
    refused(
        &merge(
            &[&slices[0], &slices[0], &slices[1], &slices[2]],
            &dir.join("m2"),
        ),
        "given twice",
    );
    // A slice of other settings: the differing setting is named.
    let other = dir.join("other-seconds");
    ok(&experiment(
        &dir,
        "fig3",
        &other,
        &["--shard", "1/3", "--seconds", "60"],
    ));
    refused(
        &merge(&[&other, &slices[1], &slices[2]], &dir.join("m3")),
        "settings.seconds: 60.0 vs 120.0",
    );
    // A slice of another configuration.
    std::fs::write(
        dir.join("other.toml"),
        "[dp]\nd_step_m = 0.2\nv_step_mps = 0.05\naction_count = 17\n[flight]\ntarget_m = 1.8\n",
    )
    .expect("write other.toml");
    let other_config = dir.join("other-config");
    ok(&experiment(
        &dir,
        "fig3",
        &other_config,
        &["--shard", "2/3", "--config", &text(&dir.join("other.toml"))],
    ));
    refused(
        &merge(&[&slices[0], &other_config, &slices[2]], &dir.join("m4")),
        "settings.config.flight.target_m",
    );
    // A slice cut another way.
    let two_way = dir.join("two-way");
    ok(&experiment(&dir, "fig3", &two_way, &["--shard", "2/2"]));
    refused(
        &merge(&[&slices[0], &two_way], &dir.join("m5")),
        "the number of shards: 3 vs 2",
    );
    // A run taken out of its slice, and a run copied into another.
    let tampered = dir.join("tampered");
    std::fs::create_dir_all(&tampered).expect("dir");
    let mut file = json(&slices[1].join("fig3.shard.json"));
    let run = file["runs"][0].clone();
    file["runs"] = serde_json::json!([]);
    std::fs::write(tampered.join("fig3.shard.json"), file.to_string()).expect("write");
    refused(
        &merge(&[&slices[0], &tampered, &slices[2]], &dir.join("m6")),
        "run(s) 1 (seeds 1) of 3 missing",
    );
    file["runs"] = serde_json::json!([run.clone(), run]);
    std::fs::write(tampered.join("fig3.shard.json"), file.to_string()).expect("write");
    refused(
        &merge(&[&slices[0], &tampered, &slices[2]], &dir.join("m7")),
        "run(s) 1 (seeds 1) are given twice",
    );
    // A slice built from another commit.
    let mut file = json(&slices[1].join("fig3.shard.json"));
    file["commit"] = serde_json::json!("0123456789ab");
    std::fs::write(tampered.join("fig3.shard.json"), file.to_string()).expect("write");
    refused(
        &merge(&[&slices[0], &tampered, &slices[2]], &dir.join("m7b")),
        "vs `0123456789ab`",
    );
    // A file that is not a shard, and a folder without one.
    std::fs::write(
        tampered.join("fig3.shard.json"),
        "{\"format\": \"something else\"}",
    )
    .expect("write");
    refused(
        &merge(&[&slices[0], &tampered, &slices[2]], &dir.join("m8")),
        "is `something else` version 0",
    );
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("dir");
    refused(
        &merge(&[&empty], &dir.join("m9")),
        "no *.shard.json file in",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_study_over_seeds_merges_from_its_slices() {
    let dir = fresh_dir("shard-study");
    write_quick_config(&dir);
    let study = |out: &Path, shard: Option<&str>| {
        let mut args = vec![
            "learn".to_string(),
            "--seeds".into(),
            "3".into(),
            "--seed".into(),
            "5".into(),
            "--seconds".into(),
            "60".into(),
            "--hold-seconds".into(),
            "30".into(),
            "--quiet".into(),
            "--out".into(),
            text(out),
            "--cache".into(),
            text(&dir.join("cache")),
            "--config".into(),
            text(&dir.join("quick.toml")),
        ];
        if let Some(s) = shard {
            args.extend(["--shard".into(), s.into()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        blimp(&args)
    };
    ok(&study(&dir.join("whole"), None));
    let slices: Vec<PathBuf> = (1..=2).map(|k| dir.join(format!("slice-{k}"))).collect();
    ok(&study(&slices[0], Some("1/2")));
    ok(&study(&slices[1], Some("2/2")));
    let merged = dir.join("merged");
    ok(&merge(&slices.iter().collect::<Vec<_>>(), &merged));
    // Timing is the only thing two runs of a seed do not share.
    let untimed = |mut v: serde_json::Value| {
        for seed in v["per_seed"].as_array_mut().expect("per_seed") {
            seed.as_object_mut()
                .expect("seed")
                .remove("decision_p99_ms");
        }
        v
    };
    assert_eq!(
        untimed(json(&dir.join("whole/seeds.json"))),
        untimed(json(&merged.join("seeds.json")))
    );
    for seed in 5..8 {
        assert!(merged.join(format!("seed-{seed}/summary.json")).exists());
    }
    refused(
        &merge(&[&slices[1]], &dir.join("m1")),
        "shard(s) 1/2 missing",
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shards_that_cannot_work_are_refused_with_a_reason() {
    for bad in ["0/3", "4/3", "3", "a/3"] {
        let o = blimp(&["experiment", "fig3", "--shard", bad]);
        refused(&o, "--shard wants K/N with 1 <= K <= N");
    }
    refused(
        &blimp(&["learn", "--shard", "1/2"]),
        "give --seeds K (K > 1) too",
    );
    refused(&blimp(&["experiment", "merge"]), "wants the --out folders");
    refused(
        &blimp(&["experiment", "fig3", "somewhere"]),
        "only `blimp experiment merge` takes folders",
    );
}

/// Every JSON and CSV file of `dir` and its `default-learner` folder.
fn outputs(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for sub in [dir.to_path_buf(), dir.join("default-learner")] {
        for entry in std::fs::read_dir(&sub).expect("folder") {
            let path = entry.expect("entry").path();
            let name = path
                .file_name()
                .expect("name")
                .to_string_lossy()
                .into_owned();
            if (name.ends_with(".json") || name.ends_with(".csv")) && !name.contains(".shard.") {
                found.push(path.strip_prefix(dir).expect("inside").to_path_buf());
            }
        }
    }
    found.sort();
    found
}

#[test]
fn every_experiment_of_all_merges_from_two_slices_with_its_report() {
    let dir = fresh_dir("shard-all");
    write_quick_config(&dir);
    let all = |out: &Path, shard: Option<&str>| {
        let mut more = vec!["--runs", "2"];
        if let Some(s) = shard {
            more.extend(["--shard", s]);
        }
        experiment(&dir, "all", out, &more)
    };
    let whole = dir.join("whole");
    ok(&all(&whole, None));
    let slices: Vec<PathBuf> = (1..=2).map(|k| dir.join(format!("slice-{k}"))).collect();
    ok(&all(&slices[0], Some("1/2")));
    ok(&all(&slices[1], Some("2/2")));
    assert!(
        !slices[0].join("report.md").exists(),
        "a slice has no report"
    );
    let merged = dir.join("merged");
    let mut args = vec!["experiment".to_string(), "merge".into()];
    args.extend(slices.iter().map(|d| text(d)));
    args.extend(
        [
            "--quiet",
            "--out",
            &text(&merged),
            "--cache",
            &text(&dir.join("cache")),
        ]
        .map(String::from),
    );
    ok(&blimp(&args.iter().map(String::as_str).collect::<Vec<_>>()));
    let files = outputs(&whole);
    assert_eq!(files, outputs(&merged));
    assert!(files.len() >= 20, "{files:?}");
    for file in &files {
        let (a, b) = (whole.join(file), merged.join(file));
        if file.extension().is_some_and(|e| e == "json") {
            assert_eq!(
                without_wall_time(json(&a)),
                without_wall_time(json(&b)),
                "{file:?}"
            );
        } else {
            assert_eq!(
                std::fs::read(&a).expect("csv"),
                std::fs::read(&b).expect("csv"),
                "{file:?}"
            );
        }
    }
    // The report says the same but for wall times.
    let untimed = |path: PathBuf| -> Vec<String> {
        std::fs::read_to_string(path)
            .expect("report.md")
            .lines()
            .filter(|l| !l.contains("wall time") && !l.starts_with('|'))
            .map(String::from)
            .collect()
    };
    assert_eq!(
        untimed(whole.join("report.md")),
        untimed(merged.join("report.md"))
    );
    let _ = std::fs::remove_dir_all(&dir);
}
