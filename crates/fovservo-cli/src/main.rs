//! `fovservo`: visual servoing that never loses sight of its target.
//!
//! Subcommands are in `cmd/`; each returns an exit code.

use fovservo_cli::cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Binocular visual servoing with navigation functions that keep the feature
/// point inside both cameras' fields of view.
#[derive(Parser)]
#[command(name = "fovservo", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run the paper's Case 1 with the NF controller and the classical law side by side.
    Demo(cmd::demo::Args),
    /// Evaluate the camera map, NF and gradients at points read from stdin (JSON Lines).
    Eval(cmd::eval::Args),
    /// Check a rig against the hypotheses of Conjecture 2.1 and certify the box NF on it (stereo: the prism NF).
    CheckRig(cmd::check_rig::Args),
    /// Redraw the paper's Figure 1 (Case 1) or 2 (Case 2) with level sets and flows.
    Figure(cmd::figure::Args),
    /// List the built-in scenarios, or print one as TOML to copy and edit.
    Scenarios(cmd::scenarios::Args),
    /// Simulate a scenario (planar or 3-D stereo): trace.csv, summary.json and plots.
    Simulate(cmd::simulate::Args),
    /// Basin-of-attraction sweep: many starts over the safe set, in parallel.
    Sweep(cmd::sweep::Args),
    /// Combine sweep shards into one result.
    Merge(cmd::merge::Args),
    /// NF controllers against classical IBVS on the same starts, tuned alike.
    Compare(cmd::compare::Args),
    /// Outcome against the size of a calibration error, NF and classical.
    Robustness(cmd::robustness::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    fovservo_cli::output::signals::survive_file_size_limit();
    let Some(command) = cli.command else {
        // No subcommand: say what this is and where to start.
        use clap::CommandFactory;
        let mut help = Cli::command();
        let text = format!(
            "fovservo {} — visual servoing that keeps the target in view (N. J. Cowan, Binocular Visual\n\
             Servoing with a Limited Field of View). Start with `fovservo demo`.\n\n{}\n",
            env!("CARGO_PKG_VERSION"),
            help.render_help()
        );
        return fovservo_cli::output::finish(&text, ExitCode::SUCCESS);
    };
    match command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::CheckRig(a) => cmd::check_rig::run(a),
        Command::Figure(a) => cmd::figure::run(a),
        Command::Scenarios(a) => cmd::scenarios::run(a),
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Sweep(a) => cmd::sweep::run(a),
        Command::Merge(a) => cmd::merge::run(a),
        Command::Compare(a) => cmd::compare::run(a),
        Command::Robustness(a) => cmd::robustness::run(a),
    }
}
