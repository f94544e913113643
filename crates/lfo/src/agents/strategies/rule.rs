//! How a strategy is written: a [`Rule`] names the actions it picks uniformly among in its current
//! state, and updates its state from the action taken; a [`RuleAgent`] gives it a seeded random stream.
//!
//! Writing every strategy this way makes "the probability of each action" exact (the oracle bounds
//! need it) and lets a strategy follow someone else's trace, because the state update only looks at
//! the observed `(x, y)`. The simulator's hot path is here too, so it stays table look-ups.

use crate::agents::{ActionDist, Strategy, sample};
use crate::world::{Action, MAX_ACTIONS, Perception};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `NTH[mask][n]`: the action of the `n`-th set bit of `mask` (masks of 5 bits, so `n < 5`). Rows
/// of 8 so that `n & 7` indexes without a bounds check and a set of all five actions still works.
/// Actions rather than codes: the simulator's step is a chain of dependent loads, and this saves one.
const NTH: [[Action; 8]; 32] = {
    let mut t = [[Action::UP; 8]; 32];
    let mut mask = 0;
    while mask < 32 {
        let (mut bits, mut n) = (mask as u8, 0);
        while bits != 0 {
            t[mask][n] = Action::new(bits.trailing_zeros() as u8);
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

    pub fn without(self, a: Action) -> ActionSet {
        ActionSet(self.0 & !(1 << a.code()))
    }

    /// The first action of `order` that `x` leaves free, alone; `stand` alone when none is.
    pub fn first_free(x: Perception, order: &[Action]) -> ActionSet {
        order
            .iter()
            .find(|&&a| !x.blocks(a))
            .map_or(ActionSet::only(Action::STAND), |&a| ActionSet::only(a))
    }

    /// The free moves of a perception; `stand` alone when all four are blocked.
    #[inline]
    pub fn free_moves(x: Perception) -> ActionSet {
        FREE_MOVES[x.index()]
    }

    /// The `n`-th action of the set in code order (`n < len()`).
    ///
    /// A table look-up: the random strategies call this every step with a random `n`, and a loop
    /// over the bits would mispredict its branch about every other time.
    #[inline]
    pub fn nth(self, n: u32) -> Action {
        debug_assert!(n < self.len());
        NTH[usize::from(self.0 & 31)][n as usize & 7]
    }

    /// The uniform distribution over the set.
    pub fn uniform(self) -> ActionDist {
        let mut d = [0.0; MAX_ACTIONS];
        let p = 1.0 / f64::from(self.len());
        for a in Action::GRID {
            if self.contains(a) {
                d[a.code() as usize] = p;
            }
        }
        d
    }
}

/// The move after `a` turning clockwise (up, right, down, left); `right` after any other action.
#[inline]
pub(super) fn clockwise(a: Action) -> Action {
    // A table rather than a match, for the simulator's loop.
    const NEXT: [Action; MAX_ACTIONS] = {
        let mut t = [Action::RIGHT; MAX_ACTIONS];
        t[Action::UP.index()] = Action::RIGHT;
        t[Action::RIGHT.index()] = Action::DOWN;
        t[Action::DOWN.index()] = Action::LEFT;
        t[Action::LEFT.index()] = Action::UP;
        t
    };
    NEXT[a.index()]
}

/// The move after `a` turning counter-clockwise (up, left, down, right); `left` after any other
/// action.
#[inline]
pub(super) fn counter_clockwise(a: Action) -> Action {
    clockwise(a).opposite()
}

/// A strategy's decision rule: the actions it picks among (uniformly, unless it says otherwise),
/// and its state update.
pub trait Rule: Clone + Send {
    /// The actions the strategy picks among for perception `x` in the current state: uniformly,
    /// unless [`Rule::weights`] says otherwise. Never empty (`stand` alone is the way to do
    /// nothing); the registry's tests hold every registered rule to this and to never choosing a
    /// blocked move.
    fn options(&self, x: Perception) -> ActionSet;
    /// The probability of each action, for a rule that does not pick uniformly among its
    /// `options` (one whose randomness changes with time); positive exactly on `options`.
    /// `None`, the default, means uniform: the thesis's strategies never override it, so their
    /// inner loop stays the uniform draw.
    #[inline(always)]
    fn weights(&self, _x: Perception) -> Option<ActionDist> {
        None
    }
    /// The state update after step `(x, y)`.
    fn update(&mut self, x: Perception, y: Action);
    /// Back to the initial state.
    fn reset(&mut self);
}

/// A uniform integer in `0..n` from one 32-bit draw (Lemire's multiply-shift with rejection, so
/// exactly uniform). The simulator's hot path: cheaper than a general range sampler.
#[inline]
pub(crate) fn uniform_below(rng: &mut ChaCha8Rng, n: u32) -> u32 {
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

    // Always inlined: it is the simulator's inner loop, and the compiler's own estimate keeps it
    // out of line since the loop became generic over sensors.
    #[inline(always)]
    fn step(&mut self, x: Perception) -> Action {
        if let Some(dist) = self.rule.weights(x) {
            // One 53-bit uniform number, as `sample` wants it.
            let u = (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            let a = sample(&dist, u);
            self.rule.update(x, a);
            return a;
        }
        let options = self.rule.options(x);
        debug_assert!(!options.is_empty(), "{}: no action to choose", self.name);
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
        self.rule
            .weights(x)
            .unwrap_or_else(|| self.rule.options(x).uniform())
    }

    fn observe(&mut self, x: Perception, y: Action) {
        self.rule.update(x, y);
    }

    fn is_stochastic(&self) -> bool {
        self.stochastic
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
                assert_eq!(set, ActionSet::only(Action::STAND));
                continue;
            }
            for a in Action::MOVES {
                assert_eq!(set.contains(a), !p.blocks(a), "code {code} action {a}");
            }
            assert!(!set.contains(Action::STAND));
        }
    }

    #[test]
    fn nth_walks_every_set_in_code_order() {
        for mask in 0..32u8 {
            let set = Action::GRID
                .into_iter()
                .filter(|a| mask & 1 << a.code() != 0)
                .fold(ActionSet::EMPTY, ActionSet::with);
            let members: Vec<Action> = Action::GRID
                .into_iter()
                .filter(|&a| set.contains(a))
                .collect();
            assert_eq!(set.len() as usize, members.len());
            for (n, &a) in members.iter().enumerate() {
                assert_eq!(set.nth(n as u32), a, "mask {mask:05b}, n {n}");
            }
        }
    }

    /// A rule may offer all five actions (the thesis's never do): each is then drawn a fifth of the
    /// time, `stand` included.
    #[test]
    fn a_rule_offering_all_five_actions_draws_each_uniformly() {
        #[derive(Clone)]
        struct Anything;
        impl Rule for Anything {
            fn options(&self, _: Perception) -> ActionSet {
                Action::GRID
                    .into_iter()
                    .fold(ActionSet::EMPTY, ActionSet::with)
            }
            fn update(&mut self, _: Perception, _: Action) {}
            fn reset(&mut self) {}
        }
        let mut agent = RuleAgent::new("anything", true, Anything, 5);
        let mut counts = [0u32; Action::GRID_COUNT];
        for _ in 0..50_000 {
            counts[agent.step(x(0)).code() as usize] += 1;
        }
        for c in counts {
            assert!((f64::from(c) - 10_000.0).abs() < 500.0, "{counts:?}");
        }
        assert_eq!(agent.action_probs(x(0))[..5], [0.2; Action::GRID_COUNT]);
    }

    #[test]
    fn first_free_and_without() {
        let order = [Action::LEFT, Action::UP];
        assert_eq!(
            ActionSet::first_free(x(0), &order),
            ActionSet::only(Action::LEFT)
        );
        assert_eq!(
            ActionSet::first_free(x(2), &order),
            ActionSet::only(Action::UP)
        );
        assert_eq!(
            ActionSet::first_free(x(8 + 2), &order),
            ActionSet::only(Action::STAND)
        );
        let free = ActionSet::free_moves(x(0));
        assert_eq!(free.without(Action::UP).len(), 3);
        assert!(!free.without(Action::UP).contains(Action::UP));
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
}
