//! Context learning: a context model whose shape, which past perceptions and actions matter, is
//! learned per strategy instead of fixed (issue 10, item 3).
//!
//! **History features.** A step's candidate context is drawn from features defined for any
//! behaviour, none for a particular strategy ([`Feature`], [`candidates`]):
//! - `x0 .. x{k-1}`: the last `k` perceptions (`x0 = x_t`), and `y1 .. yj`: the last `j` actions,
//!   the window of the memory model `(k, j)` the learner is trained with, read through the packed
//!   [`Context`] of `agents::context`;
//! - `d1 .. dr`: the last `r` *distinct* actions, the actions of the last runs of the
//!   run-length-compressed action history (`d1` is `y_{t-1}`, offered only when the window has no
//!   action; `d2` is the action before the last change, ...): a heading or side that persists
//!   through a long run is here, where no fixed window of a few steps can see it;
//! - `p0 .. p<n-1>`: the value of each of the schema's `n` perception features in `x_t`, when it
//!   has 2 to [`MAX_PARTS`] (the thesis's up, down, left and right bits): a behaviour that reads
//!   one sensor of several needs no guess at perceptions its training never showed. Offered to
//!   the evidence step only, in shapes that make the data deterministic (see [`select`] and
//!   [`shortest_code`]);
//! - `len`: the current run's length binned 1, 2, 3-4, 5+;
//! - `rcmp`: the current run's length against the last run's (shorter, as long, longer) and
//!   whether the two runs before it were as long as each other: legs that repeat or grow (a
//!   spiral's 1, 1, 2, 2, 3, 3) turn where it changes, at any length;
//! - `xrun`: the perception at the last action change (the step that began the current run);
//! - `vert`, `horz`: the last vertical and the last horizontal move, however long ago (offered
//!   when the schema's actions include `up` and `down`, `left` and `right`);
//! - `hpar`, `vpar`: the parity of the horizontal moves since the last vertical one, and of the
//!   vertical moves since the last horizontal one (2 before any move): a sweep that turns round
//!   at every sideways step has its direction in `vert` and `hpar` (offered with both axes).
//!
//! **Any schema.** The values are the schema's codes: a perception feature takes `|X| + 2` values
//! (the schema's perceptions, padding "before the trace's start" `|X|`, the unknown perception
//! `|X| + 1`), an action feature `|Y| + 1`. Each feature gets the bits its values need (5 for the
//! thesis's perceptions, 3 for its actions) and a shape's context, tagged with one of its `2^8`
//! sub-shapes, packs into a `u64`: [`KEY_BITS`] bits for the values. The selection offers a feature
//! only while the shape's key has room for it, so on a schema of `2^31` perceptions a shape holds
//! one perception feature (32 bits) and the action features, not three perceptions: a stated
//! limit of the search (such contexts would almost never repeat anyway), never a refusal.
//!
//! **Which shape: greedy forward selection by held-out likelihood.** Starting from the empty
//! context, each round adds the candidate feature that most raises the cross-validated
//! log-likelihood of the actions, and stops when the best one does not beat its baseline by more
//! than `min_gain` nats per observation (or at `max_features`). The folds are whole traces (each
//! training trace is an episode on its own map, so a fold held out is a map never seen: the
//! generalisation recognition on new maps needs), assigned by a permutation fixed by the seed when
//! there are more traces than folds; a single trace is cut into contiguous blocks. The criterion is
//! Witten-Bell over the chain of selected prefixes, each held-out step backing off to its held-out
//! distribution of the shape one shorter; the baseline is the better of the current shape and the
//! current shape with its last level repeated (a feature that splits nothing), because under
//! Witten-Bell each extra level moves a deterministic context's mass further toward its action and
//! any feature would otherwise "gain" on a deterministic strategy.
//!
//! **The evidence step** ([`shortest_code`]): every shape of at most `max_features` candidates
//! with enough observations per context is coded, and the one under which the training actions
//! have the shortest code (the Bayesian evidence, a uniform prior on which actions a context uses
//! and the Jeffreys prior on their proportions) replaces the greedy one, since held-out
//! likelihood on the training maps cannot tell an aliased shape from a behaviour's state: a
//! deterministic behaviour's shortest code is its fewest contexts that explain it exactly, and a
//! behaviour deterministic but for a coin at a few decision points gets the same state. A shape
//! still mixed somewhere replaces the greedy one only if it predicts the held-out folds at least
//! as well.
//!
//! Why this and not Context Tree Weighting: CTW mixes the trees of one fixed variable order (it can
//! drop `x_{t-1}` only after every variable ordered after it), and the point here is that the order
//! is unknown (Crash needs `y_{t-1}`, not `x_{t-1}`); selection by held-out likelihood picks the
//! variables, costs one counting pass per candidate and round (milliseconds on 9000
//! observations), and yields one readable shape per strategy for the study table. Greedy search can
//! miss features that help only together (an XOR), and the held-out maps are the training maps, so
//! a feature that helps on them and not on other maps can still be chosen: both are stated limits.
//!
//! **Smoothing: Witten-Bell over the lattice of sub-shapes.** Every subset `A` of the chosen
//! features is a sub-shape; `P_{} = WB(unigram, uniform 1/5)` and, for `A` non-empty,
//! `P_A(y | c) = (C_A(c, y) + T_A(c) L_A(y | c)) / (C_A(c) + T_A(c))`, with `T` the number of
//! distinct actions seen after the context and `L_A = sum_f w_{A,f} P_{A - {f}}` a mixture of its
//! parents (each drops one feature `f` of `A`); a context never seen uses `L_A` unchanged. So a
//! context unseen on a new map backs off along every axis at once, not along one fixed order, and
//! is never much worse than its best-weighted sub-context: for Crash an unseen `(y_{t-1}, x_t)`
//! keeps both the previous move's and the perception's evidence. The current perception `x_t` is
//! read by its parts when the schema has them ([`by_parts`]), so that it too drops one part (one
//! obstacle bit) at a time rather than whole. The weights `w` are learned
//! ([`Backoff`]: held-out likelihood over the training maps' folds, bottom-up over the lattice),
//! since which feature is harmless to drop differs per behaviour; the mean of the parents, used
//! before, paid for the useless ones at every level (Spiral's model scored new maps at 0.43 nats
//! per step statically, the transducer's chain at 0.08). (A chain along the selection order, and a
//! product of the parents, were measured too: the product was catastrophic where one parent is
//! confidently wrong; the chain helped Spiral and cost Crash and Walk.) Every probability is
//! positive.
//!
//! **Scores.** `log P(y_t | c_t)` over every step (the features' padding at the trace's start is a
//! value like any other), natural logs, no next-perception term: comparable with the transducer's.
//! With `adaptive` (the default) the score is *prequential*: step `t`'s probability is the
//! model's predictive given the training data and the trace's own steps before `t`. The full
//! context's training counts and the trace's counts so far are added and smoothed by the same
//! Witten-Bell over the same back-off, the weighted mixture of its sub-contexts' training
//! distributions, which stays fixed. A context the trace has not met yet scores as without
//! `adaptive`. Why: a test trace comes from a map never seen, and a deterministic strategy meets
//! contexts its training never showed (it ran its few cycles on six maps). Scored statically, each
//! recurrence of such a context costs the back-off again, and the random twin, whose training saw
//! those contexts, wins. Scored prequentially, a strategy that repeats itself in a new context
//! pays for the context about once (Witten-Bell with one distinct action gives `(n + L) / (n + 1)`
//! to the `n+1`-th repeat), while a model whose training saw the context many times barely moves. This is the posterior predictive
//! of the counts, the quantity recognition by likelihood asks for. Measured on the default
//! reproduction (Testing Group 2, model1): mean diagonal 0.900 static, 0.978 adaptive; Crash 0.79
//! to 0.96 (details in the docs).
//! **Acting.** The clone keeps the history it needs ([`History`]) as it acts and observes. Where its
//! context was seen in training always followed by the same action it takes that action (the data
//! say the behaviour is deterministic there); elsewhere it samples the distribution, even when
//! every training context was deterministic: an unseen context's argmax is a guess, and a
//! deterministic guess that leaves the robot where it was (a blocked move) repeats forever, where a
//! sample leaves after a few steps. So the clone is always stochastic for predictive accuracy,
//! whose expectation it reports (1 at its deterministic contexts).

mod backoff;
pub use backoff::Backoff;

use super::counts::FxHashMap;
use crate::agents::{
    ActionDist, Behaviour, Context, ContextWindow, MemoryModel, Strategy, argmax, sample,
    uniform_dist,
};
use crate::error::{Error, Result};
use crate::learn::memo::SharedMemo;
use crate::learn::model_file::StoredModel;
use crate::learn::{
    FixedSteps, Learner, Reweighable, Score, SequenceModel, StepFactors, Structure,
    log_probs_of_steps, score_and_log_probs_of_steps, score_of_steps,
};
use crate::trace::Trace;
use crate::world::{Action, MAX_ACTIONS, Perception, Schema};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::fmt;
use std::ops::Range;
use std::str::FromStr;
use std::sync::Arc;

/// The most perception features a schema may have for each to be a history feature of its own.
pub const MAX_PARTS: u8 = 8;
/// The most distinct-action features (`d1 .. d8`).
pub const MAX_RUNS: u8 = 8;
/// The most features in a shape: the lattice of its sub-shapes has `2^8 = 256` members, and a
/// context tagged with its sub-shape (8 bits) fits a `u64` key.
pub const MAX_FEATURES: u8 = 8;
/// The bits of a key that hold the values of a shape's context; the sub-shape tag follows them.
pub const KEY_BITS: u32 = 64 - MAX_FEATURES as u32;
/// Where a lattice key's sub-shape tag starts.
const SUBSET_SHIFT: u32 = KEY_BITS;
/// The most folds.
pub const MAX_FOLDS: u8 = 64;
/// The padding of the run-length feature (no action yet).
const NO_RUN: u32 = 4;
/// [`Feature::RunRhythm`]'s value before two runs: after its six (3 orders x 2).
const NO_RHYTHM: u32 = 6;

/// What the features' values range over, from the schema: `|X|`, `|Y|`, and which actions are
/// vertical and horizontal moves (bit `a` set for action code `a`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Space {
    perceptions: u32,
    actions: u8,
    vertical: u16,
    horizontal: u16,
    /// The schema's perception features, when there are 2 to [`MAX_PARTS`] (0 otherwise), and
    /// each one's number of values and stride in the perception's code.
    parts: u8,
    part_radix: [u32; MAX_PARTS as usize],
    part_stride: [u32; MAX_PARTS as usize],
}

impl Space {
    pub fn of(schema: &Schema) -> Space {
        let axis = |a: &str, b: &str| match (schema.action(a), schema.action(b)) {
            (Some(a), Some(b)) => 1u16 << a.code() | 1u16 << b.code(),
            _ => 0,
        };
        let features = schema.features();
        let mut part_radix = [0; MAX_PARTS as usize];
        let mut part_stride = [0; MAX_PARTS as usize];
        let parts = if (2..=usize::from(MAX_PARTS)).contains(&features.len()) {
            // The code is mixed radix, the first feature most significant.
            let mut stride = 1u32;
            for (i, f) in features.iter().enumerate().rev() {
                part_radix[i] = f.values.len() as u32;
                part_stride[i] = stride;
                stride = stride.saturating_mul(part_radix[i]);
            }
            features.len() as u8
        } else {
            0
        };
        Space {
            perceptions: schema.perception_count(),
            actions: schema.action_count() as u8,
            vertical: axis("up", "down"),
            horizontal: axis("left", "right"),
            parts,
            part_radix,
            part_stride,
        }
    }

    /// The padding perception value ("before the trace's start"): `|X|`.
    fn no_perception(self) -> u32 {
        self.perceptions
    }

    /// The padding action value: `|Y|`.
    fn no_action(self) -> u8 {
        self.actions
    }
}

/// One history feature (see the module notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Feature {
    /// `x_{t-i}`: the perception `i` steps back (`0` is the current one).
    Perception(u8),
    /// `y_{t-i}`, `i >= 1`.
    Action(u8),
    /// The `i`-th most recent distinct action (`i >= 1`; `1` is `y_{t-1}`).
    Distinct(u8),
    /// The length of the current run of `y_{t-1}`, binned 1, 2, 3-4, 5+.
    RunLength,
    /// The perception at the step that began the current run.
    RunStart,
    /// The last vertical move (up or down), whenever it was.
    LastVertical,
    /// The last horizontal move (left or right), whenever it was.
    LastHorizontal,
    /// The value of the schema's perception feature `i` in `x_t` (`p0` is the first feature),
    /// offered when the schema has 2 to [`MAX_PARTS`] features: a behaviour that reads one sensor
    /// of several generalises to perceptions its training never showed.
    PerceptionPart(u8),
    /// The parity of the horizontal moves since the last vertical move.
    HorizontalParity,
    /// The parity of the vertical moves since the last horizontal move.
    VerticalParity,
    /// The current run's length against the last run's (shorter, as long, longer), and whether
    /// the two runs before it were as long as each other: the rhythm of legs that repeat or grow
    /// (a spiral's 1, 1, 2, 2, 3, 3, a mower's equal stripes), which no bin of one run's length
    /// carries.
    RunRhythm,
}

impl Feature {
    /// The number of values it takes in `space`, padding (and the unknown perception) included.
    pub fn radix(self, space: Space) -> u64 {
        match self {
            Feature::Perception(_) | Feature::RunStart => u64::from(space.perceptions) + 2,
            Feature::Action(_)
            | Feature::Distinct(_)
            | Feature::LastVertical
            | Feature::LastHorizontal => u64::from(space.actions) + 1,
            Feature::RunLength => u64::from(NO_RUN) + 1,
            Feature::HorizontalParity | Feature::VerticalParity => 3,
            Feature::RunRhythm => u64::from(NO_RHYTHM) + 1,
            // The padding and the unknown perception, as for a whole perception.
            Feature::PerceptionPart(i) => u64::from(space.part_radix[usize::from(i)]) + 2,
        }
    }

    /// The bits its values take in a key.
    pub fn bits(self, space: Space) -> u32 {
        64 - (self.radix(space) - 1).leading_zeros()
    }

    /// Whether a model of window `memory`, `runs` distinct actions and `space` can read it.
    fn fits(self, memory: MemoryModel, runs: u8, space: Space) -> bool {
        match self {
            Feature::Perception(i) => i < memory.perceptions(),
            Feature::Action(i) => (1..=memory.actions()).contains(&i),
            Feature::Distinct(i) => (1..=runs).contains(&i),
            Feature::RunLength | Feature::RunStart | Feature::RunRhythm => true,
            Feature::LastVertical => space.vertical != 0,
            Feature::LastHorizontal => space.horizontal != 0,
            Feature::HorizontalParity | Feature::VerticalParity => {
                space.horizontal != 0 && space.vertical != 0
            }
            Feature::PerceptionPart(i) => i < space.parts,
        }
    }
}

impl fmt::Display for Feature {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Feature::Perception(i) => write!(f, "x{i}"),
            Feature::Action(i) => write!(f, "y{i}"),
            Feature::Distinct(i) => write!(f, "d{i}"),
            Feature::RunLength => f.write_str("len"),
            Feature::RunStart => f.write_str("xrun"),
            Feature::LastVertical => f.write_str("vert"),
            Feature::LastHorizontal => f.write_str("horz"),
            Feature::PerceptionPart(i) => write!(f, "p{i}"),
            Feature::HorizontalParity => f.write_str("hpar"),
            Feature::VerticalParity => f.write_str("vpar"),
            Feature::RunRhythm => f.write_str("rcmp"),
        }
    }
}

impl FromStr for Feature {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Feature, String> {
        let bad = || {
            format!(
                "unknown history feature '{s}' (expected x<i>, y<i>, d<i>, p<i>, len, xrun, vert, horz, hpar, vpar or rcmp)"
            )
        };
        match s {
            "len" => return Ok(Feature::RunLength),
            "xrun" => return Ok(Feature::RunStart),
            "vert" => return Ok(Feature::LastVertical),
            "horz" => return Ok(Feature::LastHorizontal),
            "hpar" => return Ok(Feature::HorizontalParity),
            "vpar" => return Ok(Feature::VerticalParity),
            "rcmp" => return Ok(Feature::RunRhythm),
            _ => {}
        }
        let (head, digits) = s.split_at(s.len().min(1));
        let i: u8 = digits.parse().map_err(|_| bad())?;
        match head {
            "x" => Ok(Feature::Perception(i)),
            "y" if i >= 1 => Ok(Feature::Action(i)),
            "d" if i >= 1 => Ok(Feature::Distinct(i)),
            "p" if i < MAX_PARTS => Ok(Feature::PerceptionPart(i)),
            _ => Err(bad()),
        }
    }
}

/// The candidate features of a window `memory` with `runs` distinct actions in `space`, in a fixed
/// order (window first), which also breaks ties in the selection.
pub fn candidates(memory: MemoryModel, runs: u8, space: Space) -> Vec<Feature> {
    let mut c: Vec<Feature> = (0..memory.perceptions()).map(Feature::Perception).collect();
    c.extend((1..=memory.actions()).map(Feature::Action));
    // `d1` is `y_{t-1}`: offered only when the window lacks it.
    let first_run = if memory.actions() >= 1 { 2 } else { 1 };
    c.extend((first_run..=runs).map(Feature::Distinct));
    c.extend((0..space.parts).map(Feature::PerceptionPart));
    c.push(Feature::RunLength);
    c.push(Feature::RunRhythm);
    c.push(Feature::RunStart);
    c.push(Feature::LastVertical);
    c.push(Feature::LastHorizontal);
    c.push(Feature::HorizontalParity);
    c.push(Feature::VerticalParity);
    c.retain(|f| f.fits(memory, runs, space));
    c
}

/// Each shape position's shift in a key, checked to fit [`KEY_BITS`].
fn shifts(shape: &[Feature], space: Space) -> std::result::Result<Vec<u32>, String> {
    let mut out = Vec::with_capacity(shape.len());
    let mut at = 0;
    for f in shape {
        out.push(at);
        at += f.bits(space);
    }
    if at > KEY_BITS {
        return Err(format!(
            "the shape's values need {at} bits, at most {KEY_BITS} fit a key"
        ));
    }
    Ok(out)
}

/// What an agent following a trace remembers for the features: the context window and the
/// run-length-compressed action history. Push `x_t` before reading step `t`'s features, `y_t`
/// after.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct History {
    space: Space,
    window: ContextWindow,
    /// `x_t` once pushed, the padding `|X|` before the first.
    current: u32,
    /// `runs[0]` is the action of the current run (`y_{t-1}`), `runs[1]` that of the run before;
    /// the padding `|Y|` where the history is shorter.
    runs: [u8; MAX_RUNS as usize],
    run_length: u32,
    /// The lengths of the last two runs before the current one, 0 where there is none.
    last_lengths: [u32; 2],
    run_start: u32,
    last_vertical: u8,
    last_horizontal: u8,
    /// The parity of the moves along each axis since the last move along the other, 2 before any.
    horizontal_parity: u8,
    vertical_parity: u8,
}

impl History {
    /// The empty history of a memory packed for the schema of `space`.
    pub fn new(memory: MemoryModel, space: Space) -> History {
        History {
            space,
            window: memory.window(),
            current: space.no_perception(),
            runs: [space.no_action(); MAX_RUNS as usize],
            run_length: 0,
            last_lengths: [0; 2],
            run_start: space.no_perception(),
            last_vertical: space.no_action(),
            last_horizontal: space.no_action(),
            horizontal_parity: 2,
            vertical_parity: 2,
        }
    }

    pub fn push_perception(&mut self, x: Perception) {
        self.window.push_perception(x);
        self.current = x.code();
    }

    pub fn push_action(&mut self, y: Action) {
        self.window.push_action(y);
        let a = y.code();
        let bit = 1u16.checked_shl(u32::from(a)).unwrap_or(0);
        if self.space.vertical & bit != 0 {
            self.last_vertical = a;
            self.vertical_parity = if self.vertical_parity == 1 { 0 } else { 1 };
            self.horizontal_parity = 0;
        } else if self.space.horizontal & bit != 0 {
            self.last_horizontal = a;
            self.horizontal_parity = if self.horizontal_parity == 1 { 0 } else { 1 };
            self.vertical_parity = 0;
        }
        if self.runs[0] == a {
            self.run_length = self.run_length.saturating_add(1);
        } else {
            self.runs.copy_within(..MAX_RUNS as usize - 1, 1);
            self.runs[0] = a;
            self.last_lengths = [self.run_length, self.last_lengths[0]];
            self.run_length = 1;
            self.run_start = self.current;
        }
    }

    /// The value of `f` at the current step; `window` is this history's context under `memory`,
    /// a memory that holds `f` if it is a window feature.
    #[inline]
    fn value(&self, f: Feature, memory: MemoryModel, window: Context) -> u32 {
        match f {
            Feature::Perception(i) => memory.perception_code(window, i),
            Feature::Action(i) => u32::from(memory.action_code(window, i - 1)),
            Feature::Distinct(i) => u32::from(self.runs[usize::from(i - 1)]),
            Feature::RunLength => match self.run_length {
                0 => NO_RUN,
                1 => 0,
                2 => 1,
                3 | 4 => 2,
                _ => 3,
            },
            Feature::RunStart => self.run_start,
            Feature::LastVertical => u32::from(self.last_vertical),
            Feature::LastHorizontal => u32::from(self.last_horizontal),
            Feature::PerceptionPart(i) => {
                let (x, s) = (self.current, self.space);
                let r = s.part_radix[usize::from(i)];
                match x.checked_sub(s.perceptions) {
                    Some(beyond) => r + beyond.min(1),
                    None => x / s.part_stride[usize::from(i)] % r,
                }
            }
            Feature::HorizontalParity => u32::from(self.horizontal_parity),
            Feature::VerticalParity => u32::from(self.vertical_parity),
            Feature::RunRhythm => {
                let [last, before] = self.last_lengths;
                if self.run_length == 0 || last == 0 {
                    NO_RHYTHM
                } else {
                    let order = self.run_length.cmp(&last) as i32 + 1;
                    order as u32 * 2 + u32::from(before == last)
                }
            }
        }
    }

    /// The value of every feature of `features` at the current step.
    pub fn values(&self, features: &[Feature], memory: MemoryModel) -> Vec<u32> {
        let window = memory.context(&self.window);
        features
            .iter()
            .map(|&f| self.value(f, memory, window))
            .collect()
    }

    /// The packed key of a shape's context at the current step (`shifts` its positions').
    #[inline]
    fn key(&self, shape: &[Feature], shifts: &[u32], memory: MemoryModel) -> u64 {
        let window = memory.context(&self.window);
        let mut key = 0u64;
        for (&f, &at) in shape.iter().zip(shifts) {
            key |= u64::from(self.value(f, memory, window)) << at;
        }
        key
    }
}

/// Hyperparameters of the context learner; its window is the memory model it is trained with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CtxParams {
    #[serde(skip)]
    memory: MemoryModel,
    /// Seeds the assignment of traces to folds (used only with more traces than folds).
    #[serde(skip)]
    seed: u64,
    /// How many distinct actions the candidates hold (`d1 .. d<runs>`), 0..=8.
    pub runs: u8,
    /// Folds of the cross-validation, 2..=64 (at most one per training trace).
    pub folds: u8,
    /// The most features a shape may have, 0..=25.
    pub max_features: u8,
    /// The least gain in held-out log-likelihood, in nats per observation, for which a feature
    /// is added (finite, >= 0).
    pub min_gain: f64,
    /// Score a trace prequentially, each step's context counts adding the trace's own earlier
    /// steps (see the module notes); `false` scores every step by the training counts alone.
    pub adaptive: bool,
}

impl Default for CtxParams {
    fn default() -> Self {
        CtxParams {
            memory: MemoryModel::MODEL3,
            seed: 0,
            runs: 3,
            folds: 6,
            max_features: 6,
            min_gain: 0.0,
            adaptive: true,
        }
    }
}

impl CtxParams {
    /// The defaults with window `memory`.
    pub fn new(memory: MemoryModel) -> CtxParams {
        CtxParams {
            memory,
            ..CtxParams::default()
        }
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    /// The same settings with a seed for the folds.
    pub fn with_seed(self, seed: u64) -> CtxParams {
        CtxParams { seed, ..self }
    }
}

impl crate::learn::LearnerParams for CtxParams {
    const USES_ENCODING: bool = false;
    const SCORES_TRACES: bool = true;

    fn set_up(&mut self, memory: MemoryModel, _encoding: crate::learn::Encoding, seed: u64) {
        self.memory = memory;
        self.seed = seed;
    }

    fn check(&self) -> Result<()> {
        self.check_settings()
    }

    fn seed_matters(&self, traces: &[Trace]) -> bool {
        traces.iter().filter(|t| !t.is_empty()).count() > usize::from(self.folds)
    }
}

impl CtxParams {
    /// Every setting in its range; the message names the learner and the setting.
    fn check_settings(&self) -> Result<()> {
        let bad = |what: String| Err(Error::Invalid(format!("learner ctx: {what}")));
        if self.runs > MAX_RUNS {
            return bad(format!("runs must be 0..={MAX_RUNS}, got {}", self.runs));
        }
        if !(2..=MAX_FOLDS).contains(&self.folds) {
            return bad(format!("folds must be 2..={MAX_FOLDS}, got {}", self.folds));
        }
        if self.max_features > MAX_FEATURES {
            return bad(format!(
                "max_features must be 0..={MAX_FEATURES}, got {}",
                self.max_features
            ));
        }
        if !(self.min_gain.is_finite() && self.min_gain >= 0.0) {
            return bad(format!(
                "min_gain must be a finite number >= 0, got {}",
                self.min_gain
            ));
        }
        Ok(())
    }
}

/// Action counts of one context, the schema's `|Y|` first, zeros after.
type Row = [u64; MAX_ACTIONS];

/// Witten-Bell: `(C(c, y) + T(c) lower(y)) / (C(c) + T(c))` over the first `counts.len()`
/// actions, `lower` itself when `C(c) = 0`.
#[inline]
fn witten_bell(counts: &[u64], lower: &[f64], out: &mut [f64]) {
    let n: u64 = counts.iter().sum();
    if n == 0 {
        out.copy_from_slice(lower);
        return;
    }
    let t = counts.iter().filter(|&&c| c > 0).count() as f64;
    let denom = n as f64 + t;
    for ((o, &c), &l) in out.iter_mut().zip(counts).zip(lower) {
        *o = (c as f64 + t * l) / denom;
    }
}

/// [`witten_bell`] into a whole distribution (zeros past `ny`).
fn witten_bell_dist(counts: &Row, lower: &ActionDist, ny: usize) -> ActionDist {
    let mut d = [0.0; MAX_ACTIONS];
    witten_bell(&counts[..ny], &lower[..ny], &mut d[..ny]);
    d
}

/// The training data as columns: every candidate's value at every step, the action, the fold.
struct Columns {
    n: usize,
    m: usize,
    /// `|Y|`.
    ny: usize,
    /// `values[c * n + t]`: candidate `c` at step `t` (a candidate's column is contiguous, as
    /// the selection reads it).
    values: Vec<u32>,
    actions: Vec<u8>,
    folds: Vec<u8>,
    fold_count: usize,
}

impl Columns {
    fn new(
        traces: &[Trace],
        features: &[Feature],
        memory: MemoryModel,
        space: Space,
        folds: u8,
        seed: u64,
    ) -> Columns {
        let n: usize = traces.iter().map(Trace::len).sum();
        let m = features.len();
        let filled: Vec<usize> = (0..traces.len())
            .filter(|&i| !traces[i].is_empty())
            .collect();
        // Fold of each non-empty trace (several traces), or `None` for blocks of one trace.
        // With no more traces than folds each trace is a fold of its own, in the traces' order,
        // so that the seed cannot change the model (`seed_matters`).
        let (fold_count, trace_fold) = if filled.len() >= 2 {
            let f = usize::from(folds).min(filled.len());
            let mut order: Vec<(u64, usize)> = filled.iter().map(|&i| (0, i)).collect();
            if filled.len() > f {
                let mut rng =
                    ChaCha8Rng::seed_from_u64(crate::seed::derive(seed, &["ctx", "folds"]));
                for o in &mut order {
                    o.0 = rng.next_u64();
                }
                order.sort_unstable();
            }
            let mut of = vec![0u8; traces.len()];
            for (rank, &(_, i)) in order.iter().enumerate() {
                of[i] = (rank % f) as u8;
            }
            (f, Some(of))
        } else {
            (usize::from(folds).min(n), None)
        };
        let mut c = Columns {
            n,
            m,
            ny: usize::from(space.actions),
            values: vec![0; n * m],
            actions: Vec::with_capacity(n),
            folds: Vec::with_capacity(n),
            fold_count,
        };
        let mut t = 0;
        for (i, trace) in traces.iter().enumerate() {
            let mut h = History::new(memory, space);
            for o in &trace.observations {
                h.push_perception(o.perception);
                let window = memory.context(&h.window);
                for (j, &f) in features.iter().enumerate() {
                    c.values[j * n + t] = h.value(f, memory, window);
                }
                c.actions.push(o.action.code());
                let fold = match &trace_fold {
                    Some(of) => of[i],
                    // Contiguous blocks of the single trace.
                    None => (c.folds.len() * fold_count / n.max(1)) as u8,
                };
                c.folds.push(fold);
                h.push_action(o.action);
                t += 1;
            }
        }
        c
    }

    /// Candidate `c`'s column.
    fn column(&self, c: usize) -> &[u32] {
        &self.values[c * self.n..][..self.n]
    }
}

/// The outcome of the shape selection.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    pub shape: Vec<Feature>,
    /// The held-out log-likelihood per observation of the empty shape and after each added
    /// feature (empty when there were too few observations for two folds).
    pub heldout: Vec<f64>,
}

/// A sub-shape's context of every step, numbered from 0 in order of first appearance.
pub(super) struct Contexts {
    pub(super) ids: Vec<u32>,
    pub(super) count: usize,
}

/// The most `contexts x radix` slots [`Contexts::refine`] indexes directly; past it, a hash map.
const DENSE_CONTEXTS: u64 = 1 << 22;

impl Contexts {
    /// The empty shape's: one context.
    pub(super) fn root(n: usize) -> Contexts {
        Contexts {
            ids: vec![0; n],
            count: 1,
        }
    }

    /// The contexts of the sub-shape one position longer, whose value in each step is `column`
    /// (below `radix`). `table` is reused between calls, and left all [`NO_ID`].
    pub(super) fn refine(&self, column: &[u32], radix: u64, table: &mut Vec<u32>) -> Contexts {
        let size = self.count as u64 * radix;
        let mut next = 0u32;
        let mut assign = |slot: &mut u32| {
            if *slot == NO_ID {
                *slot = next;
                next += 1;
            }
            *slot
        };
        let ids: Vec<u32> = if size <= DENSE_CONTEXTS {
            table.resize(table.len().max(size as usize), NO_ID);
            let ids = self
                .ids
                .iter()
                .zip(column)
                .map(|(&c, &v)| assign(&mut table[(u64::from(c) * radix + u64::from(v)) as usize]))
                .collect();
            for (&c, &v) in self.ids.iter().zip(column) {
                table[(u64::from(c) * radix + u64::from(v)) as usize] = NO_ID;
            }
            ids
        } else {
            let mut sparse: FxHashMap<u64, u32> = FxHashMap::default();
            self.ids
                .iter()
                .zip(column)
                .map(|(&c, &v)| {
                    assign(
                        sparse
                            .entry(u64::from(c) * radix + u64::from(v))
                            .or_insert(NO_ID),
                    )
                })
                .collect()
        };
        Contexts {
            ids,
            count: next as usize,
        }
    }
}

/// Reused buffers of one candidate's counting pass: counts flat, `|Y|` per context (and fold),
/// and the table of [`Contexts::refine`].
#[derive(Default)]
struct Scratch {
    total: Vec<u64>,
    per_fold: Vec<u64>,
    table: Vec<u32>,
}

/// The held-out log-likelihood of the shape whose step contexts are `contexts`, each step's
/// distribution backing off to `lower[t * |Y|..]` (the held-out distribution of the shape one
/// shorter). With `out`, also every step's held-out distribution, `|Y|` entries each.
fn heldout_pass(
    cols: &Columns,
    contexts: &Contexts,
    lower: &[f64],
    s: &mut Scratch,
    mut out: Option<&mut Vec<f64>>,
) -> f64 {
    let (f, ny) = (cols.fold_count, cols.ny);
    s.total.clear();
    s.total.resize(contexts.count * ny, 0);
    s.per_fold.clear();
    s.per_fold.resize(contexts.count * f * ny, 0);
    for (t, &id) in contexts.ids.iter().enumerate() {
        let id = id as usize;
        let y = usize::from(cols.actions[t]);
        s.total[id * ny + y] += 1;
        s.per_fold[(id * f + usize::from(cols.folds[t])) * ny + y] += 1;
    }
    let mut ll = 0.0;
    let mut counts = [0u64; MAX_ACTIONS];
    let mut d = [0.0; MAX_ACTIONS];
    for t in 0..cols.n {
        let id = contexts.ids[t] as usize;
        let fold = &s.per_fold[(id * f + usize::from(cols.folds[t])) * ny..][..ny];
        let total = &s.total[id * ny..][..ny];
        for y in 0..ny {
            counts[y] = total[y] - fold[y];
        }
        let (lower, y) = (&lower[t * ny..][..ny], usize::from(cols.actions[t]));
        match out.as_deref_mut() {
            Some(o) => {
                witten_bell(&counts[..ny], lower, &mut d[..ny]);
                ll += d[y].ln();
                o.extend_from_slice(&d[..ny]);
            }
            // The observed action's entry alone, as `witten_bell` computes it: most passes only
            // score a candidate.
            None => {
                let n: u64 = counts[..ny].iter().sum();
                let p = if n == 0 {
                    lower[y]
                } else {
                    let distinct = counts[..ny].iter().filter(|&&c| c > 0).count() as f64;
                    (counts[y] as f64 + distinct * lower[y]) / (n as f64 + distinct)
                };
                ll += p.ln();
            }
        }
    }
    ll
}

/// Greedy forward selection of the shape by held-out log-likelihood (the module notes); a
/// candidate is offered only while the key has room for its bits, and never a perception part.
fn select(
    cols: &Columns,
    features: &[Feature],
    space: Space,
    max_features: u8,
    min_gain: f64,
) -> Selection {
    if cols.fold_count < 2 {
        return Selection {
            shape: Vec::new(),
            heldout: Vec::new(),
        };
    }
    let (n, ny) = (cols.n, cols.ny);
    let uniform: Vec<f64> = (0..n)
        .flat_map(|_| uniform_dist(ny).into_iter().take(ny))
        .collect();
    let mut s = Scratch::default();
    // Level 0: the unigram, smoothed over the uniform, every step in the empty context.
    let mut contexts = Contexts::root(n);
    let mut lower = Vec::with_capacity(n * ny);
    let mut ll = heldout_pass(cols, &contexts, &uniform, &mut s, Some(&mut lower));
    let mut heldout = vec![ll / n as f64];
    let mut shape: Vec<Feature> = Vec::new();
    let mut chosen = vec![false; cols.m];
    // The perception's parts serve the evidence step alone: offered here, on the continuous robot's
    // eight sensors, they cost ZigZag its recognition (0.70 to 0.10 of Group 2), the held-out
    // training maps rewarding a few rays that alias it elsewhere.
    let greedy_candidates: Vec<usize> = (0..cols.m)
        .filter(|&c| !matches!(features[c], Feature::PerceptionPart(_)))
        .collect();
    let mut shift = 0;
    while shape.len() < usize::from(max_features) {
        let mut best: Option<(usize, f64, Contexts)> = None;
        for &c in greedy_candidates.iter().filter(|&&c| !chosen[c]) {
            if shift + features[c].bits(space) > KEY_BITS {
                continue;
            }
            let trial = contexts.refine(cols.column(c), features[c].radix(space), &mut s.table);
            let l = heldout_pass(cols, &trial, &lower, &mut s, None);
            if best.as_ref().is_none_or(|(_, b, _)| l > *b) {
                best = Some((c, l, trial));
            }
        }
        let Some((c, l, trial)) = best else { break };
        // The baseline a feature must beat: the shape with its last level repeated, a feature
        // that splits nothing. Under Witten-Bell every extra level moves a deterministic
        // context's mass further toward its action, so without this baseline any feature,
        // informative or not, would "gain" on a deterministic strategy.
        let repeated = heldout_pass(cols, &contexts, &lower, &mut s, None);
        if (l - ll.max(repeated)) / n as f64 <= min_gain {
            break;
        }
        contexts = trial;
        let mut next = Vec::with_capacity(n * ny);
        ll = heldout_pass(cols, &contexts, &lower, &mut s, Some(&mut next));
        lower = next;
        chosen[c] = true;
        shape.push(features[c]);
        shift += features[c].bits(space);
        heldout.push(ll / n as f64);
    }
    Selection { shape, heldout }
}

/// The most candidate subsets [`shortest_code`] evaluates; past it the best found so far (or the
/// greedy shape, if shorter) stands. The thesis's strategies need 1597 to 7177 on the thesis's
/// sensor (see the docs).
const MAX_SUBSETS: usize = 1 << 13;
/// The least mean number of training observations per context for [`shortest_code`] to consider
/// a shape: finer shapes are not evidence of anything.
const MIN_MEAN_COUNT: usize = 10;
/// The largest `contexts x radix` table a refinement indexes directly; past it, a hash map.
const DENSE_REFINE: u64 = 1 << 20;
/// An empty slot of [`Refiner`]'s dense table (ids stay below the rows' count, at most `u32::MAX`
/// steps).
const NO_ID: u32 = u32::MAX;

/// `ln Γ(x)` for `x > 0`: Lanczos' approximation (g = 7, nine coefficients), relative error
/// below `1e-13` over the arguments used here (halves and integers up to the observations).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 - x) = π / sin(π x).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + G + 0.5;
    let sum = C[1..]
        .iter()
        .enumerate()
        .fold(C[0], |s, (i, &c)| s + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The code length of a context's actions under the evidence criterion (see [`shortest_code`]).
struct ContextCode {
    /// `ln |Y| + ln C(|Y|, k)` for `k = 0..=|Y|`: which `k` actions the context uses.
    support: Vec<f64>,
    /// `ln Γ(c + k/2) - ln Γ(k/2)` at `[(k - 1) * (most + 1) + c]` for `k = 1..=|Y|` and
    /// `c = 0..=most`: the search codes thousands of shapes, each context costing a few of
    /// these, so they are tabled once (by `ln Γ(x + 1) = ln Γ(x) + ln x`) rather than computed.
    rising: Vec<f64>,
    /// The largest count tabled: the training steps, at most [`MAX_TABLED`].
    most: usize,
    /// `split[k]`: the least code of a context with `k` distinct actions split into two parts or
    /// more (see [`ContextCode::least_refined`]).
    split: Vec<f64>,
}

/// The largest count [`ContextCode`] tables; beyond it (a context seen more often) the gamma
/// function is computed.
const MAX_TABLED: usize = 1 << 16;

impl ContextCode {
    fn new(ny: usize, n: usize) -> ContextCode {
        let ln_factorial = |k: usize| (1..=k).map(|i| (i as f64).ln()).sum::<f64>();
        let ln_ny = (ny as f64).ln();
        let most = n.min(MAX_TABLED);
        let mut rising = Vec::with_capacity(ny * (most + 1));
        for k in 1..=ny {
            let half = k as f64 / 2.0;
            let mut acc = 0.0;
            rising.extend((0..=most).map(|c| {
                let here = acc;
                acc += (c as f64 + half).ln();
                here
            }));
        }
        let support: Vec<f64> = (0..=ny)
            .map(|k| ln_ny + ln_factorial(ny) - ln_factorial(k) - ln_factorial(ny - k))
            .collect();
        let mut code = ContextCode {
            support,
            rising,
            most,
            split: Vec::new(),
        };
        code.split = code.least_splits();
        code
    }

    /// [`ContextCode::split`] for `k = 0..=|Y|`. A part using `j` actions costs at least a row of
    /// `j` ones (a part's code is `-ln` of the probability of its actions, which every further step
    /// multiplies by a predictive probability, at most 1): `least_part[j]`. The parts of a split
    /// context each use some of its `k` actions and together all of them, so the split costs at
    /// least the cheapest two or more parts of at most `k` actions each whose sizes add up to `k`
    /// or more.
    fn least_splits(&self) -> Vec<f64> {
        let ny = self.support.len() - 1;
        let least_part: Vec<f64> = (0..=ny)
            .map(|j| self.cost(&(0..ny).map(|i| u32::from(i < j)).collect::<Vec<_>>()))
            .collect();
        (0..=ny)
            .map(|k| {
                let k = k.max(1);
                // cover[r]: the least cost of one part or more covering at least r actions.
                let mut cover = vec![f64::INFINITY; k + 1];
                for r in 0..=k {
                    cover[r] = (1..=k)
                        .map(|j| least_part[j] + if j >= r { 0.0 } else { cover[r - j] })
                        .fold(f64::INFINITY, f64::min);
                }
                (1..=k)
                    .map(|j| least_part[j] + cover[k.saturating_sub(j)])
                    .fold(f64::INFINITY, f64::min)
            })
            .collect()
    }

    /// The least code a context with `k >= 1` distinct actions and code `cost` can have in any
    /// shape refining the one it belongs to: a refinement leaves it whole (its code, `cost`) or
    /// splits its steps into two parts or more (at least `split[k]`). The evidence search prunes
    /// with the sum over a shape's contexts.
    fn least_refined(&self, k: usize, cost: f64) -> f64 {
        cost.min(self.split[k])
    }

    /// `ln Γ(c + k/2) - ln Γ(k/2)`, `k >= 1`.
    fn ln_rising(&self, c: u64, k: usize) -> f64 {
        match usize::try_from(c) {
            Ok(c) if c <= self.most => self.rising[(k - 1) * (self.most + 1) + c],
            _ => ln_gamma(c as f64 + k as f64 / 2.0) - ln_gamma(k as f64 / 2.0),
        }
    }

    /// `-ln` of the probability of a context's actions (counts `row`, at least one) under a
    /// uniform prior on how many and which actions it uses and the Krichevsky-Trofimov (Jeffreys,
    /// Dirichlet 1/2) prior on their probabilities. A deterministic context costs
    /// `2 ln |Y|` whatever its count; a mixed one also pays for its proportions, about
    /// `(k - 1)/2 ln n` beyond `n` times its entropy.
    fn cost(&self, row: &[u32]) -> f64 {
        let (mut k, mut n, mut halves) = (0usize, 0u64, 0.0);
        for &c in row.iter().filter(|&&c| c > 0) {
            k += 1;
            n += u64::from(c);
            halves += self.ln_rising(u64::from(c), 1);
        }
        if k <= 1 {
            return self.support[k];
        }
        self.support[k] + self.ln_rising(n, k) - halves
    }
}

/// The training steps as the evidence search reads them: each distinct row (every candidate's
/// value and the action) once, with its number of steps. A shape's contexts are a function of the
/// row, so its code is the same, and a refinement costs a pass over the distinct rows, a few times
/// fewer than the steps (the robot meets the same situations again and again).
struct Rows {
    /// The number of distinct rows.
    n: usize,
    ny: usize,
    /// `values[c * n + r]`: candidate `c` in row `r`.
    values: Vec<u32>,
    actions: Vec<u8>,
    weights: Vec<u32>,
    /// The number of steps.
    steps: usize,
}

impl Rows {
    /// The distinct rows of `cols` in order of first appearance.
    fn new(cols: &Columns) -> Rows {
        let (n, m) = (cols.n, cols.m);
        let mut index: FxHashMap<Vec<u32>, u32> = FxHashMap::default();
        let (mut order, mut weights, mut actions) = (Vec::new(), Vec::new(), Vec::new());
        let mut row = Vec::with_capacity(m + 1);
        for t in 0..n {
            row.clear();
            row.extend((0..m).map(|c| cols.values[c * n + t]));
            row.push(u32::from(cols.actions[t]));
            let next = weights.len() as u32;
            let r = *index.entry(row.clone()).or_insert(next);
            if r == next {
                order.push(t);
                weights.push(0);
                actions.push(cols.actions[t]);
            }
            weights[r as usize] += 1;
        }
        let rows = order.len();
        let values = (0..m)
            .flat_map(|c| order.iter().map(move |&t| cols.values[c * n + t]))
            .collect();
        Rows {
            n: rows,
            ny: cols.ny,
            values,
            actions,
            weights,
            steps: n,
        }
    }

    fn column(&self, c: usize) -> &[u32] {
        &self.values[c * self.n..][..self.n]
    }
}

/// Reused buffers of the evidence search's refinements.
#[derive(Default)]
struct Refiner {
    /// The id per `parent context x radix + value` for the dense refinements, [`NO_ID`] where
    /// none: 4 bytes a slot, so that more of the table stays in cache.
    dense: Vec<u32>,
    /// The slot of each id of a dense refinement, emptied again when it ends.
    filled: Vec<u32>,
    sparse: FxHashMap<u64, u32>,
    /// Per id, the count of each action; only the ids of the last refinement are meaningful.
    counts: Vec<u32>,
}

impl Refiner {
    /// The contexts of a shape one feature longer: each row's context id in order of first
    /// appearance (so two shapes with the same contexts get the same ids), their number and the
    /// shape's code length, or `None` as soon as there are more than `limit` contexts. `parent`
    /// is the shorter shape's ids and count.
    ///
    /// The loops run over slices sized before them (a refinement has at most as many contexts as
    /// rows, and at most `limit`), with each new id's counts zeroed as it is made: growing vectors
    /// inside the loop kept their lengths in memory, reloaded at every row.
    #[allow(clippy::too_many_arguments)]
    fn refine(
        &mut self,
        rows: &Rows,
        parent: (&[u32], usize),
        column: &[u32],
        radix: u64,
        code: &ContextCode,
        limit: usize,
        ids: &mut Vec<u32>,
    ) -> Option<Coded> {
        let ny = rows.ny;
        let (parent_ids, parent_contexts) = parent;
        let table = parent_contexts as u64 * radix;
        let most = limit
            .min(rows.n)
            .min(usize::try_from(table).unwrap_or(usize::MAX));
        if self.counts.len() < most * ny {
            self.counts.resize(most * ny, 0);
        }
        ids.clear();
        ids.resize(rows.n, 0);
        let counts = &mut self.counts[..most * ny];
        let steps = parent_ids
            .iter()
            .zip(column)
            .zip(rows.actions.iter().zip(&rows.weights))
            .zip(ids.iter_mut());
        let mut next = 0usize;
        if table <= DENSE_REFINE {
            let table = table as usize;
            if self.dense.len() < table {
                self.dense.resize(table, NO_ID);
            }
            if self.filled.len() < most {
                self.filled.resize(most, 0);
            }
            let dense = &mut self.dense[..table];
            let filled = &mut self.filled[..most];
            let mut full = false;
            for (((&p, &v), (&y, &w)), id) in steps {
                let at = (u64::from(p) * radix + u64::from(v)) as usize;
                let mut slot = dense[at];
                if slot == NO_ID {
                    if next == limit {
                        full = true;
                        break;
                    }
                    slot = next as u32;
                    dense[at] = slot;
                    filled[next] = at as u32;
                    counts[next * ny..][..ny].fill(0);
                    next += 1;
                }
                *id = slot;
                counts[slot as usize * ny + usize::from(y)] += w;
            }
            for &at in &filled[..next] {
                dense[at as usize] = NO_ID;
            }
            if full {
                return None;
            }
        } else {
            self.sparse.clear();
            for (((&p, &v), (&y, &w)), id) in steps {
                let slot = *self
                    .sparse
                    .entry(u64::from(p) * radix + u64::from(v))
                    .or_insert(next as u32);
                if slot as usize == next {
                    if next == limit {
                        return None;
                    }
                    counts[next * ny..][..ny].fill(0);
                    next += 1;
                }
                *id = slot;
                counts[slot as usize * ny + usize::from(y)] += w;
            }
        }
        Some(self.coded(next, code))
    }

    /// The code length of the training actions given each row's context id.
    fn code_length(
        &mut self,
        rows: &Rows,
        ids: &[u32],
        contexts: usize,
        code: &ContextCode,
    ) -> Coded {
        let ny = rows.ny;
        self.counts.clear();
        self.counts.resize(contexts * ny, 0);
        for ((&id, &y), &w) in ids.iter().zip(&rows.actions).zip(&rows.weights) {
            self.counts[id as usize * ny + usize::from(y)] += w;
        }
        self.coded(contexts, code)
    }

    /// The code of the first `contexts` contexts counted in `counts`.
    fn coded(&self, contexts: usize, code: &ContextCode) -> Coded {
        let ny = code.support.len() - 1;
        let rows = self.counts[..contexts * ny].chunks_exact(ny);
        let (mut length, mut bound, mut deterministic) = (0.0, 0.0, true);
        for row in rows {
            let k = row.iter().filter(|&&c| c > 0).count();
            let cost = code.cost(row);
            length += cost;
            deterministic &= k <= 1;
            bound += code.least_refined(k, cost);
        }
        Coded {
            contexts,
            length,
            deterministic,
            bound,
        }
    }
}

/// A shape's contexts on the training steps and the code of its actions.
struct Coded {
    contexts: usize,
    /// In nats ([`ContextCode`]).
    length: f64,
    /// Every context followed by one action.
    deterministic: bool,
    /// The least code this shape or any shape refining it can have: the sum of its contexts'
    /// [`ContextCode::least_refined`].
    bound: f64,
}

/// The best shape found so far: its code length, its candidates (ascending).
struct Shortest {
    length: f64,
    subset: Vec<usize>,
    deterministic: bool,
}

impl Shortest {
    /// Whether a shape of `length` and `size` features beats it: shorter, or as short with fewer
    /// features (the search visits subsets in lexicographic order, so earlier candidates win the
    /// rest of the ties).
    fn beaten_by(&self, length: f64, size: usize) -> bool {
        let tie = self.tie();
        length < self.length - tie || (length <= self.length + tie && size < self.subset.len())
    }

    /// Lengths this close are a tie: the same contexts summed in another order differ in the
    /// last bits.
    fn tie(&self) -> f64 {
        1e-9 * self.length.abs().max(1.0)
    }
}

/// The state of the evidence search.
struct Search<'a> {
    rows: &'a Rows,
    features: &'a [Feature],
    space: Space,
    code: ContextCode,
    max_features: usize,
    most_contexts: usize,
    /// The least cost of any context of a refinement, per context of the shape refined.
    floor: f64,
    refiner: Refiner,
    evaluated: usize,
    best: Shortest,
}

impl Search<'_> {
    /// Visits the supersets of `subset` (ids `ids`, `contexts` contexts, `bits` key bits) that add
    /// candidates after its last, depth first; the depth is at most `max_features`.
    fn extend(&mut self, subset: &mut Vec<usize>, ids: &[u32], contexts: usize, bits: u32) {
        if subset.len() >= self.max_features || contexts > self.limit() {
            return;
        }
        let first = subset.last().map_or(0, |&c| c + 1);
        let mut child = Vec::with_capacity(ids.len());
        for c in first..self.features.len() {
            let f = self.features[c];
            if bits + f.bits(self.space) > KEY_BITS || self.evaluated >= MAX_SUBSETS {
                continue;
            }
            self.evaluated += 1;
            // Too many contexts: so have its supersets.
            let Some(coded) = self.refiner.refine(
                self.rows,
                (ids, contexts),
                self.rows.column(c),
                f.radix(self.space),
                &self.code,
                self.limit(),
                &mut child,
            ) else {
                continue;
            };
            // The same contexts as without the feature: this shape and its supersets lose the
            // ties to the ones without it, visited elsewhere.
            if coded.contexts == contexts {
                continue;
            }
            // No shape from here on can win: neither can its supersets.
            if coded.bound > self.best.length + self.best.tie() {
                continue;
            }
            subset.push(c);
            self.offer(subset, &coded);
            self.extend(subset, &child, coded.contexts, bits + f.bits(self.space));
            subset.pop();
        }
    }

    /// The most contexts a shape may have and still win, or have a superset that does: at most
    /// [`MIN_MEAN_COUNT`]'s share of the steps, and not so many that at the least a context can
    /// cost (`floor`) they outweigh the best code (a superset has at least its shape's contexts).
    fn limit(&self) -> usize {
        let affordable = (self.best.length + self.best.tie()) / self.floor;
        self.most_contexts.min(affordable as usize)
    }

    /// Keeps `subset` if its code is the shortest so far and it qualifies: a shape reading a
    /// perception's parts only where it makes the data deterministic (see [`shortest_code`]).
    fn offer(&mut self, subset: &[usize], coded: &Coded) {
        let reads_parts = subset
            .iter()
            .any(|&c| matches!(self.features[c], Feature::PerceptionPart(_)));
        if (coded.deterministic || !reads_parts)
            && coded.contexts <= self.most_contexts
            && self.best.beaten_by(coded.length, subset.len())
        {
            self.best = Shortest {
                length: coded.length,
                subset: subset.to_vec(),
                deterministic: coded.deterministic,
            };
        }
    }
}

/// The evidence step after the greedy search: among the shapes of at most `max_features`
/// candidates whose contexts average at least [`MIN_MEAN_COUNT`] observations, the one under
/// which the training actions have the shortest code, the greedy shape included: the Bayesian
/// evidence of the shape, each context's actions coded under a uniform prior on which actions it
/// uses and the Jeffreys prior on their proportions ([`ContextCode`]). Ties go to fewer features,
/// then to the earlier candidates; the features keep the candidates' order.
///
/// Why: held-out likelihood on the training maps cannot see the test maps, and greedy search adds
/// one feature at a time, so it misses state that shows only in features taken together, and the
/// training maps' cycles can make an aliased shape predict their held-out map well. The evidence
/// prices every context: a deterministic behaviour's shortest code is its fewest contexts that
/// explain it exactly (for ZigZag `x0 vert horz hpar`, 48 contexts, its exact `side` and `sweep`,
/// against the greedy `x0 d1 d2 hpar`, 55), and a behaviour deterministic but for a coin at a few
/// decision points gets the same state, its coin in the few mixed contexts (Rnd ZigZag: 66
/// contexts, 4 of them mixed, against the greedy shape's 103 and 17).
///
/// Two guards keep the evidence to what it is good at, finding state. A shape may read single
/// parts of a perception (obstacle bits) only if it makes the data deterministic, as Walk's
/// `p0 p2 p3` does: for a random behaviour a few bits code the training data in fewer contexts
/// than the whole perception, but they pool perceptions the behaviour treats apart (on the
/// continuous robot, ZigZag's recognition fell from 0.70 to 0.20 with them). And a shape that
/// leaves some context mixed replaces the greedy one only if it predicts the held-out folds at
/// least as well: for a random behaviour the evidence's prior on proportions decides between
/// close shapes, and the held-out likelihood measured what the prior assumes.
///
/// The search is depth first over subsets in the candidates' order, each shape's contexts refined
/// from its parent's in one pass (no hashing below [`DENSE_REFINE`]). It skips a feature that
/// splits no context (its shapes tie with the ones without it, and lose), the supersets of a shape
/// with too many contexts, and a shape and its supersets when no refinement of it can code
/// shorter than the best so far (each context costs at least its own code left whole, or the least
/// its actions can cost in two parts or more: [`ContextCode::least_refined`]); it stops after
/// [`MAX_SUBSETS`] evaluations, pruned shapes counted, so that where the cap binds the pruning
/// lets the search reach further.
fn shortest_code(
    cols: &Columns,
    features: &[Feature],
    space: Space,
    max_features: u8,
    selection: Selection,
) -> Selection {
    let index = |f: &Feature| features.iter().position(|c| c == f);
    let greedy: Option<Vec<usize>> = selection.shape.iter().map(index).collect();
    let (Some(mut greedy), true) = (greedy, !selection.heldout.is_empty()) else {
        return selection;
    };
    greedy.sort_unstable();
    let rows = Rows::new(cols);
    let code = ContextCode::new(rows.ny, rows.steps);
    let mut refiner = Refiner::default();
    let root = vec![0u32; rows.n];
    let empty = refiner.code_length(&rows, &root, 1, &code);
    // The greedy shape's own code, refined feature by feature in the candidates' order.
    let (mut ids, mut coded) = (root.clone(), refiner.code_length(&rows, &root, 1, &code));
    let mut next = Vec::new();
    for &c in &greedy {
        let radix = features[c].radix(space);
        let parent = (ids.as_slice(), coded.contexts);
        let Some(longer) = refiner.refine(
            &rows,
            parent,
            rows.column(c),
            radix,
            &code,
            usize::MAX,
            &mut next,
        ) else {
            return selection;
        };
        coded = longer;
        std::mem::swap(&mut ids, &mut next);
    }
    let mut search = Search {
        rows: &rows,
        features,
        space,
        code,
        max_features: usize::from(max_features),
        most_contexts: (rows.steps / MIN_MEAN_COUNT).max(1),
        // A context of a refinement: `ln |Y|` for how many actions, `ln C(|Y|, k) >= 0` for which.
        floor: (rows.ny as f64).ln(),
        refiner,
        evaluated: 0,
        best: Shortest {
            length: empty.length,
            subset: Vec::new(),
            deterministic: empty.deterministic,
        },
    };
    search.offer(&greedy, &coded);
    search.extend(&mut Vec::new(), &root, 1, 0);
    let best = search.best.subset;
    if best == greedy {
        return selection;
    }
    let shape: Vec<Feature> = best.iter().map(|&c| features[c]).collect();
    let heldout = heldout_chain(cols, &best, features, space);
    if !search.best.deterministic && heldout.last() < selection.heldout.last() {
        return selection;
    }
    Selection { shape, heldout }
}

/// The chosen shape with its current perception `x0` read part by part (`p0 .. p<n-1>` in its
/// place), when the schema has 2 to 8 parts and the longer shape still fits [`MAX_FEATURES`] and a
/// key. The contexts are the same (the parts together are the perception), so are the counts and
/// the code; what changes is the back-off: a perception never seen in a context (a new map's
/// clutter) backs off one part at a time, to the contexts that agree with it on every other
/// part, instead of dropping the whole perception at once. A behaviour acts on its sensor's parts
/// (is the way up free?), so a new combination of them mostly shares the part that decides.
fn by_parts(cols: &Columns, features: &[Feature], space: Space, selection: Selection) -> Selection {
    let Some(at) = selection
        .shape
        .iter()
        .position(|f| *f == Feature::Perception(0))
    else {
        return selection;
    };
    let mut shape = selection.shape.clone();
    shape.splice(at..=at, (0..space.parts).map(Feature::PerceptionPart));
    let subset: Option<Vec<usize>> = shape
        .iter()
        .map(|f| features.iter().position(|c| c == f))
        .collect();
    match subset {
        Some(subset)
            if space.parts >= 2
                && shape.len() <= usize::from(MAX_FEATURES)
                && shifts(&shape, space).is_ok() =>
        {
            let heldout = heldout_chain(cols, &subset, features, space);
            Selection { shape, heldout }
        }
        _ => selection,
    }
}

/// The held-out log-likelihood per observation of the empty shape and of each prefix of the
/// candidates `subset`, each level backing off to the one before (the selection's criterion).
fn heldout_chain(cols: &Columns, subset: &[usize], features: &[Feature], space: Space) -> Vec<f64> {
    let (n, ny) = (cols.n, cols.ny);
    let mut s = Scratch::default();
    let mut contexts = Contexts::root(n);
    let mut lower = Vec::with_capacity(n * ny);
    let uniform: Vec<f64> = (0..n)
        .flat_map(|_| uniform_dist(ny).into_iter().take(ny))
        .collect();
    let mut out =
        vec![heldout_pass(cols, &contexts, &uniform, &mut s, Some(&mut lower)) / n as f64];
    for &c in subset {
        contexts = contexts.refine(cols.column(c), features[c].radix(space), &mut s.table);
        let mut next = Vec::with_capacity(n * ny);
        out.push(heldout_pass(cols, &contexts, &lower, &mut s, Some(&mut next)) / n as f64);
        lower = next;
    }
    out
}

/// A trained context model: the chosen shape and the smoothed distributions of every seen
/// context of every sub-shape (the lattice).
#[derive(Debug, Clone)]
pub struct CtxModel {
    label: String,
    /// Packed for the schema.
    memory: MemoryModel,
    schema: Arc<Schema>,
    space: Space,
    params: CtxParams,
    selection: Selection,
    /// Each sub-shape's weights on its parents.
    backoff: Backoff,
    /// Each shape position's shift in a key.
    shifts: Vec<u32>,
    /// The full shape's counts, ascending by feature values in shape order (the model file's rows).
    rows: Vec<(Vec<u32>, Row)>,
    /// `masks[a]`: the bits of a full key that sub-shape `a` (a set of shape positions) keeps.
    masks: Vec<u64>,
    /// Every seen context of every sub-shape, by lattice key ([`lattice_key`]): its entry in
    /// `dists`, `log_p` and `single`.
    index: FxHashMap<u64, u32>,
    dists: Vec<ActionDist>,
    log_p: Vec<ActionDist>,
    /// Whether the context was followed by a single action in training.
    single: Vec<bool>,
    /// Every seen full context, by key: its record in `seen`.
    full: FxHashMap<u64, u32>,
    /// Each seen full context's [`MetTable`] record: its training counts and what it backs off
    /// to ([`CtxModel::back_off`]), for a trace that meets it, which adds its own steps to the
    /// counts and smooths them again over the same back-off.
    seen: Vec<f64>,
    deterministic: bool,
    /// The back-off of every unseen full context looked up so far, by key ([`CtxModel::lookup`]).
    unseen: SharedMemo<u64, ActionDist>,
    /// The key bits of the shape's perception parts, by the current perception's code (every
    /// code past the padding `|X|` reads as `|X| + 1`), empty when the schema has too many
    /// perceptions to tabulate: a part's value takes two divisions by the schema's radices, and
    /// a by-parts shape reads four to eight of them at every step of every trace it scores.
    parts_key: Vec<u64>,
    /// The shape's other features and their shifts, which the key reads as it goes.
    rest: (Vec<Feature>, Vec<u32>),
}

/// The most perception codes [`CtxModel`] tabulates its parts' key bits for.
const MAX_TABLED_PERCEPTIONS: u32 = 1 << 16;

/// The features a shape was chosen as: the current perception's parts, where the shape reads
/// them all in order ([`by_parts`]), folded back into the `x0` they replace.
fn chosen_features(shape: &[Feature], space: Space) -> Vec<Feature> {
    let parts = usize::from(space.parts);
    let whole = |at: usize| {
        shape.len() - at >= parts
            && (0..parts).all(|i| shape[at + i] == Feature::PerceptionPart(i as u8))
    };
    match shape.iter().position(|f| *f == Feature::PerceptionPart(0)) {
        Some(at) if parts >= 2 && whole(at) => {
            let mut v = shape.to_vec();
            v.splice(at..at + parts, [Feature::Perception(0)]);
            v
        }
        _ => shape.to_vec(),
    }
}

/// A shape holds at most `max_features` features chosen ([`chosen_features`]: the current
/// perception read by its parts counts as the one feature it replaces), and at most
/// [`MAX_FEATURES`] in all.
fn check_shape_length(
    shape: &[Feature],
    space: Space,
    max_features: u8,
) -> std::result::Result<(), String> {
    let chosen = chosen_features(shape, space).len();
    if chosen > usize::from(max_features) || shape.len() > usize::from(MAX_FEATURES) {
        return Err(format!(
            "a shape of {} features exceeds max_features = {max_features}",
            shape.len()
        ));
    }
    Ok(())
}

/// `masks[a]`: the bits of a full key (each shape position at its shift) that sub-shape `a`, a set
/// of shape positions, keeps.
fn sub_shape_masks(shape: &[Feature], shifts: &[u32], space: Space) -> Vec<u64> {
    (0..1usize << shape.len())
        .map(|a| {
            (0..shape.len())
                .filter(|i| a >> i & 1 == 1)
                .map(|i| ((1u64 << shape[i].bits(space)) - 1) << shifts[i])
                .sum()
        })
        .collect()
}

/// The key of sub-shape `a`'s context in a full key (its masked fields, tagged with `a`).
#[inline]
fn lattice_key(masks: &[u64], a: usize, key: u64) -> u64 {
    (a as u64) << SUBSET_SHIFT | key & masks[a]
}

/// The mixture of the parents' distributions by their weights ([`Backoff`]): a mixture is never
/// much worse than its best-weighted member, so a context unseen on a new map costs little as long
/// as a sub-context the weights trust knows the answer (a product of experts, tried first, was
/// catastrophic whenever one parent was confidently wrong, such as `x_t` alone for Crash).
fn combine(parents: &[ActionDist], weights: &[f64], ny: usize) -> ActionDist {
    let mut d = [0.0; MAX_ACTIONS];
    for (y, p) in d[..ny].iter_mut().enumerate() {
        *p = parents
            .iter()
            .zip(weights)
            .map(|(d, w)| d[y] * w)
            .sum::<f64>();
    }
    d
}

/// Per-step working memory of the lattice walk for an unseen context: the distribution of each
/// sub-shape computed at step `stamp`.
struct Memo {
    stamp: Vec<u32>,
    dist: Vec<ActionDist>,
    now: u32,
    stack: Vec<usize>,
}

impl Memo {
    fn new(subsets: usize) -> Memo {
        Memo {
            stamp: vec![0; subsets],
            dist: vec![[0.0; MAX_ACTIONS]; subsets],
            now: 0,
            stack: Vec::new(),
        }
    }
}

impl Learner for CtxParams {
    type Model = CtxModel;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<CtxModel> {
        let (schema, memory) = crate::learn::training_schema(traces, self.memory, "ctx", 128)?;
        if traces.iter().all(Trace::is_empty) {
            return Err(Error::Invalid(format!(
                "cannot train ctx '{label}' ({memory}): no observations"
            )));
        }
        let space = Space::of(&schema);
        let features = candidates(memory, self.runs, space);
        let cols = Columns::new(traces, &features, memory, space, self.folds, self.seed);
        let greedy = select(&cols, &features, space, self.max_features, self.min_gain);
        let selection = shortest_code(&cols, &features, space, self.max_features, greedy);
        let selection = by_parts(&cols, &features, space, selection);
        let subset: Option<Vec<usize>> = selection
            .shape
            .iter()
            .map(|f| features.iter().position(|c| c == f))
            .collect();
        let weights = match subset {
            Some(subset) => backoff::learn(&cols, &subset, &features, space),
            None => Backoff::uniform(selection.shape.len()),
        };
        self.fit_selection(traces, label, selection, weights)
    }
}

impl CtxParams {
    /// The model of a given selection and back-off weights (its shape counted on `traces`), as
    /// `fit` ends.
    pub(crate) fn fit_selection(
        &self,
        traces: &[Trace],
        label: &str,
        selection: Selection,
        backoff: Backoff,
    ) -> Result<CtxModel> {
        let (schema, memory) = crate::learn::training_schema(traces, self.memory, "ctx", 128)?;
        let space = Space::of(&schema);
        let mut counts: FxHashMap<Vec<u32>, Row> = FxHashMap::default();
        for trace in traces {
            let mut h = History::new(memory, space);
            for o in &trace.observations {
                h.push_perception(o.perception);
                let values = h.values(&selection.shape, memory);
                counts.entry(values).or_insert([0; MAX_ACTIONS])[o.action.index()] += 1;
                h.push_action(o.action);
            }
        }
        let mut rows: Vec<(Vec<u32>, Row)> = counts.into_iter().collect();
        rows.sort_unstable();
        CtxModel::build(label, memory, schema, *self, selection, backoff, rows)
            .map_err(Error::Invalid)
    }
}

fn pack(values: &[u32], shifts: &[u32]) -> u64 {
    values
        .iter()
        .zip(shifts)
        .fold(0, |k, (&v, &at)| k | u64::from(v) << at)
}

impl StepFactors for CtxModel {
    fn for_each_log_prob(&self, trace: &Trace, f: impl FnMut(usize, f64)) {
        if self.params.adaptive {
            self.for_each_adaptive_log_prob(trace, f);
        } else {
            self.for_each_static_log_prob(trace, f);
        }
    }
}

/// The full contexts met while scoring a trace prequentially, one record each (slot-numbered):
/// its training counts plus the trace's counts so far, and the distribution its Witten-Bell backs
/// off to (fixed: the training lattice). The trace's counts are real numbers, since segmentation
/// counts a step by the probability that this behaviour produced it ([`CtxSteps`]); recognition
/// adds whole steps, and whole counts add up exactly in `f64`.
///
/// A record is `2 + 2|Y|` numbers in a row, `[total, distinct, C(y).., lower(y)..]`: a step reads
/// four of them, which then share a cache line or two (a record of `MAX_ACTIONS`-wide arrays was
/// 272 bytes, and a trace meets hundreds of contexts). `total` is the sum of the counts and
/// `distinct` Witten-Bell's `T`, `sum_y min(1, C(y))`, kept as the trace adds to them: the number
/// of distinct actions for whole counts, and for a fraction of a step the fraction, so that a step
/// 1e-9 likely does not count as a new action seen.
#[derive(Clone)]
struct MetTable {
    ny: usize,
    data: Vec<f64>,
}

impl MetTable {
    fn new(ny: usize) -> MetTable {
        MetTable {
            ny,
            data: Vec::new(),
        }
    }

    fn stride(ny: usize) -> usize {
        2 + 2 * ny
    }

    /// The record of a context with training counts `counts` (`|Y|` of them) backing off to
    /// `lower`, appended to `out`.
    fn record(counts: &[u64], lower: &[f64], out: &mut Vec<f64>) {
        let counts = counts.iter().map(|&c| c as f64);
        out.push(counts.clone().sum());
        out.push(counts.clone().map(|c| c.min(1.0)).sum());
        out.extend(counts);
        out.extend_from_slice(lower);
    }

    /// Appends a record (`stride` numbers), the next slot.
    fn push(&mut self, record: &[f64]) {
        self.data.extend_from_slice(record);
    }

    /// Appends the record of an unseen context: no counts, backing off to `lower`.
    fn push_unseen(&mut self, lower: &[f64]) {
        self.data.extend(std::iter::repeat_n(0.0, 2 + self.ny));
        self.data.extend_from_slice(lower);
    }

    /// The number of slots.
    fn len(&self) -> usize {
        self.data.len() / Self::stride(self.ny)
    }

    fn at(&self, slot: usize) -> &[f64] {
        let n = Self::stride(self.ny);
        &self.data[slot * n..][..n]
    }

    /// Slot `slot`'s record set back to `from`'s.
    fn reset(&mut self, slot: usize, from: &MetTable) {
        let n = Self::stride(self.ny);
        self.data[slot * n..][..n].copy_from_slice(from.at(slot));
    }

    /// Witten-Bell's `P(y)` over the slot's `lower`: the one entry of [`witten_bell`] the step
    /// needs.
    #[inline]
    fn prob(&self, slot: usize, y: usize) -> f64 {
        let r = self.at(slot);
        let (total, distinct) = (r[0], r[1]);
        let lower = r[2 + self.ny + y];
        if total == 0.0 {
            return lower;
        }
        (r[2 + y] + distinct * lower) / (total + distinct)
    }

    /// Adds `w` (in [0, 1]) of a step that took action `y` to the slot.
    #[inline]
    fn add(&mut self, slot: usize, y: usize, w: f64) {
        let n = Self::stride(self.ny);
        let r = &mut self.data[slot * n..][..n];
        let before = r[2 + y];
        r[2 + y] += w;
        r[1] += r[2 + y].min(1.0) - before.min(1.0);
        r[0] += w;
    }
}

/// A trace as the prequential score meets it ([`SequenceModel::reweighable`]): each step's slot
/// (its full context, numbered as first met) and action, and each slot's training counts and
/// back-off; a pass copies a slot's counts when it first touches it (`stamp`), so a pass over a
/// few steps costs those steps alone.
struct CtxSteps {
    slots: Vec<u32>,
    actions: Vec<u8>,
    initial: MetTable,
    scratch: MetTable,
    stamp: Vec<u32>,
    now: u32,
}

impl Reweighable for CtxSteps {
    fn log_probs(&mut self, range: Range<usize>, weights: &[f64], out: &mut [f64]) {
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.stamp.fill(0);
            self.now = 1;
        }
        let steps = self.slots[range.clone()].iter().zip(&self.actions[range]);
        for ((&slot, &y), (o, &w)) in steps.zip(out.iter_mut().zip(weights)) {
            let s = slot as usize;
            if self.stamp[s] != self.now {
                self.scratch.reset(s, &self.initial);
                self.stamp[s] = self.now;
            }
            *o = self.scratch.prob(s, usize::from(y)).ln();
            self.scratch.add(s, usize::from(y), w);
        }
    }
}

impl CtxModel {
    /// Every step by the training counts alone.
    fn for_each_static_log_prob(&self, trace: &Trace, mut f: impl FnMut(usize, f64)) {
        let full = self.masks.len() - 1;
        let mut memo = self.memo();
        let mut h = self.history();
        for (t, o) in trace.observations.iter().enumerate() {
            h.push_perception(o.perception);
            let key = self.key(&h);
            let y = o.action.index();
            let lp = match self.index.get(&lattice_key(&self.masks, full, key)) {
                Some(&i) => self.log_p[i as usize][y],
                None => self.lookup(key, &mut memo).0[y].ln(),
            };
            f(t, lp);
            h.push_action(o.action);
        }
    }

    /// Every step by its context's training counts plus the trace's own earlier steps in that
    /// context (the module notes).
    fn for_each_adaptive_log_prob(&self, trace: &Trace, mut f: impl FnMut(usize, f64)) {
        self.walk_prequential(trace, |t, met, slot, y| f(t, met.prob(slot, y).ln()));
    }

    /// Follows `trace`, handing `f` each step's context as met so far (training counts plus the
    /// trace's earlier steps: its slot of the table) and the observed action, then adding the step.
    fn walk_prequential(&self, trace: &Trace, mut f: impl FnMut(usize, &MetTable, usize, usize)) {
        let mut met = MetTable::new(usize::from(self.space.actions));
        self.walk_slots(trace, &mut met, |t, met, slot, y| {
            let slot = slot as usize;
            f(t, met, slot, y);
            met.add(slot, y, 1.0);
        });
    }

    /// Follows `trace`, handing `f` each step, the slot of its full context (numbered in the
    /// order first met, its record in `met`: appended when the slot is new, with its training
    /// counts and back-off) and the observed action.
    fn walk_slots(
        &self,
        trace: &Trace,
        met: &mut MetTable,
        mut f: impl FnMut(usize, &mut MetTable, u32, usize),
    ) {
        let mut memo = self.memo();
        // The contexts met, by key: their slots (small values keep the map's probes in cache).
        let mut index: FxHashMap<u64, u32> = FxHashMap::default();
        let mut h = self.history();
        for (t, o) in trace.observations.iter().enumerate() {
            h.push_perception(o.perception);
            let key = self.key(&h);
            let y = o.action.index();
            let next = index.len() as u32;
            let slot = *index.entry(key).or_insert(next);
            if slot == next {
                self.met(key, &mut memo, met);
            }
            f(t, met, slot, y);
            h.push_action(o.action);
        }
    }

    /// Each step's whole prequential distribution (its first `|Y|` entries, by [`witten_bell`])
    /// and the observed action: what the tests hold the one-entry [`Met::prob`] to.
    #[cfg(test)]
    fn for_each_adaptive_dist(&self, trace: &Trace, mut f: impl FnMut(usize, &[f64], usize)) {
        let ny = usize::from(self.space.actions);
        let mut d = [0.0; MAX_ACTIONS];
        self.walk_prequential(trace, |t, met, slot, y| {
            let r = met.at(slot);
            let counts: Vec<u64> = r[2..2 + ny].iter().map(|&c| c as u64).collect();
            witten_bell(&counts, &r[2 + ny..], &mut d[..ny]);
            f(t, &d[..ny], y);
        });
    }

    /// Appends to `met` a full context's training counts and back-off: for a seen context the
    /// mixture of its sub-contexts' distributions (as [`CtxModel::build`] smoothed it), for an
    /// unseen one its lattice walk with no counts.
    fn met(&self, key: u64, memo: &mut Memo, met: &mut MetTable) {
        let ny = usize::from(self.space.actions);
        match self.full.get(&key) {
            Some(&i) => {
                let n = MetTable::stride(ny);
                met.push(&self.seen[i as usize * n..][..n]);
            }
            None => met.push_unseen(&self.unseen.get_or(key, || self.walk(key, memo))[..ny]),
        }
    }

    /// What a seen context of sub-shape `a` (its key, or any full key holding it) backs off to:
    /// the uniform for the empty sub-shape, else the mixture of its parents' stored distributions
    /// by the learned weights (each parent drops one feature, and is seen since the context is).
    fn back_off(&self, a: usize, key: u64) -> ActionDist {
        let ny = usize::from(self.space.actions);
        if a == 0 {
            return uniform_dist(ny);
        }
        let members = (0..self.selection.shape.len()).filter(|i| a >> i & 1 == 1);
        let parents: Vec<ActionDist> = members
            .clone()
            .map(|i| self.dists[self.index[&lattice_key(&self.masks, a & !(1 << i), key)] as usize])
            .collect();
        let weights: Vec<f64> = members.map(|i| self.backoff.of(a)[i]).collect();
        combine(&parents, &weights, ny)
    }
}

impl CtxModel {
    /// The model of a selection and its full-shape counts (checked: the model file's rows).
    fn build(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        params: CtxParams,
        selection: Selection,
        backoff: Backoff,
        rows: Vec<(Vec<u32>, Row)>,
    ) -> std::result::Result<CtxModel, String> {
        let space = Space::of(&schema);
        let ny = usize::from(space.actions);
        let shape = &selection.shape;
        for (i, f) in shape.iter().enumerate() {
            if !f.fits(memory, params.runs, space) {
                return Err(format!(
                    "feature {f} is not in the candidates of memory {memory} with runs = {} on \
                     schema '{}'",
                    params.runs,
                    schema.name()
                ));
            }
            if shape[..i].contains(f) {
                return Err(format!("feature {f} appears twice in the shape"));
            }
        }
        check_shape_length(shape, space, params.max_features)?;
        if !(selection.heldout.is_empty() || selection.heldout.len() == shape.len() + 1)
            || selection.heldout.iter().any(|v| !v.is_finite() || *v > 0.0)
        {
            return Err(format!(
                "heldout must be empty or {} finite log-likelihoods <= 0",
                shape.len() + 1
            ));
        }
        if backoff.len() != shape.len() {
            return Err(format!(
                "backoff weights for a shape of {} features, the shape has {}",
                backoff.len(),
                shape.len()
            ));
        }
        let shifts = shifts(shape, space)?;
        if rows.is_empty() {
            return Err("no contexts".into());
        }
        for (r, (values, counts)) in rows.iter().enumerate() {
            if values.len() != shape.len() {
                return Err(format!(
                    "context {values:?} has {} values for a shape of {}",
                    values.len(),
                    shape.len()
                ));
            }
            if let Some((f, v)) = shape
                .iter()
                .zip(values)
                .find(|(f, v)| u64::from(**v) >= f.radix(space))
            {
                return Err(format!(
                    "context {values:?}: value {v} out of range for {f}"
                ));
            }
            if counts.iter().all(|&c| c == 0) {
                return Err(format!("context {values:?} has no counts"));
            }
            if counts[ny..].iter().any(|&c| c != 0) {
                return Err(format!(
                    "context {values:?} counts actions past the schema's {ny}"
                ));
            }
            if r > 0 && rows[r - 1].0 >= *values {
                return Err(format!("contexts not in ascending order at {values:?}"));
            }
        }
        let mut total = 0u64;
        for (_, c) in &rows {
            for &n in c {
                total = total.checked_add(n).ok_or("counts overflow a u64")?;
            }
        }
        let m = shape.len();
        let subsets = 1usize << m;
        let masks = sub_shape_masks(shape, &shifts, space);
        let mut model = CtxModel {
            label: label.to_owned(),
            memory,
            schema,
            space,
            params,
            selection,
            backoff,
            shifts,
            rows,
            masks,
            index: FxHashMap::default(),
            dists: Vec::new(),
            log_p: Vec::new(),
            single: Vec::new(),
            full: FxHashMap::default(),
            seen: Vec::new(),
            deterministic: false,
            unseen: SharedMemo::new(),
            parts_key: Vec::new(),
            rest: (Vec::new(), Vec::new()),
        };
        model.tabulate_parts();
        // Sub-shapes in ascending order: a parent (one position fewer) is a smaller number, so its
        // contexts are in place before its children need them; every projection of a seen context
        // is seen.
        let keys: Vec<u64> = model
            .rows
            .iter()
            .map(|(v, _)| pack(v, &model.shifts))
            .collect();
        for a in 0..subsets {
            let mut sums: FxHashMap<u64, Row> = FxHashMap::default();
            for (key, (_, c)) in keys.iter().zip(&model.rows) {
                let row = sums
                    .entry(lattice_key(&model.masks, a, *key))
                    .or_insert([0; MAX_ACTIONS]);
                for y in 0..ny {
                    row[y] += c[y];
                }
            }
            let mut seen: Vec<(u64, Row)> = sums.into_iter().collect();
            seen.sort_unstable();
            for (lk, counts) in seen {
                let lower = model.back_off(a, lk);
                let d = witten_bell_dist(&counts, &lower, ny);
                model.index.insert(lk, model.dists.len() as u32);
                model.dists.push(d);
                model.log_p.push(d.map(f64::ln));
                model
                    .single
                    .push(counts.iter().filter(|&&n| n > 0).count() == 1);
                if a == subsets - 1 {
                    // The full key: the lattice key without its sub-shape's tag.
                    let key = lk & !(u64::MAX << SUBSET_SHIFT);
                    model.full.insert(key, model.full.len() as u32);
                    MetTable::record(&counts[..ny], &lower[..ny], &mut model.seen);
                }
            }
        }
        let full = subsets - 1;
        model.deterministic = keys
            .iter()
            .all(|&k| model.single[model.index[&lattice_key(&model.masks, full, k)] as usize]);
        Ok(model)
    }

    /// The chosen features, most useful first (the back-off drops them from the end).
    pub fn shape(&self) -> &[Feature] {
        &self.selection.shape
    }

    /// The selection's held-out log-likelihoods per observation (see [`Selection::heldout`]).
    pub fn heldout(&self) -> &[f64] {
        &self.selection.heldout
    }

    /// Each sub-shape's weights on its parents.
    pub fn backoff(&self) -> &Backoff {
        &self.backoff
    }

    pub fn params(&self) -> CtxParams {
        self.params
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    /// Whether every training context was followed by one action (the clone acts by argmax).
    pub fn is_deterministic(&self) -> bool {
        self.deterministic
    }

    /// `P(. | c)` of the full context of key `key`, and whether it was seen followed by a single
    /// action: a seen context's stored distribution, else its lattice walk ([`CtxModel::walk`]),
    /// remembered across calls ([`SharedMemo`]): a clone on a new map, and every trace scored on
    /// one, meets the same unseen contexts over and over.
    fn lookup(&self, key: u64, memo: &mut Memo) -> (ActionDist, bool) {
        let full = self.masks.len() - 1;
        if let Some(&i) = self.index.get(&lattice_key(&self.masks, full, key)) {
            return (self.dists[i as usize], self.single[i as usize]);
        }
        (self.unseen.get_or(key, || self.walk(key, memo)), false)
    }

    /// The back-off of an unseen full context: the lattice walk down to the seen sub-contexts
    /// (iterative, each sub-shape computed once).
    fn walk(&self, key: u64, memo: &mut Memo) -> ActionDist {
        let full = self.masks.len() - 1;
        memo.now = memo.now.wrapping_add(1);
        if memo.now == 0 {
            memo.stamp.fill(0);
            memo.now = 1;
        }
        let now = memo.now;
        memo.stack.clear();
        memo.stack.push(full);
        let mut parents = Vec::with_capacity(self.selection.shape.len());
        let mut weights = Vec::with_capacity(self.selection.shape.len());
        while let Some(&a) = memo.stack.last() {
            if memo.stamp[a] == now {
                memo.stack.pop();
                continue;
            }
            if let Some(&i) = self.index.get(&lattice_key(&self.masks, a, key)) {
                memo.dist[a] = self.dists[i as usize];
                memo.stamp[a] = now;
                memo.stack.pop();
                continue;
            }
            // Unseen (never the empty sub-shape, which holds every step): its parents first.
            let mut ready = true;
            for i in (0..self.selection.shape.len()).filter(|i| a >> i & 1 == 1) {
                let p = a & !(1 << i);
                if memo.stamp[p] != now {
                    memo.stack.push(p);
                    ready = false;
                }
            }
            if ready {
                parents.clear();
                weights.clear();
                for i in (0..self.selection.shape.len()).filter(|i| a >> i & 1 == 1) {
                    parents.push(memo.dist[a & !(1 << i)]);
                    weights.push(self.backoff.of(a)[i]);
                }
                memo.dist[a] = combine(&parents, &weights, usize::from(self.space.actions));
                memo.stamp[a] = now;
                memo.stack.pop();
            }
        }
        memo.dist[full]
    }

    fn memo(&self) -> Memo {
        Memo::new(self.masks.len())
    }

    /// `P(. | c)` at the current step of a history.
    pub fn distribution(&self, history: &History) -> ActionDist {
        self.lookup(self.key(history), &mut self.memo()).0
    }

    /// The empty history of this model's memory and schema.
    pub fn history(&self) -> History {
        History::new(self.memory, self.space)
    }

    /// The schema it was trained on.
    pub fn schema(&self) -> &Arc<Schema> {
        &self.schema
    }

    #[inline]
    fn key(&self, h: &History) -> u64 {
        match self
            .parts_key
            .get(h.current.min(self.space.perceptions + 1) as usize)
        {
            Some(parts) => parts | h.key(&self.rest.0, &self.rest.1, self.memory),
            None => h.key(&self.selection.shape, &self.shifts, self.memory),
        }
    }

    /// Fills [`CtxModel::parts_key`] and [`CtxModel::rest`] from the shape, when it reads parts.
    fn tabulate_parts(&mut self) {
        let shape = &self.selection.shape;
        let is_part = |f: &Feature| matches!(f, Feature::PerceptionPart(_));
        if !shape.iter().any(is_part) || self.space.perceptions >= MAX_TABLED_PERCEPTIONS {
            return;
        }
        let placed = shape.iter().copied().zip(self.shifts.iter().copied());
        let (parts, rest): (Vec<_>, Vec<_>) = placed.partition(|(f, _)| is_part(f));
        let mut h = self.history();
        let window = self.memory.context(&h.window);
        self.parts_key = (0..=self.space.perceptions + 1)
            .map(|x| {
                h.current = x;
                parts.iter().fold(0, |key, &(f, at)| {
                    key | u64::from(h.value(f, self.memory, window)) << at
                })
            })
            .collect();
        self.rest = rest.into_iter().unzip();
    }

    /// The shape as text, selection order: `y1 x0 d2`, or `unigram` for the empty shape.
    pub fn shape_text(&self) -> String {
        if self.selection.shape.is_empty() {
            return "unigram".into();
        }
        let names: Vec<String> = self
            .selection
            .shape
            .iter()
            .map(Feature::to_string)
            .collect();
        names.join(" ")
    }
}

/// A [`CtxModel`] acting: it keeps its own history and random stream. Where the training data
/// were deterministic (the context was seen, always followed by the same action) it takes that
/// action; elsewhere it samples the distribution.
pub struct CtxAgent<'a> {
    model: &'a CtxModel,
    history: History,
    rng: ChaCha8Rng,
    memo: RefCell<Memo>,
}

impl CtxAgent<'_> {
    /// The distribution it acts by after pushing `x` onto `h`: one-hot where training was
    /// deterministic.
    fn acting_dist(&self, h: &History) -> ActionDist {
        let (d, single) = self
            .model
            .lookup(self.model.key(h), &mut self.memo.borrow_mut());
        if single {
            let mut one = [0.0; crate::world::MAX_ACTIONS];
            one[argmax(&d).index()] = 1.0;
            one
        } else {
            d
        }
    }
}

impl Strategy for CtxAgent<'_> {
    fn name(&self) -> &str {
        &self.model.label
    }

    fn reset(&mut self, seed: u64) {
        self.history = self.model.history();
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn step(&mut self, x: Perception) -> Action {
        self.history.push_perception(x);
        let d = self.acting_dist(&self.history);
        let y = sample(&d, self.rng.random::<f64>());
        self.history.push_action(y);
        y
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        let mut h = self.history;
        h.push_perception(x);
        self.acting_dist(&h)
    }

    fn observe(&mut self, x: Perception, y: Action) {
        self.history.push_perception(x);
        self.history.push_action(y);
    }

    fn is_stochastic(&self) -> bool {
        true
    }
}

impl Behaviour for CtxModel {
    fn label(&self) -> &str {
        &self.label
    }

    fn is_stochastic(&self) -> bool {
        true
    }

    fn agent(&self, seed: u64) -> Box<dyn Strategy + '_> {
        Box::new(CtxAgent {
            model: self,
            history: self.history(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            memo: RefCell::new(self.memo()),
        })
    }

    fn schema(&self) -> Arc<Schema> {
        self.schema.clone()
    }
}

impl SequenceModel for CtxModel {
    fn score(&self, trace: &Trace) -> Score {
        score_of_steps(self, trace)
    }

    fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
        log_probs_of_steps(self, trace)
    }

    fn score_and_steps(&self, trace: &Trace) -> (Score, Vec<f64>) {
        score_and_log_probs_of_steps(self, trace)
    }

    fn reweighable<'a>(&'a self, trace: &'a Trace) -> Box<dyn Reweighable + 'a> {
        if !self.params.adaptive {
            return Box::new(FixedSteps(self.step_log_probs(trace)));
        }
        let mut initial = MetTable::new(usize::from(self.space.actions));
        let mut slots = Vec::with_capacity(trace.len());
        let mut actions = Vec::with_capacity(trace.len());
        self.walk_slots(trace, &mut initial, |_, _, slot, y| {
            slots.push(slot);
            actions.push(y as u8);
        });
        let steps = CtxSteps {
            slots,
            actions,
            stamp: vec![0; initial.len()],
            scratch: initial.clone(),
            initial,
            now: 0,
        };
        Box::new(steps)
    }

    fn adapts(&self) -> bool {
        self.params.adaptive
    }

    fn structure(&self) -> Structure {
        Structure {
            states: None,
            shape: self.shape_text(),
        }
    }
}

/// The model file's `params`: the settings, the chosen shape and the selection's held-out scores.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CtxFileParams {
    runs: u8,
    folds: u8,
    max_features: u8,
    min_gain: f64,
    /// Absent in files written before prequential scoring: those read as `true`, the default (the
    /// counts are the same; only the scoring differs).
    #[serde(default = "adaptive_default")]
    adaptive: bool,
    shape: Vec<String>,
    heldout: Vec<f64>,
    /// Each sub-shape's weights on its parents, sub-shape-major (`2^m` rows of `m`, see
    /// [`Backoff`]). Absent in files written before learned weights: those read as the mean of the
    /// parents, the back-off they were scored with.
    #[serde(default)]
    backoff: Vec<f64>,
}

fn adaptive_default() -> bool {
    CtxParams::default().adaptive
}

/// The model file's `counts`: `[[feature values in shape order], [C(c, y) per action of the
/// schema]]` per seen full context, ascending (the shorter levels are their sums, rebuilt on
/// load).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CtxFileCounts {
    contexts: Vec<(Vec<u32>, Vec<u64>)>,
}

impl StoredModel for CtxModel {
    type Params = CtxFileParams;
    type Counts = CtxFileCounts;

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    fn parts(&self) -> (CtxFileParams, CtxFileCounts) {
        (
            CtxFileParams {
                runs: self.params.runs,
                folds: self.params.folds,
                max_features: self.params.max_features,
                min_gain: self.params.min_gain,
                adaptive: self.params.adaptive,
                shape: self
                    .selection
                    .shape
                    .iter()
                    .map(Feature::to_string)
                    .collect(),
                heldout: self.selection.heldout.clone(),
                backoff: self.backoff.values().to_vec(),
            },
            CtxFileCounts {
                contexts: self
                    .rows
                    .iter()
                    .map(|(v, c)| (v.clone(), c[..usize::from(self.space.actions)].to_vec()))
                    .collect(),
            },
        )
    }

    fn from_parts(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        p: CtxFileParams,
        counts: CtxFileCounts,
    ) -> std::result::Result<CtxModel, String> {
        let params = CtxParams {
            memory,
            seed: 0,
            runs: p.runs,
            folds: p.folds,
            max_features: p.max_features,
            min_gain: p.min_gain,
            adaptive: p.adaptive,
        };
        params.check_settings().map_err(|e| e.to_string())?;
        let shape = p
            .shape
            .iter()
            .map(|s| s.parse::<Feature>())
            .collect::<std::result::Result<Vec<_>, _>>()?;
        // Before the weights, whose number grows as `2^m`.
        check_shape_length(&shape, Space::of(&schema), params.max_features)?;
        let backoff = if p.backoff.is_empty() {
            Backoff::uniform(shape.len())
        } else {
            Backoff::from_values(shape.len(), p.backoff)?
        };
        let selection = Selection {
            shape,
            heldout: p.heldout,
        };
        let ny = schema.action_count();
        let mut rows = Vec::with_capacity(counts.contexts.len());
        for (values, c) in counts.contexts {
            if c.len() != ny {
                return Err(format!(
                    "context {values:?} has {} counts; the schema has {ny} actions",
                    c.len()
                ));
            }
            let mut row = [0; MAX_ACTIONS];
            row[..ny].copy_from_slice(&c);
            rows.push((values, row));
        }
        CtxModel::build(label, memory, schema, params, selection, backoff, rows)
    }

    fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        Some(self)
    }
}

#[cfg(test)]
mod tests;
