//! The Panda's eye-to-hand stereo law: the barrier's gradient, the
//! refusals, and short closed loops (continuous and sampled) that keep the
//! marker in view and reach the goal.

use fovservo::Mechanism;
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::servo::{Gains, LimitBarrier, PandaServo, Refusal, READY};
use fovservo_sim::arm::sim::{random_starts_in, run, PandaOutcome, RunSettings, StartSpace};

#[test]
fn the_limit_barrier_gradient_matches_finite_differences_and_blows_up_at_the_limits() {
    let p = fovservo_sim::arm::Panda::vendored();
    let b = LimitBarrier {
        lower: p.lower(),
        upper: p.upper(),
        zone: 0.2,
        gain: 0.02,
    };
    let mut q = Q7::from_column_slice(&READY);
    q[3] = p.upper()[3] - 0.05; // inside joint 4's zone
    q[5] = p.lower()[5] + 0.1; // inside joint 6's zone
    let (v, g) = b.value_and_gradient(&q).unwrap();
    assert!(v > 0.0);
    let h = 1e-7;
    for i in 0..7 {
        let e = Q7::from_fn(|k, _| if k == i { h } else { 0.0 });
        let fd = (b.value_and_gradient(&(q + e)).unwrap().0 - b.value_and_gradient(&(q - e)).unwrap().0)
            / (2.0 * h);
        assert!(
            (fd - g[i]).abs() < 1e-5 * g[i].abs().max(1.0),
            "joint {i}: {fd} vs {}",
            g[i]
        );
    }
    q[3] = p.upper()[3];
    assert!(b.value_and_gradient(&q).is_none());
    let ready = Q7::from_column_slice(&READY);
    let (v, g) = b.value_and_gradient(&ready).unwrap();
    assert!(v.abs() < 1e-300 && g.amax() < 1e-300, "zero away from the limits");
}

#[test]
fn the_preset_refuses_bad_starts_by_name() {
    let s = PandaServo::preset(Gains::default()).unwrap();
    assert!(fovservo_sim::arm::servo::sigma_min(&s.panda.feature_jacobian(s.rest)) > 0.05);
    // fk(q*) is the goal: the rest posture is on the goal's self-motion manifold.
    let goal = fovservo::stereo::Vec3::from(fovservo_sim::arm::servo::GOAL);
    assert!((s.panda.feature_point(s.rest) - goal).norm() < 1e-9);
    let mut q = s.rest;
    q[3] = 0.5; // joint 4's upper limit is 0
    let e = s.check_start(&q, &Q7::zeros()).unwrap_err();
    assert!(matches!(e, Refusal::JointLimit { joint: 4, .. }), "{e}");
    assert!(e.to_string().contains("joint 4"), "{e}");
    // A fast start breaks the energy certificate.
    let e = s.check_start(&s.rest, &Q7::repeat(20.0)).unwrap_err();
    assert!(matches!(e, Refusal::Uncertified { .. }), "{e}");
    // The goal itself is certified with the whole room.
    let c = s.check_start(&s.rest, &Q7::zeros()).unwrap();
    assert!(c.energy.abs() < 1e-12 && c.holds());
}

#[test]
fn three_continuous_starts_converge_in_view_with_the_energy_never_rising() {
    let s = PandaServo::preset(Gains::default()).unwrap();
    let (starts, _) = random_starts_in(&s, StartSpace::Image, 3, 7);
    assert_eq!(starts.len(), 3);
    for q0 in starts {
        let r = run(&s, q0, Q7::zeros(), &RunSettings::continuous()).unwrap();
        assert_eq!(r.outcome, PandaOutcome::Converged, "{r:?}");
        assert!(r.min_fov_margin_px > 0.0);
        assert!(r.final_pixel_error < 1.0);
        // The integrator's energy error (exactly 0 in exact arithmetic).
        assert!(r.energy_rise < 1e-6, "{}", r.energy_rise);
        assert!(r.min_limit_distance > 0.0);
    }
}

#[test]
fn a_sampled_start_converges_in_view() {
    let s = PandaServo::preset(Gains::sampled()).unwrap();
    let (starts, _) = random_starts_in(&s, StartSpace::Image, 1, 1);
    let r = run(&s, starts[0], Q7::zeros(), &RunSettings::sampled(1)).unwrap();
    assert_eq!(r.outcome, PandaOutcome::Converged, "{r:?}");
    assert!(r.min_fov_margin_px > 0.0);
}

#[test]
fn the_held_damping_takes_each_mode_to_its_continuous_decay_over_the_hold() {
    let s = PandaServo::preset(Gains::sampled()).unwrap();
    let h = 1.0 / 30.0;
    let b = Gains::sampled().damping;
    // A start with a mode lighter than b h / 2 (the rest posture has none).
    let (starts, _) = random_starts_in(&s, StartSpace::Joints, 20, 5);
    let q = *starts
        .iter()
        .find(|q| s.panda.mass_matrix(**q).symmetric_eigenvalues().min() < b * h / 2.0)
        .expect("a start with a light mode");
    let m = s.panda.mass_matrix(q);
    let eig = m.symmetric_eigen();
    let minv = m.try_inverse().unwrap();
    let mut light = 0;
    for k in 0..7 {
        let v: Q7 = eig.eigenvectors.column(k).into();
        let lambda = eig.eigenvalues[k];
        // At frozen q: v → v − h M⁻¹ τ_d = e^{−b h/λ} v.
        let after = v - minv * s.held_damping(&q, &v, h) * h;
        let expected = v * (-b * h / lambda).exp();
        assert!(
            (after - expected).norm() < 1e-9,
            "mode {k}: {after:?} vs {expected:?}"
        );
        // The plain −B q̇ held for the frame reverses a light mode's velocity.
        let plain = v - minv * v * (b * h);
        if lambda < b * h / 2.0 {
            light += 1;
            assert!(plain.dot(&v) < -v.norm_squared(), "mode {k} (λ = {lambda})");
        }
    }
    assert!(light > 0);
}

#[test]
fn the_shield_replaces_a_command_that_would_leave_the_view_within_the_hold() {
    use fovservo_sim::arm::sim::PredictiveShield;
    let s = PandaServo::preset(Gains::sampled()).unwrap();
    let shield = PredictiveShield::preset();
    let fine = PredictiveShield { steps: 32, ..shield };
    // The start nearest a column border of the right camera, moving towards it.
    let (starts, _) = random_starts_in(&s, StartSpace::Image, 8, 3);
    let column_margin = |q: &Q7| {
        let u = s.pixels(s.panda.feature_point(*q)).unwrap().right.u;
        u.min(640.0 - u)
    };
    let q = *starts
        .iter()
        .min_by(|a, b| column_margin(a).total_cmp(&column_margin(b)))
        .unwrap();
    let towards = if s.pixels(s.panda.feature_point(q)).unwrap().right.u > 320.0 {
        1.0
    } else {
        -1.0
    };
    let j = s.panda.feature_jacobian(q);
    let pinv = j.transpose() * (j * j.transpose()).try_inverse().unwrap();
    // The marker moving along the rig's x (image columns), ever faster (`speed`
    // scales a unit direction of the rig frame).
    let out = s
        .pullback
        .rig()
        .to_world(fovservo::stereo::Vec3::new(towards, 0.0, 0.0))
        - s.pullback.rig().to_world(fovservo::stereo::Vec3::zeros());
    let pixels = s.pixels(s.panda.feature_point(q)).unwrap();
    // Where the unshielded law would leave within the hold: the shield's
    // accepted command keeps the margin under a 4× finer prediction, and
    // some such state is saved.
    let mut saved = 0;
    for speed in (1..=80).map(|k| 0.05 * f64::from(k)) {
        let qd = pinv * out * speed;
        let plain = s.sampled_command(Some(&pixels), &q, &q, &qd, None);
        if s.predicted_margin(&q, &qd, &plain.torque, &fine, false) >= 0.0 {
            continue;
        }
        let c = s.sampled_command(Some(&pixels), &q, &q, &qd, Some(&shield));
        if c.shielded {
            let kept = s.predicted_margin(&q, &qd, &c.torque, &fine, false);
            assert!(kept >= shield.margin_px * 0.99, "speed factor {speed}: {kept} px");
            saved += 1;
        }
    }
    let tested = saved > 0;
    assert!(tested, "no state where the unshielded law leaves was saved");
}
