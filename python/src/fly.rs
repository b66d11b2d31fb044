//! `blimp fly` from Python: the learner (or a fixed controller) on a real
//! blimp, or a served simulator, over either link, by the same library
//! calls the CLI makes (`blimp_session::fly`).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use blimp_link::AnyAddress;
use blimp_plot::Resolution;
use blimp_session::fly::{fly as fly_session, FlyOutputs, FlySettings};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::config::{load, source};
use crate::experiments::to_python;

/// Fly `link` (`udp://HOST:PORT`, `serial://PATH?baud=N`,
/// `mavlink+udp://HOST:PORT`, ...) as `blimp fly` does, writing its files
/// into `out` (a new `runs/fly-<unix time>` if `None`). Returns the
/// summary (`summary.json`, as JSON text) and the warnings to give (an
/// insecure link, a final failsafe that could not be sent).
#[pyfunction]
#[pyo3(signature = (link, *, controller="learner".to_owned(), seconds=300.0, hold_seconds=0.0, checkpoint_every=30.0, link_timeout=1.0, speed=1.0, seed=0, resume=None, out=None, force=false, key_file=None, insecure=false, path=None, json=None, cache=None, dpi=100))]
#[allow(clippy::too_many_arguments)] // the command line's flags, one argument each
pub fn fly(
    py: Python<'_>,
    link: String,
    controller: String,
    seconds: f64,
    hold_seconds: f64,
    checkpoint_every: f64,
    link_timeout: f64,
    speed: f64,
    seed: u64,
    resume: Option<PathBuf>,
    out: Option<PathBuf>,
    force: bool,
    key_file: Option<PathBuf>,
    insecure: bool,
    path: Option<&str>,
    json: Option<&str>,
    cache: Option<PathBuf>,
    dpi: u32,
) -> PyResult<(String, Vec<String>)> {
    let config = load(source(path, json)?)?;
    let resolution = Resolution::from_dpi(dpi).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.detach(move || {
        let settings = FlySettings {
            link,
            controller,
            seconds,
            hold_seconds,
            checkpoint_every_s: checkpoint_every,
            link_timeout_s: link_timeout,
            speed,
            seed,
            resume,
            cache_dir: cache.unwrap_or_else(blimp_session::controllers::default_cache_dir),
        }
        .check()?;
        let prepared = settings.prepare(&config)?;
        let mavlink = matches!(settings.address, AnyAddress::Mavlink(_));
        let (key, warning) =
            blimp_session::keys::link_key(key_file.as_deref(), insecure, "blimp_rl.fly", mavlink)?;
        let mut warnings: Vec<String> = warning.into_iter().collect();
        let mut folder =
            blimp_session::run_folder::RunFolder::create("fly", out.as_deref(), force)?;
        folder.describe(
            Some(&config),
            &["blimp_rl.fly".to_string(), settings.address.to_string()],
        )?;
        let out = folder.path().to_path_buf();
        // Python's Ctrl-C is not seen while the flight runs: it ends at its time.
        let stop = Arc::new(AtomicBool::new(false));
        let mut vehicle = settings.open_link(
            &config,
            key,
            key_file.as_deref(),
            Some(&out),
            Arc::clone(&stop),
        )?;
        let outputs = FlyOutputs { out, resolution };
        let flown = fly_session(
            &config,
            &settings,
            prepared,
            &mut vehicle,
            &outputs,
            &stop,
            &mut [],
        );
        // A flight that heard its blimp keeps its folder, whatever happened next.
        if flown.result.is_ok() || blimp_session::live_log::logged_a_reading(&outputs.out) {
            folder.keep();
        }
        if let Some(e) = flown.failsafe_not_sent {
            warnings.push(format!("the final failsafe command could not be sent: {e}"));
        }
        let summary = flown.result?;
        Ok((summary.to_json()?, warnings))
    })
    .map_err(to_python)
}
