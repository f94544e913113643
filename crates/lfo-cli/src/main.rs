//! `lfo`: the command line. It parses arguments, calls the library and prints; the library decides.

mod experiment;
mod learn;
mod maps;
mod print;
mod recognize;
mod reproduce;
mod simulate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Learning from observation on the Roomba grid world: simulate strategies, recognise behaviours,
/// clone them, and reproduce the thesis's experiments.
#[derive(Parser)]
#[command(name = "lfo", version, about, long_about = None, propagate_version = true)]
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
    /// Learn a behaviour from traces: an automaton (pfa, transducer) or a classifier.
    Train(learn::TrainArgs),
    /// Let a trained model act on a map and record its trace (a cloned agent).
    Run(learn::RunArgs),
    /// Measure a model: predictive accuracy, or Monte Carlo distance between two traces.
    #[command(subcommand)]
    Evaluate(learn::EvaluateCommand),
    /// Tell which of several trained automata a trace is closest to (behaviour recognition).
    Recognize(recognize::RecognizeArgs),
    /// Run one of the thesis's experiments and print its tables beside the thesis's.
    #[command(subcommand)]
    Experiment(experiment::ExperimentCommand),
}

/// Writes a PNG file atomically.
fn write_png(path: &std::path::Path, bytes: &[u8]) -> anyhow::Result<()> {
    lfo::fsio::write_atomic(path, |w| {
        w.write_all(bytes).map_err(lfo::fsio::write_err(path))
    })?;
    eprintln!("wrote {}", path.display());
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
        Command::Train(args) => learn::train_cmd(args),
        Command::Run(args) => learn::run_cmd(args),
        Command::Evaluate(cmd) => learn::evaluate_cmd(cmd),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lfo: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
