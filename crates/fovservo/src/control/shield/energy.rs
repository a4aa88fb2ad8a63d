//! A rigorous upper bound of the energy `E = α ψ(φ) + ½ m |ẋ|²` over a held
//! force, for every start in the measurement's error box.
//!
//! ```text
//! hold        x_j(s) = x̂_j + v s + ½ a s²,   s ∈ [s₀, s₁] ⊂ [0, h],  j over the error-box corners
//! image       y_i(s) = N_i(s) / D_i(s),  N_i, D_i quadratics in s, D_i > 0 (checked first)
//! range       y_i(s) is extreme at s₀, s₁ or a root of N_i' D_i − N_i D_i' = A s² + B s + C
//!             A = n₂d₁ − n₁d₂,  B = 2(n₂d₀ − n₀d₂),  C = n₁d₀ − n₀d₁   (the s³ terms cancel)
//! box         Y = Π_i [min_{j,s} y_i, max_{j,s} y_i]  ⊇ c(every position reachable in [s₀, s₁])
//! potential   φ ≤ φ̄(Y) := PolytopeNf::value_bound(Y),  ψ increasing, so α ψ(φ) ≤ α ψ(min(φ̄, 1))
//! kinetic     ½ m |v + a s|² is a convex quadratic in s: its maximum is at s₀ or s₁
//! bound       U[s₀, s₁] = α ψ(φ̄(Y)) + ½ m max(|v + a s₀|², |v + a s₁|²)  ≥  max_{s, j} E
//! ```
//!
//! Why the box covers the whole error box: the start is in the convex hull
//! of the corner estimates (see the shield's doc), so at each s the position
//! is in the hull of the `x_j(s)` (the same displacement is added to every
//! start); each `y_i` is a ratio of affine functions of x with a positive
//! denominator there, hence quasi-linear, and attains its range over a
//! polygon or polyhedron at a vertex, that is at one of the `x_j(s)`.
//!
//! `U` over `[0, h]` is refined by bisection of the interval (each half gets
//! its own box, which shrinks with it, so the bound tends to the true
//! maximum as the pieces shrink): the check passes when every piece's bound
//! is below the level, and fails when a piece at depth [`MAX_DEPTH`] is not.
//! The result is an upper bound up to floating-point rounding (relative
//! 1e-15 in each term; the roots are computed by the stable quadratic
//! formula, and an error δ in a root changes `y` there by O(δ²)).

use crate::control::SecondOrder;
use crate::math::{Real, VecN};

use super::facets::{Ratio, SafeImage};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The deepest bisection of the hold (2⁶ = 64 pieces at most).
pub(crate) const MAX_DEPTH: usize = 6;

/// The held parabola from each start.
pub(crate) struct Hold<'a, const N: usize> {
    pub starts: &'a [VecN<N>],
    pub velocity: VecN<N>,
    pub acceleration: VecN<N>,
}

/// The real roots of `A s² + B s + C` (stable formula; linear or constant
/// when A or both vanish).
fn roots(a: Real, b: Real, c: Real) -> [Option<Real>; 2] {
    let scale = a.abs().max(b.abs()).max(c.abs());
    if scale == 0.0 || !scale.is_finite() {
        return [None, None];
    }
    if a.abs() <= 1e-14 * scale {
        return [(b != 0.0).then(|| -c / b), None];
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return [None, None];
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    if q == 0.0 {
        return [Some(0.0), None];
    }
    [Some(q / a), Some(c / q)]
}

/// The range of `y = N(s)/D(s)` over `[s0, s1]`.
fn ratio_range(n: [Real; 3], d: [Real; 3], s0: Real, s1: Real) -> (Real, Real) {
    let y = |s: Real| (n[0] + s * (n[1] + s * n[2])) / (d[0] + s * (d[1] + s * d[2]));
    let (mut lo, mut hi) = {
        let (a, b) = (y(s0), y(s1));
        (a.min(b), a.max(b))
    };
    let a = n[2] * d[1] - n[1] * d[2];
    let b = 2.0 * (n[2] * d[0] - n[0] * d[2]);
    let c = n[1] * d[0] - n[0] * d[1];
    for s in roots(a, b, c).into_iter().flatten() {
        if s > s0 && s < s1 {
            let v = y(s);
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    (lo, hi)
}

/// The box of every image reachable in `[s0, s1]` from every start.
fn image_box<const N: usize>(
    ratios: &[Ratio<N>; N],
    hold: &Hold<'_, N>,
    s0: Real,
    s1: Real,
) -> (VecN<N>, VecN<N>) {
    let mut lo = VecN::<N>::repeat(Real::INFINITY);
    let mut hi = VecN::<N>::repeat(Real::NEG_INFINITY);
    for x in hold.starts {
        for (i, r) in ratios.iter().enumerate() {
            let n = r.numerator.along(*x, hold.velocity, hold.acceleration);
            let d = r.denominator.along(*x, hold.velocity, hold.acceleration);
            let (a, b) = ratio_range(n, d, s0, s1);
            lo[i] = lo[i].min(a);
            hi[i] = hi[i].max(b);
        }
    }
    (lo, hi)
}

/// The bounds of the energy of `law` for a point mass `mass` on `phi`
/// (module doc), with the image ratios of `phi` taken once.
pub(crate) struct EnergyBound<'a, const N: usize, P> {
    phi: &'a P,
    ratios: [Ratio<N>; N],
    law: &'a SecondOrder<N>,
    mass: Real,
}

impl<'a, const N: usize, P: SafeImage<N>> EnergyBound<'a, N, P> {
    pub(crate) fn new(phi: &'a P, law: &'a SecondOrder<N>, mass: Real) -> Self {
        Self {
            phi,
            ratios: phi.image_ratios(),
            law,
            mass,
        }
    }

    /// `U[s0, s1]` of the module doc.
    pub(crate) fn piece_bound(&self, hold: &Hold<'_, N>, s0: Real, s1: Real) -> Real {
        let (lo, hi) = image_box(&self.ratios, hold, s0, s1);
        let bound = if lo.iter().chain(hi.iter()).all(|v| v.is_finite()) {
            self.phi.value_bound(lo, hi).min(1.0)
        } else {
            1.0
        };
        let speed = |s: Real| (hold.velocity + hold.acceleration * s).norm_squared();
        let kinetic = 0.5 * self.mass * speed(s0).max(speed(s1));
        self.law.certificate_from(bound, kinetic).energy
    }

    /// An upper bound of the energy over the whole hold `[0, h]`: the largest
    /// bound of [`RANKING_PIECES`] equal pieces (to rank commands that fail).
    pub(crate) fn hold_bound(&self, hold: &Hold<'_, N>, h: Real) -> Real {
        (0..RANKING_PIECES)
            .map(|k| {
                let s0 = h * k as Real / RANKING_PIECES as Real;
                let s1 = h * (k + 1) as Real / RANKING_PIECES as Real;
                self.piece_bound(hold, s0, s1)
            })
            .fold(Real::NEG_INFINITY, Real::max)
    }

    /// Whether the energy stays below `level` over the whole hold `[0, h]`
    /// (`Ok`), or else an upper bound of it over the hold
    /// ([`EnergyBound::hold_bound`], `Err`).
    pub(crate) fn stays_below(&self, hold: &Hold<'_, N>, h: Real, level: Real) -> Result<(), Real> {
        // Depth-first over the pieces; at most MAX_DEPTH + 1 wait on the stack.
        let mut stack = [(0.0, 0.0, 0usize); MAX_DEPTH + 2];
        stack[0] = (0.0, h, 0);
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (s0, s1, depth) = stack[top];
            let u = self.piece_bound(hold, s0, s1);
            if u < level {
                continue;
            }
            if depth == MAX_DEPTH {
                return Err(self.hold_bound(hold, h).max(u));
            }
            let mid = 0.5 * (s0 + s1);
            stack[top] = (mid, s1, depth + 1);
            stack[top + 1] = (s0, mid, depth + 1);
            top += 2;
        }
        Ok(())
    }
}

/// The pieces of [`EnergyBound::hold_bound`].
pub(crate) const RANKING_PIECES: usize = 16;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_range_matches_dense_sampling() {
        let n = [0.3, -2.0, 5.0];
        let d = [1.0, 0.5, 0.7];
        let (lo, hi) = ratio_range(n, d, 0.0, 1.0);
        let (mut dlo, mut dhi) = (Real::INFINITY, Real::NEG_INFINITY);
        for k in 0..=100_000 {
            let s = k as Real / 100_000.0;
            let y = (n[0] + s * (n[1] + s * n[2])) / (d[0] + s * (d[1] + s * d[2]));
            dlo = dlo.min(y);
            dhi = dhi.max(y);
        }
        assert!(lo <= dlo + 1e-12 && hi >= dhi - 1e-12, "{lo} {hi} vs {dlo} {dhi}");
        assert!((lo - dlo).abs() < 1e-8 && (hi - dhi).abs() < 1e-8);
    }

    #[test]
    fn roots_are_roots() {
        for (a, b, c) in [(1.0, -3.0, 2.0), (1e-20, 2.0, -1.0), (2.0, 0.0, -8.0)] {
            for s in roots(a, b, c).into_iter().flatten() {
                assert!((a * s * s + b * s + c).abs() < 1e-12, "{a} {b} {c}: {s}");
            }
        }
        assert_eq!(roots(1.0, 0.0, 1.0), [None, None]);
    }
}
