//! Sweeps the Panda presets over random starts and prints the summary.
//!
//! ```text
//! cargo run --release -p fovservo-sim --example panda_sweep -- [continuous|sampled] [N] [seed]
//! ```
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::servo::{Gains, PandaServo};
use fovservo_sim::arm::sim::{sweep, RunSettings, StartSpace};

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
