//! The online edits against full refactorisation, merging, the budget,
//! serialisation, snapshot fitting and the likelihood gradient.

use approx::assert_relative_eq;
use blimp_gp::{
    log_marginal_likelihood, log_marginal_likelihood_with_gradient, FitOptions, FitStatus, Gp,
    GpError, GpState, Hyperparameters, Insertion, Kernel, MeanMode, MeanTuning,
    SquaredExponentialArd, StoreOptions, Tuning,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

type Se = SquaredExponentialArd;

fn hyper() -> Hyperparameters<Se> {
    Hyperparameters {
        kernel: Se::new(0.8, vec![0.6, 0.9, 0.4]),
        noise_variance: 0.01,
        mean: -1.0,
        shared_noise: None,
    }
}

fn data(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let x: Vec<f64> = (0..3 * n).map(|_| rng.gen_range(-1.5..1.5)).collect();
    let y = x
        .chunks(3)
        .map(|p| -p[0].abs() + 0.3 * p[1] * p[2] + 0.05 * rng.gen_range(-1.0..1.0))
        .collect();
    (x, y)
}

fn no_merge() -> StoreOptions {
    StoreOptions {
        merge_distance: 0.0,
        ..StoreOptions::default()
    }
}

fn fixed(h: &Hyperparameters<Se>) -> Tuning {
    Tuning::all_fixed(&h.kernel)
}

/// Predictions of two models agree at random points.
fn assert_same_predictions(a: &Gp<Se>, b: &Gp<Se>, tolerance: f64) {
    let (probe, _) = data(30, 99);
    for x in probe.chunks(3) {
        let (pa, pb) = (a.predict(x).expect("a"), b.predict(x).expect("b"));
        assert!((pa.mean - pb.mean).abs() < tolerance, "{pa:?} vs {pb:?}");
        assert!(
            (pa.variance - pb.variance).abs() < tolerance,
            "{pa:?} vs {pb:?}"
        );
    }
    assert!((a.log_marginal_likelihood() - b.log_marginal_likelihood()).abs() < tolerance * 100.0);
}

#[test]
fn adding_one_by_one_equals_a_full_factorisation() {
    let h = hyper();
    let (x, y) = data(200, 1);
    let mut online = Gp::new(h.clone(), fixed(&h), no_merge()).expect("valid");
    for (p, t) in x.chunks(3).zip(&y) {
        online.add(p, *t).expect("adds");
    }
    let full = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &y).expect("valid");
    assert_same_predictions(&online, &full, 1e-9);
    for (a, b) in online.alpha().iter().zip(full.alpha()) {
        assert!((a - b).abs() < 1e-8 * b.abs().max(1.0));
    }
}

#[test]
fn replacing_every_target_equals_a_fresh_model_of_them() {
    let h = hyper();
    let (x, y) = data(150, 5);
    let mut gp = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &y).expect("valid");
    let shifted: Vec<f64> = y
        .iter()
        .enumerate()
        .map(|(i, t)| t * 0.5 - i as f64 * 0.01)
        .collect();
    gp.set_targets(&shifted).expect("one per sample");
    let full = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &shifted).expect("valid");
    assert_same_predictions(&gp, &full, 1e-9);
    assert!(gp.set_targets(&shifted[1..]).is_err(), "one target short");
    let mut bad = shifted.clone();
    bad[3] = f64::NAN;
    assert!(gp.set_targets(&bad).is_err(), "NaN refused");
    assert_same_predictions(&gp, &full, 1e-9);
}

#[test]
fn changing_a_target_and_removing_samples_equal_refactorisation() {
    let h = hyper();
    let (x, mut y) = data(120, 2);
    let mut gp = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &y).expect("valid");
    gp.set_target(17, 3.0).expect("in range");
    y[17] = 3.0;
    let full = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &y).expect("valid");
    assert_same_predictions(&gp, &full, 1e-9);

    let (mut x, mut y) = (x, y);
    for index in [0usize, 50, 117, 60] {
        gp.remove(index).expect("in range");
        x.drain(index * 3..index * 3 + 3);
        y.remove(index);
    }
    let full = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &y).expect("valid");
    assert_eq!(gp.len(), 116);
    assert_same_predictions(&gp, &full, 1e-9);
    assert_eq!(
        gp.remove(500),
        Err(GpError::NoSuchSample {
            index: 500,
            samples: 116
        })
    );
}

#[test]
fn close_samples_merge_into_a_count_weighted_mean() {
    let h = hyper();
    let mut gp = Gp::new(h.clone(), fixed(&h), StoreOptions::default()).expect("valid");
    assert_eq!(
        gp.insert(&[0.0, 0.0, 0.0], -1.0),
        Ok(Insertion::Added { index: 0 })
    );
    assert_eq!(
        gp.insert(&[0.005, 0.0, 0.0], -2.0),
        Ok(Insertion::Merged { index: 0, count: 2 })
    );
    assert_eq!(
        gp.insert(&[0.0, 0.0, 0.009], -3.0),
        Ok(Insertion::Merged { index: 0, count: 3 })
    );
    assert_relative_eq!(gp.targets()[0], -2.0, epsilon = 1e-12);
    assert_eq!(
        gp.insert(&[0.02, 0.0, 0.0], -1.0),
        Ok(Insertion::Added { index: 1 })
    );
    let fresh = Gp::with_samples(
        h.clone(),
        fixed(&h),
        StoreOptions::default(),
        gp.inputs(),
        gp.targets(),
    )
    .expect("valid");
    assert_same_predictions(&gp, &fresh, 1e-9);
    assert_eq!(gp.diagnostics().merges, 2);
}

#[test]
fn the_budget_bounds_the_store_and_evicts_the_least_recently_updated() {
    let h = hyper();
    let store = StoreOptions {
        budget: Some(50),
        merge_distance: 0.0,
        ..StoreOptions::default()
    };
    let mut gp = Gp::new(h.clone(), fixed(&h), store).expect("valid");
    let (x, y) = data(400, 3);
    for (i, (p, t)) in x.chunks(3).zip(&y).enumerate() {
        let what = gp.insert(p, *t).expect("inserts");
        assert!(gp.len() <= 50);
        if i >= 50 {
            // Ids are given in order, so the oldest is always the first of the 50 most recent.
            assert_eq!(
                what,
                Insertion::AddedEvicting {
                    index: 49,
                    evicted_id: (i - 50) as u64
                }
            );
        }
    }
    let last_x = &x[350 * 3..];
    let full =
        Gp::with_samples(h.clone(), fixed(&h), no_merge(), last_x, &y[350..]).expect("valid");
    assert_same_predictions(&gp, &full, 1e-8);
}

#[test]
fn evicting_among_the_oldest_keeps_the_only_sample_of_a_rare_state() {
    let h = hyper();
    // Oldest first: a lone sample far out, then two close together.
    let points = [[3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.05, 0.0, 0.0]];
    let newcomer = [0.5, 0.2, 0.1];
    let fill = |evict_among| {
        let store = StoreOptions {
            budget: Some(3),
            merge_distance: 0.0,
            evict_among,
            ..StoreOptions::default()
        };
        let mut gp = Gp::new(h.clone(), fixed(&h), store).expect("valid");
        for (p, t) in points.iter().zip([-3.0, 0.0, -0.05]) {
            gp.insert(p, t).expect("inserts");
        }
        let what = gp.insert(&newcomer, -0.5).expect("inserts");
        (gp, what)
    };
    // The paper's sliding store: the least recently updated goes.
    let (gp, what) = fill(1);
    assert_eq!(
        what,
        Insertion::AddedEvicting {
            index: 2,
            evicted_id: 0
        }
    );
    assert_eq!(gp.inputs()[..3], points[1]);
    // Among the 3 oldest, the better covered of the close pair goes (of
    // two equally covered, the less recently updated), the lone one stays.
    let (gp, what) = fill(3);
    assert_eq!(
        what,
        Insertion::AddedEvicting {
            index: 2,
            evicted_id: 1
        }
    );
    assert_eq!(gp.inputs()[..3], points[0]);
    let kept = Gp::with_samples(
        h.clone(),
        fixed(&h),
        no_merge(),
        &[points[0], points[2], newcomer].concat(),
        &[-3.0, -0.05, -0.5],
    )
    .expect("valid");
    assert_same_predictions(&gp, &kept, 1e-9);
    // Among the 2 oldest (the lone one and the first of the pair), the
    // lone one still stays: its neighbour is far, the pair's is near.
    let (_, what) = fill(2);
    assert_eq!(
        what,
        Insertion::AddedEvicting {
            index: 2,
            evicted_id: 1
        }
    );
    // 0 is refused: there would be nothing to choose from.
    let bad = StoreOptions {
        evict_among: 0,
        ..StoreOptions::default()
    };
    assert!(Gp::new(h.clone(), fixed(&h), bad).is_err());
}

#[test]
fn a_saved_model_reloads_and_predicts_identically() {
    let h = hyper();
    let (x, y) = data(80, 4);
    let mut gp = Gp::new(h.clone(), fixed(&h), StoreOptions::default()).expect("valid");
    for (p, t) in x.chunks(3).zip(&y) {
        gp.insert(p, *t).expect("inserts");
    }
    let text = serde_json::to_string(&gp.state()).expect("serialises");
    let state: GpState<Se> = serde_json::from_str(&text).expect("parses");
    let back = Gp::from_state(state).expect("rebuilds");
    assert_eq!(
        back.state(),
        gp.state(),
        "samples and hyperparameters round-trip exactly"
    );
    // The live model's weights were built by online edits, the loaded one's by
    // one factorisation: they agree to rounding. Two loads agree to the bit.
    let again: Gp<Se> =
        Gp::from_state(serde_json::from_str(&text).expect("parses")).expect("rebuilds");
    let (probe, _) = data(20, 5);
    for p in probe.chunks(3) {
        let (live, loaded) = (
            gp.predict_mean(p).expect("live"),
            back.predict_mean(p).expect("loaded"),
        );
        assert!(
            (live - loaded).abs() < 1e-12 * live.abs().max(1.0),
            "{live} vs {loaded}"
        );
        assert_eq!(
            loaded.to_bits(),
            again.predict_mean(p).expect("again").to_bits()
        );
    }

    let mut broken: GpState<Se> = serde_json::from_str(&text).expect("parses");
    broken.targets.pop();
    assert!(matches!(
        Gp::from_state(broken),
        Err(GpError::InvalidState(_))
    ));
    let mut broken: GpState<Se> = serde_json::from_str(&text).expect("parses");
    broken.hyperparameters.noise_variance = -1.0;
    assert!(matches!(
        Gp::from_state(broken),
        Err(GpError::Hyperparameter { .. })
    ));
    let mut broken: GpState<Se> = serde_json::from_str(&text).expect("parses");
    broken.inputs[0] = f64::NAN;
    assert!(Gp::from_state(broken).is_err());
}

#[test]
fn a_fit_on_a_snapshot_is_adopted_while_the_live_model_moves_on() {
    let h = hyper();
    let tuning = Tuning::all_fitted(&h.kernel, 1e-3, 1e3, 1e-6, MeanTuning::Fitted);
    let (x, y) = data(300, 6);
    let mut live = Gp::new(h.clone(), tuning.clone(), no_merge()).expect("valid");
    for (p, t) in x.chunks(3).zip(&y).take(200) {
        live.add(p, *t).expect("adds");
    }
    let snapshot = live.snapshot();
    let worker = std::thread::spawn(move || snapshot.fit(&FitOptions::default()));
    // Meanwhile the live model keeps learning: new samples, a changed target, a removal.
    for (p, t) in x.chunks(3).zip(&y).skip(200) {
        live.add(p, *t).expect("adds");
        live.predict_mean(p).expect("predicts");
    }
    live.set_target(3, -5.0).expect("in range");
    live.remove(10).expect("in range");
    let outcome = worker.join().expect("fit thread");
    assert_eq!(outcome.report.status, FitStatus::Improved);
    assert!(outcome.report.lml_after > outcome.report.lml_before);
    let new_hyper = outcome.report.hyperparameters.clone();
    live.adopt(outcome).expect("adopts");
    assert_eq!(live.hyperparameters(), &new_hyper);
    assert_eq!(live.len(), 299);
    let fresh = Gp::with_samples(new_hyper, tuning, no_merge(), live.inputs(), live.targets())
        .expect("valid");
    assert_same_predictions(&live, &fresh, 1e-8);
}

#[test]
fn a_warm_start_at_the_optimum_stays_there() {
    let h = hyper();
    let tuning = Tuning::all_fitted(&h.kernel, 1e-3, 1e3, 1e-6, MeanTuning::TargetMean);
    let (x, y) = data(100, 7);
    let mut gp = Gp::with_samples(h, tuning, no_merge(), &x, &y).expect("valid");
    let first = gp.fit(&FitOptions::default()).expect("fits");
    let second = gp.fit(&FitOptions::default()).expect("fits");
    assert!(
        second.evaluations < first.evaluations,
        "{second:?} vs {first:?}"
    );
    assert!((second.lml_after - first.lml_after).abs() < 1e-4);
    assert_relative_eq!(
        gp.hyperparameters().mean,
        y.iter().sum::<f64>() / 100.0,
        epsilon = 1e-12
    );
}

#[test]
fn nothing_to_fit_keeps_everything() {
    let h = hyper();
    let (x, y) = data(30, 8);
    let mut gp = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &y).expect("valid");
    let report = gp.fit(&FitOptions::default()).expect("fits");
    assert_eq!(report.status, FitStatus::NothingToFit);
    assert_eq!(gp.hyperparameters(), &h);
}

#[test]
fn duplicate_points_with_tiny_noise_escalate_jitter_instead_of_failing() {
    let h = Hyperparameters {
        kernel: Se::new(1.0, vec![1.0, 1.0, 1.0]),
        noise_variance: 1e-14,
        mean: 0.0,
        shared_noise: None,
    };
    let mut gp = Gp::new(h.clone(), fixed(&h), no_merge()).expect("valid");
    for i in 0..20 {
        gp.add(&[0.1, 0.2, 0.3], f64::from(i) * 0.01).expect("adds");
    }
    let d = gp.diagnostics();
    assert!(d.jitter_escalations > 0 && d.jitter > 0.0, "{d:?}");
    let m = gp.predict_mean(&[0.1, 0.2, 0.3]).expect("predicts");
    assert!(m.is_finite() && (m - 0.095).abs() < 0.01, "{m}");
    assert!(gp.add(&[f64::NAN, 0.0, 0.0], 1.0).is_err());
    assert!(gp.add(&[0.0, 0.0], 1.0).is_err());
    assert!(gp.add(&[0.0, 0.0, 0.0], f64::INFINITY).is_err());
    assert_eq!(gp.len(), 20);
}

#[test]
fn removing_and_refitting_keep_working_after_many_random_edits() {
    let h = hyper();
    let mut gp = Gp::new(
        h.clone(),
        fixed(&h),
        StoreOptions {
            budget: Some(64),
            ..StoreOptions::default()
        },
    )
    .expect("valid");
    let mut rng = Pcg64::seed_from_u64(9);
    for _ in 0..1000 {
        let p = [
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-0.8..0.8),
        ];
        gp.insert(&p, -p[0].abs()).expect("inserts");
    }
    let full = Gp::with_samples(
        h.clone(),
        fixed(&h),
        StoreOptions::default(),
        gp.inputs(),
        gp.targets(),
    )
    .expect("valid");
    assert_same_predictions(&gp, &full, 1e-7);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    /// The analytic gradient of the log marginal likelihood matches central
    /// finite differences in every log-hyperparameter.
    #[test]
    fn lml_gradient_matches_finite_differences(
        seed in 0u64..10_000,
        n in 3usize..25,
        log_sf2 in -1.0f64..1.0,
        log_ls in proptest::array::uniform3(-1.0f64..0.8),
        log_noise in -4.0f64..-0.5,
        profiled in proptest::bool::ANY,
    ) {
        let (x, y) = data(n, seed);
        let kernel = Se::new(log_sf2.exp(), log_ls.iter().map(|l| l.exp()).collect());
        let noise = f64::exp(log_noise);
        let mean = if profiled { MeanMode::Profiled } else { MeanMode::Given(-0.5) };
        let analytic = log_marginal_likelihood_with_gradient(&kernel, noise, mean, &x, &y).expect("factorises");
        let mut p = kernel.log_params();
        p.push(noise.ln());
        let lml_at = |q: &[f64]| {
            let k = kernel.with_log_params(&q[..4]);
            log_marginal_likelihood(&k, q[4].exp(), mean, &x, &y).expect("factorises")
        };
        prop_assert!((lml_at(&p) - analytic.value).abs() < 1e-9 * analytic.value.abs().max(1.0));
        let h = 1e-5;
        for j in 0..5 {
            let (mut up, mut down) = (p.clone(), p.clone());
            up[j] += h;
            down[j] -= h;
            let numeric = (lml_at(&up) - lml_at(&down)) / (2.0 * h);
            let g = analytic.gradient[j];
            prop_assert!(
                (numeric - g).abs() <= 1e-5 * g.abs().max(1.0),
                "parameter {j}: analytic {g}, numeric {numeric}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// An insertion into a full store (the victim removed and the new
    /// sample solved against the factor in one pass) leaves the model a
    /// fresh factorisation of what it keeps would be, for victims anywhere
    /// in the store (`evict_among`) and with noise shared between steps.
    #[test]
    fn an_insertion_into_a_full_store_equals_a_fresh_factorisation(
        seed in 0u64..10_000,
        budget in 2usize..40,
        evict_among in 1usize..12,
        shared in any::<bool>(),
    ) {
        let mut h = hyper();
        h.shared_noise = shared.then_some(blimp_gp::SharedNoise {
            variance: 0.05,
            discount: 0.7,
            window: 5,
        });
        let store = StoreOptions {
            budget: Some(budget),
            evict_among,
            merge_distance: 0.0,
            ..StoreOptions::default()
        };
        let mut gp = Gp::new(h.clone(), fixed(&h), store).expect("valid");
        let (x, y) = data(3 * budget + 5, seed);
        for (step, (p, t)) in x.chunks(3).zip(&y).enumerate() {
            gp.insert_at(p, *t, step as i64).expect("inserts");
            prop_assert!(gp.len() <= budget);
        }
        let state = gp.state();
        let fresh = Gp::with_timed_samples(
            h.clone(),
            fixed(&h),
            no_merge(),
            gp.inputs(),
            gp.targets(),
            &state.times,
        )
        .expect("valid");
        assert_same_predictions(&gp, &fresh, 1e-8);
        prop_assert!(gp.diagnostics().evictions as usize == x.len() / 3 - budget);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The separable grid recurrence gives the same means as pointwise prediction,
    /// for any length-scales (including ones so short that terms underflow).
    #[test]
    fn grid_prediction_equals_pointwise_prediction(
        seed in 0u64..10_000,
        n in 1usize..60,
        log_ls in proptest::array::uniform3(-4.0f64..1.0),
        axis in 0usize..3,
        count in 1usize..120,
        start in -1.0f64..0.0,
        step in 0.001f64..0.05,
    ) {
        let h = Hyperparameters {
            kernel: Se::new(2.0, log_ls.iter().map(|l| l.exp()).collect()),
            noise_variance: 0.01,
            mean: -3.0,
            shared_noise: None,
        };
        let (x, y) = data(n, seed);
        let gp = Gp::with_samples(h.clone(), fixed(&h), no_merge(), &x, &y).expect("valid");
        let state = [0.3, -0.2, 0.1];
        let mut grid = vec![0.0; count];
        gp.predict_mean_on_grid(&state, axis, start, step, &mut grid).expect("predicts");
        for (c, g) in grid.iter().enumerate() {
            let mut p = state;
            p[axis] = start + c as f64 * step;
            let direct = gp.predict_mean(&p).expect("predicts");
            let scale = gp.alpha().iter().map(|a| a.abs()).sum::<f64>() * 2.0 + 3.0;
            prop_assert!((g - direct).abs() <= 1e-11 * scale, "c = {c}: grid {g} vs direct {direct}");
        }
        // The kernel mass on the grid is the plain sum of covariances.
        let mut mass = vec![0.0; count];
        gp.kernel_mass_on_grid(&state, axis, start, step, &mut mass).expect("sums");
        for (c, m) in mass.iter().enumerate() {
            let mut p = state;
            p[axis] = start + c as f64 * step;
            let direct: f64 = x.chunks(3).map(|t| h.kernel.eval(t, &p)).sum();
            prop_assert!((m - direct).abs() <= 1e-11 * (n as f64) * 2.0, "c = {c}: {m} vs {direct}");
        }
    }
}

/// A kernel that turns to NaN away from its starting signal variance, as a
/// numerically broken covariance would in the middle of a fit.
#[derive(Debug, Clone)]
struct BrokenAwayFromStart(Se);

impl Kernel for BrokenAwayFromStart {
    fn input_dim(&self) -> usize {
        self.0.input_dim()
    }
    fn param_names(&self) -> Vec<String> {
        self.0.param_names()
    }
    fn log_params(&self) -> Vec<f64> {
        self.0.log_params()
    }
    fn with_log_params(&self, p: &[f64]) -> Self {
        BrokenAwayFromStart(self.0.with_log_params(p))
    }
    fn validate(&self) -> Result<(), GpError> {
        self.0.validate()
    }
    fn eval(&self, a: &[f64], b: &[f64]) -> f64 {
        if (self.0.signal_variance - 0.8).abs() > 1e-9 {
            f64::NAN
        } else {
            self.0.eval(a, b)
        }
    }
    fn eval_with_grad(&self, a: &[f64], b: &[f64], grad: &mut [f64]) -> f64 {
        let k = self.0.eval_with_grad(a, b, grad);
        if (self.0.signal_variance - 0.8).abs() > 1e-9 {
            grad.fill(f64::NAN);
            f64::NAN
        } else {
            k
        }
    }
}

#[test]
fn a_fit_that_meets_nan_keeps_the_previous_hyperparameters_and_says_why() {
    let h = Hyperparameters {
        kernel: BrokenAwayFromStart(hyper().kernel),
        noise_variance: 0.01,
        mean: -1.0,
        shared_noise: None,
    };
    let tuning = Tuning::all_fitted(&h.kernel, 1e-3, 1e3, 1e-6, MeanTuning::Fixed);
    let (x, y) = data(40, 10);
    let mut gp =
        Gp::with_samples(h.clone(), tuning, no_merge(), &x, &y).expect("valid at the start");
    let before = gp.predict_mean(&[0.1, 0.2, 0.3]).expect("predicts");
    let report = gp
        .fit(&FitOptions::default())
        .expect("fit reports, never fails");
    assert!(
        matches!(report.status, FitStatus::KeptPrevious(ref why) if !why.is_empty()),
        "{report:?}"
    );
    assert_eq!(gp.hyperparameters().kernel.0, h.kernel.0);
    assert_eq!(gp.predict_mean(&[0.1, 0.2, 0.3]).expect("predicts"), before);
}

/// The blocked batch prediction gives what one point at a time gives
/// (more points than one block, a model with and without samples), and
/// refuses a point of the wrong width or not finite.
#[test]
fn a_batch_prediction_is_the_pointwise_one() {
    use blimp_gp::{Gp, Hyperparameters, SquaredExponentialArd, StoreOptions, Tuning};
    let hyper = Hyperparameters {
        kernel: SquaredExponentialArd::new(1.3, vec![0.7, 0.4, 0.9]),
        noise_variance: 0.02,
        mean: -0.5,
        shared_noise: None,
    };
    let tuning = Tuning::all_fixed(&hyper.kernel);
    let store = StoreOptions {
        merge_distance: 0.0,
        ..StoreOptions::default()
    };
    let coordinate =
        |k: usize, salt: usize| ((k * 7919 + salt * 104_729) % 1000) as f64 / 500.0 - 1.0;
    let inputs: Vec<f64> = (0..3 * 300).map(|k| coordinate(k, 1)).collect();
    let targets: Vec<f64> = (0..300).map(|k| coordinate(k, 2)).collect();
    let points: Vec<f64> = (0..3 * 600).map(|k| coordinate(k, 3) * 1.5).collect();
    let empty = Gp::new(hyper.clone(), tuning.clone(), store.clone()).expect("empty");
    let full = Gp::with_samples(hyper, tuning, store, &inputs, &targets).expect("factorises");
    for gp in [&empty, &full] {
        let batch = gp.predict_batch(&points).expect("batch");
        assert_eq!(batch.len(), 600);
        for (x, b) in points.chunks(3).zip(&batch) {
            let p = gp.predict(x).expect("point");
            assert!((p.mean - b.mean).abs() < 1e-12, "{p:?} vs {b:?}");
            assert!((p.variance - b.variance).abs() < 1e-12, "{p:?} vs {b:?}");
            assert!((p.variance_with_noise - b.variance_with_noise).abs() < 1e-12);
        }
        assert!(gp.predict_batch(&points[..7]).is_err());
        let mut bad = points.clone();
        bad[400] = f64::NAN;
        assert!(gp.predict_batch(&bad).is_err());
    }
}

/// A subset-of-data fit: the likelihood of evenly spaced samples chooses
/// hyperparameters near the full fit's on a smooth function, the report
/// says how many samples it saw, the model it returns holds every sample,
/// and its prior mean is the mean of all the targets.
#[test]
fn a_fit_on_a_subset_finds_what_the_whole_finds_and_keeps_every_sample() {
    let (x, y) = data(600, 21);
    let h = hyper();
    let tuning = Tuning::all_fitted(&h.kernel, 1e-2, 1e2, 1e-4, MeanTuning::TargetMean);
    let gp = Gp::with_samples(h, tuning, no_merge(), &x, &y).expect("gp");
    let whole = gp.snapshot().fit(&FitOptions::default());
    let options = FitOptions {
        most_samples: Some(200),
        ..FitOptions::default()
    };
    let mut subset_model = gp.clone();
    let subset = subset_model.fit(&options).expect("adopted");
    assert_eq!(whole.report.samples, 600);
    assert_eq!(subset.samples, 200);
    assert_eq!(subset.status, FitStatus::Improved);
    assert_eq!(subset_model.len(), 600, "the model keeps every sample");
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    assert_relative_eq!(subset.hyperparameters.mean, mean, epsilon = 1e-12);
    let (a, b) = (&whole.report.hyperparameters, &subset.hyperparameters);
    for (la, lb) in a.kernel.length_scales.iter().zip(&b.kernel.length_scales) {
        assert!((la / lb).ln().abs() < 0.5f64.ln().abs(), "{a:?} vs {b:?}");
    }
    assert!(
        (a.noise_variance / b.noise_variance).ln().abs() < 2f64.ln(),
        "{a:?} vs {b:?}"
    );
    // Fewer samples than the limit: the fit is the whole one.
    let small = gp
        .snapshot()
        .fit(&FitOptions {
            most_samples: Some(1000),
            ..FitOptions::default()
        })
        .report;
    assert_eq!(small.samples, 600);
    assert_eq!(small.hyperparameters, whole.report.hyperparameters);
}

/// The squared exponential's strongest correlation (from the nearest row in
/// its metric) is the largest normalised kernel value over the other rows,
/// as the trait's default computes it from the kernel.
#[test]
fn the_strongest_correlation_is_that_of_the_most_correlated_other_row() {
    let (x, _) = data(50, 8);
    let kernel = hyper().kernel;
    for i in [0, 17, 49] {
        let xi = &x[3 * i..3 * i + 3];
        let by_hand = x
            .chunks_exact(3)
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, t)| kernel.eval(xi, t) / kernel.signal_variance)
            .fold(f64::NEG_INFINITY, f64::max);
        assert_relative_eq!(
            kernel.strongest_correlation(&x, i),
            by_hand,
            epsilon = 1e-14
        );
    }
    assert_eq!(kernel.strongest_correlation(&x[..3], 0), f64::NEG_INFINITY);
    assert_eq!(kernel.strongest_correlation(&x, 50), f64::NEG_INFINITY);
}
