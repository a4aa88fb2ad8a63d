//! The closed loop, for every rig: camera → servo → plant, integrated with
//! event location. One loop serves the planar rigs (N = 2: point, point
//! mass, 2-link arm) and the rectified stereo pair (N = 3: point, point
//! mass).
//!
//! ```text
//! true state (q, q̇) ──fk──► x ──true rig──► y ──camera──► pixels (noise, rounding, row offset)
//!        ▲                                                      │
//!        └────── plant ◄── u or τ ◄── servo(pixels, t_frame, t_now, q, q̇) ◄┘
//! ```
//!
//! * **Continuous**: the law reads ŷ = y / focal_scale inside the ODE
//!   right-hand side ([`Servo::command_at_image`]).
//! * **Sampled**: at each frame `t_k = k/rate` the cameras measure; the
//!   frame taken `latency` frames earlier reaches the servo
//!   ([`Servo::frame`]), whose command is held (zero-order hold) until the
//!   next frame. With the shield the servo predicts the current position
//!   from the commands it issued since the frame was taken.
//!
//! Events are located on the integrator's dense output by bisection: the
//! first crossing of any FOV limit or pinhole plane of the true rig
//! ([`fovservo::CameraMap::limit_values`]). The run ends there, at the goal (image
//! error and speed below tolerance, when `stop_on_goal`), or at `t_end`.
//!
//! | module | what |
//! |---|---|
//! | `camera` | the simulated pair: sampling, pixels, the controller's calibration |
//! | `frames` | the frame scheduler: latency queue, the servo's frames |
//! | `metrics` | per-run metrics, the shield's statistics |
//! | this | the run: integrator driver, events, samples |

mod camera;
mod frames;
mod metrics;

pub use camera::{CameraModel, Measured, Sampling, SimulatedPair};
pub use metrics::{Metrics, ShieldReport};

use fovservo::control::SafeImage;
use fovservo::{FovLimit, Joints, NavigationFunction, Pullback, Rig, Servo, ServoLaw, VecN};
use nalgebra::SMatrix;

use crate::events;
use crate::ode::{Dopri5, OdeError, Step, System, Tolerances};
use crate::plant::{Plant, PlantModel};
use frames::{FrameOf, Frames, Shot};
use metrics::Recorder;

/// The ODE state: columns `q` and `q̇` (the kinematic plant leaves q̇ at 0).
pub type State<const N: usize = 2> = SMatrix<f64, N, 2>;

/// The control law of a run: the servo's law.
pub type Law<const N: usize = 2> = ServoLaw<N>;

/// The measurement-first servo a loop runs.
pub type LoopServo<F, C, P, const N: usize> = Servo<F, C, <C as SimulatedPair<N>>::Calibration, P, N>;

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// End time \[s\].
    pub t_end: f64,
    /// Trace sampling period \[s\].
    pub sample_dt: f64,
    /// Stop when the goal is reached.
    pub stop_on_goal: bool,
    /// Image error ‖y − y*‖ that counts as converged.
    pub goal_tolerance: f64,
    /// Feature speed \[m/s\] below which a second-order run counts as at rest.
    pub speed_tolerance: f64,
    /// Integrator tolerances.
    pub ode: Tolerances,
    /// Noise seed.
    pub seed: u64,
    /// Second-order NF law: `Some(margin)` raises α for a start whose energy
    /// certificate fails to `SecondOrder::certifying_alpha` (relative
    /// `margin`), damping scaled to stay critical, so that every start inside
    /// the safe set with finite speed is certified (proven in continuous time
    /// without torque saturation; see that method). The run's metrics record
    /// the raised α. `None`: the law's α for every start.
    pub alpha_per_start: Option<f64>,
    /// The most accepted integration steps of a run (`None`:
    /// [`step_budget`]); a run beyond it ends as
    /// [`Outcome::IntegrationFailed`].
    pub max_steps: Option<usize>,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            t_end: 60.0,
            sample_dt: 0.05,
            stop_on_goal: true,
            goal_tolerance: 1e-4,
            speed_tolerance: 1e-4,
            ode: Tolerances::default(),
            seed: 1,
            alpha_per_start: None,
            max_steps: None,
        }
    }
}

/// A start: feature point and its world velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start<const N: usize = 2> {
    /// Feature point \[m\].
    pub point: VecN<N>,
    /// Feature velocity \[m/s\].
    pub velocity: VecN<N>,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Image error (and speed) below tolerance.
    Converged,
    /// A FOV limit was crossed.
    LeftFov,
    /// The point went behind a camera.
    BehindCamera,
    /// `t_end` reached first.
    TimeLimit,
    /// The integrator could not go on ([`RunResult::failure`] says why):
    /// an outcome of this start, not the end of a sweep.
    IntegrationFailed,
}

impl Outcome {
    /// The name used in reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Converged => "converged",
            Outcome::LeftFov => "left_fov",
            Outcome::BehindCamera => "behind_camera",
            Outcome::TimeLimit => "time_limit",
            Outcome::IntegrationFailed => "integration_failed",
        }
    }

    /// Every outcome, in the order of the summaries.
    pub const ALL: [Outcome; 5] = [
        Outcome::Converged,
        Outcome::LeftFov,
        Outcome::BehindCamera,
        Outcome::TimeLimit,
        Outcome::IntegrationFailed,
    ];

    /// The outcome of a name written by [`Outcome::as_str`].
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.as_str() == name)
    }
}

/// The located FOV exit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit<const N: usize = 2> {
    /// Time \[s\].
    pub t: f64,
    /// Feature point.
    pub x: VecN<N>,
    /// Image (normalised); NaN behind a camera.
    pub y: VecN<N>,
    /// Which limit (`y1<ymin`, …, `behind camera 1|2` as text).
    pub limit: FovLimit,
}

/// One trace sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const N: usize = 2> {
    /// Time \[s\].
    pub t: f64,
    /// Configuration q (= x for point plants).
    pub q: VecN<N>,
    /// Feature point x.
    pub x: VecN<N>,
    /// Feature velocity.
    pub v: VecN<N>,
    /// True image y (NaN behind a camera).
    pub y: VecN<N>,
    /// φ(x) on the true rig (`None` outside the NF's domain).
    pub phi: Option<f64>,
    /// Smallest normalised FOV margin (negative outside).
    pub margin: f64,
    /// The command (velocity or torque) in force.
    pub command: VecN<N>,
    /// `E = αψ(φ) + ½q̇ᵀMq̇` for the NF second-order law.
    pub energy: Option<f64>,
}

/// Receives the trace; `()` ignores it.
pub trait Observer<const N: usize = 2> {
    /// A sample at a multiple of `sample_dt` (and the final time).
    fn sample(&mut self, _sample: &Sample<N>) {}

    /// Whether the run also reports dense samples ([`Observer::dense`]);
    /// they cost a command evaluation each, so only plots ask for them.
    fn wants_dense(&self) -> bool {
        false
    }

    /// A dense sample, in time order: the start, then
    /// [`DENSE_PER_STEP`] points evenly spaced inside every accepted
    /// integrator step (the last at its end or at the located event), read
    /// off the step's dense output — curves drawn through them are smooth
    /// where the motion is fast, whatever `sample_dt` is.
    fn dense(&mut self, _sample: &Sample<N>) {}
}

/// Dense samples per accepted integrator step (see [`Observer::dense`]).
pub const DENSE_PER_STEP: usize = 4;

/// A trace on the `sample_dt` grid (for files) and the dense trace (for
/// plots).
#[derive(Debug, Clone, Default)]
pub struct DenseTrace<const N: usize = 2> {
    /// Samples at multiples of `sample_dt` (and the final time).
    pub samples: Vec<Sample<N>>,
    /// Dense samples ([`Observer::dense`]).
    pub dense: Vec<Sample<N>>,
}

impl<const N: usize> Observer<N> for DenseTrace<N> {
    fn sample(&mut self, s: &Sample<N>) {
        self.samples.push(*s);
    }

    fn wants_dense(&self) -> bool {
        true
    }

    fn dense(&mut self, s: &Sample<N>) {
        self.dense.push(*s);
    }
}

impl<const N: usize> Observer<N> for () {}

impl<const N: usize> Observer<N> for Vec<Sample<N>> {
    fn sample(&mut self, s: &Sample<N>) {
        self.push(*s);
    }
}

/// Everything a run produced but its trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunResult<const N: usize = 2> {
    /// How it ended.
    pub outcome: Outcome,
    /// The located exit, if any.
    pub exit: Option<Exit<N>>,
    /// The final sample.
    pub last: Sample<N>,
    /// The goal point x* on the true rig.
    pub goal_point: VecN<N>,
    /// Metrics.
    pub metrics: Metrics,
    /// Why the integration stopped early ([`Outcome::IntegrationFailed`]).
    pub failure: Option<Failure>,
}

/// Why a run's integration stopped before its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Failure {
    /// The integrator failed (step size underflow, dynamics undefined).
    Ode(OdeError),
    /// The run took more than [`step_budget`] accepted steps: the dynamics
    /// are too stiff (or too fast) for an explicit integrator.
    TooManySteps {
        /// Time reached \[s\].
        t: f64,
        /// Steps taken.
        steps: usize,
    },
}

/// A time for a message: three significant digits (`3.70e-7`, `12.5`).
fn seconds(t: f64) -> String {
    if t == 0.0 || (1e-3..1e6).contains(&t.abs()) {
        format!("{}", (t * 1e3).round() / 1e3)
    } else {
        format!("{t:.2e}")
    }
}

/// What kind of [`Failure`], as `starts.csv` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// [`OdeError::StepSizeUnderflow`].
    StepSizeUnderflow,
    /// [`OdeError::UndefinedAtState`].
    UndefinedDynamics,
    /// [`Failure::TooManySteps`].
    TooManySteps,
}

impl FailureKind {
    const ALL: [FailureKind; 3] = [
        FailureKind::StepSizeUnderflow,
        FailureKind::UndefinedDynamics,
        FailureKind::TooManySteps,
    ];

    /// The name in `starts.csv`.
    pub fn as_str(&self) -> &'static str {
        match self {
            FailureKind::StepSizeUnderflow => "step_size_underflow",
            FailureKind::UndefinedDynamics => "undefined_dynamics",
            FailureKind::TooManySteps => "too_many_steps",
        }
    }

    /// The kind of a name written by [`FailureKind::as_str`].
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == name)
    }

    /// What it means, in a sentence.
    pub fn describe(&self) -> &'static str {
        match self {
            FailureKind::StepSizeUnderflow => {
                "the step size shrank below what f64 resolves (the dynamics are too stiff or too fast for the tolerances)"
            }
            FailureKind::UndefinedDynamics => "the dynamics are undefined at the state reached",
            FailureKind::TooManySteps => {
                "the run needed more integration steps than sim.max_steps allows (the dynamics are too stiff for an explicit integrator, or sim.max_steps is too small)"
            }
        }
    }
}

impl Failure {
    /// Its kind.
    pub fn kind(&self) -> FailureKind {
        match self {
            Failure::Ode(OdeError::StepSizeUnderflow { .. }) => FailureKind::StepSizeUnderflow,
            Failure::Ode(OdeError::UndefinedAtState { .. }) => FailureKind::UndefinedDynamics,
            Failure::TooManySteps { .. } => FailureKind::TooManySteps,
        }
    }

    /// The time the integration stopped at \[s\].
    pub fn t(&self) -> f64 {
        match *self {
            Failure::Ode(OdeError::StepSizeUnderflow { t } | OdeError::UndefinedAtState { t }) => t,
            Failure::TooManySteps { t, .. } => t,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Failure::Ode(OdeError::StepSizeUnderflow { t }) => write!(
                f,
                "integration failed at t = {} s: the step size shrank below what f64 resolves \
                 (the dynamics are too stiff or too fast for the tolerances)",
                seconds(t)
            ),
            Failure::Ode(OdeError::UndefinedAtState { t }) => write!(
                f,
                "integration failed at t = {} s: the dynamics are undefined at the current state",
                seconds(t)
            ),
            Failure::TooManySteps { t, steps } => write!(
                f,
                "integration stopped at t = {} s after {steps} steps, the most sim.max_steps allows: \
                 the dynamics are too stiff for an explicit integrator, or sim.max_steps is too small",
                seconds(t)
            ),
        }
    }
}

/// The most accepted integration steps one run may take: 10⁵ (the
/// presets take at most a few thousand), plus ten times the
/// `t_end / max_step` the step bound alone needs, plus ten a camera frame
/// (each frame restarts the integrator). A run beyond it ends as
/// [`Outcome::IntegrationFailed`] instead of running for hours on a stiff
/// plant (a fast mode such as `plant.friction / plant.mass` = 10¹²/s).
pub fn step_budget(settings: &Settings, rate: Option<f64>) -> usize {
    let steps = 10.0 * settings.t_end / settings.ode.h_max;
    let frames = 10.0 * settings.t_end * rate.unwrap_or(0.0);
    let extra = steps + frames;
    100_000
        + if extra.is_finite() {
            extra.min(1e12) as usize
        } else {
            0
        }
}

/// Why a run could not be carried out at all.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// The start is not a valid state.
    BadStart(String),
    /// A stop was requested ([`crate::interrupt`]) while the run was going.
    Interrupted {
        /// Simulated time reached \[s\].
        t: f64,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::BadStart(m) => write!(f, "invalid start: {m}"),
            RunError::Interrupted { t } => write!(f, "interrupted at t = {t} s"),
        }
    }
}

impl std::error::Error for RunError {}

/// A closed loop ready to run: the true rig, the controller's (calibrated)
/// pullback, the true pullback for metrics, the plant and the law — for any
/// rig (`C`), NF (`F`) and plant (`P`) of dimension N.
#[derive(Debug, Clone, Copy)]
pub struct ClosedLoop<F, C = Rig, P = Plant, const N: usize = 2> {
    /// The NF on the true rig (events, metrics, energy).
    pub truth: Pullback<F, C, N>,
    /// The NF on the controller's calibrated rig.
    pub controller: Pullback<F, C, N>,
    /// The plant.
    pub plant: P,
    /// The law.
    pub law: Law<N>,
    /// The camera model.
    pub camera: CameraModel,
    /// Settings.
    pub settings: Settings,
    /// The sampled-data shield (sampled camera).
    pub shield: Option<fovservo::control::Shield>,
}

struct Rhs<'a, F, C: SimulatedPair<N>, P, const N: usize> {
    lp: &'a ClosedLoop<F, C, P, N>,
    servo: &'a LoopServo<F, C, P, N>,
    /// `Some(command)`: held (sampled camera); `None`: computed from the state.
    held: Option<VecN<N>>,
}

fn split<const N: usize>(s: &State<N>) -> (VecN<N>, VecN<N>) {
    (s.column(0).into_owned(), s.column(1).into_owned())
}

impl<F, C, P, const N: usize> System<N, 2> for Rhs<'_, F, C, P, N>
where
    F: NavigationFunction<N> + Copy,
    C: SimulatedPair<N>,
    P: PlantModel<N>,
    Pullback<F, C, N>: SafeImage<N>,
    FrameOf<N, C>: Copy,
{
    fn rhs(&self, _t: f64, s: &State<N>) -> Option<State<N>> {
        let (q, qd) = split(s);
        // Outside the NF's domain (or behind a camera) the law has nothing to
        // say; the loop applies the same fallback as for an unusable frame.
        // The right-hand side is then defined everywhere, so a start whose
        // energy certificate fails integrates through its FOV exit, where
        // the event is located.
        let command = match self.held {
            Some(c) => c,
            None => self.lp.continuous_command(self.servo, q, qd),
        };
        Some(self.lp.derivative(q, qd, command))
    }
}

impl<F, C, P, const N: usize> ClosedLoop<F, C, P, N>
where
    F: NavigationFunction<N> + Copy,
    C: SimulatedPair<N>,
    P: PlantModel<N>,
    Pullback<F, C, N>: SafeImage<N>,
    FrameOf<N, C>: Copy,
{
    /// The servo for a run: the controller's calibrated pullback and pixel
    /// calibration (the believed focal length), the law, the plant as the
    /// controller's model, the shield. Latency is compensated where the
    /// shield runs (the sampled laws without a shield read the delayed frame
    /// as it is, which is what they measure).
    pub fn servo(&self) -> LoopServo<F, C, P, N> {
        Servo::new(
            self.controller,
            C::calibration(&self.camera),
            self.law,
            self.plant,
        )
        .with_shield(self.shield)
        .with_latency_compensation(self.shield.is_some())
    }

    /// The state derivative under a command.
    fn derivative(&self, q: VecN<N>, qd: VecN<N>, command: VecN<N>) -> State<N> {
        if self.plant.order() == 1 {
            State::<N>::from_columns(&[command, VecN::<N>::zeros()])
        } else {
            let a = self.plant.acceleration(q, qd, command);
            State::<N>::from_columns(&[qd, a])
        }
    }

    /// The measurement without noise: `ŷ = y / focal_scale` (a wrong focal
    /// length scales normalised coordinates about the principal point).
    fn measure_exact(&self, q: VecN<N>) -> Option<VecN<N>> {
        let y = self.truth.rig().image(self.plant.feature_point(q)).ok()?;
        Some(y / self.camera.focal_scale)
    }

    /// The command of a continuous camera at a state (the fallback where
    /// the law has nothing to say).
    fn continuous_command(&self, servo: &LoopServo<F, C, P, N>, q: VecN<N>, qd: VecN<N>) -> VecN<N> {
        let joints = Joints { q, q_dot: qd };
        self.measure_exact(q)
            .and_then(|y_hat| servo.command_at_image(y_hat, joints).ok())
            .unwrap_or_else(|| servo.fallback(joints))
    }

    /// Whether the law's solve fails at a state of a continuous camera (an
    /// image that does not triangulate is not a solve).
    fn continuous_solve_failed(&self, servo: &LoopServo<F, C, P, N>, s: &State<N>) -> bool {
        let (q, qd) = split(s);
        let joints = Joints { q, q_dot: qd };
        match self.measure_exact(q) {
            Some(y_hat) => match servo.command_at_image(y_hat, joints) {
                Err(e) => is_failed_solve(&fovservo::FrameError::Core(e)),
                Ok(_) => false,
            },
            None => false,
        }
    }

    /// The command in force at a state (for trace rows).
    fn command_at(&self, servo: &LoopServo<F, C, P, N>, s: &State<N>, held: Option<VecN<N>>) -> VecN<N> {
        let (q, qd) = split(s);
        held.unwrap_or_else(|| self.continuous_command(servo, q, qd))
    }

    fn sample_at(
        &self,
        t: f64,
        s: &State<N>,
        command: VecN<N>,
    ) -> (Sample<N>, fovservo::camera_map::LimitValues) {
        let (q, qd) = split(s);
        let x = self.plant.feature_point(q);
        let v = if self.plant.order() == 1 {
            command
        } else {
            self.plant.feature_velocity(q, qd)
        };
        let rig = self.truth.rig().seen(&self.camera);
        let y = rig.image(x).unwrap_or_else(|_| VecN::<N>::repeat(f64::NAN));
        let phi = self.truth.value(x).ok();
        let margins = rig.image_margins(y);
        let energy = match self.law {
            ServoLaw::NfSecond(l) => phi.map(|p| {
                l.certificate_from(p, 0.5 * qd.dot(&(self.plant.mass_matrix(q) * qd)))
                    .energy
            }),
            _ => None,
        };
        let sample = Sample {
            t,
            q,
            x,
            v,
            y,
            phi,
            margin: margins.iter().copied().fold(f64::INFINITY, f64::min),
            command,
            energy,
        };
        (sample, margins)
    }

    /// Runs one start to its end, streaming samples to `observer`.
    ///
    /// # Errors
    /// [`RunError::BadStart`] when the start cannot be put on the plant,
    /// [`RunError::Interrupted`] on a stop request. An integration that
    /// fails is an outcome of the run ([`Outcome::IntegrationFailed`]).
    pub fn run(&self, start: Start<N>, observer: &mut impl Observer<N>) -> Result<RunResult<N>, RunError> {
        if !start
            .point
            .iter()
            .chain(start.velocity.iter())
            .all(|v| v.is_finite())
        {
            return Err(RunError::BadStart("the start is not finite".into()));
        }
        let plant = self.plant;
        let q0 = plant
            .configuration(start.point)
            .ok_or_else(|| RunError::BadStart(format!("the arm cannot reach {}", fmt(start.point))))?;
        let qd0 = if plant.order() == 1 {
            VecN::<N>::zeros()
        } else {
            plant
                .configuration_velocity(q0, start.velocity)
                .ok_or_else(|| RunError::BadStart("the arm is singular at the start".into()))?
        };
        let certificate = match self.law {
            ServoLaw::NfSecond(l) => l.certificate(&self.truth, &plant, q0, qd0).ok(),
            _ => None,
        };
        if let (Some(margin), ServoLaw::NfSecond(l), Some(c)) =
            (self.settings.alpha_per_start, self.law, certificate)
        {
            let kinetic = 0.5 * qd0.dot(&(plant.mass_matrix(q0) * qd0));
            let raised = (!c.holds())
                .then(|| l.certifying_alpha(c.phi, kinetic, margin))
                .flatten()
                .and_then(|alpha| l.with_alpha(alpha).ok());
            if let Some(law) = raised {
                let lp = Self {
                    law: ServoLaw::NfSecond(law),
                    settings: Settings {
                        alpha_per_start: None,
                        ..self.settings
                    },
                    ..*self
                };
                let mut r = lp.run(start, observer)?;
                r.metrics.raised_alpha = Some(law.alpha());
                return Ok(r);
            }
        }
        let goal_image = self.truth.image_nf().goal();
        let goal_point = self.truth.goal_point();
        let settings = self.settings;
        // What both cameras truly see (a stereo pair's row offset narrows it).
        let seen = self.truth.rig().seen(&self.camera);
        let rig = &seen;
        let limits = rig.limits();
        let mut state = State::<N>::from_columns(&[q0, qd0]);
        let mut ode = Dopri5::new(0.0, state, settings.ode);
        let mut frames = Frames::<N, C>::new(settings.seed);
        let mut servo = self.servo();
        let sampling = self.camera.sampling;
        let period = sampling.map(|s| 1.0 / s.rate);
        let mut held: Option<VecN<N>> = None;
        let mut next_frame = f64::INFINITY;
        let image_margin_count = limits.iter().filter(|l| !l.is_behind()).count();
        let mut metrics = Metrics::new(image_margin_count, certificate);
        let mut recorder = Recorder::new();
        let converged = |s: &Sample<N>| {
            (s.y - goal_image).norm() <= settings.goal_tolerance
                && (plant.order() == 1 || s.v.norm() <= settings.speed_tolerance)
        };
        let mut take_frame = |t: f64, state: &State<N>, servo: &mut LoopServo<F, C, P, N>| {
            let (q, qd) = split(state);
            let y = rig.image(plant.feature_point(q)).ok();
            let s = sampling.expect("frames are taken with a sampled camera");
            frames.frame(
                Shot {
                    t,
                    y,
                    joints: Joints { q, q_dot: qd },
                },
                &self.camera,
                &s,
                servo,
            )
        };

        if let Some(p) = period {
            held = Some(take_frame(0.0, &state, &mut servo));
            next_frame = p;
        }

        let (first, m) = self.sample_at(0.0, &state, self.command_at(&servo, &state, held));
        observer.sample(&first);
        let dense = observer.wants_dense();
        if dense {
            observer.dense(&first);
        }
        recorder.record(&mut metrics, &first, &m, true);
        let mut last = first;
        if converged(&first) {
            metrics.time_to_converge = Some(0.0);
        }
        let mut next_sample_index: u64 = 1;
        let mut exit: Option<Exit<N>> = None;
        let mut outcome = None;
        let mut prev_x = first.x;
        let mut failure = None;
        let budget = settings
            .max_steps
            .unwrap_or_else(|| step_budget(&settings, sampling.map(|s| s.rate)));

        'outer: while ode.t() < settings.t_end {
            let stop = next_frame.min(settings.t_end);
            let rhs = Rhs {
                lp: self,
                servo: &servo,
                held,
            };
            let step: Step<N, 2> = match ode.step(&rhs, stop) {
                Ok(step) => step,
                Err(e) => {
                    failure = Some(Failure::Ode(e));
                    break 'outer;
                }
            };
            metrics.steps += 1;
            if metrics.steps > budget {
                failure = Some(Failure::TooManySteps {
                    t: step.t1,
                    steps: metrics.steps,
                });
            }
            if crate::interrupt::requested() {
                return Err(RunError::Interrupted { t: ode.t() });
            }
            // Event location on the dense output.
            let values_at = |t: f64| {
                let s = step.at(t);
                rig.limit_values(plant.feature_point(s.column(0).into_owned()))
            };
            let crossed = events::outside(&values_at(step.t1), limits.len())
                || events::outside(&values_at(0.5 * (step.t0 + step.t1)), limits.len());
            let t_stop_step = crossed.then(|| events::locate_crossing(&step, limits, values_at));
            let t_hi = t_stop_step.map_or(step.t1, |(t, _)| t);
            if dense {
                for j in 1..=DENSE_PER_STEP {
                    let t = step.t0 + (t_hi - step.t0) * (j as f64 / DENSE_PER_STEP as f64);
                    let t = if j == DENSE_PER_STEP { t_hi } else { t };
                    let s = step.at(t);
                    observer.dense(&self.sample_at(t, &s, self.command_at(&servo, &s, held)).0);
                }
            }
            // The first time within tolerance, located on the dense output
            // between the last time checked (not converged) and `t` (like
            // the FOV events), rather than read off the sample grid.
            let mut checked = step.t0;
            let locate = |lo: f64, hi: f64| {
                let at = |t: f64| {
                    let s = step.at(t);
                    converged(&self.sample_at(t, &s, self.command_at(&servo, &s, held)).0)
                };
                events::bisect_first(lo, hi, at)
            };
            // Samples inside this step.
            loop {
                let ts = next_sample_index as f64 * settings.sample_dt;
                if ts > t_hi + 1e-12 || ts > settings.t_end + 1e-12 {
                    break;
                }
                let ts = ts.min(t_hi);
                let s = step.at(ts);
                let (smp, m) = self.sample_at(ts, &s, self.command_at(&servo, &s, held));
                metrics.path_length += (smp.x - prev_x).norm();
                prev_x = smp.x;
                observer.sample(&smp);
                recorder.record(&mut metrics, &smp, &m, true);
                if metrics.time_to_converge.is_none() {
                    if converged(&smp) {
                        metrics.time_to_converge = Some(locate(checked, ts));
                    } else {
                        checked = ts;
                    }
                }
                last = smp;
                next_sample_index += 1;
            }
            if let Some((t_event, which)) = t_stop_step {
                let s = step.at(t_event);
                let (smp, m) = self.sample_at(t_event, &s, self.command_at(&servo, &s, held));
                metrics.path_length += (smp.x - prev_x).norm();
                if (smp.t - last.t).abs() > 1e-12 {
                    observer.sample(&smp);
                }
                recorder.record(&mut metrics, &smp, &m, true);
                last = smp;
                exit = Some(Exit {
                    t: t_event,
                    x: smp.x,
                    y: smp.y,
                    limit: which,
                });
                outcome = Some(if which.is_behind() {
                    Outcome::BehindCamera
                } else {
                    Outcome::LeftFov
                });
                break 'outer;
            }
            state = step.y1;
            if period.is_none() && self.law.is_optimising() && self.continuous_solve_failed(&servo, &state) {
                metrics.failed_solves += 1;
            }
            // Convergence at the step end. The command there is only needed as
            // the kinematic plant's velocity, which the integrator already has
            // (first same as last); a second-order torque is left to the samples.
            let end_command = match (plant.order(), ode.derivative()) {
                (1, Some(d)) => d.column(0).into_owned(),
                (1, None) => self.command_at(&servo, &state, held),
                _ => VecN::<N>::zeros(),
            };
            let (end, m) = self.sample_at(step.t1, &state, end_command);
            metrics.path_length += (end.x - prev_x).norm();
            prev_x = end.x;
            recorder.record(&mut metrics, &end, &m, plant.order() == 1);
            let done = converged(&end);
            if done && metrics.time_to_converge.is_none() {
                metrics.time_to_converge = Some(locate(checked, step.t1));
            }
            if done && settings.stop_on_goal {
                // The closing row carries the command in force there (the
                // step-end sample of a second-order plant left it out).
                let end = if plant.order() == 1 {
                    end
                } else {
                    self.sample_at(step.t1, &state, self.command_at(&servo, &state, held))
                        .0
                };
                if (end.t - last.t).abs() > 1e-12 {
                    observer.sample(&end);
                }
                last = end;
                outcome = Some(Outcome::Converged);
                break 'outer;
            }
            last = if (end.t - last.t).abs() <= 1e-12 {
                last
            } else {
                end
            };
            if failure.is_some() {
                break 'outer;
            }
            if let Some(p) = period {
                if ode.t() >= next_frame - 1e-12 && ode.t() < settings.t_end {
                    held = Some(take_frame(next_frame, &state, &mut servo));
                    ode.reset(state);
                    next_frame += p;
                }
            }
        }
        if outcome.is_some() {
            // The step over the budget ended the run at an event or the goal.
            failure = None;
        }
        if failure.is_some() {
            // The state where the integrator stopped closes the trace.
            let y_end = ode.y();
            let (end, m) = self.sample_at(ode.t(), &y_end, self.command_at(&servo, &y_end, held));
            if (end.t - last.t).abs() > 1e-12 && end.y.iter().all(|v| v.is_finite()) {
                observer.sample(&end);
                recorder.record(&mut metrics, &end, &m, true);
                last = end;
            }
            outcome = Some(Outcome::IntegrationFailed);
        }
        // The final time as a trace row, when it is not a sample time.
        if outcome.is_none() {
            let y_end = ode.y();
            let (end, _) = self.sample_at(ode.t(), &y_end, self.command_at(&servo, &y_end, held));
            if (end.t - last.t).abs() > 1e-12 {
                observer.sample(&end);
            }
            last = end;
            outcome = Some(if converged(&last) {
                Outcome::Converged
            } else {
                Outcome::TimeLimit
            });
        }
        metrics.dropped_frames = frames.dropped;
        metrics.failed_solves += frames.failed_solves;
        metrics.max_row_disagreement_px = frames.max_row_disagreement;
        metrics.shield = frames.shield.finish();
        let straight = (start.point - goal_point).norm();
        metrics.path_ratio = if straight > 0.0 {
            metrics.path_length / straight
        } else {
            1.0
        };
        Ok(RunResult {
            outcome: outcome.unwrap_or(Outcome::TimeLimit),
            exit,
            last,
            goal_point,
            metrics,
            failure,
        })
    }
}

/// Whether a dropped frame's reason is an optimisation-based law's failed
/// solve (infeasible, or the solver stopped without an answer).
pub(crate) fn is_failed_solve(reason: &fovservo::FrameError) -> bool {
    matches!(
        reason,
        fovservo::FrameError::Core(fovservo::Error::Infeasible { .. } | fovservo::Error::SolverFailed { .. })
    )
}

fn fmt<const N: usize>(v: VecN<N>) -> String {
    let parts: Vec<String> = v.iter().map(|c| c.to_string()).collect();
    format!("[{}]", parts.join(", "))
}
