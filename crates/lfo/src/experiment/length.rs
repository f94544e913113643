//! Recognition against trace length, and each learner's summary: the Group 2 traces cut to their
//! first `n` observations and recognised again, per learner at its best memory model, beside the
//! oracle's curve.
//!
//! **The cut.** The answer on the first `n` observations is the candidate of highest prefix
//! log-likelihood, read off the posteriors of online recognition (one pass per trace and model);
//! with the default distance (over the observations) that is the answer of recognising
//! [`first_observations`]`(trace, n)`, as a test checks. Cut points longer than the traces are left
//! out.
//!
//! **Which memory.** A learner's summary and curve are those of its memory model with the highest
//! full-length Group 2 mean diagonal under the default setting (the first of
//! `recognition.memories` on a tie): the learner at its best, as the goals ask of "the best learner".

use super::matrix::{LearnerColumn, Matrix};
use super::oracle::OracleRecognition;
use super::recognition::RecognitionRun;
use crate::agents::{MemoryModel, StrategyKind};
use crate::learn::LearnerKind;
use crate::trace::Trace;
use serde::Serialize;

/// The default cut points of the length curve (observations).
pub const LENGTHS: [usize; 8] = [10, 20, 50, 100, 200, 500, 1000, 1500];

/// The length of the short-trace goal: the first 200 observations.
pub const SHORT_TRACE: usize = 200;

/// The first `n` observations of a trace (the whole trace when it is shorter), with their
/// positions and poses; the labels are kept.
pub fn first_observations(trace: &Trace, n: usize) -> Trace {
    fn first<T: Clone>(steps: &Option<Vec<T>>, n: usize) -> Option<Vec<T>> {
        steps.as_ref().map(|s| s[..n.min(s.len())].to_vec())
    }
    let n = n.min(trace.len());
    Trace {
        observations: trace.observations[..n].to_vec(),
        positions: first(&trace.positions, n),
        poses: first(&trace.poses, n),
        meta: trace.meta.clone(),
        schema: trace.schema.clone(),
    }
}

/// One learner at its best memory model.
#[derive(Debug, Clone, Serialize)]
pub struct LearnerSummary {
    pub learner: LearnerKind,
    /// The memory model of its highest Group 2 mean diagonal (default setting).
    pub memory: MemoryModel,
    /// Its Group 2 mean diagonal there.
    pub confusion_diagonal: f64,
    /// Its worst-recognised strategy and that strategy's share (the first on a tie).
    pub worst_strategy: StrategyKind,
    pub worst_diagonal: f64,
    /// The mean diagonal on the first [`SHORT_TRACE`] observations of each Group 2 trace, when that
    /// length is a cut point of the curve.
    pub first_200_diagonal: Option<f64>,
    /// Group 2 traces with tied distances, at full length.
    pub ties: usize,
}

/// The mean over the rows of each column.
fn column_means<R: super::matrix::Key>(m: &Matrix<R, usize>) -> Vec<f64> {
    let n = m.rows().len().max(1) as f64;
    (0..m.cols().len())
        .map(|c| m.column(c).iter().sum::<f64>() / n)
        .collect()
}

/// The mean diagonal at [`SHORT_TRACE`], if it is a cut point.
pub fn first_200(by_length: &Matrix<StrategyKind, usize>) -> Option<f64> {
    let c = by_length.col_index(SHORT_TRACE)?;
    Some(column_means(by_length)[c])
}

/// The default-setting run of `learner` with the highest Group 2 mean diagonal (the first among
/// equals), if it has one.
pub fn best_run(runs: &[RecognitionRun], learner: LearnerKind) -> Option<&RecognitionRun> {
    let mut best: Option<&RecognitionRun> = None;
    for r in runs
        .iter()
        .filter(|r| r.kind == learner && r.by_length.is_some())
    {
        if best.is_none_or(|b| r.confusion_diagonal > b.confusion_diagonal) {
            best = Some(r);
        }
    }
    best
}

/// Each learner of `kinds` at its best memory model.
pub fn summaries(runs: &[RecognitionRun], kinds: &[LearnerKind]) -> Vec<LearnerSummary> {
    kinds
        .iter()
        .filter_map(|&k| {
            let r = best_run(runs, k)?;
            let strategies = r.confusion.cols();
            let (worst_strategy, worst_diagonal) = strategies
                .iter()
                .map(|&s| (s, r.confusion.get(s, s).unwrap_or(f64::NAN)))
                .fold(None, |w: Option<(StrategyKind, f64)>, (s, v)| match w {
                    Some((_, wv)) if wv <= v => w,
                    _ => Some((s, v)),
                })?;
            Some(LearnerSummary {
                learner: k,
                memory: r.memory,
                confusion_diagonal: r.confusion_diagonal,
                worst_strategy,
                worst_diagonal,
                first_200_diagonal: r.by_length.as_ref().and_then(first_200),
                ties: r.ties,
            })
        })
        .collect()
}

/// The mean Group 2 diagonal against trace length: a row per learner (at its summary's memory) and
/// the oracle's last.
pub fn length_table(
    runs: &[RecognitionRun],
    summaries: &[LearnerSummary],
    oracle: &OracleRecognition,
) -> Matrix<LearnerColumn, usize> {
    let lengths = oracle.by_length.cols().to_vec();
    let mut rows: Vec<(LearnerColumn, Vec<f64>)> = summaries
        .iter()
        .filter_map(|s| {
            let r = best_run(runs, s.learner)?;
            Some((
                LearnerColumn::Learner(s.learner),
                column_means(r.by_length.as_ref()?),
            ))
        })
        .collect();
    rows.push((LearnerColumn::Oracle, column_means(&oracle.by_length)));
    let keys = rows.iter().map(|r| r.0).collect();
    Matrix::from_fn(
        "recognition_by_length",
        "learner",
        keys,
        lengths,
        |row, n| {
            let r = rows.iter().find(|r| r.0 == row).expect("a row");
            let c = oracle
                .by_length
                .col_index(n)
                .expect("the oracle's cut points are the runs'");
            r.1.get(c).copied().unwrap_or(f64::NAN)
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::Observation;
    use crate::world::{Action, Perception, Pos};

    #[test]
    fn the_cut_keeps_the_first_observations_and_their_positions() {
        use crate::world::plane::{Heading, Pose};
        let obs: Vec<Observation> = (0..5u8)
            .map(|i| Observation::new(Perception::from_code(i).unwrap(), Action::GRID[i as usize]))
            .collect();
        let t = Trace {
            observations: obs.clone(),
            positions: Some((0..5).map(|i| Pos::new(1, i + 1)).collect()),
            poses: Some(
                (0..5)
                    .map(|i| Pose::new(f64::from(i) + 1.5, 1.5, Heading::UP))
                    .collect(),
            ),
            ..Trace::default()
        };
        let c = first_observations(&t, 3);
        assert_eq!(c.observations, obs[..3]);
        assert_eq!(c.positions.as_ref().unwrap().len(), 3);
        assert_eq!(c.positions.unwrap()[2], Pos::new(1, 3));
        assert_eq!(c.poses.unwrap(), t.poses.as_ref().unwrap()[..3]);
        // Longer than the trace: all of it; zero: nothing.
        assert_eq!(first_observations(&t, 99), t);
        assert!(first_observations(&t, 0).is_empty());
    }

    #[test]
    fn first_200_is_the_mean_of_its_column_when_it_is_a_cut_point() {
        let ks = StrategyKind::all()[..2].to_vec();
        let m = Matrix::from_fn("l", "strategy", ks.clone(), vec![10, 200], |k, n| {
            match (k == ks[0], n) {
                (true, 200) => 1.0,
                (false, 200) => 0.5,
                _ => 0.0,
            }
        });
        assert_eq!(first_200(&m), Some(0.75));
        let m = Matrix::from_fn("l", "strategy", ks, vec![10, 100], |_, _| 1.0);
        assert_eq!(first_200(&m), None);
    }
}
