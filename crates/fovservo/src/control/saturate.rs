//! Command limits that scale a vector and never turn it.
//!
//! A turned command (each component clipped separately) can point out of the
//! safe set even when the unclipped one points in; a uniformly scaled one
//! keeps its direction, so every descent guarantee of the law survives.

use crate::math::{Real, VecN};

/// Scales `v` so that `‖v‖ ≤ limit` (`None`: no limit).
///
/// # Example
/// ```
/// use fovservo::{control::saturate, Vec2};
/// let v = saturate::norm(Vec2::new(3.0, 4.0), Some(1.0));
/// assert!((v - Vec2::new(0.6, 0.8)).norm() < 1e-15);
/// ```
pub fn norm<const N: usize>(v: VecN<N>, limit: Option<Real>) -> VecN<N> {
    match limit {
        Some(l) => {
            let n = v.norm();
            if n > l {
                v * (l / n)
            } else {
                v
            }
        }
        None => v,
    }
}

/// Scales `v` by one factor so that `|v_i| ≤ limit_i` for every component
/// (`None`: no limit). Used for per-joint torque limits.
///
/// # Example
/// ```
/// use fovservo::{control::saturate, Vec2};
/// let v = saturate::per_axis(Vec2::new(4.0, -1.0), Some(Vec2::new(2.0, 2.0)));
/// assert_eq!(v, Vec2::new(2.0, -0.5));
/// ```
pub fn per_axis<const N: usize>(v: VecN<N>, limit: Option<VecN<N>>) -> VecN<N> {
    match limit {
        Some(l) => {
            let scale = (0..N)
                .map(|i| if v[i].abs() > l[i] { l[i] / v[i].abs() } else { 1.0 })
                .fold(1.0, Real::min);
            v * scale
        }
        None => v,
    }
}

/// The factor `s ∈ (0, 1]` that [`norm`] applied.
pub fn norm_factor<const N: usize>(v: VecN<N>, limit: Option<Real>) -> Real {
    match limit {
        Some(l) if v.norm() > l => l / v.norm(),
        _ => 1.0,
    }
}
