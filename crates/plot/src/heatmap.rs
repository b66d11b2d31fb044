//! Policies as heat maps of the command over `(d, v)`, side by side, with a
//! labelled colour bar: the layout of the paper's Fig. 5.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::canvas::{Canvas, Resolution};
use crate::ticks::TickedAxis;
use crate::{draw_err, register_font, PlotError};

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

/// The motors' command range, both ways (the brief: commands in [-0.8, 0.8]).
const COMMAND_LIMIT: f64 = 0.8;

/// Blue (-0.8, down) through white (0) to red (+0.8, up).
fn action_colour(a: f64) -> RGBColor {
    let t = (a / COMMAND_LIMIT).clamp(-1.0, 1.0);
    let fade = |full: u8| (255.0 - (255.0 - f64::from(full)) * t.abs()) as u8;
    if t >= 0.0 {
        RGBColor(255, fade(40), fade(40))
    } else {
        RGBColor(fade(40), fade(90), 255)
    }
}

/// Panel size at 100 dpi, pixels; the colour bar takes `BAR_PX` beside them.
const PANEL_PX: (u32, u32) = (460, 460);
const BAR_PX: u32 = 110;

/// Side-by-side heat maps of policies (`x`: v in m/s, `y`: d in m) with a
/// colour bar of the command. PNG at `resolution`, or SVG if `path` ends in
/// `.svg`.
pub fn policy_heatmaps(
    path: &Path,
    resolution: Resolution,
    title: &str,
    panels: &[Heatmap],
) -> Result<(), PlotError> {
    for p in panels {
        let ascending = |g: &[f64]| g.windows(2).all(|w| w[0] < w[1]);
        if p.d_m.len() < 2
            || p.v_mps.len() < 2
            || p.actions.len() != p.d_m.len() * p.v_mps.len()
            || !ascending(&p.d_m)
            || !ascending(&p.v_mps)
        {
            return Err(PlotError::Data {
                path: path.display().to_string(),
                reason: format!(
                    "panel `{}`: {} actions for a {} x {} grid (at least 2 x 2, ascending)",
                    p.title,
                    p.actions.len(),
                    p.d_m.len(),
                    p.v_mps.len()
                ),
            });
        }
    }
    register_font();
    let size = (PANEL_PX.0 * panels.len().max(1) as u32 + BAR_PX, PANEL_PX.1);
    if path.extension().is_some_and(|e| e == "svg") {
        let canvas = Canvas::new(Resolution::SCREEN);
        let root = SVGBackend::new(path, canvas.size(size)).into_drawing_area();
        draw(root, canvas, path, title, panels)
    } else {
        let canvas = Canvas::new(resolution);
        let root = BitMapBackend::new(path, canvas.size(size)).into_drawing_area();
        draw(root, canvas, path, title, panels)
    }
}

fn draw<DB: DrawingBackend<ErrorType: 'static>>(
    root: DrawingArea<DB, Shift>,
    canvas: Canvas,
    path: &Path,
    title: &str,
    panels: &[Heatmap],
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let root = root
        .titled(title, canvas.font(22))
        .map_err(|e| draw_err(path, e))?;
    let (main, bar_area) =
        root.split_horizontally(root.dim_in_pixel().0.saturating_sub(canvas.px(BAR_PX)));
    let areas = main.split_evenly((1, panels.len().max(1)));
    for (area, p) in areas.iter().zip(panels) {
        // Cell k spans half a grid step either side of its node.
        let half = |g: &[f64], k: usize| {
            let step = (g[g.len() - 1] - g[0]) / (g.len() - 1) as f64;
            (g[k] - step / 2.0, g[k] + step / 2.0)
        };
        let (v0, _) = half(&p.v_mps, 0);
        let (_, v1) = half(&p.v_mps, p.v_mps.len() - 1);
        let (d0, _) = half(&p.d_m, 0);
        let (_, d1) = half(&p.d_m, p.d_m.len() - 1);
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, canvas.font(16))
            .margin(canvas.px(8))
            .margin_right(canvas.px(18))
            .x_label_area_size(canvas.px(40))
            .y_label_area_size(canvas.px(52))
            .build_cartesian_2d(
                TickedAxis::linear(v0, v1, 10),
                TickedAxis::linear(d0, d1, 10),
            )
            .map_err(|e| draw_err(path, e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("v (m/s)")
            .y_desc("d = h - h* (m)")
            .label_style(canvas.font(12))
            .axis_desc_style(canvas.font(13))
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
    draw_colour_bar(&bar_area, canvas).map_err(|e| draw_err(path, e))?;
    root.present().map_err(|e| draw_err(path, e))
}

/// The colour bar: the command from +0.8 (top) to -0.8, its ticks, and what
/// it is.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    canvas: Canvas,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let top = canvas.offset(44);
    let bottom = area.dim_in_pixel().1 as i32 - canvas.offset(52);
    let x0 = canvas.offset(16);
    let bar_w = canvas.offset(18);
    area.draw(&Text::new(
        "command",
        (canvas.offset(8), top - canvas.offset(8)),
        canvas.font(13).pos(Pos::new(HPos::Left, VPos::Bottom)),
    ))?;
    let height = f64::from((bottom - top).max(1));
    let value_y =
        |a: f64| top + ((COMMAND_LIMIT - a) / (2.0 * COMMAND_LIMIT) * height).round() as i32;
    let steps = 64;
    for s in 0..steps {
        let a = COMMAND_LIMIT - 2.0 * COMMAND_LIMIT * (f64::from(s) + 0.5) / f64::from(steps);
        let y0 = top + (height * f64::from(s) / f64::from(steps)) as i32;
        let y1 = top + (height * f64::from(s + 1) / f64::from(steps)).ceil() as i32;
        area.draw(&Rectangle::new(
            [(x0, y0), (x0 + bar_w, y1)],
            action_colour(a).filled(),
        ))?;
    }
    area.draw(&Rectangle::new(
        [(x0, top), (x0 + bar_w, bottom)],
        BLACK.mix(0.4).stroke_width(1),
    ))?;
    let label = canvas.font(12).pos(Pos::new(HPos::Left, VPos::Center));
    for (a, text) in [
        (0.8, "+0.8 up"),
        (0.4, "+0.4"),
        (0.0, "0"),
        (-0.4, "-0.4"),
        (-0.8, "-0.8 down"),
    ] {
        let y = value_y(a);
        area.draw(&PathElement::new(
            [(x0 + bar_w, y), (x0 + bar_w + canvas.offset(4), y)],
            BLACK.stroke_width(1),
        ))?;
        area.draw(&Text::new(
            text,
            (x0 + bar_w + canvas.offset(7), y),
            label.clone(),
        ))?;
    }
    Ok(())
}
