//! A sampled-data safety shield for the first-order laws (kinematic plant
//! under zero-order hold).
//!
//! The paper's guarantee is for continuous time. A camera delivers frames at
//! period h, late by d frames, and the command is held between frames: one
//! held command can carry the image across the boundary. The shield scales
//! the command (never turns it) so that the *predicted* image stays inside
//! the safe image set by a margin δ.
//!
//! ```text
//! measurement  ŷ = y + e,  |e_i| ≤ ε per coordinate (noise 3σ_px/f, quantization 0.5/f)
//! estimates    x̂_j = ĉ⁻¹(ŷ + ε_j) + h Σ_{i=k−d}^{k−1} u_i,   ε_j ∈ {−ε, 0, +ε}ᴺ (9 planar, 27 stereo)
//! hold         x_j(s) = x̂_j + s σ u,  s ∈ [0, h]
//! condition    min_j dist(c(x_j(h)), ∂I) ≥ min(δ, min_j dist(c(x̂_j), ∂I))
//! command      σ* u,  σ* = the largest σ ∈ [0, 1] meeting the condition
//! ```
//!
//! The true position is the estimate from the true image, which lies in the
//! box `ŷ ± ε`; the commands applied during the latency are known exactly
//! (kinematic plant), so the true position now is one of the `x̂` of that
//! box. The shield checks its centre, faces, edges and corners (the 3ᴺ
//! points of `{−ε, 0, +ε}ᴺ`). (A first version
//! checked only the centre with a margin δ ≥ ε√2; at the depth collar of a
//! short-baseline rig, where triangulation turns 0.004 of image error into
//! half a metre of depth, the large commands there put the true end point
//! far from the predicted one, and 29% of 10⁴ starts of `sampled-case1` still
//! left the view.)
//!
//! # Why end points suffice
//! Each camera's projection `y = a/b` maps straight lines in front of it to
//! straight lines, so under a held velocity the image moves along a straight
//! segment; the stereo map `(X − δ/2, X + δ/2, Y)/Z` is projective too
//! (linear in homogeneous coordinates, invertible). The safe image set (the
//! triangle `I_ρ` of eq. 2.15, the box, or the stereo prism) shrunk by δ is
//! an intersection of half-spaces, hence convex, and a segment
//! lies in a convex set when its end points do. For the same reason the set
//! of admissible σ is an interval `[0, σ*]`, found by bisection. When an
//! estimate is already in the margin band, the shield only admits commands
//! that do not bring it closer to the boundary; an estimate of the error box
//! that lies outside (near the boundary the box can reach past it) must not
//! move further out.
//!
//! What is not covered: measurement errors beyond ε (a 3σ bound holds for
//! 99.7% of Gaussian draws per coordinate), and the box corners standing in
//! for the whole box (exact to first order in ε).

use crate::error::{self, Error};
use crate::math::{Real, Vec2, VecN};
use crate::nav::{NavigationFunction, Pullback};
use crate::stereo::StereoPullback;

/// Bisection steps for σ* (2⁻³⁰ of the command).
const BISECTIONS: usize = 30;

/// The most error-box points checked: 3ᴺ for N ≤ 3 (centre, faces, edges,
/// corners of the box `ŷ ± ε`).
const MAX_ESTIMATES: usize = 27;

/// What the shield needs of a camera map and its safe image set: both the
/// planar pullback and the stereo one. The image of a held velocity is a
/// straight segment for both (each is a projective map), which is what makes
/// the end-point check sufficient.
pub trait SafeImage<const N: usize> {
    /// `c⁻¹(y)`, if `y` triangulates.
    fn triangulate(&self, y: VecN<N>) -> Option<VecN<N>>;
    /// The signed distance of the image of `x` to the boundary of the safe
    /// image set (−∞ when the point does not project).
    fn distance(&self, x: VecN<N>) -> Real;
    /// `φ(x)`.
    ///
    /// # Errors
    /// Outside the NF's domain.
    fn value(&self, x: VecN<N>) -> Result<Real, Error>;
}

impl<F: NavigationFunction<2>> SafeImage<2> for Pullback<F> {
    fn triangulate(&self, y: Vec2) -> Option<Vec2> {
        self.rig().triangulate(y).ok()
    }
    fn distance(&self, x: Vec2) -> Real {
        match self.rig().image(x) {
            Ok(y) => self.image_nf().boundary_distance(&y),
            Err(_) => Real::NEG_INFINITY,
        }
    }
    fn value(&self, x: Vec2) -> Result<Real, Error> {
        Pullback::value(self, x)
    }
}

impl SafeImage<3> for StereoPullback {
    fn triangulate(&self, y: VecN<3>) -> Option<VecN<3>> {
        self.rig().triangulate(y).ok()
    }
    fn distance(&self, x: VecN<3>) -> Real {
        match self.rig().image(x) {
            Ok(y) => self.image_nf().boundary_distance(&y),
            Err(_) => Real::NEG_INFINITY,
        }
    }
    fn value(&self, x: VecN<3>) -> Result<Real, Error> {
        StereoPullback::value(self, x)
    }
}

/// Perturbation `k < 3ᴺ` of the measurement in units of ε: digit i of k in
/// base 3 gives coordinate i as 0, +1 or −1 (k = 0 is the centre).
fn perturbation<const N: usize>(k: usize) -> VecN<N> {
    let mut p = VecN::<N>::zeros();
    let mut rest = k;
    for i in 0..N {
        p[i] = [0.0, 1.0, -1.0][rest % 3];
        rest /= 3;
    }
    p
}

/// The position estimates of the error box (its centre, faces, edges and
/// corners, or the centre alone for an exact camera) moved by the holds
/// since the measurement, how many there are, and the smallest distance
/// among them.
type Estimates<const N: usize> = ([VecN<N>; MAX_ESTIMATES], usize, Real);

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
/// assert!(s.factor < 1.0);
/// let end = rig.image(x + s.command / 30.0)?;
/// assert!(end[1] <= 0.5 - 0.005 + 1e-9);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shield {
    hold: Real,
    error: Real,
    margin: Real,
}

/// What the shield did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shielded<const N: usize = 2> {
    /// The command to apply, `σ* u`.
    pub command: VecN<N>,
    /// σ* ∈ [0, 1].
    pub factor: Real,
}

impl Shield {
    /// A shield for hold period `h > 0` [s], measurement error bound
    /// `ε ≥ 0` per image coordinate and margin `δ ≥ 0` (normalised units).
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
        Ok(Self { hold, error, margin })
    }

    /// The measurement error bound ε.
    pub fn error(&self) -> Real {
        self.error
    }

    /// The hold period h.
    pub fn hold(&self) -> Real {
        self.hold
    }

    /// The margin δ.
    pub fn margin(&self) -> Real {
        self.margin
    }

    /// Scales a velocity command `u` (see the module doc): `y_measured` is
    /// the frame the command was computed from, `moved` the displacement the
    /// commands applied since then have made, `h Σ u_i`. A measurement that
    /// does not triangulate admits only σ = 0.
    pub fn scale_velocity<const N: usize, P: SafeImage<N>>(
        &self,
        phi: &P,
        y_measured: VecN<N>,
        moved: VecN<N>,
        u: VecN<N>,
    ) -> Shielded<N> {
        let stop = Shielded {
            command: VecN::<N>::zeros(),
            factor: 0.0,
        };
        if !u.iter().all(|c| c.is_finite()) {
            return stop;
        }
        // Signed distances: an estimate outside the safe set (the error box
        // can reach past the boundary) must at least not move further out.
        let Some((starts, count, now)) = self.estimates(phi, y_measured, moved) else {
            return stop;
        };
        let need = self.margin.min(now);
        let safe = |sigma: Real| {
            starts[..count]
                .iter()
                .all(|x| phi.distance(x + u * (sigma * self.hold)) >= need)
        };
        if safe(1.0) {
            return Shielded {
                command: u,
                factor: 1.0,
            };
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if safe(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Shielded {
            command: u * lo,
            factor: lo,
        }
    }

    fn estimates<const N: usize, P: SafeImage<N>>(
        &self,
        phi: &P,
        y_measured: VecN<N>,
        moved: VecN<N>,
    ) -> Option<Estimates<N>> {
        let all = 3usize.pow(N as u32).min(MAX_ESTIMATES);
        let count = if self.error > 0.0 { all } else { 1 };
        let mut starts = [VecN::<N>::zeros(); MAX_ESTIMATES];
        let mut now = Real::INFINITY;
        for (k, slot) in starts.iter_mut().enumerate().take(count) {
            *slot = phi.triangulate(y_measured + perturbation::<N>(k) * self.error)? + moved;
            now = now.min(phi.distance(*slot));
        }
        now.is_finite().then_some((starts, count, now))
    }

    /// The shield for a point mass under a held force (second-order NF law).
    ///
    /// ```text
    /// force      τ(σ) = σ τ_nf + τ_rest        τ_nf = −α ∇φ, τ_rest = −B q̇ + g (always in full)
    /// hold       x_j(s) = x̂_j + v s + ½ a(σ) s²,  a(σ) the plant model's acceleration under τ(σ)
    /// condition  every x_j(s), s ∈ {h/4, h/2, 3h/4, h}, keeps the margin (as for
    ///            the kinematic plant), and the predicted energy at the end of the
    ///            hold, α φ(x_j(h)) + ½ m |v + a h|², stays below α or does not
    ///            rise (for the estimates inside the safe set); with the law's
    ///            barrier the energy is α ψ(φ) + ½ m |v|² and the level α ψ(1)
    /// factor     the largest σ of {1, ½, ¼, …, 2⁻¹⁰} that meets it, else 0 (brake only)
    /// ```
    ///
    /// A parabola's image is not a segment, so the hold is checked at four
    /// points rather than at its end (this part is a check, not a proof); the
    /// energy condition keeps the certificate `E < α` from one frame to the
    /// next. Only the NF term is scaled — damping and gravity compensation are
    /// always applied in full — so a frame whose every σ fails brakes.
    #[allow(clippy::too_many_arguments)]
    pub fn scale_force<const N: usize, P: SafeImage<N>>(
        &self,
        phi: &P,
        y_measured: VecN<N>,
        moved: VecN<N>,
        velocity: VecN<N>,
        nf_force: VecN<N>,
        rest_force: VecN<N>,
        law: &crate::control::SecondOrder<N>,
        mass: Real,
        acceleration: impl Fn(VecN<N>) -> VecN<N>,
    ) -> Shielded<N> {
        let brake = Shielded {
            command: rest_force,
            factor: 0.0,
        };
        if !nf_force.iter().chain(rest_force.iter()).all(|c| c.is_finite()) {
            return brake;
        }
        let Some((starts, count, now)) = self.estimates(phi, y_measured, moved) else {
            return brake;
        };
        let need = self.margin.min(now);
        let h = self.hold;
        let safe = |sigma: Real| {
            let a = acceleration(nf_force * sigma + rest_force);
            starts[..count].iter().all(|x| {
                let inside = [0.25, 0.5, 0.75, 1.0]
                    .iter()
                    .all(|f| phi.distance(x + velocity * (f * h) + a * (0.5 * (f * h) * (f * h))) >= need);
                let end = x + velocity * h + a * (0.5 * h * h);
                let v_end = velocity + a * h;
                let kinetic = 0.5 * mass * velocity.norm_squared();
                // An estimate inside the safe set must end the hold below the
                // certified level α, or at least not gain energy; one outside
                // (the error box can reach past the boundary) is held to the
                // distance condition alone.
                let energy_ok = match phi.value(*x) {
                    Ok(p_now) => phi.value(end).is_ok_and(|p| {
                        let end = law.certificate_from(p, 0.5 * mass * v_end.norm_squared());
                        end.holds() || end.energy <= law.certificate_from(p_now, kinetic).energy
                    }),
                    Err(_) => true,
                };
                inside && energy_ok
            })
        };
        let mut sigma = 1.0;
        for _ in 0..=10 {
            if safe(sigma) {
                return Shielded {
                    command: nf_force * sigma + rest_force,
                    factor: sigma,
                };
            }
            sigma *= 0.5;
        }
        brake
    }
}
