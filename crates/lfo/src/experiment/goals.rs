//! The goals of issue 10 (hidden state), each checked against the results: one function per goal,
//! true or false with the numbers behind it; none is written to pass.
//!
//! "The best learner" is always a learner of the registry, never the oracle: in recognition, the
//! learner of highest Group 2 mean diagonal at its best memory model ([`LearnerSummary`]); in
//! cloning, the learner column (not `oracle`) of highest mean expected accuracy, or lowest mean
//! Monte Carlo distance, over every table of the run.

use super::cloning::CloningReport;
use super::findings::{and_list, pct, two_numbers};
use super::length::{LearnerSummary, SHORT_TRACE, best_run};
use super::matrix::{LearnerColumn, LearnerMatrix, StrategyRow};
use super::oracle::OracleConfusion;
use super::recognition::{RecognitionResults, RecognitionRun};
use crate::agents::MemoryModel;
use crate::learn::{Encoding, LearnerKind};
use serde::Serialize;

/// The best learner's Group 2 mean diagonal must reach this.
pub const RECOGNITION_MEAN: f64 = 0.97;
/// ... and no strategy's share may fall below this.
pub const RECOGNITION_WORST: f64 = 0.90;
/// The mean diagonal on the first [`SHORT_TRACE`] observations must reach this.
pub const SHORT_TRACE_MEAN: f64 = 0.90;
/// The best clone's expected accuracy may fall at most this far below the oracle's, per strategy.
pub const ACCURACY_GAP: f64 = 0.02;
/// The best clone's mean Monte Carlo distance may exceed the oracle's by at most this share.
pub const MC_EXCESS: f64 = 0.10;

/// The best learner's mean diagonal on every registered strategy must reach this (beyond the thesis).
pub const EXTENDED_RECOGNITION_MEAN: f64 = 0.95;
/// Segmentation of segments of 200 steps or more: frame accuracy and boundary F1 of the best learner.
pub const SEGMENT_FRAMES: f64 = 0.95;
pub const SEGMENT_BOUNDARY_F1: f64 = 0.90;

/// One goal, met or not, with the numbers behind the answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalCheck {
    pub goal: &'static str,
    pub met: bool,
    pub evidence: String,
}

/// Every goal, checked.
pub fn goals(rec: &RecognitionResults, clo: &CloningReport) -> Vec<GoalCheck> {
    vec![
        recognition_mean(&rec.summary, &rec.oracle.group2),
        recognition_worst(&rec.summary, &rec.oracle.group2),
        short_traces(&rec.summary, rec.oracle_first_200()),
        hidden_state_fixes_deterministic(&rec.runs, &rec.settings.kinds),
        cloning_accuracy(clo),
        cloning_mc_distance(clo),
    ]
}

/// The goals of the section beyond the thesis (the Roomba's behaviours and segmentation).
pub fn beyond_goals(b: &super::beyond::BeyondResults) -> Vec<GoalCheck> {
    let rec = &b.recognition;
    let text = "Beyond the thesis: the best learner's Testing Group 2 mean diagonal on every \
                registered strategy is at least 0.95.";
    let recognition = match best_summary(&rec.summary) {
        Some((best, tied)) => goal(
            text,
            best.confusion_diagonal >= EXTENDED_RECOGNITION_MEAN,
            format!(
                "best {} {:.3} ({} strategies); worst {} {}; every learner: {}; the oracle {:.3}",
                and_list(&tied),
                best.confusion_diagonal,
                b.settings.strategies.len(),
                best.worst_strategy,
                pct(best.worst_diagonal),
                all_learners(&rec.summary),
                rec.oracle.group2.confusion_diagonal
            ),
        ),
        None => goal(text, false, "no learner was run".into()),
    };
    let text = "Segmentation: with segments of 200 steps or more, the best learner's frame accuracy \
                is at least 0.95 and its boundary F1 at least 0.9.";
    let best = b.best_segmenter();
    let oracle = b.oracle_segmenter();
    let segmentation = match best {
        Some(r) => goal(
            text,
            r.long.frame_accuracy >= SEGMENT_FRAMES && r.long.boundary_f1 >= SEGMENT_BOUNDARY_F1,
            format!(
                "best {}: frame accuracy {:.3}, boundary F1 {:.3} (standard errors over the traces \
                 {:.3}, {:.3}; segments of 100 steps or more: {:.3}, {:.3}); the oracle {}{}",
                r.learner,
                r.long.frame_accuracy,
                r.long.boundary_f1,
                r.long.frame_accuracy_se,
                r.long.boundary_f1_se,
                r.mixed.frame_accuracy,
                r.mixed.boundary_f1,
                oracle.map_or("not run".into(), |o| format!(
                    "{:.3}, {:.3}",
                    o.long.frame_accuracy, o.long.boundary_f1
                )),
                b.settings
                    .shortest_segments()
                    .map(|(mixed, long, _)| format!(
                        "; segments of at least {mixed} and {long} steps asked of the two \
                         conditions"
                    ))
                    .unwrap_or_default()
            ),
        ),
        None => goal(text, false, "no learner was run".into()),
    };
    vec![recognition, segmentation]
}

impl RecognitionResults {
    /// The oracle's mean Group 2 diagonal on the first [`SHORT_TRACE`] observations.
    pub fn oracle_first_200(&self) -> Option<f64> {
        super::length::first_200(&self.oracle.by_length)
    }
}

fn goal(goal: &'static str, met: bool, evidence: String) -> GoalCheck {
    GoalCheck {
        goal,
        met,
        evidence,
    }
}

/// The summary of highest mean diagonal (the first among equals), and the names of those equal to it.
fn best_summary(summary: &[LearnerSummary]) -> Option<(&LearnerSummary, Vec<String>)> {
    let best = summary
        .iter()
        .fold(None, |b: Option<&LearnerSummary>, s| match b {
            Some(b) if b.confusion_diagonal >= s.confusion_diagonal => Some(b),
            _ => Some(s),
        })?;
    let tied = summary
        .iter()
        .filter(|s| s.confusion_diagonal == best.confusion_diagonal)
        .map(|s| s.learner.name().to_owned())
        .collect();
    Some((best, tied))
}

/// Every learner's mean diagonal at its best memory, as text.
fn all_learners(summary: &[LearnerSummary]) -> String {
    summary
        .iter()
        .map(|s| format!("{} {:.3} ({})", s.learner, s.confusion_diagonal, s.memory))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The oracle's worst strategy and its share, as text.
fn oracle_worst(oracle: &OracleConfusion) -> String {
    let m = &oracle.confusion;
    m.cols()
        .iter()
        .map(|&k| (k, m.get(k, k).unwrap_or(f64::NAN)))
        .fold(
            None,
            |w: Option<(crate::agents::StrategyKind, f64)>, x| match w {
                Some(w) if w.1 <= x.1 => Some(w),
                _ => Some(x),
            },
        )
        .map_or("-".into(), |(k, v)| format!("{k} {}", pct(v)))
}

/// Goal: the best learner's Group 2 mean diagonal is at least 0.97.
fn recognition_mean(summary: &[LearnerSummary], oracle: &OracleConfusion) -> GoalCheck {
    let text = "Recognition: the best learner's Testing Group 2 mean diagonal is at least 0.97.";
    let Some((best, tied)) = best_summary(summary) else {
        return goal(text, false, "no learner was run".into());
    };
    goal(
        text,
        best.confusion_diagonal >= RECOGNITION_MEAN,
        format!(
            "best {} {:.3} at {}; every learner at its best memory: {}; the oracle {:.3}",
            and_list(&tied),
            best.confusion_diagonal,
            best.memory,
            all_learners(summary),
            oracle.confusion_diagonal
        ),
    )
}

/// Goal: no strategy's share recognised falls below 0.90 under the best learner.
fn recognition_worst(summary: &[LearnerSummary], oracle: &OracleConfusion) -> GoalCheck {
    let text = "Recognition: under the best learner no strategy is recognised in less than 90% of \
                its Group 2 traces.";
    let Some((best, _)) = best_summary(summary) else {
        return goal(text, false, "no learner was run".into());
    };
    goal(
        text,
        best.worst_diagonal >= RECOGNITION_WORST,
        format!(
            "{} at {}: worst {} {}; the oracle's worst {}",
            best.learner,
            best.memory,
            best.worst_strategy,
            pct(best.worst_diagonal),
            oracle_worst(oracle)
        ),
    )
}

/// Goal: on the first 200 observations of each trace, the best learner's mean diagonal is at least
/// 0.90 (the best learner there, which need not be the best at full length).
fn short_traces(summary: &[LearnerSummary], oracle: Option<f64>) -> GoalCheck {
    let text = "Recognition on the first 200 observations of each Group 2 trace: the best learner's \
                mean diagonal is at least 0.90.";
    let known: Vec<(&LearnerSummary, f64)> = summary
        .iter()
        .filter_map(|s| Some((s, s.first_200_diagonal?)))
        .collect();
    let Some(&(best, value)) = known
        .iter()
        .fold(None, |b: Option<&(&LearnerSummary, f64)>, x| match b {
            Some(b) if b.1 >= x.1 => Some(b),
            _ => Some(x),
        })
    else {
        return goal(
            text,
            false,
            format!("{SHORT_TRACE} is not a cut point of the length curve, or no learner was run"),
        );
    };
    let all: Vec<String> = known
        .iter()
        .map(|(s, v)| format!("{} {v:.3}", s.learner))
        .collect();
    let oracle = oracle.map_or(String::new(), |o| format!("; the oracle {o:.3}"));
    goal(
        text,
        value >= SHORT_TRACE_MEAN,
        format!(
            "best {} {value:.3} (at {}); {}{oracle}",
            best.learner,
            best.memory,
            all.join(", ")
        ),
    )
}

/// The thesis's conclusion re-checked: it "fails when recognizing the deterministic strategies" and
/// proposes hidden states or context learning. Met when the best learner beyond the thesis's
/// automata (pfa, transducer) recognises every deterministic strategy in at least 90% of its
/// traces, and none worse than either automaton does at its best memory.
fn hidden_state_fixes_deterministic(runs: &[RecognitionRun], kinds: &[LearnerKind]) -> GoalCheck {
    let text = "The thesis's open problem: a learner with hidden state or learned context recognises \
                the deterministic strategies (at least 90% each, and none worse than under the PFA \
                or the transducer), where the fixed-window automata fail.";
    let baselines = [LearnerKind::Pfa, LearnerKind::Transducer];
    let best_new = kinds
        .iter()
        .filter(|k| !baselines.contains(k))
        .filter_map(|&k| best_run(runs, k))
        .fold(None, |b: Option<&RecognitionRun>, r| match b {
            Some(b) if b.confusion_diagonal >= r.confusion_diagonal => Some(b),
            _ => Some(r),
        });
    let Some(new) = best_new else {
        return goal(
            text,
            false,
            "no learner beyond the PFA and the transducer was run".into(),
        );
    };
    let old: Vec<&RecognitionRun> = baselines
        .iter()
        .filter_map(|&k| best_run(runs, k))
        .collect();
    let deterministic: Vec<_> = new
        .confusion
        .cols()
        .iter()
        .copied()
        .filter(|k| !k.is_stochastic())
        .collect();
    let mut met = !deterministic.is_empty();
    let mut cells = Vec::new();
    for k in deterministic {
        let share = |r: &RecognitionRun| r.confusion.get(k, k).unwrap_or(f64::NAN);
        let ours = share(new);
        let theirs: Vec<String> = old
            .iter()
            .map(|r| format!("{} {}", r.kind, pct(share(r))))
            .collect();
        met &= ours >= RECOGNITION_WORST && old.iter().all(|r| ours >= share(r));
        cells.push(format!(
            "{k}: {} {}, {}",
            new.kind,
            pct(ours),
            theirs.join(", ")
        ));
    }
    goal(
        text,
        met,
        format!(
            "share of each deterministic strategy's Group 2 traces recognised, each learner at its \
             best memory ({} at {}): {}",
            new.kind,
            new.memory,
            cells.join("; ")
        ),
    )
}

/// The learner column of best mean over every table `pick` gives (highest or lowest), with its
/// table: never the oracle.
fn best_column<'a>(
    clo: &'a CloningReport,
    pick: impl Fn(&'a super::cloning::CloningRun) -> Option<&'a LearnerMatrix>,
    higher_is_better: bool,
) -> Option<(LearnerKind, MemoryModel, Encoding, &'a LearnerMatrix, f64)> {
    let mut best: Option<(LearnerKind, MemoryModel, Encoding, &LearnerMatrix, f64)> = None;
    for run in &clo.runs {
        let Some(t) = pick(run) else { continue };
        for &c in t.cols() {
            let LearnerColumn::Learner(l) = c else {
                continue;
            };
            let Some(v) = t.get(StrategyRow::Mean, c).filter(|v| !v.is_nan()) else {
                continue;
            };
            let better = best.is_none_or(|b| if higher_is_better { v > b.4 } else { v < b.4 });
            if better {
                best = Some((l, run.memory, run.encoding, t, v));
            }
        }
    }
    best
}

/// Goal: the best clone's expected accuracy is within 0.02 of the oracle's for every strategy.
fn cloning_accuracy(clo: &CloningReport) -> GoalCheck {
    let text = "Cloning: the best learner's predictive accuracy is within 0.02 of the oracle's for \
                every strategy (expected accuracy: the exact mean probability of the true action, \
                the quantity the oracle's column is).";
    let Some((l, memory, encoding, t, mean)) =
        best_column(clo, |r| r.expected_accuracy.as_ref(), true)
    else {
        return goal(text, false, "no accuracy table was made".into());
    };
    let mut met = true;
    let mut cells = Vec::new();
    for &row in t.rows() {
        let StrategyRow::Strategy(k) = row else {
            continue;
        };
        let ours = t.get(row, LearnerColumn::Learner(l)).unwrap_or(f64::NAN);
        let oracle = t.get(row, LearnerColumn::Oracle).unwrap_or(f64::NAN);
        met &= oracle - ours <= ACCURACY_GAP;
        let (o, s) = two_numbers(oracle, ours);
        cells.push(format!("{k} {s} vs {o}"));
    }
    let oracle_mean = t
        .get(StrategyRow::Mean, LearnerColumn::Oracle)
        .unwrap_or(f64::NAN);
    goal(
        text,
        met,
        format!(
            "best {l} ({memory}, {encoding}), mean {mean:.3} against the oracle's {oracle_mean:.3}; \
             per strategy, {l} vs oracle: {}",
            cells.join(", ")
        ),
    )
}

/// Goal: the best clone's mean Monte Carlo distance is at most 10% above the oracle's.
fn cloning_mc_distance(clo: &CloningReport) -> GoalCheck {
    let text = "Cloning: the best learner's Monte Carlo distance is within 10% of the oracle's on \
                average.";
    let Some((l, memory, encoding, t, mean)) = best_column(clo, |r| r.mc_distance.as_ref(), false)
    else {
        return goal(text, false, "no Monte Carlo table was made".into());
    };
    let oracle = t
        .get(StrategyRow::Mean, LearnerColumn::Oracle)
        .unwrap_or(f64::NAN);
    goal(
        text,
        mean <= oracle * (1.0 + MC_EXCESS),
        format!(
            "best {l} ({memory}, {encoding}) {mean:.3} against the oracle's {oracle:.3} ({:+.0}%)",
            100.0 * (mean / oracle - 1.0)
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::StrategyKind;
    use crate::eval::DistanceSetting;
    use crate::experiment::cloning::{CloningRun, CloningSettings, CloningStudy};
    use crate::experiment::matrix::{Matrix, StrategyMatrix};
    use crate::experiment::recognition::{OnlineStat, RecognitionSetting};

    fn summary(
        learner: LearnerKind,
        diagonal: f64,
        worst: f64,
        short: Option<f64>,
    ) -> LearnerSummary {
        LearnerSummary {
            learner,
            memory: MemoryModel::MODEL3,
            confusion_diagonal: diagonal,
            worst_strategy: StrategyKind::ZIGZAG,
            worst_diagonal: worst,
            first_200_diagonal: short,
            ties: 0,
        }
    }

    /// An oracle whose diagonal is 1 but for ZigZag's `zigzag`.
    fn oracle(zigzag: f64) -> OracleConfusion {
        let all = StrategyKind::thesis().to_vec();
        let confusion: StrategyMatrix =
            Matrix::from_fn("o", "classified_as", all.clone(), all, |r, c| {
                match (r == c, c == StrategyKind::ZIGZAG) {
                    (true, true) => zigzag,
                    (true, false) => 1.0,
                    (false, _) => 0.0,
                }
            });
        OracleConfusion {
            confusion_diagonal: confusion.diagonal_mean(),
            confusion,
            ties: 0,
        }
    }

    #[test]
    fn recognition_mean_and_worst_by_hand() {
        let o = oracle(0.97);
        let recognition_mean = |s: &[LearnerSummary]| super::recognition_mean(s, &o);
        let recognition_worst = |s: &[LearnerSummary]| super::recognition_worst(s, &o);
        let s = [
            summary(LearnerKind::Pfa, 0.72, 0.14, Some(0.5)),
            summary(LearnerKind::Transducer, 0.975, 0.91, Some(0.85)),
        ];
        let mean = recognition_mean(&s);
        assert!(mean.met);
        assert!(
            mean.evidence
                .starts_with("best transducer 0.975 at model3;"),
            "{}",
            mean.evidence
        );
        assert!(recognition_worst(&s).met);
        assert_eq!(
            recognition_worst(&s).evidence,
            "transducer at model3: worst zigzag 91%; the oracle's worst zigzag 97%"
        );
        assert!(
            mean.evidence.ends_with("; the oracle 0.995"),
            "{}",
            mean.evidence
        );
        let s = [summary(LearnerKind::Pfa, 0.969, 0.95, None)];
        assert!(!recognition_mean(&s).met);
        let s = [summary(LearnerKind::Pfa, 0.99, 0.899, None)];
        assert!(recognition_mean(&s).met && !recognition_worst(&s).met);
        assert!(!recognition_mean(&[]).met);
        // Equal best: both named.
        let s = [
            summary(LearnerKind::Pfa, 0.98, 0.95, None),
            summary(LearnerKind::Transducer, 0.98, 0.95, None),
        ];
        assert!(
            recognition_mean(&s)
                .evidence
                .starts_with("best pfa and transducer 0.980")
        );
    }

    #[test]
    fn short_traces_by_hand() {
        let s = [
            summary(LearnerKind::Pfa, 0.99, 0.95, Some(0.91)),
            summary(LearnerKind::Transducer, 0.5, 0.1, Some(0.6)),
        ];
        let g = short_traces(&s, Some(0.97));
        assert!(g.met);
        assert_eq!(
            g.evidence,
            "best pfa 0.910 (at model3); pfa 0.910, transducer 0.600; the oracle 0.970"
        );
        let s = [summary(LearnerKind::Pfa, 0.99, 0.95, Some(0.89))];
        assert!(!short_traces(&s, None).met);
        // No 200 cut point: not met, and said so.
        let g = short_traces(&[summary(LearnerKind::Pfa, 0.99, 0.95, None)], None);
        assert!(!g.met && g.evidence.contains("not a cut point"));
    }

    /// A default-setting run whose confusion diagonal is `diag` per strategy (the rest off the
    /// diagonal).
    fn run(kind: LearnerKind, diag: &[(StrategyKind, f64)]) -> RecognitionRun {
        let all = StrategyKind::thesis().to_vec();
        let confusion: StrategyMatrix =
            Matrix::from_fn("c", "classified_as", all.clone(), all.clone(), |r, c| {
                if r == c {
                    diag.iter().find(|d| d.0 == c).map_or(1.0, |d| d.1)
                } else {
                    0.0
                }
            });
        RecognitionRun {
            kind,
            memory: MemoryModel::MODEL3,
            setting: RecognitionSetting::Default,
            distance_setting: DistanceSetting::default(),
            alphabet: 5,
            distance: Matrix::zeros("d", "automaton", all.clone(), all.clone()),
            confusion_diagonal: confusion.diagonal_mean(),
            confusion,
            ties: 0,
            online: Matrix::zeros("o", "strategy", all.clone(), OnlineStat::ALL.to_vec()),
            online_curve: Matrix::zeros("c", "strategy", all.clone(), vec![10]),
            thesis_distance_mad: None,
            thesis_confusion_mad: None,
            by_length: Some(Matrix::zeros("l", "strategy", all, vec![10])),
            study: None,
        }
    }

    #[test]
    fn hidden_state_fixes_deterministic_by_hand() {
        use StrategyKind as S;
        let pfa = run(LearnerKind::Pfa, &[(S::CRASH, 0.41), (S::ZIGZAG, 0.14)]);
        let tr = run(
            LearnerKind::Transducer,
            &[(S::CRASH, 0.76), (S::ZIGZAG, 0.30)],
        );
        // A learner of ours, whichever the registry has beyond the two automata (a test-only
        // stand-in: the check reads only the kinds list and the runs).
        let other = LearnerKind::Dt;
        let kinds = [LearnerKind::Pfa, LearnerKind::Transducer, other];
        let fixed = run(other, &[(S::CRASH, 0.95), (S::ZIGZAG, 0.92)]);
        let g = hidden_state_fixes_deterministic(&[pfa.clone(), tr.clone(), fixed], &kinds);
        assert!(g.met, "{}", g.evidence);
        assert!(
            g.evidence
                .contains("crash: dt 95%, pfa 41%, transducer 76%; zigzag: dt 92%"),
            "{}",
            g.evidence
        );
        // Above 90% everywhere but worse than both automata on Walk: not fixed.
        let worse = run(
            other,
            &[(S::WALK, 0.95), (S::CRASH, 0.95), (S::ZIGZAG, 0.92)],
        );
        assert!(!hidden_state_fixes_deterministic(&[pfa.clone(), tr.clone(), worse], &kinds).met);
        // Better than the automata but below 90% on ZigZag: not fixed.
        let half = run(other, &[(S::CRASH, 0.95), (S::ZIGZAG, 0.6)]);
        assert!(!hidden_state_fixes_deterministic(&[pfa.clone(), tr.clone(), half], &kinds).met);
        // No learner beyond the automata: no evidence, not met.
        let g = hidden_state_fixes_deterministic(&[pfa, tr], &kinds[..2]);
        assert!(!g.met && g.evidence.contains("no learner beyond"));
    }

    /// A cloning report of one table per kind, columns pfa and dt and the oracle, from
    /// `(strategy, pfa, dt, oracle)`.
    fn cloning(rows: &[(StrategyKind, f64, f64, f64)], mc: bool) -> CloningReport {
        let mut keys: Vec<StrategyRow> = rows.iter().map(|r| StrategyRow::Strategy(r.0)).collect();
        keys.push(StrategyRow::Mean);
        let cols = vec![
            LearnerColumn::Learner(LearnerKind::Pfa),
            LearnerColumn::Learner(LearnerKind::Dt),
            LearnerColumn::Oracle,
        ];
        let n = rows.len() as f64;
        let t: LearnerMatrix = Matrix::from_fn("t", "strategy", keys, cols, |r, c| {
            let pick = |x: &(StrategyKind, f64, f64, f64)| match c {
                LearnerColumn::Learner(LearnerKind::Pfa) => x.1,
                LearnerColumn::Learner(_) => x.2,
                LearnerColumn::Oracle => x.3,
            };
            match r {
                StrategyRow::Strategy(k) => pick(rows.iter().find(|x| x.0 == k).unwrap()),
                StrategyRow::Mean => rows.iter().map(pick).sum::<f64>() / n,
            }
        });
        let (acc, mcd) = if mc { (None, Some(t)) } else { (Some(t), None) };
        CloningReport {
            settings: CloningSettings::default(),
            runs: vec![CloningRun {
                memory: MemoryModel::MODEL3,
                encoding: Encoding::OneHot,
                accuracy: acc.clone(),
                expected_accuracy: acc,
                mc_distance: mcd,
                thesis_accuracy: None,
                thesis_mc_distance: None,
                accuracy_mad: None,
                mc_distance_mad: None,
            }],
            study: CloningStudy {
                pfa_reading: Matrix::zeros("r", "reading", vec![], vec![]),
                encoding: Matrix::zeros("e", "encoding", vec![], vec![]),
                best_reading: None,
                best_encoding: None,
            },
        }
    }

    #[test]
    fn cloning_accuracy_by_hand_and_never_the_oracle() {
        use StrategyKind as S;
        // dt is best (0.9 mean); the oracle's 1.0 is higher but is no learner.
        let c = cloning(
            &[(S::CRASH, 0.7, 0.99, 1.0), (S::RND_CRASH, 0.5, 0.81, 0.82)],
            false,
        );
        let g = cloning_accuracy(&c);
        assert!(g.met, "{}", g.evidence);
        assert!(
            g.evidence
                .starts_with("best dt (model3, onehot), mean 0.900 against the oracle's 0.910"),
            "{}",
            g.evidence
        );
        let c = cloning(
            &[(S::CRASH, 0.7, 0.97, 1.0), (S::RND_CRASH, 0.5, 0.81, 0.82)],
            false,
        );
        let g = cloning_accuracy(&c);
        assert!(!g.met);
        assert!(
            g.evidence.contains("crash 0.970 vs 1.000"),
            "{}",
            g.evidence
        );
        assert!(!cloning_accuracy(&cloning(&[(S::CRASH, 0.1, 0.1, 0.1)], true)).met);
    }

    #[test]
    fn cloning_mc_distance_by_hand() {
        use StrategyKind as S;
        // Lower is better: pfa's mean 2.2 against the oracle's 2.02 is 9% above.
        let c = cloning(
            &[(S::CRASH, 2.0, 3.0, 2.0), (S::ZIGZAG, 2.4, 3.0, 2.04)],
            true,
        );
        let g = cloning_mc_distance(&c);
        assert!(g.met, "{}", g.evidence);
        assert_eq!(
            g.evidence,
            "best pfa (model3, onehot) 2.200 against the oracle's 2.020 (+9%)"
        );
        let c = cloning(&[(S::CRASH, 2.55, 3.0, 2.02)], true);
        assert!(!cloning_mc_distance(&c).met);
        assert!(!cloning_mc_distance(&cloning(&[(S::CRASH, 0.1, 0.1, 0.1)], false)).met);
    }
}
