//! Property tests: derivatives against central differences, round trips,
//! controller invariants.

use fovservo::control::saturate;
use fovservo::{
    BoxNf, ChainNf, Classical, ClassicalJacobian, FirstOrder, Fov, Mat2, Metric, NavigationFunction,
    PlanarCamera, PointMass, Pose2, Pullback, Real, Rig, SecondOrder, Vec2,
};
use proptest::prelude::*;

mod common;
use common::case2;

/// Central-difference step in task space \[m\].
const FD_STEP: Real = 1e-6;
/// Relative tolerance of analytic derivatives against central differences
/// (truncation O(h²) plus rounding O(ε/h) ≈ 1e-10, with a safety factor).
const FD_TOL: Real = 1e-6;

fn case1() -> Pullback<ChainNf<2>> {
    common::case1(0.3, (-0.7, 0.6), 0.05, Vec2::new(-0.2, 0.1))
}

fn fd_gradient(f: impl Fn(Vec2) -> Real, x: Vec2) -> Vec2 {
    let e = |i: usize| {
        if i == 0 {
            Vec2::new(FD_STEP, 0.0)
        } else {
            Vec2::new(0.0, FD_STEP)
        }
    };
    Vec2::new(
        (f(x + e(0)) - f(x - e(0))) / (2.0 * FD_STEP),
        (f(x + e(1)) - f(x - e(1))) / (2.0 * FD_STEP),
    )
}

fn close(a: Vec2, b: Vec2) -> bool {
    (a - b).norm() <= FD_TOL * (1.0 + b.norm())
}

/// ∇φ and every row of ∇²φ at `x` against central differences.
fn derivatives_match<F: NavigationFunction<2>>(phi: &Pullback<F>, x: Vec2) -> Result<(), TestCaseError> {
    let g = phi.gradient(x).unwrap();
    let fd = fd_gradient(|p| phi.value(p).unwrap(), x);
    prop_assert!(close(g, fd), "{g} vs {fd} at {x}");
    let h = phi.hessian(x).unwrap();
    for j in 0..2 {
        let fdh = fd_gradient(|p| phi.gradient(p).unwrap()[j], x);
        prop_assert!(close(Vec2::new(h[(j, 0)], h[(j, 1)]), fdh), "{h} vs {fdh}");
    }
    Ok(())
}

/// A world point whose image is `s ∈ [0, 1]²` mapped into the safe set.
fn case1_point(u: Real, v: Real) -> Vec2 {
    // y1 ∈ [ymin, ymax − ρ], y2 ∈ [y1 + ρ, ymax], kept 1e-3 inside.
    let (lo, hi, rho, m) = (-0.7, 0.6, 0.05, 1e-3);
    let y1 = lo + m + u * (hi - lo - rho - 3.0 * m);
    let y2 = y1 + rho + m + v * (hi - y1 - rho - 2.0 * m);
    case1().rig().triangulate(Vec2::new(y1, y2)).unwrap()
}

fn random_rig(t1: Real, t2: Real, a: Real, b: Real, c: Real) -> Rig {
    let cam1 = PlanarCamera::new(Pose2::new(t1, a, 0.1), Fov::new(-0.6, 0.4).unwrap());
    let cam2 = PlanarCamera::new(Pose2::new(t2, b, c), Fov::new(-0.3, 0.5).unwrap());
    Rig::general(cam1, cam2).unwrap()
}

/// A world point in front of camera 1 at depth `depth`, lateral `lateral · depth`.
fn in_front_of_camera1(rig: &Rig, lateral: Real, depth: Real) -> Vec2 {
    rig.camera(0)
        .cam_from_world
        .inverse_apply(Vec2::new(lateral * depth, depth))
}

/// A random general rig and a world point at least 0.2 m in front of both
/// cameras.
fn rig_and_point() -> impl Strategy<Value = (Rig, Vec2)> {
    (
        -3.0..3.0f64,
        -3.0..3.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        -1.0..1.0f64,
        0.3..3.0f64,
    )
        .prop_map(|(t1, t2, a, b, c, lateral, depth)| {
            let rig = random_rig(t1, t2, a, b, c);
            let x = in_front_of_camera1(&rig, lateral, depth);
            (rig, x)
        })
        .prop_filter("both depths > 0.2 m", |(rig, x)| {
            let d = rig.depths(*x);
            d[0] > 0.2 && d[1] > 0.2
        })
}

proptest! {
    #![proptest_config(ProptestConfig { max_global_rejects: 100_000, ..ProptestConfig::default() })]

    #[test]
    fn rig_jacobian_and_hessians_match_finite_differences((rig, x) in rig_and_point()) {
        let d = rig.depths(x);
        let dc = rig.jacobian(x).unwrap();
        let [h1, h2] = rig.image_hessians(x).unwrap();
        for (i, h) in [h1, h2].iter().enumerate() {
            let fd = fd_gradient(|p| rig.image(p).unwrap()[i], x);
            prop_assert!(close(Vec2::new(dc[(i, 0)], dc[(i, 1)]), fd), "row {i}: {dc} vs {fd}");
            for j in 0..2 {
                let fdh = fd_gradient(|p| rig.jacobian(p).unwrap()[(i, j)], x);
                prop_assert!(close(Vec2::new(h[(j, 0)], h[(j, 1)]), fdh));
            }
        }
        // det Dc = ((x − p1) × (x − p2)) / (b1² b2²).
        let p1 = rig.camera(0).pinhole();
        let p2 = rig.camera(1).pinhole();
        let cross = (x - p1)[0] * (x - p2)[1] - (x - p1)[1] * (x - p2)[0];
        let det = cross / (d[0] * d[0] * d[1] * d[1]);
        prop_assert!((dc.determinant() - det).abs() <= 1e-9 * (1.0 + det.abs()));
    }

    #[test]
    fn triangulation_inverts_the_camera_map((rig, x) in rig_and_point()) {
        prop_assume!(rig.det_jacobian(x).unwrap().abs() > 1e-3);
        let back = rig.triangulate(rig.image(x).unwrap()).unwrap();
        prop_assert!((back - x).norm() < 1e-9 * (1.0 + x.norm()), "{x} -> {back}");
    }

    #[test]
    fn case1_pullback_gradient_and_hessian_match_finite_differences(u in 0.0..1.0f64, v in 0.0..1.0f64) {
        let phi = case1();
        let x = case1_point(u, v);
        derivatives_match(&phi, x)?;
        let value = phi.value(x).unwrap();
        prop_assert!((0.0..1.0).contains(&value));
    }

    #[test]
    fn case2_pullback_gradient_matches_finite_differences(u in 0.01..0.99f64, v in 0.01..0.99f64) {
        let phi = case2();
        let y = Vec2::new(-0.5 + u, -0.5 + v);
        let x = phi.rig().triangulate(y).unwrap();
        derivatives_match(&phi, x)?;
    }

    #[test]
    fn first_order_laws_descend_and_limits_scale_never_turn(u in 0.0..1.0f64, v in 0.0..1.0f64, limit in 0.001..1.0f64) {
        let phi = case1();
        let x = case1_point(u, v);
        let g = phi.gradient(x).unwrap();
        prop_assume!(g.norm() > 1e-12);
        for metric in [Metric::Identity, Metric::Image, Metric::Matrix(Mat2::new(2.0, 0.5, 0.5, 1.0))] {
            let free = FirstOrder::new(1.5, metric, None).unwrap().command(&phi, x).unwrap();
            let limited = FirstOrder::new(1.5, metric, Some(limit)).unwrap().command(&phi, x).unwrap();
            prop_assert!(free.dot(&g) < 0.0, "not a descent direction");
            prop_assert!(limited.norm() <= limit * (1.0 + 1e-12));
            // Same direction: zero cross product, positive dot product.
            prop_assert!((free[0] * limited[1] - free[1] * limited[0]).abs() <= 1e-12 * free.norm() * limited.norm().max(1e-300));
            prop_assert!(free.dot(&limited) > 0.0);
        }
    }

    #[test]
    fn classical_current_jacobian_drives_a_straight_image_path(u in 0.0..1.0f64, v in 0.0..1.0f64) {
        let phi = case1();
        let rig = phi.rig();
        let goal = phi.image_nf().goal();
        let law = Classical::for_point(rig, goal, 2.0, ClassicalJacobian::Current, None).unwrap();
        let x = case1_point(u, v);
        let (y, j) = (rig.image(x).unwrap(), rig.jacobian(x).unwrap());
        let ydot = j * law.velocity(y, j).unwrap();
        prop_assert!((ydot + (y - goal) * 2.0).norm() < 1e-9 * (1.0 + (y - goal).norm()));
    }

    #[test]
    fn per_axis_limits_scale_uniformly(a in -10.0..10.0f64, b in -10.0..10.0f64, la in 0.1..5.0f64, lb in 0.1..5.0f64) {
        let v = Vec2::new(a, b);
        let s = saturate::per_axis(v, Some(Vec2::new(la, lb)));
        prop_assert!(s[0].abs() <= la * (1.0 + 1e-12) && s[1].abs() <= lb * (1.0 + 1e-12));
        prop_assert!((v[0] * s[1] - v[1] * s[0]).abs() <= 1e-9 * (1.0 + v.norm() * s.norm()));
    }
}

#[test]
fn gradient_vanishes_only_at_the_goal_on_a_fine_grid() {
    let phi = case1();
    let nf = phi.image_nf();
    let goal = nf.goal();
    let n = 400;
    let mut smallest = Real::INFINITY;
    for i in 0..=n {
        for j in 0..=n {
            let y = Vec2::new(
                -0.7 + 1.3 * i as Real / n as Real,
                -0.7 + 1.3 * j as Real / n as Real,
            );
            if nf.boundary_distance(&y) <= 1e-9 || (y - goal).norm() < 1e-9 {
                continue;
            }
            let g = nf.gradient(&y).unwrap();
            smallest = smallest.min(g.norm() / (y - goal).norm().min(1.0));
        }
    }
    assert!(smallest > 0.0, "a critical point off the goal");
    let phi2 = case2();
    let nf2 = phi2.image_nf();
    for i in 1..n {
        for j in 1..n {
            let y = Vec2::new(-0.5 + i as Real / n as Real, -0.5 + j as Real / n as Real);
            if (y - nf2.goal()).norm() < 1e-9 {
                continue;
            }
            assert!(nf2.gradient(&y).unwrap().norm() > 0.0, "critical point at {y}");
        }
    }
}

#[test]
fn value_tends_to_one_towards_every_boundary_piece() {
    let nf = *case1().image_nf();
    // y1 → y_min, y2 − y1 → ρ, y2 → y_max.
    for (y, dir) in [
        (Vec2::new(-0.7, 0.0), Vec2::new(1.0, 0.0)),
        (Vec2::new(0.0, 0.05), Vec2::new(-1.0, 1.0)),
        (Vec2::new(-0.3, 0.6), Vec2::new(0.0, -1.0)),
    ] {
        let mut last = 1.0;
        for eps in [1e-12, 1e-8, 1e-4] {
            let v = nf.value(&(y + dir * eps)).unwrap();
            assert!(
                v <= last + 1e-15,
                "{v} at {eps} is above {last} nearer the boundary"
            );
            if eps < 1e-10 {
                assert!(v > 0.999_999, "{v} at {eps}");
            }
            last = v;
        }
        assert!((nf.value(&y).unwrap() - 1.0).abs() < 1e-15);
    }
}

#[test]
fn energy_certificate_and_max_safe_speed_agree() {
    let rig = Rig::orthogonal(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
    let nf = BoxNf::new([-0.5; 2], [0.5; 2], Mat2::identity(), Vec2::new(0.1, -0.2)).unwrap();
    let phi = Pullback::new(rig, nf).unwrap();
    let law = SecondOrder::new(2.0, Mat2::identity() * 1.5, None).unwrap();
    let mass = PointMass::new(3.0, Vec2::zeros()).unwrap();
    let q = rig.triangulate(Vec2::new(0.3, 0.2)).unwrap();
    for dir in [Vec2::new(1.0, 0.0), Vec2::new(-1.0, 2.0)] {
        let vmax = law.max_safe_speed(&phi, &mass, q, dir).unwrap();
        let d = dir.normalize();
        let at = law.certificate(&phi, &mass, q, d * vmax).unwrap();
        assert!(at.margin().abs() < 1e-12, "{}", at.margin());
        assert!(law
            .certificate(&phi, &mass, q, d * (0.99 * vmax))
            .unwrap()
            .holds());
        assert!(!law
            .certificate(&phi, &mass, q, d * (1.01 * vmax))
            .unwrap()
            .holds());
    }
    // At rest the certificate always holds inside: E = αφ < α.
    assert!(law.certificate(&phi, &mass, q, Vec2::zeros()).unwrap().holds());
    // τ = −α∇φ − Bq̇ + g for the point mass.
    let qd = Vec2::new(0.1, -0.2);
    let tau = law.torque(&phi, &mass, q, qd).unwrap();
    let expect = -phi.gradient(q).unwrap() * 2.0 - qd * 1.5;
    assert!((tau - expect).norm() < 1e-14);

    // With the barrier: ψ = ln((1 + ε)/(1 + ε − φ)), the certificate's level
    // is αψ(1), the largest safe speed and the certificate still agree, and
    // the torque is −α∇φ/(1 + ε − φ) − Bq̇ + g.
    let barrier = law.with_barrier(true);
    let eps = fovservo::control::BARRIER_EPSILON;
    let p = phi.value(q).unwrap();
    assert!((barrier.potential(p) - ((1.0 + eps) / (1.0 + eps - p)).ln()).abs() < 1e-15);
    assert!((barrier.potential(0.0)).abs() < 1e-15);
    for dir in [Vec2::new(1.0, 0.0), Vec2::new(-1.0, 2.0)] {
        let vmax = barrier.max_safe_speed(&phi, &mass, q, dir).unwrap();
        let d = dir.normalize();
        let at = barrier.certificate(&phi, &mass, q, d * vmax).unwrap();
        assert!(at.margin().abs() < 1e-9 * at.level, "{}", at.margin());
        assert!(vmax > law.max_safe_speed(&phi, &mass, q, dir).unwrap());
    }
    let tau = barrier.torque(&phi, &mass, q, qd).unwrap();
    let expect = -phi.gradient(q).unwrap() * (2.0 / (1.0 + eps - p)) - qd * 1.5;
    assert!((tau - expect).norm() < 1e-12);
}

/// The shaped potential: P' = (1 + c√φ)w(φ) is the derivative of the closed
/// form P (plain and barrier), P(0) = 0, P strictly increasing up to a finite
/// P(1); c = 0 is the unshaped law bit for bit; the torque uses P'; the
/// certificate and the largest safe speed agree with this P.
#[test]
fn shaped_potential_is_the_integral_of_its_scale() {
    let phi = case1();
    let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
    let plain = SecondOrder::new(2.0, Mat2::identity() * 1.5, None).unwrap();
    assert!(plain.with_shaping(-1.0).is_err() && plain.with_shaping(Real::NAN).is_err());
    let eps = fovservo::control::BARRIER_EPSILON;
    for barrier in [false, true] {
        let base = plain.with_barrier(barrier);
        let unshaped = base.with_shaping(0.0).unwrap();
        assert_eq!(unshaped, base);
        for c in [0.5, 8.0, 50.0] {
            let law = base.with_shaping(c).unwrap();
            assert!((law.shaping() - c).abs() < Real::EPSILON * c);
            assert!(law.potential(0.0).abs() < Real::MIN_POSITIVE);
            assert!((law.gradient_scale(0.0) - base.gradient_scale(0.0)).abs() < Real::MIN_POSITIVE);
            let mut last = 0.0;
            for i in 1..1000 {
                let p = i as Real / 1000.0;
                let h = 1e-6 * p.min(1.0 - p);
                let fd = (law.potential(p + h) - law.potential(p - h)) / (2.0 * h);
                let w = if barrier { 1.0 / (1.0 + eps - p) } else { 1.0 };
                let scale = law.gradient_scale(p);
                assert!((scale - (1.0 + c * p.sqrt()) * w).abs() < 1e-12 * scale);
                assert!((fd - scale).abs() < 1e-5 * scale, "c {c} φ {p}: {fd} vs {scale}");
                let v = law.potential(p);
                assert!(v > last && v >= base.potential(p), "c {c} φ {p}");
                last = v;
            }
            let top = law.potential(1.0);
            assert!(top.is_finite() && top > last);
            // The torque is −α P'(φ) ∇φ − B q̇ (point mass, no gravity).
            let q = Vec2::new(0.3, 2.5);
            let qd = Vec2::new(0.1, -0.2);
            let p = phi.value(q).unwrap();
            let tau = law.torque(&phi, &mass, q, qd).unwrap();
            let expect = -phi.gradient(q).unwrap() * (2.0 * law.gradient_scale(p)) - qd * 1.5;
            assert!((tau - expect).norm() < 1e-12 * expect.norm());
            // Certificate level α P(1) and the largest safe speed agree.
            let dir = Vec2::new(1.0, -2.0);
            let vmax = law.max_safe_speed(&phi, &mass, q, dir).unwrap();
            let at = law.certificate(&phi, &mass, q, dir.normalize() * vmax).unwrap();
            assert!(at.margin().abs() < 1e-9 * at.level, "{}", at.margin());
            assert!((at.level - 2.0 * top).abs() < 1e-12 * at.level);
            // A raised α keeps the shaping.
            assert!((law.with_alpha(8.0).unwrap().shaping() - c).abs() < Real::EPSILON * c);
        }
    }
}

/// The shaped damping: B(φ) = √(1 + c√φ) B in the torque, 1 at the goal
/// (the same linearisation), off by default and with c = 0 the plain law bit
/// for bit; the certificate does not depend on it; `held_at` is the law
/// with the frame's damping, constant.
#[test]
fn shaped_damping_scales_b_with_the_push() {
    let phi = case1();
    let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
    let b = Mat2::new(1.5, 0.2, 0.2, 0.9);
    let q = Vec2::new(0.3, 2.5);
    let qd = Vec2::new(0.1, -0.2);
    let p = phi.value(q).unwrap();
    assert!(p > 0.01);
    for barrier in [false, true] {
        let base = SecondOrder::new(2.0, b, None).unwrap().with_barrier(barrier);
        assert!(!base.shaped_damping());
        // c = 0: the factor is 1, the torque the plain law's to the bit.
        let flat = base.with_shaped_damping(true);
        assert!((flat.damping_scale(p) - 1.0).abs() < Real::MIN_POSITIVE);
        assert_eq!(
            flat.torque(&phi, &mass, q, qd).unwrap(),
            base.torque(&phi, &mass, q, qd).unwrap()
        );
        for c in [0.5, 8.0, 32.0] {
            let plain = base.with_shaping(c).unwrap();
            let law = plain.with_shaped_damping(true);
            assert!(law.shaped_damping() && !plain.shaped_damping());
            assert!((plain.damping_scale(p) - 1.0).abs() < Real::MIN_POSITIVE);
            assert!((law.damping_scale(0.0) - 1.0).abs() < Real::MIN_POSITIVE);
            let d = (1.0 + c * p.sqrt()).sqrt();
            assert!((law.damping_scale(p) - d).abs() < 1e-15 * d);
            assert!((law.damping_at(p) - b * d).norm() < 1e-14 * b.norm() * d);
            // −α P'(φ)∇φ − B(φ) q̇ against the law without it.
            let tau = law.torque(&phi, &mass, q, qd).unwrap();
            let expect = plain.torque(&phi, &mass, q, qd).unwrap() - b * qd * (d - 1.0);
            assert!((tau - expect).norm() < 1e-12 * expect.norm(), "c {c}");
            let grad = phi.gradient(q).unwrap();
            assert_eq!(law.torque_at(p, grad, qd, Vec2::zeros()).unwrap(), tau);
            // The held law: constant damping B(φ), the same torque at φ.
            let held = law.held_at(p);
            assert!(!held.shaped_damping() && held.damping() == law.damping_at(p));
            assert_eq!(held.torque_at(p, grad, qd, Vec2::zeros()).unwrap(), tau);
            assert_eq!(plain.held_at(p), plain);
            // The energy E = αP(φ) + ½q̇ᵀMq̇ and its level do not involve B.
            assert_eq!(
                law.certificate(&phi, &mass, q, qd).unwrap(),
                plain.certificate(&phi, &mass, q, qd).unwrap()
            );
            // dE/dt = −q̇ᵀB(φ)q̇ ≤ 0 along the law: αP'(φ)∇φ·q̇ + q̇ᵀτ (point
            // mass, no gravity), by the torque the law returns.
            let de = 2.0 * law.gradient_scale(p) * grad.dot(&qd) + qd.dot(&tau);
            assert!(
                (de + qd.dot(&(b * qd)) * d).abs() < 1e-12 * (1.0 + de.abs()),
                "{de}"
            );
            assert!(de < 0.0);
        }
    }
}

#[test]
fn visible_set_of_the_special_rigs() {
    let ortho = Rig::orthogonal(1.0, Fov::new(-0.5, 0.5).unwrap())
        .unwrap()
        .visible_set();
    assert!(ortho.hypothesis().all());
    let quad = ortho.quadrilateral().unwrap();
    // Every corner maps to a corner of the image box.
    let rig = Rig::orthogonal(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
    let expect = [[-0.5, -0.5], [-0.5, 0.5], [0.5, 0.5], [0.5, -0.5]];
    for (c, e) in quad.iter().zip(expect) {
        let y = rig.image(*c).unwrap();
        assert!((y - Vec2::new(e[0], e[1])).norm() < 1e-9, "{y}");
    }
    // The parallel rig's visible set is an unbounded cone.
    let par = Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap())
        .unwrap()
        .visible_set();
    assert!(!par.is_bounded() && !par.hypothesis().compact);
    let cone = par.recession_cone().unwrap();
    assert!(cone.from[1] > 0.0 && cone.to[1] > 0.0);
    // Cameras facing away from each other see nothing in common.
    let away = Rig::general(
        PlanarCamera::new(Pose2::new(0.0, 0.0, 0.0), Fov::new(-0.3, 0.3).unwrap()),
        PlanarCamera::new(
            Pose2::new(std::f64::consts::PI, 0.0, -1.0),
            Fov::new(-0.3, 0.3).unwrap(),
        ),
    )
    .unwrap()
    .visible_set();
    assert!(away.is_empty() || !away.hypothesis().all());
}

proptest! {
    #[test]
    fn shielded_commands_keep_the_held_image_inside(
        u in 0.0..1.0f64, v in 0.0..1.0f64, ux in -50.0..50.0f64, uy in -50.0..50.0f64,
    ) {
        use fovservo::control::Shield;
        let phi = case1();
        let x = case1_point(u, v);
        let y = phi.rig().image(x).unwrap();
        let margin = 1e-3;
        let shield = Shield::new(1.0 / 30.0, 0.0, margin).unwrap();
        let command = Vec2::new(ux, uy);
        let s = shield.scale_velocity(&phi, y, Vec2::zeros(), command);
        prop_assert!((0.0..=1.0).contains(&s.factor));
        // Scaled, never turned.
        prop_assert!((s.command - command * s.factor).norm() <= 1e-12 * command.norm());
        // The whole held segment stays inside by the margin (or, from inside
        // the band, no closer to the boundary than it started).
        let start = phi.image_nf().boundary_distance(&y);
        let need = margin.min(start);
        for k in 0..=10 {
            let p = x + s.command * (k as f64 / 10.0 / 30.0);
            let d = phi.image_nf().boundary_distance(&phi.rig().image(p).unwrap());
            prop_assert!(d >= need - 1e-9, "distance {d} < {need} at k = {k}");
        }
    }
}
