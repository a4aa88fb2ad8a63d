//! The CBF-QP's exact solver against KKT and brute force, and the filters'
//! constraints on random states of the planar and stereo rigs.

use fovservo::control::cbf::{project, CbfVelocity, Constraints, MAX_ROWS};
use fovservo::control::{CbfForce, ImageDynamics, PolytopeNf};
use fovservo::stereo::{PrismNf, StereoRig, Vec3};
use fovservo::{
    ChainNf, Classical, ClassicalJacobian, Error, Fov, Mat2, Mechanism, NavigationFunction, PointMass, Real,
    Rig, Vec2, VecN,
};
use proptest::prelude::*;

/// KKT residuals of the exact solver are a few round-offs of numbers of
/// order 10; 1e-9 leaves room for ill-conditioned active sets.
const KKT: Real = 1e-9;

fn constraints<const N: usize>(rows: &[(Vec<f64>, f64)]) -> Constraints<N> {
    let mut c = Constraints::new();
    for (a, b) in rows {
        c.push(VecN::<N>::from_fn(|i, _| a[i]), *b).unwrap();
    }
    c
}

/// Checks the KKT conditions of a returned projection, each residual
/// relative to the size of the numbers it is made of (the solver's own
/// feasibility test is relative to `‖a_j‖ ‖z‖ + |b_j| + 1`): a nearly
/// singular active set puts the optimum far away (‖z‖ ≈ 5000, λ ≈ 5·10⁷
/// in the saved regression case), where an absolute 1e-9 is below the
/// round-off of the exact answer.
fn check_kkt<const N: usize>(target: VecN<N>, c: &Constraints<N>, p: &fovservo::control::cbf::Projection<N>) {
    let mut stationarity = p.point - target;
    let mut scale = 1.0 + target.norm() + p.point.norm();
    for j in 0..c.len() {
        let (a, b) = c.row(j);
        let slack = a.dot(&p.point) - b;
        let lambda = p.multipliers[j];
        let size = a.norm() * p.point.norm() + b.abs() + 1.0;
        assert!(slack >= -KKT * size, "primal: row {j} slack {slack}");
        assert!(lambda >= 0.0, "dual: λ_{j} = {lambda}");
        assert!(
            (lambda * slack).abs() <= KKT * (1.0 + lambda) * size,
            "complementarity: row {j}"
        );
        stationarity -= a * lambda;
        scale += lambda * a.norm();
    }
    assert!(stationarity.norm() <= KKT * scale, "stationarity {stationarity}");
}

fn rows_strategy(n: usize) -> impl Strategy<Value = Vec<(Vec<f64>, f64)>> {
    prop::collection::vec((prop::collection::vec(-2.0..2.0f64, n), -2.0..1.0f64), 1..7)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// In the plane: the returned point meets KKT, no feasible grid point is
    /// closer to the target, and "infeasible" means no grid point is feasible.
    #[test]
    fn planar_projection_is_the_minimiser(rows in rows_strategy(2), t in prop::collection::vec(-3.0..3.0f64, 2)) {
        let c = constraints::<2>(&rows);
        let target = Vec2::new(t[0], t[1]);
        let grid = |f: &mut dyn FnMut(Vec2)| {
            let n = 160;
            for i in 0..=n {
                for j in 0..=n {
                    f(Vec2::new(-8.0 + 16.0 * i as f64 / n as f64, -8.0 + 16.0 * j as f64 / n as f64));
                }
            }
        };
        match project(target, &c, "test") {
            Ok(p) => {
                check_kkt(target, &c, &p);
                let best = (p.point - target).norm();
                grid(&mut |z| {
                    if c.least_slack(z) >= 0.0 {
                        assert!((z - target).norm() >= best - 1e-9, "grid point {z} is closer");
                    }
                });
            }
            Err(e) => {
                prop_assert_eq!(e, Error::Infeasible { law: "test" });
                // A feasible point with margin would contradict it.
                grid(&mut |z| assert!(c.least_slack(z) < 1e-6, "feasible grid point {z}"));
            }
        }
    }

    /// In space (N = 3): KKT, and no random feasible point is closer.
    #[test]
    fn spatial_projection_meets_kkt(rows in rows_strategy(3), t in prop::collection::vec(-3.0..3.0f64, 3),
                                    probes in prop::collection::vec(prop::collection::vec(-6.0..6.0f64, 3), 200)) {
        let c = constraints::<3>(&rows);
        let target = Vec3::new(t[0], t[1], t[2]);
        if let Ok(p) = project(target, &c, "test") {
            check_kkt(target, &c, &p);
            for z in probes {
                let z = Vec3::new(z[0], z[1], z[2]);
                if c.least_slack(z) >= 0.0 {
                    prop_assert!((z - target).norm() >= (p.point - target).norm() - 1e-9);
                }
            }
        }
    }

    /// First order, planar Case 1: at any point of the safe set the filtered
    /// (and speed-limited) velocity meets ḣ_j ≥ −γ h_j on every facet.
    #[test]
    fn planar_filter_keeps_its_constraints(s in 0.0..1.0f64, r in 0.0..1.0f64, limit in 0.05..2.0f64) {
        let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
        let nf = ChainNf::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
        // A point of the image triangle y1 ≥ −0.5, y2 − y1 ≥ 0.1, y2 ≤ 0.5.
        let y1 = -0.5 + s * 0.9;
        let y2 = y1 + 0.1 + r * (0.5 - y1 - 0.1);
        let y = Vec2::new(y1, y2);
        let x = rig.triangulate(y).unwrap();
        let dc = rig.jacobian(x).unwrap();
        let nominal = Classical::for_point(&rig, nf.goal(), 2.0, ClassicalJacobian::Current, Some(limit)).unwrap();
        let law = CbfVelocity::new(nominal, 1.5).unwrap();
        let out = law.velocity(y, dc, &nf.facets()).unwrap();
        prop_assert!(out.command.norm() <= limit * (1.0 + 1e-12));
        let c = law.constraints(y, dc, &nf.facets()).unwrap();
        prop_assert!(c.least_slack(out.command) >= -1e-10);
    }

    /// Stereo prism, second order on a point mass with torque limits: when
    /// the QP is feasible the torque meets every barrier and torque bound.
    #[test]
    fn stereo_force_filter_keeps_its_constraints(p in prop::collection::vec(0.02..0.98f64, 3),
                                                  v in prop::collection::vec(-0.5..0.5f64, 3)) {
        let cols = Fov::new(-0.6, 0.6).unwrap();
        let rows = Fov::new(-0.45, 0.45).unwrap();
        let rig = StereoRig::new(0.2, cols, rows).unwrap();
        let nf = PrismNf::new(cols, rows, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.05)).unwrap();
        let y1 = -0.6 + p[0] * (1.2 - 0.05);
        let y2 = y1 + 0.05 + p[1] * (0.6 - y1 - 0.05);
        let y = Vec3::new(y1, y2, -0.45 + 0.9 * p[2]);
        let x = rig.triangulate(y).unwrap();
        let dc = rig.jacobian(x).unwrap();
        let plant = PointMass::new(1.0, Vec3::new(0.0, -9.81, 0.0)).unwrap();
        let q_dot = Vec3::new(v[0], v[1], v[2]);
        let model = ImageDynamics::new(dc, &rig.image_hessians(x).unwrap(), &plant, x, q_dot).unwrap();
        let nominal = Classical::for_point(&rig, nf.goal(), 4.0, ClassicalJacobian::Current, None).unwrap();
        let limit = Vec3::new(15.0, 15.0, 15.0);
        let law = CbfForce::new(nominal, fovservo::MatN::<3>::identity() * 4.0, Some(limit), 2.0).unwrap();
        let c = law.constraints(y, &model, &nf.facets()).unwrap();
        match law.torque(y, dc, q_dot, plant.gravity(x), &model, &nf.facets()) {
            Ok(out) => {
                prop_assert!(c.least_slack(out.command) >= -1e-10);
                for i in 0..3 {
                    prop_assert!(out.command[i].abs() <= limit[i] * (1.0 + 1e-10));
                }
            }
            Err(e) => prop_assert_eq!(e, Error::Infeasible { law: "cbf-qp" }),
        }
    }
}

/// The model's ÿ = G τ + ÿ₀ matches the second derivative of the image along
/// the point mass's exact motion (central differences in time).
#[test]
fn image_dynamics_match_the_motion() {
    let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
    let plant = PointMass::new(2.0, Vec2::new(0.0, -1.0)).unwrap();
    let (x, v, tau) = (Vec2::new(0.2, 3.0), Vec2::new(0.3, -0.4), Vec2::new(0.5, 1.5));
    let model = ImageDynamics::new(
        rig.jacobian(x).unwrap(),
        &rig.image_hessians(x).unwrap(),
        &plant,
        x,
        v,
    )
    .unwrap();
    let a = (tau - plant.gravity(x)) / 2.0; // q̈ = (τ − g(q))/m
    let at = |t: f64| rig.image(x + v * t + a * (0.5 * t * t)).unwrap();
    let h = 1e-4;
    let fd = (at(h) - at(0.0) * 2.0 + at(-h)) / (h * h);
    let model_acc = model.input * tau + model.drift;
    assert!(
        (fd - model_acc).norm() < 1e-5 * (1.0 + fd.norm()),
        "{fd} vs {model_acc}"
    );
    assert!((model.velocity - (at(h) - at(-h)) / (2.0 * h)).norm() < 1e-7);
}

#[test]
fn too_many_rows_are_refused() {
    let mut c = Constraints::<2>::new();
    for _ in 0..MAX_ROWS {
        c.push(Vec2::new(0.0, 1.0), -1.0).unwrap();
    }
    assert!(c.push(Vec2::new(0.0, 1.0), -1.0).is_err());
    let _ = Mat2::identity();
}
