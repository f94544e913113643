//! Mutated inputs for every reader: configs (mutations of the default config as `--print-config`
//! prints it), traces and maps (mutations of the conformance fixtures) and model files (mutations of
//! small trained models). No reader may panic, and every refusal names the file.
//!
//! Inputs tried per run: 256 configs + 512 traces + 256 foreign traces + 256 maps + 256 models =
//! 1536.

use lfo::experiment::ReproduceConfig;
use lfo::learn::AnyModel;
use lfo::trace::TraceReader;
use lfo::world::{Map, read_map, read_map_str};
use proptest::prelude::*;
use proptest::sample::{Index, select};
use std::path::PathBuf;

fn fixtures(dir: &str) -> Vec<(String, Vec<u8>)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(dir);
    let mut files: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

fn conformance(ext: &str) -> Vec<Vec<u8>> {
    ["conformance/valid", "conformance/invalid"]
        .iter()
        .flat_map(|d| fixtures(d))
        .filter(|(name, bytes)| {
            name.ends_with(ext)
                && (ext != ".csv" || {
                    let header = bytes.split(|&b| b == b'\n').next().unwrap_or(&[]);
                    // cell-CSV maps go with the maps
                    !String::from_utf8_lossy(header).contains("obstacle")
                })
        })
        .map(|(_, b)| b)
        .collect()
}

/// Pieces a mutation inserts: numbers at and past every limit, syntax, keys, a byte that is not
/// UTF-8.
const TOKENS: &[&str] = &[
    "0",
    "1",
    "-1",
    "20",
    "65",
    "256",
    "4294967296",
    "18446744073709551616",
    "1e308",
    "nan",
    "inf",
    "\"\"",
    "\"x\"",
    "[",
    "]",
    "{",
    "}",
    ",",
    "\n",
    "\r\n",
    "=",
    ":",
    "\"",
    "true",
    "[[recognition.memories]]\nperceptions = 20\n",
    "perceptions",
    "actions",
    "#",
    ".",
    "S",
    "up",
    "stand",
    "episode",
    "\u{feff}",
    "\u{e9}",
    "\u{ff}",
];

/// One edit: what to do, where, and with which token.
type Edit = (u8, Index, Index, &'static str);

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(
        (0u8..5, any::<Index>(), any::<Index>(), select(TOKENS)),
        1..6,
    )
}

/// Applies the edits: delete a span, insert a token, overwrite with a token, repeat a line, or put
/// a raw byte 0x80..0xff.
fn mutate(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut b = base.to_vec();
    for (op, at, len, token) in edits {
        let i = at.index(b.len() + 1);
        match op {
            0 => {
                let n = len.index(16.min(b.len() - i) + 1);
                b.drain(i..i + n);
            }
            1 => {
                b.splice(i..i, token.bytes());
            }
            2 => {
                let n = token.len().min(b.len() - i);
                b.splice(i..i + n, token.bytes());
            }
            3 => {
                let start = b[..i]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |p| p + 1);
                let end = b[i..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(b.len(), |p| i + p + 1);
                let line = b[start..end].to_vec();
                b.splice(end..end, line);
            }
            _ => {
                b.insert(i, 0x80 | (len.index(128) as u8));
            }
        }
    }
    b
}

fn names_the_file(e: &lfo::Error, file: &str) -> Result<(), TestCaseError> {
    prop_assert!(
        e.to_string().contains(file),
        "refusal without the file: {e}"
    );
    Ok(())
}

fn check_map() -> Map {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/conformance/valid/random_40x60.txt");
    read_map(&path).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_configs(e in edits()) {
        let base = ReproduceConfig::default().to_toml();
        let bytes = mutate(base.as_bytes(), &e);
        let text = String::from_utf8_lossy(&bytes);
        match ReproduceConfig::from_toml(&text, "c.toml") {
            Ok(c) => {
                // what parses prints and parses back the same
                prop_assert_eq!(ReproduceConfig::from_toml(&c.to_toml(), "again.toml").unwrap(), c);
            }
            Err(err) => names_the_file(&err, "c.toml")?,
        }
    }

    #[test]
    fn mutated_maps(base in select(conformance(".txt").into_iter()
        .chain(fixtures("conformance/valid").into_iter().chain(fixtures("conformance/invalid"))
            .filter(|(n, b)| n.ends_with(".csv") && String::from_utf8_lossy(b).lines().next().unwrap_or("").contains("obstacle"))
            .map(|(_, b)| b))
        .collect::<Vec<_>>()), e in edits()) {
        let bytes = mutate(&base, &e);
        match read_map_str(&String::from_utf8_lossy(&bytes), "m.txt") {
            Ok(m) => {
                prop_assert!(m.free_cells() > 0);
                prop_assert!(m.start().is_ok());
            }
            Err(err) => names_the_file(&err, "m.txt")?,
        }
    }

    #[test]
    fn mutated_models(base in select(fixtures("models").into_iter().map(|(_, b)| b).collect::<Vec<_>>()), e in edits()) {
        let bytes = mutate(&base, &e);
        if let Err(err) = AnyModel::from_json(&String::from_utf8_lossy(&bytes), "m.json") {
            names_the_file(&err, "m.json")?;
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_traces(base in select(conformance(".csv")), e in edits(), with_map in any::<bool>()) {
        let bytes = mutate(&base, &e);
        let map = check_map();
        let map = with_map.then_some(&map);
        let read = TraceReader::new(&bytes[..], "t.csv", map)
            .and_then(|r| r.collect::<lfo::Result<Vec<_>>>());
        match read {
            Ok(traces) => {
                for t in traces {
                    prop_assert!(t.positions.as_ref().is_none_or(|p| p.len() == t.len()));
                }
            }
            Err(err) => names_the_file(&err, "t.csv")?,
        }
    }
}

/// A foreign trace (no thesis column): read by inference, or with its schema.
const FOREIGN: &str = "step,bump,cliff,dirt,action,episode\n0,no,no,none,fwd,a\n\
                       1,yes,no,some,turn_l,a\n2,no,yes,lots,turn_r,a\n0,no,no,some,fwd,b\n";

fn foreign_schema() -> std::sync::Arc<lfo::world::Schema> {
    let f = |n: &str, v: &[&str]| lfo::world::Feature::new(n, v);
    let features = vec![
        f("bump", &["no", "yes"]),
        f("cliff", &["no", "yes"]),
        f("dirt", &["none", "some", "lots"]),
    ];
    let actions = ["fwd", "turn_l", "turn_r"].map(String::from).to_vec();
    std::sync::Arc::new(lfo::world::Schema::new("robot", features, actions).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_foreign_traces(e in edits(), with_schema in any::<bool>()) {
        let bytes = mutate(FOREIGN.as_bytes(), &e);
        let Ok(text) = std::str::from_utf8(&bytes) else { return Ok(()) };
        let options = lfo::trace::TraceOptions::default()
            .with_schema(with_schema.then(foreign_schema));
        match lfo::trace::read_traces_str_with(text, "t.csv", &options) {
            Ok(r) => {
                for t in &r.traces {
                    prop_assert!(std::sync::Arc::ptr_eq(&t.schema, &r.schema));
                    for o in &t.observations {
                        let x = o.perception.code();
                        prop_assert!(x < r.schema.perception_count() || o.perception == r.schema.unknown());
                        prop_assert!(o.action.index() < r.schema.action_count());
                    }
                }
            }
            Err(err) => names_the_file(&err, "t.csv")?,
        }
    }
}
