//! `Simulation`: the configured simulator and Kalman filter flown one
//! control period at a time through the flight loop's own tick
//! ([`blimp_flight::Ticker`]), so that a Python agent flies exactly what
//! `blimp sim` flies for the same commands and seed.

use blimp_core::{Env, MotorCommand};
use blimp_estimate::KalmanFilter;
use blimp_flight::metrics::{HoldMetrics, HoldSummary};
use blimp_flight::{is_whole_ticks, ticks_in, FlightObserver, Ticker};
use blimp_session::config::Config;
use blimp_session::HoldProtocol;
use blimp_sim::SimEnv;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::{chain, load, source};

/// What one control period ended with.
#[pyclass(module = "blimp_rl._native", get_all, frozen)]
pub(crate) struct Period {
    /// Flight time at its end, seconds.
    t_s: f64,
    /// The filter's `d = h - h*`, metres.
    offset_m: f64,
    /// The filter's vertical velocity, m/s.
    velocity_mps: f64,
    /// Whether the filter's estimate is trusted (initialised).
    estimate_ok: bool,
    /// Seconds since the filter last fused a reading.
    reading_age_s: f64,
    /// True height of the sensor above the floor, metres.
    true_height_m: f64,
    /// True vertical velocity, m/s.
    true_velocity_mps: f64,
    /// Floor or ceiling contacts so far (after the first lift-off).
    collisions: u32,
    /// The command applied (after clamping into [-0.8, 0.8]).
    command: f64,
    /// The simulator reached a terminal state (only when configured to end on a collision).
    terminated: bool,
}

/// The simulator, its filter and the flight loop's tick.
#[pyclass(module = "blimp_rl._native")]
pub(crate) struct Simulation {
    config: Config,
    env: SimEnv,
    filter: KalmanFilter,
    ticker: Option<Ticker>,
    ticks_per_period: u64,
    last: Option<Period>,
    /// The hold figures of the flight since the last reset (`blimp learn`'s score).
    hold: HoldMetrics,
}

fn runtime(error: &dyn std::error::Error) -> PyErr {
    PyRuntimeError::new_err(chain(error))
}

impl Simulation {
    fn period(
        &self,
        estimate: blimp_core::StateEstimate,
        command: f64,
        terminated: bool,
    ) -> Period {
        let truth = blimp_core::GroundTruth::true_state(&self.env);
        Period {
            t_s: estimate.t_s,
            offset_m: estimate.height_m - self.config.flight.target_m,
            velocity_mps: estimate.velocity_mps,
            estimate_ok: estimate.initialised,
            reading_age_s: estimate.reading_age_s,
            true_height_m: truth.map_or(f64::NAN, |t| t.height_m),
            true_velocity_mps: truth.map_or(f64::NAN, |t| t.velocity_mps),
            collisions: truth.map_or(0, |t| t.collisions),
            command,
            terminated,
        }
    }
}

#[pymethods]
impl Simulation {
    /// The simulator of a configuration: a TOML file's `path`, or a dict
    /// passed as `json`, over the defaults (none: the defaults); a bad
    /// field raises `ValueError` naming it.
    /// `start_height_m` overrides `[sim] start_height_m` (the hold starts at 0.5 m).
    /// `decision_period_s` is the seconds a step lasts, if not `[learn]
    /// control_period_s` (a hold flies `[learn] hold_decision_period_s`).
    #[new]
    #[pyo3(signature = (path=None, json=None, start_height_m=None, decision_period_s=None))]
    fn new(
        path: Option<&str>,
        json: Option<&str>,
        start_height_m: Option<f64>,
        decision_period_s: Option<f64>,
    ) -> PyResult<Simulation> {
        let mut config = load(source(path, json)?)?;
        if let Some(start) = start_height_m {
            config.sim.start_height_m = start;
            config
                .validate("start_height_m")
                .map_err(|e| PyValueError::new_err(chain(&e)))?;
        }
        let env = SimEnv::new(config.sim.clone()).map_err(|e| PyValueError::new_err(chain(&e)))?;
        let filter = KalmanFilter::new(config.filter.clone())
            .map_err(|e| PyValueError::new_err(chain(&e)))?;
        let tick_s = env.spec().tick_s;
        let period_s = decision_period_s.unwrap_or(config.learn.control_period_s);
        // In whole ticks, as the flight loop spaces a controller's decisions.
        let ticks_per_period = ticks_in(period_s, tick_s)
            .filter(|_| period_s <= 10.0)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "decision_period_s = {period_s}: must be in (0, 10] seconds"
                ))
            })?;
        // A step of 0.25 s at 10 Hz would last 0.3 s: refused, as `[learn]`'s
        // periods are (`blimp_session::Config::validate`).
        if !is_whole_ticks(period_s, tick_s) {
            return Err(PyValueError::new_err(format!(
                "decision_period_s = {period_s}: must be a whole number of the sensor's {tick_s} s \
                 periods ([sim.sensor] rate_hz): a step lasts whole readings"
            )));
        }
        Ok(Simulation {
            config,
            env,
            filter,
            ticker: None,
            ticks_per_period,
            last: None,
            hold: HoldMetrics::default(),
        })
    }

    /// Start a flight on `seed` (every random stream of the simulator).
    fn reset(&mut self, seed: u64) -> PyResult<Period> {
        let (ticker, first) =
            Ticker::start(&mut self.env, &mut self.filter, seed).map_err(|e| runtime(&e))?;
        self.ticker = Some(ticker);
        let period = self.period(first, 0.0, false);
        self.last = None;
        self.hold = HoldMetrics::default();
        Ok(period)
    }

    /// Hold `command` (clamped into [-0.8, 0.8]) for one step (`control_period_s`).
    fn step(&mut self, command: f64) -> PyResult<Period> {
        if !command.is_finite() {
            return Err(PyValueError::new_err(format!(
                "command {command} is not a number in [-0.8, 0.8]"
            )));
        }
        let Some(ticker) = self.ticker.as_mut() else {
            return Err(PyRuntimeError::new_err("call reset() before step()"));
        };
        let (command, _clamped) = MotorCommand::clamped(command);
        let target_m = self.config.flight.target_m;
        let mut terminated = false;
        let mut estimate = self.filter.estimate();
        for _ in 0..self.ticks_per_period {
            let step = ticker
                .tick(&mut self.env, &mut self.filter, command, target_m)
                .map_err(|e| runtime(&e))?;
            estimate = step.record.estimate;
            self.hold.observe(&step.record).map_err(|e| runtime(&e))?;
            if step.terminated {
                terminated = true;
                break;
            }
        }
        Ok(self.period(estimate, command.value(), terminated))
    }

    /// The flight since the last reset scored as `blimp learn` scores a
    /// hold (every tick's true offset): `rms_error_m`, `rms_error_settled_m`
    /// (after 60 s), `settling_time_s`, `overshoot_m`, `collisions`,
    /// `mean_abs_action`.
    fn hold_summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        summary_dict(py, &self.hold.summary())
    }

    /// The filter's counts so far (accepted, gated, missing, ...).
    fn filter_stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let stats = self.filter.stats();
        let dict = PyDict::new(py);
        dict.set_item("accepted", stats.accepted)?;
        dict.set_item("gated", stats.gated)?;
        dict.set_item("invalid", stats.invalid)?;
        dict.set_item("missing", stats.missing)?;
        dict.set_item("implausible", stats.implausible)?;
        dict.set_item("repeated", stats.repeated)?;
        dict.set_item("initialisations", stats.initialisations)?;
        dict.set_item("left_the_hall", stats.left_the_hall)?;
        Ok(dict)
    }

    /// Seconds between two decisions, a step (`[learn] control_period_s`
    /// or the `decision_period_s` given, in whole sensor ticks).
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.ticks_per_period as f64 * self.env.spec().tick_s
    }

    /// Seconds between two decisions of a frozen policy in `blimp learn`'s
    /// hold (`[learn] hold_decision_period_s`).
    #[getter]
    fn hold_decision_period_s(&self) -> f64 {
        self.config.learn.hold_decision_period_s
    }

    /// Target altitude, metres (`[flight] target_m`).
    #[getter]
    fn target_m(&self) -> f64 {
        self.config.flight.target_m
    }

    /// Lowest and highest sensor height the hull allows, metres.
    #[getter]
    fn height_range_m(&self) -> (f64, f64) {
        let spec = self.env.spec();
        (spec.floor_m, spec.max_height_m)
    }

    /// The whole configuration as documented TOML.
    fn config_toml(&self) -> PyResult<String> {
        self.config
            .documented_toml()
            .map_err(|e| PyValueError::new_err(chain(&e)))
    }
}

/// A hold's figures as a dict.
fn summary_dict<'py>(py: Python<'py>, summary: &HoldSummary) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("rms_error_m", summary.rms_error_m)?;
    dict.set_item("rms_error_settled_m", summary.rms_error_settled_m)?;
    dict.set_item("settling_time_s", summary.settling_time_s)?;
    dict.set_item("overshoot_m", summary.overshoot_m)?;
    dict.set_item("collisions", summary.collisions)?;
    dict.set_item("mean_abs_action", summary.mean_abs_action)?;
    Ok(dict)
}

/// PD^2-T_2 (the configuration's gains) flown for `seconds` from `start_m`
/// metres on `seed`, scored as `blimp learn` scores its hold: the yardstick
/// of a hold flown with the same configuration, start and seed.
#[pyfunction]
#[pyo3(signature = (seed, seconds=HoldProtocol::PAPER.seconds, start_m=HoldProtocol::PAPER.start_m, path=None, json=None))]
pub(crate) fn pd2t2_hold<'py>(
    py: Python<'py>,
    seed: u64,
    seconds: f64,
    start_m: f64,
    path: Option<&str>,
    json: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let config = load(source(path, json)?)?;
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= blimp_flight::LONGEST_FLIGHT_S) {
        return Err(PyValueError::new_err(format!(
            "seconds = {seconds}: must be in (0, {}]",
            blimp_flight::LONGEST_FLIGHT_S
        )));
    }
    let protocol = HoldProtocol { seconds, start_m };
    let summary = blimp_session::pd2t2_hold(&config, config.pd2t2, protocol, seed)
        .map_err(|e| PyValueError::new_err(chain(&e)))?;
    summary_dict(py, &summary)
}
