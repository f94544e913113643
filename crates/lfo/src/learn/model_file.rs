//! Model files: a trained model as JSON, so that training and use can be separate runs.
//!
//! ```text
//! {
//!   "format": "lfo-model",
//!   "version": 1,
//!   "kind": "pfa",                       (or "transducer", "dt", "knn", "nb", "pnn", "rprop")
//!   "label": "rnd_walk",
//!   "memory": {"perceptions": 2, "actions": 1},
//!   "params": {"alphabet": 5},           (the transducer: {}, or {"smoothing": "kneser_ney"})
//!   "counts": {...}
//! }
//! ```
//!
//! A PFA acting by another reading than the printed formula adds it to its params:
//! `{"alphabet": 5, "reading": "smoothed", "alpha": 1.0}` ([`PfaReading`]); without it a file reads
//! as the printed formula, so files written before readings existed keep their meaning.
//!
//! Counts are sorted arrays, one row per line, contexts as their packed `u64`
//! ([`Context`](crate::agents::Context)), so the same model always gives byte-identical files:
//! - pfa: `"states": [[q, [#(q,up) .. #(q,stand)], #out q], ...]` ascending by `q`, and
//!   `"transitions": [[q, a, x', #(q, a, q')], ...]` ascending by `(q, a, x')`.
//! - transducer: `"contexts": [[c, [C(c,up) .. C(c,stand)]], ...]` for the full memory only (the
//!   back-off levels are their sums, rebuilt on load).
//!
//! - classifiers (`dt`, `knn`, `nb`, `pnn`, `rprop`): `"params": {"encoding": "onehot"}` and
//!   `"counts"` the classifier's own fields (tree nodes, stored rows, log-probabilities or weights,
//!   as its serde form); the per-context table is rebuilt on load, after checking the classifier
//!   takes this memory's features.
//!
//! Loading checks the format and version first, then that the counts are consistent (sorted, valid
//! contexts, transitions adding up to the state counts), naming the file in every error.
//!
//! A learner's model gets its `kind` and its place in [`AnyModel`] from its registry line
//! ([`super::registry`]); here it implements `StoredModel`: its `params` and `counts`.

use super::SequenceModel;
use super::bayes::{NaiveBayes, NbColumn};
use super::features::{Classifier, ClassifierModel, Encoding};
use super::knn::Knn;
use super::mlp::Mlp;
use super::pfa::{Pfa, StateRow, TransitionCount};
use super::pfa_policy::{PfaPolicy, PfaReading};
use super::pnn::Pnn;
use super::transducer::{Smoothing, Transducer};
use super::tree::DecisionTree;
use super::{AnyModel, LearnerKind};
use crate::agents::{Behaviour, MemoryModel, Policy};
use crate::error::{Error, Result};
use crate::fsio;
use crate::world::{MAX_ACTIONS, Schema};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::{self, Write};
use std::path::Path;
use std::sync::Arc;

/// The `format` field of every model file.
pub const FORMAT: &str = "lfo-model";
/// The model-file version this library reads and writes.
pub const VERSION: u64 = 1;

/// A bare automaton acts by the printed formula.
impl From<Pfa> for AnyModel {
    fn from(m: Pfa) -> Self {
        AnyModel::Pfa(m.into())
    }
}

impl AnyModel {
    /// The `kind` field: the name of the learner that made it.
    pub fn kind(&self) -> &'static str {
        self.learner().name()
    }

    /// The model file's text.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let mut buf = Vec::new();
        self.write_json(&mut buf)
            .map_err(|e| Error::Invalid(format!("serialising model: {e}")))?;
        Ok(buf)
    }

    /// Writes the model file atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        fsio::write_atomic(path, |w| self.write_json(w).map_err(|e| Error::io(path, e)))
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<AnyModel> {
        let text = fsio::read_to_string(path)?;
        AnyModel::from_json(&text, &path.display().to_string())
    }

    /// Parses a model file's text; `file` names it in errors.
    pub fn from_json(text: &str, file: &str) -> Result<AnyModel> {
        let header: Header = serde_json::from_str(text).map_err(|e| json_error(file, &e))?;
        if header.format != FORMAT {
            return Err(Error::in_file(
                file,
                format!(
                    "format '{}' is not an lfo model (expected \"format\": \"{FORMAT}\")",
                    header.format
                ),
            ));
        }
        if header.version != VERSION {
            return Err(Error::Invalid(format!(
                "model file {file} has format version {}; this lfo reads version {VERSION}",
                header.version
            )));
        }
        let kind: LearnerKind = header.kind.parse().map_err(|_| {
            Error::in_file(
                file,
                format!(
                    "unknown model kind '{}': expected one of {}",
                    header.kind,
                    LearnerKind::names().collect::<Vec<_>>().join(", ")
                ),
            )
        })?;
        AnyModel::read_kind(kind, text, file)
    }
}

/// A model kind's part of the file: its `params` and `counts`.
pub(crate) trait StoredModel: Behaviour + Sized {
    type Params: Serialize + DeserializeOwned;
    type Counts: Serialize + DeserializeOwned;

    /// The memory model of the file's header (a hidden-state model's fallback context).
    fn memory(&self) -> MemoryModel;

    // `from_parts` is handed the memory already packed for the file's `schema`
    // (`MemoryModel::for_schema`); the file's header records `Behaviour::schema`.

    fn parts(&self) -> (Self::Params, Self::Counts);
    fn from_parts(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        params: Self::Params,
        counts: Self::Counts,
    ) -> std::result::Result<Self, String>;

    /// The model as a trace scorer, when it is one (the automata).
    fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        None
    }
}

/// `[q, [#(q, a) per action of the schema], #out q]`.
pub(crate) type StateRowFile = (u128, Vec<u64>, u64);

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PfaFileParams {
    alphabet: u8,
    /// Absent for the printed formula (the layout before readings existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reading: Option<PfaReading>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    alpha: Option<f64>,
}

#[derive(Serialize, Deserialize)]
pub(crate) struct PfaFileCounts {
    states: Vec<StateRowFile>,
    transitions: Vec<TransitionCount>,
}

impl StoredModel for PfaPolicy {
    type Params = PfaFileParams;
    type Counts = PfaFileCounts;

    fn memory(&self) -> MemoryModel {
        Policy::memory(self)
    }

    fn parts(&self) -> (PfaFileParams, PfaFileCounts) {
        let ny = Policy::schema(self).action_count();
        let (states, transitions) = self.sorted_counts();
        let states = states
            .into_iter()
            .map(|(q, r)| (q, r.actions[..ny].to_vec(), r.out))
            .collect();
        (
            PfaFileParams {
                alphabet: self.alphabet(),
                reading: (self.reading() != PfaReading::Printed).then_some(self.reading()),
                alpha: (self.reading() == PfaReading::Smoothed).then_some(self.alpha()),
            },
            PfaFileCounts {
                states,
                transitions,
            },
        )
    }

    fn from_parts(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        params: PfaFileParams,
        counts: PfaFileCounts,
    ) -> std::result::Result<PfaPolicy, String> {
        let ny = schema.action_count();
        let states = counts
            .states
            .into_iter()
            .enumerate()
            .map(|(i, (q, counts, out))| {
                if counts.len() != ny {
                    return Err(format!(
                        "state {i}: {} action counts, the schema has {ny} actions",
                        counts.len()
                    ));
                }
                let mut actions = [0; MAX_ACTIONS];
                actions[..ny].copy_from_slice(&counts);
                Ok((q, StateRow { actions, out }))
            })
            .collect::<std::result::Result<Vec<_>, String>>()?;
        let pfa = Pfa::from_sorted(
            label,
            memory,
            schema,
            params.alphabet,
            states,
            counts.transitions,
        )?;
        PfaPolicy::new(
            pfa,
            params.reading.unwrap_or(PfaReading::Printed),
            params.alpha.unwrap_or(1.0),
        )
        .map_err(|e| e.to_string())
    }

    /// It scores traces as the automaton does, whatever its reading.
    fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        Some(self.pfa())
    }
}

/// The `kind` of each classifier's model files, and its `counts` object.
pub(crate) trait ClassifierKind: Classifier + Clone {
    type File: Serialize + DeserializeOwned;
    fn to_file(&self) -> Self::File;
    fn from_file(file: Self::File) -> Self;
}

/// Classifiers whose serde form is their file form.
macro_rules! classifier_kind {
    ($t:ty) => {
        impl ClassifierKind for $t {
            type File = $t;
            fn to_file(&self) -> $t {
                self.clone()
            }
            fn from_file(file: $t) -> $t {
                file
            }
        }
    };
}

classifier_kind!(DecisionTree);
classifier_kind!(Knn);
classifier_kind!(Pnn);
classifier_kind!(Mlp);

/// Naive Bayes's counts: JSON has no infinity, so the `ln 0 = -inf` prior of an action never
/// seen is written as `null`. `columns` holds each column's seen values; a file written before
/// schemas existed has `log_likelihood` instead, every category of every column densely.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct NaiveBayesFile {
    log_prior: Vec<Option<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    columns: Option<Vec<NbColumn>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    log_likelihood: Option<Vec<Vec<Vec<f64>>>>,
}

impl ClassifierKind for NaiveBayes {
    type File = NaiveBayesFile;
    fn to_file(&self) -> NaiveBayesFile {
        NaiveBayesFile {
            log_prior: self
                .log_prior()
                .iter()
                .map(|p| p.is_finite().then_some(*p))
                .collect(),
            columns: Some(self.columns().to_vec()),
            log_likelihood: None,
        }
    }
    fn from_file(file: NaiveBayesFile) -> NaiveBayes {
        let log_prior: Vec<f64> = file
            .log_prior
            .iter()
            .map(|p| p.unwrap_or(f64::NEG_INFINITY))
            .collect();
        // Every category of a dense column was stored, so `unseen` is never read; a neutral row of
        // the right width keeps the model's check meaningful.
        let dense = |rows: Vec<Vec<f64>>| NbColumn {
            categories: rows.len() as u64,
            values: (0..rows.len() as u64).collect(),
            unseen: vec![0.0; log_prior.len()],
            log_likelihood: rows,
        };
        // A file with neither form gets no columns, which the model's check refuses.
        let columns = match (file.columns, file.log_likelihood) {
            (Some(c), _) => c,
            (None, Some(l)) => l.into_iter().map(dense).collect(),
            (None, None) => Vec::new(),
        };
        NaiveBayes::new(log_prior, columns)
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ClassifierFileParams {
    encoding: Encoding,
}

impl<C: ClassifierKind> StoredModel for ClassifierModel<C> {
    type Params = ClassifierFileParams;
    type Counts = C::File;

    fn memory(&self) -> MemoryModel {
        Policy::memory(self)
    }

    fn parts(&self) -> (ClassifierFileParams, C::File) {
        (
            ClassifierFileParams {
                encoding: self.encoding(),
            },
            self.classifier().to_file(),
        )
    }

    fn from_parts(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        params: ClassifierFileParams,
        counts: C::File,
    ) -> std::result::Result<Self, String> {
        ClassifierModel::new(label, memory, schema, params.encoding, C::from_file(counts))
            .map_err(|e| e.to_string())
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct TransducerFileParams {
    /// Absent for Witten-Bell (the layout before the setting existed).
    #[serde(default, skip_serializing_if = "Smoothing::is_default")]
    smoothing: Smoothing,
}

#[derive(Serialize, Deserialize)]
pub(crate) struct TransducerFileCounts {
    /// `[c, [C(c, y) per action of the schema]]`.
    contexts: Vec<(u128, Vec<u64>)>,
}

impl StoredModel for Transducer {
    type Params = TransducerFileParams;
    type Counts = TransducerFileCounts;

    fn memory(&self) -> MemoryModel {
        Policy::memory(self)
    }

    fn parts(&self) -> (TransducerFileParams, TransducerFileCounts) {
        let ny = Policy::schema(self).action_count();
        (
            TransducerFileParams {
                smoothing: self.smoothing(),
            },
            TransducerFileCounts {
                contexts: self
                    .sorted_counts()
                    .into_iter()
                    .map(|(c, row)| (c, row[..ny].to_vec()))
                    .collect(),
            },
        )
    }

    fn from_parts(
        label: &str,
        memory: MemoryModel,
        schema: Arc<Schema>,
        params: TransducerFileParams,
        counts: TransducerFileCounts,
    ) -> std::result::Result<Transducer, String> {
        let ny = schema.action_count();
        let contexts = counts
            .contexts
            .into_iter()
            .enumerate()
            .map(|(i, (c, counts))| {
                if counts.len() != ny {
                    return Err(format!(
                        "context {i}: {} action counts, the schema has {ny} actions",
                        counts.len()
                    ));
                }
                let mut row = [0; MAX_ACTIONS];
                row[..ny].copy_from_slice(&counts);
                Ok((c, row))
            })
            .collect::<std::result::Result<Vec<_>, String>>()?;
        Transducer::from_sorted(label, memory, schema, params.smoothing, contexts)
    }

    fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        Some(self)
    }
}

/// Counts that add up: a model trained on two sets of traces has the sum of their counts (every
/// count is of events inside one episode, and episodes never share a context).
pub(crate) trait AdditiveCounts: Sized {
    fn add(self, other: Self) -> std::result::Result<Self, String>;
}

/// Two ascending `(key, value)` lists as one, the values of a key in both added by `add`.
fn merge_sorted<K: Ord, V>(
    a: Vec<(K, V)>,
    b: Vec<(K, V)>,
    mut add: impl FnMut(&mut V, V) -> std::result::Result<(), String>,
) -> std::result::Result<Vec<(K, V)>, String> {
    let mut out = Vec::with_capacity(a.len().max(b.len()));
    let mut b = b.into_iter().peekable();
    for (k, mut v) in a {
        while let Some(next) = b.next_if(|(kb, _)| *kb < k) {
            out.push(next);
        }
        if let Some((_, w)) = b.next_if(|(kb, _)| *kb == k) {
            add(&mut v, w)?;
        }
        out.push((k, v));
    }
    out.extend(b);
    Ok(out)
}

fn add_count(a: &mut u64, b: u64) -> std::result::Result<(), String> {
    *a = a
        .checked_add(b)
        .ok_or_else(|| "a merged count exceeds 2^64 - 1".to_owned())?;
    Ok(())
}

fn add_counts(a: &mut [u64], b: &[u64]) -> std::result::Result<(), String> {
    if a.len() != b.len() {
        return Err(format!("rows of {} and {} actions", a.len(), b.len()));
    }
    a.iter_mut().zip(b).try_for_each(|(x, &y)| add_count(x, y))
}

impl AdditiveCounts for PfaFileCounts {
    fn add(self, other: Self) -> std::result::Result<Self, String> {
        let states = merge_sorted(
            self.states
                .into_iter()
                .map(|(q, a, o)| (q, (a, o)))
                .collect(),
            other
                .states
                .into_iter()
                .map(|(q, a, o)| (q, (a, o)))
                .collect(),
            |(a, o), (b, p)| {
                add_counts(a, &b)?;
                add_count(o, p)
            },
        )?;
        let transitions = merge_sorted(
            self.transitions
                .into_iter()
                .map(|(q, a, x, n)| ((q, a, x), n))
                .collect(),
            other
                .transitions
                .into_iter()
                .map(|(q, a, x, n)| ((q, a, x), n))
                .collect(),
            add_count,
        )?;
        Ok(PfaFileCounts {
            states: states.into_iter().map(|(q, (a, o))| (q, a, o)).collect(),
            transitions: transitions
                .into_iter()
                .map(|((q, a, x), n)| (q, a, x, n))
                .collect(),
        })
    }
}

impl AdditiveCounts for TransducerFileCounts {
    fn add(self, other: Self) -> std::result::Result<Self, String> {
        Ok(TransducerFileCounts {
            contexts: merge_sorted(self.contexts, other.contexts, |a, b| add_counts(a, &b))?,
        })
    }
}

/// `a` and `b` as one model of their summed counts: what training on the traces of both gives,
/// to the byte in the model file. They must agree on everything but the counts.
fn merged<M>(a: &M, b: &M, kind: &str) -> Result<M>
where
    M: StoredModel,
    M::Counts: AdditiveCounts,
{
    let refuse = |what: String| {
        Err(Error::Invalid(format!(
            "cannot merge the {kind} models: {what}"
        )))
    };
    if Behaviour::label(a) != Behaviour::label(b) {
        return refuse(format!(
            "labelled '{}' and '{}' (merging adds counts of one behaviour)",
            Behaviour::label(a),
            Behaviour::label(b)
        ));
    }
    if a.memory() != b.memory() {
        return refuse(format!("memories {} and {}", a.memory(), b.memory()));
    }
    let schema = Behaviour::schema(a);
    if let Some(d) = schema.difference(&Behaviour::schema(b)) {
        return refuse(d);
    }
    let ((pa, ca), (pb, cb)) = (a.parts(), b.parts());
    let (ja, jb) = (serde_json::to_value(&pa), serde_json::to_value(&pb));
    if ja.as_ref().ok() != jb.as_ref().ok() {
        return refuse(format!(
            "settings {} and {}",
            ja.map_or_else(|e| e.to_string(), |v| v.to_string()),
            jb.map_or_else(|e| e.to_string(), |v| v.to_string())
        ));
    }
    let counts = ca
        .add(cb)
        .map_err(|e| Error::Invalid(format!("merging {kind} counts: {e}")))?;
    M::from_parts(Behaviour::label(a), a.memory(), schema, pa, counts)
        .map_err(|e| Error::Invalid(format!("merging {kind} counts: {e}")))
}

impl AnyModel {
    /// Whether models of this learner add up ([`AnyModel::merge`]): those that are their counts
    /// (`pfa`, `transducer`). The others choose a structure from all of their data (`ctx` its
    /// history features, `smm` its state merges, `iohmm` and the classifiers their fitted
    /// parameters), which no sum of per-shard results gives.
    pub fn is_mergeable(&self) -> bool {
        matches!(self, AnyModel::Pfa(_) | AnyModel::Transducer(_))
    }

    /// The model trained on the traces of both `self` and `other`, from their counts alone: for
    /// training on shards of data (each shard fitted apart, the fitted models merged), exact: the
    /// merged model's file is byte for byte the file of one model trained on every shard's traces.
    /// Both must be of one mergeable learner ([`AnyModel::is_mergeable`]) with one label, memory,
    /// schema and settings.
    pub fn merge(&self, other: &AnyModel) -> Result<AnyModel> {
        match (self, other) {
            (AnyModel::Pfa(a), AnyModel::Pfa(b)) => merged(a, b, "pfa").map(AnyModel::Pfa),
            (AnyModel::Transducer(a), AnyModel::Transducer(b)) => {
                merged(a, b, "transducer").map(AnyModel::Transducer)
            }
            (a, b) if a.kind() != b.kind() => Err(Error::Invalid(format!(
                "cannot merge a '{}' model with a '{}' model",
                a.kind(),
                b.kind()
            ))),
            (a, _) => Err(Error::Invalid(format!(
                "'{}' models do not merge: only {} models are sums of counts",
                a.kind(),
                [LearnerKind::Pfa, LearnerKind::Transducer]
                    .map(LearnerKind::name)
                    .join(" and ")
            ))),
        }
    }
}

#[derive(Deserialize)]
struct Header {
    format: String,
    version: u64,
    kind: String,
}

#[derive(Serialize)]
struct FileOut<'a, P, C> {
    format: &'a str,
    version: u64,
    kind: &'a str,
    label: &'a str,
    memory: MemoryModel,
    schema: &'a Schema,
    params: P,
    counts: C,
}

#[derive(Deserialize)]
struct FileIn<P, C> {
    label: String,
    memory: MemoryModel,
    /// Absent in the files of lfo before issue 9: the thesis's sensor.
    #[serde(default)]
    schema: Option<Schema>,
    params: P,
    counts: C,
}

pub(crate) fn write_model<M: StoredModel>(m: &M, kind: &str, w: &mut dyn Write) -> io::Result<()> {
    let (params, counts) = m.parts();
    let schema = Behaviour::schema(m);
    let file = FileOut {
        format: FORMAT,
        version: VERSION,
        kind,
        label: Behaviour::label(m),
        memory: m.memory(),
        schema: &schema,
        params,
        counts,
    };
    let mut ser = serde_json::Serializer::with_formatter(&mut *w, RowsFormatter::default());
    file.serialize(&mut ser).map_err(io::Error::other)?;
    w.write_all(b"\n")
}

pub(crate) fn read_model<M: StoredModel>(text: &str, file: &str, kind: &str) -> Result<M> {
    let f: FileIn<M::Params, M::Counts> =
        serde_json::from_str(text).map_err(|e| json_error(file, &e))?;
    let schema = match f.schema {
        Some(s) if !s.is_bits4() => Arc::new(s),
        _ => Schema::shared_bits4(),
    };
    let memory = f
        .memory
        .for_schema(&schema)
        .map_err(|e| Error::in_file(file, e.to_string()))?;
    M::from_parts(&f.label, memory, schema, f.params, f.counts)
        .map_err(|e| Error::in_file(file, format!("inconsistent {kind} counts: {e}")))
}

fn json_error(file: &str, e: &serde_json::Error) -> Error {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let msg = full.strip_suffix(&suffix).unwrap_or(&full);
    let what = if e.is_eof() {
        "truncated model file"
    } else {
        "invalid model file"
    };
    Error::at(
        file,
        e.line(),
        format!("column {}: {what}: {msg}", e.column()),
    )
}

/// JSON with one element per line down to the rows of the count arrays, each row on one line:
/// readable, diffable, and errors point at the row.
#[derive(Default)]
struct RowsFormatter {
    depth: usize,
    has_value: bool,
}

/// Containers at this depth or less put each element on its own line (1 = the top object,
/// 2 = `counts`, 3 = a count array).
const PRETTY_DEPTH: usize = 3;

impl RowsFormatter {
    fn open<W: ?Sized + Write>(&mut self, w: &mut W, bracket: &[u8]) -> io::Result<()> {
        self.depth += 1;
        self.has_value = false;
        w.write_all(bracket)
    }

    fn close<W: ?Sized + Write>(&mut self, w: &mut W, bracket: &[u8]) -> io::Result<()> {
        self.depth -= 1;
        if self.depth < PRETTY_DEPTH && self.has_value {
            w.write_all(b"\n")?;
            indent(w, self.depth)?;
        }
        w.write_all(bracket)
    }

    fn element<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        if self.depth <= PRETTY_DEPTH {
            w.write_all(if first { b"\n" } else { b",\n" })?;
            indent(w, self.depth)
        } else if first {
            Ok(())
        } else {
            w.write_all(b",")
        }
    }
}

fn indent<W: ?Sized + Write>(w: &mut W, depth: usize) -> io::Result<()> {
    for _ in 0..depth {
        w.write_all(b"  ")?;
    }
    Ok(())
}

impl serde_json::ser::Formatter for RowsFormatter {
    fn begin_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.open(w, b"[")
    }
    fn end_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.close(w, b"]")
    }
    fn begin_array_value<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.element(w, first)
    }
    fn end_array_value<W: ?Sized + Write>(&mut self, _w: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
    fn begin_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.open(w, b"{")
    }
    fn end_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.close(w, b"}")
    }
    fn begin_object_key<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        self.element(w, first)
    }
    fn begin_object_value<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        w.write_all(if self.depth <= PRETTY_DEPTH {
            b": "
        } else {
            b":"
        })
    }
    fn end_object_value<W: ?Sized + Write>(&mut self, _w: &mut W) -> io::Result<()> {
        self.has_value = true;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ContextWindow, StrategyKind};
    use crate::learn::{LearnerKind, LearnerSettings, PfaPolicyParams, RpropParams, train};
    use crate::trace::{Trace, record};
    use crate::world::training_maps;

    fn traces() -> (Trace, Trace) {
        let maps = training_maps();
        let train = record(
            &maps[0],
            &mut StrategyKind::RND_ZIGZAG.build(3),
            None,
            1500,
            5,
        )
        .unwrap();
        let test = record(
            &maps[2],
            &mut StrategyKind::RND_ZIGZAG.build(4),
            None,
            400,
            6,
        )
        .unwrap();
        (train, test)
    }

    fn assert_same_policy(a: &AnyModel, b: &AnyModel, test: &Trace) {
        assert_eq!(a.kind(), b.kind());
        assert_eq!(a.label(), b.label());
        assert_eq!(a.memory(), b.memory());
        assert_eq!(a.is_stochastic(), b.is_stochastic());
        let (a, b) = (a.as_policy().unwrap(), b.as_policy().unwrap());
        let mut w = ContextWindow::new();
        for o in &test.observations {
            w.push_perception(o.perception);
            let c = Policy::memory(a).context(&w);
            assert_eq!(a.distribution(c), b.distribution(c));
            w.push_action(o.action);
        }
    }

    #[test]
    fn classifier_files_round_trip_byte_identically() {
        let (tr, test) = traces();
        let dir = tempfile::tempdir().unwrap();
        let s = LearnerSettings::default()
            .with(RpropParams {
                iterations: 20,
                ..RpropParams::default()
            })
            .unwrap();
        let kinds = [
            LearnerKind::Dt,
            LearnerKind::Knn,
            LearnerKind::Nb,
            LearnerKind::Pnn,
            LearnerKind::Rprop,
        ];
        for kind in kinds {
            for memory in [MemoryModel::MODEL3, MemoryModel::new(3, 2).unwrap()] {
                for encoding in Encoding::ALL {
                    let m =
                        train(kind, &s, memory, encoding, std::slice::from_ref(&tr), "rz").unwrap();
                    let path = dir.path().join(format!("{kind}-{memory}-{encoding}.json"));
                    m.save(&path).unwrap();
                    let text = std::fs::read_to_string(&path).unwrap();
                    assert!(text.contains(&format!("\"kind\": \"{kind}\"")), "{text}");
                    assert!(text.contains(&format!("\"encoding\": \"{encoding}\"")));
                    let back = AnyModel::load(&path).unwrap();
                    assert!(back.as_sequence_model().is_none());
                    assert_same_policy(&m, &back, &test);
                    assert_eq!(back.to_json().unwrap(), text.as_bytes());
                }
            }
        }
    }

    #[test]
    fn pfa_files_keep_their_reading() {
        let (tr, test) = traces();
        for reading in PfaReading::ALL {
            let s = LearnerSettings::default()
                .with(PfaPolicyParams {
                    reading,
                    alpha: 0.25,
                    ..PfaPolicyParams::default()
                })
                .unwrap();
            let m = train(
                LearnerKind::Pfa,
                &s,
                MemoryModel::MODEL3,
                Encoding::OneHot,
                std::slice::from_ref(&tr),
                "rz",
            )
            .unwrap();
            let text = String::from_utf8(m.to_json().unwrap()).unwrap();
            assert_eq!(
                text.contains("\"reading\""),
                reading != PfaReading::Printed,
                "{text:.300}"
            );
            let back = AnyModel::from_json(&text, "m.json").unwrap();
            let AnyModel::Pfa(p) = &back else {
                panic!("not a pfa")
            };
            assert_eq!(p.reading(), reading);
            if reading == PfaReading::Smoothed {
                assert_eq!(p.alpha(), 0.25);
            }
            assert_same_policy(&m, &back, &test);
            assert!(back.as_sequence_model().is_some());
        }
    }

    #[test]
    fn inconsistent_classifier_files_are_errors() {
        let (tr, _) = traces();
        let s = LearnerSettings::default();
        let m = train(
            LearnerKind::Knn,
            &s,
            MemoryModel::MODEL3,
            Encoding::OneHot,
            &[tr],
            "rz",
        )
        .unwrap();
        let text = String::from_utf8(m.to_json().unwrap()).unwrap();
        // Codes give Model 3 three columns; the stored rows have thirteen.
        let wrong = text.replace("\"onehot\"", "\"codes\"");
        let e = AnyModel::from_json(&wrong, "w.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("w.json") && e.contains("knn"), "{e}");
        let unknown = text.replace("\"kind\": \"knn\"", "\"kind\": \"svm\"");
        let e = AnyModel::from_json(&unknown, "u.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("svm") && e.contains("rprop"), "{e}");
    }

    /// Shards of training traces: the thesis's strategies on the training maps, and one trace of a
    /// ring8 sensor (another schema, 256 perceptions) to check the sums there too.
    fn shard_traces(sensor: crate::world::Sensor) -> Vec<Trace> {
        let maps = training_maps();
        let sensing = crate::trace::Sensing {
            acts_on: crate::world::Sensor::Bits4,
            records: sensor,
        };
        (0..6)
            .map(|i| {
                let mut agent = StrategyKind::RND_CRASH.build(i);
                crate::trace::record_sensing(
                    &maps[i as usize],
                    &mut agent,
                    sensing,
                    None,
                    200 + 37 * i as usize,
                    i,
                )
                .unwrap()
            })
            .collect()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(24))]

        /// Merging the models of shards gives, byte for byte, the model file of one model trained
        /// on every shard's traces, whatever the split, the memory and the smoothing.
        #[test]
        fn merged_shards_equal_the_model_of_their_union(
            cuts in proptest::collection::vec(0usize..=6, 0..4),
            memory in proptest::sample::select(vec!["1", "2", "3", "1,0", "4,3"]),
            kind in proptest::sample::select(vec![LearnerKind::Pfa, LearnerKind::Transducer]),
            kneser_ney in proptest::bool::ANY,
            ring8 in proptest::bool::ANY,
        ) {
            use crate::learn::{Encoding, LearnerSpec, TransducerParams};
            use crate::learn::transducer::Smoothing;
            let sensor = if ring8 { crate::world::Sensor::Ring8 } else { crate::world::Sensor::Bits4 };
            let traces = shard_traces(sensor);
            let memory: MemoryModel = memory.parse().unwrap();
            let spec = match kind {
                LearnerKind::Transducer if kneser_ney => LearnerSpec::Transducer(
                    TransducerParams::default().with_smoothing(Smoothing::KneserNey),
                ),
                k => LearnerSpec::default_of(k),
            };
            let fit = |ts: &[Trace]| spec.train(memory, Encoding::Codes, 0, ts, "rnd_crash").unwrap();
            let mut cuts = cuts;
            cuts.extend([0, traces.len()]);
            cuts.sort_unstable();
            cuts.dedup();
            let mut merged: Option<AnyModel> = None;
            for w in cuts.windows(2) {
                let part = fit(&traces[w[0]..w[1]]);
                merged = Some(match merged {
                    None => part,
                    Some(m) => m.merge(&part).unwrap(),
                });
            }
            let merged = merged.unwrap();
            let whole = fit(&traces);
            proptest::prop_assert!(merged.is_mergeable());
            proptest::prop_assert_eq!(
                String::from_utf8(merged.to_json().unwrap()).unwrap(),
                String::from_utf8(whole.to_json().unwrap()).unwrap()
            );
        }
    }

    #[test]
    fn models_that_do_not_add_up_are_refused_by_name() {
        let traces = shard_traces(crate::world::Sensor::Bits4);
        let s = LearnerSettings::default();
        let m = MemoryModel::MODEL2;
        let fit = |k: LearnerKind, ts: &[Trace], label: &str| {
            train(k, &s, m, crate::learn::Encoding::Codes, ts, label).unwrap()
        };
        let (a, b) = (&traces[..3], &traces[3..]);
        let pfa = fit(LearnerKind::Pfa, a, "x");
        let e = |r: Result<AnyModel>| r.unwrap_err().to_string();
        let msg = e(pfa.merge(&fit(LearnerKind::Pfa, b, "y")));
        assert!(msg.contains("labelled 'x' and 'y'"), "{msg}");
        let msg = e(pfa.merge(&fit(LearnerKind::Transducer, b, "x")));
        assert!(
            msg.contains("a 'pfa' model with a 'transducer' model"),
            "{msg}"
        );
        let other_memory = train(
            LearnerKind::Pfa,
            &s,
            MemoryModel::MODEL1,
            crate::learn::Encoding::Codes,
            b,
            "x",
        )
        .unwrap();
        let msg = e(pfa.merge(&other_memory));
        assert!(msg.contains("memories"), "{msg}");
        let argmax = LearnerSettings::default()
            .with(PfaPolicyParams {
                reading: crate::learn::PfaReading::Argmax,
                ..PfaPolicyParams::default()
            })
            .unwrap();
        let other_reading = train(
            LearnerKind::Pfa,
            &argmax,
            m,
            crate::learn::Encoding::Codes,
            b,
            "x",
        )
        .unwrap();
        let msg = e(pfa.merge(&other_reading));
        assert!(msg.contains("settings"), "{msg}");
        for k in [LearnerKind::Ctx, LearnerKind::Smm, LearnerKind::Knn] {
            let model = fit(k, a, "x");
            assert!(!model.is_mergeable());
            let msg = e(model.merge(&fit(k, b, "x")));
            assert!(
                msg.contains("do not merge") && msg.contains("pfa and transducer"),
                "{msg}"
            );
        }
    }
}
