//! Maps: obstacles and free cells, and a trajectory's visits and path.

use super::canvas::{
    DrawResult, Drawing, Swatch, TITLE_BAND, TITLE_SIZE, bold, draw_colour_bar, draw_legend_row,
    draw_title, legend_row_width, render, text_width,
};
use super::colour::{FREE, GRID_LINE, INK, OBSTACLE, PATH, START, VISIT_SCALE, scale_colour};
use super::{Figure, slug};
use crate::error::{Error, Result};
use crate::world::{Map, Pos};
use plotters::coord::Shift;
use plotters::prelude::*;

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
        draw_cells(root, self.map, (x0, y0), cell, |i| {
            if self.visits[i] > 0 {
                scale_colour(VISIT_SCALE, visit_t(self.visits[i], max_visits))
            } else {
                FREE
            }
        })?;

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

/// The map's cells at `origin` (top-left), `cell` pixels each: obstacles dark, a free cell in
/// `free(index)`, grid lines on free cells when there is room, and a border.
pub(super) fn draw_cells<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    map: &Map,
    (x0, y0): (i32, i32),
    cell: i32,
    free: impl Fn(usize) -> RGBColor,
) -> DrawResult<DB> {
    for i in 0..map.rows() * map.cols() {
        let p = map.pos_of(i);
        let obstacle = map.is_obstacle(p);
        let fill = if obstacle { OBSTACLE } else { free(i) };
        let (x, y) = (x0 + p.col as i32 * cell, y0 + p.row as i32 * cell);
        root.draw(&Rectangle::new(
            [(x, y), (x + cell, y + cell)],
            fill.filled(),
        ))?;
        if cell >= 6 && !obstacle {
            root.draw(&Rectangle::new(
                [(x, y), (x + cell, y + cell)],
                GRID_LINE.stroke_width(1),
            ))?;
        }
    }
    let (w, h) = (cell * map.cols() as i32, cell * map.rows() as i32);
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        INK.stroke_width(1),
    ))?;
    Ok(())
}

/// Position of a visit count on the scale from 1 visit (0) to the most visits (1).
fn visit_t(visits: u32, max: u32) -> f64 {
    if max <= 1 {
        0.0
    } else {
        (visits.max(1) - 1) as f64 / (max - 1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::super::colour::{HEAT_SCALE, rgb};
    use super::super::testing::{check_figure, pixel, small_map, svg_texts};
    use super::*;

    #[test]
    fn visit_scale_positions() {
        assert_eq!(visit_t(1, 5), 0.0);
        assert_eq!(visit_t(5, 5), 1.0);
        assert_eq!(visit_t(3, 5), 0.5);
        assert_eq!(visit_t(1, 1), 0.0);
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
}
