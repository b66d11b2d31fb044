//! Fit blimp-gp on the CSV files written by `tools/gp_bench_sklearn.py`, from
//! the same starting hyperparameters as scikit-learn, and time it (a cold fit,
//! as sklearn's; warm refits are timed by `blimp bench` and the criterion benches).
//!
//! `cargo run --release -p blimp-gp --example fit_csv -- DIR 500 1000 2000`

use std::time::Instant;

use blimp_gp::{
    FitOptions, Gp, Hyperparameters, MeanTuning, ParamTuning, SquaredExponentialArd, StoreOptions,
    Tuning,
};

fn read(path: &std::path::Path) -> Result<(Vec<f64>, Vec<f64>), Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string(path)?;
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for (line_no, line) in text.lines().enumerate().skip(1) {
        let values: Vec<f64> = line
            .split(',')
            .map(|v| v.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{}:{}: {e}", path.display(), line_no + 1))?;
        if values.len() != 4 {
            return Err(format!("{}:{}: expected 4 columns", path.display(), line_no + 1).into());
        }
        x.extend_from_slice(&values[..3]);
        y.push(values[3]);
    }
    Ok((x, y))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().ok_or("usage: fit_csv DIR N...")?);
    for n in args {
        let (x, y) = read(&dir.join(format!("{n}.csv")))?;
        let hyper = Hyperparameters {
            kernel: SquaredExponentialArd::new(10.0, vec![0.5, 0.2, 0.4]),
            noise_variance: 0.05,
            mean: 0.0,
            shared_noise: None,
        };
        let bounds = ParamTuning::Fitted {
            lower: 1e-3,
            upper: 1e3,
        };
        let tuning = Tuning {
            kernel: vec![bounds; 4],
            noise: ParamTuning::Fitted {
                lower: 1e-4,
                upper: 1e3,
            },
            mean: MeanTuning::TargetMean,
            shared_noise: blimp_gp::ParamTuning::Fixed,
        };
        let store = StoreOptions {
            merge_distance: 0.0,
            ..StoreOptions::default()
        };
        let mut gp = Gp::with_samples(hyper, tuning, store, &x, &y)?;
        let start = Instant::now();
        let cold = gp.fit(&FitOptions::default())?;
        let cold_ms = start.elapsed().as_secs_f64() * 1e3;
        println!(
            "blimp-gp N = {n}: fit {cold_ms:.1} ms ({} evaluations), lml {:.4}, {:?}",
            cold.evaluations, cold.lml_after, cold.hyperparameters
        );
    }
    Ok(())
}
