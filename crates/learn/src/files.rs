//! Writing files that other runs read back (DP cache, learned models,
//! checkpoints), safely when several processes write the same file at once;
//! and reading them back with a bound on their size.

/// The longest configuration file read, bytes: the whole documented
/// configuration (`blimp config`) is about 15 kB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// The longest model or checkpoint file read, bytes: a model at the largest
/// budget (10,000 samples) is about 1 MB of JSON (about 90 bytes a sample),
/// a checkpoint a little more.
pub const MAX_MODEL_BYTES: u64 = 64 << 20;

/// The field in which a checked JSON file carries the SHA-256 of the rest.
pub const DIGEST_FIELD: &str = "sha256";

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest as _;
    hex::encode(sha2::Sha256::digest(bytes))
}

/// The JSON text of `value` (an object) with [`DIGEST_FIELD`] appended as
/// its last field: the SHA-256 of the exact text without it. Any changed,
/// added or missing byte then fails [`split_digest`], also one that would
/// leave every value the same (a digit beyond a float's precision).
pub fn with_digest(value: &serde_json::Value) -> Vec<u8> {
    let text = value.to_string();
    let digest = sha256_hex(text.as_bytes());
    let mut out = text.into_bytes();
    if out.last() == Some(&b'}') {
        out.pop();
        if out.len() > 1 {
            out.push(b',');
        }
        out.extend_from_slice(format!("\"{DIGEST_FIELD}\":\"{digest}\"}}").as_bytes());
    }
    out
}

/// What [`split_digest`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DigestCheck {
    /// The digest matches the rest of the file.
    Valid,
    /// No digest (a file from before digests, or its field damaged).
    Missing,
    /// The file changed since it was written.
    Mismatch,
}

/// Check the digest [`with_digest`] wrote and return the text it covers
/// (the file without it, to be parsed), or the whole file when it has none.
pub fn split_digest(bytes: &[u8]) -> (DigestCheck, std::borrow::Cow<'_, [u8]>) {
    // `"sha256":"` + 64 hex digits + `"}` closes a checked file.
    let marker = format!("\"{DIGEST_FIELD}\":\"");
    let tail = marker.len() + 64 + 2;
    if bytes.len() < tail + 1 || !bytes.ends_with(b"\"}") {
        return (DigestCheck::Missing, bytes.into());
    }
    let at = bytes.len() - tail;
    let stored = &bytes[at + marker.len()..bytes.len() - 2];
    if &bytes[at..at + marker.len()] != marker.as_bytes()
        || !stored.iter().all(|b| b.is_ascii_hexdigit())
    {
        return (DigestCheck::Missing, bytes.into());
    }
    let mut covered = match bytes[at - 1] {
        b',' => bytes[..at - 1].to_vec(),
        b'{' => bytes[..at].to_vec(),
        _ => return (DigestCheck::Missing, bytes.into()),
    };
    covered.push(b'}');
    let check = if sha256_hex(&covered).as_bytes() == stored {
        DigestCheck::Valid
    } else {
        DigestCheck::Mismatch
    };
    (check, covered.into())
}

pub use blimp_core::files::read_capped;

pub use blimp_core::files::write_atomically;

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
