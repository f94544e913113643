//! Checks shared by the figure tests.

use super::Figure;
use crate::world::Map;
use plotters::prelude::RGBColor;

/// Decodes a PNG into (width, height, RGB bytes).
pub(super) fn decode(png_bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = dec.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

pub(super) fn distinct_colours(rgb: &[u8]) -> usize {
    let mut seen: Vec<[u8; 3]> = rgb.chunks(3).map(|p| [p[0], p[1], p[2]]).collect();
    seen.sort_unstable();
    seen.dedup();
    seen.len()
}

pub(super) fn pixel(rgb: &[u8], width: u32, (x, y): (i32, i32)) -> RGBColor {
    let i = (y as usize * width as usize + x as usize) * 3;
    RGBColor(rgb[i], rgb[i + 1], rgb[i + 2])
}

/// The checks every figure must pass: well-formed SVG of the stated size, a PNG of that
/// size that is not blank.
pub(super) fn check_figure(f: &Figure) -> Vec<u8> {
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

pub(super) fn svg_texts(svg: &str) -> Vec<String> {
    let doc = roxmltree::Document::parse(svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_owned())
        .collect()
}

pub(super) fn small_map() -> Map {
    // 5 x 6, walls around, one obstacle at (2, 3).
    let cells = (0..30)
        .map(|i| {
            let (r, c) = (i / 6, i % 6);
            r == 0 || c == 0 || r == 4 || c == 5 || (r == 2 && c == 3)
        })
        .collect();
    Map::new("tiny", 5, 6, cells, None).unwrap()
}
