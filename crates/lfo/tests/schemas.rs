//! Every registered learner on random observation schemas (issue 9): training and scoring never
//! fail or panic, every action distribution sums to one over the schema's actions and is zero past
//! them, a trace's score is the sum of its steps', and a model file reads back as the same model
//! of the same schema.

use lfo::agents::{MemoryModel, Strategy as _};
use lfo::learn::{AnyModel, Encoding, LearnerKind, LearnerSettings, train};
use lfo::trace::Trace;
use lfo::world::{MAX_ACTIONS, Perception};
use proptest::prelude::*;

mod common;
use common::schemas::schema_traces;

/// Checks one trained model against the schema of its training traces on `test`, a trace of that
/// schema with the unknown perception inserted (once more).
fn check(kind: LearnerKind, model: &AnyModel, training: &[Trace]) -> Result<(), TestCaseError> {
    let schema = training[0].schema.clone();
    let behaviour = model.as_behaviour();
    prop_assert_eq!(
        behaviour.schema().difference(&schema),
        None,
        "{}",
        kind.name()
    );
    let ny = schema.action_count();
    let mut test = training[0].clone();
    let mut unknown = test.observations[0];
    unknown.perception = schema.unknown();
    test.observations.insert(test.len() / 2, unknown);
    let mut agent = behaviour.agent(7);
    for o in &test.observations {
        let d = agent.action_probs(o.perception);
        let sum: f64 = d[..ny].iter().sum();
        prop_assert!(
            (sum - 1.0).abs() < 1e-9,
            "{}: sums to {sum}: {d:?}",
            kind.name()
        );
        prop_assert!(
            d.iter().all(|p| p.is_finite() && *p >= 0.0),
            "{}: {d:?}",
            kind.name()
        );
        prop_assert!(
            d[ny..MAX_ACTIONS].iter().all(|&p| p == 0.0),
            "{}: {d:?}",
            kind.name()
        );
        agent.observe(o.perception, o.action);
    }
    // Acting on the schema's perceptions gives the schema's actions.
    agent.reset(3);
    for x in 0..schema.perception_count().min(50) {
        prop_assert!(
            agent.step(Perception::new(x)).index() < ny,
            "{}",
            kind.name()
        );
    }
    if let Some(m) = model.as_sequence_model() {
        let score = m.score(&test);
        prop_assert!(
            score.log_prob.is_finite() && score.log_prob <= 1e-9,
            "{}",
            kind.name()
        );
        let steps: f64 = m.step_log_probs(&test).iter().sum();
        prop_assert!(
            (steps - score.log_prob).abs() <= 1e-9 * score.log_prob.abs().max(1.0),
            "{}: steps sum to {steps}, score {}",
            kind.name(),
            score.log_prob
        );
    }
    let json = model
        .to_json()
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let text = String::from_utf8(json.clone()).unwrap();
    let back = AnyModel::from_json(&text, "model.json")
        .map_err(|e| TestCaseError::fail(format!("{}: {e}", kind.name())))?;
    prop_assert_eq!(back.as_behaviour().schema().difference(&schema), None);
    prop_assert!(
        back.to_json().unwrap() == json,
        "{}: not byte-identical",
        kind.name()
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn every_learner_trains_scores_and_round_trips_on_random_schemas(
        (_schema, traces) in schema_traces(),
        model3 in any::<bool>(),
    ) {
        let memory = if model3 { MemoryModel::MODEL3 } else { MemoryModel::MODEL1 };
        // A value the schema does not list, in training too (a trace read with a given schema).
        let mut traces = traces;
        let schema = traces[0].schema.clone();
        let mut unknown = traces[0].observations[0];
        unknown.perception = schema.unknown();
        let at = traces[0].len() / 2;
        traces[0].observations.insert(at, unknown);
        let settings = LearnerSettings::default();
        for kind in LearnerKind::ALL {
            let model = train(kind, &settings, memory, Encoding::OneHot, &traces, "b")
                .map_err(|e| TestCaseError::fail(format!("{}: {e}", kind.name())))?;
            check(kind, &model, &traces)?;
        }
    }
}
