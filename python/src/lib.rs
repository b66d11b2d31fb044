//! The `blimp_rl._native` extension module: the library crates behind
//! Python classes, with no logic of their own beyond converting arguments,
//! arrays and errors. The Python package (`python/blimp_rl`) wraps them
//! into a Gymnasium environment, a scikit-learn-style regressor, the GP
//! Monte Carlo learner, the experiment runner and `fly` over a link.

use pyo3::prelude::*;

mod config;
mod experiments;
mod fly;
mod gp;
mod learner;
mod sim;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<gp::GaussianProcess>()?;
    m.add_class::<sim::Simulation>()?;
    m.add_class::<sim::Period>()?;
    m.add_class::<learner::Learner>()?;
    m.add_function(wrap_pyfunction!(config::default_config_toml, m)?)?;
    m.add_function(wrap_pyfunction!(config::default_control_period_s, m)?)?;
    m.add_function(wrap_pyfunction!(config::check_config, m)?)?;
    m.add_function(wrap_pyfunction!(sim::pd2t2_hold, m)?)?;
    m.add_function(wrap_pyfunction!(experiments::run_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(experiments::experiment_names, m)?)?;
    m.add_function(wrap_pyfunction!(experiments::merge_experiments, m)?)?;
    m.add_function(wrap_pyfunction!(fly::fly, m)?)?;
    // The hold every learning run is scored by, so that Python's hold is
    // the CLI's without repeating its numbers.
    m.add("HOLD_SECONDS", blimp_session::HoldProtocol::PAPER.seconds)?;
    m.add("HOLD_START_M", blimp_session::HoldProtocol::PAPER.start_m)?;
    // Where solved DP policies go unless `cache=` says otherwise:
    // $BLIMP_CACHE, else blimp-rl's folder in the user's cache, as for the CLI.
    m.add(
        "DEFAULT_CACHE_DIR",
        blimp_session::controllers::default_cache_dir()
            .to_string_lossy()
            .into_owned(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
