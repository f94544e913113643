//! `lfo`: the command line. It parses arguments, calls the library and prints; the library decides.

/// `print!` and `println!` in this crate write through [`stdout::write`], which never panics: a
/// closed pipe (`lfo maps list | head -1`) ends the program quietly with exit 0, as ripgrep does.
/// Defined before the modules so that they all use it; every command commits its files before it
/// prints, so nothing is left half-done by the exit.
macro_rules! print {
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!($($arg)*))
    };
}

/// See [`print!`].
macro_rules! println {
    () => {
        $crate::stdout::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

mod convert;
mod experiment;
mod export;
mod learn;
mod maps;
mod output;
mod print;
mod recognize;
mod reproduce;
mod segment;
mod simulate;
mod stdout;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Learning from observation on the Roomba grid world: simulate strategies, recognise behaviours,
/// clone them, and reproduce the thesis's experiments.
#[derive(Parser)]
#[command(name = "lfo", version, about, long_about = None, propagate_version = true,
    after_help = OUTPUT_RULES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run every experiment of the thesis and write a report beside it (the main job).
    Reproduce(reproduce::ReproduceArgs),
    /// List, show, generate and convert maps.
    #[command(subcommand)]
    Maps(maps::MapsCommand),
    /// Run a strategy on a map and write its trace (or the thesis's whole training set).
    Simulate(simulate::SimulateArgs),
    /// Check a map or trace file and say what is wrong, with line numbers.
    Validate(simulate::ValidateArgs),
    /// Learn a behaviour from traces of any schema: an automaton or a classifier.
    Train(learn::TrainArgs),
    /// Let a trained model act on a map and record its trace (a cloned agent).
    Run(learn::RunArgs),
    /// Measure a model: predictive accuracy, or Monte Carlo distance between two traces.
    #[command(subcommand)]
    Evaluate(learn::EvaluateCommand),
    /// Tell which of several trained automata a trace is closest to (behaviour recognition).
    Recognize(recognize::RecognizeArgs),
    /// Tell which of several trained behaviours was active when (segmentation of a switching agent).
    Segment(segment::SegmentArgs),
    /// Run one of the thesis's experiments and print its tables beside the thesis's.
    #[command(subcommand)]
    Experiment(experiment::ExperimentCommand),
    /// Write a trained model in another format (dot: a state machine's graph).
    #[command(subcommand)]
    Export(export::ExportCommand),
    /// Convert a trace file between CSV and Parquet (the output's extension says which).
    Convert(convert::ConvertArgs),
}

/// How every command writes its files (`lfo --help`).
const OUTPUT_RULES: &str = "\
Outputs: every file is written whole or not at all (a temporary file beside it, then a rename), and a
command with several outputs writes all of them or none. lfo creates the file or the output folder
you name (reproduce --out, simulate --training-set --out) but never the folders above it: those must
exist. No output may be one of the command's inputs. New files get the permissions of your umask.";

/// The most steps `--png` draws: the picture keeps every position in memory (8 bytes a step).
const MAX_DRAWN_STEPS: usize = 10_000_000;
/// The most cells `--png` draws (1024 x 1024): a picture has at least 3 x 3 pixels per cell.
const MAX_DRAWN_CELLS: usize = 1 << 20;

/// Refuses, before any work, a picture too large to draw.
fn check_drawable(map: &lfo::world::Map, steps: usize) -> anyhow::Result<()> {
    let cells = map.rows() * map.cols();
    if cells > MAX_DRAWN_CELLS {
        anyhow::bail!(
            "--png: map '{}' has {cells} cells; at most {MAX_DRAWN_CELLS} can be drawn",
            map.name()
        );
    }
    if steps > MAX_DRAWN_STEPS {
        anyhow::bail!(
            "--png: {steps} steps; at most {MAX_DRAWN_STEPS} can be drawn (leave out --png to \
             record any number)"
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reproduce(args) => reproduce::run(args),
        Command::Maps(cmd) => maps::run(cmd),
        Command::Simulate(args) => simulate::run(args),
        Command::Validate(args) => simulate::validate(args),
        Command::Experiment(cmd) => experiment::run(cmd),
        Command::Recognize(args) => recognize::run(args),
        Command::Segment(args) => segment::run(args),
        Command::Train(args) => learn::train_cmd(args),
        Command::Run(args) => learn::run_cmd(args),
        Command::Evaluate(cmd) => learn::evaluate_cmd(cmd),
        Command::Export(cmd) => export::run(cmd),
        Command::Convert(args) => convert::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lfo: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
