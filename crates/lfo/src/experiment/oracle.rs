//! The recognition oracle: each test trace scored by the true strategies' exact likelihoods, the
//! ceiling of any recogniser that sees the same trace.
//!
//! Each strategy follows the trace ([`follow_log_probs`]: its agent gives the observed action its
//! probability in its current state, then observes the step) and the trace's log-likelihood under
//! it is the sum. A deterministic strategy gives a deviation probability 0, so `-inf`. The answer is
//! the strategy of highest log-likelihood; when several share it (a trace two strategies explain
//! equally well, e.g. a random strategy's trace that happens to follow its twin's rule) the trace
//! is **split equally** among them: each gets `1 / ties` of it in the confusion matrix, the
//! expected share a fair coin among the tied would give, and the trace is counted in `ties`.

use super::matrix::{Matrix, StrategyMatrix};
use super::protocol::TestTrace;
use crate::agents::StrategyKind;
use crate::eval::follow_log_probs;
use crate::seed;
use rayon::prelude::*;
use serde::Serialize;

/// The oracle's confusion matrix on one testing group.
#[derive(Debug, Clone, Serialize)]
pub struct OracleConfusion {
    /// Share of each true strategy's traces (columns) recognised as each strategy (rows), ties split
    /// equally among the tied.
    pub confusion: StrategyMatrix,
    pub confusion_diagonal: f64,
    /// Traces whose highest likelihood two or more strategies share.
    pub ties: usize,
}

/// The oracle on both testing groups, and on Group 2's traces cut to each length.
#[derive(Debug, Clone, Serialize)]
pub struct OracleRecognition {
    pub group1: OracleConfusion,
    pub group2: OracleConfusion,
    /// Share of each strategy's Group 2 traces recognised as itself when cut to their first `n`
    /// observations (columns: `n`), ties split.
    pub by_length: Matrix<StrategyKind, usize>,
}

/// One trace as the oracle sees it: the position of its strategy, and per strategy the cumulative
/// log-likelihood of its first `t + 1` observations.
struct Followed {
    truth: usize,
    cumulative: Vec<Vec<f64>>,
}

impl Followed {
    /// The strategies of highest log-likelihood over the first `n` observations (all of them when
    /// the trace is empty).
    fn best(&self, n: usize) -> Vec<usize> {
        let at = |c: &Vec<f64>| match n.min(c.len()) {
            0 => 0.0,
            m => c[m - 1],
        };
        let scores: Vec<f64> = self.cumulative.iter().map(at).collect();
        best_of(&scores)
    }
}

/// The positions of the highest score (every position when all are `-inf`).
pub(crate) fn best_of(scores: &[f64]) -> Vec<usize> {
    let top = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (0..scores.len()).filter(|&i| scores[i] == top).collect()
}

/// Each strategy follows the trace from a seed derived for it (the thesis's strategies draw only
/// their random choices from it, so the likelihood does not depend on it).
fn follow(strategies: &[StrategyKind], t: &TestTrace, group: &str, master_seed: u64) -> Followed {
    let cumulative = strategies
        .iter()
        .map(|&k| {
            let map = t.map_index.to_string();
            let s = seed::derive(
                master_seed,
                &[
                    "recognition",
                    "oracle",
                    group,
                    &map,
                    t.strategy.name(),
                    k.name(),
                ],
            );
            let mut agent = k.build(s);
            let mut total = 0.0;
            follow_log_probs(&mut *agent, &t.trace)
                .into_iter()
                .map(|l| {
                    total += l;
                    total
                })
                .collect()
        })
        .collect();
    Followed {
        truth: strategies
            .iter()
            .position(|&s| s == t.strategy)
            .expect("test traces are of the given strategies"),
        cumulative,
    }
}

/// Per strategy, its number of traces (at least 1, to divide by).
fn counts(n: usize, followed: &[Followed]) -> Vec<f64> {
    let mut c = vec![0usize; n];
    for f in followed {
        c[f.truth] += 1;
    }
    c.into_iter().map(|x| x.max(1) as f64).collect()
}

fn confusion(name: &str, strategies: &[StrategyKind], followed: &[Followed]) -> OracleConfusion {
    let n = strategies.len();
    let mut m = Matrix::zeros(
        name,
        "classified_as",
        strategies.to_vec(),
        strategies.to_vec(),
    );
    let mut ties = 0;
    for f in followed {
        let best = f.best(usize::MAX);
        ties += usize::from(best.len() > 1);
        for &b in &best {
            *m.cell_mut(b, f.truth) += 1.0 / best.len() as f64;
        }
    }
    for (c, total) in counts(n, followed).into_iter().enumerate() {
        for r in 0..n {
            *m.cell_mut(r, c) /= total;
        }
    }
    OracleConfusion {
        confusion_diagonal: m.diagonal_mean(),
        confusion: m,
        ties,
    }
}

/// The oracle on both groups; `lengths` are the cut points of the Group 2 curve.
pub(crate) fn oracle_recognition(
    strategies: &[StrategyKind],
    group1: &[TestTrace],
    group2: &[TestTrace],
    lengths: &[usize],
    master_seed: u64,
) -> OracleRecognition {
    let run = |traces: &[TestTrace], group: &str| -> Vec<Followed> {
        traces
            .par_iter()
            .map(|t| follow(strategies, t, group, master_seed))
            .collect()
    };
    let g1 = run(group1, "group1");
    let g2 = run(group2, "group2");
    let totals = counts(strategies.len(), &g2);
    let mut by_length = Matrix::zeros(
        "oracle_by_length",
        "strategy",
        strategies.to_vec(),
        lengths.to_vec(),
    );
    for f in &g2 {
        for (i, &n) in lengths.iter().enumerate() {
            let best = f.best(n);
            if best.contains(&f.truth) {
                *by_length.cell_mut(f.truth, i) += 1.0 / best.len() as f64;
            }
        }
    }
    for (r, total) in totals.iter().enumerate() {
        for i in 0..lengths.len() {
            *by_length.cell_mut(r, i) /= total;
        }
    }
    OracleRecognition {
        group1: confusion("oracle_confusion_group1", strategies, &g1),
        group2: confusion("oracle_confusion_group2", strategies, &g2),
        by_length,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::{Observation, Trace};
    use crate::world::Action;

    fn followed(truth: usize, steps: &[&[f64]]) -> Followed {
        Followed {
            truth,
            cumulative: steps
                .iter()
                .map(|s| {
                    let mut t = 0.0;
                    s.iter()
                        .map(|x| {
                            t += x;
                            t
                        })
                        .collect()
                })
                .collect(),
        }
    }

    #[test]
    fn the_best_are_every_strategy_at_the_top_and_prefixes_count() {
        let inf = f64::NEG_INFINITY;
        // Strategy 0 follows every step; strategy 1 deviates at the third; strategy 2 is uniform.
        let f = followed(
            0,
            &[&[0.0, 0.0, 0.0], &[0.0, 0.0, inf], &[-1.0, -1.0, -1.0]],
        );
        assert_eq!(f.best(usize::MAX), vec![0]);
        assert_eq!(f.best(2), vec![0, 1]);
        assert_eq!(f.best(0), vec![0, 1, 2]);
    }

    #[test]
    fn ties_are_split_equally_and_counted() {
        let ks = StrategyKind::all()[..2].to_vec();
        let tie = followed(0, &[&[-1.0], &[-1.0]]);
        let clear = followed(1, &[&[-2.0], &[-1.0]]);
        let o = confusion("c", &ks, &[tie, clear]);
        assert_eq!(o.ties, 1);
        assert_eq!(o.confusion.get(ks[0], ks[0]), Some(0.5));
        assert_eq!(o.confusion.get(ks[1], ks[0]), Some(0.5));
        assert_eq!(o.confusion.get(ks[1], ks[1]), Some(1.0));
        assert_eq!(o.confusion_diagonal, 0.75);
    }

    /// A deterministic strategy's own trace scores log 1 = 0 under it at every step; one deviation
    /// is -inf from that step on, and its random twin still explains it.
    #[test]
    fn a_deterministic_strategy_scores_its_own_trace_zero_and_a_deviation_minus_infinity() {
        let map = crate::world::training_maps().remove(0);
        for k in StrategyKind::all().iter().filter(|k| !k.is_stochastic()) {
            let t = crate::trace::record(&map, &mut k.build(3), None, 200, 3).unwrap();
            let logs = follow_log_probs(&mut *k.build(9), &t);
            assert_eq!(logs.len(), t.len());
            assert!(logs.iter().all(|&l| l == 0.0), "{k}: {logs:?}");
            // Replace the 50th action by one the strategy did not take.
            let mut bad = t.clone();
            let o = bad.observations[50];
            let other = Action::GRID
                .into_iter()
                .find(|&a| a != o.action)
                .expect("five actions");
            bad.observations[50] = Observation::new(o.perception, other);
            let logs = follow_log_probs(&mut *k.build(9), &bad);
            assert!(logs[..50].iter().all(|&l| l == 0.0));
            assert_eq!(logs[50], f64::NEG_INFINITY, "{k}");
        }
        // An empty trace is a tie of every strategy.
        let empty = TestTrace {
            strategy: StrategyKind::WALK,
            map_index: 0,
            trace: Trace::default(),
        };
        let f = follow(StrategyKind::all(), &empty, "g", 1);
        assert_eq!(f.best(usize::MAX).len(), StrategyKind::all().len());
    }

    /// The oracle on the thesis's strategies: every deterministic strategy's whole trace is
    /// recognised (its likelihood 1 beats any random strategy's, and no other deterministic strategy
    /// follows it for 300 steps), and the curve's last point is the confusion diagonal.
    #[test]
    fn the_oracle_recognises_deterministic_traces() {
        let p = super::super::protocol::Protocol {
            steps: 300,
            group1: 1,
            group2: 3,
            ..Default::default()
        };
        let d = p.prepare().unwrap();
        let ks: Vec<StrategyKind> = d.training.iter().map(|(k, _)| *k).collect();
        let o = oracle_recognition(&ks, &d.group1, &d.group2, &[10, 100, 300], p.seed);
        for &k in ks.iter().filter(|k| !k.is_stochastic()) {
            assert_eq!(o.group2.confusion.get(k, k), Some(1.0), "{k}");
        }
        for c in 0..ks.len() {
            let s: f64 = o.group2.confusion.column(c).iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        let full: f64 = o.by_length.column(2).iter().sum::<f64>() / ks.len() as f64;
        assert!((full - o.group2.confusion_diagonal).abs() < 1e-12);
        assert_eq!(o.group1.confusion.rows(), &ks[..]);
    }
}
