use super::*;
use crate::learn::AnyModel;
use crate::trace::Observation;
use proptest::prelude::*;
use rand::RngExt;

fn x(code: u8) -> Perception {
    Perception::from_code(code).unwrap()
}

fn trace(obs: &[(u8, Action)]) -> Trace {
    Trace {
        observations: obs
            .iter()
            .map(|&(p, y)| Observation::new(x(p), y))
            .collect(),
        ..Trace::default()
    }
}

fn fit(traces: &[Trace], label: &str) -> Smm {
    SmmParams::new(MemoryModel::MODEL3).fit(traces, label).unwrap()
}

/// A machine a fixed window cannot read: frequent inputs 0 and 1 get `up` and `down` in either
/// mode; the rare input 2 gets `left` in mode A and `right` in mode B (the twin: either, at
/// random); the rare input 3 gets `stand` and flips the mode. A rare input never comes within two
/// steps of another, so no window of two steps holds two of them: the mode shows only at input 2,
/// twenty steps apart on average.
fn hidden_mode_trace(random: bool, steps: usize, seed: u64) -> Trace {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut mode_a = rng.random::<bool>();
    let mut obs = Vec::with_capacity(steps);
    let mut since_rare = 2;
    for _ in 0..steps {
        let u = if since_rare < 2 { 0.5 * rng.random::<f64>() / 0.5 * 0.9 } else { rng.random::<f64>() };
        let p = if u < 0.45 {
            0
        } else if u < 0.9 {
            1
        } else if u < 0.95 {
            2
        } else {
            3
        };
        since_rare = if p >= 2 { 0 } else { since_rare + 1 };
        let y = match p {
            0 => Action::Up,
            1 => Action::Down,
            2 if random => {
                if rng.random::<bool>() {
                    Action::Left
                } else {
                    Action::Right
                }
            }
            2 if mode_a => Action::Left,
            2 => Action::Right,
            _ => {
                mode_a = !mode_a;
                Action::Stand
            }
        };
        obs.push((p, y));
    }
    trace(&obs)
}

fn training(random: bool, seed: u64) -> Vec<Trace> {
    (0..6)
        .map(|i| hidden_mode_trace(random, 1500, seed * 100 + i))
        .collect()
}

/// The fraction of test traces whose own model scores them higher than the other model does
/// (ties count half).
fn separation(a: &dyn SequenceModel, b: &dyn SequenceModel, ta: &[Trace], tb: &[Trace]) -> f64 {
    let mut right = 0.0;
    for (t, mine_is_a) in ta.iter().map(|t| (t, true)).chain(tb.iter().map(|t| (t, false))) {
        let (la, lb) = (a.score(t).log_prob, b.score(t).log_prob);
        let d = if mine_is_a { la - lb } else { lb - la };
        right += if d > 0.0 {
            1.0
        } else if d == 0.0 {
            0.5
        } else {
            0.0
        };
    }
    right / (ta.len() + tb.len()) as f64
}

#[test]
fn a_hidden_mode_is_learned_and_told_from_its_random_twin() {
    let (moded, twin) = (fit(&training(false, 1), "mode"), fit(&training(true, 2), "twin"));
    let tests_a: Vec<Trace> = (0..20).map(|i| hidden_mode_trace(false, 1500, 900 + i)).collect();
    let tests_b: Vec<Trace> = (0..20).map(|i| hidden_mode_trace(true, 1500, 950 + i)).collect();
    let smm = separation(&moded, &twin, &tests_a, &tests_b);
    let ctx = |random, seed| {
        TransducerParams::new(MemoryModel::MODEL3)
            .fit(&training(random, seed), "t")
            .unwrap()
    };
    let (ca, cb) = (ctx(false, 1), ctx(true, 2));
    let window = separation(&ca, &cb, &tests_a, &tests_b);
    eprintln!("hidden mode separation: smm {smm}, transducer {window}");
    assert!(smm >= 0.95, "smm separation {smm}");
    assert!(smm > window + 0.2, "smm {smm} vs the Model 3 transducer {window}");
    // The mode's machine knows the mode after an input 2: it predicts the next one.
    let mut agent = SmmAgent::new(&moded, 0);
    for (p, y) in [(0, Action::Up), (2, Action::Left), (1, Action::Down), (0, Action::Up)] {
        agent.observe(x(p), y);
    }
    let d = agent.action_probs(x(2));
    assert!(d[Action::Left.code() as usize] > 0.9, "{d:?}, {}", moded.to_dot());
    let mut agent = SmmAgent::new(&moded, 0);
    for (p, y) in [(2, Action::Left), (1, Action::Down), (3, Action::Stand), (0, Action::Up)] {
        agent.observe(x(p), y);
    }
    let d = agent.action_probs(x(2));
    assert!(d[Action::Right.code() as usize] > 0.9, "after a flip: {d:?} {}", moded.to_dot());

}

#[test]
fn states_with_different_action_distributions_are_not_merged() {
    // Inputs alternate 1, 0; at 1 the action is up or down at random; at 0 it repeats the
    // previous action with probability 0.8. The states after (1, up) and after (1, down) have the
    // same input and different action distributions: they must stay apart.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut obs = Vec::new();
    let mut prev = Action::Up;
    for t in 0..3000 {
        if t % 2 == 0 {
            prev = if rng.random::<bool>() { Action::Up } else { Action::Down };
            obs.push((1, prev));
        } else {
            let same = rng.random::<f64>() < 0.8;
            let y = match (same, prev) {
                (true, a) => a,
                (false, Action::Up) => Action::Down,
                (false, _) => Action::Up,
            };
            obs.push((0, y));
        }
    }
    let m = fit(&[trace(&obs)], "m");
    let after_up = m.next[0][pair(x(1), Action::Up)];
    let after_down = m.next[0][pair(x(1), Action::Down)];
    assert_ne!(after_up, NONE);
    assert_ne!(after_up, after_down, "{}", m.to_dot());
    let up = |s: u32| {
        let ctx = [0.2; 5];
        m.row(s, x(0), &ctx)[Action::Up.code() as usize]
    };
    assert!((up(after_up) - 0.8).abs() < 0.05, "{}", up(after_up));
    assert!((up(after_down) - 0.2).abs() < 0.05, "{}", up(after_down));
}

#[test]
fn smoothing_and_resynchronising_by_hand() {
    // depth 1: the tree is the root only, so the machine is one state and every transition
    // re-synchronises at the start: the counts are the unigram of (x, y).
    let params = SmmParams {
        depth: 1,
        ..SmmParams::new(MemoryModel::MODEL1)
    };
    let tr = trace(&[(1, Action::Up), (1, Action::Up), (1, Action::Down), (2, Action::Left)]);
    let m = params.fit(std::slice::from_ref(&tr), "t").unwrap();
    assert_eq!(m.states(), 1);
    let ctx = TransducerParams::new(MemoryModel::MODEL1)
        .fit(std::slice::from_ref(&tr), "t")
        .unwrap();
    // Row (s0, 1): up 2, down 1: T = 2, N = 3: P(up) = (2 + 2 P_ctx(up | 1)) / 5.
    let mut w = ContextWindow::new();
    w.push_perception(x(1));
    let pc = ctx.distribution(MemoryModel::MODEL1.context(&w));
    let s = m.score(&trace(&[(1, Action::Up), (3, Action::Right)]));
    let mut w3 = ContextWindow::new();
    w3.push_perception(x(3));
    let pc3 = ctx.distribution(MemoryModel::MODEL1.context(&w3));
    // (s0, 3) never seen: the context model's own probability.
    let expected = ((2.0 + 2.0 * pc[0]) / 5.0f64).ln() + pc3[3].ln();
    assert!((s.log_prob - expected).abs() < 1e-12, "{} {expected}", s.log_prob);
}

#[test]
fn score_follows_the_agent_and_the_steps() {
    let m = fit(&training(false, 3), "mode");
    let t = hidden_mode_trace(false, 400, 77);
    let steps = m.step_log_probs(&t);
    let total: f64 = steps.iter().sum();
    assert!((total - m.score(&t).log_prob).abs() < 1e-9);
    let mut agent = SmmAgent::new(&m, 0);
    for (o, &lp) in t.observations.iter().zip(&steps) {
        let p = agent.action_probs(o.perception)[usize::from(o.action.code())];
        assert!((p.ln() - lp).abs() < 1e-12);
        agent.observe(o.perception, o.action);
    }
}

fn round_trip(m: &Smm) -> (Vec<u8>, Vec<u8>) {
    let any = AnyModel::from(m.clone());
    let bytes = any.to_json().unwrap();
    let back = AnyModel::from_json(std::str::from_utf8(&bytes).unwrap(), "m.json").unwrap();
    (bytes, back.to_json().unwrap())
}

#[test]
fn model_file_round_trip_is_byte_identical_and_scores_the_same() {
    let m = fit(&training(false, 4), "mode");
    let (a, b) = round_trip(&m);
    assert_eq!(a, b);
    let back = AnyModel::from_json(std::str::from_utf8(&a).unwrap(), "m.json").unwrap();
    let t = hidden_mode_trace(false, 300, 8);
    let seq = back.as_sequence_model().unwrap();
    assert_eq!(seq.score(&t).log_prob, m.score(&t).log_prob);
}

#[test]
fn corrupt_model_files_are_clear_errors() {
    let m = fit(&training(false, 4), "mode");
    let text = String::from_utf8(AnyModel::from(m).to_json().unwrap()).unwrap();
    let bad = |t: &str| {
        AnyModel::from_json(t, "bad.json")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        f(&mut v);
        bad(&v.to_string())
    };
    let e = edit(&|v| v["counts"]["states"] = 0.into());
    assert!(e.contains("bad.json") && e.contains("at least 1"), "{e}");
    let e = edit(&|v| v["counts"]["rows"][0][3][0] = 99999.into());
    assert!(e.contains("bad.json") && e.contains("transition to state 99999"), "{e}");
    let e = edit(&|v| v["counts"]["rows"][0][1] = 16.into());
    assert!(e.contains("perception 16"), "{e}");
    let e = edit(&|v| {
        let rows = v["counts"]["rows"].as_array_mut().unwrap();
        rows.swap(0, 1);
    });
    assert!(e.contains("ascending"), "{e}");
    let trunc = &text[..text.len() / 2];
    assert!(bad(trunc).contains("bad.json"));
    let e = edit(&|v| v["params"]["alpha"] = 2.0.into());
    assert!(e.contains("alpha"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn every_row_is_a_distribution(
        obs in proptest::collection::vec((0u8..16, 0u8..5), 1..300),
        follow in proptest::collection::vec((0u8..16, 0u8..5), 0..60),
        depth in 1usize..8,
        min_count in 1u32..4,
    ) {
        let tr = trace(&obs.iter().map(|&(p, y)| (p, Action::ALL[usize::from(y)])).collect::<Vec<_>>());
        let params = SmmParams { depth, min_count, ..SmmParams::new(MemoryModel::MODEL3) };
        let m = params.fit(std::slice::from_ref(&tr), "p").unwrap();
        let mut agent = SmmAgent::new(&m, 1);
        for &(p, y) in &follow {
            for q in 0..16 {
                let d = agent.action_probs(x(q));
                prop_assert!((d.iter().sum::<f64>() - 1.0).abs() < 1e-9);
                prop_assert!(d.iter().all(|&v| v > 0.0 && v <= 1.0));
            }
            agent.observe(x(p), Action::ALL[usize::from(y)]);
            prop_assert!((agent.state() as usize) < m.states());
        }
        let (a, b) = round_trip(&m);
        prop_assert_eq!(a, b);
    }
}
