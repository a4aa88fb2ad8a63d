//! `fovservo compare`: NF controllers against classical IBVS on the same
//! starts, plant, camera and limits (see `fovservo_sim::compare` for the
//! tuning). Writes `compare.json`, `compare.md` and overlay plots of
//! representative trajectories.

use std::fmt::Write as _;
use std::io::{self, IsTerminal};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use fovservo::ClassicalJacobian;
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::compare::Contender;
use fovservo_sim::sweep::{self, StartError, Starts, Summary, SweepLoop};
use serde_json::{json, Value};

use crate::cmd::args::{RunArgs, StartArgs};
pub use crate::cmd::rig::{start_margin, CompareRig, PlanarCompare, StereoCompare};
use crate::cmd::rig::{with_rig, RigJob};
use crate::cmd::sweep::summary_json;
use crate::output::{fail, finish, push_wrote, OutDir, EXIT_INVALID};
use crate::report::Run;

/// Arguments of `fovservo compare`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  fovservo compare paper-case1 --starts random:2000 --max-speed 1.0\n  fovservo compare sampled-case1 --starts random:1000",
    mut_arg("out", |a| a.help("Output folder [default: fovservo-out/<scenario>-compare]"))
)]
pub struct Args {
    /// A scenario file or a built-in preset.
    pub scenario: String,
    /// The starts.
    #[command(flatten)]
    pub start: StartArgs,
    /// The classical law's Jacobian.
    #[arg(long, default_value = "current", value_parser = ["current", "goal", "mean", "transpose"])]
    pub classical_jacobian: String,
    /// Give the classical velocity law the scenario's sampled-data shield too.
    #[arg(long)]
    pub shield_classical: bool,
    /// The output folder and the overrides.
    #[command(flatten)]
    pub run: RunArgs,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
    /// Run only these controllers, by their names in compare.md
    /// (comma-separated, e.g. nf-second-order,classical-pd) [default: all].
    #[arg(long, value_delimiter = ',', value_name = "NAMES")]
    pub controllers: Vec<String>,
}

/// One contender's runs over the starts `0..count`, stopped by `stop`
/// (`quiet`: no progress bar); `one(i)` gives start i's row and what else
/// the caller keeps of the run. The rows fold into the contender's summary
/// and [`Tally`] (with `margin(row)`, the start's FOV margin) and into the
/// starts `common` to all contenders; `each` sees every row too. Also
/// whether the stop cut it short.
///
/// # Errors
/// The first start that cannot be run.
pub fn run_contender<T: Send, const N: usize>(
    (count, stop, quiet): (usize, &AtomicBool, bool),
    common: &mut CommonStarts,
    one: impl Fn(usize) -> Result<Option<(sweep::Row<N>, T)>, StartError> + Sync,
    margin: impl Fn(&sweep::Row<N>) -> Option<f64>,
    mut each: impl FnMut(&sweep::Row<N>, &T),
) -> Result<(Summary<sweep::Row<N>>, Tally, bool), StartError> {
    let mut summary = Summary::default();
    let mut tally = Tally::default();
    let bar = crate::cmd::sweep::progress(quiet, count);
    let r = sweep::run_indexed(0..count, stop, one, |rows, done| {
        if let Some(b) = &bar {
            b.inc(done as u64);
        }
        for (row, kept) in rows {
            summary.add(row);
            common.add(row.index, row.outcome, row.time_to_converge);
            tally.add(row, margin(row));
            each(row, kept);
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    r.map(|stopped| (summary, tally, stopped))
}

/// Which of the `available` controllers (by name) `--controllers` keeps:
/// all when `wanted` is empty.
///
/// # Errors
/// A name that is not one of `available`, with the names allowed; a name
/// given twice.
pub fn chosen(available: &[&str], wanted: &[String]) -> Result<Vec<bool>, String> {
    if wanted.is_empty() {
        return Ok(vec![true; available.len()]);
    }
    let mut keep = vec![false; available.len()];
    for w in wanted {
        let name = w.trim();
        match available.iter().position(|a| *a == name) {
            Some(i) if keep[i] => {
                return Err(format!(
                    "--controllers: {name} is named twice; name each controller once"
                ))
            }
            Some(i) => keep[i] = true,
            None => {
                return Err(format!(
                    "--controllers: {name:?} is not a controller of this comparison; choose from {}",
                    available.join(", ")
                ))
            }
        }
    }
    Ok(keep)
}

/// Writes a comparison's `compare.json` (the report) and `compare.md` and
/// adds their staged paths to `written` (every rig's `compare`, the
/// Panda's too).
///
/// # Errors
/// As [`OutDir::write_all`].
pub fn write_report(
    outdir: &OutDir,
    report: &Value,
    md: &str,
    written: &mut Vec<PathBuf>,
) -> Result<(), String> {
    outdir.write_all(
        [
            (
                "compare.json",
                serde_json::to_string_pretty(report).unwrap_or_default(),
            ),
            ("compare.md", md.to_string()),
        ],
        written,
    )
}

fn pct(v: &Value, k: &str) -> String {
    format!("{:.2}", 100.0 * v["fractions"][k].as_f64().unwrap_or(0.0))
}

fn num(v: &Value) -> String {
    v.as_f64().map_or("–".into(), |x| format!("{x:.3}"))
}

/// The most starts for which `compare` keeps every start's time to
/// converge (8 bytes a start and controller) to give the median over the
/// starts every controller converged from.
pub const MAX_COMMON_STARTS: usize = 1_000_000;

/// Each controller's time to converge by start, for a like-for-like time to
/// goal: the median over the starts from which *every* controller
/// converged (the per-controller median is over different sets of starts
/// when one law converges from fewer).
pub struct CommonStarts {
    /// Per controller, per start: the time to converge, NaN when it did not.
    times: Vec<Vec<f64>>,
    starts: usize,
}

impl CommonStarts {
    /// For `starts` starts (kept up to [`MAX_COMMON_STARTS`]).
    pub fn new(starts: usize) -> Self {
        Self {
            times: Vec::new(),
            starts,
        }
    }

    /// Whether the starts are few enough to be kept.
    pub fn kept(&self) -> bool {
        self.starts <= MAX_COMMON_STARTS
    }

    /// A new controller's column.
    pub fn begin(&mut self) {
        if self.kept() {
            self.times.push(vec![f64::NAN; self.starts]);
        }
    }

    /// A start of the current controller.
    pub fn add(&mut self, index: usize, outcome: Outcome, time_to_converge: Option<f64>) {
        let t = match (outcome, time_to_converge) {
            (Outcome::Converged, Some(t)) => t,
            _ => return,
        };
        if let Some(cell) = self.times.last_mut().and_then(|c| c.get_mut(index)) {
            *cell = t;
        }
    }

    /// The starts every controller converged from, and each controller's
    /// median time over them (the ⌈n/2⌉-th smallest, as the other
    /// columns' medians); `None` when the starts were too many to keep.
    pub fn medians(&self) -> Option<(usize, Vec<Option<f64>>)> {
        if !self.kept() {
            return None;
        }
        let common: Vec<usize> = (0..self.starts)
            .filter(|&i| self.times.iter().all(|c| c[i].is_finite()))
            .collect();
        let medians = self
            .times
            .iter()
            .map(|c| {
                let mut t: Vec<f64> = common.iter().map(|&i| c[i]).collect();
                t.sort_by(f64::total_cmp);
                let n = t.len();
                (n > 0).then(|| t[(n - 1) / 2])
            })
            .collect();
        Some((common.len(), medians))
    }

    /// Adds `time_to_converge_common` to each controller's JSON entry.
    pub fn annotate(&self, entries: &mut [Value]) {
        let Some((n, medians)) = self.medians() else {
            for e in entries.iter_mut() {
                e["time_to_converge_common"] = json!({"starts": null, "p50": null,
                    "note": format!("not kept beyond {MAX_COMMON_STARTS} starts")});
            }
            return;
        };
        for (e, m) in entries.iter_mut().zip(medians) {
            e["time_to_converge_common"] = json!({"starts": n, "p50": m});
        }
    }
}

/// The `--classical-jacobian` choice (clap admits only the four names).
pub fn classical_jacobian(name: &str) -> ClassicalJacobian {
    match name {
        "goal" => ClassicalJacobian::Goal,
        "mean" => ClassicalJacobian::Mean,
        "transpose" => ClassicalJacobian::Transpose,
        _ => ClassicalJacobian::Current,
    }
}

/// One controller's entry of `compare.json`: its sweep summary without the
/// sweep-level keys, with its name, tuning, shield and whether it was
/// interrupted (shared with the Python package).
pub fn controller_json<R: crate::cmd::sweep::WorstJson>(
    summary: &Summary<R>,
    name: &str,
    tuning: &str,
    shield: bool,
    interrupted: bool,
) -> Value {
    let mut v = summary_json(summary, &json!({}));
    if let Some(o) = v.as_object_mut() {
        for key in ["sweep", "fovservo", "note"] {
            o.remove(key);
        }
        o.insert("name".into(), json!(name));
        o.insert("tuning".into(), json!(tuning));
        o.insert("shield".into(), json!(shield));
        o.insert("interrupted".into(), json!(interrupted));
    }
    v
}

/// The `failed_solves` entry of an optimisation-based law (CBF-QP, MPC):
/// infeasible or failed solves over all starts, how many starts had one,
/// and the fallback applied; `null` for the other laws.
pub fn failed_solves_json(fallback: Option<&str>, solves: u64, starts: u64) -> Value {
    match fallback {
        Some(f) => json!({"count": solves, "starts": starts, "fallback": f}),
        None => Value::Null,
    }
}

/// What `compare` adds to a controller's summary from its rows: the failed
/// solves of an optimisation-based law and the largest FOV margin lost (the
/// command line and the Python package share it, so their JSON agrees).
#[derive(Debug, Default, Clone, Copy)]
pub struct Tally {
    failed_solves: u64,
    starts_with_failures: u64,
    margin_lost: Option<f64>,
}

impl Tally {
    /// Counts one row; `start_margin` is the start's own FOV margin (see
    /// [`start_margin`]), against which the run's least margin is measured
    /// (rows that left the view are not counted).
    pub fn add<const N: usize>(&mut self, row: &sweep::Row<N>, start_margin: Option<f64>) {
        self.failed_solves += row.failed_solves as u64;
        self.starts_with_failures += u64::from(row.failed_solves > 0);
        let stayed = !matches!(
            row.outcome,
            Outcome::LeftFov | Outcome::BehindCamera | Outcome::IntegrationFailed
        );
        if let (true, Some(start)) = (stayed, start_margin) {
            if start.is_finite() && row.min_margin.is_finite() {
                let lost = (start - row.min_margin).max(0.0);
                self.margin_lost = Some(self.margin_lost.map_or(lost, |m| m.max(lost)));
            }
        }
    }

    /// Adds `failed_solves` (with the law's fallback) and
    /// `largest_fov_margin_lost` to a controller's entry.
    pub fn annotate(&self, entry: &mut Value, fallback: Option<&str>) {
        entry["failed_solves"] = failed_solves_json(fallback, self.failed_solves, self.starts_with_failures);
        entry["largest_fov_margin_lost"] = json!(self.margin_lost);
    }
}

fn failed_solves_cell(v: &Value) -> String {
    let f = &v["failed_solves"];
    match (f["count"].as_u64(), f["starts"].as_u64()) {
        (Some(c), Some(s)) => format!("{c} ({s} starts)"),
        _ => "–".into(),
    }
}

/// A column `compare.md` adds after the shared ones (the Panda's rank
/// loss and pixel margin).
pub struct ExtraColumn {
    /// The header.
    pub header: &'static str,
    /// The cell of a controller's entry.
    pub cell: fn(&Value) -> String,
}

/// `compare.md`, which `compare` also prints: the command, the table of
/// every controller's entry in `results` (the planar, stereo and Panda
/// comparisons share it; `extra` columns after the shared ones), what the
/// columns mean and each law's tuning.
pub fn markdown(
    title: &str,
    args: &Args,
    results: &[Value],
    common: &CommonStarts,
    extra: &[ExtraColumn],
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {title}\n");
    let _ = writeln!(
        md,
        "Command: `fovservo compare {} --starts {} --seed {} --space {} --max-speed {} --classical-jacobian {}{}{}`\n",
        args.scenario,
        args.start.layout.starts,
        args.start.layout.seed,
        args.start.space,
        args.start.max_speed,
        args.classical_jacobian,
        if args.shield_classical { " --shield-classical" } else { "" },
        args.run.set.iter().map(|s| format!(" --set {s}")).collect::<String>()
            + &if args.controllers.is_empty() {
                String::new()
            } else {
                format!(" --controllers {}", args.controllers.join(","))
            }
    );
    let _ = writeln!(
        md,
        "| controller | starts | converged % | left FOV % | behind camera % | time limit % | integration failed % | time to converge, median [s] | median where all converged [s] | 95th pct [s] | largest FOV margin lost | path ratio, median | certified starts | exits among certified | failed solves |{}",
        extra.iter().map(|c| format!(" {} |", c.header)).collect::<String>()
    );
    let _ = writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|{}",
        "---|".repeat(extra.len())
    );
    for v in results {
        let cert = &v["certificate"];
        let certified = cert["held"].as_u64().unwrap_or(0) + cert["failed"].as_u64().unwrap_or(0);
        let (held, exits) = if certified > 0 {
            let raised = cert["raised_alpha"].as_u64().unwrap_or(0);
            (
                if raised > 0 {
                    format!("{} ({raised} with raised α)", cert["held"])
                } else {
                    format!("{}", cert["held"])
                },
                format!("{}", cert["exits_among_certified"]),
            )
        } else {
            ("–".to_string(), "–".to_string())
        };
        let _ = writeln!(
            md,
            "| {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {held} | {exits} | {} |{}",
            v["name"].as_str().unwrap_or(""),
            if v["interrupted"].as_bool() == Some(true) {
                " (interrupted)"
            } else {
                ""
            },
            v["total"],
            pct(v, "converged"),
            pct(v, "left_fov"),
            pct(v, "behind_camera"),
            pct(v, "time_limit"),
            pct(v, "integration_failed"),
            num(&v["time_to_converge"]["p50"]),
            num(&v["time_to_converge_common"]["p50"]),
            num(&v["time_to_converge"]["p95"]),
            v["largest_fov_margin_lost"]
                .as_f64()
                .map_or("–".into(), |m| crate::human::sig(m, 3)),
            num(&v["path_ratio"]["p50"]),
            failed_solves_cell(v),
            extra
                .iter()
                .map(|c| format!(" {} |", (c.cell)(v)))
                .collect::<String>(),
        );
    }
    let any_raised = results
        .iter()
        .any(|v| v["certificate"]["raised_alpha"].as_u64().is_some_and(|n| n > 0));
    let any_certified_exit = results.iter().any(|v| {
        v["certificate"]["exits_among_certified"]
            .as_u64()
            .is_some_and(|n| n > 0)
    });
    let _ = writeln!(
        md,
        "\nColumns: the shares of the starts by outcome; **time limit**: still on its way to the goal when the \
simulation's end time (sim.t_end) came; **integration failed**: the integrator could not go on (too stiff or \
undefined dynamics; the run up to there is counted, the reason is in the worst start's `failure`). **Time to converge** over the converged starts, {}; \
**median where all converged**: over the {} starts from which every controller converged (a like-for-like time to goal). \
**Largest FOV margin lost**: how much closer to a field-of-view limit than at its start any run that stayed in view went, \
in normalised image units (pixels / focal length; 0 = never closer than it started). **Path ratio**: path length / straight \
distance between its ends, start and where the run ended (1 = a straight path). **Certified starts**: starts whose energy certificate of the second-order NF law \
holds (E < α at the start: the energy never grows, so in continuous time and without torque limits the point stays \
in view); **exits among certified**: how many of those left the view all the same{}{}.",
        if results.iter().all(|v| v["time_to_converge"]["exact"].as_bool() != Some(false)) {
            "exact order statistics"
        } else {
            "from a log histogram (within 1.2%)"
        },
        common
            .medians()
            .map_or_else(|| format!("(not kept beyond {MAX_COMMON_STARTS})"), |(n, _)| n.to_string()),
        if any_certified_exit {
            " — possible only where the continuous-time argument does not apply (a sampled or noisy camera, a calibration error, a torque limit)"
        } else {
            ""
        },
        if any_raised {
            "; **with raised α**: certified only because `controller.alpha_per_start` raised α for that start, once before the motion"
        } else {
            ""
        }
    );
    let _ = writeln!(
        md,
        "\nTuning (every other law matched to the NF law's slowest local rate at the goal):\n"
    );
    for v in results {
        let _ = writeln!(
            md,
            "- `{}`: {}",
            v["name"].as_str().unwrap_or(""),
            v["tuning"].as_str().unwrap_or("")
        );
    }
    for v in results {
        if let Some(f) = v["failed_solves"]["fallback"].as_str() {
            let _ = writeln!(
                md,
                "- `{}`: on an infeasible or failed solve the servo applies its fallback, {f}",
                v["name"].as_str().unwrap_or("")
            );
        }
    }
    md
}

/// The output folder of a comparison of scenario `name`: `--out`, or
/// `fovservo-out/<name>-compare`.
///
/// # Errors
/// As [`OutDir::create`].
pub fn out_dir(args: &Args, name: &str) -> Result<OutDir, String> {
    args.run.out_dir(&format!("{name}-compare"))
}

/// Runs `fovservo compare`.
pub fn run(args: Args) -> ExitCode {
    if let Err(e) = sweep::parse_layout(&args.start.layout.starts) {
        return fail(e, EXIT_INVALID);
    }
    if crate::cmd::panda::is_preset(&args.scenario) && !std::path::Path::new(&args.scenario).exists() {
        return crate::cmd::panda::run_compare(&args);
    }
    struct Job<'a>(&'a Args);
    impl RigJob for Job<'_> {
        type Out = ExitCode;
        fn run<R: CompareRig<N>, const N: usize>(self, rig: &R) -> ExitCode {
            compare(rig, self.0)
        }
    }
    match crate::cmd::simulate::load_any(&args.scenario, &args.run.set).map(|s| with_rig(&s, Job(&args))) {
        Ok(Ok(code)) => code,
        Ok(Err(e)) => fail(e, EXIT_INVALID),
        Err(e) => fail(e, EXIT_INVALID),
    }
}

/// `fovservo compare` on a scenario of either rig: every contender's sweep
/// over the same starts, `compare.json`, `compare.md` and overlay plots.
pub fn compare<R: CompareRig<N>, const N: usize>(rig: &R, args: &Args) -> ExitCode {
    let jacobian = classical_jacobian(&args.classical_jacobian);
    let spec = match args.start.spec(rig.order()) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    if args.shield_classical && !rig.sampled() {
        return fail(
            "--shield-classical: the shield acts on a sampled camera and this scenario's is continuous; \
             set camera.rate [Hz] (--set camera.rate=30), or drop the flag",
            EXIT_INVALID,
        );
    }
    let list = match rig.contenders(jacobian) {
        Ok(c) => c,
        Err(e) => return fail(e, 1),
    };
    // The NF law draws the safe set and the goal even when left out.
    let nf = list[0].law;
    let names: Vec<&str> = list.iter().map(|c| c.law.name()).collect();
    let list: Vec<Contender<N>> = match chosen(&names, &args.controllers) {
        Ok(keep) => list
            .into_iter()
            .zip(keep)
            .filter_map(|(c, k)| k.then_some(c))
            .collect(),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let starts = Starts::new(rig.space(), spec);
    let name = rig.file().name.clone().unwrap_or_else(|| "scenario".into());
    let outdir = match out_dir(args, &name) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let stop = crate::cmd::sweep::stop_on_interrupt();
    let mut results: Vec<Value> = Vec::new();
    let mut first_exit: Option<usize> = None;
    let mut interrupted = false;
    let mut common = CommonStarts::new(starts.count());
    for c in &list {
        if interrupted {
            break;
        }
        common.begin();
        let (lp, shielded) = rig.with_law(c.law, args.shield_classical);
        if !args.quiet && io::stderr().is_terminal() {
            eprintln!("running {} …", c.law.name());
        }
        let goal_image = lp.goal_image();
        let (summary, tally) = match run_contender(
            (starts.count(), stop, args.quiet),
            &mut common,
            |i| sweep::row(&lp, &starts, i, goal_image).map(|r| r.map(|row| (row, ()))),
            |row| rig.start_margin(row),
            |row, ()| {
                if first_exit.is_none() && row.exit_limit.is_some() {
                    first_exit = Some(row.index);
                }
            },
        ) {
            Ok((summary, tally, stopped)) => {
                interrupted |= stopped;
                (summary, tally)
            }
            Err(e) => return fail(e, 1),
        };
        let mut entry = controller_json(&summary, c.law.name(), &c.tuning, shielded, interrupted);
        tally.annotate(&mut entry, c.fallback);
        results.push(entry);
    }
    common.annotate(&mut results);
    let report = ReportHead {
        name: &name,
        scenario_toml: toml::to_string(rig.file()).unwrap_or_default().into(),
        start: &args.start,
        candidates: starts.count(),
        sampled: rig.sampled(),
        classical_jacobian: &args.classical_jacobian,
        shield_classical: args.shield_classical,
    }
    .json(&results, interrupted);
    let md = markdown(
        &format!("{name}: NF against classical IBVS, CBF-QP and MPC"),
        args,
        &results,
        &common,
        &[],
    );
    let mut written = Vec::new();
    if let Err(e) = write_report(&outdir, &report, &md, &mut written) {
        return fail(e, 1);
    }
    if !args.no_plots && !interrupted {
        // Representative starts: four spread over the sweep, and the first exit.
        let mut picks = picks(starts.count());
        // The first exit, unless it is already drawn (it may be start 0).
        if let Some(i) = first_exit.filter(|i| !picks.contains(i)) {
            picks.push(i);
        }
        let mut runs: Vec<Run<N>> = Vec::new();
        for c in &list {
            let (lp, _) = rig.with_law(c.law, args.shield_classical);
            for (k, &i) in picks.iter().enumerate() {
                let Some(st) = starts.start(i) else { continue };
                match rig.traced(&lp, st) {
                    Ok((result, trace)) => runs.push(Run {
                        controller: c.law.name().to_string(),
                        start: k,
                        result,
                        trace: trace.samples,
                        dense: trace.dense,
                    }),
                    Err(e) => return crate::cmd::simulate::interrupted_or(e.to_string()),
                }
            }
        }
        match rig.draw(outdir.path(), nf, args.shield_classical, &runs) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(e, 1),
        }
    }
    commit_and_report(outdir, &written, md, interrupted, args.quiet)
}

/// What `compare.json` says of a comparison besides its controllers (the
/// CLI's commands and the Python package write it alike).
pub struct ReportHead<'a> {
    /// The scenario's name.
    pub name: &'a str,
    /// The scenario as TOML (null for a preset built in code).
    pub scenario_toml: Value,
    /// The starts' arguments.
    pub start: &'a StartArgs,
    /// How many starts were drawn.
    pub candidates: usize,
    /// Whether the camera is sampled.
    pub sampled: bool,
    /// `--classical-jacobian`.
    pub classical_jacobian: &'a str,
    /// `--shield-classical`.
    pub shield_classical: bool,
}

impl ReportHead<'_> {
    /// `compare.json`: this head, the `controllers`' entries and whether
    /// the comparison was `interrupted`.
    pub fn json(&self, controllers: &[Value], interrupted: bool) -> Value {
        let a = self.start;
        json!({
            "fovservo": env!("CARGO_PKG_VERSION"),
            "scenario": self.name,
            "scenario_toml": self.scenario_toml,
            "starts": { "spec": a.layout.starts, "space": a.space, "seed": a.layout.seed, "max_speed": a.max_speed, "candidates": self.candidates },
            "camera": if self.sampled { "sampled" } else { "continuous" },
            "classical_jacobian": self.classical_jacobian,
            "shield_classical": self.shield_classical,
            "controllers": controllers,
            "interrupted": interrupted,
            "note": crate::cmd::sweep::QUANTILE_NOTE,
        })
    }
}

/// The starts a comparison draws: four spread over its `n` starts (the
/// first, a quarter, half and three quarters through), each once.
pub fn picks(n: usize) -> Vec<usize> {
    let mut picks: Vec<usize> = [0, n / 4, n / 2, 3 * n / 4]
        .into_iter()
        .filter(|&i| i < n)
        .collect();
    picks.dedup();
    picks
}

/// The end of a comparison: commits `outdir` with the files `written`
/// and, unless `quiet`, prints the table `md`, a note if it was
/// `interrupted`, and the files. The exit code says whether it was.
pub fn commit_and_report(
    outdir: OutDir,
    written: &[PathBuf],
    md: String,
    interrupted: bool,
    quiet: bool,
) -> ExitCode {
    let written = match outdir.commit(written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    let done = if interrupted {
        crate::cmd::sweep::interrupted_code()
    } else {
        ExitCode::SUCCESS
    };
    if quiet {
        return done;
    }
    let mut text = md;
    if interrupted {
        text.push_str("\nINTERRUPTED: the files hold the starts done so far (no plots).\n");
    }
    text.push('\n');
    push_wrote(&mut text, &written);
    finish(&text, done)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_common_median_is_over_the_starts_every_controller_converged_from() {
        let mut c = CommonStarts::new(5);
        c.begin();
        for (i, t) in [1.0, 2.0, 3.0, 4.0, 5.0].into_iter().enumerate() {
            c.add(i, Outcome::Converged, Some(t));
        }
        c.begin();
        c.add(0, Outcome::LeftFov, Some(0.5));
        for (i, t) in [(1, 9.0), (2, 7.0), (4, 8.0)] {
            c.add(i, Outcome::Converged, Some(t));
        }
        // Starts 1, 2 and 4: medians 3 (of 2, 3, 5) and 8 (of 9, 7, 8).
        assert_eq!(c.medians(), Some((3, vec![Some(3.0), Some(8.0)])));
        c.begin();
        c.add(1, Outcome::Converged, Some(1.0));
        c.add(4, Outcome::Converged, Some(2.0));
        // Starts 1 and 4: the lower of the two middle times (⌈n/2⌉-th).
        assert_eq!(c.medians(), Some((2, vec![Some(2.0), Some(8.0), Some(1.0)])));
        c.begin();
        assert_eq!(c.medians(), Some((0, vec![None; 4])));
        assert_eq!(CommonStarts::new(MAX_COMMON_STARTS + 1).medians(), None);
    }
}
