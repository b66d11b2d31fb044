//! Means with t-based confidence intervals and Welch's t-test, for figures
//! averaged over independent runs.

use statrs::distribution::{ContinuousCDF, StudentsT};

/// A sample mean with a two-sided confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanCi {
    /// Sample mean.
    pub mean: f64,
    /// Lower end of the interval.
    pub lower: f64,
    /// Upper end of the interval.
    pub upper: f64,
}

fn mean_and_variance(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let variance = if values.len() > 1 {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (mean, variance)
}

/// Mean and `level` confidence interval from Student's t with n - 1 degrees
/// of freedom. One value gives a zero-width interval; none gives NaN.
pub fn mean_ci(values: &[f64], level: f64) -> MeanCi {
    if values.is_empty() {
        return MeanCi {
            mean: f64::NAN,
            lower: f64::NAN,
            upper: f64::NAN,
        };
    }
    let (mean, variance) = mean_and_variance(values);
    let half = match StudentsT::new(0.0, 1.0, (values.len() - 1) as f64) {
        Ok(t) if values.len() > 1 => {
            t.inverse_cdf(0.5 + level / 2.0) * (variance / values.len() as f64).sqrt()
        }
        _ => 0.0,
    };
    MeanCi {
        mean,
        lower: mean - half,
        upper: mean + half,
    }
}

/// One-sided Welch t-test of "mean of `a` < mean of `b`": the p-value, or
/// `None` with fewer than two values on either side.
pub fn welch_less(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let (ma, va) = mean_and_variance(a);
    let (mb, vb) = mean_and_variance(b);
    let (sa, sb) = (va / a.len() as f64, vb / b.len() as f64);
    let se = (sa + sb).sqrt();
    if se == 0.0 {
        // Both constant: the difference is certain either way.
        return Some(if ma < mb { 0.0 } else { 1.0 });
    }
    let t = (ma - mb) / se;
    let df =
        (sa + sb).powi(2) / (sa.powi(2) / (a.len() - 1) as f64 + sb.powi(2) / (b.len() - 1) as f64);
    StudentsT::new(0.0, 1.0, df).ok().map(|dist| dist.cdf(t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welch_matches_scipy() {
        // scipy.stats.ttest_ind(a, b, equal_var=False, alternative="less")
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let b = [3.0, 4.0, 5.0, 6.0, 8.0, 9.0];
        let p = welch_less(&a, &b).expect("enough values");
        assert!((p - 0.020_359_013_631_151_05).abs() < 1e-9, "p = {p}");
        let reverse = welch_less(&b, &a).expect("enough values");
        assert!((p + reverse - 1.0).abs() < 1e-12);
        assert_eq!(welch_less(&a[..1], &b), None);
        assert_eq!(welch_less(&[1.0, 1.0], &[2.0, 2.0]), Some(0.0));
    }

    #[test]
    fn interval_matches_student_t() {
        // mean 3, sd sqrt(2.5), t_{0.975, 4} = 2.7764451051977934 (scipy)
        let ci = mean_ci(&[1.0, 2.0, 3.0, 4.0, 5.0], 0.95);
        let half = 2.776_445_105_197_793_4 * (2.5f64 / 5.0).sqrt();
        assert!((ci.mean - 3.0).abs() < 1e-12);
        assert!((ci.upper - 3.0 - half).abs() < 1e-9, "{ci:?}");
        assert!((3.0 - ci.lower - half).abs() < 1e-9, "{ci:?}");
        let one = mean_ci(&[2.0], 0.95);
        assert_eq!((one.lower, one.upper), (2.0, 2.0));
    }
}
