//! Trace file speed: writing and reading a 1,000,000-row trace with positions and labels.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lfo::agents::StrategyKind;
use lfo::trace::{TraceReader, record, write_traces_to};
use lfo::world::training_maps;
use std::hint::black_box;

const ROWS: usize = 1_000_000;

fn trace_csv(c: &mut Criterion) {
    let map = &training_maps()[0];
    let mut agent = StrategyKind::RND_WALK.build(0);
    let trace = record(map, &mut agent, None, ROWS, 7).unwrap();
    let mut text = Vec::new();
    write_traces_to(&mut text, std::slice::from_ref(&trace)).unwrap();

    let mut group = c.benchmark_group("trace_csv");
    group.throughput(Throughput::Elements(ROWS as u64));
    group.sample_size(10);
    group.bench_function("write_1m_rows", |b| {
        let mut out = Vec::with_capacity(text.len());
        b.iter(|| {
            out.clear();
            write_traces_to(&mut out, std::slice::from_ref(&trace)).unwrap();
            black_box(out.len())
        })
    });
    group.bench_function("read_1m_rows", |b| {
        b.iter(|| {
            let reader = TraceReader::new(text.as_slice(), "<bench>", None).unwrap();
            let traces: Vec<_> = reader.collect::<lfo::Result<_>>().unwrap();
            black_box(traces.len())
        })
    });
    group.bench_function("read_1m_rows_checked_against_map", |b| {
        b.iter(|| {
            let reader = TraceReader::new(text.as_slice(), "<bench>", Some(map)).unwrap();
            let traces: Vec<_> = reader.collect::<lfo::Result<_>>().unwrap();
            black_box(traces.len())
        })
    });
    group.finish();
}

criterion_group!(benches, trace_csv);
criterion_main!(benches);
