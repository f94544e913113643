//! `lfo simulate --schedule` and `lfo segment` end to end: a switching trace with its true labels,
//! through CSV and Parquet, segmented by models trained from the command line.

use assert_cmd::Command;

fn lfo() -> Command {
    Command::cargo_bin("lfo").unwrap()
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
fn a_scheduled_trace_is_labelled_and_segmented_back() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let trace = d.join("s.csv");
    lfo()
        .args(["simulate", "--map", "office", "--seed", "3", "--out"])
        .arg(&trace)
        .args(["--schedule", "spiral:300,wall_follow:400,rnd_crash:500"])
        .assert()
        .success();
    let text = std::fs::read_to_string(&trace).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].ends_with(",behaviour"), "{}", lines[0]);
    assert_eq!(lines.len(), 1 + 1200);
    assert!(lines[300].ends_with(",spiral"), "{}", lines[300]);
    assert!(lines[301].ends_with(",wall_follow"), "{}", lines[301]);
    assert!(lines[1200].ends_with(",rnd_crash"), "{}", lines[1200]);
    // The labels survive Parquet and back, byte for byte.
    let pq = d.join("s.parquet");
    lfo().arg("convert").arg(&trace).arg(&pq).assert().success();
    let back = d.join("back.csv");
    lfo().arg("convert").arg(&pq).arg(&back).assert().success();
    assert_eq!(std::fs::read_to_string(&back).unwrap(), text);

    lfo()
        .args(["simulate", "--training-set", "--out"])
        .arg(d.join("train"))
        .assert()
        .success();
    let mut args: Vec<String> = vec!["segment".into()];
    for s in ["spiral", "wall_follow", "rnd_crash", "zigzag"] {
        let model = d.join(format!("{s}.json"));
        lfo()
            .args(["train", "--learner", "ctx", "--memory", "2", "--out"])
            .arg(&model)
            .arg(d.join("train").join(format!("{s}.csv")))
            .assert()
            .success();
        args.push("--model".into());
        args.push(model.display().to_string());
    }
    for input in [&trace, &pq] {
        let out = stdout(lfo().args(&args).arg("--json").arg(input));
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let segments = v["segments"].as_array().unwrap();
        let labels: Vec<&str> = segments
            .iter()
            .map(|s| s["label"].as_str().unwrap())
            .collect();
        assert_eq!(labels, ["spiral", "wall_follow", "rnd_crash"], "{out}");
        let ends: Vec<u64> = segments
            .iter()
            .map(|s| s["end"].as_u64().unwrap())
            .collect();
        for (found, truth) in ends.iter().zip([300u64, 700, 1200]) {
            assert!(found.abs_diff(truth) <= 20, "{ends:?}");
        }
        assert!(v["frame_accuracy"].as_f64().unwrap() > 0.97, "{out}");
        // Both found boundaries answer a true one: the F1 is the share within 10 steps.
        let near = ends[..2]
            .iter()
            .zip([300u64, 700])
            .filter(|(f, t)| f.abs_diff(*t) <= 10)
            .count();
        assert_eq!(
            v["boundary_f1"].as_f64().unwrap(),
            near as f64 / 2.0,
            "{out}"
        );
        let posterior = v["posterior"].as_array().unwrap();
        assert_eq!(posterior.len(), 1200);
        for p in posterior {
            let sum: f64 = p
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .sum();
            assert!((sum - 1.0).abs() < 1e-9);
        }
    }
    let text = stdout(lfo().args(&args).args(["--switch", "learn"]).arg(&trace));
    assert!(text.contains("3 segments in 1200 observations"), "{text}");
    assert!(
        text.contains("against the trace's behaviour column"),
        "{text}"
    );
    // The picture: the trace on its map (positions checked against it), the strip below.
    let png = d.join("s.png");
    stdout(
        lfo()
            .args(&args)
            .args(["--map", "office", "--png"])
            .arg(&png)
            .arg(&trace),
    );
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let wrong = d.join("wrong.png");
    let err = stderr_of_failure(
        lfo()
            .args(&args)
            .args(["--map", "maze", "--png"])
            .arg(&wrong)
            .arg(&trace),
    );
    assert!(err.contains("s.csv:"), "{err}");
    assert!(!wrong.exists());
}

#[test]
fn bad_schedules_and_settings_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.csv");
    for (schedule, says) in [
        ("spiral:0", "at least 1 step"),
        ("jump:10", "unknown strategy 'jump'"),
        ("spiral", "STRATEGY:STEPS"),
    ] {
        let err = stderr_of_failure(
            lfo()
                .args(["simulate", "--schedule", schedule, "--out"])
                .arg(&out),
        );
        assert!(err.contains(says), "{schedule}: {err}");
        assert!(!out.exists());
    }
    let err =
        stderr_of_failure(lfo().args(["segment", "--model", "m.json", "--switch", "2", "t.csv"]));
    assert!(err.contains("expected a probability in (0, 1)"), "{err}");
}
