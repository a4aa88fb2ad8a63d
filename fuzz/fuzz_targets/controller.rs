//! The controllers given arbitrary finite and non-finite measurements and
//! states: a result or an error, never a panic, never NaN in a result.
#![no_main]

use libfuzzer_sys::fuzz_target;

use fovservo::control::Shield;
use fovservo::{
    BoxNf, ChainNf, Classical, ClassicalJacobian, FirstOrder, Fov, Mat2, Metric, NavigationFunction,
    PointMass, Pullback, Rig, SecondOrder, Vec2,
};

fn finite(v: Vec2) -> bool {
    v.iter().all(|c| c.is_finite())
}

fuzz_target!(|data: &[u8]| {
    let f: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    if f.len() < 6 {
        return;
    }
    let fov = Fov::new(-0.5, 0.5).unwrap();
    let chain = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
    let boxnf = BoxNf::new([-0.5; 2], [0.5; 2], Mat2::identity(), Vec2::new(0.1, -0.2)).unwrap();
    let pc = Pullback::new(Rig::parallel(1.0, fov).unwrap(), chain).unwrap();
    let pb = Pullback::new(Rig::orthogonal(1.0, fov).unwrap(), boxnf).unwrap();
    let (a, b, c) = (
        Vec2::new(f[0], f[1]),
        Vec2::new(f[2], f[3]),
        Vec2::new(f[4], f[5]),
    );
    for y in [a, b] {
        if let Ok((v, g)) = chain.value_and_gradient(&y) {
            assert!(v.is_finite() && finite(g));
        }
        if let Ok((v, g)) = boxnf.value_and_gradient(&y) {
            assert!(v.is_finite() && finite(g));
        }
        if let Ok(h) = chain.hessian(&y) {
            assert!(h.iter().all(|v| v.is_finite()));
        }
        if let Ok(h) = boxnf.hessian(&y) {
            assert!(h.iter().all(|v| v.is_finite()));
        }
        for r in [pc.rig(), pb.rig()] {
            if let Ok(x) = r.triangulate(y) {
                assert!(finite(x));
            }
        }
    }
    let first = FirstOrder::new(1.0, Metric::Image, Some(3.0)).unwrap();
    let second = SecondOrder::new(50.0, Mat2::identity() * 3.0, None).unwrap();
    let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
    let classical = Classical::for_point(pc.rig(), chain.goal(), 2.0, ClassicalJacobian::Mean, None).unwrap();
    for x in [a, b] {
        if let Ok(u) = first.command(&pc, x) {
            assert!(finite(u));
        }
        if let Ok(u) = first.command(&pb, x) {
            assert!(finite(u));
        }
        if let Ok(t) = second.torque(&pc, &mass, x, c) {
            assert!(finite(t) || !finite(c));
        }
        if let Ok(h) = pc.hessian(x) {
            assert!(h.iter().all(|v| v.is_finite()));
        }
        if let Ok((y, j)) = pc.rig().image_and_jacobian(x) {
            assert!(finite(y) && j.iter().all(|v| v.is_finite()));
            if let Ok(u) = classical.velocity(y, j) {
                assert!(finite(u));
            }
        }
        if let Ok(cert) = second.certificate(&pc, &mass, x, c) {
            assert!(cert.phi.is_finite());
        }
    }
    if let Ok(shield) = Shield::new(f[4].abs().max(1e-6), 0.004, 0.004) {
        let s = shield.scale_velocity(&pc, a, b, c);
        assert!(finite(s.command) && (0.0..=1.0).contains(&s.factor));
    }
    if f.len() >= 9 {
        stereo(&f);
    }
});

/// The 3-D side: stereo camera map (plain and posed), prism NF, pullback,
/// first- and second-order laws with the barrier, classical law, shield.
fn stereo(f: &[f64]) {
    use fovservo::stereo::{PrismNf, StereoPullback, StereoRig, Vec3};
    let fin = |v: &Vec3| v.iter().all(|c| c.is_finite());
    let (cols, rows) = (Fov::new(-0.64, 0.64).unwrap(), Fov::new(-0.48, 0.48).unwrap());
    let rig = StereoRig::new(0.2, cols, rows).unwrap();
    let r = nalgebra::Rotation3::from_euler_angles(0.1, 0.2, 0.3).into_inner();
    let posed = rig.with_pose(r, Vec3::new(1.0, -2.0, 0.5)).unwrap();
    let prism = PrismNf::new(cols, rows, 0.05, 8.0, Vec3::new(-0.1, 0.1, 0.05)).unwrap();
    let (a, b, c) = (
        Vec3::new(f[0], f[1], f[2]),
        Vec3::new(f[3], f[4], f[5]),
        Vec3::new(f[6], f[7], f[8]),
    );
    let first = FirstOrder::<3>::new(1.0, Metric::Image, Some(0.5))
        .unwrap()
        .with_barrier(true);
    let second = SecondOrder::<3>::new(100.0, fovservo::stereo::Mat3::identity() * 5.0, None)
        .unwrap()
        .with_barrier(true);
    for rg in [rig, posed] {
        let phi = StereoPullback::new(rg, prism).unwrap();
        let classical = Classical::<3>::for_point(&rg, prism.goal(), 1.0, ClassicalJacobian::Mean, None).unwrap();
        for y in [a, b] {
            if let Ok((v, g)) = prism.value_and_gradient(&y) {
                assert!(v.is_finite() && fin(&g));
            }
            if let Ok(h) = prism.hessian(&y) {
                assert!(h.iter().all(|v| v.is_finite()));
            }
            if let Ok(x) = rg.triangulate(y) {
                assert!(fin(&x));
            }
        }
        for x in [a, b] {
            if let Ok(at) = phi.evaluate(x) {
                if let Ok(u) = first.command_from(&at) {
                    assert!(fin(&u));
                }
                let grad = at.grad_task * second.gradient_scale(at.phi);
                if let Ok(t) = second.torque_from(grad, c, Vec3::zeros()) {
                    assert!(fin(&t));
                }
                if let Ok(u) = classical.velocity(at.y, at.dc) {
                    assert!(fin(&u));
                }
            }
            if let Ok(h) = phi.hessian(x) {
                assert!(h.iter().all(|v| v.is_finite()));
            }
            if let Ok(hs) = rg.image_hessians(x) {
                assert!(hs.iter().all(|h| h.iter().all(|v| v.is_finite())));
            }
        }
        if let Ok(shield) = Shield::new(f[6].abs().max(1e-6), 0.004, 0.004) {
            let s = shield.scale_velocity(&phi, a, b, c);
            assert!(fin(&s.command) && (0.0..=1.0).contains(&s.factor));
        }
    }
}
