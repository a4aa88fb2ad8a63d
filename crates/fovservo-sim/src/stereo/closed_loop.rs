//! The 3-D closed loop: a point (kinematic or point mass) servoed by a
//! rectified stereo pair.
//!
//! ```text
//! X ──stereo camera──► y = (y1, y2, y3) ──law(y, Dc(c⁻¹(y)), Ẋ)──► u or τ ──► plant ──► X
//! ```
//!
//! The camera is continuous and exact, or sampled: at each frame both
//! cameras measure column and row in pixels with Gaussian noise and
//! optional rounding; the two rows are fused as their mean
//! (`StereoRig::fuse_rows`) and their largest disagreement is reported; the
//! command from the frame `latency` frames earlier is held until the next
//! frame, and with the shield it is evaluated at the position predicted from
//! the holds since and scaled to keep the predicted image inside.
//!
//! The run ends at the first crossing of any of the six image limits or of
//! the pinhole plane (located by bisection on the integrator's dense
//! output), at the goal, or at `t_end`, exactly as the planar loop
//! ([`crate::closed_loop`]).

use std::collections::VecDeque;

use fovservo::camera_map::FovLimit;
use fovservo::control::Shield;
use fovservo::servo::{PinholeIntrinsics, Pixel};
use fovservo::stereo::{Mat3, PrismNf, StereoPullback, StereoRig, Vec3};
use fovservo::CameraMap;
use fovservo::{Intrinsics, Joints, Mechanism, NavigationFunction, Servo, StereoCalibration, StereoPixels};
use nalgebra::SVector;

use crate::closed_loop::{Outcome, RunError, Settings, ShieldReport, ShieldStats};
use crate::events;
use crate::noise::Gaussian;
use crate::ode::{Dopri5, Step, System};

/// The ODE state `[X, Ẋ]` (the kinematic plant leaves Ẋ at 0).
pub type State6 = SVector<f64, 6>;

/// The plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StereoPlant {
    /// `Ẋ = u`.
    Kinematic,
    /// `m Ẍ = τ − c Ẋ + m a`.
    PointMass {
        /// m [kg].
        mass: f64,
        /// Viscous friction c [N s/m].
        friction: f64,
        /// Gravity acceleration a [m/s²], in the world.
        gravity: Vec3,
    },
}

impl StereoPlant {
    /// 1 (kinematic) or 2.
    pub fn order(&self) -> u8 {
        match self {
            StereoPlant::Kinematic => 1,
            StereoPlant::PointMass { .. } => 2,
        }
    }

    /// The mass (1 for the kinematic plant).
    pub fn mass(&self) -> f64 {
        match self {
            StereoPlant::Kinematic => 1.0,
            StereoPlant::PointMass { mass, .. } => *mass,
        }
    }

    /// The force that cancels gravity, `−m a`.
    pub fn gravity_force(&self) -> Vec3 {
        match self {
            StereoPlant::Kinematic => Vec3::zeros(),
            StereoPlant::PointMass { mass, gravity, .. } => -gravity * *mass,
        }
    }

    /// Ẍ under a force.
    pub fn acceleration(&self, v: Vec3, tau: Vec3) -> Vec3 {
        match self {
            StereoPlant::Kinematic => Vec3::zeros(),
            StereoPlant::PointMass {
                mass,
                friction,
                gravity,
            } => (tau - v * *friction) / *mass + gravity,
        }
    }
}

/// The law of a 3-D run: the servo's law.
pub type StereoLaw = fovservo::ServoLaw<3>;

/// The measurement-first servo the 3-D loop runs.
pub type StereoServo = Servo<PrismNf, StereoRig, StereoCalibration, StereoPlant, 3>;

/// The plant as the controller's model (`q = X`, `J_fk = I`).
impl Mechanism<3> for StereoPlant {
    fn feature_point(&self, q: Vec3) -> Vec3 {
        q
    }
    fn feature_jacobian(&self, _q: Vec3) -> Mat3 {
        Mat3::identity()
    }
    fn mass_matrix(&self, _q: Vec3) -> Mat3 {
        Mat3::identity() * self.mass()
    }
    fn gravity(&self, _q: Vec3) -> Vec3 {
        self.gravity_force()
    }
    fn bias_force(&self, _q: Vec3, q_dot: Vec3) -> Vec3 {
        match self {
            StereoPlant::Kinematic => Vec3::zeros(),
            StereoPlant::PointMass { friction, .. } => q_dot * *friction,
        }
    }
    fn acceleration(&self, _q: Vec3, q_dot: Vec3, tau: Vec3) -> Vec3 {
        StereoPlant::acceleration(self, q_dot, tau)
    }
}

/// A sampled stereo camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoCamera {
    /// Frame rate [Hz].
    pub rate: f64,
    /// Latency [frames].
    pub latency: usize,
    /// Gaussian pixel noise σ [px] on each of the four measured numbers.
    pub noise_px: f64,
    /// Round each measurement to whole pixels.
    pub quantize: bool,
    /// Focal length [px] and principal point `[cx, cy]` [px] of both
    /// cameras (needed for noise and rounding).
    pub pixels: Option<(f64, [f64; 2])>,
    /// Camera 2's rows measured this many pixels below camera 1's (a
    /// residual rectification error).
    pub row_offset_px: f64,
    /// Drop a frame whose rows disagree by more than this [px].
    pub row_tolerance_px: Option<f64>,
}

/// A 3-D start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoStart {
    /// The point [m], rig frame.
    pub point: Vec3,
    /// Its velocity [m/s].
    pub velocity: Vec3,
}

/// One trace sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoSample {
    /// Time [s].
    pub t: f64,
    /// The point.
    pub x: Vec3,
    /// Its velocity.
    pub v: Vec3,
    /// Its image (NaN behind the pair).
    pub y: Vec3,
    /// φ(X) (`None` outside the NF's domain).
    pub phi: Option<f64>,
    /// Smallest of the six image margins.
    pub margin: f64,
    /// The command in force.
    pub command: Vec3,
    /// `E = αψ(φ) + ½ m ‖Ẋ‖²` for the NF second-order law.
    pub energy: Option<f64>,
}

/// The located exit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoExit {
    /// Time [s].
    pub t: f64,
    /// The point.
    pub x: Vec3,
    /// Which limit.
    pub limit: FovLimit,
}

/// Per-run metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoMetrics {
    /// First time within the goal tolerance.
    pub time_to_converge: Option<f64>,
    /// Minimum of each of the six image margins.
    pub min_margins: [f64; 6],
    /// Minimum of `1 − φ` (`None` if φ was ever undefined).
    pub min_one_minus_phi: Option<f64>,
    /// Path length [m].
    pub path_length: f64,
    /// Path length over the straight-line distance to the goal.
    pub path_ratio: f64,
    /// Peak speed [m/s].
    pub peak_speed: f64,
    /// The energy certificate at the start (NF second order).
    pub certificate: Option<fovservo::Certificate>,
    /// Largest rise of E between samples.
    pub max_energy_rise: Option<f64>,
    /// Frames whose measurement the law could not use (sampled camera).
    pub dropped_frames: usize,
    /// Largest disagreement of the two measured rows [px] (sampled camera
    /// with pixels).
    pub max_row_disagreement_px: Option<f64>,
    /// What the shield did, when it ran.
    pub shield: Option<ShieldReport>,
    /// Accepted integration steps.
    pub steps: usize,
}

/// Everything a run produced but its trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRun {
    /// How it ended.
    pub outcome: Outcome,
    /// The located exit.
    pub exit: Option<StereoExit>,
    /// The final sample.
    pub last: StereoSample,
    /// X*.
    pub goal_point: Vec3,
    /// Metrics.
    pub metrics: StereoMetrics,
}

/// A 3-D closed loop ready to run.
#[derive(Debug, Clone, Copy)]
pub struct StereoLoop {
    /// The true rig and the NF (events, metrics).
    pub phi: StereoPullback,
    /// The rig the controller believes (calibration errors), with the same NF.
    pub controller: StereoPullback,
    /// The controller's focal length over the true one (1 = exact): it
    /// normalises pixels with it.
    pub focal_scale: f64,
    /// The plant.
    pub plant: StereoPlant,
    /// The law.
    pub law: StereoLaw,
    /// Settings.
    pub settings: Settings,
    /// The sampled camera (`None`: continuous and exact).
    pub camera: Option<StereoCamera>,
    /// The sampled-data shield (first-order laws, sampled camera).
    pub shield: Option<Shield>,
}

struct Rhs<'a> {
    lp: &'a StereoLoop,
    servo: &'a StereoServo,
    /// The held command (sampled camera).
    held: Option<Vec3>,
}

impl System<6> for Rhs<'_> {
    fn rhs(&self, _t: f64, s: &State6) -> Option<State6> {
        let (x, v) = split(s);
        let u = self.held.unwrap_or_else(|| self.lp.command_at(self.servo, x, v));
        Some(self.lp.derivative(v, u))
    }
}

/// The sampled camera's memory.
struct Frames {
    /// The frames waiting out the latency: when each was taken, and the
    /// pixels (or, without intrinsics, the normalised image) it measured.
    measurements: VecDeque<(f64, Option<Measured3>)>,
    rng: Gaussian,
    dropped: usize,
    max_disagreement: Option<f64>,
    shield: ShieldStats,
}

/// What the simulated pair delivers.
#[derive(Clone, Copy)]
enum Measured3 {
    Pixels(StereoPixels),
    Normalised(Vec3),
}

fn split(s: &State6) -> (Vec3, Vec3) {
    (Vec3::new(s[0], s[1], s[2]), Vec3::new(s[3], s[4], s[5]))
}

impl StereoLoop {
    /// The servo for a run: the controller's rig and NF, its pixel
    /// calibration (the believed focal length), the law, the plant as its
    /// model, the shield; latency compensated where the shield runs.
    pub fn servo(&self) -> StereoServo {
        let (focal, [cx, cy]) = self.camera.and_then(|c| c.pixels).unwrap_or((1.0, [0.0, 0.0]));
        let fc = focal * self.focal_scale;
        let axis = |principal: f64| Intrinsics {
            focal: fc,
            principal,
            width: 2.0 * principal,
        };
        let camera = PinholeIntrinsics {
            columns: axis(cx),
            rows: axis(cy),
        };
        let tolerance = self.camera.and_then(|c| c.row_tolerance_px).filter(|t| *t > 0.0);
        let calibration = StereoCalibration::new(camera, camera, tolerance)
            .expect("the row tolerance is positive (filtered above)");
        Servo::new(self.controller, calibration, self.law, self.plant)
            .with_shield(self.shield)
            .with_latency_compensation(self.shield.is_some())
    }

    /// The command at a state; where the law has nothing to say (behind
    /// the pair, outside the prism) the fallback: stop, or damping and
    /// gravity compensation only.
    fn command_at(&self, servo: &StereoServo, x: Vec3, v: Vec3) -> Vec3 {
        let joints = Joints { q: x, q_dot: v };
        self.phi
            .rig()
            .image(x)
            .ok()
            .and_then(|y| servo.command_at_image(y / self.focal_scale, joints).ok())
            .unwrap_or_else(|| servo.fallback(joints))
    }

    fn derivative(&self, v: Vec3, u: Vec3) -> State6 {
        if self.plant.order() == 1 {
            State6::new(u[0], u[1], u[2], 0.0, 0.0, 0.0)
        } else {
            let a = self.plant.acceleration(v, u);
            State6::new(v[0], v[1], v[2], a[0], a[1], a[2])
        }
    }

    fn sample_at(&self, servo: &StereoServo, t: f64, s: &State6, held: Option<Vec3>) -> StereoSample {
        let (x, v) = split(s);
        let command = held.unwrap_or_else(|| self.command_at(servo, x, v));
        let v = if self.plant.order() == 1 { command } else { v };
        let y = self.phi.rig().image(x).unwrap_or_else(|_| Vec3::repeat(f64::NAN));
        let phi = self.phi.value(x).ok();
        let margin = self
            .phi
            .rig()
            .margins(y)
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let energy = match self.law {
            StereoLaw::NfSecond(l) => phi.map(|p| {
                l.certificate_from(p, 0.5 * self.plant.mass() * v.norm_squared())
                    .energy
            }),
            _ => None,
        };
        StereoSample {
            t,
            x,
            v,
            y,
            phi,
            margin,
            command,
            energy,
        }
    }

    /// One frame of the sampled camera at time `t`: both cameras measure
    /// (noise, rounding, the residual row offset), the frame waits out the
    /// latency, and the servo decides (row fusion and checks, latency
    /// compensation and the shield are its).
    fn frame(
        &self,
        cam: &StereoCamera,
        t: f64,
        state: &State6,
        f: &mut Frames,
        servo: &mut StereoServo,
    ) -> Vec3 {
        let (x, v) = split(state);
        let joints = Joints { q: x, q_dot: v };
        let measured = self.phi.rig().image(x).ok().map(|y| match cam.pixels {
            None => Measured3::Normalised(y / self.focal_scale),
            Some((focal, [cx, cy])) => {
                // Camera 1 is the right camera, camera 2 the left one.
                let mut px = [
                    focal * y[0] + cx,
                    focal * y[1] + cx,
                    focal * y[2] + cy,
                    focal * y[2] + cy + cam.row_offset_px,
                ];
                for p in &mut px {
                    *p += cam.noise_px * f.rng.normal();
                    if cam.quantize {
                        *p = p.round();
                    }
                }
                let disagreement = (px[2] - px[3]).abs();
                f.max_disagreement = Some(f.max_disagreement.unwrap_or(0.0).max(disagreement));
                Measured3::Pixels(StereoPixels {
                    right: Pixel { u: px[0], v: px[2] },
                    left: Pixel { u: px[1], v: px[3] },
                })
            }
        });
        f.measurements.push_back((t, measured));
        let delivered = if f.measurements.len() > cam.latency {
            f.measurements.pop_front()
        } else {
            None
        };
        let decided = match delivered {
            Some((taken, Some(Measured3::Pixels(px)))) => servo.frame(&px, taken, t, joints),
            Some((taken, Some(Measured3::Normalised(y)))) => servo.frame_normalised(
                fovservo::Normalised {
                    image: y,
                    row_disagreement_px: None,
                },
                taken,
                t,
                joints,
            ),
            _ => Err(servo.unusable(t, joints)),
        };
        match decided {
            Ok(out) => {
                if let Some(factor) = out.diagnostics.shield_factor {
                    f.shield.add(Some(factor));
                }
                out.command
            }
            Err(d) => {
                f.dropped += 1;
                d.fallback
            }
        }
    }

    /// Runs one start, pushing samples to `trace` when given.
    ///
    /// # Errors
    /// [`RunError::BadStart`] for a non-finite start, [`RunError::Integration`].
    pub fn run(
        &self,
        start: StereoStart,
        mut trace: Option<&mut Vec<StereoSample>>,
    ) -> Result<StereoRun, RunError> {
        if !start
            .point
            .iter()
            .chain(start.velocity.iter())
            .all(|v| v.is_finite())
        {
            return Err(RunError::BadStart("the start is not finite".into()));
        }
        let v0 = if self.plant.order() == 1 {
            Vec3::zeros()
        } else {
            start.velocity
        };
        let settings = self.settings;
        let goal_image = self.phi.image_nf().goal();
        let goal_point = self.phi.goal_point();
        let certificate = match self.law {
            StereoLaw::NfSecond(l) => self
                .phi
                .value(start.point)
                .ok()
                .map(|p| l.certificate_from(p, 0.5 * self.plant.mass() * v0.norm_squared())),
            _ => None,
        };
        let state = State6::new(
            start.point[0],
            start.point[1],
            start.point[2],
            v0[0],
            v0[1],
            v0[2],
        );
        let mut ode = Dopri5::new(0.0, state, settings.ode);
        let mut metrics = StereoMetrics {
            time_to_converge: None,
            min_margins: [f64::INFINITY; 6],
            min_one_minus_phi: Some(f64::INFINITY),
            path_length: 0.0,
            path_ratio: 1.0,
            peak_speed: 0.0,
            certificate,
            max_energy_rise: None,
            dropped_frames: 0,
            max_row_disagreement_px: None,
            shield: None,
            steps: 0,
        };
        let mut frames = Frames {
            measurements: VecDeque::new(),
            rng: Gaussian::new(settings.seed),
            dropped: 0,
            max_disagreement: None,
            shield: ShieldStats::default(),
        };
        let period = self.camera.map(|c| 1.0 / c.rate);
        let mut servo = self.servo();
        let mut held = self
            .camera
            .map(|c| self.frame(&c, 0.0, &state, &mut frames, &mut servo));
        let mut next_frame = period.unwrap_or(f64::INFINITY);
        let mut state = state;
        let mut min_energy = f64::INFINITY;
        let rig = *self.phi.rig();
        let mut record = |m: &mut StereoMetrics, s: &StereoSample| {
            for (best, mi) in m.min_margins.iter_mut().zip(rig.margins(s.y)) {
                if mi.is_finite() {
                    *best = best.min(mi);
                }
            }
            m.min_one_minus_phi = match (m.min_one_minus_phi, s.phi) {
                (Some(a), Some(p)) => Some(a.min(1.0 - p)),
                _ => None,
            };
            m.peak_speed = m.peak_speed.max(s.v.norm());
            if let Some(e) = s.energy {
                if min_energy.is_finite() {
                    m.max_energy_rise =
                        Some(m.max_energy_rise.unwrap_or(f64::NEG_INFINITY).max(e - min_energy));
                }
                min_energy = min_energy.min(e);
            }
        };
        let order = self.plant.order();
        let converged = |s: &StereoSample| {
            (s.y - goal_image).norm() <= settings.goal_tolerance
                && (order == 1 || s.v.norm() <= settings.speed_tolerance)
        };
        let mut emit = |s: &StereoSample| {
            if let Some(t) = trace.as_deref_mut() {
                if t.last().is_none_or(|l| (s.t - l.t).abs() > 1e-12) {
                    t.push(*s);
                }
            }
        };
        let first = self.sample_at(&servo, 0.0, &state, held);
        emit(&first);
        record(&mut metrics, &first);
        if converged(&first) {
            metrics.time_to_converge = Some(0.0);
        }
        let mut last = first;
        let mut prev_x = first.x;
        let mut next_sample: u64 = 1;
        let mut outcome = None;
        let mut exit = None;
        while ode.t() < settings.t_end && outcome.is_none() {
            let stop = next_frame.min(settings.t_end);
            let step: Step<6> = ode
                .step(
                    &Rhs {
                        lp: self,
                        servo: &servo,
                        held,
                    },
                    stop,
                )
                .map_err(RunError::Integration)?;
            metrics.steps += 1;
            let rig = self.phi.rig();
            let limits = rig.limits();
            let values_at = |t: f64| {
                let s = step.at(t);
                rig.limit_values(Vec3::new(s[0], s[1], s[2]))
            };
            let mid = 0.5 * (step.t0 + step.t1);
            let crossed = events::outside(&values_at(step.t1), limits.len())
                || events::outside(&values_at(mid), limits.len());
            let event = crossed.then(|| events::locate_crossing(&step, limits, values_at));
            let t_hi = event.map_or(step.t1, |(t, _)| t);
            loop {
                let ts = next_sample as f64 * settings.sample_dt;
                if ts > t_hi + 1e-12 || ts > settings.t_end + 1e-12 {
                    break;
                }
                let s = self.sample_at(&servo, ts.min(t_hi), &step.at(ts.min(t_hi)), held);
                metrics.path_length += (s.x - prev_x).norm();
                prev_x = s.x;
                emit(&s);
                record(&mut metrics, &s);
                if metrics.time_to_converge.is_none() && converged(&s) {
                    metrics.time_to_converge = Some(s.t);
                }
                last = s;
                next_sample += 1;
            }
            if let Some((t_event, which)) = event {
                let s = self.sample_at(&servo, t_event, &step.at(t_event), held);
                metrics.path_length += (s.x - prev_x).norm();
                emit(&s);
                record(&mut metrics, &s);
                exit = Some(StereoExit {
                    t: t_event,
                    x: s.x,
                    limit: which,
                });
                outcome = Some(if which.is_behind() {
                    Outcome::BehindCamera
                } else {
                    Outcome::LeftFov
                });
                last = s;
                break;
            }
            let end = self.sample_at(&servo, step.t1, &step.y1, held);
            metrics.path_length += (end.x - prev_x).norm();
            prev_x = end.x;
            record(&mut metrics, &end);
            let done = converged(&end);
            if done && metrics.time_to_converge.is_none() {
                metrics.time_to_converge = Some(end.t);
            }
            if done && settings.stop_on_goal {
                emit(&end);
                last = end;
                outcome = Some(Outcome::Converged);
            } else if end.t > last.t + 1e-12 {
                last = end;
            }
            state = step.y1;
            if let (Some(cam), Some(h)) = (self.camera, period) {
                if outcome.is_none() && ode.t() >= next_frame - 1e-12 && ode.t() < settings.t_end {
                    held = Some(self.frame(&cam, next_frame, &state, &mut frames, &mut servo));
                    ode.reset(state);
                    next_frame += h;
                }
            }
        }
        if outcome.is_none() {
            emit(&last);
            outcome = Some(if converged(&last) {
                Outcome::Converged
            } else {
                Outcome::TimeLimit
            });
        }
        metrics.dropped_frames = frames.dropped;
        metrics.max_row_disagreement_px = frames.max_disagreement;
        metrics.shield = frames.shield.finish();
        let straight = (start.point - goal_point).norm();
        metrics.path_ratio = if straight > 0.0 {
            metrics.path_length / straight
        } else {
            1.0
        };
        Ok(StereoRun {
            outcome: outcome.unwrap_or(Outcome::TimeLimit),
            exit,
            last,
            goal_point,
            metrics,
        })
    }
}
