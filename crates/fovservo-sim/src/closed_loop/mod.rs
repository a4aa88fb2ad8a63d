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
//! | `trace` | samples and the observers that receive them |
//! | `outcome` | how a run ended, failures, errors |
//! | `driver` | one run: the integrator from frame to frame, events, samples, the outcome |
//! | this | the loop's parts, its settings, starts and results |

mod camera;
mod driver;
mod frames;
mod metrics;
mod outcome;
mod trace;

pub use camera::{CameraModel, Measured, Sampling, SimulatedPair};
pub use metrics::{Metrics, ShieldReport};
pub use outcome::{Exit, Failure, FailureKind, Outcome, RunError, RunResult};
pub use trace::{DenseTrace, Observer, Sample, DENSE_PER_STEP};

use fovservo::control::SafeImage;
use fovservo::{Joints, NavigationFunction, Pullback, Rig, Servo, ServoLaw, VecN};
use nalgebra::SMatrix;

use crate::ode::Tolerances;
use crate::plant::{Plant, PlantModel};
use frames::FrameOf;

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

fn split<const N: usize>(s: &State<N>) -> (VecN<N>, VecN<N>) {
    (s.column(0).into_owned(), s.column(1).into_owned())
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
        let (q0, qd0) = self.initial_state(start)?;
        let certificate = match self.law {
            ServoLaw::NfSecond(l) => l.certificate(&self.truth, &self.plant, q0, qd0).ok(),
            _ => None,
        };
        if let Some((lp, alpha)) = self.with_certifying_alpha(certificate, q0, qd0) {
            let mut r = lp.run(start, observer)?;
            r.metrics.raised_alpha = Some(alpha);
            return Ok(r);
        }
        driver::Driver::new(self, observer, q0, qd0, certificate).run(start)
    }

    /// The plant's state `(q, q̇)` at a start.
    fn initial_state(&self, start: Start<N>) -> Result<(VecN<N>, VecN<N>), RunError> {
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
        Ok((q0, qd0))
    }

    /// With [`Settings::alpha_per_start`], the loop whose second-order NF
    /// law has α raised to certify a start whose certificate fails (and that
    /// α); `None` when the law's own α serves or cannot be raised.
    fn with_certifying_alpha(
        &self,
        certificate: Option<fovservo::Certificate>,
        q0: VecN<N>,
        qd0: VecN<N>,
    ) -> Option<(Self, f64)> {
        let (Some(margin), ServoLaw::NfSecond(l), Some(c)) =
            (self.settings.alpha_per_start, self.law, certificate)
        else {
            return None;
        };
        if c.holds() {
            return None;
        }
        let kinetic = 0.5 * qd0.dot(&(self.plant.mass_matrix(q0) * qd0));
        let law = l
            .certifying_alpha(c.phi, kinetic, margin)
            .and_then(|alpha| l.with_alpha(alpha).ok())?;
        let lp = Self {
            law: ServoLaw::NfSecond(law),
            settings: Settings {
                alpha_per_start: None,
                ..self.settings
            },
            ..*self
        };
        Some((lp, law.alpha()))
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
