//! Continuous-world simulation speed: steps per second for every continuous strategy with the
//! default sensor (`bump,rays`: three bumpers and five rays), trace kept in memory.
//! Target (issue 12): at least 5 million steps per second on one core with 5 rays.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lfo::agents::plane::PlaneStrategyKind;
use lfo::trace::{PlaneSensing, record_plane};
use lfo::world::RandomMapParams;
use lfo::world::plane::{Plane, PlaneActions, PlaneSettings};
use std::hint::black_box;

const STEPS: usize = 1_000_000;

fn simulate(c: &mut Criterion) {
    let map = RandomMapParams {
        rects: 4,
        ..RandomMapParams::default()
    }
    .generate(1)
    .unwrap();
    let plane = Plane::new(&map, PlaneSettings::default()).unwrap();
    let sensing = PlaneSensing::default();
    let schema = sensing.records.schema(plane.actions()).unwrap();
    let mut group = c.benchmark_group("plane");
    group.throughput(Throughput::Elements(STEPS as u64));
    for &kind in PlaneStrategyKind::all() {
        let mut agent = kind.build_for(&schema, 0).unwrap();
        group.bench_function(kind.name(), |b| {
            b.iter(|| {
                black_box(record_plane(&plane, &mut agent, &sensing, None, STEPS, 7).unwrap())
            })
        });
    }
    // Where the time goes: the same runs recording the bumpers only (no ray cast), and the
    // motion rule alone (forward and a turn, no sensor, no agent).
    let bump_only = PlaneSensing {
        records: "bump".parse().unwrap(),
        ..PlaneSensing::default()
    };
    for &kind in &PlaneStrategyKind::all()[..2] {
        let mut agent = kind.build_for(&schema, 0).unwrap();
        group.bench_function(format!("{}_bump_only_recorded", kind.name()), |b| {
            b.iter(|| {
                black_box(record_plane(&plane, &mut agent, &bump_only, None, STEPS, 7).unwrap())
            })
        });
    }
    let turn = plane.actions().right(90).unwrap();
    group.bench_function("motion_only", |b| {
        b.iter(|| {
            let mut pose = plane.start().unwrap();
            for _ in 0..STEPS {
                let m = plane.apply(pose, PlaneActions::FORWARD);
                pose = if m.bump.any() {
                    plane.apply(m.pose, turn).pose
                } else {
                    m.pose
                };
            }
            black_box(pose)
        })
    });
    group.finish();
}

criterion_group!(benches, simulate);
criterion_main!(benches);
