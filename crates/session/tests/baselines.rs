//! The classical baselines fly the default simulator safely and hold altitude.

use blimp_control::Pd2T2;
use blimp_session::config::Config;
use blimp_session::controllers::thrust_model;
use blimp_session::tuning::{score, tuning_cost};

#[test]
fn tuned_pd2t2_holds_two_metres_without_collisions() {
    let config = Config::default();
    let mut controller = Pd2T2::new(config.pd2t2, thrust_model(&config), 0.1);
    let flights = score(&config, &mut controller, 180.0, &[0, 1, 2], &[0.5]).expect("flies");
    for f in &flights {
        assert_eq!(f.summary.collisions, 0, "{f:?}");
        assert!(f.summary.rms_error_settled_m < 0.05, "{f:?}");
        assert!(f.summary.settling_time_s.is_some_and(|t| t < 30.0), "{f:?}");
    }
}

#[test]
fn the_tuned_gains_beat_the_untuned_start() {
    let config = Config::default();
    let untuned = blimp_control::Pd2T2Gains {
        kp_n_per_m: 0.1,
        kd_n_s_per_m: 0.3,
        kdd_n_s2_per_m: 0.02,
        t1_s: 0.3,
        t2_s: 0.2,
        feedforward_n: 0.003,
    };
    let tuned = tuning_cost(&config, config.pd2t2).expect("flies");
    let start = tuning_cost(&config, untuned).expect("flies");
    assert!(tuned < start, "tuned {tuned} vs untuned {start}");
}
