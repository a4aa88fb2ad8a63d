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
