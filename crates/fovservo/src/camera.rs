//! The planar pinhole camera (paper §2, eq. 2.3).
//!
//! ```text
//! (a, b) = R(θ) x + t          world point x → camera frame (cam_from_world)
//! y      = a / b               normalised image coordinate (focal length 1)
//! dy/dx  = (1/b) (r₀ − y r₁)   r₀, r₁ the rows of R    (= (1/b²) [b, −a] R)
//! visible  ⇔  b > 0  and  y_min ≤ y ≤ y_max
//! ```
//!
//! # Note
//! Eq. 2.3 is printed garbled as `π(x) = (1/λ)[x1; x2]`; the projection used
//! is `π(a, b) = λ a / b` with λ = 1 (pixel units enter only through
//! [`Intrinsics`]).
//!
//! | paper | code | meaning |
//! |---|---|---|
//! | `ᶜH₀` | `cam_from_world` | world → camera frame |
//! | `y_min, y_max` | [`Fov`] | normalised FOV limits |
//! | b | `depth` | distance along the optical axis \[m\] |

use crate::error::{self, Error, Unseen};
use crate::math::{self, Mat2, Pose2, Real, Vec2};
use nalgebra::SMatrix;

/// A field of view as normalised image limits `[y_min, y_max]`.
///
/// # Example
/// ```
/// use fovservo::Fov;
/// let fov = Fov::new(-0.5, 0.5)?;
/// assert!(fov.contains(0.2));
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fov {
    min: Real,
    max: Real,
}

impl Fov {
    /// The limits `[y_min, y_max]`.
    ///
    /// # Errors
    /// [`Error::EmptyRange`] unless `y_min < y_max`, [`Error::NonFinite`].
    pub fn new(y_min: Real, y_max: Real) -> Result<Self, Error> {
        error::range("fov", y_min, y_max)?;
        Ok(Self {
            min: y_min,
            max: y_max,
        })
    }

    /// The limits of a camera with the given pixel intrinsics:
    /// `y = (u − c)/f`, so `y_min = −c/f`, `y_max = (w − c)/f`.
    ///
    /// # Example
    /// ```
    /// use fovservo::{Fov, Intrinsics};
    /// let fov = Fov::from_intrinsics(&Intrinsics::new(500.0, 320.0, 640.0)?);
    /// assert_eq!((fov.min(), fov.max()), (-0.64, 0.64));
    /// # Ok::<(), fovservo::Error>(())
    /// ```
    pub fn from_intrinsics(intrinsics: &Intrinsics) -> Self {
        Self {
            min: intrinsics.normalize(0.0),
            max: intrinsics.normalize(intrinsics.width),
        }
    }

    /// `y_min`.
    pub fn min(&self) -> Real {
        self.min
    }

    /// `y_max`.
    pub fn max(&self) -> Real {
        self.max
    }

    /// `y_max − y_min`.
    pub fn width(&self) -> Real {
        self.max - self.min
    }

    /// Whether `y_min ≤ y ≤ y_max`.
    pub fn contains(&self, y: Real) -> bool {
        self.min <= y && y <= self.max
    }

    /// The smaller of `y − y_min` and `y_max − y` (negative outside).
    pub fn margin(&self, y: Real) -> Real {
        (y - self.min).min(self.max - y)
    }
}

/// Pixel intrinsics of a planar camera: focal length `f` \[px\], principal
/// point `c` \[px\] and image width `w` \[px\]; `y = (u − c)/f`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length \[px\].
    pub focal: Real,
    /// Principal point \[px\].
    pub principal: Real,
    /// Image width \[px\]; pixel coordinates run over `[0, width]`.
    pub width: Real,
}

impl Intrinsics {
    /// Validated intrinsics.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a focal length or width ≤ 0,
    /// [`Error::NonFinite`] for any non-finite number.
    pub fn new(focal: Real, principal: Real, width: Real) -> Result<Self, Error> {
        error::positive("focal length", focal)?;
        error::finite("principal point", principal)?;
        error::positive("image width", width)?;
        Ok(Self {
            focal,
            principal,
            width,
        })
    }

    /// Pixel `u` → normalised `y = (u − c)/f`.
    pub fn normalize(&self, u: Real) -> Real {
        (u - self.principal) / self.focal
    }

    /// Normalised `y` → pixel `u = f y + c`.
    pub fn to_pixel(&self, y: Real) -> Real {
        self.focal * y + self.principal
    }
}

/// A planar pinhole camera: its pose and its field of view.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{Fov, PlanarCamera, Pose2, Vec2};
/// let cam = PlanarCamera::new(Pose2::new(0.0, -0.5, 0.0), Fov::new(-0.5, 0.5)?);
/// let x = Vec2::new(1.0, 4.0);
/// assert_relative_eq!(cam.image(x)?, 0.125);
/// assert!(cam.visibility(x).is_ok());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarCamera {
    /// World → camera frame.
    pub cam_from_world: Pose2,
    /// Normalised field of view.
    pub fov: Fov,
}

impl PlanarCamera {
    /// A camera with the given pose and field of view.
    pub fn new(cam_from_world: Pose2, fov: Fov) -> Self {
        Self { cam_from_world, fov }
    }

    /// The pinhole in world coordinates, `p = −Rᵀ t`.
    pub fn pinhole(&self) -> Vec2 {
        self.cam_from_world.inverse_apply(Vec2::zeros())
    }

    /// The optical axis in world coordinates (unit), `Rᵀ (0, 1)`.
    pub fn axis(&self) -> Vec2 {
        self.cam_from_world.rotation().transpose() * Vec2::new(0.0, 1.0)
    }

    /// The world direction (not normalised) of the ray imaged at `y`: `Rᵀ (y, 1)`.
    pub fn ray_direction(&self, y: Real) -> Vec2 {
        self.cam_from_world.rotation().transpose() * Vec2::new(y, 1.0)
    }

    /// The point in the camera frame, `(a, b) = R x + t`.
    pub fn point_in_cam(&self, point_in_world: Vec2) -> Vec2 {
        self.cam_from_world.apply(point_in_world)
    }

    /// The depth `b` of a world point.
    pub fn depth(&self, point_in_world: Vec2) -> Real {
        self.point_in_cam(point_in_world)[1]
    }

    /// The image `y = a/b` of a point in front of the camera (FOV not checked).
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when `b ≤ 0` (camera number 1; the rig renumbers).
    pub fn image(&self, point_in_world: Vec2) -> Result<Real, Unseen> {
        let p = self.point_in_cam(point_in_world);
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(Unseen::Unrepresentable { camera: 1 });
        }
        if p[1] <= 0.0 {
            return Err(Unseen::BehindCamera {
                camera: 1,
                depth: p[1],
            });
        }
        let y = p[0] / p[1];
        if y.is_finite() {
            Ok(y)
        } else {
            Err(Unseen::Unrepresentable { camera: 1 })
        }
    }

    /// The row Jacobian `dy/dx = (r₀ − y r₁)/b` of the image (eq. 2.3).
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when `b ≤ 0`.
    pub fn jacobian(&self, point_in_world: Vec2) -> Result<Vec2, Unseen> {
        let y = self.image(point_in_world)?;
        let p = self.point_in_cam(point_in_world);
        let r = self.cam_from_world.rotation();
        representable(Vec2::new(r[(0, 0)] - y * r[(1, 0)], r[(0, 1)] - y * r[(1, 1)]) / p[1])
    }

    /// The Hessian of the image, `∇²y = −(r₁ ∇yᵀ + ∇y r₁ᵀ)/b`.
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when `b ≤ 0`.
    pub fn hessian(&self, point_in_world: Vec2) -> Result<Mat2, Unseen> {
        let grad = self.jacobian(point_in_world)?;
        let b = self.depth(point_in_world);
        let r = self.cam_from_world.rotation();
        let r1 = Vec2::new(r[(1, 0)], r[(1, 1)]);
        representable(-(r1 * grad.transpose() + grad * r1.transpose()) / b)
    }

    /// Whether the camera sees the point, and if not, why.
    ///
    /// # Errors
    /// The [`Unseen`] reason (camera number 1; the rig renumbers).
    pub fn visibility(&self, point_in_world: Vec2) -> Result<(), Unseen> {
        let y = self.image(point_in_world)?;
        self.check_image(y)
    }

    /// Whether the normalised image `y` is inside the FOV.
    ///
    /// # Errors
    /// [`Unseen::LeftOfFov`] or [`Unseen::RightOfFov`] (camera number 1).
    pub fn check_image(&self, y: Real) -> Result<(), Unseen> {
        if y < self.fov.min {
            Err(Unseen::LeftOfFov {
                camera: 1,
                y,
                limit: self.fov.min,
            })
        } else if y > self.fov.max {
            Err(Unseen::RightOfFov {
                camera: 1,
                y,
                limit: self.fov.max,
            })
        } else {
            Ok(())
        }
    }

    /// The half-plane `n·x + c ≥ 0` of the boundary ray at `y_min`
    /// (`which = 0`) or `y_max` (`which = 1`); the FOV wedge is the
    /// intersection of both.
    pub fn fov_half_plane(&self, which: usize) -> (Vec2, Real) {
        let r = self.cam_from_world.rotation();
        let t = self.cam_from_world.translation();
        let r0 = Vec2::new(r[(0, 0)], r[(0, 1)]);
        let r1 = Vec2::new(r[(1, 0)], r[(1, 1)]);
        if which == 0 {
            // a − y_min b ≥ 0
            (r0 - self.fov.min * r1, t[0] - self.fov.min * t[1])
        } else {
            // y_max b − a ≥ 0
            (self.fov.max * r1 - r0, self.fov.max * t[1] - t[0])
        }
    }

    /// The row of the triangulation system for a measurement `y`:
    /// `(r₀ − y r₁) · x = −(t₀ − y t₁)`.
    pub(crate) fn ray_equation(&self, y: Real) -> (Vec2, Real) {
        let r = self.cam_from_world.rotation();
        let t = self.cam_from_world.translation();
        (
            Vec2::new(r[(0, 0)] - y * r[(1, 0)], r[(0, 1)] - y * r[(1, 1)]),
            -(t[0] - y * t[1]),
        )
    }
}

/// `m` when every entry is finite, else [`Unseen::Unrepresentable`] (camera
/// number 1; the rig renumbers).
pub(crate) fn representable<const R: usize, const C: usize>(
    m: SMatrix<Real, R, C>,
) -> Result<SMatrix<Real, R, C>, Unseen> {
    if math::all_finite(&m) {
        Ok(m)
    } else {
        Err(Unseen::Unrepresentable { camera: 1 })
    }
}

/// Renumbers the camera in an [`Unseen`] reason.
pub(crate) fn renumber(u: Unseen, camera: usize) -> Unseen {
    match u {
        Unseen::BehindCamera { depth, .. } => Unseen::BehindCamera { camera, depth },
        Unseen::LeftOfFov { y, limit, .. } => Unseen::LeftOfFov { camera, y, limit },
        Unseen::RightOfFov { y, limit, .. } => Unseen::RightOfFov { camera, y, limit },
        Unseen::Unrepresentable { .. } => Unseen::Unrepresentable { camera },
        rows @ (Unseen::AboveRows { .. } | Unseen::BelowRows { .. }) => rows,
    }
}
