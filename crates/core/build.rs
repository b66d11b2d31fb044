//! Records the commit this build was made from as `BLIMP_COMMIT` (with
//! `-dirty` when tracked files differ from it), for the
//! provenance every output file carries (`blimp_core::provenance`). A build
//! outside a git checkout (an unpacked source archive) takes
//! `$BLIMP_COMMIT` if set, else "unknown".

use std::path::{Path, PathBuf};
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-env-changed=BLIMP_COMMIT");
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let git_dir = manifest.join("../../.git");
    // Rebuild when HEAD moves (a checkout, a commit, a gc's packed refs)
    // or the index changes (the work tree marked dirty or clean again).
    watch(&git_dir.join("HEAD"));
    watch(&git_dir.join("index"));
    watch(&git_dir.join("packed-refs"));
    if let Ok(head) = std::fs::read_to_string(git_dir.join("HEAD")) {
        if let Some(reference) = head.trim().strip_prefix("ref: ") {
            watch(&git_dir.join(reference));
        }
    }
    let commit = std::env::var("BLIMP_COMMIT")
        .ok()
        .filter(|c| !c.trim().is_empty())
        .or_else(|| git_commit(&manifest))
        .unwrap_or_else(|| "unknown".to_string());
    let suffix = if has_uncommitted_changes(&manifest) {
        "-dirty"
    } else {
        ""
    };
    println!("cargo:rustc-env=BLIMP_COMMIT={}{suffix}", commit.trim());
}

fn watch(path: &Path) {
    if path.exists() {
        println!("cargo:rerun-if-changed={}", path.display());
    }
}

/// The short hash of HEAD, if `dir` is in a git checkout and git runs.
fn git_commit(dir: &Path) -> Option<String> {
    let out = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(dir)
        .output()
        .ok()?;
    let hash = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !hash.trim().is_empty()).then(|| hash.trim().to_string())
}

/// Whether tracked files differ from HEAD (what `git describe --dirty` marks).
fn has_uncommitted_changes(dir: &Path) -> bool {
    Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .current_dir(dir)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .is_some_and(|o| !o.stdout.is_empty())
}
