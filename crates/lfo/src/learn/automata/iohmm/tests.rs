use super::em::{Expected, e_step, log_prior, m_step};
use super::model::{ACTIONS, PAIRS};
use super::*;
use crate::trace::Observation;
use crate::world::{Action, Perception};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn obs(x: u8, y: Action) -> Observation {
    Observation::new(Perception::from_code(x).unwrap(), y)
}

fn trace_of(codes: &[usize]) -> Trace {
    Trace {
        observations: codes
            .iter()
            .map(|&o| obs((o / ACTIONS) as u8, Action::ALL[o % ACTIONS]))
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

#[test]
fn impossible_steps_score_minus_infinity() {
    let (initial, mut emission, transition) = uniform(1);
    emission[..5].copy_from_slice(&[1.0, 0.0, 0.0, 0.0, 0.0]);
    let m = Iohmm::new(
        "z",
        MemoryModel::MODEL1,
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
        initial.clone(),
        bad_row,
        transition.clone(),
        vec![],
    )
    .unwrap_err();
    assert!(
        err.contains("emission row (state 1, perception 3)"),
        "{err}"
    );
    let mut t = transition.clone();
    t[(PAIRS + 7) * 2] = f64::NAN;
    let err = Iohmm::new(
        "b",
        MemoryModel::MODEL1,
        initial.clone(),
        emission.clone(),
        t,
        vec![],
    )
    .unwrap_err();
    assert!(
        err.contains("transition row (state 1, perception 1, action"),
        "{err}"
    );
    let err = Iohmm::new(
        "b",
        MemoryModel::MODEL1,
        initial.clone(),
        emission[..10].to_vec(),
        transition.clone(),
        vec![],
    )
    .unwrap_err();
    assert!(err.contains("emission rows"), "{err}");
    let err = Iohmm::new("b", MemoryModel::MODEL1, vec![], vec![], vec![], vec![]).unwrap_err();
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
            o.push(obs(0, Action::Stand));
        }
        let left = if random { rng.random::<bool>() } else { side };
        o.push(obs(5, if left { Action::Left } else { Action::Right }));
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
    let score = |m: &Iohmm, t: &Trace| m.log_likelihood(t.observations.iter().map(|o| o.code()));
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
                    if o.action != Action::Stand {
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
    let per_signal = m.log_likelihood(traces[0].observations.iter().map(|o| o.code())) / 30.0;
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
    ) {
        let traces: Vec<Trace> = episodes.iter().map(|e| trace_of(e)).collect();
        let data = EmData::new(&traces);
        let priors = Priors { emission: emission_prior, transition: transition_prior };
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
        let data = EmData::new(&traces);
        let priors = IohmmParams::default().priors();
        let start = random_model(k, &mut ChaCha8Rng::seed_from_u64(seed));
        let mut ws = Workspace::default();
        let mut expected = Expected::zeros(k);
        e_step(&start, &data, &mut ws, &mut expected);
        let _ = log_prior(&start, priors, &data.pooled);
        let m = m_step(&start, &mut expected, priors, &data.pooled);
        // The checked constructor accepts EM's output: every row sums to 1.
        let checked = Iohmm::new(
            "c", m.memory(), m.initial().to_vec(), m.emission().to_vec(),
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
        for g in [Guess::Runs, Guess::LastAction] {
            let states = guess::assignment(&data, k, g);
            let s = guess::from_assignment("g", MemoryModel::MODEL1, &data, k, &states, priors);
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 1);
            let p = guess::perturb(&s, &mut rng, 0.25);
            for m in [s, p] {
                let ok = Iohmm::new("g", m.memory(), m.initial().to_vec(), m.emission().to_vec(),
                    m.transition().to_vec(), vec![]);
                prop_assert!(ok.is_ok(), "{:?}", ok.err());
            }
        }
    }
}

#[test]
#[ignore]
fn diagnose() {
    use crate::agents::StrategyKind;
    use crate::trace::training_traces;
    use crate::world::training_maps;
    let maps = training_maps();
    for kind in [StrategyKind::CRASH, StrategyKind::ZIGZAG] {
        let traces = training_traces(kind, &maps, 1500, 2015).unwrap();
        let data = EmData::new(&traces[..5]);
        let held = EmData::new(&traces[5..]);
        for tp in [0.1, 0.001] {
            let p = IohmmParams {
                transition_prior: tp,
                ..IohmmParams::default()
            };
            for k in [4, 5, 6, 8] {
                for g in [Guess::Runs, Guess::LastAction] {
                    let st = guess::assignment(&data, k, g);
                    let m0 =
                        guess::from_assignment("d", MemoryModel::MODEL1, &data, k, &st, p.priors());
                    let h = |m: &Iohmm| {
                        held.episodes
                            .iter()
                            .map(|e| m.log_likelihood(e.iter().map(|&o| usize::from(o))))
                            .sum::<f64>()
                            / held.observations() as f64
                    };
                    let tr = |m: &Iohmm| {
                        data.episodes
                            .iter()
                            .map(|e| m.log_likelihood(e.iter().map(|&o| usize::from(o))))
                            .sum::<f64>()
                            / data.observations() as f64
                    };
                    let (m1, _) = p.run_em(m0.clone(), &data);
                    println!(
                        "{} tp {tp} k {k} {g:?}: guess train {:.4} held {:.4}; em train {:.4} held {:.4}",
                        kind.name(),
                        tr(&m0),
                        h(&m0),
                        tr(&m1),
                        h(&m1)
                    );
                }
            }
        }
    }
}

#[test]
#[ignore]
fn diagnose2() {
    use crate::agents::StrategyKind;
    use crate::learn::{Learner, SequenceModel, TransducerParams};
    use crate::trace::training_traces;
    use crate::world::training_maps;
    let maps = training_maps();
    for kind in [StrategyKind::CRASH] {
        let traces = training_traces(kind, &maps, 1500, 2015).unwrap();
        for h in 0..6 {
            let train: Vec<Trace> = traces
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != h)
                .map(|(_, t)| t.clone())
                .collect();
            let t = TransducerParams::new(MemoryModel::MODEL3)
                .fit(&train, "c")
                .unwrap();
            let s = t.score(&traces[h]);
            let distinct: std::collections::BTreeSet<usize> =
                traces[h].observations.iter().map(|o| o.code()).collect();
            println!(
                "held {} ({}): transducer {:.4}, distinct obs {}",
                h,
                maps[h].name(),
                s.log_prob / s.observations as f64,
                distinct.len()
            );
            let steps = t.step_log_probs(&traces[h]);
            let bad: Vec<(usize, f64)> = steps
                .iter()
                .copied()
                .enumerate()
                .filter(|(_, v)| *v < -0.5)
                .take(5)
                .collect();
            println!(
                "  first bad steps {:?} obs {:?}",
                bad,
                bad.iter()
                    .map(|(i, _)| traces[h].observations[*i])
                    .collect::<Vec<_>>()
            );
        }
    }
}
