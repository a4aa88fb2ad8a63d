//! `fovservo compare`: NF controllers against classical IBVS on the same
//! starts, plant, camera and limits (see `fovservo_sim::compare` for the
//! tuning). Writes `compare.json`, `compare.md` and overlay plots of
//! representative trajectories.

use std::io::{self, IsTerminal};
use std::path::PathBuf;
use std::process::ExitCode;

use fovservo::{CameraMap, ClassicalJacobian};
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::compare::{contenders, with_law};
use fovservo_sim::sweep::{self, Starts, Summary};
use serde_json::{json, Value};

use crate::cmd::simulate::draw;
use crate::cmd::sweep::{summary_json, StartArgs};
use crate::output::{fail, finish, OutDir, EXIT_INVALID};
use crate::report::Run;
use fovservo_sim::stereo::{StereoLaw, StereoLoop, StereoScenario};
use std::fmt::Write as _;

/// Arguments of `fovservo compare`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  fovservo compare paper-case1 --starts random:2000 --max-speed 1.0\n  fovservo compare sampled-case1 --starts random:1000"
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
    /// Output folder [default: fovservo-out/<scenario>-compare].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scenario key (TOML value), as for `simulate`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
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

/// The smallest FOV margin of a row's start image on `rig`.
pub fn start_margin<C: CameraMap<N>, const N: usize>(rig: &C, row: &sweep::Row<N>) -> f64 {
    rig.image_margins(row.image)
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

fn failed_solves_cell(v: &Value) -> String {
    let f = &v["failed_solves"];
    match (f["count"].as_u64(), f["starts"].as_u64()) {
        (Some(c), Some(s)) => format!("{c} ({s} starts)"),
        _ => "–".into(),
    }
}

/// Runs `fovservo compare`.
pub fn run(args: Args) -> ExitCode {
    if let Err(e) = sweep::parse_layout(&args.start.starts) {
        return fail(e, EXIT_INVALID);
    }
    if crate::cmd::panda::is_preset(&args.scenario) && !std::path::Path::new(&args.scenario).exists() {
        return crate::cmd::panda::run_compare(&args);
    }
    let jacobian = classical_jacobian(&args.classical_jacobian);
    let scenario = match crate::cmd::simulate::load_any(&args.scenario, &args.set) {
        Ok(fovservo_sim::AnyScenario::Planar(s)) => s,
        Ok(fovservo_sim::AnyScenario::Stereo(s)) => return run_stereo(&s, &args),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let sim = match scenario.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let spec = match args.start.spec(sim.plant.order()) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    if args.shield_classical && sim.camera.sampling.is_none() {
        return fail(
            "--shield-classical: the shield acts on a sampled camera and this scenario's is continuous; \
             set camera.rate [Hz] (--set camera.rate=30), or drop the flag",
            EXIT_INVALID,
        );
    }
    let list = match contenders(&sim, jacobian) {
        Ok(c) => c,
        Err(e) => return fail(e, 1),
    };
    let starts = Starts::new(&sim.model, spec);
    let name = scenario.file.name.clone().unwrap_or_else(|| "scenario".into());
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(format!("{name}-compare")));
    let outdir = match OutDir::create(&dir) {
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
        let csim = with_law(&sim, c.law, args.shield_classical);
        let lp = csim.closed_loop();
        let mut summary = Summary::default();
        // How much closer to a FOV limit than its start a run went, at
        // most, over the starts that stayed in view (the smallest margin
        // alone is the start's own for the start nearest an edge).
        let mut tally = Tally::default();
        let rig = sim.model.rig().copied();
        if !args.quiet && io::stderr().is_terminal() {
            eprintln!("running {} …", c.law.name());
        }
        let r = sweep::run(&lp, &starts, 0..starts.count(), stop, |rows, _| {
            for row in rows {
                summary.add(row);
                common.add(row.index, row.outcome, row.time_to_converge);
                tally.add(row, rig.as_ref().map(|r| start_margin(r, row)));
                if first_exit.is_none() && row.exit_limit.is_some() {
                    first_exit = Some(row.index);
                }
            }
        });
        match r {
            Ok(stopped) => interrupted |= stopped,
            Err(e) => return fail(e, 1),
        }
        let mut entry = controller_json(
            &summary,
            c.law.name(),
            &c.tuning,
            csim.shield.is_some(),
            interrupted,
        );
        tally.annotate(&mut entry, c.fallback);
        results.push(entry);
    }
    common.annotate(&mut results);
    let report = json!({
        "fovservo": env!("CARGO_PKG_VERSION"),
        "scenario": name,
        "scenario_toml": toml::to_string(&scenario.file).unwrap_or_default(),
        "starts": { "spec": args.start.starts, "space": args.start.space, "seed": args.start.seed, "max_speed": args.start.max_speed, "candidates": starts.count() },
        "camera": if sim.camera.sampling.is_some() { "sampled" } else { "continuous" },
        "classical_jacobian": args.classical_jacobian,
        "shield_classical": args.shield_classical,
        "controllers": results,
        "interrupted": interrupted,
        "note": crate::cmd::sweep::QUANTILE_NOTE,
    });
    let mut md = String::new();
    let _ = writeln!(md, "# {name}: NF against classical IBVS, CBF-QP and MPC\n");
    let _ = writeln!(
        md,
        "Command: `fovservo compare {} --starts {} --seed {} --space {} --max-speed {} --classical-jacobian {}{}{}`\n",
        args.scenario,
        args.start.starts,
        args.start.seed,
        args.start.space,
        args.start.max_speed,
        args.classical_jacobian,
        if args.shield_classical { " --shield-classical" } else { "" },
        args.set.iter().map(|s| format!(" --set {s}")).collect::<String>()
    );
    let _ = writeln!(md, "| controller | starts | converged % | left FOV % | behind camera % | time limit % | integration failed % | time to converge, median [s] | median where all converged [s] | 95th pct [s] | largest FOV margin lost | path ratio, median | certified starts | exits among certified | failed solves |");
    let _ = writeln!(
        md,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for v in &results {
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
            "| {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {held} | {exits} | {} |",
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
        );
    }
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
in normalised image units (pixels / focal length; 0 = never closer than it started). **Path ratio**: path length / \
straight distance from start to goal. **Certified starts**: starts whose energy certificate of the second-order NF law \
holds (E < α at the start: the energy never grows, so in continuous time and without torque limits the point stays \
in view); **exits among certified**: how many of those left the view all the same{}; \
**with raised α**: certified only because `controller.alpha_per_start` raised α for that start, once before the motion.",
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
        }
    );
    let _ = writeln!(
        md,
        "\nTuning (every other law matched to the NF law's slowest local rate at the goal):\n"
    );
    for v in &results {
        let _ = writeln!(
            md,
            "- `{}`: {}",
            v["name"].as_str().unwrap_or(""),
            v["tuning"].as_str().unwrap_or("")
        );
    }
    for v in &results {
        if let Some(f) = v["failed_solves"]["fallback"].as_str() {
            let _ = writeln!(
                md,
                "- `{}`: on an infeasible or failed solve the servo applies its fallback, {f}",
                v["name"].as_str().unwrap_or("")
            );
        }
    }
    let mut written = Vec::new();
    for (file, text) in [
        (
            "compare.json",
            serde_json::to_string_pretty(&report).unwrap_or_default(),
        ),
        ("compare.md", md.clone()),
    ] {
        match outdir.write(file, text.as_bytes()) {
            Ok(p) => written.push(p),
            Err(e) => return fail(e, 1),
        }
    }
    if !args.no_plots && !interrupted {
        // Representative starts: four spread over the sweep, and the first exit.
        let n = starts.count();
        let mut picks: Vec<usize> = [0, n / 4, n / 2, 3 * n / 4]
            .into_iter()
            .filter(|&i| i < n)
            .collect();
        picks.dedup();
        // The first exit, unless it is already drawn (it may be start 0).
        if let Some(i) = first_exit.filter(|i| !picks.contains(i)) {
            picks.push(i);
        }
        let mut runs: Vec<Run> = Vec::new();
        for c in &list {
            let csim = with_law(&sim, c.law, args.shield_classical);
            let lp = csim.closed_loop();
            for (k, &i) in picks.iter().enumerate() {
                let Some(st) = starts.start(i) else { continue };
                let mut trace = fovservo_sim::closed_loop::DenseTrace::default();
                match lp.run(st, &mut trace) {
                    Ok(result) => runs.push(Run {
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
        let nf_sim = with_law(&sim, list[0].law, args.shield_classical);
        match draw(outdir.path(), &scenario, &nf_sim, &runs) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(e, 1),
        }
    }
    let written = match outdir.commit(&written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    let done = if interrupted {
        crate::cmd::sweep::interrupted_code()
    } else {
        ExitCode::SUCCESS
    };
    if args.quiet {
        return done;
    }
    let mut text = md;
    if interrupted {
        text.push_str("\nINTERRUPTED: the files hold the starts done so far (no plots).\n");
    }
    text.push_str("\nwrote:\n");
    for w in &written {
        text.push_str(&format!("  {}\n", w.display()));
    }
    finish(&text, done)
}

/// `fovservo compare` on a stereo scenario: the NF law against the
/// classical law of the same order, on the same starts, the classical gain
/// set to the NF's slowest local rate at the goal.
pub(crate) fn run_stereo(sc: &StereoScenario, args: &Args) -> ExitCode {
    if args.shield_classical {
        return fail(
            "--shield-classical is for planar scenarios; a stereo comparison runs each law as its scenario says",
            EXIT_INVALID,
        );
    }
    let sim = match sc.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let spec = match args.start.spec(sim.law.order()) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let jacobian = classical_jacobian(&args.classical_jacobian);
    let laws: Vec<StereoLaw> = match fovservo_sim::compare::stereo_contenders(&sim, jacobian) {
        Ok(c) => c.into_iter().map(|c| c.law).collect(),
        Err(e) => return fail(e, 1),
    };
    let starts = Starts::new(&sc.model, spec);
    let name = sc.name();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(format!("{name}-compare")));
    let outdir = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let stop = crate::cmd::sweep::stop_on_interrupt();
    let mut contenders = Vec::new();
    let mut interrupted = false;
    let mut common = CommonStarts::new(starts.count());
    for law in laws {
        if interrupted {
            break;
        }
        common.begin();
        let lp = StereoLoop {
            law,
            ..sc.closed_loop(&sim)
        };
        let mut s = Summary::default();
        let (mut count, mut with) = (0u64, 0u64);
        let run = sweep::run(&lp, &starts, 0..starts.count(), stop, |rows, _| {
            for r in rows {
                s.add(r);
                common.add(r.index, r.outcome, r.time_to_converge);
                count += r.failed_solves as u64;
                with += u64::from(r.failed_solves > 0);
            }
        });
        match run.map(|stopped| (s, stopped)) {
            Ok((s, stopped)) => {
                let mut j = summary_json(&s, &json!({"controller": law.name()}));
                j["controller"] = json!(law.name());
                j["interrupted"] = json!(stopped);
                let fallback = law.is_optimising().then_some(if law.order() == 1 {
                    "zero velocity"
                } else {
                    "damping and gravity compensation, τ = −B q̇ + g(q)"
                });
                j["failed_solves"] = failed_solves_json(fallback, count, with);
                interrupted |= stopped;
                contenders.push(j);
            }
            Err(e) => return fail(e, 1),
        }
    }
    common.annotate(&mut contenders);
    let out = json!({"scenario": name, "starts": args.start.starts, "contenders": contenders,
                     "interrupted": interrupted});
    let path = match outdir
        .write(
            "compare.json",
            serde_json::to_string_pretty(&out).unwrap_or_default().as_bytes(),
        )
        .and_then(|p| outdir.commit(&[p]))
    {
        Ok(p) => p[0].clone(),
        Err(e) => return fail(e, 1),
    };
    let done = if interrupted {
        crate::cmd::sweep::interrupted_code()
    } else {
        ExitCode::SUCCESS
    };
    if args.quiet {
        return done;
    }
    let mut s = format!("{name}: {} starts\n", args.start.starts);
    let _ = writeln!(
        s,
        "{:<20} {:>10} {:>9} {:>9} {:>11} {:>7} {:>12} {:>16}",
        "controller",
        "converged",
        "left_fov",
        "behind",
        "time_limit",
        "failed",
        "median t [s]",
        "where all conv."
    );
    for c in &contenders {
        let o = &c["outcomes"];
        let _ = writeln!(
            s,
            "{:<20} {:>10} {:>9} {:>9} {:>11} {:>7} {:>12} {:>16}",
            c["controller"].as_str().unwrap_or(""),
            o["converged"].as_u64().unwrap_or(0),
            o["left_fov"].as_u64().unwrap_or(0),
            o["behind_camera"].as_u64().unwrap_or(0),
            o["time_limit"].as_u64().unwrap_or(0),
            o["integration_failed"].as_u64().unwrap_or(0),
            c["time_to_converge"]["p50"]
                .as_f64()
                .map_or("-".into(), |t| format!("{t:.3}")),
            c["time_to_converge_common"]["p50"]
                .as_f64()
                .map_or("-".into(), |t| format!("{t:.3}"))
        );
    }
    if let Some((n, _)) = common.medians() {
        let _ = writeln!(
            s,
            "(where all conv.: the median over the {n} starts every controller converged from)"
        );
    }
    if interrupted {
        s.push_str("INTERRUPTED: compare.json holds the starts done so far.\n");
    }
    let _ = writeln!(s, "\nwrote:\n  {}", path.display());
    finish(&s, done)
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
