//! Found by the `controller` fuzz target: a finite but huge velocity
//! (−1.8e308 m/s) made the damping term −B q̇ overflow, and the second-order
//! torque came out as −∞. It is an error now.

use fovservo::{ChainNf, Error, Fov, Mat2, PointMass, Pullback, Rig, SecondOrder, Vec2};

#[test]
fn a_huge_velocity_gives_an_error_not_an_infinite_torque() {
    let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
    let nf = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
    let phi = Pullback::new(rig, nf).unwrap();
    let law = SecondOrder::new(50.0, Mat2::identity() * 3.0, None).unwrap();
    let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
    let x = Vec2::new(0.09999999986033573, 3.0);
    let v = Vec2::new(0.1, -1.7976931335229302e308);
    assert!(matches!(
        law.torque(&phi, &mass, x, v),
        Err(Error::NotRepresentable { .. })
    ));
    // Non-finite inputs are named.
    assert!(matches!(
        law.torque(&phi, &mass, x, Vec2::new(f64::NAN, 0.0)),
        Err(Error::NonFinite { .. })
    ));
    // Ordinary velocities still work.
    assert!(law
        .torque(&phi, &mass, x, Vec2::new(0.1, -0.2))
        .unwrap()
        .iter()
        .all(|t| t.is_finite()));
}
