//! Regression: starts where the point-mass shield's four-sample check let a
//! held force carry the point out of the safe set, or applied an unchecked
//! brake (issue 11 §1). `sampled-point-mass` with an exact camera (no
//! latency, noise or rounding), 0.5 s from each start.

use fovservo_sim::{presets, Outcome, RunResult, Sample, Scenario};

fn exact(point: [f64; 2], velocity: [f64; 2], barrier: bool) -> Scenario {
    let mut t: toml::Table = toml::from_str(presets::get("sampled-point-mass").unwrap()).unwrap();
    let cam = t["camera"].as_table_mut().unwrap();
    cam.insert("latency".into(), 0.into());
    cam.insert("noise".into(), 0.0.into());
    cam.insert("quantize".into(), false.into());
    let start = t["start"].as_table_mut().unwrap();
    start.insert(
        "points".into(),
        toml::Value::Array(vec![toml::Value::try_from(point).unwrap()]),
    );
    start.insert("velocity".into(), toml::Value::try_from(velocity).unwrap());
    let controller = t["controller"].as_table_mut().unwrap();
    controller.insert("barrier".into(), barrier.into());
    // The law these states were found with: the paper's chain NF, k = 4,
    // unshaped (the preset's law before it took the affine form, k = 1.5,
    // c = 8).
    controller.insert("shaping".into(), 0.0.into());
    let nav = t["nav"].as_table_mut().unwrap();
    nav.insert("form".into(), "paper".into());
    nav.insert("k".into(), 4.0.into());
    let sim = t["sim"].as_table_mut().unwrap();
    sim.insert("t_end".into(), 0.5.into());
    sim.insert("sample_dt".into(), 0.001.into());
    Scenario::from_toml(&toml::to_string(&t).unwrap()).unwrap()
}

fn run(s: &Scenario) -> (RunResult, Vec<Sample>) {
    let sim = s.simulation().unwrap();
    let mut tr = Vec::new();
    let r = sim.closed_loop().run(sim.starts[0], &mut tr).unwrap();
    (r, tr)
}

/// The run is certified, stays in view and in the NF's safe set at every
/// sample (1 ms apart), and the shield found a command that keeps every
/// position of every hold in the shrunk safe set. Where no command held for
/// a frame can keep the energy below the level (the sampled energy is not
/// monotone), the shield must have said so.
fn assert_kept(point: [f64; 2], velocity: [f64; 2], energy0: f64) -> usize {
    let (r, tr) = run(&exact(point, velocity, false));
    let c = r.metrics.certificate.unwrap();
    assert!(c.holds(), "not certified: {c:?}");
    assert!(
        (c.energy - energy0).abs() < 0.01,
        "E(0) = {} (issue: {energy0})",
        c.energy
    );
    assert!(
        !matches!(r.outcome, Outcome::LeftFov | Outcome::BehindCamera),
        "{:?} at {:?}",
        r.outcome,
        r.exit
    );
    let shield = r.metrics.shield.unwrap();
    assert_eq!(shield.no_safe_command, 0, "{shield:?}");
    for s in &tr {
        let phi = s
            .phi
            .unwrap_or_else(|| panic!("left the safe set at t = {}: x = {}", s.t, s.x));
        assert!(phi < 1.0, "φ = {phi} at t = {}", s.t);
        let e = s.energy.unwrap();
        assert!(
            e < c.level || shield.energy_not_kept > 0,
            "E = {e} ≥ {} at t = {} without an event",
            c.level,
            s.t
        );
    }
    shield.energy_not_kept
}

/// Issue 11 §1, first state: σ = ½ passed the four samples, yet the hold
/// went beyond the depth collar for s ∈ (0.0084, 0.0166) s, and E passed α
/// mid-hold (105.5). Now the hold stays inside; no held force keeps E below
/// α over the first frame (E reaches 100.99), and the shield reports it.
#[test]
fn beyond_the_collar_between_the_samples() {
    assert_eq!(assert_kept([1.127268, 9.978074], [-4.0891, 3.9390], 86.33), 1);
}

/// Issue 11 §1, second state (start 10352 of the seed-1 sweep of 20 000
/// starts up to 6 m/s, 0.5 s each): every factor failed, the unchecked brake
/// was applied and the point left the view (y2 > y_max at t = 0.0288 s).
/// Now a checked factor keeps it inside (E reaches 100.06 during one hold,
/// reported).
#[test]
fn the_unchecked_brake() {
    assert_eq!(
        assert_kept(
            [0.10896201470585432, 1.345554974296658],
            [1.7467177515268932, -2.2666248407717804],
            99.64,
        ),
        1
    );
}

/// Issue 11 §1, third state, with the barrier law (allowed with a sampled
/// camera since the shield checks every held force exactly; built from the
/// scenario, `barrier = true`): σ = 2⁻⁸ passed the h/4 check, yet camera 2
/// saw y2 = 0.50905 at s = 0.0040 s. The point is 0.1 ms from camera 2's
/// edge at 8.8 m/s: no held force turns it, and the exact check says so
/// (`NoSafeCommand`) instead of passing σ = 2⁻⁸.
#[test]
fn the_barrier_between_the_samples() {
    use fovservo::Vec2;
    use fovservo_sim::{AnyLoop, Law};
    let (x, v) = (Vec2::new(0.150564, 1.302533), Vec2::new(8.8039, 5.0041));
    let s = exact([x[0], x[1]], [v[0], v[1]], true);
    let sim = s.simulation().unwrap();
    let AnyLoop::Chain(lp) = sim.closed_loop() else {
        panic!("a chain scenario")
    };
    let Law::NfSecond(law) = lp.law else {
        panic!("the NF second-order law")
    };
    assert!(law.barrier());
    let shield = lp.shield.expect("the shield is on");
    let y = lp.controller.rig().image(x).unwrap();
    let at = lp.controller.evaluate(x).unwrap();
    let nf = -at.grad_task * (law.alpha() * law.gradient_scale(at.phi));
    let rest = -(law.damping() * v);
    let out = shield.scale_force(&lp.controller, y, Vec2::zeros(), v, nf, rest, &law, 1.0, |f| f);
    assert!(
        matches!(out.event, Some(fovservo::control::ShieldEvent::NoSafeCommand { violation }) if violation < 0.0),
        "{out:?}"
    );
    // What the four samples accepted leaves camera 2's view within the hold.
    let a = nf * (0.5f64).powi(8) + rest;
    let outside = (1..=1000).any(|k| {
        let t = k as f64 / 1000.0 / 30.0;
        lp.controller.rig().image(x + v * t + a * (0.5 * t * t)).unwrap()[1] > 0.5
    });
    assert!(outside);
    // The closed loop from there: certified (E(0) < α ψ(1)), yet no command
    // held for a frame keeps it, and the run says so: the frame is reported,
    // and a run with such a frame has no guarantee.
    let (r, _) = run(&s);
    assert!(r.metrics.certificate.unwrap().holds());
    let shield = r.metrics.shield.unwrap();
    assert_eq!(shield.first_no_safe_command, Some(0.0), "{shield:?}");
    // It leaves camera 2's view 0.11 ms later, within the first frame.
    let exit = r.exit.unwrap();
    assert_eq!(r.outcome, Outcome::LeftFov);
    assert!(exit.t < 2e-4 && exit.y[1] >= 0.5 - 1e-12, "{exit:?}");
}

/// Start 95 078 of the exact-camera sweep of 10⁵ starts up to 6 m/s (the
/// command in docs/sampled.md): 7 mm from the depth collar and moving out
/// at 4.6 m/s, certified. No scaling of the NF term held for a frame keeps
/// it; a stop does (module doc of the shield, "When nothing is safe").
#[test]
fn a_stop_at_the_collar() {
    assert_kept(
        [-0.6380240156575594, 9.99295790837592],
        [-2.0411098122133717, 4.636095945214841],
        96.50,
    );
}
