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
//! Witten-Bell smoothed too), and below that the uniform `1/5`, so every probability is positive.
//! The shorter context is always the most recent part of the longer one
//! ([`MemoryModel::shorten`]).
//!
//! Only the counts of the full memory are kept as data; the shorter levels are their sums, derived
//! after training and after loading. For memories of at most 13 bits (Models 1-3) the whole table
//! of `log P(y | c)` over every packable context is precomputed; for longer memories each level is
//! a [`SparseCounts`] and `P(y | c)` is computed for the one action scored, walking up the chain.

use super::counts::{PackedKey, SparseCounts, mix};
use super::{Learner, Score, SequenceModel, check_context};
use crate::agents::{ActionDist, Context, ContextWindow, MemoryModel, Policy};
use crate::error::{Error, Result};
use crate::trace::Trace;
use serde::{Deserialize, Serialize};

/// Hyperparameters of a [`Transducer`]: its memory model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TransducerParams {
    memory: MemoryModel,
}

impl TransducerParams {
    pub fn new(memory: MemoryModel) -> Self {
        TransducerParams { memory }
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }
}

/// The memories a context backs off through, longest first, ending with `(1, 0)`.
pub fn backoff_chain(memory: MemoryModel) -> Vec<MemoryModel> {
    let mut chain = vec![memory];
    let mut m = memory;
    while m != MemoryModel::MODEL1 {
        if m.actions > 0 && m.actions >= m.perceptions {
            m.actions -= 1;
        } else {
            m.perceptions -= 1;
        }
        chain.push(m);
    }
    chain
}

/// Action counts of one context.
type Row = [u64; 5];

const DENSE_MAX_BITS: u32 = 13;

/// A trained transducer.
#[derive(Debug, Clone)]
pub struct Transducer {
    label: String,
    memory: MemoryModel,
    chain: Vec<MemoryModel>,
    /// `C(c, y)` per chain level (key: the level's context, label: `y`).
    levels: Vec<SparseCounts>,
    unigram: Row,
    /// `log P(y | c)` at `c * 5 + y` for every packable context of a small memory.
    dense: Option<Vec<f64>>,
}

const LABEL_BITS: u32 = 3;

fn context_bits(memory: MemoryModel) -> u32 {
    5 * u32::from(memory.perceptions) + 3 * u32::from(memory.actions)
}

/// The counts of a memory from `(context, y, count)`; `K` wide enough for its packed keys.
fn level_store<K: PackedKey>(
    memory: MemoryModel,
    entries: impl Iterator<Item = (u64, u8, u32)>,
) -> std::result::Result<SparseCounts, String> {
    let bits = context_bits(memory);
    let mut runs: Vec<(K, u32)> = entries
        .map(|(ctx, y, c)| (K::pack(mix(ctx, bits), y, LABEL_BITS), c))
        .collect();
    runs.sort_unstable_by_key(|p| p.0);
    SparseCounts::from_sorted_runs(bits, LABEL_BITS, runs)
}

fn store_of(
    memory: MemoryModel,
    entries: impl Iterator<Item = (u64, u8, u32)>,
) -> std::result::Result<SparseCounts, String> {
    if context_bits(memory) + LABEL_BITS <= 64 {
        level_store::<u64>(memory, entries)
    } else {
        level_store::<u128>(memory, entries)
    }
}

/// One packed `(mix(c_t), y_t)` per observation, to be sorted and counted.
fn events<K: PackedKey>(memory: MemoryModel, traces: &[Trace]) -> Vec<K> {
    let bits = context_bits(memory);
    let mut keys = Vec::with_capacity(traces.iter().map(Trace::len).sum());
    for trace in traces {
        let mut w = ContextWindow::new();
        for o in &trace.observations {
            w.push_perception(o.perception);
            keys.push(K::pack(
                mix(memory.context(&w).0, bits),
                o.action.code(),
                LABEL_BITS,
            ));
            w.push_action(o.action);
        }
    }
    keys
}

fn row_of(store: &SparseCounts, r: usize) -> Row {
    let mut row = [0u64; 5];
    for (y, c) in store.row(r) {
        row[usize::from(y)] = u64::from(c);
    }
    row
}

impl Learner for TransducerParams {
    type Model = Transducer;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<Transducer> {
        let memory = self.memory;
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
        let full = match dense_bits(memory) {
            Some(bits) => {
                let mut counts = vec![0u64; 5 << bits];
                for trace in traces {
                    let mut w = ContextWindow::new();
                    for o in &trace.observations {
                        w.push_perception(o.perception);
                        let c = memory.context(&w).0 as usize;
                        counts[c * 5 + usize::from(o.action.code())] += 1;
                        w.push_action(o.action);
                    }
                }
                counts
                    .chunks_exact(5)
                    .enumerate()
                    .filter(|(_, r)| r.iter().any(|&n| n > 0))
                    .map(|(c, r)| (c as u64, r.try_into().expect("5 counts")))
                    .collect()
            }
            None => {
                let bits = context_bits(memory);
                let store = if bits + LABEL_BITS <= 64 {
                    SparseCounts::from_events(bits, LABEL_BITS, events::<u64>(memory, traces))
                } else {
                    SparseCounts::from_events(bits, LABEL_BITS, events::<u128>(memory, traces))
                }
                .map_err(internal)?;
                return Transducer::from_store(label, memory, store).map_err(internal);
            }
        };
        Transducer::from_sorted(label, memory, full).map_err(internal)
    }
}

fn dense_bits(memory: MemoryModel) -> Option<u32> {
    let bits = 5 * u32::from(memory.perceptions) + 3 * u32::from(memory.actions);
    (bits <= DENSE_MAX_BITS).then_some(bits)
}

/// Witten-Bell: `(C(c, y) + T(c) lower(y)) / (C(c) + T(c))`, `lower` itself when `C(c) = 0`.
fn witten_bell(counts: &Row, lower: ActionDist) -> ActionDist {
    let n: u64 = counts.iter().sum();
    if n == 0 {
        return lower;
    }
    let t = counts.iter().filter(|&&c| c > 0).count() as f64;
    let denom = n as f64 + t;
    let mut d = [0.0; 5];
    for y in 0..5 {
        d[y] = (counts[y] as f64 + t * lower[y]) / denom;
    }
    d
}

impl Transducer {
    /// A transducer from the full memory's counts, sorted by context; the error says what is wrong.
    pub(crate) fn from_sorted(
        label: &str,
        memory: MemoryModel,
        full: Vec<(u64, Row)>,
    ) -> std::result::Result<Transducer, String> {
        for (i, (ctx, row)) in full.iter().enumerate() {
            check_context(memory, *ctx).map_err(|e| format!("context {i}: {e}"))?;
            if i > 0 && full[i - 1].0 >= *ctx {
                return Err(format!("context {i}: not in strictly ascending order"));
            }
            if row.iter().all(|&c| c == 0) {
                return Err(format!("context {i}: all counts zero"));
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
        let entries = full.iter().flat_map(|&(ctx, row)| {
            (0..5u8)
                .filter(move |&y| row[usize::from(y)] > 0)
                .map(move |y| (ctx, y, row[usize::from(y)] as u32))
        });
        let store = store_of(memory, entries)?;
        drop(full);
        Transducer::from_store(label, memory, store)
    }

    /// A transducer from the full memory's counts: derives the shorter levels and the tables.
    fn from_store(
        label: &str,
        memory: MemoryModel,
        full: SparseCounts,
    ) -> std::result::Result<Transducer, String> {
        let chain = backoff_chain(memory);
        let mut unigram = [0u64; 5];
        for r in 0..full.len() {
            for (y, c) in full.row(r) {
                unigram[usize::from(y)] += u64::from(c);
            }
        }
        let mut levels = vec![full];
        for &short in &chain[1..] {
            let top = &levels[0];
            let entries = (0..top.len()).flat_map(|r| {
                let ctx = memory.shorten(Context(top.key(r)), short).0;
                top.row(r).map(move |(y, c)| (ctx, y, c))
            });
            let store = store_of(short, entries)?;
            levels.push(store);
        }
        let mut t = Transducer {
            label: label.to_owned(),
            memory,
            chain,
            levels,
            unigram,
            dense: None,
        };
        if let Some(bits) = dense_bits(memory) {
            let mut table = vec![f64::NAN; 5 << bits];
            for c in 0..(1u64 << bits) {
                if check_context(memory, c).is_ok() {
                    let d = t.distribution(Context(c));
                    for y in 0..5 {
                        table[c as usize * 5 + y] = d[y].ln();
                    }
                }
            }
            t.dense = Some(table);
        }
        Ok(t)
    }

    /// The full memory's counts in ascending context order.
    pub(crate) fn sorted_counts(&self) -> Vec<(u64, Row)> {
        let full = &self.levels[0];
        full.sorted_rows()
            .into_iter()
            .map(|(k, r)| (k, row_of(full, r)))
            .collect()
    }

    pub fn params(&self) -> TransducerParams {
        TransducerParams::new(self.memory)
    }

    /// The back-off memories, longest first.
    pub fn chain(&self) -> &[MemoryModel] {
        &self.chain
    }

    /// `C(c, y)` per action for a context of chain level `level` (0 = the full memory).
    pub fn counts_at(&self, level: usize, ctx: Context) -> Row {
        let store = &self.levels[level];
        store.find(ctx.0).map_or([0; 5], |r| row_of(store, r))
    }

    /// The action unigram counts (the empty context).
    pub fn unigram(&self) -> Row {
        self.unigram
    }

    /// `P(. | c)` for a context `c` of chain level `level`.
    fn distribution_at(&self, level: usize, ctx: u64) -> ActionDist {
        if level == self.levels.len() {
            return witten_bell(&self.unigram, [0.2; 5]);
        }
        let lower_ctx = match self.chain.get(level + 1) {
            Some(&short) => self.chain[level].shorten(Context(ctx), short).0,
            None => 0,
        };
        let lower = self.distribution_at(level + 1, lower_ctx);
        let store = &self.levels[level];
        match store.find(ctx) {
            Some(r) => witten_bell(&row_of(store, r), lower),
            None => lower,
        }
    }

    #[inline]
    fn log_prob(&self, ctx: u64, y: usize) -> f64 {
        if let Some(table) = &self.dense {
            return table[ctx as usize * 5 + y];
        }
        self.prob(ctx, y).ln()
    }

    /// `P(y | c)` for one action: [`witten_bell`]'s arithmetic for component `y` alone, from the
    /// shortest context up, stopping below the first unseen one (every longer context contains it,
    /// so is unseen too and passes the lower probability on unchanged).
    fn prob(&self, ctx: u64, y: usize) -> f64 {
        let mut contexts = [0u64; 64];
        let n = self.chain.len();
        for (l, &m) in self.chain.iter().enumerate() {
            contexts[l] = self.memory.shorten(Context(ctx), m).0;
        }
        let (mut total, mut distinct, mut cy) = (0u64, 0usize, 0u64);
        for (i, &c) in self.unigram.iter().enumerate() {
            total += c;
            distinct += usize::from(c > 0);
            if i == y {
                cy = c;
            }
        }
        let mut p = if total == 0 {
            0.2
        } else {
            let t = distinct as f64;
            (cy as f64 + t * 0.2) / (total as f64 + t)
        };
        for l in (0..n).rev() {
            let store = &self.levels[l];
            let Some(r) = store.find(contexts[l]) else {
                break;
            };
            let (mut total, mut distinct, mut cy) = (0u64, 0usize, 0u64);
            for (label, c) in store.row(r) {
                total += u64::from(c);
                distinct += 1;
                if usize::from(label) == y {
                    cy = u64::from(c);
                }
            }
            let t = distinct as f64;
            p = (cy as f64 + t * p) / (total as f64 + t);
        }
        p
    }

    /// An estimate of the heap memory the model holds.
    pub fn heap_bytes(&self) -> usize {
        self.label.capacity()
            + self
                .levels
                .iter()
                .map(SparseCounts::heap_bytes)
                .sum::<usize>()
            + self.levels.capacity() * std::mem::size_of::<SparseCounts>()
            + self.dense.as_ref().map_or(0, |d| d.capacity() * 8)
    }
}

impl Policy for Transducer {
    fn label(&self) -> &str {
        &self.label
    }

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    fn distribution(&self, ctx: Context) -> ActionDist {
        self.distribution_at(0, ctx.0)
    }

    fn is_stochastic(&self) -> bool {
        true
    }
}

impl SequenceModel for Transducer {
    fn score(&self, trace: &Trace) -> Score {
        let mut w = ContextWindow::new();
        let mut log_prob = 0.0;
        for o in &trace.observations {
            w.push_perception(o.perception);
            log_prob += self.log_prob(self.memory.context(&w).0, usize::from(o.action.code()));
            w.push_action(o.action);
        }
        Score {
            log_prob,
            observations: trace.len(),
            transitions: trace.len(),
        }
    }

    fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
        let mut w = ContextWindow::new();
        trace
            .observations
            .iter()
            .map(|o| {
                w.push_perception(o.perception);
                let lp = self.log_prob(self.memory.context(&w).0, usize::from(o.action.code()));
                w.push_action(o.action);
                lp
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::Observation;
    use crate::world::{Action, Perception};
    use Action::{Down as D, Left as L, Right as R, Up as U};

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
            expected += t.distribution(m.context(&w))[usize::from(o.action.code())].ln();
            w.push_action(o.action);
        }
        close(t.score(&test).log_prob, expected);
        assert!(
            TransducerParams::new(m)
                .fit(&[Trace::default()], "t")
                .is_err()
        );
    }
}
