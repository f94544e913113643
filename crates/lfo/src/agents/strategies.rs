//! The six strategies of the thesis (Section 4.2). The exact rules are in `docs/strategies.md`.
//!
//! Each strategy is a [`Rule`]: in a given internal state and perception it picks uniformly among a
//! small set of actions (one action for a deterministic strategy), then updates its state from the
//! action taken. Writing the random strategies this way makes "the probability of each action" exact
//! and lets a strategy follow someone else's trace: the state update only looks at `(x, y)`.

use super::{ActionDist, Strategy};
use crate::error::{Error, Result};
use crate::world::{Action, Perception};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt;
use std::str::FromStr;

/// `NTH[mask][n]`: the code of the `n`-th set bit of `mask` (for n < 4; masks of 5 bits).
const NTH: [[u8; 4]; 32] = {
    let mut t = [[0u8; 4]; 32];
    let mut mask = 0;
    while mask < 32 {
        let (mut bits, mut n) = (mask as u8, 0);
        while bits != 0 && n < 4 {
            t[mask][n] = bits.trailing_zeros() as u8;
            bits &= bits - 1;
            n += 1;
        }
        mask += 1;
    }
    t
};

/// `FREE_MOVES[x]`: the free moves of perception code `x`, computed once. The perception bits are
/// up=8, down=4, left=2, right=1; the action bits up=1, down=2, left=4, right=8, so reversing the
/// four bits maps blocked directions onto action bits. A table keeps the simulator's inner loop short.
const FREE_MOVES: [ActionSet; 16] = {
    let mut t = [ActionSet(0); 16];
    let mut x = 0;
    while x < 16 {
        let blocked = ((x as u8).reverse_bits() >> 4) & 0x0F;
        let free = !blocked & 0x0F;
        t[x] = if free == 0 {
            ActionSet(1 << 4)
        } else {
            ActionSet(free)
        };
        x += 1;
    }
    t
};

/// A set of actions, as a bit mask over action codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ActionSet(u8);

impl ActionSet {
    pub const EMPTY: ActionSet = ActionSet(0);

    pub fn only(a: Action) -> ActionSet {
        ActionSet(1 << a.code())
    }

    pub fn with(self, a: Action) -> ActionSet {
        ActionSet(self.0 | 1 << a.code())
    }

    pub fn contains(self, a: Action) -> bool {
        self.0 & 1 << a.code() != 0
    }

    #[inline]
    pub fn len(self) -> u32 {
        // A table: `count_ones` is no single instruction on the x86_64 baseline.
        const LEN: [u8; 32] = {
            let mut t = [0u8; 32];
            let mut m = 0;
            while m < 32 {
                t[m] = (m as u8).count_ones() as u8;
                m += 1;
            }
            t
        };
        u32::from(LEN[usize::from(self.0 & 31)])
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The free moves of a perception; `stand` alone when all four are blocked.
    #[inline]
    pub fn free_moves(x: Perception) -> ActionSet {
        FREE_MOVES[usize::from(x.code())]
    }

    /// The `n`-th action of the set in code order (`n < len()`).
    ///
    /// A table look-up: the random strategies call this every step with a random `n`, and a loop
    /// over the bits would mispredict its branch about every other time.
    #[inline]
    pub fn nth(self, n: u32) -> Action {
        debug_assert!(n < self.len());
        Action::ALL[usize::from(NTH[usize::from(self.0)][n as usize & 3])]
    }

    /// The uniform distribution over the set.
    pub fn uniform(self) -> ActionDist {
        let mut d = [0.0; Action::COUNT];
        let p = 1.0 / f64::from(self.len());
        for a in Action::ALL {
            if self.contains(a) {
                d[a.code() as usize] = p;
            }
        }
        d
    }
}

/// A strategy's decision rule: the actions it picks uniformly among, and its state update.
pub trait Rule: Clone + Send {
    /// The actions the strategy picks among, uniformly, for perception `x` in the current state.
    fn options(&self, x: Perception) -> ActionSet;
    /// The state update after step `(x, y)`.
    fn update(&mut self, x: Perception, y: Action);
    /// Back to the initial state.
    fn reset(&mut self);
}

/// A uniform integer in `0..n` from one 32-bit draw (Lemire's multiply-shift with rejection, so
/// exactly uniform). The simulator's hot path: cheaper than a general range sampler.
#[inline]
fn uniform_below(rng: &mut ChaCha8Rng, n: u32) -> u32 {
    let mut m = u64::from(rng.next_u32()) * u64::from(n);
    if (m as u32) < n {
        let threshold = n.wrapping_neg() % n;
        while (m as u32) < threshold {
            m = u64::from(rng.next_u32()) * u64::from(n);
        }
    }
    (m >> 32) as u32
}

/// A [`Rule`] with its own random stream: an agent.
#[derive(Debug, Clone)]
pub struct RuleAgent<R> {
    name: &'static str,
    stochastic: bool,
    rule: R,
    rng: ChaCha8Rng,
}

impl<R: Rule> RuleAgent<R> {
    pub fn new(name: &'static str, stochastic: bool, rule: R, seed: u64) -> Self {
        RuleAgent {
            name,
            stochastic,
            rule,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl<R: Rule> Strategy for RuleAgent<R> {
    fn name(&self) -> &str {
        self.name
    }

    fn reset(&mut self, seed: u64) {
        self.rule.reset();
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    #[inline]
    fn step(&mut self, x: Perception) -> Action {
        let options = self.rule.options(x);
        let n = options.len();
        let a = if n == 1 {
            options.nth(0)
        } else {
            options.nth(uniform_below(&mut self.rng, n))
        };
        self.rule.update(x, a);
        a
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        self.rule.options(x).uniform()
    }

    fn observe(&mut self, x: Perception, y: Action) {
        self.rule.update(x, y);
    }

    fn is_stochastic(&self) -> bool {
        self.stochastic
    }
}

/// Walk: the first free move in the order right, up, left, down; a function of `x` alone.
#[derive(Debug, Clone, Copy, Default)]
pub struct Walk;

const WALK_ORDER: [Action; 4] = [Action::Right, Action::Up, Action::Left, Action::Down];

fn first_free(x: Perception, order: &[Action]) -> ActionSet {
    order
        .iter()
        .find(|&&a| !x.blocks(a))
        .map_or(ActionSet::only(Action::Stand), |&a| ActionSet::only(a))
}

impl Rule for Walk {
    fn options(&self, x: Perception) -> ActionSet {
        first_free(x, &WALK_ORDER)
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

/// The move after `a` turning clockwise (up, right, down, left).
fn clockwise(a: Action) -> Action {
    match a {
        Action::Up => Action::Right,
        Action::Right => Action::Down,
        Action::Down => Action::Left,
        Action::Left => Action::Up,
        Action::Stand => Action::Right,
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
            Some(p) if p != Action::Stand && !x.blocks(p) => ActionSet::only(p),
            Some(p) if p != Action::Stand => {
                let a1 = clockwise(p);
                let a2 = clockwise(a1);
                let a3 = clockwise(a2);
                first_free(x, &[a1, a2, a3])
            }
            _ => first_free(x, &[Action::Right, Action::Down, Action::Left, Action::Up]),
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
            Some(p) if p != Action::Stand && !x.blocks(p) => ActionSet::only(p),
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
            side: Action::Right,
            sweep: Action::Down,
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
            ActionSet::only(Action::Stand)
        }
    }

    fn update(&mut self, _: Perception, y: Action) {
        if y == Action::Stand || y == self.sweep {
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

/// The six strategies by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StrategyKind {
    Walk,
    RndWalk,
    Crash,
    RndCrash,
    ZigZag,
    RndZigZag,
}

impl StrategyKind {
    /// All six, in the thesis's order.
    pub const ALL: [StrategyKind; 6] = [
        StrategyKind::Walk,
        StrategyKind::RndWalk,
        StrategyKind::Crash,
        StrategyKind::RndCrash,
        StrategyKind::ZigZag,
        StrategyKind::RndZigZag,
    ];

    pub fn name(self) -> &'static str {
        match self {
            StrategyKind::Walk => "walk",
            StrategyKind::RndWalk => "rnd_walk",
            StrategyKind::Crash => "crash",
            StrategyKind::RndCrash => "rnd_crash",
            StrategyKind::ZigZag => "zigzag",
            StrategyKind::RndZigZag => "rnd_zigzag",
        }
    }

    /// The thesis's name, for tables.
    pub fn title(self) -> &'static str {
        match self {
            StrategyKind::Walk => "Walk",
            StrategyKind::RndWalk => "Rnd Walk",
            StrategyKind::Crash => "Crash",
            StrategyKind::RndCrash => "Rnd Crash",
            StrategyKind::ZigZag => "ZigZag",
            StrategyKind::RndZigZag => "Rnd ZigZag",
        }
    }

    pub fn is_stochastic(self) -> bool {
        matches!(
            self,
            StrategyKind::RndWalk | StrategyKind::RndCrash | StrategyKind::RndZigZag
        )
    }

    /// The thesis's behaviour type: 2 (reactive, depends on `x_t`) or 3 (planned).
    pub fn thesis_type(self) -> u8 {
        match self {
            StrategyKind::Walk | StrategyKind::RndWalk => 2,
            _ => 3,
        }
    }

    /// The strategy's deterministic or random twin.
    pub fn twin(self) -> StrategyKind {
        match self {
            StrategyKind::Walk => StrategyKind::RndWalk,
            StrategyKind::RndWalk => StrategyKind::Walk,
            StrategyKind::Crash => StrategyKind::RndCrash,
            StrategyKind::RndCrash => StrategyKind::Crash,
            StrategyKind::ZigZag => StrategyKind::RndZigZag,
            StrategyKind::RndZigZag => StrategyKind::ZigZag,
        }
    }

    /// A boxed agent of this strategy, seeded.
    pub fn build(self, seed: u64) -> Box<dyn Strategy> {
        let name = self.name();
        let stochastic = self.is_stochastic();
        match self {
            StrategyKind::Walk => Box::new(RuleAgent::new(name, stochastic, Walk, seed)),
            StrategyKind::RndWalk => Box::new(RuleAgent::new(name, stochastic, RndWalk, seed)),
            StrategyKind::Crash => {
                Box::new(RuleAgent::new(name, stochastic, Crash::default(), seed))
            }
            StrategyKind::RndCrash => {
                Box::new(RuleAgent::new(name, stochastic, RndCrash::default(), seed))
            }
            StrategyKind::ZigZag => {
                Box::new(RuleAgent::new(name, stochastic, ZigZag::new(false), seed))
            }
            StrategyKind::RndZigZag => {
                Box::new(RuleAgent::new(name, stochastic, ZigZag::new(true), seed))
            }
        }
    }
}

impl fmt::Display for StrategyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for StrategyKind {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        StrategyKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = StrategyKind::ALL.iter().map(|k| k.name()).collect();
                Error::Invalid(format!(
                    "unknown strategy '{s}': expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn x(code: u8) -> Perception {
        Perception::from_code(code).unwrap()
    }

    #[test]
    fn free_moves_mask_matches_the_bits() {
        for code in 0..16 {
            let p = x(code);
            let set = ActionSet::free_moves(p);
            if code == 15 {
                assert_eq!(set, ActionSet::only(Action::Stand));
                continue;
            }
            for a in Action::MOVES {
                assert_eq!(set.contains(a), !p.blocks(a), "code {code} action {a}");
            }
            assert!(!set.contains(Action::Stand));
        }
    }

    #[test]
    fn walk_follows_its_table() {
        let w = Walk;
        assert_eq!(w.options(x(0)), ActionSet::only(Action::Right));
        // only the right blocked: up (the thesis's own example)
        assert_eq!(w.options(x(1)), ActionSet::only(Action::Up));
        assert_eq!(w.options(x(8 + 1)), ActionSet::only(Action::Left));
        assert_eq!(w.options(x(8 + 2 + 1)), ActionSet::only(Action::Down));
        assert_eq!(w.options(x(15)), ActionSet::only(Action::Stand));
    }

    #[test]
    fn crash_turns_clockwise_when_blocked() {
        let mut c = Crash::default();
        assert_eq!(c.options(x(0)), ActionSet::only(Action::Right));
        c.update(x(0), Action::Right);
        assert_eq!(c.options(x(8)), ActionSet::only(Action::Right));
        // right blocked: down next
        assert_eq!(c.options(x(1)), ActionSet::only(Action::Down));
        // right and down blocked: left
        assert_eq!(c.options(x(4 + 1)), ActionSet::only(Action::Left));
        c.update(x(0), Action::Up);
        // up blocked, right free: right
        assert_eq!(c.options(x(8)), ActionSet::only(Action::Right));
    }

    #[test]
    fn rnd_crash_keeps_going_or_picks_a_free_move() {
        let mut c = RndCrash::default();
        assert_eq!(
            c.options(x(8 + 2)),
            ActionSet::only(Action::Down).with(Action::Right)
        );
        c.update(x(0), Action::Left);
        assert_eq!(c.options(x(8)), ActionSet::only(Action::Left));
        assert_eq!(
            c.options(x(2)),
            ActionSet::only(Action::Up)
                .with(Action::Down)
                .with(Action::Right)
        );
        assert_eq!(
            c.action_probs_of(x(2)),
            [1.0 / 3.0, 1.0 / 3.0, 0.0, 1.0 / 3.0, 0.0]
        );
    }

    impl RndCrash {
        fn action_probs_of(&self, x: Perception) -> ActionDist {
            self.options(x).uniform()
        }
    }

    #[test]
    fn zigzag_sweeps_shifts_and_flips_at_corners() {
        let mut z = ZigZag::new(false);
        // open: sweep down
        assert_eq!(z.options(x(0)), ActionSet::only(Action::Down));
        // bottom reached: step right and reverse the sweep
        assert_eq!(z.options(x(4)), ActionSet::only(Action::Right));
        z.update(x(4), Action::Right);
        assert_eq!(z.state(), (Action::Right, Action::Up));
        assert_eq!(z.options(x(4)), ActionSet::only(Action::Up));
        // top-right corner: flip to the left, reverse the sweep
        assert_eq!(z.options(x(8 + 1)), ActionSet::only(Action::Left));
        z.update(x(8 + 1), Action::Left);
        assert_eq!(z.state(), (Action::Left, Action::Down));
        // a dead end: up, left and right blocked, sweeping down is free
        assert_eq!(z.options(x(8 + 2 + 1)), ActionSet::only(Action::Down));
    }

    #[test]
    fn rnd_zigzag_at_a_corner_flips_or_reverses() {
        let mut z = ZigZag::new(true);
        z.update(x(4), Action::Right); // side right, sweep up
        let corner = x(8 + 1); // up and right blocked
        let options = z.options(corner);
        assert_eq!(options, ActionSet::only(Action::Left).with(Action::Down));
        let mut keep = z;
        keep.update(corner, Action::Down);
        assert_eq!(keep.state(), (Action::Right, Action::Down));
        let mut flip = z;
        flip.update(corner, Action::Left);
        assert_eq!(flip.state(), (Action::Left, Action::Down));
    }

    #[test]
    fn uniform_below_is_uniform() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in 1..=4u32 {
            let mut counts = [0u32; 4];
            for _ in 0..40_000 {
                counts[uniform_below(&mut rng, n) as usize] += 1;
            }
            for (i, &c) in counts.iter().enumerate() {
                if (i as u32) < n {
                    let expected = 40_000.0 / f64::from(n);
                    assert!(
                        (f64::from(c) - expected).abs() < 5.0 * expected.sqrt(),
                        "n={n}: {counts:?}"
                    );
                } else {
                    assert_eq!(c, 0);
                }
            }
        }
    }

    #[test]
    fn names_parse_back() {
        for k in StrategyKind::ALL {
            assert_eq!(k.name().parse::<StrategyKind>().unwrap(), k);
            assert_eq!(k.twin().twin(), k);
            assert_ne!(k.is_stochastic(), k.twin().is_stochastic());
        }
        let err = "jump".parse::<StrategyKind>().unwrap_err().to_string();
        assert!(err.contains("rnd_zigzag"), "{err}");
    }
}
