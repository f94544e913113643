//! Train and score throughput of the automata (PFA and transducer) for the thesis's three memory
//! models on a 1M-observation rnd_crash trace, and the memory of a (6,5) PFA on 10M observations.

use criterion::{Criterion, Throughput};
use lfo::agents::{MemoryModel, StrategyKind};
use lfo::learn::{Learner, PfaParams, SequenceModel, TransducerParams};
use lfo::trace::{Trace, record};
use lfo::world::training_maps;
use std::hint::black_box;
use std::time::Instant;

const STEPS: usize = 1_000_000;

fn trace_1m() -> Trace {
    let maps = training_maps();
    record(
        &maps[1],
        &mut StrategyKind::RND_CRASH.build(1),
        None,
        STEPS,
        7,
    )
    .expect("record")
}

fn throughput(c: &mut Criterion) {
    let trace = trace_1m();
    let traces = std::slice::from_ref(&trace);
    let mut g = c.benchmark_group("automata");
    g.throughput(Throughput::Elements(STEPS as u64));
    g.sample_size(10);
    for memory in MemoryModel::THESIS {
        let pfa = PfaParams::new(memory);
        let tr = TransducerParams::new(memory);
        g.bench_function(format!("pfa_train_{memory}"), |b| {
            b.iter(|| pfa.fit(black_box(traces), "rnd_crash").unwrap())
        });
        let model = pfa.fit(traces, "rnd_crash").unwrap();
        g.bench_function(format!("pfa_score_{memory}"), |b| {
            b.iter(|| model.score(black_box(&trace)))
        });
        g.bench_function(format!("transducer_train_{memory}"), |b| {
            b.iter(|| tr.fit(black_box(traces), "rnd_crash").unwrap())
        });
        let model = tr.fit(traces, "rnd_crash").unwrap();
        g.bench_function(format!("transducer_score_{memory}"), |b| {
            b.iter(|| model.score(black_box(&trace)))
        });
    }
    g.finish();
}

/// Ten 1M-observation episodes, strategies and maps taking turns, into a (6,5) PFA, once.
fn big_memory() {
    let maps = training_maps();
    let traces: Vec<Trace> = (0..10)
        .map(|i| {
            let kind = StrategyKind::thesis()[i % StrategyKind::thesis().len()];
            let map = &maps[i % maps.len()];
            record(map, &mut kind.build(i as u64), None, STEPS, 100 + i as u64).expect("record")
        })
        .collect();
    let memory = MemoryModel::new(6, 5).expect("memory");
    let start = Instant::now();
    let pfa = PfaParams::new(memory).fit(&traces, "mixed").expect("fit");
    let train = start.elapsed();
    let start = Instant::now();
    let mut lp = 0.0;
    for t in &traces {
        lp += pfa.score(t).log_prob;
    }
    let score = start.elapsed();
    println!(
        "pfa (6,5) on 10M observations: {} states, heap_bytes {} ({:.1} MiB); train {:.2} s, \
         score {:.2} s (log-prob {lp:.0})",
        pfa.seen_states(),
        pfa.heap_bytes(),
        pfa.heap_bytes() as f64 / (1024.0 * 1024.0),
        train.as_secs_f64(),
        score.as_secs_f64(),
    );
    let tr = TransducerParams::new(memory)
        .fit(&traces, "mixed")
        .expect("fit");
    println!(
        "transducer (6,5) on 10M observations: heap_bytes {} ({:.1} MiB)",
        tr.heap_bytes(),
        tr.heap_bytes() as f64 / (1024.0 * 1024.0)
    );
}

/// The worst case for the sparse store: 10M observations drawn uniformly at random (perception and
/// action), so nearly every (6,5) context and transition is new. Prints the model's estimate and the
/// process's peak resident memory.
fn worst_case_memory() {
    use lfo::trace::Observation;
    use lfo::world::{Action, Perception};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let traces: Vec<Trace> = (0..10)
        .map(|_| Trace {
            observations: (0..STEPS)
                .map(|_| {
                    let r = rng.next_u32();
                    Observation::new(
                        Perception::from_code((r & 15) as u8).expect("4 bits"),
                        Action::GRID[((r >> 4) % 5) as usize],
                    )
                })
                .collect(),
            ..Trace::default()
        })
        .collect();
    let memory = MemoryModel::new(6, 5).expect("memory");
    let n = (10 * STEPS) as f64;
    reset_peak_rss();
    let start = Instant::now();
    let pfa = PfaParams::new(memory).fit(&traces, "uniform").expect("fit");
    let train = start.elapsed();
    let start = Instant::now();
    let lp: f64 = traces.iter().map(|t| pfa.score(t).log_prob).sum();
    let score = start.elapsed();
    println!(
        "pfa (6,5) on 10M uniformly random observations: {} states, heap_bytes {:.1} MiB, \
         train {:.2} s ({:.1} M obs/s), score {:.2} s ({:.1} M obs/s, log-prob {lp:.0}), \
         peak RSS since the traces were built {}",
        pfa.seen_states(),
        pfa.heap_bytes() as f64 / (1024.0 * 1024.0),
        train.as_secs_f64(),
        n / train.as_secs_f64() / 1e6,
        score.as_secs_f64(),
        n / score.as_secs_f64() / 1e6,
        peak_rss()
    );
    drop(pfa);
    reset_peak_rss();
    let start = Instant::now();
    let tr = TransducerParams::new(memory)
        .fit(&traces, "uniform")
        .expect("fit");
    let train = start.elapsed();
    let start = Instant::now();
    let lp: f64 = traces.iter().map(|t| tr.score(t).log_prob).sum();
    let score = start.elapsed();
    println!(
        "transducer (6,5) on the same: heap_bytes {:.1} MiB, train {:.2} s ({:.1} M obs/s), \
         score {:.2} s ({:.1} M obs/s, log-prob {lp:.0}), peak RSS {}",
        tr.heap_bytes() as f64 / (1024.0 * 1024.0),
        train.as_secs_f64(),
        n / train.as_secs_f64() / 1e6,
        score.as_secs_f64(),
        n / score.as_secs_f64() / 1e6,
        peak_rss()
    );
}

/// Resets `VmHWM` to the current resident size (Linux `clear_refs` 5), so that each model's peak
/// is its own (the 20 MB of traces stay resident and are included).
fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// `VmHWM` of /proc/self/status (Linux), or "unknown".
fn peak_rss() -> String {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM"))
                .map(|l| l.split_whitespace().skip(1).collect::<Vec<_>>().join(" "))
        })
        .unwrap_or_else(|| "unknown".into())
}

fn main() {
    big_memory();
    worst_case_memory();
    let mut c = Criterion::default().configure_from_args();
    throughput(&mut c);
    c.final_summary();
}
