//! `controller.kind = "cbf-qp"` and `"mpc"` in a scenario file: the law is
//! the one `compare` builds for the same rate (so `fovservo simulate` runs
//! the baseline `compare` reports), it runs, and its keys are checked.

use fovservo::ClassicalJacobian;
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::compare::contenders;
use fovservo_sim::{presets, AnyLoop, Scenario};

/// `preset` with its `[controller]` table replaced by `controller`.
fn with_controller(preset: &str, controller: &str) -> String {
    let src = presets::get(preset).unwrap();
    let start = src.find("[controller]").unwrap();
    let end = start + src[start..].find("\n[start]").unwrap();
    format!("{}[controller]\n{controller}\n{}", &src[..start], &src[end..])
}

/// The law of the named contender of `compare` on `preset`, and its tuning.
fn contender(preset: &str, name: &str) -> (fovservo_sim::closed_loop::Law, String) {
    let sim = Scenario::load(preset).unwrap().simulation().unwrap();
    let c = contenders(&sim, ClassicalJacobian::Current).unwrap();
    let c = c.into_iter().find(|c| c.law.name() == name).unwrap();
    (c.law, c.tuning)
}

/// The classical gain compare gives its laws on `preset`, read back from the
/// classical contender's tuning ("λ = 5.129 …" is rounded; the law itself
/// carries the exact value).
fn classical_gain(preset: &str) -> f64 {
    let sim = Scenario::load(preset).unwrap().simulation().unwrap();
    let c = contenders(&sim, ClassicalJacobian::Current).unwrap();
    match c[1].law {
        fovservo_sim::closed_loop::Law::ClassicalVelocity(l) => l.gain(),
        fovservo_sim::closed_loop::Law::ClassicalForce { law, .. } => law.gain(),
        _ => panic!("the second contender is the classical law"),
    }
}

#[test]
fn a_scenario_baseline_is_compares_law_at_the_same_gain() {
    for (preset, order) in [("case1-kinematic", 1), ("paper-case1", 2)] {
        let gain = classical_gain(preset);
        for name in ["cbf-qp", "mpc"] {
            let toml = with_controller(
                preset,
                &format!("kind = \"{name}\"\norder = {order}\ngain = {gain:e}\n"),
            );
            let sim = Scenario::from_toml(&toml)
                .and_then(|s| s.simulation())
                .unwrap_or_else(|e| panic!("{preset} {name}: {e}"));
            let (law, tuning) = contender(preset, name);
            assert_eq!(sim.law, law, "{preset} {name}: compare tuned it as {tuning}");
            // It runs, from the preset's first start, to the goal (the
            // second-order MPC's 6 s of 30 Hz solves are left out: seconds
            // in a debug build).
            if name == "mpc" && order == 2 {
                continue;
            }
            let AnyLoop::Chain(lp) = sim.closed_loop() else {
                panic!()
            };
            let r = lp.run(sim.starts[0], &mut ()).unwrap();
            assert_eq!(r.outcome, Outcome::Converged, "{preset} {name}");
        }
    }
}

#[test]
fn baseline_keys_are_checked_and_named() {
    let cases = [
        (
            "kind = \"cbf-qp\"\norder = 2\ngain = 5.0\nalpha = 3.0",
            "controller.alpha",
        ),
        (
            "kind = \"cbf-qp\"\norder = 2\ngain = 5.0\ncbf_rate = -1.0",
            "controller.cbf_rate",
        ),
        (
            "kind = \"cbf-qp\"\norder = 2\ngain = 5.0\nhorizon = 10",
            "controller.horizon",
        ),
        (
            "kind = \"mpc\"\norder = 2\ngain = 5.0\nhorizon = 0",
            "controller.horizon",
        ),
        (
            "kind = \"mpc\"\norder = 2\ngain = 5.0\nhorizon = 61",
            "controller.horizon",
        ),
        (
            "kind = \"mpc\"\norder = 2\ngain = 5.0\ncbf_rate = 1.0",
            "controller.cbf_rate",
        ),
        (
            "kind = \"mpc\"\norder = 2\ngain = 5.0\njacobian = \"goal\"",
            "controller.jacobian",
        ),
        (
            "kind = \"mpc\"\norder = 2\ngain = 5.0\nspeed_limit = 1.0",
            "controller.speed_limit",
        ),
        ("kind = \"mpc\"\norder = 3\ngain = 5.0", "controller.order"),
        (
            "kind = \"nf\"\norder = 2\nalpha = 100.0\ncbf_rate = 1.0",
            "controller.cbf_rate",
        ),
        ("kind = \"lqr\"\norder = 2", "controller.kind"),
    ];
    for (controller, key) in cases {
        let toml = with_controller("paper-case1", controller);
        let e = Scenario::from_toml(&toml)
            .and_then(|s| s.simulation())
            .err()
            .unwrap_or_else(|| panic!("accepted: {controller}"));
        let text = e.to_string();
        assert!(text.starts_with(key), "{controller}: {text}");
    }
    // A first-order baseline refuses the second-order keys.
    let toml = with_controller(
        "case1-kinematic",
        "kind = \"cbf-qp\"\norder = 1\ngain = 5.0\ndamping = 1.0",
    );
    let e = Scenario::from_toml(&toml)
        .and_then(|s| s.simulation())
        .unwrap_err();
    assert!(e.to_string().starts_with("controller.damping"), "{e}");
}
