//! Behaviour recognition (thesis Section 4.4): one model per strategy, trained on its 9000
//! training observations; Testing Group 1 gives the distance matrices of Figure 5 and Testing Group 2
//! the confusion matrices of Figure 6, for each memory model and each learner of the registry whose
//! models score traces ([`LearnerKind::scores_traces`]).
//!
//! **Comparable scores.** Every learner's score is a log-likelihood of the trace's actions given its
//! perceptions, whatever the model's size (a window's counts, a machine's states, a belief over
//! hidden states): a larger model is not charged for its size, it is judged on held-out traces. The
//! PFA alone also charges the next perception (its `phi` factor, Equation 5), as the thesis's tables
//! were computed; that term is kept for the thesis's Figures 5 and 6 and no other learner has it.
//! Ties (two models at the same least distance) are counted per run and the first model wins, as
//! [`recognize`] does; the oracle splits its ties (see [`super::oracle`]).

use super::check;
use super::length::{LENGTHS, LearnerSummary, length_table, summaries};
use super::matrix::{Key, LearnerColumn, Matrix, StrategyMatrix, mean_abs_difference};
use super::oracle::{OracleRecognition, oracle_recognition};
use super::protocol::{Protocol, TestTrace};
use super::thesis::{RecognitionThesis, ThesisFigure};
use super::trained::Trained;
use crate::agents::{MemoryModel, StrategyKind};
use crate::error::{Error, Result};
use crate::eval::{DistanceSetting, OnlineReading, distance, recognize_online};
use crate::learn::{
    AnyModel, Encoding, LearnerKind, LearnerSettings, PfaParams, PfaPolicyParams, SequenceModel,
};
use crate::seed;
use crate::trace::Trace;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// How recognition scores: which learners, memories and logarithm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecognitionSettings {
    pub memories: Vec<MemoryModel>,
    /// The learners to recognise with (default: every one whose models score traces); each is
    /// trained with its `cloning.learner` settings.
    pub kinds: Vec<LearnerKind>,
    /// How a score becomes the distance `R` (natural logs over the trace length by default).
    pub distance: DistanceSetting,
    /// `|Sigma|` in the PFA's smoothing (5 by default).
    pub alphabet: u8,
    /// Also run the thesis-compatible PFA (base-2 logs over the transitions, 4 actions) and compare.
    pub thesis_compatible: bool,
    /// The posterior a strategy must keep, to the end of the trace, to count as recognised online.
    pub online_threshold: f64,
    /// The cut points (observations) of recognition against trace length; those longer than the
    /// protocol's traces are left out.
    pub lengths: Vec<usize>,
    /// Per learner, other memory models than `memories` (`[recognition.memories_of] iohmm =
    /// [{perceptions = 2, actions = 1}]`): for a learner whose models barely depend on the window
    /// (a hidden-state model that keeps the window only as its fallback) one memory saves the
    /// training of the others. Empty by default: every learner runs every memory of `memories`.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub memories_of: BTreeMap<LearnerKind, Vec<MemoryModel>>,
}

impl Default for RecognitionSettings {
    fn default() -> Self {
        RecognitionSettings {
            memories: MemoryModel::THESIS.to_vec(),
            kinds: LearnerKind::sequence_learners().collect(),
            distance: DistanceSetting::default(),
            alphabet: 5,
            thesis_compatible: true,
            online_threshold: 0.95,
            lengths: LENGTHS.to_vec(),
            memories_of: BTreeMap::new(),
        }
    }
}

impl RecognitionSettings {
    /// Checks every setting, naming its key (`recognition.online_threshold`) in the error.
    pub fn validate(&self) -> Result<()> {
        check::distinct_non_empty("recognition.memories", &self.memories)?;
        check::distinct_non_empty("recognition.kinds", &self.kinds)?;
        if let Some(k) = self.kinds.iter().find(|k| !k.scores_traces()) {
            return Err(Error::Invalid(format!(
                "recognition.kinds: {k}'s models do not score traces; expected learners among {}",
                LearnerKind::sequence_learner_names()
            )));
        }
        check::keyed(
            "recognition.alphabet",
            PfaParams::new(MemoryModel::MODEL1).with_alphabet(self.alphabet),
        )?;
        check::open_unit("recognition.online_threshold", self.online_threshold)?;
        for (k, memories) in &self.memories_of {
            let key = format!("recognition.memories_of.{k}");
            if !self.kinds.contains(k) {
                return Err(Error::Invalid(format!(
                    "{key}: {k} is not among recognition.kinds"
                )));
            }
            check::distinct_non_empty(&key, memories)?;
        }
        check::distinct_non_empty("recognition.lengths", &self.lengths)?;
        for &n in &self.lengths {
            check::at_least("recognition.lengths", n as u64, 1)?;
        }
        Ok(())
    }

    /// The memory models `kind` runs under: its own list when it has one, else `memories`.
    pub fn memories_for(&self, kind: LearnerKind) -> &[MemoryModel] {
        self.memories_of.get(&kind).unwrap_or(&self.memories)
    }

    /// The cut points that fit traces of `steps` observations, in the config's order.
    fn lengths_within(&self, steps: usize) -> Vec<usize> {
        self.lengths
            .iter()
            .copied()
            .filter(|&n| n <= steps)
            .collect()
    }
}

/// How a recognition run scores: the config's own setting, or the thesis's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RecognitionSetting {
    /// The config's distance setting and alphabet (natural logs over the trace length, 5 actions,
    /// by default).
    Default,
    /// Base-2 logs over the transitions and a 4-action alphabet: how the thesis computed R.
    ThesisCompatible,
}

impl RecognitionSetting {
    pub fn name(self) -> &'static str {
        match self {
            RecognitionSetting::Default => "default",
            RecognitionSetting::ThesisCompatible => "thesis-compatible",
        }
    }

    /// The distance setting and the PFA's alphabet of this setting.
    fn scoring(self, settings: &RecognitionSettings) -> (DistanceSetting, u8) {
        match self {
            RecognitionSetting::Default => (settings.distance, settings.alphabet),
            RecognitionSetting::ThesisCompatible => (DistanceSetting::THESIS, 4),
        }
    }
}

impl fmt::Display for RecognitionSetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The columns of the online-recognition summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnlineStat {
    /// The share of traces whose true strategy ends above the threshold.
    SettledShare,
    /// Over those traces, the mean number of observations after which it stays above.
    MeanObservations,
    /// ... and the median.
    MedianObservations,
}

impl OnlineStat {
    pub const ALL: [OnlineStat; 3] = [
        OnlineStat::SettledShare,
        OnlineStat::MeanObservations,
        OnlineStat::MedianObservations,
    ];
}

impl Key for OnlineStat {
    fn label(&self) -> String {
        match self {
            OnlineStat::SettledShare => "settled_share",
            OnlineStat::MeanObservations => "mean_observations",
            OnlineStat::MedianObservations => "median_observations",
        }
        .to_owned()
    }
}

/// One learner x memory model x setting.
#[derive(Debug, Clone, Serialize)]
pub struct RecognitionRun {
    pub kind: LearnerKind,
    pub memory: MemoryModel,
    pub setting: RecognitionSetting,
    pub distance_setting: DistanceSetting,
    pub alphabet: u8,
    /// Figure 5: mean distance over Testing Group 1 (rows: model, columns: true strategy).
    pub distance: StrategyMatrix,
    /// Figure 6: share of each true strategy's Group 2 traces (columns) recognised as each strategy
    /// (rows).
    pub confusion: StrategyMatrix,
    /// The mean of the confusion diagonal: the share recognised correctly, averaged over strategies.
    pub confusion_diagonal: f64,
    /// Group 2 traces whose least distance was shared by two or more models.
    pub ties: usize,
    /// Online recognition over Group 2, per true strategy.
    pub online: Matrix<StrategyKind, OnlineStat>,
    /// Mean posterior of the true strategy after `t` observations, averaged over Group 2 (rows:
    /// strategy; columns: `t`).
    pub online_curve: Matrix<StrategyKind, usize>,
    /// Mean absolute difference from the thesis's printed Figure 5 / Figure 6 (thesis models only).
    pub thesis_distance_mad: Option<f64>,
    pub thesis_confusion_mad: Option<f64>,
    /// Default setting only: the share of each strategy's Group 2 traces recognised as itself when
    /// cut to their first `n` observations (columns: `n`).
    pub by_length: Option<Matrix<StrategyKind, usize>>,
    /// Default setting only: what each strategy's model learned.
    pub study: Option<Vec<ModelStudy>>,
}

impl RecognitionRun {
    /// The thesis's Figure 5 for this run's memory model, if it printed one.
    pub fn thesis_distance(&self) -> Option<RecognitionThesis> {
        RecognitionThesis::recognition(ThesisFigure::Distance, self.memory)
    }

    /// The thesis's Figure 6 for this run's memory model, if it printed one.
    pub fn thesis_confusion(&self) -> Option<RecognitionThesis> {
        RecognitionThesis::recognition(ThesisFigure::Confusion, self.memory)
    }
}

/// What one strategy's model learned, and how well it explains held-out traces: the study table.
#[derive(Debug, Clone, Serialize)]
pub struct ModelStudy {
    pub strategy: StrategyKind,
    /// Number of hidden states, when the model has them.
    pub states: Option<usize>,
    /// The memory shape it uses, as text (`k=2 j=1`, the features chosen, ...).
    pub shape: String,
    /// Log-likelihood per observation (natural log) of the strategy's own Group 1 traces.
    pub held_out_log_likelihood: f64,
    /// The strategy's twin, and the log-likelihood per observation the twin's model gives these
    /// same traces: the margin the recogniser has to tell the twins apart.
    pub twin: Option<StrategyKind>,
    pub twin_model_log_likelihood: Option<f64>,
    /// The model as a Graphviz graph, for the models that are machines of states (the `smm`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diagram: Option<String>,
}

/// Every run of the recognition experiment, the oracle beside them, and each learner at its best.
#[derive(Debug, Clone, Serialize)]
pub struct RecognitionResults {
    pub settings: RecognitionSettings,
    pub runs: Vec<RecognitionRun>,
    /// The true strategies' exact likelihoods as recogniser: the ceiling.
    pub oracle: OracleRecognition,
    /// Each learner at its best memory model (see [`super::length`]).
    pub summary: Vec<LearnerSummary>,
    /// Mean Group 2 diagonal against trace length, per learner at its summary's memory, and the
    /// oracle.
    pub by_length: Matrix<LearnerColumn, usize>,
}

/// The learner settings recognition trains `kind` with: the PFA reads the recognition's
/// alphabet, every other learner its own settings.
pub fn recognition_learners(
    kind: LearnerKind,
    alphabet: u8,
    learners: &LearnerSettings,
) -> Result<LearnerSettings> {
    if kind == LearnerKind::Pfa {
        let pfa = PfaPolicyParams {
            alphabet,
            ..learners.get::<PfaPolicyParams>().clone()
        };
        learners.clone().with(pfa)
    } else {
        Ok(learners.clone())
    }
}

/// Trains one model of learner `kind` per strategy, with its `learners` settings (the PFA with the
/// run's `alphabet`) and a seed derived from `master_seed`, the learner, memory and strategy; a
/// model `trained` already holds is taken from it.
pub fn train_recognisers<K: Key + Sync>(
    trained: &Trained,
    kind: LearnerKind,
    memory: MemoryModel,
    alphabet: u8,
    learners: &LearnerSettings,
    master_seed: u64,
    training: &[(K, Vec<Trace>)],
) -> Result<Vec<AnyModel>> {
    let learners = recognition_learners(kind, alphabet, learners)?;
    let m = memory.to_string();
    training
        .par_iter()
        .map(|(k, traces)| -> Result<AnyModel> {
            let name = k.label();
            let s = seed::derive(
                master_seed,
                &["recognition", "train", kind.name(), &m, &name],
            );
            let model = trained.train(
                kind,
                &learners.with_seed(s),
                memory,
                Encoding::default(),
                traces,
                &name,
            )?;
            if model.as_sequence_model().is_none() {
                return Err(Error::Invalid(format!(
                    "recognition: {kind}'s models do not score traces"
                )));
            }
            Ok(model)
        })
        .collect()
}

/// The answer on the first observations up to the posterior `p`: the candidate of highest
/// posterior, that is of highest prefix log-likelihood, the first of equals as [`recognize`] takes.
/// With the default distance (over the observations) this is the answer [`recognize`] gives the
/// trace cut there (see [`super::length::first_observations`]), read off the one pass of online
/// recognition.
fn best_index(p: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in p.iter().enumerate() {
        if v > p[best] {
            best = i;
        }
    }
    best
}

/// Steps at which to read the posteriors, each with the slot it fills, in step order.
struct Readings {
    /// `(step, slot)`, sorted by step.
    at: Vec<(usize, usize)>,
    next: usize,
}

impl Readings {
    fn new(steps: impl Iterator<Item = usize>) -> Readings {
        let mut at: Vec<(usize, usize)> = steps.enumerate().map(|(slot, t)| (t, slot)).collect();
        at.sort_unstable();
        Readings { at, next: 0 }
    }

    /// The steps to read at, ascending.
    fn steps(&self) -> impl Iterator<Item = usize> + '_ {
        self.at.iter().map(|&(step, _)| step)
    }

    /// Calls `fill(slot)` for every slot to be read at step `t` (steps come in increasing order).
    fn read(&mut self, t: usize, mut fill: impl FnMut(usize)) {
        while let Some(&(step, slot)) = self.at.get(self.next) {
            if step != t {
                break;
            }
            fill(slot);
            self.next += 1;
        }
    }
}

/// Points of the online curve: every 10 observations up to 200, then every 100.
fn curve_points(steps: usize) -> Vec<usize> {
    let mut t: Vec<usize> = (1..=20)
        .map(|i| i * 10)
        .chain((3..).map(|i| i * 100).take_while(|&x| x <= steps))
        .collect();
    t.retain(|&x| x <= steps);
    t
}

/// One Group 2 trace, recognised.
struct Scored {
    /// The position of the true strategy and of the recognised one among the strategies.
    truth: usize,
    answer: usize,
    /// Whether others tied with the answer.
    tied: bool,
    settles: Option<usize>,
    /// The true strategy's posterior at each curve point.
    curve: Vec<f64>,
    /// Per cut point of the length curve, whether the cut trace is recognised as its strategy
    /// (empty unless the run has the curve).
    by_length: Vec<bool>,
}

/// What every run of the experiment shares: the settings and the data.
struct Inputs<'a> {
    settings: &'a RecognitionSettings,
    trained: &'a Trained,
    learners: &'a LearnerSettings,
    master_seed: u64,
    training: &'a [(StrategyKind, Vec<Trace>)],
    group1: &'a [TestTrace],
    group2: &'a [TestTrace],
    steps: usize,
    /// The cut points of the length curve.
    lengths: Vec<usize>,
    /// The strategies, in the training set's order: the models, rows and columns.
    strategies: Vec<StrategyKind>,
}

impl Inputs<'_> {
    fn position(&self, k: StrategyKind) -> usize {
        self.strategies
            .iter()
            .position(|&s| s == k)
            .expect("test traces are of the trained strategies")
    }

    /// One run: train the models, score both groups against them.
    fn run_one(
        &self,
        kind: LearnerKind,
        memory: MemoryModel,
        setting: RecognitionSetting,
    ) -> Result<RecognitionRun> {
        let (distance_setting, alphabet) = setting.scoring(self.settings);
        let trained = train_recognisers(
            self.trained,
            kind,
            memory,
            alphabet,
            self.learners,
            self.master_seed,
            self.training,
        )?;
        let models: Vec<&dyn SequenceModel> = trained
            .iter()
            .map(|m| m.as_sequence_model().expect("checked when trained"))
            .collect();
        let dist = self.distance_matrix(memory, &models, distance_setting);
        let points = curve_points(self.steps);
        let lengths: &[usize] = match setting {
            RecognitionSetting::Default => &self.lengths,
            RecognitionSetting::ThesisCompatible => &[],
        };
        let scored: Vec<Scored> = self
            .group2
            .par_iter()
            .map(|t| self.score(&models, t, distance_setting, &points, lengths))
            .collect();
        let (confusion, ties) = self.confusion_matrix(memory, &scored);
        let (online, online_curve) = self.online_tables(memory, &scored, points);
        let (by_length, study) = match setting {
            RecognitionSetting::Default => (
                Some(self.length_matrix(kind, memory, &scored)),
                Some(self.study(&models)),
            ),
            RecognitionSetting::ThesisCompatible => (None, None),
        };
        let mad = |figure: Option<RecognitionThesis>, ours: &StrategyMatrix| {
            figure.map(|t| mean_abs_difference(ours, &t.matrix()))
        };
        let thesis = |figure| RecognitionThesis::recognition(figure, memory);
        Ok(RecognitionRun {
            kind,
            memory,
            setting,
            distance_setting,
            alphabet,
            thesis_distance_mad: mad(thesis(ThesisFigure::Distance), &dist),
            thesis_confusion_mad: mad(thesis(ThesisFigure::Confusion), &confusion),
            confusion_diagonal: confusion.diagonal_mean(),
            distance: dist,
            confusion,
            ties,
            online,
            online_curve,
            by_length,
            study,
        })
    }

    /// The share of each strategy's Group 2 traces recognised as itself at each cut point.
    fn length_matrix(
        &self,
        kind: LearnerKind,
        memory: MemoryModel,
        scored: &[Scored],
    ) -> Matrix<StrategyKind, usize> {
        let mut m = Matrix::zeros(
            format!("by_length_{kind}_{memory}"),
            "strategy",
            self.strategies.clone(),
            self.lengths.clone(),
        );
        for s in scored {
            for (i, &hit) in s.by_length.iter().enumerate() {
                *m.cell_mut(s.truth, i) += f64::from(u8::from(hit));
            }
        }
        for (r, n) in self.group2_counts(scored).into_iter().enumerate() {
            for i in 0..self.lengths.len() {
                *m.cell_mut(r, i) /= n;
            }
        }
        m
    }

    /// Per strategy, what its model learned and the log-likelihood per observation its model and
    /// its twin's give the strategy's Group 1 traces.
    fn study(&self, models: &[&dyn SequenceModel]) -> Vec<ModelStudy> {
        let per_observation = |model: &dyn SequenceModel, k: StrategyKind| {
            let (mut log_prob, mut n) = (0.0, 0usize);
            for t in self.group1.iter().filter(|t| t.strategy == k) {
                let score = model.score(&t.trace);
                log_prob += score.log_prob;
                n += score.observations;
            }
            if n == 0 {
                f64::NAN
            } else {
                log_prob / n as f64
            }
        };
        self.strategies
            .iter()
            .zip(models)
            .map(|(&k, &model)| {
                let structure = model.structure();
                let twin = k.twin().filter(|t| self.strategies.contains(t));
                ModelStudy {
                    strategy: k,
                    states: structure.states,
                    shape: structure.shape,
                    held_out_log_likelihood: per_observation(model, k),
                    twin,
                    twin_model_log_likelihood: twin
                        .map(|t| per_observation(models[self.position(t)], k)),
                    diagram: model.diagram(),
                }
            })
            .collect()
    }

    /// Figure 5: each automaton's mean distance to each strategy's Group 1 traces.
    fn distance_matrix(
        &self,
        memory: MemoryModel,
        models: &[&dyn SequenceModel],
        setting: DistanceSetting,
    ) -> StrategyMatrix {
        let n = self.strategies.len();
        let mut dist = Matrix::zeros(
            format!("distance_{memory}"),
            "automaton",
            self.strategies.clone(),
            self.strategies.clone(),
        );
        let scored: Vec<Vec<f64>> = self
            .group1
            .par_iter()
            .map(|t| {
                models
                    .iter()
                    .map(|m| distance(*m, &t.trace, setting))
                    .collect()
            })
            .collect();
        let mut traces = vec![0usize; n];
        for (t, d) in self.group1.iter().zip(&scored) {
            let c = self.position(t.strategy);
            traces[c] += 1;
            for (r, v) in d.iter().enumerate() {
                *dist.cell_mut(r, c) += v;
            }
        }
        for (c, &count) in traces.iter().enumerate() {
            for r in 0..n {
                *dist.cell_mut(r, c) /= count.max(1) as f64;
            }
        }
        dist
    }

    /// Recognises one Group 2 trace, offline and online.
    fn score(
        &self,
        models: &[&dyn SequenceModel],
        t: &TestTrace,
        setting: DistanceSetting,
        points: &[usize],
        lengths: &[usize],
    ) -> Scored {
        let truth = self.position(t.strategy);
        // One pass over the posteriors, reading what the tables need at the steps they need it:
        // the true strategy's posterior at each curve point, the answer at each cut point, and
        // when the true strategy's posterior settles above the threshold.
        let at = |n: usize| n.min(t.trace.len()).saturating_sub(1);
        let mut curve_at = Readings::new(points.iter().map(|&p| at(p)));
        let mut length_at = Readings::new(lengths.iter().map(|&n| at(n)));
        let mut curve = vec![f64::NAN; points.len()];
        let mut by_length = vec![false; lengths.len()];
        let mut steps: Vec<usize> = curve_at.steps().chain(length_at.steps()).collect();
        steps.sort_unstable();
        steps.dedup();
        let reading = OnlineReading {
            at: steps,
            candidate: truth,
            threshold: self.settings.online_threshold,
        };
        let (r, settles) = recognize_online(models, &t.trace, setting, &reading, |i, p| {
            curve_at.read(i, |j| curve[j] = p[truth]);
            length_at.read(i, |j| by_length[j] = best_index(p) == truth);
        });
        Scored {
            truth,
            answer: r
                .distances
                .iter()
                .position(|(label, _)| *label == r.answer)
                .expect("the answer is a candidate"),
            tied: r.tied.len() > 1,
            settles,
            curve,
            by_length,
        }
    }

    /// Per strategy, the number of its Group 2 traces (at least 1, to divide by).
    fn group2_counts(&self, scored: &[Scored]) -> Vec<f64> {
        let mut n = vec![0usize; self.strategies.len()];
        for s in scored {
            n[s.truth] += 1;
        }
        n.into_iter().map(|n| n.max(1) as f64).collect()
    }

    /// Figure 6, and the number of traces with tied distances.
    fn confusion_matrix(&self, memory: MemoryModel, scored: &[Scored]) -> (StrategyMatrix, usize) {
        let mut confusion = Matrix::zeros(
            format!("confusion_{memory}"),
            "classified_as",
            self.strategies.clone(),
            self.strategies.clone(),
        );
        let mut ties = 0;
        for s in scored {
            ties += usize::from(s.tied);
            *confusion.cell_mut(s.answer, s.truth) += 1.0;
        }
        for (c, n) in self.group2_counts(scored).into_iter().enumerate() {
            for r in 0..self.strategies.len() {
                *confusion.cell_mut(r, c) /= n;
            }
        }
        (confusion, ties)
    }

    /// The online summary and the mean posterior curve of each true strategy.
    fn online_tables(
        &self,
        memory: MemoryModel,
        scored: &[Scored],
        points: Vec<usize>,
    ) -> (
        Matrix<StrategyKind, OnlineStat>,
        Matrix<StrategyKind, usize>,
    ) {
        let n = self.strategies.len();
        let mut curve = Matrix::zeros(
            format!("online_curve_{memory}"),
            "strategy",
            self.strategies.clone(),
            points,
        );
        let mut settle_times: Vec<Vec<usize>> = vec![Vec::new(); n];
        for s in scored {
            if let Some(t) = s.settles {
                settle_times[s.truth].push(t);
            }
            for (i, p) in s.curve.iter().enumerate() {
                *curve.cell_mut(s.truth, i) += p;
            }
        }
        let counts = self.group2_counts(scored);
        for (c, &count) in counts.iter().enumerate() {
            for i in 0..curve.cols().len() {
                *curve.cell_mut(c, i) /= count;
            }
        }
        let online = Matrix::from_fn(
            format!("online_{memory}"),
            "strategy",
            self.strategies.clone(),
            OnlineStat::ALL.to_vec(),
            |k, stat| {
                let c = self.position(k);
                let mut times = settle_times[c].clone();
                times.sort_unstable();
                match stat {
                    OnlineStat::SettledShare => times.len() as f64 / counts[c],
                    _ if times.is_empty() => f64::NAN,
                    OnlineStat::MeanObservations => {
                        times.iter().sum::<usize>() as f64 / times.len() as f64
                    }
                    OnlineStat::MedianObservations => times[times.len() / 2] as f64,
                }
            },
        );
        (online, curve)
    }
}

/// Runs the recognition experiment on prepared data (see [`Protocol::prepare`]): every learner x
/// memory model under the default setting, then the thesis-compatible PFA per memory model, the
/// oracle, and each learner's summary at its best memory. Each learner is trained with its
/// `learners` settings (or taken from `trained`, which keeps the models for the rest of the run);
/// the protocol gives the master seed and the trace length.
pub fn run_recognition(
    trained: &Trained,
    settings: &RecognitionSettings,
    learners: &LearnerSettings,
    protocol: &Protocol,
    training: &[(StrategyKind, Vec<Trace>)],
    group1: &[TestTrace],
    group2: &[TestTrace],
) -> Result<RecognitionResults> {
    settings.validate()?;
    if let Some(t) = group1
        .iter()
        .chain(group2)
        .find(|t| !training.iter().any(|(k, _)| *k == t.strategy))
    {
        return Err(Error::Invalid(format!(
            "recognition: a test trace of strategy {}, which has no training traces",
            t.strategy
        )));
    }
    let mut jobs: Vec<(LearnerKind, MemoryModel, RecognitionSetting)> = Vec::new();
    for &kind in &settings.kinds {
        for &memory in settings.memories_for(kind) {
            jobs.push((kind, memory, RecognitionSetting::Default));
        }
    }
    if settings.thesis_compatible && settings.kinds.contains(&LearnerKind::Pfa) {
        for &memory in settings.memories_for(LearnerKind::Pfa) {
            jobs.push((
                LearnerKind::Pfa,
                memory,
                RecognitionSetting::ThesisCompatible,
            ));
        }
    }
    let strategies: Vec<StrategyKind> = training.iter().map(|(k, _)| *k).collect();
    let inputs = Inputs {
        settings,
        trained,
        learners,
        master_seed: protocol.seed,
        training,
        group1,
        group2,
        steps: protocol.steps,
        lengths: settings.lengths_within(protocol.steps),
        strategies,
    };
    let runs = jobs
        .iter()
        .map(|&(kind, memory, setting)| inputs.run_one(kind, memory, setting))
        .collect::<Result<Vec<_>>>()?;
    let oracle = oracle_recognition(
        &inputs.strategies,
        group1,
        group2,
        &inputs.lengths,
        protocol.seed,
    );
    let summary = summaries(&runs, &settings.kinds);
    let by_length = length_table(&runs, &summary, &oracle);
    Ok(RecognitionResults {
        settings: settings.clone(),
        runs,
        oracle,
        summary,
        by_length,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::recognize;
    use crate::learn::Learner;
    use crate::trace::Observation;
    use crate::world::{Action, Perception};

    fn constant_trace(x: u8, y: Action, n: usize) -> Trace {
        Trace {
            observations: vec![Observation::new(Perception::from_code(x).unwrap(), y); n],
            ..Trace::default()
        }
    }

    /// A model is taken from `Trained` only when training would give it: the same learner,
    /// memory, settings, seed (where it matters) and traces; anything else trains anew.
    #[test]
    fn trained_models_are_reused_only_for_the_same_request() {
        let p = Protocol {
            steps: 200,
            group1: 1,
            group2: 1,
            ..Protocol::default()
        };
        let d = p.prepare().unwrap();
        let learners = LearnerSettings::default();
        let trained = Trained::default();
        let n = d.training.len();
        let recognisers =
            |kind, memory, alphabet, seed, training: &[(StrategyKind, Vec<Trace>)]| {
                train_recognisers(&trained, kind, memory, alphabet, &learners, seed, training)
                    .unwrap()
            };
        let scores = |models: &[AnyModel]| -> Vec<f64> {
            models
                .iter()
                .map(|m| {
                    m.as_sequence_model()
                        .unwrap()
                        .score(&d.group2[0].trace)
                        .log_prob
                })
                .collect()
        };
        let (pfa, m2) = (LearnerKind::Pfa, MemoryModel::MODEL2);
        let first = recognisers(pfa, m2, 5, p.seed, &d.training);
        assert_eq!(trained.len(), n);
        let again = recognisers(pfa, m2, 5, p.seed, &d.training);
        assert_eq!(trained.len(), n, "the same request trains nothing");
        let fresh = train_recognisers(
            &Trained::default(),
            pfa,
            m2,
            5,
            &learners,
            p.seed,
            &d.training,
        )
        .unwrap();
        assert_eq!(scores(&again), scores(&first));
        assert_eq!(scores(&again), scores(&fresh));
        // Another memory, alphabet or training set: new models.
        recognisers(pfa, MemoryModel::MODEL1, 5, p.seed, &d.training);
        assert_eq!(trained.len(), 2 * n);
        let coarse = recognisers(pfa, m2, 4, p.seed, &d.training);
        assert_eq!(trained.len(), 3 * n);
        assert_ne!(scores(&coarse), scores(&first));
        let mut shorter = d.training.clone();
        shorter[0].1[0].observations.pop();
        recognisers(pfa, m2, 5, p.seed, &shorter);
        assert_eq!(
            trained.len(),
            3 * n + 1,
            "only the strategy whose traces changed"
        );
        // The PFA draws no random numbers: another seed gives the same models. The alphabet is
        // the PFA's setting: the transducer's models are the same for any.
        recognisers(pfa, m2, 5, p.seed + 1, &d.training);
        assert_eq!(trained.len(), 3 * n + 1);
        let five = recognisers(LearnerKind::Transducer, m2, 5, p.seed, &d.training);
        assert_eq!(trained.len(), 4 * n + 1);
        let four = recognisers(LearnerKind::Transducer, m2, 4, p.seed, &d.training);
        assert_eq!(scores(&four), scores(&five));
        assert_eq!(trained.len(), 4 * n + 1);
        // The IOHMM's restarts draw from the seed: another seed trains anew; a classifier is
        // never kept.
        let iohmm = LearnerKind::Iohmm;
        recognisers(iohmm, MemoryModel::MODEL1, 5, p.seed, &d.training[..1]);
        recognisers(iohmm, MemoryModel::MODEL1, 5, p.seed, &d.training[..1]);
        assert_eq!(trained.len(), 4 * n + 2);
        recognisers(iohmm, MemoryModel::MODEL1, 5, p.seed + 1, &d.training[..1]);
        assert_eq!(trained.len(), 4 * n + 3);
        let dt = LearnerKind::Dt;
        let traces = &d.training[0].1;
        trained
            .train(dt, &learners, m2, Encoding::default(), traces, "dt")
            .unwrap();
        assert_eq!(trained.len(), 4 * n + 3);
    }

    /// The answer on the first `n` observations, read off the online posteriors, is the answer
    /// `recognize` gives the trace cut to `n` observations (default distance), ties included.
    #[test]
    fn the_prefix_answer_is_the_answer_on_the_cut_trace() {
        use super::super::length::first_observations;
        let p = Protocol {
            steps: 300,
            group1: 1,
            group2: 2,
            ..Protocol::default()
        };
        let d = p.prepare().unwrap();
        let learners = LearnerSettings::default();
        for kind in [LearnerKind::Pfa, LearnerKind::Transducer] {
            for memory in [MemoryModel::MODEL1, MemoryModel::MODEL3] {
                let trained = train_recognisers(
                    &Trained::default(),
                    kind,
                    memory,
                    5,
                    &learners,
                    p.seed,
                    &d.training,
                )
                .unwrap();
                let models: Vec<&dyn SequenceModel> = trained
                    .iter()
                    .map(|m| m.as_sequence_model().unwrap())
                    .collect();
                for t in &d.group2 {
                    let online = crate::eval::online_recognition(&models, &t.trace);
                    for n in [1, 10, 50, 299, 300, 1000] {
                        let cut = first_observations(&t.trace, n);
                        let r = recognize(&models, &cut, DistanceSetting::default());
                        let want = r.distances.iter().position(|(l, _)| *l == r.answer);
                        let p = &online.posterior[n.min(t.trace.len()) - 1];
                        assert_eq!(
                            Some(best_index(p)),
                            want,
                            "{kind} {memory} {} n={n}",
                            t.strategy
                        );
                    }
                }
            }
        }
    }

    /// The one-pass readings agree with the kept posteriors: the settling step, the curve, the
    /// answers at each cut point.
    #[test]
    fn one_pass_readings_agree_with_online_recognition() {
        let p = Protocol {
            steps: 250,
            group1: 1,
            group2: 2,
            ..Protocol::default()
        };
        let d = p.prepare().unwrap();
        let settings = RecognitionSettings {
            online_threshold: 0.9,
            ..RecognitionSettings::default()
        };
        let learners = LearnerSettings::default();
        let inputs = Inputs {
            settings: &settings,
            trained: &Trained::default(),
            learners: &learners,
            master_seed: p.seed,
            training: &d.training,
            group1: &d.group1,
            group2: &d.group2,
            steps: p.steps,
            lengths: vec![200, 10, 250],
            strategies: d.training.iter().map(|(k, _)| *k).collect(),
        };
        let trained = train_recognisers(
            &Trained::default(),
            LearnerKind::Transducer,
            MemoryModel::MODEL2,
            5,
            &learners,
            1,
            &d.training,
        )
        .unwrap();
        let models: Vec<&dyn SequenceModel> = trained
            .iter()
            .map(|m| m.as_sequence_model().unwrap())
            .collect();
        let points = curve_points(p.steps);
        let mut settled = 0;
        for t in &d.group2 {
            let s = inputs.score(
                &models,
                t,
                DistanceSetting::default(),
                &points,
                &inputs.lengths,
            );
            let online = crate::eval::online_recognition(&models, &t.trace);
            assert_eq!(
                s.settles,
                online.settles_after(s.truth, 0.9),
                "{}",
                t.strategy
            );
            settled += usize::from(s.settles.is_some());
            for (v, &n) in s.curve.iter().zip(&points) {
                assert_eq!(*v, online.posterior[n.min(t.trace.len()) - 1][s.truth]);
            }
            for (hit, &n) in s.by_length.iter().zip(&inputs.lengths) {
                let want = best_index(&online.posterior[n - 1]) == s.truth;
                assert_eq!(*hit, want, "{} n={n}", t.strategy);
            }
        }
        // Some traces settle and some do not, so both branches were met.
        assert!(settled > 0 && settled < d.group2.len(), "{settled}");
    }

    /// A learner whose models do not score traces is refused by name; lengths must be positive.
    #[test]
    fn settings_refuse_learners_that_do_not_score_and_empty_lengths() {
        let mut s = RecognitionSettings::default();
        assert!(s.kinds.contains(&LearnerKind::Pfa) && s.kinds.contains(&LearnerKind::Transducer));
        assert!(s.kinds.iter().all(|k| k.scores_traces()));
        s.kinds = vec![LearnerKind::Knn];
        let e = s.validate().unwrap_err().to_string();
        assert!(e.starts_with("recognition.kinds: knn"), "{e}");
        let s = RecognitionSettings {
            lengths: vec![0],
            ..RecognitionSettings::default()
        };
        assert!(
            s.validate()
                .unwrap_err()
                .to_string()
                .starts_with("recognition.lengths")
        );
        let s = RecognitionSettings {
            lengths: vec![10, 2000, 200],
            ..RecognitionSettings::default()
        };
        assert_eq!(s.lengths_within(1500), vec![10, 200]);
    }

    /// A learner's own memory list replaces `memories` for it alone, round-trips through TOML, and
    /// is checked (a learner not recognised with, an empty list).
    #[test]
    fn a_learner_can_run_its_own_memories() {
        use super::super::ReproduceConfig;
        let text = "[recognition]\nkinds = [\"pfa\", \"transducer\"]\n\n\
                    [[recognition.memories_of.transducer]]\nperceptions = 2\nactions = 1\n";
        let c = ReproduceConfig::from_toml(text, "c.toml").unwrap();
        let r = &c.recognition;
        assert_eq!(
            r.memories_for(LearnerKind::Transducer),
            &[MemoryModel::MODEL3]
        );
        assert_eq!(r.memories_for(LearnerKind::Pfa), MemoryModel::THESIS);
        let back = ReproduceConfig::from_toml(&c.to_toml(), "back.toml").unwrap();
        assert_eq!(&back, &c);
        // The default writes no table for it.
        assert!(!ReproduceConfig::default().to_toml().contains("memories_of"));
        let mut bad = r.clone();
        bad.kinds = vec![LearnerKind::Pfa];
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.starts_with("recognition.memories_of.transducer: "), "{e}");
        let mut bad = r.clone();
        bad.memories_of.insert(LearnerKind::Pfa, vec![]);
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.starts_with("recognition.memories_of.pfa: "), "{e}");
    }

    /// The thesis's Walk columns of Figure 5 are constant: 10.0088 (Model 2) and 12.0089 (Model 3)
    /// whatever the automaton. They are what a 1500-observation trace whose states no automaton has
    /// seen scores under base-2 logs, `|Sigma| = 4`, `|Q| = 16^k 4^j` and the transitions as divisor:
    /// `R = (1498 log2(|Q||Sigma|) + log2(m + |Q|)) / 1498` with `m = 9000 - 6` counted states.
    #[test]
    fn thesis_walk_columns() {
        let training: Vec<Trace> = (0..6)
            .map(|_| constant_trace(0, Action::RIGHT, 1500))
            .collect();
        let unseen = constant_trace(15, Action::STAND, 1500);
        for (memory, printed) in [
            (MemoryModel::MODEL2, 10.0088),
            (MemoryModel::MODEL3, 12.0089),
        ] {
            let pfa = PfaParams::new(memory)
                .with_alphabet(4)
                .unwrap()
                .fit(&training, "walk")
                .unwrap();
            let r = distance(&pfa, &unseen, DistanceSetting::THESIS);
            assert!(
                (r - printed).abs() < 5e-5,
                "{memory}: {r} vs the thesis's {printed}"
            );
            // Our default reading gives another number for the same trace.
            assert!((distance(&pfa, &unseen, DistanceSetting::default()) - printed).abs() > 1.0);
        }
    }
}
