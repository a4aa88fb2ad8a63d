//! Box navigation function (eq. 2.21) with the per-camera rescale of §2.3.
//!
//! ```text
//! s_i   = (y_i − m_i) / w_i,   m_i = (lo_i + hi_i)/2,  w_i = hi_i − lo_i   (onto [−½, ½])
//! f_i   = (s_i − s*_i) / q_i,  q_i = sqrt(¼ − s_i²)
//! φ̄     = ½ fᵀ K f            (K symmetric positive definite)
//! φ̃     = φ̄ / (1 + φ̄)
//! f_i'  = (¼ − s_i s*_i) / q_i³  > 0, so the goal is the only critical point
//! ```
//!
//! # Numerics
//! Multiplying through by `2 q₁² q₂²` gives a form that stays finite on the
//! whole closed box (but its four corners):
//!
//! ```text
//! N   = K₁₁ e₁² q₂² + 2 K₁₂ e₁ e₂ q₁ q₂ + K₂₂ e₂² q₁²,   e = s − s*
//! D   = 2 q₁² q₂² + N
//! φ̃   = N / D
//! ∂φ̃/∂s₁ = 4 (¼ − s₁ s*₁)(K₁₁ e₁ q₂ + K₁₂ e₂ q₁) q₂³ / D²      (and 1 ↔ 2)
//! ∇_y φ̃ = ∇_s φ̃ / w   (component-wise)
//! ```
//!
//! On a side `q_i = 0` this gives `φ̃ = 1` and the finite limit of the
//! gradient. At a corner `N = D = 0`; the corners are therefore outside the
//! domain. `q_i` is evaluated as `sqrt((½ − s_i)(½ + s_i))` for precision at
//! the sides.
//!
//! The Hessian uses the direct form
//! `∇²φ̃ = (∇²φ̄)/(1+φ̄)² − 2 ∇φ̄ ∇φ̄ᵀ/(1+φ̄)³`,
//! `∇φ̄ = F' K f`, `∇²φ̄ = F' K F' + diag(f'' ∘ K f)`,
//! `f_i'' = (3 s_i (¼ − s_i s*_i) − s*_i q_i²) / q_i⁵`; it is exact inside and
//! reports [`Error::NotRepresentable`] where it overflows.
//!
//! # The affine-factor form ([`Form::Affine`], [`BoxNf::affine`])
//! In the rescaled coordinates, with the four slacks of the box as affine
//! factors:
//!
//! ```text
//! β = (½ + s₁)(½ − s₁)(½ + s₂)(½ − s₂) = q₁² q₂²      m = 4 positive affine factors
//! γ = eᵀ K e,  e = s − s*                              (K positive definite)
//! φ̃ = γ / (γᵏ + β)^{1/k}                              k ≥ 2
//! ∇_s φ̃ = S^{−1−1/k} (β ∇γ − (γ/k) ∇β),  S = γᵏ + β,  ∇γ = 2Ke,  ∇β = −2 (s₁ q₂², s₂ q₁²)
//! ```
//!
//! The convex-over-concave argument of [`Form`] (β a product of m = 4
//! positive affine factors, `γ^{k/4}` convex for k ≥ 2) **proves** the goal
//! the only critical point for k ≥ 2, which [`BoxNf::affine`] requires. It is
//! smooth up to the sides (its Hessian is bounded there, where eq. 2.21's
//! grows like t^{−1/2} when K₁₂ ≠ 0), and `∇φ̃ = −∇β/(kγᵏ) ≠ 0` on every side
//! but the corners.
//!
//! | paper | code | meaning |
//! |---|---|---|
//! | y_min, y_max | `lower[i]`, `upper[i]` | camera i's FOV limits |
//! | K | `gain` | symmetric positive definite weight |
//! | y* | `goal` | goal image (raw normalised coordinates) |

use crate::error::{self, Error};
use crate::math::{Mat2, Real, Vec2};
use crate::nav::{check_finite, finish_hessian, Form, NavigationFunction};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The NF of eq. 2.21 on the box `[lo₁, hi₁] × [lo₂, hi₂]` (less its corners).
///
/// Constraints of [`Error::OutsideDomain`]: 0 `y1 ≥ lo₁`, 1 `y1 ≤ hi₁`,
/// 2 `y2 ≥ lo₂`, 3 `y2 ≤ hi₂`; a corner reports constraint 0 or 1 with slack 0.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{BoxNf, Mat2, NavigationFunction, Vec2};
/// let nf = BoxNf::new([-0.5, -0.5], [0.5, 0.5], Mat2::identity(), Vec2::new(0.1, -0.2))?;
/// assert_eq!(nf.value(&Vec2::new(0.1, -0.2))?, 0.0);
/// assert_relative_eq!(nf.value(&Vec2::new(0.5, 0.0))?, 1.0);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxNf {
    lower: Vec2,
    upper: Vec2,
    gain: Mat2,
    goal: Vec2,
    goal_s: Vec2,
    form: Form,
    /// The affine form's exponent (unused by the paper's form).
    k: Real,
}

impl BoxNf {
    /// Constraint `i` of the box with these limits in words
    /// ([`NavigationFunction::write_constraint`]), also before the NF is
    /// built, e.g. for a constructor's [`Error::GoalNotInside`].
    ///
    /// # Errors
    /// The writer's.
    pub fn write_limit(
        lower: [Real; 2],
        upper: [Real; 2],
        i: usize,
        out: &mut dyn core::fmt::Write,
    ) -> core::fmt::Result {
        match i {
            0 => write!(out, "y1 ≥ {} (camera 1's lower limit)", lower[0]),
            1 => write!(out, "y1 ≤ {} (camera 1's upper limit)", upper[0]),
            2 => write!(out, "y2 ≥ {} (camera 2's lower limit)", lower[1]),
            3 => write!(out, "y2 ≤ {} (camera 2's upper limit)", upper[1]),
            _ => write!(out, "constraint {i}"),
        }
    }

    /// The box NF with per-camera limits, gain `K` and goal `y*` strictly inside.
    ///
    /// # Errors
    /// [`Error::EmptyRange`], [`Error::NotSymmetric`],
    /// [`Error::NotPositiveDefinite`], [`Error::GoalNotInside`],
    /// [`Error::NonFinite`].
    pub fn new(lower: [Real; 2], upper: [Real; 2], gain: Mat2, goal: Vec2) -> Result<Self, Error> {
        Self::build(lower, upper, gain, goal, Form::Paper, 0.0)
    }

    /// The affine-factor box NF (module doc) with gain `K`, exponent k ≥ 2
    /// and goal `y*` strictly inside.
    ///
    /// # Errors
    /// As [`BoxNf::new`]; [`Error::AffineExponentTooSmall`] for k < 2.
    pub fn affine(
        lower: [Real; 2],
        upper: [Real; 2],
        gain: Mat2,
        k: Real,
        goal: Vec2,
    ) -> Result<Self, Error> {
        error::finite("k", k)?;
        if k < Form::affine_min_k(4) {
            return Err(Error::AffineExponentTooSmall { k, factors: 4 });
        }
        Self::build(lower, upper, gain, goal, Form::Affine, k)
    }

    fn build(
        lower: [Real; 2],
        upper: [Real; 2],
        gain: Mat2,
        goal: Vec2,
        form: Form,
        k: Real,
    ) -> Result<Self, Error> {
        error::range("fov of camera 1", lower[0], upper[0])?;
        error::range("fov of camera 2", lower[1], upper[1])?;
        for &v in gain.iter() {
            error::finite("gain K", v)?;
        }
        let asymmetry = (gain[(0, 1)] - gain[(1, 0)]).abs();
        if asymmetry > 1e-12 * gain.norm() {
            return Err(Error::NotSymmetric {
                name: "gain K",
                asymmetry,
            });
        }
        let gain = (gain + gain.transpose()) * 0.5;
        let min_eig = gain.symmetric_eigen().eigenvalues.min();
        if min_eig <= 0.0 {
            return Err(Error::NotPositiveDefinite {
                name: "gain K",
                value: min_eig,
            });
        }
        check_finite(&goal)?;
        let mut nf = Self {
            lower: Vec2::new(lower[0], lower[1]),
            upper: Vec2::new(upper[0], upper[1]),
            gain,
            goal,
            goal_s: Vec2::zeros(),
            form,
            k,
        };
        let (constraint, slack) = nf.min_slack(&goal);
        if slack <= 0.0 {
            return Err(Error::GoalNotInside { constraint, slack });
        }
        nf.goal_s = nf.rescale(&goal);
        Ok(nf)
    }

    /// The rescaled image `s = (y − m)/w` in `[−½, ½]²` (§2.3).
    pub fn rescale(&self, y: &Vec2) -> Vec2 {
        let w = self.width();
        Vec2::new(
            (y[0] - 0.5 * (self.lower[0] + self.upper[0])) / w[0],
            (y[1] - 0.5 * (self.lower[1] + self.upper[1])) / w[1],
        )
    }

    /// The box widths `w_i = hi_i − lo_i`.
    pub fn width(&self) -> Vec2 {
        self.upper - self.lower
    }

    /// The lower limits.
    pub fn lower(&self) -> Vec2 {
        self.lower
    }

    /// The upper limits.
    pub fn upper(&self) -> Vec2 {
        self.upper
    }

    /// The gain K.
    pub fn gain(&self) -> Mat2 {
        self.gain
    }

    /// The form of the NF.
    pub fn form(&self) -> Form {
        self.form
    }

    /// The affine form's exponent k (`None` for the paper's eq. 2.21).
    pub fn k(&self) -> Option<Real> {
        match self.form {
            Form::Paper => None,
            Form::Affine => Some(self.k),
        }
    }

    /// The rescaled goal `s*`.
    pub fn goal_rescaled(&self) -> Vec2 {
        self.goal_s
    }

    /// The four slacks `[y1 − lo₁, hi₁ − y1, y2 − lo₂, hi₂ − y2]`.
    pub fn slacks(&self, y: &Vec2) -> [Real; 4] {
        [
            y[0] - self.lower[0],
            self.upper[0] - y[0],
            y[1] - self.lower[1],
            self.upper[1] - y[1],
        ]
    }

    fn min_slack(&self, y: &Vec2) -> (usize, Real) {
        self.slacks(y)
            .into_iter()
            .enumerate()
            .fold((0, Real::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
    }

    /// `∇_s φ̃` in the rescaled coordinates, with the value.
    pub fn value_and_gradient_rescaled(&self, y: &Vec2) -> Result<(Real, Vec2), Error> {
        self.check(y)?;
        if self.form == Form::Affine {
            return self.affine_terms(y).map(|t| (t.value, t.grad));
        }
        let s = self.rescale(y);
        let e = s - self.goal_s;
        let q = Vec2::new(
            ((0.5 - s[0]) * (0.5 + s[0])).max(0.0).sqrt(),
            ((0.5 - s[1]) * (0.5 + s[1])).max(0.0).sqrt(),
        );
        let k = &self.gain;
        let n = k[(0, 0)] * e[0] * e[0] * q[1] * q[1]
            + 2.0 * k[(0, 1)] * e[0] * e[1] * q[0] * q[1]
            + k[(1, 1)] * e[1] * e[1] * q[0] * q[0];
        let d = 2.0 * q[0] * q[0] * q[1] * q[1] + n;
        if d <= 0.0 {
            // Only at a corner of the box (q₁ = q₂ = 0).
            return Err(Error::OutsideDomain {
                constraint: 0,
                slack: 0.0,
            });
        }
        let value = (n / d).clamp(0.0, 1.0);
        let d2 = d * d;
        let g1 = 4.0
            * (0.25 - s[0] * self.goal_s[0])
            * (k[(0, 0)] * e[0] * q[1] + k[(0, 1)] * e[1] * q[0])
            * q[1].powi(3)
            / d2;
        let g2 = 4.0
            * (0.25 - s[1] * self.goal_s[1])
            * (k[(1, 1)] * e[1] * q[0] + k[(0, 1)] * e[0] * q[1])
            * q[0].powi(3)
            / d2;
        let grad = Vec2::new(g1, g2);
        if !value.is_finite() || !grad.iter().all(|v| v.is_finite()) {
            return Err(Error::NotRepresentable { what: "the box NF" });
        }
        Ok((value, grad))
    }

    /// `∇²_s φ̃` in the rescaled coordinates.
    pub fn hessian_rescaled(&self, y: &Vec2) -> Result<Mat2, Error> {
        self.check(y)?;
        if self.form == Form::Affine {
            return self.affine_hessian(y);
        }
        let s = self.rescale(y);
        let ss = self.goal_s;
        let q2 = Vec2::new((0.5 - s[0]) * (0.5 + s[0]), (0.5 - s[1]) * (0.5 + s[1]));
        if q2.min() <= 0.0 {
            return Err(Error::NotRepresentable {
                what: "the box NF Hessian on the boundary",
            });
        }
        let q = q2.map(|v| v.sqrt());
        let f = Vec2::new((s[0] - ss[0]) / q[0], (s[1] - ss[1]) / q[1]);
        let fp = Vec2::new(
            (0.25 - s[0] * ss[0]) / (q2[0] * q[0]),
            (0.25 - s[1] * ss[1]) / (q2[1] * q[1]),
        );
        let fpp = Vec2::new(
            (3.0 * s[0] * (0.25 - s[0] * ss[0]) - ss[0] * q2[0]) / (q2[0] * q2[0] * q[0]),
            (3.0 * s[1] * (0.25 - s[1] * ss[1]) - ss[1] * q2[1]) / (q2[1] * q2[1] * q[1]),
        );
        let kf = self.gain * f;
        let phibar = 0.5 * f.dot(&kf);
        let fp_m = Mat2::from_diagonal(&fp);
        let grad_bar = fp_m * kf;
        let hess_bar = fp_m * self.gain * fp_m + Mat2::from_diagonal(&fpp.component_mul(&kf));
        let one = 1.0 + phibar;
        finish_hessian(hess_bar / (one * one) - grad_bar * grad_bar.transpose() * (2.0 / (one * one * one)))
    }
}

/// The affine form's pieces at one point (rescaled coordinates).
struct AffineTerms {
    value: Real,
    grad: Vec2,
    gamma: Real,
    grad_gamma: Vec2,
    beta: Real,
    grad_beta: Vec2,
    s: Vec2,
    q2: Vec2,
}

impl BoxNf {
    /// φ̃ and ∇_s φ̃ of the affine form, with γ, β and their gradients.
    fn affine_terms(&self, y: &Vec2) -> Result<AffineTerms, Error> {
        let s = self.rescale(y);
        let e = s - self.goal_s;
        let q2 = Vec2::new(
            ((0.5 - s[0]) * (0.5 + s[0])).max(0.0),
            ((0.5 - s[1]) * (0.5 + s[1])).max(0.0),
        );
        let ke = self.gain * e;
        let gamma = e.dot(&ke);
        let beta = q2[0] * q2[1];
        let grad_gamma = ke * 2.0;
        let grad_beta = Vec2::new(-2.0 * s[0] * q2[1], -2.0 * s[1] * q2[0]);
        let (value, grad) = if gamma == 0.0 {
            (0.0, Vec2::zeros())
        } else {
            let sum = gamma.powf(self.k) + beta;
            let root = sum.powf(-1.0 / self.k);
            (
                (gamma * root).min(1.0),
                (grad_gamma * beta - grad_beta * (gamma / self.k)) * (root / sum),
            )
        };
        if !value.is_finite() || !grad.iter().all(|v| v.is_finite()) {
            return Err(Error::NotRepresentable { what: "the box NF" });
        }
        Ok(AffineTerms {
            value,
            grad,
            gamma,
            grad_gamma,
            beta,
            grad_beta,
            s,
            q2,
        })
    }

    /// `∇²_s φ̃` of the affine form: with `w = β∇γ − (γ/k)∇β`,
    /// `∇S = kγ^{k−1}∇γ + ∇β`, `Dw = ∇γ∇βᵀ + β∇²γ − (1/k)∇β∇γᵀ − (γ/k)∇²β`,
    /// `∇²φ̃ = S^p (Dw + (p/S) w ∇Sᵀ)`, `p = −1 − 1/k`; `∇²γ = 2K`,
    /// `∇²β = [[−2q₂², 4s₁s₂], [4s₁s₂, −2q₁²]]`.
    fn affine_hessian(&self, y: &Vec2) -> Result<Mat2, Error> {
        let t = self.affine_terms(y)?;
        let k = self.k;
        let sum = t.gamma.powf(k) + t.beta;
        let p = -1.0 - 1.0 / k;
        let w = t.grad_gamma * t.beta - t.grad_beta * (t.gamma / k);
        let grad_sum = t.grad_gamma * (k * t.gamma.powf(k - 1.0)) + t.grad_beta;
        let cross = 4.0 * t.s[0] * t.s[1];
        let hess_beta = Mat2::new(-2.0 * t.q2[1], cross, cross, -2.0 * t.q2[0]);
        let dw = t.grad_gamma * t.grad_beta.transpose() + self.gain * (2.0 * t.beta)
            - t.grad_beta * t.grad_gamma.transpose() / k
            - hess_beta * (t.gamma / k);
        finish_hessian((dw + w * grad_sum.transpose() * (p / sum)) * sum.powf(p))
    }
}

impl NavigationFunction<2> for BoxNf {
    fn write_constraint(&self, i: usize, out: &mut dyn core::fmt::Write) -> core::fmt::Result {
        Self::write_limit(self.lower.into(), self.upper.into(), i, out)
    }

    fn goal(&self) -> Vec2 {
        self.goal
    }

    fn boundary_distance(&self, y: &Vec2) -> Real {
        self.min_slack(y).1
    }

    fn check(&self, y: &Vec2) -> Result<(), Error> {
        check_finite(y)?;
        let (constraint, slack) = self.min_slack(y);
        if slack < 0.0 {
            return Err(Error::OutsideDomain { constraint, slack });
        }
        let sl = self.slacks(y);
        if sl[0].min(sl[1]) == 0.0 && sl[2].min(sl[3]) == 0.0 {
            // A corner of the box, where eq. 2.21 has no limit.
            return Err(Error::OutsideDomain {
                constraint,
                slack: 0.0,
            });
        }
        Ok(())
    }

    fn value_and_gradient(&self, y: &Vec2) -> Result<(Real, Vec2), Error> {
        let (v, g) = self.value_and_gradient_rescaled(y)?;
        Ok((v, g.component_div(&self.width())))
    }

    fn hessian(&self, y: &Vec2) -> Result<Mat2, Error> {
        let h = self.hessian_rescaled(y)?;
        let inv_w = Mat2::from_diagonal(&self.width().map(|w| 1.0 / w));
        finish_hessian(inv_w * h * inv_w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nav::testing;

    fn grid(n: usize, lo: Vec2, hi: Vec2) -> Vec<Vec2> {
        let mut v = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                v.push(Vec2::new(
                    lo[0] + (hi[0] - lo[0]) * i as Real / n as Real,
                    lo[1] + (hi[1] - lo[1]) * j as Real / n as Real,
                ));
            }
        }
        v
    }

    #[test]
    fn box_conforms_identity_and_coupled_gain() {
        let nf = BoxNf::new([-0.5, -0.5], [0.5, 0.5], Mat2::identity(), Vec2::new(0.1, -0.2)).unwrap();
        testing::check(&nf, &grid(50, Vec2::new(-0.5, -0.5), Vec2::new(0.5, 0.5)));
        let k = Mat2::new(2.0, 0.7, 0.7, 1.0);
        let nf = BoxNf::new([-0.6, -0.3], [0.4, 0.5], k, Vec2::new(0.2, 0.3)).unwrap();
        testing::check(&nf, &grid(50, Vec2::new(-0.6, -0.3), Vec2::new(0.4, 0.5)));
    }

    /// A point on each side of the box `[-0.5, 0.5]²`.
    const ON_THE_SIDES: [Vec2; 4] = [
        Vec2::new(0.5, 0.0),
        Vec2::new(-0.5, 0.3),
        Vec2::new(0.2, 0.5),
        Vec2::new(0.0, -0.5),
    ];

    #[test]
    fn sides_have_value_one_and_finite_gradient() {
        let nf = BoxNf::new([-0.5, -0.5], [0.5, 0.5], Mat2::identity(), Vec2::new(0.1, -0.2)).unwrap();
        for y in ON_THE_SIDES {
            let (v, g) = nf.value_and_gradient(&y).unwrap();
            assert!((v - 1.0).abs() < 1e-15, "{v}");
            assert!(g.iter().all(|c| c.is_finite()) && g.norm() > 0.0);
        }
        assert!(nf.value(&Vec2::new(0.5, 0.5)).is_err());
        for eps in [1e-15, 1e-150, 1e-300, 5e-324] {
            let (v, g) = nf
                .value_and_gradient(&Vec2::new(0.5 - eps, 0.5 - eps))
                .unwrap_or((1.0, Vec2::zeros()));
            assert!(v.is_finite() && g.iter().all(|c| c.is_finite()));
        }
    }

    #[test]
    fn invalid_gains_are_errors() {
        let g = Vec2::new(0.0, 0.0);
        assert!(matches!(
            BoxNf::new([-0.5, -0.5], [0.5, 0.5], Mat2::new(1.0, 0.5, 0.0, 1.0), g),
            Err(Error::NotSymmetric { .. })
        ));
        assert!(matches!(
            BoxNf::new([-0.5, -0.5], [0.5, 0.5], Mat2::new(1.0, 2.0, 2.0, 1.0), g),
            Err(Error::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            BoxNf::new([-0.5, -0.5], [0.5, 0.5], Mat2::identity(), Vec2::new(0.5, 0.0)),
            Err(Error::GoalNotInside { constraint: 1, .. })
        ));
        assert!(matches!(
            BoxNf::new([0.5, -0.5], [0.5, 0.5], Mat2::identity(), g),
            Err(Error::EmptyRange { .. })
        ));
    }

    #[test]
    fn affine_box_conforms_identity_and_coupled_gain() {
        for k in [2.0, 4.0] {
            let nf = BoxNf::affine(
                [-0.5, -0.5],
                [0.5, 0.5],
                Mat2::identity(),
                k,
                Vec2::new(0.1, -0.2),
            )
            .unwrap();
            testing::check(&nf, &grid(50, Vec2::new(-0.5, -0.5), Vec2::new(0.5, 0.5)));
            let g = Mat2::new(2.0, 0.7, 0.7, 1.0);
            let nf = BoxNf::affine([-0.6, -0.3], [0.4, 0.5], g, k, Vec2::new(0.2, 0.3)).unwrap();
            testing::check(&nf, &grid(50, Vec2::new(-0.6, -0.3), Vec2::new(0.4, 0.5)));
        }
    }

    #[test]
    fn affine_box_refuses_k_below_2_and_is_regular_on_the_sides() {
        let g = Vec2::new(0.1, -0.2);
        let e = BoxNf::affine([-0.5, -0.5], [0.5, 0.5], Mat2::identity(), 1.9, g).unwrap_err();
        assert!(
            matches!(e, Error::AffineExponentTooSmall { factors: 4, .. }),
            "{e}"
        );
        let k = Mat2::new(2.0, 0.7, 0.7, 1.0);
        let aff = BoxNf::affine([-0.5, -0.5], [0.5, 0.5], k, 2.0, g).unwrap();
        let paper = BoxNf::new([-0.5, -0.5], [0.5, 0.5], k, g).unwrap();
        for y in ON_THE_SIDES {
            let (v, grad) = aff.value_and_gradient(&y).unwrap();
            assert!((v - 1.0).abs() < 1e-15 && grad.norm() > 0.1, "{v} {grad}");
        }
        // Approaching a side with K₁₂ ≠ 0: the paper's Hessian grows like
        // t^{−1/2}, the affine one stays bounded.
        let (ha, hp): (Vec<Real>, Vec<Real>) = [1e-4, 1e-6, 1e-8]
            .iter()
            .map(|t| {
                let y = Vec2::new(0.5 - t, 0.2);
                (aff.hessian(&y).unwrap().norm(), paper.hessian(&y).unwrap().norm())
            })
            .unzip();
        assert!(hp[2] > 50.0 * hp[0], "paper {hp:?}");
        assert!(
            ha[2] < 1.01 * ha[0] + 1e-9 && ha[2] > 0.99 * ha[0] - 1e-9,
            "affine {ha:?}"
        );
    }
}
