//! `lfo reproduce`: every experiment of the thesis's Section 4 from one config, and the findings of
//! its text checked against our numbers.
//!
//! An experiment is data: [`ReproduceConfig`] (TOML) holds the protocol (maps, seeds, steps), the
//! recognition settings and the cloning settings. The defaults are the thesis's protocol.

use super::Table;
use super::cloning::{CloningReport, CloningSettings, CloningTimings, run_cloning};
use super::protocol::Protocol;
use super::recognition::{AutomatonKind, RecognitionResults, RecognitionSettings, run_recognition};
use crate::agents::{MemoryModel, StrategyKind};
use crate::error::{Error, Result};
use crate::fsio;
use crate::learn::LearnerKind;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// Everything `lfo reproduce` runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ReproduceConfig {
    pub protocol: Protocol,
    pub recognition: RecognitionSettings,
    pub cloning: CloningSettings,
}

impl ReproduceConfig {
    /// Reads a config from TOML text; `file` names it in errors. Missing keys take their defaults.
    pub fn from_toml(text: &str, file: &str) -> Result<ReproduceConfig> {
        let config: ReproduceConfig = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].lines().count().max(1));
            let message = e.message().to_owned();
            match line {
                Some(l) => Error::at(file, l, message),
                None => Error::in_file(file, message),
            }
        })?;
        config.validate()?;
        Ok(config)
    }

    /// The config as TOML, to edit and pass back with `--config`.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("every config serialises")
    }

    pub fn validate(&self) -> Result<()> {
        self.protocol.validate()?;
        self.cloning.validate()
    }

    /// The smaller run of `--quick`: fewer maps, shorter traces.
    pub fn quick(mut self) -> ReproduceConfig {
        self.protocol = super::protocol::quick(self.protocol);
        self
    }
}

/// Reports the phases of a long run (the CLI draws progress bars; the library stays silent).
pub trait Progress: Sync {
    fn start(&self, phase: &str);
    fn finish(&self, phase: &str, seconds: f64);
}

/// No progress reporting.
pub struct Silent;

impl Progress for Silent {
    fn start(&self, _: &str) {}
    fn finish(&self, _: &str, _: f64) {}
}

/// One qualitative claim of the thesis, checked against our numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// Where the thesis says it.
    pub section: String,
    /// The claim, in the thesis's words or close to them.
    pub claim: String,
    /// `reproduced`, `partly` or `not reproduced`.
    pub verdict: String,
    /// Our numbers behind the verdict.
    pub evidence: String,
}

/// Everything a reproduction computed. Deterministic: the same config gives the same JSON, whatever
/// the thread count (timings are kept apart, in [`Timings`]).
#[derive(Debug, Clone, Serialize)]
pub struct ReproduceResults {
    pub tool: String,
    pub version: String,
    pub config: ReproduceConfig,
    pub recognition: RecognitionResults,
    pub cloning: CloningReport,
    pub findings: Vec<Finding>,
}

/// Wall-clock seconds of each phase.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Timings {
    pub phases: Vec<(String, f64)>,
    pub cloning: Option<CloningTimings>,
}

/// Runs every experiment of the config.
pub fn reproduce(
    config: &ReproduceConfig,
    progress: &dyn Progress,
) -> Result<(ReproduceResults, Timings)> {
    config.validate()?;
    let mut timings = Timings::default();
    let phase = |name: &str, timings: &mut Timings, start: Instant| {
        let s = start.elapsed().as_secs_f64();
        progress.finish(name, s);
        timings.phases.push((name.to_owned(), s));
    };
    let p = &config.protocol;

    progress.start("data");
    let t = Instant::now();
    let data = p.prepare()?;
    phase("data", &mut timings, t);

    progress.start("recognition");
    let t = Instant::now();
    let recognition = run_recognition(
        &config.recognition,
        &data.training,
        &data.group1,
        &data.group2,
        p.steps,
    )?;
    phase("recognition", &mut timings, t);

    progress.start("cloning");
    let t = Instant::now();
    let cloning = run_cloning(
        &config.cloning,
        p,
        &data.training,
        &data.group1_maps,
        &data.group1,
    )?;
    phase("cloning", &mut timings, t);
    timings.cloning = Some(cloning.timings);

    let findings = findings(&recognition, &cloning.report);
    Ok((
        ReproduceResults {
            tool: "lfo".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            config: config.clone(),
            recognition,
            cloning: cloning.report,
            findings,
        },
        timings,
    ))
}

/// Every table of the results with a file stem for it (`recognition/pfa_default_model1_distance`),
/// in a fixed order.
pub fn named_tables(r: &ReproduceResults) -> Vec<(String, &Table)> {
    let mut out = Vec::new();
    for run in &r.recognition.runs {
        let stem = format!(
            "recognition/{}_{}_{}",
            run.kind.name(),
            run.setting,
            run.memory
        );
        out.push((format!("{stem}_distance"), &run.distance));
        out.push((format!("{stem}_confusion"), &run.confusion));
        out.push((format!("{stem}_online"), &run.online));
        out.push((format!("{stem}_online_curve"), &run.online_curve));
    }
    for run in &r.cloning.runs {
        let stem = format!("cloning/{}_{}", run.memory, run.encoding);
        for (what, table) in [
            ("accuracy", &run.accuracy),
            ("expected_accuracy", &run.expected_accuracy),
            ("mc_distance", &run.mc_distance),
        ] {
            if let Some(t) = table {
                out.push((format!("{stem}_{what}"), t));
            }
        }
    }
    out.push((
        "cloning/study_pfa_reading".into(),
        &r.cloning.study.pfa_reading,
    ));
    out.push(("cloning/study_encoding".into(), &r.cloning.study.encoding));
    out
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

fn pct(x: f64) -> String {
    format!("{:.0}%", 100.0 * x)
}

fn verdict(all: bool, any: bool) -> String {
    if all {
        "reproduced"
    } else if any {
        "partly"
    } else {
        "not reproduced"
    }
    .into()
}

fn index(k: StrategyKind) -> usize {
    StrategyKind::ALL
        .iter()
        .position(|&s| s == k)
        .expect("a thesis strategy")
}

/// The qualitative claims of Sections 4.4 and 4.5, checked against the results.
pub fn findings(rec: &RecognitionResults, clo: &CloningReport) -> Vec<Finding> {
    let mut out = Vec::new();
    let pfa_runs: Vec<_> = rec
        .runs
        .iter()
        .filter(|r| r.kind == AutomatonKind::Pfa && r.setting == "default")
        .collect();
    use StrategyKind::*;

    // 4.4: the random strategies are recognised.
    let mut cells = Vec::new();
    let mut ok = Vec::new();
    for r in &pfa_runs {
        for k in [RndWalk, RndCrash, RndZigZag] {
            let v = r.confusion.cells[index(k)][index(k)];
            ok.push(v >= 0.8);
            cells.push(format!("{} {}: {}", r.memory, k.name(), pct(v)));
        }
    }
    out.push(Finding {
        section: "4.4".into(),
        claim: "The PFA recognition system correctly recognises the three random strategies (Rnd Walk, \
                Rnd Crash, Rnd ZigZag)."
            .into(),
        verdict: verdict(ok.iter().all(|&b| b), ok.iter().any(|&b| b)),
        evidence: format!("share of each random strategy's Group 2 traces recognised (>= 80% counts): {}", cells.join("; ")),
    });

    // 4.4: deterministic strategies are mistaken for their random twins.
    let (mut cells, mut ok) = (Vec::new(), Vec::new());
    for r in &pfa_runs {
        for k in [Crash, ZigZag] {
            let own = r.confusion.cells[index(k)][index(k)];
            let twin = r.confusion.cells[index(k.twin())][index(k)];
            ok.push(twin > own);
            cells.push(format!(
                "{} {}: as itself {}, as {} {}",
                r.memory,
                k.name(),
                pct(own),
                k.twin().name(),
                pct(twin)
            ));
        }
    }
    out.push(Finding {
        section: "4.4".into(),
        claim: "The system fails on the deterministic strategies: each is most often classified as its random \
                version (Crash as Rnd Crash, ZigZag as Rnd ZigZag)."
            .into(),
        verdict: verdict(ok.iter().all(|&b| b), ok.iter().any(|&b| b)),
        evidence: cells.join("; "),
    });

    // 4.5.1: Model 3 best for type-3 strategies, Model 1 for type-2.
    let onehot: Vec<_> = clo
        .runs
        .iter()
        .filter(|r| r.encoding.to_string() == "onehot" && r.accuracy.is_some())
        .collect();
    let accuracy_at = |k: StrategyKind, memory: MemoryModel| -> Option<f64> {
        onehot
            .iter()
            .find(|r| r.memory == memory)?
            .accuracy
            .as_ref()?
            .get(k.name(), "dt")
    };
    let (mut cells, mut ok) = (Vec::new(), Vec::new());
    for k in StrategyKind::ALL {
        let want = if k.thesis_type() == 3 {
            MemoryModel::MODEL3
        } else {
            MemoryModel::MODEL1
        };
        let values: Vec<(MemoryModel, f64)> = MemoryModel::THESIS
            .iter()
            .filter_map(|&m| Some((m, accuracy_at(k, m)?)))
            .collect();
        let best = values.iter().map(|v| v.1).fold(f64::NEG_INFINITY, f64::max);
        if let Some(&(_, v)) = values.iter().find(|v| v.0 == want) {
            // A tie with another model still counts: the expected model is (one of) the best.
            ok.push(v >= best - 1e-9);
            let all: Vec<String> = values.iter().map(|(m, v)| format!("{m} {v:.3}")).collect();
            cells.push(format!(
                "{} (type {}): {}",
                k.name(),
                k.thesis_type(),
                all.join(", ")
            ));
        }
    }
    out.push(Finding {
        section: "4.5.1".into(),
        claim: "Type 3 behaviour is captured best by Model 3; type 2 behaviour is better explained by Model 1."
            .into(),
        verdict: verdict(!ok.is_empty() && ok.iter().all(|&b| b), ok.iter().any(|&b| b)),
        evidence: format!("decision tree accuracy (one-hot) under each model: {}", cells.join("; ")),
    });

    // 4.5.1: decision trees are the best classifier.
    let mut classifiers: Vec<&str> = LearnerKind::ALL
        .into_iter()
        .filter(|l| l.uses_encoding())
        .map(LearnerKind::name)
        .collect();
    classifiers.sort_unstable();
    let (mut cells, mut ok) = (Vec::new(), Vec::new());
    for r in &onehot {
        let t = r.accuracy.as_ref().expect("filtered on accuracy");
        let best = classifiers
            .iter()
            .filter_map(|c| Some((*c, t.get("avg", c)?)))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((c, v)) = best {
            let dt = t.get("avg", "dt").unwrap_or(f64::NAN);
            ok.push(dt >= v - 1e-12);
            cells.push(format!("{}: best {c} ({v:.3}), dt {dt:.3}", r.memory));
        }
    }
    out.push(Finding {
        section: "4.5.1".into(),
        claim: "If we were to choose a classifier, we would opt for decision trees: the best average accuracy \
                among the deterministic models."
            .into(),
        verdict: verdict(!ok.is_empty() && ok.iter().all(|&b| b), ok.iter().any(|&b| b)),
        evidence: format!("average accuracy over the six strategies (one-hot): {}", cells.join("; ")),
    });

    // 4.5.2: PFA best on Monte Carlo distance, for all six strategies.
    let mc1 = clo
        .runs
        .iter()
        .find(|r| r.memory == MemoryModel::MODEL1 && r.encoding.to_string() == "onehot")
        .and_then(|r| r.mc_distance.as_ref());
    if let Some(t) = mc1 {
        // The thesis's learners only: the transducer is ours, the oracle a bound.
        let learners: Vec<&String> = t
            .cols
            .iter()
            .filter(|c| *c != "oracle" && *c != "transducer")
            .collect();
        let (mut cells, mut ok) = (Vec::new(), Vec::new());
        for k in StrategyKind::ALL {
            let best = learners
                .iter()
                .filter_map(|l| Some((l.as_str(), t.get(k.name(), l)?)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((l, v)) = best {
                let pfa = t.get(k.name(), "pfa").unwrap_or(f64::NAN);
                ok.push(pfa <= v + 1e-12);
                cells.push(format!("{}: best {l} ({v:.3}), pfa {pfa:.3}", k.name()));
            }
        }
        out.push(Finding {
            section: "4.5.2".into(),
            claim: "PFAs are the best in cloning the agent's behaviour (lowest Monte Carlo distance) for all six \
                    strategies."
                .into(),
            verdict: verdict(ok.iter().all(|&b| b), ok.iter().any(|&b| b)),
            evidence: format!("Model 1 Monte Carlo distance: {}", cells.join("; ")),
        });

        // 4.5.2: random behaviours are harder to reproduce.
        let (mut cells, mut ok) = (Vec::new(), Vec::new());
        for k in [Walk, Crash, ZigZag] {
            if let (Some(d), Some(r)) = (t.get(k.name(), "pfa"), t.get(k.twin().name(), "pfa")) {
                ok.push(r > d);
                cells.push(format!("{} {d:.3} vs {} {r:.3}", k.name(), k.twin().name()));
            }
        }
        out.push(Finding {
            section: "4.5.2".into(),
            claim:
                "Random behaviours are harder to reproduce than their deterministic counterparts."
                    .into(),
            verdict: verdict(ok.iter().all(|&b| b), ok.iter().any(|&b| b)),
            evidence: format!(
                "PFA clone's Model 1 Monte Carlo distance: {}",
                cells.join("; ")
            ),
        });
    }
    out
}
