//! `blimp eval`: score one controller over seeds, the same way for every controller.

use std::process::ExitCode;

use blimp_flight::metrics::EvalReport;
use blimp_session::config::Config;
use blimp_session::controllers::{BuildContext, ControllerSpec};
use blimp_session::tuning::score;

use crate::cli::EvalArgs;

pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let mut config = Config::load_or_default(args.config.as_deref())?;
    if let Some(target) = args.target {
        config.flight.target_m = target;
    }
    config.sim.start_height_m = args.start;
    config
        .validate("the command line (--start/--target)")
        .map_err(|e| {
            blimp_session::SettingsError(format!(
                "invalid --start or --target: {:#}",
                anyhow::Error::from(e)
            ))
        })?;
    if args.seeds == 0 {
        return crate::exit::usage("--seeds must be at least 1");
    }
    if !(args.seconds > 0.0 && args.seconds <= blimp_flight::LONGEST_FLIGHT_S) {
        return crate::exit::usage(format!(
            "--seconds must be a number in (0, {}], not {}",
            blimp_flight::LONGEST_FLIGHT_S,
            args.seconds
        ));
    }
    let spec: ControllerSpec = args.controller.parse()?;
    let mut controller = spec.build(BuildContext {
        config: &config,
        cache_dir: &args.cache,
    })?;
    let Some(last) = args.seed.checked_add(args.seeds - 1) else {
        return crate::exit::usage(format!(
            "--seed {} with --seeds {} runs past the largest seed, {}",
            args.seed,
            args.seeds,
            u64::MAX
        ));
    };
    let seeds: Vec<u64> = (args.seed..=last).collect();
    let flights = score(
        &config,
        controller.as_mut(),
        args.seconds,
        &seeds,
        &[args.start],
    )?;
    let report = EvalReport::new(
        args.controller.clone(),
        &flights,
        args.seconds,
        args.start,
        config.flight.target_m,
    );
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", human(&report));
    }
    Ok(ExitCode::SUCCESS)
}

/// The report for a person: the means, then a line per flight.
fn human(report: &EvalReport) -> String {
    let m = &report.mean;
    let n = report.per_seed.len();
    let settling = |s: Option<f64>| s.map_or("never".to_string(), |s| format!("{s:.1} s"));
    // The settled error needs more than 60 s of flight.
    let metres = |x: f64| {
        if x.is_finite() {
            format!("{x:.3} m")
        } else {
            "none".to_string()
        }
    };
    let mut text = format!(
        "{} over {n} flight(s) of {:.0} s from {} m to {} m:\n  RMS error {:.3} m, {} after the first 60 s; settled in {}/{n} (mean {}); overshoot {:.3} m; {:.1} collisions per flight; mean |action| {:.2}\n",
        report.controller,
        report.seconds,
        report.start_m,
        report.target_m,
        m.rms_error_m,
        metres(m.rms_error_settled_m),
        m.settled_flights,
        settling(m.settling_time_s),
        m.overshoot_m,
        m.collisions,
        m.mean_abs_action,
    );
    for s in &report.per_seed {
        text += &format!(
            "  seed {}: RMS {:.3} m (after 60 s: {}), settling {}, overshoot {:.3} m, {} collisions\n",
            s.seed,
            s.rms_error_m,
            metres(s.rms_error_settled_m),
            settling(s.settling_time_s),
            s.overshoot_m,
            s.collisions
        );
    }
    text
}
