//! `lfo simulate` and `lfo validate`.

use anyhow::{Context as _, Result, bail};
use clap::Args;
use lfo::agents::StrategyKind;
use lfo::trace::{FileKind, file_kind, read_traces, record, training_traces, write_traces};
use lfo::world::{Pos, load_map, read_map, training_maps};
use std::path::PathBuf;

#[derive(Args)]
pub struct SimulateArgs {
    /// Map: a built-in name (see `lfo maps list`) or a map file.
    #[arg(long, default_value = "empty", conflicts_with = "training_set")]
    map: String,
    /// Strategy, by name (docs/strategies.md describes them; an unknown name prints the list).
    #[arg(long, default_value = "rnd_walk", conflicts_with = "training_set")]
    strategy: String,
    /// Number of observations to record.
    #[arg(long, default_value_t = 1500)]
    steps: usize,
    /// Seed of the agent's random stream (the master seed with --training-set).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Start cell as ROW,COL (default: the map's start, (1,1) on the thesis maps).
    #[arg(long, value_parser = parse_pos, conflicts_with = "training_set")]
    start: Option<Pos>,
    /// Write the thesis's training set instead: every strategy on the six training maps, one file
    /// per strategy (<strategy>.csv in the --out folder) with an `episode` column.
    #[arg(long)]
    training_set: bool,
    /// Output trace file (a folder with --training-set).
    #[arg(long)]
    out: PathBuf,
    /// Also draw the trajectory (path and visit heat) on the map as a PNG picture into this file.
    #[arg(long, conflicts_with = "training_set")]
    png: Option<PathBuf>,
}

pub fn parse_pos(s: &str) -> Result<Pos, String> {
    let bad = || format!("'{s}': expected ROW,COL (two whole numbers, e.g. 1,1)");
    let (r, c) = s.split_once(',').ok_or_else(bad)?;
    Ok(Pos::new(
        r.trim().parse().map_err(|_| bad())?,
        c.trim().parse().map_err(|_| bad())?,
    ))
}

pub fn run(a: SimulateArgs) -> Result<()> {
    if a.steps == 0 {
        bail!("--steps must be at least 1");
    }
    if a.training_set {
        std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
        let maps = training_maps();
        for &kind in StrategyKind::all() {
            let traces = training_traces(kind, &maps, a.steps, a.seed)?;
            let path = a.out.join(format!("{}.csv", kind.name()));
            write_traces(&path, &traces)?;
            let n: usize = traces.iter().map(|t| t.len()).sum();
            eprintln!(
                "wrote {} ({n} observations in {} episodes)",
                path.display(),
                traces.len()
            );
        }
        return Ok(());
    }
    let map = load_map(&a.map)?;
    let kind: StrategyKind = a.strategy.parse()?;
    let trace = record(&map, &mut kind.build(a.seed), a.start, a.steps, a.seed)?;
    write_traces(&a.out, std::slice::from_ref(&trace))?;
    if let Some(path) = &a.png {
        let title = format!("{kind} on {}, {} steps", map.name(), trace.len());
        let figure = lfo::report::plot::map_figure(&map, trace.positions.as_deref(), &title)?;
        crate::write_png(path, &figure.png)?;
    }
    eprintln!(
        "wrote {} ({} observations of {kind} on {})",
        a.out.display(),
        trace.len(),
        map.name()
    );
    Ok(())
}

#[derive(Args)]
pub struct ValidateArgs {
    /// A map file (.txt, .map, or .csv with an `obstacle` column) or a trace file (.csv).
    file: PathBuf,
    /// Check a trace's perceptions and moves against this map (built-in name or file).
    #[arg(long)]
    map: Option<String>,
}

pub fn validate(a: ValidateArgs) -> Result<()> {
    match file_kind(&a.file)? {
        FileKind::Map => {
            if a.map.is_some() {
                bail!(
                    "--map checks a trace file, and {} is a map",
                    a.file.display()
                );
            }
            let map = read_map(&a.file)?;
            println!(
                "{}: ok: map '{}', {} x {}, {} free cells, start {}{}",
                a.file.display(),
                map.name(),
                map.rows(),
                map.cols(),
                map.free_cells(),
                map.start()?,
                if map.is_connected() {
                    ""
                } else {
                    " (some free cells cannot be reached from the start)"
                }
            );
        }
        FileKind::Trace => {
            let map = a.map.as_deref().map(load_map).transpose()?;
            let traces = read_traces(&a.file, map.as_ref())?;
            let n: usize = traces.iter().map(|t| t.len()).sum();
            let checked = match &map {
                Some(m) if traces.iter().all(|t| t.positions.is_some()) => {
                    format!(", consistent with map '{}'", m.name())
                }
                Some(_) => ", no positions to check against the map".to_owned(),
                None => String::new(),
            };
            println!(
                "{}: ok: trace file, {} episode(s), {n} observations{checked}",
                a.file.display(),
                traces.len()
            );
        }
    }
    Ok(())
}
