//! Sweeps the Panda presets over random starts and prints the summary.
//!
//! ```text
//! cargo run --release -p fovservo-sim --example panda_sweep -- [continuous|sampled] [N] [seed]
//! ```
use fovservo::Mechanism;
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::preset::{start_configuration, PandaSpace};
use fovservo_sim::arm::servo::{Gains, PandaServo};
use fovservo_sim::arm::sim::{run, sweep, RunSettings, StartSpace};
use fovservo_sim::sweep::{Space, SweepSpace};

/// `SPACE=task`: the NF law on marker starts uniform in the task-space safe
/// set (as `fovservo compare`'s default draw, with this example's own
/// random numbers): outcomes, median time to goal, median path ratio
/// (the marker's path length over the straight distance to the goal).
fn task_space(servo: &PandaServo, n: usize, seed: u64, settings: &RunSettings) {
    let space = PandaSpace(servo);
    let (lo, hi) = space.bounds(Space::Task);
    let mut rng = fovservo_sim::noise::Gaussian::new(seed);
    let goal = servo.panda.feature_point(servo.rest);
    let (mut times, mut ratios, mut counts) = (Vec::new(), Vec::new(), std::collections::BTreeMap::new());
    let mut drawn = 0;
    while drawn < n {
        let p = lo
            + (hi - lo).component_mul(&fovservo::stereo::Vec3::new(
                rng.uniform(),
                rng.uniform(),
                rng.uniform(),
            ));
        let Some(x) = space.start_at(Space::Task, p) else {
            continue;
        };
        let Ok(q0) = start_configuration(servo, x) else {
            continue;
        };
        drawn += 1;
        let r = run(servo, q0, Q7::zeros(), settings).expect("the start is accepted");
        *counts.entry(r.outcome.name()).or_insert(0) += 1;
        if r.outcome.name() == "converged" {
            times.push(r.time_to_goal);
        }
        ratios.push(r.path_length / (x - goal).norm());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    println!(
        "task space, {n} starts, seed {seed}: {counts:?}; median time to goal (converged) {:.3} s; median path ratio {:.3}",
        median(&mut times),
        median(&mut ratios)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(String::as_str).unwrap_or("continuous");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(50);
    let seed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut gains = if mode == "sampled" {
        Gains::sampled()
    } else {
        Gains::default()
    };
    let env = |k: &str, d: f64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    gains.alpha = env("ALPHA", gains.alpha);
    gains.damping = env("DAMPING", gains.damping);
    gains.posture = env("POSTURE", gains.posture);
    gains.barrier = env("BARRIER", if gains.barrier { 1.0 } else { 0.0 }) > 0.5;
    gains.posture_task = env("POSTURE_TASK", gains.posture_task);
    gains.shaping = env("SHAPING", gains.shaping);
    let servo = match PandaServo::preset(gains) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    println!("rest posture q* = {:?}", servo.rest.as_slice());
    let settings = if mode == "sampled" {
        RunSettings::sampled(seed)
    } else {
        RunSettings::continuous()
    };
    if std::env::var("SPACE").is_ok_and(|v| v == "task") {
        task_space(&servo, n, seed, &settings);
        return;
    }
    let space = if std::env::var("SPACE").is_ok_and(|v| v == "joints") {
        StartSpace::Joints
    } else {
        StartSpace::Image
    };
    let mut settings = settings;
    settings.t_end = env("TEND", settings.t_end);
    if let Some(only) = std::env::var("ONLY").ok().and_then(|v| v.parse::<usize>().ok()) {
        // One start of the sweep, with its trace at the frame times.
        let (starts, _) = fovservo_sim::arm::sim::random_starts_in(&servo, space, n, seed);
        let mut s = settings;
        s.trace_dt = 1.0 / 30.0;
        if let fovservo_sim::arm::sim::Camera::Sampled { seed: ref mut sd, .. } = s.camera {
            *sd = sd.wrapping_add(only as u64);
        }
        let q0 = starts[only];
        let r = fovservo_sim::arm::sim::run(&servo, q0, Q7::zeros(), &s).expect("the start is accepted");
        for row in &r.trace {
            println!(
                "t {:.3} margin {:.1} px q {:?} |q_dot| {:.3}",
                row.t,
                servo.fov_margin_px(&row.pixels),
                row.q.as_slice(),
                row.q_dot.norm()
            );
        }
        println!(
            "{:?} unshielded {} stops {}",
            r.outcome, r.unshielded_frames, r.stops
        );
        return;
    }
    let (s, runs) = sweep(&servo, space, n, seed, &settings);
    println!("{s:#?}");
    for (i, r) in runs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.outcome.name() != "converged")
        .take(10)
    {
        println!(
            "run {i}: {:?} t_goal {:.2} final {:.2} px margin {:.1} px",
            r.outcome, r.time_to_goal, r.final_pixel_error, r.min_fov_margin_px
        );
    }
}
