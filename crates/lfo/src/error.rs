//! The one error type of the library. Every reader reports the file, the line (when one is to blame)
//! and what it expected, so that a user can fix their input without reading our code.

use std::fmt;
use std::path::Path;

/// Everything that can go wrong in `lfo`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Input that does not follow the spec: a map, a trace, a model or a config file.
    #[error("{}", format_location(file, *line, message))]
    Format {
        /// The file (or `<stdin>`, `<memory>`) that holds the bad input.
        file: String,
        /// One-based line number, when a single line is to blame.
        line: Option<usize>,
        /// What was wrong, and what was expected instead.
        message: String,
    },
    /// A file could not be read or written. The cause is part of the message (not a `source()`),
    /// so that printing the error chain does not say it twice.
    #[error("{file}: {cause}")]
    Io { file: String, cause: std::io::Error },
    /// An argument or setting outside its allowed range (an unknown strategy name, zero steps...).
    #[error("{0}")]
    Invalid(String),
}

fn format_location(file: &str, line: Option<usize>, message: &str) -> String {
    match line {
        Some(line) => format!("{file}:{line}: {message}"),
        None => format!("{file}: {message}"),
    }
}

impl Error {
    /// A format error at a given line of a file.
    pub fn at(file: impl fmt::Display, line: usize, message: impl Into<String>) -> Self {
        Error::Format {
            file: file.to_string(),
            line: Some(line),
            message: message.into(),
        }
    }

    /// A format error about a file as a whole.
    pub fn in_file(file: impl fmt::Display, message: impl Into<String>) -> Self {
        Error::Format {
            file: file.to_string(),
            line: None,
            message: message.into(),
        }
    }

    pub fn io(file: &Path, source: std::io::Error) -> Self {
        Error::Io {
            file: file.display().to_string(),
            cause: source,
        }
    }

    /// The line this error names, if any (conformance tests check it).
    pub fn line(&self) -> Option<usize> {
        match self {
            Error::Format { line, .. } => *line,
            _ => None,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
