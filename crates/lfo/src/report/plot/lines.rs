//! Line charts: one line per named series of points.

use super::canvas::{
    DrawResult, Drawing, LABEL_SIZE, Swatch, TICK_SIZE, TITLE_BAND, draw_series_legend, draw_title,
    font, legend_width, render, tick_label, value_range,
};
use super::colour::{INK, palette};
use super::{Figure, slug};
use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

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
    use super::super::colour::palette;
    use super::super::testing::{check_figure, svg_texts};
    use super::*;

    #[test]
    fn line_figure_renders_with_a_legend() {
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
}
