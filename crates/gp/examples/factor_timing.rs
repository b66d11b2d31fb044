//! Where a full factorisation's time goes at a given N, against faer alone:
//! `cargo run --release -p blimp-gp --example factor_timing -- 2000`.

use std::time::Instant;

use blimp_gp::{Gp, Hyperparameters, Kernel, SquaredExponentialArd, StoreOptions, Tuning};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};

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
    let reps = 5;
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        t.elapsed().as_secs_f64() * 1e3 / f64::from(reps)
    };
    let ours = time(&mut || {
        let gp = Gp::with_samples(
            h.clone(),
            Tuning::all_fixed(&h.kernel),
            StoreOptions::default(),
            &x,
            &y,
        )
        .expect("factorises");
        std::hint::black_box(gp);
    });
    let par = if n >= 1500 { Par::rayon(0) } else { Par::Seq };
    let mut fill_ms = 0.0;
    let mut chol_ms = 0.0;
    for _ in 0..reps {
        let t = Instant::now();
        let mut k = Mat::<f64>::zeros(n, n);
        let mut column = vec![0.0; n];
        for j in 0..n {
            h.kernel
                .cross(&x[j * 3..], &x[j * 3..j * 3 + 3], &mut column[..n - j]);
            for i in j..n {
                k[(i, j)] = column[i - j];
            }
            k[(j, j)] += h.noise_variance;
        }
        fill_ms += t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let mut buffer =
            MemBuffer::new(cholesky_in_place_scratch::<f64>(n, par, Default::default()));
        cholesky_in_place(
            k.as_mut(),
            Default::default(),
            par,
            MemStack::new(&mut buffer),
            Default::default(),
        )
        .expect("pd");
        chol_ms += t.elapsed().as_secs_f64() * 1e3;
    }
    println!(
        "N = {n}: blimp-gp with_samples {ours:.1} ms; faer: fill {:.1} ms + cholesky {:.1} ms",
        fill_ms / f64::from(reps),
        chol_ms / f64::from(reps)
    );
    Ok(())
}
