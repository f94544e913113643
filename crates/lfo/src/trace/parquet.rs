//! Trace Parquet files (docs/formats.md, "Parquet trace files"): the traces of [`csv`](super::csv) in columns, about a
//! tenth of the CSV's size and read in row batches, so that a file of any size needs the memory of
//! one batch and of its longest trace.
//!
//! Columns, in this order: `step` (int64, 0 at each trace's first row), `episode` (string, optional),
//! one int32 column per perception feature holding the value's code, `action` (int32 code), `row` and
//! `col` (int32, optional, null for a trace without positions), `x` and `y` (double) and `heading`
//! (int32, whole degrees; optional, written when every trace has poses, null on every row of a
//! trace without them), `strategy` and `map` (strings, optional). A trace's labels (`episode`,
//! `strategy`, `map`) are written on its first row only and are null on the others: a label is then decoded once per trace, not once per row. The file's
//! key-value metadata holds the schema (`lfo.schema`, TOML), the built-in sensor it is
//! (`lfo.sensor`), and the labels of the file (`lfo.labels`, JSON).

use super::{
    EXPECTED_COORDINATE, EXPECTED_HEADING, Observation, POSE_COLUMNS, POSITION_COLUMNS, ReadReport,
    Trace, TraceMeta, TraceOptions, bits4_schema, file_heading, writable_schema, writes_poses,
};
use crate::error::{Error, Result};
use crate::fsio;
use crate::world::plane::Pose;
use crate::world::{Action, MAX_ACTIONS, Perception, Pos, Schema, Sensor};
use parquet::basic::{Compression, Encoding, LogicalType, Repetition, Type as Physical};
use parquet::column::reader::{ColumnReader, ColumnReaderImpl};
use parquet::data_type::{ByteArray, ByteArrayType, DataType, DoubleType, Int32Type, Int64Type};
use parquet::errors::ParquetError;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use parquet::file::reader::FileReader;
use parquet::file::serialized_reader::SerializedFileReader;
use parquet::file::writer::{
    SerializedColumnWriter, SerializedFileWriter, SerializedRowGroupWriter,
};
use parquet::schema::types::{ColumnPath, Type};
use std::collections::{BTreeSet, VecDeque};
use std::fs::File;
use std::io::{Read, Write};
use std::path::Path;
use std::sync::Arc;

/// The first four bytes (and the last four) of every Parquet file.
pub const MAGIC: &[u8; 4] = b"PAR1";

/// Metadata key of the schema, as [`Schema::to_toml`] writes it.
pub const SCHEMA_KEY: &str = "lfo.schema";
/// Metadata key of the built-in sensor's name, when the schema is one.
pub const SENSOR_KEY: &str = "lfo.sensor";
/// Metadata key of the file's labels: `{"traces": n, "rows": n, "strategies": [..], "maps": [..]}`.
pub const LABELS_KEY: &str = "lfo.labels";

/// Rows of one row group as [`write_traces`] writes them: a reader that reads a whole row group at
/// once (most do) needs some 30 MB for a bits4 trace, and a group is large enough that the
/// per-group metadata stays negligible.
pub const ROW_GROUP_ROWS: usize = 1 << 20;

/// Rows [`ParquetTraceReader`] decodes at a time, whatever the row groups: a few megabytes of
/// buffers, small enough for the cache and large enough to amortise a call per column.
pub const BATCH_ROWS: usize = 1 << 16;

/// What a reader expects of a file, for error messages.
const EXPECTED: &str = "expected an lfo trace Parquet file (written by `lfo convert`), with the \
     columns step, the schema's features, action (and optionally episode, row, col, x, y, heading, \
     strategy, map)";

/// Whether `path` starts with the Parquet magic `PAR1` (false when it cannot be read).
pub fn is_parquet(path: &Path) -> bool {
    let mut head = [0u8; 4];
    File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head == MAGIC
}

/// Reads every trace of a Parquet trace file.
pub fn read_traces(path: &Path) -> Result<Vec<Trace>> {
    ParquetTraceReader::open(path)?.collect()
}

/// Reads every trace of a Parquet trace file with `options`, as [`super::csv::read_traces_with`] reads
/// a CSV file: the file's schema (from its metadata) projected on `--features`, recoded to a given
/// schema, positions checked against a map; errors name the file's rows.
pub fn read_traces_with(path: &Path, options: &TraceOptions) -> Result<ReadReport> {
    let reader = ParquetTraceReader::open(path)?;
    let file = reader.file().to_owned();
    let schema = reader.schema().clone();
    let traces: Vec<Trace> = reader.collect::<Result<_>>()?;
    // The reader yields the traces in file order, each a contiguous run of rows.
    let first_rows: Vec<u64> = traces
        .iter()
        .scan(1u64, |row, t| {
            let first = *row;
            *row += t.len() as u64;
            Some(first)
        })
        .collect();
    options.conform(traces, &first_rows, schema, &file)
}

/// Writes traces to a Parquet file, atomically (a temporary file renamed into place). The traces
/// must share one schema; empty traces have no rows (as in CSV) and are not read back.
pub fn write_traces(path: &Path, traces: &[Trace]) -> Result<()> {
    stage_traces(path, traces)?.commit()
}

/// [`write_traces`] with row groups of `row_group_rows` rows (at least 1).
pub fn write_traces_grouped(path: &Path, traces: &[Trace], row_group_rows: usize) -> Result<()> {
    stage_traces_grouped(path, traces, row_group_rows)?.commit()
}

/// [`write_traces`] up to the rename: the file is ready beside `path`, for a command that writes
/// several files all or none (see [`fsio::commit_all`]).
pub fn stage_traces(path: &Path, traces: &[Trace]) -> Result<fsio::Staged> {
    stage_traces_grouped(path, traces, ROW_GROUP_ROWS)
}

/// [`stage_traces`] with row groups of `row_group_rows` rows (at least 1).
pub fn stage_traces_grouped(
    path: &Path,
    traces: &[Trace],
    row_group_rows: usize,
) -> Result<fsio::Staged> {
    let name = path.display().to_string();
    let schema = writable_schema(traces)?;
    fsio::stage(path, |w| {
        write_to(w, traces, &schema, row_group_rows.max(1), &name)
    })
}

/// Which optional columns a file has.
#[derive(Debug, Clone, Copy)]
struct Layout {
    episode: bool,
    positions: bool,
    poses: bool,
    strategy: bool,
    map: bool,
    behaviour: bool,
}

fn parquet_error(file: &str) -> impl Fn(ParquetError) -> Error + '_ {
    move |e| Error::in_file(file, format!("Parquet: {e}"))
}

fn column(name: &str, physical: Physical, optional: bool) -> Arc<Type> {
    let mut b = Type::primitive_type_builder(name, physical).with_repetition(if optional {
        Repetition::OPTIONAL
    } else {
        Repetition::REQUIRED
    });
    if physical == Physical::BYTE_ARRAY {
        b = b.with_logical_type(Some(LogicalType::String));
    }
    Arc::new(b.build().expect("a primitive column of a valid type"))
}

fn write_to(
    w: &mut dyn Write,
    traces: &[Trace],
    schema: &Arc<Schema>,
    row_group_rows: usize,
    file: &str,
) -> Result<()> {
    let pq = parquet_error(file);
    let layout = Layout {
        episode: traces.iter().any(|t| t.meta.episode.is_some()),
        positions: traces.iter().any(|t| t.positions.is_some()),
        poses: writes_poses(traces),
        strategy: traces.iter().any(|t| t.meta.strategy.is_some()),
        map: traces.iter().any(|t| t.meta.map.is_some()),
        behaviour: traces.iter().any(|t| !t.meta.behaviour.is_empty()),
    };
    let mut fields = vec![column("step", Physical::INT64, false)];
    if layout.episode {
        fields.push(column("episode", Physical::BYTE_ARRAY, true));
    }
    for f in schema.features() {
        fields.push(column(&f.name, Physical::INT32, false));
    }
    fields.push(column("action", Physical::INT32, false));
    if layout.positions {
        fields.push(column("row", Physical::INT32, true));
        fields.push(column("col", Physical::INT32, true));
    }
    if layout.poses {
        fields.push(column("x", Physical::DOUBLE, true));
        fields.push(column("y", Physical::DOUBLE, true));
        fields.push(column("heading", Physical::INT32, true));
    }
    if layout.strategy {
        fields.push(column("strategy", Physical::BYTE_ARRAY, true));
    }
    if layout.map {
        fields.push(column("map", Physical::BYTE_ARRAY, true));
    }
    if layout.behaviour {
        // Set on the first row of each span only, null on the rows that continue it.
        fields.push(column("behaviour", Physical::BYTE_ARRAY, true));
    }
    let message = Type::group_type_builder("lfo_trace")
        .with_fields(fields)
        .build()
        .map_err(&pq)?;

    let labels = |get: fn(&TraceMeta) -> &Option<String>| -> Vec<&str> {
        let set: BTreeSet<&str> = traces
            .iter()
            .filter_map(|t| get(&t.meta).as_deref())
            .collect();
        set.into_iter().collect()
    };
    let rows: usize = traces.iter().map(Trace::len).sum();
    let mut metadata = vec![
        KeyValue::new(SCHEMA_KEY.to_owned(), schema.to_toml()),
        KeyValue::new(
            LABELS_KEY.to_owned(),
            serde_json::json!({
                "traces": traces.iter().filter(|t| !t.is_empty()).count(),
                "rows": rows,
                "strategies": labels(|m| &m.strategy),
                "maps": labels(|m| &m.map),
            })
            .to_string(),
        ),
    ];
    if let Some(sensor) = Sensor::of_schema(schema) {
        metadata.push(KeyValue::new(
            SENSOR_KEY.to_owned(),
            sensor.name().to_owned(),
        ));
    }
    // Steps count up by one: delta encoding stores them in a few bits a row. Every other column
    // is a small code or a sparse label, which dictionary and run-length encoding suit, but for a
    // pose's coordinates, whose dictionary falls back to plain values once it is full. Statistics
    // would only help a query engine skip row groups, which no trace reader does. A page ends at
    // the crate's 1 MB only, not also at its 20,000 rows: a reader pays a header, a read and a
    // decoder reset per page, and a group's column of small codes fits in one page of some 100 KB.
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_statistics_enabled(EnabledStatistics::None)
        .set_column_dictionary_enabled(ColumnPath::from("step"), false)
        .set_column_encoding(ColumnPath::from("step"), Encoding::DELTA_BINARY_PACKED)
        .set_data_page_row_count_limit(ROW_GROUP_ROWS)
        .set_key_value_metadata(Some(metadata))
        .set_created_by(format!("lfo {}", env!("CARGO_PKG_VERSION")))
        .build();
    let mut writer =
        SerializedFileWriter::new(Vec::new(), Arc::new(message), Arc::new(props)).map_err(&pq)?;
    let io = |e: std::io::Error| Error::io(Path::new(file), e);

    let mut chunk = Chunk::new(schema, layout);
    let mut segments: Vec<(usize, usize, usize)> = Vec::new();
    let mut in_chunk = 0;
    let flat = traces.iter().enumerate().filter(|(_, t)| !t.is_empty());
    for (i, t) in flat {
        let mut start = 0;
        while start < t.len() {
            let end = t.len().min(start + row_group_rows - in_chunk);
            segments.push((i, start, end));
            in_chunk += end - start;
            start = end;
            if in_chunk == row_group_rows {
                chunk.fill(traces, &segments);
                chunk.write(&mut writer).map_err(&pq)?;
                // The group's bytes go to the file now: the buffer holds at most one group.
                writer.flush().map_err(io)?;
                w.write_all(&std::mem::take(writer.inner_mut()))
                    .map_err(io)?;
                segments.clear();
                in_chunk = 0;
            }
        }
    }
    if in_chunk > 0 {
        chunk.fill(traces, &segments);
        chunk.write(&mut writer).map_err(&pq)?;
    }
    let rest = writer.into_inner().map_err(&pq)?;
    w.write_all(&rest).map_err(io)
}

/// The columns of one row group being written.
struct Chunk {
    layout: Layout,
    /// `(divisor, cardinality)` of each feature: its code is `x / divisor % cardinality`.
    radix: Vec<(u32, u32)>,
    step: Vec<i64>,
    features: Vec<Vec<i32>>,
    action: Vec<i32>,
    position_defs: Vec<i16>,
    rows: Vec<i32>,
    cols: Vec<i32>,
    /// Definition levels of `x`, `y` and `heading`, and their values.
    pose_defs: Vec<i16>,
    xs: Vec<f64>,
    ys: Vec<f64>,
    headings: Vec<i32>,
    /// Definition levels and values of `episode`, `strategy`, `map`.
    labels: [(Vec<i16>, Vec<ByteArray>); 3],
    /// Definition levels and values of `behaviour`.
    behaviour: (Vec<i16>, Vec<ByteArray>),
}

/// Divisor and cardinality of each feature in the mixed radix code (first feature most significant).
fn radix(schema: &Schema) -> Vec<(u32, u32)> {
    let mut divisor = 1u32;
    let mut out: Vec<(u32, u32)> = schema
        .features()
        .iter()
        .rev()
        .map(|f| {
            let card = f.values.len() as u32;
            let r = (divisor, card);
            // The product of all cardinalities is |X| < 2^32, so only the last one may not fit.
            divisor = divisor.saturating_mul(card);
            r
        })
        .collect();
    out.reverse();
    out
}

impl Chunk {
    fn new(schema: &Schema, layout: Layout) -> Chunk {
        Chunk {
            layout,
            radix: radix(schema),
            step: Vec::new(),
            features: vec![Vec::new(); schema.features().len()],
            action: Vec::new(),
            position_defs: Vec::new(),
            rows: Vec::new(),
            cols: Vec::new(),
            pose_defs: Vec::new(),
            xs: Vec::new(),
            ys: Vec::new(),
            headings: Vec::new(),
            labels: Default::default(),
            behaviour: Default::default(),
        }
    }

    /// The rows `start..end` of trace `i`, for each `(i, start, end)` of `segments`.
    fn fill(&mut self, traces: &[Trace], segments: &[(usize, usize, usize)]) {
        self.step.clear();
        self.features.iter_mut().for_each(Vec::clear);
        self.action.clear();
        self.position_defs.clear();
        self.rows.clear();
        self.cols.clear();
        self.pose_defs.clear();
        self.xs.clear();
        self.ys.clear();
        self.headings.clear();
        for (defs, values) in self.labels.iter_mut().chain([&mut self.behaviour]) {
            defs.clear();
            values.clear();
        }
        for &(i, start, end) in segments {
            let t = &traces[i];
            let obs = &t.observations[start..end];
            self.step.extend((start..end).map(|s| s as i64));
            for (column, &(divisor, card)) in self.features.iter_mut().zip(&self.radix) {
                column.extend(
                    obs.iter()
                        .map(|o| (o.perception.code() / divisor % card) as i32),
                );
            }
            self.action
                .extend(obs.iter().map(|o| i32::from(o.action.code())));
            if self.layout.positions {
                match &t.positions {
                    Some(ps) => {
                        let ps = &ps[start..end];
                        self.position_defs.extend(std::iter::repeat_n(1, ps.len()));
                        self.rows.extend(ps.iter().map(|p| p.row as i32));
                        self.cols.extend(ps.iter().map(|p| p.col as i32));
                    }
                    None => self.position_defs.extend(std::iter::repeat_n(0, obs.len())),
                }
            }
            if self.layout.poses {
                match &t.poses {
                    Some(qs) => {
                        let qs = &qs[start..end];
                        self.pose_defs.extend(std::iter::repeat_n(1, qs.len()));
                        self.xs.extend(qs.iter().map(|q| q.x));
                        self.ys.extend(qs.iter().map(|q| q.y));
                        self.headings
                            .extend(qs.iter().map(|q| i32::from(q.heading.degrees())));
                    }
                    None => self.pose_defs.extend(std::iter::repeat_n(0, obs.len())),
                }
            }
            let meta = [&t.meta.episode, &t.meta.strategy, &t.meta.map];
            for ((defs, values), label) in self.labels.iter_mut().zip(meta) {
                let first = match label {
                    Some(v) if start == 0 => {
                        values.push(ByteArray::from(v.as_str()));
                        1
                    }
                    _ => 0,
                };
                defs.push(first);
                defs.extend(std::iter::repeat_n(0, end - start - 1));
            }
            if self.layout.behaviour {
                let (defs, values) = &mut self.behaviour;
                let spans = &t.meta.behaviour;
                let mut next = spans.partition_point(|s| s.start < start);
                for step in start..end {
                    if next < spans.len() && spans[next].start == step {
                        values.push(ByteArray::from(spans[next].label.as_str()));
                        defs.push(1);
                        next += 1;
                    } else {
                        defs.push(0);
                    }
                }
            }
        }
    }

    fn write<W: Write + Send>(
        &self,
        writer: &mut SerializedFileWriter<W>,
    ) -> std::result::Result<(), ParquetError> {
        let mut group = writer.next_row_group()?;
        let mut c = next_column(&mut group)?;
        c.typed::<Int64Type>().write_batch(&self.step, None, None)?;
        c.close()?;
        let [episode, strategy, map] = &self.labels;
        if self.layout.episode {
            write_labels(&mut group, episode)?;
        }
        for values in self.features.iter().chain([&self.action]) {
            let mut c = next_column(&mut group)?;
            c.typed::<Int32Type>().write_batch(values, None, None)?;
            c.close()?;
        }
        if self.layout.positions {
            for values in [&self.rows, &self.cols] {
                let mut c = next_column(&mut group)?;
                c.typed::<Int32Type>()
                    .write_batch(values, Some(&self.position_defs), None)?;
                c.close()?;
            }
        }
        if self.layout.poses {
            for values in [&self.xs, &self.ys] {
                let mut c = next_column(&mut group)?;
                c.typed::<DoubleType>()
                    .write_batch(values, Some(&self.pose_defs), None)?;
                c.close()?;
            }
            let mut c = next_column(&mut group)?;
            c.typed::<Int32Type>()
                .write_batch(&self.headings, Some(&self.pose_defs), None)?;
            c.close()?;
        }
        if self.layout.strategy {
            write_labels(&mut group, strategy)?;
        }
        if self.layout.map {
            write_labels(&mut group, map)?;
        }
        if self.layout.behaviour {
            write_labels(&mut group, &self.behaviour)?;
        }
        group.close()?;
        Ok(())
    }
}

fn next_column<'g, W: Write + Send>(
    group: &'g mut SerializedRowGroupWriter<'_, W>,
) -> std::result::Result<SerializedColumnWriter<'g>, ParquetError> {
    group
        .next_column()?
        .ok_or_else(|| ParquetError::General("more columns written than declared".into()))
}

fn write_labels<W: Write + Send>(
    group: &mut SerializedRowGroupWriter<'_, W>,
    (defs, values): &(Vec<i16>, Vec<ByteArray>),
) -> std::result::Result<(), ParquetError> {
    let mut c = next_column(group)?;
    c.typed::<ByteArrayType>()
        .write_batch(values, Some(defs), None)?;
    c.close()
}

/// Where each column sits in the file's schema.
#[derive(Debug, Clone)]
struct Columns {
    step: usize,
    episode: Option<usize>,
    features: Vec<usize>,
    action: usize,
    position: Option<[usize; 2]>,
    /// `x`, `y`, `heading`.
    pose: Option<[usize; 3]>,
    strategy: Option<usize>,
    map: Option<usize>,
    behaviour: Option<usize>,
}

/// One batch of rows, decoded.
#[derive(Default)]
struct Batch {
    step: Vec<i64>,
    /// The perception code of each row, built feature by feature.
    perception: Vec<u32>,
    feature: Vec<i32>,
    action: Vec<i32>,
    row_defs: Vec<i16>,
    rows: Vec<i32>,
    col_defs: Vec<i16>,
    cols: Vec<i32>,
    /// Definition levels of `x`, `y`, `heading`, and their values.
    pose_defs: [Vec<i16>; 3],
    xs: Vec<f64>,
    ys: Vec<f64>,
    headings: Vec<i32>,
    /// Definition levels and values of `episode`, `strategy`, `map`.
    labels: [(Vec<i16>, Vec<ByteArray>); 3],
    /// Definition levels and values of `behaviour`.
    behaviour: (Vec<i16>, Vec<ByteArray>),
}

/// The column readers of the row group being read.
struct GroupReaders {
    step: ColumnReader,
    episode: Option<ColumnReader>,
    features: Vec<ColumnReader>,
    action: ColumnReader,
    position: Option<[ColumnReader; 2]>,
    pose: Option<[ColumnReader; 3]>,
    strategy: Option<ColumnReader>,
    map: Option<ColumnReader>,
    behaviour: Option<ColumnReader>,
    /// Rows of the group not read yet.
    left: usize,
}

/// The trace being read, until its last row.
struct Open {
    observations: Vec<Observation>,
    positions: Option<Vec<Pos>>,
    poses: Option<Vec<Pose>>,
    meta: TraceMeta,
    /// The file row (1-based) of its first row.
    first_row: u64,
}

/// Streams the traces of a Parquet trace file, decoding [`BATCH_ROWS`] rows at a time: the memory
/// is that of one batch and of the longest trace, whatever the file's size.
pub struct ParquetTraceReader {
    file: String,
    reader: SerializedFileReader<File>,
    schema: Arc<Schema>,
    columns: Columns,
    /// `|Y|`, and each feature's cardinality.
    actions: u32,
    cards: Vec<u32>,
    batch_rows: usize,
    next_group: usize,
    group: Option<GroupReaders>,
    batch: Batch,
    /// File rows (1-based) read before the current batch.
    rows_before: u64,
    open: Option<Open>,
    /// Rows of the last trace finished, which a new trace reserves: a file's traces are mostly of
    /// one length (a recording runs a set number of steps), and a trace that grew by doubling
    /// instead would copy its rows so far at each step (a tenth of the time a file of long traces
    /// takes to read).
    last_rows: usize,
    ready: VecDeque<Trace>,
    done: bool,
}

impl ParquetTraceReader {
    /// Opens a Parquet trace file and checks its schema and columns.
    pub fn open(path: &Path) -> Result<ParquetTraceReader> {
        let file = path.display().to_string();
        let handle = fsio::open(path)?;
        let mut head = [0u8; 4];
        let is_pq = (&handle).read_exact(&mut head).is_ok() && &head == MAGIC;
        if !is_pq {
            return Err(Error::in_file(
                &file,
                format!("not a Parquet file (it does not start with PAR1): {EXPECTED}"),
            ));
        }
        let reader = guarded(&file, || SerializedFileReader::new(handle))?.map_err(|e| {
            Error::in_file(
                &file,
                format!("not a readable Parquet file ({e}): truncated or corrupt? {EXPECTED}"),
            )
        })?;
        check_chunks(&reader, &file)?;
        let fm = reader.metadata().file_metadata();
        let meta = |key: &str| {
            fm.key_value_metadata()
                .and_then(|kv| kv.iter().find(|k| k.key == key))
                .and_then(|k| k.value.clone())
        };
        let Some(toml) = meta(SCHEMA_KEY) else {
            return Err(Error::in_file(
                &file,
                format!(
                    "no '{SCHEMA_KEY}' key in the file's metadata, so the schema of its traces is \
                     unknown: {EXPECTED}"
                ),
            ));
        };
        let parsed = Schema::from_toml(&toml, &format!("{file} (metadata '{SCHEMA_KEY}')"))?;
        if let Some(sensor) = meta(SENSOR_KEY) {
            let named: Sensor = sensor
                .parse()
                .map_err(|e| Error::in_file(&file, format!("metadata '{SENSOR_KEY}': {e}")))?;
            if let Some(d) = named.schema().difference(&parsed) {
                return Err(Error::in_file(
                    &file,
                    format!(
                        "metadata '{SENSOR_KEY}' names sensor '{named}' but '{SCHEMA_KEY}' is \
                         another schema: {d}"
                    ),
                ));
            }
        }
        let schema = if parsed.is_bits4() {
            bits4_schema()
        } else {
            Arc::new(parsed)
        };
        let columns = find_columns(&reader, &schema, &file)?;
        Ok(ParquetTraceReader {
            file,
            cards: schema
                .features()
                .iter()
                .map(|f| f.values.len() as u32)
                .collect(),
            actions: schema.action_count() as u32,
            schema,
            reader,
            columns,
            batch_rows: BATCH_ROWS,
            next_group: 0,
            group: None,
            batch: Batch::default(),
            rows_before: 0,
            open: None,
            last_rows: 0,
            ready: VecDeque::new(),
            done: false,
        })
    }

    /// The same reader decoding `rows` rows at a time (at least 1).
    pub fn with_batch_rows(mut self, rows: usize) -> Self {
        self.batch_rows = rows.max(1);
        self
    }

    /// The schema of the file's traces (every trace read shares this `Arc`).
    pub fn schema(&self) -> &Arc<Schema> {
        &self.schema
    }

    /// Whether the file has position columns.
    pub fn has_positions(&self) -> bool {
        self.columns.position.is_some()
    }

    /// Whether the file has pose columns.
    pub fn has_poses(&self) -> bool {
        self.columns.pose.is_some()
    }

    /// The file's name, as errors give it.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The largest number of rows any decoding buffer holds (never more than the batch size): what
    /// the reader keeps of the file besides the trace being read.
    pub fn buffered_rows(&self) -> usize {
        let b = &self.batch;
        [
            b.step.capacity(),
            b.perception.capacity(),
            b.feature.capacity(),
            b.action.capacity(),
            b.row_defs.capacity(),
            b.col_defs.capacity(),
            b.pose_defs[0].capacity(),
            b.pose_defs[1].capacity(),
            b.pose_defs[2].capacity(),
            b.labels[0].0.capacity(),
            b.labels[1].0.capacity(),
            b.labels[2].0.capacity(),
        ]
        .into_iter()
        .max()
        .unwrap_or(0)
    }

    /// Opens the column readers of the next row group; false when there is none.
    fn open_group(&mut self) -> Result<bool> {
        if self.next_group >= self.reader.num_row_groups() {
            return Ok(false);
        }
        let i = self.next_group;
        self.next_group += 1;
        let group = self
            .reader
            .get_row_group(i)
            .map_err(parquet_error(&self.file))?;
        let left = usize::try_from(group.metadata().num_rows()).unwrap_or(0);
        let get = |c: usize| {
            group
                .get_column_reader(c)
                .map_err(|e| Error::in_file(&self.file, format!("row group {i}: Parquet: {e}")))
        };
        let opt = |c: Option<usize>| c.map(get).transpose();
        let c = &self.columns;
        self.group = Some(GroupReaders {
            step: get(c.step)?,
            episode: opt(c.episode)?,
            features: c.features.iter().map(|&f| get(f)).collect::<Result<_>>()?,
            action: get(c.action)?,
            position: match c.position {
                Some([r, k]) => Some([get(r)?, get(k)?]),
                None => None,
            },
            pose: match c.pose {
                Some([x, y, h]) => Some([get(x)?, get(y)?, get(h)?]),
                None => None,
            },
            strategy: opt(c.strategy)?,
            map: opt(c.map)?,
            behaviour: opt(c.behaviour)?,
            left,
        });
        Ok(true)
    }

    /// Decodes the next batch of rows into `self.batch`; the number of rows (0 at the file's end).
    fn read_batch(&mut self) -> Result<usize> {
        loop {
            if let Some(g) = &self.group
                && g.left > 0
            {
                break;
            }
            self.group = None;
            if !self.open_group()? {
                return Ok(0);
            }
        }
        let Some(g) = self.group.as_mut() else {
            return Ok(0);
        };
        let n = g.left.min(self.batch_rows);
        g.left -= n;
        let (file, b) = (&self.file, &mut self.batch);
        let short = |name: &str, got: usize| {
            Error::in_file(
                file,
                format!(
                    "column '{name}' ends early: {got} of {n} rows from row {} (truncated or \
                     corrupt file)",
                    self.rows_before + 1
                ),
            )
        };
        let pq = |name: &str| {
            let name = name.to_owned();
            move |e: ParquetError| Error::in_file(file, format!("column '{name}': Parquet: {e}"))
        };
        let got =
            read_values::<Int64Type>(&mut g.step, n, None, &mut b.step).map_err(pq("step"))?;
        if got != n {
            return Err(short("step", got));
        }
        let names = self.schema.features();
        b.perception.clear();
        b.perception.resize(n, 0);
        for ((reader, f), &card) in g.features.iter_mut().zip(names).zip(&self.cards) {
            let got =
                read_values::<Int32Type>(reader, n, None, &mut b.feature).map_err(pq(&f.name))?;
            if got != n {
                return Err(short(&f.name, got));
            }
            // Unsigned comparison: a negative code is out of range too.
            if let Some(i) = first_where(&b.feature, |_, v| v as u32 >= card) {
                return Err(Error::in_file(
                    file,
                    format!(
                        "row {}: column '{}' holds code {}: expected 0..{} (the codes of {})",
                        self.rows_before + 1 + i as u64,
                        f.name,
                        b.feature[i],
                        card - 1,
                        f.values.join(", ")
                    ),
                ));
            }
            for (x, &v) in b.perception.iter_mut().zip(&b.feature) {
                *x = *x * card + v as u32;
            }
        }
        let got = read_values::<Int32Type>(&mut g.action, n, None, &mut b.action)
            .map_err(pq("action"))?;
        if got != n {
            return Err(short("action", got));
        }
        if let Some(i) = first_where(&b.action, |_, v| v as u32 >= self.actions) {
            return Err(Error::in_file(
                file,
                format!(
                    "row {}: column 'action' holds code {}: expected 0..{} (the codes of {})",
                    self.rows_before + 1 + i as u64,
                    b.action[i],
                    self.actions - 1,
                    self.schema.action_names().join(", ")
                ),
            ));
        }
        if let Some([rows, cols]) = &mut g.position {
            for (name, reader, defs, values) in [
                ("row", rows, &mut b.row_defs, &mut b.rows),
                ("col", cols, &mut b.col_defs, &mut b.cols),
            ] {
                let got =
                    read_values::<Int32Type>(reader, n, Some(defs), values).map_err(pq(name))?;
                if got != n {
                    return Err(short(name, got));
                }
            }
        }
        if let Some([x, y, heading]) = &mut g.pose {
            let [x_defs, y_defs, heading_defs] = &mut b.pose_defs;
            for (name, reader, defs, values) in
                [("x", x, x_defs, &mut b.xs), ("y", y, y_defs, &mut b.ys)]
            {
                let got =
                    read_values::<DoubleType>(reader, n, Some(defs), values).map_err(pq(name))?;
                if got != n {
                    return Err(short(name, got));
                }
            }
            let got = read_values::<Int32Type>(heading, n, Some(heading_defs), &mut b.headings)
                .map_err(pq("heading"))?;
            if got != n {
                return Err(short("heading", got));
            }
        }
        let [episode, strategy, map] = &mut b.labels;
        for (name, reader, slot) in [
            ("episode", &mut g.episode, episode),
            ("strategy", &mut g.strategy, strategy),
            ("map", &mut g.map, map),
        ] {
            slot.0.clear();
            slot.1.clear();
            if let Some(reader) = reader {
                let got = read_bytes(reader, n, slot).map_err(pq(name))?;
                if got != n {
                    return Err(short(name, got));
                }
            }
        }
        let slot = &mut b.behaviour;
        slot.0.clear();
        slot.1.clear();
        if let Some(reader) = &mut g.behaviour {
            let got = read_bytes(reader, n, slot).map_err(pq("behaviour"))?;
            if got != n {
                return Err(short("behaviour", got));
            }
        }
        Ok(n)
    }

    /// Splits the decoded batch of `n` rows into traces, a run of rows of one trace at a time: the
    /// checks of a run are tight loops over its columns and its observations one `extend`.
    fn split_batch(&mut self, n: usize) -> Result<()> {
        const LABELS: [&str; 3] = ["episode", "strategy", "map"];
        let file = &self.file;
        let b = &self.batch;
        let has_labels = [
            self.columns.episode.is_some(),
            self.columns.strategy.is_some(),
            self.columns.map.is_some(),
        ];
        let positioned = self.columns.position.is_some();
        let posed = self.columns.pose.is_some();
        let mut label_at = [0usize; 3];
        let mut behaviour_at = 0usize;
        let mut pos_at = 0usize;
        let mut pose_at = 0usize;
        let mut i = 0;
        while i < n {
            let row = self.rows_before + 1 + i as u64;
            let starts = b.step[i] == 0;
            if starts {
                if let Some(t) = self.open.take() {
                    self.ready
                        .push_back(finish(t, &self.schema, &mut self.last_rows));
                }
                let mut values: [Option<String>; 3] = Default::default();
                for k in 0..3 {
                    if has_labels[k] && b.labels[k].0[i] == 1 {
                        let v = &b.labels[k].1[label_at[k]];
                        label_at[k] += 1;
                        let text = std::str::from_utf8(v.data()).map_err(|_| {
                            Error::in_file(
                                file,
                                format!("row {row}: column '{}' is not UTF-8 text", LABELS[k]),
                            )
                        })?;
                        values[k] = Some(text.to_owned());
                    }
                }
                let [episode, strategy, map] = values;
                let rows = self.last_rows;
                self.open = Some(Open {
                    observations: Vec::with_capacity(rows),
                    positions: (positioned && b.row_defs[i] == 1).then(|| Vec::with_capacity(rows)),
                    poses: (posed && b.pose_defs[0][i] == 1).then(|| Vec::with_capacity(rows)),
                    meta: TraceMeta {
                        episode,
                        strategy,
                        map,
                        behaviour: Vec::new(),
                    },
                    first_row: row,
                });
            }
            let open = match self.open.as_mut() {
                Some(open) => open,
                None => {
                    return Err(Error::in_file(
                        file,
                        format!(
                            "row {row}: step {}: expected 0 (the first row of a trace)",
                            b.step[i]
                        ),
                    ));
                }
            };
            // The run: rows whose step is the previous one's + 1, up to the next trace's step 0.
            let base = open.observations.len() as i64 - i as i64;
            let end = i + first_where(&b.step[i..n], |k, step| step != base + (i + k) as i64)
                .unwrap_or(n - i);
            if end < n && b.step[end] != 0 {
                return Err(Error::in_file(
                    file,
                    format!(
                        "row {}: step {}: expected {} (the previous step + 1) or 0 (the first \
                         row of a trace)",
                        self.rows_before + 1 + end as u64,
                        b.step[end],
                        base + end as i64
                    ),
                ));
            }
            let rest = if starts { i + 1 } else { i };
            for k in (0..3).filter(|&k| has_labels[k]) {
                if let Some(at) = first_where(&b.labels[k].0[rest..end], |_, d| d != 0) {
                    return Err(Error::in_file(
                        file,
                        format!(
                            "row {}: column '{}' is set in the middle of a trace: a trace's \
                             labels are on its first row (step 0) only",
                            self.rows_before + 1 + (rest + at) as u64,
                            LABELS[k]
                        ),
                    ));
                }
            }
            if self.columns.behaviour.is_some() {
                for k in i..end {
                    if b.behaviour.0[k] == 0 {
                        continue;
                    }
                    let v = &b.behaviour.1[behaviour_at];
                    behaviour_at += 1;
                    let label = std::str::from_utf8(v.data()).map_err(|_| {
                        Error::in_file(
                            file,
                            format!(
                                "row {}: column 'behaviour' is not UTF-8 text",
                                self.rows_before + 1 + k as u64
                            ),
                        )
                    })?;
                    let spans = &mut open.meta.behaviour;
                    if spans.last().is_none_or(|s| s.label != label) {
                        let start = open.observations.len() + (k - i);
                        spans.push(super::Span {
                            start,
                            label: label.to_owned(),
                        });
                    }
                }
            }
            // Every action code is below the schema's count, at most `MAX_ACTIONS` (checked as the
            // batch was read): the mask changes no value, and lets the compiler drop the range
            // check `Action::new` makes of every row.
            let action = |y: i32| Action::new(y as u8 & (MAX_ACTIONS as u8 - 1));
            open.observations.extend(
                b.perception[i..end]
                    .iter()
                    .zip(&b.action[i..end])
                    .map(|(&x, &y)| Observation::new(Perception::new(x), action(y))),
            );
            if positioned {
                let defs = [&b.row_defs, &b.col_defs];
                if let Some(k) = first_unlike(&defs, i..end, open.positions.is_some()) {
                    return Err(Error::in_file(
                        file,
                        format!(
                            "row {}: row and col must both be set on every row of a trace with \
                             positions or null on every row of one without (trace from row {})",
                            self.rows_before + 1 + k as u64,
                            open.first_row
                        ),
                    ));
                }
                if let Some(ps) = &mut open.positions {
                    let len = end - i;
                    let (rows, cols) =
                        (&b.rows[pos_at..pos_at + len], &b.cols[pos_at..pos_at + len]);
                    let negative = |xs: &[i32]| first_where(xs, |_, v| v < 0);
                    if let Some(k) = negative(rows).into_iter().chain(negative(cols)).min() {
                        return Err(Error::in_file(
                            file,
                            format!(
                                "row {}: position ({}, {}) is negative: expected zero-based row \
                                 and column",
                                self.rows_before + 1 + (i + k) as u64,
                                rows[k],
                                cols[k]
                            ),
                        ));
                    }
                    ps.extend(
                        rows.iter()
                            .zip(cols)
                            .map(|(&r, &c)| Pos::new(r as u32, c as u32)),
                    );
                    pos_at += len;
                }
            }
            if posed {
                let defs = b.pose_defs.each_ref();
                if let Some(k) = first_unlike(&defs, i..end, open.poses.is_some()) {
                    return Err(Error::in_file(
                        file,
                        format!(
                            "row {}: x, y and heading must all be set on every row of a trace \
                             with poses or null on every row of one without (trace from row {})",
                            self.rows_before + 1 + k as u64,
                            open.first_row
                        ),
                    ));
                }
                if let Some(qs) = &mut open.poses {
                    let at = pose_at..pose_at + (end - i);
                    let (xs, ys, hs) = (&b.xs[at.clone()], &b.ys[at.clone()], &b.headings[at]);
                    for (k, ((&x, &y), &h)) in xs.iter().zip(ys).zip(hs).enumerate() {
                        let bad = |name: &str, value: String, expected: &str| {
                            Error::in_file(
                                file,
                                format!(
                                    "row {}: column '{name}' holds {value}: expected {expected}",
                                    self.rows_before + 1 + (i + k) as u64
                                ),
                            )
                        };
                        if let Some((name, v)) = [("x", x), ("y", y)]
                            .into_iter()
                            .find(|(_, v)| !v.is_finite())
                        {
                            return Err(bad(name, v.to_string(), EXPECTED_COORDINATE));
                        }
                        let heading = file_heading(i64::from(h))
                            .ok_or_else(|| bad("heading", h.to_string(), EXPECTED_HEADING))?;
                        qs.push(Pose::new(x, y, heading));
                    }
                    pose_at += xs.len();
                }
            }
            i = end;
        }
        self.rows_before += n as u64;
        Ok(())
    }

    fn advance(&mut self) -> Result<Option<Trace>> {
        loop {
            if let Some(t) = self.ready.pop_front() {
                return Ok(Some(t));
            }
            if self.done {
                return Ok(None);
            }
            let n = guarded(&self.file.clone(), || self.read_batch())??;
            if n == 0 {
                self.done = true;
                if let Some(t) = self.open.take() {
                    return Ok(Some(finish(t, &self.schema, &mut self.last_rows)));
                }
                return Ok(None);
            }
            self.split_batch(n)?;
        }
    }
}

impl Iterator for ParquetTraceReader {
    type Item = Result<Trace>;

    fn next(&mut self) -> Option<Result<Trace>> {
        let r = self.advance();
        if r.is_err() {
            // After an error the reader stops: the rows after it cannot be placed in a trace.
            self.done = true;
            self.ready.clear();
        }
        r.transpose()
    }
}

/// Runs a Parquet decoding step, turning a panic into an error naming the file. The Parquet crate
/// asserts on some corrupt pages and footers (a dictionary page missing, a bad offset) instead of
/// returning an error; a trace reader must refuse such a file, not abort the program. The panic
/// hook still prints the crate's message on standard error.
fn guarded<T>(file: &str, step: impl FnOnce() -> T) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(step)).map_err(|panic| {
        let why = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown cause".into());
        Error::in_file(
            file,
            format!("corrupt Parquet data (the decoder failed: {why}): {EXPECTED}"),
        )
    })
}

/// The first row of `rows` where a group of columns (`defs`, their definition levels) is not as a
/// trace needs: set on every row of a trace with their values (`set`), null on every row of one
/// without.
fn first_unlike(defs: &[&Vec<i16>], rows: std::ops::Range<usize>, set: bool) -> Option<usize> {
    let want = i16::from(set);
    defs.iter()
        .filter_map(|d| first_where(&d[rows.clone()], |_, level| level != want))
        .min()
        .map(|k| rows.start + k)
}

/// The index of the first of `values` for which `bad(index, value)` holds. Every row of a batch is
/// checked this way, so the scan goes a block at a time without stopping inside one: such a loop
/// the compiler turns into vector instructions, which it does not for a loop that stops at the first
/// match (as [`Iterator::position`] does), and the checks of a row then cost a fraction of a
/// nanosecond.
fn first_where<T: Copy>(values: &[T], bad: impl Fn(usize, T) -> bool) -> Option<usize> {
    const BLOCK: usize = 64;
    values.chunks(BLOCK).enumerate().find_map(|(b, block)| {
        let start = b * BLOCK;
        let any = block
            .iter()
            .enumerate()
            .fold(false, |any, (k, &v)| any | bad(start + k, v));
        if !any {
            return None;
        }
        let k = block
            .iter()
            .enumerate()
            .position(|(k, &v)| bad(start + k, v))?;
        Some(start + k)
    })
}

/// The trace `t` read to its last row; its length becomes `last_rows`.
fn finish(t: Open, schema: &Arc<Schema>, last_rows: &mut usize) -> Trace {
    *last_rows = t.observations.len();
    let mut trace = Trace {
        observations: t.observations,
        positions: t.positions,
        poses: t.poses,
        meta: t.meta,
        schema: schema.clone(),
    };
    // A trace shorter than the one before it gives back the rest of its reservation.
    trace.shrink_to_fit();
    trace
}

/// Refuses column chunks that lie outside the file: the Parquet crate asserts on them (a panic)
/// where a corrupt footer points before the file's start.
fn check_chunks(reader: &SerializedFileReader<File>, file: &str) -> Result<()> {
    for (g, group) in reader.metadata().row_groups().iter().enumerate() {
        if group.num_rows() < 0 {
            return Err(Error::in_file(
                file,
                format!("row group {g} has {} rows: corrupt file", group.num_rows()),
            ));
        }
        for c in group.columns() {
            let start = c.dictionary_page_offset().unwrap_or(c.data_page_offset());
            if start < 0 || c.compressed_size() < 0 {
                return Err(Error::in_file(
                    file,
                    format!(
                        "row group {g}, column '{}': chunk at byte {start} of {} bytes: corrupt \
                         file",
                        c.column_path(),
                        c.compressed_size()
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn find_columns(
    reader: &SerializedFileReader<File>,
    schema: &Schema,
    file: &str,
) -> Result<Columns> {
    let descr = reader.metadata().file_metadata().schema_descr();
    let find = |name: &str, physical: Physical, required: bool| -> Result<Option<usize>> {
        let Some(i) = (0..descr.num_columns()).find(|&i| descr.column(i).path().string() == name)
        else {
            return Ok(None);
        };
        let c = descr.column(i);
        if c.physical_type() != physical || c.max_rep_level() != 0 {
            return Err(Error::in_file(
                file,
                format!(
                    "column '{name}' is {}{}: expected {physical}",
                    c.physical_type(),
                    if c.max_rep_level() != 0 {
                        " (repeated)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        if required && c.max_def_level() != 0 {
            return Err(Error::in_file(
                file,
                format!("column '{name}' is optional: expected a value on every row"),
            ));
        }
        Ok(Some(i))
    };
    let need = |name: &str, physical: Physical| -> Result<usize> {
        find(name, physical, true)?.ok_or_else(|| {
            Error::in_file(
                file,
                format!(
                    "no column '{name}' (schema '{}'): {EXPECTED}",
                    schema.name()
                ),
            )
        })
    };
    let features = schema
        .features()
        .iter()
        .map(|f| need(&f.name, Physical::INT32))
        .collect::<Result<_>>()?;
    let in_file = |message: String| Error::in_file(file, message);
    let position = POSITION_COLUMNS
        .all_or_none([
            find("row", Physical::INT32, false)?,
            find("col", Physical::INT32, false)?,
        ])
        .map_err(in_file)?;
    let pose = POSE_COLUMNS
        .all_or_none([
            find("x", Physical::DOUBLE, false)?,
            find("y", Physical::DOUBLE, false)?,
            find("heading", Physical::INT32, false)?,
        ])
        .map_err(in_file)?;
    Ok(Columns {
        step: need("step", Physical::INT64)?,
        episode: find("episode", Physical::BYTE_ARRAY, false)?,
        features,
        action: need("action", Physical::INT32)?,
        position,
        pose,
        strategy: find("strategy", Physical::BYTE_ARRAY, false)?,
        map: find("map", Physical::BYTE_ARRAY, false)?,
        behaviour: find("behaviour", Physical::BYTE_ARRAY, false)?,
    })
}

fn wrong_type() -> ParquetError {
    ParquetError::General("the column's type changed between row groups".into())
}

/// A Parquet type a trace column is stored as: its reader inside a [`ColumnReader`].
trait Stored: DataType + Sized {
    fn reader(column: &mut ColumnReader) -> Option<&mut ColumnReaderImpl<Self>>;
}

macro_rules! stored {
    ($($type:ty => $variant:ident),*) => {$(
        impl Stored for $type {
            fn reader(column: &mut ColumnReader) -> Option<&mut ColumnReaderImpl<Self>> {
                match column {
                    ColumnReader::$variant(r) => Some(r),
                    _ => None,
                }
            }
        }
    )*};
}

stored!(
    Int32Type => Int32ColumnReader,
    Int64Type => Int64ColumnReader,
    DoubleType => DoubleColumnReader,
    ByteArrayType => ByteArrayColumnReader
);

/// Reads `n` rows of a column of type `T` into `out` (cleared), with its definition levels into
/// `defs` when given (a column read as optional: a null row has no value in `out`); the rows read.
fn read_values<T: Stored>(
    reader: &mut ColumnReader,
    n: usize,
    defs: Option<&mut Vec<i16>>,
    out: &mut Vec<T::T>,
) -> std::result::Result<usize, ParquetError> {
    let r = T::reader(reader).ok_or_else(wrong_type)?;
    out.clear();
    let (records, _, _) = match defs {
        Some(d) => {
            d.clear();
            let read = r.read_records(n, Some(d), None, out)?;
            // A required column has no definition levels to read: every one of its rows is set.
            d.resize(read.0, 1);
            read
        }
        None => r.read_records(n, None, None, out)?,
    };
    Ok(records)
}

/// Reads `n` rows of an optional string column into `(defs, values)` (cleared); the rows read.
fn read_bytes(
    reader: &mut ColumnReader,
    n: usize,
    (defs, values): &mut (Vec<i16>, Vec<ByteArray>),
) -> std::result::Result<usize, ParquetError> {
    read_values::<ByteArrayType>(reader, n, Some(defs), values)
}

#[cfg(test)]
mod tests;
