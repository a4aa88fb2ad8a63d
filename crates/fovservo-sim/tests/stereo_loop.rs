//! The 3-D closed loop: presets converge and never leave the view; the
//! energy never rises for the second-order law; a sweep of random starts
//! shows no FOV exit.

use std::sync::atomic::AtomicBool;

use fovservo_sim::closed_loop::{CameraModel, Sampling};
use fovservo_sim::stereo::{StereoLoop, StereoScenario, StereoSimulation};
use fovservo_sim::sweep::{self, Layout, Row, Space, StartSpec, Starts, Summary};
use fovservo_sim::{AnyScenario, Outcome};

fn stereo(name: &str) -> StereoScenario {
    match AnyScenario::load(name).unwrap() {
        AnyScenario::Stereo(s) => s,
        AnyScenario::Planar(_) => panic!("{name} is not a stereo preset"),
    }
}

/// The stereo scenario of the TOML text `source`.
fn stereo_from(source: &str) -> StereoScenario {
    match AnyScenario::from_toml(source).unwrap() {
        AnyScenario::Stereo(s) => s,
        AnyScenario::Planar(_) => panic!("not a stereo scenario"),
    }
}

/// The TOML text of preset `name` with `from` replaced by `to`.
fn preset_with(name: &str, from: &str, to: &str) -> String {
    fovservo_sim::presets::get(name).unwrap().replace(from, to)
}

/// stereo-basic with `error` (`key = value`) in its `[camera.calibration]`.
fn calibrated(error: &str) -> StereoScenario {
    stereo_from(&preset_with(
        "stereo-basic",
        "[start]",
        &format!("[camera.calibration]\n{error}\n\n[start]"),
    ))
}

/// Every start of `sim` converges, from a continuous run at rest.
fn assert_every_start_converges(sim: &StereoSimulation) {
    let lp = sim.closed_loop();
    for start in &sim.starts {
        let r = lp.run(*start, &mut ()).unwrap();
        assert_eq!(r.outcome, Outcome::Converged, "from {:?}", start.point);
    }
}

#[test]
fn presets_converge_in_view() {
    for name in ["stereo-basic", "stereo-point-mass", "stereo-sampled"] {
        let sc = stereo(name);
        let sim = sc.simulation().unwrap();
        let lp = sim.closed_loop();
        for start in &sim.starts {
            let mut trace = Vec::new();
            let r = lp.run(*start, &mut trace).unwrap();
            assert_eq!(r.outcome, Outcome::Converged, "{name} from {:?}", start.point);
            assert!(trace.iter().all(|s| s.margin > 0.0));
            if let Some(rise) = r.metrics.max_energy_rise {
                assert!(rise < 1e-6, "{name}: energy rose by {rise}");
            }
        }
    }
}

#[test]
fn a_random_sweep_never_leaves_the_view() {
    // All but 0.1% must reach the goal within t_end.
    for (name, n, converged) in [
        ("stereo-basic", 1000, 0.999),
        ("stereo-point-mass", 300, 0.999),
        ("stereo-sampled", 300, 0.999),
    ] {
        let sc = stereo(name);
        let sim = sc.simulation().unwrap();
        let lp = sim.closed_loop();
        let starts = Starts::new(&sc.model, StartSpec::at_rest(Layout::Random(n), Space::Task, 7));
        let mut summary = Summary::default();
        let stop = AtomicBool::new(false);
        sweep::run(&lp, &starts, 0..starts.count(), &stop, |rows, _| {
            for r in rows {
                summary.add(r);
            }
        })
        .unwrap();
        assert_eq!(summary.total, n as u64);
        assert_eq!(summary.outcomes[1] + summary.outcomes[2], 0, "{name}: exits");
        assert!(
            summary.outcomes[0] as f64 >= converged * n as f64,
            "{name}: {:?}",
            summary.outcomes
        );
        assert_eq!(summary.certified_exits, 0, "{name}");
    }
}

#[test]
fn the_prism_nf_certifies_on_a_smaller_sample() {
    use fovservo_sim::certify::{certify, Effort};
    for name in ["stereo-basic", "stereo-point-mass"] {
        let sc = stereo(name);
        let c = certify(
            &sc.model,
            Effort {
                flows: 500,
                grid: 16,
                seed: 3,
                keep_paths: 5,
            },
        );
        assert!(c.holds(), "{name}: {c:?}");
        assert_eq!(c.flows.0, 500);
        assert!(c.newton.0 > 0, "{name}: no Newton run converged: {c:?}");
    }
}

#[test]
fn stereo_rows_round_trip_through_csv() {
    let sc = stereo("stereo-basic");
    let sim = sc.simulation().unwrap();
    let lp = sim.closed_loop();
    let start = sim.starts[0];
    let r = lp.run(start, &mut ()).unwrap();
    let image = sc.model.rig().image(start.point).unwrap();
    use fovservo::NavigationFunction;
    let row = Row::from_run(4, start, image, sc.model.image_nf().goal(), &r);
    assert_eq!(Row::from_csv(&row.to_csv()).unwrap(), row);
    assert_eq!(
        Row::<3>::header().split(',').count(),
        row.to_csv().split(',').count()
    );
}

#[test]
fn a_posed_rig_gives_the_same_runs_moved_rigidly() {
    // stereo-basic as is, and the same rig placed at p with roll, pitch, yaw:
    // the goal and starts moved with it give the same motion, moved.
    let plain = stereo("stereo-basic");
    let pose = "pose = { position = [1.0, -2.0, 0.5], rotation = [0.2, -0.4, 1.1] }\n\n[nav]";
    let source = preset_with("stereo-basic", "[nav]", pose);
    let rotation = nalgebra::Rotation3::from_euler_angles(0.2, -0.4, 1.1).into_inner();
    let rig = plain
        .model
        .rig()
        .with_pose(rotation, fovservo::stereo::Vec3::new(1.0, -2.0, 0.5))
        .unwrap();
    let moved = |p: fovservo::stereo::Vec3| {
        let w = rig.to_world(p);
        format!("[{}, {}, {}]", w[0], w[1], w[2])
    };
    let sim = plain.simulation().unwrap();
    let starts: Vec<String> = sim.starts.iter().map(|s| moved(s.point)).collect();
    let source = source
        .replace(
            "point = [0.0, 0.05, 1.0]",
            &format!("point = {}", moved(plain.model.goal_point())),
        )
        .replace(
            source.lines().find(|l| l.starts_with("points = ")).unwrap(),
            &format!("points = [{}]", starts.join(", ")),
        );
    let posed = stereo_from(&source);
    let posed_sim = posed.simulation().unwrap();
    let (a, b) = (sim.closed_loop(), posed_sim.closed_loop());
    for (s, t) in sim.starts.iter().zip(&posed_sim.starts) {
        let (mut ta, mut tb) = (Vec::new(), Vec::new());
        let (ra, rb) = (a.run(*s, &mut ta).unwrap(), b.run(*t, &mut tb).unwrap());
        assert_eq!(ra.outcome, rb.outcome);
        let (ca, cb) = (
            ra.metrics.time_to_converge.unwrap(),
            rb.metrics.time_to_converge.unwrap(),
        );
        // Convergence is noticed at a step end or a sample: within one sample_dt.
        assert!((ca - cb).abs() <= sim.settings.sample_dt + 1e-9, "{ca} vs {cb}");
        // The same samples, moved (t = 0, 0.5, 1 s, while still under way).
        for k in [0, 10, 20] {
            assert!(
                (rig.to_world(ta[k].x) - tb[k].x).norm() < 1e-6,
                "x at {}",
                ta[k].t
            );
            assert!((ta[k].y - tb[k].y).norm() < 1e-6, "y at {}", ta[k].t);
        }
    }
}

#[test]
fn the_sampled_camera_fuses_rows_and_reports_their_disagreement() {
    let sc = stereo("stereo-sampled");
    let sim = sc.simulation().unwrap();
    let cam = sim.camera.sampling.expect("a sampled camera");
    assert!(sim.shield.is_some(), "the shield is on by default for the NF law");
    let lp = sim.closed_loop();
    let r = lp.run(sim.starts[0], &mut ()).unwrap();
    let frames = r.metrics.shield.unwrap().frames;
    assert!(
        frames as f64 >= r.last.t * cam.rate - 2.0,
        "{frames} frames in {} s",
        r.last.t
    );
    // Two rows with σ = 0.5 px each, rounded: their difference has σ ≈ 0.7 px;
    // over a few hundred frames the largest is a few pixels, never zero.
    let d = r.metrics.max_row_disagreement_px.unwrap();
    assert!(d > 0.0 && d <= 6.0 * cam.noise_px * 2f64.sqrt() + 1.0, "{d}");
    // Without noise the rows agree exactly.
    let exact = StereoLoop {
        camera: CameraModel {
            sampling: Some(Sampling {
                noise_px: 0.0,
                quantize: false,
                ..cam
            }),
            ..sim.camera
        },
        ..lp
    };
    let r = exact.run(sim.starts[0], &mut ()).unwrap();
    assert_eq!(r.metrics.max_row_disagreement_px, Some(0.0));
    assert_eq!(r.outcome, Outcome::Converged);
}

#[test]
fn a_wrong_baseline_only_rescales_the_first_order_law() {
    // A rectified pair with baseline (1 + e)δ triangulates every point at
    // (1 + e) times its depth along the same ray; Dc scales by 1/(1 + e), so
    // the image-metric command scales by (1 + e): the same image path.
    let sc = calibrated("baseline_error = 0.3");
    let sim = sc.simulation().unwrap();
    assert!((sim.controller_model.rig().baseline() - 0.26).abs() < 1e-12);
    assert_every_start_converges(&sim);
    // A focal error: the controller normalises the measurements, the view's
    // pixel bounds and the goal's pixels with the same believed focal
    // length, so its NF is the true one scaled by 1/(1 + e) and the point
    // settles on the true goal.
    let sc = calibrated("focal_error = 0.05");
    let sim = sc.simulation().unwrap();
    let (truth, believed) = (sc.model.image_nf(), sim.controller_model.image_nf());
    for i in 0..5 {
        let ((a, b, rho), (a2, b2, rho2)) = (truth.facet(i), believed.facet(i));
        assert_eq!(a, a2);
        assert!(
            (b2 - b / 1.05).abs() < 1e-15 && (rho2 - rho / 1.05).abs() < 1e-15,
            "facet {i}"
        );
    }
    let goal = fovservo::NavigationFunction::goal(truth);
    assert!((fovservo::NavigationFunction::goal(believed) - goal / 1.05).norm() < 1e-15);
    let r = sim.closed_loop().run(sim.starts[0], &mut ()).unwrap();
    assert_eq!(r.outcome, Outcome::Converged);
    assert!(
        (r.last.y - goal).norm() <= sim.settings.goal_tolerance,
        "{:?}",
        r.last.y
    );
}

#[test]
fn a_rectification_error_is_reported_and_a_row_tolerance_refuses_it() {
    let sc = stereo("stereo-sampled");
    let sim = sc.simulation().unwrap();
    let lp = sim.closed_loop();
    let cam = sim.camera.sampling.unwrap();
    // Camera 2's rows 3 px low, no noise: the rows disagree by exactly 3 px,
    // the fused row is 1.5 px low, and the loop still converges (2 px goal).
    let exact = Some(Sampling {
        noise_px: 0.0,
        quantize: false,
        ..cam
    });
    let offset = StereoLoop {
        camera: CameraModel {
            sampling: exact,
            row_offset_px: 3.0,
            ..sim.camera
        },
        ..lp
    };
    let r = offset.run(sim.starts[0], &mut ()).unwrap();
    assert!((r.metrics.max_row_disagreement_px.unwrap() - 3.0).abs() < 1e-9);
    assert_eq!(r.outcome, Outcome::Converged);
    // With a 2 px tolerance every frame is refused: the point is held still.
    let strict = StereoLoop {
        camera: CameraModel {
            sampling: exact,
            row_offset_px: 3.0,
            row_tolerance_px: Some(2.0),
            ..sim.camera
        },
        ..lp
    };
    let mut settings = sim.settings;
    settings.t_end = 2.0;
    let strict = StereoLoop { settings, ..strict };
    let r = strict.run(sim.starts[0], &mut ()).unwrap();
    assert_eq!(r.outcome, Outcome::TimeLimit);
    assert!(
        r.metrics.dropped_frames as f64 >= 2.0 * cam.rate - 1.0,
        "{}",
        r.metrics.dropped_frames
    );
    assert!((r.last.x - sim.starts[0].point).norm() < 1e-12, "the point moved");
}

#[test]
fn the_point_mass_shield_keeps_a_sampled_stereo_point_mass_in_view() {
    // stereo-point-mass with a 30 Hz camera one frame late, 0.5 px noise,
    // the plain law (the barrier and the shaping are for continuous
    // cameras) and α = 4.
    let source = fovservo_sim::presets::get("stereo-point-mass")
        .unwrap()
        .replace("alpha = 100.0\nbarrier = true", "alpha = 4.0")
        .replace("shaping = 300.0", "shaping = 0.0")
        .replace(
            "[start]",
            "[camera]\nrate = 30.0\nlatency = 1\nnoise = 0.5\nquantize = true\n\n[start]",
        )
        .replace("t_end = 60.0", "t_end = 5.0");
    let sc = stereo_from(&source);
    let sim = sc.simulation().unwrap();
    assert!(sim.shield.is_some(), "on by default for the NF law");
    let lp = sim.closed_loop();
    let starts = Starts::new(&sc.model, StartSpec::at_rest(Layout::Random(40), Space::Task, 5));
    let mut summary = Summary::default();
    sweep::run(
        &lp,
        &starts,
        0..starts.count(),
        &AtomicBool::new(false),
        |rows, _| rows.iter().for_each(|r| summary.add(r)),
    )
    .unwrap();
    assert_eq!(summary.total, 40);
    assert_eq!(
        summary.outcomes[1] + summary.outcomes[2],
        0,
        "{:?}",
        summary.outcomes
    );
    assert!(summary.shield[1] > 0, "the shield never scaled a frame");
}

/// A residual rectification error (issue 11 §6): camera 2's rows are 6 px
/// low. Camera 2 sees the point 6 px lower (the run's view is where both
/// rows are inside), the controller keeps its fused row 3 px inside each end
/// of the rows, and the shield's row error bound holds half the accepted
/// disagreement (8 px tolerance: 4 px).
#[test]
fn a_row_offset_is_what_camera_2_sees() {
    let source = fovservo_sim::presets::get("stereo-sampled")
        .unwrap()
        .replace(
            "noise = 0.5\nquantize = true",
            "noise = 0.0\nrow_offset = 6.0\nrow_tolerance = 8.0",
        )
        .replace(
            "points = [[0.6, -0.5, 2.5], [-0.9, 0.6, 3.0], [0.1, 0.2, 0.5], [1.2, -0.9, 3.8]]",
            // Camera 1's row 8 px above the bottom edge (v_max = 0.48), so
            // camera 2's is 2 px above it; camera 1's 2 px below the top.
            "points = [[0.0, 0.928, 2.0], [0.0, -0.952, 2.0]]",
        );
    let sc = stereo_from(&source);
    let sim = sc.simulation().unwrap();
    let (truth, believed) = (sc.model.image_nf(), sim.controller_model.image_nf());
    let shrink = 3.0 / 500.0;
    assert!((believed.facet(3).1 - (truth.facet(3).1 - shrink)).abs() < 1e-15);
    assert!((believed.facet(4).1 - (truth.facet(4).1 - shrink)).abs() < 1e-15);
    assert_eq!(believed.facet(0), truth.facet(0));
    let shield = sim.shield.unwrap();
    assert!(shield.coordinate_error(0).abs() < 1e-15);
    assert!((shield.coordinate_error(2) - 8.0 / 1000.0).abs() < 1e-15);
    let lp = sim.closed_loop();
    let mut settings = sim.settings;
    settings.t_end = 10.0;
    let lp = StereoLoop { settings, ..lp };
    for start in &sim.starts {
        let mut trace = Vec::new();
        let r = lp.run(*start, &mut trace).unwrap();
        assert!(
            !matches!(r.outcome, Outcome::LeftFov | Outcome::BehindCamera),
            "{:?} from {:?}",
            r.outcome,
            start.point
        );
        assert!(trace.len() > 20, "{} samples", trace.len());
        // The margins are those of both cameras' rows (camera 2's 6 px low).
        for s in &trace {
            let (y, z) = (s.x[1], s.x[2]);
            let (row1, row2) = (y / z, y / z + 6.0 / 500.0);
            assert!(row1 > -0.48 && row2 < 0.48, "rows {row1}, {row2} at t = {}", s.t);
            assert!(
                s.margin <= 0.48 - row2 + 1e-12,
                "margin {} at t = {}",
                s.margin,
                s.t
            );
        }
        assert!((r.metrics.max_row_disagreement_px.unwrap() - 6.0).abs() < 1e-9);
    }
    // An offset that leaves the goal outside the fused rows is refused.
    let huge = source.replace("row_offset = 6.0", "row_offset = 460.0");
    let e = AnyScenario::from_toml(&huge)
        .and_then(|s| match s {
            AnyScenario::Stereo(s) => s.simulation().map(|_| ()),
            AnyScenario::Planar(_) => unreachable!(),
        })
        .unwrap_err();
    assert!(e.to_string().contains("row offset"), "{e}");
}

#[test]
fn the_rate_floor_serves_the_stereo_pair_at_the_plain_laws_local_rate() {
    let sc = stereo_from(&preset_with(
        "stereo-basic",
        "metric = \"straight\"",
        "metric = \"image\"\nrate_floor = true",
    ));
    let sim = sc.simulation().unwrap();
    let fovservo_sim::closed_loop::Law::NfFirst(law) = sim.law else {
        panic!("not the first-order NF law");
    };
    let floor = law.rate_floor().expect("a rate floor");
    let rate =
        fovservo_sim::tuning::nf_first_order_rate(&sim.controller_model, law.gain(), law.metric()).unwrap();
    // The same computation: the same bits.
    assert!(
        floor.rate.to_bits() == rate.to_bits() && rate > 0.0,
        "{} against {rate}",
        floor.rate
    );
    assert_eq!(
        floor.goal_image,
        fovservo::NavigationFunction::goal(sim.controller_model.image_nf())
    );
    // Evidence that it closes the loop as before: the preset's starts converge.
    assert_every_start_converges(&sim);
    // The floor's argument is for the image metric: another is refused by
    // name; the straight path closes the error at the gain's rate already,
    // and the refusal says so.
    let refusal = |metric: &str| {
        let source = preset_with(
            "stereo-basic",
            "metric = \"straight\"",
            &format!("metric = \"{metric}\"\nrate_floor = true"),
        );
        match fovservo_sim::AnyScenario::from_toml(&source) {
            Ok(AnyScenario::Stereo(s)) => s.simulation().err().map(|e| e.to_string()),
            Ok(AnyScenario::Planar(_)) => None,
            Err(e) => Some(e.to_string()),
        }
        .expect("refused")
    };
    let e = refusal("identity");
    assert!(
        e.contains("controller.rate_floor") && e.contains("metric = \"image\""),
        "{e}"
    );
    let e = refusal("straight");
    assert!(
        e.contains("controller.rate_floor") && e.contains("straight") && e.contains("remove rate_floor"),
        "{e}"
    );
}
