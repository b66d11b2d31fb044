//! Configurations from Python: a TOML file's path, a TOML text, or a dict
//! (as JSON), over the defaults and validated as the CLI validates them; a
//! bad field raises `ValueError` naming it.

use std::path::Path;

use blimp_session::config::Config;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Where a configuration comes from.
pub(crate) enum Source<'a> {
    /// The defaults.
    Defaults,
    /// A TOML file.
    File(&'a str),
    /// A dict, serialised to JSON by the Python side.
    Json(&'a str),
}

/// Every error of a chain, outermost first, as one message.
pub(crate) use blimp_core::error_chain as chain;

/// The configuration `source` describes, or a `ValueError` naming what is wrong.
pub(crate) fn load(source: Source<'_>) -> PyResult<Config> {
    let config = match source {
        Source::Defaults => Config::load_or_default(None).map_err(|e| chain(&e)),
        Source::File(path) => Config::load(Path::new(path)).map_err(|e| chain(&e)),
        Source::Json(text) => serde_json::from_str::<Config>(text)
            .map_err(|e| format!("config dict: {e}"))
            .and_then(|c| c.validate("config dict").map(|()| c).map_err(|e| chain(&e))),
    };
    config.map_err(PyValueError::new_err)
}

/// The source of `path` / `json` arguments (at most one of them given).
pub(crate) fn source<'a>(path: Option<&'a str>, json: Option<&'a str>) -> PyResult<Source<'a>> {
    match (path, json) {
        (None, None) => Ok(Source::Defaults),
        (Some(p), None) => Ok(Source::File(p)),
        (None, Some(j)) => Ok(Source::Json(j)),
        (Some(_), Some(_)) => Err(PyValueError::new_err(
            "give a configuration file or a dict, not both",
        )),
    }
}

/// The default configuration as documented TOML (what `blimp config` prints).
#[pyfunction]
pub(crate) fn default_config_toml() -> PyResult<String> {
    Config::default()
        .documented_toml()
        .map_err(|e| PyValueError::new_err(chain(&e)))
}

/// Seconds between two decisions in the default configuration (`[learn]
/// control_period_s`): what the registered environment's step limit is
/// counted in.
#[pyfunction]
pub(crate) fn default_control_period_s() -> f64 {
    Config::default().learn.control_period_s
}

/// Validate a configuration (a TOML file's path or a dict as JSON) and
/// return it in full as documented TOML; raises `ValueError` naming a bad field.
#[pyfunction]
#[pyo3(signature = (path=None, json=None))]
pub(crate) fn check_config(path: Option<&str>, json: Option<&str>) -> PyResult<String> {
    load(source(path, json)?)?
        .documented_toml()
        .map_err(|e| PyValueError::new_err(chain(&e)))
}
