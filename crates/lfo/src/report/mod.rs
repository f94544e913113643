//! The report layer, the edge where typed results become text: tables ([`Table`]), figures
//! ([`plot`]), a small document model rendered to Markdown and to one self-contained HTML page
//! ([`document`]), the reproduction's report and its result files. It knows tables, maps and the
//! experiments' results.

mod beyond;
mod continuous;
pub mod document;
pub mod plot;
mod reproduction;
mod results;
mod sensors;
mod study;
mod table;

pub use beyond::{beyond_section, beyond_tables};
pub use continuous::{continuous_section, continuous_tables};
pub use document::{Block, Report, Section, escape_html, to_html, to_markdown, write_report};
pub use plot::{
    BarSeries, Figure, bar_figure, bars_from_tables, heatmap_figure, line_figure, map_figure,
    segment_figure,
};
pub use reproduction::{reproduction_report, timings_section};
pub use results::{named_tables, write_reproduction, write_results};
pub use sensors::{sensor_tables, sensors_section};
pub use study::study_table;
pub use table::Table;
