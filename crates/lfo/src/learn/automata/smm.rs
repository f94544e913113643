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
//! **Model file** (`kind = "smm"`): `params` the four settings; `counts` the number of states,
//! `rows` `[s, x, [C(s, x, y) per action], [delta(s, x, y) per action or null]]` ascending by
//! `(s, x)`, and `contexts` the context model's counts as in a transducer's file. Loading checks
//! the settings, the order, every state index and the contexts, naming the file.

mod merge;

use self::merge::{MergeSettings, NONE, PAIRS, SEP};
use super::transducer::{Smoothing, Transducer, TransducerParams};
use crate::agents::{ActionDist, Behaviour, ContextWindow, MemoryModel, Policy, Strategy, sample};
use crate::error::{Error, Result};
use crate::learn::model_file::StoredModel;
use crate::learn::{
    Learner, Score, SequenceModel, Structure, Tabulated, log_probs_of_steps, score_of_steps,
};
use crate::trace::Trace;
use crate::world::{Action, Perception, Schema};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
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
}

/// `5 x + y`, the pair's column in a state's row.
#[inline]
fn pair(x: Perception, y: Action) -> usize {
    x.index() * 5 + y.index()
}

/// A trained stochastic Mealy machine (see the module docs). State 0 is the stationary start.
#[derive(Debug, Clone)]
pub struct Smm {
    label: String,
    memory: MemoryModel,
    /// Always the thesis's so far (`fit` and the file refuse others).
    schema: Arc<Schema>,
    params: SmmParams,
    /// Per state, `delta(s, x, y)` by pair (`NONE`: undefined).
    next: Vec<[u32; PAIRS]>,
    /// Per state, `C(s, x, y)` by pair: the visits of the training traces.
    counts: Vec<[u32; PAIRS]>,
    context: Tabulated<Transducer>,
}

impl Learner for SmmParams {
    type Model = Smm;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<Smm> {
        self.validate()
            .map_err(|e| Error::Invalid(format!("learner smm: {e}")))?;
        let (schema, memory) = crate::learn::training_schema(traces, self.memory, "smm", 64)?;
        if !schema.is_bits4() {
            return Err(Error::Invalid(format!(
                "cannot train smm '{label}' on schema '{}': the merged machine is built for the \
                 thesis's schema (16 perceptions, 5 actions) only so far; train ctx or iohmm for \
                 other schemas",
                schema.name()
            )));
        }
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
        let mut seq = Vec::with_capacity(n);
        for t in traces {
            seq.extend(
                t.observations
                    .iter()
                    .map(|o| pair(o.perception, o.action) as u8),
            );
            seq.push(SEP);
        }
        let machine = merge::learn(&seq, self.merge_settings());
        let context = TransducerParams::new(memory).fit(traces, label)?;
        let mut smm = Smm {
            label: label.to_owned(),
            memory,
            schema,
            params: *self,
            counts: vec![[0; PAIRS]; machine.next.len()],
            next: machine.next,
            context: Tabulated::new(context),
        };
        for t in traces {
            let mut s = 0;
            for o in &t.observations {
                let p = pair(o.perception, o.action);
                let c = &mut smm.counts[s as usize][p];
                *c = c.saturating_add(1);
                s = smm.advance(s, p);
            }
        }
        Ok(smm)
    }
}

impl Smm {
    /// The state after pair `p` from state `s`: `delta(s, x, y)`; else re-synchronising at the
    /// start, `delta(0, x, y)`; else the start.
    #[inline]
    fn advance(&self, s: u32, p: usize) -> u32 {
        let n = self.next[s as usize][p];
        if n != NONE {
            return n;
        }
        match self.next[0][p] {
            NONE => 0,
            n => n,
        }
    }

    /// `P(. | s, x)` given the context model's distribution in the current context.
    #[inline]
    fn row(&self, s: u32, x: Perception, ctx: &ActionDist) -> ActionDist {
        let base = x.index() * 5;
        let c = &self.counts[s as usize][base..base + 5];
        let n: u64 = c.iter().map(|&v| u64::from(v)).sum();
        if n == 0 {
            return *ctx;
        }
        let t = c.iter().filter(|&&v| v > 0).count() as f64;
        let denom = n as f64 + t;
        let mut d = [0.0; crate::world::MAX_ACTIONS];
        for y in 0..5 {
            d[y] = (f64::from(c[y]) + t * ctx[y]) / denom;
        }
        d
    }

    /// The context model's distribution for perception `x` after `window`.
    #[inline]
    fn context_dist(&self, window: &ContextWindow, x: Perception) -> ActionDist {
        let mut w = *window;
        w.push_perception(x);
        self.context.distribution(self.memory.context(&w))
    }

    /// Calls `f(t, ln P(y_t | s_t, x_t))` for every step, following the trace in one pass.
    fn for_each_log_prob(&self, trace: &Trace, mut f: impl FnMut(usize, f64)) {
        let mut s = 0;
        let mut w = ContextWindow::new();
        for (t, o) in trace.observations.iter().enumerate() {
            let d = self.row(s, o.perception, &self.context_dist(&w, o.perception));
            f(t, d[o.action.index()].ln());
            s = self.advance(s, pair(o.perception, o.action));
            w.push_perception(o.perception);
            w.push_action(o.action);
        }
    }

    /// The number of states, the start included.
    pub fn states(&self) -> usize {
        self.next.len()
    }

    pub fn params(&self) -> SmmParams {
        self.params
    }

    /// The machine in Graphviz's dot language: one node per state (`s0`, the start, double
    /// circled), one edge per pair of states listing its transitions `xxxx/action:probability`
    /// (perception as its four bits up, down, left, right; the probability `C(s, x, y) / C(s, x)`,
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
            for x in 0..16u8 {
                let base = usize::from(x) * 5;
                let row = &self.counts[s][base..base + 5];
                let n: u64 = row.iter().map(|&v| u64::from(v)).sum();
                for (y, &c) in row.iter().enumerate() {
                    if c == 0 {
                        continue;
                    }
                    let p = base + y;
                    let defined = self.next[s][p] != NONE;
                    let target = self.advance(s as u32, p);
                    let label = format!(
                        "{}/{}:{:.2}",
                        Perception::from_code(x).expect("a perception code"),
                        Action::GRID[y].name(),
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
        score_of_steps(trace, |f| self.for_each_log_prob(trace, f))
    }

    fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
        log_probs_of_steps(trace, |f| self.for_each_log_prob(trace, f))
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
            window: ContextWindow::new(),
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
        self.window = ContextWindow::new();
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn step(&mut self, x: Perception) -> Action {
        let y = sample(&self.action_probs(x), self.rng.random::<f64>());
        self.observe(x, y);
        y
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        let ctx = self.model.context_dist(&self.window, x);
        self.model.row(self.state, x, &ctx)
    }

    fn observe(&mut self, x: Perception, y: Action) {
        self.state = self.model.advance(self.state, pair(x, y));
        self.window.push_perception(x);
        self.window.push_action(y);
    }

    fn is_stochastic(&self) -> bool {
        true
    }
}

/// `[s, x, [C(s, x, y) per action], [delta(s, x, y) per action, null when undefined]]`.
pub(crate) type SmmRowFile = (u32, u8, [u32; 5], [Option<u32>; 5]);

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
    contexts: Vec<(u64, [u64; 5])>,
}

impl StoredModel for Smm {
    type Params = SmmFileParams;
    type Counts = SmmFileCounts;

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    fn parts(&self) -> (SmmFileParams, SmmFileCounts) {
        let mut rows = Vec::new();
        for s in 0..self.states() {
            for x in 0..16u8 {
                let base = usize::from(x) * 5;
                let c: [u32; 5] = std::array::from_fn(|y| self.counts[s][base + y]);
                let t: [Option<u32>; 5] =
                    std::array::from_fn(|y| Some(self.next[s][base + y]).filter(|&n| n != NONE));
                if c.iter().any(|&v| v > 0) || t.iter().any(Option::is_some) {
                    rows.push((s as u32, x, c, t));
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
                // TODO(issue 9): the SMM's file keeps the thesis's five actions and 64-bit contexts.
                contexts: self
                    .context
                    .policy()
                    .sorted_counts()
                    .into_iter()
                    .map(|(c, r)| (c as u64, std::array::from_fn(|y| r[y])))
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
        if !schema.is_bits4() {
            return Err(format!(
                "schema '{}': an smm model is of the thesis's schema only so far",
                schema.name()
            ));
        }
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
        let mut next = vec![[NONE; PAIRS]; states];
        let mut table = vec![[0u32; PAIRS]; states];
        for (i, &(s, x, c, t)) in counts.rows.iter().enumerate() {
            if s as usize >= states {
                return Err(format!("row {i}: state {s} of {states}"));
            }
            if x >= 16 {
                return Err(format!("row {i}: perception {x} is not 0..15"));
            }
            if i > 0 {
                let (ps, px, _, _) = counts.rows[i - 1];
                if (ps, px) >= (s, x) {
                    return Err(format!(
                        "row {i}: not in strictly ascending (state, perception) order"
                    ));
                }
            }
            if c.iter().all(|&v| v == 0) && t.iter().all(Option::is_none) {
                return Err(format!("row {i}: no count and no transition"));
            }
            let base = usize::from(x) * 5;
            for y in 0..5 {
                table[s as usize][base + y] = c[y];
                if let Some(n) = t[y] {
                    if n as usize >= states {
                        return Err(format!("row {i}: transition to state {n} of {states}"));
                    }
                    next[s as usize][base + y] = n;
                }
            }
        }
        // The fallback is trained with the transducer's defaults (Witten-Bell).
        let contexts = counts
            .contexts
            .into_iter()
            .map(|(c, r)| {
                let mut row = [0; crate::world::MAX_ACTIONS];
                row[..5].copy_from_slice(&r);
                (u128::from(c), row)
            })
            .collect();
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
            next,
            counts: table,
            context: Tabulated::new(context),
        })
    }

    fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        Some(self)
    }
}

#[cfg(test)]
mod tests;
