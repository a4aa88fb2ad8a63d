//! Numbers at the edges: on a FOV limit, at the collar, at the goal, 1e-15
//! from the boundary, subnormal and huge values, NaN and ±∞ — a defined
//! result or a clear error from every public evaluation, never NaN.

use fovservo::control::Shield;
use fovservo::{
    BoxNf, ChainNf, Classical, ClassicalJacobian, Error, FirstOrder, Fov, Mat2, Metric, NavigationFunction,
    PointMass, Pullback, Rig, SecondOrder, Vec2,
};

fn finite(v: Vec2) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// Every evaluation at `y` (image) and the world point it triangulates to:
/// either `Err` or finite.
fn check_image_point(phi_c: &Pullback<ChainNf<2>>, phi_b: &Pullback<BoxNf>, y: Vec2) {
    for (nf_value, nf_grad) in [
        (phi_c.image_nf().value(&y), phi_c.image_nf().gradient(&y)),
        (phi_b.image_nf().value(&y), phi_b.image_nf().gradient(&y)),
    ] {
        if let Ok(v) = nf_value {
            assert!(v.is_finite() && (0.0..=1.0).contains(&v), "value {v} at {y}");
        }
        if let Ok(g) = nf_grad {
            assert!(finite(g), "gradient {g} at {y}");
        }
    }
    let _ = phi_c
        .image_nf()
        .hessian(&y)
        .map(|h| assert!(h.iter().all(|c| c.is_finite())));
    let _ = phi_b
        .image_nf()
        .hessian(&y)
        .map(|h| assert!(h.iter().all(|c| c.is_finite())));
    for rig in [phi_c.rig(), phi_b.rig()] {
        if let Ok(x) = rig.triangulate(y) {
            assert!(finite(x));
            check_world_point(phi_c, phi_b, x);
        }
    }
}

fn check_world_point(phi_c: &Pullback<ChainNf<2>>, phi_b: &Pullback<BoxNf>, x: Vec2) {
    let first = FirstOrder::new(1.0, Metric::Image, Some(2.0)).unwrap();
    let second = SecondOrder::new(10.0, Mat2::identity(), Some(Vec2::new(5.0, 5.0))).unwrap();
    let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
    let shield = Shield::new(1.0 / 30.0, 0.004, 0.004).unwrap();
    for r in [phi_c.rig(), phi_b.rig()] {
        let _ = r.image(x).map(|y| assert!(finite(y)));
        let _ = r
            .jacobian(x)
            .map(|j| assert!(j.iter().all(|c| c.is_finite()), "{j}"));
    }
    if let Ok(at) = phi_c.evaluate(x) {
        assert!(at.phi.is_finite() && finite(at.grad_task) && finite(at.grad_image));
        let s = shield.scale_velocity(phi_c, at.y, Vec2::zeros(), Vec2::new(1.0, -1.0));
        assert!(finite(s.command) && (0.0..=1.0).contains(&s.factor));
    }
    let _ = phi_b
        .evaluate(x)
        .map(|at| assert!(at.phi.is_finite() && finite(at.grad_task)));
    let _ = first.command(phi_c, x).map(|u| assert!(finite(u)));
    let _ = first.command(phi_b, x).map(|u| assert!(finite(u)));
    let _ = second
        .torque(phi_c, &mass, x, Vec2::new(1e300, -1e300))
        .map(|t| assert!(finite(t), "{t}"));
    let _ = phi_c.hessian(x).map(|h| assert!(h.iter().all(|c| c.is_finite())));
    let classical = Classical::for_point(
        phi_c.rig(),
        phi_c.image_nf().goal(),
        1.0,
        ClassicalJacobian::Current,
        None,
    )
    .unwrap();
    if let (Ok(y), Ok(j)) = (phi_c.rig().image(x), phi_c.rig().jacobian(x)) {
        let _ = classical.velocity(y, j).map(|u| assert!(finite(u), "{u}"));
    }
}

fn models() -> (Pullback<ChainNf<2>>, Pullback<BoxNf>) {
    let fov = Fov::new(-0.5, 0.5).unwrap();
    let chain = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
    let boxnf = BoxNf::new([-0.5; 2], [0.5; 2], Mat2::identity(), Vec2::new(0.1, -0.2)).unwrap();
    (
        Pullback::new(Rig::parallel(1.0, fov).unwrap(), chain).unwrap(),
        Pullback::new(Rig::orthogonal(1.0, fov).unwrap(), boxnf).unwrap(),
    )
}

const SPECIAL: [f64; 16] = [
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1e-15,
    -1e-15,
    0.5,
    -0.5,
    0.1,
    1e300,
    -1e300,
    f64::MAX,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::NAN,
];

#[test]
fn special_values_give_results_or_errors_never_nan() {
    let (c, b) = models();
    for &a in &SPECIAL {
        for &d in &SPECIAL {
            check_image_point(&c, &b, Vec2::new(a, d));
            check_world_point(&c, &b, Vec2::new(a, d));
        }
    }
}

#[test]
fn points_on_and_next_to_every_boundary_piece() {
    let (c, b) = models();
    let nf = c.image_nf();
    for eps in [0.0, 1e-15, 1e-300, 5e-324] {
        // On y1 = y_min, on the collar y2 − y1 = ρ, on y2 = y_max, at the corners.
        for y in [
            Vec2::new(-0.5 + eps, 0.2),
            Vec2::new(0.0, 0.1 + eps),
            Vec2::new(-0.3, 0.5 - eps),
            Vec2::new(-0.5 + eps, 0.5 - eps),
            // The collar corners, built from y1 so that y2 − y1 ≥ ρ survives rounding.
            Vec2::new(-0.5 + eps, (-0.5 + eps) + 0.1 + 1e-15),
            Vec2::new((0.5 - eps) - 0.1 - 1e-15, 0.5 - eps),
        ] {
            let (v, g) = nf.value_and_gradient(&y).unwrap_or_else(|e| panic!("{y}: {e}"));
            assert!(v.is_finite() && finite(g), "{y}");
            assert!(v > 0.99, "φ = {v} next to the boundary at {y}");
            check_image_point(&c, &b, y);
        }
        for y in [
            Vec2::new(0.5 - eps, 0.0),
            Vec2::new(-0.5 + eps, 0.3),
            Vec2::new(0.5 - eps, 0.5 - eps),
        ] {
            check_image_point(&c, &b, y);
        }
    }
    // At the goal exactly and 1e-15 from it.
    for d in [0.0, 1e-15, 5e-324] {
        let y = nf.goal() + Vec2::new(d, -d);
        let (v, g) = nf.value_and_gradient(&y).unwrap();
        assert!(v.abs() < 1e-20 && g.norm() < 1e-10);
        check_image_point(&c, &b, y);
    }
    // Just outside: a clear error naming the constraint.
    for (y, named) in [
        (Vec2::new(-0.5 - 1e-15, 0.2), 0),
        (Vec2::new(0.0, 0.1 - 1e-15), 1),
        (Vec2::new(-0.3, 0.5 + 1e-15), 2),
    ] {
        assert!(
            matches!(nf.value(&y), Err(Error::OutsideDomain { constraint, .. }) if constraint == named),
            "{y}: {:?}",
            nf.value(&y)
        );
    }
    assert!(matches!(
        nf.value(&Vec2::new(f64::NAN, 0.2)),
        Err(Error::NonFinite { .. })
    ));
}

#[test]
fn image_and_jacobian_never_returns_non_finite_numbers() {
    let (c, _) = models();
    for &a in &SPECIAL {
        for &d in &SPECIAL {
            if let Ok((y, j)) = c.rig().image_and_jacobian(Vec2::new(a, d)) {
                assert!(finite(y) && j.iter().all(|v| v.is_finite()), "({a}, {d})");
            }
        }
    }
}

/// Every NF names each of its constraints in words, with its numbers, and
/// the violation message a scenario prints comes from the NF itself.
#[test]
fn each_nf_names_its_constraints() {
    use fovservo::nav::write_violation;
    use fovservo::stereo::{PrismNf, Vec3};
    use fovservo::IntervalNf;
    fn words<const N: usize>(nf: &impl NavigationFunction<N>, i: usize) -> String {
        let mut s = String::new();
        nf.write_constraint(i, &mut s).unwrap();
        s
    }
    let chain = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
    assert_eq!(words(&chain, 0), "y1 ≥ -0.5 (the lower limit)");
    assert_eq!(words(&chain, 1), "y2 − y1 ≥ 0.1 (the collar)");
    assert_eq!(words(&chain, 2), "y2 ≤ 0.5 (the upper limit)");
    assert_eq!(words(&chain, 3), "constraint 3");
    let e = chain.value(&Vec2::new(0.0, 0.05)).unwrap_err();
    let mut s = String::new();
    write_violation(&chain, &e, &mut s).unwrap();
    assert!(
        s.starts_with("it violates y2 − y1 ≥ 0.1 (the collar) by 0.05"),
        "{s}"
    );
    // A constructor's error, named before there is an NF; amounts rounded
    // to four digits, a goal on a limit said to lie on it.
    let name = |i: usize, out: &mut dyn core::fmt::Write| {
        ChainNf::<2>::write_constraint_for(-0.5, 0.5, &[0.0, 0.1, 0.0], i, out)
    };
    let mut s = String::new();
    let e = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(0.1, 0.15)).unwrap_err();
    fovservo::nav::write_violation_with(&name, &e, &mut s).unwrap();
    assert_eq!(s, "it violates y2 − y1 ≥ 0.1 (the collar) by 0.05");
    let mut s = String::new();
    let e = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.5)).unwrap_err();
    fovservo::nav::write_violation_with(&name, &e, &mut s).unwrap();
    assert_eq!(
        s,
        "it lies on the boundary of y2 ≤ 0.5 (the upper limit); the goal must be strictly inside"
    );
    let b = BoxNf::new([-0.5, -0.4], [0.5, 0.3], Mat2::identity(), Vec2::zeros()).unwrap();
    let names: Vec<String> = (0..4).map(|i| words(&b, i)).collect();
    assert_eq!(
        names,
        [
            "y1 ≥ -0.5 (camera 1's lower limit)",
            "y1 ≤ 0.5 (camera 1's upper limit)",
            "y2 ≥ -0.4 (camera 2's lower limit)",
            "y2 ≤ 0.3 (camera 2's upper limit)"
        ]
    );
    // The constraint an error names is the one the point violates.
    for (y, i) in [
        (Vec2::new(-0.6, 0.0), 0),
        (Vec2::new(0.6, 0.0), 1),
        (Vec2::new(0.0, -0.5), 2),
        (Vec2::new(0.0, 0.4), 3),
    ] {
        let Err(Error::OutsideDomain { constraint, .. }) = b.value(&y) else {
            panic!("{y} is outside")
        };
        assert_eq!(constraint, i, "{y}");
    }
    let prism = PrismNf::new(
        Fov::new(-0.6, 0.6).unwrap(),
        Fov::new(-0.45, 0.45).unwrap(),
        0.05,
        6.0,
        Vec3::new(-0.1, 0.1, 0.0),
    )
    .unwrap();
    for (y, expect) in [
        (Vec3::new(-0.7, 0.1, 0.0), "y1 ≥ -0.6 (camera 1's left edge)"),
        (
            Vec3::new(0.0, 0.01, 0.0),
            "y2 − y1 ≥ 0.05 (the collar: the depth limit δ/ρ)",
        ),
        (Vec3::new(-0.1, 0.7, 0.0), "y2 ≤ 0.6 (camera 2's right edge)"),
        (Vec3::new(-0.1, 0.1, -0.5), "y3 ≥ -0.45 (the top row)"),
        (Vec3::new(-0.1, 0.1, 0.5), "y3 ≤ 0.45 (the bottom row)"),
    ] {
        let Err(Error::OutsideDomain { constraint, .. }) = prism.value(&y) else {
            panic!("{y} is outside")
        };
        assert_eq!(words(&prism, constraint), expect);
    }
    let interval = IntervalNf::new(0.2).unwrap();
    assert_eq!(words(&interval, 1), "y ≤ 0.8 (the upper limit less the collar)");
}
