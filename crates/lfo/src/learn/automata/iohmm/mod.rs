//! An input-output hidden Markov model (Bengio and Frasconi, IEEE Trans. Neural Networks 7(5),
//! 1996): `K` hidden states, `P(s_0)`, `P(y_t | s_t, x_t)` and `P(s_{t+1} | s_t, x_t, y_t)`, the
//! perception `x` the input and the action `y` the output. Each trace is one episode, starting from
//! `P(s_0)`.
//!
//! **Score.** `ln P(y_0 .. y_{m-1} | x_0 .. x_{m-1})`, summed over the hidden paths by the scaled
//! forward algorithm ([`model`]): an action-given-perception log-likelihood like the transducer's,
//! so the two compare on one scale. A clone acts from its belief over the states: `P(y | x) =
//! sum_s b(s) P(y | s, x)`, then Bayes on the action it took or saw and the transition.
//!
//! **Training** ([`em`]): MAP-EM, Baum-Welch with inputs, scaled, with Dirichlet priors (the
//! emission prior leans on the pooled `P(y | x)`, so an unseen `(state, perception)` row is the
//! context model, not uniform). Each `K` runs `restarts` starts from structured guesses
//! ([`guess`]): restart 0 assigns states by the last action and the action before the current run,
//! restart 1 by the last action alone, later restarts perturb those in turn with their own seeded
//! stream
//! (`seed::rng(seed, ["iohmm", "restart", K, r])`, so results do not depend on the thread count).
//! The restart of highest penalised likelihood on the training data wins. A given state assignment
//! (another learner's states) can seed EM instead: [`IohmmParams::fit_from_assignment`].
//!
//! **K** is chosen by held-out likelihood over `1..=max_states`: trained on the first five sixths of
//! every episode, scored on the last sixth of each, continuing from the belief the first part leads
//! to (`ln P(whole) - ln P(first part)`). Holding out the last sixth of every map rather than one whole
//! map: a single map can be degenerate (Crash on the maze loops over four observations), and one
//! map's accident would pick `K` for all. `K` grows from 1 while it pays: a larger `K` is kept only
//! if it gains more than `min_gain` nats per held-out observation over the best smaller one, and
//! the sweep stops after three `K`s in a row without such a gain. BIC is not used: its parameter count (`K*16*4 + K*80*(K-1)` free values) charges
//! for thousands of `(state, perception, action)` rows a behaviour never visits, which the priors
//! fix, so it picks `K = 1` for every strategy on 9000 observations. The chosen `K` then continues
//! EM on all the episodes.

#[macro_use]
mod width;
pub mod agent;
pub mod alphabet;
pub mod em;
pub mod guess;
pub mod model;
#[cfg(test)]
pub(crate) mod test_schemas;

pub use agent::IohmmAgent;
pub use alphabet::Alphabet;
pub use em::{EmData, Priors, TransitionInputs, Workspace, em_iteration, objective};
pub use guess::Guess;
pub use model::{Iohmm, MAX_STATES};

use crate::agents::MemoryModel;
use crate::error::{Error, Result};
use crate::learn::{Encoding, Learner, LearnerParams};
use crate::seed;
use crate::trace::Trace;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Hyperparameters of the [`Iohmm`] learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IohmmParams {
    /// The largest `K` tried when `K` is selected (1 to 32).
    pub max_states: usize,
    /// A fixed `K` (1 to 32) instead of the held-out selection.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub states: Option<usize>,
    /// A larger `K` is chosen only if it raises the held-out log-likelihood per observation by
    /// more than this over the best smaller one (natural log; a finite number >= 0).
    pub min_gain: f64,
    /// EM starts per `K` (at least 1).
    pub restarts: usize,
    /// Most EM iterations per start (at least 1).
    pub iterations: usize,
    /// EM stops when an iteration gains less than this per observation (penalised log-likelihood,
    /// natural log; a finite number >= 0).
    pub tolerance: f64,
    /// Dirichlet pseudo-count of each `(state, perception)` row of `P(y | s, x)`, spread as the
    /// pooled `P(y | x)` (a finite number > 0).
    pub emission_prior: f64,
    /// Dirichlet pseudo-count of each entry of a transition row and of `P(s_0)` (a finite number
    /// > 0).
    pub transition_prior: f64,
    /// What the next state depends on besides the state: the perception and the action
    /// (`perception_and_action`, the default, Bengio and Frasconi's form) or the action alone
    /// (`action`: the rows of every perception tied).
    pub transition_inputs: TransitionInputs,
    #[serde(skip)]
    memory: MemoryModel,
    #[serde(skip)]
    seed: u64,
}

impl Default for IohmmParams {
    fn default() -> Self {
        IohmmParams {
            max_states: 8,
            states: None,
            min_gain: 0.002,
            restarts: 3,
            iterations: 30,
            tolerance: 1e-3,
            emission_prior: 1.0,
            transition_prior: 0.01,
            transition_inputs: TransitionInputs::PerceptionAndAction,
            memory: MemoryModel::MODEL3,
            seed: 0,
        }
    }
}

/// The sweep over `K` stops after this many `K`s in a row without a gain of `min_gain`.
const PATIENCE: usize = 3;

/// The weight of the random distribution a perturbed restart mixes in.
const PERTURBATION: f64 = 0.25;

impl IohmmParams {
    /// The params with this memory model (recorded in the model) and seed (of the restarts).
    pub fn with_run(mut self, memory: MemoryModel, seed: u64) -> Self {
        self.memory = memory;
        self.seed = seed;
        self
    }

    pub fn priors(&self) -> Priors {
        Priors {
            emission: self.emission_prior,
            transition: self.transition_prior,
            inputs: self.transition_inputs,
        }
    }

    /// Every setting in its range; the message names the setting.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Invalid(format!("iohmm: {m}")));
        if !(1..=MAX_STATES).contains(&self.max_states) {
            return bad(format!(
                "max_states must be 1 to {MAX_STATES}, got {}",
                self.max_states
            ));
        }
        if let Some(k) = self.states
            && !(1..=MAX_STATES).contains(&k)
        {
            return bad(format!("states must be 1 to {MAX_STATES}, got {k}"));
        }
        if self.restarts == 0 {
            return bad("restarts must be at least 1".into());
        }
        if self.iterations == 0 {
            return bad("iterations must be at least 1".into());
        }
        for (name, v) in [("tolerance", self.tolerance), ("min_gain", self.min_gain)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be a finite number >= 0, got {v}"));
            }
        }
        for (name, v) in [
            ("emission_prior", self.emission_prior),
            ("transition_prior", self.transition_prior),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be a finite number > 0, got {v}"));
            }
        }
        Ok(())
    }

    /// Trains on traces (each an episode), selecting `K` unless it is fixed.
    pub fn train(&self, traces: &[Trace], label: &str) -> Result<Iohmm> {
        self.validate()?;
        let data = self.data(traces, label)?;
        let (start, held_out) = match self.states {
            Some(k) => (self.best_start(&data, k, label).0, Vec::new()),
            None => self.select(&data, label),
        };
        let mut model = self.run_em(start, &data).0;
        model.held_out = held_out;
        Ok(model)
    }

    /// Trains `K = max + 1` states from a given hard assignment (`states[e][t]` for step `t` of the
    /// `e`-th non-empty trace): the hook for starting from another learner's states (a merged
    /// machine's, a context model's contexts). No restarts and no selection: EM from that start.
    pub fn fit_from_assignment(
        &self,
        traces: &[Trace],
        states: &[Vec<usize>],
        label: &str,
    ) -> Result<Iohmm> {
        self.validate()?;
        let data = self.data(traces, label)?;
        if states.len() != data.episodes.len()
            || states
                .iter()
                .zip(&data.episodes)
                .any(|(s, e)| s.len() != e.len())
        {
            return Err(Error::Invalid(format!(
                "iohmm '{label}': the state assignment must give one state per observation of \
                 each non-empty trace ({} traces)",
                data.episodes.len()
            )));
        }
        let k = states.iter().flatten().max().map_or(1, |&s| s + 1);
        if k > MAX_STATES {
            return Err(Error::Invalid(format!(
                "iohmm '{label}': the state assignment uses {k} states; at most {MAX_STATES}"
            )));
        }
        let start = guess::from_assignment(label, self.memory, &data, k, states, self.priors());
        Ok(self.run_em(start, &data).0)
    }

    /// The episodes of the traces, on their common schema. Not through
    /// [`training_schema`](crate::learn::training_schema): the IOHMM packs no context, so the
    /// memory model (only recorded) must not refuse a schema whose contexts would be too wide.
    fn data(&self, traces: &[Trace], label: &str) -> Result<EmData> {
        let data = EmData::new(traces)?;
        if data.observations() == 0 {
            return Err(Error::Invalid(format!(
                "cannot train iohmm '{label}': no observations"
            )));
        }
        Ok(data)
    }

    /// EM from `start` until an iteration gains less than the tolerance or the iterations run out;
    /// the model returned and its penalised log-likelihood.
    pub fn run_em(&self, start: Iohmm, data: &EmData) -> (Iohmm, f64) {
        let priors = self.priors();
        let mut workspace = Workspace::default();
        let gain = self.tolerance * data.observations() as f64;
        let mut model = start;
        let mut previous = f64::NEG_INFINITY;
        for _ in 0..self.iterations {
            let (next, value) = em_iteration(&model, data, priors, &mut workspace);
            if value - previous <= gain {
                return (model, value);
            }
            previous = value;
            model = next;
        }
        let value = objective(&model, data, priors);
        (model, value)
    }

    /// The start of restart `r` at `K = k`.
    fn start(&self, data: &EmData, k: usize, r: usize, label: &str) -> Iohmm {
        let g = Guess::ALL[r % Guess::ALL.len()];
        let states = guess::assignment(data, k, g);
        let model = guess::from_assignment(label, self.memory, data, k, &states, self.priors());
        if r < Guess::ALL.len() {
            return model;
        }
        let mut rng = seed::rng(
            self.seed,
            &["iohmm", "restart", &k.to_string(), &r.to_string()],
        );
        guess::perturb(&model, &mut rng, PERTURBATION)
    }

    /// The best of the restarts at `K = k` (highest penalised log-likelihood, the first on ties).
    fn best_start(&self, data: &EmData, k: usize, label: &str) -> (Iohmm, f64) {
        let fits: Vec<(Iohmm, f64)> = (0..self.restarts)
            .into_par_iter()
            .map(|r| self.run_em(self.start(data, k, r, label), data))
            .collect();
        best(fits)
    }

    /// Selects `K` by held-out likelihood (module notes); the chosen `K`'s model (trained on the
    /// training part) and the held-out log-likelihood per observation of every `K` tried.
    fn select(&self, data: &EmData, label: &str) -> (Iohmm, Vec<f64>) {
        let Some(train) = training_part(data) else {
            // Too little data to hold any out: the simplest model.
            return (self.best_start(data, 1, label).0, Vec::new());
        };
        let mut held_out = Vec::new();
        let mut chosen: Option<(Iohmm, f64)> = None;
        let mut since_gain = 0;
        for k in 1..=self.max_states {
            let model = self.best_start(&train, k, label).0;
            let score = held_out_score(&model, data, &train);
            held_out.push(score);
            if chosen
                .as_ref()
                .is_none_or(|(_, best)| score > best + self.min_gain)
            {
                chosen = Some((model, score));
                since_gain = 0;
            } else {
                since_gain += 1;
                if since_gain == PATIENCE {
                    break;
                }
            }
        }
        (chosen.expect("K = 1 was tried").0, held_out)
    }
}

impl Learner for IohmmParams {
    type Model = Iohmm;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<Iohmm> {
        self.train(traces, label)
    }
}

impl LearnerParams for IohmmParams {
    const USES_ENCODING: bool = false;
    const SCORES_TRACES: bool = true;

    /// The memory model is recorded in the model (the file header); the seed seeds the restarts.
    fn set_up(&mut self, memory: MemoryModel, _encoding: Encoding, seed: u64) {
        self.memory = memory;
        self.seed = seed;
    }

    fn check(&self) -> Result<()> {
        self.validate()
    }
}

/// The highest objective, the first on ties.
fn best(fits: Vec<(Iohmm, f64)>) -> (Iohmm, f64) {
    let mut best: Option<(Iohmm, f64)> = None;
    for (m, v) in fits {
        if best.as_ref().is_none_or(|(_, b)| v > *b) {
            best = Some((m, v));
        }
    }
    best.expect("at least one restart")
}

/// The training part of the data: the first five sixths of every episode (the held-out part is
/// the rest). `None` when nothing would be held out. The pooled distribution is the training part's.
fn training_part(data: &EmData) -> Option<EmData> {
    let prefixes: Vec<Vec<u32>> = data
        .episodes
        .iter()
        .map(|e| e[..e.len() - e.len() / 6].to_vec())
        .collect();
    let kept: usize = prefixes.iter().map(Vec::len).sum();
    if kept == data.observations() {
        return None;
    }
    let pooled = em::pooled_distribution(&data.alphabet, &prefixes);
    Some(EmData::with_pooled(data.alphabet.clone(), prefixes, pooled))
}

/// The held-out log-likelihood per observation: for each episode, `ln P(held part | training
/// part)` = `ln P(whole episode) - ln P(training part)`, so the held-out steps are scored from the
/// belief the training part leads to, not from a fresh start.
fn held_out_score(model: &Iohmm, data: &EmData, train: &EmData) -> f64 {
    let ll = |e: &[u32]| model.log_likelihood(e.iter().map(|&o| o as usize));
    let total: f64 = data
        .episodes
        .iter()
        .zip(&train.episodes)
        .map(|(whole, part)| ll(whole) - ll(part))
        .sum();
    total / (data.observations() - train.observations()) as f64
}

#[cfg(test)]
mod tests;
