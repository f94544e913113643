//! How to read a trace file of any schema, and what reading it found.

use super::Trace;
use crate::error::{Error, Result};
use crate::world::{Action, Feature, Map, Perception, RESERVED_COLUMNS, Schema};
use std::sync::Arc;

/// How [`read_traces_with`](super::read_traces_with) reads a trace file (see docs/formats.md, "Trace
/// files"): against a map, with the feature columns named, with a schema fixed.
#[derive(Debug, Clone, Default)]
pub struct TraceOptions<'m> {
    /// Check positions (and a built-in sensor's perceptions) against this map.
    pub map: Option<&'m Map>,
    /// The feature columns (`--features a,b,c`); the file's other columns are ignored.
    pub features: Option<Vec<String>>,
    /// The schema the file must follow (`--schema FILE`, or a model's): a value it does not list
    /// reads as [`Schema::unknown`], an action it does not list is an error.
    pub schema: Option<Arc<Schema>>,
}

impl<'m> TraceOptions<'m> {
    /// Options that check against `map` and infer or detect everything else.
    pub fn map(map: Option<&'m Map>) -> Self {
        TraceOptions {
            map,
            ..TraceOptions::default()
        }
    }

    /// The same options with this schema fixed.
    pub fn with_schema(mut self, schema: Option<Arc<Schema>>) -> Self {
        self.schema = schema;
        self
    }

    /// The same options with these feature columns.
    pub fn with_features(mut self, features: Option<Vec<String>>) -> Self {
        self.features = features;
        self
    }
}

/// The traces of one file and what reading them found.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadReport {
    /// One per episode, all pointing at [`ReadReport::schema`].
    pub traces: Vec<Trace>,
    /// The schema the traces follow: the one given, a built-in sensor's, or the one inferred.
    pub schema: Arc<Schema>,
    /// Feature values the given schema does not list (each read as the unknown perception).
    pub unseen_values: usize,
}

impl TraceOptions<'_> {
    /// Brings the traces of a file that states its own schema (a Parquet file's metadata) to these
    /// options, as the CSV reader does with a file's columns: `features` keeps those features only,
    /// `schema` recodes every value by name (a value it does not list reads as
    /// [`Schema::unknown`], an action it does not list is an error), and `map` checks positions.
    /// Each trace's first row is `first_rows[i]` (1-based), so errors name the file's rows.
    pub(super) fn conform(
        &self,
        traces: Vec<Trace>,
        first_rows: &[u64],
        stated: Arc<Schema>,
        file: &str,
    ) -> Result<ReadReport> {
        let projected = match &self.features {
            Some(list) => Arc::new(project(&stated, list, file)?),
            None => stated.clone(),
        };
        let target = self.schema.clone().unwrap_or_else(|| projected.clone());
        let recode = Recoding::new(&stated, &projected, &target, file)?;
        let mut unseen_values = 0;
        let mut out = Vec::with_capacity(traces.len());
        for (mut t, &first_row) in traces.into_iter().zip(first_rows) {
            if let Some(recode) = &recode {
                for (step, o) in t.observations.iter_mut().enumerate() {
                    let row = first_row + step as u64;
                    let (x, unseen) = recode.perception(o.perception);
                    unseen_values += unseen;
                    o.perception = x;
                    o.action = recode.action(o.action).ok_or_else(|| {
                        Error::in_file(
                            file,
                            format!(
                                "row {row}: action '{}' is not one of {} (the actions of schema \
                                 '{}')",
                                projected.action_name(o.action),
                                target.action_names().join(", "),
                                target.name()
                            ),
                        )
                    })?;
                }
            }
            t.schema = target.clone();
            if let Some(map) = self.map {
                t.check_against(map, file, first_row as usize)?;
            }
            out.push(t);
        }
        Ok(ReadReport {
            traces: out,
            schema: target,
            unseen_values,
        })
    }
}

/// The schema of `stated`'s features named in `list` (`--features`), in the list's order.
fn project(stated: &Schema, list: &[String], file: &str) -> Result<Schema> {
    let bad = |what: String| Error::in_file(file, what);
    if list.is_empty() {
        return Err(bad(
            "--features names no column: expected at least one".into()
        ));
    }
    let mut features: Vec<Feature> = Vec::with_capacity(list.len());
    for name in list.iter().map(|n| n.trim()) {
        if RESERVED_COLUMNS.contains(&name) {
            return Err(bad(format!(
                "--features names '{name}', which is not a feature column ({} are positions and \
                 labels)",
                RESERVED_COLUMNS.join(", ")
            )));
        }
        if features.iter().any(|f| f.name == name) {
            return Err(bad(format!("--features names '{name}' twice")));
        }
        let f = stated.features().iter().find(|f| f.name == name);
        features.push(f.cloned().ok_or_else(|| {
            bad(format!(
                "column '{name}' (named by --features) missing: the file has {}",
                feature_names(stated)
            ))
        })?);
    }
    if features.len() == stated.features().len()
        && features.iter().zip(stated.features()).all(|(a, b)| a == b)
    {
        return Ok(stated.clone());
    }
    Schema::new(stated.name(), features, stated.action_names().to_vec())
        .map_err(|e| bad(e.to_string()))
}

fn feature_names(schema: &Schema) -> String {
    let names: Vec<&str> = schema.features().iter().map(|f| f.name.as_str()).collect();
    names.join(", ")
}

/// From one schema's codes to another's, by feature, value and action name.
struct Recoding<'s> {
    from: &'s Schema,
    to: &'s Schema,
    /// Per feature of `to`: its column in `from`, and per value of that column the value in `to`.
    values: Vec<(usize, Vec<Option<u32>>)>,
    actions: Vec<Option<Action>>,
}

impl<'s> Recoding<'s> {
    /// The recoding of `from`'s codes, keeping the features of `kept` (`from`'s, or those
    /// `--features` names), to `to`'s; `None` when `from` is `to` (nothing to recode). Fails,
    /// naming the column, when `to` needs a feature `kept` lacks or `kept` has one `to` does not
    /// know.
    fn new(
        from: &'s Schema,
        kept: &Schema,
        to: &'s Schema,
        file: &str,
    ) -> Result<Option<Recoding<'s>>> {
        if from.difference(to).is_none() {
            return Ok(None);
        }
        let mut values = Vec::with_capacity(to.features().len());
        for f in to.features() {
            let column = kept
                .features()
                .iter()
                .any(|g| g.name == f.name)
                .then(|| from.features().iter().position(|g| g.name == f.name))
                .flatten();
            let Some(column) = column else {
                return Err(Error::in_file(
                    file,
                    format!(
                        "column '{}' missing: schema '{}' needs the feature columns {}",
                        f.name,
                        to.name(),
                        feature_names(to)
                    ),
                ));
            };
            let map = from.features()[column]
                .values
                .iter()
                .map(|v| f.value_code(v))
                .collect();
            values.push((column, map));
        }
        if let Some(extra) = kept
            .features()
            .iter()
            .find(|g| !to.features().iter().any(|f| f.name == g.name))
        {
            return Err(Error::in_file(
                file,
                format!(
                    "column '{}' is not a feature of schema '{}' (its features are {}): name the \
                     feature columns with --features, or train on this schema",
                    extra.name,
                    to.name(),
                    feature_names(to)
                ),
            ));
        }
        let actions = from
            .action_names()
            .iter()
            .map(|name| to.action(name))
            .collect();
        Ok(Some(Recoding {
            from,
            to,
            values,
            actions,
        }))
    }

    /// The perception in `to`, and how many of its values `to` does not list (then it is
    /// [`Schema::unknown`]).
    fn perception(&self, x: Perception) -> (Perception, usize) {
        let Some(codes) = self.from.decode(x) else {
            return (self.to.unknown(), 0);
        };
        let mut out = Vec::with_capacity(self.values.len());
        let mut unseen = 0;
        for (column, map) in &self.values {
            match map[codes[*column] as usize] {
                Some(v) => out.push(v),
                None => unseen += 1,
            }
        }
        if unseen > 0 {
            (self.to.unknown(), unseen)
        } else {
            (self.to.encode(&out), 0)
        }
    }

    fn action(&self, y: Action) -> Option<Action> {
        self.actions.get(y.index()).copied().flatten()
    }
}
