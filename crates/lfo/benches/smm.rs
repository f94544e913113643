//! Learning time of the stochastic Mealy machine: a strategy's training set (6 maps x 1500 = 9000
//! observations; target under 20 ms) and one 1M-observation trace (target under 1 s), and its
//! scoring throughput.

use criterion::{Criterion, Throughput};
use lfo::agents::{MemoryModel, StrategyKind};
use lfo::learn::{Learner, SequenceModel, SmmParams};
use lfo::trace::{Trace, record, training_traces};
use lfo::world::training_maps;
use std::hint::black_box;

fn learn(c: &mut Criterion) {
    let maps = training_maps();
    let params = SmmParams::new(MemoryModel::MODEL3);
    let mut g = c.benchmark_group("smm");
    g.sample_size(20);
    g.throughput(Throughput::Elements(9000));
    for kind in [
        StrategyKind::ZIGZAG,
        StrategyKind::RND_ZIGZAG,
        StrategyKind::CRASH,
        StrategyKind::RND_WALK,
    ] {
        let traces = training_traces(kind, &maps, 1500, 2015).expect("record");
        g.bench_function(format!("learn_9000_{}", kind.name()), |b| {
            b.iter(|| params.fit(black_box(&traces), kind.name()).unwrap())
        });
    }
    g.finish();

    let mut g = c.benchmark_group("smm_1m");
    g.sample_size(10);
    g.throughput(Throughput::Elements(1_000_000));
    for kind in [StrategyKind::RND_CRASH, StrategyKind::ZIGZAG] {
        let trace: Trace =
            record(&maps[1], &mut kind.build(1), None, 1_000_000, 7).expect("record");
        let traces = std::slice::from_ref(&trace);
        g.bench_function(format!("learn_1m_{}", kind.name()), |b| {
            b.iter(|| params.fit(black_box(traces), kind.name()).unwrap())
        });
        let model = params.fit(traces, kind.name()).unwrap();
        g.bench_function(format!("score_1m_{}", kind.name()), |b| {
            b.iter(|| model.score(black_box(&trace)))
        });
    }
    g.finish();
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    learn(&mut c);
    c.final_summary();
}
