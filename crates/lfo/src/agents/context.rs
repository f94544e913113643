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

const PERCEPTION_BITS: u32 = 5;
const ACTION_BITS: u32 = 3;
/// The padding perception code, "before the start of the trace".
const NO_PERCEPTION: u64 = 16;
/// The padding action code.
const NO_ACTION: u64 = 5;

/// How much of the past a context holds: the last `perceptions` perceptions (the current one
/// included) and the last `actions` actions (before the current step).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct MemoryModel {
    pub perceptions: u8,
    pub actions: u8,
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
        mask(u32::from(self.perceptions) * PERCEPTION_BITS)
    }

    fn action_mask(self) -> u64 {
        mask(u32::from(self.actions) * ACTION_BITS)
    }

    /// The context this memory sees in a window.
    #[inline]
    pub fn context(self, window: &ContextWindow) -> Context {
        let shift = u32::from(self.perceptions) * PERCEPTION_BITS;
        let actions = window.actions & self.action_mask();
        // `checked_shl` keeps a (k, 0) memory of 64 perception bits well defined.
        let high = actions.checked_shl(shift).unwrap_or(0);
        Context(window.perceptions & self.perception_mask() | high)
    }

    /// The `i`-th most recent perception of a context (`i = 0` is `x_t`), `None` before the start.
    pub fn perception(self, ctx: Context, i: u8) -> Option<Perception> {
        debug_assert!(i < self.perceptions);
        let code = (ctx.0 >> (u32::from(i) * PERCEPTION_BITS)) & 0x1F;
        (code != NO_PERCEPTION).then(|| Perception::from_code(code as u8).expect("5-bit code"))
    }

    /// The `i`-th most recent action of a context (`i = 0` is `y_{t-1}`), `None` before the start.
    pub fn action(self, ctx: Context, i: u8) -> Option<Action> {
        debug_assert!(i < self.actions);
        let shift = u32::from(self.perceptions) * PERCEPTION_BITS + u32::from(i) * ACTION_BITS;
        let code = (ctx.0 >> shift) & 0x7;
        (code != NO_ACTION).then(|| Action::from_code(code as u8).expect("3-bit code"))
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
        let shift = u32::from(self.perceptions) * PERCEPTION_BITS;
        let actions = ctx.0.checked_shr(shift).unwrap_or(0);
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
            perceptions |= NO_PERCEPTION << (i * PERCEPTION_BITS);
        }
        let mut actions = 0;
        for i in 0..(64 / ACTION_BITS) {
            actions |= NO_ACTION << (i * ACTION_BITS);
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
}
