//! Results: `trace.csv`, `summary.json` (written through
//! [`crate::output::OutDir`]), and the summary table.

use std::fmt::Write as _;

use fovservo::Vec2;
use fovservo_sim::closed_loop::{Metrics, RunResult, Sample};
use fovservo_sim::{Scenario, Simulation};
use serde_json::{json, Value};

/// One simulated start: its label, result and trace (`N`: 2 for a planar
/// rig, 3 for the stereo pair).
pub struct Run<const N: usize = 2> {
    /// Controller name (`nf-second-order`, …).
    pub controller: String,
    /// Index of the start within its controller.
    pub start: usize,
    /// The result.
    pub result: RunResult<N>,
    /// The trace on the `sample_dt` grid (what `trace.csv` holds).
    pub trace: Vec<Sample<N>>,
    /// Dense samples for plots (the integrator's steps, see
    /// `fovservo_sim::closed_loop::Observer::dense`); empty: plots use
    /// `trace`.
    pub dense: Vec<Sample<N>>,
}

fn v2(v: Vec2) -> Value {
    json!([finite(v[0]), finite(v[1])])
}

fn finite(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// CSV text of `header` and `records`, written by the `csv` crate (a
/// field that needs quoting is quoted).
pub fn csv_text(header: &[&str], records: impl IntoIterator<Item = Vec<String>>) -> String {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(header);
    for r in records {
        let _ = w.write_record(&r);
    }
    String::from_utf8_lossy(&w.into_inner().unwrap_or_default()).into_owned()
}

/// The CSV trace of all runs.
pub fn trace_csv(runs: &[Run]) -> String {
    let header = [
        "run",
        "controller",
        "t",
        "x1",
        "x2",
        "v1",
        "v2",
        "y1",
        "y2",
        "phi",
        "margin",
        "u1",
        "u2",
        "energy",
        "q1",
        "q2",
    ];
    let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    let records = runs.iter().enumerate().flat_map(|(i, r)| {
        r.trace.iter().map(move |p| {
            vec![
                i.to_string(),
                r.controller.clone(),
                p.t.to_string(),
                p.x[0].to_string(),
                p.x[1].to_string(),
                p.v[0].to_string(),
                p.v[1].to_string(),
                p.y[0].to_string(),
                p.y[1].to_string(),
                opt(p.phi),
                p.margin.to_string(),
                p.command[0].to_string(),
                p.command[1].to_string(),
                opt(p.energy),
                p.q[0].to_string(),
                p.q[1].to_string(),
            ]
        })
    });
    csv_text(&header, records)
}

fn metrics_json(m: &Metrics, focal_px: Option<f64>) -> Value {
    let names = ["y1_min", "y1_max", "y2_min", "y2_max"];
    let mut margins = serde_json::Map::new();
    let mut margins_px = serde_json::Map::new();
    for (n, v) in names.iter().zip(m.min_margins) {
        margins.insert(n.to_string(), finite(v));
        margins_px.insert(n.to_string(), focal_px.map_or(Value::Null, |f| finite(v * f)));
    }
    json!({
        "time_to_converge": m.time_to_converge,
        "min_fov_margin": margins,
        "min_fov_margin_px": margins_px,
        "min_one_minus_phi": m.min_one_minus_phi.and_then(|v| v.is_finite().then_some(v)),
        "path_length": finite(m.path_length),
        "path_ratio": finite(m.path_ratio),
        "peak_speed": finite(m.peak_speed),
        "peak_command": finite(m.peak_command),
        "certificate": m.certificate.map(|c| json!({
            "held": c.holds(), "energy": c.energy, "level": c.level, "margin": c.margin(), "phi": c.phi
        })),
        "max_energy_rise": m.max_energy_rise,
        "dropped_frames": m.dropped_frames,
        "shield": m.shield.map(|s| json!({
            "frames": s.frames, "scaled": s.scaled, "min_factor": s.min_factor, "mean_factor": s.mean_factor,
                "energy_not_kept": s.energy_not_kept, "no_safe_command": s.no_safe_command,
                "first_no_safe_command": s.first_no_safe_command
        })),
        "steps": m.steps,
    })
}

/// One run as a JSON object (the `runs` entries of `summary.json`).
pub fn run_json(run: &Run, sim: &Simulation) -> Value {
    let r = &run.result;
    let start = sim.starts[run.start];
    let goal_image = sim.goal_image();
    json!({
        "controller": run.controller,
        "start": { "point": v2(start.point), "velocity": v2(start.velocity) },
        "outcome": r.outcome.as_str(),
        "failure": r.failure.map(|f| json!({ "kind": f.kind().as_str(), "t": f.t(), "message": f.to_string() })),
        "exit": r.exit.map(|e| json!({ "t": e.t, "x": v2(e.x), "y": v2(e.y), "limit": e.limit.name() })),
        "final": {
            "t": r.last.t, "x": v2(r.last.x), "v": v2(r.last.v), "y": v2(r.last.y),
            "phi": r.last.phi.map(finite),
        },
        "final_image_error": finite((r.last.y - goal_image).norm()),
        "final_task_error": finite((r.last.x - r.goal_point).norm()),
        "goal_point": v2(r.goal_point),
        "metrics": metrics_json(&r.metrics, sim.camera.intrinsics.map(|k| k.focal)),
    })
}

/// `summary.json`.
pub fn summary_json(scenario: &Scenario, sim: &Simulation, runs: &[Run]) -> Value {
    json!({
        "fovservo": env!("CARGO_PKG_VERSION"),
        "scenario": serde_json::to_value(&scenario.file).unwrap_or(Value::Null),
        "runs": runs.iter().map(|r| run_json(r, sim)).collect::<Vec<_>>(),
    })
}

/// The summary table printed after a run, with what each column means.
pub fn table(runs: &[Run], sim: &Simulation) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<20} {:>5} {:<14} {:>9} {:>11} {:>10} {:>11}",
        "controller", "start", "outcome", "time [s]", "min margin", "path ratio", "final error"
    );
    let goal = sim.goal_image();
    for r in runs {
        let m = &r.result.metrics;
        let margin = m.min_margins.iter().copied().fold(f64::INFINITY, f64::min);
        // A located crossing has margin ±1e-12: print it as 0.
        let margin = if margin.abs() < 1e-9 { 0.0 } else { margin };
        // One time a run: when it converged, left the view, or stopped.
        let t = match (r.result.outcome, m.time_to_converge) {
            (fovservo_sim::closed_loop::Outcome::Converged, Some(t)) => t,
            _ => r.result.last.t,
        };
        let _ = writeln!(
            s,
            "{:<20} {:>5} {:<14} {:>9.3} {:>11.4} {:>10.3} {:>11}",
            r.controller,
            r.start,
            r.result.outcome.as_str(),
            t,
            margin,
            m.path_ratio,
            crate::human::sci((r.result.last.y - goal).norm(), 2)
        );
    }
    for r in runs {
        if let Some(f) = r.result.failure {
            let _ = writeln!(s, "start {} ({}): {f}", r.start, r.controller);
        }
    }
    let _ = write!(
        s,
        "\ntime: when the run converged (image error within {} and, for a second-order plant, at rest),\n\
      left the view (the crossing, located exactly), or was stopped at sim.t_end = {} s\n\
      (outcome time_limit: still on its way), or where the integrator could not go on\n\
      (outcome integration_failed).\n\
min margin: the image's smallest distance to a field-of-view limit over the run, in normalised\n\
      image units (pixels / focal length; 0 = on the edge).\n\
path ratio: length of the path / straight distance between its ends, start and where the run ended (1 = a straight line).\n\
final error: ‖y − y*‖ at the end, normalised image units.\n",
        crate::human::sci(sim.settings.goal_tolerance, 1),
        crate::human::num(sim.settings.t_end),
    );
    s
}
