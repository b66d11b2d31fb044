//! The DP "base-line policy" (paper, Sec. VI): optimal for the simulator's
//! noise-free dynamics, by value iteration.
//!
//! * **State**: `(d, v, a_prev)`. `d = h - h*` and `v` as the learner sees
//!   them, plus the previous command: the motors lag (0.3 s), so the thrust
//!   during a step depends on where the rotors were when it began. The rotor
//!   speed at the start of a step is taken as the steady speed of `a_prev`
//!   (after a full 1 s step the rotor is within 4% of it).
//! * **Transition**: the simulator's plant (`blimp_sim::plant`) for one
//!   control period with the command held, no gusts, trim lift, floor and
//!   ceiling included; RK4 at `substep_s`.
//! * **Reward** `-|d|` (eq. 8), discount `gamma` shared with the learners.
//! * **Safety rule** as for the learners: `d * a < 0` when `|d| > 1.5 m`.
//! * **Grid**: `d` from the floor to the highest sensor height in steps of
//!   `d_step_m`, `v` over `[v_min, v_max]` in steps of `v_step_mps`, and
//!   `action_count` actions evenly over `[-0.8, 0.8]`. Values between nodes are
//!   bilinear in `(d, v)`; successors outside the `v` range are clamped onto it.
//! * **Convergence**: sweeps until no value changes by more than `tolerance`.
//!
//! Queries use one step of lookahead from the exact state (simulate each
//! action for one period, interpolate the value of where it lands), so the
//! policy is defined everywhere, not just at nodes. A policy of `(d, v)` alone
//! (for comparisons with learners, which do not see the previous command) is
//! the action the DP keeps choosing: the fixed point of `a = pi(d, v, a)`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use blimp_core::{Controller, ControllerError, FieldError, Fields, StateEstimate};

use blimp_core::{COMMAND_MAX, COMMAND_MIN};
use blimp_sim::plant::{ExternalForces, Plant, PlantState};
use blimp_sim::SimConfig;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use blimp_learn::in_force::CommandInForce;
use blimp_learn::returns::reward;
use blimp_learn::safety::is_allowed;
use blimp_learn::LearnConfig;
use documented::DocumentedFields;

/// Grid and convergence settings of the value iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct DpConfig {
    /// Spacing of the `d` grid, metres. 0.1 m: refining to 0.05 m changes the
    /// policy by less than 0.05 on average (see the `dp` tests).
    pub d_step_m: f64,
    /// Lowest velocity on the grid, m/s (the blimp sinks at most ~0.35 m/s).
    pub v_min_mps: f64,
    /// Highest velocity on the grid, m/s (it climbs at most ~0.36 m/s).
    pub v_max_mps: f64,
    /// Spacing of the `v` grid, m/s.
    pub v_step_mps: f64,
    /// Actions evenly over `[-0.8, 0.8]`; 33 gives steps of 0.05.
    pub action_count: usize,
    /// Integration step of the transitions, seconds (RK4; the motor lag
    /// of 0.3 s is 6 steps long).
    pub substep_s: f64,
    /// Stop when no value changes by more than this in a sweep.
    pub tolerance: f64,
    /// Most sweeps.
    pub max_sweeps: usize,
}

impl Default for DpConfig {
    fn default() -> Self {
        DpConfig {
            d_step_m: 0.1,
            v_min_mps: -0.5,
            v_max_mps: 0.5,
            v_step_mps: 0.025,
            action_count: 33,
            substep_s: 0.05,
            tolerance: 1e-6,
            max_sweeps: 5000,
        }
    }
}

/// Why a DP policy could not be made or loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DpError {
    /// A setting is out of range.
    #[error(transparent)]
    Invalid(#[from] FieldError),
    /// The value iteration did not converge.
    #[error("value iteration did not converge in {sweeps} sweeps (last change {change:e})")]
    NotConverged {
        /// Sweeps run.
        sweeps: usize,
        /// Largest change in the last sweep.
        change: f64,
    },
    /// The cache file could not be written.
    #[error("cannot write the DP cache {path}")]
    CacheWrite {
        /// The file (or its folder).
        path: PathBuf,
        /// What the file system said.
        #[source]
        source: std::io::Error,
    },
    /// The key or the policy could not be put into JSON.
    #[error("cannot encode the DP cache entry {path}")]
    CacheEncode {
        /// The file.
        path: PathBuf,
        /// What the encoder said.
        #[source]
        source: serde_json::Error,
    },
}

/// The most transitions the value iteration precomputes (states x actions
/// x previous actions), 2 x 10^7: 320 MB of successors, about 12 times the
/// default grid's 1.6 x 10^6 (a 5 m hall at 0.1 m x 0.025 m/s x 33 actions).
pub const MAX_TRANSITIONS: f64 = 2e7;
/// The most sweeps allowed (the default converges in a few hundred).
pub const MAX_SWEEPS: usize = 100_000;
/// The most transition evaluations a solve may take (transitions x
/// sweeps), 10^11: minutes on two cores, 12 times the default's bound of
/// 1.6 x 10^6 x 5000.
pub const MAX_SWEEP_WORK: f64 = 1e11;
/// The shortest transition substep, seconds: 10,000 RK4 steps per 1 s
/// control period; shorter only makes the solve slower.
pub const MIN_SUBSTEP_S: f64 = 1e-4;

/// Transitions a grid over a hall up to `max_height_m` with the target at
/// `target_m` precomputes (what [`MAX_TRANSITIONS`] bounds).
pub fn transitions(dp: &DpConfig, max_height_m: f64, target_m: f64) -> f64 {
    let count = |lo: f64, hi: f64, step: f64| ((hi - lo) / step).ceil().max(0.0) + 1.0;
    let nd = count(-target_m, max_height_m - target_m, dp.d_step_m);
    let nv = count(dp.v_min_mps, dp.v_max_mps, dp.v_step_mps);
    let na = dp.action_count as f64;
    nd * nv * na * na
}

impl DpConfig {
    /// Check the grid against the hall it spans: its transitions at most
    /// [`MAX_TRANSITIONS`] (the memory and time of the solve).
    pub fn validate_for(&self, max_height_m: f64, target_m: f64) -> Result<(), DpError> {
        self.validate()?;
        // A grid needs a few cells across the hall (a step of 1e308 made
        // a grid of one point, and the solve panicked on it).
        if self.d_step_m > max_height_m / 4.0 {
            return Err(Fields::section("dp")
                .invalid(
                    "d_step_m",
                    self.d_step_m,
                    "must be at most a quarter of the hall's height (the grid needs cells to interpolate in)",
                )
                .into());
        }
        let n = transitions(self, max_height_m, target_m);
        if n.is_nan() || n > MAX_TRANSITIONS {
            return Err(Fields::section("dp")
                .invalid(
                    "d_step_m",
                    self.d_step_m,
                    "with the v grid (v_min_mps to v_max_mps by v_step_mps), action_count and the hall's height gives more than 2e7 transitions to precompute (320 MB); make the steps coarser, the ranges narrower or the actions fewer",
                )
                .into());
        }
        if n * self.max_sweeps as f64 > MAX_SWEEP_WORK {
            return Err(Fields::section("dp")
                .invalid(
                    "max_sweeps",
                    self.max_sweeps as f64,
                    "times the grid's transitions exceeds 1e11 evaluations (a solve of hours); lower it or coarsen the grid",
                )
                .into());
        }
        Ok(())
    }

    /// Check every field.
    pub fn validate(&self) -> Result<(), DpError> {
        let fail = |field, value, requirement| {
            Err(Fields::section("dp")
                .invalid(field, value, requirement)
                .into())
        };
        if !(self.d_step_m > 0.0 && self.d_step_m.is_finite()) {
            return fail("d_step_m", self.d_step_m, "must be > 0");
        }
        if !(self.v_max_mps > self.v_min_mps
            && self.v_min_mps.is_finite()
            && self.v_max_mps.is_finite())
        {
            return fail("v_max_mps", self.v_max_mps, "must exceed v_min_mps");
        }
        if !(self.v_step_mps > 0.0 && self.v_step_mps < self.v_max_mps - self.v_min_mps) {
            return fail(
                "v_step_mps",
                self.v_step_mps,
                "must be > 0 and below the v range",
            );
        }
        if !(3..=1001).contains(&self.action_count) {
            return fail(
                "action_count",
                self.action_count as f64,
                "must be in [3, 1001]",
            );
        }
        if !(self.substep_s >= MIN_SUBSTEP_S && self.substep_s <= 0.25) {
            return fail("substep_s", self.substep_s, "must be in [1e-4, 0.25]");
        }
        if !(1..=MAX_SWEEPS).contains(&self.max_sweeps) {
            return fail(
                "max_sweeps",
                self.max_sweeps as f64,
                "must be in [1, 100000]",
            );
        }
        if !(self.tolerance > 0.0 && self.tolerance <= 1.0) {
            return fail(
                "tolerance",
                self.tolerance,
                "must be in (0, 1] (a value change in metres of return; at 1 the first sweep already stops)",
            );
        }
        Ok(())
    }
}

fn linspace(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let count = ((hi - lo) / step - 1e-9).ceil() as usize + 1;
    (0..count)
        .map(|i| lo + (hi - lo) * i as f64 / (count - 1) as f64)
        .collect()
}

/// Everything the policy was computed from; equal keys mean equal policies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DpKey {
    /// Format version of the cache.
    pub version: u32,
    /// The simulator (only its noise-free plant matters, but all of it keys the cache).
    pub sim: SimConfig,
    /// Target altitude, metres.
    pub target_m: f64,
    /// Discount, safety distance, control period.
    pub learn: LearnConfig,
    /// Grid and convergence.
    pub dp: DpConfig,
}

const CACHE_VERSION: u32 = 1;

impl DpKey {
    /// The key of the current cache format.
    pub fn new(sim: SimConfig, target_m: f64, learn: LearnConfig, dp: DpConfig) -> DpKey {
        DpKey {
            version: CACHE_VERSION,
            sim,
            target_m,
            learn,
            dp,
        }
    }
}

#[derive(Serialize, Deserialize)]
struct CacheFile {
    key: DpKey,
    values: Vec<f64>,
    sweeps: usize,
    last_change: f64,
}

/// A solved DP policy.
#[derive(Debug, Clone)]
pub struct DpPolicy {
    key: DpKey,
    plant: Plant,
    d_grid: Vec<f64>,
    v_grid: Vec<f64>,
    actions: Vec<f64>,
    /// `V[a_prev][d][v]`, row-major.
    values: Vec<f64>,
    sweeps: usize,
    last_change: f64,
}

/// One control period of the noise-free plant from `(d, v)` with the rotor
/// at the steady speed of `previous`, holding `action`; returns `(d', v')`.
fn transition(
    plant: &Plant,
    key: &DpKey,
    d: f64,
    v: f64,
    previous: f64,
    action: f64,
) -> (f64, f64) {
    let mut state = PlantState {
        height_m: (d + key.target_m).clamp(0.0, plant.max_height_m()),
        velocity_mps: v,
        rotor_speed: plant.motors().commanded_speed(previous),
    };
    let forces = ExternalForces {
        net_lift_n: key.sim.hull.trim_net_lift_n,
        gust_n: 0.0,
    };
    let steps = (key.learn.control_period_s / key.dp.substep_s)
        .round()
        .max(1.0) as usize;
    let dt = key.learn.control_period_s / steps as f64;
    for _ in 0..steps {
        plant.step(&mut state, action, forces, dt);
    }
    (state.height_m - key.target_m, state.velocity_mps)
}

impl DpPolicy {
    /// Solve the DP for a simulator, target and learning constants.
    pub fn solve(key: DpKey) -> Result<DpPolicy, DpError> {
        let plant = Plant::from_config(&key.sim);
        key.dp.validate_for(plant.max_height_m(), key.target_m)?;
        let mut policy = DpPolicy::empty(key);
        policy.iterate()?;
        Ok(policy)
    }

    /// The cached policy for `key` under `cache_dir`, solving and caching it if absent.
    pub fn load_or_solve(key: DpKey, cache_dir: &Path) -> Result<DpPolicy, DpError> {
        let text = serde_json::to_string(&key).map_err(|source| DpError::CacheEncode {
            path: cache_dir.to_path_buf(),
            source,
        })?;
        let path = cache_dir.join(format!("dp-{:016x}.json", fnv1a(text.as_bytes())));
        if let Ok(bytes) = std::fs::read(&path) {
            // A file that does not parse or holds another key is recomputed and
            // overwritten: the cache is ours, and a stale one must not be used.
            if let Ok(file) = serde_json::from_slice::<CacheFile>(&bytes) {
                if file.key == key {
                    let mut policy = DpPolicy::empty(key.clone());
                    if file.values.len() == policy.values.len() {
                        policy.values = file.values;
                        policy.sweeps = file.sweeps;
                        policy.last_change = file.last_change;
                        return Ok(policy);
                    }
                }
            }
        }
        let policy = DpPolicy::solve(key)?;
        policy.save(&path)?;
        Ok(policy)
    }

    fn empty(key: DpKey) -> DpPolicy {
        let plant = Plant::from_config(&key.sim);
        let d_grid = linspace(
            -key.target_m,
            plant.max_height_m() - key.target_m,
            key.dp.d_step_m,
        );
        let v_grid = linspace(key.dp.v_min_mps, key.dp.v_max_mps, key.dp.v_step_mps);
        let actions = linspace(
            COMMAND_MIN,
            COMMAND_MAX,
            1.6 / (key.dp.action_count - 1) as f64,
        );
        DpPolicy {
            values: vec![0.0; actions.len() * d_grid.len() * v_grid.len()],
            key,
            plant,
            d_grid,
            v_grid,
            actions,
            sweeps: 0,
            last_change: f64::INFINITY,
        }
    }

    fn save(&self, path: &Path) -> Result<(), DpError> {
        let io = |source| DpError::CacheWrite {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = CacheFile {
            key: self.key.clone(),
            values: self.values.clone(),
            sweeps: self.sweeps,
            last_change: self.last_change,
        };
        let text = serde_json::to_string(&file).map_err(|source| DpError::CacheEncode {
            path: path.to_path_buf(),
            source,
        })?;
        blimp_learn::files::write_atomically(path, text.as_bytes()).map_err(io)
    }

    fn index(&self, a: usize, i: usize, j: usize) -> usize {
        (a * self.d_grid.len() + i) * self.v_grid.len() + j
    }

    /// Bilinear value at `(d, v)` for previous-action index `a`.
    fn value_at(&self, values: &[f64], a: usize, d: f64, v: f64) -> f64 {
        let locate = |grid: &[f64], x: f64| {
            let (lo, hi) = (grid[0], grid[grid.len() - 1]);
            let t = (x.clamp(lo, hi) - lo) / (hi - lo) * (grid.len() - 1) as f64;
            let k = (t.floor() as usize).min(grid.len() - 2);
            (k, t - k as f64)
        };
        let (i, fd) = locate(&self.d_grid, d);
        let (j, fv) = locate(&self.v_grid, v);
        let at = |i, j| values[self.index(a, i, j)];
        (1.0 - fd) * ((1.0 - fv) * at(i, j) + fv * at(i, j + 1))
            + fd * ((1.0 - fv) * at(i + 1, j) + fv * at(i + 1, j + 1))
    }

    fn iterate(&mut self) -> Result<(), DpError> {
        let (nd, nv, na) = (self.d_grid.len(), self.v_grid.len(), self.actions.len());
        // Successor of every (a_prev, d, v) under every action, computed once.
        let successors: Vec<(f64, f64)> = (0..na * nd * nv)
            .into_par_iter()
            .flat_map_iter(|s| {
                let (a_prev, rest) = (s / (nd * nv), s % (nd * nv));
                let (d, v) = (self.d_grid[rest / nv], self.v_grid[rest % nv]);
                let previous = self.actions[a_prev];
                let me = &*self;
                (0..na).map(move |k| transition(&me.plant, &me.key, d, v, previous, me.actions[k]))
            })
            .collect();
        let gamma = self.key.learn.gamma;
        let safety = self.key.learn.safety();
        for sweep in 1..=self.key.dp.max_sweeps {
            let old = &self.values;
            let new: Vec<f64> = (0..na * nd * nv)
                .into_par_iter()
                .map(|s| {
                    let d = self.d_grid[(s % (nd * nv)) / nv];
                    let v = self.v_grid[s % nv];
                    let mut best = f64::NEG_INFINITY;
                    for k in 0..na {
                        if !is_allowed(d, v, self.actions[k], &safety) {
                            continue;
                        }
                        let (d2, v2) = successors[s * na + k];
                        best = best.max(self.value_at(old, k, d2, v2));
                    }
                    reward(d) + gamma * best
                })
                .collect();
            let change = new
                .iter()
                .zip(old)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            self.values = new;
            self.sweeps = sweep;
            self.last_change = change;
            if change <= self.key.dp.tolerance {
                return Ok(());
            }
        }
        Err(DpError::NotConverged {
            sweeps: self.sweeps,
            change: self.last_change,
        })
    }

    /// What the policy was computed from.
    pub fn key(&self) -> &DpKey {
        &self.key
    }

    /// Sweeps the value iteration took, and its last change.
    pub fn convergence(&self) -> (usize, f64) {
        (self.sweeps, self.last_change)
    }

    /// The action grid.
    pub fn actions(&self) -> &[f64] {
        &self.actions
    }

    /// The `(d, v)` grid.
    pub fn grid(&self) -> (&[f64], &[f64]) {
        (&self.d_grid, &self.v_grid)
    }

    /// `max |T V - V|` over the nodes: how far the stored values are from
    /// satisfying the Bellman equation.
    pub fn bellman_residual(&self) -> f64 {
        let (nd, nv, na) = (self.d_grid.len(), self.v_grid.len(), self.actions.len());
        (0..na * nd * nv)
            .into_par_iter()
            .map(|s| {
                let (a_prev, rest) = (s / (nd * nv), s % (nd * nv));
                let (d, v) = (self.d_grid[rest / nv], self.v_grid[rest % nv]);
                let backup = self
                    .q_values(d, v, self.actions[a_prev])
                    .into_iter()
                    .flatten()
                    .fold(f64::NEG_INFINITY, f64::max);
                (backup - self.values[s]).abs()
            })
            .reduce(|| 0.0, f64::max)
    }

    /// `Q(d, v, previous; a)` for every grid action, `None` where the safety rule forbids it.
    pub fn q_values(&self, d: f64, v: f64, previous: f64) -> Vec<Option<f64>> {
        let gamma = self.key.learn.gamma;
        let safety = self.key.learn.safety();
        self.actions
            .iter()
            .enumerate()
            .map(|(k, &a)| {
                is_allowed(d, v, a, &safety).then(|| {
                    let (d2, v2) = transition(&self.plant, &self.key, d, v, previous, a);
                    reward(d) + gamma * self.value_at(&self.values, k, d2, v2)
                })
            })
            .collect()
    }

    /// The optimal action at `(d, v)` after the command `previous`.
    pub fn action(&self, d: f64, v: f64, previous: f64) -> f64 {
        let q = self.q_values(d, v, previous);
        let mut best = (f64::NEG_INFINITY, 0.0);
        for (value, &a) in q.iter().zip(&self.actions) {
            if let Some(value) = value {
                if *value > best.0 {
                    best = (*value, a);
                }
            }
        }
        best.1
    }

    /// The policy as a function of `(d, v)` alone: the action the DP keeps
    /// choosing there, `a = pi(d, v, a)`, found by iterating from the
    /// previous command 0 (at most 8 times; a 2-cycle ends at its last action).
    pub fn action_dv(&self, d: f64, v: f64) -> f64 {
        let mut a = self.action(d, v, 0.0);
        for _ in 0..8 {
            let next = self.action(d, v, a);
            if next == a {
                break;
            }
            a = next;
        }
        a
    }
}

/// FNV-1a, 64 bit: a stable file-name hash (std's hasher may change between
/// Rust releases; the key itself is stored in the file and compared on load).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The DP policy flown as a controller, the way the learners' frozen
/// policies are: a decision every `[learn] hold_decision_period_s`, seeing
/// as its previous command (part of the DP's state) the mean command over
/// the last control period ([`CommandInForce`]), or, as
/// [`DpController::of_d_and_v`], blind to it.
#[derive(Debug, Clone)]
pub struct DpController {
    policy: Arc<DpPolicy>,
    in_force: CommandInForce,
    sees_previous: bool,
}

impl DpController {
    /// A controller for a solved policy.
    pub fn new(policy: Arc<DpPolicy>) -> DpController {
        DpController {
            in_force: CommandInForce::new(policy.key.learn.control_period_s),
            policy,
            sees_previous: true,
        }
    }

    /// The policy of `(d, v)` alone ([`DpPolicy::action_dv`]), the one the
    /// learners' policy error is measured against: flown, it shows about
    /// the best a controller can do that, like the learners, does not see
    /// its previous command while the rotors are still answering it.
    pub fn of_d_and_v(policy: Arc<DpPolicy>) -> DpController {
        DpController {
            sees_previous: false,
            ..DpController::new(policy)
        }
    }
}

impl Controller for DpController {
    fn name(&self) -> String {
        if self.sees_previous { "dp" } else { "dp-dv" }.into()
    }

    fn period_s(&self) -> f64 {
        self.policy.key.learn.hold_decision_period_s
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        let (d, v) = (estimate.height_m - target_m, estimate.velocity_mps);
        let action = if self.sees_previous {
            self.policy
                .action(d, v, self.in_force.mean_at(estimate.t_s))
        } else {
            self.policy.action_dv(d, v)
        };
        self.in_force.record(estimate.t_s, action);
        Ok(action)
    }

    fn reset(&mut self) {
        self.in_force.reset();
    }
}

blimp_core::field_docs_from_doc_comments!(DpConfig);
