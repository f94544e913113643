//! Simulation speed: steps per second for every strategy, trace kept in memory.
//! Target (issue 2): at least 50 million steps per second on one core.
//!
//! Every registered strategy is measured boxed, as the experiments run it (`<name>_boxed`); the
//! thesis's six also as their concrete rule types (`<name>`), the simulator's fastest path.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use lfo::agents::{Crash, RndCrash, RndWalk, Rule, RuleAgent, StrategyKind, Walk, ZigZag};
use lfo::trace::record;
use lfo::world::{Map, RandomMapParams};
use std::hint::black_box;

const STEPS: usize = 1_000_000;

fn bench_rule<R: Rule>(c: &mut Criterion, map: &Map, kind: StrategyKind, rule: R) {
    let mut group = c.benchmark_group("simulate");
    group.throughput(Throughput::Elements(STEPS as u64));
    let mut agent = RuleAgent::new(kind.name(), kind.is_stochastic(), rule, 0);
    group.bench_function(kind.name(), |b| {
        b.iter(|| black_box(record(map, &mut agent, None, STEPS, 7).unwrap()))
    });
    group.finish();
}

fn simulate(c: &mut Criterion) {
    let map = RandomMapParams {
        rects: 4,
        ..RandomMapParams::default()
    }
    .generate(1)
    .unwrap();
    bench_rule(c, &map, StrategyKind::WALK, Walk);
    bench_rule(c, &map, StrategyKind::RND_WALK, RndWalk);
    bench_rule(c, &map, StrategyKind::CRASH, Crash::default());
    bench_rule(c, &map, StrategyKind::RND_CRASH, RndCrash::default());
    bench_rule(c, &map, StrategyKind::ZIGZAG, ZigZag::new(false));
    bench_rule(c, &map, StrategyKind::RND_ZIGZAG, ZigZag::new(true));

    let mut group = c.benchmark_group("simulate");
    group.throughput(Throughput::Elements(STEPS as u64));
    for &kind in StrategyKind::all() {
        let mut boxed = kind.build(0);
        group.bench_function(format!("{}_boxed", kind.name()), |b| {
            b.iter(|| black_box(record(&map, &mut boxed, None, STEPS, 7).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, simulate);
criterion_main!(benches);
