//! The IOHMM's hot loops: one EM iteration over a strategy's 9000 training observations at K = 8
//! (the target: under 1 ms), and forward scoring at K = 8 (at least 20 million
//! observations per second on one core); and, printed once, the whole training (K selected over
//! 1..8 with restarts) of each thesis strategy.

use criterion::{Criterion, Throughput};
use lfo::agents::{MemoryModel, StrategyKind};
use lfo::learn::automata::iohmm::{
    EmData, Guess, Iohmm, IohmmParams, Workspace, em_iteration, guess,
};
use lfo::trace::{Trace, record, training_traces};
use lfo::world::training_maps;
use std::hint::black_box;
use std::time::Instant;

const STATES: usize = 8;
const SCORED: usize = 1_000_000;

fn training_set(kind: StrategyKind) -> Vec<Trace> {
    training_traces(kind, &training_maps(), 1500, 2015).expect("training traces")
}

/// The K = 8 model of a strategy's training set, a few EM iterations in (as EM runs), its data,
/// and a 1M-observation trace of the same strategy to score.
fn setup() -> (Iohmm, EmData, Trace) {
    let kind = StrategyKind::RND_ZIGZAG;
    let traces = training_set(kind);
    let data = EmData::new(&traces).expect("one schema");
    let params = IohmmParams::default();
    let states = guess::assignment(&data, STATES, Guess::Runs);
    let start = guess::from_assignment(
        kind.name(),
        MemoryModel::MODEL3,
        &data,
        STATES,
        &states,
        params.priors(),
    );
    let model = params.run_em(start, &data).0;
    let maps = training_maps();
    let long = record(&maps[3], &mut kind.build(5), None, SCORED, 9).expect("record");
    (model, data, long)
}

fn hot_loops(c: &mut Criterion) {
    let (model, data, long) = setup();
    let params = IohmmParams::default();
    let mut g = c.benchmark_group("iohmm");
    g.throughput(Throughput::Elements(data.observations() as u64));
    let mut ws = Workspace::default();
    g.bench_function("em_iteration_k8_9000", |b| {
        b.iter(|| em_iteration(black_box(&model), &data, params.priors(), &mut ws))
    });
    g.throughput(Throughput::Elements(SCORED as u64));
    g.bench_function("forward_score_k8_1m", |b| {
        b.iter(|| model.log_likelihood(black_box(&long).observations.iter().map(|o| o.code(5))))
    });
    // Each step's log-likelihood, as online recognition and segmentation read it.
    g.bench_function("step_log_likelihoods_k8_1m", |b| {
        b.iter(|| {
            model.step_log_likelihoods(black_box(&long).observations.iter().map(|o| o.code(5)))
        })
    });
    g.finish();
}

/// This process's CPU time in seconds, all threads (`/proc/self/stat` utime + stime, in the usual
/// 100 ticks per second).
fn process_cpu_secs() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = s.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: u64 = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

/// The learner as the reproduction runs it, per thesis strategy, once (wall clock, all cores).
fn training_times() {
    let params = IohmmParams::default().with_run(MemoryModel::MODEL3, 0);
    let cpu0 = process_cpu_secs();
    let mut total = 0.0;
    for &kind in &StrategyKind::all()[..6] {
        let traces = training_set(kind);
        let start = Instant::now();
        let m = params.train(&traces, kind.name()).expect("train");
        let secs = start.elapsed().as_secs_f64();
        total += secs;
        println!(
            "iohmm train {:<10} K = {} ({:.1} ms); held-out ln-lik/obs by K: {:?}",
            kind.name(),
            m.states(),
            secs * 1e3,
            m.held_out()
                .iter()
                .map(|v| (v * 1e4).round() / 1e4)
                .collect::<Vec<_>>()
        );
    }
    let cpu = process_cpu_secs().zip(cpu0).map(|(b, a)| b - a);
    println!(
        "iohmm train, six strategies, one memory model: {:.1} ms wall, {:.2} s CPU",
        total * 1e3,
        cpu.unwrap_or(f64::NAN)
    );
}

/// This thread's CPU time in nanoseconds (Linux `/proc/thread-self/schedstat`, first field).
fn thread_cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

/// The hot loops timed in this thread's CPU time, which other processes on a busy machine do not
/// inflate as they do criterion's wall clock.
fn cpu_times() {
    let (model, data, long) = setup();
    let params = IohmmParams::default();
    let mut ws = Workspace::default();
    let (Some(t0), n) = (thread_cpu_ns(), 300) else {
        println!("no /proc/thread-self/schedstat: CPU times skipped");
        return;
    };
    for _ in 0..n {
        black_box(em_iteration(
            black_box(&model),
            &data,
            params.priors(),
            &mut ws,
        ));
    }
    let t1 = thread_cpu_ns().unwrap_or(t0);
    let mut lp = 0.0;
    let reps = 20;
    for _ in 0..reps {
        lp += model.log_likelihood(black_box(&long).observations.iter().map(|o| o.code(5)));
    }
    let t2 = thread_cpu_ns().unwrap_or(t1);
    println!(
        "iohmm CPU time: EM iteration, K = 8, {} observations: {:.3} ms; forward score, K = 8: \
         {:.1} M observations/s (ln-lik {:.0})",
        data.observations(),
        (t1 - t0) as f64 / n as f64 / 1e6,
        (reps * SCORED) as f64 / ((t2 - t1) as f64 / 1e9) / 1e6,
        lp / reps as f64
    );
}

fn main() {
    training_times();
    cpu_times();
    let mut c = Criterion::default().configure_from_args();
    hot_loops(&mut c);
    c.final_summary();
}
