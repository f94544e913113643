//! Wall Follow and Rnd Wall Follow: seek a wall, keep it on one hand for a while, leave it.

use super::rule::{clockwise, counter_clockwise};
use super::{ActionSet, BehaviourType, Rule, StrategyInfo, StrategyKind};
use crate::world::{Action, Perception};

pub static WALL_FOLLOW: StrategyInfo = StrategyInfo {
    name: "wall_follow",
    title: "Wall Follow",
    stochastic: false,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&RND_WALL_FOLLOW)),
    build: |seed| WALL_FOLLOW.agent(WallFollow::new(Hand::Right, false), seed),
};

pub static RND_WALL_FOLLOW: StrategyInfo = StrategyInfo {
    name: "rnd_wall_follow",
    title: "Rnd Wall Follow",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&WALL_FOLLOW)),
    build: |seed| RND_WALL_FOLLOW.agent(WallFollow::new(Hand::Right, true), seed),
};

/// Steps a follower keeps one wall before it leaves it: a room of the thesis's maps is about 200
/// cells round, so it follows a good part of a wall but never circles a pillar for ever.
pub const FOLLOW_STEPS: u32 = 100;

/// The hand that keeps touching the wall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hand {
    Left,
    Right,
}

impl Hand {
    /// The move towards the hand's side of heading `h`.
    #[inline]
    fn side(self, h: Action) -> Action {
        match self {
            Hand::Right => clockwise(h),
            Hand::Left => counter_clockwise(h),
        }
    }

    /// The move away from the hand's side of heading `h`.
    #[inline]
    fn away(self, h: Action) -> Action {
        self.side(h).opposite()
    }
}

/// What the follower is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Going straight along `heading` until a wall blocks it.
    Seek,
    /// Keeping the wall on the hand, for [`FOLLOW_STEPS`] steps.
    Follow,
}

/// The wall follower.
///
/// State: the mode, the heading (the last move), the hand, the steps done on this wall, and whether
/// the last step had the wall on the hand's side of the cell it left.
/// - Seek: move along the heading while it is free (the start heads right). Blocked, the wall is
///   ahead: turn so that it is on the hand, i.e. follow as if heading away from the hand's side.
/// - Follow: the hand rule, the first free of: the hand's side, straight on, away from the hand,
///   back. It keeps an obstacle on the hand side or diagonally behind it after every step (a test
///   checks it on random maps). After [`FOLLOW_STEPS`] steps the follower leaves: it seeks again,
///   heading away from the wall. With nothing on the hand's side of its cell nor of the one it
///   left, the wall is lost and it seeks again along its heading: its own steps never lose the
///   wall, but steps another behaviour made while it observed (a schedule's) can.
///
/// Rnd Wall Follow's coin is the hand: when seeking finds a wall, it turns left or right (each with
/// probability 1/2 when both are free) and keeps the wall on the hand that turn puts it on. The
/// turn taken names the hand, so following its trace stays exact.
#[derive(Debug, Clone, Copy)]
pub struct WallFollow {
    random: bool,
    hand: Hand,
    mode: Mode,
    heading: Action,
    steps: u32,
    /// Whether the last step, taken while following, had an obstacle on the hand's side of the
    /// cell it left (the wall diagonally behind the hand).
    touching: bool,
}

impl WallFollow {
    pub fn new(hand: Hand, random: bool) -> WallFollow {
        WallFollow {
            random,
            hand,
            mode: Mode::Seek,
            heading: Action::RIGHT,
            steps: 0,
            touching: false,
        }
    }

    /// A deterministic follower seeking along `heading` with the wall on the right (the Roomba's
    /// follow mode starts so at its bump).
    pub fn seeking(heading: Action) -> WallFollow {
        WallFollow {
            heading,
            ..WallFollow::new(Hand::Right, false)
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The mode the follower acts in at perception `x`: following, it has lost its wall when
    /// nothing is on the hand's side of the cell it stands on nor of the one it left, and seeks
    /// again along its heading. Its own steps never lose the wall (a test checks it); the steps of
    /// a trace it follows but did not make can, and without this it would circle in open floor.
    #[inline]
    fn acting(&self, x: Perception) -> Mode {
        match self.mode {
            Mode::Follow if !self.touching && !x.blocks(self.hand.side(self.heading)) => Mode::Seek,
            m => m,
        }
    }

    /// The hand rule from heading `h`.
    #[inline]
    fn follow(&self, x: Perception, h: Action) -> ActionSet {
        let hand = self.hand;
        ActionSet::first_free(x, &[hand.side(h), h, hand.away(h), h.opposite()])
    }
}

impl Rule for WallFollow {
    fn options(&self, x: Perception) -> ActionSet {
        let h = self.heading;
        match self.acting(x) {
            Mode::Follow => self.follow(x, h),
            Mode::Seek if !x.blocks(h) => ActionSet::only(h),
            Mode::Seek => {
                let turns = [counter_clockwise(h), clockwise(h)]
                    .into_iter()
                    .filter(|&a| !x.blocks(a))
                    .fold(ActionSet::EMPTY, ActionSet::with);
                if self.random && !turns.is_empty() {
                    turns
                } else {
                    // The wall ahead is on the hand's side of the heading away from it.
                    self.follow(x, self.hand.away(h))
                }
            }
        }
    }

    fn update(&mut self, x: Perception, y: Action) {
        if y == Action::STAND {
            return;
        }
        match self.acting(x) {
            Mode::Seek if !x.blocks(self.heading) => {
                self.mode = Mode::Seek;
                self.heading = y;
            }
            Mode::Seek => {
                if self.random {
                    if y == clockwise(self.heading) {
                        self.hand = Hand::Left;
                    } else if y == counter_clockwise(self.heading) {
                        self.hand = Hand::Right;
                    }
                }
                self.mode = Mode::Follow;
                self.heading = y;
                self.steps = 1;
                self.touching = x.blocks(self.hand.side(y));
            }
            Mode::Follow => {
                self.touching = x.blocks(self.hand.side(y));
                self.heading = y;
                self.steps += 1;
                if self.steps >= FOLLOW_STEPS {
                    self.mode = Mode::Seek;
                    self.heading = self.hand.away(y);
                    self.steps = 0;
                }
            }
        }
    }

    fn reset(&mut self) {
        *self = WallFollow::new(self.hand, self.random);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Map, Pos, RandomMapParams};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn offset(p: Pos, a: Action) -> (isize, isize) {
        let (dr, dc) = a.delta();
        (p.row as isize + dr, p.col as isize + dc)
    }

    /// Runs each follower (both hands, both twins) for `steps` on 12 random maps of `params`,
    /// steps `t` with `observed(t)` made by a random walk while the follower only observes them,
    /// and checks that after each of the follower's own steps in follow mode an obstacle is on the
    /// hand's side of the robot or of the cell it came from (diagonally behind the hand). Returns
    /// the number of such steps.
    fn keeps_touching(
        params: RandomMapParams,
        steps: usize,
        observed: impl Fn(usize) -> bool,
    ) -> usize {
        let mut followed = 0;
        for seed in 0..12u64 {
            let map: Map = params.generate(seed).unwrap();
            for (hand, random) in [
                (Hand::Right, false),
                (Hand::Left, false),
                (Hand::Right, true),
            ] {
                let mut rule = WallFollow::new(hand, random);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let mut pos = map.start().unwrap();
                for t in 0..steps {
                    let x = map.perceive(pos);
                    let own = !observed(t);
                    let options = if own {
                        rule.options(x)
                    } else {
                        x.free_moves().fold(ActionSet::EMPTY, ActionSet::with)
                    };
                    let y = options.nth(rng.random_range(0..options.len()));
                    rule.update(x, y);
                    let from = pos;
                    pos = map.step(pos, y);
                    if own && rule.mode() == Mode::Follow {
                        followed += 1;
                        let side = rule.hand.side(y);
                        let (r, c) = offset(pos, side);
                        let (r0, c0) = offset(from, side);
                        assert!(
                            map.is_obstacle_at(r, c) || map.is_obstacle_at(r0, c0),
                            "map {seed}, {hand:?} hand: lost the wall at {pos:?} heading {y}, \
                             step {t}"
                        );
                    }
                }
            }
        }
        followed
    }

    #[test]
    fn the_hand_keeps_touching_an_obstacle_while_following() {
        let params = RandomMapParams {
            rects: 3,
            ..RandomMapParams::default()
        };
        let followed = keeps_touching(params, 3000, |_| false);
        assert!(followed > 12 * 3 * 1000, "followed only {followed} steps");
    }

    /// The same when another behaviour made some of the steps the follower observed (a schedule's
    /// earlier parts, or a trace it follows): it may have been following when the other behaviour
    /// walked it away from its wall, and must then seek again instead of circling in open floor.
    #[test]
    fn the_hand_keeps_touching_an_obstacle_after_another_behaviour_moved_it() {
        // Steps 0..40 of every 200 are the random walk's.
        let followed = keeps_touching(RandomMapParams::default(), 4000, |t| t % 200 < 40);
        assert!(followed > 12 * 3 * 1000, "followed only {followed} steps");
    }

    #[test]
    fn seeks_follows_and_leaves() {
        let x = |code| Perception::from_code(code).unwrap();
        let mut w = WallFollow::new(Hand::Right, false);
        assert_eq!(w.options(x(0)), ActionSet::only(Action::RIGHT));
        w.update(x(0), Action::RIGHT);
        // right blocked: turn left (up) so the wall is on the right hand
        assert_eq!(w.options(x(1)), ActionSet::only(Action::UP));
        w.update(x(1), Action::UP);
        assert_eq!((w.mode, w.steps), (Mode::Follow, 1));
        // the wall on the right continues: straight on; it ends: turn right round it
        assert_eq!(w.options(x(1)), ActionSet::only(Action::UP));
        assert_eq!(w.options(x(0)), ActionSet::only(Action::RIGHT));
        for _ in 1..FOLLOW_STEPS {
            w.update(x(1), Action::UP);
        }
        // leaving: seek away from the wall (left of up)
        assert_eq!((w.mode, w.heading), (Mode::Seek, Action::LEFT));
        // Rnd Wall Follow: blocked ahead, turning right puts the wall on the left hand
        let mut r = WallFollow::new(Hand::Right, true);
        r.update(x(0), Action::RIGHT);
        assert_eq!(
            r.options(x(1)),
            ActionSet::only(Action::UP).with(Action::DOWN)
        );
        r.update(x(1), Action::DOWN);
        assert_eq!((r.mode, r.hand), (Mode::Follow, Hand::Left));
        // the left hand's rule turns left first: heading down, left of it is right (the wall)
        assert_eq!(r.options(x(1)), ActionSet::only(Action::DOWN));
        // Lost: following up with the wall on the right, the wall ends (turn right round it, the
        // wall now diagonally behind), then nothing on the right nor behind it: seek straight on
        // instead of turning right again.
        let mut l = WallFollow::new(Hand::Right, false);
        l.update(x(0), Action::RIGHT);
        l.update(x(1), Action::UP);
        assert_eq!(l.options(x(0)), ActionSet::only(Action::RIGHT));
        l.update(x(0), Action::RIGHT);
        assert_eq!((l.mode, l.touching), (Mode::Follow, false));
        assert_eq!(l.options(x(0)), ActionSet::only(Action::RIGHT));
        l.update(x(0), Action::RIGHT);
        assert_eq!((l.mode, l.heading), (Mode::Seek, Action::RIGHT));
        // A wall on the hand's side keeps it following: down is blocked, so straight on.
        let mut k = WallFollow::new(Hand::Right, false);
        k.update(x(0), Action::RIGHT);
        k.update(x(1), Action::UP);
        k.update(x(0), Action::RIGHT);
        assert_eq!(k.options(x(0b0100)), ActionSet::only(Action::RIGHT));
        k.update(x(0b0100), Action::RIGHT);
        assert_eq!(k.mode, Mode::Follow);
        assert_eq!(k.options(x(0)), ActionSet::only(Action::DOWN));
    }
}
