//! `lfo export dot`: an smm model's graph, deterministic; other models are a clear error.

use assert_cmd::Command;

fn lfo() -> Command {
    Command::cargo_bin("lfo").unwrap()
}

fn output(cmd: &mut Command) -> std::process::Output {
    cmd.output().unwrap()
}

#[test]
fn export_dot_draws_an_smm_and_refuses_other_models() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    lfo()
        .args(["simulate", "--training-set", "--steps", "600", "--out"])
        .arg(d)
        .assert()
        .success();
    let smm = d.join("zigzag.smm.json");
    lfo()
        .args(["train", "--learner", "smm", "--param", "depth=8", "--out"])
        .arg(&smm)
        .arg(d.join("zigzag.csv"))
        .assert()
        .success();
    let first = output(lfo().args(["export", "dot"]).arg(&smm));
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let dot = String::from_utf8(first.stdout.clone()).unwrap();
    assert!(dot.starts_with("digraph smm {"), "{dot}");
    assert!(
        dot.contains("s0 [label=\"0\", shape=doublecircle];"),
        "{dot}"
    );
    // Transitions labelled perception (four bits) / action : probability.
    let label = dot
        .lines()
        .find(|l| l.contains("->"))
        .and_then(|l| l.split("label=\"").nth(1))
        .unwrap_or_default()
        .to_owned();
    let first_label = label.split(['"', '\\']).next().unwrap();
    let (bits, rest) = first_label.split_once('/').unwrap();
    assert!(
        bits.len() == 4 && bits.chars().all(|c| c == '0' || c == '1'),
        "{first_label}"
    );
    let (action, p) = rest.split_once(':').unwrap();
    assert!(
        ["up", "down", "left", "right", "stand"].contains(&action),
        "{first_label}"
    );
    let p: f64 = p.parse().unwrap();
    assert!((0.0..=1.0).contains(&p), "{first_label}");
    assert!(dot.trim_end().ends_with('}'));
    // Deterministic.
    let again = output(lfo().args(["export", "dot"]).arg(&smm));
    assert_eq!(first.stdout, again.stdout);

    let pfa = d.join("zigzag.pfa.json");
    lfo()
        .args(["train", "--learner", "pfa", "--out"])
        .arg(&pfa)
        .arg(d.join("zigzag.csv"))
        .assert()
        .success();
    let refused = output(lfo().args(["export", "dot"]).arg(&pfa));
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("zigzag.pfa.json") && err.contains("smm"),
        "{err}"
    );
    let missing = output(lfo().args(["export", "dot"]).arg(d.join("none.json")));
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("none.json"));
}
