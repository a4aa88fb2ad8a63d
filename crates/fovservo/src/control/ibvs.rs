//! Classical image-based visual servoing, the baseline (eq. 1.1).
//!
//! ```text
//! first order    u = −λ J⁺ (y − y*)                J: current, at the goal, or their mean
//! transpose      u = −λ Jᵀ (y − y*)                gradient descent on ½‖y − y*‖² (1.2)
//! second order   τ = −λ J⁺ (y − y*) − B q̇ + g(q)  the same law used as a force
//! ```
//!
//! `J` is the image Jacobian with respect to the controlled coordinates
//! (`Dc` for a point, `Dc J_fk` for an arm); 2×2 here, so `J⁺ = J⁻¹`.
//!
//! # Note
//! With the exact current Jacobian, `ẏ = −λ (y − y*)`: the image path is a
//! straight segment, so in continuous time the law cannot leave a convex
//! image domain. It leaves the FOV through dynamics (second order, start
//! velocity), the transpose law, sampling and latency, or calibration error.

use crate::camera_map::CameraMap;
use crate::control::saturate;
use crate::error::{self, Error};
use crate::math::{determinant, solve, MatN, Real, VecN};

/// Which Jacobian the classical law inverts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClassicalJacobian {
    /// `J(x)` at the current point.
    Current,
    /// `J(x*)` at the goal.
    Goal,
    /// `(J(x) + J(x*))/2`.
    Mean,
    /// `u = −λ J(x)ᵀ (y − y*)` (gradient of eq. 1.2).
    Transpose,
}

/// The classical law `u = −λ J⁺ (y − y*)` (eq. 1.1) and its variants.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{Classical, ClassicalJacobian, Fov, Rig, Vec2};
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// let goal = Vec2::new(-0.1, 0.15);
/// let law = Classical::for_point(&rig, goal, 1.0, ClassicalJacobian::Current, None)?;
/// let x = Vec2::new(0.3, 3.0);
/// let (y, j) = (rig.image(x)?, rig.jacobian(x)?);
/// let u = law.velocity(y, j)?;
/// assert_relative_eq!(j * u, -(y - goal), epsilon = 1e-14); // straight image path
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Classical<const N: usize = 2> {
    gain: Real,
    jacobian: ClassicalJacobian,
    goal_image: VecN<N>,
    goal_jacobian: MatN<N>,
    speed_limit: Option<Real>,
}

impl<const N: usize> Classical<N> {
    /// The law with gain `λ > 0`, the goal image, the image Jacobian at the
    /// goal (for [`ClassicalJacobian::Goal`] and [`ClassicalJacobian::Mean`])
    /// and an optional limit on `‖u‖`.
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`].
    pub fn new(
        gain: Real,
        jacobian: ClassicalJacobian,
        goal_image: VecN<N>,
        goal_jacobian: MatN<N>,
        speed_limit: Option<Real>,
    ) -> Result<Self, Error> {
        error::positive("gain", gain)?;
        error::each_finite("goal", goal_image.iter().chain(goal_jacobian.iter()))?;
        error::positive_if_given("speed limit", speed_limit)?;
        Ok(Self {
            gain,
            jacobian,
            goal_image,
            goal_jacobian,
            speed_limit,
        })
    }

    /// λ.
    pub fn gain(&self) -> Real {
        self.gain
    }

    /// Which Jacobian is used.
    pub fn jacobian(&self) -> ClassicalJacobian {
        self.jacobian
    }

    /// The limit on ‖u‖.
    pub fn speed_limit(&self) -> Option<Real> {
        self.speed_limit
    }

    /// The goal image y*.
    pub fn goal_image(&self) -> VecN<N> {
        self.goal_image
    }

    /// The direction `J⁺ (y − y*)` (or `Jᵀ (y − y*)`), unscaled.
    fn direction(&self, y: VecN<N>, current: MatN<N>) -> Result<VecN<N>, Error> {
        let e = y - self.goal_image;
        let j = match self.jacobian {
            ClassicalJacobian::Transpose => return Ok(current.transpose() * e),
            ClassicalJacobian::Current => current,
            ClassicalJacobian::Goal => self.goal_jacobian,
            ClassicalJacobian::Mean => (current + self.goal_jacobian) * 0.5,
        };
        solve(&j, e).ok_or(Error::Singular { det: determinant(&j) })
    }

    /// `u = −λ J⁺ (y − y*)`, from the measured image `y` and the current image
    /// Jacobian, scaled to the speed limit.
    ///
    /// # Errors
    /// [`Error::Singular`] when the Jacobian used is singular.
    pub fn velocity(&self, y: VecN<N>, current_jacobian: MatN<N>) -> Result<VecN<N>, Error> {
        let u = saturate::norm(
            -self.direction(y, current_jacobian)? * self.gain,
            self.speed_limit,
        );
        if u.iter().all(|v| v.is_finite()) {
            Ok(u)
        } else {
            Err(Error::NotRepresentable { what: "the velocity" })
        }
    }

    /// `τ = −λ J⁺ (y − y*) − B q̇ + g`, the law used as a force, scaled to
    /// per-axis torque limits.
    ///
    /// # Errors
    /// [`Error::Singular`] when the Jacobian used is singular.
    pub fn force(
        &self,
        y: VecN<N>,
        current_jacobian: MatN<N>,
        q_dot: VecN<N>,
        damping: MatN<N>,
        gravity: VecN<N>,
        torque_limit: Option<VecN<N>>,
    ) -> Result<VecN<N>, Error> {
        let tau = -self.direction(y, current_jacobian)? * self.gain - damping * q_dot + gravity;
        let tau = saturate::per_axis(tau, torque_limit);
        if tau.iter().all(|v| v.is_finite()) {
            Ok(tau)
        } else {
            Err(Error::NotRepresentable { what: "the force" })
        }
    }
}

impl<const N: usize> Classical<N> {
    /// The law for a point moved directly (`J = Dc`), with the goal Jacobian
    /// `Dc(c⁻¹(y*))`.
    ///
    /// # Errors
    /// As [`CameraMap::triangulate`] for the goal, and [`Classical::new`].
    pub fn for_point<C: CameraMap<N>>(
        rig: &C,
        goal_image: VecN<N>,
        gain: Real,
        jacobian: ClassicalJacobian,
        speed_limit: Option<Real>,
    ) -> Result<Self, Error> {
        let goal = rig.triangulate(goal_image)?;
        Self::new(gain, jacobian, goal_image, rig.jacobian(goal)?, speed_limit)
    }
}
