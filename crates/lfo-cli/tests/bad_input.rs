//! Issue 8: no input makes `lfo` panic or abort, a failed command leaves no output behind, and
//! every refusal names the file. Each test here failed on the binary before the fix.

use assert_cmd::Command;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command as Process, Stdio};
use std::time::Duration;

fn lfo() -> Command {
    Command::cargo_bin("lfo").unwrap()
}

fn bin() -> PathBuf {
    assert_cmd::cargo::cargo_bin("lfo")
}

/// Runs a command that must fail cleanly: exit 1 (not a panic's 101 or an abort's 134), and returns
/// its stderr.
fn refusal(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(
        out.status.code(),
        Some(1),
        "expected a clean error: {stderr}"
    );
    assert!(stderr.starts_with("lfo: error: "), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// Runs `args` with stdout a pipe whose reader goes away after `keep` bytes; returns the exit code
/// and stderr.
fn with_closed_pipe(args: &[&str], keep: usize) -> (Option<i32>, String) {
    let mut child = Process::new(bin())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut buf = vec![0; keep];
    if keep > 0 {
        stdout.read_exact(&mut buf).unwrap();
    }
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    (out.status.code(), String::from_utf8(out.stderr).unwrap())
}

#[test]
fn a_closed_pipe_ends_the_command_quietly_with_exit_0() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // `maps show` of a big map prints a megabyte: far more than a pipe holds.
    let big = d.join("big.txt");
    lfo()
        .args([
            "maps", "random", "--rows", "1000", "--cols", "1000", "--out",
        ])
        .arg(&big)
        .assert()
        .success();
    let (code, err) = with_closed_pipe(&["maps", "show", big.to_str().unwrap()], 100);
    assert_eq!((code, err.as_str()), (Some(0), ""));
    let (code, err) = with_closed_pipe(&["maps", "list"], 0);
    assert_eq!((code, err.as_str()), (Some(0), ""));

    // recognize --json --online prints a posterior per observation.
    lfo()
        .args(["simulate", "--training-set", "--steps", "300", "--out"])
        .arg(d)
        .assert()
        .success();
    let mut args = vec!["recognize".to_owned()];
    for s in ["walk", "rnd_walk", "crash"] {
        let model = d.join(format!("{s}.json"));
        lfo()
            .args(["train", "--out"])
            .arg(&model)
            .arg(d.join(format!("{s}.csv")))
            .assert()
            .success();
        args.extend(["--model".to_owned(), model.display().to_string()]);
    }
    args.extend([
        d.join("rnd_walk.csv").display().to_string(),
        "--json".into(),
        "--online".into(),
    ]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, err) = with_closed_pipe(&args, 600);
    assert_eq!((code, err.as_str()), (Some(0), ""));
}

/// The resident memory of a running process, in kilobytes.
fn rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
fn a_huge_run_streams_to_the_file_in_bounded_memory() {
    if !Path::new("/proc/self/status").exists() {
        return; // no way to read another process's memory here
    }
    let dir = tempfile::tempdir().unwrap();
    for (cmd, extra) in [("simulate", None), ("run", Some("model"))] {
        let out = dir.path().join(format!("{cmd}.csv"));
        let mut args: Vec<String> = vec![cmd.into(), "--steps".into(), "99999999999".into()];
        if extra.is_some() {
            let model = dir.path().join("walk.json");
            let trace = dir.path().join("walk_trace.csv");
            lfo()
                .args(["simulate", "--strategy", "walk", "--out"])
                .arg(&trace)
                .assert()
                .success();
            lfo()
                .args(["train", "--learner", "dt", "--out"])
                .arg(&model)
                .arg(&trace)
                .assert()
                .success();
            args.extend(["--model".into(), model.display().to_string()]);
        }
        args.extend(["--out".into(), out.display().to_string()]);
        let mut child = Process::new(bin())
            .args(&args)
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        let running = child.try_wait().unwrap().is_none();
        let rss = rss_kb(child.id());
        let _ = child.kill();
        let _ = child.wait();
        assert!(running, "{cmd}: the process ended (an allocation abort?)");
        let rss = rss.unwrap();
        assert!(rss < 100_000, "{cmd}: {rss} kB resident");
        assert!(!out.exists(), "{cmd}: unfinished output visible");
    }
    // A picture needs the whole path: refused up front, with nothing written.
    let out = dir.path().join("p.csv");
    let e = refusal(
        lfo()
            .args(["simulate", "--steps", "99999999999", "--png"])
            .arg(dir.path().join("p.png"))
            .arg("--out")
            .arg(&out),
    );
    assert!(e.contains("at most 10000000 can be drawn"), "{e}");
    assert!(!out.exists());
}

#[test]
fn a_map_too_large_is_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.txt");
    let e = refusal(
        lfo()
            .args([
                "maps", "random", "--rows", "100000", "--cols", "100000", "--out",
            ])
            .arg(&out),
    );
    assert!(
        e.contains("100000 x 100000 cells is too large: at most 16777216 cells"),
        "{e}"
    );
    assert!(!out.exists());
}

#[test]
fn unknown_config_keys_are_reported_on_their_own_line() {
    let dir = tempfile::tempdir().unwrap();
    let printed = lfo()
        .args(["reproduce", "--print-config"])
        .output()
        .unwrap()
        .stdout;
    let printed = String::from_utf8(printed).unwrap();
    let line = 1 + printed
        .lines()
        .position(|l| l.starts_with("group2 ="))
        .unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(&path, printed.replace("group2 =", "gruop2 =")).unwrap();
    let e = refusal(
        lfo()
            .args(["reproduce", "--print-config", "--config"])
            .arg(&path),
    );
    assert!(
        e.contains(&format!("c.toml:{line}: unknown field `gruop2`")),
        "line {line}: {e}"
    );
}

/// `MemoryModel` is checked as it is read (`serde(try_from)`): 20 perceptions panicked in the
/// count store before, 0 in the transducer.
#[test]
fn memory_models_out_of_range_in_a_config_are_clean_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (perceptions, actions) in [(26, 0), (0, 1)] {
        let path = dir.path().join("bad.toml");
        std::fs::write(
            &path,
            format!(
                "[protocol]\nsteps = 20\ngroup1 = 1\ngroup2 = 1\n\n[recognition]\nkinds = \
                 [\"transducer\", \"pfa\"]\n\n[[recognition.memories]]\nperceptions = \
                 {perceptions}\nactions = {actions}\n\n[cloning]\nlearners = [\"pfa\"]\n"
            ),
        )
        .unwrap();
        let out = dir.path().join("o");
        let e = refusal(
            lfo()
                .args(["reproduce", "--quiet", "--config"])
                .arg(&path)
                .arg("--out")
                .arg(&out),
        );
        assert!(e.contains("bad.toml:"), "{e}");
        assert!(!out.exists());
    }
}

#[test]
fn a_failed_command_leaves_no_output_behind() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let trace = d.join("t.csv");
    for png in [d.join("missing/x.png"), PathBuf::from("/proc/x.png")] {
        if png.starts_with("/proc") && !Path::new("/proc").is_dir() {
            continue;
        }
        refusal(
            lfo()
                .args(["simulate", "--out"])
                .arg(&trace)
                .arg("--png")
                .arg(&png),
        );
        assert_eq!(files_in(d), Vec::<String>::new(), "--png {}", png.display());
    }

    // An output that is one of the inputs, or two outputs on one file: refused, input untouched.
    lfo()
        .args(["simulate", "--steps", "200", "--out"])
        .arg(&trace)
        .assert()
        .success();
    let before = std::fs::read(&trace).unwrap();
    let e = refusal(lfo().args(["train", "--out"]).arg(&trace).arg(&trace));
    assert!(e.contains("is also an input of this command"), "{e}");
    let same_by_another_name = d.join(".").join("t.csv");
    let e = refusal(
        lfo()
            .args(["train", "--out"])
            .arg(&same_by_another_name)
            .arg(&trace),
    );
    assert!(e.contains("is also an input"), "{e}");
    assert_eq!(std::fs::read(&trace).unwrap(), before);
    let e = refusal(
        lfo()
            .args(["simulate", "--out"])
            .arg(d.join("a.png"))
            .arg("--png")
            .arg(d.join("a.png")),
    );
    assert!(e.contains("are the same file"), "{e}");
    let map = d.join("m.txt");
    std::fs::write(&map, "#####\n#...#\n#####\n").unwrap();
    let e = refusal(
        lfo()
            .args(["simulate", "--map"])
            .arg(&map)
            .arg("--out")
            .arg(&map),
    );
    assert!(e.contains("is also an input"), "{e}");
    let e = refusal(lfo().args(["maps", "convert"]).arg(&map).arg(&map));
    assert!(e.contains("is also an input"), "{e}");
    assert_eq!(
        std::fs::read_to_string(&map).unwrap(),
        "#####\n#...#\n#####\n"
    );
    assert_eq!(files_in(d), ["m.txt", "t.csv"]);
}

#[test]
fn a_missing_output_directory_is_named_by_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let trace = d.join("t.csv");
    lfo()
        .args(["simulate", "--steps", "100", "--out"])
        .arg(&trace)
        .assert()
        .success();
    let model = d.join("m.json");
    lfo()
        .args(["train", "--out"])
        .arg(&model)
        .arg(&trace)
        .assert()
        .success();
    let missing = d.join("nodir").join("sub");
    let expected = format!("directory {} does not exist", missing.display());
    let file = missing.join("x.csv");
    let commands: Vec<Vec<std::ffi::OsString>> = vec![
        vec!["simulate".into(), "--out".into(), file.clone().into()],
        vec![
            "simulate".into(),
            "--training-set".into(),
            "--out".into(),
            missing.join("set").into(),
        ],
        vec![
            "train".into(),
            "--out".into(),
            missing.join("m.json").into(),
            trace.clone().into(),
        ],
        vec![
            "run".into(),
            "--model".into(),
            model.clone().into(),
            "--out".into(),
            file.clone().into(),
        ],
        vec![
            "maps".into(),
            "random".into(),
            "--out".into(),
            missing.join("r.txt").into(),
        ],
        vec![
            "maps".into(),
            "convert".into(),
            "maze".into(),
            missing.join("r.txt").into(),
        ],
        vec![
            "maps".into(),
            "show".into(),
            "maze".into(),
            "--png".into(),
            missing.join("m.png").into(),
        ],
        vec![
            "reproduce".into(),
            "--quick".into(),
            "--out".into(),
            missing.join("out").into(),
        ],
    ];
    for args in commands {
        let e = refusal(lfo().args(&args));
        assert!(e.contains(&expected), "{args:?}: {e}");
        assert!(!e.contains(".lfo-"), "{args:?} names a temporary file: {e}");
    }
    assert!(!d.join("nodir").exists());
    let h = String::from_utf8(lfo().arg("--help").output().unwrap().stdout).unwrap();
    assert!(h.contains("never the folders above it"), "{h}");
}

#[test]
fn bad_files_are_named_and_recognised_for_what_they_are() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut garbage = b"step,up,down,left,right,action\n0,1,0,1,0,up\n".to_vec();
    let offset = garbage.len();
    garbage.extend([0xff, 0xfe, 0x00, 0x81, b'\n']);
    let bin = d.join("garbage.csv");
    std::fs::write(&bin, &garbage).unwrap();
    let expected = format!("garbage.csv: not UTF-8 text (invalid byte at offset {offset})");
    let e = refusal(lfo().arg("validate").arg(&bin));
    assert!(e.contains(&expected), "{e}");
    let e = refusal(
        lfo()
            .args(["train", "--out"])
            .arg(d.join("m.json"))
            .arg(&bin),
    );
    assert!(e.contains(&expected), "{e}");

    // A map with no free cell, given to validate or maps show.
    let full = d.join("full.txt");
    std::fs::write(&full, "#####\n#####\n").unwrap();
    for args in [vec!["validate"], vec!["maps", "show"]] {
        let e = refusal(lfo().args(&args).arg(&full));
        assert!(e.contains("full.txt: no free cell"), "{args:?}: {e}");
    }

    // A model file where a trace belongs.
    let trace = d.join("t.csv");
    lfo()
        .args(["simulate", "--steps", "100", "--out"])
        .arg(&trace)
        .assert()
        .success();
    let model = d.join("m.json");
    lfo()
        .args(["train", "--label", "me", "--out"])
        .arg(&model)
        .arg(&trace)
        .assert()
        .success();
    let v = lfo().arg("validate").arg(&model).output().unwrap();
    let v = String::from_utf8(v.stdout).unwrap();
    assert!(v.contains("ok: lfo model file (pfa 'me'"), "{v}");
    let e = refusal(
        lfo()
            .args(["train", "--out"])
            .arg(d.join("x.json"))
            .arg(&model),
    );
    assert!(
        e.contains("m.json:1: this starts like JSON (an lfo model file?), not a trace"),
        "{e}"
    );
}

#[test]
fn bad_arguments_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let trace = d.join("t.csv");
    lfo()
        .args(["simulate", "--steps", "100", "--out"])
        .arg(&trace)
        .assert()
        .success();
    let (a, b) = (d.join("a.json"), d.join("b.json"));
    for m in [&a, &b] {
        lfo()
            .args(["train", "--label", "same", "--out"])
            .arg(m)
            .arg(&trace)
            .assert()
            .success();
    }
    let e = refusal(
        lfo()
            .args(["recognize", "--model"])
            .arg(&a)
            .arg("--model")
            .arg(&b)
            .arg(&trace),
    );
    assert!(e.contains("are both labelled 'same'"), "{e}");
    for t in ["0", "1.5", "nan", "-1"] {
        let out = lfo()
            .args(["recognize", "--model"])
            .arg(&a)
            .arg(&trace)
            .arg(format!("--threshold={t}"))
            .output()
            .unwrap();
        let e = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{t}: {e}");
        assert!(e.contains("expected a probability in (0, 1]"), "{t}: {e}");
    }
    let out = lfo()
        .args(["reproduce", "--quick", "--threads", "0", "--out"])
        .arg(d.join("o"))
        .output()
        .unwrap();
    let e = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(2), "{e}");
    assert!(e.contains("expected a whole number of threads >= 1"), "{e}");
}

#[cfg(unix)]
#[test]
fn outputs_get_the_permissions_of_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
    let run = |umask: &str, out: &Path| {
        let status = Process::new("sh")
            .arg("-c")
            .arg(format!(
                "umask {umask} && exec \"$0\" simulate --steps 50 --out \"$1\""
            ))
            .arg(bin())
            .arg(out)
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
    };
    let out = dir.path().join("t.csv");
    run("022", &out);
    assert_eq!(mode(&out), 0o644);
    let other = dir.path().join("u.csv");
    run("027", &other);
    assert_eq!(mode(&other), 0o640);
    // A file that is replaced keeps its mode.
    std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o600)).unwrap();
    run("022", &out);
    assert_eq!(mode(&out), 0o600);
}

#[test]
fn bad_schema_files_and_feature_lists_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = |n: &str| dir.path().join(n).display().to_string();
    std::fs::write(path("t.csv"), "step,bump,action\n0,no,fwd\n1,yes,fwd\n").unwrap();
    std::fs::write(path("bad.toml"), "name = \"x\"\nactions = [\"fwd\"]\n").unwrap();
    let e = refusal(
        lfo()
            .args(["evaluate", "mc-distance", "--schema", &path("bad.toml")])
            .args([path("t.csv"), path("t.csv")]),
    );
    assert!(e.contains("bad.toml") && e.contains("bad schema"), "{e}");
    let e = refusal(
        lfo()
            .args(["evaluate", "mc-distance", "--features", "bump,dirt"])
            .args([path("t.csv"), path("t.csv")]),
    );
    assert!(
        e.contains("t.csv:1: column 'dirt' (named by --features) missing"),
        "{e}"
    );
    let e = refusal(
        lfo()
            .args(["train", "--out", &path("m.json"), "--features", "step"])
            .arg(path("t.csv")),
    );
    assert!(e.contains("--features names 'step'"), "{e}");
    assert!(!dir.path().join("m.json").exists());
}
