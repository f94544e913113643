//! Mutated files given to the commands that read them: `validate` (traces, maps, models), `maps
//! show`, `evaluate accuracy` and `recognize` (models), `reproduce --print-config --config`
//! (configs). Every run ends with exit 0 or a clean error naming the file (exit 1): never a panic
//! (101) or an abort (134). The mutations are seeded, so a failure reproduces.
//!
//! Inputs tried per run: 48 traces + 48 maps + 48 models (each through three commands) + 48
//! configs = 192 files, 288 runs.

use assert_cmd::Command;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

const CASES: usize = 48;

fn lfo() -> Command {
    Command::cargo_bin("lfo").unwrap()
}

fn fixture_dir(dir: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../lfo/tests/fixtures")
        .join(dir)
}

fn files(dir: &str, keep: impl Fn(&Path) -> bool) -> Vec<Vec<u8>> {
    let mut paths: Vec<PathBuf> = ["valid", "invalid"]
        .iter()
        .filter_map(|d| std::fs::read_dir(fixture_dir(dir).join(d)).ok())
        .chain(std::fs::read_dir(fixture_dir(dir)).ok())
        .flatten()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && keep(p))
        .collect();
    paths.sort();
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

const TOKENS: &[&[u8]] = &[
    b"0",
    b"-1",
    b"20",
    b"65",
    b"4294967296",
    b"1e308",
    b"nan",
    b"\"\"",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
    b"\n",
    b"=",
    b"\"",
    b"#",
    b".",
    b"S",
    b"stand",
    b"\xff",
    b"\xc3",
];

fn mutate(rng: &mut ChaCha8Rng, base: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    for _ in 0..rng.random_range(1..5) {
        let i = rng.random_range(0..=b.len());
        let token = TOKENS[rng.random_range(0..TOKENS.len())];
        match rng.random_range(0..3) {
            0 => {
                let n = rng.random_range(0..=16.min(b.len() - i));
                b.drain(i..i + n);
            }
            1 => {
                b.splice(i..i, token.iter().copied());
            }
            _ => {
                let n = token.len().min(b.len() - i);
                b.splice(i..i + n, token.iter().copied());
            }
        }
    }
    b
}

/// Runs a command on a mutated file: success, or exit 1 with the file named.
fn check(args: &[&str], file: &Path, after: &[&str]) {
    let out = lfo().args(args).arg(file).args(after).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(1) => assert!(
            stderr.contains(file.file_name().unwrap().to_str().unwrap()),
            "{args:?} {}: the refusal does not name the file: {stderr}",
            file.display()
        ),
        code => panic!(
            "{args:?} {}: exit {code:?}: {stderr}\ninput: {:?}",
            file.display(),
            String::from_utf8_lossy(&std::fs::read(file).unwrap())
        ),
    }
}

#[test]
fn mutated_files_given_to_the_commands() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let is_cell_csv = |p: &Path| {
        std::fs::read_to_string(p)
            .map(|t| t.lines().next().unwrap_or("").contains("obstacle"))
            .unwrap_or(false)
    };
    let traces = files("conformance", |p| {
        p.extension().is_some_and(|e| e == "csv") && !is_cell_csv(p)
    });
    let maps = files("conformance", |p| {
        p.extension().is_some_and(|e| e == "txt") || is_cell_csv(p)
    });
    let models = files("models", |p| p.extension().is_some_and(|e| e == "json"));
    let trace = d.join("good.csv");
    lfo()
        .args(["simulate", "--steps", "300", "--out"])
        .arg(&trace)
        .assert()
        .success();
    let config = lfo()
        .args(["reproduce", "--print-config"])
        .output()
        .unwrap()
        .stdout;

    for case in 0..CASES {
        let t = d.join(format!("trace{case}.csv"));
        std::fs::write(&t, mutate(&mut rng, &traces[case % traces.len()])).unwrap();
        check(&["validate"], &t, &[]);

        let ext = if case % 2 == 0 { "txt" } else { "csv" };
        let m = d.join(format!("map{case}.{ext}"));
        std::fs::write(&m, mutate(&mut rng, &maps[case % maps.len()])).unwrap();
        check(&["maps", "show"], &m, &[]);

        let model = d.join(format!("model{case}.json"));
        std::fs::write(&model, mutate(&mut rng, &models[case % models.len()])).unwrap();
        check(&["validate"], &model, &[]);
        check(
            &["evaluate", "accuracy", "--model"],
            &model,
            &[trace.to_str().unwrap()],
        );
        check(
            &["recognize", "--model"],
            &model,
            &[trace.to_str().unwrap()],
        );

        let c = d.join(format!("config{case}.toml"));
        std::fs::write(&c, mutate(&mut rng, &config)).unwrap();
        check(&["reproduce", "--print-config", "--config"], &c, &[]);
    }
}
