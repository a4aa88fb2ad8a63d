//! The measurement-first servo: pixels from both cameras in, command out.
//!
//! A robot's loop has, each frame, the feature's pixel coordinates in two
//! cameras and the time the frame was taken, not a world point. [`Servo`]
//! is built once from the calibrated rig (pixel intrinsics per camera and
//! axis, [`Calibration`]), the image-space NF (which fixes the goal), the
//! law and, optionally, the sampled-data shield; its per-frame call
//! [`Servo::frame`] does the rest:
//!
//! ```text
//! pixels ──normalise──► ŷ ──(rows fused, consistency checked)──► x̂ = c⁻¹(ŷ)
//!   x̂_now = x̂ + Σ_holds ∫ ẋ ds over [t_frame, t_now]      (latency compensation)
//!   command = law(c(x̂_now), Dc(x̂_now), q, q̇)  ──shield──►  σ* command
//! ```
//!
//! The servo remembers the commands it issued (a fixed ring of
//! [`HISTORY`] holds, no allocation), so it knows how far the robot has
//! moved since the frame was taken: a kinematic plant moves `u Δt` under a
//! held velocity `u`; a mechanism moves `v Δt + ½ a Δt²` under a held torque,
//! with `v = J_fk q̇` and `a = J_fk q̈` from its model ([`Mechanism`]).
//!
//! # Which camera is which
//! Camera 1 gives `y1`, camera 2 gives `y2` (as everywhere in fovservo).
//! For the rectified stereo pair (and the parallel planar rig, Case 1)
//! camera 1 sits at `+δ/2` along the rig's x axis (to the right, looking
//! along +z) and camera 2 at `−δ/2`: camera 1 is the **right** camera and
//! camera 2 the **left** one, as in the usual stereo convention where the
//! disparity `u_left − u_right` is positive in front of the pair.
//! [`StereoPixels`] names its fields `left` and `right` so that the two
//! cannot be swapped by position; a swapped pair has a negative disparity,
//! which [`FrameError::Swapped`] reports.
//!
//! # Example
//! ```
//! use fovservo::servo::{Joints, PinholeIntrinsics, Pixel, Servo, ServoLaw, StereoCalibration, StereoPixels};
//! use fovservo::stereo::{PrismNf, StereoPullback, StereoRig, Vec3};
//! use fovservo::{FirstOrder, Fov, Intrinsics, Metric, PointMass};
//! /* Rig: 640×480 px, f = 500 px, 0.2 m baseline */
//! let axis = |principal: f64, size: f64| Intrinsics::new(500.0, principal, size);
//! let camera = PinholeIntrinsics { columns: axis(320.0, 640.0)?, rows: axis(240.0, 480.0)? };
//! let calibration = StereoCalibration::new(camera, camera, Some(2.0))?;
//! let (cols, rows) = calibration.limits();
//! let rig = StereoRig::new(0.2, cols, rows)?;
//! /* Goal: the point 1 m in front of the pair, 5 cm below its axis */
//! let nf = PrismNf::new(cols, rows, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.05))?;
//! let phi = StereoPullback::new(rig, nf)?;
//! /* Controller */
//! let law = ServoLaw::NfFirst(FirstOrder::new(1.0, Metric::Image, Some(0.5))?);
//! let mut servo = Servo::new(phi, calibration, law, PointMass::new(1.0, Vec3::zeros())?);
//! /* One frame: where both cameras see the feature \[px\], taken at t = 0 s, used at t = 0.02 s */
//! let frame = StereoPixels {
//!     left: Pixel { u: 370.0, v: 205.0 },
//!     right: Pixel { u: 290.0, v: 205.5 },
//! };
//! let out = servo.frame(&frame, 0.0, 0.02, Joints::default()).map_err(|d| d.reason)?;
//! assert!(out.command.norm() > 0.0);
//! assert!(out.diagnostics.fov_margin > 0.0);
//! assert_eq!(out.diagnostics.row_disagreement_px, Some(0.5));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use core::fmt;

use crate::camera::{Fov, Intrinsics};
use crate::camera_map::CameraMap;
use crate::control::{
    saturate, CbfForce, CbfVelocity, Classical, FirstOrder, ImageDynamics, Mechanism, SafeImage, SecondOrder,
    Shield,
};
use crate::error::{self, Error};
use crate::math::{MatN, Real, Vec2, VecN};
use crate::nav::{NavigationFunction, Pullback};
use crate::stereo::Vec3;

/// How many issued commands the servo remembers: the latency it can
/// compensate, in frames.
pub const HISTORY: usize = 32;

/// One measured pixel `(u, v)`: column and row \[px\].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pixel {
    /// Column \[px\].
    pub u: Real,
    /// Row \[px\].
    pub v: Real,
}

/// What both cameras of a planar rig measure in one frame: each camera's
/// single image coordinate \[px\].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarPixels {
    /// Camera 1 (gives `y1`; the right camera of a parallel rig) \[px\].
    pub camera1: Real,
    /// Camera 2 (gives `y2`; the left camera of a parallel rig) \[px\].
    pub camera2: Real,
}

/// What both cameras of a rectified stereo pair measure in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StereoPixels {
    /// The left camera (camera 2, at `−δ/2`, gives `y2`) \[px\].
    pub left: Pixel,
    /// The right camera (camera 1, at `+δ/2`, gives `y1`) \[px\].
    pub right: Pixel,
}

/// The pixel intrinsics of one stereo camera, per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeIntrinsics {
    /// Columns: `f_x`, `c_x`, image width.
    pub columns: Intrinsics,
    /// Rows: `f_y`, `c_y`, image height.
    pub rows: Intrinsics,
}

/// A normalised measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalised<const N: usize> {
    /// The image `ŷ` in normalised coordinates.
    pub image: VecN<N>,
    /// Stereo: how far the two measured rows disagree \[px\].
    pub row_disagreement_px: Option<Real>,
}

/// A rig's pixel calibration: how a frame of pixels becomes a normalised
/// image `ŷ ∈ ℝᴺ`.
pub trait Calibration<const N: usize> {
    /// What both cameras measure in one frame \[px\].
    type Frame;

    /// `ŷ` from a frame, with the consistency checks of the rig.
    ///
    /// # Errors
    /// [`FrameError::NonFinite`], [`FrameError::RowsDisagree`],
    /// [`FrameError::Swapped`].
    fn normalise(&self, frame: &Self::Frame) -> Result<Normalised<N>, FrameError>;

    /// The bound on a normalised coordinate's error for a pixel error bound
    /// `pixels` \[px\] (the largest over the axes).
    fn normalised_error(&self, pixels: Real) -> Real;
}

/// Both planar cameras' intrinsics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarCalibration {
    /// Camera 1's.
    pub camera1: Intrinsics,
    /// Camera 2's.
    pub camera2: Intrinsics,
}

impl PlanarCalibration {
    /// The FOVs the intrinsics give (pixel coordinates over `[0, width]`).
    pub fn fovs(&self) -> [Fov; 2] {
        [
            Fov::from_intrinsics(&self.camera1),
            Fov::from_intrinsics(&self.camera2),
        ]
    }
}

impl Calibration<2> for PlanarCalibration {
    type Frame = PlanarPixels;

    fn normalise(&self, frame: &PlanarPixels) -> Result<Normalised<2>, FrameError> {
        for (camera, value) in [(1, frame.camera1), (2, frame.camera2)] {
            if !value.is_finite() {
                return Err(FrameError::NonFinite { camera, value });
            }
        }
        Ok(Normalised {
            image: Vec2::new(
                self.camera1.normalize(frame.camera1),
                self.camera2.normalize(frame.camera2),
            ),
            row_disagreement_px: None,
        })
    }

    fn normalised_error(&self, pixels: Real) -> Real {
        pixels / self.camera1.focal.min(self.camera2.focal)
    }
}

/// A rectified pair's intrinsics and how far its rows may disagree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoCalibration {
    left: PinholeIntrinsics,
    right: PinholeIntrinsics,
    row_tolerance_px: Option<Real>,
}

impl StereoCalibration {
    /// The pair's intrinsics, and the largest row disagreement \[px\] a frame
    /// may have (`None`: any).
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a tolerance ≤ 0, [`Error::NonFinite`].
    pub fn new(
        left: PinholeIntrinsics,
        right: PinholeIntrinsics,
        row_tolerance_px: Option<Real>,
    ) -> Result<Self, Error> {
        error::positive_if_given("row tolerance [px]", row_tolerance_px)?;
        Ok(Self {
            left,
            right,
            row_tolerance_px,
        })
    }

    /// The normalised column and row limits both images share (the
    /// intersection of the two cameras').
    pub fn limits(&self) -> (Fov, Fov) {
        let span = |a: &Intrinsics, b: &Intrinsics| {
            let (fa, fb) = (Fov::from_intrinsics(a), Fov::from_intrinsics(b));
            let (lo, hi) = (fa.min().max(fb.min()), fa.max().min(fb.max()));
            Fov::new(lo, hi).unwrap_or(fa)
        };
        (
            span(&self.left.columns, &self.right.columns),
            span(&self.left.rows, &self.right.rows),
        )
    }

    /// The normalised error bound of a pixel error bound `pixels` \[px\]
    /// (for [`Shield::new`]): `pixels / f` with the smallest focal length.
    pub fn normalised_error_bound(&self, pixels: Real) -> Real {
        Calibration::normalised_error(self, pixels)
    }

    /// The largest row disagreement a frame may have \[px\].
    pub fn row_tolerance_px(&self) -> Option<Real> {
        self.row_tolerance_px
    }

    /// The left and right cameras' intrinsics.
    pub fn intrinsics(&self) -> (PinholeIntrinsics, PinholeIntrinsics) {
        (self.left, self.right)
    }
}

impl Calibration<3> for StereoCalibration {
    type Frame = StereoPixels;

    /// `y1` from the right camera's column, `y2` from the left's, the row
    /// `y3` the mean of both normalised rows.
    fn normalise(&self, frame: &StereoPixels) -> Result<Normalised<3>, FrameError> {
        for (camera, value) in [
            (1, frame.right.u),
            (1, frame.right.v),
            (2, frame.left.u),
            (2, frame.left.v),
        ] {
            if !value.is_finite() {
                return Err(FrameError::NonFinite { camera, value });
            }
        }
        let y1 = self.right.columns.normalize(frame.right.u);
        let y2 = self.left.columns.normalize(frame.left.u);
        if y2 - y1 <= 0.0 {
            return Err(FrameError::Swapped { disparity: y2 - y1 });
        }
        let disagreement = (frame.right.v - frame.left.v).abs();
        if let Some(tolerance) = self.row_tolerance_px {
            if disagreement > tolerance {
                return Err(FrameError::RowsDisagree {
                    disagreement_px: disagreement,
                    tolerance_px: tolerance,
                });
            }
        }
        let row = 0.5 * (self.right.rows.normalize(frame.right.v) + self.left.rows.normalize(frame.left.v));
        Ok(Normalised {
            image: Vec3::new(y1, y2, row),
            row_disagreement_px: Some(disagreement),
        })
    }

    fn normalised_error(&self, pixels: Real) -> Real {
        let f = self
            .left
            .columns
            .focal
            .min(self.right.columns.focal)
            .min(self.left.rows.focal)
            .min(self.right.rows.focal);
        pixels / f
    }
}

/// Why a frame could not be used. The servo then issues (and remembers) a
/// safe fallback command, returned beside the reason in [`Dropped`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum FrameError {
    /// A pixel coordinate is NaN or infinite.
    NonFinite {
        /// Camera number (1: right, 2: left).
        camera: u8,
        /// The value.
        value: Real,
    },
    /// The rows the two cameras measured disagree by more than the
    /// rectification and noise allow.
    RowsDisagree {
        /// `|v_right − v_left|` \[px\].
        disagreement_px: Real,
        /// The tolerance \[px\].
        tolerance_px: Real,
    },
    /// The disparity `y2 − y1` is not positive: the point would be behind
    /// the pair — most likely the left and right images are swapped.
    Swapped {
        /// `y2 − y1` (normalised).
        disparity: Real,
    },
    /// The frame was taken after the time it is used at, or before the
    /// oldest command the servo remembers, or the clock ran backwards (`now`
    /// before the last command issued).
    Time {
        /// When the frame was taken \[s\].
        captured_at: Real,
        /// When it is used \[s\].
        now: Real,
        /// The oldest time the servo can predict from \[s\].
        oldest: Real,
    },
    /// No measurement this frame: the feature was not found in a camera,
    /// or the frame was lost.
    NoMeasurement,
    /// The core could not evaluate the law (no triangulation, outside the
    /// NF's domain, a singular Jacobian).
    Core(Error),
}

impl From<Error> for FrameError {
    fn from(e: Error) -> Self {
        FrameError::Core(e)
    }
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FrameError::NonFinite { camera, value } => {
                write!(f, "camera {camera} measured a non-finite pixel coordinate ({value})")
            }
            FrameError::RowsDisagree {
                disagreement_px,
                tolerance_px,
            } => write!(
                f,
                "the two cameras' rows disagree by {disagreement_px} px, more than the tolerance {tolerance_px} px: the pair is not rectified, or one camera sees another point"
            ),
            FrameError::Swapped { disparity } => write!(
                f,
                "the disparity y2 − y1 = {disparity} is not positive: the point would be behind the pair; are the left and right images swapped? (left = camera 2 at −δ/2, right = camera 1 at +δ/2)"
            ),
            FrameError::Time {
                captured_at,
                now,
                oldest,
            } => write!(
                f,
                "a frame taken at t = {captured_at} s cannot be used at t = {now} s: it must be taken no later than it is used and no earlier than {oldest} s (the oldest command remembered), and the time used must not run backwards"
            ),
            FrameError::NoMeasurement => write!(f, "no measurement: a camera did not find the feature, or the frame was lost"),
            FrameError::Core(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for FrameError {}

/// A frame the servo could not use: why, and the fallback command it
/// issued instead (zero velocity for a first-order law; damping and gravity
/// compensation, `−B q̇ + g(q)`, for a second-order one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dropped<const N: usize> {
    /// Why.
    pub reason: FrameError,
    /// The command issued instead.
    pub fallback: VecN<N>,
}

impl<const N: usize> fmt::Display for Dropped<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "frame dropped: {}", self.reason)
    }
}

impl<const N: usize> core::error::Error for Dropped<N> {}

/// The robot's own state: configuration `q` and its rate `q̇` (for a point
/// or a point mass, the feature's position and velocity; a first-order law
/// on a kinematic point reads neither).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joints<const N: usize> {
    /// `q`.
    pub q: VecN<N>,
    /// `q̇`.
    pub q_dot: VecN<N>,
}

impl<const N: usize> Default for Joints<N> {
    fn default() -> Self {
        Self {
            q: VecN::<N>::zeros(),
            q_dot: VecN::<N>::zeros(),
        }
    }
}

/// The law a servo runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ServoLaw<const N: usize> {
    /// NF, first order: a velocity `u = −g M ∇φ` (kinematic plant).
    NfFirst(FirstOrder<N>),
    /// NF, second order: a torque `τ = −α J_fkᵀ ∇φ − B q̇ + g(q)`.
    NfSecond(SecondOrder<N>),
    /// Classical IBVS velocity law `u = −λ J⁺ (y − y*)` (eq. 1.1).
    ClassicalVelocity(Classical<N>),
    /// Classical IBVS as a force with damping:
    /// `τ = −λ (Dc J_fk)⁺ (y − y*) − B q̇ + g(q)`.
    ClassicalForce {
        /// The law.
        law: Classical<N>,
        /// Damping B.
        damping: MatN<N>,
        /// Per-axis torque limits.
        torque_limit: Option<VecN<N>>,
    },
    /// Computed-torque tracking of the classical velocity command:
    /// `τ = M(q) k_v (u_c − q̇) + C(q, q̇) q̇ + g(q)`, `u_c = −λ (Dc J_fk)⁺ (y − y*)`.
    ClassicalTracking {
        /// The velocity law `u_c`.
        law: Classical<N>,
        /// Velocity-tracking gain `k_v` \[1/s\].
        tracking_gain: Real,
        /// Per-axis torque limits.
        torque_limit: Option<VecN<N>>,
    },
    /// The classical velocity law filtered by a CBF-QP on every facet of
    /// the safe image set ([`crate::control::cbf`]).
    CbfVelocity(CbfVelocity<N>),
    /// The classical PD force filtered by an exponential CBF-QP on every
    /// facet, with the torque limits ([`crate::control::cbf`]).
    CbfForce(CbfForce<N>),
    /// The image-based MPC, solved each frame ([`crate::control::mpc`];
    /// allocates: a baseline, not the real-time core).
    #[cfg(feature = "mpc")]
    Mpc(crate::control::mpc::Mpc<N>),
}

impl<const N: usize> ServoLaw<N> {
    /// 1 (a velocity command) or 2 (a torque).
    pub fn order(&self) -> u8 {
        match self {
            ServoLaw::NfFirst(_) | ServoLaw::ClassicalVelocity(_) | ServoLaw::CbfVelocity(_) => 1,
            #[cfg(feature = "mpc")]
            ServoLaw::Mpc(m) => m.order(),
            _ => 2,
        }
    }

    /// Whether the law solves an optimisation problem each step (CBF-QP,
    /// MPC), which can be infeasible.
    pub fn is_optimising(&self) -> bool {
        match self {
            ServoLaw::CbfVelocity(_) | ServoLaw::CbfForce(_) => true,
            #[cfg(feature = "mpc")]
            ServoLaw::Mpc(_) => true,
            _ => false,
        }
    }

    /// A short name, as in reports: `nf-first-order`, `classical-velocity`, ….
    pub fn name(&self) -> &'static str {
        match self {
            ServoLaw::NfFirst(_) => "nf-first-order",
            ServoLaw::NfSecond(_) => "nf-second-order",
            ServoLaw::ClassicalVelocity(_) => "classical-velocity",
            ServoLaw::ClassicalForce { .. } => "classical-pd",
            ServoLaw::ClassicalTracking { .. } => "classical-ct",
            ServoLaw::CbfVelocity(_) | ServoLaw::CbfForce(_) => "cbf-qp",
            #[cfg(feature = "mpc")]
            ServoLaw::Mpc(_) => "mpc",
        }
    }
}

/// What the servo saw and decided in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics<const N: usize> {
    /// The normalised measurement `ŷ`.
    pub image: VecN<N>,
    /// `x̂ = c⁻¹(ŷ)`, where the feature was when the frame was taken.
    pub measured_point: VecN<N>,
    /// Where the servo predicts it is now (latency compensation).
    pub predicted_point: VecN<N>,
    /// φ at the predicted point (NF laws).
    pub phi: Option<Real>,
    /// The smallest normalised FOV margin of the measurement (negative
    /// outside the view).
    pub fov_margin: Real,
    /// NF second order: the certificate's room `α ψ(1) − E` at the
    /// predicted state (positive: the certificate holds).
    pub certificate_room: Option<Real>,
    /// The shield's factor σ* ∈ [0, 1] (2, 4 or 8 for the point mass's last
    /// resort), when it ran.
    pub shield_factor: Option<Real>,
    /// Why the shield could not certify the command, when it could not.
    pub shield_event: Option<crate::control::ShieldEvent>,
    /// Stereo: how far the two measured rows disagree \[px\].
    pub row_disagreement_px: Option<Real>,
}

/// A command and its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoCommand<const N: usize> {
    /// The command to apply until the next frame: a velocity \[m/s\] for a
    /// first-order law, a torque or force for a second-order one.
    pub command: VecN<N>,
    /// What the servo saw and decided.
    pub diagnostics: Diagnostics<N>,
}

/// One issued command, held from `t` until the next.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Hold<const N: usize> {
    t: Real,
    /// Feature velocity at the start of the hold.
    velocity: VecN<N>,
    /// Feature acceleration during the hold (0 for a velocity command).
    acceleration: VecN<N>,
}

/// The measurement-first servo (see the module docs).
///
/// Generic in the dimension N (2: planar rigs, 3: the stereo pair), the
/// camera map `C`, the image NF `F`, the pixel calibration `K` and the
/// controller's model of the robot `M`. Nothing allocates: the history is a
/// fixed ring.
#[derive(Debug, Clone, Copy)]
pub struct Servo<F, C, K, M, const N: usize> {
    pullback: Pullback<F, C, N>,
    calibration: K,
    law: ServoLaw<N>,
    mechanism: M,
    shield: Option<Shield>,
    compensate_latency: bool,
    history: [Hold<N>; HISTORY],
    /// Number of holds remembered (≤ HISTORY); the newest is at `head − 1`.
    len: usize,
    head: usize,
}

impl<const N: usize, F, C, K, M> Servo<F, C, K, M, N>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    K: Calibration<N>,
    M: Mechanism<N>,
    Pullback<F, C, N>: SafeImage<N>,
{
    /// A servo for the calibrated rig and NF `pullback` (the goal is the
    /// NF's), the pixel `calibration`, the `law` and the controller's model
    /// of the robot. Latency compensation is on; no shield.
    pub fn new(pullback: Pullback<F, C, N>, calibration: K, law: ServoLaw<N>, mechanism: M) -> Self {
        let empty = Hold {
            t: Real::NEG_INFINITY,
            velocity: VecN::<N>::zeros(),
            acceleration: VecN::<N>::zeros(),
        };
        Self {
            pullback,
            calibration,
            law,
            mechanism,
            shield: None,
            compensate_latency: true,
            history: [empty; HISTORY],
            len: 0,
            head: 0,
        }
    }

    /// The same servo with the sampled-data shield (first-order laws, and
    /// the NF second-order law on a point mass).
    pub fn with_shield(self, shield: Option<Shield>) -> Self {
        Self { shield, ..self }
    }

    /// Whether to predict the current position from the commands issued
    /// since the frame was taken (on by default; the shield always does).
    pub fn with_latency_compensation(self, on: bool) -> Self {
        Self {
            compensate_latency: on,
            ..self
        }
    }

    /// The calibrated pullback.
    pub fn pullback(&self) -> &Pullback<F, C, N> {
        &self.pullback
    }

    /// The law.
    pub fn law(&self) -> &ServoLaw<N> {
        &self.law
    }

    /// The pixel calibration.
    pub fn calibration(&self) -> &K {
        &self.calibration
    }

    /// The controller's model of the robot.
    pub fn mechanism(&self) -> &M {
        &self.mechanism
    }

    /// The shield, if any.
    pub fn shield(&self) -> Option<&Shield> {
        self.shield.as_ref()
    }

    /// Forgets every issued command (a new run).
    pub fn reset(&mut self) {
        self.len = 0;
        self.head = 0;
    }

    /// The per-frame call: the frame of pixels taken at `captured_at` \[s\],
    /// used now at `now` \[s\], and the robot's own state now. Returns the
    /// command to hold until the next call, and remembers it.
    ///
    /// # Errors
    /// [`Dropped`] with the reason and the fallback command that was issued
    /// instead (see [`FrameError`]).
    pub fn frame(
        &mut self,
        frame: &K::Frame,
        captured_at: Real,
        now: Real,
        joints: Joints<N>,
    ) -> Result<ServoCommand<N>, Dropped<N>> {
        match self.calibration.normalise(frame) {
            Ok(n) => self.frame_normalised(n, captured_at, now, joints),
            Err(reason) => Err(self.drop_frame(reason, now, joints)),
        }
    }

    /// [`Servo::frame`] from an already normalised measurement.
    ///
    /// # Errors
    /// As [`Servo::frame`].
    pub fn frame_normalised(
        &mut self,
        measurement: Normalised<N>,
        captured_at: Real,
        now: Real,
        joints: Joints<N>,
    ) -> Result<ServoCommand<N>, Dropped<N>> {
        match self.decide(measurement, captured_at, now, joints) {
            Ok(out) => {
                self.remember(now, joints, out.command);
                Ok(out)
            }
            Err(reason) => Err(self.drop_frame(reason, now, joints)),
        }
    }

    /// A frame without a measurement (the feature not found, the frame
    /// lost): issues and remembers the fallback.
    pub fn unusable(&mut self, now: Real, joints: Joints<N>) -> Dropped<N> {
        self.drop_frame(FrameError::NoMeasurement, now, joints)
    }

    /// The law at an image `y` with no history, latency or shield: what a
    /// continuous, exact camera gives.
    ///
    /// # Errors
    /// A core error when `y` does not triangulate, is outside the NF's
    /// domain, or a Jacobian is singular.
    #[inline]
    pub fn command_at_image(&self, y: VecN<N>, joints: Joints<N>) -> Result<VecN<N>, Error> {
        let x = self.pullback.rig().triangulate(y)?;
        let dc = self.pullback.rig().jacobian(x)?;
        self.law_at(y, dc, joints).map(|(u, _)| u)
    }

    /// The fallback command: zero velocity (first order), damping and
    /// gravity compensation only (second order).
    pub fn fallback(&self, joints: Joints<N>) -> VecN<N> {
        let Joints { q, q_dot } = joints;
        let damping = match self.law {
            ServoLaw::NfFirst(_) | ServoLaw::ClassicalVelocity(_) | ServoLaw::CbfVelocity(_) => {
                return VecN::<N>::zeros()
            }
            #[cfg(feature = "mpc")]
            ServoLaw::Mpc(l) if l.order() == 1 => return VecN::<N>::zeros(),
            #[cfg(feature = "mpc")]
            ServoLaw::Mpc(l) => l.damping(),
            ServoLaw::CbfForce(l) => l.damping(),
            ServoLaw::NfSecond(l) => l.damping(),
            ServoLaw::ClassicalForce { damping, .. } => damping,
            ServoLaw::ClassicalTracking { tracking_gain, .. } => {
                self.mechanism.mass_matrix(q) * tracking_gain
            }
        };
        -damping * q_dot + self.mechanism.gravity(q)
    }

    fn drop_frame(&mut self, reason: FrameError, now: Real, joints: Joints<N>) -> Dropped<N> {
        let fallback = self.fallback(joints);
        self.remember(now, joints, fallback);
        Dropped { reason, fallback }
    }

    /// The law's command at image `y` with Jacobian `Dc`, and φ for NF laws.
    fn law_at(&self, y: VecN<N>, dc: MatN<N>, joints: Joints<N>) -> Result<(VecN<N>, Option<Real>), Error> {
        let Joints { q, q_dot } = joints;
        let m = &self.mechanism;
        match self.law {
            ServoLaw::NfFirst(law) => {
                let at = self.pullback.evaluate_image(y, dc)?;
                Ok((law.command_from(&at)?, Some(at.phi)))
            }
            ServoLaw::NfSecond(law) => {
                let at = self.pullback.evaluate_image(y, dc)?;
                let grad_phi_q = m.feature_jacobian(q).transpose() * at.grad_task;
                Ok((
                    law.torque_at(at.phi, grad_phi_q, q_dot, m.gravity(q))?,
                    Some(at.phi),
                ))
            }
            ServoLaw::ClassicalVelocity(law) => Ok((law.velocity(y, dc)?, None)),
            ServoLaw::ClassicalForce {
                law,
                damping,
                torque_limit,
            } => {
                let j = dc * m.feature_jacobian(q);
                Ok((law.force(y, j, q_dot, damping, m.gravity(q), torque_limit)?, None))
            }
            ServoLaw::ClassicalTracking {
                law,
                tracking_gain,
                torque_limit,
            } => {
                let u = law.velocity(y, dc * m.feature_jacobian(q))?;
                let tau =
                    m.mass_matrix(q) * ((u - q_dot) * tracking_gain) + m.bias_force(q, q_dot) + m.gravity(q);
                let tau = saturate::per_axis(tau, torque_limit);
                if tau.iter().all(|v| v.is_finite()) {
                    Ok((tau, None))
                } else {
                    Err(Error::NotRepresentable {
                        what: "the computed torque",
                    })
                }
            }
            ServoLaw::CbfVelocity(law) => {
                Ok((law.velocity(y, dc, &self.pullback.image_facets())?.command, None))
            }
            ServoLaw::CbfForce(law) => {
                let model = self.image_dynamics(y, dc, joints)?;
                let j = dc * m.feature_jacobian(q);
                let out = law.torque(y, j, q_dot, m.gravity(q), &model, &self.pullback.image_facets())?;
                Ok((out.command, None))
            }
            #[cfg(feature = "mpc")]
            ServoLaw::Mpc(law) => {
                let facets = self.pullback.image_facets();
                let plan = if law.order() == 1 {
                    law.plan_velocity(y, dc, &facets)?
                } else {
                    let model = self.image_dynamics(y, dc, joints)?;
                    law.plan_force(y, &model, m.gravity(q), &facets)?
                };
                Ok((plan.command, None))
            }
        }
    }

    /// The image-space model of a second-order plant at image `y`
    /// (triangulated for the camera map's Hessians) and the joint state.
    fn image_dynamics(&self, y: VecN<N>, dc: MatN<N>, joints: Joints<N>) -> Result<ImageDynamics<N>, Error> {
        let rig = self.pullback.rig();
        let hessians = rig.image_hessians(rig.triangulate(y)?)?;
        ImageDynamics::new(dc, &hessians, &self.mechanism, joints.q, joints.q_dot)
    }

    /// The displacement of the feature over `[from, to]` under the
    /// remembered holds.
    fn moved_since(&self, from: Real, to: Real) -> VecN<N> {
        let mut moved = VecN::<N>::zeros();
        let mut end = to;
        for k in 0..self.len {
            let hold = &self.history[(self.head + HISTORY - 1 - k) % HISTORY];
            let (b, e) = (hold.t.max(from), end.min(to));
            if e > b {
                let (sb, se) = (b - hold.t, e - hold.t);
                moved += hold.velocity * (se - sb) + hold.acceleration * (0.5 * (se * se - sb * sb));
            }
            if hold.t <= from {
                break;
            }
            end = hold.t;
        }
        moved
    }

    fn newest(&self) -> Real {
        if self.len == 0 {
            Real::NEG_INFINITY
        } else {
            self.history[(self.head + HISTORY - 1) % HISTORY].t
        }
    }

    fn oldest(&self) -> Real {
        if self.len < HISTORY {
            Real::NEG_INFINITY
        } else {
            self.history[self.head % HISTORY].t
        }
    }

    /// Records the command issued at `now` (a clock that runs backwards
    /// records nothing: the holds stay in time order).
    fn remember(&mut self, now: Real, joints: Joints<N>, command: VecN<N>) {
        if now.is_nan() || now < self.newest() {
            return;
        }
        let Joints { q, q_dot } = joints;
        let (velocity, acceleration) = if self.law.order() == 1 {
            (command, VecN::<N>::zeros())
        } else {
            let j = self.mechanism.feature_jacobian(q);
            (j * q_dot, j * self.mechanism.acceleration(q, q_dot, command))
        };
        self.history[self.head] = Hold {
            t: now,
            velocity,
            acceleration,
        };
        self.head = (self.head + 1) % HISTORY;
        self.len = (self.len + 1).min(HISTORY);
    }

    fn decide(
        &self,
        measurement: Normalised<N>,
        captured_at: Real,
        now: Real,
        joints: Joints<N>,
    ) -> Result<ServoCommand<N>, FrameError> {
        let oldest = self.oldest();
        if !(captured_at <= now && captured_at >= oldest && now >= self.newest()) {
            return Err(FrameError::Time {
                captured_at,
                now,
                oldest,
            });
        }
        let y = measurement.image;
        let rig = self.pullback.rig();
        let measured_point = rig.triangulate(y)?;
        let compensating = (self.compensate_latency || self.shield.is_some()) && captured_at < now;
        let moved = if compensating {
            self.moved_since(captured_at, now)
        } else {
            VecN::<N>::zeros()
        };
        let predicted_point = measured_point + moved;
        let mut diagnostics = Diagnostics {
            image: y,
            measured_point,
            predicted_point,
            phi: None,
            fov_margin: rig.min_image_margin(y),
            certificate_room: None,
            shield_factor: None,
            shield_event: None,
            row_disagreement_px: measurement.row_disagreement_px,
        };
        let Joints { q, q_dot } = joints;
        let command = match (self.shield, self.law) {
            (Some(shield), ServoLaw::NfSecond(law)) => {
                // The NF term at the predicted position, scaled so that the
                // held motion keeps the margin and the energy below its
                // level; damping and gravity compensation always in full.
                let at = self.pullback.evaluate(predicted_point)?;
                // The damping this frame's torque holds (shaped at φ).
                let law = law.held_at(at.phi);
                let m = &self.mechanism;
                let nf_force = -(m.feature_jacobian(q).transpose() * at.grad_task)
                    * (law.alpha() * law.gradient_scale(at.phi));
                let rest = -(law.damping() * q_dot) + m.gravity(q);
                let limit = law.torque_limit();
                let mass = m.mass_matrix(q)[(0, 0)];
                let s = shield.scale_force(
                    &self.pullback,
                    y,
                    moved,
                    q_dot,
                    nf_force,
                    rest,
                    &law,
                    mass,
                    |tau| m.acceleration(q, q_dot, saturate::per_axis(tau, limit)),
                );
                diagnostics.phi = Some(at.phi);
                diagnostics.shield_factor = Some(s.factor);
                diagnostics.shield_event = s.event;
                saturate::per_axis(s.command, limit)
            }
            (shield, _) => {
                // The law at the predicted current image (re-triangulated, so
                // that an exact camera and no latency give the law at ŷ).
                let (y_now, x_now) = if compensating {
                    let y_now = rig.image(predicted_point).map_err(Error::from)?;
                    (y_now, rig.triangulate(y_now)?)
                } else {
                    (y, measured_point)
                };
                let dc_now = rig.jacobian(x_now).map_err(Error::from)?;
                let (u, phi) = self.law_at(y_now, dc_now, joints)?;
                diagnostics.phi = phi;
                match shield {
                    Some(shield) => {
                        // The NF law descends φ: its hold stops at the least φ along its line.
                        let s = if matches!(self.law, ServoLaw::NfFirst(_)) {
                            shield.scale_velocity_descending(&self.pullback, y, moved, u)
                        } else {
                            shield.scale_velocity(&self.pullback, y, moved, u)
                        };
                        diagnostics.shield_factor = Some(s.factor);
                        diagnostics.shield_event = s.event;
                        s.command
                    }
                    None => u,
                }
            }
        };
        if let (ServoLaw::NfSecond(law), Some(phi)) = (self.law, diagnostics.phi) {
            let kinetic = 0.5 * q_dot.dot(&(self.mechanism.mass_matrix(q) * q_dot));
            let c = law.certificate_from(phi, kinetic);
            diagnostics.certificate_room = Some(c.level - c.energy);
        }
        Ok(ServoCommand { command, diagnostics })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stereo::{PrismNf, StereoPullback, StereoRig};
    use crate::{ChainNf, Metric, PointMass, Rig};

    /// Round-off of a few operations on numbers of order 1.
    const TIGHT: Real = 1e-12;

    fn axis(principal: Real, size: Real) -> Intrinsics {
        Intrinsics::new(500.0, principal, size).unwrap()
    }

    fn stereo_servo(
        tolerance: Option<Real>,
    ) -> Servo<PrismNf, StereoRig, StereoCalibration, PointMass<3>, 3> {
        let camera = PinholeIntrinsics {
            columns: axis(320.0, 640.0),
            rows: axis(240.0, 480.0),
        };
        let calibration = StereoCalibration::new(camera, camera, tolerance).unwrap();
        let (cols, rows) = calibration.limits();
        let rig = StereoRig::new(0.2, cols, rows).unwrap();
        let nf = PrismNf::new(cols, rows, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.05)).unwrap();
        let law = ServoLaw::NfFirst(FirstOrder::new(1.0, Metric::Image, None).unwrap());
        Servo::new(
            StereoPullback::new(rig, nf).unwrap(),
            calibration,
            law,
            PointMass::new(1.0, Vec3::zeros()).unwrap(),
        )
    }

    fn pixels_of(x: Vec3) -> StereoPixels {
        let rig = StereoRig::new(
            0.2,
            crate::Fov::new(-0.64, 0.64).unwrap(),
            crate::Fov::new(-0.48, 0.48).unwrap(),
        )
        .unwrap();
        let y = rig.image(x).unwrap();
        StereoPixels {
            right: Pixel {
                u: 500.0 * y[0] + 320.0,
                v: 500.0 * y[2] + 240.0,
            },
            left: Pixel {
                u: 500.0 * y[1] + 320.0,
                v: 500.0 * y[2] + 240.0,
            },
        }
    }

    #[test]
    fn exact_frame_gives_the_law_at_the_point() {
        let mut servo = stereo_servo(None);
        let x = Vec3::new(0.1, -0.1, 1.5);
        let out = servo.frame(&pixels_of(x), 0.0, 0.0, Joints::default()).unwrap();
        let law = FirstOrder::new(1.0, Metric::Image, None).unwrap();
        let expected = law.command(servo.pullback(), x).unwrap();
        assert!(
            (out.command - expected).norm() < TIGHT,
            "{} vs {}",
            out.command,
            expected
        );
        assert!((out.diagnostics.measured_point - x).norm() < TIGHT);
        assert_eq!(out.diagnostics.row_disagreement_px, Some(0.0));
    }

    #[test]
    fn latency_is_compensated_from_the_issued_commands() {
        let mut servo = stereo_servo(None);
        let x0 = Vec3::new(0.1, -0.1, 1.5);
        let h = 1.0 / 30.0;
        // Frame 0 taken and used at t = 0: the command u0 is held for h.
        let u0 = servo
            .frame(&pixels_of(x0), 0.0, 0.0, Joints::default())
            .unwrap()
            .command;
        // Frame 0 again, now used at t = h (one frame late): the servo must
        // predict x0 + u0 h and evaluate the law there.
        let out = servo.frame(&pixels_of(x0), 0.0, h, Joints::default()).unwrap();
        assert!((out.diagnostics.predicted_point - (x0 + u0 * h)).norm() < TIGHT);
        // Half of the first hold only, when the frame was taken mid-hold.
        servo.reset();
        servo.frame(&pixels_of(x0), 0.0, 0.0, Joints::default()).unwrap();
        let out = servo
            .frame(&pixels_of(x0), 0.5 * h, h, Joints::default())
            .unwrap();
        assert!((out.diagnostics.predicted_point - (x0 + u0 * (0.5 * h))).norm() < TIGHT);
    }

    #[test]
    fn swapped_cameras_are_refused_with_the_fallback() {
        let mut servo = stereo_servo(None);
        let px = pixels_of(Vec3::new(0.1, -0.1, 1.5));
        let swapped = StereoPixels {
            left: px.right,
            right: px.left,
        };
        let d = servo.frame(&swapped, 0.0, 0.0, Joints::default()).unwrap_err();
        assert!(matches!(d.reason, FrameError::Swapped { disparity } if disparity < 0.0));
        assert_eq!(d.fallback, Vec3::zeros());
        assert!(d.to_string().contains("swapped"), "{d}");
    }

    #[test]
    fn rows_that_disagree_are_refused() {
        let mut servo = stereo_servo(Some(2.0));
        let mut px = pixels_of(Vec3::new(0.1, -0.1, 1.5));
        px.left.v += 2.5;
        let d = servo.frame(&px, 0.0, 0.0, Joints::default()).unwrap_err();
        assert!(
            matches!(d.reason, FrameError::RowsDisagree { disagreement_px, .. } if (disagreement_px - 2.5).abs() < TIGHT)
        );
        px.left.v -= 1.0;
        let ok = servo.frame(&px, 0.0, 0.0, Joints::default()).unwrap();
        assert!((ok.diagnostics.row_disagreement_px.unwrap() - 1.5).abs() < TIGHT);
    }

    #[test]
    fn frames_from_the_future_or_beyond_the_history_are_refused() {
        let mut servo = stereo_servo(None);
        let px = pixels_of(Vec3::new(0.1, -0.1, 1.5));
        let d = servo.frame(&px, 1.0, 0.5, Joints::default()).unwrap_err();
        assert!(matches!(d.reason, FrameError::Time { .. }));
        servo.frame(&px, 0.0, 1.0, Joints::default()).unwrap();
        let d = servo.frame(&px, 0.0, 0.9, Joints::default()).unwrap_err();
        assert!(
            matches!(d.reason, FrameError::Time { .. }),
            "the clock ran backwards"
        );
        servo.reset();
        // HISTORY + 1 holds: the one at t = 0 is forgotten.
        for k in 0..=HISTORY {
            servo.frame(&px, k as Real, k as Real, Joints::default()).unwrap();
        }
        let d = servo
            .frame(&px, 0.5, HISTORY as Real, Joints::default())
            .unwrap_err();
        assert!(matches!(d.reason, FrameError::Time { oldest, .. } if oldest > 0.5));
        let nan = StereoPixels {
            left: Pixel { u: Real::NAN, v: 0.0 },
            ..px
        };
        assert!(matches!(
            servo.frame(&nan, 0.0, 0.0, Joints::default()).unwrap_err().reason,
            FrameError::NonFinite { camera: 2, .. }
        ));
    }

    #[test]
    fn planar_second_order_frame_matches_the_torque_law() {
        let rig = Rig::parallel(1.0, crate::Fov::new(-0.64, 0.64).unwrap()).unwrap();
        let nf = ChainNf::<2>::new(-0.64, 0.64, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
        let phi = Pullback::new(rig, nf).unwrap();
        let law = SecondOrder::new(100.0, crate::Mat2::identity() * 20.0, None).unwrap();
        let mass = PointMass::new(1.0, Vec2::new(0.0, -9.81)).unwrap();
        let k = Intrinsics::new(500.0, 320.0, 640.0).unwrap();
        let calibration = PlanarCalibration {
            camera1: k,
            camera2: k,
        };
        let mut servo = Servo::new(phi, calibration, ServoLaw::NfSecond(law), mass);
        let (x, v) = (Vec2::new(0.3, 3.0), Vec2::new(0.2, -0.1));
        let y = rig.image(x).unwrap();
        let frame = PlanarPixels {
            camera1: k.to_pixel(y[0]),
            camera2: k.to_pixel(y[1]),
        };
        let out = servo.frame(&frame, 0.0, 0.0, Joints { q: x, q_dot: v }).unwrap();
        let expected = law.torque(&phi, &mass, x, v).unwrap();
        assert!(
            (out.command - expected).norm() < 1e-9,
            "{} vs {}",
            out.command,
            expected
        );
        assert!(out.diagnostics.certificate_room.unwrap() > 0.0);
    }

    /// With the shaped damping the frame's torque carries `B(φ)`, with and
    /// without the shield: where the shield keeps the NF term whole (factor
    /// 1), its command is the law's own torque, damping at φ included.
    #[test]
    fn shaped_damping_reaches_the_frame_torque_and_the_shield() {
        let rig = Rig::parallel(1.0, crate::Fov::new(-0.64, 0.64).unwrap()).unwrap();
        let nf = ChainNf::<2>::new(-0.64, 0.64, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap();
        let phi = Pullback::new(rig, nf).unwrap();
        let law = SecondOrder::new(100.0, crate::Mat2::identity() * 2.0, None)
            .unwrap()
            .with_shaping(8.0)
            .unwrap()
            .with_shaped_damping(true);
        let mass = PointMass::new(1.0, Vec2::zeros()).unwrap();
        let k = Intrinsics::new(500.0, 320.0, 640.0).unwrap();
        let calibration = PlanarCalibration {
            camera1: k,
            camera2: k,
        };
        let (x, v) = (Vec2::new(0.3, 3.0), Vec2::new(0.02, -0.01));
        let y = rig.image(x).unwrap();
        let frame = PlanarPixels {
            camera1: k.to_pixel(y[0]),
            camera2: k.to_pixel(y[1]),
        };
        let expected = law.torque(&phi, &mass, x, v).unwrap();
        let at = phi.evaluate(x).unwrap();
        let without = law.with_shaped_damping(false).torque(&phi, &mass, x, v).unwrap();
        // The shaped damping is what differs, by (1 − √(1 + c√φ)) B v.
        assert!(((without - expected) - law.damping() * v * (law.damping_scale(at.phi) - 1.0)).norm() < 1e-9);
        assert!((without - expected).norm() > 1e-3);
        let shield = Shield::new(1.0 / 1000.0, 0.0, 0.0).unwrap();
        for shielded in [None, Some(shield)] {
            let mut servo = Servo::new(phi, calibration, ServoLaw::NfSecond(law), mass).with_shield(shielded);
            let out = servo.frame(&frame, 0.0, 0.0, Joints { q: x, q_dot: v }).unwrap();
            if shielded.is_some() {
                assert!((out.diagnostics.shield_factor.unwrap() - 1.0).abs() < 1e-12);
            }
            assert!(
                (out.command - expected).norm() < 1e-9 * expected.norm(),
                "shield {}: {} vs {}",
                shielded.is_some(),
                out.command,
                expected
            );
        }
    }
}
