//! Writing files that other runs read back (DP cache, learned models).

use std::io::Write;
use std::path::Path;

/// Write `bytes` to `path` so that a reader never sees a half-written file:
/// write a temporary file beside it, sync it to disk, then rename it over
/// `path` (a rename within one directory is atomic).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let temporary = path.with_extension("tmp");
    let mut file = std::fs::File::create(&temporary)?;
    file.write_all(bytes)?;
    file.sync_all()?;
    std::fs::rename(&temporary, path)
}
