//! How to read a trace file of any schema, and what reading it found.

use super::Trace;
use crate::world::{Map, Schema};
use std::sync::Arc;

/// How [`read_traces_with`](super::read_traces_with) reads a trace file (see docs/formats.md, "Trace
/// files"): against a map, with the feature columns named, with a schema fixed.
#[derive(Debug, Clone, Default)]
pub struct TraceOptions<'m> {
    /// Check positions (and a built-in sensor's perceptions) against this map.
    pub map: Option<&'m Map>,
    /// The feature columns (`--features a,b,c`); the file's other columns are ignored.
    pub features: Option<Vec<String>>,
    /// The schema the file must follow (`--schema FILE`, or a model's): a value it does not list
    /// reads as [`Schema::unknown`], an action it does not list is an error.
    pub schema: Option<Arc<Schema>>,
}

impl<'m> TraceOptions<'m> {
    /// Options that check against `map` and infer or detect everything else.
    pub fn map(map: Option<&'m Map>) -> Self {
        TraceOptions {
            map,
            ..TraceOptions::default()
        }
    }

    /// The same options with this schema fixed.
    pub fn with_schema(mut self, schema: Option<Arc<Schema>>) -> Self {
        self.schema = schema;
        self
    }

    /// The same options with these feature columns.
    pub fn with_features(mut self, features: Option<Vec<String>>) -> Self {
        self.features = features;
        self
    }
}

/// The traces of one file and what reading them found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadReport {
    /// One per episode, all pointing at [`ReadReport::schema`].
    pub traces: Vec<Trace>,
    /// The schema the traces follow: the one given, a built-in sensor's, or the one inferred.
    pub schema: Arc<Schema>,
    /// Feature values the given schema does not list (each read as the unknown perception).
    pub unseen_values: usize,
}
