//! What a controller needs to know of the robot that carries the feature.

use crate::error::{self, Error};
use crate::math::{MatN, Real, VecN};
use nalgebra::SMatrix;

/// A fully actuated mechanism `M(q) q̈ + C(q, q̇) q̇ + g(q) = τ` whose
/// configuration `q ∈ ℝᴰ` places the feature at `x = fk(q) ∈ ℝᴺ` (N = 2
/// planar, 3 for the stereo pair; D = N for the point masses and the planar
/// arm, D = 7 for the Panda).
///
/// The joint dimension `D` is a second const parameter that defaults to the
/// task dimension, so `Mechanism<N>` still means a square mechanism and the
/// existing implementors and bounds are unchanged (the types, and so the
/// generated code, are the same as before the parameter existed). A
/// redundant arm implements `Mechanism<3, 7>`: its feature Jacobian is
/// `3 × 7` and its mass matrix `7 × 7`.
///
/// The second-order law needs `J_fk` for `∇_q φ = J_fkᵀ ∇_x φ`, `g(q)` to cancel
/// gravity, and `M(q)` for the energy certificate.
pub trait Mechanism<const N: usize = 2, const D: usize = N> {
    /// The feature's world position `x = fk(q)`.
    fn feature_point(&self, q: VecN<D>) -> VecN<N>;
    /// The Jacobian `J_fk(q) = ∂x/∂q` (N × D).
    fn feature_jacobian(&self, q: VecN<D>) -> SMatrix<Real, N, D>;
    /// The mass matrix `M(q)` (symmetric positive definite).
    fn mass_matrix(&self, q: VecN<D>) -> MatN<D>;
    /// The generalised gravity force `g(q) = ∂U/∂q`.
    fn gravity(&self, q: VecN<D>) -> VecN<D>;
    /// The velocity-dependent forces the model knows, `C(q, q̇) q̇` (and
    /// viscous friction where the model has it); computed torque cancels them.
    fn bias_force(&self, q: VecN<D>, q_dot: VecN<D>) -> VecN<D>;

    /// The forward dynamics the controller believes,
    /// `q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − g(q))`; zero where `M(q)` is singular.
    /// The measurement-first servo predicts the motion during a camera's
    /// latency with it.
    fn acceleration(&self, q: VecN<D>, q_dot: VecN<D>, tau: VecN<D>) -> VecN<D> {
        let rhs = tau - self.bias_force(q, q_dot) - self.gravity(q);
        crate::math::solve(&self.mass_matrix(q), rhs).unwrap_or_else(VecN::<D>::zeros)
    }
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
pub struct PointMass<const N: usize = 2> {
    mass: Real,
    gravity: VecN<N>,
}

impl<const N: usize> PointMass<N> {
    /// A point of mass `m > 0` \[kg\] under gravity acceleration `a` \[m/s²\].
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`].
    pub fn new(mass: Real, gravity: VecN<N>) -> Result<Self, Error> {
        error::positive("mass", mass)?;
        error::each_finite("gravity", gravity.iter())?;
        Ok(Self { mass, gravity })
    }

    /// The mass \[kg\].
    pub fn mass(&self) -> Real {
        self.mass
    }

    /// The gravity acceleration `a` \[m/s²\].
    pub fn gravity_acceleration(&self) -> VecN<N> {
        self.gravity
    }
}

impl<const N: usize> Mechanism<N> for PointMass<N> {
    fn feature_point(&self, q: VecN<N>) -> VecN<N> {
        q
    }
    fn feature_jacobian(&self, _q: VecN<N>) -> MatN<N> {
        MatN::<N>::identity()
    }
    fn mass_matrix(&self, _q: VecN<N>) -> MatN<N> {
        MatN::<N>::identity() * self.mass
    }
    fn gravity(&self, _q: VecN<N>) -> VecN<N> {
        -self.gravity * self.mass
    }
    fn bias_force(&self, _q: VecN<N>, _q_dot: VecN<N>) -> VecN<N> {
        VecN::<N>::zeros()
    }
    /// `ẍ = τ/m + a`.
    fn acceleration(&self, _q: VecN<N>, _q_dot: VecN<N>, tau: VecN<N>) -> VecN<N> {
        tau / self.mass + self.gravity
    }
}
