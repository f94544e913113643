//! The five classifiers on thesis-sized data: one strategy on the six training maps, 1500 steps
//! each (9000 rows), Model 3, one-hot features. `fit_predict/*` trains and then predicts the
//! action of every one of the 9000 steps; `dt_distribution` measures a cloned agent's inner loop.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lfo::agents::{Context, ContextWindow, MemoryModel, Policy, StrategyKind, argmax};
use lfo::learn::{
    DecisionTreeParams, KnnParams, Learner, NaiveBayesParams, PnnParams, RpropParams,
};
use lfo::trace::{Trace, record};
use lfo::world::training_maps;
use std::hint::black_box;

fn thesis_traces() -> Vec<Trace> {
    // rnd_walk meets the most distinct contexts on the training maps (25 for Model 3).
    let kind = StrategyKind::RND_WALK;
    training_maps()
        .iter()
        .enumerate()
        .map(|(i, map)| {
            let seed = i as u64;
            record(map, &mut kind.build(seed), None, 1500, seed).expect("record")
        })
        .collect()
}

fn contexts(traces: &[Trace], memory: MemoryModel) -> Vec<Context> {
    let mut out = Vec::new();
    for t in traces {
        let mut w = ContextWindow::new();
        for o in &t.observations {
            w.push_perception(o.perception);
            out.push(memory.context(&w));
            w.push_action(o.action);
        }
    }
    out
}

fn predict_all<P: Policy>(model: &P, ctxs: &[Context]) -> usize {
    ctxs.iter()
        .map(|&c| argmax(&model.distribution(c)).code() as usize)
        .sum()
}

fn bench<L: Learner<Model: Policy>>(
    c: &mut Criterion,
    name: &str,
    learner: L,
    traces: &[Trace],
    ctxs: &[Context],
) {
    c.bench_function(&format!("fit_predict/{name}"), |b| {
        b.iter(|| {
            let model = learner.fit(black_box(traces), name).expect("fit");
            black_box(predict_all(&model, ctxs))
        })
    });
}

fn classifiers(c: &mut Criterion) {
    let memory = MemoryModel::MODEL3;
    let traces = thesis_traces();
    let ctxs = contexts(&traces, memory);
    assert_eq!(ctxs.len(), 9000);
    bench(c, "dt", DecisionTreeParams::new(memory), &traces, &ctxs);
    bench(c, "knn", KnnParams::new(memory), &traces, &ctxs);
    bench(c, "nb", NaiveBayesParams::new(memory), &traces, &ctxs);
    bench(c, "pnn", PnnParams::new(memory), &traces, &ctxs);
    bench(c, "rprop", RpropParams::new(memory), &traces, &ctxs);

    let dt = DecisionTreeParams::new(memory)
        .fit(&traces, "dt")
        .expect("fit");
    let mut group = c.benchmark_group("dt_distribution");
    group.throughput(Throughput::Elements(ctxs.len() as u64));
    group.bench_function("9000_contexts", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for &ctx in &ctxs {
                s += dt.distribution(black_box(ctx))[0];
            }
            black_box(s)
        })
    });
    group.bench_function("9000_contexts_untabled", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for &ctx in &ctxs {
                s += dt.compute(black_box(ctx))[0];
            }
            black_box(s)
        })
    });
    group.finish();
}

criterion_group!(benches, classifiers);
criterion_main!(benches);
