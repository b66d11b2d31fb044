//! `Learner`: the GP Monte Carlo learner of `blimp learn` (the same
//! Q-function, safety rule, exploration schedule and returns), decided one
//! step at a time from Python, saved and loaded as the CLI's `model.json`.

use std::path::Path;

use blimp_core::Controller;
use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_session::config::Config;
use numpy::{PyArray2, PyReadonlyArray1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::config::{chain, load, source};

/// The learner and the configuration it was built from.
#[pyclass(module = "blimp_rl._native")]
pub(crate) struct Learner {
    learner: MonteCarloLearner<GpQ>,
}

fn value_error(error: &dyn std::error::Error) -> PyErr {
    PyValueError::new_err(chain(error))
}

#[pymethods]
impl Learner {
    /// A learner with no samples, as `blimp learn` starts one: the
    /// configuration's `[learn]`, `[gp]` and `[epsilon]` (a TOML file's
    /// `path`, or a dict as `json`, over the defaults), exploring from `seed`.
    /// Fits are deterministic (as in `blimp learn`), not in the background.
    #[new]
    #[pyo3(signature = (seed, path=None, json=None))]
    fn new(seed: u64, path: Option<&str>, json: Option<&str>) -> PyResult<Learner> {
        let config: Config = load(source(path, json)?)?;
        let learner = config
            .learner(seed, FitMode::Deterministic)
            .map_err(|e| value_error(&e))?;
        Ok(Learner { learner })
    }

    /// A frozen learner (greedy, no exploration, no learning) from a
    /// `model.json` written by `blimp learn`, `blimp fly` or `save`.
    #[staticmethod]
    fn load(path: &str) -> PyResult<Learner> {
        let (file, q) = ModelFile::load(Path::new(path)).map_err(|e| value_error(&e))?;
        let learner = blimp_session::learner::frozen(file, q, Config::default().epsilon)
            .map_err(|e| value_error(&e))?;
        Ok(Learner { learner })
    }

    /// Write the learned model as `model.json` (atomically), the file
    /// `blimp eval --controller model:PATH` flies.
    fn save(&mut self, path: &str) -> PyResult<()> {
        self.learner.q_mut().settle();
        ModelFile::of(self.learner.q(), self.learner.config())
            .save(Path::new(path))
            .map_err(|e| PyOSError::new_err(chain(&e)))
    }

    /// Start over for a new flight (the exploration stream from its seed,
    /// an empty returns window); the samples are kept.
    fn reset(&mut self) {
        Controller::reset(&mut self.learner);
    }

    /// The flight was interrupted (an episode ended): returns are not
    /// joined across the gap; the samples and the exploration stream go on.
    fn interrupt(&mut self) {
        self.learner.interrupt();
    }

    /// The action at flight time `t_s` in state `(d, v)` (the filter's
    /// offset from the target, metres, and velocity, m/s), from an estimate
    /// `reading_age_s` old; learning from the returns that completed first.
    /// Returns `(action, epsilon, random)`.
    fn act(
        &mut self,
        t_s: f64,
        d_m: f64,
        v_mps: f64,
        reading_age_s: f64,
    ) -> PyResult<(f64, f64, bool)> {
        if !(t_s.is_finite() && d_m.is_finite() && v_mps.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "state (t {t_s} s, d {d_m} m, v {v_mps} m/s) is not finite"
            )));
        }
        let decision = self.learner.step_at_age(t_s, d_m, v_mps, reading_age_s);
        Ok((decision.action, decision.epsilon, decision.random))
    }

    /// The greedy action at `(d, v)` under the safety rule (a fresh estimate).
    fn greedy(&self, d_m: f64, v_mps: f64) -> f64 {
        self.learner.greedy(d_m, v_mps)
    }

    /// The greedy policy on the grid `d_values` x `v_values` (rows: d).
    fn policy_grid<'py>(
        &self,
        py: Python<'py>,
        d_values: PyReadonlyArray1<'py, f64>,
        v_values: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let ds = d_values.as_array();
        let vs = v_values.as_array();
        let rows: Vec<Vec<f64>> = ds
            .iter()
            .map(|d| vs.iter().map(|v| self.learner.greedy(*d, *v)).collect())
            .collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Stop exploring and learning: the frozen greedy policy.
    fn freeze(&mut self) {
        self.learner.q_mut().settle();
        self.learner.freeze();
    }

    /// Whether it still explores and learns.
    #[getter]
    fn learning(&self) -> bool {
        self.learner.is_learning()
    }

    /// Samples in the GP.
    #[getter]
    fn samples(&self) -> usize {
        self.learner.q().samples()
    }

    /// Returns handed to the GP so far.
    #[getter]
    fn returns(&self) -> u64 {
        self.learner.returns()
    }

    /// Seconds between decisions (`[learn] control_period_s`).
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.learner.config().control_period_s
    }
}
