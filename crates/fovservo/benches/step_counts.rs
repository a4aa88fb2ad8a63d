//! Instruction counts of one controller step (callgrind through gungraun),
//! from the same inputs as `benches/step.rs`: counts do not depend on the
//! machine's load, so a regression shows on a busy machine too.
//!
//! ```text
//! scripts/bench-counts.sh             run and compare with benches/step_counts.baseline
//! scripts/bench-counts.sh --update    run and rewrite the baseline
//! ```
//!
//! Running needs valgrind and `gungraun-runner` of the same version as the
//! `gungraun` dev-dependency (`cargo install gungraun-runner --version 0.20.0`);
//! building does not, so `cargo clippy --all-targets` and CI need neither.
//! Each step runs once per benchmark; the fixtures are built in the setup
//! functions, which callgrind does not count.

// The gungraun macros generate undocumented modules.
#![allow(missing_docs)]

use std::hint::black_box;

use fovservo::stereo::{StereoPullback, StereoRig, Vec3};
use fovservo::{
    ChainNf, Classical, ClassicalJacobian, Error, FirstOrder, Form, Mat2, Metric, NavigationFunction,
    PointMass, Pullback, Rig, SecondOrder, Vec2,
};
use gungraun::{library_benchmark, library_benchmark_group, main};

mod common;

/// The paper's Case 1 rig, chain NF k = 4, from the world point (0.3, 3.0) m.
struct Planar {
    rig: Rig,
    phi: Pullback<ChainNf<2>>,
    identity: FirstOrder,
    image: FirstOrder,
    second: SecondOrder,
    mass: PointMass,
    classical: Classical,
    x: Vec2,
    v: Vec2,
    /// The presets' chain (`paper-case1`, `case1-kinematic`): affine form, k = 1.5.
    affine: Pullback<ChainNf<2>>,
    /// `paper-case1`'s law: second order, barrier, shaping c = 8.
    shaped: SecondOrder,
}

fn planar() -> Planar {
    let rig = common::case1_rig();
    let chain = common::case1_chain(4.0, Form::Paper);
    Planar {
        rig,
        phi: Pullback::new(rig, chain).unwrap(),
        identity: FirstOrder::new(1.0, Metric::Identity, None).unwrap(),
        image: FirstOrder::new(1.0, Metric::Image, None).unwrap(),
        second: SecondOrder::new(100.0, Mat2::identity() * 5.0, None).unwrap(),
        mass: PointMass::new(1.0, Vec2::zeros()).unwrap(),
        classical: Classical::for_point(&rig, chain.goal(), 1.0, ClassicalJacobian::Current, None).unwrap(),
        x: Vec2::from(common::CASE1_POINT),
        v: Vec2::new(0.1, -0.2),
        affine: Pullback::new(rig, common::case1_chain(1.5, Form::Affine)).unwrap(),
        shaped: SecondOrder::new(100.0, Mat2::identity() * 5.0, None)
            .unwrap()
            .with_barrier(true)
            .with_shaping(8.0)
            .unwrap(),
    }
}

/// stereo-basic's rig and prism NF (k = 8, ρ = 0.05), from (0.1, −0.1, 1.5) m.
struct Stereo {
    rig: StereoRig,
    phi: StereoPullback,
    first: FirstOrder<3>,
    classical: Classical<3>,
    x: Vec3,
}

fn stereo() -> Stereo {
    let (rig, prism) = common::stereo_basic();
    let phi = StereoPullback::new(rig, prism).unwrap();
    let goal_jacobian = rig.jacobian(phi.goal_point()).unwrap();
    Stereo {
        rig,
        phi,
        first: FirstOrder::<3>::new(1.0, Metric::Image, Some(0.5))
            .unwrap()
            .with_barrier(true),
        classical: Classical::<3>::new(1.0, ClassicalJacobian::Current, prism.goal(), goal_jacobian, None)
            .unwrap(),
        x: Vec3::from(common::STEREO_POINT),
    }
}

#[library_benchmark]
#[bench::planar(setup = planar)]
fn nf_first_order_identity(f: Planar) -> Result<Vec2, Error> {
    black_box(f.identity.command(&f.phi, black_box(f.x)))
}

#[library_benchmark]
#[bench::planar(setup = planar)]
fn nf_first_order_image(f: Planar) -> Result<Vec2, Error> {
    black_box(f.image.command(&f.phi, black_box(f.x)))
}

#[library_benchmark]
#[bench::planar(setup = planar)]
fn nf_second_order_point_mass(f: Planar) -> Result<Vec2, Error> {
    black_box(f.second.torque(&f.phi, &f.mass, black_box(f.x), black_box(f.v)))
}

#[library_benchmark]
#[bench::planar(setup = planar)]
fn nf_first_order_identity_affine_k1_5(f: Planar) -> Result<Vec2, Error> {
    black_box(f.identity.command(&f.affine, black_box(f.x)))
}

#[library_benchmark]
#[bench::planar(setup = planar)]
fn nf_second_order_paper_case1(f: Planar) -> Result<Vec2, Error> {
    black_box(
        f.shaped
            .torque(&f.affine, &f.mass, black_box(f.x), black_box(f.v)),
    )
}

#[library_benchmark]
#[bench::planar(setup = planar)]
fn classical_velocity(f: Planar) -> Result<Vec2, Error> {
    let (y, dc) = f.rig.image_and_jacobian(black_box(f.x))?;
    black_box(f.classical.velocity(y, dc))
}

#[library_benchmark]
#[bench::stereo(setup = stereo)]
fn stereo_nf_first_order_image_barrier(f: Stereo) -> Result<Vec3, Error> {
    black_box(f.first.command_from(&f.phi.evaluate(black_box(f.x))?))
}

#[library_benchmark]
#[bench::stereo(setup = stereo)]
fn stereo_classical_velocity(f: Stereo) -> Result<Vec3, Error> {
    let x = black_box(f.x);
    black_box(f.classical.velocity(f.rig.image(x)?, f.rig.jacobian(x)?))
}

library_benchmark_group!(
    name = controller_steps;
    benchmarks =
        nf_first_order_identity,
        nf_first_order_image,
        nf_second_order_point_mass,
        nf_first_order_identity_affine_k1_5,
        nf_second_order_paper_case1,
        classical_velocity,
        stereo_nf_first_order_image_barrier,
        stereo_classical_velocity
);

main!(library_benchmark_groups = controller_steps);
