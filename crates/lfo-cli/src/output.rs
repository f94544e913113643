//! What a command writes: every destination checked before any work, every file staged, then all
//! renamed into place together, so that a failed command leaves no output behind (the rules are
//! those of `lfo::fsio`, stated in `lfo --help`).

use anyhow::{Result, bail};
use lfo::fsio::{self, Staged};
use std::path::{Path, PathBuf};

/// The outputs of one command.
pub struct Outputs {
    /// The command's input files, resolved, with the path as given.
    inputs: Vec<(PathBuf, PathBuf)>,
    /// The outputs declared so far, resolved, with the path as given.
    targets: Vec<(PathBuf, PathBuf)>,
    staged: Vec<Staged>,
}

/// `name_or_path` as a file, when it names one (a map may also be a built-in name).
pub fn existing(name_or_path: &str) -> Option<&Path> {
    let p = Path::new(name_or_path);
    p.is_file().then_some(p)
}

impl Outputs {
    /// The outputs of a command that reads `inputs` (inputs that do not exist are left to their
    /// readers to name).
    pub fn new<'a>(inputs: impl IntoIterator<Item = &'a Path>) -> Outputs {
        Outputs {
            inputs: inputs
                .into_iter()
                .filter_map(|p| Some((p.canonicalize().ok()?, p.to_owned())))
                .collect(),
            targets: Vec::new(),
            staged: Vec::new(),
        }
    }

    /// Declares an output file before any work: its folder must exist, and it may be neither one of
    /// the inputs nor another output.
    pub fn declare(&mut self, path: &Path) -> Result<()> {
        fsio::check_output(path)?;
        let resolved = fsio::resolved(path)?;
        if let Some((_, input)) = self.inputs.iter().find(|(r, _)| *r == resolved) {
            bail!(
                "{}: is also an input of this command ({}): refusing to overwrite it; choose \
                 another output file",
                path.display(),
                input.display()
            );
        }
        if let Some((_, other)) = self.targets.iter().find(|(r, _)| *r == resolved) {
            bail!(
                "{} and {} are the same file: expected a different file for each output",
                other.display(),
                path.display()
            );
        }
        self.targets.push((resolved, path.to_owned()));
        Ok(())
    }

    /// Adds a staged output (one that was declared).
    pub fn stage(&mut self, staged: Staged) {
        self.staged.push(staged);
    }

    /// Stages `bytes` as the file `path`.
    pub fn stage_bytes(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        let staged = fsio::stage(path, |w| w.write_all(bytes).map_err(fsio::write_err(path)))?;
        self.stage(staged);
        Ok(())
    }

    /// Renames every staged output into place.
    pub fn commit(self) -> Result<()> {
        Ok(fsio::commit_all(self.staged)?)
    }
}
