//! `blimp learn`: the main job. The run itself is `blimp_session::learn`
//! (one seed) or `blimp_experiments::study` (many); this checks the flags,
//! picks the progress display and prints the summary.

use std::process::ExitCode;

use blimp_baseline::dp_reference;
use blimp_experiments::progress::{DetailedBar, Progress};
use blimp_experiments::study::{study, SeedStudy};
use blimp_flight::FlightObserver;
use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use blimp_session::learn::{learn, LearnSettings, LearnSummary};
use blimp_session::HoldProtocol;

use crate::cli::LearnArgs;

pub fn run(args: &LearnArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    const LONGEST_S: f64 = blimp_flight::LONGEST_FLIGHT_S;
    if !(args.seconds > 0.0 && args.seconds <= LONGEST_S) {
        return crate::exit::usage(format!(
            "--seconds must be a number in (0, {LONGEST_S}], not {}",
            args.seconds
        ));
    }
    // The hold is what a run is scored by: it needs at least a second.
    if !(1.0..=LONGEST_S).contains(&args.hold_seconds) {
        return crate::exit::usage(format!(
            "--hold-seconds must be a number in [1, {LONGEST_S}], not {}",
            args.hold_seconds
        ));
    }
    if args.seeds == 0 {
        return crate::exit::usage("--seeds must be at least 1");
    }
    if let (Some(shard), 1) = (args.shard, args.seeds) {
        return crate::exit::usage(format!(
            "--shard {shard} cuts a study over seeds into slices: give --seeds K (K > 1) too"
        ));
    }
    let Some(last_seed) = args.seed.checked_add(args.seeds - 1) else {
        return crate::exit::usage(format!(
            "--seed {} with --seeds {} runs past the largest seed, {}",
            args.seed,
            args.seeds,
            u64::MAX
        ));
    };
    let out = super::output_folder("learn", &args.output)?;
    if !args.quiet {
        eprintln!(
            "DP baseline (the learning curve's yardstick; solved once, then cached in {})",
            args.cache.display()
        );
    }
    let dp = std::sync::Arc::new(dp_policy(&config, &args.cache)?);
    let reference = dp_reference(&dp);
    let settings = LearnSettings {
        seconds: args.seconds,
        hold: HoldProtocol {
            seconds: args.hold_seconds,
            start_m: args.hold_start,
        },
        resolution: args.figures.resolution()?,
        // Ctrl-C or SIGTERM ends the learning early; what was learned is written.
        stop: Some(super::signals::stop_flag()?),
    };
    if args.seeds > 1 {
        let seeds: Vec<u64> = (args.seed..=last_seed).collect();
        let learned = args.shard.map_or(seeds.len(), |s| s.runs_in(seeds.len()));
        let progress = if args.quiet {
            Progress::hidden()
        } else {
            Progress::single("learn", learned as u64 * args.seconds.ceil() as u64)
        };
        let studied = study(
            &config, &dp, &reference, &settings, &seeds, &out, args.shard, &progress,
        )?;
        let Some(report) = studied else {
            let shard = args.shard.map(|s| s.to_string()).unwrap_or_default();
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({
                        "out": out,
                        "shard": shard,
                        "seeds_learned": learned,
                    }))?
                );
            } else {
                println!(
                    "learned slice {shard} ({learned} of the {} seeds) into {}; put the slices together with `blimp experiment merge DIR... --out DIR`",
                    seeds.len(),
                    out.display()
                );
            }
            return Ok(super::signals::exit_code());
        };
        if args.json {
            println!("{}", serde_json::to_string_pretty(&report)?);
        } else {
            print_study(&report, &out);
        }
        return Ok(super::signals::exit_code());
    }
    let summary = if args.quiet {
        learn(
            &config,
            &dp,
            &reference,
            &settings,
            args.seed,
            &out,
            &mut [],
        )?
    } else if args.tui {
        let title = format!("blimp learn, seed {}", args.seed);
        let mut view = blimp_view::LiveView::start(title, config.flight.target_m)?;
        let watchers: &mut [&mut dyn FlightObserver] = &mut [&mut view];
        learn(
            &config, &dp, &reference, &settings, args.seed, &out, watchers,
        )?
        // The view leaves the terminal when dropped, before the summary is printed.
    } else {
        let mut bar = DetailedBar::new(args.seconds);
        let summary = learn(
            &config,
            &dp,
            &reference,
            &settings,
            args.seed,
            &out,
            &mut [&mut bar],
        )?;
        bar.finish();
        summary
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_summary(&summary, &out);
    }
    Ok(super::signals::exit_code())
}

/// A seed study for people: the medians, then a line per seed.
fn print_study(report: &SeedStudy, out: &std::path::Path) {
    let n = report.per_seed.len();
    println!(
        "learned {:.0} s on {n} seeds: hold ratio to PD^2-T_2 median {:.2} (worst {:.2}, {}/{n} within 1.2x), to the DP median {:.2}; hold RMS median {:.3} m, {:.3} m after 60 s (PD^2-T_2 {:.3} / {:.3} m); {} collisions learning, {} holding; wrote {}",
        report.seconds,
        report.median_hold_ratio_to_pd2t2,
        report.worst_hold_ratio_to_pd2t2,
        report.seeds_within_1_2x,
        report.median_hold_ratio_to_dp,
        report.median_hold_rms_error_m,
        report.median_hold_settled_rms_error_m,
        report.median_pd2t2_hold_rms_error_m,
        report.median_pd2t2_hold_settled_rms_error_m,
        report.collisions_learning,
        report.collisions_hold,
        out.join("seeds.json").display()
    );
    for s in &report.per_seed {
        println!(
            "  seed {}: ratio {:.2} to PD^2-T_2, {:.2} to the DP; hold RMS {:.3} m ({:.3} m after 60 s); {} + {} collisions",
            s.seed,
            s.hold_ratio_to_pd2t2,
            s.hold_ratio_to_dp,
            s.hold_rms_error_m,
            s.hold_settled_rms_error_m,
            s.collisions,
            s.hold_collisions
        );
    }
}

fn print_summary(summary: &LearnSummary, out: &std::path::Path) {
    if summary.interrupted {
        println!(
            "stopped after learning {:.0} s (seed {}): {} samples, {} collisions, policy error vs DP {:.1}; no hold flown; wrote the model, trace and policy to {}",
            summary.seconds,
            summary.seed,
            summary.samples,
            summary.collisions,
            summary.policy_error_vs_dp,
            out.display()
        );
        return;
    }
    println!(
        "learned {:.0} s (seed {}): {} samples, {} collisions, policy error vs DP {:.1}; hold RMS {:.3} m vs PD^2-T_2 {:.3} m ({:.2}x) and DP {:.3} m ({:.2}x), {} hold collisions; decision p99 {:.2} ms; wrote {}",
        summary.seconds,
        summary.seed,
        summary.samples,
        summary.collisions,
        summary.policy_error_vs_dp,
        summary.hold_rms_error_m,
        summary.pd2t2_hold_rms_error_m,
        summary.hold_ratio_to_pd2t2,
        summary.dp_hold_rms_error_m,
        summary.hold_ratio_to_dp,
        summary.hold_collisions,
        summary.decision_p99_ms,
        out.display()
    );
}
