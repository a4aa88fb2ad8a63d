//! The `fovservo` command line as a library: each subcommand's arguments and
//! `run`, the reports and the plots. The binary (`src/main.rs`) only parses
//! the arguments and dispatches; keeping the rest here lets tests and fuzz
//! targets call the same code.

// The argument structs' doc comments are also the `--help` text, where
// `<scenario>` is a placeholder, not an HTML tag.
#![allow(rustdoc::invalid_html_tags)]

pub mod cmd;
pub mod human;
pub mod output;
pub mod plot;
pub mod report;
