//! Recognition: score a trace against one automaton per candidate behaviour and name the closest.

use crate::learn::{Score, SequenceModel};
use crate::trace::Trace;
use serde::{Deserialize, Serialize};

/// The base of the logarithm in the distance `R = -(1/m) log P`. The thesis does not state its base;
/// natural logs are our default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LogBase {
    #[default]
    E,
    Two,
}

impl LogBase {
    /// Converts a natural-log quantity into this base.
    pub fn from_ln(self, ln_value: f64) -> f64 {
        match self {
            LogBase::E => ln_value,
            LogBase::Two => ln_value / std::f64::consts::LN_2,
        }
    }
}

/// What the log-likelihood is divided by in the distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Divisor {
    /// The trace length `m`, as Equation (6) is written.
    #[default]
    Observations,
    /// The number of transition factors: what the thesis's printed tables imply (its constant
    /// Walk columns, `10.0088` and `12.0089`, are `log2(1024)` and `log2(4096)` plus `log2(iota)`
    /// spread over the 1498 transitions of a 1500-observation trace).
    Transitions,
}

/// How a score becomes a distance: the logarithm's base and the divisor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct DistanceSetting {
    pub log_base: LogBase,
    pub divisor: Divisor,
}

impl DistanceSetting {
    /// The thesis's reading: base-2 logs over the transitions.
    pub const THESIS: DistanceSetting = DistanceSetting {
        log_base: LogBase::Two,
        divisor: Divisor::Transitions,
    };
}

/// Equation (6): `R = -(1/m) log P(trace)`, the per-observation negative log-likelihood (with the
/// base and divisor of `setting`). Lower is closer. A trace with nothing to divide by has distance 0.
pub fn distance(model: &dyn SequenceModel, trace: &Trace, setting: DistanceSetting) -> f64 {
    distance_of(&model.score(trace), setting)
}

/// [`distance`] of a score already computed.
fn distance_of(score: &Score, setting: DistanceSetting) -> f64 {
    let n = match setting.divisor {
        Divisor::Observations => score.observations,
        Divisor::Transitions => score.transitions,
    };
    if n == 0 {
        return 0.0;
    }
    setting.log_base.from_ln(-score.log_prob / n as f64)
}

/// The outcome of recognising one trace.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recognition {
    /// Each candidate's label and distance, in the order the candidates were given.
    pub distances: Vec<(String, f64)>,
    /// The label of the closest candidate (the first of them on a tie).
    pub answer: String,
    /// Every label at the minimal distance; more than one means a tie, which we report, not hide.
    pub tied: Vec<String>,
    /// Number of observations in the trace.
    pub observations: usize,
}

/// Scores `trace` against every candidate and names the one of least distance (argmax likelihood).
///
/// # Panics
/// If `models` is empty.
pub fn recognize(
    models: &[&dyn SequenceModel],
    trace: &Trace,
    setting: DistanceSetting,
) -> Recognition {
    assert!(
        !models.is_empty(),
        "recognition needs at least one candidate model"
    );
    let distances: Vec<(String, f64)> = models
        .iter()
        .map(|m| (m.label().to_owned(), distance(*m, trace, setting)))
        .collect();
    closest(distances, trace.len())
}

/// [`recognize`] and what an experiment reads of the trace's posteriors ([`OnlineReading`]), each
/// model scoring the trace once ([`SequenceModel::score_and_steps`]): the same answer as
/// [`recognize`], `visit(t, posterior)` at the reading's steps with the posteriors of
/// [`for_each_posterior`] to the bit, and the followed candidate's
/// [`settles_after`](OnlineRecognition::settles_after).
///
/// # Panics
/// If `models` is empty.
pub fn recognize_online(
    models: &[&dyn SequenceModel],
    trace: &Trace,
    setting: DistanceSetting,
    reading: &OnlineReading,
    visit: impl FnMut(usize, &[f64]),
) -> (Recognition, Option<usize>) {
    assert!(
        !models.is_empty(),
        "recognition needs at least one candidate model"
    );
    let (scores, steps): (Vec<Score>, Vec<Vec<f64>>) =
        models.iter().map(|m| m.score_and_steps(trace)).unzip();
    let settles = read_posteriors(&steps, trace.len(), reading, visit);
    let distances = models
        .iter()
        .zip(&scores)
        .map(|(m, s)| (m.label().to_owned(), distance_of(s, setting)))
        .collect();
    (closest(distances, trace.len()), settles)
}

/// What [`recognize_online`] reads of a trace's posteriors: the whole posterior at a few steps,
/// and when one candidate's posterior settles above a threshold.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineReading {
    /// The steps (from 0, ascending) after which the whole posterior is visited.
    pub at: Vec<usize>,
    /// The candidate whose posterior is followed.
    pub candidate: usize,
    /// The posterior it must keep to count as settled, in (0, 1).
    pub threshold: f64,
}

/// The candidate of least distance, and every one tied with it.
fn closest(distances: Vec<(String, f64)>, observations: usize) -> Recognition {
    let best = distances.iter().map(|d| d.1).fold(f64::INFINITY, f64::min);
    let tied: Vec<String> = distances
        .iter()
        .filter(|d| d.1 == best)
        .map(|d| d.0.clone())
        .collect();
    Recognition {
        answer: tied[0].clone(),
        distances,
        tied,
        observations,
    }
}

impl Recognition {
    /// The answer as `lfo recognize --json` prints it (one object per episode): `answer`,
    /// `distances` (label to distance), `observations`, `tied`, `episode`, `unseen_values` (values
    /// of the file the schema does not list), and with `online` (its posteriors and the threshold)
    /// `online: {labels, posterior, settles_after}`. The CLI and the Python package both print it.
    pub fn to_json(
        &self,
        online: Option<(&OnlineRecognition, f64)>,
        episode: Option<&str>,
        unseen_values: usize,
    ) -> serde_json::Value {
        use serde_json::{Map, Value, json};
        let distances: Map<String, Value> = self
            .distances
            .iter()
            .map(|(l, d)| (l.clone(), json!(d)))
            .collect();
        let mut doc = json!({
            "answer": self.answer,
            "distances": distances,
            "observations": self.observations,
            "tied": self.tied,
            "episode": episode,
            "unseen_values": unseen_values,
        });
        if let Some((o, threshold)) = online {
            let settles: Map<String, Value> = o
                .labels
                .iter()
                .enumerate()
                .map(|(k, l)| (l.clone(), json!(o.settles_after(k, threshold))))
                .collect();
            doc["online"] =
                json!({ "labels": o.labels, "posterior": o.posterior, "settles_after": settles });
        }
        doc
    }
}

/// Online recognition: the posterior over the candidates after each observation (uniform prior).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OnlineRecognition {
    pub labels: Vec<String>,
    /// `posterior[t][k]`: the probability of candidate `k` after observations `0..=t`.
    pub posterior: Vec<Vec<f64>>,
}

impl OnlineRecognition {
    /// The number of observations after which candidate `k`'s posterior stays above `threshold` to
    /// the end of the trace; `None` if it is not above it at the end.
    pub fn settles_after(&self, k: usize, threshold: f64) -> Option<usize> {
        let mut first = None;
        for (t, p) in self.posterior.iter().enumerate().rev() {
            if p[k] > threshold {
                first = Some(t + 1);
            } else {
                break;
            }
        }
        first
    }
}

/// Bayes' rule observation by observation: the log-posterior of each candidate is its prefix
/// log-likelihood (see [`SequenceModel::step_log_probs`]) plus the uniform log-prior, normalised
/// with the log-sum-exp trick so long traces do not underflow.
pub fn online_recognition(models: &[&dyn SequenceModel], trace: &Trace) -> OnlineRecognition {
    let mut posterior = Vec::with_capacity(trace.len());
    for_each_posterior(models, trace, |_, p| posterior.push(p.to_vec()));
    OnlineRecognition {
        labels: models.iter().map(|m| m.label().to_owned()).collect(),
        posterior,
    }
}

/// A little below `ln(2^-1022)` = -708.396, `ln` of the least normal number: `exp` of anything
/// lower is subnormal or 0, and the posterior pass writes 0 there instead. The leader's weight is
/// `exp(0) = 1`, so the total the weights are divided by is at least 1 and a subnormal adds
/// nothing to it: only a posterior that would itself be below `2^-1022` reads 0. Why: the
/// library's `exp` takes a slow path (it sets `errno`) for a subnormal result, and on a long trace
/// each candidate falling behind passes through that range (measured: `lfo experiment
/// recognition` 3.34 s with the old bound of -746, 3.11 s with this one).
const UNDERFLOW: f64 = -708.4;

/// The posteriors of [`online_recognition`] one observation at a time, without keeping them:
/// `visit(t, posterior)` after observation `t` (from 0). The same arithmetic, so the same numbers
/// to the last bit; an experiment that needs a few readings of each trace's posteriors saves the
/// allocation of all of them.
pub fn for_each_posterior(
    models: &[&dyn SequenceModel],
    trace: &Trace,
    visit: impl FnMut(usize, &[f64]),
) {
    let steps: Vec<Vec<f64>> = models.iter().map(|m| m.step_log_probs(trace)).collect();
    posteriors(&steps, trace.len(), visit);
}

/// The posterior pass over each candidate's step log-probabilities (`steps[k][t]`, `n` steps).
fn posteriors(steps: &[Vec<f64>], n: usize, mut visit: impl FnMut(usize, &[f64])) {
    let mut cumulative = vec![0.0; steps.len()];
    let mut posterior = vec![0.0; steps.len()];
    for t in 0..n {
        for (c, s) in cumulative.iter_mut().zip(steps) {
            *c += s[t];
        }
        posterior_of(&cumulative, &mut posterior);
        visit(t, &posterior);
    }
}

/// The posterior of candidates whose log-likelihoods so far are `cumulative` (uniform prior).
fn posterior_of(cumulative: &[f64], posterior: &mut [f64]) {
    let max = cumulative.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    for (w, c) in posterior.iter_mut().zip(cumulative) {
        // Below `ln` of the least subnormal `exp` is exactly 0: on a long trace most candidates
        // fall that far behind within a few hundred observations, and `exp` is most of the pass.
        let gap = c - max;
        *w = if gap < UNDERFLOW { 0.0 } else { gap.exp() };
    }
    let total: f64 = posterior.iter().sum();
    for w in posterior.iter_mut() {
        *w /= total;
    }
}

/// A posterior that is not above the threshold (a NaN one is not).
fn not_above(p: f64, threshold: f64) -> bool {
    p <= threshold || p.is_nan()
}

/// Nats of slack in [`read_posteriors`]' bounds, far above the rounding of the posterior's few
/// operations, so that a step the bounds decide is one the posterior decides the same way.
const BOUND_SLACK: f64 = 0.5;

/// The pass of [`posteriors`] for an [`OnlineReading`]: the whole posterior at the reading's steps
/// only, and the followed candidate's settling point. Between the readings the posterior is not
/// needed, only whether the candidate's is above the threshold, and that is mostly decided by its
/// lead `l` over the best other candidate: with `K` candidates its posterior is at least
/// `1 / (1 + (K - 1) e^-l)` and at most `1 / (1 + e^-l)`, so it is above the threshold `h` when
/// `l > ln(h / (1 - h)) + ln(K - 1)` and not above it when `l < ln(h / (1 - h))`. Only in between
/// (or when a score is not finite) is the posterior computed, by [`posterior_of`] as everywhere
/// else, so the answer is the full pass's. Why: the `exp` of every candidate at every step cost
/// about a tenth of the default reproduction's recognition phase (5.6 s to 5.0 s on one thread).
fn read_posteriors(
    steps: &[Vec<f64>],
    n: usize,
    reading: &OnlineReading,
    mut visit: impl FnMut(usize, &[f64]),
) -> Option<usize> {
    let k = reading.candidate;
    let h = reading.threshold;
    let odds = (h / (1.0 - h)).ln();
    let surely_not_above = odds - BOUND_SLACK;
    let surely_above = odds + (steps.len().saturating_sub(1).max(1) as f64).ln() + BOUND_SLACK;
    let mut cumulative = vec![0.0; steps.len()];
    let mut posterior = vec![0.0; steps.len()];
    let mut at = reading.at.iter().copied().peekable();
    let mut last_not_above = None;
    for t in 0..n {
        let mut other = f64::NEG_INFINITY;
        let mut nan = false;
        for (j, (c, s)) in cumulative.iter_mut().zip(steps).enumerate() {
            *c += s[t];
            nan |= c.is_nan();
            if j != k {
                other = other.max(*c);
            }
        }
        let read = at.peek() == Some(&t);
        let lead = cumulative[k] - other;
        let not_above = if read || nan || !lead.is_finite() {
            posterior_of(&cumulative, &mut posterior);
            if read {
                visit(t, &posterior);
                while at.peek() == Some(&t) {
                    at.next();
                }
            }
            not_above(posterior[k], h)
        } else if lead > surely_above {
            false
        } else if lead < surely_not_above {
            true
        } else {
            posterior_of(&cumulative, &mut posterior);
            not_above(posterior[k], h)
        };
        if not_above {
            last_not_above = Some(t);
        }
    }
    // As `OnlineRecognition::settles_after`: the observations after which the posterior stays
    // above the threshold to the end; none when it is not above it at the end.
    match last_not_above {
        _ if n == 0 => None,
        Some(b) if b + 1 == n => None,
        b => Some(b.map_or(1, |b| b + 2)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_is_subnormal_below_the_underflow_bound() {
        // The posterior pass writes 0 below it in place of `exp`, a number that adds nothing to a
        // total of at least 1; just above it `exp` is a normal number.
        assert!(UNDERFLOW.exp() < f64::MIN_POSITIVE);
        assert_eq!(1.0 + UNDERFLOW.exp(), 1.0);
        assert!((UNDERFLOW + 0.01).exp() >= f64::MIN_POSITIVE);
    }

    /// One pass gives what the two calls give: the same distances, answer and ties, the same
    /// posteriors at the steps read, and the followed candidate's settling point.
    #[test]
    fn online_recognition_in_one_pass_is_recognition_and_the_posteriors() {
        let (a, b, a2) = (biased("a", 0.6), biased("b", 0.3), biased("a2", 0.6));
        let models: [&dyn SequenceModel; 3] = [&b, &a, &a2];
        let mut trace = ups(50);
        for (t, o) in trace.observations.iter_mut().enumerate() {
            if t % 3 == 0 {
                o.action = Action::LEFT;
            }
        }
        let online = online_recognition(&models, &trace);
        let at = vec![0, 7, 8, 49];
        for setting in [DistanceSetting::default(), DistanceSetting::THESIS] {
            for (candidate, threshold) in [(1, 0.4), (0, 0.2), (2, 0.2), (0, 0.9)] {
                let reading = OnlineReading {
                    at: at.clone(),
                    candidate,
                    threshold,
                };
                let mut got = Vec::new();
                let (r, settles) = recognize_online(&models, &trace, setting, &reading, |t, p| {
                    got.push((t, p.to_vec()))
                });
                assert_eq!(r, recognize(&models, &trace, setting));
                assert_eq!(r.tied, vec!["a".to_owned(), "a2".to_owned()]);
                let want: Vec<(usize, Vec<f64>)> = at
                    .iter()
                    .map(|&t| (t, online.posterior[t].clone()))
                    .collect();
                assert_eq!(got, want);
                assert_eq!(settles, online.settles_after(candidate, threshold));
            }
        }
        // `a` and `a2` share the lead and settle just below 1/2; `b` falls away.
        let reading = |candidate, threshold| OnlineReading {
            at: Vec::new(),
            candidate,
            threshold,
        };
        let settles = |c, h| {
            recognize_online(
                &models,
                &trace,
                DistanceSetting::default(),
                &reading(c, h),
                |_, _| {},
            )
            .1
        };
        assert!(settles(1, 0.4).is_some());
        assert_eq!(settles(1, 0.5), None);
        assert_eq!(settles(0, 0.2), None);
    }

    /// Random step log-probabilities, the impossible step (`-inf`), leads far past the underflow
    /// bound, thresholds near 0 and 1: the bounded pass visits the full pass's posteriors at the
    /// steps asked for and settles where [`OnlineRecognition::settles_after`] does.
    #[test]
    fn the_bounded_posterior_pass_reads_what_the_full_pass_computes() {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, TestRunner};
        let step = prop_oneof![
            8 => -6.0f64..0.0,
            1 => Just(0.0),
            1 => Just(f64::NEG_INFINITY),
            1 => -900.0f64..-700.0,
        ];
        let case = (1usize..6, 0usize..40).prop_flat_map(move |(k, n)| {
            (
                proptest::collection::vec(proptest::collection::vec(step.clone(), n), k),
                0..k,
                prop_oneof![0.0f64..1.0, Just(1e-9), Just(1.0 - 1e-9), Just(0.5)],
                proptest::collection::btree_set(0..n.max(1), 0..4),
            )
        });
        let mut runner = TestRunner::new(Config::with_cases(512));
        runner
            .run(&case, |(steps, candidate, threshold, at)| {
                let threshold = threshold.clamp(1e-12, 1.0 - 1e-12);
                let n = steps[0].len();
                let mut full = Vec::new();
                posteriors(&steps, n, |_, p| full.push(p.to_vec()));
                let want_settles = OnlineRecognition {
                    labels: Vec::new(),
                    posterior: full.clone(),
                }
                .settles_after(candidate, threshold);
                let at: Vec<usize> = at.into_iter().filter(|&t| t < n).collect();
                let reading = OnlineReading {
                    at: at.clone(),
                    candidate,
                    threshold,
                };
                let mut got = Vec::new();
                let settles =
                    read_posteriors(&steps, n, &reading, |t, p| got.push((t, p.to_vec())));
                let want: Vec<(usize, Vec<f64>)> =
                    at.iter().map(|&t| (t, full[t].clone())).collect();
                // Bitwise, NaN included.
                let bits = |v: &[(usize, Vec<f64>)]| -> Vec<(usize, Vec<u64>)> {
                    v.iter()
                        .map(|(t, p)| (*t, p.iter().map(|x| x.to_bits()).collect()))
                        .collect()
                };
                prop_assert_eq!(bits(&got), bits(&want));
                prop_assert_eq!(settles, want_settles);
                Ok(())
            })
            .unwrap();
    }
    use crate::agents::{ActionDist, Context, MemoryModel, Policy};
    use crate::learn::Structure;
    use crate::trace::Observation;
    use crate::world::{Action, Perception};

    /// Gives every `up` probability `p_up` and every other action `(1 - p_up) / 4`.
    struct Biased {
        label: &'static str,
        p_up: f64,
    }
    impl Policy for Biased {
        fn label(&self) -> &str {
            self.label
        }
        fn memory(&self) -> MemoryModel {
            MemoryModel::MODEL1
        }
        fn distribution(&self, _: Context) -> ActionDist {
            let o = (1.0 - self.p_up) / 4.0;
            crate::agents::dist_of(&[self.p_up, o, o, o, o])
        }
        fn is_stochastic(&self) -> bool {
            true
        }
        fn schema(&self) -> std::sync::Arc<crate::world::Schema> {
            crate::world::Schema::shared_bits4()
        }
    }
    impl SequenceModel for Biased {
        fn score(&self, trace: &Trace) -> Score {
            Score {
                log_prob: self.step_log_probs(trace).iter().sum(),
                observations: trace.len(),
                transitions: trace.len(),
            }
        }
        fn step_log_probs(&self, trace: &Trace) -> Vec<f64> {
            trace
                .observations
                .iter()
                .map(|o| self.distribution(Context(0))[o.action.code() as usize].ln())
                .collect()
        }
        fn structure(&self) -> Structure {
            Structure {
                states: None,
                shape: MemoryModel::MODEL1.shape(),
            }
        }
    }

    fn biased(label: &'static str, p_up: f64) -> Biased {
        Biased { label, p_up }
    }

    fn ups(n: usize) -> Trace {
        let o = Observation::new(Perception::default(), Action::UP);
        Trace {
            observations: vec![o; n],
            ..Trace::default()
        }
    }

    #[test]
    fn distance_is_mean_negative_log_likelihood() {
        let m = biased("b", 0.5);
        let e = DistanceSetting::default();
        let two = DistanceSetting {
            log_base: LogBase::Two,
            ..e
        };
        assert!((distance(&m, &ups(10), e) - 2f64.ln()).abs() < 1e-12);
        assert!((distance(&m, &ups(10), two) - 1.0).abs() < 1e-12);
        assert_eq!(distance(&m, &ups(0), e), 0.0);
    }

    #[test]
    fn the_likeliest_model_wins_and_ties_are_reported() {
        let (a, b, a2) = (biased("a", 0.9), biased("b", 0.2), biased("a2", 0.9));
        let r = recognize(&[&b, &a], &ups(5), DistanceSetting::default());
        assert_eq!(r.answer, "a");
        assert_eq!(r.tied, vec!["a".to_owned()]);
        assert_eq!(r.distances[0].0, "b");
        let r = recognize(&[&a, &b, &a2], &ups(5), DistanceSetting::default());
        assert_eq!(r.tied, vec!["a".to_owned(), "a2".to_owned()]);
    }

    #[test]
    fn online_posterior_by_hand() {
        let (a, b) = (biased("a", 0.8), biased("b", 0.2));
        let online = online_recognition(&[&a, &b], &ups(4));
        // after t ups: P(a) = 0.8^t / (0.8^t + 0.2^t) = 4^t / (4^t + 1)
        for (t, p) in online.posterior.iter().enumerate() {
            let r = 4f64.powi(t as i32 + 1);
            assert!((p[0] - r / (r + 1.0)).abs() < 1e-12);
            assert!((p[0] + p[1] - 1.0).abs() < 1e-12);
        }
        // 0.8, 0.941, 0.985, 0.996: above 0.95 from the third observation on.
        assert_eq!(online.settles_after(0, 0.95), Some(3));
        assert_eq!(online.settles_after(1, 0.95), None);
    }
}
