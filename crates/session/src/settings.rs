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
}
