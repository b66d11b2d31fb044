//! The excitation flight never leaves the hall: on every blimp preset and
//! any seed it climbs from the floor, turns inside its band, and touches
//! neither floor nor ceiling after lift-off.

use blimp_core::{Env, GroundTruth};
use blimp_estimate::KalmanFilter;
use blimp_flight::{fly, FlightObserver, FlightPlan, ObserverError, TickRecord};
use blimp_session::controllers::{BuildContext, ControllerSpec};
use blimp_session::{presets, Config};
use blimp_sim::SimEnv;
use proptest::prelude::*;

/// The lowest and highest true height after the first minute, metres.
#[derive(Default)]
struct Extremes {
    low: f64,
    high: f64,
}

impl FlightObserver for Extremes {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        if let Some(truth) = record.truth.filter(|_| record.t_s > 20.0) {
            self.low = self.low.min(truth.height_m);
            self.high = self.high.max(truth.height_m);
        }
        Ok(())
    }
}

fn blimp(index: usize) -> Config {
    match index {
        0 => Config::default(),
        k => {
            let name = ["large-heavy", "small-light", "leaky-payload"][k - 1];
            presets::named(name)
                .expect("a preset")
                .config()
                .expect("it loads")
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    #[test]
    fn the_excitation_stays_inside_the_hall(seed in 0u64..1_000_000, index in 0usize..4) {
        let config = blimp(index);
        let mut controller = ControllerSpec::Excite
            .build(BuildContext { config: &config, cache_dir: std::path::Path::new("unused") })
            .expect("excite builds");
        let mut env = SimEnv::new(config.sim.clone()).expect("sim");
        let mut filter = KalmanFilter::new(config.filter.clone()).expect("filter");
        let mut extremes = Extremes { low: f64::INFINITY, high: f64::NEG_INFINITY };
        let plan = FlightPlan { seconds: 200.0, seed, target_m: config.flight.target_m };
        fly(&mut env, &mut filter, controller.as_mut(), &plan, &mut [&mut extremes]).expect("flies");
        let ceiling = env.spec().max_height_m;
        prop_assert_eq!(env.true_state().expect("flown").collisions, 0);
        // Clear of floor and ceiling by more than half a metre, inside the
        // learner's 1.5 m safety distance around the 2 m target.
        prop_assert!(extremes.low > 0.5 && extremes.high < 3.5 && extremes.high < ceiling - 0.5,
            "blimp {index}, seed {seed}: {:.2}..{:.2} m (ceiling {ceiling:.2})", extremes.low, extremes.high);
    }
}
