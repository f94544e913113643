//! The command line end to end: exit codes, messages, files written whole or not at all.

use assert_cmd::Command;
use std::path::Path;

fn lfo() -> Command {
    Command::cargo_bin("lfo").unwrap()
}

fn fixture(name: &str) -> String {
    format!(
        "{}/../lfo/tests/fixtures/conformance/{name}",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn stdout(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn stderr_of_failure(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(!out.status.success(), "expected a failure");
    String::from_utf8(out.stderr).unwrap()
}

#[test]
fn maps_list_and_show() {
    let list = stdout(lfo().args(["maps", "list"]));
    for name in ["empty", "messy_room", "office", "passage", "museum", "maze"] {
        assert!(list.contains(name), "{list}");
    }
    let shown = stdout(lfo().args(["maps", "show", "maze"]));
    assert_eq!(shown.lines().filter(|l| l.starts_with('#')).count(), 40);
    let e = stderr_of_failure(lfo().args(["maps", "show", "kitchen"]));
    assert!(e.contains("no map 'kitchen'"), "{e}");
}

#[test]
fn random_map_convert_and_validate() {
    let dir = tempfile::tempdir().unwrap();
    let txt = dir.path().join("r.txt");
    let csv = dir.path().join("r.csv");
    lfo()
        .args([
            "maps",
            "random",
            "--obstacles",
            "200",
            "--seed",
            "4",
            "--rects",
            "3",
            "--connected",
            "--out",
        ])
        .arg(&txt)
        .assert()
        .success();
    lfo()
        .args(["maps", "convert"])
        .arg(&txt)
        .arg(&csv)
        .assert()
        .success();
    let a = stdout(lfo().args(["maps", "show"]).arg(&txt));
    let b = stdout(lfo().args(["maps", "show"]).arg(&csv));
    let grid = |s: &str| {
        s.lines()
            .filter(|l| !l.starts_with(';'))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(grid(&a), grid(&b));
    let v = stdout(lfo().arg("validate").arg(&csv));
    assert!(v.contains("ok: map"), "{v}");
    // same seed, same map
    let again = dir.path().join("again.txt");
    lfo()
        .args([
            "maps",
            "random",
            "--obstacles",
            "200",
            "--seed",
            "4",
            "--rects",
            "3",
            "--connected",
            "--out",
        ])
        .arg(&again)
        .assert()
        .success();
    assert_eq!(std::fs::read(&txt).unwrap(), std::fs::read(&again).unwrap());
}

#[test]
fn simulate_then_validate_against_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.csv");
    lfo()
        .args([
            "simulate",
            "--map",
            "office",
            "--strategy",
            "rnd_zigzag",
            "--steps",
            "500",
            "--seed",
            "3",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 501);
    assert!(
        text.starts_with("step,row,col,up,down,left,right,action"),
        "{text}"
    );
    let v = stdout(lfo().arg("validate").arg(&out).args(["--map", "office"]));
    assert!(
        v.contains("500 observations") && v.contains("consistent with map 'office'"),
        "{v}"
    );
    // Against the wrong map, the first contradiction is named with its line.
    let e = stderr_of_failure(lfo().arg("validate").arg(&out).args(["--map", "maze"]));
    assert!(
        e.contains("t.csv:") && e.contains("contradicts the map"),
        "{e}"
    );
}

#[test]
fn training_set_has_nine_thousand_observations_per_strategy() {
    let dir = tempfile::tempdir().unwrap();
    lfo()
        .args(["simulate", "--training-set", "--seed", "1", "--out"])
        .arg(dir.path())
        .assert()
        .success();
    for s in [
        "walk",
        "rnd_walk",
        "crash",
        "rnd_crash",
        "zigzag",
        "rnd_zigzag",
    ] {
        let path = dir.path().join(format!("{s}.csv"));
        let v = stdout(lfo().arg("validate").arg(&path));
        assert!(v.contains("6 episode(s), 9000 observations"), "{s}: {v}");
    }
}

#[test]
fn bad_input_fails_with_file_and_line_and_writes_nothing() {
    let e = stderr_of_failure(lfo().arg("validate").arg(fixture("invalid/step_gap.csv")));
    assert!(
        e.contains("step_gap.csv:11:") && e.contains("step 9 missing"),
        "{e}"
    );
    let e = stderr_of_failure(lfo().arg("validate").arg(fixture("invalid/ragged.txt")));
    assert!(e.contains("ragged.txt:3:"), "{e}");
    let e = stderr_of_failure(
        lfo()
            .arg("validate")
            .arg(fixture("invalid/teleport.csv"))
            .args(["--map", &fixture("valid/random_40x60.txt")]),
    );
    assert!(
        e.contains("teleport.csv:31:") && e.contains("does not follow"),
        "{e}"
    );

    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never.csv");
    let e = stderr_of_failure(
        lfo()
            .args(["simulate", "--strategy", "jump", "--out"])
            .arg(&out),
    );
    assert!(e.contains("unknown strategy 'jump'"), "{e}");
    let e = stderr_of_failure(
        lfo()
            .args(["simulate", "--start", "0,0", "--out"])
            .arg(&out),
    );
    assert!(e.contains("not a free cell"), "{e}");
    assert!(!Path::new(&out).exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "a temporary file was left behind"
    );
}

#[test]
fn every_subcommand_has_help() {
    for args in [
        vec!["--help"],
        vec!["maps", "--help"],
        vec!["maps", "random", "--help"],
        vec!["simulate", "--help"],
        vec!["validate", "--help"],
    ] {
        let h = stdout(lfo().args(&args));
        assert!(h.contains("Usage"), "{args:?}: {h}");
    }
    let h = stdout(lfo().args(["simulate", "--help"]));
    assert!(h.contains("[default: 1500]"), "{h}");
}
