//! `fovservo simulate SCENARIO|PRESET [--out DIR] [--set key=value ...]`.

use std::io::{self, IsTerminal};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use fovservo_sim::closed_loop::{DenseTrace, Observer, RunError, RunResult, Start};
use fovservo_sim::scenario::{RigModel, StereoSimulation};
use fovservo_sim::{AnyScenario, Law, Model, Scenario, ScenarioOf, Simulation};

use crate::cmd::args::{ReportArgs, RunArgs};
use crate::output::{fail, finish, push_wrote, signals, EXIT_INVALID};
use crate::plot;
use crate::report::{self, Run};

use crate::plot::stereo::StereoTrajectory;
use fovservo::stereo::StereoPullback;
use fovservo::NavigationFunction;
use fovservo_sim::stereo::StereoScenario;

/// Arguments of `fovservo simulate`.
#[derive(clap::Args)]
#[command(
    after_help = "Writes trace.csv, summary.json and plots (task, image, time; SVG and PNG) to DIR.\n\
Examples:\n  fovservo simulate paper-case1\n  fovservo scenarios show paper-case1 > my.toml\n  fovservo simulate my.toml --set controller.alpha=50 --set sim.t_end=30"
)]
pub struct Args {
    /// A scenario file or a built-in preset (see `fovservo scenarios`).
    pub scenario: String,
    /// The output folder and the overrides.
    #[command(flatten)]
    pub run: RunArgs,
    /// What it prints and plots.
    #[command(flatten)]
    pub report: ReportArgs,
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
///
/// # Errors
/// A message: the file cannot be read, a `--set` argument is malformed
/// (named, with what a value may be), or the scenario is invalid.
pub fn load_any(name: &str, sets: &[String]) -> Result<AnyScenario, String> {
    if crate::cmd::panda::is_preset(name) && !std::path::Path::new(name).exists() {
        return Err(crate::cmd::panda::not_a_scenario(name));
    }
    note_shadowed_file(name);
    if sets.is_empty() {
        return AnyScenario::load(name).map_err(|e| e.to_string());
    }
    let source = fovservo_sim::scenario::source_of(name).map_err(|e| e.to_string())?;
    let mut table: toml::Table = toml::from_str(&source).map_err(|e| {
        format!(
            "{name}: invalid scenario file: {}",
            fovservo_sim::scenario::toml_error(&e, &source)
        )
    })?;
    for s in sets {
        apply_set(&mut table, s)?;
    }
    let text = toml::to_string(&table).map_err(|e| e.to_string())?;
    // Type errors: the key and value from the re-serialised line, without
    // its line number (the user's file has other lines).
    if let Err(e) = toml::from_str::<fovservo_sim::scenario::ScenarioFile>(&text) {
        return Err(format!("{name} with --set: {}", type_error_after_set(&e, &text)));
    }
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

/// Applies one `--set KEY=VALUE` to a scenario table.
///
/// # Errors
/// A message naming the argument.
pub fn apply_set(table: &mut toml::Table, s: &str) -> Result<(), String> {
    let (key, value) = s
        .split_once('=')
        .ok_or_else(|| format!("--set {s:?}: expected KEY=VALUE, e.g. --set controller.gain=2"))?;
    let parsed = if value.trim().is_empty() {
        None
    } else {
        Some(set_value(s, value.trim())?)
    };
    let mut parts: Vec<&str> = key.trim().split('.').collect();
    let last = parts
        .pop()
        .filter(|l| !l.is_empty())
        .ok_or_else(|| format!("--set {s:?}: empty key"))?;
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("--set {s:?}: empty table name in {key:?}"));
    }
    let mut node = table;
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
    Ok(())
}

/// A `--set` value: a TOML value (a number, `true`, a quoted string, an
/// array, an inline table), or a bare word such as `nf` or `point-mass`
/// (the shell strips the quotes of `kind="nf"`), which is a string.
fn set_value(arg: &str, value: &str) -> Result<toml::Value, String> {
    if let Ok(mut t) = toml::from_str::<toml::Table>(&format!("v = {value}")) {
        if t.len() == 1 {
            if let Some(v) = t.remove("v") {
                return Ok(v);
            }
        }
    }
    let bare_word = value.starts_with(|c: char| c.is_ascii_alphabetic())
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if bare_word {
        return Ok(toml::Value::String(value.to_string()));
    }
    let integer = value.trim_start_matches(['+', '-']);
    if !integer.is_empty() && integer.bytes().all(|b| b.is_ascii_digit()) {
        return Err(format!(
            "--set {arg:?}: {value} is outside the range of a TOML integer ({} to {}); write it as a float (e.g. 1e19) if the key takes one",
            i64::MIN,
            i64::MAX
        ));
    }
    Err(format!(
        "--set {arg:?}: {:?} is not a TOML value; give a number (2, 0.5, 1e-3), true or false, a quoted string \
         ('name=\"x\"' in the shell), an array ([0.3, 3.0]) or an inline table ({{ x = 1.0, y = 0.0 }})",
        clip(value, 80)
    ))
}

/// The start of `s`, at most `n` characters, with `…` when cut.
pub fn clip(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(n).collect::<String>())
    }
}

/// A TOML type error in the scenario rebuilt from `--set`: its message and
/// the offending `key = value` line with its table, never a line number
/// (the lines are not the user's).
fn type_error_after_set(e: &toml::de::Error, text: &str) -> String {
    let message = e.message().trim().to_string();
    let Some(before) = e.span().and_then(|sp| text.get(..sp.start)) else {
        return message;
    };
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text[start..].lines().next().unwrap_or("").trim();
    let table = before[..start]
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('['))
        .map(|t| format!("{} ", t.trim()))
        .unwrap_or_default();
    format!("{message} (at {table}{})", clip(line, 80))
}

/// A bare preset name wins over a file of that name in the current folder;
/// say so on stderr, and how to use the file.
fn note_shadowed_file(name: &str) {
    if fovservo_sim::presets::get(name).is_some() && Path::new(name).exists() {
        eprintln!(
            "note: using the built-in preset {name}; a file of that name is here too: give ./{name} to use the file"
        );
    }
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

/// What `simulate` needs of a simulation, on either rig (`N`: 2 planar,
/// 3 the stereo pair): one body ([`simulate`]) serves both, and one writer
/// ([`report::trace_csv`], [`report::summary_json`]) the files.
pub trait Simulated<const N: usize> {
    /// The validated geometry and NF of the rig.
    type Model;
    /// The starts.
    fn starts(&self) -> &[Start<N>];
    /// The law.
    fn law(&self) -> Law<N>;
    /// Runs one start into `trace` (a [`DenseTrace`] for plots).
    ///
    /// # Errors
    /// As the closed loop's run.
    fn traced(&self, start: Start<N>, trace: &mut impl Observer<N>) -> Result<RunResult<N>, RunError>;
    /// The plots of `runs`.
    ///
    /// # Errors
    /// A message when a plot cannot be written.
    fn draw(
        &self,
        dir: &Path,
        scenario: &ScenarioOf<Self::Model>,
        runs: &[Run<N>],
    ) -> Result<Vec<PathBuf>, String>;
}

impl Simulated<2> for Simulation {
    type Model = Model;
    fn starts(&self) -> &[Start] {
        &self.starts
    }
    fn law(&self) -> Law {
        self.law
    }
    fn traced(&self, start: Start, trace: &mut impl Observer) -> Result<RunResult, RunError> {
        self.closed_loop().run(start, trace)
    }
    fn draw(&self, dir: &Path, scenario: &Scenario, runs: &[Run]) -> Result<Vec<PathBuf>, String> {
        draw(dir, scenario, self, runs)
    }
}

impl Simulated<3> for StereoSimulation {
    type Model = StereoPullback;
    fn starts(&self) -> &[Start<3>] {
        &self.starts
    }
    fn law(&self) -> Law<3> {
        self.law
    }
    fn traced(&self, start: Start<3>, trace: &mut impl Observer<3>) -> Result<RunResult<3>, RunError> {
        self.closed_loop().run(start, trace)
    }
    fn draw(&self, dir: &Path, sc: &StereoScenario, runs: &[Run<3>]) -> Result<Vec<PathBuf>, String> {
        let trajectories: Vec<StereoTrajectory> = runs
            .iter()
            .map(|r| StereoTrajectory {
                label: r.controller.clone(),
                color: plot::color_for(&r.controller, 0),
                samples: &r.trace,
                outcome: r.result.outcome,
            })
            .collect();
        draw_stereo(dir, sc, &self.law, &trajectories)
    }
}

/// Runs every start of a simulation, with a progress bar on a terminal for
/// runs longer than a second.
pub fn run_all<S: Simulated<N>, const N: usize>(sim: &S, quiet: bool) -> Result<Vec<Run<N>>, String> {
    let started = Instant::now();
    let starts = sim.starts();
    let bar = if !quiet && io::stderr().is_terminal() && starts.len() > 1 {
        let b = indicatif::ProgressBar::new(starts.len() as u64);
        b.set_draw_target(indicatif::ProgressDrawTarget::hidden());
        Some(b)
    } else {
        None
    };
    let mut runs = Vec::new();
    for (i, start) in starts.iter().enumerate() {
        let mut trace = DenseTrace::default();
        let result = sim
            .traced(*start, &mut trace)
            .map_err(|e| format!("start {i}: {e}"))?;
        runs.push(Run {
            controller: sim.law().name().to_string(),
            start: i,
            result,
            trace: trace.samples,
            dense: trace.dense,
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

/// `fovservo simulate` on a validated scenario of either rig, its output
/// folder named `name` unless `--out` says otherwise.
pub fn simulate<M, P, const N: usize>(args: &Args, sc: &ScenarioOf<M>, name: &str) -> ExitCode
where
    M: RigModel<Simulation = Simulation<M, P, N>> + report::RigInfo<N>,
    Simulation<M, P, N>: Simulated<N, Model = M>,
{
    let sim = match sc.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let out = match args.run.out_dir(name) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let runs = match run_all(&sim, args.report.quiet) {
        Ok(r) => r,
        Err(e) => return interrupted_or(e),
    };
    let trace = report::trace_csv(&runs);
    let summary = serde_json::to_string_pretty(&report::summary_json(sc, &sim, &runs)).unwrap_or_default();
    let files = || -> Result<Vec<PathBuf>, String> {
        let mut written = vec![
            out.write("trace.csv", trace.as_bytes())?,
            out.write("summary.json", summary.as_bytes())?,
        ];
        if !args.report.no_plots {
            written.extend(sim.draw(out.path(), sc, &runs)?);
        }
        Ok(written)
    };
    let written = match files().and_then(|w| out.commit(&w)) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    let text = args.report.text(
        || format!("{summary}\n"),
        || {
            let mut s = report::table(&runs, &sim);
            s.push('\n');
            push_wrote(&mut s, &written);
            s
        },
    );
    finish(&text, ExitCode::SUCCESS)
}

/// The colour of the runs of controller `name` among runs of `names`: the
/// controller's own colour, its alternative when another controller's runs
/// come first.
pub fn run_color(names: &[&str], name: &str) -> plotters::style::RGBColor {
    let first_of_kind = names.iter().position(|n| *n == name).unwrap_or(0);
    let kind_index = names[..first_of_kind]
        .iter()
        .filter(|n| **n != name)
        .count()
        .min(1);
    plot::color_for(name, kind_index)
}

/// The energy level α the time plot shows for a run of `law`: the
/// second-order NF law's, none for the others.
fn energy_level<const N: usize>(law: &Law<N>) -> Option<f64> {
    match law {
        Law::NfSecond(l) => Some(l.alpha()),
        _ => None,
    }
}

/// The three plots of a set of runs.
pub fn draw(dir: &Path, scenario: &Scenario, sim: &Simulation, runs: &[Run]) -> Result<Vec<PathBuf>, String> {
    let name = scenario.file.name.clone().unwrap_or_else(|| "scenario".into());
    let names: Vec<&str> = runs.iter().map(|r| r.controller.as_str()).collect();
    let goal = sim.goal_image();
    let alpha = energy_level(&sim.law);
    let trajectories: Vec<plot::Trajectory> = runs
        .iter()
        .map(|r| plot::Trajectory {
            label: r.controller.clone(),
            color: run_color(&names, &r.controller),
            samples: &r.trace,
            dense: &r.dense,
            outcome: r.result.outcome,
            goal_image: goal,
            alpha: alpha.filter(|_| r.controller == sim.law.name()),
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
    if crate::cmd::panda::is_preset(&args.scenario) && !Path::new(&args.scenario).exists() {
        return crate::cmd::panda::run_simulate(&args);
    }
    let scenario = match load_any(&args.scenario, &args.run.set) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    // The command line stops on Ctrl-C and SIGTERM; the library functions
    // do not install process-wide handlers (a Python caller keeps its own).
    signals::stop_on_interrupt();
    match scenario {
        AnyScenario::Planar(s) => {
            let name = s.file.name.clone().unwrap_or_else(|| {
                Path::new(&args.scenario)
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("scenario")
                    .to_string()
            });
            simulate(&args, &s, &name)
        }
        AnyScenario::Stereo(s) => run_stereo(&s, &args),
    }
}

/// The exit of a run that failed: a stop by a signal says so (nothing was
/// written: a simulation's files are one set), anything else is an error.
pub fn interrupted_or(e: String) -> ExitCode {
    match signals::exit_code() {
        Some(code) => fail("interrupted; nothing was written", code),
        None => fail(e, 1),
    }
}

/// The plots of a set of stereo runs: the top and side views and both
/// camera images (`stereo_views`, `stereo_images`), and the time series
/// (`time`); a run of `law` shows its energy level α.
pub fn draw_stereo(
    dir: &Path,
    sc: &StereoScenario,
    law: &Law<3>,
    trajectories: &[StereoTrajectory],
) -> Result<Vec<PathBuf>, String> {
    let name = sc.name();
    let mut written = plot::stereo::stereo_plots_px(
        dir,
        "stereo",
        &name,
        &sc.model,
        trajectories,
        crate::plot::stereo::pixel_axes(&sc.file),
    )
    .map_err(|e| format!("plotting: {e}"))?;
    let goal = sc.model.image_nf().goal();
    let alpha = energy_level(law);
    let series: Vec<plot::TimeSeries> = trajectories
        .iter()
        .map(|t| plot::TimeSeries {
            label: t.label.clone(),
            color: t.color,
            alpha: alpha.filter(|_| t.label == law.name()),
            rows: t.samples.iter().map(|s| plot::TimeRow::of(s, goal)).collect(),
        })
        .collect();
    written.extend(
        plot::time_series_of(dir, "time", &format!("{name}: time series"), &series)
            .map_err(|e| format!("plotting: {e}"))?,
    );
    Ok(written)
}

/// `fovservo simulate` on a stereo scenario.
pub fn run_stereo(sc: &StereoScenario, args: &Args) -> ExitCode {
    simulate(args, sc, &sc.name())
}
