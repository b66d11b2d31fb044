//! Settings of the GP Q-function (`[gp]`), their checks and their documentation.

use documented::DocumentedFields;
use serde::{Deserialize, Serialize};

/// Settings of the GP Q-function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct GpQConfig {
    /// Initial signal variance, in squared return units (returns over 7-11
    /// steps of -|d| span ~0 to -20).
    pub signal_variance: f64,
    /// Initial length-scales of `d` (m), `v` (m/s), `a`.
    pub length_scales: [f64; 3],
    /// Initial noise variance (returns vary with gusts and sensor noise).
    pub noise_variance: f64,
    /// Smallest length-scales a fit may choose for d (m), v (m/s), a. Finer
    /// structure than this cannot be resolved by a few hundred returns over
    /// the hall, and fitting it makes the greedy policy patchy. Successive
    /// returns share all but one reward, so their errors are correlated and
    /// the likelihood alone drives the length-scales to their lower bounds
    /// and the noise to its floor. Default [0.2 m, 0.05 m/s, 0.2]: about
    /// what one 1 s step moves the state near the target, and an eighth of
    /// the action range; chosen on development seeds (docs/learning.md, "How the defaults were
    /// chosen").
    pub min_length_scales: [f64; 3],
    /// Largest length-scales a fit may choose. For `a`, 8: five times the
    /// action interval's width. At the width (1.6, the default before) every
    /// fit looked at ended on the bound; with the trend's `a^2` term Q stays
    /// curved in `a` beyond it, and 8 gave better tails on the development
    /// seeds of the default hull and of the three variant blimps (2.5 and 4
    /// give a better median on large-heavy, but a seed over 3x on another
    /// hull; docs/learning.md, "How the defaults were chosen").
    pub max_length_scales: [f64; 3],
    /// Noise floor for fitting, squared return units: 0.03, a standard
    /// deviation of 0.17 against returns spanning ~20 (see
    /// `min_length_scales` for the measurement behind it).
    pub noise_floor: f64,
    /// Most samples kept (see `evict_among_oldest`). Default 1000: the
    /// factor of 1000 samples (4 MB) stays in a typical 8 MB L3 cache where
    /// that of 2000 (16 MB) does not, so a learning second at the full
    /// store costs about a quarter as much (BENCHMARKS.md, "Learning for
    /// hours"); on development seeds 100-109, with `evict_among_oldest` at
    /// 256, the holds after 3,000 and 10,000 s were as good as with 2000
    /// (docs/learning.md, "How the defaults were chosen").
    pub budget: usize,
    /// At the full budget, the sample evicted is, of this many least
    /// recently updated, the one the kernel correlates most with another
    /// (1 = the least recently updated, a sliding store, kept in
    /// `presets/paper.toml`). Default 256, a quarter of the budget: the
    /// oldest samples are the first minutes' exploration, the only ones of
    /// the actions the greedy policy no longer takes, and evicting among
    /// the 32 oldest removed them first: on development seeds 100-109
    /// (budget 1000) 2 of 10 flights then flew 3-10x their mean `|d|` for
    /// 5-30 minutes once the store filled. Among 256, no flight did so for
    /// more than a minute (1,000 = all of them: none at all, at 40% more
    /// CPU); the holds after 3,000 s had median 1.006 against 1.010 with
    /// 32 (docs/learning.md). Costs 256 N kernel evaluations per eviction
    /// (about 1 ms at 1000 samples), after the command is out.
    pub evict_among_oldest: usize,
    /// Merge distance (paper: 0.01), raw units.
    pub merge_distance: f64,
    /// Candidate actions on the grid over [-0.8, 0.8] before refinement.
    pub candidates: usize,
    /// First refit after this many returns; the interval then doubles up
    /// to `refit_every_returns`.
    pub first_refit_returns: u64,
    /// Refit interval once grown, returns (paper: 100 episodes).
    pub refit_every_returns: u64,
    /// While refits raise the likelihood by less than 3 nats (nothing the
    /// samples ask for), the refit interval doubles from
    /// `refit_every_returns` up to this many returns; a refit that gains
    /// more sets it back. Once the store is full the hyperparameters sit
    /// still (most on their bounds), and refits at the full budget were 80%
    /// of the CPU time of a 3,000 s run (BENCHMARKS.md, "Learning for
    /// hours"). Paper preset: 100, a refit after each round of 100 episodes.
    pub refit_longest_every_returns: u64,
    /// Most samples a refit's marginal likelihood is evaluated on (0 = all
    /// of them): above it, evenly spaced samples in the order they were
    /// stored (`blimp_gp::Snapshot::fit`), and the model is then factorised
    /// on all of them with what the fit chose. An evaluation costs O(M^3)
    /// rather than O(N^3): at the full budget of 1000, 500 samples make it
    /// 8 times cheaper. Decisions use the exact GP of every sample.
    pub fit_most_samples: usize,
    /// Most L-BFGS iterations per refit.
    pub fit_max_iterations: u64,
    /// Whether the noise of returns whose windows overlap is modelled as
    /// shared (Engel, Mannor and Meir's Monte Carlo GPTD; `blimp_gp::SharedNoise`):
    /// successive returns share all but one reward. Off: worse on development
    /// seeds (docs/learning.md, "How the defaults were chosen").
    pub shared_return_noise: bool,
    /// Initial variance of the shared noise, squared return units.
    pub shared_noise_variance: f64,
    /// Whether fits choose the shared noise's variance (else it stays as set).
    pub shared_noise_fitted: bool,
    /// With bootstrapped returns (`[learn] bootstrap_s > 0`): rounds of
    /// re-estimating every stored target from the current Q-function before
    /// each refit. Each round shrinks the targets' error by `gamma^n`.
    pub bootstrap_sweeps: usize,
    /// Forgetting for adaptation, seconds (0 = never forget): a new return
    /// removes samples older than this within `forget_radius` of it (see
    /// `gp_q/forgetting.rs`), so that where the blimp has fresh experience,
    /// experience from before a change of payload or lift stops counting.
    pub forget_after_s: f64,
    /// How near a new return must be to supersede an old sample, in units
    /// of the current length-scales.
    pub forget_radius: f64,
    /// Fit a trend under the GP (see `gp_q/trend.rs`): least squares of the
    /// returns on `[1, d, v, d v, a, a d, a v, a^2]` before every
    /// hyperparameter fit, the GP modelling what it leaves, so that where
    /// there are no samples the action's effect seen elsewhere still
    /// decides. Default on (the paper: off, a constant prior mean), chosen
    /// on development seeds (docs/learning.md, "How the defaults were chosen").
    pub trend: bool,
    /// Ridge of the trend's least squares, in squared feature units (a
    /// feature is of order 1 over the hall): 100. It shrinks the trend's
    /// action weights to about half or less (the sums of squares of `a`,
    /// `a d` and `a^2` over the ~290 samples after 300 s are 25-130), so that
    /// near the target the GP decides instead of the trend's quadratic in
    /// `a`, whose argmax is a proportional rule, with an offset on a hull
    /// that needs a large bias command. Chosen on development seeds of the
    /// default hull and of the three variant blimps against 10 (the default
    /// before), and on large-heavy's against 1, 3 and 30 (docs/learning.md,
    /// "How the defaults were chosen").
    pub trend_ridge: f64,
    /// The trend is first fitted at the first refit after at least this
    /// many returns (until then it is zero). Fitted on the first minute's
    /// few returns of mostly random actions, its weights follow their noise
    /// and can point the wrong way where there are no samples: in the fault
    /// campaign one run in 3,000 pushed down 1.3 m under the target and
    /// touched the floor with it fitted from 25 returns on.
    pub trend_after_returns: u64,
    /// Take the previous command as a fourth input, `(d, v, a_prev, a)`.
    /// The rotors lag the command (0.3 s on the default blimp), so the
    /// thrust during a step depends on the command before it, and `(d, v)`
    /// alone is not the whole state; the DP base-line policy has it for the
    /// same reason. Flown as a policy of `(d, v)` alone, the DP holds 1.06x
    /// PD^2-T_2 at 1 s (settled 0.077 m) where with it it holds 1.04x
    /// (0.064 m) (`blimp eval --controller dp-dv` / `dp`). Model-free: the
    /// learner's own last command. Default on (the paper: off), chosen on
    /// development seeds (docs/learning.md, "How the defaults were chosen").
    pub previous_action: bool,
    /// Initial length-scale of the previous command.
    pub previous_action_length_scale: f64,
    /// Smallest and largest length-scale a fit may choose for the previous
    /// command: [0.05, 10], as measured on development seeds (10 lets the
    /// fit switch the input off where it does not matter).
    pub previous_action_length_scale_bounds: [f64; 2],
    /// The GP's prior mean of the returns (what it predicts far from every
    /// sample): `"mean_return"` (default), the mean of the stored returns,
    /// set at every refit; or `"zero"`, the paper's eq. 6 (`q* = k* (K +
    /// sigma_n^2 I)^-1 q`, kept in `presets/paper.toml`). Every return is
    /// negative, so under a zero mean an action far from the samples looks
    /// better than any tried, and the greedy action there is the untried one.
    pub prior_mean: PriorMean,
}

/// The GP's prior mean of the returns (`[gp] prior_mean`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PriorMean {
    /// Zero everywhere (the paper's eq. 6).
    Zero,
    /// The mean of the stored returns, set at every refit (zero until the first).
    MeanReturn,
}

/// The longest length-scale a bound may name: the inputs span a few metres,
/// m/s and command units, so 1000 already switches an input off.
pub const LENGTH_SCALE_MOST: f64 = 1000.0;

impl GpQConfig {
    /// Check every field (`gp.*`).
    pub fn validate(&self) -> Result<(), blimp_core::FieldError> {
        let fields = blimp_core::Fields::section("gp");
        let count = |n: u64| n as f64;
        // The fit keeps the signal variance in [1e-2, 1e4] and every
        // length-scale in its [min, max]: a start outside would be refused
        // by the GP naming a hyperparameter rather than the field.
        fields.require(
            "signal_variance",
            self.signal_variance,
            (1e-2..=1e4).contains(&self.signal_variance),
            "must be in [0.01, 10000] (the fit's range)",
        )?;
        for k in 0..3 {
            let (low, high) = (self.min_length_scales[k], self.max_length_scales[k]);
            fields.require(
                "min_length_scales",
                low,
                low > 0.0 && low <= LENGTH_SCALE_MOST,
                "every bound must be in (0, 1000]",
            )?;
            fields.require(
                "max_length_scales",
                high,
                high >= low && high <= LENGTH_SCALE_MOST,
                "every bound must be in [min_length_scales, 1000]",
            )?;
            fields.require(
                "length_scales",
                self.length_scales[k],
                (low..=high).contains(&self.length_scales[k]),
                "every length-scale must lie in [min_length_scales, max_length_scales]",
            )?;
        }
        fields.require(
            "noise_variance",
            self.noise_variance,
            self.noise_variance >= self.noise_floor && self.noise_variance <= 1e3,
            "must be in [noise_floor, 1000] (the fit's range)",
        )?;
        fields.require(
            "noise_floor",
            self.noise_floor,
            self.noise_floor > 0.0 && self.noise_floor < 1e3,
            "must be in (0, 1000)",
        )?;
        fields.require(
            "budget",
            self.budget as f64,
            (1..=10_000).contains(&self.budget),
            "must be between 1 and 10000 (10000 samples make an 800 MB factor)",
        )?;
        fields.require(
            "evict_among_oldest",
            self.evict_among_oldest as f64,
            (1..=10_000).contains(&self.evict_among_oldest),
            "must be between 1 and 10000",
        )?;
        fields.require(
            "merge_distance",
            self.merge_distance,
            (0.0..=1.0).contains(&self.merge_distance),
            "must be in [0, 1] (the paper's is 0.01; at 1 every sample in a length-scale merges)",
        )?;
        fields.require(
            "candidates",
            self.candidates as f64,
            (3..=1001).contains(&self.candidates),
            "must be between 3 and 1001 (1001 resolves the action to 0.0016)",
        )?;
        fields.require(
            "refit_every_returns",
            count(self.refit_every_returns),
            self.refit_every_returns >= 1,
            "must be at least 1",
        )?;
        fields.require(
            "refit_longest_every_returns",
            count(self.refit_longest_every_returns),
            self.refit_longest_every_returns >= self.refit_every_returns,
            "must be at least refit_every_returns",
        )?;
        fields.require(
            "fit_most_samples",
            self.fit_most_samples as f64,
            self.fit_most_samples == 0 || (50..=10_000).contains(&self.fit_most_samples),
            "must be 0 (all samples) or between 50 and 10000",
        )?;
        fields.require(
            "fit_max_iterations",
            count(self.fit_max_iterations),
            self.fit_max_iterations <= 10_000,
            "must be at most 10000",
        )?;
        fields.require(
            "shared_noise_variance",
            self.shared_noise_variance,
            self.shared_noise_variance > 1e-4 && self.shared_noise_variance < 1e3,
            "must be in (1e-4, 1000)",
        )?;
        fields.require(
            "bootstrap_sweeps",
            self.bootstrap_sweeps as f64,
            self.bootstrap_sweeps <= 100,
            "must be at most 100",
        )?;
        fields.require(
            "forget_after_s",
            self.forget_after_s,
            self.forget_after_s.is_finite() && self.forget_after_s >= 0.0,
            "must be a number of seconds >= 0 (0 = never forget)",
        )?;
        fields.require(
            "forget_radius",
            self.forget_radius,
            self.forget_radius > 0.0 && self.forget_radius <= 10.0,
            "must be in (0, 10] length-scales",
        )?;
        fields.require(
            "trend_after_returns",
            count(self.trend_after_returns),
            self.trend_after_returns <= 1_000_000,
            "must be at most 1000000",
        )?;
        fields.require(
            "previous_action_length_scale",
            self.previous_action_length_scale,
            self.previous_action_length_scale > 0.0
                && self.previous_action_length_scale.is_finite(),
            "must be > 0",
        )?;
        let [low, high] = self.previous_action_length_scale_bounds;
        fields.require(
            "previous_action_length_scale_bounds",
            low,
            low > 0.0 && high <= LENGTH_SCALE_MOST && low <= high,
            "must be [low, high] with 0 < low <= high <= 1000",
        )?;
        fields.require(
            "previous_action_length_scale",
            self.previous_action_length_scale,
            (low..=high).contains(&self.previous_action_length_scale),
            "must lie in previous_action_length_scale_bounds",
        )?;
        fields.require(
            "trend_ridge",
            self.trend_ridge,
            self.trend_ridge > 0.0 && self.trend_ridge <= 1e6,
            "must be in (0, 1e6]",
        )
    }
}

impl Default for GpQConfig {
    fn default() -> Self {
        GpQConfig {
            signal_variance: 10.0,
            length_scales: [0.5, 0.2, 0.4],
            noise_variance: 0.5,
            min_length_scales: [0.2, 0.05, 0.2],
            max_length_scales: [20.0, 10.0, 8.0],
            noise_floor: 0.03,
            budget: 1000,
            evict_among_oldest: 256,
            merge_distance: 0.01,
            candidates: 65,
            first_refit_returns: 25,
            refit_every_returns: 100,
            refit_longest_every_returns: 1600,
            fit_most_samples: 500,
            fit_max_iterations: 50,
            shared_return_noise: false,
            shared_noise_variance: 0.5,
            shared_noise_fitted: true,
            bootstrap_sweeps: 5,
            forget_after_s: 0.0,
            forget_radius: 0.5,
            trend: true,
            trend_ridge: 100.0,
            trend_after_returns: 100,
            previous_action: true,
            previous_action_length_scale: 0.5,
            previous_action_length_scale_bounds: [0.05, 10.0],
            prior_mean: PriorMean::MeanReturn,
        }
    }
}

blimp_core::field_docs_from_doc_comments!(GpQConfig);
