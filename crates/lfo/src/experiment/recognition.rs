//! Behaviour recognition (thesis Section 4.4): one automaton per strategy, trained on its 9000
//! training observations; Testing Group 1 gives the distance matrices of Figure 5 and Testing Group 2
//! the confusion matrices of Figure 6, for each memory model and automaton kind.

use super::check;
use super::matrix::{Key, Matrix, StrategyMatrix, mean_abs_difference};
use super::protocol::TestTrace;
use super::thesis::{RecognitionThesis, ThesisFigure};
use crate::agents::{MemoryModel, StrategyKind};
use crate::error::{Error, Result};
use crate::eval::{DistanceSetting, distance, online_recognition, recognize};
use crate::learn::{Learner, PfaParams, SequenceModel, TransducerParams};
use crate::trace::Trace;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The two automata that score traces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutomatonKind {
    /// The thesis's PFA (Section 3.1).
    Pfa,
    /// The probabilistic transducer the thesis names as future work.
    Transducer,
}

impl AutomatonKind {
    pub fn name(self) -> &'static str {
        match self {
            AutomatonKind::Pfa => "pfa",
            AutomatonKind::Transducer => "transducer",
        }
    }
}

/// How recognition scores: which automata, memories and logarithm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecognitionSettings {
    pub memories: Vec<MemoryModel>,
    pub kinds: Vec<AutomatonKind>,
    /// How a score becomes the distance `R` (natural logs over the trace length by default).
    pub distance: DistanceSetting,
    /// `|Sigma|` in the PFA's smoothing (5 by default).
    pub alphabet: u8,
    /// Also run the thesis-compatible PFA (base-2 logs over the transitions, 4 actions) and compare.
    pub thesis_compatible: bool,
    /// The posterior a strategy must keep, to the end of the trace, to count as recognised online.
    pub online_threshold: f64,
}

impl Default for RecognitionSettings {
    fn default() -> Self {
        RecognitionSettings {
            memories: MemoryModel::THESIS.to_vec(),
            kinds: vec![AutomatonKind::Pfa, AutomatonKind::Transducer],
            distance: DistanceSetting::default(),
            alphabet: 5,
            thesis_compatible: true,
            online_threshold: 0.95,
        }
    }
}

impl RecognitionSettings {
    /// Checks every setting, naming its key (`recognition.online_threshold`) in the error.
    pub fn validate(&self) -> Result<()> {
        check::distinct_non_empty("recognition.memories", &self.memories)?;
        check::distinct_non_empty("recognition.kinds", &self.kinds)?;
        check::keyed(
            "recognition.alphabet",
            PfaParams::new(MemoryModel::MODEL1).with_alphabet(self.alphabet),
        )?;
        check::open_unit("recognition.online_threshold", self.online_threshold)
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

/// One automaton kind x memory model x setting.
#[derive(Debug, Clone, Serialize)]
pub struct RecognitionRun {
    pub kind: AutomatonKind,
    pub memory: MemoryModel,
    pub setting: RecognitionSetting,
    pub distance_setting: DistanceSetting,
    pub alphabet: u8,
    /// Figure 5: mean distance over Testing Group 1 (rows: automaton, columns: true strategy).
    pub distance: StrategyMatrix,
    /// Figure 6: share of each true strategy's Group 2 traces (columns) recognised as each strategy
    /// (rows).
    pub confusion: StrategyMatrix,
    /// The mean of the confusion diagonal: the share recognised correctly, averaged over strategies.
    pub confusion_diagonal: f64,
    /// Group 2 traces whose least distance was shared by two or more automata.
    pub ties: usize,
    /// Online recognition over Group 2, per true strategy.
    pub online: Matrix<StrategyKind, OnlineStat>,
    /// Mean posterior of the true strategy after `t` observations, averaged over Group 2 (rows:
    /// strategy; columns: `t`).
    pub online_curve: Matrix<StrategyKind, usize>,
    /// Mean absolute difference from the thesis's printed Figure 5 / Figure 6 (thesis models only).
    pub thesis_distance_mad: Option<f64>,
    pub thesis_confusion_mad: Option<f64>,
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

/// Every run of the recognition experiment.
#[derive(Debug, Clone, Serialize)]
pub struct RecognitionResults {
    pub settings: RecognitionSettings,
    pub runs: Vec<RecognitionRun>,
}

/// Trains one automaton of `kind` per strategy.
pub fn train_automata(
    kind: AutomatonKind,
    memory: MemoryModel,
    alphabet: u8,
    training: &[(StrategyKind, Vec<Trace>)],
) -> Result<Vec<Box<dyn SequenceModel>>> {
    training
        .par_iter()
        .map(|(k, traces)| -> Result<Box<dyn SequenceModel>> {
            Ok(match kind {
                AutomatonKind::Pfa => Box::new(
                    PfaParams::new(memory)
                        .with_alphabet(alphabet)?
                        .fit(traces, k.name())?,
                ),
                AutomatonKind::Transducer => {
                    Box::new(TransducerParams::new(memory).fit(traces, k.name())?)
                }
            })
        })
        .collect()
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
}

/// What every run of the experiment shares: the settings and the data.
struct Inputs<'a> {
    settings: &'a RecognitionSettings,
    training: &'a [(StrategyKind, Vec<Trace>)],
    group1: &'a [TestTrace],
    group2: &'a [TestTrace],
    steps: usize,
    /// The strategies, in the training set's order: the automata, rows and columns.
    strategies: Vec<StrategyKind>,
}

impl Inputs<'_> {
    fn position(&self, k: StrategyKind) -> usize {
        self.strategies
            .iter()
            .position(|&s| s == k)
            .expect("test traces are of the trained strategies")
    }

    /// One run: train the automata, score both groups against them.
    fn run_one(
        &self,
        kind: AutomatonKind,
        memory: MemoryModel,
        setting: RecognitionSetting,
    ) -> Result<RecognitionRun> {
        let (distance_setting, alphabet) = setting.scoring(self.settings);
        let automata = train_automata(kind, memory, alphabet, self.training)?;
        let models: Vec<&dyn SequenceModel> = automata.iter().map(|b| b.as_ref()).collect();
        let dist = self.distance_matrix(memory, &models, distance_setting);
        let points = curve_points(self.steps);
        let scored: Vec<Scored> = self
            .group2
            .par_iter()
            .map(|t| self.score(&models, t, distance_setting, &points))
            .collect();
        let (confusion, ties) = self.confusion_matrix(memory, &scored);
        let (online, online_curve) = self.online_tables(memory, &scored, points);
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
        })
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
    ) -> Scored {
        let truth = self.position(t.strategy);
        let online = online_recognition(models, &t.trace);
        let r = recognize(models, &t.trace, setting);
        Scored {
            truth,
            answer: r
                .distances
                .iter()
                .position(|(label, _)| *label == r.answer)
                .expect("the answer is a candidate"),
            tied: r.tied.len() > 1,
            settles: online.settles_after(truth, self.settings.online_threshold),
            curve: points
                .iter()
                .map(|&p| online.posterior[p.min(t.trace.len()) - 1][truth])
                .collect(),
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

/// Runs the recognition experiment on prepared data (see [`super::Protocol`]): every automaton
/// kind x memory model under the default setting, then the thesis-compatible PFA per memory model.
pub fn run_recognition(
    settings: &RecognitionSettings,
    training: &[(StrategyKind, Vec<Trace>)],
    group1: &[TestTrace],
    group2: &[TestTrace],
    steps: usize,
) -> Result<RecognitionResults> {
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
    let mut jobs: Vec<(AutomatonKind, MemoryModel, RecognitionSetting)> = Vec::new();
    for &kind in &settings.kinds {
        for &memory in &settings.memories {
            jobs.push((kind, memory, RecognitionSetting::Default));
        }
    }
    if settings.thesis_compatible && settings.kinds.contains(&AutomatonKind::Pfa) {
        for &memory in &settings.memories {
            jobs.push((
                AutomatonKind::Pfa,
                memory,
                RecognitionSetting::ThesisCompatible,
            ));
        }
    }
    let inputs = Inputs {
        settings,
        training,
        group1,
        group2,
        steps,
        strategies: training.iter().map(|(k, _)| *k).collect(),
    };
    let runs = jobs
        .iter()
        .map(|&(kind, memory, setting)| inputs.run_one(kind, memory, setting))
        .collect::<Result<Vec<_>>>()?;
    Ok(RecognitionResults {
        settings: settings.clone(),
        runs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::Observation;
    use crate::world::{Action, Perception};

    fn constant_trace(x: u8, y: Action, n: usize) -> Trace {
        Trace {
            observations: vec![Observation::new(Perception::from_code(x).unwrap(), y); n],
            ..Trace::default()
        }
    }

    /// The thesis's Walk columns of Figure 5 are constant: 10.0088 (Model 2) and 12.0089 (Model 3)
    /// whatever the automaton. They are what a 1500-observation trace whose states no automaton has
    /// seen scores under base-2 logs, `|Sigma| = 4`, `|Q| = 16^k 4^j` and the transitions as divisor:
    /// `R = (1498 log2(|Q||Sigma|) + log2(m + |Q|)) / 1498` with `m = 9000 - 6` counted states.
    #[test]
    fn thesis_walk_columns() {
        let training: Vec<Trace> = (0..6)
            .map(|_| constant_trace(0, Action::Right, 1500))
            .collect();
        let unseen = constant_trace(15, Action::Stand, 1500);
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
