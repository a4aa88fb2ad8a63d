//! `fovservo sweep panda-stereo` and `panda-stereo-sampled`: the 7-DOF
//! Panda in the eye-to-hand stereo rig (crates/fovservo-sim/src/arm/).
//!
//! The arm's joint space is not the task space, so these presets are not
//! TOML scenarios of the square scenario loop; they have their own sweep
//! (`fovservo_sim::arm::sim::sweep`) and write `summary.json` and
//! `starts.csv` to the output folder.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use fovservo_sim::arm::servo::{Gains, PandaServo};
use fovservo_sim::arm::sim::{sweep, RunSettings, StartSpace};
use fovservo_sim::sweep::{parse_layout, Layout};
use serde_json::json;

use crate::output::{fail, finish, OutDir, EXIT_INVALID};

/// The Panda presets' names.
pub const PRESETS: [&str; 2] = ["panda-stereo", "panda-stereo-sampled"];

/// Whether `name` is a Panda preset.
pub fn is_preset(name: &str) -> bool {
    PRESETS.contains(&name)
}

/// One line per Panda preset for `fovservo scenarios`.
pub const DESCRIPTIONS: [(&str, &str); 2] = [
    (
        "panda-stereo",
        "7-DOF Panda, eye-to-hand stereo pair, continuous exact camera (fovservo sweep only)",
    ),
    (
        "panda-stereo-sampled",
        "the same at 30 Hz, one frame late, 0.5 px noise, predictive shield (fovservo sweep only)",
    ),
];

/// The error for a Panda preset given to a command other than `sweep`.
pub fn not_a_scenario(name: &str) -> String {
    format!(
        "{name} is a Panda preset: its joint space (7 joints for a 3-D marker) is not the square scenario \
         loop's, so it has no TOML and runs only under `fovservo sweep {name} --starts random:N` (docs/panda.md)"
    )
}

/// Runs the sweep of a Panda preset.
pub fn run_sweep(args: &crate::cmd::sweep::Args) -> ExitCode {
    let n = match parse_layout(&args.start.starts) {
        Ok(Layout::Random(n)) => n,
        Ok(_) => {
            return fail(
                format!(
                    "--starts {} is not available for {}: the Panda presets take random:N only",
                    args.start.starts, args.scenario
                ),
                EXIT_INVALID,
            )
        }
        Err(e) => return fail(e, EXIT_INVALID),
    };
    if !args.set.is_empty() || args.shard.is_some() || args.start.max_speed != 0.0 {
        return fail(
            format!(
                "{} takes no --set, --shard or --max-speed (its starts are at rest)",
                args.scenario
            ),
            EXIT_INVALID,
        );
    }
    // `--space task` (the default of other scenarios) and `image` draw the
    // same here: the marker's image uniform in the safe prism, the arm at
    // its inverse kinematics nearest the ready posture.
    let space = StartSpace::Image;
    let sampled = args.scenario == "panda-stereo-sampled";
    let gains = if sampled {
        Gains::sampled()
    } else {
        Gains::default()
    };
    let servo = match PandaServo::preset(gains) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let settings = if sampled {
        RunSettings::sampled(args.start.seed)
    } else {
        RunSettings::continuous()
    };
    let (s, runs) = sweep(&servo, space, n, args.start.seed, &settings);
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("fovservo-out").join(format!("{}-sweep", args.scenario)));
    let outdir = match OutDir::create(&dir) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let mut csv = String::from(
        "index,outcome,time_to_goal,min_fov_margin_px,final_pixel_error_px,min_sigma,min_limit_distance,energy_rise,certificate_room,unshielded_frames,shield_stops\n",
    );
    for (i, r) in runs.iter().enumerate() {
        let _ = writeln!(
            csv,
            "{i},{},{},{},{},{},{},{},{},{},{}",
            r.outcome.name(),
            r.time_to_goal,
            r.min_fov_margin_px,
            r.final_pixel_error,
            r.min_sigma,
            r.min_limit_distance,
            r.energy_rise,
            r.certificate_room,
            r.unshielded_frames,
            r.stops
        );
    }
    let converged_share = if s.runs > 0 {
        s.converged as f64 / s.runs as f64
    } else {
        0.0
    };
    let summary = json!({
        "scenario": args.scenario,
        "seed": args.start.seed,
        "runs": s.runs,
        "converged": s.converged,
        "converged_share": converged_share,
        "fov_exits": s.fov_exits,
        "timeouts": s.timeouts,
        "failed": s.failed,
        "refused_draws": s.refused_draws,
        "min_fov_margin_px": s.min_fov_margin_px,
        "median_time_to_goal_s": s.median_time_to_goal,
        "max_final_error_px_converged": s.max_final_error_px,
        "min_sigma_min_of_feature_jacobian": s.min_sigma,
        "min_joint_limit_distance_rad": s.min_limit_distance,
        "max_energy_rise": s.max_energy_rise,
        "peak_torque_nm": s.peak_torque.as_slice(),
        "runs_with_unshielded_frames": s.runs_with_unshielded_frames,
        "unshielded_frames": s.unshielded_frames,
        "shield_stops": s.stops,
        "rest_posture": servo.rest.as_slice(),
    });
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    let mut written = Vec::new();
    for (name, bytes) in [("summary.json", text.as_bytes()), ("starts.csv", csv.as_bytes())] {
        match outdir.write(name, bytes) {
            Ok(p) => written.push(p),
            Err(e) => return fail(e, 1),
        }
    }
    if let Err(e) = outdir.commit(&written) {
        return fail(e, 1);
    }
    let report = if args.json {
        text
    } else if args.quiet {
        String::new()
    } else {
        format!(
            "{}: {} runs, {} converged ({:.1} %), {} FOV exits, {} timeouts; min FOV margin {:.2} px; median time to goal {:.2} s; written to {}",
            args.scenario,
            s.runs,
            s.converged,
            100.0 * converged_share,
            s.fov_exits,
            s.timeouts,
            s.min_fov_margin_px,
            s.median_time_to_goal,
            dir.display()
        )
    };
    finish(&report, ExitCode::SUCCESS)
}
