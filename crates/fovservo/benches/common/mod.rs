//! The fixtures the step benches use (`step.rs`, timed by criterion,
//! `step_counts.rs`, counted by callgrind, and the simulator's `mpc.rs`),
//! written once so that all measure the same steps.

use std::hint::black_box;

use criterion::measurement::WallTime;
use criterion::BenchmarkGroup;
use fovservo::control::ImageDynamics;
use fovservo::stereo::{PrismNf, StereoRig, Vec3};
use fovservo::{ChainNf, Form, Fov, Mat2, PointMass, Rig, Vec2};

/// The paper's Case 1 rig (δ = 1 m, y ∈ [−0.5, 0.5]).
pub fn case1_rig() -> Rig {
    Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap()
}

/// Case 1's chain NF in the given form and exponent (ρ = 0.1, y* = (−0.1, 0.15)):
/// the paper's k = 4, or the presets' affine k = 1.5 (`paper-case1`,
/// `case1-kinematic`).
pub fn case1_chain(k: f64, form: Form) -> ChainNf<2> {
    ChainNf::<2>::with_form(-0.5, 0.5, &[0.0, 0.1, 0.0], k, Vec2::new(-0.1, 0.15), form).unwrap()
}

/// The world point of the planar steps, (0.3, 3.0) m.
pub const CASE1_POINT: [f64; 2] = [0.3, 3.0];

/// stereo-basic's rig (δ = 0.2 m, 640 × 480 px at f = 500) and prism NF
/// (k = 8, ρ = 0.05, y* = (−0.1, 0.1, 0.05)).
pub fn stereo_basic() -> (StereoRig, PrismNf) {
    let (cols, rows) = (Fov::new(-0.64, 0.64).unwrap(), Fov::new(-0.48, 0.48).unwrap());
    let rig = StereoRig::new(0.2, cols, rows).unwrap();
    let prism = PrismNf::new(cols, rows, 0.05, 8.0, Vec3::new(-0.1, 0.1, 0.05)).unwrap();
    (rig, prism)
}

/// The world point of the stereo steps, (0.1, −0.1, 1.5) m.
pub const STEREO_POINT: [f64; 3] = [0.1, -0.1, 1.5];

/// Times (criterion, as `id` in `g`) one step of a second-order baseline
/// (CBF-QP, MPC) from the point mass `mass` at `x` with rate `v` on `rig`:
/// the image `y`, its Jacobian `dc` and the image dynamics `model`, then
/// `step(x, v, y, dc, model)`, the QP.
#[allow(dead_code)] // step_counts.rs counts no second-order baseline
pub fn point_mass_step<R>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    id: &str,
    (rig, mass): (&Rig, &PointMass),
    (x, v): (Vec2, Vec2),
    step: impl Fn(Vec2, Vec2, Vec2, Mat2, &ImageDynamics<2>) -> R,
) {
    g.bench_function(id, |b| {
        b.iter(|| {
            let (x, v) = (black_box(x), black_box(v));
            let (y, dc) = rig.image_and_jacobian(x).unwrap();
            let model = ImageDynamics::new(dc, &rig.image_hessians(x).unwrap(), mass, x, v).unwrap();
            step(x, v, y, dc, &model)
        })
    });
}
