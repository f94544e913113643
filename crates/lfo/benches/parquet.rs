//! Parquet trace files: read speed of a 10,000,000-row bits4 trace file with positions and labels
//! (the goal: at least 30 million rows a second on one core), and its size against the CSV
//! of the same traces (goal: at most a fifth). Both are printed before criterion's figures.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lfo::agents::StrategyKind;
use lfo::trace::{self, Trace, parquet, record};
use lfo::world::training_maps;
use std::hint::black_box;
use std::time::Instant;

const ROWS: usize = 10_000_000;
/// Rows of each trace: 40 traces, the six strategies over the training maps.
const TRACE_ROWS: usize = 250_000;

fn traces() -> Vec<Trace> {
    let maps = training_maps();
    let kinds = StrategyKind::thesis();
    (0..ROWS / TRACE_ROWS)
        .map(|i| {
            let map = &maps[i % maps.len()];
            let kind = kinds[i % kinds.len()];
            let t = record(map, &mut kind.build(0), None, TRACE_ROWS, i as u64).unwrap();
            t.labelled(Some(kind.name()), Some(map.name()), Some(&i.to_string()))
        })
        .collect()
}

fn read_all(path: &std::path::Path) -> usize {
    parquet::ParquetTraceReader::open(path)
        .unwrap()
        .map(|t| t.unwrap().len())
        .sum()
}

fn parquet_traces(c: &mut Criterion) {
    let traces = traces();
    let dir = tempfile::tempdir().unwrap();
    let (pq, csv) = (dir.path().join("t.parquet"), dir.path().join("t.csv"));
    let start = Instant::now();
    parquet::write_traces(&pq, &traces).unwrap();
    let write_s = start.elapsed().as_secs_f64();
    trace::write_traces(&csv, &traces).unwrap();
    drop(traces);
    let (pq_len, csv_len) = (
        std::fs::metadata(&pq).unwrap().len(),
        std::fs::metadata(&csv).unwrap().len(),
    );
    let start = Instant::now();
    assert_eq!(read_all(&pq), ROWS);
    let read_s = start.elapsed().as_secs_f64();
    println!(
        "parquet: {ROWS} rows, {pq_len} bytes = {:.3} of the CSV's {csv_len} bytes (goal <= 0.2); \
         written at {:.1} M rows/s, read at {:.1} M rows/s on one core (goal >= 30)",
        pq_len as f64 / csv_len as f64,
        ROWS as f64 / write_s / 1e6,
        ROWS as f64 / read_s / 1e6,
    );

    let mut group = c.benchmark_group("parquet");
    group.throughput(Throughput::Elements(ROWS as u64));
    group.sample_size(10);
    group.bench_function("read_10m_rows", |b| b.iter(|| black_box(read_all(&pq))));
    group.finish();
}

criterion_group!(benches, parquet_traces);
criterion_main!(benches);
