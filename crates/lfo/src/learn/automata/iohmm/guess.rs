//! Structured starting points for EM: a hard state assignment from the history, counted into MAP
//! parameters, so EM starts at a deterministic machine that already explains most of the data
//! rather than at random (local optima are the IOHMM's known weakness).

use super::em::{EmData, Expected, Priors, estimate};
use super::model::Iohmm;
use crate::agents::MemoryModel;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

/// Which history key names a step's starting state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Guess {
    /// The last action and the action of the run before the current run of equal actions (a
    /// heading and the last turn: enough for a sweep with a hidden side, and for any behaviour whose
    /// state changes only when its action does).
    Runs,
    /// The last action alone (the context model's `y_{t-1}`).
    LastAction,
}

impl Guess {
    /// The guesses in the order restarts take them.
    pub const ALL: [Guess; 2] = [Guess::Runs, Guess::LastAction];
}

/// The key of every step of an episode of `actions` actions: the history before the step,
/// `last * (actions + 1) + before`, `actions` standing for "no action yet".
fn keys(codes: &[u32], actions: usize, guess: Guess) -> impl Iterator<Item = usize> + '_ {
    let none = actions;
    let (mut last, mut before) = (none, none);
    codes.iter().map(move |&o| {
        let key = match guess {
            Guess::Runs => last * (actions + 1) + before,
            Guess::LastAction => last * (actions + 1) + none,
        };
        let y = o as usize % actions;
        if y != last {
            before = last;
            last = y;
        }
        key
    })
}

/// A hard assignment of `k` states: the `k` most frequent keys (ties by key) get a state each, in
/// order of frequency; a step of a rarer key takes the state of the most frequent kept key with the
/// same last action, else state 0.
pub fn assignment(data: &EmData, k: usize, guess: Guess) -> Vec<Vec<usize>> {
    let actions = data.alphabet.actions();
    let key_count = (actions + 1) * (actions + 1);
    let mut counts = vec![0usize; key_count];
    for codes in &data.episodes {
        for key in keys(codes, actions, guess) {
            counts[key] += 1;
        }
    }
    let mut order: Vec<usize> = (0..key_count).filter(|&key| counts[key] > 0).collect();
    order.sort_by_key(|&key| (std::cmp::Reverse(counts[key]), key));
    order.truncate(k);
    let state_of: Vec<usize> = (0..key_count)
        .map(|key| {
            order
                .iter()
                .position(|&kept| kept == key)
                .or_else(|| {
                    let last = key / (actions + 1);
                    order.iter().position(|&kept| kept / (actions + 1) == last)
                })
                .unwrap_or(0)
        })
        .collect();
    data.episodes
        .iter()
        .map(|codes| {
            keys(codes, actions, guess)
                .map(|key| state_of[key])
                .collect()
        })
        .collect()
}

/// The MAP parameters of a hard assignment of `k` states (`states[e][t] < k` for every step).
pub fn from_assignment(
    label: &str,
    memory: MemoryModel,
    data: &EmData,
    k: usize,
    states: &[Vec<usize>],
    priors: Priors,
) -> Iohmm {
    let counts = Expected::counted(k, data, states);
    estimate(
        label,
        memory,
        &data.alphabet,
        &counts,
        priors,
        &data.pooled,
        Vec::new(),
    )
}

/// The model with every distribution mixed with a random one, `(1 - w) p + w q`, `q` drawn from
/// `rng`: a restart's own start near a structured guess.
pub fn perturb(model: &Iohmm, rng: &mut ChaCha8Rng, weight: f64) -> Iohmm {
    let k = model.states;
    let mut mix = |values: &[f64], width: usize| -> Vec<f64> {
        let mut out = values.to_vec();
        for row in out.chunks_exact_mut(width) {
            let q: Vec<f64> = (0..width)
                .map(|_| rng.random::<f64>() + f64::EPSILON)
                .collect();
            let total: f64 = q.iter().sum();
            for (p, qi) in row.iter_mut().zip(q) {
                *p = (1.0 - weight) * *p + weight * qi / total;
            }
        }
        out
    };
    let initial = mix(&model.initial, k);
    let emission = mix(&model.emission, model.alphabet.actions());
    let transition = mix(&model.transition, k);
    Iohmm::from_checked(
        &model.label,
        model.memory,
        model.alphabet.clone(),
        initial,
        emission,
        transition,
        model.held_out.clone(),
    )
}
