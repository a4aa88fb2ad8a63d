//! `fovservo simulate SCENARIO|PRESET [--out DIR] [--set key=value ...]`.

use std::io::{self, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use fovservo_sim::{AnyScenario, Law, Scenario, Simulation};

use crate::output::{fail, write_stdout, EXIT_INVALID};
use crate::plot;
use crate::report::{self, Run};

/// Arguments of `fovservo simulate`.
#[derive(clap::Args)]
#[command(
    after_help = "Writes trace.csv, summary.json and plots (task, image, time; SVG and PNG) to DIR.\n\
Examples:\n  fovservo simulate paper-case1\n  fovservo simulate my.toml --set controller.alpha=2 --set sim.t_end=30"
)]
pub struct Args {
    /// A scenario file or a built-in preset (see `fovservo scenarios`).
    pub scenario: String,
    /// Output folder [default: fovservo-out/<scenario name>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scenario key, e.g. `--set controller.gain=2` (a TOML value;
    /// `--set controller.alpha=` removes the key).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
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

/// Loads a scenario with `--set` overrides applied.
pub fn load_with_overrides(name: &str, sets: &[String]) -> Result<Scenario, String> {
    match load_any(name, sets)? {
        AnyScenario::Planar(s) => Ok(s),
        AnyScenario::Stereo(_) => Err(format!(
            "{name} is a stereo (3-D) scenario, which this command does not take; \
             simulate, sweep, compare, eval and check-rig do"
        )),
    }
}

/// Loads a planar or stereo scenario with `--set` overrides applied.
pub fn load_any(name: &str, sets: &[String]) -> Result<AnyScenario, String> {
    if sets.is_empty() {
        return AnyScenario::load(name).map_err(|e| e.to_string());
    }
    let source = match fovservo_sim::presets::get(name) {
        Some(s) => s.to_string(),
        None => std::fs::read_to_string(name).map_err(|e| format!("cannot read scenario {name:?}: {e}"))?,
    };
    let mut table: toml::Table =
        toml::from_str(&source).map_err(|e| format!("{name}: invalid scenario file: {e}"))?;
    for s in sets {
        let (key, value) = s
            .split_once('=')
            .ok_or_else(|| format!("--set {s:?}: expected KEY=VALUE, e.g. --set controller.gain=2"))?;
        let parsed: Option<toml::Value> = if value.trim().is_empty() {
            None
        } else {
            Some(match toml::from_str::<toml::Table>(&format!("v = {value}")) {
                Ok(mut t) => t.remove("v").expect("just parsed"),
                Err(_) => toml::Value::String(value.to_string()),
            })
        };
        let mut parts: Vec<&str> = key.trim().split('.').collect();
        let last = parts
            .pop()
            .filter(|l| !l.is_empty())
            .ok_or_else(|| format!("--set {s:?}: empty key"))?;
        let mut node = &mut table;
        for p in parts {
            node = node
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .ok_or_else(|| format!("--set {s:?}: {p} is not a table"))?;
        }
        match parsed {
            Some(v) => {
                node.insert(last.to_string(), v);
            }
            None => {
                node.remove(last);
            }
        }
    }
    let text = toml::to_string(&table).map_err(|e| e.to_string())?;
    // Line numbers would refer to the re-serialised text, not the user's file.
    AnyScenario::from_toml(&text)
        .map(AnyScenario::without_source)
        .map_err(|e| {
            format!(
                "{} (after --set)",
                fovservo_sim::ScenarioError { line: None, ..e }
            )
        })
}

/// A scenario with `--set` overrides and its validated simulation tables.
///
/// # Errors
/// The scenario error, as a message naming the key.
pub fn load_simulation(name: &str, sets: &[String]) -> Result<(Scenario, Simulation), String> {
    let scenario = load_with_overrides(name, sets)?;
    let sim = scenario.simulation().map_err(|e| e.to_string())?;
    Ok((scenario, sim))
}

/// Runs every start of a simulation, with a progress bar on a terminal for
/// runs longer than a second.
pub fn run_all(sim: &Simulation, quiet: bool) -> Result<Vec<Run>, String> {
    let lp = sim.closed_loop();
    let started = Instant::now();
    let bar = if !quiet && io::stderr().is_terminal() && sim.starts.len() > 1 {
        let b = indicatif::ProgressBar::new(sim.starts.len() as u64);
        b.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        Some(b)
    } else {
        None
    };
    let mut runs = Vec::new();
    for (i, start) in sim.starts.iter().enumerate() {
        let mut trace = Vec::new();
        let result = lp
            .run(*start, &mut trace)
            .map_err(|e| format!("start {}: {e}", i + 1))?;
        runs.push(Run {
            controller: sim.law.name().to_string(),
            start: i,
            result,
            trace,
        });
        if let Some(b) = &bar {
            if started.elapsed() > Duration::from_secs(1) && b.is_hidden() {
                b.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            }
            b.inc(1);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(runs)
}

/// Writes trace, summary and plots; returns the paths written.
pub fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    sim: &Simulation,
    runs: &[Run],
    plots: bool,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let trace = dir.join("trace.csv");
    report::write_atomic(&trace, report::trace_csv(runs).as_bytes())
        .map_err(|e| format!("{}: {e}", trace.display()))?;
    written.push(trace);
    let summary = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&report::summary_json(scenario, sim, runs))
        .map_err(|e| e.to_string())?;
    report::write_atomic(&summary, text.as_bytes()).map_err(|e| format!("{}: {e}", summary.display()))?;
    written.push(summary);
    if plots {
        written.extend(draw(dir, scenario, sim, runs)?);
    }
    Ok(written)
}

/// The three plots of a set of runs.
pub fn draw(dir: &Path, scenario: &Scenario, sim: &Simulation, runs: &[Run]) -> Result<Vec<PathBuf>, String> {
    let name = scenario.file.name.clone().unwrap_or_else(|| "scenario".into());
    let names: Vec<&str> = runs.iter().map(|r| r.controller.as_str()).collect();
    let goal = sim.goal_image();
    let alpha = |law: &Law| match law {
        Law::NfSecond(l) => Some(l.alpha()),
        _ => None,
    };
    let trajectories: Vec<plot::Trajectory> = runs
        .iter()
        .map(|r| {
            let first_of_kind = names.iter().position(|n| *n == r.controller).unwrap_or(0);
            let kind_index = names[..first_of_kind]
                .iter()
                .filter(|n| **n != r.controller)
                .count()
                .min(1);
            plot::Trajectory {
                label: r.controller.clone(),
                color: plot::color_for(&r.controller, kind_index),
                samples: &r.trace,
                outcome: r.result.outcome,
                goal_image: goal,
                alpha: if r.controller == sim.law.name() {
                    alpha(&sim.law)
                } else {
                    None
                },
            }
        })
        .collect();
    let mut out = Vec::new();
    let e = |e: Box<dyn std::error::Error>| format!("plotting: {e}");
    let arm = match &sim.plant {
        fovservo_sim::Plant::Arm(a) => Some(a),
        _ => None,
    };
    out.extend(
        plot::task_space(
            dir,
            "task",
            &sim.model,
            arm,
            &format!("{name}: task space"),
            &trajectories,
        )
        .map_err(e)?,
    );
    out.extend(
        plot::image_space(
            dir,
            "image",
            &sim.model,
            &format!("{name}: image space"),
            &trajectories,
        )
        .map_err(e)?,
    );
    out.extend(plot::time_series(dir, "time", &format!("{name}: time series"), &trajectories).map_err(e)?);
    Ok(out)
}

/// Runs `fovservo simulate`.
pub fn run(args: Args) -> ExitCode {
    let scenario = match load_any(&args.scenario, &args.set) {
        Ok(AnyScenario::Planar(s)) => s,
        Ok(AnyScenario::Stereo(s)) => return crate::cmd::stereo::simulate(&s, &args),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let sim = match scenario.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let runs = match run_all(&sim, args.quiet) {
        Ok(r) => r,
        Err(e) => return fail(e, 1),
    };
    let name = scenario.file.name.clone().unwrap_or_else(|| {
        Path::new(&args.scenario)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario")
            .to_string()
    });
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(&name));
    let written = match write_outputs(&dir, &scenario, &sim, &runs, !args.no_plots) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    let mut out = io::stdout().lock();
    let text = if args.json {
        let mut s =
            serde_json::to_string_pretty(&report::summary_json(&scenario, &sim, &runs)).unwrap_or_default();
        s.push('\n');
        s
    } else if args.quiet {
        String::new()
    } else {
        let mut s = report::table(&runs, &sim);
        s.push_str("\nwrote:\n");
        for w in &written {
            s.push_str(&format!("  {}\n", w.display()));
        }
        s
    };
    match write_stdout(&mut out, &text).and_then(|_| out.flush()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => fail(e, 1),
    }
}
