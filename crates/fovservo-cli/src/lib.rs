//! The `fovservo` command line as a library: each subcommand's arguments and
//! `run`, the reports and the plots. The binary (`src/main.rs`) only parses
//! the arguments and dispatches; keeping the rest here lets tests and fuzz
//! targets call the same code.

pub mod cmd;
pub mod output;
pub mod plot;
pub mod report;
