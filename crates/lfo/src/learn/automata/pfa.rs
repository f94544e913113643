//! The probabilistic finite automaton of the thesis (Sections 2.1, 3.1 and 3.2.1).
//!
//! **States.** The state `q_t` is the context of step `t` under the memory model (Model 1 = `x_t`,
//! Model 2 = `(x_{t-1}, x_t)`, Model 3 = `(x_{t-1}, y_{t-1}, x_t)`, or any `(k, j)`). Only complete
//! contexts are states: steps before [`MemoryModel::first_complete_step`] have no state, as the
//! thesis counts from `i = 2` for Models 2 and 3. `|Q| = 16^k 5^j`.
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
//! - `|Sigma|` is [`PfaParams::alphabet`]: 5 by default (the five actions), 4 as the thesis-compatible
//!   option (its `Sigma` is the actions an agent performs; the thesis's agents never stand, and its
//!   KNIME workflow numbers the actions 1 to 4). The remembered actions of a state range over the
//!   same alphabet, so `|Q| = 16^k |Sigma|^j` (Model 3: 1280 with 5 actions, 1024 with 4). With 4,
//!   `phi` sums to 1 only when no `stand` was seen. The thesis-compatible setting reproduces the
//!   thesis's constant Walk columns exactly (see the test `thesis_walk_columns`).
//!
//! **Trace probability**, Equation (2) along the state path of Section 3.2.1, in natural log:
//! `log iota(q_{t0}) + sum_{t = t0}^{m-2} log phi(q_t, y_t, q_{t+1})`, `t0` the first complete step.
//! The last action `y_{m-1}` has no next state and is not scored, and the observations before `t0`
//! have no state. [`Score::observations`] is the trace length `m`, so that `R = -(1/m) log P`
//! (Equation 6) is computed downstream. A trace shorter than `t0 + 1` has no state at all: its
//! log-probability is 0.
//!
//! **Policy**: the thesis's printed `P(a | q) = (#(q, a) + |Q|) / (#q + |Q| |Sigma|)` (its
//! Equation 5 summed over `q'`), normalised over the five actions (with `|Sigma| = 4` the fifth
//! action gets the same formula before normalising). An incomplete or unseen context has all counts
//! zero, hence the uniform distribution. [`Pfa::action_counts`] gives the raw counts for other
//! readings.
//!
//! **Speed.** For memories of at most 11 bits in a 4-bit-per-perception, 3-bit-per-action packing
//! (Models 1-3 among them), training counts into a dense array and scoring reads a dense table of
//! `log phi` indexed by `(state, a, x')`, rolling the state index with two shifts per step. Larger
//! memories pack each step's `(q, a, x')` into one integer, sort them and count runs into a
//! [`SparseCounts`] (`u32` counts; more than `u32::MAX` observations is an error); scoring looks
//! the states of a block of steps up together, so that their cache misses overlap. One walk
//! (`Pfa::for_each_factor`) yields the factors for both [`SequenceModel::score`] and
//! [`SequenceModel::step_log_probs`].

use super::counts::{FIND_BLOCK, PackedKey, SparseCounts, mix};
use crate::agents::{ActionDist, Context, ContextWindow, MemoryModel, Policy, dist_of};
use crate::error::{Error, Result};
use crate::learn::{Learner, Score, SequenceModel, Structure};
use crate::trace::{Observation, Trace};
use crate::world::{Action, Perception};
use serde::{Deserialize, Serialize};

/// Hyperparameters of a [`Pfa`]: the memory model and `|Sigma|` for smoothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PfaParams {
    memory: MemoryModel,
    alphabet: u8,
}

/// `|Q| = 16^k |Sigma|^j`: the states a memory of `k` perceptions and `j` actions over an alphabet of
/// `|Sigma|` actions can take.
pub fn state_count(memory: MemoryModel, alphabet: u8) -> f64 {
    16f64.powi(i32::from(memory.perceptions()))
        * f64::from(alphabet).powi(i32::from(memory.actions()))
}

impl PfaParams {
    /// A PFA over this memory with `|Sigma| = 5`.
    pub fn new(memory: MemoryModel) -> Self {
        PfaParams {
            memory,
            alphabet: 5,
        }
    }

    /// `|Sigma|` in the smoothing: 5 (all actions) or 4 (the thesis's four moves).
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

/// The counts of one state: `#(q, a)` per action and `#out q`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StateRow {
    pub actions: [u64; 5],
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
pub type TransitionCount = (u64, u8, u8, u64);

/// The label of a `(q, a, x')` count in the store: `a << 5 | x'`, with `x' = END` for an occurrence
/// of `(q, a)` without a successor (the last step of an episode).
#[inline]
fn store_label(a: usize, x: usize) -> u8 {
    (a << 5 | x) as u8
}

const END: usize = 16;
const LABEL_BITS: u32 = 8;

/// A trained PFA.
#[derive(Debug, Clone)]
pub struct Pfa {
    label: String,
    memory: MemoryModel,
    alphabet: u8,
    /// Per state (key: the context), `#(q, a, q')` under [`store_label`] `(a, x')` and the occurrences
    /// of `(q, a)` without a successor under `(a, END)`: `#(q, a)` and `#out q` are sums of a row.
    store: SparseCounts,
    /// `m`: the sum of `#q`.
    total: u64,
    /// `|Q|` and `|Q| |Sigma|` as floats.
    q: f64,
    q_sigma: f64,
    dense: Option<DenseTable>,
}

/// The 4-bit-per-perception, 3-bit-per-action packing of complete contexts for small memories.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DenseLayout {
    k: u8,
    j: u8,
    pbits: u32,
    pmask: usize,
    amask: usize,
}

const DENSE_MAX_BITS: u32 = 11;

impl DenseLayout {
    pub(crate) fn new(memory: MemoryModel) -> Option<DenseLayout> {
        let pbits = 4 * u32::from(memory.perceptions());
        let abits = 3 * u32::from(memory.actions());
        (pbits + abits <= DENSE_MAX_BITS).then_some(DenseLayout {
            k: memory.perceptions(),
            j: memory.actions(),
            pbits,
            pmask: (1 << pbits) - 1,
            amask: (1 << abits) - 1,
        })
    }

    pub(crate) fn size(self) -> usize {
        1 << (self.pbits + 3 * u32::from(self.j))
    }

    /// The dense index of a complete context.
    pub(crate) fn index_of(self, memory: MemoryModel, ctx: Context) -> usize {
        let mut p = 0;
        for i in 0..self.k {
            let x = memory.perception(ctx, i).expect("complete context");
            p |= x.index() << (4 * u32::from(i));
        }
        let mut a = 0;
        for i in 0..self.j {
            let y = memory.action(ctx, i).expect("complete context");
            a |= y.index() << (3 * u32::from(i));
        }
        p | a << self.pbits
    }

    /// The complete context of a dense index, `None` for indices holding an action code above 4.
    pub(crate) fn context_of(self, memory: MemoryModel, index: usize) -> Option<Context> {
        let mut w = ContextWindow::new();
        for i in (0..self.j).rev() {
            let code = (index >> (self.pbits + 3 * u32::from(i))) & 7;
            w.push_action(Action::from_code(code as u8)?);
        }
        for i in (0..self.k).rev() {
            let code = (index >> (4 * u32::from(i))) & 15;
            w.push_perception(Perception::from_code(code as u8).expect("4-bit code"));
        }
        Some(memory.context(&w))
    }

    /// The dense index of the state of step `t0 = first_complete_step` of `obs`.
    fn first_index(self, memory: MemoryModel, obs: &[Observation]) -> usize {
        let t0 = memory.first_complete_step();
        let mut w = ContextWindow::new();
        for o in &obs[..t0] {
            w.push_perception(o.perception);
            w.push_action(o.action);
        }
        w.push_perception(obs[t0].perception);
        self.index_of(memory, memory.context(&w))
    }

    #[inline]
    fn next(self, p: &mut usize, a: &mut usize, y: usize, x1: usize) {
        *p = (*p << 4 | x1) & self.pmask;
        *a = (*a << 3 | y) & self.amask;
    }
}

#[derive(Debug, Clone)]
struct DenseTable {
    layout: DenseLayout,
    /// `log phi` at `index * 80 + a * 16 + x'`.
    log_phi: Vec<f64>,
}

impl Learner for PfaParams {
    type Model = Pfa;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<Pfa> {
        // TODO(issue 9): sized for the traces' schema (`training_schema`).
        let memory = self.memory;
        if memory.context_bits() > 64 {
            return Err(Error::Invalid(format!(
                "the PFA packs a context into at most 64 bits; memory {memory} needs {}",
                memory.context_bits()
            )));
        }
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
        match DenseLayout::new(memory) {
            Some(layout) => {
                let (states, transitions) = count_dense(layout, memory, traces);
                Pfa::from_sorted(label, memory, self.alphabet, states, transitions)
                    .map_err(internal)
            }
            None => {
                let bits = memory.context_bits();
                let store = if bits + LABEL_BITS <= 64 {
                    SparseCounts::from_events(
                        bits,
                        LABEL_BITS,
                        sparse_events::<u64>(memory, traces),
                    )
                } else {
                    SparseCounts::from_events(
                        bits,
                        LABEL_BITS,
                        sparse_events::<u128>(memory, traces),
                    )
                }
                .map_err(internal)?;
                Ok(Pfa::from_store(label, memory, self.alphabet, store))
            }
        }
    }
}

fn count_dense(
    layout: DenseLayout,
    memory: MemoryModel,
    traces: &[Trace],
) -> (Vec<(u64, StateRow)>, Vec<TransitionCount>) {
    let t0 = memory.first_complete_step();
    let n = layout.size();
    let mut trans = vec![0u64; n * 80];
    let mut ends = vec![0u64; n * 5];
    for trace in traces {
        let obs = &trace.observations;
        if obs.len() <= t0 {
            continue;
        }
        let first = layout.first_index(memory, obs);
        let (mut p, mut a) = (first & layout.pmask, first >> layout.pbits);
        for w in obs[t0..].windows(2) {
            let y = w[0].action.index();
            let x1 = w[1].perception.index();
            trans[(p | a << layout.pbits) * 80 + y * 16 + x1] += 1;
            layout.next(&mut p, &mut a, y, x1);
        }
        let y = obs[obs.len() - 1].action.index();
        ends[(p | a << layout.pbits) * 5 + y] += 1;
    }
    let mut found: Vec<(u64, usize)> = Vec::new();
    for s in 0..n {
        let any = trans[s * 80..s * 80 + 80].iter().any(|&c| c > 0)
            || ends[s * 5..s * 5 + 5].iter().any(|&c| c > 0);
        if any {
            let ctx = layout
                .context_of(memory, s)
                .expect("counted index is a context");
            found.push((memory.key(ctx), s));
        }
    }
    found.sort_unstable();
    let mut states = Vec::with_capacity(found.len());
    let mut transitions = Vec::new();
    for (ctx, s) in found {
        let mut row = StateRow::default();
        for y in 0..5 {
            row.actions[y] = ends[s * 5 + y];
            for x in 0..16 {
                let c = trans[s * 80 + y * 16 + x];
                if c > 0 {
                    row.actions[y] += c;
                    row.out += c;
                    transitions.push((ctx, y as u8, x as u8, c));
                }
            }
        }
        states.push((ctx, row));
    }
    (states, transitions)
}

/// One packed `(mix(q_t), y_t, x_{t+1} or END)` per step with a state, to be sorted and counted.
fn sparse_events<K: PackedKey>(memory: MemoryModel, traces: &[Trace]) -> Vec<K> {
    let t0 = memory.first_complete_step();
    let bits = memory.context_bits();
    let n = traces.iter().map(|t| t.len().saturating_sub(t0)).sum();
    let mut keys = Vec::with_capacity(n);
    for trace in traces {
        let obs = &trace.observations;
        let mut w = ContextWindow::new();
        for (t, o) in obs.iter().enumerate() {
            w.push_perception(o.perception);
            if t >= t0 {
                let y = o.action.index();
                let x = obs.get(t + 1).map_or(END, |n| n.perception.index());
                keys.push(K::pack(
                    mix(memory.key(memory.context(&w)), bits),
                    store_label(y, x),
                    LABEL_BITS,
                ));
            }
            w.push_action(o.action);
        }
    }
    keys
}

impl Pfa {
    /// A PFA from its counts, both sorted (states by context, transitions by `(q, a, x')`), checked
    /// for consistency; the error says what is wrong.
    pub(crate) fn from_sorted(
        label: &str,
        memory: MemoryModel,
        alphabet: u8,
        states: Vec<(u64, StateRow)>,
        transitions: Vec<TransitionCount>,
    ) -> std::result::Result<Pfa, String> {
        PfaParams::new(memory)
            .with_alphabet(alphabet)
            .map_err(|e| e.to_string())?;
        for (i, (ctx, row)) in states.iter().enumerate() {
            memory
                .check_context(u128::from(*ctx))
                .map_err(|e| format!("state {i}: {e}"))?;
            if !memory.is_complete(Context(u128::from(*ctx))) {
                return Err(format!("state {i}: context {ctx} holds padding"));
            }
            if i > 0 && states[i - 1].0 >= *ctx {
                return Err(format!(
                    "state {i}: contexts not in strictly ascending order"
                ));
            }
            if row.total() == 0 || row.out > row.total() {
                return Err(format!(
                    "state {i}: counts {:?} with {} successors (need a positive total at least \
                     the successors)",
                    row.actions, row.out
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
            if a >= 5 || x >= 16 || c == 0 {
                return Err(format!(
                    "transition {i}: action {a} (0..4), next perception {x} (0..15), count {c} \
                     (positive)"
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
            if s.out != row.out || (0..5).any(|a| s.actions[a] > row.actions[a]) {
                return Err(format!(
                    "state {ctx}: transitions {:?} (total {}) disagree with its counts {:?} \
                     ({} with a successor)",
                    s.actions, s.out, row.actions, row.out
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
        let bits = memory.context_bits();
        let mut runs: Vec<(u128, u32)> = Vec::with_capacity(transitions.len() + states.len());
        let mut t = transitions.iter().peekable();
        for (r, &(ctx, row)) in states.iter().enumerate() {
            let h = mix(ctx, bits);
            for a in 0..5 {
                while let Some(&(_, _, x, c)) =
                    t.next_if(|tr| tr.0 == ctx && usize::from(tr.1) == a)
                {
                    runs.push((
                        u128::pack(h, store_label(a, usize::from(x)), LABEL_BITS),
                        c as u32,
                    ));
                }
                let ends = row.actions[a] - sums[r].actions[a];
                if ends > 0 {
                    runs.push((u128::pack(h, store_label(a, END), LABEL_BITS), ends as u32));
                }
            }
        }
        runs.sort_unstable_by_key(|p| p.0);
        let store = SparseCounts::from_sorted_runs(bits, LABEL_BITS, runs)?;
        Ok(Pfa::from_store(label, memory, alphabet, store))
    }

    /// A PFA over a checked store of counts.
    fn from_store(label: &str, memory: MemoryModel, alphabet: u8, store: SparseCounts) -> Pfa {
        let q = state_count(memory, alphabet);
        let total = (0..store.len())
            .flat_map(|r| store.row(r))
            .map(|(_, c)| u64::from(c))
            .sum();
        let mut pfa = Pfa {
            label: label.to_owned(),
            memory,
            alphabet,
            store,
            total,
            q,
            q_sigma: q * f64::from(alphabet),
            dense: None,
        };
        pfa.dense = DenseLayout::new(memory).map(|layout| pfa.dense_table(layout));
        pfa
    }

    /// The counts of row `r` of the store.
    fn state_row(&self, r: usize) -> StateRow {
        let mut row = StateRow::default();
        for (l, c) in self.store.row(r) {
            row.actions[usize::from(l >> 5)] += u64::from(c);
            if usize::from(l & 31) != END {
                row.out += u64::from(c);
            }
        }
        row
    }

    /// `ln(#out q + |Q| |Sigma|)` of row `r`.
    #[inline]
    fn log_denom(&self, r: usize) -> f64 {
        (self.state_row(r).out as f64 + self.q_sigma).ln()
    }

    fn dense_table(&self, layout: DenseLayout) -> DenseTable {
        let mut log_phi = vec![-self.q_sigma.ln(); layout.size() * 80];
        for r in 0..self.store.len() {
            let base = layout.index_of(self.memory, Context(u128::from(self.store.key(r)))) * 80;
            let d = self.log_denom(r);
            for a in 0..5 {
                for x in 0..16 {
                    let c = self.store.count(r, store_label(a, x));
                    log_phi[base + a * 16 + x] = (f64::from(c) + 1.0).ln() - d;
                }
            }
        }
        DenseTable { layout, log_phi }
    }

    /// The counts, sorted as [`Pfa::from_sorted`] takes them.
    pub(crate) fn sorted_counts(&self) -> (Vec<(u64, StateRow)>, Vec<TransitionCount>) {
        let order = self.store.sorted_rows();
        let states = order.iter().map(|&(k, r)| (k, self.state_row(r))).collect();
        // Labels ascend within a row, so (q, a, x') order follows.
        let transitions = order
            .iter()
            .flat_map(|&(k, r)| {
                self.store
                    .row(r)
                    .filter(|&(l, _)| usize::from(l & 31) != END)
                    .map(move |(l, c)| (k, l >> 5, l & 31, u64::from(c)))
            })
            .collect();
        (states, transitions)
    }

    pub fn alphabet(&self) -> u8 {
        self.alphabet
    }

    /// `|Q| = 16^k |Sigma|^j` with this automaton's alphabet (Model 3: 1280, or 1024 with 4).
    pub fn state_count(&self) -> f64 {
        self.q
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
        self.store
            .sorted_rows()
            .into_iter()
            .map(|(k, r)| (Context(u128::from(k)), self.state_row(r)))
    }

    /// `#(q, a)` per action and `#q` (zeros for an unseen or incomplete context).
    pub fn action_counts(&self, ctx: Context) -> ([u64; 5], u64) {
        match self.store.find(self.memory.key(ctx)) {
            Some(r) => {
                let row = self.state_row(r);
                (row.actions, row.total())
            }
            None => ([0; 5], 0),
        }
    }

    /// `#(q, a, q')` for the successor reached with `a` and next perception `x`.
    pub fn transition_count(&self, ctx: Context, a: Action, x: Perception) -> u64 {
        self.store.find(self.memory.key(ctx)).map_or(0, |r| {
            u64::from(self.store.count(r, store_label(a.index(), x.index())))
        })
    }

    /// The transitions seen from a state: `(a, x', #(q, a, q'))`.
    pub fn seen_transitions(&self, ctx: Context) -> Vec<(Action, Perception, u64)> {
        let mut v = Vec::new();
        for a in Action::GRID {
            for x in 0..16 {
                let x = Perception::from_code(x).expect("code below 16");
                let c = self.transition_count(ctx, a, x);
                if c > 0 {
                    v.push((a, x, c));
                }
            }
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
        self.store
            .find(self.memory.key(ctx))
            .map_or(0, |r| self.state_row(r).out) as f64
            + self.q_sigma
    }

    /// `log phi(q, a, q')` from the store row of `q` (`usize::MAX`: unseen) and the label of
    /// `(a, x')`.
    #[inline]
    fn log_phi_row(&self, r: usize, want: u8) -> f64 {
        if r == usize::MAX {
            return -self.q_sigma.ln();
        }
        let (mut c, mut out) = (0u32, 0u64);
        for (l, n) in self.store.row(r) {
            if l == want {
                c = n;
            }
            if usize::from(l & 31) != END {
                out += u64::from(n);
            }
        }
        (f64::from(c) + 1.0).ln() - (out as f64 + self.q_sigma).ln()
    }

    /// Calls `f(t, factor)` for the factors of Equation (2) along a trace, in order: `log iota(q_t0)`
    /// at `t = t0`, then `log phi(q_{t-1}, y_{t-1}, q_t)` at each `t > t0` (nothing for a trace
    /// without a state).
    fn for_each_factor(&self, obs: &[Observation], mut f: impl FnMut(usize, f64)) {
        let m = obs.len();
        let t0 = self.memory.first_complete_step();
        if m < t0 + 1 {
            return;
        }
        let mut w = ContextWindow::new();
        for o in &obs[..t0] {
            w.push_perception(o.perception);
            w.push_action(o.action);
        }
        w.push_perception(obs[t0].perception);
        let first = self.memory.context(&w);
        f(t0, self.iota(first).ln());
        if let Some(DenseTable { layout, log_phi }) = &self.dense {
            let layout = *layout;
            let s0 = layout.index_of(self.memory, first);
            let (mut p, mut a) = (s0 & layout.pmask, s0 >> layout.pbits);
            for (t, pair) in obs[t0..].windows(2).enumerate() {
                let y = pair[0].action.index();
                let x1 = pair[1].perception.index();
                f(
                    t0 + t + 1,
                    log_phi[(p | a << layout.pbits) * 80 + y * 16 + x1],
                );
                layout.next(&mut p, &mut a, y, x1);
            }
            return;
        }
        // Each lookup is a chain of cache misses on a large store: a block of steps looks up
        // together (see `SparseCounts::find_many`) so that the misses overlap.
        let mut ctx = first;
        let mut states = [0u64; FIND_BLOCK];
        let mut wanted = [0u8; FIND_BLOCK];
        let mut rows = [0usize; FIND_BLOCK];
        let mut t = t0;
        while t + 1 < m {
            let n = (m - 1 - t).min(FIND_BLOCK);
            for s in 0..n {
                let y = obs[t + s].action;
                let x1 = obs[t + s + 1].perception;
                states[s] = self.memory.key(ctx);
                wanted[s] = store_label(y.index(), x1.index());
                w.push_action(y);
                w.push_perception(x1);
                ctx = self.memory.context(&w);
            }
            self.store.find_many(&states[..n], &mut rows[..n]);
            for &r in rows[..n].iter().filter(|&&r| r != usize::MAX) {
                self.store.prefetch_row(r);
            }
            for s in 0..n {
                f(t + s + 1, self.log_phi_row(rows[s], wanted[s]));
            }
            t += n;
        }
    }

    /// An estimate of the heap memory the model holds.
    pub fn heap_bytes(&self) -> usize {
        self.label.capacity()
            + self.store.heap_bytes()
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
        let (counts, n) = self.action_counts(ctx);
        let denom = n as f64 + self.q_sigma;
        let mut d = counts.map(|c| (c as f64 + self.q) / denom);
        let sum: f64 = d.iter().sum();
        for p in &mut d {
            *p /= sum;
        }
        dist_of(&d)
    }

    fn is_stochastic(&self) -> bool {
        true
    }
}

impl SequenceModel for Pfa {
    fn score(&self, trace: &Trace) -> Score {
        let m = trace.len();
        let t0 = self.memory.first_complete_step();
        // The dense path adds the transitions up on their own before adding them to `log iota`,
        // the sparse one adds each to the running total: kept so that scores stay bit for bit.
        let dense = self.dense.is_some();
        let (mut log_prob, mut transitions) = (0.0, 0.0);
        self.for_each_factor(&trace.observations, |t, v| {
            if t == t0 {
                log_prob = v;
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

    /// Step `t0` carries `log iota(q_{t0})`; step `t + 1` carries `log phi(q_t, y_t, q_{t+1})`, the
    /// factor that observing `x_{t+1}` completes; steps before `t0` carry 0.
    fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
        let mut out = vec![0.0; trace.len()];
        self.for_each_factor(&trace.observations, |t, v| out[t] = v);
        out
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
            ([3, 0, 1, 0, 0], 4)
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
