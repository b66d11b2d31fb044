//! What every CLI test needs: run the binary, get a fresh folder.

use std::path::PathBuf;
use std::process::{Command, Output};

/// Run `blimp` with `args` and collect its output.
pub fn blimp(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_blimp"))
        .args(args)
        .output()
        .expect("the blimp binary runs")
}

/// An empty folder for this test process, named `name`.
#[allow(dead_code)] // not every test file needs one
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("blimp-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Write `dir/quick.toml`: a coarse DP grid, which keeps CLI tests quick
/// (the DP is only the yardstick of the policy error there).
#[allow(dead_code)] // not every test file needs one
pub fn write_quick_config(dir: &std::path::Path) {
    std::fs::write(
        dir.join("quick.toml"),
        "[dp]\nd_step_m = 0.2\nv_step_mps = 0.05\naction_count = 17\n",
    )
    .expect("write quick.toml");
}

/// A new link key in `dir/link.key` (by `blimp keygen`), for both ends of
/// a loopback link; returns its path as text.
#[allow(dead_code)] // not every test file needs one
pub fn write_key(dir: &std::path::Path) -> String {
    let path = dir.join("link.key");
    if !path.exists() {
        let o = blimp(&["keygen", "--out", path.to_str().expect("utf-8")]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    path.to_str().expect("utf-8").to_string()
}
