//! # blimp-plot: figures that need no system font library
//!
//! Plots are drawn with `plotters` (no default features) and DejaVu Sans,
//! bundled in `assets/` under its own free licence
//! (`assets/DejaVuSans-LICENSE.txt`), registered once through `ab_glyph`.
//!
//! * [`policy_heatmaps`]: actions over `(d, v)`, one panel per policy (paper, Fig. 5).
//!
//! ```no_run
//! use blimp_plot::{policy_heatmaps, Heatmap};
//!
//! let d: Vec<f64> = (0..31).map(|i| -1.5 + 0.1 * i as f64).collect();
//! let v: Vec<f64> = (0..13).map(|j| -0.3 + 0.05 * j as f64).collect();
//! let actions: Vec<f64> = d.iter().flat_map(|d| v.iter().map(move |v| (-d - 2.0 * v).clamp(-0.8, 0.8))).collect();
//! let panel = Heatmap { title: "a PD law".into(), d_m: d, v_mps: v, actions };
//! policy_heatmaps(std::path::Path::new("policy.png"), "Policy", &[panel])?;
//! # Ok::<(), blimp_plot::PlotError>(())
//! ```
#![deny(missing_docs)]

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// Drawing or writing the file failed.
    #[error("cannot draw {path}")]
    Draw {
        /// The file.
        path: String,
        /// What the drawing backend said.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The data does not fit the figure.
    #[error("cannot draw {path}: {reason}")]
    Data {
        /// The file.
        path: String,
        /// What is wrong with the data.
        reason: String,
    },
}

fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType font compiled into the binary; if
        // registration failed, text would be missing, not the figure.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One panel: actions on a `(d, v)` grid, row-major in `d`.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// Panel title.
    pub title: String,
    /// Grid of `d = h - h*`, metres, ascending.
    pub d_m: Vec<f64>,
    /// Grid of `v`, m/s, ascending.
    pub v_mps: Vec<f64>,
    /// `actions[i * v.len() + j]` at `(d_m[i], v_mps[j])`, in `[-0.8, 0.8]`.
    pub actions: Vec<f64>,
}

/// Blue (-0.8, down) through white (0) to red (+0.8, up).
fn action_colour(a: f64) -> RGBColor {
    let t = (a / 0.8).clamp(-1.0, 1.0);
    let fade = |full: u8| (255.0 - (255.0 - f64::from(full)) * t.abs()) as u8;
    if t >= 0.0 {
        RGBColor(255, fade(40), fade(40))
    } else {
        RGBColor(fade(40), fade(90), 255)
    }
}

fn draw_err(path: &Path, e: impl std::error::Error + Send + Sync + 'static) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        source: Box::new(e),
    }
}

/// Side-by-side heatmaps of policies (`x`: v in m/s, `y`: d in m), as PNG
/// (or SVG if `path` ends in `.svg`).
pub fn policy_heatmaps(path: &Path, title: &str, panels: &[Heatmap]) -> Result<(), PlotError> {
    for p in panels {
        if p.d_m.len() < 2 || p.v_mps.len() < 2 || p.actions.len() != p.d_m.len() * p.v_mps.len() {
            return Err(PlotError::Data {
                path: path.display().to_string(),
                reason: format!(
                    "panel `{}`: {} actions for a {} x {} grid (at least 2 x 2)",
                    p.title,
                    p.actions.len(),
                    p.d_m.len(),
                    p.v_mps.len()
                ),
            });
        }
    }
    register_font();
    let size = (460 * panels.len().max(1) as u32 + 80, 460);
    let svg = path.extension().is_some_and(|e| e == "svg");
    if svg {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_heatmaps(root, path, title, panels)
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_heatmaps(root, path, title, panels)
    }
}

fn draw_heatmaps<DB: DrawingBackend<ErrorType: 'static>>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    panels: &[Heatmap],
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| draw_err(path, e))?;
    let (main, legend) = root.split_horizontally(root.dim_in_pixel().0 - 80);
    let areas = main.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        let half = |g: &[f64], k: usize| {
            let step = (g[g.len() - 1] - g[0]) / (g.len() - 1) as f64;
            (g[k] - step / 2.0, g[k] + step / 2.0)
        };
        let (v0, _) = half(&p.v_mps, 0);
        let (_, v1) = half(&p.v_mps, p.v_mps.len() - 1);
        let (d0, _) = half(&p.d_m, 0);
        let (_, d1) = half(&p.d_m, p.d_m.len() - 1);
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(44)
            .build_cartesian_2d(v0..v1, d0..d1)
            .map_err(|e| draw_err(path, e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("v (m/s)")
            .y_desc("d = h - h* (m)")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| draw_err(path, e))?;
        let nv = p.v_mps.len();
        chart
            .draw_series(p.actions.iter().enumerate().map(|(k, a)| {
                let (x0, x1) = half(&p.v_mps, k % nv);
                let (y0, y1) = half(&p.d_m, k / nv);
                Rectangle::new([(x0, y0), (x1, y1)], action_colour(*a).filled())
            }))
            .map_err(|e| draw_err(path, e))?;
    }
    // Colour bar.
    let bar = legend.margin(40, 40, 10, 30);
    let (_, h) = bar.dim_in_pixel();
    let steps = 64;
    for s in 0..steps {
        let a = 0.8 - 1.6 * f64::from(s) / f64::from(steps - 1);
        let y0 = (f64::from(h) * f64::from(s) / f64::from(steps)) as i32;
        let y1 = (f64::from(h) * f64::from(s + 1) / f64::from(steps)) as i32 + 1;
        bar.draw(&Rectangle::new(
            [(0, y0), (18, y1)],
            action_colour(a).filled(),
        ))
        .map_err(|e| draw_err(path, e))?;
    }
    for (label, y) in [("+0.8", 0), ("0", h as i32 / 2), ("-0.8", h as i32 - 12)] {
        bar.draw(&Text::new(label, (20, y), ("sans-serif", 12)))
            .map_err(|e| draw_err(path, e))?;
    }
    root.present().map_err(|e| draw_err(path, e))
}

/// A line to draw against time.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Times, seconds.
    pub t_s: Vec<f64>,
    /// Values.
    pub values: Vec<f64>,
}

const PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Height over time with the target, and beneath it a second panel (the
/// epsilon schedule, say): the layout of the paper's Fig. 4. PNG, or SVG if
/// `path` ends in `.svg`.
pub fn time_series_with_panel(
    path: &Path,
    title: &str,
    top: (&str, &[Series], Option<f64>),
    bottom: (&str, &[Series]),
) -> Result<(), PlotError> {
    let all = top.1.iter().chain(bottom.1);
    for s in all {
        if s.t_s.len() != s.values.len() || s.t_s.is_empty() {
            return Err(PlotError::Data {
                path: path.display().to_string(),
                reason: format!(
                    "series `{}`: {} times, {} values",
                    s.label,
                    s.t_s.len(),
                    s.values.len()
                ),
            });
        }
    }
    register_font();
    let size = (900, 560);
    if path.extension().is_some_and(|e| e == "svg") {
        draw_series(
            SVGBackend::new(path, size).into_drawing_area(),
            path,
            title,
            top,
            bottom,
        )
    } else {
        draw_series(
            BitMapBackend::new(path, size).into_drawing_area(),
            path,
            title,
            top,
            bottom,
        )
    }
}

fn bounds(series: &[Series], extra: Option<f64>) -> (f64, f64, f64, f64) {
    let mut t = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for (a, b) in s.t_s.iter().zip(&s.values) {
            if a.is_finite() && b.is_finite() {
                t = (t.0.min(*a), t.1.max(*a));
                y = (y.0.min(*b), y.1.max(*b));
            }
        }
    }
    if let Some(e) = extra {
        y = (y.0.min(e), y.1.max(e));
    }
    if t.1 <= t.0 {
        t = (0.0, 1.0);
    }
    if y.1 <= y.0 {
        // No finite value, or a constant series: a unit-high band around it.
        let centre = if y.0.is_finite() { y.0 } else { 0.0 };
        y = (centre - 0.5, centre + 0.5);
    }
    let pad = 0.05 * (y.1 - y.0);
    (t.0, t.1, y.0 - pad, y.1 + pad)
}

fn draw_series<DB: DrawingBackend<ErrorType: 'static>>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    top: (&str, &[Series], Option<f64>),
    bottom: (&str, &[Series]),
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| draw_err(path, e))?;
    let (upper, lower) = root.split_vertically(root.dim_in_pixel().1 * 2 / 3);
    for (area, (label, series, reference)) in [(upper, top), (lower, (bottom.0, bottom.1, None))] {
        let (t0, t1, y0, y1) = bounds(series, reference);
        let mut chart = ChartBuilder::on(&area)
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(t0..t1, y0..y1)
            .map_err(|e| draw_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(label)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| draw_err(path, e))?;
        if let Some(r) = reference {
            chart
                .draw_series(LineSeries::new(
                    [(t0, r), (t1, r)],
                    BLACK.mix(0.5).stroke_width(1),
                ))
                .map_err(|e| draw_err(path, e))?
                .label("target")
                .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], BLACK.mix(0.5)));
        }
        for (k, s) in series.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    s.t_s.iter().copied().zip(s.values.iter().copied()),
                    colour.stroke_width(2),
                ))
                .map_err(|e| draw_err(path, e))?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| draw_err(path, e))?;
    }
    root.present().map_err(|e| draw_err(path, e))
}

/// A mean curve with a band around it (a confidence interval, say).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// Legend label.
    pub label: String,
    /// Abscissae (times, seconds).
    pub x: Vec<f64>,
    /// The curve.
    pub mean: Vec<f64>,
    /// Lower edge of the band.
    pub lower: Vec<f64>,
    /// Upper edge of the band.
    pub upper: Vec<f64>,
}

/// Curves with shaded bands against time, on a logarithmic time axis if
/// `log_x` (every abscissa must then be positive): the layout of the paper's
/// Fig. 2 and 3. PNG, or SVG if `path` ends in `.svg`.
pub fn curves_with_bands(
    path: &Path,
    title: &str,
    axes: (&str, &str),
    curves: &[Band],
    log_x: bool,
) -> Result<(), PlotError> {
    let data_err = |reason: String| PlotError::Data {
        path: path.display().to_string(),
        reason,
    };
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = (f64::INFINITY, f64::NEG_INFINITY);
    for c in curves {
        let n = c.x.len();
        if n == 0 || c.mean.len() != n || c.lower.len() != n || c.upper.len() != n {
            return Err(data_err(format!(
                "curve `{}`: {} abscissae, {} means, {} lower, {} upper",
                c.label,
                n,
                c.mean.len(),
                c.lower.len(),
                c.upper.len()
            )));
        }
        if log_x && c.x.iter().any(|v| *v <= 0.0) {
            return Err(data_err(format!(
                "curve `{}`: a logarithmic axis needs positive abscissae",
                c.label
            )));
        }
        for v in &c.x {
            x = (x.0.min(*v), x.1.max(*v));
        }
        for v in c.lower.iter().chain(&c.upper).chain(&c.mean) {
            if v.is_finite() {
                y = (y.0.min(*v), y.1.max(*v));
            }
        }
    }
    if curves.is_empty() {
        return Err(data_err("no curves".into()));
    }
    if x.1 <= x.0 {
        x = if log_x {
            (x.0 / 2.0, x.0 * 2.0)
        } else {
            (x.0 - 0.5, x.0 + 0.5)
        };
    }
    if y.1 <= y.0 {
        let centre = if y.0.is_finite() { y.0 } else { 0.0 };
        y = (centre - 0.5, centre + 0.5);
    }
    let y = (y.0.min(0.0), y.1 + 0.05 * (y.1 - y.0.min(0.0)));
    register_font();
    let size = (900, 560);
    let svg = path.extension().is_some_and(|e| e == "svg");
    let figure = BandFigure {
        path,
        title,
        axes,
        curves,
        y,
    };
    if svg {
        figure.draw_on(SVGBackend::new(path, size).into_drawing_area(), x, log_x)
    } else {
        figure.draw_on(BitMapBackend::new(path, size).into_drawing_area(), x, log_x)
    }
}

/// What `curves_with_bands` draws, whatever the backend and the time axis.
struct BandFigure<'a> {
    path: &'a Path,
    title: &'a str,
    axes: (&'a str, &'a str),
    curves: &'a [Band],
    y: (f64, f64),
}

impl BandFigure<'_> {
    /// The time axis is a different type when logarithmic, hence two calls.
    fn draw_on<DB: DrawingBackend<ErrorType: 'static>>(
        &self,
        root: DrawingArea<DB, plotters::coord::Shift>,
        x: (f64, f64),
        log_x: bool,
    ) -> Result<(), PlotError> {
        if log_x {
            draw_bands(root, self, (x.0..x.1).log_scale())
        } else {
            draw_bands(root, self, x.0..x.1)
        }
    }
}

fn draw_bands<DB, X>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    figure: &BandFigure,
    x_range: X,
) -> Result<(), PlotError>
where
    DB: DrawingBackend<ErrorType: 'static>,
    X: plotters::coord::ranged1d::AsRangedCoord<Value = f64>,
    X::CoordDescType: plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let BandFigure {
        path,
        title,
        axes,
        curves,
        y,
    } = *figure;
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(x_range, y.0..y.1)
        .map_err(|e| draw_err(path, e))?;
    chart
        .configure_mesh()
        .x_desc(axes.0)
        .y_desc(axes.1)
        .x_labels(8)
        .max_light_lines(2)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| draw_err(path, e))?;
    for (k, c) in curves.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        let outline: Vec<(f64, f64)> =
            c.x.iter()
                .copied()
                .zip(c.upper.iter().copied())
                .chain(c.x.iter().copied().zip(c.lower.iter().copied()).rev())
                .filter(|(_, v)| v.is_finite())
                .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(outline, colour.mix(0.2))))
            .map_err(|e| draw_err(path, e))?;
        chart
            .draw_series(LineSeries::new(
                c.x.iter().copied().zip(c.mean.iter().copied()),
                colour.stroke_width(2),
            ))
            .map_err(|e| draw_err(path, e))?
            .label(c.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| draw_err(path, e))?;
    root.present().map_err(|e| draw_err(path, e))
}
