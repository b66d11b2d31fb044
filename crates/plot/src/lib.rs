//! # blimp-plot: figures that need no system font library
//!
//! Plots are drawn with `plotters` (no default features) and DejaVu Sans,
//! bundled in `assets/` under its own free licence
//! (`assets/DejaVuSans-LICENSE.txt`), registered once through `ab_glyph`.
//!
//! * [`policy_heatmaps`]: actions over `(d, v)`, one panel per policy (paper, Fig. 5);
//! * [`time_series_with_panel`]: traces against time above a second panel (Fig. 4, 6);
//! * [`curves_with_bands`]: means with confidence bands, on a linear or
//!   logarithmic time axis (Fig. 2, 3).
//!
//! Every figure has a size in inches and is drawn at a [`Resolution`] (100
//! dpi for the screen, 300 for print) as PNG, or as SVG when the path ends
//! in `.svg`; [`png_and_svg`] writes both. Legends sit in a strip above the
//! chart, never on the data; ticks are 1-2-5 steps labelled with the
//! decimals they need.
//!
//! ```no_run
//! use blimp_plot::{policy_heatmaps, Heatmap, Resolution};
//!
//! let d: Vec<f64> = (0..31).map(|i| -1.5 + 0.1 * i as f64).collect();
//! let v: Vec<f64> = (0..13).map(|j| -0.3 + 0.05 * j as f64).collect();
//! let actions: Vec<f64> = d.iter().flat_map(|d| v.iter().map(move |v| (-d - 2.0 * v).clamp(-0.8, 0.8))).collect();
//! let panel = Heatmap { title: "a PD law".into(), d_m: d, v_mps: v, actions };
//! policy_heatmaps(std::path::Path::new("policy.png"), Resolution::SCREEN, "Policy", &[panel])?;
//! # Ok::<(), blimp_plot::PlotError>(())
//! ```
#![deny(missing_docs)]

mod bands;
mod canvas;
mod heatmap;
mod legend;
mod series;
mod ticks;

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::style::{FontStyle, RGBColor};

pub use bands::{curves_with_bands, Band, BandAxes};
pub use canvas::Resolution;
pub use heatmap::{policy_heatmaps, Heatmap};
pub use series::{time_series_with_panel, Panel, Series};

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
    /// A resolution outside the accepted range.
    #[error("a resolution of {dpi} dpi is outside {min}-{max} dpi")]
    Resolution {
        /// The resolution asked for.
        dpi: u32,
        /// Lowest accepted.
        min: u32,
        /// Highest accepted.
        max: u32,
    },
}

fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType font compiled into the binary; if
        // registration failed, text would be missing, not the figure.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The palette of lines and bands (matplotlib's first four "tab" colours,
/// which stay apart for most colour-blind readers).
const PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

fn draw_err(path: &Path, e: impl std::error::Error + Send + Sync + 'static) -> PlotError {
    PlotError::Draw {
        path: path.display().to_string(),
        source: Box::new(e),
    }
}

/// Draw a figure twice, as `STEM.png` at `resolution` and as `STEM.svg`;
/// returns the two paths.
pub fn png_and_svg(
    stem: &Path,
    resolution: Resolution,
    draw: impl Fn(&Path, Resolution) -> Result<(), PlotError>,
) -> Result<[PathBuf; 2], PlotError> {
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(&png, resolution)?;
    draw(&svg, resolution)?;
    Ok([png, svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The figures print PD²-T₂, ≤ and the like: the bundled font must have them.
    #[test]
    fn the_bundled_font_has_the_glyphs_the_figures_print() {
        use ab_glyph::Font;
        let font = ab_glyph::FontRef::try_from_slice(FONT).expect("the bundled font parses");
        for c in ['²', '₂', '≤', '±', 'ε', '°'] {
            assert_ne!(font.glyph_id(c).0, 0, "DejaVu Sans lacks {c}");
        }
    }

    fn panel() -> Heatmap {
        let d: Vec<f64> = (0..5).map(|i| -1.0 + 0.5 * f64::from(i)).collect();
        let v: Vec<f64> = (0..3).map(|j| -0.2 + 0.2 * f64::from(j)).collect();
        let actions = d
            .iter()
            .flat_map(|d| v.iter().map(move |v| (-d - v).clamp(-0.8, 0.8)))
            .collect();
        Heatmap {
            title: "a PD law".into(),
            d_m: d,
            v_mps: v,
            actions,
        }
    }

    #[test]
    fn a_print_resolution_scales_the_pixels_and_svg_is_written_beside() {
        let dir = std::env::temp_dir().join(format!("blimp-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let series = [Series::new("h", vec![0.0, 1.0, 2.0], vec![0.5, 1.0, 2.0])];
        let draw = |path: &Path, r: Resolution| {
            time_series_with_panel(
                path,
                r,
                "t",
                Panel {
                    y_label: "height (m)",
                    series: &series,
                    reference: Some((2.0, "target")),
                },
                Panel {
                    y_label: "command",
                    series: &series,
                    reference: None,
                },
            )
        };
        let print = Resolution::from_dpi(300).expect("300 dpi");
        let [png, svg] = png_and_svg(&dir.join("trace"), print, draw).expect("drawn");
        let header = std::fs::read(&png).expect("png");
        // PNG IHDR: width and height, big-endian, at bytes 16..24.
        let width = u32::from_be_bytes([header[16], header[17], header[18], header[19]]);
        let height = u32::from_be_bytes([header[20], header[21], header[22], header[23]]);
        assert_eq!((width, height), (2700, 1680));
        let text = std::fs::read_to_string(&svg).expect("svg");
        assert!(
            text.contains("width=\"900\""),
            "{}",
            &text[..200.min(text.len())]
        );
        policy_heatmaps(&dir.join("policy.png"), Resolution::SCREEN, "p", &[panel()])
            .expect("heatmap");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn resolutions_outside_the_range_are_refused_by_name() {
        assert!(Resolution::from_dpi(49).is_err());
        assert!(Resolution::from_dpi(601).is_err());
        let e = Resolution::from_dpi(0).expect_err("0 dpi");
        assert_eq!(e.to_string(), "a resolution of 0 dpi is outside 50-600 dpi");
        assert_eq!(Resolution::default().dpi(), 100);
    }

    #[test]
    fn bad_data_is_refused_with_what_is_wrong() {
        let mut p = panel();
        p.actions.pop();
        let e =
            policy_heatmaps(Path::new("x.png"), Resolution::SCREEN, "p", &[p]).expect_err("short");
        assert!(e.to_string().contains("14 actions for a 5 x 3 grid"), "{e}");
        let mut p = panel();
        p.d_m.reverse();
        assert!(policy_heatmaps(Path::new("x.png"), Resolution::SCREEN, "p", &[p]).is_err());
        let band = Band {
            label: "b".into(),
            x: vec![0.0, 1.0],
            mean: vec![1.0, 2.0],
            lower: vec![0.5, 1.5],
            upper: vec![1.5, 2.5],
        };
        let e = curves_with_bands(
            Path::new("x.png"),
            Resolution::SCREEN,
            "t",
            BandAxes {
                x_label: "x",
                y_label: "y",
                log_x: true,
                reference: None,
            },
            &[band],
        )
        .expect_err("log of 0");
        assert!(e.to_string().contains("positive abscissae"), "{e}");
    }
}
