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
    fn score(&self, trace: &Trace) -> Score;
}

pub mod bayes;
pub mod features;
pub mod knn;
pub mod mlp;
pub mod pnn;
pub mod tree;

pub use bayes::{NaiveBayes, NaiveBayesModel, NaiveBayesParams};
pub use features::{Classifier, ClassifierModel, Dataset, Encoding};
pub use knn::{Knn, KnnModel, KnnParams};
pub use mlp::{Mlp, MlpModel, RpropParams};
pub use pnn::{Pnn, PnnModel, PnnParams};
pub use tree::{DecisionTree, DecisionTreeModel, DecisionTreeParams};
