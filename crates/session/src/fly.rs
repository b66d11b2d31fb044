//! `blimp fly` as a library: the GP learner (or a fixed controller) flown
//! on a real blimp behind its link, in real time or faster against a fast
//! sim-server, with the link failsafe, checkpoints, resuming, and every file
//! the flight leaves.
//!
//! The steps are the edge's to order: [`FlySettings::check`] turns the raw
//! settings into [`ValidFlySettings`] once; [`ValidFlySettings::prepare`]
//! builds what flies (a fixed controller behind [`Guarded`], or the learner,
//! new or resumed); [`fly`] flies it on any [`Vehicle`] (a [`LinkEnv`], or an
//! in-memory blimp in tests) and writes the outputs.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use blimp_baseline::{dp_reference, policy_error_against};
use blimp_core::provenance::Header;
use blimp_core::{Controller, Env, EnvError, Event, GroundTruth, MotorCommand};
use blimp_estimate::{FilterStats, KalmanFilter};
use blimp_flight::metrics::SETTLED_AFTER_S;
use blimp_flight::{FlightError, FlightObserver, FlightPlan};
use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_link::auth::LinkKey;
use blimp_link::mav::{GroundStation, Severity};
use blimp_link::{AnyAddress, LinkConfig, LinkEnv, LinkEnvError, LinkHealth};
use blimp_plot::Resolution;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoint, CheckpointError};
use crate::config::Config;
use crate::controllers::{dp_policy, BuildContext, ControllerSpec};
use crate::guard::{Guarded, FAILSAFE_COMMAND};
use crate::live_log::{LiveLogs, LogIncomplete};
use crate::observers::{DecisionLog, GroundStationReports, TruthLog};
use crate::order::percentile;
use crate::outputs::{
    estimated_altitude_plot, write_policy, HyperparameterSummary, PD2T2_FIGURE_LABEL,
};
use crate::pilot::{Pilot, PilotSettings};
use crate::settings::{in_range, SettingsError};

/// The telemetry log of a MAVLink flight, in its folder.
pub const TLOG_NAME: &str = "flight.tlog";

/// `controller`'s name for the GP learner, learning online (the default).
pub const LEARNER: &str = "learner";

/// A real blimp as a flight over a link sees it: an [`Env`] whose health is
/// the link's, that can be told to stop being commanded, and that may have a
/// ground station to report to.
pub trait Vehicle: Env + GroundTruth {
    /// The link's health in full, for the summary.
    fn link_health(&self) -> LinkHealth;

    /// Stop commanding the blimp, whatever ended the flight (`why`:
    /// "finished", "failed", "stopped by a signal"): `failsafe` for a
    /// gondola; a MAVLink vehicle gets its override released.
    fn stop_commanding(&mut self, failsafe: MotorCommand, why: &str) -> Result<(), EnvError>;

    /// Where reports for a ground station go (MAVLink only).
    fn ground_station(&self) -> Option<GroundStation> {
        None
    }
}

impl Vehicle for LinkEnv {
    fn link_health(&self) -> LinkHealth {
        LinkEnv::link_health(self).clone()
    }

    fn stop_commanding(&mut self, failsafe: MotorCommand, why: &str) -> Result<(), EnvError> {
        LinkEnv::stop_commanding(self, failsafe, why)
    }

    fn ground_station(&self) -> Option<GroundStation> {
        LinkEnv::ground_station(self)
    }
}

/// What a flight over a link is asked to do, as given (flags, Python
/// arguments); [`FlySettings::check`] turns it into [`ValidFlySettings`].
#[derive(Debug, Clone, PartialEq)]
pub struct FlySettings {
    /// The blimp's address (`udp://HOST:PORT`, `serial://PATH?baud=N`,
    /// `mavlink+udp://...`).
    pub link: String,
    /// What flies: [`LEARNER`], or a fixed controller's name.
    pub controller: String,
    /// Seconds of online learning (or of flying the fixed controller).
    pub seconds: f64,
    /// Seconds of the frozen greedy policy after learning.
    pub hold_seconds: f64,
    /// Flight seconds between checkpoints.
    pub checkpoint_every_s: f64,
    /// Seconds without a reading before the link counts as lost.
    pub link_timeout_s: f64,
    /// Times real time (against a sim-server running as fast).
    pub speed: f64,
    /// Seed of the learner's exploration.
    pub seed: u64,
    /// A folder to resume learning from (a fly's checkpoint, or a learn's model).
    pub resume: Option<PathBuf>,
    /// Where solved DP policies are cached.
    pub cache_dir: PathBuf,
}

/// What flies, checked.
#[derive(Debug, Clone, PartialEq)]
pub enum Flown {
    /// The GP learner, learning online, from scratch or from a folder.
    Learner {
        /// The folder resumed from, if any.
        resume: Option<PathBuf>,
    },
    /// A fixed controller, flown behind the link failsafe.
    Fixed {
        /// Its name as given.
        name: String,
        /// The parsed name.
        spec: ControllerSpec,
    },
}

/// [`FlySettings`], checked: every number in its range, the address parsed,
/// the controller named.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidFlySettings {
    /// The blimp's address.
    pub address: AnyAddress,
    /// What flies.
    pub flown: Flown,
    /// Seconds of learning (or of the fixed controller).
    pub seconds: f64,
    /// Seconds of the hold after learning.
    pub hold_seconds: f64,
    /// Flight seconds between checkpoints.
    pub checkpoint_every_s: f64,
    /// Seconds without a reading before the link counts as lost.
    pub link_timeout_s: f64,
    /// Times real time.
    pub speed: f64,
    /// Seed of the learner's exploration.
    pub seed: u64,
    /// Where solved DP policies are cached.
    pub cache_dir: PathBuf,
}

impl FlySettings {
    /// Check every value once; the flight takes only the checked settings.
    pub fn check(self) -> Result<ValidFlySettings, FlyError> {
        let address: AnyAddress = self.link.parse()?;
        const LONGEST_S: f64 = blimp_flight::LONGEST_FLIGHT_S;
        in_range("--seconds", self.seconds, 0.0, LONGEST_S)?;
        in_range("--hold-seconds", self.hold_seconds, 0.0, LONGEST_S)?;
        in_range(
            "--checkpoint-every",
            self.checkpoint_every_s,
            1.0,
            LONGEST_S,
        )?;
        in_range(
            "--link-timeout",
            self.link_timeout_s,
            0.1,
            blimp_link::TIMEOUT_MAX_S,
        )?;
        in_range(
            "--speed",
            self.speed,
            blimp_link::SPEED_MIN,
            blimp_link::SPEED_MAX,
        )?;
        let flown = if self.controller == LEARNER {
            Flown::Learner {
                resume: self.resume,
            }
        } else {
            if self.resume.is_some() {
                return Err(SettingsError::new(
                    "--resume continues learning: it goes with --controller learner only",
                )
                .into());
            }
            Flown::Fixed {
                spec: self.controller.parse()?,
                name: self.controller,
            }
        };
        Ok(ValidFlySettings {
            address,
            flown,
            seconds: self.seconds,
            hold_seconds: self.hold_seconds,
            checkpoint_every_s: self.checkpoint_every_s,
            link_timeout_s: self.link_timeout_s,
            speed: self.speed,
            seed: self.seed,
            cache_dir: self.cache_dir,
        })
    }
}

/// Why a flight over a link could not be prepared or flown.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FlyError {
    /// The fixed controller could not be built.
    #[error(transparent)]
    Controller(#[from] crate::controllers::ControllerBuildError),
    /// A setting cannot work.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The address of the blimp does not parse.
    #[error(transparent)]
    Address(#[from] blimp_link::LinkError),
    /// The controller's name does not parse.
    #[error(transparent)]
    ControllerName(#[from] crate::controllers::ControllerSpecError),
    /// The folder to resume from holds neither a checkpoint nor a model.
    #[error("--resume {}: neither checkpoint.json (of a fly) nor model.json (of a learn) is there", dir.display())]
    NothingToResume {
        /// The folder.
        dir: PathBuf,
    },
    /// The checkpoint could not be resumed.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// The model of a `blimp learn` folder could not be resumed.
    #[error(transparent)]
    Model(#[from] blimp_learn::gp_q::ModelError),
    /// A new learner could not be built from the configuration.
    #[error(transparent)]
    Learner(#[from] crate::learner::LearnerError),
    /// The link could not be opened.
    #[error(transparent)]
    Link(#[from] LinkEnvError),
    /// The filter could not be built from the configuration.
    #[error("the Kalman filter cannot be built")]
    Filter(#[from] blimp_estimate::FilterConfigError),
    /// The flight stopped on an error; what was learned is in the checkpoint.
    #[error("the flight stopped{}", checkpoint_in.as_ref().map(|d| format!(" (checkpoint, if any, in {})", d.display())).unwrap_or_default())]
    Flight {
        /// The output folder, for a learning flight.
        checkpoint_in: Option<PathBuf>,
        /// What failed.
        #[source]
        source: FlightError,
    },
    /// The DP yardstick could not be solved or loaded.
    #[error(transparent)]
    Dp(#[from] blimp_baseline::dp::DpError),
    /// Some files of the flight could not be written (the rest were).
    #[error("the flight ended but {} could not be written in {} (the rest was)", names.join(", "), out.display())]
    Outputs {
        /// The output folder.
        out: PathBuf,
        /// The files not written.
        names: Vec<String>,
        /// The first failure, its causes kept (an I/O error decides the
        /// class).
        #[source]
        source: anyhow::Error,
    },
    /// The summary could not be encoded.
    #[error("the summary cannot be encoded")]
    Summary(#[from] serde_json::Error),
}

/// Where this flight started from, when it resumed one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Resumed {
    /// The folder resumed from.
    pub dir: String,
    /// Samples the learner held.
    pub samples: usize,
    /// Seconds learned before this flight.
    pub learning_s: f64,
    /// Returns handed to the GP before this flight.
    pub returns: u64,
}

/// What flies, built: the learner (with where it came from) or a fixed
/// controller behind the link failsafe.
pub enum Prepared {
    /// The GP learner.
    Learner {
        /// The learner, new or resumed.
        learner: Box<MonteCarloLearner<GpQ>>,
        /// The exploration seed (the first flight's, when resumed).
        seed: u64,
        /// The exploration schedule (the checkpoint's, when resumed).
        epsilon: blimp_learn::mc::EpsilonSchedule,
        /// Where it resumed from.
        resumed_from: Option<Resumed>,
    },
    /// A fixed controller.
    Fixed {
        /// Its name as given.
        name: String,
        /// Whether it is PD^2-T_2 (its figure label is written with glyphs).
        pd2t2: bool,
        /// The controller behind the failsafe.
        controller: Guarded,
    },
}

/// `summary.json` `seconds` of a `blimp learn` folder: how long its model learned.
#[derive(Deserialize)]
struct LearnedFor {
    seconds: f64,
}

impl ValidFlySettings {
    /// Build what flies: the fixed controller, or the learner (new, or
    /// resumed from `resume`'s checkpoint or model).
    pub fn prepare(&self, config: &Config) -> Result<Prepared, FlyError> {
        match &self.flown {
            Flown::Fixed { name, spec } => {
                let inner = spec.build(BuildContext {
                    config,
                    cache_dir: &self.cache_dir,
                })?;
                Ok(Prepared::Fixed {
                    name: name.clone(),
                    pd2t2: matches!(spec, ControllerSpec::Pd2T2),
                    controller: Guarded::new(inner),
                })
            }
            Flown::Learner { resume: Some(dir) } => {
                let checkpoint = resume_point(dir, config, self.seed)?;
                let learner = checkpoint.learner(dir, FitMode::Background)?;
                let resumed_from = Resumed {
                    dir: dir.display().to_string(),
                    // Before this flight adds any: exactly what the checkpoint held.
                    samples: learner.q().samples(),
                    learning_s: checkpoint.learning_s,
                    returns: checkpoint.returns,
                };
                Ok(Prepared::Learner {
                    learner: Box::new(learner),
                    seed: checkpoint.seed,
                    epsilon: checkpoint.epsilon,
                    resumed_from: Some(resumed_from),
                })
            }
            Flown::Learner { resume: None } => Ok(Prepared::Learner {
                learner: Box::new(config.learner(self.seed, FitMode::Background)?),
                seed: self.seed,
                epsilon: config.epsilon.clone(),
                resumed_from: None,
            }),
        }
    }

    /// The link settings of this flight in the real hall (`[flight] hall_ceiling_m`).
    pub fn link_config(&self, config: &Config) -> LinkConfig {
        LinkConfig {
            speed: self.speed,
            link_timeout_s: self.link_timeout_s,
            max_height_m: config.flight.hall_ceiling_m,
            ..LinkConfig::default()
        }
    }

    /// Open the blimp's link: `key` authenticates (text protocol v2) or
    /// signs (MAVLink 2), `None` is `--insecure`; a MAVLink link keeps its
    /// signing timestamps beside `key_file` (if the key came from one), so
    /// that frames from before a restart are refused after it, and its
    /// telemetry log, `flight.tlog`, in `out` (the flight's folder); `stop`
    /// ends the wait for the blimp and the flight.
    pub fn open_link(
        &self,
        config: &Config,
        key: Option<LinkKey>,
        key_file: Option<&Path>,
        out: Option<&Path>,
        stop: Arc<AtomicBool>,
    ) -> Result<LinkEnv, FlyError> {
        let mavlink = matches!(self.address, AnyAddress::Mavlink(_));
        let link = LinkConfig {
            signing_state: key
                .as_ref()
                .and(key_file)
                .map(blimp_link::mav::replay::state_path_for),
            tlog: out.filter(|_| mavlink).map(|dir| dir.join(TLOG_NAME)),
            ..self.link_config(config)
        };
        Ok(LinkEnv::open(&self.address, link, key, stop)?)
    }

    /// What the flight is about to do, for a line on the terminal.
    pub fn describe(&self, prepared: &Prepared, out: &Path) -> String {
        match prepared {
            Prepared::Fixed { name, .. } => format!(
                "flying {} with {name} at {}x real time for {} s",
                self.address,
                self.speed,
                self.seconds + self.hold_seconds
            ),
            Prepared::Learner { .. } => format!(
                "flying {} at {}x real time: {} s learning{}; checkpoints every {} s to {}",
                self.address,
                self.speed,
                self.seconds,
                if self.hold_seconds > 0.0 {
                    format!(" + {} s hold", self.hold_seconds)
                } else {
                    String::new()
                },
                self.checkpoint_every_s,
                out.join("checkpoint.json").display()
            ),
        }
    }
}

/// Where a resumed flight starts: the checkpoint of a `blimp fly` in
/// `dir`, or else the model of a `blimp learn` in `dir` (learned on the
/// simulator, say), which learns on from its samples, exploring from the
/// point of the schedule its learning time (`summary.json` `seconds`) reached.
fn resume_point(dir: &Path, config: &Config, seed: u64) -> Result<Checkpoint, FlyError> {
    if dir.join("checkpoint.json").exists() {
        return Ok(Checkpoint::load(dir)?);
    }
    let model_path = dir.join("model.json");
    if !model_path.exists() {
        return Err(FlyError::NothingToResume {
            dir: dir.to_path_buf(),
        });
    }
    let (model, _) = ModelFile::load(&model_path)?;
    // A missing or unreadable summary resumes from the schedule's start.
    let learned_s = std::fs::read(dir.join("summary.json"))
        .ok()
        .and_then(|bytes| serde_json::from_slice::<LearnedFor>(&bytes).ok())
        .map(|l| l.seconds)
        .filter(|s| s.is_finite() && *s >= 0.0)
        .unwrap_or(0.0);
    Ok(Checkpoint::of_learned_model(
        model,
        learned_s,
        seed,
        config.epsilon.clone(),
    ))
}

/// `format` of a flight's `summary.json` over a link (version 1), the
/// learner's and a fixed controller's alike.
pub const FLY_SUMMARY_FORMAT: &str = "blimp-rl fly summary";

/// `summary.json` of a learning flight over a link.
#[derive(Debug, Clone, Serialize)]
pub struct LearnedFlight {
    /// [`FLY_SUMMARY_FORMAT`] version 1, and the build that wrote it.
    #[serde(flatten)]
    pub header: Header,
    /// Target altitude, metres.
    pub target_m: f64,
    /// The blimp's address.
    pub link: String,
    /// Times real time.
    pub speed: f64,
    /// Seconds flown in all.
    pub seconds_flown: f64,
    /// Seconds learned in this flight.
    pub learning_seconds: f64,
    /// Seconds learned over every flight resumed from, and this one.
    pub learning_seconds_total: f64,
    /// Seconds of the hold flown.
    pub hold_seconds: f64,
    /// Where this flight resumed from.
    pub resumed_from: Option<Resumed>,
    /// Samples in the GP at the end.
    pub samples: usize,
    /// Returns handed to the GP.
    pub returns: u64,
    /// Whether a signal ended the flight early.
    pub stopped_by_signal: bool,
    /// The link's health at the end.
    pub link_health: LinkHealth,
    /// What the filter did with the readings: fused, gated as spikes,
    /// rejected as impossible in the hall, restarts.
    pub filter: FilterStats,
    /// What the pilot noted (link lost and back, learning done), with times.
    pub events: Vec<Event>,
    /// Files that could not be written, and why (a full disk, say).
    pub outputs_not_written: Vec<String>,
    /// Checkpoints written.
    pub checkpoints_written: u64,
    /// Why checkpoints could not be written.
    pub checkpoint_errors: Vec<String>,
    /// 99th percentile decision time, milliseconds.
    pub decision_p99_ms: f64,
    /// Policy error vs DP at the end.
    pub policy_error_vs_dp: f64,
    /// RMS of the estimated height's error over the hold, metres.
    pub hold_rms_error_estimated_m: Option<f64>,
    /// The GP's hyperparameters at the end.
    pub hyperparameters: HyperparameterSummary,
    /// Wall time of the flight, seconds.
    pub wall_seconds: f64,
}

/// `summary.json` of a fixed controller's flight over a link.
#[derive(Debug, Clone, Serialize)]
pub struct FixedFlight {
    /// [`FLY_SUMMARY_FORMAT`] version 1, and the build that wrote it.
    #[serde(flatten)]
    pub header: Header,
    /// Target altitude, metres.
    pub target_m: f64,
    /// The blimp's address.
    pub link: String,
    /// The controller as named.
    pub controller: String,
    /// Times real time.
    pub speed: f64,
    /// Seconds flown.
    pub seconds_flown: f64,
    /// Whether a signal ended the flight early.
    pub stopped_by_signal: bool,
    /// The link's health at the end.
    pub link_health: LinkHealth,
    /// What the filter did with the readings.
    pub filter: FilterStats,
    /// What the failsafe noted, with times.
    pub events: Vec<Event>,
    /// Files that could not be written, and why (a full disk, say).
    pub outputs_not_written: Vec<String>,
    /// RMS of the estimated height's error after the first
    /// [`SETTLED_AFTER_S`] (the settled hold; hardware has no true
    /// height), metres.
    pub settled_rms_error_estimated_m: Option<f64>,
    /// Wall time of the flight, seconds.
    pub wall_seconds: f64,
}

/// What a flight over a link wrote in `summary.json`.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum FlySummary {
    /// The learner's flight.
    Learned(Box<LearnedFlight>),
    /// A fixed controller's.
    Fixed(Box<FixedFlight>),
}

impl FlySummary {
    /// The summary as `summary.json` holds it (and `--json` prints it).
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }
}

impl std::fmt::Display for FlySummary {
    /// The summary in one line for people (without the output folder).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let stopped = |s: bool| if s { " (stopped by signal)" } else { "" };
        match self {
            FlySummary::Fixed(s) => write!(
                f,
                "flew {} for {:.0} s{}: {} outages ({:.1} s lost), settled estimated RMS {}",
                s.controller,
                s.seconds_flown,
                stopped(s.stopped_by_signal),
                s.link_health.outages,
                s.link_health.seconds_lost,
                s.settled_rms_error_estimated_m
                    .map_or("none (60 s or less)".to_string(), |m| format!("{m:.3} m")),
            ),
            FlySummary::Learned(s) => write!(
                f,
                "flew {:.0} s{}: {} samples, {} outages ({:.1} s lost), {} deadline misses, policy error vs DP {:.1}",
                s.seconds_flown,
                stopped(s.stopped_by_signal),
                s.samples,
                s.link_health.outages,
                s.link_health.seconds_lost,
                s.link_health.deadline_misses,
                s.policy_error_vs_dp,
            ),
        }
    }
}

/// How a flight over a link ended: its summary (or why it failed), and
/// whether the final failsafe command could be sent. The edge says the
/// latter after it has left any live view.
pub struct FlyOutcome {
    /// The summary, as written to `summary.json`, or the failure.
    pub result: Result<FlySummary, FlyError>,
    /// The final failsafe command could not be sent: why.
    pub failsafe_not_sent: Option<EnvError>,
}

/// Where a flight's files go and how its figures look.
#[derive(Debug, Clone)]
pub struct FlyOutputs {
    /// The output folder (created by the caller).
    pub out: PathBuf,
    /// Resolution of the PNG figures (each is written as SVG too).
    pub resolution: Resolution,
}

/// The files a flight writes at its end, each tried whatever happened to
/// the others: on a full disk the model (written first) may still land,
/// and the summary says which files did not.
#[derive(Default)]
struct Written {
    failed: Vec<(String, anyhow::Error)>,
}

impl Written {
    /// Files so far, with the streamed logs that are incomplete (each
    /// `name: why`) among the failures.
    fn logged(incomplete: Vec<LogIncomplete>) -> Written {
        let failed = incomplete
            .into_iter()
            .map(|log| {
                let why =
                    anyhow::Error::new(log.error).context(format!("cannot write {}", log.name));
                (log.name.to_string(), why)
            })
            .collect();
        Written { failed }
    }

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

    /// `Err` naming every file not written, or `Ok`.
    fn finish(mut self, out: &Path) -> Result<(), FlyError> {
        if self.failed.is_empty() {
            return Ok(());
        }
        let names: Vec<String> = self.failed.iter().map(|(n, _)| n.clone()).collect();
        let (_, first) = self.failed.remove(0);
        Err(FlyError::Outputs {
            out: out.to_path_buf(),
            names,
            source: first,
        })
    }

    /// Write `summary.json` (and keep its text for the caller).
    fn summary(&mut self, out: &Path, summary: &FlySummary) -> Result<(), FlyError> {
        let text = summary.to_json()?;
        let path = out.join("summary.json");
        self.write("summary.json", || {
            use anyhow::Context as _;
            std::fs::write(&path, text + "\n")
                .with_context(|| format!("cannot write {}", path.display()))
        });
        Ok(())
    }
}

/// Why a flight's commanding ends, for the vehicle's ground station.
fn stop_reason<T, E>(flown: &Result<T, E>, stop: &AtomicBool) -> &'static str {
    if flown.is_err() {
        "failed"
    } else if stop.load(Ordering::Relaxed) {
        "stopped by a signal"
    } else {
        "finished"
    }
}

/// Fly `controller` on `vehicle` by `plan` with `recorders`, `watchers`
/// and the ground station's reports observing; then, whatever happened,
/// stop commanding the vehicle (the motors to failsafe; a MAVLink vehicle's
/// override released to its own failsafe). The flight, and why the last
/// command could not be sent, if it could not.
#[allow(clippy::too_many_arguments)] // one flight's parts, each once
fn fly_then_stop<V: Vehicle>(
    vehicle: &mut V,
    filter: &mut KalmanFilter,
    controller: &mut dyn Controller,
    plan: &FlightPlan,
    recorders: Vec<&mut dyn FlightObserver>,
    watchers: &mut [&mut dyn FlightObserver],
    ground: Option<&mut GroundStationReports>,
    stop: &AtomicBool,
) -> (
    Result<blimp_flight::FlightOutcome, FlightError>,
    Option<EnvError>,
) {
    let flown = {
        let mut watchers = blimp_flight::Fanout(watchers);
        let mut observers: Vec<&mut dyn FlightObserver> = recorders
            .into_iter()
            .map(|o| -> &mut dyn FlightObserver { o })
            .collect();
        observers.push(&mut watchers);
        if let Some(ground) = ground {
            observers.push(ground);
        }
        blimp_flight::fly(vehicle, filter, controller, plan, &mut observers)
    };
    let failsafe_not_sent = vehicle
        .stop_commanding(FAILSAFE_COMMAND, stop_reason(&flown, stop))
        .err();
    (flown, failsafe_not_sent)
}

/// Fly `prepared` on `vehicle` (its filter from `config`) by `settings`,
/// then write the outputs into `outputs.out`: as it flies, readings.csv,
/// trace.csv, events.jsonl (and for the learner scalars.csv and
/// checkpoints, see [`crate::live_log`]); at the end summary.json and
/// altitude.png / .svg, for the learner also model.json and policy.csv /
/// .png / .svg. `stop`
/// (set by a signal) ends the flight early, with everything written;
/// `watchers` (event lines, a live view) observe the flight.
pub fn fly<V: Vehicle>(
    config: &Config,
    settings: &ValidFlySettings,
    prepared: Prepared,
    vehicle: &mut V,
    outputs: &FlyOutputs,
    stop: &AtomicBool,
    watchers: &mut [&mut dyn FlightObserver],
) -> FlyOutcome {
    let wall = Instant::now();
    let mut filter = match KalmanFilter::new(config.filter.clone()) {
        Ok(filter) => filter,
        Err(e) => {
            return FlyOutcome {
                result: Err(e.into()),
                failsafe_not_sent: None,
            }
        }
    };
    let plan = FlightPlan {
        seconds: settings.seconds + settings.hold_seconds,
        seed: settings.seed,
        target_m: config.flight.target_m,
    };
    let mut ground = vehicle.ground_station().map(GroundStationReports::new);
    let mut ticks = TruthLog::default();
    match prepared {
        Prepared::Fixed {
            name,
            pd2t2,
            mut controller,
        } => {
            let about = format!("{name} on {}", settings.address);
            let mut logs = LiveLogs::create(&outputs.out, false, false, &about);
            let (flown, failsafe_not_sent) = fly_then_stop(
                vehicle,
                &mut filter,
                &mut controller,
                &plan,
                vec![&mut ticks, &mut logs],
                watchers,
                ground.as_mut(),
                stop,
            );
            let logs_incomplete = logs.finish(
                flown.as_ref().err().map(|e| e as &dyn std::error::Error),
                stop.load(Ordering::Relaxed),
            );
            let result = flown
                .map_err(|source| FlyError::Flight {
                    checkpoint_in: None,
                    source,
                })
                .and_then(|flown| {
                    let seconds_flown = flown.ticks as f64 * vehicle.spec().tick_s;
                    let label = if pd2t2 { PD2T2_FIGURE_LABEL } else { &name };
                    let title = format!(
                        "Flying {} with {label} (estimated height)",
                        settings.address
                    );
                    let mut written = Written::logged(logs_incomplete);
                    write_altitude(&mut written, outputs, &ticks, &[], &title, config);
                    let summary = FlySummary::Fixed(Box::new(FixedFlight {
                        header: Header::new(FLY_SUMMARY_FORMAT, 1),
                        target_m: config.flight.target_m,
                        link: settings.address.to_string(),
                        controller: name,
                        speed: settings.speed,
                        seconds_flown,
                        stopped_by_signal: stop.load(Ordering::Relaxed),
                        link_health: vehicle.link_health(),
                        filter: filter.stats(),
                        events: controller.events().to_vec(),
                        outputs_not_written: written.not_written(),
                        settled_rms_error_estimated_m: ticks
                            .estimated_rms_after(SETTLED_AFTER_S, config.flight.target_m),
                        wall_seconds: wall.elapsed().as_secs_f64(),
                    }));
                    written.summary(&outputs.out, &summary)?;
                    written.finish(&outputs.out)?;
                    Ok(summary)
                });
            FlyOutcome {
                result,
                failsafe_not_sent,
            }
        }
        Prepared::Learner {
            learner,
            seed,
            epsilon,
            resumed_from,
        } => {
            let plan = FlightPlan { seed, ..plan };
            let mut pilot = Pilot::new(
                *learner,
                PilotSettings {
                    learn_seconds: settings.seconds,
                    checkpoint_every_s: settings.checkpoint_every_s,
                    checkpoint_path: outputs.out.join("checkpoint.json"),
                    seed,
                    epsilon,
                },
            );
            if let (Some(ground), Some(from)) = (ground.as_ref(), resumed_from.as_ref()) {
                ground.text(
                    Severity::Notice,
                    format!(
                        "blimp-rl resumed: {} samples, {:.0} s learned",
                        from.samples, from.learning_s
                    ),
                );
            }
            let mut decisions = DecisionLog::default();
            let about = format!("the GP learner on {}", settings.address);
            let mut logs = LiveLogs::create(&outputs.out, false, true, &about);
            let (flown, failsafe_not_sent) = fly_then_stop(
                vehicle,
                &mut filter,
                &mut pilot,
                &plan,
                vec![&mut ticks, &mut decisions, &mut logs],
                watchers,
                ground.as_mut(),
                stop,
            );
            let logs_incomplete = logs.finish(
                flown.as_ref().err().map(|e| e as &dyn std::error::Error),
                stop.load(Ordering::Relaxed),
            );
            let result = match flown {
                Err(source) => {
                    // Keep what was learned before the failure (if anything was).
                    if let Some(last) = pilot.last_decision_t_s() {
                        pilot.finish(last);
                    }
                    Err(FlyError::Flight {
                        checkpoint_in: Some(outputs.out.clone()),
                        source,
                    })
                }
                Ok(flown) => {
                    let seconds_flown = flown.ticks as f64 * vehicle.spec().tick_s;
                    let learned = LearnedRun {
                        seconds_flown,
                        resumed_from,
                        decisions: &decisions,
                        ticks: &ticks,
                        filter: filter.stats(),
                        stopped: stop.load(Ordering::Relaxed),
                        wall,
                        logs_incomplete,
                    };
                    write_learned(config, settings, &mut pilot, vehicle, outputs, learned)
                }
            };
            FlyOutcome {
                result,
                failsafe_not_sent,
            }
        }
    }
}

/// The altitude figure of any flight over a link.
fn write_altitude(
    written: &mut Written,
    outputs: &FlyOutputs,
    ticks: &TruthLog,
    decisions: &[blimp_core::Decision],
    title: &str,
    config: &Config,
) {
    let out = &outputs.out;
    written.write("altitude.png/.svg", || {
        estimated_altitude_plot(
            &out.join("altitude"),
            outputs.resolution,
            title,
            ticks,
            decisions,
            config.flight.target_m,
        )
    });
}

/// What a learning flight over a link produced, for its files.
struct LearnedRun<'a> {
    seconds_flown: f64,
    resumed_from: Option<Resumed>,
    decisions: &'a DecisionLog,
    ticks: &'a TruthLog,
    filter: FilterStats,
    stopped: bool,
    wall: Instant,
    logs_incomplete: Vec<LogIncomplete>,
}

/// Freeze what was learned and write every file of a learning flight.
fn write_learned<V: Vehicle>(
    config: &Config,
    settings: &ValidFlySettings,
    pilot: &mut Pilot,
    vehicle: &V,
    outputs: &FlyOutputs,
    run: LearnedRun<'_>,
) -> Result<FlySummary, FlyError> {
    let last_t = run.seconds_flown.min(settings.seconds);
    pilot.finish(last_t);
    let dp = dp_policy(config, &settings.cache_dir)?;
    let policy_error =
        policy_error_against(&dp_reference(&dp), |d, v| pilot.learner().greedy(d, v));
    let learner = pilot.learner();
    let out = &outputs.out;
    // What was learned first: it is what a full disk must not take.
    let mut written = Written::logged(run.logs_incomplete);
    written.write("model.json", || {
        Ok(ModelFile::of(learner.q(), learner.config()).save(&out.join("model.json"))?)
    });
    written.write("policy.csv/.png/.svg", || {
        write_policy(
            out,
            outputs.resolution,
            learner,
            &dp,
            config.flight.target_m,
        )
    });
    let title = format!(
        "Flying {} (estimated height; learning, then hold)",
        settings.address
    );
    written.write("altitude.png/.svg", || {
        estimated_altitude_plot(
            &out.join("altitude"),
            outputs.resolution,
            &title,
            run.ticks,
            &run.decisions.decisions,
            config.flight.target_m,
        )
    });
    let decision_ms: Vec<f64> = run
        .decisions
        .decisions
        .iter()
        .map(|d| d.choose_s * 1e3)
        .collect();
    let earlier_s = run.resumed_from.as_ref().map_or(0.0, |r| r.learning_s);
    let summary = FlySummary::Learned(Box::new(LearnedFlight {
        header: Header::new(FLY_SUMMARY_FORMAT, 1),
        target_m: config.flight.target_m,
        link: settings.address.to_string(),
        speed: settings.speed,
        seconds_flown: run.seconds_flown,
        learning_seconds: last_t,
        learning_seconds_total: earlier_s + last_t,
        hold_seconds: (run.seconds_flown - settings.seconds).max(0.0),
        resumed_from: run.resumed_from,
        samples: learner.q().samples(),
        returns: learner.q().returns(),
        stopped_by_signal: run.stopped,
        link_health: vehicle.link_health(),
        filter: run.filter,
        events: pilot.events().to_vec(),
        outputs_not_written: written.not_written(),
        checkpoints_written: pilot.checkpoints_written(),
        checkpoint_errors: pilot.checkpoint_errors().to_vec(),
        decision_p99_ms: percentile(&decision_ms, 0.99),
        policy_error_vs_dp: policy_error,
        hold_rms_error_estimated_m: run
            .ticks
            .estimated_rms_after(settings.seconds, config.flight.target_m),
        hyperparameters: HyperparameterSummary::of(learner),
        wall_seconds: run.wall.elapsed().as_secs_f64(),
    }));
    written.summary(out, &summary)?;
    written.finish(out)?;
    Ok(summary)
}
