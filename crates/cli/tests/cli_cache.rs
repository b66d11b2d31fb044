//! The shared DP cache under concurrent use: several processes solving the
//! same entry at once (two `blimp learn` runs started together on a fresh
//! machine) must leave one valid file and no temporary. Before, every writer
//! used the same `<name>.tmp`, so two could interleave or rename each
//! other's half-written file.

mod common;

use std::process::Command;

use common::{blimp, fresh_dir, write_quick_config};

#[test]
fn four_processes_filling_one_dp_cache_entry_leave_one_valid_file() {
    let dir = fresh_dir("cache-race");
    write_quick_config(&dir);
    let cache = dir.join("cache");
    let running: Vec<_> = (0..4)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_blimp"))
                .args([
                    "baseline",
                    "dp",
                    "--cache",
                    cache.to_str().expect("utf-8"),
                    "--out",
                    dir.join(format!("race-{k}")).to_str().expect("utf-8"),
                    "--config",
                    dir.join("quick.toml").to_str().expect("utf-8"),
                ])
                .spawn()
                .expect("spawn")
        })
        .collect();
    for mut child in running {
        assert!(child.wait().expect("wait").success());
    }
    let names: Vec<String> = std::fs::read_dir(&cache)
        .expect("cache folder")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 1, "one entry, no temporary: {names:?}");
    assert!(names[0].starts_with("dp-") && names[0].ends_with(".json"));
    // The entry is whole JSON with its key and values.
    let entry: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cache.join(&names[0])).expect("read"))
            .expect("the entry is whole JSON");
    assert!(entry["key"].is_object());
    assert!(entry["values"].as_array().is_some_and(|v| !v.is_empty()));
    let o = blimp(&[
        "baseline",
        "dp",
        "--cache",
        cache.to_str().expect("utf-8"),
        "--out",
        dir.join("after").to_str().expect("utf-8"),
        "--config",
        dir.join("quick.toml").to_str().expect("utf-8"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}
