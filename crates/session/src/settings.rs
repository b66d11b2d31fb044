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
            "{name} must be a number in [{least}, {most}], not {}",
            blimp_core::readable_number(value)
        )))
    }
}

/// `Ok` if `value` of `name` is a duration a flight can last: above 0 and
/// at most the longest flight.
pub fn flight_seconds(name: &str, value: f64) -> Result<(), SettingsError> {
    const LONGEST_S: f64 = blimp_flight::LONGEST_FLIGHT_S;
    if value > 0.0 && value <= LONGEST_S {
        Ok(())
    } else {
        Err(SettingsError(format!(
            "{name} must be a number in (0, {LONGEST_S}], not {}",
            blimp_core::readable_number(value)
        )))
    }
}

/// The most seeds one command takes. A study of this many is already
/// 100,000 learning flights (weeks of one computer at 300 s each), and
/// every seed holds its summary in memory until the study is written:
/// more is a typo, not a plan (a cluster shards a larger study, each shard
/// a range of its own).
pub const MOST_SEEDS: u64 = 100_000;

/// The seeds `seed, seed + 1, ..., seed + count - 1`; refused when `count`
/// (set by the flag `count_flag`) is 0 or above [`MOST_SEEDS`], or the
/// range runs past the largest seed.
pub fn seed_range(
    seed: u64,
    count: u64,
    count_flag: &str,
) -> Result<std::ops::RangeInclusive<u64>, SettingsError> {
    if count == 0 {
        return Err(SettingsError(format!("{count_flag} must be at least 1")));
    }
    if count > MOST_SEEDS {
        return Err(SettingsError(format!(
            "{count_flag} {count} is more than the {MOST_SEEDS} one command runs (shard a larger study)"
        )));
    }
    let last = seed.checked_add(count - 1).ok_or_else(|| {
        SettingsError(format!(
            "--seed {seed} with {count_flag} {count} runs past the largest seed, {}",
            u64::MAX
        ))
    })?;
    Ok(seed..=last)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_value_reads_as_it_was_typed() {
        let huge = in_range("--seconds", 1e300, 1.0, 1e7).expect_err("refused");
        assert_eq!(
            huge.to_string(),
            "--seconds must be a number in [1, 10000000], not 1e300"
        );
        let tiny = flight_seconds("--seconds", -2.5e-9).expect_err("refused");
        assert!(tiny.to_string().ends_with("not -2.5e-9"), "{tiny}");
        let plain = flight_seconds("--seconds", -5.0).expect_err("refused");
        assert!(plain.to_string().ends_with("not -5"), "{plain}");
    }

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
        assert!(seed_range(0, MOST_SEEDS, "--seeds").is_ok());
        let many = seed_range(0, u64::MAX, "--seeds").expect_err("too many");
        assert!(many.to_string().contains("more than the 100000"), "{many}");
        assert_eq!(none.to_string(), "--runs must be at least 1");
        let past = seed_range(u64::MAX, 2, "--seeds").expect_err("past the end");
        assert!(
            past.to_string().contains("runs past the largest seed"),
            "{past}"
        );
    }
}
