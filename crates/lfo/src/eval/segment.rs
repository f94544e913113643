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
//! A model that adapts to the trace it scores ([`SequenceModel::adapts`]: `ctx`'s prequential
//! score) is scored again in rounds, each time adapting only to the steps the last posterior gives
//! it (the expected counts of expectation-maximisation), until the segments stop changing: else it
//! learns the other behaviours' steps as its own (docs/experiments.md has the measurements).

use crate::error::{Error, Result};
use crate::learn::SequenceModel;
use crate::trace::Trace;
use serde::{Deserialize, Serialize};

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
    /// last posterior gives it (0: one pass, every model adapting to every step).
    pub rounds: usize,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        SegmentSettings {
            switch: Switch::Fixed(0.001),
            floor: 0.01,
            rounds: ADAPT_ROUNDS,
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
    let mut emissions: Vec<Vec<f64>> = models.iter().map(|m| m.step_log_probs(trace)).collect();
    let mut answer = segment_emissions(labels.clone(), &emissions, actions, settings)?;
    if settings.rounds == 0 || !models.iter().any(|m| m.adapts()) {
        return Ok(answer);
    }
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
                emissions[j] = m.weighted_step_log_probs(trace, &own);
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
    Ok(answer)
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
    let scaled = scaled_emissions(log_probs, n, actions.max(1), settings.floor);
    let switch = match settings.switch {
        Switch::Fixed(s) => s,
        Switch::Learned => learn_switch(&scaled, k, n),
    };
    let path = viterbi(&scaled, k, n, switch);
    let posterior = forward_backward(&scaled, k, n, switch).0;
    let mut segments = label_runs(path.iter().map(|&state| labels[state].as_str()));
    for s in &mut segments {
        let state = path[s.start];
        let sum: f64 = (s.start..s.end).map(|t| posterior[t * k + state]).sum();
        s.confidence = sum / (s.end - s.start) as f64;
    }
    Ok(Segmentation {
        labels,
        segments,
        posterior,
        switch,
    })
}

/// The runs of equal labels in `labels` (one per step, in order), as segments of confidence 1.
pub fn label_runs<'a>(labels: impl IntoIterator<Item = &'a str>) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for (t, label) in labels.into_iter().enumerate() {
        match out.last_mut() {
            Some(s) if s.label == label => s.end = t + 1,
            _ => out.push(Segment {
                start: t,
                end: t + 1,
                label: label.to_owned(),
                confidence: 1.0,
            }),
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
            .map(|(s, end)| Segment {
                start: s.start,
                end,
                label: s.label.clone(),
                confidence: 1.0,
            })
            .collect(),
    )
}

/// Each step's emissions `(1 - floor) P + floor / |Y|`, divided by the step's largest so that they
/// lie in (0, 1], step-major (`[t * K + k]`). Only ratios within a step matter to the segments and
/// the posterior, and scaled values let Viterbi and forward-backward run on products with one
/// `exp` per entry and no logarithm. With `floor = 0` the exponent is shifted by the step's largest
/// log-probability first, so that steps every behaviour finds unlikely do not underflow; a step no
/// behaviour gives any probability tells nothing (all ones).
fn scaled_emissions(log_probs: &[Vec<f64>], n: usize, actions: usize, floor: f64) -> Vec<f64> {
    let k = log_probs.len();
    let mut out = Vec::with_capacity(n * k);
    let mut step = vec![0.0; k];
    let (keep, uniform) = (1.0 - floor, floor / actions as f64);
    for t in 0..n {
        for (v, row) in step.iter_mut().zip(log_probs) {
            *v = row[t];
        }
        if floor > 0.0 {
            for v in step.iter_mut() {
                *v = keep * v.exp() + uniform;
            }
        } else {
            let max = step.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if max == f64::NEG_INFINITY {
                step.fill(1.0);
            } else {
                for v in step.iter_mut() {
                    *v = (*v - max).exp();
                }
            }
        }
        let inv = 1.0 / step.iter().copied().fold(0.0, f64::max);
        out.extend(step.iter().map(|v| v * inv));
    }
    out
}

/// The most likely label of every step: max-product on the scaled emissions, each step's scores
/// divided by their largest (the path does not change, and nothing underflows that could still win).
/// Ties keep the behaviour (staying wins over switching) and then go to the lower index, so the
/// answer is stable.
fn viterbi(scaled: &[f64], k: usize, n: usize, switch: f64) -> Vec<usize> {
    if n == 0 {
        return Vec::new();
    }
    let (stay, go) = if k == 1 {
        (1.0, 0.0)
    } else {
        (1.0 - switch, switch / (k - 1) as f64)
    };
    let mut delta: Vec<f64> = scaled[..k].to_vec();
    let mut next = vec![0.0; k];
    let mut back = vec![0u16; n * k];
    for t in 1..n {
        // The best and second best of the previous step, for "the best other than j" (the first
        // of equals). With one behaviour the second is never used (`go` is 0).
        let (mut b1, mut b2) = (0usize, 0usize);
        let (mut m1, mut m2) = (delta[0], f64::NEG_INFINITY);
        for (j, &v) in delta.iter().enumerate().skip(1) {
            if v > m1 {
                (b2, m2, b1, m1) = (b1, m1, j, v);
            } else if v > m2 {
                (b2, m2) = (j, v);
            }
        }
        let e = &scaled[t * k..(t + 1) * k];
        let from = &mut back[t * k..(t + 1) * k];
        let mut top = 0.0f64;
        for j in 0..k {
            let (other, best_other) = if j == b1 { (b2, m2) } else { (b1, m1) };
            let kept = delta[j] * stay;
            let (score, src) = if best_other * go > kept {
                (best_other * go, other)
            } else {
                (kept, j)
            };
            next[j] = score * e[j];
            from[j] = src as u16;
            top = top.max(next[j]);
        }
        if top > 0.0 {
            let inv = 1.0 / top;
            for v in next.iter_mut() {
                *v *= inv;
            }
        }
        std::mem::swap(&mut delta, &mut next);
    }
    let mut state = (0..k).fold(0, |b, j| if delta[j] > delta[b] { j } else { b });
    let mut path = vec![0; n];
    for t in (0..n).rev() {
        path[t] = state;
        state = usize::from(back[t * k + state]);
    }
    path
}

/// The posterior of every step (`[t * K + k]`), and the expected number of switches (for EM).
fn forward_backward(scaled: &[f64], k: usize, n: usize, switch: f64) -> (Vec<f64>, f64) {
    if n == 0 {
        return (Vec::new(), 0.0);
    }
    let (stay, go) = if k == 1 {
        (1.0, 0.0)
    } else {
        (1.0 - switch, switch / (k - 1) as f64)
    };
    // Forward, each step normalised to sum 1.
    let mut alpha = Vec::with_capacity(n * k);
    alpha.extend_from_slice(&scaled[..k]);
    normalise(&mut alpha[..k]);
    for t in 1..n {
        let prev = (t - 1) * k;
        for j in 0..k {
            // The previous step sums to 1: the others' share is 1 - prev[j].
            let p = alpha[prev + j];
            alpha.push(scaled[t * k + j] * (stay * p + go * (1.0 - p)));
        }
        normalise(&mut alpha[t * k..]);
    }
    // Backward, normalised likewise; the posterior is alpha * beta, normalised, written over alpha
    // from the end (step t's alpha is not read again once step t is done). The expected switches
    // at step t are 1 - P(stay at t), from the same quantities.
    let mut beta = vec![1.0; k];
    let mut weighted = vec![0.0; k];
    let mut switches = 0.0;
    let mut posterior = alpha;
    for t in (0..n).rev() {
        let step = &mut posterior[t * k..(t + 1) * k];
        for j in 0..k {
            step[j] *= beta[j];
        }
        normalise(step);
        if t == 0 {
            break;
        }
        for j in 0..k {
            weighted[j] = scaled[t * k + j] * beta[j];
        }
        let total: f64 = weighted.iter().sum();
        let prev = &posterior[(t - 1) * k..t * k];
        let (mut kept, mut all) = (0.0, 0.0);
        for j in 0..k {
            kept += prev[j] * stay * weighted[j];
            all += (stay * prev[j] + go * (1.0 - prev[j])) * weighted[j];
            beta[j] = stay * weighted[j] + go * (total - weighted[j]);
        }
        if all > 0.0 {
            switches += 1.0 - kept / all;
        }
        normalise(&mut beta);
    }
    (posterior, switches)
}

/// Baum-Welch on the switch probability alone: the expected switches over the steps, until it
/// settles.
fn learn_switch(scaled: &[f64], k: usize, n: usize) -> f64 {
    if k == 1 || n < 2 {
        return SWITCH_RANGE.0;
    }
    let mut s = 0.001;
    for _ in 0..EM_ROUNDS {
        let switches = forward_backward(scaled, k, n, s).1;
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
    let total: f64 = v.iter().sum();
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

    fn seg(start: usize, end: usize, label: &str) -> Segment {
        Segment {
            start,
            end,
            label: label.into(),
            confidence: 1.0,
        }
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
        let side = |t: usize| (t / 1000) % 2;
        let lp: Vec<Vec<f64>> = (0..2)
            .map(|k| {
                (0..n)
                    .map(|t| {
                        if side(t) == k {
                            0.8f64.ln()
                        } else {
                            0.2f64.ln()
                        }
                    })
                    .collect()
            })
            .collect();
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
        fn weighted_step_log_probs(&self, trace: &Trace, weights: &[f64]) -> Vec<f64> {
            let (mut ups, mut all) = (0.0, 0.0);
            trace
                .observations
                .iter()
                .zip(weights)
                .map(|(o, &w)| {
                    let is_up = o.action == Action::UP;
                    let p = match self.coin {
                        Coin::Fixed(p) => p[o.action.code() as usize],
                        Coin::Learns => {
                            let up = (1.0 + ups) / (2.0 + all);
                            if is_up { up } else { (1.0 - up) / 4.0 }
                        }
                    };
                    ups += if is_up { w } else { 0.0 };
                    all += w;
                    p.ln()
                })
                .collect()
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
