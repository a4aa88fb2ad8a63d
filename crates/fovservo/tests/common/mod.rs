//! What the core's test files share.

use fovservo::{BoxNf, ChainNf, Fov, Mat2, Pullback, Real, Rig, Vec2};

/// Case 2 (orthogonal cameras, δ = 1 m, FOV [−0.5, 0.5]) with a box NF of
/// a non-diagonal gain, its goal off the centre.
pub fn case2() -> Pullback<BoxNf> {
    let rig = Rig::orthogonal(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
    let nf = BoxNf::new(
        [-0.5; 2],
        [0.5; 2],
        Mat2::new(1.5, 0.3, 0.3, 0.8),
        Vec2::new(0.1, -0.2),
    )
    .unwrap();
    Pullback::new(rig, nf).unwrap()
}

/// Case 1 (parallel cameras, baseline `baseline` [m], FOV `(lo, hi)`) with
/// the chain NF of collar `collar` on that FOV, k = 4, goal image `goal`.
pub fn case1(baseline: Real, (lo, hi): (Real, Real), collar: Real, goal: Vec2) -> Pullback<ChainNf<2>> {
    let rig = Rig::parallel(baseline, Fov::new(lo, hi).unwrap()).unwrap();
    let nf = ChainNf::new(lo, hi, &[0.0, collar, 0.0], 4.0, goal).unwrap();
    Pullback::new(rig, nf).unwrap()
}
