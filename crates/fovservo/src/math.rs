//! Scalar, vector and pose types used throughout the core.
//!
//! All types are fixed-size `nalgebra` values: nothing here allocates.

use nalgebra::{SMatrix, SVector};

/// Without `std`, the float functions (`sqrt`, `powf`, `atan2`, …) come from
/// `libm` through nalgebra's scalar traits; with `std` the inherent methods
/// are used and these imports are not needed.
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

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
    /// The pose with rotation angle `theta` \[rad\] and translation `(tx, ty)`.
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

    /// The rotation angle θ \[rad\], in (−π, π].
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

/// Whether every value is finite, without a branch or an integer test per
/// value: `0 · v` is 0 (or −0) for finite v and NaN for ±∞ or NaN, and a
/// sum of zeros is 0, so the sum is 0 exactly when every value is finite.
/// For the controller steps' hot paths (a few multiply-adds where
/// `is_finite` moves each value to an integer register).
#[inline(always)]
pub fn all_finite_values(values: impl IntoIterator<Item = Real>) -> bool {
    values.into_iter().fold(0.0, |acc: Real, v| acc + v * 0.0) == 0.0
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
#[inline]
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

/// Solves `m x = b` for any fixed size: Cramer's rule for 2×2 ([`solve2`])
/// and 3×3, Gaussian elimination with partial pivoting otherwise; `None` when `m` is singular to
/// working precision or not finite.
///
/// # Example
/// ```
/// use fovservo::{math::solve, MatN, VecN};
/// let m = MatN::<3>::new(2.0, 0.0, 0.0, 0.0, 4.0, 0.0, 1.0, 0.0, 1.0);
/// let x = solve(&m, VecN::<3>::new(2.0, 8.0, 3.0)).unwrap();
/// assert!((x - VecN::<3>::new(1.0, 2.0, 2.0)).norm() < 1e-15);
/// ```
#[inline]
pub fn solve<const N: usize>(m: &MatN<N>, b: VecN<N>) -> Option<VecN<N>> {
    if N == 2 {
        let m2 = Mat2::from_fn(|i, j| m[(i, j)]);
        let x = solve2(&m2, Vec2::from_fn(|i, _| b[i]))?;
        return Some(VecN::<N>::from_fn(|i, _| x[i]));
    }
    if N == 3 {
        // Cramer's rule with cofactors: x = adj(m) b / det m.
        let a = |i: usize, j: usize| m[(i, j)];
        let c00 = a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1);
        let c01 = a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2);
        let c02 = a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0);
        let det = a(0, 0) * c00 + a(0, 1) * c01 + a(0, 2) * c02;
        let scale = m.iter().fold(0.0, |acc: Real, v| acc.max(v.abs()));
        if !det.is_finite() || det.abs() <= Real::EPSILON * scale * scale * scale {
            return None;
        }
        let c10 = a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2);
        let c11 = a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0);
        let c12 = a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1);
        let c20 = a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1);
        let c21 = a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2);
        let c22 = a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0);
        let x = [
            (c00 * b[0] + c10 * b[1] + c20 * b[2]) / det,
            (c01 * b[0] + c11 * b[1] + c21 * b[2]) / det,
            (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det,
        ];
        return x
            .iter()
            .all(|v| v.is_finite())
            .then(|| VecN::<N>::from_fn(|i, _| x[i]));
    }
    // Gaussian elimination with partial pivoting on a copy (fixed size, no
    // allocation).
    let scale = m.iter().fold(0.0, |a: Real, v| a.max(v.abs()));
    if !scale.is_finite() || scale == 0.0 {
        return None;
    }
    let mut a = *m;
    let mut x = b;
    for col in 0..N {
        let pivot = (col..N).max_by(|&i, &j| a[(i, col)].abs().total_cmp(&a[(j, col)].abs()))?;
        if a[(pivot, col)].abs() <= Real::EPSILON * scale {
            return None;
        }
        a.swap_rows(col, pivot);
        x.swap_rows(col, pivot);
        for row in col + 1..N {
            let f = a[(row, col)] / a[(col, col)];
            for k in col..N {
                a[(row, k)] -= f * a[(col, k)];
            }
            x[row] -= f * x[col];
        }
    }
    for col in (0..N).rev() {
        let s: Real = (col + 1..N).map(|k| a[(col, k)] * x[k]).sum();
        x[col] = (x[col] - s) / a[(col, col)];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// `det m` for any fixed size, by elimination with partial pivoting.
pub fn determinant<const N: usize>(m: &MatN<N>) -> Real {
    let mut a = *m;
    let mut det = 1.0;
    for col in 0..N {
        let Some(pivot) = (col..N).max_by(|&i, &j| a[(i, col)].abs().total_cmp(&a[(j, col)].abs())) else {
            return 0.0;
        };
        if a[(pivot, col)] == 0.0 {
            return 0.0;
        }
        if pivot != col {
            a.swap_rows(col, pivot);
            det = -det;
        }
        det *= a[(col, col)];
        for row in col + 1..N {
            let f = a[(row, col)] / a[(col, col)];
            for k in col..N {
                a[(row, k)] -= f * a[(col, k)];
            }
        }
    }
    det
}

/// The smallest eigenvalue of a symmetric matrix (its upper triangle is
/// used), by cyclic Jacobi rotations on a copy; NaN for non-finite input.
///
/// # Example
/// ```
/// use fovservo::{math::min_symmetric_eigenvalue, MatN};
/// let m = MatN::<3>::new(2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 5.0);
/// assert!((min_symmetric_eigenvalue(&m) - 1.0).abs() < 1e-14);
/// ```
pub fn min_symmetric_eigenvalue<const N: usize>(m: &MatN<N>) -> Real {
    if !m.iter().all(|v| v.is_finite()) {
        return Real::NAN;
    }
    let mut a = MatN::<N>::from_fn(|i, j| if i <= j { m[(i, j)] } else { m[(j, i)] });
    for _sweep in 0..64 {
        let off: Real = (0..N)
            .flat_map(|i| (i + 1..N).map(move |j| (i, j)))
            .map(|(i, j)| a[(i, j)] * a[(i, j)])
            .sum();
        if off <= Real::EPSILON * Real::EPSILON * a.norm_squared() {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                if a[(p, q)] == 0.0 {
                    continue;
                }
                let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * a[(p, q)]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let (akp, akq) = (a[(k, p)], a[(k, q)]);
                    a[(k, p)] = c * akp - s * akq;
                    a[(k, q)] = s * akp + c * akq;
                }
                for k in 0..N {
                    let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                    a[(p, k)] = c * apk - s * aqk;
                    a[(q, k)] = s * apk + c * aqk;
                }
            }
        }
    }
    (0..N).map(|i| a[(i, i)]).fold(Real::INFINITY, Real::min)
}
