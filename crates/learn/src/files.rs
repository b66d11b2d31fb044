//! Writing files that other runs read back (DP cache, learned models,
//! checkpoints), safely when several processes write the same file at once.

use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` so that a reader never sees a half-written file
/// and concurrent writers never clash: write a temporary file with a unique
/// name beside it (`tempfile` picks the name and creates it exclusively),
/// sync it to disk, rename it over `path` (atomic within one folder), and
/// sync the folder so the rename itself survives a power cut. Of several
/// processes writing the same entry, the last rename wins and every reader
/// sees one whole file; no temporary file is left behind, also on error.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut temporary = tempfile::Builder::new()
        .prefix(".blimp-")
        .suffix(".tmp")
        .tempfile_in(dir)?;
    temporary.write_all(bytes)?;
    temporary.as_file().sync_all()?;
    temporary.persist(path).map_err(|e| e.error)?;
    sync_folder(dir)
}

/// Make a rename in `dir` durable (Unix: fsync the folder; elsewhere a
/// folder cannot be opened for syncing and the rename is as durable as the
/// file system makes it).
fn sync_folder(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::fs::File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concurrent_writers_leave_one_whole_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("blimp-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("entry.json");
        // Eight writers, each a distinct whole content of 256 KiB.
        let contents: Vec<Vec<u8>> = (0..8u8).map(|k| vec![b'a' + k; 1 << 18]).collect();
        std::thread::scope(|s| {
            for bytes in &contents {
                let path = &path;
                s.spawn(move || {
                    for _ in 0..5 {
                        write_atomically(path, bytes).expect("write");
                    }
                });
            }
        });
        let written = std::fs::read(&path).expect("read");
        assert!(contents.contains(&written), "a whole file of one writer");
        let names: Vec<String> = std::fs::read_dir(&dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["entry.json"], "no temporary left");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("blimp-files-fail-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("occupied")).expect("dir");
        // Renaming a file over a non-empty folder fails.
        std::fs::write(dir.join("occupied").join("x"), b"x").expect("write");
        assert!(write_atomically(&dir.join("occupied"), b"data").is_err());
        let names: Vec<String> = std::fs::read_dir(&dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["occupied"], "no temporary left");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
