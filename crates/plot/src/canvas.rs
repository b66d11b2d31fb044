//! How large a figure is drawn: its resolution, and the pixel sizes of text,
//! lines and margins that follow from it.

use plotters::style::{FontFamily, IntoFont, TextStyle};

use crate::PlotError;

/// Dots per inch of a PNG. Every figure has a fixed size in inches (a time
/// series 9 x 5.6 in), so a higher resolution gives more pixels, not smaller
/// text: at the default 100 dpi a time series is 900 x 560 pixels, at 300
/// dpi (print) 2700 x 1680. SVGs are vectors and ignore it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resolution {
    dpi: u32,
}

impl Resolution {
    /// Screen resolution, 100 dpi: the figures' size in pixels before
    /// resolutions existed.
    pub const SCREEN: Resolution = Resolution { dpi: 100 };
    /// Lowest resolution accepted: below it the 12-point labels are a few
    /// pixels high.
    pub const MIN_DPI: u32 = 50;
    /// Highest resolution accepted: 600 dpi is a print shop's finest; a time
    /// series is then 5400 x 3360 pixels (54 MB while drawn).
    pub const MAX_DPI: u32 = 600;

    /// A resolution of `dpi` dots per inch, from 50 to 600.
    pub fn from_dpi(dpi: u32) -> Result<Resolution, PlotError> {
        if (Self::MIN_DPI..=Self::MAX_DPI).contains(&dpi) {
            Ok(Resolution { dpi })
        } else {
            Err(PlotError::Resolution {
                dpi,
                min: Self::MIN_DPI,
                max: Self::MAX_DPI,
            })
        }
    }

    /// Dots per inch.
    pub fn dpi(self) -> u32 {
        self.dpi
    }
}

impl Default for Resolution {
    fn default() -> Self {
        Self::SCREEN
    }
}

/// Pixel sizes at one resolution: every length in the figures is given in
/// pixels at 100 dpi and scaled here.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Canvas {
    scale: f64,
}

impl Canvas {
    pub fn new(resolution: Resolution) -> Canvas {
        Canvas {
            scale: f64::from(resolution.dpi) / f64::from(Resolution::SCREEN.dpi),
        }
    }

    /// `n` pixels at 100 dpi, at this resolution.
    pub fn px(self, n: u32) -> u32 {
        ((f64::from(n) * self.scale).round() as u32).max(1)
    }

    /// `n` as a signed pixel offset.
    pub fn offset(self, n: i32) -> i32 {
        (f64::from(n) * self.scale).round() as i32
    }

    /// A figure's size in pixels from its size at 100 dpi.
    pub fn size(self, (w, h): (u32, u32)) -> (u32, u32) {
        (self.px(w), self.px(h))
    }

    /// The bundled sans-serif font at `points` (pixels at 100 dpi).
    pub fn font(self, points: u32) -> TextStyle<'static> {
        FontFamily::SansSerif
            .into_font()
            .resize(f64::from(points) * self.scale)
            .into()
    }

    /// A line `width` pixels wide at 100 dpi.
    pub fn stroke(self, width: u32) -> u32 {
        self.px(width)
    }
}
