//! Writing to stdout without panicking on a closed pipe (`fovservo … | head`),
//! and reporting errors on stderr.

use std::io::{self, Write};
use std::process::ExitCode;

/// Exit code for invalid scenarios and arguments.
pub const EXIT_INVALID: u8 = 2;

/// Writes `text` to stdout; `Ok(false)` when the reader has gone away.
pub fn write_stdout(out: &mut impl Write, text: &str) -> io::Result<bool> {
    match out.write_all(text.as_bytes()) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => Ok(false),
        Err(e) => Err(e),
    }
}

/// Prints `error: …` on stderr and returns the exit code.
pub fn fail(message: impl std::fmt::Display, code: u8) -> ExitCode {
    eprintln!("error: {message}");
    ExitCode::from(code)
}
