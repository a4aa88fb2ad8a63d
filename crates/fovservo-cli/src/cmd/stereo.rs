//! The 3-D stereo side of `simulate`, `sweep`, `compare` and `check-rig`:
//! the same commands and flags, 3-vectors in the outputs.

use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use fovservo::stereo::Vec3;
use fovservo::NavigationFunction;
use fovservo_sim::stereo::certify::{certify, Effort};
use fovservo_sim::stereo::sweep::{self as ssweep, StereoRow, StereoStarts};
use fovservo_sim::stereo::{StereoLaw, StereoLoop, StereoRun, StereoSample, StereoScenario};
use fovservo_sim::sweep::Summary;
use serde_json::{json, Value};

use crate::cmd::{check_rig, compare, simulate, sweep};
use crate::output::{fail, finish, OutDir, EXIT_INVALID};
use crate::plot;
use crate::plot::stereo::StereoTrajectory;

fn v3(v: Vec3) -> Value {
    json!([v[0], v[1], v[2]])
}

fn print(text: &str) -> ExitCode {
    finish(text, ExitCode::SUCCESS)
}

fn run_json(law: &str, i: usize, r: &StereoRun) -> Value {
    json!({
        "controller": law,
        "start": i,
        "outcome": r.outcome.as_str(),
        "time_to_converge": r.metrics.time_to_converge,
        "t_end": r.last.t,
        "final_point": v3(r.last.x),
        "goal_point": v3(r.goal_point),
        "exit": r.exit.map(|e| json!({"t": e.t, "x": v3(e.x), "limit": e.limit.name()})),
        "min_margins": r.metrics.min_margins,
        "min_one_minus_phi": r.metrics.min_one_minus_phi,
        "path_length": r.metrics.path_length,
        "path_ratio": r.metrics.path_ratio,
        "peak_speed": r.metrics.peak_speed,
        "certificate": r.metrics.certificate.map(|c| json!({"phi": c.phi, "energy": c.energy, "level": c.level, "holds": c.holds()})),
        "max_energy_rise": r.metrics.max_energy_rise,
        "dropped_frames": r.metrics.dropped_frames,
        "max_row_disagreement_px": r.metrics.max_row_disagreement_px,
        "shield": r.metrics.shield.map(|s| json!({"frames": s.frames, "scaled": s.scaled, "min_factor": s.min_factor, "mean_factor": s.mean_factor,
                "energy_not_kept": s.energy_not_kept, "no_safe_command": s.no_safe_command,
                "first_no_safe_command": s.first_no_safe_command})),
        "steps": r.metrics.steps,
    })
}

fn trace_csv(runs: &[(String, usize, Vec<StereoSample>)]) -> String {
    let mut s = String::from("controller,start,t,x,y,z,vx,vy,vz,y1,y2,y3,phi,margin,u1,u2,u3,energy\n");
    let o = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    for (law, i, trace) in runs {
        for p in trace {
            let _ = writeln!(
                s,
                "{law},{i},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                p.t,
                p.x[0],
                p.x[1],
                p.x[2],
                p.v[0],
                p.v[1],
                p.v[2],
                p.y[0],
                p.y[1],
                p.y[2],
                o(p.phi),
                p.margin,
                p.command[0],
                p.command[1],
                p.command[2],
                o(p.energy)
            );
        }
    }
    s
}

/// `fovservo simulate` on a stereo scenario.
pub fn simulate(sc: &StereoScenario, args: &simulate::Args) -> ExitCode {
    let sim = match sc.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let lp = sc.closed_loop(&sim);
    let law = sim.law.name().to_string();
    let name = sc.name();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(&name));
    let outdir = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let mut runs = Vec::new();
    let mut results = Vec::new();
    for (i, start) in sim.starts.iter().enumerate() {
        let mut trace = Vec::new();
        match lp.run(*start, &mut trace) {
            Ok(r) => results.push(r),
            Err(e) => return simulate::interrupted_or(format!("start {i}: {e}")),
        }
        runs.push((law.clone(), i, trace));
    }
    let summary = json!({
        "fovservo": env!("CARGO_PKG_VERSION"),
        "scenario": name,
        "scenario_toml": toml::to_string(&sc.file).unwrap_or_default(),
        "rig": {"kind": "stereo", "baseline": sc.phi.rig().baseline(),
                "columns": [sc.phi.rig().columns().min(), sc.phi.rig().columns().max()],
                "rows": [sc.phi.rig().rows().min(), sc.phi.rig().rows().max()]},
        "goal_image": v3(sc.phi.image_nf().goal()),
        "goal_point": v3(sc.phi.goal_point()),
        "runs": results.iter().enumerate().map(|(i, r)| run_json(&law, i, r)).collect::<Vec<_>>(),
    });
    let mut written = Vec::new();
    let files = [
        ("trace.csv", trace_csv(&runs)),
        (
            "summary.json",
            serde_json::to_string_pretty(&summary).unwrap_or_default(),
        ),
    ];
    for (f, text) in files {
        match outdir.write(f, text.as_bytes()) {
            Ok(p) => written.push(p),
            Err(e) => return fail(e, 1),
        }
    }
    let dir = outdir.path();
    if !args.no_plots {
        let trajectories: Vec<StereoTrajectory> = runs
            .iter()
            .zip(&results)
            .map(|((l, _, t), r)| StereoTrajectory {
                label: l.clone(),
                color: plot::color_for(l, 0),
                samples: t,
                outcome: r.outcome,
            })
            .collect();
        match plot::stereo::stereo_plots_px(
            dir,
            "stereo",
            &name,
            &sc.phi,
            &trajectories,
            plot::stereo::pixel_axes(&sc.file),
        ) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(format!("plotting: {e}"), 1),
        }
        let goal = sc.phi.image_nf().goal();
        let alpha = match sim.law {
            StereoLaw::NfSecond(l) => Some(l.alpha()),
            _ => None,
        };
        let series: Vec<plot::TimeSeries> = trajectories
            .iter()
            .map(|t| plot::TimeSeries {
                label: t.label.clone(),
                color: t.color,
                alpha,
                rows: t
                    .samples
                    .iter()
                    .map(|s| plot::TimeRow {
                        t: s.t,
                        image_error: (s.y - goal).norm(),
                        phi: s.phi,
                        margin: s.margin,
                        command: s.command.norm(),
                        energy: s.energy,
                    })
                    .collect(),
            })
            .collect();
        match plot::time_series_of(dir, "time", &format!("{name}: time series"), &series) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(format!("plotting: {e}"), 1),
        }
    }
    let written = match outdir.commit(&written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    if args.json {
        return print(&format!(
            "{}\n",
            serde_json::to_string_pretty(&summary).unwrap_or_default()
        ));
    }
    if args.quiet {
        return ExitCode::SUCCESS;
    }
    let mut s = format!("{name}: {law}, stereo rig δ = {} m\n", sc.phi.rig().baseline());
    let _ = writeln!(
        s,
        "{:>5}  {:>28}  {:>13}  {:>10}  {:>12}  {:>10}",
        "start", "point [m]", "outcome", "t_goal [s]", "min margin", "path ratio"
    );
    for (i, (start, r)) in sim.starts.iter().zip(&results).enumerate() {
        let p = start.point;
        let _ = writeln!(
            s,
            "{:>5}  {:>28}  {:>13}  {:>10}  {:>12.4e}  {:>10.3}",
            i,
            format!("[{:.3}, {:.3}, {:.3}]", p[0], p[1], p[2]),
            r.outcome.as_str(),
            r.metrics
                .time_to_converge
                .map_or("-".into(), |t| format!("{t:.3}")),
            r.metrics
                .min_margins
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
            r.metrics.path_ratio
        );
    }
    s.push_str("\nwrote:\n");
    for w in &written {
        let _ = writeln!(s, "  {}", w.display());
    }
    print(&s)
}

/// Runs a stereo sweep over `range`, streaming rows to `csv` when given.
fn sweep_rows(
    lp: &StereoLoop,
    starts: &StereoStarts,
    range: std::ops::Range<usize>,
    mut csv: Option<&mut dyn Write>,
    bar: Option<&indicatif::ProgressBar>,
    stop: &AtomicBool,
) -> Result<(Summary<StereoRow>, Vec<StereoRow>, bool), String> {
    let mut summary = Summary::default();
    let mut kept = Vec::new();
    let stride = (range.end - range.start).div_ceil(sweep::PLOT_ROWS).max(1);
    let first = range.start;
    let mut write_error = None;
    let interrupted = ssweep::run(lp, starts, range, stop, |rows, done| {
        for r in rows {
            summary.add(r);
            if (r.index - first) % stride == 0 {
                kept.push(*r);
            }
            if let (Some(w), None) = (csv.as_deref_mut(), &write_error) {
                if let Err(e) = writeln!(w, "{}", r.to_csv()) {
                    write_error = Some(e.to_string());
                }
            }
        }
        if let Some(b) = bar {
            b.inc(done as u64);
        }
    })?;
    match write_error {
        Some(e) => Err(e),
        None => Ok((summary, kept, interrupted)),
    }
}

/// The validated simulation tables and the sweep's start specification.
fn simulation_and_starts(
    sc: &StereoScenario,
    start: &sweep::StartArgs,
) -> Result<
    (
        fovservo_sim::stereo::scenario::StereoSimulation,
        fovservo_sim::sweep::StartSpec,
    ),
    String,
> {
    let sim = sc.simulation().map_err(|e| e.to_string())?;
    let spec = start.spec(sim.law.order())?;
    Ok((sim, spec))
}

/// `fovservo sweep` on a stereo scenario.
pub fn sweep(sc: &StereoScenario, args: &sweep::Args, shard: (usize, usize)) -> ExitCode {
    let (sim, spec) = match simulation_and_starts(sc, &args.start) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let lp = sc.closed_loop(&sim);
    let starts = StereoStarts::new(&sc.phi, spec);
    let count = starts.count();
    let range = sweep::shard_range(count, shard.0, shard.1);
    let name = sc.name();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(format!("{name}-sweep")));
    let outdir = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let mut csv = match sweep::RowsFile::create(&outdir, StereoRow::HEADER) {
        Ok(f) => f,
        Err(e) => return fail(e, 1),
    };
    let bar = sweep::progress(args.quiet, range.end - range.start);
    let stop = sweep::stop_on_interrupt();
    let started = Instant::now();
    let result = sweep_rows(
        &lp,
        &starts,
        range.clone(),
        Some(csv.writer()),
        bar.as_ref(),
        stop,
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let (summary, kept, interrupted) = match result {
        Ok(r) => r,
        Err(e) => return fail(e, 1),
    };
    let csv_path = match csv.finish() {
        Ok(p) => p,
        Err(e) => return fail(e, 1),
    };
    let elapsed = started.elapsed().as_secs_f64();
    let meta = json!({
        "scenario": name, "scenario_toml": toml::to_string(&sc.file).unwrap_or_default(),
        "controller": sim.law.name(), "starts": args.start.starts, "space": args.start.space,
        "seed": args.start.seed, "max_speed": args.start.max_speed, "candidates": count,
        "shard": { "index": shard.0, "of": shard.1, "range": [range.start, range.end] },
    });
    let mut out = sweep::summary_json(&summary, &meta);
    out["interrupted"] = json!(interrupted);
    out["elapsed_s"] = json!(elapsed);
    out["starts_per_second"] = json!(summary.total as f64 / elapsed.max(1e-9));
    let text = serde_json::to_string_pretty(&out).unwrap_or_default();
    let summary_path = match outdir.write("summary.json", text.as_bytes()) {
        Ok(p) => p,
        Err(e) => return fail(e, 1),
    };
    let mut written = vec![csv_path, summary_path];
    let dir = outdir.path();
    if !args.no_plots {
        // The first 300 plotted starts' trajectories in both views and images.
        let traces: Vec<(Vec<StereoSample>, fovservo_sim::Outcome)> = kept
            .iter()
            .take(300)
            .filter_map(|r| {
                let mut t = Vec::new();
                lp.run(r.start, &mut t).ok().map(|run| (t, run.outcome))
            })
            .collect();
        let trajectories: Vec<StereoTrajectory> = traces
            .iter()
            .map(|(t, o)| StereoTrajectory {
                label: format!(
                    "{} ({} of {} starts)",
                    sim.law.name(),
                    traces.len(),
                    summary.total
                ),
                color: plot::color_for(sim.law.name(), 0),
                samples: t,
                outcome: *o,
            })
            .collect();
        match plot::stereo::stereo_plots_px(
            dir,
            "sweep",
            &name,
            &sc.phi,
            &trajectories,
            plot::stereo::pixel_axes(&sc.file),
        ) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(format!("plotting: {e}"), 1),
        }
        match plot::stereo::stereo_basins(dir, &name, &sc.phi, &kept) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(format!("plotting: {e}"), 1),
        }
    }
    let written = match outdir.commit(&written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    let code = if args.json {
        print(&format!("{text}\n"))
    } else if args.quiet {
        ExitCode::SUCCESS
    } else {
        print(&sweep::report(&out, &written))
    };
    if interrupted && code == ExitCode::SUCCESS {
        sweep::interrupted_code()
    } else {
        code
    }
}

/// `fovservo compare` on a stereo scenario: the NF law against the
/// classical law of the same order, on the same starts, the classical gain
/// set to the NF's slowest local rate at the goal.
pub fn compare(sc: &StereoScenario, args: &compare::Args) -> ExitCode {
    if args.shield_classical {
        return fail(
            "--shield-classical is for planar scenarios; a stereo comparison runs each law as its scenario says",
            EXIT_INVALID,
        );
    }
    let (sim, spec) = match simulation_and_starts(sc, &args.start) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let jacobian = compare::classical_jacobian(&args.classical_jacobian);
    let [nf_law, classical] = match contenders(sc, &sim, jacobian) {
        Ok(c) => c,
        Err((e, code)) => return fail(e, code),
    };
    let starts = StereoStarts::new(&sc.phi, spec);
    let name = sc.name();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(format!("{name}-compare")));
    let outdir = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let stop = sweep::stop_on_interrupt();
    let mut contenders = Vec::new();
    let mut interrupted = false;
    for law in [nf_law, classical] {
        if interrupted {
            break;
        }
        let lp = StereoLoop {
            law,
            ..sc.closed_loop(&sim)
        };
        match sweep_rows(&lp, &starts, 0..starts.count(), None, None, stop) {
            Ok((s, _, stopped)) => {
                let mut j = sweep::summary_json(&s, &json!({"controller": law.name()}));
                j["controller"] = json!(law.name());
                j["interrupted"] = json!(stopped);
                interrupted |= stopped;
                contenders.push(j);
            }
            Err(e) => return fail(e, 1),
        }
    }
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
        sweep::interrupted_code()
    } else {
        ExitCode::SUCCESS
    };
    if args.quiet {
        return done;
    }
    let mut s = format!("{name}: {} starts\n", args.start.starts);
    let _ = writeln!(
        s,
        "{:<20} {:>10} {:>9} {:>9} {:>11} {:>12}",
        "controller", "converged", "left_fov", "behind", "time_limit", "median t [s]"
    );
    for c in &contenders {
        let o = &c["outcomes"];
        let _ = writeln!(
            s,
            "{:<20} {:>10} {:>9} {:>9} {:>11} {:>12}",
            c["controller"].as_str().unwrap_or(""),
            o["converged"].as_u64().unwrap_or(0),
            o["left_fov"].as_u64().unwrap_or(0),
            o["behind_camera"].as_u64().unwrap_or(0),
            o["time_limit"].as_u64().unwrap_or(0),
            c["time_to_converge"]["p50"]
                .as_f64()
                .map_or("-".into(), |t| format!("{t:.3}"))
        );
    }
    if interrupted {
        s.push_str("INTERRUPTED: compare.json holds the starts done so far.\n");
    }
    let _ = writeln!(s, "\nwrote:\n  {}", path.display());
    finish(&s, done)
}

/// The scenario's NF law and the classical law of the same order, its gain
/// at the NF's slowest local rate at the goal (first order: `g λ_min` of the
/// metric's Hessian; second order: the stiffness `α λ_min(∇²φ)`), with the
/// same speed limit, or damping and force limit.
///
/// # Errors
/// A message and exit code when the scenario has no NF law or the NF has no
/// Hessian at the goal.
pub fn contenders(
    sc: &StereoScenario,
    sim: &fovservo_sim::stereo::scenario::StereoSimulation,
    jacobian: fovservo::ClassicalJacobian,
) -> Result<[StereoLaw; 2], (String, u8)> {
    let nf = sc.phi.image_nf();
    let goal = sc.phi.goal_point();
    let min_eig = |m| fovservo::math::min_symmetric_eigenvalue(&m);
    let dc_goal = sc.phi.rig().jacobian(goal).map_err(|e| (e.to_string(), 1))?;
    let (h_img, h_task) = match (nf.hessian(&nf.goal()), sc.phi.hessian(goal)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return Err(("the NF's Hessian at the goal is not defined".into(), 1)),
    };
    let classical =
        match sim.law {
            StereoLaw::NfFirst(l) => {
                let rate = l.gain()
                    * match l.metric() {
                        fovservo::Metric::Image => min_eig(h_img),
                        _ => min_eig(h_task),
                    };
                fovservo::Classical::<3>::new(rate, jacobian, nf.goal(), dc_goal, l.speed_limit())
                    .map(StereoLaw::ClassicalVelocity)
            }
            StereoLaw::NfSecond(l) => {
                let stiffness = l.alpha() * min_eig(h_task);
                fovservo::Classical::<3>::new(stiffness, jacobian, nf.goal(), dc_goal, None).map(|law| {
                    StereoLaw::ClassicalForce {
                        law,
                        damping: l.damping(),
                        torque_limit: l.torque_limit(),
                    }
                })
            }
            _ => return Err((
                "this needs an NF controller in the scenario (the classical contender is derived from it)"
                    .into(),
                EXIT_INVALID,
            )),
        };
    Ok([sim.law, classical.map_err(|e| (e.to_string(), 1))?])
}

/// The stereo robustness study: both laws' sweeps at every calibration
/// error size (`baseline` or `focal`).
///
/// # Errors
/// A message and exit code.
pub fn robustness_points(
    args: &crate::cmd::robustness::Args,
    layout: fovservo_sim::sweep::Layout,
) -> Result<Vec<crate::cmd::robustness::Point>, (String, u8)> {
    use crate::cmd::robustness::{error_key, Point};
    if args.error == "rotation" {
        return Err((
            "--error rotation is camera 2's planar orientation; a stereo pair takes baseline or focal".into(),
            EXIT_INVALID,
        ));
    }
    let mut points = Vec::new();
    for &size in &args.sizes {
        let mut sets = args.set.clone();
        sets.push(error_key(&args.error, size));
        let bad = |e: String| {
            (
                format!("error size {}: {e}", fovservo_sim::scenario::short(size)),
                EXIT_INVALID,
            )
        };
        let sc = match simulate::load_any(&args.scenario, &sets).map_err(bad)? {
            fovservo_sim::AnyScenario::Stereo(s) => s,
            fovservo_sim::AnyScenario::Planar(_) => return Err(bad("not a stereo scenario".into())),
        };
        let sim = sc.simulation().map_err(|e| bad(e.to_string()))?;
        let starts = StereoStarts::new(
            &sc.phi,
            fovservo_sim::sweep::StartSpec {
                layout,
                space: fovservo_sim::sweep::Space::Task,
                seed: args.seed,
                max_speed: 0.0,
            },
        );
        for law in contenders(&sc, &sim, fovservo::ClassicalJacobian::Current)? {
            let lp = StereoLoop {
                law,
                ..sc.closed_loop(&sim)
            };
            let (s, _, stopped) = sweep_rows(
                &lp,
                &starts,
                0..starts.count(),
                None,
                None,
                crate::cmd::sweep::stop_on_interrupt(),
            )
            .map_err(|e| (e, 1))?;
            if stopped {
                return Ok(points);
            }
            points.push(Point::of(law.name(), size, &s));
        }
    }
    Ok(points)
}

/// `fovservo check-rig` on a stereo scenario: the prism NF's certificate.
pub fn check(sc: &StereoScenario, args: &check_rig::Args) -> ExitCode {
    let sizes = check_rig::bounded(
        "--grid",
        args.grid.unwrap_or(40),
        2,
        200,
        "lattice points a side, for a stereo rig",
    )
    .and_then(|grid| {
        check_rig::bounded(
            "--flows",
            args.flows.unwrap_or(10_000),
            1,
            1_000_000,
            "random flow starts, for a stereo rig",
        )
        .map(|flows| (grid, flows))
    });
    let (grid, flows) = match sizes {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let effort = Effort {
        flows,
        grid,
        ..Effort::default()
    };
    let started = Instant::now();
    let c = certify(&sc.phi, effort);
    let elapsed = started.elapsed().as_secs_f64();
    let name = sc.name();
    let rig = sc.phi.rig();
    let nf = sc.phi.image_nf();
    let yes = |b: bool| if b { "holds" } else { "FAILS" };
    let mut r = String::new();
    let _ = writeln!(r, "# {name}: stereo rig and prism NF certificate\n");
    let _ = writeln!(
        r,
        "rig: δ = {} m, columns [{}, {}], rows [{}, {}]; prism NF k = {}, collar ρ = {} (depth ≤ {:.4} m)",
        rig.baseline(),
        rig.columns().min(),
        rig.columns().max(),
        rig.rows().min(),
        rig.rows().max(),
        nf.k(),
        nf.collar(),
        rig.baseline() / nf.collar()
    );
    let g = sc.phi.goal_point();
    let _ = writeln!(
        r,
        "goal: image {:?}, point [{:.4}, {:.4}, {:.4}] m\n",
        nf.goal().as_slice(),
        g[0],
        g[1],
        g[2]
    );
    let _ = writeln!(
        r,
        "1. Hessian at the goal positive definite: {} (smallest eigenvalue {:.4e} image, {:.4e} task)",
        yes(c.hessian_image > 0.0 && c.hessian_task > 0.0),
        c.hessian_image,
        c.hessian_task
    );
    let _ = writeln!(
        r,
        "2. φ̃ = 1 on the boundary: {} (largest |φ̃ − 1| = {:.2e} over {} facet points)",
        yes(c.boundary_error < 1e-9),
        c.boundary_error,
        c.boundary_points
    );
    let _ = writeln!(r, "3. no other critical point: {} (smallest ‖∇φ̃‖/‖y − y*‖ = {:.3e} on {} lattice points; Newton: {} runs converged, {} away from the goal)", yes(c.min_gradient_ratio > 0.0 && c.newton.1 == 0), c.min_gradient_ratio, c.lattice_points, c.newton.0, c.newton.1);
    let _ = writeln!(
        r,
        "4. gradient flows reach the goal: {} ({} of {} random starts, {} left the prism, longest {} steps)",
        yes(c.flows.0 == c.flows.1 && c.flows_left == 0),
        c.flows.1,
        c.flows.0,
        c.flows_left,
        c.max_flow_steps
    );
    let _ = writeln!(
        r,
        "\ncertificate: {} ({elapsed:.1} s)",
        if c.holds() { "HOLDS" } else { "FAILS" }
    );
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(format!("{name}-check-rig")));
    let outdir = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let report_path = match outdir.write("check-rig.md", r.as_bytes()) {
        Ok(p) => p,
        Err(e) => return fail(e, 1),
    };
    // Flow paths as trajectories (their samples carry only positions).
    let samples: Vec<Vec<StereoSample>> = c
        .paths
        .iter()
        .map(|p| {
            p.iter()
                .map(|x| StereoSample {
                    t: 0.0,
                    q: *x,
                    x: *x,
                    v: Vec3::zeros(),
                    y: rig.image(*x).unwrap_or_else(|_| Vec3::repeat(f64::NAN)),
                    phi: None,
                    margin: 0.0,
                    command: Vec3::zeros(),
                    energy: None,
                })
                .collect()
        })
        .collect();
    let trajectories: Vec<StereoTrajectory> = samples
        .iter()
        .map(|s| StereoTrajectory {
            label: "gradient flow".into(),
            color: plot::color_for("nf", 0),
            samples: s,
            outcome: fovservo_sim::Outcome::Converged,
        })
        .collect();
    let mut written = vec![report_path];
    match plot::stereo::stereo_plots_px(
        outdir.path(),
        "check_rig",
        &name,
        &sc.phi,
        &trajectories,
        plot::stereo::pixel_axes(&sc.file),
    ) {
        Ok(w) => written.extend(w),
        Err(e) => return fail(format!("plotting: {e}"), 1),
    }
    let written = match outdir.commit(&written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    r.push_str("\nwrote:\n");
    for w in &written {
        let _ = writeln!(r, "  {}", w.display());
    }
    let code = print(&r);
    if c.holds() {
        code
    } else {
        ExitCode::from(1)
    }
}
