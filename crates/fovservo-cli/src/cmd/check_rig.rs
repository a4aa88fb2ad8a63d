//! `fovservo check-rig SCENARIO|PRESET`: the scenario's rig and the
//! numerical certificate of its pulled-back NF, one report for every rig
//! (`fovservo_sim::certify`). A planar rig is described with the hypotheses
//! of Conjecture 2.1, each holds / fails with its numbers (the box NF needs
//! them; the chain NF of a parallel rig does not); the stereo pair with its
//! prism. A plot of the rig and some certified flows goes beside
//! `check_rig.md`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use fovservo::rig::Corner;
use fovservo::stereo::Vec3;
use fovservo::{BoxNf, Mat2, NavigationFunction, Rig, Vec2, VecN};
use fovservo_sim::certify::{self, Effort, NfCertificate};
use fovservo_sim::scenario::{read_file, Model, ScenarioFile};
use fovservo_sim::stereo::{StereoSample, StereoScenario};
use fovservo_sim::{AnyScenario, Scenario};

use crate::output::{fail, finish, OutDir, EXIT_INVALID};
use crate::plot;
use crate::plot::stereo::StereoTrajectory;

/// Arguments of `fovservo check-rig`.
#[derive(clap::Args)]
#[command(
    after_help = "Exits 0 when the scenario's NF is certified, 1 when it is not (a hypothesis or a check fails: \
the report says which and why), 2 on invalid input.\n\
Examples:\n  fovservo check-rig general-quad\n  fovservo check-rig paper-case1\n  fovservo check-rig stereo-basic --flows 2000"
)]
pub struct Args {
    /// A scenario file or a built-in preset.
    pub scenario: String,
    /// Lattice points a side for the certificate's checks [default: 60 planar, 40 stereo].
    #[arg(long)]
    pub grid: Option<usize>,
    /// Gradient flows from uniform random starts [default: 10000].
    #[arg(long)]
    pub flows: Option<usize>,
    /// Output folder [default: fovservo-out/<scenario>-check-rig].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Flow paths drawn in the plots (the first ones).
const PATHS_SHOWN: usize = 60;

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

/// `--grid` and `--flows` for an `n`-dimensional image domain.
fn effort(args: &Args, n: usize) -> Result<Effort, String> {
    let default = Effort::default_for(n);
    let (max_grid, what) = if n <= 2 {
        (2000, "lattice points a side, for a planar rig")
    } else {
        (200, "lattice points a side, for a stereo rig")
    };
    Ok(Effort {
        grid: bounded("--grid", args.grid.unwrap_or(default.grid), 2, max_grid, what)?,
        flows: bounded(
            "--flows",
            args.flows.unwrap_or(default.flows),
            1,
            1_000_000,
            "gradient flows from random starts",
        )?,
        keep_paths: PATHS_SHOWN,
        ..default
    })
}

/// What a check produced: the report, the plots written, and whether the
/// scenario's NF is certified.
struct Checked {
    report: String,
    plots: Vec<PathBuf>,
    certified: bool,
}

/// Runs `fovservo check-rig`.
pub fn run(args: Args) -> ExitCode {
    if crate::cmd::panda::is_preset(&args.scenario) && !std::path::Path::new(&args.scenario).exists() {
        return fail(crate::cmd::panda::not_a_scenario(&args.scenario), EXIT_INVALID);
    }
    let file = match read_file(&args.scenario) {
        Ok(f) => f,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let stereo = fovservo_sim::scenario::is_stereo(&file);
    let effort = match effort(&args, if stereo { 3 } else { 2 }) {
        Ok(e) => e,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let name = file.name.clone().unwrap_or_else(|| "scenario".into());
    // Validate what can be refused before anything is written.
    let stereo_scenario = if stereo {
        match AnyScenario::load(&args.scenario) {
            Ok(AnyScenario::Stereo(s)) => Some(s),
            Ok(_) => return fail("not a stereo scenario", EXIT_INVALID),
            Err(e) => return fail(e, EXIT_INVALID),
        }
    } else {
        None
    };
    let rig = if stereo {
        None
    } else {
        match Model::rig_of(&file) {
            Ok(Some(r)) => Some(r),
            Ok(None) => return fail("the scenario has no [rig]: check-rig needs one", EXIT_INVALID),
            Err(e) => return fail(e, EXIT_INVALID),
        }
    };
    let outdir = match OutDir::create_or_default(args.out.as_deref(), &format!("{name}-check-rig")) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let checked = match (&stereo_scenario, &rig) {
        (Some(sc), _) => check_stereo(sc, effort, outdir.path()),
        (None, Some(rig)) => check_planar(&name, rig, &file, effort, outdir.path()),
        (None, None) => unreachable!("a planar scenario without a rig was refused above"),
    };
    let Checked {
        mut report,
        plots,
        certified,
    } = match checked {
        Ok(c) => c,
        Err(e) => return fail(format!("plotting: {e}"), 1),
    };
    let mut written = match outdir.write("check_rig.md", report.as_bytes()) {
        Ok(p) => vec![p],
        Err(e) => return fail(e, 1),
    };
    written.extend(plots);
    if let Err(e) = outdir.commit_listed(&written, &mut report) {
        return fail(e, 1);
    }
    finish(
        &report,
        if certified {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        },
    )
}

/// The certificate's four checks (and a planar rig's own three), in words.
fn report_certificate<const N: usize>(r: &mut String, c: &NfCertificate<N>, nf: &str, seconds: f64) {
    if let Some(rc) = &c.rig {
        for (check, holds) in [
            (
                format!(
                    "c(V) is the whole box (corner images within {:.1e})",
                    rc.corner_error
                ),
                rc.corner_error < 1e-6,
            ),
            (
                format!(
                    "det Dc of one sign on the lattice: [{:.4e}, {:.4e}]",
                    rc.det_range.0, rc.det_range.1
                ),
                rc.det_range.0 * rc.det_range.1 > 0.0,
            ),
            (
                format!("c⁻¹(c(x)) = x on the lattice within {:.1e}", rc.round_trip_error),
                rc.round_trip_error < 1e-8,
            ),
        ] {
            let _ = writeln!(r, "  {check}: {}", yes(holds));
        }
    }
    let _ = writeln!(
        r,
        "  1. Hessian at the goal positive definite: {} (smallest eigenvalue {:.4e} image, {:.4e} task)",
        yes(c.hessian_holds()),
        c.hessian_image,
        c.hessian_task
    );
    let _ = writeln!(
        r,
        "  2. φ̃ = 1 on the boundary: {} (largest |φ̃ − 1| = {:.2e} at {} boundary points located along rays from the goal)",
        yes(c.boundary_holds()),
        c.boundary_error,
        c.boundary_points
    );
    let _ = writeln!(
        r,
        "  3. no critical point but the goal: {} (smallest ‖∇φ̃‖/‖y − y*‖ = {:.3e} on {} lattice points; Newton: {} runs converged, {} away from the goal)",
        yes(c.critical_points_hold()),
        c.min_gradient_ratio,
        c.lattice_points,
        c.newton.0,
        c.newton.1
    );
    let _ = writeln!(
        r,
        "  4. gradient flows ẏ = −∇φ̃ (task space: ẋ = −(DcᵀDc)⁻¹∇φ) reach the goal: {} ({} of {} random starts, {} left the domain, longest {} steps; the plot shows {} of them)",
        yes(c.flows_hold()),
        c.flows.1,
        c.flows.0,
        c.flows_left,
        c.max_flow_steps,
        c.paths.len()
    );
    let _ = writeln!(
        r,
        "\ncertificate: {} ({seconds:.1} s)",
        if c.holds() {
            format!("HOLDS — the pulled-back {nf} is a navigation function on the safe set, numerically (evidence; the proofs are in docs/proofs.md)")
        } else {
            format!("FAILS — the pulled-back {nf} is NOT certified")
        }
    );
}

/// The goal point of a planar file, for the plot: its point, or its image
/// triangulated.
fn planar_goal_point(file: &ScenarioFile, rig: &Rig) -> Option<Vec2> {
    let pair = |g: &Option<Vec<f64>>| {
        g.as_deref()
            .and_then(|g| (g.len() == 2).then(|| Vec2::new(g[0], g[1])))
    };
    pair(&file.goal.point).or_else(|| pair(&file.goal.image).and_then(|y| rig.triangulate(y).ok()))
}

/// The box NF of a file whose rig satisfies the hypotheses but which does
/// not build as a scenario (no goal, say): its gain, and its goal image or
/// the box's centre.
fn fallback_box_nf(file: &ScenarioFile, rig: &Rig) -> Result<BoxNf, fovservo::Error> {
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
    BoxNf::new([f1.min(), f2.min()], [f1.max(), f2.max()], gain, goal)
}

/// A planar rig: its description and hypotheses, then the certificate of
/// the scenario's own NF.
fn check_planar(
    name: &str,
    rig: &Rig,
    file: &ScenarioFile,
    effort: Effort,
    dir: &Path,
) -> Result<Checked, Box<dyn std::error::Error>> {
    let (mut r, all) = describe_planar(name, rig);
    let goal_point = planar_goal_point(file, rig);
    let started = Instant::now();
    let model = Scenario::from_file(file.clone()).map(|s| s.model);
    let safe = model.as_ref().map(plot::geometry::safe_set).unwrap_or_default();
    let certified_nf = match model {
        Ok(Model::RigBox(p)) => Some((
            certify::certify_box(p.rig(), *p.image_nf(), effort),
            format!("box NF (eq. 2.21, {} form)", p.image_nf().form().name()),
            p.image_nf().goal(),
        )),
        Ok(Model::ParallelChain(p)) => {
            let _ = writeln!(
                r,
                "\nThis scenario uses the chain NF (nav.kind = \"chain\", eq. 2.17), built for the parallel rig's triangle: it does not rest on Conjecture 2.1, so the hypotheses above do not concern it."
            );
            Some((
                Ok(certify::certify(&p, effort)),
                format!("chain NF (eq. 2.17, {} form)", p.image_nf().form().name()),
                p.image_nf().goal(),
            ))
        }
        Ok(Model::ImageChain(_)) => None,
        Err(e) if all => {
            let _ = writeln!(
                r,
                "\nthe scenario does not build ({e}); certifying the box NF with its gain and goal instead."
            );
            let nf = fallback_box_nf(file, rig);
            let goal = nf.as_ref().map_or(Vec2::zeros(), NavigationFunction::goal);
            Some((
                nf.map_err(certify::CertifyError::from)
                    .and_then(|nf| certify::certify_box(rig, nf, effort)),
                "box NF (eq. 2.21)".to_string(),
                goal,
            ))
        }
        Err(_) => None,
    };
    let chain_note = matches!(certified_nf, Some((_, ref nf, _)) if nf.starts_with("chain")).then(|| {
        "This scenario uses the chain NF (eq. 2.17), which does not need these hypotheses.".to_string()
    });
    let (paths, flows_run, certified, title) = match certified_nf {
        Some((Ok(c), nf, goal)) => {
            let _ = writeln!(r, "\nthe {nf} pulled back, goal y* = {}:", v(goal));
            report_certificate(&mut r, &c, &nf, started.elapsed().as_secs_f64());
            let ok = c.holds();
            let title = format!("{name}: visible set and certified flows");
            (c.paths, c.flows.0, ok, title)
        }
        Some((Err(e), nf, _)) => {
            let _ = writeln!(r, "\nthe {nf} could not be certified: {e}");
            (
                Vec::new(),
                0,
                false,
                format!("{name}: visible set (not certified)"),
            )
        }
        None => {
            let _ = writeln!(r, "\nThe box NF (eq. 2.21) is not a navigation function on this rig's visible set; a scenario with nav.kind = \"box\" on it is refused.");
            (
                Vec::new(),
                0,
                false,
                format!("{name}: visible set (hypotheses fail)"),
            )
        }
    };
    let plots = plot::rig_check::rig_check_view(
        dir,
        "check_rig",
        &plot::RigCheckView {
            rig,
            safe: &safe,
            paths: &paths,
            goal: goal_point,
            flows_run,
            title: &title,
            note: chain_note,
        },
    )?;
    Ok(Checked {
        report: r,
        plots,
        certified,
    })
}

/// A planar rig in words: the cameras, the visible set and Conjecture
/// 2.1's hypotheses; and whether they all hold.
fn describe_planar(name: &str, rig: &Rig) -> (String, bool) {
    let vs = rig.visible_set();
    let h = vs.hypothesis();
    let mut r = String::new();
    let _ = writeln!(r, "# {name}: rig check and NF certificate\n");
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
    let _ = writeln!(
        r,
        "\nhypotheses of Conjecture 2.1 (what the box NF, eq. 2.21, needs):"
    );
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
    (r, h.all())
}

/// The stereo pair: the rig and its prism, then the prism NF's
/// certificate.
fn check_stereo(
    sc: &StereoScenario,
    effort: Effort,
    dir: &Path,
) -> Result<Checked, Box<dyn std::error::Error>> {
    let started = Instant::now();
    let c = certify::certify(&sc.model, effort);
    let elapsed = started.elapsed().as_secs_f64();
    let name = sc.name();
    let rig = sc.model.rig();
    let nf = sc.model.image_nf();
    let mut r = String::new();
    let _ = writeln!(r, "# {name}: rig check and NF certificate\n");
    let _ = writeln!(
        r,
        "rig: rectified stereo pair, δ = {} m, columns [{}, {}], rows [{}, {}]; prism NF ({} form) k = {}, collar ρ = {} (depth ≤ {:.4} m)",
        rig.baseline(),
        rig.columns().min(),
        rig.columns().max(),
        rig.rows().min(),
        rig.rows().max(),
        nf.form().name(),
        nf.k(),
        nf.collar(),
        rig.baseline() / nf.collar()
    );
    let g = sc.model.goal_point();
    let y = nf.goal();
    let _ = writeln!(
        r,
        "goal: image ({:.4}, {:.4}, {:.4}), point ({:.4}, {:.4}, {:.4}) m",
        y[0], y[1], y[2], g[0], g[1], g[2]
    );
    let _ = writeln!(r, "\nthe prism NF pulled back:");
    report_certificate(
        &mut r,
        &c,
        &format!("prism NF ({} form)", nf.form().name()),
        elapsed,
    );
    // Flow paths as trajectories (their samples carry only positions).
    let samples: Vec<Vec<StereoSample>> = c
        .paths
        .iter()
        .map(|p| p.iter().map(|x| position_sample(rig, *x)).collect())
        .collect();
    let label = format!("gradient flows ({} of {})", c.paths.len(), c.flows.0);
    let trajectories: Vec<StereoTrajectory> = samples
        .iter()
        .map(|s| StereoTrajectory {
            label: label.clone(),
            color: plot::color_for("nf", 0),
            samples: s,
            outcome: fovservo_sim::Outcome::Converged,
        })
        .collect();
    let plots = plot::stereo::stereo_plots_px(
        dir,
        "check_rig",
        &name,
        &sc.model,
        &trajectories,
        crate::plot::stereo::pixel_axes(&sc.file),
    )?;
    Ok(Checked {
        report: r,
        plots,
        certified: c.holds(),
    })
}

/// A trace sample that carries only a position (and its image).
fn position_sample(rig: &fovservo::stereo::StereoRig, x: VecN<3>) -> StereoSample {
    StereoSample {
        t: 0.0,
        q: x,
        x,
        v: Vec3::zeros(),
        y: fovservo::CameraMap::image(rig, x).unwrap_or_else(|_| Vec3::repeat(f64::NAN)),
        phi: None,
        margin: 0.0,
        command: Vec3::zeros(),
        energy: None,
    }
}
