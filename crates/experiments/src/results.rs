//! The typed results of the paper's experiments: one row type and one
//! summary type per figure. NAME.csv and the `rows` of NAME.json are the
//! rows in [`FigureRow::COLUMNS`] order; NAME.json's other fields are the
//! summary's.

use blimp_flight::metrics::HoldSummary;
use serde::{Deserialize, Serialize};

/// A row of a figure's table.
pub trait FigureRow {
    /// Column names, with units, in CSV order.
    const COLUMNS: &'static [&'static str];

    /// The row's numbers in [`FigureRow::COLUMNS`] order; a missing value
    /// (no p-value, never settled) is NaN, written as an empty CSV field and
    /// JSON null, and a flag is 0 or 1.
    fn values(&self) -> Vec<f64>;
}

fn flag(b: bool) -> f64 {
    f64::from(u8::from(b))
}

/// Fig. 2 at one checkpoint: both learners' mean policy error with its 95%
/// interval, and the one-sided Welch test of GP < tabular.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fig2Row {
    /// Learning time, seconds.
    pub t_s: f64,
    /// GP Monte Carlo's mean policy error.
    pub gp_mean_error: f64,
    /// Lower end of its interval.
    pub gp_ci_low: f64,
    /// Upper end of its interval.
    pub gp_ci_high: f64,
    /// Tabular Monte Carlo's mean policy error.
    pub tabular_mean_error: f64,
    /// Lower end of its interval.
    pub tabular_ci_low: f64,
    /// Upper end of its interval.
    pub tabular_ci_high: f64,
    /// p of the one-sided Welch test (none for degenerate samples).
    pub p_value: Option<f64>,
    /// `p_value < 0.05`.
    pub gp_significantly_better: bool,
    /// GP's mean error weighted by the states either learner visited on
    /// the run's seed.
    #[serde(with = "blimp_core::nan_as_null")]
    pub gp_mean_error_visit_weighted: f64,
    /// Tabular's, weighted alike.
    #[serde(with = "blimp_core::nan_as_null")]
    pub tabular_mean_error_visit_weighted: f64,
    /// p of the one-sided Welch test on the weighted errors.
    pub p_value_visit_weighted: Option<f64>,
}

impl FigureRow for Fig2Row {
    const COLUMNS: &'static [&'static str] = &[
        "t_s",
        "gp_mean_error",
        "gp_ci_low",
        "gp_ci_high",
        "tabular_mean_error",
        "tabular_ci_low",
        "tabular_ci_high",
        "p_value",
        "gp_significantly_better",
        "gp_mean_error_visit_weighted",
        "tabular_mean_error_visit_weighted",
        "p_value_visit_weighted",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.t_s,
            self.gp_mean_error,
            self.gp_ci_low,
            self.gp_ci_high,
            self.tabular_mean_error,
            self.tabular_ci_low,
            self.tabular_ci_high,
            self.p_value.unwrap_or(f64::NAN),
            flag(self.gp_significantly_better),
            self.gp_mean_error_visit_weighted,
            self.tabular_mean_error_visit_weighted,
            self.p_value_visit_weighted.unwrap_or(f64::NAN),
        ]
    }
}

/// Fig. 2's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig2Summary {
    /// Runs per learner.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Learning seconds per run.
    pub seconds: f64,
    /// Returns between the GP's refits once the interval has grown.
    pub gp_refit_every_returns: u64,
    /// The checkpoints, seconds.
    pub checkpoints_s: Vec<f64>,
    /// GP's mean error per checkpoint.
    pub gp_mean_error: Vec<f64>,
    /// Tabular's mean error per checkpoint.
    pub tabular_mean_error: Vec<f64>,
    /// Welch p-values per checkpoint.
    pub p_values: Vec<Option<f64>>,
    /// Significance per checkpoint.
    pub gp_significantly_better: Vec<bool>,
    /// GP's mean below tabular's at every checkpoint.
    pub gp_below_tabular_everywhere: bool,
    /// Every GP run's errors, per checkpoint.
    pub gp_errors_per_run: Vec<Vec<f64>>,
    /// Every tabular run's errors, per checkpoint.
    pub tabular_errors_per_run: Vec<Vec<f64>>,
    /// Every GP run's errors weighted by the states either learner visited
    /// on its seed, per checkpoint.
    pub gp_visit_weighted_errors_per_run: Vec<Vec<f64>>,
    /// Every tabular run's, weighted alike.
    pub tabular_visit_weighted_errors_per_run: Vec<Vec<f64>>,
}

/// Fig. 3 at one checkpoint: the mean policy error with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fig3Row {
    /// Time since switch-on, seconds.
    pub t_s: f64,
    /// Mean policy error (the paper's uniform grid).
    pub mean_error: f64,
    /// Lower end of its interval.
    pub ci_low: f64,
    /// Upper end of its interval.
    pub ci_high: f64,
    /// Mean policy error weighted by the states each run visited.
    #[serde(with = "blimp_core::nan_as_null")]
    pub mean_error_visit_weighted: f64,
    /// Mean policy error on the visited states alone.
    #[serde(with = "blimp_core::nan_as_null")]
    pub mean_error_visited: f64,
    /// Mean policy error on the states never visited (the rest of the
    /// uniform grid's sum).
    #[serde(with = "blimp_core::nan_as_null")]
    pub mean_error_unvisited: f64,
}

impl FigureRow for Fig3Row {
    const COLUMNS: &'static [&'static str] = &[
        "t_s",
        "mean_error",
        "ci_low",
        "ci_high",
        "mean_error_visit_weighted",
        "mean_error_visited",
        "mean_error_unvisited",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.t_s,
            self.mean_error,
            self.ci_low,
            self.ci_high,
            self.mean_error_visit_weighted,
            self.mean_error_visited,
            self.mean_error_unvisited,
        ]
    }
}

/// Fig. 3's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig3Summary {
    /// Runs.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Learning seconds per run.
    pub seconds: f64,
    /// Every run's errors, per checkpoint.
    pub errors_per_run: Vec<Vec<f64>>,
    /// Every run's errors weighted by the states it visited over the whole
    /// run, per checkpoint.
    pub visit_weighted_errors_per_run: Vec<Vec<f64>>,
    /// Every run's errors on the states it visited at all, per checkpoint.
    pub visited_errors_per_run: Vec<Vec<f64>>,
    /// Every run's errors on the states it never visited, per checkpoint.
    pub unvisited_errors_per_run: Vec<Vec<f64>>,
    /// Mean share of the grid's states each run visited.
    pub visited_share: f64,
}

/// Fig. 4 at one decision of the shown run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fig4Row {
    /// Time, seconds.
    pub t_s: f64,
    /// True height, metres (NaN if unknown).
    #[serde(with = "blimp_core::nan_as_null")]
    pub true_height_m: f64,
    /// Estimated height, metres.
    pub est_height_m: f64,
    /// The action.
    pub action: f64,
    /// Epsilon.
    pub epsilon: f64,
    /// Whether the action was random.
    pub random: bool,
}

impl FigureRow for Fig4Row {
    const COLUMNS: &'static [&'static str] = &[
        "t_s",
        "true_height_m",
        "est_height_m",
        "action",
        "epsilon",
        "random",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.t_s,
            self.true_height_m,
            self.est_height_m,
            self.action,
            self.epsilon,
            flag(self.random),
        ]
    }
}

/// Fig. 4's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig4Summary {
    /// The run's seed.
    pub seed: u64,
    /// Its learning seconds.
    pub seconds: f64,
    /// Floor or ceiling contacts.
    pub collisions: u32,
    /// RMS height error over the last 60 s, metres.
    pub rms_error_last_60s_m: f64,
    /// Share of random actions.
    pub random_action_share: f64,
}

/// Fig. 5 at one grid state: the learned action and the DP's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fig5Row {
    /// Distance to the target, metres.
    pub d_m: f64,
    /// Vertical velocity, m/s.
    pub v_mps: f64,
    /// The learned greedy action.
    pub learned_action: f64,
    /// The DP's action.
    pub dp_action: f64,
}

impl FigureRow for Fig5Row {
    const COLUMNS: &'static [&'static str] = &["d_m", "v_mps", "learned_action", "dp_action"];

    fn values(&self) -> Vec<f64> {
        vec![self.d_m, self.v_mps, self.learned_action, self.dp_action]
    }
}

/// Fig. 5's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig5Summary {
    /// The run's seed.
    pub seed: u64,
    /// Its learning seconds.
    pub seconds: f64,
    /// Policy error vs DP at the end.
    pub policy_error_vs_dp: f64,
    /// Share of grid states where the DP commands |a| > 0.1 in which the
    /// learned action has the DP's sign.
    pub direction_agreement: f64,
    /// The grid's `d`, metres.
    pub d_m: Vec<f64>,
    /// The grid's `v`, m/s.
    pub v_mps: Vec<f64>,
}

/// Fig. 6 for one run: its hold against PD^2-T_2's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fig6Row {
    /// The run's seed.
    pub seed: u64,
    /// RMS error of the learned hold, metres.
    pub learned_rms_m: f64,
    /// RMS error of PD^2-T_2's hold, metres.
    pub pd2t2_rms_m: f64,
    /// Their ratio.
    pub rms_ratio: f64,
    /// Settling time of the learned hold, seconds.
    pub learned_settling_s: Option<f64>,
    /// Settling time of PD^2-T_2's.
    pub pd2t2_settling_s: Option<f64>,
    /// Overshoot of the learned hold, metres.
    pub learned_overshoot_m: f64,
    /// Overshoot of PD^2-T_2's, metres.
    pub pd2t2_overshoot_m: f64,
    /// Contacts while learning and in the learned hold.
    pub collisions: u32,
}

impl FigureRow for Fig6Row {
    const COLUMNS: &'static [&'static str] = &[
        "seed",
        "learned_rms_m",
        "pd2t2_rms_m",
        "rms_ratio",
        "learned_settling_s",
        "pd2t2_settling_s",
        "learned_overshoot_m",
        "pd2t2_overshoot_m",
        "collisions",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.seed as f64,
            self.learned_rms_m,
            self.pd2t2_rms_m,
            self.rms_ratio,
            self.learned_settling_s.unwrap_or(f64::NAN),
            self.pd2t2_settling_s.unwrap_or(f64::NAN),
            self.learned_overshoot_m,
            self.pd2t2_overshoot_m,
            f64::from(self.collisions),
        ]
    }
}

/// The hold figures Fig. 6's summary shows for its plotted run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShownHold {
    /// RMS error, metres.
    pub rms_error_m: f64,
    /// Settling time, seconds.
    pub settling_time_s: Option<f64>,
    /// Overshoot, metres.
    pub overshoot_m: f64,
    /// Contacts.
    pub collisions: u32,
}

impl From<&HoldSummary> for ShownHold {
    fn from(h: &HoldSummary) -> ShownHold {
        ShownHold {
            rms_error_m: h.rms_error_m,
            settling_time_s: h.settling_time_s,
            overshoot_m: h.overshoot_m,
            collisions: h.collisions,
        }
    }
}

/// Fig. 6's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fig6Summary {
    /// Runs.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Learning seconds per run.
    pub learn_seconds: f64,
    /// Hold seconds.
    pub hold_seconds: f64,
    /// Start of the holds, metres.
    pub hold_start_m: f64,
    /// Median over runs of the RMS ratio.
    pub median_rms_ratio: f64,
    /// The plotted run (the lower median).
    pub shown_seed: u64,
    /// Its learned hold.
    pub shown_learned: ShownHold,
    /// Its PD^2-T_2 hold.
    pub shown_pd2t2: ShownHold,
}

/// Time to parity at one learning time: per learner the median hold ratio
/// to PD^2-T_2 over runs and its interquartile band.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParityRow {
    /// Learning time before the hold, seconds.
    pub t_s: f64,
    /// Per learner (in the summary's `learners` order): median, 25th and
    /// 75th percentile of the hold ratio, and runs within 1.2x.
    pub learners: [ParityCell; 3],
}

/// One learner's hold ratios at one learning time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParityCell {
    /// Median over runs.
    pub median: f64,
    /// 25th percentile.
    pub q25: f64,
    /// 75th percentile.
    pub q75: f64,
    /// Runs within 1.2x of PD^2-T_2.
    pub within_1_2x: usize,
}

impl FigureRow for ParityRow {
    const COLUMNS: &'static [&'static str] = &[
        "t_s",
        "gp_default_median_ratio",
        "gp_default_q25_ratio",
        "gp_default_q75_ratio",
        "gp_default_within_1_2x",
        "gp_paper_median_ratio",
        "gp_paper_q25_ratio",
        "gp_paper_q75_ratio",
        "gp_paper_within_1_2x",
        "tabular_median_ratio",
        "tabular_q25_ratio",
        "tabular_q75_ratio",
        "tabular_within_1_2x",
    ];

    fn values(&self) -> Vec<f64> {
        let mut v = vec![self.t_s];
        for c in &self.learners {
            v.extend([c.median, c.q25, c.q75, c.within_1_2x as f64]);
        }
        v
    }
}

/// The parity experiment's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParitySummary {
    /// Runs per learner and learning time.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// The learners, in column order.
    pub learners: Vec<String>,
    /// Hold seconds.
    pub hold_seconds: f64,
    /// Start of the holds, metres.
    pub hold_start_m: f64,
    /// Hold ratio per learner, per learning time, per run.
    pub ratios: Vec<Vec<Vec<f64>>>,
    /// Collisions per learner, over all its learning flights and holds.
    pub collisions: Vec<u32>,
}

/// One run on one variant blimp: the learned hold against PD^2-T_2 at its
/// default gains and re-tuned for that blimp, and against the DP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VariantRow {
    /// The variant, an index into the summary's `variants`.
    pub variant: usize,
    /// The seed.
    pub seed: u64,
    /// Learned hold RMS error, metres.
    pub learned_rms_m: f64,
    /// PD^2-T_2 at its default gains, metres.
    pub pd2t2_default_rms_m: f64,
    /// PD^2-T_2 re-tuned for this blimp, metres.
    pub pd2t2_tuned_rms_m: f64,
    /// The DP policy at the learner's period, metres.
    pub dp_rms_m: f64,
    /// Learned over PD^2-T_2 at default gains.
    pub ratio_to_default_pd2t2: f64,
    /// Learned over re-tuned PD^2-T_2.
    pub ratio_to_tuned_pd2t2: f64,
    /// Learned over the DP.
    pub ratio_to_dp: f64,
    /// Learned hold RMS after its first 60 s, metres.
    pub learned_settled_rms_m: f64,
    /// Contacts while learning and in the learned hold.
    pub collisions: u32,
}

impl FigureRow for VariantRow {
    const COLUMNS: &'static [&'static str] = &[
        "variant",
        "seed",
        "learned_rms_m",
        "pd2t2_default_rms_m",
        "pd2t2_tuned_rms_m",
        "dp_rms_m",
        "ratio_to_default_pd2t2",
        "ratio_to_tuned_pd2t2",
        "ratio_to_dp",
        "learned_settled_rms_m",
        "collisions",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.variant as f64,
            self.seed as f64,
            self.learned_rms_m,
            self.pd2t2_default_rms_m,
            self.pd2t2_tuned_rms_m,
            self.dp_rms_m,
            self.ratio_to_default_pd2t2,
            self.ratio_to_tuned_pd2t2,
            self.ratio_to_dp,
            self.learned_settled_rms_m,
            f64::from(self.collisions),
        ]
    }
}

/// One variant blimp's figures over its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantFigures {
    /// The preset file.
    pub preset: String,
    /// PD^2-T_2's gains re-tuned for it.
    pub tuned_gains: blimp_control::Pd2T2Gains,
    /// Median ratio to PD^2-T_2 at default gains.
    pub median_ratio_to_default_pd2t2: f64,
    /// Worst ratio to PD^2-T_2 at default gains.
    pub worst_ratio_to_default_pd2t2: f64,
    /// Median ratio to re-tuned PD^2-T_2.
    pub median_ratio_to_tuned_pd2t2: f64,
    /// Worst ratio to re-tuned PD^2-T_2.
    pub worst_ratio_to_tuned_pd2t2: f64,
    /// Median ratio to the DP.
    pub median_ratio_to_dp: f64,
    /// Median settled RMS of the learned hold, metres.
    pub median_settled_rms_m: f64,
    /// Collisions over all runs.
    pub collisions: u32,
}

/// The variant-blimp experiment's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantsSummary {
    /// Runs per variant.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Learning seconds per run.
    pub learn_seconds: f64,
    /// Hold seconds.
    pub hold_seconds: f64,
    /// Start of the holds, metres.
    pub hold_start_m: f64,
    /// Per variant, in `variant` index order.
    pub variants: Vec<VariantFigures>,
}

/// One run of the adaptation experiment: learning on through a change of
/// payload or lift, against PD^2-T_2 through the same change.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdaptRow {
    /// The change, an index into the summary's `cases`.
    pub case: usize,
    /// The seed.
    pub seed: u64,
    /// The learner's RMS error over the 30 s before the change, metres.
    pub learned_before_rms_m: f64,
    /// PD^2-T_2's over the same 30 s, metres.
    pub pd2t2_before_rms_m: f64,
    /// Their ratio: how far from PD^2-T_2 the learner held before anything
    /// changed (still exploring then, at epsilon about 0.1 after 300 s: the
    /// same window the recovery time is measured against), beside the
    /// greedy ratio after the change.
    pub ratio_before: f64,
    /// The learner's RMS error over the 120 s after it, metres.
    pub learned_after_rms_m: f64,
    /// PD^2-T_2's over the same 120 s, metres.
    pub pd2t2_after_rms_m: f64,
    /// Their ratio.
    pub ratio_after: f64,
    /// Seconds from the change until a 30 s window wholly after it has an
    /// RMS error within 1.2x of the learner's before it (none: not within
    /// the flight).
    pub learned_recovery_s: Option<f64>,
    /// The same for PD^2-T_2, against its own error before the change.
    pub pd2t2_recovery_s: Option<f64>,
    /// Contacts over the learner's whole flight.
    pub collisions: u32,
}

impl FigureRow for AdaptRow {
    const COLUMNS: &'static [&'static str] = &[
        "case",
        "seed",
        "learned_before_rms_m",
        "pd2t2_before_rms_m",
        "ratio_before",
        "learned_after_rms_m",
        "pd2t2_after_rms_m",
        "ratio_after",
        "learned_recovery_s",
        "pd2t2_recovery_s",
        "collisions",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.case as f64,
            self.seed as f64,
            self.learned_before_rms_m,
            self.pd2t2_before_rms_m,
            self.ratio_before,
            self.learned_after_rms_m,
            self.pd2t2_after_rms_m,
            self.ratio_after,
            self.learned_recovery_s.unwrap_or(f64::NAN),
            self.pd2t2_recovery_s.unwrap_or(f64::NAN),
            f64::from(self.collisions),
        ]
    }
}

/// One change's figures over its runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptCase {
    /// What changed, in words.
    pub change: String,
    /// Median ratio to PD^2-T_2 over the 30 s before the change.
    pub median_ratio_before: f64,
    /// Median ratio to PD^2-T_2 over the 120 s after the change.
    pub median_ratio_after: f64,
    /// Worst ratio.
    pub worst_ratio_after: f64,
    /// Runs whose learner recovered within the flight.
    pub recovered: usize,
    /// Median recovery time of those that did, seconds.
    pub median_recovery_s: Option<f64>,
    /// Collisions over all runs.
    pub collisions: u32,
}

/// The adaptation experiment's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AdaptSummary {
    /// Runs per change.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Exploring ended here, seconds; the greedy policy learned on from
    /// then (absent in results from before the settling minute, which
    /// explored until the change).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explored_until_s: Option<f64>,
    /// Learning seconds before the change.
    pub change_at_s: f64,
    /// Seconds flown after it.
    pub flown_after_s: f64,
    /// Per change, in `case` index order.
    pub cases: Vec<AdaptCase>,
}

/// Learning for hours at one learning time: per learner the hold ratio's
/// median, band and worst over runs, and what went wrong.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LifelongRow {
    /// Learning time before the hold, seconds.
    pub t_s: f64,
    /// Per learner, in the summary's `learners` order.
    pub learners: [LifelongCell; 2],
}

/// One learner's holds at one learning time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LifelongCell {
    /// Median hold ratio to PD^2-T_2.
    pub median: f64,
    /// 25th percentile.
    pub q25: f64,
    /// 75th percentile.
    pub q75: f64,
    /// Worst run.
    pub worst: f64,
    /// Runs within 1.2x.
    pub within_1_2x: usize,
    /// Median RMS after the hold's first 60 s, metres.
    pub settled_median_m: f64,
    /// Holds in a limit cycle (`blimp_session::Oscillation`).
    pub limit_cycles: usize,
    /// Contacts in the holds.
    pub collisions: u32,
    /// At T >= 1,000 s: runs whose hold is worse than 1.05x their own
    /// after 300 s (0 before).
    pub worse_than_300_s: usize,
}

impl FigureRow for LifelongRow {
    const COLUMNS: &'static [&'static str] = &[
        "t_s",
        "gp_default_median_ratio",
        "gp_default_q25_ratio",
        "gp_default_q75_ratio",
        "gp_default_worst_ratio",
        "gp_default_within_1_2x",
        "gp_default_settled_median_m",
        "gp_default_limit_cycles",
        "gp_default_collisions",
        "gp_default_worse_than_300_s",
        "gp_paper_median_ratio",
        "gp_paper_q25_ratio",
        "gp_paper_q75_ratio",
        "gp_paper_worst_ratio",
        "gp_paper_within_1_2x",
        "gp_paper_settled_median_m",
        "gp_paper_limit_cycles",
        "gp_paper_collisions",
        "gp_paper_worse_than_300_s",
    ];

    fn values(&self) -> Vec<f64> {
        let mut v = vec![self.t_s];
        for c in &self.learners {
            v.extend([
                c.median,
                c.q25,
                c.q75,
                c.worst,
                c.within_1_2x as f64,
                c.settled_median_m,
                c.limit_cycles as f64,
                f64::from(c.collisions),
                c.worse_than_300_s as f64,
            ]);
        }
        v
    }
}

/// The three policy errors of one greedy policy (see
/// [`blimp_baseline::weighted_policy_error`]): uniform over the paper's
/// grid, weighted by the states a flight visited, and on those states alone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LadderErrors {
    /// The paper's metric.
    pub uniform: f64,
    /// Weighted by visits (NaN: nothing visited on the grid).
    #[serde(with = "blimp_core::nan_as_null")]
    pub visit_weighted: f64,
    /// On the visited states alone.
    #[serde(with = "blimp_core::nan_as_null")]
    pub visited: f64,
}

/// One step of the ablation ladder, as the report names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LadderStepInfo {
    /// Its short name (`paper`, `prior-mean`, ...).
    pub name: String,
    /// Its configuration file in the repository.
    pub file: String,
    /// The fields it changes from the step before, `section.field`.
    pub changes: Vec<String>,
}

/// One step of the ladder over the runs: means of the policy errors, the
/// one-sided Welch test of GP below tabular after the whole flight, and
/// the hold ratio's quartiles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LadderRow {
    /// Step index (0 = the paper's learner).
    pub step: f64,
    /// Fig. 3 at switch-on, uniform grid.
    pub fig3_uniform_start: f64,
    /// Fig. 3 after 600 s, uniform grid.
    pub fig3_uniform: f64,
    /// Fig. 3 at switch-on, weighted by the visits of the first 600 s.
    pub fig3_weighted_start: f64,
    /// Fig. 3 after 600 s, weighted alike.
    pub fig3_weighted: f64,
    /// Fig. 3 at switch-on, on the states visited in the first 600 s.
    pub fig3_visited_start: f64,
    /// Fig. 3 after 600 s, on those states.
    pub fig3_visited: f64,
    /// Fig. 2: GP-MC at the end, uniform grid.
    pub fig2_gp: f64,
    /// Fig. 2: GP-MC at the end, weighted by the whole flight's visits.
    pub fig2_gp_weighted: f64,
    /// Fig. 2: tabular MC at the end, uniform grid.
    pub fig2_tabular: f64,
    /// Fig. 2: tabular MC at the end, weighted by its own visits.
    pub fig2_tabular_weighted: f64,
    /// One-sided Welch p-value of GP-MC below tabular MC (uniform).
    pub fig2_p_value: f64,
    /// Fig. 6: median hold ratio to PD^2-T_2.
    pub hold_median: f64,
    /// Its lower quartile.
    pub hold_q25: f64,
    /// Its upper quartile.
    pub hold_q75: f64,
    /// The worst.
    pub hold_worst: f64,
    /// Contacts while learning, over the runs.
    pub collisions_learning: f64,
    /// Contacts in the holds, over the runs.
    pub collisions_hold: f64,
}

impl FigureRow for LadderRow {
    const COLUMNS: &'static [&'static str] = &[
        "step",
        "fig3_uniform_start",
        "fig3_uniform",
        "fig3_weighted_start",
        "fig3_weighted",
        "fig3_visited_start",
        "fig3_visited",
        "fig2_gp",
        "fig2_gp_weighted",
        "fig2_tabular",
        "fig2_tabular_weighted",
        "fig2_p_value",
        "hold_median",
        "hold_q25",
        "hold_q75",
        "hold_worst",
        "collisions_learning",
        "collisions_hold",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.step,
            self.fig3_uniform_start,
            self.fig3_uniform,
            self.fig3_weighted_start,
            self.fig3_weighted,
            self.fig3_visited_start,
            self.fig3_visited,
            self.fig2_gp,
            self.fig2_gp_weighted,
            self.fig2_tabular,
            self.fig2_tabular_weighted,
            self.fig2_p_value,
            self.hold_median,
            self.hold_q25,
            self.hold_q75,
            self.hold_worst,
            self.collisions_learning,
            self.collisions_hold,
        ]
    }
}

/// The ladder's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LadderSummary {
    /// Runs per step.
    pub runs: usize,
    /// Their seeds (the same for every step).
    pub seeds: Vec<u64>,
    /// Learning seconds per flight (Fig. 2's read-out).
    pub seconds: f64,
    /// Fig. 3's read-out, seconds of learning.
    pub fig3_at_s: f64,
    /// Learning before Fig. 6's hold, seconds.
    pub hold_after_s: f64,
    /// The steps, in order.
    pub steps: Vec<LadderStepInfo>,
    /// Every flight, `[step][run]`.
    pub flights: Vec<Vec<crate::ladder::StepFlight>>,
}

impl LadderSummary {
    /// The ladder as a Markdown table, one line per step.
    pub fn markdown(&self, rows: &[LadderRow]) -> String {
        let pct = |a: f64, b: f64| format!("{:.0}%", 100.0 * a / b);
        let mut md = format!(
            "| step | changes from the step before | Fig. 3 after {:.0} s, % of switch-on: uniform / weighted / visited | Fig. 2 after {:.0} s: GP-MC (weighted) vs tabular (weighted), p | Fig. 6 hold ratio after {:.0} s: median (worst) | collisions learning / holding |\n|---|---|---|---|---|---|\n",
            self.fig3_at_s, self.seconds, self.hold_after_s
        );
        for (info, r) in self.steps.iter().zip(rows) {
            let changes = if info.changes.is_empty() {
                format!("`{}`", info.file)
            } else {
                info.changes
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            md.push_str(&format!(
                "| {} {} | {changes} | {} / {} / {} | {:.1} ({:.1}) vs {:.1} ({:.1}), {:.3} | {:.2} ({:.2}) | {:.0} / {:.0} |\n",
                r.step,
                info.name,
                pct(r.fig3_uniform, r.fig3_uniform_start),
                pct(r.fig3_weighted, r.fig3_weighted_start),
                pct(r.fig3_visited, r.fig3_visited_start),
                r.fig2_gp,
                r.fig2_gp_weighted,
                r.fig2_tabular,
                r.fig2_tabular_weighted,
                r.fig2_p_value,
                r.hold_median,
                r.hold_worst,
                r.collisions_learning,
                r.collisions_hold,
            ));
        }
        md
    }
}

/// The lifelong experiment's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LifelongSummary {
    /// Runs per learner.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// The learners, in column order.
    pub learners: Vec<String>,
    /// Learning times of the holds, seconds.
    pub times_s: Vec<f64>,
    /// Hold seconds.
    pub hold_seconds: f64,
    /// Start of the holds, metres.
    pub hold_start_m: f64,
    /// Settled oscillation above which a hold is a limit cycle, metres.
    pub limit_cycle_amplitude_m: f64,
    /// Every hold, per learner, per learning time, per run.
    pub holds: Vec<Vec<Vec<crate::lifelong::LifelongHold>>>,
    /// Contacts while learning, per learner over all runs.
    pub collisions_learning: Vec<u32>,
    /// The limit's hold per run (model-predictive control on the true
    /// plant), in run order; empty from shards written before it was flown.
    #[serde(default)]
    pub limit: Vec<crate::lifelong::LimitHold>,
    /// The learner under test learning on for hours through a payload step
    /// and a lift drift, against PD^2-T_2.
    pub learning_on: Option<crate::lifelong::LearningOn>,
}

/// One figure's rows and summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FigureData<R, S> {
    /// The table.
    pub rows: Vec<R>,
    /// The summary.
    pub summary: S,
}

/// What one figure produced, by figure.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum FigureResult {
    /// GP vs tabular Monte Carlo.
    Fig2(FigureData<Fig2Row, Fig2Summary>),
    /// The online learning curve.
    Fig3(FigureData<Fig3Row, Fig3Summary>),
    /// Altitude and epsilon of one run.
    Fig4(FigureData<Fig4Row, Fig4Summary>),
    /// That run's policy beside the DP's.
    Fig5(FigureData<Fig5Row, Fig5Summary>),
    /// Learned vs PD^2-T_2.
    Fig6(FigureData<Fig6Row, Fig6Summary>),
    /// Hold ratio against learning time, per learner.
    Parity(FigureData<ParityRow, ParitySummary>),
    /// The default learner on variant blimps.
    Variants(FigureData<VariantRow, VariantsSummary>),
    /// Learning on through a change of payload or lift.
    Adapt(FigureData<AdaptRow, AdaptSummary>),
    /// Learning and holding through faults.
    Faults(FigureData<FaultRow, FaultsSummary>),
    /// Learning for hours.
    Lifelong(FigureData<LifelongRow, LifelongSummary>),
    /// The ablation ladder from the paper's learner to the default.
    Ladder(FigureData<LadderRow, LadderSummary>),
}

/// One run of the fault campaign.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultRow {
    /// The seed (of the disturbances, the exploration and the fault plan).
    pub seed: u64,
    /// Sensor faults injected.
    pub sensor_faults: usize,
    /// Contacts with floor or ceiling while learning.
    pub collisions_learning: u32,
    /// Contacts in the learned hold.
    pub collisions_hold: u32,
    /// Contacts in PD^2-T_2's hold.
    pub pd2t2_collisions_hold: u32,
    /// RMS error of the learned hold, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub learned_rms_m: f64,
    /// RMS error of PD^2-T_2's hold through the same faults, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub pd2t2_rms_m: f64,
    /// Their ratio.
    #[serde(with = "blimp_core::nan_as_null")]
    pub ratio_to_pd2t2: f64,
    /// Whether any decision, learning-curve point or hold figure was not a
    /// number.
    pub nan_found: bool,
}

impl FigureRow for FaultRow {
    const COLUMNS: &'static [&'static str] = &[
        "seed",
        "sensor_faults",
        "collisions_learning",
        "collisions_hold",
        "pd2t2_collisions_hold",
        "learned_rms_m",
        "pd2t2_rms_m",
        "ratio_to_pd2t2",
        "nan_found",
    ];

    fn values(&self) -> Vec<f64> {
        vec![
            self.seed as f64,
            self.sensor_faults as f64,
            f64::from(self.collisions_learning),
            f64::from(self.collisions_hold),
            f64::from(self.pd2t2_collisions_hold),
            self.learned_rms_m,
            self.pd2t2_rms_m,
            self.ratio_to_pd2t2,
            f64::from(u8::from(self.nan_found)),
        ]
    }
}

/// The fault campaign's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultsSummary {
    /// Runs.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Learning seconds per run.
    pub learn_seconds: f64,
    /// Hold seconds.
    pub hold_seconds: f64,
    /// Start of the holds, metres.
    pub hold_start_m: f64,
    /// Contacts while learning, over all runs.
    pub collisions_learning: u32,
    /// Contacts in the learned holds.
    pub collisions_hold: u32,
    /// Contacts in PD^2-T_2's holds.
    pub pd2t2_collisions_hold: u32,
    /// Runs in which anything was not a number.
    pub runs_with_nan: usize,
    /// Runs whose hold was within 1.2x of PD^2-T_2's.
    pub runs_within_1_2x: usize,
    /// Runs whose hold was within 1.5x.
    pub runs_within_1_5x: usize,
    /// Median hold ratio to PD^2-T_2.
    pub median_ratio_to_pd2t2: f64,
    /// Worst hold ratio (an unscored hold counts as the worst).
    pub worst_ratio_to_pd2t2: f64,
}

fn table<R: FigureRow>(rows: &[R]) -> (Vec<String>, Vec<Vec<f64>>) {
    (
        R::COLUMNS.iter().map(|c| (*c).to_owned()).collect(),
        rows.iter().map(FigureRow::values).collect(),
    )
}

impl FigureResult {
    /// Column names and rows of numbers, as NAME.csv and NAME.json write them.
    pub fn table(&self) -> (Vec<String>, Vec<Vec<f64>>) {
        match self {
            FigureResult::Fig2(f) => table(&f.rows),
            FigureResult::Fig3(f) => table(&f.rows),
            FigureResult::Fig4(f) => table(&f.rows),
            FigureResult::Fig5(f) => table(&f.rows),
            FigureResult::Fig6(f) => table(&f.rows),
            FigureResult::Parity(f) => table(&f.rows),
            FigureResult::Variants(f) => table(&f.rows),
            FigureResult::Adapt(f) => table(&f.rows),
            FigureResult::Faults(f) => table(&f.rows),
            FigureResult::Lifelong(f) => table(&f.rows),
            FigureResult::Ladder(f) => table(&f.rows),
        }
    }

    /// The summary as JSON (its fields join NAME.json's).
    pub fn summary_json(&self) -> Result<serde_json::Value, serde_json::Error> {
        match self {
            FigureResult::Fig2(f) => serde_json::to_value(&f.summary),
            FigureResult::Fig3(f) => serde_json::to_value(&f.summary),
            FigureResult::Fig4(f) => serde_json::to_value(&f.summary),
            FigureResult::Fig5(f) => serde_json::to_value(&f.summary),
            FigureResult::Fig6(f) => serde_json::to_value(&f.summary),
            FigureResult::Parity(f) => serde_json::to_value(&f.summary),
            FigureResult::Variants(f) => serde_json::to_value(&f.summary),
            FigureResult::Adapt(f) => serde_json::to_value(&f.summary),
            FigureResult::Faults(f) => serde_json::to_value(&f.summary),
            FigureResult::Lifelong(f) => serde_json::to_value(&f.summary),
            FigureResult::Ladder(f) => serde_json::to_value(&f.summary),
        }
    }

    /// A table for the report beyond the figure and the finding, in
    /// Markdown (the ladder's).
    pub fn markdown_table(&self) -> Option<String> {
        match self {
            FigureResult::Ladder(f) => Some(f.summary.markdown(&f.rows)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same_width<R: FigureRow>(row: R) {
        assert_eq!(row.values().len(), R::COLUMNS.len(), "{:?}", R::COLUMNS);
    }

    #[test]
    fn every_row_has_a_value_per_column_and_missing_values_are_nan() {
        let fig2 = Fig2Row {
            t_s: 100.0,
            gp_mean_error: 1.0,
            gp_ci_low: 0.5,
            gp_ci_high: 1.5,
            tabular_mean_error: 2.0,
            tabular_ci_low: 1.5,
            tabular_ci_high: 2.5,
            p_value: None,
            gp_significantly_better: true,
            gp_mean_error_visit_weighted: 10.0,
            tabular_mean_error_visit_weighted: 20.0,
            p_value_visit_weighted: Some(0.01),
        };
        assert!(fig2.values()[7].is_nan());
        assert_eq!(fig2.values()[8], 1.0);
        same_width(fig2);
        same_width(Fig3Row {
            t_s: 0.0,
            mean_error: 1.0,
            ci_low: 0.0,
            ci_high: 2.0,
            mean_error_visit_weighted: 0.5,
            mean_error_visited: 0.7,
            mean_error_unvisited: 1.2,
        });
        same_width(Fig4Row {
            t_s: 1.0,
            true_height_m: 0.5,
            est_height_m: 0.5,
            action: 0.3,
            epsilon: 1.0,
            random: false,
        });
        same_width(Fig5Row {
            d_m: 0.0,
            v_mps: 0.0,
            learned_action: 0.1,
            dp_action: 0.2,
        });
        let fig6 = Fig6Row {
            seed: 7,
            learned_rms_m: 0.2,
            pd2t2_rms_m: 0.2,
            rms_ratio: 1.0,
            learned_settling_s: None,
            pd2t2_settling_s: Some(40.0),
            learned_overshoot_m: 0.1,
            pd2t2_overshoot_m: 0.0,
            collisions: 2,
        };
        assert!(fig6.values()[4].is_nan());
        assert_eq!(fig6.values()[8], 2.0);
        same_width(fig6);
        let cell = ParityCell {
            median: 1.1,
            q25: 1.0,
            q75: 1.3,
            within_1_2x: 7,
        };
        let parity = ParityRow {
            t_s: 60.0,
            learners: [cell; 3],
        };
        assert_eq!(parity.values()[4], 7.0);
        same_width(parity);
        let adapt = AdaptRow {
            case: 1,
            seed: 3,
            learned_before_rms_m: 0.05,
            pd2t2_before_rms_m: 0.02,
            ratio_before: 2.5,
            learned_after_rms_m: 0.1,
            pd2t2_after_rms_m: 0.05,
            ratio_after: 2.0,
            learned_recovery_s: None,
            pd2t2_recovery_s: Some(31.0),
            collisions: 0,
        };
        assert!(adapt.values()[8].is_nan());
        same_width(adapt);
        same_width(VariantRow {
            variant: 2,
            seed: 600,
            learned_rms_m: 0.3,
            pd2t2_default_rms_m: 0.25,
            pd2t2_tuned_rms_m: 0.24,
            dp_rms_m: 0.26,
            ratio_to_default_pd2t2: 1.2,
            ratio_to_tuned_pd2t2: 1.25,
            ratio_to_dp: 1.15,
            learned_settled_rms_m: 0.05,
            collisions: 0,
        });
        let ladder = LadderRow {
            step: 3.0,
            fig3_uniform_start: 240.0,
            fig3_uniform: 120.0,
            fig3_weighted_start: 200.0,
            fig3_weighted: 50.0,
            fig3_visited_start: 230.0,
            fig3_visited: 90.0,
            fig2_gp: 100.0,
            fig2_gp_weighted: 20.0,
            fig2_tabular: 250.0,
            fig2_tabular_weighted: 60.0,
            fig2_p_value: 0.01,
            hold_median: 1.1,
            hold_q25: 1.0,
            hold_q75: 1.2,
            hold_worst: 1.5,
            collisions_learning: 0.0,
            collisions_hold: 1.0,
        };
        same_width(ladder);
        let summary = LadderSummary {
            runs: 2,
            seeds: vec![0, 1],
            seconds: 5000.0,
            fig3_at_s: 600.0,
            hold_after_s: 300.0,
            steps: vec![LadderStepInfo {
                name: "trend".into(),
                file: "presets/ladder/05-trend.toml".into(),
                changes: vec!["gp.trend".into()],
            }],
            flights: Vec::new(),
        };
        let table = summary.markdown(&[ladder]);
        assert!(
            table.contains("| 3 trend | `gp.trend` | 50% / 25% / 39% | 100.0 (20.0) vs 250.0 (60.0), 0.010 | 1.10 (1.50) | 0 / 1 |"),
            "{table}"
        );
    }
}
