//! Standard output that a closed pipe cannot turn into a panic (see `print!` in `main.rs`).

use std::io::{ErrorKind, Write};

/// Writes to stdout. When the reader has gone (`| head`), the program ends quietly with exit 0;
/// any other failure to write ends it with an error and exit 1.
pub fn write(args: std::fmt::Arguments<'_>) {
    if let Err(e) = std::io::stdout().lock().write_fmt(args) {
        if e.kind() == ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("lfo: error: writing to standard output: {e}");
        std::process::exit(1);
    }
}
