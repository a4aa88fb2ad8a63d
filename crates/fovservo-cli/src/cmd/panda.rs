//! `fovservo sweep|simulate|compare panda-stereo` and
//! `panda-stereo-sampled`, and `fovservo scenarios show` of them: the 7-DOF
//! Panda in the eye-to-hand stereo rig (crates/fovservo-sim/src/arm/).
//!
//! The arm's joint space is not the task space, so these presets are not
//! TOML scenarios of the square scenario loop. `sweep`, `simulate` and
//! `compare` run the arm through the shared sweep driver, summaries, JSON
//! and stereo plots (`fovservo_sim::arm::preset`), in the stereo
//! scenarios' layout (`sweep`: the writer and fold of every rig, with the
//! arm's columns appended; `compare`: the one layout of every rig).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use fovservo::NavigationFunction;
use fovservo_sim::arm::law::{JointLaw, NfLaw};
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::preset::{PandaLoop, PandaPreset, PandaRow, PandaSpace};
use fovservo_sim::arm::servo::PandaServo;
use fovservo_sim::arm::sim::{Camera, PandaOutcome, PandaRun};
use fovservo_sim::closed_loop::{RunResult, Sample};
use fovservo_sim::sweep::{parse_layout, start_row, Layout, Space, StartSpec, Starts};
use serde_json::{json, Value};

use crate::cmd::compare::{
    controller_json, markdown, run_contender, start_margin, CommonStarts, ExtraColumn,
};
use crate::cmd::sweep::{SweepExtra, WorstJson};
use crate::plot::stereo::StereoTrajectory;
use crate::report::{self, Header, Run};

use crate::output::{fail, finish, push_wrote, EXIT_INVALID};

/// What the Panda `compare` says of its `singular` column.
const SINGULAR_NOTE: &str =
    "of them singular: runs stopped where σ_min of the feature Jacobian fell below the rank floor; \
they are counted among integration failed (the shared outcomes have no rank loss).";

/// The Panda presets' names.
pub const PRESETS: [&str; 2] = ["panda-stereo", "panda-stereo-sampled"];

/// Whether `name` is a Panda preset.
pub fn is_preset(name: &str) -> bool {
    PRESETS.contains(&name)
}

/// One line per Panda preset for `fovservo scenarios`.
pub const DESCRIPTIONS: [(&str, &str); 2] = [
    (
        "panda-stereo",
        "7-DOF Panda, eye-to-hand stereo pair, continuous exact camera (built in code, no TOML)",
    ),
    (
        "panda-stereo-sampled",
        "the same at 30 Hz, one frame late, 0.5 px noise, predictive shield (built in code, no TOML)",
    ),
];

/// Runs the sweep of a Panda preset through the sweep of every rig
/// ([`crate::cmd::sweep::Job`]): the starts as `compare` draws them, the
/// shared `starts.csv` columns and `summary.json` keys, and the arm's own
/// columns ([`PandaRow`]) and totals (`summary.json`'s `panda`) appended.
pub fn run_sweep(args: &crate::cmd::sweep::Args) -> ExitCode {
    match parse_layout(&args.start.layout.starts) {
        Ok(Layout::Random(_)) => {}
        Ok(_) => {
            return fail(
                format!(
                    "--starts {} is not available for {}: the Panda presets take random:N only",
                    args.start.layout.starts, args.scenario
                ),
                EXIT_INVALID,
            )
        }
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let shard = args.shard.as_ref().map(|shard| {
        format!(
            "--shard {shard}: {} is not sharded (`fovservo merge` reads the rows of TOML scenarios only)",
            args.scenario
        )
    });
    let spec = match spec_at_rest(&args.scenario, &args.run.set, shard, &args.start) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let preset = match load(&args.scenario, args.start.layout.seed) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let space = PandaSpace(&preset.servo);
    let starts = Starts::new(&space, spec);
    let lp = PandaLoop {
        servo: &preset.servo,
        law: &NfLaw,
        settings: preset.settings,
    };
    let goal_image = preset.servo.pullback.image_nf().goal();
    let job = crate::cmd::sweep::Job {
        args,
        shard: (1, 1),
        name: preset.name.to_string(),
        file: None,
        law: NfLaw.name(),
    };
    let mut totals = PandaTotals::new(&preset.servo);
    job.run(
        starts.count(),
        |i| {
            let row = start_row(&lp, &starts, i, goal_image, |s| {
                lp.run_traced(s, 0.0).map(|(r, _, panda)| (r, panda))
            })?;
            Ok(row.map(|(row, panda)| PandaRow::new(row, &panda)))
        },
        &mut totals,
        // The basin maps are the task-space scenarios'; the arm's sweep
        // draws none.
        |_, _, _| Ok(Vec::new()),
    )
}

/// A Panda row as a worst start: the shared row's keys, then the arm's.
impl WorstJson for PandaRow {
    fn worst_json(&self) -> Value {
        let mut v = self.row.worst_json();
        v["singular"] = json!(self.singular);
        v["min_margin_px"] = json!(self.min_margin_px);
        v["final_image_error_px"] = json!(self.final_image_error_px);
        v["min_sigma"] = json!(self.min_sigma);
        v
    }
}

/// A Panda sweep's own totals: `summary.json`'s `panda` and a line of the
/// report.
struct PandaTotals {
    rank_floor: f64,
    rest_posture: Q7,
    singular: u64,
    min_margin_px: f64,
    max_final_error_px_converged: f64,
    min_sigma: f64,
    min_limit_distance: f64,
    max_energy_rise: f64,
    peak_torque: Q7,
    runs_with_unshielded_frames: u64,
    unshielded_frames: u64,
    shield_stops: u64,
}

impl PandaTotals {
    fn new(servo: &PandaServo) -> Self {
        Self {
            rank_floor: servo.rank.floor,
            rest_posture: servo.rest,
            singular: 0,
            min_margin_px: f64::INFINITY,
            max_final_error_px_converged: 0.0,
            min_sigma: f64::INFINITY,
            min_limit_distance: f64::INFINITY,
            max_energy_rise: 0.0,
            peak_torque: Q7::zeros(),
            runs_with_unshielded_frames: 0,
            unshielded_frames: 0,
            shield_stops: 0,
        }
    }
}

impl SweepExtra<PandaRow> for PandaTotals {
    fn add(&mut self, r: &PandaRow) {
        self.singular += u64::from(r.singular);
        self.min_margin_px = self.min_margin_px.min(r.min_margin_px);
        if r.row.outcome == fovservo_sim::Outcome::Converged {
            self.max_final_error_px_converged = self.max_final_error_px_converged.max(r.final_image_error_px);
        }
        self.min_sigma = self.min_sigma.min(r.min_sigma);
        self.min_limit_distance = self.min_limit_distance.min(r.min_limit_distance);
        self.max_energy_rise = self.max_energy_rise.max(r.energy_rise);
        self.peak_torque = self.peak_torque.zip_map(&r.peak_torque, f64::max);
        self.runs_with_unshielded_frames += u64::from(r.shield_unshielded_frames > 0);
        self.unshielded_frames += r.shield_unshielded_frames as u64;
        self.shield_stops += r.shield_stops as u64;
    }

    fn annotate(&self, summary: &mut Value) {
        summary["panda"] = json!({
            "singular": self.singular,
            "singular_note": SINGULAR_NOTE,
            "rank_floor": self.rank_floor,
            "min_fov_margin_px": self.min_margin_px,
            "max_final_error_px_converged": self.max_final_error_px_converged,
            "min_sigma_min_of_feature_jacobian": self.min_sigma,
            "min_joint_limit_distance_rad": self.min_limit_distance,
            "max_energy_rise": self.max_energy_rise,
            "peak_torque_nm": self.peak_torque.as_slice(),
            "runs_with_unshielded_frames": self.runs_with_unshielded_frames,
            "unshielded_frames": self.unshielded_frames,
            "shield_stops": self.shield_stops,
            "rest_posture": self.rest_posture.as_slice(),
        });
    }

    fn report(&self) -> String {
        format!(
            "singular: {} starts stopped where σ_min of the feature Jacobian fell below the rank floor ({} m/rad), counted among integration_failed (the shared outcomes have no rank loss)\n\
             the arm: smallest σ_min(J) {:.4} m/rad; least FOV margin {:.2} px; closest approach to a joint limit {:.4} rad; {} unshielded frames, {} shield stops\n",
            self.singular,
            self.rank_floor,
            self.min_sigma,
            self.min_margin_px,
            self.min_limit_distance,
            self.unshielded_frames,
            self.shield_stops,
        )
    }
}

/// The error for a Panda preset given to a command that does not take it.
pub fn not_a_scenario(name: &str) -> String {
    format!(
        "{name} is a Panda preset: its joint space (7 joints for a 3-D marker) is not the square scenario \
         loop's, so it has no TOML; it runs under `fovservo simulate {name}`, `fovservo compare {name}` and \
         `fovservo sweep {name} --starts random:N` (docs/panda.md)"
    )
}

/// The preset, or the error and exit code.
fn load(name: &str, seed: u64) -> Result<PandaPreset, ExitCode> {
    match PandaPreset::get(name, seed) {
        Some(Ok(p)) => Ok(p),
        Some(Err(e)) => Err(fail(e, EXIT_INVALID)),
        None => Err(fail(format!("{name} is not a Panda preset"), EXIT_INVALID)),
    }
}

/// Refuses the options the Panda presets do not take.
fn refuse_sets(name: &str, sets: &[String]) -> Result<(), ExitCode> {
    if sets.is_empty() {
        return Ok(());
    }
    Err(fail(
        format!(
            "--set {}: {name} is built in code and has no TOML keys to override; its gains are in docs/panda.md \
             (`fovservo scenarios show {name}` prints them)",
            sets[0]
        ),
        EXIT_INVALID,
    ))
}

/// The starts of `sweep` and `compare` on a Panda preset `name`, after
/// the refusals: `--set` ([`refuse_sets`]), the command's own `refused`
/// argument, and `--max-speed` other than 0 (the presets start at rest).
fn spec_at_rest(
    name: &str,
    sets: &[String],
    refused: Option<String>,
    start: &crate::cmd::args::StartArgs,
) -> Result<StartSpec, ExitCode> {
    refuse_sets(name, sets)?;
    if let Some(message) = refused {
        return Err(fail(message, EXIT_INVALID));
    }
    let spec = start.spec(2).map_err(|e| fail(e, EXIT_INVALID))?;
    if start.max_speed != 0.0 {
        return Err(fail(
            format!(
                "--max-speed {}: {name} starts at rest (its certificate and inverse kinematics are for q̇ = 0)",
                start.max_speed
            ),
            EXIT_INVALID,
        ));
    }
    Ok(spec)
}

/// The pixel axes of the presets' cameras (f = 500 px, principal point at the centre).
fn pixel_axes(servo: &PandaServo) -> crate::plot::stereo::PixelAxes {
    let (left, _) = servo.calibration.intrinsics();
    crate::plot::stereo::PixelAxes {
        focal: left.columns.focal,
        principal: [0.5 * left.columns.width, 0.5 * left.rows.width],
    }
}

/// The trace period of `simulate` and of `compare`'s plots \[s\].
const TRACE_DT: f64 = 0.02;

/// The starts `fovservo simulate` runs for a Panda preset: 4 random starts
/// (seed 1) in the image, as `compare --starts random:4 --space image`.
const SIMULATE_STARTS: StartSpec = StartSpec {
    layout: Layout::Random(4),
    space: Space::Image,
    seed: 1,
    max_speed: 0.0,
};

/// One law's traced runs, for the plots.
struct Traced {
    law: String,
    runs: Vec<(usize, RunResult<3>, Vec<Sample<3>>)>,
}

/// The stereo plots (both views in pixels, the rig's task-space views) and
/// the time series of traced runs.
fn draw(
    dir: &std::path::Path,
    name: &str,
    preset: &PandaPreset,
    traced: &[Traced],
) -> Result<Vec<PathBuf>, String> {
    let alpha = Some(preset.servo.law.alpha());
    let trajectories: Vec<(StereoTrajectory, bool)> = traced
        .iter()
        .enumerate()
        .flat_map(|(k, t)| {
            t.runs.iter().map(move |(_, r, samples)| {
                (
                    StereoTrajectory {
                        label: t.law.clone(),
                        color: crate::plot::color_for(&t.law, k.min(1)),
                        samples,
                        outcome: r.outcome,
                    },
                    t.law == "nf-second-order",
                )
            })
        })
        .collect();
    let goal = preset.servo.pullback.image_nf().goal();
    let series: Vec<crate::plot::TimeSeries> = trajectories
        .iter()
        .map(|(t, nf)| crate::plot::TimeSeries {
            label: t.label.clone(),
            color: t.color,
            alpha: if *nf { alpha } else { None },
            rows: t
                .samples
                .iter()
                .map(|s| crate::plot::TimeRow::of(s, goal))
                .collect(),
        })
        .collect();
    let plain: Vec<StereoTrajectory> = trajectories.into_iter().map(|(t, _)| t).collect();
    let mut out = crate::plot::stereo::stereo_plots_px(
        dir,
        "stereo",
        name,
        &preset.servo.pullback,
        &plain,
        Some(pixel_axes(&preset.servo)),
    )
    .map_err(|e| format!("plotting: {e}"))?;
    out.extend(
        crate::plot::time_series_of(dir, "time", &format!("{name}: time series"), &series)
            .map_err(|e| format!("plotting: {e}"))?,
    );
    Ok(out)
}

/// What a Panda run adds to the shared per-run JSON.
fn panda_json(r: &PandaRun) -> Value {
    json!({
        "outcome": r.outcome.name(),
        "time_to_goal_s": r.time_to_goal,
        "min_fov_margin_px": r.min_fov_margin_px,
        "final_pixel_error_px": r.final_pixel_error,
        "min_sigma_min_of_feature_jacobian": r.min_sigma,
        "min_joint_limit_distance_rad": r.min_limit_distance,
        "peak_torque_nm": r.peak_torque.as_slice(),
        "final_joint_state": {"t": r.last.0, "q": r.last.1.as_slice(), "q_dot": r.last.2.as_slice()},
        "unshielded_frames": r.unshielded_frames,
        "shield_stops": r.stops,
    })
}

/// `fovservo simulate` on a Panda preset: the NF law on 4 random starts
/// (`random:4`, seed 1, image space), written as the stereo scenarios' `simulate`
/// writes its runs (`trace.csv`, `summary.json`, stereo and time plots).
pub fn run_simulate(args: &crate::cmd::simulate::Args) -> ExitCode {
    if let Err(code) = refuse_sets(&args.scenario, &args.run.set) {
        return code;
    }
    let preset = match load(&args.scenario, 1) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let name = preset.name;
    let space = PandaSpace(&preset.servo);
    let starts = Starts::new(&space, SIMULATE_STARTS);
    let law = NfLaw;
    let lp = PandaLoop {
        servo: &preset.servo,
        law: &law,
        settings: preset.settings,
    };
    let outdir = match args.run.out_dir(name) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    crate::output::signals::stop_on_interrupt();
    let mut traced = Traced {
        law: law.name().to_string(),
        runs: Vec::new(),
    };
    let mut extra = Vec::new();
    let mut points = Vec::new();
    for i in 0..starts.count() {
        let Some(start) = starts.start(i) else { continue };
        match lp.run_traced(start, TRACE_DT) {
            Ok((r, samples, panda)) => {
                traced.runs.push((i, r, samples));
                extra.push(panda_json(&panda));
                points.push(start);
            }
            Err(e) => return crate::cmd::simulate::interrupted_or(format!("start {i}: {e}")),
        }
    }
    // Every rig's layout (`crate::report`), the Panda's block besides. The
    // runs' `start` indexes `points`, the starts simulated, in order.
    let runs: Vec<Run<3>> = traced
        .runs
        .iter()
        .enumerate()
        .map(|(k, (_, r, samples))| Run {
            controller: traced.law.clone(),
            start: k,
            result: *r,
            trace: samples.clone(),
            dense: Vec::new(),
        })
        .collect();
    let header = Header {
        name: name.to_string(),
        file: None,
        rig: &preset.servo.pullback,
        starts: &points,
        camera: None,
    };
    let mut summary = report::summary_of(&header, &runs);
    summary["rest_posture"] = json!(preset.servo.rest.as_slice());
    summary["controller"] = json!({"name": law.name(), "tuning": law.tuning(&preset.servo)});
    summary["starts"] = json!({"spec": "random:4", "space": "image", "seed": SIMULATE_STARTS.seed});
    if let Some(rs) = summary["runs"].as_array_mut() {
        for (j, p) in rs.iter_mut().zip(&extra) {
            j["panda"] = p.clone();
        }
    }
    let rig = preset.servo.pullback.rig();
    let mut written = Vec::new();
    if let Err(e) = outdir.write_all(
        [
            ("trace.csv", report::trace_csv(&runs)),
            (
                "summary.json",
                serde_json::to_string_pretty(&summary).unwrap_or_default(),
            ),
        ],
        &mut written,
    ) {
        return fail(e, 1);
    }
    if !args.report.no_plots {
        match draw(outdir.path(), name, &preset, std::slice::from_ref(&traced)) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(e, 1),
        }
    }
    let written = match outdir.commit(&written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    if args.report.json {
        return finish(
            &format!("{}\n", serde_json::to_string_pretty(&summary).unwrap_or_default()),
            ExitCode::SUCCESS,
        );
    }
    if args.report.quiet {
        return ExitCode::SUCCESS;
    }
    let mut s = format!(
        "{name}: {}, 7-DOF Panda, stereo rig δ = {} m\n",
        law.name(),
        rig.baseline()
    );
    let _ = writeln!(
        s,
        "{:>5}  {:>28}  {:>13}  {:>10}  {:>12}  {:>10}  {:>9}",
        "start", "marker [m]", "outcome", "t_goal [s]", "min margin", "path ratio", "min σ(J)"
    );
    for (((i, r, _), p), e) in traced.runs.iter().zip(&points).zip(&extra) {
        let _ = writeln!(
            s,
            "{:>5}  {:>28}  {:>13}  {:>10}  {:>12.4e}  {:>10.3}  {:>9.4}",
            i,
            format!("[{:.3}, {:.3}, {:.3}]", p.point[0], p.point[1], p.point[2]),
            e["outcome"].as_str().unwrap_or(""),
            r.metrics
                .time_to_converge
                .map_or("-".into(), |t| format!("{t:.3}")),
            r.metrics.min_margin(),
            r.metrics.path_ratio,
            e["min_sigma_min_of_feature_jacobian"]
                .as_f64()
                .unwrap_or(f64::NAN)
        );
    }
    s.push('\n');
    push_wrote(&mut s, &written);
    finish(&s, ExitCode::SUCCESS)
}

/// `fovservo compare` on a Panda preset: the NF law, classical IBVS in
/// joint space and the CBF-QP on it (`fovservo_sim::arm::law`), on the same
/// starts, written in the layout of every rig's `compare`
/// ([`crate::cmd::compare::markdown`], `compare.json` with one summary per
/// controller and the Panda's rank loss and pixel margin besides), with the
/// stereo and time plots of four representative starts.
pub fn run_compare(args: &crate::cmd::compare::Args) -> ExitCode {
    let shield_classical = args.shield_classical.then(|| {
        format!(
            "--shield-classical is for planar scenarios; {} runs its shield with the NF law only",
            args.scenario
        )
    });
    let spec = match spec_at_rest(&args.scenario, &args.run.set, shield_classical, &args.start) {
        Ok(s) => s,
        Err(code) => return code,
    };
    if args.classical_jacobian != "current" {
        return fail(
            format!(
                "--classical-jacobian {}: the Panda's classical law uses (Dc J)⁺ at the current point only",
                args.classical_jacobian
            ),
            EXIT_INVALID,
        );
    }
    let preset = match load(&args.scenario, args.start.layout.seed) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let laws = match preset.contenders() {
        Ok(l) => l,
        Err(e) => return fail(e, 1),
    };
    let names: Vec<&str> = laws.iter().map(|l| l.name()).collect();
    let laws: Vec<_> = match crate::cmd::compare::chosen(&names, &args.controllers) {
        Ok(keep) => laws
            .into_iter()
            .zip(keep)
            .filter_map(|(l, k)| k.then_some(l))
            .collect(),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let name = preset.name;
    let space = PandaSpace(&preset.servo);
    let starts = Starts::new(&space, spec);
    let outdir = match crate::cmd::compare::out_dir(args, name) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let stop = crate::cmd::sweep::stop_on_interrupt();
    let goal_image = preset.servo.pullback.image_nf().goal();
    let rig = *preset.servo.pullback.rig();
    let mut results = Vec::new();
    let mut interrupted = false;
    let mut common = CommonStarts::new(starts.count());
    for law in &laws {
        if interrupted {
            break;
        }
        common.begin();
        let lp = PandaLoop {
            servo: &preset.servo,
            law: law.as_ref(),
            settings: preset.settings,
        };
        let mut singular = 0u64;
        let (mut min_sigma, mut min_px) = (f64::INFINITY, f64::INFINITY);
        let (summary, tally) = match run_contender(
            (starts.count(), stop, args.quiet),
            &mut common,
            |i| {
                start_row(&lp, &starts, i, goal_image, |s| {
                    lp.run_traced(s, 0.0).map(|(r, _, panda)| (r, panda))
                })
            },
            |row| Some(start_margin(&rig, row)),
            |_, panda: &PandaRun| {
                singular += u64::from(matches!(panda.outcome, PandaOutcome::Singular(_)));
                min_sigma = min_sigma.min(panda.min_sigma);
                min_px = min_px.min(panda.min_fov_margin_px);
            },
        ) {
            Ok((summary, tally, stopped)) => {
                interrupted |= stopped;
                (summary, tally)
            }
            Err(e) => return fail(e, 1),
        };
        let shielded = law.shielded() && preset.settings.camera != Camera::Continuous;
        let mut j = controller_json(
            &summary,
            law.name(),
            &law.tuning(&preset.servo),
            shielded,
            interrupted,
        );
        tally.annotate(
            &mut j,
            law.is_optimising()
                .then_some("damping and gravity compensation, τ = −B q̇ + g(q)"),
        );
        j["singular"] = json!(singular);
        j["min_sigma_min_of_feature_jacobian"] = json!(min_sigma);
        j["min_fov_margin_px"] = json!(min_px);
        results.push(j);
    }
    common.annotate(&mut results);
    let mut out = crate::cmd::compare::ReportHead {
        name,
        scenario_toml: Value::Null,
        start: &args.start,
        candidates: starts.count(),
        sampled: preset.settings.camera != Camera::Continuous,
        classical_jacobian: &args.classical_jacobian,
        shield_classical: args.shield_classical,
    }
    .json(&results, interrupted);
    out["singular_note"] = SINGULAR_NOTE.into();
    let md = markdown(
        &format!("{name}: NF against classical IBVS and CBF-QP in joint space"),
        args,
        &results,
        &common,
        &[
            ExtraColumn {
                header: "of them singular",
                cell: |v| v["singular"].to_string(),
            },
            ExtraColumn {
                header: "least FOV margin [px]",
                cell: |v| {
                    v["min_fov_margin_px"]
                        .as_f64()
                        .map_or("–".into(), |m| format!("{m:.2}"))
                },
            },
        ],
    );
    let md = format!("{md}\n{SINGULAR_NOTE}\n");
    let mut written = Vec::new();
    if let Err(e) = crate::cmd::compare::write_report(&outdir, &out, &md, &mut written) {
        return fail(e, 1);
    }
    if !args.no_plots && !interrupted {
        let picks = crate::cmd::compare::picks(starts.count());
        let mut traced = Vec::new();
        for law in &laws {
            let lp = PandaLoop {
                servo: &preset.servo,
                law: law.as_ref(),
                settings: preset.settings,
            };
            let mut t = Traced {
                law: law.name().to_string(),
                runs: Vec::new(),
            };
            for &i in &picks {
                let Some(start) = starts.start(i) else { continue };
                match lp.run_traced(start, TRACE_DT) {
                    Ok((r, samples, _)) => t.runs.push((i, r, samples)),
                    Err(e) => return crate::cmd::simulate::interrupted_or(format!("start {i}: {e}")),
                }
            }
            traced.push(t);
        }
        match draw(outdir.path(), name, &preset, &traced) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(e, 1),
        }
    }
    crate::cmd::compare::commit_and_report(outdir, &written, md, interrupted, args.quiet)
}

/// `fovservo scenarios show` of a Panda preset: its set-up as TOML-formatted
/// text. The presets are built in code: the text documents them and cannot
/// be loaded back.
pub fn show(name: &str) -> Result<String, ExitCode> {
    let preset = load(name, 1)?;
    let s = &preset.servo;
    let rig = s.pullback.rig();
    let nf = s.pullback.image_nf();
    let goal = s.pullback.goal_point();
    let (camera, t_end, tol) = (
        preset.settings.camera,
        preset.settings.t_end,
        preset.settings.goal_tolerance_px,
    );
    let list = |v: &[f64]| {
        format!(
            "[{}]",
            v.iter().map(|x| format!("{x:.6}")).collect::<Vec<_>>().join(", ")
        )
    };
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# {name}: a Panda preset, built in code (crates/fovservo-sim/src/arm/). This text documents it;\n\
         # it is not a scenario file and cannot be loaded back (the arm's 7 joints are not the square\n\
         # scenario loop's). Run it with `fovservo simulate|compare|sweep {name}` (docs/panda.md).\n"
    );
    let _ = writeln!(t, "name = \"{name}\"\n\n[plant]\nkind = \"panda\"\nurdf = \"crates/fovservo-sim/data/franka_panda/panda.urdf\"");
    let _ = writeln!(
        t,
        "marker = {}   # in link 7's frame [m] (the flange)",
        list(s.panda.marker.as_slice())
    );
    let _ = writeln!(
        t,
        "lower = {}   # joint limits [rad]",
        list(s.panda.lower().as_slice())
    );
    let _ = writeln!(t, "upper = {}", list(s.panda.upper().as_slice()));
    let _ = writeln!(t, "\n[rig]\nkind = \"stereo\"\nbaseline = {}\ncolumns = [{}, {}]\nrows = [{}, {}]   # normalised, after the border", rig.baseline(), rig.columns().min(), rig.columns().max(), rig.rows().min(), rig.rows().max());
    let _ = writeln!(t, "pose_translation = [0.45, -1.0, 0.5]   # [m]; rows point down (−z), the optical axis along +y\nintrinsics = {{ focal = 500.0, width = 640.0, height = 480.0 }}");
    let _ = writeln!(t, "\n[nf]\nkind = \"prism\"\nform = \"{}\"\ncollar = {}\nk = {}\n\n[goal]\npoint = {}   # [m]\nimage = {}\nrest_posture = {}   # q*, the IK of the goal nearest \"ready\"", if nf.form() == fovservo::Form::Affine { "affine" } else { "paper" }, nf.collar(), nf.k(), list(goal.as_slice()), list(nf.goal().as_slice()), list(s.rest.as_slice()));
    let _ = writeln!(t, "\n[controller]\nkind = \"nf-second-order\"\nalpha = {}\ndamping = {}   # B = b I [N m s/rad]\nbarrier = {}\nposture = {}   # [N m/rad] on joint 7\nlimit_gain = {}\nlimit_zone = {}   # [rad]\nrank_floor = {}   # σ_min(J) [m/rad]; a run that crosses it ends as singular\nrank_gain = {}   # the rank barrier k_σ Σ ℓ(σ_i(J) − σ_f) in V [J m²/rad²]; 0: off\nrank_zone = {}   # [m/rad] above the floor", s.law.alpha(), s.law.damping()[(0, 0)], s.law.barrier(), s.posture_gain.max(), s.limits.gain, s.limits.zone, s.rank.floor, s.rank.gain, s.rank.zone);
    match camera {
        Camera::Continuous => {
            let _ = writeln!(
                t,
                "\n[camera]\nkind = \"continuous\"   # the exact marker at every instant"
            );
        }
        Camera::Sampled {
            rate,
            latency,
            noise_px,
            shield,
            ..
        } => {
            let _ = writeln!(t, "\n[camera]\nkind = \"sampled\"\nrate = {rate}   # [Hz]\nlatency = {latency}   # frames\nnoise_px = {noise_px}\n\n[shield]\nkind = \"predictive\"\nhold = {}   # [s]\nmargin_px = {}\nsteps = {}", shield.hold, shield.margin_px, shield.steps);
        }
    }
    let _ = writeln!(t, "\n[sim]\nt_end = {t_end}   # [s]\ngoal_tolerance_px = {tol}");
    Ok(t)
}
