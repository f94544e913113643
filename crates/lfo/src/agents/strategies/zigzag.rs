//! ZigZag and Rnd ZigZag: vertical sweeps with a hidden state (thesis type 3).

use super::{ActionSet, BehaviourType, Rule, StrategyInfo, StrategyKind};
use crate::world::{Action, Perception};

pub static ZIGZAG: StrategyInfo = StrategyInfo {
    name: "zigzag",
    title: "ZigZag",
    stochastic: false,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&RND_ZIGZAG)),
    build: |seed| ZIGZAG.agent(ZigZag::new(false), seed),
};

pub static RND_ZIGZAG: StrategyInfo = StrategyInfo {
    name: "rnd_zigzag",
    title: "Rnd ZigZag",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&ZIGZAG)),
    build: |seed| RND_ZIGZAG.agent(ZigZag::new(true), seed),
};

/// ZigZag and Rnd ZigZag: vertical sweeps that advance sideways.
///
/// The internal state is the sideways direction `side` (starts `right`) and the sweep direction
/// `sweep` (starts `down`). Each step: keep sweeping if `sweep` is free; else step to `side` and
/// reverse the sweep; else (a corner) flip `side`, step there and reverse the sweep; else reverse
/// the sweep in place. Rnd ZigZag at a corner flips or keeps `side` at random: keeping it means
/// reversing the sweep without a sideways step.
#[derive(Debug, Clone, Copy)]
pub struct ZigZag {
    random: bool,
    side: Action,
    sweep: Action,
}

impl ZigZag {
    pub fn new(random: bool) -> Self {
        ZigZag {
            random,
            side: Action::RIGHT,
            sweep: Action::DOWN,
        }
    }

    /// The hidden state: `(side, sweep)`.
    pub fn state(&self) -> (Action, Action) {
        (self.side, self.sweep)
    }
}

impl Rule for ZigZag {
    fn options(&self, x: Perception) -> ActionSet {
        let back = self.sweep.opposite();
        let other_side = self.side.opposite();
        if !x.blocks(self.sweep) {
            ActionSet::only(self.sweep)
        } else if !x.blocks(self.side) {
            ActionSet::only(self.side)
        } else if !x.blocks(other_side) {
            let flip = ActionSet::only(other_side);
            if self.random && !x.blocks(back) {
                flip.with(back)
            } else {
                flip
            }
        } else if !x.blocks(back) {
            ActionSet::only(back)
        } else {
            ActionSet::only(Action::STAND)
        }
    }

    fn update(&mut self, _: Perception, y: Action) {
        if y == Action::STAND || y == self.sweep {
            return;
        }
        if y == self.side.opposite() {
            self.side = y;
        }
        // A sideways step or a reversal both turn the sweep around.
        self.sweep = self.sweep.opposite();
    }

    fn reset(&mut self) {
        *self = ZigZag::new(self.random);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x(code: u8) -> Perception {
        Perception::from_code(code).unwrap()
    }

    #[test]
    fn zigzag_sweeps_shifts_and_flips_at_corners() {
        let mut z = ZigZag::new(false);
        // open: sweep down
        assert_eq!(z.options(x(0)), ActionSet::only(Action::DOWN));
        // bottom reached: step right and reverse the sweep
        assert_eq!(z.options(x(4)), ActionSet::only(Action::RIGHT));
        z.update(x(4), Action::RIGHT);
        assert_eq!(z.state(), (Action::RIGHT, Action::UP));
        assert_eq!(z.options(x(4)), ActionSet::only(Action::UP));
        // top-right corner: flip to the left, reverse the sweep
        assert_eq!(z.options(x(8 + 1)), ActionSet::only(Action::LEFT));
        z.update(x(8 + 1), Action::LEFT);
        assert_eq!(z.state(), (Action::LEFT, Action::DOWN));
        // a dead end: up, left and right blocked, sweeping down is free
        assert_eq!(z.options(x(8 + 2 + 1)), ActionSet::only(Action::DOWN));
    }

    #[test]
    fn rnd_zigzag_at_a_corner_flips_or_reverses() {
        let mut z = ZigZag::new(true);
        z.update(x(4), Action::RIGHT); // side right, sweep up
        let corner = x(8 + 1); // up and right blocked
        let options = z.options(corner);
        assert_eq!(options, ActionSet::only(Action::LEFT).with(Action::DOWN));
        let mut keep = z;
        keep.update(corner, Action::DOWN);
        assert_eq!(keep.state(), (Action::RIGHT, Action::DOWN));
        let mut flip = z;
        flip.update(corner, Action::LEFT);
        assert_eq!(flip.state(), (Action::LEFT, Action::DOWN));
    }
}
