//! Crash and Rnd Crash: keep going until blocked (thesis type 3, the previous action matters).

use super::rule::clockwise;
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

/// Crash: repeat the previous move while it is free; when blocked, turn clockwise to the first free
/// move. With no previous move (the start, or after a stand) it starts from `right`.
///
/// No previous move is held as `stand`, which the rule treats alike: one byte of state and no
/// `Option` tag to test in the simulator's loop.
#[derive(Debug, Clone, Copy)]
pub struct Crash {
    previous: Action,
}

impl Default for Crash {
    fn default() -> Self {
        Crash {
            previous: Action::STAND,
        }
    }
}

impl Rule for Crash {
    fn options(&self, x: Perception) -> ActionSet {
        match self.previous {
            Action::STAND => {
                ActionSet::first_free(x, &[Action::RIGHT, Action::DOWN, Action::LEFT, Action::UP])
            }
            p if !x.blocks(p) => ActionSet::only(p),
            p => {
                let a1 = clockwise(p);
                let a2 = clockwise(a1);
                let a3 = clockwise(a2);
                ActionSet::first_free(x, &[a1, a2, a3])
            }
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        self.previous = y;
    }
    fn reset(&mut self) {
        *self = Crash::default();
    }
}

/// Rnd Crash: repeat the previous move while it is free; otherwise uniform over the free moves.
/// No previous move is held as `stand`, as in [`Crash`].
#[derive(Debug, Clone, Copy)]
pub struct RndCrash {
    previous: Action,
}

impl Default for RndCrash {
    fn default() -> Self {
        RndCrash {
            previous: Action::STAND,
        }
    }
}

impl RndCrash {
    /// Rnd Crash as if its last move was `previous` (the Roomba's bounce mode starts so).
    pub fn after(previous: Action) -> RndCrash {
        RndCrash { previous }
    }
}

impl Rule for RndCrash {
    fn options(&self, x: Perception) -> ActionSet {
        let p = self.previous;
        if p != Action::STAND && !x.blocks(p) {
            ActionSet::only(p)
        } else {
            ActionSet::free_moves(x)
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        self.previous = y;
    }
    fn reset(&mut self) {
        *self = RndCrash::default();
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
