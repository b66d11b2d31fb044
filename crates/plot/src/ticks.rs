//! Where an axis gets its tick marks and what they read.
//!
//! plotters' own labels print a float's `Debug` form ("50.0", "10000.0") and
//! label a logarithmic axis only at its decades; the figures choose their
//! ticks here instead: steps of 1, 2 or 5 times a power of ten on a linear
//! axis, 1-2-5 in every decade on a logarithmic one, each label with the
//! decimals its step needs and thousands grouped.

use std::ops::Range;

use plotters::coord::combinators::{IntoLogRange, LogCoord};
use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;

/// An axis that maps like `R` and is marked and labelled by [`Ticks`].
pub(crate) struct TickedAxis<R> {
    inner: R,
    ticks: Ticks,
}

impl TickedAxis<RangedCoordf64> {
    /// A linear axis over `[lo, hi]` with about `target` labelled intervals.
    pub fn linear(lo: f64, hi: f64, target: usize) -> Self {
        TickedAxis {
            inner: (lo..hi).into(),
            ticks: linear(lo, hi, target),
        }
    }
}

impl TickedAxis<LogCoord<f64>> {
    /// A logarithmic axis over `[lo, hi]` (positive), at most about `target` labels.
    pub fn logarithmic(lo: f64, hi: f64, target: usize) -> Self {
        TickedAxis {
            inner: (lo..hi).log_scale().into(),
            ticks: logarithmic(lo, hi, target),
        }
    }
}

impl<R: Ranged<ValueType = f64>> Ranged for TickedAxis<R> {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.ticks.light.clone()
        } else {
            self.ticks.bold.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.inner.range()
    }

    fn axis_pixel_range(&self, limit: (i32, i32)) -> Range<i32> {
        self.inner.axis_pixel_range(limit)
    }
}

impl<R: Ranged<ValueType = f64>> ValueFormatter<f64> for TickedAxis<R> {
    fn format(value: &f64) -> String {
        format_grouped(*value, decimals_of(*value))
    }

    fn format_ext(&self, value: &f64) -> String {
        self.ticks.label(*value)
    }
}

/// Tick marks of one axis: the labelled ones and the light grid between them.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Ticks {
    /// Labelled positions, ascending.
    pub bold: Vec<f64>,
    /// Unlabelled light grid lines, ascending.
    pub light: Vec<f64>,
    /// Decimals every label shows (`None`: each label as many as it needs,
    /// for logarithmic axes, whose ticks span decades).
    pub decimals: Option<usize>,
}

impl Ticks {
    /// The label of a tick at `v`.
    pub fn label(&self, v: f64) -> String {
        let decimals = self.decimals.unwrap_or_else(|| decimals_of(v));
        format_grouped(v, decimals)
    }
}

/// The step of about `target` ticks over `span`: 1, 2 or 5 times a power of
/// ten, the smallest such step that gives at most `target` intervals.
fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * magnitude)
        .find(|s| *s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * magnitude)
}

/// Decimals needed to show multiples of `step` exactly (`step` 1, 2 or 5
/// times a power of ten).
fn decimals_for_step(step: f64) -> usize {
    let exponent = step.log10().floor();
    if exponent >= 0.0 {
        0
    } else {
        (-exponent) as usize
    }
}

/// Ticks of a linear axis over `[lo, hi]`, at most about `target` intervals.
pub(crate) fn linear(lo: f64, hi: f64, target: usize) -> Ticks {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Ticks {
            bold: Vec::new(),
            light: Vec::new(),
            decimals: Some(0),
        };
    }
    let step = nice_step(hi - lo, target);
    // A 2-step is quartered (0.5 each), 1- and 5-steps are cut in five.
    let mantissa = step / 10f64.powf(step.log10().floor());
    let light_step = if (mantissa - 2.0).abs() < 1e-9 {
        step / 4.0
    } else {
        step / 5.0
    };
    let multiples = |s: f64| {
        let first = (lo / s - 1e-9).ceil() as i64;
        let last = (hi / s + 1e-9).floor() as i64;
        (first..=last).map(move |k| {
            let v = k as f64 * s;
            // -0 reads as "-0".
            if v == 0.0 {
                0.0
            } else {
                v
            }
        })
    };
    Ticks {
        bold: multiples(step).collect(),
        light: multiples(light_step).collect(),
        decimals: Some(decimals_for_step(step)),
    }
}

/// Ticks of a logarithmic axis over `[lo, hi]` (both positive): 1, 2 and 5
/// times every power of ten inside, or only 1 and 5 (or the powers alone)
/// when that would be more than `target` labels; light lines at 1-9 times
/// each power.
pub(crate) fn logarithmic(lo: f64, hi: f64, target: usize) -> Ticks {
    if !(lo > 0.0 && hi.is_finite()) || hi <= lo {
        return Ticks {
            bold: Vec::new(),
            light: Vec::new(),
            decimals: None,
        };
    }
    let first = lo.log10().floor() as i32;
    let last = hi.log10().ceil() as i32;
    let inside = |mantissas: &[f64]| -> Vec<f64> {
        (first..=last)
            .flat_map(|e| mantissas.iter().map(move |m| m * 10f64.powi(e)))
            .filter(|v| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9))
            .collect()
    };
    let bold = [&[1.0, 2.0, 5.0][..], &[1.0, 5.0][..], &[1.0][..]]
        .into_iter()
        .map(inside)
        .find(|t| t.len() <= target.max(2))
        .unwrap_or_else(|| inside(&[1.0]));
    // Less than a decade (100-120 s, say): 1-2-5 marks leave it almost
    // unlabelled, and linear steps read better there.
    if bold.len() < 3 {
        return linear(lo, hi, 5);
    }
    Ticks {
        bold,
        light: inside(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]),
        decimals: None,
    }
}

/// The fewest decimals (at most 6) that show `v` to a part in a billion.
fn decimals_of(v: f64) -> usize {
    (0..6)
        .find(|d| {
            let scale = 10f64.powi(*d as i32);
            ((v * scale).round() / scale - v).abs() <= 1e-9 * v.abs().max(1e-12)
        })
        .unwrap_or(6)
}

/// `v` with `decimals` decimals and its integer part grouped in thousands
/// ("12,500", "-0.25").
pub(crate) fn format_grouped(v: f64, decimals: usize) -> String {
    let text = format!("{:.*}", decimals, v.abs());
    let (integer, fraction) = match text.split_once('.') {
        Some((i, f)) => (i.to_string(), Some(f.to_string())),
        None => (text.clone(), None),
    };
    let mut grouped = String::with_capacity(integer.len() + integer.len() / 3);
    for (k, c) in integer.chars().enumerate() {
        if k > 0 && (integer.len() - k) % 3 == 0 {
            grouped.push(',');
        }
        grouped.push(c);
    }
    let negative = v < 0.0 && text.chars().any(|c| c.is_ascii_digit() && c != '0');
    let sign = if negative { "-" } else { "" };
    match fraction {
        Some(f) => format!("{sign}{grouped}.{f}"),
        None => format!("{sign}{grouped}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_axes_read_as_whole_seconds_and_reach_their_end() {
        let t = linear(0.0, 180.0, 10);
        assert_eq!(t.bold.first(), Some(&0.0));
        assert_eq!(t.bold.last(), Some(&180.0));
        let labels: Vec<String> = t.bold.iter().map(|v| t.label(*v)).collect();
        assert!(labels.contains(&"20".to_string()), "{labels:?}");
        assert!(labels.iter().all(|l| !l.contains('.')), "{labels:?}");
        assert_eq!(linear(0.0, 300.0, 10).bold.last(), Some(&300.0));
    }

    #[test]
    fn fractional_axes_keep_one_number_of_decimals() {
        let t = linear(0.45, 2.25, 8);
        let labels: Vec<String> = t.bold.iter().map(|v| t.label(*v)).collect();
        assert!(labels.contains(&"1.0".to_string()), "{labels:?}");
        assert!(labels.contains(&"0.6".to_string()) || labels.contains(&"0.5".to_string()));
        let c = linear(-0.85, 0.85, 8);
        let labels: Vec<String> = c.bold.iter().map(|v| c.label(*v)).collect();
        assert!(labels.contains(&"0.0".to_string()), "{labels:?}");
        assert!(!labels.iter().any(|l| l == "-0.0"), "{labels:?}");
    }

    #[test]
    fn every_step_is_one_two_or_five_times_a_power_of_ten() {
        for (lo, hi) in [(0.0, 1.0), (0.0, 7.3), (-3.0, 1234.0), (0.001, 0.0042)] {
            for target in [3, 5, 8, 10] {
                let t = linear(lo, hi, target);
                assert!(t.bold.len() >= 2, "{lo} {hi} {target}: {t:?}");
                assert!(t.bold.len() <= target + 1, "{lo} {hi} {target}: {t:?}");
                let step = t.bold[1] - t.bold[0];
                let mantissa = step / 10f64.powf(step.log10().floor());
                assert!(
                    [1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-6),
                    "{step}"
                );
                assert!(t.bold.iter().all(|v| *v >= lo - 1e-9 && *v <= hi + 1e-9));
            }
        }
    }

    #[test]
    fn a_log_axis_labels_within_its_decades() {
        let t = logarithmic(100.0, 50_000.0, 12);
        let labels: Vec<String> = t.bold.iter().map(|v| t.label(*v)).collect();
        assert_eq!(
            labels,
            ["100", "200", "500", "1,000", "2,000", "5,000", "10,000", "20,000", "50,000"]
        );
        // Many decades: the powers of ten alone.
        let wide = logarithmic(0.01, 1e9, 12);
        assert_eq!(wide.bold.len(), 12);
        assert_eq!(wide.label(0.01), "0.01");
        assert_eq!(wide.label(1e9), "1,000,000,000");
        // Within one decade: linear steps, still labelled at both ends.
        let short = logarithmic(100.0, 120.0, 12);
        let labels: Vec<String> = short.bold.iter().map(|v| short.label(*v)).collect();
        assert_eq!(labels, ["100", "105", "110", "115", "120"]);
    }

    #[test]
    fn thousands_are_grouped_and_signs_kept() {
        assert_eq!(format_grouped(1200.0, 0), "1,200");
        assert_eq!(format_grouped(-12500.0, 0), "-12,500");
        assert_eq!(format_grouped(999.0, 0), "999");
        assert_eq!(format_grouped(-0.25, 2), "-0.25");
        assert_eq!(format_grouped(-0.0001, 1), "0.0");
        assert_eq!(format_grouped(1_000_000.5, 1), "1,000,000.5");
    }

    #[test]
    fn degenerate_ranges_give_no_ticks() {
        assert!(linear(1.0, 1.0, 8).bold.is_empty());
        assert!(linear(f64::NAN, 1.0, 8).bold.is_empty());
        assert!(logarithmic(0.0, 10.0, 8).bold.is_empty());
    }
}
