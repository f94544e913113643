//! The colours of every figure: series palette, value scales and the fixed colours of maps.

use plotters::prelude::*;

/// Series colours: strong hues of middle lightness (after Tableau's classic ten, with a dark grey
/// and a teal for its light grey and pink), so that each one's pale version (`lighten(c, PALE)`,
/// the thesis's bars beside ours) stays apart from every solid colour and every other pale one: the
/// closest two of the twenty are 20 apart in CIELAB (tested). With the default learners, the
/// oracle (after pfa, dt, pnn, knn, rprop, nb, transducer) is the dark grey.
pub(super) const PALETTE: [(u8, u8, u8); 10] = [
    (0x1f, 0x77, 0xb4),
    (0xe6, 0x7e, 0x00),
    (0x2c, 0xa0, 0x2c),
    (0xd6, 0x27, 0x28),
    (0x6a, 0x3d, 0x9a),
    (0x00, 0xa5, 0xa5),
    (0xe7, 0x29, 0x8a),
    (0x33, 0x33, 0x33),
    (0xa0, 0x52, 0x2d),
    (0x9a, 0x9a, 0x00),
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

/// How much of white the pale version of a series colour (a reference beside ours) has.
pub(super) const PALE: f64 = 0.5;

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

/// The CIE 1976 colour difference of two sRGB colours (D65): the distance in CIELAB, where about
/// 2.3 is just noticeable and distinct series colours should be tens apart.
#[cfg(test)]
pub(super) fn delta_e(a: RGBColor, b: RGBColor) -> f64 {
    fn lab(c: RGBColor) -> [f64; 3] {
        let linear = |v: u8| {
            let v = v as f64 / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        };
        let (r, g, b) = (linear(c.0), linear(c.1), linear(c.2));
        let x = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047;
        let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
        let z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883;
        let f = |t: f64| {
            if t > 216.0 / 24389.0 {
                t.cbrt()
            } else {
                (24389.0 / 27.0 * t + 16.0) / 116.0
            }
        };
        let (fx, fy, fz) = (f(x), f(y), f(z));
        [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
    }
    let (p, q) = (lab(a), lab(b));
    p.iter()
        .zip(q)
        .map(|(u, v)| (u - v) * (u - v))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_difference_by_hand() {
        assert!(delta_e(WHITE, WHITE).abs() < 1e-9);
        // White is L* = 100, black L* = 0, both without colour.
        assert!((delta_e(WHITE, BLACK) - 100.0).abs() < 0.01);
        // sRGB red is (53.24, 80.09, 67.20) in CIELAB.
        let red = (53.24f64.powi(2) + 80.09f64.powi(2) + 67.20f64.powi(2)).sqrt();
        assert!((delta_e(RGBColor(255, 0, 0), BLACK) - red).abs() < 0.05);
    }

    #[test]
    fn every_series_colour_and_its_pale_version_are_apart() {
        let mut colours: Vec<RGBColor> = (0..PALETTE.len()).map(palette).collect();
        colours.extend((0..PALETTE.len()).map(|i| lighten(palette(i), PALE)));
        for (i, &a) in colours.iter().enumerate() {
            for (j, &b) in colours.iter().enumerate().skip(i + 1) {
                let d = delta_e(a, b);
                assert!(d >= 20.0, "colours {i} and {j}: distance {d:.1}");
            }
        }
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
}
