//! The colours of every figure: series palette, value scales and the fixed colours of maps.

use plotters::prelude::*;

/// Tableau 10: distinct, colour-blind-friendly hues for series.
pub(super) const PALETTE: [(u8, u8, u8); 10] = [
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
pub(super) const GOOD_SCALE: [(u8, u8, u8); 7] = [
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
pub(super) const VISIT_SCALE: &[(u8, u8, u8)] = &[
    HEAT_SCALE[1],
    HEAT_SCALE[2],
    HEAT_SCALE[3],
    HEAT_SCALE[4],
    HEAT_SCALE[5],
    HEAT_SCALE[6],
];

/// ColorBrewer YlOrRd.
pub(super) const HEAT_SCALE: [(u8, u8, u8); 7] = [
    (0xff, 0xff, 0xcc),
    (0xfe, 0xd9, 0x76),
    (0xfe, 0xb2, 0x4c),
    (0xfd, 0x8d, 0x3c),
    (0xfc, 0x4e, 0x2a),
    (0xe3, 0x1a, 0x1c),
    (0xb1, 0x00, 0x26),
];

pub(super) const INK: RGBColor = RGBColor(0x22, 0x22, 0x22);
pub(super) const SOFT_INK: RGBColor = RGBColor(0x55, 0x55, 0x55);
pub(super) const OBSTACLE: RGBColor = RGBColor(0x3a, 0x3a, 0x3a);
pub(super) const FREE: RGBColor = RGBColor(0xf2, 0xf2, 0xf2);
pub(super) const GRID_LINE: RGBColor = RGBColor(0xd0, 0xd0, 0xd0);
pub(super) const NAN_CELL: RGBColor = RGBColor(0xe0, 0xe0, 0xe0);
pub(super) const START: RGBColor = RGBColor(0x1a, 0x98, 0x50);
pub(super) const PATH: RGBColor = RGBColor(0x08, 0x30, 0x6b);

pub(super) fn rgb((r, g, b): (u8, u8, u8)) -> RGBColor {
    RGBColor(r, g, b)
}

pub(super) fn palette(i: usize) -> RGBColor {
    rgb(PALETTE[i % PALETTE.len()])
}

/// A colour mixed with white; `amount` 0 keeps it, 1 makes it white.
pub(super) fn lighten(c: RGBColor, amount: f64) -> RGBColor {
    let mix = |v: u8| (v as f64 + (255.0 - v as f64) * amount).round() as u8;
    RGBColor(mix(c.0), mix(c.1), mix(c.2))
}

/// The colour at `t` in [0, 1] along a scale of evenly spaced stops.
pub(super) fn scale_colour(stops: &[(u8, u8, u8)], t: f64) -> RGBColor {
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
pub(super) fn text_on(c: RGBColor) -> RGBColor {
    let lum = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
    if lum < 140.0 { WHITE } else { INK }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
