//! The prism NF pulled back through the stereo camera map.
//!
//! ```text
//! φ(X)   = φ̃(c(X)),   ∇φ = Dcᵀ ∇φ̃                                 (2.14) in 3-D
//! ∇²φ(X) = Dcᵀ ∇²φ̃ Dc + Σ_i ∂φ̃/∂y_i ∇²c_i(X)
//! ```
//!
//! `det Dc = δ/Z⁴ > 0` in front of the pair, so c is a diffeomorphism from
//! the visible set onto the prism and φ has the prism NF's critical points.

use crate::error::Error;
use crate::math::Real;
use crate::nav::{NavigationFunction, PulledBack};

use super::{Mat3, PrismNf, StereoRig, Vec3};

/// `φ = φ̃ ∘ c` for a rectified pair.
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoPullback {
    rig: StereoRig,
    nf: PrismNf,
    goal_point: Vec3,
}

impl StereoPullback {
    /// `φ = φ̃ ∘ c`; the goal image must triangulate to a visible point.
    ///
    /// # Errors
    /// As [`StereoRig::triangulate`]; [`Error::Unseen`] when the goal point
    /// is outside the images' limits.
    pub fn new(rig: StereoRig, nf: PrismNf) -> Result<Self, Error> {
        let goal_point = rig.triangulate(nf.goal())?;
        rig.visibility(goal_point)?;
        Ok(Self { rig, nf, goal_point })
    }

    /// The rig.
    pub fn rig(&self) -> &StereoRig {
        &self.rig
    }

    /// The image-space NF.
    pub fn image_nf(&self) -> &PrismNf {
        &self.nf
    }

    /// `X* = c⁻¹(y*)`.
    pub fn goal_point(&self) -> Vec3 {
        self.goal_point
    }

    /// `y`, `Dc`, `φ`, `∇φ̃` and `∇φ` at a point.
    ///
    /// # Errors
    /// [`Error::Unseen`] behind the pair, [`Error::OutsideDomain`] outside
    /// the prism.
    pub fn evaluate(&self, x: Vec3) -> Result<PulledBack<3>, Error> {
        let (y, dc) = self.rig.image_and_jacobian(x)?;
        let (phi, grad_image) = self.nf.value_and_gradient(&y)?;
        Ok(PulledBack::from_image(y, dc, phi, grad_image))
    }

    /// `φ(X)`.
    ///
    /// # Errors
    /// As [`StereoPullback::evaluate`].
    pub fn value(&self, x: Vec3) -> Result<Real, Error> {
        Ok(self.evaluate(x)?.phi)
    }

    /// `∇²φ(X)`.
    ///
    /// # Errors
    /// As [`StereoPullback::evaluate`], and [`Error::NotRepresentable`].
    pub fn hessian(&self, x: Vec3) -> Result<Mat3, Error> {
        let at = self.evaluate(x)?;
        let h_image = self.nf.hessian(&at.y)?;
        let hc = self.rig.image_hessians(x)?;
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
