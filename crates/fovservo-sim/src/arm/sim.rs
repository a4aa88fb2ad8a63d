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

use fovservo::camera_map::{LimitValues, MAX_LIMITS};
use fovservo::servo::StereoPixels;
use fovservo::stereo::Vec3;
use fovservo::CameraMap;
use fovservo::Mechanism;
use fovservo::NavigationFunction;
use rayon::prelude::*;

use super::law::{JointLaw, NfLaw};
use super::panda::Q7;
use super::servo::{sigma_min, PandaServo, Refusal};
use crate::noise::Gaussian;
use crate::ode::{Dopri5, OdeState, Step, System, Tolerances};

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
        /// The predictive shield. A sampled arm loop has no continuous-time
        /// guarantee, so it is never run without one.
        shield: PredictiveShield,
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
                shield: PredictiveShield::preset(),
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
    /// The feature Jacobian's σ_min fell below the servo's rank floor at
    /// this time \[s\]: the run is stopped there (module docs of
    /// [`super::servo`], "Rank").
    Singular(f64),
}

impl PandaOutcome {
    /// A short name.
    pub fn name(&self) -> &'static str {
        match self {
            PandaOutcome::Converged => "converged",
            PandaOutcome::Timeout => "timeout",
            PandaOutcome::FovExit(_) => "fov-exit",
            PandaOutcome::Failed(_) => "failed",
            PandaOutcome::Singular(_) => "singular",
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
    /// The torque in force.
    pub torque: Q7,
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
    /// The largest rise of E above E(0): at step ends with the continuous
    /// camera (0 in exact arithmetic: the integration error), at the frames
    /// with the sampled one (the held torque can raise E).
    pub energy_rise: f64,
    /// The certificate's room `α ψ(1) − E(0)` at the start.
    pub certificate_room: f64,
    /// Sampled loop: frames whose command did not keep the shield's check.
    pub unshielded_frames: usize,
    /// Sampled loop: frames on which the shield applied a stop.
    pub stops: usize,
    /// The smallest normalised margin to each image limit of the rig, in
    /// the order of [`CameraMap::image_margins`].
    pub min_margins: LimitValues,
    /// The smallest `1 − φ` (`None` when the marker left the NF's domain).
    pub min_one_minus_phi: Option<f64>,
    /// The marker's path length \[m\].
    pub path_length: f64,
    /// The marker's peak speed \[m/s\].
    pub peak_speed: f64,
    /// Accepted integration steps.
    pub steps: usize,
    /// The last state observed: `(t, q, q̇)` (at an exit, the first checked
    /// point outside, a quarter of an integration step at most past the
    /// crossing).
    pub last: (f64, Q7, Q7),
    /// Optimisation-based laws: solves that failed (the fallback applied),
    /// per accepted step of a continuous camera, per frame of a sampled one.
    pub failed_solves: usize,
    /// The trace, when asked for.
    pub trace: Vec<TraceRow>,
}

/// The torque of `law` with the exact marker (continuous camera): the
/// fallback for a failed solve (counted by the caller), `None` where the law
/// is undefined.
fn continuous_torque(servo: &PandaServo, law: &dyn JointLaw, q: &Q7, qd: &Q7) -> Option<(Q7, bool)> {
    let x = servo.panda.feature_point(*q);
    let (y, dc) = servo.pullback.rig().image_and_jacobian(x).ok()?;
    match law.torque(servo, y, dc, q, qd) {
        Ok(t) => Some((t, false)),
        Err(fovservo::Error::Infeasible { .. } | fovservo::Error::SolverFailed { .. })
            if law.is_optimising() =>
        {
            Some((servo.fallback(q, qd), true))
        }
        Err(_) => None,
    }
}

struct Continuous<'a>(&'a PandaServo, &'a dyn JointLaw);

impl System<7, 2> for Continuous<'_> {
    fn rhs(&self, _t: f64, y: &OdeState<7, 2>) -> Option<OdeState<7, 2>> {
        let q: Q7 = y.column(0).into();
        let qd: Q7 = y.column(1).into();
        let (tau, _) = continuous_torque(self.0, self.1, &q, &qd)?;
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
    pixels: Option<StereoPixels>,
    q: Q7,
}

/// The sampled loop's predictive shield (evidence, not a proof).
///
/// Before a torque is held for a frame, the controller's model predicts the
/// motion under it from the encoders' exact joint state (the loop's own
/// integrator, [`PandaServo::predicted_margin`], the marker's FOV margin
/// checked at four points of every step), and a
/// candidate is accepted when the predicted marker keeps `margin_px` from
/// every image border and from the boundary of the NF's safe set (its
/// distance in the normalised image times the focal length: the safe set
/// is the image less the preset's border and the disparity collar; a
/// marker on its boundary gets no law, measured: start 192 of the sweep sat
/// there 17 s), and every joint stays strictly inside its limits (a
/// held barrier torque does not keep them by itself) over the hold **and**
/// over the frame after it under
/// the brake computed there (a one-frame look-ahead, so that the next frame
/// still has a safe command). The candidates, in order:
///
/// ```text
/// scaled   τ(σ) = σ (τ_law − τ_base) + τ_base,   σ ∈ {1, ½, ¼, ⅛, 0},   τ_base = −τ_d + g(q)
/// stops    τ(T) = −M(q) q̇ / T + C(q, q̇) q̇ + g(q),  T ∈ {2h, h, h/2}
///          (computed-torque braking: q̈(0) = −q̇/T, the arm decelerates along its own joint velocity)
/// pulls    τ(σ) as above with σ ∈ {2, 4, 8}: a stronger pull of the NF term, tried last
/// ```
///
/// `τ_d` is the hold-consistent damping ([`PandaServo::held_damping`]):
/// the law's `−B q̇` held for a frame is unstable on the Panda's light
/// modes. The look-ahead's brake is the stop with T = h at the end of the
/// hold.
/// When no candidate keeps the look-ahead, the candidates are tried again
/// over the hold alone; when none keeps even that, the one whose predicted
/// margin is largest is applied and the frame is counted as *unshielded*
/// ([`PandaRun::unshielded_frames`]).
///
/// # What is and is not shown
/// The check is exact for the model's motion only up to the integrator's
/// error (relative tolerance 10⁻⁸) and between the checked instants; the model is the plant in fovservo's simulator and
/// agrees with MuJoCo's to 1e-7 rad over 10 s (docs/panda.md). No sound
/// bound of the excursion is used: bounds of the joint-space dynamics
/// (λ_min(M) over the joint range, ‖J M⁻¹‖, the variation of M⁻¹ over a
/// hold) that hold for every state give excursions of tens of
/// centimetres over one 1/30 s frame for this arm (docs/panda.md, "Why the
/// shield is not proven"), so the shield is **evidence**, measured by the
/// sweeps and the MuJoCo run. It trusts the model's forward kinematics and
/// the rig's calibration: the pixels enter only the law, not the check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictiveShield {
    /// The hold h \[s\] (one frame).
    pub hold: f64,
    /// The margin the predicted marker must keep \[px\].
    pub margin_px: f64,
    /// The prediction's steps are at most `hold / steps` long.
    pub steps: usize,
}

impl PredictiveShield {
    /// The `panda-stereo-sampled` preset's shield: a 30 Hz frame, 2 px, steps of at most h/8.
    pub fn preset() -> Self {
        Self {
            hold: 1.0 / 30.0,
            margin_px: 2.0,
            steps: 8,
        }
    }
}

/// The scaled candidates' factors σ, largest first (0 is the plain brake).
const SCALES: [f64; 5] = [1.0, 0.5, 0.25, 0.125, 0.0];

/// The factors above 1, tried last: near the boundary the NF's own pull
/// back is steeper than any stop, and a state moving out too fast for σ = 1
/// is turned by a stronger pull (as in the point-mass shield; measured in
/// the test `the_shield_replaces_a_command_that_would_leave_the_view_within_the_hold`).
const AMPLIFIED: [f64; 3] = [2.0, 4.0, 8.0];

/// The stops' times in frames, gentlest first.
const STOP_FRAMES: [f64; 3] = [2.0, 1.0, 0.5];

/// What [`PandaServo::sampled_command`] decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledCommand {
    /// The torque to hold.
    pub torque: Q7,
    /// Whether the frame was usable.
    pub used_frame: bool,
    /// The shield's σ (1 without a shield; 0 for a stop).
    pub sigma: f64,
    /// `Some(T)` when the shield applied the stop of time T \[s\].
    pub stop: Option<f64>,
    /// Whether the command kept the shield's check (always true without a shield).
    pub shielded: bool,
}

impl PandaServo {
    /// The sampled loop's command from a delayed frame: pixels → ŷ →
    /// `x̂ = c⁻¹(ŷ)`, moved to now by the arm's own kinematics,
    /// `x̂_now = x̂ + fk(q_now) − fk(q_frame)` (latency compensation from the
    /// encoders), then the law at `c(x̂_now)`, through the shield when one is
    /// given. Without a usable frame the law's part is `−B q̇ + g(q)`, and
    /// the shield still checks it (and may replace it by a stop).
    pub fn sampled_command(
        &self,
        pixels: Option<&StereoPixels>,
        q_frame: &Q7,
        q: &Q7,
        q_dot: &Q7,
        shield: Option<&PredictiveShield>,
    ) -> SampledCommand {
        self.sampled_command_with(&NfLaw, pixels, q_frame, q, q_dot, shield)
            .0
    }

    /// [`PandaServo::sampled_command`] for any [`JointLaw`]; also whether
    /// the law's solve failed (the fallback `−B q̇ + g(q)` was taken as
    /// the law's part).
    pub fn sampled_command_with(
        &self,
        joint_law: &dyn JointLaw,
        pixels: Option<&StereoPixels>,
        q_frame: &Q7,
        q: &Q7,
        q_dot: &Q7,
        shield: Option<&PredictiveShield>,
    ) -> (SampledCommand, bool) {
        let mut failed_solve = false;
        let hold = shield.map(|s| s.hold);
        let damping = |q: &Q7, q_dot: &Q7| match hold {
            Some(h) => self.held_damping(q, q_dot, h),
            None => self.law.damping() * q_dot,
        };
        // The law's own damping −B q̇ is replaced by the hold-consistent one.
        let swap = self.law.damping() * q_dot - damping(q, q_dot);
        let base = self.panda.gravity(*q) - damping(q, q_dot);
        let law = pixels.and_then(|p| {
            let y = self.normalise(p).ok()?;
            let x = self.pullback.rig().triangulate(y).ok()?;
            let now = x + self.panda.feature_point(*q) - self.panda.feature_point(*q_frame);
            let (y_now, dc) = self.pullback.rig().image_and_jacobian(now).ok()?;
            match joint_law.torque(self, y_now, dc, q, q_dot) {
                Ok(t) => Some(t + swap),
                Err(fovservo::Error::Infeasible { .. } | fovservo::Error::SolverFailed { .. })
                    if joint_law.is_optimising() =>
                {
                    failed_solve = true;
                    None
                }
                Err(_) => None,
            }
        });
        let used_frame = law.is_some();
        let tau = law.unwrap_or(base);
        let Some(shield) = shield else {
            return (
                SampledCommand {
                    torque: tau,
                    used_frame,
                    sigma: if used_frame { 1.0 } else { 0.0 },
                    stop: None,
                    shielded: true,
                },
                failed_solve,
            );
        };
        let h = shield.hold;
        let push = tau - base;
        let candidates = SCALES
            .iter()
            .filter(|&&s| used_frame || s == 0.0)
            .map(|&s| (base + push * s, s, None))
            .chain(STOP_FRAMES.iter().map(|&k| {
                let t = k * h;
                (self.stop_torque(q, q_dot, t), 0.0, Some(t))
            }))
            .chain(
                AMPLIFIED
                    .iter()
                    .filter(|_| used_frame)
                    .map(|&s| (base + push * s, s, None)),
            );
        let candidates: Vec<(Q7, f64, Option<f64>)> = candidates.collect();
        // From inside the band, do not come closer (as the point-mass shield).
        let need = shield.margin_px.min(self.margin_now(q));
        let mut best: Option<(f64, usize)> = None;
        for lookahead in [true, false] {
            for (i, (torque, sigma, stop)) in candidates.iter().enumerate() {
                let margin = self.predicted_margin(q, q_dot, torque, shield, lookahead);
                if margin >= need {
                    return (
                        SampledCommand {
                            torque: *torque,
                            used_frame,
                            sigma: *sigma,
                            stop: *stop,
                            shielded: true,
                        },
                        failed_solve,
                    );
                }
                if !lookahead && best.is_none_or(|(m, _)| margin > m) {
                    best = Some((margin, i));
                }
            }
        }
        let (torque, sigma, stop) = candidates[best.map_or(0, |(_, i)| i)];
        (
            SampledCommand {
                torque,
                used_frame,
                sigma,
                stop,
                shielded: false,
            },
            failed_solve,
        )
    }

    /// The damping torque for a hold of `h` \[s\], consistent with the
    /// continuous damping `B = b I` of the law: with `M(q) = V Λ Vᵀ`,
    ///
    /// ```text
    /// τ_d = V diag(λ_i (1 − e^{−b h / λ_i}) / h) Vᵀ q̇
    /// ```
    ///
    /// so that, at frozen q and without other forces, the held torque takes
    /// each mode's velocity from v to `e^{−b h/λ_i} v` over the hold, as the
    /// continuous damping would. For a heavy mode (`b h ≪ λ_i`) it is `b q̇`;
    /// for a light one it tends to `λ_i q̇ / h`, which stops the mode within
    /// the hold instead of reversing it. The plain `−B q̇` held for a frame
    /// reverses and grows every mode with `b h / λ_i > 2`: on the Panda
    /// (b = 6 N m s/rad, h = 1/30 s) that is any mode lighter than 0.1
    /// kg m², and it made the wrist chatter out of the view (measured: start
    /// 147 of `panda-stereo-sampled`, |q̇| from 5 to 300 rad/s in 0.3 s).
    pub fn held_damping(&self, q: &Q7, q_dot: &Q7, h: f64) -> Q7 {
        let b = self.law.damping()[(0, 0)];
        let eig = self.panda.mass_matrix(*q).symmetric_eigen();
        let factors = eig.eigenvalues.map(|l| {
            if l > 0.0 {
                l * (1.0 - (-b * h / l).exp()) / h
            } else {
                0.0
            }
        });
        let v = &eig.eigenvectors;
        v * factors.component_mul(&(v.transpose() * q_dot))
    }

    /// The shield's margin \[px\] at q: the least of the distance to the
    /// image borders and to the NF's safe set (normalised distance times
    /// the focal length); −1 outside, or with a joint at or past a limit.
    pub fn margin_now(&self, q: &Q7) -> f64 {
        let focal = self.calibration.intrinsics().0.columns.focal;
        let x = self.panda.feature_point(*q);
        let inside = (0..7).all(|i| q[i] > self.limits.lower[i] && q[i] < self.limits.upper[i]);
        match (self.pixels(x), self.pullback.rig().image(x)) {
            (Ok(p), Ok(y)) if inside && self.pullback.rig().visibility(x).is_ok() => self
                .fov_margin_px(&p)
                .min(self.pullback.image_nf().boundary_distance(&y) * focal),
            _ => -1.0,
        }
    }

    /// The computed-torque stop `−M(q) q̇ / T + C(q, q̇) q̇ + g(q)`: the
    /// model's joint acceleration at q is `−q̇ / T`.
    pub fn stop_torque(&self, q: &Q7, q_dot: &Q7, time: f64) -> Q7 {
        -(self.panda.mass_matrix(*q) * q_dot) / time + self.panda.chain.bias(q, q_dot)
    }

    /// The smallest margin \[px\] of the marker to the image borders and to
    /// the NF's safe set that the model predicts over one hold under the
    /// held torque `tau`, and with `lookahead` over the
    /// next hold too, under the stop of time h computed where the first hold
    /// ends; −1 when the marker leaves the view or a joint reaches a limit.
    /// The prediction is the loop's own integrator (Dormand–Prince, relative
    /// tolerance 10⁻⁸, steps of at most `hold / steps`), checked at the end
    /// and three inner points of every step on its dense output: a fixed-step
    /// RK4 with 8 steps a frame accepted commands that the joint-limit
    /// barrier's stiff torque turned into exits (test
    /// `the_shield_replaces_a_command_that_would_leave_the_view_within_the_hold`).
    pub fn predicted_margin(
        &self,
        q: &Q7,
        q_dot: &Q7,
        tau: &Q7,
        shield: &PredictiveShield,
        lookahead: bool,
    ) -> f64 {
        let tol = Tolerances {
            rtol: 1e-8,
            atol: 1e-9,
            h_max: shield.hold / shield.steps.max(1) as f64,
        };
        let mut y = OdeState::<7, 2>::zeros();
        y.set_column(0, q);
        y.set_column(1, q_dot);
        let mut ode = Dopri5::new(0.0, y, tol);
        let mut margin = f64::INFINITY;
        let mut tau = *tau;
        let margin_at = |s: &OdeState<7, 2>| self.margin_now(&s.column(0).into());
        for hold in 0..(if lookahead { 2 } else { 1 }) {
            if hold == 1 {
                let s = ode.y();
                tau = self.stop_torque(&s.column(0).into(), &s.column(1).into(), shield.hold);
            }
            let t_end = shield.hold * (hold + 1) as f64;
            let sys = Held(self, tau);
            while ode.t() < t_end - 1e-12 {
                let Ok(step) = ode.step(&sys, t_end) else {
                    return -1.0;
                };
                for k in 1..=4 {
                    let t = step.t0 + (step.t1 - step.t0) * k as f64 / 4.0;
                    margin = margin.min(margin_at(&step.at(t)));
                }
                if margin.is_nan() || margin < 0.0 {
                    return -1.0;
                }
            }
        }
        margin
    }
}

/// Runs one start under the NF law ([`run_with`]).
///
/// # Errors
/// [`Refusal`] for a start [`PandaServo::check_start`] refuses.
pub fn run(servo: &PandaServo, q0: Q7, qd0: Q7, settings: &RunSettings) -> Result<PandaRun, Refusal> {
    run_with(servo, &NfLaw, q0, qd0, settings)
}

/// Runs one start under `law`. Every law gets the starts the NF law's
/// checks accept ([`PandaServo::check_start`]: inside the limits, away from
/// rank loss, certified), so that laws are compared on the same starts. A
/// sampled camera's predictive shield goes with the laws that own it
/// ([`JointLaw::shielded`]). The run stops, as [`PandaOutcome::Singular`],
/// where the feature Jacobian's σ_min falls below the servo's rank floor
/// (checked at every point where the FOV is).
///
/// # Errors
/// [`Refusal`] for a start [`PandaServo::check_start`] refuses.
pub fn run_with(
    servo: &PandaServo,
    law: &dyn JointLaw,
    q0: Q7,
    qd0: Q7,
    settings: &RunSettings,
) -> Result<PandaRun, Refusal> {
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
        unshielded_frames: 0,
        stops: 0,
        min_margins: [f64::INFINITY; MAX_LIMITS],
        min_one_minus_phi: Some(f64::INFINITY),
        path_length: 0.0,
        peak_speed: 0.0,
        steps: 0,
        last: (0.0, q0, qd0),
        failed_solves: 0,
        trace: Vec::new(),
    };
    let mut next_trace = 0.0;
    let mut last_x = servo.panda.feature_point(q0);
    // The sampled loop records its trace at the frame times instead.
    let continuous = settings.camera == Camera::Continuous;
    // Observes a state: margins, errors, rank, trace. Returns false when the
    // run ends there (an FOV exit or the rank floor crossed).
    let mut observe = |t: f64, q: Q7, qd: Q7, report: &mut PandaRun| -> bool {
        let (x, j) = servo.panda.marker_and_jacobian(&q);
        report.last = (t, q, qd);
        report.path_length += (x - last_x).norm();
        last_x = x;
        report.peak_speed = report.peak_speed.max((j * qd).norm());
        let Ok(p) = servo.pixels(x) else {
            report.outcome = PandaOutcome::FovExit(t);
            return false;
        };
        let rig = servo.pullback.rig();
        let margin = servo.fov_margin_px(&p).min(if rig.visibility(x).is_ok() {
            f64::INFINITY
        } else {
            -1.0
        });
        report.min_fov_margin_px = report.min_fov_margin_px.min(margin);
        if let Ok(y) = rig.image(x) {
            for (best, m) in report.min_margins.iter_mut().zip(rig.image_margins(y)) {
                if m.is_finite() {
                    *best = best.min(m);
                }
            }
        }
        report.min_one_minus_phi = match (report.min_one_minus_phi, servo.pullback.value(x)) {
            (Some(a), Ok(phi)) => Some(a.min(1.0 - phi)),
            _ => None,
        };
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
        let sigma = sigma_min(&j);
        report.min_sigma = report.min_sigma.min(sigma);
        if continuous && settings.trace_dt > 0.0 && t >= next_trace {
            let torque = continuous_torque(servo, law, &q, &qd).map_or(Q7::zeros(), |(t, _)| t);
            report.trace.push(TraceRow {
                t,
                q,
                q_dot: qd,
                pixels: p,
                torque,
            });
            next_trace += settings.trace_dt;
        }
        if sigma < servo.rank.floor {
            report.outcome = PandaOutcome::Singular(t);
            return false;
        }
        true
    };
    let mut ok = observe(0.0, q0, qd0, &mut report);
    match settings.camera {
        Camera::Continuous => {
            let sys = Continuous(servo, law);
            while ok && ode.t() < settings.t_end {
                if crate::interrupt::requested() {
                    break;
                }
                let Some((step, seen)) =
                    observed_step(&mut ode, &sys, settings.t_end, &mut report, &mut observe)
                else {
                    ok = false;
                    break;
                };
                ok = seen;
                let (q, qd): (Q7, Q7) = (step.y1.column(0).into(), step.y1.column(1).into());
                if let Some((tau, failed)) = continuous_torque(servo, law, &q, &qd) {
                    report.peak_torque = report.peak_torque.zip_map(&tau, |a, b| a.max(b.abs()));
                    report.failed_solves += usize::from(failed);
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
            let shield = law.shielded().then_some(shield);
            let mut noise = Gaussian::new(seed);
            let dt = 1.0 / rate;
            let latency = latency.max(1);
            let mut frames: Vec<Frame> = Vec::new();
            let mut k = 0usize;
            while ok && ode.t() < settings.t_end - 1e-12 {
                if crate::interrupt::requested() {
                    break;
                }
                let s = ode.y();
                let (q, qd): (Q7, Q7) = (s.column(0).into(), s.column(1).into());
                // E at the frame: the held torque is not the continuous law,
                // so nothing keeps it from rising here.
                if let Ok(c) = servo.certificate(&q, &qd) {
                    report.energy_rise = report.energy_rise.max(c.energy - e0);
                }
                // Take this frame.
                let mut p = servo.pixels(servo.panda.feature_point(q)).ok();
                if let Some(p) = p.as_mut() {
                    for v in [&mut p.left.u, &mut p.left.v, &mut p.right.u, &mut p.right.v] {
                        *v += noise_px * noise.normal();
                    }
                }
                frames.push(Frame { pixels: p, q });
                // Use the one taken `latency` frames ago.
                let (pixels, q_frame) = match k.checked_sub(latency) {
                    Some(i) => (frames[i].pixels, frames[i].q),
                    None => (None, q),
                };
                let (command, failed) =
                    servo.sampled_command_with(law, pixels.as_ref(), &q_frame, &q, &qd, shield.as_ref());
                report.failed_solves += usize::from(failed);
                if !command.shielded {
                    report.unshielded_frames += 1;
                }
                if command.stop.is_some() {
                    report.stops += 1;
                }
                let tau = command.torque;
                if settings.trace_dt > 0.0 {
                    if let Ok(pixels) = servo.pixels(servo.panda.feature_point(q)) {
                        report.trace.push(TraceRow {
                            t: ode.t(),
                            q,
                            q_dot: qd,
                            pixels,
                            torque: tau,
                        });
                    }
                }
                report.peak_torque = report.peak_torque.zip_map(&tau, |a, b| a.max(b.abs()));
                let t_next = ((k + 1) as f64 * dt).min(settings.t_end);
                let sys = Held(servo, tau);
                ode.reset(s);
                while ode.t() < t_next - 1e-12 {
                    if !matches!(
                        observed_step(&mut ode, &sys, t_next, &mut report, &mut observe),
                        Some((_, true))
                    ) {
                        ok = false;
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

/// One integrator step towards `t_stop`, counted in `report` and observed
/// at four points across it (up to the first where `observe` ends the run):
/// the step and whether the run goes on; `None` when the integrator failed
/// (the report's outcome then says when).
fn observed_step(
    ode: &mut Dopri5<7, 2>,
    sys: &impl System<7, 2>,
    t_stop: f64,
    report: &mut PandaRun,
    observe: &mut impl FnMut(f64, Q7, Q7, &mut PandaRun) -> bool,
) -> Option<(Step<7, 2>, bool)> {
    let Ok(step) = ode.step(sys, t_stop) else {
        report.outcome = PandaOutcome::Failed(ode.t());
        return None;
    };
    report.steps += 1;
    let seen = (1..=4).all(|k| {
        let t = step.t0 + (step.t1 - step.t0) * k as f64 / 4.0;
        let s = step.at(t);
        observe(t, s.column(0).into(), s.column(1).into(), report)
    });
    Some((step, seen))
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
    /// Runs stopped where σ_min(J) fell below the rank floor.
    pub singular: usize,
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
    /// Sampled loop: runs with at least one unshielded frame.
    pub runs_with_unshielded_frames: usize,
    /// Sampled loop: unshielded frames over all runs.
    pub unshielded_frames: usize,
    /// Sampled loop: frames with a stop over all runs.
    pub stops: usize,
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
        singular: count("singular"),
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
        runs_with_unshielded_frames: runs.iter().filter(|r| r.unshielded_frames > 0).count(),
        unshielded_frames: runs.iter().map(|r| r.unshielded_frames).sum(),
        stops: runs.iter().map(|r| r.stops).sum(),
    };
    (summary, runs)
}

/// The marker's world position (for callers that hold only q).
pub fn marker(servo: &PandaServo, q: &Q7) -> Vec3 {
    servo.panda.feature_point(*q)
}

/// The model's motion under a torque held for `h` seconds from `(q, q̇)`,
/// with the closed loop's integrator and tolerances (the plant of the
/// sampled loop between two frames; the Python package's `PandaServo.hold`).
///
/// # Errors
/// The integrator's error (a state where the dynamics are undefined).
pub fn hold_torque(
    servo: &PandaServo,
    q: &Q7,
    q_dot: &Q7,
    tau: &Q7,
    h: f64,
) -> Result<(Q7, Q7), crate::ode::OdeError> {
    let mut y = OdeState::<7, 2>::zeros();
    y.set_column(0, q);
    y.set_column(1, q_dot);
    let tol = Tolerances {
        rtol: 1e-9,
        atol: 1e-10,
        h_max: 0.004,
    };
    let mut ode = Dopri5::new(0.0, y, tol);
    let sys = Held(servo, *tau);
    while ode.t() < h - 1e-12 {
        ode.step(&sys, h)?;
    }
    let s = ode.y();
    Ok((s.column(0).into(), s.column(1).into()))
}
