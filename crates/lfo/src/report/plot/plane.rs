//! Continuous trajectories: real paths drawn on the map, several in one picture (a strategy and its
//! clones), each in its own colour.

use super::canvas::{
    DrawResult, Drawing, Swatch, TITLE_BAND, TITLE_SIZE, bold, draw_legend_row, draw_title,
    legend_row_width, render, text_width,
};
use super::colour::{FREE, GRID_LINE, INK, OBSTACLE, START, palette};
use super::map::draw_cells;
use super::{Figure, slug};
use crate::error::{Error, Result};
use crate::world::Map;
use crate::world::plane::Pose;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The map with each labelled path of poses drawn through the robot's centres in real coordinates,
/// from a start dot to an end ring, in the palette's colours in order. Fails when a pose is off the
/// map.
pub fn plane_figure(map: &Map, paths: &[(&str, &[Pose])], title: &str) -> Result<Figure> {
    let (rows, cols) = (map.rows() as f64, map.cols() as f64);
    for (label, poses) in paths {
        if let Some(p) = poses
            .iter()
            .find(|p| !(p.x >= 0.0 && p.x <= cols && p.y >= 0.0 && p.y <= rows))
        {
            return Err(Error::Invalid(format!(
                "figure '{title}': pose {p} of '{label}' is outside the map '{}'",
                map.name()
            )));
        }
    }
    let cell = (560 / map.rows().max(map.cols())).clamp(3, 36) as i32;
    let grid_w = cell * map.cols() as i32;
    let grid_h = cell * map.rows() as i32;
    let mut legend: Vec<(Swatch, &str)> = vec![
        (Swatch::Box(OBSTACLE, None), "obstacle"),
        (Swatch::Box(FREE, Some(GRID_LINE)), "free"),
    ];
    legend.extend(
        paths
            .iter()
            .enumerate()
            .map(|(i, (label, _))| (Swatch::Line(palette(i)), *label)),
    );
    legend.push((Swatch::Dot(START), "start"));
    let content_w = grid_w.max(legend_row_width(&legend));
    let title_w = text_width(&bold(TITLE_SIZE), title) as i32 + 40;
    let width = (content_w + 48).max(title_w).max(320);
    let height = TITLE_BAND + 8 + grid_h + 48;
    let drawing = PlaneDrawing {
        map,
        paths,
        cell,
        title,
        legend,
        width,
        height,
    };
    render(slug(title), width as u32, height as u32, &drawing)
}

struct PlaneDrawing<'a> {
    map: &'a Map,
    paths: &'a [(&'a str, &'a [Pose])],
    cell: i32,
    title: &'a str,
    legend: Vec<(Swatch, &'a str)>,
    width: i32,
    height: i32,
}

impl Drawing for PlaneDrawing<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        draw_title(root, self.title, self.width)?;
        let cell = self.cell;
        let x0 = (self.width - cell * self.map.cols() as i32) / 2;
        let y0 = TITLE_BAND + 8;
        draw_cells(root, self.map, (x0, y0), cell, |_| FREE)?;
        let at = |p: &Pose| {
            (
                x0 + (p.x * f64::from(cell)).round() as i32,
                y0 + (p.y * f64::from(cell)).round() as i32,
            )
        };
        let r = (cell * 3 / 8).max(3);
        for (i, (_, poses)) in self.paths.iter().enumerate() {
            let colour = palette(i);
            let line = colour
                .mix(0.8)
                .stroke_width(((cell as u32) / 12).clamp(1, 2));
            let mut points: Vec<(i32, i32)> = poses.iter().map(at).collect();
            points.dedup();
            root.draw(&PathElement::new(points, line))?;
            if let Some(end) = poses.last().filter(|_| poses.len() > 1) {
                root.draw(&Circle::new(at(end), r, WHITE.filled()))?;
                root.draw(&Circle::new(at(end), r, colour.stroke_width(2)))?;
            }
        }
        for (_, poses) in self.paths {
            if let Some(s) = poses.first() {
                root.draw(&Circle::new(at(s), r, START.filled()))?;
                root.draw(&Circle::new(at(s), r, INK.stroke_width(1)))?;
            }
        }
        let lw = legend_row_width(&self.legend);
        draw_legend_row(
            root,
            ((self.width - lw) / 2, self.height - 22),
            &self.legend,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{check_figure, pixel, small_map, svg_texts};
    use super::*;
    use crate::world::plane::Heading;

    #[test]
    fn paths_are_drawn_in_real_coordinates_with_their_labels() {
        let map = small_map();
        // Along row 1 from x = 1.5 to x = 4.5 (the free cells (1, 1) .. (1, 4)).
        let path: Vec<Pose> = (0..13)
            .map(|i| Pose::new(1.5 + 0.25 * f64::from(i), 1.5, Heading::RIGHT))
            .collect();
        let f = plane_figure(&map, &[("walk", &path)], "continuous walk").unwrap();
        let px = check_figure(&f);
        let cell = 36;
        let x0 = (f.width as i32 - cell * 6) / 2;
        let y0 = TITLE_BAND + 8;
        // The line passes through the centre row of cell (1, 3); a cell below it stays free.
        let on_line = (x0 + 3 * cell + cell / 2, y0 + cell + cell / 2);
        assert_ne!(pixel(&px, f.width, on_line), FREE);
        assert_eq!(
            pixel(&px, f.width, (x0 + 3 * cell + cell / 2, y0 + 3 * cell + 5)),
            FREE
        );
        assert_eq!(pixel(&px, f.width, (x0 + 5, y0 + 5)), OBSTACLE);
        let texts = svg_texts(&f.svg);
        for t in ["walk", "start", "obstacle"] {
            assert!(texts.contains(&t.to_owned()), "{t} missing from {texts:?}");
        }
        let off = [Pose::new(-1.0, 1.0, Heading::RIGHT)];
        assert!(plane_figure(&map, &[("x", &off)], "bad").is_err());
    }
}
