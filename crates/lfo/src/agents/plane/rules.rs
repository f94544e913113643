//! The continuous strategies' rules, one per strategy or twin pair, and their registry. Each rule's
//! words are in `docs/continuous.md`; what a rule does at a step depends only on its state and the
//! [`View`], and its update only on the view and the action taken.

use super::{ActionMask, PlaneRule, PlaneStrategyInfo, PlaneStrategyKind, Range, View};
use crate::agents::BehaviourType::{Planned, Reactive};
use crate::error::{Error, Result};
use crate::world::Action;
use crate::world::plane::PlaneActions;

/// ZigZag's sideways shift between lanes, in forward steps (3 of 0.25 cells by default: a lane a
/// little wider than the robot's 0.7-cell disc).
pub const LANE_STEPS: u32 = 3;
/// Wall Follow leaves its wall after this many steps on it.
pub const FOLLOW_STEPS: u32 = 300;
/// Roomba's wall-following mode lasts this many steps from the bump that starts it.
pub const ROOMBA_FOLLOW_STEPS: u32 = 250;
/// Roomba's bouncing mode lasts this many steps.
pub const ROOMBA_BOUNCE_STEPS: u32 = 500;
/// Spiral's turn at the end of each leg, in degrees (clockwise): a full turn is 24 legs.
const SPIRAL_TURN: u16 = 15;

/// The continuous strategies: the thesis's six first, in its order.
pub(super) static REGISTRY: &[PlaneStrategyKind] = &[
    PlaneStrategyKind(&WALK),
    PlaneStrategyKind(&RND_WALK),
    PlaneStrategyKind(&CRASH),
    PlaneStrategyKind(&RND_CRASH),
    PlaneStrategyKind(&ZIGZAG),
    PlaneStrategyKind(&RND_ZIGZAG),
    PlaneStrategyKind(&SPIRAL),
    PlaneStrategyKind(&RND_SPIRAL),
    PlaneStrategyKind(&WALL_FOLLOW),
    PlaneStrategyKind(&RND_WALL_FOLLOW),
    PlaneStrategyKind(&ROOMBA),
];

/// The rotations of an action set, by side, and the ones a rule names by angle.
#[derive(Debug, Clone, Copy)]
struct Turns {
    /// The number of angles: codes `1..=k` turn left, `k+1..=2k` right.
    k: u8,
    left: ActionMask,
    right: ActionMask,
}

impl Turns {
    fn new(actions: &PlaneActions) -> Turns {
        Turns {
            k: ((actions.count() - 2) / 2) as u8,
            left: ActionMask::of(actions.rotations_to(true)),
            right: ActionMask::of(actions.rotations_to(false)),
        }
    }

    fn is_left(self, y: Action) -> bool {
        (1..=self.k).contains(&y.code())
    }

    fn is_right(self, y: Action) -> bool {
        (self.k + 1..=2 * self.k).contains(&y.code())
    }

    fn is_rotation(self, y: Action) -> bool {
        self.is_left(y) || self.is_right(y)
    }

    fn all(self) -> ActionMask {
        ActionMask(self.left.0 | self.right.0)
    }
}

/// The left and right rotations by `degrees`, which `strategy` needs.
fn pair(actions: &PlaneActions, strategy: &str, degrees: u16) -> Result<(Action, Action)> {
    match (actions.left(degrees), actions.right(degrees)) {
        (Some(l), Some(r)) => Ok((l, r)),
        _ => Err(Error::Invalid(format!(
            "continuous strategy '{strategy}' rotates by {degrees} degrees; the actions are {}",
            actions.names().join(", ")
        ))),
    }
}

const FORWARD: Action = PlaneActions::FORWARD;

/// Walk: forward; when a bumper fires, rotate right by 90. Rnd Walk: a uniform rotation instead.
#[derive(Debug, Clone)]
pub struct Walk {
    on_bump: ActionMask,
}

impl PlaneRule for Walk {
    fn options(&self, v: View) -> ActionMask {
        if v.bumped() {
            self.on_bump
        } else {
            ActionMask::only(FORWARD)
        }
    }
    fn update(&mut self, _: View, _: Action) {}
    fn reset(&mut self) {}
}

static WALK: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "walk",
    title: "Walk",
    stochastic: false,
    behaviour: Reactive,
    twin: Some("rnd_walk"),
    build: |a, t, seed| {
        let on_bump = ActionMask::only(pair(a, "walk", 90)?.1);
        Ok(WALK.agent(Walk { on_bump }, t, seed))
    },
};

static RND_WALK: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "rnd_walk",
    title: "Rnd Walk",
    stochastic: true,
    behaviour: Reactive,
    twin: Some("walk"),
    build: |a, t, seed| {
        let on_bump = Turns::new(a).all();
        Ok(RND_WALK.agent(Walk { on_bump }, t, seed))
    },
};

/// Crash: forward; when bumped, it bounces off by 135 degrees in two rotations, 90 then 45, away
/// from the bumper that fired (bumped ahead, or on both sides, the way it last turned: right at
/// first). Its state is that side and whether the 45 is still to come.
#[derive(Debug, Clone)]
pub struct Crash {
    by90: (Action, Action),
    by45: (Action, Action),
    turns: Turns,
    last_left: bool,
    second_half: bool,
}

impl Crash {
    fn side(&self, pair: (Action, Action), left: bool) -> Action {
        if left { pair.0 } else { pair.1 }
    }
}

impl PlaneRule for Crash {
    fn options(&self, v: View) -> ActionMask {
        let b = v.bump;
        ActionMask::only(match (b.left, b.right) {
            _ if self.second_half && !v.bumped() => self.side(self.by45, self.last_left),
            _ if !v.bumped() => FORWARD,
            (true, false) => self.by90.1,
            (false, true) => self.by90.0,
            _ => self.side(self.by90, self.last_left),
        })
    }
    fn update(&mut self, v: View, y: Action) {
        if self.turns.is_rotation(y) {
            self.last_left = self.turns.is_left(y);
        }
        // The 45 follows a bump's 90; a new bump restarts the bounce.
        self.second_half = v.bumped() && self.turns.is_rotation(y);
    }
    fn reset(&mut self) {
        self.last_left = false;
        self.second_half = false;
    }
}

static CRASH: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "crash",
    title: "Crash",
    stochastic: false,
    behaviour: Planned,
    twin: Some("rnd_crash"),
    build: |a, t, seed| {
        let rule = Crash {
            by90: pair(a, "crash", 90)?,
            by45: pair(a, "crash", 45)?,
            turns: Turns::new(a),
            last_left: false,
            second_half: false,
        };
        Ok(CRASH.agent(rule, t, seed))
    },
};

/// Rnd Crash, the random bounce: forward; bumped on one side only, a uniform rotation (any angle)
/// away from it; bumped ahead or on both sides, any rotation.
#[derive(Debug, Clone)]
pub struct Bounce {
    turns: Turns,
}

impl PlaneRule for Bounce {
    fn options(&self, v: View) -> ActionMask {
        let b = v.bump;
        match (b.left, b.right) {
            _ if !v.bumped() => ActionMask::only(FORWARD),
            (true, false) => self.turns.right,
            (false, true) => self.turns.left,
            _ => self.turns.all(),
        }
    }
    fn update(&mut self, _: View, _: Action) {}
    fn reset(&mut self) {}
}

static RND_CRASH: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "rnd_crash",
    title: "Rnd Crash",
    stochastic: true,
    behaviour: Reactive,
    twin: Some("crash"),
    build: |a, t, seed| {
        let rule = Bounce {
            turns: Turns::new(a),
        };
        Ok(RND_CRASH.agent(rule, t, seed))
    },
};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lane {
    /// Forward along a lane until a bumper fires.
    Sweep,
    /// Shifting sideways to the next lane, this many steps done.
    Shift(u32),
}

/// ZigZag, the boustrophedon: sweep a lane forward until bumped; rotate 90 to `side`, shift
/// [`LANE_STEPS`] forward, rotate 90 to `side` again (now sweeping back), and flip `side`. A bump
/// during the shift cuts it short: the second rotation comes at once and `side` is kept, so that the
/// sweep turns back across the room. Rnd ZigZag draws the side of the first rotation at each lane's
/// end (left or right, 1/2 each) and keeps what it drew.
#[derive(Debug, Clone)]
pub struct ZigZag {
    left90: Action,
    right90: Action,
    turns: Turns,
    random: bool,
    side_left: bool,
    lane: Lane,
}

impl ZigZag {
    fn side90(&self) -> Action {
        if self.side_left {
            self.left90
        } else {
            self.right90
        }
    }
}

impl PlaneRule for ZigZag {
    fn options(&self, v: View) -> ActionMask {
        match self.lane {
            Lane::Sweep if !v.bumped() => ActionMask::only(FORWARD),
            Lane::Sweep if self.random => ActionMask::of([self.left90, self.right90]),
            Lane::Shift(n) if !v.bumped() && n < LANE_STEPS => ActionMask::only(FORWARD),
            _ => ActionMask::only(self.side90()),
        }
    }
    fn update(&mut self, v: View, y: Action) {
        let rotated = self.turns.is_rotation(y);
        match self.lane {
            Lane::Sweep if rotated => {
                self.side_left = self.turns.is_left(y);
                self.lane = Lane::Shift(0);
            }
            Lane::Sweep => {}
            Lane::Shift(_) if rotated => {
                if !v.bumped() {
                    self.side_left = !self.side_left;
                }
                self.lane = Lane::Sweep;
            }
            Lane::Shift(n) if y == FORWARD => self.lane = Lane::Shift(n + 1),
            Lane::Shift(_) => {}
        }
    }
    fn reset(&mut self) {
        self.side_left = false;
        self.lane = Lane::Sweep;
    }
}

fn zigzag(a: &PlaneActions, name: &str, random: bool) -> Result<ZigZag> {
    let (left90, right90) = pair(a, name, 90)?;
    Ok(ZigZag {
        left90,
        right90,
        turns: Turns::new(a),
        random,
        side_left: false,
        lane: Lane::Sweep,
    })
}

static ZIGZAG: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "zigzag",
    title: "ZigZag",
    stochastic: false,
    behaviour: Planned,
    twin: Some("rnd_zigzag"),
    build: |a, t, seed| Ok(ZIGZAG.agent(zigzag(a, "zigzag", false)?, t, seed)),
};

static RND_ZIGZAG: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "rnd_zigzag",
    title: "Rnd ZigZag",
    stochastic: true,
    behaviour: Planned,
    twin: Some("zigzag"),
    build: |a, t, seed| Ok(RND_ZIGZAG.agent(zigzag(a, "rnd_zigzag", true)?, t, seed)),
};

/// Spiral, with a growing radius: legs of `leg` forward steps, each followed by a 15-degree
/// rotation right; after a full turn (24 legs) the legs grow by one step, so the radius grows by
/// about `24 step / 2 pi` per turn. A bump restarts it (legs of one step) after turning back (180
/// degrees); Rnd Spiral restarts after a uniform rotation (any angle, either side).
#[derive(Debug, Clone)]
pub struct Spiral {
    on_bump: ActionMask,
    turn: Action,
    turns: Turns,
    leg: u32,
    on_leg: u32,
    legs_in_turn: u32,
}

impl PlaneRule for Spiral {
    fn options(&self, v: View) -> ActionMask {
        if v.bumped() {
            self.on_bump
        } else if self.on_leg < self.leg {
            ActionMask::only(FORWARD)
        } else {
            ActionMask::only(self.turn)
        }
    }
    fn update(&mut self, v: View, y: Action) {
        if v.bumped() || (self.turns.is_rotation(y) && y != self.turn) {
            self.reset();
        } else if y == FORWARD {
            self.on_leg += 1;
        } else if y == self.turn {
            self.on_leg = 0;
            self.legs_in_turn += 1;
            if self.legs_in_turn == u32::from(360 / SPIRAL_TURN) {
                self.legs_in_turn = 0;
                self.leg += 1;
            }
        }
    }
    fn reset(&mut self) {
        self.leg = 1;
        self.on_leg = 0;
        self.legs_in_turn = 0;
    }
}

fn spiral(a: &PlaneActions, name: &str, random: bool) -> Result<Spiral> {
    let turn = pair(a, name, SPIRAL_TURN)?.1;
    let on_bump = if random {
        Turns::new(a).all()
    } else {
        ActionMask::only(pair(a, name, 180)?.0)
    };
    Ok(Spiral {
        on_bump,
        turn,
        turns: Turns::new(a),
        leg: 1,
        on_leg: 0,
        legs_in_turn: 0,
    })
}

static SPIRAL: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "spiral",
    title: "Spiral",
    stochastic: false,
    behaviour: Planned,
    twin: Some("rnd_spiral"),
    build: |a, t, seed| Ok(SPIRAL.agent(spiral(a, "spiral", false)?, t, seed)),
};

static RND_SPIRAL: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "rnd_spiral",
    title: "Rnd Spiral",
    stochastic: true,
    behaviour: Planned,
    twin: Some("spiral"),
    build: |a, t, seed| Ok(RND_SPIRAL.agent(spiral(a, "rnd_spiral", true)?, t, seed)),
};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Follow {
    /// Forward until a bumper fires.
    Seek,
    /// On a wall, this many steps done.
    On(u32),
}

/// What Wall Follow does at a step on the wall, by its state and view (one decision for acting and
/// for the update, so that the two always agree).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Move {
    /// Long enough on this wall, or lost it: rotate 90 away and seek.
    Leave,
    /// Bumped: rotate 45 away.
    Away,
    Forward,
    /// Drifting off the wall (hand ray `mid`): rotate 15 towards it.
    Closer,
    /// The wall is gone (hand ray `far`), the robot past its end: rotate 90 towards it.
    Around,
}

/// Steps forward past a lost wall before turning round its end: a little more than the robot's
/// radius at the default step.
pub const PASS_STEPS: u32 = 2;
/// Turns round a lost wall without finding it before Wall Follow gives it up.
pub const LOST_TURNS: u32 = 4;

/// Wall Follow, by a range ray: seek forward until bumped, rotate 90 away from the hand (the wall
/// is then on the hand's side) and follow it. On the wall, in order: after [`FOLLOW_STEPS`], leave
/// (rotate 90 away, seek); bumped, rotate 45 away; hand ray `near`,
/// forward; `mid`, rotate 15 towards the hand unless it just rotated (then forward); `far`, go
/// forward [`PASS_STEPS`] past the wall's end, then rotate 90 towards the hand; after
/// [`LOST_TURNS`] such turns without the wall coming back, leave. The hand is right; Rnd Wall
/// Follow draws it when it finds a wall: the first rotation's side (1/2 each) puts the wall on the
/// other hand.
#[derive(Debug, Clone)]
pub struct WallFollow {
    /// Left then right, for 15, 45 and 90 degrees.
    by15: (Action, Action),
    by45: (Action, Action),
    by90: (Action, Action),
    turns: Turns,
    random: bool,
    hand_left: bool,
    mode: Follow,
    rotated: bool,
    /// Forward steps in a row with the hand's ray `far` (since the wall ended, or the last turn).
    ahead: u32,
    /// Turns round a lost wall since the hand ray last saw it.
    lost: u32,
    /// How long one wall is followed.
    limit: u32,
}

impl WallFollow {
    /// The rotation by one of the pairs towards the hand (`towards`) or away from it.
    fn side(&self, pair: (Action, Action), towards: bool) -> Action {
        if towards == self.hand_left {
            pair.0
        } else {
            pair.1
        }
    }

    fn hand(&self, v: View) -> Range {
        if self.hand_left { v.left } else { v.right }
    }

    /// The move on the wall, `n` steps into it.
    fn decide(&self, v: View, n: u32) -> Move {
        if n >= self.limit {
            return Move::Leave;
        }
        if v.bumped() {
            return Move::Away;
        }
        match self.hand(v) {
            Range::Near => Move::Forward,
            Range::Mid if self.rotated => Move::Forward,
            Range::Mid => Move::Closer,
            Range::Far if self.ahead < PASS_STEPS => Move::Forward,
            Range::Far if self.lost >= LOST_TURNS => Move::Leave,
            Range::Far => Move::Around,
        }
    }
}

impl PlaneRule for WallFollow {
    fn options(&self, v: View) -> ActionMask {
        let n = match self.mode {
            Follow::Seek if !v.bumped() => return ActionMask::only(FORWARD),
            Follow::Seek if self.random => return ActionMask::of([self.by90.0, self.by90.1]),
            Follow::Seek => return ActionMask::only(self.side(self.by90, false)),
            Follow::On(n) => n,
        };
        ActionMask::only(match self.decide(v, n) {
            Move::Leave => self.side(self.by90, false),
            Move::Away => self.side(self.by45, false),
            Move::Forward => FORWARD,
            Move::Closer => self.side(self.by15, true),
            Move::Around => self.side(self.by90, true),
        })
    }
    fn update(&mut self, v: View, y: Action) {
        let rotated = self.turns.is_rotation(y);
        match self.mode {
            Follow::Seek if rotated => {
                if self.random {
                    // A right turn puts the wall on the left.
                    self.hand_left = self.turns.is_right(y);
                }
                self.mode = Follow::On(0);
                self.lost = 0;
            }
            Follow::Seek => {}
            Follow::On(n) => {
                let decided = self.decide(v, n);
                self.mode = if decided == Move::Leave {
                    Follow::Seek
                } else {
                    Follow::On(n + 1)
                };
                if self.hand(v) != Range::Far {
                    self.lost = 0;
                } else if decided == Move::Around {
                    self.lost += 1;
                }
            }
        }
        self.rotated = rotated;
        self.ahead = if rotated || self.hand(v) != Range::Far {
            0
        } else {
            self.ahead + u32::from(y == FORWARD)
        };
    }
    fn reset(&mut self) {
        self.hand_left = false;
        self.mode = Follow::Seek;
        self.rotated = false;
        self.ahead = 0;
        self.lost = 0;
    }
}

fn wall_follow(a: &PlaneActions, name: &str, random: bool) -> Result<WallFollow> {
    Ok(WallFollow {
        by15: pair(a, name, 15)?,
        by45: pair(a, name, 45)?,
        by90: pair(a, name, 90)?,
        turns: Turns::new(a),
        random,
        hand_left: false,
        mode: Follow::Seek,
        rotated: false,
        ahead: 0,
        lost: 0,
        limit: FOLLOW_STEPS,
    })
}

static WALL_FOLLOW: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "wall_follow",
    title: "Wall Follow",
    stochastic: false,
    behaviour: Planned,
    twin: Some("rnd_wall_follow"),
    build: |a, t, seed| Ok(WALL_FOLLOW.agent(wall_follow(a, "wall_follow", false)?, t, seed)),
};

static RND_WALL_FOLLOW: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "rnd_wall_follow",
    title: "Rnd Wall Follow",
    stochastic: true,
    behaviour: Planned,
    twin: Some("wall_follow"),
    build: |a, t, seed| {
        let rule = wall_follow(a, "rnd_wall_follow", true)?;
        Ok(RND_WALL_FOLLOW.agent(rule, t, seed))
    },
};

/// Roomba's modes, in the order it runs them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoombaMode {
    Spiral,
    Follow,
    Bounce,
}

/// Roomba, the composite: Spiral until the first bump; that step and the next ones, Wall Follow
/// (right hand, seeking from the bump) for [`ROOMBA_FOLLOW_STEPS`]; then Rnd Crash's bounce for
/// [`ROOMBA_BOUNCE_STEPS`]; then a new spiral. Each mode's rule starts fresh when it takes over.
#[derive(Debug, Clone)]
pub struct Roomba {
    spiral: Spiral,
    follow: WallFollow,
    bounce: Bounce,
    mode: RoombaMode,
    steps: u32,
}

impl Roomba {
    /// The mode whose rule picks the action for view `v`.
    pub fn acting(&self, v: View) -> RoombaMode {
        match self.mode {
            RoombaMode::Spiral if v.bumped() => RoombaMode::Follow,
            RoombaMode::Follow if self.steps >= ROOMBA_FOLLOW_STEPS => RoombaMode::Bounce,
            RoombaMode::Bounce if self.steps >= ROOMBA_BOUNCE_STEPS => RoombaMode::Spiral,
            m => m,
        }
    }

    /// The rules as they act for view `v`: a mode taking over starts fresh.
    fn entering(&self, v: View) -> Roomba {
        let mut next = self.clone();
        let m = self.acting(v);
        if m != self.mode {
            next.mode = m;
            next.steps = 0;
            match m {
                RoombaMode::Spiral => next.spiral.reset(),
                RoombaMode::Follow => next.follow.reset(),
                RoombaMode::Bounce => next.bounce.reset(),
            }
        }
        next
    }
}

impl PlaneRule for Roomba {
    fn options(&self, v: View) -> ActionMask {
        let now = self.entering(v);
        match now.mode {
            RoombaMode::Spiral => now.spiral.options(v),
            RoombaMode::Follow => now.follow.options(v),
            RoombaMode::Bounce => now.bounce.options(v),
        }
    }
    fn update(&mut self, v: View, y: Action) {
        *self = self.entering(v);
        match self.mode {
            RoombaMode::Spiral => self.spiral.update(v, y),
            RoombaMode::Follow => self.follow.update(v, y),
            RoombaMode::Bounce => self.bounce.update(v, y),
        }
        self.steps += 1;
    }
    fn reset(&mut self) {
        self.spiral.reset();
        self.follow.reset();
        self.bounce.reset();
        self.mode = RoombaMode::Spiral;
        self.steps = 0;
    }
}

static ROOMBA: PlaneStrategyInfo = PlaneStrategyInfo {
    name: "roomba",
    title: "Roomba",
    stochastic: true,
    behaviour: Planned,
    twin: None,
    build: |a, t, seed| {
        let rule = Roomba {
            spiral: spiral(a, "roomba", false)?,
            follow: wall_follow(a, "roomba", false)?,
            bounce: Bounce {
                turns: Turns::new(a),
            },
            mode: RoombaMode::Spiral,
            steps: 0,
        };
        Ok(ROOMBA.agent(rule, t, seed))
    },
};
