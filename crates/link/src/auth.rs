//! Who may speak on the link: the pre-shared key, the nonces of a session,
//! and the message authentication code on every line of protocol version 2.
//!
//! The MAC is HMAC-SHA-256 truncated to 128 bits (RFC 4868's
//! HMAC-SHA-256-128, as IPsec uses it), from the RustCrypto `hmac` and
//! `sha2` crates. Why this one: it is a standard MAC with a standard
//! truncation, an Arduino-class gondola has it in a maintained library
//! (rweather's Crypto: SHA256 and its HMAC), and it is cheap enough there:
//! about 20 lines a second each way, four SHA-256 blocks per line.
//!
//! Every key is derived from the pre-shared key with a label (domain
//! separation), and each direction has its own, so a line can neither be
//! replayed into another session nor reflected back to its sender:
//!
//! * the hello keys (one per direction) authenticate `CH` and `HI`;
//! * a session's keys are `HMAC(K, label || controller nonce || gondola
//!   nonce)`, one per direction: both sides contribute a fresh 128-bit
//!   nonce, so neither can be made to reuse an old session.

use std::path::{Path, PathBuf};

use hmac::{Hmac, Mac as _};
use sha2::Sha256;

/// Bytes of the pre-shared key (256 bits, the output size of SHA-256: a
/// longer HMAC key adds nothing, a shorter one is weaker than the MAC).
pub const KEY_BYTES: usize = 32;
/// Bytes of a nonce (128 bits: a collision between random nonces is
/// negligible over any number of sessions a blimp will fly).
pub const NONCE_BYTES: usize = 16;
/// Bytes of the truncated MAC on every line (RFC 4868: 128 of SHA-256's 256).
pub const TAG_BYTES: usize = 16;
/// The environment variable that may hold the key, as hex.
pub const KEY_ENV: &str = "BLIMP_LINK_KEY";
/// The longest key file read: 64 hex digits and a newline, with room for a
/// CRLF or a trailing comment line; anything longer is not a key file.
const KEY_FILE_MAX_BYTES: u64 = 1024;

type HmacSha256 = Hmac<Sha256>;

/// Why a key could not be had.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KeyError {
    /// The key file could not be read.
    #[error("cannot read the link key file {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The key file is readable by others.
    #[error(
        "the link key file {path} can be read by other users (mode {mode:o}): `chmod 600 {path}`"
    )]
    Permissions {
        /// The file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// The text is not a key.
    #[error("{source_name} is not a link key: {reason} (`blimp keygen` writes one)")]
    Format {
        /// Where the text came from.
        source_name: String,
        /// What is wrong.
        reason: String,
    },
    /// The system's random source failed.
    #[error("the system's random source failed: {0}")]
    Random(String),
    /// The key file could not be written.
    #[error("cannot write the link key file {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}

/// The pre-shared key of a controller and its gondola.
#[derive(Clone, PartialEq, Eq)]
pub struct LinkKey([u8; KEY_BYTES]);

impl std::fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // A key in a log is a key given away.
        f.write_str("LinkKey(..)")
    }
}

/// `n` random bytes from the operating system.
fn random<const N: usize>() -> Result<[u8; N], KeyError> {
    let mut bytes = [0u8; N];
    getrandom::fill(&mut bytes).map_err(|e| KeyError::Random(e.to_string()))?;
    Ok(bytes)
}

impl LinkKey {
    /// A new random key.
    pub fn generate() -> Result<LinkKey, KeyError> {
        random().map(LinkKey)
    }

    /// A key from its raw bytes (tests, and gondolas that store it so).
    pub fn from_bytes(bytes: [u8; KEY_BYTES]) -> LinkKey {
        LinkKey(bytes)
    }

    /// The 32 bytes a MAVLink 2 link signs with (`mavlink+` links): the
    /// same key file serves both protocols, and MAVLink's secret key is 32
    /// bytes as ours is, so it is the key itself.
    pub fn mavlink_secret(&self) -> [u8; KEY_BYTES] {
        self.0
    }

    /// The key as 64 hex digits, as key files and the environment hold it.
    pub fn to_hex(&self) -> String {
        hex::encode(self.0)
    }

    /// Parse 64 hex digits (surrounding white space ignored); `source_name`
    /// names where they came from in the error.
    pub fn from_hex(text: &str, source_name: &str) -> Result<LinkKey, KeyError> {
        let bad = |reason: String| KeyError::Format {
            source_name: source_name.to_string(),
            reason,
        };
        let text = text.trim();
        if text.len() != 2 * KEY_BYTES {
            return Err(bad(format!(
                "{} characters, expected {} hex digits",
                text.len(),
                2 * KEY_BYTES
            )));
        }
        let mut bytes = [0u8; KEY_BYTES];
        hex::decode_to_slice(text, &mut bytes).map_err(|e| bad(format!("not hexadecimal: {e}")))?;
        if bytes.iter().all(|b| *b == bytes[0]) {
            // All zeros (what an unfilled template holds), all ones: a key
            // anyone would guess first.
            return Err(bad(format!(
                "every byte is {:#04x}, which is no secret",
                bytes[0]
            )));
        }
        Ok(LinkKey(bytes))
    }

    /// Read a key file (at most 1 KiB). On Unix a file that group or others
    /// can read is refused, as ssh refuses such a private key.
    pub fn load(path: &Path) -> Result<LinkKey, KeyError> {
        let read_err = |source| KeyError::Read {
            path: path.to_path_buf(),
            source,
        };
        let metadata = std::fs::metadata(path).map_err(read_err)?;
        if !metadata.is_file() {
            // A FIFO would be read until someone writes to it, a device
            // forever.
            return Err(read_err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "not a regular file",
            )));
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = metadata.permissions().mode() & 0o777;
            if mode & 0o077 != 0 {
                return Err(KeyError::Permissions {
                    path: path.to_path_buf(),
                    mode,
                });
            }
        }
        let bytes = match blimp_core::files::read_capped(path, KEY_FILE_MAX_BYTES) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
                return Err(KeyError::Format {
                    source_name: path.display().to_string(),
                    reason: format!("longer than {KEY_FILE_MAX_BYTES} bytes"),
                })
            }
            Err(e) => return Err(read_err(e)),
        };
        let text = String::from_utf8(bytes).map_err(|_| {
            read_err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "not UTF-8 text",
            ))
        })?;
        LinkKey::from_hex(&text, &path.display().to_string())
    }

    /// The key in [`KEY_ENV`], if it is set.
    pub fn from_env() -> Result<Option<LinkKey>, KeyError> {
        match std::env::var(KEY_ENV) {
            Ok(text) => LinkKey::from_hex(&text, KEY_ENV).map(Some),
            Err(std::env::VarError::NotPresent) => Ok(None),
            Err(std::env::VarError::NotUnicode(_)) => Err(KeyError::Format {
                source_name: KEY_ENV.to_string(),
                reason: "not valid text".into(),
            }),
        }
    }

    /// Write the key to a new file readable by its owner alone; an existing
    /// file is never replaced.
    pub fn save_new(&self, path: &Path) -> Result<(), KeyError> {
        use std::io::Write as _;
        let write_err = |source| KeyError::Write {
            path: path.to_path_buf(),
            source,
        };
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt as _;
            options.mode(0o600);
        }
        let mut file = options.open(path).map_err(write_err)?;
        let written = writeln!(file, "{}", self.to_hex()).and_then(|()| file.sync_all());
        if let Err(e) = written {
            // A full disk must not leave an empty key file behind, which
            // would refuse the retry as "exists" and then fail to parse.
            drop(file);
            let _ = std::fs::remove_file(path);
            return Err(write_err(e));
        }
        Ok(())
    }

    fn derive(&self, label: &[u8], nonces: &[&Nonce]) -> MacKey {
        let mut mac = HmacSha256::new_from_slice(&self.0).expect("HMAC takes keys of any length");
        mac.update(label);
        for n in nonces {
            mac.update(&n.0);
        }
        MacKey(mac.finalize().into_bytes().into())
    }

    /// The key of the hellos sent `direction`.
    pub fn hello_key(&self, direction: Direction) -> MacKey {
        self.derive(direction.label(b"hello"), &[])
    }

    /// The key of a session's lines sent `direction`, from both nonces.
    pub fn session_key(&self, direction: Direction, controller: &Nonce, gondola: &Nonce) -> MacKey {
        self.derive(direction.label(b"session"), &[controller, gondola])
    }
}

/// Which way a line travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From the controller (`blimp fly`) to the gondola.
    ToGondola,
    /// From the gondola to the controller.
    ToController,
}

impl Direction {
    fn label(self, purpose: &[u8]) -> &'static [u8] {
        match (self, purpose) {
            (Direction::ToGondola, b"hello") => b"blimp-rl v2 hello to gondola",
            (Direction::ToController, b"hello") => b"blimp-rl v2 hello to controller",
            (Direction::ToGondola, _) => b"blimp-rl v2 session to gondola",
            (Direction::ToController, _) => b"blimp-rl v2 session to controller",
        }
    }
}

/// A fresh random number contributed to a session by one side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Nonce(pub [u8; NONCE_BYTES]);

impl Nonce {
    /// A new random nonce.
    pub fn generate() -> Result<Nonce, KeyError> {
        random().map(Nonce)
    }

    /// As 32 hex digits, as the hellos carry it.
    pub fn to_hex(&self) -> String {
        hex::encode(self.0)
    }

    /// From 32 hex digits.
    pub fn from_hex(text: &str) -> Option<Nonce> {
        let mut bytes = [0u8; NONCE_BYTES];
        hex::decode_to_slice(text, &mut bytes).ok()?;
        Some(Nonce(bytes))
    }
}

/// A derived key that authenticates lines.
#[derive(Clone, PartialEq, Eq)]
pub struct MacKey([u8; 32]);

impl std::fmt::Debug for MacKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MacKey(..)")
    }
}

impl MacKey {
    fn mac(&self, body: &[u8]) -> HmacSha256 {
        let mut mac = HmacSha256::new_from_slice(&self.0).expect("HMAC takes keys of any length");
        mac.update(body);
        mac
    }

    /// The truncated tag of `body`.
    pub fn tag(&self, body: &[u8]) -> [u8; TAG_BYTES] {
        let full = self.mac(body).finalize().into_bytes();
        let mut tag = [0u8; TAG_BYTES];
        tag.copy_from_slice(&full[..TAG_BYTES]);
        tag
    }

    /// Whether `tag` is `body`'s, compared in constant time.
    pub fn verify(&self, body: &[u8], tag: &[u8]) -> bool {
        tag.len() == TAG_BYTES && self.mac(body).verify_truncated_left(tag).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RFC 4231, test case 2: HMAC-SHA-256 with key "Jefe".
    #[test]
    fn the_mac_is_hmac_sha256_as_rfc_4231_has_it() {
        let mut mac = HmacSha256::new_from_slice(b"Jefe").expect("key");
        mac.update(b"what do ya want for nothing?");
        assert_eq!(
            hex::encode(mac.finalize().into_bytes()),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
        );
    }

    #[test]
    fn keys_round_trip_through_hex_and_bad_text_is_named() {
        let key = LinkKey::generate().expect("random");
        assert_eq!(LinkKey::from_hex(&key.to_hex(), "t").expect("hex"), key);
        assert_eq!(
            LinkKey::from_hex(&format!("  {}\n", key.to_hex()), "t").expect("trimmed"),
            key
        );
        let short = LinkKey::from_hex("abcd", "the key file k").expect_err("short");
        assert!(short.to_string().contains("the key file k"), "{short}");
        assert!(short.to_string().contains("4 characters"), "{short}");
        let not_hex = LinkKey::from_hex(&"zz".repeat(32), "t").expect_err("not hex");
        assert!(not_hex.to_string().contains("not hexadecimal"), "{not_hex}");
        let zero = LinkKey::from_hex(&"00".repeat(32), "t").expect_err("all zero");
        assert!(zero.to_string().contains("no secret"), "{zero}");
        assert_eq!(format!("{key:?}"), "LinkKey(..)", "a key is never printed");
    }

    #[test]
    fn each_direction_and_session_has_its_own_key() {
        let key = LinkKey::from_bytes([7; KEY_BYTES]);
        let (a, b) = (Nonce([1; NONCE_BYTES]), Nonce([2; NONCE_BYTES]));
        let keys = [
            key.hello_key(Direction::ToGondola),
            key.hello_key(Direction::ToController),
            key.session_key(Direction::ToGondola, &a, &b),
            key.session_key(Direction::ToController, &a, &b),
            key.session_key(Direction::ToGondola, &b, &a),
        ];
        for i in 0..keys.len() {
            for j in i + 1..keys.len() {
                assert_ne!(keys[i], keys[j], "keys {i} and {j}");
            }
        }
        let tag = keys[2].tag(b"CM,1,0.100");
        assert!(keys[2].verify(b"CM,1,0.100", &tag));
        assert!(!keys[2].verify(b"CM,1,0.101", &tag));
        assert!(!keys[3].verify(b"CM,1,0.100", &tag), "reflected");
        assert!(!keys[2].verify(b"CM,1,0.100", &tag[..8]), "a short tag");
    }

    #[cfg(unix)]
    #[test]
    fn key_files_are_private_new_and_read_back() {
        use std::os::unix::fs::PermissionsExt as _;
        let dir = std::env::temp_dir().join(format!("blimp-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("link.key");
        let _ = std::fs::remove_file(&path);
        let key = LinkKey::generate().expect("random");
        key.save_new(&path).expect("written");
        let mode = std::fs::metadata(&path).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(LinkKey::load(&path).expect("read"), key);
        assert!(
            key.save_new(&path).is_err(),
            "an existing key is never replaced"
        );
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).expect("chmod");
        let open = LinkKey::load(&path).expect_err("readable by others");
        assert!(open.to_string().contains("chmod 600"), "{open}");
        let big = dir.join("big.key");
        std::fs::write(&big, vec![b'a'; 5000]).expect("write");
        std::fs::set_permissions(&big, std::fs::Permissions::from_mode(0o600)).expect("chmod");
        assert!(LinkKey::load(&big)
            .expect_err("big")
            .to_string()
            .contains("longer than"));
        #[cfg(target_os = "linux")]
        {
            let fifo = dir.join("fifo.key");
            let made = std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .is_ok_and(|s| s.success());
            if made {
                let e = LinkKey::load(&fifo).expect_err("a FIFO");
                assert!(
                    format!("{e}: {:?}", std::error::Error::source(&e))
                        .contains("not a regular file"),
                    "{e}"
                );
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
