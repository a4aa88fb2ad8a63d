//! Polynomials of the hold time: what a facet of two depths
//! ([`super::MixedFacet`]) becomes along a held motion, and exact tests of
//! their sign.
//!
//! ```text
//! facet of two depths   n₁(x)/d₁(x) + n₂(x)/d₂(x) ≥ 0,  d₁, d₂ > 0   ⇔   Q(x) = n₁ d₂ + n₂ d₁ ≥ 0
//! kinematic hold        x(σ) = x̂ + σ w: n_i, d_i affine in σ, Q a quadratic in σ
//! point-mass hold       x(s) = x̂ + v s + ½ a s²: n_i, d_i quadratics in s, Q a quartic in s
//! ```
//!
//! *Quadratic* ([`first_drop`]): the largest σ̄ with `Q(σ) ≥ min(0, Q(0))`
//! on `[0, σ̄]`, by the quadratic formula (the smaller positive root).
//!
//! *Quartic* ([`least_bound`]): a lower bound of `p` over `[0, h]` from its
//! Bernstein coefficients. On `[0, 1]`, `p(t) = Σ b_i B_i(t)` with
//! `B_i(t) = C(4, i) tⁱ (1 − t)⁴⁻ⁱ ≥ 0` and `Σ B_i = 1`, so
//! `min_i b_i ≤ p(t) ≤ max_i b_i` (a convex combination), and `b₀ = p(0)`,
//! `b₄ = p(1)`. The interval is halved (de Casteljau's algorithm gives each
//! half's coefficients exactly, up to rounding) until every piece's least
//! coefficient is at or above the target (then `p ≥ target` on `[0, h]`:
//! **proven**), or a piece's end value is below it (then `p` is below the
//! target there: the exact answer is no), or [`MAX_HALVINGS`] halvings are
//! spent (then the answer is no, a conservative refusal). Never sampling: an
//! accepted hold is proven to keep the facet, up to floating-point rounding
//! of the coefficients (relative 1e-15 of their size).

use crate::math::Real;
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The deepest halving of [`least_bound`] (at most 2¹⁰ pieces; a piece
/// stops being halved as soon as it is decided).
pub(crate) const MAX_HALVINGS: usize = 10;

/// `(a₀ + a₁ σ)(b₀ + b₁ σ)`.
pub(crate) fn times_lines(a: [Real; 2], b: [Real; 2]) -> [Real; 3] {
    [a[0] * b[0], a[0] * b[1] + a[1] * b[0], a[1] * b[1]]
}

/// The product of two quadratics (coefficients from the constant up).
pub(crate) fn times_quadratics(a: [Real; 3], b: [Real; 3]) -> [Real; 5] {
    let mut out = [0.0; 5];
    for (i, ai) in a.iter().enumerate() {
        for (j, bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
    out
}

/// The largest `σ̄ ≥ 0` with `q₀ + q₁ σ + q₂ σ² ≥ min(0, q₀)` for every σ in
/// `[0, σ̄]` (+∞ when it holds for every σ ≥ 0):
///
/// ```text
/// p(σ) = q(σ) − min(0, q₀),  p(0) = max(q₀, 0) ≥ 0
/// p(0) > 0:  σ̄ = the least positive root of p (none: +∞)
/// p(0) = 0:  p = σ (q₁ + q₂ σ):  q₁ < 0 → 0;  q₁ > 0 → −q₁/q₂ if q₂ < 0, else +∞;  q₁ = 0 → 0 if q₂ < 0, else +∞
/// ```
pub(crate) fn first_drop(q: [Real; 3]) -> Real {
    let p0 = q[0].max(0.0);
    let (b, a) = (q[1], q[2]);
    if !(p0.is_finite() && a.is_finite() && b.is_finite()) {
        return 0.0;
    }
    if p0 == 0.0 {
        return if b < 0.0 {
            0.0
        } else if b > 0.0 {
            if a < 0.0 {
                -b / a
            } else {
                Real::INFINITY
            }
        } else if a < 0.0 {
            0.0
        } else {
            Real::INFINITY
        };
    }
    if a == 0.0 {
        return if b < 0.0 { p0 / -b } else { Real::INFINITY };
    }
    let disc = b * b - 4.0 * a * p0;
    if disc < 0.0 {
        // No real root: p keeps the sign of p(0) > 0.
        return Real::INFINITY;
    }
    // The stable pair of roots: r₁ = q/a, r₂ = p₀/q with q = −(b + sign(b)√disc)/2.
    let half = -0.5 * (b + if b >= 0.0 { disc.sqrt() } else { -disc.sqrt() });
    let mut least = Real::INFINITY;
    for r in [half / a, if half != 0.0 { p0 / half } else { Real::NAN }] {
        if r > 0.0 {
            least = least.min(r);
        }
    }
    least
}

/// The Bernstein coefficients on `[0, 1]` of `Σ c_k tᵏ` (degree 4).
fn bernstein(c: [Real; 5]) -> [Real; 5] {
    // b_i = Σ_{k ≤ i} C(i, k) / C(4, k) c_k.
    const BINOMIAL: [[Real; 5]; 5] = [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 2.0, 1.0, 0.0, 0.0],
        [1.0, 3.0, 3.0, 1.0, 0.0],
        [1.0, 4.0, 6.0, 4.0, 1.0],
    ];
    core::array::from_fn(|i| (0..=i).map(|k| BINOMIAL[i][k] / BINOMIAL[4][k] * c[k]).sum())
}

/// The two halves' Bernstein coefficients (de Casteljau at t = ½).
fn halves(b: [Real; 5]) -> ([Real; 5], [Real; 5]) {
    let mut row = b;
    let mut left = [0.0; 5];
    let mut right = [0.0; 5];
    for level in 0..5 {
        left[level] = row[0];
        right[4 - level] = row[4 - level];
        for i in 0..4 - level {
            row[i] = 0.5 * (row[i] + row[i + 1]);
        }
    }
    (left, right)
}

/// A lower bound of `p(s) = Σ p_k sᵏ` over `[0, h]` (module doc), refined
/// only as far as needed to tell whether `p ≥ target` there: a result at or
/// above `target` proves `p ≥ target` on `[0, h]`; a result below it is
/// either a value of `p` below the target or a bound that [`MAX_HALVINGS`]
/// halvings could not lift above it.
pub(crate) fn least_bound(p: [Real; 5], h: Real, target: Real) -> Real {
    let mut scaled = p;
    let mut power = 1.0;
    for c in scaled.iter_mut() {
        *c *= power;
        power *= h;
    }
    if !scaled.iter().all(|c| c.is_finite()) {
        return Real::NEG_INFINITY;
    }
    let mut stack = [([0.0; 5], 0usize); MAX_HALVINGS + 2];
    stack[0] = (bernstein(scaled), 0);
    let mut top = 1;
    let mut least = Real::INFINITY;
    while top > 0 {
        top -= 1;
        let (b, depth) = stack[top];
        let lowest = b.iter().copied().fold(Real::INFINITY, Real::min);
        if lowest >= target {
            least = least.min(lowest);
            continue;
        }
        let ends = b[0].min(b[4]);
        if ends < target {
            return ends;
        }
        if depth == MAX_HALVINGS {
            return lowest;
        }
        let (left, right) = halves(b);
        stack[top] = (right, depth + 1);
        stack[top + 1] = (left, depth + 1);
        top += 2;
    }
    least
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(c: &[Real], s: Real) -> Real {
        c.iter().rev().fold(0.0, |acc, k| acc * s + k)
    }

    #[test]
    fn first_drop_is_the_first_crossing() {
        for q in [
            [1.0, -3.0, 2.0],
            [1.0, -1.0, 0.0],
            [0.5, 1.0, -4.0],
            [0.0, 2.0, -1.0],
            [-0.2, 1.0, -1.0],
            [-0.2, -1.0, 0.0],
            [1.0, 1.0, 1.0],
            [2.0, -1.0, 0.3],
        ] {
            let bar = first_drop(q);
            let floor = q[0].min(0.0);
            // Dense look (a test, not the method): nothing below the floor before σ̄, something just after.
            let end = if bar.is_finite() { bar } else { 10.0 };
            for k in 0..=10_000 {
                let s = end * k as Real / 10_000.0;
                assert!(eval(&q, s) >= floor - 1e-12, "{q:?}: {s} before {bar}");
            }
            if bar.is_finite() {
                assert!(
                    eval(&q, bar * (1.0 + 1e-6) + 1e-9) < floor,
                    "{q:?}: {bar} is not a crossing"
                );
            }
        }
    }

    #[test]
    fn bernstein_bounds_the_quartic() {
        let p = [0.3, -2.0, 5.0, -3.0, 0.4];
        let b = bernstein(p);
        assert!((b[0] - eval(&p, 0.0)).abs() < 1e-15 && (b[4] - eval(&p, 1.0)).abs() < 1e-14);
        let (l, r) = halves(b);
        assert!((l[4] - eval(&p, 0.5)).abs() < 1e-14 && (r[0] - eval(&p, 0.5)).abs() < 1e-14);
        let mut least = Real::INFINITY;
        for k in 0..=100_000 {
            least = least.min(eval(&p, 2.0 * k as Real / 100_000.0));
        }
        // Asked for a target just under the minimum, the bound proves it; just over, it refuses.
        assert!(least_bound(p, 2.0, least - 1e-3) >= least - 1e-3);
        assert!(least_bound(p, 2.0, least + 1e-3) < least + 1e-3);
        assert!(least_bound(p, 2.0, Real::NEG_INFINITY) <= least + 1e-12);
    }
}
