//! `blimp sim` as a library: a fixed controller flown on the simulator, its
//! every tick in `trace.csv`, its figures in `summary.json`.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::Context;
use blimp_core::{Env, GroundTruth};
use blimp_estimate::KalmanFilter;
use blimp_flight::stats::ErrorStats;
use blimp_flight::trace::CsvTrace;
use blimp_flight::{fly, FlightPlan};
use blimp_sim::SimEnv;
use serde::Serialize;

use crate::config::Config;
use crate::controllers::{BuildContext, ControllerSpec};

/// `format` of a simulated flight's `summary.json` (version 1).
pub const SIM_SUMMARY_FORMAT: &str = "blimp-rl sim summary";

/// `summary.json` of a simulated flight.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimSummary {
    /// [`SIM_SUMMARY_FORMAT`] version 1, and the build that wrote it.
    #[serde(flatten)]
    pub header: blimp_core::provenance::Header,
    /// The controller, as it names itself.
    pub controller: String,
    /// Seconds flown.
    pub seconds: f64,
    /// Seed of the disturbances and sensor noise.
    pub seed: u64,
    /// Target altitude, metres.
    pub target_m: f64,
    /// Floor or ceiling contacts after lift-off.
    pub collisions: u32,
    /// RMS of the readings' error, metres.
    pub reading_rmse_m: f64,
    /// RMS of the height estimate's error, metres.
    pub est_height_rmse_m: f64,
    /// RMS of the velocity estimate's error, metres per second.
    pub est_velocity_rmse_mps: f64,
    /// Readings the filter rejected.
    pub rejected_readings: u64,
    /// Ticks without a reading.
    pub missing_readings: u64,
    /// Commands outside `[-0.8, 0.8]`, clamped.
    pub clamped_commands: u64,
    /// Decisions of the controller.
    pub decisions: u64,
    /// True height at the end, metres.
    pub final_height_m: Option<f64>,
}

impl std::fmt::Display for SimSummary {
    /// The summary in one line for people (without the output folder).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "flew {} for {:.1} s (seed {}): {} collisions, height estimate RMS {:.3} m, velocity {:.3} m/s",
            self.controller,
            self.seconds,
            self.seed,
            self.collisions,
            self.est_height_rmse_m,
            self.est_velocity_rmse_mps,
        )
    }
}

/// Build the controller `spec` names (DP policies cached in `cache_dir`),
/// on the simulator of `config`: what [`simulate`] flies. Building is kept
/// apart so that a name that cannot fly is refused before any file is made.
pub fn prepare(
    config: &Config,
    spec: &ControllerSpec,
    cache_dir: &Path,
) -> anyhow::Result<(Box<dyn blimp_core::Controller>, SimEnv, KalmanFilter)> {
    let controller = spec.build(BuildContext { config, cache_dir })?;
    let env = SimEnv::new(config.sim.clone())?;
    let filter = KalmanFilter::new(config.filter.clone())?;
    Ok((controller, env, filter))
}

/// Fly what [`prepare`] built for `seconds` with `seed` towards the
/// configured target; write `out/trace.csv` and `out/summary.json`.
pub fn simulate(
    config: &Config,
    prepared: (Box<dyn blimp_core::Controller>, SimEnv, KalmanFilter),
    seconds: f64,
    seed: u64,
    out: &Path,
) -> anyhow::Result<SimSummary> {
    let (mut controller, mut env, mut filter) = prepared;
    let trace_path = out.join("trace.csv");
    let file = File::create(&trace_path)
        .with_context(|| format!("cannot create {}", trace_path.display()))?;
    let mut trace = CsvTrace::new(BufWriter::new(file));
    let mut stats = ErrorStats::default();
    let plan = FlightPlan {
        seconds,
        seed,
        target_m: config.flight.target_m,
    };
    let outcome = fly(
        &mut env,
        &mut filter,
        controller.as_mut(),
        &plan,
        &mut [&mut trace, &mut stats],
    )?;
    let errors = stats.summary();
    let summary = SimSummary {
        header: blimp_core::provenance::Header::new(SIM_SUMMARY_FORMAT, 1),
        controller: controller.name(),
        seconds: outcome.ticks as f64 * env.spec().tick_s,
        seed,
        target_m: plan.target_m,
        collisions: errors.collisions,
        reading_rmse_m: errors.reading_rmse_m,
        est_height_rmse_m: errors.est_height_rmse_m,
        est_velocity_rmse_mps: errors.est_velocity_rmse_mps,
        rejected_readings: errors.rejected_readings,
        missing_readings: errors.missing_readings,
        clamped_commands: outcome.clamped_commands,
        decisions: outcome.decisions,
        final_height_m: env.true_state().map(|t| t.height_m),
    };
    let summary_path = out.join("summary.json");
    std::fs::write(
        &summary_path,
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .with_context(|| format!("cannot write {}", summary_path.display()))?;
    Ok(summary)
}
