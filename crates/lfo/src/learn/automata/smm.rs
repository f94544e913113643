//! A stochastic Mealy machine learned by state merging (IOAlergia / FlexFringe family).
//!
//! The machine reads a perception `x` (input), emits an action `y` (output) with probability
//! `P(y | s, x)`, and moves to `delta(s, x, y)`: for a behaviour whose internal state follows from
//! what it saw and did (ZigZag's side, a wall follower's heading) the state is recovered from the
//! observed pairs, so a trace's likelihood is one pass with no sum over hidden paths.
//!
//! **Why a tree of windows.** IOAlergia builds a prefix tree of many short runs from one start
//! state. We have a few long traces (six of 1500 observations per strategy): a tree of each whole
//! trace has a count of one at almost every node, and no test can tell anything apart. Instead
//! every position starts a window of at most `depth` pairs and all windows are counted in one tree
//! ([`merge`]) whose root is the *stationary start*: "somewhere in a trace, nothing known yet".
//! A node then holds the statistics of "the last pairs were `w`", with counts in the thousands near
//! the root; merging folds equal futures into loops (sweeping down, then down again, is the same
//! state), and a loop remembers a mode for as long as the mode lasts, beyond `depth`. Folding the
//! whole trace with union-find from one start was the alternative; it has the one-count problem.
//!
//! **Compatibility and small counts**: a likelihood-ratio (G) test summed over the two subtrees,
//! actions rarer than `symbol_count` pooled, rows of fewer than `min_count` observations untested,
//! nodes reached by fewer than `min_count` windows not made, and a stratified (Cochran-Mantel-
//! Haenszel) test that adds up a consistent shift spread thinly over many rows (see [`merge`]).
//! A blue node goes to the compatible red node of least evidence against the merge, its red parent
//! first on ties.
//!
//! **Known limit.** The evidence for a rare transition (a mode flip that shows only at the next
//! rare event) lies deeper than the pruned tree reaches, so such a flip is often not learned;
//! the machine still tells the mode from its random twin when it re-learns the mode at each
//! showing. On fresh maps the thesis's ZigZag and Crash are recognised no better than by the
//! transducer (the machine meets `(state, perception)` pairs it never saw, and falls back).
//!
//! **Probabilities.** The windows count one observation in up to `depth` nodes, which is fine for
//! telling futures apart but not for a likelihood. So once the structure is fixed, each training
//! trace is followed through it from the start state (exactly as scoring does, re-synchronising
//! included), and the counts `C(s, x, y)` are those visits: every observation counted once.
//! `P(y | s, x)` is Witten-Bell interpolation with the context model (the
//! [`Transducer`](super::transducer::Transducer) at the run's memory, trained on the same traces):
//! `P(y | s, x) = (C(s, x, y) + T(s, x) P_ctx(y | c)) / (C(s, x) + T(s, x))`, `T(s, x)` the number
//! of distinct actions seen in `(s, x)`; a `(s, x)` never seen is `P_ctx(y | c)` itself, not
//! uniform. Each row sums to one because the context model's does, and every probability is
//! positive.
//!
//! **Unknown transitions.** When `delta(s, x, y)` is undefined (a pair never followed by a state of
//! its own from `s`), the machine re-synchronises at the stationary start: the next state is
//! `delta(start, x, y)`, or the start itself if that is undefined too. Scoring, acting and the
//! training counts all use this one rule (`Smm::advance`).
//!
//! **Any schema.** The machine's columns are the `(x, y)` pairs the training traces hold
//! ([`pairs`]), so its tables grow with the data, not with `|X| |Y|`. A pair or perception with no
//! column (unseen in training, or the schema's unknown perception) is a missing transition and a
//! never-seen `(s, x)`: the context model's distribution, then the start. In training, an
//! observation of the unknown perception ends the windows of the tree like a trace's end: the
//! machine knows nothing of where it leads, and scoring re-starts there too.
//!
//! **Model file** (`kind = "smm"`): `params` the four settings; `counts` the number of states,
//! `rows` `[s, x, [C(s, x, y) per action], [delta(s, x, y) per action or null]]` ascending by
//! `(s, x)`, `|Y|` entries each, and `contexts` the context model's counts as in a transducer's
//! file. Loading checks the settings, the order, every perception code against the schema, every
//! state index and the contexts, naming the file and the row.

mod merge;
mod pairs;

use self::merge::{MergeSettings, NONE, Symbol};
use self::pairs::{NO_PAIR, Pairs};
use super::transducer::{Smoothing, Transducer, TransducerParams};
use crate::agents::{ActionDist, Behaviour, ContextWindow, MemoryModel, Policy, Strategy, sample};
use crate::error::{Error, Result};
use crate::learn::model_file::StoredModel;
use crate::learn::{
    Learner, Score, SequenceModel, StepFactors, Structure, Tabulated, log_probs_of_steps,
    score_and_log_probs_of_steps, score_of_steps,
};
use crate::trace::{Trace, for_each_context};
use crate::world::{Action, MAX_ACTIONS, Perception, Schema};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::ops::Range;
use std::sync::Arc;

/// Hyperparameters of an [`Smm`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SmmParams {
    #[serde(skip)]
    memory: MemoryModel,
    /// The longest window counted in the tree, in pairs (1..=64).
    pub depth: usize,
    /// FlexFringe's `STATE_COUNT`: the windows a tree node needs to exist, and the observations a
    /// row needs on both sides to be tested (at least 1).
    pub min_count: u32,
    /// FlexFringe's `SYMBOL_COUNT`: actions seen fewer times than this in two compared rows
    /// together are pooled into one bin (at least 1; 1 pools nothing).
    pub symbol_count: u32,
    /// Significance level of the compatibility test (0 < alpha <= 0.5): smaller merges more.
    pub alpha: f64,
}

impl Default for SmmParams {
    fn default() -> Self {
        SmmParams {
            memory: MemoryModel::MODEL3,
            depth: 16,
            min_count: 5,
            symbol_count: 3,
            alpha: 0.001,
        }
    }
}

impl SmmParams {
    pub fn new(memory: MemoryModel) -> Self {
        SmmParams {
            memory,
            ..SmmParams::default()
        }
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    fn merge_settings(&self) -> MergeSettings {
        MergeSettings {
            depth: self.depth,
            min_count: self.min_count,
            symbol_count: self.symbol_count,
            alpha: self.alpha,
        }
    }

    fn validate(&self) -> std::result::Result<(), String> {
        if !(1..=64).contains(&self.depth) {
            return Err(format!("depth: expected 1 to 64, got {}", self.depth));
        }
        if self.min_count == 0 {
            return Err("min_count: expected at least 1, got 0".into());
        }
        if self.symbol_count == 0 {
            return Err("symbol_count: expected at least 1, got 0".into());
        }
        if !(self.alpha > 0.0 && self.alpha <= 0.5) {
            return Err(format!(
                "alpha: expected 0 < alpha <= 0.5, got {}",
                self.alpha
            ));
        }
        Ok(())
    }
}

impl crate::learn::LearnerParams for SmmParams {
    const USES_ENCODING: bool = false;
    const SCORES_TRACES: bool = true;

    fn set_up(&mut self, memory: MemoryModel, _encoding: crate::learn::Encoding, _seed: u64) {
        self.memory = memory;
    }

    fn check(&self) -> Result<()> {
        self.validate()
            .map_err(|e| Error::Invalid(format!("learner smm: {e}")))
    }

    fn seed_matters(&self, _traces: &[Trace]) -> bool {
        false
    }
}

/// A trained stochastic Mealy machine (see the module docs). State 0 is the stationary start.
#[derive(Debug, Clone)]
pub struct Smm {
    label: String,
    memory: MemoryModel,
    schema: Arc<Schema>,
    params: SmmParams,
    /// The columns: the pairs of the training traces (boxed, so that the largest `AnyModel`
    /// does not grow far past the others).
    pairs: Box<Pairs>,
    states: u32,
    /// `delta(s, x, y)` at `s P + pair` (`NONE`: undefined).
    /// (The tables are boxed slices, their sizes fixed once built: the registry's model enum
    /// holds the largest model inline, and this is it.)
    next: Box<[u32]>,
    /// `C(s, x, y)` at `s P + pair`: the visits of the training traces.
    counts: Box<[u32]>,
    /// Per state and input, at `s X + i`: the total `n` of its counts and the number `t` of its
    /// pairs seen, which every scored step needs ([`Smm::with_totals`] derives them); as floats,
    /// which they are used as (exact: below 2^53).
    totals: Box<[[f64; 2]]>,
    context: Tabulated<Transducer>,
}

/// The traces' pairs one after another, each trace followed by the break, as is an observation
/// without a pair (the unknown perception), which ends the windows through it.
fn pair_sequence<S: Symbol>(traces: &[Trace], pairs: &Pairs) -> Vec<S> {
    let n: usize = traces.iter().map(|t| t.len() + 1).sum();
    let mut seq = Vec::with_capacity(n);
    for t in traces {
        seq.extend(
            t.observations
                .iter()
                .map(|o| match pairs.pair(o.perception, o.action) {
                    NO_PAIR => S::SEP,
                    p => S::of(p),
                }),
        );
        seq.push(S::SEP);
    }
    seq
}

impl Learner for SmmParams {
    type Model = Smm;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<Smm> {
        self.validate()
            .map_err(|e| Error::Invalid(format!("learner smm: {e}")))?;
        let (schema, memory) = crate::learn::training_schema(traces, self.memory, "smm", 128)?;
        if traces.iter().all(Trace::is_empty) {
            return Err(Error::Invalid(format!(
                "cannot train smm '{label}' ({memory}): no observations"
            )));
        }
        let n: usize = traces.iter().map(|t| t.len() + 1).sum();
        if u32::try_from(n).is_err() {
            return Err(Error::Invalid(format!(
                "cannot train smm '{label}': {n} observations, at most {} supported",
                u32::MAX - 1
            )));
        }
        let pairs = Pairs::of_traces(&schema, traces);
        let settings = self.merge_settings();
        let machine = if pairs.len() <= u8::PAIRS {
            merge::learn(&pair_sequence::<u8>(traces, &pairs), &pairs, settings)
        } else if pairs.len() <= u16::PAIRS {
            merge::learn(&pair_sequence::<u16>(traces, &pairs), &pairs, settings)
        } else {
            merge::learn(&pair_sequence::<u32>(traces, &pairs), &pairs, settings)
        };
        let context = TransducerParams::new(memory).fit(traces, label)?;
        let mut smm = Smm {
            label: label.to_owned(),
            memory,
            schema,
            params: *self,
            counts: vec![0; machine.next.len()].into_boxed_slice(),
            totals: Box::default(),
            next: machine.next.into_boxed_slice(),
            states: machine.states as u32,
            pairs: Box::new(pairs),
            context: Tabulated::new(context),
        };
        let np = smm.pairs.len();
        for t in traces {
            let mut s = 0;
            for o in &t.observations {
                let p = smm.pairs.pair(o.perception, o.action);
                if p != NO_PAIR {
                    let c = &mut smm.counts[s as usize * np + p as usize];
                    *c = c.saturating_add(1);
                }
                s = smm.advance(s, p);
            }
        }
        Ok(smm.with_totals())
    }
}

impl StepFactors for Smm {
    /// Calls `f(t, ln P(y_t | s_t, x_t))` for every step, following the trace in one pass.
    fn for_each_log_prob(&self, trace: &Trace, mut f: impl FnMut(usize, f64)) {
        let mut s = 0;
        for_each_context(self.memory, &trace.observations, |t, c, o| {
            let i = self.pairs.input_of(o.perception);
            let pair = self.pairs.pair_at(i, o.action);
            let p = self.prob(s, i, self.context.prob(c, o.action), pair);
            f(t, p.ln());
            s = self.advance(s, pair);
        });
    }
}

impl Smm {
    /// The state after pair `p` (a column, or [`NO_PAIR`]) from state `s`: `delta(s, x, y)`;
    /// else re-synchronising at the start, `delta(0, x, y)`; else the start.
    #[inline]
    fn advance(&self, s: u32, p: u32) -> u32 {
        if p == NO_PAIR {
            return 0;
        }
        let np = self.pairs.len();
        let n = self.next[s as usize * np + p as usize];
        if n != NONE {
            return n;
        }
        match self.next[p as usize] {
            NONE => 0,
            n => n,
        }
    }

    /// `C(s, x, y)` per action of input `i` (zeros past `|Y|`).
    #[cfg(test)]
    fn counts_of(&self, s: u32, i: usize) -> [u32; MAX_ACTIONS] {
        let base = s as usize * self.pairs.len();
        let mut c = [0; MAX_ACTIONS];
        for p in self.pairs.range(i) {
            c[self.pairs.action(p).index()] = self.counts[base + p];
        }
        c
    }

    /// The model with [`Smm::totals`] computed from its counts.
    fn with_totals(mut self) -> Smm {
        let (np, nx) = (self.pairs.len(), self.pairs.inputs());
        self.totals = (0..self.states as usize * nx)
            .map(|k| {
                let (s, i) = (k / nx, k % nx);
                let r = self.pairs.range(i);
                let c = &self.counts[s * np + r.start..s * np + r.end];
                let n: u64 = c.iter().map(|&v| u64::from(v)).sum();
                [n as f64, c.iter().filter(|&&v| v > 0).count() as f64]
            })
            .collect();
        self
    }

    /// The counts of input `i`'s pairs at state `s` (the pairs `range`, in order), their total `n`
    /// and the number `t` of pairs seen; `None` for a perception without pairs or a state that
    /// never read it, where the context model answers alone.
    #[inline]
    fn seen(&self, s: u32, i: Option<usize>) -> Option<(Range<usize>, &[u32], f64, f64)> {
        let i = i?;
        let (n, t) = self.totals_of(s, i)?;
        let r = self.pairs.range(i);
        let base = s as usize * self.pairs.len();
        let c = &self.counts[base + r.start..base + r.end];
        Some((r, c, n, t))
    }

    /// The `n` and `t` of [`Smm::seen`] alone.
    #[inline(always)]
    fn totals_of(&self, s: u32, i: usize) -> Option<(f64, f64)> {
        let [n, t] = self.totals[s as usize * self.pairs.inputs() + i];
        (n > 0.0).then_some((n, t))
    }

    /// `P(. | s, x)` for input `i` (`None`: a perception without pairs) given the context model's
    /// distribution in the current context: Witten-Bell, `(c(y) + t P_ctx(y)) / (n + t)`.
    fn row(&self, s: u32, i: Option<usize>, ctx: &ActionDist) -> ActionDist {
        let Some((r, c, n, t)) = self.seen(s, i) else {
            return *ctx;
        };
        // An action without a column has no count: `(0 + t P_ctx) / denom`.
        let mut d = [0.0; MAX_ACTIONS];
        for y in 0..self.pairs.actions() {
            d[y] = t * ctx[y] / (n + t);
        }
        for (p, &c) in r.zip(c) {
            let y = self.pairs.action(p).index();
            d[y] = (f64::from(c) + t * ctx[y]) / (n + t);
        }
        d
    }

    /// The entry `y` of [`Smm::row`] without the others (scoring needs one per step), `p_ctx` the
    /// context model's `P(y | c)`, `pair` the pair of `y` at input `i` ([`Pairs::pair_at`]), read
    /// directly rather than searched for among the input's pairs. Always inlined: called out of
    /// line, each step's division ended in a return the next step waited for (scoring 1.4x slower).
    #[inline(always)]
    fn prob(&self, s: u32, i: Option<usize>, p_ctx: f64, pair: u32) -> f64 {
        let Some((n, t)) = i.and_then(|i| self.totals_of(s, i)) else {
            return p_ctx;
        };
        let count = match pair {
            NO_PAIR => 0,
            p => self.counts[s as usize * self.pairs.len() + p as usize],
        };
        (f64::from(count) + t * p_ctx) / (n + t)
    }

    /// The context model's distribution for perception `x` after `window`.
    #[inline]
    fn context_dist(&self, window: &ContextWindow, x: Perception) -> ActionDist {
        let mut w = *window;
        w.push_perception(x);
        self.context.distribution(self.memory.context(&w))
    }

    /// The number of states, the start included.
    pub fn states(&self) -> usize {
        self.states as usize
    }

    pub fn params(&self) -> SmmParams {
        self.params
    }

    /// The machine in Graphviz's dot language: one node per state (`s0`, the start, double
    /// circled), one edge per pair of states listing its transitions `x/action:probability`
    /// (the schema's perception text, the thesis's four bits up, down, left, right; the
    /// probability `C(s, x, y) / C(s, x)`,
    /// the machine's own estimate before the context model's share). Transitions never taken by
    /// the training traces are left out; a pair taken from a state without a transition of its own
    /// is drawn dashed to where re-synchronising leads. Deterministic: states and pairs in order.
    pub fn to_dot(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(out, "digraph smm {{");
        let _ = writeln!(out, "  label=\"{}\";", self.label.replace('"', "\\\""));
        let _ = writeln!(out, "  rankdir=LR;");
        let _ = writeln!(out, "  node [shape=circle];");
        for s in 0..self.states() {
            let shape = if s == 0 { ", shape=doublecircle" } else { "" };
            let _ = writeln!(out, "  s{s} [label=\"{s}\"{shape}];");
        }
        for s in 0..self.states() {
            // (target, resynchronised) -> labels, in pair order.
            let mut edges: Vec<((u32, bool), Vec<String>)> = Vec::new();
            let np = self.pairs.len();
            for i in 0..self.pairs.inputs() {
                let range = self.pairs.range(i);
                let row = &self.counts[s * np + range.start..s * np + range.end];
                let n: u64 = row.iter().map(|&v| u64::from(v)).sum();
                for (p, &c) in range.zip(row) {
                    if c == 0 {
                        continue;
                    }
                    let defined = self.next[s * np + p] != NONE;
                    let target = self.advance(s as u32, p as u32);
                    let label = format!(
                        "{}/{}:{:.2}",
                        self.schema.perception_text(self.pairs.perception(i)),
                        self.schema.action_name(self.pairs.action(p)),
                        f64::from(c) / n as f64
                    );
                    let key = (target, !defined);
                    match edges.iter_mut().find(|e| e.0 == key) {
                        Some(e) => e.1.push(label),
                        None => edges.push((key, vec![label])),
                    }
                }
            }
            edges.sort_by_key(|e| e.0);
            for ((t, resync), labels) in edges {
                let style = if resync { ", style=dashed" } else { "" };
                let _ = writeln!(
                    out,
                    "  s{s} -> s{t} [label=\"{}\"{style}];",
                    labels.join("\\n")
                );
            }
        }
        out.push_str("}\n");
        out
    }
}

impl SequenceModel for Smm {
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
            states: Some(self.states()),
            shape: format!("fallback {}", self.memory.shape()),
        }
    }

    fn diagram(&self) -> Option<String> {
        Some(self.to_dot())
    }
}

/// It acts by sampling `P(. | s, x)` and tracks its state; it is no context [`Policy`].
impl Behaviour for Smm {
    fn label(&self) -> &str {
        &self.label
    }

    fn is_stochastic(&self) -> bool {
        true
    }

    fn agent(&self, seed: u64) -> Box<dyn Strategy + '_> {
        Box::new(SmmAgent::new(self, seed))
    }

    fn schema(&self) -> Arc<Schema> {
        self.schema.clone()
    }
}

/// An [`Smm`] acting: it tracks its state and context window through what it does and sees.
pub struct SmmAgent<'m> {
    model: &'m Smm,
    state: u32,
    window: ContextWindow,
    rng: ChaCha8Rng,
}

impl<'m> SmmAgent<'m> {
    pub fn new(model: &'m Smm, seed: u64) -> Self {
        SmmAgent {
            model,
            state: 0,
            window: model.memory.window(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The machine's current state.
    pub fn state(&self) -> u32 {
        self.state
    }
}

impl Strategy for SmmAgent<'_> {
    fn name(&self) -> &str {
        &self.model.label
    }

    fn reset(&mut self, seed: u64) {
        self.state = 0;
        self.window = self.model.memory.window();
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn step(&mut self, x: Perception) -> Action {
        let y = sample(&self.action_probs(x), self.rng.random::<f64>());
        self.observe(x, y);
        y
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        let ctx = self.model.context_dist(&self.window, x);
        self.model
            .row(self.state, self.model.pairs.input_of(x), &ctx)
    }

    fn observe(&mut self, x: Perception, y: Action) {
        self.state = self.model.advance(self.state, self.model.pairs.pair(x, y));
        self.window.push_perception(x);
        self.window.push_action(y);
    }

    fn is_stochastic(&self) -> bool {
        true
    }
}

/// `[s, x, [C(s, x, y) per action], [delta(s, x, y) per action, null when undefined]]`, `|Y|`
/// actions each.
pub(crate) type SmmRowFile = (u32, u32, Vec<u32>, Vec<Option<u32>>);

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SmmFileParams {
    depth: usize,
    min_count: u32,
    symbol_count: u32,
    alpha: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SmmFileCounts {
    states: u32,
    /// The `(s, x)` rows with a count or a transition, ascending by `(s, x)`.
    rows: Vec<SmmRowFile>,
    /// The context model's counts (as the transducer's file).
    contexts: Vec<(u128, Vec<u64>)>,
}

/// The most cells (`states x pairs`) a loaded machine's tables may have: a file cannot make the
/// loader allocate without bound.
const MAX_CELLS: u64 = 1 << 30;

impl StoredModel for Smm {
    type Params = SmmFileParams;
    type Counts = SmmFileCounts;

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    fn parts(&self) -> (SmmFileParams, SmmFileCounts) {
        let ny = self.pairs.actions();
        let np = self.pairs.len();
        let mut rows = Vec::new();
        for s in 0..self.states() {
            for i in 0..self.pairs.inputs() {
                let (mut c, mut t) = (vec![0; ny], vec![None; ny]);
                for p in self.pairs.range(i) {
                    let y = self.pairs.action(p).index();
                    c[y] = self.counts[s * np + p];
                    t[y] = Some(self.next[s * np + p]).filter(|&n| n != NONE);
                }
                if c.iter().any(|&v| v > 0) || t.iter().any(Option::is_some) {
                    rows.push((s as u32, self.pairs.perception(i).code(), c, t));
                }
            }
        }
        (
            SmmFileParams {
                depth: self.params.depth,
                min_count: self.params.min_count,
                symbol_count: self.params.symbol_count,
                alpha: self.params.alpha,
            },
            SmmFileCounts {
                states: self.states() as u32,
                rows,
                contexts: self
                    .context
                    .policy()
                    .sorted_counts()
                    .into_iter()
                    .map(|(c, r)| (c, r[..ny].to_vec()))
                    .collect(),
            },
        )
    }

    fn from_parts(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        params: SmmFileParams,
        counts: SmmFileCounts,
    ) -> std::result::Result<Smm, String> {
        let params = SmmParams {
            memory,
            depth: params.depth,
            min_count: params.min_count,
            symbol_count: params.symbol_count,
            alpha: params.alpha,
        };
        params.validate().map_err(|e| format!("params: {e}"))?;
        let states = counts.states as usize;
        if states == 0 {
            return Err("states: expected at least 1 (the start state)".into());
        }
        if states > 1 << 24 {
            return Err(format!("states: {states} is more than 2^24"));
        }
        let ny = schema.action_count();
        let known = schema.perception_count();
        for (i, (s, x, c, t)) in counts.rows.iter().enumerate() {
            if *s as usize >= states {
                return Err(format!("row {i}: state {s} of {states}"));
            }
            if *x >= known {
                return Err(format!(
                    "row {i}: perception {x} is not a perception of schema '{}' (0..{known})",
                    schema.name()
                ));
            }
            if c.len() != ny || t.len() != ny {
                return Err(format!(
                    "row {i}: {} action counts and {} transitions, the schema has {ny} actions",
                    c.len(),
                    t.len()
                ));
            }
            if i > 0 {
                let (ps, px, _, _) = &counts.rows[i - 1];
                if (ps, px) >= (s, x) {
                    return Err(format!(
                        "row {i}: not in strictly ascending (state, perception) order"
                    ));
                }
            }
            if c.iter().all(|&v| v == 0) && t.iter().all(Option::is_none) {
                return Err(format!("row {i}: no count and no transition"));
            }
            if let Some(n) = t.iter().flatten().find(|&&n| n as usize >= states) {
                return Err(format!("row {i}: transition to state {n} of {states}"));
            }
        }
        // The columns are the pairs with a count or a transition: those of the training traces.
        let pairs = Pairs::from_codes(
            &schema,
            counts.rows.iter().flat_map(|(_, x, c, t)| {
                (0..ny)
                    .filter(|&y| c[y] > 0 || t[y].is_some())
                    .map(move |y| u64::from(*x) * ny as u64 + y as u64)
            }),
        );
        let np = pairs.len();
        if states as u64 * np as u64 > MAX_CELLS {
            return Err(format!(
                "states: {states} states of {np} pairs each is more than 2^30 cells"
            ));
        }
        let mut next = vec![NONE; states * np];
        let mut table = vec![0u32; states * np];
        for (s, x, c, t) in &counts.rows {
            let i = pairs.input_of(Perception::new(*x));
            for y in 0..ny {
                let p = pairs.pair_at(i, Action::new(y as u8));
                if p == NO_PAIR {
                    continue;
                }
                let cell = *s as usize * np + p as usize;
                table[cell] = c[y];
                next[cell] = t[y].unwrap_or(NONE);
            }
        }
        // The fallback is trained with the transducer's defaults (Witten-Bell).
        let contexts = counts
            .contexts
            .into_iter()
            .enumerate()
            .map(|(i, (c, r))| {
                if r.len() != ny {
                    return Err(format!(
                        "contexts: context {i}: {} action counts, the schema has {ny} actions",
                        r.len()
                    ));
                }
                let mut row = [0; MAX_ACTIONS];
                row[..ny].copy_from_slice(&r);
                Ok((c, row))
            })
            .collect::<std::result::Result<Vec<_>, String>>()?;
        let context = Transducer::from_sorted(
            label,
            memory,
            Arc::clone(&schema),
            Smoothing::WittenBell,
            contexts,
        )
        .map_err(|e| format!("contexts: {e}"))?;
        Ok(Smm {
            label: label.to_owned(),
            memory,
            schema,
            params,
            pairs: Box::new(pairs),
            states: states as u32,
            next: next.into_boxed_slice(),
            counts: table.into_boxed_slice(),
            totals: Box::default(),
            context: Tabulated::new(context),
        }
        .with_totals())
    }

    fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        Some(self)
    }
}

#[cfg(test)]
mod tests;
