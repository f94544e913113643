use super::*;
use crate::agents::{ActionSet, Rule, RuleAgent, StrategyKind};
use crate::learn::{LearnerParams, TransducerParams};
use crate::trace::{Observation, record};
use crate::world::{Map, RandomMapParams, training_maps};
const D: Action = Action::DOWN;
const L: Action = Action::LEFT;
const R: Action = Action::RIGHT;
const S: Action = Action::STAND;
const U: Action = Action::UP;
use proptest::prelude::{
    ProptestConfig, TestCaseError, prop, prop_assert, prop_assert_eq, proptest,
};
use proptest::strategy::Strategy as _;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn trace(obs: &[(u8, Action)]) -> Trace {
    Trace {
        observations: obs
            .iter()
            .map(|&(x, y)| Observation::new(Perception::from_code(x).unwrap(), y))
            .collect(),
        ..Trace::default()
    }
}

/// The thesis's schema as the features see it.
fn bits4() -> Space {
    Space::of(&Schema::bits4())
}

fn close(a: f64, b: f64) {
    assert!((a - b).abs() < 1e-12, "{a} != {b}");
}

fn f(name: &str) -> Feature {
    name.parse().unwrap()
}

/// The features a model chose ([`chosen_features`]).
fn chosen(m: &CtxModel) -> Vec<Feature> {
    chosen_features(m.shape(), m.space)
}

#[test]
fn features_print_and_parse() {
    for s in [
        "x0", "x3", "y1", "y2", "d1", "d4", "p0", "p7", "len", "xrun", "vert", "horz", "hpar",
        "vpar", "rcmp",
    ] {
        assert_eq!(f(s).to_string(), s);
    }
    for bad in ["", "y0", "d0", "z1", "x", "xx", "len2", "x-1", "p8", "p"] {
        assert!(bad.parse::<Feature>().is_err(), "{bad}");
    }
    assert_eq!(
        candidates(MemoryModel::MODEL3, 3, bits4()),
        [
            "x0", "x1", "y1", "d2", "d3", "p0", "p1", "p2", "p3", "len", "rcmp", "xrun", "vert",
            "horz", "hpar", "vpar"
        ]
        .map(f)
    );
    // Without an action in the window, `d1` (= y_{t-1}) is a candidate.
    assert_eq!(
        candidates(MemoryModel::MODEL1, 2, bits4()),
        [
            "x0", "d1", "d2", "p0", "p1", "p2", "p3", "len", "rcmp", "xrun", "vert", "horz",
            "hpar", "vpar"
        ]
        .map(f)
    );
    assert_eq!(
        candidates(MemoryModel::new(1, 2).unwrap(), 0, bits4()),
        [
            "x0", "y1", "y2", "p0", "p1", "p2", "p3", "len", "rcmp", "xrun", "vert", "horz",
            "hpar", "vpar"
        ]
        .map(f)
    );
}

/// `rcmp` by hand over runs R | D | L | U U | R: the current run's length against the last
/// run's (0 shorter, 1 as long, 2 longer), times two, plus 1 when the two runs before were as long
/// as each other; 6 before the current run has a run before it.
#[test]
fn the_run_rhythm_by_hand() {
    let actions = [R, D, L, U, U, R];
    let expected = [6, 6, 2, 3, 3, 5, 0];
    let shape = [f("rcmp")];
    let mut h = History::new(MemoryModel::MODEL1, bits4());
    for (t, &want) in expected.iter().enumerate() {
        h.push_perception(Perception::from_code(0).unwrap());
        assert_eq!(h.values(&shape, MemoryModel::MODEL1), [want], "step {t}");
        if let Some(&y) = actions.get(t) {
            h.push_action(y);
        }
    }
}

#[test]
fn every_feature_extracted_by_hand() {
    // (x_t, y_t): runs R R | D D D | L | R R R R R | S.
    let steps = [
        (3, R),
        (0, R),
        (5, D),
        (0, D),
        (9, D),
        (2, L),
        (4, R),
        (0, R),
        (0, R),
        (0, R),
        (0, R),
        (7, S),
    ];
    let shape = [
        "x0", "x1", "y1", "d1", "d2", "d3", "len", "xrun", "vert", "horz", "hpar", "vpar", "p0",
        "p1", "p2", "p3",
    ]
    .map(f);
    let memory = MemoryModel::MODEL3;
    // Padding: perception 16, action 5, run length 4, parity 2. Run bins: 1 -> 0, 2 -> 1,
    // 3-4 -> 2, 5+ -> 3. `hpar`: the horizontal moves since the last vertical one, mod 2.
    // `p0 .. p3`: the up, down, left and right bits of `x_t` (8, 4, 2, 1 in its code); the
    // padding before the first perception is 2 (the bit's two values, then padding, unknown).
    // Codes: up 0, down 1, left 2, right 3, stand 4.
    let expected: [[u32; 16]; 12] = [
        [3, 16, 5, 5, 5, 5, 4, 16, 5, 5, 2, 2, 0, 0, 1, 1],
        [0, 3, 3, 3, 5, 5, 0, 3, 5, 3, 1, 0, 0, 0, 0, 0],
        [5, 0, 3, 3, 5, 5, 1, 3, 5, 3, 0, 0, 0, 1, 0, 1],
        [0, 5, 1, 1, 3, 5, 0, 5, 1, 3, 0, 1, 0, 0, 0, 0],
        [9, 0, 1, 1, 3, 5, 1, 5, 1, 3, 0, 0, 1, 0, 0, 1],
        [2, 9, 1, 1, 3, 5, 2, 5, 1, 3, 0, 1, 0, 0, 1, 0],
        [4, 2, 2, 2, 1, 3, 0, 2, 1, 2, 1, 0, 0, 1, 0, 0],
        [0, 4, 3, 3, 2, 1, 0, 4, 1, 3, 0, 0, 0, 0, 0, 0],
        [0, 0, 3, 3, 2, 1, 1, 4, 1, 3, 1, 0, 0, 0, 0, 0],
        [0, 0, 3, 3, 2, 1, 2, 4, 1, 3, 0, 0, 0, 0, 0, 0],
        [0, 0, 3, 3, 2, 1, 2, 4, 1, 3, 1, 0, 0, 0, 0, 0],
        [7, 0, 3, 3, 2, 1, 3, 4, 1, 3, 0, 0, 0, 1, 1, 1],
    ];
    let mut h = History::new(MemoryModel::MODEL3, bits4());
    for (t, &(x, y)) in steps.iter().enumerate() {
        h.push_perception(Perception::from_code(x).unwrap());
        assert_eq!(h.values(&shape, memory), expected[t], "step {t}");
        h.push_action(y);
    }
    // The stand is a new run, and moves neither the last vertical nor the last horizontal move,
    // nor either parity.
    assert_eq!(h.runs[..4], [4, 3, 2, 1]);
    h.push_perception(Perception::from_code(0).unwrap());
    assert_eq!(
        h.values(&shape, memory),
        [0, 7, 4, 4, 3, 2, 0, 7, 1, 3, 0, 0, 0, 0, 0, 0]
    );
    // The unknown perception's bits are the unknown value, 3.
    h.push_action(U);
    h.push_perception(Schema::bits4().unknown());
    assert_eq!(h.values(&shape[12..], memory), [3, 3, 3, 3]);
}

/// The mean of distributions, written out.
fn mean_of(ds: &[[f64; 5]]) -> [f64; 5] {
    std::array::from_fn(|y| ds.iter().map(|d| d[y]).sum::<f64>() / ds.len() as f64)
}

#[test]
fn witten_bell_over_the_lattice_by_hand() {
    // Training (x, y): (1,U) (1,U) (1,D) (2,L); shape (y1, x0).
    let p = CtxParams::new(MemoryModel::MODEL3);
    let sel = Selection {
        shape: vec![f("y1"), f("x0")],
        heldout: vec![],
    };
    let m = p
        .fit_selection(
            &[trace(&[(1, U), (1, U), (1, D), (2, L)])],
            "t",
            sel,
            Backoff::uniform(2),
        )
        .unwrap();
    // (y1, x0) per step: (-,1) U; (U,1) U; (U,1) D; (D,2) L.
    // {}: U 2, D 1, L 1: N = 4, T = 3 over the uniform: (c + 3/5)/7.
    let root = [2.6 / 7.0, 1.6 / 7.0, 1.6 / 7.0, 0.6 / 7.0, 0.6 / 7.0];
    let wb = |c: [f64; 5], lower: [f64; 5]| -> [f64; 5] {
        let n: f64 = c.iter().sum();
        let t = c.iter().filter(|&&v| v > 0.0).count() as f64;
        std::array::from_fn(|y| (c[y] + t * lower[y]) / (n + t))
    };
    // {y1}: '-' U 1; U: U 1, D 1; D: L 1. {x0}: 1: U 2, D 1; 2: L 1.
    let y_pad = wb([1.0, 0.0, 0.0, 0.0, 0.0], root);
    let y_up = wb([1.0, 1.0, 0.0, 0.0, 0.0], root);
    let y_down = wb([0.0, 0.0, 1.0, 0.0, 0.0], root);
    let x_1 = wb([2.0, 1.0, 0.0, 0.0, 0.0], root);
    // {y1, x0} backs off to the mean of its two parents.
    // Test (1,U) (1,D) (3,R):
    //  t0 (-,1) seen, U 1: WB over mean(P(.|y1 = -), P(.|x0 = 1)).
    //  t1 (U,1) seen, U 1 D 1: WB over mean(P(.|y1 = U), P(.|x0 = 1)).
    //  t2 (D,3) unseen; x0 = 3 unseen too, so P(.|x0 = 3) is its only parent's, the root:
    //     mean(P(.|y1 = D), root).
    let p0 = wb([1.0, 0.0, 0.0, 0.0, 0.0], mean_of(&[y_pad, x_1]))[0];
    let p1 = wb([1.0, 1.0, 0.0, 0.0, 0.0], mean_of(&[y_up, x_1]))[1];
    let p2 = mean_of(&[y_down, root])[3];
    let test = trace(&[(1, U), (1, D), (3, R)]);
    let s = m.score(&test);
    assert_eq!((s.observations, s.transitions), (3, 3));
    close(s.log_prob, p0.ln() + p1.ln() + p2.ln());
    let steps = m.step_log_probs(&test);
    close(steps[0], p0.ln());
    close(steps[1], p1.ln());
    close(steps[2], p2.ln());
    // A context unseen in every sub-shape is the root.
    let mut h = History::new(MemoryModel::MODEL3, bits4());
    h.push_perception(Perception::from_code(1).unwrap());
    h.push_action(R);
    h.push_perception(Perception::from_code(5).unwrap());
    let d = m.distribution(&h);
    for y in 0..5 {
        close(d[y], root[y]);
    }
    assert!(!m.is_deterministic());
    assert_eq!(m.shape_text(), "y1 x0");
    assert_eq!(m.structure().shape, "y1 x0");
    assert_eq!(m.structure().states, None);
    // The clone takes the one action where training was deterministic, else samples.
    let mut agent = m.agent(0);
    assert_eq!(
        agent.action_probs(Perception::from_code(1).unwrap())[..5],
        [1.0, 0.0, 0.0, 0.0, 0.0]
    );
    agent.observe(Perception::from_code(1).unwrap(), U);
    let probs = agent.action_probs(Perception::from_code(1).unwrap());
    close(probs[1], p1);
}

/// Twenty-four short traces (one fold each) of 16 perceptions drawn at random, whose action is a
/// function of `x_t` alone (`by_x`) or of `y_{t-1}` alone (the next of U, D, L, R, S).
fn one_variable_traces(by_x: bool, seed: u64) -> Vec<Trace> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let actions = [U, D, L, R, S];
    (0..24)
        .map(|_| {
            let mut y = 0;
            let obs: Vec<(u8, Action)> = (0..30)
                .map(|_| {
                    let x = rng.random_range(0..16u8);
                    y = if by_x {
                        usize::from(x % 5)
                    } else {
                        (y + 1) % 5
                    };
                    (x, actions[y])
                })
                .collect();
            trace(&obs)
        })
        .collect()
}

#[test]
fn learned_backoff_trusts_the_parent_that_predicts_held_out_steps() {
    // Shape (y1, x0): its contexts are too many for 29 steps per fold, so held-out steps back off.
    // Where the action follows x_t, the parent without y1 (position 0) predicts them and the one
    // without x_t does not; where it follows y_{t-1}, the other way round. The mean weighs both
    // 1/2 and a model with it scores a new trace worse.
    let memory = MemoryModel::MODEL3;
    let space = bits4();
    let features = candidates(memory, 3, space);
    let at = |name: &str| features.iter().position(|c| *c == f(name)).unwrap();
    let subset = [at("y1"), at("x0")];
    let sel = Selection {
        shape: vec![f("y1"), f("x0")],
        heldout: vec![],
    };
    let p = CtxParams {
        adaptive: false,
        ..CtxParams::new(memory)
    };
    for (by_x, trusted) in [(true, 0), (false, 1)] {
        let traces = one_variable_traces(by_x, 5);
        let cols = Columns::new(&traces, &features, memory, space, 24, 0);
        assert_eq!(cols.fold_count, 24);
        let learned = backoff::learn(&cols, &subset, &features, space);
        let w = learned.of(3);
        assert!(w[trusted] > 0.7, "by_x {by_x}: {w:?}");
        assert!((w[0] + w[1] - 1.0).abs() < 1e-12, "{w:?}");
        // The one-parent sub-shapes back off to the root alone.
        assert_eq!(
            (learned.of(1), learned.of(2)),
            (&[1.0, 0.0][..], &[0.0, 1.0][..])
        );
        assert_eq!(learned.of(0), &[0.0, 0.0]);
        // Stored and read back, the weights are valid.
        assert_eq!(
            Backoff::from_values(2, learned.values().to_vec()).unwrap(),
            learned
        );
        let tests = one_variable_traces(by_x, 6);
        let score = |b: Backoff| {
            let m = p.fit_selection(&traces, "t", sel.clone(), b).unwrap();
            tests.iter().map(|t| m.score(t).log_prob).sum::<f64>()
        };
        let (with_learned, with_mean) = (score(learned.clone()), score(Backoff::uniform(2)));
        assert!(
            with_learned > with_mean + 5.0,
            "{with_learned} vs {with_mean}"
        );
    }
}

#[test]
fn backoff_weights_are_checked() {
    assert_eq!(
        Backoff::uniform(2).values(),
        &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.5, 0.5]
    );
    assert_eq!(Backoff::uniform(0).values(), &[] as &[f64]);
    for (values, want) in [
        (vec![0.0; 7], "expected 8 weights"),
        (vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.6, 0.6], "sum to 1.2"),
        (
            vec![0.0, 0.0, 1.0, 0.5, 0.0, 1.0, 0.5, 0.5],
            "does not have",
        ),
        (vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.5, -0.5], "negative"),
        (
            vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0, f64::NAN, 0.5],
            "not finite",
        ),
    ] {
        let e = Backoff::from_values(2, values).unwrap_err();
        assert!(e.contains(want), "{want}: {e}");
    }
    let e = Backoff::from_values(70, vec![]).unwrap_err();
    assert!(e.contains("at most 8"), "{e}");
}

#[test]
fn prequential_scoring_by_hand() {
    // The training of `witten_bell_over_the_lattice_by_hand`: (1,U) (1,U) (1,D) (2,L), shape
    // (y1, x0); the test trace meets contexts again.
    let sel = Selection {
        shape: vec![f("y1"), f("x0")],
        heldout: vec![],
    };
    let train = [trace(&[(1, U), (1, U), (1, D), (2, L)])];
    let fit = |adaptive| {
        CtxParams {
            adaptive,
            ..CtxParams::new(MemoryModel::MODEL3)
        }
        .fit_selection(&train, "t", sel.clone(), Backoff::uniform(2))
        .unwrap()
    };
    let (adaptive, fixed) = (fit(true), fit(false));
    let wb = |c: [f64; 5], lower: [f64; 5]| -> [f64; 5] {
        let n: f64 = c.iter().sum();
        let t = c.iter().filter(|&&v| v > 0.0).count() as f64;
        std::array::from_fn(|y| (c[y] + t * lower[y]) / (n + t))
    };
    let root = [2.6 / 7.0, 1.6 / 7.0, 1.6 / 7.0, 0.6 / 7.0, 0.6 / 7.0];
    let y_pad = wb([1.0, 0.0, 0.0, 0.0, 0.0], root);
    let y_up = wb([1.0, 1.0, 0.0, 0.0, 0.0], root);
    let y_down = wb([0.0, 0.0, 1.0, 0.0, 0.0], root);
    let x_1 = wb([2.0, 1.0, 0.0, 0.0, 0.0], root);
    let lower_u1 = mean_of(&[y_up, x_1]);
    let test = trace(&[(1, U), (1, U), (1, D), (3, R), (3, R), (3, R), (3, L)]);
    // (y1, x0) per step: (-,1) (U,1) (U,1) (D,3) (R,3) (R,3) (R,3).
    let want = [
        // Seen in training, first time here: as scored statically.
        wb([1.0, 0.0, 0.0, 0.0, 0.0], mean_of(&[y_pad, x_1]))[0],
        wb([1.0, 1.0, 0.0, 0.0, 0.0], lower_u1)[0],
        // (U,1) again: training's U 1, D 1 plus this trace's U 1.
        wb([2.0, 1.0, 0.0, 0.0, 0.0], lower_u1)[1],
        // (D,3): x0 = 3 unseen, so its back-off; first time here.
        mean_of(&[y_down, root])[3],
        // (R,3): unseen in every sub-shape, the root; then this trace's own R 1, R 2.
        root[3],
        wb([0.0, 0.0, 0.0, 1.0, 0.0], root)[3],
        wb([0.0, 0.0, 0.0, 2.0, 0.0], root)[2],
    ];
    let steps = adaptive.step_log_probs(&test);
    for (t, (&got, &p)) in steps.iter().zip(&want).enumerate() {
        assert!((got - p.ln()).abs() < 1e-12, "step {t}: {got} != ln {p}");
    }
    close(
        adaptive.score(&test).log_prob,
        want.iter().map(|p| p.ln()).sum(),
    );
    // Without `adaptive`, a repeat scores as its first time.
    let fixed_steps = fixed.step_log_probs(&test);
    close(
        fixed_steps[2],
        wb([1.0, 1.0, 0.0, 0.0, 0.0], lower_u1)[1].ln(),
    );
    close(fixed_steps[5], root[3].ln());
    for t in [0, 1, 3, 4] {
        close(fixed_steps[t], steps[t]);
    }
    // In a context training never saw, the trace's own evidence takes over: the second R in
    // (R,3) scores (1 + root(R)) / 2 where the static scoring keeps the root's R.
    assert!(steps[5] > fixed_steps[5]);

    // Weighted (segmentation's): all ones is the prequential score, all zeros the static one.
    assert!(adaptive.adapts() && !fixed.adapts());
    assert_eq!(adaptive.weighted_step_log_probs(&test, &[1.0; 7]), steps);
    assert_eq!(
        adaptive.weighted_step_log_probs(&test, &[0.0; 7]),
        fixed_steps
    );
    assert_eq!(fixed.weighted_step_log_probs(&test, &[1.0; 7]), fixed_steps);
    // Fractions: Witten-Bell's T is sum_y min(1, C(y)). Step 1 counts half, step 4 a quarter.
    let soft = |c: [f64; 5], lower: [f64; 5]| -> [f64; 5] {
        let n: f64 = c.iter().sum();
        let t: f64 = c.iter().map(|&v| v.min(1.0)).sum();
        std::array::from_fn(|y| (c[y] + t * lower[y]) / (n + t))
    };
    let w = [1.0, 0.5, 1.0, 1.0, 0.25, 1.0, 1.0];
    let got = adaptive.weighted_step_log_probs(&test, &w);
    // (U,1) again: U 1 + 0.5, D 1, so T = 2: (1 + 2 L(D)) / 4.5.
    close(got[2], soft([1.5, 1.0, 0.0, 0.0, 0.0], lower_u1)[1].ln());
    close(got[2], ((1.0 + 2.0 * lower_u1[1]) / 4.5).ln());
    // (R,3) after a quarter of an R: one action seen, so (0.25 + 0.25 root(R)) / 0.5, the same
    // as after a whole one; after 1.25 R's, L gets root(L) / 2.25 (a whole 2 R's: root(L) / 3).
    close(got[5], steps[5]);
    close(got[6], (root[2] / 2.25).ln());
    close(steps[6], (root[2] / 3.0).ln());
    for t in [0, 1, 3, 4] {
        close(got[t], steps[t]);
    }
}

#[test]
fn heldout_of_the_empty_shape_by_hand() {
    // Two traces, so two folds, each trace its own. A: U U D; B: U L.
    let a = trace(&[(0, U), (0, U), (0, D)]);
    let b = trace(&[(0, U), (0, L)]);
    let memory = MemoryModel::MODEL3;
    let features = candidates(memory, 3, bits4());
    let cols = Columns::new(&[a, b], &features, memory, bits4(), 6, 0);
    assert_eq!(cols.fold_count, 2);
    let sel = select(&cols, &features, bits4(), 0, 0.0);
    // A held out, trained on B (U 1, L 1; N 2, T 2): P(U) = 1.4/4, P(D) = 0.4/4.
    // B held out, trained on A (U 2, D 1; N 3, T 2): P(U) = 2.4/5, P(L) = 0.4/5.
    let ll = 2.0 * (1.4f64 / 4.0).ln() + (0.1f64).ln() + (2.4f64 / 5.0).ln() + (0.08f64).ln();
    assert_eq!(sel.shape, vec![]);
    assert_eq!(sel.heldout.len(), 1);
    close(sel.heldout[0], ll / 5.0);
    // One trace: contiguous blocks; one observation: no folds, no selection.
    let one = Columns::new(
        &[trace(&[(0, U), (0, U), (0, D), (0, U)])],
        &features,
        memory,
        bits4(),
        2,
        0,
    );
    assert_eq!(one.folds, [0, 0, 1, 1]);
    let single = Columns::new(&[trace(&[(0, U)])], &features, memory, bits4(), 6, 0);
    assert_eq!(single.fold_count, 1);
    assert_eq!(
        select(&single, &features, bits4(), 6, 0.0).heldout,
        Vec::<f64>::new()
    );
}

/// Runs an agent on a map.
fn run(map: &Map, agent: &mut dyn Strategy, steps: usize, seed: u64) -> Trace {
    record(map, agent, None, steps, seed).unwrap()
}

/// A strategy's traces on the six training maps.
fn on_training_maps(build: &dyn Fn(u64) -> Box<dyn Strategy>, steps: usize) -> Vec<Trace> {
    training_maps()
        .iter()
        .enumerate()
        .map(|(i, m)| run(m, &mut *build(100 + i as u64), steps, 7 + i as u64))
        .collect()
}

#[test]
fn cross_validation_equals_refitting_without_each_fold() {
    // Three traces, three folds: the held-out score of the empty shape and of the first feature is
    // the sum, over the traces, of that model trained on the other two scoring it (beyond one
    // feature the criterion is the chain of prefixes, the model the lattice).
    let maps = training_maps();
    let traces: Vec<Trace> = (0..3)
        .map(|i| {
            run(
                &maps[i],
                &mut StrategyKind::RND_CRASH.build(i as u64),
                400,
                i as u64,
            )
        })
        .collect();
    // The selection's criterion scores a held-out step by the other folds' counts alone: the
    // static scoring, not the prequential one.
    let p = CtxParams {
        adaptive: false,
        ..CtxParams::new(MemoryModel::MODEL3)
    };
    let model = p.fit(&traces, "rc").unwrap();
    let n: usize = traces.iter().map(Trace::len).sum();
    assert!(!model.shape().is_empty());
    assert_eq!(model.heldout().len(), model.shape().len() + 1);
    for l in 0..=1 {
        let mut ll = 0.0;
        for held in 0..3 {
            let rest: Vec<Trace> = (0..3)
                .filter(|&i| i != held)
                .map(|i| traces[i].clone())
                .collect();
            let sel = Selection {
                shape: model.shape()[..l].to_vec(),
                heldout: vec![],
            };
            ll += p
                .fit_selection(&rest, "rc", sel, Backoff::uniform(l))
                .unwrap()
                .score(&traces[held])
                .log_prob;
        }
        let got = model.heldout()[l] * n as f64;
        assert!(
            (got - ll).abs() < 1e-9 * ll.abs(),
            "level {l}: {got} != {ll}"
        );
    }
    // Each accepted feature raised the held-out likelihood.
    assert!(model.heldout().windows(2).all(|w| w[1] > w[0]));
}

/// A strategy of our own: go back to the move before the last change of direction (the second
/// last distinct action) when it is free, else a uniform free move. Its action depends on `d2`
/// (and on what blocks), which no window of one action holds.
#[derive(Debug, Clone, Default)]
struct SecondLast {
    runs: [Option<Action>; 2],
}

impl Rule for SecondLast {
    fn options(&self, x: Perception) -> ActionSet {
        match self.runs[1] {
            Some(a) if a != S && !x.blocks(a) => ActionSet::only(a),
            _ => ActionSet::free_moves(x),
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        if self.runs[0] != Some(y) {
            self.runs = [Some(y), self.runs[0]];
        }
    }
    fn reset(&mut self) {
        *self = SecondLast::default();
    }
}

#[test]
fn selection_finds_the_feature_the_action_depends_on() {
    let build = |seed| -> Box<dyn Strategy> {
        Box::new(RuleAgent::new(
            "second_last",
            true,
            SecondLast::default(),
            seed,
        ))
    };
    let traces = on_training_maps(&build, 1500);
    for memory in [MemoryModel::MODEL1, MemoryModel::MODEL3] {
        // The greedy search takes it first; the fitted shape (in the candidates' order) has it.
        let features = candidates(memory, 3, bits4());
        let cols = Columns::new(&traces, &features, memory, bits4(), 6, 0);
        let greedy = select(&cols, &features, bits4(), 6, 0.0);
        assert_eq!(greedy.shape[0], f("d2"), "{memory}: {:?}", greedy.shape);
        let m = CtxParams::new(memory).fit(&traces, "sl").unwrap();
        assert!(m.shape().contains(&f("d2")), "{memory}: {}", m.shape_text());
    }
    // Crash is a function of (x_t, y_{t-1}): both are chosen, and x_{t-1} is not needed first.
    let crash = on_training_maps(&|s| StrategyKind::CRASH.build(s), 1500);
    let m = CtxParams::new(MemoryModel::MODEL3)
        .fit(&crash, "crash")
        .unwrap();
    assert!(
        chosen(&m)[..2].contains(&f("x0")) && chosen(&m)[..2].contains(&f("y1")),
        "{}",
        m.shape_text()
    );
    assert!(m.is_deterministic(), "{}", m.shape_text());
    // Walk is a function of x_t alone: of its up, left and right bits (the first free of right,
    // up, left, down; where those three are blocked, down is free on every connected map), which
    // the evidence step finds in place of the greedy `x0`, so unseen perceptions are no guess.
    let walk = on_training_maps(&|s| StrategyKind::WALK.build(s), 1500);
    let m = CtxParams::new(MemoryModel::MODEL3)
        .fit(&walk, "walk")
        .unwrap();
    assert_eq!(m.shape(), ["p0", "p2", "p3"].map(f), "{}", m.shape_text());
    // Spiral turns when its leg is as long as the last one, or one longer after a pair of equal
    // legs: the run rhythm is its leg counter, which no bin of the run's length holds.
    let spiral = on_training_maps(&|s| StrategyKind::SPIRAL.build(s), 1500);
    let m = CtxParams::new(MemoryModel::MODEL3)
        .fit(&spiral, "spiral")
        .unwrap();
    assert!(m.shape().contains(&f("rcmp")), "{}", m.shape_text());
}

#[test]
fn settings_are_checked() {
    let ok = CtxParams::default();
    assert!(ok.check().is_ok());
    for (p, want) in [
        (CtxParams { runs: 9, ..ok }, "runs"),
        (CtxParams { folds: 1, ..ok }, "folds"),
        (CtxParams { folds: 65, ..ok }, "folds"),
        (
            CtxParams {
                max_features: 9,
                ..ok
            },
            "max_features",
        ),
        (
            CtxParams {
                min_gain: -1.0,
                ..ok
            },
            "min_gain",
        ),
        (
            CtxParams {
                min_gain: f64::NAN,
                ..ok
            },
            "min_gain",
        ),
    ] {
        let e = p.check().unwrap_err().to_string();
        assert!(e.contains("ctx") && e.contains(want), "{e}");
    }
    assert!(
        ok.fit(&[Trace::default()], "empty")
            .unwrap_err()
            .to_string()
            .contains("no observations")
    );
}

/// Checks every step of `t` under `m`: a distribution summing to 1 with every action positive,
/// the score the sum of the step terms, and the agent following the trace agreeing.
fn check_consistent(m: &CtxModel, t: &Trace) -> std::result::Result<(), TestCaseError> {
    let steps = m.step_log_probs(t);
    prop_assert_eq!(steps.len(), t.len());
    let mut agent = m.agent(3);
    let mut h = History::new(MemoryModel::MODEL3, bits4());
    let mut sum = 0.0;
    for (o, &lp) in t.observations.iter().zip(&steps) {
        h.push_perception(o.perception);
        let d = m.distribution(&h);
        let total: f64 = d.iter().sum();
        prop_assert!((total - 1.0).abs() < 1e-9, "sums to {}", total);
        prop_assert!(d[..5].iter().all(|&p| p > 0.0), "{:?}", d);
        prop_assert!((d[o.action.index()].ln() - lp).abs() < 1e-9);
        // The clone's distribution: one-hot where training was deterministic, else `P(. | c)`.
        let probs = agent.action_probs(o.perception);
        if probs != d {
            prop_assert_eq!(probs.iter().filter(|&&p| p == 1.0).count(), 1);
            prop_assert_eq!(probs.iter().sum::<f64>(), 1.0);
            prop_assert_eq!(argmax(&probs), argmax(&d));
        }
        agent.observe(o.perception, o.action);
        h.push_action(o.action);
        sum += lp;
    }
    let s = m.score(t);
    prop_assert!((s.log_prob - sum).abs() < 1e-9 * (1.0 + sum.abs()));
    Ok(())
}

/// Checks the prequential scoring of `t` under `m` against the static scoring of the same
/// counts (`fixed`): every step's distribution sums to 1 with every action positive, the first
/// step in each context scores as statically, and the score is the sum of the step terms.
fn check_prequential(
    m: &CtxModel,
    fixed: &CtxModel,
    t: &Trace,
) -> std::result::Result<(), TestCaseError> {
    let steps = m.step_log_probs(t);
    let statics = fixed.step_log_probs(t);
    let mut h = m.history();
    let mut met = std::collections::HashSet::new();
    let mut firsts = Vec::new();
    for o in &t.observations {
        h.push_perception(o.perception);
        firsts.push(met.insert(m.key(&h)));
        h.push_action(o.action);
    }
    let mut checked = Ok(());
    m.for_each_adaptive_dist(t, |i, d, y| {
        let total: f64 = d.iter().sum();
        if (total - 1.0).abs() > 1e-9 || d.iter().any(|&p| p <= 0.0) {
            checked = Err(TestCaseError::fail(format!("step {i}: {d:?}")));
        } else if (d[y].ln() - steps[i]).abs() > 1e-12 {
            checked = Err(TestCaseError::fail(format!("step {i}: not its score")));
        } else if firsts[i] && (steps[i] - statics[i]).abs() > 1e-9 {
            checked = Err(TestCaseError::fail(format!(
                "step {i}: first in its context, {} != static {}",
                steps[i], statics[i]
            )));
        }
    });
    checked?;
    let sum: f64 = steps.iter().sum();
    prop_assert!((m.score(t).log_prob - sum).abs() < 1e-9 * (1.0 + sum.abs()));
    Ok(())
}

fn traces() -> impl proptest::strategy::Strategy<Value = Vec<Trace>> {
    prop::collection::vec(
        prop::collection::vec((0u8..4, 0u8..5), 0..60).prop_map(|v| {
            let obs: Vec<(u8, Action)> = v
                .iter()
                .map(|&(x, y)| (x, Action::from_code(y).unwrap()))
                .collect();
            trace(&obs)
        }),
        1..5,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn distributions_sum_to_one_and_scores_agree(
        memory in prop::sample::select(vec![
            MemoryModel::MODEL1,
            MemoryModel::MODEL3,
            MemoryModel::new(3, 2).unwrap(),
        ]),
        runs in 0u8..4,
        folds in 2u8..5,
        seed in 0u64..4,
        ts in traces(),
        test in traces(),
    ) {
        let p = CtxParams { runs, folds, ..CtxParams::new(memory) }.with_seed(seed);
        let Ok(m) = p.fit(&ts, "p") else {
            prop_assert!(ts.iter().all(Trace::is_empty));
            return Ok(());
        };
        prop_assert!(chosen(&m).len() <= usize::from(p.max_features));
        // Each feature the greedy search adds gains; read by its parts, `x0` need not gain at
        // every part.
        if chosen(&m) == m.shape() {
            prop_assert!(m.heldout().windows(2).all(|w| w[1] > w[0]));
        }
        let fixed = CtxParams { adaptive: false, ..p }.fit(&ts, "p").unwrap();
        prop_assert_eq!(fixed.shape(), m.shape());
        for t in ts.iter().chain(&test) {
            check_consistent(&fixed, t)?;
            check_prequential(&m, &fixed, t)?;
        }
        // Same data, same seed: the same model.
        let again = p.fit(&ts, "p").unwrap();
        prop_assert_eq!(again.parts().1.contexts, m.parts().1.contexts);
        // No more traces than folds: another seed, the same model too (an experiment trains it
        // once for every seed).
        let filled = ts.iter().filter(|t| !t.is_empty()).count();
        prop_assert_eq!(p.seed_matters(&ts), filled > usize::from(folds));
        if !p.seed_matters(&ts) {
            let other = p.with_seed(seed + 1000).fit(&ts, "p").unwrap();
            prop_assert_eq!(other.shape(), m.shape());
            prop_assert_eq!(other.heldout(), m.heldout());
            prop_assert_eq!(other.parts().1.contexts, m.parts().1.contexts);
        }
    }
}

#[test]
fn the_seed_matters_only_with_more_traces_than_folds() {
    let t = trace(&[(0, U), (1, D)]);
    let empty = trace(&[]);
    let p = CtxParams {
        folds: 3,
        ..CtxParams::default()
    };
    assert!(!p.seed_matters(&[t.clone(), t.clone(), empty.clone(), t.clone()]));
    assert!(p.seed_matters(&[t.clone(), t.clone(), t.clone(), t]));
    assert!(!p.seed_matters(&[empty]));
}

/// Our own hidden-state strategies, written only here (issue 10: do not tune to the six).
///
/// A lawn mower: horizontal sweeps, advancing one row at each end. Its hidden state is the sweep
/// direction and the advance direction (down first); at a corner (sweep and advance blocked) it
/// turns the advance around. Its random twin, at a corner, turns the advance around or sweeps back
/// along the same row, a half each; everywhere else the two agree.
#[derive(Debug, Clone)]
struct Mower {
    random: bool,
    sweep: Action,
    advance: Action,
}

impl Mower {
    fn new(random: bool) -> Mower {
        Mower {
            random,
            sweep: R,
            advance: D,
        }
    }
}

impl Rule for Mower {
    fn options(&self, x: Perception) -> ActionSet {
        let back = self.sweep.opposite();
        if !x.blocks(self.sweep) {
            ActionSet::only(self.sweep)
        } else if !x.blocks(self.advance) {
            ActionSet::only(self.advance)
        } else if !x.blocks(self.advance.opposite()) {
            let turn = ActionSet::only(self.advance.opposite());
            if self.random && !x.blocks(back) {
                turn.with(back)
            } else {
                turn
            }
        } else if !x.blocks(back) {
            ActionSet::only(back)
        } else {
            ActionSet::only(S)
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        if y == S || y == self.sweep {
            return;
        }
        if y == self.advance.opposite() {
            self.advance = y;
        }
        // An advance or a sweep back both turn the sweep around.
        self.sweep = self.sweep.opposite();
    }
    fn reset(&mut self) {
        *self = Mower::new(self.random);
    }
}

/// A right-hand wall follower with a heading (up first): the first free of turning right, straight
/// on, turning left, turning back. Its random twin, where both turning right and straight on are
/// free, takes either, a half each.
#[derive(Debug, Clone)]
struct WallFollower {
    random: bool,
    heading: Action,
}

fn right_of(a: Action) -> Action {
    match a {
        U => R,
        R => D,
        D => L,
        L => U,
        other => other,
    }
}

impl Rule for WallFollower {
    fn options(&self, x: Perception) -> ActionSet {
        let h = self.heading;
        let order = [
            right_of(h),
            h,
            right_of(right_of(right_of(h))),
            h.opposite(),
        ];
        let first = ActionSet::first_free(x, &order);
        if self.random && !x.blocks(order[0]) && !x.blocks(order[1]) {
            first.with(order[1])
        } else {
            first
        }
    }
    fn update(&mut self, _: Perception, y: Action) {
        if y != S {
            self.heading = y;
        }
    }
    fn reset(&mut self) {
        self.heading = U;
    }
}

/// A strategy of the tests by name.
fn own_strategy(name: &str, seed: u64) -> Box<dyn Strategy> {
    let wall = |random| WallFollower { random, heading: U };
    match name {
        "mower" => Box::new(RuleAgent::new("mower", false, Mower::new(false), seed)),
        "rnd_mower" => Box::new(RuleAgent::new("rnd_mower", true, Mower::new(true), seed)),
        "wall" => Box::new(RuleAgent::new("wall", false, wall(false), seed)),
        "rnd_wall" => Box::new(RuleAgent::new("rnd_wall", true, wall(true), seed)),
        _ => unreachable!("no own strategy {name}"),
    }
}

/// Testing-Group-2-style random maps (300 single obstacles, 4 rectangles, connected).
fn random_maps(n: usize, seed: u64) -> Vec<Map> {
    let params = RandomMapParams {
        obstacles: 300,
        rects: 4,
        connected: true,
        ..RandomMapParams::default()
    };
    (0..n)
        .map(|i| {
            params
                .generate(crate::seed::derive(seed, &["ctx-test", &i.to_string()]))
                .unwrap()
        })
        .collect()
}

/// Trains a sequence model on a strategy's traces, under its label.
type Fit = dyn Fn(&[Trace], &str) -> Box<dyn SequenceModel>;

/// The share of test traces each candidate set of models names correctly, per strategy, and the
/// mean: train on the training maps, test on fresh random maps.
fn recognition(
    names: &[&str],
    build: &dyn Fn(&str, u64) -> Box<dyn Strategy>,
    fit: &Fit,
    maps: &[Map],
    steps: usize,
) -> Vec<f64> {
    let models: Vec<Box<dyn SequenceModel>> = names
        .iter()
        .map(|&n| fit(&on_training_maps(&|s| build(n, s), steps), n))
        .collect();
    names
        .iter()
        .enumerate()
        .map(|(truth, &n)| {
            let hits = maps
                .iter()
                .enumerate()
                .filter(|&(i, map)| {
                    let t = run(map, &mut *build(n, 1000 + i as u64), steps, 2000 + i as u64);
                    let ll: Vec<f64> = models.iter().map(|m| m.score(&t).log_prob).collect();
                    let best = ll.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    // A tie counts as a miss.
                    ll[truth] == best && ll.iter().filter(|&&v| v == best).count() == 1
                })
                .count();
            hits as f64 / maps.len() as f64
        })
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn ctx_fit(memory: MemoryModel) -> impl Fn(&[Trace], &str) -> Box<dyn SequenceModel> {
    move |ts, label| Box::new(CtxParams::new(memory).fit(ts, label).unwrap())
}

fn transducer_fit(memory: MemoryModel) -> impl Fn(&[Trace], &str) -> Box<dyn SequenceModel> {
    move |ts, label| Box::new(TransducerParams::new(memory).fit(ts, label).unwrap())
}

#[test]
fn own_hidden_state_twins_are_told_apart_on_new_maps() {
    let names = ["mower", "rnd_mower", "wall", "rnd_wall"];
    let maps = random_maps(12, 5);
    let ctx = recognition(
        &names,
        &own_strategy,
        &ctx_fit(MemoryModel::MODEL3),
        &maps,
        1500,
    );
    let tr = recognition(
        &names,
        &own_strategy,
        &transducer_fit(MemoryModel::MODEL3),
        &maps,
        1500,
    );
    eprintln!("own strategies {names:?}: ctx {ctx:?}, transducer {tr:?}");
    // Measured on these 12 maps: ctx [1, 1, 1, 1] (scored statically [0.75, 1, 0.92, 1]),
    // transducer [0.5, 1, 0.67, 1].
    assert!(mean(&ctx) >= 0.95, "ctx {ctx:?}");
    assert!(mean(&ctx) > mean(&tr), "ctx {ctx:?} transducer {tr:?}");
}

#[test]
fn thesis_strategies_are_told_apart_on_new_maps() {
    let names: Vec<&str> = StrategyKind::all()
        .iter()
        .take(6)
        .map(|k| k.name())
        .collect();
    let build = |n: &str, s| StrategyKind::by_name(n).unwrap().build(s);
    let maps = random_maps(12, 6);
    let ctx = recognition(&names, &build, &ctx_fit(MemoryModel::MODEL3), &maps, 1500);
    let tr = recognition(
        &names,
        &build,
        &transducer_fit(MemoryModel::MODEL3),
        &maps,
        1500,
    );
    eprintln!("thesis six: ctx {ctx:?}, transducer {tr:?}");
    // Measured on these 12 maps: ctx 0.90 (Crash 1.00, ZigZag 0.42; scored statically 0.875,
    // Crash about 0.75, ZigZag 0.50), transducer 0.78 (Crash 0.58, ZigZag 0.08). Crash is the
    // prequential scoring's case: a deterministic strategy meeting contexts its training never
    // showed.
    assert!(mean(&ctx) >= mean(&tr), "ctx {ctx:?} transducer {tr:?}");
    assert!(ctx[4] > tr[4], "zigzag: ctx {ctx:?} transducer {tr:?}");
    assert!(
        ctx.iter().enumerate().all(|(i, &c)| i == 4 || c >= 0.9),
        "{ctx:?}"
    );
}

#[test]
fn model_files_round_trip_byte_identically_and_bad_files_are_errors() {
    use crate::learn::{AnyModel, Encoding, LearnerKind, LearnerSettings, train};
    let zz = on_training_maps(&|s| StrategyKind::ZIGZAG.build(s), 600);
    let test = run(
        &random_maps(1, 3)[0],
        &mut *StrategyKind::ZIGZAG.build(9),
        400,
        9,
    );
    for memory in [
        MemoryModel::MODEL1,
        MemoryModel::MODEL3,
        MemoryModel::new(3, 2).unwrap(),
    ] {
        let s = LearnerSettings::default();
        let m = train(LearnerKind::Ctx, &s, memory, Encoding::OneHot, &zz, "zz").unwrap();
        let text = m.to_json().unwrap();
        let back = AnyModel::from_json(std::str::from_utf8(&text).unwrap(), "m.json").unwrap();
        assert_eq!(back.to_json().unwrap(), text);
        let (a, b) = (
            m.as_sequence_model().unwrap(),
            back.as_sequence_model().unwrap(),
        );
        assert_eq!(a.step_log_probs(&test), b.step_log_probs(&test));
        assert_eq!(a.structure(), b.structure());
        assert!(back.as_policy().is_none());
    }
    let m = train(
        LearnerKind::Ctx,
        &LearnerSettings::default(),
        MemoryModel::MODEL3,
        Encoding::OneHot,
        &zz,
        "zz",
    )
    .unwrap();
    let text = String::from_utf8(m.to_json().unwrap()).unwrap();
    assert!(text.contains("\"kind\": \"ctx\""), "{text:.400}");
    // `adaptive` is stored; a file written before it existed reads as the default, `true`.
    assert!(text.contains("\"adaptive\": true"), "{text:.400}");
    let as_of = |t: &str| match AnyModel::from_json(t, "m.json").unwrap() {
        AnyModel::Ctx(c) => c.params().adaptive,
        _ => panic!("not a ctx model"),
    };
    assert!(as_of(&text.replace("\"adaptive\": true,", "")));
    let fixed_text = text.replace("\"adaptive\": true", "\"adaptive\": false");
    assert!(!as_of(&fixed_text));
    let fixed = AnyModel::from_json(&fixed_text, "m.json").unwrap();
    assert_eq!(
        String::from_utf8(fixed.to_json().unwrap()).unwrap(),
        fixed_text
    );
    let AnyModel::Ctx(model) = &m else {
        panic!("not a ctx model")
    };
    // The back-off weights are stored; a file written before them reads as the mean.
    assert_ne!(*model.backoff(), Backoff::uniform(model.shape().len()));
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let params = doc
        .as_object_mut()
        .unwrap()
        .values_mut()
        .find_map(|v| v.as_object_mut().filter(|o| o.contains_key("heldout")))
        .expect("the parameters hold heldout");
    assert!(params.remove("backoff").is_some());
    let old = serde_json::to_string(&doc).unwrap();
    match AnyModel::from_json(&old, "old.json").unwrap() {
        AnyModel::Ctx(c) => assert_eq!(*c.backoff(), Backoff::uniform(c.shape().len())),
        _ => panic!("not a ctx model"),
    }
    let first = format!("\"{}\"", model.shape().last().unwrap());
    let shape_at = text.find("\"shape\": [").unwrap();
    let feature_at = shape_at + text[shape_at..].find(&first).unwrap();
    let with_feature = |name: &str| {
        format!(
            "{}\"{name}\"{}",
            &text[..feature_at],
            &text[feature_at + first.len()..]
        )
    };
    let row = text
        .lines()
        .find(|l| l.trim_start().starts_with("[["))
        .unwrap()
        .trim()
        .trim_end_matches(',')
        .to_owned();
    let rows_start = text.find(&row).unwrap();
    for (bad, want) in [
        (with_feature("q1"), "unknown history feature 'q1'"),
        (with_feature("y7"), "feature y7 is not in the candidates"),
        (text.replace("\"runs\": 3", "\"runs\": 99"), "runs must be"),
        (
            text.replace("\"heldout\": [", "\"heldout\": [0.5,"),
            "heldout",
        ),
        (
            format!(
                "{}{}",
                &text[..rows_start],
                &text[rows_start..].replacen(&row, "[[99],[1,0,0,0,0]]", 1)
            ),
            "values for a shape",
        ),
        (
            format!(
                "{}{},\n    {}",
                &text[..rows_start],
                row,
                &text[rows_start..]
            ),
            "ascending",
        ),
        (
            text.replace("\"backoff\": [", "\"backoff\": [0.5,"),
            "backoff",
        ),
        (
            text.replace(
                "\"shape\": [",
                &format!("\"shape\": [{}", "\"y1\", ".repeat(70)),
            ),
            "exceeds max_features",
        ),
        (text[..text.len() / 2].to_owned(), "truncated"),
    ] {
        let e = AnyModel::from_json(&bad, "bad.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.json") && e.contains(want), "{want}: {e}");
    }
}

/// One feature `f` in `{a, b, c}`, actions `p, q, r`.
fn abc() -> Arc<Schema> {
    Arc::new(
        Schema::new(
            "abc",
            vec![crate::world::Feature::new("f", &["a", "b", "c"])],
            vec!["p".into(), "q".into(), "r".into()],
        )
        .unwrap(),
    )
}

fn abc_trace(schema: &Arc<Schema>, steps: &[(u32, u8)]) -> Trace {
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
fn counts_and_witten_bell_by_hand_on_a_three_action_schema() {
    // (a, p), (a, p), (b, q), (a, q) with the shape `x0`: C(a) = (2, 1, 0), C(b) = (0, 1, 0).
    // Unigram (2, 2, 0), T = 2, over 1/3: P{} = ((2 + 2/3) / 6, .., (2/3) / 6) = (4/9, 4/9, 1/9).
    // P(. | a) = (C + 2 P{}) / 5 = (26, 17, 2) / 45; P(. | b) = (C + P{}) / 2 = (2/9, 13/18, 1/18).
    // `c` and the unknown perception were never seen: P{}.
    let schema = abc();
    let t = abc_trace(&schema, &[(0, 0), (0, 0), (1, 1), (0, 1)]);
    let sel = Selection {
        shape: vec![f("x0")],
        heldout: vec![],
    };
    let m = CtxParams {
        adaptive: false,
        ..CtxParams::new(MemoryModel::MODEL1)
    }
    .fit_selection(std::slice::from_ref(&t), "abc", sel, Backoff::uniform(1))
    .unwrap();
    assert_eq!(m.rows.len(), 2);
    assert_eq!(m.rows[0].0, [0]);
    assert_eq!(m.rows[0].1[..3], [2, 1, 0]);
    assert_eq!(m.rows[1].0, [1]);
    assert_eq!(m.rows[1].1[..3], [0, 1, 0]);
    let dist_at = |x: Perception| {
        let mut h = m.history();
        h.push_perception(x);
        m.distribution(&h)
    };
    let want = |d: ActionDist, w: [f64; 3]| {
        for y in 0..3 {
            close(d[y], w[y]);
        }
        assert!(d[3..].iter().all(|&p| p == 0.0), "{d:?}");
    };
    want(
        dist_at(Perception::new(0)),
        [26.0 / 45.0, 17.0 / 45.0, 2.0 / 45.0],
    );
    want(
        dist_at(Perception::new(1)),
        [2.0 / 9.0, 13.0 / 18.0, 1.0 / 18.0],
    );
    want(
        dist_at(Perception::new(2)),
        [4.0 / 9.0, 4.0 / 9.0, 1.0 / 9.0],
    );
    want(dist_at(schema.unknown()), [4.0 / 9.0, 4.0 / 9.0, 1.0 / 9.0]);
    let by_hand = [
        (26.0f64 / 45.0).ln(),
        (26.0f64 / 45.0).ln(),
        (13.0f64 / 18.0).ln(),
        (17.0f64 / 45.0).ln(),
    ];
    for (s, w) in m.step_log_probs(&t).iter().zip(by_hand) {
        close(*s, w);
    }
    close(m.score(&t).log_prob, by_hand.iter().sum());
    assert_eq!(*Behaviour::schema(&m), *schema);
    // No up/down/left/right among p, q, r: no `vert` or `horz`.
    let c = candidates(MemoryModel::MODEL3, 3, Space::of(&schema));
    assert!(!c.contains(&f("vert")) && !c.contains(&f("horz")), "{c:?}");
    // The file names the three counts per context and reads back to the same model.
    let text = crate::learn::AnyModel::from(m.clone()).to_json().unwrap();
    let json = String::from_utf8(text.clone()).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(
        v["counts"]["contexts"],
        serde_json::json!([[[0], [2, 1, 0]], [[1], [0, 1, 0]]]),
        "{json}"
    );
    let back = crate::learn::AnyModel::from_json(&json, "abc.json").unwrap();
    assert_eq!(back.to_json().unwrap(), text);
}

#[test]
fn a_wide_schema_keeps_the_shape_within_the_key() {
    use crate::learn::automata::iohmm::test_schemas::{schema, trace};
    // 6^12 perceptions: 32 bits per perception value, so at most one of x0, x1, xrun fits.
    let s = schema(&[6; 12], 3);
    let space = Space::of(&s);
    assert_eq!(f("x0").bits(space), 32);
    let traces: Vec<Trace> = (0..4).map(|i| trace(&s, 200, i, false)).collect();
    let m = CtxParams::new(MemoryModel::MODEL3)
        .fit(&traces, "wide")
        .unwrap();
    let bits: u32 = m.shape().iter().map(|x| x.bits(space)).sum();
    assert!(bits <= KEY_BITS, "{:?}", m.shape());
    let test = trace(&s, 100, 9, true);
    let steps = m.step_log_probs(&test);
    assert!(steps.iter().all(|l| l.is_finite() && *l < 0.0));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Any schema: training and scoring never panic, every distribution sums to one over the
    /// schema's actions and is zero past them, the score is the sum of the step
    /// log-probabilities, and the model file round-trips.
    #[test]
    fn any_schema_trains_scores_acts_and_round_trips(
        schema in crate::learn::automata::iohmm::test_schemas::arb_schema(),
        seed in 0u64..1_000,
        memory in prop::sample::select(vec![
            MemoryModel::MODEL1,
            MemoryModel::MODEL3,
            MemoryModel::new(1, 2).unwrap(),
        ]),
    ) {
        use crate::learn::automata::iohmm::test_schemas::trace;
        let traces: Vec<Trace> = (0..3).map(|i| trace(&schema, 50, seed + i, false)).collect();
        let m = CtxParams::new(memory).with_seed(seed).fit(&traces, "r").unwrap();
        let test = trace(&schema, 40, seed + 7, true);
        crate::learn::automata::iohmm::test_schemas::check_sequence_model(
            m.into(),
            &schema,
            &test,
            seed,
        )?;
    }
}

/// The shape [`shortest_code`] must find, by brute force: over every subset of the candidates
/// of at most `max_features` (by size, then in lexicographic order), whose contexts average at
/// least [`MIN_MEAN_COUNT`] observations and which read the perception's parts only if they make
/// the data deterministic, the first with the shortest code. Each context's code
/// is computed here as the Krichevsky-Trofimov estimator predicts its actions one by one
/// (`(c_y + 1/2) / (n + k/2)` over the `k` actions it uses), not by the gamma function.
fn shortest_by_brute_force(
    traces: &[Trace],
    features: &[Feature],
    memory: MemoryModel,
    max_features: usize,
) -> (Vec<Feature>, bool) {
    let n: usize = traces.iter().map(Trace::len).sum();
    let m = features.len();
    let mut subsets: Vec<Vec<usize>> = (0u32..1 << m)
        .map(|mask| (0..m).filter(|&c| mask >> c & 1 == 1).collect::<Vec<_>>())
        .filter(|s| s.len() <= max_features)
        .collect();
    subsets.sort_by(|a, b| a.len().cmp(&b.len()).then_with(|| a.cmp(b)));
    let ny = 5.0f64;
    let ln_choose = |k: usize| -> f64 {
        let lf = |k: usize| (1..=k).map(|i| (i as f64).ln()).sum::<f64>();
        lf(5) - lf(k) - lf(5 - k)
    };
    let mut best: Option<(f64, Vec<Feature>, bool)> = None;
    for subset in subsets {
        let shape: Vec<Feature> = subset.iter().map(|&c| features[c]).collect();
        let mut seen: std::collections::BTreeMap<Vec<u32>, Vec<usize>> = Default::default();
        for t in traces {
            let mut h = History::new(memory, bits4());
            for o in &t.observations {
                h.push_perception(o.perception);
                seen.entry(h.values(&shape, memory))
                    .or_default()
                    .push(o.action.index());
                h.push_action(o.action);
            }
        }
        let deterministic = seen.values().all(|ys| ys.iter().all(|&y| y == ys[0]));
        let reads_parts = shape
            .iter()
            .any(|f| matches!(f, Feature::PerceptionPart(_)));
        if seen.len() * MIN_MEAN_COUNT > n || (reads_parts && !deterministic) {
            continue;
        }
        let mut length = 0.0;
        for actions in seen.values() {
            let k = actions
                .iter()
                .collect::<std::collections::BTreeSet<_>>()
                .len();
            let mut counts = [0usize; 5];
            length += ny.ln() + ln_choose(k);
            for (i, &y) in actions.iter().enumerate() {
                length -= ((counts[y] as f64 + 0.5) / (i as f64 + k as f64 / 2.0)).ln();
                counts[y] += 1;
            }
        }
        if best
            .as_ref()
            .is_none_or(|(b, ..)| length < b - 1e-9 * b.abs().max(1.0))
        {
            best = Some((length, shape, deterministic));
        }
    }
    let (_, shape, deterministic) = best.expect("the empty shape always qualifies");
    (shape, deterministic)
}

#[test]
fn ln_gamma_and_context_codes_by_hand() {
    // Γ(1/2) = √π, Γ(5) = 24, Γ(10.5) = 1133278.3889487855.
    close(ln_gamma(0.5), std::f64::consts::PI.sqrt().ln());
    close(ln_gamma(5.0), 24f64.ln());
    close(ln_gamma(10.5), 1_133_278.388_948_785_5f64.ln());
    close(ln_gamma(1.0), 0.0);
    let code = ContextCode::new(5, 100);
    // A deterministic context: how many actions (1 of 5) and which (1 of 5), whatever its count.
    close(code.cost(&[0, 7, 0, 0, 0]), 25f64.ln());
    close(code.cost(&[0, 1, 0, 0, 0]), 25f64.ln());
    // Actions a, a, b: KT gives 1/2 * 3/4 * 1/6 = 1/16; 5 sizes and C(5, 2) = 10 pairs.
    close(code.cost(&[2, 1, 0, 0, 0]), (5.0f64 * 10.0 * 16.0).ln());
    // Actions a, b, c: KT over three actions gives (1/2)/(3/2) * (1/2)/(5/2) * (1/2)/(7/2) =
    // 1/105; C(5, 3) = 10 triples.
    close(code.cost(&[0, 0, 1, 1, 1]), (5.0f64 * 10.0 * 105.0).ln());
    // The tabled rising factorials are the gamma function's, within the table and past it.
    for (c, k) in [(0, 1), (1, 1), (7, 2), (100, 5), (101, 3), (5000, 4)] {
        let direct = ln_gamma(c as f64 + k as f64 / 2.0) - ln_gamma(k as f64 / 2.0);
        let tabled = code.ln_rising(c, k);
        assert!(
            (tabled - direct).abs() <= 1e-9 * direct.abs().max(1.0),
            "{c} {k}"
        );
    }
    let big = ContextCode::new(3, 1 << 20);
    let direct = ln_gamma(60_001.5) - ln_gamma(1.5);
    assert!((big.ln_rising(60_000, 3) - direct).abs() <= 1e-9 * direct);
}

/// The least code a refinement can give a context, by hand. With five actions a part using one
/// action costs at least ln 25 (ln 5 for how many, ln 5 for which), two ln 400 (ln 5, ln C(5, 2) =
/// ln 10, and KT's 1/8 for a then b), three ln 5250 (KT's 1/105), four ln 48000 (ln 5, ln 5, KT's
/// 1/1920): a split into two parts or more costs at least the cheapest parts covering its actions.
#[test]
fn the_least_refined_code_by_hand() {
    let code = ContextCode::new(5, 100);
    let ln = f64::ln;
    let splits = [
        (1, 25.0 * 25.0),
        (2, 25.0 * 25.0),
        (3, 400.0 * 25.0),
        (4, 5250.0 * 25.0),
        (5, 48000.0 * 25.0),
    ];
    for (k, split) in splits {
        close(code.split[k], ln(split));
    }
    // A deterministic context: its own code, split or not.
    let one = code.cost(&[0, 7, 0, 0, 0]);
    close(code.least_refined(1, one), ln(25.0));
    // a, a, b costs ln 800 whole (see above); split, at least ln 625.
    close(
        code.least_refined(2, code.cost(&[2, 1, 0, 0, 0])),
        ln(625.0),
    );
    // A context with many steps of three actions: split, at least ln 10000.
    close(
        code.least_refined(3, code.cost(&[40, 30, 20, 0, 0])),
        ln(10000.0),
    );
    // A small mixed context can cost less whole than any split: then its own code. Over three
    // actions, a then b: ln 3 for the size, ln 3 for the pair, KT 1/2 * 1/4 = 1/8 (ln 72); split,
    // two parts of one action each, ln 81.
    let three = ContextCode::new(3, 100);
    close(three.cost(&[1, 1, 0]), ln(72.0));
    close(three.split[2], ln(81.0));
    close(three.least_refined(2, three.cost(&[1, 1, 0])), ln(72.0));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// No split of a context's steps into parts codes them in less than the bound the evidence
    /// search prunes with.
    #[test]
    fn no_refinement_codes_below_the_least_refined_code(
        ny in 2usize..6,
        steps in prop::collection::vec((0usize..6, 0usize..4), 1..60),
        grouping in 0u8..3,
    ) {
        let code = ContextCode::new(ny, 100);
        // Step (y, part): its action and the part of the refinement it falls in, drawn at random,
        // or (the cheap splits) the action's own part, each part deterministic, or a part per
        // two actions.
        let mut whole = vec![0u32; ny];
        let mut parts = vec![vec![0u32; ny]; 6];
        for &(y, p) in &steps {
            let y = y % ny;
            whole[y] += 1;
            parts[[p, y, y / 2][usize::from(grouping)]][y] += 1;
        }
        let k = whole.iter().filter(|&&c| c > 0).count();
        let bound = code.least_refined(k, code.cost(&whole));
        let split: f64 = parts.iter().filter(|p| p.iter().any(|&c| c > 0)).map(|p| code.cost(p)).sum();
        prop_assert!(split >= bound - 1e-9, "{split} < {bound}");
        prop_assert!(code.cost(&whole) >= bound - 1e-9);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The evidence search agrees with the brute force: on traces whose actions are a fixed
    /// function of some features (a random table, so several shapes may explain them), that
    /// function with a coin at some contexts, or random, it keeps the shape of the shortest code,
    /// and the given one (in its order) when that is it, or when the shortest leaves a context
    /// mixed and predicts the held-out folds worse.
    #[test]
    fn the_shortest_code_is_the_brute_forces(
        table in prop::collection::vec(0u8..5, 64),
        xs in prop::collection::vec(prop::collection::vec(0u8..4, 20..300), 2..4),
        mode in 0u8..3,
        noise in prop::collection::vec(0u8..5, 600),
    ) {
        let memory = MemoryModel::MODEL1;
        // The action reads the perception and the previous action (`d1`), as Crash does.
        let traces: Vec<Trace> = xs.iter().map(|xs| {
            let mut prev = 0usize;
            let obs: Vec<(u8, Action)> = xs.iter().enumerate().map(|(t, &x)| {
                let cell = usize::from(x) * 5 + prev;
                let a = match mode {
                    0 => noise[t % noise.len()],
                    1 => table[cell] % 5,
                    // A coin where the table says 0.
                    _ if table[cell] == 0 => noise[t % noise.len()] % 2,
                    _ => table[cell] % 5,
                };
                prev = usize::from(a);
                (x, Action::from_code(a).unwrap())
            }).collect();
            trace(&obs)
        }).collect();
        let features = candidates(memory, 2, bits4());
        let cols = Columns::new(&traces, &features, memory, bits4(), 6, 0);
        // Any shape may come in (here `x0` alone, or the greedy one): the outcome is the same.
        let x0 = Selection { shape: vec![features[0]], heldout: heldout_chain(&cols, &[0], &features, bits4()) };
        let greedy = select(&cols, &features, bits4(), 3, 0.0);
        let (expected, deterministic) = shortest_by_brute_force(&traces, &features, memory, 3);
        let at: Vec<usize> = expected.iter().map(|e| features.iter().position(|c| c == e).unwrap()).collect();
        let predicts = heldout_chain(&cols, &at, &features, bits4());
        for given in [x0, greedy] {
            let kept = shortest_code(&cols, &features, bits4(), 3, given.clone());
            let same = expected.iter().collect::<std::collections::BTreeSet<_>>() == given.shape.iter().collect();
            if same || (!deterministic && predicts.last() < given.heldout.last()) {
                prop_assert_eq!(kept, given);
            } else {
                prop_assert_eq!(&kept.shape, &expected);
                prop_assert_eq!(kept.heldout.len(), expected.len() + 1);
                prop_assert!(kept.heldout.iter().all(|&l| l.is_finite() && l <= 0.0));
            }
        }
    }
}

/// The hidden state of a sweep is found: ZigZag's `side` and `sweep` are the last horizontal and
/// vertical moves and the parity of the sideways steps since the last vertical one, and the tests'
/// own lawn mower, the same sweep turned a quarter, needs the other parity. Their random twins,
/// the same but for a coin at corners, get the same state (the greedy search alone gives them
/// an aliased one).
#[test]
fn the_evidence_finds_the_sweeps_state_with_or_without_a_coin() {
    for (name, state) in [
        ("zigzag", ["x0", "vert", "horz", "hpar"]),
        ("rnd_zigzag", ["x0", "vert", "horz", "hpar"]),
        ("mower", ["x0", "vert", "horz", "vpar"]),
        ("rnd_mower", ["x0", "vert", "horz", "vpar"]),
    ] {
        let build = |s| match name {
            "zigzag" => StrategyKind::ZIGZAG.build(s),
            "rnd_zigzag" => StrategyKind::RND_ZIGZAG.build(s),
            _ => own_strategy(name, s),
        };
        let traces = on_training_maps(&build, 1500);
        let memory = MemoryModel::MODEL1;
        let features = candidates(memory, 3, bits4());
        let cols = Columns::new(&traces, &features, memory, bits4(), 6, 0);
        let greedy = select(&cols, &features, bits4(), 6, 0.0);
        assert_ne!(
            greedy.shape,
            state.map(f),
            "{name}: the greedy search alone finds it"
        );
        let model = CtxParams::new(memory).fit(&traces, name).unwrap();
        assert_eq!(chosen(&model), state.map(f), "{name}");
        // And reads `x0` by its four parts.
        assert_eq!(model.shape().len(), 7, "{name}: {}", model.shape_text());
        assert_eq!(
            model.is_deterministic(),
            !name.starts_with("rnd_"),
            "{name}"
        );
    }
}

/// The unseen contexts a model remembers are what it would compute: on new maps, scoring (static
/// and prequential) and acting with a model that met the maps' unseen contexts before give, to
/// the bit, what a fresh copy of the model (an empty memory) gives.
#[test]
fn remembered_unseen_contexts_change_no_number() {
    // A shape of several features learned from little data, and another behaviour's traces: many
    // of the contexts met are unseen.
    let train = on_training_maps(&|s| StrategyKind::ZIGZAG.build(s), 300);
    let warm = CtxParams::new(MemoryModel::MODEL3)
        .fit(&train, "zigzag")
        .unwrap();
    let tests: Vec<Trace> = random_maps(3, 5)
        .iter()
        .enumerate()
        .map(|(i, m)| {
            run(
                m,
                &mut *StrategyKind::RND_WALK.build(i as u64),
                300,
                i as u64,
            )
        })
        .collect();
    let statically = CtxModel {
        params: CtxParams {
            adaptive: false,
            ..warm.params
        },
        ..warm.clone()
    };
    let numbers = |m: &CtxModel| -> Vec<u64> {
        let mut v = Vec::new();
        for t in &tests {
            v.extend(m.step_log_probs(t).iter().map(|x| x.to_bits()));
            let mut agent = m.agent(3);
            for o in &t.observations {
                v.extend(agent.action_probs(o.perception).iter().map(|x| x.to_bits()));
                agent.observe(o.perception, o.action);
            }
        }
        v
    };
    for m in [&warm, &statically] {
        let first = numbers(m);
        assert!(m.unseen.len() > 0, "the test maps hold unseen contexts");
        assert_eq!(numbers(m), first);
        assert_eq!(numbers(&m.clone()), first);
        // Every remembered back-off is its context's own walk.
        let full = m.masks.len() - 1;
        let mut memo = m.memo();
        for t in &tests {
            let mut h = m.history();
            for o in &t.observations {
                h.push_perception(o.perception);
                let key = m.key(&h);
                if !m.index.contains_key(&lattice_key(&m.masks, full, key)) {
                    let walked = m.walk(key, &mut memo).map(f64::to_bits);
                    assert_eq!(m.lookup(key, &mut memo).0.map(f64::to_bits), walked);
                }
                h.push_action(o.action);
            }
        }
    }
}

/// Read by its parts, the current perception has the same contexts and the same counts, and a
/// perception never seen backs off to those that share its parts: here the action is `U` when
/// one bit of the perception is clear and `R` when it is set, and perception 2 (that bit clear)
/// is new.
#[test]
fn a_new_perception_backs_off_part_by_part() {
    let seen: [(u8, Action); 5] = [(0, U), (3, R), (5, R), (6, U), (9, R)];
    let steps: Vec<(u8, Action)> = (0..40).map(|i| seen[i % seen.len()]).collect();
    let traces = vec![trace(&steps)];
    let fit = |shape: &[&str]| {
        let selection = Selection {
            shape: shape.iter().map(|s| f(s)).collect(),
            heldout: Vec::new(),
        };
        CtxParams::new(MemoryModel::MODEL1)
            .fit_selection(&traces, "bit", selection, Backoff::uniform(shape.len()))
            .unwrap()
    };
    let whole = fit(&["x0"]);
    let parts = fit(&["p0", "p1", "p2", "p3"]);
    // The same five contexts with the same counts (in the order of their values, which differ).
    let counts = |m: &CtxModel| {
        let mut c: Vec<Vec<u64>> = m.parts().1.contexts.into_iter().map(|(_, c)| c).collect();
        c.sort();
        c
    };
    assert_eq!(counts(&whole).len(), 5);
    assert_eq!(counts(&parts), counts(&whole));
    assert_eq!(chosen(&parts), vec![f("x0")]);
    let p_up = |m: &CtxModel, code: u8| {
        let mut h = m.history();
        h.push_perception(Perception::from_code(code).unwrap());
        m.distribution(&h)[U.index()]
    };
    for (code, y) in seen {
        // Seen: each model is sure, about equally.
        let want = if y == U { 1.0 } else { 0.0 };
        assert!((p_up(&whole, code) - want).abs() < 0.3, "{code}");
        assert!((p_up(&parts, code) - want).abs() < 0.3, "{code}");
    }
    // New: the whole perception backs off to the unigram (2 U of 5), its parts to the contexts
    // that agree with it on all parts but one, which mostly say `U`.
    let (w, p) = (p_up(&whole, 2), p_up(&parts, 2));
    assert!((w - 0.4).abs() < 0.1, "{w}");
    assert!(p > 0.6, "{p} against {w}");
}

#[test]
fn the_tabulated_parts_key_is_the_key_feature_by_feature() {
    // A by-parts shape among other features, on every perception code and the padding.
    let steps: Vec<(u8, Action)> = (0..120u32)
        .map(|i| ((i * 7 % 16) as u8, if i % 3 == 0 { U } else { R }))
        .collect();
    let selection = Selection {
        shape: ["y1", "p0", "p1", "p2", "p3", "x1"].map(f).to_vec(),
        heldout: Vec::new(),
    };
    let model = CtxParams::new(MemoryModel::MODEL3)
        .fit_selection(&[trace(&steps)], "parts", selection, Backoff::uniform(6))
        .unwrap();
    assert_eq!(model.parts_key.len(), model.space.perceptions as usize + 2);
    let by_feature = |h: &History| h.key(&model.selection.shape, &model.shifts, model.memory);
    let mut h = model.history();
    assert_eq!(model.key(&h), by_feature(&h));
    for (i, &(code, y)) in steps.iter().chain(&[(15, U), (0, R)]).enumerate() {
        h.push_perception(Perception::from_code(code).unwrap());
        assert_eq!(model.key(&h), by_feature(&h), "step {i}");
        h.push_action(y);
    }
}

#[test]
fn the_lattice_weights_are_the_same_with_no_contexts_kept() {
    // A shape of four features on a random walk's steps: with no room to keep a sub-shape's
    // contexts, each is refined again from the empty shape's, and numbered the same.
    let memory = MemoryModel::MODEL3;
    let space = bits4();
    let features = candidates(memory, 3, space);
    let subset: Vec<usize> = ["y1", "x0", "x1", "d2"]
        .iter()
        .map(|name| features.iter().position(|c| *c == f(name)).unwrap())
        .collect();
    let traces = on_training_maps(&|s| StrategyKind::RND_WALK.build(s), 400);
    let cols = Columns::new(&traces, &features, memory, space, 3, 0);
    let kept = backoff::learn(&cols, &subset, &features, space);
    assert_ne!(kept, Backoff::uniform(4), "the weights were fitted");
    assert_eq!(
        backoff::learn_keeping(&cols, &subset, &features, space, 0),
        kept
    );
    assert_eq!(
        backoff::learn_keeping(&cols, &subset, &features, space, 3 * cols.n),
        kept
    );
}

#[test]
fn refined_contexts_are_numbered_by_first_appearance() {
    let parent = Contexts {
        ids: vec![0, 0, 1, 1, 0, 1],
        count: 2,
    };
    let column = [3, 1, 3, 3, 3, 0];
    let mut table = Vec::new();
    // Pairs (0, 3), (0, 1), (1, 3), (1, 3), (0, 3), (1, 0).
    let dense = parent.refine(&column, 4, &mut table);
    assert_eq!(
        (dense.ids.as_slice(), dense.count),
        (&[0, 1, 2, 2, 0, 3][..], 4)
    );
    assert!(
        table.iter().all(|&slot| slot == NO_ID),
        "the table is left empty"
    );
    // Past the dense table's size the same numbers by a hash map.
    let sparse = parent.refine(&column, DENSE_CONTEXTS, &mut table);
    assert_eq!((sparse.ids, sparse.count), (dense.ids, 4));
    assert!(table.len() <= 8);
}
