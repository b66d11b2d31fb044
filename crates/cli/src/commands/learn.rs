//! `blimp learn`: the main job. The run itself is `blimp_session::learn`
//! (one seed) or `blimp_experiments::study` (many); this checks the flags,
//! picks the progress display and prints the summary.

use std::process::ExitCode;

use blimp_baseline::dp_reference;
use blimp_experiments::progress::{DetailedBar, Progress};
use blimp_experiments::study::{study, StudySlice};
use blimp_flight::FlightObserver;
use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use blimp_session::learn::{learn, LearnSettings};
use blimp_session::settings::{seed_range, SettingsError};
use blimp_session::{HoldProgress, HoldProtocol};

use crate::cli::LearnArgs;

pub fn run(args: &LearnArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let hold = HoldProtocol {
        seconds: args.hold_seconds,
        start_m: args.hold_start,
    };
    LearnSettings::check_times(args.seconds, hold)?;
    if let (Some(shard), 1) = (args.shard, args.seeds) {
        return crate::exit::usage(format!(
            "--shard {shard} cuts a study over seeds into slices: give --seeds K (K > 1) too"
        ));
    }
    let seeds = seed_range(args.seed, args.seeds, "--seeds")?;
    if args.tui && args.seeds > 1 {
        return crate::exit::usage(format!(
            "--tui shows one learning run; --seeds {} learns {} in parallel (drop --tui: a progress bar counts them)",
            args.seeds, args.seeds
        ));
    }
    // The hold's start is a flag: checked before the DP is solved.
    config.starting_at(args.hold_start, None).map_err(|e| {
        SettingsError::new(format!(
            "--hold-start {}: {}",
            args.hold_start,
            blimp_core::error_chain(&e)
        ))
    })?;
    let mut folder = super::run_folder("learn", &args.output, Some(&config))?;
    let out = folder.path().to_path_buf();
    let dp = {
        let _shown = (!args.quiet).then(|| {
            blimp_experiments::progress::Spinner::start(&format!(
                "DP baseline (the learning curve's yardstick; solved once, then cached in {})",
                args.cache.display()
            ))
        });
        std::sync::Arc::new(dp_policy(&config, &args.cache)?)
    };
    let reference = dp_reference(&dp);
    // Learning starts: from here the folder holds its logs and results,
    // whatever happens next.
    folder.keep();
    let settings = LearnSettings {
        seconds: args.seconds,
        hold,
        resolution: args.figures.resolution()?,
        // Ctrl-C or SIGTERM ends the learning early; what was learned is written.
        stop: Some(super::signals::stop_flag()?),
        hold_progress: None,
    };
    if args.seeds > 1 {
        let seeds: Vec<u64> = seeds.collect();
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
            let slice = StudySlice {
                out: out.clone(),
                seeds_learned: learned,
                shard: args.shard.map(|s| s.to_string()).unwrap_or_default(),
                seeds: seeds.len(),
            };
            super::print_result(args.json, &slice, |s| s.to_string())?;
            return Ok(super::signals::exit_code());
        };
        super::print_result(args.json, &report, |r| r.describe(&out))?;
        return Ok(super::signals::exit_code());
    }
    // One watcher at most: the live view, a progress bar, or none. The
    // view leaves the terminal when dropped, before the summary is printed.
    let mut view = None;
    let mut bar = None;
    let mut holds = None;
    let watcher: Option<&mut dyn FlightObserver> = if args.quiet {
        None
    } else if args.tui {
        let title = format!("blimp learn, seed {}", args.seed);
        let target_m = config.flight.target_m;
        Some(view.insert(blimp_view::LiveView::start(title, target_m)?))
    } else {
        let bar = bar.insert(DetailedBar::new(args.seconds));
        holds = Some(bar.holds(args.hold_seconds));
        Some(bar)
    };
    let settings = LearnSettings {
        hold_progress: holds.map(|h| std::sync::Arc::new(h) as std::sync::Arc<dyn HoldProgress>),
        ..settings
    };
    let watchers: &mut [&mut dyn FlightObserver] = match watcher {
        Some(w) => &mut [w],
        None => &mut [],
    };
    let summary = learn(
        &config, &dp, &reference, &settings, args.seed, &out, watchers,
    )?;
    drop(view);
    if let Some(bar) = bar {
        bar.finish();
    }
    super::print_result(args.json, &summary, |s| s.describe(&out))?;
    Ok(super::signals::exit_code())
}
