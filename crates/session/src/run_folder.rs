//! A run's output folder as one unit: made for the run, described by what
//! made it (`config.toml`, `command.txt`), and taken back if the command
//! fails before it has results, so that a failed command leaves nothing a
//! rerun would find in its way.

use std::collections::HashSet;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

use anyhow::Context as _;

use crate::config::Config;

/// The output folder of one command. Dropped without [`RunFolder::keep`],
/// it removes what this command added: the folder itself if the command
/// made it, else only the entries that were not there before (an
/// `--out DIR --force` keeps whatever DIR held).
#[derive(Debug)]
pub struct RunFolder {
    path: PathBuf,
    made_here: bool,
    /// The folders above it that were made for it (`runs/`, or the parents
    /// of a new `--out`), deepest first: a failed command leaves none.
    parents_made: Vec<PathBuf>,
    held_before: HashSet<OsString>,
    kept: bool,
}

impl RunFolder {
    /// The folder of [`crate::outputs::output_folder`] (`--out` if given,
    /// refused if it holds files without `force`; else a new
    /// `runs/<prefix>-<unix time>`), to be taken back on failure.
    pub fn create(prefix: &str, out: Option<&Path>, force: bool) -> anyhow::Result<RunFolder> {
        let existed = out.is_some_and(Path::exists);
        let held_before = match out {
            Some(dir) if existed => entries(dir),
            _ => HashSet::new(),
        };
        let planned = out.map_or_else(
            || Path::new(crate::outputs::DEFAULT_RUNS_DIR).join(prefix),
            Path::to_path_buf,
        );
        let parents_made: Vec<PathBuf> = planned
            .ancestors()
            .skip(1)
            .filter(|dir| !dir.as_os_str().is_empty() && !dir.exists())
            .map(Path::to_path_buf)
            .collect();
        let path = crate::outputs::output_folder(prefix, out, force)?;
        Ok(RunFolder {
            path,
            made_here: !existed,
            parents_made,
            held_before,
            kept: false,
        })
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The run has results (or logs worth keeping): keep the folder
    /// whatever happens next.
    pub fn keep(&mut self) {
        self.kept = true;
    }

    /// Write `config.toml` (the effective configuration, every field, as
    /// `blimp config` prints it: `--config DIR/config.toml` runs the same
    /// settings again) and `command.txt` (the command line, quoted for a
    /// POSIX shell).
    /// A command whose runs take their settings from elsewhere (a merge
    /// reads its slices') passes no `config`.
    pub fn describe(&self, config: Option<&Config>, command_line: &[String]) -> anyhow::Result<()> {
        if let Some(config) = config {
            let toml = config.documented_toml()?;
            let path = self.path.join("config.toml");
            blimp_core::files::write_atomically(&path, toml.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
        let line = command_line
            .iter()
            .map(|word| shell_quoted(word))
            .collect::<Vec<_>>()
            .join(" ");
        let path = self.path.join("command.txt");
        blimp_core::files::write_atomically(&path, format!("{line}\n").as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }
}

impl Drop for RunFolder {
    fn drop(&mut self) {
        if self.kept {
            return;
        }
        // Best effort: a folder that cannot be cleaned is left as it is,
        // and the command's own error is what the user hears about.
        if self.made_here {
            let _ = std::fs::remove_dir_all(&self.path);
            // `remove_dir` takes only an empty folder: one another run
            // has written into since is left alone.
            for parent in &self.parents_made {
                let _ = std::fs::remove_dir(parent);
            }
            return;
        }
        for name in entries(&self.path).difference(&self.held_before) {
            let entry = self.path.join(name);
            let _ = if entry.is_dir() {
                std::fs::remove_dir_all(&entry)
            } else {
                std::fs::remove_file(&entry)
            };
        }
    }
}

fn entries(dir: &Path) -> HashSet<OsString> {
    std::fs::read_dir(dir)
        .map(|list| list.filter_map(Result::ok).map(|e| e.file_name()).collect())
        .unwrap_or_default()
}

/// `word` as a POSIX shell reads it back: bare when it holds only safe
/// characters, else in single quotes (a quote inside as `'\''`).
pub fn shell_quoted(word: &str) -> String {
    let safe = |c: char| c.is_ascii_alphanumeric() || "-_./:=,+@%".contains(c);
    if !word.is_empty() && word.chars().all(safe) {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_run_takes_back_the_folder_it_made() {
        let root = tempfile::tempdir().expect("temp");
        let dir = root.path().join("new");
        {
            let run = RunFolder::create("x", Some(&dir), false).expect("made");
            std::fs::write(run.path().join("trace.csv"), "t_s\n").expect("written");
        }
        assert!(!dir.exists(), "the failed run's folder is gone");
        {
            let mut run = RunFolder::create("x", Some(&dir), false).expect("made");
            run.keep();
        }
        assert!(dir.exists(), "a kept folder stays");
    }

    #[test]
    fn a_failed_run_takes_back_the_parents_it_made_and_only_those() {
        let root = tempfile::tempdir().expect("temp");
        let dir = root.path().join("a").join("b").join("new");
        drop(RunFolder::create("x", Some(&dir), false).expect("made"));
        assert_eq!(entries(root.path()), HashSet::new(), "no parent is left");
        // A parent another run has written into since stays.
        let run = RunFolder::create("x", Some(&dir), false).expect("made");
        std::fs::write(root.path().join("a").join("other.csv"), "t_s\n").expect("written");
        drop(run);
        assert!(!root.path().join("a").join("b").exists());
        assert!(root.path().join("a").join("other.csv").exists());
    }

    #[test]
    fn a_failed_forced_run_removes_only_what_it_added() {
        let root = tempfile::tempdir().expect("temp");
        std::fs::write(root.path().join("mine.txt"), "keep me").expect("written");
        {
            let run = RunFolder::create("x", Some(root.path()), true).expect("forced");
            std::fs::write(run.path().join("trace.csv"), "t_s\n").expect("written");
            std::fs::create_dir(run.path().join("seed-1")).expect("made");
        }
        let left: Vec<_> = entries(root.path()).into_iter().collect();
        assert_eq!(left, [OsString::from("mine.txt")]);
    }

    #[test]
    fn a_command_line_is_quoted_for_the_shell() {
        assert_eq!(shell_quoted("--seconds"), "--seconds");
        assert_eq!(shell_quoted("runs/a b"), "'runs/a b'");
        assert_eq!(shell_quoted("it's"), r"'it'\''s'");
        assert_eq!(shell_quoted(""), "''");
    }
}
