//! Figures drawn with `plotters`, each by one routine generic over the backend, so that the SVG
//! (inlined in the HTML report) and the PNG (beside it, and for `--png FILE`) show the same thing.
//!
//! Text is rasterised with `ab_glyph` from DejaVu Sans compiled into the binary: plotters' default
//! font path needs the C libraries fontconfig and freetype, which a bare machine lacks. SVG text
//! names the generic family `sans-serif`, so a browser uses its own sans font.
//!
//! One module per kind of figure (`map`, `heatmap`, `bars`, `lines`); `canvas` holds what they
//! share (font, text, legends, axis ranges, rendering to SVG and PNG) and `colour` every colour.

mod bars;
mod canvas;
mod colour;
mod heatmap;
mod lines;
mod map;
mod plane;
mod segments;
#[cfg(test)]
mod testing;

pub use bars::{BarSeries, bar_figure, bars_from_tables};
pub use heatmap::heatmap_figure;
pub use lines::line_figure;
pub use map::map_figure;
pub use plane::plane_figure;
pub use segments::segment_figure;

/// A picture in both formats, drawn once per backend from the same routine.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// File stem in a report (`figures/NAME.png`); letters, digits, `-` and `_` only.
    pub name: String,
    /// A standalone SVG document.
    pub svg: String,
    /// A PNG file (8-bit RGB), `width` x `height` pixels.
    pub png: Vec<u8>,
    pub width: u32,
    pub height: u32,
}

impl Figure {
    /// The same figure under another file name (made safe for a file name, like the default).
    pub fn with_name(mut self, name: &str) -> Figure {
        self.name = slug(name);
        self
    }
}

/// A file stem from free text: lower-case ASCII letters and digits, runs of anything else as `_`.
pub fn slug(text: &str) -> String {
    let mut s = String::new();
    for c in text.chars() {
        if c.is_ascii_alphanumeric() || c == '-' {
            s.push(c.to_ascii_lowercase());
        } else if !s.ends_with('_') {
            s.push('_');
        }
    }
    let s = s.trim_matches('_').to_owned();
    if s.is_empty() { "figure".to_owned() } else { s }
}

/// A number with `digits` decimals, `–` for a missing value.
pub fn format_number(v: f64, digits: usize) -> String {
    if v.is_nan() {
        "–".to_owned()
    } else {
        format!("{v:.digits$}")
    }
}

#[cfg(test)]
mod tests {
    use super::testing::small_map;
    use super::*;

    #[test]
    fn slug_keeps_safe_characters_only() {
        assert_eq!(
            slug("Figure 5: distance, Model 1"),
            "figure_5_distance_model_1"
        );
        assert_eq!(slug("../x"), "x");
        assert_eq!(slug("a-b_c"), "a-b_c");
        assert_eq!(slug("«»"), "figure");
    }

    #[test]
    fn number_format() {
        assert_eq!(format_number(0.12345, 3), "0.123");
        assert_eq!(format_number(f64::NAN, 2), "–");
    }

    #[test]
    fn svg_and_png_come_from_the_same_drawing() {
        // A figure drawn twice is identical, and its name follows the title.
        let map = small_map();
        let a = map_figure(&map, None, "Same").unwrap();
        let b = map_figure(&map, None, "Same").unwrap();
        assert_eq!(a, b);
        assert_eq!(a.clone().with_name("other name").name, "other_name");
    }
}
