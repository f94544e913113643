use super::*;
use crate::agents::StrategyKind;
use crate::trace::{Sensing, record_sensing};
use crate::world::{Feature, training_maps};
use parquet::file::properties::WriterProperties;
use parquet::schema::parser::parse_message_type;
use proptest::prelude::*;

/// Traces of every strategy on two training maps, recorded by `sensor`, labelled as a training set.
fn recorded(sensor: Sensor, steps: usize) -> Vec<Trace> {
    let maps = training_maps();
    let mut out = Vec::new();
    for (m, map) in maps.iter().take(2).enumerate() {
        for (k, &kind) in StrategyKind::all().iter().enumerate() {
            let sensing = Sensing {
                acts_on: Sensor::Bits4,
                records: sensor,
            };
            let t =
                record_sensing(map, &mut kind.build(0), sensing, None, steps, m as u64).unwrap();
            let episode = format!("{m}-{k}");
            out.push(t.labelled(Some(kind.name()), Some(map.name()), Some(&episode)));
        }
    }
    out
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn every_built_in_sensor_round_trips() {
    let dir = tmp();
    for sensor in Sensor::ALL {
        let traces = recorded(sensor, 700);
        let path = dir.path().join(format!("{sensor}.parquet"));
        write_traces(&path, &traces).unwrap();
        assert!(is_parquet(&path));
        let back = read_traces(&path).unwrap();
        assert_eq!(back, traces, "{sensor}");
        // One schema for the whole file, and the thesis's is the shared copy.
        assert!(back.iter().all(|t| Arc::ptr_eq(&t.schema, &back[0].schema)));
        assert_eq!(
            Arc::ptr_eq(&back[0].schema, &bits4_schema()),
            sensor == Sensor::Bits4
        );
    }
}

#[test]
fn the_metadata_names_the_schema_sensor_and_labels() {
    let dir = tmp();
    let path = dir.path().join("t.parquet");
    let traces = recorded(Sensor::Range3, 50);
    write_traces(&path, &traces).unwrap();
    let reader = SerializedFileReader::new(File::open(&path).unwrap()).unwrap();
    let kv = reader
        .metadata()
        .file_metadata()
        .key_value_metadata()
        .unwrap();
    let get = |k: &str| {
        kv.iter()
            .find(|e| e.key == k)
            .unwrap()
            .value
            .clone()
            .unwrap()
    };
    assert_eq!(
        Schema::from_toml(&get(SCHEMA_KEY), "m").unwrap(),
        Sensor::Range3.schema()
    );
    assert_eq!(get(SENSOR_KEY), "range3");
    let labels: serde_json::Value = serde_json::from_str(&get(LABELS_KEY)).unwrap();
    assert_eq!(labels["traces"], traces.len());
    assert_eq!(labels["rows"], 50 * traces.len());
    let mut names: Vec<&str> = StrategyKind::all().iter().map(|k| k.name()).collect();
    names.sort();
    assert_eq!(labels["strategies"], serde_json::json!(names));
    assert_eq!(labels["maps"].as_array().unwrap().len(), 2);
}

fn foreign_schema() -> Arc<Schema> {
    Arc::new(
        Schema::new(
            "robot",
            vec![
                Feature::new("bump", &["no", "yes"]),
                Feature::new("dist", &["near", "mid", "far"]),
            ],
            vec!["fwd".into(), "turn_l".into(), "turn_r".into()],
        )
        .unwrap(),
    )
}

/// Every value of one int32 column of a file, read with the plain Parquet API.
fn raw_i32(path: &Path, name: &str) -> Vec<i32> {
    let reader = SerializedFileReader::new(File::open(path).unwrap()).unwrap();
    let descr = reader.metadata().file_metadata().schema_descr_ptr();
    let c = (0..descr.num_columns())
        .find(|&i| descr.column(i).name() == name)
        .unwrap();
    let mut out = Vec::new();
    for g in 0..reader.num_row_groups() {
        let mut col = reader
            .get_row_group(g)
            .unwrap()
            .get_column_reader(c)
            .unwrap();
        let mut values = Vec::new();
        let mut defs = Vec::new();
        read_values::<Int32Type>(&mut col, usize::MAX, Some(&mut defs), &mut values).unwrap();
        out.extend(values);
    }
    out
}

#[test]
fn features_are_stored_as_their_value_codes() {
    // Perception codes of (bump, dist), first feature most significant: x = 3 * bump + dist.
    let schema = foreign_schema();
    let obs = [(5, 0), (0, 2), (3, 1), (2, 0)]
        .map(|(x, y)| Observation::new(Perception::new(x), Action::new(y)));
    let t = Trace {
        observations: obs.to_vec(),
        positions: None,
        poses: None,
        meta: TraceMeta::default(),
        schema: schema.clone(),
    };
    let dir = tmp();
    let path = dir.path().join("t.parquet");
    write_traces(&path, std::slice::from_ref(&t)).unwrap();
    assert_eq!(raw_i32(&path, "bump"), [1, 0, 1, 0]);
    assert_eq!(raw_i32(&path, "dist"), [2, 0, 0, 2]);
    assert_eq!(raw_i32(&path, "action"), [0, 2, 1, 0]);
    let back = read_traces(&path).unwrap();
    assert_eq!(back, [t]);
    assert_eq!(back[0].poses, None);
    // No label, no position and no pose: those columns are left out.
    let reader = ParquetTraceReader::open(&path).unwrap();
    assert!(!reader.has_positions());
    assert!(!reader.has_poses());
    assert_eq!(reader.columns.episode, None);
    assert_eq!(reader.columns.strategy, None);
}

#[test]
fn labels_sit_on_the_first_row_of_each_trace() {
    let dir = tmp();
    let path = dir.path().join("t.parquet");
    let traces = recorded(Sensor::Bits4, 4);
    write_traces_grouped(&path, &traces[..2], 3).unwrap();
    let reader = SerializedFileReader::new(File::open(&path).unwrap()).unwrap();
    let descr = reader.metadata().file_metadata().schema_descr_ptr();
    let c = (0..descr.num_columns())
        .find(|&i| descr.column(i).name() == "strategy")
        .unwrap();
    let mut defs_all = Vec::new();
    for g in 0..reader.num_row_groups() {
        let mut col = reader
            .get_row_group(g)
            .unwrap()
            .get_column_reader(c)
            .unwrap();
        let mut slot = (Vec::new(), Vec::new());
        read_bytes(&mut col, usize::MAX, &mut slot).unwrap();
        defs_all.extend(slot.0);
    }
    assert_eq!(reader.num_row_groups(), 3);
    assert_eq!(defs_all, [1, 0, 0, 0, 1, 0, 0, 0]);
}

#[test]
fn traces_across_row_groups_and_batches_round_trip() {
    let dir = tmp();
    let mut traces = recorded(Sensor::Ring8, 37);
    // A trace without positions or labels among the others, and an empty one (which has no rows).
    traces[3].positions = None;
    traces[3].meta = TraceMeta::default();
    let mut with_empty = traces.clone();
    with_empty.insert(
        1,
        Trace {
            schema: traces[0].schema.clone(),
            ..Trace::default()
        },
    );
    for (group, batch) in [(1, 1), (7, 5), (5, 7), (37, 37), (1000, 3)] {
        let path = dir.path().join(format!("t{group}-{batch}.parquet"));
        write_traces_grouped(&path, &with_empty, group).unwrap();
        let reader = ParquetTraceReader::open(&path)
            .unwrap()
            .with_batch_rows(batch);
        let back: Vec<Trace> = reader.collect::<Result<_>>().unwrap();
        assert_eq!(back, traces, "row groups of {group}, batches of {batch}");
    }
}

#[test]
fn the_reader_holds_one_batch_not_the_file() {
    let dir = tmp();
    let path = dir.path().join("big.parquet");
    // 12 traces of 20 000 rows in row groups of 16 384 rows.
    let traces = recorded(Sensor::Bits4, 20_000);
    write_traces_grouped(&path, &traces, 1 << 14).unwrap();
    let rows: usize = traces.iter().map(Trace::len).sum();
    let mut reader = ParquetTraceReader::open(&path)
        .unwrap()
        .with_batch_rows(1000);
    assert!(reader.reader.num_row_groups() > 10);
    let mut read = 0;
    let mut largest = 0;
    while let Some(t) = reader.next() {
        read += t.unwrap().len();
        largest = largest.max(reader.buffered_rows());
    }
    assert_eq!(read, rows);
    assert!(largest > 0 && largest <= 1000, "{largest} rows buffered");
}

#[test]
fn a_file_that_is_not_parquet_is_named() {
    let dir = tmp();
    let path = dir.path().join("t.csv");
    std::fs::write(&path, "step,up,down,left,right,action\n0,0,0,0,0,up\n").unwrap();
    assert!(!is_parquet(&path));
    assert!(!is_parquet(&dir.path().join("missing")));
    let e = read_traces(&path).unwrap_err().to_string();
    assert!(
        e.contains("t.csv") && e.contains("not a Parquet file"),
        "{e}"
    );
}

/// Every prefix and a set of byte flips of a good file: each is read to the end or refused with
/// an error naming the file, never a panic.
#[test]
fn truncated_and_corrupted_files_are_errors_not_panics() {
    let dir = tmp();
    let good = dir.path().join("good.parquet");
    let mut traces = recorded(Sensor::Range3, 60);
    traces.truncate(4);
    write_traces_grouped(&good, &traces, 50).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let bad = dir.path().join("bad.parquet");
    let try_read = |data: &[u8]| {
        std::fs::write(&bad, data).unwrap();
        let outcome = std::panic::catch_unwind(|| {
            ParquetTraceReader::open(&bad)?.collect::<Result<Vec<_>>>()
        });
        match outcome {
            Err(_) => panic!("reading panicked"),
            Ok(Err(e)) => {
                let text = e.to_string();
                assert!(text.contains("bad.parquet"), "{text}");
                false
            }
            Ok(Ok(_)) => true,
        }
    };
    for cut in (0..bytes.len()).step_by(7) {
        assert!(
            !try_read(&bytes[..cut]),
            "a file cut at {cut} bytes was read"
        );
    }
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..400 {
        // A small xorshift: the corruptions are the same on every run.
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let mut data = bytes.clone();
        let at = (state % data.len() as u64) as usize;
        data[at] ^= (state >> 32) as u8 | 1;
        try_read(&data);
    }
}

/// A Parquet file of the given message type, rows of int columns, and metadata.
fn handmade(path: &Path, message: &str, columns: &[Vec<i64>], metadata: Vec<KeyValue>) {
    let columns: Vec<Values> = columns.iter().cloned().map(Values::Ints).collect();
    handmade_mixed(path, message, &columns, metadata);
}

/// The values of a column of [`handmade_mixed`].
enum Values {
    Ints(Vec<i64>),
    Floats(Vec<f64>),
    /// An optional int32 column: `None` is a null row.
    NullableInts(Vec<Option<i32>>),
    /// An optional string column.
    Texts(Vec<Option<&'static str>>),
}

/// [`handmade`] with double, optional int32 and string columns too.
fn handmade_mixed(path: &Path, message: &str, columns: &[Values], metadata: Vec<KeyValue>) {
    let schema = Arc::new(parse_message_type(message).unwrap());
    let props = Arc::new(
        WriterProperties::builder()
            .set_key_value_metadata(Some(metadata))
            .build(),
    );
    let mut w = SerializedFileWriter::new(File::create(path).unwrap(), schema, props).unwrap();
    let mut g = w.next_row_group().unwrap();
    for values in columns {
        let mut c = g.next_column().unwrap().unwrap();
        use parquet::column::writer::ColumnWriter;
        match (c.untyped(), values) {
            (ColumnWriter::Int64ColumnWriter(cw), Values::Ints(values)) => {
                cw.write_batch(values, None, None).unwrap();
            }
            (ColumnWriter::Int32ColumnWriter(cw), Values::Ints(values)) => {
                let v: Vec<i32> = values.iter().map(|&v| v as i32).collect();
                cw.write_batch(&v, None, None).unwrap();
            }
            (ColumnWriter::DoubleColumnWriter(cw), Values::Floats(values)) => {
                cw.write_batch(values, None, None).unwrap();
            }
            (ColumnWriter::Int32ColumnWriter(cw), Values::NullableInts(values)) => {
                let defs: Vec<i16> = values.iter().map(|v| i16::from(v.is_some())).collect();
                let set: Vec<i32> = values.iter().flatten().copied().collect();
                cw.write_batch(&set, Some(&defs), None).unwrap();
            }
            (ColumnWriter::ByteArrayColumnWriter(cw), Values::Texts(values)) => {
                let defs: Vec<i16> = values.iter().map(|v| i16::from(v.is_some())).collect();
                let set: Vec<ByteArray> = values.iter().flatten().map(|&v| v.into()).collect();
                cw.write_batch(&set, Some(&defs), None).unwrap();
            }
            _ => unreachable!("columns of the types the message declares"),
        }
        c.close().unwrap();
    }
    g.close().unwrap();
    w.close().unwrap();
}

fn schema_kv(schema: &Schema) -> Vec<KeyValue> {
    vec![KeyValue::new(SCHEMA_KEY.to_owned(), schema.to_toml())]
}

#[test]
fn bad_contents_are_clear_errors() {
    let dir = tmp();
    let path = dir.path().join("h.parquet");
    let schema = foreign_schema();
    let full = "message m { required int64 step; required int32 bump; required int32 dist; \
                required int32 action; }";
    let err = |message: &str, columns: &[Vec<i64>], kv: Vec<KeyValue>| {
        handmade(&path, message, columns, kv);
        match ParquetTraceReader::open(&path) {
            Err(e) => e.to_string(),
            Ok(r) => r.collect::<Result<Vec<_>>>().unwrap_err().to_string(),
        }
    };
    let good = || vec![vec![0, 1, 2], vec![0, 1, 0], vec![2, 1, 0], vec![0, 1, 2]];

    // The good file reads: one trace of three steps.
    handmade(&path, full, &good(), schema_kv(&schema));
    let t = read_traces(&path).unwrap();
    assert_eq!(t.len(), 1);
    assert_eq!(
        t[0].observations[0],
        Observation::new(Perception::new(2), Action::new(0))
    );

    let e = err(full, &good(), vec![]);
    assert!(
        e.contains("h.parquet") && e.contains("no 'lfo.schema'"),
        "{e}"
    );

    let e = err(
        "message m { required int64 step; required int32 bump; required int32 dist; }",
        &good()[..3],
        schema_kv(&schema),
    );
    assert!(e.contains("no column 'action'"), "{e}");

    let mut columns = good();
    columns[2][1] = 3;
    let e = err(full, &columns, schema_kv(&schema));
    assert!(
        e.contains("row 2") && e.contains("'dist' holds code 3") && e.contains("near, mid, far"),
        "{e}"
    );

    let mut columns = good();
    columns[3][2] = -1;
    let e = err(full, &columns, schema_kv(&schema));
    assert!(
        e.contains("row 3") && e.contains("'action' holds code -1"),
        "{e}"
    );

    let mut columns = good();
    columns[0][2] = 5;
    let e = err(full, &columns, schema_kv(&schema));
    assert!(e.contains("row 3: step 5: expected 2"), "{e}");

    let e = err(
        "message m { required int64 step; required int32 bump; required int64 dist; \
         required int32 action; }",
        &good(),
        schema_kv(&schema),
    );
    assert!(e.contains("column 'dist' is INT64: expected INT32"), "{e}");

    let mut kv = schema_kv(&schema);
    kv.push(KeyValue::new(SENSOR_KEY.to_owned(), "ring8".to_owned()));
    let e = err(full, &good(), kv);
    assert!(e.contains("names sensor 'ring8'"), "{e}");

    let e = err(
        full,
        &good(),
        vec![KeyValue::new(SCHEMA_KEY.to_owned(), "name = 3".to_owned())],
    );
    assert!(e.contains("h.parquet") && e.contains("lfo.schema"), "{e}");
}

#[test]
fn errors_deep_in_a_batch_name_their_row() {
    let dir = tmp();
    let path = dir.path().join("deep.parquet");
    // One trace of 200 rows with a label and positions: every check scans rows by blocks, so the
    // bad rows sit past the first block, on a block's first row, and in a later batch.
    let message = "message m { required int64 step; optional binary episode (UTF8); \
                   required int32 bump; required int32 dist; required int32 action; \
                   optional int32 row; optional int32 col; }";
    struct Rows {
        step: Vec<i64>,
        episode: Vec<Option<&'static str>>,
        bump: Vec<i64>,
        dist: Vec<i64>,
        action: Vec<i64>,
        row: Vec<Option<i32>>,
        col: Vec<Option<i32>>,
    }
    let good = || Rows {
        step: (0..200).collect(),
        episode: (0..200).map(|k| (k == 0).then_some("e")).collect(),
        bump: (0..200).map(|k| k % 2).collect(),
        dist: (0..200).map(|k| k % 3).collect(),
        action: (0..200).map(|k| k % 3).collect(),
        row: (0..200).map(|k| Some(k % 5)).collect(),
        col: (0..200).map(|k| Some(k % 7)).collect(),
    };
    let read = |rows: Rows, batch: usize| {
        let columns = [
            Values::Ints(rows.step),
            Values::Texts(rows.episode),
            Values::Ints(rows.bump),
            Values::Ints(rows.dist),
            Values::Ints(rows.action),
            Values::NullableInts(rows.row),
            Values::NullableInts(rows.col),
        ];
        handmade_mixed(&path, message, &columns, schema_kv(&foreign_schema()));
        ParquetTraceReader::open(&path)
            .unwrap()
            .with_batch_rows(batch)
            .collect::<Result<Vec<_>>>()
    };
    for batch in [BATCH_ROWS, 150, 7] {
        let traces = read(good(), batch).unwrap();
        assert_eq!(traces.len(), 1);
        assert_eq!(traces[0].len(), 200);
        assert_eq!(traces[0].positions.as_ref().unwrap()[199], Pos::new(4, 3));

        let err = |change: &dyn Fn(&mut Rows)| {
            let mut rows = good();
            change(&mut rows);
            read(rows, batch).unwrap_err().to_string()
        };
        let e = err(&|r| r.dist[129] = 3);
        assert!(e.contains("row 130: column 'dist' holds code 3"), "{e}");
        let e = err(&|r| r.action[64] = -1);
        assert!(e.contains("row 65: column 'action' holds code -1"), "{e}");
        let e = err(&|r| r.step[100] = 5);
        assert!(e.contains("row 101: step 5: expected 100"), "{e}");
        let e = err(&|r| r.episode[70] = Some("f"));
        assert!(
            e.contains("row 71: column 'episode' is set in the middle of a trace"),
            "{e}"
        );
        let e = err(&|r| {
            r.row[150] = Some(-1);
            r.col[140] = Some(-2);
        });
        assert!(e.contains("row 141: position (0, -2) is negative"), "{e}");
        let e = err(&|r| r.row[90] = None);
        assert!(e.contains("row 91: row and col must both be set"), "{e}");
    }
}

#[test]
fn first_where_finds_what_position_finds() {
    for len in [0, 1, 63, 64, 65, 128, 200] {
        let values: Vec<usize> = (0..len).collect();
        for bad in [0, 1, 62, 63, 64, 65, 127, 128, 150, 199] {
            let at = |_, v: usize| v >= bad && v % 2 == bad % 2;
            let want = values.iter().position(|&v| at(0, v));
            assert_eq!(
                first_where(&values, at),
                want,
                "{len} values, bad from {bad}"
            );
            let by_index = |k: usize, _| k == bad;
            assert_eq!(
                first_where(&values, by_index),
                (bad < len).then_some(bad),
                "{len} values, index {bad}"
            );
        }
    }
}

#[test]
fn a_short_trace_after_a_long_one_holds_only_its_rows() {
    let dir = tmp();
    let path = dir.path().join("t.parquet");
    let long = foreign_trace(&[(1, 2, 0); 5000]);
    let short = foreign_trace(&[(0, 1, 2); 10]);
    let traces = [long.clone(), short.clone(), long];
    write_traces(&path, &traces).unwrap();
    let back = read_traces(&path).unwrap();
    assert_eq!(back, traces);
    // A trace reserves the rows of the one before it, and gives back what it did not use.
    assert!(back[1].observations.capacity() < 100);
}

#[test]
fn traces_of_two_schemas_are_refused() {
    let dir = tmp();
    let mut traces = recorded(Sensor::Bits4, 10);
    traces.extend(recorded(Sensor::Ring8, 10));
    let e = write_traces(&dir.path().join("t.parquet"), &traces).unwrap_err();
    assert!(e.to_string().contains("cannot be used with trace 1"), "{e}");
    assert!(!dir.path().join("t.parquet").exists());
}

#[test]
fn same_traces_same_bytes() {
    let dir = tmp();
    let traces = recorded(Sensor::Bits4, 300);
    let (a, b) = (dir.path().join("a.parquet"), dir.path().join("b.parquet"));
    write_traces(&a, &traces).unwrap();
    write_traces(&b, &traces).unwrap();
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

/// A pose of any finite coordinates and any heading.
fn any_pose() -> impl Strategy<Value = Pose> {
    use prop::num::f64::{NEGATIVE, NORMAL, POSITIVE, SUBNORMAL, ZERO};
    let finite = || POSITIVE | NEGATIVE | NORMAL | SUBNORMAL | ZERO;
    (finite(), finite(), 0i64..360)
        .prop_map(|(x, y, h)| Pose::new(x, y, crate::world::plane::Heading::new(h)))
}

/// A random schema (1-12 features of 2-6 values, 2-9 actions) and 1-3 traces of it, all with poses
/// or none.
fn random_traces() -> impl Strategy<Value = Vec<Trace>> {
    (
        prop::collection::vec(2usize..=6, 1..=12),
        2usize..=9,
        any::<u64>(),
    )
        .prop_flat_map(|(cards, actions, _)| {
            let names: Vec<String> = (0..cards.len()).map(|i| format!("f{i}")).collect();
            let features: Vec<Feature> = cards
                .iter()
                .zip(&names)
                .map(|(&c, n)| {
                    let values: Vec<String> = (0..c).map(|v| format!("v{v}")).collect();
                    let refs: Vec<&str> = values.iter().map(String::as_str).collect();
                    Feature::new(n.as_str(), &refs)
                })
                .collect();
            let schema = Arc::new(
                Schema::new(
                    "random",
                    features,
                    (0..actions).map(|a| format!("a{a}")).collect(),
                )
                .unwrap(),
            );
            let x = schema.perception_count();
            let row = (0..x, 0..actions as u8, 0u32..50, 0u32..50, any_pose());
            let one = (
                prop::collection::vec(row, 1..40),
                any::<bool>(),
                prop::option::of("[a-z]{0,6}"),
                prop::option::of("[a-zé ]{0,6}"),
            );
            (
                Just(schema),
                prop::collection::vec(one, 1..=3),
                any::<bool>(),
            )
        })
        .prop_map(|(schema, parts, posed)| {
            parts
                .into_iter()
                .enumerate()
                .map(|(i, (rows, positioned, strategy, map))| Trace {
                    observations: rows
                        .iter()
                        .map(|&(x, y, ..)| Observation::new(Perception::new(x), Action::new(y)))
                        .collect(),
                    positions: positioned
                        .then(|| rows.iter().map(|&(_, _, r, c, _)| Pos::new(r, c)).collect()),
                    poses: posed.then(|| rows.iter().map(|r| r.4).collect()),
                    meta: TraceMeta {
                        episode: (i % 2 == 0).then(|| format!("e{i}")),
                        strategy,
                        map,
                        behaviour: Vec::new(),
                    },
                    schema: schema.clone(),
                })
                .collect()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn random_schemas_round_trip(traces in random_traces(), group in 1usize..60, batch in 1usize..60) {
        let dir = tmp();
        let path = dir.path().join("r.parquet");
        write_traces_grouped(&path, &traces, group).unwrap();
        let back: Vec<Trace> = ParquetTraceReader::open(&path)
            .unwrap()
            .with_batch_rows(batch)
            .collect::<Result<_>>()
            .unwrap();
        let bits = |ts: &[Trace]| ts.iter().map(crate::trace::tests::pose_bits).collect::<Vec<_>>();
        prop_assert_eq!(bits(&back), bits(&traces));
        prop_assert_eq!(back, traces);
    }
}

/// One trace of [`foreign_schema`]: `(bump, dist, action)` codes per step.
fn foreign_trace(steps: &[(u32, u32, u8)]) -> Trace {
    let schema = foreign_schema();
    Trace {
        observations: steps
            .iter()
            .map(|&(b, d, y)| Observation::new(schema.encode(&[b, d]), Action::new(y)))
            .collect(),
        schema,
        ..Trace::default()
    }
}

#[test]
fn options_read_a_parquet_file_as_they_read_a_csv_file() {
    let dir = tmp();
    let pq = dir.path().join("t.parquet");
    let csv = dir.path().join("t.csv");
    let traces = vec![
        foreign_trace(&[(0, 0, 0), (1, 2, 1), (0, 1, 2)]),
        foreign_trace(&[(1, 1, 0), (0, 2, 0)]),
    ];
    write_traces(&pq, &traces).unwrap();
    crate::trace::write_traces(&csv, &traces).unwrap();
    // A model's schema lists dist's values in another order and lacks "far": codes follow the
    // names, and each "far" reads as unknown, counted.
    let model = Arc::new(
        Schema::new(
            "model",
            vec![
                Feature::new("dist", &["mid", "near"]),
                Feature::new("bump", &["no", "yes"]),
            ],
            vec!["turn_r".into(), "fwd".into(), "turn_l".into()],
        )
        .unwrap(),
    );
    let options = TraceOptions::default().with_schema(Some(model.clone()));
    let from_pq = crate::trace::read_traces_with(&pq, &options).unwrap();
    let from_csv = crate::trace::read_traces_with(&csv, &options).unwrap();
    // The CSV file numbers its episodes; the traces are otherwise the same.
    let observed = |r: &ReadReport| -> Vec<Vec<Observation>> {
        r.traces.iter().map(|t| t.observations.clone()).collect()
    };
    assert_eq!(from_pq.unseen_values, 2);
    assert_eq!(from_pq.unseen_values, from_csv.unseen_values);
    assert_eq!(observed(&from_pq), observed(&from_csv));
    assert_eq!(from_pq.schema, from_csv.schema);
    let first = &from_pq.traces[0].observations;
    // (no, near, fwd) is (dist near = 1, bump no = 0) = 1 * 2 + 0, action fwd = 1.
    assert_eq!(first[0].perception.code(), 2);
    assert_eq!(first[0].action, Action::new(1));
    assert_eq!(first[1].perception, model.unknown());
    assert_eq!(first[2].perception.code(), 0);
    assert_eq!(first[2].action, Action::new(0));
    // --features keeps one feature, in both formats alike.
    let only = TraceOptions::default().with_features(Some(vec!["dist".into()]));
    let a = crate::trace::read_traces_with(&pq, &only).unwrap();
    let b = crate::trace::read_traces_with(&csv, &only).unwrap();
    // The CSV reader infers the value list, the Parquet file states it: the values read agree.
    let named = |r: &ReadReport| -> Vec<String> {
        let t = r.traces.iter().flat_map(|t| &t.observations);
        t.map(|o| {
            format!(
                "{} {}",
                r.schema.perception_text(o.perception),
                r.schema.action_name(o.action)
            )
        })
        .collect()
    };
    assert_eq!(named(&a), named(&b));
    assert_eq!(a.schema.features().len(), 1);
    assert_eq!(a.traces[1].observations[1].perception.code(), 2);
}

#[test]
fn options_refuse_what_the_file_cannot_give() {
    let dir = tmp();
    let pq = dir.path().join("t.parquet");
    write_traces(&pq, &[foreign_trace(&[(0, 0, 0), (1, 2, 1), (0, 1, 2)])]).unwrap();
    let read = |schema: Schema| {
        let options = TraceOptions::default().with_schema(Some(Arc::new(schema)));
        crate::trace::read_traces_with(&pq, &options)
            .unwrap_err()
            .to_string()
    };
    let bump = Feature::new("bump", &["no", "yes"]);
    let dist = Feature::new("dist", &["near", "mid", "far"]);
    let acts = |names: &[&str]| names.iter().map(|n| n.to_string()).collect::<Vec<_>>();
    let e = read(Schema::new("s", vec![bump.clone()], acts(&["fwd", "turn_l", "turn_r"])).unwrap());
    assert!(
        e.contains("column 'dist' is not a feature of schema 's'"),
        "{e}"
    );
    let cliff = Feature::new("cliff", &["no", "yes"]);
    let three = vec![bump.clone(), dist.clone(), cliff];
    let e = read(Schema::new("s", three, acts(&["fwd", "turn_l", "turn_r"])).unwrap());
    assert!(
        e.contains("column 'cliff' missing: schema 's' needs"),
        "{e}"
    );
    let e = read(Schema::new("s", vec![bump, dist], acts(&["fwd", "turn_l"])).unwrap());
    assert!(
        e.contains("t.parquet: row 3: action 'turn_r' is not one of fwd, turn_l"),
        "{e}"
    );
    let only = TraceOptions::default().with_features(Some(vec!["wheel".into()]));
    let e = crate::trace::read_traces_with(&pq, &only)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("column 'wheel' (named by --features) missing: the file has bump, dist"),
        "{e}"
    );
}

#[test]
fn a_map_checks_the_positions_of_a_parquet_trace_naming_its_row() {
    let dir = tmp();
    let pq = dir.path().join("t.parquet");
    let maps = training_maps();
    let mut traces = recorded(Sensor::Ring8, 20);
    traces.truncate(1);
    let map = maps
        .iter()
        .find(|m| Some(m.name()) == traces[0].meta.map.as_deref())
        .unwrap();
    let options = TraceOptions::map(Some(map));
    write_traces(&pq, &traces).unwrap();
    let ok = crate::trace::read_traces_with(&pq, &options).unwrap();
    assert_eq!(ok.traces, traces);
    // A second trace, whose step 4 perceives what the map does not show there.
    let mut bad = vec![traces[0].clone(), traces[0].clone()];
    let o = &mut bad[1].observations[4];
    o.perception = Perception::new(o.perception.code() ^ 1);
    write_traces(&pq, &bad).unwrap();
    let e = crate::trace::read_traces_with(&pq, &options)
        .unwrap_err()
        .to_string();
    let row = traces[0].len() + 1 + 4;
    assert!(e.contains(&format!("t.parquet:{row}:")), "{e}");
}

#[test]
fn poses_round_trip_bit_for_bit_across_row_groups_and_batches() {
    use crate::trace::tests::{pose_bits, posed_trace};
    let dir = tmp();
    let path = dir.path().join("p.parquet");
    let mut traces = vec![posed_trace(true), posed_trace(false), posed_trace(true)];
    for (i, t) in traces.iter_mut().enumerate() {
        t.meta.episode = Some(format!("e{i}"));
    }
    for (group, batch) in [(3, 2), (5, 7), (100, 100)] {
        write_traces_grouped(&path, &traces, group).unwrap();
        let reader = ParquetTraceReader::open(&path)
            .unwrap()
            .with_batch_rows(batch);
        assert!(reader.has_poses());
        let back: Vec<Trace> = reader.collect::<Result<_>>().unwrap();
        assert_eq!(back.len(), 3);
        for (a, b) in back.iter().zip(&traces) {
            assert_eq!(
                pose_bits(a),
                pose_bits(b),
                "groups of {group}, batches of {batch}"
            );
            assert_eq!(
                (&a.positions, &a.observations),
                (&b.positions, &b.observations)
            );
        }
    }
    let reader = SerializedFileReader::new(File::open(&path).unwrap()).unwrap();
    let descr = reader.metadata().file_metadata().schema_descr_ptr();
    let types: Vec<(String, Physical)> = (0..descr.num_columns())
        .map(|i| {
            (
                descr.column(i).name().to_owned(),
                descr.column(i).physical_type(),
            )
        })
        .filter(|(n, _)| ["row", "col", "x", "y", "heading"].contains(&n.as_str()))
        .collect();
    let expected = [
        ("row", Physical::INT32),
        ("col", Physical::INT32),
        ("x", Physical::DOUBLE),
        ("y", Physical::DOUBLE),
        ("heading", Physical::INT32),
    ]
    .map(|(n, t)| (n.to_owned(), t));
    assert_eq!(types, expected, "x, y, heading right after row, col");
    assert_eq!(raw_i32(&path, "heading")[..3], [0, 1, 90]);
    // A trace without poses among them: the file has no pose columns, as a CSV file would not.
    let mut mixed = traces.clone();
    mixed[1].poses = None;
    write_traces(&path, &mixed).unwrap();
    let reader = ParquetTraceReader::open(&path).unwrap();
    assert!(!reader.has_poses());
    assert!(
        reader
            .collect::<Result<Vec<_>>>()
            .unwrap()
            .iter()
            .all(|t| t.poses.is_none())
    );
}

#[test]
fn bad_poses_are_clear_errors() {
    let dir = tmp();
    let path = dir.path().join("h.parquet");
    let schema = foreign_schema();
    let message = |x: &str| {
        format!(
            "message m {{ required int64 step; required int32 bump; required int32 dist; \
             required int32 action; required {x} x; required double y; required int32 heading; }}"
        )
    };
    let columns = |xs: Vec<f64>, headings: Vec<i64>| {
        vec![
            Values::Ints(vec![0, 1, 2]),
            Values::Ints(vec![0, 1, 0]),
            Values::Ints(vec![2, 1, 0]),
            Values::Ints(vec![0, 1, 2]),
            Values::Floats(xs),
            Values::Floats(vec![0.5, 0.5, 0.5]),
            Values::Ints(headings),
        ]
    };
    let read = |message: &str, columns: &[Values]| {
        handmade_mixed(&path, message, columns, schema_kv(&schema));
        ParquetTraceReader::open(&path).and_then(|r| r.collect::<Result<Vec<_>>>())
    };
    // Required pose columns (another writer's) read as poses on every row.
    let t = read(
        &message("double"),
        &columns(vec![0.5, 1.5, 2.5], vec![0, 90, 359]),
    )
    .unwrap();
    let poses = t[0].poses.as_ref().unwrap();
    assert_eq!(
        poses[2],
        Pose::new(2.5, 0.5, crate::world::plane::Heading::new(359))
    );
    let e = read(
        &message("double"),
        &columns(vec![0.5, f64::NAN, 2.5], vec![0, 90, 0]),
    );
    let e = e.unwrap_err().to_string();
    assert!(
        e.contains("h.parquet: row 2: column 'x' holds NaN: expected a finite number"),
        "{e}"
    );
    let e = read(
        &message("double"),
        &columns(vec![0.5, 1.5, 2.5], vec![0, 90, 360]),
    );
    let e = e.unwrap_err().to_string();
    assert!(
        e.contains("row 3: column 'heading' holds 360: expected whole degrees 0 to 359"),
        "{e}"
    );
    let e = read(
        &message("double"),
        &columns(vec![0.5, 1.5, 2.5], vec![-1, 90, 0]),
    );
    assert!(
        e.unwrap_err()
            .to_string()
            .contains("row 1: column 'heading' holds -1")
    );
    let mut ints = columns(vec![], vec![0, 90, 0]);
    ints[4] = Values::Ints(vec![0, 1, 2]);
    let e = read(&message("int32"), &ints).unwrap_err().to_string();
    assert!(e.contains("column 'x' is INT32: expected DOUBLE"), "{e}");
    let no_heading = "message m { required int64 step; required int32 bump; required int32 dist; \
                      required int32 action; required double x; required double y; }";
    let mut some = columns(vec![0.5, 1.5, 2.5], vec![]);
    some.pop();
    let e = read(no_heading, &some).unwrap_err().to_string();
    assert!(
        e.contains("h.parquet") && e.contains("column 'x' without 'heading'"),
        "{e}"
    );
}
