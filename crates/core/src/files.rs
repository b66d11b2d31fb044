//! Reading files whose size is not ours to trust (configurations, models,
//! checkpoints, keys): at most a stated number of bytes.

use std::io::Read;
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
