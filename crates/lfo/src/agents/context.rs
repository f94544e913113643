//! Memory models and contexts: what an agent or a learner remembers of the trace so far.
//!
//! The thesis has three memory models (Section 2): Model 1 sees `x_t`; Model 2 `(x_{t-1}, x_t)`;
//! Model 3 `(x_{t-1}, y_{t-1}, x_t)`. We generalise them to the last `k` perceptions and the last `j`
//! actions, so that longer memory is one argument: Model 1 = (1,0), Model 2 = (2,0), Model 3 = (2,1).
//!
//! A context is packed into one `u64`: 5 bits per perception (codes 0..15, and 16 for "before the
//! start of the trace") and 3 bits per action (0..4, and 5 for "before the start"), the newest
//! perception in the lowest bits, the actions above the perceptions. Packing makes a context a cheap
//! hash key for sparse counts, and a shorter memory (for back-off) is a bit mask of a longer one.

use crate::error::{Error, Result};
use crate::world::{Action, Perception};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Width of a perception field (codes 0..15 and the padding 16).
pub const PERCEPTION_BITS: u32 = 5;
/// Width of an action field (codes 0..4 and the padding 5).
pub const ACTION_BITS: u32 = 3;
/// The padding perception code, "before the start of the trace".
pub const NO_PERCEPTION: u8 = 16;
/// The padding action code.
pub const NO_ACTION: u8 = 5;

/// How much of the past a context holds: the last `perceptions` perceptions (the current one
/// included) and the last `actions` actions (before the current step).
///
/// The fields are private and every way in (the constructor, parsing, serde) checks them: a
/// memory always has `k >= 1` and packs into 64 bits, so no code below has to guard against
/// `k = 0` or an over-wide shift.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "MemoryFields", into = "MemoryFields")]
pub struct MemoryModel {
    perceptions: u8,
    actions: u8,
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
    };
    /// Thesis Model 2: `(x_{t-1}, x_t)`.
    pub const MODEL2: MemoryModel = MemoryModel {
        perceptions: 2,
        actions: 0,
    };
    /// Thesis Model 3: `(x_{t-1}, y_{t-1}, x_t)`.
    pub const MODEL3: MemoryModel = MemoryModel {
        perceptions: 2,
        actions: 1,
    };
    /// The three thesis models in order.
    pub const THESIS: [MemoryModel; 3] = [Self::MODEL1, Self::MODEL2, Self::MODEL3];

    /// A memory of `k >= 1` perceptions and `j` actions, if it packs into 64 bits (`5k + 3j <= 64`).
    pub fn new(perceptions: u8, actions: u8) -> Result<MemoryModel> {
        let bits = u32::from(perceptions) * PERCEPTION_BITS + u32::from(actions) * ACTION_BITS;
        if perceptions == 0 {
            return Err(Error::Invalid(
                "a memory model needs at least the current perception (k >= 1)".into(),
            ));
        }
        if bits > 64 {
            return Err(Error::Invalid(format!(
                "memory of {perceptions} perceptions and {actions} actions needs {bits} bits; \
                 at most 64 (5 per perception, 3 per action)"
            )));
        }
        Ok(MemoryModel {
            perceptions,
            actions,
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

    /// The width of a packed context, `5k + 3j` bits (at most 64).
    #[inline]
    pub fn context_bits(self) -> u32 {
        u32::from(self.perceptions) * PERCEPTION_BITS + u32::from(self.actions) * ACTION_BITS
    }

    /// The offset of the `i`-th newest perception field.
    #[inline]
    pub fn perception_shift(self, i: u8) -> u32 {
        u32::from(i) * PERCEPTION_BITS
    }

    /// The offset of the `i`-th newest action field (the actions lie above the perceptions).
    #[inline]
    pub fn action_shift(self, i: u8) -> u32 {
        u32::from(self.perceptions) * PERCEPTION_BITS + u32::from(i) * ACTION_BITS
    }

    /// The raw `i`-th perception field of a context: 0..15, the padding 16, or above for a
    /// context no window produces.
    #[inline]
    pub fn perception_code(self, ctx: Context, i: u8) -> u8 {
        debug_assert!(i < self.perceptions);
        ((ctx.0 >> self.perception_shift(i)) & 0x1F) as u8
    }

    /// The raw `i`-th action field of a context: 0..4, the padding 5, or 6..7.
    #[inline]
    pub fn action_code(self, ctx: Context, i: u8) -> u8 {
        debug_assert!(i < self.actions);
        ((ctx.0 >> self.action_shift(i)) & 0x7) as u8
    }

    /// Checks that a packed context is one this memory can produce: every perception field a code
    /// 0..15 or the padding 16, every action field 0..4 or the padding 5, no bits above the fields.
    pub fn check_context(self, ctx: u64) -> std::result::Result<(), String> {
        for i in 0..self.perceptions {
            if self.perception_code(Context(ctx), i) > NO_PERCEPTION {
                return Err(format!("context {ctx}: perception field {i} is not 0..16"));
            }
        }
        for i in 0..self.actions {
            if self.action_code(Context(ctx), i) > NO_ACTION {
                return Err(format!("context {ctx}: action field {i} is not 0..5"));
            }
        }
        let bits = self.context_bits();
        if bits < 64 && ctx >> bits != 0 {
            return Err(format!(
                "context {ctx}: bits set above the {bits} bits of {self}"
            ));
        }
        Ok(())
    }

    /// The same context with every invalid field read as padding and the bits above the memory
    /// cleared: two contexts with the same canonical form hold the same perceptions and actions.
    pub fn canonical(self, ctx: Context) -> Context {
        let mut out = 0u64;
        for i in 0..self.perceptions {
            let code = self.perception_code(ctx, i).min(NO_PERCEPTION);
            out |= u64::from(code) << self.perception_shift(i);
        }
        for i in 0..self.actions {
            let code = self.action_code(ctx, i).min(NO_ACTION);
            out |= u64::from(code) << self.action_shift(i);
        }
        Context(out)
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

    /// Number of distinct complete contexts, `|Q|` of the thesis: `16^k * 5^j`.
    pub fn state_count(self) -> u128 {
        16u128.pow(u32::from(self.perceptions)) * 5u128.pow(u32::from(self.actions))
    }

    fn perception_mask(self) -> u64 {
        mask(self.action_shift(0))
    }

    fn action_mask(self) -> u64 {
        mask(u32::from(self.actions) * ACTION_BITS)
    }

    /// The context this memory sees in a window.
    #[inline]
    pub fn context(self, window: &ContextWindow) -> Context {
        let shift = self.action_shift(0);
        let actions = window.actions & self.action_mask();
        // `checked_shl` keeps a (k, 0) memory of 64 perception bits well defined.
        let high = actions.checked_shl(shift).unwrap_or(0);
        Context(window.perceptions & self.perception_mask() | high)
    }

    /// The `i`-th most recent perception of a context (`i = 0` is `x_t`), `None` before the start.
    pub fn perception(self, ctx: Context, i: u8) -> Option<Perception> {
        let code = self.perception_code(ctx, i);
        (code != NO_PERCEPTION).then(|| Perception::from_code(code).expect("5-bit code"))
    }

    /// The `i`-th most recent action of a context (`i = 0` is `y_{t-1}`), `None` before the start.
    pub fn action(self, ctx: Context, i: u8) -> Option<Action> {
        let code = self.action_code(ctx, i);
        (code != NO_ACTION).then(|| Action::from_code(code).expect("3-bit code"))
    }

    /// Whether the context holds no padding.
    pub fn is_complete(self, ctx: Context) -> bool {
        self.perception(ctx, self.perceptions - 1).is_some()
            && (self.actions == 0 || self.action(ctx, self.actions - 1).is_some())
    }

    /// The context of a shorter memory `to` (`to.perceptions <= self.perceptions`, likewise actions):
    /// the most recent part of `ctx`.
    pub fn shorten(self, ctx: Context, to: MemoryModel) -> Context {
        debug_assert!(to.perceptions <= self.perceptions && to.actions <= self.actions);
        let actions = ctx.0.checked_shr(self.action_shift(0)).unwrap_or(0);
        let window = ContextWindow {
            perceptions: ctx.0,
            actions,
        };
        to.context(&window)
    }
}

fn mask(bits: u32) -> u64 {
    if bits >= 64 {
        u64::MAX
    } else {
        (1u64 << bits) - 1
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

/// A packed context; decode it with its [`MemoryModel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Context(pub u64);

/// The recent past of a trace, as long as any memory model can use: push `x_t` before asking for
/// the context of step `t`, and `y_t` after.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContextWindow {
    perceptions: u64,
    actions: u64,
}

impl Default for ContextWindow {
    fn default() -> Self {
        ContextWindow::new()
    }
}

impl ContextWindow {
    /// The window at the start of a trace: all padding.
    pub fn new() -> Self {
        let mut perceptions = 0;
        for i in 0..(64 / PERCEPTION_BITS) {
            perceptions |= u64::from(NO_PERCEPTION) << (i * PERCEPTION_BITS);
        }
        let mut actions = 0;
        for i in 0..(64 / ACTION_BITS) {
            actions |= u64::from(NO_ACTION) << (i * ACTION_BITS);
        }
        ContextWindow {
            perceptions,
            actions,
        }
    }

    #[inline]
    pub fn push_perception(&mut self, x: Perception) {
        self.perceptions = self.perceptions << PERCEPTION_BITS | u64::from(x.code());
    }

    #[inline]
    pub fn push_action(&mut self, y: Action) {
        self.actions = self.actions << ACTION_BITS | u64::from(y.code());
    }
}

/// A value precomputed for every packed context of a small memory: the key is the context itself,
/// padding and invalid fields included (a table over `2^(5k + 3j)` entries), so a lookup is one
/// index and answers for any `Context` the memory can hold.
#[derive(Debug, Clone, PartialEq)]
pub struct ContextTable<T> {
    memory: MemoryModel,
    values: Vec<T>,
}

/// The widest memory, in context bits, that gets a [`ContextTable`] (the thesis's Models 1-3 need 5,
/// 10 and 13 bits; 2^16 distributions of 40 bytes are 2.6 MB).
pub const MAX_TABLE_BITS: u32 = 16;

impl<T> ContextTable<T> {
    /// `f` of every packed key of `memory`, or `None` when its contexts are wider than `max_bits`
    /// (at most [`MAX_TABLE_BITS`]).
    pub fn new(
        memory: MemoryModel,
        max_bits: u32,
        f: impl FnMut(Context) -> T,
    ) -> Option<ContextTable<T>> {
        let bits = memory.context_bits();
        (bits <= max_bits.min(MAX_TABLE_BITS)).then(|| ContextTable {
            memory,
            values: (0..1u64 << bits).map(Context).map(f).collect(),
        })
    }

    /// Like [`ContextTable::new`], but `f` is asked only for canonical contexts (every field valid,
    /// see [`MemoryModel::canonical`]); any other key gets the value of its canonical form.
    pub fn canonical(
        memory: MemoryModel,
        max_bits: u32,
        mut f: impl FnMut(Context) -> T,
    ) -> Option<ContextTable<T>>
    where
        T: Clone,
    {
        let bits = memory.context_bits();
        if bits > max_bits.min(MAX_TABLE_BITS) {
            return None;
        }
        let mut values: Vec<T> = Vec::with_capacity(1 << bits);
        for key in 0..1u64 << bits {
            let canon = memory.canonical(Context(key));
            // Canonicalising only lowers fields, so the canonical key is already filled.
            let v = if canon.0 == key {
                f(canon)
            } else {
                values[canon.0 as usize].clone()
            };
            values.push(v);
        }
        Some(ContextTable { memory, values })
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    /// The value of a context of this memory (`None` for a key wider than the memory's bits).
    #[inline]
    pub fn get(&self, ctx: Context) -> Option<&T> {
        usize::try_from(ctx.0).ok().and_then(|i| self.values.get(i))
    }

    /// The number of entries, `2^(5k + 3j)`.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// The bytes the values occupy (not counting what they point to).
    pub fn heap_bytes(&self) -> usize {
        self.values.capacity() * std::mem::size_of::<T>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

        w.push_action(Action::Left);
        w.push_perception(p(9));
        let c = m3.context(&w);
        assert_eq!(m3.perception(c, 0), Some(p(9)));
        assert_eq!(m3.perception(c, 1), Some(p(3)));
        assert_eq!(m3.action(c, 0), Some(Action::Left));
        assert!(m3.is_complete(c));
        // Model 2 ignores the action: same perceptions, same context, whatever the action.
        let mut w2 = ContextWindow::new();
        w2.push_perception(p(3));
        w2.push_action(Action::Up);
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
            w.push_action(Action::ALL[usize::from(t % 5)]);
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
        assert!("13,0".parse::<MemoryModel>().is_err());
        assert!("12,1".parse::<MemoryModel>().is_ok());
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
            ("memory = { perceptions = 20, actions = 0 }", "100 bits"),
            ("memory = { perceptions = 0, actions = 1 }", "k >= 1"),
            ("memory = { perceptions = 12, actions = 2 }", "66 bits"),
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
            w.push_action(Action::ALL[usize::from(t % 5)]);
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
        let all = ContextTable::new(m, MAX_TABLE_BITS, |c| m.canonical(c)).unwrap();
        assert_eq!(all.len(), 1 << 13);
        let canon = ContextTable::canonical(m, MAX_TABLE_BITS, |c| c).unwrap();
        for key in 0..1u64 << 13 {
            assert_eq!(all.get(Context(key)), canon.get(Context(key)));
        }
        assert_eq!(all.get(Context(1 << 13)), None);
        assert!(ContextTable::new(m, 12, |c| c).is_none());
        assert!(ContextTable::new(MemoryModel::new(3, 1).unwrap(), 64, |c| c).is_none());
    }
}
