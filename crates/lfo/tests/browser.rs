//! The HTML report in a real browser (issue 5, "Checks"): headless Debian `chromium` opens a
//! quick reproduction's report, takes a screenshot, and reports, through the page's own check script, how many
//! figures rendered; its log must show no console error. Chromium is optional for development, so
//! these tests are `#[ignore]`d: a plain `cargo test` lists them as ignored rather than passing
//! them unrun. `.ci/run` installs chromium and runs them with
//! `cargo test -p lfo --test browser -- --ignored`; run, they fail when chromium is missing.

use lfo::experiment::{ReproduceConfig, Silent, reproduce};
use lfo::report::{Report, reproduction_report, write_report};
use std::path::{Path, PathBuf};
use std::process::Command;

fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join("chromium"))
        .find(|p| p.is_file())
}

/// Runs chromium headless on `page` with `extra` flags, in a fresh profile; returns (stdout,
/// stderr).
fn run_chromium(chromium: &Path, page: &Path, extra: &[String]) -> (String, String) {
    let profile = tempfile::tempdir().unwrap();
    let out = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .args(extra)
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs");
    assert!(
        out.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Lines of chromium's log that report a page error.
fn console_errors(log: &str) -> Vec<&str> {
    log.lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught"))
        .collect()
}

/// The value of attribute `name` on the dumped `<html>` element.
fn html_attribute<'a>(dom: &'a str, name: &str) -> Option<&'a str> {
    let start = dom.find("<html")?;
    let tag = &dom[start..start + dom[start..].find('>')?];
    let key = format!("{name}=\"");
    let at = tag.find(&key)? + key.len();
    Some(&tag[at..at + tag[at..].find('"')?])
}

/// The report `lfo reproduce --quick` writes: every kind of figure and table it has.
fn quick_reproduction_report() -> Report {
    let config = ReproduceConfig::default().quick();
    let (results, timings) = reproduce(&config, &Silent).unwrap();
    reproduction_report(&results, Some(&timings)).unwrap()
}

/// The chromium to run; a test that was asked to run cannot pass without it.
fn require_chromium() -> PathBuf {
    chromium().expect(
        "chromium is not on PATH: install Debian's `chromium` (.ci/run does) to run the browser tests",
    )
}

#[test]
#[ignore = "needs chromium: cargo test -p lfo --test browser -- --ignored"]
fn the_report_renders_in_chromium_with_every_figure_and_no_error() {
    let chromium = require_chromium();
    let dir = tempfile::tempdir().unwrap();
    let report = quick_reproduction_report();
    write_report(dir.path(), &report).unwrap();
    let page = dir.path().join("index.html");

    let shot = dir.path().join("screenshot.png");
    let (_, log) = run_chromium(
        &chromium,
        &page,
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=1200,3000".to_owned(),
        ],
    );
    assert!(
        console_errors(&log).is_empty(),
        "console errors: {:?}",
        console_errors(&log)
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1200, 3000));
    let bytes_per_pixel = info.buffer_size() / (info.width * info.height) as usize;
    let mut colours: Vec<&[u8]> = buf[..info.buffer_size()].chunks(bytes_per_pixel).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(
        colours.len() > 50,
        "the screenshot looks blank ({} colours)",
        colours.len()
    );

    let (dom, log) = run_chromium(&chromium, &page, &["--dump-dom".to_owned()]);
    assert!(
        console_errors(&log).is_empty(),
        "console errors: {:?}",
        console_errors(&log)
    );
    let expected = report.figures().count().to_string();
    assert_eq!(
        html_attribute(&dom, "data-figures"),
        Some(expected.as_str()),
        "{dom:.400}"
    );
    assert_eq!(
        html_attribute(&dom, "data-figures-loaded"),
        Some(expected.as_str())
    );
}

/// The checks above can fail: a page with a script error and a broken image is caught.
#[test]
#[ignore = "needs chromium: cargo test -p lfo --test browser -- --ignored"]
fn chromium_checks_catch_errors_and_missing_figures() {
    let chromium = require_chromium();
    let dir = tempfile::tempdir().unwrap();
    let mut html = lfo::report::to_html(&Report {
        title: "broken".into(),
        ..Report::default()
    });
    html = html.replace(
        "</body>",
        "<img src=\"missing.png\"><script>undefinedFunction();</script></body>",
    );
    let page = dir.path().join("index.html");
    std::fs::write(&page, html).unwrap();
    let (dom, log) = run_chromium(&chromium, &page, &["--dump-dom".to_owned()]);
    assert!(
        !console_errors(&log).is_empty(),
        "the script error was not seen:\n{log}"
    );
    assert_eq!(html_attribute(&dom, "data-figures"), Some("1"));
    assert_eq!(html_attribute(&dom, "data-figures-loaded"), Some("0"));
}
