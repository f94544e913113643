//! Properties of the trace file format: what is written reads back equal, and no input, however
//! broken, makes a reader panic.

use lfo::trace::{Observation, Trace, TraceMeta, TraceReader, read_traces_str, write_traces_to};
use lfo::world::{Action, Map, Perception, Pos, read_map_str};
use proptest::prelude::*;

mod common;
use common::schemas::schema_traces;

fn observation() -> impl Strategy<Value = Observation> {
    (0u8..16, 0u8..5).prop_map(|(x, y)| {
        Observation::new(
            Perception::from_code(x).unwrap(),
            Action::from_code(y).unwrap(),
        )
    })
}

/// Labels the format keeps as they are: not empty, no space at either end (fields are trimmed),
/// and with separators and quotes now and then so the writer has to quote them.
fn label() -> impl Strategy<Value = String> {
    "[a-z_,\"0-9]([a-z_ ,\"\n0-9]{0,6}[a-z_,\"0-9])?"
}

fn trace(with_positions: bool) -> impl Strategy<Value = Trace> {
    (1usize..40)
        .prop_flat_map(move |len| {
            (
                prop::collection::vec(observation(), len),
                prop::collection::vec((any::<u32>(), 0u32..100), len),
                prop::option::of(label()),
                prop::option::of(label()),
                prop::option::of(label()),
                any::<bool>(),
            )
        })
        .prop_map(
            move |(observations, cells, strategy, map, episode, keep)| Trace {
                schema: lfo::trace::bits4_schema(),
                observations,
                positions: (with_positions || keep)
                    .then(|| cells.into_iter().map(|(r, c)| Pos::new(r, c)).collect()),
                poses: None,
                meta: TraceMeta {
                    episode,
                    strategy,
                    map,
                    behaviour: Vec::new(),
                },
            },
        )
}

/// Several traces whose episode ids (given, else the index) are all different.
fn traces() -> impl Strategy<Value = Vec<Trace>> {
    any::<bool>()
        .prop_flat_map(|all_positions| prop::collection::vec(trace(all_positions), 1..5))
        .prop_filter("episode ids must differ", |ts| {
            let ids: Vec<String> = ids(ts);
            let mut unique = ids.clone();
            unique.sort();
            unique.dedup();
            unique.len() == ids.len()
        })
}

fn ids(ts: &[Trace]) -> Vec<String> {
    ts.iter()
        .enumerate()
        .map(|(i, t)| t.meta.episode.clone().unwrap_or_else(|| i.to_string()))
        .collect()
}

/// What reading back must give: positions only when every trace had them, and an episode id on
/// every trace once the file has an `episode` column.
fn as_read_back(ts: &[Trace]) -> Vec<Trace> {
    let all_positions = ts.iter().all(|t| t.positions.is_some());
    let with_episode = ts.len() > 1 || ts.iter().any(|t| t.meta.episode.is_some());
    ts.iter()
        .zip(ids(ts))
        .map(|(t, id)| Trace {
            schema: lfo::trace::bits4_schema(),
            observations: t.observations.clone(),
            positions: t.positions.clone().filter(|_| all_positions),
            poses: None,
            meta: TraceMeta {
                episode: with_episode.then_some(id),
                ..t.meta.clone()
            },
        })
        .collect()
}

fn small_map() -> Map {
    read_map_str("#####\n#...#\n#.#.#\n#####\n", "small.txt").unwrap()
}

/// Characters that make CSV and our fields go wrong in interesting ways.
const NASTY: &[u8] = b",\n\r\"01 9-xup\xc3";

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn written_traces_read_back_equal(ts in traces()) {
        let mut out = Vec::new();
        write_traces_to(&mut out, &ts).unwrap();
        let text = String::from_utf8(out).unwrap();
        let back = read_traces_str(&text, "<memory>", None).unwrap();
        prop_assert_eq!(back, as_read_back(&ts));
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let map = small_map();
        let _ = read_traces_str(&text, "<fuzz>", None);
        let _ = read_traces_str(&text, "<fuzz>", Some(&map));
        if let Ok(reader) = TraceReader::new(bytes.as_slice(), "<fuzz>", Some(&map)) {
            let _ = reader.collect::<Vec<_>>();
        }
        let _ = read_map_str(&text, "<fuzz>");
    }

    #[test]
    fn almost_valid_traces_never_panic(
        ts in traces(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0u8..3, prop::sample::select(NASTY)), 1..6),
    ) {
        let mut bytes = Vec::new();
        write_traces_to(&mut bytes, &ts).unwrap();
        for (at, op, b) in edits {
            let i = at.index(bytes.len() + 1);
            match op {
                0 if i < bytes.len() => bytes[i] = b,
                1 if i < bytes.len() => { bytes.remove(i); }
                _ => bytes.insert(i, b),
            }
        }
        let map = small_map();
        let text = String::from_utf8_lossy(&bytes);
        for result in [
            read_traces_str(&text, "<fuzz>", None),
            read_traces_str(&text, "<fuzz>", Some(&map)),
        ] {
            if let Err(e) = result {
                // Bad input is named by file (and by line when one is to blame).
                prop_assert!(e.to_string().starts_with("<fuzz>"), "{}", e);
            }
        }
    }

    #[test]
    fn almost_valid_maps_never_panic(
        cells in prop::collection::vec(prop::sample::select(b"#.S\n\n,;x 01".as_slice()), 0..120),
        csv in any::<bool>(),
    ) {
        let body = String::from_utf8_lossy(&cells).into_owned();
        let text = if csv { format!("row,col,obstacle,start\n{}", body.replace('#', "1,").replace('.', "0,")) } else { body };
        if let Err(e) = read_map_str(&text, "<fuzz>") {
            prop_assert!(!e.to_string().is_empty());
        }
    }
}

/// Each observation by its names: what a file says, whatever the codes.
fn named(ts: &[Trace]) -> Vec<Vec<(String, String)>> {
    ts.iter()
        .map(|t| {
            t.observations
                .iter()
                .map(|o| {
                    (
                        t.schema.perception_text(o.perception),
                        t.schema.action_name(o.action).to_owned(),
                    )
                })
                .collect()
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Traces of any schema written and read with that schema are the same traces; read without
    /// it, the inferred schema names the same values and actions on every row.
    #[test]
    fn traces_of_random_schemas_round_trip((schema, ts) in schema_traces()) {
        let mut text = Vec::new();
        write_traces_to(&mut text, &ts).unwrap();
        let text = String::from_utf8(text).unwrap();
        let options = lfo::trace::TraceOptions::default().with_schema(Some(schema.clone()));
        let r = lfo::trace::read_traces_str_with(&text, "t.csv", &options).unwrap();
        prop_assert_eq!(r.unseen_values, 0);
        let expected: Vec<Trace> = ts
            .iter()
            .enumerate()
            .map(|(i, t)| t.clone().labelled(None, None, (ts.len() > 1).then(|| i.to_string()).as_deref()))
            .collect();
        prop_assert_eq!(&r.traces, &expected);
        let streamed: Vec<Trace> = TraceReader::with_options(text.as_bytes(), "t.csv", &options)
            .unwrap()
            .collect::<lfo::Result<_>>()
            .unwrap();
        prop_assert_eq!(&streamed, &expected);

        let inferred =
            lfo::trace::read_traces_str_with(&text, "t.csv", &Default::default()).unwrap();
        prop_assert_eq!(named(&inferred.traces), named(&ts));
        for (f, g) in inferred.schema.features().iter().zip(schema.features()) {
            prop_assert!(f.values.iter().all(|v| g.values.contains(v)));
        }
    }
}
