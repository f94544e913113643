//! The files of a reproduction besides the report: `results.json`, `timings.json` and every result
//! matrix as a CSV table under `tables/`.

use super::Table;
use super::study::study_table;
use crate::error::{Error, Result};
use crate::experiment::{ReproduceResults, Timings};
use crate::fsio;
use serde::Serialize;
use std::path::Path;

/// Every table of the results with a file stem for it (`recognition/pfa_default_model1_distance`),
/// in a fixed order.
pub fn named_tables(r: &ReproduceResults) -> Vec<(String, Table)> {
    let mut out = Vec::new();
    for run in &r.recognition.runs {
        let stem = format!(
            "recognition/{}_{}_{}",
            run.kind.name(),
            run.setting,
            run.memory
        );
        out.push((format!("{stem}_distance"), Table::from(&run.distance)));
        out.push((format!("{stem}_confusion"), Table::from(&run.confusion)));
        out.push((format!("{stem}_online"), Table::from(&run.online)));
        out.push((
            format!("{stem}_online_curve"),
            Table::from(&run.online_curve),
        ));
        if let Some(m) = &run.by_length {
            out.push((format!("{stem}_by_length"), Table::from(m)));
        }
        if let Some(t) = study_table(run) {
            out.push((format!("{stem}_study"), t));
        }
    }
    let rec = &r.recognition;
    for (group, o) in [
        ("group1", &rec.oracle.group1),
        ("group2", &rec.oracle.group2),
    ] {
        out.push((
            format!("recognition/oracle_{group}_confusion"),
            Table::from(&o.confusion),
        ));
    }
    out.push((
        "recognition/oracle_by_length".into(),
        Table::from(&rec.oracle.by_length),
    ));
    out.push(("recognition/by_length".into(), Table::from(&rec.by_length)));
    for run in &r.cloning.runs {
        let stem = format!("cloning/{}_{}", run.memory, run.encoding);
        for (what, table) in [
            ("accuracy", &run.accuracy),
            ("expected_accuracy", &run.expected_accuracy),
            ("mc_distance", &run.mc_distance),
        ] {
            if let Some(t) = table {
                out.push((format!("{stem}_{what}"), Table::from(t)));
            }
        }
    }
    let study = &r.cloning.study;
    out.push((
        "cloning/study_pfa_reading".into(),
        Table::from(&study.pfa_reading),
    ));
    out.push((
        "cloning/study_encoding".into(),
        Table::from(&study.encoding),
    ));
    out.extend(super::sensors::sensor_tables(&r.sensors));
    if let Some(b) = &r.beyond {
        out.extend(super::beyond::beyond_tables(b));
    }
    if let Some(c) = &r.continuous {
        out.extend(super::continuous::continuous_tables(c));
    }
    out
}

/// Writes a whole reproduction into `dir` (created if missing): the report (`index.html`,
/// `report.md`, figures), then `results.json`, `timings.json` and the tables. The report's own
/// drawing time joins `timings` as the phase `report`, so the timings section lists it; the seconds
/// it took are returned for a progress display. The one way the CLI and the Python package write
/// a run.
pub fn write_reproduction(
    dir: &Path,
    results: &ReproduceResults,
    timings: &mut Timings,
) -> Result<f64> {
    let start = std::time::Instant::now();
    fsio::create_output_dir(dir)?;
    let mut report = super::reproduction_report(results, None)?;
    let seconds = start.elapsed().as_secs_f64();
    timings.phases.push(("report".into(), seconds));
    report.sections.push(super::timings_section(timings));
    super::write_report(dir, &report)?;
    write_results(dir, results, timings)?;
    Ok(seconds)
}

/// Writes `results.json`, `timings.json` and one CSV per table under `tables/`, each file atomically.
pub fn write_results(dir: &Path, results: &ReproduceResults, timings: &Timings) -> Result<()> {
    write_text(&dir.join("results.json"), &pretty_json(results))?;
    write_text(&dir.join("timings.json"), &pretty_json(timings))?;
    for (stem, table) in named_tables(results) {
        write_text(
            &dir.join("tables").join(format!("{stem}.csv")),
            &table.to_csv(6),
        )?;
    }
    Ok(())
}

fn pretty_json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("results serialise") + "\n"
}

/// Writes a text file atomically, creating its folder.
fn write_text(path: &Path, text: &str) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    fsio::write_atomic(path, |w| {
        w.write_all(text.as_bytes()).map_err(fsio::write_err(path))
    })
}
