//! The logs a flight writes as it goes, a line at a time: `readings.csv`
//! (every reading as it arrived), `trace.csv` (every decision),
//! `events.jsonl` (the link lost and back, checkpoints, learning done, each
//! hyperparameter fit, the start and the end) and `scalars.csv` (reward,
//! exploration, samples and the fitted numbers at every decision of a
//! learner). What a drone flier expects of a telemetry log: after a crash
//! or a `kill -9` the files hold every whole line up to the last flush,
//! at most [`FLUSH_EVERY`] of wall time before it.
//!
//! A log that cannot be written (a full disk) stops being written and is
//! named in [`LiveLogs::finish`]; the flight goes on: losing a log must
//! never cost the blimp its controller.

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use blimp_core::{Decision, Event, StateEstimate, TrueState};
use blimp_flight::{DecisionEvent, FlightObserver, ObserverError, TickRecord};

/// The longest wall time a written line waits in memory. Every line is
/// handed to the kernel whole, so a killed process leaves whole lines.
pub const FLUSH_EVERY: Duration = Duration::from_millis(200);

/// The columns of `trace.csv` with a true state (the simulator).
pub const TRACE_WITH_TRUTH: [&str; 10] = [
    "t_s",
    "true_height_m",
    "true_velocity_mps",
    "est_height_m",
    "est_velocity_mps",
    "d_m",
    "action",
    "epsilon",
    "random",
    "samples",
];
/// The columns of `trace.csv` without one (a gondola).
pub const TRACE_WITHOUT_TRUTH: [&str; 7] = [
    "t_s", "d_m", "v_mps", "action", "epsilon", "random", "samples",
];
/// The columns of `readings.csv`.
pub const READINGS: [&str; 5] = ["vehicle_t_s", "flight_t_s", "range_m", "echo", "outcome"];

/// Whether the flight logged in `dir` heard its blimp: `readings.csv`
/// holds a reading (its first line is the header). A flight that never
/// did (no hello) has nothing worth keeping.
pub fn logged_a_reading(dir: &Path) -> bool {
    use std::io::BufRead as _;
    File::open(dir.join("readings.csv"))
        .map(|f| std::io::BufReader::new(f).lines().nth(1).is_some())
        .unwrap_or(false)
}

/// One file written a line at a time.
struct LineFile {
    name: &'static str,
    writer: Option<BufWriter<File>>,
    error: Option<std::io::Error>,
}

/// A log that could not be written whole: its name and the first error.
#[derive(Debug)]
pub struct LogIncomplete {
    /// The file's name in the run folder (`trace.csv`).
    pub name: &'static str,
    /// Why (its kind decides the exit code: a full disk is an I/O error).
    pub error: std::io::Error,
}

impl LineFile {
    /// `dir/name`, created (truncated) with `header` as its first line.
    fn create(dir: &Path, name: &'static str, header: Option<String>) -> LineFile {
        let path: PathBuf = dir.join(name);
        let mut file = match File::create(&path) {
            Ok(f) => LineFile {
                name,
                writer: Some(BufWriter::new(f)),
                error: None,
            },
            Err(e) => LineFile {
                name,
                writer: None,
                error: Some(e),
            },
        };
        if let Some(header) = header {
            file.line(&header);
        }
        file
    }

    fn line(&mut self, text: &str) {
        let Some(w) = self.writer.as_mut() else {
            return;
        };
        if let Err(e) = w
            .write_all(text.as_bytes())
            .and_then(|()| w.write_all(b"\n"))
        {
            self.fail(e);
        }
    }

    fn flush(&mut self) {
        if let Some(Err(e)) = self.writer.as_mut().map(BufWriter::flush) {
            self.fail(e);
        }
    }

    fn fail(&mut self, e: std::io::Error) {
        self.writer = None;
        self.error.get_or_insert(e);
    }

    /// Flush and sync; why the file is incomplete, if it is.
    fn finish(&mut self) -> Option<LogIncomplete> {
        self.flush();
        if let Some(Err(e)) = self.writer.as_mut().map(|w| w.get_ref().sync_data()) {
            self.fail(e);
        }
        self.writer = None;
        self.error.take().map(|error| LogIncomplete {
            name: self.name,
            error,
        })
    }
}

/// A number as the CSV logs write it (Rust's shortest round-trip form),
/// empty when unknown.
fn field(value: Option<f64>) -> String {
    value.map_or(String::new(), |v| v.to_string())
}

/// The streamed logs of one flight, an observer of its loop.
pub struct LiveLogs {
    readings: LineFile,
    trace: LineFile,
    events: LineFile,
    scalars: Option<LineFile>,
    dir: PathBuf,
    with_truth: bool,
    learner: bool,
    last_tick: Option<(Option<TrueState>, StateEstimate)>,
    events_logged: usize,
    fitted: Vec<(&'static str, f64)>,
    last_flush: Instant,
    t_s: f64,
}

impl LiveLogs {
    /// Logs in `dir` (which exists): `with_truth` for a flight whose
    /// environment knows its true state (the simulator), which `trace.csv`
    /// then carries; `learner` for a learner's flight, whose trace holds
    /// the decisions it reports (a fixed controller's, every command).
    /// `about` is the first event's description of the flight (what
    /// flies, where).
    pub fn create(dir: &Path, with_truth: bool, learner: bool, about: &str) -> LiveLogs {
        let trace_header = if with_truth {
            TRACE_WITH_TRUTH.join(",")
        } else {
            TRACE_WITHOUT_TRUTH.join(",")
        };
        let mut logs = LiveLogs {
            readings: LineFile::create(dir, "readings.csv", Some(READINGS.join(","))),
            trace: LineFile::create(dir, "trace.csv", Some(trace_header)),
            events: LineFile::create(dir, "events.jsonl", None),
            scalars: None,
            dir: dir.to_path_buf(),
            with_truth,
            learner,
            last_tick: None,
            events_logged: 0,
            fitted: Vec::new(),
            last_flush: Instant::now(),
            t_s: 0.0,
        };
        logs.event(
            0.0,
            "flight_started",
            serde_json::json!({ "about": about, "made_by": blimp_core::provenance::MadeBy::this_build() }),
        );
        logs
    }

    /// One line of `events.jsonl`: `{"t_s", "event", ...details}`.
    fn event(&mut self, t_s: f64, name: &str, details: serde_json::Value) {
        let mut line = serde_json::Map::new();
        line.insert("t_s".into(), serde_json::json!(t_s));
        line.insert("event".into(), name.into());
        if let serde_json::Value::Object(more) = details {
            line.extend(more);
        }
        self.events
            .line(&serde_json::Value::Object(line).to_string());
    }

    fn controller_event(&mut self, e: &Event) {
        let severity = match e.severity() {
            blimp_core::Severity::Warning => "warning",
            blimp_core::Severity::Notice => "notice",
        };
        self.event(
            e.t_s,
            e.kind.code(),
            serde_json::json!({ "severity": severity, "text": e.kind.to_string() }),
        );
    }

    fn trace_row(&mut self, t_s: f64, state: [f64; 2], decision: Option<&Decision>, command: f64) {
        let done = [
            decision.map_or(command, |d| d.action).to_string(),
            field(decision.map(|d| d.epsilon)),
            decision.map_or(String::new(), |d| u8::from(d.random).to_string()),
            decision.map_or(String::new(), |d| d.samples.to_string()),
        ];
        let row: Vec<String> = if self.with_truth {
            let truth = self.last_tick.and_then(|(t, _)| t);
            let estimate = self.last_tick.map(|(_, e)| e);
            [
                t_s.to_string(),
                field(truth.map(|t| t.height_m)),
                field(truth.map(|t| t.velocity_mps)),
                field(estimate.map(|e| e.height_m)),
                field(estimate.map(|e| e.velocity_mps)),
                state[0].to_string(),
            ]
            .into_iter()
            .chain(done)
            .collect()
        } else {
            [t_s.to_string(), state[0].to_string(), state[1].to_string()]
                .into_iter()
                .chain(done)
                .collect()
        };
        self.trace.line(&row.join(","));
    }

    fn scalars_row(&mut self, d: &Decision, fitted: &[(&'static str, f64)]) {
        let scalars = self.scalars.get_or_insert_with(|| {
            let header = ["t_s", "reward", "action", "epsilon", "samples"]
                .into_iter()
                .chain(fitted.iter().map(|(name, _)| *name))
                .collect::<Vec<_>>()
                .join(",");
            LineFile::create(&self.dir, "scalars.csv", Some(header))
        });
        let row: Vec<String> = [
            d.t_s.to_string(),
            (-d.state[0].abs()).to_string(),
            d.action.to_string(),
            d.epsilon.to_string(),
            d.samples.to_string(),
        ]
        .into_iter()
        .chain(fitted.iter().map(|(_, v)| v.to_string()))
        .collect();
        scalars.line(&row.join(","));
    }

    fn flush_if_due(&mut self) {
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush();
        }
    }

    fn flush(&mut self) {
        self.readings.flush();
        self.trace.flush();
        self.events.flush();
        if let Some(s) = self.scalars.as_mut() {
            s.flush();
        }
        self.last_flush = Instant::now();
    }

    /// The flight is over, by `failure` if one ended it, else finished or
    /// `stopped` by a signal: the last event, every file flushed and
    /// synced. The logs that are incomplete, and why.
    pub fn finish(
        &mut self,
        failure: Option<&dyn std::error::Error>,
        stopped: bool,
    ) -> Vec<LogIncomplete> {
        let why = match failure {
            Some(e) => format!("failed: {}", blimp_core::error_chain(e)),
            None if stopped => "stopped by a signal".to_string(),
            None => "finished".to_string(),
        };
        let t_s = self.t_s;
        self.event(t_s, "flight_ended", serde_json::json!({ "why": why }));
        let mut incomplete: Vec<LogIncomplete> = [
            self.readings.finish(),
            self.trace.finish(),
            self.events.finish(),
        ]
        .into_iter()
        .flatten()
        .collect();
        incomplete.extend(self.scalars.as_mut().and_then(LineFile::finish));
        incomplete
    }
}

impl FlightObserver for LiveLogs {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        self.t_s = record.t_s;
        for (reading, outcome) in &record.readings {
            let row = [
                reading.t_s.to_string(),
                record.t_s.to_string(),
                field(reading.range_m),
                u8::from(reading.range_m.is_some()).to_string(),
                outcome.name().to_string(),
            ];
            self.readings.line(&row.join(","));
        }
        self.last_tick = Some((record.truth, record.estimate));
        self.flush_if_due();
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        let estimate = event.estimate;
        let state = [estimate.height_m - event.target_m, estimate.velocity_mps];
        match event.decision.as_ref() {
            Some(d) => self.trace_row(d.t_s, d.state, Some(d), event.command),
            // A learner's trace is of its decisions (none while a
            // supervisor holds the failsafe); a fixed controller reports
            // none, and its trace is of every command it chose.
            None if !self.learner => self.trace_row(estimate.t_s, state, None, event.command),
            None => {}
        }
        let events = event.controller.events();
        for e in events.get(self.events_logged..).unwrap_or_default() {
            self.controller_event(e);
        }
        self.events_logged = events.len();
        let fitted = event.controller.fitted_numbers();
        if fitted != self.fitted && !fitted.is_empty() {
            let values: serde_json::Map<String, serde_json::Value> = fitted
                .iter()
                .map(|(name, v)| ((*name).to_string(), serde_json::json!(v)))
                .collect();
            // The first numbers are the prior's, not a fit's.
            let name = if self.fitted.is_empty() {
                "hyperparameters"
            } else {
                "fit"
            };
            self.event(estimate.t_s, name, serde_json::json!({ "values": values }));
            self.fitted.clone_from(&fitted);
        }
        if let Some(d) = event.decision.as_ref() {
            self.scalars_row(d, &fitted);
        }
        Ok(())
    }
}
