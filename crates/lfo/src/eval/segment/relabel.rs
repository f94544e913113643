//! Relabelling: after the rounds, the labelling is improved on its own likelihood.
//!
//! The rounds adapt each model to the steps the posterior gives it, and settle where the labels
//! stop changing; that is a fixed point, not the best labelling. A labelling has a likelihood of
//! its own: every step's emission by its label's model adapted to exactly the earlier steps of
//! that label (the posterior predictive of each behaviour given its own segments), times the
//! segmentation model's prior on the labelling (stay and switch, and the shortest segment). This
//! module ascends it:
//! 1. *Moves*: a whole segment relabelled to another behaviour (to a neighbour's label it merges
//!    with it). Each move is first scored on a window, the segment and its two neighbours, with
//!    the counts of the steps before the window left out (cheap, and the same for every move of
//!    the window); the best moves of a sweep are then scored on the whole trace, exactly, and
//!    kept when the likelihood rises. Moves whose windows touch one kept this sweep wait for the
//!    next sweep, where they are scored again.
//! 2. *Viterbi*: the segments found again with every behaviour adapted to its steps in the
//!    labelling (boundaries move, short runs appear or vanish), kept when the likelihood rises.
//!
//! Every kept change raises the likelihood, so the search ends; it stops when a sweep and a
//! Viterbi pass change nothing, or after `rounds` of them. Measured on the default
//! reproduction's segmentation (docs/experiments.md): `ctx` on segments of 200 steps or more,
//! frame accuracy 0.909 to 0.929 and boundary F1 0.877 to 0.899.

use super::{SegmentSettings, Segmentation, Switch, segment_emissions, segments_of};
use crate::error::Result;
use crate::learn::Reweighable;
use crate::trace::Trace;
use std::collections::HashSet;
use std::ops::Range;

/// The steps `start..end` of one label, in order.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    start: usize,
    end: usize,
    label: usize,
}

fn runs(path: &[usize]) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (t, &label) in path.iter().enumerate() {
        match out.last_mut() {
            Some(r) if r.label == label => r.end = t + 1,
            _ => out.push(Run {
                start: t,
                end: t + 1,
                label,
            }),
        }
    }
    out
}

/// The likelihood of labellings of one trace: each behaviour's prepared scores, and the
/// segmentation model's floor and prior.
struct Labelling<'m> {
    steps: Vec<Box<dyn Reweighable + 'm>>,
    keep: f64,
    uniform: f64,
    /// `ln(1 - switch)` per step a segment lasts past its shortest length, and
    /// `ln(switch / (K - 1))` per switch.
    stay: f64,
    go: f64,
    min_length: usize,
    weights: Vec<f64>,
    scores: Vec<f64>,
}

impl<'m> Labelling<'m> {
    fn new(
        steps: Vec<Box<dyn Reweighable + 'm>>,
        trace: &Trace,
        settings: &SegmentSettings,
        switch: f64,
    ) -> Labelling<'m> {
        let k = steps.len();
        Labelling {
            steps,
            keep: 1.0 - settings.floor,
            uniform: settings.floor / trace.schema.action_count().max(1) as f64,
            stay: (1.0 - switch).ln(),
            go: (switch / (k - 1) as f64).ln(),
            min_length: settings.min_length,
            weights: vec![0.0; trace.len()],
            scores: vec![0.0; trace.len()],
        }
    }

    /// The log emissions of behaviour `b` over `labels` (the labels of steps `start..`), adapted
    /// to the steps among them labelled `b`, summed over those steps (0 when there are none).
    fn part(&mut self, labels: &[usize], start: usize, b: usize) -> f64 {
        if !labels.contains(&b) {
            return 0.0;
        }
        let n = self.mask(labels, b);
        let range: Range<usize> = start..start + n;
        self.steps[b].log_probs(range, &self.weights[..n], &mut self.scores[..n]);
        let floored = |lp: f64| {
            if self.uniform > 0.0 {
                (self.keep * super::exp(lp) + self.uniform).ln()
            } else {
                lp
            }
        };
        labels
            .iter()
            .zip(&self.scores[..n])
            .filter(|(l, _)| **l == b)
            .map(|(_, &lp)| floored(lp))
            .sum()
    }

    /// Every behaviour's part over the whole labelling.
    fn parts(&mut self, path: &[usize], k: usize) -> Vec<f64> {
        (0..k).map(|b| self.part(path, 0, b)).collect()
    }

    /// The prior of a labelling given as its runs (adjacent runs of one label count as one).
    fn prior(&self, runs: impl IntoIterator<Item = Run>) -> f64 {
        let mut lengths: Vec<(usize, usize)> = Vec::new();
        for r in runs {
            match lengths.last_mut() {
                Some((label, len)) if *label == r.label => *len += r.end - r.start,
                _ => lengths.push((r.label, r.end - r.start)),
            }
        }
        let free: usize = lengths
            .iter()
            .map(|&(_, len)| len.saturating_sub(self.min_length))
            .sum();
        free as f64 * self.stay + lengths.len().saturating_sub(1) as f64 * self.go
    }

    /// The weights of behaviour `b` over `labels` (1 where it is the label), in `weights`; their
    /// number.
    fn mask(&mut self, labels: &[usize], b: usize) -> usize {
        for (w, &l) in self.weights.iter_mut().zip(labels) {
            *w = if l == b { 1.0 } else { 0.0 };
        }
        labels.len()
    }

    /// The plain chain of `labels` over every behaviour's log emissions on the whole trace,
    /// each adapted to its steps in `path`.
    fn chain(
        &mut self,
        path: &[usize],
        labels: &[String],
        actions: usize,
        settings: &SegmentSettings,
    ) -> Result<Segmentation> {
        let n = path.len();
        let rows: Vec<Vec<f64>> = (0..labels.len())
            .map(|b| {
                self.mask(path, b);
                let mut row = vec![0.0; n];
                self.steps[b].log_probs(0..n, &self.weights[..n], &mut row);
                row
            })
            .collect();
        segment_emissions(labels.to_vec(), &rows, actions, settings)
    }

    /// One sweep of moves (module docs); whether any was kept. A move the whole trace refused
    /// (`refused`: the run's steps, its label and the new one) is not scored there again.
    fn sweep(
        &mut self,
        path: &mut [usize],
        parts: &mut [f64],
        k: usize,
        refused: &mut HashSet<(usize, usize, usize, usize)>,
    ) -> bool {
        let current = runs(path);
        let mut kept: Vec<usize> = Vec::new();
        let mut checked = 0;
        for (_, i, c) in self.screen(path, &current, k) {
            let r = current[i];
            let id = (r.start, r.end, r.label, c);
            if kept.iter().any(|&j| j.abs_diff(i) <= 2) || refused.contains(&id) {
                continue;
            }
            if checked == current.len() {
                break;
            }
            checked += 1;
            if self.try_move(path, parts, r, c) {
                kept.push(i);
            } else {
                refused.insert(id);
            }
        }
        !kept.is_empty()
    }

    /// The moves of `path` (its runs `current`) that gain on their windows: (gain, run, label),
    /// best first.
    fn screen(&mut self, path: &[usize], current: &[Run], k: usize) -> Vec<(f64, usize, usize)> {
        let prior = self.prior(current.iter().copied());
        let mut moves = Vec::new();
        for (i, r) in current.iter().enumerate() {
            let w0 = if i > 0 { current[i - 1].start } else { r.start };
            let w1 = current.get(i + 1).map_or(r.end, |n| n.end);
            let window = &path[w0..w1];
            let mut moved = window.to_vec();
            let inside = r.start - w0..r.end - w0;
            let before_l = self.part(window, w0, r.label);
            for c in (0..k).filter(|&c| c != r.label) {
                moved[inside.clone()].fill(c);
                let gain = self.part(&moved, w0, r.label) + self.part(&moved, w0, c)
                    - before_l
                    - self.part(window, w0, c)
                    + self.prior(relabelled(current, i, c))
                    - prior;
                if gain > 0.0 {
                    moves.push((gain, i, c));
                }
            }
        }
        moves.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        moves
    }

    /// Relabels run `r` of `path` to `c` if that raises the likelihood on the whole trace
    /// (updating `parts`); else leaves both as they were.
    fn try_move(&mut self, path: &mut [usize], parts: &mut [f64], r: Run, c: usize) -> bool {
        let before = self.prior(runs(path));
        path[r.start..r.end].fill(c);
        let (l_part, c_part) = (self.part(path, 0, r.label), self.part(path, 0, c));
        let gain = l_part + c_part - parts[r.label] - parts[c] + self.prior(runs(path)) - before;
        if gain > 1e-9 {
            parts[r.label] = l_part;
            parts[c] = c_part;
            true
        } else {
            path[r.start..r.end].fill(r.label);
            false
        }
    }
}

/// `current` with run `i` relabelled `c`.
fn relabelled(current: &[Run], i: usize, c: usize) -> impl Iterator<Item = Run> + '_ {
    current.iter().enumerate().map(
        move |(j, &r)| {
            if j == i { Run { label: c, ..r } } else { r }
        },
    )
}

/// `answer` (the rounds' segmentation) improved on its own likelihood (module docs). Its
/// segments are the labelling found; its posterior and each segment's confidence are the plain
/// chain's, with every behaviour adapted to its steps in that labelling.
pub(super) fn relabel(
    steps: Vec<Box<dyn Reweighable + '_>>,
    trace: &Trace,
    settings: &SegmentSettings,
    answer: Segmentation,
) -> Result<Segmentation> {
    let k = steps.len();
    if k < 2 || trace.is_empty() {
        return Ok(answer);
    }
    let fixed = SegmentSettings {
        switch: Switch::Fixed(answer.switch),
        ..*settings
    };
    let mut lab = Labelling::new(steps, trace, settings, answer.switch);
    let actions = trace.schema.action_count();
    let likelihood = |lab: &Labelling, path: &[usize], parts: &[f64]| {
        parts.iter().sum::<f64>() + lab.prior(runs(path))
    };
    let mut path = answer.path();
    let mut parts = lab.parts(&path, k);
    // The plain chain under the labelling's emissions, while `path` is the labelling it was
    // computed for.
    let mut chain = None;
    let mut refused = HashSet::new();
    for _ in 0..settings.rounds {
        let moved = lab.sweep(&mut path, &mut parts, k, &mut refused);
        let again = lab.chain(&path, &answer.labels, actions, &fixed)?;
        let other = again.path();
        let other_parts = lab.parts(&other, k);
        if likelihood(&lab, &other, &other_parts) > likelihood(&lab, &path, &parts) + 1e-9 {
            path = other;
            parts = other_parts;
            chain = None;
        } else {
            chain = Some(again);
            if !moved {
                break;
            }
        }
    }
    let chain = match chain {
        Some(chain) => chain,
        None => lab.chain(&path, &answer.labels, actions, &fixed)?,
    };
    let segments = segments_of(&path, &chain.labels, &chain.posterior);
    Ok(Segmentation { segments, ..chain })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::label_runs;
    use crate::learn::FixedSteps;
    use crate::trace::Observation;
    use crate::world::{Action, Perception};
    use proptest::prelude::*;

    /// Laplace's rule over the five actions, counting the weighted earlier steps of the range.
    struct Laplace(Vec<Action>);

    impl Reweighable for Laplace {
        fn log_probs(&mut self, range: Range<usize>, weights: &[f64], out: &mut [f64]) {
            let mut counts = [0.0; 5];
            for ((y, &w), o) in self.0[range].iter().zip(weights).zip(out) {
                let total: f64 = counts.iter().sum();
                *o = ((1.0 + counts[y.index()]) / (5.0 + total)).ln();
                counts[y.index()] += w;
            }
        }
    }

    fn trace_of(actions: &[Action]) -> Trace {
        Trace {
            observations: actions
                .iter()
                .map(|&a| Observation::new(Perception::default(), a))
                .collect(),
            ..Trace::default()
        }
    }

    fn settings(floor: f64, min_length: usize) -> SegmentSettings {
        SegmentSettings {
            switch: Switch::Fixed(0.1),
            floor,
            rounds: 10,
            min_length,
        }
    }

    /// A model giving `p` to `action` and the rest evenly to the other four, at every step.
    fn favours(action: Action, p: f64, trace: &Trace) -> Box<dyn Reweighable> {
        let row = trace
            .observations
            .iter()
            .map(|o| {
                if o.action == action {
                    p
                } else {
                    (1.0 - p) / 4.0
                }
                .ln()
            })
            .collect();
        Box::new(FixedSteps(row))
    }

    #[test]
    fn the_prior_by_hand() {
        let trace = trace_of(&[Action::UP; 6]);
        let steps = (0..3).map(|_| favours(Action::UP, 0.5, &trace)).collect();
        let lab = Labelling::new(steps, &trace, &settings(0.0, 1), 0.1);
        let path = [0, 0, 1, 1, 1, 0];
        // Runs of 2, 3 and 1: 3 steps past the first of their segment, 2 switches to one of 2.
        let want = 3.0 * 0.9f64.ln() + 2.0 * 0.05f64.ln();
        assert!((lab.prior(runs(&path)) - want).abs() < 1e-12);
        let lab = Labelling {
            min_length: 2,
            ..lab
        };
        assert!((lab.prior(runs(&path)) - (0.9f64.ln() + 2.0 * 0.05f64.ln())).abs() < 1e-12);
        // Relabelling the middle run to 0 merges the three into one run of 6.
        let current = runs(&path);
        assert!((lab.prior(relabelled(&current, 1, 0)) - 4.0 * 0.9f64.ln()).abs() < 1e-12);
    }

    #[test]
    fn a_part_by_hand() {
        let actions = [Action::UP, Action::UP, Action::DOWN, Action::UP];
        let trace = trace_of(&actions);
        let steps: Vec<Box<dyn Reweighable>> = vec![
            Box::new(Laplace(actions.to_vec())),
            favours(Action::DOWN, 0.6, &trace),
        ];
        let mut lab = Labelling::new(steps, &trace, &settings(0.0, 1), 0.1);
        // Behaviour 0 on steps 0, 1 and 3: 1/5, then 2/6 (one up counted), then step 3 with
        // steps 0 and 1 counted (step 2 is behaviour 1's): 3/7.
        let path = [0, 0, 1, 0];
        let want = (0.2f64).ln() + (2.0f64 / 6.0).ln() + (3.0f64 / 7.0).ln();
        assert!((lab.part(&path, 0, 0) - want).abs() < 1e-12);
        assert!((lab.part(&path, 0, 1) - 0.6f64.ln()).abs() < 1e-12);
        // From step 1 on, the counts start there: 1/5 for step 1, then 2/6 for step 3.
        let want = (0.2f64).ln() + (2.0f64 / 6.0).ln();
        assert!((lab.part(&path[1..], 1, 0) - want).abs() < 1e-12);
        assert_eq!(lab.part(&[1, 1], 0, 0), 0.0);
        // With a floor, each step is (1 - f) P + f / |Y|.
        let mut lab = Labelling::new(
            vec![favours(Action::DOWN, 0.6, &trace)],
            &trace,
            &settings(0.5, 1),
            0.1,
        );
        assert!((lab.part(&[0], 0, 0) - (0.5f64 * 0.1 + 0.1).ln()).abs() < 1e-12);
    }

    /// 20 ups, 20 downs and 20 ups labelled up, left, up: the wrong run is relabelled down (not
    /// merged into its neighbours), and then nothing moves.
    #[test]
    fn a_wrong_run_is_relabelled() {
        let actions = [[Action::UP; 20], [Action::DOWN; 20], [Action::UP; 20]].concat();
        let trace = trace_of(&actions);
        let models = || {
            [Action::UP, Action::DOWN, Action::LEFT]
                .map(|a| favours(a, 0.9, &trace))
                .into_iter()
                .collect::<Vec<_>>()
        };
        let s = settings(0.01, 1);
        let mut lab = Labelling::new(models(), &trace, &s, 0.1);
        let right = [vec![0; 20], vec![1; 20], vec![0; 20]].concat();
        let wrong = [vec![0; 20], vec![2; 20], vec![0; 20]].concat();
        let mut path = wrong.clone();
        let mut parts = lab.parts(&path, 3);
        assert!(lab.sweep(&mut path, &mut parts, 3, &mut HashSet::new()));
        assert_eq!(path, right);
        assert!(!lab.sweep(&mut path, &mut parts, 3, &mut HashSet::new()));
        // The whole search, from the wrong labelling.
        let labels: Vec<String> = ["up", "down", "left"].map(String::from).to_vec();
        let answer = Segmentation {
            segments: label_runs(wrong.iter().map(|&b| labels[b].as_str())),
            labels,
            posterior: vec![1.0 / 3.0; 180],
            switch: 0.1,
        };
        let found = relabel(models(), &trace, &s, answer).unwrap();
        assert_eq!(found.path(), right);
        assert!(found.segments.iter().all(|s| s.confidence > 0.5));
    }

    /// A move can gain on its window and lose on the whole trace: one `down` labelled by a
    /// learner that has counted 50 downs before the window (its fresh count in the window prices
    /// the step at 1/5, the whole trace at 51/55) between two runs of a model that finds downs
    /// unlikely. Merging the three saves two switches: enough against 1/5, not against 51/55.
    #[test]
    fn a_move_that_gains_only_on_its_window_is_not_kept() {
        let trace = trace_of(&[Action::DOWN; 80]);
        let steps = vec![
            Box::new(Laplace(vec![Action::DOWN; 80])) as Box<dyn Reweighable>,
            favours(Action::UP, 0.9, &trace),
        ];
        let s = SegmentSettings {
            switch: Switch::Fixed(0.2),
            ..settings(0.0, 1)
        };
        let mut lab = Labelling::new(steps, &trace, &s, 0.2);
        let mut path = [
            vec![0; 50],
            vec![1; 10],
            vec![0; 1],
            vec![1; 9],
            vec![0; 10],
        ]
        .concat();
        let current = runs(&path);
        let moves = lab.screen(&path, &current, 2);
        assert!(moves.iter().any(|&(_, i, c)| i == 2 && c == 1), "{moves:?}");
        let mut parts = lab.parts(&path, 2);
        let (was, had) = (path.clone(), parts.clone());
        assert!(!lab.try_move(&mut path, &mut parts, current[2], 1));
        assert_eq!((path, parts), (was, had));
    }

    fn likelihood(lab: &mut Labelling, path: &[usize], k: usize) -> f64 {
        lab.parts(path, k).iter().sum::<f64>() + lab.prior(runs(path))
    }

    proptest! {
        /// A sweep keeps its parts those of the labelling it leaves, and never lowers the
        /// likelihood; the whole search never ends below the labelling it started from.
        #[test]
        fn relabelling_only_climbs(
            actions in prop::collection::vec(0u8..3, 1..60),
            start in prop::collection::vec(0usize..3, 60),
            learns in prop::collection::vec(any::<bool>(), 3),
            floor in prop::sample::select(vec![0.0, 0.01, 0.3]),
            min_length in 1usize..4,
        ) {
            let actions: Vec<Action> = actions.iter().map(|&a| Action::new(a)).collect();
            let trace = trace_of(&actions);
            let models = |trace: &Trace| -> Vec<Box<dyn Reweighable>> {
                learns.iter().enumerate().map(|(b, &l)| match l {
                    true => Box::new(Laplace(actions.clone())) as Box<dyn Reweighable>,
                    false => favours(Action::new(b as u8), 0.7, trace),
                }).collect()
            };
            let s = settings(floor, min_length);
            let path: Vec<usize> = start[..actions.len()].to_vec();
            let mut lab = Labelling::new(models(&trace), &trace, &s, 0.1);
            let before = likelihood(&mut lab, &path, 3);
            let mut moved = path.clone();
            let mut parts = lab.parts(&moved, 3);
            let mut last = before;
            while lab.sweep(&mut moved, &mut parts, 3, &mut HashSet::new()) {
                let now = likelihood(&mut lab, &moved, 3);
                prop_assert!(now > last, "a sweep kept a move that lowers {last} to {now}");
                last = now;
                for (b, &p) in parts.iter().enumerate() {
                    prop_assert!((p - lab.part(&moved, 0, b)).abs() < 1e-9);
                }
            }
            let labels: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
            let answer = Segmentation {
                segments: label_runs(path.iter().map(|&b| labels[b].as_str())),
                labels,
                posterior: vec![1.0 / 3.0; 3 * path.len()],
                switch: 0.1,
            };
            let found = relabel(models(&trace), &trace, &s, answer).unwrap();
            let end = likelihood(&mut lab, &found.path(), 3);
            prop_assert!(end >= before - 1e-9, "{before} -> {end}");
            for t in 0..path.len() {
                let p: f64 = found.posterior_at(t).iter().sum();
                prop_assert!((p - 1.0).abs() < 1e-9);
            }
        }
    }
}
