//! Standard (tabular) Monte Carlo control, the paper's comparison for the GP
//! learner (Sec. VI-A): the Q-function on a grid over `(d, v, a)`, each cell
//! the average of the returns that fell into it.

use serde::{Deserialize, Serialize};

use crate::mc::{LearnerState, QFunction};
use crate::returns::Return;
use documented::DocumentedFields;

/// The grid of the table. Defaults: `d` over the hall's range around a 2 m
/// target in 0.25 m cells, `v` over +-0.5 m/s in 0.1 m/s cells, 17 actions in
/// steps of 0.1: coarse enough that cells fill within the paper's run lengths,
/// fine enough that the greedy action resolves the ~0.3 hover command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct TabularConfig {
    /// Lowest `d`, metres (cells below it are clamped into the first).
    pub d_min_m: f64,
    /// Highest `d`, metres.
    pub d_max_m: f64,
    /// Number of `d` cells.
    pub d_cells: usize,
    /// Lowest `v`, m/s.
    pub v_min_mps: f64,
    /// Highest `v`, m/s.
    pub v_max_mps: f64,
    /// Number of `v` cells.
    pub v_cells: usize,
    /// Actions, evenly over `[-0.8, 0.8]` (cell centres).
    pub actions: usize,
}

impl Default for TabularConfig {
    fn default() -> Self {
        TabularConfig {
            d_min_m: -2.0,
            d_max_m: 2.25,
            d_cells: 17,
            v_min_mps: -0.5,
            v_max_mps: 0.5,
            v_cells: 10,
            actions: 17,
        }
    }
}

impl TabularConfig {
    /// Check every field (`tabular.*`).
    pub fn validate(&self) -> Result<(), blimp_core::FieldError> {
        let fields = blimp_core::Fields::section("tabular");
        let count = |n: usize| n as f64;
        fields.require(
            "d_cells",
            count(self.d_cells),
            self.d_cells >= 1,
            "must be at least 1",
        )?;
        fields.require(
            "v_cells",
            count(self.v_cells),
            self.v_cells >= 1,
            "must be at least 1",
        )?;
        fields.require(
            "actions",
            count(self.actions),
            self.actions >= 2,
            "must be at least 2",
        )?;
        fields.require("d_min_m", self.d_min_m, true, "must be finite")?;
        fields.require("v_min_mps", self.v_min_mps, true, "must be finite")?;
        // One value and one count per cell: 1e7 cells are 160 MB.
        let cells = (self.d_cells as f64) * (self.v_cells as f64) * (self.actions as f64);
        fields.require(
            "d_cells",
            count(self.d_cells),
            cells <= 1e7,
            "times v_cells times actions must be at most 1e7 cells",
        )?;
        fields.require(
            "d_max_m",
            self.d_max_m,
            self.d_max_m > self.d_min_m && self.d_max_m - self.d_min_m <= 200.0,
            "must exceed tabular.d_min_m, by at most 200 m (a hall is at most 100 m high)",
        )?;
        fields.require(
            "v_max_mps",
            self.v_max_mps,
            self.v_max_mps > self.v_min_mps && self.v_max_mps - self.v_min_mps <= 200.0,
            "must exceed tabular.v_min_mps, by at most 200 m/s",
        )
    }
}

/// The Q-table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TabularQ {
    config: TabularConfig,
    sums: Vec<f64>,
    counts: Vec<u32>,
}

impl TabularQ {
    /// An empty table (config checked by the caller: cells >= 1, max > min).
    pub fn new(config: TabularConfig) -> TabularQ {
        let cells = config.d_cells.max(1) * config.v_cells.max(1) * config.actions.max(2);
        TabularQ {
            config,
            sums: vec![0.0; cells],
            counts: vec![0; cells],
        }
    }

    fn bin(x: f64, lo: f64, hi: f64, cells: usize) -> usize {
        let t = ((x - lo) / (hi - lo) * cells as f64).floor();
        if t.is_nan() {
            return 0;
        }
        (t.max(0.0) as usize).min(cells - 1)
    }

    /// The action at the centre of action cell `k`.
    pub fn action(&self, k: usize) -> f64 {
        -0.8 + 1.6 * k as f64 / (self.config.actions - 1) as f64
    }

    fn nearest_action(&self, a: f64) -> usize {
        (((a + 0.8) / 1.6) * (self.config.actions - 1) as f64)
            .round()
            .clamp(0.0, (self.config.actions - 1) as f64) as usize
    }

    fn cell(&self, d: f64, v: f64, k: usize) -> usize {
        let c = &self.config;
        let i = Self::bin(d, c.d_min_m, c.d_max_m, c.d_cells);
        let j = Self::bin(v, c.v_min_mps, c.v_max_mps, c.v_cells);
        (i * c.v_cells + j) * c.actions + k
    }

    /// The average return in a cell, `None` if nothing fell into it.
    pub fn value(&self, d: f64, v: f64, a: f64) -> Option<f64> {
        let c = self.cell(d, v, self.nearest_action(a));
        (self.counts[c] > 0).then(|| self.sums[c] / f64::from(self.counts[c]))
    }

    /// Cells with at least one return.
    pub fn visited_cells(&self) -> usize {
        self.counts.iter().filter(|c| **c > 0).count()
    }
}

impl QFunction for TabularQ {
    fn update(&mut self, ret: &Return) {
        let c = self.cell(ret.state[0], ret.state[1], self.nearest_action(ret.action));
        self.sums[c] += ret.value;
        self.counts[c] += 1;
    }

    /// Unvisited cells count as 0, above every real return (all are
    /// negative): optimistic initialisation, so the greedy policy tries them.
    /// Ties go to the smallest |a|.
    fn greedy(&self, s: &LearnerState, allowed: (f64, f64)) -> f64 {
        let (d, v) = (s.d_m, s.v_mps);
        let mut best: Option<(f64, f64)> = None;
        for k in 0..self.config.actions {
            let a = self.action(k);
            if a < allowed.0 || a > allowed.1 {
                continue;
            }
            let q = self.value(d, v, a).unwrap_or(0.0);
            let better = match best {
                None => true,
                Some((bq, ba)) => q > bq || (q == bq && a.abs() < ba.abs()),
            };
            if better {
                best = Some((q, a));
            }
        }
        best.map_or(0.0, |(_, a)| a)
    }

    fn samples(&self) -> usize {
        self.visited_cells()
    }
}

blimp_core::field_docs_from_doc_comments!(TabularConfig);
