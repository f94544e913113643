//! The probabilistic transducer the thesis names as future work: `P(y_t | context_t)`.
//!
//! Unlike the [`Pfa`](super::Pfa), it has no next-state term: the next perception comes from the map,
//! not from the behaviour, so a trace's probability is `sum_t log P(y_t | c_t)` over **all** steps
//! `t = 0 .. m-1` (contexts holding padding at a trace's start are contexts too, and are trained
//! on). [`Score::observations`] is `m`.
//!
//! **Smoothing**: Witten-Bell interpolated back-off over shorter contexts,
//! `P(y | c) = (C(c, y) + T(c) P(y | c')) / (C(c) + T(c))`, with `C` the training counts, `T(c)` the
//! number of distinct actions seen after `c`, and `c'` the back-off context. A context never seen
//! (`C(c) = 0`) uses `P(y | c')` unchanged. The back-off chain of a memory `(k, j)`
//! ([`backoff_chain`]) drops the oldest action while `j >= k` (and `j > 0`), else the oldest
//! perception, down to `(1, 0)`: Model 3 `(2,1)` -> `(1,1)` -> `(1,0)`; `(3,2)` -> `(2,2)` ->
//! `(2,1)` -> `(1,1)` -> `(1,0)`. Below `(1, 0)` comes the empty context (the action unigram,
//! Witten-Bell smoothed too), and below that the uniform `1/|Y|`, so every probability is
//! positive.
//! The shorter context is always the most recent part of the longer one
//! ([`MemoryModel::shorten`]).
//!
//! **Kneser-Ney** (`smoothing = "kneser_ney"`): interpolated modified Kneser-Ney over the same chain
//! (Chen and Goodman 1999), `P(y | c) = (N(c, y) - D(N(c, y))) / N(c) + gamma(c) P(y | c')` with
//! `gamma(c) = (D1 N1(c) + D2 N2(c) + D3+ N3+(c)) / N(c)`. `N` is the raw count `C` at the full
//! memory and the continuation count below it: `N(c, y)` = the number of distinct contexts one level
//! longer that back off to `c` and saw `y` (for the empty context, the number of `(1, 0)` contexts
//! that saw `y`). Each level (and the empty context) has its own `D1, D2, D3+` from the
//! count-of-counts of its `N` ([`kneser_ney_discounts`]); the empty context interpolates with the
//! uniform `1/|Y|`. Every discount is positive, so every probability is. An unseen context uses its
//! back-off unchanged, as under Witten-Bell.
//!
//! **Store.** Only the counts of the full memory are kept, one row per seen context, sorted by a
//! *back-off key*: the context's elements re-packed so that the element each back-off step drops
//! comes lowest and `x_t` (kept to the end) highest. Every shorter context is then a prefix of the
//! key, and the full contexts it covers are one contiguous run of rows, whose sum is its counts: no
//! shorter level is stored. Training walks this trie once, in order, and keeps `log P(y | c)` for
//! every seen `(c, y)`, so scoring a seen pair is one lookup. A run shared by a single full context
//! has that context's counts at every level it spans, so the walk applies them without splitting;
//! runs of more than [`BIG_RUN`] rows keep their distribution, so that scoring an unseen pair sums
//! at most [`BIG_RUN`] neighbouring rows per level before reaching a stored one. For memories of at
//! most 13 bits (Models 1-3) the whole table of `log P(y | c)` over every packable context is
//! precomputed as well.
//!
//! **Any schema.** Fields are as wide as the schema's coding, a context's unknown perception is a
//! code like any other (never trained on, so it backs off), and distributions have the schema's
//! `|Y|` entries, zeros after. Back-off keys are `u128`, the full context re-packed, never a hash: a
//! memory wider than 64 bits (a rich schema) is handled like any other, its events sorted as
//! `u128`, or as `(key, action)` pairs when the key and the action's bits pass 128.

use super::counts::prefetch;
use crate::agents::{ActionDist, Context, MemoryModel, Policy, uniform_dist};
use crate::error::{Error, Result};
use crate::learn::{
    Learner, Score, SequenceModel, StepFactors, Structure, log_probs_of_steps,
    score_and_log_probs_of_steps, score_of_steps, training_schema,
};
use crate::trace::{Trace, for_each_context};
use crate::world::{MAX_ACTIONS, Schema};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// How a [`Transducer`] smooths its counts over the back-off chain (see the module notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Smoothing {
    /// Interpolated Witten-Bell: the weight of the back-off is the number of distinct actions seen.
    #[default]
    WittenBell,
    /// Interpolated modified Kneser-Ney (Chen and Goodman 1999): three discounts per level from its
    /// count-of-counts, continuation counts below the full memory.
    KneserNey,
}

impl Smoothing {
    /// Every smoothing, the default first.
    pub const ALL: [Smoothing; 2] = [Smoothing::WittenBell, Smoothing::KneserNey];

    pub fn name(self) -> &'static str {
        match self {
            Smoothing::WittenBell => "witten_bell",
            Smoothing::KneserNey => "kneser_ney",
        }
    }

    /// Whether it is the default (model files write the setting only when it is not).
    pub fn is_default(&self) -> bool {
        *self == Smoothing::default()
    }
}

/// Hyperparameters of a [`Transducer`]: its memory model (set per run, not a setting) and its
/// smoothing (`smoothing = "witten_bell"`, the default, or `"kneser_ney"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransducerParams {
    #[serde(skip)]
    memory: MemoryModel,
    pub smoothing: Smoothing,
}

impl Default for TransducerParams {
    fn default() -> Self {
        TransducerParams::new(MemoryModel::MODEL3)
    }
}

impl crate::learn::LearnerParams for TransducerParams {
    const USES_ENCODING: bool = false;
    const SCORES_TRACES: bool = true;

    fn set_up(&mut self, memory: MemoryModel, _encoding: crate::learn::Encoding, _seed: u64) {
        self.memory = memory;
    }

    fn check(&self) -> Result<()> {
        Ok(())
    }

    fn seed_matters(&self, _traces: &[Trace]) -> bool {
        false
    }
}

impl TransducerParams {
    /// A Witten-Bell transducer over this memory.
    pub fn new(memory: MemoryModel) -> Self {
        TransducerParams {
            memory,
            smoothing: Smoothing::default(),
        }
    }

    pub fn with_smoothing(mut self, smoothing: Smoothing) -> Self {
        self.smoothing = smoothing;
        self
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }
}

/// The memories a context backs off through, longest first, ending with `(1, 0)`.
pub fn backoff_chain(memory: MemoryModel) -> Vec<MemoryModel> {
    std::iter::successors(Some(memory), |m| m.shorter()).collect()
}

/// Action counts of one context: the schema's `|Y|` first, zeros after.
type Row = [u64; MAX_ACTIONS];
/// A back-off key: a full context's fields re-packed (see the module notes).
type Key = u128;

/// The integer a query computes a key in: `u64` when every key of the layout fits, else [`Key`].
trait Word: Copy + Ord + std::ops::Shr<u32, Output = Self> {
    /// The low bits of a stored key.
    fn of(key: Key) -> Self;
    fn widen(self) -> Key;
}

impl Word for u64 {
    #[inline]
    fn of(key: Key) -> u64 {
        key as u64
    }
    #[inline]
    fn widen(self) -> Key {
        Key::from(self)
    }
}

impl Word for u128 {
    #[inline]
    fn of(key: Key) -> u128 {
        key
    }
    #[inline]
    fn widen(self) -> Key {
        self
    }
}

const DENSE_MAX_BITS: u32 = 13;

/// Runs of more than this many rows keep their distribution (see the module notes). A clone's
/// query smooths every level below the first stored run: at 2 instead of 8 a raw clone's 1M steps
/// took about 0.8x the time (`cargo bench --bench cloned`, Models 2 and 3), for about 40% more
/// heap on a (6,5) memory (2.3 -> 3.3 MB on 1.2M observations). The distributions are the same
/// to the bit: a stored one is the same smoothing steps taken at training.
pub const BIG_RUN: usize = 2;

/// A sortable `(back-off key, action)` event: packed into a `u64` or `u128` when the key's and the
/// action's bits fit, a pair otherwise.
trait Event: Copy + Ord {
    fn pack(key: Key, y: u8, label_bits: u32) -> Self;
    fn unpack(self, label_bits: u32) -> (Key, u8);
}

impl Event for u64 {
    #[inline]
    fn pack(key: Key, y: u8, label_bits: u32) -> u64 {
        (key as u64) << label_bits | u64::from(y)
    }
    #[inline]
    fn unpack(self, label_bits: u32) -> (Key, u8) {
        (
            Key::from(self >> label_bits),
            (self & ((1 << label_bits) - 1)) as u8,
        )
    }
}

impl Event for u128 {
    #[inline]
    fn pack(key: Key, y: u8, label_bits: u32) -> u128 {
        key << label_bits | u128::from(y)
    }
    #[inline]
    fn unpack(self, label_bits: u32) -> (Key, u8) {
        (self >> label_bits, (self & ((1 << label_bits) - 1)) as u8)
    }
}

impl Event for (u128, u8) {
    #[inline]
    fn pack(key: Key, y: u8, _: u32) -> (u128, u8) {
        (key, y)
    }
    #[inline]
    fn unpack(self, _: u32) -> (Key, u8) {
        self
    }
}

/// One element of a context: the `i`-th newest perception or action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Element {
    Perception(u8),
    Action(u8),
}

impl Element {
    /// Its offset in the packed context of `memory`.
    fn shift(self, memory: MemoryModel) -> u32 {
        match self {
            Element::Perception(i) => memory.perception_shift(i),
            Element::Action(i) => memory.action_shift(i),
        }
    }

    fn width(self, memory: MemoryModel) -> u32 {
        match self {
            Element::Perception(_) => memory.coding().perception_bits(),
            Element::Action(_) => memory.coding().action_bits(),
        }
    }

    /// The number of codes it takes: padding included, and for a perception the unknown one.
    fn radix(self, memory: MemoryModel) -> u128 {
        match self {
            Element::Perception(_) => u128::from(memory.coding().unknown_perception()) + 1,
            Element::Action(_) => u128::from(memory.coding().no_action()) + 1,
        }
    }
}

/// Where each element of a full context goes in the back-off key.
#[derive(Debug, Clone)]
struct KeyLayout {
    /// Per element, most significant first: `(shift in the full context, shift in the key, width,
    /// radix)`.
    fields: Vec<(u32, u32, u32, u128)>,
    elements: Vec<Element>,
    /// `drop[l]`: the key bits below the prefix of chain level `l` (0 for the full memory).
    drop: Vec<u32>,
    /// Every key fits 64 bits (the thesis's memories and most others): a query then computes in
    /// `u64`, which the hot paths of a clone's queries measured markedly faster than `u128`.
    narrow: bool,
}

impl KeyLayout {
    fn new(chain: &[MemoryModel]) -> KeyLayout {
        // Element dropped by each back-off step, first dropped first.
        let mut dropped = Vec::new();
        for w in chain.windows(2) {
            dropped.push(if w[1].actions() < w[0].actions() {
                Element::Action(w[0].actions() - 1)
            } else {
                Element::Perception(w[0].perceptions() - 1)
            });
        }
        let mut elements = vec![Element::Perception(0)];
        elements.extend(dropped.iter().rev());
        let full = chain[0];
        let mut fields = Vec::with_capacity(elements.len());
        let mut pos: u32 = elements.iter().map(|e| e.width(full)).sum();
        for &e in &elements {
            pos -= e.width(full);
            fields.push((e.shift(full), pos, e.width(full), e.radix(full)));
        }
        let mut drop = vec![0];
        let mut bits = 0;
        for e in &dropped {
            bits += e.width(full);
            drop.push(bits);
        }
        let narrow = fields.iter().map(|f| f.2).sum::<u32>() <= u64::BITS;
        KeyLayout {
            fields,
            elements,
            drop,
            narrow,
        }
    }

    /// The back-off key of a full context.
    #[inline]
    fn key(&self, ctx: u128) -> Key {
        if self.narrow {
            // Every field lies below bit 64 of the context and of the key.
            let (ctx, mut k) = (ctx as u64, 0u64);
            for &(from, to, width, _) in &self.fields {
                k |= ((ctx >> from) & ((1 << width) - 1)) << to;
            }
            return Key::from(k);
        }
        let mut k = 0;
        for &(from, to, width, _) in &self.fields {
            k |= ((ctx >> from) & ((1 << width) - 1)) << to;
        }
        k
    }

    /// The full context of a back-off key.
    fn context(&self, key: Key) -> u128 {
        let mut c = 0;
        for &(from, to, width, _) in &self.fields {
            c |= ((key >> to) & ((1 << width) - 1)) << from;
        }
        c
    }

    /// The key prefix of a context of chain level `level` (packed for that level's memory).
    fn level_key(&self, chain: &[MemoryModel], level: usize, ctx: u128) -> Key {
        let kept = self.elements.len() - level;
        let mut k = 0;
        for (&e, &(_, to, width, _)) in self.elements[..kept].iter().zip(&self.fields) {
            k |= ((ctx >> e.shift(chain[level])) & ((1 << width) - 1)) << (to - self.drop[level]);
        }
        k
    }

    /// The key as a mixed-radix number (`|X| + 2` codes per perception, `|Y| + 1` per action):
    /// the same order as the key of a valid context, but dense, so its top bits spread rows evenly
    /// over the bucket index.
    #[inline]
    fn rank(&self, key: Key) -> u128 {
        if self.narrow {
            // Each radix is at most its field's `2^width`, so the rank fits 64 bits too.
            let (key, mut r) = (key as u64, 0u64);
            for &(_, to, width, radix) in &self.fields {
                r = r * radix as u64 + ((key >> to) & ((1 << width) - 1));
            }
            return u128::from(r);
        }
        let mut r = 0u128;
        for &(_, to, width, radix) in &self.fields {
            r = r * radix + ((key >> to) & ((1 << width) - 1));
        }
        r
    }

    fn rank_bits(&self) -> u32 {
        // The product of the radices is at most 2^128 (each radix fits its field's width).
        let space = self
            .fields
            .iter()
            .try_fold(1u128, |p, f| p.checked_mul(f.3));
        space.map_or(u128::BITS, |s| u128::BITS - (s - 1).leading_zeros())
    }
}

/// Distributions of the runs of more than [`BIG_RUN`] rows of one chain level, by key prefix.
#[derive(Debug, Clone, Default)]
struct BigRuns {
    prefixes: Vec<Key>,
    /// `|Y|` probabilities per prefix (not [`ActionDist`]'s 16: a rich schema has many runs).
    dists: Vec<f64>,
}

/// A trained transducer.
#[derive(Debug, Clone)]
pub struct Transducer {
    label: String,
    memory: MemoryModel,
    schema: Arc<Schema>,
    /// `|Y|`.
    ny: usize,
    smoothing: Smoothing,
    chain: Vec<MemoryModel>,
    layout: KeyLayout,
    /// Back-off keys of the seen full contexts, ascending; row `r`'s actions and counts are at
    /// `starts[r] .. starts[r + 1]`, and `log_p` holds `log P(y | c)` for each.
    keys: Vec<Key>,
    starts: Vec<u32>,
    labels: Vec<u8>,
    counts: Vec<u32>,
    log_p: Vec<f64>,
    /// `buckets[b]` is the first row whose key's rank has top bits `>= b`.
    buckets: Vec<u32>,
    bucket_shift: u32,
    /// Per chain level.
    big: Vec<BigRuns>,
    unigram: Row,
    /// Kneser-Ney's `[D1, D2, D3+]` per chain level, then the empty context's; empty for
    /// Witten-Bell.
    discounts: Vec<[f64; 3]>,
    /// `P(. | {})`: the empty context's smoothed distribution over the uniform one.
    root: ActionDist,
    /// `log P(y | c)` at `c * |Y| + y` for every packable context `c` of a small memory (NaN for
    /// invalid contexts).
    dense: Option<Vec<f64>>,
}

/// One packed `(key(c_t), y_t)` per observation, to be sorted and counted.
fn events<K: Event>(memory: MemoryModel, layout: &KeyLayout, traces: &[Trace]) -> Vec<K> {
    let label_bits = memory.coding().action_bits();
    let mut keys = Vec::with_capacity(traces.iter().map(Trace::len).sum());
    for trace in traces {
        for_each_context(memory, &trace.observations, |_, c, o| {
            keys.push(K::pack(layout.key(c.0), o.action.code(), label_bits));
        });
    }
    keys
}

/// The rows of the store from packed `(key, y)` in ascending order with counts (equal pairs added).
struct Rows {
    keys: Vec<Key>,
    starts: Vec<u32>,
    labels: Vec<u8>,
    counts: Vec<u32>,
}

fn row_number(i: usize) -> u32 {
    u32::try_from(i).expect("more than 2^32 distinct contexts")
}

fn overflow() -> String {
    "a count exceeds 2^32 - 1 (traces of more than 4 billion observations are not supported)".into()
}

impl Rows {
    /// `runs` gives the same `(packed (key, y), count)` each time it is called: the rows are sized
    /// exactly in a first pass (at 10M rows, growth by doubling would cost a third more memory).
    fn from_sorted_runs<K: Event, I: Iterator<Item = (K, u32)>>(
        label_bits: u32,
        runs: impl Fn() -> I,
    ) -> std::result::Result<Rows, String> {
        let (mut rows, mut entries) = (0usize, 0usize);
        let mut last: Option<K> = None;
        for (k, _) in runs() {
            if last.is_some_and(|l| l > k) {
                return Err("packed counts not in ascending order".into());
            }
            if last != Some(k) {
                entries += 1;
                if last.is_none_or(|l| l.unpack(label_bits).0 != k.unpack(label_bits).0) {
                    rows += 1;
                }
            }
            last = Some(k);
        }
        let mut r = Rows {
            keys: Vec::with_capacity(rows),
            starts: Vec::with_capacity(rows + 1),
            labels: Vec::with_capacity(entries),
            counts: Vec::with_capacity(entries),
        };
        let mut last: Option<K> = None;
        for (k, c) in runs() {
            if last == Some(k) {
                let n = r.counts.last_mut().expect("a previous count");
                *n = n.checked_add(c).ok_or_else(overflow)?;
                continue;
            }
            let (key, y) = k.unpack(label_bits);
            if r.keys.last() != Some(&key) {
                r.starts.push(row_number(r.labels.len()));
                r.keys.push(key);
            }
            r.labels.push(y);
            r.counts.push(c);
            last = Some(k);
        }
        r.starts.push(row_number(r.labels.len()));
        Ok(r)
    }
}

impl Learner for TransducerParams {
    type Model = Transducer;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<Transducer> {
        let (schema, memory) = training_schema(traces, self.memory, "the transducer", 128)?;
        if traces.iter().all(Trace::is_empty) {
            return Err(Error::Invalid(format!(
                "cannot train transducer '{label}' ({memory}): no observations"
            )));
        }
        let n: usize = traces.iter().map(Trace::len).sum();
        if u32::try_from(n).is_err() {
            return Err(Error::Invalid(format!(
                "cannot train transducer '{label}': {n} observations, at most {} supported",
                u32::MAX
            )));
        }
        let internal = |e: String| Error::Invalid(format!("internal count error: {e}"));
        let ny = schema.action_count();
        let full = match dense_bits(memory) {
            Some(bits) => {
                // A context's row is a power of two wide: a shift, not a multiply by `|Y|`, in
                // the one loop over every observation (measured 0.1 ms of 1.9 per 1M).
                let ab = memory.coding().action_bits();
                let mut counts = vec![0u64; 1 << (bits + ab)];
                for trace in traces {
                    for_each_context(memory, &trace.observations, |_, c, o| {
                        counts[(c.0 as usize) << ab | o.action.index()] += 1;
                    });
                }
                counts
                    .chunks_exact(1 << ab)
                    .enumerate()
                    .filter(|(_, r)| r.iter().any(|&n| n > 0))
                    .map(|(c, r)| {
                        let mut row = [0; MAX_ACTIONS];
                        row[..ny].copy_from_slice(&r[..ny]);
                        (c as u128, row)
                    })
                    .collect()
            }
            None => {
                let chain = backoff_chain(memory);
                let layout = KeyLayout::new(&chain);
                let label_bits = memory.coding().action_bits();
                let bits = memory.context_bits() + label_bits;
                let rows = if bits <= 64 {
                    rows_of_events(label_bits, events::<u64>(memory, &layout, traces))
                } else if bits <= 128 {
                    rows_of_events(label_bits, events::<u128>(memory, &layout, traces))
                } else {
                    rows_of_events(label_bits, events::<(u128, u8)>(memory, &layout, traces))
                }
                .map_err(internal)?;
                return Ok(Transducer::from_rows(
                    label,
                    memory,
                    schema,
                    self.smoothing,
                    chain,
                    layout,
                    rows,
                ));
            }
        };
        Transducer::from_sorted(label, memory, schema, self.smoothing, full).map_err(internal)
    }
}

/// Counts the events: sorts them and turns runs of equal `(key, y)` into counts.
fn rows_of_events<K: Event>(
    label_bits: u32,
    mut keys: Vec<K>,
) -> std::result::Result<Rows, String> {
    keys.sort_unstable();
    // At most u32::MAX observations (checked by the caller), so a run length fits.
    Rows::from_sorted_runs(label_bits, || {
        keys.chunk_by(|a, b| a == b).map(|c| (c[0], c.len() as u32))
    })
}

fn dense_bits(memory: MemoryModel) -> Option<u32> {
    let bits = memory.context_bits();
    (bits <= DENSE_MAX_BITS).then_some(bits)
}

/// Kneser-Ney's discounts when a level's count-of-counts cannot give them (KenLM's
/// `--discount_fallback` values).
pub const FALLBACK_DISCOUNTS: [f64; 3] = [0.5, 1.0, 1.5];

/// Modified Kneser-Ney's discounts `[D1, D2, D3+]` from a level's count-of-counts `n[r - 1]`, the
/// number of `(context, action)` pairs of count exactly `r` (Chen and Goodman 1999, eq. 26):
/// `Y = n1 / (n1 + 2 n2)`, `D_r = r - (r + 1) Y n_{r+1} / n_r`. When some `n_r` is zero or a
/// discount falls outside `(0, r]`, the estimate is unusable and [`FALLBACK_DISCOUNTS`] are used:
/// every discount stays positive, so every back-off weight does, and no count goes negative.
pub fn kneser_ney_discounts(n: [u64; 4]) -> [f64; 3] {
    if n.contains(&0) {
        return FALLBACK_DISCOUNTS;
    }
    let n = n.map(|c| c as f64);
    let y = n[0] / (n[0] + 2.0 * n[1]);
    let d = [
        1.0 - 2.0 * y * n[1] / n[0],
        2.0 - 3.0 * y * n[2] / n[1],
        3.0 - 4.0 * y * n[3] / n[2],
    ];
    let in_range = d
        .iter()
        .zip(1..)
        .all(|(&v, r)| v > 0.0 && v <= f64::from(r));
    if in_range { d } else { FALLBACK_DISCOUNTS }
}

/// The discount of a count: `D1`, `D2` or `D3+` (none for 0).
#[inline]
fn discount(d: &[f64; 3], c: u64) -> f64 {
    match c {
        0 => 0.0,
        1 => d[0],
        2 => d[1],
        _ => d[2],
    }
}

/// One interpolated Kneser-Ney step: `(C(c, y) - D(C(c, y))) / C(c) + gamma(c) lower(y)` with
/// `gamma(c) = (D1 N1(c) + D2 N2(c) + D3+ N3+(c)) / C(c)` (`N_r(c)` the number of actions of count
/// `r`), so the mass taken by the discounts is exactly the back-off's; `lower` itself when
/// `C(c) = 0`. `counts` are raw counts for the full memory and continuation counts below it.
/// It turns `p` from `lower` into the smoothed distribution in place, on the first `ny` entries
/// (the others stay zero; in place, a query copies no distribution).
fn kneser_ney(counts: &Row, p: &mut ActionDist, d: &[f64; 3], ny: usize) {
    let counts = &counts[..ny];
    let n: u64 = counts.iter().sum();
    if n == 0 {
        return;
    }
    let n = n as f64;
    let gamma = counts.iter().map(|&c| discount(d, c)).sum::<f64>() / n;
    for (p, &c) in p.iter_mut().zip(counts) {
        *p = (c as f64 - discount(d, c)) / n + gamma * *p;
    }
}

/// Witten-Bell: `(C(c, y) + T(c) lower(y)) / (C(c) + T(c))`, `lower` itself when `C(c) = 0`;
/// in place, from `lower` in `p`, on the first `ny` entries as [`kneser_ney`].
fn witten_bell(counts: &Row, p: &mut ActionDist, ny: usize) {
    // The counts past `ny` are zero: reading only the schema's actions keeps a query short.
    let counts = &counts[..ny];
    let n: u64 = counts.iter().sum();
    if n == 0 {
        return;
    }
    let t = counts.iter().filter(|&&c| c > 0).count() as f64;
    let denom = n as f64 + t;
    for (p, &c) in p.iter_mut().zip(counts) {
        *p = (c as f64 + t * *p) / denom;
    }
}

impl StepFactors for Transducer {
    /// Calls `f(t, log P(y_t | c_t))` for every step of a trace, in order.
    fn for_each_log_prob(&self, trace: &Trace, mut f: impl FnMut(usize, f64)) {
        if let Some(table) = &self.dense {
            let ny = self.ny;
            for_each_context(self.memory, &trace.observations, |t, c, o| {
                f(t, table[c.0 as usize * ny + o.action.index()]);
            });
            return;
        }
        let mut w = self.memory.window();
        // A lookup is a chain of dependent cache misses (bucket, key, row start, labels, log_p) on
        // a large store: a block of steps takes each link in its own pass, so that the misses of
        // different steps overlap instead of queueing.
        const BLOCK: usize = 32;
        let n = self.keys.len();
        let mut keys = [0 as Key; BLOCK];
        let mut ys = [0u8; BLOCK];
        let mut row = [0usize; BLOCK];
        let (mut lo, mut hi) = ([0usize; BLOCK], [0usize; BLOCK]);
        let mut lp = [0f64; BLOCK];
        for (block, chunk) in trace.observations.chunks(BLOCK).enumerate() {
            let m = chunk.len();
            for (s, o) in chunk.iter().enumerate() {
                w.push_perception(o.perception);
                keys[s] = self.layout.key(self.memory.context(&w).0);
                ys[s] = o.action.code();
                w.push_action(o.action);
                row[s] = (self.layout.rank(keys[s]) >> self.bucket_shift) as usize;
                prefetch(&self.buckets, row[s]);
            }
            for s in 0..m {
                let b = row[s];
                (lo[s], hi[s]) = (self.buckets[b] as usize, self.buckets[b + 1] as usize);
                prefetch(&self.keys, lo[s]);
            }
            for s in 0..m {
                row[s] = lo[s] + self.keys[lo[s]..hi[s]].partition_point(|&k| k < keys[s]);
                prefetch(&self.starts, row[s]);
            }
            // `lo .. hi` becomes the labels of the row, empty for an unseen context.
            for s in 0..m {
                let r = row[s];
                (lo[s], hi[s]) = if r < n && self.keys[r] == keys[s] {
                    let start = self.starts[r] as usize;
                    prefetch(&self.labels, start);
                    prefetch(&self.log_p, start);
                    (start, self.starts[r + 1] as usize)
                } else {
                    (0, 0)
                };
            }
            // `lo` becomes the entry of `(c, y)`, `usize::MAX` for an unseen pair.
            for s in 0..m {
                lo[s] = self.labels[lo[s]..hi[s]]
                    .iter()
                    .position(|&l| l == ys[s])
                    .map_or(usize::MAX, |i| lo[s] + i);
            }
            for s in 0..m {
                lp[s] = match lo[s] {
                    usize::MAX => self.dist_of_key(keys[s], row[s])[usize::from(ys[s])].ln(),
                    e => self.log_p[e],
                };
            }
            for (s, &v) in lp[..m].iter().enumerate() {
                f(block * BLOCK + s, v);
            }
        }
    }
}

impl Transducer {
    /// A transducer from the full memory's counts, sorted by context; the error says what is wrong.
    /// `memory` is packed for `schema`, and each row has counts for the schema's actions only.
    pub(crate) fn from_sorted(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        smoothing: Smoothing,
        full: Vec<(u128, Row)>,
    ) -> std::result::Result<Transducer, String> {
        let memory = memory.for_schema(&schema).map_err(|e| e.to_string())?;
        let ny = schema.action_count();
        for (i, (ctx, row)) in full.iter().enumerate() {
            memory
                .check_context(*ctx)
                .map_err(|e| format!("context {i}: {e}"))?;
            if i > 0 && full[i - 1].0 >= *ctx {
                return Err(format!("context {i}: not in strictly ascending order"));
            }
            if row.iter().all(|&c| c == 0) {
                return Err(format!("context {i}: all counts zero"));
            }
            if row[ny..].iter().any(|&c| c > 0) {
                return Err(format!(
                    "context {i}: counts past the schema's {ny} actions"
                ));
            }
        }
        if full
            .iter()
            .any(|(_, r)| r.iter().any(|&c| c > u64::from(u32::MAX)))
        {
            return Err(
                "a count exceeds 2^32 - 1 (traces of more than 4 billion observations \
                        are not supported)"
                    .into(),
            );
        }
        let chain = backoff_chain(memory);
        let layout = KeyLayout::new(&chain);
        let entries = full.iter().flat_map(|&(ctx, row)| {
            let key = layout.key(ctx);
            (0..ny as u8)
                .filter(move |&y| row[usize::from(y)] > 0)
                .map(move |y| (key, y, row[usize::from(y)] as u32))
        });
        let label_bits = memory.coding().action_bits();
        let bits = memory.context_bits() + label_bits;
        let rows = if bits <= 64 {
            sorted_rows::<u64>(label_bits, entries)
        } else if bits <= 128 {
            sorted_rows::<u128>(label_bits, entries)
        } else {
            sorted_rows::<(u128, u8)>(label_bits, entries)
        }?;
        drop(full);
        Ok(Transducer::from_rows(
            label, memory, schema, smoothing, chain, layout, rows,
        ))
    }

    /// A transducer over its rows: the trie walk, the bucket index and the tables.
    fn from_rows(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        smoothing: Smoothing,
        chain: Vec<MemoryModel>,
        layout: KeyLayout,
        rows: Rows,
    ) -> Transducer {
        let ny = schema.action_count();
        let uniform = uniform_dist(ny);
        let mut unigram = [0u64; MAX_ACTIONS];
        for (&y, &c) in rows.labels.iter().zip(&rows.counts) {
            unigram[usize::from(y)] += u64::from(c);
        }
        let levels = chain.len();
        let mut t = Transducer {
            label: label.to_owned(),
            memory,
            schema,
            ny,
            smoothing,
            chain,
            layout,
            log_p: vec![0.0; rows.labels.len()],
            keys: rows.keys,
            starts: rows.starts,
            labels: rows.labels,
            counts: rows.counts,
            buckets: Vec::new(),
            bucket_shift: 0,
            big: vec![BigRuns::default(); levels],
            unigram,
            discounts: Vec::new(),
            root: uniform,
            dense: None,
        };
        match smoothing {
            Smoothing::WittenBell => witten_bell(&unigram, &mut t.root, ny),
            Smoothing::KneserNey => {
                t.discounts = t.kneser_ney_levels();
                let top = levels - 1;
                let counts = t.continuation_counts(0, t.keys.len(), top);
                kneser_ney(&counts, &mut t.root, &t.discounts[levels], ny);
            }
        }
        t.walk_trie();
        t.build_index();
        t.dense = dense_bits(memory).map(|bits| {
            let mut table = Vec::with_capacity(ny << bits);
            for c in 0..1u128 << bits {
                if memory.is_valid_context(c) {
                    let d = t.distribution(Context(c));
                    table.extend(d[..ny].iter().map(|p| p.ln()));
                } else {
                    table.extend(std::iter::repeat_n(f64::NAN, ny));
                }
            }
            table
        });
        t
    }

    /// Fills `log_p` and `big` by one ordered walk over the runs of every level.
    fn walk_trie(&mut self) {
        let mut log_p = std::mem::take(&mut self.log_p);
        let mut big = std::mem::take(&mut self.big);
        let top = self.chain.len() - 1;
        let root = self.root;
        self.for_each_run(0, self.keys.len(), top, |t, lo, hi| {
            t.visit(lo, hi, top, &root, &mut log_p, &mut big);
        });
        self.log_p = log_p;
        self.big = big;
    }

    /// Calls `f` on each run of rows `lo .. hi` sharing a prefix of level `level`.
    #[inline]
    fn for_each_run(
        &self,
        lo: usize,
        hi: usize,
        level: usize,
        mut f: impl FnMut(&Self, usize, usize),
    ) {
        let shift = self.layout.drop[level];
        let mut s = lo;
        while s < hi {
            let prefix = self.keys[s] >> shift;
            let mut e = s + 1;
            while e < hi && self.keys[e] >> shift == prefix {
                e += 1;
            }
            f(self, s, e);
            s = e;
        }
    }

    /// The run `lo .. hi` of level `level`, whose back-off distribution is `lower`.
    fn visit(
        &self,
        lo: usize,
        hi: usize,
        level: usize,
        lower: &ActionDist,
        log_p: &mut [f64],
        big: &mut [BigRuns],
    ) {
        if hi - lo == 1 && self.smoothing == Smoothing::KneserNey {
            // One full context: its continuation count is 1 for each action it was seen with at
            // every level above the full memory, and its raw counts at the full memory.
            let (s, e) = (self.starts[lo] as usize, self.starts[lo + 1] as usize);
            let raw = self.sum_rows(lo, hi);
            let seen = raw.map(|c| u64::from(c > 0));
            let mut p = *lower;
            for l in (1..=level).rev() {
                kneser_ney(&seen, &mut p, &self.discounts[l], self.ny);
            }
            kneser_ney(&raw, &mut p, &self.discounts[0], self.ny);
            for i in s..e {
                log_p[i] = p[usize::from(self.labels[i])].ln();
            }
            return;
        }
        if hi - lo == 1 {
            // One full context: its counts are those of this level and of every longer one, so
            // the same Witten-Bell step applies `level + 1` times (component by component, as
            // [`witten_bell`] computes them).
            let (s, e) = (self.starts[lo] as usize, self.starts[lo + 1] as usize);
            let total: u64 = self.counts[s..e].iter().map(|&c| u64::from(c)).sum();
            let t = (e - s) as f64;
            let denom = total as f64 + t;
            for i in s..e {
                let c = f64::from(self.counts[i]);
                let mut p = lower[usize::from(self.labels[i])];
                for _ in 0..=level {
                    p = (c + t * p) / denom;
                }
                log_p[i] = p.ln();
            }
            return;
        }
        let mut d = *lower;
        self.smooth(lo, hi, level, &mut d);
        if hi - lo > BIG_RUN {
            big[level]
                .prefixes
                .push(self.keys[lo] >> self.layout.drop[level]);
            big[level].dists.extend_from_slice(&d[..self.ny]);
        }
        // Full contexts are distinct, so a run of two or more rows is never of level 0.
        self.for_each_run(lo, hi, level - 1, |t, s, e| {
            t.visit(s, e, level - 1, &d, log_p, big);
        });
    }

    fn build_index(&mut self) {
        let n = self.keys.len();
        let bits = self.layout.rank_bits();
        let ib = (usize::BITS - (n / 2).leading_zeros()).min(bits).min(30);
        self.bucket_shift = bits - ib;
        let mut buckets = Vec::with_capacity((1usize << ib) + 1);
        let mut r = 0usize;
        for b in 0..=(1u64 << ib) {
            while r < n && (self.layout.rank(self.keys[r]) >> self.bucket_shift) < u128::from(b) {
                r += 1;
            }
            buckets.push(row_number(r));
        }
        self.buckets = buckets;
    }

    /// The first row whose key is not below `key`, the key of a valid context.
    #[inline]
    fn lower_bound<W: Word>(&self, key: W) -> usize {
        let b = (self.layout.rank(key.widen()) >> self.bucket_shift) as usize;
        let (lo, hi) = (self.buckets[b] as usize, self.buckets[b + 1] as usize);
        lo + self.keys[lo..hi].partition_point(|&k| W::of(k) < key)
    }

    /// Smooths the run `lo .. hi` of level `level` over its back-off, in `p`, in place.
    fn smooth(&self, lo: usize, hi: usize, level: usize, p: &mut ActionDist) {
        match self.smoothing {
            Smoothing::WittenBell => witten_bell(&self.sum_rows(lo, hi), p, self.ny),
            Smoothing::KneserNey => kneser_ney(
                &self.kn_counts(lo, hi, level),
                p,
                &self.discounts[level],
                self.ny,
            ),
        }
    }

    /// The counts Kneser-Ney smooths the run `lo .. hi` of level `level` with: raw counts at the
    /// full memory, continuation counts above it.
    fn kn_counts(&self, lo: usize, hi: usize, level: usize) -> Row {
        if level == 0 {
            self.sum_rows(lo, hi)
        } else {
            self.continuation_counts(lo, hi, level - 1)
        }
    }

    /// Per action, the number of runs of level `child` among rows `lo .. hi` in which it was seen:
    /// `N1+(. c, y)`, the distinct longer contexts `c` was the back-off of that saw `y`.
    fn continuation_counts(&self, lo: usize, hi: usize, child: usize) -> Row {
        let mut row = [0u64; MAX_ACTIONS];
        self.for_each_run(lo, hi, child, |t, s, e| {
            let (s, e) = (t.starts[s] as usize, t.starts[e] as usize);
            let seen = t.labels[s..e].iter().fold(0u32, |m, &y| m | 1 << y);
            for (y, n) in row.iter_mut().enumerate() {
                *n += u64::from(seen >> y & 1);
            }
        });
        row
    }

    /// Kneser-Ney's discounts of every chain level and of the empty context, from the
    /// count-of-counts of the counts each smooths with ([`Self::kn_counts`]).
    fn kneser_ney_levels(&self) -> Vec<[f64; 3]> {
        let levels = self.chain.len();
        let n = self.keys.len();
        let tally = |hist: &mut [u64; 4], row: &Row| {
            for &c in row {
                if (1..=4).contains(&c) {
                    hist[c as usize - 1] += 1;
                }
            }
        };
        let mut out = Vec::with_capacity(levels + 1);
        for level in 0..levels {
            let mut hist = [0u64; 4];
            if level == 0 {
                for &c in &self.counts {
                    if (1..=4).contains(&c) {
                        hist[c as usize - 1] += 1;
                    }
                }
            } else {
                self.for_each_run(0, n, level, |t, lo, hi| {
                    tally(&mut hist, &t.kn_counts(lo, hi, level));
                });
            }
            out.push(kneser_ney_discounts(hist));
        }
        let mut hist = [0u64; 4];
        tally(&mut hist, &self.continuation_counts(0, n, levels - 1));
        out.push(kneser_ney_discounts(hist));
        out
    }

    /// The summed counts of rows `lo .. hi`.
    fn sum_rows(&self, lo: usize, hi: usize) -> Row {
        let mut row = [0u64; MAX_ACTIONS];
        let (s, e) = (self.starts[lo] as usize, self.starts[hi] as usize);
        for (&y, &c) in self.labels[s..e].iter().zip(&self.counts[s..e]) {
            row[usize::from(y)] += u64::from(c);
        }
        row
    }

    /// `P(. | c)` for the full context of back-off key `key`, whose lower bound row is `at`: from
    /// the longest level whose run is stored (or the empty context), up through the shorter runs
    /// around `at`, stopping below the first unseen level.
    fn dist_of_key(&self, key: Key, at: usize) -> ActionDist {
        if self.layout.narrow {
            self.dist_of_word(key as u64, at)
        } else {
            self.dist_of_word(key, at)
        }
    }

    /// `P(. | c)` for the full context of back-off key `key`, computing on keys as `W`.
    #[inline]
    fn query<W: Word>(&self, key: W, valid: bool) -> ActionDist {
        // A field code out of range breaks the rank's order (not the key's): search all keys.
        let at = if valid {
            self.lower_bound(key)
        } else {
            self.keys.partition_point(|&k| W::of(k) < key)
        };
        self.dist_of_word(key, at)
    }

    /// [`Self::dist_of_key`] computing on keys as `W` (`u64` when every key fits).
    #[inline]
    fn dist_of_word<W: Word>(&self, key: W, at: usize) -> ActionDist {
        // The runs of the levels are nested around `at`: grow outwards to the first level whose
        // run is stored, then shrink back inwards, level by level, smoothing as it goes (no array
        // of runs: zeroing one per query cost more than the walk).
        let levels = self.chain.len();
        let row = |i: usize| W::of(self.keys[i]);
        let (mut lo, mut hi) = (at, at);
        let mut stored = levels;
        for l in 0..levels {
            let shift = self.layout.drop[l];
            let prefix = key >> shift;
            while lo > 0 && row(lo - 1) >> shift == prefix && hi - lo <= BIG_RUN {
                lo -= 1;
            }
            while hi < self.keys.len() && row(hi) >> shift == prefix && hi - lo <= BIG_RUN {
                hi += 1;
            }
            if hi - lo > BIG_RUN {
                stored = l;
                break;
            }
        }
        let mut p = match self.big.get(stored) {
            Some(big) => {
                let i = big
                    .prefixes
                    .binary_search(&(key.widen() >> self.layout.drop[stored]))
                    .expect("every run of more than BIG_RUN rows has a stored distribution");
                let mut d = [0.0; MAX_ACTIONS];
                d[..self.ny].copy_from_slice(&big.dists[i * self.ny..(i + 1) * self.ny]);
                d
            }
            None => self.root,
        };
        for level in (0..stored).rev() {
            // `lo .. hi` holds this level's run, which is contiguous: trim what lies outside it.
            let shift = self.layout.drop[level];
            let prefix = key >> shift;
            while lo < hi && row(lo) >> shift != prefix {
                lo += 1;
            }
            while hi > lo && row(hi - 1) >> shift != prefix {
                hi -= 1;
            }
            if lo == hi {
                break;
            }
            self.smooth(lo, hi, level, &mut p);
        }
        p
    }

    /// The full memory's counts in ascending context order.
    pub(crate) fn sorted_counts(&self) -> Vec<(u128, Row)> {
        let mut v: Vec<(u128, Row)> = self
            .keys
            .iter()
            .enumerate()
            .map(|(r, &k)| (self.layout.context(k), self.sum_rows(r, r + 1)))
            .collect();
        v.sort_unstable_by_key(|p| p.0);
        v
    }

    pub fn params(&self) -> TransducerParams {
        TransducerParams::new(self.memory).with_smoothing(self.smoothing)
    }

    pub fn smoothing(&self) -> Smoothing {
        self.smoothing
    }

    /// The back-off memories, longest first.
    pub fn chain(&self) -> &[MemoryModel] {
        &self.chain
    }

    /// `C(c, y)` per action for a context of chain level `level` (0 = the full memory): the sum of
    /// the run of full contexts it covers.
    pub fn counts_at(&self, level: usize, ctx: Context) -> Row {
        let prefix = self.layout.level_key(&self.chain, level, ctx.0);
        let shift = self.layout.drop[level];
        let lo = self.keys.partition_point(|&k| k >> shift < prefix);
        let hi = lo + self.keys[lo..].partition_point(|&k| k >> shift == prefix);
        self.sum_rows(lo, hi)
    }

    /// The action unigram counts (the empty context).
    pub fn unigram(&self) -> Row {
        self.unigram
    }

    /// An estimate of the heap memory the model holds.
    pub fn heap_bytes(&self) -> usize {
        self.label.capacity()
            + self.keys.capacity() * 16
            + self.starts.capacity() * 4
            + self.labels.capacity()
            + self.counts.capacity() * 4
            + self.log_p.capacity() * 8
            + self.buckets.capacity() * 4
            + self
                .big
                .iter()
                .map(|b| b.prefixes.capacity() * 16 + b.dists.capacity() * 8)
                .sum::<usize>()
            + self.dense.as_ref().map_or(0, |d| d.capacity() * 8)
    }
}

/// Rows from `(key, y, count)` in any order.
fn sorted_rows<K: Event>(
    label_bits: u32,
    entries: impl Iterator<Item = (Key, u8, u32)>,
) -> std::result::Result<Rows, String> {
    let mut runs: Vec<(K, u32)> = entries
        .map(|(key, y, c)| (K::pack(key, y, label_bits), c))
        .collect();
    runs.sort_unstable_by_key(|p| p.0);
    Rows::from_sorted_runs(label_bits, || runs.iter().copied())
}

impl Policy for Transducer {
    fn label(&self) -> &str {
        &self.label
    }

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    fn distribution(&self, ctx: Context) -> ActionDist {
        let key = self.layout.key(ctx.0);
        let valid = self.memory.is_valid_context(ctx.0);
        if self.layout.narrow {
            self.query(key as u64, valid)
        } else {
            self.query(key, valid)
        }
    }

    fn is_stochastic(&self) -> bool {
        true
    }

    fn schema(&self) -> Arc<Schema> {
        Arc::clone(&self.schema)
    }
}

impl SequenceModel for Transducer {
    fn score(&self, trace: &Trace) -> Score {
        score_of_steps(self, trace)
    }

    fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
        log_probs_of_steps(self, trace)
    }

    fn score_and_steps(&self, trace: &Trace) -> (Score, Vec<f64>) {
        score_and_log_probs_of_steps(self, trace)
    }

    fn structure(&self) -> Structure {
        Structure {
            states: None,
            shape: self.memory.shape(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::ContextWindow;
    use crate::trace::Observation;
    use crate::world::{Action, Perception};
    const D: Action = Action::DOWN;
    const L: Action = Action::LEFT;
    const R: Action = Action::RIGHT;
    const U: Action = Action::UP;

    fn trace(obs: &[(u8, Action)]) -> Trace {
        Trace {
            observations: obs
                .iter()
                .map(|&(x, y)| Observation::new(Perception::from_code(x).unwrap(), y))
                .collect(),
            ..Trace::default()
        }
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn chains() {
        let m = |k, j| MemoryModel::new(k, j).unwrap();
        assert_eq!(backoff_chain(MemoryModel::MODEL1), vec![m(1, 0)]);
        assert_eq!(backoff_chain(MemoryModel::MODEL2), vec![m(2, 0), m(1, 0)]);
        assert_eq!(
            backoff_chain(MemoryModel::MODEL3),
            vec![m(2, 1), m(1, 1), m(1, 0)]
        );
        assert_eq!(
            backoff_chain(m(3, 2)),
            vec![m(3, 2), m(2, 2), m(2, 1), m(1, 1), m(1, 0)]
        );
        assert_eq!(backoff_chain(m(1, 2)), vec![m(1, 2), m(1, 1), m(1, 0)]);
    }

    #[test]
    fn model1_witten_bell_by_hand() {
        // Training (x, y): (1,U) (1,U) (1,D) (2,L).
        let t = TransducerParams::new(MemoryModel::MODEL1)
            .fit(&[trace(&[(1, U), (1, U), (1, D), (2, L)])], "t")
            .unwrap();
        // Unigram: U 2, D 1, L 1; N = 4, T = 3; base 1/5:
        //   P(U|{}) = (2 + 3/5)/7 = 2.6/7, P(D|{}) = P(L|{}) = 1.6/7, P(R|{}) = P(S|{}) = 0.6/7.
        // Context 1: U 2, D 1 -> C = 3, T = 2. Context 2: L 1 -> C = 1, T = 1.
        // Test (1,U) (2,D) (3,R):
        //   P(U|1) = (2 + 2 * 2.6/7)/(3 + 2)
        //   P(D|2) = (0 + 1 * 1.6/7)/(1 + 1)
        //   P(R|3) = P(R|{}) = 0.6/7 (context 3 never seen)
        let expected = ((2.0 + 2.0 * 2.6 / 7.0) / 5.0f64).ln()
            + (1.6f64 / 7.0 / 2.0).ln()
            + (0.6f64 / 7.0).ln();
        let s = t.score(&trace(&[(1, U), (2, D), (3, R)]));
        assert_eq!(s.observations, 3);
        close(s.log_prob, expected);
        let unseen = t.distribution(MemoryModel::MODEL1.context(&{
            let mut w = ContextWindow::new();
            w.push_perception(Perception::from_code(3).unwrap());
            w
        }));
        close(unseen[0], 2.6 / 7.0);
        close(unseen[4], 0.6 / 7.0);
    }

    #[test]
    fn model3_witten_bell_by_hand() {
        // Training (1,U) (2,D) (1,U). Model 3 contexts (x_{t-1}, y_{t-1}, x_t), '-' padding:
        //   t0 (-,-,1) U; t1 (1,U,2) D; t2 (2,D,1) U.
        // (1,1) contexts (y_{t-1}, x_t): (-,1) U; (U,2) D; (D,1) U.   (1,0): 1: U 2; 2: D 1.
        // Unigram U 2, D 1: N = 3, T = 2: P(U|{}) = (2 + 2/5)/5 = 0.48.
        let t = TransducerParams::new(MemoryModel::MODEL3)
            .fit(&[trace(&[(1, U), (2, D), (1, U)])], "t")
            .unwrap();
        // Test (1,U) (2,U):
        // t0 (-,-,1), U: P(U|1) = (2 + 1 * 0.48)/3; P(U|(-,1)) = (1 + P(U|1))/2;
        //   P(U|(-,-,1)) = (1 + P(U|(-,1)))/2.
        let p_u_1 = 2.48f64 / 3.0;
        let p0 = (1.0 + (1.0 + p_u_1) / 2.0) / 2.0;
        // t1 (1,U,2), U: P(U|2) = (0 + 1 * 0.48)/2 = 0.24; P(U|(U,2)) = (0 + 0.24)/2 = 0.12;
        //   P(U|(1,U,2)) = (0 + 0.12)/2 = 0.06.
        let p1 = 0.06f64;
        let s = t.score(&trace(&[(1, U), (2, U)]));
        close(s.log_prob, p0.ln() + p1.ln());
    }

    #[test]
    fn sparse_memory_agrees_with_the_chain() {
        // (3,1) is 18 bits: no dense table; its precomputed rows must match the recursion.
        let m = MemoryModel::new(3, 1).unwrap();
        let tr = trace(&[(1, U), (1, U), (2, D), (1, U), (2, D), (1, L), (1, U)]);
        let t = TransducerParams::new(m)
            .fit(std::slice::from_ref(&tr), "t")
            .unwrap();
        assert!(t.dense.is_none());
        let test = trace(&[(1, U), (2, D), (1, L), (3, R)]);
        let mut w = ContextWindow::new();
        let mut expected = 0.0;
        for o in &test.observations {
            w.push_perception(o.perception);
            expected += t.distribution(m.context(&w))[o.action.index()].ln();
            w.push_action(o.action);
        }
        close(t.score(&test).log_prob, expected);
        assert!(
            TransducerParams::new(m)
                .fit(&[Trace::default()], "t")
                .is_err()
        );
    }

    fn kn(memory: MemoryModel) -> TransducerParams {
        TransducerParams::new(memory).with_smoothing(Smoothing::KneserNey)
    }

    #[test]
    fn kneser_ney_discounts_by_hand() {
        // n = [4, 2, 1, 1]: Y = 4 / (4 + 4) = 0.5; D1 = 1 - 2 * 0.5 * 2/4 = 0.5,
        // D2 = 2 - 3 * 0.5 * 1/2 = 1.25, D3+ = 3 - 4 * 0.5 * 1/1 = 1.
        assert_eq!(kneser_ney_discounts([4, 2, 1, 1]), [0.5, 1.25, 1.0]);
        // n = [1, 1, 1, 1]: Y = 1/3; D1 = 1/3, D2 = 2 - 1 = 1, D3+ = 3 - 4/3 = 5/3.
        let d = kneser_ney_discounts([1, 1, 1, 1]);
        close(d[0], 1.0 / 3.0);
        close(d[1], 1.0);
        close(d[2], 5.0 / 3.0);
        // D2 = 2 - 3 (1/3) 5 = -3 is out of range; a zero count-of-count gives no estimate.
        assert_eq!(kneser_ney_discounts([1, 1, 5, 1]), FALLBACK_DISCOUNTS);
        assert_eq!(kneser_ney_discounts([3, 0, 1, 1]), FALLBACK_DISCOUNTS);
        assert_eq!(kneser_ney_discounts([0, 0, 0, 0]), FALLBACK_DISCOUNTS);
    }

    #[test]
    fn model1_kneser_ney_by_hand() {
        // Training (1,U) (1,U) (1,D) (2,L). Full memory (1,0): 1: U 2, D 1; 2: L 1. Its
        // count-of-counts n1 = 2, n2 = 1, n3 = 0: fallback discounts 0.5, 1, 1.5.
        let t = kn(MemoryModel::MODEL1)
            .fit(&[trace(&[(1, U), (1, U), (1, D), (2, L)])], "t")
            .unwrap();
        // Empty context, continuation counts: U 1 (context 1), D 1 (1), L 1 (2); n1 = 3: fallback.
        //   N = 3, gamma = 3 * 0.5 / 3 = 0.5: P(U|{}) = P(D|{}) = P(L|{}) = 0.5/3 + 0.5/5 = 4/15,
        //   P(R|{}) = P(S|{}) = 0.1.
        // Context 1: N = 3, gamma = (1 + 0.5)/3 = 0.5: P(U|1) = (2 - 1)/3 + 0.5 * 4/15 = 7/15,
        //   P(D|1) = 0.5/3 + 2/15 = 0.3, P(L|1) = 2/15, P(R|1) = 0.05.
        // Context 2: N = 1, gamma = 0.5: P(L|2) = 0.5 + 2/15, P(D|2) = 2/15.
        let d1 = t.distribution(MemoryModel::MODEL1.context(&{
            let mut w = ContextWindow::new();
            w.push_perception(Perception::from_code(1).unwrap());
            w
        }));
        for (got, want) in d1.iter().zip([7.0 / 15.0, 0.3, 2.0 / 15.0, 0.05, 0.05]) {
            close(*got, want);
        }
        let expected = (7.0f64 / 15.0).ln() + (2.0f64 / 15.0).ln() + 0.1f64.ln();
        let s = t.score(&trace(&[(1, U), (2, D), (3, R)]));
        close(s.log_prob, expected);
        let s = t.score(&trace(&[(2, L)]));
        close(s.log_prob, (0.5f64 + 2.0 / 15.0).ln());
    }

    #[test]
    fn model2_kneser_ney_uses_continuation_counts_by_hand() {
        // Training (1,U) (1,U) (1,U) (2,U) (1,D). Model 2 contexts (x_{t-1}, x_t), '-' padding:
        //   (-,1) U; (1,1) U; (1,1) U; (1,2) U; (2,1) D.
        // Level (1,0): raw x=1: U 3, D 1, but continuation x=1: U 2 ((-,1), (1,1)), D 1 ((2,1));
        //   x=2: U 1. Every level's count-of-counts lacks n3: fallback discounts 0.5, 1, 1.5.
        // Empty context, continuation: U 2 (x=1, x=2), D 1 (x=1): gamma = (1 + 0.5)/3 = 0.5,
        //   P(U|{}) = 1/3 + 0.1 = 13/30, P(D|{}) = 0.5/3 + 0.1 = 8/30, others 0.1.
        // x=1: the same counts: P(U|1) = 1/3 + 0.5 * 13/30 = 0.55, P(D|1) = 1/6 + 4/30 = 0.3.
        // x=2: U 1: P(D|2) = 0.5 * 8/30 = 4/30.
        // (-,1): U 1: P(U) = 0.5 + 0.5 * 0.55 = 0.775. (1,1): U 2: P(U) = 1/2 + 0.5 * 0.55 = 0.775.
        // (1,2): U 1: P(D) = 0.5 * 4/30 = 1/15. (2,3): unseen at both levels: P(R|{}) = 0.1.
        let t = kn(MemoryModel::MODEL2)
            .fit(&[trace(&[(1, U), (1, U), (1, U), (2, U), (1, D)])], "t")
            .unwrap();
        assert_eq!(
            t.counts_at(
                1,
                MemoryModel::MODEL1.context(&{
                    let mut w = ContextWindow::new();
                    w.push_perception(Perception::from_code(1).unwrap());
                    w
                })
            )[..5],
            [3, 1, 0, 0, 0]
        );
        let s = t.score(&trace(&[(1, U), (1, U), (2, D), (3, R)]));
        let expected = 2.0 * 0.775f64.ln() + (1.0f64 / 15.0).ln() + 0.1f64.ln();
        close(s.log_prob, expected);
        // Witten-Bell on the same data gives another number.
        let wb = TransducerParams::new(MemoryModel::MODEL2)
            .fit(&[trace(&[(1, U), (1, U), (1, U), (2, U), (1, D)])], "t")
            .unwrap();
        assert!(
            (wb.score(&trace(&[(1, U), (1, U), (2, D), (3, R)])).log_prob - expected).abs() > 1e-3
        );
    }

    /// Random traces over the first `perceptions` perception codes.
    fn random_traces(seed: u64, lengths: &[usize], perceptions: u32) -> Vec<Trace> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        lengths
            .iter()
            .map(|&n| {
                let obs: Vec<(u8, Action)> = (0..n)
                    .map(|_| {
                        let r = rng.next_u32();
                        // Skewed actions, so that counts of 1 to 4 all occur.
                        let y = [U, U, U, D, L, R, Action::STAND][((r >> 8) % 7) as usize];
                        ((r % perceptions) as u8, y)
                    })
                    .collect();
                trace(&obs)
            })
            .collect()
    }

    /// Kneser-Ney straight from the module notes, one hash map per level, for the store to match.
    /// `memory` is packed for the traces' schema.
    pub(super) fn reference_kneser_ney(
        memory: MemoryModel,
        train: &[Trace],
    ) -> impl Fn(Context) -> ActionDist {
        use std::collections::HashMap;
        let ny = memory.coding().action_count();
        let chain = backoff_chain(memory);
        // Raw counts per level.
        let mut raw: Vec<HashMap<u128, Row>> = vec![HashMap::new(); chain.len()];
        for tr in train {
            let mut w = memory.window();
            for o in &tr.observations {
                w.push_perception(o.perception);
                let ctx = memory.context(&w);
                for (l, &short) in chain.iter().enumerate() {
                    raw[l].entry(memory.shorten(ctx, short).0).or_default()[o.action.index()] += 1;
                }
                w.push_action(o.action);
            }
        }
        // The counts each level smooths with: raw at level 0, continuation above.
        let mut used: Vec<HashMap<u128, Row>> = vec![raw[0].clone()];
        for l in 1..chain.len() {
            let mut m: HashMap<u128, Row> = HashMap::new();
            for (&c, row) in &raw[l - 1] {
                let short = chain[l - 1].shorten(Context(c), chain[l]).0;
                let e = m.entry(short).or_default();
                for y in 0..ny {
                    e[y] += u64::from(row[y] > 0);
                }
            }
            used.push(m);
        }
        let mut empty = [0u64; MAX_ACTIONS];
        for row in raw.last().unwrap().values() {
            for y in 0..ny {
                empty[y] += u64::from(row[y] > 0);
            }
        }
        let hist = |rows: &mut dyn Iterator<Item = Row>| {
            let mut n = [0u64; 4];
            for row in rows {
                for c in row {
                    if (1..=4).contains(&c) {
                        n[c as usize - 1] += 1;
                    }
                }
            }
            kneser_ney_discounts(n)
        };
        let discounts: Vec<[f64; 3]> = used
            .iter()
            .map(|m| hist(&mut m.values().copied()))
            .collect();
        let mut root = uniform_dist(ny);
        kneser_ney(&empty, &mut root, &hist(&mut std::iter::once(empty)), ny);
        move |ctx: Context| {
            let mut p = root;
            for l in (0..chain.len()).rev() {
                let Some(row) = used[l].get(&memory.shorten(ctx, chain[l]).0) else {
                    break;
                };
                kneser_ney(row, &mut p, &discounts[l], ny);
            }
            p
        }
    }

    #[test]
    fn kneser_ney_store_matches_the_per_level_reference() {
        // Dense (Model 3), sparse with long runs (BIG_RUN distributions) and wide memories.
        let (mut estimated, mut fallback, mut long_runs) = (false, false, false);
        for (memory, perceptions) in [
            (MemoryModel::MODEL3, 16),
            (MemoryModel::MODEL1, 16),
            (MemoryModel::new(3, 1).unwrap(), 4),
            (MemoryModel::new(3, 2).unwrap(), 4),
            (MemoryModel::new(6, 5).unwrap(), 3),
        ] {
            let train = random_traces(u64::from(perceptions), &[3000, 17, 1], perceptions);
            let test = random_traces(99, &[400, 33], (perceptions + 1).min(16));
            let t = kn(memory).fit(&train, "t").unwrap();
            assert_eq!(t.smoothing(), Smoothing::KneserNey);
            estimated |= t.discounts.iter().any(|d| *d != FALLBACK_DISCOUNTS);
            fallback |= t.discounts.contains(&FALLBACK_DISCOUNTS);
            long_runs |= t.big.iter().any(|b| !b.dists.is_empty());
            let reference = reference_kneser_ney(memory, &train);
            for tr in train.iter().chain(&test) {
                let mut w = ContextWindow::new();
                let mut expected = 0.0;
                for o in &tr.observations {
                    w.push_perception(o.perception);
                    let ctx = memory.context(&w);
                    let (got, want) = (t.distribution(ctx), reference(ctx));
                    for y in 0..5 {
                        assert!(
                            (got[y] - want[y]).abs() < 1e-12,
                            "{memory}: {got:?} != {want:?}"
                        );
                    }
                    expected += want[o.action.index()].ln();
                    w.push_action(o.action);
                }
                let s = t.score(tr).log_prob;
                assert!(
                    (s - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                    "{memory}"
                );
            }
        }
        assert!(
            estimated && fallback && long_runs,
            "the cases should cover both discounts and long runs"
        );
    }

    #[test]
    fn witten_bell_is_the_default_and_settings_parse() {
        assert_eq!(TransducerParams::default().smoothing, Smoothing::WittenBell);
        let p: TransducerParams = toml::from_str("smoothing = \"kneser_ney\"").unwrap();
        assert_eq!(p.smoothing, Smoothing::KneserNey);
        let e = toml::from_str::<TransducerParams>("smoothing = \"good_turing\"")
            .unwrap_err()
            .to_string();
        assert!(e.contains("kneser_ney"), "{e}");
        for s in Smoothing::ALL {
            let text = toml::to_string(&TransducerParams::default().with_smoothing(s)).unwrap();
            assert!(text.contains(s.name()), "{text}");
        }
    }

    #[test]
    fn model_files_keep_the_smoothing() {
        use crate::learn::AnyModel;
        let train = random_traces(5, &[500], 6);
        let test = random_traces(6, &[200], 8);
        for memory in [MemoryModel::MODEL3, MemoryModel::new(3, 2).unwrap()] {
            let wb = TransducerParams::new(memory).fit(&train, "t").unwrap();
            let kn = kn(memory).fit(&train, "t").unwrap();
            let wb_text = String::from_utf8(AnyModel::from(wb.clone()).to_json().unwrap()).unwrap();
            let kn_text = String::from_utf8(AnyModel::from(kn.clone()).to_json().unwrap()).unwrap();
            // Witten-Bell files are as before the setting existed; Kneser-Ney files name it.
            assert!(wb_text.contains("\"params\": {}"), "{wb_text}");
            assert!(kn_text.contains("\"smoothing\": \"kneser_ney\""));
            assert_eq!(
                wb_text,
                kn_text.replacen("{\n    \"smoothing\": \"kneser_ney\"\n  }", "{}", 1)
            );
            for (text, model) in [(&wb_text, &wb), (&kn_text, &kn)] {
                let back = AnyModel::from_json(text, "m.json").unwrap();
                let AnyModel::Transducer(back) = back else {
                    panic!("not a transducer")
                };
                assert_eq!(back.smoothing(), model.smoothing());
                for tr in &test {
                    assert_eq!(
                        back.score(tr).log_prob.to_bits(),
                        model.score(tr).log_prob.to_bits()
                    );
                }
            }
            let bad = kn_text.replacen("kneser_ney", "good_turing", 1);
            let e = AnyModel::from_json(&bad, "bad.json")
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("bad.json") && e.contains("good_turing"),
                "{e}"
            );
            assert_ne!(
                wb.score(&test[0]).log_prob.to_bits(),
                kn.score(&test[0]).log_prob.to_bits()
            );
        }
    }

    use proptest::prelude::*;

    fn memories() -> impl Strategy<Value = MemoryModel> {
        prop::sample::select(vec![
            MemoryModel::MODEL1,
            MemoryModel::MODEL2,
            MemoryModel::MODEL3,
            MemoryModel::new(1, 2).unwrap(),
            MemoryModel::new(3, 1).unwrap(),
            MemoryModel::new(3, 2).unwrap(),
        ])
    }

    fn traces() -> impl Strategy<Value = Vec<Trace>> {
        let step = (0u8..4, prop::sample::select(Action::GRID.to_vec()));
        prop::collection::vec(
            prop::collection::vec(step, 0..60).prop_map(|v| trace(&v)),
            1..4,
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Every Kneser-Ney distribution, seen or unseen context, sums to 1 and gives every action
        /// a positive probability; scoring adds the same logs.
        #[test]
        fn kneser_ney_distributions(memory in memories(), ts in traces(), test in traces()) {
            let Ok(t) = kn(memory).fit(&ts, "t") else {
                prop_assert!(ts.iter().all(Trace::is_empty));
                return Ok(());
            };
            for tr in ts.iter().chain(&test) {
                let mut w = ContextWindow::new();
                let mut sum = 0.0;
                for o in &tr.observations {
                    w.push_perception(o.perception);
                    let d = t.distribution(memory.context(&w));
                    let total: f64 = d.iter().sum();
                    prop_assert!((total - 1.0).abs() < 1e-9, "sums to {}: {:?}", total, d);
                    prop_assert!(d[..5].iter().all(|&p| p > 0.0), "{:?}", d);
                    sum += d[o.action.index()].ln();
                    w.push_action(o.action);
                }
                let s = t.score(tr).log_prob;
                prop_assert!((s - sum).abs() < 1e-9 * (1.0 + sum.abs()));
            }
        }
    }
}
