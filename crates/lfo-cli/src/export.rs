//! `lfo export`: a trained model in another tool's format.

use anyhow::{Result, bail};
use clap::Subcommand;
use lfo::learn::AnyModel;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum ExportCommand {
    /// A stochastic Mealy machine (a model of `lfo train --learner smm`) as a Graphviz dot graph
    /// on standard output: states, and transitions labelled perception/action:probability.
    Dot {
        /// The model file.
        model: PathBuf,
    },
}

pub fn run(cmd: ExportCommand) -> Result<()> {
    match cmd {
        ExportCommand::Dot { model } => {
            let loaded = AnyModel::load(&model)?;
            let AnyModel::Smm(smm) = &loaded else {
                bail!(
                    "{}: a {} model has no states to draw; `lfo export dot` takes an smm model \
                     (lfo train --learner smm)",
                    model.display(),
                    loaded.kind()
                );
            };
            print!("{}", smm.to_dot());
            Ok(())
        }
    }
}
