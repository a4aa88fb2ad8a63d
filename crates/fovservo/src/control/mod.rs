//! Controllers (paper §4 and eq. 1.1).
//!
//! | law | equation | guarantee |
//! |---|---|---|
//! | [`FirstOrder`] | `u = −g M(x) ∇φ(x)` (kinematic plant `ẋ = u`) | φ never rises, so the point never leaves the safe set |
//! | [`SecondOrder`] | `τ = −α ∇_q φ − B q̇ + g(q)` | `E = αφ + ½ q̇ᵀMq̇` never rises; safe when `E(0) < α` ([`Certificate`]) |
//! | [`Classical`] | `u = −λ J⁺ (y − y*)` (eq. 1.1) | none near the FOV boundary; the baseline users compare against |
//! | [`CbfVelocity`], [`CbfForce`] | the classical law filtered by a CBF-QP on every facet ([`cbf`]) | facets forward invariant while the QP is feasible (continuous time); no convergence promise |
//! | [`mpc::Mpc`] (feature `mpc`) | short-horizon image MPC, clarabel each frame ([`mpc`]) | constraints hold on its frozen-model prediction |
//!
//! [`Shield`] scales a first-order command, or the NF term of a point mass's
//! force, so that, held for a camera frame, it cannot carry the point out of
//! the shrunk safe set (checked exactly on half-spaces of task space), nor
//! the energy above its certified level (sampled-data safety).
//!
//! Laws are immutable values; they keep no state between calls, so any
//! memory (latency buffers, filters) lives with the caller. Command limits
//! scale the vector and never turn it ([`saturate`]).

/// `with_shaping` and `shaping` of a law with a `shaping: Real` field (the
/// first-order time scaling, the second-order potential shaping): one body
/// for both laws, each with its own documentation (the builder's, then,
/// after `;`, the getter's).
macro_rules! shaping_methods {
    ($(#[$builder:meta])* ; $(#[$getter:meta])*) => {
        $(#[$builder])*
        ///
        /// # Errors
        /// [`Error::NotPositive`] for a negative or non-finite `c`.
        pub fn with_shaping(self, c: Real) -> Result<Self, Error> {
            Ok(Self {
                shaping: super::shaping_constant(c)?,
                ..self
            })
        }

        $(#[$getter])*
        pub fn shaping(&self) -> Real {
            self.shaping
        }
    };
}

pub mod cbf;
mod first_order;
mod ibvs;
mod mechanism;
#[cfg(feature = "mpc")]
pub mod mpc;
pub mod saturate;
mod second_order;
mod shield;

pub use cbf::{CbfForce, CbfVelocity, ImageDynamics};

pub use first_order::{FirstOrder, Metric, RateFloor};
pub use ibvs::{Classical, ClassicalJacobian};
pub use mechanism::{Mechanism, PointMass};
pub use second_order::{Certificate, SecondOrder, BARRIER_EPSILON};
pub use shield::{
    Affine, AffineRatios, HalfSpaces, ImageFacet, ImageFacets, MixedFacet, PolytopeNf, Ratio, SafeImage,
    Shield, ShieldEvent, Shielded, MAX_FACETS,
};

/// The constant c of a shaping factor `1 + c√φ` (the first-order time
/// scaling and the second-order potential shaping), checked: finite and ≥ 0.
fn shaping_constant(c: crate::math::Real) -> Result<crate::math::Real, crate::error::Error> {
    if c.is_finite() && c >= 0.0 {
        Ok(c)
    } else {
        Err(crate::error::Error::NotPositive {
            name: "shaping",
            value: c,
        })
    }
}

/// Checks that `m` (a law's metric or damping, named `name`) is finite,
/// symmetric to 1e-12 of its norm and positive definite.
fn symmetric_positive_definite<const N: usize>(
    name: &'static str,
    m: &crate::math::MatN<N>,
) -> Result<(), crate::error::Error> {
    use crate::error::{self, Error};
    error::each_finite(name, m.iter())?;
    let asymmetry = (m - m.transpose()).amax();
    if asymmetry > 1e-12 * m.norm() {
        return Err(Error::NotSymmetric { name, asymmetry });
    }
    let e = crate::math::min_symmetric_eigenvalue(m);
    if e <= 0.0 {
        return Err(Error::NotPositiveDefinite { name, value: e });
    }
    Ok(())
}
