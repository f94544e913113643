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
//! The columns come from the traces' [`Schema`]: its features give a perception's columns, its
//! `|Y|` actions an action's columns and the classes. Contexts are read with the memory's
//! [`Coding`](crate::agents::Coding), so a memory wider than 64 bits (a rich schema) is read from
//! its `u128` directly.
//!
//! A cloned agent asks its model for a distribution millions of times, so [`ClassifierModel`]
//! precomputes the distribution of every context of a small memory (Models 1 to 3 of the thesis's
//! sensor have at most 2^13 packed contexts) and falls back to computing it for longer memories.

use crate::agents::{
    ActionDist, Context, ContextTable, MAX_TABLE_BITS, MemoryModel, Policy, dist_of, uniform_dist,
};
use crate::error::{Error, Result};
use crate::learn::memo::SharedMemo;
use crate::trace::{Trace, for_each_context};
use crate::world::{MAX_ACTIONS, Schema};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// The widest feature vector encoded on the stack; a wider one (one-hot of a rich schema's long
/// memory) goes to a heap buffer instead, so no width is refused or cut.
pub const MAX_FEATURES: usize = 128;

/// How a context becomes numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Per remembered perception, the schema's features in order: a feature of one or two values
    /// is one column holding its value code (0 or 1), a feature of three or more values one 0/1
    /// column per value. For the thesis's sensor that is its four obstacle bits `up, down, left,
    /// right`. Per remembered action a `|Y|`-way one-hot. A position before the trace's start is
    /// all zeros; the unknown perception (a value the schema does not list) is each feature's
    /// uniform expectation (0.5 in a two-valued column, `1/V` in each of a `V`-valued feature's
    /// columns): neither padding nor any known perception, and equally far from every value.
    #[default]
    OneHot,
    /// Each perception as its joint code `0..|X|` (the schema's mixed-radix code: 0..15 for the
    /// thesis's sensor, as KNIME read its CSV files) and each action as `0..|Y|`; before the start
    /// is `|X|` (perception) or `|Y|` (action), the unknown perception `|X| + 1`.
    Codes,
}

/// Columns of one feature under one-hot: its value code when it has at most two values.
#[inline]
fn onehot_columns(values: usize) -> usize {
    if values <= 2 { 1 } else { values }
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

    /// Columns of one remembered perception.
    pub fn perception_width(self, schema: &Schema) -> usize {
        match self {
            Encoding::OneHot => schema
                .features()
                .iter()
                .map(|f| onehot_columns(f.values.len()))
                .sum(),
            Encoding::Codes => 1,
        }
    }

    /// Columns of one remembered action.
    pub fn action_width(self, schema: &Schema) -> usize {
        match self {
            Encoding::OneHot => schema.action_count(),
            Encoding::Codes => 1,
        }
    }

    /// Number of feature columns for a memory model on a schema.
    pub fn width(self, memory: MemoryModel, schema: &Schema) -> usize {
        usize::from(memory.perceptions()) * self.perception_width(schema)
            + usize::from(memory.actions()) * self.action_width(schema)
    }

    /// For each column, how many values it takes: `2` for a 0/1 column; `|X| + 1` perception or
    /// `|Y| + 1` action codes, padding included. The known values of a column are the integers
    /// `0..categories`; the unknown perception's values lie outside them (a half, or `|X| + 1`),
    /// so a model counting categories reads it as a missing value.
    pub fn categories(self, memory: MemoryModel, schema: &Schema) -> Vec<u64> {
        let mut out = Vec::with_capacity(self.width(memory, schema));
        for slot in slots(memory) {
            match (self, slot) {
                (Encoding::OneHot, Slot::Perception(_)) => {
                    out.extend(std::iter::repeat_n(2, self.perception_width(schema)))
                }
                (Encoding::OneHot, Slot::Action(_)) => {
                    out.extend(std::iter::repeat_n(2, schema.action_count()))
                }
                (Encoding::Codes, Slot::Perception(_)) => {
                    out.push(u64::from(schema.perception_count()) + 1)
                }
                (Encoding::Codes, Slot::Action(_)) => out.push(schema.action_count() as u64 + 1),
            }
        }
        out
    }

    /// Writes the features of `ctx` into `out[..width]`. Columns follow Figure 1: oldest first,
    /// each perception followed by the action taken after it (Model 3: `x_{t-1}, y_{t-1}, x_t`).
    /// A field that holds no valid code (a context not built by a window) reads as "before the
    /// start", so no context makes a model panic. `memory` must be packed for `schema`.
    pub fn encode_into(self, memory: MemoryModel, schema: &Schema, ctx: Context, out: &mut [f64]) {
        let coding = memory.coding();
        let (pw, aw) = (self.perception_width(schema), self.action_width(schema));
        let mut col = 0;
        for slot in slots(memory) {
            match slot {
                Slot::Perception(i) => {
                    let mut code = memory.perception_code(ctx, i);
                    if code > coding.unknown_perception() {
                        code = coding.no_perception();
                    }
                    let cells = &mut out[col..col + pw];
                    match self {
                        Encoding::Codes => cells[0] = f64::from(code),
                        Encoding::OneHot => onehot_perception(schema, coding, code, cells),
                    }
                    col += pw;
                }
                Slot::Action(i) => {
                    let code = memory.action_code(ctx, i).min(coding.no_action());
                    let cells = &mut out[col..col + aw];
                    match self {
                        Encoding::Codes => cells[0] = f64::from(code),
                        Encoding::OneHot => {
                            for (a, cell) in cells.iter_mut().enumerate() {
                                *cell = f64::from(u8::from(usize::from(code) == a));
                            }
                        }
                    }
                    col += aw;
                }
            }
        }
    }

    /// The features of `ctx` as a new vector.
    pub fn encode(self, memory: MemoryModel, schema: &Schema, ctx: Context) -> Vec<f64> {
        let mut out = vec![0.0; self.width(memory, schema)];
        self.encode_into(memory, schema, ctx, &mut out);
        out
    }
}

/// The one-hot columns of perception `code` (a code, the padding or the unknown perception).
fn onehot_perception(schema: &Schema, coding: crate::agents::Coding, code: u32, cells: &mut [f64]) {
    let features = schema.features();
    if code < coding.no_perception() {
        // Mixed radix, first feature most significant: peel the last feature off first.
        let mut rest = code;
        let mut end = cells.len();
        for f in features.iter().rev() {
            let v = f.values.len() as u32;
            let value = rest % v;
            rest /= v;
            if v <= 2 {
                end -= 1;
                cells[end] = f64::from(value);
            } else {
                end -= v as usize;
                let own = &mut cells[end..end + v as usize];
                own.fill(0.0);
                own[value as usize] = 1.0;
            }
        }
    } else if code == coding.unknown_perception() {
        let mut col = 0;
        for f in features {
            let v = f.values.len();
            let n = onehot_columns(v);
            cells[col..col + n].fill(if v <= 2 { 0.5 } else { 1.0 / v as f64 });
            col += n;
        }
    } else {
        cells.fill(0.0);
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
                "encoding '{s}': expected 'onehot' (feature values and one-hot actions) or \
                 'codes' (perception and action codes)"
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

/// The most perception codes whose one-hot columns an [`Encoder`] keeps precomputed (the thesis's
/// 16 and the built-in sensors' 81 and 256 among them): above, a code is decoded on each call.
const MAX_TABLED_PERCEPTIONS: u32 = 4096;

/// [`Encoding::encode_into`] for one model, with what it can precompute: the slots in column order
/// and, for a small schema, the one-hot columns of every perception field value (codes, padding,
/// unknown), so a cloned agent's untabled contexts cost a few copies, not a mixed-radix decode.
#[derive(Debug, Clone)]
struct Encoder {
    memory: MemoryModel,
    encoding: Encoding,
    slots: Vec<Slot>,
    perception_width: usize,
    action_width: usize,
    /// `perception_width` columns for each field value `0..=|X| + 1`; empty when not precomputed.
    perceptions: Vec<f64>,
}

impl Encoder {
    fn new(memory: MemoryModel, schema: &Schema, encoding: Encoding) -> Encoder {
        let coding = memory.coding();
        let pw = encoding.perception_width(schema);
        let mut perceptions = Vec::new();
        if encoding == Encoding::OneHot && schema.perception_count() <= MAX_TABLED_PERCEPTIONS {
            let values = coding.unknown_perception() as usize + 1;
            perceptions = vec![0.0; values * pw];
            for (code, cells) in perceptions.chunks_mut(pw).enumerate() {
                onehot_perception(schema, coding, code as u32, cells);
            }
        }
        Encoder {
            memory,
            encoding,
            slots: slots(memory).collect(),
            perception_width: pw,
            action_width: encoding.action_width(schema),
            perceptions,
        }
    }

    /// Exactly [`Encoding::encode_into`] of this memory, schema and encoding.
    #[inline]
    fn encode_into(&self, schema: &Schema, ctx: Context, out: &mut [f64]) {
        if self.perceptions.is_empty() {
            return self.encoding.encode_into(self.memory, schema, ctx, out);
        }
        let coding = self.memory.coding();
        let (pw, aw) = (self.perception_width, self.action_width);
        let mut col = 0;
        for &slot in &self.slots {
            match slot {
                Slot::Perception(i) => {
                    let mut code = self.memory.perception_code(ctx, i);
                    if code > coding.unknown_perception() {
                        code = coding.no_perception();
                    }
                    let at = code as usize * pw;
                    out[col..col + pw].copy_from_slice(&self.perceptions[at..at + pw]);
                    col += pw;
                }
                Slot::Action(i) => {
                    let code = usize::from(self.memory.action_code(ctx, i).min(coding.no_action()));
                    for (a, cell) in out[col..col + aw].iter_mut().enumerate() {
                        *cell = f64::from(u8::from(code == a));
                    }
                    col += aw;
                }
            }
        }
    }
}

/// Figure 1's rows, stored as distinct contexts (sorted by packed context) with per-action counts.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    memory: MemoryModel,
    schema: Arc<Schema>,
    encoding: Encoding,
    width: usize,
    actions: usize,
    contexts: Vec<Context>,
    /// `actions` counts a row, row-major.
    counts: Vec<u32>,
    features: Vec<f64>,
    total: u64,
}

/// One distinct row of a [`Dataset`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row<'a> {
    pub context: Context,
    pub features: &'a [f64],
    /// How many steps in this context took each action (indexed by action code, `|Y|` entries).
    pub counts: &'a [u32],
}

impl Row<'_> {
    /// The number of steps this row stands for.
    pub fn weight(&self) -> u64 {
        self.counts.iter().map(|&c| u64::from(c)).sum()
    }
}

/// Action counts per context, for [`Dataset::from_traces`]: a slot per packed key for a memory
/// that has a table ([`MAX_TABLE_BITS`]; one index per step, the thesis's sizes), else a sorted
/// map.
enum Grouping {
    Dense {
        slot: Vec<u32>,
        rows: Vec<(Context, [u32; MAX_ACTIONS])>,
    },
    Sparse(BTreeMap<Context, [u32; MAX_ACTIONS]>),
}

impl Grouping {
    fn new(memory: MemoryModel) -> Grouping {
        let bits = memory.context_bits();
        if bits <= MAX_TABLE_BITS {
            Grouping::Dense {
                slot: vec![u32::MAX; 1 << bits],
                rows: Vec::new(),
            }
        } else {
            Grouping::Sparse(BTreeMap::new())
        }
    }

    #[inline]
    fn add(&mut self, ctx: Context, action: usize) {
        match self {
            Grouping::Dense { slot, rows } => {
                let s = &mut slot[ctx.0 as usize];
                if *s == u32::MAX {
                    *s = rows.len() as u32;
                    rows.push((ctx, [0; MAX_ACTIONS]));
                }
                rows[*s as usize].1[action] += 1;
            }
            Grouping::Sparse(map) => map.entry(ctx).or_default()[action] += 1,
        }
    }

    /// The contexts met, ascending, with their counts.
    fn into_sorted(self) -> Vec<(Context, [u32; MAX_ACTIONS])> {
        match self {
            Grouping::Dense { mut rows, .. } => {
                rows.sort_unstable_by_key(|r| r.0);
                rows
            }
            Grouping::Sparse(map) => map.into_iter().collect(),
        }
    }
}

impl Dataset {
    /// One row per step of every trace (each trace an episode, its first steps padded), grouped by
    /// context, with `memory` packed for the traces' common schema. Fails when the traces hold no
    /// step at all, do not share one schema, or the memory does not fit 128 bits of that schema.
    pub fn from_traces(traces: &[Trace], memory: MemoryModel, encoding: Encoding) -> Result<Self> {
        let (schema, memory) = super::super::training_schema(
            traces,
            memory,
            "a classifier",
            crate::agents::CONTEXT_BITS,
        )?;
        let actions = schema.action_count();
        let mut grouped = Grouping::new(memory);
        let mut total = 0u64;
        let unknown = memory.coding().unknown_perception();
        for (n, trace) in traces.iter().enumerate() {
            // A trace built by hand may hold codes its schema has not: refuse, never mis-pack.
            if let Some((t, o)) = trace
                .observations
                .iter()
                .enumerate()
                .find(|(_, o)| o.action.index() >= actions || o.perception.code() > unknown)
            {
                return Err(Error::Invalid(format!(
                    "trace {n} step {t}: perception {} or action {} is not a code of schema \
                     '{}' ({} perceptions, {actions} actions)",
                    o.perception.code(),
                    o.action.code(),
                    schema.name(),
                    schema.perception_count()
                )));
            }
            for_each_context(memory, &trace.observations, |_, ctx, o| {
                grouped.add(ctx, o.action.index());
            });
            total += trace.len() as u64;
        }
        if total == 0 {
            return Err(Error::Invalid(
                "no observations to train on: every trace is empty".into(),
            ));
        }
        let grouped = grouped.into_sorted();
        let width = encoding.width(memory, &schema);
        let mut features = vec![0.0; width * grouped.len()];
        let mut contexts = Vec::with_capacity(grouped.len());
        let mut counts = Vec::with_capacity(grouped.len() * actions);
        for (i, (ctx, c)) in grouped.into_iter().enumerate() {
            encoding.encode_into(
                memory,
                &schema,
                ctx,
                &mut features[i * width..(i + 1) * width],
            );
            contexts.push(ctx);
            counts.extend_from_slice(&c[..actions]);
        }
        Ok(Dataset {
            memory,
            schema,
            encoding,
            width,
            actions,
            contexts,
            counts,
            features,
            total,
        })
    }

    /// The memory, packed for the schema.
    pub fn memory(&self) -> MemoryModel {
        self.memory
    }

    /// The traces' common schema.
    pub fn schema(&self) -> &Arc<Schema> {
        &self.schema
    }

    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// Number of feature columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// `|Y|`, the number of classes.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// For each column, how many values it takes ([`Encoding::categories`]).
    pub fn categories(&self) -> Vec<u64> {
        self.encoding.categories(self.memory, &self.schema)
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
            counts: &self.counts[i * self.actions..(i + 1) * self.actions],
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

    /// The per-action counts of every distinct row (`|Y|` each).
    pub fn counts(&self) -> Vec<Vec<u32>> {
        self.counts
            .chunks(self.actions)
            .map(<[u32]>::to_vec)
            .collect()
    }

    /// Steps per action over the whole dataset (`|Y|` entries).
    pub fn class_totals(&self) -> Vec<u64> {
        let mut out = vec![0u64; self.actions];
        for row in self.counts.chunks(self.actions) {
            for (o, &c) in out.iter_mut().zip(row) {
                *o += u64::from(c);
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
/// distribution over the `actions` of the schema, so a model always answers with a distribution.
#[inline]
pub fn normalise(scores: &mut ActionDist, actions: usize) {
    // The scores past `actions` are zero (and stay so): only the schema's actions are read.
    let head = &mut scores[..actions];
    let sum: f64 = head.iter().sum();
    if sum > 0.0 && sum.is_finite() {
        for s in head.iter_mut() {
            *s /= sum;
        }
    } else {
        *scores = uniform_dist(actions);
    }
}

/// Turns class counts (one per action of the schema) into frequencies.
#[inline(always)]
pub fn frequencies(counts: &[f64]) -> ActionDist {
    // `|Y|` a constant, so the thesis's five counts are five divisions in a row (a decision
    // tree's leaf read when its table does not hold the context).
    #[inline]
    fn of<const N: usize>(counts: &[f64]) -> ActionDist {
        let mut d = dist_of(counts);
        normalise(&mut d, N);
        d
    }
    with_action_count!(counts.len(), N => if counts.len() == N {
        of::<N>(counts)
    } else {
        let mut d = dist_of(counts);
        normalise(&mut d, counts.len());
        d
    })
}

/// A trained classifier over encoded features.
pub trait Classifier: Send + Sync {
    /// Writes the class distribution (summing to 1 over the schema's actions, zero after them) of
    /// a feature vector into `out`, without allocating.
    fn classify(&self, features: &[f64], out: &mut ActionDist);

    /// Checks that a classifier (say one read from a file) is consistent, takes `width` features
    /// and gives `actions` classes; the message says what is wrong.
    fn check(&self, width: usize, actions: usize) -> std::result::Result<(), String>;
}

/// A classifier acting as a policy: it encodes each context and acts by the classifier's argmax.
#[derive(Debug, Clone)]
pub struct ClassifierModel<C> {
    label: String,
    memory: MemoryModel,
    schema: Arc<Schema>,
    encoding: Encoding,
    encoder: Encoder,
    width: usize,
    classifier: C,
    /// The distribution of every packed context of a small memory over the schema's actions; empty
    /// for long memories (not an `Option`: its test was one more compare and branch in every
    /// lookup).
    table: ContextTable,
    /// The distributions computed so far of the contexts the table does not hold.
    memo: SharedMemo<Context, ActionDist>,
}

impl<C: Classifier> ClassifierModel<C> {
    /// Wraps a classifier, checking it takes this encoding's features of `schema` (`memory`
    /// packed for it), and precomputes the distribution of every context when the memory is small.
    pub fn new(
        label: impl Into<String>,
        memory: MemoryModel,
        schema: Arc<Schema>,
        encoding: Encoding,
        classifier: C,
    ) -> Result<Self> {
        if memory.coding() != crate::agents::Coding::of(&schema) {
            return Err(Error::Invalid(format!(
                "memory {memory} is not packed for schema '{}'",
                schema.name()
            )));
        }
        let width = encoding.width(memory, &schema);
        classifier
            .check(width, schema.action_count())
            .map_err(Error::Invalid)?;
        let mut model = ClassifierModel {
            label: label.into(),
            memory,
            encoder: Encoder::new(memory, &schema, encoding),
            schema,
            encoding,
            width,
            classifier,
            table: ContextTable::empty(),
            memo: SharedMemo::new(),
        };
        // Fields that hold no code read as padding, so only canonical contexts are computed, the
        // unknown perception's included (a value outside the schema, which only a foreign trace
        // shows: 210 of the 1944 canonical contexts of the thesis's Model 3). Leaving those to be
        // computed when asked marked their rows, and testing the mark was a sixth of a lookup.
        let ny = model.schema.action_count();
        let mut features = vec![0.0; width];
        let table = ContextTable::canonical(memory, MAX_TABLE_BITS, ny, |c, row| {
            let d = model.compute_with(c, &mut features);
            debug_assert!(d[ny..].iter().all(|&p| p == 0.0), "mass past |Y|");
            row.copy_from_slice(&d[..ny]);
        });
        model.table = table.unwrap_or_else(ContextTable::empty);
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
        // The buffer must be initialised, and clearing all `MAX_FEATURES` numbers for the
        // thesis's 13 features was about 6% of an untabled lookup's time (perf).
        const SMALL: usize = 32;
        if self.width <= SMALL {
            self.compute_with(ctx, &mut [0.0; SMALL][..self.width])
        } else if self.width <= MAX_FEATURES {
            self.compute_with(ctx, &mut [0.0; MAX_FEATURES][..self.width])
        } else {
            self.compute_with(ctx, &mut vec![0.0; self.width])
        }
    }

    /// [`Self::compute`] with the features encoded into `x` (`width` numbers): the table's
    /// thousands of contexts reuse one buffer instead of clearing a new one each.
    fn compute_with(&self, ctx: Context, x: &mut [f64]) -> ActionDist {
        let mut out = [0.0; MAX_ACTIONS];
        self.encoder.encode_into(&self.schema, ctx, x);
        self.classifier.classify(x, &mut out);
        out
    }

    /// The distribution of a context the table does not hold, memoised. Out of line, so that a
    /// table lookup inlined in a caller's loop is a few instructions (the memo's call kept the
    /// context spilled to the stack at every lookup).
    #[cold]
    #[inline(never)]
    fn untabled(&self, ctx: Context) -> ActionDist {
        self.memo.get_or(ctx, || self.compute(ctx))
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
        // One `dist_of` of a row that is the table's or the one computed: a caller reading a few
        // entries loads only those from the table, where returning either of two arrays joined
        // them through a copy on the stack (the table's row written out whole at every lookup).
        let computed: ActionDist;
        let row = match self.table.get(ctx) {
            Some(row) => row,
            None => {
                computed = self.untabled(ctx);
                &computed[..]
            }
        };
        dist_of(row)
    }

    fn is_stochastic(&self) -> bool {
        false
    }

    fn schema(&self) -> Arc<Schema> {
        self.schema.clone()
    }
}

#[derive(Serialize)]
struct ModelRef<'a, C> {
    label: &'a str,
    memory: MemoryModel,
    /// Left out for the thesis's sensor, so its models read as before.
    #[serde(skip_serializing_if = "Option::is_none")]
    schema: Option<&'a Schema>,
    encoding: Encoding,
    classifier: &'a C,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelParts<C> {
    label: String,
    memory: MemoryModel,
    #[serde(default)]
    schema: Option<Schema>,
    encoding: Encoding,
    classifier: C,
}

/// The table is not written: it is rebuilt (and the classifier checked) when a model is read.
impl<C: Serialize> Serialize for ClassifierModel<C> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        ModelRef {
            label: &self.label,
            memory: self.memory,
            schema: (!self.schema.is_bits4()).then_some(&*self.schema),
            encoding: self.encoding,
            classifier: &self.classifier,
        }
        .serialize(s)
    }
}

impl<'de, C: Deserialize<'de> + Classifier> Deserialize<'de> for ClassifierModel<C> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let parts = ModelParts::<C>::deserialize(d)?;
        let schema = parts.schema.map_or_else(Schema::shared_bits4, Arc::new);
        let memory = parts
            .memory
            .for_schema(&schema)
            .map_err(serde::de::Error::custom)?;
        ClassifierModel::new(
            parts.label,
            memory,
            schema,
            parts.encoding,
            parts.classifier,
        )
        .map_err(serde::de::Error::custom)
    }
}

/// The fit every classifier's [`Learner`](super::super::Learner) shares: Figure 1's rows of the
/// traces (on their common schema), the classifier `train` builds on them, and that classifier as
/// a policy.
pub(crate) fn fit_classifier<C: Classifier>(
    traces: &[Trace],
    label: &str,
    memory: MemoryModel,
    encoding: Encoding,
    train: impl FnOnce(&Dataset) -> C,
) -> Result<ClassifierModel<C>> {
    let data = Dataset::from_traces(traces, memory, encoding)?;
    let classifier = train(&data);
    ClassifierModel::new(
        label,
        data.memory,
        data.schema.clone(),
        encoding,
        classifier,
    )
}

/// The squared Euclidean distances from `x` to each of the `rows` rows of row-major `features`
/// (`width` a row), read from `ones` (the rows' [`Ones`]) when both the rows and `x` are 0/1.
pub(crate) fn squared_distances(
    features: &[f64],
    (rows, width): (usize, usize),
    ones: Option<&Ones>,
    x: &[f64],
) -> Vec<f64> {
    let binary = |v: &f64| *v == 0.0 || *v == 1.0;
    match ones {
        Some(ones) if x.iter().all(binary) => {
            // |x - r|^2 = |x| + |r| - 2 x.r for 0/1 vectors: every term a small integer, so the
            // same number the full sum gives, exactly.
            let in_x: f64 = x.iter().sum();
            ones.starts
                .windows(2)
                .map(|w| {
                    let row = &ones.positions[w[0] as usize..w[1] as usize];
                    let common: f64 = row.iter().map(|&p| x[p as usize]).sum();
                    in_x + row.len() as f64 - 2.0 * common
                })
                .collect()
        }
        _ => (0..rows)
            .map(|r| {
                features[r * width..(r + 1) * width]
                    .iter()
                    .zip(x)
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum::<f64>()
            })
            .collect(),
    }
}

/// Where each row of row-major features holds a 1, when every value is 0 or 1 (a one-hot
/// encoding; a thesis Model 3 row holds two perceptions' obstacle bits and an action's among 13
/// features): a distance then reads a row's ones, not its whole width. Derived from the rows,
/// never stored.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct Ones {
    /// Row `r`'s positions are `positions[starts[r]..starts[r + 1]]`.
    starts: Vec<u32>,
    positions: Vec<u32>,
}

impl Ones {
    /// `None` when a value is not 0 or 1, or `features` is not `rows` rows of `width`.
    pub(crate) fn of(features: &[f64], (rows, width): (usize, usize)) -> Option<Ones> {
        if width == 0
            || rows.checked_mul(width) != Some(features.len())
            || u32::try_from(features.len()).is_err()
            || features.iter().any(|&v| v != 0.0 && v != 1.0)
        {
            return None;
        }
        let mut ones = Ones {
            starts: vec![0],
            positions: Vec::new(),
        };
        for row in features.chunks_exact(width) {
            ones.positions.extend(
                row.iter()
                    .enumerate()
                    .filter(|(_, v)| **v == 1.0)
                    .map(|(i, _)| i as u32),
            );
            ones.starts.push(ones.positions.len() as u32);
        }
        Some(ones)
    }
}

/// What a distance-based classifier (knn, pnn) derives from its training rows on first use, never
/// stored: the rows' [`Ones`] and each row's number of steps.
#[derive(Debug, Clone, Default)]
pub(crate) struct RowIndex(std::sync::OnceLock<DerivedRows>);

#[derive(Debug, Clone)]
pub(crate) struct DerivedRows {
    pub(crate) ones: Option<Ones>,
    pub(crate) weights: Vec<f64>,
}

/// Derived from the rows, so two classifiers whose rows are equal have equal indexes.
impl PartialEq for RowIndex {
    fn eq(&self, _: &RowIndex) -> bool {
        true
    }
}

impl RowIndex {
    /// The index of `features` (row-major, `width` a row) with per-action `counts`.
    pub(crate) fn get(&self, features: &[f64], width: usize, counts: &[Vec<u32>]) -> &DerivedRows {
        self.0.get_or_init(|| DerivedRows {
            ones: Ones::of(features, (counts.len(), width)),
            weights: counts
                .iter()
                .map(|c| c.iter().map(|&c| f64::from(c)).sum())
                .collect(),
        })
    }

    /// [`squared_distances`] from `x` to every row, read from the rows' ones where it can.
    pub(crate) fn distances(
        &self,
        features: &[f64],
        width: usize,
        counts: &[Vec<u32>],
        x: &[f64],
    ) -> Vec<f64> {
        let ones = self.get(features, width, counts).ones.as_ref();
        squared_distances(features, (counts.len(), width), ones, x)
    }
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
/// features with class counts) is consistent, takes `width` features and counts `actions`
/// classes; `name` (the learner's) starts every message.
pub(crate) fn check_rows(
    name: &str,
    row_width: usize,
    features: &[f64],
    counts: &[Vec<u32>],
    width: usize,
    actions: usize,
) -> std::result::Result<(), String> {
    if row_width != width {
        return Err(format!(
            "{name}: rows of {row_width} features, the encoding has {width}"
        ));
    }
    if counts.is_empty() {
        return Err(format!("{name}: the model holds no training rows"));
    }
    if let Some(i) = counts.iter().position(|c| c.len() != actions) {
        return Err(format!(
            "{name}: row {i} counts {} actions, the schema has {actions}",
            counts[i].len()
        ));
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

            fn seed_matters(&self, _traces: &[$crate::trace::Trace]) -> bool {
                false
            }
        }
    };
}
pub(crate) use feature_learner;

/// `$body` with the constant `$N` equal to the number of actions `$n` (1 to [`MAX_ACTIONS`]; any
/// other `$n` gets [`MAX_ACTIONS`]), so that a classifier's loops over the actions have a constant
/// trip count, as the thesis's five once made them, instead of running over 16 entries or a
/// runtime length.
macro_rules! with_action_count {
    ($n:expr, $N:ident => $body:expr) => {
        match $n {
            1 => {
                const $N: usize = 1;
                $body
            }
            2 => {
                const $N: usize = 2;
                $body
            }
            3 => {
                const $N: usize = 3;
                $body
            }
            4 => {
                const $N: usize = 4;
                $body
            }
            5 => {
                const $N: usize = 5;
                $body
            }
            6 => {
                const $N: usize = 6;
                $body
            }
            7 => {
                const $N: usize = 7;
                $body
            }
            8 => {
                const $N: usize = 8;
                $body
            }
            9 => {
                const $N: usize = 9;
                $body
            }
            10 => {
                const $N: usize = 10;
                $body
            }
            11 => {
                const $N: usize = 11;
                $body
            }
            12 => {
                const $N: usize = 12;
                $body
            }
            13 => {
                const $N: usize = 13;
                $body
            }
            14 => {
                const $N: usize = 14;
                $body
            }
            15 => {
                const $N: usize = 15;
                $body
            }
            _ => {
                const $N: usize = $crate::world::MAX_ACTIONS;
                $body
            }
        }
    };
}
pub(crate) use with_action_count;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::agents::ContextWindow;
    use crate::trace::Observation;
    use crate::world::{Action, Perception};

    pub(crate) fn p(code: u8) -> Perception {
        Perception::from_code(code).unwrap()
    }

    #[test]
    fn dense_and_sparse_grouping_agree() {
        // The same contexts and actions, counted by a slot per key and by the sorted map.
        let m = MemoryModel::MODEL3;
        let mut dense = Grouping::new(m);
        let mut sparse = Grouping::Sparse(BTreeMap::new());
        assert!(matches!(dense, Grouping::Dense { .. }));
        let mut w = ContextWindow::new();
        for t in 0..500u32 {
            w.push_perception(p(((t * 11 + t / 7) % 16) as u8));
            let ctx = m.context(&w);
            let y = ((t * 5 + t / 3) % 5) as usize;
            dense.add(ctx, y);
            sparse.add(ctx, y);
            w.push_action(Action::GRID[y]);
        }
        let (d, s) = (dense.into_sorted(), sparse.into_sorted());
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "ascending");
        assert_eq!(d, s);
        assert_eq!(d.iter().map(|r| r.1.iter().sum::<u32>()).sum::<u32>(), 500);
        // A memory past the tables' bits is grouped by the map.
        assert!(matches!(
            Grouping::new(MemoryModel::new(4, 0).unwrap()),
            Grouping::Sparse(_)
        ));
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

    /// The context of step `t` of a trace, `memory` packed for the trace's schema.
    pub(crate) fn context_at(trace: &Trace, memory: MemoryModel, t: usize) -> Context {
        let memory = memory.for_schema(&trace.schema).unwrap();
        let mut w = memory.window();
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
        let b = &Schema::bits4();
        assert_eq!(Encoding::Codes.encode(m3, b, c0), vec![16.0, 5.0, 10.0]);
        assert_eq!(
            Encoding::OneHot.encode(m3, b, c0),
            vec![0., 0., 0., 0., 0., 0., 0., 0., 0., 1., 0., 1., 0.]
        );
        // Step 1: x_{t-1} = 1010, y_{t-1} = left (code 2), x_t = right.
        assert_eq!(Encoding::Codes.encode(m3, b, c1), vec![10.0, 2.0, 1.0]);
        assert_eq!(
            Encoding::OneHot.encode(m3, b, c1),
            vec![1., 0., 1., 0., 0., 0., 1., 0., 0., 0., 0., 0., 1.]
        );
        assert_eq!(Encoding::OneHot.width(m3, b), 13);
        assert_eq!(Encoding::Codes.categories(m3, b), vec![17, 6, 17]);
        let m1 = MemoryModel::MODEL1;
        assert_eq!(
            Encoding::Codes.encode(m1, b, context_at(&t, m1, 1)),
            vec![1.0]
        );
        let m2 = MemoryModel::MODEL2;
        assert_eq!(
            Encoding::Codes.encode(m2, b, context_at(&t, m2, 1)),
            vec![10.0, 1.0]
        );
        // (2,2): x_{t-1}, y_{t-1}, x_t preceded by y_{t-2}, the oldest item first.
        let m22 = MemoryModel::new(2, 2).unwrap();
        assert_eq!(
            Encoding::Codes.encode(m22, b, context_at(&t, m22, 1)),
            vec![5.0, 10.0, 2.0, 1.0]
        );
    }

    /// A foreign schema: `bump` in {no, yes}, `dirt` in {none, some, lots} (code `3 bump + dirt`,
    /// one-hot columns `bump, dirt=none, dirt=some, dirt=lots`), actions `fwd, turn_l, turn_r`.
    pub(crate) fn foreign() -> Arc<Schema> {
        use crate::world::Feature;
        Arc::new(
            Schema::new(
                "robot",
                vec![
                    Feature::new("bump", &["no", "yes"]),
                    Feature::new("dirt", &["none", "some", "lots"]),
                ],
                vec!["fwd".into(), "turn_l".into(), "turn_r".into()],
            )
            .unwrap(),
        )
    }

    /// A trace of the foreign schema from (bump, dirt, action) codes.
    pub(crate) fn foreign_trace(steps: &[(u32, u32, u8)]) -> Trace {
        let schema = foreign();
        Trace {
            observations: steps
                .iter()
                .map(|&(b, d, a)| Observation::new(schema.encode(&[b, d]), Action::new(a)))
                .collect(),
            schema,
            ..Trace::default()
        }
    }

    /// The hand-worked data of the classifiers' foreign-schema tests (Model 1): (no, none) fwd x2,
    /// (yes, some) fwd x1, (no, lots) turn_l x2, (yes, lots) turn_r x1.
    pub(crate) fn foreign_data() -> Vec<Trace> {
        vec![foreign_trace(&[
            (0, 0, 0),
            (0, 0, 0),
            (1, 1, 0),
            (0, 2, 1),
            (0, 2, 1),
            (1, 2, 2),
        ])]
    }

    /// The Model 1 context of a foreign perception (`None`: the unknown perception).
    pub(crate) fn foreign_ctx(x: Option<(u32, u32)>) -> Context {
        let schema = foreign();
        let m1 = MemoryModel::MODEL1.for_schema(&schema).unwrap();
        let mut w = m1.window();
        w.push_perception(x.map_or(schema.unknown(), |(b, d)| schema.encode(&[b, d])));
        m1.context(&w)
    }

    #[test]
    fn foreign_columns_by_hand() {
        let schema = foreign();
        let m3 = MemoryModel::MODEL3.for_schema(&schema).unwrap();
        // |X| = 6: padding 6, unknown 7; |Y| = 3: padding 3.
        assert_eq!(Encoding::OneHot.perception_width(&schema), 4);
        assert_eq!(Encoding::OneHot.width(m3, &schema), 4 + 3 + 4);
        assert_eq!(Encoding::Codes.width(m3, &schema), 3);
        assert_eq!(Encoding::OneHot.categories(m3, &schema), vec![2; 11]);
        assert_eq!(Encoding::Codes.categories(m3, &schema), vec![7, 4, 7]);
        let t = foreign_trace(&[(1, 2, 2), (0, 1, 0)]);
        let ctx = |step: usize| context_at(&t, MemoryModel::MODEL3, step);
        // Step 0: x_{t-1} and y_{t-1} before the start, x_t = (yes, lots).
        assert_eq!(
            Encoding::OneHot.encode(m3, &schema, ctx(0)),
            vec![0., 0., 0., 0., 0., 0., 0., 1., 0., 0., 1.]
        );
        assert_eq!(
            Encoding::Codes.encode(m3, &schema, ctx(0)),
            vec![6., 3., 5.]
        );
        // Step 1: x_{t-1} = (yes, lots), y_{t-1} = turn_r, x_t = (no, some).
        assert_eq!(
            Encoding::OneHot.encode(m3, &schema, ctx(1)),
            vec![1., 0., 0., 1., 0., 0., 1., 0., 0., 1., 0.]
        );
        assert_eq!(
            Encoding::Codes.encode(m3, &schema, ctx(1)),
            vec![5., 2., 1.]
        );
        // The unknown perception: each feature's uniform expectation, and code |X| + 1.
        let u = foreign_ctx(None);
        let m1 = MemoryModel::MODEL1.for_schema(&schema).unwrap();
        let third = 1.0 / 3.0;
        assert_eq!(
            Encoding::OneHot.encode(m1, &schema, u),
            vec![0.5, third, third, third]
        );
        assert_eq!(Encoding::Codes.encode(m1, &schema, u), vec![7.0]);
        // Padding: all zeros, code |X| (a 3-bit field holds nothing past the unknown 7).
        assert_eq!(
            Encoding::OneHot.encode(m1, &schema, Context(6)),
            vec![0.0; 4]
        );
        assert_eq!(Encoding::Codes.encode(m1, &schema, Context(6)), vec![6.0]);
        let d =
            Dataset::from_traces(&foreign_data(), MemoryModel::MODEL1, Encoding::OneHot).unwrap();
        assert_eq!(d.actions(), 3);
        assert_eq!(d.memory().coding(), m1.coding());
        assert_eq!(d.class_totals(), [3, 2, 1]);
        assert_eq!(d.row(0).counts, [2, 0, 0]);
        assert_eq!(d.row(0).features, [0.0, 1.0, 0.0, 0.0]);
        // normalise falls back to uniform over the schema's three actions.
        let mut zero = [0.0; MAX_ACTIONS];
        normalise(&mut zero, 3);
        assert_eq!(zero[..4], [third, third, third, 0.0]);
    }

    #[test]
    fn mixed_schemas_and_foreign_codes_are_errors() {
        let mut bad = foreign_trace(&[(0, 0, 0)]);
        bad.observations[0].action = Action::new(3);
        let e = Dataset::from_traces(&[bad], MemoryModel::MODEL1, Encoding::OneHot).unwrap_err();
        assert!(e.to_string().contains("step 0"), "{e}");
        let mixed = [foreign_trace(&[(0, 0, 0)]), trace(&[(1, Action::UP)])];
        assert!(Dataset::from_traces(&mixed, MemoryModel::MODEL1, Encoding::OneHot).is_err());
    }

    #[test]
    fn dataset_groups_steps_by_context_per_episode() {
        let a = trace(&[(1, Action::UP), (1, Action::UP), (1, Action::DOWN)]);
        let b = trace(&[(1, Action::LEFT)]);
        let d = Dataset::from_traces(&[a, b], MemoryModel::MODEL2, Encoding::Codes).unwrap();
        assert_eq!(d.total(), 4);
        // (pad, 1) twice (once per episode: the window restarts), (1, 1) twice.
        assert_eq!(d.len(), 2);
        let rows: Vec<_> = d
            .rows()
            .map(|r| (r.features.to_vec(), r.counts.to_vec()))
            .collect();
        assert!(d.contexts().windows(2).all(|w| w[0] < w[1]));
        assert!(rows.contains(&(vec![1.0, 1.0], vec![1, 1, 0, 0, 0])));
        assert!(rows.contains(&(vec![16.0, 1.0], vec![1, 0, 1, 0, 0])));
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
        let b = &Schema::bits4();
        assert_eq!(Encoding::Codes.encode(m, b, bad), vec![3.0, 5.0, 16.0]);
        // The unknown perception (17) is neither padding nor a code, in both encodings.
        let unknown = Context(17 | (3 << 5) | (5 << 10));
        assert_eq!(Encoding::Codes.encode(m, b, unknown), vec![3.0, 5.0, 17.0]);
        let onehot = Encoding::OneHot.encode(m, b, unknown);
        assert_eq!(onehot[9..], [0.5; 4]);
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
    use crate::trace::Observation;
    use crate::world::{Action, Feature, Perception};
    use proptest::prelude::*;

    /// One to three traces of 1..40 random steps of the thesis's sensor.
    pub(crate) fn arb_traces() -> impl Strategy<Value = Vec<Trace>> {
        let step = (0u8..16, 0u8..5).prop_map(|(x, a)| (x, Action::new(a)));
        prop::collection::vec(prop::collection::vec(step, 1..40), 1..4)
            .prop_map(|ts| ts.iter().map(|t| trace(t)).collect())
    }

    /// A random schema: 1-12 features of 2-6 values, 2-9 actions.
    pub(crate) fn arb_schema() -> impl Strategy<Value = Arc<Schema>> {
        (prop::collection::vec(2usize..=6, 1..=12), 2usize..=9).prop_map(|(values, actions)| {
            let features = values
                .iter()
                .enumerate()
                .map(|(f, &v)| Feature {
                    name: format!("f{f}"),
                    values: (0..v).map(|i| format!("v{i}")).collect(),
                })
                .collect();
            let actions = (0..actions).map(|a| format!("a{a}")).collect();
            Arc::new(Schema::new("random", features, actions).unwrap())
        })
    }

    /// A random schema and one to three traces of 1..40 random steps of it; about one perception
    /// in twenty is the unknown one.
    pub(crate) fn arb_schema_traces() -> impl Strategy<Value = (Arc<Schema>, Vec<Trace>)> {
        arb_schema().prop_flat_map(|schema| {
            let x = u64::from(schema.perception_count());
            let y = schema.action_count() as u8;
            let step = (0..x * 20 / 19 + 1, 0..y);
            let traces = prop::collection::vec(prop::collection::vec(step, 1..40), 1..4);
            (Just(schema), traces).prop_map(|(schema, traces)| {
                let unknown = schema.unknown();
                let traces = traces
                    .into_iter()
                    .map(|steps| Trace {
                        observations: steps
                            .into_iter()
                            .map(|(x, a)| {
                                let p = u32::try_from(x)
                                    .ok()
                                    .filter(|&c| c < schema.perception_count())
                                    .map_or(unknown, Perception::new);
                                Observation::new(p, Action::new(a))
                            })
                            .collect(),
                        schema: schema.clone(),
                        ..Trace::default()
                    })
                    .collect();
                (schema, traces)
            })
        })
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

    /// Checks that `dist` is a distribution over the first `actions` actions, zero after them.
    pub(crate) fn assert_distribution(dist: &ActionDist, actions: usize) {
        let sum: f64 = dist.iter().sum();
        assert!((sum - 1.0).abs() < 1e-9, "sums to {sum}: {dist:?}");
        assert!(
            dist.iter().all(|&p| (0.0..=1.0 + 1e-12).contains(&p)),
            "{dist:?}"
        );
        assert!(dist[actions..].iter().all(|&p| p == 0.0), "{dist:?}");
    }

    /// Contexts to probe a policy with: every training context, random packed keys (invalid
    /// fields included), and the table and computed paths must agree.
    pub(crate) fn check_policy<C: Classifier>(
        model: &ClassifierModel<C>,
        traces: &[Trace],
        keys: &[u128],
    ) {
        let memory = model.memory();
        let actions = model.schema().action_count();
        for t in traces {
            let mut w = memory.window();
            for o in &t.observations {
                w.push_perception(o.perception);
                let ctx = memory.context(&w);
                let d = model.distribution(ctx);
                assert_distribution(&d, actions);
                assert_eq!(d, model.compute(ctx));
                // A bit above the key's lowest 64 is read by neither the table nor the encoding.
                let high = Context(ctx.0 | 1 << 100);
                assert_eq!(model.distribution(high), d);
                assert_eq!(model.compute(high), d);
                w.push_action(o.action);
            }
        }
        for &k in keys {
            let d = model.distribution(Context(k));
            assert_distribution(&d, actions);
            assert_eq!(d, model.compute(Context(k)));
        }
        // Contexts of the unknown perception, newest and oldest, which a small memory's table
        // holds too.
        let unknown = u128::from(memory.coding().unknown_perception());
        let oldest = memory.perception_shift(memory.perceptions() - 1);
        for ctx in [Context(unknown), Context(unknown << oldest)] {
            let d = model.distribution(ctx);
            assert_distribution(&d, actions);
            assert_eq!(d, model.compute(ctx));
        }
    }

    /// Fits `learner` on random-schema traces and probes it; the model states the traces' schema.
    pub(crate) fn check_on_schema<C, L>(
        learner: &L,
        schema: &Schema,
        traces: &[Trace],
        keys: &[u128],
    ) where
        C: Classifier,
        L: crate::learn::Learner<Model = ClassifierModel<C>>,
    {
        let model = learner.fit(traces, "p").unwrap();
        assert_eq!(*model.schema(), *schema);
        check_policy(&model, traces, keys);
    }

    proptest! {
        /// The precomputed encoder writes exactly the encoding's columns, for any field values.
        #[test]
        fn encoder_matches_the_encoding(
            schema in arb_schema(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            keys in prop::collection::vec(any::<u128>(), 16),
        ) {
            let memory = memory.for_schema(&schema).unwrap();
            let encoder = Encoder::new(memory, &schema, encoding);
            let width = encoding.width(memory, &schema);
            for k in keys {
                let mut out = vec![f64::NAN; width];
                encoder.encode_into(&schema, Context(k), &mut out);
                prop_assert_eq!(&out, &encoding.encode(memory, &schema, Context(k)));
            }
        }
    }

    proptest! {
        /// The distances read from the rows' ones are the full sums, bit for bit, for 0/1 rows and
        /// queries; rows or a query with another value are summed in full (no ones).
        #[test]
        fn distances_from_the_ones_are_the_full_sums(
            width in 1usize..12,
            cells in prop::collection::vec(0u8..3, 0..120),
            query in prop::collection::vec(0u8..3, 12),
            binary in any::<bool>(),
        ) {
            let value = |v: u8| if binary { f64::from(v.min(1)) } else { f64::from(v) * 0.5 };
            let rows = cells.len() / width;
            let features: Vec<f64> = cells[..rows * width].iter().map(|&v| value(v)).collect();
            let x: Vec<f64> = query[..width].iter().map(|&v| value(v)).collect();
            let ones = Ones::of(&features, (rows, width));
            let all_binary = features.iter().all(|&v| v == 0.0 || v == 1.0);
            prop_assert_eq!(ones.is_some(), all_binary);
            let got = squared_distances(&features, (rows, width), ones.as_ref(), &x);
            let full: Vec<f64> = features
                .chunks_exact(width)
                .map(|r| r.iter().zip(&x).map(|(a, b)| (a - b) * (a - b)).sum())
                .collect();
            prop_assert_eq!(got, full);
            // A count of rows that does not match the features gets no ones.
            prop_assert!(Ones::of(&features, (rows + 1, width)).is_none());
        }
    }

    #[test]
    fn distances_by_hand() {
        // Rows [1 0 1 0], [0 0 0 1]; query [1 1 0 0]: 2 differ, then 3.
        let features = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let ones = Ones::of(&features, (2, 4)).unwrap();
        assert_eq!(
            (ones.starts.as_slice(), ones.positions.as_slice()),
            (&[0, 2, 3][..], &[0, 2, 3][..])
        );
        let distances = |x: &[f64]| squared_distances(&features, (2, 4), Some(&ones), x);
        assert_eq!(distances(&[1.0, 1.0, 0.0, 0.0]), [2.0, 3.0]);
        // A query of another value is summed in full: (1 - 0.5)^2 + 1 + 1 = 2.25, 0.25 + 1 + 1.
        assert_eq!(distances(&[0.5, 1.0, 0.0, 0.0]), [2.25, 2.25]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// Every classifier, on a random schema: fit and predict never panic, distributions sum
        /// to one over the schema's actions and are zero after them.
        #[test]
        fn every_classifier_on_random_schemas(
            (schema, traces) in arb_schema_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            seed in any::<u64>(),
            keys in prop::collection::vec(any::<u128>(), 8),
        ) {
            use crate::learn::{DecisionTreeParams, KnnParams, NaiveBayesParams, PnnParams, RpropParams};
            check_on_schema(&DecisionTreeParams::new(memory).encoding(encoding), &schema, &traces, &keys);
            check_on_schema(&KnnParams::new(memory).encoding(encoding), &schema, &traces, &keys);
            check_on_schema(&NaiveBayesParams::new(memory).encoding(encoding), &schema, &traces, &keys);
            check_on_schema(&PnnParams::new(memory).encoding(encoding), &schema, &traces, &keys);
            let rprop = RpropParams::new(memory).encoding(encoding).seed(seed).iterations(5).unwrap();
            check_on_schema(&rprop, &schema, &traces, &keys);
        }
    }
}
