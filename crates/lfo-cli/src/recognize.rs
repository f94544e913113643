//! `lfo recognize`: which of the given behaviours made a trace.

use crate::learn::{SchemaArgs, read_trace_file};
use anyhow::{Result, bail};
use clap::Args;
use lfo::agents::Behaviour as _;
use lfo::eval::{DistanceSetting, Divisor, LogBase, online_recognition, recognize};
use lfo::learn::{AnyModel, SequenceModel, sequence_candidates};
use std::path::PathBuf;

#[derive(Args)]
pub struct RecognizeArgs {
    /// A trained model of a learner that scores traces (`lfo train --help` names them); give one
    /// per candidate.
    #[arg(long = "model", required = true)]
    models: Vec<PathBuf>,
    /// The trace to recognise (CSV or Parquet, read with the models' schema). Each episode is recognised
    /// on its own.
    trace: PathBuf,
    #[command(flatten)]
    schema: SchemaArgs,
    /// Also compute the posterior over the candidates after every observation (uniform prior).
    #[arg(long)]
    online: bool,
    /// Posterior a candidate must keep to the end to count as recognised online, in (0, 1].
    #[arg(long, default_value_t = 0.95, value_parser = parse_threshold)]
    threshold: f64,
    /// Logarithm base of the distance: e or 2 (the thesis's printed tables use 2).
    #[arg(long, default_value = "e", value_parser = ["e", "2"])]
    log_base: String,
    /// Divide -log P by the trace length (`observations`, Equation 6) or by the number of transitions
    /// (`transitions`, what the thesis's tables imply).
    #[arg(long, default_value = "observations", value_parser = ["observations", "transitions"])]
    divisor: String,
    /// Print one JSON object per episode: {"answer", "distances", "observations", "unseen_values",
    /// ...} (`unseen_values` counts the whole file's).
    #[arg(long)]
    json: bool,
}

fn parse_threshold(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(t) if t > 0.0 && t <= 1.0 => Ok(t),
        _ => Err(format!(
            "'{s}': expected a probability in (0, 1], e.g. 0.95"
        )),
    }
}

/// Loads the candidate models of `recognize` and `segment` ([`sequence_candidates`] checks them).
pub fn load_candidates(paths: &[PathBuf]) -> Result<Vec<AnyModel>> {
    let loaded: Vec<AnyModel> = paths
        .iter()
        .map(|p| AnyModel::load(p))
        .collect::<lfo::Result<_>>()?;
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    sequence_candidates(&loaded.iter().collect::<Vec<_>>(), &names)?;
    Ok(loaded)
}

/// The candidates as sequence models ([`load_candidates`] checked that each is one).
pub fn sequence_models(loaded: &[AnyModel]) -> Vec<&dyn SequenceModel> {
    loaded
        .iter()
        .map(|m| m.as_sequence_model().expect("checked on loading"))
        .collect()
}

pub fn run(a: RecognizeArgs) -> Result<()> {
    let loaded = load_candidates(&a.models)?;
    let models = sequence_models(&loaded);
    let schema = loaded[0].schema();
    let setting = DistanceSetting {
        log_base: if a.log_base == "2" {
            LogBase::Two
        } else {
            LogBase::E
        },
        divisor: if a.divisor == "transitions" {
            Divisor::Transitions
        } else {
            Divisor::Observations
        },
    };
    let name = a.models[0].display().to_string();
    let options = a.schema.options(Some((&schema, &name)))?;
    let report = read_trace_file(&a.trace, &options)?;
    let traces = report.traces;
    if traces.is_empty() {
        bail!("{}: no observations to recognise", a.trace.display());
    }
    for trace in &traces {
        let r = recognize(&models, trace, setting);
        let online = a.online.then(|| online_recognition(&models, trace));
        if a.json {
            let online = online.as_ref().map(|o| (o, a.threshold));
            let doc = r.to_json(online, trace.meta.episode.as_deref(), report.unseen_values);
            println!("{doc}");
            continue;
        }
        if let Some(e) = &trace.meta.episode {
            println!("episode {e}:");
        }
        for (label, d) in &r.distances {
            println!("  {label:<16} R = {d:.4}");
        }
        let tie = if r.tied.len() > 1 {
            format!(" (tied with {})", r.tied[1..].join(", "))
        } else {
            String::new()
        };
        println!(
            "answer: {}{tie} ({} observations)",
            r.answer, r.observations
        );
        if let Some(o) = &online {
            let k = o
                .labels
                .iter()
                .position(|l| *l == r.answer)
                .expect("the answer is a candidate");
            match o.settles_after(k, a.threshold) {
                Some(n) => println!(
                    "online: {}'s posterior stays above {} from observation {n} on",
                    r.answer, a.threshold
                ),
                None => println!(
                    "online: {}'s posterior ends below {}",
                    r.answer, a.threshold
                ),
            }
            let every = (trace.len() / 10).max(1);
            for (t, p) in o
                .posterior
                .iter()
                .enumerate()
                .filter(|(t, _)| (t + 1) % every == 0)
            {
                let cells: Vec<String> = o
                    .labels
                    .iter()
                    .zip(p)
                    .map(|(l, p)| format!("{l} {p:.3}"))
                    .collect();
                println!("  after {:>6}: {}", t + 1, cells.join("  "));
            }
        }
    }
    Ok(())
}
