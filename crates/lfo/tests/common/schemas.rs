//! Random observation schemas and traces of them, for property tests.

use lfo::trace::{Observation, Trace, TraceMeta};
use lfo::world::{Action, Perception};
use proptest::prelude::*;

/// A random schema: 1-12 features of 2-6 values each (words, integers, or both), 2-9 actions.
pub fn schema() -> impl Strategy<Value = lfo::world::Schema> {
    let values = prop::collection::btree_set("[a-z0-9]{1,3}", 2..=6);
    (
        prop::collection::vec(values, 1..=12),
        prop::collection::btree_set("[a-z][a-z_0-9]{0,4}", 2..=9),
    )
        .prop_map(|(features, actions)| {
            let features = features
                .into_iter()
                .enumerate()
                .map(|(i, values)| lfo::world::Feature {
                    name: format!("f{i}"),
                    values: values.into_iter().collect(),
                })
                .collect();
            lfo::world::Schema::new("random", features, actions.into_iter().collect()).unwrap()
        })
}

/// A random schema and traces of it, with positions or not.
pub fn schema_traces() -> impl Strategy<Value = (std::sync::Arc<lfo::world::Schema>, Vec<Trace>)> {
    schema().prop_flat_map(|s| {
        let s = std::sync::Arc::new(s);
        let (xs, ys) = (s.perception_count(), s.action_count() as u8);
        let observation =
            (0..xs, 0..ys).prop_map(|(x, y)| Observation::new(Perception::new(x), Action::new(y)));
        let trace = prop::collection::vec(observation, 1..30);
        let shared = s.clone();
        (
            Just(s),
            prop::collection::vec(trace, 1..4).prop_map(move |traces| {
                traces
                    .into_iter()
                    .map(|observations| Trace {
                        schema: shared.clone(),
                        observations,
                        positions: None,
                        poses: None,
                        meta: TraceMeta::default(),
                    })
                    .collect()
            }),
        )
    })
}
