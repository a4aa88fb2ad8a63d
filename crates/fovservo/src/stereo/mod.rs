//! 3-D rectified stereo (the paper's future work, §3): camera map, Jacobian,
//! triangulation, and the prism navigation function.
//!
//! A rectified pair has camera 1 at `(+δ/2, 0, 0)` and camera 2 at
//! `(−δ/2, 0, 0)` of the rig frame, both looking along +z with common image
//! rows. Each image gives two numbers, four in all, for three unknowns; the
//! epipolar constraint (equal rows) makes three coordinates natural:
//!
//! ```text
//! y  = ((X − δ/2)/Z, (X + δ/2)/Z, Y/Z)          y3: the row, fused as the mean of both rows
//! Dc = [[1/Z, 0, −(X − δ/2)/Z²], [1/Z, 0, −(X + δ/2)/Z²], [0, 1/Z, −Y/Z²]]
//! det Dc = δ/Z⁴ (> 0 in front of the pair)
//! c⁻¹(y): Z = δ/(y2 − y1), X = Z (y1 + y2)/2, Y = Z y3
//! safe set ↦ prism {y1 ≥ u_min, y2 − y1 ≥ ρ, y2 ≤ u_max} × [v_min, v_max]   (depth ≤ δ/ρ)
//! ```
//!
//! A real pair's two rows disagree by noise and residual rectification error;
//! [`StereoRig::fuse_rows`] returns the mean and the disagreement, so a caller
//! can report it (and refuse a measurement whose rows differ by more than the
//! noise allows).
//!
//! | paper | code | meaning |
//! |---|---|---|
//! | δ | `baseline` | distance between the pinholes \[m\] |
//! | u_min, u_max | `columns` | normalised column limits of both images |
//! | v_min, v_max | `rows` | normalised row limits |
//!
//! [`StereoPullback`] composes the prism NF with the camera map; the
//! planar controllers ([`crate::FirstOrder`], [`crate::SecondOrder`],
//! [`crate::Classical`]) are generic in the dimension and take its
//! [`crate::PulledBack`]`<3>` unchanged.
//!
//! The rig frame has x to the right, y down the image rows and z along the
//! optical axes, with the origin midway between the pinholes. A rig placed
//! in the world ([`StereoRig::with_pose`]) takes and returns world points:
//! `X_rig = Rᵀ (X − p)` for the rig's orientation R and position p, so
//! `Dc_world = Dc_rig Rᵀ` (det unchanged) and `∇²c_i,world = R ∇²c_i,rig Rᵀ`.

mod prism;

pub use prism::PrismNf;

/// The prism NF pulled back through the stereo camera map (eq. 2.14 in 3-D):
/// `φ(X) = φ̃(c(X))`, `∇φ = Dcᵀ ∇φ̃`. `det Dc = δ/Z⁴ > 0` in front of the
/// pair, so `c` is a diffeomorphism from the visible set onto the prism and
/// φ has the prism NF's critical points.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::stereo::{PrismNf, StereoPullback, StereoRig, Vec3};
/// use fovservo::{FirstOrder, Fov, Metric};
/// let (cols, rows) = (Fov::new(-0.6, 0.6)?, Fov::new(-0.45, 0.45)?);
/// let rig = StereoRig::new(0.2, cols, rows)?;
/// let nf = PrismNf::new(cols, rows, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.05))?;
/// let phi = StereoPullback::new(rig, nf)?;
/// assert_relative_eq!(phi.goal_point(), Vec3::new(0.0, 0.05, 1.0), epsilon = 1e-14);
/// let at = phi.evaluate(Vec3::new(0.1, -0.1, 1.5))?;
/// let law = FirstOrder::new(1.0, Metric::Image, None)?;
/// let u = law.command_from(&at)?;
/// assert_relative_eq!(at.dc * u, -at.grad_image, epsilon = 1e-12);
/// # Ok::<(), fovservo::Error>(())
/// ```
pub type StereoPullback = crate::Pullback<PrismNf, StereoRig, 3>;

use nalgebra::{Matrix3, Vector3};

use crate::camera::Fov;
use crate::camera_map::{CameraMap, FovLimit, LimitValues, MAX_LIMITS};
use crate::error::{self, Error, Unseen};
use crate::math::Real;

/// A point or vector in 3-D.
pub type Vec3 = Vector3<Real>;
/// A 3×3 matrix.
pub type Mat3 = Matrix3<Real>;

/// A rectified stereo pair in its own frame.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::stereo::{StereoRig, Vec3};
/// use fovservo::Fov;
/// let rig = StereoRig::new(0.2, Fov::new(-0.6, 0.6)?, Fov::new(-0.45, 0.45)?)?;
/// let x = Vec3::new(0.1, -0.2, 2.0);
/// let y = rig.image(x)?;
/// assert_relative_eq!(y, Vec3::new(0.0, 0.1, -0.1), epsilon = 1e-15);
/// assert_relative_eq!(rig.triangulate(y)?, x, epsilon = 1e-14);
/// assert_relative_eq!(rig.jacobian(x)?.determinant(), 0.2 / 16.0, epsilon = 1e-15);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRig {
    baseline: Real,
    columns: Fov,
    rows: Fov,
    /// World → rig rotation, `Rᵀ`.
    rig_from_world: Mat3,
    /// The rig's origin in the world, `p`.
    position: Vec3,
}

impl StereoRig {
    /// A pair with baseline δ > 0 \[m\] and normalised column and row limits.
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`].
    pub fn new(baseline: Real, columns: Fov, rows: Fov) -> Result<Self, Error> {
        error::positive("baseline", baseline)?;
        Ok(Self {
            baseline,
            columns,
            rows,
            rig_from_world: Mat3::identity(),
            position: Vec3::zeros(),
        })
    }

    /// The same pair placed in the world: `orientation` R takes rig axes to
    /// world axes (columns: the rig's x, y, z in the world), `position` p is
    /// the point midway between the pinholes.
    ///
    /// # Errors
    /// [`Error::NotARotation`], [`Error::NonFinite`].
    ///
    /// # Example
    /// ```
    /// use approx::assert_relative_eq;
    /// use fovservo::stereo::{Mat3, StereoRig, Vec3};
    /// use fovservo::Fov;
    /// let rig = StereoRig::new(0.2, Fov::new(-0.6, 0.6)?, Fov::new(-0.45, 0.45)?)?;
    /// // Looking along the world's −x, from (3, 0, 0): rig z = world −x.
    /// let r = Mat3::new(0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    /// let placed = rig.with_pose(r, Vec3::new(3.0, 0.0, 0.0))?;
    /// let x_world = Vec3::new(1.0, 0.1, 0.2);
    /// assert_relative_eq!(placed.image(x_world)?, rig.image(placed.to_rig(x_world))?);
    /// assert_relative_eq!(placed.triangulate(placed.image(x_world)?)?, x_world, epsilon = 1e-12);
    /// # Ok::<(), fovservo::Error>(())
    /// ```
    pub fn with_pose(self, orientation: Mat3, position: Vec3) -> Result<Self, Error> {
        error::each_finite("rig pose", orientation.iter().chain(position.iter()))?;
        let off = (orientation.transpose() * orientation - Mat3::identity()).amax();
        let det = orientation.determinant();
        let error = off.max(1.0 - det);
        if error.is_nan() || error > 1e-9 {
            return Err(Error::NotARotation { error });
        }
        Ok(Self {
            rig_from_world: orientation.transpose(),
            position,
            ..self
        })
    }

    /// The same pair (limits, pose) with another baseline: what a controller
    /// with a wrong baseline calibration believes.
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`].
    pub fn with_baseline(self, baseline: Real) -> Result<Self, Error> {
        error::positive("baseline", baseline)?;
        Ok(Self { baseline, ..self })
    }

    /// A world point in the rig frame, `Rᵀ (X − p)`.
    pub fn to_rig(&self, x: Vec3) -> Vec3 {
        self.rig_from_world * (x - self.position)
    }

    /// A rig-frame point in the world, `R X_rig + p`.
    pub fn to_world(&self, x_rig: Vec3) -> Vec3 {
        self.rig_from_world.transpose() * x_rig + self.position
    }

    /// δ \[m\].
    pub fn baseline(&self) -> Real {
        self.baseline
    }

    /// Column limits `[u_min, u_max]`.
    pub fn columns(&self) -> Fov {
        self.columns
    }

    /// Row limits `[v_min, v_max]`.
    pub fn rows(&self) -> Fov {
        self.rows
    }

    /// `c(X)` in the rig frame.
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] for `Z ≤ 0`, [`Unseen::Unrepresentable`] for
    /// non-finite or overflowing values.
    pub fn image(&self, x: Vec3) -> Result<Vec3, Unseen> {
        let x = self.to_rig(x);
        if !x.iter().all(|v| v.is_finite()) {
            return Err(Unseen::Unrepresentable { camera: 1 });
        }
        if x[2] <= 0.0 {
            return Err(Unseen::BehindCamera {
                camera: 1,
                depth: x[2],
            });
        }
        let h = 0.5 * self.baseline;
        let y = Vec3::new((x[0] - h) / x[2], (x[0] + h) / x[2], x[1] / x[2]);
        if y.iter().all(|v| v.is_finite()) {
            Ok(y)
        } else {
            Err(Unseen::Unrepresentable { camera: 1 })
        }
    }

    /// `Dc(X)`.
    ///
    /// # Errors
    /// As [`StereoRig::image`].
    pub fn jacobian(&self, x: Vec3) -> Result<Mat3, Unseen> {
        Ok(self.image_and_jacobian(x)?.1)
    }

    /// `c(X)` and `Dc(X)` together (one projection).
    ///
    /// # Errors
    /// As [`StereoRig::image`].
    pub fn image_and_jacobian(&self, x: Vec3) -> Result<(Vec3, Mat3), Unseen> {
        let y = self.image(x)?;
        let z = self.to_rig(x)[2];
        let j = Mat3::new(
            1.0 / z,
            0.0,
            -y[0] / z,
            1.0 / z,
            0.0,
            -y[1] / z,
            0.0,
            1.0 / z,
            -y[2] / z,
        ) * self.rig_from_world;
        if j.iter().all(|v| v.is_finite()) {
            Ok((y, j))
        } else {
            Err(Unseen::Unrepresentable { camera: 1 })
        }
    }

    /// `c⁻¹(y)`: the point in front of the pair.
    ///
    /// # Errors
    /// [`Error::Singular`] for zero disparity, [`Error::Unseen`] for a
    /// negative one (behind the pair), [`Error::NonFinite`].
    pub fn triangulate(&self, y: Vec3) -> Result<Vec3, Error> {
        error::each_finite("y", y.iter())?;
        let disparity = y[1] - y[0];
        if disparity == 0.0 {
            return Err(Error::Singular { det: 0.0 });
        }
        let z = self.baseline / disparity;
        if z <= 0.0 {
            return Err(Error::Unseen(Unseen::BehindCamera { camera: 1, depth: z }));
        }
        let x = self.to_world(Vec3::new(z * 0.5 * (y[0] + y[1]), z * y[2], z));
        if x.iter().all(|v| v.is_finite()) {
            Ok(x)
        } else {
            Err(Error::Singular { det: disparity })
        }
    }

    /// `∇²c_i(X)` for the three image coordinates.
    ///
    /// ```text
    /// y_i = (X ∓ δ/2)/Z:  ∂²/∂X∂Z = −1/Z²,  ∂²/∂Z² = 2 y_i/Z²
    /// y3  = Y/Z:          ∂²/∂Y∂Z = −1/Z²,  ∂²/∂Z² = 2 y3/Z²
    /// ```
    ///
    /// # Errors
    /// As [`StereoRig::image`].
    pub fn image_hessians(&self, x: Vec3) -> Result<[Mat3; 3], Unseen> {
        let y = self.image(x)?;
        let z = self.to_rig(x)[2];
        let z2 = z * z;
        let cross = -1.0 / z2;
        let h = |column: usize, yi: Real| {
            let mut m = Mat3::zeros();
            m[(column, 2)] = cross;
            m[(2, column)] = cross;
            m[(2, 2)] = 2.0 * yi / z2;
            m
        };
        let r = self.rig_from_world;
        let out = [h(0, y[0]), h(0, y[1]), h(1, y[2])].map(|m| r.transpose() * m * r);
        if out.iter().all(|m| m.iter().all(|v| v.is_finite())) {
            Ok(out)
        } else {
            Err(Unseen::Unrepresentable { camera: 1 })
        }
    }

    /// Whether both cameras see `X`: in front, both columns within
    /// `[u_min, u_max]`, the row within `[v_min, v_max]`.
    ///
    /// # Errors
    /// The first [`Unseen`] reason found.
    pub fn visibility(&self, x: Vec3) -> Result<(), Unseen> {
        self.check_image(self.image(x)?)
    }

    /// Whether the image `y` lies inside both images' limits.
    ///
    /// # Errors
    /// The first [`Unseen`] reason found.
    pub fn check_image(&self, y: Vec3) -> Result<(), Unseen> {
        let (lo, hi) = (self.columns.min(), self.columns.max());
        for camera in 1..=2 {
            let v = y[camera - 1];
            if v < lo {
                return Err(Unseen::LeftOfFov {
                    camera,
                    y: v,
                    limit: lo,
                });
            }
            if v > hi {
                return Err(Unseen::RightOfFov {
                    camera,
                    y: v,
                    limit: hi,
                });
            }
        }
        if y[2] < self.rows.min() {
            return Err(Unseen::AboveRows {
                y: y[2],
                limit: self.rows.min(),
            });
        }
        if y[2] > self.rows.max() {
            return Err(Unseen::BelowRows {
                y: y[2],
                limit: self.rows.max(),
            });
        }
        Ok(())
    }

    /// The six FOV margins `[y1 − u_min, u_max − y1, y2 − u_min, u_max − y2,
    /// y3 − v_min, v_max − y3]` (negative outside).
    pub fn margins(&self, y: Vec3) -> [Real; 6] {
        let (c, r) = (self.columns, self.rows);
        [
            y[0] - c.min(),
            c.max() - y[0],
            y[1] - c.min(),
            c.max() - y[1],
            y[2] - r.min(),
            r.max() - y[2],
        ]
    }

    /// Fuses the rows measured in both images: their mean (the row
    /// coordinate y3) and their disagreement `|v₁ − v₂|`.
    pub fn fuse_rows(&self, row1: Real, row2: Real) -> (Real, Real) {
        (0.5 * (row1 + row2), (row1 - row2).abs())
    }
}

pub(crate) const STEREO_LIMITS: [FovLimit; 7] = [
    FovLimit::Left { camera: 1 },
    FovLimit::Right { camera: 1 },
    FovLimit::Left { camera: 2 },
    FovLimit::Right { camera: 2 },
    FovLimit::Top,
    FovLimit::Bottom,
    FovLimit::BehindPair,
];

impl CameraMap<3> for StereoRig {
    // Inline across crates, as the inherent method is (see the planar rig).
    #[inline]
    fn image_and_jacobian(&self, point_in_world: Vec3) -> Result<(Vec3, Mat3), Unseen> {
        StereoRig::image_and_jacobian(self, point_in_world)
    }

    #[inline]
    fn triangulate(&self, image: Vec3) -> Result<Vec3, Error> {
        StereoRig::triangulate(self, image)
    }

    #[inline]
    fn image_hessians(&self, point_in_world: Vec3) -> Result<[Mat3; 3], Unseen> {
        StereoRig::image_hessians(self, point_in_world)
    }

    #[inline]
    fn check_image(&self, image: Vec3) -> Result<(), Unseen> {
        StereoRig::check_image(self, image)
    }

    #[inline]
    fn limits(&self) -> &'static [FovLimit] {
        &STEREO_LIMITS
    }

    /// In the rig frame, with `(X, Y, Z)` the point and h = δ/2:
    /// `(X ∓ h) − u_min Z`, `u_max Z − (X ∓ h)` (camera 1, then 2),
    /// `Y − v_min Z`, `v_max Z − Y`, then `Z`.
    #[inline]
    fn limit_values(&self, point_in_world: Vec3) -> LimitValues {
        let (c, r, h) = (self.columns, self.rows, 0.5 * self.baseline);
        let x = self.to_rig(point_in_world);
        let z = x[2];
        let mut g = [Real::INFINITY; MAX_LIMITS];
        g[..7].copy_from_slice(&[
            (x[0] - h) - c.min() * z,
            c.max() * z - (x[0] - h),
            (x[0] + h) - c.min() * z,
            c.max() * z - (x[0] + h),
            x[1] - r.min() * z,
            r.max() * z - x[1],
            z,
        ]);
        g
    }

    #[inline]
    fn image_margins(&self, image: Vec3) -> LimitValues {
        let mut m = [Real::INFINITY; MAX_LIMITS];
        m[..6].copy_from_slice(&self.margins(image));
        m
    }

    #[inline]
    fn image(&self, point_in_world: Vec3) -> Result<Vec3, Unseen> {
        StereoRig::image(self, point_in_world)
    }

    #[inline]
    fn visibility(&self, point_in_world: Vec3) -> Result<(), Unseen> {
        StereoRig::visibility(self, point_in_world)
    }
}
