//! `lfo reproduce`: the main job. Every experiment of the thesis, a report beside it.

use anyhow::{Context as _, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use lfo::experiment::{
    LearnerColumn, Progress, ReproduceConfig, ReproduceResults, StrategyRow, Timings, reproduce,
};
use lfo::learn::{Encoding, LearnerKind};
use lfo::report::write_reproduction;
use std::io::IsTerminal;
use std::path::Path;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Duration;

#[derive(Args)]
pub struct ReproduceArgs {
    /// An experiment config (TOML; see --print-config). Default: the thesis's protocol.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the config that would run (the defaults, or --config's) as TOML, and stop.
    #[arg(long)]
    print_config: bool,
    /// A quick first look: 2 + 12 random maps, 500 observations per trace (the sensor study's
    /// training sizes shrunk with them).
    #[arg(long)]
    quick: bool,
    /// Override the config's strategies: `all` (every registered one), `thesis` (its six, the
    /// default) or names separated by commas (`walk,spiral,roomba`).
    #[arg(long)]
    strategies: Option<String>,
    /// Run the continuous world's study with every learner (about 3 s more on 2 cores; by
    /// default it runs pfa, transducer, ctx and dt, within 3 s).
    #[arg(long)]
    continuous: bool,
    /// Override the config's master seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder: results.json, timings.json, tables/, report.md, index.html, figures/ (created
    /// if missing; the folder above it must exist).
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Number of worker threads, at least 1 (default: one per core). The results do not depend on it.
    #[arg(long, value_parser = parse_threads)]
    threads: Option<usize>,
    /// No progress bars on stderr.
    #[arg(long)]
    quiet: bool,
}

/// One spinner per phase on stderr.
struct Bars {
    current: Mutex<Option<ProgressBar>>,
    enabled: bool,
}

impl Progress for Bars {
    fn start(&self, phase: &str) {
        if !self.enabled {
            return;
        }
        let bar = ProgressBar::new_spinner().with_message(phase.to_owned());
        bar.set_style(
            ProgressStyle::with_template("{spinner} {msg} {elapsed}").expect("a valid template"),
        );
        bar.enable_steady_tick(Duration::from_millis(100));
        *self.current.lock().expect("not poisoned") = Some(bar);
    }

    fn finish(&self, phase: &str, seconds: f64) {
        if let Some(bar) = self.current.lock().expect("not poisoned").take() {
            bar.finish_with_message(format!("{phase}: {seconds:.2} s"));
        }
    }
}

fn parse_threads(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("'{s}': expected a whole number of threads >= 1")),
    }
}

pub fn run(a: ReproduceArgs) -> Result<()> {
    let mut config = match &a.config {
        Some(path) => {
            let text = lfo::fsio::read_to_string(path)?;
            ReproduceConfig::from_toml(&text, &path.display().to_string())?
        }
        None => ReproduceConfig::default(),
    };
    if let Some(list) = &a.strategies {
        config.protocol.strategies = lfo::agents::StrategyKind::parse_list(list)
            .with_context(|| format!("--strategies '{list}'"))?;
    }
    let mut what = describe(&config, a.config.as_deref(), a.quick);
    if a.continuous {
        config = config.every_continuous_learner();
        what.push_str(", the continuous world with every learner");
    }
    if a.quick {
        config = config.quick();
    }
    if let Some(seed) = a.seed {
        config.protocol.seed = seed;
    }
    if a.print_config {
        print!("{}", config.to_toml());
        return Ok(());
    }
    // Before minutes of work: the output folder must be one we can create or fill.
    lfo::fsio::check_output_dir(&a.out)?;
    if let Some(n) = a.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting the number of threads")?;
    }
    let bars = Bars {
        current: Mutex::new(None),
        enabled: !a.quiet && std::io::stderr().is_terminal(),
    };
    let (results, mut timings) = reproduce(&config, &bars)?;

    bars.start("report");
    let report_seconds = write_reproduction(&a.out, &results, &mut timings)?;
    bars.finish("report", report_seconds);
    print_summary(&what, &results, &timings, &a.out);
    Ok(())
}

/// What ran, truthfully: the thesis's protocol only when the config is the default one (the seed
/// aside, which the summary prints), otherwise the user's file.
fn describe(config: &ReproduceConfig, file: Option<&Path>, quick: bool) -> String {
    let mut unseeded = config.clone();
    unseeded.protocol.seed = ReproduceConfig::default().protocol.seed;
    let what = match file {
        Some(path) if unseeded != ReproduceConfig::default() => {
            format!("your config {}", path.display())
        }
        _ => "the thesis's protocol".to_owned(),
    };
    if quick {
        format!("a quick run of {what}")
    } else {
        what
    }
}

fn print_summary(what: &str, results: &ReproduceResults, timings: &Timings, out: &Path) {
    println!(
        "lfo reproduce: {what} (seed {})",
        results.config.protocol.seed
    );
    for run in &results.recognition.runs {
        if run.setting != lfo::experiment::RecognitionSetting::Default {
            continue;
        }
        println!(
            "  recognition, {} {}: {:.0}% of Testing Group 2 traces recognised (mean of the diagonal)",
            run.kind.name(),
            run.memory,
            100.0 * run.confusion_diagonal
        );
    }
    let onehot = results
        .cloning
        .runs
        .iter()
        .filter(|r| r.encoding == Encoding::OneHot);
    for run in onehot {
        if let Some(acc) = &run.accuracy {
            let cell = |c: LearnerColumn| {
                acc.get(StrategyRow::Mean, c)
                    .map_or("-".to_owned(), |v| format!("{v:.3}"))
            };
            println!(
                "  cloning, {}: mean accuracy pfa {}, dt {}, oracle {}",
                run.memory,
                cell(LearnerColumn::Learner(LearnerKind::Pfa)),
                cell(LearnerColumn::Learner(LearnerKind::Dt)),
                cell(LearnerColumn::Oracle)
            );
        }
    }
    let sensors = &results.sensors.recognition;
    for (r, sensor) in sensors.rows().iter().enumerate() {
        let cells: Vec<String> = sensors
            .cols()
            .iter()
            .zip(&sensors.cells()[r])
            .map(|(c, v)| format!("{} {v:.3}", lfo::experiment::Key::label(c)))
            .collect();
        println!("  sensors, {sensor}: recognition {}", cells.join(", "));
    }
    for f in &results.findings {
        println!("  [{}] {}", f.verdict, f.claim);
    }
    let phases: Vec<String> = timings
        .phases
        .iter()
        .map(|(p, s)| format!("{p} {s:.2} s"))
        .collect();
    println!(
        "  time: {} (total {:.2} s)",
        phases.join(", "),
        timings.total_seconds()
    );
    println!("  report: {}", out.join("index.html").display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_edited_config_is_not_called_the_thesis_protocol() {
        let file = Path::new("my.toml");
        let default = ReproduceConfig::default();
        assert_eq!(describe(&default, None, false), "the thesis's protocol");
        assert_eq!(
            describe(&default, Some(file), false),
            "the thesis's protocol"
        );
        let mut seeded = default.clone();
        seeded.protocol.seed = 7;
        assert_eq!(
            describe(&seeded, Some(file), false),
            "the thesis's protocol"
        );
        let mut edited = default.clone();
        edited.recognition.online_threshold = 0.9;
        assert_eq!(describe(&edited, Some(file), false), "your config my.toml");
        assert_eq!(
            describe(&edited, Some(file), true),
            "a quick run of your config my.toml"
        );
        assert_eq!(
            describe(&default, None, true),
            "a quick run of the thesis's protocol"
        );
    }
}
