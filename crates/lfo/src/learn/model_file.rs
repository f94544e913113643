//! Model files: a trained model as JSON, so that training and use can be separate runs.
//!
//! ```text
//! {
//!   "format": "lfo-model",
//!   "version": 1,
//!   "kind": "pfa",                       (or "transducer")
//!   "label": "rnd_walk",
//!   "memory": {"perceptions": 2, "actions": 1},
//!   "params": {"alphabet": 5},           (the transducer has none: {})
//!   "counts": {...}
//! }
//! ```
//!
//! Counts are sorted arrays, one row per line, contexts as their packed `u64`
//! ([`Context`](crate::agents::Context)), so the same model always gives byte-identical files:
//! - pfa: `"states": [[q, [#(q,up) .. #(q,stand)], #out q], ...]` ascending by `q`, and
//!   `"transitions": [[q, a, x', #(q, a, q')], ...]` ascending by `(q, a, x')`.
//! - transducer: `"contexts": [[c, [C(c,up) .. C(c,stand)]], ...]` for the full memory only (the
//!   back-off levels are their sums, rebuilt on load).
//!
//! Loading checks the format and version first, then that the counts are consistent (sorted, valid
//! contexts, transitions adding up to the state counts), naming the file in every error.
//!
//! Adding a model kind: a variant of [`AnyModel`], an impl of `StoredModel` and one arm in each
//! `match` below.

use super::SequenceModel;
use super::pfa::{Pfa, StateRow, TransitionCount};
use super::transducer::Transducer;
use crate::agents::{ActionDist, Context, MemoryModel, Policy};
use crate::error::{Error, Result};
use crate::fsio;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::{self, Write};
use std::path::Path;

/// The `format` field of every model file.
pub const FORMAT: &str = "lfo-model";
/// The model-file version this library reads and writes.
pub const VERSION: u64 = 1;

/// Any trained model, as a [`Policy`] (and, for the automata, a [`SequenceModel`]).
#[derive(Debug, Clone)]
pub enum AnyModel {
    Pfa(Pfa),
    Transducer(Transducer),
}

impl From<Pfa> for AnyModel {
    fn from(m: Pfa) -> Self {
        AnyModel::Pfa(m)
    }
}

impl From<Transducer> for AnyModel {
    fn from(m: Transducer) -> Self {
        AnyModel::Transducer(m)
    }
}

impl AnyModel {
    /// The `kind` field: `pfa` or `transducer`.
    pub fn kind(&self) -> &'static str {
        match self {
            AnyModel::Pfa(_) => Pfa::KIND,
            AnyModel::Transducer(_) => Transducer::KIND,
        }
    }

    pub fn as_policy(&self) -> &dyn Policy {
        match self {
            AnyModel::Pfa(m) => m,
            AnyModel::Transducer(m) => m,
        }
    }

    /// The model as a trace scorer, when it is one.
    pub fn as_sequence_model(&self) -> Option<&dyn SequenceModel> {
        match self {
            AnyModel::Pfa(m) => Some(m),
            AnyModel::Transducer(m) => Some(m),
        }
    }

    /// The model file's text.
    pub fn to_json(&self) -> Result<Vec<u8>> {
        let mut buf = Vec::new();
        self.write_json(&mut buf)
            .map_err(|e| Error::Invalid(format!("serialising model: {e}")))?;
        Ok(buf)
    }

    fn write_json(&self, w: &mut dyn Write) -> io::Result<()> {
        match self {
            AnyModel::Pfa(m) => write_model(m, w),
            AnyModel::Transducer(m) => write_model(m, w),
        }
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
        match header.kind.as_str() {
            Pfa::KIND => read_model::<Pfa>(text, file).map(AnyModel::Pfa),
            Transducer::KIND => read_model::<Transducer>(text, file).map(AnyModel::Transducer),
            other => Err(Error::in_file(
                file,
                format!(
                    "unknown model kind '{other}': expected {} or {}",
                    Pfa::KIND,
                    Transducer::KIND
                ),
            )),
        }
    }
}

impl Policy for AnyModel {
    fn label(&self) -> &str {
        self.as_policy().label()
    }
    fn memory(&self) -> MemoryModel {
        self.as_policy().memory()
    }
    fn distribution(&self, ctx: Context) -> ActionDist {
        self.as_policy().distribution(ctx)
    }
    fn is_stochastic(&self) -> bool {
        self.as_policy().is_stochastic()
    }
}

/// A model kind's part of the file: its `params` and `counts`.
trait StoredModel: Policy + Sized {
    const KIND: &'static str;
    type Params: Serialize + DeserializeOwned;
    type Counts: Serialize + DeserializeOwned;

    fn parts(&self) -> (Self::Params, Self::Counts);
    fn from_parts(
        label: &str,
        memory: MemoryModel,
        params: Self::Params,
        counts: Self::Counts,
    ) -> std::result::Result<Self, String>;
}

/// `[q, [#(q, a) per action], #out q]`.
type StateRowFile = (u64, [u64; 5], u64);

#[derive(Serialize, Deserialize)]
struct PfaFileParams {
    alphabet: u8,
}

#[derive(Serialize, Deserialize)]
struct PfaFileCounts {
    states: Vec<StateRowFile>,
    transitions: Vec<TransitionCount>,
}

impl StoredModel for Pfa {
    const KIND: &'static str = "pfa";
    type Params = PfaFileParams;
    type Counts = PfaFileCounts;

    fn parts(&self) -> (PfaFileParams, PfaFileCounts) {
        let (states, transitions) = self.sorted_counts();
        let states = states
            .into_iter()
            .map(|(q, r)| (q, r.actions, r.out))
            .collect();
        (
            PfaFileParams {
                alphabet: self.alphabet(),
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
        params: PfaFileParams,
        counts: PfaFileCounts,
    ) -> std::result::Result<Pfa, String> {
        let states = counts
            .states
            .into_iter()
            .map(|(q, actions, out)| (q, StateRow { actions, out }))
            .collect();
        Pfa::from_sorted(label, memory, params.alphabet, states, counts.transitions)
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TransducerFileParams {}

#[derive(Serialize, Deserialize)]
struct TransducerFileCounts {
    contexts: Vec<(u64, [u64; 5])>,
}

impl StoredModel for Transducer {
    const KIND: &'static str = "transducer";
    type Params = TransducerFileParams;
    type Counts = TransducerFileCounts;

    fn parts(&self) -> (TransducerFileParams, TransducerFileCounts) {
        (
            TransducerFileParams {},
            TransducerFileCounts {
                contexts: self.sorted_counts(),
            },
        )
    }

    fn from_parts(
        label: &str,
        memory: MemoryModel,
        _params: TransducerFileParams,
        counts: TransducerFileCounts,
    ) -> std::result::Result<Transducer, String> {
        Transducer::from_sorted(label, memory, counts.contexts)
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
    params: P,
    counts: C,
}

#[derive(Deserialize)]
struct FileIn<P, C> {
    label: String,
    memory: MemoryModel,
    params: P,
    counts: C,
}

fn write_model<M: StoredModel>(m: &M, w: &mut dyn Write) -> io::Result<()> {
    let (params, counts) = m.parts();
    let file = FileOut {
        format: FORMAT,
        version: VERSION,
        kind: M::KIND,
        label: m.label(),
        memory: m.memory(),
        params,
        counts,
    };
    let mut ser = serde_json::Serializer::with_formatter(&mut *w, RowsFormatter::default());
    file.serialize(&mut ser).map_err(io::Error::other)?;
    w.write_all(b"\n")
}

fn read_model<M: StoredModel>(text: &str, file: &str) -> Result<M> {
    let f: FileIn<M::Params, M::Counts> =
        serde_json::from_str(text).map_err(|e| json_error(file, &e))?;
    let memory = MemoryModel::new(f.memory.perceptions, f.memory.actions)
        .map_err(|e| Error::in_file(file, format!("memory: {e}")))?;
    M::from_parts(&f.label, memory, f.params, f.counts)
        .map_err(|e| Error::in_file(file, format!("inconsistent {} counts: {e}", M::KIND)))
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
