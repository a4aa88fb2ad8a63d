//! Results: `trace.csv`, `summary.json` (written through
//! [`crate::output::OutDir`]), and the summary table.

use std::fmt::Write as _;

use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::{NavigationFunction, Rig, RigKind, Vec2, VecN};
use fovservo_sim::closed_loop::{CameraModel, Metrics, RunResult, Sample, Start};
use fovservo_sim::scenario::{ScenarioFile, ScenarioOf};
use fovservo_sim::{Model, Simulation};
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

fn vn<const N: usize>(v: VecN<N>) -> Value {
    Value::Array(v.iter().map(|x| finite(*x)).collect())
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
pub fn csv_text<S: AsRef<str>>(header: &[S], records: impl IntoIterator<Item = Vec<String>>) -> String {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    // Writing to memory cannot fail.
    let _ = w.write_record(header.iter().map(AsRef::as_ref));
    for r in records {
        let _ = w.write_record(&r);
    }
    String::from_utf8_lossy(&w.into_inner().unwrap_or_default()).into_owned()
}

/// The columns of `trace.csv` for `N` coordinates:
/// `run,controller,start,t,x1..xN,v1..vN,y1..yN,phi,margin,u1..uN,energy,q1..qN`.
pub fn trace_columns<const N: usize>() -> Vec<String> {
    let axes = |name: &'static str| (1..=N).map(move |k| format!("{name}{k}"));
    ["run", "controller", "start", "t"]
        .into_iter()
        .map(String::from)
        .chain(axes("x"))
        .chain(axes("v"))
        .chain(axes("y"))
        .chain(["phi".to_string(), "margin".to_string()])
        .chain(axes("u"))
        .chain(["energy".to_string()])
        .chain(axes("q"))
        .collect()
}

/// The CSV trace of all runs, on either rig (`N`: 2 planar, 3 the stereo
/// pair): `run` numbers the runs of the file from 0, `start` is the run's
/// start within its controller's starts; columns as [`trace_columns`].
pub fn trace_csv<const N: usize>(runs: &[Run<N>]) -> String {
    let opt = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    let records = runs.iter().enumerate().flat_map(|(i, r)| {
        r.trace.iter().map(move |p| {
            let mut row = vec![
                i.to_string(),
                r.controller.clone(),
                r.start.to_string(),
                p.t.to_string(),
            ];
            for v in [p.x, p.v, p.y] {
                row.extend(v.iter().map(f64::to_string));
            }
            row.push(opt(p.phi));
            row.push(p.margin.to_string());
            row.extend(p.command.iter().map(f64::to_string));
            row.push(opt(p.energy));
            row.extend(p.q.iter().map(f64::to_string));
            row
        })
    });
    csv_text(&trace_columns::<N>(), records)
}

/// What `summary.json` says of a rig, alike for every rig (`N` image
/// coordinates `y1..yN`).
pub trait RigInfo<const N: usize> {
    /// The kind, as `[rig] kind` names it (`parallel`, `orthogonal`,
    /// `general`, `stereo`).
    fn kind(&self) -> &'static str;
    /// The baseline δ \[m\], when the rig has one.
    fn baseline(&self) -> Option<f64>;
    /// `[min, max]` of each normalised image coordinate `y1..yN`.
    fn image_limits(&self) -> [[f64; 2]; N];
    /// The goal image y*.
    fn goal_image(&self) -> VecN<N>;
    /// The goal point x*.
    fn goal_point(&self) -> VecN<N>;
}

const NO_LIMITS: [f64; 2] = [f64::NAN, f64::NAN];

impl RigInfo<2> for Model {
    fn kind(&self) -> &'static str {
        match self.rig().map(Rig::kind) {
            Some(RigKind::Parallel { .. }) => "parallel",
            Some(RigKind::Orthogonal { .. }) => "orthogonal",
            Some(RigKind::General) => "general",
            None => "none",
        }
    }
    fn baseline(&self) -> Option<f64> {
        match self.rig().map(Rig::kind) {
            Some(RigKind::Parallel { baseline } | RigKind::Orthogonal { baseline }) => Some(baseline),
            _ => None,
        }
    }
    fn image_limits(&self) -> [[f64; 2]; 2] {
        self.rig()
            .map_or([NO_LIMITS; 2], |r| r.fovs().map(|f| [f.min(), f.max()]))
    }
    fn goal_image(&self) -> Vec2 {
        Model::goal_image(self).unwrap_or(Vec2::new(f64::NAN, f64::NAN))
    }
    fn goal_point(&self) -> Vec2 {
        Model::goal_point(self).unwrap_or(Vec2::new(f64::NAN, f64::NAN))
    }
}

impl RigInfo<3> for StereoPullback {
    fn kind(&self) -> &'static str {
        "stereo"
    }
    fn baseline(&self) -> Option<f64> {
        Some(self.rig().baseline())
    }
    fn image_limits(&self) -> [[f64; 2]; 3] {
        let (c, r) = (self.rig().columns(), self.rig().rows());
        [[c.min(), c.max()], [c.min(), c.max()], [r.min(), r.max()]]
    }
    fn goal_image(&self) -> Vec3 {
        self.image_nf().goal()
    }
    fn goal_point(&self) -> Vec3 {
        StereoPullback::goal_point(self)
    }
}

/// What `summary.json` says besides the runs, for a rig with `N` image
/// coordinates.
pub struct Header<'a, const N: usize> {
    /// The scenario's name.
    pub name: String,
    /// The scenario file, when there is one (the Panda presets are built in
    /// code).
    pub file: Option<&'a ScenarioFile>,
    /// The rig.
    pub rig: &'a dyn RigInfo<N>,
    /// The starts the runs' `start` indices refer to.
    pub starts: &'a [Start<N>],
    /// The camera, for the margins in pixels (`None`: no pixels).
    pub camera: Option<&'a CameraModel>,
}

impl<'a, const N: usize> Header<'a, N> {
    /// The header of a simulation of `scenario`.
    pub fn of<M: RigInfo<N>, P>(scenario: &'a ScenarioOf<M>, sim: &'a Simulation<M, P, N>) -> Self {
        Header {
            name: scenario.file.name.clone().unwrap_or_else(|| "scenario".into()),
            file: Some(&scenario.file),
            rig: &sim.model,
            starts: &sim.starts,
            camera: Some(&sim.camera),
        }
    }

    /// The focal length \[px\] of image coordinate `k` (0-based): the
    /// columns' for `y1`, `y2`, the rows' for the stereo pair's `y3`.
    fn focal_px(&self, k: usize) -> Option<f64> {
        let camera = self.camera?;
        if k < 2 { camera.intrinsics } else { camera.rows }.map(|i| i.focal)
    }

    /// The names of the image margins: `y1_min, y1_max, …, yN_min, yN_max`
    /// (the order of the rig's image limits).
    fn margin_names() -> impl Iterator<Item = (usize, String)> {
        (0..N).flat_map(|k| [(k, format!("y{}_min", k + 1)), (k, format!("y{}_max", k + 1))])
    }
}

fn metrics_json<const N: usize>(m: &Metrics, h: &Header<'_, N>) -> Value {
    let mut margins = serde_json::Map::new();
    let mut margins_px = serde_json::Map::new();
    for ((k, n), v) in Header::<N>::margin_names().zip(m.margins().iter().copied()) {
        margins.insert(n.clone(), finite(v));
        margins_px.insert(n, h.focal_px(k).map_or(Value::Null, |f| finite(v * f)));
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
        "max_row_disagreement_px": m.max_row_disagreement_px,
        "shield": m.shield.map(|s| json!({
            "frames": s.frames, "scaled": s.scaled, "min_factor": s.min_factor, "mean_factor": s.mean_factor,
                "energy_not_kept": s.energy_not_kept, "no_safe_command": s.no_safe_command,
                "first_no_safe_command": s.first_no_safe_command
        })),
        "steps": m.steps,
    })
}

/// One run as a JSON object (the `runs` entries of `summary.json`).
pub fn run_json<const N: usize>(run: &Run<N>, h: &Header<'_, N>) -> Value {
    let r = &run.result;
    let start = h.starts.get(run.start);
    let goal_image = h.rig.goal_image();
    json!({
        "controller": run.controller,
        "start": {
            "index": run.start,
            "point": start.map(|s| vn(s.point)),
            "velocity": start.map(|s| vn(s.velocity)),
        },
        "outcome": r.outcome.as_str(),
        "failure": r.failure.map(|f| json!({ "kind": f.kind().as_str(), "t": f.t(), "message": f.to_string() })),
        "exit": r.exit.map(|e| json!({ "t": e.t, "x": vn(e.x), "y": vn(e.y), "limit": e.limit.name() })),
        "final": {
            "t": r.last.t, "x": vn(r.last.x), "v": vn(r.last.v), "y": vn(r.last.y),
            "phi": r.last.phi.map(finite),
        },
        "final_image_error": finite((r.last.y - goal_image).norm()),
        "final_task_error": finite((r.last.x - r.goal_point).norm()),
        "goal_point": vn(r.goal_point),
        "metrics": metrics_json(&r.metrics, h),
    })
}

/// `summary.json` of `runs`, on any rig: the version, the scenario (its
/// name, the file as an object and as TOML text), the rig, the goal and
/// one entry a run.
pub fn summary_of<const N: usize>(h: &Header<'_, N>, runs: &[Run<N>]) -> Value {
    let limits: serde_json::Map<String, Value> = h
        .rig
        .image_limits()
        .iter()
        .enumerate()
        .map(|(k, l)| (format!("y{}", k + 1), json!([finite(l[0]), finite(l[1])])))
        .collect();
    json!({
        "fovservo": env!("CARGO_PKG_VERSION"),
        "name": h.name,
        "scenario": h.file.map_or(Value::Null, |f| serde_json::to_value(f).unwrap_or(Value::Null)),
        "scenario_toml": h.file.map(|f| toml::to_string(f).unwrap_or_default()),
        "rig": {
            "kind": h.rig.kind(),
            "dim": N,
            "baseline": h.rig.baseline().map(finite),
            "image_limits": limits,
        },
        "goal_image": vn(h.rig.goal_image()),
        "goal_point": vn(h.rig.goal_point()),
        "runs": runs.iter().map(|r| run_json(r, h)).collect::<Vec<_>>(),
    })
}

/// `summary.json` of a simulation of `scenario`, on either rig.
pub fn summary_json<M: RigInfo<N>, P, const N: usize>(
    scenario: &ScenarioOf<M>,
    sim: &Simulation<M, P, N>,
    runs: &[Run<N>],
) -> Value {
    summary_of(&Header::of(scenario, sim), runs)
}

/// The summary table printed after a run, with what each column means, on
/// either rig.
pub fn table<M: RigInfo<N>, P, const N: usize>(runs: &[Run<N>], sim: &Simulation<M, P, N>) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<20} {:>5} {:<14} {:>9} {:>11} {:>10} {:>11}",
        "controller", "start", "outcome", "time [s]", "min margin", "path ratio", "final error"
    );
    let goal = sim.model.goal_image();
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
