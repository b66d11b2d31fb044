//! What made an output file: the blimp-rl version and the commit of the
//! build, carried by every JSON file a run writes (beside its own `format`
//! and `version`), so that a folder found later says what produced it.

use serde::{Deserialize, Serialize};

/// The blimp-rl release this build is (the workspace's version).
pub const BLIMP_VERSION: &str = env!("CARGO_PKG_VERSION");

/// The commit this build was made from (12 hex digits, `-dirty` after them
/// when tracked files differed from it), or "unknown" for a
/// build outside a git checkout without `$BLIMP_COMMIT` (see build.rs).
pub const COMMIT: &str = env!("BLIMP_COMMIT");

/// `blimp_version` and `commit` as a file carries them. Files written
/// before they existed read as empty strings.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MadeBy {
    /// [`BLIMP_VERSION`] of the build that wrote the file.
    #[serde(default)]
    pub blimp_version: String,
    /// [`COMMIT`] of the build that wrote the file.
    #[serde(default)]
    pub commit: String,
}

impl MadeBy {
    /// This build.
    pub fn this_build() -> MadeBy {
        MadeBy {
            blimp_version: BLIMP_VERSION.to_string(),
            commit: COMMIT.to_string(),
        }
    }
}

/// The head of a run's JSON output: what the file is (`format`, `version`)
/// and what made it ([`MadeBy`]). Summaries flatten it into their first
/// fields; files written before it existed read with empty values.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// What the file is, such as "blimp-rl learn summary".
    #[serde(default)]
    pub format: String,
    /// The version of that format.
    #[serde(default)]
    pub version: u32,
    /// What made it.
    #[serde(flatten)]
    pub made_by: MadeBy,
}

impl Header {
    /// The head of a `format` file of `version`, made by this build.
    pub fn new(format: &str, version: u32) -> Header {
        Header {
            format: format.to_string(),
            version,
            made_by: MadeBy::this_build(),
        }
    }
}

/// `0.1.0 (commit abc123def456)`, as `blimp --version` prints it after the name.
pub const VERSION_LINE: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("BLIMP_COMMIT"),
    ")"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_build_names_its_version_and_a_commit() {
        let made = MadeBy::this_build();
        assert_eq!(made.blimp_version, env!("CARGO_PKG_VERSION"));
        assert!(!made.commit.is_empty());
        assert!(
            made.commit == "unknown"
                || made
                    .commit
                    .trim_end_matches("-dirty")
                    .chars()
                    .all(|c| c.is_ascii_hexdigit()),
            "{}",
            made.commit
        );
        assert!(VERSION_LINE.contains(&made.commit));
    }
}
