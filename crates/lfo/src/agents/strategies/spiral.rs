//! Spiral and Rnd Spiral: the Roomba's outward square spiral (the thesis's future work), restarted
//! wherever it is blocked.

use super::rule::{clockwise, counter_clockwise};
use super::{ActionSet, BehaviourType, Rule, StrategyInfo, StrategyKind};
use crate::world::{Action, Perception};

pub static SPIRAL: StrategyInfo = StrategyInfo {
    name: "spiral",
    title: "Spiral",
    stochastic: false,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&RND_SPIRAL)),
    build: |seed| SPIRAL.agent(Spiral::new(false), seed),
};

pub static RND_SPIRAL: StrategyInfo = StrategyInfo {
    name: "rnd_spiral",
    title: "Rnd Spiral",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&SPIRAL)),
    build: |seed| RND_SPIRAL.agent(Spiral::new(true), seed),
};

/// The outward square spiral: legs of lengths 1, 1, 2, 2, 3, 3, ..., turning clockwise after each.
///
/// The hidden state is the heading, the leg's number and the steps done on it. When the next step
/// of the spiral is blocked, a new spiral starts from where the robot stands: Spiral along the
/// first free of its heading and the turns clockwise from it (the blocked move left out: a blocked
/// turn goes straight on, a blocked leg turns clockwise), Rnd Spiral along a free move drawn
/// uniformly (its one coin). The step taken is the new spiral's first leg (length 1).
#[derive(Debug, Clone, Copy)]
pub struct Spiral {
    random: bool,
    heading: Action,
    /// The leg being walked, from 0; leg `k` is `k / 2 + 1` steps long.
    leg: u32,
    /// Steps done on the leg.
    done: u32,
}

impl Spiral {
    /// A spiral whose first leg goes right.
    pub fn new(random: bool) -> Spiral {
        Spiral::along(random, Action::RIGHT)
    }

    /// A spiral about to walk its first leg along `heading`.
    pub fn along(random: bool, heading: Action) -> Spiral {
        Spiral {
            random,
            heading,
            leg: 0,
            done: 0,
        }
    }

    fn leg_length(leg: u32) -> u32 {
        leg / 2 + 1
    }

    /// The move the spiral makes next when it is free: along the leg, or the clockwise turn at its
    /// end.
    #[inline]
    pub fn next_heading(&self) -> Action {
        if self.done >= Spiral::leg_length(self.leg) {
            clockwise(self.heading)
        } else {
            self.heading
        }
    }
}

impl Rule for Spiral {
    fn options(&self, x: Perception) -> ActionSet {
        let h = self.next_heading();
        if !x.blocks(h) {
            ActionSet::only(h)
        } else if self.random {
            ActionSet::free_moves(x)
        } else {
            // Straight on first when it was the turn that was blocked, so that a corridor is
            // followed rather than paced.
            let a = self.heading;
            let (a2, a3) = (clockwise(clockwise(a)), counter_clockwise(a));
            let first = if h == a { clockwise(a) } else { a };
            ActionSet::first_free(x, &[first, a2, a3])
        }
    }

    fn update(&mut self, x: Perception, y: Action) {
        if y == Action::STAND {
            return;
        }
        let h = self.next_heading();
        if y == h && !x.blocks(h) {
            if self.done >= Spiral::leg_length(self.leg) {
                self.leg += 1;
                self.done = 0;
            }
            self.heading = h;
            self.done += 1;
        } else {
            // Blocked (or someone else's trace turned): a new spiral, its first step taken.
            *self = Spiral {
                done: 1,
                ..Spiral::along(self.random, y)
            };
        }
    }

    fn reset(&mut self) {
        *self = Spiral::new(self.random);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Map, Pos};

    /// The lengths of the runs of equal moves.
    fn runs(moves: &[Action]) -> Vec<(Action, usize)> {
        let mut out: Vec<(Action, usize)> = Vec::new();
        for &a in moves {
            match out.last_mut() {
                Some((b, n)) if *b == a => *n += 1,
                _ => out.push((a, 1)),
            }
        }
        out
    }

    #[test]
    fn legs_grow_one_one_two_two_on_an_empty_map() {
        let map = Map::walled("big", 41, 41).unwrap();
        let mut rule = Spiral::new(false);
        let mut pos = Pos::new(20, 20);
        let mut moves = Vec::new();
        // Legs 1..=36 of lengths 1,1,2,2,...,18,18 fill 342 steps and stay inside the walls.
        for _ in 0..342 {
            let x = map.perceive(pos);
            let y = rule.options(x).nth(0);
            rule.update(x, y);
            pos = map.step(pos, y);
            moves.push(y);
        }
        let got = runs(&moves);
        let order = [Action::RIGHT, Action::DOWN, Action::LEFT, Action::UP];
        assert_eq!(got.len(), 36, "{got:?}");
        for (k, &(a, n)) in got.iter().enumerate() {
            assert_eq!(a, order[k % 4], "leg {k}");
            assert_eq!(n, k / 2 + 1, "leg {k}");
        }
    }

    #[test]
    fn a_blocked_leg_restarts_the_spiral_where_it_stands() {
        let x = |code| Perception::from_code(code).unwrap();
        let mut s = Spiral::new(false);
        s.update(x(0), Action::RIGHT);
        s.update(x(0), Action::DOWN);
        // leg 2 turns left; left is blocked: straight on (down) starts a new spiral
        assert_eq!(s.next_heading(), Action::LEFT);
        assert_eq!(s.options(x(2)), ActionSet::only(Action::DOWN));
        s.update(x(2), Action::DOWN);
        assert_eq!((s.heading, s.leg, s.done), (Action::DOWN, 0, 1));
        // the new spiral's next leg turns clockwise after one step
        assert_eq!(s.options(x(0)), ActionSet::only(Action::LEFT));
        // a blocked leg (down, mid-leg) turns clockwise: left blocked too, so up (back), then right
        let mut t = Spiral::along(false, Action::DOWN);
        t.leg = 4;
        t.done = 1;
        assert_eq!(t.next_heading(), Action::DOWN);
        assert_eq!(t.options(x(4 + 2)), ActionSet::only(Action::UP));
        assert_eq!(t.options(x(8 + 4 + 2)), ActionSet::only(Action::RIGHT));
        // Rnd Spiral draws the restart among the free moves
        let r = Spiral::along(true, Action::LEFT);
        assert_eq!(
            r.options(x(2 + 8)),
            ActionSet::only(Action::DOWN).with(Action::RIGHT)
        );
    }
}
