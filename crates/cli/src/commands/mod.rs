//! One module per subcommand.

pub mod baseline;
pub mod bench;
pub mod config;
pub mod eval;
pub mod experiment;
pub mod fly;
pub mod keys;
pub mod learn;
pub mod signals;
pub mod sim;
pub mod sim_server;

use std::path::{Path, PathBuf};

use anyhow::Context as _;

/// Most existing names listed when an `--out` folder is refused.
const LISTED: usize = 5;

/// The folder a command writes to, created: `--out` if given, refused if
/// it already holds anything unless `--force` (which then lets its files be
/// overwritten); else a new `runs/<prefix>-<unix time>` (with `-2`, `-3`,
/// ... when that exists), made with one `create_dir`, which fails if the
/// folder exists: two runs started in the same second get two folders.
pub fn output_folder(prefix: &str, output: &crate::cli::OutputArgs) -> anyhow::Result<PathBuf> {
    let force = output.force;
    if let Some(dir) = output.out.as_deref() {
        let held: Vec<String> = match std::fs::read_dir(dir) {
            Ok(entries) => entries
                .filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect(),
            Err(_) => Vec::new(),
        };
        if !held.is_empty() && !force {
            let mut names = held.clone();
            names.sort();
            let more = names.len().saturating_sub(LISTED);
            names.truncate(LISTED);
            return crate::exit::usage(format!(
                "--out {} already holds {} ({}{}): pass --force to write over them, or choose another folder",
                dir.display(),
                if held.len() == 1 { "a file".to_string() } else { format!("{} files", held.len()) },
                names.join(", "),
                if more > 0 { format!(" and {more} more") } else { String::new() },
            ));
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        return Ok(dir.to_path_buf());
    }
    let runs = Path::new("runs");
    std::fs::create_dir_all(runs).with_context(|| format!("cannot create {}", runs.display()))?;
    let seconds = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    for n in 1..=1000u32 {
        let name = if n == 1 {
            format!("{prefix}-{seconds}")
        } else {
            format!("{prefix}-{seconds}-{n}")
        };
        let dir = runs.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", dir.display())),
        }
    }
    anyhow::bail!("1000 folders runs/{prefix}-{seconds}-N exist already: pass --out")
}
