//! Behaviour cloning (thesis Sections 3.2.2 and 4.5): every learner trained on each strategy's
//! training set, per memory model and feature encoding; Testing Group 1 gives the predictive
//! accuracy of Figure 7 and the Monte Carlo distance of Figure 8, each with an `oracle` column (the
//! true strategy as predictor; two independent runs of it on the same map).
//!
//! **Jobs.** One job is a learner x memory x encoding x strategy (the automata read no features and
//! are trained once per memory, under the encoding `-`). Every random stream a job uses comes from
//! `seed::derive(protocol.seed, ["cloning", what, learner, memory, encoding, strategy, map])`, and
//! jobs run in parallel but are collected in their fixed order, so the deterministic part of the
//! results ([`CloningReport`]) is identical with any number of threads; wall-clock timings live
//! apart in [`CloningTimings`].
//!
//! **Cells.** Accuracy (Equation 8) is the mean over the strategy's Group 1 traces: argmax for the
//! deterministic learners, a sample from a derived seed for the stochastic ones (the transducer and a
//! sampled PFA reading). The parallel expected-accuracy table holds the exact mean probability of
//! the true action for stochastic learners and, for deterministic ones, their accuracy (the
//! expectation of a prediction that does not vary). The Monte Carlo distance is the mean over the
//! Group 1 maps of `H(T, T')`, `T` the clone's `protocol.steps`-step run from the map's start and
//! `T'` that strategy's Group 1 trace on the map. Monte Carlo tables are made for every memory of
//! `mc_memories` and every encoding (the thesis's Figure 8 is one-hot, Model 1).
//!
//! **Study.** Which PFA reading and which encoding explain the thesis's numbers: the mean absolute
//! difference from each thesis table (`fig7_accuracy_model{1,2,3}`, `fig8_mc_distance_model1`) of
//! the PFA column under each [`PfaReading`], and of the classifier columns under each encoding.

use super::protocol::{Protocol, TestTrace};
use super::{Table, mean_abs_difference, thesis_table};
use crate::agents::{MemoryModel, PolicyAgent, StrategyKind};
use crate::error::{Error, Result};
use crate::eval::{mc_distance, oracle_accuracy, predictive_accuracy};
use crate::learn::{
    AnyModel, Encoding, LearnerKind, LearnerSettings, PfaPolicyParams, PfaReading, train,
};
use crate::seed;
use crate::trace::{Trace, record};
use crate::world::Map;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// What the cloning experiment runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CloningSettings {
    /// Learners, in column order (default the thesis's pfa, dt, pnn, knn, rprop, nb, then the
    /// transducer).
    pub learners: Vec<LearnerKind>,
    /// Memory models of the accuracy tables (default Models 1-3).
    pub memories: Vec<MemoryModel>,
    /// Encodings of the classifiers' features (default onehot and codes).
    pub encodings: Vec<Encoding>,
    /// Every learner's hyperparameters.
    pub learner: LearnerSettings,
    /// Memory models of the Monte Carlo tables (default Models 1-3; the thesis printed Model 1).
    pub mc_memories: Vec<MemoryModel>,
    /// Evaluate the PFA under every reading for the study (the tables use `learner.pfa_reading`).
    pub reading_study: bool,
}

impl Default for CloningSettings {
    fn default() -> Self {
        CloningSettings {
            learners: LearnerKind::ALL.to_vec(),
            memories: MemoryModel::THESIS.to_vec(),
            encodings: Encoding::ALL.to_vec(),
            learner: LearnerSettings::default(),
            mc_memories: MemoryModel::THESIS.to_vec(),
            reading_study: true,
        }
    }
}

impl CloningSettings {
    pub fn validate(&self) -> Result<()> {
        if self.learners.is_empty() || self.encodings.is_empty() {
            return Err(Error::Invalid(
                "cloning needs at least one learner and one encoding".into(),
            ));
        }
        if self.memories.is_empty() && self.mc_memories.is_empty() {
            return Err(Error::Invalid(
                "cloning needs at least one memory model (memories or mc_memories)".into(),
            ));
        }
        Ok(())
    }
}

/// The tables of one memory model x encoding.
#[derive(Debug, Clone, Serialize)]
pub struct CloningRun {
    pub memory: MemoryModel,
    pub encoding: Encoding,
    /// Figure 7 (strategy x learner + `oracle`), when `memory` is in `memories`.
    pub accuracy: Option<Table>,
    /// The expected accuracy beside it.
    pub expected_accuracy: Option<Table>,
    /// Figure 8 (strategy x learner + `oracle`), when `memory` is in `mc_memories`.
    pub mc_distance: Option<Table>,
    /// The thesis's counterparts, by [`thesis_table`] name, when it printed them.
    pub thesis_accuracy: Option<String>,
    pub thesis_mc_distance: Option<String>,
    /// Mean absolute difference from them over the shared cells.
    pub accuracy_mad: Option<f64>,
    pub mc_distance_mad: Option<f64>,
}

/// Which PFA reading and which encoding come closest to the thesis (mean absolute differences).
#[derive(Debug, Clone, Serialize)]
pub struct CloningStudy {
    /// Rows: the PFA readings; columns: the thesis tables; cell: MAD of the PFA column.
    pub pfa_reading: Table,
    /// Rows: the encodings; columns: the thesis tables; cell: MAD of the classifier columns.
    pub encoding: Table,
    /// The row of lowest scale-free mean MAD in each (see `best_row`).
    pub best_reading: Option<String>,
    pub best_encoding: Option<String>,
}

/// The deterministic results: identical for identical inputs, whatever the thread count.
#[derive(Debug, Clone, Serialize)]
pub struct CloningReport {
    pub settings: CloningSettings,
    pub runs: Vec<CloningRun>,
    pub study: CloningStudy,
}

/// Wall-clock seconds: the whole run, and per learner the sum over its jobs (training and
/// evaluation; jobs overlap when run in parallel).
#[derive(Debug, Clone, Serialize)]
pub struct CloningTimings {
    pub total_seconds: f64,
    pub per_learner: Vec<(LearnerKind, f64)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct CloningResults {
    pub report: CloningReport,
    pub timings: CloningTimings,
}

/// One trained model to evaluate.
#[derive(Debug, Clone, Copy)]
struct Job {
    learner: LearnerKind,
    memory: MemoryModel,
    /// `None` for the automata.
    encoding: Option<Encoding>,
    strategy: StrategyKind,
}

/// A job's cells, per PFA reading evaluated (one entry `None` for the other learners).
struct JobOut {
    evals: Vec<(Option<PfaReading>, Eval)>,
    seconds: f64,
}

#[derive(Debug, Clone, Copy)]
struct Eval {
    accuracy: f64,
    expected: f64,
    mc: f64,
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

fn thesis_name(prefix: &str, memory: MemoryModel) -> Option<String> {
    let name = format!("{prefix}_model{}", memory.thesis_number()?);
    thesis_table(&name).map(|_| name)
}

/// Runs the cloning experiment on the protocol's data: `training` from
/// [`Protocol::training_set`], `group1_maps` and `group1` from [`Protocol::test_maps`] and
/// [`Protocol::test_traces`] of Testing Group 1.
pub fn run_cloning(
    settings: &CloningSettings,
    protocol: &Protocol,
    training: &[(StrategyKind, Vec<Trace>)],
    group1_maps: &[Map],
    group1: &[TestTrace],
) -> Result<CloningResults> {
    settings.validate()?;
    let start = Instant::now();
    let strategies: Vec<StrategyKind> = training.iter().map(|(k, _)| *k).collect();
    if strategies.is_empty() {
        return Err(Error::Invalid("cloning: no training traces".into()));
    }
    for &k in &strategies {
        if !group1.iter().any(|t| t.strategy == k) {
            return Err(Error::Invalid(format!(
                "cloning: no Testing Group 1 trace of strategy {k}"
            )));
        }
    }
    if let Some(t) = group1.iter().find(|t| t.map_index >= group1_maps.len()) {
        return Err(Error::Invalid(format!(
            "cloning: a {} test trace names map {} of {} Group 1 maps",
            t.strategy,
            t.map_index,
            group1_maps.len()
        )));
    }

    let mut memories: Vec<MemoryModel> = settings.memories.clone();
    for &m in &settings.mc_memories {
        if !memories.contains(&m) {
            memories.push(m);
        }
    }
    let mut jobs = Vec::new();
    for &memory in &memories {
        for &learner in &settings.learners {
            let encodings: Vec<Option<Encoding>> = if learner.uses_encoding() {
                settings.encodings.iter().map(|&e| Some(e)).collect()
            } else {
                vec![None]
            };
            for encoding in encodings {
                for &strategy in &strategies {
                    jobs.push(Job {
                        learner,
                        memory,
                        encoding,
                        strategy,
                    });
                }
            }
        }
    }
    let ctx = JobContext {
        settings,
        protocol,
        training,
        group1_maps,
        group1,
    };
    let outs: Vec<JobOut> = jobs
        .par_iter()
        .map(|job| ctx.run_job(job))
        .collect::<Result<_>>()?;
    let oracle = ctx.oracle(&strategies)?;

    let main_reading = settings.learner.get::<PfaPolicyParams>().reading;
    let lookup = |learner: LearnerKind,
                  memory: MemoryModel,
                  encoding: Encoding,
                  strategy: StrategyKind,
                  reading: Option<PfaReading>|
     -> Option<Eval> {
        let i = jobs.iter().position(|j| {
            j.learner == learner
                && j.memory == memory
                && j.strategy == strategy
                && j.encoding.is_none_or(|e| e == encoding)
        })?;
        let want = if learner == LearnerKind::Pfa {
            reading.or(Some(main_reading))
        } else {
            None
        };
        outs[i]
            .evals
            .iter()
            .find(|(r, _)| *r == want)
            .map(|(_, e)| *e)
    };

    let mut rows: Vec<&str> = strategies.iter().map(|k| k.name()).collect();
    rows.push("avg");
    let mut cols: Vec<&str> = settings.learners.iter().map(|l| l.name()).collect();
    cols.push("oracle");
    let table = |name: String,
                 pick: &dyn Fn(LearnerKind, StrategyKind) -> f64,
                 oracle: &dyn Fn(usize) -> f64| {
        let mut t = Table::zeros(&name, "strategy", &rows, &cols);
        for (r, &k) in strategies.iter().enumerate() {
            for (c, &l) in settings.learners.iter().enumerate() {
                t.cells[r][c] = pick(l, k);
            }
            t.cells[r][settings.learners.len()] = oracle(r);
        }
        let n = strategies.len();
        for c in 0..cols.len() {
            t.cells[n][c] = mean((0..n).map(|r| t.cells[r][c]));
        }
        t
    };

    let mut runs = Vec::new();
    for &memory in &memories {
        for &encoding in &settings.encodings {
            let cell = |l, k, f: fn(&Eval) -> f64| {
                lookup(l, memory, encoding, k, None).map_or(f64::NAN, |e| f(&e))
            };
            let (mut accuracy, mut expected, mut mc) = (None, None, None);
            if settings.memories.contains(&memory) {
                accuracy = Some(table(
                    format!("fig7_accuracy_{memory}_{encoding}"),
                    &|l, k| cell(l, k, |e| e.accuracy),
                    &|r| oracle[r].0,
                ));
                expected = Some(table(
                    format!("fig7_expected_accuracy_{memory}_{encoding}"),
                    &|l, k| cell(l, k, |e| e.expected),
                    &|r| oracle[r].0,
                ));
            }
            if settings.mc_memories.contains(&memory) {
                mc = Some(table(
                    format!("fig8_mc_distance_{memory}_{encoding}"),
                    &|l, k| cell(l, k, |e| e.mc),
                    &|r| oracle[r].1,
                ));
            }
            let thesis_accuracy = accuracy
                .as_ref()
                .and_then(|_| thesis_name("fig7_accuracy", memory));
            let thesis_mc = mc
                .as_ref()
                .and_then(|_| thesis_name("fig8_mc_distance", memory));
            let mad = |ours: &Option<Table>, name: &Option<String>| {
                Some(mean_abs_difference(
                    ours.as_ref()?,
                    &thesis_table(name.as_ref()?)?,
                ))
            };
            runs.push(CloningRun {
                memory,
                encoding,
                accuracy_mad: mad(&accuracy, &thesis_accuracy),
                mc_distance_mad: mad(&mc, &thesis_mc),
                accuracy,
                expected_accuracy: expected,
                mc_distance: mc,
                thesis_accuracy,
                thesis_mc_distance: thesis_mc,
            });
        }
    }

    // The study's columns: every thesis table one of our runs has a counterpart of.
    let mut study_cols: Vec<(String, MemoryModel, bool)> = Vec::new();
    for &m in &settings.memories {
        if let Some(n) = thesis_name("fig7_accuracy", m) {
            study_cols.push((n, m, false));
        }
    }
    for &m in &settings.mc_memories {
        if let Some(n) = thesis_name("fig8_mc_distance", m) {
            study_cols.push((n, m, true));
        }
    }
    let col_names: Vec<&str> = study_cols.iter().map(|(n, _, _)| n.as_str()).collect();
    let strategy_table = |name: &str, col: &str, value: &dyn Fn(StrategyKind) -> f64| {
        table(
            name.to_owned(),
            &|l, k| if l.name() == col { value(k) } else { f64::NAN },
            &|_| f64::NAN,
        )
    };
    let readings: Vec<PfaReading> = if !settings.learners.contains(&LearnerKind::Pfa) {
        Vec::new()
    } else if settings.reading_study {
        PfaReading::ALL.to_vec()
    } else {
        vec![main_reading]
    };
    let reading_names: Vec<&str> = readings.iter().map(|r| r.name()).collect();
    let mut pfa_reading = Table::zeros("study_pfa_reading", "reading", &reading_names, &col_names);
    let first_encoding = settings.encodings[0];
    for (r, &reading) in readings.iter().enumerate() {
        for (c, (name, memory, is_mc)) in study_cols.iter().enumerate() {
            let ours = strategy_table(name, "pfa", &|k| {
                lookup(LearnerKind::Pfa, *memory, first_encoding, k, Some(reading))
                    .map_or(f64::NAN, |e| if *is_mc { e.mc } else { e.accuracy })
            });
            pfa_reading.cells[r][c] =
                thesis_table(name).map_or(f64::NAN, |t| only_columns(&ours, &["pfa"], &t));
        }
    }
    let classifiers: Vec<&str> = settings
        .learners
        .iter()
        .filter(|l| l.uses_encoding())
        .map(|l| l.name())
        .collect();
    let encoding_names: Vec<&str> = settings.encodings.iter().map(|e| e.name()).collect();
    let mut encoding = Table::zeros("study_encoding", "encoding", &encoding_names, &col_names);
    for (r, &enc) in settings.encodings.iter().enumerate() {
        for (c, (name, memory, is_mc)) in study_cols.iter().enumerate() {
            let run = runs
                .iter()
                .find(|x| x.memory == *memory && x.encoding == enc);
            let ours = run.and_then(|x| {
                if *is_mc {
                    x.mc_distance.as_ref()
                } else {
                    x.accuracy.as_ref()
                }
            });
            encoding.cells[r][c] = match (ours, thesis_table(name)) {
                (Some(o), Some(t)) if !classifiers.is_empty() => only_columns(o, &classifiers, &t),
                _ => f64::NAN,
            };
        }
    }
    let study = CloningStudy {
        best_reading: best_row(&pfa_reading),
        best_encoding: best_row(&encoding),
        pfa_reading,
        encoding,
    };

    let per_learner = settings
        .learners
        .iter()
        .map(|&l| {
            let s: f64 = jobs
                .iter()
                .zip(&outs)
                .filter(|(j, _)| j.learner == l)
                .map(|(_, o)| o.seconds)
                .sum();
            (l, s)
        })
        .collect();
    Ok(CloningResults {
        report: CloningReport {
            settings: settings.clone(),
            runs,
            study,
        },
        timings: CloningTimings {
            total_seconds: start.elapsed().as_secs_f64(),
            per_learner,
        },
    })
}

/// The MAD between `ours` and `theirs` over the named columns only.
fn only_columns(ours: &Table, cols: &[&str], theirs: &Table) -> f64 {
    let mut sub = Table::zeros(
        &ours.name,
        &ours.row_title,
        &ours.rows.iter().map(String::as_str).collect::<Vec<_>>(),
        cols,
    );
    for (r, row) in ours.rows.iter().enumerate() {
        for (c, col) in cols.iter().enumerate() {
            sub.cells[r][c] = ours.get(row, col).unwrap_or(f64::NAN);
        }
    }
    mean_abs_difference(&sub, theirs)
}

/// The row of lowest scale-free mean: each column divided by its smallest value, then averaged
/// over the row's non-NaN cells, so that Figure 8's distances (MADs near 1) do not outweigh
/// Figure 7's accuracies (MADs near 0.1).
fn best_row(t: &Table) -> Option<String> {
    let col_min: Vec<f64> = (0..t.cols.len())
        .map(|c| {
            t.column(c)
                .into_iter()
                .filter(|x| !x.is_nan())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let means: Vec<f64> = t
        .cells
        .iter()
        .map(|r| {
            mean(
                r.iter()
                    .zip(&col_min)
                    .filter(|(x, m)| !x.is_nan() && **m > 0.0 && m.is_finite())
                    .map(|(x, m)| x / m),
            )
        })
        .collect();
    let best = (0..means.len())
        .filter(|&i| !means[i].is_nan())
        .min_by(|&a, &b| means[a].total_cmp(&means[b]))?;
    Some(t.rows[best].clone())
}

struct JobContext<'a> {
    settings: &'a CloningSettings,
    protocol: &'a Protocol,
    training: &'a [(StrategyKind, Vec<Trace>)],
    group1_maps: &'a [Map],
    group1: &'a [TestTrace],
}

impl JobContext<'_> {
    fn run_job(&self, job: &Job) -> Result<JobOut> {
        let t0 = Instant::now();
        let memory = job.memory.to_string();
        let encoding = job.encoding.map_or("-", Encoding::name);
        let learner = job.learner.name();
        let strategy = job.strategy.name();
        let master = self.protocol.seed;
        let traces = &self
            .training
            .iter()
            .find(|(k, _)| *k == job.strategy)
            .expect("jobs are built from the training strategies")
            .1;
        let learner_settings = self.settings.learner.with_seed(seed::derive(
            master,
            &["cloning", "train", learner, &memory, encoding, strategy],
        ));
        let model = train(
            job.learner,
            &learner_settings,
            job.memory,
            job.encoding.unwrap_or_default(),
            traces,
            strategy,
        )?;
        let variants: Vec<(Option<PfaReading>, AnyModel)> = match &model {
            AnyModel::Pfa(p) if self.settings.reading_study => PfaReading::ALL
                .iter()
                .map(|&r| (Some(r), AnyModel::Pfa(p.with_reading(r))))
                .collect(),
            AnyModel::Pfa(p) => vec![(Some(p.reading()), model.clone())],
            _ => vec![(None, model)],
        };
        let tests: Vec<&TestTrace> = self
            .group1
            .iter()
            .filter(|t| t.strategy == job.strategy)
            .collect();
        let mut evals = Vec::with_capacity(variants.len());
        for (reading, m) in variants {
            let id = match reading {
                Some(r) => format!("{learner}-{r}"),
                None => learner.to_owned(),
            };
            let parts = |what: &'static str, map: &str| -> Vec<String> {
                [what, &id, &memory, encoding, strategy, map]
                    .iter()
                    .map(|s| s.to_string())
                    .collect()
            };
            let derive = |what, map: usize| {
                let p = parts(what, &map.to_string());
                let refs: Vec<&str> = std::iter::once("cloning")
                    .chain(p.iter().map(String::as_str))
                    .collect();
                seed::derive(master, &refs)
            };
            let mut acc = Vec::with_capacity(tests.len());
            let mut exp = Vec::with_capacity(tests.len());
            for t in &tests {
                let mut rng = seed::rng(derive("accuracy", t.map_index), &[]);
                let a = predictive_accuracy(&m, &t.trace, &mut rng);
                acc.push(a.accuracy);
                exp.push(a.expected_accuracy.unwrap_or(a.accuracy));
            }
            let mc = if self.settings.mc_memories.contains(&job.memory) {
                let mut agent = PolicyAgent::new(m.clone(), 0);
                let mut hs = Vec::with_capacity(tests.len());
                for t in &tests {
                    let s = derive("mc", t.map_index);
                    let clone = record(
                        &self.group1_maps[t.map_index],
                        &mut agent,
                        None,
                        self.protocol.steps,
                        s,
                    )?;
                    hs.push(mc_distance(&clone, &t.trace));
                }
                mean(hs.into_iter())
            } else {
                f64::NAN
            };
            evals.push((
                reading,
                Eval {
                    accuracy: mean(acc.into_iter()),
                    expected: mean(exp.into_iter()),
                    mc,
                },
            ));
        }
        Ok(JobOut {
            evals,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// Per strategy: the oracle's mean accuracy over its Group 1 traces, and the mean Monte Carlo
    /// distance between a fresh run of the strategy and its Group 1 trace on each map.
    fn oracle(&self, strategies: &[StrategyKind]) -> Result<Vec<(f64, f64)>> {
        strategies
            .par_iter()
            .map(|&k| {
                let mut acc = Vec::new();
                let mut mc = Vec::new();
                for t in self.group1.iter().filter(|t| t.strategy == k) {
                    let map = t.map_index.to_string();
                    let s =
                        seed::derive(self.protocol.seed, &["cloning", "oracle", k.name(), &map]);
                    acc.push(oracle_accuracy(&mut *k.build(s), &t.trace, s));
                    let s = seed::derive(
                        self.protocol.seed,
                        &["cloning", "mc-oracle", k.name(), &map],
                    );
                    let run = record(
                        &self.group1_maps[t.map_index],
                        &mut k.build(s),
                        None,
                        self.protocol.steps,
                        s,
                    )?;
                    mc.push(mc_distance(&run, &t.trace));
                }
                Ok((mean(acc.into_iter()), mean(mc.into_iter())))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::{Group, quick};
    use crate::learn::DecisionTreeParams;
    use crate::learn::Learner;
    use crate::world::RandomMapParams;
    use std::sync::OnceLock;

    struct Data {
        protocol: Protocol,
        training: Vec<(StrategyKind, Vec<Trace>)>,
        maps: Vec<Map>,
        group1: Vec<TestTrace>,
    }

    fn data() -> &'static Data {
        static DATA: OnceLock<Data> = OnceLock::new();
        DATA.get_or_init(|| {
            let protocol = quick(Protocol::default());
            let training = protocol.training_set().unwrap();
            let maps = protocol.test_maps(Group::One).unwrap();
            let group1 = protocol.test_traces(Group::One, &maps).unwrap();
            Data {
                protocol,
                training,
                maps,
                group1,
            }
        })
    }

    fn quick_results() -> &'static CloningResults {
        static RESULTS: OnceLock<CloningResults> = OnceLock::new();
        RESULTS.get_or_init(|| {
            let d = data();
            run_cloning(
                &CloningSettings::default(),
                &d.protocol,
                &d.training,
                &d.maps,
                &d.group1,
            )
            .unwrap()
        })
    }

    #[test]
    fn model1_dt_clone_of_walk_predicts_it_on_a_new_map() {
        let d = data();
        let walk = &d
            .training
            .iter()
            .find(|(k, _)| *k == StrategyKind::Walk)
            .unwrap()
            .1;
        let model = DecisionTreeParams::new(MemoryModel::MODEL1)
            .fit(walk, "walk")
            .unwrap();
        let map = RandomMapParams::default().generate(99).unwrap();
        let t = record(&map, &mut StrategyKind::Walk.build(1), None, 1000, 1).unwrap();
        let a = predictive_accuracy(&model, &t, &mut seed::rng(0, &[]));
        assert_eq!(a.accuracy, 1.0);
        // And the clone acting on that map retraces walk exactly.
        let clone = record(&map, &mut PolicyAgent::new(model.clone(), 2), None, 1000, 2).unwrap();
        assert_eq!(clone.observations, t.observations);
    }

    #[test]
    fn tables_have_the_thesis_layout_and_oracle_bounds() {
        let r = quick_results();
        assert_eq!(r.report.runs.len(), 6);
        // A single cell is the mean of ~1000 hits or misses: three binomial standard deviations.
        let steps: usize = data().group1.iter().map(|t| t.trace.len()).sum::<usize>() / 6;
        let cell_noise = 3.0 * (0.25 / steps as f64).sqrt();
        for run in &r.report.runs {
            let acc = run.accuracy.as_ref().unwrap();
            let exp = run.expected_accuracy.as_ref().unwrap();
            assert_eq!(acc.rows.last().unwrap(), "avg");
            assert_eq!(acc.cols.last().unwrap(), "oracle");
            assert_eq!(acc.cols.len(), LearnerKind::ALL.len() + 1);
            for k in StrategyKind::ALL {
                let oracle = acc.get(k.name(), "oracle").unwrap();
                if !k.is_stochastic() {
                    assert_eq!(oracle, 1.0, "{k}");
                }
                for l in LearnerKind::ALL {
                    let e = exp.get(k.name(), l.name()).unwrap();
                    let a = acc.get(k.name(), l.name()).unwrap();
                    assert!(a.is_finite() && e.is_finite());
                    for v in [a, e] {
                        assert!(
                            v <= oracle + cell_noise,
                            "{} {k} {l}: {v} > {oracle}",
                            acc.name
                        );
                    }
                }
            }
            for l in LearnerKind::ALL {
                let a = acc.get("avg", l.name()).unwrap();
                assert!(
                    a <= acc.get("avg", "oracle").unwrap() + 0.02,
                    "{} {l}",
                    acc.name
                );
            }
            // Deterministic learners' expected accuracy is their accuracy.
            assert_eq!(acc.get("walk", "dt"), exp.get("walk", "dt"));
            let mc = run.mc_distance.as_ref().unwrap();
            assert!(mc.cells.iter().flatten().all(|h| h.is_finite() && *h > 0.0));
            assert!(run.thesis_accuracy.is_some());
            assert!(run.accuracy_mad.unwrap() >= 0.0);
        }
        let m1 = &r.report.runs[0];
        assert_eq!(
            m1.thesis_mc_distance.as_deref(),
            Some("fig8_mc_distance_model1")
        );
        assert!(m1.mc_distance_mad.is_some());
        // Model 1 clones of walk retrace it: the dt clone's distance is the oracle's.
        let mc = m1.mc_distance.as_ref().unwrap();
        assert_eq!(mc.get("walk", "dt"), mc.get("walk", "oracle"));
        let study = &r.report.study;
        assert_eq!(study.pfa_reading.rows.len(), 4);
        assert_eq!(study.pfa_reading.cols.len(), 4);
        assert!(
            study
                .pfa_reading
                .cells
                .iter()
                .flatten()
                .all(|x| x.is_finite())
        );
        assert!(study.encoding.cells.iter().flatten().all(|x| x.is_finite()));
        assert!(study.best_reading.is_some() && study.best_encoding.is_some());
        assert_eq!(r.timings.per_learner.len(), LearnerKind::ALL.len());
    }

    #[test]
    fn best_row_is_scale_free() {
        // By raw mean `b` wins (5.1 against 5.55); by ratios to each column's best, `a`.
        let mut t = Table::zeros("s", "reading", &["a", "b"], &["x", "y"]);
        t.cells = vec![vec![0.1, 11.0], vec![0.2, 10.0]];
        // a: 0.1/0.1 + 11/10 = 2.1; b: 0.2/0.1 + 10/10 = 3.0.
        assert_eq!(best_row(&t).as_deref(), Some("a"));
        t.cells[0][1] = f64::NAN;
        assert_eq!(best_row(&t).as_deref(), Some("a"));
        t.cells = vec![vec![f64::NAN, f64::NAN], vec![0.2, 10.0]];
        assert_eq!(best_row(&t).as_deref(), Some("b"));
    }

    #[test]
    fn a_trace_is_closest_to_itself() {
        let d = data();
        for map in 0..d.maps.len() {
            let on_map: Vec<&TestTrace> = d.group1.iter().filter(|t| t.map_index == map).collect();
            for a in &on_map {
                let own = mc_distance(&a.trace, &a.trace);
                for b in &on_map {
                    if a.strategy != b.strategy {
                        let other = mc_distance(&a.trace, &b.trace);
                        assert!(
                            own < other,
                            "{} vs {}: {own} >= {other}",
                            a.strategy,
                            b.strategy
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn same_results_with_one_or_two_threads() {
        let d = data();
        let settings = CloningSettings {
            memories: vec![MemoryModel::MODEL3],
            mc_memories: vec![MemoryModel::MODEL1],
            ..CloningSettings::default()
        };
        let run = |n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
                .install(|| run_cloning(&settings, &d.protocol, &d.training, &d.maps, &d.group1))
                .unwrap()
        };
        let one = serde_json::to_string(&run(1).report).unwrap();
        let two = serde_json::to_string(&run(2).report).unwrap();
        assert_eq!(one, two);
        assert!(one.contains("fig7_accuracy_model3_codes"));
        assert!(one.contains("fig8_mc_distance_model1_onehot"));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let d = data();
        let empty = CloningSettings {
            learners: vec![],
            ..CloningSettings::default()
        };
        assert!(run_cloning(&empty, &d.protocol, &d.training, &d.maps, &d.group1).is_err());
        let s = CloningSettings::default();
        let e = run_cloning(&s, &d.protocol, &d.training, &d.maps, &d.group1[..1]).unwrap_err();
        assert!(e.to_string().contains("Group 1"), "{e}");
        let json = serde_json::to_string(&s).unwrap();
        let back: CloningSettings = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        assert!(serde_json::from_str::<CloningSettings>(r#"{"learner":{"knn":3}}"#).is_err());
    }
}
