//! The Panda's servo as a co-process, for the MuJoCo cross-check
//! (`examples/mujoco/closed_loop.py`).
//!
//! ```text
//! panda_servo setup N SEED     one JSON line: rig, cameras, goal pixels, N random starts (image space)
//! panda_servo reference SEED   the fovservo trajectory of start 0 with exact measurements (JSON lines)
//! panda_servo serve LAW        LAW = nf | classical; then per frame one line on stdin:
//!                              uL vL uR vR  qf1..qf7  q1..q7  qd1..qd7   (or `none q1..q7 qd1..qd7`)
//!                              and one line out: τ1..τ7 sigma used
//! ```
use std::io::{BufRead, Write};

use fovservo::servo::{Pixel, StereoPixels};
use fovservo::Mechanism;
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::servo::{Gains, PandaServo};
use fovservo_sim::arm::sim::{random_starts_in, run, Camera, PredictiveShield, RunSettings, StartSpace};

/// The classical law's gain λ \[1/s · N m\] (the same stiffness scale as α near the goal).
const CLASSICAL_GAIN: f64 = 6.0;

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
    let servo = PandaServo::preset(Gains::sampled()).unwrap_or_else(|e| fail(&e.to_string()));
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
            let r = run(&servo, *q0, Q7::zeros(), &settings).unwrap_or_else(|e| fail(&e.to_string()));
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
            let law = args.get(2).map(String::as_str).unwrap_or("nf");
            if law != "nf" && law != "classical" {
                fail(&format!("LAW is `{law}`; allowed: nf, classical"));
            }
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
                    let v = nums(&words[..4]);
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
                let base = -servo.law.damping() * qd + servo.panda.gravity(q);
                let (tau, sigma, used) = match (pixels, law) {
                    (p, "nf") => {
                        let c = servo.sampled_command(p.as_ref(), &qf, &q, &qd, Some(&shield()));
                        (c.torque, c.sigma, c.used_frame)
                    }
                    (None, _) => (base, 0.0, false),
                    (Some(p), _) => {
                        let cmd = servo.normalise(&p).ok().and_then(|y| {
                            let rig = servo.pullback.rig();
                            let x = rig.triangulate(y).ok()?;
                            let now = x + servo.panda.feature_point(q) - servo.panda.feature_point(qf);
                            let (y_now, dc) = rig.image_and_jacobian(now).ok()?;
                            servo
                                .classical_torque_at_image(CLASSICAL_GAIN, y_now, dc, &q, &qd)
                                .ok()
                        });
                        match cmd {
                            Some(t) => (t, 1.0, true),
                            None => (base, 0.0, false),
                        }
                    }
                };
                let mut s: Vec<String> = tau.iter().map(|v| format!("{v:.17e}")).collect();
                s.push(format!("{sigma}"));
                s.push(format!("{}", used as u8));
                if writeln!(out, "{}", s.join(" "))
                    .and_then(|_| out.flush())
                    .is_err()
                {
                    break;
                }
            }
        }
        _ => fail("usage: panda_servo setup N SEED | reference SEED | serve nf|classical"),
    }
}
