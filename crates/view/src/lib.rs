//! # blimp-view: the live terminal view of a flight
//!
//! What `blimp fly --tui` and `blimp learn --tui` show: altitude and target
//! over the last minutes, the learner's numbers, link quality, and the
//! current greedy policy as a small heatmap. Fits a plain 80x24 terminal.
//! Raw mode is not used, so Ctrl-C still stops the flight.
//!
//! [`LiveView`] is an observer of the flight loop: everything it shows comes
//! from the decisions, the controller's read-only view and the env's health
//! the loop hands to observers. [`draw`] renders a [`LiveState`] on any
//! ratatui backend, so it is tested on a `TestBackend`.
//!
//! ```
//! use blimp_view::{policy_cell, POLICY_COLS, POLICY_ROWS};
//!
//! // The heatmap's corners: d = +1.5 m at the top, v = -0.3 m/s at the left.
//! assert_eq!(policy_cell(0, 0), (1.5, -0.3));
//! assert_eq!(policy_cell(POLICY_ROWS - 1, POLICY_COLS - 1), (-1.5, 0.3));
//! ```
#![deny(missing_docs)]

use std::collections::VecDeque;
use std::io::Stdout;
use std::time::{Duration, Instant};

use blimp_core::EnvHealth;
use blimp_flight::{DecisionEvent, FlightObserver, ObserverError, TickRecord};
use ratatui::backend::{Backend, CrosstermBackend};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType, Paragraph};
use ratatui::{Frame, Terminal};

/// Seconds of altitude history shown.
pub const HISTORY_S: f64 = 120.0;
/// Heatmap grid: `d` from +1.5 (top) to -1.5 m, `v` from -0.3 to 0.3 m/s.
pub const POLICY_ROWS: usize = 7;
/// Heatmap columns.
pub const POLICY_COLS: usize = 13;

/// The `(d, v)` of heatmap cell `(row, col)`.
pub fn policy_cell(row: usize, col: usize) -> (f64, f64) {
    let d = 1.5 - 3.0 * row as f64 / (POLICY_ROWS - 1) as f64;
    let v = -0.3 + 0.6 * col as f64 / (POLICY_COLS - 1) as f64;
    (d, v)
}

/// Everything the view shows.
#[derive(Debug, Clone, Default)]
pub struct LiveState {
    /// First line: what is flying.
    pub title: String,
    /// Flight time, seconds.
    pub t_s: f64,
    /// Target altitude, metres.
    pub target_m: f64,
    /// (time, estimated height) over the last [`HISTORY_S`].
    pub heights: VecDeque<(f64, f64)>,
    /// The last command.
    pub action: f64,
    /// Whether it was random.
    pub random: bool,
    /// Exploration rate.
    pub epsilon: f64,
    /// Samples in the GP.
    pub samples: usize,
    /// The Q-function's fitted numbers (hyperparameters), named.
    pub hyper: Vec<(&'static str, f64)>,
    /// Greedy actions, `POLICY_ROWS` x `POLICY_COLS`, row-major.
    pub policy: Vec<f64>,
    /// The link, when flying hardware.
    pub link: Option<EnvHealth>,
    /// Messages accepted per second of wall time.
    pub messages_per_s: f64,
    /// The latest event ("link lost", ...).
    pub event: Option<String>,
}

impl LiveState {
    /// Record the estimated height at `t_s`, keeping [`HISTORY_S`] of it.
    pub fn push_height(&mut self, t_s: f64, height_m: f64) {
        self.heights.push_back((t_s, height_m));
        while self
            .heights
            .front()
            .is_some_and(|(t, _)| *t < t_s - HISTORY_S)
        {
            self.heights.pop_front();
        }
    }
}

fn action_colour(a: f64) -> Color {
    // Red up, blue down, as in the PNG heatmaps; white-ish near zero.
    let x = (a / blimp_core::COMMAND_MAX).clamp(-1.0, 1.0);
    let fade = |t: f64| (255.0 * (1.0 - t.abs())).round() as u8;
    if x >= 0.0 {
        Color::Rgb(255, fade(x), fade(x))
    } else {
        Color::Rgb(fade(x), fade(x), 255)
    }
}

/// Draw `state` into `frame` (any size; laid out for 80x24).
pub fn draw(frame: &mut Frame, state: &LiveState) {
    let [title, middle, bottom] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(POLICY_ROWS as u16 + 2),
    ])
    .areas(frame.area());
    frame.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled(state.title.clone(), Style::default().fg(Color::Yellow)),
            Span::raw(format!("  t = {:.0} s", state.t_s)),
            Span::raw(
                state
                    .event
                    .as_ref()
                    .map_or(String::new(), |e| format!("  | {e}")),
            ),
        ])),
        title,
    );
    let [chart_area, numbers] =
        Layout::horizontal([Constraint::Min(40), Constraint::Length(28)]).areas(middle);
    draw_altitude(frame, chart_area, state);
    draw_numbers(frame, numbers, state);
    let [policy, link] = Layout::horizontal([
        Constraint::Length(POLICY_COLS as u16 * 2 + 12),
        Constraint::Min(20),
    ])
    .areas(bottom);
    draw_policy(frame, policy, state);
    draw_link(frame, link, state);
}

fn draw_altitude(frame: &mut Frame, area: Rect, state: &LiveState) {
    let points: Vec<(f64, f64)> = state.heights.iter().copied().collect();
    let t1 = state.t_s.max(1.0);
    let t0 = (t1 - HISTORY_S).max(0.0);
    let (mut lo, mut hi) = (state.target_m - 1.0, state.target_m + 1.0);
    for (_, h) in &points {
        lo = lo.min(*h);
        hi = hi.max(*h);
    }
    let target = [(t0, state.target_m), (t1, state.target_m)];
    let datasets = vec![
        Dataset::default()
            .name("target")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(Color::DarkGray))
            .data(&target),
        Dataset::default()
            .name("height")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(Color::Cyan))
            .data(&points),
    ];
    let chart = Chart::new(datasets)
        .block(Block::bordered().title(format!("altitude, last {HISTORY_S:.0} s (m)")))
        .x_axis(
            Axis::default()
                .bounds([t0, t1])
                .labels([format!("{t0:.0}"), format!("{t1:.0} s")]),
        )
        .y_axis(
            Axis::default()
                .bounds([lo, hi])
                .labels([format!("{lo:.1}"), format!("{hi:.1}")]),
        );
    frame.render_widget(chart, area);
}

fn draw_numbers(frame: &mut Frame, area: Rect, state: &LiveState) {
    let mut lines = vec![
        Line::from(format!(
            "action   {:+.2}{}",
            state.action,
            if state.random { " (random)" } else { "" }
        )),
        Line::from(format!("epsilon  {:.3}", state.epsilon)),
        Line::from(format!("samples  {}", state.samples)),
        Line::from(format!(
            "height   {}",
            state
                .heights
                .back()
                .map_or("-".to_string(), |(_, h)| format!("{h:.2} m"))
        )),
    ];
    if !state.hyper.is_empty() {
        lines.push(Line::from("hyperparameters"));
        for pair in state.hyper.chunks(2) {
            let cells: Vec<String> = pair
                .iter()
                .map(|(name, value)| format!("{name} {value:<6.3}"))
                .collect();
            lines.push(Line::from(format!(" {}", cells.join(" "))));
        }
    }
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title("learner")),
        area,
    );
}

fn draw_policy(frame: &mut Frame, area: Rect, state: &LiveState) {
    let mut lines = Vec::with_capacity(POLICY_ROWS);
    for row in 0..POLICY_ROWS {
        let (d, _) = policy_cell(row, 0);
        let mut spans = vec![Span::raw(format!("{d:+.1} "))];
        for col in 0..POLICY_COLS {
            let a = state
                .policy
                .get(row * POLICY_COLS + col)
                .copied()
                .unwrap_or(0.0);
            spans.push(Span::styled("██", Style::default().fg(action_colour(a))));
        }
        lines.push(Line::from(spans));
    }
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title("policy d x v (red up)")),
        area,
    );
}

fn draw_link(frame: &mut Frame, area: Rect, state: &LiveState) {
    let lines = match &state.link {
        Some(h) => {
            let c = h.link.unwrap_or_default();
            let m = c.messages;
            vec![
                Line::from(vec![
                    Span::raw("link     "),
                    if h.up {
                        Span::styled("up", Style::default().fg(Color::Green))
                    } else {
                        Span::styled("LOST: failsafe", Style::default().fg(Color::Red))
                    },
                ]),
                Line::from(format!("messages {:.0}/s", state.messages_per_s)),
                Line::from(format!(
                    "dropped  {} (bad {}, dup {}, late {})",
                    m.malformed + m.checksum_failures + m.duplicates + m.out_of_order,
                    m.malformed + m.checksum_failures,
                    m.duplicates,
                    m.out_of_order
                )),
                Line::from(format!("lost     {}  outages {}", m.lost, c.outages)),
                Line::from(format!("deadline misses {}", c.deadline_misses)),
                Line::from(format!(
                    "battery  {}",
                    c.battery_mv.map_or("-".to_string(), |mv| format!(
                        "{:.2} V",
                        f64::from(mv) / 1000.0
                    ))
                )),
            ]
        }
        None => vec![Line::from("simulator (no link)")],
    };
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title("link")),
        area,
    );
}

/// A live view and what it shows, updated by a flight.
pub struct LiveView {
    /// The terminal.
    pub live: Live<CrosstermBackend<Stdout>>,
    /// The numbers.
    pub state: LiveState,
    accepted: Option<(Instant, f64)>,
    /// The next heatmap cell to recompute.
    policy_next: usize,
}

/// Heatmap cells recomputed per redraw, one row. A cell costs a greedy
/// search, up to 9 for a learner that sees its previous command (its `(d,
/// v)` policy is a fixed point): the whole 91-cell map takes 110-135 ms at
/// 2000 samples (BENCHMARKS.md), on the flight loop's thread, so the map is
/// refreshed a row per redraw (about 20 ms), all of it every 7 redraws (at
/// most one per decision).
pub const POLICY_CELLS_PER_REDRAW: usize = POLICY_COLS;

/// Bring `policy` (row-major, `POLICY_ROWS` x `POLICY_COLS`) up to date from
/// `greedy`, at most `cells` of it from `next` on, and return where the next
/// refresh starts. An empty or mis-sized map is filled whole: the first
/// redraw shows a complete policy (early in a flight, when the GP is small
/// and the searches cheap).
pub fn refresh_policy(
    policy: &mut Vec<f64>,
    next: usize,
    cells: usize,
    mut greedy: impl FnMut(f64, f64) -> Option<f64>,
) -> usize {
    let total = POLICY_ROWS * POLICY_COLS;
    let mut at = |k: usize| {
        let (d, v) = policy_cell(k / POLICY_COLS, k % POLICY_COLS);
        greedy(d, v).unwrap_or(0.0)
    };
    if policy.len() != total {
        *policy = (0..total).map(&mut at).collect();
        return 0;
    }
    let mut k = next % total;
    for _ in 0..cells.min(total) {
        policy[k] = at(k);
        k = (k + 1) % total;
    }
    k
}

impl LiveView {
    /// Take over the terminal.
    pub fn start(title: String, target_m: f64) -> std::io::Result<LiveView> {
        Ok(LiveView {
            live: Live::on_stdout()?,
            state: LiveState {
                title,
                target_m,
                ..LiveState::default()
            },
            accepted: None,
            policy_next: 0,
        })
    }

    /// Take in one decision, and redraw if due (refreshing
    /// [`POLICY_CELLS_PER_REDRAW`] cells of the policy grid from the
    /// controller's greedy policy only then).
    fn update(&mut self, event: &DecisionEvent<'_>) -> std::io::Result<()> {
        let controller = event.controller;
        if let Some(e) = controller.events().last() {
            self.state.event = Some(format!("{:.0} s: {}", e.t_s, e.kind));
        }
        let Some(decision) = event.decision else {
            return Ok(());
        };
        let s = &mut self.state;
        s.t_s = decision.t_s;
        s.action = decision.action;
        s.random = decision.random;
        s.epsilon = decision.epsilon;
        s.samples = decision.samples;
        s.push_height(decision.t_s, event.estimate.height_m);
        if let Some(h) = event.health {
            let accepted = h.link.map_or(0.0, |c| c.messages.accepted as f64);
            let now = (Instant::now(), accepted);
            if let Some((then, count)) = self.accepted {
                let dt = now.0.duration_since(then).as_secs_f64();
                if dt >= 1.0 {
                    s.messages_per_s = (now.1 - count) / dt;
                    self.accepted = Some(now);
                }
            } else {
                self.accepted = Some(now);
            }
        }
        s.link = event.health.cloned();
        if self.live.due() {
            s.hyper = controller.fitted_numbers();
            self.policy_next = refresh_policy(
                &mut s.policy,
                self.policy_next,
                POLICY_CELLS_PER_REDRAW,
                |d, v| controller.greedy_action(d, v),
            );
            self.live.show(&self.state)?;
        }
        Ok(())
    }
}

impl FlightObserver for LiveView {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        // A terminal that cannot be drawn on must not stop the flight.
        let _ = self.update(event);
        Ok(())
    }
}

/// A terminal showing the view, redrawn at most every `every`.
pub struct Live<B: Backend> {
    terminal: Terminal<B>,
    every: Duration,
    last: Option<Instant>,
    alternate: bool,
}

impl Live<CrosstermBackend<Stdout>> {
    /// Take over the terminal (alternate screen) for the flight.
    pub fn on_stdout() -> std::io::Result<Self> {
        use ratatui::crossterm::{cursor, execute, terminal};
        let mut stdout = std::io::stdout();
        execute!(stdout, terminal::EnterAlternateScreen, cursor::Hide)?;
        let terminal = Terminal::new(CrosstermBackend::new(stdout))?;
        Ok(Live {
            terminal,
            every: Duration::from_millis(250),
            last: None,
            alternate: true,
        })
    }
}

impl<B: Backend> Live<B> {
    /// A view on any backend (a `TestBackend` in tests), redrawn every time.
    pub fn on(backend: B) -> std::io::Result<Self> {
        Ok(Live {
            terminal: Terminal::new(backend)
                .map_err(|e| std::io::Error::other(format!("terminal: {e}")))?,
            every: Duration::ZERO,
            last: None,
            alternate: false,
        })
    }

    /// Whether a redraw is due.
    pub fn due(&self) -> bool {
        self.last.is_none_or(|t| t.elapsed() >= self.every)
    }

    /// Redraw now.
    pub fn show(&mut self, state: &LiveState) -> std::io::Result<()> {
        self.terminal
            .draw(|f| draw(f, state))
            .map_err(|e| std::io::Error::other(format!("terminal: {e}")))?;
        self.last = Some(Instant::now());
        Ok(())
    }

    /// The backend (for tests).
    pub fn backend(&self) -> &B {
        self.terminal.backend()
    }
}

impl<B: Backend> Drop for Live<B> {
    fn drop(&mut self) {
        if self.alternate {
            use ratatui::crossterm::{cursor, execute, terminal};
            let _ = execute!(
                std::io::stdout(),
                cursor::Show,
                terminal::LeaveAlternateScreen
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ratatui::backend::TestBackend;

    fn state() -> LiveState {
        let mut s = LiveState {
            title: "blimp fly udp://127.0.0.1:9000".into(),
            t_s: 150.0,
            target_m: 2.0,
            action: 0.42,
            epsilon: 0.23,
            samples: 143,
            hyper: vec![
                ("l_d", 0.41),
                ("l_v", 0.12),
                ("l_a", 1.6),
                ("sf2", 1.3),
                ("sn2", 0.05),
            ],
            // The DP's shape: up below the switching line, down above it.
            policy: (0..POLICY_ROWS * POLICY_COLS)
                .map(|k| {
                    let (d, v) = policy_cell(k / POLICY_COLS, k % POLICY_COLS);
                    if d + 2.0 * v < 0.0 {
                        0.8
                    } else {
                        -0.8
                    }
                })
                .collect(),
            link: Some(EnvHealth {
                up: false,
                vehicle_failsafe: false,
                link: Some(blimp_core::LinkCounts {
                    outages: 1,
                    deadline_misses: 3,
                    ..blimp_core::LinkCounts::default()
                }),
            }),
            messages_per_s: 11.0,
            event: Some("link lost".into()),
            ..LiveState::default()
        };
        for k in 0..1500 {
            let t = f64::from(k) * 0.1;
            s.push_height(t, 2.0 + 0.3 * (t / 10.0).sin());
        }
        s
    }

    fn text(backend: &TestBackend) -> String {
        let buffer = backend.buffer();
        let mut out = String::new();
        for y in 0..buffer.area.height {
            for x in 0..buffer.area.width {
                out.push_str(buffer[(x, y)].symbol());
            }
            out.push('\n');
        }
        out
    }

    #[test]
    fn the_view_fits_80_by_24_and_shows_what_matters() {
        let mut live = Live::on(TestBackend::new(80, 24)).expect("terminal");
        live.show(&state()).expect("draw");
        let screen = text(live.backend());
        for needle in [
            "altitude",
            "epsilon  0.230",
            "samples  143",
            "l_d 0.410",
            "LOST: failsafe",
            "deadline misses 3",
            "messages 11/s",
            "policy",
            "link lost",
        ] {
            assert!(screen.contains(needle), "`{needle}` missing in\n{screen}");
        }
        let kept = state().heights.len();
        assert!(
            (1199..=1201).contains(&kept),
            "history trimmed to 120 s at 10 Hz: {kept}"
        );
    }

    #[test]
    fn the_heatmap_is_red_where_the_policy_climbs_and_blue_where_it_sinks() {
        let mut live = Live::on(TestBackend::new(80, 24)).expect("terminal");
        live.show(&state()).expect("draw");
        let buffer = live.backend().buffer();
        let colours: Vec<Color> = (0..buffer.area.height)
            .flat_map(|y| (0..buffer.area.width).map(move |x| (x, y)))
            .filter(|(x, y)| buffer[(*x, *y)].symbol() == "█")
            .map(|(x, y)| buffer[(x, y)].fg)
            .collect();
        assert_eq!(colours.len(), POLICY_ROWS * POLICY_COLS * 2);
        assert!(colours.contains(&Color::Rgb(255, 0, 0)));
        assert!(colours.contains(&Color::Rgb(0, 0, 255)));
    }

    #[test]
    fn the_policy_map_is_filled_whole_then_refreshed_a_row_at_a_time() {
        let total = POLICY_ROWS * POLICY_COLS;
        let mut calls = 0;
        let mut policy = Vec::new();
        // The first refresh fills the map whatever the budget.
        let next = refresh_policy(&mut policy, 0, POLICY_CELLS_PER_REDRAW, |d, _| {
            calls += 1;
            Some(-d)
        });
        assert_eq!((next, calls, policy.len()), (0, total, total));
        for (k, a) in policy.iter().enumerate() {
            assert_eq!(*a, -policy_cell(k / POLICY_COLS, k % POLICY_COLS).0);
        }
        // The policy changes: each refresh searches one row's cells, in
        // order, and the map is the new policy after a full cycle.
        let new_policy = |d: f64, v: f64| Some(0.5 * d - v);
        let (mut next, mut refreshes) = (0, 0);
        loop {
            let mut searched = 0;
            let before = policy.clone();
            next = refresh_policy(&mut policy, next, POLICY_CELLS_PER_REDRAW, |d, v| {
                searched += 1;
                new_policy(d, v)
            });
            refreshes += 1;
            assert_eq!(searched, POLICY_CELLS_PER_REDRAW);
            let changed = before.iter().zip(&policy).filter(|(a, b)| a != b).count();
            assert!(changed <= POLICY_CELLS_PER_REDRAW);
            if next == 0 {
                break;
            }
            assert!(refreshes < total, "the cursor wraps");
        }
        assert_eq!(refreshes, POLICY_ROWS);
        for (k, a) in policy.iter().enumerate() {
            let (d, v) = policy_cell(k / POLICY_COLS, k % POLICY_COLS);
            assert_eq!(Some(*a), new_policy(d, v));
        }
        // A failed search shows as 0; a budget past the grid wraps once.
        let next = refresh_policy(&mut policy, 5, 10 * total, |_, _| None);
        assert_eq!(next, 5);
        assert!(policy.iter().all(|a| *a == 0.0));
    }

    #[test]
    fn a_tiny_terminal_does_not_panic() {
        let mut live = Live::on(TestBackend::new(20, 6)).expect("terminal");
        live.show(&state()).expect("draw");
    }
}
