//! Grouped bar charts: ours beside a reference (the thesis), one colour per series.

use super::canvas::{
    DrawResult, Drawing, LABEL_SIZE, Swatch, TICK_SIZE, TITLE_BAND, draw_series_legend, draw_title,
    font, legend_width, render, text_style, value_range,
};
use super::colour::{INK, PALE, lighten, palette};
use super::{Figure, slug};
use crate::error::{Error, Result};
use crate::report::Table;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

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

/// A series' bar colour: its palette colour, or that colour pale for a reference series.
fn series_fill(s: &BarSeries) -> RGBColor {
    let c = palette(s.colour);
    if s.light { lighten(c, PALE) } else { c }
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
            let fill = series_fill(s);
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
                    Swatch::Box(series_fill(s), s.light.then(|| palette(s.colour))),
                    s.label.as_str(),
                )
            })
            .collect();
        draw_series_legend(&legend_area, (0, 30), &entries)
    }
}

#[cfg(test)]
mod tests {
    use super::super::colour::delta_e;
    use super::super::testing::{check_figure, svg_texts};
    use super::*;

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

    #[test]
    fn the_oracle_stands_apart_from_every_series() {
        // The reproduction's Figure 7 and 8 layout: our learners and the oracle, the thesis's
        // learners pale beside ours.
        let ours = Table::from_csv(
            "t",
            "strategy,pfa,dt,pnn,knn,rprop,nb,transducer,oracle\nwalk,1,1,1,1,1,1,1,1\n",
        )
        .unwrap();
        let thesis =
            Table::from_csv("t", "strategy,pfa,dt,pnn,knn,rprop,nb\nwalk,1,1,1,1,1,1\n").unwrap();
        let (_, series) = bars_from_tables(&ours, Some((&thesis, "thesis")));
        assert_eq!(series.len(), 14);
        let oracle = series.iter().find(|s| s.label == "oracle").unwrap();
        for s in &series {
            let d = delta_e(series_fill(oracle), series_fill(s));
            if s.label != "oracle" {
                assert!(d >= 30.0, "oracle vs '{}': distance {d:.1}", s.label);
            }
        }
        for (i, a) in series.iter().enumerate() {
            for b in &series[i + 1..] {
                let d = delta_e(series_fill(a), series_fill(b));
                assert!(d >= 20.0, "'{}' vs '{}': distance {d:.1}", a.label, b.label);
            }
        }
    }

    #[test]
    fn bar_figure_renders_with_a_legend() {
        let groups = vec!["walk".to_owned(), "crash".to_owned()];
        let series = vec![
            BarSeries::new("dt", vec![0.9, 0.5], 0),
            BarSeries::new("dt (thesis)", vec![1.0, f64::NAN], 0).light(),
        ];
        let f = bar_figure("Accuracy", "accuracy", &groups, &series).unwrap();
        let rgb = check_figure(&f);
        let (solid, light) = (palette(0), lighten(palette(0), PALE));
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
    }
}
