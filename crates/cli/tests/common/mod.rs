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

/// A free UDP port on 127.0.0.1, for loopback link tests.
#[allow(dead_code)] // not every test file needs one
pub fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// `blimp sim-server` on 127.0.0.1:`port` at `speed` times real time,
/// seed 3, for `seconds`, its true state to `truth`, keyed by `key`, with
/// `extra` flags (`--protocol mavlink`, say); its stdout piped, and 300 ms
/// to bind before the test goes on.
#[allow(dead_code)] // not every test file needs one
pub fn sim_server(
    port: u16,
    speed: &str,
    truth: &std::path::Path,
    seconds: &str,
    key: &str,
    extra: &[&str],
) -> std::process::Child {
    let listen = format!("127.0.0.1:{port}");
    let child = Command::new(env!("CARGO_BIN_EXE_blimp"))
        .args(["sim-server", "--listen", &listen, "--speed", speed])
        .args(["--seed", "3", "--seconds", seconds])
        .args(["--truth", truth.to_str().expect("utf-8"), "--key-file", key])
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("sim-server starts");
    std::thread::sleep(std::time::Duration::from_millis(300));
    child
}

/// `blimp fly` over `link` at `speed`, quietly, keyed by `key`, its DP
/// cache in `cache` and its outputs in `out`, with `extra` flags.
#[allow(dead_code)] // not every test file needs one
pub fn fly_over(
    link: &str,
    speed: &str,
    out: &std::path::Path,
    cache: &std::path::Path,
    key: &str,
    extra: &[&str],
) -> Output {
    let mut args = vec![
        "fly",
        "--link",
        link,
        "--speed",
        speed,
        "--quiet",
        "--cache",
        cache.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
        "--key-file",
        key,
    ];
    args.extend_from_slice(extra);
    blimp(&args)
}

/// One row of a served blimp's truth log.
#[allow(dead_code)] // not every test reads every field
pub struct TruthRow {
    pub t_s: f64,
    pub height_m: f64,
    pub command: f64,
    pub failsafe: bool,
    pub collisions: u64,
}

/// Every row of the truth log at `path` (both protocols' servers write it).
#[allow(dead_code)] // not every test file needs one
pub fn truth(path: &std::path::Path) -> Vec<TruthRow> {
    let mut reader = csv::Reader::from_path(path).expect("truth log");
    reader
        .records()
        .map(|r| {
            let r = r.expect("row");
            let num = |i: usize| r[i].parse::<f64>().expect("number");
            TruthRow {
                t_s: num(0),
                height_m: num(1),
                command: num(3),
                failsafe: &r[4] == "1",
                collisions: num(5) as u64,
            }
        })
        .collect()
}

/// What a served flight did while a controller commanded it.
#[allow(dead_code)] // not every test file needs one
pub struct Commanded {
    /// Index of the last row not in failsafe.
    pub end: usize,
    /// Rows up to it that were not in failsafe.
    pub commanded: usize,
    /// True RMS distance from the 2 m target over the 60 s up to it, metres.
    pub hold_rms_m: f64,
}

/// [`Commanded`] of a truth log (panics if no row was ever commanded).
#[allow(dead_code)] // not every test file needs one
pub fn commanded(rows: &[TruthRow]) -> Commanded {
    let end = rows
        .iter()
        .rposition(|r| !r.failsafe)
        .expect("commanded rows");
    let commanded = rows[..=end].iter().filter(|r| !r.failsafe).count();
    let t_end = rows[end].t_s;
    let hold: Vec<f64> = rows
        .iter()
        .filter(|r| r.t_s > t_end - 60.0 && r.t_s <= t_end)
        .map(|r| (r.height_m - 2.0).powi(2))
        .collect();
    Commanded {
        end,
        commanded,
        hold_rms_m: (hold.iter().sum::<f64>() / hold.len() as f64).sqrt(),
    }
}
