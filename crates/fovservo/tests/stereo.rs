//! 3-D rectified stereo: camera map against finite differences and hand
//! values, and the prism NF's numerical certification (a smaller sample of
//! the full one: no critical point but the goal, gradient flows all reach
//! the goal, value 1 on the boundary, Hessian positive definite at the goal).

use fovservo::stereo::{Mat3, PrismNf, StereoRig, Vec3};
use fovservo::{Fov, NavigationFunction};

/// Central-difference step.
const FD_STEP: f64 = 1e-6;
/// Tolerance of analytic derivatives against central differences.
const FD_TOL: f64 = 1e-6;

fn rig() -> StereoRig {
    StereoRig::new(0.2, Fov::new(-0.6, 0.6).unwrap(), Fov::new(-0.45, 0.45).unwrap()).unwrap()
}

fn nf() -> PrismNf {
    PrismNf::new(
        Fov::new(-0.6, 0.6).unwrap(),
        Fov::new(-0.45, 0.45).unwrap(),
        0.05,
        6.0,
        Vec3::new(-0.1, 0.1, 0.05),
    )
    .unwrap()
}

/// A deterministic uniform sequence (a 3-D Halton sequence).
fn halton(i: usize, base: usize) -> f64 {
    let (mut f, mut r, mut n) = (1.0, 0.0, i + 1);
    while n > 0 {
        f /= base as f64;
        r += f * (n % base) as f64;
        n /= base;
    }
    r
}

/// Point i of the prism's interior (rejection on the collar).
fn prism_point(i: usize) -> Option<Vec3> {
    let y = Vec3::new(
        -0.6 + 1.2 * halton(i, 2),
        -0.6 + 1.2 * halton(i, 3),
        -0.45 + 0.9 * halton(i, 5),
    );
    (y[1] - y[0] > 0.05 + 1e-6).then_some(y)
}

#[test]
fn camera_map_matches_hand_values_and_finite_differences() {
    let r = rig();
    let x = Vec3::new(0.3, -0.1, 1.5);
    let y = r.image(x).unwrap();
    assert!((y - Vec3::new(0.2 / 1.5, 0.4 / 1.5, -0.1 / 1.5)).norm() < 1e-15);
    let j = r.jacobian(x).unwrap();
    assert!((j.determinant() - 0.2 / 1.5f64.powi(4)).abs() < 1e-14);
    let mut fd = Mat3::zeros();
    for c in 0..3 {
        let mut e = Vec3::zeros();
        e[c] = FD_STEP;
        fd.set_column(
            c,
            &((r.image(x + e).unwrap() - r.image(x - e).unwrap()) / (2.0 * FD_STEP)),
        );
    }
    assert!((fd - j).norm() < FD_TOL);
    assert!((r.triangulate(y).unwrap() - x).norm() < 1e-14);
    assert!(r.image(Vec3::new(0.0, 0.0, -1.0)).is_err());
    assert!(
        r.triangulate(Vec3::new(0.2, 0.1, 0.0)).is_err(),
        "negative disparity is behind the pair"
    );
    let (row, disagreement) = r.fuse_rows(0.101, 0.099);
    assert!((row - 0.1).abs() < 1e-15 && (disagreement - 0.002).abs() < 1e-15);
}

/// Value 1 on each of the five facets (the axioms and derivatives inside
/// are the NF conformance suite's, run by the prism's unit tests).
const ON_THE_FACETS: f64 = 1e-14;

#[test]
fn prism_nf_is_one_on_every_facet() {
    let nf = nf();
    for y in [
        Vec3::new(-0.6, 0.0, 0.1),
        Vec3::new(0.0, 0.05, 0.1),
        Vec3::new(0.1, 0.6, 0.1),
        Vec3::new(0.0, 0.2, -0.45),
        Vec3::new(0.0, 0.2, 0.45),
    ] {
        assert!((nf.value(&y).unwrap() - 1.0).abs() < ON_THE_FACETS, "{y}");
    }
}

#[test]
fn prism_nf_has_no_critical_point_but_the_goal_on_a_grid() {
    let nf = nf();
    let n = 40;
    let mut smallest = f64::INFINITY;
    for i in 0..n {
        for j in 0..n {
            for l in 0..n {
                let y = Vec3::new(
                    -0.6 + 1.2 * (i as f64 + 0.5) / n as f64,
                    -0.6 + 1.2 * (j as f64 + 0.5) / n as f64,
                    -0.45 + 0.9 * (l as f64 + 0.5) / n as f64,
                );
                if nf.check(&y).is_err() || nf.boundary_distance(&y) <= 0.0 {
                    continue;
                }
                let d = (y - nf.goal()).norm();
                smallest = smallest.min(nf.gradient(&y).unwrap().norm() / d);
            }
        }
    }
    assert!(smallest > 0.0, "a critical point off the goal");
}

#[test]
fn gradient_flows_from_a_thousand_starts_reach_the_goal() {
    let nf = nf();
    let goal = nf.goal();
    let mut reached = 0;
    let mut tried = 0;
    for i in 0..2400 {
        let Some(mut y) = prism_point(i) else { continue };
        tried += 1;
        // ẏ = −∇φ̃ / (1e-3 + ‖∇φ̃‖): a positive rescaling of the gradient flow
        // (same paths, bounded speed), explicit steps bounded in length.
        for _ in 0..20_000 {
            let g = nf.gradient(&y).unwrap();
            let step = (1e-3f64).min(0.1 * nf.boundary_distance(&y).max(1e-9));
            let n = g.norm();
            if n == 0.0 || (y - goal).norm() < 1e-4 {
                break;
            }
            y -= g * (step / n.max(1e-12));
            assert!(nf.check(&y).is_ok(), "left the prism from start {i}");
        }
        if (y - goal).norm() < 1e-3 {
            reached += 1;
        }
    }
    assert!(tried > 1000, "{tried}");
    assert_eq!(reached, tried, "{reached} of {tried} reached the goal");
}

#[test]
fn pulled_back_gradient_and_hessian_agree_with_finite_differences() {
    use fovservo::stereo::StereoPullback;
    let phi = StereoPullback::new(rig(), nf()).unwrap();
    let goal = phi.goal_point();
    // At the goal the task Hessian is Dcᵀ ∇²φ̃ Dc, positive definite.
    let h_goal = phi.hessian(goal).unwrap();
    assert!(fovservo::math::min_symmetric_eigenvalue(&h_goal) > 0.0);
    let mut checked = 0;
    for i in 0..400 {
        let Some(y) = prism_point(i) else { continue };
        if nf().boundary_distance(&y) < 0.02 {
            continue;
        }
        let x = rig().triangulate(y).unwrap();
        let at = phi.evaluate(x).unwrap();
        let h = phi.hessian(x).unwrap();
        let hc = rig().image_hessians(x).unwrap();
        let mut fd_grad = Vec3::zeros();
        let mut fd_hess = Mat3::zeros();
        for j in 0..3 {
            let mut e = Vec3::zeros();
            e[j] = FD_STEP;
            let (p, m) = (phi.evaluate(x + e).unwrap(), phi.evaluate(x - e).unwrap());
            fd_grad[j] = (p.phi - m.phi) / (2.0 * FD_STEP);
            fd_hess.set_column(j, &((p.grad_task - m.grad_task) / (2.0 * FD_STEP)));
            let (jp, jm) = (rig().jacobian(x + e).unwrap(), rig().jacobian(x - e).unwrap());
            for (c, hci) in hc.iter().enumerate() {
                let fd_row = (jp.row(c) - jm.row(c)) / (2.0 * FD_STEP);
                assert!(
                    (fd_row.transpose() - hci.column(j)).norm() < FD_TOL,
                    "∇²c_{c} at {x}"
                );
            }
        }
        assert!(
            (fd_grad - at.grad_task).norm() < FD_TOL * (1.0 + at.grad_task.norm()),
            "∇φ at {x}"
        );
        assert!((fd_hess - h).norm() < 1e-4 * (1.0 + h.norm()), "∇²φ at {x}");
        checked += 1;
    }
    assert!(checked > 100, "{checked}");
}

#[test]
fn visibility_names_the_limit_crossed() {
    use fovservo::Unseen;
    let r = rig();
    assert!(r.visibility(Vec3::new(0.0, 0.0, 1.0)).is_ok());
    assert!(matches!(
        r.visibility(Vec3::new(0.0, -0.5, 1.0)),
        Err(Unseen::AboveRows { .. })
    ));
    assert!(matches!(
        r.visibility(Vec3::new(0.0, 0.5, 1.0)),
        Err(Unseen::BelowRows { .. })
    ));
    assert!(matches!(
        r.visibility(Vec3::new(-0.6, 0.0, 1.0)),
        Err(Unseen::LeftOfFov { camera: 1, .. })
    ));
    assert!(matches!(
        r.visibility(Vec3::new(0.6, 0.0, 1.0)),
        Err(Unseen::RightOfFov { camera: 2, .. })
    ));
    assert!(matches!(
        r.visibility(Vec3::new(0.0, 0.0, -1.0)),
        Err(Unseen::BehindCamera { .. })
    ));
    let m = r.margins(r.image(Vec3::new(0.0, 0.0, 1.0)).unwrap());
    assert!(m.iter().all(|&v| v > 0.0));
}

#[test]
fn a_posed_rig_agrees_with_finite_differences() {
    let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.9).into_inner();
    let posed = rig().with_pose(r, Vec3::new(0.5, -1.0, 2.0)).unwrap();
    for i in 0..200 {
        let Some(y) = prism_point(i) else { continue };
        let x = posed.triangulate(y).unwrap();
        assert!((posed.image(x).unwrap() - y).norm() < 1e-12);
        let j = posed.jacobian(x).unwrap();
        assert!((j.determinant() - rig().jacobian(posed.to_rig(x)).unwrap().determinant()).abs() < 1e-12);
        let h = posed.image_hessians(x).unwrap();
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = FD_STEP;
            let fd = (posed.image(x + e).unwrap() - posed.image(x - e).unwrap()) / (2.0 * FD_STEP);
            assert!((fd - j.column(k)).norm() < FD_TOL, "Dc at {x}");
            let (jp, jm) = (posed.jacobian(x + e).unwrap(), posed.jacobian(x - e).unwrap());
            for (c, hc) in h.iter().enumerate() {
                let fd_row = (jp.row(c) - jm.row(c)) / (2.0 * FD_STEP);
                assert!(
                    (fd_row.transpose() - hc.column(k)).norm() < FD_TOL,
                    "∇²c_{c} at {x}"
                );
            }
        }
    }
    let not_a_rotation = Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
    assert!(matches!(
        rig().with_pose(not_a_rotation, Vec3::zeros()),
        Err(fovservo::Error::NotARotation { .. })
    ));
}

#[test]
fn the_3x3_solve_matches_elimination_and_refuses_singular_matrices() {
    use fovservo::math::{solve, MatN, VecN};
    let mut k = 0.0f64;
    let mut next = || {
        k += 1.0;
        (k * 12.9898).sin() * 43_758.545_3 % 1.0
    };
    for _ in 0..200 {
        let m = MatN::<3>::from_fn(|_, _| next());
        let b = VecN::<3>::from_fn(|_, _| next());
        if let Some(x) = solve(&m, b) {
            assert!((m * x - b).norm() < 1e-9 * (1.0 + x.norm()), "{m} {b}");
        }
    }
    let singular = MatN::<3>::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 1.0, 1.0);
    assert!(solve(&singular, VecN::<3>::new(1.0, 2.0, 3.0)).is_none());
    // Sizes other than 2 and 3 take the elimination path.
    let m4 = MatN::<4>::identity() * 2.0;
    assert_eq!(solve(&m4, VecN::<4>::repeat(2.0)), Some(VecN::<4>::repeat(1.0)));
}

/// The proof that the goal is the prism NF's only critical point needs
/// k ≥ 5 (ten affine factors); below it the constructor refuses.
#[test]
fn the_prism_refuses_k_below_five() {
    let (cols, rows) = (Fov::new(-0.6, 0.6).unwrap(), Fov::new(-0.45, 0.45).unwrap());
    let goal = Vec3::new(-0.1, 0.1, 0.0);
    for k in [4.6, 4.99] {
        let e = PrismNf::new(cols, rows, 0.05, k, goal).unwrap_err();
        assert!(matches!(e, fovservo::Error::PrismExponentTooSmall { .. }), "{e}");
        assert!(e.to_string().contains("k ≥ 5"), "{e}");
    }
    assert!(PrismNf::new(cols, rows, 0.05, 5.0, goal).is_ok());
}

/// The straight metric on the prism at the smallest k the proof admits for
/// each form (affine 5/2, paper 5): at every sampled point of the prism the
/// branch `eᵀ∇φ̃ > 0` is taken, so the image moves exactly along `−g e` (the
/// straight segment to the goal image, classical IBVS's path), and φ
/// strictly decreases along the command. (The sign of eᵀ∇φ̃ off the goal is
/// proven in `fovservo::FirstOrder`'s docs; the sample is evidence of the
/// code.)
#[test]
fn the_straight_metric_runs_the_image_straight_and_descends_phi() {
    for (form, k) in [(fovservo::Form::Affine, 2.5), (fovservo::Form::Paper, 5.0)] {
        straight_on_the_prism(form, k);
    }
}

fn straight_on_the_prism(form: fovservo::Form, k: f64) {
    use fovservo::{FirstOrder, Metric, Pullback};
    let goal = Vec3::new(-0.1, 0.1, 0.05);
    let prism = PrismNf::with_form(
        Fov::new(-0.6, 0.6).unwrap(),
        Fov::new(-0.45, 0.45).unwrap(),
        0.05,
        k,
        goal,
        form,
    )
    .unwrap();
    let rig = rig();
    let phi = Pullback::new(rig, prism).unwrap();
    let g = 3.0;
    let law = FirstOrder::<3>::new(g, Metric::Straight { goal_image: goal }, None)
        .unwrap()
        .with_barrier(true)
        .with_shaping(10.0)
        .unwrap();
    let mut checked = 0;
    for i in 0..3000 {
        let Some(y) = prism_point(i) else { continue };
        let Ok(x) = rig.triangulate(y) else { continue };
        let at = phi.evaluate(x).unwrap();
        let e = at.y - goal;
        assert!(e.dot(&at.grad_image) > 0.0, "{form:?} k = {k}: eᵀ∇φ̃ ≤ 0 at {y:?}");
        let u = law.command_from(&at).unwrap();
        let ydot = at.dc * u;
        let s = g * law.time_scale(at.phi) / (1.0 - at.phi);
        assert!(
            (ydot + e * s).norm() <= 1e-9 * s * e.norm(),
            "{y:?}: ẏ = {ydot:?}"
        );
        assert!(at.grad_image.dot(&ydot) < 0.0, "φ rises at {y:?}");
        checked += 1;
    }
    assert!(checked > 1000, "{checked}");
    // The goal image must be finite.
    let bad = Metric::Straight {
        goal_image: Vec3::new(f64::NAN, 0.0, 0.0),
    };
    assert!(FirstOrder::<3>::new(1.0, bad, None).is_err());
}
