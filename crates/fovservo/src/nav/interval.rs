//! The 1-D example of §4.3.
//!
//! ```text
//! Q = ℝ, obstacles {−1, 1}, goal q* = 0, collar ρ > 0
//! D = [−1 + ρ, 1 − ρ],    φ(q) = q² / (1 − ρ)²
//! m q̈ = −α φ'(q) − b q̇,  α = (κ/2)(1 − ρ)²  ⇒  m q̈ + b q̇ + κ q = 0
//! ```

use crate::error::{self, Error};
use crate::math::{MatN, Real, VecN};
use crate::nav::{check_finite, NavigationFunction};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// `φ(q) = q²/(1 − ρ)²` on `[−1 + ρ, 1 − ρ]` (§4.3).
///
/// Constraints: 0 `q ≥ −1 + ρ`, 1 `q ≤ 1 − ρ`.
///
/// # Example
/// ```
/// use fovservo::{IntervalNf, NavigationFunction, VecN};
/// let nf = IntervalNf::new(0.1)?;
/// assert_eq!(nf.value(&VecN::<1>::new(0.9))?, 1.0);
/// assert_eq!(nf.value(&VecN::<1>::new(0.0))?, 0.0);
/// // α = (κ/2)(1 − ρ)² turns the NF controller into a linear spring κ:
/// assert!((nf.spring_alpha(2.0) * nf.gradient(&VecN::<1>::new(0.3))?[0] - 2.0 * 0.3).abs() < 1e-15);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalNf {
    collar: Real,
}

impl IntervalNf {
    /// The 1-D NF with collar `ρ ∈ (0, 1)`.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for `ρ ≤ 0`, [`Error::EmptyRange`] for `ρ ≥ 1`.
    pub fn new(collar: Real) -> Result<Self, Error> {
        error::positive("collar", collar)?;
        if collar >= 1.0 {
            return Err(Error::EmptyRange {
                name: "[-1 + collar, 1 - collar]",
                lower: -1.0 + collar,
                upper: 1.0 - collar,
            });
        }
        Ok(Self { collar })
    }

    /// The collar ρ.
    pub fn collar(&self) -> Real {
        self.collar
    }

    /// The gain `α = (κ/2)(1 − ρ)²` that makes `−α φ'` a linear spring of stiffness κ.
    pub fn spring_alpha(&self, stiffness: Real) -> Real {
        0.5 * stiffness * (1.0 - self.collar).powi(2)
    }
}

impl NavigationFunction<1> for IntervalNf {
    fn write_constraint(&self, i: usize, out: &mut dyn core::fmt::Write) -> core::fmt::Result {
        let edge = 1.0 - self.collar;
        match i {
            0 => write!(out, "y ≥ −{edge} (the lower limit less the collar)"),
            1 => write!(out, "y ≤ {edge} (the upper limit less the collar)"),
            _ => write!(out, "constraint {i}"),
        }
    }

    fn goal(&self) -> VecN<1> {
        VecN::<1>::zeros()
    }

    fn boundary_distance(&self, y: &VecN<1>) -> Real {
        (1.0 - self.collar) - y[0].abs()
    }

    fn check(&self, y: &VecN<1>) -> Result<(), Error> {
        check_finite(y)?;
        let slack = self.boundary_distance(y);
        if slack < 0.0 {
            return Err(Error::OutsideDomain {
                constraint: usize::from(y[0] > 0.0),
                slack,
            });
        }
        Ok(())
    }

    fn value_and_gradient(&self, y: &VecN<1>) -> Result<(Real, VecN<1>), Error> {
        self.check(y)?;
        let r = (1.0 - self.collar).powi(2);
        Ok((y[0] * y[0] / r, VecN::<1>::new(2.0 * y[0] / r)))
    }

    fn hessian(&self, y: &VecN<1>) -> Result<MatN<1>, Error> {
        self.check(y)?;
        Ok(MatN::<1>::new(2.0 / (1.0 - self.collar).powi(2)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::testing;

    #[test]
    fn interval_conforms() {
        let nf = IntervalNf::new(0.1).unwrap();
        let samples: Vec<_> = (0..=100)
            .map(|i| VecN::<1>::new(-0.9 + 1.8 * i as Real / 100.0))
            .collect();
        testing::check(&nf, &samples);
        assert!(IntervalNf::new(0.0).is_err());
        assert!(IntervalNf::new(1.0).is_err());
        assert!(nf.value(&VecN::<1>::new(0.95)).is_err());
    }
}
