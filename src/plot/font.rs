//! The one font of every plot, embedded: DejaVu Sans, subset to the Latin, Greek and
//! Cyrillic scripts and the punctuation and symbols of units (`font/README.md` says how),
//! so that a PNG renders the same on any machine, offline.

/// The font file.
pub const DATA: &[u8] = include_bytes!("font/DejaVuSans-subset.ttf");

/// Its family name, as the SVG asks for it (with fallbacks for viewers without it).
pub const FAMILY: &str = "DejaVu Sans";

/// The advance width of `text` at `size` [px] in the embedded font; characters it lacks
/// count as an average glyph (0.6 em).
pub fn width(text: &str, size: f64) -> f64 {
    use skrifa::{instance::LocationRef, instance::Size, MetadataProvider};
    let Ok(font) = skrifa::FontRef::new(DATA) else {
        return 0.6 * size * text.chars().count() as f64;
    };
    let charmap = font.charmap();
    let metrics = font.glyph_metrics(Size::new(size as f32), LocationRef::default());
    text.chars()
        .map(|c| {
            charmap
                .map(c)
                .and_then(|g| metrics.advance_width(g))
                .map_or(0.6 * size, f64::from)
        })
        .sum()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_embedded_font_has_the_glyphs_of_units_and_names() {
        use skrifa::MetadataProvider;
        let charmap = skrifa::FontRef::new(super::DATA).unwrap().charmap();
        for c in "m/s² −0.5 θ β — Ångström Ž Привет ±≤≥×".chars() {
            assert!(charmap.map(c).is_some(), "{c:?}");
        }
        // DejaVu Sans's advances: `m` is wider than `i`, 100 px of `0` are 63.6 em-%.
        assert!(super::width("m", 10.0) > super::width("i", 10.0));
        assert!((super::width("0", 100.0) - 63.6).abs() < 0.5);
    }
}
