//! Learners: from traces to policies (linfa's split: hyperparameters `fit` traces into a model).
//!
//! Every learner's model is an [`agents::Policy`](crate::agents::Policy), so any of them can act as
//! a cloned agent. Models that also score whole traces (the automata) implement [`SequenceModel`],
//! which behaviour recognition needs.

use crate::agents::Policy;
use crate::error::Result;
use crate::trace::Trace;

/// Hyperparameters that can be fitted to traces (each learner's settings, memory model included).
pub trait Learner {
    type Model: Policy;

    /// Trains on traces; each trace is one episode (no context crosses from one to the next).
    fn fit(&self, traces: &[Trace], label: &str) -> Result<Self::Model>;
}

/// The log-likelihood of a trace under a model, in natural log, and how many observations it scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    pub log_prob: f64,
    pub observations: usize,
}

/// A model that gives a probability to a whole trace.
pub trait SequenceModel: Policy {
    /// The log-likelihood of the whole trace.
    fn score(&self, trace: &Trace) -> Score;

    /// Each observation's share of the log-likelihood, one entry per observation: the sum of the first
    /// `t + 1` entries is the log-likelihood of the prefix `o_0 .. o_t`, and the sum of all of them is
    /// `score(trace).log_prob`. Online recognition reads the posterior off these prefix sums.
    fn step_log_probs(&self, trace: &Trace) -> Vec<f64>;
}
