//! Mean curves with shaded bands (confidence intervals) against time, on a
//! linear or logarithmic time axis: the layout of the paper's Fig. 2 and 3.

use std::path::Path;

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::canvas::{Canvas, Resolution};
use crate::legend::{self, Entry, Swatch};
use crate::series::{RIGHT_MARGIN_PX, Y_LABEL_AREA_PX};
use crate::ticks::TickedAxis;
use crate::{draw_err, register_font, PlotError, PALETTE};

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

/// The axes of [`curves_with_bands`].
#[derive(Debug, Clone, Copy)]
pub struct BandAxes<'a> {
    /// The time axis' description, with its unit.
    pub x_label: &'a str,
    /// The value axis' description.
    pub y_label: &'a str,
    /// A logarithmic time axis (every abscissa must then be positive).
    pub log_x: bool,
    /// A horizontal reference line and its legend label (parity, say).
    pub reference: Option<(f64, &'a str)>,
}

/// Size of the figure at 100 dpi, pixels: 9 x 5.6 in.
const SIZE: (u32, u32) = (900, 560);

/// Curves with shaded bands against time, each curve's legend entry in a
/// strip above the chart. PNG at `resolution`, or SVG if `path` ends in
/// `.svg`.
pub fn curves_with_bands(
    path: &Path,
    resolution: Resolution,
    title: &str,
    axes: BandAxes,
    curves: &[Band],
) -> Result<(), PlotError> {
    let log_x = axes.log_x;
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
    if let Some((r, _)) = axes.reference {
        if r.is_finite() {
            y = (y.0.min(r), y.1.max(r));
        }
    }
    if y.1 <= y.0 {
        let centre = if y.0.is_finite() { y.0 } else { 0.0 };
        y = (centre - 0.5, centre + 0.5);
    }
    // From zero (errors and RMS are not negative), 5% headroom.
    let y = (y.0.min(0.0), y.1 + 0.05 * (y.1 - y.0.min(0.0)));
    register_font();
    let figure = BandFigure {
        path,
        title,
        axes,
        curves,
        x,
        y,
    };
    if path.extension().is_some_and(|e| e == "svg") {
        let canvas = Canvas::new(Resolution::SCREEN);
        figure.draw_on(
            SVGBackend::new(path, canvas.size(SIZE)).into_drawing_area(),
            canvas,
        )
    } else {
        let canvas = Canvas::new(resolution);
        figure.draw_on(
            BitMapBackend::new(path, canvas.size(SIZE)).into_drawing_area(),
            canvas,
        )
    }
}

/// What `curves_with_bands` draws, whatever the backend and the time axis.
struct BandFigure<'a> {
    path: &'a Path,
    title: &'a str,
    axes: BandAxes<'a>,
    curves: &'a [Band],
    x: (f64, f64),
    y: (f64, f64),
}

impl BandFigure<'_> {
    /// The time axis is a different type when logarithmic, hence two calls.
    fn draw_on<DB: DrawingBackend<ErrorType: 'static>>(
        &self,
        root: DrawingArea<DB, Shift>,
        canvas: Canvas,
    ) -> Result<(), PlotError> {
        let (lo, hi) = self.x;
        if self.axes.log_x {
            self.draw(root, canvas, TickedAxis::logarithmic(lo, hi, 12))
        } else {
            self.draw(root, canvas, TickedAxis::linear(lo, hi, 10))
        }
    }

    fn draw<DB, X>(
        &self,
        root: DrawingArea<DB, Shift>,
        canvas: Canvas,
        x_axis: X,
    ) -> Result<(), PlotError>
    where
        DB: DrawingBackend<ErrorType: 'static>,
        X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let path = self.path;
        root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
        let root = root
            .titled(self.title, canvas.font(20))
            .map_err(|e| draw_err(path, e))?;
        let reference = self.axes.reference.map(|(_, label)| Entry {
            label: label.to_string(),
            swatch: Swatch::Line(BLACK, 1, 0.6),
        });
        let entries: Vec<Entry> = reference
            .into_iter()
            .chain(self.curves.iter().enumerate().map(|(k, c)| Entry {
                label: c.label.clone(),
                swatch: Swatch::Band(PALETTE[k % PALETTE.len()]),
            }))
            .collect();
        let plot_left = canvas.px(12 + Y_LABEL_AREA_PX);
        let width = root
            .dim_in_pixel()
            .0
            .saturating_sub(plot_left + canvas.px(RIGHT_MARGIN_PX));
        let (legend_area, chart_area) =
            root.split_vertically(legend::height(&root, canvas, &entries, width));
        legend::draw(&legend_area, canvas, &entries, plot_left as i32)
            .map_err(|e| draw_err(path, e))?;
        let mut chart = ChartBuilder::on(&chart_area)
            .margin_left(canvas.px(12))
            .margin_right(canvas.px(RIGHT_MARGIN_PX))
            .margin_top(canvas.px(6))
            .margin_bottom(canvas.px(8))
            .x_label_area_size(canvas.px(40))
            .y_label_area_size(canvas.px(Y_LABEL_AREA_PX))
            .build_cartesian_2d(x_axis, TickedAxis::linear(self.y.0, self.y.1, 8))
            .map_err(|e| draw_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc(self.axes.x_label)
            .y_desc(self.axes.y_label)
            .label_style(canvas.font(12))
            .axis_desc_style(canvas.font(13))
            .light_line_style(BLACK.mix(0.05))
            .bold_line_style(BLACK.mix(0.15))
            .draw()
            .map_err(|e| draw_err(path, e))?;
        for (k, c) in self.curves.iter().enumerate() {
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
        }
        if let Some((r, _)) = self.axes.reference {
            chart
                .draw_series(LineSeries::new(
                    [(self.x.0, r), (self.x.1, r)],
                    BLACK.mix(0.6).stroke_width(canvas.stroke(1)),
                ))
                .map_err(|e| draw_err(path, e))?;
        }
        // Every band first, then every mean: no band veils another's curve.
        for (k, c) in self.curves.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            chart
                .draw_series(LineSeries::new(
                    c.x.iter()
                        .copied()
                        .zip(c.mean.iter().copied())
                        .filter(|(_, v)| v.is_finite()),
                    colour.stroke_width(canvas.stroke(2)),
                ))
                .map_err(|e| draw_err(path, e))?;
        }
        root.present().map_err(|e| draw_err(path, e))
    }
}
