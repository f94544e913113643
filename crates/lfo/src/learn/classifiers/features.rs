//! Training data for the classifiers: the rows of the thesis's Figure 1, and how a context becomes
//! a feature vector.
//!
//! Figure 1 has one row per step of a trace: the remembered perceptions and actions (the features)
//! and the action taken (the class). A trace of 9000 steps holds only a few hundred distinct
//! contexts, so a [`Dataset`] keeps each distinct context once with how often each action followed
//! it. Every classifier here is trained on these weighted distinct rows; for each of them the model
//! is exactly the one trained on the repeated rows, because each one sees the data only through
//! sums over rows (class counts in a tree node, votes of equidistant neighbours, category counts,
//! kernel sums, full-batch gradients), and a row repeated `n` times adds `n` times the same term.
//!
//! A cloned agent asks its model for a distribution millions of times, so [`ClassifierModel`]
//! precomputes the distribution of every context of a small memory (Models 1 to 3 have at most
//! 2^13 packed contexts) and falls back to an allocation-free computation for longer memories.

use crate::agents::{
    ActionDist, Context, ContextTable, ContextWindow, MAX_TABLE_BITS, MemoryModel, NO_ACTION,
    NO_PERCEPTION, Policy, dist_of, uniform_dist,
};
use crate::error::{Error, Result};
use crate::trace::Trace;
use crate::world::{Action, MAX_ACTIONS, Perception};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

/// The widest feature vector any memory model can need: one-hot, 1 perception and 19 actions
/// (`5*1 + 3*19 <= 64`) gives `4 + 5*19 = 99` columns.
pub const MAX_FEATURES: usize = 128;

/// How a context becomes numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Four 0/1 perception bits (`up, down, left, right`) per remembered perception and a 5-way
    /// one-hot per remembered action; a position before the trace's start is all zeros.
    #[default]
    OneHot,
    /// Each perception as one number 0..15 and each action as 0..4, as KNIME read the thesis's CSV
    /// files; before the start is 16 (perception) or 5 (action).
    Codes,
}

impl Encoding {
    /// Both encodings, default first.
    pub const ALL: [Encoding; 2] = [Encoding::OneHot, Encoding::Codes];

    pub fn name(self) -> &'static str {
        match self {
            Encoding::OneHot => "onehot",
            Encoding::Codes => "codes",
        }
    }

    /// Number of feature columns for a memory model.
    pub fn width(self, memory: MemoryModel) -> usize {
        let (k, j) = (
            usize::from(memory.perceptions()),
            usize::from(memory.actions()),
        );
        match self {
            Encoding::OneHot => 4 * k + Action::GRID_COUNT * j,
            Encoding::Codes => k + j,
        }
    }

    /// For each column, how many values it takes (`2` for a bit; 17 perception codes or 6 action
    /// codes, padding included). Column values are always the integers `0..categories`.
    pub fn categories(self, memory: MemoryModel) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.width(memory));
        for slot in slots(memory) {
            match (self, slot) {
                (Encoding::OneHot, Slot::Perception(_)) => out.extend([2; 4]),
                (Encoding::OneHot, Slot::Action(_)) => out.extend([2; Action::GRID_COUNT]),
                (Encoding::Codes, Slot::Perception(_)) => out.push(NO_PERCEPTION as usize + 1),
                (Encoding::Codes, Slot::Action(_)) => out.push(usize::from(NO_ACTION) + 1),
            }
        }
        out
    }

    /// Writes the features of `ctx` into `out[..width]`. Columns follow Figure 1: oldest first,
    /// each perception followed by the action taken after it (Model 3: `x_{t-1}, y_{t-1}, x_t`).
    /// A field that holds no valid code (a context not built by a `ContextWindow`) reads as
    /// "before the start", so no context makes a model panic.
    pub fn encode_into(self, memory: MemoryModel, ctx: Context, out: &mut [f64]) {
        let mut col = 0;
        for slot in slots(memory) {
            match slot {
                Slot::Perception(i) => {
                    let code = memory.perception_code(ctx, i).min(NO_PERCEPTION);
                    match self {
                        Encoding::Codes => {
                            out[col] = f64::from(code);
                            col += 1;
                        }
                        Encoding::OneHot => {
                            let bits = u8::try_from(code)
                                .ok()
                                .and_then(Perception::from_code)
                                .map(Perception::bits);
                            for b in 0..4 {
                                out[col + b] = f64::from(u8::from(bits.is_some_and(|x| x[b])));
                            }
                            col += 4;
                        }
                    }
                }
                Slot::Action(i) => {
                    let code = memory.action_code(ctx, i).min(NO_ACTION);
                    match self {
                        Encoding::Codes => {
                            out[col] = f64::from(code);
                            col += 1;
                        }
                        Encoding::OneHot => {
                            for a in 0..Action::GRID_COUNT {
                                out[col + a] = f64::from(u8::from(usize::from(code) == a));
                            }
                            col += Action::GRID_COUNT;
                        }
                    }
                }
            }
        }
    }

    /// The features of `ctx` as a new vector.
    pub fn encode(self, memory: MemoryModel, ctx: Context) -> Vec<f64> {
        let mut out = vec![0.0; self.width(memory)];
        self.encode_into(memory, ctx, &mut out);
        out
    }
}

impl fmt::Display for Encoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Encoding {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "onehot" | "one-hot" => Ok(Encoding::OneHot),
            "codes" => Ok(Encoding::Codes),
            _ => Err(Error::Invalid(format!(
                "encoding '{s}': expected 'onehot' (bits and one-hot actions) or 'codes' \
                 (perception 0..15, action 0..4)"
            ))),
        }
    }
}

/// One remembered item of a context: the `i`-th most recent perception (`0` = `x_t`) or action
/// (`0` = `y_{t-1}`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Perception(u8),
    Action(u8),
}

/// The slots of a memory in Figure 1's column order: oldest first, `x_{t-i}` then `y_{t-i}`.
fn slots(memory: MemoryModel) -> impl Iterator<Item = Slot> {
    let (k, j) = (memory.perceptions(), memory.actions());
    let depth = k.max(j + 1);
    (0..depth).rev().flat_map(move |i| {
        let p = (i < k).then_some(Slot::Perception(i));
        let a = (i >= 1 && i - 1 < j).then(|| Slot::Action(i - 1));
        p.into_iter().chain(a)
    })
}

/// Figure 1's rows, stored as distinct contexts (sorted by packed key) with per-action counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    memory: MemoryModel,
    encoding: Encoding,
    width: usize,
    contexts: Vec<Context>,
    counts: Vec<[u32; Action::GRID_COUNT]>,
    features: Vec<f64>,
    total: u64,
}

/// One distinct row of a [`Dataset`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row<'a> {
    pub context: Context,
    pub features: &'a [f64],
    /// How many steps in this context took each action (indexed by action code).
    pub counts: &'a [u32; Action::GRID_COUNT],
}

impl Row<'_> {
    /// The number of steps this row stands for.
    pub fn weight(&self) -> u64 {
        self.counts.iter().map(|&c| u64::from(c)).sum()
    }
}

impl Dataset {
    /// One row per step of every trace (each trace an episode, its first steps padded), grouped by
    /// context. Fails when the traces hold no step at all.
    pub fn from_traces(traces: &[Trace], memory: MemoryModel, encoding: Encoding) -> Result<Self> {
        let mut grouped: BTreeMap<Context, [u32; Action::GRID_COUNT]> = BTreeMap::new();
        let mut total = 0u64;
        for trace in traces {
            let mut window = ContextWindow::new();
            for o in &trace.observations {
                window.push_perception(o.perception);
                let ctx = memory.context(&window);
                grouped.entry(ctx).or_default()[o.action.index()] += 1;
                total += 1;
                window.push_action(o.action);
            }
        }
        if total == 0 {
            return Err(Error::Invalid(
                "no observations to train on: every trace is empty".into(),
            ));
        }
        let width = encoding.width(memory);
        let mut features = vec![0.0; width * grouped.len()];
        let mut contexts = Vec::with_capacity(grouped.len());
        let mut counts = Vec::with_capacity(grouped.len());
        for (i, (ctx, c)) in grouped.into_iter().enumerate() {
            encoding.encode_into(memory, ctx, &mut features[i * width..(i + 1) * width]);
            contexts.push(ctx);
            counts.push(c);
        }
        Ok(Dataset {
            memory,
            encoding,
            width,
            contexts,
            counts,
            features,
            total,
        })
    }

    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// Number of feature columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of distinct contexts (distinct rows).
    pub fn len(&self) -> usize {
        self.contexts.len()
    }

    /// Always false: a dataset holds at least one row.
    pub fn is_empty(&self) -> bool {
        self.contexts.is_empty()
    }

    /// Number of steps (Figure 1 rows, repeats included).
    pub fn total(&self) -> u64 {
        self.total
    }

    pub fn row(&self, i: usize) -> Row<'_> {
        Row {
            context: self.contexts[i],
            features: &self.features[i * self.width..(i + 1) * self.width],
            counts: &self.counts[i],
        }
    }

    pub fn rows(&self) -> impl Iterator<Item = Row<'_>> + '_ {
        (0..self.len()).map(|i| self.row(i))
    }

    /// The distinct contexts, ascending.
    pub fn contexts(&self) -> &[Context] {
        &self.contexts
    }

    /// The features of every distinct row, row-major (`width` values a row).
    pub fn features(&self) -> &[f64] {
        &self.features
    }

    /// The per-action counts of every distinct row.
    pub fn counts(&self) -> &[[u32; Action::GRID_COUNT]] {
        &self.counts
    }

    /// Steps per action over the whole dataset.
    pub fn class_totals(&self) -> [u64; Action::GRID_COUNT] {
        let mut out = [0u64; Action::GRID_COUNT];
        for c in &self.counts {
            for a in 0..Action::GRID_COUNT {
                out[a] += u64::from(c[a]);
            }
        }
        out
    }

    /// The repeated rows, as a library without weights needs them: features and action code per
    /// step, grouped by context in key order and by action code within a context.
    pub fn expanded(&self) -> (Vec<Vec<f64>>, Vec<u8>) {
        let mut xs = Vec::with_capacity(self.total as usize);
        let mut ys = Vec::with_capacity(self.total as usize);
        for row in self.rows() {
            for (a, &n) in row.counts.iter().enumerate() {
                for _ in 0..n {
                    xs.push(row.features.to_vec());
                    ys.push(a as u8);
                }
            }
        }
        (xs, ys)
    }
}

/// Divides `scores` by their sum; a zero or non-finite sum (no evidence at all) gives the uniform
/// distribution, so a model always answers with a distribution.
pub fn normalise(scores: &mut ActionDist) {
    let sum: f64 = scores.iter().sum();
    if sum > 0.0 && sum.is_finite() {
        for s in scores.iter_mut() {
            *s /= sum;
        }
    } else {
        *scores = uniform_dist(Action::GRID_COUNT);
    }
}

/// Turns class counts into frequencies.
pub fn frequencies(counts: &[f64; Action::GRID_COUNT]) -> ActionDist {
    let mut d = dist_of(counts);
    normalise(&mut d);
    d
}

/// A trained classifier over encoded features.
pub trait Classifier: Send + Sync {
    /// Writes the class distribution (summing to 1) of a feature vector into `out`, without
    /// allocating.
    fn classify(&self, features: &[f64], out: &mut ActionDist);

    /// Checks that a classifier (say one read from a file) is consistent and takes `width`
    /// features; the message says what is wrong.
    fn check(&self, width: usize) -> std::result::Result<(), String>;
}

/// A classifier acting as a policy: it encodes each context and acts by the classifier's argmax.
#[derive(Debug, Clone)]
pub struct ClassifierModel<C> {
    label: String,
    memory: MemoryModel,
    encoding: Encoding,
    classifier: C,
    /// The distribution of every packed context of a small memory; `None` for long memories.
    table: Option<ContextTable<ActionDist>>,
}

impl<C: Classifier> ClassifierModel<C> {
    /// Wraps a classifier, checking it takes this encoding's features, and precomputes the
    /// distribution of every context when the memory is small.
    pub fn new(
        label: impl Into<String>,
        memory: MemoryModel,
        encoding: Encoding,
        classifier: C,
    ) -> Result<Self> {
        classifier
            .check(encoding.width(memory))
            .map_err(Error::Invalid)?;
        let mut model = ClassifierModel {
            label: label.into(),
            memory,
            encoding,
            classifier,
            table: None,
        };
        // Fields that hold no code read as padding, so only canonical contexts are computed.
        model.table = ContextTable::canonical(memory, MAX_TABLE_BITS, |c| model.compute(c));
        Ok(model)
    }

    pub fn classifier(&self) -> &C {
        &self.classifier
    }

    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// The distribution computed from the classifier, bypassing the table.
    pub fn compute(&self, ctx: Context) -> ActionDist {
        let width = self.encoding.width(self.memory);
        let mut buf = [0.0; MAX_FEATURES];
        self.encoding
            .encode_into(self.memory, ctx, &mut buf[..width]);
        let mut out = [0.0; MAX_ACTIONS];
        self.classifier.classify(&buf[..width], &mut out);
        out
    }
}

impl<C: Classifier> Policy for ClassifierModel<C> {
    fn label(&self) -> &str {
        &self.label
    }

    fn memory(&self) -> MemoryModel {
        self.memory
    }

    #[inline]
    fn distribution(&self, ctx: Context) -> ActionDist {
        match self.table.as_ref().and_then(|t| t.get(ctx)) {
            Some(d) => *d,
            None => self.compute(ctx),
        }
    }

    fn is_stochastic(&self) -> bool {
        false
    }
}

#[derive(Serialize)]
struct ModelRef<'a, C> {
    label: &'a str,
    memory: MemoryModel,
    encoding: Encoding,
    classifier: &'a C,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelParts<C> {
    label: String,
    memory: MemoryModel,
    encoding: Encoding,
    classifier: C,
}

/// The table is not written: it is rebuilt (and the classifier checked) when a model is read.
impl<C: Serialize> Serialize for ClassifierModel<C> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        ModelRef {
            label: &self.label,
            memory: self.memory,
            encoding: self.encoding,
            classifier: &self.classifier,
        }
        .serialize(s)
    }
}

impl<'de, C: Deserialize<'de> + Classifier> Deserialize<'de> for ClassifierModel<C> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let parts = ModelParts::<C>::deserialize(d)?;
        ClassifierModel::new(parts.label, parts.memory, parts.encoding, parts.classifier)
            .map_err(serde::de::Error::custom)
    }
}

/// The fit every classifier's [`Learner`](super::Learner) shares: Figure 1's rows of the traces,
/// the classifier `train` builds on them, and that classifier as a policy.
pub(crate) fn fit_classifier<C: Classifier>(
    traces: &[Trace],
    label: &str,
    memory: MemoryModel,
    encoding: Encoding,
    train: impl FnOnce(&Dataset) -> C,
) -> Result<ClassifierModel<C>> {
    let data = Dataset::from_traces(traces, memory, encoding)?;
    ClassifierModel::new(label, memory, encoding, train(&data))
}

/// Squared Euclidean distance from `x` to row `row` of row-major `features` (`width` a row).
pub(crate) fn squared_distance(features: &[f64], width: usize, row: usize, x: &[f64]) -> f64 {
    features[row * width..(row + 1) * width]
        .iter()
        .zip(x)
        .map(|(a, b)| (a - b) * (a - b))
        .sum()
}

/// Checks a value is finite and positive, for the learners' settings.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::Invalid(format!(
            "{name} must be a finite number > 0, got {value}"
        )))
    }
}

/// Checks that a classifier's deserialised copy of the training rows (rows of `row_width`
/// features with class counts) is consistent and takes `width` features; `name` (the learner's)
/// starts every message.
pub(crate) fn check_rows(
    name: &str,
    row_width: usize,
    features: &[f64],
    counts: &[[u32; Action::GRID_COUNT]],
    width: usize,
) -> std::result::Result<(), String> {
    if row_width != width {
        return Err(format!(
            "{name}: rows of {row_width} features, the encoding has {width}"
        ));
    }
    if counts.is_empty() {
        return Err(format!("{name}: the model holds no training rows"));
    }
    if features.len() != counts.len() * width {
        return Err(format!(
            "{name}: {} feature values for {} rows of {width} features",
            features.len(),
            counts.len()
        ));
    }
    if features.iter().any(|v| !v.is_finite()) {
        return Err(format!("{name}: a feature value is not finite"));
    }
    if counts.iter().all(|c| c.iter().all(|&n| n == 0)) {
        return Err(format!("{name}: every training row has zero weight"));
    }
    Ok(())
}

/// A classifier as a learner: `fit` checks the params and trains the classifier `$build` makes of
/// the dataset, and the registry's view sets `memory` and `encoding` per run. For params that hold
/// `memory` and `encoding` and draw no random numbers (the MLP, which takes a seed, writes its own):
/// one line in the classifier's module instead of the same twenty in each.
macro_rules! feature_learner {
    ($params:ty => $model:ty, |$p:ident, $data:ident| $build:expr) => {
        impl $crate::learn::Learner for $params {
            type Model = $model;

            fn fit(
                &self,
                traces: &[$crate::trace::Trace],
                label: &str,
            ) -> $crate::error::Result<$model> {
                self.check()?;
                let $p = self;
                $crate::learn::classifiers::features::fit_classifier(
                    traces,
                    label,
                    self.memory,
                    self.encoding,
                    |$data| $build,
                )
            }
        }

        impl $crate::learn::LearnerParams for $params {
            const USES_ENCODING: bool = true;
            const SCORES_TRACES: bool = false;

            fn set_up(
                &mut self,
                memory: $crate::agents::MemoryModel,
                encoding: $crate::learn::Encoding,
                _seed: u64,
            ) {
                self.memory = memory;
                self.encoding = encoding;
            }

            fn check(&self) -> $crate::error::Result<()> {
                <$params>::check(self)
            }
        }
    };
}
pub(crate) use feature_learner;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::trace::Observation;

    pub(crate) fn p(code: u8) -> Perception {
        Perception::from_code(code).unwrap()
    }

    /// A trace from (perception code, action) pairs.
    pub(crate) fn trace(steps: &[(u8, Action)]) -> Trace {
        Trace {
            observations: steps
                .iter()
                .map(|&(x, y)| Observation::new(p(x), y))
                .collect(),
            ..Trace::default()
        }
    }

    /// The Model 1 context of perception code `x`.
    pub(crate) fn ctx1(x: u8) -> Context {
        let mut w = ContextWindow::new();
        w.push_perception(p(x));
        MemoryModel::MODEL1.context(&w)
    }

    /// Checks two distributions agree to 1e-12 in every action.
    /// `b` may list only the schema's actions: `a` must be zero after them.
    pub(crate) fn close<const N: usize>(a: ActionDist, b: [f64; N]) {
        for (i, x) in a.iter().enumerate() {
            let y = b.get(i).copied().unwrap_or(0.0);
            assert!((x - y).abs() < 1e-12, "{a:?} != {b:?}");
        }
    }

    /// The context of step `t` of a trace.
    pub(crate) fn context_at(trace: &Trace, memory: MemoryModel, t: usize) -> Context {
        let mut w = ContextWindow::new();
        for (i, o) in trace.observations.iter().enumerate() {
            w.push_perception(o.perception);
            if i == t {
                return memory.context(&w);
            }
            w.push_action(o.action);
        }
        panic!("step {t} past the trace");
    }

    #[test]
    fn figure_1_columns_and_padding() {
        let t = trace(&[(0b1010, Action::LEFT), (0b0001, Action::UP)]);
        let m3 = MemoryModel::MODEL3;
        let c0 = context_at(&t, m3, 0);
        let c1 = context_at(&t, m3, 1);
        // Model 3, step 0: x_{t-1} and y_{t-1} before the start, x_t = up,left.
        assert_eq!(Encoding::Codes.encode(m3, c0), vec![16.0, 5.0, 10.0]);
        assert_eq!(
            Encoding::OneHot.encode(m3, c0),
            vec![0., 0., 0., 0., 0., 0., 0., 0., 0., 1., 0., 1., 0.]
        );
        // Step 1: x_{t-1} = 1010, y_{t-1} = left (code 2), x_t = right.
        assert_eq!(Encoding::Codes.encode(m3, c1), vec![10.0, 2.0, 1.0]);
        assert_eq!(
            Encoding::OneHot.encode(m3, c1),
            vec![1., 0., 1., 0., 0., 0., 1., 0., 0., 0., 0., 0., 1.]
        );
        assert_eq!(Encoding::OneHot.width(m3), 13);
        assert_eq!(Encoding::Codes.categories(m3), vec![17, 6, 17]);
        let m1 = MemoryModel::MODEL1;
        assert_eq!(Encoding::Codes.encode(m1, context_at(&t, m1, 1)), vec![1.0]);
        let m2 = MemoryModel::MODEL2;
        assert_eq!(
            Encoding::Codes.encode(m2, context_at(&t, m2, 1)),
            vec![10.0, 1.0]
        );
        // (2,2): x_{t-1}, y_{t-1}, x_t preceded by y_{t-2}, the oldest item first.
        let m22 = MemoryModel::new(2, 2).unwrap();
        assert_eq!(
            Encoding::Codes.encode(m22, context_at(&t, m22, 1)),
            vec![5.0, 10.0, 2.0, 1.0]
        );
    }

    #[test]
    fn dataset_groups_steps_by_context_per_episode() {
        let a = trace(&[(1, Action::UP), (1, Action::UP), (1, Action::DOWN)]);
        let b = trace(&[(1, Action::LEFT)]);
        let d = Dataset::from_traces(&[a, b], MemoryModel::MODEL2, Encoding::Codes).unwrap();
        assert_eq!(d.total(), 4);
        // (pad, 1) twice (once per episode: the window restarts), (1, 1) twice.
        assert_eq!(d.len(), 2);
        let rows: Vec<_> = d.rows().map(|r| (r.features.to_vec(), *r.counts)).collect();
        assert!(d.contexts().windows(2).all(|w| w[0] < w[1]));
        assert!(rows.contains(&(vec![1.0, 1.0], [1, 1, 0, 0, 0])));
        assert!(rows.contains(&(vec![16.0, 1.0], [1, 0, 1, 0, 0])));
        assert_eq!(d.class_totals(), [2, 1, 1, 0, 0]);
        let (xs, ys) = d.expanded();
        assert_eq!(xs.len(), 4);
        assert_eq!(ys.iter().filter(|&&y| y == 0).count(), 2);
        assert!(
            Dataset::from_traces(&[Trace::default()], MemoryModel::MODEL1, Encoding::OneHot)
                .is_err()
        );
    }

    #[test]
    fn invalid_fields_read_as_padding() {
        let m = MemoryModel::MODEL3;
        // perception field 31 and action field 7 are not codes.
        let bad = Context(31 | (3 << 5) | (7 << 10));
        assert_eq!(Encoding::Codes.encode(m, bad), vec![3.0, 5.0, 16.0]);
        assert_eq!(m.canonical(bad), Context(16 | (3 << 5) | (5 << 10)));
    }

    #[test]
    fn encoding_names_round_trip() {
        for e in Encoding::ALL {
            assert_eq!(e.name().parse::<Encoding>().unwrap(), e);
            assert_eq!(
                serde_json::to_string(&e).unwrap(),
                format!("\"{}\"", e.name())
            );
        }
        assert!("bits".parse::<Encoding>().is_err());
    }
}

#[cfg(test)]
pub(crate) mod props {
    use super::tests::trace;
    use super::*;
    use proptest::prelude::*;

    /// One to three traces of 1..40 random steps.
    pub(crate) fn arb_traces() -> impl Strategy<Value = Vec<Trace>> {
        let step = (0u8..16, 0usize..Action::GRID_COUNT).prop_map(|(x, a)| (x, Action::GRID[a]));
        prop::collection::vec(prop::collection::vec(step, 1..40), 1..4)
            .prop_map(|ts| ts.iter().map(|t| trace(t)).collect())
    }

    /// A memory model among the thesis's three and a longer one (no table: computed on demand).
    pub(crate) fn arb_memory() -> impl Strategy<Value = MemoryModel> {
        prop::sample::select(vec![
            MemoryModel::MODEL1,
            MemoryModel::MODEL2,
            MemoryModel::MODEL3,
            MemoryModel::new(3, 2).unwrap(),
        ])
    }

    pub(crate) fn arb_encoding() -> impl Strategy<Value = Encoding> {
        prop::sample::select(Encoding::ALL.to_vec())
    }

    /// Checks that `dist` is a distribution.
    pub(crate) fn assert_distribution(dist: &ActionDist) {
        let sum: f64 = dist.iter().sum();
        assert!((sum - 1.0).abs() < 1e-9, "sums to {sum}: {dist:?}");
        assert!(
            dist.iter().all(|&p| (0.0..=1.0 + 1e-12).contains(&p)),
            "{dist:?}"
        );
    }

    /// Contexts to probe a policy with: every training context, random packed keys (invalid
    /// fields included), and the table and computed paths must agree.
    pub(crate) fn check_policy<C: Classifier>(
        model: &ClassifierModel<C>,
        traces: &[Trace],
        keys: &[u64],
    ) {
        let memory = model.memory();
        for t in traces {
            let mut w = ContextWindow::new();
            for o in &t.observations {
                w.push_perception(o.perception);
                let ctx = memory.context(&w);
                let d = model.distribution(ctx);
                assert_distribution(&d);
                assert_eq!(d, model.compute(ctx));
                w.push_action(o.action);
            }
        }
        for &k in keys {
            let d = model.distribution(Context(u128::from(k)));
            assert_distribution(&d);
        }
    }
}
