//! `fovservo check-rig SCENARIO|PRESET`: the hypotheses of Conjecture 2.1 for
//! the scenario's rig, each holds / fails with its numbers, and — when they
//! hold — a numerical certificate of the pulled-back box NF, with a plot.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use fovservo::rig::Corner;
use fovservo::{Mat2, Vec2};
use fovservo_sim::certify;
use fovservo_sim::scenario::{read_file, Model};

use crate::output::{fail, finish, OutDir, EXIT_INVALID};
use crate::plot;
use crate::plot::stereo::StereoTrajectory;
use fovservo::stereo::Vec3;
use fovservo::NavigationFunction;
use fovservo_sim::stereo::certify::Effort;
use fovservo_sim::stereo::StereoSample;
use fovservo_sim::stereo::StereoScenario;
use std::time::Instant;

/// Arguments of `fovservo check-rig`.
#[derive(clap::Args)]
#[command(
    after_help = "Exits 1 when a hypothesis fails (the report says which and why).\n\
Examples:\n  fovservo check-rig general-quad\n  fovservo check-rig paper-case1\n  fovservo check-rig stereo-basic --flows 2000"
)]
pub struct Args {
    /// A scenario file or a built-in preset.
    pub scenario: String,
    /// Grid side for the certificate's checks [default: 60 planar, 40 stereo].
    #[arg(long)]
    pub grid: Option<usize>,
    /// Gradient-flow starts: the grid side for a planar rig [default: 8];
    /// the number of random starts for a stereo rig [default: 10000].
    #[arg(long)]
    pub flows: Option<usize>,
    /// Output folder [default: fovservo-out/<scenario>-check-rig].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn yes(b: bool) -> &'static str {
    if b {
        "holds"
    } else {
        "FAILS"
    }
}

fn v(p: Vec2) -> String {
    format!("({:.4}, {:.4})", p[0], p[1])
}

/// Checks a count argument against its range (the work grows with its
/// square or cube, so a huge one would run for ever).
pub fn bounded(flag: &str, value: usize, min: usize, max: usize, what: &str) -> Result<usize, String> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(format!(
            "{flag} {value}: must be a whole number from {min} to {max} ({what})"
        ))
    }
}

/// Planar `--grid` and `--flows` (grid sides).
fn planar_effort(args: &Args) -> Result<(usize, usize), String> {
    Ok((
        bounded(
            "--grid",
            args.grid.unwrap_or(60),
            2,
            2000,
            "points a side of the check grid",
        )?,
        bounded(
            "--flows",
            args.flows.unwrap_or(8),
            2,
            200,
            "flow starts a side, for a planar rig",
        )?,
    ))
}

/// Runs `fovservo check-rig`.
pub fn run(args: Args) -> ExitCode {
    let file = match read_file(&args.scenario) {
        Ok(f) => f,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    if fovservo_sim::scenario::is_stereo(&file) {
        return match fovservo_sim::AnyScenario::load(&args.scenario) {
            Ok(fovservo_sim::AnyScenario::Stereo(s)) => run_stereo(&s, &args),
            Ok(_) => fail("not a stereo scenario", EXIT_INVALID),
            Err(e) => fail(e, EXIT_INVALID),
        };
    }
    let rig = match Model::rig_of(&file) {
        Ok(Some(r)) => r,
        Ok(None) => return fail("the scenario has no [rig]", EXIT_INVALID),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let (grid, flows) = match planar_effort(&args) {
        Ok(g) => g,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let name = file.name.clone().unwrap_or_else(|| "scenario".into());
    let vs = rig.visible_set();
    let h = vs.hypothesis();
    let mut r = String::new();
    let _ = writeln!(r, "# {name}: Conjecture 2.1 check\n");
    for (i, cam) in rig.cameras().iter().enumerate() {
        let _ = writeln!(
            r,
            "camera {}: pinhole {}, axis {}, FOV [{}, {}]",
            i + 1,
            v(cam.pinhole()),
            v(cam.axis()),
            cam.fov.min(),
            cam.fov.max()
        );
    }
    let _ = writeln!(r);
    if vs.is_empty() {
        let _ = writeln!(r, "The two fields of view do not meet: the visible set is empty (are the cameras facing away from each other?).");
    } else {
        if vs.is_bounded() {
            let _ = writeln!(
                r,
                "visible set V: {} vertices, area {:.4} m²",
                vs.vertices().len(),
                vs.area()
            );
        } else {
            let _ = writeln!(
                r,
                "visible set V: unbounded, {} vertices (far ones at infinity)",
                vs.vertices().len()
            );
        }
        for (x, c) in vs.vertices().iter().zip(vs.corners()) {
            let what = match c {
                Corner::RayCrossing { limits } => format!(
                    "camera 1's y_{} ray × camera 2's y_{} ray",
                    if limits[0] == 0 { "min" } else { "max" },
                    if limits[1] == 0 { "min" } else { "max" }
                ),
                Corner::Pinhole { camera } => format!("the pinhole of camera {camera}"),
                Corner::Far => "at infinity".into(),
                Corner::Degenerate => "several boundary lines at one point".into(),
            };
            let _ = writeln!(
                r,
                "  {} — {what}",
                if matches!(c, Corner::Far) {
                    "(far)".to_string()
                } else {
                    v(*x)
                }
            );
        }
        if let Some(cone) = vs.recession_cone() {
            let _ = writeln!(
                r,
                "  unbounded: V extends to infinity between directions {} and {}",
                v(cone.from),
                v(cone.to)
            );
        }
    }
    let _ = writeln!(r, "\nhypotheses of Conjecture 2.1:");
    let _ = writeln!(
        r,
        "  1. V is compact (bounded, non-empty interior): {}",
        yes(h.compact)
    );
    let crossings = vs
        .corners()
        .iter()
        .filter(|c| matches!(c, Corner::RayCrossing { .. }))
        .count();
    let _ = writeln!(
        r,
        "  2. V is a quadrilateral whose corners are the four crossings of a camera-1 boundary ray with a camera-2 one: {} ({} vertices, {} of them such crossings)",
        yes(h.ray_corner_quadrilateral),
        vs.vertices().len(),
        crossings
    );
    let p = vs.pinholes();
    let _ = writeln!(
        r,
        "  3. the line through the pinholes {} and {} misses V (so det Dc ≠ 0 on V and c is injective there): {}",
        v(p[0]),
        v(p[1]),
        yes(h.baseline_misses)
    );
    if let Some(ys) = rig.singular_image() {
        let [f1, f2] = rig.fovs();
        let inside = f1.contains(ys[0]) && f2.contains(ys[1]);
        let _ = writeln!(
            r,
            "     (the pinhole line images to y = {}, {} the image box)",
            v(ys),
            if inside { "INSIDE" } else { "outside" }
        );
    }
    // The goal in task space, for the plot: the file's point, or the
    // triangulated image.
    let goal_point = file
        .goal
        .point
        .as_deref()
        .and_then(|g| (g.len() == 2).then(|| Vec2::new(g[0], g[1])))
        .or_else(|| {
            file.goal
                .image
                .as_deref()
                .and_then(|g| (g.len() == 2).then(|| Vec2::new(g[0], g[1])))
                .and_then(|y| rig.triangulate(y).ok())
        });
    let uses_chain = file.nav.as_ref().is_some_and(|n| n.kind == "chain");
    let mut written = Vec::new();
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(format!("{name}-check-rig")));
    let outdir = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let all = h.all();
    if all {
        let gain = file
            .nav
            .as_ref()
            .and_then(|n| n.gain)
            .map_or(Mat2::identity(), |k| {
                Mat2::new(k[0][0], k[0][1], k[1][0], k[1][1])
            });
        let [f1, f2] = rig.fovs();
        let goal = file
            .goal
            .image
            .as_deref()
            .and_then(|g| (g.len() == 2).then(|| Vec2::new(g[0], g[1])))
            .unwrap_or_else(|| Vec2::new(0.5 * (f1.min() + f1.max()), 0.5 * (f2.min() + f2.max())));
        match certify::certify(&rig, gain, goal, grid, flows) {
            Ok(c) => {
                let _ = writeln!(
                    r,
                    "\nbox NF (eq. 2.21) pulled back, goal y* = {}, numerically certified on a {}² grid:",
                    v(goal),
                    grid
                );
                let _ = writeln!(
                    r,
                    "  c(V) is the whole box (corner images within {:.1e}): {}",
                    c.corner_error,
                    yes(c.corner_error < 1e-6)
                );
                let _ = writeln!(
                    r,
                    "  det Dc of one sign: [{:.4e}, {:.4e}]: {}",
                    c.det_range.0,
                    c.det_range.1,
                    yes(c.det_range.0 * c.det_range.1 > 0.0)
                );
                let _ = writeln!(
                    r,
                    "  c⁻¹(c(x)) = x within {:.1e}: {}",
                    c.round_trip_error,
                    yes(c.round_trip_error < 1e-8)
                );
                let _ = writeln!(r, "  no critical point but the goal: min ‖∇φ‖/‖y − y*‖ = {:.3e}; Newton converged {} times, {} off the goal: {}", c.min_gradient_ratio, c.newton.0, c.newton.1, yes(c.min_gradient_ratio > 0.0 && c.newton.1 == 0));
                let _ = writeln!(
                    r,
                    "  descent flows ẋ = −(DcᵀDc)⁻¹∇φ (image: ẏ = −∇φ̃) reach the goal: {} of {}: {}",
                    c.flows.1,
                    c.flows.0,
                    yes(c.flows.0 == c.flows.1)
                );
                let _ = writeln!(
                    r,
                    "\ncertificate: {}",
                    if c.holds() {
                        "the pulled-back box NF is a navigation function on V (numerically)"
                    } else {
                        "NOT certified"
                    }
                );
                let title = format!("{name}: visible set and certified flows");
                match plot::rig_check::rig_check_view(
                    outdir.path(),
                    "check_rig",
                    &plot::RigCheckView {
                        rig: &rig,
                        paths: &c.paths,
                        goal: goal_point,
                        title: &title,
                        note: None,
                    },
                ) {
                    Ok(w) => written.extend(w),
                    Err(e) => return fail(format!("plotting: {e}"), 1),
                }
            }
            Err(e) => {
                let _ = writeln!(r, "\nthe box NF could not be built: {e}");
            }
        }
    } else {
        let _ = writeln!(r, "\nThe box NF (eq. 2.21) is not a navigation function on this rig's visible set; a scenario with nav.kind = \"box\" on it is refused.");
        if uses_chain {
            let _ = writeln!(r, "This scenario uses the chain NF (nav.kind = \"chain\", eq. 2.17), built for this rig's parallel cameras: it does not rest on Conjecture 2.1, so these failures do not concern it.");
        }
        let title = format!("{name}: visible set (hypotheses fail)");
        match plot::rig_check::rig_check_view(
            outdir.path(),
            "check_rig",
            &plot::RigCheckView {
                rig: &rig,
                paths: &[],
                goal: goal_point,
                title: &title,
                note: uses_chain.then(|| {
                    "This scenario uses the chain NF (eq. 2.17), which does not need these hypotheses."
                        .to_string()
                }),
            },
        ) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(format!("plotting: {e}"), 1),
        }
    }
    match outdir.write("check_rig.md", r.as_bytes()) {
        Ok(p) => written.insert(0, p),
        Err(e) => return fail(e, 1),
    }
    let written = match outdir.commit(&written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    r.push_str("\nwrote:\n");
    for w in &written {
        r.push_str(&format!("  {}\n", w.display()));
    }
    // The check ran; a rig that fails a hypothesis exits 1.
    finish(&r, if all { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// `fovservo check-rig` on a stereo scenario: the prism NF's certificate.
pub(crate) fn run_stereo(sc: &StereoScenario, args: &Args) -> ExitCode {
    let sizes = bounded(
        "--grid",
        args.grid.unwrap_or(40),
        2,
        200,
        "lattice points a side, for a stereo rig",
    )
    .and_then(|grid| {
        bounded(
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
    let c = fovservo_sim::stereo::certify::certify(&sc.model, effort);
    let elapsed = started.elapsed().as_secs_f64();
    let name = sc.name();
    let rig = sc.model.rig();
    let nf = sc.model.image_nf();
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
    let g = sc.model.goal_point();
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
    let report_path = match outdir.write("check_rig.md", r.as_bytes()) {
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
        &sc.model,
        &trajectories,
        crate::plot::stereo::pixel_axes(&sc.file),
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
    let code = finish(&r, ExitCode::SUCCESS);
    if c.holds() {
        code
    } else {
        ExitCode::from(1)
    }
}
