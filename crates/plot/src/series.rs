//! Traces against time in two stacked panels (height above, a command or
//! epsilon below): the layout of the paper's Fig. 4 and 6.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::canvas::{Canvas, Resolution};
use crate::legend::{self, Entry, Swatch};
use crate::ticks::TickedAxis;
use crate::{draw_err, register_font, PlotError, PALETTE};

/// A line to draw against time.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label (an empty label has no legend entry).
    pub label: String,
    /// Times, seconds.
    pub t_s: Vec<f64>,
    /// Values.
    pub values: Vec<f64>,
    /// Index into the palette (`None`: the series' place in its panel).
    pub colour: Option<usize>,
    /// Drawn thin and pale beneath the others: detail under a summary,
    /// such as a PWM's pulses under their mean.
    pub faint: bool,
}

impl Series {
    /// A line in the colour of its place in the panel.
    pub fn new(label: impl Into<String>, t_s: Vec<f64>, values: Vec<f64>) -> Series {
        Series {
            label: label.into(),
            t_s,
            values,
            colour: None,
            faint: false,
        }
    }

    /// The same line in palette colour `k`.
    pub fn with_colour(mut self, k: usize) -> Series {
        self.colour = Some(k);
        self
    }

    /// The same line, thin and pale beneath the others.
    pub fn faint(mut self) -> Series {
        self.faint = true;
        self
    }

    /// The mean over each window of `window_s` seconds (from the first
    /// time on), held over the window as a step, labelled `label`: a
    /// pulse-width-modulated command reads as the thrust it averages to.
    /// Non-finite values are left out of their window's mean.
    pub fn means_over(&self, window_s: f64, label: impl Into<String>) -> Series {
        let mut t_s = Vec::new();
        let mut values = Vec::new();
        let Some(&start) = self.t_s.first() else {
            return Series::new(label, t_s, values);
        };
        if !(window_s > 0.0 && window_s.is_finite() && start.is_finite()) {
            return Series::new(label, t_s, values);
        }
        let mut window = 0i64;
        let (mut sum, mut count) = (0.0, 0u64);
        let flush =
            |window: i64, sum: f64, count: u64, t_s: &mut Vec<f64>, values: &mut Vec<f64>| {
                if count > 0 {
                    let mean = sum / count as f64;
                    let t0 = start + window as f64 * window_s;
                    t_s.extend([t0, t0 + window_s]);
                    values.extend([mean, mean]);
                }
            };
        for (t, v) in self.t_s.iter().zip(&self.values) {
            let k = ((t - start) / window_s).floor() as i64;
            if k != window {
                flush(window, sum, count, &mut t_s, &mut values);
                (window, sum, count) = (k, 0.0, 0);
            }
            if v.is_finite() {
                sum += v;
                count += 1;
            }
        }
        flush(window, sum, count, &mut t_s, &mut values);
        Series {
            label: label.into(),
            t_s,
            values,
            colour: self.colour,
            faint: false,
        }
    }
}

/// One panel of [`time_series_with_panel`].
#[derive(Debug, Clone, Copy)]
pub struct Panel<'a> {
    /// The y axis' description, with its unit.
    pub y_label: &'a str,
    /// The lines.
    pub series: &'a [Series],
    /// A horizontal reference line and its legend label (the target, say).
    pub reference: Option<(f64, &'a str)>,
}

/// Size of the figure at 100 dpi, pixels: 9 x 5.6 in.
const SIZE: (u32, u32) = (900, 560);

/// Two panels of traces against time, the upper two thirds high, each with
/// its legend in a strip above it. PNG at `resolution`, or SVG if `path`
/// ends in `.svg`.
pub fn time_series_with_panel(
    path: &Path,
    resolution: Resolution,
    title: &str,
    top: Panel,
    bottom: Panel,
) -> Result<(), PlotError> {
    for s in top.series.iter().chain(bottom.series) {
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
    let canvas = Canvas::new(resolution);
    if path.extension().is_some_and(|e| e == "svg") {
        let canvas = Canvas::new(Resolution::SCREEN);
        let root = SVGBackend::new(path, canvas.size(SIZE)).into_drawing_area();
        draw(root, canvas, path, title, top, bottom)
    } else {
        let root = BitMapBackend::new(path, canvas.size(SIZE)).into_drawing_area();
        draw(root, canvas, path, title, top, bottom)
    }
}

/// Time and value ranges of finite points, the value range padded by 5%
/// and including `extra`.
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
    // A flight's first record is one tick after switch-on: start the axis
    // at switch-on, where its first label belongs.
    if t.0 > 0.0 && t.0 <= 0.02 * (t.1 - t.0) {
        t.0 = 0.0;
    }
    if y.1 <= y.0 {
        // No finite value, or a constant series: a unit-high band around it.
        let centre = if y.0.is_finite() { y.0 } else { 0.0 };
        y = (centre - 0.5, centre + 0.5);
    }
    let pad = 0.05 * (y.1 - y.0);
    (t.0, t.1, y.0 - pad, y.1 + pad)
}

/// The legend entries of a panel: the reference, the bold lines, then the
/// faint ones.
fn entries(panel: &Panel) -> Vec<Entry> {
    let mut out = Vec::new();
    if let Some((_, label)) = panel.reference {
        out.push(Entry {
            label: label.to_string(),
            swatch: Swatch::Line(BLACK, 1, 0.5),
        });
    }
    for faint in [false, true] {
        for (k, s) in panel.series.iter().enumerate() {
            if s.faint == faint && !s.label.is_empty() {
                let colour = PALETTE[s.colour.unwrap_or(k) % PALETTE.len()];
                let swatch = if faint {
                    Swatch::Line(colour, 1, FAINT_OPACITY)
                } else {
                    Swatch::Line(colour, 2, 1.0)
                };
                out.push(Entry {
                    label: s.label.clone(),
                    swatch,
                });
            }
        }
    }
    out
}

const FAINT_OPACITY: f64 = 0.35;
/// Room for the y labels and description, pixels at 100 dpi.
pub(crate) const Y_LABEL_AREA_PX: u32 = 58;
/// Room right of the plot for the last x label, which is centred on the
/// axis' end, pixels at 100 dpi.
pub(crate) const RIGHT_MARGIN_PX: u32 = 28;

fn draw<DB: DrawingBackend<ErrorType: 'static>>(
    root: DrawingArea<DB, Shift>,
    canvas: Canvas,
    path: &Path,
    title: &str,
    top: Panel,
    bottom: Panel,
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let root = root
        .titled(title, canvas.font(20))
        .map_err(|e| draw_err(path, e))?;
    let (upper, lower) = root.split_vertically(root.dim_in_pixel().1 * 2 / 3);
    for (area, panel, y_ticks) in [(upper, top, 10), (lower, bottom, 4)] {
        let entries = entries(&panel);
        let plot_left = canvas.px(10 + Y_LABEL_AREA_PX);
        let width = area
            .dim_in_pixel()
            .0
            .saturating_sub(plot_left + canvas.px(RIGHT_MARGIN_PX));
        let (legend_area, chart_area) =
            area.split_vertically(legend::height(&area, canvas, &entries, width));
        legend::draw(&legend_area, canvas, &entries, plot_left as i32)
            .map_err(|e| draw_err(path, e))?;
        let (t0, t1, y0, y1) = bounds(panel.series, panel.reference.map(|r| r.0));
        let mut chart = ChartBuilder::on(&chart_area)
            .margin_left(canvas.px(10))
            .margin_right(canvas.px(RIGHT_MARGIN_PX))
            .margin_top(canvas.px(4))
            .margin_bottom(canvas.px(6))
            .x_label_area_size(canvas.px(36))
            .y_label_area_size(canvas.px(Y_LABEL_AREA_PX))
            .build_cartesian_2d(
                TickedAxis::linear(t0, t1, 10),
                TickedAxis::linear(y0, y1, y_ticks),
            )
            .map_err(|e| draw_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(panel.y_label)
            .label_style(canvas.font(12))
            .axis_desc_style(canvas.font(13))
            .light_line_style(BLACK.mix(0.05))
            .bold_line_style(BLACK.mix(0.15))
            .draw()
            .map_err(|e| draw_err(path, e))?;
        if let Some((r, _)) = panel.reference {
            chart
                .draw_series(LineSeries::new(
                    [(t0, r), (t1, r)],
                    BLACK.mix(0.5).stroke_width(canvas.stroke(1)),
                ))
                .map_err(|e| draw_err(path, e))?;
        }
        // Faint detail first, so the summaries are drawn over it.
        for faint in [true, false] {
            for (k, s) in panel.series.iter().enumerate() {
                if s.faint != faint {
                    continue;
                }
                let colour = PALETTE[s.colour.unwrap_or(k) % PALETTE.len()];
                let style = if faint {
                    colour.mix(FAINT_OPACITY).stroke_width(canvas.stroke(1))
                } else {
                    colour.stroke_width(canvas.stroke(2))
                };
                chart
                    .draw_series(LineSeries::new(
                        s.t_s
                            .iter()
                            .copied()
                            .zip(s.values.iter().copied())
                            .filter(|(t, v)| t.is_finite() && v.is_finite()),
                        style,
                    ))
                    .map_err(|e| draw_err(path, e))?;
            }
        }
    }
    root.present().map_err(|e| draw_err(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_over_each_second_of_a_pwm_is_its_duty_cycle() {
        // A command sampled at 10 Hz that is 0.8 for 3 of every 10 ticks
        // and 0 otherwise averages to 0.24 in every second.
        let t: Vec<f64> = (0..50).map(|k| f64::from(k) * 0.1).collect();
        let v: Vec<f64> = (0..50)
            .map(|k| if k % 10 < 3 { 0.8 } else { 0.0 })
            .collect();
        let m = Series::new("pwm", t, v)
            .with_colour(1)
            .means_over(1.0, "mean");
        assert_eq!(m.t_s.len(), 10);
        assert_eq!(m.colour, Some(1));
        for (k, pair) in m.values.chunks(2).enumerate() {
            assert!((pair[0] - 0.24).abs() < 1e-12, "second {k}: {pair:?}");
            assert_eq!(pair[0], pair[1]);
        }
        // Held over each window: a step from its start to its end.
        assert!((m.t_s[0] - 0.0).abs() < 1e-12 && (m.t_s[1] - 1.0).abs() < 1e-12);
        assert!((m.t_s[8] - 4.0).abs() < 1e-12 && (m.t_s[9] - 5.0).abs() < 1e-12);
    }

    #[test]
    fn means_skip_missing_values_and_empty_windows() {
        let s = Series::new("x", vec![0.0, 0.5, 2.5], vec![1.0, f64::NAN, 3.0]);
        let m = s.means_over(1.0, "m");
        // Seconds 0 and 2 have values, second 1 none.
        assert_eq!(m.t_s, vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(m.values, vec![1.0, 1.0, 3.0, 3.0]);
        assert!(Series::new("e", vec![], vec![])
            .means_over(1.0, "m")
            .t_s
            .is_empty());
        assert!(s.means_over(0.0, "m").t_s.is_empty());
    }

    #[test]
    fn legends_list_the_reference_then_bold_then_faint_lines() {
        let series = [
            Series::new("pulses", vec![0.0], vec![0.0])
                .with_colour(1)
                .faint(),
            Series::new("learned", vec![0.0], vec![0.0]),
            Series::new("", vec![0.0], vec![0.0]),
        ];
        let panel = Panel {
            y_label: "command",
            series: &series,
            reference: Some((2.0, "target")),
        };
        let labels: Vec<String> = entries(&panel).into_iter().map(|e| e.label).collect();
        assert_eq!(labels, ["target", "learned", "pulses"]);
    }
}
