//! Link keys at the edge: the key a command flies with (`--key-file`,
//! `$BLIMP_LINK_KEY` or `--insecure`), and a new key file (`blimp keygen`).

use std::path::{Path, PathBuf};

use blimp_link::auth::{KeyError, LinkKey, KEY_BYTES};
use serde::Serialize;

/// Why the link key of a command could not be had.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum KeyChoiceError {
    /// Neither `--key-file`, nor `$BLIMP_LINK_KEY`, nor `--insecure`.
    #[error("{side} needs the link key: --key-file FILE, or ${} set to its 64 hex digits (`blimp keygen --out FILE` writes a new one); --insecure speaks the unauthenticated protocol version 1", blimp_link::auth::KEY_ENV)]
    Missing {
        /// The command that needs it.
        side: String,
    },
    /// The key file could not be read or is not a key.
    #[error("{side} --key-file {}", path.display())]
    File {
        /// The command.
        side: String,
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: KeyError,
    },
    /// `$BLIMP_LINK_KEY` is not a key.
    #[error(transparent)]
    Env(#[from] KeyError),
}

/// The link key a command flies with: `key_file`'s, or else
/// `$BLIMP_LINK_KEY`'s; with `insecure`, none, and the warning to say
/// loudly (for `side`, over MAVLink when `mavlink`).
pub fn link_key(
    key_file: Option<&Path>,
    insecure: bool,
    side: &str,
    mavlink: bool,
) -> Result<(Option<LinkKey>, Option<String>), KeyChoiceError> {
    if insecure {
        let warning = if mavlink {
            format!("WARNING: {side} --insecure sends and accepts unsigned MAVLink: anyone who can reach the vehicle's link can steer the blimp with RC overrides, and anyone who can send to this side can feed it readings. Use it only on a network you control.")
        } else {
            format!("WARNING: {side} --insecure speaks protocol version 1, which is unauthenticated: anyone who can send to the gondola can steer the blimp, and anyone who can send to this controller can feed it readings. Use it only with a gondola that cannot speak version 2, on a network you control.")
        };
        return Ok((None, Some(warning)));
    }
    if let Some(path) = key_file {
        let key = LinkKey::load(path).map_err(|source| KeyChoiceError::File {
            side: side.to_owned(),
            path: path.to_path_buf(),
            source,
        })?;
        return Ok((Some(key), None));
    }
    match LinkKey::from_env()? {
        Some(key) => Ok((Some(key), None)),
        None => Err(KeyChoiceError::Missing {
            side: side.to_owned(),
        }),
    }
}

/// Why a new key file was not written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NewKeyError {
    /// The file exists: a key file is never overwritten.
    #[error("--out {} exists: a key file is never overwritten (a gondola may hold it); remove it first or choose another name", path.display())]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// The key could not be made or written.
    #[error(transparent)]
    Key(#[from] KeyError),
}

/// A new key file, as `blimp keygen --json` reports it (fields in
/// alphabetical order, as the first releases printed them).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NewKey {
    /// Bits of the key.
    pub bits: usize,
    /// The file.
    pub key_file: PathBuf,
}

impl std::fmt::Display for NewKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "wrote a new 256-bit link key to {} (readable by you alone): give `--key-file {}` to `blimp fly` and `blimp sim-server`, and the same 64 hex digits to the gondola (docs/protocol.md)",
            self.key_file.display(),
            self.key_file.display()
        )
    }
}

/// Write a new random key to `path`, readable by its owner alone.
pub fn write_new_key(path: &Path) -> Result<NewKey, NewKeyError> {
    if path.exists() {
        return Err(NewKeyError::Exists {
            path: path.to_path_buf(),
        });
    }
    LinkKey::generate()?.save_new(path)?;
    Ok(NewKey {
        bits: 8 * KEY_BYTES,
        key_file: path.to_path_buf(),
    })
}
