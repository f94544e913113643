//! The learners on strategies they were not designed around (issue 10): four hidden-state
//! strategies of our own with their random twins (`common::strategies`), each checked for its
//! defining property, then every sequence learner of the registry trained on them on the six
//! training maps and asked to recognise their traces on fresh random maps.
//!
//! `cargo test -p lfo --test generalisation -- --nocapture` prints the confusion diagonals.

mod common;

use common::strategies::{
    Hand, LAWN_MOWER, LawnMower, RND_LAWN_MOWER, RND_WALL_FOLLOWER, SPIRAL, SPIRAL_MAX_LEG,
    STICKY_P, STICKY_WALK, Spiral, UNIFORM_WALK, WALL_FOLLOWER, WALL_LEAVE, WallFollower, WallMode,
    own_strategies,
};
use lfo::agents::{ActionSet, Behaviour, MemoryModel, Rule, Strategy, StrategyKind};
use lfo::eval::follow_log_probs;
use lfo::learn::transducer::Smoothing;
use lfo::learn::{Encoding, LearnerKind, LearnerSettings, SequenceModel, TransducerParams, train};
use lfo::trace::{Trace, record, training_traces};
use lfo::world::{Action, Map, Pos, RandomMapParams, training_maps};
use rayon::prelude::*;

/// The master seed of this suite's maps and traces (its own, not the reproduction's).
const SEED: u64 = 1010;
const STEPS: usize = 1500;
/// Fresh random maps for the recognition traces: one trace per strategy on each.
const TEST_MAPS: usize = 30;
const MEMORIES: [MemoryModel; 3] = [
    MemoryModel::MODEL1,
    MemoryModel::MODEL2,
    MemoryModel::MODEL3,
];

/// The least mean diagonal each sequence learner must reach at Model 3 on the eight strategies
/// (a learner of the registry that scores traces and has no line here fails the suite).
///
/// Measured (seed 1010, 30 maps) at Model 3: pfa 0.629, transducer 0.700, ctx 0.817 (0.787 before
/// its prequential scoring), smm 0.688, iohmm 0.683 (the oracle 0.971); the floors sit a few
/// traces below, so a change that loses recognition on strategies nobody tuned for shows.
const EXPECTED: &[(&str, f64)] = &[
    ("pfa", 0.60),
    ("transducer", 0.65),
    ("ctx", 0.79),
    ("smm", 0.65),
    ("iohmm", 0.65),
];

/// The thesis's random test maps (40 x 60, 300 obstacles, 4 rectangles, connected), from this
/// suite's own seeds.
fn fresh_maps(n: usize, stream: &str) -> Vec<Map> {
    let params = RandomMapParams {
        obstacles: 300,
        rects: 4,
        connected: true,
        ..RandomMapParams::default()
    };
    (0..n)
        .map(|i| {
            params
                .generate(lfo::seed::derive(SEED, &[stream, &i.to_string()]))
                .unwrap()
        })
        .collect()
}

fn room(rows: usize, cols: usize, start: Pos) -> Map {
    Map::walled("room", rows, cols)
        .unwrap()
        .with_start(Some(start))
        .unwrap()
}

/// The probability a fresh agent of `kind` gives each observed action as it follows the trace.
fn follow(kind: StrategyKind, trace: &Trace) -> Vec<f64> {
    follow_log_probs(&mut *kind.agent(77), trace)
        .into_iter()
        .map(f64::exp)
        .collect()
}

#[test]
fn own_strategies_have_exact_distributions_and_follow_traces() {
    let mut maps = fresh_maps(3, "properties");
    maps.extend(training_maps());
    for kind in own_strategies() {
        let twin = kind.twin().expect("every strategy here has a twin");
        assert_eq!(twin.twin(), Some(kind));
        for (i, map) in maps.iter().enumerate() {
            let trace = record(map, &mut kind.build(i as u64), None, 2000, i as u64).unwrap();
            // Every distribution on the way sums to 1 and never moves into an obstacle.
            let mut agent = kind.build(5);
            for o in &trace.observations {
                let d = agent.action_probs(o.perception);
                let total: f64 = d.iter().sum();
                assert!((total - 1.0).abs() < 1e-12, "{kind}: {d:?} sums to {total}");
                for a in Action::MOVES {
                    if o.perception.blocks(a) {
                        assert_eq!(d[a.index()], 0.0, "{kind} {o:?}: {d:?}");
                    }
                }
                if !kind.is_stochastic() {
                    assert!(d.contains(&1.0), "{kind}: a deterministic choice, {d:?}");
                }
                agent.observe(o.perception, o.action);
            }
            for p in follow(kind, &trace) {
                if kind.is_stochastic() {
                    assert!(p > 0.0, "{kind}: its own action had probability 0");
                } else {
                    assert_eq!(p, 1.0, "{kind} does not follow its own trace exactly");
                }
            }
            // The twins differ only at decision points: the random one follows the other's trace.
            let (random, fixed) = if kind.is_stochastic() {
                (kind, twin)
            } else {
                (twin, kind)
            };
            if !fixed.is_stochastic() {
                let t = record(map, &mut fixed.build(0), None, 2000, 0).unwrap();
                assert!(
                    follow(random, &t).iter().all(|&p| p > 0.0),
                    "{random} gives {fixed}'s trace probability 0 on {}",
                    map.name()
                );
            }
        }
    }
}

#[test]
fn the_wall_follower_keeps_a_wall_at_hand_and_leaves_it_after_a_while() {
    let map = room(14, 20, Pos::new(7, 10));
    for random in [false, true] {
        let info = if random {
            &RND_WALL_FOLLOWER
        } else {
            &WALL_FOLLOWER
        };
        let trace = record(&map, &mut StrategyKind::new(info).build(3), None, 4000, 3).unwrap();
        let mut rule = WallFollower::new(random);
        let (mut run, mut longest, mut left, mut hands) = (0u32, 0u32, 0, Vec::new());
        let mut beside_wall = 0;
        let mut alternated = 0;
        for o in &trace.observations {
            assert!(rule.options(o.perception).contains(o.action));
            let (before, heading, next_hand) = (rule.mode(), rule.heading(), rule.next_hand());
            rule.update(o.perception, o.action);
            match (before, rule.mode()) {
                (WallMode::Seek, WallMode::Follow { hand, .. }) => {
                    let both_free = [Hand::Left, Hand::Right]
                        .iter()
                        .all(|h| !o.perception.blocks(h.side(heading)));
                    if both_free && !random {
                        // The deterministic one alternates hands from wall to wall when it can.
                        assert_eq!(hand, next_hand);
                        alternated += 1;
                    }
                    hands.push(hand);
                    run = 1;
                }
                (WallMode::Follow { .. }, WallMode::Follow { .. }) => run += 1,
                (WallMode::Follow { steps, .. }, WallMode::Seek) => {
                    left += usize::from(steps + 1 == WALL_LEAVE);
                    run = 0;
                }
                (WallMode::Seek, WallMode::Seek) => {}
            }
            longest = longest.max(run);
            beside_wall += usize::from(o.perception.code() != 0);
        }
        assert!(
            longest <= WALL_LEAVE,
            "followed one wall for {longest} steps"
        );
        assert!(
            left > 5,
            "left a wall after {WALL_LEAVE} steps only {left} times"
        );
        // In an empty room the wall is the only thing to follow: most steps are beside it (a
        // uniform random walk in this room is beside a wall about a quarter of the time).
        let share = beside_wall as f64 / trace.len() as f64;
        assert!(share > 0.6, "beside a wall {share:.2} of the time");
        assert!(hands.contains(&Hand::Left) && hands.contains(&Hand::Right));
        assert!(
            random || alternated > 10,
            "{alternated} free choices of a hand"
        );
    }
}

#[test]
fn the_lawn_mower_mows_rows_and_turns_only_at_their_ends() {
    let map = room(14, 20, Pos::new(1, 1));
    for (info, random) in [(&LAWN_MOWER, false), (&RND_LAWN_MOWER, true)] {
        let trace = record(&map, &mut StrategyKind::new(info).build(1), None, 3000, 1).unwrap();
        let mut rule = LawnMower::new(random);
        let mut horizontal = 0;
        for o in &trace.observations {
            let (row, _) = rule.state();
            if o.action.is_vertical() {
                assert!(o.perception.blocks(row), "left a row before its end: {o:?}");
            } else {
                horizontal += 1;
            }
            rule.update(o.perception, o.action);
        }
        assert!(
            horizontal * 10 >= trace.len() * 8,
            "{horizontal} horizontal moves"
        );
        if !random {
            let visited: std::collections::HashSet<_> =
                trace.positions.as_ref().unwrap().iter().collect();
            assert_eq!(visited.len(), map.free_cells(), "the mower missed cells");
        }
    }
}

#[test]
fn the_spiral_legs_grow_by_one_every_two_legs_and_restart() {
    let map = room(41, 41, Pos::new(20, 20));
    let trace = record(&map, &mut StrategyKind::new(&SPIRAL).build(0), None, 400, 0).unwrap();
    let mut legs: Vec<u32> = Vec::new();
    let mut last = None;
    for o in &trace.observations {
        if last == Some(o.action) {
            *legs.last_mut().unwrap() += 1;
        } else {
            legs.push(1);
        }
        last = Some(o.action);
    }
    let cycle: Vec<u32> = (1..=SPIRAL_MAX_LEG).flat_map(|l| [l, l]).collect();
    let expected: Vec<u32> = cycle.iter().chain(&cycle).copied().collect();
    assert_eq!(legs[..expected.len()], expected[..]);
    // The random twin turns left at a leg's end like the other, and on open ground never decides.
    let mut rnd = Spiral::new(true);
    let mut det = Spiral::new(false);
    for o in &trace.observations {
        assert_eq!(rnd.options(o.perception), det.options(o.perception));
        rnd.update(o.perception, o.action);
        det.update(o.perception, o.action);
    }
}

#[test]
fn the_sticky_walk_keeps_its_direction_with_probability_p() {
    let x = lfo::world::Perception::from_bits(true, false, false, false);
    let free = ActionSet::free_moves(x).len() as f64;
    let mut sticky = StrategyKind::new(&STICKY_WALK).build(0);
    sticky.observe(x, Action::DOWN);
    let d = sticky.action_probs(x);
    assert!((d[Action::DOWN.index()] - (STICKY_P + (1.0 - STICKY_P) / free)).abs() < 1e-12);
    assert!((d[Action::LEFT.index()] - (1.0 - STICKY_P) / free).abs() < 1e-12);
    assert_eq!(d[Action::UP.index()], 0.0);
    // A blocked last direction: uniform over the free moves.
    sticky.observe(x, Action::UP);
    assert_eq!(sticky.action_probs(x), ActionSet::free_moves(x).uniform());

    // On a long run the repeats match the probabilities the walk states, for both twins.
    let map = room(20, 30, Pos::new(10, 15));
    for info in [&STICKY_WALK, &UNIFORM_WALK] {
        let trace = record(&map, &mut StrategyKind::new(info).build(9), None, 20_000, 9).unwrap();
        let mut follower = StrategyKind::new(info).build(0);
        let (mut expected, mut variance, mut repeats) = (0.0, 0.0, 0usize);
        let mut previous = None;
        for o in &trace.observations {
            if let Some(prev) = previous.filter(|&p: &Action| !o.perception.blocks(p)) {
                let p = follower.action_probs(o.perception)[prev.index()];
                expected += p;
                variance += p * (1.0 - p);
                repeats += usize::from(o.action == prev);
            }
            follower.observe(o.perception, o.action);
            previous = Some(o.action);
        }
        let z = (repeats as f64 - expected) / variance.sqrt();
        assert!(
            z.abs() < 4.0,
            "{}: {repeats} repeats, {expected:.0} expected",
            info.name
        );
        let rate = repeats as f64 / trace.len() as f64;
        if std::ptr::eq(info, &STICKY_WALK) {
            assert!(rate > STICKY_P, "repeat rate {rate:.2}");
        } else {
            assert!(rate < 0.4, "repeat rate {rate:.2}");
        }
    }
}

/// One learner's recognition on the eight strategies at one memory.
struct Recognition {
    learner: String,
    /// `None` for the oracle.
    memory: Option<MemoryModel>,
    /// `confusion[i][j]`: the share of strategy `i`'s test traces recognised as strategy `j`
    /// (ties split evenly).
    confusion: Vec<Vec<f64>>,
    /// The held-out log-likelihood per observation of each strategy's model on its own test traces
    /// (the PFA's includes its next-perception term, so it is not comparable across learners).
    held_out: f64,
}

impl Recognition {
    fn diagonal(&self, i: usize) -> f64 {
        self.confusion[i][i]
    }

    fn mean_diagonal(&self) -> f64 {
        (0..self.confusion.len())
            .map(|i| self.diagonal(i))
            .sum::<f64>()
            / self.confusion.len() as f64
    }
}

/// Scores every test trace against one model per strategy and counts who wins. A sound sequence
/// learner smooths: every trace has a positive probability under every model.
fn recognise(
    learner: String,
    memory: MemoryModel,
    models: &[&dyn SequenceModel],
    tests: &[(usize, Trace)],
) -> Recognition {
    let scores: Vec<(usize, Vec<f64>)> = tests
        .par_iter()
        .map(|(truth, t)| (*truth, models.iter().map(|m| m.score(t).log_prob).collect()))
        .collect();
    for (truth, s) in &scores {
        assert!(
            s.iter().all(|v| v.is_finite()),
            "{learner} {memory}: a trace of strategy {truth} has probability 0 under some model: {s:?}"
        );
    }
    tally(learner, Some(memory), &scores, tests)
}

/// The recognition oracle: each test trace scored by the true strategies' exact likelihoods (an
/// agent of each following it), the ceiling of any learner.
fn oracle(kinds: &[StrategyKind], tests: &[(usize, Trace)]) -> Recognition {
    let scores: Vec<(usize, Vec<f64>)> = tests
        .par_iter()
        .map(|(truth, t)| {
            let s = kinds
                .iter()
                .map(|k| follow_log_probs(&mut *k.agent(0), t).iter().sum())
                .collect();
            (*truth, s)
        })
        .collect();
    tally("oracle".into(), None, &scores, tests)
}

/// The confusion matrix of `(truth, score per candidate)`; ties split evenly.
fn tally(
    learner: String,
    memory: Option<MemoryModel>,
    scores: &[(usize, Vec<f64>)],
    tests: &[(usize, Trace)],
) -> Recognition {
    let n = scores[0].1.len();
    let mut confusion = vec![vec![0.0; n]; n];
    let mut per_truth = vec![0usize; n];
    let own: f64 = scores.iter().map(|(truth, s)| s[*truth]).sum();
    let observations: usize = tests.iter().map(|(_, t)| t.len()).sum();
    for (truth, s) in scores {
        let best = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let winners: Vec<usize> = (0..n).filter(|&j| s[j] == best).collect();
        for &j in &winners {
            confusion[*truth][j] += 1.0 / winners.len() as f64;
        }
        per_truth[*truth] += 1;
    }
    for (row, &count) in confusion.iter_mut().zip(&per_truth) {
        row.iter_mut().for_each(|v| *v /= count as f64);
    }
    Recognition {
        learner,
        memory,
        confusion,
        held_out: own / observations as f64,
    }
}

fn print_table(kinds: &[StrategyKind], results: &[Recognition]) {
    let header: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
    println!(
        "| learner | memory | held-out log-lik./obs. | mean | {} |",
        header.join(" | ")
    );
    println!("|---|---|---|---|{}", "---|".repeat(kinds.len()));
    for r in results {
        let cells: Vec<String> = (0..kinds.len())
            .map(|i| format!("{:.2}", r.diagonal(i)))
            .collect();
        println!(
            "| {} | {} | {:.4} | {:.3} | {} |",
            r.learner,
            r.memory.map_or("-".to_string(), |m| m.to_string()),
            r.held_out,
            r.mean_diagonal(),
            cells.join(" | ")
        );
    }
}

#[test]
fn sequence_learners_recognise_strategies_they_were_not_designed_around() {
    let kinds = own_strategies();
    let maps = training_maps();
    let training: Vec<Vec<Trace>> = kinds
        .par_iter()
        .map(|&k| training_traces(k, &maps, STEPS, SEED).unwrap())
        .collect();
    let test_maps = fresh_maps(TEST_MAPS, "recognition");
    let tests: Vec<(usize, Trace)> = (0..test_maps.len() * kinds.len())
        .into_par_iter()
        .map(|n| {
            let (m, i) = (n / kinds.len(), n % kinds.len());
            let seed = lfo::seed::derive(SEED, &["trace", &n.to_string()]);
            let t = record(&test_maps[m], &mut kinds[i].build(seed), None, STEPS, seed).unwrap();
            (i, t)
        })
        .collect();

    let settings = LearnerSettings::default();
    let mut results = vec![oracle(&kinds, &tests)];
    let learners: Vec<LearnerKind> = LearnerKind::ALL
        .into_iter()
        .filter(|k| k.scores_traces())
        .collect();
    for &kind in &learners {
        for memory in MEMORIES {
            let models: Vec<_> = kinds
                .par_iter()
                .zip(&training)
                .map(|(k, t)| {
                    train(kind, &settings, memory, Encoding::default(), t, k.name()).unwrap()
                })
                .collect();
            let scorers: Vec<&dyn SequenceModel> = models
                .iter()
                .map(|m| m.as_sequence_model().expect("a learner that scores traces"))
                .collect();
            results.push(recognise(kind.name().to_string(), memory, &scorers, &tests));
        }
    }
    // The transducer under Kneser-Ney, beside its default.
    let kn = TransducerParams::default().with_smoothing(Smoothing::KneserNey);
    for memory in MEMORIES {
        let settings = LearnerSettings::default().with(kn).unwrap();
        let models: Vec<_> = kinds
            .par_iter()
            .zip(&training)
            .map(|(k, t)| {
                train(
                    LearnerKind::Transducer,
                    &settings,
                    memory,
                    Encoding::default(),
                    t,
                    k.name(),
                )
                .unwrap()
            })
            .collect();
        let scorers: Vec<_> = models
            .iter()
            .map(|m| m.as_sequence_model().unwrap())
            .collect();
        results.push(recognise(
            "transducer kneser_ney".into(),
            memory,
            &scorers,
            &tests,
        ));
    }
    println!(
        "recognition of our own strategies: {} training maps x {STEPS} steps, {TEST_MAPS} fresh maps",
        maps.len()
    );
    print_table(&kinds, &results);

    // The twins can be told apart at all: the true strategies' own likelihoods nearly always do
    // (a random twin that happened to decide as the deterministic one ties with it).
    assert!(
        results[0].mean_diagonal() >= 0.95,
        "oracle {:.3}",
        results[0].mean_diagonal()
    );
    // The previous action tells the sticky walk from the uniform one: the transducer at Model 3
    // (which sees `y_{t-1}`) must, on nearly every trace.
    let transducer3 = results
        .iter()
        .find(|r| r.learner == "transducer" && r.memory == Some(MemoryModel::MODEL3))
        .unwrap();
    for info in [&STICKY_WALK, &UNIFORM_WALK] {
        let i = kinds.iter().position(|k| k.name() == info.name).unwrap();
        assert!(
            transducer3.diagonal(i) >= 0.9,
            "transducer, Model 3: {} recognised {:.2}",
            info.name,
            transducer3.diagonal(i)
        );
    }
    // Every sequence learner has a floor, and reaches it at Model 3.
    for name in learners.iter().map(|k| k.name()) {
        let Some(&(_, floor)) = EXPECTED.iter().find(|(n, _)| *n == name) else {
            panic!("sequence learner {name} has no line in EXPECTED");
        };
        let r = results
            .iter()
            .find(|r| r.learner == name && r.memory == Some(MemoryModel::MODEL3))
            .unwrap();
        assert!(
            r.mean_diagonal() >= floor,
            "{name}: mean diagonal {:.3} at Model 3, expected at least {floor}",
            r.mean_diagonal()
        );
    }
}

/// Witten-Bell against Kneser-Ney for the transducer on the reproduction's own data (seed 2015, the
/// six strategies on the six training maps, Testing Group 2's 100 maps): recognition's mean
/// diagonal and the held-out log-likelihood per observation of each strategy's model on its own
/// test traces (`--nocapture` prints them). Both must be far better than chance; which wins is
/// reported, not asserted.
#[test]
fn witten_bell_against_kneser_ney_on_the_thesis_protocol() {
    let data = lfo::experiment::Protocol::default().prepare().unwrap();
    let kinds: Vec<StrategyKind> = data.training.iter().map(|(k, _)| *k).collect();
    let tests: Vec<(usize, Trace)> = data
        .group2
        .iter()
        .map(|t| {
            (
                kinds.iter().position(|&k| k == t.strategy).unwrap(),
                t.trace.clone(),
            )
        })
        .collect();
    let mut results = Vec::new();
    for memory in MEMORIES {
        for smoothing in Smoothing::ALL {
            let params = TransducerParams::new(memory).with_smoothing(smoothing);
            let models: Vec<_> = data
                .training
                .par_iter()
                .map(|(k, t)| lfo::learn::Learner::fit(&params, t, k.name()).unwrap())
                .collect();
            let scorers: Vec<&dyn SequenceModel> =
                models.iter().map(|m| m as &dyn SequenceModel).collect();
            let r = recognise(smoothing.name().into(), memory, &scorers, &tests);
            assert!(r.held_out.is_finite() && r.held_out < 0.0);
            assert!(r.mean_diagonal() > 2.0 / kinds.len() as f64);
            results.push(r);
        }
    }
    println!("the transducer's smoothings on the reproduction's data (seed 2015, Testing Group 2)");
    print_table(&kinds, &results);
}
