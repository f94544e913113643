//! A segmentation drawn: the trace's path on its map coloured by segment, and below it a strip of
//! the Viterbi labels and each step's posterior over the behaviours.

use super::canvas::{
    DrawResult, Drawing, Swatch, TITLE_BAND, TITLE_SIZE, bold, draw_legend_row, draw_title,
    legend_row_width, render, text_width,
};
use super::colour::{FREE, INK, OBSTACLE, palette};
use super::{Figure, slug};
use crate::error::{Error, Result};
use crate::world::{Map, Pos};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Height in pixels of the label bar and of the posterior strip.
const LABEL_BAR: i32 = 14;
const STRIP: i32 = 70;

/// The path `positions` on `map`, each step coloured by its label `path[t]` (an index into
/// `labels`), with the labels and the posterior (`posterior[t * K + k]`) against time below.
pub fn segment_figure(
    map: &Map,
    positions: &[Pos],
    labels: &[String],
    path: &[usize],
    posterior: &[f64],
    title: &str,
) -> Result<Figure> {
    let k = labels.len();
    let n = positions.len();
    if path.len() != n || posterior.len() != n * k || k == 0 {
        return Err(Error::Invalid(format!(
            "figure '{title}': {n} positions, {} labels and {} posterior entries for {k} \
             behaviours do not match",
            path.len(),
            posterior.len()
        )));
    }
    if let Some(p) = positions.iter().find(|p| !map.contains(**p)) {
        return Err(Error::Invalid(format!(
            "figure '{title}': position {p} is outside the map '{}'",
            map.name()
        )));
    }
    if let Some(&l) = path.iter().find(|&&l| l >= k) {
        return Err(Error::Invalid(format!(
            "figure '{title}': label {l} of {k} behaviours"
        )));
    }
    let (rows, cols) = (map.rows(), map.cols());
    let cell = (560 / rows.max(cols)).clamp(3, 36) as i32;
    let grid_w = cell * cols as i32;
    let grid_h = cell * rows as i32;
    let legend: Vec<(Swatch, &str)> = labels
        .iter()
        .enumerate()
        .map(|(i, l)| (Swatch::Box(palette(i), None), l.as_str()))
        .collect();
    let title_w = text_width(&bold(TITLE_SIZE), title) as i32 + 40;
    let width = (grid_w.max(legend_row_width(&legend)) + 48)
        .max(title_w)
        .max(320);
    let height = TITLE_BAND + 8 + grid_h + 16 + LABEL_BAR + 6 + STRIP + 48;
    let drawing = SegmentDrawing {
        map,
        positions,
        k,
        path,
        posterior,
        title,
        legend,
        cell,
        width,
        height,
    };
    render(slug(title), width as u32, height as u32, &drawing)
}

struct SegmentDrawing<'a> {
    map: &'a Map,
    positions: &'a [Pos],
    k: usize,
    path: &'a [usize],
    posterior: &'a [f64],
    title: &'a str,
    legend: Vec<(Swatch, &'a str)>,
    cell: i32,
    width: i32,
    height: i32,
}

impl Drawing for SegmentDrawing<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        draw_title(root, self.title, self.width)?;
        let (rows, cols, cell) = (self.map.rows(), self.map.cols(), self.cell);
        let grid_w = cell * cols as i32;
        let grid_h = cell * rows as i32;
        let x0 = (self.width - grid_w) / 2;
        let y0 = TITLE_BAND + 8;
        let centre = |p: Pos| {
            (
                x0 + p.col as i32 * cell + cell / 2,
                y0 + p.row as i32 * cell + cell / 2,
            )
        };
        for i in 0..rows * cols {
            let p = self.map.pos_of(i);
            let fill = if self.map.is_obstacle(p) {
                OBSTACLE
            } else {
                FREE
            };
            let (x, y) = (x0 + p.col as i32 * cell, y0 + p.row as i32 * cell);
            root.draw(&Rectangle::new(
                [(x, y), (x + cell, y + cell)],
                fill.filled(),
            ))?;
        }
        root.draw(&Rectangle::new(
            [(x0, y0), (x0 + grid_w, y0 + grid_h)],
            INK.stroke_width(1),
        ))?;
        // The path, one move at a time in the colour of the step's label.
        let stroke = ((cell as u32) / 6).clamp(1, 4);
        for t in 1..self.positions.len() {
            let (a, b) = (self.positions[t - 1], self.positions[t]);
            if a != b && a.row.abs_diff(b.row) + a.col.abs_diff(b.col) == 1 {
                let colour = palette(self.path[t]).stroke_width(stroke);
                root.draw(&PathElement::new([centre(a), centre(b)], colour))?;
            }
        }
        // The strip: labels, then the posterior stacked per step, time left to right.
        let n = self.positions.len().max(1);
        let sy = y0 + grid_h + 16;
        let py = sy + LABEL_BAR + 6;
        for x in 0..grid_w {
            let t = (x as usize * n / grid_w as usize).min(n - 1);
            let px = x0 + x;
            root.draw(&Rectangle::new(
                [(px, sy), (px + 1, sy + LABEL_BAR)],
                palette(self.path[t]).filled(),
            ))?;
            let mut top = py;
            for j in 0..self.k {
                let h = (self.posterior[t * self.k + j] * f64::from(STRIP)).round() as i32;
                if h > 0 {
                    root.draw(&Rectangle::new(
                        [(px, top), (px + 1, (top + h).min(py + STRIP))],
                        palette(j).filled(),
                    ))?;
                }
                top += h;
            }
        }
        root.draw(&Rectangle::new(
            [(x0, py), (x0 + grid_w, py + STRIP)],
            INK.stroke_width(1),
        ))?;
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
    use super::super::testing::{check_figure, pixel, small_map};
    use super::*;

    #[test]
    fn the_path_and_the_strip_take_each_label_colour() {
        let map = small_map();
        let p = |r, c| Pos::new(r, c);
        let positions = [p(1, 1), p(1, 2), p(1, 3), p(1, 4)];
        let labels = vec!["a".to_owned(), "b".to_owned()];
        let path = [0, 0, 1, 1];
        let posterior = [1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 1.0];
        let f = segment_figure(&map, &positions, &labels, &path, &posterior, "seg").unwrap();
        let px = check_figure(&f);
        let cell = 36;
        let x0 = (f.width as i32 - cell * 6) / 2;
        let y0 = TITLE_BAND + 8;
        let grid_h = cell * 5; // the map is 5 x 6
        let sy = y0 + grid_h + 16;
        // The label bar: the first half of the time axis is a, the second b.
        assert_eq!(pixel(&px, f.width, (x0 + 10, sy + 5)), palette(0));
        assert_eq!(
            pixel(&px, f.width, (x0 + cell * 6 - 10, sy + 5)),
            palette(1)
        );
        // The posterior strip likewise.
        let py = sy + LABEL_BAR + 6 + STRIP / 2;
        assert_eq!(pixel(&px, f.width, (x0 + 10, py)), palette(0));
        assert_eq!(pixel(&px, f.width, (x0 + cell * 6 - 10, py)), palette(1));
        // The move from (1, 3) to (1, 4), step 3, is drawn in b's colour.
        let mid = (x0 + 3 * cell + cell, y0 + cell + cell / 2);
        assert_eq!(pixel(&px, f.width, mid), palette(1));
        assert!(segment_figure(&map, &positions, &labels, &path[..3], &posterior, "x").is_err());
        assert!(segment_figure(&map, &positions, &labels, &[0, 0, 2, 1], &posterior, "x").is_err());
    }
}
