//! Cloned behaviour: a [`Policy`] maps a context to a distribution over actions, and a
//! [`PolicyAgent`] turns any policy into an agent that acts on a map (thesis Section 3.2.2, footnote 2:
//! the policy picks the action, the map decides where it leads).
//!
//! A [`Behaviour`] is the wider notion every trained model and every strategy shares: it makes
//! agents. A context policy is one (its agent keeps a context window); a model that tracks a hidden
//! state is one without being a policy (its agent keeps the state). Acting, the accuracy of
//! predicting a trace and the likelihood of a trace all go through the agent
//! ([`Strategy::action_probs`] then [`Strategy::observe`]), so they mean the same for every kind.

use super::{ActionDist, Context, ContextTracker, MemoryModel, Strategy, argmax};
use crate::world::{Action, MAX_ACTIONS, Perception, Schema};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// A learned (or hand-written) mapping from contexts to action distributions.
pub trait Policy: Send + Sync {
    /// The behaviour's label (the strategy it was trained on, or a user's label).
    fn label(&self) -> &str;
    /// The memory model that builds its contexts.
    fn memory(&self) -> MemoryModel;
    /// The probability of each action in a context (the context may hold padding at a trace's start).
    fn distribution(&self, ctx: Context) -> ActionDist;
    /// Whether the policy acts by sampling its distribution (`true`) or by its argmax (`false`).
    fn is_stochastic(&self) -> bool;
    /// The schema of the perceptions and actions it reads and gives.
    fn schema(&self) -> Arc<Schema>;
    /// The action it takes in a context: drawn with `rng` when stochastic, its argmax otherwise,
    /// reading the first `actions` entries of its distribution (the schema's actions; the rest
    /// are zero, and skipping them keeps a cloned agent's step short). A policy holding its
    /// distributions answers without copying one.
    fn act(&self, ctx: Context, actions: usize, rng: &mut ChaCha8Rng) -> Action {
        choose(
            &self.distribution(ctx)[..actions],
            self.is_stochastic(),
            rng,
        )
    }
}

/// Anything that makes agents: a trained model, or a strategy.
pub trait Behaviour: Send + Sync {
    /// The behaviour's label (a strategy's name, or the label a model was trained under).
    fn label(&self) -> &str;
    /// Whether its agents act by sampling (`true`) or deterministically (`false`).
    fn is_stochastic(&self) -> bool;
    /// A fresh agent in the behaviour's initial state, with its random stream from `seed`.
    fn agent(&self, seed: u64) -> Box<dyn Strategy + '_>;
    /// The behaviour as a context policy, when it is one (it then can be tabulated, and its
    /// distribution read per context).
    fn as_policy(&self) -> Option<&dyn Policy> {
        None
    }
    /// The schema of the perceptions its agents read and the actions they take.
    fn schema(&self) -> Arc<Schema>;
}

impl<P: Policy> Behaviour for P {
    fn label(&self) -> &str {
        Policy::label(self)
    }
    fn is_stochastic(&self) -> bool {
        Policy::is_stochastic(self)
    }
    fn agent(&self, seed: u64) -> Box<dyn Strategy + '_> {
        Box::new(PolicyAgent::new(self, seed))
    }
    fn as_policy(&self) -> Option<&dyn Policy> {
        Some(self)
    }
    fn schema(&self) -> Arc<Schema> {
        Policy::schema(self)
    }
}

impl<P: Policy + ?Sized> Policy for &P {
    fn label(&self) -> &str {
        (**self).label()
    }
    fn memory(&self) -> MemoryModel {
        (**self).memory()
    }
    fn distribution(&self, ctx: Context) -> ActionDist {
        (**self).distribution(ctx)
    }
    fn is_stochastic(&self) -> bool {
        (**self).is_stochastic()
    }
    fn schema(&self) -> Arc<Schema> {
        (**self).schema()
    }
    fn act(&self, ctx: Context, actions: usize, rng: &mut ChaCha8Rng) -> Action {
        (**self).act(ctx, actions, rng)
    }
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn label(&self) -> &str {
        (**self).label()
    }
    fn memory(&self) -> MemoryModel {
        (**self).memory()
    }
    fn distribution(&self, ctx: Context) -> ActionDist {
        (**self).distribution(ctx)
    }
    fn is_stochastic(&self) -> bool {
        (**self).is_stochastic()
    }
    fn schema(&self) -> Arc<Schema> {
        (**self).schema()
    }
    fn act(&self, ctx: Context, actions: usize, rng: &mut ChaCha8Rng) -> Action {
        (**self).act(ctx, actions, rng)
    }
}

/// Draws an action from a distribution with one uniform number `u` in `[0, 1)` (inverse CDF, in
/// action-code order; rounding leftovers go to the last action with positive probability).
#[inline]
pub fn sample(dist: &[f64], u: f64) -> Action {
    pick(dist, u * weight(dist))
}

/// The total weight [`sample`] scales its number by (so that a table can hold it, the same to the
/// last bit).
#[inline]
pub fn weight(dist: &[f64]) -> f64 {
    dist.iter().sum()
}

/// The first action whose cumulative weight exceeds `threshold` (`u` times the total weight), or
/// the last action with positive weight.
#[inline]
pub fn pick(dist: &[f64], mut threshold: f64) -> Action {
    let mut last = Action::new(0);
    for (i, &p) in dist.iter().enumerate() {
        let a = Action::new(i as u8);
        if p > 0.0 {
            last = a;
            if threshold < p {
                return a;
            }
            threshold -= p;
        }
    }
    last
}

/// A policy's action from its distribution: a [`sample`] with a number from `rng` when it is
/// stochastic (none is drawn otherwise), its [`argmax`] when it is not.
#[inline]
pub fn choose(dist: &[f64], stochastic: bool, rng: &mut ChaCha8Rng) -> Action {
    if stochastic {
        sample(dist, rng.random::<f64>())
    } else {
        argmax(dist)
    }
}

/// A policy acting as an agent: it keeps the context window and its own random stream.
#[derive(Debug, Clone)]
pub struct PolicyAgent<P> {
    policy: P,
    past: ContextTracker,
    rng: ChaCha8Rng,
    /// The schema's number of actions, read once (see [`Policy::act`]).
    actions: usize,
}

impl<P: Policy> PolicyAgent<P> {
    pub fn new(policy: P, seed: u64) -> Self {
        PolicyAgent {
            past: ContextTracker::new(policy.memory()),
            actions: policy.schema().action_count(),
            policy,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    pub fn policy(&self) -> &P {
        &self.policy
    }

    fn context_with(&self, x: Perception) -> Context {
        let mut past = self.past;
        past.push_perception(x);
        past.context()
    }
}

impl<P: Policy> Strategy for PolicyAgent<P> {
    fn name(&self) -> &str {
        self.policy.label()
    }

    fn reset(&mut self, seed: u64) {
        self.past = ContextTracker::new(self.policy.memory());
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn step(&mut self, x: Perception) -> Action {
        self.past.push_perception(x);
        let y = self
            .policy
            .act(self.past.context(), self.actions, &mut self.rng);
        self.past.push_action(y);
        y
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        let dist = self.policy.distribution(self.context_with(x));
        if self.policy.is_stochastic() {
            dist
        } else {
            let mut d = [0.0; MAX_ACTIONS];
            d[argmax(&dist).index()] = 1.0;
            d
        }
    }

    fn observe(&mut self, x: Perception, y: Action) {
        self.past.push_perception(x);
        self.past.push_action(y);
    }

    fn is_stochastic(&self) -> bool {
        self.policy.is_stochastic()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_follows_the_cdf() {
        let d = crate::agents::dist_of(&[0.5, 0.0, 0.25, 0.25, 0.0]);
        assert_eq!(sample(&d, 0.0), Action::UP);
        assert_eq!(sample(&d, 0.49), Action::UP);
        assert_eq!(sample(&d, 0.5), Action::LEFT);
        assert_eq!(sample(&d, 0.74), Action::LEFT);
        assert_eq!(sample(&d, 0.75), Action::RIGHT);
        assert_eq!(sample(&d, 0.999_999), Action::RIGHT);
        // unnormalised weights work too
        assert_eq!(
            sample(&crate::agents::dist_of(&[0.0, 2.0, 0.0, 0.0, 2.0]), 0.6),
            Action::STAND
        );
    }

    struct Echo;
    impl Policy for Echo {
        fn label(&self) -> &str {
            "echo"
        }
        fn memory(&self) -> MemoryModel {
            MemoryModel::MODEL3
        }
        /// Repeats the previous action; `right` at the start.
        fn distribution(&self, ctx: Context) -> ActionDist {
            let mut d = [0.0; MAX_ACTIONS];
            let a = self.memory().action(ctx, 0).unwrap_or(Action::RIGHT);
            d[a.code() as usize] = 1.0;
            d
        }
        fn is_stochastic(&self) -> bool {
            false
        }
        fn schema(&self) -> std::sync::Arc<crate::world::Schema> {
            crate::world::Schema::shared_bits4()
        }
    }

    #[test]
    fn policy_agent_feeds_its_own_actions_back() {
        let mut agent = PolicyAgent::new(Echo, 0);
        let x = Perception::default();
        assert_eq!(agent.step(x), Action::RIGHT);
        assert_eq!(agent.step(x), Action::RIGHT);
        agent.observe(x, Action::UP);
        assert_eq!(agent.action_probs(x)[..5], [1.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(agent.step(x), Action::UP);
        agent.reset(1);
        assert_eq!(agent.step(x), Action::RIGHT);
    }
}
