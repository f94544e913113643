//! Properties shared by the learners: normalisation, agreement with a dense reference, episode
//! boundaries, recognition of the strategies, and model files.

use super::*;
use crate::agents::{Context, ContextWindow, MemoryModel, Policy, StrategyKind};
use crate::trace::{Observation, record};
use crate::world::{Action, Perception, training_maps};
use proptest::prelude::*;

fn obs(x: u8, y: u8) -> Observation {
    Observation::new(
        Perception::from_code(x).unwrap(),
        Action::from_code(y).unwrap(),
    )
}

fn trace_of(v: &[(u8, u8)]) -> Trace {
    Trace {
        observations: v.iter().map(|&(x, y)| obs(x, y)).collect(),
        ..Trace::default()
    }
}

/// The context of every step of a trace.
fn contexts(memory: MemoryModel, t: &Trace) -> Vec<Context> {
    let mut w = ContextWindow::new();
    t.observations
        .iter()
        .map(|o| {
            w.push_perception(o.perception);
            let c = memory.context(&w);
            w.push_action(o.action);
            c
        })
        .collect()
}

fn memories() -> impl Strategy<Value = MemoryModel> {
    prop::sample::select(vec![
        MemoryModel::MODEL1,
        MemoryModel::MODEL2,
        MemoryModel::MODEL3,
        MemoryModel::new(1, 2).unwrap(),
        MemoryModel::new(3, 1).unwrap(),
        MemoryModel::new(3, 2).unwrap(),
    ])
}

/// Traces over a few perceptions so that contexts repeat.
fn traces() -> impl Strategy<Value = Vec<Trace>> {
    prop::collection::vec(
        prop::collection::vec((0u8..4, 0u8..5), 0..40).prop_map(|v| trace_of(&v)),
        1..4,
    )
}

/// A distribution over the thesis's five actions: positive on them, zero after them.
fn assert_dist(d: &[f64]) {
    let s: f64 = d.iter().sum();
    assert!((s - 1.0).abs() < 1e-9, "sums to {s}: {d:?}");
    assert!(d[..5].iter().all(|&p| p > 0.0), "non-positive: {d:?}");
    assert!(
        d[5..].iter().all(|&p| p == 0.0),
        "beyond the actions: {d:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn pfa_iota_phi_and_policy_are_distributions(memory in memories(), ts in traces()) {
        let Ok(pfa) = PfaParams::new(memory).fit(&ts, "p") else {
            // Only when no trace reaches a complete context.
            prop_assert!(ts.iter().all(|t| t.len() <= memory.first_complete_step()));
            return Ok(());
        };
        let q = crate::learn::pfa::state_count(memory, pfa.alphabet());
        let seen: Vec<_> = pfa.states().collect();
        let unseen_iota = 1.0 / (pfa.total_count() as f64 + q);
        let iota_sum: f64 = seen.iter().map(|(c, _)| pfa.iota(*c)).sum::<f64>()
            + (q - seen.len() as f64) * unseen_iota;
        prop_assert!((iota_sum - 1.0).abs() < 1e-9, "iota sums to {}", iota_sum);
        for (ctx, row) in &seen {
            let trans = pfa.seen_transitions(*ctx);
            prop_assert_eq!(trans.iter().map(|t| t.2).sum::<u64>(), row.out);
            let phi_sum: f64 = trans.iter().map(|&(a, x, _)| pfa.phi(*ctx, a, x)).sum::<f64>()
                + (5.0 * q - trans.len() as f64) * pfa.unseen_phi(*ctx);
            prop_assert!((phi_sum - 1.0).abs() < 1e-9, "phi({:?}) sums to {}", ctx, phi_sum);
            assert_dist(&pfa.distribution(*ctx));
        }
        for t in &ts {
            for c in contexts(memory, t) {
                assert_dist(&pfa.distribution(c));
            }
        }
        prop_assert!(pfa.heap_bytes() > 0);
    }

    #[test]
    fn transducer_distributions(memory in memories(), ts in traces(), test in traces()) {
        let Ok(t) = TransducerParams::new(memory).fit(&ts, "t") else {
            prop_assert!(ts.iter().all(Trace::is_empty));
            return Ok(());
        };
        let mut expected_total = 0.0;
        for tr in ts.iter().chain(&test) {
            let mut sum = 0.0;
            for (c, o) in contexts(memory, tr).into_iter().zip(&tr.observations) {
                let d = t.distribution(c);
                assert_dist(&d);
                sum += d[o.action.index()].ln();
            }
            let s = t.score(tr);
            prop_assert_eq!(s.observations, tr.len());
            prop_assert!((s.log_prob - sum).abs() < 1e-9 * (1.0 + sum.abs()));
            expected_total += sum;
        }
        prop_assert!(expected_total <= 0.0);
    }

    #[test]
    fn episodes_add_up_and_never_cross(memory in memories(), ts in traces()) {
        let fit = |ts: &[Trace]| PfaParams::new(memory).fit(ts, "p").ok();
        let Some(all) = fit(&ts) else { return Ok(()); };
        // Counts of several episodes = the sum of each episode's counts.
        let mut states = std::collections::BTreeMap::<u128, StateRow>::new();
        let mut trans = std::collections::BTreeMap::<(u128, u8, u32), u64>::new();
        for t in &ts {
            let Some(p) = fit(std::slice::from_ref(t)) else { continue };
            let (s, tr) = p.sorted_counts();
            for (q, r) in s {
                let e = states.entry(q).or_default();
                for a in 0..5 { e.actions[a] += r.actions[a]; }
                e.out += r.out;
            }
            for (q, a, x, c) in tr { *trans.entry((q, a, x)).or_default() += c; }
        }
        let (s, tr) = all.sorted_counts();
        prop_assert_eq!(s, states.into_iter().collect::<Vec<_>>());
        prop_assert_eq!(tr, trans.into_iter().map(|((q, a, x), c)| (q, a, x, c)).collect::<Vec<_>>());
    }
}

#[test]
fn concatenation_adds_exactly_the_boundary_transition() {
    let a = trace_of(&[(1, 0), (2, 1), (3, 2)]);
    let b = trace_of(&[(4, 3), (5, 4)]);
    let mut cat = a.clone();
    cat.observations.extend(b.observations.iter().copied());
    let m = MemoryModel::MODEL1;
    let ep = PfaParams::new(m).fit(&[a, b], "p").unwrap();
    let joined = PfaParams::new(m).fit(&[cat], "p").unwrap();
    let x = |c| Perception::from_code(c).unwrap();
    let ctx3 = m.context(&{
        let mut w = ContextWindow::new();
        w.push_perception(x(3));
        w
    });
    // (q = 3, a = left, x' = 4) exists only across the boundary.
    assert_eq!(ep.transition_count(ctx3, Action::LEFT, x(4)), 0);
    assert_eq!(joined.transition_count(ctx3, Action::LEFT, x(4)), 1);
    let (es, et) = ep.sorted_counts();
    let (js, jt) = joined.sorted_counts();
    assert_eq!(et.len() + 1, jt.len());
    assert_eq!(es.iter().map(|s| s.1.out).sum::<u64>(), 3);
    assert_eq!(js.iter().map(|s| s.1.out).sum::<u64>(), 4);
}

/// A dense reference PFA: states as mixed-radix numbers computed straight from the observations,
/// counts in flat arrays, the thesis formulas written out.
struct DensePfa {
    k: usize,
    j: usize,
    q: usize,
    n: Vec<u64>,
    out: Vec<u64>,
    na: Vec<u64>,
    nt: Vec<u64>,
    m: u64,
}

impl DensePfa {
    fn state(&self, o: &[Observation], t: usize) -> usize {
        let mut s = 0;
        let mut radix = 1;
        for i in 0..self.k {
            s += o[t - i].perception.index() * radix;
            radix *= 16;
        }
        for i in 0..self.j {
            s += o[t - 1 - i].action.index() * radix;
            radix *= 5;
        }
        s
    }

    fn t0(&self) -> usize {
        (self.k - 1).max(self.j)
    }

    fn train(k: usize, j: usize, ts: &[Trace]) -> DensePfa {
        let q = 16usize.pow(k as u32) * 5usize.pow(j as u32);
        let mut d = DensePfa {
            k,
            j,
            q,
            n: vec![0; q],
            out: vec![0; q],
            na: vec![0; q * 5],
            nt: vec![0; q * 80],
            m: 0,
        };
        for t in ts {
            let o = &t.observations;
            for i in d.t0()..o.len() {
                let s = d.state(o, i);
                let y = o[i].action.index();
                d.n[s] += 1;
                d.m += 1;
                d.na[s * 5 + y] += 1;
                if i + 1 < o.len() {
                    d.out[s] += 1;
                    d.nt[s * 80 + y * 16 + o[i + 1].perception.index()] += 1;
                }
            }
        }
        d
    }

    fn score(&self, t: &Trace) -> f64 {
        let o = &t.observations;
        if o.len() <= self.t0() {
            return 0.0;
        }
        let q = self.q as f64;
        let s0 = self.state(o, self.t0());
        let mut lp = ((self.n[s0] as f64 + 1.0) / (self.m as f64 + q)).ln();
        for i in self.t0()..o.len() - 1 {
            let s = self.state(o, i);
            let c = self.nt[s * 80 + o[i].action.index() * 16 + o[i + 1].perception.index()];
            lp += ((c as f64 + 1.0) / (self.out[s] as f64 + 5.0 * q)).ln();
        }
        lp
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn sparse_store_agrees_with_dense_arrays(
        memory in prop::sample::select(vec![
            MemoryModel::MODEL1, MemoryModel::MODEL2, MemoryModel::MODEL3,
            MemoryModel::new(1, 2).unwrap(), MemoryModel::new(3, 1).unwrap(),
        ]),
        ts in traces(),
        test in traces(),
    ) {
        let Ok(pfa) = PfaParams::new(memory).fit(&ts, "p") else { return Ok(()); };
        let d = DensePfa::train(usize::from(memory.perceptions()), usize::from(memory.actions()), &ts);
        prop_assert_eq!(pfa.total_count(), d.m);
        prop_assert_eq!(pfa.seen_states(), d.n.iter().filter(|&&c| c > 0).count());
        for tr in ts.iter().chain(&test) {
            let o = &tr.observations;
            for (t, c) in contexts(memory, tr).into_iter().enumerate().skip(d.t0()) {
                let s = d.state(o, t);
                let (counts, n) = pfa.action_counts(c);
                prop_assert_eq!(n, d.n[s]);
                prop_assert_eq!(&counts[..5], &d.na[s * 5..s * 5 + 5]);
                for a in Action::GRID {
                    for x in 0..16u8 {
                        let px = Perception::from_code(x).unwrap();
                        prop_assert_eq!(
                            pfa.transition_count(c, a, px),
                            d.nt[s * 80 + a.index() * 16 + usize::from(x)]
                        );
                    }
                }
            }
            let got = pfa.score(tr).log_prob;
            let want = d.score(tr);
            prop_assert!((got - want).abs() < 1e-9 * (1.0 + want.abs()), "{} vs {}", got, want);
        }
    }
}

/// Log-probability per observation of each random strategy's fresh trace under every strategy's
/// model; returns the random strategies whose own model is not the best.
fn misrecognised<M: SequenceModel>(fit: impl Fn(&[Trace], &str) -> M) -> Vec<String> {
    let maps = training_maps();
    let map = &maps[1];
    let models: Vec<M> = StrategyKind::thesis()
        .iter()
        .map(|k| {
            let tr = record(map, &mut k.build(1), None, 20_000, 11).unwrap();
            fit(&[tr], k.name())
        })
        .collect();
    let mut wrong = Vec::new();
    for k in StrategyKind::thesis().iter().filter(|k| k.is_stochastic()) {
        let fresh = record(map, &mut k.build(2), None, 5_000, 99).unwrap();
        let per_obs: Vec<f64> = models
            .iter()
            .map(|m| {
                let s = m.score(&fresh);
                s.log_prob / s.observations as f64
            })
            .collect();
        let best = (0..per_obs.len())
            .max_by(|&a, &b| per_obs[a].total_cmp(&per_obs[b]))
            .unwrap();
        if models[best].label() != k.name() {
            wrong.push(format!(
                "{} scored best by {} ({:?})",
                k.name(),
                models[best].label(),
                per_obs
            ));
        }
    }
    wrong
}

#[test]
fn own_pfa_recognises_each_random_strategy_model3() {
    let p = PfaParams::new(MemoryModel::MODEL3);
    let wrong = misrecognised(|ts, l| p.fit(ts, l).unwrap());
    assert!(wrong.is_empty(), "{wrong:?}");
}

#[test]
fn own_pfa_recognises_each_random_strategy_model1() {
    let p = PfaParams::new(MemoryModel::MODEL1);
    let wrong = misrecognised(|ts, l| p.fit(ts, l).unwrap());
    assert!(wrong.is_empty(), "{wrong:?}");
}

#[test]
fn own_transducer_recognises_each_random_strategy_model3() {
    let p = TransducerParams::new(MemoryModel::MODEL3);
    let wrong = misrecognised(|ts, l| p.fit(ts, l).unwrap());
    assert!(wrong.is_empty(), "{wrong:?}");
}

fn sample_models() -> Vec<AnyModel> {
    let maps = training_maps();
    let tr = record(
        &maps[0],
        &mut StrategyKind::RND_ZIGZAG.build(3),
        None,
        2_000,
        5,
    )
    .unwrap();
    let mut v: Vec<AnyModel> = Vec::new();
    for m in [
        MemoryModel::MODEL1,
        MemoryModel::MODEL3,
        MemoryModel::new(3, 2).unwrap(),
    ] {
        v.push(
            PfaParams::new(m)
                .with_alphabet(4)
                .unwrap()
                .fit(std::slice::from_ref(&tr), "rnd_zigzag")
                .unwrap()
                .into(),
        );
        v.push(
            TransducerParams::new(m)
                .fit(std::slice::from_ref(&tr), "rnd_zigzag")
                .unwrap()
                .into(),
        );
    }
    v
}

#[test]
fn model_files_round_trip_byte_identically() {
    let dir = tempfile::tempdir().unwrap();
    let maps = training_maps();
    let test = record(&maps[2], &mut StrategyKind::RND_WALK.build(4), None, 500, 6).unwrap();
    for (i, model) in sample_models().into_iter().enumerate() {
        let path = dir.path().join(format!("m{i}.json"));
        model.save(&path).unwrap();
        let loaded = AnyModel::load(&path).unwrap();
        assert_eq!(loaded.kind(), model.kind());
        assert_eq!(loaded.label(), "rnd_zigzag");
        assert_eq!(loaded.memory(), model.memory());
        assert_eq!(loaded.to_json().unwrap(), std::fs::read(&path).unwrap());
        let (a, b) = (
            model.as_sequence_model().unwrap().score(&test),
            loaded.as_sequence_model().unwrap().score(&test),
        );
        assert_eq!(a, b);
        for c in contexts(model.memory(), &test) {
            assert_eq!(
                model.as_policy().unwrap().distribution(c),
                loaded.as_policy().unwrap().distribution(c)
            );
        }
        if let (AnyModel::Pfa(p), AnyModel::Pfa(q)) = (&model, &loaded) {
            assert_eq!(p.alphabet(), 4);
            assert_eq!(q.alphabet(), 4);
        }
    }
}

#[test]
fn model_file_layout() {
    let t = trace_of(&[(1, 0), (2, 1), (1, 0)]);
    let m: AnyModel = PfaParams::new(MemoryModel::MODEL1)
        .fit(&[t], "x")
        .unwrap()
        .into();
    let text = String::from_utf8(m.to_json().unwrap()).unwrap();
    let expected = r#"{
  "format": "lfo-model",
  "version": 1,
  "kind": "pfa",
  "label": "x",
  "memory": {
    "perceptions": 1,
    "actions": 0
  },
  "schema": {
    "name": "bits4",
    "features": [
      {"name":"up","values":["0","1"]},
      {"name":"down","values":["0","1"]},
      {"name":"left","values":["0","1"]},
      {"name":"right","values":["0","1"]}
    ],
    "actions": [
      "up",
      "down",
      "left",
      "right",
      "stand"
    ]
  },
  "params": {
    "alphabet": 5
  },
  "counts": {
    "states": [
      [1,[2,0,0,0,0],1],
      [2,[0,1,0,0,0],1]
    ],
    "transitions": [
      [1,0,2,1],
      [2,1,1,1]
    ]
  }
}
"#;
    assert_eq!(text, expected);
}

#[test]
fn version_mismatch_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.json");
    let text = String::from_utf8(sample_models()[0].to_json().unwrap()).unwrap();
    std::fs::write(&path, text.replace("\"version\": 1", "\"version\": 2")).unwrap();
    let e = AnyModel::load(&path).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "model file {} has format version 2; this lfo reads version 1",
            path.display()
        )
    );
}

#[test]
fn truncated_and_corrupted_files_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.json");
    let text = String::from_utf8(sample_models()[1].to_json().unwrap()).unwrap();
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    let e = AnyModel::load(&path).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with(&path.display().to_string()), "{msg}");
    assert!(msg.contains("truncated model file"), "{msg}");
    assert_eq!(e.line(), Some(text[..text.len() / 2].lines().count()));

    // A count that breaks consistency: the file parses, the check names what is wrong.
    let bad = String::from_utf8(sample_models()[0].to_json().unwrap())
        .unwrap()
        .replacen(
            "\"transitions\": [\n      [",
            "\"transitions\": [\n      [99999,",
            1,
        );
    let e = AnyModel::from_json(&bad, "bad.json")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("bad.json"), "{e}");
    // A syntax error mid-file gives its line.
    let broken = text.replacen("\"kind\"", "\"kind\" x", 1);
    let e = AnyModel::from_json(&broken, "b.json").unwrap_err();
    assert_eq!(e.line(), Some(4));
    let other = text.replacen("lfo-model", "something", 1);
    assert!(AnyModel::from_json(&other, "o.json").is_err());
    let kind = text.replacen("\"transducer\"", "\"tree\"", 1);
    let e = AnyModel::from_json(&kind, "k.json")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown model kind 'tree'"), "{e}");
}

#[test]
fn step_log_probs_add_up_to_the_score() {
    use crate::agents::{MemoryModel, StrategyKind};
    use crate::learn::{Learner, PfaParams, SequenceModel, TransducerParams};
    let maps = crate::world::training_maps();
    let train = crate::trace::training_traces(StrategyKind::RND_CRASH, &maps, 400, 1).unwrap();
    let test = crate::trace::record(
        &maps[2],
        &mut StrategyKind::RND_ZIGZAG.build(0),
        None,
        300,
        8,
    )
    .unwrap();
    for memory in [
        MemoryModel::MODEL1,
        MemoryModel::MODEL2,
        MemoryModel::MODEL3,
        MemoryModel::new(3, 2).unwrap(),
    ] {
        let pfa = PfaParams::new(memory).fit(&train, "p").unwrap();
        let tr = TransducerParams::new(memory).fit(&train, "t").unwrap();
        let models: [&dyn SequenceModel; 2] = [&pfa, &tr];
        for m in models {
            let steps = m.step_log_probs(&test);
            assert_eq!(steps.len(), test.len());
            let total: f64 = steps.iter().sum();
            let score = m.score(&test).log_prob;
            assert!(
                (total - score).abs() < 1e-9 * score.abs().max(1.0),
                "{memory}: {total} vs {score}"
            );
            // prefixes are scores of prefix traces
            let prefix = crate::trace::Trace {
                observations: test.observations[..120].to_vec(),
                ..Default::default()
            };
            let head: f64 = steps[..120].iter().sum();
            assert!(
                (head - m.score(&prefix).log_prob).abs() < 1e-9 * head.abs().max(1.0),
                "{memory} prefix"
            );
        }
    }
}

/// Every learner that scores traces gives, in one call, its score and its step log-probabilities
/// exactly as the two calls do (recognition takes both from the one call).
#[test]
fn score_and_steps_are_score_and_step_log_probs_to_the_bit() {
    use crate::learn::{Encoding, LearnerKind, LearnerSettings, train};
    let maps = crate::world::training_maps();
    let training = crate::trace::training_traces(StrategyKind::RND_CRASH, &maps, 300, 1).unwrap();
    let test = record(&maps[2], &mut StrategyKind::ZIGZAG.build(0), None, 400, 8).unwrap();
    let learners = LearnerSettings::default();
    let kinds: Vec<LearnerKind> = LearnerKind::ALL
        .into_iter()
        .filter(|k| k.scores_traces())
        .collect();
    assert!(kinds.len() >= 5, "{kinds:?}");
    for kind in kinds {
        for memory in [MemoryModel::MODEL1, MemoryModel::MODEL3] {
            let model =
                train(kind, &learners, memory, Encoding::default(), &training, "m").unwrap();
            let m = model.as_sequence_model().unwrap();
            let (score, steps) = m.score_and_steps(&test);
            assert_eq!(score, m.score(&test), "{kind} {memory}");
            let want = m.step_log_probs(&test);
            assert_eq!(steps.len(), want.len());
            for (t, (a, b)) in steps.iter().zip(&want).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "{kind} {memory} step {t}: {a} vs {b}"
                );
            }
        }
    }
}

/// Witten-Bell as the transducer's module notes define it, for the reference below.
fn reference_witten_bell(counts: &[u64; 5], lower: [f64; 5]) -> [f64; 5] {
    let n: u64 = counts.iter().sum();
    if n == 0 {
        return lower;
    }
    let t = counts.iter().filter(|&&c| c > 0).count() as f64;
    let mut d = [0.0; 5];
    for y in 0..5 {
        d[y] = (counts[y] as f64 + t * lower[y]) / (n as f64 + t);
    }
    d
}

/// Random traces over `perceptions` perception codes.
fn random_traces(seed: u64, lengths: &[usize], perceptions: u32) -> Vec<Trace> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    lengths
        .iter()
        .map(|&n| Trace {
            observations: (0..n)
                .map(|_| {
                    let r = rng.next_u32();
                    obs((r % perceptions) as u8, ((r >> 8) % 5) as u8)
                })
                .collect(),
            ..Trace::default()
        })
        .collect()
}

#[test]
fn transducer_matches_per_level_counts_bit_for_bit() {
    // The store keeps only the full contexts (sorted so that each back-off context is a run of
    // them); a reference that counts every level separately must give the same distributions to
    // the last bit, for seen and unseen contexts, and for runs long enough to be stored.
    use crate::agents::MemoryModel;
    use crate::learn::transducer::{BIG_RUN, backoff_chain};
    use std::collections::HashMap;
    for (memory, perceptions) in [
        (MemoryModel::new(6, 5).unwrap(), 3),
        (MemoryModel::new(3, 2).unwrap(), 4),
        // 64 bits, the widest key a query computes in `u64`, and 69, the narrowest in `u128`.
        (MemoryModel::new(2, 18).unwrap(), 2),
        (MemoryModel::new(3, 18).unwrap(), 2),
        (MemoryModel::new(4, 0).unwrap(), 16),
        (MemoryModel::MODEL3, 16),
    ] {
        let train = random_traces(u64::from(perceptions), &[3000, 17, 1], perceptions);
        let test = random_traces(99, &[400, 33], (perceptions + 1).min(16));
        let t = TransducerParams::new(memory).fit(&train, "t").unwrap();
        let chain = backoff_chain(memory);
        let mut levels: Vec<HashMap<u128, [u64; 5]>> = vec![HashMap::new(); chain.len()];
        let mut unigram = [0u64; 5];
        for tr in &train {
            for (ctx, o) in contexts(memory, tr).into_iter().zip(&tr.observations) {
                let y = o.action.index();
                unigram[y] += 1;
                for (l, &short) in chain.iter().enumerate() {
                    levels[l].entry(memory.shorten(ctx, short).0).or_default()[y] += 1;
                }
            }
        }
        let top = levels.last().unwrap();
        assert!(
            top.values()
                .any(|r| r.iter().sum::<u64>() > 5 * BIG_RUN as u64),
            "{memory}: the data should have long runs"
        );
        assert_eq!(t.unigram()[..5], unigram);
        for tr in train.iter().chain(&test) {
            let mut expected = 0.0;
            let steps = t.step_log_probs(tr);
            for (i, (ctx, o)) in contexts(memory, tr)
                .into_iter()
                .zip(&tr.observations)
                .enumerate()
            {
                let mut p = reference_witten_bell(&unigram, [0.2; 5]);
                for l in (0..chain.len()).rev() {
                    let short = memory.shorten(ctx, chain[l]);
                    let row = levels[l].get(&short.0).copied().unwrap_or_default();
                    assert_eq!(t.counts_at(l, short)[..5], row, "{memory} level {l}");
                    if row == [0; 5] {
                        break;
                    }
                    p = reference_witten_bell(&row, p);
                }
                let d = t.distribution(ctx);
                assert_eq!(
                    d.map(f64::to_bits),
                    crate::agents::dist_of(&p).map(f64::to_bits),
                    "{memory} step {i}"
                );
                let lp = p[o.action.index()].ln();
                assert_eq!(steps[i].to_bits(), lp.to_bits(), "{memory} step {i}");
                expected += lp;
            }
            assert_eq!(t.score(tr).log_prob.to_bits(), f64::to_bits(expected));
        }
    }
}

#[test]
fn pfa_step_factors_add_up_to_the_score_exactly() {
    // One walk serves both: the score is the steps' factors added in its order (the dense path
    // adds the transitions up before adding them to log iota), and block boundaries of the sparse
    // lookups change nothing.
    use crate::agents::MemoryModel;
    for memory in [
        MemoryModel::MODEL3,
        MemoryModel::new(3, 1).unwrap(),
        MemoryModel::new(6, 5).unwrap(),
    ] {
        let train = random_traces(4, &[2000, 40], 3);
        let pfa = PfaParams::new(memory).fit(&train, "p").unwrap();
        let t0 = memory.first_complete_step();
        for len in [0, 1, t0, t0 + 1, t0 + 2, 31, 32, 33, 34, 64, 65, 100, 300] {
            for tr in random_traces(len as u64, &[len], 4).iter().chain(&train) {
                let steps = pfa.step_log_probs(tr);
                assert_eq!(steps.len(), tr.len());
                assert!(steps.iter().take(t0).all(|&v| v == 0.0));
                let expected = if tr.len() <= t0 {
                    0.0
                } else if MemoryModel::THESIS.contains(&memory) {
                    steps[t0] + steps[t0 + 1..].iter().fold(0.0, |a, &v| a + v)
                } else {
                    steps[t0 + 1..].iter().fold(steps[t0], |a, &v| a + v)
                };
                let s = pfa.score(tr);
                assert_eq!(
                    s.log_prob.to_bits(),
                    expected.to_bits(),
                    "{memory} len {len}"
                );
                assert_eq!(s.transitions, tr.len().saturating_sub(t0 + 1));
                // Each factor is the model's phi, to rounding (ln of a ratio vs difference of lns).
                for t in t0 + 1..tr.len() {
                    let c = contexts(memory, tr)[t - 1];
                    let o = &tr.observations;
                    let phi = pfa.phi(c, o[t - 1].action, o[t].perception).ln();
                    assert!((steps[t] - phi).abs() < 1e-12, "{memory} step {t}");
                }
            }
        }
    }
}

/// The counting learners (PFA, its readings, the transducer) on schemas other than the thesis's:
/// hand-computed cases on a 2-feature, 3-action schema, and properties over random schemas.
mod schema_counts {
    use super::*;
    use crate::agents::{ActionDist, MAX_TABLE_BITS};
    use crate::learn::tabulated::Tabulated;
    use crate::learn::transducer::Smoothing;
    use crate::world::{Feature, Schema};
    use rand::{RngExt, SeedableRng};
    use std::sync::Arc;

    /// `a` in {0, 1}, `b` in {x, y, z} (`|X| = 6`, code `3a + b`); actions fwd, left, right.
    fn small() -> Arc<Schema> {
        Arc::new(
            Schema::new(
                "small",
                vec![
                    Feature::new("a", &["0", "1"]),
                    Feature::new("b", &["x", "y", "z"]),
                ],
                vec!["fwd".into(), "left".into(), "right".into()],
            )
            .unwrap(),
        )
    }

    fn trace_in(schema: &Arc<Schema>, steps: &[(u32, u8)]) -> Trace {
        Trace {
            observations: steps
                .iter()
                .map(|&(x, y)| Observation::new(Perception::new(x), Action::new(y)))
                .collect(),
            schema: Arc::clone(schema),
            ..Trace::default()
        }
    }

    const F: u8 = 0;
    const L: u8 = 1;
    const R: u8 = 2;

    /// Training, t = 0..5: (1,F) (1,F) (2,L) (1,F) (2,L) (1,R).
    fn train_small() -> Trace {
        trace_in(&small(), &[(1, F), (1, F), (2, L), (1, F), (2, L), (1, R)])
    }

    /// Test, t = 0..4: (1,F) (2,L) (1,F) (1,R) (2,L).
    fn test_small() -> Trace {
        trace_in(&small(), &[(1, F), (2, L), (1, F), (1, R), (2, L)])
    }

    fn ctx1(schema: &Schema, x: u32) -> Context {
        let m = MemoryModel::MODEL1.for_schema(schema).unwrap();
        let mut w = m.window();
        w.push_perception(Perception::new(x));
        m.context(&w)
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12, "{a} != {b}");
    }

    /// `d` is `want` on the schema's actions and zero after.
    fn dist_is(d: &ActionDist, want: &[f64]) {
        for (i, &p) in d.iter().enumerate() {
            let w = want.get(i).copied().unwrap_or(0.0);
            assert!((p - w).abs() < 1e-12, "{d:?} vs {want:?}");
        }
    }

    #[test]
    fn pfa_by_hand_on_a_three_action_schema() {
        let pfa = PfaParams::new(MemoryModel::MODEL1)
            .fit(&[train_small()], "t")
            .unwrap();
        assert_eq!(*Policy::schema(&pfa), *small());
        // |Q| = |X| = 6, |Sigma| = 3, |Q||Sigma| = 18. #1 = 4 (out 3), #2 = 2 (out 2), m = 6.
        // Transitions: (1,F,1) 1; (1,F,2) 2; (2,L,1) 2; the last (1,R) has no successor.
        assert_eq!(pfa.state_count(), 6.0);
        assert_eq!(pfa.sigma(), 3);
        let s = small();
        close(pfa.iota(ctx1(&s, 1)), 5.0 / 12.0);
        close(
            pfa.phi(ctx1(&s, 1), Action::new(F), Perception::new(2)),
            3.0 / 21.0,
        );
        close(
            pfa.phi(ctx1(&s, 2), Action::new(L), Perception::new(1)),
            3.0 / 20.0,
        );
        // Test path 1, 2, 1, 1, 2: iota(1) phi(1,F,2) phi(2,L,1) phi(1,F,1) phi(1,R,2).
        let want = (5.0f64 / 12.0).ln()
            + (3.0f64 / 21.0).ln()
            + (3.0f64 / 20.0).ln()
            + (2.0f64 / 21.0).ln()
            + (1.0f64 / 21.0).ln();
        close(pfa.score(&test_small()).log_prob, want);
        // An unknown perception (code |X| + 1 = 7) is a state and a successor never seen:
        // iota(1) phi(1,F,unknown) = 1/21, phi(unknown,L,1) = 1/18 (the sparse walk).
        let unknown = s.unknown().code();
        assert_eq!(unknown, 7);
        let odd = trace_in(&s, &[(1, F), (unknown, L), (1, F)]);
        let want = (5.0f64 / 12.0).ln() + (1.0f64 / 21.0).ln() + (1.0f64 / 18.0).ln();
        close(pfa.score(&odd).log_prob, want);
        let steps = pfa.step_log_probs(&odd);
        close(steps.iter().sum::<f64>(), want);
        // Model 1: |Q| = |X|, so phi sums to one over the (a, x') pairs of a seen state.
        let sum: f64 = (0..3)
            .flat_map(|a| (0..6).map(move |x| (a, x)))
            .map(|(a, x)| pfa.phi(ctx1(&s, 1), Action::new(a), Perception::new(x)))
            .sum();
        close(sum, 1.0);
    }

    #[test]
    fn readings_by_hand_on_a_three_action_schema() {
        let s = small();
        let pfa = PfaParams::new(MemoryModel::MODEL1)
            .fit(&[train_small()], "t")
            .unwrap();
        let c = ctx1(&s, 1);
        // #(1,F) = 3 (all with a successor), #(1,R) = 1 (the last step), #(1,L) = 0; #1 = 4.
        let p = |r| PfaPolicy::new(pfa.clone(), r, 1.0).unwrap();
        // Printed: (#(q,a) + 6) / (4 + 18), normalised: 9, 6, 7 over 22.
        dist_is(
            &p(PfaReading::Printed).distribution(c),
            &[9. / 22., 6. / 22., 7. / 22.],
        );
        // Phi: (#out(q,a) + 6): 9, 6, 6 over 21.
        dist_is(
            &p(PfaReading::Phi).distribution(c),
            &[9. / 21., 6. / 21., 6. / 21.],
        );
        // Smoothed alpha = 1: (#(q,a) + 1) / (4 + 3).
        dist_is(
            &p(PfaReading::Smoothed).distribution(c),
            &[4. / 7., 1. / 7., 2. / 7.],
        );
        dist_is(&p(PfaReading::Argmax).distribution(c), &[0.75, 0.0, 0.25]);
        assert_eq!(
            crate::agents::argmax(&p(PfaReading::Argmax).distribution(c)),
            Action::new(F)
        );
        // Unseen (code 5) and unknown (code 7) contexts: uniform over the three actions.
        for r in PfaReading::ALL {
            for x in [5, s.unknown().code()] {
                dist_is(&p(r).distribution(ctx1(&s, x)), &[1. / 3.; 3]);
            }
            assert_eq!(*Policy::schema(&p(r)), *s);
        }
        // The thesis's 4-move alphabet is not this schema's.
        let four = PfaParams::new(MemoryModel::MODEL1)
            .with_alphabet(4)
            .unwrap();
        let e = four.fit(&[train_small()], "t").unwrap_err().to_string();
        assert!(e.contains("small"), "{e}");
    }

    #[test]
    fn transducer_by_hand_on_a_three_action_schema() {
        let s = small();
        let wb = TransducerParams::new(MemoryModel::MODEL1)
            .fit(&[train_small()], "t")
            .unwrap();
        assert_eq!(*Policy::schema(&wb), *s);
        // Unigram F 3, L 2, R 1 (T = 3): root = (C + 3/3) / 9 = 4/9, 3/9, 2/9.
        // x=1: F 3, R 1 (T = 2): (C + 2 root) / 6 = 35/54, 6/54, 13/54.
        // x=2: L 2 (T = 1): (C + root) / 3 = 4/27, 21/27, 2/27. x=5 unseen: root.
        dist_is(
            &wb.distribution(ctx1(&s, 1)),
            &[35. / 54., 6. / 54., 13. / 54.],
        );
        dist_is(
            &wb.distribution(ctx1(&s, 2)),
            &[4. / 27., 21. / 27., 2. / 27.],
        );
        dist_is(&wb.distribution(ctx1(&s, 5)), &[4. / 9., 3. / 9., 2. / 9.]);
        dist_is(
            &wb.distribution(ctx1(&s, s.unknown().code())),
            &[4. / 9., 3. / 9., 2. / 9.],
        );
        let want = (35.0f64 / 54.0).ln()
            + (21.0f64 / 27.0).ln()
            + (35.0f64 / 54.0).ln()
            + (13.0f64 / 54.0).ln()
            + (21.0f64 / 27.0).ln();
        close(wb.score(&test_small()).log_prob, want);
        // Kneser-Ney: the count-of-counts (1, 1, 1, 0) and (3, 0, 0, 0) have zeros, so every level
        // takes the fallback discounts 0.5, 1, 1.5. The empty context's continuation counts are
        // 1, 1, 1: gamma = 1.5/3, root = 1/6 + 1/6 = 1/3 each.
        // x=1: F 3, R 1: gamma = (1.5 + 0.5)/4 = 1/2: F 1.5/4 + 1/6 = 13/24, L 4/24, R 7/24.
        // x=2: L 2: gamma = 1/2: L 1/2 + 1/6 = 2/3, F 1/6, R 1/6.
        let kn = TransducerParams::new(MemoryModel::MODEL1)
            .with_smoothing(Smoothing::KneserNey)
            .fit(&[train_small()], "t")
            .unwrap();
        dist_is(
            &kn.distribution(ctx1(&s, 1)),
            &[13. / 24., 4. / 24., 7. / 24.],
        );
        dist_is(&kn.distribution(ctx1(&s, 2)), &[1. / 6., 2. / 3., 1. / 6.]);
        dist_is(&kn.distribution(ctx1(&s, 4)), &[1. / 3.; 3]);
        let want = (13.0f64 / 24.0).ln()
            + (2.0f64 / 3.0).ln()
            + (13.0f64 / 24.0).ln()
            + (7.0f64 / 24.0).ln()
            + (2.0f64 / 3.0).ln();
        close(kn.score(&test_small()).log_prob, want);
    }

    #[test]
    fn transducer_backs_off_by_hand_on_a_three_action_schema() {
        // Model 2 over the same training: contexts (x_{t-1}, x_t), the first (pad, 1).
        // (pad,1): F 1; (1,1): F 1; (1,2): L 2; (2,1): F 1, R 1. Level (1,0) as before.
        // P(. | (1,2)) = (C + 1 P(. | 2)) / 3 with P(. | 2) = 4/27, 21/27, 2/27.
        let s = small();
        let t = TransducerParams::new(MemoryModel::MODEL2)
            .fit(&[train_small()], "t")
            .unwrap();
        let m = MemoryModel::MODEL2.for_schema(&s).unwrap();
        let mut w = m.window();
        w.push_perception(Perception::new(1));
        w.push_perception(Perception::new(2));
        let d = t.distribution(m.context(&w));
        dist_is(
            &d,
            &[(4. / 27.) / 3., (2. + 21. / 27.) / 3., (2. / 27.) / 3.],
        );
        // (2,1): F 1, R 1, T = 2: (C + 2 P(. | 1)) / 4, P(. | 1) = 35/54, 6/54, 13/54.
        let mut w = m.window();
        w.push_perception(Perception::new(2));
        w.push_perception(Perception::new(1));
        dist_is(
            &t.distribution(m.context(&w)),
            &[
                (1. + 70. / 54.) / 4.,
                (12. / 54.) / 4.,
                (1. + 26. / 54.) / 4.,
            ],
        );
        // (5,2): (5,2) unseen, backs off to x = 2.
        let mut w = m.window();
        w.push_perception(Perception::new(5));
        w.push_perception(Perception::new(2));
        dist_is(
            &t.distribution(m.context(&w)),
            &[4. / 27., 21. / 27., 2. / 27.],
        );
    }

    #[test]
    fn model_files_name_a_wrong_number_of_action_counts() {
        let settings = LearnerSettings::default();
        for (kind, rows) in [
            (LearnerKind::Pfa, "states"),
            (LearnerKind::Transducer, "contexts"),
        ] {
            let m = train(
                kind,
                &settings,
                MemoryModel::MODEL1,
                Encoding::OneHot,
                &[train_small()],
                "t",
            )
            .unwrap();
            let mut v: serde_json::Value = serde_json::from_slice(&m.to_json().unwrap()).unwrap();
            // Every row of the 3-action schema has three counts; give the first a fourth.
            v["counts"][rows][0][1]
                .as_array_mut()
                .unwrap()
                .push(0.into());
            let e = AnyModel::from_json(&v.to_string(), "bad.json")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("bad.json") && e.contains("3 actions"),
                "{kind}: {e}"
            );
        }
    }

    /// A random schema: 1-12 features of 2-6 values, 2-9 actions.
    fn schema_of(values: &[usize], actions: usize) -> Arc<Schema> {
        let features = values
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                let vals: Vec<String> = (0..n).map(|v| format!("v{v}")).collect();
                let refs: Vec<&str> = vals.iter().map(String::as_str).collect();
                Feature::new(format!("f{i}"), &refs)
            })
            .collect();
        let actions = (0..actions).map(|a| format!("a{a}")).collect();
        Arc::new(Schema::new("random", features, actions).unwrap())
    }

    /// Traces over a few perceptions of the schema (so that contexts repeat), `unknown` of the
    /// steps holding the unknown perception.
    fn random_traces(
        schema: &Arc<Schema>,
        seed: u64,
        lengths: &[usize],
        unknown: bool,
    ) -> Vec<Trace> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let nx = u64::from(schema.perception_count());
        let pool: Vec<u32> = (0..4).map(|_| rng.random_range(0..nx) as u32).collect();
        let ny = schema.action_count() as u8;
        lengths
            .iter()
            .map(|&n| {
                let steps: Vec<(u32, u8)> = (0..n)
                    .map(|_| {
                        let x = if unknown && rng.random_range(0..10) == 0 {
                            schema.unknown().code()
                        } else {
                            pool[rng.random_range(0..pool.len())]
                        };
                        (x, rng.random_range(0..ny))
                    })
                    .collect();
                trace_in(schema, &steps)
            })
            .collect()
    }

    fn check_dist(d: &ActionDist, ny: usize, positive: bool) -> std::result::Result<(), String> {
        let sum: f64 = d[..ny].iter().sum();
        if (sum - 1.0).abs() > 1e-9 {
            return Err(format!("sums to {sum}: {d:?}"));
        }
        if d[ny..].iter().any(|&p| p != 0.0) {
            return Err(format!("non-zero past {ny} actions: {d:?}"));
        }
        if d[..ny]
            .iter()
            .any(|&p| p.is_nan() || p < 0.0 || (positive && p <= 0.0))
        {
            return Err(format!("a probability out of range: {d:?}"));
        }
        Ok(())
    }

    /// Every step's context distribution, the score against its steps, and the model file.
    fn check_model(
        model: &AnyModel,
        memory: MemoryModel,
        test: &[Trace],
        positive: bool,
    ) -> std::result::Result<(), String> {
        let policy = model.as_policy().ok_or("not a policy")?;
        let schema = policy.schema();
        let ny = schema.action_count();
        let memory = memory.for_schema(&schema).map_err(|e| e.to_string())?;
        let tab = Tabulated::new(policy);
        if tab.has_table() != (memory.context_bits() <= MAX_TABLE_BITS) {
            return Err("table not sized by the memory's coding".into());
        }
        for t in test {
            let mut w = memory.window();
            for o in &t.observations {
                w.push_perception(o.perception);
                let c = memory.context(&w);
                let d = policy.distribution(c);
                check_dist(&d, ny, positive)?;
                if tab.distribution(c) != d {
                    return Err("the tabulated policy differs".into());
                }
                w.push_action(o.action);
            }
            let sm = model.as_sequence_model().ok_or("not a sequence model")?;
            let s = sm.score(t);
            let steps: f64 = sm.step_log_probs(t).iter().sum();
            if !s.log_prob.is_finite() || (s.log_prob - steps).abs() > 1e-9 * (1.0 + steps.abs()) {
                return Err(format!("score {} vs steps {steps}", s.log_prob));
            }
        }
        let json = model.to_json().map_err(|e| e.to_string())?;
        let text = String::from_utf8(json.clone()).map_err(|e| e.to_string())?;
        let back = AnyModel::from_json(&text, "m.json").map_err(|e| e.to_string())?;
        if back.to_json().map_err(|e| e.to_string())? != json {
            return Err("the model file does not round-trip byte for byte".into());
        }
        let (a, b) = (
            model.as_sequence_model().unwrap(),
            back.as_sequence_model().unwrap(),
        );
        for t in test {
            if a.score(t) != b.score(t) {
                return Err("the loaded model scores differently".into());
            }
        }
        Ok(())
    }

    fn schemas() -> impl Strategy<Value = (Vec<usize>, usize)> {
        (prop::collection::vec(2usize..=6, 1..=12), 2usize..=9)
    }

    fn schema_memories() -> impl Strategy<Value = MemoryModel> {
        prop::sample::select(vec![
            MemoryModel::MODEL1,
            MemoryModel::MODEL2,
            MemoryModel::MODEL3,
            MemoryModel::new(3, 2).unwrap(),
        ])
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn counting_learners_on_random_schemas(
            (values, actions) in schemas(),
            memory in schema_memories(),
            seed in 0u64..1000,
        ) {
            let schema = schema_of(&values, actions);
            // Past 128 bits a memory does not pack: the error says so, and there is nothing to test.
            prop_assume!(memory.for_schema(&schema).is_ok());
            let train_ts = random_traces(&schema, seed, &[300, 7, 1], false);
            let test_ts = random_traces(&schema, seed + 1, &[60, 2], true);
            let mut settings = LearnerSettings::default();
            for reading in PfaReading::ALL {
                settings = settings
                    .with(PfaPolicyParams { reading, ..PfaPolicyParams::default() })
                    .unwrap();
                let m = train(LearnerKind::Pfa, &settings, memory, Encoding::OneHot, &train_ts, "p")
                    .unwrap();
                let positive = reading != PfaReading::Argmax;
                check_model(&m, memory, &test_ts, positive).map_err(TestCaseError::fail)?;
            }
            for smoothing in Smoothing::ALL {
                let t = TransducerParams::new(memory)
                    .with_smoothing(smoothing)
                    .fit(&train_ts, "t")
                    .unwrap();
                check_model(&AnyModel::from(t), memory, &test_ts, true)
                    .map_err(TestCaseError::fail)?;
            }
        }

        #[test]
        fn pfa_scores_are_the_smoothed_counts_on_random_schemas(
            (values, actions) in schemas(),
            memory in schema_memories(),
            seed in 0u64..1000,
        ) {
            let schema = schema_of(&values, actions);
            prop_assume!(memory.for_schema(&schema).is_ok());
            let train_ts = random_traces(&schema, seed, &[200, 3], false);
            let test_ts = random_traces(&schema, seed + 7, &[40], true);
            let pfa = PfaParams::new(memory).fit(&train_ts, "p").unwrap();
            let m = memory.for_schema(&schema).unwrap();
            // Per step, through the public iota and phi (the dense and the sparse walks alike).
            for t in train_ts.iter().chain(&test_ts) {
                let o = &t.observations;
                let mut w = m.window();
                let mut want = 0.0;
                for i in 0..o.len() {
                    w.push_perception(o[i].perception);
                    let c = m.context(&w);
                    if i == m.first_complete_step() {
                        want += pfa.iota(c).ln();
                    }
                    if i >= m.first_complete_step() && i + 1 < o.len() {
                        want += pfa.phi(c, o[i].action, o[i + 1].perception).ln();
                    }
                    w.push_action(o[i].action);
                }
                let got = pfa.score(t).log_prob;
                prop_assert!((got - want).abs() < 1e-9 * (1.0 + want.abs()), "{} vs {}", got, want);
            }
            // The states listed are the contexts seen, with their counts.
            let total: u64 = pfa.states().map(|(_, r)| r.total()).sum();
            prop_assert_eq!(total, pfa.total_count());
            for (c, r) in pfa.states() {
                prop_assert!(m.is_complete(c));
                prop_assert_eq!(pfa.action_counts(c).1, r.total());
            }
        }
    }

    /// A 12-feature schema of 6 values each: 33 bits per perception, so Model 3 is 70 bits wide and
    /// its contexts are hashed (PFA) or keyed by `u128` (transducer), never refused.
    #[test]
    fn wide_memories_train_and_score() {
        let schema = schema_of(&[6; 12], 9);
        let m3 = MemoryModel::MODEL3.for_schema(&schema).unwrap();
        assert!(m3.is_hashed(), "{} bits", m3.context_bits());
        let train_ts = random_traces(&schema, 3, &[2000, 10], false);
        let test_ts = random_traces(&schema, 4, &[300], true);
        let pfa = PfaParams::new(MemoryModel::MODEL3)
            .fit(&train_ts, "p")
            .unwrap();
        let states: Vec<_> = pfa.states().collect();
        assert_eq!(states.len(), pfa.seen_states());
        let mut seen = std::collections::BTreeSet::new();
        for t in &train_ts {
            let mut w = m3.window();
            for (i, o) in t.observations.iter().enumerate() {
                w.push_perception(o.perception);
                if i >= m3.first_complete_step() {
                    seen.insert(m3.context(&w));
                }
                w.push_action(o.action);
            }
        }
        // The states are the full contexts (not their 64-bit keys), in order.
        assert_eq!(
            states.iter().map(|s| s.0).collect::<Vec<_>>(),
            seen.into_iter().collect::<Vec<_>>()
        );
        for (c, r) in &states {
            assert_eq!(pfa.action_counts(*c), (r.actions, r.total()));
        }
        let settings = LearnerSettings::default();
        for kind in [LearnerKind::Pfa, LearnerKind::Transducer] {
            let m = train(
                kind,
                &settings,
                MemoryModel::MODEL3,
                Encoding::OneHot,
                &train_ts,
                "w",
            )
            .unwrap();
            check_model(&m, MemoryModel::MODEL3, &test_ts, true).unwrap();
            // Trained contexts are known: the training traces score above an unrelated trace.
            let sm = m.as_sequence_model().unwrap();
            let own = sm.score(&train_ts[0]).log_prob / train_ts[0].len() as f64;
            let other = random_traces(&schema, 99, &[2000], false);
            let theirs = sm.score(&other[0]).log_prob / other[0].len() as f64;
            assert!(own > theirs, "{kind}: {own} vs {theirs}");
        }
    }
}
