//! `lfo train`, `lfo run`, `lfo evaluate`: learn a behaviour from traces, act like it, measure it.

use crate::output::{Outputs, existing};
use anyhow::{Context as _, Result, bail};
use clap::{Args, Subcommand};
use lfo::agents::{Behaviour as _, MemoryModel, Strategy as _};
use lfo::eval::{mc_distance, predictive_accuracy};
use lfo::learn::{
    AnyModel, Encoding, LearnerKind, LearnerSettings, LearnerSpec, fast_agent, train,
};
use lfo::trace::{ReadReport, Sensing, Trace, TraceOptions, read_traces_with};
use lfo::world::{Pos, Schema, Sensor, load_map};
use rand::SeedableRng;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How a command reads trace files of any schema (docs/formats.md, "Trace files").
#[derive(Args, Clone, Default)]
pub struct SchemaArgs {
    /// The trace's feature columns, e.g. `--features bump,cliff,dirt` (other columns are ignored;
    /// default: every column but step, episode, action, row, col, x, y, heading, strategy, map,
    /// behaviour).
    #[arg(long, value_delimiter = ',', value_name = "A,B,C")]
    features: Option<Vec<String>>,
    /// A schema file (TOML: name, actions, [[features]] name and values) the traces follow; a value
    /// it does not list reads as "unknown" (counted in `unseen_values`).
    #[arg(long, value_name = "FILE")]
    schema: Option<PathBuf>,
}

impl SchemaArgs {
    /// The options to read a trace with: `--schema`'s, else `model`'s schema (the one a model was
    /// trained on), checked to agree when both are given.
    pub fn options(&self, model: Option<(&Schema, &str)>) -> Result<TraceOptions<'static>> {
        let file = match &self.schema {
            Some(path) => Some(Arc::new(Schema::read(path)?)),
            None => None,
        };
        let schema = match (file, model) {
            (Some(f), Some((m, name))) => {
                if let Some(d) = m.difference(&f) {
                    bail!("--schema does not match model {name}: {d}");
                }
                Some(f)
            }
            (Some(f), None) => Some(f),
            (None, Some((m, _))) => Some(Arc::new(m.clone())),
            (None, None) => None,
        };
        Ok(TraceOptions::default()
            .with_schema(schema)
            .with_features(self.features.clone()))
    }
}

/// Reads a trace file with `options`, noting on stderr values the schema does not list.
pub fn read_trace_file(path: &Path, options: &TraceOptions) -> Result<ReadReport> {
    let report = read_traces_with(path, options)?;
    if report.unseen_values > 0 {
        eprintln!(
            "note: {}: {} feature values that schema '{}' does not list read as 'unknown'",
            path.display(),
            report.unseen_values,
            report.schema.name()
        );
    }
    Ok(report)
}

#[derive(Args)]
pub struct TrainArgs {
    #[arg(long, visible_alias = "kind", default_value = "pfa", help = learner_help(),
          value_parser = |s: &str| s.parse::<LearnerKind>().map_err(|e| e.to_string()))]
    learner: LearnerKind,
    /// Memory model: 1, 2, 3 (the thesis's) or k,j (the last k perceptions and j actions).
    #[arg(long, default_value = "3")]
    memory: String,
    /// Feature encoding of the classifiers: onehot or codes (the automata ignore it).
    #[arg(long, default_value = "onehot")]
    encoding: String,
    /// The behaviour's label (default: the traces' `strategy` column, else the first file's name).
    #[arg(long)]
    label: Option<String>,
    /// A hyperparameter of the learner as NAME=VALUE (repeatable), e.g. `k=5` for knn, `reading=argmax`
    /// for pfa (the `knn_k` form works too), and `seed`; docs/learners.md lists them, `lfo reproduce
    /// --print-config` shows the defaults.
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Where to write the model (JSON).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    schema: SchemaArgs,
    /// Trace files (CSV or Parquet) of any schema, from any simulator or robot; every episode is
    /// used.
    #[arg(required = true)]
    traces: Vec<PathBuf>,
}

/// `--learner`'s help, from the registry.
fn learner_help() -> String {
    format!(
        "What to learn: {} (docs/learners.md); {} also recognise",
        LearnerKind::names().collect::<Vec<_>>().join(", "),
        LearnerKind::sequence_learner_names()
    )
}

/// The settings of one learner from NAME=VALUE pairs, read as TOML so values keep their types; a
/// `LEARNER_` prefix on a name is dropped, `seed` is the learners' seed.
fn learner_settings(kind: LearnerKind, params: &[String]) -> Result<LearnerSettings> {
    let mut text = format!("kind = {:?}\n", kind.name());
    let mut seed = None;
    for p in params {
        let (name, value) = p
            .split_once('=')
            .with_context(|| format!("--param '{p}': expected NAME=VALUE"))?;
        let name = name.trim();
        let name = name
            .strip_prefix(kind.name())
            .and_then(|n| n.strip_prefix('_'))
            .unwrap_or(name);
        let value = value.trim();
        if name == "seed" {
            seed = Some(
                value
                    .parse::<u64>()
                    .with_context(|| format!("--param '{p}': seed must be a whole number"))?,
            );
            continue;
        }
        let quoted = value.parse::<f64>().is_err() && !matches!(value, "true" | "false");
        if quoted {
            text.push_str(&format!("{name} = {value:?}\n"));
        } else {
            text.push_str(&format!("{name} = {value}\n"));
        }
    }
    let spec: LearnerSpec =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("--param ({kind}): {}", e.message()))?;
    let settings = LearnerSettings::default()
        .with_spec(spec)
        .map_err(|e| anyhow::anyhow!("--param: {e}"))?;
    Ok(match seed {
        Some(seed) => settings.with_seed(seed),
        None => settings,
    })
}

/// Every trace of every file, all of one schema (the first file's when none is given).
fn read_all(paths: &[PathBuf], schema: &SchemaArgs) -> Result<Vec<Trace>> {
    let options = schema.options(None)?;
    let mut traces: Vec<Trace> = Vec::new();
    let mut first: Option<(Arc<Schema>, &Path)> = None;
    for p in paths {
        let report = read_trace_file(p, &options)?;
        match &first {
            None => first = Some((report.schema.clone(), p)),
            Some((s, f)) => {
                if let Some(d) = s.difference(&report.schema) {
                    bail!(
                        "{} cannot be trained on with {}: {d} (give --schema FILE to fix the \
                         features, values and actions of every file)",
                        p.display(),
                        f.display()
                    );
                }
            }
        }
        // One shared schema, so that the traces agree by pointer as well as by value.
        let shared = first.as_ref().map(|(s, _)| s.clone()).expect("set above");
        traces.extend(report.traces.into_iter().map(|t| Trace {
            schema: shared.clone(),
            ..t
        }));
    }
    if traces.iter().all(|t| t.is_empty()) {
        bail!(
            "no observations in {}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(traces)
}

pub fn train_cmd(a: TrainArgs) -> Result<()> {
    let kind = a.learner;
    let memory: MemoryModel = a.memory.parse()?;
    let encoding: Encoding = a.encoding.parse()?;
    let settings = learner_settings(kind, &a.params)?;
    let mut outputs = Outputs::new(a.traces.iter().map(PathBuf::as_path));
    outputs.declare(&a.out)?;
    let traces = read_all(&a.traces, &a.schema)?;
    let label = a.label.clone().unwrap_or_else(|| {
        let mut labels: Vec<&str> = traces
            .iter()
            .filter_map(|t| t.meta.strategy.as_deref())
            .collect();
        labels.dedup();
        match labels.as_slice() {
            [one] => one.to_string(),
            _ => a.traces[0]
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("behaviour")
                .to_owned(),
        }
    });
    let model = train(kind, &settings, memory, encoding, &traces, &label)?;
    model.save(&a.out)?;
    let n: usize = traces.iter().map(|t| t.len()).sum();
    eprintln!(
        "wrote {} ({kind} '{label}', {memory}, trained on {n} observations in {} episodes)",
        a.out.display(),
        traces.len()
    );
    Ok(())
}

#[derive(Args)]
pub struct RunArgs {
    /// A trained model (any learner).
    #[arg(long)]
    model: PathBuf,
    /// Map: a built-in name or a map file.
    #[arg(long, default_value = "empty")]
    map: String,
    /// Number of steps (written as they are made: any number fits; at most 10000000 with --png).
    #[arg(long, default_value_t = 1500)]
    steps: usize,
    /// Seed of the clone's random stream (stochastic models).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Start cell as ROW,COL (default: the map's start).
    #[arg(long, value_parser = crate::simulate::parse_pos)]
    start: Option<Pos>,
    /// Output trace file.
    #[arg(long)]
    out: PathBuf,
    /// Also draw the trajectory on the map as a PNG picture.
    #[arg(long)]
    png: Option<PathBuf>,
}

pub fn run_cmd(a: RunArgs) -> Result<()> {
    if a.steps == 0 {
        bail!("--steps must be at least 1");
    }
    let model = AnyModel::load(&a.model)?;
    let map = load_map(&a.map)?;
    let mut outputs = Outputs::new([a.model.as_path()].into_iter().chain(existing(&a.map)));
    outputs.declare(&a.out)?;
    if let Some(path) = &a.png {
        outputs.declare(path)?;
        crate::check_drawable(&map, a.steps)?;
    }
    let schema = model.schema();
    let Some(sensor) = Sensor::of_schema(&schema) else {
        bail!(
            "lfo run needs a built-in sensor (bits4, ring8, range3): model '{}' was trained on \
             schema '{}'",
            model.label(),
            schema.name()
        );
    };
    let mut agent = fast_agent(&model, a.seed);
    let path = if sensor == Sensor::Bits4 {
        crate::simulate::stage_recording(
            &mut outputs,
            &a.out,
            &map,
            &mut agent,
            a.start,
            a.steps,
            a.seed,
            a.png.is_some(),
        )?
    } else {
        // The clone acts on the sensor it was trained on, and the trace records that sensor.
        let mut path = Vec::new();
        let name = a.out.display().to_string();
        let keep_path = a.png.is_some();
        let staged = lfo::fsio::stage(&a.out, |w| {
            let mut writer =
                lfo::trace::RecordingWriter::with_sensing(w, &name, false, Sensing::same(sensor));
            writer.record(&map, &mut agent, a.start, a.steps, a.seed, None, |p| {
                if keep_path {
                    path.push(p);
                }
            })?;
            writer.finish()
        })?;
        outputs.stage(staged);
        path
    };
    if let Some(png) = &a.png {
        let title = format!(
            "clone '{}' on {}, {} steps",
            agent.name(),
            map.name(),
            a.steps
        );
        let figure = lfo::report::plot::map_figure(&map, Some(&path), &title)?;
        outputs.stage_bytes(png, &figure.png)?;
    }
    outputs.commit()?;
    if let Some(png) = &a.png {
        eprintln!("wrote {}", png.display());
    }
    eprintln!(
        "wrote {} ({} steps on {})",
        a.out.display(),
        a.steps,
        map.name()
    );
    Ok(())
}

#[derive(Subcommand)]
pub enum EvaluateCommand {
    /// Predictive accuracy (Equations 7-8) of a model on a trace it has not seen.
    Accuracy {
        /// A trained model.
        #[arg(long)]
        model: PathBuf,
        /// The trace to predict (every episode; contexts restart in each), read with the model's
        /// schema.
        trace: PathBuf,
        #[command(flatten)]
        schema: SchemaArgs,
        /// Seed of the samples of a stochastic model.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print {"accuracy", "expected_accuracy", "n", "unseen_values"} as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Monte Carlo distance (Equation 10) of a clone's trace from the original agent's on the same map.
    McDistance {
        /// The clone's trace T.
        clone: PathBuf,
        /// The original agent's trace T'.
        agent: PathBuf,
        #[command(flatten)]
        schema: SchemaArgs,
        /// Print {"mc_distance", "n", "m"} as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// All episodes of a file as one trace (for the metrics that pool observations).
fn pooled(path: &Path, options: &TraceOptions) -> Result<Trace> {
    let report = read_trace_file(path, options)?;
    let observations: Vec<_> = report
        .traces
        .into_iter()
        .flat_map(|t| t.observations)
        .collect();
    Ok(Trace {
        observations,
        schema: report.schema,
        ..Trace::default()
    })
}

pub fn evaluate_cmd(cmd: EvaluateCommand) -> Result<()> {
    match cmd {
        EvaluateCommand::Accuracy {
            model,
            trace,
            schema,
            seed,
            json,
        } => {
            let path = model;
            let model = AnyModel::load(&path)?;
            let name = path.display().to_string();
            let options = schema.options(Some((&model.schema(), &name)))?;
            let report = read_trace_file(&trace, &options)?;
            let traces = report.traces;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (mut hits, mut expected, mut n) = (0.0, 0.0, 0usize);
            let mut stochastic = false;
            for t in &traces {
                let acc = predictive_accuracy(&mut *model.agent(0), t, &mut rng);
                hits += acc.accuracy * acc.n as f64;
                if let Some(e) = acc.expected_accuracy {
                    stochastic = true;
                    expected += e * acc.n as f64;
                }
                n += acc.n;
            }
            if n == 0 {
                bail!("{}: no observations to predict", trace.display());
            }
            let accuracy = hits / n as f64;
            let expected = stochastic.then(|| expected / n as f64);
            if json {
                println!(
                    "{}",
                    json!({
                        "accuracy": accuracy,
                        "expected_accuracy": expected,
                        "n": n,
                        "unseen_values": report.unseen_values
                    })
                );
            } else {
                println!("accuracy {accuracy:.4} over {n} steps");
                if let Some(e) = expected {
                    println!("expected accuracy {e:.4} (the mean probability of the true action)");
                }
            }
        }
        EvaluateCommand::McDistance {
            clone,
            agent,
            schema,
            json,
        } => {
            let options = schema.options(None)?;
            let t = pooled(&clone, &options)?;
            let t2 = pooled(&agent, &options)?;
            if t.is_empty() {
                bail!("{}: no observations", clone.display());
            }
            if let Some(d) = t2.schema.difference(&t.schema) {
                bail!(
                    "{} and {} cannot be compared: {d} (give --schema FILE to read both with one \
                     schema)",
                    clone.display(),
                    agent.display()
                );
            }
            let h = mc_distance(&t, &t2);
            if json {
                println!(
                    "{}",
                    json!({ "mc_distance": h, "n": t.len(), "m": t2.len() })
                );
            } else {
                println!(
                    "Monte Carlo distance H(T, T') = {h:.4} (n = {}, m = {})",
                    t.len(),
                    t2.len()
                );
            }
        }
    }
    Ok(())
}
