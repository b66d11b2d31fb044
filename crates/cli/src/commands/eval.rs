//! `blimp eval`: score one controller over seeds, the same way for every controller.

use std::process::ExitCode;

use blimp_flight::metrics::EvalReport;
use blimp_session::config::Config;
use blimp_session::controllers::BuildContext;
use blimp_session::settings::{flight_seconds, seed_range};
use blimp_session::tuning::score;

use crate::cli::EvalArgs;

pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let config =
        Config::load_or_default(args.config.as_deref())?.starting_at(args.start, args.target)?;
    let seeds: Vec<u64> = seed_range(args.seed, args.seeds, "--seeds")?.collect();
    flight_seconds("--seconds", args.seconds)?;
    // Every name is checked before anything flies.
    let specs = args
        .controller
        .iter()
        .map(|name| super::controller_flag(name))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // The blimp flown: the configuration's own, or another's [sim] (a
    // controller built for an identified model, flown on the true blimp).
    let flown = match &args.plant {
        Some(path) => {
            let mut plant = config.clone();
            plant.sim = Config::load(path)?.sim;
            plant.starting_at(args.start, args.target)?
        }
        None => config.clone(),
    };
    let mut reports = Vec::with_capacity(specs.len());
    for (name, spec) in args.controller.iter().zip(&specs) {
        let mut controller = spec.build(BuildContext {
            config: &config,
            cache_dir: &args.cache,
        })?;
        let flights = score(
            &flown,
            controller.as_mut(),
            args.seconds,
            &seeds,
            &[args.start],
        )?;
        reports.push(EvalReport::new(
            name.clone(),
            &flights,
            args.seconds,
            args.start,
            config.flight.target_m,
        ));
    }
    match reports.as_slice() {
        [one] => super::print_result(args.json, one, |r| r.to_string())?,
        many => {
            let side_by_side = serde_json::json!({
                "format": "blimp-rl eval",
                "version": 1,
                "controllers": many,
            });
            super::print_result(args.json, &side_by_side, |_| side_by_side_table(many))?
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The controllers' means in one table, then each report in full.
fn side_by_side_table(reports: &[EvalReport]) -> String {
    let width = reports
        .iter()
        .map(|r| r.controller.len())
        .max()
        .unwrap_or(10)
        .max(10);
    let metres = |x: f64| blimp_core::nan_as_null::shown(x, 3, " m");
    let mut text = format!(
        "{:width$}  {:>10}  {:>14}  {:>9}  {:>10}  {:>10}\n",
        "controller", "RMS", "after 60 s", "settled", "overshoot", "collisions"
    );
    for r in reports {
        let m = &r.mean;
        text += &format!(
            "{:width$}  {:>10}  {:>14}  {:>9}  {:>10}  {:>10.1}\n",
            r.controller,
            metres(m.rms_error_m),
            metres(m.rms_error_settled_m),
            format!("{}/{}", m.settled_flights, r.per_seed.len()),
            metres(m.overshoot_m),
            m.collisions,
        );
    }
    for r in reports {
        text += &format!("\n{r}");
    }
    text
}
