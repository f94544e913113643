//! Agents: anything that turns perceptions into actions.
//!
//! An agent sees only its perception, its own internal state and its own seeded random stream,
//! never the map (Gymnasium's `reset(seed)` / `step` split). Besides acting, every agent can say how
//! likely each action is in its current state (the oracle bounds need this) and can follow an
//! observed trace, updating its internal state from what another agent did.

mod context;
pub mod plane;
mod policy;
mod schedule;
mod strategies;

pub use context::{
    ACTION_BITS, CONTEXT_BITS, Coding, Context, ContextCursor, ContextTable, ContextTracker,
    ContextWindow, Cursor, MAX_TABLE_BITS, MemoryModel, NO_ACTION, NO_PERCEPTION, PERCEPTION_BITS,
    ShapedCursor,
};
pub use policy::{Behaviour, Policy, PolicyAgent, choose, pick, sample, weight};
pub use schedule::{Schedule, ScheduledAgent};
pub use strategies::{
    ActionSet, BehaviourType, Crash, Drift, Hand, RndCrash, RndWalk, Roomba, RoombaMode, Rule,
    RuleAgent, Spiral, StrategyInfo, StrategyKind, Walk, WallFollow, ZigZag,
};

use crate::world::{Action, MAX_ACTIONS, Perception};

/// A distribution over the actions, indexed by [`Action::index`]: the schema's `|Y|` actions first,
/// zeros after them. A fixed array, so that asking a policy costs no allocation.
pub type ActionDist = [f64; MAX_ACTIONS];

/// The distribution whose first entries are `p` (at most [`MAX_ACTIONS`]), zeros after them.
#[inline]
pub fn dist_of(p: &[f64]) -> ActionDist {
    debug_assert!(p.len() <= MAX_ACTIONS, "{} actions", p.len());
    // Entry by entry rather than one copy of `p.len()` numbers: a caller that reads a few entries
    // of the result (a table lookup's `P(y | c)`) keeps only their loads, where the copy went
    // through memory and stalled the load after it (9000 lookups in a decision tree's table took
    // 130 µs by a copy, 25 µs so).
    std::array::from_fn(|i| p.get(i).copied().unwrap_or(0.0))
}

/// The uniform distribution over `n` actions.
#[inline]
pub fn uniform_dist(n: usize) -> ActionDist {
    let mut d = [0.0; MAX_ACTIONS];
    d[..n].fill(1.0 / n as f64);
    d
}

/// A behaviour that can act on, be scored on, and follow a trace.
pub trait Strategy: Send {
    /// The label of the behaviour (`rnd_walk`, or a cloned model's label).
    fn name(&self) -> &str;

    /// Back to the initial internal state, with a fresh random stream from `seed`.
    fn reset(&mut self, seed: u64);

    /// Choose the action for perception `x` and update the internal state as if it was taken.
    fn step(&mut self, x: Perception) -> Action;

    /// The probability of each action for perception `x` in the current internal state.
    fn action_probs(&self, x: Perception) -> ActionDist;

    /// Update the internal state from an observed step `(x, y)` taken by someone else.
    fn observe(&mut self, x: Perception, y: Action);

    /// Whether the behaviour ever draws from its random stream.
    fn is_stochastic(&self) -> bool;
}

impl<S: Strategy + ?Sized> Strategy for Box<S> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn reset(&mut self, seed: u64) {
        (**self).reset(seed)
    }
    fn step(&mut self, x: Perception) -> Action {
        (**self).step(x)
    }
    fn action_probs(&self, x: Perception) -> ActionDist {
        (**self).action_probs(x)
    }
    fn observe(&mut self, x: Perception, y: Action) {
        (**self).observe(x, y)
    }
    fn is_stochastic(&self) -> bool {
        (**self).is_stochastic()
    }
}

/// The action of highest probability; ties go to the lowest action code, so the choice is stable.
#[inline]
pub fn argmax(dist: &[f64]) -> Action {
    // The entries past `|Y|` are zero, so they never beat a real action (some real action has a
    // positive probability).
    if let Ok(dist) = <&ActionDist>::try_from(dist) {
        return argmax_of_dist(dist);
    }
    let (mut best, mut top) = (0, dist[0]);
    for (i, &p) in dist.iter().enumerate().skip(1) {
        if p > top {
            (best, top) = (i, p);
        }
    }
    Action::new(best as u8)
}

/// [`argmax`] of a whole distribution as a tournament: neighbours are compared in pairs, the
/// winners again, four rounds deep, where the scan is fifteen dependent compares and branches
/// that guess wrong on the data (predicting 9000 contexts spent half its time in them). The
/// right one of a pair holds the higher codes and wins only when strictly higher, so ties still
/// go to the lowest code.
#[inline]
fn argmax_of_dist(dist: &ActionDist) -> Action {
    const { assert!(MAX_ACTIONS.is_power_of_two()) };
    let mut top = *dist;
    let mut best: [u8; MAX_ACTIONS] = std::array::from_fn(|i| i as u8);
    let mut width = MAX_ACTIONS;
    while width > 1 {
        width /= 2;
        for i in 0..width {
            let (l, r) = (2 * i, 2 * i + 1);
            let right = top[r] > top[l];
            top[i] = if right { top[r] } else { top[l] };
            best[i] = if right { best[r] } else { best[l] };
        }
    }
    Action::new(best[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    // The agents' own `Strategy` is in scope by name; proptest's is needed for `prop_map`.
    use proptest::strategy::Strategy as _;

    #[test]
    fn argmax_by_hand() {
        assert_eq!(argmax(&[0.1, 0.5, 0.2, 0.2]), Action::new(1));
        // Ties go to the lowest code, next to each other or far apart.
        assert_eq!(argmax(&[0.2, 0.4, 0.0, 0.0, 0.0, 0.4]), Action::new(1));
        assert_eq!(argmax(&[0.0, 0.0, 0.3, 0.3, 0.0, 0.0, 0.3]), Action::new(2));
        let mut d = [0.0; MAX_ACTIONS];
        d[15] = 1.0;
        assert_eq!(argmax(&d), Action::new(15));
        assert_eq!(argmax(&[0.0; MAX_ACTIONS]), Action::new(0));
        // A whole distribution goes through the tournament: a tie across its halves, and one
        // inside a pair's right half that a pairing of distant entries would get wrong.
        let mut d = [0.0; MAX_ACTIONS];
        (d[8], d[4]) = (0.5, 0.5);
        assert_eq!(argmax(&d), Action::new(4));
        (d[9], d[13]) = (0.7, 0.7);
        assert_eq!(argmax(&d), Action::new(9));
        assert_eq!(argmax(&[0.3, 0.0, 0.3]), Action::new(0));
    }

    proptest! {
        /// The first entry of the largest value, as one scan finds it; values drawn from a few so
        /// that ties are common.
        #[test]
        fn argmax_is_the_first_best(
            d in proptest::collection::vec((0u8..4).prop_map(|v| f64::from(v) / 4.0), 1..=MAX_ACTIONS),
        ) {
            let top = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let first = d.iter().position(|&p| p == top).unwrap();
            prop_assert_eq!(argmax(&d), Action::new(first as u8));
        }

        /// The same of whole distributions, which take the tournament rather than the scan.
        #[test]
        fn argmax_of_a_whole_distribution_is_the_first_best(
            d in proptest::array::uniform16((0u8..4).prop_map(|v| f64::from(v) / 4.0)),
        ) {
            let top = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let first = d.iter().position(|&p| p == top).unwrap();
            prop_assert_eq!(argmax(&d), Action::new(first as u8));
        }
    }
}
