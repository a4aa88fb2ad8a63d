//! What a controller needs to know of the robot that carries the feature.

use crate::error::{self, Error};
use crate::math::{Mat2, Real, Vec2};

/// A fully actuated planar mechanism `M(q) q̈ + C(q, q̇) q̇ + g(q) = τ` whose
/// configuration `q` places the feature at `x = fk(q)`.
///
/// The second-order law needs `J_fk` for `∇_q φ = J_fkᵀ ∇_x φ`, `g(q)` to cancel
/// gravity, and `M(q)` for the energy certificate.
pub trait Mechanism {
    /// The feature's world position `x = fk(q)`.
    fn feature_point(&self, q: Vec2) -> Vec2;
    /// The Jacobian `J_fk(q) = ∂x/∂q`.
    fn feature_jacobian(&self, q: Vec2) -> Mat2;
    /// The mass matrix `M(q)` (symmetric positive definite).
    fn mass_matrix(&self, q: Vec2) -> Mat2;
    /// The generalised gravity force `g(q) = ∂U/∂q`.
    fn gravity(&self, q: Vec2) -> Vec2;
}

/// A point mass carrying the feature, `m ẍ = u + m a`: `q = x`,
/// `J_fk = I`, `M = m I`, `g = −m a` for a gravity acceleration `a`.
///
/// # Example
/// ```
/// use fovservo::{Mechanism, PointMass, Vec2};
/// let p = PointMass::new(2.0, Vec2::new(0.0, -9.81))?;
/// assert_eq!(p.gravity(Vec2::zeros()), Vec2::new(0.0, 19.62));
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    mass: Real,
    gravity: Vec2,
}

impl PointMass {
    /// A point of mass `m > 0` [kg] under gravity acceleration `a` [m/s²].
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`].
    pub fn new(mass: Real, gravity: Vec2) -> Result<Self, Error> {
        error::positive("mass", mass)?;
        error::finite("gravity", gravity[0])?;
        error::finite("gravity", gravity[1])?;
        Ok(Self { mass, gravity })
    }

    /// The mass [kg].
    pub fn mass(&self) -> Real {
        self.mass
    }
}

impl Mechanism for PointMass {
    fn feature_point(&self, q: Vec2) -> Vec2 {
        q
    }
    fn feature_jacobian(&self, _q: Vec2) -> Mat2 {
        Mat2::identity()
    }
    fn mass_matrix(&self, _q: Vec2) -> Mat2 {
        Mat2::identity() * self.mass
    }
    fn gravity(&self, _q: Vec2) -> Vec2 {
        -self.gravity * self.mass
    }
}
