//! The qualitative claims of the thesis's Sections 4.4 and 4.5, each checked against our results:
//! one function per claim, each naming every key tied at the top rather than the first of them.

use super::cloning::{CloningReport, CloningRun};
use super::matrix::{LearnerColumn, LearnerMatrix, StrategyRow};
use super::recognition::{RecognitionResults, RecognitionRun, RecognitionSetting};
use crate::agents::{MemoryModel, StrategyKind};
use crate::learn::{Encoding, LearnerKind};
use serde::Serialize;

/// Two values this close are a tie: the same number reached by different sums.
const TIE: f64 = 1e-9;

/// How far our numbers bear a claim out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Verdict {
    #[serde(rename = "reproduced")]
    Reproduced,
    #[serde(rename = "partly")]
    Partly,
    #[serde(rename = "not reproduced")]
    NotReproduced,
}

impl Verdict {
    /// Reproduced when every check holds, partly when some do; no checks at all is no evidence.
    fn of(checks: &[bool]) -> Verdict {
        if !checks.is_empty() && checks.iter().all(|&b| b) {
            Verdict::Reproduced
        } else if checks.iter().any(|&b| b) {
            Verdict::Partly
        } else {
            Verdict::NotReproduced
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Verdict::Reproduced => "reproduced",
            Verdict::Partly => "partly",
            Verdict::NotReproduced => "not reproduced",
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One qualitative claim of the thesis, checked against our numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// Where the thesis says it.
    pub section: &'static str,
    /// The claim, in the thesis's words or close to them.
    pub claim: &'static str,
    pub verdict: Verdict,
    /// Our numbers behind the verdict.
    pub evidence: String,
}

impl Finding {
    fn new(section: &'static str, claim: &'static str, checks: &[bool], evidence: String) -> Self {
        Finding {
            section,
            claim,
            verdict: Verdict::of(checks),
            evidence,
        }
    }
}

/// The qualitative claims of Sections 4.4 and 4.5, checked against the results.
pub fn findings(rec: &RecognitionResults, clo: &CloningReport) -> Vec<Finding> {
    let pfa_runs: Vec<&RecognitionRun> = rec
        .runs
        .iter()
        .filter(|r| r.kind == LearnerKind::Pfa && r.setting == RecognitionSetting::Default)
        .collect();
    // The thesis's Figure 7 and 8 are one-hot.
    let onehot: Vec<&CloningRun> = clo
        .runs
        .iter()
        .filter(|r| r.encoding == Encoding::OneHot)
        .collect();
    let mut out = vec![
        random_strategies_recognised(&pfa_runs),
        deterministic_taken_for_twins(&pfa_runs),
        model_per_behaviour_type(&onehot),
        decision_trees_best(&onehot),
    ];
    let mc1 = onehot
        .iter()
        .find(|r| r.memory == MemoryModel::MODEL1)
        .and_then(|r| Some((r.mc_distance.as_ref()?, r.thesis_mc_distance?)));
    if let Some((mc, thesis)) = mc1 {
        // The thesis's learners only: the transducer is ours, the oracle a bound.
        let printed = thesis.matrix();
        let learners: Vec<LearnerColumn> = mc
            .cols()
            .iter()
            .copied()
            .filter(|&c| c != LearnerColumn::Oracle && printed.col_index(c).is_some())
            .collect();
        out.push(pfa_best_clone(mc, &learners));
        out.push(random_harder_to_clone(mc));
    }
    out
}

/// A share as a whole percentage (`0.213` is `21%`), as the findings, goals and report say them.
pub fn pct(x: f64) -> String {
    format!("{:.0}%", 100.0 * x)
}

/// Names joined as prose: `a`, `a and b`, `a, b and c`.
pub(super) fn and_list(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

/// The keys at the best value (every one within [`TIE`] of it) and that value.
fn best<K: Copy>(values: &[(K, f64)], higher_is_better: bool) -> Option<(Vec<K>, f64)> {
    let finite = values.iter().filter(|(_, v)| !v.is_nan());
    let top = if higher_is_better {
        finite.map(|v| v.1).fold(f64::NEG_INFINITY, f64::max)
    } else {
        finite.map(|v| v.1).fold(f64::INFINITY, f64::min)
    };
    let tied: Vec<K> = values
        .iter()
        .filter(|(_, v)| (v - top).abs() <= TIE)
        .map(|(k, _)| *k)
        .collect();
    (!tied.is_empty()).then_some((tied, top))
}

/// `a` and `b` with the fewest decimals (3 to 6) that tell them apart, unless they tie.
pub(super) fn two_numbers(a: f64, b: f64) -> (String, String) {
    let mut digits = 3;
    while digits < 6 && (a - b).abs() > TIE && format!("{a:.digits$}") == format!("{b:.digits$}") {
        digits += 1;
    }
    (format!("{a:.digits$}"), format!("{b:.digits$}"))
}

/// How `who` compares with the best of `values`: "dt best (0.817)", "dt and rprop tie for best
/// (0.817)", or "nb best (0.578), dt 0.574". `None` when `who` has no value.
fn standing<K: Copy + PartialEq>(
    values: &[(K, f64)],
    who: K,
    name: impl Fn(K) -> String,
    higher_is_better: bool,
) -> Option<(bool, String)> {
    let own = values.iter().find(|(k, _)| *k == who)?.1;
    let (tied, top) = best(values, higher_is_better)?;
    let names: Vec<String> = tied.iter().map(|&k| name(k)).collect();
    let lead = if names.len() == 1 {
        format!("{} best", names[0])
    } else {
        format!("{} tie for best", and_list(&names))
    };
    Some(if tied.contains(&who) {
        (true, format!("{lead} ({top:.3})"))
    } else {
        let (t, o) = two_numbers(top, own);
        (false, format!("{lead} ({t}), {} {o}", name(who)))
    })
}

/// A cell that has a value (not NaN).
fn known(v: Option<f64>) -> Option<f64> {
    v.filter(|x| !x.is_nan())
}

fn learner_cell(m: &LearnerMatrix, row: StrategyRow, learner: LearnerKind) -> Option<f64> {
    known(m.get(row, LearnerColumn::Learner(learner)))
}

fn column_name(c: LearnerColumn) -> String {
    match c {
        LearnerColumn::Learner(l) => l.name().to_owned(),
        LearnerColumn::Oracle => "oracle".to_owned(),
    }
}

/// 4.4: the random strategies are recognised (80% of their traces or more).
fn random_strategies_recognised(runs: &[&RecognitionRun]) -> Finding {
    let mut checks = Vec::new();
    let mut per_run = Vec::new();
    for r in runs {
        let mut cells = Vec::new();
        for &k in r.confusion.cols().iter().filter(|k| k.is_stochastic()) {
            let Some(v) = known(r.confusion.get(k, k)) else {
                continue;
            };
            checks.push(v >= 0.8);
            cells.push(format!("{k} {}", pct(v)));
        }
        per_run.push(format!("{}: {}", r.memory, cells.join(", ")));
    }
    Finding::new(
        "4.4",
        "The PFA recognition system correctly recognises the three random strategies (Rnd Walk, Rnd \
         Crash, Rnd ZigZag).",
        &checks,
        format!(
            "share of each random strategy's Group 2 traces recognised as itself (80% or more \
             counts): {}",
            per_run.join("; ")
        ),
    )
}

/// 4.4: the planned deterministic strategies are most often taken for their random twins.
fn deterministic_taken_for_twins(runs: &[&RecognitionRun]) -> Finding {
    let mut checks = Vec::new();
    let mut per_run = Vec::new();
    for r in runs {
        let mut cells = Vec::new();
        let planned = r
            .confusion
            .cols()
            .iter()
            .filter(|k| !k.is_stochastic() && k.thesis_type() == 3);
        for (&k, twin) in planned.filter_map(|k| Some((k, k.twin()?))) {
            let (Some(own), Some(as_twin)) = (
                known(r.confusion.get(k, k)),
                known(r.confusion.get(twin, k)),
            ) else {
                continue;
            };
            checks.push(as_twin > own);
            cells.push(format!(
                "{k} as itself {}, as {twin} {}",
                pct(own),
                pct(as_twin)
            ));
        }
        per_run.push(format!("{}: {}", r.memory, cells.join("; ")));
    }
    Finding::new(
        "4.4",
        "The system fails on the deterministic strategies: each is most often classified as its \
         random version (Crash as Rnd Crash, ZigZag as Rnd ZigZag).",
        &checks,
        format!("share of Group 2 traces: {}", per_run.join(" | ")),
    )
}

/// 4.5.1: Model 3 explains type-3 behaviour best, Model 1 type-2 behaviour (decision trees).
fn model_per_behaviour_type(onehot: &[&CloningRun]) -> Finding {
    let runs: Vec<(MemoryModel, &LearnerMatrix)> = MemoryModel::THESIS
        .iter()
        .filter_map(|&m| {
            let r = onehot.iter().find(|r| r.memory == m)?;
            Some((m, r.accuracy.as_ref()?))
        })
        .collect();
    let strategies: Vec<StrategyKind> = runs
        .first()
        .map(|(_, t)| {
            t.rows()
                .iter()
                .filter_map(|r| match r {
                    StrategyRow::Strategy(k) => Some(*k),
                    StrategyRow::Mean => None,
                })
                .collect()
        })
        .unwrap_or_default();
    let mut checks = Vec::new();
    let mut per_type = Vec::new();
    for (kind, want) in [(2, MemoryModel::MODEL1), (3, MemoryModel::MODEL3)] {
        let mut cells = Vec::new();
        for &k in strategies.iter().filter(|k| k.thesis_type() == kind) {
            let values: Vec<(MemoryModel, f64)> = runs
                .iter()
                .filter_map(|&(m, t)| {
                    Some((
                        m,
                        learner_cell(t, StrategyRow::Strategy(k), LearnerKind::Dt)?,
                    ))
                })
                .collect();
            let Some((tied, _)) = best(&values, true) else {
                continue;
            };
            checks.push(tied.contains(&want));
            let all: Vec<String> = values.iter().map(|(m, v)| format!("{m} {v:.3}")).collect();
            let names: Vec<String> = tied.iter().map(|m| m.to_string()).collect();
            cells.push(format!(
                "{k} ({}): best {}",
                all.join(", "),
                and_list(&names)
            ));
        }
        if !cells.is_empty() {
            per_type.push(format!(
                "type {kind}, {want} expected: {}",
                cells.join("; ")
            ));
        }
    }
    Finding::new(
        "4.5.1",
        "Type 3 behaviour is captured best by Model 3; type 2 behaviour is better explained by \
         Model 1.",
        &checks,
        format!(
            "decision tree accuracy (one-hot) under each model: {}",
            per_type.join(" | ")
        ),
    )
}

/// 4.5.1: decision trees have the best average accuracy among the classifiers.
fn decision_trees_best(onehot: &[&CloningRun]) -> Finding {
    let mut checks = Vec::new();
    let mut cells = Vec::new();
    for r in onehot {
        let Some(t) = &r.accuracy else { continue };
        let values: Vec<(LearnerKind, f64)> = t
            .cols()
            .iter()
            .filter_map(|&c| match c {
                LearnerColumn::Learner(l) if l.uses_encoding() => {
                    Some((l, learner_cell(t, StrategyRow::Mean, l)?))
                }
                _ => None,
            })
            .collect();
        if let Some((ok, text)) = standing(&values, LearnerKind::Dt, |l| l.name().to_owned(), true)
        {
            checks.push(ok);
            cells.push(format!("{}: {text}", r.memory));
        }
    }
    Finding::new(
        "4.5.1",
        "If we were to choose a classifier, we would opt for decision trees: the best average \
         accuracy among the deterministic models.",
        &checks,
        format!(
            "average accuracy over the strategies (one-hot): {}",
            cells.join("; ")
        ),
    )
}

/// 4.5.2: the PFA's clone is the closest (lowest Monte Carlo distance) for every strategy.
fn pfa_best_clone(mc: &LearnerMatrix, learners: &[LearnerColumn]) -> Finding {
    let pfa = LearnerColumn::Learner(LearnerKind::Pfa);
    let mut checks = Vec::new();
    let mut cells = Vec::new();
    for &row in mc.rows() {
        let StrategyRow::Strategy(k) = row else {
            continue;
        };
        let values: Vec<(LearnerColumn, f64)> = learners
            .iter()
            .filter_map(|&l| Some((l, known(mc.get(row, l))?)))
            .collect();
        if let Some((ok, text)) = standing(&values, pfa, column_name, false) {
            checks.push(ok);
            cells.push(format!("{k}: {text}"));
        }
    }
    Finding::new(
        "4.5.2",
        "PFAs are the best in cloning the agent's behaviour (lowest Monte Carlo distance) for all six \
         strategies.",
        &checks,
        format!(
            "Model 1 Monte Carlo distance of the thesis's learners: {}",
            cells.join("; ")
        ),
    )
}

/// 4.5.2: a random strategy's PFA clone is further from it than its deterministic twin's.
fn random_harder_to_clone(mc: &LearnerMatrix) -> Finding {
    let mut checks = Vec::new();
    let mut cells = Vec::new();
    for &row in mc.rows() {
        let StrategyRow::Strategy(k) = row else {
            continue;
        };
        let Some(twin) = k.twin().filter(|_| !k.is_stochastic()) else {
            continue;
        };
        let pfa = |k| learner_cell(mc, StrategyRow::Strategy(k), LearnerKind::Pfa);
        if let (Some(d), Some(r)) = (pfa(k), pfa(twin)) {
            checks.push(r > d);
            let (d, r) = two_numbers(d, r);
            cells.push(format!("{k} {d} vs {twin} {r}"));
        }
    }
    Finding::new(
        "4.5.2",
        "Random behaviours are harder to reproduce than their deterministic counterparts.",
        &checks,
        format!(
            "PFA clone's Model 1 Monte Carlo distance: {}",
            cells.join("; ")
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::DistanceSetting;
    use crate::experiment::matrix::{Matrix, StrategyMatrix};
    use crate::experiment::thesis::{CloningThesis, ThesisFigure};
    use crate::experiment::{CloningSettings, CloningStudy, OnlineStat, RecognitionSettings};
    use Verdict::*;

    /// A PFA run whose confusion matrix gives each `(true, recognised, share)`; the rest 0.
    fn recognition(
        memory: MemoryModel,
        shares: &[(StrategyKind, StrategyKind, f64)],
    ) -> RecognitionRun {
        let all = StrategyKind::thesis().to_vec();
        let confusion: StrategyMatrix = Matrix::from_fn(
            "confusion",
            "classified_as",
            all.clone(),
            all.clone(),
            |r, c| {
                shares
                    .iter()
                    .find(|(t, a, _)| *t == c && *a == r)
                    .map_or(0.0, |s| s.2)
            },
        );
        RecognitionRun {
            kind: LearnerKind::Pfa,
            memory,
            setting: RecognitionSetting::Default,
            distance_setting: DistanceSetting::default(),
            alphabet: 5,
            distance: Matrix::zeros("distance", "automaton", all.clone(), all.clone()),
            confusion_diagonal: confusion.diagonal_mean(),
            confusion,
            ties: 0,
            online: Matrix::zeros("online", "strategy", all.clone(), OnlineStat::ALL.to_vec()),
            online_curve: Matrix::zeros("curve", "strategy", all, vec![10]),
            thesis_distance_mad: None,
            thesis_confusion_mad: None,
            by_length: None,
            study: None,
        }
    }

    fn results(runs: Vec<RecognitionRun>) -> RecognitionResults {
        let all = StrategyKind::thesis().to_vec();
        let oracle = |name: &str| crate::experiment::OracleConfusion {
            confusion: Matrix::zeros(name, "classified_as", all.clone(), all.clone()),
            confusion_diagonal: 0.0,
            ties: 0,
        };
        RecognitionResults {
            settings: RecognitionSettings::default(),
            runs,
            oracle: crate::experiment::OracleRecognition {
                group1: oracle("g1"),
                group2: oracle("g2"),
                by_length: Matrix::zeros("l", "strategy", all.clone(), vec![10]),
            },
            summary: Vec::new(),
            by_length: Matrix::zeros("l", "learner", vec![], vec![10]),
        }
    }

    /// A strategy x learner table from `(strategy or None for avg, learner, value)`; NaN elsewhere.
    fn table(cells: &[(Option<StrategyKind>, LearnerKind, f64)]) -> LearnerMatrix {
        let mut rows: Vec<StrategyRow> = StrategyKind::thesis()
            .iter()
            .copied()
            .map(StrategyRow::Strategy)
            .collect();
        rows.push(StrategyRow::Mean);
        let mut cols: Vec<LearnerColumn> = LearnerKind::ALL.map(LearnerColumn::Learner).to_vec();
        cols.push(LearnerColumn::Oracle);
        Matrix::from_fn("t", "strategy", rows, cols, |r, c| {
            cells
                .iter()
                .find(|(k, l, _)| {
                    k.map_or(StrategyRow::Mean, StrategyRow::Strategy) == r
                        && LearnerColumn::Learner(*l) == c
                })
                .map_or(f64::NAN, |x| x.2)
        })
    }

    fn cloning_run(
        memory: MemoryModel,
        accuracy: Option<LearnerMatrix>,
        mc: Option<LearnerMatrix>,
    ) -> CloningRun {
        CloningRun {
            memory,
            encoding: Encoding::OneHot,
            expected_accuracy: accuracy.clone(),
            accuracy,
            thesis_mc_distance: mc
                .as_ref()
                .and_then(|_| CloningThesis::cloning(ThesisFigure::McDistance, memory)),
            mc_distance: mc,
            thesis_accuracy: None,
            accuracy_mad: None,
            mc_distance_mad: None,
        }
    }

    fn cloning(runs: Vec<CloningRun>) -> CloningReport {
        CloningReport {
            settings: CloningSettings::default(),
            runs,
            study: CloningStudy {
                pfa_reading: Matrix::zeros("r", "reading", vec![], vec![]),
                encoding: Matrix::zeros("e", "encoding", vec![], vec![]),
                best_reading: None,
                best_encoding: None,
            },
        }
    }

    fn verdicts(rec: &RecognitionResults, clo: &CloningReport) -> Vec<(&'static str, Verdict)> {
        findings(rec, clo)
            .into_iter()
            .map(|f| (f.section, f.verdict))
            .collect()
    }

    #[test]
    fn random_strategies_recognised_reproduced_partly_not() {
        let shares = |crash: f64| {
            vec![
                (StrategyKind::RND_WALK, StrategyKind::RND_WALK, 0.99),
                (StrategyKind::RND_CRASH, StrategyKind::RND_CRASH, crash),
                (StrategyKind::RND_ZIGZAG, StrategyKind::RND_ZIGZAG, 0.9),
            ]
        };
        let f = |runs: Vec<RecognitionRun>| findings(&results(runs), &cloning(vec![]))[0].clone();
        let yes = f(vec![recognition(MemoryModel::MODEL1, &shares(0.8))]);
        assert_eq!(yes.verdict, Reproduced);
        assert_eq!(
            yes.evidence,
            "share of each random strategy's Group 2 traces recognised as itself (80% or more \
             counts): model1: rnd_walk 99%, rnd_crash 80%, rnd_zigzag 90%"
        );
        let partly = f(vec![
            recognition(MemoryModel::MODEL1, &shares(0.8)),
            recognition(MemoryModel::MODEL2, &shares(0.73)),
        ]);
        assert_eq!(partly.verdict, Partly);
        assert!(
            partly
                .evidence
                .contains("; model2: rnd_walk 99%, rnd_crash 73%"),
            "{}",
            partly.evidence
        );
        let none = f(vec![recognition(MemoryModel::MODEL1, &[])]);
        assert_eq!(none.verdict, NotReproduced);
        // No runs is no evidence.
        assert_eq!(f(vec![]).verdict, NotReproduced);
    }

    #[test]
    fn deterministic_taken_for_twins_reproduced_partly_not() {
        let run = |crash_as_twin: f64, zigzag_as_twin: f64| {
            recognition(
                MemoryModel::MODEL1,
                &[
                    (StrategyKind::CRASH, StrategyKind::CRASH, 0.3),
                    (StrategyKind::CRASH, StrategyKind::RND_CRASH, crash_as_twin),
                    (StrategyKind::ZIGZAG, StrategyKind::ZIGZAG, 0.2),
                    (
                        StrategyKind::ZIGZAG,
                        StrategyKind::RND_ZIGZAG,
                        zigzag_as_twin,
                    ),
                ],
            )
        };
        let f = |r| findings(&results(vec![r]), &cloning(vec![]))[1].clone();
        let yes = f(run(0.5, 0.6));
        assert_eq!(yes.verdict, Reproduced);
        assert_eq!(
            yes.evidence,
            "share of Group 2 traces: model1: crash as itself 30%, as rnd_crash 50%; zigzag as \
             itself 20%, as rnd_zigzag 60%"
        );
        assert_eq!(f(run(0.25, 0.6)).verdict, Partly);
        // A tie with the twin is not "most often as the twin".
        assert_eq!(f(run(0.3, 0.1)).verdict, NotReproduced);
    }

    /// Decision-tree accuracy of every strategy under Models 1-3.
    fn by_model(values: [[f64; 3]; 6]) -> CloningReport {
        let runs = MemoryModel::THESIS
            .iter()
            .enumerate()
            .map(|(i, &m)| {
                let cells: Vec<_> = StrategyKind::thesis()
                    .iter()
                    .zip(&values)
                    .map(|(&k, v)| (Some(k), LearnerKind::Dt, v[i]))
                    .collect();
                cloning_run(m, Some(table(&cells)), None)
            })
            .collect();
        cloning(runs)
    }

    #[test]
    fn model_per_behaviour_type_reproduced_partly_not() {
        let f = |c: &CloningReport| findings(&results(vec![]), c)[2].clone();
        // Rows: walk, rnd_walk (type 2), crash, rnd_crash, zigzag, rnd_zigzag (type 3).
        let type2_m1 = [0.9, 0.8, 0.7];
        let type3_m3 = [0.5, 0.6, 0.9];
        let yes = f(&by_model([
            [1.0, 1.0, 1.0],
            type2_m1,
            type3_m3,
            type3_m3,
            type3_m3,
            type3_m3,
        ]));
        assert_eq!(yes.verdict, Reproduced);
        assert!(
            yes.evidence.contains(
                "type 2, model1 expected: walk (model1 1.000, model2 1.000, model3 1.000): best \
                 model1, model2 and model3; rnd_walk (model1 0.900, model2 0.800, model3 0.700): \
                 best model1 | type 3, model3 expected: crash (model1 0.500, model2 0.600, model3 \
                 0.900): best model3;"
            ),
            "{}",
            yes.evidence
        );
        let partly = f(&by_model([
            [1.0, 1.0, 1.0],
            [0.3, 0.3, 0.306],
            type3_m3,
            type3_m3,
            type3_m3,
            type3_m3,
        ]));
        assert_eq!(partly.verdict, Partly);
        assert!(
            partly
                .evidence
                .contains("rnd_walk (model1 0.300, model2 0.300, model3 0.306): best model3"),
            "{}",
            partly.evidence
        );
        let reversed = [0.9, 0.6, 0.5];
        let none = f(&by_model([
            [0.1, 0.9, 0.1],
            [0.1, 0.9, 0.1],
            reversed,
            reversed,
            reversed,
            reversed,
        ]));
        assert_eq!(none.verdict, NotReproduced);
    }

    fn averages(dt: f64, nb: f64, rprop: f64) -> LearnerMatrix {
        table(&[
            (None, LearnerKind::Pfa, 0.99),
            (None, LearnerKind::Dt, dt),
            (None, LearnerKind::Nb, nb),
            (None, LearnerKind::Rprop, rprop),
        ])
    }

    #[test]
    fn decision_trees_best_reproduced_partly_not() {
        let f = |tables: Vec<LearnerMatrix>| {
            let runs = MemoryModel::THESIS
                .iter()
                .zip(tables)
                .map(|(&m, t)| cloning_run(m, Some(t), None))
                .collect();
            findings(&results(vec![]), &cloning(runs))[3].clone()
        };
        // The PFA is no classifier: its 0.99 does not count.
        let yes = f(vec![averages(0.817, 0.5, 0.817), averages(0.6, 0.5, 0.4)]);
        assert_eq!(yes.verdict, Reproduced);
        assert_eq!(
            yes.evidence,
            "average accuracy over the strategies (one-hot): model1: dt and rprop tie for best \
             (0.817); model2: dt best (0.600)"
        );
        let partly = f(vec![averages(0.6, 0.5, 0.4), averages(0.8168, 0.5, 0.8171)]);
        assert_eq!(partly.verdict, Partly);
        // Equal to three decimals, told apart with four.
        assert!(
            partly
                .evidence
                .ends_with("model2: rprop best (0.8171), dt 0.8168"),
            "{}",
            partly.evidence
        );
        let none = f(vec![averages(0.574, 0.578, 0.4)]);
        assert_eq!(none.verdict, NotReproduced);
        assert!(none.evidence.ends_with("model1: nb best (0.578), dt 0.574"));
    }

    /// A Model 1 Monte Carlo table: per strategy, `(pfa, dt, transducer)`.
    fn mc(values: &[(StrategyKind, f64, f64, f64)]) -> CloningReport {
        let mut cells = Vec::new();
        for &(k, pfa, dt, transducer) in values {
            cells.push((Some(k), LearnerKind::Pfa, pfa));
            cells.push((Some(k), LearnerKind::Dt, dt));
            cells.push((Some(k), LearnerKind::Knn, dt));
            cells.push((Some(k), LearnerKind::Transducer, transducer));
        }
        cloning(vec![cloning_run(
            MemoryModel::MODEL1,
            None,
            Some(table(&cells)),
        )])
    }

    #[test]
    fn pfa_best_clone_reproduced_partly_not() {
        let f = |c: &CloningReport| {
            let all = findings(&results(vec![]), c);
            assert_eq!(all.len(), 6);
            all[4].clone()
        };
        // The transducer is ours, not the thesis's: its 0.1 does not count.
        let yes = f(&mc(&[
            (StrategyKind::WALK, 0.752, 0.752, 0.1),
            (StrategyKind::RND_WALK, 2.9, 7.0, 0.1),
        ]));
        assert_eq!(yes.verdict, Reproduced);
        assert_eq!(
            yes.evidence,
            "Model 1 Monte Carlo distance of the thesis's learners: walk: pfa, dt and knn tie for \
             best (0.752); rnd_walk: pfa best (2.900)"
        );
        let partly = f(&mc(&[
            (StrategyKind::WALK, 2.27, 0.756, 0.1),
            (StrategyKind::RND_WALK, 2.9, 7.0, 0.1),
        ]));
        assert_eq!(partly.verdict, Partly);
        assert!(
            partly
                .evidence
                .contains("walk: dt and knn tie for best (0.756), pfa 2.270;"),
            "{}",
            partly.evidence
        );
        assert_eq!(
            f(&mc(&[(StrategyKind::WALK, 2.27, 0.756, 0.1)])).verdict,
            NotReproduced
        );
    }

    #[test]
    fn random_harder_to_clone_reproduced_partly_not() {
        let f = |c: &CloningReport| findings(&results(vec![]), c)[5].clone();
        let pairs = |crash: f64| {
            mc(&[
                (StrategyKind::WALK, 2.27, 1.0, 1.0),
                (StrategyKind::RND_WALK, 2.937, 1.0, 1.0),
                (StrategyKind::CRASH, crash, 1.0, 1.0),
                (StrategyKind::RND_CRASH, 3.184, 1.0, 1.0),
            ])
        };
        let yes = f(&pairs(1.441));
        assert_eq!(yes.verdict, Reproduced);
        assert_eq!(
            yes.evidence,
            "PFA clone's Model 1 Monte Carlo distance: walk 2.270 vs rnd_walk 2.937; crash 1.441 \
             vs rnd_crash 3.184"
        );
        assert_eq!(f(&pairs(3.186)).verdict, Partly);
        let none = f(&mc(&[
            (StrategyKind::WALK, 3.0, 1.0, 1.0),
            (StrategyKind::RND_WALK, 2.0, 1.0, 1.0),
        ]));
        assert_eq!(none.verdict, NotReproduced);
    }

    #[test]
    fn without_model1_monte_carlo_the_cloning_claims_are_left_out() {
        assert_eq!(verdicts(&results(vec![]), &cloning(vec![])).len(), 4);
        assert_eq!(
            serde_json::to_string(&NotReproduced).unwrap(),
            "\"not reproduced\""
        );
    }
}
