//! MAP-EM for the IOHMM: Baum-Welch with inputs, scaled, with Dirichlet priors.
//!
//! Notation: `o_t = r(x_t) |Y| + y_t` (`r` the perception's row in the [`Alphabet`]), `E_o(s) = P(y | s, x)`, `A_o(s, s') = P(s' | s, x, y)`,
//! `M_o = diag(E_o) A_o` (the model's `step` matrices).
//! - Forward (predictive, normalised): `a_0 = P(s_0)`; `c_t = sum_s a_t(s) E_{o_t}(s)`, the
//!   probability of `y_t` given the past; `a_{t+1} = a_t M_{o_t} / c_t`.
//! - Backward (scaled by the same `c_t`): `b_{m-1}(s) = E_{o_{m-1}}(s) / c_{m-1}`;
//!   `b_t = M_{o_t} b_{t+1} / c_t`. Then `P(s_t = s | episode) = a_t(s) b_t(s)` and
//!   `P(s_t = s, s_{t+1} = s' | episode) = a_t(s) M_{o_t}(s, s') b_{t+1}(s') / c_t`.
//!   The pair posteriors are summed per observation code without the `M_o(s, s')` factor, which is
//!   the same for every step of that code and is applied once in the M-step.
//! - M-step, the mode of the posterior under Dirichlet priors written as pseudo-counts added to the
//!   expected counts:
//!   `P(y | s, x) = (n(s, x, y) + e m(y | x)) / (n(s, x) + e)`, where `m(y | x)` is the pooled
//!   action distribution of the training data given the perception (Laplace-smoothed), so a
//!   `(state, perception)` row the data never reach is the context model `P(y | x)`, not uniform;
//!   `P(s' | s, x, y) = (n(s, o, s') + a) / (n(s, o) + K a)`, or, with the rows of all
//!   perceptions tied ([`TransitionInputs::Action`]), the same from `n(s, y, s')` summed over
//!   `x` (the prior then counted once per tied row); `P(s_0) = (n_0(s) + a) / (E + K a)`
//!   with `E` episodes.
//! - The objective EM increases, iteration by iteration: the penalised log-likelihood
//!   `sum_episodes ln P(y | x) + sum e m(y|x) ln P(y|s,x) + sum a ln P(s'|s,o) + sum a ln P(s_0)`.

use super::alphabet::Alphabet;
use super::model::Iohmm;
use super::width::{Width, biased_exponent, forward_product, inverse_power, lane_sum};
use crate::error::Result;
use crate::trace::Trace;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// What the next state is drawn from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TransitionInputs {
    /// `P(s' | s, y)`: one row per state and action, shared by every perception (the rows of all
    /// perceptions are tied). A `(state, perception, action)` the training data never reached
    /// still moves the belief as that action does elsewhere.
    Action,
    /// `P(s' | s, x, y)`: one row per state, perception and action (Bengio and Frasconi's full
    /// form); a row never reached is uniform.
    #[default]
    PerceptionAndAction,
}

/// The Dirichlet pseudo-counts of MAP-EM, and the tying of the transition rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Priors {
    /// Total pseudo-count of each `(state, perception)` row of `P(y | s, x)`, spread as the pooled
    /// `P(y | x)`.
    pub emission: f64,
    /// Pseudo-count of each entry of a transition row and of `P(s_0)`.
    pub transition: f64,
    pub inputs: TransitionInputs,
}

/// Training episodes as observation codes, with the pooled action distribution the emission prior
/// leans on.
#[derive(Debug, Clone)]
pub struct EmData {
    pub(super) alphabet: Arc<Alphabet>,
    pub(super) episodes: Vec<Vec<u32>>,
    /// `m(y | x)` at `[r |Y| + y]`: `(N(x, y) + 1) / (N(x) + |Y|)` over the training data.
    pub(super) pooled: Vec<f64>,
    pub(super) observations: usize,
}

impl EmData {
    /// The non-empty traces as episodes; the pooled distribution from the same traces. The traces
    /// must share one schema (the error names the difference).
    pub fn new(traces: &[Trace]) -> Result<EmData> {
        let schema = crate::trace::common_schema(traces)?;
        Ok(EmData::of_alphabet(
            traces,
            Arc::new(Alphabet::of_traces(schema, traces)),
        ))
    }

    /// The traces as episodes of `alphabet`'s codes. A step of a perception without a row (the
    /// unknown perception, a value the schema does not list) is left out: the unknown row gives
    /// every action `1 / |Y|` and keeps the belief, so the step is a constant factor of the
    /// likelihood and the identity on the belief, and EM learns exactly the same without it.
    pub(super) fn of_alphabet(traces: &[Trace], alphabet: Arc<Alphabet>) -> EmData {
        let pairs = alphabet.pairs();
        let episodes: Vec<Vec<u32>> = traces
            .iter()
            .map(|t| {
                t.observations
                    .iter()
                    .map(|o| alphabet.code(o.perception, o.action))
                    .filter(|&c| c < pairs)
                    .map(|c| c as u32)
                    .collect::<Vec<u32>>()
            })
            .filter(|e| !e.is_empty())
            .collect();
        let pooled = pooled_distribution(&alphabet, &episodes);
        EmData::with_pooled(alphabet, episodes, pooled)
    }

    /// Episodes with a pooled distribution computed elsewhere (a held-out split keeps the pooled
    /// distribution of the data it was trained on).
    pub(super) fn with_pooled(
        alphabet: Arc<Alphabet>,
        episodes: Vec<Vec<u32>>,
        pooled: Vec<f64>,
    ) -> EmData {
        let observations = episodes.iter().map(Vec::len).sum();
        EmData {
            alphabet,
            episodes,
            pooled,
            observations,
        }
    }

    /// The number of observations.
    pub fn observations(&self) -> usize {
        self.observations
    }

    /// The number of episodes.
    pub fn episodes(&self) -> usize {
        self.episodes.len()
    }
}

/// `(N(x, y) + 1) / (N(x) + |Y|)` at `[r |Y| + y]`.
pub(super) fn pooled_distribution(alphabet: &Alphabet, episodes: &[Vec<u32>]) -> Vec<f64> {
    let actions = alphabet.actions();
    let mut counts = vec![0u64; alphabet.pairs()];
    for &o in episodes.iter().flatten() {
        counts[o as usize] += 1;
    }
    let mut pooled = vec![0.0; alphabet.pairs()];
    for (x, row) in counts.chunks_exact(actions).enumerate() {
        let n: u64 = row.iter().sum();
        for y in 0..actions {
            pooled[x * actions + y] = (row[y] as f64 + 1.0) / (n as f64 + actions as f64);
        }
    }
    pooled
}

/// Expected (or, for a hard state assignment, counted) sufficient statistics.
#[derive(Debug, Clone)]
pub(super) struct Expected {
    pub(super) states: usize,
    /// `n_0(s)`.
    pub(super) initial: Vec<f64>,
    /// `n(s, x, y)` at `[o * K + s]` (each step adds to one contiguous row).
    pub(super) emission: Vec<f64>,
    /// `n(s, o, s')` at `[(o * K + s) * K + s']`; after the E-step, before the M-step's product
    /// with `M_o`, the sum of `a_t(s) b_{t+1}(s') / c_t` over the steps of code `o`.
    pub(super) pairs: Vec<f64>,
}

impl Expected {
    pub(super) fn zeros(k: usize, pairs: usize) -> Expected {
        Expected {
            states: k,
            initial: vec![0.0; k],
            emission: vec![0.0; k * pairs],
            pairs: vec![0.0; pairs * k * k],
        }
    }

    fn clear(&mut self) {
        self.initial.fill(0.0);
        self.emission.fill(0.0);
        self.pairs.fill(0.0);
    }

    /// The counts of a hard state assignment (`states[e][t]` for step `t` of episode `e`).
    pub(super) fn counted(k: usize, data: &EmData, assignment: &[Vec<usize>]) -> Expected {
        let mut n = Expected::zeros(k, data.alphabet.pairs());
        for (codes, states) in data.episodes.iter().zip(assignment) {
            if let Some(&s0) = states.first() {
                n.initial[s0] += 1.0;
            }
            for (t, (&o, &s)) in codes.iter().zip(states).enumerate() {
                let o = o as usize;
                n.emission[o * k + s] += 1.0;
                if let Some(&next) = states.get(t + 1) {
                    n.pairs[(o * k + s) * k + next] += 1.0;
                }
            }
        }
        n
    }
}

/// Buffers of the E-step, sized for the longest episode, reused across iterations.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    forward: Vec<f64>,
    scale: Vec<f64>,
}

impl Workspace {
    fn ready(&mut self, k: usize, data: &EmData) {
        let longest = data.episodes.iter().map(Vec::len).max().unwrap_or(0);
        if self.scale.len() < longest {
            self.scale.resize(longest, 0.0);
        }
        if self.forward.len() < longest * k {
            self.forward.resize(longest * k, 0.0);
        }
    }
}

/// One EM iteration: returns the re-estimated model and the penalised log-likelihood of `model`
/// (the objective at the parameters the E-step used). EM guarantees the returned model's objective
/// is at least as high.
pub fn em_iteration(
    model: &Iohmm,
    data: &EmData,
    priors: Priors,
    workspace: &mut Workspace,
) -> (Iohmm, f64) {
    let mut expected = Expected::zeros(model.states, model.alphabet.pairs());
    let log_likelihood = e_step(model, data, workspace, &mut expected);
    let objective = log_likelihood + log_prior(model, priors, &data.pooled);
    (
        m_step(model, &mut expected, priors, &data.pooled),
        objective,
    )
}

/// The penalised objective of a model on data: log-likelihood plus log-prior.
pub fn objective(model: &Iohmm, data: &EmData, priors: Priors) -> f64 {
    let ll: f64 = data
        .episodes
        .iter()
        .map(|e| model.log_likelihood(e.iter().map(|&o| o as usize)))
        .sum();
    ll + log_prior(model, priors, &data.pooled)
}

/// `sum e m(y|x) ln P(y|s,x) + sum a ln P(s'|s,o) + sum a ln P(s_0)`.
pub(super) fn log_prior(model: &Iohmm, priors: Priors, pooled: &[f64]) -> f64 {
    let k = model.states;
    let (actions, pairs) = (model.alphabet.actions(), model.alphabet.pairs());
    let mut total = 0.0;
    for row in model.emission.chunks_exact(pairs) {
        for (&m, &p) in pooled.iter().zip(row) {
            total += priors.emission * m * p.ln();
        }
    }
    let ln_sum = |v: &[f64]| v.iter().map(|p| p.ln()).sum::<f64>();
    let transitions = match priors.inputs {
        TransitionInputs::PerceptionAndAction => ln_sum(&model.transition),
        // One prior per tied row: the rows of perception 0 stand for all.
        TransitionInputs::Action => (0..k)
            .map(|s| ln_sum(&model.transition[s * pairs * k..][..actions * k]))
            .sum(),
    };
    total + priors.transition * (transitions + ln_sum(&model.initial))
}

/// Accumulates the expected counts of every episode into `expected` (cleared first) and returns
/// the log-likelihood of the data.
pub(super) fn e_step(
    model: &Iohmm,
    data: &EmData,
    workspace: &mut Workspace,
    expected: &mut Expected,
) -> f64 {
    let k = model.states;
    workspace.ready(k, data);
    expected.clear();
    let mut total = 0.0;
    for codes in &data.episodes {
        total += with_width!(k, |w| episode(w, model, codes, workspace, expected));
    }
    total
}

/// Forward-backward over one episode (see the module notes), adding its posteriors to `expected`.
#[inline(always)]
fn episode<W: Width>(
    w: W,
    model: &Iohmm,
    codes: &[u32],
    ws: &mut Workspace,
    expected: &mut Expected,
) -> f64 {
    let k = w.get();
    let m_len = codes.len();
    if m_len == 0 {
        return 0.0;
    }
    let forward = &mut ws.forward[..m_len * k];
    let scale = &mut ws.scale[..m_len];
    forward[..k].copy_from_slice(&model.initial);
    // The log-likelihood as a mantissa in [1, 2) and a power of two, so no logarithm per step.
    let (mut mantissa, mut exponent) = (1.0f64, 0i64);
    let mut impossible = false;
    for t in 0..m_len {
        let o = codes[t] as usize;
        let mut next_buf =
            forward_product(w, &forward[t * k..][..k], &model.step[o * k * k..][..k * k]);
        let next = next_buf.as_mut();
        let c = lane_sum(&next[..k]);
        if !(c > 0.0 && c.is_finite()) {
            // Only a model with zero probabilities (never EM's: its priors are positive) gets
            // here; the episode adds nothing and its likelihood is 0.
            impossible = true;
            break;
        }
        scale[t] = c;
        mantissa *= c;
        let e = biased_exponent(mantissa);
        exponent += e as i64 - 1023;
        mantissa *= inverse_power(e);
        if t + 1 < m_len {
            let inv = 1.0 / c;
            let a = &mut forward[(t + 1) * k..][..k];
            for u in 0..k {
                a[u] = next[u] * inv;
            }
        }
    }
    if impossible {
        return f64::NEG_INFINITY;
    }
    // Backward, accumulating as it goes.
    let mut beta_buf = w.zeros();
    let beta = beta_buf.as_mut();
    {
        let t = m_len - 1;
        let o = codes[t] as usize;
        let inv = 1.0 / scale[t];
        let a = &forward[t * k..][..k];
        let acc = &mut expected.emission[o * k..][..k];
        for s in 0..k {
            beta[s] = model.emission[s * model.alphabet.pairs() + o] * inv;
            acc[s] += a[s] * beta[s];
        }
    }
    for t in (0..m_len - 1).rev() {
        let o = codes[t] as usize;
        let inv = 1.0 / scale[t];
        let a = &forward[t * k..][..k];
        // The pair sums: the outer product `a_t (x) b_{t+1} / c_t`, row by row.
        let pairs = &mut expected.pairs[o * k * k..][..k * k];
        for s in 0..k {
            let weight = a[s] * inv;
            let acc = &mut pairs[s * k..][..k];
            for u in 0..k {
                acc[u] += weight * beta[u];
            }
        }
        // `b_t = M_o b_{t+1} / c_t`: the forward product along the rows of the transpose (a
        // product's factors commute exactly, so the order of the old `column * b` is kept).
        let mut previous_buf = forward_product(w, beta, &model.step_t[o * k * k..][..k * k]);
        let previous = previous_buf.as_mut();
        let acc = &mut expected.emission[o * k..][..k];
        for s in 0..k {
            beta[s] = previous[s] * inv;
            acc[s] += a[s] * beta[s];
        }
    }
    for s in 0..k {
        expected.initial[s] += forward[s] * beta[s];
    }
    mantissa.ln() + exponent as f64 * std::f64::consts::LN_2
}

/// The MAP re-estimate from expected counts (see the module notes); `model`'s `step` matrices turn
/// the E-step's pair sums into pair counts.
pub(super) fn m_step(
    model: &Iohmm,
    expected: &mut Expected,
    priors: Priors,
    pooled: &[f64],
) -> Iohmm {
    for (p, &m) in expected.pairs.iter_mut().zip(&model.step) {
        *p *= m;
    }
    estimate(
        &model.label,
        model.memory,
        &model.alphabet,
        expected,
        priors,
        pooled,
        model.held_out.clone(),
    )
}

/// The MAP parameters of counts `n` (pair counts already final).
pub(super) fn estimate(
    label: &str,
    memory: crate::agents::MemoryModel,
    alphabet: &Arc<Alphabet>,
    n: &Expected,
    priors: Priors,
    pooled: &[f64],
    held_out: Vec<f64>,
) -> Iohmm {
    let k = n.states;
    let a = priors.transition;
    let total0: f64 = n.initial.iter().sum();
    let initial = n
        .initial
        .iter()
        .map(|&c| (c + a) / (total0 + k as f64 * a))
        .collect();
    let (rows, actions, pairs) = (alphabet.rows(), alphabet.actions(), alphabet.pairs());
    let mut emission = vec![0.0; k * pairs];
    let mut row = [0.0; crate::world::MAX_ACTIONS];
    for s in 0..k {
        for x in 0..rows {
            let base = s * pairs + x * actions;
            for (y, r) in row[..actions].iter_mut().enumerate() {
                *r = n.emission[(x * actions + y) * k + s];
            }
            let total: f64 = row[..actions].iter().sum::<f64>() + priors.emission;
            for y in 0..actions {
                emission[base + y] = (row[y] + priors.emission * pooled[x * actions + y]) / total;
            }
        }
    }
    let mut transition = vec![0.0; k * pairs * k];
    let mut pooled_row = vec![0.0; k];
    for s in 0..k {
        for y in 0..actions {
            if priors.inputs == TransitionInputs::Action {
                pooled_row.fill(0.0);
                for x in 0..rows {
                    let o = x * actions + y;
                    for (p, &c) in pooled_row.iter_mut().zip(&n.pairs[(o * k + s) * k..][..k]) {
                        *p += c;
                    }
                }
            }
            for x in 0..rows {
                let o = x * actions + y;
                let row = match priors.inputs {
                    TransitionInputs::Action => &pooled_row[..],
                    TransitionInputs::PerceptionAndAction => &n.pairs[(o * k + s) * k..][..k],
                };
                let total: f64 = row.iter().sum::<f64>() + k as f64 * a;
                let out = &mut transition[(s * pairs + o) * k..][..k];
                for (d, &c) in out.iter_mut().zip(row) {
                    *d = (c + a) / total;
                }
            }
        }
    }
    Iohmm::from_checked(
        label,
        memory,
        alphabet.clone(),
        initial,
        emission,
        transition,
        held_out,
    )
}
