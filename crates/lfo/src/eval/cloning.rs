//! Cloning metrics: predictive accuracy (Equations 7-8) and Monte Carlo distance (Equations 9-10).

use crate::agents::{ContextWindow, Policy, Strategy, argmax, sample};
use crate::trace::Trace;
use crate::world::Action;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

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

/// Equation (8) for a policy on a trace: each step's context is built from the trace itself (the true
/// previous perceptions and actions), as the thesis's classifiers saw their test rows. `rng` draws
/// the samples of a stochastic policy.
pub fn predictive_accuracy(policy: &dyn Policy, trace: &Trace, rng: &mut ChaCha8Rng) -> Accuracy {
    let memory = policy.memory();
    let mut window = ContextWindow::new();
    let (mut hits, mut expected) = (0usize, 0.0);
    for o in &trace.observations {
        window.push_perception(o.perception);
        let dist = policy.distribution(memory.context(&window));
        let predicted = if policy.is_stochastic() {
            expected += dist[o.action.code() as usize] / dist.iter().sum::<f64>();
            sample(&dist, rng.random::<f64>())
        } else {
            argmax(&dist)
        };
        hits += usize::from(predicted == o.action);
        window.push_action(o.action);
    }
    let n = trace.len();
    let share = |x: f64| if n == 0 { 0.0 } else { x / n as f64 };
    Accuracy {
        accuracy: share(hits as f64),
        expected_accuracy: policy.is_stochastic().then(|| share(expected)),
        n,
    }
}

/// The accuracy ceiling: the true strategy follows the trace with its own internal state and gives
/// each observed action its probability. For a deterministic strategy that is 1 or 0 per step; for
/// the thesis's random strategies (uniform over a set of actions) the mean probability of the true
/// action is also the expected accuracy of predicting the most likely action, which no learner can
/// beat on average.
pub fn oracle_accuracy(strategy: &mut dyn Strategy, trace: &Trace, seed: u64) -> f64 {
    strategy.reset(seed);
    let mut total = 0.0;
    for o in &trace.observations {
        total += strategy.action_probs(o.perception)[o.action.code() as usize];
        strategy.observe(o.perception, o.action);
    }
    if trace.is_empty() {
        0.0
    } else {
        total / trace.len() as f64
    }
}

/// Number of distinct observations `|X x Y|`, the Laplace denominator of Equation (10).
const OBSERVATION_KINDS: usize = 16 * Action::COUNT;

/// Equation (10): `H(T, T') = -(1/n) sum_i ln((#o_i in T' + 1) / (m + |X x Y|))`, where `T` (length
/// `n`) is the clone's trace and `T'` (length `m`) the original agent's on the same map. Natural log:
/// with it, the thesis's Walk column (0.752) is what a two-observation shuttle gives. An empty `T`
/// has distance 0.
pub fn mc_distance(clone: &Trace, agent: &Trace) -> f64 {
    let mut counts = [0u32; OBSERVATION_KINDS];
    for o in &agent.observations {
        counts[o.code()] += 1;
    }
    let denominator = (agent.len() + OBSERVATION_KINDS) as f64;
    let log_p: [f64; OBSERVATION_KINDS] =
        std::array::from_fn(|k| ((f64::from(counts[k]) + 1.0) / denominator).ln());
    if clone.is_empty() {
        return 0.0;
    }
    -clone
        .observations
        .iter()
        .map(|o| log_p[o.code()])
        .sum::<f64>()
        / clone.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ActionDist, Context, MemoryModel, StrategyKind};
    use crate::trace::Observation;
    use crate::world::Perception;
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
        let a = obs(0, Action::Up);
        let b = obs(0, Action::Down);
        let c = obs(5, Action::Left);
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
            [0.25, 0.0, 0.0, 0.75, 0.0]
        }
        fn is_stochastic(&self) -> bool {
            self.0
        }
    }

    #[test]
    fn accuracy_by_hand() {
        let t = trace(vec![
            obs(0, Action::Right),
            obs(0, Action::Up),
            obs(0, Action::Right),
            obs(1, Action::Down),
        ]);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let det = predictive_accuracy(&Fixed(false), &t, &mut rng);
        assert_eq!(det.accuracy, 0.5);
        assert_eq!(det.expected_accuracy, None);
        let sto = predictive_accuracy(&Fixed(true), &t, &mut rng);
        // (0.75 + 0.25 + 0.75 + 0) / 4
        assert_eq!(sto.expected_accuracy, Some(0.4375));
        assert_eq!(sto.n, 4);
    }

    #[test]
    fn oracle_is_one_for_deterministic_strategies() {
        let map = crate::world::training_map("office").unwrap();
        for &kind in StrategyKind::all() {
            let t = crate::trace::record(&map, &mut kind.build(0), None, 1500, 3).unwrap();
            let acc = oracle_accuracy(&mut *kind.build(0), &t, 9);
            if kind.is_stochastic() {
                assert!(acc > 0.2 && acc < 1.0, "{kind}: {acc}");
            } else {
                assert_eq!(acc, 1.0, "{kind}");
            }
        }
    }
}
