//! The probabilistic finite automaton of the thesis (Sections 2.1, 3.1 and 3.2.1), on any schema.
//!
//! **States.** The state `q_t` is the context of step `t` under the memory model (Model 1 = `x_t`,
//! Model 2 = `(x_{t-1}, x_t)`, Model 3 = `(x_{t-1}, y_{t-1}, x_t)`, or any `(k, j)`). Only complete
//! contexts are states: steps before [`MemoryModel::first_complete_step`] have no state, as the
//! thesis counts from `i = 2` for Models 2 and 3. `|Q| = |X|^k |Sigma|^j` (`16^k 5^j` for the
//! thesis's sensor), `|X|` and the actions from the traces' schema.
//!
//! **Counts**, per training episode (no transition crosses from one trace to the next): `#q` (steps
//! with `q_t = q`), `#(q, a)` (and `y_t = a`), and `#(q, a, q')` for steps with a successor in the
//! same episode. The successor `q_{t+1}` is a function of `(q_t, y_t, x_{t+1})`, so transitions are
//! stored keyed by `(q, a, x')`, sparsely: memory grows with what was seen, never with `|Q|`.
//!
//! **Smoothing** (Laplace, as the thesis):
//! - `iota(q) = (#q + 1) / (m + |Q|)` with `m` the sum of `#q` over all states, so `iota` sums to 1
//!   (the thesis's `m` is the trace length, which is that sum for Model 1 on one trace).
//! - `phi(q, a, q') = (#(q, a, q') + 1) / (#out q + |Q| |Sigma|)`, where `#out q` counts only the
//!   occurrences of `q` that have a successor. The thesis writes `#q`; with the out-count,
//!   `phi(q, ., .)` sums to exactly 1 over all `a` in `Sigma` and all `|Q|` successors `q'`
//!   (successors that cannot follow `q`, whose last perception differs, get the `+1` too, as in the
//!   thesis's formula).
//! - `|Sigma|` comes from [`PfaParams::alphabet`]: 5, the default, means every action of the schema
//!   (`|Sigma| = |Y|`); 4 is the thesis-compatible option of the thesis's schema only (its `Sigma` is
//!   the actions an agent performs; the thesis's agents never stand, and its KNIME workflow numbers
//!   the actions 1 to 4). The remembered actions of a state range over the same alphabet, so
//!   `|Q| = |X|^k |Sigma|^j` (Model 3: 1280 with 5 actions, 1024 with 4). With 4, `phi` sums to 1
//!   only when no `stand` was seen. The thesis-compatible setting reproduces the thesis's constant
//!   Walk columns exactly (see the test `thesis_walk_columns`).
//!
//! **Trace probability**, Equation (2) along the state path of Section 3.2.1, in natural log:
//! `log iota(q_{t0}) + sum_{t = t0}^{m-2} log phi(q_t, y_t, q_{t+1})`, `t0` the first complete step.
//! The last action `y_{m-1}` has no next state and is not scored, and the observations before `t0`
//! have no state. [`Score::observations`] is the trace length `m`, so that `R = -(1/m) log P`
//! (Equation 6) is computed downstream. A trace shorter than `t0 + 1` has no state at all: its
//! log-probability is 0. A state or successor holding the schema's unknown perception was never
//! counted, so it gets the smoothed value of an unseen one.
//!
//! **Policy**: the thesis's printed `P(a | q) = (#(q, a) + |Q|) / (#q + |Q| |Sigma|)` (its
//! Equation 5 summed over `q'`), normalised over the schema's actions (with `|Sigma| = 4` the fifth
//! action gets the same formula before normalising). An incomplete or unseen context has all counts
//! zero, hence the uniform distribution. [`Pfa::action_counts`] gives the raw counts for other
//! readings.
//!
//! **Store.** Counts are keyed by [`MemoryModel::key`]: the context itself up to 64 bits, a 64-bit
//! hash of it beyond (a rich schema's memory). A hashed memory keeps each state's full `u128`
//! context beside its row, so that [`Pfa::states`] and model files list real contexts. A transition
//! is the label `a << b | x'` of its state's row, `b` the schema's perception field width, and
//! `x' = |X|` (the padding code) for an occurrence without a successor; labels are bytes when they
//! fit 8 bits (the thesis's sensor), 64-bit words otherwise.
//!
//! **Speed.** For memories of at most 11 bits with `ceil(log2 |X|)` bits per perception and
//! `ceil(log2 |Y|)` per action (the thesis's Models 1-3 among them), training counts into a dense
//! array and scoring reads a dense table of `log phi` indexed by `(state, a, x')`, rolling the state
//! index with two shifts per step (a trace holding an unknown perception takes the sparse walk).
//! Larger memories pack each step's `(q, a, x')` into one integer, sort them and count runs into a
//! [`SparseCounts`] (`u32` counts; more than `u32::MAX` observations is an error); scoring looks
//! the states of a block of steps up together, so that their cache misses overlap. One walk
//! (`Pfa::for_each_factor`) yields the factors for both [`SequenceModel::score`] and
//! [`SequenceModel::step_log_probs`].

use super::counts::{FIND_BLOCK, Label, PackedKey, SparseCounts, mix};
use crate::agents::{ActionDist, Context, MemoryModel, Policy, dist_of};
use crate::error::{Error, Result};
use crate::learn::{Learner, Score, SequenceModel, Structure, training_schema};
use crate::trace::{Observation, Trace, for_each_context};
use crate::world::{Action, MAX_ACTIONS, Perception, Schema};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Hyperparameters of a [`Pfa`]: the memory model and `|Sigma|` for smoothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PfaParams {
    memory: MemoryModel,
    alphabet: u8,
}

/// `|Q| = |X|^k |Sigma|^j`: the states a memory of `k` perceptions and `j` actions over an alphabet
/// of `sigma` actions can take, `|X|` that of the memory's coding (16 for the thesis's sensor).
pub fn state_count(memory: MemoryModel, sigma: u8) -> f64 {
    f64::from(memory.coding().no_perception()).powi(i32::from(memory.perceptions()))
        * f64::from(sigma).powi(i32::from(memory.actions()))
}

/// `|Sigma|` of the alphabet setting on a schema: 5 is every action, 4 the thesis's four moves.
fn sigma_of(alphabet: u8, schema: &Schema) -> Result<u8> {
    match alphabet {
        5 => Ok(schema.action_count() as u8),
        4 if schema.is_bits4() => Ok(4),
        _ => Err(Error::Invalid(format!(
            "PFA alphabet {alphabet}: the 4-move alphabet is the thesis's schema's, and schema \
             '{}' is not it (use 5, every action)",
            schema.name()
        ))),
    }
}

impl PfaParams {
    /// A PFA over this memory with `|Sigma|` every action of the schema.
    pub fn new(memory: MemoryModel) -> Self {
        PfaParams {
            memory,
            alphabet: 5,
        }
    }

    /// `|Sigma|` in the smoothing: 5 (all actions of the schema) or 4 (the thesis's four moves, on
    /// its schema only).
    pub fn with_alphabet(mut self, alphabet: u8) -> Result<Self> {
        if !(alphabet == 4 || alphabet == 5) {
            return Err(Error::Invalid(format!(
                "PFA alphabet size {alphabet}: expected 5 (all actions) or 4 (the thesis's moves)"
            )));
        }
        self.alphabet = alphabet;
        Ok(self)
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    pub fn alphabet(&self) -> u8 {
        self.alphabet
    }
}

/// The counts of one state: `#(q, a)` per action (the schema's `|Y|` first, zeros after) and
/// `#out q`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StateRow {
    pub actions: [u64; MAX_ACTIONS],
    /// Occurrences with a successor in the same episode.
    pub out: u64,
}

impl StateRow {
    /// `#q`.
    pub fn total(&self) -> u64 {
        self.actions.iter().sum()
    }
}

/// One stored transition count: `(q, a, x', #(q, a, q'))`, `q'` following from `(q, a, x')`.
pub type TransitionCount = (u128, u8, u32, u64);

/// A PFA's counts: each state's row by its context, and the transitions, both sorted.
pub(crate) type Counts = (Vec<(u128, StateRow)>, Vec<TransitionCount>);

/// How a `(q, a, x')` count is labelled in its state's row: `a << pbits | x'`, with `x' = |X|` (the
/// padding code, never a successor) for an occurrence of `(q, a)` without a successor.
#[derive(Debug, Clone, Copy)]
struct Labels {
    pbits: u32,
    bits: u32,
    end: u64,
}

impl Labels {
    fn of(memory: MemoryModel) -> Labels {
        let c = memory.coding();
        Labels {
            pbits: c.perception_bits(),
            bits: c.perception_bits() + c.action_bits(),
            end: u64::from(c.no_perception()),
        }
    }

    #[inline]
    fn label(self, a: usize, x: u64) -> u64 {
        (a as u64) << self.pbits | x
    }

    #[inline]
    fn action(self, l: u64) -> usize {
        (l >> self.pbits) as usize
    }

    #[inline]
    fn next(self, l: u64) -> u64 {
        l & ((1u64 << self.pbits) - 1)
    }

    #[inline]
    fn is_end(self, l: u64) -> bool {
        self.next(l) == self.end
    }

    /// Whether labels fit a byte.
    fn narrow(self) -> bool {
        self.bits <= 8
    }
}

/// The count store, its labels bytes when they fit.
#[derive(Debug, Clone)]
enum Store {
    Narrow(SparseCounts<u8>),
    Wide(SparseCounts<u64>),
}

macro_rules! with_store {
    ($store:expr, $s:ident => $body:expr) => {
        match $store {
            Store::Narrow($s) => $body,
            Store::Wide($s) => $body,
        }
    };
}

impl Store {
    fn len(&self) -> usize {
        with_store!(self, s => s.len())
    }

    #[inline]
    fn find(&self, key: u64) -> Option<usize> {
        with_store!(self, s => s.find(key))
    }

    fn key(&self, r: usize) -> u64 {
        with_store!(self, s => s.key(r))
    }

    #[inline]
    fn count(&self, r: usize, label: u64) -> u32 {
        with_store!(self, s => s.count(r, label))
    }

    /// Calls `f(label, count)` on row `r`.
    #[inline]
    fn for_row(&self, r: usize, mut f: impl FnMut(u64, u32)) {
        with_store!(self, s => s.row(r).for_each(|(l, c)| f(l, c)))
    }

    fn heap_bytes(&self) -> usize {
        with_store!(self, s => s.heap_bytes())
    }
}

/// A trained PFA.
#[derive(Debug, Clone)]
pub struct Pfa {
    label: String,
    memory: MemoryModel,
    schema: Arc<Schema>,
    alphabet: u8,
    sigma: u8,
    labels: Labels,
    /// Per state (key: [`MemoryModel::key`] of the context), `#(q, a, q')` under the label of
    /// `(a, x')` and the occurrences of `(q, a)` without a successor under `(a, END)`: `#(q, a)`
    /// and `#out q` are sums of a row.
    store: Store,
    /// Row `r`'s full context, for a memory whose keys are hashes (empty otherwise).
    contexts: Vec<u128>,
    /// `m`: the sum of `#q`.
    total: u64,
    /// `|Q|` and `|Q| |Sigma|` as floats.
    q: f64,
    q_sigma: f64,
    dense: Option<DenseTable>,
}

/// The packing of complete contexts of small memories into dense indices: `ceil(log2 |X|)` bits per
/// perception, `ceil(log2 |Y|)` per action (4 and 3 for the thesis's sensor).
#[derive(Debug, Clone, Copy)]
pub(crate) struct DenseLayout {
    k: u8,
    j: u8,
    /// Bits of one perception and one action.
    pb: u32,
    ab: u32,
    /// Bits of all perceptions.
    pbits: u32,
    pmask: usize,
    amask: usize,
    /// `|X|`, `|Y|`.
    nx: usize,
    ny: usize,
}

const DENSE_MAX_BITS: u32 = 11;

/// Bits that hold the codes `0 .. n` (`n >= 1`).
fn code_bits(n: usize) -> u32 {
    usize::BITS - n.saturating_sub(1).leading_zeros()
}

impl DenseLayout {
    pub(crate) fn new(memory: MemoryModel) -> Option<DenseLayout> {
        let c = memory.coding();
        let (nx, ny) = (c.no_perception() as usize, c.action_count());
        let (pb, ab) = (code_bits(nx), code_bits(ny));
        let pbits = pb * u32::from(memory.perceptions());
        let abits = ab * u32::from(memory.actions());
        (pbits + abits <= DENSE_MAX_BITS).then(|| DenseLayout {
            k: memory.perceptions(),
            j: memory.actions(),
            pb,
            ab,
            pbits,
            pmask: (1 << pbits) - 1,
            amask: (1 << abits) - 1,
            nx,
            ny,
        })
    }

    pub(crate) fn size(self) -> usize {
        1 << (self.pbits + self.ab * u32::from(self.j))
    }

    /// Entries per state: one per `(a, x')`.
    #[inline]
    fn row_len(self) -> usize {
        self.nx * self.ny
    }

    /// The dense index of a complete context of known perceptions, `None` for any other.
    pub(crate) fn index_of(self, memory: MemoryModel, ctx: Context) -> Option<usize> {
        let mut p = 0;
        for i in 0..self.k {
            let x = memory.perception_code(ctx, i) as usize;
            if x >= self.nx {
                return None;
            }
            p |= x << (self.pb * u32::from(i));
        }
        let mut a = 0;
        for i in 0..self.j {
            let y = usize::from(memory.action_code(ctx, i));
            if y >= self.ny {
                return None;
            }
            a |= y << (self.ab * u32::from(i));
        }
        Some(p | a << self.pbits)
    }

    /// The complete context of a dense index, `None` for indices holding a code past `|X|` or `|Y|`.
    pub(crate) fn context_of(self, memory: MemoryModel, index: usize) -> Option<Context> {
        let mut w = memory.window();
        for i in (0..self.j).rev() {
            let code = (index >> (self.pbits + self.ab * u32::from(i))) & ((1 << self.ab) - 1);
            if code >= self.ny {
                return None;
            }
            w.push_action(Action::new(code as u8));
        }
        for i in (0..self.k).rev() {
            let code = (index >> (self.pb * u32::from(i))) & ((1 << self.pb) - 1);
            if code >= self.nx {
                return None;
            }
            w.push_perception(Perception::new(code as u32));
        }
        Some(memory.context(&w))
    }

    /// Follows a trace (of at least `t0 + 1` observations) from its first complete step `t0`:
    /// calls `f(t, cell)` at each `t > t0` with the cell `state(t-1) * row_len + y(t-1) * |X| + x(t)`
    /// of a dense table, and returns the index of the last step's state. Stops with `None` at the
    /// first perception the layout does not take (the unknown one), `f` having seen the steps
    /// before it. The one loop that counting and scoring share.
    #[inline(always)]
    fn walk(
        self,
        memory: MemoryModel,
        obs: &[Observation],
        f: impl FnMut(usize, usize),
    ) -> Option<usize> {
        let bits4 = (self.nx, self.ny) == (Perception::COUNT, Action::GRID_COUNT);
        match (self.k, self.j) {
            (1, 0) if bits4 => self.walk_sized(Bits4::<1, 0>, memory, obs, f),
            (2, 0) if bits4 => self.walk_sized(Bits4::<2, 0>, memory, obs, f),
            (2, 1) if bits4 => self.walk_sized(Bits4::<2, 1>, memory, obs, f),
            _ => self.walk_sized(self, memory, obs, f),
        }
    }

    #[inline(always)]
    fn walk_sized(
        self,
        sizes: impl Sizes,
        memory: MemoryModel,
        obs: &[Observation],
        mut f: impl FnMut(usize, usize),
    ) -> Option<usize> {
        let t0 = memory.first_complete_step();
        let (nx, row) = (sizes.nx(), sizes.nx() * sizes.ny());
        let first = self.index_of(memory, first_context(memory, obs))?;
        debug_assert_eq!(
            (
                sizes.pb(),
                sizes.ab(),
                sizes.pbits(),
                sizes.pmask(),
                sizes.amask()
            ),
            (self.pb, self.ab, self.pbits, self.pmask, self.amask)
        );
        let (pb, ab, pmask, amask, pbits) = (
            sizes.pb(),
            sizes.ab(),
            sizes.pmask(),
            sizes.amask(),
            sizes.pbits(),
        );
        let (mut p, mut a) = (first & pmask, first >> pbits);
        for (t, pair) in obs[t0..].windows(2).enumerate() {
            let y = pair[0].action.index();
            let x1 = pair[1].perception.index();
            if x1 >= nx {
                return None;
            }
            f(t0 + t + 1, (p | a << pbits) * row + y * nx + x1);
            p = (p << pb | x1) & pmask;
            a = (a << ab | y) & amask;
        }
        Some(p | a << pbits)
    }
}

/// The context of step `t0 = first_complete_step` of `obs` (at least `t0 + 1` observations).
fn first_context(memory: MemoryModel, obs: &[Observation]) -> Context {
    let t0 = memory.first_complete_step();
    let mut w = memory.window();
    for o in &obs[..t0] {
        w.push_perception(o.perception);
        w.push_action(o.action);
    }
    w.push_perception(obs[t0].perception);
    memory.context(&w)
}

#[derive(Debug, Clone)]
struct DenseTable {
    layout: DenseLayout,
    /// `log phi` at `index * |Y| |X| + a * |X| + x'`.
    log_phi: Vec<f64>,
}

impl Learner for PfaParams {
    type Model = Pfa;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<Pfa> {
        let (schema, memory) = training_schema(traces, self.memory, "the PFA", 128)?;
        let sigma = sigma_of(self.alphabet, &schema)?;
        let t0 = memory.first_complete_step();
        if traces.iter().all(|t| t.len() <= t0) {
            return Err(Error::Invalid(format!(
                "cannot train PFA '{label}' ({memory}): no trace has a complete context \
                 (at least {} observations)",
                t0 + 1
            )));
        }
        let n: usize = traces.iter().map(Trace::len).sum();
        if u32::try_from(n).is_err() {
            return Err(Error::Invalid(format!(
                "cannot train PFA '{label}': {n} observations, at most {} supported",
                u32::MAX
            )));
        }
        let internal = |e: String| Error::Invalid(format!("internal count error: {e}"));
        let dense = DenseLayout::new(memory).and_then(|l| count_dense(l, memory, traces));
        let shape = Shape {
            memory,
            schema,
            alphabet: self.alphabet,
            sigma,
        };
        match dense {
            Some((states, transitions)) => {
                Pfa::from_shape(label, shape, states, transitions).map_err(internal)
            }
            None => {
                let labels = Labels::of(memory);
                let bits = memory.context_bits().min(64);
                let contexts = if memory.is_hashed() {
                    hashed_contexts(memory, traces)
                } else {
                    Vec::new()
                };
                let store = if bits + labels.bits <= 64 {
                    store_of(labels, bits, sparse_events::<u64>(memory, labels, traces))
                } else {
                    store_of(labels, bits, sparse_events::<u128>(memory, labels, traces))
                }
                .map_err(internal)?;
                let contexts = if memory.is_hashed() {
                    (0..store.len())
                        .map(|r| {
                            let key = store.key(r);
                            let i = contexts
                                .binary_search_by_key(&key, |p| p.0)
                                .map_err(|_| internal(format!("key {key} has no context")))?;
                            Ok(contexts[i].1)
                        })
                        .collect::<Result<Vec<u128>>>()?
                } else {
                    Vec::new()
                };
                Ok(Pfa::from_store(label, shape, store, contexts))
            }
        }
    }
}

/// What a PFA is over: its memory (packed for the schema), the schema, the alphabet setting and
/// `|Sigma|`.
struct Shape {
    memory: MemoryModel,
    schema: Arc<Schema>,
    alphabet: u8,
    sigma: u8,
}

/// A store of packed events, with byte labels when they fit.
fn store_of<K: PackedKey>(
    labels: Labels,
    bits: u32,
    keys: Vec<K>,
) -> std::result::Result<Store, String> {
    Ok(if labels.narrow() {
        Store::Narrow(SparseCounts::from_events(bits, labels.bits, keys)?)
    } else {
        Store::Wide(SparseCounts::from_events(bits, labels.bits, keys)?)
    })
}

/// A store from sorted `(packed, count)` runs, with byte labels when they fit.
fn store_of_runs(
    labels: Labels,
    bits: u32,
    runs: Vec<(u128, u32)>,
) -> std::result::Result<Store, String> {
    Ok(if labels.narrow() {
        Store::Narrow(SparseCounts::from_sorted_runs(bits, labels.bits, runs)?)
    } else {
        Store::Wide(SparseCounts::from_sorted_runs(bits, labels.bits, runs)?)
    })
}

/// `(key, context)` of every state of a hashed memory, sorted by key, one per key. Two contexts
/// sharing a key (probability about `n^2 / 2^65`) would share their counts; the first is kept.
fn hashed_contexts(memory: MemoryModel, traces: &[Trace]) -> Vec<(u64, u128)> {
    let t0 = memory.first_complete_step();
    let mut v = Vec::new();
    for trace in traces {
        let mut w = memory.window();
        for (t, o) in trace.observations.iter().enumerate() {
            w.push_perception(o.perception);
            if t >= t0 {
                let c = memory.context(&w);
                v.push((memory.key(c), c.0));
            }
            w.push_action(o.action);
        }
    }
    v.sort_unstable();
    v.dedup_by_key(|p| p.0);
    v
}

/// `|X|`, `|Y|`, their field widths and the index's masks as [`DenseLayout::walk`] reads them: the
/// thesis's sensor's at its three memories as constants, so that its loop (the experiments' hot
/// path) indexes by shifts and immediates (with the masks and shifts in registers they were spilled
/// to the stack: a fit of 1M observations took 2.0 ms instead of 1.5); any other schema's and
/// memory's from the layout.
trait Sizes: Copy {
    fn nx(self) -> usize;
    fn ny(self) -> usize;
    /// Bits of one perception and of one action in a dense index.
    fn pb(self) -> u32;
    fn ab(self) -> u32;
    /// Bits of all `k` perceptions, and the masks of the perception and action fields.
    fn pbits(self) -> u32;
    fn pmask(self) -> usize;
    fn amask(self) -> usize;
}

/// The thesis's sensor at memory `(K, J)`.
#[derive(Clone, Copy)]
struct Bits4<const K: u32, const J: u32>;

impl<const K: u32, const J: u32> Sizes for Bits4<K, J> {
    #[inline(always)]
    fn nx(self) -> usize {
        Perception::COUNT
    }
    #[inline(always)]
    fn ny(self) -> usize {
        Action::GRID_COUNT
    }
    #[inline(always)]
    fn pb(self) -> u32 {
        4
    }
    #[inline(always)]
    fn ab(self) -> u32 {
        3
    }
    #[inline(always)]
    fn pbits(self) -> u32 {
        4 * K
    }
    #[inline(always)]
    fn pmask(self) -> usize {
        (1 << (4 * K)) - 1
    }
    #[inline(always)]
    fn amask(self) -> usize {
        (1 << (3 * J)) - 1
    }
}

impl Sizes for DenseLayout {
    #[inline(always)]
    fn nx(self) -> usize {
        self.nx
    }
    #[inline(always)]
    fn ny(self) -> usize {
        self.ny
    }
    #[inline(always)]
    fn pb(self) -> u32 {
        self.pb
    }
    #[inline(always)]
    fn ab(self) -> u32 {
        self.ab
    }
    #[inline(always)]
    fn pbits(self) -> u32 {
        self.pbits
    }
    #[inline(always)]
    fn pmask(self) -> usize {
        self.pmask
    }
    #[inline(always)]
    fn amask(self) -> usize {
        self.amask
    }
}

/// The counts of `traces` in the dense layout; `None` when a trace holds the unknown perception,
/// which only the sparse store counts.
fn count_dense(layout: DenseLayout, memory: MemoryModel, traces: &[Trace]) -> Option<Counts> {
    let t0 = memory.first_complete_step();
    let n = layout.size();
    let (nx, ny, row) = (layout.nx, layout.ny, layout.row_len());
    // `u32`: `fit` refuses more than `u32::MAX` observations; half the table to clear and scan.
    let mut trans = vec![0u32; n * row];
    let mut ends = vec![0u64; n * ny];
    for trace in traces {
        let obs = &trace.observations;
        if obs.len() <= t0 {
            continue;
        }
        let last = layout.walk(memory, obs, |_, cell| trans[cell] += 1)?;
        let y = obs[obs.len() - 1].action.index();
        ends[last * ny + y] += 1;
    }
    let mut found: Vec<(u128, usize)> = Vec::new();
    for s in 0..n {
        let any = trans[s * row..s * row + row].iter().any(|&c| c > 0)
            || ends[s * ny..s * ny + ny].iter().any(|&c| c > 0);
        if any {
            let ctx = layout
                .context_of(memory, s)
                .expect("counted index is a context");
            found.push((ctx.0, s));
        }
    }
    found.sort_unstable();
    let mut states = Vec::with_capacity(found.len());
    let mut transitions = Vec::new();
    for (ctx, s) in found {
        let mut r = StateRow::default();
        for y in 0..ny {
            r.actions[y] = ends[s * ny + y];
            for x in 0..nx {
                let c = u64::from(trans[s * row + y * nx + x]);
                if c > 0 {
                    r.actions[y] += c;
                    r.out += c;
                    transitions.push((ctx, y as u8, x as u32, c));
                }
            }
        }
        states.push((ctx, r));
    }
    Some((states, transitions))
}

/// One packed `(mix(key(q_t)), y_t, x_{t+1} or END)` per step with a state, to be sorted and
/// counted.
fn sparse_events<K: PackedKey>(memory: MemoryModel, labels: Labels, traces: &[Trace]) -> Vec<K> {
    let t0 = memory.first_complete_step();
    let bits = memory.context_bits().min(64);
    let n = traces.iter().map(|t| t.len().saturating_sub(t0)).sum();
    let mut keys = Vec::with_capacity(n);
    for trace in traces {
        let obs = &trace.observations;
        for_each_context(memory, obs, |t, c, o| {
            if t >= t0 {
                let x = obs
                    .get(t + 1)
                    .map_or(labels.end, |n| u64::from(n.perception.code()));
                keys.push(K::pack(
                    mix(memory.key(c), bits),
                    labels.label(o.action.index(), x),
                    labels.bits,
                ));
            }
        });
    }
    keys
}

impl Pfa {
    /// A PFA from its counts, both sorted (states by context, transitions by `(q, a, x')`), checked
    /// for consistency; `memory` is packed for `schema`. The error says what is wrong.
    pub(crate) fn from_sorted(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        alphabet: u8,
        states: Vec<(u128, StateRow)>,
        transitions: Vec<TransitionCount>,
    ) -> std::result::Result<Pfa, String> {
        PfaParams::new(memory)
            .with_alphabet(alphabet)
            .map_err(|e| e.to_string())?;
        let sigma = sigma_of(alphabet, &schema).map_err(|e| e.to_string())?;
        let memory = memory.for_schema(&schema).map_err(|e| e.to_string())?;
        let shape = Shape {
            memory,
            schema,
            alphabet,
            sigma,
        };
        Pfa::from_shape(label, shape, states, transitions)
    }

    fn from_shape(
        label: &str,
        shape: Shape,
        states: Vec<(u128, StateRow)>,
        transitions: Vec<TransitionCount>,
    ) -> std::result::Result<Pfa, String> {
        let memory = shape.memory;
        let ny = shape.schema.action_count();
        let nx = shape.schema.perception_count();
        for (i, (ctx, row)) in states.iter().enumerate() {
            memory
                .check_context(*ctx)
                .map_err(|e| format!("state {i}: {e}"))?;
            if !memory.is_complete(Context(*ctx)) {
                return Err(format!("state {i}: context {ctx} holds padding"));
            }
            if i > 0 && states[i - 1].0 >= *ctx {
                return Err(format!(
                    "state {i}: contexts not in strictly ascending order"
                ));
            }
            if row.total() == 0 || row.out > row.total() || row.actions[ny..].iter().any(|&c| c > 0)
            {
                return Err(format!(
                    "state {i}: counts {:?} with {} successors (need {ny} actions, a positive \
                     total at least the successors)",
                    &row.actions[..ny],
                    row.out
                ));
            }
        }
        let mut sums = vec![StateRow::default(); states.len()];
        let mut r = 0;
        for (i, &(ctx, a, x, c)) in transitions.iter().enumerate() {
            while r < states.len() && states[r].0 < ctx {
                r += 1;
            }
            if r == states.len() || states[r].0 != ctx {
                return Err(format!("transition {i}: context {ctx} is not a state"));
            }
            // The unknown perception (`|X| + 1`) is a valid successor of a trace that held one.
            if usize::from(a) >= ny || x > nx + 1 || x == nx || c == 0 {
                return Err(format!(
                    "transition {i}: action {a} (0..{}), next perception {x} (0..{}, or the \
                     unknown {}), count {c} (positive)",
                    ny - 1,
                    nx - 1,
                    nx + 1
                ));
            }
            let prev = i.checked_sub(1).map(|p| transitions[p]);
            if prev.is_some_and(|(pq, pa, px, _)| (pq, pa, px) >= (ctx, a, x)) {
                return Err(format!("transition {i}: not in strictly ascending order"));
            }
            sums[r].actions[usize::from(a)] += c;
            sums[r].out += c;
        }
        for (r, (ctx, row)) in states.iter().enumerate() {
            let s = &sums[r];
            if s.out != row.out || (0..ny).any(|a| s.actions[a] > row.actions[a]) {
                return Err(format!(
                    "state {ctx}: transitions {:?} (total {}) disagree with its counts {:?} \
                     ({} with a successor)",
                    &s.actions[..ny],
                    s.out,
                    &row.actions[..ny],
                    row.out
                ));
            }
        }
        if states
            .iter()
            .any(|s| s.1.actions.iter().any(|&c| c > u64::from(u32::MAX)))
        {
            return Err(
                "a state count exceeds 2^32 - 1 (traces of more than 4 billion \
                        observations are not supported)"
                    .into(),
            );
        }
        let labels = Labels::of(memory);
        let bits = memory.context_bits().min(64);
        let mut runs: Vec<(u128, u32)> = Vec::with_capacity(transitions.len() + states.len());
        let mut t = transitions.iter().peekable();
        for (r, &(ctx, row)) in states.iter().enumerate() {
            let h = mix(memory.key(Context(ctx)), bits);
            for a in 0..ny {
                while let Some(&(_, _, x, c)) =
                    t.next_if(|tr| tr.0 == ctx && usize::from(tr.1) == a)
                {
                    runs.push((
                        u128::pack(h, labels.label(a, u64::from(x)), labels.bits),
                        c as u32,
                    ));
                }
                let ends = row.actions[a] - sums[r].actions[a];
                if ends > 0 {
                    runs.push((
                        u128::pack(h, labels.label(a, labels.end), labels.bits),
                        ends as u32,
                    ));
                }
            }
        }
        runs.sort_unstable_by_key(|p| p.0);
        let store = store_of_runs(labels, bits, runs)?;
        let contexts = if memory.is_hashed() {
            let mut by_key: Vec<(u64, u128)> = states
                .iter()
                .map(|s| (memory.key(Context(s.0)), s.0))
                .collect();
            by_key.sort_unstable();
            if by_key.windows(2).any(|w| w[0].0 == w[1].0) {
                return Err("two states share a 64-bit key".into());
            }
            (0..store.len())
                .map(|r| {
                    let k = store.key(r);
                    by_key[by_key
                        .binary_search_by_key(&k, |p| p.0)
                        .expect("every row is a state")]
                    .1
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(Pfa::from_store(label, shape, store, contexts))
    }

    /// A PFA over a checked store of counts.
    fn from_store(label: &str, shape: Shape, store: Store, contexts: Vec<u128>) -> Pfa {
        let memory = shape.memory;
        let q = state_count(memory, shape.sigma);
        let mut total = 0u64;
        for r in 0..store.len() {
            store.for_row(r, |_, c| total += u64::from(c));
        }
        let mut pfa = Pfa {
            label: label.to_owned(),
            memory,
            schema: shape.schema,
            alphabet: shape.alphabet,
            sigma: shape.sigma,
            labels: Labels::of(memory),
            store,
            contexts,
            total,
            q,
            q_sigma: q * f64::from(shape.sigma),
            dense: None,
        };
        pfa.dense = DenseLayout::new(memory).map(|layout| pfa.dense_table(layout));
        pfa
    }

    /// The counts of row `r` of the store.
    fn state_row(&self, r: usize) -> StateRow {
        let mut row = StateRow::default();
        let labels = self.labels;
        self.store.for_row(r, |l, c| {
            row.actions[labels.action(l)] += u64::from(c);
            if !labels.is_end(l) {
                row.out += u64::from(c);
            }
        });
        row
    }

    /// The full context of row `r`.
    fn row_context(&self, r: usize) -> u128 {
        if self.memory.is_hashed() {
            self.contexts[r]
        } else {
            u128::from(self.store.key(r))
        }
    }

    /// `(context, row)` in context order.
    fn sorted_rows(&self) -> Vec<(u128, usize)> {
        let mut v: Vec<(u128, usize)> = (0..self.store.len())
            .map(|r| (self.row_context(r), r))
            .collect();
        v.sort_unstable_by_key(|p| p.0);
        v
    }

    /// The store row of a context: its key's row, and for a hashed memory only if the row is that
    /// context's (a context sharing the key of another is unseen).
    #[inline]
    fn find(&self, ctx: Context) -> Option<usize> {
        let r = self.store.find(self.memory.key(ctx))?;
        (!self.memory.is_hashed() || self.contexts[r] == ctx.0).then_some(r)
    }

    /// `ln(#out q + |Q| |Sigma|)` of row `r`.
    #[inline]
    fn log_denom(&self, r: usize) -> f64 {
        (self.state_row(r).out as f64 + self.q_sigma).ln()
    }

    fn dense_table(&self, layout: DenseLayout) -> DenseTable {
        let (nx, row) = (layout.nx, layout.row_len());
        let mut log_phi = vec![-self.q_sigma.ln(); layout.size() * row];
        for r in 0..self.store.len() {
            let Some(index) = layout.index_of(self.memory, Context(self.row_context(r))) else {
                continue;
            };
            let base = index * row;
            let d = self.log_denom(r);
            for a in 0..layout.ny {
                for x in 0..nx {
                    let c = self.store.count(r, self.labels.label(a, x as u64));
                    log_phi[base + a * nx + x] = (f64::from(c) + 1.0).ln() - d;
                }
            }
        }
        DenseTable { layout, log_phi }
    }

    /// The counts, sorted as [`Pfa::from_sorted`] takes them.
    pub(crate) fn sorted_counts(&self) -> Counts {
        let order = self.sorted_rows();
        let states = order.iter().map(|&(k, r)| (k, self.state_row(r))).collect();
        let labels = self.labels;
        // Labels ascend within a row, so (q, a, x') order follows.
        let mut transitions = Vec::new();
        for &(k, r) in &order {
            self.store.for_row(r, |l, c| {
                if !labels.is_end(l) {
                    transitions.push((
                        k,
                        labels.action(l) as u8,
                        labels.next(l) as u32,
                        u64::from(c),
                    ));
                }
            });
        }
        (states, transitions)
    }

    /// The alphabet setting: 5 (every action) or 4 (the thesis's moves).
    pub fn alphabet(&self) -> u8 {
        self.alphabet
    }

    /// `|Sigma|`: the schema's `|Y|`, or 4 under the thesis's alphabet.
    pub fn sigma(&self) -> u8 {
        self.sigma
    }

    /// `|Q| = |X|^k |Sigma|^j` with this automaton's alphabet (Model 3: 1280, or 1024 with 4).
    pub fn state_count(&self) -> f64 {
        self.q
    }

    /// The schema's `|Y|`, read without cloning the schema's `Arc` (an agent asks every step).
    pub fn action_count(&self) -> usize {
        self.schema.action_count()
    }

    pub fn params(&self) -> PfaParams {
        PfaParams {
            memory: self.memory,
            alphabet: self.alphabet,
        }
    }

    /// `m`, the sum of `#q` over all states.
    pub fn total_count(&self) -> u64 {
        self.total
    }

    /// Number of states seen in training.
    pub fn seen_states(&self) -> usize {
        self.store.len()
    }

    /// The seen states and their counts, in ascending context order.
    pub fn states(&self) -> impl Iterator<Item = (Context, StateRow)> + '_ {
        self.sorted_rows()
            .into_iter()
            .map(|(k, r)| (Context(k), self.state_row(r)))
    }

    /// `#(q, a)` per action (the schema's `|Y|`, zeros after) and `#q` (zeros for an unseen or
    /// incomplete context).
    pub fn action_counts(&self, ctx: Context) -> ([u64; MAX_ACTIONS], u64) {
        let mut counts = [0; MAX_ACTIONS];
        let n = self.add_action_counts(ctx, &mut counts);
        (counts, n)
    }

    /// Adds `#(q, a)` to `counts[a]` for each action `a` below `counts.len()` and returns `#q`
    /// ([`Pfa::action_counts`] in the caller's array: a raw clone asks every step, and the copies
    /// of a returned array cost more than the counting).
    #[inline]
    pub fn add_action_counts(&self, ctx: Context, counts: &mut [u64]) -> u64 {
        let Some(r) = self.find(ctx) else {
            return 0;
        };
        let labels = self.labels;
        let mut n = 0;
        self.store.for_row(r, |l, c| {
            if let Some(k) = counts.get_mut(labels.action(l)) {
                *k += u64::from(c);
            }
            n += u64::from(c);
        });
        n
    }

    /// `#(q, a, q')` for the successor reached with `a` and next perception `x`.
    pub fn transition_count(&self, ctx: Context, a: Action, x: Perception) -> u64 {
        if a.index() >= self.schema.action_count() || x.code() >= self.labels.end as u32 + 2 {
            return 0;
        }
        self.find(ctx).map_or(0, |r| {
            u64::from(
                self.store
                    .count(r, self.labels.label(a.index(), u64::from(x.code()))),
            )
        })
    }

    /// `sum_x' #(q, a, x')` per action: the occurrences of `(q, a)` with a successor.
    pub fn out_counts(&self, ctx: Context) -> [u64; MAX_ACTIONS] {
        let mut out = [0; MAX_ACTIONS];
        if let Some(r) = self.find(ctx) {
            let labels = self.labels;
            self.store.for_row(r, |l, c| {
                if !labels.is_end(l) {
                    out[labels.action(l)] += u64::from(c);
                }
            });
        }
        out
    }

    /// The transitions seen from a state: `(a, x', #(q, a, q'))`, ascending.
    pub fn seen_transitions(&self, ctx: Context) -> Vec<(Action, Perception, u64)> {
        let mut v = Vec::new();
        if let Some(r) = self.find(ctx) {
            let labels = self.labels;
            self.store.for_row(r, |l, c| {
                if !labels.is_end(l) {
                    v.push((
                        Action::new(labels.action(l) as u8),
                        Perception::new(labels.next(l) as u32),
                        u64::from(c),
                    ));
                }
            });
        }
        v
    }

    /// `iota(q)` (Laplace smoothed).
    pub fn iota(&self, ctx: Context) -> f64 {
        (self.action_counts(ctx).1 as f64 + 1.0) / (self.total as f64 + self.q)
    }

    /// `phi(q, a, q')` for the `q'` that `a` and the next perception `x` lead to.
    pub fn phi(&self, ctx: Context, a: Action, x: Perception) -> f64 {
        (self.transition_count(ctx, a, x) as f64 + 1.0) / self.phi_denominator(ctx)
    }

    /// `phi(q, a, q')` of any `(a, q')` never seen after `q`, in particular of every successor that
    /// cannot follow `q`.
    pub fn unseen_phi(&self, ctx: Context) -> f64 {
        1.0 / self.phi_denominator(ctx)
    }

    fn phi_denominator(&self, ctx: Context) -> f64 {
        self.find(ctx).map_or(0, |r| self.state_row(r).out) as f64 + self.q_sigma
    }

    /// `log phi(q, a, q')` from the store row of `q` (`usize::MAX`: unseen) and the label of
    /// `(a, x')`.
    #[inline]
    fn log_phi_row<L: Label>(&self, store: &SparseCounts<L>, r: usize, want: u64) -> f64 {
        if r == usize::MAX {
            return -self.q_sigma.ln();
        }
        let (mut c, mut out) = (0u32, 0u64);
        for (l, n) in store.row(r) {
            if l == want {
                c = n;
            }
            if !self.labels.is_end(l) {
                out += u64::from(n);
            }
        }
        (f64::from(c) + 1.0).ln() - (out as f64 + self.q_sigma).ln()
    }

    /// Calls `f(t, factor)` for the factors of Equation (2) along a trace, in order: `log iota(q_t0)`
    /// at `t = t0`, then `log phi(q_{t-1}, y_{t-1}, q_t)` at each `t > t0` (nothing for a trace
    /// without a state). A pass may start again: `f` then sees `t0` again and every step after it
    /// (the dense table's walk stopped at an unknown perception, and the store, which takes it,
    /// answers the whole trace). Restarting is cheaper than checking every perception first, a
    /// pass over the trace as long as the walk.
    fn for_each_factor(&self, obs: &[Observation], mut f: impl FnMut(usize, f64)) {
        let m = obs.len();
        let t0 = self.memory.first_complete_step();
        if m < t0 + 1 {
            return;
        }
        let iota = self.iota(first_context(self.memory, obs)).ln();
        f(t0, iota);
        if let Some(DenseTable { layout, log_phi }) = &self.dense {
            if layout
                .walk(self.memory, obs, |t, cell| f(t, log_phi[cell]))
                .is_some()
            {
                return;
            }
            f(t0, iota);
        }
        with_store!(&self.store, s => self.sparse_factors(s, obs, f))
    }

    /// The `phi` factors of [`Pfa::for_each_factor`] from the store.
    fn sparse_factors<L: Label>(
        &self,
        store: &SparseCounts<L>,
        obs: &[Observation],
        mut f: impl FnMut(usize, f64),
    ) {
        let m = obs.len();
        let t0 = self.memory.first_complete_step();
        let mut w = self.memory.window();
        for o in &obs[..t0] {
            w.push_perception(o.perception);
            w.push_action(o.action);
        }
        w.push_perception(obs[t0].perception);
        // Each lookup is a chain of cache misses on a large store: a block of steps looks up
        // together (see `SparseCounts::find_many`) so that the misses overlap.
        let mut ctx = self.memory.context(&w);
        let mut states = [0u64; FIND_BLOCK];
        let mut contexts = [0u128; FIND_BLOCK];
        let mut wanted = [0u64; FIND_BLOCK];
        let mut rows = [0usize; FIND_BLOCK];
        let hashed = self.memory.is_hashed();
        let mut t = t0;
        while t + 1 < m {
            let n = (m - 1 - t).min(FIND_BLOCK);
            for s in 0..n {
                let y = obs[t + s].action;
                let x1 = obs[t + s + 1].perception;
                states[s] = self.memory.key(ctx);
                contexts[s] = ctx.0;
                wanted[s] = self.labels.label(y.index(), u64::from(x1.code()));
                w.push_action(y);
                w.push_perception(x1);
                ctx = self.memory.context(&w);
            }
            store.find_many(&states[..n], &mut rows[..n]);
            for s in 0..n {
                if hashed && rows[s] != usize::MAX && self.contexts[rows[s]] != contexts[s] {
                    rows[s] = usize::MAX;
                }
            }
            for &r in rows[..n].iter().filter(|&&r| r != usize::MAX) {
                store.prefetch_row(r);
            }
            for s in 0..n {
                f(t + s + 1, self.log_phi_row(store, rows[s], wanted[s]));
            }
            t += n;
        }
    }

    /// An estimate of the heap memory the model holds.
    pub fn heap_bytes(&self) -> usize {
        self.label.capacity()
            + self.store.heap_bytes()
            + self.contexts.capacity() * 16
            + self.dense.as_ref().map_or(0, |d| d.log_phi.capacity() * 8)
    }
}

impl Policy for Pfa {
    fn label(&self) -> &str {
        &self.label
    }

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    fn distribution(&self, ctx: Context) -> ActionDist {
        let ny = self.schema.action_count();
        let (counts, n) = self.action_counts(ctx);
        let denom = n as f64 + self.q_sigma;
        let mut d = [0.0; MAX_ACTIONS];
        for (p, &c) in d.iter_mut().zip(&counts[..ny]) {
            *p = (c as f64 + self.q) / denom;
        }
        let sum: f64 = d.iter().sum();
        for p in &mut d {
            *p /= sum;
        }
        dist_of(&d[..ny])
    }

    fn is_stochastic(&self) -> bool {
        true
    }

    fn schema(&self) -> Arc<Schema> {
        Arc::clone(&self.schema)
    }
}

impl Pfa {
    /// The score of `trace`, handing each step's factor to `visit` as it goes (the factors of
    /// [`SequenceModel::step_log_probs`]).
    fn score_visiting(&self, trace: &Trace, mut visit: impl FnMut(usize, f64)) -> Score {
        let m = trace.len();
        let t0 = self.memory.first_complete_step();
        // The dense path adds the transitions up on their own before adding them to `log iota`,
        // the sparse one adds each to the running total: kept so that scores stay bit for bit.
        let dense = self.dense.is_some();
        let (mut log_prob, mut transitions) = (0.0, 0.0);
        self.for_each_factor(&trace.observations, |t, v| {
            visit(t, v);
            if t == t0 {
                // The start of a pass (see `for_each_factor`: it may start again).
                (log_prob, transitions) = (v, 0.0);
            } else if dense {
                transitions += v;
            } else {
                log_prob += v;
            }
        });
        if dense {
            log_prob += transitions;
        }
        Score {
            log_prob,
            observations: m,
            transitions: m.saturating_sub(t0 + 1),
        }
    }
}

impl SequenceModel for Pfa {
    fn score(&self, trace: &Trace) -> Score {
        self.score_visiting(trace, |_, _| {})
    }

    /// Step `t0` carries `log iota(q_{t0})`; step `t + 1` carries `log phi(q_t, y_t, q_{t+1})`, the
    /// factor that observing `x_{t+1}` completes; steps before `t0` carry 0.
    fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
        self.score_and_steps(trace).1
    }

    fn score_and_steps(&self, trace: &Trace) -> (Score, Vec<f64>) {
        let mut out = vec![0.0; trace.len()];
        let score = self.score_visiting(trace, |t, v| out[t] = v);
        (score, out)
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

    fn o(x: u8, y: Action) -> Observation {
        Observation::new(Perception::from_code(x).unwrap(), y)
    }

    fn trace(obs: &[(u8, Action)]) -> Trace {
        Trace {
            observations: obs.iter().map(|&(x, y)| o(x, y)).collect(),
            ..Trace::default()
        }
    }

    const D: Action = Action::DOWN;

    const L: Action = Action::LEFT;

    const U: Action = Action::UP;

    /// Training trace (perception code, action), t = 0..5:
    ///   (1,U) (1,U) (2,D) (1,U) (2,D) (1,L)
    /// Test trace, t = 0..4:
    ///   (1,U) (2,D) (1,U) (1,L) (2,D)
    fn train() -> Trace {
        trace(&[(1, U), (1, U), (2, D), (1, U), (2, D), (1, L)])
    }
    fn test_trace() -> Trace {
        trace(&[(1, U), (2, D), (1, U), (1, L), (2, D)])
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    #[test]
    fn model1_by_hand() {
        let pfa = PfaParams::new(MemoryModel::MODEL1)
            .fit(&[train()], "t")
            .unwrap();
        // States are x_t. Training: #1 = 4 (t=0,1,3,5), #2 = 2 (t=2,4); m = 6; |Q| = 16.
        // #out 1 = 3 (t=5 has no successor), #out 2 = 2. |Q||Sigma| = 80.
        // Transitions: (1,U,1) t=0; (1,U,2) t=1,3 -> 2; (2,D,1) t=2,4 -> 2.
        // Test path q = 1,2,1,1,2; scored steps t=0..3:
        //   iota(1) = (4+1)/(6+16) = 5/22
        //   phi(1,U,2) = (2+1)/(3+80) = 3/83     (t=0)
        //   phi(2,D,1) = (2+1)/(2+80) = 3/82     (t=1)
        //   phi(1,U,1) = (1+1)/(3+80) = 2/83     (t=2)
        //   phi(1,L,2) = (0+1)/(3+80) = 1/83     (t=3)
        let expected = (5.0f64 / 22.0).ln()
            + (3.0f64 / 83.0).ln()
            + (3.0f64 / 82.0).ln()
            + (2.0f64 / 83.0).ln()
            + (1.0f64 / 83.0).ln();
        let s = pfa.score(&test_trace());
        assert_eq!(s.observations, 5);
        close(s.log_prob, expected);
        // P(a|q=1) = (#(1,a) + 16)/(4 + 80): U has 3, L has 1, others 0.
        let d = pfa.distribution(MemoryModel::MODEL1.context(&window(&[1])));
        close(d[0], 19.0 / 84.0);
        close(d[2], 17.0 / 84.0);
        close(d[1], 16.0 / 84.0);
        assert_eq!(
            pfa.action_counts(MemoryModel::MODEL1.context(&window(&[1]))),
            (
                crate::agents::dist_of(&[3.0, 0.0, 1.0, 0.0, 0.0]).map(|c| c as u64),
                4
            )
        );
    }

    fn window(xs: &[u8]) -> ContextWindow {
        let mut w = ContextWindow::new();
        for &x in xs {
            w.push_perception(Perception::from_code(x).unwrap());
        }
        w
    }

    #[test]
    fn model2_by_hand() {
        let pfa = PfaParams::new(MemoryModel::MODEL2)
            .fit(&[train()], "t")
            .unwrap();
        // States (x_{t-1}, x_t) for t = 1..5: (1,1) (1,2) (2,1) (1,2) (2,1); m = 5; |Q| = 256.
        // #(1,1) = 1, #(1,2) = 2, #(2,1) = 2; #out: (1,1) 1, (1,2) 2, (2,1) 1 (t=5 is last).
        // |Q||Sigma| = 1280. Transitions (q, a, x'): ((1,1),U,2) 1; ((1,2),D,1) 2; ((2,1),U,2) 1.
        // Test states for t = 1..4: (1,2) (2,1) (1,1) (1,2); scored steps t = 1..3:
        //   iota((1,2)) = (2+1)/(5+256) = 3/261
        //   phi((1,2),D,1) = (2+1)/(2+1280) = 3/1282   (t=1)
        //   phi((2,1),U,1) = (0+1)/(1+1280) = 1/1281   (t=2, seen only with x'=2)
        //   phi((1,1),L,2) = (0+1)/(1+1280) = 1/1281   (t=3)
        let expected = (3.0f64 / 261.0).ln()
            + (3.0f64 / 1282.0).ln()
            + (1.0f64 / 1281.0).ln()
            + (1.0f64 / 1281.0).ln();
        let s = pfa.score(&test_trace());
        close(s.log_prob, expected);
        assert_eq!(s.observations, 5);
    }

    #[test]
    fn model3_by_hand() {
        let pfa = PfaParams::new(MemoryModel::MODEL3)
            .fit(&[train()], "t")
            .unwrap();
        // States (x_{t-1}, y_{t-1}, x_t) for t = 1..5:
        //   (1,U,1) (1,U,2) (2,D,1) (1,U,2) (2,D,1); m = 5; |Q| = 1280; |Q||Sigma| = 6400.
        // #(1,U,1) = 1 (out 1), #(1,U,2) = 2 (out 2), #(2,D,1) = 2 (out 1).
        // Transitions: ((1,U,1),U,2) 1; ((1,U,2),D,1) 2; ((2,D,1),U,2) 1.
        // Test states for t = 1..4: (1,U,2) (2,D,1) (1,U,1) (1,U,2); scored steps t = 1..3:
        //   iota((1,U,2)) = (2+1)/(5+1280) = 3/1285
        //   phi((1,U,2),D,1) = (2+1)/(2+6400) = 3/6402
        //   phi((2,D,1),U,1) = (0+1)/(1+6400) = 1/6401
        //   phi((1,U,1),L,2) = (0+1)/(1+6400) = 1/6401
        let expected = (3.0f64 / 1285.0).ln()
            + (3.0f64 / 6402.0).ln()
            + (1.0f64 / 6401.0).ln()
            + (1.0f64 / 6401.0).ln();
        let s = pfa.score(&test_trace());
        close(s.log_prob, expected);
        // With |Sigma| = 4: |Q| = 16*4*16 = 1024 and |Q||Sigma| = 4096.
        let pfa4 = PfaParams::new(MemoryModel::MODEL3)
            .with_alphabet(4)
            .unwrap()
            .fit(&[train()], "t")
            .unwrap();
        let expected4 = (3.0f64 / 1029.0).ln()
            + (3.0f64 / 4098.0).ln()
            + (1.0f64 / 4097.0).ln()
            + (1.0f64 / 4097.0).ln();
        close(pfa4.score(&test_trace()).log_prob, expected4);
    }

    #[test]
    fn short_traces_have_no_state() {
        let pfa = PfaParams::new(MemoryModel::MODEL3)
            .fit(&[train()], "t")
            .unwrap();
        let one = trace(&[(1, U)]);
        assert_eq!(
            pfa.score(&one),
            Score {
                log_prob: 0.0,
                observations: 1,
                transitions: 0,
            }
        );
        // Two observations: one state, only iota: iota((1,U,2)) = 3/1285.
        let two = trace(&[(1, U), (2, D)]);
        close(pfa.score(&two).log_prob, (3.0f64 / 1285.0).ln());
        assert!(
            PfaParams::new(MemoryModel::MODEL3)
                .fit(&[one], "t")
                .is_err()
        );
        assert!(
            PfaParams::new(MemoryModel::MODEL1)
                .with_alphabet(3)
                .is_err()
        );
    }

    #[test]
    fn an_unknown_perception_leaves_the_dense_count_for_the_sparse_one() {
        let m = MemoryModel::MODEL2;
        let layout = DenseLayout::new(m).unwrap();
        let known = trace(&[(1, U), (2, D), (1, U), (2, L)]);
        let mut unknown = known.clone();
        unknown.observations[2].perception = Perception::new(m.coding().unknown_perception());
        assert!(count_dense(layout, m, std::slice::from_ref(&known)).is_some());
        assert!(count_dense(layout, m, &[known.clone(), unknown.clone()]).is_none());
        // Trained through the sparse store instead, with the counts of both traces.
        let pfa = PfaParams::new(m).fit(&[known, unknown], "t").unwrap();
        let (states, _) = pfa.sorted_counts();
        let steps: u64 = states.iter().map(|(_, r)| r.total()).sum();
        assert_eq!(steps, 2 * 3);
    }

    #[test]
    fn a_scored_unknown_perception_restarts_the_pass_and_counts_each_factor_once() {
        let m = MemoryModel::MODEL1;
        let train = trace(&[(1, U), (2, D), (1, U), (2, L), (1, U), (2, D)]);
        let pfa = PfaParams::new(m)
            .fit(std::slice::from_ref(&train), "t")
            .unwrap();
        assert!(pfa.dense.is_some());
        let mut test = train.clone();
        test.observations[3].perception = Perception::new(m.coding().unknown_perception());
        let (score, steps) = pfa.score_and_steps(&test);
        // The dense walk stops at step 3 and the store answers the whole trace again: the score is
        // `log iota` plus each factor once, added as the dense path adds them.
        let transitions: f64 = steps[1..].iter().sum();
        assert_eq!(score.log_prob, steps[0] + transitions);
        assert_eq!(score.log_prob, pfa.score(&test).log_prob);
        // The steps before the unknown perception are the dense table's.
        let prefix = trace(&[(1, U), (2, D), (1, U)]);
        assert_eq!(steps[..3], pfa.step_log_probs(&prefix)[..]);
        assert!(steps.iter().all(|v| v.is_finite() && *v <= 0.0));
    }

    #[test]
    fn sparse_path_scores_like_dense_path() {
        // (3,1) has 15 bits in the dense packing, so it takes the hash-map path; compare it with the
        // per-step formula through the public phi/iota.
        let m = MemoryModel::new(3, 1).unwrap();
        let tr = trace(&[
            (1, U),
            (1, U),
            (2, D),
            (1, U),
            (2, D),
            (1, L),
            (1, U),
            (2, D),
        ]);
        let pfa = PfaParams::new(m)
            .fit(std::slice::from_ref(&tr), "t")
            .unwrap();
        assert!(pfa.dense.is_none());
        let obs = &tr.observations;
        let mut w = ContextWindow::new();
        let mut expected = 0.0;
        for t in 0..obs.len() {
            w.push_perception(obs[t].perception);
            if t == m.first_complete_step() {
                expected += pfa.iota(m.context(&w)).ln();
            }
            if t >= m.first_complete_step() && t + 1 < obs.len() {
                expected += pfa
                    .phi(m.context(&w), obs[t].action, obs[t + 1].perception)
                    .ln();
            }
            w.push_action(obs[t].action);
        }
        close(pfa.score(&tr).log_prob, expected);
    }
}
