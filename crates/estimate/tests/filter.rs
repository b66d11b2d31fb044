//! The Kalman filter against statistically checkable cases and the simulator.

use blimp_core::{Env, GroundTruth, MotorCommand, RangeReading};
use blimp_estimate::{FilterConfig, KalmanFilter, ReadingOutcome};
use blimp_sim::{SimConfig, SimEnv};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

fn reading(t_s: f64, range_m: f64) -> RangeReading {
    RangeReading {
        t_s,
        range_m: Some(range_m),
    }
}

/// The filter's covariance must describe its actual errors: on a truth that
/// matches its model (constant velocity, Gaussian noise), the normalised
/// estimation error squared (NEES) averages to the state dimension, 2.
#[test]
fn filter_is_consistent_on_its_own_model() {
    let config = FilterConfig {
        range_resolution_m: 0.0,
        accel_noise_psd_m2_s3: 1e-9,
        ..FilterConfig::default()
    };
    let noise = Normal::new(0.0, config.range_noise_std_m).expect("valid std");
    let mut rng = Pcg64::seed_from_u64(5);
    let runs = 4000;
    let mut nees_sum = 0.0;
    for run in 0..runs {
        let v = 0.1 * f64::from(run % 7) - 0.3;
        let mut filter = KalmanFilter::new(config.clone()).expect("valid");
        // Start with the exact first height so the velocity prior is the only prior.
        for k in 0..60 {
            let t = 0.1 * f64::from(k);
            let truth = 2.0 + v * t;
            filter.process(&reading(t, truth + noise.sample(&mut rng)));
        }
        let e = filter.estimate();
        let (sh, sv) = filter.std_dev();
        let eh = e.height_m - (2.0 + v * 5.9);
        let ev = e.velocity_mps - v;
        // Correlation is ignored in this scalar check; use the marginals only.
        nees_sum += (eh / sh).powi(2) + (ev / sv).powi(2);
    }
    let nees = nees_sum / f64::from(runs);
    // chi^2 with 2 dof has mean 2; the initial velocity prior (0.3 m/s std over
    // true speeds within 0.3 m/s) adds a little, the sample error ~0.05.
    assert!((nees - 2.0).abs() < 0.2, "mean NEES {nees}");
}

#[test]
fn spikes_are_gated_and_missing_readings_extrapolate() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    for k in 0..100 {
        let t = 0.1 * f64::from(k);
        filter.process(&reading(t, ((1.0 + 0.1 * t) * 100.0).round() / 100.0));
    }
    let before = filter.estimate();
    assert_eq!(filter.process(&reading(10.0, 5.5)), ReadingOutcome::Gated);
    let after_spike = filter.estimate();
    assert!((after_spike.height_m - (before.height_m + 0.1 * before.velocity_mps)).abs() < 1e-9);
    assert_eq!(
        filter.process(&RangeReading {
            t_s: 11.0,
            range_m: None
        }),
        ReadingOutcome::Missing
    );
    let e = filter.estimate();
    assert!((e.height_m - (after_spike.height_m + after_spike.velocity_mps)).abs() < 1e-9);
    assert_eq!(
        filter.process(&reading(11.1, f64::NAN)),
        ReadingOutcome::Invalid
    );
    assert_eq!(
        filter.process(&reading(11.2, f64::INFINITY)),
        ReadingOutcome::Invalid
    );
    let stats = filter.stats();
    assert_eq!((stats.gated, stats.missing, stats.invalid), (1, 1, 2));
    assert_eq!(stats.rejected(), 3);
}

#[test]
fn a_real_jump_is_accepted_after_consecutive_rejections() {
    let config = FilterConfig::default();
    let limit = config.reinit_after_rejections;
    let mut filter = KalmanFilter::new(config).expect("valid");
    for k in 0..50 {
        filter.process(&reading(0.1 * f64::from(k), 1.0));
    }
    // A table under the blimp: readings of it carry the sensor's noise.
    let table = [3.0, 3.01, 2.99, 3.0, 3.01, 3.0, 2.99];
    let mut outcomes = vec![];
    for k in 0..limit {
        outcomes.push(filter.process(&reading(5.0 + 0.1 * f64::from(k), table[k as usize])));
    }
    assert!(outcomes[..outcomes.len() - 1]
        .iter()
        .all(|o| *o == ReadingOutcome::Gated));
    assert_eq!(outcomes.last(), Some(&ReadingOutcome::Initialised));
    assert!((filter.estimate().height_m - table[limit as usize - 1]).abs() < 1e-12);
}

/// A hung sensor board repeats its last range. The landed filter restarted
/// at the repeated value after five of them and reported the blimp at rest
/// while it fell at 0.37 m/s (a fault campaign's floor contact); now it
/// keeps predicting from its last fused state, and says how stale that is.
#[test]
fn a_stuck_reading_never_restarts_the_filter_and_the_estimate_ages() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    // Falling at 0.3 m/s from 3 m.
    for k in 0..=30 {
        let t = 0.1 * f64::from(k);
        filter.process(&reading(t, ((3.0 - 0.3 * t) * 100.0).round() / 100.0));
        assert!(filter.estimate().reading_age_s.abs() < 1e-12);
    }
    // The sensor sticks at the first value after 3 s for 2 s.
    for k in 1..=20 {
        let t = 3.0 + 0.1 * f64::from(k);
        let outcome = filter.process(&reading(t, 2.1));
        assert_ne!(outcome, ReadingOutcome::Initialised, "restarted at {t} s");
    }
    let e = filter.estimate();
    assert_eq!(filter.stats().initialisations, 1);
    assert!(e.velocity_mps < -0.28, "still falling: {e:?}");
    // Near the true 1.5 m, not at the stuck 2.1 m.
    assert!((e.height_m - (3.0 - 0.3 * 5.0)).abs() < 0.05, "{e:?}");
    // The repeats are rejected once the estimate has moved 4 cm since 2.1 m
    // first came (at 3.0 s, where the blimp was): from the second on; the
    // first, fused, is undone then, so the last reading fused is 3.0 s's.
    assert_eq!(filter.stats().repeated, 19);
    assert!((e.reading_age_s - 2.0).abs() < 1e-9, "{e:?}");
    // A good reading is fused again (the gate has widened) and the age is 0.
    assert_eq!(
        filter.process(&reading(5.1, 1.47)),
        ReadingOutcome::Accepted
    );
    assert!(filter.estimate().reading_age_s.abs() < 1e-12);
}

/// A slow climb hides a stuck sensor from a test on the current velocity:
/// the first repeats are fused (the blimp has not yet moved 4 cm) and pull
/// the estimate to rest, so the test never trips and the filter reports the
/// blimp stopped while it climbs (fault campaign run 70386 reached the
/// ceiling so at 0.09 m/s). Judged by how far the blimp must have gone from
/// the velocity when the run began, braking at most at 0.08 m/s^2, the
/// repeats are rejected after 0.5 s, the ones fused before are undone, and
/// the estimate climbs on at its speed from before, and ages.
#[test]
fn a_stuck_reading_during_a_slow_climb_is_rejected() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    let speed_mps = 0.1;
    let height = |t: f64| ((2.0 + speed_mps * t) * 100.0).round() / 100.0;
    for k in 0..=100 {
        filter.process(&reading(0.1 * f64::from(k), height(0.1 * f64::from(k))));
    }
    let before = filter.estimate();
    assert!((before.velocity_mps - speed_mps).abs() < 0.02, "{before:?}");
    // The sensor repeats the reading at 10 s (3 m) for 2 s.
    for k in 1..=20 {
        filter.process(&reading(10.0 + 0.1 * f64::from(k), height(10.0)));
    }
    let e = filter.estimate();
    assert!(
        (e.velocity_mps - speed_mps).abs() < 0.02,
        "still climbing: {e:?}"
    );
    assert!(
        (e.height_m - (2.0 + speed_mps * 12.0)).abs() < 0.03,
        "{e:?}"
    );
    // The first five repeats are judged before the blimp braking its
    // hardest would have gone 4 cm, the other 15 after; before, none was
    // rejected, and the estimate stopped at 3.0 m with the velocity at 0
    // and the age at 0. The last reading fused is 10 s's.
    assert_eq!(filter.stats().repeated, 15);
    assert!((e.reading_age_s - 2.0).abs() < 1e-9, "{e:?}");
}

/// A blimp that slows to rest (as one does, under bounded thrust) and then
/// reads one range on and on, with no noise to vary it, is at rest, not
/// stuck: the run of that value begins once the blimp is nearly stopped,
/// so the velocity it is judged by is small, and its readings are fused.
#[test]
fn a_blimp_slowing_to_rest_on_noiseless_readings_is_not_judged_stuck() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    // Climbing at 0.1 m/s for 10 s from 2 m, then braking at 0.05 m/s^2
    // (full thrust on the default blimp brakes at about 0.08) for 2 s.
    let height = |t: f64| {
        let h = if t <= 10.0 {
            2.0 + 0.1 * t
        } else {
            let b = (t - 10.0).min(2.0);
            3.0 + 0.1 * b - 0.025 * b * b
        };
        (h * 100.0).round() / 100.0
    };
    for k in 0..=400 {
        let t = 0.1 * f64::from(k);
        filter.process(&reading(t, height(t)));
    }
    let e = filter.estimate();
    assert!((e.height_m - height(40.0)).abs() < 0.02, "{e:?}");
    assert!(e.velocity_mps.abs() < 0.01, "{e:?}");
    assert!(e.reading_age_s < 0.5, "{e:?}");
}

/// A blimp at rest reads the same range again and again: every reading is fused.
#[test]
fn repeated_readings_at_rest_are_fused() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    for k in 0..600 {
        let outcome = filter.process(&reading(0.1 * f64::from(k), 1.23));
        assert!(
            matches!(
                outcome,
                ReadingOutcome::Accepted | ReadingOutcome::Initialised
            ),
            "{outcome:?} at {k}"
        );
    }
    assert_eq!(filter.stats().repeated, 0);
    assert!(filter.estimate().reading_age_s.abs() < 1e-12);
}

/// Through a dropout the estimate is a prediction, and its age says so.
#[test]
fn the_estimate_ages_through_a_dropout() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    for k in 0..=10 {
        filter.process(&reading(0.1 * f64::from(k), 2.0));
    }
    for k in 1..=15 {
        filter.process(&RangeReading {
            t_s: 1.0 + 0.1 * f64::from(k),
            range_m: None,
        });
    }
    filter.predict_to(2.75);
    assert!((filter.estimate().reading_age_s - 1.75).abs() < 1e-9);
    filter.reset();
    assert_eq!(filter.estimate().reading_age_s, 0.0);
}

struct Flight {
    truth: Vec<(f64, f64)>,
    readings: Vec<RangeReading>,
}

/// A 120 s default flight with a command profile that climbs, hovers and sinks.
/// The landed fly fused a gondola's 4294967295 mm (and, after five of them,
/// restarted the filter there, putting d = 4.29e6 m into the GP); a 6 m
/// reading in a 5 m hall was fused too.
#[test]
fn readings_no_sensor_in_the_hall_can_give_never_reach_the_estimate() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    filter.set_plausible_range(0.0, 5.0);
    assert_eq!(
        filter.process(&reading(0.0, 2.0)),
        ReadingOutcome::Initialised
    );
    for k in 1..=20 {
        let t = 0.1 * f64::from(k);
        for impossible in [4_294_967.295, 6.0] {
            let outcome = filter.process(&reading(t, impossible));
            assert_eq!(
                outcome,
                ReadingOutcome::Implausible,
                "{impossible} m at {t} s"
            );
        }
    }
    let e = filter.estimate();
    assert!(e.initialised && (e.height_m - 2.0).abs() < 0.05, "{e:?}");
    assert_eq!(filter.stats().implausible, 40);
    assert_eq!(
        filter.stats().initialisations,
        1,
        "no restart at an impossible reading"
    );
    // The bounds stay across a reset, as a flight's start resets the filter.
    filter.reset();
    assert_eq!(
        filter.process(&reading(0.0, 7.0)),
        ReadingOutcome::Implausible
    );
}

#[test]
fn an_estimate_that_drifts_out_of_the_hall_is_not_trusted_until_a_reading_restarts_it() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    filter.set_plausible_range(0.0, 5.0);
    // Rising at 1 m/s to 4.9 m, then no echoes for 2 s.
    for k in 0..=10 {
        let t = 0.1 * f64::from(k);
        filter.process(&reading(t, 3.9 + t));
    }
    assert!(filter.estimate().initialised);
    filter.predict_to(3.0);
    let e = filter.estimate();
    assert!(
        !e.initialised,
        "{e:?} is {} m above the ceiling",
        e.height_m - 5.0
    );
    assert_eq!(filter.stats().left_the_hall, 1);
    assert_eq!(
        filter.process(&reading(3.1, 4.8)),
        ReadingOutcome::Initialised
    );
    assert!(filter.estimate().initialised);
}

/// A burst of spikes (readings anywhere in the sensor's range, as multipath
/// gives) is rejected reading by reading; the landed filter restarted at the
/// fifth spike, and the learner then acted on a height metres off (the fault
/// campaign's collisions).
#[test]
fn a_burst_of_spikes_never_restarts_the_filter() {
    let mut filter = KalmanFilter::new(FilterConfig::default()).expect("valid");
    for k in 0..=20 {
        filter.process(&reading(0.1 * f64::from(k), 2.0));
    }
    let spikes = [4.1, 0.3, 5.5, 1.2, 3.3, 0.05, 4.8, 2.9, 0.7, 5.9, 3.8, 0.2];
    for (k, z) in spikes.iter().enumerate() {
        let outcome = filter.process(&reading(2.1 + 0.1 * k as f64, *z));
        assert_ne!(
            outcome,
            ReadingOutcome::Initialised,
            "restarted at the spike {z}"
        );
    }
    assert!(
        (filter.estimate().height_m - 2.0).abs() < 0.1,
        "{:?}",
        filter.estimate()
    );
    assert_eq!(filter.stats().initialisations, 1);
}

fn default_flight(seed: u64) -> Flight {
    let mut env = SimEnv::new(SimConfig::default()).expect("valid");
    let mut flight = Flight {
        truth: vec![],
        readings: vec![],
    };
    env.reset(seed).expect("reset");
    for tick in 0..1200 {
        let t = f64::from(tick) * 0.1;
        let u = match t {
            t if t < 8.0 => 0.8,
            t if t < 40.0 => 0.3,
            t if t < 55.0 => -0.4,
            t if t < 80.0 => 0.45,
            _ => 0.1,
        };
        let step = env
            .step(MotorCommand::new(u).expect("in range"))
            .expect("step");
        let truth = env.true_state().expect("reset");
        flight.truth.push((truth.height_m, truth.velocity_mps));
        flight.readings.extend(step.observation.readings);
    }
    flight
}

fn filter_errors(flight: &Flight, config: FilterConfig) -> (f64, f64) {
    let mut filter = KalmanFilter::new(config).expect("valid");
    let (mut sh, mut sv) = (0.0, 0.0);
    for (r, (h, v)) in flight.readings.iter().zip(&flight.truth) {
        filter.process(r);
        let e = filter.estimate();
        sh += (e.height_m - h).powi(2);
        sv += (e.velocity_mps - v).powi(2);
    }
    let n = flight.truth.len() as f64;
    ((sh / n).sqrt(), (sv / n).sqrt())
}

#[test]
fn on_a_default_flight_the_filter_beats_raw_readings_and_finite_differences() {
    for seed in [1, 2, 3] {
        let flight = default_flight(seed);
        let (est_h, est_v) = filter_errors(&flight, FilterConfig::default());
        let (mut raw_h, mut raw_v, mut n_h, mut n_v) = (0.0, 0.0, 0.0, 0.0);
        let mut previous: Option<f64> = None;
        for (r, (h, v)) in flight.readings.iter().zip(&flight.truth) {
            if let Some(z) = r.range_m {
                raw_h += (z - h).powi(2);
                n_h += 1.0;
                if let Some(p) = previous {
                    raw_v += ((z - p) / 0.1 - v).powi(2);
                    n_v += 1.0;
                }
            }
            previous = r.range_m;
        }
        let (raw_h, raw_v) = ((raw_h / n_h).sqrt(), (raw_v / n_v).sqrt());
        assert!(est_h <= raw_h, "seed {seed}: height {est_h} vs raw {raw_h}");
        assert!(
            est_v < 0.2 * raw_v,
            "seed {seed}: velocity {est_v} vs finite differences {raw_v}"
        );
        assert!(est_v < 0.03, "seed {seed}: velocity rms {est_v} m/s");
    }
}

/// The default process noise is where the velocity error is lowest (within 10%).
#[test]
fn default_process_noise_is_near_the_best_on_the_simulator() {
    let flights: Vec<Flight> = (10..14).map(default_flight).collect();
    let mean_velocity_error = |q: f64| {
        flights
            .iter()
            .map(|f| {
                filter_errors(
                    f,
                    FilterConfig {
                        accel_noise_psd_m2_s3: q,
                        ..FilterConfig::default()
                    },
                )
                .1
            })
            .sum::<f64>()
            / flights.len() as f64
    };
    let default_q = FilterConfig::default().accel_noise_psd_m2_s3;
    let at_default = mean_velocity_error(default_q);
    let sweep: Vec<(f64, f64)> = [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1]
        .iter()
        .map(|&q| (q, mean_velocity_error(q)))
        .collect();
    let best = sweep.iter().map(|(_, e)| *e).fold(f64::INFINITY, f64::min);
    assert!(
        at_default <= 1.1 * best,
        "default q = {default_q}: {at_default}; sweep {sweep:?}"
    );
}

#[test]
fn the_steady_state_gain_recovers_each_fused_reading_from_two_estimates() {
    let config = FilterConfig::default();
    let period_s = 0.1;
    let gain = blimp_estimate::steady_state_gain(&config, period_s);
    let mut filter = KalmanFilter::new(config).expect("default config");
    let mut previous: Option<(f64, f64)> = None;
    let mut worst_after_30_s: f64 = 0.0;
    for k in 1..=600 {
        let t_s = f64::from(k) * period_s;
        // A climb and a sway, on the sensor's 1 cm grid, each reading new.
        let z: f64 =
            ((1.0 + 0.3 * (0.4 * t_s).sin() + 0.004 * f64::from(k % 7)) * 100.0).round() / 100.0;
        filter.process(&RangeReading {
            t_s,
            range_m: Some(z),
        });
        let now = filter.estimate();
        if let Some((h0, v0)) = previous {
            let predicted = h0 + period_s * v0;
            let recovered = predicted + (now.height_m - predicted) / gain[0];
            if t_s > 30.0 {
                worst_after_30_s = worst_after_30_s.max((recovered - z).abs());
            }
        }
        previous = Some((now.height_m, now.velocity_mps));
    }
    assert!(
        worst_after_30_s < 1e-9,
        "recovered within {worst_after_30_s} m"
    );
}
