//! Chain navigation function on the safe image set (Prop. 2.1, eq. 2.16–2.17).
//!
//! ```text
//! domain  I = {y ∈ ℝⁿ : y_{i+1} − y_i ≥ ρ_i, i = 0..n},  y_0 = lower, y_{n+1} = upper
//! γ(y)  = ‖y − y*‖²
//! g_i   = (y_{i+1} − y_i)² − ρ_i²  = s_i (s_i + 2ρ_i),   s_i = y_{i+1} − y_i − ρ_i
//! β(y)  = Π_{i=0..n} g_i
//! φ̄     = γ^k / β,       φ̃ = (φ̄ / (1 + φ̄))^{1/k} = γ / (γ^k + β)^{1/k}
//! ∇φ̃    = (γ^k + β)^{−1−1/k} (β ∇γ − (γ/k) ∇β)          valid for k > (2n + 3)/2
//! ```
//!
//! # The affine-factor form ([`Form::Affine`], issue 11 §5)
//! [`ChainNf::with_form`] with [`Form::Affine`] takes `g_i = s_i`, the slack
//! itself: `β = Π_{i=0..n} s_i`, m = n + 1 positive affine factors, and the
//! same `φ̃ = γ / (γ^k + β)^{1/k}`. On the facets where the paper's ρ_i = 0
//! its factor is `s_i²`, so `∇φ̃ = 0` there (a plateau); the affine factor
//! keeps `∇φ̃ = −∇β/(kγᵏ) ≠ 0` on every facet. The convex-over-concave proof
//! below, with m = n + 1, gives the goal as the only critical point for
//! k ≥ (n + 1)/2, which [`ChainNf::with_form`] requires (Case 1: k ≥ 1.5).
//!
//! Case 1 (parallel rig, eq. 2.17) is n = 2 with `lower = y_min`,
//! `upper = y_max`, `ρ = (0, ρ, 0)`: `β = (y1 − y_min)² ((y2 − y1)² − ρ²) (y_max − y2)²`.
//!
//! # Numerics
//! The Rimon–Koditschek form `γ / (γ^k + β)^{1/k}` is used instead of
//! `(φ̄/(1+φ̄))^{1/k}`: it has no 0/0 at the goal (γ = 0 gives 0) and no ∞/∞ on
//! the boundary (β = 0 gives exactly 1). The gradient multiplies `∇β`, built
//! by the product rule without dividing by any `g_i`, so it is finite on the
//! boundary too. `g_i` is evaluated as `s_i (s_i + 2ρ_i)` so that it keeps full
//! relative precision as the slack `s_i → 0`.
//!
//! # The goal is the only critical point (proven for k ≥ n + 1)
//! A convex-over-concave argument, independent of the one in the paper.
//! Each factor splits into two affine functions positive in the interior,
//! `g_i = s_i (s_i + 2ρ_i)`, so `β = Π_{j=1..m} ℓ_j` with m = 2(n + 1)
//! positive affine `ℓ_j` (for ρ_i = 0 the two are equal).
//!
//! ```text
//! φ̃ = (φ̄ / (1 + φ̄))^{1/k},  φ̄ = γᵏ/β        increasing in φ̄: the same critical points off the goal
//! ψ  = φ̄^{1/m} = γ^{k/m} / β^{1/m}           increasing in φ̄: the same again
//! β^{1/m}                                    a geometric mean of positive affine functions: concave
//! γ^{k/m} = ‖y − y*‖^{2k/m}                  convex when k ≥ m/2 = n + 1
//! ```
//!
//! If y₀ ≠ y* in the interior were critical with `t = ψ(y₀) > 0`, then
//! `∇γ^{k/m} = t ∇β^{1/m}` there, so the convex function
//! `F = γ^{k/m} − t β^{1/m}` has a zero gradient at y₀, hence its minimum
//! over the (convex) interior: `F ≥ F(y₀) = 0`, i.e. `ψ ≥ t > 0` everywhere —
//! but `ψ(y*) = 0`. So the goal is the only critical point for k ≥ n + 1;
//! the constructor's bound k > (2n + 3)/2 of Prop. 2.1 is stronger, so this
//! is **proven** for every chain NF it accepts. The affine form has m = n + 1
//! factors, so the same argument needs k ≥ (n + 1)/2, which its constructor
//! requires: **proven** for every affine chain NF it accepts too.
//!
//! # Note
//! Prop. 2.1 is printed without brackets, `Π (y_{i+1} − y_i)² − ρ_i²`; the
//! product is over the bracket `[(y_{i+1} − y_i)² − ρ_i²]`, as (2.17) shows.
//!
//! | paper | code | meaning |
//! |---|---|---|
//! | y_min, y_max | `lower`, `upper` | the chain's end values y_0, y_{n+1} |
//! | ρ_i | `collars[i]` | minimum gap between y_i and y_{i+1} |
//! | y* | `goal` | goal image |
//! | k | `k` | exponent, k > (2n + 3)/2 |

use crate::error::{self, Error};
use crate::math::{all_finite_values, MatN, Real, VecN};
use crate::nav::{check_finite, finish_hessian, power, Form, NavigationFunction};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The largest chain dimension supported (the work arrays live on the stack).
pub const CHAIN_MAX: usize = 15;

/// The chain NF of Prop. 2.1 on `{y_{i+1} − y_i ≥ ρ_i}` in ℝᴺ.
///
/// Constraint `i` (0..=N) of [`Error::OutsideDomain`] is `y_{i+1} − y_i ≥ ρ_i`.
///
/// # Example
/// Case 1 (eq. 2.17):
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{ChainNf, NavigationFunction, Vec2};
/// let nf = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
/// assert_eq!(nf.value(&Vec2::new(-0.1, 0.15))?, 0.0);
/// let v = nf.value(&Vec2::new(0.1, 0.35))?;
/// assert!(v > 0.0 && v < 1.0);
/// assert_relative_eq!(nf.value(&Vec2::new(-0.5, 0.3))?, 1.0); // on y1 = y_min
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainNf<const N: usize> {
    lower: Real,
    upper: Real,
    /// ρ_0..ρ_N; only the first N + 1 entries are used.
    collars: [Real; CHAIN_MAX + 1],
    k: Real,
    /// The forms of `γᵏ` and `S^{1/k}` for this k.
    exponent: power::Exponent,
    goal: VecN<N>,
    form: Form,
}

impl<const N: usize> ChainNf<N> {
    /// The chain NF with end values `lower`, `upper`, collars `ρ_0..ρ_N`
    /// (`N + 1` numbers, each ≥ 0), exponent `k > (2N + 3)/2` and goal `y*`
    /// strictly inside the domain.
    ///
    /// # Errors
    /// [`Error::WrongDimension`] (collar count, or N outside 1..=[`CHAIN_MAX`]),
    /// [`Error::EmptyRange`] for `lower ≥ upper` or collars that leave no room,
    /// [`Error::NotPositive`] for a negative collar, [`Error::ExponentTooSmall`],
    /// [`Error::GoalNotInside`], [`Error::NonFinite`].
    pub fn new(lower: Real, upper: Real, collars: &[Real], k: Real, goal: VecN<N>) -> Result<Self, Error> {
        Self::with_form(lower, upper, collars, k, goal, Form::Paper)
    }

    /// The chain NF in the given [`Form`]: [`Form::Paper`] is
    /// [`ChainNf::new`] (k > (2N + 3)/2); [`Form::Affine`] takes
    /// `β = Π s_i` and needs k ≥ (N + 1)/2 (module doc: the proof).
    ///
    /// # Errors
    /// As [`ChainNf::new`]; [`Error::AffineExponentTooSmall`] for the affine
    /// form's k below (N + 1)/2.
    pub fn with_form(
        lower: Real,
        upper: Real,
        collars: &[Real],
        k: Real,
        goal: VecN<N>,
        form: Form,
    ) -> Result<Self, Error> {
        if N == 0 || N > CHAIN_MAX {
            return Err(Error::WrongDimension {
                given: N,
                expected: CHAIN_MAX,
            });
        }
        if collars.len() != N + 1 {
            return Err(Error::WrongDimension {
                given: collars.len(),
                expected: N + 1,
            });
        }
        error::range("[lower, upper]", lower, upper)?;
        let mut stored = [0.0; CHAIN_MAX + 1];
        for (slot, &rho) in stored.iter_mut().zip(collars) {
            error::finite("collar", rho)?;
            if rho < 0.0 {
                return Err(Error::NotPositive {
                    name: "collar",
                    value: rho,
                });
            }
            *slot = rho;
        }
        let total: Real = collars.iter().sum();
        if total >= upper - lower {
            return Err(Error::EmptyRange {
                name: "[lower + Σ collars, upper]",
                lower: lower + total,
                upper,
            });
        }
        error::finite("k", k)?;
        match form {
            Form::Paper => {
                let min = (2.0 * N as Real + 3.0) / 2.0;
                if k <= min {
                    return Err(Error::ExponentTooSmall { k, min });
                }
            }
            Form::Affine => {
                if k < Form::affine_min_k(N + 1) {
                    return Err(Error::AffineExponentTooSmall { k, factors: N + 1 });
                }
            }
        }
        check_finite(&goal)?;
        let nf = Self {
            lower,
            upper,
            collars: stored,
            k,
            exponent: power::Exponent::new(k),
            goal,
            form,
        };
        let (i, s) = nf.min_slack(&goal);
        if s <= 0.0 {
            return Err(Error::GoalNotInside {
                constraint: i,
                slack: s,
            });
        }
        Ok(nf)
    }

    /// Constraint `i` of the chain with these ends and collars in words
    /// ([`NavigationFunction::write_constraint`]), also before the NF is
    /// built, e.g. for a constructor's [`Error::GoalNotInside`].
    ///
    /// # Errors
    /// The writer's.
    pub fn write_constraint_for(
        lower: Real,
        upper: Real,
        collars: &[Real],
        i: usize,
        out: &mut dyn core::fmt::Write,
    ) -> core::fmt::Result {
        let rho = collars.get(i).copied().unwrap_or(0.0);
        match i {
            _ if i > N => write!(out, "constraint {i}"),
            0 if rho == 0.0 => write!(out, "y1 ≥ {lower} (the lower limit)"),
            0 => write!(out, "y1 − {lower} ≥ {rho} (the lower limit's collar)"),
            _ if i == N && rho == 0.0 => write!(out, "y{N} ≤ {upper} (the upper limit)"),
            _ if i == N => write!(out, "{upper} − y{N} ≥ {rho} (the upper limit's collar)"),
            _ => write!(out, "y{} − y{i} ≥ {rho} (the collar)", i + 1),
        }
    }

    /// The end values `(y_0, y_{N+1})`.
    pub fn ends(&self) -> (Real, Real) {
        (self.lower, self.upper)
    }

    /// The collars ρ_0..ρ_N.
    pub fn collars(&self) -> &[Real] {
        &self.collars[..=N]
    }

    /// The exponent k.
    pub fn k(&self) -> Real {
        self.k
    }

    /// The form of β.
    pub fn form(&self) -> Form {
        self.form
    }

    /// `γ^k` (cheap forms for whole and half-whole k: [`power`]).
    #[inline(always)]
    fn gamma_pow_k(&self, gamma: Real) -> Real {
        self.exponent.pow(gamma)
    }

    /// `φ̃` and `∇φ̃` for n = 2, written out.
    #[inline(always)]
    fn value_and_gradient_2(&self, a: Real, b: Real) -> Result<(Real, Real, Real), Error> {
        let [r0, r1, r2] = [self.collars[0], self.collars[1], self.collars[2]];
        let slacks = [a - self.lower - r0, b - a - r1, self.upper - b - r2];
        if !all_finite_values([a, b]) {
            return Err(Error::NonFinite {
                name: "y",
                value: if a.is_finite() { b } else { a },
            });
        }
        // The test first, branch-free; which constraint, only when one fails.
        if (slacks[0] < 0.0) | (slacks[1] < 0.0) | (slacks[2] < 0.0) {
            return Err(Self::outside(&slacks));
        }
        let (e0, e1) = (a - self.goal[0], b - self.goal[1]);
        let gamma = e0 * e0 + e1 * e1;
        if gamma == 0.0 {
            return Ok((0.0, 0.0, 0.0));
        }
        let [s0, s1, s2] = slacks;
        let form = self.form;
        let ((g0, p0), (g1, p1), (g2, p2)) = (form.factor(s0, r0), form.factor(s1, r1), form.factor(s2, r2));
        let beta = g0 * g1 * g2;
        let db_a = p0 * g1 * g2 - p1 * g0 * g2;
        let db_b = p1 * g0 * g2 - p2 * g0 * g1;
        let s = self.gamma_pow_k(gamma) + beta;
        // S^(−1/k) and 1/S, the division beside the roots rather than
        // before them on the dependency chain (power::Exponent::inv_root_and_recip).
        let (root, inv_s) = self.exponent.inv_root_and_recip(s);
        let value = (gamma * root).min(1.0);
        let c = self.exponent.over_k(gamma);
        // (w/S)·S^(−1/k) = S^(−1−1/k) w: the division's product taken
        // while the roots are still running, one multiplication after them.
        let (ga, gb) = (
            ((2.0 * e0 * beta - c * db_a) * inv_s) * root,
            ((2.0 * e1 * beta - c * db_b) * inv_s) * root,
        );
        if !all_finite_values([value, ga, gb]) {
            return Err(Error::NotRepresentable { what: "the chain NF" });
        }
        Ok((value, ga, gb))
    }

    /// The error for slacks of which at least one is negative: the most
    /// violated constraint.
    #[cold]
    #[inline(never)]
    fn outside(slacks: &[Real]) -> Error {
        let (constraint, &slack) = slacks
            .iter()
            .enumerate()
            .filter(|(_, s)| **s < 0.0)
            .min_by(|x, y| x.1.total_cmp(y.1))
            .unwrap_or((0, &slacks[0]));
        Error::OutsideDomain { constraint, slack }
    }

    /// `y_i` of the extended chain (`y_0 = lower`, `y_{N+1} = upper`).
    fn extended(&self, y: &VecN<N>, i: usize) -> Real {
        if i == 0 {
            self.lower
        } else if i == N + 1 {
            self.upper
        } else {
            y[i - 1]
        }
    }

    /// The slack `s_i = y_{i+1} − y_i − ρ_i` of constraint i.
    pub fn slack(&self, y: &VecN<N>, i: usize) -> Real {
        self.extended(y, i + 1) - self.extended(y, i) - self.collars[i]
    }

    /// The constraint with the smallest slack, and that slack.
    fn min_slack(&self, y: &VecN<N>) -> (usize, Real) {
        (0..=N)
            .map(|i| (i, self.slack(y, i)))
            .fold((0, Real::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
    }

    /// What the gradient and the Hessian start from at `y`, once it is
    /// checked inside the domain: `e = y − y*`, `γ = ‖e‖²`, the factors
    /// and β.
    #[inline(always)]
    fn at(&self, y: &VecN<N>) -> Result<(VecN<N>, Real, Factors, Real), Error> {
        self.check(y)?;
        let e = y - self.goal;
        let gamma = e.norm_squared();
        let f = self.factors(y);
        let beta = f.beta();
        Ok((e, gamma, f, beta))
    }

    /// The factors g_i, their slopes g_i'(s_i), and β; with `prod_except(i)` = Π_{l≠i} g_l.
    fn factors(&self, y: &VecN<N>) -> Factors {
        let mut f = Factors {
            g: [0.0; CHAIN_MAX + 1],
            slope: [0.0; CHAIN_MAX + 1],
            curvature: self.form.factor_curvature(),
            others: [0.0; CHAIN_MAX + 1],
            n: N + 1,
        };
        for i in 0..=N {
            let (g, slope) = self.form.factor(self.slack(y, i), self.collars[i]);
            f.g[i] = g;
            f.slope[i] = slope;
        }
        // others[i] = Π_{l≠i} g_l from prefix and suffix products (no division,
        // so exact where some g_l = 0 on the boundary).
        let mut prefix = 1.0;
        for i in 0..=N {
            f.others[i] = prefix;
            prefix *= f.g[i];
        }
        let mut suffix = 1.0;
        for i in (0..=N).rev() {
            f.others[i] *= suffix;
            suffix *= f.g[i];
        }
        f
    }
}

/// Work arrays of the factors `g_i` of β and their slopes `g_i'(s_i)`
/// (paper: `2 d_i`, `d_i = y_{i+1} − y_i`; affine: 1).
struct Factors {
    g: [Real; CHAIN_MAX + 1],
    slope: [Real; CHAIN_MAX + 1],
    /// `g_i''` (paper 2, affine 0).
    curvature: Real,
    /// Π_{l≠i} g_l.
    others: [Real; CHAIN_MAX + 1],
    n: usize,
}

impl Factors {
    fn beta(&self) -> Real {
        self.g[..self.n].iter().product()
    }

    /// Π_{l ∉ {i, j}} g_l (pass `i == j` to exclude one index).
    fn prod_except(&self, i: usize, j: usize) -> Real {
        (0..self.n)
            .filter(|&l| l != i && l != j)
            .map(|l| self.g[l])
            .product()
    }

    /// ∇g_i: +g_i' at y_{i+1}, −g_i' at y_i, dropping the constant ends
    /// y_0 and y_{N+1}.
    fn grad_g<const N: usize>(&self, i: usize) -> VecN<N> {
        let mut v = VecN::<N>::zeros();
        if i < N {
            v[i] += self.slope[i];
        }
        if i >= 1 {
            v[i - 1] -= self.slope[i];
        }
        v
    }

    /// ∇²g_i = g_i'' (e_{i+1} − e_i)(e_{i+1} − e_i)ᵀ.
    fn hess_g<const N: usize>(&self, i: usize) -> MatN<N> {
        let mut e = VecN::<N>::zeros();
        if i < N {
            e[i] = 1.0;
        }
        if i >= 1 {
            e[i - 1] = -1.0;
        }
        e * e.transpose() * self.curvature
    }

    fn grad_beta<const N: usize>(&self) -> VecN<N> {
        (0..self.n).fold(VecN::<N>::zeros(), |acc, i| {
            acc + self.grad_g::<N>(i) * self.prod_except(i, i)
        })
    }

    fn hess_beta<const N: usize>(&self) -> MatN<N> {
        let mut h = MatN::<N>::zeros();
        for i in 0..self.n {
            h += self.hess_g::<N>(i) * self.others[i];
            for j in 0..self.n {
                if j != i {
                    h += self.grad_g::<N>(i) * self.grad_g::<N>(j).transpose() * self.prod_except(i, j);
                }
            }
        }
        h
    }
}

impl<const N: usize> NavigationFunction<N> for ChainNf<N> {
    fn goal(&self) -> VecN<N> {
        self.goal
    }

    fn write_constraint(&self, i: usize, out: &mut dyn core::fmt::Write) -> core::fmt::Result {
        Self::write_constraint_for(self.lower, self.upper, self.collars(), i, out)
    }

    fn boundary_distance(&self, y: &VecN<N>) -> Real {
        (0..=N)
            .map(|i| {
                // Facets 0 and N involve one coordinate; the others two.
                let norm = if i == 0 || i == N {
                    1.0
                } else {
                    core::f64::consts::SQRT_2
                };
                self.slack(y, i) / norm
            })
            .fold(Real::INFINITY, Real::min)
    }

    fn check(&self, y: &VecN<N>) -> Result<(), Error> {
        check_finite(y)?;
        let (constraint, slack) = self.min_slack(y);
        if slack < 0.0 {
            return Err(Error::OutsideDomain { constraint, slack });
        }
        Ok(())
    }

    #[inline(always)]
    fn value_and_gradient(&self, y: &VecN<N>) -> Result<(Real, VecN<N>), Error> {
        if N == 2 {
            // Case 1 (eq. 2.17) in scalars: the same formulas without the
            // general chain's work arrays (about twice as fast).
            let (value, g0, g1) = self.value_and_gradient_2(y[0], y[1])?;
            let mut g = VecN::<N>::zeros();
            g[0] = g0;
            g[1] = g1;
            return Ok((value, g));
        }
        let (e, gamma, f, beta) = self.at(y)?;
        let k = self.k;
        if gamma == 0.0 {
            return Ok((0.0, VecN::<N>::zeros()));
        }
        // One power a call: S^(−1/k) = (1/S)^(1/k); then S^(−1−1/k) = S^(−1/k) · (1/S).
        let s = self.gamma_pow_k(gamma) + beta;
        let (s_root, inv_s) = self.exponent.inv_root_and_recip(s);
        let value = (gamma * s_root).min(1.0);
        let grad_gamma = e * 2.0;
        let grad = (grad_gamma * beta - f.grad_beta::<N>() * (gamma / k)) * (s_root * inv_s);
        if !value.is_finite() || !grad.iter().all(|v| v.is_finite()) {
            return Err(Error::NotRepresentable { what: "the chain NF" });
        }
        Ok((value, grad))
    }

    fn hessian(&self, y: &VecN<N>) -> Result<MatN<N>, Error> {
        let (e, gamma, f, beta) = self.at(y)?;
        let k = self.k;
        let s = self.gamma_pow_k(gamma) + beta;
        let p = -1.0 - 1.0 / k;
        let grad_gamma = e * 2.0;
        let grad_beta = f.grad_beta::<N>();
        // w = β∇γ − (γ/k)∇β,  ∇S = kγ^{k−1}∇γ + ∇β,
        // Dw = ∇γ∇βᵀ + 2β I − (1/k)∇β∇γᵀ − (γ/k)∇²β,
        // ∇²φ̃ = S^p (Dw + (p/S) w ∇Sᵀ).
        let w = grad_gamma * beta - grad_beta * (gamma / k);
        let grad_s = grad_gamma * (k * gamma.powf(k - 1.0)) + grad_beta;
        let dw = grad_gamma * grad_beta.transpose() + MatN::<N>::identity() * (2.0 * beta)
            - grad_beta * grad_gamma.transpose() / k
            - f.hess_beta::<N>() * (gamma / k);
        finish_hessian((dw + w * grad_s.transpose() * (p / s)) * s.powf(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec2;
    use crate::nav::testing;

    /// A 12³ lattice of [−1, 5/6]³ (the conformance suite skips the points
    /// outside the domain).
    fn cube_samples() -> Vec<VecN<3>> {
        (0..12 * 12 * 12)
            .map(|n| {
                let at = |m: usize| -1.0 + m as Real / 6.0;
                VecN::<3>::new(at(n / 144), at((n / 12) % 12), at(n % 12))
            })
            .collect()
    }

    fn case1() -> ChainNf<2> {
        ChainNf::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15)).unwrap()
    }

    fn grid(n: usize, lo: Real, hi: Real) -> Vec<Vec2> {
        let mut v = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                let a = lo + (hi - lo) * i as Real / n as Real;
                let b = lo + (hi - lo) * j as Real / n as Real;
                v.push(Vec2::new(a, b));
            }
        }
        v
    }

    #[test]
    fn case1_conforms() {
        testing::check(&case1(), &grid(60, -0.5, 0.5));
    }

    /// The 3-link chain of the conformance tests (y ∈ [−1, 1]³, collars
    /// 0.05, 0.1, 0.1, 0.05, goal (−0.5, 0, 0.4)) in the given form.
    fn chain3(k: Real, form: Form) -> ChainNf<3> {
        ChainNf::<3>::with_form(
            -1.0,
            1.0,
            &[0.05, 0.1, 0.1, 0.05],
            k,
            VecN::<3>::new(-0.5, 0.0, 0.4),
            form,
        )
        .unwrap()
    }

    #[test]
    fn chain3_conforms() {
        testing::check(&chain3(5.0, Form::Paper), &cube_samples());
    }

    #[test]
    fn value_is_one_on_every_boundary_piece() {
        let nf = case1();
        for y in [Vec2::new(-0.5, 0.2), Vec2::new(0.0, 0.1), Vec2::new(-0.3, 0.5)] {
            assert!((nf.value(&y).unwrap() - 1.0).abs() < 1e-15);
            assert!(nf.gradient(&y).unwrap().iter().all(|v| v.is_finite()));
        }
        // Approaching the collar from inside tends to 1.
        let near = nf.value(&Vec2::new(0.0, 0.1 + 1e-12)).unwrap();
        assert!(near > 0.999 && near <= 1.0);
    }

    #[test]
    fn invalid_parameters_are_errors() {
        let g = Vec2::new(-0.1, 0.15);
        assert!(matches!(
            ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 3.5, g),
            Err(Error::ExponentTooSmall { .. })
        ));
        assert!(matches!(
            ChainNf::<2>::new(0.5, -0.5, &[0.0, 0.1, 0.0], 4.0, g),
            Err(Error::EmptyRange { .. })
        ));
        assert!(matches!(
            ChainNf::<2>::new(-0.5, 0.5, &[0.0, -0.1, 0.0], 4.0, g),
            Err(Error::NotPositive { .. })
        ));
        assert!(matches!(
            ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1], 4.0, g),
            Err(Error::WrongDimension { .. })
        ));
        assert!(matches!(
            ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(0.1, 0.15)),
            Err(Error::GoalNotInside { constraint: 1, .. })
        ));
        assert!(matches!(
            ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], Real::NAN, g),
            Err(Error::NonFinite { .. })
        ));
        let nf = case1();
        assert!(matches!(
            nf.value(&Vec2::new(0.2, 0.25)),
            Err(Error::OutsideDomain { constraint: 1, .. })
        ));
        assert!(matches!(
            nf.value(&Vec2::new(Real::NAN, 0.25)),
            Err(Error::NonFinite { .. })
        ));
    }

    #[test]
    fn tiny_distances_stay_finite() {
        let nf = case1();
        for eps in [1e-15, 1e-100, 1e-300, 5e-324] {
            let y = Vec2::new(-0.5 + eps, 0.3);
            let (v, g) = nf.value_and_gradient(&y).unwrap();
            assert!(v.is_finite() && g.iter().all(|c| c.is_finite()));
            let y = Vec2::new(-0.1 + eps, 0.15);
            let (v, g) = nf.value_and_gradient(&y).unwrap();
            assert!(v.is_finite() && v >= 0.0 && g.iter().all(|c| c.is_finite()));
        }
    }

    fn affine(k: Real) -> ChainNf<2> {
        ChainNf::with_form(
            -0.5,
            0.5,
            &[0.0, 0.1, 0.0],
            k,
            Vec2::new(-0.1, 0.15),
            Form::Affine,
        )
        .unwrap()
    }

    #[test]
    fn affine_case1_conforms_down_to_the_proven_bound() {
        for k in [1.5, 2.0, 4.0] {
            testing::check(&affine(k), &grid(60, -0.5, 0.5));
        }
    }

    #[test]
    fn affine_chain3_conforms() {
        testing::check(&chain3(2.0, Form::Affine), &cube_samples());
    }

    #[test]
    fn affine_form_refuses_k_below_the_proof() {
        let g = Vec2::new(-0.1, 0.15);
        let e = ChainNf::<2>::with_form(-0.5, 0.5, &[0.0, 0.1, 0.0], 1.49, g, Form::Affine).unwrap_err();
        assert!(
            matches!(e, Error::AffineExponentTooSmall { factors: 3, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("m/2 = 1.5"), "{e}");
        assert!(ChainNf::<2>::with_form(-0.5, 0.5, &[0.0, 0.1, 0.0], 1.5, g, Form::Affine).is_ok());
        // The paper's form keeps Prop. 2.1's bound.
        assert!(matches!(
            ChainNf::<2>::with_form(-0.5, 0.5, &[0.0, 0.1, 0.0], 3.0, g, Form::Paper),
            Err(Error::ExponentTooSmall { .. })
        ));
        let e = ChainNf::<4>::with_form(
            -1.0,
            1.0,
            &[0.0; 5],
            2.0,
            VecN::<4>::new(-0.6, -0.2, 0.2, 0.6),
            Form::Affine,
        )
        .unwrap_err();
        assert!(
            matches!(e, Error::AffineExponentTooSmall { factors: 5, .. }),
            "{e}"
        );
    }

    /// |∇φ̃| at distance t inside the facets y1 = y_min (at y2 = 0.3) and
    /// y2 = y_max (at y1 = −0.3): the paper's squared factor makes it vanish
    /// linearly in t (a plateau), the affine one keeps it O(1).
    #[test]
    fn the_affine_form_has_no_plateau_at_the_facets() {
        let paper = case1();
        let aff = affine(4.0);
        for t in [1e-2, 1e-3, 1e-4, 1e-6] {
            for y in [Vec2::new(-0.5 + t, 0.3), Vec2::new(-0.3, 0.5 - t)] {
                let gp = paper.gradient(&y).unwrap().norm();
                let ga = aff.gradient(&y).unwrap().norm();
                println!(
                    "t = {t:e}  y = ({:.6}, {:.6})  |∇φ̃| paper {gp:.6e}  affine {ga:.6e}",
                    y[0], y[1]
                );
                assert!(gp < 60.0 * t, "paper {gp} at {t}");
                assert!(ga > 1.0, "affine {ga} at {t}");
            }
        }
        // On the facets themselves: value 1 for both, gradient 0 (paper) and
        // the finite −∇β/(kγᵏ) (affine).
        for y in [Vec2::new(-0.5, 0.3), Vec2::new(-0.3, 0.5)] {
            assert!(paper.gradient(&y).unwrap().norm() < Real::MIN_POSITIVE);
            let (v, g) = aff.value_and_gradient(&y).unwrap();
            assert!((v - 1.0).abs() < 1e-15 && g.norm() > 1.0, "{v} {g}");
        }
    }

    #[test]
    fn affine_general_chain_agrees_with_the_case1_fast_path() {
        // N = 2 takes the scalar path; the same NF as a 3-chain with one
        // coordinate frozen is not available, so check the work-array path
        // (hessian) against central differences of the fast gradient.
        let nf = affine(2.0);
        let y = Vec2::new(-0.2, 0.3);
        let h = nf.hessian(&y).unwrap();
        let step = 1e-6;
        for j in 0..2 {
            let mut yp = y;
            let mut ym = y;
            yp[j] += step;
            ym[j] -= step;
            let col = (nf.gradient(&yp).unwrap() - nf.gradient(&ym).unwrap()) / (2.0 * step);
            assert!(
                (col - h.column(j)).norm() < 1e-6 * (1.0 + h.norm()),
                "{col} vs {h}"
            );
        }
    }
}
