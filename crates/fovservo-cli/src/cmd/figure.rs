//! `fovservo figure 1|2`: the paper's Figures 1 and 2, redrawn.
//!
//! Figure 1 is Case 1 (parallel axes), Figure 2 Case 2 (orthogonal axes):
//! both FOVs and the visible set in task space, the image space with `J`,
//! the safe set and its collar, with NF level sets and gradient-flow
//! trajectories (`ẋ = −∇φ`, the first-order system of §4.3) from a ring of
//! starts.

use std::path::PathBuf;
use std::process::ExitCode;

use fovservo::{NavigationFunction, Vec2};
use fovservo_sim::Model;

use crate::cmd::simulate::{draw, interrupted_or, load_with_overrides, run_all};
use crate::output::{fail, finish, signals, OutDir, EXIT_INVALID};

/// Arguments of `fovservo figure`.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  fovservo figure 1\n  fovservo figure 2 --out fig2")]
pub struct Args {
    /// 1 (Case 1, parallel axes) or 2 (Case 2, orthogonal axes).
    #[arg(value_parser = clap::value_parser!(u8).range(1..=2))]
    number: u8,
    /// Output folder [default: fovservo-out/figure-N].
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Starts spread over the safe image set: a ring around the goal at 80% of
/// the way to the boundary, triangulated.
fn ring_of_starts(model: &Model, n: usize) -> Vec<Vec2> {
    let (goal, inside): (Vec2, Box<dyn Fn(Vec2) -> f64>) = match model {
        Model::ParallelChain(p) => {
            let nf = *p.image_nf();
            (nf.goal(), Box::new(move |y| nf.boundary_distance(&y)))
        }
        Model::RigBox(p) => {
            let nf = *p.image_nf();
            (nf.goal(), Box::new(move |y| nf.boundary_distance(&y)))
        }
        Model::ImageChain(_) => return Vec::new(),
    };
    let Some(rig) = model.rig() else { return Vec::new() };
    (0..n)
        .filter_map(|i| {
            let a = 2.0 * std::f64::consts::PI * (i as f64 + 0.5) / n as f64;
            let d = Vec2::new(a.cos(), a.sin());
            // Walk out to the boundary, then take 80% of the way.
            let (mut lo, mut hi) = (0.0, 2.0);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if inside(goal + d * mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            rig.triangulate(goal + d * (0.8 * lo)).ok()
        })
        .collect()
}

/// Runs `fovservo figure`.
pub fn run(args: Args) -> ExitCode {
    let preset = if args.number == 1 {
        "paper-case1"
    } else {
        "paper-case2"
    };
    let base = match load_with_overrides(preset, &[]) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let starts = ring_of_starts(&base.model, 10);
    let points = format!(
        "start.points=[{}]",
        starts
            .iter()
            .map(|p| format!("[{:?}, {:?}]", p[0], p[1]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let sets: Vec<String> = vec![
        format!("name=\"Figure {}\"", args.number),
        "plant.kind=\"kinematic\"".into(),
        "plant.mass=".into(),
        "controller.order=1".into(),
        "controller.alpha=".into(),
        "controller.damping=".into(),
        "controller.shaping=".into(),
        "controller.gain=1.0".into(),
        "controller.metric=\"identity\"".into(),
        "start.velocity=".into(),
        points,
        // Case 1's flows cross a plateau near the depth collar (φ within 1e-5
        // of 1, |∇φ| ≈ 1e-4) and need hundreds of seconds.
        format!("sim.t_end={}", if args.number == 1 { 1000.0 } else { 60.0 }),
    ];
    let scenario = match load_with_overrides(preset, &sets) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let sim = match scenario.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let dir = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("fovservo-out/figure-{}", args.number)));
    let out = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    signals::stop_on_interrupt();
    let runs = match run_all(&sim, false) {
        Ok(r) => r,
        Err(e) => return interrupted_or(e),
    };
    let written = match draw(out.path(), &scenario, &sim, &runs).and_then(|w| out.commit(&w)) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    let mut text = format!(
        "Figure {}: {} with the NF's level sets and {} gradient-flow trajectories (ẋ = −∇φ).\nwrote:\n",
        args.number,
        if args.number == 1 {
            "Case 1, parallel optical axes"
        } else {
            "Case 2, orthogonal optical axes"
        },
        runs.len()
    );
    for w in &written {
        text.push_str(&format!("  {}\n", w.display()));
    }
    finish(&text, ExitCode::SUCCESS)
}
