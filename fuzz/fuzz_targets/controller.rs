//! The controllers given arbitrary finite and non-finite measurements and
//! states: a result or an error, never a panic, never NaN in a result.
#![no_main]

use libfuzzer_sys::fuzz_target;

use fovservo::control::Shield;
use fovservo::{
    BoxNf, ChainNf, Classical, ClassicalJacobian, FirstOrder, Fov, Mat2, Metric, NavigationFunction, PointMass,
    Pullback, Rig, SecondOrder, Vec2,
};

fn finite(v: Vec2) -> bool {
    v.iter().all(|c| c.is_finite())
}

fuzz_target!(|data: &[u8]| {
    let f: Vec<f64> = data.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
    if f.len() < 6 {
        return;
    }
    let fov = Fov::new(-0.5, 0.5).unwrap();
    let chain = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
    let boxnf = BoxNf::new([-0.5; 2], [0.5; 2], Mat2::identity(), Vec2::new(0.1, -0.2)).unwrap();
    let pc = Pullback::new(Rig::parallel(1.0, fov).unwrap(), chain).unwrap();
    let pb = Pullback::new(Rig::orthogonal(1.0, fov).unwrap(), boxnf).unwrap();
    let (a, b, c) = (Vec2::new(f[0], f[1]), Vec2::new(f[2], f[3]), Vec2::new(f[4], f[5]));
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
});
