//! The paper's Q-function: a Gaussian process over `(d, v, a)` (Sec. IV-B),
//! or by default over `(d, v, a_prev, a)` with the learner's previous
//! command (`[gp] previous_action`: the rotors lag the command, so the
//! thrust of a step depends on the command before it).
//!
//! Returns go into a [`blimp_gp::Gp`] with the paper's sample merging
//! (distance 0.01 in raw units, Sec. VI-A) and a budget. The greedy action
//! is the maximum of the GP mean (and trend) over the allowed interval: a grid of
//! candidates (one separable grid prediction) refined at the vertex of the
//! parabola through the best one and its neighbours. Hyperparameters are refitted by marginal
//! likelihood at fixed numbers of returns: first early (when they change
//! most), then every `refit_every_returns` (paper: after each round of 100
//! episodes), the interval growing to `refit_longest_every_returns` while
//! refits leave them where they were; at a large store the likelihood is
//! that of evenly spaced samples (`fit_most_samples`). In [`FitMode::Deterministic`] the fit runs in place, so a seed
//! reproduces a run exactly; in [`FitMode::Background`] it runs on a thread
//! from a snapshot and is adopted when done, so no decision waits for it.
//! Both go through the same snapshot -> fit -> adopt path. With bootstrapped
//! returns (`[learn] bootstrap_s > 0`, see [`bootstrap`]) every refit first
//! re-estimates the stored targets from the current Q-function, on the same
//! path. With a trend (`[gp] trend`, see [`trend`]) the GP models the returns
//! less a least-squares trend in `(d, v, a)`, refitted before every
//! hyperparameter fit.

use std::thread::JoinHandle;

use blimp_gp::{
    FitOptions, FitOutcome, FitReport, FitStatus, Gp, GpError, GpState, Hyperparameters, Insertion,
    MeanTuning, ParamTuning, SharedNoise, Snapshot, SquaredExponentialArd, StoreOptions, Tuning,
};
use serde::{Deserialize, Serialize};

use crate::mc::{LearnerState, QFunction};
use crate::returns::Return;

/// GP inputs with the previous command: `(d, v, a_prev, a)`.
const INPUTS_WITH_PREVIOUS: usize = 4;

mod bootstrap;
mod config;
mod forgetting;
mod greedy;
mod model_file;
mod trend;

pub use config::{GpQConfig, PriorMean};
pub use model_file::{ModelError, ModelFile, MODEL_VERSION, MODEL_VERSION_UNCHECKED};
pub use trend::{Trend, TREND_FEATURES};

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
    pending: Option<(u64, JoinHandle<Refit>)>,
    fits: Vec<FitRecord>,
    insert_failures: u64,
    /// The GP models `R - b(d)` with the state-only baseline
    /// `b(d) = -|d| sum_{i=0..p} gamma^i`, the return had the blimp stayed
    /// where it was. Subtracting a function of the state leaves the greedy
    /// action unchanged (it is an argmax over `a`), but removes the kink of
    /// `-|d|` at the target, which a squared-exponential kernel can only fit
    /// with a short length-scale in `d`, at the price of generalising badly.
    baseline_per_m: f64,
    /// The tails of bootstrapped returns; `None` for Monte Carlo returns.
    bootstrap: Option<bootstrap::Targets>,
    /// Old samples superseded by new ones; `None` keeps every sample until
    /// the budget evicts it.
    forgetting: Option<forgetting::Forgetting>,
    /// Samples removed as superseded.
    forgotten: u64,
    /// The trend under the GP: every stored target is a return less
    /// `baseline(d) + trend(x)`. `None` = no trend (the paper).
    trend: Option<Trend>,
    /// Steps of the returns for the noise they share: one per control
    /// period, with a gap of more than a window where returns stop following
    /// each other (a new flight).
    return_clock: ReturnClock,
}

/// A copy of everything learned and of the refit schedule, for freezing
/// one at a moment of a flight; a background fit still running is not
/// copied (the copy fits on its own schedule from then on, as if that fit
/// had kept the previous hyperparameters). In [`FitMode::Deterministic`]
/// none is ever running, and the copy is exact.
impl Clone for GpQ {
    fn clone(&self) -> GpQ {
        GpQ {
            gp: self.gp.clone(),
            config: self.config.clone(),
            mode: self.mode,
            returns: self.returns,
            next_refit: self.next_refit,
            interval: self.interval,
            pending: None,
            fits: self.fits.clone(),
            insert_failures: self.insert_failures,
            baseline_per_m: self.baseline_per_m,
            bootstrap: self.bootstrap.clone(),
            forgetting: self.forgetting.clone(),
            forgotten: self.forgotten,
            trend: self.trend,
            return_clock: self.return_clock,
        }
    }
}

/// Numbers the returns by control step, for the noise overlapping returns
/// share ([`SharedNoise`]).
#[derive(Debug, Clone, Copy)]
struct ReturnClock {
    period_s: f64,
    window: i64,
    step: i64,
    last_t_s: Option<f64>,
}

impl ReturnClock {
    fn new(learn: &crate::LearnConfig, after_step: i64) -> ReturnClock {
        ReturnClock {
            period_s: learn.control_period_s,
            window: i64::from(return_window(learn)),
            step: after_step,
            last_t_s: None,
        }
    }

    /// The step of a return from a state visited at `t_s`: the next one if
    /// it follows the last return by one period, else past the window.
    fn step_at(&mut self, t_s: f64) -> i64 {
        let follows = self
            .last_t_s
            .is_some_and(|last| (t_s - last - self.period_s).abs() < 0.5 * self.period_s);
        // Saturating: a model file may hold any step.
        self.step = self
            .step
            .saturating_add(if follows { 1 } else { self.window + 1 });
        self.last_t_s = Some(t_s);
        self.step
    }
}

/// What a refit produced: re-estimated targets by sample id (bootstrapped
/// returns only) and the hyperparameter fit on them.
#[derive(Debug)]
struct Refit {
    targets: Vec<(u64, f64)>,
    outcome: FitOutcome<SquaredExponentialArd>,
}

/// Rewards in one return (the window the shared noise spans).
fn return_window(learn: &crate::LearnConfig) -> u32 {
    (crate::returns::horizon(learn.gamma, learn.theta) + 1).min(10_000) as u32
}

/// The smallest shared noise variance a fit may choose: the white noise's
/// floor keeps the covariance well conditioned, so this one may go to
/// practically nothing where the returns do not share errors.
const SHARED_NOISE_FLOOR: f64 = 1e-4;

/// `sum_{i=0..p} gamma^i` for the episode length `p` of `gamma` and `theta`.
pub fn discount_sum(learn: &crate::LearnConfig) -> f64 {
    let p = crate::returns::horizon(learn.gamma, learn.theta);
    (0..=p).map(|i| learn.gamma.powi(i as i32)).sum()
}

fn forgetting_of(config: &GpQConfig) -> Option<forgetting::Forgetting> {
    (config.forget_after_s > 0.0)
        .then(|| forgetting::Forgetting::new(config.forget_after_s, config.forget_radius))
}

/// A zero trend to start from, if the settings ask for one.
fn trend_of(config: &GpQConfig) -> Option<Trend> {
    config.trend.then(Trend::zero)
}

fn bootstrap_targets(config: &GpQConfig, learn: &crate::LearnConfig) -> Option<bootstrap::Targets> {
    learn
        .bootstraps()
        .then(|| bootstrap::Targets::new(learn.safety(), config.candidates, discount_sum(learn)))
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

/// The hyperparameters a new model starts from, and how each is fitted.
fn initial_hyperparameters(
    config: &GpQConfig,
    learn: &crate::LearnConfig,
) -> (Hyperparameters<SquaredExponentialArd>, Tuning) {
    // Inputs (d, v, a), or (d, v, a_prev, a): the action is last, the
    // axis of the greedy search's candidate grid.
    let [ld, lv, la] = config.length_scales;
    let [lo, hi] = [config.min_length_scales, config.max_length_scales];
    let fitted = |lower, upper| ParamTuning::Fitted { lower, upper };
    let (length_scales, length_scale_bounds) = if config.previous_action {
        let [pl, ph] = config.previous_action_length_scale_bounds;
        (
            vec![ld, lv, config.previous_action_length_scale, la],
            vec![(lo[0], hi[0]), (lo[1], hi[1]), (pl, ph), (lo[2], hi[2])],
        )
    } else {
        (
            vec![ld, lv, la],
            vec![(lo[0], hi[0]), (lo[1], hi[1]), (lo[2], hi[2])],
        )
    };
    let hyper = Hyperparameters {
        kernel: SquaredExponentialArd::new(config.signal_variance, length_scales),
        noise_variance: config.noise_variance,
        // Zero until the first fit sets it to the mean return: every
        // return is negative, so untried actions look good at first,
        // which is what early exploration wants.
        mean: 0.0,
        shared_noise: config.shared_return_noise.then(|| SharedNoise {
            variance: config.shared_noise_variance,
            discount: learn.gamma,
            window: return_window(learn),
        }),
    };
    let tuning = Tuning {
        kernel: std::iter::once(fitted(1e-2, 1e4))
            .chain(length_scale_bounds.into_iter().map(|(l, h)| fitted(l, h)))
            .collect(),
        noise: fitted(config.noise_floor, 1e3),
        shared_noise: if config.shared_noise_fitted {
            fitted(SHARED_NOISE_FLOOR, 1e3)
        } else {
            ParamTuning::Fixed
        },
        mean: match config.prior_mean {
            PriorMean::Zero => MeanTuning::Fixed,
            PriorMean::MeanReturn => MeanTuning::TargetMean,
        },
    };
    (hyper, tuning)
}

impl GpQ {
    /// An empty GP Q-function.
    pub fn new(
        config: GpQConfig,
        mode: FitMode,
        learn: &crate::LearnConfig,
    ) -> Result<GpQ, GpError> {
        let (hyper, tuning) = initial_hyperparameters(&config, learn);
        let store = StoreOptions {
            merge_distance: config.merge_distance,
            input_scale: Vec::new(),
            budget: Some(config.budget.max(1)),
            evict_among: config.evict_among_oldest.max(1),
        };
        Ok(GpQ {
            gp: Gp::new(hyper, tuning, store)?,
            next_refit: config.first_refit_returns.max(1),
            interval: config.first_refit_returns.max(1),
            bootstrap: bootstrap_targets(&config, learn),
            forgetting: forgetting_of(&config),
            forgotten: 0,
            trend: trend_of(&config),
            config,
            mode,
            returns: 0,
            pending: None,
            fits: Vec::new(),
            insert_failures: 0,
            baseline_per_m: discount_sum(learn),
            return_clock: ReturnClock::new(learn, 0),
        })
    }

    /// Rebuild from a saved GP state (for `model.json`).
    pub fn from_state(
        state: GpState<SquaredExponentialArd>,
        config: GpQConfig,
        learn: &crate::LearnConfig,
    ) -> Result<GpQ, GpError> {
        let after_step = state.times.iter().copied().max().unwrap_or(0).max(0);
        let gp = Gp::from_state(state)?;
        // The saved GP's inputs decide (a file from before the previous
        // command was an input has three).
        let config = GpQConfig {
            previous_action: gp.dim() == INPUTS_WITH_PREVIOUS,
            shared_return_noise: gp.hyperparameters().shared_noise.is_some(),
            ..config
        };
        Ok(GpQ {
            gp,
            next_refit: u64::MAX,
            interval: config.refit_every_returns,
            bootstrap: bootstrap_targets(&config, learn),
            forgetting: forgetting_of(&config),
            forgotten: 0,
            trend: trend_of(&config),
            mode: FitMode::Deterministic,
            returns: 0,
            pending: None,
            fits: Vec::new(),
            insert_failures: 0,
            baseline_per_m: discount_sum(learn),
            return_clock: ReturnClock::new(learn, after_step),
            config,
        })
    }

    /// The same Q-function over a GP whose targets are residuals of `trend`
    /// (a model file's); with `None`, a zero trend if the settings ask for
    /// one (a file written before trends).
    pub fn with_trend(mut self, trend: Option<Trend>) -> GpQ {
        self.trend = trend.or(trend_of(&self.config));
        self
    }

    /// The trend under the GP, if any.
    pub fn trend(&self) -> Option<&Trend> {
        self.trend.as_ref()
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

    /// Record a refit and swap in its targets and hyperparameters (every
    /// mode ends here). The targets go in first, so that adopting the fit
    /// (made on them) replays only what changed since its snapshot.
    fn adopt(&mut self, at_returns: u64, refit: Refit) {
        self.schedule_after(at_returns, &refit.outcome.report);
        let mut entry = record(at_returns, &refit.outcome.report);
        if let Err(e) = bootstrap::apply(&mut self.gp, &refit.targets) {
            entry.status = format!("{}; targets not re-estimated: {e}", entry.status);
        }
        if let Err(e) = self.gp.adopt(refit.outcome) {
            entry.status = format!("{}; not adopted: {e}", entry.status);
        }
        self.fits.push(entry);
    }

    /// The next refit after the one started at `at_returns`: while the
    /// interval is still growing to `refit_every_returns` it doubles
    /// whatever the fit did; from there it doubles up to
    /// `refit_longest_every_returns` while fits find nothing the samples
    /// ask for, and falls back to `refit_every_returns` when one does.
    fn schedule_after(&mut self, at_returns: u64, report: &FitReport<SquaredExponentialArd>) {
        let regular = self.config.refit_every_returns.max(1);
        let longest = self.config.refit_longest_every_returns.max(regular);
        self.interval = if self.interval < regular {
            (self.interval * 2).min(regular)
        } else if refit_found_something(report) {
            regular
        } else {
            (self.interval * 2).min(longest)
        };
        self.next_refit = at_returns + self.interval;
    }

    fn options(&self) -> FitOptions {
        FitOptions {
            max_iterations: self.config.fit_max_iterations,
            most_samples: (self.config.fit_most_samples > 0)
                .then_some(self.config.fit_most_samples),
            ..FitOptions::default()
        }
    }

    fn maybe_refit(&mut self) {
        if self.returns < self.next_refit {
            return;
        }
        // Until the fit is adopted (which reschedules), the regular interval.
        self.next_refit = self.returns + self.interval.min(self.config.refit_every_returns.max(1));
        // A running fit was made on the present targets, so they change only
        // between fits.
        if self.pending.is_none() {
            self.refit_trend();
        }
        let job = self.refit_job();
        match self.mode {
            FitMode::Deterministic => {
                let refit = job.run();
                self.adopt(self.returns, refit);
            }
            FitMode::Background => {
                if self.pending.is_none() {
                    let handle = std::thread::spawn(move || job.run());
                    self.pending = Some((self.returns, handle));
                }
            }
        }
    }

    /// What the next refit works on: the samples alone (a snapshot, no
    /// factor) for Monte Carlo returns; the whole model with its factor,
    /// which the sweeps predict from, for bootstrapped ones.
    fn refit_job(&self) -> RefitJob {
        let options = self.options();
        match &self.bootstrap {
            None => RefitJob::Fit(self.gp.snapshot(), options),
            Some(targets) => RefitJob::SweepThenFit {
                gp: self.gp.clone(),
                trend: self.trend,
                targets: targets.clone(),
                sweeps: self.config.bootstrap_sweeps,
                options,
            },
        }
    }

    /// Refit the trend on the returns the targets stand for (target plus the
    /// present trend) and make the targets residuals of the new one: one
    /// O(N) pass and one O(N^2) refresh of the weights. Kept as it was if
    /// the fit fails.
    fn refit_trend(&mut self) {
        if !self.config.trend || self.returns < self.config.trend_after_returns {
            return;
        }
        let Some(old) = self.trend else { return };
        let dim = self.gp.dim();
        let inputs = self.gp.inputs();
        let returns: Vec<f64> = inputs
            .chunks_exact(dim)
            .zip(self.gp.targets())
            .map(|(x, y)| y + old.value(x))
            .collect();
        let Some(new) = Trend::fit(inputs, dim, &returns, self.config.trend_ridge) else {
            return;
        };
        let residuals: Vec<f64> = inputs
            .chunks_exact(dim)
            .zip(&returns)
            .map(|(x, y)| y - new.value(x))
            .collect();
        if self.gp.set_targets(&residuals).is_ok() {
            self.trend = Some(new);
        }
    }

    /// Samples removed because newer returns near them superseded them.
    pub fn forgotten(&self) -> u64 {
        self.forgotten
    }

    /// Remove the samples a return at `x` arriving at `t_s` supersedes.
    fn forget_superseded(&mut self, x: &[f64], t_s: f64) {
        let Some(forgetting) = self.forgetting.as_mut() else {
            return;
        };
        let mut stale = forgetting.superseded(&self.gp, x, t_s);
        // Highest index first, so the others keep their positions.
        stale.sort_unstable_by(|a, b| b.cmp(a));
        for index in stale {
            let Some(&id) = self.gp.ids().get(index) else {
                continue;
            };
            if self.gp.remove(index).is_ok() {
                forgetting.forget(id);
                if let Some(targets) = self.bootstrap.as_mut() {
                    targets.forget(id);
                }
                self.forgotten += 1;
            }
        }
    }

    /// Samples whose targets are bootstrapped (0 with Monte Carlo returns).
    pub fn bootstrapped_samples(&self) -> usize {
        self.bootstrap.as_ref().map_or(0, bootstrap::Targets::len)
    }

    /// The Q-value of action `a` in state `(d, v)` with `previous` the
    /// command in force: GP mean plus baseline plus trend (`None` on bad
    /// input). `previous` counts only if the GP takes it as an input.
    pub fn value(&self, d: f64, v: f64, previous: f64, a: f64) -> Option<f64> {
        self.q_surface(previous)
            .mean(d, v, a)
            .map(|m| m + self.baseline(d))
    }

    /// Whether the previous command is one of the GP's inputs.
    pub fn sees_previous_action(&self) -> bool {
        self.gp.dim() == INPUTS_WITH_PREVIOUS
    }

    /// What the action search maximises: the GP and the trend, at the
    /// command in force `previous`.
    fn q_surface(&self, previous: f64) -> greedy::Surface<'_> {
        greedy::Surface {
            gp: &self.gp,
            trend: self.trend.as_ref(),
            previous: self.sees_previous_action().then_some(previous),
        }
    }

    fn baseline(&self, d: f64) -> f64 {
        -d.abs() * self.baseline_per_m
    }
}

/// A refit that raises the log marginal likelihood of its samples by less
/// than this found nothing the data ask for: 3 nats, about the 5% level of
/// a likelihood-ratio test of the six hyperparameters (chi-square with 6
/// degrees of freedom at 95% is 12.6, half of it 6.3) taken at half, so
/// that a drift accumulating over rounds is still caught. On a full store
/// a refit after 100 returns gains 0.2-2.5 nats (BENCHMARKS.md, "Learning
/// for hours").
const SETTLED_GAIN_NATS: f64 = 3.0;

/// Whether a refit found hyperparameters the samples ask for: a gain of at
/// least [`SETTLED_GAIN_NATS`] (a refit that kept the previous ones found
/// none).
fn refit_found_something(report: &FitReport<SquaredExponentialArd>) -> bool {
    matches!(report.status, FitStatus::Improved)
        && report.lml_after - report.lml_before >= SETTLED_GAIN_NATS
}

/// A refit's work, owned, so that it runs in place or on a thread alike.
enum RefitJob {
    /// Fit the hyperparameters on the samples as they are.
    Fit(Snapshot<SquaredExponentialArd>, FitOptions),
    /// Re-estimate the bootstrapped targets, then fit on them.
    SweepThenFit {
        gp: Gp<SquaredExponentialArd>,
        trend: Option<Trend>,
        targets: bootstrap::Targets,
        sweeps: usize,
        options: FitOptions,
    },
}

impl RefitJob {
    fn run(self) -> Refit {
        match self {
            RefitJob::Fit(snapshot, options) => Refit {
                targets: Vec::new(),
                outcome: snapshot.fit(&options),
            },
            RefitJob::SweepThenFit {
                mut gp,
                trend,
                targets,
                sweeps,
                options,
            } => {
                let swept = match targets.sweep(&mut gp, trend.as_ref(), sweeps) {
                    Ok(()) => gp
                        .ids()
                        .iter()
                        .copied()
                        .zip(gp.targets().iter().copied())
                        .collect(),
                    Err(_) => Vec::new(),
                };
                Refit {
                    targets: swept,
                    outcome: gp.snapshot().fit(&options),
                }
            }
        }
    }
}

impl QFunction for GpQ {
    fn update(&mut self, ret: &Return) {
        self.poll();
        let d = ret.state[0];
        // The same input layout the greedy search reads, on the stack.
        let x = self
            .q_surface(ret.previous_action)
            .input(d, ret.state[1], ret.action);
        let x = x.as_slice();
        let tail = ret.bootstrap.filter(|_| self.bootstrap.is_some());
        let target = match (&self.bootstrap, &tail) {
            (Some(targets), Some(tail)) => targets.target(&self.gp, self.trend.as_ref(), x, tail),
            _ => ret.value - self.baseline(d) - trend::value_of(self.trend.as_ref(), x),
        };
        self.forget_superseded(x, ret.t_s);
        let step = self.return_clock.step_at(ret.t_s);
        let time = if self.gp.hyperparameters().shared_noise.is_some() {
            step
        } else {
            -1
        };
        match self.gp.insert_at(x, target, time) {
            Ok(insertion) => {
                self.returns += 1;
                let index = match insertion {
                    Insertion::Added { index } | Insertion::Merged { index, .. } => index,
                    Insertion::AddedEvicting { index, evicted_id } => {
                        if let Some(targets) = self.bootstrap.as_mut() {
                            targets.forget(evicted_id);
                        }
                        if let Some(forgetting) = self.forgetting.as_mut() {
                            forgetting.forget(evicted_id);
                        }
                        index
                    }
                };
                let id = self.gp.ids().get(index).copied();
                if let (Some(targets), Some(tail), Some(id)) = (self.bootstrap.as_mut(), tail, id) {
                    targets.record(id, tail);
                }
                if let (Some(forgetting), Some(id)) = (self.forgetting.as_mut(), id) {
                    forgetting.touched(id, ret.t_s);
                }
            }
            Err(_) => self.insert_failures += 1,
        }
        self.maybe_refit();
        // The update runs after the action has been chosen; refreshing the
        // weights here (one triangular solve, ~0.7 ms at 2000 samples) keeps
        // that solve out of the next decision.
        self.gp.alpha();
    }

    fn greedy(&self, s: &LearnerState, allowed: (f64, f64)) -> f64 {
        greedy::argmax(
            &self.q_surface(s.previous_action),
            s.d_m,
            s.v_mps,
            allowed,
            self.config.candidates,
        )
    }

    fn optimistic(&self, s: &LearnerState, allowed: (f64, f64), bonus: f64) -> f64 {
        greedy::optimistic(
            &self.q_surface(s.previous_action),
            s.d_m,
            s.v_mps,
            allowed,
            self.config.candidates,
            bonus,
        )
    }

    fn sees_previous_action(&self) -> bool {
        GpQ::sees_previous_action(self)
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
        // The action is the last input.
        let mut numbers = vec![("l_d", at(0)), ("l_v", at(1))];
        if self.sees_previous_action() {
            numbers.push(("l_a_prev", at(2)));
        }
        numbers.extend([
            ("l_a", at(ls.len().saturating_sub(1))),
            ("sf2", h.kernel.signal_variance),
            ("sn2", h.noise_variance),
        ]);
        numbers
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_return_clock_counts_periods_and_jumps_past_the_window_between_flights() {
        // Decisions every second, so the times below are step numbers.
        let learn = crate::LearnConfig {
            control_period_s: 1.0,
            ..crate::LearnConfig::default()
        };
        let window = i64::from(return_window(&learn));
        let mut clock = ReturnClock::new(&learn, 0);
        let steps: Vec<i64> = [0.0, 1.0, 2.0, 2.98, 40.0, 41.0]
            .into_iter()
            .map(|t_s| clock.step_at(t_s))
            .collect();
        let w = window + 1;
        assert_eq!(steps, vec![w, w + 1, w + 2, w + 3, 2 * w + 3, 2 * w + 4]);
        // A model file may hold any step: counting on from the largest saturates.
        let mut late = ReturnClock::new(&learn, i64::MAX - 1);
        assert_eq!(late.step_at(0.0), i64::MAX);
        assert_eq!(late.step_at(1.0), i64::MAX);
    }
}
