//! Memory models and contexts: what an agent or a learner remembers of the trace so far.
//!
//! The thesis has three memory models (Section 2): Model 1 sees `x_t`; Model 2 `(x_{t-1}, x_t)`;
//! Model 3 `(x_{t-1}, y_{t-1}, x_t)`. We generalise them to the last `k` perceptions and the last `j`
//! actions, so that longer memory is one argument: Model 1 = (1,0), Model 2 = (2,0), Model 3 = (2,1).
//!
//! A context is packed into one `u128`: a field per perception and per action, the newest perception
//! in the lowest bits, the actions above the perceptions. The field widths come from the schema
//! ([`Coding`]): for the thesis's sensor 5 bits per perception (codes 0..15, 16 for "before the start
//! of the trace", 17 for an unknown perception) and 3 bits per action (0..4, and 5 for "before the
//! start"), so its contexts are the same numbers they were when they were `u64`. Packing makes a
//! context a cheap hash key for sparse counts, and a shorter memory (for back-off) is a bit mask of a
//! longer one. The key is 128 bits wide so that a rich schema (a perception of 2^32 codes) still
//! packs two perceptions and an action, instead of being refused.

use crate::error::{Error, Result};
use crate::world::{Action, Perception, Schema};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::fmt;
use std::hash::{Hash, Hasher};
use std::str::FromStr;

/// Width of a perception field of the thesis's sensor (codes 0..15, the padding 16, unknown 17).
pub const PERCEPTION_BITS: u32 = 5;
/// Width of an action field of the thesis's actions (codes 0..4 and the padding 5).
pub const ACTION_BITS: u32 = 3;
/// The thesis's padding perception code, "before the start of the trace".
pub const NO_PERCEPTION: u32 = 16;
/// The thesis's padding action code.
pub const NO_ACTION: u8 = 5;
/// The widest packed context.
pub const CONTEXT_BITS: u32 = 128;

/// How one schema's perceptions and actions pack into context fields: the padding codes ("before the
/// start") are `|X|` and `|Y|`, the unknown perception `|X| + 1`, and the fields are just wide enough.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Coding {
    perception_bits: u8,
    action_bits: u8,
    no_perception: u32,
    no_action: u8,
}

impl Coding {
    /// The thesis's sensor: 5-bit perceptions, 3-bit actions.
    pub const BITS4: Coding = Coding {
        perception_bits: PERCEPTION_BITS as u8,
        action_bits: ACTION_BITS as u8,
        no_perception: NO_PERCEPTION,
        no_action: NO_ACTION,
    };

    /// The coding of a schema.
    pub fn of(schema: &Schema) -> Coding {
        Coding::for_counts(schema.perception_count(), schema.action_count() as u8)
    }

    /// The coding of `|X|` perceptions and `|Y|` actions.
    pub fn for_counts(no_perception: u32, no_action: u8) -> Coding {
        Coding {
            perception_bits: (u32::BITS - (no_perception + 1).leading_zeros()) as u8,
            action_bits: (u8::BITS - no_action.leading_zeros()) as u8,
            no_perception,
            no_action,
        }
    }

    /// Bits of a perception field.
    #[inline]
    pub fn perception_bits(self) -> u32 {
        u32::from(self.perception_bits)
    }

    /// Bits of an action field.
    #[inline]
    pub fn action_bits(self) -> u32 {
        u32::from(self.action_bits)
    }

    /// A raw perception field as [`MemoryModel::canonical`] reads it: above the unknown
    /// perception (no window writes it), the padding.
    #[inline]
    fn canonical_perception(self, code: u32) -> u32 {
        if code > self.unknown_perception() {
            self.no_perception()
        } else {
            code
        }
    }

    /// A raw action field as [`MemoryModel::canonical`] reads it: above the padding, the padding.
    #[inline]
    fn canonical_action(self, code: u8) -> u8 {
        code.min(self.no_action())
    }

    /// `|X|`, the perception padding code ("before the start").
    #[inline]
    pub fn no_perception(self) -> u32 {
        self.no_perception
    }

    /// The unknown perception's code, `|X| + 1`: the largest valid perception field.
    #[inline]
    pub fn unknown_perception(self) -> u32 {
        self.no_perception + 1
    }

    /// `|Y|`, the action padding code.
    #[inline]
    pub fn no_action(self) -> u8 {
        self.no_action
    }

    /// `|Y|`, the number of actions.
    #[inline]
    pub fn action_count(self) -> usize {
        usize::from(self.no_action)
    }
}

impl Default for Coding {
    fn default() -> Coding {
        Coding::BITS4
    }
}

/// How much of the past a context holds: the last `perceptions` perceptions (the current one
/// included) and the last `actions` actions (before the current step), packed by a [`Coding`].
///
/// The fields are private and every way in (the constructor, parsing, serde) checks them: a
/// memory always has `k >= 1` and packs into 128 bits, so no code below has to guard against
/// `k = 0` or an over-wide shift. Two memories are equal when they remember the same `k` and `j`:
/// the coding is how a schema packs them, not what they remember ([`MemoryModel::for_schema`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(try_from = "MemoryFields", into = "MemoryFields")]
pub struct MemoryModel {
    perceptions: u8,
    actions: u8,
    coding: Coding,
}

impl PartialEq for MemoryModel {
    fn eq(&self, other: &Self) -> bool {
        (self.perceptions, self.actions) == (other.perceptions, other.actions)
    }
}

impl Eq for MemoryModel {}

impl Hash for MemoryModel {
    fn hash<H: Hasher>(&self, state: &mut H) {
        (self.perceptions, self.actions).hash(state)
    }
}

impl PartialOrd for MemoryModel {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for MemoryModel {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.perceptions, self.actions).cmp(&(other.perceptions, other.actions))
    }
}

/// The serde form of a [`MemoryModel`], `{perceptions = k, actions = j}`, checked on the way in.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MemoryFields {
    perceptions: u8,
    actions: u8,
}

impl TryFrom<MemoryFields> for MemoryModel {
    type Error = Error;
    fn try_from(f: MemoryFields) -> Result<MemoryModel> {
        MemoryModel::new(f.perceptions, f.actions)
    }
}

impl From<MemoryModel> for MemoryFields {
    fn from(m: MemoryModel) -> MemoryFields {
        MemoryFields {
            perceptions: m.perceptions,
            actions: m.actions,
        }
    }
}

impl MemoryModel {
    /// Thesis Model 1: `x_t`.
    pub const MODEL1: MemoryModel = MemoryModel {
        perceptions: 1,
        actions: 0,
        coding: Coding::BITS4,
    };
    /// Thesis Model 2: `(x_{t-1}, x_t)`.
    pub const MODEL2: MemoryModel = MemoryModel {
        perceptions: 2,
        actions: 0,
        coding: Coding::BITS4,
    };
    /// Thesis Model 3: `(x_{t-1}, y_{t-1}, x_t)`.
    pub const MODEL3: MemoryModel = MemoryModel {
        perceptions: 2,
        actions: 1,
        coding: Coding::BITS4,
    };
    /// The three thesis models in order.
    pub const THESIS: [MemoryModel; 3] = [Self::MODEL1, Self::MODEL2, Self::MODEL3];

    /// A memory of `k >= 1` perceptions and `j` actions of the thesis's sensor, if it packs into
    /// 128 bits (`5k + 3j <= 128`).
    pub fn new(perceptions: u8, actions: u8) -> Result<MemoryModel> {
        MemoryModel::with_coding(perceptions, actions, Coding::BITS4)
    }

    /// A memory of `k >= 1` perceptions and `j` actions packed by `coding`, if it fits 128 bits.
    pub fn with_coding(perceptions: u8, actions: u8, coding: Coding) -> Result<MemoryModel> {
        let (pb, ab) = (coding.perception_bits(), coding.action_bits());
        let bits = u32::from(perceptions) * pb + u32::from(actions) * ab;
        if perceptions == 0 {
            return Err(Error::Invalid(
                "a memory model needs at least the current perception (k >= 1)".into(),
            ));
        }
        if bits > CONTEXT_BITS {
            return Err(Error::Invalid(format!(
                "memory of {perceptions} perceptions and {actions} actions needs {bits} bits; \
                 at most {CONTEXT_BITS} ({pb} per perception, {ab} per action)"
            )));
        }
        Ok(MemoryModel {
            perceptions,
            actions,
            coding,
        })
    }

    /// The same memory packed for `schema`'s perceptions and actions (fails when it no longer fits
    /// 128 bits, naming the widths).
    pub fn for_schema(self, schema: &Schema) -> Result<MemoryModel> {
        MemoryModel::with_coding(self.perceptions, self.actions, Coding::of(schema))
    }

    /// The context as the 64-bit key of sparse count stores: the context itself when the memory's
    /// contexts fit 64 bits (every memory of the thesis's sensor up to 12 perceptions), else a
    /// 64-bit hash of it (a bijective mix of the two halves folded; two distinct contexts of one
    /// memory share a key with probability about `n^2 / 2^65` for `n` contexts seen). A store of a
    /// hashed memory keeps the contexts beside the keys when it must list them
    /// ([`MemoryModel::is_hashed`]).
    #[inline]
    pub fn key(self, ctx: Context) -> u64 {
        if self.context_bits() <= 64 {
            ctx.0 as u64
        } else {
            let (lo, hi) = (ctx.0 as u64, (ctx.0 >> 64) as u64);
            let h = hi.wrapping_mul(0x9e37_79b9_7f4a_7c15).rotate_left(29) ^ lo;
            let h = (h ^ (h >> 31)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            h ^ (h >> 29)
        }
    }

    /// Whether [`MemoryModel::key`] hashes this memory's contexts (they are wider than 64 bits).
    #[inline]
    pub fn is_hashed(self) -> bool {
        self.context_bits() > 64
    }

    /// How this memory packs its fields.
    #[inline]
    pub fn coding(self) -> Coding {
        self.coding
    }

    /// An empty window packed like this memory's contexts.
    #[inline]
    pub fn window(self) -> ContextWindow {
        ContextWindow::with_coding(self.coding)
    }

    /// This memory's contexts at the start of a trace, followed in 64-bit arithmetic; `None` for a
    /// memory wider than 64 bits.
    #[inline]
    pub fn cursor(self) -> Option<ContextCursor> {
        (self.context_bits() <= 64).then(|| {
            let (pb, ab) = (self.coding.perception_bits(), self.coding.action_bits());
            let (k, j) = (u32::from(self.perceptions), u32::from(self.actions));
            let fill = |code: u64, bits: u32, n: u32| (0..n).fold(0u64, |v, _| v << bits | code);
            ContextCursor {
                perceptions: fill(u64::from(self.coding.no_perception()), pb, k),
                actions: fill(u64::from(self.coding.no_action()), ab, j),
                perception_bits: pb,
                action_bits: ab,
                perception_mask: low_bits(pb * k),
                action_mask: low_bits(ab * j),
                action_shift: pb * k,
            }
        })
    }

    /// `k`: the perceptions remembered, the current one included (at least 1).
    #[inline]
    pub fn perceptions(self) -> u8 {
        self.perceptions
    }

    /// `j`: the actions remembered.
    #[inline]
    pub fn actions(self) -> u8 {
        self.actions
    }

    /// The width of a packed context (`5k + 3j` bits for the thesis's sensor, at most 128).
    #[inline]
    pub fn context_bits(self) -> u32 {
        u32::from(self.perceptions) * self.coding.perception_bits()
            + u32::from(self.actions) * self.coding.action_bits()
    }

    /// The offset of the `i`-th newest perception field.
    #[inline]
    pub fn perception_shift(self, i: u8) -> u32 {
        u32::from(i) * self.coding.perception_bits()
    }

    /// The offset of the `i`-th newest action field (the actions lie above the perceptions).
    #[inline]
    pub fn action_shift(self, i: u8) -> u32 {
        u32::from(self.perceptions) * self.coding.perception_bits()
            + u32::from(i) * self.coding.action_bits()
    }

    /// The raw `i`-th perception field of a context: a code, the padding `|X|`, the unknown
    /// `|X| + 1`, or above for a context no window produces.
    #[inline]
    pub fn perception_code(self, ctx: Context, i: u8) -> u32 {
        debug_assert!(i < self.perceptions);
        ((ctx.0 >> self.perception_shift(i)) & mask(self.coding.perception_bits())) as u32
    }

    /// The raw `i`-th action field of a context: a code, the padding `|Y|`, or above.
    #[inline]
    pub fn action_code(self, ctx: Context, i: u8) -> u8 {
        debug_assert!(i < self.actions);
        ((ctx.0 >> self.action_shift(i)) & mask(self.coding.action_bits())) as u8
    }

    /// Checks that a packed context is one this memory can produce: every perception field a code,
    /// the padding or the unknown perception, every action field a code or the padding, no bits
    /// above the fields.
    pub fn check_context(self, ctx: u128) -> std::result::Result<(), String> {
        let c = self.coding;
        match self.fault(ctx) {
            None => Ok(()),
            Some(Fault::Perception(i)) => Err(format!(
                "context {ctx}: perception field {i} is not 0..{}",
                c.unknown_perception()
            )),
            Some(Fault::Action(i)) => Err(format!(
                "context {ctx}: action field {i} is not 0..{}",
                c.no_action()
            )),
            Some(Fault::HighBits(bits)) => Err(format!(
                "context {ctx}: bits set above the {bits} bits of {self}"
            )),
        }
    }

    /// Whether [`MemoryModel::check_context`] accepts a context, without writing its message (a
    /// table over every key asks this of thousands of invalid ones).
    #[inline]
    pub fn is_valid_context(self, ctx: u128) -> bool {
        self.fault(ctx).is_none()
    }

    /// The first thing wrong with a packed context, if any.
    fn fault(self, ctx: u128) -> Option<Fault> {
        let c = self.coding;
        if let Some(i) = (0..self.perceptions)
            .find(|&i| self.perception_code(Context(ctx), i) > c.unknown_perception())
        {
            return Some(Fault::Perception(i));
        }
        if let Some(i) =
            (0..self.actions).find(|&i| self.action_code(Context(ctx), i) > c.no_action())
        {
            return Some(Fault::Action(i));
        }
        let bits = self.context_bits();
        (bits < CONTEXT_BITS && ctx >> bits != 0).then_some(Fault::HighBits(bits))
    }

    /// The same context with every invalid field read as padding and the bits above the memory
    /// cleared: two contexts with the same canonical form hold the same perceptions and actions.
    pub fn canonical(self, ctx: Context) -> Context {
        let c = self.coding;
        let mut out = 0u128;
        for i in 0..self.perceptions {
            let code = c.canonical_perception(self.perception_code(ctx, i));
            out |= u128::from(code) << self.perception_shift(i);
        }
        for i in 0..self.actions {
            let code = c.canonical_action(self.action_code(ctx, i));
            out |= u128::from(code) << self.action_shift(i);
        }
        Context(out)
    }

    /// Every field of the memory: its offset, its bits, and whether it holds a perception.
    fn fields(self) -> impl Iterator<Item = (u32, u32, bool)> {
        let c = self.coding;
        let perceptions = (0..self.perceptions)
            .map(move |i| (self.perception_shift(i), c.perception_bits(), true));
        let actions =
            (0..self.actions).map(move |i| (self.action_shift(i), c.action_bits(), false));
        perceptions.chain(actions)
    }

    /// The memory one element shorter, for back-off: the oldest action while there are at least
    /// as many actions as perceptions, else the oldest perception; `None` for Model 1 (`(1, 0)`),
    /// the shortest.
    pub fn shorter(self) -> Option<MemoryModel> {
        if self.actions > 0 && self.actions >= self.perceptions {
            Some(MemoryModel {
                actions: self.actions - 1,
                ..self
            })
        } else if self.perceptions > 1 {
            Some(MemoryModel {
                perceptions: self.perceptions - 1,
                ..self
            })
        } else {
            None
        }
    }

    /// The thesis's number (1, 2 or 3) when this is one of its models.
    pub fn thesis_number(self) -> Option<u8> {
        MemoryModel::THESIS
            .iter()
            .position(|&m| m == self)
            .map(|i| i as u8 + 1)
    }

    /// The number of the first step (zero-based) whose context holds no padding.
    pub fn first_complete_step(self) -> usize {
        usize::from(self.perceptions - 1).max(usize::from(self.actions))
    }

    /// Number of distinct complete contexts, `|Q|` of the thesis: `|X|^k * |Y|^j` (`16^k * 5^j`),
    /// saturating.
    pub fn state_count(self) -> u128 {
        let x = u128::from(self.coding.no_perception());
        let y = u128::from(self.coding.no_action());
        let xs = x.saturating_pow(u32::from(self.perceptions));
        xs.saturating_mul(y.saturating_pow(u32::from(self.actions)))
    }

    fn perception_mask(self) -> u128 {
        mask(self.action_shift(0))
    }

    fn action_mask(self) -> u128 {
        mask(u32::from(self.actions) * self.coding.action_bits())
    }

    /// The context this memory sees in a window (packed by the same coding).
    #[inline]
    pub fn context(self, window: &ContextWindow) -> Context {
        debug_assert_eq!(window.coding, self.coding, "a window of another coding");
        let shift = self.action_shift(0);
        let actions = window.actions & self.action_mask();
        // `checked_shl` keeps a (k, 0) memory of 128 perception bits well defined.
        let high = actions.checked_shl(shift).unwrap_or(0);
        Context(window.perceptions & self.perception_mask() | high)
    }

    /// The `i`-th most recent perception of a context (`i = 0` is `x_t`), `None` before the start.
    pub fn perception(self, ctx: Context, i: u8) -> Option<Perception> {
        let code = self.perception_code(ctx, i);
        (code != self.coding.no_perception()).then_some(Perception::new(code))
    }

    /// The `i`-th most recent action of a context (`i = 0` is `y_{t-1}`), `None` before the start.
    pub fn action(self, ctx: Context, i: u8) -> Option<Action> {
        let code = self.action_code(ctx, i);
        (code != self.coding.no_action()).then_some(Action::new(code))
    }

    /// Whether the context holds no padding.
    pub fn is_complete(self, ctx: Context) -> bool {
        self.perception(ctx, self.perceptions - 1).is_some()
            && (self.actions == 0 || self.action(ctx, self.actions - 1).is_some())
    }

    /// The context of a shorter memory `to` (`to.perceptions <= self.perceptions`, likewise actions,
    /// same coding): the most recent part of `ctx`.
    pub fn shorten(self, ctx: Context, to: MemoryModel) -> Context {
        debug_assert!(to.perceptions <= self.perceptions && to.actions <= self.actions);
        let to = MemoryModel {
            coding: self.coding,
            ..to
        };
        let actions = ctx.0.checked_shr(self.action_shift(0)).unwrap_or(0);
        let window = ContextWindow {
            perceptions: ctx.0,
            actions,
            coding: self.coding,
        };
        to.context(&window)
    }
}

fn mask(bits: u32) -> u128 {
    if bits >= 128 {
        u128::MAX
    } else {
        (1u128 << bits) - 1
    }
}

impl MemoryModel {
    /// The window as text, `k=2 j=1`, for tables of what a model reads.
    pub fn shape(self) -> String {
        format!("k={} j={}", self.perceptions, self.actions)
    }
}

impl fmt::Display for MemoryModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.thesis_number() {
            Some(n) => write!(f, "model{n}"),
            None => write!(f, "k{}j{}", self.perceptions, self.actions),
        }
    }
}

impl FromStr for MemoryModel {
    type Err = Error;

    /// `1`, `2`, `3` (the thesis's models), `model1`..`model3`, or `k,j`.
    fn from_str(s: &str) -> Result<Self> {
        let bad = || {
            Error::Invalid(format!(
                "memory model '{s}': expected 1, 2, 3 (the thesis's models) or k,j \
                 (k perceptions, j actions)"
            ))
        };
        let t = s.trim();
        let t = t.strip_prefix("model").unwrap_or(t);
        match t {
            "1" => return Ok(MemoryModel::MODEL1),
            "2" => return Ok(MemoryModel::MODEL2),
            "3" => return Ok(MemoryModel::MODEL3),
            _ => {}
        }
        let (k, j) = t
            .split_once(',')
            .or_else(|| t.strip_prefix('k').and_then(|r| r.split_once('j')))
            .ok_or_else(bad)?;
        let k: u8 = k.trim().parse().map_err(|_| bad())?;
        let j: u8 = j.trim().parse().map_err(|_| bad())?;
        MemoryModel::new(k, j)
    }
}

/// What [`MemoryModel::check_context`] found wrong: a perception or action field out of range (its
/// index), or bits set above the memory's.
#[derive(Debug, Clone, Copy)]
enum Fault {
    Perception(u8),
    Action(u8),
    HighBits(u32),
}

/// A packed context; decode it with its [`MemoryModel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Context(pub u128);

/// One memory's context along a trace: [`ContextWindow`] and [`MemoryModel::context`] in one, in
/// 64-bit arithmetic, for the loops that follow a trace through a memory of at most 64 bits (every
/// dense table, and every memory of the thesis's sensor up to 12 perceptions). Push `x_t` before
/// asking for the context of step `t`, and `y_t` after, as with a window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContextCursor {
    perceptions: u64,
    actions: u64,
    perception_bits: u32,
    action_bits: u32,
    perception_mask: u64,
    action_mask: u64,
    action_shift: u32,
}

impl ContextCursor {
    #[inline]
    pub fn push_perception(&mut self, x: Perception) {
        self.perceptions =
            (self.perceptions << self.perception_bits | u64::from(x.code())) & self.perception_mask;
    }

    #[inline]
    pub fn push_action(&mut self, y: Action) {
        self.actions = (self.actions << self.action_bits | u64::from(y.code())) & self.action_mask;
    }

    /// This cursor with constant widths, when they are `PB`, `AB`, `K` and `J`.
    #[inline]
    pub fn shaped<const PB: u32, const AB: u32, const K: u32, const J: u32>(
        self,
    ) -> Option<ShapedCursor<PB, AB, K, J>> {
        let shape = (
            self.perception_bits,
            self.action_bits,
            self.perception_mask,
            self.action_mask,
        );
        (shape == (PB, AB, low_bits(PB * K), low_bits(AB * J))).then_some(ShapedCursor {
            perceptions: self.perceptions,
            actions: self.actions,
        })
    }

    /// The context of the current step, as [`MemoryModel::context`] gives it.
    #[inline]
    pub fn context(&self) -> Context {
        // The shift is 64 only for a memory of no action, whose field is 0 (a wrapped shift of 0
        // by 0 is still 0).
        Context(u128::from(
            self.perceptions | self.actions.wrapping_shl(self.action_shift),
        ))
    }
}

/// A [`ContextCursor`] whose field widths and lengths are constants: `PB` bits per perception,
/// `AB` per action, `K` perceptions, `J` actions. The loops over every observation of a trace
/// (counting at training, scoring) follow the thesis's sensor at its three memories through one
/// ([`ContextCursor::shaped`]): shifts and masks by immediates instead of registers spilled to
/// the stack, about a quarter of such a loop's time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShapedCursor<const PB: u32, const AB: u32, const K: u32, const J: u32> {
    perceptions: u64,
    actions: u64,
}

/// One step of a context along a trace, by [`ContextCursor`] or [`ShapedCursor`].
pub trait Cursor: Copy {
    fn push_perception(&mut self, x: Perception);
    fn push_action(&mut self, y: Action);
    /// The context of the current step, as [`MemoryModel::context`] gives it.
    fn context(&self) -> Context;
}

impl<const PB: u32, const AB: u32, const K: u32, const J: u32> Cursor
    for ShapedCursor<PB, AB, K, J>
{
    #[inline(always)]
    fn push_perception(&mut self, x: Perception) {
        self.perceptions = (self.perceptions << PB | u64::from(x.code())) & low_bits(PB * K);
    }

    #[inline(always)]
    fn push_action(&mut self, y: Action) {
        self.actions = (self.actions << AB | u64::from(y.code())) & low_bits(AB * J);
    }

    #[inline(always)]
    fn context(&self) -> Context {
        Context(u128::from(
            self.perceptions | self.actions.wrapping_shl(PB * K),
        ))
    }
}

impl Cursor for ContextCursor {
    #[inline(always)]
    fn push_perception(&mut self, x: Perception) {
        ContextCursor::push_perception(self, x)
    }

    #[inline(always)]
    fn push_action(&mut self, y: Action) {
        ContextCursor::push_action(self, y)
    }

    #[inline(always)]
    fn context(&self) -> Context {
        ContextCursor::context(self)
    }
}

/// One memory's contexts followed step by step, for an agent that acts as it goes: a
/// [`ContextCursor`] when the memory fits 64 bits, a window and the memory otherwise. Push `x_t`
/// before asking for the context of step `t`, and `y_t` after.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContextTracker {
    Cursor(ContextCursor),
    Window(MemoryModel, ContextWindow),
}

impl ContextTracker {
    /// The tracker at the start of a trace.
    pub fn new(memory: MemoryModel) -> Self {
        match memory.cursor() {
            Some(cursor) => ContextTracker::Cursor(cursor),
            None => ContextTracker::Window(memory, memory.window()),
        }
    }

    #[inline]
    pub fn push_perception(&mut self, x: Perception) {
        match self {
            ContextTracker::Cursor(c) => c.push_perception(x),
            ContextTracker::Window(_, w) => w.push_perception(x),
        }
    }

    #[inline]
    pub fn push_action(&mut self, y: Action) {
        match self {
            ContextTracker::Cursor(c) => c.push_action(y),
            ContextTracker::Window(_, w) => w.push_action(y),
        }
    }

    /// The context of the current step, as [`MemoryModel::context`] gives it.
    #[inline]
    pub fn context(&self) -> Context {
        match self {
            ContextTracker::Cursor(c) => c.context(),
            ContextTracker::Window(m, w) => m.context(w),
        }
    }
}

/// The `bits` low bits set (all 64 from 64 up).
fn low_bits(bits: u32) -> u64 {
    1u64.checked_shl(bits).map_or(u64::MAX, |b| b - 1)
}

/// The recent past of a trace, as long as any memory model can use: push `x_t` before asking for
/// the context of step `t`, and `y_t` after. Packed by one [`Coding`]; make it with
/// [`MemoryModel::window`] so that it matches the memory that reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContextWindow {
    perceptions: u128,
    actions: u128,
    coding: Coding,
}

impl Default for ContextWindow {
    fn default() -> Self {
        ContextWindow::new()
    }
}

impl ContextWindow {
    /// The window at the start of a trace of the thesis's sensor: all padding.
    pub fn new() -> Self {
        ContextWindow::with_coding(Coding::BITS4)
    }

    /// The window at the start of a trace packed by `coding`: all padding.
    pub fn with_coding(coding: Coding) -> Self {
        let (pb, ab) = (coding.perception_bits(), coding.action_bits());
        let mut perceptions = 0;
        for i in 0..(CONTEXT_BITS / pb) {
            perceptions |= u128::from(coding.no_perception()) << (i * pb);
        }
        let mut actions = 0;
        for i in 0..(CONTEXT_BITS / ab.max(1)) {
            actions |= u128::from(coding.no_action()) << (i * ab);
        }
        ContextWindow {
            perceptions,
            actions,
            coding,
        }
    }

    /// The coding of the window's fields.
    pub fn coding(&self) -> Coding {
        self.coding
    }

    #[inline]
    pub fn push_perception(&mut self, x: Perception) {
        let pb = self.coding.perception_bits();
        self.perceptions = self.perceptions << pb | u128::from(x.code());
    }

    #[inline]
    pub fn push_action(&mut self, y: Action) {
        let ab = self.coding.action_bits();
        self.actions = self.actions << ab | u128::from(y.code());
    }
}

/// Numbers precomputed for every packed context of a small memory, a row of `width` for each (a
/// distribution over a schema's `|Y|` actions, say): the key is the context itself, padding and
/// invalid fields included (a table over `2^bits` rows), so a lookup is one index and answers for
/// any `Context` the memory can hold. The rows are stored flat and only as wide as asked: a thesis
/// Model 3 table of five-action distributions is 330 KB, where [`crate::agents::ActionDist`]s took
/// 1 MB, more than a core's L2 cache (a decision tree's 9000 lookups: 42 µs then, 25 µs now).
#[derive(Debug, Clone, PartialEq)]
pub struct ContextTable {
    /// The number of rows (`2^bits`) in the low 32 bits, the step from one row to the next in
    /// bytes (`width` numbers) in the high 32: one load for both in a lookup, whose loads of the
    /// table's fields were as many as its other work (a multiply by the stride is also one
    /// instruction less than by `width` and a shift to bytes).
    geometry: u64,
    /// A boxed slice, not a `Vec`: the rows are never resized, and the table stays small (24
    /// bytes) inside the models that hold one.
    values: Box<[f64]>,
}

/// The widest memory, in context bits, that gets a [`ContextTable`] (the thesis's Models 1-3 need 5,
/// 10 and 13 bits; 2^16 distributions of 40 bytes are 2.6 MB).
pub const MAX_TABLE_BITS: u32 = 16;

impl ContextTable {
    /// `f(context, row)` fills the row of every packed key of `memory` (rows start at zero), or
    /// `None` when its contexts are wider than `max_bits` (at most [`MAX_TABLE_BITS`]).
    pub fn new(
        memory: MemoryModel,
        max_bits: u32,
        width: usize,
        mut f: impl FnMut(Context, &mut [f64]),
    ) -> Option<ContextTable> {
        let bits = memory.context_bits();
        (bits <= max_bits.min(MAX_TABLE_BITS)).then(|| {
            if width == 0 {
                // Rows of nothing answer nothing: every key is outside, so a table with rows has
                // rows of at least one number (what `get` tells the compiler).
                return ContextTable::empty();
            }
            let mut values = vec![0.0; width << bits];
            for (key, row) in values.chunks_exact_mut(width).enumerate() {
                f(Context(key as u128), row);
            }
            ContextTable {
                geometry: Self::geometry(1 << bits, width),
                values: values.into_boxed_slice(),
            }
        })
    }

    /// Like [`ContextTable::new`], but `f` is asked only for canonical contexts (every field valid,
    /// see [`MemoryModel::canonical`]); any other key gets the row of its canonical form.
    pub fn canonical(
        memory: MemoryModel,
        max_bits: u32,
        width: usize,
        mut f: impl FnMut(Context, &mut [f64]),
    ) -> Option<ContextTable> {
        let mut table = ContextTable::new(memory, max_bits, width, |_, _| {})?;
        // A key's canonical form field by field, each field's canonical value looked up by its
        // raw value and placed at its offset (a table's keys are at most 16 bits), where
        // `MemoryModel::canonical` decodes and re-packs a `u128`. The newest perception holds the
        // lowest bits: the keys go in blocks of its values, and a block whose other fields are
        // not all valid is its canonical block's copy, made in one move.
        let c = memory.coding;
        let placed: Vec<(u32, usize, Vec<usize>)> = memory
            .fields()
            .map(|(shift, bits, perception)| {
                let placed = (0..1u32 << bits)
                    .map(|v| {
                        let code = if perception {
                            c.canonical_perception(v)
                        } else {
                            u32::from(c.canonical_action(v as u8))
                        };
                        (code as usize) << shift
                    })
                    .collect();
                (shift, (1 << bits) - 1, placed)
            })
            .collect();
        let Some(((0, _, lowest), upper)) = placed.split_first() else {
            unreachable!("a memory has a perception, the lowest field");
        };
        let block = lowest.len();
        for start in (0..table.len()).step_by(block) {
            let canon_start = upper.iter().fold(0, |k, (shift, mask, placed)| {
                k | placed[(start >> shift) & mask]
            });
            // Canonicalising only lowers fields, so a canonical row is filled before it is read.
            if canon_start != start {
                table.values.copy_within(
                    canon_start * width..(canon_start + block) * width,
                    start * width,
                );
                continue;
            }
            for (v, &low) in lowest.iter().enumerate() {
                let (key, canon) = (start + v, start + low);
                debug_assert_eq!(canon, memory.canonical(Context(key as u128)).0 as usize);
                let row = key * width..(key + 1) * width;
                if canon == key {
                    f(Context(key as u128), &mut table.values[row]);
                } else {
                    // Entry by entry: a row is a few numbers, and `copy_within` calls `memmove`.
                    for i in 0..width {
                        table.values[row.start + i] = table.values[canon * width + i];
                    }
                }
            }
        }
        Some(table)
    }

    /// The numbers of each row.
    pub fn width(&self) -> usize {
        (self.geometry >> 32) as usize / std::mem::size_of::<f64>()
    }

    /// The row of a context of this memory (`None` for a key wider than the memory's bits). The
    /// bits above a key's lowest 64 are not read: no memory with a table has contexts that wide,
    /// and the memory's decoding never reads bits above its own fields (a field is a shift and a
    /// mask), so a key in range there is answered with the row its fields give. Testing the high
    /// half was a third of a decision tree's lookup in a cloned agent's loop (a `u128` compare is
    /// a load, a move and a subtract with borrow more than a `u64` one).
    #[inline]
    pub fn get(&self, ctx: Context) -> Option<&[f64]> {
        let key = ctx.0 as u64;
        if key >= self.geometry & u64::from(u32::MAX) {
            return None;
        }
        let width = self.width();
        debug_assert!(width > 0 && (key as usize + 1) * width <= self.values.len());
        // SAFETY: `values` holds `rows * width` numbers (made so, and a boxed slice) and
        // the stride is `width` numbers' bytes, so with the key below `rows` the row starts at
        // number `key * width` and its `width` numbers are inside `values`; a table with rows has
        // `width >= 1` (`new` makes a width of 0 the empty table). Measured on a decision tree's
        // lookups in a cloned agent's loop: the slice's own bounds check and its overflow test
        // were two thirds of a lookup; the test of the row's first entry in every `dist_of` of
        // it, which `width >= 1` drops, a sixth of what remained.
        unsafe {
            std::hint::assert_unchecked(width > 0);
            let row = self
                .values
                .as_ptr()
                .byte_add((key * (self.geometry >> 32)) as usize);
            Some(std::slice::from_raw_parts(row, width))
        }
    }

    /// `rows` and the stride of rows of `width` numbers, packed (see the field). A table has at
    /// most `2^MAX_TABLE_BITS` rows of at most `MAX_ACTIONS + 1` numbers: both fit 32 bits.
    fn geometry(rows: usize, width: usize) -> u64 {
        let stride = width * std::mem::size_of::<f64>();
        debug_assert!(rows <= 1 << MAX_TABLE_BITS && u32::try_from(stride).is_ok());
        (stride as u64) << 32 | rows as u64
    }

    /// A table of no rows: every key is outside it.
    pub fn empty() -> ContextTable {
        ContextTable {
            geometry: 0,
            values: Box::default(),
        }
    }

    /// The number of rows, `2^(5k + 3j)` for the thesis's sensor.
    pub fn len(&self) -> usize {
        (self.geometry & u64::from(u32::MAX)) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The bytes the rows occupy.
    pub fn heap_bytes(&self) -> usize {
        std::mem::size_of_val(&*self.values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// The cursor and the window agree on every context of every memory of at most 64 bits, on
        /// any coding, the unknown perception included; a wider memory has no cursor.
        #[test]
        fn the_cursor_follows_the_window(
            perceptions in 1u32..5000,
            actions in 1u8..=16,
            k in 1u8..12,
            j in 0u8..12,
            steps in proptest::collection::vec((0u32..=5001, 0u8..16), 0..40),
        ) {
            let coding = Coding::for_counts(perceptions, actions);
            let Ok(memory) = MemoryModel::with_coding(k, j, coding) else {
                return Ok(());
            };
            let Some(mut cursor) = memory.cursor() else {
                prop_assert!(memory.context_bits() > 64);
                return Ok(());
            };
            prop_assert!(memory.context_bits() <= 64);
            let mut window = memory.window();
            for (x, y) in steps {
                // Codes of the schema, or its unknown perception.
                let x = Perception::new(x.min(coding.unknown_perception()));
                let y = Action::new(y % actions);
                window.push_perception(x);
                cursor.push_perception(x);
                prop_assert_eq!(cursor.context(), memory.context(&window));
                window.push_action(y);
                cursor.push_action(y);
            }
            prop_assert_eq!(cursor.context(), memory.context(&window));
        }
    }

    fn p(code: u8) -> Perception {
        Perception::from_code(code).unwrap()
    }

    #[test]
    fn thesis_models_see_what_figure_1_shows() {
        let mut w = ContextWindow::new();
        w.push_perception(p(3));
        let m3 = MemoryModel::MODEL3;
        let c = m3.context(&w);
        assert_eq!(m3.perception(c, 0), Some(p(3)));
        assert_eq!(m3.perception(c, 1), None);
        assert_eq!(m3.action(c, 0), None);
        assert!(!m3.is_complete(c));
        assert!(MemoryModel::MODEL1.is_complete(MemoryModel::MODEL1.context(&w)));

        w.push_action(Action::LEFT);
        w.push_perception(p(9));
        let c = m3.context(&w);
        assert_eq!(m3.perception(c, 0), Some(p(9)));
        assert_eq!(m3.perception(c, 1), Some(p(3)));
        assert_eq!(m3.action(c, 0), Some(Action::LEFT));
        assert!(m3.is_complete(c));
        // Model 2 ignores the action: same perceptions, same context, whatever the action.
        let mut w2 = ContextWindow::new();
        w2.push_perception(p(3));
        w2.push_action(Action::UP);
        w2.push_perception(p(9));
        assert_eq!(
            MemoryModel::MODEL2.context(&w),
            MemoryModel::MODEL2.context(&w2)
        );
        assert_ne!(m3.context(&w), m3.context(&w2));
    }

    #[test]
    fn shorten_equals_the_shorter_memory() {
        let long = MemoryModel::new(6, 5).unwrap();
        let mut w = ContextWindow::new();
        for t in 0..9u8 {
            w.push_perception(p(t % 16));
            for short in [
                MemoryModel::MODEL1,
                MemoryModel::MODEL2,
                MemoryModel::MODEL3,
            ] {
                assert_eq!(long.shorten(long.context(&w), short), short.context(&w));
            }
            w.push_action(Action::GRID[usize::from(t % 5)]);
        }
    }

    #[test]
    fn parse_and_limits() {
        assert_eq!("3".parse::<MemoryModel>().unwrap(), MemoryModel::MODEL3);
        assert_eq!(
            "model2".parse::<MemoryModel>().unwrap(),
            MemoryModel::MODEL2
        );
        assert_eq!(
            "6,5".parse::<MemoryModel>().unwrap(),
            MemoryModel::new(6, 5).unwrap()
        );
        assert_eq!("k6j5".parse::<MemoryModel>().unwrap().to_string(), "k6j5");
        assert!("0,1".parse::<MemoryModel>().is_err());
        // 5 bits per perception, 3 per action, 128 in all.
        assert!("26,0".parse::<MemoryModel>().is_err());
        assert!("25,1".parse::<MemoryModel>().is_ok());
        assert!("24,3".parse::<MemoryModel>().is_err());
        assert!("x".parse::<MemoryModel>().is_err());
        assert_eq!(MemoryModel::MODEL3.state_count(), 16 * 16 * 5);
        assert_eq!(MemoryModel::MODEL3.first_complete_step(), 1);
        assert_eq!(MemoryModel::new(6, 5).unwrap().first_complete_step(), 5);
    }

    #[test]
    fn invalid_memories_do_not_deserialise() {
        #[derive(Debug, Deserialize)]
        struct Config {
            #[allow(dead_code)]
            memory: MemoryModel,
        }
        let ok: Config = toml::from_str("memory = { perceptions = 2, actions = 1 }").unwrap();
        assert_eq!(ok.memory, MemoryModel::MODEL3);
        for (text, want) in [
            ("memory = { perceptions = 26, actions = 0 }", "130 bits"),
            ("memory = { perceptions = 0, actions = 1 }", "k >= 1"),
            ("memory = { perceptions = 24, actions = 3 }", "129 bits"),
            (
                "memory = { perceptions = 1, actions = 0, k = 1 }",
                "unknown field",
            ),
        ] {
            let e = toml::from_str::<Config>(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
            assert!(e.contains("line 1"), "{text}: {e}");
        }
        let e = serde_json::from_str::<MemoryModel>(r#"{"perceptions": 0, "actions": 0}"#);
        assert!(e.is_err());
        let json = serde_json::to_string(&MemoryModel::MODEL3).unwrap();
        assert_eq!(json, r#"{"perceptions":2,"actions":1}"#);
        assert_eq!(
            serde_json::from_str::<MemoryModel>(&json).unwrap(),
            MemoryModel::MODEL3
        );
    }

    #[test]
    fn raw_fields_agree_with_the_decoders() {
        let m = MemoryModel::new(3, 2).unwrap();
        let mut w = ContextWindow::new();
        for t in 0..10u8 {
            w.push_perception(p((t * 7) % 16));
            let ctx = m.context(&w);
            assert_eq!(m.canonical(ctx), ctx);
            assert!(m.check_context(ctx.0).is_ok());
            for i in 0..m.perceptions() {
                let want = m.perception(ctx, i).map_or(NO_PERCEPTION, |x| x.code());
                assert_eq!(m.perception_code(ctx, i), want);
            }
            for i in 0..m.actions() {
                let want = m.action(ctx, i).map_or(NO_ACTION, |y| y.code());
                assert_eq!(m.action_code(ctx, i), want);
            }
            w.push_action(Action::GRID[usize::from(t % 5)]);
        }
        assert_eq!(m.context_bits(), 21);
        let m3 = MemoryModel::MODEL3;
        // Perception field 31, action field 7: not codes, read as padding by `canonical`.
        let bad = Context(31 | (3 << 5) | (7 << 10));
        assert!(
            m3.check_context(bad.0)
                .unwrap_err()
                .contains("perception field 0")
        );
        assert_eq!(m3.canonical(bad), Context(16 | (3 << 5) | (5 << 10)));
        assert!(
            m3.check_context(1 << 13)
                .unwrap_err()
                .contains("above the 13 bits")
        );
        assert!(
            m3.check_context(6 << 10)
                .unwrap_err()
                .contains("action field 0")
        );
    }

    #[test]
    fn validity_is_what_the_check_accepts() {
        // Every 13-bit key of Model 3 and keys above it: the quiet test and the check agree.
        let m3 = MemoryModel::MODEL3;
        let mut invalid = 0;
        for key in (0..1u128 << 13).chain([1 << 13, 1 << 40, u128::MAX]) {
            assert_eq!(
                m3.is_valid_context(key),
                m3.check_context(key).is_ok(),
                "{key}"
            );
            invalid += usize::from(!m3.is_valid_context(key));
        }
        // 32 * 32 * 8 keys, of which 18 * 18 * 6 hold codes (a perception, padding or unknown).
        assert_eq!(invalid, 32 * 32 * 8 - 18 * 18 * 6 + 3);
    }

    #[test]
    fn trackers_follow_the_contexts_of_their_memory() {
        // A cursor for a memory of at most 64 bits, a window beyond (12 perceptions and 12
        // actions of the thesis's sensor take 96 bits): both give what the window gives.
        for m in [MemoryModel::MODEL3, MemoryModel::new(12, 12).unwrap()] {
            let mut tracker = ContextTracker::new(m);
            assert_eq!(
                matches!(tracker, ContextTracker::Cursor(_)),
                m.context_bits() <= 64
            );
            let mut w = m.window();
            for t in 0..40usize {
                let x = p(((t * 7 + t / 3) % 16) as u8);
                tracker.push_perception(x);
                w.push_perception(x);
                assert_eq!(tracker.context(), m.context(&w), "{m} step {t}");
                let y = Action::GRID[(t * 3) % 5];
                tracker.push_action(y);
                w.push_action(y);
            }
        }
    }

    #[test]
    fn back_off_drops_the_oldest_element() {
        let chain: Vec<String> =
            std::iter::successors(Some(MemoryModel::new(2, 3).unwrap()), |m| m.shorter())
                .map(|m| m.to_string())
                .collect();
        // Model 3 keeps its action: (2, 1) drops the older perception, as the transducer backs off.
        assert_eq!(chain, ["k2j3", "k2j2", "model3", "k1j1", "model1"]);
        assert_eq!(MemoryModel::MODEL1.shorter(), None);
    }

    #[test]
    fn context_tables_cover_every_key() {
        let m = MemoryModel::MODEL3;
        let key = |c: Context, row: &mut [f64]| {
            row[0] = c.0 as f64;
            row[1] = -(c.0 as f64);
        };
        let all =
            ContextTable::new(m, MAX_TABLE_BITS, 2, |c, row| key(m.canonical(c), row)).unwrap();
        assert_eq!(all.len(), 1 << 13);
        assert_eq!(all.width(), 2);
        let mut asked = 0;
        let canon = ContextTable::canonical(m, MAX_TABLE_BITS, 2, |c, row| {
            assert_eq!(m.canonical(c), c, "asked only for canonical contexts");
            asked += 1;
            key(c, row)
        })
        .unwrap();
        // Each canonical context once: 16 codes, the padding and the unknown per perception, 5
        // codes and the padding per action.
        assert_eq!(asked, 18 * 18 * 6);
        for k in 0..1u128 << 13 {
            let c = m.canonical(Context(k)).0 as f64;
            assert_eq!(all.get(Context(k)), Some(&[c, -c][..]));
            assert_eq!(canon.get(Context(k)), all.get(Context(k)));
        }
        // Other shapes: every key's row is its canonical context's, each asked once.
        for (m, canonical) in [
            (MemoryModel::MODEL1, 18),
            (MemoryModel::new(2, 2).unwrap(), 18 * 18 * 6 * 6),
        ] {
            let mut asked = 0;
            let t = ContextTable::canonical(m, MAX_TABLE_BITS, 2, |c, row| {
                assert_eq!(m.canonical(c), c);
                asked += 1;
                key(c, row)
            })
            .unwrap();
            assert_eq!(asked, canonical);
            for k in 0..1u128 << m.context_bits() {
                let c = m.canonical(Context(k)).0 as f64;
                assert_eq!(t.get(Context(k)), Some(&[c, -c][..]));
            }
        }
        assert_eq!(all.get(Context(1 << 13)), None);
        assert_eq!(all.get(Context(u128::MAX)), None);
        // Bits above the lowest 64 are not read: the key's fields give its row, as its decoding.
        assert_eq!(all.get(Context((1 << 64) | 5)), all.get(Context(5)));
        assert_eq!(all.get(Context((1 << 64) | (1 << 13))), None);
        assert_eq!(
            m.canonical(Context((1 << 64) | 5)),
            m.canonical(Context(5)),
            "the memory's decoding does not read them either"
        );
        assert_eq!(ContextTable::empty().get(Context(0)), None);
        // A width of 0 is the empty table: no key has a row of nothing.
        let narrow = ContextTable::new(MemoryModel::MODEL1, MAX_TABLE_BITS, 0, key).unwrap();
        assert!(narrow.is_empty());
        assert_eq!(narrow.get(Context(0)), None);
        assert_eq!(narrow.get(Context(31)), None);
        let one = ContextTable::new(MemoryModel::MODEL1, MAX_TABLE_BITS, 1, |c, row| {
            row[0] = c.0 as f64
        })
        .unwrap();
        assert_eq!(one.get(Context(31)), Some(&[31.0][..]));
        assert_eq!(one.get(Context(32)), None);
        assert_eq!(all.heap_bytes(), (2 * 8) << 13);
        assert!(ContextTable::new(m, 12, 2, key).is_none());
        assert!(ContextTable::new(MemoryModel::new(3, 1).unwrap(), 64, 2, key).is_none());
    }
}
