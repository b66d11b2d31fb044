//! blimp-gp against scikit-learn's GaussianProcessRegressor (fixtures made by
//! `tools/gp_fixtures.py`; see that file for how to regenerate them).

use blimp_gp::{
    fit_hyperparameters, FitOptions, FitStatus, Gp, Hyperparameters, MeanTuning, ParamTuning,
    SquaredExponentialArd, StoreOptions, Tuning,
};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixtures {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    seed: u64,
    x: Vec<Vec<f64>>,
    y: Vec<f64>,
    x_test: Vec<Vec<f64>>,
    signal_variance: f64,
    length_scales: Vec<f64>,
    noise_variance: f64,
    mean: Vec<f64>,
    std: Vec<f64>,
    log_marginal_likelihood: f64,
    fitted: Fitted,
}

#[derive(Deserialize)]
struct Fitted {
    log_marginal_likelihood: f64,
}

fn fixtures() -> Fixtures {
    let text = include_str!("fixtures/sklearn.json");
    serde_json::from_str(text).expect("fixture file parses")
}

fn hyper(case: &Case) -> Hyperparameters<SquaredExponentialArd> {
    Hyperparameters {
        kernel: SquaredExponentialArd::new(case.signal_variance, case.length_scales.clone()),
        noise_variance: case.noise_variance,
        // sklearn's GaussianProcessRegressor with normalize_y=False has a zero prior mean.
        mean: 0.0,
        shared_noise: None,
    }
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-12)
}

#[test]
fn predictions_std_and_likelihood_match_sklearn_to_1e_6() {
    for case in fixtures().cases {
        let h = hyper(&case);
        let inputs: Vec<f64> = case.x.concat();
        let gp = Gp::with_samples(
            h.clone(),
            Tuning::all_fixed(&h.kernel),
            StoreOptions::default(),
            &inputs,
            &case.y,
        )
        .expect("factorises");
        for ((x, mean), std) in case.x_test.iter().zip(&case.mean).zip(&case.std) {
            let p = gp.predict(x).expect("predicts");
            assert!(
                relative(p.mean, *mean) < 1e-6 || (p.mean - mean).abs() < 1e-9,
                "case {}: mean {} vs {}",
                case.seed,
                p.mean,
                mean
            );
            let ours = p.variance_with_noise.sqrt();
            assert!(
                relative(ours, *std) < 1e-6,
                "case {}: std {ours} vs {std}",
                case.seed
            );
            assert_eq!(gp.predict_mean(x).expect("predicts"), p.mean);
        }
        let lml = gp.log_marginal_likelihood();
        assert!(
            relative(lml, case.log_marginal_likelihood) < 1e-6,
            "case {}: lml {lml} vs {}",
            case.seed,
            case.log_marginal_likelihood
        );
    }
}

#[test]
fn our_fit_is_at_least_as_likely_as_sklearns() {
    for case in fixtures().cases {
        let h = hyper(&case);
        let bounds = ParamTuning::Fitted {
            lower: 1e-5,
            upper: 1e5,
        };
        let tuning = Tuning {
            kernel: vec![bounds; 4],
            noise: bounds,
            mean: MeanTuning::Fixed,
            shared_noise: blimp_gp::ParamTuning::Fixed,
        };
        let inputs: Vec<f64> = case.x.concat();
        let report = fit_hyperparameters(&h, &tuning, &inputs, &case.y, &FitOptions::default());
        assert_eq!(report.status, FitStatus::Improved, "case {}", case.seed);
        assert!(
            report.lml_after >= case.fitted.log_marginal_likelihood - 1e-3,
            "case {}: ours {} vs sklearn {} ({:?})",
            case.seed,
            report.lml_after,
            case.fitted.log_marginal_likelihood,
            report.hyperparameters
        );
        // The reported value is the model's: refactorised, it gives the same likelihood.
        let gp = Gp::with_samples(
            report.hyperparameters.clone(),
            tuning.clone(),
            StoreOptions::default(),
            &inputs,
            &case.y,
        )
        .expect("factorises");
        assert!(
            (gp.log_marginal_likelihood() - report.lml_after).abs()
                < 1e-6 * report.lml_after.abs().max(1.0)
        );
    }
}
