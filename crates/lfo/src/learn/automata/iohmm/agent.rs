//! The IOHMM as a behaviour (a clone acting from its belief), a sequence model (recognition's
//! score) and a model file.

use super::alphabet::Alphabet;
use super::model::Iohmm;
use crate::agents::{ActionDist, Behaviour, MemoryModel, Strategy, sample};
use crate::learn::model_file::StoredModel;
use crate::learn::{
    Score, SequenceModel, StepFactors, Structure, log_probs_of_steps, score_and_log_probs_of_steps,
    score_of_steps,
};
use crate::trace::Trace;
use crate::world::{Action, Perception, Schema};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A clone of an IOHMM: its belief over the hidden states, updated by Bayes on each action it
/// takes or sees and by the transition; it acts by sampling `sum_s b(s) P(y | s, x)`.
#[derive(Debug, Clone)]
pub struct IohmmAgent<'m> {
    model: &'m Iohmm,
    belief: Vec<f64>,
    scratch: Vec<f64>,
    rng: ChaCha8Rng,
}

impl<'m> IohmmAgent<'m> {
    pub fn new(model: &'m Iohmm, seed: u64) -> Self {
        IohmmAgent {
            model,
            belief: model.initial().to_vec(),
            scratch: vec![0.0; model.states()],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The current belief `P(s_t | what was seen so far)`.
    pub fn belief(&self) -> &[f64] {
        &self.belief
    }
}

impl Strategy for IohmmAgent<'_> {
    fn name(&self) -> &str {
        self.model.label()
    }

    fn reset(&mut self, seed: u64) {
        self.belief.copy_from_slice(self.model.initial());
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    fn step(&mut self, x: Perception) -> Action {
        let y = sample(&self.action_probs(x), self.rng.random::<f64>());
        self.observe(x, y);
        y
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        self.model
            .action_distribution(&self.belief, self.model.alphabet().row(x))
    }

    fn observe(&mut self, x: Perception, y: Action) {
        let o = self.model.alphabet().code(x, y);
        self.model
            .update_belief(&mut self.belief, o, &mut self.scratch);
    }

    fn is_stochastic(&self) -> bool {
        true
    }
}

impl Behaviour for Iohmm {
    fn label(&self) -> &str {
        Iohmm::label(self)
    }

    /// It samples: even a deterministic strategy's clone keeps the small probabilities its priors
    /// give, which is what its belief is worth on a new map.
    fn is_stochastic(&self) -> bool {
        true
    }

    fn agent(&self, seed: u64) -> Box<dyn Strategy + '_> {
        Box::new(IohmmAgent::new(self, seed))
    }

    fn schema(&self) -> Arc<Schema> {
        Iohmm::schema(self).clone()
    }
}

fn codes<'t>(model: &'t Iohmm, trace: &'t Trace) -> impl Iterator<Item = usize> + 't {
    let alphabet = model.alphabet();
    trace
        .observations
        .iter()
        .map(|o| alphabet.code(o.perception, o.action))
}

/// `ln P(y_t | y_<t, x_<=t)` per observation, no next-perception term (the map gives the
/// perception, as for the transducer).
impl StepFactors for Iohmm {
    fn for_each_log_prob(&self, trace: &Trace, f: impl FnMut(usize, f64)) {
        self.for_each_step_log_likelihood(codes(self, trace), f);
    }
}

/// The score is the sum of the step factors, in order (one pass gives recognition both; the
/// same likelihood without a logarithm per step is [`Iohmm::log_likelihood`], which training's
/// held-out choice of `K` uses).
impl SequenceModel for Iohmm {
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
        let k = self.states();
        let shape = match self.held_out().len() {
            0 => format!("K={k} hidden states (given)"),
            n => format!("K={k} hidden states (held-out best of K=1..{n})"),
        };
        Structure {
            states: Some(k),
            shape,
        }
    }
}

/// `"params": {"states": K, "held_out": [per K tried]}`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct IohmmFileParams {
    states: usize,
    held_out: Vec<f64>,
}

/// `"counts"` (probabilities, despite the name the format gives the field): `perceptions` (the
/// codes that have rows, ascending; absent when every perception of the schema has one),
/// `initial` (K values), `emission` (one row of `|Y|` per state and perception row, state-major),
/// `transition` (one row of K per state, perception row and action, in that order).
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct IohmmFileCounts {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    perceptions: Option<Vec<u32>>,
    initial: Vec<f64>,
    emission: Vec<Vec<f64>>,
    transition: Vec<Vec<f64>>,
}

impl StoredModel for Iohmm {
    type Params = IohmmFileParams;
    type Counts = IohmmFileCounts;

    fn memory(&self) -> MemoryModel {
        Iohmm::memory(self)
    }

    fn parts(&self) -> (IohmmFileParams, IohmmFileCounts) {
        (
            IohmmFileParams {
                states: self.states(),
                held_out: self.held_out().to_vec(),
            },
            IohmmFileCounts {
                perceptions: self.alphabet().seen().map(<[u32]>::to_vec),
                initial: self.initial().to_vec(),
                emission: self
                    .emission()
                    .chunks_exact(self.alphabet().actions())
                    .map(<[f64]>::to_vec)
                    .collect(),
                transition: self
                    .transition()
                    .chunks_exact(self.states())
                    .map(<[f64]>::to_vec)
                    .collect(),
            },
        )
    }

    fn from_parts(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        params: IohmmFileParams,
        counts: IohmmFileCounts,
    ) -> std::result::Result<Iohmm, String> {
        let alphabet = Arc::new(Alphabet::from_file(schema, counts.perceptions)?);
        let (rows, actions, pairs) = (alphabet.rows(), alphabet.actions(), alphabet.pairs());
        let k = params.states;
        if counts.initial.len() != k {
            return Err(format!(
                "params say {k} states, the initial distribution has {}",
                counts.initial.len()
            ));
        }
        if counts.emission.len() != k * rows {
            return Err(format!(
                "{} emission rows; {k} states need {} (one per state and perception)",
                counts.emission.len(),
                k * rows
            ));
        }
        if let Some(r) = counts.emission.iter().position(|row| row.len() != actions) {
            return Err(format!(
                "emission row {r} has {} entries, not {actions} (one per action)",
                counts.emission[r].len()
            ));
        }
        if counts.transition.len() != k * pairs {
            return Err(format!(
                "{} transition rows; {k} states need {} (one per state, perception and action)",
                counts.transition.len(),
                k * pairs
            ));
        }
        if let Some(r) = counts.transition.iter().position(|row| row.len() != k) {
            return Err(format!(
                "transition row {r} has {} entries, not {k}",
                counts.transition[r].len()
            ));
        }
        Iohmm::new(
            label,
            memory,
            alphabet,
            counts.initial,
            counts.emission.concat(),
            counts.transition.concat(),
            params.held_out,
        )
    }

    fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        Some(self)
    }
}
