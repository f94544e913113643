//! Scoring Testing Group 2's worth of traces (600 of 1500 observations) against six transducers
//! (Model 3), one per thesis strategy: the library's in-process time, against which the Python
//! package's overhead is measured (`python/bench/score_overhead.py` builds the same traces and
//! models with the same seeds). Issue 13 asks Python to stay within 20% of it. `_dyn` scores
//! through [`lfo::learn::AnyModel`] as the CLI and the Python package do (a trait object per model).

use criterion::{Criterion, Throughput};
use lfo::agents::{MemoryModel, StrategyKind};
use lfo::learn::{Learner, SequenceModel, TransducerParams};
use lfo::trace::{Trace, record};
use lfo::world::training_maps;
use std::hint::black_box;

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let maps = training_maps();
    let thesis = StrategyKind::thesis();
    let params = TransducerParams::new(MemoryModel::MODEL3);
    let models: Vec<_> = thesis
        .iter()
        .map(|&k| {
            let training: Vec<Trace> = maps
                .iter()
                .enumerate()
                .map(|(j, m)| {
                    record(
                        m,
                        &mut k.build(1000 + j as u64),
                        None,
                        1500,
                        1000 + j as u64,
                    )
                    .unwrap()
                })
                .collect();
            params.fit(&training, k.name()).unwrap()
        })
        .collect();
    let traces: Vec<Trace> = (0..600u64)
        .map(|i| {
            let k = thesis[i as usize / 100];
            record(&maps[i as usize % 6], &mut k.build(i), None, 1500, i).unwrap()
        })
        .collect();
    let mut g = c.benchmark_group("scoring");
    g.throughput(Throughput::Elements((600 * 1500 * models.len()) as u64));
    let direct: Vec<&lfo::learn::Transducer> = models.iter().collect();
    g.bench_function("600_traces_6_transducers", |b| {
        b.iter(|| score_all(&direct, &traces))
    });
    let any: Vec<lfo::learn::AnyModel> = models.iter().cloned().map(Into::into).collect();
    let scorers: Vec<&dyn SequenceModel> =
        any.iter().map(|m| m.as_sequence_model().unwrap()).collect();
    g.bench_function("600_traces_6_transducers_dyn", |b| {
        b.iter(|| score_all(&scorers, &traces))
    });
    g.finish();
    c.final_summary();
}

/// The total log-likelihood of every trace under every model.
fn score_all<M: SequenceModel + ?Sized>(models: &[&M], traces: &[Trace]) -> f64 {
    let mut total = 0.0;
    for m in models {
        for t in traces {
            total += m.score(black_box(t)).log_prob;
        }
    }
    total
}
