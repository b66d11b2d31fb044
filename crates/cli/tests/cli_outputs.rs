//! Output folders never overwrite each other: default folders are unique
//! even for runs started in the same second, and an `--out` that already
//! holds files is refused (naming them) unless `--force`.

mod common;

use std::process::{Command, Stdio};

use common::{blimp, fresh_dir};

#[test]
fn runs_started_together_write_to_different_default_folders() {
    let dir = fresh_dir("outputs-default");
    let children: Vec<_> = (0..4)
        .map(|seed| {
            Command::new(env!("CARGO_BIN_EXE_blimp"))
                .args([
                    "sim",
                    "--controller",
                    "constant:0.3",
                    "--seconds",
                    "2",
                    "--seed",
                ])
                .arg(seed.to_string())
                .current_dir(&dir)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("sim starts")
        })
        .collect();
    for child in children {
        let out = child.wait_with_output().expect("sim ends");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let folders: Vec<_> = std::fs::read_dir(dir.join("runs"))
        .expect("runs/")
        .filter_map(Result::ok)
        .collect();
    assert_eq!(folders.len(), 4, "one folder per run: {folders:?}");
    for f in folders {
        assert!(f.path().join("summary.json").exists(), "{:?}", f.path());
    }
}

#[test]
fn an_occupied_out_is_refused_unless_forced() {
    let dir = fresh_dir("outputs-occupied");
    let out = dir.join("run");
    let out_s = out.to_str().expect("utf-8");
    let sim = |extra: &[&str]| {
        let mut args = vec![
            "sim",
            "--controller",
            "constant:0.3",
            "--seconds",
            "2",
            "--out",
            out_s,
        ];
        args.extend_from_slice(extra);
        blimp(&args)
    };
    assert!(sim(&[]).status.success(), "an empty or new folder is fine");
    let before = std::fs::read(out.join("trace.csv")).expect("trace");
    let refused = sim(&["--seed", "9"]);
    assert_eq!(refused.status.code(), Some(64));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("summary.json")
            && stderr.contains("trace.csv")
            && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(out.join("trace.csv")).expect("trace"),
        before,
        "untouched"
    );
    assert!(sim(&["--seed", "9", "--force"]).status.success());
    assert_ne!(
        std::fs::read(out.join("trace.csv")).expect("trace"),
        before,
        "overwritten when forced"
    );
}
