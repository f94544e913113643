//! A policy with every context's distribution precomputed, so that a cloned agent runs at memory
//! speed whatever its model costs per query (a PFA's hash lookups, a transducer's back-off
//! exponentials, a reading that sums transitions).
//!
//! For memories of at most [`MAX_TABLE_BITS`] bits (the thesis's Models 1-3 need 5, 10
//! and 13 bits) the [`ContextTable`] holds every packed key, padding and invalid fields included,
//! each entry being exactly the wrapped policy's answer, so wrapping never changes behaviour.
//! Longer memories get no table and ask the wrapped policy. The table is sized by the policy's
//! memory, which is packed for its schema: a rich schema's Model 1 may already need more bits than
//! the thesis's Model 3, and then gets no table.

use crate::agents::{
    ActionDist, Behaviour, Context, ContextTable, MAX_TABLE_BITS, MemoryModel, Policy, PolicyAgent,
    Strategy, argmax, dist_of, pick, weight,
};
use crate::world::{Action, Schema};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The fastest agent of a behaviour: a context policy's agent reads a [`Tabulated`] copy of it (the
/// same actions, without the per-query cost); any other behaviour makes its own agent.
pub fn fast_agent(behaviour: &dyn Behaviour, seed: u64) -> Box<dyn Strategy + '_> {
    match behaviour.as_policy() {
        Some(policy) => Box::new(PolicyAgent::new(Tabulated::new(policy), seed)),
        None => behaviour.agent(seed),
    }
}

/// A policy answering from a per-context table (see the module docs).
#[derive(Debug, Clone)]
pub struct Tabulated<P> {
    policy: P,
    memory: MemoryModel,
    stochastic: bool,
    /// Context `c`'s row: the probabilities of the schema's actions (the rest are zero), then
    /// their [`weight`], so that an agent's draw reads 48 bytes and adds nothing up (a thesis
    /// Model 3 table is 390 KB; with [`MAX_ACTIONS`] entries it would be 1 MB). Empty for long
    /// memories.
    table: ContextTable,
}

impl<P: Policy> Tabulated<P> {
    pub fn new(policy: P) -> Self {
        let memory = policy.memory();
        let actions = policy.schema().action_count();
        let table = ContextTable::new(memory, MAX_TABLE_BITS, actions + 1, |c, row| {
            let d = policy.distribution(c);
            debug_assert!(d[actions..].iter().all(|&p| p == 0.0), "mass past |Y|");
            let d = &d[..actions];
            row[..actions].copy_from_slice(d);
            row[actions] = weight(d);
        })
        .unwrap_or_else(ContextTable::empty);
        Tabulated {
            stochastic: policy.is_stochastic(),
            policy,
            memory,
            table,
        }
    }

    /// The table's entry of a context, when it has one: its probabilities and their weight.
    #[inline]
    fn entry(&self, ctx: Context) -> Option<(&[f64], f64)> {
        let (weight, probs) = self.table.get(ctx)?.split_last()?;
        Some((probs, *weight))
    }

    pub fn policy(&self) -> &P {
        &self.policy
    }

    /// Whether the contexts of this memory are tabulated.
    pub fn has_table(&self) -> bool {
        !self.table.is_empty()
    }

    /// `P(y | ctx)`, the entry `y` of [`Policy::distribution`] without copying the others.
    #[inline]
    pub fn prob(&self, ctx: Context, y: Action) -> f64 {
        match self.entry(ctx) {
            Some((d, _)) => d.get(y.index()).copied().unwrap_or(0.0),
            None => self.policy.distribution(ctx)[y.index()],
        }
    }
}

impl<P: Policy> Policy for Tabulated<P> {
    fn label(&self) -> &str {
        self.policy.label()
    }

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    #[inline]
    fn distribution(&self, ctx: Context) -> ActionDist {
        match self.entry(ctx) {
            Some((d, _)) => dist_of(d),
            None => self.policy.distribution(ctx),
        }
    }

    #[inline]
    fn act(&self, ctx: Context, actions: usize, rng: &mut ChaCha8Rng) -> Action {
        match self.entry(ctx) {
            // What `choose` does, with the weight read instead of summed.
            Some((d, w)) if self.stochastic => pick(d, rng.random::<f64>() * w),
            Some((d, _)) => argmax(d),
            None => self.policy.act(ctx, actions, rng),
        }
    }

    fn is_stochastic(&self) -> bool {
        self.stochastic
    }

    fn schema(&self) -> Arc<Schema> {
        self.policy.schema()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ContextWindow, PolicyAgent, StrategyKind};
    use crate::learn::{
        Encoding, LearnerKind, LearnerSettings, PfaPolicyParams, PfaReading, train,
    };
    use crate::trace::record;
    use crate::world::training_maps;

    #[test]
    fn tabulated_agents_act_exactly_as_the_models() {
        let maps = training_maps();
        let t = record(
            &maps[1],
            &mut StrategyKind::RND_CRASH.build(1),
            None,
            2000,
            2,
        )
        .unwrap();
        let mut s = LearnerSettings::default();
        for memory in [
            MemoryModel::MODEL1,
            MemoryModel::MODEL3,
            MemoryModel::new(3, 2).unwrap(),
        ] {
            for (kind, reading) in [
                (LearnerKind::Pfa, PfaReading::Phi),
                (LearnerKind::Pfa, PfaReading::Smoothed),
                (LearnerKind::Transducer, PfaReading::Smoothed),
                (LearnerKind::Dt, PfaReading::Smoothed),
            ] {
                s = s
                    .with(PfaPolicyParams {
                        reading,
                        ..PfaPolicyParams::default()
                    })
                    .unwrap();
                let m = train(
                    kind,
                    &s,
                    memory,
                    Encoding::OneHot,
                    std::slice::from_ref(&t),
                    "x",
                )
                .unwrap();
                let m = m.as_policy().unwrap();
                let tab = Tabulated::new(m);
                assert_eq!(tab.has_table(), memory.perceptions() <= 2);
                assert_eq!(Policy::is_stochastic(&tab), m.is_stochastic());
                let mut w = ContextWindow::new();
                for o in &t.observations {
                    w.push_perception(o.perception);
                    let c = memory.context(&w);
                    assert_eq!(tab.distribution(c), m.distribution(c));
                    w.push_action(o.action);
                }
                let a = record(&maps[2], &mut PolicyAgent::new(m, 5), None, 500, 5).unwrap();
                let b = record(&maps[2], &mut PolicyAgent::new(tab, 5), None, 500, 5).unwrap();
                assert_eq!(a, b, "{kind} {memory}");
            }
        }
    }
}
