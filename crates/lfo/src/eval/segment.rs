//! Segmentation: which of several known behaviours was active at each step of a trace.
//!
//! A hidden Markov model over the behaviour labels: at each step the agent keeps its behaviour with
//! probability `1 - switch` and moves to each other one with `switch / (K - 1)`; the emission of a
//! step under behaviour `k` is `k`'s probability of the observed step in its own context or state
//! (any [`SequenceModel`]'s [`step_log_probs`](SequenceModel::step_log_probs), or a true strategy
//! following the trace). Viterbi gives the segments, forward-backward each step's posterior. Both are
//! `O(T K)`: a switch goes to the other behaviours uniformly, so the best (or the total) over the
//! predecessors is the stay term against the best (or the sum) of the others, not a `K x K` product.
//!
//! Each emission is mixed with a uniform over the actions (weight `floor`): one step a deterministic
//! behaviour would never take then costs `ln(floor / |Y|)` instead of ruling the behaviour out for the
//! whole trace, which the true strategies need when a segment starts from another behaviour's state.
//!
//! With `min_length` above 1 the segments are the most likely labelling in which every segment
//! lasts at least that many steps (the last may be cut short by the trace's end): the chain of an
//! explicit-duration model whose segment keeps its behaviour for `min_length` steps and then ends
//! with probability `switch` at each step (a shifted geometric duration). Its Viterbi is `O(T K)`
//! too, in the log domain: a segment entering at `s` reaches its free part at `s + min_length - 1`
//! through its own emissions alone, a window sum of prefix sums. The posterior and each segment's
//! confidence stay the plain chain's marginals (a stated limit: the duration model's
//! forward-backward is not computed); a minimum no labelling can meet leaves the plain chain's
//! segments.
//!
//! A model that adapts to the trace it scores ([`SequenceModel::adapts`]: `ctx`'s prequential
//! score) is scored again in rounds, each time adapting only to the steps the last posterior gives
//! it (the expected counts of expectation-maximisation), until the segments stop changing: else it
//! learns the other behaviours' steps as its own (docs/experiments.md has the measurements). The
//! rounds settle at a fixed point, not at the best labelling: [`relabel`] then ascends the
//! labelling's own likelihood (each behaviour adapted to exactly its steps), relabelling whole
//! segments and finding the segments again, keeping each change that raises it.

use crate::error::{Error, Result};
use crate::learn::{FixedSteps, Reweighable, SequenceModel};
use crate::trace::Trace;
use serde::{Deserialize, Serialize};

mod relabel;

/// How the switch probability is set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Switch {
    /// A fixed per-step probability, in (0, 1).
    Fixed(f64),
    /// Learned from the trace by expectation-maximisation (Baum-Welch on the one parameter),
    /// starting from 0.001.
    Learned,
}

/// The settings of the segmentation model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentSettings {
    pub switch: Switch,
    /// The weight of the uniform over the actions mixed into each emission, in [0, 1).
    pub floor: f64,
    /// The most rounds in which a model that adapts to the trace is scored again on the steps the
    /// last posterior gives it, and then the most rounds of relabelling (0: one pass, every model
    /// adapting to every step).
    pub rounds: usize,
    /// The fewest steps a segment lasts (the last may be shorter, cut by the trace's end); 1 for
    /// no minimum.
    pub min_length: usize,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        SegmentSettings {
            switch: Switch::Fixed(0.001),
            floor: 0.01,
            rounds: ADAPT_ROUNDS,
            min_length: 1,
        }
    }
}

impl SegmentSettings {
    pub fn validate(&self) -> Result<()> {
        if let Switch::Fixed(s) = self.switch
            && !(s > 0.0 && s < 1.0)
        {
            return Err(Error::Invalid(format!(
                "segment switch: expected a probability in (0, 1), got {s}"
            )));
        }
        if !(self.floor >= 0.0 && self.floor < 1.0) {
            return Err(Error::Invalid(format!(
                "segment floor: expected a weight in [0, 1), got {}",
                self.floor
            )));
        }
        if self.min_length == 0 {
            return Err(Error::Invalid(
                "segment min_length: expected at least 1 step (1 for no minimum)".into(),
            ));
        }
        Ok(())
    }
}

/// Steps `start..end` (end exclusive) labelled `label`; `confidence` is the mean posterior of the
/// label over those steps (1 for a true segment).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    pub start: usize,
    pub end: usize,
    pub label: String,
    pub confidence: f64,
}

impl Segment {
    /// Steps `start..end` labelled `label`, of confidence 1 (a true segment, or a run of labels).
    pub fn new(start: usize, end: usize, label: impl Into<String>) -> Segment {
        Segment {
            start,
            end,
            label: label.into(),
            confidence: 1.0,
        }
    }
}

/// The answer of [`segment`].
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    /// The behaviours, in the order of the posterior's columns.
    pub labels: Vec<String>,
    /// The Viterbi path's runs, in order, covering the trace.
    pub segments: Vec<Segment>,
    /// `posterior[t * K + k]`: the probability that behaviour `k` was active at step `t`.
    pub posterior: Vec<f64>,
    /// The switch probability used (the learned one with [`Switch::Learned`]).
    pub switch: f64,
}

impl Segmentation {
    /// The posterior over the behaviours at step `t`.
    pub fn posterior_at(&self, t: usize) -> &[f64] {
        let k = self.labels.len();
        &self.posterior[t * k..(t + 1) * k]
    }

    /// The label index of every step (from the segments).
    pub fn path(&self) -> Vec<usize> {
        let mut out = Vec::new();
        for s in &self.segments {
            let k = self
                .labels
                .iter()
                .position(|l| *l == s.label)
                .expect("a segment's label is a behaviour");
            out.resize(s.end, k);
        }
        out
    }

    /// The answer as `lfo segment --json` prints it for `trace` (one object per episode):
    /// `segments`, `labels`, `posterior` (one row per step), `switch`, `observations`, `episode`,
    /// and when the trace has a `behaviour` column `truth`, `frame_accuracy` and `boundary_f1`
    /// (within [`BOUNDARY_TOLERANCE`] steps). The CLI and the Python package both print it.
    pub fn to_json(&self, trace: &Trace) -> serde_json::Value {
        use serde_json::json;
        let posterior: Vec<&[f64]> = (0..trace.len()).map(|t| self.posterior_at(t)).collect();
        let mut doc = json!({
            "segments": self.segments,
            "labels": self.labels,
            "posterior": posterior,
            "switch": self.switch,
            "observations": trace.len(),
            "episode": trace.meta.episode,
        });
        if let Some(truth) = true_segments(trace) {
            doc["frame_accuracy"] = json!(frame_accuracy(&truth, &self.segments));
            doc["boundary_f1"] = json!(boundary_f1(&truth, &self.segments, BOUNDARY_TOLERANCE));
            doc["truth"] = json!(truth);
        }
        doc
    }
}

/// Segments `trace` by the behaviours `models`, each scoring the trace step by step.
pub fn segment(
    models: &[&dyn SequenceModel],
    trace: &Trace,
    settings: &SegmentSettings,
) -> Result<Segmentation> {
    let labels: Vec<String> = models.iter().map(|m| m.label().to_owned()).collect();
    let actions = trace.schema.action_count();
    if settings.rounds == 0 || !models.iter().any(|m| m.adapts()) {
        let emissions: Vec<Vec<f64>> = models.iter().map(|m| m.step_log_probs(trace)).collect();
        return segment_emissions(labels, &emissions, actions, settings);
    }
    let n = trace.len();
    let mut steps: Vec<Box<dyn Reweighable + '_>> = models
        .iter()
        .map(|m| match m.adapts() {
            true => m.reweighable(trace),
            false => Box::new(FixedSteps(m.step_log_probs(trace))),
        })
        .collect();
    let ones = vec![1.0; n];
    let mut emissions: Vec<Vec<f64>> = steps
        .iter_mut()
        .map(|s| {
            let mut row = vec![0.0; n];
            s.log_probs(0..n, &ones, &mut row);
            row
        })
        .collect();
    let mut answer = segment_emissions(labels.clone(), &emissions, actions, settings)?;
    // A model that adapts to the trace it scores learns every behaviour's steps as its own. Each
    // round it adapts only to the steps the last posterior gives it, the expected counts of
    // expectation-maximisation, until the segments stop changing.
    let k = models.len();
    let mut path = answer.path();
    for _ in 0..settings.rounds {
        for (j, m) in models.iter().enumerate() {
            if m.adapts() {
                let own: Vec<f64> = answer
                    .posterior
                    .iter()
                    .skip(j)
                    .step_by(k)
                    .copied()
                    .collect();
                steps[j].log_probs(0..n, &own, &mut emissions[j]);
            }
        }
        answer = segment_emissions(labels.clone(), &emissions, actions, settings)?;
        let next = answer.path();
        let changed = next.iter().zip(&path).filter(|(a, b)| a != b).count();
        if changed * SETTLED <= path.len() {
            break;
        }
        path = next;
    }
    relabel::relabel(steps, trace, settings, answer)
}

/// The default most rounds of adaptation when a model adapts to the trace, and when the segments
/// count as settled: at most one step in `SETTLED` relabelled by the last round. The default
/// reproduction's 300 segmentations by `ctx` all settle within ten rounds (all of them even with
/// no step relabelled); the benchmark's 100 000 steps of 200 segments take eight.
pub const ADAPT_ROUNDS: usize = 10;
const SETTLED: usize = 1000;

/// The most EM iterations for a learned switch probability, and the change that ends them sooner.
const EM_ROUNDS: usize = 50;
const EM_TOLERANCE: f64 = 1e-7;
/// The range a learned switch probability is kept in: a switch every step at most, and never
/// exactly 0 (which would forbid every switch).
const SWITCH_RANGE: (f64, f64) = (1e-9, 0.5);

/// Segments from each behaviour's per-step log-probabilities: `log_probs[k][t]` is
/// `ln P(o_t | behaviour k)`, `actions` the schema's `|Y|` (the floor's uniform).
pub fn segment_emissions(
    labels: Vec<String>,
    log_probs: &[Vec<f64>],
    actions: usize,
    settings: &SegmentSettings,
) -> Result<Segmentation> {
    settings.validate()?;
    let k = labels.len();
    if k == 0 || k != log_probs.len() {
        return Err(Error::Invalid(format!(
            "segmentation needs at least one behaviour and one score row per behaviour, got {k} \
             labels and {} rows",
            log_probs.len()
        )));
    }
    if k > usize::from(u16::MAX) {
        return Err(Error::Invalid(format!(
            "segmentation takes at most {} behaviours, got {k}",
            u16::MAX
        )));
    }
    let n = log_probs[0].len();
    if let Some(row) = log_probs.iter().find(|r| r.len() != n) {
        return Err(Error::Invalid(format!(
            "every behaviour scores the same steps: {n} and {} scores",
            row.len()
        )));
    }
    let emissions = Emissions::new(log_probs, actions.max(1), settings.floor);
    let switch = match settings.switch {
        Switch::Fixed(s) => s,
        Switch::Learned => learn_switch(&emissions),
    };
    // The plain chain's Viterbi runs beside its forward pass, unless the bounded one replaces it.
    let bounded = (settings.min_length > 1)
        .then(|| bounded_path(&emissions, switch, settings.min_length))
        .flatten();
    let mut forward = Forward::run(&emissions, switch, bounded.is_none(), false);
    let path = bounded.unwrap_or_else(|| forward.path.take().unwrap_or_default());
    let posterior = forward.backward(&emissions).0;
    let segments = segments_of(&path, &labels, &posterior);
    Ok(Segmentation {
        labels,
        segments,
        posterior,
        switch,
    })
}

/// The runs of `path` (a behaviour index per step) as segments of `labels`, each of confidence
/// the mean posterior of its behaviour over its steps.
fn segments_of(path: &[usize], labels: &[String], posterior: &[f64]) -> Vec<Segment> {
    let k = labels.len();
    let mut segments = label_runs(path.iter().map(|&state| labels[state].as_str()));
    for s in &mut segments {
        let state = path[s.start];
        let sum: f64 = (s.start..s.end).map(|t| posterior[t * k + state]).sum();
        s.confidence = sum / (s.end - s.start) as f64;
    }
    segments
}

/// The runs of equal labels in `labels` (one per step, in order), as segments of confidence 1.
pub fn label_runs<'a>(labels: impl IntoIterator<Item = &'a str>) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for (t, label) in labels.into_iter().enumerate() {
        match out.last_mut() {
            Some(s) if s.label == label => s.end = t + 1,
            _ => out.push(Segment::new(t, t + 1, label)),
        }
    }
    out
}

/// A trace's true segments, from its `behaviour` column (`None` without one): each span runs to the
/// next one's start, the last to the trace's end.
pub fn true_segments(trace: &Trace) -> Option<Vec<Segment>> {
    let spans = &trace.meta.behaviour;
    if spans.is_empty() {
        return None;
    }
    let ends = spans.iter().skip(1).map(|s| s.start).chain([trace.len()]);
    Some(
        spans
            .iter()
            .zip(ends)
            .map(|(s, end)| Segment::new(s.start, end, s.label.clone()))
            .collect(),
    )
}

/// Each step's emissions `(1 - floor) P + floor / |Y|`, computed a block of steps at a time as
/// the passes need them (twice, forward and backward: at 100 000 steps of 10 behaviours the pages
/// of a stored copy cost more than its exponentials), step-major in the block (`[i * K + k]`).
/// With `floor = 0` the exponent is shifted by the step's largest log-probability first, so that
/// steps every behaviour finds unlikely do not underflow; a step no behaviour gives any
/// probability tells nothing (all ones). Only ratios within a step matter to the segments and the
/// posterior, and products of emissions need no logarithm.
struct Emissions<'a> {
    log_probs: &'a [Vec<f64>],
    k: usize,
    n: usize,
    keep: f64,
    uniform: f64,
}

/// The steps of a block of [`Emissions`].
const BLOCK: usize = 256;

impl<'a> Emissions<'a> {
    fn new(log_probs: &'a [Vec<f64>], actions: usize, floor: f64) -> Emissions<'a> {
        Emissions {
            log_probs,
            k: log_probs.len(),
            n: log_probs.first().map_or(0, Vec::len),
            keep: 1.0 - floor,
            uniform: floor / actions as f64,
        }
    }

    /// A buffer for one block.
    fn buffer(&self) -> Vec<f64> {
        vec![0.0; BLOCK * self.k]
    }

    /// The emissions of steps `t0..t0 + len` (`len <= BLOCK`) into `out`, each behaviour's row
    /// in turn, so that the exponentials run over contiguous values.
    fn block(&self, t0: usize, len: usize, out: &mut [f64]) {
        let k = self.k;
        let mut shift = [0.0f64; BLOCK];
        let mut values = [0.0f64; BLOCK];
        let (shift, values) = (&mut shift[..len], &mut values[..len]);
        let floored = self.uniform > 0.0;
        if !floored {
            shift.fill(f64::NEG_INFINITY);
            for row in self.log_probs {
                for (m, &v) in shift.iter_mut().zip(&row[t0..t0 + len]) {
                    *m = m.max(v);
                }
            }
        }
        for (j, row) in self.log_probs.iter().enumerate() {
            let row = &row[t0..t0 + len];
            if floored {
                for (d, &v) in values.iter_mut().zip(row) {
                    *d = self.keep * exp(v) + self.uniform;
                }
            } else {
                for ((d, &v), &m) in values.iter_mut().zip(row).zip(shift.iter()) {
                    *d = if m == f64::NEG_INFINITY {
                        1.0
                    } else {
                        exp(v - m)
                    };
                }
            }
            for (i, &d) in values.iter().enumerate() {
                out[i * k + j] = d;
            }
        }
    }

    /// Every step's emissions as logarithms, one row per behaviour (`[k][t]`), with the same
    /// floor and the same "a step no behaviour gives any probability tells nothing" as the blocks.
    fn log_rows(&self) -> Vec<Vec<f64>> {
        let mut rows: Vec<Vec<f64>> = if self.uniform > 0.0 {
            self.log_probs
                .iter()
                .map(|r| {
                    r.iter()
                        .map(|&v| (self.keep * exp(v) + self.uniform).ln())
                        .collect()
                })
                .collect()
        } else {
            self.log_probs.to_vec()
        };
        for t in 0..self.n {
            if rows.iter().all(|r| r[t] == f64::NEG_INFINITY) {
                rows.iter_mut().for_each(|r| r[t] = 0.0);
            }
        }
        rows
    }
}

/// The most likely labelling in which every segment but the last lasts at least `min` steps,
/// under the explicit-duration chain of the module docs; `None` when no labelling of positive
/// probability has segments that long. Ties keep the behaviour, then go to the lower index.
///
/// `free[k]` is the best log score of the steps up to `t` with behaviour `k` in the free part of
/// its segment at `t`; `enter[(t % min) K + k]` that of the steps before `t` with a segment of `k`
/// entering at `t` (kept for the `min` steps that can read it). The free part at `t` is either the
/// free part at `t - 1` kept, or the end of the bound part of a segment that entered at
/// `t + 1 - min`, scored by its emissions' window sum. Only the choices are kept for every step.
fn bounded_path(emissions: &Emissions, switch: f64, min: usize) -> Option<Vec<usize>> {
    let (k, n) = (emissions.k, emissions.n);
    if n == 0 {
        return Some(Vec::new());
    }
    let (stay, go) = if k == 1 {
        (0.0, f64::NEG_INFINITY)
    } else {
        ((1.0 - switch).ln(), (switch / (k - 1) as f64).ln())
    };
    let rows = emissions.log_rows();
    // Prefix sums of the finite log emissions, and counts of the impossible ones, so that a
    // window holding an impossible step sums to minus infinity.
    let prefix: Vec<(Vec<f64>, Vec<u32>)> = rows
        .iter()
        .map(|r| {
            let (mut sums, mut nones) = (vec![0.0; n + 1], vec![0u32; n + 1]);
            for (t, &v) in r.iter().enumerate() {
                let finite = v != f64::NEG_INFINITY;
                sums[t + 1] = sums[t] + if finite { v } else { 0.0 };
                nones[t + 1] = nones[t] + u32::from(!finite);
            }
            (sums, nones)
        })
        .collect();
    let window = |j: usize, a: usize, b: usize| {
        let (sums, nones) = &prefix[j];
        if nones[b] > nones[a] {
            f64::NEG_INFINITY
        } else {
            sums[b] - sums[a]
        }
    };
    let neg = f64::NEG_INFINITY;
    let mut free = vec![neg; k];
    let mut next = vec![neg; k];
    let mut enter = vec![neg; min * k];
    let mut kept = vec![false; n * k];
    let mut from = vec![0u16; n * k];
    for t in 0..n {
        let slot = (t % min) * k;
        if t == 0 {
            enter[..k].fill(0.0);
        } else {
            // Each behaviour's best other predecessor: the best free score, or the second best
            // for the best itself (the first of equals).
            let prev = &free;
            let top = |skip: Option<usize>| {
                let mut best = (neg, 0);
                for (j, &v) in prev.iter().enumerate() {
                    if Some(j) != skip && v > best.0 {
                        best = (v, j);
                    }
                }
                best
            };
            let first = top(None);
            let second = top(Some(first.1));
            for j in 0..k {
                let (v, i) = if j == first.1 { second } else { first };
                enter[slot + j] = v + go;
                from[t * k + j] = i as u16;
            }
        }
        for j in 0..k {
            let held = if t > 0 {
                free[j] + stay + rows[j][t]
            } else {
                neg
            };
            let entered = if t + 1 >= min {
                let s = t + 1 - min;
                enter[(s % min) * k + j] + window(j, s, t + 1)
            } else {
                neg
            };
            kept[t * k + j] = held >= entered;
            next[j] = held.max(entered);
        }
        std::mem::swap(&mut free, &mut next);
    }
    // The last segment is free at the end, or still bound (entered within `min - 1` steps of it).
    let mut best = (neg, 0, None);
    for j in 0..k {
        let v = free[j];
        if v > best.0 {
            best = (v, j, None);
        }
        for s in (n + 1).saturating_sub(min)..n {
            let v = enter[(s % min) * k + j] + window(j, s, n);
            if v > best.0 {
                best = (v, j, Some(s));
            }
        }
    }
    if best.0 == neg {
        return None;
    }
    let (_, mut j, mut bound) = best;
    let mut path = vec![0; n];
    let mut end = n;
    loop {
        let start = match bound {
            Some(s) => s,
            None => {
                let mut t = end - 1;
                while kept[t * k + j] {
                    t -= 1;
                }
                t + 1 - min
            }
        };
        path[start..end].fill(j);
        if start == 0 {
            return Some(path);
        }
        j = usize::from(from[start * k + j]);
        end = start;
        bound = None;
    }
}

/// `e^x` to within a few units in the last place (4.3e-16 relative measured over [-700, 0]),
/// 0 below -708 (where `e^x` is subnormal), written without branches or calls so that a loop
/// over a row of emissions runs on vector registers: faster than the library's `exp` there, which
/// segmentation would call twice per step and behaviour. The reduction `x = k ln 2 + r`,
/// `|r| <= ln 2 / 2`, then `e^r` by its Taylor series to `r^13 / 13!` (remainder under 2e-16),
/// summed by Estrin's scheme (a short chain of dependent operations), and `2^k` built in the
/// exponent bits.
#[inline(always)]
fn exp(x: f64) -> f64 {
    // 1.5 * 2^52: adding it rounds to an integer, which its low bits then hold.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    // ln 2 in two parts: `k * LN2_HI` is exact for every `k` reached here.
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1 / i!, exact in its integers up to 13! < 2^53.
    const fn inverse_factorial(i: u32) -> f64 {
        let (mut f, mut j) = (1.0, 2);
        while j <= i {
            f *= j as f64;
            j += 1;
        }
        1.0 / f
    }
    let xc = x.clamp(-708.0, 709.0);
    let kd = xc * std::f64::consts::LOG2_E + SHIFT;
    let k = kd.to_bits().wrapping_sub(SHIFT.to_bits()) as i64;
    let kf = kd - SHIFT;
    let r = (xc - kf * LN2_HI) - kf * LN2_LO;
    let (r2, r4) = (r * r, r * r * (r * r));
    macro_rules! pair {
        ($i:literal) => {{
            const LOW: f64 = inverse_factorial($i);
            const HIGH: f64 = inverse_factorial($i + 1);
            LOW + r * HIGH
        }};
    }
    let low = (pair!(0) + r2 * pair!(2)) + r4 * (pair!(4) + r2 * pair!(6));
    let high = (pair!(8) + r2 * pair!(10)) + r4 * pair!(12);
    let scale = f64::from_bits(((k + 1023) as u64) << 52);
    let y = (low + (r4 * r4) * high) * scale;
    if x < -708.0 { 0.0 } else { y }
}

/// Below this power of two (2^-300) a row of scores is scaled up by its inverse, exactly: the
/// passes keep each step's scores as they come and rescale only before they could underflow.
const TINY: f64 = 1.0 / (1u128 << 100) as f64 / (1u128 << 100) as f64 / (1u128 << 100) as f64;
const HUGE: f64 = 1.0 / TINY;

/// The forward pass, with Viterbi beside it (two independent chains of dependent operations in
/// one loop, which the processor overlaps).
struct Forward {
    stay: f64,
    go: f64,
    /// `alpha[t * K + k]`, each step's row up to a factor.
    alpha: Vec<f64>,
    /// Each row's sum, kept when the expected switches are asked for.
    sums: Option<Vec<f64>>,
    /// The most likely label of every step, when asked for.
    path: Option<Vec<usize>>,
}

impl Forward {
    /// Viterbi's ties keep the behaviour (staying wins over switching) and then go to the lower
    /// index, so the answer is stable.
    fn run(emissions: &Emissions, switch: f64, viterbi: bool, switches: bool) -> Forward {
        let (k, n) = (emissions.k, emissions.n);
        let (stay, go) = if k == 1 {
            (1.0, 0.0)
        } else {
            (1.0 - switch, switch / (k - 1) as f64)
        };
        let mut alpha = vec![0.0; n * k];
        let mut sums = Vec::with_capacity(if switches { n } else { 0 });
        let mut delta = vec![0.0; k];
        let mut back = vec![0u16; if viterbi { n * k } else { 0 }];
        let mut buffer = emissions.buffer();
        let mut total = 0.0;
        for t0 in (0..n).step_by(BLOCK) {
            let len = BLOCK.min(n - t0);
            emissions.block(t0, len, &mut buffer);
            for i in 0..len {
                let (t, e) = (t0 + i, &buffer[i * k..(i + 1) * k]);
                let (done, rest) = alpha.split_at_mut(t * k);
                let row = &mut rest[..k];
                if t == 0 {
                    row.copy_from_slice(e);
                    delta.copy_from_slice(e);
                } else {
                    // The previous row's others' share is its sum less its own entry.
                    let prev = &done[(t - 1) * k..];
                    let scale = if total < TINY { HUGE } else { 1.0 };
                    total *= scale;
                    for j in 0..k {
                        let p = prev[j] * scale;
                        row[j] = e[j] * (stay * p + go * (total - p));
                    }
                    if viterbi {
                        viterbi_step(&mut delta, e, &mut back[t * k..(t + 1) * k], stay, go);
                    }
                }
                total = sum(row);
                if switches {
                    sums.push(total);
                }
            }
        }
        let path = viterbi.then(|| {
            let top = max(&delta);
            let mut state = delta.iter().position(|&v| v == top).unwrap_or(0);
            let mut path = vec![0; n];
            for t in (0..n).rev() {
                path[t] = state;
                state = usize::from(back[t * k + state]);
            }
            path
        });
        Forward {
            stay,
            go,
            alpha,
            sums: switches.then_some(sums),
            path,
        }
    }

    /// The posterior of every step (`[t * K + k]`, written over alpha), and the expected number
    /// of switches (for EM; 0 unless the forward pass kept its sums).
    fn backward(self, emissions: &Emissions) -> (Vec<f64>, f64) {
        let (k, n) = (emissions.k, emissions.n);
        let Forward {
            stay,
            go,
            mut alpha,
            sums,
            ..
        } = self;
        let mut beta = vec![1.0; k];
        let mut weighted = vec![0.0; k];
        let mut expected = 0.0;
        let mut buffer = emissions.buffer();
        for t0 in (0..n).step_by(BLOCK).rev() {
            let len = BLOCK.min(n - t0);
            emissions.block(t0, len, &mut buffer);
            for i in (0..len).rev() {
                let (t, e) = (t0 + i, &buffer[i * k..(i + 1) * k]);
                for j in 0..k {
                    weighted[j] = e[j] * beta[j];
                }
                let step = &mut alpha[t * k..(t + 1) * k];
                for j in 0..k {
                    step[j] *= beta[j];
                }
                normalise(step);
                if t == 0 {
                    break;
                }
                let mut total = sum(&weighted);
                if total < TINY {
                    for w in weighted.iter_mut() {
                        *w *= HUGE;
                    }
                    total *= HUGE;
                }
                if let Some(sums) = &sums {
                    // 1 - P(stay at t): the ratio is the same for rows up to a factor.
                    let (prev, s) = (&alpha[(t - 1) * k..t * k], sums[t - 1]);
                    let (mut kept, mut all) = (0.0, 0.0);
                    for j in 0..k {
                        kept += prev[j] * stay * weighted[j];
                        all += (stay * prev[j] + go * (s - prev[j])) * weighted[j];
                    }
                    if all > 0.0 {
                        expected += 1.0 - kept / all;
                    }
                }
                for j in 0..k {
                    beta[j] = stay * weighted[j] + go * (total - weighted[j]);
                }
            }
        }
        (alpha, expected)
    }
}

/// One step of max-product: `delta` (the previous step's best path scores, up to a factor)
/// becomes this step's, `from` gets each behaviour's predecessor. A switch goes to the others
/// uniformly, so each behaviour's best predecessor is itself or the best other one.
fn viterbi_step(delta: &mut [f64], e: &[f64], from: &mut [u16], stay: f64, go: f64) {
    let mut m1 = max(delta);
    if m1 < TINY && m1 > 0.0 {
        for v in delta.iter_mut() {
            *v *= HUGE;
        }
        m1 *= HUGE;
    }
    // The first of equals.
    let b1 = delta.iter().position(|&v| v == m1).unwrap_or(0);
    let c1 = m1 * go;
    let (mut c2, mut b2) = (f64::NEG_INFINITY, b1);
    if go > stay {
        // Else the best cannot gain by switching: m2 go <= m1 stay, and rounding keeps the
        // order, so its second best is never needed.
        let mut m2 = f64::NEG_INFINITY;
        for (j, &v) in delta.iter().enumerate() {
            if j != b1 && v > m2 {
                (m2, b2) = (v, j);
            }
        }
        c2 = m2 * go;
    }
    for j in 0..delta.len() {
        let (cand, other) = if j == b1 { (c2, b2) } else { (c1, b1) };
        let kept = delta[j] * stay;
        let switched = cand > kept;
        from[j] = if switched { other } else { j } as u16;
        delta[j] = if switched { cand } else { kept } * e[j];
    }
}

/// The sum and the largest of a row, with four accumulators: the passes are chains of dependent
/// steps, and one accumulator would make each row's reduction the longest link.
#[inline(always)]
fn sum(v: &[f64]) -> f64 {
    reduce(v, 0.0, |a, b| a + b)
}

#[inline(always)]
fn max(v: &[f64]) -> f64 {
    reduce(v, f64::NEG_INFINITY, f64::max)
}

#[inline(always)]
fn reduce(v: &[f64], zero: f64, op: impl Fn(f64, f64) -> f64) -> f64 {
    let mut acc = [zero; 4];
    let chunks = v.chunks_exact(4);
    let rest = chunks.remainder();
    for c in chunks {
        for i in 0..4 {
            acc[i] = op(acc[i], c[i]);
        }
    }
    rest.iter()
        .fold(op(op(acc[0], acc[2]), op(acc[1], acc[3])), |a, &b| op(a, b))
}

/// Baum-Welch on the switch probability alone: the expected switches over the steps, until it
/// settles.
fn learn_switch(emissions: &Emissions) -> f64 {
    let (k, n) = (emissions.k, emissions.n);
    if k == 1 || n < 2 {
        return SWITCH_RANGE.0;
    }
    let mut s = 0.001;
    for _ in 0..EM_ROUNDS {
        let switches = Forward::run(emissions, s, false, true)
            .backward(emissions)
            .1;
        let next = (switches / (n - 1) as f64).clamp(SWITCH_RANGE.0, SWITCH_RANGE.1);
        let done = (next - s).abs() < EM_TOLERANCE;
        s = next;
        if done {
            break;
        }
    }
    s
}

/// Scales `v` to sum 1; a vector of zeros (every behaviour impossible) becomes uniform.
fn normalise(v: &mut [f64]) {
    let total = sum(v);
    if total > 0.0 && total.is_finite() {
        let inv = 1.0 / total;
        for x in v.iter_mut() {
            *x *= inv;
        }
    } else {
        let u = 1.0 / v.len() as f64;
        v.fill(u);
    }
}

/// The share of steps whose label in `found` is the one in `truth` (both cover the same steps).
pub fn frame_accuracy(truth: &[Segment], found: &[Segment]) -> f64 {
    let (a, b) = (step_labels(truth), step_labels(found));
    if a.is_empty() && b.is_empty() {
        return 1.0;
    }
    let right = a.iter().zip(&b).filter(|(x, y)| x == y).count();
    right as f64 / a.len().max(b.len()) as f64
}

/// The label of every step covered by `segments`.
fn step_labels(segments: &[Segment]) -> Vec<&str> {
    let mut out = Vec::new();
    for s in segments {
        out.resize(s.end, s.label.as_str());
    }
    out
}

/// Steps a found boundary may be off a true one and still count in [`boundary_f1`], for `lfo
/// segment` and the experiments.
pub const BOUNDARY_TOLERANCE: usize = 10;

/// Boundary F1: a found boundary (the start of every segment after the first) matches a true one
/// within `tolerance` steps, each matched at most once (in order along the trace). 1 when neither
/// has a boundary.
pub fn boundary_f1(truth: &[Segment], found: &[Segment], tolerance: usize) -> f64 {
    let starts = |s: &[Segment]| -> Vec<usize> { s.iter().skip(1).map(|s| s.start).collect() };
    let (a, b) = (starts(truth), starts(found));
    if a.is_empty() && b.is_empty() {
        return 1.0;
    }
    let (mut i, mut j, mut matched) = (0, 0, 0usize);
    while i < a.len() && j < b.len() {
        if a[i].abs_diff(b[j]) <= tolerance {
            matched += 1;
            i += 1;
            j += 1;
        } else if a[i] < b[j] {
            i += 1;
        } else {
            j += 1;
        }
    }
    if matched == 0 {
        return 0.0;
    }
    let precision = matched as f64 / b.len() as f64;
    let recall = matched as f64 / a.len() as f64;
    2.0 * precision * recall / (precision + recall)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn exp_is_the_librarys_to_a_few_units_in_the_last_place() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(-709.0), 0.0);
        for i in 0..=1_400_000 {
            let x = -(i as f64) * 0.0005;
            let (ours, std) = (exp(x), x.exp());
            assert!((ours - std).abs() <= 1e-15 * std, "{x}: {ours} vs {std}");
        }
        for x in [0.5, 1.0, 10.0, 700.0] {
            assert!((exp(x) - x.exp()).abs() <= 1e-15 * x.exp(), "{x}");
        }
    }

    /// Every label path of `n` steps over `k` behaviours, with its probability under the model
    /// (uniform start, `switch` spread over the others) and its number of switches.
    fn every_path(e: &[Vec<f64>], switch: f64) -> Vec<(Vec<usize>, f64, usize)> {
        let (k, n) = (e.len(), e[0].len());
        let (stay, go) = if k == 1 {
            (1.0, 0.0)
        } else {
            (1.0 - switch, switch / (k - 1) as f64)
        };
        (0..k.pow(n as u32))
            .map(|mut code| {
                let path: Vec<usize> = (0..n)
                    .map(|_| {
                        let j = code % k;
                        code /= k;
                        j
                    })
                    .collect();
                let mut p = e[path[0]][0];
                let mut switches = 0;
                for t in 1..n {
                    let same = path[t] == path[t - 1];
                    switches += usize::from(!same);
                    p *= if same { stay } else { go } * e[path[t]][t];
                }
                (path, p, switches)
            })
            .collect()
    }

    /// On long traces, where the passes rescale their rows before they underflow: the same
    /// answers as Viterbi and forward-backward in the log domain over the full K x K transitions.
    #[test]
    fn long_traces_agree_with_the_log_domain() {
        let (k, n) = (3, 3000);
        let mut x = 7u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let log_probs: Vec<Vec<f64>> = (0..k)
            .map(|_| (0..n).map(|_| -40.0 * next() * next()).collect())
            .collect();
        for (switch, floor) in [(0.001f64, 0.0), (0.001, 0.01), (0.9, 0.0), (0.3, 0.01)] {
            let emissions = Emissions::new(&log_probs, 5, floor);
            let mut le = vec![vec![0.0; n]; k];
            let mut buffer = emissions.buffer();
            for t0 in (0..n).step_by(BLOCK) {
                let len = BLOCK.min(n - t0);
                emissions.block(t0, len, &mut buffer);
                for i in 0..len {
                    for (j, row) in le.iter_mut().enumerate() {
                        row[t0 + i] = buffer[i * k + j].ln();
                    }
                }
            }
            let trans = |i: usize, j: usize| {
                if i == j {
                    (1.0 - switch).ln()
                } else {
                    (switch / (k - 1) as f64).ln()
                }
            };
            let lse = |v: &[f64]| {
                let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
            };
            // Log-domain Viterbi score and forward-backward.
            let mut best: Vec<f64> = (0..k).map(|j| le[j][0]).collect();
            let mut fwd = vec![best.clone()];
            for t in 1..n {
                let prev = fwd[t - 1].clone();
                best = (0..k)
                    .map(|j| {
                        (0..k)
                            .map(|i| best[i] + trans(i, j))
                            .fold(f64::NEG_INFINITY, f64::max)
                            + le[j][t]
                    })
                    .collect();
                let row: Vec<f64> = (0..k)
                    .map(|j| {
                        lse(&(0..k).map(|i| prev[i] + trans(i, j)).collect::<Vec<_>>()) + le[j][t]
                    })
                    .collect();
                fwd.push(row);
            }
            let mut bwd = vec![vec![0.0; k]; n];
            for t in (0..n - 1).rev() {
                bwd[t] = (0..k)
                    .map(|i| {
                        lse(&(0..k)
                            .map(|j| trans(i, j) + le[j][t + 1] + bwd[t + 1][j])
                            .collect::<Vec<_>>())
                    })
                    .collect();
            }
            let mut forward = Forward::run(&emissions, switch, true, false);
            let path = forward.path.take().unwrap();
            let mut score = le[path[0]][0];
            for t in 1..n {
                score += trans(path[t - 1], path[t]) + le[path[t]][t];
            }
            let top = best.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            assert!(
                score >= top - 1e-9 * top.abs(),
                "{switch} {floor}: {score} < {top}"
            );
            let (posterior, _) = forward.backward(&emissions);
            for t in 0..n {
                let z = lse(&(0..k).map(|j| fwd[t][j] + bwd[t][j]).collect::<Vec<_>>());
                for j in 0..k {
                    let want = (fwd[t][j] + bwd[t][j] - z).exp();
                    let got = posterior[t * k + j];
                    assert!(
                        (got - want).abs() < 1e-9,
                        "{switch} {floor} t {t}: {got} vs {want}"
                    );
                }
            }
        }
    }

    proptest! {
        /// Viterbi and forward-backward against enumerating every path on short traces: the path
        /// found is a most probable one, the posterior each step's marginal, the expected
        /// switches their mean (switch probabilities above (K-1)/K included, where the best
        /// behaviour may do better by switching), and the same of the bounded Viterbi.
        #[test]
        fn the_passes_agree_with_enumerating_every_path(
            k in 1usize..4,
            n in 1usize..7,
            min in 1usize..5,
            switch in prop::sample::select(vec![0.001, 0.2, 0.5, 0.9, 0.99]),
            floor in prop::sample::select(vec![0.0, 0.01]),
            raw in prop::collection::vec(prop::sample::select(vec![
                0.0, -0.1, -0.7, -2.0, -30.0, f64::NEG_INFINITY,
            ]), 18),
        ) {
            let log_probs: Vec<Vec<f64>> =
                (0..k).map(|j| (0..n).map(|t| raw[j * 6 + t]).collect()).collect();
            let emissions = Emissions::new(&log_probs, 5, floor);
            let e = emission_rows(&emissions);
            let paths = every_path(&e, switch);
            // The bounded Viterbi: a most probable path under the explicit-duration chain of
            // minimum `min`, `None` exactly when no path of positive probability meets it.
            let best = paths
                .iter()
                .map(|(path, _, _)| bounded_probability(&e, switch, min, path))
                .fold(0.0, f64::max);
            match bounded_path(&emissions, switch, min) {
                None => prop_assert!(best == 0.0, "no path, but one of {best}"),
                Some(path) => {
                    let found = bounded_probability(&e, switch, min, &path);
                    prop_assert!(found >= best * (1.0 - 1e-9), "{path:?}: {found} < {best}");
                    prop_assert!(found > 0.0);
                }
            }
            let total: f64 = paths.iter().map(|p| p.1).sum();
            prop_assume!(total > 0.0);
            let best = paths.iter().map(|p| p.1).fold(0.0, f64::max);
            let mut forward = Forward::run(&emissions, switch, true, true);
            let path = forward.path.take().unwrap();
            let found = paths.iter().find(|p| p.0 == path).unwrap().1;
            prop_assert!(found >= best * (1.0 - 1e-12), "{path:?}: {found} < {best}");
            let (posterior, switches) = forward.backward(&emissions);
            for t in 0..n {
                let row = &posterior[t * k..(t + 1) * k];
                prop_assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-12);
                for (j, &p) in row.iter().enumerate() {
                    let marginal: f64 =
                        paths.iter().filter(|q| q.0[t] == j).map(|q| q.1).sum::<f64>() / total;
                    prop_assert!((p - marginal).abs() < 1e-9, "t {t} k {j}: {p} vs {marginal}");
                }
            }
            let mean: f64 = paths.iter().map(|q| q.1 * q.2 as f64).sum::<f64>() / total;
            prop_assert!((switches - mean).abs() < 1e-9 * n as f64, "{switches} vs {mean}");
        }
    }

    /// Every step's emissions of a short trace (one block), one row per behaviour.
    fn emission_rows(emissions: &Emissions) -> Vec<Vec<f64>> {
        let (k, n) = (emissions.k, emissions.n);
        let mut buffer = emissions.buffer();
        emissions.block(0, n, &mut buffer);
        (0..k)
            .map(|j| (0..n).map(|t| buffer[t * k + j]).collect())
            .collect()
    }

    /// The probability of `path` under the explicit-duration chain with minimum `min`: 0 when a
    /// segment other than the last is shorter.
    fn bounded_probability(e: &[Vec<f64>], switch: f64, min: usize, path: &[usize]) -> f64 {
        let k = e.len();
        let (stay, go) = if k == 1 {
            (1.0, 0.0)
        } else {
            (1.0 - switch, switch / (k - 1) as f64)
        };
        let mut p = e[path[0]][0];
        let mut run = 1;
        for t in 1..path.len() {
            p *= if path[t] == path[t - 1] {
                run += 1;
                if run <= min { 1.0 } else { stay }
            } else if run < min {
                0.0
            } else {
                run = 1;
                go
            } * e[path[t]][t];
        }
        p
    }

    #[test]
    fn a_minimum_length_removes_a_blip_and_keeps_a_switch() {
        // `a` is the likelier behaviour for 40 steps but for three in the middle, then `b`.
        let lp = favouring(
            60,
            |t| usize::from((20..23).contains(&t) || t >= 40),
            0.9,
            0.01,
        );
        let labels = || vec!["a".to_owned(), "b".to_owned()];
        let plain = SegmentSettings {
            switch: Switch::Fixed(0.01),
            ..SegmentSettings::default()
        };
        let s = segment_emissions(labels(), &lp, 5, &plain).unwrap();
        let runs = |s: &Segmentation| -> Vec<(usize, usize)> {
            s.segments.iter().map(|x| (x.start, x.end)).collect()
        };
        assert_eq!(runs(&s), [(0, 20), (20, 23), (23, 40), (40, 60)]);
        let bounded = SegmentSettings {
            min_length: 10,
            ..plain
        };
        let b = segment_emissions(labels(), &lp, 5, &bounded).unwrap();
        assert_eq!(runs(&b), [(0, 40), (40, 60)]);
        assert_eq!(b.segments[1].label, "b");
        // The posterior is the plain chain's.
        assert_eq!(b.posterior, s.posterior);
        // A minimum longer than the trace: one segment, the likelier one over the whole trace.
        let whole = SegmentSettings {
            min_length: 100,
            ..plain
        };
        let w = segment_emissions(labels(), &lp, 5, &whole).unwrap();
        assert_eq!(runs(&w), [(0, 60)]);
        assert_eq!(w.segments[0].label, "a");
    }

    /// Deterministic behaviours that forbid any labelling with segments of 6 steps (`a` only
    /// possible on steps 0..3, `b` only on 3..10): the plain chain's segments are kept.
    #[test]
    fn an_impossible_minimum_keeps_the_plain_segments() {
        let lp = favouring(10, |t| usize::from(t >= 3), 1.0, 0.0);
        let settings = SegmentSettings {
            floor: 0.0,
            min_length: 6,
            ..SegmentSettings::default()
        };
        let s = segment_emissions(vec!["a".into(), "b".into()], &lp, 5, &settings).unwrap();
        assert_eq!(s.path(), [0, 0, 0, 1, 1, 1, 1, 1, 1, 1]);
    }

    /// Two behaviours' log-probabilities over `n` steps: `yes` for the one `which(t)` names at
    /// step `t`, `no` for the other.
    fn favouring(n: usize, which: impl Fn(usize) -> usize, yes: f64, no: f64) -> Vec<Vec<f64>> {
        (0..2)
            .map(|k| {
                (0..n)
                    .map(|t| (if which(t) == k { yes } else { no }).ln())
                    .collect()
            })
            .collect()
    }

    fn seg(start: usize, end: usize, label: &str) -> Segment {
        Segment::new(start, end, label)
    }

    /// Two behaviours, `a` (always `up`) and `b` (always `down`), each deterministic; the trace is
    /// 6 ups then 4 downs. Each model gives its action probability 1 and the other 0.
    fn two_behaviours() -> Vec<Vec<f64>> {
        let ups = |up: bool| -> Vec<f64> {
            (0..10)
                .map(|t| {
                    if (t < 6) == up {
                        0.0
                    } else {
                        f64::NEG_INFINITY
                    }
                })
                .collect()
        };
        vec![ups(true), ups(false)]
    }

    #[test]
    fn a_hand_made_switch_is_found_exactly() {
        let labels = vec!["a".to_owned(), "b".to_owned()];
        let s =
            segment_emissions(labels, &two_behaviours(), 5, &SegmentSettings::default()).unwrap();
        assert_eq!(s.segments.len(), 2, "{:?}", s.segments);
        assert_eq!((s.segments[0].start, s.segments[0].end), (0, 6));
        assert_eq!((s.segments[1].start, s.segments[1].end), (6, 10));
        assert_eq!(s.segments[1].label, "b");
        for t in 0..10 {
            let p = s.posterior_at(t);
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(p[usize::from(t >= 6)] > 0.9, "step {t}: {p:?}");
        }
        assert_eq!(s.path(), [0, 0, 0, 0, 0, 0, 1, 1, 1, 1]);
    }

    /// The posterior by hand: two behaviours, two steps, emissions (0.5, 0.25) then (0.5, 0.5),
    /// switch 0.1, no floor. Forward: a0 = (2/3, 1/3); a1 ∝ (0.5 (0.9 * 2/3 + 0.1 / 3),
    /// 0.5 (0.9 / 3 + 0.1 * 2/3)) = (19/60, 11/60) / ... = (19/30, 11/30). Backward: b1 = (1, 1),
    /// b0 = (0.9 * 0.5 + 0.1 * 0.5, same) = equal, so gamma0 = a0. Viterbi: a, a.
    #[test]
    fn the_posterior_by_hand() {
        let lp = vec![
            vec![0.5f64.ln(), 0.5f64.ln()],
            vec![0.25f64.ln(), 0.5f64.ln()],
        ];
        let settings = SegmentSettings {
            switch: Switch::Fixed(0.1),
            floor: 0.0,
            ..SegmentSettings::default()
        };
        let s = segment_emissions(vec!["a".into(), "b".into()], &lp, 5, &settings).unwrap();
        let close = |x: f64, y: f64| (x - y).abs() < 1e-12;
        assert!(close(s.posterior_at(0)[0], 2.0 / 3.0), "{:?}", s.posterior);
        assert!(
            close(s.posterior_at(1)[0], 19.0 / 30.0),
            "{:?}",
            s.posterior
        );
        assert_eq!(s.segments.len(), 1);
        assert_eq!((s.segments[0].start, s.segments[0].end), (0, 2));
        assert!(close(
            s.segments[0].confidence,
            (2.0 / 3.0 + 19.0 / 30.0) / 2.0
        ));
    }

    #[test]
    fn one_behaviour_is_one_segment() {
        let lp = vec![vec![-1.0, -3.0, f64::NEG_INFINITY, -0.5]];
        let s =
            segment_emissions(vec!["only".into()], &lp, 5, &SegmentSettings::default()).unwrap();
        assert_eq!(s.segments, vec![seg(0, 4, "only")]);
        assert!(s.posterior.iter().all(|&p| p == 1.0));
    }

    #[test]
    fn a_learned_switch_matches_the_number_of_switches() {
        // Three switches over 4000 steps of two clearly different behaviours.
        let n = 4000;
        let lp = favouring(n, |t| (t / 1000) % 2, 0.8, 0.2);
        let settings = SegmentSettings {
            switch: Switch::Learned,
            ..SegmentSettings::default()
        };
        let s = segment_emissions(vec!["a".into(), "b".into()], &lp, 5, &settings).unwrap();
        let expected = 3.0 / (n - 1) as f64;
        assert!(
            s.switch > expected / 2.0 && s.switch < expected * 2.0,
            "{} vs {expected}",
            s.switch
        );
        assert_eq!(s.segments.len(), 4, "{:?}", s.segments);
    }

    #[test]
    fn bad_settings_and_shapes_are_refused() {
        let lp = two_behaviours();
        let labels = || vec!["a".to_owned(), "b".to_owned()];
        for (switch, floor) in [(0.0, 0.01), (1.0, 0.01), (0.1, 1.0), (0.1, -0.1)] {
            let settings = SegmentSettings {
                switch: Switch::Fixed(switch),
                floor,
                ..SegmentSettings::default()
            };
            assert!(segment_emissions(labels(), &lp, 5, &settings).is_err());
        }
        let unbounded = SegmentSettings {
            min_length: 0,
            ..SegmentSettings::default()
        };
        let err = segment_emissions(labels(), &lp, 5, &unbounded)
            .unwrap_err()
            .to_string();
        assert!(err.contains("min_length"), "{err}");
        let short = vec![lp[0].clone(), lp[1][..5].to_vec()];
        let err = segment_emissions(labels(), &short, 5, &SegmentSettings::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("10 and 5"), "{err}");
        assert!(segment_emissions(vec![], &[], 5, &SegmentSettings::default()).is_err());
    }

    #[test]
    fn frame_accuracy_and_boundary_f1_by_hand() {
        let truth = [seg(0, 100, "a"), seg(100, 250, "b"), seg(250, 300, "a")];
        let found = [seg(0, 105, "a"), seg(105, 300, "b")];
        // steps 100..105 and 250..300 wrong: 55 of 300
        assert!((frame_accuracy(&truth, &found) - 245.0 / 300.0).abs() < 1e-12);
        // one of two true boundaries found (100 ~ 105), and the one found is right: P 1, R 1/2
        assert!((boundary_f1(&truth, &found, 10) - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(boundary_f1(&truth, &found, 4), 0.0);
        assert_eq!(boundary_f1(&truth[..1], &found[..1], 10), 1.0);
        assert_eq!(frame_accuracy(&truth, &truth), 1.0);
        // Nothing found for a trace of 300 steps is all wrong, not vacuously right.
        assert_eq!(frame_accuracy(&truth, &[]), 0.0);
        assert_eq!(frame_accuracy(&[], &[]), 1.0);
        // The runs of per-step labels, and a trace's `behaviour` column, as segments.
        let labels = ["a", "a", "b", "a"];
        let runs = label_runs(labels);
        assert_eq!(runs, [seg(0, 2, "a"), seg(2, 3, "b"), seg(3, 4, "a")]);
        let mut t = Trace {
            observations: vec![
                crate::trace::Observation::new(
                    crate::world::Perception::new(0),
                    crate::world::Action::UP
                );
                4
            ],
            ..Trace::default()
        };
        assert_eq!(true_segments(&t), None);
        t.meta.behaviour = vec![
            crate::trace::Span {
                start: 0,
                label: "a".into(),
            },
            crate::trace::Span {
                start: 2,
                label: "b".into(),
            },
        ];
        assert_eq!(true_segments(&t).unwrap(), [seg(0, 2, "a"), seg(2, 4, "b")]);
    }

    use crate::agents::{ActionDist, Context, MemoryModel, Policy, dist_of};
    use crate::learn::{Score, Structure};
    use crate::trace::Observation;
    use crate::world::{Action, Perception, Schema};

    /// `Fixed`: the same distribution over the actions at every step. `Learns`: `P(up)` by
    /// Laplace's rule over the weighted earlier steps, the rest shared evenly by the other four
    /// actions.
    enum Coin {
        Fixed([f64; 5]),
        Learns,
    }
    struct Mock {
        label: &'static str,
        coin: Coin,
    }
    impl Policy for Mock {
        fn label(&self) -> &str {
            self.label
        }
        fn memory(&self) -> MemoryModel {
            MemoryModel::MODEL1
        }
        fn distribution(&self, _: Context) -> ActionDist {
            match self.coin {
                Coin::Fixed(p) => dist_of(&p),
                Coin::Learns => dist_of(&[0.5, 0.125, 0.125, 0.125, 0.125]),
            }
        }
        fn is_stochastic(&self) -> bool {
            true
        }
        fn schema(&self) -> std::sync::Arc<Schema> {
            Schema::shared_bits4()
        }
    }
    struct MockSteps<'a> {
        mock: &'a Mock,
        trace: &'a Trace,
    }
    impl Reweighable for MockSteps<'_> {
        fn log_probs(&mut self, range: std::ops::Range<usize>, weights: &[f64], out: &mut [f64]) {
            let (mut ups, mut all) = (0.0, 0.0);
            let steps = self.trace.observations[range].iter().zip(weights);
            for ((o, &w), lp) in steps.zip(out) {
                let is_up = o.action == Action::UP;
                let p = match self.mock.coin {
                    Coin::Fixed(p) => p[o.action.code() as usize],
                    Coin::Learns => {
                        let up = (1.0 + ups) / (2.0 + all);
                        if is_up { up } else { (1.0 - up) / 4.0 }
                    }
                };
                ups += if is_up { w } else { 0.0 };
                all += w;
                *lp = p.ln();
            }
        }
    }
    impl SequenceModel for Mock {
        fn score(&self, trace: &Trace) -> Score {
            Score {
                log_prob: self.step_log_probs(trace).iter().sum(),
                observations: trace.len(),
                transitions: trace.len(),
            }
        }
        fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
            self.weighted_step_log_probs(trace, &vec![1.0; trace.len()])
        }
        fn reweighable<'a>(&'a self, trace: &'a Trace) -> Box<dyn Reweighable + 'a> {
            Box::new(MockSteps { mock: self, trace })
        }
        fn adapts(&self) -> bool {
            matches!(self.coin, Coin::Learns)
        }
        fn structure(&self) -> Structure {
            Structure {
                states: None,
                shape: String::new(),
            }
        }
    }

    /// 60 `down`s by a behaviour that moves down (`P(down) = 0.9`, 0.025 each other action), then
    /// 60 `up`s by one that learns. Scored over the whole trace, the learner has learned the downs
    /// as its own and loses the first up to the down mover, whose `P(up) = 0.025` beats its
    /// `1/62`: the switch is found late. Adapting only to the steps the posterior gives it, it
    /// meets the ups nearly fresh and the switch is found exactly.
    #[test]
    fn a_model_that_adapts_learns_only_its_own_steps() {
        let act = |a: Action| Observation::new(Perception::default(), a);
        let mut observations = vec![act(Action::DOWN); 60];
        observations.extend(vec![act(Action::UP); 60]);
        let trace = Trace {
            observations,
            ..Trace::default()
        };
        let down = Mock {
            label: "down",
            coin: Coin::Fixed([0.025, 0.9, 0.025, 0.025, 0.025]),
        };
        let learns = Mock {
            label: "learns",
            coin: Coin::Learns,
        };
        let models: [&dyn SequenceModel; 2] = [&down, &learns];
        let settings = SegmentSettings::default();
        let once: Vec<Vec<f64>> = models.iter().map(|m| m.step_log_probs(&trace)).collect();
        let late =
            segment_emissions(vec!["down".into(), "learns".into()], &once, 5, &settings).unwrap();
        assert_eq!(late.segments.len(), 2, "{:?}", late.segments);
        assert!(late.segments[1].start > 60, "{:?}", late.segments);
        let s = segment(&models, &trace, &settings).unwrap();
        assert_eq!(s.segments, {
            let mut exact = vec![seg(0, 60, "down"), seg(60, 120, "learns")];
            for (e, got) in exact.iter_mut().zip(&s.segments) {
                e.confidence = got.confidence;
            }
            exact
        });
        assert!(s.posterior_at(59)[0] > 0.5 && s.posterior_at(60)[1] > 0.5);
        // No rounds: the one pass, every step counted.
        let one = SegmentSettings {
            rounds: 0,
            ..settings
        };
        assert_eq!(
            segment(&models, &trace, &one).unwrap().segments,
            late.segments
        );
        // Without a model that adapts, `segment` is one pass over the models' scores.
        let fixed = Mock {
            label: "up",
            coin: Coin::Fixed([0.6, 0.1, 0.1, 0.1, 0.1]),
        };
        let models: [&dyn SequenceModel; 2] = [&down, &fixed];
        let once: Vec<Vec<f64>> = models.iter().map(|m| m.step_log_probs(&trace)).collect();
        let direct =
            segment_emissions(vec!["down".into(), "up".into()], &once, 5, &settings).unwrap();
        let s = segment(&models, &trace, &settings).unwrap();
        assert_eq!(
            (s.segments, s.posterior),
            (direct.segments, direct.posterior)
        );
    }
}
