//! Why criterion's `add_sample` and `blimp bench`'s differ: time `add` on a
//! fresh (warmed) clone and on a long-lived model.
//! `cargo run --release -p blimp-gp --example add_timing -- 2000`

use std::time::Instant;

use blimp_gp::{Gp, Hyperparameters, SquaredExponentialArd, StoreOptions, Tuning};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = std::env::args().nth(1).map_or(Ok(2000), |s| s.parse())?;
    let x: Vec<f64> = (0..3 * n)
        .map(|i| ((i * 7919) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    let y: Vec<f64> = x.chunks(3).map(|p| -p[0].abs()).collect();
    let h = Hyperparameters {
        kernel: SquaredExponentialArd::new(1.0, vec![0.5, 0.2, 0.4]),
        noise_variance: 0.05,
        mean: 0.0,
        shared_noise: None,
    };
    let store = StoreOptions {
        merge_distance: 0.0,
        ..StoreOptions::default()
    };
    let mut gp = Gp::with_samples(h.clone(), Tuning::all_fixed(&h.kernel), store, &x, &y)?;
    let mut fresh = Vec::new();
    for i in 0..20 {
        let mut g = gp.clone();
        g.alpha();
        let t = Instant::now();
        g.add(&[0.01 * i as f64, 0.3, 0.2], -1.0)?;
        fresh.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let mut lived = Vec::new();
    for i in 0..20 {
        gp.alpha();
        let t = Instant::now();
        gp.add(&[0.01 * i as f64, 0.3, 0.2], -1.0)?;
        lived.push(t.elapsed().as_secs_f64() * 1e3);
        gp.remove(0)?;
    }
    fresh.sort_by(f64::total_cmp);
    lived.sort_by(f64::total_cmp);
    println!(
        "N = {n}: add on a warmed clone median {:.3} ms; on a long-lived model {:.3} ms",
        fresh[10], lived[10]
    );
    Ok(())
}
