//! The trained IOHMM: its parameters in flat arrays, the scaled forward algorithm, and the belief
//! update a clone acts from.

use super::alphabet::Alphabet;
use super::width::{Width, biased_exponent, forward_product, inverse_power, lane_sum};
use crate::agents::{ActionDist, MemoryModel};
use crate::world::{Action, Schema};
use std::sync::Arc;
/// The most hidden states a model may have: the forward pass keeps its belief on the stack.
pub const MAX_STATES: usize = 32;

/// How far a stored distribution's sum may be from 1.
pub const SUM_TOLERANCE: f64 = 1e-6;

/// A trained input-output HMM with `K` hidden states.
///
/// Indexing (flat, row-major, `o = r |Y| + y` with `r` the perception's row in the
/// [`Alphabet`], `P = rows |Y|` the observation codes with parameters):
/// - `initial[s] = P(s_0 = s)`;
/// - `emission[s * P + o] = P(y | s, x)` (each `(s, x)` row of `|Y|` sums to 1);
/// - `transition[(s * P + o) * K + s'] = P(s_{t+1} = s' | s_t = s, x_t = x, y_t = y)`;
/// - derived, not stored: `step[(o * K + s) * K + s'] = P(y | s, x) P(s' | s, x, y)`, the one matrix
///   per observation the forward pass multiplies by (so a step is a `K x K` product, no lookup of
///   two tables), and its transpose `step_t[(o * K + s') * K + s]`, so that the backward pass
///   (`M_o b`) also runs along contiguous rows. Both hold `|Y|` more matrices past `P`, those of
///   the unknown row: `I / |Y|` (no information on the action, the belief kept).
#[derive(Debug, Clone, PartialEq)]
pub struct Iohmm {
    pub(super) label: String,
    pub(super) memory: MemoryModel,
    pub(super) alphabet: Arc<Alphabet>,
    pub(super) states: usize,
    pub(super) initial: Vec<f64>,
    pub(super) emission: Vec<f64>,
    pub(super) transition: Vec<f64>,
    pub(super) step: Vec<f64>,
    pub(super) step_t: Vec<f64>,
    /// The held-out log-likelihood per observation of each `K = 1, 2, ..` tried when `K` was
    /// selected (empty when `K` was given).
    pub(super) held_out: Vec<f64>,
}

/// Checks one stored distribution: finite, non-negative entries summing to 1 within
/// [`SUM_TOLERANCE`].
fn check_distribution(what: &dyn Fn() -> String, row: &[f64]) -> Result<(), String> {
    if let Some(p) = row.iter().find(|p| !(p.is_finite() && **p >= 0.0)) {
        return Err(format!("{} has {p}, not a probability", what()));
    }
    let sum: f64 = row.iter().sum();
    if (sum - 1.0).abs() > SUM_TOLERANCE {
        return Err(format!("{} sums to {sum}, not 1", what()));
    }
    Ok(())
}

fn pair_name(alphabet: &Alphabet, o: usize) -> String {
    let schema = alphabet.schema();
    let y = Action::new((o % alphabet.actions()) as u8);
    format!(
        "{}, action {}",
        perception_name(alphabet, o / alphabet.actions()),
        schema.action_name(y)
    )
}

/// `perception <code> (<text>)` of row `r`.
fn perception_name(alphabet: &Alphabet, r: usize) -> String {
    let x = alphabet.perception(r);
    format!(
        "perception {} ({})",
        x.code(),
        alphabet.schema().perception_text(x)
    )
}

impl Iohmm {
    /// A model from its parameters (layout in the type's docs), checked: `1 <= K <= 32`, every
    /// array of its size, every distribution summing to 1; the message names the first bad row.
    pub fn new(
        label: &str,
        memory: MemoryModel,
        alphabet: Arc<Alphabet>,
        initial: Vec<f64>,
        emission: Vec<f64>,
        transition: Vec<f64>,
        held_out: Vec<f64>,
    ) -> Result<Iohmm, String> {
        let k = initial.len();
        if !(1..=MAX_STATES).contains(&k) {
            return Err(format!(
                "{k} hidden states (the initial distribution's length); expected 1 to {MAX_STATES}"
            ));
        }
        let (rows, actions, pairs) = (alphabet.rows(), alphabet.actions(), alphabet.pairs());
        if emission.len() != k * pairs {
            return Err(format!(
                "{} emission rows of {actions} for {k} states; expected {} (one per state and \
                 perception)",
                emission.len() / actions,
                k * rows
            ));
        }
        if transition.len() != k * pairs * k {
            return Err(format!(
                "{} transition entries for {k} states; expected {} rows of {k}",
                transition.len(),
                k * pairs
            ));
        }
        check_distribution(&|| "the initial distribution".into(), &initial)?;
        for (r, row) in emission.chunks_exact(actions).enumerate() {
            let (s, x) = (r / rows, r % rows);
            check_distribution(
                &|| {
                    format!(
                        "emission row (state {s}, {})",
                        perception_name(&alphabet, x)
                    )
                },
                row,
            )?;
        }
        for (r, row) in transition.chunks_exact(k).enumerate() {
            let (s, o) = (r / pairs, r % pairs);
            check_distribution(
                &|| format!("transition row (state {s}, {})", pair_name(&alphabet, o)),
                row,
            )?;
        }
        if let Some(v) = held_out.iter().find(|v| !v.is_finite()) {
            return Err(format!(
                "held-out log-likelihood {v} is not a finite number"
            ));
        }
        Ok(Iohmm::from_checked(
            label, memory, alphabet, initial, emission, transition, held_out,
        ))
    }

    /// A model from parameters known to be consistent (EM's own output).
    pub(super) fn from_checked(
        label: &str,
        memory: MemoryModel,
        alphabet: Arc<Alphabet>,
        initial: Vec<f64>,
        emission: Vec<f64>,
        transition: Vec<f64>,
        held_out: Vec<f64>,
    ) -> Iohmm {
        let k = initial.len();
        let pairs = alphabet.pairs();
        let actions = alphabet.actions();
        let codes = pairs + actions;
        let mut step = vec![0.0; codes * k * k];
        let mut step_t = vec![0.0; codes * k * k];
        for o in 0..pairs {
            for s in 0..k {
                let e = emission[s * pairs + o];
                let from = (s * pairs + o) * k;
                for u in 0..k {
                    let v = e * transition[from + u];
                    step[(o * k + s) * k + u] = v;
                    step_t[(o * k + u) * k + s] = v;
                }
            }
        }
        let unknown = 1.0 / actions as f64;
        for o in pairs..codes {
            for s in 0..k {
                step[(o * k + s) * k + s] = unknown;
                step_t[(o * k + s) * k + s] = unknown;
            }
        }
        Iohmm {
            label: label.to_owned(),
            memory,
            alphabet,
            states: k,
            initial,
            emission,
            transition,
            step,
            step_t,
            held_out,
        }
    }

    pub fn label(&self) -> &str {
        &self.label
    }

    /// The memory model it was trained under (kept for the file header: its memory is its state).
    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    /// The perception rows it has parameters for.
    pub fn alphabet(&self) -> &Arc<Alphabet> {
        &self.alphabet
    }

    /// The schema it was trained on.
    pub fn schema(&self) -> &Arc<Schema> {
        self.alphabet.schema()
    }

    /// `K`, the number of hidden states.
    pub fn states(&self) -> usize {
        self.states
    }

    /// `P(s_0)`.
    pub fn initial(&self) -> &[f64] {
        &self.initial
    }

    /// `P(y | s, x)` at `[s * P + r |Y| + y]`.
    pub fn emission(&self) -> &[f64] {
        &self.emission
    }

    /// `P(s' | s, x, y)` at `[(s * P + r |Y| + y) * K + s']`.
    pub fn transition(&self) -> &[f64] {
        &self.transition
    }

    /// The held-out log-likelihood per observation of each `K` tried (from `K = 1`), empty when
    /// `K` was given rather than selected.
    pub fn held_out(&self) -> &[f64] {
        &self.held_out
    }

    /// The natural-log likelihood of the actions of one episode given its perceptions,
    /// `ln P(y_0 .. y_{m-1} | x_0 .. x_{m-1})`, by the scaled forward algorithm; `codes` are the
    /// observation codes of the [`Alphabet`] (each below `P + |Y|`).
    pub fn log_likelihood(&self, codes: impl Iterator<Item = usize>) -> f64 {
        let k = self.states;
        with_width!(k, |w| forward_log_likelihood(
            w,
            &self.initial,
            &self.step,
            codes
        ))
    }

    /// Each step's `ln P(y_t | y_<t, x_<=t)`, normalising the forward belief every step.
    pub fn step_log_likelihoods(&self, codes: impl Iterator<Item = usize>) -> Vec<f64> {
        let mut out = Vec::with_capacity(codes.size_hint().0);
        self.for_each_step_log_likelihood(codes, |_, lp| out.push(lp));
        out
    }

    /// Calls `f(t, ln P(y_t | y_<t, x_<=t))` for every step `t`, in order: the forward algorithm
    /// with the belief normalised every step (recognition wants every step's factor; the sum of
    /// all, without a logarithm per step, is [`Iohmm::log_likelihood`]).
    pub fn for_each_step_log_likelihood(
        &self,
        codes: impl Iterator<Item = usize>,
        f: impl FnMut(usize, f64),
    ) {
        let k = self.states;
        with_width!(k, |w| forward_steps(w, &self.initial, &self.step, codes, f))
    }

    /// The unnormalised next belief `next(s') = sum_s belief(s) P(y|s,x) P(s'|s,x,y)` and its sum
    /// (the probability of `y` given the belief and `x`).
    pub(super) fn advance(&self, belief: &[f64], o: usize, next: &mut [f64]) -> f64 {
        let k = self.states;
        next.fill(0.0);
        let m = &self.step[o * k * k..(o + 1) * k * k];
        for (&b, row) in belief.iter().zip(m.chunks_exact(k)) {
            for (n, &p) in next.iter_mut().zip(row) {
                *n += b * p;
            }
        }
        next.iter().sum()
    }

    /// `P(y | belief, x) = sum_s belief(s) P(y | s, x)` for perception row `x` (uniform for the
    /// unknown row).
    pub fn action_distribution(&self, belief: &[f64], x: usize) -> ActionDist {
        let (actions, pairs) = (self.alphabet.actions(), self.alphabet.pairs());
        if x >= self.alphabet.rows() {
            return crate::agents::uniform_dist(actions);
        }
        let mut d = [0.0; crate::world::MAX_ACTIONS];
        for (s, &b) in belief.iter().enumerate() {
            let row = &self.emission[s * pairs + x * actions..][..actions];
            for (p, &e) in d[..actions].iter_mut().zip(row) {
                *p += b * e;
            }
        }
        let total: f64 = d.iter().sum();
        if total > 0.0 {
            d.iter_mut().for_each(|p| *p /= total);
        }
        d
    }

    /// The belief after observing code `o`: Bayes on `y`, then the transition. A step the model
    /// gives probability 0 (possible only in a hand-written file) restarts from `P(s_0)`, so a
    /// clone keeps acting.
    pub fn update_belief(&self, belief: &mut [f64], o: usize, scratch: &mut [f64]) {
        let total = self.advance(belief, o, scratch);
        if total > 0.0 && total.is_finite() {
            for (b, &v) in belief.iter_mut().zip(scratch.iter()) {
                *b = v / total;
            }
        } else {
            belief.copy_from_slice(&self.initial);
        }
    }
}

/// [`Iohmm::for_each_step_log_likelihood`] with `K` known at compile time: the arithmetic of
/// [`Iohmm::advance`] and [`Iohmm::update_belief`] in the same order (each `next(s')` summed over
/// `s` from 0, the total summed from the first state), so the same numbers to the bit.
#[inline(always)]
fn forward_steps<W: Width>(
    w: W,
    initial: &[f64],
    step: &[f64],
    codes: impl Iterator<Item = usize>,
    mut f: impl FnMut(usize, f64),
) {
    let k = w.get();
    let mut belief_buf = w.zeros();
    let belief = belief_buf.as_mut();
    belief[..k].copy_from_slice(&initial[..k]);
    for (t, o) in codes.enumerate() {
        let mut next_buf = forward_product(w, belief, &step[o * k * k..][..k * k]);
        let next = next_buf.as_mut();
        let total: f64 = next[..k].iter().sum();
        if total > 0.0 {
            for s in 0..k {
                belief[s] = next[s] / total;
            }
        }
        f(t, total.ln());
    }
}

/// The scaled forward algorithm without a logarithm or a division per step: the belief is
/// rescaled by a power of two (exact) so that it sums to `[1, 2)`, the exponents are added up, and
/// `ln L = ln(sum of the last belief) + (sum of exponents) ln 2`. A zero sum (an impossible step)
/// gives `-inf`; a subnormal one (only in a hand-written file) is divided out with its logarithm.
#[inline(always)]
fn forward_log_likelihood<W: Width>(
    w: W,
    initial: &[f64],
    step: &[f64],
    codes: impl Iterator<Item = usize>,
) -> f64 {
    let k = w.get();
    let mut belief_buf = w.zeros();
    let belief = belief_buf.as_mut();
    belief[..k].copy_from_slice(&initial[..k]);
    let mut exponent: i64 = 0;
    let mut extra = 0.0;
    for o in codes {
        let mut next_buf = forward_product(w, belief, &step[o * k * k..][..k * k]);
        let next = next_buf.as_mut();
        let total = lane_sum(&next[..k]);
        let e = biased_exponent(total);
        if e == 0 || e == 0x7ff {
            if total == 0.0 {
                return f64::NEG_INFINITY;
            }
            if !total.is_finite() {
                return f64::NAN;
            }
            extra += total.ln();
            for t in 0..k {
                belief[t] = next[t] / total;
            }
            continue;
        }
        exponent += e as i64 - 1023;
        let scale = inverse_power(e);
        for t in 0..k {
            belief[t] = next[t] * scale;
        }
    }
    lane_sum(&belief[..k]).ln() + exponent as f64 * std::f64::consts::LN_2 + extra
}
