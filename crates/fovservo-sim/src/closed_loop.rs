//! The closed loop: camera → controller → plant, integrated with event
//! location.
//!
//! ```text
//! true state (q, q̇) ──fk──► x ──true rig──► y ──camera──► ŷ (noise, pixels, calibration)
//!        ▲                                                   │
//!        └────── plant ◄── u or τ ◄── law(ŷ, Dc_cal(ĉ⁻¹(ŷ)), q, q̇) ◄┘
//! ```
//!
//! * **Continuous**: the law reads ŷ inside the ODE right-hand side.
//! * **Sampled**: at each frame `t_k = k/rate` the camera measures; the
//!   command computed from the frame `latency` frames earlier is held
//!   (zero-order hold) until the next frame.
//!
//! Events are located on the integrator's dense output by bisection: the
//! first crossing of any FOV limit (`a − y_min b = 0` or `y_max b − a = 0` in
//! a camera's frame, the same sign as `y − y_min` in front of it) or of a
//! camera's pinhole plane (`b = 0`). The run ends there, at the goal (image
//! error and speed below tolerance, when `stop_on_goal`), or at `t_end`.

use std::collections::VecDeque;

use fovservo::control::{PolytopeNf, ShieldEvent};
use fovservo::{Classical, FirstOrder, Mat2, Pullback, PulledBack, Rig, SecondOrder, Vec2};
use nalgebra::SVector;

use crate::noise::Gaussian;
use crate::ode::{Dopri5, OdeError, Step, System, Tolerances};
use crate::plant::Plant;

/// The ODE state `[q1, q2, q̇1, q̇2]` (the kinematic plant leaves q̇ at 0).
pub type State = SVector<f64, 4>;

/// The control law of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// NF, first order (kinematic plant).
    NfFirst(FirstOrder),
    /// NF, second order (point mass or arm).
    NfSecond(SecondOrder),
    /// Classical IBVS velocity law (kinematic plant).
    ClassicalFirst(Classical),
    /// Computed-torque tracking of the classical velocity command (point mass
    /// or arm): `τ = M(q) k_v (u_c − q̇) + C(q, q̇) q̇ + g(q)` with
    /// `u_c = −λ J⁺ (y − y*)`, so that `q̈ = k_v (u_c − q̇)`.
    ClassicalTracking {
        /// The velocity law u_c.
        law: Classical,
        /// Velocity-tracking gain k_v [1/s].
        tracking_gain: f64,
        /// Per-axis torque limits.
        torque_limit: Option<Vec2>,
    },
    /// Classical IBVS used as a force with damping (point mass or arm).
    ClassicalSecond {
        /// The law.
        law: Classical,
        /// Damping B.
        damping: Mat2,
        /// Per-axis torque limits.
        torque_limit: Option<Vec2>,
    },
}

impl Law {
    /// 1 or 2.
    pub fn order(&self) -> u8 {
        match self {
            Law::NfFirst(_) | Law::ClassicalFirst(_) => 1,
            _ => 2,
        }
    }

    /// A short name, as in reports: `nf-first-order`, `classical-velocity`, ….
    pub fn name(&self) -> &'static str {
        match self {
            Law::NfFirst(_) => "nf-first-order",
            Law::NfSecond(_) => "nf-second-order",
            Law::ClassicalFirst(_) => "classical-velocity",
            Law::ClassicalSecond { .. } => "classical-pd",
            Law::ClassicalTracking { .. } => "classical-ct",
        }
    }
}

/// A sampled camera: frame rate, latency, noise and quantization.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Frame rate [Hz].
    pub rate: f64,
    /// Latency [frames].
    pub latency: usize,
    /// Gaussian pixel noise σ [px].
    pub noise_px: f64,
    /// Round each measurement to the pixel grid.
    pub quantize: bool,
}

/// How the camera measures and how the controller interprets it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// `None`: continuous and exact (up to calibration).
    pub sampling: Option<Sampling>,
    /// Pixel intrinsics of both cameras (focal length, principal point, width).
    pub intrinsics: Option<fovservo::Intrinsics>,
    /// The controller's focal length over the true one (1 = exact).
    pub focal_scale: f64,
}

impl Default for CameraModel {
    fn default() -> Self {
        Self {
            sampling: None,
            intrinsics: None,
            focal_scale: 1.0,
        }
    }
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// End time [s].
    pub t_end: f64,
    /// Trace sampling period [s].
    pub sample_dt: f64,
    /// Stop when the goal is reached.
    pub stop_on_goal: bool,
    /// Image error ‖y − y*‖ that counts as converged.
    pub goal_tolerance: f64,
    /// Feature speed [m/s] below which a second-order run counts as at rest.
    pub speed_tolerance: f64,
    /// Integrator tolerances.
    pub ode: Tolerances,
    /// Noise seed.
    pub seed: u64,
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
        }
    }
}

/// A start: feature point and its world velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    /// Feature point [m].
    pub point: Vec2,
    /// Feature velocity [m/s].
    pub velocity: Vec2,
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
}

impl Outcome {
    /// The name used in reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Converged => "converged",
            Outcome::LeftFov => "left_fov",
            Outcome::BehindCamera => "behind_camera",
            Outcome::TimeLimit => "time_limit",
        }
    }

    /// The outcome of a name written by [`Outcome::as_str`].
    pub fn parse(name: &str) -> Option<Self> {
        [
            Outcome::Converged,
            Outcome::LeftFov,
            Outcome::BehindCamera,
            Outcome::TimeLimit,
        ]
        .into_iter()
        .find(|o| o.as_str() == name)
    }
}

/// The located FOV exit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit {
    /// Time [s].
    pub t: f64,
    /// Feature point.
    pub x: Vec2,
    /// Image (normalised); meaningless behind a camera.
    pub y: Vec2,
    /// Which limit: `y1<ymin`, `y1>ymax`, `y2<ymin`, `y2>ymax`, `behind camera 1|2`.
    pub limit: &'static str,
}

/// One trace sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// Configuration q (= x for point plants).
    pub q: Vec2,
    /// Feature point x.
    pub x: Vec2,
    /// Feature velocity.
    pub v: Vec2,
    /// True image y.
    pub y: Vec2,
    /// φ(x) on the true rig (`None` outside the NF's domain).
    pub phi: Option<f64>,
    /// Smallest normalised FOV margin (negative outside).
    pub margin: f64,
    /// The command (velocity or torque) in force.
    pub command: Vec2,
    /// `E = αφ + ½q̇ᵀMq̇` for the NF second-order law.
    pub energy: Option<f64>,
}

/// Receives the trace; `()` ignores it.
pub trait Observer {
    /// A sample at a multiple of `sample_dt` (and the final time).
    fn sample(&mut self, _sample: &Sample) {}
}

impl Observer for () {}

impl Observer for Vec<Sample> {
    fn sample(&mut self, s: &Sample) {
        self.push(*s);
    }
}

/// Per-run metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// First time the goal tolerance was met.
    pub time_to_converge: Option<f64>,
    /// Minimum of each margin `[y1 − ymin1, ymax1 − y1, y2 − ymin2, ymax2 − y2]`.
    pub min_margins: [f64; 4],
    /// Minimum of `1 − φ` (`None` if φ was ever undefined).
    pub min_one_minus_phi: Option<f64>,
    /// Feature path length [m].
    pub path_length: f64,
    /// Path length over the straight-line distance start → goal.
    pub path_ratio: f64,
    /// Peak feature speed [m/s].
    pub peak_speed: f64,
    /// Peak ‖command‖ (torque for second order).
    pub peak_command: f64,
    /// The energy certificate at the start (NF second order).
    pub certificate: Option<fovservo::Certificate>,
    /// Largest rise of E between two checks (≤ integration error when the law is exact).
    pub max_energy_rise: Option<f64>,
    /// Frames whose measurement the law could not use (sampled camera).
    pub dropped_frames: usize,
    /// What the sampled-data shield did, when it ran.
    pub shield: Option<ShieldReport>,
    /// Accepted integration steps.
    pub steps: usize,
}

/// What the sampled-data shield did over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShieldReport {
    /// Frames the shield saw.
    pub frames: usize,
    /// Frames it scaled (factor < 1).
    pub scaled: usize,
    /// The smallest factor.
    pub min_factor: f64,
    /// The mean factor.
    pub mean_factor: f64,
    /// Frames whose command kept every position in the shrunk safe set but
    /// not the energy bound below the certified level
    /// ([`fovservo::control::ShieldEvent::EnergyNotKept`]).
    pub energy_not_kept: usize,
    /// Frames with no command that keeps every position in the shrunk safe
    /// set ([`fovservo::control::ShieldEvent::NoSafeCommand`]); the least
    /// violating one was applied, without a guarantee.
    pub no_safe_command: usize,
    /// The time of the first frame with no safe command [s].
    pub first_no_safe_command: Option<f64>,
}

/// Running statistics of the shield's factors.
#[derive(Default)]
pub(crate) struct ShieldStats {
    frames: usize,
    scaled: usize,
    min: f64,
    sum: f64,
    energy_not_kept: usize,
    no_safe_command: usize,
    first_no_safe_command: Option<f64>,
}

impl ShieldStats {
    /// Records one frame at time `t`: the factor when the shield ran, and its event.
    pub(crate) fn add(&mut self, t: f64, factor: Option<f64>, event: Option<ShieldEvent>) {
        match event {
            Some(ShieldEvent::EnergyNotKept { .. }) => self.energy_not_kept += 1,
            Some(ShieldEvent::NoSafeCommand { .. }) => {
                self.no_safe_command += 1;
                self.first_no_safe_command.get_or_insert(t);
            }
            _ => {}
        }
        if let Some(f) = factor {
            if self.frames == 0 {
                self.min = f;
            }
            self.frames += 1;
            self.scaled += usize::from(f < 1.0);
            self.min = self.min.min(f);
            self.sum += f;
        }
    }

    pub(crate) fn finish(&self) -> Option<ShieldReport> {
        (self.frames > 0).then(|| ShieldReport {
            frames: self.frames,
            scaled: self.scaled,
            min_factor: self.min,
            mean_factor: self.sum / self.frames as f64,
            energy_not_kept: self.energy_not_kept,
            no_safe_command: self.no_safe_command,
            first_no_safe_command: self.first_no_safe_command,
        })
    }
}

/// Everything a run produced but its trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunResult {
    /// How it ended.
    pub outcome: Outcome,
    /// The located exit, if any.
    pub exit: Option<Exit>,
    /// The final sample.
    pub last: Sample,
    /// The goal point x* on the true rig.
    pub goal_point: Vec2,
    /// Metrics.
    pub metrics: Metrics,
}

/// Why a run could not be carried out at all.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// The start is not a valid state.
    BadStart(String),
    /// The integrator failed.
    Integration(OdeError),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::BadStart(m) => write!(f, "invalid start: {m}"),
            RunError::Integration(e) => write!(f, "integration failed: {e:?}"),
        }
    }
}

impl std::error::Error for RunError {}

/// A closed loop ready to run: the true rig, the controller's (calibrated)
/// pullback, the true pullback for metrics, the plant and the law.
#[derive(Debug, Clone, Copy)]
pub struct ClosedLoop<F> {
    /// The NF on the true rig (metrics, energy).
    pub truth: Pullback<F>,
    /// The NF on the controller's calibrated rig.
    pub controller: Pullback<F>,
    /// The plant.
    pub plant: Plant,
    /// The law.
    pub law: Law,
    /// The camera model.
    pub camera: CameraModel,
    /// Settings.
    pub settings: Settings,
    /// The sampled-data shield (first-order laws, sampled camera).
    pub shield: Option<fovservo::control::Shield>,
}

/// The sampled camera's memory: measurements waiting out the latency, the
/// commands applied since the oldest of them, the noise source.
struct FrameState {
    measurements: VecDeque<Option<Vec2>>,
    /// Predicted displacement of each hold since the oldest waiting measurement.
    applied: VecDeque<Vec2>,
    rng: Gaussian,
}

/// What one frame decided.
struct FrameCommand {
    command: Vec2,
    dropped: bool,
    /// The shield's factor, when it ran.
    factor: Option<f64>,
    /// The shield's event, when it could not certify the command.
    event: Option<ShieldEvent>,
}

const LIMIT_NAMES: [&str; 6] = [
    "y1<ymin",
    "y1>ymax",
    "y2<ymin",
    "y2>ymax",
    "behind camera 1",
    "behind camera 2",
];

/// Event functions: FOV half-planes of both cameras, then both depths,
/// each normalised so that it reads as a normalised-image margin times depth.
fn event_values(rig: &Rig, x: Vec2) -> [f64; 6] {
    let mut g = [0.0; 6];
    for (i, cam) in rig.cameras().iter().enumerate() {
        let p = cam.point_in_cam(x);
        g[2 * i] = p[0] - cam.fov.min() * p[1];
        g[2 * i + 1] = cam.fov.max() * p[1] - p[0];
        g[4 + i] = p[1];
    }
    g
}

fn margins(rig: &Rig, y: Vec2) -> [f64; 4] {
    let [f1, f2] = rig.fovs();
    [y[0] - f1.min(), f1.max() - y[0], y[1] - f2.min(), f2.max() - y[1]]
}

struct Rhs<'a, F> {
    lp: &'a ClosedLoop<F>,
    /// `Some(command)`: held (sampled camera); `None`: computed from the state.
    held: Option<Vec2>,
}

impl<F: PolytopeNf<2>> System<4> for Rhs<'_, F> {
    fn rhs(&self, _t: f64, s: &State) -> Option<State> {
        let q = Vec2::new(s[0], s[1]);
        let qd = Vec2::new(s[2], s[3]);
        // Outside the NF's domain (or behind a camera) the law has nothing to
        // say; the loop applies the same fallback as for an unusable frame.
        // The right-hand side is then defined everywhere, so a start whose
        // energy certificate fails integrates through its FOV exit, where
        // the event is located.
        let command = match self.held {
            Some(c) => c,
            None => self
                .lp
                .measure_exact(q)
                .and_then(|y_hat| self.lp.command(y_hat, q, qd).ok())
                .unwrap_or_else(|| self.lp.fallback(q, qd)),
        };
        Some(self.lp.derivative(q, qd, command))
    }
}

impl<F: PolytopeNf<2>> ClosedLoop<F> {
    /// The state derivative under a command.
    fn derivative(&self, q: Vec2, qd: Vec2, command: Vec2) -> State {
        if self.plant.order() == 1 {
            State::new(command[0], command[1], 0.0, 0.0)
        } else {
            let a = self.plant.acceleration(q, qd, command);
            State::new(qd[0], qd[1], a[0], a[1])
        }
    }

    /// The measurement without noise: `ŷ = y / focal_scale` (a wrong focal
    /// length scales normalised coordinates about the principal point).
    fn measure_exact(&self, q: Vec2) -> Option<Vec2> {
        let y = self.truth.rig().image(self.plant.feature_point(q)).ok()?;
        Some(y / self.camera.focal_scale)
    }

    /// A sampled measurement: pixel noise, quantization, calibration.
    fn measure_frame(&self, q: Vec2, rng: &mut Gaussian) -> Option<Vec2> {
        let y = self.truth.rig().image(self.plant.feature_point(q)).ok()?;
        let Some(k) = self.camera.intrinsics else {
            return Some(y / self.camera.focal_scale);
        };
        let s = self
            .camera
            .sampling
            .expect("measure_frame is only used with a sampled camera");
        let mut out = Vec2::zeros();
        for i in 0..2 {
            let mut u = k.to_pixel(y[i]) + s.noise_px * rng.normal();
            if s.quantize {
                u = u.round();
            }
            // The controller normalises with its own (calibrated) focal length.
            out[i] = (u - k.principal) / (k.focal * self.camera.focal_scale);
        }
        Some(out)
    }

    /// The law's command from a measurement ŷ and the joint state.
    ///
    /// # Errors
    /// A core error when ŷ does not triangulate, is outside the NF's domain,
    /// or a Jacobian is singular.
    pub fn command(&self, y_hat: Vec2, q: Vec2, qd: Vec2) -> Result<Vec2, fovservo::Error> {
        let rig = self.controller.rig();
        let x_hat = rig.triangulate(y_hat)?;
        let dc = rig.jacobian(x_hat)?;
        let j_fk = self.plant.feature_jacobian(q);
        match self.law {
            Law::NfFirst(law) => {
                let (phi, grad_image) = self.controller.image_nf().value_and_gradient(&y_hat)?;
                law.command_from(&PulledBack {
                    y: y_hat,
                    dc,
                    phi,
                    grad_image,
                    grad_task: dc.transpose() * grad_image,
                })
            }
            Law::NfSecond(law) => {
                let (phi, grad_image) = self.controller.image_nf().value_and_gradient(&y_hat)?;
                let grad_q = j_fk.transpose() * (dc.transpose() * grad_image) * law.gradient_scale(phi);
                law.torque_from(grad_q, qd, self.plant.gravity(q))
            }
            Law::ClassicalFirst(law) => law.velocity(y_hat, dc),
            Law::ClassicalSecond {
                law,
                damping,
                torque_limit,
            } => law.force(y_hat, dc * j_fk, qd, damping, self.plant.gravity(q), torque_limit),
            Law::ClassicalTracking {
                law,
                tracking_gain,
                torque_limit,
            } => {
                let u = law.velocity(y_hat, dc * j_fk)?;
                let tau = self.plant.mass_matrix(q) * ((u - qd) * tracking_gain)
                    + self.plant.bias_force(q, qd)
                    + self.plant.gravity(q);
                let tau = fovservo::control::saturate::per_axis(tau, torque_limit);
                if tau.iter().all(|v| v.is_finite()) {
                    Ok(tau)
                } else {
                    Err(fovservo::Error::NotRepresentable {
                        what: "the computed torque",
                    })
                }
            }
        }
    }

    /// One camera frame: measure, wait out the latency, compute the command,
    /// and (with the shield) predict the current position from the delayed
    /// measurement and the commands applied since, evaluate the law there
    /// (latency compensation) and scale the command to keep the predicted
    /// image inside.
    fn frame(&self, state: &State, f: &mut FrameState) -> FrameCommand {
        let q = Vec2::new(state[0], state[1]);
        let qd = Vec2::new(state[2], state[3]);
        let latency = self.camera.sampling.map_or(0, |s| s.latency);
        f.measurements.push_back(self.measure_frame(q, &mut f.rng));
        let y = if f.measurements.len() > latency {
            f.measurements.pop_front().flatten()
        } else {
            None
        };
        let out = match (self.shield, y, self.law) {
            (Some(shield), Some(y), Law::NfSecond(law)) => {
                // Point mass: predict the current position from the delayed
                // measurement and the holds since, evaluate the NF term there,
                // and let the shield scale it.
                let rig = self.controller.rig();
                let moved = f.applied.iter().fold(Vec2::zeros(), |a, d| a + d);
                let at = rig
                    .triangulate(y)
                    .ok()
                    .and_then(|x| self.controller.evaluate(x + moved).ok());
                match at {
                    Some(at) => {
                        let nf_force = -(self.plant.feature_jacobian(q).transpose() * at.grad_task)
                            * (law.alpha() * law.gradient_scale(at.phi));
                        let rest = -(law.damping() * qd) + self.plant.gravity(q);
                        let limit = law.torque_limit();
                        let mass = self.plant.mass_matrix(q)[(0, 0)];
                        let s = shield.scale_force(
                            &self.controller,
                            y,
                            moved,
                            qd,
                            nf_force,
                            rest,
                            &law,
                            mass,
                            |tau| {
                                self.plant.acceleration(
                                    q,
                                    qd,
                                    fovservo::control::saturate::per_axis(tau, limit),
                                )
                            },
                        );
                        let command = fovservo::control::saturate::per_axis(s.command, limit);
                        FrameCommand {
                            command,
                            dropped: false,
                            factor: Some(s.factor),
                            event: s.event,
                        }
                    }
                    None => FrameCommand {
                        command: self.fallback(q, qd),
                        dropped: true,
                        factor: None,
                        event: None,
                    },
                }
            }
            (Some(shield), Some(y), _) => {
                // Latency compensation: the law is evaluated at the predicted
                // current image, then the shield scales the command.
                let rig = self.controller.rig();
                let moved = f.applied.iter().fold(Vec2::zeros(), |a, d| a + d);
                let y_now = rig.triangulate(y).ok().and_then(|x| rig.image(x + moved).ok());
                match y_now.map(|yn| self.command(yn, q, qd)) {
                    Some(Ok(u)) => {
                        let s = shield.scale_velocity(&self.controller, y, moved, u);
                        FrameCommand {
                            command: s.command,
                            dropped: false,
                            factor: Some(s.factor),
                            event: s.event,
                        }
                    }
                    _ => FrameCommand {
                        command: self.fallback(q, qd),
                        dropped: true,
                        factor: None,
                        event: None,
                    },
                }
            }
            (_, y, _) => match y.map(|y| self.command(y, q, qd)) {
                Some(Ok(c)) => FrameCommand {
                    command: c,
                    dropped: false,
                    factor: None,
                    event: None,
                },
                _ => FrameCommand {
                    command: self.fallback(q, qd),
                    dropped: true,
                    factor: None,
                    event: None,
                },
            },
        };
        if latency > 0 {
            // The displacement this frame's hold will make, as the controller
            // predicts it from its plant model (exact for the kinematic plant
            // and a frictionless point mass).
            let h = self.camera.sampling.map_or(0.0, |s| 1.0 / s.rate);
            let displacement = if self.plant.order() == 1 {
                out.command * h
            } else {
                qd * h + self.plant.acceleration(q, qd, out.command) * (0.5 * h * h)
            };
            f.applied.push_back(displacement);
            while f.applied.len() > latency {
                f.applied.pop_front();
            }
        }
        out
    }

    /// The fallback when a measurement cannot be used: stop (first order), or
    /// damping and gravity compensation only (second order).
    fn fallback(&self, q: Vec2, qd: Vec2) -> Vec2 {
        if self.plant.order() == 1 {
            Vec2::zeros()
        } else {
            let damping = match self.law {
                Law::NfSecond(l) => l.damping(),
                Law::ClassicalSecond { damping, .. } => damping,
                Law::ClassicalTracking { tracking_gain, .. } => self.plant.mass_matrix(q) * tracking_gain,
                _ => Mat2::identity(),
            };
            -damping * qd + self.plant.gravity(q)
        }
    }

    fn sample_at(&self, t: f64, s: &State, command: Vec2) -> Sample {
        let q = Vec2::new(s[0], s[1]);
        let qd = Vec2::new(s[2], s[3]);
        let x = self.plant.feature_point(q);
        let v = if self.plant.order() == 1 {
            command
        } else {
            self.plant.feature_velocity(q, qd)
        };
        let y = self
            .truth
            .rig()
            .image(x)
            .unwrap_or_else(|_| Vec2::new(f64::NAN, f64::NAN));
        let phi = self.truth.value(x).ok();
        let m = margins(self.truth.rig(), y);
        let energy = match self.law {
            Law::NfSecond(l) => phi.map(|p| {
                l.certificate_from(p, 0.5 * qd.dot(&(self.plant.mass_matrix(q) * qd)))
                    .energy
            }),
            _ => None,
        };
        Sample {
            t,
            q,
            x,
            v,
            y,
            phi,
            margin: m.iter().copied().fold(f64::INFINITY, f64::min),
            command,
            energy,
        }
    }

    /// The command in force at a state (for trace rows).
    fn command_at(&self, s: &State, held: Option<Vec2>) -> Vec2 {
        let q = Vec2::new(s[0], s[1]);
        let qd = Vec2::new(s[2], s[3]);
        held.unwrap_or_else(|| {
            self.measure_exact(q)
                .and_then(|y| self.command(y, q, qd).ok())
                .unwrap_or_else(|| self.fallback(q, qd))
        })
    }

    /// Runs one start to its end, streaming samples to `observer`.
    ///
    /// # Errors
    /// [`RunError::BadStart`] when the start cannot be put on the plant,
    /// [`RunError::Integration`] when the integrator fails.
    pub fn run(&self, start: Start, observer: &mut impl Observer) -> Result<RunResult, RunError> {
        let plant = self.plant;
        let q0 = plant
            .configuration(start.point)
            .ok_or_else(|| RunError::BadStart(format!("the arm cannot reach {}", fmt(start.point))))?;
        let qd0 = if plant.order() == 1 {
            Vec2::zeros()
        } else {
            plant
                .configuration_velocity(q0, start.velocity)
                .ok_or_else(|| RunError::BadStart("the arm is singular at the start".into()))?
        };
        let certificate = match self.law {
            Law::NfSecond(l) => l.certificate(&self.truth, &plant, q0, qd0).ok(),
            _ => None,
        };
        let goal_image = self.truth.image_nf().goal();
        let goal_point = self.truth.goal_point();
        let settings = self.settings;
        let mut state = State::new(q0[0], q0[1], qd0[0], qd0[1]);
        let mut ode = Dopri5::new(0.0, state, settings.ode);
        let mut frames = FrameState {
            measurements: VecDeque::new(),
            applied: VecDeque::new(),
            rng: Gaussian::new(settings.seed),
        };
        let mut shield_stats = ShieldStats::default();
        let frame = self.camera.sampling.map(|s| 1.0 / s.rate);
        let mut held: Option<Vec2> = None;
        let mut next_frame = 0.0;
        let mut dropped = 0;

        let mut metrics = Metrics {
            time_to_converge: None,
            min_margins: [f64::INFINITY; 4],
            min_one_minus_phi: Some(f64::INFINITY),
            path_length: 0.0,
            path_ratio: 1.0,
            peak_speed: 0.0,
            peak_command: 0.0,
            certificate,
            max_energy_rise: None,
            dropped_frames: 0,
            shield: None,
            steps: 0,
        };
        let mut min_energy = f64::INFINITY;
        let record = |metrics: &mut Metrics, s: &Sample, min_energy: &mut f64, with_command: bool| {
            let m = margins(self.truth.rig(), s.y);
            for (best, mi) in metrics.min_margins.iter_mut().zip(m) {
                if mi.is_finite() {
                    *best = best.min(mi);
                }
            }
            metrics.min_one_minus_phi = match (metrics.min_one_minus_phi, s.phi) {
                (Some(a), Some(p)) => Some(a.min(1.0 - p)),
                _ => None,
            };
            metrics.peak_speed = metrics.peak_speed.max(s.v.norm());
            if with_command {
                metrics.peak_command = metrics.peak_command.max(s.command.norm());
            }
            if let Some(e) = s.energy {
                let rise = e - *min_energy;
                if min_energy.is_finite() {
                    metrics.max_energy_rise =
                        Some(metrics.max_energy_rise.unwrap_or(f64::NEG_INFINITY).max(rise));
                }
                *min_energy = min_energy.min(e);
            }
        };
        let converged = |s: &Sample| {
            (s.y - goal_image).norm() <= settings.goal_tolerance
                && (plant.order() == 1 || s.v.norm() <= settings.speed_tolerance)
        };

        if frame.is_some() {
            let f = self.frame(&state, &mut frames);
            held = Some(f.command);
            dropped += usize::from(f.dropped);
            shield_stats.add(0.0, f.factor, f.event);
            next_frame = frame.unwrap_or(f64::INFINITY);
        }

        let first = self.sample_at(0.0, &state, self.command_at(&state, held));
        observer.sample(&first);
        record(&mut metrics, &first, &mut min_energy, true);
        let mut last = first;
        if converged(&first) {
            metrics.time_to_converge = Some(0.0);
        }
        let mut next_sample_index: u64 = 1;
        let mut exit: Option<Exit> = None;
        let mut outcome = None;
        let mut prev_x = first.x;

        'outer: while ode.t() < settings.t_end {
            let stop = match frame {
                Some(_) => next_frame.min(settings.t_end),
                None => settings.t_end,
            };
            let step: Step<4> = ode
                .step(&Rhs { lp: self, held }, stop)
                .map_err(RunError::Integration)?;
            metrics.steps += 1;
            // Event location on the dense output.
            let g1 = event_values(
                self.truth.rig(),
                plant.feature_point(Vec2::new(step.y1[0], step.y1[1])),
            );
            let gm = event_values(
                self.truth.rig(),
                plant.feature_point({
                    let s = step.at(0.5 * (step.t0 + step.t1));
                    Vec2::new(s[0], s[1])
                }),
            );
            let crossed = (0..6).find(|&i| g1[i] < 0.0 || gm[i] < 0.0);
            let t_stop_step = if crossed.is_some() {
                let t_event = locate_event(self, &step);
                Some(t_event)
            } else {
                None
            };
            let t_hi = t_stop_step.map_or(step.t1, |(t, _)| t);
            // Samples inside this step.
            loop {
                let ts = next_sample_index as f64 * settings.sample_dt;
                if ts > t_hi + 1e-12 || ts > settings.t_end + 1e-12 {
                    break;
                }
                let ts = ts.min(t_hi);
                let s = step.at(ts);
                let smp = self.sample_at(ts, &s, self.command_at(&s, held));
                metrics.path_length += (smp.x - prev_x).norm();
                prev_x = smp.x;
                observer.sample(&smp);
                record(&mut metrics, &smp, &mut min_energy, true);
                if metrics.time_to_converge.is_none() && converged(&smp) {
                    metrics.time_to_converge = Some(ts);
                }
                last = smp;
                next_sample_index += 1;
            }
            if let Some((t_event, which)) = t_stop_step {
                let s = step.at(t_event);
                let smp = self.sample_at(t_event, &s, self.command_at(&s, held));
                metrics.path_length += (smp.x - prev_x).norm();
                if (smp.t - last.t).abs() > 1e-12 {
                    observer.sample(&smp);
                }
                record(&mut metrics, &smp, &mut min_energy, true);
                last = smp;
                exit = Some(Exit {
                    t: t_event,
                    x: smp.x,
                    y: smp.y,
                    limit: LIMIT_NAMES[which],
                });
                outcome = Some(if which >= 4 {
                    Outcome::BehindCamera
                } else {
                    Outcome::LeftFov
                });
                break 'outer;
            }
            state = step.y1;
            // Convergence at the step end. The command there is only needed as
            // the kinematic plant's velocity, which the integrator already has
            // (first same as last); a second-order torque is left to the samples.
            let end_command = match (plant.order(), ode.derivative()) {
                (1, Some(d)) => Vec2::new(d[0], d[1]),
                (1, None) => self.command_at(&state, held),
                _ => Vec2::zeros(),
            };
            let end = self.sample_at(step.t1, &state, end_command);
            metrics.path_length += (end.x - prev_x).norm();
            prev_x = end.x;
            record(&mut metrics, &end, &mut min_energy, plant.order() == 1);
            let done = converged(&end);
            if done && metrics.time_to_converge.is_none() {
                metrics.time_to_converge = Some(step.t1);
            }
            if done && settings.stop_on_goal {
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
            if let Some(fp) = frame {
                if ode.t() >= next_frame - 1e-12 && ode.t() < settings.t_end {
                    let f = self.frame(&state, &mut frames);
                    held = Some(f.command);
                    dropped += usize::from(f.dropped);
                    shield_stats.add(ode.t(), f.factor, f.event);
                    ode.reset(state);
                    next_frame += fp;
                }
            }
        }
        // The final time as a trace row, when it is not a sample time.
        if outcome.is_none() {
            let end = self.sample_at(ode.t(), &ode.y(), self.command_at(&ode.y(), held));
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
        metrics.dropped_frames = dropped;
        metrics.shield = shield_stats.finish();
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
        })
    }
}

/// The earliest event crossing in a step, by bisection on the dense output.
fn locate_event<F: PolytopeNf<2>>(lp: &ClosedLoop<F>, step: &Step<4>) -> (f64, usize) {
    let g_at = |t: f64| {
        let s = step.at(t);
        event_values(lp.truth.rig(), lp.plant.feature_point(Vec2::new(s[0], s[1])))
    };
    // Scan the step finely for the first sample with a negative value, then
    // bisect between it and the previous one.
    const SCAN: usize = 16;
    let mut lo = step.t0;
    let mut hi = step.t1;
    for k in 1..=SCAN {
        let t = step.t0 + (step.t1 - step.t0) * k as f64 / SCAN as f64;
        if g_at(t).iter().any(|&v| v < 0.0) {
            hi = t;
            break;
        }
        lo = t;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if g_at(mid).iter().any(|&v| v < 0.0) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let g = g_at(hi);
    let which = (0..6)
        .filter(|&i| g[i] < 0.0)
        .min_by(|&a, &b| g[a].total_cmp(&g[b]))
        .unwrap_or(0);
    (0.5 * (lo + hi), which)
}

fn fmt(v: Vec2) -> String {
    format!("[{}, {}]", v[0], v[1])
}
