//! `tᵏ` and `t^{1/k}` for the exponents the chain-type NFs use, without a
//! general power where a cheaper exact form exists.
//!
//! ```text
//! k whole, k ≤ 64          tᵏ = t·t·…  (square and multiply)
//! k = n + ½, n ≤ 64        tᵏ = tⁿ √t
//! k = 2ʰ, h = 1..=6        t^{1/k} = √…√t  (h square roots)
//! k = 3/2                  t^{1/k} = t^{2/3} = (∛t)²
//! otherwise                powf
//! ```
//!
//! Each form is the exact power up to rounding: a few roundings (≤ 1 ulp
//! each, for `sqrt` exactly rounded) instead of `powf`'s one, so the results
//! may differ from `powf` in the last bits only. The presets use k = 1.5
//! (affine chain), 2.5 (affine prism), 4 and 8 (paper forms): each takes a
//! cheap form for `tᵏ`, and all but 2.5 for `t^{1/k}`.

use crate::math::Real;
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// Whether `k` is a whole number in `0..2³¹`, without a call: `fract` is a
/// libm call on baseline x86-64 (no SSE4.1 rounding).
#[inline(always)]
fn whole(k: Real) -> bool {
    (0.0..2_147_483_648.0).contains(&k) && k - Real::from(k as i32) == 0.0
}

/// `xⁿ` by squaring, inline: `powi` with an exponent known only at run
/// time is a library call. The same multiplications as that call, in the
/// same order, so the same bits, but for the first `1 · x`, which is exact
/// and left out (one multiplication less on the dependency chain).
#[inline(always)]
fn powi(mut x: Real, mut n: u32) -> Real {
    if n == 0 {
        return 1.0;
    }
    while n & 1 == 0 {
        x *= x;
        n /= 2;
    }
    let mut r = x;
    loop {
        n /= 2;
        if n == 0 {
            return r;
        }
        x *= x;
        if n & 1 == 1 {
            r *= x;
        }
    }
}

/// `t^e` by the library's general power, out of line and cold: the
/// exponents with a cheap form never reach it, and a call inlined into a
/// controller step made the compiler save the step's live registers to the
/// stack before the form was even tested, on every path (10 stores and
/// their reloads per planar NF step, `callgrind_annotate` of the counts
/// bench). The same call, so the same bits.
#[cold]
#[inline(never)]
fn general_pow(t: Real, e: Real) -> Real {
    t.powf(e)
}

/// An exponent k > 0 with the forms of `tᵏ` and `t^{1/k}` chosen once
/// (at an NF's construction), so that a call only branches on them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Exponent {
    k: Real,
    /// 1/k, rounded (exact for k a power of two).
    inv_k: Real,
    pow: PowForm,
    root: RootForm,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PowForm {
    /// k = n.
    Whole(u32),
    /// k = n + ½.
    HalfWhole(u32),
    General,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RootForm {
    /// k = 2ʰ: h square roots.
    Sqrts(u32),
    /// k = 3/2: `(∛t)²`.
    CubeRootSquared,
    General,
}

impl Exponent {
    /// The forms for k (module docs).
    #[inline(always)]
    pub(crate) fn new(k: Real) -> Self {
        let pow = if k <= 64.0 && whole(k) {
            PowForm::Whole(k as u32)
        } else if k <= 64.0 && whole(k - 0.5) {
            PowForm::HalfWhole((k - 0.5) as u32)
        } else {
            PowForm::General
        };
        // Exactly 3/2 (the bits): the cube-root form is t^{2/3} only then.
        let root = if k.to_bits() == 1.5_f64.to_bits() {
            RootForm::CubeRootSquared
        } else if (2.0..=64.0).contains(&k) && whole(k) && (k as u32).is_power_of_two() {
            RootForm::Sqrts((k as u32).trailing_zeros())
        } else {
            RootForm::General
        };
        Self {
            k,
            inv_k: 1.0 / k,
            pow,
            root,
        }
    }

    /// `t/k` as `t · (1/k)`: a multiplication instead of a division, the
    /// same bits when k is a power of two, else within one rounding.
    #[inline(always)]
    pub(crate) fn over_k(&self, t: Real) -> Real {
        t * self.inv_k
    }

    /// `tᵏ` for `t ≥ 0`.
    #[inline(always)]
    pub(crate) fn pow(&self, t: Real) -> Real {
        match self.pow {
            // k = 2, 4, 8 (the paper forms' 4 and 8 among them) written out:
            // the squarings `powi` does, in its order (the same bits), without
            // its loop's tests on the step's path.
            PowForm::Whole(2) => t * t,
            PowForm::Whole(4) => {
                let t2 = t * t;
                t2 * t2
            }
            PowForm::Whole(8) => {
                let t2 = t * t;
                let t4 = t2 * t2;
                t4 * t4
            }
            PowForm::Whole(n) => powi(t, n),
            PowForm::HalfWhole(n) => powi(t, n) * t.sqrt(),
            PowForm::General => general_pow(t, self.k),
        }
    }

    /// `t^{1/k}` for `t ≥ 0`.
    #[inline(always)]
    pub(crate) fn root(&self, t: Real) -> Real {
        match self.root {
            RootForm::Sqrts(1) => t.sqrt(),
            RootForm::Sqrts(2) => t.sqrt().sqrt(),
            RootForm::Sqrts(3) => t.sqrt().sqrt().sqrt(),
            RootForm::Sqrts(h) => {
                let mut r = t;
                for _ in 0..h {
                    r = r.sqrt();
                }
                r
            }
            RootForm::CubeRootSquared => {
                let c = t.cbrt();
                c * c
            }
            RootForm::General => general_pow(t, 1.0 / self.k),
        }
    }

    /// `(s^{−1/k}, 1/s)` for `s > 0`, with the division off the root's
    /// dependency chain: for k = 2ʰ, `s^{−1/k} = (1/s) · Π_{j=1..h} s^{1/2ʲ}`
    /// (the exponents sum to `−1 + 1 − 2^{−h}`), the square roots taken of
    /// `s` itself; for k = 3/2, `s^{−2/3} = ∛s · (1/s)`. Each is the exact
    /// power up to a few roundings (h + 2 for k = 2ʰ), like
    /// [`Exponent::inv_root`], which it equals to a few ulps; the general
    /// form is `inv_root`'s, bit for bit.
    #[inline(always)]
    pub(crate) fn inv_root_and_recip(&self, s: Real) -> (Real, Real) {
        let recip = 1.0 / s;
        let root = match self.root {
            // h = 1, 2, 3 written out (the loop's products in its order, the
            // same bits): no loop counter or tests between the roots.
            RootForm::Sqrts(1) => recip * s.sqrt(),
            RootForm::Sqrts(2) => {
                let r1 = s.sqrt();
                let r2 = r1.sqrt();
                recip * r1 * r2
            }
            RootForm::Sqrts(3) => {
                let r1 = s.sqrt();
                let r2 = r1.sqrt();
                let r3 = r2.sqrt();
                recip * r1 * r2 * r3
            }
            RootForm::Sqrts(h) => {
                let (mut r, mut p) = (s, recip);
                for _ in 0..h {
                    r = r.sqrt();
                    p *= r;
                }
                p
            }
            RootForm::CubeRootSquared => s.cbrt() * recip,
            RootForm::General => general_pow(s, -1.0 / self.k),
        };
        (root, recip)
    }

    /// `s^{−1/k}` for `s > 0`: `(1/s)^{1/k}` where [`Exponent::root`] has
    /// a cheap form, else `powf(s, −1/k)`.
    #[inline(always)]
    pub(crate) fn inv_root(&self, s: Real) -> Real {
        match self.root {
            RootForm::General => general_pow(s, -1.0 / self.k),
            _ => self.root(1.0 / s),
        }
    }
}

/// `tᵏ` for `t ≥ 0`, `k > 0` ([`Exponent::pow`], the form chosen per call).
#[inline(always)]
pub(crate) fn pow(t: Real, k: Real) -> Real {
    Exponent::new(k).pow(t)
}

/// `t^{1/k}` ([`Exponent::root`], the form chosen per call).
#[cfg(test)]
fn root(t: Real, k: Real) -> Real {
    Exponent::new(k).root(t)
}

/// `s^{−1/k}` ([`Exponent::inv_root`], the form chosen per call).
#[inline(always)]
pub(crate) fn inv_root(s: Real, k: Real) -> Real {
    Exponent::new(k).inv_root(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every cheap form agrees with `powf` to a few ulps, over many
    /// magnitudes, and the general exponents fall through to `powf` exactly.
    #[test]
    fn the_cheap_forms_are_the_power_to_rounding() {
        let ks = [1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 8.0, 16.0, 16.5, 32.0, 64.0];
        let mut t = 1e-30;
        while t < 1e30 {
            for &k in &ks {
                let (p, r) = (pow(t, k), root(t, k));
                let (p0, r0) = (t.powf(k), t.powf(1.0 / k));
                // Squaring doubles the relative error each time: ≈ k ulps.
                if p0.is_normal() {
                    assert!(
                        (p - p0).abs() <= 2.0 * k * Real::EPSILON * p0,
                        "t^{k} at {t}: {p} vs {p0}"
                    );
                }
                // powf's exponent fl(1/k) is itself off by up to ½ ulp of
                // 1/k, which moves t^(1/k) by |ln t|·(ε/2)/k relative (the
                // cube root uses the exact 2/3).
                let tol = (4.0 + t.ln().abs() / k) * Real::EPSILON;
                assert!((r - r0).abs() <= tol * r0, "t^(1/{k}) at {t}: {r} vs {r0}");
            }
            for k in [1.7, 2.25, 2.6, 7.3, 100.0, 64.5] {
                assert_eq!(pow(t, k).to_bits(), t.powf(k).to_bits(), "k = {k}");
            }
            for k in [1.7, 2.5, 3.0, 6.0, 100.0, 128.0] {
                assert_eq!(root(t, k).to_bits(), t.powf(1.0 / k).to_bits(), "k = {k}");
                assert_eq!(inv_root(t, k).to_bits(), t.powf(-1.0 / k).to_bits(), "k = {k}");
            }
            for &k in &ks {
                let (r, r0) = (inv_root(t, k), t.powf(-1.0 / k));
                let tol = (4.0 + t.ln().abs() / k) * Real::EPSILON;
                assert!((r - r0).abs() <= tol * r0, "t^(-1/{k}) at {t}: {r} vs {r0}");
                // The split form: h + 2 roundings for k = 2^h (h ≤ 6), the
                // cube root's 2 + 1 for k = 3/2.
                let (r2, recip) = Exponent::new(k).inv_root_and_recip(t);
                assert_eq!(recip.to_bits(), (1.0 / t).to_bits());
                if r0.is_normal() {
                    assert!(
                        (r2 - r0).abs() <= (tol + 8.0 * Real::EPSILON) * r0,
                        "t^(-1/{k}) split at {t}: {r2} vs {r0}"
                    );
                }
            }
            for k in [1.7, 2.5, 3.0, 6.0, 100.0, 128.0] {
                let (r2, _) = Exponent::new(k).inv_root_and_recip(t);
                assert_eq!(r2.to_bits(), inv_root(t, k).to_bits(), "k = {k}");
            }
            t *= 3.7;
        }
        // The loop without the leading 1 · x gives the bits of the one with it.
        let reference = |mut x: Real, mut n: u32| {
            let mut r = 1.0;
            loop {
                if n & 1 == 1 {
                    r *= x;
                }
                n /= 2;
                if n == 0 {
                    return r;
                }
                x *= x;
            }
        };
        for n in 0..=64 {
            for x in [0.0, 0.3, 0.999_999_7, 1.0, 1.7, -2.3, 1e-7, 3e5] {
                assert_eq!(powi(x, n).to_bits(), reference(x, n).to_bits(), "{x}^{n}");
            }
        }
        // The written-out k = 2, 4, 8 give the bits of the loops they replace.
        for k in [2.0, 4.0, 8.0] {
            let e = Exponent::new(k);
            let h = (k as u32).trailing_zeros();
            for t in [
                0.0,
                1e-300,
                3e-9,
                0.3,
                0.999_999_7,
                1.0,
                1.7,
                3e5,
                1e300,
                Real::INFINITY,
            ] {
                assert_eq!(e.pow(t).to_bits(), powi(t, k as u32).to_bits(), "{t}^{k}");
                let (mut r, mut p) = (t, 1.0 / t);
                let mut plain = t;
                for _ in 0..h {
                    r = r.sqrt();
                    p *= r;
                    plain = plain.sqrt();
                }
                assert_eq!(e.root(t).to_bits(), plain.to_bits(), "{t}^(1/{k})");
                let (root, recip) = e.inv_root_and_recip(t);
                assert_eq!(
                    (root.to_bits(), recip.to_bits()),
                    (p.to_bits(), (1.0 / t).to_bits()),
                    "{t}^(-1/{k})"
                );
            }
        }
        for v in [pow(0.0, 4.0), pow(0.0, 1.5), root(0.0, 8.0), root(0.0, 1.5)] {
            assert_eq!(v.to_bits(), 0.0_f64.to_bits());
        }
        assert!(root(Real::INFINITY, 4.0).is_infinite());
    }
}
