//! `blimp fly` as a library, on an in-memory blimp (the simulator behind a
//! scripted link, no sockets): the failsafe while the link is down and
//! learning on after it, resuming from a checkpoint and from a learn's
//! model, a fixed controller behind the failsafe, and files that cannot be
//! written. Short flights at the simulator's own pace; deterministic.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use blimp_core::{
    Env, EnvError, EnvHealth, EnvSpec, GroundTruth, MotorCommand, Observation, Step, TrueState,
};
use blimp_link::LinkHealth;
use blimp_plot::Resolution;
use blimp_session::config::Config;
use blimp_session::fly::{
    fly, FlyError, FlyOutputs, FlySettings, FlySummary, Prepared, ValidFlySettings, Vehicle,
};
use blimp_session::FAILSAFE_COMMAND;
use blimp_sim::SimEnv;

/// The simulator behind a link that goes silent (no readings, health down)
/// over `[silent_from_s, silent_until_s)`, and that remembers what it was
/// told when commanding stopped.
struct ScriptedLink {
    sim: SimEnv,
    t_s: f64,
    silent_from_s: f64,
    silent_until_s: f64,
    commands_while_silent: Vec<f64>,
    stopped_with: Option<(MotorCommand, String)>,
    outages: u64,
    was_up: bool,
}

impl ScriptedLink {
    fn new(config: &Config, silent_from_s: f64, silent_until_s: f64) -> ScriptedLink {
        ScriptedLink {
            sim: SimEnv::new(config.sim.clone()).expect("the default simulator"),
            t_s: 0.0,
            silent_from_s,
            silent_until_s,
            commands_while_silent: Vec::new(),
            stopped_with: None,
            outages: 0,
            was_up: true,
        }
    }

    fn silent(&self) -> bool {
        (self.silent_from_s..self.silent_until_s).contains(&self.t_s)
    }
}

impl Env for ScriptedLink {
    fn spec(&self) -> EnvSpec {
        self.sim.spec()
    }

    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError> {
        self.t_s = 0.0;
        self.sim.reset(seed)
    }

    fn health(&self) -> Option<EnvHealth> {
        Some(EnvHealth {
            up: !self.silent(),
            ..EnvHealth::default()
        })
    }

    fn step(&mut self, command: MotorCommand) -> Result<Step, EnvError> {
        if self.silent() {
            self.commands_while_silent.push(command.value());
        }
        let mut step = self.sim.step(command)?;
        self.t_s += self.sim.spec().tick_s;
        let silent = self.silent();
        if silent {
            step.observation.readings.clear();
            if self.was_up {
                self.outages += 1;
            }
        }
        self.was_up = !silent;
        Ok(step)
    }
}

impl GroundTruth for ScriptedLink {
    /// A real blimp's link knows no true state.
    fn true_state(&self) -> Option<TrueState> {
        None
    }
}

impl Vehicle for ScriptedLink {
    fn link_health(&self) -> LinkHealth {
        LinkHealth {
            up: !self.silent(),
            outages: self.outages,
            ..LinkHealth::default()
        }
    }

    fn stop_commanding(&mut self, failsafe: MotorCommand, why: &str) -> Result<(), EnvError> {
        self.stopped_with = Some((failsafe, why.to_owned()));
        Ok(())
    }
}

fn settings(controller: &str, seconds: f64, resume: Option<&Path>) -> ValidFlySettings {
    FlySettings {
        link: "udp://127.0.0.1:9".into(),
        controller: controller.into(),
        seconds,
        hold_seconds: 0.0,
        checkpoint_every_s: 10.0,
        link_timeout_s: 1.0,
        speed: 1.0,
        seed: 3,
        resume: resume.map(Path::to_path_buf),
        cache_dir: std::env::temp_dir().join("blimp-rl-session-fly-dp-cache"),
    }
    .check()
    .expect("valid settings")
}

/// Fly `settings` on `link` into `out`; the outcome and whether the
/// final failsafe went out.
fn fly_on(
    config: &Config,
    settings: &ValidFlySettings,
    link: &mut ScriptedLink,
    out: &Path,
) -> Result<FlySummary, Box<FlyError>> {
    let prepared = settings.prepare(config).expect("prepared");
    let outputs = FlyOutputs {
        out: out.to_path_buf(),
        resolution: Resolution::SCREEN,
    };
    let stop = AtomicBool::new(false);
    let outcome = fly(config, settings, prepared, link, &outputs, &stop, &mut []);
    assert!(outcome.failsafe_not_sent.is_none());
    outcome.result.map_err(Box::new)
}

fn learned(summary: FlySummary) -> Box<blimp_session::fly::LearnedFlight> {
    match summary {
        FlySummary::Learned(s) => s,
        FlySummary::Fixed(_) => panic!("a fixed controller's summary"),
    }
}

#[test]
fn the_failsafe_holds_while_the_link_is_down_and_learning_goes_on_after() {
    let config = Config::default();
    let dir = tempfile::tempdir().expect("a folder");
    let mut link = ScriptedLink::new(&config, 20.0, 25.0);
    let summary = learned(
        fly_on(
            &config,
            &settings("learner", 40.0, None),
            &mut link,
            dir.path(),
        )
        .expect("flown"),
    );
    // Every command while the link was silent (after the pilot's first
    // decision in the silence) was the failsafe's.
    let late: Vec<f64> = link.commands_while_silent.iter().skip(6).copied().collect();
    assert!(!late.is_empty());
    assert!(
        late.iter().all(|c| *c == FAILSAFE_COMMAND.value()),
        "{late:?}"
    );
    use blimp_core::EventKind;
    let said: Vec<&EventKind> = summary.events.iter().map(|e| &e.kind).collect();
    assert!(
        said.iter().any(|e| matches!(
            e,
            EventKind::LinkLost {
                learning_paused: true,
                ..
            }
        )),
        "{said:?}"
    );
    assert!(
        said.iter()
            .any(|e| matches!(e, EventKind::LinkBack { learning: true })),
        "{said:?}"
    );
    assert_eq!(summary.link_health.outages, 1);
    assert!((summary.seconds_flown - 40.0).abs() < 1e-9);
    assert!(summary.samples > 0, "learned before and after the gap");
    // Commanding stops with the failsafe, the flight having finished.
    let (command, why) = link.stopped_with.expect("commanding stopped");
    assert_eq!(command, FAILSAFE_COMMAND);
    assert_eq!(why, "finished");
    for file in [
        "model.json",
        "trace.csv",
        "readings.csv",
        "policy.csv",
        "altitude.png",
        "summary.json",
        "checkpoint.json",
    ] {
        assert!(dir.path().join(file).is_file(), "{file}");
    }
}

#[test]
fn a_flight_resumes_from_its_checkpoint_with_what_it_had_learned() {
    let config = Config::default();
    let first = tempfile::tempdir().expect("a folder");
    let mut link = ScriptedLink::new(&config, f64::INFINITY, f64::INFINITY);
    let before = learned(
        fly_on(
            &config,
            &settings("learner", 30.0, None),
            &mut link,
            first.path(),
        )
        .expect("flown"),
    );
    let second = tempfile::tempdir().expect("a folder");
    let resumed_settings = settings("learner", 20.0, Some(first.path()));
    let prepared = resumed_settings.prepare(&config).expect("resumed");
    let Prepared::Learner { resumed_from, .. } = &prepared else {
        panic!("the learner");
    };
    let from = resumed_from
        .as_ref()
        .expect("resumed from the first flight");
    assert_eq!(from.samples, before.samples);
    assert_eq!(from.returns, before.returns);
    assert!((from.learning_s - 30.0).abs() < 1e-9, "{from:?}");
    let mut link = ScriptedLink::new(&config, f64::INFINITY, f64::INFINITY);
    let after =
        learned(fly_on(&config, &resumed_settings, &mut link, second.path()).expect("flown"));
    assert!((after.learning_seconds_total - 50.0).abs() < 1e-9);
    assert!(after.returns > before.returns);
}

#[test]
fn a_learns_model_is_resumed_from_its_summarys_learning_time() {
    let config = Config::default();
    let dir = tempfile::tempdir().expect("a folder");
    let mut learner = config
        .learner(1, blimp_learn::gp_q::FitMode::Deterministic)
        .expect("learner");
    let reference = vec![0.0; blimp_baseline::policy_error_grid().len()];
    let schedule = blimp_session::Schedule {
        seconds: 30.0,
        seed: 1,
        checkpoints: &[],
        keep_truth: false,
    };
    learner = blimp_session::learn_online(&config, learner, &reference, schedule, &mut [])
        .expect("learned")
        .learner;
    blimp_learn::gp_q::ModelFile::of(learner.q(), learner.config())
        .save(&dir.path().join("model.json"))
        .expect("saved");
    std::fs::write(dir.path().join("summary.json"), r#"{"seconds": 30.0}"#).expect("summary");
    let prepared = settings("learner", 10.0, Some(dir.path()))
        .prepare(&config)
        .expect("resumed");
    let Prepared::Learner { resumed_from, .. } = prepared else {
        panic!("the learner");
    };
    assert!((resumed_from.expect("resumed").learning_s - 30.0).abs() < 1e-9);
    // A folder with neither file is refused, naming it.
    let empty = tempfile::tempdir().expect("a folder");
    let refused = settings("learner", 10.0, Some(empty.path()))
        .prepare(&config)
        .err()
        .expect("nothing to resume");
    assert!(
        matches!(refused, FlyError::NothingToResume { .. }),
        "{refused}"
    );
    assert_eq!(
        blimp_session::classify(&refused),
        Some(blimp_session::ErrorClass::NoInput)
    );
}

#[test]
fn a_fixed_controller_flies_behind_the_failsafe() {
    let config = Config::default();
    let dir = tempfile::tempdir().expect("a folder");
    let mut link = ScriptedLink::new(&config, 10.0, 13.0);
    let summary = fly_on(
        &config,
        &settings("constant:0.3", 20.0, None),
        &mut link,
        dir.path(),
    )
    .expect("flown");
    let FlySummary::Fixed(summary) = summary else {
        panic!("a fixed controller's summary");
    };
    assert_eq!(summary.controller, "constant:0.3");
    // The constant decides once a second: from the first decision in the
    // silence on, the failsafe.
    let late: Vec<f64> = link
        .commands_while_silent
        .iter()
        .skip(10)
        .copied()
        .collect();
    assert!(!late.is_empty());
    assert!(
        late.iter().all(|c| *c == FAILSAFE_COMMAND.value()),
        "{late:?}"
    );
    assert_eq!(summary.events.len(), 2, "{:?}", summary.events);
    assert!(dir.path().join("readings.csv").is_file());
    assert!(
        !dir.path().join("model.json").exists(),
        "nothing was learned"
    );
}

/// A learning flight into `out` ends refusing `file` alone, as an I/O failure.
fn assert_outputs_refused(config: &Config, out: &Path, file: &str) {
    let mut link = ScriptedLink::new(config, f64::INFINITY, f64::INFINITY);
    let refused = fly_on(config, &settings("learner", 10.0, None), &mut link, out)
        .expect_err("an output failed");
    let FlyError::Outputs { names, .. } = refused.as_ref() else {
        panic!("not an output failure: {refused}");
    };
    assert_eq!(names, &[file.to_string()]);
    assert_eq!(
        blimp_session::classify(refused.as_ref()),
        Some(blimp_session::ErrorClass::Io)
    );
}

#[test]
fn files_that_cannot_be_written_are_named_and_the_rest_are_written() {
    let config = Config::default();
    let dir = tempfile::tempdir().expect("a folder");
    // A folder where readings.csv should be: that file cannot be created.
    std::fs::create_dir(dir.path().join("readings.csv")).expect("in the way");
    assert_outputs_refused(&config, dir.path(), "readings.csv");
    // What was learned landed, and the summary says what did not.
    assert!(dir.path().join("model.json").is_file());
    assert!(dir.path().join("trace.csv").is_file());
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.path().join("summary.json")).expect("summary written"),
    )
    .expect("JSON");
    let not_written = summary["outputs_not_written"].as_array().expect("a list");
    assert_eq!(not_written.len(), 1);
    assert!(
        not_written[0]
            .as_str()
            .is_some_and(|s| s.starts_with("readings.csv:")),
        "{not_written:?}"
    );
}

#[test]
fn settings_out_of_range_are_refused_by_flag_before_anything_flies() {
    let base = FlySettings {
        link: "udp://127.0.0.1:9".into(),
        controller: "learner".into(),
        seconds: 10.0,
        hold_seconds: 0.0,
        checkpoint_every_s: 10.0,
        link_timeout_s: 1.0,
        speed: 1.0,
        seed: 0,
        resume: None,
        cache_dir: "unused".into(),
    };
    let refused = |s: FlySettings| s.check().expect_err("refused").to_string();
    assert!(refused(FlySettings {
        speed: 0.0,
        ..base.clone()
    })
    .starts_with("--speed must be a number in"));
    assert!(refused(FlySettings {
        checkpoint_every_s: f64::NAN,
        ..base.clone()
    })
    .starts_with("--checkpoint-every"));
    assert!(refused(FlySettings {
        controller: "pd2t2".into(),
        resume: Some("x".into()),
        ..base.clone()
    })
    .contains("--resume continues learning"));
    let link = FlySettings {
        link: "http://nowhere".into(),
        ..base
    }
    .check()
    .expect_err("no such scheme");
    // An address that is not one is the flag's fault (64), and the
    // message lists every scheme there is.
    assert_eq!(
        blimp_session::classify(&link),
        Some(blimp_session::ErrorClass::Usage)
    );
    assert!(link.to_string().contains("mavlink+udp://"), "{link}");
}
