//! `lfo convert`: a trace file from CSV to Parquet or back, the format chosen by the output's
//! extension and the input's read by its content (Parquet starts with `PAR1`).

use crate::output::Outputs;
use anyhow::{Result, bail};
use clap::Args;
use lfo::trace::{self, Trace};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ConvertArgs {
    /// The trace file to read: CSV or Parquet (told apart by content).
    input: PathBuf,
    /// The file to write: `.parquet` or `.csv`, by its extension.
    output: PathBuf,
    #[command(flatten)]
    schema: crate::learn::SchemaArgs,
}

/// The two trace formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Csv,
    Parquet,
}

impl Format {
    fn of_output(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("csv") => Ok(Format::Csv),
            Some("parquet") => Ok(Format::Parquet),
            _ => bail!(
                "{}: cannot tell the output format from the extension: expected .parquet or .csv",
                path.display()
            ),
        }
    }
}

pub fn run(a: ConvertArgs) -> Result<()> {
    let format = Format::of_output(&a.output)?;
    let mut outputs = Outputs::new([a.input.as_path()]);
    outputs.declare(&a.output)?;
    let traces = trace::read_traces_with(&a.input, &a.schema.options(None)?)?.traces;
    outputs.stage(match format {
        Format::Csv => trace::stage_traces(&a.output, &traces)?,
        Format::Parquet => trace::parquet::stage_traces(&a.output, &traces)?,
    });
    outputs.commit()?;
    let rows: usize = traces.iter().map(Trace::len).sum();
    eprintln!(
        "wrote {} ({rows} observations in {} traces)",
        a.output.display(),
        traces.len()
    );
    Ok(())
}
