use super::*;
use crate::learn::AnyModel;
use crate::trace::Observation;
use proptest::prelude::{ProptestConfig, prop_assert, prop_assert_eq, proptest};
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

/// `delta(s, x, y)`: `NONE` when undefined, or when `(x, y)` has no column.
fn delta(m: &Smm, s: u32, x: Perception, y: Action) -> u32 {
    match m.pairs.pair(x, y) {
        NO_PAIR => NONE,
        p => m.next[s as usize * m.pairs.len() + p as usize],
    }
}

fn fit(traces: &[Trace], label: &str) -> Smm {
    SmmParams::new(MemoryModel::MODEL3)
        .fit(traces, label)
        .unwrap()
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
        let u = if since_rare < 2 {
            0.9 * rng.random::<f64>()
        } else {
            rng.random::<f64>()
        };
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
            0 => Action::UP,
            1 => Action::DOWN,
            2 if random => {
                if rng.random::<bool>() {
                    Action::LEFT
                } else {
                    Action::RIGHT
                }
            }
            2 if mode_a => Action::LEFT,
            2 => Action::RIGHT,
            _ => {
                mode_a = !mode_a;
                Action::STAND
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
    for (t, mine_is_a) in ta
        .iter()
        .map(|t| (t, true))
        .chain(tb.iter().map(|t| (t, false)))
    {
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
    let (moded, twin) = (
        fit(&training(false, 1), "mode"),
        fit(&training(true, 2), "twin"),
    );
    let tests_a: Vec<Trace> = (0..20)
        .map(|i| hidden_mode_trace(false, 1500, 900 + i))
        .collect();
    let tests_b: Vec<Trace> = (0..20)
        .map(|i| hidden_mode_trace(true, 1500, 950 + i))
        .collect();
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
    assert!(
        smm > window + 0.2,
        "smm {smm} vs the Model 3 transducer {window}"
    );
    // The mode's machine knows the mode after an input 2: it predicts the next one.
    let mut agent = SmmAgent::new(&moded, 0);
    for (p, y) in [
        (0, Action::UP),
        (2, Action::LEFT),
        (1, Action::DOWN),
        (0, Action::UP),
    ] {
        agent.observe(x(p), y);
    }
    let d = agent.action_probs(x(2));
    assert!(
        d[Action::LEFT.code() as usize] > 0.6,
        "{d:?}, {}",
        moded.to_dot()
    );
}

#[test]
fn states_with_different_action_distributions_are_not_merged() {
    // Inputs alternate 1, 0; at 1 the action is up or down at random; at 0 it repeats the
    // previous action with probability 0.8. The states after (1, up) and after (1, down) have the
    // same input and different action distributions: they must stay apart.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut obs = Vec::new();
    let mut prev = Action::UP;
    for t in 0..3000 {
        if t % 2 == 0 {
            prev = if rng.random::<bool>() {
                Action::UP
            } else {
                Action::DOWN
            };
            obs.push((1, prev));
        } else {
            let same = rng.random::<f64>() < 0.8;
            let y = match (same, prev) {
                (true, a) => a,
                (false, Action::UP) => Action::DOWN,
                (false, _) => Action::UP,
            };
            obs.push((0, y));
        }
    }
    let m = fit(&[trace(&obs[..2000])], "m");
    let after_up = delta(&m, 0, x(1), Action::UP);
    let after_down = delta(&m, 0, x(1), Action::DOWN);
    assert_ne!(after_up, NONE);
    assert_ne!(after_up, after_down, "{}", m.to_dot());
    // The report shows the machine through `SequenceModel::diagram`: the same graph, a state each.
    let dot = SequenceModel::diagram(&m).expect("an smm draws itself");
    assert_eq!(dot, m.to_dot());
    assert!(dot.starts_with("digraph smm {"), "{dot}");
    assert!(dot.contains(&format!("s{after_up} ")) && dot.contains(&format!("s{after_down} ")));
    // Following the rest, the machine's P(up | x = 0) after each kind of step.
    let mut agent = SmmAgent::new(&m, 0);
    let (mut sums, mut n) = ([0.0; 2], [0.0; 2]);
    for w in obs[2000..].windows(2) {
        agent.observe(x(w[0].0), w[0].1);
        if w[1].0 == 0 {
            let i = usize::from(w[0].1 == Action::DOWN);
            sums[i] += agent.action_probs(x(0))[Action::UP.code() as usize];
            n[i] += 1.0;
        }
    }
    let (up, down) = (sums[0] / n[0], sums[1] / n[1]);
    assert!(
        (up - 0.8).abs() < 0.05 && (down - 0.2).abs() < 0.05,
        "{up} {down}"
    );
}

#[test]
fn smoothing_and_resynchronising_by_hand() {
    // depth 1: the tree is the root only, so the machine is one state and every transition
    // re-synchronises at the start: the counts are the unigram of (x, y).
    let params = SmmParams {
        depth: 1,
        ..SmmParams::new(MemoryModel::MODEL1)
    };
    let tr = trace(&[
        (1, Action::UP),
        (1, Action::UP),
        (1, Action::DOWN),
        (2, Action::LEFT),
    ]);
    let m = params.fit(std::slice::from_ref(&tr), "t").unwrap();
    assert_eq!(m.states(), 1);
    let ctx = TransducerParams::new(MemoryModel::MODEL1)
        .fit(std::slice::from_ref(&tr), "t")
        .unwrap();
    // Row (s0, 1): up 2, down 1: T = 2, N = 3: P(up) = (2 + 2 P_ctx(up | 1)) / 5.
    let mut w = ContextWindow::new();
    w.push_perception(x(1));
    let pc = ctx.distribution(MemoryModel::MODEL1.context(&w));
    let s = m.score(&trace(&[(1, Action::UP), (3, Action::RIGHT)]));
    let mut w3 = ContextWindow::new();
    w3.push_perception(x(3));
    let pc3 = ctx.distribution(MemoryModel::MODEL1.context(&w3));
    // (s0, 3) never seen: the context model's own probability.
    let expected = ((2.0 + 2.0 * pc[0]) / 5.0f64).ln() + pc3[3].ln();
    assert!(
        (s.log_prob - expected).abs() < 1e-12,
        "{} {expected}",
        s.log_prob
    );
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
        let p = agent.action_probs(o.perception)[o.action.index()];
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
    assert!(
        e.contains("bad.json") && e.contains("transition to state 99999"),
        "{e}"
    );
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
        let tr = trace(&obs.iter().map(|&(p, y)| (p, Action::GRID[usize::from(y)])).collect::<Vec<_>>());
        let params = SmmParams { depth, min_count, ..SmmParams::new(MemoryModel::MODEL3) };
        let m = params.fit(std::slice::from_ref(&tr), "p").unwrap();
        let mut agent = SmmAgent::new(&m, 1);
        for &(p, y) in &follow {
            for q in 0..16 {
                let d = agent.action_probs(x(q));
                prop_assert!((d.iter().sum::<f64>() - 1.0).abs() < 1e-9);
                prop_assert!(d[..5].iter().all(|&v| v > 0.0 && v <= 1.0));
            }
            agent.observe(x(p), Action::GRID[usize::from(y)]);
            prop_assert!((agent.state() as usize) < m.states());
        }
        let (a, b) = round_trip(&m);
        prop_assert_eq!(a, b);
    }

    #[test]
    fn the_scored_probability_is_the_row_entry(
        obs in proptest::collection::vec((0u8..16, 0u8..5), 1..300),
        ctx in proptest::collection::vec(0.01f64..1.0, 5),
    ) {
        let tr = trace(&obs.iter().map(|&(p, y)| (p, Action::GRID[usize::from(y)])).collect::<Vec<_>>());
        let m = fit(std::slice::from_ref(&tr), "p");
        let mut dist = [0.0; MAX_ACTIONS];
        dist[..5].copy_from_slice(&ctx);
        for s in 0..m.states() as u32 {
            for q in 0..16 {
                let i = m.pairs.input_of(x(q));
                let row = m.row(s, i, &dist);
                for y in Action::GRID {
                    prop_assert_eq!(
                        m.prob(s, i, dist[y.index()], m.pairs.pair_at(i, y)),
                        row[y.index()]
                    );
                }
            }
        }
    }
}

// ---- Learned from strategies on maps ----

use crate::agents::{ActionSet, Rule, StrategyInfo, StrategyKind};
use crate::trace::{record, training_traces};
use crate::world::{Map, RandomMapParams, training_maps};

/// A lawn mower of our own (not one of the thesis's six): horizontal sweeps that advance up or
/// down, the hidden `side` flipping at a corner; its twin picks at random at a corner between
/// flipping and turning back along the row.
#[derive(Debug, Clone, Copy)]
struct LawnMower {
    random: bool,
    side: Action,
    sweep: Action,
}

impl LawnMower {
    fn new(random: bool) -> Self {
        LawnMower {
            random,
            side: Action::DOWN,
            sweep: Action::RIGHT,
        }
    }
}

impl Rule for LawnMower {
    fn options(&self, x: Perception) -> ActionSet {
        let (back, other) = (self.sweep.opposite(), self.side.opposite());
        if !x.blocks(self.sweep) {
            ActionSet::only(self.sweep)
        } else if !x.blocks(self.side) {
            ActionSet::only(self.side)
        } else if !x.blocks(other) {
            let flip = ActionSet::only(other);
            if self.random && !x.blocks(back) {
                flip.with(back)
            } else {
                flip
            }
        } else if !x.blocks(back) {
            ActionSet::only(back)
        } else {
            ActionSet::only(Action::STAND)
        }
    }

    fn update(&mut self, _: Perception, y: Action) {
        if y == Action::STAND || y == self.sweep {
            return;
        }
        if y == self.side.opposite() {
            self.side = y;
        }
        self.sweep = self.sweep.opposite();
    }

    fn reset(&mut self) {
        *self = LawnMower::new(self.random);
    }
}

static MOWER: StrategyInfo = StrategyInfo {
    name: "mower",
    title: "Mower",
    stochastic: false,
    behaviour: crate::agents::BehaviourType::Planned,
    twin: Some(StrategyKind::new(&RND_MOWER)),
    build: |seed| MOWER.agent(LawnMower::new(false), seed),
};

static RND_MOWER: StrategyInfo = StrategyInfo {
    name: "rnd_mower",
    title: "Rnd Mower",
    stochastic: true,
    behaviour: crate::agents::BehaviourType::Planned,
    twin: Some(StrategyKind::new(&MOWER)),
    build: |seed| RND_MOWER.agent(LawnMower::new(true), seed),
};

/// Fresh maps like Testing Group 2's (300 single obstacles, 4 rectangles, connected).
fn fresh_maps(n: usize, seed: u64) -> Vec<Map> {
    let params = RandomMapParams {
        obstacles: 300,
        rects: 4,
        connected: true,
        ..RandomMapParams::default()
    };
    (0..n as u64)
        .map(|i| params.generate(seed * 1000 + i).unwrap())
        .collect()
}

fn test_trace(kind: StrategyKind, map: &Map, seed: u64) -> Trace {
    record(map, &mut kind.build(seed), None, 1500, seed).unwrap()
}

/// Per strategy, the fraction of its fresh-map traces that the models recognise as it (the
/// model of highest likelihood; a tie of `k` counts `1 / k`).
fn recognition(kinds: &[StrategyKind], models: &[&dyn SequenceModel], maps: &[Map]) -> Vec<f64> {
    kinds
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let mut right = 0.0;
            for (m, map) in maps.iter().enumerate() {
                let t = test_trace(k, map, 7000 + 10 * m as u64 + i as u64);
                let ll: Vec<f64> = models.iter().map(|s| s.score(&t).log_prob).collect();
                let best = ll.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let tied = ll.iter().filter(|&&v| v == best).count() as f64;
                if ll[i] == best {
                    right += 1.0 / tied;
                }
            }
            right / maps.len() as f64
        })
        .collect()
}

fn train_all(kinds: &[StrategyKind], memory: MemoryModel) -> (Vec<Smm>, Vec<Transducer>) {
    let maps = training_maps();
    let data: Vec<Vec<Trace>> = kinds
        .iter()
        .map(|&k| training_traces(k, &maps, 1500, 2015).unwrap())
        .collect();
    let smm = data
        .iter()
        .zip(kinds)
        .map(|(d, k)| SmmParams::new(memory).fit(d, k.name()).unwrap())
        .collect();
    let ctx = data
        .iter()
        .zip(kinds)
        .map(|(d, k)| TransducerParams::new(memory).fit(d, k.name()).unwrap())
        .collect();
    (smm, ctx)
}

#[test]
fn deterministic_strategies_follow_their_own_traces_with_high_probability() {
    let maps = training_maps();
    for kind in [
        StrategyKind::ZIGZAG,
        StrategyKind::CRASH,
        StrategyKind::new(&MOWER),
    ] {
        let data = training_traces(kind, &maps, 1500, 2015).unwrap();
        let m = fit(&data, kind.name());
        for t in &data {
            let per_step = (m.score(t).log_prob / t.len() as f64).exp();
            eprintln!("{}: {per_step:.3} per step on its own trace", kind.name());
            assert!(
                per_step > 0.8,
                "{}: {per_step} per step on its own trace",
                kind.name()
            );
        }
    }
}

/// Our own mower and its twin. (ZigZag and Crash are measured, not asserted: on fresh maps the
/// machine does not beat the transducer on them; see `measure_recognition_of_the_six`.)
#[test]
fn twins_on_fresh_maps_are_told_apart_better_than_by_the_transducer() {
    let maps = fresh_maps(12, 3);
    {
        let pair = [StrategyKind::new(&MOWER), StrategyKind::new(&RND_MOWER)];
        let (smm, ctx) = train_all(&pair, MemoryModel::MODEL3);
        let s: Vec<&dyn SequenceModel> = smm.iter().map(|m| m as &dyn SequenceModel).collect();
        let c: Vec<&dyn SequenceModel> = ctx.iter().map(|m| m as &dyn SequenceModel).collect();
        let (rs, rc) = (recognition(&pair, &s, &maps), recognition(&pair, &c, &maps));
        let (ms, mc) = ((rs[0] + rs[1]) / 2.0, (rc[0] + rc[1]) / 2.0);
        eprintln!(
            "{} / {}: smm {rs:?}, transducer {rc:?}",
            pair[0].name(),
            pair[1].name()
        );
        assert!(ms > mc, "smm {rs:?} vs transducer {rc:?}");
    }
}

/// The measurement of the report: the six strategies on 100 fresh maps, mean diagonal and per
/// strategy, smm against the transducer at Model 3. Run with
/// `cargo test -p lfo --lib smm::tests::measure -- --ignored --nocapture`.
#[test]
#[ignore]
fn measure_recognition_of_the_six() {
    let kinds = StrategyKind::all()[..6].to_vec();
    let maps = fresh_maps(100, 2015);
    let (smm, ctx) = train_all(&kinds, MemoryModel::MODEL3);
    for (m, k) in smm.iter().zip(&kinds) {
        eprintln!("{}: {} states", k.name(), m.states());
    }
    let s: Vec<&dyn SequenceModel> = smm.iter().map(|m| m as &dyn SequenceModel).collect();
    let c: Vec<&dyn SequenceModel> = ctx.iter().map(|m| m as &dyn SequenceModel).collect();
    eprintln!("zigzag machine:\n{}", smm[4].to_dot());
    for (name, models) in [("smm", &s), ("transducer", &c)] {
        let r = recognition(&kinds, models, &maps);
        let mean = r.iter().sum::<f64>() / r.len() as f64;
        eprintln!("{name}: mean {mean:.3} per strategy {r:.2?}");
    }
}

// ---- Any schema ----

use crate::learn::automata::iohmm::test_schemas::{arb_schema, is_distribution, schema};
use crate::trace::{Sensing, record_sensing};
use crate::world::Sensor;

/// A trace of `schema` from `(perception code, action code)` steps.
fn trace_of(schema: &Arc<Schema>, steps: &[(u32, u8)]) -> Trace {
    Trace {
        observations: steps
            .iter()
            .map(|&(p, y)| Observation::new(Perception::new(p), Action::new(y)))
            .collect(),
        positions: None,
        poses: None,
        meta: Default::default(),
        schema: schema.clone(),
    }
}

/// One feature of three values, three actions: the perception is always 1 and the action
/// alternates a0, a2, a0, ... (200 steps), a hidden bit no perception shows.
fn alternating() -> (Arc<Schema>, Trace) {
    let s = schema(&[3], 3);
    let steps: Vec<(u32, u8)> = (0..200)
        .map(|t| (1, if t % 2 == 0 { 0 } else { 2 }))
        .collect();
    let t = trace_of(&s, &steps);
    (s, t)
}

#[test]
fn an_alternating_behaviour_of_a_foreign_schema_by_hand() {
    let (s, tr) = alternating();
    let m = fit(std::slice::from_ref(&tr), "alt");
    // The machine: the start, "after a0" (a2 next) and "after a2" (a0 next), the two modes
    // looping into each other. Nothing else: two columns, (1, a0) and (1, a2).
    let (a0, a2) = (Action::new(0), Action::new(2));
    assert_eq!(m.states(), 3, "{}", m.to_dot());
    assert_eq!(m.pairs.len(), 2);
    let (after0, after2) = (delta(&m, 0, x(1), a0), delta(&m, 0, x(1), a2));
    assert!(after0 != 0 && after2 != 0 && after0 != after2);
    assert_eq!(delta(&m, after0, x(1), a2), after2);
    assert_eq!(delta(&m, after2, x(1), a0), after0);
    assert_eq!(delta(&m, after0, x(1), a0), NONE);
    // Following the trace: the first step from the start, then 100 a2 after a0, 99 a0 after a2.
    let c = |st: u32, y: usize| m.counts_of(st, 0)[y];
    assert_eq!(
        (c(0, 0), c(0, 2), c(after0, 2), c(after2, 0)),
        (1, 0, 100, 99)
    );
    assert_eq!((c(after0, 0), c(after2, 2)), (0, 0));
    // P(y | s, x) = (C(s, x, y) + T P_ctx(y)) / (C(s, x) + T), T = 1 in every row here; P_ctx
    // is the fallback transducer's, read off its own step probabilities.
    let ctx = TransducerParams::new(MemoryModel::MODEL3)
        .fit(std::slice::from_ref(&tr), "alt")
        .unwrap();
    let test = trace_of(&s, &[(1, 0), (1, 2), (1, 0)]);
    let pc: Vec<f64> = ctx.step_log_probs(&test).iter().map(|l| l.exp()).collect();
    let expected = [
        ((1.0 + pc[0]) / 2.0f64).ln(),
        ((100.0 + pc[1]) / 101.0f64).ln(),
        ((99.0 + pc[2]) / 100.0f64).ln(),
    ];
    let steps = m.step_log_probs(&test);
    for (got, want) in steps.iter().zip(&expected) {
        assert!((got - want).abs() < 1e-12, "{steps:?} {expected:?}");
    }
    assert!((m.score(&test).log_prob - expected.iter().sum::<f64>()).abs() < 1e-12);
    // The mode known, the machine is sure: after a0 comes a2.
    assert!((1.0 - steps[1].exp()) < 0.01);
    // Off the alphabet. The unknown perception (code 4) and the unseen perception 2 are the
    // fallback's own probabilities and send the machine to the start; the unseen pair (1, a1)
    // after a0 is the row's smoothing share, P_ctx(a1) / 101, and goes to the start too.
    let test = trace_of(
        &s,
        &[(1, 0), (4, 1), (1, 2), (2, 0), (1, 0), (1, 1), (1, 0)],
    );
    assert_eq!(s.unknown(), Perception::new(4));
    let lc = ctx.step_log_probs(&test);
    let pc: Vec<f64> = lc.iter().map(|l| l.exp()).collect();
    let steps = m.step_log_probs(&test);
    assert!(steps.iter().all(|l| l.is_finite()), "{steps:?}");
    let expected = [
        ((1.0 + pc[0]) / 2.0f64).ln(),
        lc[1],
        (pc[2] / 2.0f64).ln(),
        lc[3],
        ((1.0 + pc[4]) / 2.0f64).ln(),
        (pc[5] / 101.0f64).ln(),
        ((1.0 + pc[6]) / 2.0f64).ln(),
    ];
    for (got, want) in steps.iter().zip(&expected) {
        assert!((got - want).abs() < 1e-12, "{steps:?} {expected:?}");
    }
    // Acting agrees, and never leaves the schema's actions.
    let mut agent = SmmAgent::new(&m, 3);
    for o in &test.observations {
        let d = agent.action_probs(o.perception);
        assert!(is_distribution(&d, 3), "{d:?}");
        agent.observe(o.perception, o.action);
    }
    assert_eq!(agent.state(), after0);
}

#[test]
fn a_foreign_schema_model_file_round_trips_and_bad_rows_are_named() {
    let (s, tr) = alternating();
    let m = fit(std::slice::from_ref(&tr), "alt");
    let (a, b) = round_trip(&m);
    assert_eq!(a, b);
    let text = String::from_utf8(a).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // Rows of |Y| = 3 counts and transitions: (s0, x = 1) first.
    let row0 = &v["counts"]["rows"][0];
    assert_eq!(row0[1], 1);
    assert_eq!(row0[2].as_array().unwrap().len(), 3);
    assert_eq!(row0[3].as_array().unwrap().len(), 3);
    assert_eq!(v["counts"]["contexts"][0][1].as_array().unwrap().len(), 3);
    let back = AnyModel::from_json(&text, "alt.json").unwrap();
    let test = trace_of(&s, &[(1, 0), (4, 1), (2, 2), (1, 2)]);
    assert_eq!(
        back.as_sequence_model().unwrap().score(&test),
        m.score(&test)
    );
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = v.clone();
        f(&mut v);
        AnyModel::from_json(&v.to_string(), "bad.json")
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    // Code 3 is the padding, 4 the unknown perception: neither is a perception of the schema.
    for code in [3, 4, 99] {
        let e = edit(&|v| v["counts"]["rows"][1][1] = code.into());
        assert!(
            e.contains("bad.json") && e.contains(&format!("row 1: perception {code}")),
            "{e}"
        );
    }
    let e = edit(&|v| v["counts"]["rows"][0][2] = serde_json::json!([1, 0]));
    assert!(
        e.contains("row 0: 2 action counts") && e.contains("3 actions"),
        "{e}"
    );
    let e = edit(&|v| v["counts"]["rows"][0][3] = serde_json::json!([null, null, null, null]));
    assert!(e.contains("row 0") && e.contains("4 transitions"), "{e}");
    let e = edit(&|v| v["counts"]["contexts"][0][1] = serde_json::json!([1, 2, 3, 4, 5]));
    assert!(e.contains("context 0: 5 action counts"), "{e}");
}

#[test]
fn a_ring8_trace_trains_and_scores_in_tables_of_the_pairs_seen() {
    let maps = training_maps();
    let sensing = Sensing {
        acts_on: Sensor::Bits4,
        records: Sensor::Ring8,
    };
    let traces: Vec<Trace> = (0..3)
        .map(|i| {
            record_sensing(
                &maps[i],
                &mut StrategyKind::ZIGZAG.build(0),
                sensing,
                None,
                1500,
                1,
            )
            .unwrap()
        })
        .collect();
    let m = fit(&traces, "zigzag8");
    assert_eq!(*Behaviour::schema(&m), Sensor::Ring8.schema());
    let ny = m.schema.action_count();
    let seen = {
        let mut v: Vec<_> = traces
            .iter()
            .flat_map(|t| &t.observations)
            .map(|o| (o.perception, o.action))
            .collect();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    assert_eq!(m.pairs.len(), seen);
    assert!(seen < 256 * ny / 4, "{seen} pairs");
    assert_eq!(m.counts.len(), m.states() * seen);
    assert_eq!(m.next.len(), m.states() * seen);
    let test = record_sensing(
        &maps[4],
        &mut StrategyKind::ZIGZAG.build(1),
        sensing,
        None,
        800,
        2,
    )
    .unwrap();
    let steps = m.step_log_probs(&test);
    assert!(steps.iter().all(|l| l.is_finite() && *l <= 0.0));
    let own = (m.score(&traces[0]).log_prob / traces[0].len() as f64).exp();
    assert!(own > 0.8, "{own} per step on its own trace");
    let (a, b) = round_trip(&m);
    assert_eq!(a, b);
}

#[test]
fn a_wide_schema_trains_in_tables_of_the_pairs_seen() {
    use crate::learn::automata::iohmm::test_schemas::trace;
    // 6^12 perceptions, 5 actions: |X| |Y| is 10^10 cells a state.
    let s = schema(&[6; 12], 5);
    let traces: Vec<Trace> = (0..4).map(|i| trace(&s, 300, i, true)).collect();
    let m = fit(&traces, "wide");
    assert!(m.pairs.len() <= 1200, "{}", m.pairs.len());
    assert_eq!(m.counts.len(), m.states() * m.pairs.len());
    let test = trace(&s, 200, 9, true);
    assert!(m.step_log_probs(&test).iter().all(|l| l.is_finite()));
    let (a, b) = round_trip(&m);
    assert_eq!(a, b);
}

/// A model of today's thesis-schema learner, stored: training the same trace must give the same
/// bytes, and the file must load and write back unchanged.
#[test]
fn a_stored_bits4_model_is_reproduced_and_loads() {
    let stored = include_str!("../../../../tests/fixtures/models/smm_model3.json");
    let t = record(
        &training_maps()[0],
        &mut StrategyKind::ZIGZAG.build(0),
        None,
        400,
        5,
    )
    .unwrap();
    let params = SmmParams {
        depth: 6,
        ..SmmParams::new(MemoryModel::MODEL3)
    };
    let m = params.fit(std::slice::from_ref(&t), "zigzag").unwrap();
    let text = AnyModel::from(m.clone()).to_json().unwrap();
    assert_eq!(std::str::from_utf8(&text).unwrap(), stored);
    let back = AnyModel::from_json(stored, "smm_model3.json").unwrap();
    assert_eq!(back.to_json().unwrap(), stored.as_bytes());
    let test = record(
        &training_maps()[1],
        &mut StrategyKind::ZIGZAG.build(1),
        None,
        300,
        6,
    )
    .unwrap();
    assert_eq!(
        back.as_sequence_model().unwrap().score(&test),
        m.score(&test)
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Any schema, unknown perceptions in training and in testing: fitting and scoring never
    /// panic, every distribution is one over the schema's actions and zero past them, the score
    /// is the sum of the step log-probabilities, and the model file round-trips.
    #[test]
    fn any_schema_trains_scores_acts_and_round_trips(
        schema in arb_schema(),
        seed in 0u64..1_000,
        depth in 1usize..10,
        min_count in 1u32..6,
        memory in proptest::sample::select(vec![
            MemoryModel::MODEL1,
            MemoryModel::MODEL3,
            MemoryModel::new(1, 2).unwrap(),
        ]),
    ) {
        use crate::learn::automata::iohmm::test_schemas::trace;
        let traces: Vec<Trace> = (0..3).map(|i| trace(&schema, 60, seed + i, i == 1)).collect();
        let params = SmmParams { depth, min_count, ..SmmParams::new(memory) };
        let m = params.fit(&traces, "r").unwrap();
        let test = trace(&schema, 40, seed + 7, true);
        crate::learn::automata::iohmm::test_schemas::check_sequence_model(
            m.into(),
            &schema,
            &test,
            seed,
        )?;
    }
}
