//! `fovservo scenarios [show NAME]`.

use std::process::ExitCode;

use fovservo_sim::presets;

use crate::output::{fail, finish, EXIT_INVALID};

/// Arguments of `fovservo scenarios`.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  fovservo scenarios\n  fovservo scenarios show paper-case1 > my.toml")]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
}

#[derive(clap::Subcommand)]
enum Action {
    /// Print a preset's TOML (redirect it to a file to start your own).
    Show {
        /// The preset's name (see `fovservo scenarios`).
        name: String,
    },
}

/// Runs the subcommand.
pub fn run(args: Args) -> ExitCode {
    let text = match args.action {
        None => {
            let mut s = String::from("Built-in scenarios (fovservo scenarios show NAME prints one):\n");
            for name in presets::names() {
                let d = presets::description(name).unwrap_or_default();
                s.push_str(&format!("  {name:<18} {d}\n"));
            }
            for (name, d) in crate::cmd::panda::DESCRIPTIONS {
                s.push_str(&format!("  {name:<18} {d}\n"));
            }
            s
        }
        Some(Action::Show { name }) if crate::cmd::panda::is_preset(&name) => {
            return fail(crate::cmd::panda::not_a_scenario(&name), EXIT_INVALID)
        }
        Some(Action::Show { name }) => match presets::get(&name) {
            Some(src) => src.to_string(),
            None => {
                return fail(
                    format!(
                        "no preset named {name:?}; the presets are: {}",
                        presets::names().join(", ")
                    ),
                    EXIT_INVALID,
                )
            }
        },
    };
    finish(&text, ExitCode::SUCCESS)
}
