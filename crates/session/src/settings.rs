//! Settings that cannot work, found before anything is flown: one error for
//! a flag's (or a Python argument's) value out of range, named by its flag.

/// A setting that cannot work (a duration out of range, a count of 0, a
/// seed range past the largest seed), named by the flag that sets it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SettingsError(pub String);

impl SettingsError {
    /// A setting refused with `message`.
    pub fn new(message: impl Into<String>) -> SettingsError {
        SettingsError(message.into())
    }
}

/// `Ok` if `value` of `name` lies in `[least, most]` (NaN never does).
pub fn in_range(name: &str, value: f64, least: f64, most: f64) -> Result<(), SettingsError> {
    if (least..=most).contains(&value) {
        Ok(())
    } else {
        Err(SettingsError(format!(
            "{name} must be a number in [{least}, {most}], not {value}"
        )))
    }
}

/// The seeds `seed, seed + 1, ..., seed + count - 1`; refused when `count`
/// (set by the flag `count_flag`) is 0 or the range runs past the largest seed.
pub fn seed_range(
    seed: u64,
    count: u64,
    count_flag: &str,
) -> Result<std::ops::RangeInclusive<u64>, SettingsError> {
    if count == 0 {
        return Err(SettingsError(format!("{count_flag} must be at least 1")));
    }
    let last = seed.checked_add(count - 1).ok_or_else(|| {
        SettingsError(format!(
            "--seed {seed} with {count_flag} {count} runs past the largest seed, {}",
            u64::MAX
        ))
    })?;
    Ok(seed..=last)
}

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
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: blimp_link::auth::KeyError,
    },
    /// `$BLIMP_LINK_KEY` is not a key.
    #[error(transparent)]
    Env(#[from] blimp_link::auth::KeyError),
}

/// The link key a command flies with: `key_file`'s, or else
/// `$BLIMP_LINK_KEY`'s; with `insecure`, none, and the warning to say
/// loudly (for `side`, over MAVLink when `mavlink`).
pub fn link_key(
    key_file: Option<&std::path::Path>,
    insecure: bool,
    side: &str,
    mavlink: bool,
) -> Result<(Option<blimp_link::auth::LinkKey>, Option<String>), KeyChoiceError> {
    use blimp_link::auth::LinkKey;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_outside_its_range_is_refused_by_name() {
        assert!(in_range("--speed", 1.0, 0.01, 1000.0).is_ok());
        assert!(in_range("--speed", 0.01, 0.01, 1000.0).is_ok());
        let e = in_range("--speed", 0.0, 0.01, 1000.0).expect_err("below");
        assert_eq!(
            e.to_string(),
            "--speed must be a number in [0.01, 1000], not 0"
        );
        assert!(in_range("--speed", f64::NAN, 0.01, 1000.0).is_err());
    }

    #[test]
    fn a_seed_range_has_at_least_one_seed_and_ends_at_the_largest() {
        assert_eq!(seed_range(3, 2, "--seeds"), Ok(3..=4));
        assert_eq!(seed_range(u64::MAX, 1, "--seeds"), Ok(u64::MAX..=u64::MAX));
        let none = seed_range(3, 0, "--runs").expect_err("no seeds");
        assert_eq!(none.to_string(), "--runs must be at least 1");
        let past = seed_range(u64::MAX, 2, "--seeds").expect_err("past the end");
        assert!(
            past.to_string().contains("runs past the largest seed"),
            "{past}"
        );
    }
}
