//! A sampled-data safety shield for the NF laws: the kinematic plant under a
//! held velocity, and the point mass under a held force.
//!
//! The paper's guarantee is for continuous time. A camera delivers frames at
//! period h, late by d frames, and the command is held between frames: one
//! held command can carry the image across the boundary. The shield scales
//! the command (the point-mass shield, as a last resort, replaces it by a
//! stop: "When nothing is safe" below) so that every position the plant can be in
//! during the hold stays inside the safe set shrunk by a margin δ.
//!
//! ```text
//! measurement  ŷ = y + e,  |e_i| ≤ ε_i per coordinate (noise 3σ_px/f, quantization 0.5/f;
//!              one ε for all, or one per coordinate: Shield::with_coordinate_error)
//! estimates    x̂_j = ĉ⁻¹(ŷ + ε_j) + Σ_{i=k−d}^{k−1} Δ_i,   ε_j ∈ Π_i {−ε_i, +ε_i} (the 2ᴺ corners;
//!              the centre alone when ε = 0), Δ_i the displacement of hold i
//! need         min(δ, min_j dist(c(x̂_j), ∂I))      (from inside the band: do not come closer)
//! safe set     S = {x : dist(c(x), ∂I) ≥ need} = {d_i(x) > 0} ∩ ⋂_f {h_f(x) ≥ 0}   (half-spaces,
//!              see [`SafeImage::safe_half_spaces`] and the table in its module)
//!              ∩ ⋂_m {n₁/d₁ + n₂/d₂ ≥ 0}   (facets of two depths, MixedFacet: a chain NF's
//!              collar on a rig whose cameras do not share their depth)
//! kinematic    x_j(s) = x̂_j + s σ u                    h_f affine in s: check s = h
//!                                                      Q_m = n₁d₂ + n₂d₁ quadratic in s: s = h, vertex
//! point mass   x_j(s) = x̂_j + v s + ½ a(σ) s²          h_f quadratic in s: check s = h and the
//!                                                      vertex when it lies in (0, h)
//!                                                      Q_m quartic in s: Bernstein bounds
//! ```
//!
//! # Facets of two depths
//! On a general rig (a rotated camera 2, for instance: what a controller
//! with a camera-pose error believes) the chain NF's collar
//! `y2 − y1 ≥ ρ + √2 n` compares coordinates seen with two depths `d₁ ≠ d₂`:
//! it is not a half-plane. Multiplied by `d₁ d₂ > 0` it is
//! `Q = n₁ d₂ + n₂ d₁ ≥ 0` (`n₁/d₁` the collar's first ratio with its offset,
//! `n₂/d₂` the second; module `facets`). Along a held velocity every `n_i`
//! and `d_i` is affine in s, so Q is a quadratic, least over `[0, h]` at
//! an end or its vertex; along a held force they are quadratics and Q a
//! quartic, bounded below over the hold by its Bernstein coefficients,
//! halving the hold until the bound decides (module `poly`: **proven** lower
//! bounds, never samples; undecided after 2¹⁰ pieces counts as failing). The
//! depths are checked positive first, so `Q ≥ 0` is the facet. With an error
//! box the hull of the corners moves as one; each ratio `n_i/d_i` is
//! quasi-linear (a ratio of affine functions with a positive denominator), so
//! over the moved hull it is least at a corner, and the collar's slack is at
//! least `min_j n₁/d₁(x_j(s)) + min_k n₂/d₂(x_k(s))`: the shield checks `Q`
//! for every pair `(j, k)` of corners, which is sufficient (and exact for an
//! exact camera, one corner). The floor of a pair that starts negative is its
//! own start value of `Q` (as for the half-spaces, rounding).
//!
//! # Why the checks are exact
//! *The error box.* The true image lies in the box `ŷ ± ε`. Its preimage is
//! the convex hull of the `2ᴺ` triangulated corners: for a projective map
//! (Case 1, the rectified stereo pair: `c⁻¹` is linear-fractional with a
//! denominator, the disparity, that keeps its sign on the box) segments map
//! to segments, so the box, the hull of its corners, maps to the hull of
//! their images. For Case 2 and general box rigs `c⁻¹` is not projective,
//! but each condition `y_i ∈ [ŷ_i − ε, ŷ_i + ε]` is camera i's thin wedge,
//! two half-planes through its pinhole; the preimage is the intersection of
//! the two wedges, a quadrilateral whose vertices are the four crossings of
//! a camera-1 boundary ray with a camera-2 one — again the triangulated
//! corners. The commands applied during the latency are known (the plant
//! model is exact for the kinematic plant and a frictionless point mass), so
//! the current position is in the hull of the `x̂_j` and, during the hold,
//! in that hull moved by the hold's displacement.
//!
//! *The hold.* Each `h_f` and `d_i` is affine in x, so along the hold it is
//! affine (kinematic) or quadratic (point mass) in s, and its minimum over
//! the hull is at a corner. Over `s ∈ [0, h]` an affine function is least at
//! an end and a quadratic at an end or at its vertex; s = 0 is the current
//! state, inside S by the choice of `need`. So checking every corner at
//! s = h (and the vertex) is exactly the condition "every reachable position
//! stays in S for the whole hold", up to floating-point rounding. (Rounding:
//! a facet may not fall below `min(0, h_f(x̂_j))`, so a start that rounding
//! puts a hair outside is not refused its own position; the depths must stay
//! strictly positive.)
//!
//! *In image space* the same fact reads: each `y_i(s) = ℓ_i(x(s))/d_i(x(s))`
//! along a held velocity is a Möbius function of s whose denominator (a
//! depth) does not vanish on the hold, hence monotone, so for a box (a
//! product of intervals) the end points bound the whole hold. An earlier
//! version of this doc said instead that "the image moves on a straight
//! segment"; that holds only when both cameras share the denominator (Case 1,
//! the rectified pair): for Case 2 and general rigs the image of a held
//! velocity is a conic arc, up to 9.7 % of its chord away from it.
//!
//! # The kinematic factor in closed form
//! Along `x̂_j + σ w` (`w = h u`) every half-space and depth is affine in σ,
//! and every facet of two depths is a quadratic `Q_jk(σ)` (pairs of
//! corners). The factors that keep a facet from σ = 0 on form an interval
//! `[0, σ̄]`: for an affine facet `σ̄ = max(h_f, 0)/(−∇h_f·w)` when it
//! decreases (+∞ otherwise); for a quadratic, the least positive root of
//! `Q(σ) − min(0, Q(0))` (module `poly`, `first_drop`, by the quadratic
//! formula). So `σ* = min(1, min over facets and corners of σ̄)`, a minimum
//! of ratios and roots: no ladder, no sampling. σ* is taken `10⁻¹²` short of
//! the facet it reaches, and the chosen command is then checked exactly like
//! any other (affine facets and depths at the end of the hold, each
//! quadratic at the end and its vertex); if rounding fails it, the shield
//! checks σ = 0 (stay) alike, and only when that fails too it reports
//! [`ShieldEvent::NoSafeCommand`].
//!
//! # Descent along the hold (the NF first-order law)
//! A first-order NF command descends φ, and the barrier law's grows like
//! `1/(1 − φ)`: a hold cut only where it reaches the boundary of the shrunk
//! set carries the point straight across the image, and with a margin of 0
//! (an exact camera) onto the boundary, where the next command is larger
//! still. Measured before this rule (`fovservo simulate sampled-case1 --set
//! camera.noise=0 --set camera.quantize=false --set camera.latency=0`): the
//! point bounced from facet to facet at up to 170 m/s and every start ended
//! at the time limit against an edge. [`Shield::scale_velocity_descending`]
//! therefore also stops the hold at the least φ along its line: with
//! `f(σ) = φ(x̂ + σ w)`, if `f'(σ*) > 0` it takes the σ in `(0, σ*)` where
//! the slope `∇φ · w` changes sign (bisection on the sign, to 2⁻⁶⁰ of σ*,
//! keeping a σ whose slope is negative), and keeps it only if
//! `f(σ) < f(0)`. This is a progress rule, not a safety one: any
//! `σ ∈ [0, σ*]` is safe (the admissible factors are an interval), and the
//! chosen one is checked exactly again.
//! *Why it stops at the minimum, for the chain and prism NFs on projective
//! rigs* (**proven**): φ̃'s sublevel sets are convex in image space (the
//! convex-over-concave form of the chain and prism NFs: `φ̃ ≤ t` reads
//! `(1 − tᵏ)^{1/m} γ^{k/m} ≤ t^{k/m} β^{1/m}`, a convex function below a
//! concave one, for k ≥ m/2 with β a product of m positive affine factors),
//! and on a projective rig (Case 1, the rectified pair) the image of the
//! hold's line is a segment, traversed monotonically. So f is unimodal on
//! `[0, σ*]`: it falls to its least value and then rises, the slope changes
//! sign once, and the bisection finds the least φ of the hold, which is
//! below φ(x̂). On other rigs and for the box NF the bisection finds a
//! sign change of the slope, and the rule keeps it only if φ fell.
//!
//! What is not covered: measurement errors beyond ε (a 3σ bound holds for
//! 99.7% of Gaussian draws per coordinate), and plants other than the model
//! the prediction uses (the 2-link arm is not shielded).
//!
//! # The energy (point mass)
//! The certificate `E = α ψ(φ) + ½ m |ẋ|² < α ψ(1)` of the continuous law
//! does not survive a held force by itself, so the shield also keeps it:
//! a rigorous upper bound of E over the whole hold and the whole error box
//! (module `energy`: the exact range of each image coordinate along every
//! corner's parabola gives an image box, the NF is bounded over the box by
//! its structure, and the kinetic energy, a convex quadratic in s, is
//! largest at an end; the hold is bisected until the bound is below the
//! level or 2⁶ pieces fail) must stay below the level. This is **proven**
//! (an upper bound, not samples), up to rounding. Where the start itself is
//! not certified (its bound is at or above the level) there is no
//! certificate to keep, and the shield asks only that the energy at the end
//! of the hold does not exceed the start's, for every corner (a heuristic,
//! which lets such a start settle; nothing is claimed for it).
//!
//! # The margin is a cushion, the safe set the guarantee
//! When no candidate keeps the band (`need = min(δ, now)`), the point-mass
//! shield checks the candidates again against the safe set itself
//! (`need = min(0, now)`): a moving point whose worst error-box corner sits
//! at the edge of the band cannot stop at once, and drifting into the band
//! is safe. [`Shielded::kept`] says which distance the hold keeps.
//!
//! # When nothing is safe
//! The candidates `σ = 1, ½, …, 2⁻¹⁰` and the brake `σ = 0` (damping and
//! gravity compensation only) are checked alike, largest first, then the
//! grid `σ = 31/32, …, 1/32`, and last `σ = 2, 4, 8`: a stronger pull of the
//! NF term for a start moving so fast towards the boundary that no σ ≤ 1,
//! held for a frame, turns it in time (from `sampled-point-mass` with an
//! exact camera: x = (0.269, 9.940) m, v = (3.82, 4.59) m/s, E(0) < α,
//! 3 cm from the collar; σ = 2 keeps both checks). This is the one place the
//! shield can enlarge the NF term; it scales and does not turn it, and
//! torque limits apply as always. Each pass prefers, first, candidates after
//! whose hold the brake held over the next frame would keep the positions
//! too (a one-frame look-ahead, so that the next frame has a safe command;
//! a preference, not a guarantee: measured with the barrier law, 100 → 76
//! exits of 10⁴).
//!
//! When no scaled command keeps the positions, the shield tries **stops**:
//! the force whose acceleration is `a = −v/τ` for `τ = h, h/2, …, h/2⁸`
//! (the gentlest first), so that `x(s) = x̂ + v (s − s²/2τ)` moves along the
//! velocity by at most `τ|v|/2` (at s = τ) and, for τ < h/2, back along it
//! by `(h²/2τ − h)|v|` by the end of the hold. A stop is checked exactly
//! like every other candidate (its force goes through the same plant model
//! and torque limits), with its own look-ahead preference: the gentlest stop
//! (τ = h) from where the hold ends keeps the positions over the next frame.
//! This is what saves a certified start moving fast at the collar (start
//! 95 078 of the exact-camera sweep in docs/sampled.md: x = (−0.638, 9.993)
//! m, v = (−2.04, 4.64) m/s, 7 mm from the collar, where no scaling of the
//! NF term held for a frame can turn it: a short stop reverses it, still
//! at 38 m/s three frames later); a stop turns the command and usually spends the energy
//! certificate (reported as [`ShieldEvent::EnergyNotKept`]) but keeps the
//! point in view. A frame whose kinetic energy alone is at or above the
//! level (after such a stop, or a fast start) tries the full stop τ = h
//! first: it ends the hold at rest, so the next frame is certified again.
//! Stops are tried only when every error-box corner is strictly inside the
//! safe set: then the forward excursion `τ|v|/2` shrinks to 0 with τ and a
//! short enough stop keeps it (the backward one is checked like the rest).
//! Not proven: that every frame has a safe command (one-step feasibility is
//! checked, recursive feasibility is not); evidence: 0 of 65 245 certified
//! runs of that sweep leave the safe set or the view. [`Shielded::stop`] says when a stop was applied. When no
//! candidate passes both checks the shield returns a [`ShieldEvent`] with
//! the command it chose:
//! - [`ShieldEvent::EnergyNotKept`]: some candidate keeps every position in
//!   S over the hold but none keeps the energy bound below the level; the
//!   one with the least bound is applied. The position is still safe for
//!   this hold; the certificate is not.
//! - [`ShieldEvent::NoSafeCommand`]: no candidate keeps every position in S
//!   (or the measurement does not triangulate, or a facet of the rig and NF
//!   pair involves more than two depths, which no rig the library builds
//!   has). This happens when the point cannot be turned within a
//!   frame (fast, next to the boundary), and when the error box straddles
//!   the boundary of S while the point moves towards it: a true position may
//!   then lie on the boundary, so no outward motion at all can be certified.
//!   The shield brakes (damping and gravity compensation only, as for an
//!   unusable frame) and reports how far out the best candidate would have
//!   gone. The hold may leave S. (Measured against applying the least
//!   violating candidate instead: 1 against 3 exits of 2000 sampled
//!   `stereo-point-mass` starts, 0 and 0 of 10⁴ `sampled-point-mass`.)
//!
//! The closed loop applies the returned command either way (time does not
//! stop for a robot) and records each event, so a run reports how many
//! frames had no safe command; a run with such frames has no guarantee.
//!
//! # The barrier law
//! The second-order barrier law (`SecondOrder::with_barrier`, potential
//! `α ψ(φ)` with `ψ = ln((1 + ε)/(1 + ε − φ))`) goes through the same shield
//! unchanged, and the same checks are exact for it:
//! - *Positions.* The check is the law's force pushed through the plant
//!   model: `x_j(s) = x̂_j + v s + ½ a s²` and each facet a quadratic in s,
//!   least at s = h or at the vertex. Nothing in it depends on the law.
//! - *Energy.* The bound uses only that the potential is an increasing
//!   function of φ: an upper bound `φ̄` of φ over the hold's image box gives
//!   `α ψ(min(φ̄, 1))`, for ψ = id (plain law) as for the barrier's ψ; the
//!   kinetic term is the same. The level is `α ψ(1) ≈ 16.1 α`.
//!
//! What is not covered, for either law, is the next frame: a held force is
//! checked for its own hold. The barrier's level admits kinetic energies up
//! to 16 α, so a certified point may move so fast, so near the boundary,
//! that no force held for a frame turns it (issue 11's state
//! x = (0.150564, 1.302533) m, v = (8.8039, 5.0041) m/s, 0.1 ms from camera
//! 2's edge: certified, and every candidate, stops included, leaves the
//! view within the hold). The shield reports that frame
//! ([`ShieldEvent::NoSafeCommand`]) and the run has no guarantee from it on;
//! every frame it does not report is checked exactly. The scenario layer
//! therefore allows the barrier with a sampled camera only where this shield
//! checks every held force (on a point mass, shield on), and refuses it
//! where nothing would (shield off, other plants).

mod energy;
mod facets;
mod poly;

pub use facets::{
    Affine, AffineRatios, HalfSpaces, ImageFacet, ImageFacets, MixedFacet, PolytopeNf, Ratio, SafeImage,
    MAX_FACETS,
};

use crate::control::SecondOrder;
use crate::error::{self, Error};
use crate::math::{Real, VecN};

use energy::{EnergyBound, Hold};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The most error-box corners: 2ᴺ for N ≤ 3.
const MAX_ESTIMATES: usize = 8;

/// The factors of the point-mass shield, largest first: 1, ½, …, 2⁻¹⁰ and the
/// brake 0.
const FORCE_FACTORS: usize = 12;

/// The factors above 1 tried last: a stronger pull of the NF term, for a
/// start moving so fast towards the boundary that no σ ≤ 1 held for a frame
/// turns it in time (checked exactly like the others).
const AMPLIFIED: [Real; 3] = [2.0, 4.0, 8.0];

/// The stop times `τ = h, h/2, …, h/2⁸` tried when no scaled command keeps
/// the positions (module doc, "When nothing is safe").
const STOP_TIMES: usize = 9;

/// The candidates of the point-mass shield in the order they are tried.
#[derive(Clone, Copy)]
enum Family {
    /// The scaled commands `σ τ_nf + τ_rest`.
    Scaled,
    /// The stop in one frame, `τ = h`.
    FullStop,
    /// The stops `τ = h/2^k` for k from the given one to `STOP_TIMES − 1`.
    Stops(usize),
}

/// A candidate command of the point-mass shield.
#[derive(Clone, Copy)]
enum Candidate {
    /// `σ τ_nf + τ_rest`.
    Scaled(Real),
    /// The force whose acceleration is `−v/τ`.
    Stop(Real),
}

/// The grid `k / FINE_FACTORS` of factors tried after the dyadic ones fail.
const FINE_FACTORS: usize = 32;

/// σ* is kept this fraction of the way short of the facet it reaches, so
/// that rounding in the products cannot put the end point past it.
const SHORT_OF_FACET: Real = 1e-12;

/// Perturbation `k < 2ᴺ` of the measurement in units of ε: bit i of k gives
/// coordinate i as −1 or +1.
fn corner<const N: usize>(k: usize) -> VecN<N> {
    VecN::<N>::from_fn(|i, _| if (k >> i) & 1 == 1 { 1.0 } else { -1.0 })
}

/// The position estimates of the error box (its corners, or the centre
/// alone for an exact camera) moved by the holds since the measurement.
struct Estimates<const N: usize> {
    starts: [VecN<N>; MAX_ESTIMATES],
    count: usize,
    /// The least distance of their images to the boundary.
    now: Real,
}

impl<const N: usize> Estimates<N> {
    fn as_slice(&self) -> &[VecN<N>] {
        &self.starts[..self.count]
    }
}

/// Why the shield could not certify a frame's command (module doc, "When
/// nothing is safe").
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ShieldEvent {
    /// Every position stays in the shrunk safe set over the hold, but no
    /// candidate keeps the energy bound below the certified level.
    EnergyNotKept {
        /// The least energy bound among the position-safe candidates.
        bound: Real,
        /// The level α ψ(1).
        level: Real,
    },
    /// No candidate keeps every position in the shrunk safe set; the
    /// shield brakes.
    NoSafeCommand {
        /// The worst facet value over the hold of the best candidate, as a
        /// signed distance in task space \[m\] (negative: outside; −∞ when
        /// nothing could be checked).
        violation: Real,
    },
}

/// The shield: hold period, measurement error bound and margin.
///
/// # Example
/// ```
/// use fovservo::{control::Shield, ChainNf, Fov, Pullback, Rig, Vec2};
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// let nf = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
/// let phi = Pullback::new(rig, nf)?;
/// let shield = Shield::new(1.0 / 30.0, 0.0, 0.005)?;
/// // A command that would carry the point out of camera 2's view in one frame is scaled.
/// let x = Vec2::new(0.9, 3.0);
/// let s = shield.scale_velocity(&phi, rig.image(x)?, Vec2::zeros(), Vec2::new(30.0, 0.0));
/// assert!(s.factor < 1.0 && s.event.is_none());
/// let end = rig.image(x + s.command / 30.0)?;
/// assert!(end[1] <= 0.5 - 0.005 + 1e-9);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shield {
    hold: Real,
    /// ε per image coordinate (the first N of them for an N-dimensional rig).
    errors: [Real; MAX_COORDINATES],
    margin: Real,
}

/// The most image coordinates of a rig (the stereo pair's three).
const MAX_COORDINATES: usize = 3;

/// What the shield did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shielded<const N: usize = 2> {
    /// The command to apply, `σ* u` (or `σ τ_nf + τ_rest`).
    pub command: VecN<N>,
    /// σ*: in [0, 1], but for the point mass's last resort (2, 4 or 8, module doc).
    pub factor: Real,
    /// The distance to the boundary of the safe image set that every
    /// position of the hold keeps when the command is certified: the margin
    /// δ, or less from inside the band (module doc), or 0 (or the start's own
    /// negative distance) when only the safe set itself could be kept.
    pub kept: Real,
    /// `None` when the command is certified; otherwise why not.
    pub event: Option<ShieldEvent>,
    /// Point mass only: `Some(τ)` when the command is not a scaling of the
    /// NF term but a stop, the force whose acceleration is `−v/τ` (module
    /// doc, "When nothing is safe"); `factor` is then 0.
    pub stop: Option<Real>,
}

/// The least of `q₀ + q₁ s + q₂ s²` over `(0, h]`, the start excluded: the
/// value at h, and at the vertex when it lies inside.
fn least_after_start(q: [Real; 3], h: Real) -> Real {
    let end = q[0] + h * (q[1] + h * q[2]);
    if q[2] > 0.0 {
        let vertex = -q[1] / (2.0 * q[2]);
        if vertex > 0.0 && vertex < h {
            return end.min(q[0] - q[1] * q[1] / (4.0 * q[2]));
        }
    }
    end
}

/// The bisections of [`Shield::scale_velocity_descending`] (σ to 2⁻⁶⁰ of σ\*).
const DESCENT_BISECTIONS: usize = 60;

/// The cleared form `Q = n₁ d₂ + n₂ d₁` of a facet of two depths along the
/// kinematic holds `x_i + σ w` (its first ratio) and `x_j + σ w` (its second):
/// a quadratic in σ.
fn mixed_line<const N: usize>(m: &MixedFacet<N>, xi: VecN<N>, xj: VecN<N>, w: VecN<N>) -> [Real; 3] {
    let line = |f: &Affine<N>, x: VecN<N>| [f.at(x), f.linear.dot(&w)];
    let a = poly::times_lines(line(&m.first.numerator, xi), line(&m.second.denominator, xj));
    let b = poly::times_lines(line(&m.second.numerator, xj), line(&m.first.denominator, xi));
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// The same along the point-mass holds `x + v s + ½ a s²`: a quartic in s.
fn mixed_parabola<const N: usize>(
    m: &MixedFacet<N>,
    xi: VecN<N>,
    xj: VecN<N>,
    v: VecN<N>,
    acc: VecN<N>,
) -> [Real; 5] {
    let a = poly::times_quadratics(
        m.first.numerator.along(xi, v, acc),
        m.second.denominator.along(xj, v, acc),
    );
    let b = poly::times_quadratics(
        m.second.numerator.along(xj, v, acc),
        m.first.denominator.along(xi, v, acc),
    );
    core::array::from_fn(|k| a[k] + b[k])
}

/// The worst normalised slack over `(0, h]` of the facets of two depths
/// along the point-mass holds from every pair of starts (≥ 0: kept; the
/// quartic's floor is its own start value when that is negative), −∞ when a
/// depth reaches 0. Exact by [`poly::least_bound`].
fn mixed_worst<const N: usize>(
    planes: &HalfSpaces<N>,
    starts: &[VecN<N>],
    v: VecN<N>,
    acc: VecN<N>,
    h: Real,
) -> Real {
    let mut worst = Real::INFINITY;
    for m in planes.mixed() {
        for xi in starts {
            for xj in starts {
                let q = mixed_parabola(m, *xi, *xj, v, acc);
                let floor = q[0].min(0.0);
                let scale = (m.first.denominator.at(*xi) * m.second.denominator.at(*xj) * m.norm)
                    .abs()
                    .max(Real::MIN_POSITIVE);
                worst = worst.min((poly::least_bound(q, h, floor) - floor) / scale);
            }
        }
    }
    worst
}

/// Whether the kinematic holds `x + σ w`, σ ∈ [0, 1], from every start keep
/// every facet (exact: affine facets and depths at the end, facets of two
/// depths as quadratics at the end and the vertex).
fn velocity_holds<const N: usize>(starts: &[VecN<N>], planes: &HalfSpaces<N>, disp: VecN<N>) -> bool {
    if !disp.iter().all(|c| c.is_finite()) {
        return false;
    }
    starts.iter().all(|x| {
        planes.depths().iter().all(|d| d.at(x + disp) > 0.0)
            && planes
                .facets()
                .iter()
                .all(|f| f.at(x + disp) >= f.at(*x).min(0.0))
    }) && planes.mixed().all(|m| {
        starts.iter().all(|xi| {
            starts.iter().all(|xj| {
                let q = mixed_line(m, *xi, *xj, disp);
                least_after_start(q, 1.0) >= q[0].min(0.0)
            })
        })
    })
}

impl Shield {
    /// A shield for hold period `h > 0` \[s\], measurement error bound
    /// `ε ≥ 0` of every image coordinate (see
    /// [`Shield::with_coordinate_error`] for one of its own) and margin
    /// `δ ≥ 0` (normalised units).
    ///
    /// # Errors
    /// [`Error::NotPositive`] for `h ≤ 0`, `ε < 0` or `δ < 0`, [`Error::NonFinite`].
    pub fn new(hold: Real, error: Real, margin: Real) -> Result<Self, Error> {
        error::positive("shield hold period", hold)?;
        for (name, v) in [("shield measurement error", error), ("shield margin", margin)] {
            error::finite(name, v)?;
            if v < 0.0 {
                return Err(Error::NotPositive { name, value: v });
            }
        }
        Ok(Self {
            hold,
            errors: [error; MAX_COORDINATES],
            margin,
        })
    }

    /// The same shield with the error bound of image coordinate `i` set to
    /// `error` (normalised units): the error box is then `ŷ_i ± ε_i` per
    /// coordinate, still a box, so everything in the module doc holds as
    /// for one ε. A stereo pair's fused row, for instance, is within half
    /// the accepted row disagreement of each camera's row, besides the noise.
    ///
    /// # Errors
    /// [`Error::WrongDimension`] for `i ≥ 3`, [`Error::NotPositive`] for
    /// `error < 0`, [`Error::NonFinite`].
    pub fn with_coordinate_error(self, i: usize, error: Real) -> Result<Self, Error> {
        if i >= MAX_COORDINATES {
            return Err(Error::WrongDimension {
                given: i + 1,
                expected: MAX_COORDINATES,
            });
        }
        let name = "shield measurement error";
        error::finite(name, error)?;
        if error < 0.0 {
            return Err(Error::NotPositive { name, value: error });
        }
        let mut errors = self.errors;
        errors[i] = error;
        Ok(Self { errors, ..self })
    }

    /// The largest measurement error bound over the image coordinates.
    pub fn error(&self) -> Real {
        self.errors.iter().copied().fold(0.0, Real::max)
    }

    /// The measurement error bound of image coordinate `i` (0 past the
    /// third).
    pub fn coordinate_error(&self, i: usize) -> Real {
        self.errors.get(i).copied().unwrap_or(0.0)
    }

    /// The hold period h.
    pub fn hold(&self) -> Real {
        self.hold
    }

    /// The margin δ.
    pub fn margin(&self) -> Real {
        self.margin
    }

    /// The error-box corners triangulated and moved; `None` when one does
    /// not triangulate or project.
    fn estimates<const N: usize, P: SafeImage<N>>(
        &self,
        phi: &P,
        y_measured: VecN<N>,
        moved: VecN<N>,
    ) -> Option<Estimates<N>> {
        let errors = VecN::<N>::from_fn(|i, _| self.coordinate_error(i));
        let count = if errors.iter().any(|e| *e > 0.0) {
            1 << N
        } else {
            1
        };
        let mut starts = [VecN::<N>::zeros(); MAX_ESTIMATES];
        let mut now = Real::INFINITY;
        for (k, slot) in starts.iter_mut().enumerate().take(count) {
            let y = if count == 1 {
                y_measured
            } else {
                y_measured + corner::<N>(k).component_mul(&errors)
            };
            *slot = phi.triangulate(y)? + moved;
            now = now.min(phi.distance(*slot));
        }
        now.is_finite().then_some(Estimates { starts, count, now })
    }

    /// Scales a velocity command `u` (module doc): `y_measured` is the frame
    /// the command was computed from, `moved` the displacement the commands
    /// applied since then have made, `h Σ u_i`. Every half-space is affine
    /// and every facet of two depths quadratic in σ along the hold, so the
    /// admissible factors are an interval `[0, σ*]` and σ* is computed in
    /// closed form (module doc, "The kinematic factor in closed form"):
    ///
    /// ```text
    /// h_f(x̂_j + σ h u) = h_f(x̂_j) + σ h (∇h_f · u) ≥ min(0, h_f(x̂_j))
    /// Q_jk(σ) ≥ min(0, Q_jk(0))                       (facets of two depths, corner pairs)
    /// σ* = min(1, min_{j,f: ∇h_f·u < 0} max(h_f(x̂_j), 0) / (h |∇h_f · u|),
    ///             min_{j,k,m} least positive root of Q_jk − min(0, Q_jk(0))) · (1 − 10⁻¹²)
    /// ```
    ///
    /// The command `σ* u` is checked exactly before it is returned, and
    /// σ = 0 after it if rounding fails it.
    ///
    /// A measurement that does not triangulate admits only σ = 0 and reports
    /// [`ShieldEvent::NoSafeCommand`].
    pub fn scale_velocity<const N: usize, P: SafeImage<N>>(
        &self,
        phi: &P,
        y_measured: VecN<N>,
        moved: VecN<N>,
        u: VecN<N>,
    ) -> Shielded<N> {
        let refuse = Shielded {
            command: VecN::<N>::zeros(),
            factor: 0.0,
            kept: Real::NEG_INFINITY,
            event: Some(ShieldEvent::NoSafeCommand {
                violation: Real::NEG_INFINITY,
            }),
            stop: None,
        };
        let Some(est) = self.estimates(phi, y_measured, moved) else {
            return refuse;
        };
        let need = self.margin.min(est.now);
        let Some(planes) = phi.safe_half_spaces(need) else {
            return refuse;
        };
        if !u.iter().all(|c| c.is_finite()) {
            // σ = 0 keeps the plant where it is.
            return Shielded {
                kept: need,
                event: None,
                ..refuse
            };
        }
        let h = self.hold;
        let w = u * h;
        let starts = est.as_slice();
        let mut sigma: Real = 1.0;
        for x in starts {
            for f in planes.facets().iter().chain(planes.depths()) {
                let rate = f.linear.dot(&w);
                if rate < 0.0 {
                    sigma = sigma.min(f.at(*x).max(0.0) / -rate);
                }
            }
        }
        for m in planes.mixed() {
            for xi in starts {
                for xj in starts {
                    sigma = sigma.min(poly::first_drop(mixed_line(m, *xi, *xj, w)));
                }
            }
        }
        let sigma = if sigma >= 1.0 {
            1.0
        } else {
            sigma * (1.0 - SHORT_OF_FACET)
        };
        // The chosen command is checked exactly like any other; staying
        // (σ = 0) is the last candidate, checked alike.
        for factor in [sigma, 0.0] {
            if velocity_holds(starts, &planes, w * factor) {
                return Shielded {
                    command: u * factor,
                    factor,
                    kept: need,
                    event: None,
                    stop: None,
                };
            }
        }
        refuse
    }

    /// [`Shield::scale_velocity`] for a command that descends φ (the NF
    /// first-order law): the safe factor σ\* is lowered, where the held motion
    /// would pass the least φ along its line, to that least point, so that
    /// a hold never climbs back up the level sets it has come down
    /// (module doc, "Descent along the hold"). The result keeps every
    /// guarantee of [`Shield::scale_velocity`]: its factor is in `[0, σ*]`,
    /// an interval of safe factors, and it is checked exactly again.
    pub fn scale_velocity_descending<const N: usize, P: SafeImage<N>>(
        &self,
        phi: &P,
        y_measured: VecN<N>,
        moved: VecN<N>,
        u: VecN<N>,
    ) -> Shielded<N> {
        let safe = self.scale_velocity(phi, y_measured, moved, u);
        if safe.event.is_some() || safe.factor <= 0.0 {
            return safe;
        }
        let Some(x0) = phi.triangulate(y_measured).map(|x| x + moved) else {
            return safe;
        };
        let w = u * self.hold;
        // The slope of φ(x0 + σ w) in σ; an error (outside the domain) counts as rising.
        let slope = |sigma: Real| phi.gradient(x0 + w * sigma).map_or(Real::INFINITY, |g| g.dot(&w));
        let at_start = slope(0.0);
        if at_start.is_nan() || at_start >= 0.0 || slope(safe.factor) <= 0.0 {
            // Not a descent direction, or still descending at σ*: σ* stands.
            return safe;
        }
        // Bisection on the sign of the slope: lo descends, hi rises.
        let (mut lo, mut hi) = (0.0, safe.factor);
        for _ in 0..DESCENT_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if !(mid > lo && mid < hi) {
                break;
            }
            if slope(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let descends = match (phi.value(x0), phi.value(x0 + w * lo)) {
            (Ok(now), Ok(then)) => then < now,
            _ => false,
        };
        if !descends || lo <= 0.0 {
            return safe;
        }
        let Some(est) = self.estimates(phi, y_measured, moved) else {
            return safe;
        };
        match phi.safe_half_spaces(safe.kept) {
            Some(planes) if velocity_holds(est.as_slice(), &planes, w * lo) => Shielded {
                command: u * lo,
                factor: lo,
                ..safe
            },
            _ => safe,
        }
    }

    /// The shield for a point mass under a held force (second-order NF law).
    ///
    /// ```text
    /// force      τ(σ) = σ τ_nf + τ_rest        τ_nf = −α ∇ψ, τ_rest = −B q̇ + g (always in full)
    /// hold       x_j(s) = x̂_j + v s + ½ a(σ) s²,  a(σ) the plant model's acceleration under τ(σ)
    /// position   min over (0, h] of every h_f(x_j(s)) ≥ min(0, h_f(x̂_j)), every d_i(x_j(s)) > 0
    ///            (h_f shrunk by need = min(δ, now); if no candidate passes, by min(0, now))
    ///            (s = h and the vertex of each quadratic: exact, module doc)
    /// energy     certified start (bound at s = 0 below α ψ(1)): the bound of E over the
    ///            whole hold stays below α ψ(1) (proven bound, module doc)
    ///            uncertified start: E(x_j(h)) ≤ E(x̂_j) for every corner (heuristic)
    /// factor     the first σ of {1, ½, …, 2⁻¹⁰, 0}, then {31/32, …, 1/32}, then {2, 4, 8}
    ///            meeting both; else an event
    /// ```
    ///
    /// Only the NF term is scaled: damping and gravity compensation are
    /// always applied in full. `mass` is the point mass m \[kg\];
    /// `acceleration` maps a force to the plant model's acceleration.
    #[allow(clippy::too_many_arguments)]
    pub fn scale_force<const N: usize, P: SafeImage<N>>(
        &self,
        phi: &P,
        y_measured: VecN<N>,
        moved: VecN<N>,
        velocity: VecN<N>,
        nf_force: VecN<N>,
        rest_force: VecN<N>,
        law: &SecondOrder<N>,
        mass: Real,
        acceleration: impl Fn(VecN<N>) -> VecN<N>,
    ) -> Shielded<N> {
        let brake = |event| Shielded {
            command: rest_force,
            factor: 0.0,
            kept: Real::NEG_INFINITY,
            event,
            stop: None,
        };
        let unchecked = Some(ShieldEvent::NoSafeCommand {
            violation: Real::NEG_INFINITY,
        });
        if !nf_force
            .iter()
            .chain(rest_force.iter())
            .chain(velocity.iter())
            .all(|c| c.is_finite())
        {
            return brake(unchecked);
        }
        let Some(est) = self.estimates(phi, y_measured, moved) else {
            return brake(unchecked);
        };
        let h = self.hold;
        let starts = est.as_slice();
        let level = law.certificate_from(1.0, 0.0).level;
        let at_rest = Hold {
            starts,
            velocity,
            acceleration: VecN::<N>::zeros(),
        };
        let bounds = EnergyBound::new(phi, law, mass);
        let certified = bounds.piece_bound(&at_rest, 0.0, 0.0) < level;
        let energy_at = |x: VecN<N>, v: VecN<N>| {
            phi.value(x)
                .map(|p| law.certificate_from(p, 0.5 * mass * v.norm_squared()).energy)
        };
        // The dyadic factors first (the largest that passes wins); when none
        // passes, a finer grid, then the amplified ones.
        let dyadic = (0..FORCE_FACTORS).map(|k| {
            if k == FORCE_FACTORS - 1 {
                0.0
            } else {
                (0.5 as Real).powi(k as i32)
            }
        });
        let fine = (1..FINE_FACTORS).rev().map(|k| k as Real / FINE_FACTORS as Real);
        let scaled = dyadic.chain(fine).chain(AMPLIFIED).map(Candidate::Scaled);
        let stops = |from: usize, to: usize| {
            (from..to).map(move |k| Candidate::Stop(h * (0.5 as Real).powi(k as i32)))
        };
        // The plant model is affine in the force with the point mass's
        // inverse mass (before saturation): a(τ) = a(0) + τ/m.
        let drift = acceleration(VecN::<N>::zeros());
        let force_of = |c: Candidate| match c {
            Candidate::Scaled(sigma) => nf_force * sigma + rest_force,
            Candidate::Stop(tau) => (-velocity / tau - drift) * mass,
        };
        let factor_of = |c: Candidate| match c {
            Candidate::Scaled(sigma) => (sigma, None),
            Candidate::Stop(tau) => (0.0, Some(tau)),
        };

        // Two tiers: the band (need = min(δ, now)), and when nothing keeps
        // it, the safe set itself (need = min(0, now)): the margin is a
        // cushion, the safe set the guarantee.
        let band = self.margin.min(est.now);
        let tiers = [band, band.min(0.0)];
        let tier_count = if band > 0.0 { 2 } else { 1 };
        // Gravity compensation, to rebuild the brake at the end of a hold.
        let gravity = rest_force + law.damping() * velocity;
        let mut best_violation = Real::NEG_INFINITY;
        let mut best_energy: Option<(Real, VecN<N>, Candidate, Real)> = None;
        // The scaled commands first, in both look-ahead passes; the stops
        // only when no scaled command keeps the positions.
        // A certified start: the scaled commands, then the stops. A start
        // too fast to be certified anywhere (its kinetic energy alone is at
        // or above the level: after a stop or an event, or a fast start):
        // the full stop in one frame first (τ = h ends the hold at rest, so
        // the next frame starts with E = α ψ(φ) below the level, certified
        // again), then the scaled commands, then the shorter stops. (Measured:
        // stopping first every uncertified start, also those a noisy error
        // box leaves uncertified near the boundary, held 47 more of 10⁴ noisy
        // `sampled-point-mass` starts back at the time limit.)
        let too_fast = !certified && 0.5 * mass * velocity.norm_squared() >= level;
        // Stops only where every corner is strictly inside the safe set: an
        // error box that reaches its boundary admits no certified stop
        // either (measured: allowing them there held more noisy starts back
        // at the far collar, 788 against 741 time limits of 10⁴).
        let families: &[Family] = if est.now <= 0.0 {
            &[Family::Scaled]
        } else if certified || !too_fast {
            &[Family::Scaled, Family::Stops(0)]
        } else {
            &[Family::FullStop, Family::Scaled, Family::Stops(1)]
        };
        'family: for &family in families {
            let stopping = !matches!(family, Family::Scaled);
            for lookahead in [true, false] {
                best_energy = None;
                for &need in &tiers[..tier_count] {
                    let Some(planes) = phi.safe_half_spaces(need) else {
                        return brake(unchecked);
                    };
                    // The worst normalised facet value over the hold (≥ 0: every
                    // position stays in the shrunk set), or −∞ when a depth reaches 0.
                    let position = |a: VecN<N>| -> Real {
                        let mut worst = mixed_worst(&planes, starts, velocity, a, h);
                        for x in starts {
                            for d in planes.depths() {
                                if least_after_start(d.along(*x, velocity, a), h) <= 0.0 {
                                    return Real::NEG_INFINITY;
                                }
                            }
                            for f in planes.facets() {
                                let q = f.along(*x, velocity, a);
                                let slack = least_after_start(q, h) - q[0].min(0.0);
                                worst = worst.min(slack / f.linear.norm().max(Real::MIN_POSITIVE));
                            }
                        }
                        worst
                    };
                    // The preference: the brake held over the next frame, from where
                    // this hold ends, keeps the positions too (so that the next frame
                    // has a safe command); a preference, not a requirement.
                    // For a stop, the same question about a stop in time h (the
                    // gentlest) over the next frame.
                    let next_after = |a: VecN<N>| -> bool {
                        let v_end = velocity + a * h;
                        let a_brake = if stopping {
                            -v_end / h
                        } else {
                            acceleration(gravity - law.damping() * v_end)
                        };
                        let ends: [VecN<N>; MAX_ESTIMATES] = core::array::from_fn(|k| {
                            starts
                                .get(k)
                                .map_or(VecN::<N>::zeros(), |x| x + velocity * h + a * (0.5 * h * h))
                        });
                        starts.iter().all(|x| {
                            let end = x + velocity * h + a * (0.5 * h * h);
                            planes
                                .depths()
                                .iter()
                                .all(|d| least_after_start(d.along(end, v_end, a_brake), h) > 0.0)
                                && planes.facets().iter().all(|f| {
                                    let q = f.along(end, v_end, a_brake);
                                    least_after_start(q, h) >= f.at(*x).min(0.0)
                                })
                        }) && mixed_worst(&planes, &ends[..starts.len()], v_end, a_brake, h) >= 0.0
                    };
                    let members: &mut dyn Iterator<Item = Candidate> = match family {
                        Family::Scaled => &mut scaled.clone(),
                        Family::FullStop => &mut stops(0, 1),
                        Family::Stops(from) => &mut stops(from, STOP_TIMES),
                    };
                    for candidate in members {
                        let force = force_of(candidate);
                        let a = acceleration(force);
                        if !(force.iter().chain(a.iter()).all(|c| c.is_finite())) {
                            continue;
                        }
                        let worst = position(a);
                        if worst >= 0.0 && lookahead && !next_after(a) {
                            continue;
                        }
                        if worst < 0.0 {
                            best_violation = best_violation.max(worst);
                            continue;
                        }
                        let hold = Hold {
                            starts,
                            velocity,
                            acceleration: a,
                        };
                        let energy = if certified {
                            bounds.stays_below(&hold, h, level)
                        } else {
                            let v_end = velocity + a * h;
                            let rises = starts.iter().any(|x| {
                                let end = x + velocity * h + a * (0.5 * h * h);
                                match (energy_at(*x, velocity), energy_at(end, v_end)) {
                                    (Ok(now), Ok(then)) => then > now,
                                    (Err(_), _) => false,
                                    (Ok(_), Err(_)) => true,
                                }
                            });
                            if rises {
                                Err(Real::INFINITY)
                            } else {
                                Ok(())
                            }
                        };
                        match energy {
                            Ok(()) => {
                                let (factor, stop) = factor_of(candidate);
                                return Shielded {
                                    command: force,
                                    factor,
                                    kept: need,
                                    event: None,
                                    stop,
                                };
                            }
                            Err(bound) => {
                                if best_energy.is_none_or(|(b, ..)| bound < b) {
                                    best_energy = Some((bound, force, candidate, need));
                                }
                            }
                        }
                    }
                    if best_energy.is_some() {
                        // Some command keeps the positions at this tier: the weaker
                        // tier cannot do better on the energy.
                        break;
                    }
                }
            }
            if best_energy.is_some() {
                break 'family;
            }
        }
        if let Some((bound, force, candidate, need)) = best_energy {
            let (factor, stop) = factor_of(candidate);
            return Shielded {
                command: force,
                factor,
                kept: need,
                event: certified.then_some(ShieldEvent::EnergyNotKept { bound, level }),
                stop,
            };
        }
        // Nothing keeps the positions: brake (damping and gravity
        // compensation only), and say how far the best candidate would have
        // gone out.
        brake(Some(ShieldEvent::NoSafeCommand {
            violation: best_violation,
        }))
    }
}
