//! Behaviour recognition (thesis Section 4.4): one automaton per strategy, trained on its 9000
//! training observations; Testing Group 1 gives the distance matrices of Figure 5 and Testing Group 2
//! the confusion matrices of Figure 6, for each memory model and automaton kind.

use super::protocol::TestTrace;
use super::{Table, thesis_table};
use crate::agents::{MemoryModel, StrategyKind};
use crate::error::{Error, Result};
use crate::eval::{DistanceSetting, distance, online_recognition, recognize};
use crate::learn::{Learner, PfaParams, SequenceModel, TransducerParams};
use crate::trace::Trace;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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

/// One automaton kind x memory model x setting.
#[derive(Debug, Clone, Serialize)]
pub struct RecognitionRun {
    pub kind: AutomatonKind,
    pub memory: MemoryModel,
    /// `default` or `thesis-compatible`.
    pub setting: String,
    pub distance_setting: DistanceSetting,
    pub alphabet: u8,
    /// Figure 5: mean distance over Testing Group 1 (rows: automaton, columns: true strategy).
    pub distance: Table,
    /// Figure 6: share of each true strategy's Group 2 traces recognised as each strategy.
    pub confusion: Table,
    /// The mean of the confusion diagonal: the share recognised correctly, averaged over strategies.
    pub confusion_diagonal: f64,
    /// Group 2 traces whose least distance was shared by two or more automata.
    pub ties: usize,
    /// Online recognition over Group 2 (rows: strategy; columns: the share of traces whose true
    /// strategy ends above the threshold, and the mean and median number of observations after which
    /// its posterior stays above it, over those traces).
    pub online: Table,
    /// Mean posterior of the true strategy after `t` observations, averaged over Group 2 (rows:
    /// strategy; columns: `t`).
    pub online_curve: Table,
    /// Mean absolute difference from the thesis's printed Figure 5 / Figure 6 (thesis models only).
    pub thesis_distance_mad: Option<f64>,
    pub thesis_confusion_mad: Option<f64>,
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

/// Mean absolute difference between two tables over the cells they share by label.
pub fn mean_abs_difference(ours: &Table, theirs: &Table) -> f64 {
    let mut total = 0.0;
    let mut n = 0usize;
    for r in &ours.rows {
        for c in &ours.cols {
            if let (Some(a), Some(b)) = (ours.get(r, c), theirs.get(r, c)) {
                total += (a - b).abs();
                n += 1;
            }
        }
    }
    if n == 0 { f64::NAN } else { total / n as f64 }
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

/// One run: score both groups against the automata.
#[allow(clippy::too_many_arguments)]
fn run_one(
    kind: AutomatonKind,
    memory: MemoryModel,
    setting: &str,
    setting_d: DistanceSetting,
    alphabet: u8,
    threshold: f64,
    training: &[(StrategyKind, Vec<Trace>)],
    group1: &[TestTrace],
    group2: &[TestTrace],
    steps: usize,
) -> Result<RecognitionRun> {
    let automata = train_automata(kind, memory, alphabet, training)?;
    let models: Vec<&dyn SequenceModel> = automata.iter().map(|b| b.as_ref()).collect();
    // One row and column per trained strategy, in the training set's order: any number of them.
    let names: Vec<&str> = training.iter().map(|(k, _)| k.name()).collect();
    let column = |s: StrategyKind| {
        training
            .iter()
            .position(|&(k, _)| k == s)
            .expect("run_recognition checks every test strategy is trained")
    };

    let mut dist = Table::zeros(&format!("distance_{}", memory), "automaton", &names, &names);
    let mut n1 = vec![0usize; names.len()];
    let scored1: Vec<Vec<f64>> = group1
        .par_iter()
        .map(|t| {
            models
                .iter()
                .map(|m| distance(*m, &t.trace, setting_d))
                .collect()
        })
        .collect();
    for (t, d) in group1.iter().zip(&scored1) {
        let c = column(t.strategy);
        n1[c] += 1;
        for (r, v) in d.iter().enumerate() {
            dist.cells[r][c] += v;
        }
    }
    for (c, &n) in n1.iter().enumerate() {
        for r in 0..names.len() {
            dist.cells[r][c] /= n.max(1) as f64;
        }
    }

    let points = curve_points(steps);
    let point_names: Vec<String> = points.iter().map(|p| p.to_string()).collect();
    let point_refs: Vec<&str> = point_names.iter().map(String::as_str).collect();
    struct Scored {
        /// The index of the recognised automaton, and whether others tied with it.
        answer: usize,
        tied: bool,
        settles: Option<usize>,
        curve: Vec<f64>,
    }
    let scored2: Vec<Scored> = group2
        .par_iter()
        .map(|t| {
            let truth = column(t.strategy);
            let online = online_recognition(&models, &t.trace);
            let r = recognize(&models, &t.trace, setting_d);
            Scored {
                answer: r
                    .distances
                    .iter()
                    .position(|(label, _)| *label == r.answer)
                    .expect("the answer is a candidate"),
                tied: r.tied.len() > 1,
                settles: online.settles_after(truth, threshold),
                curve: points
                    .iter()
                    .map(|&p| online.posterior[p.min(t.trace.len()) - 1][truth])
                    .collect(),
            }
        })
        .collect();
    let mut confusion = Table::zeros(
        &format!("confusion_{}", memory),
        "classified_as",
        &names,
        &names,
    );
    let mut online = Table::zeros(
        &format!("online_{}", memory),
        "strategy",
        &names,
        &["settled_share", "mean_observations", "median_observations"],
    );
    let mut curve = Table::zeros(
        &format!("online_curve_{}", memory),
        "strategy",
        &names,
        &point_refs,
    );
    let mut ties = 0;
    let mut n2 = vec![0usize; names.len()];
    let mut settle_times: Vec<Vec<usize>> = vec![Vec::new(); names.len()];
    for (t, s) in group2.iter().zip(&scored2) {
        let c = column(t.strategy);
        n2[c] += 1;
        ties += usize::from(s.tied);
        confusion.cells[s.answer][c] += 1.0;
        if let Some(n) = s.settles {
            settle_times[c].push(n);
        }
        for (i, p) in s.curve.iter().enumerate() {
            curve.cells[c][i] += p;
        }
    }
    for c in 0..names.len() {
        let n = n2[c].max(1) as f64;
        for r in 0..names.len() {
            confusion.cells[r][c] /= n;
        }
        for v in &mut curve.cells[c] {
            *v /= n;
        }
        let times = &mut settle_times[c];
        times.sort_unstable();
        online.cells[c][0] = times.len() as f64 / n;
        online.cells[c][1] = if times.is_empty() {
            f64::NAN
        } else {
            times.iter().sum::<usize>() as f64 / times.len() as f64
        };
        online.cells[c][2] = if times.is_empty() {
            f64::NAN
        } else {
            times[times.len() / 2] as f64
        };
    }
    let thesis = memory.thesis_number();
    let mad = |prefix: &str, ours: &Table| {
        thesis
            .and_then(|n| thesis_table(&format!("{prefix}_model{n}")))
            .map(|t| mean_abs_difference(ours, &t))
    };
    Ok(RecognitionRun {
        kind,
        memory,
        setting: setting.to_owned(),
        distance_setting: setting_d,
        alphabet,
        thesis_distance_mad: mad("fig5_distance", &dist),
        thesis_confusion_mad: mad("fig6_confusion", &confusion),
        confusion_diagonal: confusion.diagonal_mean(),
        distance: dist,
        confusion,
        ties,
        online,
        online_curve: curve,
    })
}

/// Runs the recognition experiment on prepared data (see [`super::Protocol`]).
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
    let mut jobs: Vec<(AutomatonKind, MemoryModel, &str, DistanceSetting, u8)> = Vec::new();
    for &kind in &settings.kinds {
        for &memory in &settings.memories {
            jobs.push((
                kind,
                memory,
                "default",
                settings.distance,
                settings.alphabet,
            ));
        }
    }
    if settings.thesis_compatible && settings.kinds.contains(&AutomatonKind::Pfa) {
        for &memory in &settings.memories {
            jobs.push((
                AutomatonKind::Pfa,
                memory,
                "thesis-compatible",
                DistanceSetting::THESIS,
                4,
            ));
        }
    }
    let runs = jobs
        .iter()
        .map(|&(kind, memory, setting, base, alphabet)| {
            run_one(
                kind,
                memory,
                setting,
                base,
                alphabet,
                settings.online_threshold,
                training,
                group1,
                group2,
                steps,
            )
        })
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

    #[test]
    fn mean_abs_difference_by_label() {
        let a = Table::from_csv("a", "r,x,y\np,1,2\nq,3,4\n").unwrap();
        let b = Table::from_csv("b", "r,y,x,z\nq,4,5,9\n").unwrap();
        // shared cells: (q,x) 3 vs 5, (q,y) 4 vs 4
        assert_eq!(mean_abs_difference(&a, &b), 1.0);
    }
}
