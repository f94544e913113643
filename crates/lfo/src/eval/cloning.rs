//! Cloning metrics: predictive accuracy (Equations 7-8) and Monte Carlo distance (Equations 9-10).

use crate::agents::{Strategy, argmax, sample};
use crate::trace::Trace;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::HashMap;

/// Predictive accuracy of a model on a trace.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Accuracy {
    /// The share of steps whose action the model predicts: its argmax for a deterministic model, a
    /// sample from its distribution for a stochastic one (Equation 8).
    pub accuracy: f64,
    /// For a stochastic model, the exact expectation of `accuracy` over its sampling: the mean
    /// probability it gives the true action. `None` for a deterministic model.
    pub expected_accuracy: Option<f64>,
    /// Number of steps scored.
    pub n: usize,
}

/// Equation (8) for an agent on a trace: the agent follows the trace (its state, context window or
/// belief is updated from the true previous perceptions and actions, as the thesis's classifiers saw
/// their test rows) and predicts each action before it sees it: its argmax when it is deterministic,
/// a sample drawn with `rng` when it is stochastic.
///
/// The true strategy is the oracle: a deterministic one predicts every step of its own trace, and
/// a random one's expected accuracy (the mean probability of the true action) is what no learner
/// beats on average.
pub fn predictive_accuracy(
    agent: &mut dyn Strategy,
    trace: &Trace,
    rng: &mut ChaCha8Rng,
) -> Accuracy {
    let stochastic = agent.is_stochastic();
    let (mut hits, mut expected) = (0usize, 0.0);
    for o in &trace.observations {
        let dist = agent.action_probs(o.perception);
        let predicted = if stochastic {
            expected += dist[o.action.index()] / dist.iter().sum::<f64>();
            sample(&dist, rng.random::<f64>())
        } else {
            argmax(&dist)
        };
        hits += usize::from(predicted == o.action);
        agent.observe(o.perception, o.action);
    }
    let n = trace.len();
    let share = |x: f64| if n == 0 { 0.0 } else { x / n as f64 };
    Accuracy {
        accuracy: share(hits as f64),
        expected_accuracy: stochastic.then(|| share(expected)),
        n,
    }
}

/// The natural log of the probability the agent gives each observed action as it follows the
/// trace: for a true strategy, the exact likelihood of the trace step by step (a deterministic
/// strategy gives `-inf` to a step it would not take). The sum is the trace's log-likelihood.
pub fn follow_log_probs(agent: &mut dyn Strategy, trace: &Trace) -> Vec<f64> {
    trace
        .observations
        .iter()
        .map(|o| {
            let dist = agent.action_probs(o.perception);
            agent.observe(o.perception, o.action);
            (dist[o.action.index()] / dist.iter().sum::<f64>()).ln()
        })
        .collect()
}

/// Equation (10): `H(T, T') = -(1/n) sum_i ln((#o_i in T' + 1) / (m + |X x Y|))`, where `T` (length
/// `n`) is the clone's trace and `T'` (length `m`) the original agent's on the same map. Natural log:
/// with it, the thesis's Walk column (0.752) is what a two-observation shuttle gives. An empty `T`
/// has distance 0. `|X x Y|` is the schema's (80 for the thesis's sensor); only the pairs seen are
/// counted, so a schema of billions of perceptions needs no table of them.
pub fn mc_distance(clone: &Trace, agent: &Trace) -> f64 {
    let actions = agent.schema.action_count();
    let kinds = u64::from(agent.schema.perception_count()) * actions as u64;
    let mut counts: HashMap<usize, u32> = HashMap::new();
    for o in &agent.observations {
        *counts.entry(o.code(actions)).or_default() += 1;
    }
    let denominator = agent.len() as f64 + kinds as f64;
    if clone.is_empty() {
        return 0.0;
    }
    -clone
        .observations
        .iter()
        .map(|o| {
            let seen = counts.get(&o.code(actions)).copied().unwrap_or(0);
            ((f64::from(seen) + 1.0) / denominator).ln()
        })
        .sum::<f64>()
        / clone.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ActionDist, Behaviour, Context, MemoryModel, Policy, StrategyKind};
    use crate::trace::Observation;
    use crate::world::{Action, Perception};
    use rand::SeedableRng;

    fn obs(x: u8, y: Action) -> Observation {
        Observation::new(Perception::from_code(x).unwrap(), y)
    }

    fn trace(o: Vec<Observation>) -> Trace {
        Trace {
            observations: o,
            ..Trace::default()
        }
    }

    #[test]
    fn mc_distance_by_hand() {
        // T' = [a, a, b]; T = [a, b, c]: counts a=2, b=1, c=0; m + 80 = 83.
        let a = obs(0, Action::UP);
        let b = obs(0, Action::DOWN);
        let c = obs(5, Action::LEFT);
        let agent = trace(vec![a, a, b]);
        let clone = trace(vec![a, b, c]);
        let expected = -((3.0f64 / 83.0).ln() + (2.0f64 / 83.0).ln() + (1.0f64 / 83.0).ln()) / 3.0;
        assert!((mc_distance(&clone, &agent) - expected).abs() < 1e-12);
        // A shuttle of two observations, 750 each, against itself: the thesis's Walk value.
        let shuttle = trace((0..1500).map(|i| if i % 2 == 0 { a } else { b }).collect());
        let h = mc_distance(&shuttle, &shuttle);
        assert!((h - -(751.0f64 / 1580.0).ln()).abs() < 1e-12, "{h}");
    }

    /// Predicts `right` with probability 0.75, `up` 0.25.
    struct Fixed(bool);
    impl Policy for Fixed {
        fn label(&self) -> &str {
            "fixed"
        }
        fn memory(&self) -> MemoryModel {
            MemoryModel::MODEL1
        }
        fn distribution(&self, _: Context) -> ActionDist {
            crate::agents::dist_of(&[0.25, 0.0, 0.0, 0.75, 0.0])
        }
        fn is_stochastic(&self) -> bool {
            self.0
        }
        fn schema(&self) -> std::sync::Arc<crate::world::Schema> {
            crate::world::Schema::shared_bits4()
        }
    }

    #[test]
    fn accuracy_by_hand() {
        let t = trace(vec![
            obs(0, Action::RIGHT),
            obs(0, Action::UP),
            obs(0, Action::RIGHT),
            obs(1, Action::DOWN),
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let det = predictive_accuracy(&mut *Fixed(false).agent(0), &t, &mut rng);
        assert_eq!(det.accuracy, 0.5);
        assert_eq!(det.expected_accuracy, None);
        let sto = predictive_accuracy(&mut *Fixed(true).agent(0), &t, &mut rng);
        // (0.75 + 0.25 + 0.75 + 0) / 4
        assert_eq!(sto.expected_accuracy, Some(0.4375));
        assert_eq!(sto.n, 4);
    }

    #[test]
    fn following_gives_each_steps_probability_and_minus_infinity_to_a_deviation() {
        // Walk on an open cell goes right: a trace of right, right then up.
        let t = trace(vec![
            obs(0, Action::RIGHT),
            obs(0, Action::RIGHT),
            obs(0, Action::UP),
        ]);
        let walk = follow_log_probs(&mut *StrategyKind::WALK.build(0), &t);
        assert_eq!(walk, vec![0.0, 0.0, f64::NEG_INFINITY]);
        // Rnd Walk picks among the four free moves: ln(1/4) at every step.
        let rnd = follow_log_probs(&mut *StrategyKind::RND_WALK.build(0), &t);
        for lp in rnd {
            assert!((lp - 0.25f64.ln()).abs() < 1e-15, "{lp}");
        }
    }

    #[test]
    fn the_oracle_predicts_and_scores_deterministic_strategies_exactly() {
        let map = crate::world::training_map("office").unwrap();
        for &kind in StrategyKind::all() {
            let t = crate::trace::record(&map, &mut kind.build(0), None, 1500, 3).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let a = predictive_accuracy(&mut *kind.build(0), &t, &mut rng);
            let acc = a.expected_accuracy.unwrap_or(a.accuracy);
            let log_p: f64 = follow_log_probs(&mut *kind.build(0), &t).iter().sum();
            if kind.is_stochastic() {
                assert!(log_p < 0.0 && log_p.is_finite(), "{kind}: {log_p}");
                assert!(acc > 0.2 && acc < 1.0, "{kind}: {acc}");
            } else {
                assert_eq!(acc, 1.0, "{kind}");
                assert_eq!(log_p, 0.0, "{kind}");
            }
        }
    }
}
