//! Can the energy argument certify the Panda's rank floor? A search for
//! configurations of low `σ_min(J)` inside the sublevel set the certificate
//! confines a start to (docs/panda.md, "Rank").
//!
//! ```text
//! panda_rank_witness PRESET N SEED SAMPLES
//! ```
//!
//! For each of N starts (drawn as `fovservo simulate` draws them: image
//! space), with `E(0)` its energy at rest, it searches
//! `S = {q : V(q) ≤ E(0)}` (`V` the law's potential, [`PandaServo::certificate`]
//! at zero velocity), which contains every configuration the motion from
//! that start can reach (`V(q(t)) ≤ E(t) ≤ E(0)`). SAMPLES configurations
//! are drawn uniformly in the joint box and kept when in S; the lowest
//! `σ_min(J)` found is then lowered by a random local search that stays in
//! S. A found `σ_min` below the rank floor is a **witness**: a configuration
//! inside the set the argument allows where the feature Jacobian is below
//! the floor, so no certificate that uses only `V(q) ≤ E(0)` and the joint
//! box can exist for that start. A search that finds none proves nothing.
use fovservo::Mechanism;
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::preset::PandaPreset;
use fovservo_sim::arm::servo::{sigma_min, PandaServo};
use fovservo_sim::arm::sim::{random_starts_in, StartSpace};
use fovservo_sim::noise::Gaussian;

fn fail(msg: &str) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(2);
}

/// `V(q)` (the energy at rest), or `None` where it is undefined (out of view, at a limit).
fn potential(servo: &PandaServo, q: &Q7) -> Option<f64> {
    servo.certificate(q, &Q7::zeros()).ok().map(|c| c.energy)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: panda_rank_witness PRESET N SEED SAMPLES";
    let preset = args.get(1).map_or_else(|| fail(usage), String::as_str);
    let num = |i: usize, name: &str| -> u64 {
        args.get(i)
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| fail(&format!("{name} must be a non-negative integer; {usage}")))
    };
    let (n, seed, samples) = (num(2, "N") as usize, num(3, "SEED"), num(4, "SAMPLES") as usize);
    let servo = match PandaPreset::get(preset, 0) {
        Some(Ok(p)) => p.servo,
        Some(Err(e)) => fail(&e.to_string()),
        None => fail(&format!(
            "PRESET is `{preset}`; allowed: panda-stereo, panda-stereo-sampled"
        )),
    };
    let (starts, _) = random_starts_in(&servo, StartSpace::Image, n, seed);
    let (lo, hi) = (servo.limits.lower, servo.limits.upper);
    let mut rng = Gaussian::new(seed ^ 0x5eed);
    let mut witnesses = 0;
    let mut lowest = f64::INFINITY;
    for (k, q0) in starts.iter().enumerate() {
        let Some(e0) = potential(&servo, q0) else {
            fail("a start without a potential")
        };
        let inside = |q: &Q7| potential(&servo, q).is_some_and(|v| v <= e0);
        let mut best = (*q0, sigma_min(&servo.panda.feature_jacobian(*q0)));
        let mut kept = 0usize;
        for _ in 0..samples {
            let q = Q7::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.uniform());
            if inside(&q) {
                kept += 1;
                let s = sigma_min(&servo.panda.feature_jacobian(q));
                if s < best.1 {
                    best = (q, s);
                }
            }
        }
        // Local search from the lowest sample, shrinking the step.
        let mut step = 0.2;
        while step > 1e-4 {
            let mut improved = false;
            for _ in 0..200 {
                let q = best.0 + Q7::from_fn(|_, _| step * rng.normal());
                if inside(&q) {
                    let s = sigma_min(&servo.panda.feature_jacobian(q));
                    if s < best.1 {
                        best = (q, s);
                        improved = true;
                    }
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        let phi = servo
            .pullback
            .value(servo.panda.feature_point(best.0))
            .unwrap_or(f64::NAN);
        let below = best.1 < servo.rank.floor;
        witnesses += usize::from(below);
        lowest = lowest.min(best.1);
        let q: Vec<String> = best.0.iter().map(|v| format!("{v:.4}")).collect();
        println!(
            "start {k}: E(0) = {e0:.3} J (level {:.3}), sigma_min(q0) = {:.4}, {kept} of {samples} samples in S, lowest sigma_min in S {:.5} m/rad{} at q = [{}] (phi {phi:.3})",
            servo.certificate(q0, &Q7::zeros()).map_or(f64::NAN, |c| c.level),
            sigma_min(&servo.panda.feature_jacobian(*q0)),
            best.1,
            if below { " BELOW THE FLOOR" } else { "" },
            q.join(", ")
        );
    }
    println!(
        "{preset}: {witnesses} of {} starts have a configuration in their sublevel set below the rank floor {}; lowest sigma_min found {lowest:.5} m/rad",
        starts.len(),
        servo.rank.floor
    );
}
