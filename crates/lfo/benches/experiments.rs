//! The thesis's experiments end to end, on the default protocol (6 training maps, 3 + 100 random
//! maps, 1500 observations per trace). Targets: recognition (training, both testing groups, all three
//! models) under 3 s on the 2-core machine.

use criterion::{Criterion, criterion_group, criterion_main};
use lfo::experiment::{AutomatonKind, Group, Protocol, RecognitionSettings, run_recognition};
use std::hint::black_box;

fn recognition(c: &mut Criterion) {
    let mut g = c.benchmark_group("experiment");
    g.sample_size(10);
    let protocol = Protocol::default();
    // The thesis's experiment: its PFA, Models 1-3, data generation included.
    let thesis = RecognitionSettings {
        kinds: vec![AutomatonKind::Pfa],
        thesis_compatible: false,
        ..RecognitionSettings::default()
    };
    for (name, settings) in [
        ("recognition_pfa", thesis),
        ("recognition_all", RecognitionSettings::default()),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let training = protocol.training_set().unwrap();
                let m1 = protocol.test_maps(Group::One).unwrap();
                let m2 = protocol.test_maps(Group::Two).unwrap();
                let g1 = protocol.test_traces(Group::One, &m1).unwrap();
                let g2 = protocol.test_traces(Group::Two, &m2).unwrap();
                black_box(run_recognition(&settings, &training, &g1, &g2, protocol.steps).unwrap())
            })
        });
    }
    g.finish();
}

criterion_group!(benches, recognition);
criterion_main!(benches);
