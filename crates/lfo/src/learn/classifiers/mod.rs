//! The classifiers: models over the features of a context (thesis Figure 1), trained on a
//! [`Dataset`](features::Dataset) of distinct contexts with per-action counts.
//!
//! - [`features`]: the encodings, the dataset and [`ClassifierModel`](features::ClassifierModel),
//!   which every classifier's model is.
//! - [`tree`], [`knn`], [`bayes`], [`pnn`], [`mlp`]: one classifier each.

pub mod bayes;
pub mod features;
pub mod knn;
pub mod mlp;
pub mod pnn;
pub mod tree;
