//! Scalar, vector and pose types used throughout the core.
//!
//! All types are fixed-size `nalgebra` values: nothing here allocates.

use nalgebra::{SMatrix, SVector};

/// The scalar type of the whole crate.
pub type Real = f64;
/// A point or vector in the plane (task space, or binocular image space).
pub type Vec2 = SVector<Real, 2>;
/// A 2×2 matrix (Jacobians, gains, metrics).
pub type Mat2 = SMatrix<Real, 2, 2>;
/// An n-vector (image space of the chain navigation function, 3-D stereo).
pub type VecN<const N: usize> = SVector<Real, N>;
/// An n×n matrix.
pub type MatN<const N: usize> = SMatrix<Real, N, N>;

/// A rigid motion of the plane, SE(2), written `cam_from_world` where it maps
/// world points into a camera frame:
///
/// ```text
/// (a, b) = R(θ) x + t,     R(θ) = [[cos θ, −sin θ], [sin θ, cos θ]]
/// ```
///
/// The rotation is stored as its cosine and sine so that the special rigs of
/// the paper (θ = −π/2 in eq. 2.18) are exact: `cos(−π/2)` in floating point is
/// 6e-17, not 0.
///
/// # Example
/// ```
/// use fovservo::{Pose2, Vec2};
/// let cam_from_world = Pose2::new(0.0, -0.5, 0.0);
/// let p = cam_from_world.apply(Vec2::new(1.0, 2.0));
/// assert_eq!(p, Vec2::new(0.5, 2.0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    cos: Real,
    sin: Real,
    translation: Vec2,
}

impl Pose2 {
    /// The pose with rotation angle `theta` [rad] and translation `(tx, ty)`.
    pub fn new(theta: Real, tx: Real, ty: Real) -> Self {
        let (sin, cos) = theta.sin_cos();
        Self::from_cos_sin(cos, sin, tx, ty)
    }

    /// The pose with the given rotation cosine and sine (normalised here) and
    /// translation; exact for quarter turns.
    pub fn from_cos_sin(cos: Real, sin: Real, tx: Real, ty: Real) -> Self {
        let norm = cos.hypot(sin);
        Self {
            cos: cos / norm,
            sin: sin / norm,
            translation: Vec2::new(tx, ty),
        }
    }

    /// The identity pose.
    pub fn identity() -> Self {
        Self::from_cos_sin(1.0, 0.0, 0.0, 0.0)
    }

    /// The rotation angle θ [rad], in (−π, π].
    pub fn angle(&self) -> Real {
        self.sin.atan2(self.cos)
    }

    /// The rotation matrix R(θ).
    pub fn rotation(&self) -> Mat2 {
        Mat2::new(self.cos, -self.sin, self.sin, self.cos)
    }

    /// The translation t.
    pub fn translation(&self) -> Vec2 {
        self.translation
    }

    /// `R x + t`.
    pub fn apply(&self, x: Vec2) -> Vec2 {
        self.rotation() * x + self.translation
    }

    /// The inverse motion: `Rᵀ (p − t)`.
    pub fn inverse_apply(&self, p: Vec2) -> Vec2 {
        self.rotation().transpose() * (p - self.translation)
    }

    /// Whether every number of the pose is finite.
    pub fn is_finite(&self) -> bool {
        self.cos.is_finite() && self.sin.is_finite() && self.translation.iter().all(|v| v.is_finite())
    }
}

/// The 2-D cross product `u1 v2 − u2 v1`.
pub fn cross(u: Vec2, v: Vec2) -> Real {
    u[0] * v[1] - u[1] * v[0]
}

/// Whether every entry of a fixed-size matrix or vector is finite.
pub fn all_finite<const R: usize, const C: usize>(m: &SMatrix<Real, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// Solves the 2×2 system `m x = b` by Cramer's rule; `None` when `m` is
/// singular to working precision (|det| ≤ ε‖m‖²). Much cheaper than a
/// general LU for the 2×2 Jacobians of the control laws.
///
/// # Example
/// ```
/// use fovservo::{math::solve2, Mat2, Vec2};
/// let x = solve2(&Mat2::new(2.0, 1.0, 1.0, 3.0), Vec2::new(3.0, 5.0)).unwrap();
/// assert!((x - Vec2::new(0.8, 1.4)).norm() < 1e-15);
/// ```
pub fn solve2(m: &Mat2, b: Vec2) -> Option<Vec2> {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    let scale = m.iter().fold(0.0, |a: Real, v| a.max(v.abs()));
    if !det.is_finite() || det.abs() <= Real::EPSILON * scale * scale {
        return None;
    }
    Some(Vec2::new(
        (b[0] * m[(1, 1)] - m[(0, 1)] * b[1]) / det,
        (m[(0, 0)] * b[1] - b[0] * m[(1, 0)]) / det,
    ))
}
