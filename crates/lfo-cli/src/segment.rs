//! `lfo segment`: which of the given behaviours was active when.

use crate::learn::{SchemaArgs, read_trace_file};
use crate::recognize::{load_candidates, sequence_models};
use anyhow::{Result, bail};
use clap::Args;
use lfo::agents::Behaviour as _;
use lfo::eval::{
    BOUNDARY_TOLERANCE, SegmentSettings, Switch, boundary_f1, frame_accuracy, segment,
    true_segments,
};
use std::path::PathBuf;

#[derive(Args)]
pub struct SegmentArgs {
    /// A trained model of a behaviour the agent may switch to (a learner that scores traces);
    /// give one per behaviour.
    #[arg(long = "model", required = true)]
    models: Vec<PathBuf>,
    /// The trace to segment (CSV or Parquet). Each episode is segmented on its own; a trace with a
    /// `behaviour` column (`lfo simulate --schedule`) is also scored against it.
    trace: PathBuf,
    #[command(flatten)]
    schema: SchemaArgs,
    /// Per-step probability that the agent switches behaviour, in (0, 1), or `learn` to fit it to
    /// the trace (expectation-maximisation).
    #[arg(long, default_value = "0.001", value_parser = parse_switch)]
    switch: Switch,
    /// Weight of a uniform over the actions mixed into each step's probability, in [0, 1): one
    /// step a model would never take does not rule it out for the rest of the trace.
    #[arg(long, default_value_t = 0.01)]
    floor: f64,
    /// The most passes in which a model that adapts to the trace it scores (`ctx`) is scored
    /// again, adapting only to the steps the last pass's posterior gives it, so that it does not
    /// learn the other behaviours' steps as its own, and then the most rounds in which whole
    /// segments are relabelled where that raises the labelling's likelihood; 0 for one pass.
    #[arg(long, default_value_t = lfo::eval::ADAPT_ROUNDS)]
    rounds: usize,
    /// The fewest steps a segment lasts (the last may be cut short by the trace's end), when the
    /// agent is known to keep a behaviour that long: the segments are then the most likely ones
    /// that long (the posterior stays the chain's without the minimum); 1 for no minimum.
    #[arg(long, default_value_t = 1)]
    min_length: usize,
    /// Print one JSON object per episode: {"segments": [{"start", "end", "label", "confidence"}],
    /// "labels", "posterior" (one row per step), "switch", and with a behaviour column "truth",
    /// "frame_accuracy", "boundary_f1"}. `end` is exclusive.
    #[arg(long)]
    json: bool,
    /// Draw the trace on its map, coloured by segment, with the labels and the posterior against
    /// time below, into this PNG file (the trace needs `row,col` positions; one episode).
    #[arg(long, requires = "map")]
    png: Option<PathBuf>,
    /// The map the trace was recorded on (a built-in name or a map file): its positions are
    /// checked against it, and --png draws on it.
    #[arg(long)]
    map: Option<String>,
}

fn parse_switch(s: &str) -> Result<Switch, String> {
    if s == "learn" {
        return Ok(Switch::Learned);
    }
    match s.parse::<f64>() {
        Ok(p) if p > 0.0 && p < 1.0 => Ok(Switch::Fixed(p)),
        _ => Err(format!(
            "'{s}': expected a probability in (0, 1), e.g. 0.001, or `learn`"
        )),
    }
}

pub fn run(a: SegmentArgs) -> Result<()> {
    let settings = SegmentSettings {
        switch: a.switch,
        floor: a.floor,
        rounds: a.rounds,
        min_length: a.min_length,
    };
    settings.validate()?;
    let loaded = load_candidates(&a.models)?;
    let models = sequence_models(&loaded);
    let schema = loaded[0].schema();
    let name = a.models[0].display().to_string();
    let mut options = a.schema.options(Some((&schema, &name)))?;
    let map = a.map.as_deref().map(lfo::world::load_map).transpose()?;
    let mut outputs = crate::output::Outputs::new(
        std::iter::once(a.trace.as_path())
            .chain(a.models.iter().map(PathBuf::as_path))
            .chain(a.map.as_deref().and_then(crate::output::existing)),
    );
    if let Some(png) = &a.png {
        outputs.declare(png)?;
    }
    options.map = map.as_ref();
    let traces = read_trace_file(&a.trace, &options)?.traces;
    if traces.is_empty() {
        bail!("{}: no observations to segment", a.trace.display());
    }
    if a.png.is_some() {
        if traces.len() != 1 {
            bail!(
                "--png draws one trace; {} has {} episodes",
                a.trace.display(),
                traces.len()
            );
        }
        if traces[0].positions.is_none() {
            bail!(
                "--png: {} has no row,col positions to draw",
                a.trace.display()
            );
        }
    }
    for trace in &traces {
        let s = segment(&models, trace, &settings)?;
        if let (Some(png), Some(map), Some(positions)) = (&a.png, &map, &trace.positions) {
            crate::check_drawable(map, trace.len())?;
            let title = format!("{} segmented on {}", a.trace.display(), map.name());
            let figure = lfo::report::segment_figure(
                map,
                positions,
                &s.labels,
                &s.path(),
                &s.posterior,
                &title,
            )?;
            outputs.stage_bytes(png, &figure.png)?;
        }
        if a.json {
            let doc = s.to_json(trace);
            println!("{doc}");
            continue;
        }
        if let Some(e) = &trace.meta.episode {
            println!("episode {e}:");
        }
        println!(
            "{} segments in {} observations (switch probability {:.3e}):",
            s.segments.len(),
            trace.len(),
            s.switch
        );
        for seg in &s.segments {
            println!(
                "  {:>8} .. {:<8} {:<16} confidence {:.3}",
                seg.start, seg.end, seg.label, seg.confidence
            );
        }
        let scores = true_segments(trace).map(|t| {
            (
                frame_accuracy(&t, &s.segments),
                boundary_f1(&t, &s.segments, BOUNDARY_TOLERANCE),
            )
        });
        if let Some((frames, f1)) = scores {
            println!(
                "against the trace's behaviour column: frame accuracy {frames:.3}, boundary F1 \
                 {f1:.3} (within {BOUNDARY_TOLERANCE} steps)"
            );
        }
    }
    outputs.commit()?;
    if let Some(png) = &a.png {
        eprintln!("wrote {}", png.display());
    }
    Ok(())
}
