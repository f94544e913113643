//! Trace CSV files (spec: "Trace files"): a header, then one line per step
//! `step,row,col,x,y,heading,<features>,action`, columns in any order, `step` optional, `row,col`
//! optional as a pair, `x,y,heading` (a pose) optional as a triple, and the label columns
//! `strategy`, `map` and `episode`. The features are the thesis's four bits `up,down,left,right`, a
//! built-in sensor's, or those of any schema (given, or inferred from the file); docs/formats.md
//! gives the rules.
//!
//! The reader streams: [`TraceReader`] yields one episode at a time from any [`Read`], reusing one
//! record buffer and parsing bytes in place, so a file of several gigabytes needs only the memory
//! of its longest episode. The writer formats integers by hand into one buffer for the same reason.

use super::options::{ReadReport, TraceOptions};
use super::{
    EXPECTED_COORDINATE, EXPECTED_HEADING, MapCheck, Observation, POSE_COLUMNS, POSITION_COLUMNS,
    Sensing, Span, Trace, TraceMeta, bits4_schema, file_heading,
};
use crate::agents::Strategy;
use crate::error::{Error, Result};
use crate::fsio;
use crate::world::plane::Pose;
use crate::world::{
    Action, Feature, MAX_ACTIONS, Map, Perception, Pos, RESERVED_COLUMNS, Schema, Sensor,
};
use std::collections::HashMap;
use std::fs::File;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::Arc;

/// What the error for a missing required column says is expected.
const EXPECTED_HEADER: &str = "expected a header with the columns step, up, down, left, right, \
     action (and optionally row and col together, x, y and heading together, strategy, map, \
     episode), in any order";

/// Longest piece of a bad field quoted back in an error message.
const QUOTE_MAX: usize = 40;

/// Where each known column sits in a record, and how its features are read.
#[derive(Debug, Clone)]
struct Columns {
    count: usize,
    step: Option<usize>,
    features: Features,
    action: usize,
    position: Option<[usize; 2]>,
    /// `x`, `y`, `heading`.
    pose: Option<[usize; 3]>,
    strategy: Option<usize>,
    map: Option<usize>,
    episode: Option<usize>,
    behaviour: Option<usize>,
}

/// How a row's feature columns become a perception (and its action field an action).
#[derive(Debug, Clone)]
enum Features {
    /// The thesis's four bits, parsed in place: the files of the thesis, read exactly as before.
    Bits4([usize; 4]),
    /// A known schema: each value looked up in its feature's list.
    Given(Given),
    /// No schema: every value is a symbol, interned per column in order of first appearance; the
    /// schema is built, and the perceptions coded, once every row is read.
    Infer(Infer),
}

#[derive(Debug, Clone)]
struct Given {
    schema: Arc<Schema>,
    /// The column of each of the schema's features, in the schema's order.
    columns: Vec<usize>,
    values: Vec<HashMap<Vec<u8>, u32>>,
    actions: HashMap<Vec<u8>, Action>,
    /// A value the schema does not list is an error (a built-in sensor detected from the header),
    /// not the unknown perception.
    strict: bool,
    unseen: usize,
}

#[derive(Debug, Clone)]
struct Infer {
    names: Vec<String>,
    columns: Vec<usize>,
    ids: Vec<HashMap<Vec<u8>, u32>>,
    values: Vec<Vec<String>>,
    action_ids: HashMap<Vec<u8>, u8>,
    actions: Vec<String>,
    /// The value ids of every row read so far, `names.len()` per row.
    rows: Vec<u32>,
}

const BIT_NAMES: [&str; 4] = ["up", "down", "left", "right"];

impl Given {
    fn new(schema: Arc<Schema>, columns: Vec<usize>, strict: bool) -> Given {
        let values = schema
            .features()
            .iter()
            .map(|f| {
                f.values
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (v.as_bytes().to_vec(), i as u32))
                    .collect()
            })
            .collect();
        let actions = schema
            .actions()
            .map(|a| (schema.action_name(a).as_bytes().to_vec(), a))
            .collect();
        Given {
            schema,
            columns,
            values,
            actions,
            strict,
            unseen: 0,
        }
    }
}

/// A feature column list for messages.
fn names_list<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    names.into_iter().collect::<Vec<_>>().join(", ")
}

impl Columns {
    fn from_header(
        header: &csv::ByteRecord,
        file: &str,
        line: usize,
        options: &TraceOptions,
    ) -> Result<Columns> {
        let at = |message: String| Error::at(file, line, message);
        if header.is_empty() || (header.len() == 1 && header[0].trim_ascii().is_empty()) {
            return Err(at(format!("empty file: {EXPECTED_HEADER}")));
        }
        if header[0].trim_ascii_start().starts_with(b"{") {
            return Err(at(format!(
                "this starts like JSON (an lfo model file?), not a trace: {EXPECTED_HEADER}"
            )));
        }
        let mut found: HashMap<&[u8], usize> = HashMap::new();
        // The columns that may be features, in the file's order.
        let mut candidates: Vec<(String, usize)> = Vec::new();
        for (i, name) in header.iter().enumerate() {
            let name = name.trim_ascii();
            if name.is_empty() {
                continue;
            }
            if found.insert(name, i).is_some() {
                return Err(at(format!(
                    "column '{}' appears twice: expected each column once",
                    quote(name)
                )));
            }
            let text = String::from_utf8_lossy(name).into_owned();
            if !RESERVED_COLUMNS.contains(&text.as_str()) {
                candidates.push((text, i));
            }
        }
        let get = |name: &str| found.get(name.as_bytes()).copied();
        let required = |name: &str| {
            get(name).ok_or_else(|| {
                at(format!(
                    "required column '{name}' missing: {EXPECTED_HEADER}"
                ))
            })
        };
        if let Some(list) = &options.features {
            if list.is_empty() {
                return Err(at(
                    "--features names no column: expected at least one".into()
                ));
            }
            let mut named = Vec::new();
            for name in list {
                let name = name.trim();
                if RESERVED_COLUMNS.contains(&name) {
                    return Err(at(format!(
                        "--features names '{name}', which is not a feature column ({} are \
                         positions and labels)",
                        RESERVED_COLUMNS.join(", ")
                    )));
                }
                if named.iter().any(|(n, _)| n == name) {
                    return Err(at(format!("--features names '{name}' twice")));
                }
                let i = get(name).ok_or_else(|| {
                    at(format!(
                        "column '{name}' (named by --features) missing: the file has {}",
                        names_list(candidates.iter().map(|(n, _)| n.as_str()))
                    ))
                })?;
                named.push((name.to_owned(), i));
            }
            candidates = named;
        }
        let has = |name: &str| candidates.iter().any(|(n, _)| n == name);
        let names: Vec<&str> = candidates.iter().map(|(n, _)| n.as_str()).collect();
        let plane_sensor = crate::world::plane::PlaneSensor::from_feature_names(&names);
        let ring8 = Sensor::Ring8.schema();
        let is_ring8_header =
            candidates.len() == 8 && ring8.features().iter().all(|f| has(&f.name));
        let bits4 = || -> Result<Features> {
            let mut bits = [0; 4];
            for (slot, name) in bits.iter_mut().zip(BIT_NAMES) {
                *slot = required(name)?;
            }
            Ok(Features::Bits4(bits))
        };
        let given = |schema: Arc<Schema>, strict: bool| -> Result<Features> {
            let features = schema.features();
            let all = || names_list(features.iter().map(|f| f.name.as_str()));
            let mut columns = Vec::with_capacity(features.len());
            for f in features {
                match candidates.iter().find(|(n, _)| *n == f.name) {
                    Some(&(_, i)) => columns.push(i),
                    None => {
                        return Err(at(format!(
                            "column '{}' missing: schema '{}' needs the feature columns {}",
                            f.name,
                            schema.name(),
                            all()
                        )));
                    }
                }
            }
            if let Some((extra, _)) = candidates
                .iter()
                .find(|(n, _)| !features.iter().any(|f| f.name == *n))
            {
                return Err(at(format!(
                    "column '{extra}' is not a feature of schema '{}' (its features are {}): \
                     remove the column, or name the feature columns with --features",
                    schema.name(),
                    all()
                )));
            }
            Ok(Features::Given(Given::new(schema, columns, strict)))
        };
        let features = match (&options.schema, &options.features) {
            // The thesis's layout, or ring8's (the thesis's four plus the diagonals).
            (None, None) if BIT_NAMES.iter().any(|b| has(b)) => {
                if is_ring8_header {
                    given(Arc::new(ring8), true)?
                } else {
                    bits4()?
                }
            }
            (Some(s), None) if s.is_bits4() => {
                if is_ring8_header {
                    let d = s.difference(&ring8).expect("ring8 is not bits4");
                    return Err(at(d));
                }
                bits4()?
            }
            (Some(s), _) => given(s.clone(), false)?,
            // A continuous sensor's columns: its schema with the default actions (another angle
            // set needs --schema).
            (None, None) if plane_sensor.is_some() => {
                let actions = crate::world::plane::PlaneSettings::default().actions();
                let sensor = plane_sensor.as_ref().expect("matched");
                given(Arc::new(sensor.schema(&actions)?), true)?
            }
            (None, _) => {
                if candidates.is_empty() {
                    return Err(at(format!(
                        "no feature column: expected at least one column besides {}",
                        RESERVED_COLUMNS.join(", ")
                    )));
                }
                let n = candidates.len();
                Features::Infer(Infer {
                    names: candidates.iter().map(|(n, _)| n.clone()).collect(),
                    columns: candidates.iter().map(|&(_, i)| i).collect(),
                    ids: vec![HashMap::new(); n],
                    values: vec![Vec::new(); n],
                    action_ids: HashMap::new(),
                    actions: Vec::new(),
                    rows: Vec::new(),
                })
            }
        };
        let action = required("action")?;
        let position = POSITION_COLUMNS
            .all_or_none(POSITION_COLUMNS.names.map(get))
            .map_err(at)?;
        let pose = POSE_COLUMNS
            .all_or_none(POSE_COLUMNS.names.map(get))
            .map_err(at)?;
        Ok(Columns {
            count: header.len(),
            step: get("step"),
            features,
            action,
            position,
            pose,
            strategy: get("strategy"),
            map: get("map"),
            episode: get("episode"),
            behaviour: get("behaviour"),
        })
    }
}

/// A field for an error message: lossy UTF-8, cut short when long.
fn quote(field: &[u8]) -> String {
    let text = String::from_utf8_lossy(field);
    if text.chars().count() > QUOTE_MAX {
        let cut: String = text.chars().take(QUOTE_MAX).collect();
        format!("{cut}...")
    } else {
        text.into_owned()
    }
}

/// A whole number `>= 0` from ASCII digits, `None` on anything else or overflow.
fn parse_uint(field: &[u8]) -> Option<u64> {
    if field.is_empty() {
        return None;
    }
    let mut v: u64 = 0;
    for &b in field {
        let d = b.wrapping_sub(b'0');
        if d > 9 {
            return None;
        }
        v = v.checked_mul(10)?.checked_add(u64::from(d))?;
    }
    Some(v)
}

fn parse_action(field: &[u8]) -> Option<Action> {
    Some(match field {
        b"up" => Action::UP,
        b"down" => Action::DOWN,
        b"left" => Action::LEFT,
        b"right" => Action::RIGHT,
        b"stand" => Action::STAND,
        _ => return None,
    })
}

/// Reads traces from a CSV stream, one episode per item.
///
/// The header is read by [`TraceReader::new`]; each `next()` reads the rows of one episode (all rows
/// when the file has no `episode` column) and checks them against the map, if one was given. After
/// the first error the reader yields nothing more.
///
/// The reader streams files of the thesis's sensor, of a built-in sensor detected from the header
/// (ring8) and of a given schema; a file whose schema must be inferred from its values is read
/// whole, by [`read_traces_with`].
pub struct TraceReader<'m, R: Read> {
    csv: csv::Reader<Utf8Checked<R>>,
    file: String,
    columns: Columns,
    record: csv::ByteRecord,
    check: Option<MapCheck<'m>>,
    /// The built-in sensor whose perceptions a map check compares (bits4's are MapCheck's own).
    sensor: Option<Sensor>,
    /// `record` holds the first row of the next episode, read but not yet used.
    pending: bool,
    done: bool,
    current: Trace,
    current_episode: Vec<u8>,
    /// Every episode id met so far, with the line it started on.
    episodes: HashMap<Vec<u8>, usize>,
    /// A bit column held a range3 value ('2-3', '4+'): the file may be range3's.
    range3_values: bool,
    /// A strict read met a value its schema does not list.
    value_refused: bool,
}

impl<'m> TraceReader<'m, File> {
    /// Opens a trace file; the file is named by its path in errors.
    pub fn open(path: &Path, map: Option<&'m Map>) -> Result<Self> {
        TraceReader::open_with(path, &TraceOptions::map(map))
    }

    /// [`TraceReader::open`] with a schema or feature columns (see [`TraceReader::with_options`]).
    pub fn open_with(path: &Path, options: &TraceOptions<'m>) -> Result<Self> {
        let file = fsio::open(path)?;
        TraceReader::with_options(file, path.display().to_string(), options)
    }
}

impl<'m, R: Read> TraceReader<'m, R> {
    /// A reader over `input`, named `file` in errors, checking against `map` when given. Reads and
    /// checks the header.
    pub fn new(input: R, file: impl Into<String>, map: Option<&'m Map>) -> Result<Self> {
        TraceReader::with_options(input, file, &TraceOptions::map(map))
    }

    /// A reader with a schema or feature columns. Fails when the file's schema would have to be
    /// inferred from its values (neither a schema nor the thesis's or ring8's columns): streaming
    /// cannot know the value lists before the last row, so give the schema, or read the file whole
    /// with [`read_traces_with`].
    pub fn with_options(
        input: R,
        file: impl Into<String>,
        options: &TraceOptions<'m>,
    ) -> Result<Self> {
        let reader = TraceReader::build(input, file.into(), options)?;
        if let Features::Infer(i) = &reader.columns.features {
            return Err(Error::at(
                &reader.file,
                1,
                format!(
                    "the features {} are not a built-in sensor's: reading this trace as a stream \
                     needs its schema (--schema FILE)",
                    names_list(i.names.iter().map(String::as_str))
                ),
            ));
        }
        Ok(reader)
    }

    fn build(input: R, file: String, options: &TraceOptions<'m>) -> Result<Self> {
        let mut csv = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .buffer_capacity(1 << 16)
            .from_reader(Utf8Checked::new(input));
        let mut header = csv::ByteRecord::new();
        let has_header = csv
            .read_byte_record(&mut header)
            .map_err(|e| csv_error(e, &file, 1))?;
        if !has_header {
            return Err(Error::at(
                &file,
                1,
                format!("empty file: {EXPECTED_HEADER}"),
            ));
        }
        let line = record_line(&header);
        let columns = Columns::from_header(&header, &file, line, options)?;
        let with_positions = columns.position.is_some();
        let with_poses = columns.pose.is_some();
        let schema = match &columns.features {
            Features::Given(g) => g.schema.clone(),
            Features::Bits4(_) | Features::Infer(_) => bits4_schema(),
        };
        let sensor = match &columns.features {
            Features::Bits4(_) => None,
            Features::Given(g) => Sensor::of_schema(&g.schema).filter(|&s| s != Sensor::Bits4),
            // Perceptions are coded at the end; only positions are checked on the way.
            Features::Infer(_) => None,
        };
        Ok(TraceReader {
            csv,
            file,
            columns,
            record: csv::ByteRecord::new(),
            check: options.map.filter(|_| with_positions).map(MapCheck::new),
            sensor,
            pending: false,
            done: false,
            current: Trace {
                positions: with_positions.then(Vec::new),
                poses: with_poses.then(Vec::new),
                schema,
                ..Trace::default()
            },
            current_episode: Vec::new(),
            episodes: HashMap::new(),
            range3_values: false,
            value_refused: false,
        })
    }

    /// Whether the file has `row,col` columns.
    pub fn has_positions(&self) -> bool {
        self.columns.position.is_some()
    }

    /// Whether the file has `x,y,heading` columns.
    pub fn has_poses(&self) -> bool {
        self.columns.pose.is_some()
    }

    /// The name the reader gives the file in errors.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The schema of the traces read (the thesis's, a detected sensor's, or the given one).
    pub fn schema(&self) -> Arc<Schema> {
        self.current.schema.clone()
    }

    /// Feature values so far that the given schema does not list (each read as
    /// [`Schema::unknown`]).
    pub fn unseen_values(&self) -> usize {
        match &self.columns.features {
            Features::Given(g) => g.unseen,
            Features::Bits4(_) | Features::Infer(_) => 0,
        }
    }

    fn take_current(&mut self) -> Trace {
        let fresh = Trace {
            positions: self.current.positions.as_ref().map(|_| Vec::new()),
            poses: self.current.poses.as_ref().map(|_| Vec::new()),
            schema: self.current.schema.clone(),
            ..Trace::default()
        };
        // The doubling's spare room, up to as much again as the trace holds, goes back. It also
        // keeps a run that reads file after file from holding the heap so high that the allocator
        // returns it to the system between reads, and faults every page in again at the next.
        let mut trace = std::mem::replace(&mut self.current, fresh);
        trace.shrink_to_fit();
        trace
    }

    fn label(&self, column: Option<usize>, name: &str, line: usize) -> Result<Option<String>> {
        let Some(i) = column else {
            return Ok(None);
        };
        let field = self.record[i].trim_ascii();
        if field.is_empty() {
            return Ok(None);
        }
        match std::str::from_utf8(field) {
            Ok(s) => Ok(Some(s.to_owned())),
            Err(_) => Err(Error::at(
                &self.file,
                line,
                format!("{name} '{}' is not UTF-8 text", quote(field)),
            )),
        }
    }

    /// Starts a new trace with the row in `record`: its labels, and its episode id remembered.
    fn start_trace(&mut self, line: usize) -> Result<()> {
        let strategy = self.label(self.columns.strategy, "strategy", line)?;
        let map = self.label(self.columns.map, "map", line)?;
        let episode = match self.columns.episode {
            Some(i) => {
                let id = self.record[i].trim_ascii();
                if let Some(&first) = self.episodes.get(id) {
                    return Err(Error::at(
                        &self.file,
                        line,
                        format!(
                            "episode '{}' again: its rows began at line {first} and another \
                             episode came between; expected each episode's rows together",
                            quote(id)
                        ),
                    ));
                }
                let text = std::str::from_utf8(id)
                    .map_err(|_| {
                        Error::at(
                            &self.file,
                            line,
                            format!("episode '{}' is not UTF-8 text", quote(id)),
                        )
                    })?
                    .to_owned();
                self.episodes.insert(id.to_vec(), line);
                self.current_episode.clear();
                self.current_episode.extend_from_slice(id);
                Some(text)
            }
            None => None,
        };
        self.current.meta = TraceMeta {
            episode,
            strategy,
            map,
            behaviour: Vec::new(),
        };
        if let Some(check) = &mut self.check {
            check.restart();
        }
        Ok(())
    }

    /// The error for a bad value of column `name`: the field, and what was `expected`.
    fn bad_value(&self, line: usize, name: &str, field: &[u8], expected: &str) -> Error {
        Error::at(
            &self.file,
            line,
            format!("{name} '{}': expected {expected}", quote(field)),
        )
    }

    fn bad_number(&self, line: usize, name: &str, field: &[u8]) -> Error {
        self.bad_value(line, name, field, "a whole number >= 0")
    }

    /// The perception and action of the row in `record`.
    #[inline]
    fn observation(&mut self, line: usize) -> Result<Observation> {
        let r = &self.record;
        let action_field = r[self.columns.action].trim_ascii();
        match &mut self.columns.features {
            Features::Bits4(bits) => {
                let mut code = 0u32;
                for (k, &i) in bits.iter().enumerate() {
                    let bit = match r[i].trim_ascii() {
                        b"0" => 0,
                        b"1" => 1,
                        other => {
                            self.range3_values |= matches!(other, b"2-3" | b"4+");
                            return Err(Error::at(
                                &self.file,
                                line,
                                format!(
                                    "perception bit '{}' is '{}': expected 0 or 1",
                                    BIT_NAMES[k],
                                    quote(other)
                                ),
                            ));
                        }
                    };
                    code |= bit << (3 - k);
                }
                let action = parse_action(action_field).ok_or_else(|| {
                    Error::at(
                        &self.file,
                        line,
                        format!(
                            "action '{}' is not one of up, down, left, right, stand",
                            quote(action_field)
                        ),
                    )
                })?;
                Ok(Observation::new(Perception::new(code), action))
            }
            Features::Given(g) => {
                let mut code = 0u32;
                let mut unknown = false;
                for (k, &i) in g.columns.iter().enumerate() {
                    let field = r[i].trim_ascii();
                    let radix = g.values[k].len() as u32;
                    match g.values[k].get(field) {
                        Some(&c) => code = code * radix + c,
                        None if g.strict => {
                            self.value_refused = true;
                            let f = &g.schema.features()[k];
                            return Err(Error::at(
                                &self.file,
                                line,
                                format!(
                                    "feature '{}' is '{}': expected one of {}",
                                    f.name,
                                    quote(field),
                                    f.values.join(", ")
                                ),
                            ));
                        }
                        None => {
                            g.unseen += 1;
                            unknown = true;
                        }
                    }
                }
                let action = g.actions.get(action_field).copied().ok_or_else(|| {
                    Error::at(
                        &self.file,
                        line,
                        format!(
                            "action '{}' is not one of {} (the actions of schema '{}')",
                            quote(action_field),
                            g.schema.action_names().join(", "),
                            g.schema.name()
                        ),
                    )
                })?;
                let perception = if unknown {
                    g.schema.unknown()
                } else {
                    Perception::new(code)
                };
                Ok(Observation::new(perception, action))
            }
            Features::Infer(inf) => {
                for (k, &i) in inf.columns.iter().enumerate() {
                    let field = r[i].trim_ascii();
                    let id = match inf.ids[k].get(field) {
                        Some(&id) => id,
                        None => {
                            if field.is_empty() {
                                return Err(Error::at(
                                    &self.file,
                                    line,
                                    format!(
                                        "feature '{}' is empty: expected a value",
                                        inf.names[k]
                                    ),
                                ));
                            }
                            let id = inf.values[k].len() as u32;
                            let text = std::str::from_utf8(field)
                                .expect("the input is checked UTF-8")
                                .to_owned();
                            inf.values[k].push(text);
                            inf.ids[k].insert(field.to_vec(), id);
                            id
                        }
                    };
                    inf.rows.push(id);
                }
                let action = match inf.action_ids.get(action_field) {
                    Some(&a) => a,
                    None => {
                        if action_field.is_empty() || inf.actions.len() == MAX_ACTIONS {
                            let why = if action_field.is_empty() {
                                "expected an action name".to_owned()
                            } else {
                                format!(
                                    "a trace may have at most {MAX_ACTIONS} actions, and {} came \
                                     before",
                                    inf.actions.join(", ")
                                )
                            };
                            inf.rows.truncate(inf.rows.len() - inf.columns.len());
                            return Err(Error::at(
                                &self.file,
                                line,
                                format!("action '{}': {why}", quote(action_field)),
                            ));
                        }
                        let a = inf.actions.len() as u8;
                        inf.actions.push(
                            std::str::from_utf8(action_field)
                                .expect("the input is checked UTF-8")
                                .to_owned(),
                        );
                        inf.action_ids.insert(action_field.to_vec(), a);
                        a
                    }
                };
                // The perception is coded by `finish_inference`; the action is the id for now.
                Ok(Observation::new(Perception::new(0), Action::new(action)))
            }
        }
    }

    /// Parses the row in `record` and appends it to the current trace.
    fn push_row(&mut self, line: usize) -> Result<()> {
        let step = match self.columns.step {
            Some(i) => {
                let field = self.record[i].trim_ascii();
                Some(parse_uint(field).ok_or_else(|| self.bad_number(line, "step", field))?)
            }
            None => None,
        };
        let observation = self.observation(line)?;
        let position = match self.columns.position {
            Some([ri, ci]) => {
                let r = &self.record;
                let coordinate = |i: usize, name: &str| {
                    let f = r[i].trim_ascii();
                    parse_uint(f)
                        .and_then(|v| u32::try_from(v).ok())
                        .ok_or_else(|| self.bad_number(line, name, f))
                };
                Some(Pos::new(coordinate(ri, "row")?, coordinate(ci, "col")?))
            }
            None => None,
        };
        let pose = match self.columns.pose {
            Some([xi, yi, hi]) => {
                let r = &self.record;
                let coordinate = |i: usize, name: &str| {
                    let f = r[i].trim_ascii();
                    // The input is checked UTF-8; `parse` takes `inf` and `NaN`, which are refused.
                    std::str::from_utf8(f)
                        .ok()
                        .and_then(|s| s.parse::<f64>().ok())
                        .filter(|v| v.is_finite())
                        .ok_or_else(|| self.bad_value(line, name, f, EXPECTED_COORDINATE))
                };
                let (x, y) = (coordinate(xi, "x")?, coordinate(yi, "y")?);
                let h = r[hi].trim_ascii();
                let heading = parse_uint(h)
                    .and_then(|d| i64::try_from(d).ok())
                    .and_then(file_heading)
                    .ok_or_else(|| self.bad_value(line, "heading", h, EXPECTED_HEADING))?;
                Some(Pose::new(x, y, heading))
            }
            None => None,
        };

        let expected = self.current.observations.len() as u64;
        if let Some(step) = step
            && step != expected
        {
            return Err(self.step_error(line, step, expected));
        }
        if let (Some(check), Some(p)) = (&mut self.check, position) {
            match self.sensor {
                None if matches!(self.columns.features, Features::Bits4(_)) => {
                    check.step(p, observation, &self.file, line)?;
                }
                sensor => {
                    // The moves are the grid's whatever the sensor: MapCheck checks them with the
                    // thesis's perception of the cell, then the sensor's own is compared here.
                    let map = check.map();
                    let bits4 = if map.contains(p) {
                        map.perceive(p)
                    } else {
                        Perception::new(0)
                    };
                    let moved = Observation::new(bits4, observation.action);
                    check.step(p, moved, &self.file, line)?;
                    if let Some(s) = sensor {
                        let seen = s.perceive(map, p);
                        if seen != observation.perception {
                            let schema = &self.current.schema;
                            return Err(Error::at(
                                &self.file,
                                line,
                                format!(
                                    "perception contradicts the map: at {p} {s} gives {}, the \
                                     trace {}",
                                    schema.perception_text(seen),
                                    schema.perception_text(observation.perception)
                                ),
                            ));
                        }
                    }
                }
            }
        }
        if self.columns.behaviour.is_some() {
            self.push_behaviour(line)?;
        }
        self.current.observations.push(observation);
        if let (Some(positions), Some(p)) = (&mut self.current.positions, position) {
            positions.push(p);
        }
        if let (Some(poses), Some(p)) = (&mut self.current.poses, pose) {
            poses.push(p);
        }
        Ok(())
    }

    /// The row's `behaviour` label: a new span where it differs from the row before. An empty
    /// field continues the span before it.
    fn push_behaviour(&mut self, line: usize) -> Result<()> {
        let i = self.columns.behaviour.expect("asked only with the column");
        let field = self.record[i].trim_ascii();
        let spans = &self.current.meta.behaviour;
        if field.is_empty() || spans.last().is_some_and(|s| s.label.as_bytes() == field) {
            return Ok(());
        }
        let label = self
            .label(Some(i), "behaviour", line)?
            .expect("a non-empty field");
        let start = self.current.observations.len();
        self.current.meta.behaviour.push(Span { start, label });
        Ok(())
    }

    fn step_error(&self, line: usize, step: u64, expected: u64) -> Error {
        let message = if expected == 0 {
            match &self.current.meta.episode {
                Some(id) => format!("episode '{id}' starts at step {step}: expected step 0"),
                None => format!("the trace starts at step {step}: expected step 0"),
            }
        } else if step > expected {
            format!("step {expected} missing: line {line} holds step {step}")
        } else {
            let hint = if self.columns.episode.is_none() {
                " (a file with several traces separates them by an 'episode' column)"
            } else {
                ""
            };
            format!(
                "step {step} after step {}: expected step {expected}; steps go 0, 1, 2, ... \
                 without repeats within an episode{hint}",
                expected - 1
            )
        };
        Error::at(&self.file, line, message)
    }

    /// Reads rows until the current episode ends; `None` at the end of the file.
    fn next_trace(&mut self) -> Result<Option<Trace>> {
        loop {
            if !self.pending {
                let more = self
                    .csv
                    .read_byte_record(&mut self.record)
                    .map_err(|e| csv_error(e, &self.file, 0))?;
                if !more {
                    if self.current.observations.is_empty() {
                        return Ok(None);
                    }
                    return Ok(Some(self.take_current()));
                }
            }
            self.pending = false;
            let line = record_line(&self.record);
            if self.record.len() != self.columns.count {
                return Err(Error::at(
                    &self.file,
                    line,
                    format!(
                        "{} fields where the header has {}",
                        self.record.len(),
                        self.columns.count
                    ),
                ));
            }
            if self.current.observations.is_empty() {
                self.start_trace(line)?;
            } else if let Some(i) = self.columns.episode {
                if self.record[i].trim_ascii() != self.current_episode.as_slice() {
                    self.pending = true;
                    return Ok(Some(self.take_current()));
                }
            }
            self.push_row(line)?;
        }
    }

    /// The schema of an inferring reader's rows, and `traces` coded in it (see docs/formats.md):
    /// values sorted (numerically when all are integers), actions sorted, and a built-in sensor's
    /// schema instead when the features are its features and every value and action is one of its.
    fn finish_inference(&mut self, mut traces: Vec<Trace>) -> Result<(Arc<Schema>, Vec<Trace>)> {
        let Features::Infer(inf) = &mut self.columns.features else {
            unreachable!("only an inferring reader is finished");
        };
        let sorted = |values: &[String]| -> Vec<usize> {
            let mut order: Vec<usize> = (0..values.len()).collect();
            let numbers: Option<Vec<i128>> = values.iter().map(|v| v.parse().ok()).collect();
            match numbers {
                Some(n) => order.sort_by(|&a, &b| n[a].cmp(&n[b]).then(values[a].cmp(&values[b]))),
                None => order.sort_by(|&a, &b| values[a].cmp(&values[b])),
            }
            order
        };
        let builtin = Sensor::ALL.into_iter().map(Sensor::schema).find(|s| {
            s.features().len() == inf.names.len()
                && s.features().iter().zip(&inf.names).zip(&inf.values).all(
                    |((f, name), values)| {
                        f.name == *name && values.iter().all(|v| f.value_code(v).is_some())
                    },
                )
                && inf.actions.iter().all(|a| s.action(a).is_some())
        });
        let schema = match builtin {
            Some(s) => s,
            None => {
                let features = inf
                    .names
                    .iter()
                    .zip(&inf.values)
                    .map(|(name, values)| Feature {
                        name: name.clone(),
                        values: sorted(values)
                            .into_iter()
                            .map(|i| values[i].clone())
                            .collect(),
                    })
                    .collect();
                let mut actions = inf.actions.clone();
                actions.sort();
                Schema::new("inferred", features, actions)
                    .map_err(|e| Error::in_file(&self.file, format!("inferring the schema: {e}")))?
            }
        };
        // Each feature's value ids and each action id as codes of the schema.
        let codes: Vec<Vec<u32>> = schema
            .features()
            .iter()
            .zip(&inf.values)
            .map(|(f, values)| {
                values
                    .iter()
                    .map(|v| f.value_code(v).expect("every value is listed"))
                    .collect()
            })
            .collect();
        let actions: Vec<Action> = inf
            .actions
            .iter()
            .map(|a| schema.action(a).expect("every action is listed"))
            .collect();
        let radices: Vec<u32> = schema
            .features()
            .iter()
            .map(|f| f.values.len() as u32)
            .collect();
        let schema = Arc::new(schema);
        let mut rows = inf.rows.chunks_exact(inf.names.len());
        for t in &mut traces {
            t.schema = schema.clone();
            for o in &mut t.observations {
                let ids = rows.next().expect("one row of ids per observation");
                let mut code = 0u32;
                for ((&id, c), &r) in ids.iter().zip(&codes).zip(&radices) {
                    code = code * r + c[id as usize];
                }
                *o = Observation::new(Perception::new(code), actions[o.action.index()]);
            }
        }
        Ok((schema, traces))
    }
}

impl<R: Read> Iterator for TraceReader<'_, R> {
    type Item = Result<Trace>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_trace() {
            Ok(Some(trace)) => Some(Ok(trace)),
            Ok(None) => {
                self.done = true;
                None
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

/// The file line a record starts on.
fn record_line(record: &csv::ByteRecord) -> usize {
    record.position().map_or(0, |p| p.line() as usize)
}

fn csv_error(e: csv::Error, file: &str, line: usize) -> Error {
    let line = e.position().map_or(line, |p| p.line() as usize);
    let message = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(cause) => {
            match cause.get_ref().and_then(|c| c.downcast_ref::<NotUtf8>()) {
                Some(NotUtf8 { offset }) => Error::in_file(
                    file,
                    format!("not UTF-8 text (invalid byte at offset {offset})"),
                ),
                None => Error::Io {
                    file: file.to_owned(),
                    cause,
                },
            }
        }
        _ => Error::at(file, line.max(1), format!("unreadable CSV: {message}")),
    }
}

/// The first byte of the input that is not UTF-8 text.
#[derive(Debug)]
struct NotUtf8 {
    offset: u64,
}

impl std::fmt::Display for NotUtf8 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "not UTF-8 text (invalid byte at offset {})", self.offset)
    }
}

impl std::error::Error for NotUtf8 {}

/// A reader that hands out only UTF-8 text: a binary file is refused with the offset of its first
/// bad byte (as maps and models are), while the bytes before it are read, so that an earlier
/// error still comes first. A character split between two reads is held back until it is whole.
/// While nothing is held back, a read goes straight into the caller's buffer; `buf` serves the
/// held-back bytes and reads into buffers too small for a character.
struct Utf8Checked<R> {
    inner: R,
    buf: Box<[u8]>,
    /// The next byte to hand out.
    pos: usize,
    /// `buf[..checked]` is known to be UTF-8.
    checked: usize,
    /// `buf[..len]` holds bytes read.
    len: usize,
    /// The file offset of `buf[0]`.
    offset: u64,
    /// The offset of the first invalid byte, once seen.
    bad: Option<u64>,
    eof: bool,
}

impl<R: Read> Utf8Checked<R> {
    fn new(inner: R) -> Self {
        Utf8Checked {
            inner,
            buf: vec![0; 1 << 16].into_boxed_slice(),
            pos: 0,
            checked: 0,
            len: 0,
            offset: 0,
            bad: None,
            eof: false,
        }
    }
}

impl<R: Read> Read for Utf8Checked<R> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let not_utf8 =
            |offset| std::io::Error::new(std::io::ErrorKind::InvalidData, NotUtf8 { offset });
        if self.pos == self.len && self.bad.is_none() && !self.eof && out.len() >= 4 {
            // Nothing held back: the input is read straight into the caller's buffer and checked
            // there, so the text is copied once (into the CSV reader's buffer), not twice.
            self.offset += self.len as u64;
            (self.pos, self.checked, self.len) = (0, 0, 0);
            let n = self.inner.read(out)?;
            if n == 0 {
                self.eof = true;
                return Ok(0);
            }
            let valid = match std::str::from_utf8(&out[..n]) {
                Ok(_) => n,
                Err(e) if e.error_len().is_some() => {
                    self.bad = Some(self.offset + e.valid_up_to() as u64);
                    e.valid_up_to()
                }
                Err(e) => {
                    // A character cut by the read: held back (at most three bytes) until whole.
                    let tail = n - e.valid_up_to();
                    self.buf[..tail].copy_from_slice(&out[e.valid_up_to()..n]);
                    self.len = tail;
                    e.valid_up_to()
                }
            };
            self.offset += valid as u64;
            if valid > 0 {
                return Ok(valid);
            }
            // Nothing valid: the loop below reports the bad byte, or reads on after the held-back
            // start of a character.
        }
        while self.pos == self.checked {
            if let Some(offset) = self.bad {
                return Err(not_utf8(offset));
            }
            // What is left is the start of a character (at most three bytes): keep it in front.
            let tail = self.len - self.checked;
            self.buf.copy_within(self.checked..self.len, 0);
            self.offset += self.checked as u64;
            (self.pos, self.checked, self.len) = (0, 0, tail);
            if self.eof {
                return if tail == 0 {
                    Ok(0)
                } else {
                    Err(not_utf8(self.offset))
                };
            }
            let n = self.inner.read(&mut self.buf[tail..])?;
            if n == 0 {
                self.eof = true;
                continue;
            }
            self.len = tail + n;
            match std::str::from_utf8(&self.buf[..self.len]) {
                Ok(_) => self.checked = self.len,
                Err(e) => {
                    self.checked = e.valid_up_to();
                    if e.error_len().is_some() {
                        self.bad = Some(self.offset + e.valid_up_to() as u64);
                    }
                }
            }
        }
        let n = out.len().min(self.checked - self.pos);
        out[..n].copy_from_slice(&self.buf[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// Reads every trace of a file, checking each against `map` when given.
pub fn read_traces(path: &Path, map: Option<&Map>) -> Result<Vec<Trace>> {
    TraceReader::open(path, map)?.collect()
}

/// [`read_traces`] from text in memory; `file` names it in errors.
pub fn read_traces_str(text: &str, file: &str, map: Option<&Map>) -> Result<Vec<Trace>> {
    TraceReader::new(text.as_bytes(), file, map)?.collect()
}

/// Reads every trace of a file of any schema (docs/formats.md gives the rules): the one given, a
/// built-in sensor's detected from the columns (and, for range3, its values), or one inferred from
/// the file's values.
pub fn read_traces_with(path: &Path, options: &TraceOptions) -> Result<ReadReport> {
    let name = path.display().to_string();
    read_report(|| fsio::open(path), name, options)
}

/// [`read_traces_with`] from text in memory; `file` names it in errors.
pub fn read_traces_str_with(text: &str, file: &str, options: &TraceOptions) -> Result<ReadReport> {
    read_report(|| Ok(text.as_bytes()), file.to_owned(), options)
}

/// Reads the input `open` gives; opens it a second time only for a file whose bit columns hold
/// range3's values, to read it as range3.
fn read_report<R: Read>(
    open: impl Fn() -> Result<R>,
    file: String,
    options: &TraceOptions,
) -> Result<ReadReport> {
    let mut reader = TraceReader::build(open()?, file.clone(), options)?;
    let mut traces = Vec::new();
    let mut failed = None;
    for t in reader.by_ref() {
        match t {
            Ok(t) => traces.push(t),
            Err(e) => {
                failed = Some(e);
                break;
            }
        }
    }
    if let Some(e) = failed {
        if reader.range3_values {
            let range3 = TraceOptions {
                map: options.map,
                features: None,
                schema: None,
            };
            // Values all range3's make it a range3 file, whose own errors (steps, map) then count.
            match read_strict(open()?, file, &range3, Sensor::Range3) {
                Ok(again) => return Ok(again),
                Err((e, false)) => return Err(e),
                Err((_, true)) => {}
            }
        }
        return Err(e);
    }
    if let Features::Infer(_) = reader.columns.features {
        let (schema, traces) = reader.finish_inference(traces)?;
        return Ok(ReadReport {
            traces,
            schema,
            unseen_values: 0,
        });
    }
    Ok(ReadReport {
        schema: reader.schema(),
        unseen_values: reader.unseen_values(),
        traces,
    })
}

/// Reads a file as a built-in sensor's, every value one of the sensor's; an error says whether a
/// value was not.
fn read_strict<R: Read>(
    input: R,
    file: String,
    options: &TraceOptions,
    sensor: Sensor,
) -> std::result::Result<ReadReport, (Error, bool)> {
    let schema = Arc::new(sensor.schema());
    let mut reader = TraceReader::build(input, file, &options.clone().with_schema(Some(schema)))
        .map_err(|e| (e, true))?;
    if let Features::Given(g) = &mut reader.columns.features {
        g.strict = true;
    }
    let traces = reader
        .by_ref()
        .collect::<Result<Vec<_>>>()
        .map_err(|e| (e, reader.value_refused))?;
    Ok(ReadReport {
        schema: reader.schema(),
        unseen_values: 0,
        traces,
    })
}

/// Writes traces to a file, atomically (see [`write_traces_to`] for the layout).
pub fn write_traces(path: &Path, traces: &[Trace]) -> Result<()> {
    stage_traces(path, traces)?.commit()
}

/// [`write_traces`] up to the rename: the file is ready beside `path`, for a command that writes
/// several files all or none (see [`fsio::commit_all`]).
pub fn stage_traces(path: &Path, traces: &[Trace]) -> Result<fsio::Staged> {
    let name = path.display().to_string();
    fsio::stage(path, |w| write_traces_named(w, traces, &name))
}

/// Writes traces as one CSV: `step,row,col,x,y,heading`, the schema's feature columns
/// (`up,down,left,right` for the thesis's), `action` (`row,col` only when every trace has
/// positions, `x,y,heading` only when every trace has poses), then `strategy` and `map` when any
/// trace has that label, then `episode` when there are several traces or any has an episode id
/// (its id, else its index). Values and actions are written by name, a pose's coordinates in
/// Rust's shortest round-trip form and its heading in whole degrees. Steps restart at 0 in each
/// episode; empty traces have no rows. Fails, writing nothing, when the traces have different
/// schemas, a trace's positions or poses do not match its length, a pose is not finite, a
/// perception or action is outside the schema (the unknown perception has no value to write), or
/// two traces would share an episode id.
pub fn write_traces_to(w: &mut dyn Write, traces: &[Trace]) -> Result<()> {
    write_traces_named(w, traces, "<output>")
}

/// `,u,d,l,r,` for each perception code.
const BIT_FIELDS: [[u8; 9]; 16] = {
    let mut table = [[b','; 9]; 16];
    let mut code = 0;
    while code < 16 {
        let mut k = 0;
        while k < 4 {
            table[code][1 + 2 * k] = if code & (8 >> k) != 0 { b'1' } else { b'0' };
            k += 1;
        }
        code += 1;
    }
    table
};

/// Bytes in the buffer before it goes to the writer.
const FLUSH_AT: usize = 1 << 16;

/// The optional columns of a written trace file.
#[derive(Debug, Clone, Copy)]
struct Layout {
    positions: bool,
    poses: bool,
    strategy: bool,
    map: bool,
    episode: bool,
    /// A `behaviour` label per row, the last column (the others' labels are the same on every row
    /// of an episode).
    behaviour: bool,
}

/// Perceptions of at most this many codes are formatted once, in a table.
const FIELD_TABLE_MAX: u32 = 1 << 16;

/// The fields of a schema other than the thesis's, by name.
struct SchemaFields {
    schema: Arc<Schema>,
    /// `,v1,...,vn,` for each perception code, when there are at most [`FIELD_TABLE_MAX`].
    table: Vec<Vec<u8>>,
    actions: Vec<Vec<u8>>,
}

impl SchemaFields {
    fn new(schema: Arc<Schema>) -> SchemaFields {
        let count = schema.perception_count();
        let table = if count <= FIELD_TABLE_MAX {
            (0..count)
                .map(|x| SchemaFields::format(&schema, Perception::new(x)))
                .collect()
        } else {
            Vec::new()
        };
        let actions = schema
            .action_names()
            .iter()
            .map(|a| {
                let mut f = Vec::new();
                push_field(&mut f, a);
                f
            })
            .collect();
        SchemaFields {
            schema,
            table,
            actions,
        }
    }

    fn format(schema: &Schema, x: Perception) -> Vec<u8> {
        let codes = schema
            .decode(x)
            .expect("the writer checks every perception");
        let mut f = vec![b','];
        for (feature, c) in schema.features().iter().zip(codes) {
            push_field(&mut f, &feature.values[c as usize]);
            f.push(b',');
        }
        f
    }

    #[inline]
    fn push(&self, buf: &mut Vec<u8>, o: Observation) {
        match self.table.get(o.perception.index()) {
            Some(f) => buf.extend_from_slice(f),
            None => buf.extend_from_slice(&SchemaFields::format(&self.schema, o.perception)),
        }
        buf.extend_from_slice(&self.actions[o.action.index()]);
    }
}

/// Formats a trace file's rows into one buffer, handed to the writer in pieces of [`FLUSH_AT`]
/// bytes: the one implementation of the layout, for traces in memory and for recordings streamed
/// straight to a file.
struct RowWriter<'w> {
    w: &'w mut dyn Write,
    file: String,
    layout: Layout,
    /// `None` for the thesis's schema, written by the fixed tables.
    fields: Option<SchemaFields>,
    buf: Vec<u8>,
    /// The label columns of the current episode, the same on each of its rows, with the newline.
    suffix: Vec<u8>,
}

impl<'w> RowWriter<'w> {
    /// A writer of traces of `schema` that starts with the header of `layout`.
    fn new(w: &'w mut dyn Write, file: &str, layout: Layout, schema: Arc<Schema>) -> Self {
        let mut buf: Vec<u8> = Vec::with_capacity(FLUSH_AT + 1024);
        buf.extend_from_slice(b"step");
        if layout.positions {
            buf.extend_from_slice(b",row,col");
        }
        if layout.poses {
            buf.extend_from_slice(b",x,y,heading");
        }
        let fields = (!schema.is_bits4()).then(|| SchemaFields::new(schema.clone()));
        for f in schema.features() {
            buf.push(b',');
            push_field(&mut buf, &f.name);
        }
        buf.extend_from_slice(b",action");
        for (on, name) in [
            (layout.strategy, ",strategy"),
            (layout.map, ",map"),
            (layout.episode, ",episode"),
            (layout.behaviour, ",behaviour"),
        ] {
            if on {
                buf.extend_from_slice(name.as_bytes());
            }
        }
        buf.push(b'\n');
        RowWriter {
            w,
            file: file.to_owned(),
            layout,
            fields,
            buf,
            suffix: Vec::new(),
        }
    }

    /// Starts an episode with these labels (each written only when its column is in the layout).
    fn begin(&mut self, strategy: Option<&str>, map: Option<&str>, episode: &str) {
        self.suffix.clear();
        for (on, value) in [
            (self.layout.strategy, strategy.unwrap_or("")),
            (self.layout.map, map.unwrap_or("")),
            (self.layout.episode, episode),
        ] {
            if on {
                self.suffix.push(b',');
                push_field(&mut self.suffix, value);
            }
        }
        if !self.layout.behaviour {
            self.suffix.push(b'\n');
        }
    }

    fn io(&self, cause: std::io::Error) -> Error {
        Error::Io {
            file: self.file.clone(),
            cause,
        }
    }

    /// One row of the current episode; `position` and `pose` are written when the layout has
    /// them.
    #[inline]
    fn row(
        &mut self,
        step: u64,
        position: Option<Pos>,
        pose: Option<Pose>,
        o: Observation,
        behaviour: Option<&str>,
    ) -> Result<()> {
        let buf = &mut self.buf;
        push_uint(buf, step);
        if let (true, Some(p)) = (self.layout.positions, position) {
            buf.push(b',');
            push_uint(buf, u64::from(p.row));
            buf.push(b',');
            push_uint(buf, u64::from(p.col));
        }
        if let (true, Some(p)) = (self.layout.poses, pose) {
            // `{}` writes the fewest digits that parse back to the same bits.
            write!(buf, ",{},{},", p.x, p.y).expect("a Vec takes every byte");
            push_uint(buf, u64::from(p.heading.degrees()));
        }
        match &self.fields {
            None => {
                buf.extend_from_slice(&BIT_FIELDS[o.perception.index()]);
                buf.extend_from_slice(o.action.name().as_bytes());
            }
            Some(fields) => fields.push(buf, o),
        }
        buf.extend_from_slice(&self.suffix);
        if self.layout.behaviour {
            buf.push(b',');
            push_field(buf, behaviour.unwrap_or(""));
            buf.push(b'\n');
        }
        if buf.len() >= FLUSH_AT {
            self.w.write_all(buf).map_err(|e| self.io(e))?;
            self.buf.clear();
        }
        Ok(())
    }

    fn finish(self) -> Result<()> {
        self.w.write_all(&self.buf).map_err(|e| self.io(e))?;
        self.w.flush().map_err(|e| self.io(e))
    }
}

fn write_traces_named(w: &mut dyn Write, traces: &[Trace], file: &str) -> Result<()> {
    let schema = super::writable_schema(traces)?;
    let layout = Layout {
        positions: traces.iter().all(|t| t.positions.is_some()),
        poses: super::writes_poses(traces),
        strategy: traces.iter().any(|t| t.meta.strategy.is_some()),
        map: traces.iter().any(|t| t.meta.map.is_some()),
        episode: traces.len() > 1 || traces.iter().any(|t| t.meta.episode.is_some()),
        behaviour: traces.iter().any(|t| !t.meta.behaviour.is_empty()),
    };
    let episode_ids: Vec<String> = traces
        .iter()
        .enumerate()
        .map(|(i, t)| t.meta.episode.clone().unwrap_or_else(|| i.to_string()))
        .collect();
    if layout.episode {
        let mut seen: HashMap<&str, usize> = HashMap::new();
        for (i, id) in episode_ids.iter().enumerate() {
            if let Some(first) = seen.insert(id.trim(), i) {
                return Err(Error::Invalid(format!(
                    "traces {first} and {i} have the same episode id '{id}': a file cannot tell \
                     them apart"
                )));
            }
        }
    }
    let mut rows = RowWriter::new(w, file, layout, schema);
    for (t, id) in traces.iter().zip(&episode_ids) {
        rows.begin(t.meta.strategy.as_deref(), t.meta.map.as_deref(), id);
        let positions = t.positions.as_deref().filter(|_| layout.positions);
        let poses = t.poses.as_deref().filter(|_| layout.poses);
        // Behaviour labels and poses take the general loop; the grid's plain traces (every file
        // of the experiments) the tight loops below.
        if layout.behaviour || poses.is_some() {
            let mut span = 0;
            for (step, o) in t.observations.iter().enumerate() {
                let spans = &t.meta.behaviour;
                while span < spans.len() && spans[span].start <= step {
                    span += 1;
                }
                let label = span.checked_sub(1).map(|i| spans[i].label.as_str());
                let (p, q) = (positions.map(|ps| ps[step]), poses.map(|qs| qs[step]));
                rows.row(step as u64, p, q, *o, label)?;
            }
            continue;
        }
        match positions {
            Some(ps) => {
                for (step, (o, p)) in t.observations.iter().zip(ps).enumerate() {
                    rows.row(step as u64, Some(*p), None, *o, None)?;
                }
            }
            None => {
                for (step, o) in t.observations.iter().enumerate() {
                    rows.row(step as u64, None, None, *o, None)?;
                }
            }
        }
    }
    rows.finish()
}

/// Records agents straight into a trace file, row by row as they move: the memory stays that of one
/// buffer whatever the number of steps, and the bytes are those [`write_traces`] writes for the
/// same recordings (`row,col`, `strategy` and `map` columns; `episode` when asked for).
pub struct RecordingWriter<'w> {
    rows: RowWriter<'w>,
    /// Every episode id written so far.
    episodes: HashMap<String, usize>,
    sensing: Sensing,
}

impl<'w> RecordingWriter<'w> {
    /// A writer of recordings into `w` (named `file` in errors), with an `episode` column when
    /// `episodes` (several recordings in one file).
    pub fn new(w: &'w mut dyn Write, file: &str, episodes: bool) -> Self {
        RecordingWriter::with_sensing(w, file, episodes, Sensing::default())
    }

    /// [`RecordingWriter::new`] for agents that act on `sensing.acts_on`, recorded with
    /// `sensing.records` (the file's schema is the recording sensor's).
    pub fn with_sensing(
        w: &'w mut dyn Write,
        file: &str,
        episodes: bool,
        sensing: Sensing,
    ) -> Self {
        let layout = Layout {
            positions: true,
            poses: false,
            strategy: true,
            map: true,
            episode: episodes,
            behaviour: false,
        };
        let schema = match sensing.records {
            Sensor::Bits4 => bits4_schema(),
            other => Arc::new(other.schema()),
        };
        RecordingWriter {
            rows: RowWriter::new(w, file, layout, schema),
            episodes: HashMap::new(),
            sensing,
        }
    }

    /// Records one episode as [`record`](super::record) does, labelled with the agent's name, the
    /// map's name and `episode` (its index when `None`), writing each row as it is made; `visit`
    /// sees each position too. Returns the number of observations written.
    #[allow(clippy::too_many_arguments)]
    pub fn record<S: Strategy + ?Sized>(
        &mut self,
        map: &Map,
        agent: &mut S,
        start: Option<Pos>,
        steps: usize,
        seed: u64,
        episode: Option<&str>,
        mut visit: impl FnMut(Pos),
    ) -> Result<usize> {
        let index = self.episodes.len();
        let id = episode.map_or_else(|| index.to_string(), str::to_owned);
        if self.rows.layout.episode {
            if let Some(first) = self.episodes.get(id.trim()) {
                return Err(Error::Invalid(format!(
                    "recordings {first} and {index} have the same episode id '{id}': a file \
                     cannot tell them apart"
                )));
            }
        }
        self.episodes.insert(id.trim().to_owned(), index);
        self.rows.begin(Some(agent.name()), Some(map.name()), &id);
        let mut step = 0u64;
        let rows = &mut self.rows;
        super::record_sensed(map, agent, self.sensing, start, steps, seed, |p, o| {
            visit(p);
            rows.row(step, Some(p), None, o, None)?;
            step += 1;
            Ok(())
        })?;
        Ok(steps)
    }

    /// Writes what is left in the buffer.
    pub fn finish(self) -> Result<()> {
        self.rows.finish()
    }
}

fn push_uint(buf: &mut Vec<u8>, mut v: u64) {
    let mut digits = [0u8; 20];
    let mut i = digits.len();
    loop {
        i -= 1;
        digits[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    buf.extend_from_slice(&digits[i..]);
}

/// A CSV field, quoted when it holds a separator, a quote or a line break.
fn push_field(buf: &mut Vec<u8>, value: &str) {
    if value
        .bytes()
        .any(|b| matches!(b, b',' | b'"' | b'\n' | b'\r'))
    {
        buf.push(b'"');
        for b in value.bytes() {
            if b == b'"' {
                buf.push(b'"');
            }
            buf.push(b);
        }
        buf.push(b'"');
    } else {
        buf.extend_from_slice(value.as_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::plane::Heading;
    use crate::world::read_map_str;

    const HEADER: &str = "step,row,col,up,down,left,right,action\n";

    /// `#####` / `#...#` / `#.#.#` / `#####`: free cells (1,1), (1,2), (1,3), (2,1), (2,3).
    fn small_map() -> Map {
        read_map_str("; name: small\n#####\n#...#\n#.#.#\n#####\n", "small.txt").unwrap()
    }

    fn err(text: &str, map: Option<&Map>) -> Error {
        read_traces_str(text, "t.csv", map).unwrap_err()
    }

    fn assert_err(e: &Error, line: usize, words: &str) {
        assert_eq!(e.line(), Some(line), "{e}");
        assert!(e.to_string().contains(words), "{e:?} lacks {words:?}");
        assert!(e.to_string().starts_with(&format!("t.csv:{line}: ")), "{e}");
    }

    /// A walk of `n` rows without positions, all perceptions 1010 and action `stand`, steps from 0.
    fn rows(n: usize) -> String {
        (0..n).map(|t| format!("{t},1,0,1,0,stand\n")).collect()
    }

    #[test]
    fn whole_numbers_parse_up_to_u64_max_and_refuse_the_rest() {
        assert_eq!(parse_uint(b"0"), Some(0));
        assert_eq!(parse_uint(b"007"), Some(7));
        assert_eq!(parse_uint(b"1234567"), Some(1_234_567));
        assert_eq!(
            parse_uint(b"9999999999999999999"),
            Some(9_999_999_999_999_999_999)
        );
        assert_eq!(parse_uint(b"18446744073709551615"), Some(u64::MAX));
        assert_eq!(parse_uint(b"00000000000000000000042"), Some(42));
        for bad in [
            &b""[..],
            b"18446744073709551616",
            b"99999999999999999999",
            b"-1",
            b"1.5",
            b"12a",
            b" 1",
        ] {
            assert_eq!(parse_uint(bad), None, "{}", String::from_utf8_lossy(bad));
        }
    }

    #[test]
    fn reads_columns_in_any_order_with_spaces() {
        let text = " action , right,left,down,up,step ,strategy\nright,0,1,0,1,0, walk \n\
                    stand, 1,1,1,1,1,other\n";
        let traces = read_traces_str(text, "t.csv", None).unwrap();
        assert_eq!(traces.len(), 1);
        let t = &traces[0];
        assert_eq!(t.positions, None);
        assert_eq!(
            t.meta.strategy.as_deref(),
            Some("walk"),
            "labels come from the first row"
        );
        assert_eq!(t.meta.episode, None);
        assert_eq!(
            t.observations,
            vec![
                Observation::new(Perception::from_code(10).unwrap(), Action::RIGHT),
                Observation::new(Perception::from_code(15).unwrap(), Action::STAND),
            ]
        );
    }

    #[test]
    fn header_errors_name_line_one() {
        assert_err(&err("", None), 1, "empty file");
        assert_err(&err("\n\n", None), 1, "empty file");
        assert_err(
            &err("step,up,down,left,action\n0,1,0,1,right\n", None),
            1,
            "required column 'right' missing: expected a header",
        );
        assert_err(
            &err("step,up,down,left,right\n", None),
            1,
            "required column 'action' missing",
        );
        assert_err(
            &err("step,row,up,down,left,right,action\n", None),
            1,
            "column 'row' without 'col'",
        );
        assert_err(
            &err("step,col,up,down,left,right,action\n", None),
            1,
            "column 'col' without 'row'",
        );
        assert_err(
            &err("step,up,up,down,left,right,action\n", None),
            1,
            "column 'up' appears twice",
        );
    }

    #[test]
    fn header_only_is_no_trace() {
        assert_eq!(read_traces_str(HEADER, "t.csv", None).unwrap(), vec![]);
    }

    #[test]
    fn field_errors_name_their_line() {
        let h = "step,up,down,left,right,action\n";
        let e = err(&format!("{h}{}4,2,0,0,0,up\n", rows(4)), None);
        assert_err(&e, 6, "perception bit 'up' is '2': expected 0 or 1");
        let e = err(&format!("{h}{}2,0,0,0,,up\n", rows(2)), None);
        assert_err(&e, 4, "perception bit 'right' is '': expected 0 or 1");
        let e = err(&format!("{h}{}4,0,0,0,0,jump\n", rows(4)), None);
        assert_err(
            &e,
            6,
            "action 'jump' is not one of up, down, left, right, stand",
        );
        let e = err(&format!("{h}{}4,0,0,0,0,Up\n", rows(4)), None);
        assert_err(&e, 6, "action 'Up' is not one of");
        let e = err(&format!("{h}{}x,0,0,0,0,up\n", rows(1)), None);
        assert_err(&e, 3, "step 'x': expected a whole number >= 0");
        let e = err(&format!("{h}-1,0,0,0,0,up\n"), None);
        assert_err(&e, 2, "step '-1': expected a whole number");
        let e = err(&format!("{h}{}1,0,0,0,0,up,extra\n", rows(1)), None);
        assert_err(&e, 3, "7 fields where the header has 6");
        let e = err(&format!("{h}0,0,0,0\n"), None);
        assert_err(&e, 2, "4 fields where the header has 6");
        let e = err(&format!("{HEADER}0,1,-2,1,0,1,0,up\n"), None);
        assert_err(&e, 2, "col '-2': expected a whole number >= 0");
        let e = err(&format!("{HEADER}0,4294967296,1,1,0,1,0,up\n"), None);
        assert_err(&e, 2, "row '4294967296': expected a whole number");
    }

    #[test]
    fn a_long_bad_field_is_cut_short_in_the_message() {
        let long = "z".repeat(1000);
        let e = err(
            &format!("step,up,down,left,right,action\n0,0,0,0,0,{long}\n"),
            None,
        );
        assert!(e.to_string().len() < 200, "{e}");
        assert!(e.to_string().contains("zzz..."), "{e}");
    }

    #[test]
    fn step_errors() {
        let h = "step,up,down,left,right,action\n";
        let gap = format!("{h}{}10,1,0,1,0,up\n", rows(9));
        assert_err(
            &err(&gap, None),
            11,
            "step 9 missing: line 11 holds step 10",
        );
        let again = format!("{h}{}1,1,0,1,0,up\n", rows(2));
        assert_err(
            &err(&again, None),
            4,
            "step 1 after step 1: expected step 2",
        );
        assert!(err(&again, None).to_string().contains("'episode' column"));
        let late = format!("{h}3,1,0,1,0,up\n");
        assert_err(
            &err(&late, None),
            2,
            "the trace starts at step 3: expected step 0",
        );
    }

    #[test]
    fn episodes_split_traces() {
        let text = "step,up,down,left,right,action,episode,map\n\
                    0,1,0,1,0,up,a,m1\n1,1,0,1,0,down,a,m2\n\
                    0,0,0,0,0,left,b,\n";
        let traces = read_traces_str(text, "t.csv", None).unwrap();
        assert_eq!(traces.len(), 2);
        assert_eq!(traces[0].len(), 2);
        assert_eq!(traces[0].meta.episode.as_deref(), Some("a"));
        assert_eq!(traces[0].meta.map.as_deref(), Some("m1"));
        assert_eq!(traces[1].len(), 1);
        assert_eq!(traces[1].meta.episode.as_deref(), Some("b"));
        assert_eq!(traces[1].meta.map, None, "an empty label is no label");
        assert_eq!(traces[1].observations[0].action, Action::LEFT);

        let h = "step,up,down,left,right,action,episode\n";
        let late = format!("{h}0,1,0,1,0,up,a\n1,1,0,1,0,up,b\n");
        assert_err(
            &err(&late, None),
            3,
            "episode 'b' starts at step 1: expected step 0",
        );
        let back = format!("{h}0,1,0,1,0,up,a\n0,1,0,1,0,up,b\n0,1,0,1,0,up,a\n");
        assert_err(
            &err(&back, None),
            4,
            "episode 'a' again: its rows began at line 2",
        );
    }

    #[test]
    fn line_numbers_count_blank_lines_and_quoted_line_breaks() {
        let text = "step,up,down,left,right,action,strategy\n\
                    0,1,0,1,0,up,\"two\nlines\"\n\n1,1,0,1,0,up,x\n2,1,0,1,0,fly,x\n";
        assert_err(&err(text, None), 6, "action 'fly'");
        let ok = "step,up,down,left,right,action,strategy\n0,1,0,1,0,up,\"a, \"\"b\"\"\"\n";
        let t = read_traces_str(ok, "t.csv", None).unwrap();
        assert_eq!(t[0].meta.strategy.as_deref(), Some("a, \"b\""));
    }

    #[test]
    fn a_byte_order_mark_is_skipped() {
        let text = "\u{feff}step,up,down,left,right,action\n0,1,0,1,0,up\n";
        assert_eq!(read_traces_str(text, "t.csv", None).unwrap()[0].len(), 1);
    }

    #[test]
    fn map_errors_name_their_line() {
        let map = small_map();
        // (1,1) perceives 1010; right -> (1,2) perceives 1100; right -> (1,3) perceives 1101.
        let good =
            format!("{HEADER}0,1,1,1,0,1,0,right\n1,1,2,1,1,0,0,right\n2,1,3,1,0,0,1,down\n");
        let t = read_traces_str(&good, "t.csv", Some(&map)).unwrap();
        assert_eq!(
            t[0].positions.as_deref(),
            Some(&[Pos::new(1, 1), Pos::new(1, 2), Pos::new(1, 3)][..])
        );
        let wrong_bit = good.replace("1,1,2,1,1,0,0", "1,1,2,0,1,0,0");
        assert_err(
            &err(&wrong_bit, Some(&map)),
            3,
            "perception 'up' contradicts the map: at (1, 2) the map gives 1100",
        );
        let teleport = format!("{HEADER}0,1,1,1,0,1,0,right\n1,2,1,0,1,1,0,up\n");
        assert_err(
            &err(&teleport, Some(&map)),
            3,
            "position (2, 1) does not follow from the previous step: (1, 1) then 'right' leads \
             to (1, 2)",
        );
        let wall = format!("{HEADER}0,0,0,1,0,1,0,right\n");
        assert_err(&err(&wall, Some(&map)), 2, "position (0, 0) is an obstacle");
        let outside = format!("{HEADER}0,9,1,1,0,1,0,right\n");
        assert_err(
            &err(&outside, Some(&map)),
            2,
            "position (9, 1) is outside map",
        );
        // Without the map the same files are fine; without positions there is nothing to check.
        assert!(read_traces_str(&teleport, "t.csv", None).is_ok());
        let h = "step,up,down,left,right,action\n";
        assert!(read_traces_str(&format!("{h}0,0,0,0,0,up\n"), "t.csv", Some(&map)).is_ok());
    }

    #[test]
    fn the_map_check_restarts_with_each_episode() {
        let map = small_map();
        let h = "step,row,col,up,down,left,right,action,episode\n";
        let text = format!("{h}0,1,1,1,0,1,0,right,a\n0,2,3,0,1,1,1,up,b\n1,1,3,1,0,0,1,up,b\n");
        let t = read_traces_str(&text, "t.csv", Some(&map)).unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[1].positions.as_ref().unwrap()[1], Pos::new(1, 3));
    }

    #[test]
    fn the_reader_yields_episodes_before_a_later_error() {
        let h = "step,up,down,left,right,action,episode\n";
        let text = format!("{h}0,1,0,1,0,up,a\n1,1,0,1,0,up,a\n0,1,0,1,0,up,b\n5,1,0,1,0,up,b\n");
        let mut r = TraceReader::new(text.as_bytes(), "t.csv", None).unwrap();
        assert!(!r.has_positions());
        let first = r.next().unwrap().unwrap();
        assert_eq!((first.len(), first.meta.episode.as_deref()), (2, Some("a")));
        assert_err(&r.next().unwrap().unwrap_err(), 5, "step 1 missing");
        assert!(r.next().is_none(), "nothing after an error");
    }

    /// A reader that hands out one byte per call, so every record crosses buffer boundaries.
    struct Trickle<'a>(&'a [u8]);

    impl Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            match (self.0.split_first(), buf.first_mut()) {
                (Some((&b, rest)), Some(slot)) => {
                    *slot = b;
                    self.0 = rest;
                    Ok(1)
                }
                _ => Ok(0),
            }
        }
    }

    #[test]
    fn streaming_in_tiny_pieces_gives_the_same_traces_and_lines() {
        let map = small_map();
        let mut agent = crate::agents::StrategyKind::RND_WALK.build(0);
        let traces: Vec<Trace> = (0..3)
            .map(|seed| super::super::record(&map, &mut agent, None, 700, seed).unwrap())
            .map(|t| t.labelled(Some("rnd_walk"), Some("small"), None))
            .collect();
        let mut text = Vec::new();
        write_traces_to(&mut text, &traces).unwrap();
        let read: Vec<Trace> = TraceReader::new(Trickle(&text), "t.csv", Some(&map))
            .unwrap()
            .collect::<Result<_>>()
            .unwrap();
        assert_eq!(read.len(), 3);
        for (i, (a, b)) in read.iter().zip(&traces).enumerate() {
            assert_eq!(a.observations, b.observations);
            assert_eq!(a.positions, b.positions);
            assert_eq!(a.meta.episode, Some(i.to_string()));
        }
        // Break the last row of the second episode: header + 700 rows + 700 rows.
        let mut lines: Vec<&[u8]> = text.split(|&b| b == b'\n').collect();
        lines[1400] = b"699,1,1,1,0,1,0,walk,rnd_walk,small,1";
        let broken = lines.join(&b'\n');
        let mut reader = TraceReader::new(Trickle(&broken), "t.csv", Some(&map)).unwrap();
        assert!(reader.next().unwrap().is_ok());
        assert_err(&reader.next().unwrap().unwrap_err(), 1401, "action 'walk'");
    }

    #[test]
    fn writes_the_spec_layout() {
        let o = |code, a| Observation::new(Perception::from_code(code).unwrap(), a);
        let one = Trace {
            schema: crate::trace::bits4_schema(),
            observations: vec![o(10, Action::RIGHT), o(12, Action::STAND)],
            positions: Some(vec![Pos::new(1, 1), Pos::new(1, 12)]),
            poses: None,
            meta: TraceMeta::default(),
        };
        let mut out = Vec::new();
        write_traces_to(&mut out, std::slice::from_ref(&one)).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "step,row,col,up,down,left,right,action\n0,1,1,1,0,1,0,right\n1,1,12,1,1,0,0,stand\n"
        );

        let two = Trace {
            schema: crate::trace::bits4_schema(),
            observations: vec![o(1, Action::LEFT)],
            positions: None,
            poses: None,
            meta: TraceMeta::default(),
        }
        .labelled(Some("a,\"b\""), None, None);
        let mut out = Vec::new();
        write_traces_to(&mut out, &[one.clone(), two]).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "step,up,down,left,right,action,strategy,episode\n\
             0,1,0,1,0,right,,0\n1,1,1,0,0,stand,,0\n0,0,0,0,1,left,\"a,\"\"b\"\"\",1\n"
        );
    }

    #[test]
    fn the_writer_refuses_what_it_cannot_write() {
        let mut bad = Trace::default();
        bad.observations
            .push(Observation::new(Perception::default(), Action::UP));
        bad.positions = Some(vec![]);
        let mut out = Vec::new();
        assert!(write_traces_to(&mut out, &[bad]).is_err());
        assert!(out.is_empty(), "nothing written half");

        let a = Trace::default().labelled(None, None, Some("1"));
        let b = Trace::default();
        let e = write_traces_to(&mut out, &[a, b]).unwrap_err();
        assert!(e.to_string().contains("same episode id '1'"), "{e}");
        assert!(out.is_empty());
    }

    #[test]
    fn write_traces_goes_through_a_file() {
        let map = small_map();
        let mut agent = crate::agents::StrategyKind::RND_WALK.build(0);
        let trace = super::super::record(&map, &mut agent, None, 300, 4).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        write_traces(&path, std::slice::from_ref(&trace)).unwrap();
        assert_eq!(read_traces(&path, Some(&map)).unwrap(), vec![trace]);
        let e = read_traces(&dir.path().join("none.csv"), None).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e}");
    }

    #[test]
    fn recordings_streamed_to_a_file_are_the_bytes_of_write_traces() {
        let map = small_map();
        let kind = crate::agents::StrategyKind::RND_ZIGZAG;
        let trace = super::super::record(&map, &mut kind.build(3), None, 200_000, 3).unwrap();
        let mut expected = Vec::new();
        write_traces_to(&mut expected, std::slice::from_ref(&trace)).unwrap();
        let mut streamed = Vec::new();
        let mut path = Vec::new();
        let mut w = RecordingWriter::new(&mut streamed, "<output>", false);
        let n = w
            .record(&map, &mut kind.build(3), None, 200_000, 3, None, |p| {
                path.push(p)
            })
            .unwrap();
        w.finish().unwrap();
        assert_eq!(n, 200_000);
        assert!(streamed == expected, "streamed bytes differ");
        assert_eq!(Some(path), trace.positions);

        let maps = crate::world::training_maps();
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
        write_traces(
            &a,
            &super::super::training_traces(kind, &maps, 300, 9).unwrap(),
        )
        .unwrap();
        super::super::stage_training_traces(&b, kind, &maps, 300, 9)
            .unwrap()
            .commit()
            .unwrap();
        assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap());

        let mut w = RecordingWriter::new(&mut streamed, "<output>", true);
        let mut agent = kind.build(0);
        w.record(&map, &mut agent, None, 2, 0, Some("x"), |_| {})
            .unwrap();
        let e = w
            .record(&map, &mut agent, None, 2, 0, Some("x"), |_| {})
            .unwrap_err();
        assert!(e.to_string().contains("same episode id 'x'"), "{e}");
    }

    #[test]
    fn a_trace_read_holds_no_spare_room() {
        let map = small_map();
        let mut agent = crate::agents::StrategyKind::RND_WALK.build(0);
        let traces: Vec<Trace> = (0..2)
            .map(|seed| super::super::record(&map, &mut agent, None, 1000 + seed as usize, seed))
            .collect::<Result<_>>()
            .unwrap();
        let mut text = Vec::new();
        write_traces_to(&mut text, &traces).unwrap();
        let read: Vec<Trace> = TraceReader::new(&text[..], "t.csv", Some(&map))
            .unwrap()
            .collect::<Result<_>>()
            .unwrap();
        assert_eq!(read.len(), 2);
        for (t, original) in read.iter().zip(&traces) {
            assert_eq!(t.observations, original.observations);
            assert_eq!(t.observations.capacity(), t.len());
            let positions = t.positions.as_ref().expect("the file has cells");
            assert_eq!(positions.capacity(), t.len());
        }
    }

    /// An input that hands out at most the next of `sizes` bytes per call (cycling).
    struct Chunked<'a> {
        bytes: &'a [u8],
        sizes: Vec<usize>,
        call: usize,
    }

    impl Read for Chunked<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let most = self.sizes[self.call % self.sizes.len()];
            self.call += 1;
            let n = most.min(buf.len()).min(self.bytes.len());
            buf[..n].copy_from_slice(&self.bytes[..n]);
            self.bytes = &self.bytes[n..];
            Ok(n)
        }
    }

    proptest::proptest! {
        /// Whatever the pieces the input comes in and the buffers it is read into, the checked
        /// reader hands out exactly the input's valid UTF-8 prefix, then ends (valid input) or
        /// fails with the offset of the first bad byte, as `str::from_utf8` of the whole says.
        #[test]
        fn the_utf8_check_hands_out_the_valid_prefix_in_any_pieces(
            text in proptest::collection::vec(
                proptest::prop_oneof![
                    proptest::strategy::Strategy::prop_map(proptest::char::any(), |c| {
                        c.to_string().into_bytes()
                    }),
                    proptest::collection::vec(proptest::num::u8::ANY, 1..3),
                ],
                0..40,
            ),
            sizes in proptest::collection::vec(1usize..9, 1..5),
            outs in proptest::collection::vec(1usize..12, 1..5),
        ) {
            let bytes: Vec<u8> = text.concat();
            let mut reader = Utf8Checked::new(Chunked { bytes: &bytes, sizes, call: 0 });
            let mut got = Vec::new();
            let mut call = 0;
            let end = loop {
                let mut out = vec![0u8; outs[call % outs.len()]];
                call += 1;
                match reader.read(&mut out) {
                    Ok(0) => break None,
                    Ok(n) => got.extend_from_slice(&out[..n]),
                    Err(e) => {
                        let inner = e.get_ref().and_then(|c| c.downcast_ref::<NotUtf8>());
                        break Some(inner.expect("only a UTF-8 error").offset);
                    }
                }
            };
            match std::str::from_utf8(&bytes) {
                Ok(_) => {
                    proptest::prop_assert_eq!(end, None);
                    proptest::prop_assert_eq!(&got, &bytes);
                }
                Err(e) => {
                    proptest::prop_assert_eq!(end, Some(e.valid_up_to() as u64));
                    proptest::prop_assert_eq!(&got[..], &bytes[..e.valid_up_to()]);
                }
            }
        }
    }

    #[test]
    fn bytes_that_are_not_utf8_are_refused_with_their_offset() {
        let good = "step,up,down,left,right,action,strategy\n0,1,0,1,0,up,caf\u{e9} \u{1f600}\n";
        // Split characters across reads are whole again on the other side.
        let t: Vec<Trace> = TraceReader::new(Trickle(good.as_bytes()), "t.csv", None)
            .unwrap()
            .collect::<Result<_>>()
            .unwrap();
        assert_eq!(t[0].meta.strategy.as_deref(), Some("caf\u{e9} \u{1f600}"));
        for (bytes, offset) in [
            (b"\xff\xfe".to_vec(), 0),
            (
                [format!("{HEADER}0,1,1,1,0,1,0,up\n").as_bytes(), b"\x80"].concat(),
                56,
            ),
            // A character cut short by the end of the file.
            (
                format!("{HEADER}\u{e9}").into_bytes()[..HEADER.len() + 1].to_vec(),
                39,
            ),
        ] {
            for trickle in [false, true] {
                let e = if trickle {
                    TraceReader::new(Trickle(&bytes), "t.csv", None)
                        .and_then(|r| r.collect::<Result<Vec<_>>>())
                        .unwrap_err()
                } else {
                    TraceReader::new(&bytes[..], "t.csv", None)
                        .and_then(|r| r.collect::<Result<Vec<_>>>())
                        .unwrap_err()
                };
                assert_eq!(
                    e.to_string(),
                    format!("t.csv: not UTF-8 text (invalid byte at offset {offset})")
                );
            }
        }
        // An error before the bad byte comes first.
        let early = [format!("{HEADER}0,1,1,1,0,1,0,jump\n").as_bytes(), b"\xff"].concat();
        let e = TraceReader::new(&early[..], "t.csv", None)
            .and_then(|r| r.collect::<Result<Vec<_>>>())
            .unwrap_err();
        assert_err(&e, 2, "action 'jump'");
    }

    #[test]
    fn a_json_file_is_not_taken_for_a_trace_with_missing_columns() {
        let e = err("{\n  \"format\": \"lfo-model\"\n}\n", None);
        assert_err(
            &e,
            1,
            "this starts like JSON (an lfo model file?), not a trace",
        );
    }

    /// The hand-written foreign trace of issue 9: three features of `yes/no`-like values.
    const FOREIGN: &str = "step,bump,cliff,dirt,action,episode\n\
                           0,no,no,none,fwd,a\n\
                           1,yes,no,some,turn_l,a\n\
                           2,no,yes,lots,turn_r,a\n\
                           0,no,no,some,fwd,b\n";

    const FOREIGN_SCHEMA: &str = "name = \"robot\"\nactions = [\"fwd\", \"turn_l\", \"turn_r\"]\n\
                                  [[features]]\nname = \"bump\"\nvalues = [\"no\", \"yes\"]\n\
                                  [[features]]\nname = \"cliff\"\nvalues = [\"no\", \"yes\"]\n\
                                  [[features]]\nname = \"dirt\"\nvalues = [\"none\", \"some\", \"lots\"]\n";

    fn robot() -> Arc<Schema> {
        Arc::new(Schema::from_toml(FOREIGN_SCHEMA, "robot.toml").unwrap())
    }

    fn with(text: &str, options: &TraceOptions) -> Result<ReadReport> {
        read_traces_str_with(text, "t.csv", options)
    }

    fn schema_opt(s: Arc<Schema>) -> TraceOptions<'static> {
        TraceOptions::default().with_schema(Some(s))
    }

    fn codes(t: &Trace) -> Vec<(u32, u8)> {
        t.observations
            .iter()
            .map(|o| (o.perception.code(), o.action.code()))
            .collect()
    }

    #[test]
    fn a_foreign_trace_infers_its_schema_with_values_and_actions_sorted() {
        let r = with(FOREIGN, &TraceOptions::default()).unwrap();
        let s = &r.schema;
        let names: Vec<&str> = s.features().iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["bump", "cliff", "dirt"]);
        assert_eq!(s.features()[0].values, ["no", "yes"]);
        assert_eq!(s.features()[2].values, ["lots", "none", "some"]);
        assert_eq!(s.action_names(), ["fwd", "turn_l", "turn_r"]);
        assert_eq!((r.traces.len(), r.unseen_values), (2, 0));
        // Mixed radix 2 x 2 x 3, bump most significant: (no,no,none) = 0*6 + 0*3 + 1 = 1,
        // (yes,no,some) = 6 + 0 + 2 = 8, (no,yes,lots) = 0 + 3 + 0 = 3, (no,no,some) = 2.
        assert_eq!(codes(&r.traces[0]), [(1, 0), (8, 1), (3, 2)]);
        assert_eq!(codes(&r.traces[1]), [(2, 0)]);
        assert!(r.traces.iter().all(|t| Arc::ptr_eq(&t.schema, &r.schema)));
        // Streaming cannot infer: it says what to give.
        let e = TraceReader::new(FOREIGN.as_bytes(), "t.csv", None)
            .err()
            .unwrap();
        assert_err(&e, 1, "needs its schema (--schema FILE)");
    }

    #[test]
    fn integer_values_sort_numerically_and_step_is_optional() {
        let text = "dist,action\n10,a\n9,b\n-1,a\n10,c\n";
        let r = with(text, &TraceOptions::default()).unwrap();
        assert_eq!(r.schema.features()[0].values, ["-1", "9", "10"]);
        assert_eq!(codes(&r.traces[0]), [(2, 0), (1, 1), (0, 0), (2, 2)]);
        // One integer-looking value among words: all are words, sorted as text.
        let r = with("dist,action\n10,a\nfar,a\n9,a\n", &TraceOptions::default()).unwrap();
        assert_eq!(r.schema.features()[0].values, ["10", "9", "far"]);
    }

    #[test]
    fn a_foreign_trace_read_with_its_schema_counts_unseen_values() {
        let r = with(FOREIGN, &schema_opt(robot())).unwrap();
        assert_eq!(r.schema.name(), "robot");
        // dirt none,some,lots: (no,no,none) = 0, (yes,no,some) = 7, (no,yes,lots) = 5.
        assert_eq!(codes(&r.traces[0]), [(0, 0), (7, 1), (5, 2)]);
        assert_eq!(r.unseen_values, 0);
        let odd = FOREIGN.replace("1,yes,no,some", "1,maybe,no,mud");
        let r = with(&odd, &schema_opt(robot())).unwrap();
        assert_eq!(r.unseen_values, 2, "two values on one row count twice");
        assert_eq!(r.traces[0].observations[1].perception, r.schema.unknown());
        assert_eq!(r.traces[0].observations[1].action, Action::new(1));
        // The streaming reader agrees.
        let mut reader =
            TraceReader::with_options(odd.as_bytes(), "t.csv", &schema_opt(robot())).unwrap();
        let traces: Vec<Trace> = reader.by_ref().collect::<Result<_>>().unwrap();
        assert_eq!((traces, reader.unseen_values()), (r.traces, 2));
    }

    #[test]
    fn a_schema_refuses_unknown_actions_and_columns_it_lacks_or_does_not_know() {
        let bad_action = FOREIGN.replace("2,no,yes,lots,turn_r", "2,no,yes,lots,jump");
        let e = with(&bad_action, &schema_opt(robot())).unwrap_err();
        assert_err(
            &e,
            4,
            "action 'jump' is not one of fwd, turn_l, turn_r (the actions of schema 'robot')",
        );
        let lacking = "step,bump,cliff,action\n0,no,no,fwd\n";
        let e = with(lacking, &schema_opt(robot())).unwrap_err();
        assert_err(&e, 1, "column 'dirt' missing: schema 'robot' needs");
        let extra = "step,bump,cliff,dirt,wheel,action\n0,no,no,none,1,fwd\n";
        let e = with(extra, &schema_opt(robot())).unwrap_err();
        assert_err(&e, 1, "column 'wheel' is not a feature of schema 'robot'");
        // --features leaves the extra column out.
        let names = ["bump", "cliff", "dirt"].map(String::from).to_vec();
        let r = with(extra, &schema_opt(robot()).with_features(Some(names))).unwrap();
        assert_eq!(codes(&r.traces[0]), [(0, 0)]);
        // A bits4 model's schema refuses a ring8 file, naming the columns.
        let ring8 = "up,down,left,right,up_left,up_right,down_left,down_right,action\n\
                     0,0,0,0,0,0,0,0,up\n";
        let e = with(ring8, &schema_opt(bits4_schema())).unwrap_err();
        assert_err(&e, 1, "has features 'up_left', 'up_right'");
    }

    #[test]
    fn features_name_the_columns() {
        let text = "step,a,b,note,action\n0,x,1,hello,go\n1,y,2,bye,stop\n";
        let all = with(text, &TraceOptions::default()).unwrap();
        assert_eq!(all.schema.features().len(), 3, "every non-reserved column");
        let picked = TraceOptions::default().with_features(Some(vec!["b".into(), "a".into()]));
        let r = with(text, &picked).unwrap();
        let names: Vec<&str> = r
            .schema
            .features()
            .iter()
            .map(|f| f.name.as_str())
            .collect();
        assert_eq!(names, ["b", "a"], "in the order --features gives");
        assert_eq!(codes(&r.traces[0]), [(0, 0), (3, 1)]);
        let missing = TraceOptions::default().with_features(Some(vec!["c".into()]));
        assert_err(
            &with(text, &missing).unwrap_err(),
            1,
            "column 'c' (named by --features) missing: the file has a, b, note",
        );
        let reserved = TraceOptions::default().with_features(Some(vec!["step".into()]));
        assert_err(&with(text, &reserved).unwrap_err(), 1, "names 'step'");
        assert_err(
            &with("step,action\n0,up\n", &TraceOptions::default()).unwrap_err(),
            1,
            "no feature column",
        );
        // The thesis's columns named explicitly are still the thesis's schema.
        let bits = TraceOptions::default()
            .with_features(Some(BIT_NAMES.iter().map(|b| b.to_string()).collect()));
        let r = with(&format!("{HEADER}0,1,1,1,0,1,0,right\n"), &bits).unwrap();
        assert!(r.schema.is_bits4());
        assert_eq!(codes(&r.traces[0]), [(10, Action::RIGHT.code())]);
    }

    #[test]
    fn inference_errors_name_their_line() {
        let e = with("f,action\na,x\n,y\n", &TraceOptions::default()).unwrap_err();
        assert_err(&e, 3, "feature 'f' is empty");
        let many: String = (0..17).map(|i| format!("a,act{i}\n")).collect();
        let e = with(&format!("f,action\n{many}"), &TraceOptions::default()).unwrap_err();
        assert_err(&e, 18, "at most 16 actions");
    }

    #[test]
    fn foreign_traces_round_trip() {
        for options in [TraceOptions::default(), schema_opt(robot())] {
            let r = with(FOREIGN, &options).unwrap();
            let mut out = Vec::new();
            write_traces_to(&mut out, &r.traces).unwrap();
            let text = String::from_utf8(out).unwrap();
            assert!(text.starts_with("step,bump,cliff,dirt,action,episode\n0,no,no,none,fwd,a\n"));
            let back = with(&text, &options).unwrap();
            assert_eq!(back.traces, r.traces);
        }
        // The unknown perception has no value to write.
        let odd = FOREIGN.replace("1,yes,no,some", "1,maybe,no,some");
        let r = with(&odd, &schema_opt(robot())).unwrap();
        let mut out = Vec::new();
        let e = write_traces_to(&mut out, &r.traces).unwrap_err();
        assert!(
            e.to_string()
                .contains("trace 0, step 1 has a perception outside"),
            "{e}"
        );
        assert!(out.is_empty());
        // Two schemas in one file are refused.
        let bits = Trace::default();
        let e = write_traces_to(&mut out, &[r.traces[1].clone(), bits]).unwrap_err();
        assert!(e.to_string().contains("differs"), "{e}");
    }

    #[test]
    fn ring8_and_range3_recordings_read_back_as_their_sensor() {
        let map = &crate::world::training_maps()[1];
        for sensor in [Sensor::Ring8, Sensor::Range3] {
            let mut agent = crate::agents::StrategyKind::RND_WALK.build(0);
            let sensing = Sensing {
                acts_on: Sensor::Bits4,
                records: sensor,
            };
            let trace =
                super::super::record_sensing(map, &mut agent, sensing, None, 2000, 5).unwrap();
            let mut text = Vec::new();
            write_traces_to(&mut text, std::slice::from_ref(&trace)).unwrap();
            let text = String::from_utf8(text).unwrap();
            let r = with(&text, &TraceOptions::map(Some(map))).unwrap();
            assert_eq!(*r.schema, sensor.schema(), "{sensor}");
            assert_eq!(r.traces, vec![trace.clone()], "{sensor}");
            // A recording streamed to a file is the same bytes.
            let mut streamed = Vec::new();
            let mut w = RecordingWriter::with_sensing(&mut streamed, "<out>", false, sensing);
            w.record(map, &mut agent, None, 2000, 5, None, |_| {})
                .unwrap();
            w.finish().unwrap();
            assert!(streamed == text.as_bytes(), "{sensor}");
            // A perception the map contradicts is found with the sensor's own view.
            let first = text.lines().nth(1).unwrap();
            let fields: Vec<&str> = first.split(',').collect();
            let flipped = match (sensor, fields[3 + 4]) {
                (Sensor::Ring8, "0") => "1",
                (Sensor::Ring8, _) => "0",
                (_, "1") => "4+",
                _ => "1",
            };
            let mut changed = fields.clone();
            changed[3 + 4] = if sensor == Sensor::Ring8 {
                flipped
            } else {
                fields[7]
            };
            changed[6] = if sensor == Sensor::Range3 {
                flipped
            } else {
                fields[6]
            };
            let broken = text.replacen(first, &changed.join(","), 1);
            let e = with(&broken, &TraceOptions::map(Some(map))).unwrap_err();
            assert_err(&e, 2, "perception contradicts the map");
        }
        // A range3 value among bits4's, and values neither sensor has, keep the thesis's error.
        let mixed = format!("{HEADER}0,1,1,1,0,4+,0,right\n1,1,2,0,1,1,0,up\n");
        let e = with(&mixed, &TraceOptions::default()).unwrap_err();
        assert_err(&e, 2, "perception bit 'left' is '4+': expected 0 or 1");
        let ring8_bad = "up,down,left,right,up_left,up_right,down_left,down_right,action\n\
                         0,0,0,0,0,0,2,0,up\n";
        let e = with(ring8_bad, &TraceOptions::default()).unwrap_err();
        assert_err(&e, 2, "feature 'down_left' is '2': expected one of 0, 1");
    }
    #[test]
    fn poses_round_trip_bit_for_bit() {
        use crate::trace::tests::{pose_bits, posed_trace};
        for positioned in [true, false] {
            let t = posed_trace(positioned);
            let mut out = Vec::new();
            write_traces_to(&mut out, std::slice::from_ref(&t)).unwrap();
            let text = String::from_utf8(out).unwrap();
            let header = if positioned {
                "step,row,col,x,y,heading,up,down,left,right,action\n"
            } else {
                "step,x,y,heading,up,down,left,right,action\n"
            };
            assert!(text.starts_with(header), "{text}");
            // 0.1 + 0.2 in the shortest text that reads back to it; -0 keeps its sign.
            assert!(text.contains(",0.30000000000000004,"), "{text}");
            assert!(text.contains(",-0,"), "{text}");
            let back = read_traces_str(&text, "t.csv", None).unwrap();
            assert_eq!(pose_bits(&back[0]), pose_bits(&t));
            assert_eq!(back[0].positions, t.positions);
            assert_eq!(back[0].observations, t.observations);
        }
        // Columns in any order, with spaces, as for the other columns.
        let text = "heading, action,up,down,left,right,y ,x\n90,up,1,0,1,0, 2.5,1e-3\n";
        let t = &read_traces_str(text, "t.csv", None).unwrap()[0];
        assert_eq!(t.poses, Some(vec![Pose::new(0.001, 2.5, Heading::UP)]));
        assert!(
            TraceReader::new(text.as_bytes(), "t.csv", None)
                .unwrap()
                .has_poses()
        );
    }

    #[test]
    fn a_file_without_pose_columns_reads_without_poses() {
        let r = TraceReader::new(HEADER.as_bytes(), "t.csv", None).unwrap();
        assert!(!r.has_poses());
        for text in [
            format!("{HEADER}0,1,1,1,0,1,0,right\n"),
            "step,up,down,left,right,action\n0,1,0,1,0,up\n".to_owned(),
        ] {
            let t = &read_traces_str(&text, "t.csv", None).unwrap()[0];
            assert_eq!(t.poses, None, "{text}");
        }
        // Traces without poses are written as before: no pose column, even beside one with them.
        let mut out = Vec::new();
        let plain = Trace {
            observations: vec![Observation::new(Perception::default(), Action::UP)],
            ..Trace::default()
        };
        write_traces_to(&mut out, &[crate::trace::tests::posed_trace(false), plain]).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(
            text.starts_with("step,up,down,left,right,action,episode\n"),
            "{text}"
        );
        let mut out = Vec::new();
        write_traces_to(&mut out, &[]).unwrap();
        assert_eq!(out, HEADER.as_bytes(), "no trace: the header it always had");
    }

    #[test]
    fn pose_errors_name_their_line_and_column() {
        let h = "step,x,y,heading,up,down,left,right,action\n";
        let good = "0,1.5,2.5,90,1,0,1,0,up\n";
        let bad = |row: &str| err(&format!("{h}{good}{row}"), None);
        for (row, words) in [
            (
                "1,abc,2.5,90,1,0,1,0,up",
                "x 'abc': expected a finite number",
            ),
            (
                "1,NaN,2.5,90,1,0,1,0,up",
                "x 'NaN': expected a finite number",
            ),
            (
                "1,1.5,inf,90,1,0,1,0,up",
                "y 'inf': expected a finite number",
            ),
            ("1,1.5,,90,1,0,1,0,up", "y '': expected a finite number"),
            (
                "1,1.5,2.5,360,1,0,1,0,up",
                "heading '360': expected whole degrees 0 to 359",
            ),
            (
                "1,1.5,2.5,-1,1,0,1,0,up",
                "heading '-1': expected whole degrees 0 to 359",
            ),
            (
                "1,1.5,2.5,1.5,1,0,1,0,up",
                "heading '1.5': expected whole degrees 0 to 359",
            ),
        ] {
            assert_err(&bad(row), 3, words);
        }
        assert_err(
            &err(
                "step,x,y,up,down,left,right,action\n0,1,2,1,0,1,0,up\n",
                None,
            ),
            1,
            "column 'x' without 'heading': poses need x, y and heading together",
        );
        assert_err(
            &err("step,heading,up,down,left,right,action\n", None),
            1,
            "column 'heading' without 'x'",
        );
        // The pose columns are never features.
        let e = with(
            "x,y,heading,action\n0,0,0,a\n",
            &TraceOptions::default().with_features(Some(vec!["x".into()])),
        )
        .unwrap_err();
        assert_err(&e, 1, "--features names 'x', which is not a feature column");
    }
}
