//! `blimp fly`: the GP learner on a gondola over a link, in real time (or
//! faster against a fast sim-server). The supervision (failsafe, learning
//! paused and resumed, checkpoints) is `blimp_online::Pilot`; this opens the
//! link, flies the pilot through the flight loop, and writes the outputs.

use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context as _;
use blimp_baseline::{dp_reference, policy_error_against};
use blimp_core::{Controller, Env, MotorCommand};
use blimp_estimate::FilterStats;
use blimp_estimate::KalmanFilter;
use blimp_experiments::order::percentile;
use blimp_experiments::outputs::{
    estimated_altitude_plot, write_decisions, write_policy, write_readings, HyperparameterSummary,
};
use blimp_flight::config::Config;
use blimp_flight::controllers::{dp_policy, BuildContext, ControllerSpec};
use blimp_flight::{fly, DecisionEvent, FlightObserver, FlightPlan, ObserverError, TickRecord};
use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_link::auth::LinkKey;
use blimp_link::mav::Severity;
use blimp_link::{AnyAddress, LinkConfig, LinkEnv, LinkHealth};
use blimp_online::{
    Checkpoint, DecisionLog, GroundStationReports, Guarded, Pilot, PilotSettings, TruthLog,
    FAILSAFE_COMMAND,
};
use serde::Serialize;

use super::signals::stop_flag;
use crate::cli::FlyArgs;

/// What the pilot notes (link lost, learning done), printed as it happens.
struct EventLines {
    printed: usize,
}

impl FlightObserver for EventLines {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        for (t_s, what) in &event.controller.events()[self.printed..] {
            eprintln!("[{t_s:7.1} s] {what}");
        }
        self.printed = event.controller.events().len();
        Ok(())
    }
}

/// Where this flight started from, when it resumed one.
#[derive(Serialize)]
struct Resumed {
    dir: String,
    samples: usize,
    learning_s: f64,
    returns: u64,
}

#[derive(Serialize)]
struct Summary {
    link: String,
    speed: f64,
    seconds_flown: f64,
    learning_seconds: f64,
    learning_seconds_total: f64,
    hold_seconds: f64,
    resumed_from: Option<Resumed>,
    samples: usize,
    returns: u64,
    stopped_by_signal: bool,
    link_health: LinkHealth,
    /// What the filter did with the readings: fused, gated as spikes,
    /// rejected as impossible in the hall, restarts.
    filter: FilterStats,
    events: Vec<(f64, String)>,
    /// Files that could not be written, and why (a full disk, say).
    outputs_not_written: Vec<String>,
    checkpoints_written: u64,
    checkpoint_errors: Vec<String>,
    decision_p99_ms: f64,
    policy_error_vs_dp: f64,
    hold_rms_error_estimated_m: Option<f64>,
    hyperparameters: HyperparameterSummary,
    wall_seconds: f64,
}

/// The stop flag, the blimp behind its link (a gondola or a MAVLink
/// vehicle), and a fresh filter: what every flight over a link starts with.
fn open_gondola(
    args: &FlyArgs,
    config: &Config,
    address: &AnyAddress,
    key: Option<LinkKey>,
) -> anyhow::Result<(Arc<std::sync::atomic::AtomicBool>, LinkEnv, KalmanFilter)> {
    let stop = stop_flag()?;
    let link_config = LinkConfig {
        speed: args.speed,
        link_timeout_s: args.link_timeout,
        max_height_m: config.sim.hall.ceiling_m,
        ..LinkConfig::default()
    };
    let env = LinkEnv::open(address, link_config, key, Arc::clone(&stop))?;
    let filter = KalmanFilter::new(config.filter.clone())?;
    Ok((stop, env, filter))
}

/// The ground-station observer of a MAVLink flight, if this is one.
fn ground_reports(env: &LinkEnv) -> Option<GroundStationReports> {
    env.ground_station().map(GroundStationReports::new)
}

/// The files a flight writes at its end, each tried whatever happened to
/// the others: on a full disk the model (written first) may still land,
/// and the summary says which files did not.
#[derive(Default)]
struct Outputs {
    failed: Vec<(String, anyhow::Error)>,
}

impl Outputs {
    fn write(&mut self, name: &str, write: impl FnOnce() -> anyhow::Result<()>) {
        if let Err(e) = write() {
            self.failed.push((name.to_string(), e));
        }
    }

    /// `name: why` for each file not written, for the summary.
    fn not_written(&self) -> Vec<String> {
        self.failed
            .iter()
            .map(|(name, e)| format!("{name}: {e:#}"))
            .collect()
    }

    /// `Err` naming every file not written (its cause an I/O error, so the
    /// exit code says so), or `Ok`.
    fn finish(mut self, out: &Path) -> anyhow::Result<()> {
        if self.failed.is_empty() {
            return Ok(());
        }
        let names: Vec<String> = self.failed.iter().map(|(n, _)| n.clone()).collect();
        let (_, first) = self.failed.remove(0);
        Err(first.context(format!(
            "the flight ended but {} could not be written in {} (the rest was)",
            names.join(", "),
            out.display()
        )))
    }
}

/// Why a flight's commanding ends, for the vehicle's ground station.
fn stop_reason<T, E>(flown: &Result<T, E>) -> &'static str {
    if flown.is_err() {
        "failed"
    } else if super::signals::stop_requested() {
        "stopped by a signal"
    } else {
        "finished"
    }
}

/// `--controller`'s default: the GP learner, learning online.
const LEARNER: &str = "learner";

/// What a flight of a fixed controller leaves in `summary.json`.
#[derive(Serialize)]
struct FixedSummary {
    link: String,
    controller: String,
    speed: f64,
    seconds_flown: f64,
    stopped_by_signal: bool,
    link_health: LinkHealth,
    /// What the filter did with the readings.
    filter: FilterStats,
    events: Vec<(f64, String)>,
    /// Files that could not be written, and why (a full disk, say).
    outputs_not_written: Vec<String>,
    /// RMS of the estimated height's error over the flight after the first
    /// 60 s (the settled hold; hardware has no true height), metres.
    settled_rms_error_estimated_m: Option<f64>,
    wall_seconds: f64,
}

/// Fly a fixed controller (PD^2-T_2, a model learned on the simulator, a
/// constant) on the gondola for `--seconds` plus `--hold-seconds`, behind
/// the link failsafe; write readings.csv, summary.json and altitude.png / .svg.
fn fly_fixed(
    args: &FlyArgs,
    config: &Config,
    address: &AnyAddress,
    spec: &ControllerSpec,
    wall: Instant,
) -> anyhow::Result<ExitCode> {
    let inner = spec.build(BuildContext {
        config,
        cache_dir: &args.cache,
    })?;
    let mut controller = Guarded::new(inner);
    let resolution = args.figures.resolution()?;
    let key = super::keys::link_key(&args.key, "fly", matches!(address, AnyAddress::Mavlink(_)))?;
    let out = super::output_folder("fly", &args.output)?;
    let (stop, mut env, mut filter) = open_gondola(args, config, address, key)?;
    let plan = FlightPlan {
        seconds: args.seconds + args.hold_seconds,
        seed: args.seed,
        target_m: config.flight.target_m,
    };
    if !args.quiet {
        eprintln!(
            "flying {} with {} at {}x real time for {} s",
            address, args.controller, args.speed, plan.seconds
        );
    }
    let mut ticks = TruthLog::default();
    let mut lines = EventLines { printed: 0 };
    let mut ground = ground_reports(&env);
    let flown = {
        let mut observers: Vec<&mut dyn FlightObserver> = vec![&mut ticks];
        if !args.quiet {
            observers.push(&mut lines);
        }
        if let Some(ground) = ground.as_mut() {
            observers.push(ground);
        }
        fly(
            &mut env,
            &mut filter,
            &mut controller,
            &plan,
            &mut observers,
        )
    };
    let (failsafe, _) = MotorCommand::clamped(FAILSAFE_COMMAND);
    if let Err(e) = env.stop_commanding(failsafe, stop_reason(&flown)) {
        eprintln!("warning: the final failsafe command could not be sent: {e}");
    }
    let flown = flown.map_err(|e| anyhow::Error::new(e).context("the flight stopped"))?;
    let stopped = stop.load(Ordering::Relaxed);
    let seconds_flown = flown.ticks as f64 * env.spec().tick_s;
    let target_m = config.flight.target_m;
    let mut outputs = Outputs::default();
    outputs.write("readings.csv", || {
        write_readings(&out.join("readings.csv"), &ticks)
    });
    // The figure writes PD^2-T_2 with its glyphs, as every figure does.
    let shown = if args.controller == "pd2t2" {
        blimp_experiments::outputs::PD2T2_FIGURE_LABEL
    } else {
        args.controller.as_str()
    };
    let title = format!("Flying {address} with {shown} (estimated height)");
    outputs.write("altitude.png/.svg", || {
        estimated_altitude_plot(
            &out.join("altitude"),
            resolution,
            &title,
            &ticks,
            &[],
            target_m,
        )
    });
    let settled: Vec<f64> = ticks
        .ticks
        .iter()
        .filter(|t| t.t_s > 60.0 && t.estimate.initialised)
        .map(|t| (t.estimate.height_m - target_m).powi(2))
        .collect();
    let summary = FixedSummary {
        link: address.to_string(),
        controller: args.controller.clone(),
        speed: args.speed,
        seconds_flown,
        stopped_by_signal: stopped,
        link_health: env.link_health().clone(),
        filter: filter.stats(),
        events: controller.events().to_vec(),
        outputs_not_written: outputs.not_written(),
        settled_rms_error_estimated_m: (!settled.is_empty())
            .then(|| (settled.iter().sum::<f64>() / settled.len() as f64).sqrt()),
        wall_seconds: wall.elapsed().as_secs_f64(),
    };
    let text = serde_json::to_string_pretty(&summary)?;
    let path = out.join("summary.json");
    outputs.write("summary.json", || {
        std::fs::write(&path, text.clone() + "\n")
            .with_context(|| format!("cannot write {}", path.display()))
    });
    outputs.finish(&out)?;
    if args.json {
        println!("{text}");
    } else {
        println!(
            "flew {} for {seconds_flown:.0} s{}: {} outages ({:.1} s lost), settled estimated RMS {}; wrote {}",
            args.controller,
            if stopped { " (stopped by signal)" } else { "" },
            summary.link_health.outages,
            summary.link_health.seconds_lost,
            summary
                .settled_rms_error_estimated_m
                .map_or("none (60 s or less)".to_string(), |m| format!("{m:.3} m")),
            out.display()
        );
    }
    Ok(super::signals::exit_code())
}

/// Where `--resume DIR` starts: the checkpoint of a `blimp fly` in DIR, or
/// else the model of a `blimp learn` in DIR (learned on the simulator, say),
/// which learns on from its samples, exploring from the point of the
/// schedule its learning time (DIR/summary.json `seconds`) reached.
fn resume_point(dir: &Path, config: &Config, seed: u64) -> anyhow::Result<Checkpoint> {
    if dir.join("checkpoint.json").exists() {
        return Ok(Checkpoint::load(dir)?);
    }
    let model_path = dir.join("model.json");
    if !model_path.exists() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!(
                "--resume {}: neither checkpoint.json (of a fly) nor model.json (of a learn) is there",
                dir.display()
            ),
        )
        .into());
    }
    let (model, _) = ModelFile::load(&model_path)?;
    let learned_s = std::fs::read(dir.join("summary.json"))
        .ok()
        .and_then(|bytes| serde_json::from_slice::<serde_json::Value>(&bytes).ok())
        .and_then(|summary| summary["seconds"].as_f64())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .unwrap_or(0.0);
    Ok(Checkpoint::of_learned_model(
        model,
        learned_s,
        seed,
        config.epsilon.clone(),
    ))
}

pub fn run(args: &FlyArgs) -> anyhow::Result<ExitCode> {
    let wall = Instant::now();
    let config = Config::load_or_default(args.config.as_deref())?;
    let address: AnyAddress = args.link.parse()?;
    const LONGEST_S: f64 = blimp_flight::LONGEST_FLIGHT_S;
    for (name, value, least, most) in [
        ("--seconds", args.seconds, 0.0, LONGEST_S),
        ("--hold-seconds", args.hold_seconds, 0.0, LONGEST_S),
        ("--checkpoint-every", args.checkpoint_every, 1.0, LONGEST_S),
        (
            "--link-timeout",
            args.link_timeout,
            0.1,
            blimp_link::TIMEOUT_MAX_S,
        ),
        (
            "--speed",
            args.speed,
            blimp_link::SPEED_MIN,
            blimp_link::SPEED_MAX,
        ),
    ] {
        if !(least..=most).contains(&value) {
            return crate::exit::usage(format!(
                "{name} must be a number in [{least}, {most}], not {value}"
            ));
        }
    }
    if args.controller != LEARNER {
        if args.resume.is_some() {
            return crate::exit::usage(
                "--resume continues learning: it goes with --controller learner only",
            );
        }
        let spec: ControllerSpec = args.controller.parse()?;
        return fly_fixed(args, &config, &address, &spec, wall);
    }
    let resumed = match args.resume.as_deref() {
        Some(dir) => {
            let checkpoint = resume_point(dir, &config, args.seed)?;
            let learner = checkpoint.learner(dir, FitMode::Background)?;
            Some((dir, checkpoint, learner))
        }
        None => None,
    };
    let resolution = args.figures.resolution()?;
    let key = super::keys::link_key(&args.key, "fly", matches!(address, AnyAddress::Mavlink(_)))?;
    let out = super::output_folder("fly", &args.output)?;

    let (learner, seed, epsilon, resumed_from, earlier_s) = match resumed {
        Some((dir, c, learner)) => {
            // Before this flight adds any: exactly what the checkpoint held.
            let samples = learner.q().samples();
            eprintln!(
                "resuming from {}: {samples} samples, {:.0} s learned, {} returns",
                dir.display(),
                c.learning_s,
                c.returns
            );
            let from = Resumed {
                dir: dir.display().to_string(),
                samples,
                learning_s: c.learning_s,
                returns: c.returns,
            };
            (learner, c.seed, c.epsilon, Some(from), c.learning_s)
        }
        None => {
            let q = GpQ::new(config.gp.clone(), FitMode::Background, &config.learn)?;
            let learner =
                MonteCarloLearner::new(q, config.learn.clone(), config.epsilon.clone(), args.seed)?;
            (learner, args.seed, config.epsilon.clone(), None, 0.0)
        }
    };

    let (stop, mut env, mut filter) = open_gondola(args, &config, &address, key)?;
    let mut pilot = Pilot::new(
        learner,
        PilotSettings {
            learn_seconds: args.seconds,
            checkpoint_every_s: args.checkpoint_every,
            checkpoint_path: out.join("checkpoint.json"),
            seed,
            epsilon,
        },
    );
    let plan = FlightPlan {
        seconds: args.seconds + args.hold_seconds,
        seed,
        target_m: config.flight.target_m,
    };
    if !args.quiet && !args.tui {
        eprintln!(
            "flying {} at {}x real time: {} s learning{}; checkpoints every {} s to {}",
            address,
            args.speed,
            args.seconds,
            if args.hold_seconds > 0.0 {
                format!(" + {} s hold", args.hold_seconds)
            } else {
                String::new()
            },
            args.checkpoint_every,
            out.join("checkpoint.json").display()
        );
    }
    let mut ticks = TruthLog::default();
    let mut decisions = DecisionLog::default();
    let mut lines = EventLines { printed: 0 };
    let mut ground = ground_reports(&env);
    if let (Some(ground), Some(from)) = (ground.as_ref(), resumed_from.as_ref()) {
        ground.text(
            Severity::Notice,
            format!(
                "blimp-rl resumed: {} samples, {:.0} s learned",
                from.samples, from.learning_s
            ),
        );
    }
    let mut view = if args.tui {
        let title = format!("blimp fly {address}");
        Some(blimp_view::LiveView::start(title, config.flight.target_m)?)
    } else {
        None
    };
    let flown = {
        let mut observers: Vec<&mut dyn FlightObserver> = vec![&mut ticks, &mut decisions];
        match view.as_mut() {
            Some(view) => observers.push(view),
            None if !args.quiet => observers.push(&mut lines),
            None => {}
        }
        if let Some(ground) = ground.as_mut() {
            observers.push(ground);
        }
        fly(&mut env, &mut filter, &mut pilot, &plan, &mut observers)
    };
    // Whatever happened, the motors go to failsafe first (a MAVLink
    // vehicle's override is released to its own failsafe).
    let (failsafe, _) = MotorCommand::clamped(FAILSAFE_COMMAND);
    let failsafe_sent = env.stop_commanding(failsafe, stop_reason(&flown));
    // Leave the live view before anything is printed.
    drop(view);
    if let Err(e) = failsafe_sent {
        eprintln!("warning: the final failsafe command could not be sent: {e}");
    }
    let flown = match flown {
        Ok(flown) => flown,
        Err(e) => {
            // Keep what was learned before the failure (if anything was).
            if let Some(last) = pilot.last_decision_t_s() {
                pilot.finish(last);
            }
            return Err(anyhow::Error::new(e).context(format!(
                "the flight stopped (checkpoint, if any, in {})",
                out.display()
            )));
        }
    };
    let stopped = stop.load(Ordering::Relaxed);
    let seconds_flown = flown.ticks as f64 * env.spec().tick_s;
    let last_t = seconds_flown.min(args.seconds);
    pilot.finish(last_t);

    let dp = dp_policy(&config, &args.cache)?;
    let policy_error =
        policy_error_against(&dp_reference(&dp), |d, v| pilot.learner().greedy(d, v));
    let learner = pilot.learner();
    let target_m = config.flight.target_m;
    // What was learned first: it is what a full disk must not take.
    let mut outputs = Outputs::default();
    outputs.write("model.json", || {
        Ok(ModelFile::of(learner.q(), learner.config()).save(&out.join("model.json"))?)
    });
    outputs.write("trace.csv", || {
        write_decisions(&out.join("trace.csv"), &decisions.decisions)
    });
    outputs.write("readings.csv", || {
        write_readings(&out.join("readings.csv"), &ticks)
    });
    outputs.write("policy.csv/.png/.svg", || {
        write_policy(&out, resolution, learner, &dp, config.flight.target_m)
    });
    let title = format!("Flying {address} (estimated height; learning, then hold)");
    outputs.write("altitude.png/.svg", || {
        estimated_altitude_plot(
            &out.join("altitude"),
            resolution,
            &title,
            &ticks,
            &decisions.decisions,
            target_m,
        )
    });
    let hold: Vec<f64> = ticks
        .ticks
        .iter()
        .filter(|t| t.t_s > args.seconds && t.estimate.initialised)
        .map(|t| (t.estimate.height_m - target_m).powi(2))
        .collect();
    let decision_ms: Vec<f64> = decisions
        .decisions
        .iter()
        .map(|d| d.choose_s * 1e3)
        .collect();
    let summary = Summary {
        link: address.to_string(),
        speed: args.speed,
        seconds_flown,
        learning_seconds: last_t,
        learning_seconds_total: earlier_s + last_t,
        hold_seconds: (seconds_flown - args.seconds).max(0.0),
        resumed_from,
        samples: learner.q().samples(),
        returns: learner.q().returns(),
        stopped_by_signal: stopped,
        link_health: env.link_health().clone(),
        filter: filter.stats(),
        events: pilot.events().to_vec(),
        outputs_not_written: outputs.not_written(),
        checkpoints_written: pilot.checkpoints_written(),
        checkpoint_errors: pilot.checkpoint_errors().to_vec(),
        decision_p99_ms: percentile(&decision_ms, 0.99),
        policy_error_vs_dp: policy_error,
        hold_rms_error_estimated_m: (!hold.is_empty())
            .then(|| (hold.iter().sum::<f64>() / hold.len() as f64).sqrt()),
        hyperparameters: HyperparameterSummary::of(learner),
        wall_seconds: wall.elapsed().as_secs_f64(),
    };
    let path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary)?;
    outputs.write("summary.json", || {
        std::fs::write(&path, text.clone() + "\n")
            .with_context(|| format!("cannot write {}", path.display()))
    });
    outputs.finish(&out)?;
    if args.json {
        println!("{text}");
        return Ok(super::signals::exit_code());
    }
    println!(
        "flew {:.0} s{}: {} samples, {} outages ({:.1} s lost), {} deadline misses, policy error vs DP {:.1}; wrote {}",
        seconds_flown,
        if stopped { " (stopped by signal)" } else { "" },
        summary.samples,
        summary.link_health.outages,
        summary.link_health.seconds_lost,
        summary.link_health.deadline_misses,
        policy_error,
        out.display()
    );
    Ok(super::signals::exit_code())
}
