//! The Panda's laws side by side (`fovservo_sim::arm::law`): the classical
//! law's tuning against the NF's linearisation, the CBF-QP's barrier
//! conditions against the arm's own motion, the rank floor as an outcome,
//! and the presets on the shared sweep path.

use fovservo::stereo::Vec3;
use fovservo::Mechanism;
use fovservo_sim::arm::law::{goal_frequency, CbfLaw, ClassicalLaw, JointLaw, NfLaw};
use fovservo_sim::arm::panda::{M7, Q7};
use fovservo_sim::arm::preset::{PandaLoop, PandaPreset, PandaSpace};
use fovservo_sim::arm::servo::{sigma_min, Gains, PandaServo};
use fovservo_sim::arm::sim::{random_starts_in, run, run_with, PandaOutcome, RunSettings, StartSpace};
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::sweep::{Layout, Space, StartSpec, Starts, SweepLoop};

/// The joint stiffness `−∂(τ − g)/∂q` of a law at rest at q*, by central
/// differences with the exact camera.
fn stiffness(servo: &PandaServo, law: &dyn JointLaw) -> M7 {
    let h = 1e-6;
    let tau = |q: &Q7| {
        let x = servo.panda.feature_point(*q);
        let (y, dc) = servo.pullback.rig().image_and_jacobian(x).unwrap();
        law.torque(servo, y, dc, q, &Q7::zeros()).unwrap() - servo.panda.gravity(*q)
    };
    let mut k = M7::zeros();
    for i in 0..7 {
        let e = Q7::from_fn(|r, _| if r == i { h } else { 0.0 });
        k.set_column(
            i,
            &(-(tau(&(servo.rest + e)) - tau(&(servo.rest - e))) / (2.0 * h)),
        );
    }
    0.5 * (k + k.transpose())
}

/// The squared natural frequencies of `M q̈ + K q = 0` at q*, ascending.
fn squared_frequencies(servo: &PandaServo, k: &M7) -> Vec<f64> {
    let m = servo.panda.mass_matrix(servo.rest);
    let l = m.cholesky().unwrap().l();
    let li = l.try_inverse().unwrap();
    let mut w: Vec<f64> = (li * k * li.transpose())
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    w.sort_by(f64::total_cmp);
    w
}

#[test]
fn the_classical_law_has_the_nf_laws_slowest_frequency_at_the_goal() {
    // Without the posture stiffness both laws' joint stiffness is Jᵀ K_x J
    // (rank 3): the three nonzero frequencies are the modes that move the
    // marker.
    let servo = PandaServo::preset(Gains {
        posture: 0.0,
        ..Gains::default()
    })
    .unwrap();
    let classical = ClassicalLaw::tuned(&servo).unwrap();
    let nf = squared_frequencies(&servo, &stiffness(&servo, &NfLaw));
    let cl = squared_frequencies(&servo, &stiffness(&servo, &classical));
    // Four modes of the self-motion have no stiffness (finite differences
    // leave round-off of order 1e-4 of the largest).
    for w in [&nf, &cl] {
        assert!(w[..4].iter().all(|v| v.abs() < 1e-4 * w[6]), "{w:?}");
    }
    let omega2 = goal_frequency(&servo).unwrap().powi(2);
    assert!((nf[4] - omega2).abs() < 1e-5 * omega2, "{} vs {omega2}", nf[4]);
    assert!((cl[4] - omega2).abs() < 1e-5 * omega2, "{} vs {omega2}", cl[4]);
    // The laws differ elsewhere: the check is not of one law against itself.
    assert!((nf[6] - cl[6]).abs() > 1e-3 * nf[6], "{nf:?} {cl:?}");
}

#[test]
fn the_cbf_torque_keeps_every_facet_condition_on_the_arms_own_motion() {
    use fovservo::control::PolytopeNf;
    let servo = PandaServo::preset(Gains::default()).unwrap();
    let cbf = CbfLaw::tuned(&servo).unwrap();
    let gamma = cbf.rate;
    let rig = servo.pullback.rig();
    let facets = servo.pullback.image_nf().facets();
    let (starts, _) = random_starts_in(&servo, StartSpace::Image, 12, 11);
    let mut active = 0;
    for (n, q) in starts.iter().enumerate() {
        let j = servo.panda.feature_jacobian(*q);
        let pinv = j.transpose() * (j * j.transpose()).try_inverse().unwrap();
        // The marker moving fast towards the nearest image edge or the collar.
        let x = servo.panda.feature_point(*q);
        let y = rig.image(x).unwrap();
        let nearest = facets
            .as_slice()
            .iter()
            .min_by(|a, b| (a.weights.dot(&y) + a.offset).total_cmp(&(b.weights.dot(&y) + b.offset)))
            .unwrap();
        let dc = rig.jacobian(x).unwrap();
        let towards = -(dc.try_inverse().unwrap() * nearest.weights).normalize();
        let qd = pinv * towards * (0.2 + 0.1 * n as f64);
        let (y, dc) = rig.image_and_jacobian(x).unwrap();
        let tau = cbf.torque(&servo, y, dc, q, &qd).unwrap();
        let nominal = cbf.nominal.torque(&servo, y, dc, q, &qd).unwrap();
        if (tau - nominal).norm() > 1e-9 * nominal.norm() {
            active += 1;
        }
        // ÿ under τ by differences of the image along q(t) = q + q̇ t + ½ q̈ t².
        let qdd = servo.panda.acceleration(*q, qd, tau);
        let image = |t: f64| {
            rig.image(servo.panda.feature_point(q + qd * t + qdd * (0.5 * t * t)))
                .unwrap()
        };
        let d = 1e-4;
        let (y_dot, y_ddot) = (
            (image(d) - image(-d)) / (2.0 * d),
            (image(d) - image(0.0) * 2.0 + image(-d)) / (d * d),
        );
        for f in facets.as_slice() {
            let h = f.weights.dot(&y) + f.offset;
            let psi = f.weights.dot(&y_ddot) + 2.0 * gamma * f.weights.dot(&y_dot) + gamma * gamma * h;
            let scale = f.weights.norm() * (y_ddot.norm() + gamma * y_dot.norm() + gamma * gamma);
            assert!(psi >= -1e-5 * scale, "start {n}: ψ = {psi} (scale {scale})");
        }
    }
    assert!(active > 0, "no state where the filter acted");
}

/// The preset without the rank barrier (the monitor alone), a start along
/// whose continuous run σ_min(J) falls by more than 1e-3 below its start
/// value σ₀, the lowest σ_min of that run, and σ₀.
fn a_start_whose_sigma_falls() -> (PandaServo, Q7, f64, f64) {
    let servo = PandaServo::preset(Gains {
        rank_gain: 0.0,
        ..Gains::default()
    })
    .unwrap();
    let (starts, _) = random_starts_in(&servo, StartSpace::Image, 6, 2);
    let (q0, low) = starts
        .iter()
        .find_map(|q| {
            let r = run(&servo, *q, Q7::zeros(), &RunSettings::continuous()).unwrap();
            let s0 = sigma_min(&servo.panda.feature_jacobian(*q));
            (r.min_sigma < s0 - 1e-3).then_some((*q, r.min_sigma))
        })
        .expect("a start whose σ_min falls");
    let s0 = sigma_min(&servo.panda.feature_jacobian(q0));
    (servo, q0, low, s0)
}

#[test]
fn a_run_that_crosses_the_rank_floor_ends_there_as_singular() {
    let (mut servo, q0, low, s0) = a_start_whose_sigma_falls();
    let settings = RunSettings::continuous();
    servo.rank.floor = 0.5 * (low + s0);
    let r = run_with(&servo, &NfLaw, q0, Q7::zeros(), &settings).unwrap();
    let PandaOutcome::Singular(t) = r.outcome else {
        panic!("{:?}", r.outcome)
    };
    assert!(t > 0.0 && t < settings.t_end);
    assert!(r.min_sigma < servo.rank.floor && r.min_sigma > low - 1e-9);
    assert_eq!(r.outcome.name(), "singular");
}

#[test]
fn the_rank_barrier_keeps_that_run_above_the_floor() {
    // The start and floor of the test above, now with the barrier on: R → ∞
    // at the floor and R ≤ E(0) along the motion (proven in continuous
    // time), so the run that crossed the floor no longer does.
    let (_, q0, low, s0) = a_start_whose_sigma_falls();
    let settings = RunSettings::continuous();
    let floor = 0.5 * (low + s0);
    let servo = PandaServo::preset(Gains {
        rank_floor: floor,
        rank_zone: 0.5 * (s0 - floor),
        rank_gain: 1e-3,
        ..Gains::default()
    })
    .unwrap();
    let r = run_with(&servo, &NfLaw, q0, Q7::zeros(), &settings).unwrap();
    assert!(!matches!(r.outcome, PandaOutcome::Singular(_)), "{:?}", r.outcome);
    assert!(
        r.min_sigma > floor,
        "σ_min {} against the floor {floor}",
        r.min_sigma
    );
    assert!(r.energy_rise < 1e-6, "{}", r.energy_rise);
}

#[test]
fn runs_from_starts_near_the_floor_keep_the_rank_barriers_explicit_bound() {
    // The preset's barrier; the joint-space starts nearest the floor that
    // the certificate (which counts R) accepts, at rest.
    let servo = PandaServo::preset(Gains::default()).unwrap();
    let (mut starts, _) = random_starts_in(&servo, StartSpace::Joints, 200, 21);
    let sigma = |q: &Q7| sigma_min(&servo.panda.feature_jacobian(*q));
    starts.sort_by(|a, b| sigma(a).total_cmp(&sigma(b)));
    let settings = RunSettings::continuous();
    let mut in_zone = 0;
    for q0 in starts.iter().take(3) {
        let e0 = servo.certificate(q0, &Q7::zeros()).unwrap().energy;
        let bound = servo.rank.floor_kept(e0);
        assert!(bound > servo.rank.floor && bound <= sigma(q0) + 1e-12);
        in_zone += usize::from(sigma(q0) < servo.rank.floor + servo.rank.zone);
        let r = run_with(&servo, &NfLaw, *q0, Q7::zeros(), &settings).unwrap();
        assert!(!matches!(r.outcome, PandaOutcome::Singular(_)), "{:?}", r.outcome);
        assert!(
            r.min_sigma >= bound - 1e-9,
            "σ_min {} below the bound {bound} (E(0) = {e0})",
            r.min_sigma
        );
        assert!(r.energy_rise < 1e-6, "{}", r.energy_rise);
    }
    assert!(in_zone > 0, "no start inside the barrier's zone");
}

#[test]
fn the_rank_barriers_gradient_and_the_jacobians_derivatives_match_finite_differences() {
    let servo = PandaServo::preset(Gains::default()).unwrap();
    let (starts, _) = random_starts_in(&servo, StartSpace::Joints, 8, 4);
    let h = 1e-6;
    for q in &starts {
        let (j, dj) = servo.panda.marker_jacobian_and_derivatives(q);
        assert!((j - servo.panda.feature_jacobian(*q)).amax() < 1e-15);
        for (k, djk) in dj.iter().enumerate() {
            let e = Q7::from_fn(|r, _| if r == k { h } else { 0.0 });
            let fd = (servo.panda.feature_jacobian(q + e) - servo.panda.feature_jacobian(q - e)) / (2.0 * h);
            assert!((fd - djk).amax() < 1e-7, "∂J/∂q{}: {fd} against {djk}", k + 1);
        }
    }
    // A barrier whose zone holds every start, so that it acts on all three
    // singular values at some of them.
    let s_min = starts
        .iter()
        .map(|q| sigma_min(&servo.panda.feature_jacobian(*q)))
        .fold(f64::INFINITY, f64::min);
    let barrier = fovservo_sim::arm::servo::RankBarrier {
        floor: 0.5 * s_min,
        zone: 2.0,
        gain: 1e-3,
    };
    for q in &starts {
        let (v, g) = barrier.value_and_gradient(&servo.panda, q).unwrap();
        assert!(v > 0.0);
        for k in 0..7 {
            let e = Q7::from_fn(|r, _| if r == k { h } else { 0.0 });
            let up = barrier.value_and_gradient(&servo.panda, &(q + e)).unwrap().0;
            let down = barrier.value_and_gradient(&servo.panda, &(q - e)).unwrap().0;
            let fd = (up - down) / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-5 * (1.0 + g[k].abs()),
                "∂R/∂q{}: {fd} against {}",
                k + 1,
                g[k]
            );
        }
    }
    // Below the floor: no value; above the zone: exactly zero.
    let below = fovservo_sim::arm::servo::RankBarrier {
        floor: 10.0,
        ..barrier
    };
    assert!(below.value_and_gradient(&servo.panda, &starts[0]).is_none());
    let above = fovservo_sim::arm::servo::RankBarrier {
        zone: 1e-9,
        floor: 1e-9,
        ..barrier
    };
    assert_eq!(
        above.value_and_gradient(&servo.panda, &starts[0]),
        Some((0.0, Q7::zeros()))
    );
}

#[test]
fn the_rank_barrier_refuses_a_goal_inside_its_zone_and_bad_gains_by_name() {
    let sigma = sigma_min(
        &PandaServo::preset(Gains::default())
            .unwrap()
            .panda
            .feature_jacobian(PandaServo::preset(Gains::default()).unwrap().rest),
    );
    let refused = |g: Gains| PandaServo::preset(g).map(|_| ()).unwrap_err().to_string();
    let e = refused(Gains {
        rank_gain: 1e-3,
        rank_zone: sigma,
        ..Gains::default()
    });
    assert!(e.contains("inside the rank barrier's zone"), "{e}");
    let e = refused(Gains {
        rank_floor: f64::NAN,
        ..Gains::default()
    });
    assert!(e.contains("rank_floor = NaN"), "{e}");
    let e = refused(Gains {
        rank_gain: -1.0,
        ..Gains::default()
    });
    assert!(e.contains("rank_gain = -1"), "{e}");
    let e = refused(Gains {
        rank_gain: 1e-3,
        rank_zone: f64::NAN,
        ..Gains::default()
    });
    assert!(e.contains("rank_zone = NaN"), "{e}");
}

#[test]
fn the_three_laws_run_the_same_starts_of_the_shared_sweep_path() {
    let preset = PandaPreset::get("panda-stereo", 1).unwrap().unwrap();
    let laws = preset.contenders().unwrap();
    let names: Vec<&str> = laws.iter().map(|l| l.name()).collect();
    assert_eq!(names, ["nf-second-order", "classical-pd", "cbf-qp"]);
    let space = PandaSpace(&preset.servo);
    let spec = StartSpec::at_rest(Layout::Random(2), Space::Image, 5);
    let starts = Starts::new(&space, spec);
    let a = starts.start(1).unwrap();
    assert_eq!(
        Starts::new(&space, spec).start(1).unwrap(),
        a,
        "a start is a function of its index"
    );
    for law in &laws {
        let lp = PandaLoop {
            servo: &preset.servo,
            law: law.as_ref(),
            settings: preset.settings,
        };
        for i in 0..2 {
            let start = starts.start(i).unwrap();
            let r = lp.run_start(start).unwrap();
            assert_eq!(r.outcome, Outcome::Converged, "{} start {i}: {r:?}", law.name());
            assert!(r.metrics.min_margin() > 0.0);
            assert!((r.last.y - lp.goal_image()).norm() < 0.01);
            // The certificate and the energy are the NF law's only.
            assert_eq!(r.metrics.certificate.is_some(), law.has_certificate());
            assert_eq!(r.last.energy.is_some(), law.has_certificate());
        }
    }
    // A marker point the arm cannot start from is no start.
    let far = Vec3::new(0.45, 3.0, 0.45);
    let refused = PandaLoop {
        servo: &preset.servo,
        law: laws[0].as_ref(),
        settings: preset.settings,
    }
    .run_start(fovservo_sim::closed_loop::Start {
        point: far,
        velocity: Vec3::zeros(),
    });
    assert!(refused.is_err());
}

#[test]
fn the_shaping_gain_keeps_the_goal_rate_raises_the_level_and_refuses_a_negative_value() {
    let plain = PandaServo::preset(Gains::default()).unwrap();
    let shaped = PandaServo::preset(Gains {
        shaping: 4.0,
        ..Gains::default()
    })
    .unwrap();
    // dP/dφ = 1 + c√φ is 1 at the goal: the same slowest local frequency.
    let (a, b) = (goal_frequency(&plain).unwrap(), goal_frequency(&shaped).unwrap());
    assert!((a - b).abs() < 1e-12 * a, "{a} against {b}");
    // P(1) = 1 + 2c/3 with the plain potential: the level is α (1 + 8/3).
    let q = plain.rest;
    let level = shaped.certificate(&q, &Q7::zeros()).unwrap().level;
    let alpha = Gains::default().alpha;
    assert!(
        (level - alpha * (1.0 + 8.0 / 3.0)).abs() < 1e-9 * level,
        "level {level}"
    );
    // The shaped law is the gradient of its potential: at a start off the
    // goal, the torque (less gravity, at rest) is −α P'(φ) ∇φ − ∇(posture + limits);
    // compare the NF part with a central difference of the certificate's energy.
    let (starts, _) = random_starts_in(&shaped, StartSpace::Image, 1, 5);
    let q0 = starts[0];
    let (tau, _) = shaped.torque(&q0, &Q7::zeros()).unwrap();
    let force = tau - shaped.panda.gravity(q0);
    let h = 1e-6;
    for i in 0..7 {
        let mut e = Q7::zeros();
        e[i] = h;
        let up = shaped.certificate(&(q0 + e), &Q7::zeros()).unwrap().energy;
        let down = shaped.certificate(&(q0 - e), &Q7::zeros()).unwrap().energy;
        let grad = (up - down) / (2.0 * h);
        assert!(
            (force[i] + grad).abs() < 1e-4 * (1.0 + grad.abs()),
            "joint {}: torque {} against −∂V/∂q {}",
            i + 1,
            force[i],
            -grad
        );
    }
    let err = PandaServo::preset(Gains {
        shaping: -1.0,
        ..Gains::default()
    })
    .unwrap_err();
    assert!(err.to_string().contains("shaping"), "{err}");
}

#[test]
fn a_start_next_to_the_boundary_leaves_it_at_once_under_the_affine_nf() {
    // Start 34 of `fovservo compare panda-stereo --starts random:50 --seed
    // 3` sits with φ within 1e-4 of 1. Under the paper-style NF (k = 8) its
    // marker moved about 1 mm/s for 12 s (docs/panda.md); the affine NF
    // (k = 2.5, the presets') has no plateau at the facets.
    let servo = PandaServo::preset(Gains::default()).unwrap();
    let nf = servo.pullback.image_nf();
    assert_eq!(nf.form(), fovservo::Form::Affine);
    assert!((nf.k() - 2.5).abs() < 1e-15, "k = {}", nf.k());
    let space = PandaSpace(&servo);
    let starts = Starts::new(&space, StartSpec::at_rest(Layout::Random(50), Space::Task, 3));
    let start = starts.start(34).unwrap();
    let phi0 = servo.pullback.value(start.point).unwrap();
    assert!(phi0 > 0.99, "φ₀ = {phi0}");
    let q0 = fovservo_sim::arm::preset::start_configuration(&servo, start.point).unwrap();
    let mut settings = RunSettings::continuous();
    settings.t_end = 1.0;
    settings.trace_dt = 0.5;
    let r = run(&servo, q0, Q7::zeros(), &settings).unwrap();
    let last = r.trace.last().unwrap();
    let phi = servo.pullback.value(servo.panda.feature_point(last.q)).unwrap();
    // Measured: 0.947 at 1 s (the paper-style NF: still above 0.9999).
    assert!(phi < 0.99, "φ = {phi} at t = {}", last.t);
}
