//! Random schemas and traces for the property tests of the hidden-state learners (ctx, smm,
//! iohmm): the range of 1-12 features of 2-6 values and 2-9 actions.

use crate::trace::{Observation, Trace};
use crate::world::{Action, Feature, Perception, Schema};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Features `f0, f1, ..` (feature `i` with `values[i]` values `v0, v1, ..`) and actions
/// `a0, a1, ..`.
pub(crate) fn schema(values: &[usize], actions: usize) -> Arc<Schema> {
    let features = values
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let names: Vec<String> = (0..n).map(|v| format!("v{v}")).collect();
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            Feature::new(format!("f{i}"), &refs)
        })
        .collect();
    let actions = (0..actions).map(|a| format!("a{a}")).collect();
    Arc::new(Schema::new("random", features, actions).expect("a valid schema"))
}

/// A random schema: 1-12 features of 2-6 values, 2-9 actions.
pub(crate) fn arb_schema() -> impl Strategy<Value = Arc<Schema>> {
    (prop::collection::vec(2usize..=6, 1..=12), 2usize..=9).prop_map(|(v, a)| schema(&v, a))
}

/// `len` observations of `schema` from `seed`: the perceptions drawn from a pool of eight (so
/// contexts repeat), the action mostly a function of the perception and the previous action (so
/// there is something to learn), and with `unknown` now and then the schema's unknown perception.
pub(crate) fn trace(schema: &Arc<Schema>, len: usize, seed: u64, unknown: bool) -> Trace {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let pool: Vec<Perception> = (0..8)
        .map(|_| {
            let codes: Vec<u32> = schema
                .features()
                .iter()
                .map(|f| rng.random_range(0..f.values.len() as u32))
                .collect();
            schema.encode(&codes)
        })
        .collect();
    let ny = schema.action_count();
    let mut last = 0usize;
    let observations = (0..len)
        .map(|_| {
            let i = rng.random_range(0..pool.len());
            let x = if unknown && rng.random_range(0..10) == 0 {
                schema.unknown()
            } else {
                pool[i]
            };
            let y = if rng.random_range(0..4) == 0 {
                rng.random_range(0..ny)
            } else {
                (i + last) % ny
            };
            last = y;
            Observation::new(x, Action::new(y as u8))
        })
        .collect();
    Trace {
        observations,
        positions: None,
        poses: None,
        meta: Default::default(),
        schema: schema.clone(),
    }
}

/// `d` is a distribution over the schema's `actions` actions: non-negative, summing to one, zero
/// past them.
pub(crate) fn is_distribution(d: &crate::agents::ActionDist, actions: usize) -> bool {
    let sum: f64 = d[..actions].iter().sum();
    (sum - 1.0).abs() < 1e-9
        && d[..actions].iter().all(|p| p.is_finite() && *p >= 0.0)
        && d[actions..].iter().all(|&p| p == 0.0)
}

/// The properties every sequence model must have on any schema, checked on `test` (a trace of
/// `m`'s schema): the model states its schema; each step's log-probability is finite and at most
/// 0 and they sum to the score; every distribution its agent gives (following the trace) is one
/// over the schema's actions and zero past them; acting gives the schema's actions; the model file
/// round-trips byte for byte and the model read back scores alike.
pub(crate) fn check_sequence_model(
    m: crate::learn::AnyModel,
    schema: &Arc<Schema>,
    test: &Trace,
    seed: u64,
) -> Result<(), TestCaseError> {
    use crate::learn::AnyModel;
    let b = m.as_behaviour();
    prop_assert_eq!(&*b.schema(), &**schema);
    let sm = m.as_sequence_model().expect("a sequence model");
    let steps = sm.step_log_probs(test);
    prop_assert_eq!(steps.len(), test.len());
    prop_assert!(
        steps.iter().all(|l| l.is_finite() && *l <= 0.0),
        "{:?}",
        steps
    );
    let score = sm.score(test).log_prob;
    let sum: f64 = steps.iter().sum();
    prop_assert!(
        (score - sum).abs() < 1e-9 * (1.0 + sum.abs()),
        "{} {}",
        score,
        sum
    );
    let ny = schema.action_count();
    let mut agent = b.agent(seed);
    for o in &test.observations {
        let d = agent.action_probs(o.perception);
        prop_assert!(is_distribution(&d, ny), "{:?}", d);
        agent.observe(o.perception, o.action);
    }
    let mut acting = b.agent(seed);
    for o in &test.observations {
        prop_assert!(acting.step(o.perception).index() < ny);
    }
    let text = m.to_json().unwrap();
    let back = AnyModel::from_json(std::str::from_utf8(&text).unwrap(), "r.json").unwrap();
    prop_assert_eq!(back.to_json().unwrap(), text);
    prop_assert_eq!(
        back.as_sequence_model().unwrap().score(test),
        sm.score(test)
    );
    Ok(())
}
