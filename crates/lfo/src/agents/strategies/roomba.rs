//! Roomba: the robot vacuum's own composite (spiral, wall following, random bouncing), a
//! behaviour whose rule changes with its mode and with time.

use super::crash::RndCrash;
use super::spiral::Spiral;
use super::wall_follow::{FOLLOW_STEPS, WallFollow};
use super::{ActionSet, BehaviourType, Rule, StrategyInfo};
use crate::world::{Action, Perception};

pub static ROOMBA: StrategyInfo = StrategyInfo {
    name: "roomba",
    title: "Roomba",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: None,
    build: |seed| ROOMBA.agent(Roomba::default(), seed),
};

/// Steps of random bouncing before the Roomba spirals again.
pub const BOUNCE_STEPS: u32 = 300;

/// The Roomba's mode, each one a strategy of the registry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoombaMode {
    /// `spiral`, until its first bump.
    Spiral,
    /// `wall_follow` (right hand), for [`FOLLOW_STEPS`] steps from the bump.
    Follow,
    /// `rnd_crash`, for [`BOUNCE_STEPS`] steps.
    Bounce,
}

/// Spiral until the first bump, follow the wall it bumped into for [`FOLLOW_STEPS`] steps, bounce
/// at random for [`BOUNCE_STEPS`] steps, then spiral again along its last move; round and round.
/// The durations are fixed, so the mode is a function of what was observed: following a trace
/// stays exact, and each mode's probabilities are its strategy's.
#[derive(Debug, Clone, Copy)]
pub struct Roomba {
    mode: RoombaMode,
    /// Steps done in the mode.
    steps: u32,
    spiral: Spiral,
    follow: WallFollow,
    bounce: RndCrash,
}

impl Default for Roomba {
    fn default() -> Self {
        Roomba {
            mode: RoombaMode::Spiral,
            steps: 0,
            spiral: Spiral::new(false),
            follow: WallFollow::seeking(Action::RIGHT),
            bounce: RndCrash::default(),
        }
    }
}

impl Roomba {
    pub fn mode(&self) -> RoombaMode {
        self.mode
    }

    /// The mode whose rule chooses the next step for perception `x`: the mode, except at the
    /// spiral's bump, which the wall follower's rule answers.
    pub fn acting(&self, x: Perception) -> RoombaMode {
        match self.mode {
            RoombaMode::Spiral if x.blocks(self.spiral.next_heading()) => RoombaMode::Follow,
            mode => mode,
        }
    }
}

impl Rule for Roomba {
    fn options(&self, x: Perception) -> ActionSet {
        match self.mode {
            RoombaMode::Spiral => {
                let h = self.spiral.next_heading();
                if x.blocks(h) {
                    // The bump: the wall follower takes over, as if it had sought along `h`.
                    WallFollow::seeking(h).options(x)
                } else {
                    ActionSet::only(h)
                }
            }
            RoombaMode::Follow => self.follow.options(x),
            RoombaMode::Bounce => self.bounce.options(x),
        }
    }

    fn update(&mut self, x: Perception, y: Action) {
        match self.mode {
            RoombaMode::Spiral => {
                let h = self.spiral.next_heading();
                if x.blocks(h) || y != h {
                    self.follow = WallFollow::seeking(h);
                    self.follow.update(x, y);
                    self.mode = RoombaMode::Follow;
                    self.steps = 1;
                } else {
                    self.spiral.update(x, y);
                }
            }
            RoombaMode::Follow => {
                self.follow.update(x, y);
                self.steps += 1;
                if self.steps >= FOLLOW_STEPS {
                    self.mode = RoombaMode::Bounce;
                    self.steps = 0;
                    self.bounce = RndCrash::after(y);
                }
            }
            RoombaMode::Bounce => {
                self.bounce.update(x, y);
                self.steps += 1;
                if self.steps >= BOUNCE_STEPS {
                    self.mode = RoombaMode::Spiral;
                    self.steps = 0;
                    let along = if y == Action::STAND { Action::RIGHT } else { y };
                    self.spiral = Spiral::along(false, along);
                }
            }
        }
    }

    fn reset(&mut self) {
        *self = Roomba::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::Strategy;
    use crate::world::RandomMapParams;

    /// On a random map the acting modes come in their order, spiral -> follow -> bounce -> spiral
    /// (a spiral blocked at once acts for no step), the follow and bounce modes lasting their fixed
    /// lengths.
    #[test]
    fn the_modes_appear_in_order_with_their_lengths() {
        let map = RandomMapParams::default().generate(4).unwrap();
        let mut agent = crate::agents::RuleAgent::new("roomba", true, Roomba::default(), 9);
        let mut rule = Roomba::default();
        let mut pos = map.start().unwrap();
        let mut modes: Vec<(RoombaMode, u32)> = Vec::new();
        for _ in 0..5000 {
            let x = map.perceive(pos);
            let acting = rule.acting(x);
            let y = agent.step(x);
            rule.update(x, y);
            pos = map.step(pos, y);
            match modes.last_mut() {
                Some((m, n)) if *m == acting => *n += 1,
                _ => modes.push((acting, 1)),
            }
        }
        use RoombaMode::{Bounce, Follow, Spiral};
        assert!(modes.len() >= 7, "{modes:?}");
        assert_eq!(modes[0].0, Spiral, "{modes:?}");
        for pair in modes.windows(2) {
            let allowed = matches!(
                (pair[0].0, pair[1].0),
                (Spiral, Follow) | (Follow, Bounce) | (Bounce, Spiral) | (Bounce, Follow)
            );
            assert!(allowed, "{pair:?} in {modes:?}");
        }
        for &(m, n) in &modes[..modes.len() - 1] {
            match m {
                Follow => assert_eq!(n, FOLLOW_STEPS, "{modes:?}"),
                Bounce => assert_eq!(n, BOUNCE_STEPS, "{modes:?}"),
                Spiral => assert!(n >= 1),
            }
        }
    }
}
