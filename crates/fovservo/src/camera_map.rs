//! The binocular camera map as a trait, generic in the dimension: planar rigs
//! (N = 2, paper §2) and the rectified stereo pair (N = 3, §3).
//!
//! ```text
//! c : V ⊂ ℝᴺ → J ⊂ ℝᴺ        the camera map (2.6); row i of Dc is image coordinate i
//! c⁻¹ : J → V                triangulation
//! g_l(x) ≥ 0, l ∈ limits     the field-of-view limits as task-space event functions
//! ```
//!
//! Everything above the camera map — the pullback `φ = φ̃ ∘ c`
//! ([`crate::Pullback`]), the controllers, the shield, the measurement-first
//! [`crate::servo`] object and the simulator's closed loop — is written once
//! against this trait.
//!
//! # Event functions
//! Each FOV limit is written as a function of the task-space point that is
//! positive inside, zero on the limit and smooth across it, so that an
//! integrator can locate the crossing by a sign change: for a camera with
//! the point at `(a, b)` in its frame (depth b), `y ≥ y_min` is
//! `a − y_min b ≥ 0`, `y ≤ y_max` is `y_max b − a ≥ 0`, and the pinhole plane
//! is `b ≥ 0`. Unlike the image margins these stay finite (and keep their
//! sign) as the point crosses a pinhole plane.

use crate::error::{Error, Unseen};
use crate::math::{MatN, Real, VecN};

/// The most FOV limits of any camera map (the stereo pair has 7).
pub const MAX_LIMITS: usize = 8;

/// One field-of-view limit of a rig; cameras are numbered from 1 (camera 1
/// gives `y1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FovLimit {
    /// `y_i ≥ y_min` of camera `camera`.
    Left {
        /// Camera number (1 or 2).
        camera: u8,
    },
    /// `y_i ≤ y_max` of camera `camera`.
    Right {
        /// Camera number (1 or 2).
        camera: u8,
    },
    /// Stereo: the row `y3 ≥ v_min`.
    Top,
    /// Stereo: the row `y3 ≤ v_max`.
    Bottom,
    /// The point in front of camera `camera` (depth > 0).
    Behind {
        /// Camera number (1 or 2).
        camera: u8,
    },
    /// Stereo: the point in front of the pair's common pinhole plane.
    BehindPair,
}

impl FovLimit {
    /// The short name used in reports and CSV files: `y1<ymin`, `y2>ymax`,
    /// `y3<vmin`, `y3>vmax`, `behind camera 1`, ….
    pub fn name(&self) -> &'static str {
        match *self {
            FovLimit::Left { camera: 1 } => "y1<ymin",
            FovLimit::Left { .. } => "y2<ymin",
            FovLimit::Right { camera: 1 } => "y1>ymax",
            FovLimit::Right { .. } => "y2>ymax",
            FovLimit::Top => "y3<vmin",
            FovLimit::Bottom => "y3>vmax",
            FovLimit::Behind { camera: 1 } => "behind camera 1",
            FovLimit::Behind { .. } => "behind camera 2",
            FovLimit::BehindPair => "behind the pair",
        }
    }

    /// The limit of a name written by [`FovLimit::name`].
    pub fn parse(name: &str) -> Option<Self> {
        every_limit().find(|l| l.name() == name)
    }

    /// Whether the limit is a pinhole plane (the point goes behind a camera)
    /// rather than an image edge.
    pub fn is_behind(&self) -> bool {
        matches!(self, FovLimit::Behind { .. } | FovLimit::BehindPair)
    }
}

impl core::fmt::Display for FovLimit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// The values of a rig's event functions at one point, in the order of
/// [`CameraMap::limits`] (entries past `limits().len()` are +∞).
pub type LimitValues = [Real; MAX_LIMITS];

/// A binocular camera map `c: V ⊂ ℝᴺ → J ⊂ ℝᴺ` (paper eq. 2.6; §3 for N = 3).
///
/// Implementors: [`crate::Rig`] (N = 2, any planar placement) and
/// [`crate::stereo::StereoRig`] (N = 3, a rectified pair placed anywhere).
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{CameraMap, Fov, Rig, Vec2};
/// fn round_trip<const N: usize, C: CameraMap<N>>(rig: &C, x: fovservo::VecN<N>) -> fovservo::VecN<N> {
///     rig.triangulate(rig.image(x).unwrap()).unwrap()
/// }
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// assert_relative_eq!(round_trip(&rig, Vec2::new(0.1, 4.0)), Vec2::new(0.1, 4.0), epsilon = 1e-14);
/// # Ok::<(), fovservo::Error>(())
/// ```
pub trait CameraMap<const N: usize> {
    /// `c(x)` and `Dc(x)` in one projection (row i is image coordinate i).
    /// The FOV is not checked; see [`CameraMap::check_image`].
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when a camera has the point behind it,
    /// [`Unseen::Unrepresentable`] for non-finite values.
    fn image_and_jacobian(&self, point_in_world: VecN<N>) -> Result<(VecN<N>, MatN<N>), Unseen>;

    /// `c⁻¹(y)`: the point in front of both cameras whose image is `y`.
    ///
    /// # Errors
    /// [`Error::Singular`] for parallel rays, [`Error::Unseen`] when they
    /// meet behind a camera, [`Error::NonFinite`].
    fn triangulate(&self, image: VecN<N>) -> Result<VecN<N>, Error>;

    /// The Hessians `∇²c_i(x)` of the N image coordinates in task space.
    ///
    /// # Errors
    /// As [`CameraMap::image_and_jacobian`].
    fn image_hessians(&self, point_in_world: VecN<N>) -> Result<[MatN<N>; N], Unseen>;

    /// Whether `y` lies inside both images' limits, and if not, which limit
    /// it violates.
    ///
    /// # Errors
    /// The first [`Unseen`] reason found.
    fn check_image(&self, image: VecN<N>) -> Result<(), Unseen>;

    /// The FOV limits, in the order of [`CameraMap::limit_values`].
    fn limits(&self) -> &'static [FovLimit];

    /// The event functions of [`CameraMap::limits`] at a task-space point
    /// (positive inside; see the module docs), for locating crossings.
    fn limit_values(&self, point_in_world: VecN<N>) -> LimitValues;

    /// The image-space margins of the image limits (those of
    /// [`CameraMap::limits`] that are not pinhole planes, in that order):
    /// `y − y_min` or `y_max − y`, negative outside. Entries past them are +∞.
    fn image_margins(&self, image: VecN<N>) -> LimitValues;

    /// `c(x)`.
    ///
    /// # Errors
    /// As [`CameraMap::image_and_jacobian`].
    fn image(&self, point_in_world: VecN<N>) -> Result<VecN<N>, Unseen> {
        Ok(self.image_and_jacobian(point_in_world)?.0)
    }

    /// `Dc(x)`.
    ///
    /// # Errors
    /// As [`CameraMap::image_and_jacobian`].
    fn jacobian(&self, point_in_world: VecN<N>) -> Result<MatN<N>, Unseen> {
        Ok(self.image_and_jacobian(point_in_world)?.1)
    }

    /// Whether both cameras see `x` (`x ∈ V`, eq. 2.8), and if not, why.
    ///
    /// # Errors
    /// The first [`Unseen`] reason found.
    fn visibility(&self, point_in_world: VecN<N>) -> Result<(), Unseen> {
        self.check_image(self.image(point_in_world)?)
    }

    /// The smallest image margin (negative outside the view).
    fn min_image_margin(&self, image: VecN<N>) -> Real {
        self.image_margins(image)
            .iter()
            .copied()
            .fold(Real::INFINITY, Real::min)
    }

    /// The limit with the smallest event value at `x` (the nearest, or the
    /// most violated), and that value.
    fn nearest_limit(&self, point_in_world: VecN<N>) -> (FovLimit, Real) {
        let limits = self.limits();
        let values = self.limit_values(point_in_world);
        let mut best = 0;
        for i in 1..limits.len() {
            if values[i] < values[best] {
                best = i;
            }
        }
        (limits[best], values[best])
    }
}

/// Every FOV limit: those of the planar rig and of the stereo pair (some
/// twice).
fn every_limit() -> impl Iterator<Item = FovLimit> {
    crate::rig::PLANAR_LIMITS
        .into_iter()
        .chain(crate::stereo::STEREO_LIMITS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_names_round_trip() {
        for l in every_limit() {
            assert_eq!(FovLimit::parse(l.name()), Some(l));
        }
        assert_eq!(FovLimit::parse("nowhere"), None);
        // All nine limits are some rig's (each name parses).
        let distinct = every_limit()
            .enumerate()
            .filter(|&(i, l)| every_limit().take(i).all(|m| m != l))
            .count();
        assert_eq!(distinct, 9);
    }
}
