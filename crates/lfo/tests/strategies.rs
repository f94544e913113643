//! The six strategies hold their thesis types on long random runs (issue: world and strategies).

use lfo::agents::{Strategy, StrategyKind};
use lfo::trace::{Trace, record};
use lfo::world::{Action, Map, RandomMapParams, training_map, training_maps};
use proptest::prelude::*;
use std::collections::{HashMap, HashSet};

fn long_runs(kind: StrategyKind) -> Vec<Trace> {
    let params = RandomMapParams {
        rects: 3,
        ..RandomMapParams::default()
    };
    let mut maps: Vec<Map> = (0..8).map(|s| params.generate(s).unwrap()).collect();
    maps.extend(training_maps());
    maps.iter()
        .enumerate()
        .map(|(i, m)| record(m, &mut kind.build(0), None, 3000, i as u64).unwrap())
        .collect()
}

/// For each context (given by `key`), the set of actions taken in it.
fn actions_by<K: std::hash::Hash + Eq>(
    traces: &[Trace],
    key: impl Fn(&Trace, usize) -> K,
) -> HashMap<K, HashSet<Action>> {
    let mut seen: HashMap<K, HashSet<Action>> = HashMap::new();
    for t in traces {
        for i in 0..t.len() {
            seen.entry(key(t, i))
                .or_default()
                .insert(t.observations[i].action);
        }
    }
    seen
}

fn by_perception(t: &Trace, i: usize) -> u8 {
    t.observations[i].perception.code()
}

fn by_perception_and_previous(t: &Trace, i: usize) -> (u8, Option<Action>) {
    (
        t.observations[i].perception.code(),
        i.checked_sub(1).map(|p| t.observations[p].action),
    )
}

#[test]
fn walk_is_a_function_of_the_perception() {
    let seen = actions_by(&long_runs(StrategyKind::Walk), by_perception);
    assert!(seen.values().all(|a| a.len() == 1), "{seen:?}");
}

#[test]
fn crash_is_a_function_of_perception_and_previous_action() {
    let traces = long_runs(StrategyKind::Crash);
    let seen = actions_by(&traces, by_perception_and_previous);
    assert!(seen.values().all(|a| a.len() == 1), "{seen:?}");
    // ...and not of the perception alone: the previous action matters.
    assert!(
        actions_by(&traces, by_perception)
            .values()
            .any(|a| a.len() > 1)
    );
}

#[test]
fn random_strategies_pick_free_moves_and_vary() {
    for kind in [
        StrategyKind::RndWalk,
        StrategyKind::RndCrash,
        StrategyKind::RndZigZag,
    ] {
        let traces = long_runs(kind);
        for t in &traces {
            for o in &t.observations {
                let boxed_in = o.perception.code() == 15;
                assert_eq!(o.action == Action::Stand, boxed_in, "{kind}: {o:?}");
                assert!(
                    !o.perception.blocks(o.action),
                    "{kind} moved into an obstacle: {o:?}"
                );
            }
        }
        let seen = actions_by(&traces, by_perception_and_previous);
        assert!(
            seen.values().any(|a| a.len() > 1),
            "{kind} looks deterministic"
        );
    }
}

#[test]
fn zigzag_sweeps_vertically_and_covers_the_empty_room() {
    let empty = training_map("empty").unwrap();
    for kind in [StrategyKind::ZigZag, StrategyKind::RndZigZag] {
        let t = record(&empty, &mut kind.build(0), None, 3000, 1).unwrap();
        let vertical = t
            .observations
            .iter()
            .filter(|o| o.action.is_vertical())
            .count();
        assert!(
            vertical * 10 >= t.len() * 9,
            "{kind}: only {vertical} of {} moves vertical",
            t.len()
        );
        if kind == StrategyKind::ZigZag {
            let visited: HashSet<_> = t.positions.as_ref().unwrap().iter().collect();
            let share = visited.len() as f64 / empty.free_cells() as f64;
            assert!(share > 0.9, "zigzag covered {share:.2} of the empty room");
        }
    }
}

#[test]
fn deterministic_strategies_are_predicted_exactly_when_followed() {
    // The oracle: a fresh agent following the trace gives the observed action probability 1.
    for kind in StrategyKind::ALL {
        for t in long_runs(kind).iter().take(3) {
            let mut follower = kind.build(12345);
            for o in &t.observations {
                let p = follower.action_probs(o.perception)[o.action.code() as usize];
                if kind.is_stochastic() {
                    assert!(p > 0.0, "{kind}: observed action had probability 0");
                } else {
                    assert_eq!(p, 1.0, "{kind}");
                }
                follower.observe(o.perception, o.action);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Every distribution sums to 1, the action taken has positive probability, and the agent never
    /// enters an obstacle, on any random map.
    #[test]
    fn strategies_respect_the_map(
        kind_i in 0usize..6, map_seed in any::<u64>(), seed in any::<u64>(),
        obstacles in 0usize..1500, rects in 0usize..8, rows in 3usize..45, cols in 3usize..65,
    ) {
        let kind = StrategyKind::ALL[kind_i];
        let interior = (rows - 2) * (cols - 2);
        let params = RandomMapParams { rows, cols, obstacles: obstacles.min(interior / 2), rects: rects.min(interior / 36), ..RandomMapParams::default() };
        let map = params.generate(map_seed);
        prop_assume!(map.is_ok(), "rectangles left too few free cells");
        let map = map.unwrap();
        let mut agent = kind.build(0);
        agent.reset(seed);
        let mut pos = map.start().unwrap();
        for _ in 0..400 {
            prop_assert!(!map.is_obstacle(pos));
            let x = map.perceive(pos);
            let dist = agent.action_probs(x);
            prop_assert!((dist.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            let y = agent.step(x);
            prop_assert!(dist[y.code() as usize] > 0.0);
            pos = map.step(pos, y);
        }
    }
}
