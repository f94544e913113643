//! Strategies with hidden state written only in tests, to check that what the learners gain on the
//! thesis's six generalises (issue 10: "keep a few strategies of your own, written only in tests").
//!
//! Each comes as a deterministic strategy and a random twin that differs from it only at its
//! decision points: there the twin picks uniformly among the choices (the deterministic pick among
//! them), elsewhere both do the same. The state update reads only the observed `(x, y)`, so either
//! twin follows any trace, and the random twin follows the deterministic one's with probability > 0.
//!
//! - Wall follower: seeks a wall straight ahead, then follows it with a hand (the wall on that
//!   side), and leaves it after [`WALL_LEAVE`] steps. Hidden: heading, hand, steps on the wall. The
//!   deterministic one alternates hands from wall to wall; the twin picks the turn at a new wall.
//! - Lawn mower: horizontal boustrophedon. Hidden: the row direction and the vertical advance
//!   direction. The deterministic one keeps its advance until it is blocked; the twin picks up or
//!   down at every row end.
//! - Square spiral: outward legs of 1, 1, 2, 2, 3, 3, ... steps turning left, restarting after legs of
//!   [`SPIRAL_MAX_LEG`]. Hidden: heading, leg length, steps into the leg, legs at this length. At an
//!   obstacle the deterministic one turns left (else right); the twin picks among the free turns.
//! - Sticky walk: keeps its last direction with probability [`STICKY_P`], else a uniform free move;
//!   its twin is the uniform random walk over the free moves (`p = 0`). Not a uniform choice among a
//!   set, so it is its own [`Strategy`] rather than a [`Rule`], with the same exact probabilities
//!   and trace following.

use lfo::agents::{
    ActionDist, ActionSet, BehaviourType, Rule, Strategy, StrategyInfo, StrategyKind,
};
use lfo::world::{Action, Perception};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Steps a wall follower stays on one wall before it leaves it.
pub const WALL_LEAVE: u32 = 30;
/// The longest leg of the spiral before it starts again with a leg of 1.
pub const SPIRAL_MAX_LEG: u32 = 9;
/// The sticky walk's probability of keeping its last direction (on top of its share of the
/// uniform draw) when that direction is free.
pub const STICKY_P: f64 = 0.75;

/// The move a quarter turn anticlockwise (to the left) of `a`; `stand` stays.
pub fn left_of(a: Action) -> Action {
    match a {
        Action::UP => Action::LEFT,
        Action::LEFT => Action::DOWN,
        Action::DOWN => Action::RIGHT,
        Action::RIGHT => Action::UP,
        other => other,
    }
}

/// The move a quarter turn clockwise (to the right) of `a`; `stand` stays.
pub fn right_of(a: Action) -> Action {
    left_of(a).opposite()
}

/// Which side of the wall follower the wall is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hand {
    Left,
    Right,
}

impl Hand {
    pub fn other(self) -> Hand {
        match self {
            Hand::Left => Hand::Right,
            Hand::Right => Hand::Left,
        }
    }

    /// The direction on this side of `heading`.
    pub fn side(self, heading: Action) -> Action {
        match self {
            Hand::Left => left_of(heading),
            Hand::Right => right_of(heading),
        }
    }
}

/// What the wall follower is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallMode {
    /// Going straight until something blocks the way.
    Seek,
    /// Keeping a wall on `hand`: `steps` on this wall so far, `lost` the turns towards the hand in
    /// a row (two mean there is no wall: open space).
    Follow { hand: Hand, steps: u32, lost: u32 },
}

#[derive(Debug, Clone)]
pub struct WallFollower {
    random: bool,
    heading: Action,
    mode: WallMode,
    /// The hand the deterministic follower takes at the next wall (it alternates).
    next_hand: Hand,
}

impl WallFollower {
    pub fn new(random: bool) -> Self {
        WallFollower {
            random,
            heading: Action::RIGHT,
            mode: WallMode::Seek,
            next_hand: Hand::Right,
        }
    }

    pub fn mode(&self) -> WallMode {
        self.mode
    }

    pub fn heading(&self) -> Action {
        self.heading
    }

    /// The hand the deterministic follower takes at the next wall where both turns are free.
    pub fn next_hand(&self) -> Hand {
        self.next_hand
    }
}

impl Rule for WallFollower {
    fn options(&self, x: Perception) -> ActionSet {
        let h = self.heading;
        match self.mode {
            WallMode::Seek if !x.blocks(h) => ActionSet::only(h),
            WallMode::Seek => {
                let turns = [left_of(h), right_of(h)];
                let free = turns
                    .into_iter()
                    .filter(|&a| !x.blocks(a))
                    .fold(ActionSet::EMPTY, ActionSet::with);
                if free.is_empty() {
                    ActionSet::first_free(x, &[h.opposite()])
                } else if self.random {
                    free
                } else {
                    // The wall ahead goes to the hand's side: turn away from the hand.
                    let away = self.next_hand.other().side(h);
                    ActionSet::first_free(x, &[away, away.opposite()])
                }
            }
            WallMode::Follow { hand, .. } => {
                let side = hand.side(h);
                ActionSet::first_free(x, &[side, h, side.opposite(), h.opposite()])
            }
        }
    }

    fn update(&mut self, _: Perception, y: Action) {
        if y == Action::STAND {
            return;
        }
        let h = self.heading;
        self.heading = y;
        match self.mode {
            WallMode::Seek if y == h => {}
            WallMode::Seek => {
                // Turning left puts the wall ahead on the right, and the other way round.
                let hand = if y == left_of(h) {
                    Hand::Right
                } else if y == right_of(h) {
                    Hand::Left
                } else {
                    self.next_hand
                };
                self.next_hand = hand.other();
                self.mode = WallMode::Follow {
                    hand,
                    steps: 1,
                    lost: 0,
                };
            }
            WallMode::Follow { hand, steps, lost } => {
                let lost = if y == hand.side(h) { lost + 1 } else { 0 };
                let steps = steps + 1;
                self.mode = if lost >= 2 {
                    WallMode::Seek
                } else if steps >= WALL_LEAVE {
                    self.heading = hand.other().side(y);
                    WallMode::Seek
                } else {
                    WallMode::Follow { hand, steps, lost }
                };
            }
        }
    }

    fn reset(&mut self) {
        *self = WallFollower::new(self.random);
    }
}

#[derive(Debug, Clone)]
pub struct LawnMower {
    random: bool,
    /// The way the current row is mown.
    row: Action,
    /// The way to the next row.
    advance: Action,
}

impl LawnMower {
    pub fn new(random: bool) -> Self {
        LawnMower {
            random,
            row: Action::RIGHT,
            advance: Action::DOWN,
        }
    }

    /// The hidden state: `(row, advance)`.
    pub fn state(&self) -> (Action, Action) {
        (self.row, self.advance)
    }
}

impl Rule for LawnMower {
    fn options(&self, x: Perception) -> ActionSet {
        if !x.blocks(self.row) {
            return ActionSet::only(self.row);
        }
        // A row end: the decision point.
        let (v, back) = (self.advance, self.advance.opposite());
        if self.random {
            let free = [v, back]
                .into_iter()
                .filter(|&a| !x.blocks(a))
                .fold(ActionSet::EMPTY, ActionSet::with);
            if !free.is_empty() {
                return free;
            }
        }
        ActionSet::first_free(x, &[v, back, self.row.opposite()])
    }

    fn update(&mut self, _: Perception, y: Action) {
        if y == Action::STAND || y == self.row {
            return;
        }
        if y.is_vertical() {
            self.advance = y;
        }
        self.row = self.row.opposite();
    }

    fn reset(&mut self) {
        *self = LawnMower::new(self.random);
    }
}

#[derive(Debug, Clone)]
pub struct Spiral {
    random: bool,
    heading: Action,
    /// The length of the current leg, the steps taken into it, and the legs done at this length.
    leg: u32,
    into_leg: u32,
    legs_at_length: u32,
}

impl Spiral {
    pub fn new(random: bool) -> Self {
        Spiral {
            random,
            heading: Action::UP,
            leg: 1,
            into_leg: 0,
            legs_at_length: 0,
        }
    }
}

impl Rule for Spiral {
    fn options(&self, x: Perception) -> ActionSet {
        let h = self.heading;
        let wanted = if self.into_leg < self.leg {
            h
        } else {
            left_of(h)
        };
        if !x.blocks(wanted) {
            return ActionSet::only(wanted);
        }
        // Blocked: the decision point.
        let turns = [left_of(h), right_of(h)];
        if self.random {
            let free = turns
                .into_iter()
                .filter(|&a| !x.blocks(a))
                .fold(ActionSet::EMPTY, ActionSet::with);
            if !free.is_empty() {
                return free;
            }
        }
        ActionSet::first_free(x, &[turns[0], turns[1], h.opposite()])
    }

    fn update(&mut self, _: Perception, y: Action) {
        if y == Action::STAND {
            return;
        }
        if y == self.heading {
            self.into_leg += 1;
            return;
        }
        // A turn starts the next leg, with this step its first.
        self.heading = y;
        self.into_leg = 1;
        self.legs_at_length += 1;
        if self.legs_at_length == 2 {
            self.legs_at_length = 0;
            self.leg = if self.leg == SPIRAL_MAX_LEG {
                1
            } else {
                self.leg + 1
            };
        }
    }

    fn reset(&mut self) {
        *self = Spiral::new(self.random);
    }
}

/// A random walk that keeps its last direction with probability `p` (plus its share of the uniform
/// draw) when it is free, else draws uniformly among the free moves; `stand` when boxed in.
#[derive(Debug, Clone)]
pub struct StickyWalk {
    name: &'static str,
    p: f64,
    last: Action,
    rng: ChaCha8Rng,
}

impl StickyWalk {
    pub fn new(name: &'static str, p: f64, seed: u64) -> Self {
        StickyWalk {
            name,
            p,
            last: Action::STAND,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Strategy for StickyWalk {
    fn name(&self) -> &str {
        self.name
    }

    fn reset(&mut self, seed: u64) {
        self.last = Action::STAND;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn step(&mut self, x: Perception) -> Action {
        let d = self.action_probs(x);
        let mut u: f64 = self.rng.random();
        let mut y = Action::STAND;
        for a in Action::GRID {
            let p = d[a.index()];
            if p > 0.0 {
                y = a;
                if u < p {
                    break;
                }
                u -= p;
            }
        }
        self.observe(x, y);
        y
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        let free = ActionSet::free_moves(x);
        let mut d = free.uniform();
        if self.last != Action::STAND && free.contains(self.last) {
            for p in &mut d {
                *p *= 1.0 - self.p;
            }
            d[self.last.index()] += self.p;
        }
        d
    }

    fn observe(&mut self, _: Perception, y: Action) {
        if y != Action::STAND {
            self.last = y;
        }
    }

    fn is_stochastic(&self) -> bool {
        true
    }
}

pub static WALL_FOLLOWER: StrategyInfo = StrategyInfo {
    name: "wall_follower",
    title: "Wall Follower",
    stochastic: false,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&RND_WALL_FOLLOWER)),
    build: |seed| WALL_FOLLOWER.agent(WallFollower::new(false), seed),
};

pub static RND_WALL_FOLLOWER: StrategyInfo = StrategyInfo {
    name: "rnd_wall_follower",
    title: "Rnd Wall Follower",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&WALL_FOLLOWER)),
    build: |seed| RND_WALL_FOLLOWER.agent(WallFollower::new(true), seed),
};

pub static LAWN_MOWER: StrategyInfo = StrategyInfo {
    name: "lawn_mower",
    title: "Lawn Mower",
    stochastic: false,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&RND_LAWN_MOWER)),
    build: |seed| LAWN_MOWER.agent(LawnMower::new(false), seed),
};

pub static RND_LAWN_MOWER: StrategyInfo = StrategyInfo {
    name: "rnd_lawn_mower",
    title: "Rnd Lawn Mower",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&LAWN_MOWER)),
    build: |seed| RND_LAWN_MOWER.agent(LawnMower::new(true), seed),
};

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

pub static STICKY_WALK: StrategyInfo = StrategyInfo {
    name: "sticky_walk",
    title: "Sticky Walk",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: Some(StrategyKind::new(&UNIFORM_WALK)),
    build: |seed| Box::new(StickyWalk::new(STICKY_WALK.name, STICKY_P, seed)),
};

pub static UNIFORM_WALK: StrategyInfo = StrategyInfo {
    name: "uniform_walk",
    title: "Uniform Walk",
    stochastic: true,
    behaviour: BehaviourType::Reactive,
    twin: Some(StrategyKind::new(&STICKY_WALK)),
    build: |seed| Box::new(StickyWalk::new(UNIFORM_WALK.name, 0.0, seed)),
};

/// Every strategy of this module, each deterministic one followed by its random twin (the sticky
/// walk by the uniform one).
pub fn own_strategies() -> Vec<StrategyKind> {
    [
        &WALL_FOLLOWER,
        &RND_WALL_FOLLOWER,
        &LAWN_MOWER,
        &RND_LAWN_MOWER,
        &SPIRAL,
        &RND_SPIRAL,
        &STICKY_WALK,
        &UNIFORM_WALK,
    ]
    .into_iter()
    .map(StrategyKind::new)
    .collect()
}
