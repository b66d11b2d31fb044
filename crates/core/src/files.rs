//! Reading files whose size is not ours to trust (configurations, models,
//! checkpoints, keys): at most a stated number of bytes; and writing files
//! other runs read back, atomically.

use std::io::Read;
use std::io::Write as _;
use std::path::Path;

/// Read a whole file of at most `max_bytes`: a longer one (or `/dev/zero`)
/// is refused with `InvalidData` after reading one byte past the bound,
/// instead of filling the memory.
pub fn read_capped(path: &Path, max_bytes: u64) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("longer than {max_bytes} bytes, more than such a file can be"),
        ));
    }
    Ok(bytes)
}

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
    let mut builder = tempfile::Builder::new();
    builder.prefix(".blimp-").suffix(".tmp");
    // A temporary file is the owner's alone by default; the file it becomes
    // gets what `File::create` gives (0o666 less the umask), so that a DP
    // cache or a shard shared by a group stays readable to it.
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
    let mut temporary = builder.tempfile_in(dir)?;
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
    fn a_file_longer_than_the_bound_is_refused_and_one_at_it_is_read() {
        let path = std::env::temp_dir().join(format!("blimp-capped-{}", std::process::id()));
        std::fs::write(&path, b"0123456789").expect("write");
        assert_eq!(read_capped(&path, 10).expect("at the bound"), b"0123456789");
        let e = read_capped(&path, 9).expect_err("past the bound");
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        let _ = std::fs::remove_file(&path);
        #[cfg(target_os = "linux")]
        assert!(read_capped(Path::new("/dev/zero"), 1 << 20).is_err());
    }
}
