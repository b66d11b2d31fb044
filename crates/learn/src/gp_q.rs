//! The paper's Q-function: a Gaussian process over `(d, v, a)` (Sec. IV-B).
//!
//! Returns go into a [`blimp_gp::Gp`] with the paper's sample merging
//! (distance 0.01 in raw units, Sec. VI-A) and a budget. The greedy action
//! is the GP mean's maximum over the allowed interval: a dense grid of
//! candidates (one separable grid prediction) refined by golden-section
//! search around the best one. Hyperparameters are refitted by marginal
//! likelihood at fixed numbers of returns: first early (when they change
//! most), then every `refit_every_returns` (paper: after each round of 100
//! episodes). In [`FitMode::Deterministic`] the fit runs in place, so a seed
//! reproduces a run exactly; in [`FitMode::Background`] it runs on a thread
//! from a snapshot and is adopted when done, so no decision waits for it.
//! Both go through the same snapshot -> fit -> adopt path.

use std::thread::JoinHandle;

use blimp_gp::{
    FitOptions, FitOutcome, FitReport, FitStatus, Gp, GpError, GpState, Hyperparameters,
    MeanTuning, ParamTuning, SquaredExponentialArd, StoreOptions, Tuning,
};
use serde::{Deserialize, Serialize};

use crate::mc::QFunction;
use crate::returns::Return;

/// Settings of the GP Q-function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpQConfig {
    /// Initial signal variance, in squared return units (returns over 11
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
    /// the action range. With [0.05, 0.02, 0.05] and a noise floor of 1e-3,
    /// 12 of 30 development seeds (100-129, kept apart from the reported
    /// ones) held worse than 1.5x PD^2-T_2; with these and a floor of 0.03,
    /// 7 (median 1.26x -> 1.21x). Fitting on every 3rd, 6th or 11th return
    /// instead, to decorrelate them, left too few samples: median 2.0-2.9x.
    pub min_length_scales: [f64; 3],
    /// Largest length-scales a fit may choose. For `a` at most the width of
    /// the action interval (1.6): a longer one makes Q linear in `a`, so every
    /// greedy action sits at an end of the interval.
    pub max_length_scales: [f64; 3],
    /// Noise floor for fitting, squared return units: 0.03, a standard
    /// deviation of 0.17 against returns spanning ~20 (see
    /// `min_length_scales` for the measurement behind it).
    pub noise_floor: f64,
    /// Most samples kept (least recently updated evicted): ~2000 keeps a
    /// decision near 2 ms on a small computer (BENCHMARKS.md).
    pub budget: usize,
    /// Merge distance (paper: 0.01), raw units.
    pub merge_distance: f64,
    /// Candidate actions on the grid over [-0.8, 0.8] before refinement.
    pub candidates: usize,
    /// First refit after this many returns; the interval then doubles up
    /// to `refit_every_returns`.
    pub first_refit_returns: u64,
    /// Refit interval once grown, returns (paper: 100 episodes).
    pub refit_every_returns: u64,
    /// Most L-BFGS iterations per refit.
    pub fit_max_iterations: u64,
}

impl GpQConfig {
    /// Check every field (`gp.*`).
    pub fn validate(&self) -> Result<(), blimp_core::FieldError> {
        let fields = blimp_core::Fields::section("gp");
        let count = |n: u64| n as f64;
        fields.require(
            "signal_variance",
            self.signal_variance,
            self.signal_variance > 0.0,
            "must be > 0",
        )?;
        for l in self.length_scales {
            fields.require(
                "length_scales",
                l,
                l > 0.0,
                "every length-scale must be > 0",
            )?;
        }
        fields.require(
            "noise_variance",
            self.noise_variance,
            self.noise_variance > 0.0,
            "must be > 0",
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
            self.budget >= 1,
            "must be at least 1",
        )?;
        fields.require(
            "merge_distance",
            self.merge_distance,
            self.merge_distance >= 0.0,
            "must be >= 0",
        )?;
        fields.require(
            "candidates",
            self.candidates as f64,
            self.candidates >= 3,
            "must be at least 3",
        )?;
        fields.require(
            "refit_every_returns",
            count(self.refit_every_returns),
            self.refit_every_returns >= 1,
            "must be at least 1",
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
            max_length_scales: [20.0, 10.0, 1.6],
            noise_floor: 0.03,
            budget: 2000,
            merge_distance: 0.01,
            candidates: 65,
            first_refit_returns: 25,
            refit_every_returns: 100,
            fit_max_iterations: 50,
        }
    }
}

/// Documentation of every field of [`GpQConfig`], for `blimp config`.
pub const FIELD_DOCS: &[(&str, &str)] = &[
    (
        "signal_variance",
        "initial signal variance, squared return units",
    ),
    (
        "length_scales",
        "initial length-scales of d (m), v (m/s), a",
    ),
    (
        "noise_variance",
        "initial noise variance, squared return units",
    ),
    ("noise_floor", "smallest noise variance a fit may reach"),
    (
        "min_length_scales",
        "smallest fitted length-scales of d (m), v (m/s), a",
    ),
    (
        "max_length_scales",
        "largest fitted length-scales of d (m), v (m/s), a",
    ),
    ("budget", "most samples kept in the GP"),
    (
        "merge_distance",
        "samples closer than this merge (paper: 0.01)",
    ),
    (
        "candidates",
        "grid candidates of the greedy search before refinement",
    ),
    (
        "first_refit_returns",
        "returns before the first hyperparameter fit",
    ),
    (
        "refit_every_returns",
        "returns between fits once grown (paper: 100)",
    ),
    ("fit_max_iterations", "most L-BFGS iterations per fit"),
];

/// Where hyperparameter fits run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FitMode {
    /// In place, at fixed points: reproducible.
    Deterministic,
    /// On a background thread; adopted when finished.
    Background,
}

/// A short record of one fit, for summaries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitRecord {
    /// Returns seen when the fit started.
    pub at_returns: u64,
    /// Whether new hyperparameters were adopted, and if not why.
    pub status: String,
    /// Likelihood before and after.
    pub lml_before: f64,
    /// Likelihood after.
    pub lml_after: f64,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// The GP Q-function.
#[derive(Debug)]
pub struct GpQ {
    gp: Gp<SquaredExponentialArd>,
    config: GpQConfig,
    mode: FitMode,
    returns: u64,
    next_refit: u64,
    interval: u64,
    pending: Option<(u64, JoinHandle<FitOutcome<SquaredExponentialArd>>)>,
    fits: Vec<FitRecord>,
    insert_failures: u64,
    /// The GP models `R - b(d)` with the state-only baseline
    /// `b(d) = -|d| sum_{i=0..p} gamma^i`, the return had the blimp stayed
    /// where it was. Subtracting a function of the state leaves the greedy
    /// action unchanged (it is an argmax over `a`), but removes the kink of
    /// `-|d|` at the target, which a squared-exponential kernel can only fit
    /// with a short length-scale in `d`, at the price of generalising badly.
    baseline_per_m: f64,
}

/// `sum_{i=0..p} gamma^i` for the episode length `p` of `gamma` and `theta`.
pub fn discount_sum(learn: &crate::LearnConfig) -> f64 {
    let p = crate::returns::horizon(learn.gamma, learn.theta);
    (0..=p).map(|i| learn.gamma.powi(i as i32)).sum()
}

fn record(at_returns: u64, report: &FitReport<SquaredExponentialArd>) -> FitRecord {
    FitRecord {
        at_returns,
        status: match &report.status {
            FitStatus::Improved => "improved".into(),
            FitStatus::NothingToFit => "nothing to fit".into(),
            FitStatus::KeptPrevious(why) => format!("kept previous: {why}"),
        },
        lml_before: report.lml_before,
        lml_after: report.lml_after,
        seconds: report.seconds,
    }
}

impl GpQ {
    /// An empty GP Q-function.
    pub fn new(
        config: GpQConfig,
        mode: FitMode,
        learn: &crate::LearnConfig,
    ) -> Result<GpQ, GpError> {
        let hyper = Hyperparameters {
            kernel: SquaredExponentialArd::new(
                config.signal_variance,
                config.length_scales.to_vec(),
            ),
            noise_variance: config.noise_variance,
            // Zero until the first fit sets it to the mean return: every
            // return is negative, so untried actions look good at first,
            // which is what early exploration wants.
            mean: 0.0,
        };
        let fitted = |lower, upper| ParamTuning::Fitted { lower, upper };
        let tuning = Tuning {
            kernel: vec![
                fitted(1e-2, 1e4),
                fitted(config.min_length_scales[0], config.max_length_scales[0]),
                fitted(config.min_length_scales[1], config.max_length_scales[1]),
                fitted(config.min_length_scales[2], config.max_length_scales[2]),
            ],
            noise: fitted(config.noise_floor, 1e3),
            mean: MeanTuning::TargetMean,
        };
        let store = StoreOptions {
            merge_distance: config.merge_distance,
            input_scale: Vec::new(),
            budget: Some(config.budget.max(1)),
        };
        Ok(GpQ {
            gp: Gp::new(hyper, tuning, store)?,
            next_refit: config.first_refit_returns.max(1),
            interval: config.first_refit_returns.max(1),
            config,
            mode,
            returns: 0,
            pending: None,
            fits: Vec::new(),
            insert_failures: 0,
            baseline_per_m: discount_sum(learn),
        })
    }

    /// Rebuild from a saved GP state (for `model.json`).
    pub fn from_state(
        state: GpState<SquaredExponentialArd>,
        config: GpQConfig,
        learn: &crate::LearnConfig,
    ) -> Result<GpQ, GpError> {
        let gp = Gp::from_state(state)?;
        Ok(GpQ {
            gp,
            next_refit: u64::MAX,
            interval: config.refit_every_returns,
            config,
            mode: FitMode::Deterministic,
            returns: 0,
            pending: None,
            fits: Vec::new(),
            insert_failures: 0,
            baseline_per_m: discount_sum(learn),
        })
    }

    /// Continue learning from a saved GP state that has seen `returns`
    /// returns (resuming from a checkpoint): fits go on in `mode` on the
    /// regular schedule.
    pub fn resume(
        state: GpState<SquaredExponentialArd>,
        config: GpQConfig,
        mode: FitMode,
        learn: &crate::LearnConfig,
        returns: u64,
    ) -> Result<GpQ, GpError> {
        let mut q = GpQ::from_state(state, config, learn)?;
        q.mode = mode;
        q.returns = returns;
        q.interval = q.config.refit_every_returns.max(1);
        q.next_refit = returns + q.interval;
        Ok(q)
    }

    /// Returns taken in.
    pub fn returns(&self) -> u64 {
        self.returns
    }

    /// The settings.
    pub fn config(&self) -> &GpQConfig {
        &self.config
    }

    /// The GP.
    pub fn gp(&self) -> &Gp<SquaredExponentialArd> {
        &self.gp
    }

    /// Fits so far.
    pub fn fits(&self) -> &[FitRecord] {
        &self.fits
    }

    /// Returns the GP refused (non-finite values).
    pub fn insert_failures(&self) -> u64 {
        self.insert_failures
    }

    /// Adopt a finished background fit, if any (non-blocking).
    pub fn poll(&mut self) {
        if self.pending.as_ref().is_some_and(|(_, h)| h.is_finished()) {
            self.finish_fits();
        }
    }

    /// Wait for a running background fit and adopt it (at the end of a flight).
    pub fn finish_fits(&mut self) {
        if let Some((at, handle)) = self.pending.take() {
            if let Ok(outcome) = handle.join() {
                self.adopt(at, outcome);
            }
        }
    }

    /// Record a fit and swap in its hyperparameters (every mode ends here).
    fn adopt(&mut self, at_returns: u64, outcome: FitOutcome<SquaredExponentialArd>) {
        let mut entry = record(at_returns, &outcome.report);
        if let Err(e) = self.gp.adopt(outcome) {
            entry.status = format!("{}; not adopted: {e}", entry.status);
        }
        self.fits.push(entry);
    }

    fn options(&self) -> FitOptions {
        FitOptions {
            max_iterations: self.config.fit_max_iterations,
            ..FitOptions::default()
        }
    }

    fn maybe_refit(&mut self) {
        if self.returns < self.next_refit {
            return;
        }
        self.interval = (self.interval * 2).min(self.config.refit_every_returns.max(1));
        self.next_refit = self.returns + self.interval;
        match self.mode {
            FitMode::Deterministic => {
                let outcome = self.gp.snapshot().fit(&self.options());
                self.adopt(self.returns, outcome);
            }
            FitMode::Background => {
                if self.pending.is_none() {
                    let snapshot = self.gp.snapshot();
                    let options = self.options();
                    let handle = std::thread::spawn(move || snapshot.fit(&options));
                    self.pending = Some((self.returns, handle));
                }
            }
        }
    }

    /// The Q-value at one state-action pair: GP mean plus baseline (`None` on bad input).
    pub fn value(&self, d: f64, v: f64, a: f64) -> Option<f64> {
        self.gp
            .predict_mean(&[d, v, a])
            .ok()
            .map(|m| m + self.baseline(d))
    }

    fn baseline(&self, d: f64) -> f64 {
        -d.abs() * self.baseline_per_m
    }
}

impl QFunction for GpQ {
    fn update(&mut self, ret: &Return) {
        self.poll();
        match self.gp.insert(
            &[ret.state[0], ret.state[1], ret.action],
            ret.value - self.baseline(ret.state[0]),
        ) {
            Ok(_) => self.returns += 1,
            Err(_) => self.insert_failures += 1,
        }
        self.maybe_refit();
        // The update runs after the action has been chosen; refreshing the
        // weights here (one triangular solve, ~0.7 ms at 2000 samples) keeps
        // that solve out of the next decision.
        self.gp.alpha();
    }

    fn greedy(&self, d: f64, v: f64, allowed: (f64, f64)) -> f64 {
        let (lo, hi) = allowed;
        if self.gp.is_empty() {
            return 0.0f64.clamp(lo, hi);
        }
        let count = self.config.candidates.max(3);
        let step = (blimp_core::COMMAND_MAX - blimp_core::COMMAND_MIN) / (count - 1) as f64;
        let mut means = vec![0.0; count];
        if self
            .gp
            .predict_mean_on_grid(&[d, v, 0.0], 2, blimp_core::COMMAND_MIN, step, &mut means)
            .is_err()
        {
            return 0.0f64.clamp(lo, hi);
        }
        let q = |a: f64| {
            self.gp
                .predict_mean(&[d, v, a])
                .unwrap_or(f64::NEG_INFINITY)
        };
        // Best allowed grid point; the interval's ends are candidates too.
        let mut best = (q(lo), lo);
        let high = q(hi);
        if high > best.0 {
            best = (high, hi);
        }
        for (k, m) in means.iter().enumerate() {
            let a = blimp_core::COMMAND_MIN + k as f64 * step;
            if a >= lo && a <= hi && *m > best.0 {
                best = (*m, a);
            }
        }
        // Golden-section search on the bracket around it.
        let (mut x0, mut x3) = ((best.1 - step).max(lo), (best.1 + step).min(hi));
        let ratio = (5f64.sqrt() - 1.0) / 2.0;
        let (mut x1, mut x2) = (x3 - ratio * (x3 - x0), x0 + ratio * (x3 - x0));
        let (mut f1, mut f2) = (q(x1), q(x2));
        for _ in 0..12 {
            if f1 > f2 {
                x3 = x2;
                x2 = x1;
                f2 = f1;
                x1 = x3 - ratio * (x3 - x0);
                f1 = q(x1);
            } else {
                x0 = x1;
                x1 = x2;
                f1 = f2;
                x2 = x0 + ratio * (x3 - x0);
                f2 = q(x2);
            }
        }
        let (refined, value) = if f1 > f2 { (x1, f1) } else { (x2, f2) };
        if value > best.0 {
            refined
        } else {
            best.1
        }
    }

    fn samples(&self) -> usize {
        self.gp.len()
    }

    fn settle(&mut self) {
        self.finish_fits();
    }

    fn fitted_numbers(&self) -> Vec<(&'static str, f64)> {
        let h = self.gp.hyperparameters();
        let ls = &h.kernel.length_scales;
        let at = |i: usize| ls.get(i).copied().unwrap_or(f64::NAN);
        vec![
            ("l_d", at(0)),
            ("l_v", at(1)),
            ("l_a", at(2)),
            ("sf2", h.kernel.signal_variance),
            ("sn2", h.noise_variance),
        ]
    }
}

/// Format version of [`ModelFile`].
pub const MODEL_VERSION: u32 = 1;

/// A learned policy on disk (`model.json`): the GP's samples and
/// hyperparameters and the settings needed to act like the learner did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// Always "blimp-rl GP Q-function", to recognise the file.
    pub format: String,
    /// [`MODEL_VERSION`] when written.
    pub version: u32,
    /// Learning constants (the safety rule, the control period).
    pub learn: crate::LearnConfig,
    /// Q-function settings.
    pub gp_q: GpQConfig,
    /// The GP.
    pub gp: GpState<SquaredExponentialArd>,
}

const MODEL_FORMAT: &str = "blimp-rl GP Q-function";

/// Why a model file could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// Reading or writing failed.
    #[error("cannot read or write model file {path}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not JSON of a model file (or the model cannot be encoded).
    #[error("model file {path} is not a blimp-rl model file")]
    Json {
        /// The file.
        path: String,
        /// What the parser said.
        source: serde_json::Error,
    },
    /// The file is a model file of another format or version.
    #[error("model file {path} is `{format}` version {version}; this build reads `{MODEL_FORMAT}` version {MODEL_VERSION}")]
    Version {
        /// The file.
        path: String,
        /// Its format name.
        format: String,
        /// Its version.
        version: u32,
    },
    /// The learning settings in it cannot work.
    #[error("model file {path}: invalid learning settings")]
    Settings {
        /// The file.
        path: String,
        /// What is wrong.
        source: crate::LearnConfigError,
    },
    /// The GP in it is invalid.
    #[error("model file {path}: the GP cannot be rebuilt")]
    Gp {
        /// The file.
        path: String,
        /// What is wrong.
        source: GpError,
    },
}

impl ModelFile {
    /// The file of a learned Q-function.
    pub fn of(q: &GpQ, learn: &crate::LearnConfig) -> ModelFile {
        ModelFile {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            learn: learn.clone(),
            gp_q: q.config.clone(),
            gp: q.gp.state(),
        }
    }

    /// Write atomically (temporary file, then rename).
    pub fn save(&self, path: &std::path::Path) -> Result<(), ModelError> {
        let io = |source| ModelError::Io {
            path: path.display().to_string(),
            source,
        };
        let text = serde_json::to_string(self).map_err(|source| ModelError::Json {
            path: path.display().to_string(),
            source,
        })?;
        crate::files::write_atomically(path, text.as_bytes()).map_err(io)
    }

    /// Read and check a model file, and rebuild its Q-function.
    pub fn load(path: &std::path::Path) -> Result<(ModelFile, GpQ), ModelError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
            path: shown.clone(),
            source,
        })?;
        let file: ModelFile =
            serde_json::from_slice(&bytes).map_err(|source| ModelError::Json {
                path: shown.clone(),
                source,
            })?;
        if file.format != MODEL_FORMAT || file.version != MODEL_VERSION {
            return Err(ModelError::Version {
                path: shown,
                format: file.format,
                version: file.version,
            });
        }
        file.learn
            .validate()
            .map_err(|source| ModelError::Settings {
                path: shown.clone(),
                source,
            })?;
        let q =
            GpQ::from_state(file.gp.clone(), file.gp_q.clone(), &file.learn).map_err(|source| {
                ModelError::Gp {
                    path: shown,
                    source,
                }
            })?;
        Ok((file, q))
    }
}
