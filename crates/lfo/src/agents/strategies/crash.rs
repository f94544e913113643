//! Crash and Rnd Crash: keep going until blocked (thesis type 3, the previous action matters).

use super::{ActionSet, BehaviourType, Rule, StrategyInfo, StrategyKind};
use crate::world::{Action, Perception};

pub static CRASH: StrategyInfo = StrategyInfo {
    name: "crash",
    title: "Crash",
    stochastic: false,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&RND_CRASH)),
    build: |seed| CRASH.agent(Crash::default(), seed),
};

pub static RND_CRASH: StrategyInfo = StrategyInfo {
    name: "rnd_crash",
    title: "Rnd Crash",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&CRASH)),
    build: |seed| RND_CRASH.agent(RndCrash::default(), seed),
};

/// The move after `a` turning clockwise (up, right, down, left).
fn clockwise(a: Action) -> Action {
    match a {
        Action::UP => Action::RIGHT,
        Action::RIGHT => Action::DOWN,
        Action::DOWN => Action::LEFT,
        Action::LEFT => Action::UP,
        _ => Action::RIGHT,
    }
}

/// Crash: repeat the previous move while it is free; when blocked, turn clockwise to the first free
/// move. With no previous move (the start, or after a stand) it starts from `right`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Crash {
    previous: Option<Action>,
}

impl Rule for Crash {
    fn options(&self, x: Perception) -> ActionSet {
        match self.previous {
            Some(p) if p != Action::STAND && !x.blocks(p) => ActionSet::only(p),
            Some(p) if p != Action::STAND => {
                let a1 = clockwise(p);
                let a2 = clockwise(a1);
                let a3 = clockwise(a2);
                ActionSet::first_free(x, &[a1, a2, a3])
            }
            _ => ActionSet::first_free(x, &[Action::RIGHT, Action::DOWN, Action::LEFT, Action::UP]),
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        self.previous = Some(y);
    }
    fn reset(&mut self) {
        self.previous = None;
    }
}

/// Rnd Crash: repeat the previous move while it is free; otherwise uniform over the free moves.
#[derive(Debug, Clone, Copy, Default)]
pub struct RndCrash {
    previous: Option<Action>,
}

impl Rule for RndCrash {
    fn options(&self, x: Perception) -> ActionSet {
        match self.previous {
            Some(p) if p != Action::STAND && !x.blocks(p) => ActionSet::only(p),
            _ => ActionSet::free_moves(x),
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        self.previous = Some(y);
    }
    fn reset(&mut self) {
        self.previous = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x(code: u8) -> Perception {
        Perception::from_code(code).unwrap()
    }

    #[test]
    fn crash_turns_clockwise_when_blocked() {
        let mut c = Crash::default();
        assert_eq!(c.options(x(0)), ActionSet::only(Action::RIGHT));
        c.update(x(0), Action::RIGHT);
        assert_eq!(c.options(x(8)), ActionSet::only(Action::RIGHT));
        // right blocked: down next
        assert_eq!(c.options(x(1)), ActionSet::only(Action::DOWN));
        // right and down blocked: left
        assert_eq!(c.options(x(4 + 1)), ActionSet::only(Action::LEFT));
        c.update(x(0), Action::UP);
        // up blocked, right free: right
        assert_eq!(c.options(x(8)), ActionSet::only(Action::RIGHT));
    }

    #[test]
    fn rnd_crash_keeps_going_or_picks_a_free_move() {
        let mut c = RndCrash::default();
        assert_eq!(
            c.options(x(8 + 2)),
            ActionSet::only(Action::DOWN).with(Action::RIGHT)
        );
        c.update(x(0), Action::LEFT);
        assert_eq!(c.options(x(8)), ActionSet::only(Action::LEFT));
        assert_eq!(
            c.options(x(2)),
            ActionSet::only(Action::UP)
                .with(Action::DOWN)
                .with(Action::RIGHT)
        );
        assert_eq!(
            c.options(x(2)).uniform()[..5],
            [1.0 / 3.0, 1.0 / 3.0, 0.0, 1.0 / 3.0, 0.0]
        );
    }
}
