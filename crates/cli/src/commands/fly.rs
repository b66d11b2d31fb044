//! `blimp fly`: the GP learner on a gondola over a link, in real time (or
//! faster against a fast sim-server), with failsafes, checkpoints and resume.
//!
//! The flight loop is the same as `blimp learn`'s; the gondola is an `Env`.
//! A `Pilot` wraps the learner: it sends the failsafe command and stops
//! learning while the link is silent, freezes the policy for the hold, and
//! writes a checkpoint every `--checkpoint-every` seconds.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context as _;
use blimp_core::{Controller, ControllerError, Env, MotorCommand, StateEstimate};
use blimp_estimate::KalmanFilter;
use blimp_flight::config::Config;
use blimp_flight::controllers::dp_policy;
use blimp_flight::{fly, FlightPlan};
use blimp_baseline::{dp_reference, policy_error_against};
use blimp_learn::files::write_atomically;
use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{Decision, EpsilonSchedule, MonteCarloLearner, QFunction};
use blimp_link::{GondolaEnv, LinkAddress, LinkConfig, LinkHealth};
use blimp_plot::{time_series_with_panel, Series};
use serde::{Deserialize, Serialize};

use super::figures::percentile;
use super::learn::write_policy;
use super::online::TruthLog;
use super::signals::stop_flag;
use crate::cli::FlyArgs;

/// Format name and version of `checkpoint.json`.
const CHECKPOINT_FORMAT: &str = "blimp-rl fly checkpoint";
const CHECKPOINT_VERSION: u32 = 1;
/// The command sent while the link is silent and when a flight ends: motors
/// off, as the gondola's own failsafe (docs/protocol.md).
const FAILSAFE_COMMAND: f64 = 0.0;

/// Everything needed to continue learning where a flight stopped. The
/// Kalman filter's last estimate is kept for inspection only: a resumed
/// flight starts the filter from its first reading, because the blimp has
/// moved since. Likewise the return window (episodes cannot span a gap).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Checkpoint {
    format: String,
    version: u32,
    /// Learning seconds over all flights so far.
    learning_s: f64,
    /// Returns handed to the GP so far.
    returns: u64,
    /// The exploration seed of the first flight.
    seed: u64,
    /// The GP and the settings it was learned with.
    model: ModelFile,
    /// The exploration schedule (continued from `learning_s`).
    epsilon: EpsilonSchedule,
    /// The filter's last estimate.
    filter: StateEstimate,
    /// The link's counters at the time.
    link: LinkHealth,
    /// Unix time of writing, seconds.
    written_unix_s: u64,
}

impl Checkpoint {
    fn load(dir: &Path) -> anyhow::Result<Checkpoint> {
        let path = dir.join("checkpoint.json");
        let bytes = std::fs::read(&path)
            .with_context(|| format!("cannot read checkpoint {}", path.display()))?;
        let value: serde_json::Value = serde_json::from_slice(&bytes).with_context(|| {
            format!(
                "checkpoint {} is damaged (not JSON); nothing was resumed",
                path.display()
            )
        })?;
        let format = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        if format != CHECKPOINT_FORMAT || version != u64::from(CHECKPOINT_VERSION) {
            anyhow::bail!(
                "checkpoint {} is `{format}` version {version}; this build resumes `{CHECKPOINT_FORMAT}` version {CHECKPOINT_VERSION}",
                path.display()
            );
        }
        let checkpoint: Checkpoint = serde_json::from_value(value)
            .with_context(|| format!("checkpoint {} is incomplete or damaged", path.display()))?;
        checkpoint
            .model
            .learn
            .validate()
            .with_context(|| format!("checkpoint {}: learning settings", path.display()))?;
        Ok(checkpoint)
    }
}

/// The learner as the flight loop sees it when flying a gondola.
struct Pilot {
    learner: MonteCarloLearner<GpQ>,
    health: Arc<Mutex<LinkHealth>>,
    learn_seconds: f64,
    in_failsafe: bool,
    events: Vec<(f64, String)>,
    decisions: Vec<Decision>,
    checkpoint_every_s: f64,
    next_checkpoint_s: f64,
    checkpoint_path: PathBuf,
    checkpoints_written: u64,
    checkpoint_errors: Vec<String>,
    seed: u64,
    epsilon: EpsilonSchedule,
    last_estimate: Option<StateEstimate>,
    verbose: bool,
    live: Option<crate::live::LiveView>,
}

impl Pilot {
    fn note(&mut self, t_s: f64, what: String) {
        if let Some(view) = &mut self.live {
            view.state.event = Some(format!("{t_s:.0} s: {what}"));
        } else if self.verbose {
            eprintln!("[{t_s:7.1} s] {what}");
        }
        self.events.push((t_s, what));
    }

    fn health(&self) -> LinkHealth {
        self.health
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }

    fn checkpoint(&mut self, t_s: f64) {
        self.learner.q_mut().poll();
        let checkpoint = Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            learning_s: self.learner.learning_time_s(t_s.min(self.learn_seconds)),
            returns: self.learner.q().returns(),
            seed: self.seed,
            model: ModelFile::of(self.learner.q(), self.learner.config()),
            epsilon: self.epsilon.clone(),
            filter: self.last_estimate.unwrap_or(StateEstimate {
                t_s,
                height_m: 0.0,
                velocity_mps: 0.0,
                initialised: false,
            }),
            link: self.health(),
            written_unix_s: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
        };
        let written = serde_json::to_vec(&checkpoint)
            .map_err(|e| e.to_string())
            .and_then(|bytes| {
                write_atomically(&self.checkpoint_path, &bytes).map_err(|e| e.to_string())
            });
        match written {
            Ok(()) => self.checkpoints_written += 1,
            Err(e) => {
                let message = format!(
                    "checkpoint {} not written: {e}",
                    self.checkpoint_path.display()
                );
                self.note(t_s, message.clone());
                self.checkpoint_errors.push(message);
            }
        }
    }
}

impl Controller for Pilot {
    fn name(&self) -> String {
        "gp-mc over a link".into()
    }

    fn period_s(&self) -> f64 {
        self.learner.period_s()
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        let t_s = estimate.t_s;
        let up = self.health().up;
        if !up {
            if !self.in_failsafe {
                self.in_failsafe = true;
                self.learner.interrupt();
                self.note(
                    t_s,
                    "link lost: failsafe (motors off), learning paused".into(),
                );
            }
            return Ok(FAILSAFE_COMMAND);
        }
        if self.in_failsafe {
            self.in_failsafe = false;
            self.note(t_s, "link back: learning resumed".into());
        }
        if !estimate.initialised {
            // No reading yet: nothing to act on.
            return Ok(FAILSAFE_COMMAND);
        }
        self.last_estimate = Some(*estimate);
        if t_s >= self.learn_seconds && self.learner.is_learning() {
            self.checkpoint(t_s);
            self.learner.freeze();
            self.note(t_s, "learning done: flying the frozen greedy policy".into());
        }
        let action = self.learner.decide(estimate, target_m)?;
        if let Some(d) = self.learner.last_decision() {
            self.decisions.push(d);
            let link = Some(self.health());
            if let Some(view) = &mut self.live {
                let learner = &self.learner;
                // A terminal that cannot be drawn on must not stop the flight.
                let _ = view.update(
                    &d,
                    estimate.height_m,
                    learner.q().fitted_numbers(),
                    link,
                    |d, v| learner.greedy(d, v),
                );
            }
        }
        if self.learner.is_learning() && t_s >= self.next_checkpoint_s {
            self.checkpoint(t_s);
            self.next_checkpoint_s += self.checkpoint_every_s;
        }
        Ok(action)
    }

    fn reset(&mut self) {
        self.learner.reset();
    }
}

#[derive(Serialize)]
struct Summary {
    link: String,
    speed: f64,
    seconds_flown: f64,
    learning_seconds: f64,
    learning_seconds_total: f64,
    hold_seconds: f64,
    resumed_from: Option<serde_json::Value>,
    samples: usize,
    returns: u64,
    stopped_by_signal: bool,
    link_health: LinkHealth,
    events: Vec<(f64, String)>,
    checkpoints_written: u64,
    checkpoint_errors: Vec<String>,
    decision_p99_ms: f64,
    policy_error_vs_dp: f64,
    hold_rms_error_estimated_m: Option<f64>,
    hyperparameters: serde_json::Value,
    wall_seconds: f64,
}

fn write_trace(path: &Path, decisions: &[Decision]) -> anyhow::Result<()> {
    let mut csv = csv::Writer::from_path(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    csv.write_record([
        "t_s", "d_m", "v_mps", "action", "epsilon", "random", "samples",
    ])?;
    for d in decisions {
        csv.write_record([
            d.t_s.to_string(),
            d.state[0].to_string(),
            d.state[1].to_string(),
            d.action.to_string(),
            d.epsilon.to_string(),
            u8::from(d.random).to_string(),
            d.samples.to_string(),
        ])?;
    }
    csv.flush()?;
    Ok(())
}

pub fn run(args: &FlyArgs) -> anyhow::Result<ExitCode> {
    let wall = Instant::now();
    let config = Config::load_or_default(args.config.as_deref())?;
    let address: LinkAddress = args.link.parse()?;
    for (name, value, least) in [
        ("--seconds", args.seconds, 0.0),
        ("--hold-seconds", args.hold_seconds, 0.0),
        ("--checkpoint-every", args.checkpoint_every, 1.0),
        ("--link-timeout", args.link_timeout, 0.1),
    ] {
        if !(value.is_finite() && value >= least) {
            anyhow::bail!("{name} must be a number of at least {least}, not {value}");
        }
    }
    let resumed = args.resume.as_deref().map(Checkpoint::load).transpose()?;
    let out = args
        .out
        .clone()
        .or_else(|| args.resume.clone())
        .unwrap_or_else(|| super::timestamped_out("fly"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;

    let (learner, seed, epsilon) = match &resumed {
        Some(c) => {
            let q = GpQ::resume(
                c.model.gp.clone(),
                c.model.gp_q.clone(),
                FitMode::Background,
                &c.model.learn,
                c.returns,
            )?;
            // A fresh exploration stream: the first flight's would repeat.
            let mut learner = MonteCarloLearner::new(
                q,
                c.model.learn.clone(),
                c.epsilon.clone(),
                c.seed + c.returns,
            )?;
            learner.continue_after(c.learning_s, c.returns);
            (learner, c.seed, c.epsilon.clone())
        }
        None => {
            let q = GpQ::new(config.gp.clone(), FitMode::Background, &config.learn)?;
            let learner =
                MonteCarloLearner::new(q, config.learn.clone(), config.epsilon.clone(), args.seed)?;
            (learner, args.seed, config.epsilon.clone())
        }
    };
    // Before this flight adds any: exactly what the checkpoint held.
    let resumed_samples = learner.q().samples();
    if let Some(c) = &resumed {
        eprintln!(
            "resuming from {}: {} samples, {:.0} s learned, {} returns",
            args.resume
                .as_deref()
                .map_or(String::new(), |p| p.display().to_string()),
            resumed_samples,
            c.learning_s,
            c.returns
        );
    }
    let resumed_info = resumed.as_ref().map(|c| {
        serde_json::json!({
            "dir": args.resume.as_ref().map(|p| p.display().to_string()),
            "samples": resumed_samples,
            "learning_s": c.learning_s,
            "returns": c.returns,
        })
    });
    let earlier_s = resumed.as_ref().map_or(0.0, |c| c.learning_s);

    let stop = stop_flag()?;
    let transport = blimp_link::transport::open(&address)?;
    let link_config = LinkConfig {
        speed: args.speed,
        link_timeout_s: args.link_timeout,
        max_height_m: config.sim.hall.ceiling_m,
        ..LinkConfig::default()
    };
    let mut env = GondolaEnv::new(transport, link_config, Arc::clone(&stop))?;
    let mut filter = KalmanFilter::new(config.filter.clone())?;
    let mut pilot = Pilot {
        learner,
        health: env.health(),
        learn_seconds: args.seconds,
        in_failsafe: false,
        events: Vec::new(),
        decisions: Vec::new(),
        checkpoint_every_s: args.checkpoint_every,
        next_checkpoint_s: args.checkpoint_every,
        checkpoint_path: out.join("checkpoint.json"),
        checkpoints_written: 0,
        checkpoint_errors: Vec::new(),
        seed,
        epsilon,
        last_estimate: None,
        verbose: !args.quiet,
        live: if args.tui {
            Some(crate::live::LiveView::start(
                format!("blimp fly {address}"),
                config.flight.target_m,
            )?)
        } else {
            None
        },
    };
    let mut ticks = TruthLog::default();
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
    let flown = fly(&mut env, &mut filter, &mut pilot, &plan, &mut [&mut ticks]);
    // Whatever happened, the motors go to failsafe first.
    let (failsafe, _) = MotorCommand::clamped(FAILSAFE_COMMAND);
    let failsafe_sent = env.send_command(failsafe);
    // Leave the live view before anything is printed.
    pilot.live = None;
    if let Err(e) = failsafe_sent {
        eprintln!("warning: the final failsafe command could not be sent: {e}");
    }
    let flown = match flown {
        Ok(flown) => flown,
        Err(e) => {
            // Keep what was learned before the failure (if anything was).
            if let Some(last) = pilot.decisions.last().map(|d| d.t_s) {
                pilot.learner.q_mut().settle();
                if pilot.learner.is_learning() {
                    pilot.checkpoint(last);
                }
            }
            return Err(anyhow::Error::new(e).context(format!(
                "the flight stopped (checkpoint, if any, in {})",
                out.display()
            )));
        }
    };
    let stopped = stop.load(Ordering::Relaxed);
    let seconds_flown = flown.ticks as f64 * env.spec().tick_s;
    pilot.learner.q_mut().settle();
    let last_t = seconds_flown.min(args.seconds);
    if pilot.learner.is_learning() {
        pilot.checkpoint(last_t);
    }

    let dp = dp_policy(&config, &args.cache)?;
    let reference = dp_reference(&dp);
    let policy_error = policy_error_against(&reference, |d, v| pilot.learner.greedy(d, v));
    let learner = &pilot.learner;
    ModelFile::of(learner.q(), learner.config()).save(&out.join("model.json"))?;
    write_trace(&out.join("trace.csv"), &pilot.decisions)?;
    write_policy(&out, learner, &dp, config.flight.target_m)?;
    let target = config.flight.target_m;
    let heights = Series {
        label: "estimated height".into(),
        t_s: ticks.ticks.iter().map(|t| t.t_s).collect(),
        values: ticks.ticks.iter().map(|t| t.estimate.height_m).collect(),
    };
    let epsilon = Series {
        label: "epsilon".into(),
        t_s: pilot.decisions.iter().map(|d| d.t_s).collect(),
        values: pilot.decisions.iter().map(|d| d.epsilon).collect(),
    };
    if !heights.t_s.is_empty() && !epsilon.t_s.is_empty() {
        time_series_with_panel(
            &out.join("altitude.png"),
            &format!("Flying {address} (estimated height; learning, then hold)"),
            ("height (m)", &[heights], Some(target)),
            ("epsilon", &[epsilon]),
        )?;
    }
    let hold: Vec<f64> = ticks
        .ticks
        .iter()
        .filter(|t| t.t_s > args.seconds && t.estimate.initialised)
        .map(|t| (t.estimate.height_m - target).powi(2))
        .collect();
    let decision_ms: Vec<f64> = pilot.decisions.iter().map(|d| d.choose_s * 1e3).collect();
    let hyper = learner.q().gp().hyperparameters();
    let summary = Summary {
        link: address.to_string(),
        speed: args.speed,
        seconds_flown,
        learning_seconds: last_t,
        learning_seconds_total: earlier_s + last_t,
        hold_seconds: (seconds_flown - args.seconds).max(0.0),
        resumed_from: resumed_info,
        samples: learner.q().samples(),
        returns: learner.q().returns(),
        stopped_by_signal: stopped,
        link_health: pilot.health(),
        events: pilot.events.clone(),
        checkpoints_written: pilot.checkpoints_written,
        checkpoint_errors: pilot.checkpoint_errors.clone(),
        decision_p99_ms: percentile(&decision_ms, 0.99),
        policy_error_vs_dp: policy_error,
        hold_rms_error_estimated_m: (!hold.is_empty())
            .then(|| (hold.iter().sum::<f64>() / hold.len() as f64).sqrt()),
        hyperparameters: serde_json::json!({
            "signal_variance": hyper.kernel.signal_variance,
            "length_scales": hyper.kernel.length_scales,
            "noise_variance": hyper.noise_variance,
            "mean": hyper.mean,
        }),
        wall_seconds: wall.elapsed().as_secs_f64(),
    };
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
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
    Ok(ExitCode::SUCCESS)
}
