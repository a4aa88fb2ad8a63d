//! Sweeps the Panda presets over random starts and prints the summary.
//!
//! ```text
//! cargo run --release -p fovservo-sim --example panda_sweep -- [continuous|sampled] [N] [seed]
//! ```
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
