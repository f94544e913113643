//! The perceptions an IOHMM has parameters for: its rows.
//!
//! A small schema gets a row per perception code (the thesis's 16, ring8's 256), so a model's
//! layout is the schema's and a perception unseen in training keeps the row EM gives it (the
//! pooled prior, a uniform transition). A large one (a rich robot's `2^31` combinations) gets rows
//! only for the perceptions the training traces hold, sorted: the tables grow with the data, never
//! with `|X|`. Either way, a perception without a row (the schema's unknown, or a code unseen in a
//! sparse alphabet) is the *unknown row*: every action has probability `1 / |Y|` and the belief
//! is kept, which is what a perception the model knows nothing about is worth.

use crate::trace::Trace;
use crate::world::{Action, Perception, Schema};
use std::sync::Arc;

/// The most `(perception, action)` pairs for which every perception of the schema gets a row.
pub const DENSE_PAIRS: u64 = 4096;

/// The rows of an IOHMM (see the module notes).
#[derive(Debug, Clone, PartialEq)]
pub struct Alphabet {
    schema: Arc<Schema>,
    actions: usize,
    /// `None`: the row of code `x < |X|` is `x`. `Some`: the sorted codes that have rows.
    seen: Option<Vec<u32>>,
    rows: usize,
}

impl Alphabet {
    /// Whether `schema` is small enough for a row per perception.
    pub fn is_dense(schema: &Schema) -> bool {
        u64::from(schema.perception_count()) * schema.action_count() as u64 <= DENSE_PAIRS
    }

    /// The rows for training on `traces` of `schema`.
    pub fn of_traces(schema: Arc<Schema>, traces: &[Trace]) -> Alphabet {
        if Alphabet::is_dense(&schema) {
            return Alphabet::dense(schema);
        }
        // The unknown perception never gets a row: its parameters are fixed (see the module notes).
        let known = schema.perception_count();
        let mut codes: Vec<u32> = traces
            .iter()
            .flat_map(|t| t.observations.iter().map(|o| o.perception.code()))
            .filter(|&c| c < known)
            .collect();
        codes.sort_unstable();
        codes.dedup();
        Alphabet::sparse(schema, codes)
    }

    /// A row per perception of `schema`.
    pub fn dense(schema: Arc<Schema>) -> Alphabet {
        Alphabet {
            actions: schema.action_count(),
            rows: schema.perception_count() as usize,
            seen: None,
            schema,
        }
    }

    fn sparse(schema: Arc<Schema>, codes: Vec<u32>) -> Alphabet {
        Alphabet {
            actions: schema.action_count(),
            rows: codes.len(),
            seen: Some(codes),
            schema,
        }
    }

    /// The rows a model file lists (`None`: one per perception), checked against the schema.
    pub fn from_file(schema: Arc<Schema>, codes: Option<Vec<u32>>) -> Result<Alphabet, String> {
        let Some(codes) = codes else {
            if !Alphabet::is_dense(&schema) {
                return Err(format!(
                    "schema '{}' has {} perceptions: the file must list the perceptions that \
                     have rows",
                    schema.name(),
                    schema.perception_count()
                ));
            }
            return Ok(Alphabet::dense(schema));
        };
        if let Some(w) = codes.windows(2).find(|w| w[0] >= w[1]) {
            return Err(format!(
                "perceptions: not strictly ascending at {} then {}",
                w[0], w[1]
            ));
        }
        if let Some(&c) = codes.iter().find(|&&c| c >= schema.perception_count()) {
            return Err(format!(
                "perceptions: code {c} is not a perception of schema '{}' (0..{})",
                schema.name(),
                schema.perception_count()
            ));
        }
        Ok(Alphabet::sparse(schema, codes))
    }

    pub fn schema(&self) -> &Arc<Schema> {
        &self.schema
    }

    /// `|Y|`.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// The perception rows with parameters (the unknown row excluded).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The observation codes with parameters: `rows * |Y|`; the unknown row's follow them.
    pub fn pairs(&self) -> usize {
        self.rows * self.actions
    }

    /// The listed codes of a sparse alphabet.
    pub fn seen(&self) -> Option<&[u32]> {
        self.seen.as_deref()
    }

    /// The row of `x`: [`rows`](Alphabet::rows) itself for the unknown row.
    #[inline]
    pub fn row(&self, x: Perception) -> usize {
        let code = x.code();
        match &self.seen {
            None if (code as usize) < self.rows => code as usize,
            None => self.rows,
            Some(codes) => codes.binary_search(&code).unwrap_or(self.rows),
        }
    }

    /// The observation code `row(x) |Y| + y` (at or past [`pairs`](Alphabet::pairs) for the
    /// unknown row).
    #[inline]
    pub fn code(&self, x: Perception, y: Action) -> usize {
        self.row(x) * self.actions + y.index()
    }

    /// The perception of row `r < rows`.
    pub fn perception(&self, r: usize) -> Perception {
        match &self.seen {
            None => Perception::new(r as u32),
            Some(codes) => Perception::new(codes[r]),
        }
    }
}
