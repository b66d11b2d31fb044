//! Legends in a strip of their own above a chart, so that no legend covers
//! data and no trace covers a legend (plotters' series labels sit inside
//! the plotting area).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::canvas::Canvas;

/// What an entry's sample looks like.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Swatch {
    /// A line of this colour, width (pixels at 100 dpi) and opacity.
    Line(RGBColor, u32, f64),
    /// A filled band under a line of the same colour.
    Band(RGBColor),
}

/// One legend entry.
#[derive(Debug, Clone)]
pub(crate) struct Entry {
    pub label: String,
    pub swatch: Swatch,
}

const FONT_POINTS: u32 = 12;
const SWATCH_PX: u32 = 22;
const GAP_PX: u32 = 6;
const SPACING_PX: u32 = 18;
const ROW_PX: u32 = 18;

/// Entries placed in rows of at most `width` pixels: each row's entries
/// with their x offsets.
fn layout<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    canvas: Canvas,
    entries: &[Entry],
    width: u32,
) -> Vec<Vec<(i32, usize)>> {
    let font = canvas.font(FONT_POINTS);
    let mut rows: Vec<Vec<(i32, usize)>> = Vec::new();
    let mut x = 0u32;
    for (k, e) in entries.iter().enumerate() {
        // A text the font cannot measure is laid out as 7 pixels a character.
        let text_w = area
            .estimate_text_size(&e.label, &font)
            .map_or(7 * e.label.chars().count() as u32, |(w, _)| w);
        let entry_w = canvas.px(SWATCH_PX) + canvas.px(GAP_PX) + text_w;
        if rows.is_empty() || (x > 0 && x + entry_w > width) {
            rows.push(Vec::new());
            x = 0;
        }
        if let Some(row) = rows.last_mut() {
            row.push((x as i32, k));
        }
        x += entry_w + canvas.px(SPACING_PX);
    }
    rows
}

/// Height in pixels of the legend strip for `entries` in `width` pixels
/// (0 with no entries).
pub(crate) fn height<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    canvas: Canvas,
    entries: &[Entry],
    width: u32,
) -> u32 {
    let rows = layout(area, canvas, entries, width).len() as u32;
    if rows == 0 {
        0
    } else {
        rows * canvas.px(ROW_PX) + canvas.px(4)
    }
}

/// Draw `entries` in `area`, in rows, starting `left` pixels in (where the
/// chart's plotting area begins).
pub(crate) fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    canvas: Canvas,
    entries: &[Entry],
    left: i32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let width = area.dim_in_pixel().0.saturating_sub(left.max(0) as u32);
    let font = canvas
        .font(FONT_POINTS)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (r, row) in layout(area, canvas, entries, width).iter().enumerate() {
        let y =
            canvas.offset(2) + (r as i32) * canvas.px(ROW_PX) as i32 + canvas.px(ROW_PX) as i32 / 2;
        for (x, k) in row {
            let e = &entries[*k];
            let x0 = left + x;
            let x1 = x0 + canvas.px(SWATCH_PX) as i32;
            match e.swatch {
                Swatch::Line(colour, width, opacity) => area.draw(&PathElement::new(
                    [(x0, y), (x1, y)],
                    colour.mix(opacity).stroke_width(canvas.stroke(width)),
                ))?,
                Swatch::Band(colour) => {
                    let half = canvas.offset(5);
                    area.draw(&Rectangle::new(
                        [(x0, y - half), (x1, y + half)],
                        colour.mix(0.2).filled(),
                    ))?;
                    area.draw(&PathElement::new(
                        [(x0, y), (x1, y)],
                        colour.stroke_width(canvas.stroke(2)),
                    ))?;
                }
            }
            area.draw(&Text::new(
                e.label.clone(),
                (x1 + canvas.px(GAP_PX) as i32, y),
                font.clone(),
            ))?;
        }
    }
    Ok(())
}
