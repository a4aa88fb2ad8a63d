//! The navigation function pulled back to task space (eq. 2.14, §4.4).
//!
//! ```text
//! φ(x)   = φ̃(c(x))
//! ∇φ(x)  = Dc(x)ᵀ ∇φ̃(c(x))                                   (2.14)
//! ∇²φ(x) = Dcᵀ ∇²φ̃ Dc + Σ_i ∂φ̃/∂y_i ∇²c_i(x)
//! ```
//!
//! At the goal `∇φ̃ = 0`, so `∇²φ(x*) = Dcᵀ ∇²φ̃(y*) Dc`, positive definite
//! because `Dc(x*)` is non-singular.

use crate::camera_map::CameraMap;
use crate::error::Error;
use crate::math::{MatN, Real, VecN};
use crate::nav::NavigationFunction;
use crate::rig::Rig;

/// Everything the controllers need at one task-space point, computed once
/// (N = 2 for a planar rig, 3 for stereo).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulledBack<const N: usize = 2> {
    /// The image `y = c(x)`.
    pub y: VecN<N>,
    /// The Jacobian `Dc(x)`.
    pub dc: MatN<N>,
    /// `φ(x) = φ̃(y)`.
    pub phi: Real,
    /// `∇φ̃(y)`, in raw normalised image coordinates.
    pub grad_image: VecN<N>,
    /// `∇φ(x) = Dcᵀ ∇φ̃(y)`.
    pub grad_task: VecN<N>,
}

impl<const N: usize> PulledBack<N> {
    /// Assembles the record from `y`, `Dc`, `φ̃(y)` and `∇φ̃(y)` (computing
    /// `∇φ = Dcᵀ ∇φ̃`).
    #[inline(always)]
    pub fn from_image(y: VecN<N>, dc: MatN<N>, phi: Real, grad_image: VecN<N>) -> Self {
        Self {
            y,
            dc,
            phi,
            grad_image,
            grad_task: dc.transpose() * grad_image,
        }
    }
}

/// An image-space NF composed with a binocular camera map: an NF on task
/// space, for any rig (N = 2 planar, N = 3 the stereo pair).
///
/// `Pullback<F>` is the planar form (`C = Rig`, N = 2);
/// [`crate::stereo::StereoPullback`] is `Pullback<PrismNf, StereoRig, 3>`.
///
/// Because `c` is a diffeomorphism from the visible set onto the NF's
/// domain (det Dc ≠ 0 there), φ has exactly the critical points of φ̃, and
/// its value is 1 exactly on the boundary of the safe set (§4.4).
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{ChainNf, Fov, Pullback, Rig, Vec2};
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// let nf = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
/// let phi = Pullback::new(rig, nf)?;
/// assert_relative_eq!(phi.goal_point(), Vec2::new(0.1, 4.0), epsilon = 1e-14);
/// let at = phi.evaluate(Vec2::new(0.3, 3.0))?;
/// assert_relative_eq!(at.grad_task, at.dc.transpose() * at.grad_image);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pullback<F, C = Rig, const N: usize = 2> {
    rig: C,
    nf: F,
    goal_point: VecN<N>,
}

impl<const N: usize, C: CameraMap<N>, F: NavigationFunction<N>> Pullback<F, C, N> {
    /// `φ = φ̃ ∘ c`; the goal image must triangulate to a point both cameras
    /// see.
    ///
    /// # Errors
    /// [`Error::Singular`] or [`Error::Unseen`] when the goal image does not
    /// triangulate to a visible point.
    pub fn new(rig: C, nf: F) -> Result<Self, Error> {
        let goal_point = rig.triangulate(nf.goal())?;
        rig.visibility(goal_point)?;
        Ok(Self { rig, nf, goal_point })
    }

    /// The rig (camera map).
    pub fn rig(&self) -> &C {
        &self.rig
    }

    /// The image-space NF.
    pub fn image_nf(&self) -> &F {
        &self.nf
    }

    /// The goal in task space, `x* = c⁻¹(y*)`.
    pub fn goal_point(&self) -> VecN<N> {
        self.goal_point
    }

    /// `y`, `Dc`, `φ`, `∇φ̃` and `∇φ` at a task-space point.
    ///
    /// # Errors
    /// [`Error::Unseen`] when a camera has the point behind it,
    /// [`Error::OutsideDomain`] when its image is outside the NF's domain.
    #[inline(always)]
    pub fn evaluate(&self, point_in_world: VecN<N>) -> Result<PulledBack<N>, Error> {
        let (y, dc) = self.rig.image_and_jacobian(point_in_world)?;
        self.evaluate_image(y, dc)
    }

    /// The same record from an image `y` and the Jacobian `Dc` at its point
    /// (when the caller has them already, e.g. from a measurement).
    ///
    /// # Errors
    /// [`Error::OutsideDomain`] when `y` is outside the NF's domain.
    #[inline(always)]
    pub fn evaluate_image(&self, y: VecN<N>, dc: MatN<N>) -> Result<PulledBack<N>, Error> {
        let (phi, grad_image) = self.nf.value_and_gradient(&y)?;
        Ok(PulledBack::from_image(y, dc, phi, grad_image))
    }

    /// `φ(x)`.
    ///
    /// # Errors
    /// As [`Pullback::evaluate`].
    pub fn value(&self, point_in_world: VecN<N>) -> Result<Real, Error> {
        Ok(self.evaluate(point_in_world)?.phi)
    }

    /// `∇φ(x) = Dcᵀ ∇φ̃` (eq. 2.14).
    ///
    /// # Errors
    /// As [`Pullback::evaluate`].
    pub fn gradient(&self, point_in_world: VecN<N>) -> Result<VecN<N>, Error> {
        Ok(self.evaluate(point_in_world)?.grad_task)
    }

    /// `∇²φ(x) = Dcᵀ ∇²φ̃ Dc + Σ_i ∂φ̃/∂y_i ∇²c_i`.
    ///
    /// # Errors
    /// As [`Pullback::evaluate`], and [`Error::NotRepresentable`] where it
    /// overflows.
    pub fn hessian(&self, point_in_world: VecN<N>) -> Result<MatN<N>, Error> {
        let at = self.evaluate(point_in_world)?;
        let h_image = self.nf.hessian(&at.y)?;
        let hc = self.rig.image_hessians(point_in_world)?;
        let mut h = at.dc.transpose() * h_image * at.dc;
        for (hi, gi) in hc.iter().zip(at.grad_image.iter()) {
            h += hi * *gi;
        }
        let h = (h + h.transpose()) * 0.5;
        if h.iter().all(|v| v.is_finite()) {
            Ok(h)
        } else {
            Err(Error::NotRepresentable {
                what: "the task-space Hessian",
            })
        }
    }
}
