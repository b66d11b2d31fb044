//! The fit recovers a simulated blimp's parameters from its excitation flight.

use blimp_control::Excite;
use blimp_core::{Controller, Env, MotorCommand};
use blimp_estimate::{FilterConfig, KalmanFilter, ReadingOutcome};
use blimp_identify::{
    fit, predict, Command, Excitation, FitOptions, Flight, Model, Params, Reading,
};
use blimp_sim::{SimConfig, SimEnv};

/// The excitation flown on `sim` for `seconds`, logged as `blimp sim` logs it.
fn excitation_flight(sim: &SimConfig, seed: u64, seconds: f64) -> Flight {
    let mut env = SimEnv::new(sim.clone()).unwrap();
    let mut filter = KalmanFilter::new(FilterConfig::default()).unwrap();
    let spec = env.spec();
    filter.set_plausible_range(spec.floor_m, spec.max_height_m);
    let mut excite = Excite::new(spec.tick_s);
    let mut readings = Vec::new();
    for r in env.reset(seed).unwrap().readings {
        filter.process(&r);
    }
    let mut commands = Vec::new();
    let ticks = (seconds / spec.tick_s).round() as u64;
    for tick in 0..ticks {
        let estimate = filter.estimate();
        let t_s = tick as f64 * spec.tick_s;
        let u = excite.decide(&estimate, 2.0).unwrap();
        commands.push(Command { t_s, command: u });
        let step = env.step(MotorCommand::clamped(u).0).unwrap();
        for r in step.observation.readings {
            let outcome = filter.process(&r);
            readings.push(Reading {
                t_s: r.t_s,
                range_m: r.range_m,
                refused: matches!(
                    outcome,
                    ReadingOutcome::Invalid
                        | ReadingOutcome::Implausible
                        | ReadingOutcome::Repeated
                ),
            });
        }
        filter.predict_to((tick + 1) as f64 * spec.tick_s);
    }
    Flight {
        name: format!("seed {seed}"),
        readings,
        commands,
    }
}

/// Every estimate with an uncertainty is within three of its standard
/// deviations of the truth `t`.
fn assert_within_three_sigmas(identified: &blimp_identify::Identified, t: &Params) {
    for e in &identified.estimates {
        if let Some(std) = e.std {
            let f = blimp_identify::FITTED
                .iter()
                .find(|f| f.key == e.key)
                .unwrap();
            let want = f.value(t);
            assert!(
                (e.value - want).abs() <= 3.0 * std,
                "{}: {} +- {std} against {want}",
                e.key,
                e.value
            );
        }
    }
}

/// Relative error of `got` against `want`.
fn off(got: f64, want: f64) -> f64 {
    (got / want - 1.0).abs()
}

#[test]
fn the_fit_recovers_the_default_blimp_from_two_noisy_excitation_flights() {
    let truth = SimConfig::default();
    let flights = [
        excitation_flight(&truth, 11, 150.0),
        excitation_flight(&truth, 13, 150.0),
    ];
    let excitation = Excitation::of(&flights);
    assert!(
        excitation.missing().is_empty(),
        "{:?}",
        excitation.missing()
    );
    // Start 30% off in the forces and time constants, the trim halved.
    let mut start = Params::from_sim(&truth);
    start.max_thrust_per_motor_n *= 1.3;
    start.drag_coefficient *= 0.7;
    start.lag_s *= 1.3;
    start.dead_zone *= 0.7;
    start.trim_net_lift_n *= 0.5;
    let identified = fit(&flights, &truth, start, &FitOptions::default()).unwrap();
    let (p, t) = (identified.params, Params::from_sim(&truth));
    let ratios = |sim: &SimConfig| blimp_identify::per_mass(sim);
    let fitted_sim = p.apply(&truth);
    let drag_fast = |sim: &SimConfig| {
        ratios(sim)
            .iter()
            .find(|q| q.0 == "drag at 0.3 m/s / mass")
            .unwrap()
            .2
    };
    // No drift and no delay were there to find.
    assert!(!identified.drift_fitted);
    assert_eq!(p.delay_s, 0.0, "{:?}", identified.by_delay);
    for (name, got, want, within) in [
        (
            "thrust",
            p.max_thrust_per_motor_n,
            t.max_thrust_per_motor_n,
            0.1,
        ),
        (
            "reverse ratio",
            p.reverse_thrust_ratio,
            t.reverse_thrust_ratio,
            0.1,
        ),
        ("dead zone", p.dead_zone, t.dead_zone, 0.1),
        ("lag", p.lag_s, t.lag_s, 0.1),
        (
            "drag at 0.3 m/s",
            drag_fast(&fitted_sim),
            drag_fast(&truth),
            0.1,
        ),
        ("gust force", p.gust_force_std_n, t.gust_force_std_n, 0.2),
        ("reading noise", p.reading_std_m, t.reading_std_m, 0.05),
    ] {
        assert!(off(got, want) <= within, "{name}: {got} against {want}");
    }
    // Every estimate the flights determine has an uncertainty that covers
    // the truth within three standard deviations.
    assert_within_three_sigmas(&identified, &t);
    // On a held-out flight the identified model predicts as well as the truth.
    let held_out = excitation_flight(&truth, 12, 150.0);
    for horizon in [10.0, 30.0] {
        let fitted = predict(&Model::new(&p, &truth), &held_out, 10.0, horizon);
        let true_model = predict(&Model::new(&t, &truth), &held_out, 10.0, horizon);
        assert!(fitted.windows >= 4, "{fitted:?}");
        assert!(
            fitted.rms_m <= 1.2 * true_model.rms_m,
            "{horizon} s: {fitted:?} against {true_model:?}"
        );
    }
}

#[test]
fn a_flight_that_never_descends_fast_is_refused_with_what_is_missing() {
    let truth = SimConfig::default();
    let mut flight = excitation_flight(&truth, 11, 150.0);
    for c in &mut flight.commands {
        c.command = c.command.max(-0.4);
    }
    let missing = Excitation::of(&[flight]).missing();
    assert_eq!(missing.len(), 1, "{missing:?}");
    assert!(missing[0].contains("reverse thrust ratio"), "{missing:?}");
    let short = excitation_flight(&truth, 11, 40.0);
    let missing = Excitation::of(&[short]).missing();
    assert!(
        missing.iter().any(|m| m.contains("too short")),
        "{missing:?}"
    );
}

#[test]
fn false_echoes_inside_the_gate_do_not_widen_the_fitted_reading_noise() {
    // A cluttered hall: 5% false echoes, uniform over the sensor's span, of
    // which one in twenty lands within the gate's 15 cm of the truth.
    let mut truth = SimConfig::default();
    truth.sensor.spike_probability = 0.05;
    truth.sensor.dropout_probability = 0.1;
    let flights = [
        excitation_flight(&truth, 21, 150.0),
        excitation_flight(&truth, 23, 150.0),
    ];
    let t = Params::from_sim(&truth);
    let identified = fit(&flights, &truth, t, &FitOptions::default()).unwrap();
    let p = identified.params;
    assert!(
        off(p.reading_std_m, t.reading_std_m) <= 0.05,
        "reading noise {} against {}",
        p.reading_std_m,
        t.reading_std_m
    );
    // The share of false echoes among the echoes that reach the fit (those
    // above the hall's highest height the flight's filter refuses), those
    // inside the gate counted.
    let model = Model::new(&t, &truth);
    let reaching =
        model.false_echo_span_m() / (truth.sensor.max_range_m - truth.sensor.min_range_m);
    let spikes = truth.sensor.spike_probability * reaching;
    let echo_share =
        spikes / (1.0 - truth.sensor.dropout_probability - truth.sensor.spike_probability + spikes);
    assert!(
        off(identified.spike_probability, echo_share) <= 0.25,
        "false-echo share {} against {echo_share}",
        identified.spike_probability
    );
    // The motors are still what they were, within the bounds the fit gives.
    assert!(off(p.max_thrust_per_motor_n, t.max_thrust_per_motor_n) <= 0.1);
    assert_within_three_sigmas(&identified, &t);
}
