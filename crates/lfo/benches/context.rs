//! The context learner (`ctx`): training on a strategy's 9000 observations (the thesis's six
//! training maps x 1500) and scoring throughput, at Model 3, and the beyond section's workload (its
//! twelve strategies' models at `k4j2`, each scoring every 1500-step trace of ten new maps, as
//! recognition does). Before the timings it prints the
//! figures issue 10 asks for, on the default protocol (seed 2015): recognition of the six strategies
//! on Testing Group 2 (100 fresh random maps) by `ctx` and by the transducer at Model 3, the shape
//! `ctx` chose per strategy, and cloning predictive accuracy per strategy against the oracle (the
//! true strategy following the trace), on Testing Group 1 as the cloning experiment measures it and
//! on Group 2.

use criterion::{Criterion, Throughput};
use lfo::agents::{Behaviour, MemoryModel, StrategyKind};
use lfo::eval::predictive_accuracy;
use lfo::experiment::{Protocol, TestTrace};
use lfo::learn::{CtxModel, CtxParams, Learner, SequenceModel, TransducerParams};
use lfo::trace::{Trace, record};
use lfo::world::{RandomMapParams, training_maps};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

/// The share of each strategy's test traces that the models name correctly (a tie is a miss).
fn recognition(
    models: &[&dyn SequenceModel],
    tests: &[TestTrace],
    kinds: &[StrategyKind],
) -> Vec<f64> {
    kinds
        .iter()
        .enumerate()
        .map(|(truth, &k)| {
            let mine: Vec<&TestTrace> = tests.iter().filter(|t| t.strategy == k).collect();
            let hits = mine
                .iter()
                .filter(|t| {
                    let ll: Vec<f64> = models.iter().map(|m| m.score(&t.trace).log_prob).collect();
                    let best = ll.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    ll[truth] == best && ll.iter().filter(|&&v| v == best).count() == 1
                })
                .count();
            hits as f64 / mine.len() as f64
        })
        .collect()
}

/// Mean predictive accuracy (the expectation for a stochastic agent) over a strategy's traces.
fn accuracy<'a>(
    make: &dyn Fn(u64) -> Box<dyn lfo::agents::Strategy + 'a>,
    traces: &[&TestTrace],
) -> f64 {
    let total: f64 = traces
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let mut rng = ChaCha8Rng::seed_from_u64(i as u64);
            let a = predictive_accuracy(&mut *make(i as u64), &t.trace, &mut rng);
            a.expected_accuracy.unwrap_or(a.accuracy)
        })
        .sum();
    total / traces.len() as f64
}

fn row(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.2}"))
        .collect::<Vec<_>>()
        .join("  ")
}

fn figures() {
    let protocol = Protocol::default();
    let data = protocol.prepare().expect("protocol");
    let kinds: Vec<StrategyKind> = StrategyKind::all().iter().take(6).copied().collect();
    let m3 = MemoryModel::MODEL3;
    let train = |k: StrategyKind| -> &Vec<Trace> {
        &data
            .training
            .iter()
            .find(|(s, _)| *s == k)
            .expect("trained")
            .1
    };
    let ctx: Vec<CtxModel> = kinds
        .iter()
        .map(|&k| CtxParams::new(m3).fit(train(k), k.name()).expect("ctx"))
        .collect();
    let tr: Vec<_> = kinds
        .iter()
        .map(|&k| {
            TransducerParams::new(m3)
                .fit(train(k), k.name())
                .expect("transducer")
        })
        .collect();
    let ctx_refs: Vec<&dyn SequenceModel> = ctx.iter().map(|m| m as &dyn SequenceModel).collect();
    let tr_refs: Vec<&dyn SequenceModel> = tr.iter().map(|m| m as &dyn SequenceModel).collect();
    let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
    println!("strategies: {}", names.join(", "));
    for m in &ctx {
        println!(
            "ctx shape {:<11} {:<24} held-out ln-lik/obs {:.4}, deterministic {}",
            Behaviour::label(m),
            m.shape_text(),
            m.heldout().last().copied().unwrap_or(f64::NAN),
            m.is_deterministic()
        );
    }
    let rc = recognition(&ctx_refs, &data.group2, &kinds);
    let rt = recognition(&tr_refs, &data.group2, &kinds);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "recognition group 2, Model 3: ctx        mean {:.3}: {}",
        mean(&rc),
        row(&rc)
    );
    println!(
        "recognition group 2, Model 3: transducer mean {:.3}: {}",
        mean(&rt),
        row(&rt)
    );
    for (group, tests) in [("group 1", &data.group1), ("group 2", &data.group2)] {
        let (mut c, mut t, mut o) = (Vec::new(), Vec::new(), Vec::new());
        for (i, &k) in kinds.iter().enumerate() {
            let mine: Vec<&TestTrace> = tests.iter().filter(|x| x.strategy == k).collect();
            c.push(accuracy(&|s| ctx[i].agent(s), &mine));
            t.push(accuracy(&|s| tr[i].agent(s), &mine));
            o.push(accuracy(&|s| k.build(s), &mine));
        }
        println!(
            "cloning accuracy {group}: ctx        mean {:.3}: {}",
            mean(&c),
            row(&c)
        );
        println!(
            "cloning accuracy {group}: transducer mean {:.3}: {}",
            mean(&t),
            row(&t)
        );
        println!(
            "cloning accuracy {group}: oracle     mean {:.3}: {}",
            mean(&o),
            row(&o)
        );
    }
}

fn throughput(c: &mut Criterion) {
    let maps = training_maps();
    let mut g = c.benchmark_group("ctx");
    for kind in [StrategyKind::ZIGZAG, StrategyKind::RND_CRASH] {
        let traces: Vec<Trace> = maps
            .iter()
            .enumerate()
            .map(|(i, m)| {
                record(m, &mut kind.build(i as u64), None, 1500, i as u64).expect("record")
            })
            .collect();
        let p = CtxParams::new(MemoryModel::MODEL3);
        g.throughput(Throughput::Elements(9000));
        g.bench_function(format!("train_9000_{kind}"), |b| {
            b.iter(|| p.fit(black_box(&traces), "t").expect("fit"))
        });
        let model = p.fit(&traces, "t").expect("fit");
        let test = record(&maps[1], &mut kind.build(99), None, 100_000, 5).expect("record");
        g.throughput(Throughput::Elements(test.len() as u64));
        g.bench_function(format!("score_100k_{kind}"), |b| {
            b.iter(|| model.score(black_box(&test)))
        });
    }
    let memory = MemoryModel::new(4, 2).expect("k4j2");
    let models: Vec<CtxModel> = StrategyKind::all()
        .iter()
        .map(|&k| {
            let traces: Vec<Trace> = maps
                .iter()
                .enumerate()
                .map(|(i, m)| record(m, &mut k.build(i as u64), None, 1500, i as u64))
                .collect::<Result<_, _>>()
                .expect("record");
            CtxParams::new(memory).fit(&traces, k.name()).expect("fit")
        })
        .collect();
    let mut tests = Vec::new();
    for i in 0..10u64 {
        let map = RandomMapParams::default().generate(1000 + i).expect("map");
        for k in StrategyKind::all() {
            tests.push(record(&map, &mut k.build(i), None, 1500, i).expect("record"));
        }
    }
    let steps: usize = tests.iter().map(Trace::len).sum();
    g.throughput(Throughput::Elements((steps * models.len()) as u64));
    g.sample_size(10);
    g.bench_function("score_new_maps_12_models_k4j2", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for t in &tests {
                for m in &models {
                    total += m.score_and_steps(black_box(t)).0.log_prob;
                }
            }
            total
        })
    });
    g.finish();
}

fn main() {
    figures();
    let mut c = Criterion::default().configure_from_args();
    throughput(&mut c);
    c.final_summary();
}
