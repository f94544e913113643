//! The report layer: figures ([`plot`]) and a small document model rendered to Markdown and to one
//! self-contained HTML page ([`document`]). It knows tables and maps, not the experiments.

pub mod document;
pub mod plot;
mod reproduction;

pub use document::{Block, Report, Section, escape_html, to_html, to_markdown, write_report};
pub use plot::{
    BarSeries, Figure, bar_figure, bars_from_tables, heatmap_figure, line_figure, map_figure,
};
pub use reproduction::reproduction_report;
