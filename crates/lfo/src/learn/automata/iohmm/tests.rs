use super::em::{Expected, e_step, log_prior, m_step};
use super::*;
use crate::agents::Behaviour;
use crate::learn::SequenceModel;
use crate::trace::Observation;
use crate::world::{Action, Perception};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// The thesis's actions and `(perception, action)` pairs: these tests are on its schema.
const ACTIONS: usize = 5;
const PAIRS: usize = 80;

fn bits4() -> Arc<Alphabet> {
    Arc::new(Alphabet::dense(crate::world::Schema::shared_bits4()))
}

fn obs(x: u8, y: Action) -> Observation {
    Observation::new(Perception::from_code(x).unwrap(), y)
}

fn trace_of(codes: &[usize]) -> Trace {
    Trace {
        observations: codes
            .iter()
            .map(|&o| obs((o / ACTIONS) as u8, Action::GRID[o % ACTIONS]))
            .collect(),
        ..Trace::default()
    }
}

fn uniform(k: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    (
        vec![1.0 / k as f64; k],
        vec![1.0 / ACTIONS as f64; k * PAIRS],
        vec![1.0 / k as f64; k * PAIRS * k],
    )
}

/// A model with every distribution drawn at random (positive, so every trace is possible).
fn random_model(k: usize, rng: &mut ChaCha8Rng) -> Iohmm {
    let mut draw = |n: usize, width: usize| -> Vec<f64> {
        let mut v: Vec<f64> = (0..n).map(|_| rng.random::<f64>() + 0.01).collect();
        for row in v.chunks_exact_mut(width) {
            let t: f64 = row.iter().sum();
            row.iter_mut().for_each(|p| *p /= t);
        }
        v
    };
    let initial = draw(k, k);
    let emission = draw(k * PAIRS, ACTIONS);
    let transition = draw(k * PAIRS * k, k);
    Iohmm::new(
        "r",
        MemoryModel::MODEL1,
        bits4(),
        initial,
        emission,
        transition,
        vec![],
    )
    .unwrap()
}

/// `P(actions | perceptions)` by summing over all `K^m` state paths.
fn brute_force(m: &Iohmm, codes: &[usize]) -> f64 {
    let k = m.states();
    let len = codes.len();
    let mut total = 0.0;
    for path in 0..k.pow(len as u32) {
        let states: Vec<usize> = (0..len).map(|t| path / k.pow(t as u32) % k).collect();
        let mut p = m.initial()[states[0]];
        for t in 0..len {
            let (s, o) = (states[t], codes[t]);
            p *= m.emission()[s * PAIRS + o];
            if t + 1 < len {
                p *= m.transition()[(s * PAIRS + o) * k + states[t + 1]];
            }
        }
        total += p;
    }
    total
}

#[test]
fn forward_by_hand() {
    // Two states; observation 0 = (perception 0, up). P(up | s, 0) = 0.8, 0.2; from (s, 0) the
    // next state is [0.9, 0.1] from 0 and [0.3, 0.7] from 1; P(s_0) uniform.
    // P = 0.5 0.8 (0.9 0.8 + 0.1 0.2) + 0.5 0.2 (0.3 0.8 + 0.7 0.2) = 0.296 + 0.038 = 0.334,
    // and the first step alone 0.5 0.8 + 0.5 0.2 = 0.5.
    let (initial, mut emission, mut transition) = uniform(2);
    emission[..5].copy_from_slice(&[0.8, 0.05, 0.05, 0.05, 0.05]);
    emission[PAIRS..PAIRS + 5].copy_from_slice(&[0.2, 0.2, 0.2, 0.2, 0.2]);
    transition[..2].copy_from_slice(&[0.9, 0.1]);
    transition[PAIRS * 2..PAIRS * 2 + 2].copy_from_slice(&[0.3, 0.7]);
    let m = Iohmm::new(
        "h",
        MemoryModel::MODEL1,
        bits4(),
        initial,
        emission,
        transition,
        vec![],
    )
    .unwrap();
    let codes = [0usize, 0];
    assert!((m.log_likelihood(codes.into_iter()) - 0.334f64.ln()).abs() < 1e-12);
    let steps = m.step_log_likelihoods(codes.into_iter());
    assert!((steps[0] - 0.5f64.ln()).abs() < 1e-12);
    assert!((steps[1] - (0.334f64 / 0.5).ln()).abs() < 1e-12);
    assert!((brute_force(&m, &codes) - 0.334).abs() < 1e-12);
    // The belief after the first step: (0.4 (0.9, 0.1) + 0.1 (0.3, 0.7)) / 0.5 = (0.78, 0.22).
    let mut belief = m.initial().to_vec();
    m.update_belief(&mut belief, 0, &mut [0.0; 2]);
    assert!((belief[0] - 0.78).abs() < 1e-12 && (belief[1] - 0.22).abs() < 1e-12);
    let d = m.action_distribution(&belief, 0);
    assert!((d[0] - (0.78 * 0.8 + 0.22 * 0.2)).abs() < 1e-12);
}

#[test]
fn long_traces_do_not_underflow() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let m = random_model(8, &mut rng);
    let codes: Vec<usize> = (0..20_000).map(|_| rng.random_range(0..PAIRS)).collect();
    let ll = m.log_likelihood(codes.iter().copied());
    let steps: f64 = m.step_log_likelihoods(codes.iter().copied()).iter().sum();
    assert!(ll.is_finite() && ll < -20_000.0, "{ll}");
    assert!((ll - steps).abs() < 1e-7 * ll.abs(), "{ll} {steps}");
    // K above the compile-time widths takes the general path, to the same result.
    let big = random_model(11, &mut rng);
    let ll = big.log_likelihood(codes.iter().copied());
    let steps: f64 = big.step_log_likelihoods(codes.iter().copied()).iter().sum();
    assert!((ll - steps).abs() < 1e-7 * ll.abs(), "{ll} {steps}");
}

/// The per-step pass, unrolled for each compile-time width, is the general step (`advance`, then
/// the belief normalised) to the bit, at every width and past them.
#[test]
fn per_step_likelihoods_are_the_general_steps_to_the_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for k in 1..=11 {
        let m = random_model(k, &mut rng);
        let codes: Vec<usize> = (0..3000).map(|_| rng.random_range(0..PAIRS)).collect();
        let mut belief = m.initial().to_vec();
        let mut next = vec![0.0; k];
        let want: Vec<f64> = codes
            .iter()
            .map(|&o| {
                let total = m.advance(&belief, o, &mut next);
                if total > 0.0 {
                    for (b, &v) in belief.iter_mut().zip(&next) {
                        *b = v / total;
                    }
                }
                total.ln()
            })
            .collect();
        let got = m.step_log_likelihoods(codes.iter().copied());
        assert_eq!(got.len(), want.len());
        for (t, (a, b)) in got.iter().zip(&want).enumerate() {
            assert_eq!(a.to_bits(), b.to_bits(), "K = {k}, step {t}: {a} vs {b}");
        }
    }
}

#[test]
fn impossible_steps_score_minus_infinity() {
    let (initial, mut emission, transition) = uniform(1);
    emission[..5].copy_from_slice(&[1.0, 0.0, 0.0, 0.0, 0.0]);
    let m = Iohmm::new(
        "z",
        MemoryModel::MODEL1,
        bits4(),
        initial,
        emission,
        transition,
        vec![],
    )
    .unwrap();
    assert_eq!(m.log_likelihood([1usize].into_iter()), f64::NEG_INFINITY);
    assert_eq!(m.log_likelihood([0usize, 1].into_iter()), f64::NEG_INFINITY);
    assert_eq!(m.log_likelihood([0usize, 0].into_iter()), 0.0);
}

#[test]
fn bad_parameters_are_named() {
    let (initial, emission, transition) = uniform(2);
    let bad_row = {
        let mut e = emission.clone();
        e[PAIRS + 3 * ACTIONS] = 0.5;
        e
    };
    let err = Iohmm::new(
        "b",
        MemoryModel::MODEL1,
        bits4(),
        initial.clone(),
        bad_row,
        transition.clone(),
        vec![],
    )
    .unwrap_err();
    assert!(
        err.contains("emission row (state 1, perception 3 (0011))"),
        "{err}"
    );
    let mut t = transition.clone();
    t[(PAIRS + 7) * 2] = f64::NAN;
    let err = Iohmm::new(
        "b",
        MemoryModel::MODEL1,
        bits4(),
        initial.clone(),
        emission.clone(),
        t,
        vec![],
    )
    .unwrap_err();
    assert!(
        err.contains("transition row (state 1, perception 1 (0001), action"),
        "{err}"
    );
    let err = Iohmm::new(
        "b",
        MemoryModel::MODEL1,
        bits4(),
        initial.clone(),
        emission[..10].to_vec(),
        transition.clone(),
        vec![],
    )
    .unwrap_err();
    assert!(err.contains("emission rows"), "{err}");
    let err = Iohmm::new(
        "b",
        MemoryModel::MODEL1,
        bits4(),
        vec![],
        vec![],
        vec![],
        vec![],
    )
    .unwrap_err();
    assert!(err.contains("0 hidden states"), "{err}");
}

#[test]
fn settings_are_checked_by_name() {
    let ok = IohmmParams::default();
    assert!(ok.validate().is_ok());
    for (p, want) in [
        (
            IohmmParams {
                max_states: 0,
                ..ok.clone()
            },
            "max_states",
        ),
        (
            IohmmParams {
                states: Some(33),
                ..ok.clone()
            },
            "states must be",
        ),
        (
            IohmmParams {
                restarts: 0,
                ..ok.clone()
            },
            "restarts",
        ),
        (
            IohmmParams {
                iterations: 0,
                ..ok.clone()
            },
            "iterations",
        ),
        (
            IohmmParams {
                tolerance: -1.0,
                ..ok.clone()
            },
            "tolerance",
        ),
        (
            IohmmParams {
                emission_prior: 0.0,
                ..ok.clone()
            },
            "emission_prior",
        ),
        (
            IohmmParams {
                transition_prior: f64::NAN,
                ..ok.clone()
            },
            "transition_prior",
        ),
    ] {
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("iohmm"), "{e}");
    }
}

/// The toggler: at its signal perception it goes left, then right, then left... (a hidden bit
/// flipped at each signal); between signals it stands at another perception for 3 to 12 steps.
/// Any fixed window sees only standing before a signal, so to it left and right are a coin.
fn toggler(random: bool, seed: u64, signals: usize) -> Trace {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut side = false;
    let mut o = Vec::new();
    for _ in 0..signals {
        for _ in 0..rng.random_range(3..=12) {
            o.push(obs(0, Action::STAND));
        }
        let left = if random { rng.random::<bool>() } else { side };
        o.push(obs(5, if left { Action::LEFT } else { Action::RIGHT }));
        side = !side;
    }
    Trace {
        observations: o,
        ..Trace::default()
    }
}

#[test]
fn a_hidden_bit_no_window_sees_is_learned() {
    let params = IohmmParams::default().with_run(MemoryModel::MODEL3, 7);
    let train = |random: bool| -> Iohmm {
        let traces: Vec<Trace> = (0..3).map(|e| toggler(random, e, 60)).collect();
        params.train(&traces, "t").unwrap()
    };
    let (det, rnd) = (train(false), train(true));
    assert!(det.states() >= 2, "{:?}", det.held_out());
    assert!(det.held_out().len() >= det.states());
    let score = |m: &Iohmm, t: &Trace| m.log_likelihood(t.observations.iter().map(|o| o.code(5)));
    for seed in 10..20 {
        let d = toggler(false, seed, 40);
        let r = toggler(true, seed, 40);
        // Each signal costs the deterministic model almost nothing on its own kind and ln 2 on
        // the coin's: 40 signals tell the two apart by far more than a fixed window can (0).
        assert!(score(&det, &d) > score(&rnd, &d) + 10.0);
        assert!(score(&rnd, &r) > score(&det, &r) + 10.0);
        assert!(score(&det, &d) > -0.1 * 40.0, "{}", score(&det, &d));
    }
    // And the transducer at Model 3 cannot: its two models give the deterministic trace nearly
    // the same likelihood.
    use crate::learn::{Learner, SequenceModel, TransducerParams};
    let tp = TransducerParams::new(MemoryModel::MODEL3);
    let td = tp
        .fit(
            &(0..3).map(|e| toggler(false, e, 60)).collect::<Vec<_>>(),
            "d",
        )
        .unwrap();
    let tr = tp
        .fit(
            &(0..3).map(|e| toggler(true, e, 60)).collect::<Vec<_>>(),
            "r",
        )
        .unwrap();
    let d = toggler(false, 99, 40);
    let gap = td.score(&d).log_prob - tr.score(&d).log_prob;
    assert!(gap.abs() < 5.0, "{gap}");
}

#[test]
fn a_given_assignment_seeds_em() {
    let traces: Vec<Trace> = (0..2).map(|e| toggler(false, e, 30)).collect();
    // The true bit as the assignment: state 0 before a left signal, 1 before a right one.
    let states: Vec<Vec<usize>> = traces
        .iter()
        .map(|t| {
            let mut side = 0;
            t.observations
                .iter()
                .map(|o| {
                    let s = side;
                    if o.action != Action::STAND {
                        side = 1 - side;
                    }
                    s
                })
                .collect()
        })
        .collect();
    let p = IohmmParams::default();
    let m = p.fit_from_assignment(&traces, &states, "a").unwrap();
    assert_eq!(m.states(), 2);
    let per_signal = m.log_likelihood(traces[0].observations.iter().map(|o| o.code(5))) / 30.0;
    assert!(per_signal > -0.2, "{per_signal}");
    assert!(p.fit_from_assignment(&traces, &states[..1], "a").is_err());
    let too_many = vec![vec![40; traces[0].len()], vec![0; traces[1].len()]];
    let e = p
        .fit_from_assignment(&traces, &too_many, "a")
        .unwrap_err()
        .to_string();
    assert!(e.contains("41 states"), "{e}");
    assert!(p.train(&[Trace::default()], "e").is_err());
}

#[test]
fn restarts_are_seeded_and_independent_of_threads() {
    let traces: Vec<Trace> = (0..2).map(|e| toggler(true, e, 30)).collect();
    let p = IohmmParams {
        restarts: 4,
        ..IohmmParams::default()
    }
    .with_run(MemoryModel::MODEL3, 3);
    let a = p.train(&traces, "s").unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| p.train(&traces, "s").unwrap());
    assert_eq!(a, b);
}

fn codes_strategy() -> impl proptest::strategy::Strategy<Value = Vec<Vec<usize>>> {
    // Few distinct observations, so the data have structure for EM to find.
    prop::collection::vec(
        prop::collection::vec(prop::sample::select(vec![0usize, 3, 4, 17, 40, 79]), 1..30),
        1..4,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn forward_agrees_with_enumerating_paths(
        k in 1usize..4,
        codes in prop::collection::vec(0usize..PAIRS, 1..6),
        seed in any::<u64>(),
    ) {
        let m = random_model(k, &mut ChaCha8Rng::seed_from_u64(seed));
        let want = brute_force(&m, &codes).ln();
        let got = m.log_likelihood(codes.iter().copied());
        prop_assert!((got - want).abs() < 1e-10, "{} {}", got, want);
        let steps: f64 = m.step_log_likelihoods(codes.iter().copied()).iter().sum();
        prop_assert!((steps - want).abs() < 1e-10, "{} {}", steps, want);
    }

    #[test]
    fn em_never_decreases_the_penalised_likelihood(
        k in 1usize..5,
        episodes in codes_strategy(),
        seed in any::<u64>(),
        emission_prior in 0.01f64..3.0,
        transition_prior in 0.01f64..1.0,
        tied in any::<bool>(),
    ) {
        let traces: Vec<Trace> = episodes.iter().map(|e| trace_of(e)).collect();
        let data = EmData::new(&traces).unwrap();
        let inputs = if tied { TransitionInputs::Action } else { TransitionInputs::PerceptionAndAction };
        let priors = Priors { emission: emission_prior, transition: transition_prior, inputs };
        let mut model = random_model(k, &mut ChaCha8Rng::seed_from_u64(seed));
        let mut ws = Workspace::default();
        let mut previous = f64::NEG_INFINITY;
        for _ in 0..12 {
            let (next, value) = em_iteration(&model, &data, priors, &mut ws);
            // The E-step's likelihood is the forward algorithm's.
            let direct = objective(&model, &data, priors);
            prop_assert!((value - direct).abs() < 1e-9 * (1.0 + direct.abs()), "{} {}", value, direct);
            prop_assert!(value >= previous - 1e-9 * (1.0 + value.abs()), "{} after {}", value, previous);
            previous = value;
            model = next;
        }
    }

    #[test]
    fn every_distribution_sums_to_one(
        k in 1usize..5,
        episodes in codes_strategy(),
        seed in any::<u64>(),
    ) {
        let traces: Vec<Trace> = episodes.iter().map(|e| trace_of(e)).collect();
        let data = EmData::new(&traces).unwrap();
        let priors = IohmmParams::default().priors();
        let start = random_model(k, &mut ChaCha8Rng::seed_from_u64(seed));
        let mut ws = Workspace::default();
        let mut expected = Expected::zeros(k, PAIRS);
        e_step(&start, &data, &mut ws, &mut expected);
        let _ = log_prior(&start, priors, &data.pooled);
        let m = m_step(&start, &mut expected, priors, &data.pooled);
        // The checked constructor accepts EM's output: every row sums to 1.
        let checked = Iohmm::new(
            "c", m.memory(), bits4(), m.initial().to_vec(), m.emission().to_vec(),
            m.transition().to_vec(), vec![],
        );
        prop_assert!(checked.is_ok(), "{:?}", checked.err());
        // A clone's belief and action distribution stay distributions along a trace.
        let mut belief = m.initial().to_vec();
        let mut scratch = vec![0.0; k];
        for &o in episodes.iter().flatten() {
            let d = m.action_distribution(&belief, o / ACTIONS);
            prop_assert!((d.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            m.update_belief(&mut belief, o, &mut scratch);
            prop_assert!((belief.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        // The structured guesses are distributions too.
        for g in Guess::ALL {
            let states = guess::assignment(&data, k, g);
            let s = guess::from_assignment("g", MemoryModel::MODEL1, &data, k, &states, priors);
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 1);
            let p = guess::perturb(&s, &mut rng, 0.25);
            for m in [s, p] {
                let ok = Iohmm::new("g", m.memory(), bits4(), m.initial().to_vec(), m.emission().to_vec(),
                    m.transition().to_vec(), vec![]);
                prop_assert!(ok.is_ok(), "{:?}", ok.err());
            }
        }
    }
}

/// A patrol of the tests' own (a strategy no learner was designed around): legs of two steps in its
/// heading, then a clockwise turn; blocked, it turns clockwise at once and starts a new leg. The leg
/// counter is hidden: the last action does not say whether it began the leg. Its random twin turns
/// clockwise or anticlockwise at the end of a leg.
#[derive(Debug, Clone, Copy)]
struct Patrol {
    random: bool,
    heading: Action,
    leg: u8,
}

fn clockwise(a: Action) -> Action {
    match a {
        Action::UP => Action::RIGHT,
        Action::RIGHT => Action::DOWN,
        Action::DOWN => Action::LEFT,
        _ => Action::UP,
    }
}

impl crate::agents::Rule for Patrol {
    fn options(&self, x: Perception) -> crate::agents::ActionSet {
        use crate::agents::ActionSet;
        let turns = [
            clockwise(self.heading),
            clockwise(clockwise(self.heading)),
            clockwise(clockwise(clockwise(self.heading))),
        ];
        if self.leg < 2 && !x.blocks(self.heading) {
            return ActionSet::only(self.heading);
        }
        if self.leg >= 2 && self.random {
            let (cw, acw) = (turns[0], turns[2]);
            let set = [cw, acw]
                .into_iter()
                .filter(|&a| !x.blocks(a))
                .fold(ActionSet::EMPTY, ActionSet::with);
            if set != ActionSet::EMPTY {
                return set;
            }
        }
        ActionSet::first_free(x, &[turns[0], turns[1], turns[2], self.heading])
    }

    fn update(&mut self, _: Perception, y: Action) {
        if y == self.heading {
            self.leg += 1;
        } else if y != Action::STAND {
            self.heading = y;
            self.leg = 1;
        }
    }

    fn reset(&mut self) {
        *self = Patrol::new(self.random);
    }
}

impl Patrol {
    fn new(random: bool) -> Patrol {
        Patrol {
            random,
            heading: Action::RIGHT,
            leg: 0,
        }
    }
}

static PATROL: crate::agents::StrategyInfo = crate::agents::StrategyInfo {
    name: "patrol",
    title: "Patrol",
    stochastic: false,
    behaviour: crate::agents::BehaviourType::Planned,
    twin: Some(crate::agents::StrategyKind::new(&RND_PATROL)),
    build: |seed| PATROL.agent(Patrol::new(false), seed),
};

static RND_PATROL: crate::agents::StrategyInfo = crate::agents::StrategyInfo {
    name: "rnd_patrol",
    title: "Rnd Patrol",
    stochastic: true,
    behaviour: crate::agents::BehaviourType::Planned,
    twin: Some(crate::agents::StrategyKind::new(&PATROL)),
    build: |seed| RND_PATROL.agent(Patrol::new(true), seed),
};

/// Trains an IOHMM and a Model 3 transducer per strategy on the training maps, then recognises
/// `maps` fresh random maps' traces of each; returns per strategy the share of traces each learner
/// names correctly (ties counted as misses) and the IOHMMs' K.
fn recognition_shares(
    kinds: &[crate::agents::StrategyKind],
    maps: usize,
    steps: usize,
) -> Vec<(String, f64, f64, usize)> {
    use crate::eval::{DistanceSetting, recognize};
    use crate::learn::{SequenceModel, TransducerParams};
    use crate::trace::{record, training_traces};
    use crate::world::{RandomMapParams, training_maps};
    let training = training_maps();
    let params = IohmmParams::default().with_run(MemoryModel::MODEL3, 2015);
    let models: Vec<(Iohmm, crate::learn::Transducer)> = kinds
        .iter()
        .map(|&k| {
            let traces = training_traces(k, &training, 1500, 2015).unwrap();
            let t = TransducerParams::new(MemoryModel::MODEL3)
                .fit(&traces, k.name())
                .unwrap();
            (params.train(&traces, k.name()).unwrap(), t)
        })
        .collect();
    let iohmms: Vec<&dyn SequenceModel> = models.iter().map(|m| &m.0 as _).collect();
    let transducers: Vec<&dyn SequenceModel> = models.iter().map(|m| &m.1 as _).collect();
    let map_params = RandomMapParams {
        obstacles: 300,
        rects: 4,
        connected: true,
        ..RandomMapParams::default()
    };
    let mut hits = vec![(0usize, 0usize); kinds.len()];
    for i in 0..maps {
        let map = map_params.generate(900 + i as u64).unwrap();
        for (j, &k) in kinds.iter().enumerate() {
            let seed = 77 + i as u64;
            let trace = record(&map, &mut k.build(seed), None, steps, seed).unwrap();
            let right = |models: &[&dyn SequenceModel]| {
                let r = recognize(models, &trace, DistanceSetting::default());
                usize::from(r.tied == [k.name()])
            };
            hits[j].0 += right(&iohmms);
            hits[j].1 += right(&transducers);
        }
    }
    kinds
        .iter()
        .zip(hits)
        .zip(&models)
        .map(|((k, (a, b)), m)| {
            (
                k.name().to_owned(),
                a as f64 / maps as f64,
                b as f64 / maps as f64,
                m.0.states(),
            )
        })
        .collect()
}

/// A measurement, not a check: the patrol's leg counter is a known gap (run with `--ignored
/// --nocapture`). Measured: patrol 0.42 (K = 2 selected) against the transducer's 0.83; rnd_patrol
/// 1.00 for both. No structured start encodes a leg position, and EM does not find it.
#[test]
#[ignore]
fn measure_a_hidden_leg_counter_of_its_own() {
    let kinds = [
        crate::agents::StrategyKind::new(&PATROL),
        crate::agents::StrategyKind::new(&RND_PATROL),
    ];
    for (name, iohmm, transducer, k) in recognition_shares(&kinds, 12, 1500) {
        println!("{name}: iohmm {iohmm:.2} (K = {k}), transducer {transducer:.2}");
    }
}

#[test]
fn tells_zigzag_from_its_twin_where_a_window_cannot() {
    use crate::agents::StrategyKind;
    let shares = recognition_shares(&[StrategyKind::ZIGZAG, StrategyKind::RND_ZIGZAG], 12, 1500);
    for (name, iohmm, transducer, k) in &shares {
        println!("{name}: iohmm {iohmm:.2} (K = {k}), transducer {transducer:.2}");
    }
    // The side is what a window misses: the IOHMM names ZigZag far more often (0.75 against
    // 0.25 on these twelve maps) and keeps Rnd ZigZag.
    let (zigzag, rnd) = (&shares[0], &shares[1]);
    assert!(zigzag.1 >= 0.6 && zigzag.1 >= zigzag.2 + 0.3, "{shares:?}");
    assert!(rnd.1 >= 0.9, "{shares:?}");
}

/// The measurement of the report: the six thesis strategies, 100 fresh random maps, 1500
/// observations (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn measure_recognition_of_the_six() {
    use crate::agents::StrategyKind;
    let shares = recognition_shares(&StrategyKind::all()[..6], 100, 1500);
    let (mut a, mut b) = (0.0, 0.0);
    for (name, iohmm, transducer, k) in &shares {
        println!("{name}: iohmm {iohmm:.2} (K = {k}), transducer model 3 {transducer:.2}");
        a += iohmm / 6.0;
        b += transducer / 6.0;
    }
    println!("mean diagonal: iohmm {a:.3}, transducer model 3 {b:.3}");
}

#[test]
fn a_clone_acts_from_its_belief() {
    use crate::agents::{Behaviour, StrategyKind};
    use crate::eval::predictive_accuracy;
    use crate::learn::SequenceModel;
    use crate::trace::{record, training_traces};
    use crate::world::training_maps;
    let maps = training_maps();
    let traces = training_traces(StrategyKind::CRASH, &maps, 1500, 1).unwrap();
    let m = IohmmParams::default()
        .with_run(MemoryModel::MODEL3, 0)
        .train(&traces, "crash")
        .unwrap();
    assert!(m.is_stochastic());
    assert!(m.as_policy().is_none());
    assert_eq!(m.structure().states, Some(m.states()));
    // Following a fresh trace, it predicts nearly every step (Crash is deterministic).
    let fresh = record(&maps[2], &mut StrategyKind::CRASH.build(4), None, 1500, 4).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let acc = predictive_accuracy(&mut *m.agent(0), &fresh, &mut rng);
    assert!(acc.expected_accuracy.unwrap() > 0.95, "{acc:?}");
    // Its step probabilities are the forward algorithm's.
    let mut agent = m.agent(0);
    let follow = crate::eval::follow_log_probs(&mut *agent, &fresh);
    let steps = m.step_log_probs(&fresh);
    for (a, b) in follow.iter().zip(&steps) {
        assert!((a - b).abs() < 1e-9, "{a} {b}");
    }
    assert!((steps.iter().sum::<f64>() - m.score(&fresh).log_prob).abs() < 1e-6);
    // Acting: same seed, same run; it moves like Crash, never into a wall.
    let run = |seed| record(&maps[4], &mut m.agent(seed), None, 500, 0).unwrap();
    assert_eq!(run(5), run(5));
    let r = run(5);
    let own = r
        .observations
        .iter()
        .filter(|o| !o.perception.blocks(o.action))
        .count();
    assert!(own as f64 > 0.98 * r.len() as f64, "{own}");
}

#[test]
fn model_files_round_trip_and_bad_files_are_named_errors() {
    use crate::agents::StrategyKind;
    use crate::learn::{AnyModel, Encoding, LearnerKind, LearnerSettings, SequenceModel, train};
    use crate::trace::training_traces;
    use crate::world::training_maps;
    let maps = training_maps();
    let traces = training_traces(StrategyKind::RND_ZIGZAG, &maps[..2], 600, 1).unwrap();
    let m = train(
        LearnerKind::Iohmm,
        &LearnerSettings::default(),
        MemoryModel::MODEL2,
        Encoding::OneHot,
        &traces,
        "rz",
    )
    .unwrap();
    assert_eq!(m.kind(), "iohmm");
    assert_eq!(m.memory(), MemoryModel::MODEL2);
    let text = String::from_utf8(m.to_json().unwrap()).unwrap();
    assert!(text.contains("\"kind\": \"iohmm\""), "{text:.300}");
    let back = AnyModel::from_json(&text, "m.json").unwrap();
    assert_eq!(back.to_json().unwrap(), text.as_bytes());
    let (AnyModel::Iohmm(a), AnyModel::Iohmm(b)) = (&m, &back) else {
        panic!("not iohmms")
    };
    assert_eq!(a, b);
    let sm = back.as_sequence_model().expect("it scores traces");
    assert_eq!(sm.score(&traces[0]), SequenceModel::score(a, &traces[0]));
    let k = a.states();
    let first_row = |t: &str| {
        let i = t.find("\"emission\": [").unwrap();
        let start = t[i..].find('[').unwrap() + i + 1;
        let start = t[start..].find('[').unwrap() + start;
        let end = t[start..].find(']').unwrap() + start + 1;
        (start, end)
    };
    let (s, e) = first_row(&text);
    for (bad, want) in [
        (
            format!("{}[0.5,0.5,0.5,0.0,0.0]{}", &text[..s], &text[e..]),
            "emission row (state 0, perception 0 (0000)) sums to 1.5",
        ),
        (
            format!("{}[0.5,0.5,0.0,0.0]{}", &text[..s], &text[e..]),
            "emission row 0 has 4 entries, not 5",
        ),
        (
            text.replace(
                &format!("\"states\": {k}"),
                &format!("\"states\": {}", k + 1),
            ),
            "initial distribution has",
        ),
        (text.replace("\"held_out\"", "\"held\""), "unknown field"),
        (text[..text.len() / 2].to_owned(), "truncated"),
    ] {
        let e = AnyModel::from_json(&bad, "bad.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.json") && e.contains(want), "{want}: {e}");
    }
}

/// A schema of one feature `f` in `{a, b, c}` and actions `p, q, r`: the hand-computed cases.
fn abc() -> Arc<crate::world::Schema> {
    Arc::new(
        crate::world::Schema::new(
            "abc",
            vec![crate::world::Feature::new("f", &["a", "b", "c"])],
            vec!["p".into(), "q".into(), "r".into()],
        )
        .unwrap(),
    )
}

fn abc_trace(schema: &Arc<crate::world::Schema>, steps: &[(u32, u8)]) -> Trace {
    Trace {
        observations: steps
            .iter()
            .map(|&(x, y)| Observation::new(Perception::new(x), Action::new(y)))
            .collect(),
        positions: None,
        poses: None,
        meta: Default::default(),
        schema: schema.clone(),
    }
}

#[test]
fn one_state_em_step_by_hand_on_a_three_action_schema() {
    // (a, p), (a, p), (b, q), (a, q). Pooled m(y | x) = (N(x, y) + 1) / (N(x) + 3):
    // m(. | a) = (3, 2, 1) / 6, m(. | b) = (1, 2, 1) / 4, m(. | c) = 1/3 each. With K = 1 the
    // posterior of the state is 1, so one EM step gives, with e = 1,
    // P(y | a) = (N(a, y) + m(y | a)) / (3 + 1) = (2.5, 4/3, 1/6) / 4,
    // P(y | b) = (N(b, y) + m(y | b)) / 2 = (0.25, 1.5, 0.25) / 2, P(. | c) = 1/3 each.
    let schema = abc();
    let t = abc_trace(&schema, &[(0, 0), (0, 0), (1, 1), (0, 1)]);
    let params = IohmmParams {
        states: Some(1),
        restarts: 1,
        ..IohmmParams::default()
    };
    let m = params.fit(std::slice::from_ref(&t), "abc").unwrap();
    assert_eq!(m.alphabet().rows(), 3);
    assert_eq!(m.alphabet().actions(), 3);
    assert!(m.alphabet().seen().is_none());
    let want = [
        2.5 / 4.0,
        (4.0 / 3.0) / 4.0,
        (1.0 / 6.0) / 4.0,
        0.125,
        0.75,
        0.125,
        1.0 / 3.0,
        1.0 / 3.0,
        1.0 / 3.0,
    ];
    for (i, (&got, &w)) in m.emission().iter().zip(&want).enumerate() {
        assert!((got - w).abs() < 1e-12, "emission[{i}] = {got}, want {w}");
    }
    assert_eq!(m.emission().len(), 9);
    assert_eq!(m.transition().len(), 9);
    // The score is the sum of the step log-probabilities, each the row's entry.
    let steps = m.step_log_probs(&t);
    let by_hand = [want[0].ln(), want[0].ln(), want[4].ln(), want[1].ln()];
    for (s, w) in steps.iter().zip(by_hand) {
        assert!((s - w).abs() < 1e-12, "{s} {w}");
    }
    let score = m.score(&t).log_prob;
    assert!((score - by_hand.iter().sum::<f64>()).abs() < 1e-12);
    assert_eq!(*Behaviour::schema(&m), *schema);
}

#[test]
fn the_unknown_perception_is_uniform_and_keeps_the_belief() {
    let schema = abc();
    let t = abc_trace(&schema, &[(0, 0), (1, 1), (0, 0), (1, 1), (2, 2), (0, 0)]);
    let params = IohmmParams {
        states: Some(2),
        restarts: 1,
        ..IohmmParams::default()
    };
    let m = params.fit(&[t], "abc").unwrap();
    let unknown = schema.unknown();
    let test = abc_trace(&schema, &[(0, 0), (unknown.code(), 2), (1, 1)]);
    let steps = m.step_log_probs(&test);
    assert!((steps[1] - (1.0f64 / 3.0).ln()).abs() < 1e-12, "{steps:?}");
    let mut agent = m.agent(1);
    agent.observe(Perception::new(0), Action::new(0));
    let before = agent.action_probs(Perception::new(1));
    let d = agent.action_probs(unknown);
    assert!(
        d[..3].iter().all(|&p| (p - 1.0 / 3.0).abs() < 1e-12) && d[3..].iter().all(|&p| p == 0.0)
    );
    agent.observe(unknown, Action::new(2));
    let after = agent.action_probs(Perception::new(1));
    assert!(
        before
            .iter()
            .zip(&after)
            .all(|(a, b)| (a - b).abs() < 1e-12),
        "{before:?} {after:?}"
    );
}

#[test]
fn a_large_schema_keeps_rows_for_the_seen_perceptions_only() {
    use super::test_schemas::{schema, trace};
    use crate::learn::AnyModel;
    // 6^6 = 46656 perceptions x 4 actions: far past DENSE_PAIRS.
    let s = schema(&[6; 6], 4);
    let traces = vec![trace(&s, 300, 1, false), trace(&s, 200, 2, false)];
    let params = IohmmParams {
        states: Some(3),
        restarts: 1,
        iterations: 5,
        ..IohmmParams::default()
    };
    let m = params.fit(&traces, "big").unwrap();
    let seen = m.alphabet().seen().expect("a sparse alphabet").to_vec();
    // Two traces of eight perceptions each.
    assert!(seen.len() <= 16 && !seen.is_empty(), "{seen:?}");
    assert_eq!(m.emission().len(), 3 * seen.len() * 4);
    // A perception of the schema never seen in training scores 1 / |Y|.
    let never = (0..s.perception_count())
        .find(|c| seen.binary_search(c).is_err())
        .unwrap();
    let t = Trace {
        observations: vec![Observation::new(Perception::new(never), Action::new(3))],
        ..traces[0].clone()
    };
    assert!((m.step_log_probs(&t)[0] - 0.25f64.ln()).abs() < 1e-12);
    let text = String::from_utf8(AnyModel::from(m.clone()).to_json().unwrap()).unwrap();
    assert!(text.contains("\"perceptions\""), "{text:.400}");
    let back = AnyModel::from_json(&text, "big.json").unwrap();
    assert_eq!(back.to_json().unwrap(), text.as_bytes());
    let AnyModel::Iohmm(b) = back else {
        panic!("not an iohmm")
    };
    assert_eq!(b.score(&traces[1]), m.score(&traces[1]));
    // A listed code the schema does not have is a named error.
    let bad = text.replacen(
        &format!("{}", seen[0]),
        &format!("{}", s.perception_count()),
        1,
    );
    if bad != text {
        let e = AnyModel::from_json(&bad, "big.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("big.json"), "{e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Any schema: training and scoring never panic, every distribution sums to one over the
    /// schema's actions and is zero past them, the score is the sum of the step
    /// log-probabilities, and the model file round-trips.
    #[test]
    fn any_schema_trains_scores_acts_and_round_trips(
        schema in super::test_schemas::arb_schema(),
        seed in 0u64..1_000,
        select in any::<bool>(),
    ) {
        use super::test_schemas::trace;
        let traces = vec![trace(&schema, 60, seed, false), trace(&schema, 36, seed + 1, true)];
        let params = IohmmParams {
            states: if select { None } else { Some(2) },
            max_states: 2,
            restarts: 1,
            iterations: 4,
            ..IohmmParams::default()
        };
        let m = params.fit(&traces, "r").unwrap();
        let test = trace(&schema, 40, seed + 2, true);
        crate::learn::automata::iohmm::test_schemas::check_sequence_model(
            m.into(),
            &schema,
            &test,
            seed,
        )?;
    }
}

/// A training step of the unknown perception is a constant factor and keeps the belief, so the
/// model learned with it is the model learned without it (and it never crashes the training).
#[test]
fn unknown_perceptions_in_training_change_nothing() {
    use super::test_schemas::{schema, trace};
    let schema = schema(&[3, 2], 3);
    let with = trace(&schema, 80, 5, true);
    assert!(
        with.observations
            .iter()
            .any(|o| o.perception == schema.unknown())
    );
    let mut without = with.clone();
    without
        .observations
        .retain(|o| o.perception != schema.unknown());
    let params = IohmmParams {
        restarts: 1,
        iterations: 5,
        ..IohmmParams::default()
    };
    let a = params.fit(std::slice::from_ref(&with), "u").unwrap();
    let b = params.fit(std::slice::from_ref(&without), "u").unwrap();
    let json = |m: Iohmm| crate::learn::AnyModel::from(m).to_json().unwrap();
    assert_eq!(json(a), json(b));
}
