//! Serde for a figure that may be not a number (a hold that was not flown,
//! a settled RMS of a hold shorter than its settling window): JSON has no
//! NaN and writes it as null, so null reads back as NaN. Use with
//! `#[serde(with = "blimp_core::nan_as_null")]` on an `f64` field.

use serde::{Deserialize, Deserializer, Serializer};

/// NaN as null, every other value as a number.
pub fn serialize<S: Serializer>(value: &f64, serializer: S) -> Result<S::Ok, S::Error> {
    if value.is_nan() {
        serializer.serialize_none()
    } else {
        serializer.serialize_f64(*value)
    }
}

/// Null as NaN, a number as itself.
pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    #[derive(serde::Serialize, serde::Deserialize)]
    struct Figure {
        #[serde(with = "super")]
        rms_m: f64,
    }

    #[test]
    fn not_a_number_goes_through_json_as_null_and_comes_back() {
        let text = serde_json::to_string(&Figure { rms_m: f64::NAN }).expect("write");
        assert_eq!(text, r#"{"rms_m":null}"#);
        let back: Figure = serde_json::from_str(&text).expect("read");
        assert!(back.rms_m.is_nan());
        let back: Figure = serde_json::from_str(r#"{"rms_m":0.25}"#).expect("read");
        assert_eq!(back.rms_m, 0.25);
        assert!(serde_json::from_str::<Figure>(r#"{"rms_m":"x"}"#).is_err());
    }
}

/// The figure for people: `value` with `decimals` decimals and `unit`
/// after it (`"0.012 m"`), or "none" where JSON has null, never "NaN".
pub fn shown(value: f64, decimals: usize, unit: &str) -> String {
    if value.is_nan() {
        "none".to_string()
    } else {
        format!("{value:.decimals$}{unit}")
    }
}

#[cfg(test)]
mod shown_tests {
    #[test]
    fn a_figure_that_is_not_a_number_reads_none() {
        assert_eq!(super::shown(0.01234, 3, " m"), "0.012 m");
        assert_eq!(super::shown(f64::NAN, 3, " m"), "none");
        assert_eq!(super::shown(1.2, 2, "x"), "1.20x");
    }
}
