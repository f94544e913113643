//! Figures drawn with `plotters`, each by one routine generic over the backend, so that the SVG
//! (inlined in the HTML report) and the PNG (beside it, and for `--png FILE`) show the same thing.
//!
//! Text is rasterised with `ab_glyph` from DejaVu Sans compiled into the binary: plotters' default
//! font path needs the C libraries fontconfig and freetype, which a bare machine lacks. SVG text
//! names the generic family `sans-serif`, so a browser uses its own sans font.

use crate::error::{Error, Result};
use crate::report::Table;
use crate::world::{Map, Pos};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos as Anchor, VPos};
use plotters::style::{FontStyle, FontTransform, register_font};
use std::sync::Once;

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

const FONT: &str = "sans-serif";

fn ensure_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded fonts are valid TrueType files; a failure here would be a broken crate.
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .unwrap_or_else(|_| panic!("embedded DejaVu Sans does not parse"));
        register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
            .unwrap_or_else(|_| panic!("embedded DejaVu Sans Bold does not parse"));
    });
}

type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// One picture, drawable on any backend.
trait Drawing {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

fn render(name: String, width: u32, height: u32, drawing: &impl Drawing) -> Result<Figure> {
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

fn encode_png(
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

// ---------------------------------------------------------------------------------------------
// Colours and text

/// Tableau 10: distinct, colour-blind-friendly hues for series.
const PALETTE: [(u8, u8, u8); 10] = [
    (0x4E, 0x79, 0xA7),
    (0xF2, 0x8E, 0x2B),
    (0xE1, 0x57, 0x59),
    (0x76, 0xB7, 0xB2),
    (0x59, 0xA1, 0x4F),
    (0xED, 0xC9, 0x48),
    (0xB0, 0x7A, 0xA1),
    (0xFF, 0x9D, 0xA7),
    (0x9C, 0x75, 0x5F),
    (0xBA, 0xB0, 0xAC),
];

/// ColorBrewer YlGnBu: pale is worse, deep blue is better (heatmaps of results).
const GOOD_SCALE: [(u8, u8, u8); 7] = [
    (0xff, 0xff, 0xd9),
    (0xc7, 0xe9, 0xb4),
    (0x7f, 0xcd, 0xbb),
    (0x41, 0xb6, 0xc4),
    (0x1d, 0x91, 0xc0),
    (0x22, 0x5e, 0xa8),
    (0x0c, 0x2c, 0x84),
];

/// How often a cell was visited: ColorBrewer YlOrRd without its palest stop, so that a cell
/// visited once stands out from an unvisited one.
const VISIT_SCALE: &[(u8, u8, u8)] = &[
    HEAT_SCALE[1],
    HEAT_SCALE[2],
    HEAT_SCALE[3],
    HEAT_SCALE[4],
    HEAT_SCALE[5],
    HEAT_SCALE[6],
];

/// Position of a visit count on the scale from 1 visit (0) to the most visits (1).
fn visit_t(visits: u32, max: u32) -> f64 {
    if max <= 1 {
        0.0
    } else {
        (visits.max(1) - 1) as f64 / (max - 1) as f64
    }
}

/// ColorBrewer YlOrRd.
const HEAT_SCALE: [(u8, u8, u8); 7] = [
    (0xff, 0xff, 0xcc),
    (0xfe, 0xd9, 0x76),
    (0xfe, 0xb2, 0x4c),
    (0xfd, 0x8d, 0x3c),
    (0xfc, 0x4e, 0x2a),
    (0xe3, 0x1a, 0x1c),
    (0xb1, 0x00, 0x26),
];

const INK: RGBColor = RGBColor(0x22, 0x22, 0x22);
const SOFT_INK: RGBColor = RGBColor(0x55, 0x55, 0x55);
const OBSTACLE: RGBColor = RGBColor(0x3a, 0x3a, 0x3a);
const FREE: RGBColor = RGBColor(0xf2, 0xf2, 0xf2);
const GRID_LINE: RGBColor = RGBColor(0xd0, 0xd0, 0xd0);
const NAN_CELL: RGBColor = RGBColor(0xe0, 0xe0, 0xe0);
const START: RGBColor = RGBColor(0x1a, 0x98, 0x50);
const PATH: RGBColor = RGBColor(0x08, 0x30, 0x6b);

fn rgb((r, g, b): (u8, u8, u8)) -> RGBColor {
    RGBColor(r, g, b)
}

fn palette(i: usize) -> RGBColor {
    rgb(PALETTE[i % PALETTE.len()])
}

/// A colour mixed with white; `amount` 0 keeps it, 1 makes it white.
fn lighten(c: RGBColor, amount: f64) -> RGBColor {
    let mix = |v: u8| (v as f64 + (255.0 - v as f64) * amount).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// The colour at `t` in [0, 1] along a scale of evenly spaced stops.
fn scale_colour(stops: &[(u8, u8, u8)], t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let mix = |p: u8, q: u8| (p as f64 + (q as f64 - p as f64) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Dark text on light fills, white text on dark ones.
fn text_on(c: RGBColor) -> RGBColor {
    let lum = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
    if lum < 140.0 { WHITE } else { INK }
}

fn font(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FONT), size, FontStyle::Normal)
}

fn bold(size: f64) -> FontDesc<'static> {
    FontDesc::new(FontFamily::Name(FONT), size, FontStyle::Bold)
}

fn text_style(f: FontDesc<'static>, colour: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
    TextStyle {
        font: f,
        color: colour.to_backend_color(),
        pos: Anchor::new(h, v),
    }
}

/// Width in pixels of `text` in font `f` (the bitmap backend's measure, close to a browser's).
fn text_width(f: &FontDesc<'_>, text: &str) -> u32 {
    ensure_font();
    f.box_size(text)
        .map(|(w, _)| w)
        .unwrap_or(text.len() as u32 * 8)
}

const TITLE_SIZE: f64 = 22.0;
const LABEL_SIZE: f64 = 17.0;
const TICK_SIZE: f64 = 15.0;
const TITLE_BAND: i32 = 42;

fn draw_title<DB: DrawingBackend>(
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

/// A number with `digits` decimals, `–` for a missing value.
pub fn format_number(v: f64, digits: usize) -> String {
    if v.is_nan() {
        "–".to_owned()
    } else {
        format!("{v:.digits$}")
    }
}

/// An axis tick: whole numbers without decimals, others with what they need (up to 3).
fn tick_label(x: f64) -> String {
    if x.fract() == 0.0 && x.abs() < 1e15 {
        return format!("{}", x as i64);
    }
    let s = format!("{x:.3}");
    s.trim_end_matches('0').to_owned()
}

/// Decimals that show a table's values without clutter: 2 below 1000, none above.
fn auto_digits(values: impl Iterator<Item = f64>) -> usize {
    let max = values
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    if max >= 1000.0 { 0 } else { 2 }
}

/// A vertical colour bar from `lo` (bottom) to `hi` (top), with its ends and middle labelled.
#[allow(clippy::too_many_arguments)]
fn draw_colour_bar<DB: DrawingBackend>(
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
fn draw_legend_row<DB: DrawingBackend>(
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

fn legend_row_width(entries: &[(Swatch, &str)]) -> i32 {
    let f = font(TICK_SIZE);
    entries
        .iter()
        .map(|(_, l)| 44 + text_width(&f, l) as i32)
        .sum::<i32>()
        - 22
}

/// A legend marker, centred on a point.
#[derive(Clone, Copy)]
enum Swatch {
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

// ---------------------------------------------------------------------------------------------
// Maps

/// A map as a picture: obstacles dark, free cells light, the start marked. With a trajectory, each
/// cell is coloured by how often it was visited (a colour bar gives the scale) and the path is
/// drawn on top from the first position (the start marker) to the last (a ring); a jump between
/// non-adjacent cells (a new episode) breaks the line. Fails when a position is off the grid.
pub fn map_figure(map: &Map, trajectory: Option<&[Pos]>, title: &str) -> Result<Figure> {
    let rows = map.rows();
    let cols = map.cols();
    let mut visits = vec![0u32; rows * cols];
    if let Some(path) = trajectory {
        for p in path {
            if !map.contains(*p) {
                return Err(Error::Invalid(format!(
                    "figure '{title}': position {p} is outside the {rows} x {cols} map '{}'",
                    map.name()
                )));
            }
            visits[map.index(*p)] += 1;
        }
    }
    let start = match trajectory.and_then(|t| t.first()) {
        Some(p) => Some(*p),
        None => map.start().ok(),
    };
    let cell = (560 / rows.max(cols)).clamp(3, 36) as i32;
    let grid_w = cell * cols as i32;
    let grid_h = cell * rows as i32;
    let heat = trajectory.is_some_and(|t| !t.is_empty());
    let bar_band = if heat { 110 } else { 0 };
    let legend: Vec<(Swatch, &str)> = if heat {
        vec![
            (Swatch::Box(OBSTACLE, None), "obstacle"),
            (Swatch::Box(FREE, Some(GRID_LINE)), "not visited"),
            (Swatch::Line(PATH), "path"),
            (Swatch::Dot(START), "start"),
            (Swatch::Ring(PATH), "end"),
        ]
    } else {
        vec![
            (Swatch::Box(OBSTACLE, None), "obstacle"),
            (Swatch::Box(FREE, Some(GRID_LINE)), "free"),
            (Swatch::Dot(START), "start"),
        ]
    };
    let content_w = (grid_w + bar_band).max(legend_row_width(&legend));
    let title_w = text_width(&bold(TITLE_SIZE), title) as i32 + 40;
    let width = (content_w + 48).max(title_w).max(320);
    let height = TITLE_BAND + 8 + grid_h + 48;
    let drawing = MapDrawing {
        map,
        trajectory: trajectory.unwrap_or(&[]),
        visits,
        start,
        heat,
        cell,
        title,
        legend,
        width,
        height,
        bar_band,
    };
    render(slug(title), width as u32, height as u32, &drawing)
}

struct MapDrawing<'a> {
    map: &'a Map,
    trajectory: &'a [Pos],
    visits: Vec<u32>,
    start: Option<Pos>,
    heat: bool,
    cell: i32,
    title: &'a str,
    legend: Vec<(Swatch, &'a str)>,
    width: i32,
    height: i32,
    bar_band: i32,
}

impl Drawing for MapDrawing<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        draw_title(root, self.title, self.width)?;
        let (rows, cols, cell) = (self.map.rows(), self.map.cols(), self.cell);
        let grid_w = cell * cols as i32;
        let grid_h = cell * rows as i32;
        let x0 = (self.width - grid_w - self.bar_band) / 2;
        let y0 = TITLE_BAND + 8;
        let max_visits = self.visits.iter().copied().max().unwrap_or(0).max(1);
        let corner = |p: Pos| (x0 + p.col as i32 * cell, y0 + p.row as i32 * cell);
        let centre = |p: Pos| {
            let (x, y) = corner(p);
            (x + cell / 2, y + cell / 2)
        };
        for i in 0..rows * cols {
            let p = self.map.pos_of(i);
            let fill = if self.map.is_obstacle(p) {
                OBSTACLE
            } else if self.visits[i] > 0 {
                scale_colour(VISIT_SCALE, visit_t(self.visits[i], max_visits))
            } else {
                FREE
            };
            let (x, y) = corner(p);
            root.draw(&Rectangle::new(
                [(x, y), (x + cell, y + cell)],
                fill.filled(),
            ))?;
            if cell >= 6 && !self.map.is_obstacle(p) {
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell, y + cell)],
                    GRID_LINE.stroke_width(1),
                ))?;
            }
        }
        root.draw(&Rectangle::new(
            [(x0, y0), (x0 + grid_w, y0 + grid_h)],
            INK.stroke_width(1),
        ))?;

        let line = PATH.mix(0.85).stroke_width(((cell as u32) / 8).clamp(1, 3));
        let mut segment: Vec<(i32, i32)> = Vec::new();
        let mut prev: Option<Pos> = None;
        for &p in self.trajectory {
            if let Some(q) = prev {
                let adjacent = p.row.abs_diff(q.row) + p.col.abs_diff(q.col) <= 1;
                if !adjacent {
                    root.draw(&PathElement::new(std::mem::take(&mut segment), line))?;
                }
            }
            if prev != Some(p) {
                segment.push(centre(p));
            }
            prev = Some(p);
        }
        root.draw(&PathElement::new(segment, line))?;

        let r = (cell * 3 / 8).max(3);
        if let Some(s) = self.start {
            root.draw(&Circle::new(centre(s), r, START.filled()))?;
            root.draw(&Circle::new(centre(s), r, INK.stroke_width(1)))?;
        }
        if let Some(&end) = self.trajectory.last().filter(|_| self.trajectory.len() > 1) {
            root.draw(&Circle::new(centre(end), r, WHITE.filled()))?;
            root.draw(&Circle::new(centre(end), r, PATH.stroke_width(2)))?;
        }
        if self.heat {
            let bar_h = grid_h.clamp(60, 260);
            draw_colour_bar(
                root,
                VISIT_SCALE,
                false,
                (x0 + grid_w + 24, y0 + (grid_h - bar_h) / 2 + 10),
                (16, bar_h - 10),
                1.0,
                max_visits as f64,
                0,
                "visits",
            )?;
        }
        let lw = legend_row_width(&self.legend);
        draw_legend_row(
            root,
            ((self.width - lw) / 2, self.height - 22),
            &self.legend,
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Heatmaps

/// A table as a matrix of coloured cells with the number written in each (2 decimals), row and
/// column labels, and a colour bar. The colour runs from pale (worse) to deep blue (better), so
/// with `lower_is_better` small numbers are deep. The best cell of each column is outlined (with
/// rows as candidates and columns as cases, as in the thesis's Figures 5 and 6, it is the
/// winner). Missing values (NaN) are grey with `–`. Fails on a table whose cells do not match its
/// labels.
pub fn heatmap_figure(table: &Table, title: &str, lower_is_better: bool) -> Result<Figure> {
    check_table(table)?;
    let digits = auto_digits(table.cells.iter().flatten().copied());
    let tick = font(TICK_SIZE);
    let row_label_w = table
        .rows
        .iter()
        .map(|r| text_width(&tick, r))
        .max()
        .unwrap_or(0) as i32;
    let col_label_w = table
        .cols
        .iter()
        .map(|c| text_width(&tick, c))
        .max()
        .unwrap_or(0) as i32;
    let cell_text_w = table
        .cells
        .iter()
        .flatten()
        .map(|v| text_width(&font(TICK_SIZE), &format_number(*v, digits)))
        .max()
        .unwrap_or(0) as i32;
    let cell_w = (cell_text_w + 18).max(64).max((col_label_w + 12).min(120));
    let rotate_cols = col_label_w + 8 > cell_w;
    let cell_h = 38;
    let col_band = if rotate_cols { col_label_w + 16 } else { 30 };
    let row_title_band = if table.row_title.is_empty() { 0 } else { 30 };
    let left = 20 + row_title_band + row_label_w + 12;
    let grid_w = cell_w * table.cols.len() as i32;
    let grid_h = cell_h * table.rows.len() as i32;
    let caption_w = text_width(&font(TICK_SIZE), "higher is better") as i32;
    let bar_band = 30 + (caption_w / 2).max(70) + 16;
    let title_w = text_width(&bold(TITLE_SIZE), title) as i32 + 40;
    let width = (left + grid_w + bar_band).max(title_w);
    let height = TITLE_BAND + 10 + grid_h + col_band + 16;
    let finite: Vec<f64> = table
        .cells
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if finite.is_empty() {
        (0.0, 1.0)
    } else {
        (lo, hi)
    };
    let drawing = HeatmapDrawing {
        table,
        title,
        lower_is_better,
        digits,
        cell_w,
        cell_h,
        left: left + (width - (left + grid_w + bar_band)) / 2,
        rotate_cols,
        width,
        lo,
        hi,
    };
    render(slug(title), width as u32, height as u32, &drawing)
}

fn check_table(table: &Table) -> Result<()> {
    if table.cells.len() != table.rows.len()
        || table.cells.iter().any(|r| r.len() != table.cols.len())
    {
        return Err(Error::Invalid(format!(
            "table '{}': {} rows x {} columns of labels but cells of another shape",
            table.name,
            table.rows.len(),
            table.cols.len()
        )));
    }
    if table.rows.is_empty() || table.cols.is_empty() {
        return Err(Error::Invalid(format!("table '{}' is empty", table.name)));
    }
    Ok(())
}

struct HeatmapDrawing<'a> {
    table: &'a Table,
    title: &'a str,
    lower_is_better: bool,
    digits: usize,
    cell_w: i32,
    cell_h: i32,
    left: i32,
    rotate_cols: bool,
    width: i32,
    lo: f64,
    hi: f64,
}

impl HeatmapDrawing<'_> {
    /// How good a value is, 0 (worst in the table) to 1 (best).
    fn goodness(&self, v: f64) -> f64 {
        let t = if self.hi > self.lo {
            (v - self.lo) / (self.hi - self.lo)
        } else {
            0.5
        };
        if self.lower_is_better { 1.0 - t } else { t }
    }

    fn best_row(&self, c: usize) -> Option<usize> {
        let mut best: Option<usize> = None;
        for r in 0..self.table.rows.len() {
            let v = self.table.cells[r][c];
            if v.is_nan() {
                continue;
            }
            let better = match best {
                None => true,
                Some(b) => {
                    let w = self.table.cells[b][c];
                    if self.lower_is_better { v < w } else { v > w }
                }
            };
            if better {
                best = Some(r);
            }
        }
        best
    }
}

impl Drawing for HeatmapDrawing<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        draw_title(root, self.title, self.width)?;
        let t = self.table;
        let (x0, y0) = (self.left, TITLE_BAND + 10);
        let (cw, ch) = (self.cell_w, self.cell_h);
        let grid_w = cw * t.cols.len() as i32;
        let grid_h = ch * t.rows.len() as i32;
        let best: Vec<Option<usize>> = (0..t.cols.len()).map(|c| self.best_row(c)).collect();
        for (r, row) in t.cells.iter().enumerate() {
            for (c, &v) in row.iter().enumerate() {
                let (x, y) = (x0 + c as i32 * cw, y0 + r as i32 * ch);
                let fill = if v.is_nan() {
                    NAN_CELL
                } else {
                    scale_colour(&GOOD_SCALE, self.goodness(v))
                };
                root.draw(&Rectangle::new([(x, y), (x + cw, y + ch)], fill.filled()))?;
                root.draw(&Rectangle::new(
                    [(x, y), (x + cw, y + ch)],
                    WHITE.stroke_width(1),
                ))?;
                let is_best = best[c] == Some(r);
                let f = if is_best {
                    bold(TICK_SIZE)
                } else {
                    font(TICK_SIZE)
                };
                root.draw_text(
                    &format_number(v, self.digits),
                    &text_style(f, text_on(fill), HPos::Center, VPos::Center),
                    (x + cw / 2, y + ch / 2),
                )?;
            }
        }
        for (c, r) in best.iter().enumerate() {
            if let Some(r) = r {
                let (x, y) = (x0 + c as i32 * cw, y0 + *r as i32 * ch);
                root.draw(&Rectangle::new(
                    [(x + 2, y + 2), (x + cw - 2, y + ch - 2)],
                    RGBColor(0xd6, 0x27, 0x28).stroke_width(2),
                ))?;
            }
        }
        root.draw(&Rectangle::new(
            [(x0, y0), (x0 + grid_w, y0 + grid_h)],
            SOFT_INK.stroke_width(1),
        ))?;
        let row_style = text_style(font(TICK_SIZE), INK, HPos::Right, VPos::Center);
        for (r, label) in t.rows.iter().enumerate() {
            root.draw_text(label, &row_style, (x0 - 8, y0 + r as i32 * ch + ch / 2))?;
        }
        for (c, label) in t.cols.iter().enumerate() {
            let x = x0 + c as i32 * cw + cw / 2;
            if self.rotate_cols {
                let style = text_style(
                    font(TICK_SIZE).transform(FontTransform::Rotate270),
                    INK,
                    HPos::Right,
                    VPos::Center,
                );
                root.draw_text(label, &style, (x, y0 + grid_h + 8))?;
            } else {
                root.draw_text(
                    label,
                    &text_style(font(TICK_SIZE), INK, HPos::Center, VPos::Top),
                    (x, y0 + grid_h + 8),
                )?;
            }
        }
        if !t.row_title.is_empty() {
            let style = text_style(
                font(LABEL_SIZE).transform(FontTransform::Rotate270),
                INK,
                HPos::Center,
                VPos::Center,
            );
            let row_label_w = t
                .rows
                .iter()
                .map(|r| text_width(&font(TICK_SIZE), r))
                .max()
                .unwrap_or(0) as i32;
            root.draw_text(
                &t.row_title,
                &style,
                (x0 - 20 - row_label_w - 8, y0 + grid_h / 2),
            )?;
        }
        let bar_h = grid_h.clamp(80, 240) - 24;
        draw_colour_bar(
            root,
            &GOOD_SCALE,
            self.lower_is_better,
            (x0 + grid_w + 22, y0 + (grid_h - bar_h) / 2 + 12),
            (16, bar_h),
            self.lo,
            self.hi,
            self.digits,
            if self.lower_is_better {
                "lower is better"
            } else {
                "higher is better"
            },
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Bars

/// One series of a grouped bar chart: one value per group (NaN: no bar).
#[derive(Debug, Clone, PartialEq)]
pub struct BarSeries {
    pub label: String,
    pub values: Vec<f64>,
    /// Index into the series palette; series that belong together (ours and the thesis's for one
    /// learner) share it.
    pub colour: usize,
    /// Drawn pale with a coloured outline: for reference values beside our own.
    pub light: bool,
}

impl BarSeries {
    pub fn new(label: impl Into<String>, values: Vec<f64>, colour: usize) -> BarSeries {
        BarSeries {
            label: label.into(),
            values,
            colour,
            light: false,
        }
    }

    /// The same series drawn pale.
    pub fn light(mut self) -> BarSeries {
        self.light = true;
        self
    }
}

/// Groups and series from a table: one group per row, one series per column. With `reference`
/// (the thesis's table of the same shape, matched by labels), each column gets a pale bar
/// labelled `COL (reference_label)` right after ours; cells missing from it are NaN (no bar), and a
/// column missing from it altogether gets no reference series.
pub fn bars_from_tables(
    ours: &Table,
    reference: Option<(&Table, &str)>,
) -> (Vec<String>, Vec<BarSeries>) {
    let groups = ours.rows.clone();
    let mut series = Vec::new();
    for (c, col) in ours.cols.iter().enumerate() {
        series.push(BarSeries::new(col.clone(), ours.column(c), c));
        if let Some((theirs, label)) = reference {
            let values: Vec<f64> = groups
                .iter()
                .map(|g| theirs.get(g, col).unwrap_or(f64::NAN))
                .collect();
            // A column the reference lacks (our own learners, the oracle) gets no empty series.
            if values.iter().any(|v| !v.is_nan()) {
                series.push(BarSeries::new(format!("{col} ({label})"), values, c).light());
            }
        }
    }
    (groups, series)
}

/// A grouped bar chart: along x one group per `groups` entry, in each one bar per series, with
/// a legend on the right. The y axis starts at 0 (or the smallest value, if negative). Fails when
/// a series does not have one value per group.
pub fn bar_figure(
    title: &str,
    y_label: &str,
    groups: &[String],
    series: &[BarSeries],
) -> Result<Figure> {
    if groups.is_empty() || series.is_empty() {
        return Err(Error::Invalid(format!(
            "figure '{title}': no groups or no series"
        )));
    }
    if let Some(s) = series.iter().find(|s| s.values.len() != groups.len()) {
        return Err(Error::Invalid(format!(
            "figure '{title}': series '{}' has {} values for {} groups",
            s.label,
            s.values.len(),
            groups.len()
        )));
    }
    let legend_w = legend_width(series.iter().map(|s| s.label.as_str()));
    let group_w = (series.len() as i32 * 11 + 24).max(90);
    let plot_w = (group_w * groups.len() as i32).max(420);
    let width = 90 + plot_w + 30 + legend_w;
    let height = 540.max(TITLE_BAND + 80 + series.len() as i32 * 24);
    let values = series.iter().flat_map(|s| s.values.iter().copied());
    let (lo, hi) = value_range(values, true);
    let drawing = BarDrawing {
        title,
        y_label,
        groups,
        series,
        width,
        legend_w,
        lo,
        hi,
    };
    render(slug(title), width as u32, height as u32, &drawing)
}

fn legend_width<'a>(labels: impl Iterator<Item = &'a str>) -> i32 {
    let f = font(TICK_SIZE);
    labels.map(|l| text_width(&f, l) as i32).max().unwrap_or(0) + 44
}

/// The y range of a chart: from 0 (when `from_zero` and nothing is negative) to a little above the
/// largest value; probabilities and accuracies (everything in [0, 1]) get exactly [0, 1].
fn value_range(values: impl Iterator<Item = f64>, from_zero: bool) -> (f64, f64) {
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

fn draw_series_legend<DB: DrawingBackend>(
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

struct BarDrawing<'a> {
    title: &'a str,
    y_label: &'a str,
    groups: &'a [String],
    series: &'a [BarSeries],
    width: i32,
    legend_w: i32,
    lo: f64,
    hi: f64,
}

impl BarDrawing<'_> {
    fn fill(&self, s: &BarSeries) -> RGBColor {
        let c = palette(s.colour);
        if s.light { lighten(c, 0.6) } else { c }
    }
}

impl Drawing for BarDrawing<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        draw_title(root, self.title, self.width)?;
        let (w, _) = root.dim_in_pixel();
        let body = root.margin(TITLE_BAND as u32, 10, 10, 0);
        let (plot_area, legend_area) = body.split_horizontally(w as i32 - self.legend_w - 10);
        let n = self.groups.len() as f64;
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..n, self.lo..self.hi)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .x_labels(0)
            .y_desc(self.y_label)
            .axis_desc_style(font(LABEL_SIZE).color(&INK))
            .label_style(font(TICK_SIZE).color(&INK))
            .y_labels(11)
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(0xe4, 0xe4, 0xe4))
            .draw()?;
        let k = self.series.len() as f64;
        let bar_w = 0.84 / k;
        for (si, s) in self.series.iter().enumerate() {
            let fill = self.fill(s);
            let edge = palette(s.colour);
            for (g, &v) in s.values.iter().enumerate() {
                if !v.is_finite() {
                    continue;
                }
                let x = g as f64 + 0.08 + si as f64 * bar_w;
                let base = 0.0f64.clamp(self.lo, self.hi);
                let rect = [(x, base), (x + bar_w * 0.92, v.clamp(self.lo, self.hi))];
                chart.draw_series(std::iter::once(Rectangle::new(rect, fill.filled())))?;
                if s.light {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(rect, edge.stroke_width(1))))?;
                }
            }
        }
        let axis_y = chart.backend_coord(&(0.0, self.lo)).1;
        let (left, _) = chart.backend_coord(&(0.0, self.lo));
        let (right, _) = chart.backend_coord(&(n, self.lo));
        root.draw(&PathElement::new(
            [(left, axis_y), (right, axis_y)],
            INK.stroke_width(1),
        ))?;
        let label = text_style(font(TICK_SIZE), INK, HPos::Center, VPos::Top);
        for (g, name) in self.groups.iter().enumerate() {
            let (x, y) = chart.backend_coord(&(g as f64 + 0.5, self.lo));
            root.draw_text(name, &label, (x, y + 8))?;
        }
        let entries: Vec<(Swatch, &str)> = self
            .series
            .iter()
            .map(|s| {
                (
                    Swatch::Box(self.fill(s), s.light.then(|| palette(s.colour))),
                    s.label.as_str(),
                )
            })
            .collect();
        draw_series_legend(&legend_area, (0, 30), &entries)
    }
}

// ---------------------------------------------------------------------------------------------
// Lines

/// A line chart, one line per named series of `(x, y)` points (drawn in the given order, with
/// markers when a series has few points), and a legend on the right. When every y lies in [0, 1]
/// (probabilities) the y axis is exactly [0, 1]. Fails when there is no point at all, or a
/// coordinate is not finite.
pub fn line_figure(
    series: &[(String, Vec<(f64, f64)>)],
    title: &str,
    x_label: &str,
    y_label: &str,
) -> Result<Figure> {
    let points = series.iter().flat_map(|(_, p)| p.iter());
    if let Some((x, y)) = points
        .clone()
        .find(|(x, y)| !x.is_finite() || !y.is_finite())
    {
        return Err(Error::Invalid(format!(
            "figure '{title}': point ({x}, {y}) is not finite"
        )));
    }
    if points.clone().next().is_none() {
        return Err(Error::Invalid(format!(
            "figure '{title}': no points to draw"
        )));
    }
    let xs = points.clone().map(|p| p.0);
    let x_lo = xs.clone().fold(f64::INFINITY, f64::min);
    let x_hi = xs.fold(f64::NEG_INFINITY, f64::max);
    let x_hi = if x_hi > x_lo { x_hi } else { x_lo + 1.0 };
    let (y_lo, y_hi) = value_range(points.map(|p| p.1), false);
    let legend_w = legend_width(series.iter().map(|(l, _)| l.as_str()));
    let width = 720 + legend_w;
    let height = 480.max(TITLE_BAND + 80 + series.len() as i32 * 24);
    let drawing = LineDrawing {
        series,
        title,
        x_label,
        y_label,
        width,
        legend_w,
        x: (x_lo, x_hi),
        y: (y_lo, y_hi),
    };
    render(slug(title), width as u32, height as u32, &drawing)
}

struct LineDrawing<'a> {
    series: &'a [(String, Vec<(f64, f64)>)],
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    width: i32,
    legend_w: i32,
    x: (f64, f64),
    y: (f64, f64),
}

impl Drawing for LineDrawing<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        draw_title(root, self.title, self.width)?;
        let (w, _) = root.dim_in_pixel();
        let body = root.margin(TITLE_BAND as u32, 10, 10, 0);
        let (plot_area, legend_area) = body.split_horizontally(w as i32 - self.legend_w - 10);
        let mut chart = ChartBuilder::on(&plot_area)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(self.x.0..self.x.1, self.y.0..self.y.1)?;
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .axis_desc_style(font(LABEL_SIZE).color(&INK))
            .label_style(font(TICK_SIZE).color(&INK))
            .y_labels(11)
            .x_label_formatter(&|x| tick_label(*x))
            .light_line_style(TRANSPARENT)
            .bold_line_style(RGBColor(0xe4, 0xe4, 0xe4))
            .draw()?;
        for (i, (_, points)) in self.series.iter().enumerate() {
            let c = palette(i);
            chart.draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(2)))?;
            if points.len() <= 40 {
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
            }
        }
        let entries: Vec<(Swatch, &str)> = self
            .series
            .iter()
            .enumerate()
            .map(|(i, (l, _))| (Swatch::Line(palette(i)), l.as_str()))
            .collect();
        draw_series_legend(&legend_area, (0, 30), &entries)
    }
}

#[cfg(test)]
mod tests {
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
    fn colour_scale_ends_and_middle() {
        assert_eq!(scale_colour(&GOOD_SCALE, 0.0), rgb(GOOD_SCALE[0]));
        assert_eq!(scale_colour(&GOOD_SCALE, 1.0), rgb(GOOD_SCALE[6]));
        assert_eq!(scale_colour(&GOOD_SCALE, 0.5), rgb(GOOD_SCALE[3]));
        // Halfway between stops 0 and 1 of a two-stop scale.
        assert_eq!(
            scale_colour(&[(0, 0, 0), (200, 100, 50)], 0.5),
            RGBColor(100, 50, 25)
        );
        assert_eq!(scale_colour(&GOOD_SCALE, f64::NAN), rgb(GOOD_SCALE[0]));
        assert_eq!(lighten(RGBColor(0, 100, 255), 0.5), RGBColor(128, 178, 255));
        assert_eq!(text_on(rgb(GOOD_SCALE[6])), WHITE);
        assert_eq!(text_on(rgb(GOOD_SCALE[0])), INK);
    }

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
    fn number_format() {
        assert_eq!(format_number(0.12345, 3), "0.123");
        assert_eq!(format_number(f64::NAN, 2), "–");
        assert_eq!(auto_digits([0.5, 12.0].into_iter()), 2);
        assert_eq!(auto_digits([1500.0].into_iter()), 0);
        assert_eq!(tick_label(10.0), "10");
        assert_eq!(tick_label(2.5), "2.5");
        assert_eq!(tick_label(0.125), "0.125");
        assert_eq!(visit_t(1, 5), 0.0);
        assert_eq!(visit_t(5, 5), 1.0);
        assert_eq!(visit_t(3, 5), 0.5);
        assert_eq!(visit_t(1, 1), 0.0);
    }

    #[test]
    fn bars_from_tables_pairs_ours_with_reference() {
        let ours = Table::from_csv("t", "strategy,dt,nb\nwalk,0.9,0.5\ncrash,0.8,0.4\n").unwrap();
        let theirs = Table::from_csv("t", "strategy,dt\ncrash,0.7\n").unwrap();
        let (groups, series) = bars_from_tables(&ours, Some((&theirs, "thesis")));
        assert_eq!(groups, ["walk", "crash"]);
        let labels: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
        // `nb` is not in the reference: no empty "nb (thesis)" series in the legend.
        assert_eq!(labels, ["dt", "dt (thesis)", "nb"]);
        assert_eq!(series[0].values, [0.9, 0.8]);
        assert!(series[1].values[0].is_nan() && series[1].values[1] == 0.7);
        assert!(series[1].light && !series[0].light);
        assert_eq!(series[1].colour, series[0].colour);
        assert_eq!(series[2].values, [0.5, 0.4]);
    }

    /// Decodes a PNG into (width, height, RGB bytes).
    fn decode(png_bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let mut reader = dec.read_info().expect("PNG header");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("PNG data");
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    fn distinct_colours(rgb: &[u8]) -> usize {
        let mut seen: Vec<[u8; 3]> = rgb.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
        seen.sort_unstable();
        seen.dedup();
        seen.len()
    }

    fn pixel(rgb: &[u8], width: u32, (x, y): (i32, i32)) -> RGBColor {
        let i = (y as usize * width as usize + x as usize) * 3;
        RGBColor(rgb[i], rgb[i + 1], rgb[i + 2])
    }

    /// The checks every figure must pass: well-formed SVG of the stated size, a PNG of that
    /// size that is not blank.
    fn check_figure(f: &Figure) -> Vec<u8> {
        let doc = roxmltree::Document::parse(&f.svg).expect("SVG is well-formed XML");
        let svg = doc.root_element();
        assert_eq!(svg.tag_name().name(), "svg");
        assert_eq!(svg.attribute("width"), Some(f.width.to_string().as_str()));
        assert_eq!(svg.attribute("height"), Some(f.height.to_string().as_str()));
        let (w, h, rgb) = decode(&f.png);
        assert_eq!((w, h), (f.width, f.height));
        assert!(
            distinct_colours(&rgb) > 8,
            "PNG of '{}' looks blank",
            f.name
        );
        rgb
    }

    fn svg_texts(svg: &str) -> Vec<String> {
        let doc = roxmltree::Document::parse(svg).unwrap();
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or("").trim().to_owned())
            .collect()
    }

    fn small_map() -> Map {
        // 5 x 6, walls around, one obstacle at (2, 3).
        let cells = (0..30)
            .map(|i| {
                let (r, c) = (i / 6, i % 6);
                r == 0 || c == 0 || r == 4 || c == 5 || (r == 2 && c == 3)
            })
            .collect();
        Map::new("tiny", 5, 6, cells, None).unwrap()
    }

    #[test]
    fn map_figure_draws_cells_heat_and_path() {
        let map = small_map();
        let plain = map_figure(&map, None, "Map tiny").unwrap();
        assert_eq!(plain.name, "map_tiny");
        let px = check_figure(&plain);
        // The layout puts cell (r, c) at (x0 + c*cell, y0 + r*cell); probe the middle of cells.
        let cell = 36; // 560 / 6 clamped to the largest cell size
        let x0 = (plain.width as i32 - cell * 6) / 2;
        let y0 = TITLE_BAND + 8;
        let mid = |r: i32, c: i32| (x0 + c * cell + cell / 4, y0 + r * cell + cell / 4);
        assert_eq!(pixel(&px, plain.width, mid(0, 0)), OBSTACLE);
        assert_eq!(pixel(&px, plain.width, mid(2, 3)), OBSTACLE);
        assert_eq!(pixel(&px, plain.width, mid(3, 2)), FREE);
        // The start (1, 1) carries the start marker at its centre.
        let c = (x0 + cell + cell / 2, y0 + cell + cell / 2);
        assert_eq!(pixel(&px, plain.width, c), START);
        assert!(svg_texts(&plain.svg).contains(&"Map tiny".to_owned()));

        // Visits: (1,1) once, (1,2) three times, (1,3) once, (1,4) once.
        let p = |r, c| Pos::new(r, c);
        let path = [
            p(1, 1),
            p(1, 2),
            p(1, 2),
            p(1, 3),
            p(1, 2),
            p(1, 2),
            p(1, 4),
            p(3, 4),
        ];
        let heat = map_figure(&map, Some(&path), "tiny walk").unwrap();
        let px = check_figure(&heat);
        let x0 = (heat.width as i32 - cell * 6 - 110) / 2;
        let corner = |r: i32, c: i32| (x0 + c * cell + 3, y0 + r * cell + 3);
        // (1,2) has the most visits (4): the top of the scale; (1,3) one visit: the bottom.
        assert_eq!(pixel(&px, heat.width, corner(1, 2)), rgb(HEAT_SCALE[6]));
        assert_eq!(pixel(&px, heat.width, corner(1, 3)), rgb(HEAT_SCALE[1]));
        assert_eq!(pixel(&px, heat.width, corner(3, 1)), FREE);
        let texts = svg_texts(&heat.svg);
        for t in ["visits", "4", "1", "start", "end", "path"] {
            assert!(texts.contains(&t.to_owned()), "{t} missing from {texts:?}");
        }

        let off = [p(1, 1), p(9, 9)];
        assert!(map_figure(&map, Some(&off), "bad").is_err());
    }

    #[test]
    fn heatmap_writes_every_number_and_label() {
        let mut t =
            Table::from_csv("t", "automaton,walk,crash\nwalk,1.5,9\ncrash,4.25,2\n").unwrap();
        t.cells[1][1] = f64::NAN;
        let f = heatmap_figure(&t, "Distance <Model 1>", true).unwrap();
        check_figure(&f);
        let texts = svg_texts(&f.svg);
        for want in [
            "1.50",
            "9.00",
            "4.25",
            "–",
            "walk",
            "crash",
            "automaton",
            "lower is better",
            "Distance <Model 1>",
        ] {
            assert!(
                texts.iter().any(|s| s == want),
                "'{want}' missing from {texts:?}"
            );
        }
        assert!(f.svg.contains("Distance &lt;Model 1&gt;"));
        let bad = Table {
            cells: vec![vec![1.0]],
            ..t.clone()
        };
        assert!(heatmap_figure(&bad, "bad", true).is_err());
    }

    #[test]
    fn heatmap_marks_the_best_of_each_column() {
        let t = Table::from_csv("t", "r,a,b\nx,1,5\ny,2,3\n").unwrap();
        let d = |lower| HeatmapDrawing {
            table: &t,
            title: "",
            lower_is_better: lower,
            digits: 2,
            cell_w: 1,
            cell_h: 1,
            left: 0,
            rotate_cols: false,
            width: 1,
            lo: 1.0,
            hi: 5.0,
        };
        assert_eq!(
            (d(true).best_row(0), d(true).best_row(1)),
            (Some(0), Some(1))
        );
        assert_eq!(
            (d(false).best_row(0), d(false).best_row(1)),
            (Some(1), Some(0))
        );
        assert_eq!(d(true).goodness(1.0), 1.0);
        assert_eq!(d(false).goodness(1.0), 0.0);
        assert_eq!(d(false).goodness(3.0), 0.5);
    }

    #[test]
    fn bar_and_line_figures_render_with_legends() {
        let groups = vec!["walk".to_owned(), "crash".to_owned()];
        let series = vec![
            BarSeries::new("dt", vec![0.9, 0.5], 0),
            BarSeries::new("dt (thesis)", vec![1.0, f64::NAN], 0).light(),
        ];
        let f = bar_figure("Accuracy", "accuracy", &groups, &series).unwrap();
        let rgb = check_figure(&f);
        let (solid, light) = (palette(0), lighten(palette(0), 0.6));
        assert!(rgb.chunks(3).any(|p| RGBColor(p[0], p[1], p[2]) == solid));
        assert!(rgb.chunks(3).any(|p| RGBColor(p[0], p[1], p[2]) == light));
        let texts = svg_texts(&f.svg);
        for want in ["walk", "crash", "dt", "dt (thesis)", "accuracy", "Accuracy"] {
            assert!(
                texts.iter().any(|s| s == want),
                "'{want}' missing from {texts:?}"
            );
        }
        let short = vec![BarSeries::new("x", vec![1.0], 1)];
        assert!(bar_figure("t", "y", &groups, &short).is_err());

        let lines = vec![
            ("walk".to_owned(), vec![(0.0, 0.2), (1.0, 0.6), (2.0, 0.9)]),
            ("crash".to_owned(), vec![(0.0, 0.8), (1.0, 0.4), (2.0, 0.1)]),
        ];
        let f = line_figure(&lines, "Posterior", "observations", "P(true strategy)").unwrap();
        let rgb = check_figure(&f);
        assert!(
            rgb.chunks(3)
                .any(|p| RGBColor(p[0], p[1], p[2]) == palette(1))
        );
        let texts = svg_texts(&f.svg);
        for want in [
            "walk",
            "crash",
            "observations",
            "P(true strategy)",
            "Posterior",
            "1.0",
            "0",
        ] {
            assert!(
                texts.iter().any(|s| s == want),
                "'{want}' missing from {texts:?}"
            );
        }
        assert!(line_figure(&[], "t", "x", "y").is_err());
        let nan = vec![("a".to_owned(), vec![(0.0, f64::NAN)])];
        assert!(line_figure(&nan, "t", "x", "y").is_err());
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
