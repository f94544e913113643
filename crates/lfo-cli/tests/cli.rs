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
    let random_map = |out: &Path| {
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
            .arg(out)
            .assert()
            .success();
    };
    random_map(&txt);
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
    random_map(&again);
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
fn a_continuous_run_writes_poses_validates_trains_and_draws() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.csv");
    let png = dir.path().join("c.png");
    let run = |out: &std::path::Path| {
        lfo()
            .args(["simulate", "--world", "continuous", "--map", "office"])
            .args(["--strategy", "wall_follow", "--steps", "400", "--seed", "2"])
            .arg("--out")
            .arg(out)
            .arg("--png")
            .arg(&png)
            .assert()
            .success();
    };
    run(&out);
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 401);
    assert!(
        text.starts_with(
            "step,x,y,heading,bump_left,bump_front,bump_right,ray_right90,ray_right45,ray_front,\
             ray_left45,ray_left90,action,strategy,map"
        ),
        "{text}"
    );
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    // The same seed, the same bytes.
    let again = dir.path().join("again.csv");
    run(&again);
    assert_eq!(std::fs::read(&again).unwrap(), text.as_bytes());
    let v = stdout(lfo().arg("validate").arg(&out).args(["--map", "office"]));
    assert!(v.contains("poses consistent with the motion rule"), "{v}");
    // A pose moved by a hundredth of a cell: named with its line.
    let mut rows: Vec<String> = text.lines().map(String::from).collect();
    let mut fields: Vec<String> = rows[11].split(',').map(String::from).collect();
    let x: f64 = fields[1].parse().unwrap();
    fields[1] = (x + 0.01).to_string();
    rows[11] = fields.join(",");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, rows.join("\n") + "\n").unwrap();
    let e = stderr_of_failure(lfo().arg("validate").arg(&bad).args(["--map", "office"]));
    assert!(
        e.contains("bad.csv:12:") && e.contains("does not follow"),
        "{e}"
    );
    // A robot of another size does not make these moves.
    let e = stderr_of_failure(
        lfo()
            .arg("validate")
            .arg(&out)
            .args(["--map", "office", "--radius", "0.2"]),
    );
    assert!(e.contains("does not follow"), "{e}");
    // Any learner trains on it.
    let model = dir.path().join("m.json");
    lfo()
        .args(["train", "--learner", "transducer", "--out"])
        .arg(&model)
        .arg(&out)
        .assert()
        .success();
}

#[test]
fn continuous_options_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.csv");
    let continuous = ["simulate", "--world", "continuous"];
    for (args, expected) in [
        (
            &["--sensor", "sonar"][..],
            "unknown continuous sensor part 'sonar'",
        ),
        (
            &["--strategy", "drift"][..],
            "no continuous strategy 'drift'",
        ),
        (&["--radius", "0.6"][..], "radius 0.6"),
    ] {
        let e = stderr_of_failure(lfo().args(continuous).args(args).arg("--out").arg(&out));
        assert!(e.contains(expected), "{args:?}: {e}");
    }
    let e = stderr_of_failure(
        lfo()
            .args(["simulate", "--radius", "0.3", "--out"])
            .arg(&out),
    );
    assert!(e.contains("--world continuous"), "{e}");
    assert!(!out.exists());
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

fn json_of(cmd: &mut Command) -> serde_json::Value {
    serde_json::from_str(stdout(cmd).trim()).unwrap()
}

#[test]
fn train_recognize_run_and_evaluate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    lfo()
        .args(["simulate", "--training-set", "--steps", "600", "--out"])
        .arg(d)
        .assert()
        .success();
    // One automaton per strategy, from the training files.
    let mut models = Vec::new();
    for s in [
        "walk",
        "rnd_walk",
        "crash",
        "rnd_crash",
        "zigzag",
        "rnd_zigzag",
    ] {
        let model = d.join(format!("{s}.pfa.json"));
        lfo()
            .args(["train", "--learner", "pfa", "--memory", "3", "--out"])
            .arg(&model)
            .arg(d.join(format!("{s}.csv")))
            .assert()
            .success();
        models.push(model);
    }
    let test = d.join("test.csv");
    lfo()
        .args([
            "simulate",
            "--map",
            "maze",
            "--strategy",
            "rnd_crash",
            "--steps",
            "1500",
            "--seed",
            "77",
            "--out",
        ])
        .arg(&test)
        .assert()
        .success();
    let mut cmd = lfo();
    cmd.arg("recognize");
    for m in &models {
        cmd.arg("--model").arg(m);
    }
    let doc = json_of(cmd.arg(&test).args(["--json", "--online"]));
    assert_eq!(doc["answer"], "rnd_crash", "{doc}");
    assert_eq!(doc["observations"], 1500);
    assert_eq!(doc["distances"].as_object().unwrap().len(), 6);
    assert!(
        doc["online"]["settles_after"]["rnd_crash"].is_u64(),
        "{doc}"
    );

    // --kind is the spelling for the automata; a classifier cannot recognise.
    let tr = d.join("rnd_crash.transducer.json");
    lfo()
        .args([
            "train",
            "--kind",
            "transducer",
            "--memory",
            "2,1",
            "--label",
            "rc",
            "--out",
        ])
        .arg(&tr)
        .arg(d.join("rnd_crash.csv"))
        .assert()
        .success();
    let dt = d.join("walk.dt.json");
    lfo()
        .args([
            "train",
            "--learner",
            "dt",
            "--memory",
            "1",
            "--param",
            "dt_min_records=2",
            "--out",
        ])
        .arg(&dt)
        .arg(d.join("walk.csv"))
        .assert()
        .success();
    let e = stderr_of_failure(lfo().arg("recognize").arg("--model").arg(&dt).arg(&test));
    assert!(
        e.contains("recognition needs a model of one of pfa, transducer, ctx, smm, iohmm"),
        "{e}"
    );

    // The walk clone acts exactly like walk on a map it has never seen.
    let clone = d.join("clone.csv");
    let agent = d.join("agent.csv");
    lfo()
        .args(["run", "--model"])
        .arg(&dt)
        .args(["--map", "museum", "--steps", "800", "--out"])
        .arg(&clone)
        .assert()
        .success();
    lfo()
        .args([
            "simulate",
            "--map",
            "museum",
            "--strategy",
            "walk",
            "--steps",
            "800",
            "--out",
        ])
        .arg(&agent)
        .assert()
        .success();
    let acc = json_of(
        lfo()
            .args(["evaluate", "accuracy", "--model"])
            .arg(&dt)
            .arg(&agent)
            .arg("--json"),
    );
    assert_eq!(acc["accuracy"], 1.0, "{acc}");
    assert!(acc["expected_accuracy"].is_null());
    assert_eq!(acc["n"], 800);
    let same = json_of(
        lfo()
            .args(["evaluate", "mc-distance"])
            .arg(&clone)
            .arg(&agent)
            .arg("--json"),
    );
    let other = json_of(
        lfo()
            .args(["evaluate", "mc-distance"])
            .arg(&test)
            .arg(&agent)
            .arg("--json"),
    );
    assert_eq!(same["n"], 800);
    assert_eq!(same["m"], 800);
    assert!(same["mc_distance"].as_f64().unwrap() < other["mc_distance"].as_f64().unwrap());
    let pfa_acc = json_of(
        lfo()
            .args(["evaluate", "accuracy", "--model"])
            .arg(&models[3])
            .arg(&test)
            .arg("--json"),
    );
    assert!(
        pfa_acc["expected_accuracy"].as_f64().unwrap() > 0.3,
        "{pfa_acc}"
    );

    let e = stderr_of_failure(
        lfo()
            .args(["train", "--learner", "svm", "--out"])
            .arg(d.join("x.json"))
            .arg(&test),
    );
    assert!(e.contains("learner 'svm'"), "{e}");
    let e = stderr_of_failure(
        lfo()
            .args(["train", "--param", "knn_k", "--out"])
            .arg(d.join("x.json"))
            .arg(&test),
    );
    assert!(e.contains("NAME=VALUE"), "{e}");
    assert!(!d.join("x.json").exists());
}

/// The learners that are not context policies (their agents keep a history or a hidden state) go
/// through every command that takes a model: train, recognize, run (the clone keeps its state as it
/// acts, and the map rules hold) and evaluate.
#[test]
fn hidden_state_models_train_recognize_run_and_evaluate() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    lfo()
        .args(["simulate", "--training-set", "--steps", "600", "--out"])
        .arg(d)
        .assert()
        .success();
    let test = d.join("test.csv");
    lfo()
        .args(["simulate", "--map", "maze", "--strategy", "zigzag"])
        .args(["--steps", "400", "--seed", "5", "--out"])
        .arg(&test)
        .assert()
        .success();
    for learner in ["ctx", "smm", "iohmm"] {
        let models: Vec<_> = ["zigzag", "rnd_walk"]
            .iter()
            .map(|s| {
                let model = d.join(format!("{s}.{learner}.json"));
                lfo()
                    .args(["train", "--learner", learner, "--memory", "3", "--out"])
                    .arg(&model)
                    .arg(d.join(format!("{s}.csv")))
                    .assert()
                    .success();
                model
            })
            .collect();
        let mut cmd = lfo();
        cmd.arg("recognize");
        for m in &models {
            cmd.arg("--model").arg(m);
        }
        let doc = json_of(cmd.arg(&test).arg("--json"));
        assert_eq!(doc["answer"], "zigzag", "{learner}: {doc}");
        assert_eq!(doc["observations"], 400);

        let clone = d.join(format!("clone.{learner}.csv"));
        lfo()
            .args(["run", "--model"])
            .arg(&models[0])
            .args(["--map", "maze", "--steps", "300", "--seed", "2", "--out"])
            .arg(&clone)
            .assert()
            .success();
        let v = stdout(lfo().arg("validate").arg(&clone).args(["--map", "maze"]));
        assert!(v.contains("300 observations"), "{learner}: {v}");

        let acc = json_of(
            lfo()
                .args(["evaluate", "accuracy", "--model"])
                .arg(&models[0])
                .arg(&test)
                .arg("--json"),
        );
        assert_eq!(acc["n"], 400, "{learner}: {acc}");
        let a = acc["accuracy"].as_f64().unwrap();
        assert!((0.5..=1.0).contains(&a), "{learner}: {acc}");
    }
}

#[test]
fn quick_reproduction_is_complete_and_thread_count_free() {
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    lfo()
        .args(["reproduce", "--quick", "--quiet", "--threads", "1", "--out"])
        .arg(&one)
        .assert()
        .success();
    lfo()
        .args(["reproduce", "--quick", "--quiet", "--threads", "2", "--out"])
        .arg(&two)
        .assert()
        .success();
    let a = std::fs::read(one.join("results.json")).unwrap();
    assert_eq!(
        a,
        std::fs::read(two.join("results.json")).unwrap(),
        "results depend on the thread count"
    );
    for f in ["report.md", "index.html"] {
        assert!(one.join(f).exists(), "{f} missing");
    }
    let r: serde_json::Value = serde_json::from_slice(&a).unwrap();
    let runs = r["recognition"]["runs"].as_array().unwrap();
    let strategies = lfo::agents::StrategyKind::thesis().len();
    // Every sequence learner on Models 1-3, plus the thesis-compatible PFA on each.
    let learners = lfo::learn::LearnerKind::sequence_learners().count();
    assert_eq!(runs.len(), 3 * learners + 3);
    for run in runs {
        for t in ["distance", "confusion", "online", "online_curve"] {
            assert_eq!(run[t]["cells"].as_array().unwrap().len(), strategies, "{t}");
        }
    }
    let cloning = r["cloning"]["runs"].as_array().unwrap();
    assert_eq!(cloning.len(), 6, "3 models x 2 encodings");
    for run in cloning {
        assert_eq!(
            run["accuracy"]["rows"].as_array().unwrap().len(),
            strategies + 1,
            "every strategy and avg"
        );
        assert!(
            run["accuracy"]["cols"]
                .as_array()
                .unwrap()
                .iter()
                .any(|c| c == "oracle")
        );
        assert!(run["mc_distance"]["cells"].is_array());
    }
    assert_eq!(r["findings"].as_array().unwrap().len(), 6);
    // Every table also as CSV, and every figure of the Markdown report on disk.
    assert!(
        one.join("tables/recognition/pfa_default_model3_confusion.csv")
            .exists()
    );
    assert!(
        one.join("tables/cloning/model1_onehot_accuracy.csv")
            .exists()
    );
    let md = std::fs::read_to_string(one.join("report.md")).unwrap();
    for line in md.lines().filter(|l| l.starts_with("![")) {
        let file = line.split("](").nth(1).unwrap().trim_end_matches(')');
        assert!(one.join(file).exists(), "{file} missing");
    }
    let leftovers: Vec<_> = walk(&one)
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn configs_round_trip_and_bad_ones_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let printed = stdout(lfo().args(["reproduce", "--print-config"]));
    let path = dir.path().join("c.toml");
    std::fs::write(&path, &printed).unwrap();
    let again = stdout(
        lfo()
            .args(["reproduce", "--print-config", "--config"])
            .arg(&path),
    );
    assert_eq!(printed, again);
    // --continuous: the continuous study with every learner (four by default).
    let learners = |toml_text: &str| -> Vec<String> {
        let v: toml::Value = toml::from_str(toml_text).unwrap();
        v["continuous"]["learners"]
            .as_array()
            .unwrap()
            .iter()
            .map(|l| l.as_str().unwrap().to_owned())
            .collect()
    };
    assert_eq!(learners(&printed), ["pfa", "transducer", "ctx", "dt"]);
    let every = stdout(lfo().args(["reproduce", "--print-config", "--continuous"]));
    let all: Vec<String> = lfo::learn::LearnerKind::ALL
        .iter()
        .map(|k| k.name().to_owned())
        .collect();
    assert_eq!(learners(&every), all);
    let bad = printed.replace("steps = 1500", "steps = \"many\"");
    std::fs::write(&path, bad).unwrap();
    let e = stderr_of_failure(
        lfo()
            .args(["reproduce", "--print-config", "--config"])
            .arg(&path),
    );
    assert!(e.contains("c.toml:3:"), "{e}");
    std::fs::write(&path, "[protocol]\ngroup1 = 0\n").unwrap();
    let e = stderr_of_failure(
        lfo()
            .args(["reproduce", "--config"])
            .arg(&path)
            .args(["--out"])
            .arg(dir.path().join("o")),
    );
    assert!(e.contains("testing group"), "{e}");
    assert!(!dir.path().join("o").exists());
}

/// The hand-written foreign trace of issue 9 and its schema.
const FOREIGN: &str = "step,bump,cliff,dirt,action\n0,no,no,none,fwd\n1,yes,no,some,turn_l\n\
                       2,no,yes,lots,turn_r\n3,no,no,some,fwd\n4,yes,no,none,turn_l\n";
const FOREIGN_SCHEMA: &str = "name = \"robot\"\nactions = [\"fwd\", \"turn_l\", \"turn_r\"]\n\
                              [[features]]\nname = \"bump\"\nvalues = [\"no\", \"yes\"]\n\
                              [[features]]\nname = \"cliff\"\nvalues = [\"no\", \"yes\"]\n\
                              [[features]]\nname = \"dirt\"\nvalues = [\"none\", \"some\", \"lots\"]\n";

#[test]
fn foreign_traces_are_compared_and_refused_by_models_of_another_schema() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    std::fs::write(d("f.csv"), FOREIGN).unwrap();
    // The same robot on another day: one value the first file never shows.
    std::fs::write(
        d("g.csv"),
        FOREIGN.replace("2,no,yes,lots", "2,no,yes,none"),
    )
    .unwrap();
    std::fs::write(d("robot.toml"), FOREIGN_SCHEMA).unwrap();

    // Monte Carlo distance of two foreign traces inferred alike.
    let h = json_of(
        lfo()
            .args(["evaluate", "mc-distance", "--json"])
            .args([d("f.csv"), d("f.csv")]),
    );
    assert_eq!((h["n"].as_u64(), h["m"].as_u64()), (Some(5), Some(5)));
    // Inferred separately, the two files have different value lists: the message names them.
    let e = stderr_of_failure(
        lfo()
            .args(["evaluate", "mc-distance"])
            .args([d("f.csv"), d("g.csv")]),
    );
    assert!(e.contains("feature 'dirt' has values"), "{e}");
    assert!(e.contains("--schema FILE"), "{e}");
    let h = json_of(
        lfo()
            .args([
                "evaluate",
                "mc-distance",
                "--json",
                "--schema",
                &d("robot.toml"),
            ])
            .args([d("f.csv"), d("g.csv")]),
    );
    assert!(h["mc_distance"].as_f64().unwrap() > 0.0, "{h}");

    // A model of the thesis's schema refuses the foreign trace, naming a column it needs.
    let model = d("m.json");
    lfo()
        .args(["train", "--learner", "pfa", "--out", &model])
        .arg(fixture("valid/three_episodes.csv"))
        .assert()
        .success();
    for cmd in [
        vec!["evaluate", "accuracy", "--model", &model],
        vec!["recognize", "--model", &model],
    ] {
        let e = stderr_of_failure(lfo().args(&cmd).arg(d("f.csv")));
        assert!(e.contains("f.csv:1: required column 'up' missing"), "{e}");
        // A ring8 trace has the thesis's columns and more: the difference is named.
        let ring8 = "up,down,left,right,up_left,up_right,down_left,down_right,action\n\
                     1,0,1,0,1,1,1,0,down\n";
        std::fs::write(d("r8.csv"), ring8).unwrap();
        let e = stderr_of_failure(lfo().args(&cmd).arg(d("r8.csv")));
        assert!(
            e.contains("schema 'ring8' differs from the model's 'bits4'")
                && e.contains("has features 'up_left'"),
            "{e}"
        );
        // --schema must be the model's.
        let e =
            stderr_of_failure(
                lfo()
                    .args(&cmd)
                    .args(["--schema", &d("robot.toml"), &d("f.csv")]),
            );
        assert!(e.contains("--schema does not match model"), "{e}");
    }
    // The JSON of both commands counts values the model's schema does not list (none here).
    let trace = fixture("valid/three_episodes.csv");
    let acc = json_of(lfo().args(["evaluate", "accuracy", "--json", "--model", &model, &trace]));
    assert_eq!(acc["unseen_values"], 0, "{acc}");
    let out = stdout(lfo().args(["recognize", "--json", "--model", &model, &trace]));
    let first: serde_json::Value = serde_json::from_str(out.lines().next().unwrap()).unwrap();
    assert_eq!(first["unseen_values"], 0, "{first}");
    // --features picks the feature columns of a thesis file too.
    let acc2 = json_of(
        lfo()
            .args(["evaluate", "accuracy", "--json", "--model", &model])
            .args(["--features", "up,down,left,right", &trace]),
    );
    assert_eq!(acc2["accuracy"], acc["accuracy"]);
}

/// A trace of the robot of [`FOREIGN_SCHEMA`] (header and `steps` rows): its sensors follow a fixed
/// pseudo-random walk; `turns` says what it does on a bump (`fwd` otherwise), `dirt` the values the
/// dirt sensor may read.
fn robot_trace(steps: usize, seed: u64, turns: &[&str], dirt: &[&str]) -> String {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = move |n: usize| {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s % n as u64) as usize
    };
    let mut out = String::from("step,bump,cliff,dirt,action\n");
    for t in 0..steps {
        let bump = next(3) == 0;
        let cliff = next(5) == 0;
        let d = dirt[next(dirt.len())];
        let action = if bump || cliff {
            turns[t % turns.len()]
        } else {
            "fwd"
        };
        let yn = |b: bool| if b { "yes" } else { "no" };
        out.push_str(&format!("{t},{},{},{d},{action}\n", yn(bump), yn(cliff)));
    }
    out
}

#[test]
fn a_foreign_robot_trains_recognises_and_is_evaluated_in_csv_and_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    std::fs::write(d("robot.toml"), FOREIGN_SCHEMA).unwrap();
    let dirt = ["none", "some", "lots"];
    // Two behaviours: one turns left on a bump or cliff, the other alternates right and left.
    std::fs::write(d("left.csv"), robot_trace(600, 1, &["turn_l"], &dirt)).unwrap();
    std::fs::write(
        d("alt.csv"),
        robot_trace(600, 2, &["turn_r", "turn_l"], &dirt),
    )
    .unwrap();
    // Test traces of each, with a dirt value ("wet") the schema does not list.
    let wet = ["none", "some", "lots", "wet"];
    std::fs::write(d("left_test.csv"), robot_trace(300, 3, &["turn_l"], &wet)).unwrap();
    std::fs::write(
        d("alt_test.csv"),
        robot_trace(300, 4, &["turn_r", "turn_l"], &wet),
    )
    .unwrap();
    // Converted as they are: the Parquet files state the schema inferred from the CSV files.
    for name in ["left_test", "alt_test"] {
        lfo()
            .args([
                "convert",
                &d(&format!("{name}.csv")),
                &d(&format!("{name}.parquet")),
            ])
            .assert()
            .success();
    }
    // Under a schema that does not list "wet", a value would be lost: convert refuses.
    let e = stderr_of_failure(
        lfo()
            .args(["convert", &d("left_test.csv"), &d("lost.parquet")])
            .args(["--schema", &d("robot.toml")]),
    );
    assert!(e.contains("an unknown value has no name to write"), "{e}");
    assert!(!std::path::Path::new(&d("lost.parquet")).exists());
    let recognisers = ["pfa", "transducer", "ctx", "smm", "iohmm"];
    let classifiers = ["dt", "knn", "nb", "pnn", "rprop"];
    for learner in recognisers.iter().chain(&classifiers) {
        let mut models = Vec::new();
        for behaviour in ["left", "alt"] {
            let model = d(&format!("{learner}_{behaviour}.json"));
            lfo()
                .args([
                    "train",
                    "--learner",
                    learner,
                    "--memory",
                    "1,1",
                    "--label",
                    behaviour,
                ])
                .args(["--schema", &d("robot.toml"), "--out", &model])
                .arg(d(&format!("{behaviour}.csv")))
                .assert()
                .success();
            models.push(model);
        }
        // The model file names the schema it was trained on.
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&models[0]).unwrap()).unwrap();
        let text = json.to_string();
        assert!(
            text.contains("\"robot\"") && text.contains("turn_l") && text.contains("lots"),
            "{learner}: {text:.300}"
        );
        // Each test trace, in either format, is recognised (by the automata) and evaluated with
        // the model's schema; "wet" reads as unknown and is counted.
        for (behaviour, model) in ["left", "alt"].iter().zip(&models) {
            let mut seen = Vec::new();
            for ext in ["csv", "parquet"] {
                let trace = d(&format!("{behaviour}_test.{ext}"));
                let acc = json_of(
                    lfo()
                        .args(["evaluate", "accuracy", "--json", "--model", model])
                        .arg(&trace),
                );
                assert!(
                    acc["unseen_values"].as_u64().unwrap() > 0,
                    "{learner}: {acc}"
                );
                let a = acc["accuracy"].as_f64().unwrap();
                assert!(a > 0.6, "{learner} on {trace}: accuracy {a}");
                seen.push(acc["accuracy"].clone());
                if recognisers.contains(learner) {
                    let out = stdout(
                        lfo()
                            .args(["recognize", "--json", "--model", &models[0]])
                            .args(["--model", &models[1], &trace]),
                    );
                    let first: serde_json::Value =
                        serde_json::from_str(out.lines().next().unwrap()).unwrap();
                    assert_eq!(first["answer"], *behaviour, "{learner} on {trace}: {first}");
                }
            }
            assert_eq!(seen[0], seen[1], "{learner}: CSV and Parquet read alike");
        }
    }
    // No simulator has the robot's sensor: `lfo run` says so.
    let e = stderr_of_failure(
        lfo()
            .args([
                "run",
                "--model",
                &d("pfa_left.json"),
                "--out",
                &d("run.csv"),
            ])
            .args(["--steps", "10"]),
    );
    assert!(e.contains("robot") && e.contains("sensor"), "{e}");
    assert!(!std::path::Path::new(&d("run.csv")).exists());
    // Training on the Parquet file gives the model training on the CSV file gives.
    for (trace, model) in [
        ("left_test.parquet", "from_pq.json"),
        ("left_test.csv", "from_csv.json"),
    ] {
        lfo()
            .args([
                "train",
                "--learner",
                "pfa",
                "--memory",
                "1,1",
                "--label",
                "left",
            ])
            .args(["--out", &d(model), &d(trace)])
            .assert()
            .success();
    }
    assert_eq!(
        std::fs::read(d("from_pq.json")).unwrap(),
        std::fs::read(d("from_csv.json")).unwrap()
    );
}

/// `lfo simulate --schedule` and `lfo segment` end to end: a switching trace with its true labels,
/// through CSV and Parquet, segmented by models trained from the command line.
///
/// Not `spiral:300,wall_follow:400,...` on this map: the spiral ends its part in a loop round a
/// block, a loop a wall follower observing it follows too, and the follower's part goes on round
/// it until its 100 steps on that wall run out, 64 steps in: no segmenter can place a boundary the
/// behaviours do not show.
#[test]
fn a_scheduled_trace_is_labelled_and_segmented_back() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let trace = d.join("s.csv");
    lfo()
        .args(["simulate", "--map", "office", "--seed", "3", "--out"])
        .arg(&trace)
        .args(["--schedule", "spiral:300,rnd_crash:400,wall_follow:500"])
        .assert()
        .success();
    let text = std::fs::read_to_string(&trace).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].ends_with(",behaviour"), "{}", lines[0]);
    assert_eq!(lines.len(), 1 + 1200);
    assert!(lines[300].ends_with(",spiral"), "{}", lines[300]);
    assert!(lines[301].ends_with(",rnd_crash"), "{}", lines[301]);
    assert!(lines[1200].ends_with(",wall_follow"), "{}", lines[1200]);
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
    // The answer of `segment --json`, and its segments' labels.
    let found = |out: &str| -> (serde_json::Value, Vec<String>) {
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        let labels = v["segments"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["label"].as_str().unwrap().to_owned())
            .collect();
        (v, labels)
    };
    for input in [&trace, &pq] {
        let out = stdout(lfo().args(&args).arg("--json").arg(input));
        let (v, labels) = found(&out);
        let segments = v["segments"].as_array().unwrap();
        assert_eq!(labels, ["spiral", "rnd_crash", "wall_follow"], "{out}");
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
    // Told that segments last 250 steps or more: the same three, each that long.
    let out = stdout(
        lfo()
            .args(&args)
            .args(["--min-length", "250", "--json"])
            .arg(&trace),
    );
    let (v, labels) = found(&out);
    assert_eq!(labels, ["spiral", "rnd_crash", "wall_follow"], "{out}");
    for s in v["segments"].as_array().unwrap() {
        assert!(
            s["end"].as_u64().unwrap() - s["start"].as_u64().unwrap() >= 250,
            "{out}"
        );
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
    let err = stderr_of_failure(
        lfo().args(["segment", "--model", "m.json", "--rounds", "many", "t.csv"]),
    );
    assert!(err.contains("--rounds"), "{err}");
    let err = stderr_of_failure(lfo().args([
        "segment",
        "--model",
        "m.json",
        "--min-length",
        "0",
        "t.csv",
    ]));
    assert!(err.contains("min_length"), "{err}");
}
