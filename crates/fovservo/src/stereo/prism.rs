//! The prism navigation function of 3-D rectified stereo.
//!
//! The safe image set is the prism `I_ρ × [v_min, v_max]`: Case 1's
//! triangle in the columns, an interval in the rows. Every facet is a gap
//! `d_i(y) = a_iᵀ y + b_i` of the same kind as in Prop. 2.1, so the chain NF
//! extends to the product by taking all five factors:
//!
//! ```text
//! g_i = d_i² − ρ_i²:   d_0 = y1 − u_min,  d_1 = y2 − y1 (ρ_1 = ρ),  d_2 = u_max − y2,
//!                      d_3 = y3 − v_min,  d_4 = v_max − y3            (other ρ_i = 0)
//! β = Π g_i,  γ = ‖y − y*‖²,  φ̃ = γ / (γᵏ + β)^{1/k}
//! ∇φ̃ = (γᵏ + β)^{−1−1/k} (β ∇γ − (γ/k) ∇β),   ∇g_i = 2 d_i a_i,  ∇²g_i = 2 a_i a_iᵀ
//! ```
//!
//! It is 0 only at the goal and 1 on the whole boundary (β = 0 there), and
//! the Hessian at the goal is `2 β(y*)^{−1/k} I`, positive definite.
//!
//! # The goal is the only critical point (proven for k ≥ 5)
//! A convex-over-concave argument (issue 11 §4). Each factor splits into two
//! affine functions positive in the interior, `g_i = (d_i − ρ_i)(d_i + ρ_i)`,
//! so `β = Π_{j=1..m} ℓ_j` with m = 10 positive affine `ℓ_j`.
//!
//! ```text
//! φ̃ = (φ̄ / (1 + φ̄))^{1/k},  φ̄ = γᵏ/β        φ̃ increasing in φ̄: same critical points off the goal
//! ψ  = φ̄^{1/m} = γ^{k/m} / β^{1/m}           increasing in φ̄: same critical points again
//! β^{1/m} = (Π ℓ_j)^{1/m}                    a geometric mean of positive affine functions: concave
//! γ^{k/m} = ‖y − y*‖^{2k/m}                  convex when 2k/m ≥ 1, i.e. k ≥ m/2 = 5
//! ```
//!
//! Suppose y₀ ≠ y* in the interior were critical, with `t = ψ(y₀) > 0`. Then
//! `∇γ^{k/m} = t ∇β^{1/m}` at y₀, so `F = γ^{k/m} − t β^{1/m}` — convex, as a
//! convex function minus t times a concave one — has a zero gradient at y₀
//! and, the interior being convex, its minimum there: `F ≥ F(y₀) = 0`
//! everywhere. That is `ψ ≥ t > 0` on the whole interior, but `ψ(y*) = 0`. So
//! no such y₀ exists: **proven** for k ≥ 5, which the constructor requires.
//! (The bound k > (2n + 3)/2 of Prop. 2.1 "with n = 3", 4.5, that this NF used
//! before, is for a chain and does not apply to a prism.)
//!
//! `crates/fovservo/tests/stereo.rs` also certifies it numerically (the
//! lattice minimum of `‖∇φ̃‖/‖y − y*‖`, Newton runs, gradient flows). That is
//! evidence, not proof: a lattice can step over a critical point between its
//! nodes, Newton runs started within 1e-3 of the boundary are dropped, and
//! gradient flows converge to minima, so they cannot find saddles.

//! # The affine-factor form ([`Form::Affine`], issue 11 §5)
//! [`PrismNf::with_form`] with [`Form::Affine`] takes the five slacks
//! themselves, `β = Π_{i=0..4} s_i` (`s_i = d_i − ρ_i`): m = 5 positive
//! affine factors, so the same argument proves the goal the only critical
//! point for k ≥ m/2 = 2.5, which the constructor requires. The paper-style
//! factors `d_i²` (ρ_i = 0) make `∇φ̃` vanish on four of the five facets; the
//! affine ones keep `∇φ̃ = −∇β/(kγᵏ) ≠ 0` on every facet.

use crate::camera::Fov;
use crate::error::{self, Error};
use crate::math::Real;
use crate::nav::{check_finite, finish_hessian, power, Form, NavigationFunction};

use super::{Mat3, Vec3};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The facets: (a_i, b_i, ρ_i) with `d_i = a_iᵀ y + b_i`.
const FACETS: usize = 5;

/// The prism NF.
///
/// Constraints of [`Error::OutsideDomain`]: 0 `y1 ≥ u_min`, 1 `y2 − y1 ≥ ρ`,
/// 2 `y2 ≤ u_max`, 3 `y3 ≥ v_min`, 4 `y3 ≤ v_max`.
///
/// # Example
/// ```
/// use fovservo::stereo::{PrismNf, Vec3};
/// use fovservo::{Fov, NavigationFunction};
/// let nf = PrismNf::new(Fov::new(-0.6, 0.6)?, Fov::new(-0.45, 0.45)?, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.0))?;
/// assert_eq!(nf.value(&Vec3::new(-0.1, 0.1, 0.0))?, 0.0);
/// assert!((nf.value(&Vec3::new(-0.6, 0.1, 0.2))? - 1.0).abs() < 1e-15);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrismNf {
    a: [Vec3; FACETS],
    b: [Real; FACETS],
    rho: [Real; FACETS],
    k: Real,
    goal: Vec3,
    form: Form,
}

impl PrismNf {
    /// The prism NF for column limits, row limits, collar ρ > 0, exponent
    /// k ≥ 5 (module doc: the proof of the unique critical point) and a goal
    /// strictly inside.
    ///
    /// # Errors
    /// [`Error::NotPositive`] (collar), [`Error::EmptyRange`] (no room for
    /// the collar), [`Error::PrismExponentTooSmall`], [`Error::GoalNotInside`],
    /// [`Error::NonFinite`].
    pub fn new(columns: Fov, rows: Fov, collar: Real, k: Real, goal: Vec3) -> Result<Self, Error> {
        Self::with_form(columns, rows, collar, k, goal, Form::Paper)
    }

    /// The prism NF in the given [`Form`]: [`Form::Paper`] is
    /// [`PrismNf::new`] (k ≥ 5); [`Form::Affine`] takes `β = Π s_i` and needs
    /// k ≥ 2.5 (module doc: the proof).
    ///
    /// # Errors
    /// As [`PrismNf::new`]; [`Error::AffineExponentTooSmall`] for the affine
    /// form's k below 2.5.
    pub fn with_form(
        columns: Fov,
        rows: Fov,
        collar: Real,
        k: Real,
        goal: Vec3,
        form: Form,
    ) -> Result<Self, Error> {
        error::positive("collar", collar)?;
        if collar >= columns.width() {
            return Err(Error::EmptyRange {
                name: "[u_min + collar, u_max]",
                lower: columns.min() + collar,
                upper: columns.max(),
            });
        }
        error::finite("k", k)?;
        match form {
            Form::Paper if k < 5.0 => return Err(Error::PrismExponentTooSmall { k }),
            Form::Affine if k < Form::affine_min_k(FACETS) => {
                return Err(Error::AffineExponentTooSmall { k, factors: FACETS })
            }
            _ => {}
        }
        check_finite(&goal)?;
        let nf = Self {
            a: [
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(-1.0, 1.0, 0.0),
                Vec3::new(0.0, -1.0, 0.0),
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(0.0, 0.0, -1.0),
            ],
            b: [-columns.min(), 0.0, columns.max(), -rows.min(), rows.max()],
            rho: [0.0, collar, 0.0, 0.0, 0.0],
            k,
            goal,
            form,
        };
        let (constraint, slack) = nf.min_slack(&goal);
        if slack <= 0.0 {
            return Err(Error::GoalNotInside { constraint, slack });
        }
        Ok(nf)
    }

    /// Writes facet `i` (the constraint of [`Error::OutsideDomain`] and
    /// [`Error::GoalNotInside`]) of the prism with column limits `columns`,
    /// row limits `rows` and collar ρ in words, also where the NF could not
    /// be built ([`NavigationFunction::write_constraint`] calls it).
    ///
    /// # Errors
    /// The writer's.
    pub fn write_facet(
        columns: (Real, Real),
        rows: (Real, Real),
        collar: Real,
        i: usize,
        out: &mut dyn core::fmt::Write,
    ) -> core::fmt::Result {
        match i {
            0 => write!(out, "y1 ≥ {} (camera 1's left edge)", columns.0),
            1 => write!(out, "y2 − y1 ≥ {collar} (the collar: the depth limit δ/ρ)"),
            2 => write!(out, "y2 ≤ {} (camera 2's right edge)", columns.1),
            3 => write!(out, "y3 ≥ {} (the top row)", rows.0),
            4 => write!(out, "y3 ≤ {} (the bottom row)", rows.1),
            _ => write!(out, "constraint {i}"),
        }
    }

    /// The collar ρ.
    pub fn collar(&self) -> Real {
        self.rho[1]
    }

    /// The exponent k.
    pub fn k(&self) -> Real {
        self.k
    }

    /// The form of β.
    pub fn form(&self) -> Form {
        self.form
    }

    /// Facet `i` (0..5, numbered as the constraints above): `(a_i, b_i, ρ_i)`
    /// with slack `s_i = a_iᵀ y + b_i − ρ_i ≥ 0` inside.
    ///
    /// # Panics
    /// For `i ≥ 5`.
    pub fn facet(&self, i: usize) -> (Vec3, Real, Real) {
        (self.a[i], self.b[i], self.rho[i])
    }

    fn slack(&self, y: &Vec3, i: usize) -> Real {
        self.a[i].dot(y) + self.b[i] - self.rho[i]
    }

    fn min_slack(&self, y: &Vec3) -> (usize, Real) {
        (0..FACETS)
            .map(|i| (i, self.slack(y, i)))
            .fold((0, Real::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
    }

    /// g_i, the slopes g_i'(s_i) (paper `2 d_i`, affine 1) and Π_{l≠i} g_l.
    fn factors(&self, y: &Vec3) -> ([Real; FACETS], [Real; FACETS], [Real; FACETS]) {
        let mut g = [0.0; FACETS];
        let mut d = [0.0; FACETS];
        for i in 0..FACETS {
            (g[i], d[i]) = self.form.factor(self.slack(y, i), self.rho[i]);
        }
        let mut others = [1.0; FACETS];
        let mut prefix = 1.0;
        for i in 0..FACETS {
            others[i] = prefix;
            prefix *= g[i];
        }
        let mut suffix = 1.0;
        for i in (0..FACETS).rev() {
            others[i] *= suffix;
            suffix *= g[i];
        }
        (g, d, others)
    }
}

impl NavigationFunction<3> for PrismNf {
    fn write_constraint(&self, i: usize, out: &mut dyn core::fmt::Write) -> core::fmt::Result {
        let b = self.b;
        let columns = (-b[0], b[2]);
        let rows = (-b[3], b[4]);
        Self::write_facet(columns, rows, self.rho[1], i, out)
    }

    fn goal(&self) -> Vec3 {
        self.goal
    }

    fn boundary_distance(&self, y: &Vec3) -> Real {
        (0..FACETS)
            .map(|i| self.slack(y, i) / self.a[i].norm())
            .fold(Real::INFINITY, Real::min)
    }

    fn check(&self, y: &Vec3) -> Result<(), Error> {
        check_finite(y)?;
        let (constraint, slack) = self.min_slack(y);
        if slack < 0.0 {
            return Err(Error::OutsideDomain { constraint, slack });
        }
        Ok(())
    }

    fn value_and_gradient(&self, y: &Vec3) -> Result<(Real, Vec3), Error> {
        self.check(y)?;
        let e = y - self.goal;
        let gamma = e.norm_squared();
        if gamma == 0.0 {
            return Ok((0.0, Vec3::zeros()));
        }
        let (g, d, others) = self.factors(y);
        let beta: Real = g.iter().product();
        let grad_beta = (0..FACETS).fold(Vec3::zeros(), |acc, i| acc + self.a[i] * (d[i] * others[i]));
        let s = power::pow(gamma, self.k) + beta;
        let root = power::inv_root(s, self.k);
        let value = (gamma * root).min(1.0);
        let grad = (e * (2.0 * beta) - grad_beta * (gamma / self.k)) * (root / s);
        if !value.is_finite() || !grad.iter().all(|v| v.is_finite()) {
            return Err(Error::NotRepresentable { what: "the prism NF" });
        }
        Ok((value, grad))
    }

    fn hessian(&self, y: &Vec3) -> Result<Mat3, Error> {
        self.check(y)?;
        let e = y - self.goal;
        let gamma = e.norm_squared();
        let k = self.k;
        let (g, d, others) = self.factors(y);
        let beta: Real = g.iter().product();
        let grad_g: [Vec3; FACETS] = core::array::from_fn(|i| self.a[i] * d[i]);
        let curvature = self.form.factor_curvature();
        let grad_beta = (0..FACETS).fold(Vec3::zeros(), |acc, i| acc + grad_g[i] * others[i]);
        let mut hess_beta = Mat3::zeros();
        for i in 0..FACETS {
            hess_beta += self.a[i] * self.a[i].transpose() * (curvature * others[i]);
            for j in 0..FACETS {
                if j != i {
                    let pij: Real = (0..FACETS).filter(|&l| l != i && l != j).map(|l| g[l]).product();
                    hess_beta += grad_g[i] * grad_g[j].transpose() * pij;
                }
            }
        }
        let s = gamma.powf(k) + beta;
        let p = -1.0 - 1.0 / k;
        let grad_gamma = e * 2.0;
        let w = grad_gamma * beta - grad_beta * (gamma / k);
        let grad_s = grad_gamma * (k * gamma.powf(k - 1.0)) + grad_beta;
        let dw = grad_gamma * grad_beta.transpose() + Mat3::identity() * (2.0 * beta)
            - grad_beta * grad_gamma.transpose() / k
            - hess_beta * (gamma / k);
        finish_hessian((dw + w * grad_s.transpose() * (p / s)) * s.powf(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::testing;

    /// A lattice of `n³` points over the box `[lo, hi]` (the prism's
    /// bounding box; points outside the prism are skipped by the suite).
    fn lattice(n: usize, lo: Vec3, hi: Vec3) -> Vec<Vec3> {
        let at = |i: usize, j: usize| lo[j] + (hi[j] - lo[j]) * (i as Real + 0.5) / n as Real;
        let mut out = Vec::with_capacity(n * n * n);
        for a in 0..n {
            for b in 0..n {
                for c in 0..n {
                    out.push(Vec3::new(at(a, 0), at(b, 1), at(c, 2)));
                }
            }
        }
        out
    }

    /// The NF conformance suite on the prism NF in `form`, with the
    /// exponents `ks` for two goals (one near the middle, one near a corner).
    fn check_conformance(form: Form, ks: [Real; 2]) {
        let (cols, rows) = (Fov::new(-0.64, 0.64).unwrap(), Fov::new(-0.48, 0.48).unwrap());
        let goals = [Vec3::new(-0.1, 0.1, 0.05), Vec3::new(-0.5, 0.3, -0.4)];
        for (k, goal) in ks.into_iter().zip(goals) {
            let nf = PrismNf::with_form(cols, rows, 0.05, k, goal, form).unwrap();
            testing::check(
                &nf,
                &lattice(18, Vec3::new(-0.64, -0.64, -0.48), Vec3::new(0.64, 0.64, 0.48)),
            );
        }
    }

    #[test]
    fn prism_nf_passes_the_nf_conformance_suite() {
        check_conformance(Form::Paper, [6.0, 8.0]);
    }

    #[test]
    fn affine_prism_nf_passes_the_nf_conformance_suite() {
        check_conformance(Form::Affine, [2.5, 4.0]);
    }

    #[test]
    fn affine_prism_refuses_k_below_the_proof_and_keeps_a_gradient_on_every_facet() {
        let (cols, rows) = (Fov::new(-0.6, 0.6).unwrap(), Fov::new(-0.45, 0.45).unwrap());
        let goal = Vec3::new(-0.1, 0.1, 0.0);
        let e = PrismNf::with_form(cols, rows, 0.05, 2.4, goal, Form::Affine).unwrap_err();
        assert!(
            matches!(e, Error::AffineExponentTooSmall { factors: 5, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("2.5"), "{e}");
        let affine = PrismNf::with_form(cols, rows, 0.05, 2.5, goal, Form::Affine).unwrap();
        let paper = PrismNf::new(cols, rows, 0.05, 5.0, goal).unwrap();
        // A point on each facet: value 1; the affine gradient is O(1) there,
        // the paper's vanishes on the four facets with ρ = 0.
        for (y, squared) in [
            (Vec3::new(-0.6, 0.2, 0.1), true),
            (Vec3::new(0.0, 0.05, 0.1), false),
            (Vec3::new(-0.2, 0.6, 0.1), true),
            (Vec3::new(-0.2, 0.2, -0.45), true),
            (Vec3::new(-0.2, 0.2, 0.45), true),
        ] {
            let (v, g) = affine.value_and_gradient(&y).unwrap();
            assert!((v - 1.0).abs() < 1e-15 && g.norm() > 0.1, "affine {v} {g} at {y}");
            let (v, g) = paper.value_and_gradient(&y).unwrap();
            assert!((v - 1.0).abs() < 1e-15, "{v}");
            assert_eq!(g.norm() < Real::MIN_POSITIVE, squared, "paper {g} at {y}");
        }
    }
}
