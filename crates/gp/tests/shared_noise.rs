//! Noise shared by samples close in time: the online edits against a full
//! factorisation and against the covariance written out, serialisation, and
//! what a fit makes of correlated and of independent errors.

use blimp_gp::{
    FitOptions, FitStatus, Gp, GpState, Hyperparameters, MeanTuning, ParamTuning, SharedNoise,
    SquaredExponentialArd, StoreOptions, Tuning,
};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

type Se = SquaredExponentialArd;

fn shared() -> SharedNoise {
    SharedNoise {
        variance: 0.2,
        discount: 0.7,
        window: 7,
    }
}

fn hyper(shared_noise: Option<SharedNoise>) -> Hyperparameters<Se> {
    Hyperparameters {
        kernel: Se::new(0.8, vec![0.6, 0.9]),
        noise_variance: 0.01,
        mean: -0.5,
        shared_noise,
    }
}

fn no_merge() -> StoreOptions {
    StoreOptions {
        merge_distance: 0.0,
        ..StoreOptions::default()
    }
}

/// A walk through two inputs with a target, and the steps: runs of
/// consecutive steps, a jump, and a few samples without a time.
fn walk(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<i64>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
    let mut a = 0.0f64;
    let mut step = 0i64;
    for i in 0..n {
        a = (a + rng.gen_range(-0.2..0.2)).clamp(-1.5, 1.5);
        let b = rng.gen_range(-1.0..1.0);
        x.extend_from_slice(&[a, b]);
        y.push(-a.abs() + 0.3 * b + 0.1 * rng.gen_range(-1.0..1.0));
        step += if i % 13 == 12 { 20 } else { 1 };
        t.push(if i % 17 == 5 { -1 } else { step });
    }
    (x, y, t)
}

/// `ln N(y; m, K + S + sigma_n^2 I)` with the covariance written out entry by
/// entry and factorised by a plain Cholesky loop.
fn explicit_lml(h: &Hyperparameters<Se>, x: &[f64], y: &[f64], t: &[i64]) -> f64 {
    let n = y.len();
    let ls = &h.kernel.length_scales;
    let sf2 = h.kernel.signal_variance;
    let s = h.shared_noise.expect("shared");
    let mut c = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..n {
            let sq: f64 = (0..2)
                .map(|k| ((x[2 * i + k] - x[2 * j + k]) / ls[k]).powi(2))
                .sum();
            c[i][j] = sf2 * (-0.5 * sq).exp();
            if t[i] >= 0 && t[j] >= 0 {
                c[i][j] += s.variance * s.correlation(t[i].abs_diff(t[j]));
            }
        }
        c[i][i] += h.noise_variance;
    }
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let sum: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            l[i][j] = if i == j {
                (c[i][i] - sum).sqrt()
            } else {
                (c[i][j] - sum) / l[j][j]
            };
        }
    }
    let mut z = vec![0.0; n];
    for i in 0..n {
        let sum: f64 = (0..i).map(|k| l[i][k] * z[k]).sum();
        z[i] = (y[i] - h.mean - sum) / l[i][i];
    }
    -0.5 * z.iter().map(|v| v * v).sum::<f64>()
        - (0..n).map(|i| l[i][i].ln()).sum::<f64>()
        - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln()
}

/// A model of the samples at their steps, nothing fitted.
fn fixed_model(h: &Hyperparameters<Se>, x: &[f64], y: &[f64], t: &[i64]) -> Gp<Se> {
    Gp::with_timed_samples(h.clone(), Tuning::all_fixed(&h.kernel), no_merge(), x, y, t)
        .expect("factorises")
}

#[test]
fn the_likelihood_is_that_of_the_covariance_written_out() {
    let (x, y, t) = walk(60, 1);
    let h = hyper(Some(shared()));
    let gp = fixed_model(&h, &x, &y, &t);
    let expected = explicit_lml(&h, &x, &y, &t);
    assert!(
        (gp.log_marginal_likelihood() - expected).abs() < 1e-9 * expected.abs(),
        "{} vs {expected}",
        gp.log_marginal_likelihood()
    );
    // Without the shared noise the same samples are another model.
    let white = Gp::with_samples(
        hyper(None),
        Tuning::all_fixed(&h.kernel),
        no_merge(),
        &x,
        &y,
    )
    .expect("factorises");
    assert!((white.log_marginal_likelihood() - expected).abs() > 1.0);
}

#[test]
fn timed_samples_added_one_by_one_equal_a_full_factorisation() {
    let (x, y, t) = walk(80, 2);
    let h = hyper(Some(shared()));
    let tuning = Tuning::all_fixed(&h.kernel);
    let batch = Gp::with_timed_samples(h.clone(), tuning.clone(), no_merge(), &x, &y, &t)
        .expect("factorises");
    let mut online = Gp::new(h, tuning.clone(), no_merge()).expect("valid");
    for ((xi, yi), ti) in x.chunks(2).zip(&y).zip(&t) {
        online.add_at(xi, *yi, *ti).expect("adds");
    }
    let same = |a: &Gp<Se>, b: &Gp<Se>| {
        for probe in [[0.1, -0.3], [-1.2, 0.8], [0.9, 0.0]] {
            let (pa, pb) = (a.predict(&probe).unwrap(), b.predict(&probe).unwrap());
            assert!((pa.mean - pb.mean).abs() < 1e-9, "{pa:?} vs {pb:?}");
            assert!((pa.variance - pb.variance).abs() < 1e-9, "{pa:?} vs {pb:?}");
        }
        assert!((a.log_marginal_likelihood() - b.log_marginal_likelihood()).abs() < 1e-7);
    };
    same(&online, &batch);
    // Removing samples (a budget's eviction) keeps the shared noise of the rest.
    for index in [40, 3, 0] {
        online.remove(index).expect("removes");
    }
    let keep: Vec<usize> = (0..80).filter(|i| ![0, 3, 40].contains(i)).collect();
    let kept_x: Vec<f64> = keep
        .iter()
        .flat_map(|&i| [x[2 * i], x[2 * i + 1]])
        .collect();
    let kept_y: Vec<f64> = keep.iter().map(|&i| y[i]).collect();
    let kept_t: Vec<i64> = keep.iter().map(|&i| t[i]).collect();
    let rebuilt = Gp::with_timed_samples(
        hyper(Some(shared())),
        tuning,
        no_merge(),
        &kept_x,
        &kept_y,
        &kept_t,
    )
    .expect("factorises");
    same(&online, &rebuilt);
}

#[test]
fn a_saved_model_keeps_its_steps_and_an_old_file_has_none() {
    let (x, y, t) = walk(30, 3);
    let h = hyper(Some(shared()));
    let gp = fixed_model(&h, &x, &y, &t);
    let json = serde_json::to_string(&gp.state()).expect("serialises");
    let back: GpState<Se> = serde_json::from_str(&json).expect("parses");
    assert_eq!(back.times, t);
    let reloaded = Gp::from_state(back.clone()).expect("rebuilds");
    assert_eq!(
        reloaded.log_marginal_likelihood(),
        gp.log_marginal_likelihood()
    );
    // A file written before steps existed: every sample independent.
    let mut old: serde_json::Value = serde_json::from_str(&json).expect("parses");
    old.as_object_mut().expect("object").remove("times");
    old["hyperparameters"]
        .as_object_mut()
        .expect("object")
        .remove("shared_noise");
    let old: GpState<Se> = serde_json::from_value(old).expect("an old file parses");
    assert!(old.times.is_empty());
    assert!(Gp::from_state(old).is_ok());
    // A file whose steps do not match its samples is refused, not guessed.
    let mut short = back;
    short.times.pop();
    let err = Gp::from_state(short).expect_err("refused").to_string();
    assert!(err.contains("times"), "{err}");
}

/// Targets of a smooth function plus noise that is either a discounted sum
/// over a sliding window of independent shocks (as Monte Carlo returns'
/// errors are) or independent alone, of about the same variance.
fn returns_like(n: usize, seed: u64, correlated: bool) -> (Vec<f64>, Vec<f64>, Vec<i64>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let s = shared();
    let shocks: Vec<f64> = (0..n + s.window as usize)
        .map(|_| rng.sample::<f64, _>(StandardNormal))
        .collect();
    let norm: f64 = (0..s.window)
        .map(|k| s.discount.powi(2 * k as i32))
        .sum::<f64>()
        .sqrt();
    let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let a = (i as f64 * 0.05).sin() * 1.2;
        let b = rng.gen_range(-1.0..1.0);
        let error = if correlated {
            (0..s.window as usize)
                .map(|k| s.discount.powi(k as i32) * shocks[i + k])
                .sum::<f64>()
                / norm
        } else {
            shocks[i]
        };
        x.extend_from_slice(&[a, b]);
        y.push(-a.abs() + 0.3 * b + 0.3 * error);
        t.push(i as i64);
    }
    (x, y, t)
}

fn fitted_shared_variance(correlated: bool) -> (f64, f64) {
    let (x, y, t) = returns_like(300, 7, correlated);
    let h = hyper(Some(SharedNoise {
        variance: 0.05,
        ..shared()
    }));
    let mut tuning = Tuning::all_fitted(&h.kernel, 1e-2, 1e2, 1e-3, MeanTuning::TargetMean);
    tuning.shared_noise = ParamTuning::Fitted {
        lower: 1e-4,
        upper: 1e2,
    };
    let mut gp = Gp::with_timed_samples(h, tuning, no_merge(), &x, &y, &t).expect("factorises");
    let report = gp.fit(&FitOptions::default()).expect("fits");
    assert_eq!(report.status, FitStatus::Improved, "{report:?}");
    assert!(report.lml_after > report.lml_before);
    let fitted = gp.hyperparameters();
    (
        fitted.shared_noise.expect("kept").variance,
        fitted.noise_variance,
    )
}

#[test]
fn a_fit_gives_correlated_errors_to_the_shared_noise_and_independent_ones_to_the_white() {
    // The errors' variance is 0.09 either way.
    let (shared_c, white_c) = fitted_shared_variance(true);
    assert!(
        shared_c > 0.04 && shared_c > 5.0 * white_c,
        "correlated errors: shared {shared_c}, white {white_c}"
    );
    let (shared_w, white_w) = fitted_shared_variance(false);
    assert!(
        white_w > 0.04 && white_w > 5.0 * shared_w,
        "independent errors: shared {shared_w}, white {white_w}"
    );
}
