//! The image MPC: its constraints hold on its predicted trajectory, and
//! near the goal it is the classical law with the same rate.
#![cfg(feature = "mpc")]

use fovservo::control::mpc::Mpc;
use fovservo::control::{ImageDynamics, PolytopeNf};
use fovservo::stereo::{PrismNf, StereoRig, Vec3};
use fovservo::{ChainNf, Fov, Mechanism, NavigationFunction, PointMass, Real, Rig, Vec2};

/// Interior-point solutions meet their constraints to the solver's
/// tolerance (1e-8 relative by default) times the problem's scale.
const SOLVER: Real = 1e-6;

fn case1() -> (Rig, ChainNf<2>) {
    let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
    let nf = ChainNf::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
    (rig, nf)
}

#[test]
fn first_order_prediction_keeps_every_facet_and_the_speed_limit() {
    let (rig, nf) = case1();
    let mpc = Mpc::velocity(nf.goal(), 3.0, 10, 1.0 / 30.0, Some(0.4)).unwrap();
    // Images near each facet of the triangle y1 ≥ −0.5, y2 − y1 ≥ 0.1, y2 ≤ 0.5.
    for y in [
        Vec2::new(-0.48, 0.4),
        Vec2::new(0.3, 0.49),
        Vec2::new(-0.2, -0.095),
        Vec2::new(0.0, 0.2),
    ] {
        let x = rig.triangulate(y).unwrap();
        let dc = rig.jacobian(x).unwrap();
        let plan = mpc.plan_velocity(y, dc, &nf.facets()).unwrap();
        for (k, yk) in plan.predicted.iter().enumerate() {
            for f in nf.facets().as_slice() {
                assert!(
                    f.weights.dot(yk) + f.offset >= -SOLVER,
                    "x = {x}, step {k}: facet slack"
                );
            }
            // The prediction is the frozen model: y_k = y₀ + Δ Dc Σ_{j<k} u_j.
            let sum = plan.commands[..=k].iter().fold(Vec2::zeros(), |a, u| a + u);
            assert!((y + dc * sum / 30.0 - yk).norm() < 1e-12);
        }
        for u in &plan.commands {
            assert!(u.norm() <= 0.4 * (1.0 + SOLVER));
        }
    }
}

#[test]
fn first_order_near_the_goal_is_the_classical_law() {
    let (rig, nf) = case1();
    let rate = 2.0;
    let mpc = Mpc::velocity(nf.goal(), rate, 10, 1.0 / 30.0, None).unwrap();
    let goal = rig.triangulate(nf.goal()).unwrap();
    let x = goal + Vec2::new(1e-3, -2e-3);
    let (y, dc) = (rig.image(x).unwrap(), rig.jacobian(x).unwrap());
    let u = mpc.plan_velocity(y, dc, &nf.facets()).unwrap().command;
    let classical = -(dc.try_inverse().unwrap() * (y - nf.goal())) * rate;
    assert!(
        (u - classical).norm() <= 0.01 * classical.norm(),
        "{u} vs {classical}"
    );
}

#[test]
fn second_order_stereo_prediction_keeps_every_facet_and_torque_bound() {
    let cols = Fov::new(-0.6, 0.6).unwrap();
    let rows = Fov::new(-0.45, 0.45).unwrap();
    let rig = StereoRig::new(0.2, cols, rows).unwrap();
    let nf = PrismNf::new(cols, rows, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.05)).unwrap();
    let plant = PointMass::new(1.0, Vec3::new(0.0, -9.81, 0.0)).unwrap();
    let limit = Vec3::new(20.0, 20.0, 20.0);
    let mpc = Mpc::force(
        nf.goal(),
        2.0,
        10,
        1.0 / 30.0,
        Some(limit),
        fovservo::MatN::<3>::identity() * 4.0,
    )
    .unwrap();
    for (x, v) in [
        (Vec3::new(0.3, 0.2, 1.5), Vec3::new(0.2, 0.0, 0.0)),
        (Vec3::new(-0.2, -0.3, 2.5), Vec3::new(0.0, -0.2, 0.3)),
    ] {
        let y = rig.image(x).unwrap();
        let dc = rig.jacobian(x).unwrap();
        let model = ImageDynamics::new(dc, &rig.image_hessians(x).unwrap(), &plant, x, v).unwrap();
        let plan = mpc.plan_force(y, &model, plant.gravity(x), &nf.facets()).unwrap();
        for yk in &plan.predicted {
            for f in nf.facets().as_slice() {
                assert!(f.weights.dot(yk) + f.offset >= -SOLVER);
            }
        }
        for tau in &plan.commands {
            for i in 0..3 {
                assert!(tau[i].abs() <= limit[i] * (1.0 + SOLVER));
            }
        }
    }
}

#[test]
fn an_image_that_cannot_return_in_one_step_is_infeasible() {
    let (rig, nf) = case1();
    let mpc = Mpc::velocity(nf.goal(), 3.0, 10, 1.0 / 30.0, Some(0.01)).unwrap();
    // Far outside y2 ≤ 0.5 with a tiny speed limit: no admissible step returns.
    let y = Vec2::new(0.3, 0.7);
    let dc = rig.jacobian(rig.triangulate(y).unwrap()).unwrap();
    assert_eq!(
        mpc.plan_velocity(y, dc, &nf.facets()).map(|p| p.command),
        Err(fovservo::Error::Infeasible { law: "mpc" })
    );
}

#[test]
fn bad_settings_are_refused() {
    let (_, nf) = case1();
    assert!(Mpc::velocity(nf.goal(), 40.0, 10, 1.0 / 30.0, None).is_err()); // λΔ ≥ 1
    assert!(Mpc::velocity(nf.goal(), 1.0, 0, 1.0 / 30.0, None).is_err());
    assert!(Mpc::velocity(nf.goal(), 1.0, 10, -1.0, None).is_err());
}
