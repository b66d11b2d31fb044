//! Time the pieces of one likelihood evaluation at a given N:
//! `cargo run --release -p blimp-gp --example profile_fit -- 1000`.

use std::time::Instant;

use blimp_gp::{
    log_marginal_likelihood, log_marginal_likelihood_with_gradient, MeanMode, SquaredExponentialArd,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args().nth(1).map_or(Ok(1000), |s| s.parse())?;
    let mut state = 12345u64;
    let mut uniform = move || {
        // A small xorshift so the example needs no extra dependency.
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let x: Vec<f64> = (0..3 * n).map(|_| 3.0 * uniform() - 1.5).collect();
    let y: Vec<f64> = x
        .chunks(3)
        .map(|p| -p[0].abs() + 0.2 * p[1] * p[2])
        .collect();
    let kernel = SquaredExponentialArd::new(1.0, vec![0.5, 0.7, 0.4]);
    let reps = 5;
    let start = Instant::now();
    for _ in 0..reps {
        log_marginal_likelihood(&kernel, 0.01, MeanMode::Given(0.0), &x, &y)?;
    }
    let value_ms = start.elapsed().as_secs_f64() * 1e3 / reps as f64;
    let start = Instant::now();
    for _ in 0..reps {
        log_marginal_likelihood_with_gradient(&kernel, 0.01, MeanMode::Given(0.0), &x, &y)?;
    }
    let grad_ms = start.elapsed().as_secs_f64() * 1e3 / reps as f64;
    println!("N = {n}: value {value_ms:.1} ms, value + gradient {grad_ms:.1} ms");
    Ok(())
}
