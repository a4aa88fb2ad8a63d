//! Arm torque, whole trajectories and sweep throughput.
//!
//! `cargo bench -p fovservo-sim --bench closed_loop`

use std::hint::black_box;
use std::sync::atomic::AtomicBool;

use criterion::{criterion_group, criterion_main, Criterion};
use fovservo::{Mechanism, Vec2};
use fovservo_sim::sweep::{self, Layout, Space, StartSpec, Starts};
use fovservo_sim::{Plant, Scenario};

fn bench(c: &mut Criterion) {
    // Arm torque τ = −α J_fkᵀ Dcᵀ ∇φ̃ − B q̇ + g(q) for the arm-case1 preset.
    let arm = Scenario::load("arm-case1").unwrap().simulation().unwrap();
    let fovservo_sim::Model::ParallelChain(phi) = arm.model else {
        panic!()
    };
    let fovservo_sim::Law::NfSecond(law) = arm.law else {
        panic!()
    };
    let Plant::Arm(a) = arm.plant else { panic!() };
    let q = a.inverse(Vec2::new(0.3, 1.4)).unwrap();
    let mut g = c.benchmark_group("step");
    g.bench_function("nf second order, 2-link arm (fk, J, c, Dc, NF, g(q))", |b| {
        b.iter(|| law.torque(&phi, &a, black_box(q), black_box(Vec2::new(0.1, -0.1))))
    });
    g.bench_function("arm mass matrix + gravity", |b| {
        b.iter(|| (a.mass_matrix(black_box(q)), Mechanism::gravity(&a, black_box(q))))
    });
    g.finish();

    let mut g = c.benchmark_group("trajectory");
    g.sample_size(20);
    for (name, preset) in [
        ("case 1 first order (case1-kinematic, start 1)", "case1-kinematic"),
        ("case 1 second order (paper-case1, start 1)", "paper-case1"),
    ] {
        let sim = Scenario::load(preset).unwrap().simulation().unwrap();
        let lp = sim.closed_loop();
        let start = sim.starts[0];
        g.bench_function(name, |b| b.iter(|| lp.run(black_box(start), &mut ()).unwrap()));
    }
    g.finish();

    let mut g = c.benchmark_group("sweep 10^4 starts");
    g.sample_size(10);
    for (name, sets) in [
        ("case1-kinematic, default tolerances", ""),
        (
            "case1-kinematic, rtol 1e-6, max_step 0.5",
            "[sim]\nrtol = 1e-6\natol = 1e-9\nmax_step = 0.5\n",
        ),
    ] {
        let src = fovservo_sim::presets::get("case1-kinematic").unwrap();
        let src = if sets.is_empty() {
            src.to_string()
        } else {
            src.replace("[sim]\n", sets)
        };
        let sim = Scenario::from_toml(&src).unwrap().simulation().unwrap();
        let lp = sim.closed_loop();
        let starts = Starts::new(
            &sim.model,
            StartSpec::at_rest(Layout::Random(10_000), Space::Task, 1),
        );
        let stop = AtomicBool::new(false);
        g.bench_function(name, |b| {
            b.iter(|| {
                sweep::run(&lp, &starts, 0..10_000, &stop, |rows, _| {
                    black_box(rows.len());
                })
                .unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
