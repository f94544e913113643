//! Walk and Rnd Walk: reactive (thesis type 2), a function of the perception alone.

use super::{ActionSet, BehaviourType, Rule, StrategyInfo, StrategyKind};
use crate::world::{Action, Perception};

pub static WALK: StrategyInfo = StrategyInfo {
    name: "walk",
    title: "Walk",
    stochastic: false,
    behaviour: BehaviourType::Reactive,
    twin: Some(StrategyKind::new(&RND_WALK)),
    build: |seed| WALK.agent(Walk, seed),
};

pub static RND_WALK: StrategyInfo = StrategyInfo {
    name: "rnd_walk",
    title: "Rnd Walk",
    stochastic: true,
    behaviour: BehaviourType::Reactive,
    twin: Some(StrategyKind::new(&WALK)),
    build: |seed| RND_WALK.agent(RndWalk, seed),
};

/// Walk: the first free move in the order right, up, left, down; a function of `x` alone.
#[derive(Debug, Clone, Copy, Default)]
pub struct Walk;

const WALK_ORDER: [Action; 4] = [Action::RIGHT, Action::UP, Action::LEFT, Action::DOWN];

impl Rule for Walk {
    fn options(&self, x: Perception) -> ActionSet {
        ActionSet::first_free(x, &WALK_ORDER)
    }
    fn update(&mut self, _: Perception, _: Action) {}
    fn reset(&mut self) {}
}

/// Rnd Walk: uniform over the free moves.
#[derive(Debug, Clone, Copy, Default)]
pub struct RndWalk;

impl Rule for RndWalk {
    fn options(&self, x: Perception) -> ActionSet {
        ActionSet::free_moves(x)
    }
    fn update(&mut self, _: Perception, _: Action) {}
    fn reset(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x(code: u8) -> Perception {
        Perception::from_code(code).unwrap()
    }

    #[test]
    fn walk_follows_its_table() {
        let w = Walk;
        assert_eq!(w.options(x(0)), ActionSet::only(Action::RIGHT));
        // only the right blocked: up (the thesis's own example)
        assert_eq!(w.options(x(1)), ActionSet::only(Action::UP));
        assert_eq!(w.options(x(8 + 1)), ActionSet::only(Action::LEFT));
        assert_eq!(w.options(x(8 + 2 + 1)), ActionSet::only(Action::DOWN));
        assert_eq!(w.options(x(15)), ActionSet::only(Action::STAND));
    }

    #[test]
    fn rnd_walk_is_uniform_over_the_free_moves() {
        // up and left blocked: down or right, a half each
        assert_eq!(
            RndWalk.options(x(8 + 2)).uniform()[..5],
            [0.0, 0.5, 0.0, 0.5, 0.0]
        );
    }
}
