//! Heatmaps: a table as coloured cells with its numbers written in.

use super::canvas::{
    DrawResult, Drawing, LABEL_SIZE, TICK_SIZE, TITLE_BAND, TITLE_SIZE, auto_digits, bold,
    draw_colour_bar, draw_title, font, render, text_style, text_width,
};
use super::colour::{GOOD_SCALE, INK, NAN_CELL, SOFT_INK, scale_colour, text_on};
use super::{Figure, format_number, slug};
use crate::error::{Error, Result};
use crate::report::Table;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontTransform;
use plotters::style::text_anchor::{HPos, VPos};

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

#[cfg(test)]
mod tests {
    use super::super::testing::{check_figure, svg_texts};
    use super::*;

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
}
