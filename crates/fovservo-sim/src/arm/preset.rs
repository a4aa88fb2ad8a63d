//! The Panda presets (`panda-stereo`, `panda-stereo-sampled`) on the shared
//! sweep and report paths: their starts as a [`SweepSpace`], their closed
//! loop under any [`JointLaw`] as a [`SweepLoop`], so that `fovservo
//! compare` and `simulate` fold, write and plot the arm's runs with the
//! code they use for the other rigs.
//!
//! The arm's joint space (7 joints) is not the square scenario loop's, so a
//! run is reported through its **marker**: the start is the marker's point
//! (drawn as the stereo scenarios draw theirs, uniform in the safe prism in
//! the image or in task space), the arm is placed at its inverse kinematics
//! nearest the ready posture ([`super::servo::READY`]), and a trace sample's
//! `q` and `x` are both the marker's position (the joint state and torques
//! are in the Panda's own trace columns). A sample's `command` is the
//! marker-space force `F = (J Jᵀ)⁻¹ J (τ − g(q))`, the least-squares `F`
//! with `Jᵀ F = τ − g`.
//!
//! A start point is a start only when the arm reaches it inside its limits
//! and [`PandaServo::check_start`] accepts it (rank floor, energy
//! certificate); [`PandaSpace`] rejects the others, so the shared
//! rejection sampler draws again, and the starts stay a pure function of
//! their index.
//!
//! A sweep's row is a [`PandaRow`]: the shared [`Row`] of the marker, then
//! the arm's own columns, so that `fovservo sweep` writes `starts.csv` and
//! `summary.json` through the writer and fold of every rig.

use fovservo::camera_map::FovLimit;
use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::{CameraMap, Error, Mechanism, NavigationFunction};

use super::law::{CbfLaw, ClassicalLaw, JointLaw, NfLaw};
use super::panda::Q7;
use super::servo::{inverse_kinematics, Gains, PandaServo, Refusal, READY};
use super::sim::{run_with, Camera, PandaOutcome, PandaRun, RunSettings, TraceRow};
use crate::closed_loop::{Exit, Failure, Metrics, Outcome, RunError, RunResult, Sample, Start};
use crate::ode::OdeError;
use crate::sweep::{Fields, Row, RowError, Space, Summary, SweepLoop, SweepRow, SweepSpace};

/// The presets' names.
pub const PRESETS: [&str; 2] = ["panda-stereo", "panda-stereo-sampled"];

/// A Panda preset: the set-up and the run settings.
#[derive(Debug, Clone, Copy)]
pub struct PandaPreset {
    /// Its name.
    pub name: &'static str,
    /// Arm, rig, NF and gains.
    pub servo: PandaServo,
    /// Camera, duration, tolerance.
    pub settings: RunSettings,
}

impl PandaPreset {
    /// The preset of that name (`None` for another name); `seed` is the
    /// sampled camera's noise seed.
    ///
    /// # Errors
    /// [`Refusal`] when the preset's goal is refused (it is not: tested).
    pub fn get(name: &str, seed: u64) -> Option<Result<Self, Refusal>> {
        let (name, sampled) = match name {
            "panda-stereo" => (PRESETS[0], false),
            "panda-stereo-sampled" => (PRESETS[1], true),
            _ => return None,
        };
        let gains = if sampled {
            Gains::sampled()
        } else {
            Gains::default()
        };
        Some(PandaServo::preset(gains).map(|servo| Self {
            name,
            servo,
            settings: if sampled {
                RunSettings::sampled(seed)
            } else {
                RunSettings::continuous()
            },
        }))
    }

    /// The NF law and, beside it, the classical and CBF-QP laws tuned to
    /// its slowest local frequency at the goal ([`super::law`]).
    ///
    /// # Errors
    /// As [`ClassicalLaw::tuned`].
    pub fn contenders(&self) -> Result<Vec<Box<dyn JointLaw>>, Error> {
        Ok(vec![
            Box::new(NfLaw),
            Box::new(ClassicalLaw::tuned(&self.servo)?),
            Box::new(CbfLaw::tuned(&self.servo)?),
        ])
    }
}

/// The arm's configuration for a marker start point: the inverse
/// kinematics nearest [`READY`], if [`PandaServo::check_start`] accepts it
/// at rest.
pub fn start_configuration(servo: &PandaServo, x: Vec3) -> Result<Q7, Refusal> {
    let q = inverse_kinematics(&servo.panda, &servo.limits, x, Q7::from_column_slice(&READY))?;
    servo.check_start(&q, &Q7::zeros())?;
    Ok(q)
}

/// The starts of a Panda preset: the prism's safe set, less the points the
/// arm cannot start from (module docs).
#[derive(Debug, Clone, Copy)]
pub struct PandaSpace<'a>(pub &'a PandaServo);

impl SweepSpace<3> for PandaSpace<'_> {
    fn bounds(&self, space: Space) -> (Vec3, Vec3) {
        self.0.pullback.bounds(space)
    }

    fn start_at(&self, space: Space, p: Vec3) -> Option<Vec3> {
        let pullback: &StereoPullback = &self.0.pullback;
        let x = pullback.start_at(space, p)?;
        start_configuration(self.0, x).ok().map(|_| x)
    }
}

/// A Panda preset's closed loop under one law.
#[derive(Clone, Copy)]
pub struct PandaLoop<'a> {
    /// The set-up.
    pub servo: &'a PandaServo,
    /// The law.
    pub law: &'a dyn JointLaw,
    /// The run settings.
    pub settings: RunSettings,
}

impl PandaLoop<'_> {
    /// Runs a start (at rest) with a trace every `trace_dt` seconds
    /// (0: none): the run in the shared form, its trace as samples, and the
    /// Panda's own report (joint state, torques, σ_min, shield).
    ///
    /// # Errors
    /// [`RunError::BadStart`] for a start the arm cannot take, with the
    /// refusal; [`RunError::Interrupted`] on a stop request.
    pub fn run_traced(
        &self,
        start: Start<3>,
        trace_dt: f64,
    ) -> Result<(RunResult<3>, Vec<Sample<3>>, PandaRun), RunError> {
        if start.velocity.iter().any(|v| *v != 0.0) {
            return Err(RunError::BadStart(
                "the Panda presets start at rest (no --max-speed)".into(),
            ));
        }
        let q0 =
            start_configuration(self.servo, start.point).map_err(|e| RunError::BadStart(e.to_string()))?;
        let mut settings = self.settings;
        settings.trace_dt = trace_dt;
        if let Camera::Sampled { seed, .. } = &mut settings.camera {
            // A noise stream per start, from the start itself (the sweep
            // gives no index to a loop).
            let bits = start
                .point
                .iter()
                .fold(0u64, |h, v| crate::sweep::mix(h, v.to_bits()));
            *seed = crate::sweep::mix(*seed, bits);
        }
        let r = run_with(self.servo, self.law, q0, Q7::zeros(), &settings)
            .map_err(|e| RunError::BadStart(e.to_string()))?;
        if crate::interrupt::requested() {
            return Err(RunError::Interrupted { t: r.last.0 });
        }
        let samples = r.trace.iter().map(|row| self.sample(row)).collect();
        Ok((self.result(&r, start.point, q0), samples, r))
    }

    /// A trace row as a shared sample (module docs).
    pub fn sample(&self, row: &TraceRow) -> Sample<3> {
        self.sample_at(row.t, &row.q, &row.q_dot, &row.torque)
    }

    fn sample_at(&self, t: f64, q: &Q7, q_dot: &Q7, torque: &Q7) -> Sample<3> {
        let servo = self.servo;
        let rig = servo.pullback.rig();
        let (x, j) = servo.panda.marker_and_jacobian(q);
        let y = rig.image(x).unwrap_or_else(|_| Vec3::repeat(f64::NAN));
        let margin = rig
            .image_margins(y)
            .iter()
            .take(margin_count(servo))
            .copied()
            .fold(f64::INFINITY, f64::min);
        let force = (j * j.transpose()).try_inverse().map_or(Vec3::zeros(), |inv| {
            inv * (j * (torque - servo.panda.gravity(*q)))
        });
        Sample {
            t,
            q: x,
            x,
            v: j * q_dot,
            y,
            phi: servo.pullback.value(x).ok(),
            margin,
            command: force,
            energy: if self.law.has_certificate() {
                servo.certificate(q, q_dot).ok().map(|c| c.energy)
            } else {
                None
            },
        }
    }

    /// The Panda's report in the shared form.
    fn result(&self, r: &PandaRun, start: Vec3, q0: Q7) -> RunResult<3> {
        let servo = self.servo;
        let rig = servo.pullback.rig();
        let (t, q, qd) = r.last;
        let torque = match self.settings.camera {
            Camera::Continuous => servo
                .pullback
                .rig()
                .image_and_jacobian(servo.panda.feature_point(q))
                .ok()
                .and_then(|(y, dc)| self.law.torque(servo, y, dc, &q, &qd).ok())
                .unwrap_or_else(|| servo.fallback(&q, &qd)),
            Camera::Sampled { .. } => servo.fallback(&q, &qd),
        };
        let last = self.sample_at(t, &q, &qd, &torque);
        let certificate = if self.law.has_certificate() {
            servo.certificate(&q0, &Q7::zeros()).ok()
        } else {
            None
        };
        let mut metrics = Metrics::new(margin_count(servo), certificate);
        let (outcome, failure) = match r.outcome {
            PandaOutcome::Converged => (Outcome::Converged, None),
            PandaOutcome::Timeout => (Outcome::TimeLimit, None),
            PandaOutcome::FovExit(_) if rig.visibility(last.x).is_err() => (Outcome::BehindCamera, None),
            PandaOutcome::FovExit(_) => (Outcome::LeftFov, None),
            PandaOutcome::Failed(t) => (
                Outcome::IntegrationFailed,
                Some(Failure::Ode(OdeError::UndefinedAtState { t })),
            ),
            // The shared outcomes have no rank loss: it is counted apart
            // (`singular` in the Panda's reports) and ends the run here.
            PandaOutcome::Singular(_) => (Outcome::IntegrationFailed, None),
        };
        let exit = matches!(outcome, Outcome::LeftFov | Outcome::BehindCamera).then(|| Exit {
            t,
            x: last.x,
            y: last.y,
            limit: crossed_limit(rig, last.x),
        });
        metrics.time_to_converge = (outcome == Outcome::Converged).then_some(r.time_to_goal);
        metrics.min_margins = r.min_margins;
        metrics.min_one_minus_phi = r.min_one_minus_phi;
        metrics.path_length = r.path_length;
        let straight = (start - servo.pullback.goal_point()).norm();
        metrics.path_ratio = if straight > 0.0 {
            r.path_length / straight
        } else {
            1.0
        };
        metrics.peak_speed = r.peak_speed;
        metrics.peak_command = r.peak_torque.max();
        metrics.max_energy_rise = self.law.has_certificate().then_some(r.energy_rise);
        metrics.steps = r.steps;
        metrics.failed_solves = r.failed_solves;
        RunResult {
            outcome,
            exit,
            last,
            goal_point: servo.pullback.goal_point(),
            metrics,
            failure,
        }
    }
}

/// How many of the rig's limits are image limits (not depths).
fn margin_count(servo: &PandaServo) -> usize {
    servo
        .pullback
        .rig()
        .limits()
        .iter()
        .filter(|l| !l.is_behind())
        .count()
}

/// The limit with the most negative value at `x` (the one crossed).
fn crossed_limit<C: CameraMap<3>>(rig: &C, x: Vec3) -> FovLimit {
    let values = rig.limit_values(x);
    let limits = rig.limits();
    let i = (0..limits.len())
        .min_by(|&a, &b| values[a].total_cmp(&values[b]))
        .unwrap_or(0);
    limits[i]
}

impl SweepLoop<3> for PandaLoop<'_> {
    fn image(&self, x: Vec3) -> Result<Vec3, fovservo::Unseen> {
        self.servo.pullback.rig().image(x)
    }

    fn goal_image(&self) -> Vec3 {
        self.servo.pullback.image_nf().goal()
    }

    fn run_start(&self, start: Start<3>) -> Result<RunResult<3>, RunError> {
        self.run_traced(start, 0.0).map(|(r, _, _)| r)
    }
}

/// The arm's columns of `starts.csv`, after the shared [`Row`]'s and
/// before the peak torques `peak_torque1..peak_torque7`.
pub const PANDA_COLUMNS: [&str; 9] = [
    "singular",
    "min_margin_px",
    "final_image_error_px",
    "min_sigma",
    "min_limit_distance",
    "energy_rise",
    "certificate_room",
    "shield_unshielded_frames",
    "shield_stops",
];

/// One start of a Panda sweep: the shared row of the marker (its columns
/// first, as in every rig's `starts.csv`), then the arm's own report
/// ([`PANDA_COLUMNS`], then the peak torque of each joint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PandaRow {
    /// The shared row: the marker's start, image and run.
    pub row: Row<3>,
    /// The run stopped where σ_min of the feature Jacobian fell below the
    /// rank floor (its outcome is then `integration_failed`: the shared
    /// outcomes have no rank loss).
    pub singular: bool,
    /// The smallest FOV margin along the motion \[px\].
    pub min_margin_px: f64,
    /// The largest pixel error at the end \[px\].
    pub final_image_error_px: f64,
    /// The smallest σ_min(J) along the motion \[m/rad\].
    pub min_sigma: f64,
    /// The smallest distance of a joint to its limit along the motion \[rad\].
    pub min_limit_distance: f64,
    /// The largest rise of E above E(0) at step ends.
    pub energy_rise: f64,
    /// The certificate's room `α ψ(1) − E(0)` at the start.
    pub certificate_room: f64,
    /// Sampled loop: frames whose command did not keep the shield's check.
    pub shield_unshielded_frames: usize,
    /// Sampled loop: frames on which the shield applied a stop.
    pub shield_stops: usize,
    /// Peak |τ_i| per joint \[N m\].
    pub peak_torque: Q7,
}

impl PandaRow {
    /// The row of a run: its shared row and the Panda's report of it.
    pub fn new(row: Row<3>, r: &PandaRun) -> Self {
        Self {
            row,
            singular: matches!(r.outcome, PandaOutcome::Singular(_)),
            min_margin_px: r.min_fov_margin_px,
            final_image_error_px: r.final_pixel_error,
            min_sigma: r.min_sigma,
            min_limit_distance: r.min_limit_distance,
            energy_rise: r.energy_rise,
            certificate_room: r.certificate_room,
            shield_unshielded_frames: r.unshielded_frames,
            shield_stops: r.stops,
            peak_torque: r.peak_torque,
        }
    }
}

impl SweepRow for PandaRow {
    fn columns() -> Vec<String> {
        let mut c = Row::<3>::columns();
        c.extend(PANDA_COLUMNS.iter().map(|s| s.to_string()));
        c.extend((1..=7).map(|k| format!("peak_torque{k}")));
        c
    }

    fn index(&self) -> usize {
        self.row.index
    }

    fn record(&self) -> Vec<String> {
        let mut fields = self.row.record();
        fields.push(self.singular.to_string());
        fields.extend(
            [
                self.min_margin_px,
                self.final_image_error_px,
                self.min_sigma,
                self.min_limit_distance,
                self.energy_rise,
                self.certificate_room,
            ]
            .map(|v| v.to_string()),
        );
        fields.extend([self.shield_unshielded_frames, self.shield_stops].map(|n| n.to_string()));
        fields.extend(self.peak_torque.iter().map(f64::to_string));
        fields
    }

    fn from_record(record: &csv::StringRecord) -> Result<Self, RowError> {
        let columns = Self::columns();
        if record.len() != columns.len() {
            return Err(RowError::FieldCount {
                expected: columns.len(),
                got: record.len(),
            });
        }
        let shared = Row::<3>::columns().len();
        let row = Row::<3>::from_record(&record.iter().take(shared).collect())?;
        let f = Fields {
            record,
            columns: &columns,
        };
        let singular = f.flag(shared)?.ok_or_else(|| RowError::NotAName {
            column: columns[shared].clone(),
            value: String::new(),
            allowed: "true, false".into(),
        })?;
        let mut peak_torque = Q7::zeros();
        for (k, t) in peak_torque.iter_mut().enumerate() {
            *t = f.num(shared + PANDA_COLUMNS.len() + k)?;
        }
        Ok(Self {
            row,
            singular,
            min_margin_px: f.num(shared + 1)?,
            final_image_error_px: f.num(shared + 2)?,
            min_sigma: f.num(shared + 3)?,
            min_limit_distance: f.num(shared + 4)?,
            energy_rise: f.num(shared + 5)?,
            certificate_room: f.num(shared + 6)?,
            shield_unshielded_frames: f.count(shared + 7)?,
            shield_stops: f.count(shared + 8)?,
            peak_torque,
        })
    }

    fn add_to(&self, summary: &mut Summary<Self>) {
        summary.add_fields(&self.row, self);
    }
}
