//! The Panda's servo as a co-process, for the MuJoCo cross-check
//! (`examples/mujoco/closed_loop.py`).
//!
//! ```text
//! panda_servo setup N SEED     one JSON line: rig, cameras, goal pixels, N random starts (image space)
//! panda_servo reference SEED [LAW]   the fovservo trajectory of start 0 with exact measurements (JSON lines)
//! panda_servo serve LAW        LAW = nf | classical | cbf-qp; then per frame one line on stdin:
//!                              uL vL uR vR  qf1..qf7  q1..q7  qd1..qd7   (or `none q1..q7 qd1..qd7`)
//!                              and one line out: τ1..τ7 sigma used failed_solve
//! ```
//!
//! Every law is the one `fovservo compare panda-stereo-sampled` runs
//! ([`PandaPreset::contenders`]: the NF law with the predictive shield, the
//! classical and CBF-QP laws tuned to the NF's slowest local frequency at the
//! goal, without a shield), through the same per-frame command
//! ([`PandaServo::sampled_command_with`]).
use std::io::{BufRead, Write};

use fovservo::servo::{Pixel, StereoPixels};
use fovservo::Mechanism;
use fovservo_sim::arm::law::JointLaw;
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::preset::PandaPreset;
use fovservo_sim::arm::servo::PandaServo;
use fovservo_sim::arm::sim::{random_starts_in, run_with, Camera, PredictiveShield, RunSettings, StartSpace};

/// The co-process's name of each law, in the order of [`PandaPreset::contenders`].
const LAWS: [&str; 3] = ["nf", "classical", "cbf-qp"];

/// The `panda-stereo-sampled` preset's law named `name` (one of [`LAWS`]).
fn law(preset: &PandaPreset, name: &str) -> Box<dyn JointLaw> {
    let Some(i) = LAWS.iter().position(|l| *l == name) else {
        fail(&format!("LAW is `{name}`; allowed: {}", LAWS.join(", ")))
    };
    let mut laws = preset.contenders().unwrap_or_else(|e| fail(&e.to_string()));
    laws.swap_remove(i)
}

fn fail(msg: &str) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(2);
}

fn list(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.17e}")).collect();
    format!("[{}]", parts.join(","))
}

fn shield() -> PredictiveShield {
    PredictiveShield::preset()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let preset = match PandaPreset::get("panda-stereo-sampled", 0) {
        Some(Ok(p)) => p,
        Some(Err(e)) => fail(&e.to_string()),
        None => fail("no preset panda-stereo-sampled"),
    };
    let servo: PandaServo = preset.servo;
    let arg = |i: usize, name: &str| -> u64 {
        args.get(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| fail(&format!("{name} must be a non-negative integer")))
    };
    match args.get(1).map(String::as_str) {
        Some("setup") => {
            let (n, seed) = (arg(2, "N") as usize, arg(3, "SEED"));
            let (starts, refused) = random_starts_in(&servo, StartSpace::Image, n, seed);
            let rig = servo.pullback.rig();
            let to_world = |x: [f64; 3]| rig.to_world(fovservo::stereo::Vec3::from(x));
            let (left, _) = servo.calibration.intrinsics();
            let goal = servo
                .pixels(servo.panda.feature_point(servo.rest))
                .unwrap_or_default();
            let r1 = to_world([1.0, 0.0, 0.0]) - to_world([0.0, 0.0, 0.0]);
            let r2 = to_world([0.0, 1.0, 0.0]) - to_world([0.0, 0.0, 0.0]);
            let r3 = to_world([0.0, 0.0, 1.0]) - to_world([0.0, 0.0, 0.0]);
            let b = rig.baseline();
            let starts: Vec<String> = starts.iter().map(|q| list(q.as_slice())).collect();
            println!(
                "{{\"right_camera\":{},\"left_camera\":{},\"rig_axes\":[{},{},{}],\"focal\":{},\"width\":{},\"height\":{},\"goal_pixels\":[{},{},{},{}],\"rest\":{},\"marker_link7\":{},\"refused_draws\":{},\"starts\":[{}]}}",
                list(to_world([b / 2.0, 0.0, 0.0]).as_slice()),
                list(to_world([-b / 2.0, 0.0, 0.0]).as_slice()),
                list(r1.as_slice()),
                list(r2.as_slice()),
                list(r3.as_slice()),
                left.columns.focal,
                left.columns.width,
                left.rows.width,
                goal.left.u,
                goal.left.v,
                goal.right.u,
                goal.right.v,
                list(servo.rest.as_slice()),
                list(servo.panda.marker.as_slice()),
                refused,
                starts.join(",")
            );
        }
        Some("reference") => {
            let seed = arg(2, "SEED");
            let joint_law = law(&preset, args.get(3).map_or("nf", String::as_str));
            let (starts, _) = random_starts_in(&servo, StartSpace::Image, 1, seed);
            let Some(q0) = starts.first() else {
                fail("no start found")
            };
            let settings = RunSettings {
                t_end: 10.0,
                goal_tolerance_px: 2.0,
                camera: Camera::Sampled {
                    rate: 30.0,
                    latency: 1,
                    noise_px: 0.0,
                    seed: 0,
                    shield: shield(),
                },
                trace_dt: 1.0 / 30.0,
            };
            let r = run_with(&servo, joint_law.as_ref(), *q0, Q7::zeros(), &settings)
                .unwrap_or_else(|e| fail(&e.to_string()));
            for row in &r.trace {
                println!(
                    "{{\"t\":{},\"q\":{},\"q_dot\":{}}}",
                    row.t,
                    list(row.q.as_slice()),
                    list(row.q_dot.as_slice())
                );
            }
        }
        Some("serve") => {
            let joint_law = law(&preset, args.get(2).map_or("nf", String::as_str));
            let shield = joint_law.shielded().then(shield);
            let stdin = std::io::stdin();
            let mut out = std::io::stdout().lock();
            for line in stdin.lock().lines() {
                let Ok(line) = line else { break };
                let words: Vec<&str> = line.split_whitespace().collect();
                if words.is_empty() {
                    continue;
                }
                let nums = |w: &[&str]| -> Vec<f64> { w.iter().filter_map(|s| s.parse().ok()).collect() };
                let (pixels, rest) = if words[0] == "none" {
                    (None, nums(&words[1..]))
                } else {
                    let v = nums(&words[..4.min(words.len())]);
                    if v.len() != 4 {
                        fail("a frame line starts with 4 pixel numbers or `none`");
                    }
                    (
                        Some(StereoPixels {
                            left: Pixel { u: v[0], v: v[1] },
                            right: Pixel { u: v[2], v: v[3] },
                        }),
                        nums(&words[4..]),
                    )
                };
                let need = if pixels.is_some() { 21 } else { 14 };
                if rest.len() != need {
                    fail(&format!(
                        "a frame line needs {need} joint numbers after the pixels, got {}",
                        rest.len()
                    ));
                }
                let off = if pixels.is_some() { 7 } else { 0 };
                let qf = Q7::from_column_slice(&rest[..7]);
                let q = Q7::from_column_slice(&rest[off..off + 7]);
                let qd = Q7::from_column_slice(&rest[off + 7..off + 14]);
                let (c, failed) = servo.sampled_command_with(
                    joint_law.as_ref(),
                    pixels.as_ref(),
                    &qf,
                    &q,
                    &qd,
                    shield.as_ref(),
                );
                let (tau, sigma, used) = (c.torque, c.sigma, c.used_frame);
                let mut s: Vec<String> = tau.iter().map(|v| format!("{v:.17e}")).collect();
                s.push(format!("{sigma}"));
                s.push(format!("{}", used as u8));
                s.push(format!("{}", failed as u8));
                if writeln!(out, "{}", s.join(" "))
                    .and_then(|_| out.flush())
                    .is_err()
                {
                    break;
                }
            }
        }
        _ => fail(
            "usage: panda_servo setup N SEED | reference SEED [LAW] | serve LAW (LAW: nf, classical, cbf-qp)",
        ),
    }
}
