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

use super::check;
use super::matrix::{Key, LearnerColumn, LearnerMatrix, Matrix, StrategyRow, mean_abs_difference};
use super::protocol::{Protocol, TestTrace};
use super::thesis::{CloningThesis, ThesisFigure};
use super::trained::Trained;
use crate::agents::{Behaviour, MemoryModel, StrategyKind};
use crate::error::{Error, Result};
use crate::eval::{mc_distance, predictive_accuracy};
use crate::learn::{AnyModel, Encoding, LearnerKind, LearnerSettings, PfaPolicyParams, PfaReading};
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
    /// Checks every setting, naming its key (`cloning.learner.pnn_sigma`) in the error.
    pub fn validate(&self) -> Result<()> {
        check::distinct_non_empty("cloning.learners", &self.learners)?;
        check::distinct_non_empty("cloning.encodings", &self.encodings)?;
        if self.memories.is_empty() && self.mc_memories.is_empty() {
            return Err(Error::Invalid(
                "cloning.memories, cloning.mc_memories: expected at least one memory model in one \
                 of them, got two empty lists"
                    .into(),
            ));
        }
        for (key, list) in [
            ("cloning.memories", &self.memories),
            ("cloning.mc_memories", &self.mc_memories),
        ] {
            if !list.is_empty() {
                check::distinct_non_empty(key, list)?;
            }
        }
        check_learner_settings(&self.learner)
    }

    /// The memory models of `memories`, then those only in `mc_memories`.
    fn all_memories(&self) -> Vec<MemoryModel> {
        let mut memories = self.memories.clone();
        for &m in &self.mc_memories {
            if !memories.contains(&m) {
                memories.push(m);
            }
        }
        memories
    }
}

/// Every learner hyperparameter in range, by its key under `cloning.learner`: each learner's own
/// parameter check. (Settings are checked as they are read or built too; this keeps `validate` the
/// one place that vouches for a whole config.)
fn check_learner_settings(l: &LearnerSettings) -> Result<()> {
    for kind in LearnerKind::ALL {
        check::keyed(&format!("cloning.learner.{kind}"), l.spec(kind).check())?;
    }
    Ok(())
}

/// The tables of one memory model x encoding.
#[derive(Debug, Clone, Serialize)]
pub struct CloningRun {
    pub memory: MemoryModel,
    pub encoding: Encoding,
    /// Figure 7 (strategy x learner + `oracle`), when `memory` is in `memories`.
    pub accuracy: Option<LearnerMatrix>,
    /// The expected accuracy beside it.
    pub expected_accuracy: Option<LearnerMatrix>,
    /// Figure 8 (strategy x learner + `oracle`), when `memory` is in `mc_memories`.
    pub mc_distance: Option<LearnerMatrix>,
    /// The thesis's counterparts, when it printed them.
    pub thesis_accuracy: Option<CloningThesis>,
    pub thesis_mc_distance: Option<CloningThesis>,
    /// Mean absolute difference from them over the shared cells.
    pub accuracy_mad: Option<f64>,
    pub mc_distance_mad: Option<f64>,
}

/// Which PFA reading and which encoding come closest to the thesis (mean absolute differences).
#[derive(Debug, Clone, Serialize)]
pub struct CloningStudy {
    /// Rows: the PFA readings; columns: the thesis tables; cell: MAD of the PFA column.
    pub pfa_reading: Matrix<PfaReading, CloningThesis>,
    /// Rows: the encodings; columns: the thesis tables; cell: MAD of the classifier columns.
    pub encoding: Matrix<Encoding, CloningThesis>,
    /// The row of lowest relative mean in each (see [`relative_means`]).
    pub best_reading: Option<PfaReading>,
    pub best_encoding: Option<Encoding>,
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

/// The true strategy's cells of one strategy: the bounds of Figures 7 and 8.
#[derive(Debug, Clone, Copy)]
struct OracleEval {
    accuracy: f64,
    mc: f64,
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Runs the cloning experiment on the protocol's data: `training` from
/// [`Protocol::training_set`], `group1_maps` and `group1` from [`Protocol::test_maps`] and
/// [`Protocol::test_traces`] of Testing Group 1. A model `trained` holds (the recognition
/// experiment's automata, when they are the models cloning would train) is taken from it.
pub fn run_cloning(
    trained: &Trained,
    settings: &CloningSettings,
    protocol: &Protocol,
    training: &[(StrategyKind, Vec<Trace>)],
    group1_maps: &[Map],
    group1: &[TestTrace],
) -> Result<CloningResults> {
    settings.validate()?;
    let start = Instant::now();
    let strategies = check_inputs(training, group1_maps, group1)?;
    let memories = settings.all_memories();
    let jobs = make_jobs(settings, &memories, &strategies);
    let ctx = JobContext {
        trained,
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
    let evaluated = Evaluated {
        settings,
        oracle: ctx.oracle(&strategies)?,
        strategies,
        jobs,
        outs,
    };
    let runs: Vec<CloningRun> = memories
        .iter()
        .flat_map(|&m| settings.encodings.iter().map(move |&e| (m, e)))
        .map(|(memory, encoding)| evaluated.run(memory, encoding))
        .collect();
    let study = evaluated.study(&runs);
    Ok(CloningResults {
        timings: CloningTimings {
            total_seconds: start.elapsed().as_secs_f64(),
            per_learner: evaluated.seconds_per_learner(),
        },
        report: CloningReport {
            settings: settings.clone(),
            runs,
            study,
        },
    })
}

/// The strategies of the training set, once every one has Group 1 traces on maps that exist.
fn check_inputs(
    training: &[(StrategyKind, Vec<Trace>)],
    group1_maps: &[Map],
    group1: &[TestTrace],
) -> Result<Vec<StrategyKind>> {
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
    Ok(strategies)
}

/// Every learner x memory x encoding x strategy, in the fixed order the results are collected in
/// (the automata once per memory, under no encoding).
fn make_jobs(
    settings: &CloningSettings,
    memories: &[MemoryModel],
    strategies: &[StrategyKind],
) -> Vec<Job> {
    let mut jobs = Vec::new();
    for &memory in memories {
        for &learner in &settings.learners {
            let encodings: Vec<Option<Encoding>> = if learner.uses_encoding() {
                settings.encodings.iter().map(|&e| Some(e)).collect()
            } else {
                vec![None]
            };
            for encoding in encodings {
                for &strategy in strategies {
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
    jobs
}

/// Every job evaluated, and the oracle: what the tables are made of.
struct Evaluated<'a> {
    settings: &'a CloningSettings,
    strategies: Vec<StrategyKind>,
    jobs: Vec<Job>,
    outs: Vec<JobOut>,
    /// Per strategy, in `strategies`' order.
    oracle: Vec<OracleEval>,
}

/// Which cell of an evaluation a table shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Metric {
    Accuracy,
    ExpectedAccuracy,
    McDistance,
}

impl Metric {
    fn of(self, e: &Eval) -> f64 {
        match self {
            Metric::Accuracy => e.accuracy,
            Metric::ExpectedAccuracy => e.expected,
            Metric::McDistance => e.mc,
        }
    }

    /// The oracle's cell: its expected accuracy is its accuracy (it gives each action its
    /// probability).
    fn of_oracle(self, o: &OracleEval) -> f64 {
        match self {
            Metric::Accuracy | Metric::ExpectedAccuracy => o.accuracy,
            Metric::McDistance => o.mc,
        }
    }

    fn stem(self) -> &'static str {
        match self {
            Metric::Accuracy => "fig7_accuracy",
            Metric::ExpectedAccuracy => "fig7_expected_accuracy",
            Metric::McDistance => "fig8_mc_distance",
        }
    }
}

impl Evaluated<'_> {
    /// The evaluation of one learner on one strategy; the PFA under `reading`, or under the
    /// tables' reading when `None`.
    fn eval(
        &self,
        learner: LearnerKind,
        memory: MemoryModel,
        encoding: Encoding,
        strategy: StrategyKind,
        reading: Option<PfaReading>,
    ) -> Option<Eval> {
        let i = self.jobs.iter().position(|j| {
            j.learner == learner
                && j.memory == memory
                && j.strategy == strategy
                && j.encoding.is_none_or(|e| e == encoding)
        })?;
        let want = if learner == LearnerKind::Pfa {
            reading.or(Some(self.settings.learner.get::<PfaPolicyParams>().reading))
        } else {
            None
        };
        self.outs[i]
            .evals
            .iter()
            .find(|(r, _)| *r == want)
            .map(|(_, e)| *e)
    }

    /// A strategy x `cols` table of `metric`, with the mean row.
    fn matrix(
        &self,
        name: String,
        cols: Vec<LearnerColumn>,
        memory: MemoryModel,
        encoding: Encoding,
        metric: Metric,
        reading: Option<PfaReading>,
    ) -> LearnerMatrix {
        let mut rows: Vec<StrategyRow> = self
            .strategies
            .iter()
            .map(|&k| StrategyRow::Strategy(k))
            .collect();
        rows.push(StrategyRow::Mean);
        let n = self.strategies.len();
        let mut m = Matrix::from_fn(name, "strategy", rows, cols, |row, col| match (row, col) {
            (StrategyRow::Mean, _) => 0.0,
            (StrategyRow::Strategy(k), LearnerColumn::Learner(l)) => self
                .eval(l, memory, encoding, k, reading)
                .map_or(f64::NAN, |e| metric.of(&e)),
            (StrategyRow::Strategy(k), LearnerColumn::Oracle) => {
                let r = self.strategies.iter().position(|&s| s == k).expect("a row");
                metric.of_oracle(&self.oracle[r])
            }
        });
        for c in 0..m.cols().len() {
            let column = m.column(c);
            *m.cell_mut(n, c) = mean(column[..n].iter().copied());
        }
        m
    }

    /// The tables of one memory model x encoding, beside the thesis's.
    fn run(&self, memory: MemoryModel, encoding: Encoding) -> CloningRun {
        let s = self.settings;
        let mut cols: Vec<LearnerColumn> = s
            .learners
            .iter()
            .map(|&l| LearnerColumn::Learner(l))
            .collect();
        cols.push(LearnerColumn::Oracle);
        let table = |metric: Metric| {
            self.matrix(
                format!("{}_{memory}_{encoding}", metric.stem()),
                cols.clone(),
                memory,
                encoding,
                metric,
                None,
            )
        };
        let (accuracy, expected_accuracy) = if s.memories.contains(&memory) {
            (
                Some(table(Metric::Accuracy)),
                Some(table(Metric::ExpectedAccuracy)),
            )
        } else {
            (None, None)
        };
        let mc_distance = s
            .mc_memories
            .contains(&memory)
            .then(|| table(Metric::McDistance));
        let thesis_accuracy = accuracy
            .as_ref()
            .and_then(|_| CloningThesis::cloning(ThesisFigure::Accuracy, memory));
        let thesis_mc_distance = mc_distance
            .as_ref()
            .and_then(|_| CloningThesis::cloning(ThesisFigure::McDistance, memory));
        let mad = |ours: &Option<LearnerMatrix>, thesis: Option<CloningThesis>| {
            Some(mean_abs_difference(ours.as_ref()?, &thesis?.matrix()))
        };
        CloningRun {
            memory,
            encoding,
            accuracy_mad: mad(&accuracy, thesis_accuracy),
            mc_distance_mad: mad(&mc_distance, thesis_mc_distance),
            accuracy,
            expected_accuracy,
            mc_distance,
            thesis_accuracy,
            thesis_mc_distance,
        }
    }

    /// Which PFA reading and which encoding explain the thesis's tables best.
    fn study(&self, runs: &[CloningRun]) -> CloningStudy {
        let s = self.settings;
        // The study's columns: every thesis table one of our runs has a counterpart of.
        let mut columns: Vec<CloningThesis> = s
            .memories
            .iter()
            .filter_map(|&m| CloningThesis::cloning(ThesisFigure::Accuracy, m))
            .collect();
        columns.extend(
            s.mc_memories
                .iter()
                .filter_map(|&m| CloningThesis::cloning(ThesisFigure::McDistance, m)),
        );
        let metric = |t: &CloningThesis| match t.figure() {
            ThesisFigure::McDistance => Metric::McDistance,
            _ => Metric::Accuracy,
        };
        let readings: Vec<PfaReading> = if !s.learners.contains(&LearnerKind::Pfa) {
            Vec::new()
        } else if s.reading_study {
            PfaReading::ALL.to_vec()
        } else {
            vec![s.learner.get::<PfaPolicyParams>().reading]
        };
        let first_encoding = s.encodings[0];
        let pfa = LearnerColumn::Learner(LearnerKind::Pfa);
        let pfa_reading = Matrix::from_fn(
            "study_pfa_reading",
            "reading",
            readings,
            columns.clone(),
            |reading, thesis| {
                let ours = self.matrix(
                    thesis.name(),
                    vec![pfa],
                    thesis.memory(),
                    first_encoding,
                    metric(&thesis),
                    Some(reading),
                );
                mean_abs_difference(&ours, &thesis.matrix())
            },
        );
        let classifiers: Vec<LearnerColumn> = s
            .learners
            .iter()
            .filter(|l| l.uses_encoding())
            .map(|&l| LearnerColumn::Learner(l))
            .collect();
        let encoding = Matrix::from_fn(
            "study_encoding",
            "encoding",
            s.encodings.clone(),
            columns,
            |enc, thesis| {
                let run = runs
                    .iter()
                    .find(|x| x.memory == thesis.memory() && x.encoding == enc);
                let ours = run.and_then(|x| match thesis.figure() {
                    ThesisFigure::McDistance => x.mc_distance.as_ref(),
                    _ => x.accuracy.as_ref(),
                });
                match ours {
                    Some(o) if !classifiers.is_empty() => {
                        mad_over_columns(o, &classifiers, &thesis.matrix())
                    }
                    _ => f64::NAN,
                }
            },
        );
        CloningStudy {
            best_reading: best_row(&pfa_reading),
            best_encoding: best_row(&encoding),
            pfa_reading,
            encoding,
        }
    }

    /// Per learner, the seconds of its jobs, summed.
    fn seconds_per_learner(&self) -> Vec<(LearnerKind, f64)> {
        self.settings
            .learners
            .iter()
            .map(|&l| {
                let s: f64 = self
                    .jobs
                    .iter()
                    .zip(&self.outs)
                    .filter(|(j, _)| j.learner == l)
                    .map(|(_, o)| o.seconds)
                    .sum();
                (l, s)
            })
            .collect()
    }
}

/// The MAD between `ours` and `theirs` over the given columns only.
fn mad_over_columns(ours: &LearnerMatrix, cols: &[LearnerColumn], theirs: &LearnerMatrix) -> f64 {
    let sub = Matrix::from_fn(
        ours.name(),
        ours.row_title(),
        ours.rows().to_vec(),
        cols.to_vec(),
        |r, c| ours.get(r, c).unwrap_or(f64::NAN),
    );
    mean_abs_difference(&sub, theirs)
}

/// Per row, the mean of its cells relative to each column's best (smallest) value: 1 for a row
/// that is best in every column. Dividing by the column's best keeps Figure 8's distances (MADs
/// near 1) from outweighing Figure 7's accuracies (MADs near 0.1). NaN cells are left out.
pub fn relative_means<R: Key, C: Key>(t: &Matrix<R, C>) -> Vec<f64> {
    let col_min: Vec<f64> = (0..t.cols().len())
        .map(|c| {
            t.column(c)
                .into_iter()
                .filter(|x| !x.is_nan())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    t.cells()
        .iter()
        .map(|r| {
            mean(
                r.iter()
                    .zip(&col_min)
                    .filter(|(x, m)| !x.is_nan() && **m > 0.0 && m.is_finite())
                    .map(|(x, m)| x / m),
            )
        })
        .collect()
}

/// The row of lowest [`relative_means`].
fn best_row<R: Key, C: Key>(t: &Matrix<R, C>) -> Option<R> {
    let means = relative_means(t);
    let best = (0..means.len())
        .filter(|&i| !means[i].is_nan())
        .min_by(|&a, &b| means[a].total_cmp(&means[b]))?;
    Some(t.rows()[best])
}

struct JobContext<'a> {
    trained: &'a Trained,
    settings: &'a CloningSettings,
    protocol: &'a Protocol,
    training: &'a [(StrategyKind, Vec<Trace>)],
    group1_maps: &'a [Map],
    group1: &'a [TestTrace],
}

impl JobContext<'_> {
    /// Trains the job's model and evaluates it (the PFA under each reading the study needs).
    fn run_job(&self, job: &Job) -> Result<JobOut> {
        let t0 = Instant::now();
        let model = self.train_job(job)?;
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
        let evals = variants
            .into_iter()
            .map(|(reading, m)| Ok((reading, self.evaluate(job, reading, m, &tests)?)))
            .collect::<Result<_>>()?;
        Ok(JobOut {
            evals,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }

    /// The job's model, trained on its strategy's training traces from the job's own seed.
    fn train_job(&self, job: &Job) -> Result<AnyModel> {
        let memory = job.memory.to_string();
        let encoding = job.encoding.map_or("-", Encoding::name);
        let strategy = job.strategy.name();
        let traces = &self
            .training
            .iter()
            .find(|(k, _)| *k == job.strategy)
            .expect("jobs are built from the training strategies")
            .1;
        let learner_settings = self.settings.learner.with_seed(seed::derive(
            self.protocol.seed,
            &[
                "cloning",
                "train",
                job.learner.name(),
                &memory,
                encoding,
                strategy,
            ],
        ));
        self.trained.train(
            job.learner,
            &learner_settings,
            job.memory,
            job.encoding.unwrap_or_default(),
            traces,
            strategy,
        )
    }

    /// One model's cells on the job's Group 1 traces: accuracy and expected accuracy on each, and
    /// the Monte Carlo distance of its clone on each map when the memory has Figure 8 tables.
    fn evaluate(
        &self,
        job: &Job,
        reading: Option<PfaReading>,
        m: AnyModel,
        tests: &[&TestTrace],
    ) -> Result<Eval> {
        let memory = job.memory.to_string();
        let encoding = job.encoding.map_or("-", Encoding::name);
        let learner = job.learner.name();
        let strategy = job.strategy.name();
        let id = match reading {
            Some(r) => format!("{learner}-{r}"),
            None => learner.to_owned(),
        };
        let derive = |what: &str, map: usize| {
            let map = map.to_string();
            let parts = ["cloning", what, &id, &memory, encoding, strategy, &map];
            seed::derive(self.protocol.seed, &parts)
        };
        let mut acc = Vec::with_capacity(tests.len());
        let mut exp = Vec::with_capacity(tests.len());
        for t in tests {
            let mut rng = seed::rng(derive("accuracy", t.map_index), &[]);
            let a = predictive_accuracy(&mut *m.agent(0), &t.trace, &mut rng);
            acc.push(a.accuracy);
            exp.push(a.expected_accuracy.unwrap_or(a.accuracy));
        }
        let mc = if self.settings.mc_memories.contains(&job.memory) {
            let mut agent = m.agent(0);
            let mut hs = Vec::with_capacity(tests.len());
            for t in tests {
                let clone = record(
                    &self.group1_maps[t.map_index],
                    &mut agent,
                    None,
                    self.protocol.steps,
                    derive("mc", t.map_index),
                )?;
                hs.push(mc_distance(&clone, &t.trace));
            }
            mean(hs.into_iter())
        } else {
            f64::NAN
        };
        Ok(Eval {
            accuracy: mean(acc.into_iter()),
            expected: mean(exp.into_iter()),
            mc,
        })
    }

    /// Per strategy: the oracle's mean accuracy over its Group 1 traces, and the mean Monte Carlo
    /// distance between a fresh run of the strategy and its Group 1 trace on each map.
    fn oracle(&self, strategies: &[StrategyKind]) -> Result<Vec<OracleEval>> {
        strategies
            .par_iter()
            .map(|&k| {
                let mut acc = Vec::new();
                let mut mc = Vec::new();
                for t in self.group1.iter().filter(|t| t.strategy == k) {
                    let map = t.map_index.to_string();
                    let s =
                        seed::derive(self.protocol.seed, &["cloning", "oracle", k.name(), &map]);
                    let a = predictive_accuracy(&mut *k.build(s), &t.trace, &mut seed::rng(s, &[]));
                    acc.push(a.expected_accuracy.unwrap_or(a.accuracy));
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
                Ok(OracleEval {
                    accuracy: mean(acc.into_iter()),
                    mc: mean(mc.into_iter()),
                })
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
                &Trained::default(),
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
            .find(|(k, _)| *k == StrategyKind::WALK)
            .unwrap()
            .1;
        let model = DecisionTreeParams::new(MemoryModel::MODEL1)
            .fit(walk, "walk")
            .unwrap();
        let map = RandomMapParams::default().generate(99).unwrap();
        let t = record(&map, &mut StrategyKind::WALK.build(1), None, 1000, 1).unwrap();
        let a = predictive_accuracy(&mut *model.agent(0), &t, &mut seed::rng(0, &[]));
        assert_eq!(a.accuracy, 1.0);
        // And the clone acting on that map retraces walk exactly.
        let clone = record(&map, &mut model.agent(2), None, 1000, 2).unwrap();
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
            assert_eq!(acc.rows().last(), Some(&StrategyRow::Mean));
            assert_eq!(acc.cols().last(), Some(&LearnerColumn::Oracle));
            assert_eq!(acc.cols().len(), LearnerKind::ALL.len() + 1);
            for &k in StrategyKind::thesis() {
                let row = StrategyRow::Strategy(k);
                let oracle = acc.get(row, LearnerColumn::Oracle).unwrap();
                if !k.is_stochastic() {
                    assert_eq!(oracle, 1.0, "{k}");
                }
                for l in LearnerKind::ALL {
                    let e = exp.get(row, LearnerColumn::Learner(l)).unwrap();
                    let a = acc.get(row, LearnerColumn::Learner(l)).unwrap();
                    assert!(a.is_finite() && e.is_finite());
                    for v in [a, e] {
                        assert!(
                            v <= oracle + cell_noise,
                            "{} {k} {l}: {v} > {oracle}",
                            acc.name()
                        );
                    }
                }
            }
            for l in LearnerKind::ALL {
                let a = acc
                    .get(StrategyRow::Mean, LearnerColumn::Learner(l))
                    .unwrap();
                assert!(
                    a <= acc.get(StrategyRow::Mean, LearnerColumn::Oracle).unwrap() + 0.02,
                    "{} {l}",
                    acc.name()
                );
            }
            // Deterministic learners' expected accuracy is their accuracy.
            let walk_dt = (
                StrategyRow::Strategy(StrategyKind::WALK),
                LearnerColumn::Learner(LearnerKind::Dt),
            );
            assert_eq!(acc.get(walk_dt.0, walk_dt.1), exp.get(walk_dt.0, walk_dt.1));
            let mc = run.mc_distance.as_ref().unwrap();
            assert!(
                mc.cells()
                    .iter()
                    .flatten()
                    .all(|h| h.is_finite() && *h > 0.0)
            );
            assert!(run.thesis_accuracy.is_some());
            assert!(run.accuracy_mad.unwrap() >= 0.0);
        }
        let m1 = &r.report.runs[0];
        assert_eq!(
            m1.thesis_mc_distance.map(|t| t.name()).as_deref(),
            Some("fig8_mc_distance_model1")
        );
        assert!(m1.mc_distance_mad.is_some());
        // Model 1 clones of walk retrace it: the dt clone's distance is the oracle's.
        let mc = m1.mc_distance.as_ref().unwrap();
        let walk = StrategyRow::Strategy(StrategyKind::WALK);
        assert_eq!(
            mc.get(walk, LearnerColumn::Learner(LearnerKind::Dt)),
            mc.get(walk, LearnerColumn::Oracle)
        );
        let study = &r.report.study;
        assert_eq!(study.pfa_reading.rows(), PfaReading::ALL);
        assert_eq!(study.pfa_reading.cols().len(), 4);
        assert!(
            study
                .pfa_reading
                .cells()
                .iter()
                .flatten()
                .all(|x| x.is_finite())
        );
        assert!(
            study
                .encoding
                .cells()
                .iter()
                .flatten()
                .all(|x| x.is_finite())
        );
        assert!(study.best_reading.is_some() && study.best_encoding.is_some());
        assert_eq!(r.timings.per_learner.len(), LearnerKind::ALL.len());
    }

    #[test]
    fn best_row_is_scale_free() {
        // By raw mean `b` wins (5.1 against 5.55); by ratios to each column's best, `a`.
        let (a, b) = (PfaReading::Smoothed, PfaReading::Argmax);
        let table = |cells: [[f64; 2]; 2]| {
            Matrix::from_fn("s", "reading", vec![a, b], vec![0usize, 1], |r, c| {
                cells[usize::from(r == b)][c]
            })
        };
        let t = table([[0.1, 11.0], [0.2, 10.0]]);
        // a: (0.1/0.1 + 11/10) / 2 = 1.05; b: (0.2/0.1 + 10/10) / 2 = 1.5.
        assert_eq!(relative_means(&t), [1.05, 1.5]);
        assert_eq!(best_row(&t), Some(a));
        assert_eq!(best_row(&table([[0.1, f64::NAN], [0.2, 10.0]])), Some(a));
        let t = table([[f64::NAN, f64::NAN], [0.2, 10.0]]);
        assert_eq!(best_row(&t), Some(b));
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
                .install(|| {
                    run_cloning(
                        &Trained::default(),
                        &settings,
                        &d.protocol,
                        &d.training,
                        &d.maps,
                        &d.group1,
                    )
                })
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
        assert!(
            run_cloning(
                &Trained::default(),
                &empty,
                &d.protocol,
                &d.training,
                &d.maps,
                &d.group1
            )
            .is_err()
        );
        let s = CloningSettings::default();
        let e = run_cloning(
            &Trained::default(),
            &s,
            &d.protocol,
            &d.training,
            &d.maps,
            &d.group1[..1],
        )
        .unwrap_err();
        assert!(e.to_string().contains("Group 1"), "{e}");
        let json = serde_json::to_string(&s).unwrap();
        let back: CloningSettings = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        assert!(serde_json::from_str::<CloningSettings>(r#"{"learner":{"knn":3}}"#).is_err());
    }
}
