//! The thesis's experiments end to end, on the default protocol (6 training maps, 3 + 100 random
//! maps, 1500 observations per trace). Targets: recognition (training, both testing groups, all three
//! models) under 3 s on the 2-core machine.

use criterion::{Criterion, criterion_group, criterion_main};
use lfo::experiment::{
    CloningSettings, Group, Protocol, RecognitionSettings, ReproduceConfig, Silent, reproduce,
    run_cloning, run_recognition,
};
use lfo::report::{reproduction_report, write_report, write_results};
use std::hint::black_box;

fn recognition(c: &mut Criterion) {
    let mut g = c.benchmark_group("experiment");
    g.sample_size(10);
    let protocol = Protocol::default();
    // The thesis's experiment: its PFA, Models 1-3, data generation included.
    let thesis = RecognitionSettings {
        kinds: vec![lfo::learn::LearnerKind::Pfa],
        thesis_compatible: false,
        ..RecognitionSettings::default()
    };
    for (name, settings) in [
        ("recognition_pfa", thesis),
        ("recognition_all", RecognitionSettings::default()),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let d = protocol.prepare().unwrap();
                black_box(
                    run_recognition(
                        &lfo::experiment::Trained::default(),
                        &settings,
                        &lfo::learn::LearnerSettings::default(),
                        &protocol,
                        &d.training,
                        &d.group1,
                        &d.group2,
                    )
                    .unwrap(),
                )
            })
        });
    }
    g.finish();
}

/// Target (issue 4): the whole cloning experiment (all learners, three models, both encodings) in
/// under 10 s.
fn cloning(c: &mut Criterion) {
    let mut g = c.benchmark_group("experiment");
    g.sample_size(10);
    let protocol = Protocol::default();
    g.bench_function("cloning", |b| {
        b.iter(|| {
            let training = protocol.training_set().unwrap();
            let m1 = protocol.test_maps(Group::One).unwrap();
            let g1 = protocol.test_traces(Group::One, &m1).unwrap();
            black_box(
                run_cloning(
                    &lfo::experiment::Trained::default(),
                    &CloningSettings::default(),
                    &protocol,
                    &training,
                    &m1,
                    &g1,
                )
                .unwrap(),
            )
        })
    });
    g.finish();
}

/// Target (issue 5): the default reproduction, report included, in under 15 s.
fn reproduction(c: &mut Criterion) {
    let mut g = c.benchmark_group("experiment");
    g.sample_size(10);
    let config = ReproduceConfig::default();
    let dir = tempfile::tempdir().unwrap();
    g.bench_function("reproduce_with_report", |b| {
        b.iter(|| {
            let (results, timings) = reproduce(&config, &Silent).unwrap();
            let report = reproduction_report(&results, Some(&timings)).unwrap();
            write_report(dir.path(), &report).unwrap();
            write_results(dir.path(), &results, &timings).unwrap();
        })
    });
    g.finish();
}

criterion_group!(benches, recognition, cloning, reproduction);
criterion_main!(benches);
