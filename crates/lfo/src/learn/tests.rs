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
    let models: Vec<M> = StrategyKind::all()
        .iter()
        .map(|k| {
            let tr = record(map, &mut k.build(1), None, 20_000, 11).unwrap();
            fit(&[tr], k.name())
        })
        .collect();
    let mut wrong = Vec::new();
    for k in StrategyKind::all().iter().filter(|k| k.is_stochastic()) {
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
        (MemoryModel::new(2, 18).unwrap(), 2),
        (MemoryModel::new(4, 0).unwrap(), 16),
        (MemoryModel::MODEL3, 16),
    ] {
        let train = random_traces(u64::from(perceptions), &[3000, 17, 1], perceptions);
        let test = random_traces(99, &[400, 33], (perceptions + 1).min(16));
        let t = TransducerParams::new(memory).fit(&train, "t").unwrap();
        let chain = backoff_chain(memory);
        let mut levels: Vec<HashMap<u64, [u64; 5]>> = vec![HashMap::new(); chain.len()];
        let mut unigram = [0u64; 5];
        for tr in &train {
            for (ctx, o) in contexts(memory, tr).into_iter().zip(&tr.observations) {
                let y = o.action.index();
                unigram[y] += 1;
                for (l, &short) in chain.iter().enumerate() {
                    levels[l]
                        .entry(memory.shorten(ctx, short).0 as u64)
                        .or_default()[y] += 1;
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
                    let row = levels[l]
                        .get(&(short.0 as u64))
                        .copied()
                        .unwrap_or_default();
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
