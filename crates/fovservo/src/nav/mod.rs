//! Navigation functions on image space (paper §2, Appendix §4.2).
//!
//! A navigation function (NF) on a compact domain is smooth, has a unique
//! minimum (the goal, value 0), is a Morse function, and equals its maximum 1
//! on the whole boundary. NFs are invariant under diffeomorphism (§4.4), so an
//! NF `φ̃` on image space pulls back to task space through the camera map:
//! `φ = φ̃ ∘ c`, `∇φ = Dcᵀ ∇φ̃` (eq. 2.14, [`Pullback`]).
//!
//! Implementations:
//! - [`ChainNf`]: Prop. 2.1 on `{y_{i+1} − y_i ≥ ρ_i}`; Case 1 is n = 2 (eq. 2.17);
//! - [`BoxNf`]: eq. 2.21 on a box, with the per-camera rescale of §2.3;
//! - [`IntervalNf`]: the 1-D example of §4.3.
//!
//! The dimension is a const generic because the chain NF exists for any n
//! (and the 3-D stereo prism needs n = 3); everything stays on the stack.

mod chain;
mod interval;
mod pullback;
mod square;

pub use chain::{ChainNf, CHAIN_MAX};
pub use interval::IntervalNf;
pub use pullback::{Pullback, PulledBack};
pub use square::BoxNf;

use crate::error::Error;
use crate::math::{MatN, Real, VecN};

/// A navigation function `φ̃` on a compact image-space domain.
///
/// Construction validates the parameters; evaluation fails only outside the
/// domain, with [`Error::OutsideDomain`] naming the violated constraint.
/// Inside the domain no method returns NaN or ±∞.
pub trait NavigationFunction<const N: usize> {
    /// The goal `y*` (value 0, the unique minimum).
    fn goal(&self) -> VecN<N>;

    /// The slack of each constraint of the domain at `y` (all ≥ 0 inside) as
    /// the signed Euclidean distance to the nearest facet; the minimum over
    /// the facets is returned, negative outside.
    fn boundary_distance(&self, y: &VecN<N>) -> Real;

    /// `Ok` when `y` is in the domain, else the violated constraint.
    ///
    /// # Errors
    /// [`Error::OutsideDomain`], [`Error::NonFinite`].
    fn check(&self, y: &VecN<N>) -> Result<(), Error>;

    /// `φ̃(y)` and `∇φ̃(y)`, sharing the work.
    ///
    /// # Errors
    /// As [`NavigationFunction::check`].
    fn value_and_gradient(&self, y: &VecN<N>) -> Result<(Real, VecN<N>), Error>;

    /// The Hessian `∇²φ̃(y)` (analytic).
    ///
    /// # Errors
    /// As [`NavigationFunction::check`], and [`Error::NotRepresentable`]
    /// where it overflows (within about 1e-100 of the boundary).
    fn hessian(&self, y: &VecN<N>) -> Result<MatN<N>, Error>;

    /// `φ̃(y)`.
    ///
    /// # Errors
    /// As [`NavigationFunction::check`].
    fn value(&self, y: &VecN<N>) -> Result<Real, Error> {
        Ok(self.value_and_gradient(y)?.0)
    }

    /// `∇φ̃(y)`.
    ///
    /// # Errors
    /// As [`NavigationFunction::check`].
    fn gradient(&self, y: &VecN<N>) -> Result<VecN<N>, Error> {
        Ok(self.value_and_gradient(y)?.1)
    }

    /// Whether `y` is in the domain.
    fn contains(&self, y: &VecN<N>) -> bool {
        self.check(y).is_ok()
    }
}

/// Checks that every entry of `y` is finite.
pub(crate) fn check_finite<const N: usize>(y: &VecN<N>) -> Result<(), Error> {
    for &v in y.iter() {
        crate::error::finite("y", v)?;
    }
    Ok(())
}

/// Symmetrises a matrix and checks it is finite.
pub(crate) fn finish_hessian<const N: usize>(h: MatN<N>) -> Result<MatN<N>, Error> {
    let h = (h + h.transpose()) * 0.5;
    if h.iter().all(|v| v.is_finite()) {
        Ok(h)
    } else {
        Err(Error::NotRepresentable { what: "the Hessian" })
    }
}

#[cfg(test)]
pub(crate) mod testing {
    //! A conformance suite every navigation function runs.
    use super::*;

    /// Central-difference step (relative to the domain size).
    const FD_STEP: Real = 1e-6;
    /// Tolerance of the gradient against central differences (step² · third derivative).
    const FD_TOL: Real = 1e-5;

    /// Checks the NF axioms and derivatives at the given sample points.
    pub fn check<const N: usize, F: NavigationFunction<N>>(nf: &F, samples: &[VecN<N>]) {
        let goal = nf.goal();
        let (v, g) = nf.value_and_gradient(&goal).unwrap();
        assert!(v.abs() < 1e-14, "value at goal {v}");
        assert!(g.norm() < 1e-12, "gradient at goal {g}");
        let h = nf.hessian(&goal).unwrap();
        assert!(h.cholesky().is_some(), "Hessian at goal not PD: {h}");
        for y in samples {
            if nf.check(y).is_err() {
                continue;
            }
            let (v, g) = nf.value_and_gradient(y).unwrap();
            assert!((0.0..=1.0).contains(&v), "value {v} at {y}");
            // Central differences of value → gradient, gradient → Hessian.
            let mut fd = VecN::<N>::zeros();
            let mut fdh = MatN::<N>::zeros();
            let mut ok = true;
            for j in 0..N {
                let mut yp = *y;
                let mut ym = *y;
                yp[j] += FD_STEP;
                ym[j] -= FD_STEP;
                if nf.check(&yp).is_err() || nf.check(&ym).is_err() || nf.boundary_distance(y) < 1e-3 {
                    ok = false;
                    break;
                }
                fd[j] = (nf.value(&yp).unwrap() - nf.value(&ym).unwrap()) / (2.0 * FD_STEP);
                let col = (nf.gradient(&yp).unwrap() - nf.gradient(&ym).unwrap()) / (2.0 * FD_STEP);
                fdh.set_column(j, &col);
            }
            if ok {
                let scale = 1.0 + g.norm();
                assert!((fd - g).norm() < FD_TOL * scale, "gradient {g} vs fd {fd} at {y}");
                let h = nf.hessian(y).unwrap();
                let hscale = 1.0 + h.norm();
                assert!(
                    (fdh - h).norm() < FD_TOL * 10.0 * hscale,
                    "hessian {h} vs fd {fdh} at {y}"
                );
            }
            if (y - goal).norm() > 1e-6 && nf.boundary_distance(y) > 0.0 {
                assert!(g.norm() > 0.0, "critical point at {y}");
            }
        }
    }
}
