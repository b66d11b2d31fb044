//! Progress as observers of the flight loop: they read the decisions the
//! loop carries and never touch the learner. On a terminal, bars; in a
//! batch log (stderr not a terminal, where a bar draws nothing), a line
//! every [`LOG_EVERY_S`] seconds or [`LOG_EVERY_PERCENT`] percent.

use std::collections::VecDeque;
use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use blimp_flight::{DecisionEvent, FlightObserver, ObserverError, TickRecord};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// Longest silence of a batch log while work goes on, seconds (often
/// enough to see a job is alive, rare enough to keep a day's log short).
pub const LOG_EVERY_S: u64 = 30;
/// A batch log line also at every this many percent of the work.
pub const LOG_EVERY_PERCENT: u64 = 10;

/// Whether progress goes to a person (bars) or to a log (lines).
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// Print a line above the bars on a terminal, or as a log line.
pub fn say(bars: &MultiProgress, line: String) {
    if stderr_is_terminal() {
        // A terminal that went away takes the line with it: nothing to do.
        let _ = bars.println(line);
    } else {
        eprintln!("{line}");
    }
}

/// What a batch log's lines are made of.
#[derive(Debug)]
struct LogLines {
    name: String,
    started: Instant,
    runs: AtomicUsize,
    runs_done: AtomicUsize,
    /// When the last line was printed and the percent it showed.
    last: Mutex<(Instant, u64)>,
}

impl LogLines {
    fn line(&self, position: u64, length: u64) -> String {
        let elapsed = self.started.elapsed();
        let share = if length == 0 {
            1.0
        } else {
            position.min(length) as f64 / length as f64
        };
        let left = if share > 0.0 {
            format!(
                "about {} left",
                clock(elapsed.as_secs_f64() * (1.0 - share) / share)
            )
        } else {
            "time left unknown".to_string()
        };
        let runs = match self.runs.load(Ordering::Relaxed) {
            0 => String::new(),
            total => format!(
                "{}/{total} runs done, ",
                self.runs_done.load(Ordering::Relaxed)
            ),
        };
        format!(
            "{}: {runs}{:.0}% of {length} simulated s, {} elapsed, {left}",
            self.name,
            100.0 * share,
            clock(elapsed.as_secs_f64())
        )
    }

    fn maybe_print(&self, position: u64, length: u64, force: bool) {
        let percent = (position.min(length) * 100)
            .checked_div(length)
            .unwrap_or(100);
        // Every decision of every run passes here: a run that finds the
        // lock taken skips (another is printing), only the last line waits.
        let last = if force {
            self.last.lock().ok()
        } else {
            self.last.try_lock().ok()
        };
        let Some(mut last) = last else {
            return;
        };
        let due = last.0.elapsed() >= Duration::from_secs(LOG_EVERY_S)
            || percent >= last.1 + LOG_EVERY_PERCENT;
        if force || due {
            eprintln!("{}", self.line(position, length));
            *last = (Instant::now(), percent - percent % LOG_EVERY_PERCENT);
        }
    }
}

/// `1 h 02 m`, `3 m 05 s`, `12 s`.
fn clock(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} m {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} m", s / 3600, (s % 3600) / 60),
    }
}

/// Progress of one experiment over many runs, in simulated seconds: a
/// bar on a terminal, log lines otherwise, nothing when quiet. Clones
/// share the count.
#[derive(Debug, Clone)]
pub struct Progress {
    bar: ProgressBar,
    log: Option<Arc<LogLines>>,
}

impl Progress {
    /// Nothing shown.
    pub fn hidden() -> Progress {
        Progress {
            bar: ProgressBar::hidden(),
            log: None,
        }
    }

    /// Progress over `total` simulated seconds named `name`: a bar in
    /// `bars` on a terminal, or log lines.
    pub fn new(bars: &MultiProgress, name: &str, total: u64) -> Progress {
        if !stderr_is_terminal() {
            let bar = ProgressBar::hidden();
            bar.set_length(total);
            return Progress {
                bar,
                log: Some(Arc::new(LogLines {
                    name: name.to_owned(),
                    started: Instant::now(),
                    runs: AtomicUsize::new(0),
                    runs_done: AtomicUsize::new(0),
                    last: Mutex::new((Instant::now(), 0)),
                })),
            };
        }
        let bar = bars.add(ProgressBar::new(total));
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:>5} {bar:30} {percent:>3}% {elapsed:>4} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_prefix(name.to_string());
        Progress { bar, log: None }
    }

    /// Progress of its own, not drawn beside other bars.
    pub fn single(name: &str, total: u64) -> Progress {
        Progress::new(&MultiProgress::new(), name, total)
    }

    /// `seconds` more simulated.
    pub fn inc(&self, seconds: u64) {
        self.bar.inc(seconds);
        if let Some(log) = &self.log {
            log.maybe_print(self.bar.position(), self.bar.length().unwrap_or(0), false);
        }
    }

    /// The log lines count `runs` runs from now on.
    pub fn expect_runs(&self, runs: usize) {
        if let Some(log) = &self.log {
            log.runs.store(runs, Ordering::Relaxed);
        }
    }

    /// One run finished.
    pub fn run_done(&self) {
        if let Some(log) = &self.log {
            log.runs_done.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The work is done: the bar stays at its end, the log says so.
    pub fn finish(&self) {
        self.bar.finish();
        if let Some(log) = &self.log {
            log.maybe_print(self.bar.position(), self.bar.length().unwrap_or(0), true);
        }
    }
}

/// Advances progress shared by many runs by the simulated seconds of every
/// decision: whole seconds, the fractions of a period below 1 s carried over
/// (a 0.5 s period advances a second every two decisions).
pub struct SharedBar {
    progress: Progress,
    carried_s: f64,
}

impl SharedBar {
    /// One run's view of `progress`.
    pub fn new(progress: Progress) -> SharedBar {
        SharedBar {
            progress,
            carried_s: 0.0,
        }
    }

    /// `period_s` more simulated; returns the whole seconds counted.
    fn advance(&mut self, period_s: f64) -> u64 {
        self.carried_s += period_s.max(0.0);
        let whole = self.carried_s.floor();
        self.carried_s -= whole;
        whole as u64
    }
}

impl FlightObserver for SharedBar {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        if event.decision.is_some() {
            let seconds = self.advance(event.controller.period_s());
            if seconds > 0 {
                self.progress.inc(seconds);
            }
        }
        Ok(())
    }
}

/// One run's own bar: simulated time, epsilon, samples, |d| and the RMS of
/// `d` over the last 60 decisions.
pub struct DetailedBar {
    bar: ProgressBar,
    recent_sq: VecDeque<f64>,
    /// In a batch log: when learning started and the last line was printed.
    log: Option<(Instant, Instant)>,
    /// Set when the holds took the bar over (see [`DetailedBar::holds`]).
    holds_began: Arc<std::sync::atomic::AtomicBool>,
}

impl DetailedBar {
    /// A bar over `seconds` of simulated time.
    pub fn new(seconds: f64) -> DetailedBar {
        let bar = ProgressBar::new(seconds as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos:>5}/{len} s  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let log = (!stderr_is_terminal()).then(|| (Instant::now(), Instant::now()));
        DetailedBar {
            bar,
            recent_sq: VecDeque::new(),
            log,
            holds_began: Arc::new(std::sync::atomic::AtomicBool::new(false)),
        }
    }

    /// The holds after this run's learning on the same bar: it turns into
    /// their bar (three flights of `hold_s` each) when the first begins.
    pub fn holds(&self, hold_s: f64) -> HoldBar {
        HoldBar {
            bar: self.bar.clone(),
            learning_log: self.log.map(|(started, _)| started),
            hold_s,
            flights: Mutex::new(Vec::new()),
            began: Arc::clone(&self.holds_began),
        }
    }

    /// Leave the bar where the run ended (an interrupted run short of its
    /// length; a log says where too).
    pub fn finish(&self) {
        self.bar.abandon();
        if let Some((started, _)) = self.log {
            if self.holds_began.load(Ordering::Relaxed) {
                // The learning's last line was printed when the holds began.
                eprintln!(
                    "holds done, {} after learning began",
                    clock(started.elapsed().as_secs_f64())
                );
            } else {
                eprintln!("{}", self.log_line(started));
            }
        }
    }

    fn log_line(&self, started: Instant) -> String {
        learning_line(&self.bar, started)
    }
}

impl FlightObserver for DetailedBar {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        let Some(d) = event.decision else {
            return Ok(());
        };
        let offset = d.state[0];
        self.recent_sq.push_back(offset * offset);
        if self.recent_sq.len() > 60 {
            self.recent_sq.pop_front();
        }
        let rms = (self.recent_sq.iter().sum::<f64>() / self.recent_sq.len() as f64).sqrt();
        self.bar.set_position(d.t_s as u64);
        self.bar.set_message(format!(
            "eps {:.2}  samples {:4}  |d| {:.2} m  rms(60 s) {:.2} m",
            d.epsilon,
            d.samples,
            offset.abs(),
            rms
        ));
        if let Some((started, last)) = self.log {
            if last.elapsed() >= Duration::from_secs(LOG_EVERY_S) {
                self.log = Some((started, Instant::now()));
                eprintln!("{}", self.log_line(started));
            }
        }
        Ok(())
    }
}

/// The holds after learning (the learned policy, PD^2-T_2 and the DP on
/// the same disturbances, one after the other), on the learning run's bar;
/// in a batch log, a line as each begins.
#[derive(Debug)]
pub struct HoldBar {
    bar: ProgressBar,
    /// In a batch log: when the learning began.
    learning_log: Option<Instant>,
    hold_s: f64,
    /// The flights begun, in order.
    flights: Mutex<Vec<&'static str>>,
    /// Told to the learning's bar, which then ends with the holds' line.
    began: Arc<std::sync::atomic::AtomicBool>,
}

/// The holds flown after learning: the learned policy, PD^2-T_2, the DP.
const HOLDS: u64 = 3;

/// A batch log's line of a learning run on `bar`: percent, simulated
/// seconds, time elapsed since `started` and left, the bar's message.
fn learning_line(bar: &ProgressBar, started: Instant) -> String {
    let (position, length) = (bar.position(), bar.length().unwrap_or(0));
    let share = if length == 0 {
        1.0
    } else {
        position.min(length) as f64 / length as f64
    };
    let elapsed = started.elapsed().as_secs_f64();
    let left = if share > 0.0 {
        format!("about {} left", clock(elapsed * (1.0 - share) / share))
    } else {
        "time left unknown".to_string()
    };
    format!(
        "learn: {:.0}% of {length} simulated s ({position} s), {} elapsed, {left}; {}",
        100.0 * share,
        clock(elapsed),
        bar.message()
    )
}

impl blimp_session::HoldProgress for HoldBar {
    fn holding(&self, which: &'static str, t_s: f64, _seconds: f64) {
        let Ok(mut flights) = self.flights.lock() else {
            return;
        };
        if !flights.contains(&which) {
            flights.push(which);
            if flights.len() == 1 {
                // Where the learning ended, before the bar becomes the holds'.
                if let Some(started) = self.learning_log {
                    eprintln!("{}", learning_line(&self.bar, started));
                }
                self.began.store(true, Ordering::Relaxed);
                self.bar.set_length(HOLDS * self.hold_s as u64);
                self.bar.set_position(0);
            }
            if self.learning_log.is_some() {
                eprintln!("hold {}/{HOLDS}: {which}, {} s", flights.len(), self.hold_s);
            }
        }
        let done = (flights.len() as u64 - 1) * self.hold_s as u64;
        self.bar.set_position(done + t_s as u64);
        self.bar.set_message(format!(
            "hold {}/{HOLDS}: {which} (the same disturbances for each)",
            flights.len()
        ));
    }
}

/// A wait with no count to show (the DP solve: seconds, once per
/// configuration), as a ticking spinner on a terminal and one log line
/// otherwise; it goes when dropped, saying how long it took.
pub struct Spinner {
    bar: Option<ProgressBar>,
    what: String,
    started: Instant,
}

impl Spinner {
    /// Show `what` (a terminal's spinner, a batch log's line).
    pub fn start(what: &str) -> Spinner {
        let bar = if stderr_is_terminal() {
            let bar = ProgressBar::new_spinner();
            bar.set_message(what.to_string());
            bar.enable_steady_tick(Duration::from_millis(120));
            Some(bar)
        } else {
            eprintln!("{what}");
            None
        };
        Spinner {
            bar,
            what: what.to_string(),
            started: Instant::now(),
        }
    }
}

impl Drop for Spinner {
    fn drop(&mut self) {
        let took = clock(self.started.elapsed().as_secs_f64());
        match self.bar.take() {
            Some(bar) => bar.finish_with_message(format!("{} ({took})", self.what)),
            None => eprintln!("{}: done in {took}", self.what),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shared_bar_counts_simulated_seconds_of_any_period() {
        let mut half = SharedBar::new(Progress::hidden());
        let counted: u64 = (0..600).map(|_| half.advance(0.5)).sum();
        assert_eq!(counted, 300, "600 decisions of 0.5 s");
        let mut paper = SharedBar::new(Progress::hidden());
        let counted: u64 = (0..300).map(|_| paper.advance(1.0)).sum();
        assert_eq!(counted, 300);
        let mut slow = SharedBar::new(Progress::hidden());
        assert_eq!(slow.advance(2.5) + slow.advance(2.5), 5);
    }

    #[test]
    fn durations_read_as_a_clock() {
        assert_eq!(clock(0.4), "0 s");
        assert_eq!(clock(59.4), "59 s");
        assert_eq!(clock(185.0), "3 m 05 s");
        assert_eq!(clock(3_725.0), "1 h 02 m");
        assert_eq!(clock(-3.0), "0 s");
    }

    #[test]
    fn a_log_line_says_runs_done_share_elapsed_and_time_left() {
        let log = LogLines {
            name: "fig2".into(),
            started: Instant::now(),
            runs: AtomicUsize::new(10),
            runs_done: AtomicUsize::new(3),
            last: Mutex::new((Instant::now(), 0)),
        };
        let line = log.line(250, 1000);
        assert!(
            line.starts_with("fig2: 3/10 runs done, 25% of 1000 simulated s, 0 s elapsed, about "),
            "{line}"
        );
        assert!(log.line(0, 1000).ends_with("time left unknown"));
        // Without a run count (an experiment that does not count runs) the
        // line leaves it out.
        log.runs.store(0, Ordering::Relaxed);
        assert!(log
            .line(1000, 1000)
            .starts_with("fig2: 100% of 1000 simulated s"));
    }
}
