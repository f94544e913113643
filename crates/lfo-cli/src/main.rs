//! `lfo`: the command line. It parses arguments, calls the library and prints; the library decides.

mod experiment;
mod maps;
mod print;
mod recognize;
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
    /// List, show, generate and convert maps.
    #[command(subcommand)]
    Maps(maps::MapsCommand),
    /// Run a strategy on a map and write its trace (or the thesis's whole training set).
    Simulate(simulate::SimulateArgs),
    /// Check a map or trace file and say what is wrong, with line numbers.
    Validate(simulate::ValidateArgs),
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
        Command::Maps(cmd) => maps::run(cmd),
        Command::Simulate(args) => simulate::run(args),
        Command::Validate(args) => simulate::validate(args),
        Command::Experiment(cmd) => experiment::run(cmd),
        Command::Recognize(args) => recognize::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lfo: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
