//! Issue 11 §1 through `fovservo simulate`: the states where the
//! four-sample point-mass shield let a held force carry the point out of the
//! safe set, or braked without a check, now stay in view and in the safe set,
//! and the shield reports the frames it could not certify.

use std::process::Command;

/// `sampled-point-mass` with an exact camera, one start with a velocity.
fn simulate(point: &str, velocity: &str) -> serde_json::Value {
    simulate_with(point, velocity, &[])
}

/// The same with more `--set` overrides.
fn simulate_with(point: &str, velocity: &str, extra: &[&str]) -> serde_json::Value {
    let dir = std::env::temp_dir().join(format!(
        "fovservo-cli-{}-shield-{point}-{}",
        std::process::id(),
        extra.len()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_fovservo"))
        .args([
            "simulate",
            "sampled-point-mass",
            "--set",
            "camera.latency=0",
            "--set",
            "camera.noise=0",
            "--set",
            "camera.quantize=false",
            "--set",
            &format!("start.points=[{point}]"),
            "--set",
            &format!("start.velocity={velocity}"),
            "--set",
            "sim.t_end=0.5",
            "--set",
            "sim.sample_dt=0.001",
            // The law these states were found with: the paper's chain NF,
            // k = 4, unshaped (the preset's law before the affine form).
            "--set",
            "nav.form=\"paper\"",
            "--set",
            "nav.k=4.0",
            "--set",
            "controller.shaping=0.0",
        ])
        .args(extra.iter().flat_map(|e| ["--set", e]))
        .args(["--json", "--no-plots", "--out", "o"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["runs"][0].clone()
}

fn assert_kept(run: &serde_json::Value) {
    let m = &run["metrics"];
    assert_eq!(m["certificate"]["held"], true, "{m}");
    assert_ne!(run["outcome"], "left_fov", "{run}");
    assert!(m["min_one_minus_phi"].as_f64().unwrap() > 0.0, "{m}");
    assert_eq!(m["shield"]["no_safe_command"], 0, "{m}");
}

#[test]
fn beyond_the_collar_between_the_samples() {
    let run = simulate("[1.127268, 9.978074]", "[-4.0891, 3.9390]");
    assert_kept(&run);
    // No held force keeps E below α over the first frame; reported.
    assert_eq!(run["metrics"]["shield"]["energy_not_kept"], 1);
}

#[test]
fn the_unchecked_brake() {
    let run = simulate(
        "[0.10896201470585432, 1.345554974296658]",
        "[1.7467177515268932, -2.2666248407717804]",
    );
    assert_kept(&run);
}

/// Issue 11 §1, third state, with the barrier law, now allowed with a
/// sampled camera behind the shield: 0.1 ms from camera 2's edge at 8.8 m/s,
/// no held force keeps it; the shield says so on the first frame (rather
/// than pass σ = 2⁻⁸, as the four samples did) and the run reports the exit.
#[test]
fn the_barrier_between_the_samples() {
    let run = simulate_with(
        "[0.150564, 1.302533]",
        "[8.8039, 5.0041]",
        &["controller.barrier=true"],
    );
    let m = &run["metrics"];
    assert_eq!(m["certificate"]["held"], true, "{m}");
    assert_eq!(m["shield"]["no_safe_command"], 1, "{m}");
    assert_eq!(run["outcome"], "left_fov", "{run}");
}

/// Start 95 078 of the exact-camera sweep (docs/sampled.md): 7 mm from the
/// depth collar moving out at 4.6 m/s; a checked stop keeps it.
#[test]
fn a_stop_at_the_collar() {
    let run = simulate(
        "[-0.6380240156575594, 9.99295790837592]",
        "[-2.0411098122133717, 4.636095945214841]",
    );
    assert_kept(&run);
}
