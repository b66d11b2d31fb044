//! A stop asked for in any phase of `learn` ends it at once and is said:
//! the landed learn ignored Ctrl-C during its hold until the hold ended
//! (74 s, `interrupted: false`). Here the stop comes at the learning
//! flight's last tick, so the learning is whole and the hold is what it
//! interrupts.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use blimp_baseline::dp_reference;
use blimp_flight::{FlightObserver, ObserverError, TickRecord};
use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use blimp_session::learn::{learn, LearnSettings};
use blimp_session::HoldProtocol;

/// Sets the flag at the learning flight's last tick.
struct StopAtTheEnd {
    flag: Arc<AtomicBool>,
    end_s: f64,
}

impl FlightObserver for StopAtTheEnd {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        if record.t_s >= self.end_s - 1e-9 {
            self.flag.store(true, Ordering::Relaxed);
        }
        Ok(())
    }
}

#[test]
fn a_stop_during_the_hold_ends_it_and_the_run_says_interrupted() {
    let mut config = Config::default();
    // A coarse DP grid: the yardstick is not what this tests.
    config.dp.d_step_m = 0.2;
    config.dp.v_step_mps = 0.05;
    config.dp.action_count = 17;
    let cache = tempfile::tempdir().expect("a folder");
    let dp = Arc::new(dp_policy(&config, cache.path()).expect("the DP"));
    let reference = dp_reference(&dp);
    let flag = Arc::new(AtomicBool::new(false));
    let settings = LearnSettings {
        seconds: 20.0,
        hold: HoldProtocol {
            seconds: 3600.0,
            start_m: 0.5,
        },
        resolution: blimp_plot::Resolution::from_dpi(50).expect("dpi"),
        stop: Some(Arc::clone(&flag)),
        hold_progress: None,
    };
    let out = tempfile::tempdir().expect("a folder");
    let mut watcher = StopAtTheEnd {
        flag: Arc::clone(&flag),
        end_s: settings.seconds,
    };
    let summary = learn(
        &config,
        &dp,
        &reference,
        &settings,
        1,
        out.path(),
        &mut [&mut watcher],
    )
    .expect("learns");
    assert!(flag.load(Ordering::Relaxed));
    assert_eq!(summary.seconds, 20.0, "the learning was whole");
    assert!(summary.interrupted, "{summary:?}");
    assert_eq!(summary.hold_seconds, 0.0);
    assert!(summary.hold_rms_error_m.is_nan(), "no hold was scored");
    assert!(out.path().join("model.json").exists());
}
