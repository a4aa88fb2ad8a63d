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

use fovservo::control::Shield;
use fovservo::stereo::{Mat3, StereoPullback, Vec3};
use fovservo::{Classical, FirstOrder, NavigationFunction, PulledBack, SecondOrder};
use nalgebra::SVector;

use crate::closed_loop::{Outcome, RunError, Settings, ShieldReport, ShieldStats};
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

/// The law of a 3-D run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StereoLaw {
    /// NF, first order (kinematic plant).
    NfFirst(FirstOrder<3>),
    /// NF, second order (point mass).
    NfSecond(SecondOrder<3>),
    /// Classical IBVS velocity law (kinematic plant).
    ClassicalFirst(Classical<3>),
    /// Classical IBVS as a force with damping (point mass).
    ClassicalSecond {
        /// The law.
        law: Classical<3>,
        /// Damping B.
        damping: Mat3,
        /// Per-axis force limits.
        force_limit: Option<Vec3>,
    },
}

impl StereoLaw {
    /// 1 or 2.
    pub fn order(&self) -> u8 {
        match self {
            StereoLaw::NfFirst(_) | StereoLaw::ClassicalFirst(_) => 1,
            _ => 2,
        }
    }

    /// The name used in reports (the same as the planar laws').
    pub fn name(&self) -> &'static str {
        match self {
            StereoLaw::NfFirst(_) => "nf-first-order",
            StereoLaw::NfSecond(_) => "nf-second-order",
            StereoLaw::ClassicalFirst(_) => "classical-velocity",
            StereoLaw::ClassicalSecond { .. } => "classical-pd",
        }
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
    pub limit: &'static str,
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

/// The names of the seven events, in [`event_values`] order.
pub const LIMIT_NAMES: [&str; 7] = [
    "y1<umin",
    "y1>umax",
    "y2<umin",
    "y2>umax",
    "y3<vmin",
    "y3>vmax",
    "behind the pair",
];

/// The image limits as functions linear in X (rig frame): margin × Z, and Z.
fn event_values(phi: &StereoPullback, x: Vec3) -> [f64; 7] {
    let rig = phi.rig();
    let (c, r, h) = (rig.columns(), rig.rows(), 0.5 * rig.baseline());
    let x = rig.to_rig(x);
    let z = x[2];
    [
        (x[0] - h) - c.min() * z,
        c.max() * z - (x[0] - h),
        (x[0] + h) - c.min() * z,
        c.max() * z - (x[0] + h),
        x[1] - r.min() * z,
        r.max() * z - x[1],
        z,
    ]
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
    /// The held command (sampled camera).
    held: Option<Vec3>,
}

impl System<6> for Rhs<'_> {
    fn rhs(&self, _t: f64, s: &State6) -> Option<State6> {
        let (x, v) = split(s);
        let u = self.held.unwrap_or_else(|| self.lp.command_at(x, v));
        Some(self.lp.derivative(v, u))
    }
}

/// The sampled camera's memory.
struct Frames {
    measurements: VecDeque<Option<Vec3>>,
    /// Predicted displacement of each hold since the oldest waiting measurement.
    applied: VecDeque<Vec3>,
    rng: Gaussian,
    dropped: usize,
    max_disagreement: Option<f64>,
    shield: ShieldStats,
    /// The time of the frame being computed [s].
    t: f64,
}

fn split(s: &State6) -> (Vec3, Vec3) {
    (Vec3::new(s[0], s[1], s[2]), Vec3::new(s[3], s[4], s[5]))
}

impl StereoLoop {
    /// The law's command from the image y, its Jacobian and the velocity.
    ///
    /// # Errors
    /// A core error outside the NF's domain or for a singular Jacobian.
    pub fn command(&self, y: Vec3, v: Vec3) -> Result<Vec3, fovservo::Error> {
        let rig = self.controller.rig();
        let x_hat = rig.triangulate(y)?;
        let dc = rig.jacobian(x_hat)?;
        match self.law {
            StereoLaw::NfFirst(law) => {
                let (phi, grad) = self.controller.image_nf().value_and_gradient(&y)?;
                law.command_from(&PulledBack::from_image(y, dc, phi, grad))
            }
            StereoLaw::NfSecond(law) => {
                let (phi, grad) = self.controller.image_nf().value_and_gradient(&y)?;
                let grad_task = dc.transpose() * grad * law.gradient_scale(phi);
                law.torque_from(grad_task, v, self.plant.gravity_force())
            }
            StereoLaw::ClassicalFirst(law) => law.velocity(y, dc),
            StereoLaw::ClassicalSecond {
                law,
                damping,
                force_limit,
            } => law.force(y, dc, v, damping, self.plant.gravity_force(), force_limit),
        }
    }

    /// The command at a state; where the law has nothing to say (behind
    /// the pair, outside the prism) the fallback: stop, or damping and
    /// gravity compensation only.
    fn command_at(&self, x: Vec3, v: Vec3) -> Vec3 {
        self.phi
            .rig()
            .image(x)
            .ok()
            .and_then(|y| self.command(y / self.focal_scale, v).ok())
            .unwrap_or_else(|| self.fallback(v))
    }

    fn fallback(&self, v: Vec3) -> Vec3 {
        match self.law {
            StereoLaw::NfFirst(_) | StereoLaw::ClassicalFirst(_) => Vec3::zeros(),
            StereoLaw::NfSecond(l) => -(l.damping() * v) + self.plant.gravity_force(),
            StereoLaw::ClassicalSecond { damping, .. } => -(damping * v) + self.plant.gravity_force(),
        }
    }

    fn derivative(&self, v: Vec3, u: Vec3) -> State6 {
        if self.plant.order() == 1 {
            State6::new(u[0], u[1], u[2], 0.0, 0.0, 0.0)
        } else {
            let a = self.plant.acceleration(v, u);
            State6::new(v[0], v[1], v[2], a[0], a[1], a[2])
        }
    }

    fn sample_at(&self, t: f64, s: &State6, held: Option<Vec3>) -> StereoSample {
        let (x, v) = split(s);
        let command = held.unwrap_or_else(|| self.command_at(x, v));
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

    /// One frame of the sampled camera: both cameras measure (noise,
    /// rounding), the rows are fused, the measurement waits out the latency,
    /// and the command is computed (with the shield: at the predicted
    /// current position, then scaled).
    fn frame(&self, cam: &StereoCamera, state: &State6, f: &mut Frames) -> Vec3 {
        let (x, v) = split(state);
        let rig = self.controller.rig();
        let believed_focal = self.focal_scale;
        let measured = self.phi.rig().image(x).ok().and_then(|y| match cam.pixels {
            None => Some(y / believed_focal),
            Some((focal, [cx, cy])) => {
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
                let (row, disagreement) = rig.fuse_rows(px[2], px[3]);
                f.max_disagreement = Some(f.max_disagreement.unwrap_or(0.0).max(disagreement));
                if cam.row_tolerance_px.is_some_and(|t| disagreement > t) {
                    // The rows disagree beyond what noise allows: refuse the frame.
                    return None;
                }
                // The controller normalises with its own (calibrated) focal length.
                let fc = focal * believed_focal;
                Some(Vec3::new((px[0] - cx) / fc, (px[1] - cx) / fc, (row - cy) / fc))
            }
        });
        f.measurements.push_back(measured);
        let y = if f.measurements.len() > cam.latency {
            f.measurements.pop_front().flatten()
        } else {
            None
        };
        let moved = f.applied.iter().fold(Vec3::zeros(), |a, d| a + d);
        let first_order = self.plant.order() == 1;
        let command = y.and_then(|y| match (self.shield, self.law) {
            (Some(shield), _) if first_order => {
                let y_now = rig
                    .triangulate(y)
                    .ok()
                    .and_then(|xh| rig.image(xh + moved).ok())?;
                let u = self.command(y_now, v).ok()?;
                let s = shield.scale_velocity(&self.controller, y, moved, u);
                f.shield.add(f.t, Some(s.factor), s.event);
                Some(s.command)
            }
            (Some(shield), StereoLaw::NfSecond(law)) => {
                // Point mass: the NF term at the predicted current position,
                // scaled so that the held parabola keeps the margin and the
                // energy below its level; damping and gravity always in full.
                let at = self.controller.evaluate(rig.triangulate(y).ok()? + moved).ok()?;
                let nf_force = -at.grad_task * (law.alpha() * law.gradient_scale(at.phi));
                let rest = -(law.damping() * v) + self.plant.gravity_force();
                let limit = law.torque_limit();
                let s = shield.scale_force(
                    &self.controller,
                    y,
                    moved,
                    v,
                    nf_force,
                    rest,
                    &law,
                    self.plant.mass(),
                    |tau| {
                        self.plant
                            .acceleration(v, fovservo::control::saturate::per_axis(tau, limit))
                    },
                );
                f.shield.add(f.t, Some(s.factor), s.event);
                Some(fovservo::control::saturate::per_axis(s.command, limit))
            }
            _ => self.command(y, v).ok(),
        });
        let command = command.unwrap_or_else(|| {
            f.dropped += 1;
            self.fallback(v)
        });
        if cam.latency > 0 {
            let h = 1.0 / cam.rate;
            let displacement = if first_order {
                command * h
            } else {
                v * h + self.plant.acceleration(v, command) * (0.5 * h * h)
            };
            f.applied.push_back(displacement);
            while f.applied.len() > cam.latency {
                f.applied.pop_front();
            }
        }
        command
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
            applied: VecDeque::new(),
            rng: Gaussian::new(settings.seed),
            dropped: 0,
            max_disagreement: None,
            shield: ShieldStats::default(),
            t: 0.0,
        };
        let period = self.camera.map(|c| 1.0 / c.rate);
        let mut held = self.camera.map(|c| self.frame(&c, &state, &mut frames));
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
        let first = self.sample_at(0.0, &state, held);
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
                .step(&Rhs { lp: self, held }, stop)
                .map_err(RunError::Integration)?;
            metrics.steps += 1;
            let crossed = |t: f64| {
                let s = step.at(t);
                event_values(&self.phi, Vec3::new(s[0], s[1], s[2]))
                    .iter()
                    .any(|&g| g < 0.0)
            };
            let mid = 0.5 * (step.t0 + step.t1);
            let event = (crossed(step.t1) || crossed(mid)).then(|| locate(&step, &crossed));
            let t_hi = event.unwrap_or(step.t1);
            loop {
                let ts = next_sample as f64 * settings.sample_dt;
                if ts > t_hi + 1e-12 || ts > settings.t_end + 1e-12 {
                    break;
                }
                let s = self.sample_at(ts.min(t_hi), &step.at(ts.min(t_hi)), held);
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
            if let Some(t_event) = event {
                let s = self.sample_at(t_event, &step.at(t_event), held);
                metrics.path_length += (s.x - prev_x).norm();
                emit(&s);
                record(&mut metrics, &s);
                let g = event_values(&self.phi, s.x);
                let which = (0..7).min_by(|&a, &b| g[a].total_cmp(&g[b])).unwrap_or(0);
                exit = Some(StereoExit {
                    t: t_event,
                    x: s.x,
                    limit: LIMIT_NAMES[which],
                });
                outcome = Some(if which == 6 {
                    Outcome::BehindCamera
                } else {
                    Outcome::LeftFov
                });
                last = s;
                break;
            }
            let end = self.sample_at(step.t1, &step.y1, held);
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
                    frames.t = ode.t();
                    held = Some(self.frame(&cam, &state, &mut frames));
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

/// The first time in the step where an event function is negative:
/// a scan of 16 points, then bisection.
fn locate(step: &Step<6>, crossed: &impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (step.t0, step.t1);
    for k in 1..=16 {
        let t = step.t0 + (step.t1 - step.t0) * k as f64 / 16.0;
        if crossed(t) {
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
        if crossed(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}
