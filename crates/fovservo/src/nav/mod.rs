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
//! Each polytope NF (chain, box, prism) comes in two [`Form`]s: the
//! paper's, and the affine-factor form, whose β is the product of the
//! facets' slacks themselves (no squared factor, so no plateau at the
//! facets); see [`Form`] for the bound on k each needs and the proof.
//!
//! The dimension is a const generic because the chain NF exists for any n
//! (and the 3-D stereo prism needs n = 3); everything stays on the stack.

mod chain;
mod interval;
pub(crate) mod power;
mod pullback;
mod square;

pub use chain::{ChainNf, CHAIN_MAX};
pub use interval::IntervalNf;
pub use pullback::{Pullback, PulledBack};
pub use square::BoxNf;

/// Which obstacle function β a polytope NF uses: the paper's, or the
/// product of the facets' slacks (the affine-factor form of issue 11 §5).
///
/// ```text
/// chain, prism   paper:  β = Π_i s_i (s_i + 2ρ_i)       (= (y_{i+1} − y_i)² − ρ_i²;  s_i² where ρ_i = 0)
///                affine: β = Π_i s_i                     (m = number of facets)
/// box            paper:  eq. 2.21,  φ̃ = φ̄/(1 + φ̄),  φ̄ = ½ fᵀKf,  f_i = (s_i − s*_i)/sqrt(¼ − s_i²)
///                affine: β = Π (½ ± s_i) (m = 4, s the rescaled image),  γ = (s − s*)ᵀK(s − s*)
/// both chain-type forms:  φ̃ = γ / (γᵏ + β)^{1/k}
/// ```
///
/// # Why the affine form (the paper's plateau)
/// Where ρ_i = 0 the paper squares the slack, so `∇β`, and with it `∇φ̃`,
/// vanishes on that facet: `1 − φ̃ ≈ β/(kγᵏ)` falls like the squared
/// distance, and the flow crawls near `y1 = y_min` and `y2 = y_max`. With
/// `β = Π s_i`, `1 − φ̃` falls linearly and `∇φ̃ = −∇β/(kγᵏ) ≠ 0` on the
/// relative interior of every facet: the boundary is a regular level set
/// (`nav::chain` tests measure both).
///
/// # The goal is the only critical point (proven for k ≥ m/2)
/// Let β be a product of m affine functions `ℓ_j`, all positive on the
/// (convex) interior, and `γ = eᵀKe`, `e = y − y*`, K positive definite
/// (K = I for the chain and prism). The NF `φ̃ = (φ̄/(1 + φ̄))^{1/k}`,
/// `φ̄ = γᵏ/β`, is an increasing function of `ψ = φ̄^{1/m} = γ^{k/m}/β^{1/m}`,
/// so off the goal they have the same critical points.
/// - `β^{1/m}`, the geometric mean of positive affine functions, is concave;
/// - `γ^{k/m} = ‖K^{1/2} e‖^{2k/m}` is convex when `2k/m ≥ 1`, i.e. k ≥ m/2.
///
/// If `y₀ ≠ y*` in the interior were critical with `t = ψ(y₀) > 0`, then
/// `∇γ^{k/m} = t ∇β^{1/m}` at y₀, so the convex function
/// `F = γ^{k/m} − t β^{1/m}` has a zero gradient at y₀, hence its minimum
/// there over the convex interior: `F ≥ F(y₀) = 0`, i.e. `ψ ≥ t > 0`
/// everywhere, but `ψ(y*) = 0`. So the goal is the only critical point.
/// It is a non-degenerate minimum (`∇²φ̃(y*) = 2 β(y*)^{−1/k} K`), φ̃ < 1
/// inside (β > 0) and φ̃ = 1 on the boundary (β = 0, γ > 0): an NF on the
/// polytope. The bound per NF, which the constructors require:
///
/// | NF | affine factors m | affine form needs | paper form needs |
/// |---|---|---|---|
/// | chain in ℝⁿ | n + 1 | k ≥ (n + 1)/2 (Case 1: k ≥ 1.5) | k > (2n + 3)/2 (Prop. 2.1) |
/// | box | 4 | k ≥ 2 | (eq. 2.21, no k) |
/// | stereo prism | 5 | k ≥ 2.5 | k ≥ 5 (m = 10) |
///
/// For k < 2 the term `γᵏ` is C² but not C^∞ at the goal (`‖e‖^{2k}`); the
/// NF is then C² (what the Hessian and the Morse property need).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Form {
    /// The paper's factors (Prop. 2.1, eq. 2.17, eq. 2.21, and the prism's
    /// `d_i² − ρ_i²`).
    #[default]
    Paper,
    /// The unsquared slacks: `β = Π s_i`.
    Affine,
}

impl Form {
    /// The name used in scenario files: `"paper"` or `"affine"`.
    pub fn name(self) -> &'static str {
        match self {
            Form::Paper => "paper",
            Form::Affine => "affine",
        }
    }

    /// The form named `name` (`"paper"` or `"affine"`).
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Form::Paper),
            "affine" => Some(Form::Affine),
            _ => None,
        }
    }

    /// The chain/prism factor `g(s)` of a facet with slack `s` and collar ρ,
    /// with `g'(s)`: paper `(s (s + 2ρ), 2 (s + ρ))`, affine `(s, 1)`.
    #[inline(always)]
    pub fn factor(self, s: Real, rho: Real) -> (Real, Real) {
        match self {
            Form::Paper => (s * (s + 2.0 * rho), 2.0 * (s + rho)),
            Form::Affine => (s, 1.0),
        }
    }

    /// `g''(s)`: 2 for the paper's factors, 0 for the affine ones.
    #[inline(always)]
    pub fn factor_curvature(self) -> Real {
        match self {
            Form::Paper => 2.0,
            Form::Affine => 0.0,
        }
    }

    /// The least k of the affine form with `m` affine factors, `m/2`.
    pub fn affine_min_k(m: usize) -> Real {
        m as Real / 2.0
    }
}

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

    /// Writes constraint `i` of [`Error::OutsideDomain`] (and
    /// [`Error::GoalNotInside`]) in words, with its numbers, e.g.
    /// `y2 − y1 ≥ 0.1 (the collar)`: each NF names its own constraints, so
    /// a message never turns an index back into words elsewhere. An `i` the
    /// domain does not have writes `constraint i`.
    ///
    /// # Errors
    /// The writer's.
    fn write_constraint(&self, i: usize, out: &mut dyn core::fmt::Write) -> core::fmt::Result;
}

/// "it violates CONSTRAINT by AMOUNT" for an [`Error::OutsideDomain`] or
/// [`Error::GoalNotInside`] of `nf` ("it lies on CONSTRAINT's boundary"
/// for a goal with slack 0), the amount to four digits
/// ([`crate::error::Rounded`]); any other error as its own message.
///
/// # Errors
/// The writer's.
pub fn write_violation<const N: usize, F: NavigationFunction<N> + ?Sized>(
    nf: &F,
    e: &Error,
    out: &mut dyn core::fmt::Write,
) -> core::fmt::Result {
    write_violation_with(&|i, out| nf.write_constraint(i, out), e, out)
}

/// [`write_violation`] with the constraints named by `name` (for an error
/// from an NF's constructor, before there is an NF: e.g.
/// [`ChainNf::write_constraint_for`], [`BoxNf::write_limit`]).
///
/// # Errors
/// The writer's.
pub fn write_violation_with(
    name: &dyn Fn(usize, &mut dyn core::fmt::Write) -> core::fmt::Result,
    e: &Error,
    out: &mut dyn core::fmt::Write,
) -> core::fmt::Result {
    match *e {
        Error::GoalNotInside {
            constraint,
            slack: 0.0,
        } => {
            out.write_str("it lies on the boundary of ")?;
            name(constraint, out)?;
            out.write_str("; the goal must be strictly inside")
        }
        Error::OutsideDomain { constraint, slack } | Error::GoalNotInside { constraint, slack } => {
            out.write_str("it violates ")?;
            name(constraint, out)?;
            write!(out, " by {}", crate::error::Rounded(-slack))
        }
        ref e => write!(out, "{e}"),
    }
}

/// Checks that every entry of `y` is finite.
pub(crate) fn check_finite<const N: usize>(y: &VecN<N>) -> Result<(), Error> {
    crate::error::each_finite("y", y.iter())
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
