//! Segmentation throughput (issue 11 asks for at least 5 million observations per second per core
//! with 10 behaviours): the hidden Markov model alone (Viterbi and forward-backward, given each
//! behaviour's per-step log-probabilities), the same with a shortest segment, and the whole of
//! `segment` with ten `ctx` models scoring the trace first.

use criterion::{Criterion, Throughput};
use lfo::agents::{MemoryModel, Schedule, StrategyKind};
use lfo::eval::{SegmentSettings, segment, segment_emissions};
use lfo::learn::{CtxParams, Learner, SequenceModel};
use lfo::trace::{record, training_traces};
use lfo::world::{RandomMapParams, training_maps};
use std::hint::black_box;

const STEPS: usize = 100_000;

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let kinds: Vec<StrategyKind> = StrategyKind::all()
        .iter()
        .copied()
        .filter(|k| *k != StrategyKind::ROOMBA && *k != StrategyKind::DRIFT)
        .collect();
    assert_eq!(kinds.len(), 10);
    let parts: Vec<(StrategyKind, usize)> = (0..STEPS / 500)
        .map(|i| (kinds[(i * 3) % kinds.len()], 500))
        .collect();
    let schedule = Schedule::new(parts).unwrap();
    let map = RandomMapParams::default().generate(1).unwrap();
    let trace = record(&map, &mut schedule.agent(1), None, STEPS, 1).unwrap();
    let maps = training_maps();
    let params = CtxParams::new(MemoryModel::MODEL3);
    let models: Vec<_> = kinds
        .iter()
        .map(|&k| {
            let t = training_traces(k, &maps, 1500, 2015).unwrap();
            params.fit(&t, k.name()).unwrap()
        })
        .collect();
    let scorers: Vec<&dyn SequenceModel> = models.iter().map(|m| m as &dyn SequenceModel).collect();
    let labels: Vec<String> = scorers.iter().map(|m| m.label().to_owned()).collect();
    let log_probs: Vec<Vec<f64>> = scorers.iter().map(|m| m.step_log_probs(&trace)).collect();
    let settings = SegmentSettings::default();

    let mut g = c.benchmark_group("segment");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.bench_function("hmm_10_behaviours_100k", |b| {
        b.iter(|| black_box(segment_emissions(labels.clone(), &log_probs, 5, &settings).unwrap()))
    });
    // With a shortest segment of 200 steps: the bounded Viterbi beside the plain chain's passes.
    let bounded = SegmentSettings {
        min_length: 200,
        ..settings
    };
    g.bench_function("hmm_min_length_200_10_behaviours_100k", |b| {
        b.iter(|| black_box(segment_emissions(labels.clone(), &log_probs, 5, &bounded).unwrap()))
    });
    g.bench_function("ctx_scoring_and_hmm_10_behaviours_100k", |b| {
        b.iter(|| black_box(segment(&scorers, &trace, &settings).unwrap()))
    });
    // The same per observation on a tenth of the trace: its arrays (the emissions, the posterior,
    // the back-pointers; 18 bytes per step and behaviour) stay in the allocator's reused memory,
    // where the 100k trace's fresh pages cost page faults on every call.
    let short: Vec<Vec<f64>> = log_probs.iter().map(|r| r[..STEPS / 10].to_vec()).collect();
    g.throughput(Throughput::Elements(STEPS as u64 / 10));
    g.bench_function("hmm_10_behaviours_10k", |b| {
        b.iter(|| black_box(segment_emissions(labels.clone(), &short, 5, &settings).unwrap()))
    });
    g.finish();
    c.final_summary();
}
