//! Agents: anything that turns perceptions into actions.
//!
//! An agent sees only its perception, its own internal state and its own seeded random stream,
//! never the map (Gymnasium's `reset(seed)` / `step` split). Besides acting, every agent can say how
//! likely each action is in its current state (the oracle bounds need this) and can follow an
//! observed trace, updating its internal state from what another agent did.

mod context;
mod policy;
mod strategies;

pub use context::{
    ACTION_BITS, Context, ContextTable, ContextWindow, MAX_TABLE_BITS, MemoryModel, NO_ACTION,
    NO_PERCEPTION, PERCEPTION_BITS,
};
pub use policy::{Behaviour, Policy, PolicyAgent, sample};
pub use strategies::{
    ActionSet, BehaviourType, Crash, RndCrash, RndWalk, Rule, RuleAgent, StrategyInfo,
    StrategyKind, Walk, ZigZag,
};

use crate::world::{Action, Perception};

/// A distribution over the five actions, indexed by [`Action::code`].
pub type ActionDist = [f64; Action::COUNT];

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
pub fn argmax(dist: &ActionDist) -> Action {
    let mut best = 0;
    for i in 1..Action::COUNT {
        if dist[i] > dist[best] {
            best = i;
        }
    }
    Action::ALL[best]
}
