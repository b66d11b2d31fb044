//! `blimp eval`: score one controller over seeds, the same way for every controller.

use std::process::ExitCode;

use anyhow::{bail, Context};
use blimp_flight::config::Config;
use blimp_flight::controllers::{BuildContext, ControllerSpec};
use blimp_flight::metrics::HoldSummary;
use blimp_flight::tuning::score;
use serde_json::{json, Value};

use crate::cli::EvalArgs;

fn metrics(s: &HoldSummary) -> serde_json::Map<String, Value> {
    let mut m = serde_json::Map::new();
    m.insert("rms_error_m".into(), json!(s.rms_error_m));
    m.insert("rms_error_settled_m".into(), json!(s.rms_error_settled_m));
    m.insert("settling_time_s".into(), json!(s.settling_time_s));
    m.insert("overshoot_m".into(), json!(s.overshoot_m));
    m.insert("collisions".into(), json!(s.collisions));
    m.insert("mean_abs_action".into(), json!(s.mean_abs_action));
    m
}

pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let mut config = Config::load_or_default(args.config.as_deref())?;
    if let Some(target) = args.target {
        config.flight.target_m = target;
    }
    config.sim.start_height_m = args.start;
    config
        .validate("the command line (--start/--target)")
        .context("invalid --start or --target")?;
    if args.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        bail!("--seconds must be a positive number, not {}", args.seconds);
    }
    let spec: ControllerSpec = args.controller.parse()?;
    let mut controller = spec.build(BuildContext {
        config: &config,
        cache_dir: &args.cache,
    })?;
    let seeds: Vec<u64> = (0..args.seeds).collect();
    let flights = score(
        &config,
        controller.as_mut(),
        args.seconds,
        &seeds,
        &[args.start],
    )?;
    let n = flights.len() as f64;
    let mean = |f: fn(&HoldSummary) -> f64| flights.iter().map(|x| f(&x.summary)).sum::<f64>() / n;
    let settling: Option<f64> = flights
        .iter()
        .map(|x| x.summary.settling_time_s)
        .sum::<Option<f64>>()
        .map(|s| s / n);
    let mut mean_metrics = serde_json::Map::new();
    mean_metrics.insert("rms_error_m".into(), json!(mean(|s| s.rms_error_m)));
    mean_metrics.insert(
        "rms_error_settled_m".into(),
        json!(mean(|s| s.rms_error_settled_m)),
    );
    mean_metrics.insert("settling_time_s".into(), json!(settling));
    mean_metrics.insert("overshoot_m".into(), json!(mean(|s| s.overshoot_m)));
    mean_metrics.insert(
        "collisions".into(),
        json!(mean(|s| f64::from(s.collisions))),
    );
    mean_metrics.insert("mean_abs_action".into(), json!(mean(|s| s.mean_abs_action)));
    let per_seed: Vec<Value> = flights
        .iter()
        .map(|f| {
            let mut m = metrics(&f.summary);
            m.insert("seed".into(), json!(f.seed));
            Value::Object(m)
        })
        .collect();
    let report = json!({
        "controller": args.controller,
        "seconds": args.seconds,
        "start_m": args.start,
        "target_m": config.flight.target_m,
        "mean": mean_metrics,
        "per_seed": per_seed,
    });
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(ExitCode::SUCCESS)
}
