//! Option blocks that several commands share (flattened into their
//! `Args`): where a run writes and what it overrides, what it prints, and
//! where a sweep's starts come from. A command whose wording of a shared
//! option differs (its default output folder, say) says so with
//! `mut_arg` on its own `Args`.

use std::path::PathBuf;

use fovservo_sim::sweep::{self, Space, StartSpec};

use crate::output::OutDir;

/// The largest `--max-speed` \[m/s\] (as `start.velocity` in a scenario).
const MAX_SPEED: f64 = 1e3;

/// The output folder and the scenario overrides of a run (simulate, sweep,
/// compare, robustness).
#[derive(clap::Args, Clone, Default)]
pub struct RunArgs {
    /// Output folder [default: fovservo-out/<scenario name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scenario key, e.g. `--set controller.gain=2` (a TOML value;
    /// `--set controller.alpha=` removes the key).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl RunArgs {
    /// Creates the output folder: `--out`, or else `fovservo-out/<folder>`.
    ///
    /// # Errors
    /// As [`OutDir::create`].
    pub fn out_dir(&self, folder: &str) -> Result<OutDir, String> {
        OutDir::create_or_default(self.out.as_deref(), folder)
    }
}

/// What a run prints and whether it plots (simulate, sweep).
#[derive(clap::Args, Clone, Default)]
pub struct ReportArgs {
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
}

impl ReportArgs {
    /// What the run prints: `json()` with `--json`, nothing with
    /// `--quiet`, else `table()` (each made only when it is printed).
    pub fn text(&self, json: impl FnOnce() -> String, table: impl FnOnce() -> String) -> String {
        if self.json {
            json()
        } else if self.quiet {
            String::new()
        } else {
            table()
        }
    }
}

/// How many starts and the seed of the random ones (sweep, compare,
/// robustness).
#[derive(clap::Args, Clone)]
pub struct LayoutArgs {
    /// `random:N` or `grid:N`.
    #[arg(long, default_value = "random:1000")]
    pub starts: String,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Where a sweep's starts come from (sweep, compare).
#[derive(clap::Args, Clone)]
#[command(mut_arg("seed", |a| a.help("Seed of the random starts and velocities")))]
pub struct StartArgs {
    /// The layout and the seed.
    #[command(flatten)]
    pub layout: LayoutArgs,
    /// Uniform in `task` space or in `image` space (triangulated).
    #[arg(long, default_value = "task", value_parser = ["task", "image"])]
    pub space: String,
    /// Give each start a random velocity up to this speed, in m/s (second-order plants).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub max_speed: f64,
}

impl StartArgs {
    /// The validated specification; `order` is the plant's order.
    ///
    /// # Errors
    /// A message naming the bad argument.
    pub fn spec(&self, order: u8) -> Result<StartSpec, String> {
        let layout = sweep::parse_layout(&self.layout.starts)?;
        if !(self.max_speed.is_finite() && (0.0..=MAX_SPEED).contains(&self.max_speed)) {
            return Err(format!(
                "--max-speed {}: must be a number from 0 to {MAX_SPEED} [m/s]",
                fovservo_sim::scenario::short(self.max_speed)
            ));
        }
        if self.max_speed > 0.0 && order == 1 {
            return Err(
                "--max-speed needs a second-order plant: a kinematic plant has no start velocity".into(),
            );
        }
        Ok(StartSpec {
            layout,
            space: if self.space == "image" {
                Space::Image
            } else {
                Space::Task
            },
            seed: self.layout.seed,
            max_speed: self.max_speed,
        })
    }
}
