//! Injected sensor faults (the fault campaign's): each kind does what it
//! says during its stretch and nothing outside it, and a schedule leaves the
//! rest of the flight's noise as it was.

use blimp_core::{Env, MotorCommand};
use blimp_sim::{SensorFault, SensorFaultKind, SimConfig, SimEnv};

/// The readings of a 10 s flight at a held command, one per tick.
fn readings(faults: Vec<SensorFault>) -> Vec<(f64, Option<f64>)> {
    let mut config = SimConfig {
        start_height_m: 1.0,
        ..SimConfig::default()
    };
    config.sensor.spike_probability = 0.0;
    config.sensor.dropout_probability = 0.0;
    config.scenario.sensor_faults = faults;
    let mut env = SimEnv::new(config).expect("valid");
    env.reset(4).expect("reset");
    let (u, _) = MotorCommand::clamped(0.3);
    (0..100)
        .map(|_| {
            let r = env.step(u).expect("step").observation.readings[0];
            (r.t_s, r.range_m)
        })
        .collect()
}

fn fault(kind: SensorFaultKind) -> Vec<SensorFault> {
    vec![SensorFault {
        t_s: 4.0,
        duration_s: 2.0,
        kind,
    }]
}

#[test]
fn each_fault_acts_in_its_stretch_only() {
    let clean = readings(Vec::new());
    let inside = |t: f64| (4.0..6.0).contains(&t);
    for kind in [
        SensorFaultKind::Spikes,
        SensorFaultKind::Dropout,
        SensorFaultKind::Stuck,
    ] {
        let faulty = readings(fault(kind));
        for ((t, c), (_, f)) in clean.iter().zip(&faulty) {
            if !inside(*t) {
                assert_eq!(c, f, "{kind:?} changed the reading at {t} s");
            }
        }
        let during: Vec<Option<f64>> = faulty
            .iter()
            .filter(|(t, _)| inside(*t))
            .map(|(_, r)| *r)
            .collect();
        assert_eq!(during.len(), 20, "{kind:?}");
        match kind {
            SensorFaultKind::Dropout => assert!(during.iter().all(Option::is_none)),
            SensorFaultKind::Stuck => {
                let before = clean
                    .iter()
                    .rev()
                    .find(|(t, _)| *t < 4.0)
                    .and_then(|(_, r)| *r);
                assert!(
                    during.iter().all(|r| *r == before),
                    "{during:?} vs {before:?}"
                );
            }
            SensorFaultKind::Spikes => {
                let truth: Vec<f64> = clean
                    .iter()
                    .filter(|(t, _)| inside(*t))
                    .filter_map(|(_, r)| *r)
                    .collect();
                let far = during
                    .iter()
                    .zip(&truth)
                    .filter(|(r, h)| r.is_some_and(|r| (r - **h).abs() > 0.3))
                    .count();
                assert!(far >= 15, "only {far} of 20 spikes far from the truth");
            }
        }
    }
}

#[test]
fn a_fault_schedule_is_checked() {
    let mut config = SimConfig::default();
    config.scenario.sensor_faults.push(SensorFault {
        t_s: -1.0,
        duration_s: 1.0,
        kind: SensorFaultKind::Stuck,
    });
    let e = SimEnv::new(config).expect_err("negative start");
    assert!(e.to_string().contains("sensor_faults.t_s"), "{e}");
}
