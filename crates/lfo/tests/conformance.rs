//! The conformance files of an independent program (`tests/fixtures/conformance`, see its README):
//! every valid file loads, every invalid one is refused at the line `expected.csv` gives, with a
//! message that says what is wrong.

use lfo::world::{Map, read_map};
use lfo::{Error, Result, trace::read_traces};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/conformance")
}

/// The words each invalid file's message must hold, as our messages print them. Each must also
/// appear (with `(1, 0)` written `(1;0)`, lists written with `;`) in the `what` column, which ties
/// this table to `expected.csv`.
const KEY_WORDS: &[(&str, &str)] = &[
    (
        "invalid/ragged.txt",
        "ragged row: 4 characters where 5 expected",
    ),
    ("invalid/unknown_char.txt", "unknown character 'x'"),
    ("invalid/two_starts.txt", "a second start"),
    ("invalid/empty.txt", "no grid"),
    ("invalid/start_on_obstacle.csv", "start on an obstacle"),
    ("invalid/missing_cell.csv", "cell (1, 0) missing from the"),
    ("invalid/duplicate_cell.csv", "cell (0, 0) twice"),
    (
        "invalid/bad_action.csv",
        "action 'jump' is not one of up, down, left, right, stand",
    ),
    (
        "invalid/step_gap.csv",
        "step 9 missing: line 11 holds step 10",
    ),
    ("invalid/bit_out_of_range.csv", "expected 0 or 1"),
    (
        "invalid/missing_column.csv",
        "required column 'right' missing",
    ),
    (
        "invalid/contradicts_map.csv",
        "perception 'up' contradicts the map",
    ),
    (
        "invalid/teleport.csv",
        "does not follow from the previous step",
    ),
];

const REFERENCE_MAP: &str = "valid/random_40x60.txt";

struct Case {
    file: String,
    ok: bool,
    line: Option<usize>,
    what: String,
}

fn cases() -> Vec<Case> {
    let mut reader = csv::Reader::from_path(dir().join("expected.csv")).unwrap();
    let header = reader.headers().unwrap().clone();
    assert_eq!(
        header.iter().collect::<Vec<_>>(),
        ["file", "verdict", "line", "what"]
    );
    reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            Case {
                file: r[0].to_owned(),
                ok: match &r[1] {
                    "ok" => true,
                    "error" => false,
                    v => panic!("verdict {v}"),
                },
                line: (!r[2].is_empty()).then(|| r[2].parse().unwrap()),
                what: r[3].to_owned(),
            }
        })
        .collect()
}

fn is_map(path: &Path) -> bool {
    match path.extension().and_then(|e| e.to_str()) {
        Some("txt") => true,
        Some("csv") => {
            let text = std::fs::read_to_string(path).unwrap();
            text.lines().next().unwrap_or("").contains("obstacle")
        }
        _ => panic!("unexpected fixture {}", path.display()),
    }
}

/// Loads one fixture as the reader a user would use for it; traces come back with their count.
fn load(case: &Case, reference: &Map) -> Result<usize> {
    let path = dir().join(&case.file);
    if is_map(&path) {
        return read_map(&path).map(|_| 1);
    }
    let with_map = case.what.contains("with --map");
    if with_map {
        assert!(case.what.contains(REFERENCE_MAP), "{}", case.what);
    }
    let traces = read_traces(&path, with_map.then_some(reference))?;
    // Valid traces with positions must also agree with the map they were recorded on.
    if case.ok && traces.iter().any(|t| t.positions.is_some()) {
        read_traces(&path, Some(reference))?;
    }
    Ok(traces.len())
}

fn as_in_expected(words: &str) -> String {
    words.replace(", ", ";")
}

#[test]
fn every_fixture_gets_its_verdict() {
    let reference = read_map(&dir().join(REFERENCE_MAP)).unwrap();
    let cases = cases();
    assert_eq!(cases.len(), 19, "expected.csv changed");
    for (file, words) in KEY_WORDS {
        let case = cases.iter().find(|c| c.file == *file).unwrap();
        assert!(
            case.what.contains(&as_in_expected(words)),
            "{file}: {words:?} is not what expected.csv says: {:?}",
            case.what
        );
    }
    for case in &cases {
        let result = load(case, &reference);
        if case.ok {
            let n = result.unwrap_or_else(|e| panic!("{}: {e}", case.file));
            assert!(n >= 1, "{}", case.file);
            continue;
        }
        let e = match result {
            Ok(_) => panic!("{} was accepted: {}", case.file, case.what),
            Err(e) => e,
        };
        assert!(matches!(e, Error::Format { .. }), "{}: {e}", case.file);
        assert_eq!(e.line(), case.line, "{}: {e}", case.file);
        let words = KEY_WORDS
            .iter()
            .find(|(f, _)| *f == case.file)
            .unwrap_or_else(|| panic!("no key words for {}", case.file))
            .1;
        let message = e.to_string();
        assert!(
            message.contains(words),
            "{}: {message:?} lacks {words:?}",
            case.file
        );
        assert!(
            message.contains(&case.file)
                || message.contains(Path::new(&case.file).file_name().unwrap().to_str().unwrap()),
            "{}: the message does not name the file: {message}",
            case.file
        );
    }
}

#[test]
fn the_valid_files_hold_what_the_readme_says() {
    let dir = dir();
    let text = read_map(&dir.join("valid/random_40x60.txt")).unwrap();
    let cells = read_map(&dir.join("valid/random_40x60.csv")).unwrap();
    assert_eq!((text.rows(), text.cols()), (40, 60));
    assert_eq!(
        text.obstacles(),
        cells.obstacles(),
        "the same map in both formats"
    );
    let small = read_map(&dir.join("valid/small_with_start.txt")).unwrap();
    assert_eq!(small.explicit_start(), Some(lfo::world::Pos::new(1, 1)));

    let walk = read_traces(&dir.join("valid/walk_with_positions.csv"), Some(&text)).unwrap();
    assert_eq!(walk.len(), 1);
    assert_eq!(walk[0].len(), 1500);
    assert_eq!(walk[0].meta.strategy.as_deref(), Some("uniform_walk"));

    let three = read_traces(&dir.join("valid/three_episodes.csv"), Some(&text)).unwrap();
    assert_eq!(three.len(), 3);
    for (i, t) in three.iter().enumerate() {
        assert_eq!(t.len(), 200);
        assert_eq!(t.meta.episode.as_deref(), Some(i.to_string().as_str()));
        assert_eq!(t.meta.map.as_deref(), Some("random_40x60"));
    }

    // The reordered file is the walk without positions.
    let plain = read_traces(&dir.join("valid/no_positions_reordered.csv"), Some(&text)).unwrap();
    assert_eq!(plain.len(), 1);
    assert_eq!(plain[0].positions, None);
    assert_eq!(plain[0].observations, walk[0].observations);
}
