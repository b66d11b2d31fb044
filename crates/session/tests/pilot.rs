//! The pilot in-process against a scripted gondola: what it does when the
//! readings stop and return, and what a checkpoint keeps.

use std::path::PathBuf;

use blimp_core::EventKind;
use blimp_core::{
    Controller, Env, EnvError, EnvHealth, EnvSpec, GroundTruth, MotorCommand, Observation,
    RangeReading, Step, TrueState,
};
use blimp_estimate::KalmanFilter;
use blimp_flight::{fly, FlightPlan};
use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_session::config::Config;
use blimp_session::{Checkpoint, CheckpointError, Pilot, PilotSettings, FAILSAFE_COMMAND};

/// Seconds without a reading before the scripted link reports itself down
/// (the gondola env's default `link_timeout_s`).
const LINK_TIMEOUT_S: f64 = 1.0;
const TICK_S: f64 = 0.1;

/// A gondola whose readings stop during `silent` (flight seconds), over a
/// toy vertical plant (damped double integrator, 0.3 m/s^2 per unit
/// command, floor at 0 and ceiling at 5 m), reading exactly to the mm.
struct ScriptedGondola {
    silent: Option<(f64, f64)>,
    t_s: f64,
    height_m: f64,
    velocity_mps: f64,
    last_reading_s: f64,
    /// Every command the gondola was sent, with the flight time it arrived.
    commands: Vec<(f64, f64)>,
    /// A folder made at a flight time (the disk that comes back).
    make_dir: Option<(f64, PathBuf)>,
}

impl ScriptedGondola {
    fn new(silent: Option<(f64, f64)>) -> ScriptedGondola {
        ScriptedGondola {
            silent,
            t_s: 0.0,
            height_m: 0.5,
            velocity_mps: 0.0,
            last_reading_s: 0.0,
            commands: Vec::new(),
            make_dir: None,
        }
    }

    fn is_silent(&self, t_s: f64) -> bool {
        self.silent
            .is_some_and(|(from, to)| (from..to).contains(&t_s))
    }
}

impl GroundTruth for ScriptedGondola {
    fn true_state(&self) -> Option<TrueState> {
        None
    }
}

impl Env for ScriptedGondola {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            tick_s: TICK_S,
            sensor_period_s: TICK_S,
            floor_m: 0.0,
            max_height_m: 5.0,
        }
    }

    fn health(&self) -> Option<EnvHealth> {
        Some(EnvHealth {
            up: self.t_s - self.last_reading_s <= LINK_TIMEOUT_S,
            ..EnvHealth::default()
        })
    }

    fn reset(&mut self, _seed: u64) -> Result<Observation, EnvError> {
        *self = ScriptedGondola {
            make_dir: self.make_dir.take(),
            ..ScriptedGondola::new(self.silent)
        };
        Ok(Observation::default())
    }

    fn step(&mut self, command: MotorCommand) -> Result<Step, EnvError> {
        self.commands.push((self.t_s, command.value()));
        let acceleration = 0.3 * command.value() - 0.2 * self.velocity_mps;
        self.velocity_mps += acceleration * TICK_S;
        self.height_m = (self.height_m + self.velocity_mps * TICK_S).clamp(0.0, 5.0);
        if self.height_m <= 0.0 || self.height_m >= 5.0 {
            self.velocity_mps = 0.0;
        }
        self.t_s += TICK_S;
        if let Some((at_s, dir)) = &self.make_dir {
            if self.t_s >= *at_s {
                std::fs::create_dir_all(dir).expect("make the folder");
            }
        }
        let mut observation = Observation::default();
        if !self.is_silent(self.t_s) {
            self.last_reading_s = self.t_s;
            observation.readings.push(RangeReading {
                t_s: self.t_s,
                range_m: Some((self.height_m * 1000.0).round() / 1000.0),
            });
        }
        Ok(Step {
            observation,
            ..Step::default()
        })
    }
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("blimp-pilot-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A checkpoint that cannot be written is tried again within
/// CHECKPOINT_RETRY_S, not at the next on the schedule (20 s later here),
/// and the schedule goes on after it.
#[test]
fn a_failed_checkpoint_is_retried_soon() {
    let config = Config::default();
    // The checkpoint's folder is missing at the 20 s checkpoint and made at 22 s.
    let flown = |name: &str, seconds: f64| {
        let later = fresh_dir(name).join("later");
        let mut env = ScriptedGondola::new(None);
        env.make_dir = Some((22.0, later.clone()));
        let mut pilot = pilot(&config, &later, 1000.0);
        fly_pilot(&mut pilot, &mut env, &config, seconds);
        let saved = Checkpoint::load(&later).map(|c| c.learning_s);
        (pilot, saved)
    };
    let (pilot, saved) = flown("retry", 30.0);
    assert_eq!(pilot.checkpoint_errors().len(), 1, "{:?}", pilot.events());
    assert_eq!(pilot.checkpoints_written(), 1, "{:?}", pilot.events());
    let retry = pilot
        .events()
        .iter()
        .find(|e| matches!(e.kind, EventKind::CheckpointFailed { .. }))
        .expect("the failure is an event");
    assert!(retry.kind.to_string().contains("retrying in"), "{retry:?}");
    assert!((20.0..21.0 + 1e-9).contains(&retry.t_s), "{retry:?}");
    let saved = saved.expect("the retried checkpoint");
    assert!(
        (25.0 - 1e-9..=26.0 + 1e-9).contains(&saved),
        "written at {saved} s"
    );
    // Then back on the schedule: 40 s next, not 45 s.
    let (pilot, saved) = flown("retry-then", 45.0);
    assert_eq!(pilot.checkpoints_written(), 2, "{:?}", pilot.events());
    let saved = saved.expect("the scheduled checkpoint");
    assert!(
        (40.0 - 1e-9..=41.0 + 1e-9).contains(&saved),
        "written at {saved} s"
    );
}

fn pilot(config: &Config, dir: &std::path::Path, learn_seconds: f64) -> Pilot {
    let q = GpQ::new(config.gp.clone(), FitMode::Deterministic, &config.learn).expect("gp");
    let learner = MonteCarloLearner::new(q, config.learn.clone(), config.epsilon.clone(), 3)
        .expect("learner");
    Pilot::new(
        learner,
        PilotSettings {
            learn_seconds,
            checkpoint_every_s: 20.0,
            checkpoint_path: dir.join("checkpoint.json"),
            seed: 3,
            epsilon: config.epsilon.clone(),
        },
    )
}

/// Fly `pilot` on `env` for `seconds`.
fn fly_pilot(pilot: &mut Pilot, env: &mut ScriptedGondola, config: &Config, seconds: f64) {
    let mut filter = KalmanFilter::new(config.filter.clone()).expect("filter");
    let plan = FlightPlan {
        seconds,
        seed: 3,
        target_m: config.flight.target_m,
    };
    fly(env, &mut filter, pilot, &plan, &mut []).expect("flight");
}

#[test]
fn silence_means_failsafe_within_the_timeout_and_learning_pauses_then_resumes() {
    let config = Config::default();
    let dir = fresh_dir("silence");
    let (from, to) = (40.0, 55.0);
    let mut env = ScriptedGondola::new(Some((from, to)));
    let mut pilot = pilot(&config, &dir, 1000.0);
    fly_pilot(&mut pilot, &mut env, &config, 100.0);

    let events: Vec<String> = pilot.events().iter().map(|e| e.kind.to_string()).collect();
    let lost = pilot
        .events()
        .iter()
        .find(|e| matches!(e.kind, EventKind::LinkLost { .. }))
        .map(|e| e.t_s)
        .expect("the pilot noticed the silence");
    let back = pilot
        .events()
        .iter()
        .find(|e| matches!(e.kind, EventKind::LinkBack { .. }))
        .map(|e| e.t_s)
        .expect("the pilot noticed the readings return");
    // The link is declared down LINK_TIMEOUT_S after the last reading; the
    // pilot acts at its next decision (one control period later at most).
    let period = config.learn.control_period_s;
    assert!(
        lost > from + LINK_TIMEOUT_S - 1e-9 && lost <= from + LINK_TIMEOUT_S + period + 1e-9,
        "failsafe at {lost} s for silence from {from} s; events {events:?}"
    );
    assert!(back >= to && back <= to + period + 1e-9, "back at {back} s");
    // Every command from the failsafe decision until the link is back is the failsafe.
    let during: Vec<f64> = env
        .commands
        .iter()
        .filter(|(t, _)| *t >= lost + 1e-9 && *t < back - 1e-9)
        .map(|(_, c)| *c)
        .collect();
    assert!(!during.is_empty());
    assert!(
        during.iter().all(|c| *c == FAILSAFE_COMMAND.value()),
        "commands while down: {during:?}"
    );
    // After the link is back, the learner commands again.
    let after: Vec<f64> = env
        .commands
        .iter()
        .filter(|(t, _)| *t > back + 2.0)
        .map(|(_, c)| *c)
        .collect();
    assert!(
        after.iter().any(|c| *c != FAILSAFE_COMMAND.value()),
        "the learner flies again after the link is back"
    );
}

#[test]
fn learning_pauses_while_the_link_is_down() {
    // The same script flown in two parts: up to the middle of the silence,
    // and in full. Returns may only grow again once the link is back.
    let config = Config::default();
    let dir = fresh_dir("pause");
    let silent = Some((30.0, 50.0));
    let returns_after = |seconds: f64| {
        let mut env = ScriptedGondola::new(silent);
        let mut p = pilot(&config, &dir, 1000.0);
        fly_pilot(&mut p, &mut env, &config, seconds);
        p.learner().returns()
    };
    let at_loss = returns_after(32.0);
    let mid_silence = returns_after(48.0);
    let after = returns_after(70.0);
    assert!(at_loss > 10, "it learned before the silence: {at_loss}");
    assert_eq!(
        at_loss, mid_silence,
        "no returns are learned from a silent link"
    );
    assert!(
        after > mid_silence + 5,
        "learning resumed: {mid_silence} -> {after}"
    );
}

#[test]
fn a_checkpoint_restores_samples_hyperparameters_and_schedule_exactly() {
    let config = Config::default();
    let dir = fresh_dir("resume");
    let mut env = ScriptedGondola::new(None);
    let mut pilot = pilot(&config, &dir, 1000.0);
    fly_pilot(&mut pilot, &mut env, &config, 90.0);
    pilot.finish(90.0);
    assert!(
        pilot.checkpoints_written() >= 4,
        "every 20 s and at the end"
    );

    let checkpoint = Checkpoint::load(&dir).expect("a valid checkpoint");
    let restored = checkpoint
        .learner(&dir, FitMode::Deterministic)
        .expect("a learner");
    let original = pilot.learner();
    assert_eq!(restored.q().samples(), original.q().samples());
    assert_eq!(restored.returns(), original.returns());
    assert_eq!(
        restored.q().gp().hyperparameters(),
        original.q().gp().hyperparameters()
    );
    assert_eq!(
        serde_json::to_value(ModelFile::of(restored.q(), restored.config())).expect("json"),
        serde_json::to_value(ModelFile::of(original.q(), original.config())).expect("json"),
    );
    assert_eq!(checkpoint.epsilon, config.epsilon);
    assert!((checkpoint.learning_s - 90.0).abs() < 1e-9);
    // The schedule continues where it stopped: the resumed learner's time is
    // the checkpoint's learning time plus this flight's.
    assert!((restored.learning_time_s(0.0) - checkpoint.learning_s).abs() < 1e-12);
    // The restored factor is built afresh where the original was edited
    // online: predictions agree to ~1e-11, and so does the refined action
    // (the parabola's vertex moves with them continuously).
    for (d, v) in [(-1.0, 0.1), (0.0, 0.0), (0.7, -0.2), (1.4, 0.3)] {
        let (a, b) = (restored.greedy(d, v), original.greedy(d, v));
        assert!((a - b).abs() < 1e-6, "at ({d}, {v}): {a} vs {b}");
    }
}

#[test]
fn a_damaged_checkpoint_is_refused_and_left_untouched() {
    let config = Config::default();
    let dir = fresh_dir("damaged");
    let mut env = ScriptedGondola::new(None);
    let mut pilot = pilot(&config, &dir, 1000.0);
    fly_pilot(&mut pilot, &mut env, &config, 25.0);
    pilot.finish(25.0);
    let path = dir.join("checkpoint.json");
    let good = std::fs::read(&path).expect("written");

    let truncated = &good[..good.len() / 2];
    let mut bad_settings: serde_json::Value = serde_json::from_slice(&good).expect("json");
    bad_settings["model"]["learn"]["gamma"] = serde_json::json!(2.0);
    let mut bad_epsilon: serde_json::Value = serde_json::from_slice(&good).expect("json");
    bad_epsilon["epsilon"]["start"] = serde_json::json!(5.0);
    let mut bad_time: serde_json::Value = serde_json::from_slice(&good).expect("json");
    bad_time["learning_s"] = serde_json::json!(-1e308);
    let mut bad_candidates: serde_json::Value = serde_json::from_slice(&good).expect("json");
    bad_candidates["model"]["gp_q"]["candidates"] = serde_json::json!(1_000_000_000u64);
    let mut other_version: serde_json::Value = serde_json::from_slice(&good).expect("json");
    other_version["version"] = serde_json::json!(99);
    // Edited and sealed again (a digest of the edit), so that the checks
    // behind the digest are what refuses them.
    let sealed = |value: &serde_json::Value| {
        let mut value = value.clone();
        if let Some(object) = value.as_object_mut() {
            object.remove(blimp_learn::files::DIGEST_FIELD);
        }
        blimp_learn::files::with_digest(&value)
    };
    type Expected = fn(&CheckpointError) -> bool;
    let cases: Vec<(Vec<u8>, Expected)> = vec![
        (truncated.to_vec(), |e| {
            matches!(e, CheckpointError::Damaged { .. })
        }),
        (sealed(&bad_settings), |e| {
            matches!(e, CheckpointError::ModelSettings { .. })
        }),
        (sealed(&bad_epsilon), |e| {
            matches!(e, CheckpointError::Settings { .. })
        }),
        (sealed(&bad_time), |e| {
            matches!(e, CheckpointError::Settings { .. })
        }),
        (sealed(&bad_candidates), |e| {
            matches!(e, CheckpointError::ModelSettings { .. })
        }),
        (sealed(&other_version), |e| {
            matches!(e, CheckpointError::Version { version: 99, .. })
        }),
        // Edited and not sealed again: the digest fails.
        (serde_json::to_vec(&bad_time).expect("json"), |e| {
            matches!(e, CheckpointError::Tampered { .. })
        }),
    ];
    for (bytes, expected) in cases {
        std::fs::write(&path, &bytes).expect("write");
        let error = Checkpoint::load(&dir).expect_err("refused");
        assert!(expected(&error), "{error}");
        assert!(error.to_string().contains("checkpoint.json"), "{error}");
        assert_eq!(std::fs::read(&path).expect("read"), bytes, "left untouched");
    }
    let missing = fresh_dir("missing");
    assert!(matches!(
        Checkpoint::load(&missing),
        Err(CheckpointError::Read { .. })
    ));
}

#[test]
fn every_flipped_bit_of_a_checkpoint_is_refused() {
    let config = Config::default();
    let dir = fresh_dir("bitflips");
    let mut env = ScriptedGondola::new(None);
    let mut pilot = pilot(&config, &dir, 1000.0);
    fly_pilot(&mut pilot, &mut env, &config, 12.0);
    pilot.finish(12.0);
    let path = dir.join("checkpoint.json");
    let good = std::fs::read(&path).expect("written");
    assert!(Checkpoint::from_bytes(&good, &path).is_ok());
    for i in 0..good.len() {
        for bit in 0..8 {
            let mut flipped = good.clone();
            flipped[i] ^= 1 << bit;
            assert!(
                Checkpoint::from_bytes(&flipped, &path).is_err(),
                "bit {bit} of byte {i} of {} flipped and still resumed",
                good.len()
            );
        }
    }
}

/// A checkpoint of a short flight, made once for the fuzz cases.
fn checkpoint_bytes() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        let config = Config::default();
        let dir = fresh_dir("fuzz");
        let mut env = ScriptedGondola::new(None);
        let mut pilot = pilot(&config, &dir, 1000.0);
        fly_pilot(&mut pilot, &mut env, &config, 12.0);
        pilot.finish(12.0);
        std::fs::read(dir.join("checkpoint.json")).expect("written")
    })
}

proptest::proptest! {
    /// Fuzzing the checkpoint loader: arbitrary bytes are answered, and a
    /// real checkpoint with bytes changed, inserted or cut off is refused.
    /// `PROPTEST_CASES=N` runs it longer.
    #[test]
    fn an_edited_or_arbitrary_checkpoint_is_refused(
        noise in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..2048),
        edits in proptest::collection::vec(
            (proptest::prelude::any::<proptest::sample::Index>(), proptest::prelude::any::<u8>(), 0u8..3),
            1..5,
        ),
    ) {
        let path = std::path::Path::new("fuzz/checkpoint.json");
        let _ = Checkpoint::from_bytes(&noise, path);
        let good = checkpoint_bytes();
        let mut bytes = good.to_vec();
        for (at, byte, kind) in &edits {
            let i = at.index(bytes.len().max(1));
            match kind {
                0 if i < bytes.len() => bytes[i] = *byte,
                1 => bytes.insert(i.min(bytes.len()), *byte),
                _ => bytes.truncate(i),
            }
        }
        let answer = Checkpoint::from_bytes(&bytes, path);
        if bytes == good {
            proptest::prop_assert!(answer.is_ok());
        } else {
            proptest::prop_assert!(answer.is_err(), "an edited checkpoint resumed: {:?}", edits);
        }
    }
}
