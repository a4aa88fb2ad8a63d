//! Closed loops of the Panda in the eye-to-hand stereo rig, in fovservo's
//! own simulator: a continuous exact camera (`panda-stereo`) or a sampled
//! one (`panda-stereo-sampled`: 30 Hz, one frame late, Gaussian pixel
//! noise, the torque held between frames), and sweeps over random starts.
//!
//! The arm's joint space is 7-dimensional while the scenario loop of the
//! planar and stereo plants is square (`PlantModel<N>`: configuration and
//! feature of one dimension); this loop integrates `(q, q̇) ∈ ℝ⁷ × ℝ⁷` with
//! the same Dormand–Prince integrator ([`crate::ode`]) and checks the FOV on
//! its dense output.

use fovservo::servo::StereoPixels;
use fovservo::stereo::Vec3;
use fovservo::Mechanism;
use fovservo::NavigationFunction;
use rayon::prelude::*;

use super::panda::Q7;
use super::servo::{sigma_min, PandaServo, Refusal};
use crate::noise::Gaussian;
use crate::ode::{Dopri5, OdeState, System, Tolerances};

/// How the camera measures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Camera {
    /// The exact marker position at every instant (the law is continuous).
    Continuous,
    /// Frames at `rate` \[Hz\], each used `latency` frames after it was taken,
    /// with Gaussian noise of standard deviation `noise_px` on every pixel
    /// coordinate; the torque is held between frames.
    Sampled {
        /// Frame rate \[Hz\].
        rate: f64,
        /// Latency in frames (≥ 1).
        latency: usize,
        /// Pixel noise σ \[px\].
        noise_px: f64,
        /// Seed of the noise.
        seed: u64,
        /// The predictive shield, if any.
        shield: Option<PredictiveShield>,
    },
}

/// Run settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSettings {
    /// Duration \[s\].
    pub t_end: f64,
    /// Converged when the largest pixel error stays below this \[px\].
    pub goal_tolerance_px: f64,
    /// The camera.
    pub camera: Camera,
    /// Record a trace every this many seconds (0: none).
    pub trace_dt: f64,
}

impl RunSettings {
    /// The `panda-stereo` preset's settings.
    pub fn continuous() -> Self {
        Self {
            t_end: 12.0,
            goal_tolerance_px: 1.0,
            camera: Camera::Continuous,
            trace_dt: 0.0,
        }
    }

    /// The `panda-stereo-sampled` preset's settings.
    pub fn sampled(seed: u64) -> Self {
        Self {
            t_end: 20.0,
            goal_tolerance_px: 2.0,
            camera: Camera::Sampled {
                rate: 30.0,
                latency: 1,
                noise_px: 0.5,
                seed,
                shield: Some(PredictiveShield {
                    horizon: 2.0 / 30.0,
                    margin_px: 2.0,
                }),
            },
            trace_dt: 0.0,
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PandaOutcome {
    /// The pixel error stayed below the tolerance from `time_to_goal` on.
    Converged,
    /// In view at the end but not at the goal.
    Timeout,
    /// The marker left a camera's view at this time \[s\].
    FovExit(f64),
    /// The integration failed (the law undefined, a joint at its limit).
    Failed(f64),
}

impl PandaOutcome {
    /// A short name.
    pub fn name(&self) -> &'static str {
        match self {
            PandaOutcome::Converged => "converged",
            PandaOutcome::Timeout => "timeout",
            PandaOutcome::FovExit(_) => "fov-exit",
            PandaOutcome::Failed(_) => "failed",
        }
    }
}

/// One trace row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// t \[s\].
    pub t: f64,
    /// q.
    pub q: Q7,
    /// q̇.
    pub q_dot: Q7,
    /// The true pixels.
    pub pixels: StereoPixels,
}

/// What a run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaRun {
    /// The outcome.
    pub outcome: PandaOutcome,
    /// The last time the pixel error was above the tolerance \[s\].
    pub time_to_goal: f64,
    /// The smallest FOV margin along the motion \[px\].
    pub min_fov_margin_px: f64,
    /// The largest pixel error at the end \[px\].
    pub final_pixel_error: f64,
    /// The smallest σ_min(J) along the motion \[m/rad\].
    pub min_sigma: f64,
    /// The smallest distance of a joint to its limit along the motion \[rad\].
    pub min_limit_distance: f64,
    /// Peak |τ_i| per joint \[N m\].
    pub peak_torque: Q7,
    /// The largest rise of E above E(0) at step ends (0 in exact arithmetic
    /// for the continuous law: the integration error).
    pub energy_rise: f64,
    /// The certificate's room `α ψ(1) − E(0)` at the start.
    pub certificate_room: f64,
    /// The trace, when asked for.
    pub trace: Vec<TraceRow>,
}

struct Continuous<'a>(&'a PandaServo);

impl System<7, 2> for Continuous<'_> {
    fn rhs(&self, _t: f64, y: &OdeState<7, 2>) -> Option<OdeState<7, 2>> {
        let q: Q7 = y.column(0).into();
        let qd: Q7 = y.column(1).into();
        let (tau, _) = self.0.torque(&q, &qd).ok()?;
        let qdd = self.0.panda.acceleration(q, qd, tau);
        let mut out = OdeState::<7, 2>::zeros();
        out.set_column(0, &qd);
        out.set_column(1, &qdd);
        Some(out)
    }
}

struct Held<'a>(&'a PandaServo, Q7);

impl System<7, 2> for Held<'_> {
    fn rhs(&self, _t: f64, y: &OdeState<7, 2>) -> Option<OdeState<7, 2>> {
        let q: Q7 = y.column(0).into();
        let qd: Q7 = y.column(1).into();
        let qdd = self.0.panda.acceleration(q, qd, self.1);
        let mut out = OdeState::<7, 2>::zeros();
        out.set_column(0, &qd);
        out.set_column(1, &qdd);
        Some(out)
    }
}

/// What the sampled loop's servo remembers: the joint state at each frame.
#[derive(Debug, Clone, Copy)]
struct Frame {
    pixels: StereoPixels,
    q: Q7,
}

/// The sampled loop's predictive shield: before a torque is held for a
/// frame, the controller's model predicts the motion under it (RK4 over
/// `horizon`), and the NF and shaping part of the torque is scaled by the
/// largest `σ ∈ {1, ½, ¼, 0}` whose predicted marker keeps `margin_px`
/// from every image border (σ = 0 leaves `−B q̇ + g(q)`). It is exact for
/// the model's own motion only up to the integrator and the noise of the
/// frame; in MuJoCo it is evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictiveShield {
    /// How far ahead to predict \[s\] (hold plus latency).
    pub horizon: f64,
    /// The margin the predicted marker must keep \[px\].
    pub margin_px: f64,
}

/// What [`PandaServo::sampled_command`] decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledCommand {
    /// The torque to hold.
    pub torque: Q7,
    /// Whether the frame was usable.
    pub used_frame: bool,
    /// The shield's σ (1 without a shield).
    pub sigma: f64,
}

impl PandaServo {
    /// The sampled loop's command from a delayed frame: pixels → ŷ →
    /// `x̂ = c⁻¹(ŷ)`, moved to now by the arm's own kinematics,
    /// `x̂_now = x̂ + fk(q_now) − fk(q_frame)` (latency compensation from the
    /// encoders), then the law at `c(x̂_now)`, through the shield when one is
    /// given. Falls back to `−B q̇ + g(q)` when the frame cannot be used.
    pub fn sampled_command(
        &self,
        pixels: &StereoPixels,
        q_frame: &Q7,
        q: &Q7,
        q_dot: &Q7,
        shield: Option<&PredictiveShield>,
    ) -> SampledCommand {
        let base = -self.law.damping() * q_dot + self.panda.gravity(*q);
        let fallback = SampledCommand {
            torque: base,
            used_frame: false,
            sigma: 0.0,
        };
        let Ok(y) = self.normalise(pixels) else {
            return fallback;
        };
        let Ok(x) = self.pullback.rig().triangulate(y) else {
            return fallback;
        };
        let now = x + self.panda.feature_point(*q) - self.panda.feature_point(*q_frame);
        let Ok((y_now, dc)) = self.pullback.rig().image_and_jacobian(now) else {
            return fallback;
        };
        let Ok((tau, _)) = self.torque_at_image(y_now, dc, q, q_dot) else {
            return fallback;
        };
        let Some(shield) = shield else {
            return SampledCommand {
                torque: tau,
                used_frame: true,
                sigma: 1.0,
            };
        };
        let push = tau - base;
        for sigma in [1.0, 0.5, 0.25] {
            let candidate = base + push * sigma;
            if self.predicted_margin(q, q_dot, &candidate, shield.horizon) >= shield.margin_px {
                return SampledCommand {
                    torque: candidate,
                    used_frame: true,
                    sigma,
                };
            }
        }
        SampledCommand {
            torque: base,
            used_frame: true,
            sigma: 0.0,
        }
    }

    /// The smallest FOV margin \[px\] of the marker the model predicts over
    /// `horizon` under a held torque (RK4, 8 steps, checked at every step).
    pub fn predicted_margin(&self, q: &Q7, q_dot: &Q7, tau: &Q7, horizon: f64) -> f64 {
        let f = |q: &Q7, v: &Q7| (*v, self.panda.acceleration(*q, *v, *tau));
        let steps = 8;
        let h = horizon / steps as f64;
        let (mut q, mut v) = (*q, *q_dot);
        let mut margin = f64::INFINITY;
        for _ in 0..steps {
            let (k1q, k1v) = f(&q, &v);
            let (k2q, k2v) = f(&(q + k1q * (h / 2.0)), &(v + k1v * (h / 2.0)));
            let (k3q, k3v) = f(&(q + k2q * (h / 2.0)), &(v + k2v * (h / 2.0)));
            let (k4q, k4v) = f(&(q + k3q * h), &(v + k3v * h));
            q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
            v += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
            let x = self.panda.feature_point(q);
            let m = match self.pixels(x) {
                Ok(p) if self.pullback.rig().visibility(x).is_ok() => self.fov_margin_px(&p),
                _ => -1.0,
            };
            margin = margin.min(m);
        }
        margin
    }
}

/// Runs one start.
///
/// # Errors
/// [`Refusal`] for a start [`PandaServo::check_start`] refuses.
pub fn run(servo: &PandaServo, q0: Q7, qd0: Q7, settings: &RunSettings) -> Result<PandaRun, Refusal> {
    let cert = servo.check_start(&q0, &qd0)?;
    let e0 = cert.energy;
    let goal_pixels = servo.pixels_of_image(servo.pullback.image_nf().goal());
    let mut y = OdeState::<7, 2>::zeros();
    y.set_column(0, &q0);
    y.set_column(1, &qd0);
    let tol = Tolerances {
        rtol: 1e-9,
        atol: 1e-10,
        h_max: 0.004,
    };
    let mut ode = Dopri5::new(0.0, y, tol);
    let mut report = PandaRun {
        outcome: PandaOutcome::Timeout,
        time_to_goal: 0.0,
        min_fov_margin_px: f64::INFINITY,
        final_pixel_error: f64::INFINITY,
        min_sigma: f64::INFINITY,
        min_limit_distance: f64::INFINITY,
        peak_torque: Q7::zeros(),
        energy_rise: 0.0,
        certificate_room: cert.margin(),
        trace: Vec::new(),
    };
    let mut next_trace = 0.0;
    // The sampled loop records its trace at the frame times instead.
    let continuous = settings.camera == Camera::Continuous;
    // Observes a state: margins, errors, trace. Returns false on an FOV exit.
    let mut observe = |t: f64, q: Q7, qd: Q7, report: &mut PandaRun| -> bool {
        let x = servo.panda.feature_point(q);
        let Ok(p) = servo.pixels(x) else {
            report.outcome = PandaOutcome::FovExit(t);
            return false;
        };
        let margin = servo
            .fov_margin_px(&p)
            .min(if servo.pullback.rig().visibility(x).is_ok() {
                f64::INFINITY
            } else {
                -1.0
            });
        report.min_fov_margin_px = report.min_fov_margin_px.min(margin);
        if margin < 0.0 {
            report.outcome = PandaOutcome::FovExit(t);
            return false;
        }
        let err = PandaServo::pixel_error(&p, &goal_pixels);
        if err > settings.goal_tolerance_px {
            report.time_to_goal = t;
        }
        report.final_pixel_error = err;
        let lo = q - servo.limits.lower;
        let hi = servo.limits.upper - q;
        report.min_limit_distance = report.min_limit_distance.min(lo.min()).min(hi.min());
        if continuous && settings.trace_dt > 0.0 && t >= next_trace {
            report.trace.push(TraceRow {
                t,
                q,
                q_dot: qd,
                pixels: p,
            });
            next_trace += settings.trace_dt;
        }
        true
    };
    observe(0.0, q0, qd0, &mut report);
    let mut ok = true;
    match settings.camera {
        Camera::Continuous => {
            let sys = Continuous(servo);
            while ok && ode.t() < settings.t_end {
                let step = match ode.step(&sys, settings.t_end) {
                    Ok(s) => s,
                    Err(_) => {
                        report.outcome = PandaOutcome::Failed(ode.t());
                        ok = false;
                        break;
                    }
                };
                for k in 1..=4 {
                    let t = step.t0 + (step.t1 - step.t0) * k as f64 / 4.0;
                    let s = step.at(t);
                    if !observe(t, s.column(0).into(), s.column(1).into(), &mut report) {
                        ok = false;
                        break;
                    }
                }
                let (q, qd): (Q7, Q7) = (step.y1.column(0).into(), step.y1.column(1).into());
                report.min_sigma = report.min_sigma.min(sigma_min(&servo.panda.feature_jacobian(q)));
                if let Ok((tau, _)) = servo.torque(&q, &qd) {
                    report.peak_torque = report.peak_torque.zip_map(&tau, |a, b| a.max(b.abs()));
                }
                if let Ok(c) = servo.certificate(&q, &qd) {
                    report.energy_rise = report.energy_rise.max(c.energy - e0);
                }
            }
        }
        Camera::Sampled {
            rate,
            latency,
            noise_px,
            seed,
            shield,
        } => {
            let mut noise = Gaussian::new(seed);
            let dt = 1.0 / rate;
            let latency = latency.max(1);
            let mut frames: Vec<Frame> = Vec::new();
            let mut k = 0usize;
            while ok && ode.t() < settings.t_end - 1e-12 {
                let s = ode.y();
                let (q, qd): (Q7, Q7) = (s.column(0).into(), s.column(1).into());
                // Take this frame.
                let mut p = servo.pixels(servo.panda.feature_point(q)).unwrap_or_default();
                for v in [&mut p.left.u, &mut p.left.v, &mut p.right.u, &mut p.right.v] {
                    *v += noise_px * noise.normal();
                }
                frames.push(Frame { pixels: p, q });
                if settings.trace_dt > 0.0 {
                    if let Ok(pixels) = servo.pixels(servo.panda.feature_point(q)) {
                        report.trace.push(TraceRow {
                            t: ode.t(),
                            q,
                            q_dot: qd,
                            pixels,
                        });
                    }
                }
                // Use the one taken `latency` frames ago.
                let tau = if k >= latency {
                    let f = frames[k - latency];
                    servo
                        .sampled_command(&f.pixels, &f.q, &q, &qd, shield.as_ref())
                        .torque
                } else {
                    -servo.law.damping() * qd + servo.panda.gravity(q)
                };
                report.peak_torque = report.peak_torque.zip_map(&tau, |a, b| a.max(b.abs()));
                report.min_sigma = report.min_sigma.min(sigma_min(&servo.panda.feature_jacobian(q)));
                let t_next = ((k + 1) as f64 * dt).min(settings.t_end);
                let sys = Held(servo, tau);
                ode.reset(s);
                while ode.t() < t_next - 1e-12 {
                    let step = match ode.step(&sys, t_next) {
                        Ok(s) => s,
                        Err(_) => {
                            report.outcome = PandaOutcome::Failed(ode.t());
                            ok = false;
                            break;
                        }
                    };
                    for j in 1..=4 {
                        let t = step.t0 + (step.t1 - step.t0) * j as f64 / 4.0;
                        let s = step.at(t);
                        if !observe(t, s.column(0).into(), s.column(1).into(), &mut report) {
                            ok = false;
                            break;
                        }
                    }
                    if !ok {
                        break;
                    }
                }
                k += 1;
            }
        }
    }
    if ok {
        report.outcome = if report.final_pixel_error <= settings.goal_tolerance_px {
            PandaOutcome::Converged
        } else {
            PandaOutcome::Timeout
        };
    }
    Ok(report)
}

/// `n` random starts at rest that [`PandaServo::check_start`] accepts:
/// joint angles uniform within the limits less the barrier's zone (a start
/// inside the zone is allowed by the law but meets forces of order
/// `k_l/s³`), drawn until accepted; returns the starts and how many draws
/// were refused.
pub fn random_starts(servo: &PandaServo, n: usize, seed: u64) -> (Vec<Q7>, usize) {
    let mut rng = Gaussian::new(seed);
    let w = Q7::repeat(servo.limits.zone);
    let (lo, hi) = (servo.limits.lower + w, servo.limits.upper - w);
    let mut out = Vec::with_capacity(n);
    let mut refused = 0;
    while out.len() < n && refused < 1000 * n.max(1) {
        let q = Q7::from_fn(|i, _| lo[i] + (hi[i] - lo[i]) * rng.uniform());
        let x = servo.panda.feature_point(q);
        // Cheap rejections first: the marker must be in view.
        let in_view = servo.pullback.value(x).is_ok_and(|phi| phi < 1.0);
        if in_view && servo.check_start(&q, &Q7::zeros()).is_ok() {
            out.push(q);
        } else {
            refused += 1;
        }
    }
    (out, refused)
}

/// How random starts are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartSpace {
    /// As the stereo scenarios: the marker's image uniform in the safe
    /// prism (its three normalised coordinates, rejection-sampled), the arm
    /// at the inverse-kinematics solution nearest [`super::servo::READY`].
    Image,
    /// Joint angles uniform within the limits less the barrier's zone
    /// (harder: folded postures far from the goal's).
    Joints,
}

/// `n` random starts at rest drawn in `space` that
/// [`PandaServo::check_start`] accepts; returns them and how many draws
/// were refused.
pub fn random_starts_in(servo: &PandaServo, space: StartSpace, n: usize, seed: u64) -> (Vec<Q7>, usize) {
    if space == StartSpace::Joints {
        return random_starts(servo, n, seed);
    }
    let mut rng = Gaussian::new(seed);
    let rig = servo.pullback.rig();
    let (cols, rows) = (rig.columns(), rig.rows());
    let seed_q = Q7::from_column_slice(&super::servo::READY);
    let mut out = Vec::with_capacity(n);
    let mut refused = 0;
    while out.len() < n && refused < 1000 * n.max(1) {
        let mut u = || rng.uniform();
        let y = Vec3::new(
            cols.min() + cols.width() * u(),
            cols.min() + cols.width() * u(),
            rows.min() + rows.width() * u(),
        );
        let accepted = servo.pullback.image_nf().value(&y).is_ok_and(|phi| phi < 1.0)
            && rig.triangulate(y).ok().is_some_and(|x| {
                super::servo::inverse_kinematics(&servo.panda, &servo.limits, x, seed_q)
                    .ok()
                    .is_some_and(|q| {
                        let ok = servo.check_start(&q, &Q7::zeros()).is_ok();
                        if ok {
                            out.push(q);
                        }
                        ok
                    })
            });
        if !accepted {
            refused += 1;
        }
    }
    (out, refused)
}

/// A sweep's summary.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSummary {
    /// Runs.
    pub runs: usize,
    /// Converged runs.
    pub converged: usize,
    /// FOV exits.
    pub fov_exits: usize,
    /// Timeouts.
    pub timeouts: usize,
    /// Failed integrations.
    pub failed: usize,
    /// Random draws refused before the starts were found.
    pub refused_draws: usize,
    /// Smallest FOV margin over all runs \[px\].
    pub min_fov_margin_px: f64,
    /// Median time to goal of the converged runs \[s\].
    pub median_time_to_goal: f64,
    /// Largest final pixel error of the converged runs \[px\].
    pub max_final_error_px: f64,
    /// Smallest σ_min(J) over all runs \[m/rad\].
    pub min_sigma: f64,
    /// Smallest joint-limit distance over all runs \[rad\].
    pub min_limit_distance: f64,
    /// Largest energy rise over all runs.
    pub max_energy_rise: f64,
    /// Peak |τ_i| per joint over all runs \[N m\].
    pub peak_torque: Q7,
}

/// Runs `n` random starts in parallel.
pub fn sweep(
    servo: &PandaServo,
    space: StartSpace,
    n: usize,
    seed: u64,
    settings: &RunSettings,
) -> (SweepSummary, Vec<PandaRun>) {
    let (starts, refused) = random_starts_in(servo, space, n, seed);
    let runs: Vec<PandaRun> = starts
        .par_iter()
        .enumerate()
        .filter_map(|(i, q)| {
            let mut s = *settings;
            if let Camera::Sampled { seed: ref mut sd, .. } = s.camera {
                *sd = sd.wrapping_add(i as u64);
            }
            run(servo, *q, Q7::zeros(), &s).ok()
        })
        .collect();
    let count = |name: &str| runs.iter().filter(|r| r.outcome.name() == name).count();
    let mut times: Vec<f64> = runs
        .iter()
        .filter(|r| r.outcome == PandaOutcome::Converged)
        .map(|r| r.time_to_goal)
        .collect();
    times.sort_by(f64::total_cmp);
    let fold = |f: &dyn Fn(&PandaRun) -> f64, min: bool| {
        runs.iter()
            .map(f)
            .fold(if min { f64::INFINITY } else { 0.0 }, |a, b| {
                if min {
                    a.min(b)
                } else {
                    a.max(b)
                }
            })
    };
    let summary = SweepSummary {
        runs: runs.len(),
        converged: count("converged"),
        fov_exits: count("fov-exit"),
        timeouts: count("timeout"),
        failed: count("failed"),
        refused_draws: refused,
        min_fov_margin_px: fold(&|r| r.min_fov_margin_px, true),
        median_time_to_goal: times.get(times.len() / 2).copied().unwrap_or(f64::NAN),
        max_final_error_px: runs
            .iter()
            .filter(|r| r.outcome == PandaOutcome::Converged)
            .map(|r| r.final_pixel_error)
            .fold(0.0, f64::max),
        min_sigma: fold(&|r| r.min_sigma, true),
        min_limit_distance: fold(&|r| r.min_limit_distance, true),
        max_energy_rise: fold(&|r| r.energy_rise, false),
        peak_torque: runs
            .iter()
            .fold(Q7::zeros(), |a, r| a.zip_map(&r.peak_torque, f64::max)),
    };
    (summary, runs)
}

/// The marker's world position (for callers that hold only q).
pub fn marker(servo: &PandaServo, q: &Q7) -> Vec3 {
    servo.panda.feature_point(*q)
}
