//! Plots fit for a report, as SVG and as PNG: the paper's Fig. 6 curves of a study, the
//! risk map along the bridge with its supports, a run's time histories in panels by
//! unit with the summary window shaded and the lane limit drawn, and fragility curves
//! with their observed fractions.
//!
//! A [`Figure`] says what is shown ([`charts`] builds one from results); `layout` places
//! it, legends beside the data and never over it; [`Figure::to_svg`] writes it and
//! [`Figure::to_png`] rasterises that SVG in-process with the embedded font. Pure: no I/O.

pub mod charts;
mod figure;
mod font;
mod layout;
mod raster;
mod svg;

pub use charts::{
    displacement_curves, fragility, history, risk_map, RunContext, DEFAULT_HISTORY_CHANNELS,
};
pub use figure::{Band, Colour, Figure, Line, Mark, Marker, Panel, Reference, Style, PALETTE};
#[cfg(test)]
use layout::{Layout, Rect};
pub use raster::PlotError;

/// Device pixels per SVG pixel of a PNG: twice the SVG's size, for print.
pub const PNG_SCALE: f32 = 2.0;

/// The two ways a plot is served.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `image/svg+xml`: text, scalable, its font the viewer's.
    Svg,
    /// `image/png`: pixels at [`PNG_SCALE`], the embedded font.
    Png,
}

impl Format {
    /// The media type of the format.
    pub fn media_type(self) -> &'static str {
        match self {
            Format::Svg => "image/svg+xml",
            Format::Png => "image/png",
        }
    }

    /// The file extension, without its dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Svg => "svg",
            Format::Png => "png",
        }
    }
}

impl Figure {
    /// Where everything goes, in SVG pixels.
    #[cfg(test)]
    fn layout(&self) -> Layout {
        layout::layout(self)
    }

    /// The figure as an SVG document.
    pub fn to_svg(&self) -> String {
        svg::render(self, &layout::layout(self))
    }

    /// The figure as a PNG image at [`PNG_SCALE`].
    pub fn to_png(&self) -> Result<Vec<u8>, PlotError> {
        raster::png(&self.to_svg(), PNG_SCALE)
    }

    /// The figure's bytes in `format`.
    pub fn render(&self, format: Format) -> Result<Vec<u8>, PlotError> {
        match format {
            Format::Svg => Ok(self.to_svg().into_bytes()),
            Format::Png => self.to_png(),
        }
    }
}

#[cfg(test)]
mod tests;
