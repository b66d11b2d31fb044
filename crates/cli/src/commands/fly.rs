//! `blimp fly`: flags -> `blimp_session::fly` -> the summary. The flight
//! (the link failsafe, the pilot, checkpoints, resuming, the files) is the
//! session's; this reads the key, makes the output folder, shows the
//! pilot's events or the live view, and prints.

use std::process::ExitCode;
use std::sync::Arc;

use blimp_flight::{DecisionEvent, FlightObserver, ObserverError, TickRecord};
use blimp_link::AnyAddress;
use blimp_session::config::Config;
use blimp_session::fly::{FlyOutputs, FlySettings, Prepared};

use super::signals::stop_flag;
use crate::cli::FlyArgs;

/// What the pilot (or the failsafe) notes, printed as it happens.
struct EventLines {
    printed: usize,
}

impl FlightObserver for EventLines {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        for e in &event.controller.events()[self.printed..] {
            super::note(format_args!("[{:7.1} s] {}", e.t_s, e.kind));
        }
        self.printed = event.controller.events().len();
        Ok(())
    }
}

pub fn run(args: &FlyArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let settings = FlySettings {
        link: args.link.clone(),
        controller: args.controller.clone(),
        seconds: args.seconds,
        hold_seconds: args.hold_seconds,
        checkpoint_every_s: args.checkpoint_every,
        link_timeout_s: args.link_timeout,
        speed: args.speed,
        seed: args.seed,
        resume: args.resume.clone(),
        cache_dir: args.cache.clone(),
    }
    .check()?;
    let prepared = settings.prepare(&config)?;
    if let Prepared::Learner {
        resumed_from: Some(from),
        ..
    } = &prepared
    {
        super::note(format_args!(
            "resuming from {}: {} samples, {:.0} s learned, {} returns",
            from.dir, from.samples, from.learning_s, from.returns
        ));
    }
    let resolution = args.figures.resolution()?;
    let mavlink = matches!(settings.address, AnyAddress::Mavlink(_));
    let key = super::keys::link_key(&args.key, "fly", mavlink)?;
    let mut folder = super::run_folder("fly", &args.output, Some(&config))?;
    let out = folder.path().to_path_buf();
    let stop = stop_flag()?;
    let mut vehicle = settings.open_link(
        &config,
        key,
        args.key.key_file.as_deref(),
        Some(&out),
        Arc::clone(&stop),
    )?;
    // The live view is the learner's; a fixed controller's flight prints lines.
    let tui = args.tui && matches!(prepared, Prepared::Learner { .. });
    if !(args.quiet || tui) {
        super::note(format_args!("{}", settings.describe(&prepared, &out)));
    }
    let mut view = if tui {
        let title = format!("blimp fly {}", settings.address);
        Some(blimp_view::LiveView::start(title, config.flight.target_m)?)
    } else {
        None
    };
    let mut lines = EventLines { printed: 0 };
    let outputs = FlyOutputs { out, resolution };
    let flown = {
        let mut watchers: Vec<&mut dyn FlightObserver> = Vec::new();
        match view.as_mut() {
            Some(view) => watchers.push(view),
            None if !args.quiet => watchers.push(&mut lines),
            None => {}
        }
        blimp_session::fly(
            &config,
            &settings,
            prepared,
            &mut vehicle,
            &outputs,
            &stop,
            &mut watchers,
        )
    };
    // Leave the live view before anything is printed.
    drop(view);
    // A flight that heard its blimp keeps its folder (the logs, a
    // checkpoint), whatever happened next; one that never started (no
    // hello) leaves nothing behind.
    if flown.result.is_ok() || blimp_session::live_log::logged_a_reading(&outputs.out) {
        folder.keep();
    }
    if let Some(e) = flown.failsafe_not_sent {
        super::note(format_args!(
            "warning: the final failsafe command could not be sent: {e}"
        ));
    }
    let summary = flown.result?;
    if args.json {
        super::say(format_args!("{}", summary.to_json()?))?;
    } else {
        super::say(format_args!("{summary}; wrote {}", outputs.out.display()))?;
    }
    Ok(super::signals::exit_code())
}
