//! Learners: from traces to policies (linfa's split: hyperparameters `fit` traces into a model).
//!
//! Every learner's model is an [`agents::Behaviour`](crate::agents::Behaviour): it makes agents that
//! act as the clone and follow a trace. Most are context policies ([`agents::Policy`]); a model that
//! tracks a hidden state is a behaviour without being one. Models that also score whole traces (the
//! automata) implement [`SequenceModel`], which behaviour recognition needs.
//!
//! - [`automata`]: the PFA (and how it acts) and the transducer, with their count stores.
//! - [`classifiers`]: the features and the five classifiers.
//! - [`registry`]: the one list of learners ([`LearnerKind`], [`LearnerSpec`], [`AnyModel`]), their
//!   settings, and the one [`train`] function.
//! - [`tabulated`]: a policy precomputed per context, for fast cloned agents.
//! - [`model_file`]: saving and loading trained models ([`AnyModel`]).

pub mod automata;
pub mod classifiers;
mod memo;
pub mod model_file;
pub mod registry;
pub mod tabulated;

pub use automata::{counts, ctx, iohmm, pfa, pfa_policy, smm, transducer};
pub use classifiers::{bayes, features, knn, mlp, pnn, tree};

pub use bayes::{NaiveBayes, NaiveBayesModel, NaiveBayesParams};
pub use ctx::{CtxModel, CtxParams};
pub use features::{Classifier, ClassifierModel, Dataset, Encoding};
pub use iohmm::{Iohmm, IohmmAgent, IohmmParams};
pub use knn::{Knn, KnnModel, KnnParams};
pub use mlp::{Mlp, MlpModel, RpropParams};
pub use pfa::{Pfa, PfaParams, StateRow};
pub use pfa_policy::{PfaPolicy, PfaPolicyParams, PfaReading};
pub use pnn::{Pnn, PnnModel, PnnParams};
pub use registry::{
    AnyModel, LearnerKind, LearnerParams, LearnerSettings, LearnerSpec, Registered,
    sequence_candidates, train,
};
pub use smm::{Smm, SmmAgent, SmmParams};
pub use tabulated::{Tabulated, fast_agent};
pub use transducer::{Transducer, TransducerParams};
pub use tree::{DecisionTree, DecisionTreeModel, DecisionTreeParams};

use crate::agents::{Behaviour, MemoryModel};
use crate::error::{Error, Result};
use crate::trace::Trace;
use crate::world::Schema;
use std::ops::Range;
use std::sync::Arc;

/// The schema the training traces share and the memory packed for it: every learner's first step.
/// `max_bits` is the widest packed context the learner handles (64 for a learner whose stores
/// decode their 64-bit keys; [`crate::agents::CONTEXT_BITS`] for one that hashes them or decodes the
/// context itself); a wider memory is a clear error naming the widths.
pub fn training_schema(
    traces: &[Trace],
    memory: MemoryModel,
    learner: &str,
    max_bits: u32,
) -> Result<(Arc<Schema>, MemoryModel)> {
    let schema = crate::trace::common_schema(traces)?;
    let sized = memory.for_schema(&schema)?;
    let bits = sized.context_bits();
    if bits > max_bits {
        let c = sized.coding();
        return Err(Error::Invalid(format!(
            "{learner} packs a context into at most {max_bits} bits; memory {memory} of schema '{}'              needs {bits} ({} per perception, {} per action): choose a shorter memory",
            schema.name(),
            c.perception_bits(),
            c.action_bits()
        )));
    }
    Ok((schema, sized))
}

/// Hyperparameters that can be fitted to traces (each learner's settings, memory model included).
pub trait Learner {
    type Model: Behaviour;

    /// Trains on traces; each trace is one episode (no context crosses from one to the next).
    fn fit(&self, traces: &[Trace], label: &str) -> Result<Self::Model>;
}

/// The log-likelihood of a trace under a model, in natural log, and what it was made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    pub log_prob: f64,
    /// The trace length `m`, Equation (6)'s divisor.
    pub observations: usize,
    /// The number of transition factors in `log_prob` (the PFA's `phi` terms, the transducer's
    /// `P(y | context)` terms), the divisor the thesis's printed distances imply.
    pub transitions: usize,
}

/// A model that gives each observation one factor `ln P(y_t | ...)` (the transducer, `ctx`, `smm`):
/// its score and its per-step log-probabilities come from the one loop it implements.
pub(crate) trait StepFactors {
    /// Calls `f(t, ln P(y_t | ...))` for every step of a trace, in order.
    fn for_each_log_prob(&self, trace: &Trace, f: impl FnMut(usize, f64));
}

/// [`SequenceModel::score`] of a [`StepFactors`] model (generic, so that the sum is inlined in the
/// model's loop).
pub(crate) fn score_of_steps(model: &impl StepFactors, trace: &Trace) -> Score {
    let mut log_prob = 0.0;
    model.for_each_log_prob(trace, |_, lp| log_prob += lp);
    Score {
        log_prob,
        observations: trace.len(),
        transitions: trace.len(),
    }
}

/// [`SequenceModel::step_log_probs`] of a [`StepFactors`] model.
pub(crate) fn log_probs_of_steps(model: &impl StepFactors, trace: &Trace) -> Vec<f64> {
    let mut out = vec![0.0; trace.len()];
    model.for_each_log_prob(trace, |t, lp| out[t] = lp);
    out
}

/// [`SequenceModel::score_and_steps`] of a [`StepFactors`] model: one pass, the score summed in the
/// order [`score_of_steps`] sums it, so both are the same to the bit.
pub(crate) fn score_and_log_probs_of_steps(
    model: &impl StepFactors,
    trace: &Trace,
) -> (Score, Vec<f64>) {
    let mut out = vec![0.0; trace.len()];
    let mut log_prob = 0.0;
    model.for_each_log_prob(trace, |t, lp| {
        out[t] = lp;
        log_prob += lp;
    });
    let score = Score {
        log_prob,
        observations: trace.len(),
        transitions: trace.len(),
    };
    (score, out)
}

/// What a sequence model learned, for the study table: its hidden states, if it has them, and the
/// memory shape it reads (`k=2 j=1`, or the history features it chose).
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Structure {
    pub states: Option<usize>,
    pub shape: String,
}

/// A trace prepared by [`SequenceModel::reweighable`].
pub trait Reweighable {
    /// Into `out` (one entry per step of `range`): each step's log-probability, the model adapted
    /// to the steps of `range` before it, step `range.start + i` counted `weights[i]` times (in
    /// [0, 1]); steps outside `range` are not counted (their contexts still are what they were).
    /// A model that does not adapt ignores the weights.
    fn log_probs(&mut self, range: Range<usize>, weights: &[f64], out: &mut [f64]);
}

/// The [`Reweighable`] of a model that does not adapt: its step scores, computed once.
pub(crate) struct FixedSteps(pub(crate) Vec<f64>);

impl Reweighable for FixedSteps {
    fn log_probs(&mut self, range: Range<usize>, _weights: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.0[range]);
    }
}

/// A model that gives a probability to a whole trace.
///
/// Scores of different models are comparable as long as they are log-likelihoods of the same
/// observations; each model's docs say which terms it includes (the PFA's next-state factors, for
/// one, which the action-only models do not have).
pub trait SequenceModel: Behaviour {
    /// The log-likelihood of the whole trace.
    fn score(&self, trace: &Trace) -> Score;

    /// Each observation's share of the log-likelihood, one entry per observation: the sum of the first
    /// `t + 1` entries is the log-likelihood of the prefix `o_0 .. o_t`, and the sum of all of them is
    /// `score(trace).log_prob`. Online recognition reads the posterior off these prefix sums.
    fn step_log_probs(&self, trace: &Trace) -> Vec<f64>;

    /// [`score`](SequenceModel::score) and [`step_log_probs`](SequenceModel::step_log_probs)
    /// together, the same numbers to the bit: recognition with its online posteriors needs both,
    /// and a model that computes them in one pass over the trace saves the second.
    fn score_and_steps(&self, trace: &Trace) -> (Score, Vec<f64>) {
        (self.score(trace), self.step_log_probs(trace))
    }

    /// [`step_log_probs`](SequenceModel::step_log_probs) of a model that adapts to the trace it
    /// scores, with step `s` of the trace counted `weights[s]` times (in [0, 1], one weight per
    /// step) as it adapts: segmentation gives each behaviour the steps in proportion to the
    /// probability that it produced them, so that a model does not learn another behaviour's
    /// steps. All ones is
    /// `step_log_probs`, all zeros the model's training alone. A model that does not adapt (see
    /// [`adapts`](SequenceModel::adapts)) ignores the weights. One pass of
    /// [`reweighable`](SequenceModel::reweighable) over the whole trace.
    fn weighted_step_log_probs(&self, trace: &Trace, weights: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; trace.len()];
        self.reweighable(trace)
            .log_probs(0..trace.len(), weights, &mut out);
        out
    }

    /// The trace made ready to be scored again and again with other weights (segmentation's
    /// rounds and its relabelling score each behaviour dozens of times): what does not depend on
    /// the weights (for `ctx`, each step's context and its training counts) is done once. A model
    /// that does not adapt scores the trace once here and hands out those scores.
    fn reweighable<'a>(&'a self, trace: &'a Trace) -> Box<dyn Reweighable + 'a> {
        Box::new(FixedSteps(self.step_log_probs(trace)))
    }

    /// Whether the model's score of a step depends on the trace's earlier steps beyond its
    /// context or state (the `ctx` learner's prequential scoring).
    fn adapts(&self) -> bool {
        false
    }

    /// What the model learned (states, memory shape).
    fn structure(&self) -> Structure;

    /// The model as a Graphviz graph, when it is a machine of states a reader can look at (the
    /// `smm`); `None` for the others.
    fn diagram(&self) -> Option<String> {
        None
    }
}

#[cfg(test)]
mod tests;
