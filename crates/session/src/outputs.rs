//! The files a learning flight leaves behind, shared by `blimp learn` and
//! `blimp fly`: the decision trace, the policy beside the DP's, decision
//! times by sample count.

use std::path::{Path, PathBuf};

use crate::observers::TruthLog;
use anyhow::Context;
use blimp_baseline::DpPolicy;
use blimp_core::Decision;
use blimp_learn::gp_q::GpQ;
use blimp_learn::mc::MonteCarloLearner;
use blimp_plot::{
    png_and_svg, policy_heatmaps, time_series_with_panel, Heatmap, Panel, Resolution, Series,
};
use serde::{Deserialize, Serialize};

use crate::order::percentile;

/// Decision-time percentiles over the decisions taken with a sample count
/// in `[samples_from, samples_to)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatencyBand {
    /// Lowest sample count in the band.
    pub samples_from: usize,
    /// One past the highest.
    pub samples_to: usize,
    /// Decisions in the band.
    pub decisions: usize,
    /// Median decision time, milliseconds.
    pub p50_ms: f64,
    /// 99th percentile, milliseconds.
    pub p99_ms: f64,
    /// Slowest, milliseconds.
    pub max_ms: f64,
}

/// Bands 500 samples wide, only those with decisions in them.
pub fn latency_by_samples(decisions: &[Decision]) -> Vec<LatencyBand> {
    const WIDTH: usize = 500;
    let top = decisions.iter().map(|d| d.samples).max().unwrap_or(0);
    (0..=top / WIDTH)
        .filter_map(|band| {
            let (from, to) = (band * WIDTH, (band + 1) * WIDTH);
            let ms: Vec<f64> = decisions
                .iter()
                .filter(|d| (from..to).contains(&d.samples))
                .map(|d| d.choose_s * 1e3)
                .collect();
            (!ms.is_empty()).then(|| LatencyBand {
                samples_from: from,
                samples_to: to,
                decisions: ms.len(),
                p50_ms: percentile(&ms, 0.5),
                p99_ms: percentile(&ms, 0.99),
                max_ms: ms.iter().copied().fold(0.0, f64::max),
            })
        })
        .collect()
}

/// A number as `trace.csv` writes it (Rust's shortest round-trip `Display`,
/// the same digits as the first releases' traces), empty when unknown.
fn field(value: Option<f64>) -> String {
    value.map_or(String::new(), |v| v.to_string())
}

/// A CSV file written whole or not at all: its rows go to memory, then
/// [`CsvFile::finish`] writes the file atomically (a temporary beside it,
/// renamed), so a full disk or a killed run leaves no empty or cut file
/// (a rerun would find it in its way), and a failure names the file. It
/// derefs to the `csv` writer, whose `write_record` takes the rows.
pub struct CsvFile {
    path: std::path::PathBuf,
    csv: csv::Writer<Vec<u8>>,
}

impl CsvFile {
    /// A CSV file to be written to `path`.
    pub fn new(path: &Path) -> CsvFile {
        CsvFile {
            path: path.to_path_buf(),
            csv: csv::Writer::from_writer(Vec::new()),
        }
    }

    /// Write the file.
    pub fn finish(self) -> anyhow::Result<()> {
        let path = self.path;
        let bytes = self
            .csv
            .into_inner()
            .map_err(|e| anyhow::anyhow!("cannot encode {}: {}", path.display(), e.error()))?;
        blimp_core::files::write_atomically(&path, &bytes)
            .with_context(|| format!("cannot write {}", path.display()))
    }
}

impl std::ops::Deref for CsvFile {
    type Target = csv::Writer<Vec<u8>>;
    fn deref(&self) -> &Self::Target {
        &self.csv
    }
}

impl std::ops::DerefMut for CsvFile {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.csv
    }
}

/// The `(d, v)` grid of `policy.csv` and the policy plots: `d` from -2 to 2 m
/// in steps of 0.05 m, `v` from -0.4 to 0.4 m/s in steps of 0.02 m/s.
pub fn policy_grid() -> (Vec<f64>, Vec<f64>) {
    let d: Vec<f64> = (0..=80).map(|i| -2.0 + 0.05 * f64::from(i)).collect();
    let v: Vec<f64> = (0..=40).map(|j| -0.4 + 0.02 * f64::from(j)).collect();
    (d, v)
}

/// `policy.csv`, `policy.png` and `policy.svg`: the learner's greedy policy
/// beside the DP's.
pub fn write_policy(
    out: &Path,
    resolution: Resolution,
    learner: &MonteCarloLearner<GpQ>,
    dp: &DpPolicy,
    target_m: f64,
) -> anyhow::Result<()> {
    let (d, v) = policy_grid();
    let path = out.join("policy.csv");
    let mut csv = CsvFile::new(&path);
    csv.write_record(["d_m", "v_mps", "action", "dp_action"])?;
    let mut learned = Vec::with_capacity(d.len() * v.len());
    let mut optimal = Vec::with_capacity(d.len() * v.len());
    for di in &d {
        for vj in &v {
            let a = learner.greedy(*di, *vj);
            let b = dp.action_dv(*di, *vj);
            learned.push(a);
            optimal.push(b);
            csv.write_record([
                format!("{di:.3}"),
                format!("{vj:.3}"),
                a.to_string(),
                b.to_string(),
            ])?;
        }
    }
    csv.finish()?;
    draw_policy(out, resolution, d, v, learned, optimal, target_m)
}

/// `policy.png` and `.svg`: the learned and the DP's actions over the
/// grid `d` x `v` (`d` outer, as `policy.csv` lists them).
pub fn draw_policy(
    out: &Path,
    resolution: Resolution,
    d: Vec<f64>,
    v: Vec<f64>,
    learned: Vec<f64>,
    optimal: Vec<f64>,
    target_m: f64,
) -> anyhow::Result<()> {
    let panels = [
        Heatmap {
            title: "learned (GP Monte Carlo)".into(),
            d_m: d.clone(),
            v_mps: v.clone(),
            actions: learned,
        },
        Heatmap {
            title: "DP (optimal, noise-free)".into(),
            d_m: d,
            v_mps: v,
            actions: optimal,
        },
    ];
    let title = format!("Greedy policy after learning (target {target_m} m) beside the DP policy");
    png_and_svg(&out.join("policy"), resolution, |path, resolution| {
        policy_heatmaps(path, resolution, &title, &panels)
    })?;
    Ok(())
}

/// The columns of `hold.csv`: every tick of the learned hold and of
/// PD^2-T_2's on the same disturbances.
pub const HOLD_COLUMNS: [&str; 5] = [
    "t_s",
    "learned_height_m",
    "learned_command",
    "pd2t2_height_m",
    "pd2t2_command",
];

/// `STEM.png` and `STEM.svg`: heights over time against the target, with
/// `bottom` (a command, the exploration rate) beneath, the layout of every
/// flight's figure.
pub fn heights_over_panel(
    stem: &Path,
    resolution: Resolution,
    title: &str,
    heights: &[Series],
    target_m: f64,
    bottom_label: &str,
    bottom: &[Series],
) -> anyhow::Result<()> {
    png_and_svg(stem, resolution, |path, resolution| {
        time_series_with_panel(
            path,
            resolution,
            title,
            Panel {
                y_label: "height (m)",
                series: heights,
                reference: Some((target_m, "target")),
            },
            Panel {
                y_label: bottom_label,
                series: bottom,
                reference: None,
            },
        )
    })?;
    Ok(())
}

/// `hold.csv`: the two holds tick by tick (what `hold.png` draws).
pub fn write_hold(out: &Path, learned: &DrawnFlight, pd2t2: &DrawnFlight) -> anyhow::Result<()> {
    let mut csv = CsvFile::new(&out.join("hold.csv"));
    csv.write_record(HOLD_COLUMNS)?;
    for (k, t_s) in learned.t_s.iter().enumerate() {
        let pd = |values: &[f64]| field(values.get(k).copied());
        csv.write_record([
            t_s.to_string(),
            field(Some(learned.height_m[k]).filter(|h| !h.is_nan())),
            learned.command[k].to_string(),
            pd(&pd2t2.height_m),
            pd(&pd2t2.command),
        ])?;
    }
    csv.finish()
}

/// `hold.png` and `.svg`: the frozen learned policy's hold beside
/// PD^2-T_2's on the same disturbances (the paper's Fig. 6).
pub fn draw_hold(
    out: &Path,
    resolution: Resolution,
    learned: &DrawnFlight,
    pd2t2: &DrawnFlight,
    target_m: f64,
) -> anyhow::Result<()> {
    let heights = [
        height_series(learned, "learned"),
        height_series(pd2t2, PD2T2_FIGURE_LABEL),
    ];
    let commands = commands_beside_pd2t2(learned, "learned", pd2t2);
    let title = format!(
        "Hold: frozen learned policy vs {PD2T2_FIGURE_LABEL}, same disturbances (paper, Fig. 6)"
    );
    heights_over_panel(
        &out.join("hold"),
        resolution,
        &title,
        &heights,
        target_m,
        "command",
        &commands,
    )
}

/// `altitude.png` and `.svg` of a learning flight: the true height with
/// the exploration rate beneath (the paper's Fig. 4).
pub fn draw_learning_altitude(
    out: &Path,
    resolution: Resolution,
    flight: &DrawnFlight,
    epsilon: Series,
    target_m: f64,
) -> anyhow::Result<()> {
    let heights = [height_series(flight, "height, learning")];
    let epsilon = [epsilon];
    heights_over_panel(
        &out.join("altitude"),
        resolution,
        "Learning online from switch-on (paper, Fig. 4)",
        &heights,
        target_m,
        "epsilon",
        &epsilon,
    )
}

/// PD^2-T_2 as the figures print it (the bundled font has the glyphs).
pub const PD2T2_FIGURE_LABEL: &str = "PD²-T₂";

/// What a figure draws of a flight: the true height and the command at
/// every tick. Kept apart from the tick log so that a shard can carry it
/// to the merge that draws the figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrawnFlight {
    /// End of each tick, seconds since reset.
    pub t_s: Vec<f64>,
    /// True height at the end of each tick, metres.
    pub height_m: Vec<f64>,
    /// The command applied during each tick.
    pub command: Vec<f64>,
}

impl DrawnFlight {
    /// The heights and commands of `log`.
    pub fn of(log: &TruthLog) -> DrawnFlight {
        let (t_s, height_m) = log.heights();
        let (_, command) = log.commands();
        DrawnFlight {
            t_s,
            height_m,
            command,
        }
    }
}

/// True height over time as a plot series.
pub fn height_series(flight: &DrawnFlight, label: &str) -> Series {
    Series::new(label, flight.t_s.clone(), flight.height_m.clone())
}

/// The command over time as a plot series.
pub fn command_series(flight: &DrawnFlight, label: &str) -> Series {
    Series::new(label, flight.t_s.clone(), flight.command.clone())
}

/// The command panel of a hold beside PD^2-T_2's: the learned policy's
/// command (colour 0; it changes once a control period), and PD^2-T_2's
/// virtual PWM (colour 1) as its mean over each second over its pulses,
/// drawn faint: the pulses alone fill the panel and hide the thrust they
/// average to.
pub fn commands_beside_pd2t2(
    learned: &DrawnFlight,
    learned_label: &str,
    pd2t2: &DrawnFlight,
) -> Vec<Series> {
    let pulses = command_series(pd2t2, &format!("{PD2T2_FIGURE_LABEL} pulses"))
        .with_colour(1)
        .faint();
    let mean = pulses.means_over(1.0, format!("{PD2T2_FIGURE_LABEL}, mean over 1 s"));
    vec![
        command_series(learned, learned_label).with_colour(0),
        mean,
        pulses,
    ]
}

/// Epsilon at each decision as a plot series.
pub fn epsilon_series(decisions: &[Decision]) -> Series {
    Series::new(
        "epsilon",
        decisions.iter().map(|d| d.t_s).collect(),
        decisions.iter().map(|d| d.epsilon).collect(),
    )
}

/// The hyperparameters of a GP Q-function, as summaries show them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HyperparameterSummary {
    /// Length-scales of `(d, v, a)`, or of `(d, v, a_prev, a)` when the
    /// previous command is an input.
    pub length_scales: Vec<f64>,
    /// Constant prior mean of the returns.
    pub mean: f64,
    /// Noise variance.
    pub noise_variance: f64,
    /// Signal variance.
    pub signal_variance: f64,
    /// Weights of the trend under the GP, of `[1, d, v, d v, a, a d, a v,
    /// a^2]` (`[gp] trend`); absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trend: Option<Vec<f64>>,
}

impl HyperparameterSummary {
    /// The learner's present hyperparameters.
    pub fn of(learner: &MonteCarloLearner<GpQ>) -> HyperparameterSummary {
        let h = learner.q().gp().hyperparameters();
        HyperparameterSummary {
            length_scales: h.kernel.length_scales.clone(),
            mean: h.mean,
            noise_variance: h.noise_variance,
            signal_variance: h.kernel.signal_variance,
            trend: learner.q().trend().map(|t| t.weights.to_vec()),
        }
    }
}

/// What `blimp baseline dp` reports: how the value iteration converged and
/// where the policy was written (fields in alphabetical order, as the first
/// releases printed them).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DpReport {
    /// The largest Bellman residual of the solved values.
    pub bellman_residual: f64,
    /// The largest change of a value in the last sweep.
    pub last_change: f64,
    /// The policy as CSV.
    pub policy_csv: PathBuf,
    /// The policy as a figure.
    pub policy_png: PathBuf,
    /// Sweeps of value iteration.
    pub sweeps: usize,
}

impl DpReport {
    /// Write `policy`'s files into `out` and report them.
    pub fn write(
        out: &Path,
        resolution: Resolution,
        policy: &DpPolicy,
        config: &crate::config::Config,
    ) -> anyhow::Result<DpReport> {
        let (sweeps, last_change) = policy.convergence();
        let (policy_csv, policy_png) = write_dp_policy(out, resolution, policy, config)?;
        Ok(DpReport {
            bellman_residual: policy.bellman_residual(),
            last_change,
            policy_csv,
            policy_png,
            sweeps,
        })
    }
}

impl std::fmt::Display for DpReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "DP policy: {} sweeps, last change {:.1e}, Bellman residual {:.1e}; wrote {} and {}",
            self.sweeps,
            self.last_change,
            self.bellman_residual,
            self.policy_csv.display(),
            self.policy_png.display()
        )
    }
}

/// `policy.csv`, `policy.png` and `policy.svg` of the DP policy alone, on a
/// fine grid over the whole hall (`d` every 0.05 m, `v` every 0.02 m/s from
/// -0.4 to 0.4); returns the CSV's and the PNG's paths.
pub fn write_dp_policy(
    out: &Path,
    resolution: Resolution,
    policy: &DpPolicy,
    config: &crate::config::Config,
) -> anyhow::Result<(std::path::PathBuf, std::path::PathBuf)> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    // The (d, v) policy on a fine grid over the whole hall.
    let (d_nodes, _) = policy.grid();
    let (d_lo, d_hi) = (d_nodes[0], d_nodes[d_nodes.len() - 1]);
    let d: Vec<f64> = (0..=((d_hi - d_lo) / 0.05).round() as usize)
        .map(|i| d_lo + 0.05 * i as f64)
        .collect();
    let v: Vec<f64> = (0..=40).map(|j| -0.4 + 0.02 * f64::from(j)).collect();
    let mut actions = Vec::with_capacity(d.len() * v.len());
    let csv_path = out.join("policy.csv");
    let mut csv = CsvFile::new(&csv_path);
    csv.write_record(["d_m", "v_mps", "action"])?;
    for di in &d {
        for vj in &v {
            let a = policy.action_dv(*di, *vj);
            actions.push(a);
            csv.write_record([format!("{di:.3}"), format!("{vj:.3}"), format!("{a}")])?;
        }
    }
    csv.finish()?;
    let panels = [Heatmap {
        title: format!(
            "target {} m, gamma {}",
            config.flight.target_m, config.learn.gamma
        ),
        d_m: d,
        v_mps: v,
        actions,
    }];
    let [png, _svg] = png_and_svg(&out.join("policy"), resolution, |path, resolution| {
        policy_heatmaps(
            path,
            resolution,
            "DP policy (optimal for the noise-free simulator)",
            &panels,
        )
    })?;
    Ok((csv_path, png))
}

/// A flight's altitude plot from the estimated height once the filter is
/// initialised (hardware has no true state), as `STEM.png` and `STEM.svg`:
/// epsilon beneath for a learning flight, the command (its mean over each
/// second over its pulses) for a fixed controller; nothing is drawn for a
/// flight without an estimate.
pub fn estimated_altitude_plot(
    stem: &Path,
    resolution: Resolution,
    title: &str,
    ticks: &TruthLog,
    decisions: &[Decision],
    target_m: f64,
) -> anyhow::Result<()> {
    let estimated = || ticks.ticks.iter().filter(|t| t.estimate.initialised);
    let heights = Series::new(
        "estimated height",
        estimated().map(|t| t.t_s).collect(),
        estimated().map(|t| t.estimate.height_m).collect(),
    );
    if heights.t_s.is_empty() {
        return Ok(());
    }
    let heights = [heights];
    let (bottom_label, bottom) = if decisions.is_empty() {
        let pulses = Series::new(
            "command",
            ticks.ticks.iter().map(|t| t.t_s).collect(),
            ticks.ticks.iter().map(|t| t.command).collect(),
        )
        .with_colour(1)
        .faint();
        let mean = pulses.means_over(1.0, "command, mean over 1 s");
        ("command", vec![mean, pulses])
    } else {
        ("epsilon", vec![epsilon_series(decisions)])
    };
    heights_over_panel(
        stem,
        resolution,
        title,
        &heights,
        target_m,
        bottom_label,
        &bottom,
    )
}

/// Where a command's folder goes without `--out`: `runs/` of the working
/// folder.
pub const DEFAULT_RUNS_DIR: &str = "runs";

/// Most existing names listed when an `--out` folder is refused.
const LISTED: usize = 5;

/// The folder a command writes to, created: `--out` if given, refused if
/// it already holds anything unless `--force` (which then lets its files be
/// overwritten); else a new `runs/<prefix>-<unix time>` (with `-2`, `-3`,
/// ... when that exists), made with one `create_dir`, which fails if the
/// folder exists: two runs started in the same second get two folders.
pub fn output_folder(prefix: &str, out: Option<&Path>, force: bool) -> anyhow::Result<PathBuf> {
    if let Some(dir) = out {
        let held: Vec<String> = match std::fs::read_dir(dir) {
            Ok(entries) => entries
                .filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect(),
            Err(_) => Vec::new(),
        };
        if !held.is_empty() && !force {
            let mut names = held.clone();
            names.sort();
            let more = names.len().saturating_sub(LISTED);
            names.truncate(LISTED);
            return Err(crate::settings::SettingsError(format!(
                "--out {} already holds {} ({}{}): pass --force to write over them, or choose another folder",
                dir.display(),
                if held.len() == 1 { "a file".to_string() } else { format!("{} files", held.len()) },
                names.join(", "),
                if more > 0 { format!(" and {more} more") } else { String::new() },
            ))
            .into());
        }
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        return Ok(dir.to_path_buf());
    }
    let runs = Path::new(DEFAULT_RUNS_DIR);
    std::fs::create_dir_all(runs).with_context(|| format!("cannot create {}", runs.display()))?;
    let seconds = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    for n in 1..=1000u32 {
        let name = if n == 1 {
            format!("{prefix}-{seconds}")
        } else {
            format!("{prefix}-{seconds}-{n}")
        };
        let dir = runs.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("cannot create {}", dir.display())),
        }
    }
    anyhow::bail!("1000 folders runs/{prefix}-{seconds}-N exist already: pass --out")
}
