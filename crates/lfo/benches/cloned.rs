//! Cloned-agent speed: `trace::record` of a `PolicyAgent` for 1M steps on a random map, for the pfa,
//! transducer and dt clones of Rnd Crash under Models 1-3, tabulated (`learn::Tabulated`, what the
//! experiment and the CLI run) and raw (the model answering every query itself). Then the whole
//! cloning experiment on the default protocol (data prepared outside the timing); with
//! `LFO_CLONING_TABLES=1` it first prints the tables, the study and the per-learner times.

use criterion::{Criterion, Throughput};
use lfo::agents::{Behaviour as _, MemoryModel, StrategyKind};
use lfo::experiment::{CloningSettings, Group, Protocol, run_cloning};
use lfo::learn::{Encoding, LearnerKind, LearnerSettings, fast_agent, train};
use lfo::report::Table;
use lfo::trace::record;
use lfo::world::{RandomMapParams, training_maps};
use std::hint::black_box;

const STEPS: usize = 1_000_000;

fn cloned(c: &mut Criterion) {
    let maps = training_maps();
    let traces: Vec<_> = maps
        .iter()
        .enumerate()
        .map(|(i, m)| {
            record(
                m,
                &mut StrategyKind::RND_CRASH.build(i as u64),
                None,
                1500,
                1,
            )
            .unwrap()
        })
        .collect();
    let map = RandomMapParams {
        obstacles: 300,
        rects: 4,
        connected: true,
        ..RandomMapParams::default()
    }
    .generate(11)
    .unwrap();
    let settings = LearnerSettings::default();
    let mut g = c.benchmark_group("cloned");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.sample_size(10);
    for memory in MemoryModel::THESIS {
        for kind in [LearnerKind::Pfa, LearnerKind::Transducer, LearnerKind::Dt] {
            let model = train(
                kind,
                &settings,
                memory,
                Encoding::OneHot,
                &traces,
                "rnd_crash",
            )
            .unwrap();
            let mut fast = fast_agent(&model, 3);
            g.bench_function(format!("{kind}_{memory}_tabulated"), |b| {
                b.iter(|| record(black_box(&map), &mut fast, None, STEPS, 3).unwrap())
            });
            let mut raw = model.agent(3);
            g.bench_function(format!("{kind}_{memory}_raw"), |b| {
                b.iter(|| record(black_box(&map), &mut raw, None, STEPS, 3).unwrap())
            });
        }
    }
    g.finish();
}

fn experiment(c: &mut Criterion) {
    let protocol = Protocol::default();
    let training = protocol.training_set().unwrap();
    let maps = protocol.test_maps(Group::One).unwrap();
    let group1 = protocol.test_traces(Group::One, &maps).unwrap();
    let settings = CloningSettings::default();
    if std::env::var_os("LFO_CLONING_TABLES").is_some() {
        let r = run_cloning(
            &lfo::experiment::Trained::default(),
            &settings,
            &protocol,
            &training,
            &maps,
            &group1,
        )
        .unwrap();
        for run in &r.report.runs {
            for (t, thesis, mad) in [
                (&run.accuracy, &run.thesis_accuracy, run.accuracy_mad),
                (
                    &run.mc_distance,
                    &run.thesis_mc_distance,
                    run.mc_distance_mad,
                ),
            ] {
                if let Some(t) = t.as_ref().map(Table::from) {
                    eprintln!("== {} (MAD vs thesis: {mad:?})\n{}", t.name, t.to_csv(3));
                    if let Some(th) = thesis.map(|th| Table::from(&th.matrix())) {
                        eprintln!("-- thesis {}\n{}", th.name, th.to_csv(3));
                    }
                }
            }
            if let Some(t) = run.expected_accuracy.as_ref().map(Table::from) {
                eprintln!("== {}\n{}", t.name, t.to_csv(3));
            }
        }
        let s = &r.report.study;
        eprintln!(
            "== study\n{}\n{}",
            Table::from(&s.pfa_reading).to_csv(4),
            Table::from(&s.encoding).to_csv(4)
        );
        eprintln!(
            "best reading {:?}, best encoding {:?}",
            s.best_reading, s.best_encoding
        );
        eprintln!(
            "total {:.3} s; per learner (summed over jobs): {:?}",
            r.timings.total_seconds, r.timings.per_learner
        );
    }
    let mut g = c.benchmark_group("cloning_experiment");
    g.sample_size(10);
    g.bench_function("default_protocol", |b| {
        b.iter(|| {
            run_cloning(
                &lfo::experiment::Trained::default(),
                &settings,
                &protocol,
                &training,
                &maps,
                &group1,
            )
            .unwrap()
        })
    });
    g.finish();
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    cloned(&mut c);
    experiment(&mut c);
    c.final_summary();
}
