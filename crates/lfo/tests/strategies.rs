//! The strategies hold their thesis types on long random runs; every registered strategy, and two
//! written only here, respects the map, its own distributions and exact trace following; a strategy
//! beyond the thesis's six runs through the experiments; the docs list every registered strategy.

use lfo::agents::{ActionSet, BehaviourType, Rule, Strategy, StrategyInfo, StrategyKind};
use lfo::experiment::{
    CloningSettings, Group, LearnerColumn, Protocol, RecognitionSettings, StrategyRow, TestTrace,
    Trained, run_cloning, run_recognition,
};
use lfo::learn::LearnerSettings;
use lfo::trace::{Trace, record, training_traces};
use lfo::world::{Action, Map, Perception, RandomMapParams, training_map, training_maps};
use proptest::prelude::*;
use std::collections::{BTreeSet, HashMap, HashSet};

/// A random walk that never turns back unless it must: uniform over the free moves other than the
/// reverse of the previous one. Stochastic, and planned (the previous action matters).
#[derive(Debug, Clone, Default)]
struct NoReverseWalk {
    previous: Option<Action>,
}

impl Rule for NoReverseWalk {
    fn options(&self, x: Perception) -> ActionSet {
        let free = ActionSet::free_moves(x);
        match self.previous {
            Some(p) if p != Action::STAND && !free.without(p.opposite()).is_empty() => {
                free.without(p.opposite())
            }
            _ => free,
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        self.previous = Some(y);
    }
    fn reset(&mut self) {
        self.previous = None;
    }
}

static NO_REVERSE_WALK: StrategyInfo = StrategyInfo {
    name: "no_reverse_walk",
    title: "No-reverse Walk",
    stochastic: true,
    behaviour: BehaviourType::Planned,
    twin: None,
    build: |seed| NO_REVERSE_WALK.agent(NoReverseWalk::default(), seed),
};

/// A lawn-mower: mows rows sideways (`across`, starts right), and at a wall moves one row on
/// (`advance`, starts down) and mows back; when the next row is blocked it turns its advance round.
/// Deterministic, with a hidden state the perception does not show.
#[derive(Debug, Clone)]
struct Mower {
    across: Action,
    advance: Action,
}

impl Default for Mower {
    fn default() -> Self {
        Mower {
            across: Action::RIGHT,
            advance: Action::DOWN,
        }
    }
}

impl Rule for Mower {
    fn options(&self, x: Perception) -> ActionSet {
        let order = [
            self.across,
            self.advance,
            self.advance.opposite(),
            self.across.opposite(),
        ];
        ActionSet::first_free(x, &order)
    }
    fn update(&mut self, _: Perception, y: Action) {
        if y == self.advance {
            self.across = self.across.opposite();
        } else if y == self.advance.opposite() {
            self.advance = y;
            self.across = self.across.opposite();
        } else if y == self.across.opposite() {
            self.across = y;
        }
    }
    fn reset(&mut self) {
        *self = Mower::default();
    }
}

static MOWER: StrategyInfo = StrategyInfo {
    name: "mower",
    title: "Mower",
    stochastic: false,
    behaviour: BehaviourType::Planned,
    twin: None,
    build: |seed| MOWER.agent(Mower::default(), seed),
};

/// The registered strategies and the two of this file.
fn every_strategy() -> Vec<StrategyKind> {
    let mut all = StrategyKind::all().to_vec();
    all.push(StrategyKind::new(&NO_REVERSE_WALK));
    all.push(StrategyKind::new(&MOWER));
    all
}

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

fn by_perception(t: &Trace, i: usize) -> u32 {
    t.observations[i].perception.code()
}

fn by_perception_and_previous(t: &Trace, i: usize) -> (u32, Option<Action>) {
    (
        t.observations[i].perception.code(),
        i.checked_sub(1).map(|p| t.observations[p].action),
    )
}

#[test]
fn walk_is_a_function_of_the_perception() {
    let seen = actions_by(&long_runs(StrategyKind::WALK), by_perception);
    assert!(seen.values().all(|a| a.len() == 1), "{seen:?}");
}

#[test]
fn crash_is_a_function_of_perception_and_previous_action() {
    let traces = long_runs(StrategyKind::CRASH);
    let seen = actions_by(&traces, by_perception_and_previous);
    assert!(seen.values().all(|a| a.len() == 1), "{seen:?}");
    // ...and not of the perception alone: the previous action matters.
    assert!(
        actions_by(&traces, by_perception)
            .values()
            .any(|a| a.len() > 1)
    );
}

/// A reactive strategy's actions are a function of the perception; a planned one's are not.
#[test]
fn behaviour_types_show_in_the_traces() {
    for kind in every_strategy().into_iter().filter(|k| !k.is_stochastic()) {
        let reactive = actions_by(&long_runs(kind), by_perception)
            .values()
            .all(|a| a.len() == 1);
        assert_eq!(
            reactive,
            kind.behaviour() == BehaviourType::Reactive,
            "{kind}"
        );
    }
}

#[test]
fn random_strategies_pick_free_moves_and_vary() {
    for kind in every_strategy().into_iter().filter(|k| k.is_stochastic()) {
        let traces = long_runs(kind);
        for t in &traces {
            for o in &t.observations {
                let boxed_in = o.perception.code() == 15;
                assert_eq!(o.action == Action::STAND, boxed_in, "{kind}: {o:?}");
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
    for kind in [StrategyKind::ZIGZAG, StrategyKind::RND_ZIGZAG] {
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
        if kind == StrategyKind::ZIGZAG {
            let visited: HashSet<_> = t.positions.as_ref().unwrap().iter().collect();
            let share = visited.len() as f64 / empty.free_cells() as f64;
            assert!(share > 0.9, "zigzag covered {share:.2} of the empty room");
        }
    }
}

#[test]
fn the_mower_mows_the_empty_room() {
    let empty = training_map("empty").unwrap();
    let t = record(&empty, &mut MOWER.agent(Mower::default(), 0), None, 3000, 1).unwrap();
    let visited: HashSet<_> = t.positions.as_ref().unwrap().iter().collect();
    let share = visited.len() as f64 / empty.free_cells() as f64;
    assert!(
        share > 0.9,
        "the mower covered {share:.2} of the empty room"
    );
}

#[test]
fn deterministic_strategies_are_predicted_exactly_when_followed() {
    // The oracle: a fresh agent following the trace gives the observed action probability 1.
    for kind in every_strategy() {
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

/// The six thesis maps, `steps` observations, a few random maps per group: small enough for a test.
fn small_protocol() -> Protocol {
    Protocol {
        steps: 300,
        group1: 2,
        group2: 3,
        ..Protocol::default()
    }
}

fn test_group(p: &Protocol, group: Group, kinds: &[StrategyKind]) -> Vec<TestTrace> {
    let maps = p.test_maps(group).unwrap();
    let mut out = Vec::new();
    for (i, map) in maps.iter().enumerate() {
        for (j, &k) in kinds.iter().enumerate() {
            let seed = (i * kinds.len() + j) as u64;
            let trace = record(map, &mut k.build(seed), None, p.steps, seed).unwrap();
            out.push(TestTrace {
                strategy: k,
                map_index: i,
                trace,
            });
        }
    }
    out
}

/// Strategies beyond the thesis's six (written only here) run through the recognition and cloning
/// experiments: every table has a row or column per strategy, and recognition still recognises.
#[test]
fn more_than_six_strategies_run_through_the_experiments() {
    let p = small_protocol();
    let kinds = every_strategy();
    assert!(kinds.len() > 6);
    let maps = p.training_maps().unwrap();
    let training: Vec<(StrategyKind, Vec<Trace>)> = kinds
        .iter()
        .map(|&k| (k, training_traces(k, &maps, p.steps, p.seed).unwrap()))
        .collect();
    let group1 = test_group(&p, Group::One, &kinds);
    let group2 = test_group(&p, Group::Two, &kinds);

    let recognition = run_recognition(
        &Trained::default(),
        &RecognitionSettings::default(),
        &LearnerSettings::default(),
        &p,
        &training,
        &group1,
        &group2,
    )
    .unwrap();
    assert!(!recognition.runs.is_empty());
    for run in &recognition.runs {
        assert_eq!(run.distance.cols(), &kinds[..]);
        assert_eq!(run.confusion.rows(), &kinds[..]);
        assert_eq!(run.online.rows(), &kinds[..]);
        for c in 0..kinds.len() {
            let column: f64 = run.confusion.column(c).iter().sum();
            assert!(
                (column - 1.0).abs() < 1e-9,
                "{}: column {c} sums to {column}",
                run.confusion.name()
            );
        }
    }
    // Recognition still works with more candidates: far better than a guess among them.
    for run in &recognition.runs {
        assert!(
            run.confusion_diagonal > 2.0 / kinds.len() as f64,
            "{}: {}",
            run.confusion.name(),
            run.confusion_diagonal
        );
    }

    let maps1 = p.test_maps(Group::One).unwrap();
    let settings = CloningSettings {
        memories: vec![lfo::agents::MemoryModel::MODEL1],
        mc_memories: Vec::new(),
        encodings: CloningSettings::default().encodings[..1].to_vec(),
        reading_study: false,
        ..CloningSettings::default()
    };
    let cloning = run_cloning(
        &Trained::default(),
        &settings,
        &p,
        &training,
        &maps1,
        &group1,
    )
    .unwrap();
    let accuracy = cloning.report.runs[0].accuracy.as_ref().unwrap();
    let oracle = |k| accuracy.get(StrategyRow::Strategy(k), LearnerColumn::Oracle);
    for &k in &kinds {
        let v = oracle(k).unwrap();
        assert!(v > 0.0 && v <= 1.0, "{k}: oracle {v}");
    }
    assert_eq!(oracle(StrategyKind::new(&MOWER)), Some(1.0));
}

/// A test trace of a strategy that has no training traces is refused, not a panic.
#[test]
fn recognition_refuses_a_test_strategy_it_was_not_trained_on() {
    let p = Protocol {
        steps: 50,
        group1: 1,
        group2: 1,
        ..Protocol::default()
    };
    let maps = p.training_maps().unwrap();
    let training = vec![(
        StrategyKind::WALK,
        training_traces(StrategyKind::WALK, &maps, p.steps, p.seed).unwrap(),
    )];
    let kinds = [StrategyKind::WALK, StrategyKind::new(&MOWER)];
    let group1 = test_group(&p, Group::One, &kinds);
    let group2 = test_group(&p, Group::Two, &kinds);
    let err = run_recognition(
        &Trained::default(),
        &RecognitionSettings::default(),
        &LearnerSettings::default(),
        &p,
        &training,
        &group1,
        &group2,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("mower") && err.contains("no training traces"),
        "{err}"
    );
}

/// `docs/strategies.md` documents every registered strategy in its table, and nothing else.
#[test]
fn the_docs_table_lists_every_registered_strategy() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/strategies.md");
    let text = std::fs::read_to_string(path).unwrap();
    let documented: BTreeSet<&str> = text
        .lines()
        .filter_map(|l| l.strip_prefix("| `")?.split_once('`'))
        .map(|(name, _)| name)
        .collect();
    let registered: BTreeSet<&str> = StrategyKind::names().collect();
    assert_eq!(
        documented, registered,
        "the strategy table of docs/strategies.md and the registry differ"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Every distribution sums to 1, a deterministic strategy's is a single action, the action
    /// taken has positive probability, and the agent never enters an obstacle, on any random map.
    /// A second agent following the first one's trace from another seed gives the same
    /// distributions at every step: following is exact.
    #[test]
    fn strategies_respect_the_map_and_are_followed_exactly(
        map_seed in any::<u64>(), seed in any::<u64>(),
        obstacles in 0usize..1500, rects in 0usize..8, rows in 3usize..45, cols in 3usize..65,
    ) {
        let interior = (rows - 2) * (cols - 2);
        let params = RandomMapParams { rows, cols, obstacles: obstacles.min(interior / 2), rects: rects.min(interior / 36), ..RandomMapParams::default() };
        let map = params.generate(map_seed);
        prop_assume!(map.is_ok(), "rectangles left too few free cells");
        let map = map.unwrap();
        for kind in every_strategy() {
            let mut agent = kind.build(0);
            agent.reset(seed);
            let mut follower = kind.build(seed ^ 1);
            let mut pos = map.start().unwrap();
            for _ in 0..400 {
                prop_assert!(!map.is_obstacle(pos));
                let x = map.perceive(pos);
                let dist = agent.action_probs(x);
                prop_assert!((dist.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{kind}: {dist:?}");
                if !kind.is_stochastic() {
                    prop_assert!(dist.contains(&1.0), "{kind} is deterministic: {dist:?}");
                }
                prop_assert_eq!(follower.action_probs(x), dist, "{} followed", kind);
                let y = agent.step(x);
                prop_assert!(dist[y.code() as usize] > 0.0);
                prop_assert!(!x.blocks(y), "{kind} chose a blocked move");
                follower.observe(x, y);
                pos = map.step(pos, y);
            }
        }
    }
}
