//! Speed of the GP engine at the sizes the learner reaches.
//!
//! `cargo bench -p blimp-gp --bench gp` (all sizes), or with a filter, e.g.
//! `cargo bench -p blimp-gp --bench gp -- add_sample`. Fixed seed; results
//! are summarised in BENCHMARKS.md.

use std::hint::black_box;
use std::time::Duration;

use blimp_gp::{
    log_marginal_likelihood_with_gradient, FitOptions, Gp, Hyperparameters, Kernel, MeanMode,
    MeanTuning, SquaredExponentialArd, StoreOptions, Tuning,
};
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::{Mat, Par};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

const SIZES: [usize; 5] = [250, 500, 1000, 2000, 4000];

fn data(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Pcg64::seed_from_u64(42);
    let x: Vec<f64> = (0..n)
        .flat_map(|_| {
            [
                rng.gen_range(-2.0..2.3),
                rng.gen_range(-0.4..0.4),
                rng.gen_range(-0.8..0.8),
            ]
        })
        .collect();
    let y = x
        .chunks(3)
        .map(|p| -6.0 * p[0].abs() - 2.0 * (p[0] + 2.0 * p[1]) * p[2] + rng.gen_range(-0.1..0.1))
        .collect();
    (x, y)
}

fn hyper() -> Hyperparameters<SquaredExponentialArd> {
    Hyperparameters {
        kernel: SquaredExponentialArd::new(10.0, vec![0.5, 0.2, 0.4]),
        noise_variance: 0.05,
        mean: -6.0,
        shared_noise: None,
    }
}

fn store() -> StoreOptions {
    StoreOptions {
        merge_distance: 0.0,
        ..StoreOptions::default()
    }
}

fn model(n: usize) -> Gp<SquaredExponentialArd> {
    let (x, y) = data(n);
    let h = hyper();
    let tuning = Tuning::all_fitted(&h.kernel, 1e-3, 1e3, 1e-4, MeanTuning::TargetMean);
    Gp::with_samples(h, tuning, store(), &x, &y).expect("factorises")
}

fn configure() -> Criterion {
    Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
}

fn factorisation(c: &mut Criterion) {
    let mut group = c.benchmark_group("factorise");
    for n in SIZES {
        let (x, y) = data(n);
        let h = hyper();
        group.bench_with_input(BenchmarkId::new("blimp_gp", n), &n, |b, _| {
            b.iter(|| {
                Gp::with_samples(h.clone(), Tuning::all_fixed(&h.kernel), store(), &x, &y)
                    .expect("factorises")
            })
        });
        // The same work straight on faer: fill K the same way, factorise in place.
        group.bench_with_input(BenchmarkId::new("faer_llt", n), &n, |b, _| {
            let par = if n >= 1500 { Par::rayon(0) } else { Par::Seq };
            let mut buffer =
                MemBuffer::new(cholesky_in_place_scratch::<f64>(n, par, Default::default()));
            b.iter(|| {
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
                cholesky_in_place(
                    k.as_mut(),
                    Default::default(),
                    par,
                    MemStack::new(&mut buffer),
                    Default::default(),
                )
                .expect("positive definite");
                black_box(k)
            })
        });
    }
    group.finish();
}

fn online_edits(c: &mut Criterion) {
    let mut group = c.benchmark_group("online");
    for n in SIZES {
        let gp = model(n);
        let mut rng = Pcg64::seed_from_u64(n as u64);
        let point = [
            rng.gen_range(-2.0..2.0),
            rng.gen_range(-0.4..0.4),
            rng.gen_range(-0.8..0.8),
        ];
        group.bench_with_input(BenchmarkId::new("add_sample", n), &n, |b, _| {
            b.iter_batched_ref(
                || gp.clone(),
                |g| g.add(&point, -3.0).expect("adds"),
                BatchSize::LargeInput,
            )
        });
        group.bench_with_input(BenchmarkId::new("update_target", n), &n, |b, _| {
            b.iter_batched_ref(
                || gp.clone(),
                |g| g.set_target(n / 2, -4.0).expect("in range"),
                BatchSize::LargeInput,
            )
        });
        group.bench_with_input(BenchmarkId::new("remove_sample", n), &n, |b, _| {
            b.iter_batched_ref(
                || gp.clone(),
                |g| g.remove(n / 2).expect("in range"),
                BatchSize::LargeInput,
            )
        });
        let probe: Vec<f64> = (0..300).map(|_| rng.gen_range(-0.8..0.8)).collect();
        let mut out = vec![0.0; 100];
        gp.alpha();
        group.bench_with_input(BenchmarkId::new("predict_mean_100", n), &n, |b, _| {
            b.iter(|| gp.predict_mean_batch(&probe, &mut out).expect("predicts"))
        });
        group.bench_with_input(BenchmarkId::new("predict_mean_grid_101", n), &n, |b, _| {
            let mut grid = vec![0.0; 101];
            b.iter(|| {
                gp.predict_mean_on_grid(&point, 2, -0.8, 0.016, &mut grid)
                    .expect("predicts")
            })
        });
    }
    group.finish();
}

fn likelihood_and_fit(c: &mut Criterion) {
    let mut group = c.benchmark_group("fit");
    for n in SIZES {
        let (x, y) = data(n);
        let h = hyper();
        group.bench_with_input(BenchmarkId::new("lml_gradient", n), &n, |b, _| {
            b.iter(|| {
                log_marginal_likelihood_with_gradient(
                    &h.kernel,
                    h.noise_variance,
                    MeanMode::Given(-6.0),
                    &x,
                    &y,
                )
                .expect("factorises")
            })
        });
        // Warm refit: fitted once, then 2% new samples, then refitted from there.
        let mut gp = model(n);
        gp.fit(&FitOptions::default()).expect("fits");
        let (extra, extra_y) = data(n + n / 50);
        for (p, t) in extra.chunks(3).zip(&extra_y).skip(n) {
            gp.add(&[p[0] + 0.001, p[1], p[2]], *t).expect("adds");
        }
        let snapshot = gp.snapshot();
        group.bench_with_input(BenchmarkId::new("warm_refit", n), &n, |b, _| {
            b.iter(|| snapshot.fit(&FitOptions::default()))
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = configure();
    targets = factorisation, online_edits, likelihood_and_fit
}
criterion_main!(benches);
