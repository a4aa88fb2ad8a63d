//! Per-step cost of the image MPC baseline (clarabel each call; it
//! allocates), from the same Case 1 world point as the core's step bench
//! (`crates/fovservo/benches/step.rs`, whose fixtures it shares), and from
//! the stereo point.
//!
//! `cargo bench -p fovservo-sim --bench mpc`

use std::hint::black_box;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion};
use fovservo::control::mpc::{Mpc, DEFAULT_HORIZON, DEFAULT_STEP};
use fovservo::control::{ImageFacets, PolytopeNf};
use fovservo::stereo::Vec3;
use fovservo::{CameraMap, Form, Mat2, Mechanism, NavigationFunction, PointMass, Vec2, VecN};

/// The core's step-bench fixtures: the same rigs, NFs and points.
#[path = "../../fovservo/benches/common/mod.rs"]
mod common;

/// A group of this file's benches, 30 samples each.
fn group<'a>(c: &'a mut Criterion, name: &str) -> BenchmarkGroup<'a, WallTime> {
    let mut g = c.benchmark_group(name);
    g.sample_size(30);
    g
}

/// The first-order MPC's step from the world point `x` on `rig`: the
/// image and Jacobian, then the plan (planar and stereo alike).
fn first_order<C: CameraMap<N>, const N: usize>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    id: &str,
    (rig, mpc, facets): (&C, &Mpc<N>, &ImageFacets<N>),
    x: VecN<N>,
) {
    g.bench_function(id, |b| {
        b.iter(|| {
            let x = black_box(x);
            let (y, dc) = rig.image_and_jacobian(x).unwrap();
            mpc.plan_velocity(y, dc, facets).unwrap().command
        })
    });
}

fn bench(c: &mut Criterion) {
    let rig = common::case1_rig();
    let chain = common::case1_chain(4.0, Form::Paper);
    let facets = chain.facets();
    let x = Vec2::from(common::CASE1_POINT);
    let v = Vec2::new(0.1, -0.2);
    let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
    let first = Mpc::velocity(chain.goal(), 1.0, DEFAULT_HORIZON, DEFAULT_STEP, Some(0.5)).unwrap();
    let second = Mpc::force(
        chain.goal(),
        1.0,
        DEFAULT_HORIZON,
        DEFAULT_STEP,
        Some(Vec2::new(5.0, 5.0)),
        Mat2::identity() * 2.0,
    )
    .unwrap();
    let mut g = group(c, "baselines from a world point");
    first_order(
        &mut g,
        "mpc first order, horizon 10 (c, Dc, clarabel QP + SOC)",
        (&rig, &first, &facets),
        x,
    );
    common::point_mass_step(
        &mut g,
        "mpc second order, point mass, horizon 10 (model, clarabel QP)",
        (&rig, &mass),
        (x, v),
        |x, _, y, _, model| {
            second
                .plan_force(y, model, mass.gravity(x), &facets)
                .unwrap()
                .command
        },
    );
    g.finish();

    let (stereo, prism) = common::stereo_basic();
    let facets3 = prism.facets();
    let x3 = Vec3::from(common::STEREO_POINT);
    let first3 = Mpc::<3>::velocity(prism.goal(), 1.0, DEFAULT_HORIZON, DEFAULT_STEP, Some(0.5)).unwrap();
    let mut g = group(c, "stereo");
    first_order(
        &mut g,
        "mpc first order, horizon 10 (world point)",
        (&stereo, &first3, &facets3),
        x3,
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
