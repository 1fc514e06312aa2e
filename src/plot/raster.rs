//! SVG to PNG in-process: resvg with the embedded font and no system fonts, so the same
//! figure gives the same pixels on any machine and needs nothing installed.

use resvg::{tiny_skia, usvg};

use super::font;

/// Every text of a plot in the embedded font; nothing is looked up on the system.
struct EmbeddedFont;

impl usvg::FontResolver for EmbeddedFont {
    fn select_font(&self, _: &usvg::Font) -> Option<usvg::FontKey> {
        Some(usvg::FontKey(0))
    }

    fn select_fallback(
        &self,
        _: char,
        _: &usvg::Font,
        _: &[usvg::FontKey],
    ) -> Option<usvg::FontKey> {
        None
    }

    fn load(&self, _: usvg::FontKey) -> Option<usvg::FontData> {
        Some(usvg::FontData::new(font::DATA, 0))
    }
}

/// Why a figure could not be rasterised (a bug of ours, never of the request's data).
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The SVG we wrote did not parse.
    #[error("the plot's SVG did not parse: {0}")]
    Svg(#[from] usvg::Error),
    /// Its size in pixels is zero or too large.
    #[error("the plot is too large to rasterise ({0} x {1} px)")]
    Size(u32, u32),
    /// The encoder failed.
    #[error("the PNG could not be encoded: {0}")]
    Png(String),
}

/// `svg` as PNG, `scale` device pixels per SVG pixel.
pub fn png(svg: &str, scale: f32) -> Result<Vec<u8>, PlotError> {
    let options = usvg::Options {
        font_family: font::FAMILY.to_owned(),
        ..usvg::Options::default()
    };
    let resolvers = usvg::Resolvers {
        font: &EmbeddedFont,
        ..usvg::Resolvers::default()
    };
    let tree = usvg::Tree::from_str(svg, &options, &resolvers)?;
    let size = tree.size();
    let (w, h) = (
        (size.width() * scale).ceil() as u32,
        (size.height() * scale).ceil() as u32,
    );
    let mut pixmap = tiny_skia::Pixmap::new(w, h).ok_or(PlotError::Size(w, h))?;
    resvg::render(
        &tree,
        tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| PlotError::Png(e.to_string()))
}
