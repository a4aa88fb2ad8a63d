//! Controller step costs [ns per evaluation], all from the same world point
//! of the paper's Case 1 rig (and Case 2 for the box NF).
//!
//! `cargo bench -p fovservo --bench step`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};

mod common;
use fovservo::control::cbf::{project, Constraints};
use fovservo::control::{CbfForce, CbfVelocity, PolytopeNf};
use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::{
    BoxNf, Classical, ClassicalJacobian, FirstOrder, Form, Fov, Mat2, Mechanism, Metric, NavigationFunction,
    PointMass, Pullback, Rig, SecondOrder, Vec2,
};

fn bench(c: &mut Criterion) {
    let fov = Fov::new(-0.5, 0.5).unwrap();
    let rig = common::case1_rig();
    let chain = common::case1_chain(4.0, Form::Paper);
    let phi = Pullback::new(rig, chain).unwrap();
    let ortho = Rig::orthogonal(1.0, fov).unwrap();
    let boxnf = BoxNf::new([-0.5; 2], [0.5; 2], Mat2::identity(), Vec2::new(0.1, -0.2)).unwrap();
    let phi2 = Pullback::new(ortho, boxnf).unwrap();
    let x = Vec2::from(common::CASE1_POINT);
    let y = rig.image(x).unwrap();
    let y2 = ortho.image(Vec2::new(0.2, 0.7)).unwrap();
    let first = FirstOrder::new(1.0, Metric::Identity, None).unwrap();
    let first_image = FirstOrder::new(1.0, Metric::Image, None).unwrap();
    let second = SecondOrder::new(100.0, Mat2::identity() * 5.0, None).unwrap();
    let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
    let classical = Classical::for_point(&rig, chain.goal(), 1.0, ClassicalJacobian::Current, None).unwrap();
    let v = Vec2::new(0.1, -0.2);

    let mut g = c.benchmark_group("nf");
    g.bench_function("chain value+gradient (image point)", |b| {
        b.iter(|| chain.value_and_gradient(black_box(&y)))
    });
    g.bench_function("box value+gradient (image point)", |b| {
        b.iter(|| boxnf.value_and_gradient(black_box(&y2)))
    });
    g.bench_function("pullback case 1 (world point: c, Dc, NF, Dcᵀ∇)", |b| {
        b.iter(|| phi.evaluate(black_box(x)))
    });
    g.bench_function("pullback case 2 (world point)", |b| {
        b.iter(|| phi2.evaluate(black_box(Vec2::new(0.2, 0.7))))
    });
    g.bench_function("chain hessian (image point)", |b| {
        b.iter(|| chain.hessian(black_box(&y)))
    });
    g.finish();

    let mut g = c.benchmark_group("step from a world point");
    g.bench_function("nf first order, identity metric", |b| {
        b.iter(|| first.command(&phi, black_box(x)))
    });
    g.bench_function("nf first order, image metric", |b| {
        b.iter(|| first_image.command(&phi, black_box(x)))
    });
    g.bench_function("nf second order, point mass", |b| {
        b.iter(|| second.torque(&phi, &mass, black_box(x), black_box(v)))
    });
    // paper-case1's law: affine-factor chain NF, k = 1.5, barrier, shaping 8.
    let affine = common::case1_chain(1.5, Form::Affine);
    let phi_affine = Pullback::new(rig, affine).unwrap();
    let shaped = second.with_barrier(true).with_shaping(8.0).unwrap();
    g.bench_function(
        "nf second order, point mass, paper-case1 law (affine k = 1.5, barrier, shaping)",
        |b| b.iter(|| shaped.torque(&phi_affine, &mass, black_box(x), black_box(v))),
    );
    g.bench_function("classical velocity (c, Dc, J⁻¹e)", |b| {
        b.iter(|| {
            let x = black_box(x);
            let (y, dc) = rig.image_and_jacobian(x).unwrap();
            classical.velocity(y, dc)
        })
    });
    g.finish();

    // The CBF-QP baselines from the same world point (the filter checks the
    // nominal command against every facet; inactive here), and the exact
    // solver with two of three constraints active.
    let cbf = CbfVelocity::new(classical, 1.0).unwrap();
    let facets = chain.facets();
    let cbf2 = CbfForce::new(classical, Mat2::identity() * 2.0, Some(Vec2::new(5.0, 5.0)), 1.0).unwrap();
    let mut g = c.benchmark_group("baselines from a world point");
    g.bench_function("cbf-qp first order (c, Dc, classical, QP)", |b| {
        b.iter(|| {
            let x = black_box(x);
            let (y, dc) = rig.image_and_jacobian(x).unwrap();
            cbf.velocity(y, dc, &facets)
        })
    });
    common::point_mass_step(
        &mut g,
        "cbf-qp second order, point mass (c, Dc, ∇²c, model, QP with 4 torque bounds)",
        (&rig, &mass),
        (x, v),
        |x, v, y, dc, model| cbf2.torque(y, dc, v, mass.gravity(x), model, &facets),
    );
    let mut active = Constraints::<2>::new();
    active.push(Vec2::new(1.0, 0.2), 1.0).unwrap();
    active.push(Vec2::new(0.1, 1.0), 1.0).unwrap();
    active.push(Vec2::new(-1.0, -1.0), -5.0).unwrap();
    g.bench_function("cbf-qp exact solve, 2 of 3 active", |b| {
        b.iter(|| project(black_box(Vec2::zeros()), &active, "bench"))
    });
    g.finish();

    // 3-D stereo: stereo-basic's rig (δ = 0.2 m, 640 × 480 px at f = 500),
    // prism NF k = 8, ρ = 0.05, from the world point (0.1, −0.1, 1.5) m.
    let (stereo, prism) = common::stereo_basic();
    let phi3 = StereoPullback::new(stereo, prism).unwrap();
    let x3 = Vec3::from(common::STEREO_POINT);
    let y3 = stereo.image(x3).unwrap();
    let first3 = FirstOrder::<3>::new(1.0, Metric::Image, Some(0.5))
        .unwrap()
        .with_barrier(true);
    let classical3 =
        Classical::<3>::for_point(&stereo, prism.goal(), 1.0, ClassicalJacobian::Current, None).unwrap();
    let mut g = c.benchmark_group("stereo");
    g.bench_function("prism value+gradient (image point)", |b| {
        b.iter(|| prism.value_and_gradient(black_box(&y3)))
    });
    g.bench_function("nf first order, image metric, barrier (world point)", |b| {
        b.iter(|| first3.command_from(&phi3.evaluate(black_box(x3)).unwrap()))
    });
    // stereo-basic's law now: the straight image path, barrier, time scaling.
    let straight3 = FirstOrder::<3>::new(
        12.64,
        Metric::Straight {
            goal_image: prism.goal(),
        },
        Some(0.5),
    )
    .unwrap()
    .with_barrier(true)
    .with_shaping(100.0)
    .unwrap();
    g.bench_function(
        "nf first order, straight metric, barrier, shaping (world point)",
        |b| b.iter(|| straight3.command_from(&phi3.evaluate(black_box(x3)).unwrap())),
    );
    g.bench_function("classical velocity (world point)", |b| {
        b.iter(|| {
            let x = black_box(x3);
            classical3.velocity(stereo.image(x).unwrap(), stereo.jacobian(x).unwrap())
        })
    });
    let cbf3 = CbfVelocity::new(classical3, 1.0).unwrap();
    let facets3 = prism.facets();
    g.bench_function("cbf-qp first order (world point)", |b| {
        b.iter(|| {
            let x = black_box(x3);
            let (y, dc) = stereo.image_and_jacobian(x).unwrap();
            cbf3.velocity(y, dc, &facets3)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
