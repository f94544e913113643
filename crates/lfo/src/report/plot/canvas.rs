//! What every figure shares: the embedded font, text, titles, legends, colour bars, axis ranges,
//! and rendering one drawing to both SVG and PNG.

use super::Figure;
use super::colour::{INK, SOFT_INK, scale_colour};
use super::format_number;
use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos as Anchor, VPos};
use plotters::style::{FontStyle, register_font};
use std::sync::Once;

pub(super) const FONT: &str = "sans-serif";

pub(super) fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded fonts are valid TrueType files; a failure here would be a broken crate.
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .unwrap_or_else(|_| panic!("embedded DejaVu Sans does not parse"));
        register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
            .unwrap_or_else(|_| panic!("embedded DejaVu Sans Bold does not parse"));
    });
}

pub(super) type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// One picture, drawable on any backend.
pub(super) trait Drawing {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

pub(super) fn render(
    name: String,
    width: u32,
    height: u32,
    drawing: &impl Drawing,
) -> Result<Figure> {
    ensure_font();
    let fail = |what: &str, e: String| Error::Invalid(format!("figure '{name}': {what}: {e}"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail("svg", e.to_string()))?;
        drawing
            .draw(&root)
            .map_err(|e| fail("svg", e.to_string()))?;
        root.present().map_err(|e| fail("svg", e.to_string()))?;
    }
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail("png", e.to_string()))?;
        drawing
            .draw(&root)
            .map_err(|e| fail("png", e.to_string()))?;
        root.present().map_err(|e| fail("png", e.to_string()))?;
    }
    let png = encode_png(&rgb, width, height).map_err(|e| fail("png", e.to_string()))?;
    Ok(Figure {
        name,
        svg,
        png,
        width,
        height,
    })
}

pub(super) fn encode_png(
    rgb: &[u8],
    width: u32,
    height: u32,
) -> std::result::Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header()?;
        w.write_image_data(rgb)?;
        w.finish()?;
    }
    Ok(out)
}

pub(super) fn font(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FONT), size, FontStyle::Normal)
}

pub(super) fn bold(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FONT), size, FontStyle::Bold)
}

pub(super) fn text_style(
    f: FontDesc<'static>,
    colour: RGBColor,
    h: HPos,
    v: VPos,
) -> TextStyle<'static> {
    TextStyle {
        font: f,
        color: colour.to_backend_color(),
        pos: Anchor::new(h, v),
    }
}

/// Width in pixels of `text` in font `f` (the bitmap backend's measure, close to a browser's).
pub(super) fn text_width(f: &FontDesc<'_>, text: &str) -> u32 {
    ensure_font();
    f.box_size(text)
        .map(|(w, _)| w)
        .unwrap_or(text.len() as u32 * 8)
}

pub(super) const TITLE_SIZE: f64 = 22.0;
pub(super) const LABEL_SIZE: f64 = 17.0;
pub(super) const TICK_SIZE: f64 = 15.0;
pub(super) const TITLE_BAND: i32 = 42;

pub(super) fn draw_title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    width: i32,
) -> DrawResult<DB> {
    root.draw_text(
        title,
        &text_style(bold(TITLE_SIZE), INK, HPos::Center, VPos::Center),
        (width / 2, TITLE_BAND / 2),
    )
}

/// An axis tick: whole numbers without decimals, others with what they need (up to 3).
pub(super) fn tick_label(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        return format!("{}", x as i64);
    }
    let s = format!("{x:.3}");
    s.trim_end_matches('0').to_owned()
}

/// Decimals that show a table's values without clutter: 2 below 1000, none above.
pub(super) fn auto_digits(values: impl Iterator<Item = f64>) -> usize {
    let max = values
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    if max >= 1000.0 { 0 } else { 2 }
}

/// A vertical colour bar from `lo` (bottom) to `hi` (top), with its ends and middle labelled.
#[allow(clippy::too_many_arguments)]
pub(super) fn draw_colour_bar<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    stops: &[(u8, u8, u8)],
    reversed: bool,
    (x, y): (i32, i32),
    (w, h): (i32, i32),
    lo: f64,
    hi: f64,
    digits: usize,
    caption: &str,
) -> DrawResult<DB> {
    for py in 0..h {
        let mut t = 1.0 - py as f64 / (h - 1).max(1) as f64;
        if reversed {
            t = 1.0 - t;
        }
        let c = scale_colour(stops, t);
        root.draw(&Rectangle::new(
            [(x, y + py), (x + w, y + py + 1)],
            c.filled(),
        ))?;
    }
    root.draw(&Rectangle::new(
        [(x, y), (x + w, y + h)],
        SOFT_INK.stroke_width(1),
    ))?;
    let tick = text_style(font(TICK_SIZE), INK, HPos::Left, VPos::Center);
    let mid = (lo + hi) / 2.0;
    let mut shown: Vec<String> = Vec::new();
    for (v, py) in [(hi, y), (lo, y + h), (mid, y + h / 2)] {
        let label = format_number(v, digits);
        if shown.contains(&label) || (digits == 0 && v.fract() != 0.0) {
            continue;
        }
        shown.push(label);
        root.draw(&PathElement::new(
            [(x + w, py), (x + w + 4, py)],
            SOFT_INK.stroke_width(1),
        ))?;
        root.draw_text(&format_number(v, digits), &tick, (x + w + 7, py))?;
    }
    if !caption.is_empty() {
        root.draw_text(
            caption,
            &text_style(font(TICK_SIZE), SOFT_INK, HPos::Center, VPos::Bottom),
            (x + w / 2, y - 16),
        )?;
    }
    Ok(())
}

/// A row of legend entries `(swatch, label)` starting at `(x, y)`; returns nothing, draws left to right.
pub(super) fn draw_legend_row<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    entries: &[(Swatch, &str)],
) -> DrawResult<DB> {
    let f = font(TICK_SIZE);
    let style = text_style(f.clone(), INK, HPos::Left, VPos::Center);
    let mut cx = x;
    for (swatch, label) in entries {
        swatch.draw(root, (cx + 8, y))?;
        root.draw_text(label, &style, (cx + 22, y))?;
        cx += 22 + text_width(&f, label) as i32 + 22;
    }
    Ok(())
}

pub(super) fn legend_row_width(entries: &[(Swatch, &str)]) -> i32 {
    let f = font(TICK_SIZE);
    entries
        .iter()
        .map(|(_, l)| 44 + text_width(&f, l) as i32)
        .sum::<i32>()
        - 22
}

/// A legend marker, centred on a point.
#[derive(Clone, Copy)]
pub(super) enum Swatch {
    Box(RGBColor, Option<RGBColor>),
    Dot(RGBColor),
    Ring(RGBColor),
    Line(RGBColor),
}

impl Swatch {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        (x, y): (i32, i32),
    ) -> DrawResult<DB> {
        match *self {
            Swatch::Box(fill, border) => {
                root.draw(&Rectangle::new(
                    [(x - 7, y - 7), (x + 7, y + 7)],
                    fill.filled(),
                ))?;
                if let Some(b) = border {
                    root.draw(&Rectangle::new(
                        [(x - 7, y - 7), (x + 7, y + 7)],
                        b.stroke_width(1),
                    ))?;
                }
            }
            Swatch::Dot(c) => {
                root.draw(&Circle::new((x, y), 6, c.filled()))?;
                root.draw(&Circle::new((x, y), 6, INK.stroke_width(1)))?;
            }
            Swatch::Ring(c) => {
                root.draw(&Circle::new((x, y), 6, WHITE.filled()))?;
                root.draw(&Circle::new((x, y), 6, c.stroke_width(2)))?;
            }
            Swatch::Line(c) => {
                root.draw(&PathElement::new(
                    [(x - 9, y), (x + 9, y)],
                    c.stroke_width(3),
                ))?;
            }
        }
        Ok(())
    }
}

pub(super) fn legend_width<'a>(labels: impl Iterator<Item = &'a str>) -> i32 {
    let f = font(TICK_SIZE);
    labels.map(|l| text_width(&f, l) as i32).max().unwrap_or(0) + 44
}

/// The y range of a chart: from 0 (when `from_zero` and nothing is negative) to a little above the
/// largest value; probabilities and accuracies (everything in [0, 1]) get exactly [0, 1].
pub(super) fn value_range(values: impl Iterator<Item = f64>, from_zero: bool) -> (f64, f64) {
    let finite: Vec<f64> = values.filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return (0.0, 1.0);
    }
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if lo >= 0.0 && hi <= 1.0 && (from_zero || hi - lo > 0.2) {
        return (0.0, 1.0);
    }
    let lo = if from_zero { lo.min(0.0) } else { lo };
    let span = (hi - lo).max(hi.abs() * 1e-3).max(1e-9);
    let top = if hi > 0.0 || !from_zero {
        hi + span * 0.08
    } else {
        0.0
    };
    let bottom = if lo < 0.0 || !from_zero {
        lo - span * 0.08
    } else {
        0.0
    };
    let bottom = if from_zero && lo >= 0.0 { 0.0 } else { bottom };
    (bottom, top)
}

pub(super) fn draw_series_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    entries: &[(Swatch, &str)],
) -> DrawResult<DB> {
    let style = text_style(font(TICK_SIZE), INK, HPos::Left, VPos::Center);
    for (i, (swatch, label)) in entries.iter().enumerate() {
        let cy = y + i as i32 * 24;
        swatch.draw(root, (x + 9, cy))?;
        root.draw_text(label, &style, (x + 26, cy))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_ranges() {
        assert_eq!(value_range([0.2, 0.9].into_iter(), true), (0.0, 1.0));
        assert_eq!(value_range([0.2, 0.9].into_iter(), false), (0.0, 1.0));
        let (lo, hi) = value_range([2.0, 7.0, f64::NAN].into_iter(), true);
        assert_eq!(lo, 0.0);
        assert!((hi - 7.56).abs() < 1e-9, "{hi}");
        let (lo, hi) = value_range([-1.0, 3.0].into_iter(), true);
        assert!(
            (lo + 1.32).abs() < 1e-9 && (hi - 3.32).abs() < 1e-9,
            "{lo} {hi}"
        );
        assert_eq!(value_range(std::iter::empty(), true), (0.0, 1.0));
    }

    #[test]
    fn tick_labels_and_digits() {
        assert_eq!(auto_digits([0.5, 12.0].into_iter()), 2);
        assert_eq!(auto_digits([1500.0].into_iter()), 0);
        assert_eq!(tick_label(10.0), "10");
        assert_eq!(tick_label(2.5), "2.5");
        assert_eq!(tick_label(0.125), "0.125");
    }
}
