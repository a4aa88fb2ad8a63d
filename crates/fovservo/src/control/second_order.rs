//! Second-order NF controller for a fully actuated Lagrangian plant, and its
//! energy certificate (§4, footnote 1).
//!
//! ```text
//! plant   M(q) q̈ + C(q, q̇) q̇ + g(q) = τ
//! law     τ = −α ∇_q φ(q) − B q̇ + g(q),      ∇_q φ = J_fkᵀ Dcᵀ ∇φ̃
//! energy  E = α φ(q) + ½ q̇ᵀ M(q) q̇,         dE/dt = −q̇ᵀ B q̇ ≤ 0   (Ṁ − 2C skew)
//! ```
//!
//! Since φ ≤ E/α along the motion, **a start with `E(0) < α` can never reach
//! the FOV boundary φ = 1**. The largest safe start speed in a direction `d`
//! (unit) is `sqrt(2 α (1 − φ(q)) / dᵀ M d)`.
//!
//! **Shaping** ([`SecondOrder::with_shaping`]): the same law on a potential
//! `P(φ)` with `P' = (1 + c√φ)` (times the barrier's `1/(1 + ε − φ)`), so
//! that the push grows away from the goal; the factor is 1 at the goal, which
//! keeps the local rate there, and the energy `αP(φ) + ½q̇ᵀMq̇` still never rises.
//!
//! **Shaped damping** ([`SecondOrder::with_shaped_damping`]): the damping
//! grows with the push, `B(φ) = √(1 + c√φ) B`, aiming to keep the goal's
//! damping ratio where the shaping stiffens the law; any positive definite
//! damping keeps `dE/dt = −q̇ᵀB(φ)q̇ ≤ 0`.
//!
//! A torque limit scales the whole torque (gravity compensation included);
//! the energy argument then no longer holds exactly, which the simulator
//! reports.

use crate::camera_map::CameraMap;
use crate::control::saturate;
use crate::control::Mechanism;
use crate::error::{self, Error};
use crate::math::{MatN, Real, VecN};
use crate::nav::{NavigationFunction, Pullback};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The ε of the barrier potential ψ = ln((1 + ε)/(1 + ε − φ)).
pub const BARRIER_EPSILON: Real = 1e-7;

/// `τ = −α ∇_q φ − B q̇ + g(q)`.
///
/// # Example
/// ```
/// use fovservo::{BoxNf, Fov, Mat2, PointMass, Pullback, Rig, SecondOrder, Vec2};
/// let rig = Rig::orthogonal(1.0, Fov::new(-0.5, 0.5)?)?;
/// let nf = BoxNf::new([-0.5, -0.5], [0.5, 0.5], Mat2::identity(), Vec2::new(0.1, -0.2))?;
/// let phi = Pullback::new(rig, nf)?;
/// let law = SecondOrder::new(1.0, Mat2::identity(), None)?;
/// let mass = PointMass::new(1.0, Vec2::zeros())?;
/// let q = Vec2::new(0.2, 0.7);
/// let cert = law.certificate(&phi, &mass, q, Vec2::new(0.1, 0.0))?;
/// assert!(cert.holds());
/// let vmax = law.max_safe_speed(&phi, &mass, q, Vec2::new(1.0, 0.0))?;
/// assert!(!law.certificate(&phi, &mass, q, Vec2::new(1.01 * vmax, 0.0))?.holds());
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrder<const N: usize = 2> {
    alpha: Real,
    damping: MatN<N>,
    torque_limit: Option<VecN<N>>,
    barrier: bool,
    shaping: Real,
    shaped_damping: bool,
}

/// The energy certificate of a start `(q, q̇)`: safe when `E < α`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Certificate {
    /// `φ(q)`.
    pub phi: Real,
    /// `E = α φ + ½ q̇ᵀ M q̇`.
    pub energy: Real,
    /// The level `α` that E must stay below.
    pub level: Real,
}

impl Certificate {
    /// Whether `E < α`.
    pub fn holds(&self) -> bool {
        self.energy < self.level
    }

    /// `α − E` (positive when it holds).
    pub fn margin(&self) -> Real {
        self.level - self.energy
    }
}

impl<const N: usize> SecondOrder<N> {
    /// The law with NF gain `α > 0`, damping B (symmetric positive definite)
    /// and optional per-axis torque limits.
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NotSymmetric`], [`Error::NotPositiveDefinite`].
    pub fn new(alpha: Real, damping: MatN<N>, torque_limit: Option<VecN<N>>) -> Result<Self, Error> {
        error::positive("alpha", alpha)?;
        super::symmetric_positive_definite("damping", &damping)?;
        error::each_positive_if_given("torque limit", torque_limit)?;
        Ok(Self {
            alpha,
            damping,
            torque_limit,
            barrier: false,
            shaping: 0.0,
            shaped_damping: false,
        })
    }

    /// α.
    pub fn alpha(&self) -> Real {
        self.alpha
    }

    /// B.
    pub fn damping(&self) -> MatN<N> {
        self.damping
    }

    /// The torque limits.
    pub fn torque_limit(&self) -> Option<VecN<N>> {
        self.torque_limit
    }

    /// The torque from a precomputed `∇_q P` (the potential's gradient,
    /// [`SecondOrder::gradient_scale`] × `∇_q φ`) and gravity force, with
    /// the damping B ([`SecondOrder::damping`]; for the shaped damping use
    /// [`SecondOrder::torque_at`]).
    ///
    /// # Errors
    /// [`Error::NotRepresentable`] when the torque overflows (a velocity near
    /// `f64::MAX`), [`Error::NonFinite`] for non-finite inputs.
    pub fn torque_from(&self, grad_q: VecN<N>, q_dot: VecN<N>, gravity: VecN<N>) -> Result<VecN<N>, Error> {
        for v in grad_q.iter().chain(q_dot.iter()).chain(gravity.iter()) {
            error::finite("torque input", *v)?;
        }
        let tau = saturate::per_axis(
            -grad_q * self.alpha - self.damping * q_dot + gravity,
            self.torque_limit,
        );
        if tau.iter().all(|v| v.is_finite()) {
            Ok(tau)
        } else {
            Err(Error::NotRepresentable { what: "the torque" })
        }
    }

    /// `τ = −α P'(φ) ∇_q φ − B(φ) q̇ + g` from `φ(q)`, `∇_q φ` and the gravity
    /// force: the law's torque with its shaping and, when on, its shaped
    /// damping ([`SecondOrder::damping_at`]); scaled to the torque limits.
    ///
    /// # Errors
    /// As [`SecondOrder::torque_from`]; [`Error::NonFinite`] for a
    /// non-finite φ.
    #[inline(always)]
    pub fn torque_at(
        &self,
        phi: Real,
        grad_phi_q: VecN<N>,
        q_dot: VecN<N>,
        gravity: VecN<N>,
    ) -> Result<VecN<N>, Error> {
        error::finite("phi", phi)?;
        let grad_q = grad_phi_q * self.gradient_scale(phi);
        if self.shaped_damping {
            self.held_at(phi).torque_from(grad_q, q_dot, gravity)
        } else {
            self.torque_from(grad_q, q_dot, gravity)
        }
    }

    /// The same law on the barrier potential (on) or on φ itself (off, the
    /// default):
    ///
    /// ```text
    /// ψ = ln((1 + ε)/(1 + ε − φ)),   ε = BARRIER_EPSILON = 1e-7
    /// τ = −α ∇ψ − B q̇ + g = −α ∇φ/(1 + ε − φ) − B q̇ + g,     E = α ψ + ½ q̇ᵀ M q̇
    /// ```
    ///
    /// ψ is an increasing function of φ, 0 at the goal (with Hessian
    /// `∇²φ/(1 + ε)` there) and `ln(1 + 1/ε) ≈ 16.1` on the FOV boundary, so it
    /// is an NF of the same set and `dE/dt = −q̇ᵀBq̇ ≤ 0` keeps every start
    /// with `E < α ψ(1)` in view — every start at rest. Where φ is flat near
    /// the boundary the push is up to `1/ε` times the plain law's, so the
    /// motion does not stall there; ε bounds it so that a start next to the
    /// boundary is not thrown across the set. Torque limits break the
    /// argument as for the plain law.
    pub fn with_barrier(self, barrier: bool) -> Self {
        Self { barrier, ..self }
    }

    /// Whether the barrier potential is used.
    pub fn barrier(&self) -> bool {
        self.barrier
    }

    /// The potential the law descends: φ, or ψ with the barrier, with the
    /// shaping of [`SecondOrder::with_shaping`] (`P(φ) = ∫₀^φ P'(s) ds`):
    ///
    /// ```text
    /// plain     P = φ + (2c/3) φ^{3/2}
    /// barrier   P = ln(a/(a − φ)) + c (√a ln((√a + √φ)²/(a − φ)) − 2√φ),   a = 1 + ε
    /// ```
    pub fn potential(&self, phi: Real) -> Real {
        let c = self.shaping;
        let r = phi.max(0.0).sqrt();
        if self.barrier {
            let a = 1.0 + BARRIER_EPSILON;
            let room = a - phi;
            let base = (a / room).ln();
            if c == 0.0 {
                return base;
            }
            let sa = a.sqrt();
            base + c * (sa * ((sa + r) * (sa + r) / room).ln() - 2.0 * r)
        } else {
            phi + c * (2.0 / 3.0) * phi.max(0.0) * r
        }
    }

    /// `dP/dφ = (1 + c√φ) w(φ)`, `w = 1`, or `1/(1 + ε − φ)` with the barrier
    /// (∇P = this × ∇φ); c the shaping (0 by default).
    pub fn gradient_scale(&self, phi: Real) -> Real {
        let shape = 1.0 + self.shaping * phi.max(0.0).sqrt();
        if self.barrier {
            shape / (1.0 + BARRIER_EPSILON - phi)
        } else {
            shape
        }
    }

    shaping_methods! {
        /// The law with the potential shaped by `c ≥ 0` (0, the default, is the
        /// unshaped law):
        ///
        /// ```text
        /// P'(φ) = (1 + c√φ) w(φ),   w = 1, or 1/(1 + ε − φ) with the barrier
        /// τ = −α P'(φ) ∇_q φ − B q̇ + g,      E = α P(φ) + ½ q̇ᵀ M q̇
        /// ```
        ///
        /// (P in closed form: [`SecondOrder::potential`].) Near the goal
        /// `φ ≈ ½ δxᵀHδx`, so √φ grows like the distance to the goal and the
        /// force like its square away from it — the hardening of the classical
        /// force `−λ J⁺e`, whose `J⁺` grows with depth — while the NF force
        /// `−α Dcᵀ∇φ̃` alone softens with depth. Measured on `paper-case1`
        /// (docs/compare.md): c = 8 brings the median time to converge from
        /// 7.42 s to below the classical PD law's at the same local rate.
        ///
        /// # What is proven
        /// - *P∘φ is a navigation function of the same safe set, with the same
        ///   critical points and the same Hessian at the goal.* P is continuous
        ///   and strictly increasing on \[0, 1\] (`P' ≥ w > 0`), `P(0) = 0`, so
        ///   `{P∘φ < P(1)} = {φ < 1}` and every sublevel set of P∘φ is one of φ.
        ///   `∇(P∘φ) = P'(φ)∇φ` with `P' > 0`: the critical points are φ's;
        ///   at one with φ > 0, `∇²(P∘φ) = P'(φ)∇²φ` (∇φ = 0), the same
        ///   non-degeneracy and index. At the goal,
        ///   `P(φ) = w(0)(φ + (2c/3)φ^{3/2}) + O(φ²)` and `φ^{3/2} = O(‖δx‖³)`;
        ///   its second derivative `(3/2)√φ ∇²φ + (3/4)∇φ∇φᵀ/√φ` is `O(‖δx‖)`
        ///   (‖∇φ‖² = O(φ)), so P∘φ is C² with `∇²(P∘φ)(x*) = w(0)∇²φ(x*)`, the
        ///   unshaped law's (`w(0) = 1`, or `1/(1 + ε)` with the barrier).
        /// - *The linearisation at the goal is the unshaped law's*: the stiffness
        ///   is `α w(0) H`, as without shaping, the damping B is unchanged, so the local
        ///   frequencies, the critical damping and every law `compare` tunes to
        ///   them are unchanged.
        /// - *The energy argument holds as for φ*: `dE/dt = α P'(φ)∇φᵀq̇ +
        ///   q̇ᵀ(τ − Cq̇ − g) = −q̇ᵀBq̇ ≤ 0` (Ṁ − 2C skew), so `P(φ(t)) ≤ E(0)/α`
        ///   and a start with `E(0) < α P(1)` never reaches φ = 1; every start at
        ///   rest inside is certified (`P(φ₀) < P(1)`), and
        ///   [`SecondOrder::certifying_alpha`] certifies every start with finite
        ///   speed, with this P.
        /// - *Solutions exist and are unique*: √φ is Lipschitz on the safe set
        ///   (`‖∇√φ‖ = ‖∇φ‖/(2√φ) ≤ (sup ‖∇²φ‖/2)^{1/2}` for φ ≥ 0, C²), so the
        ///   torque is locally Lipschitz in (q, q̇).
        ///
        /// A torque limit breaks the energy argument as for the unshaped law;
        /// a larger c makes saturation likelier.
        ;
        /// The shaping c (0: none).
    }

    /// The law with the damping shaped with the push (on) or constant (off,
    /// the default):
    ///
    /// ```text
    /// B(φ) = √(1 + c√φ) B,     τ = −α P'(φ) ∇_q φ − B(φ) q̇ + g,     E = α P(φ) + ½ q̇ᵀ M q̇
    /// ```
    ///
    /// with c the shaping ([`SecondOrder::with_shaping`]). The shaping makes
    /// the push `1 + c√φ` times the unshaped one away from the goal; a
    /// damping critical for a stiffness K scales as √K, so this factor aims to
    /// keep the damping ratio of the goal's linearisation where the push has
    /// grown, instead of leaving the far field underdamped. With c = 0 the
    /// factor is 1 and the law is the plain one.
    ///
    /// # What is proven
    /// - *The energy argument holds as with B*: `B(φ)` is symmetric
    ///   positive definite (a factor ≥ 1 times B), so `dE/dt = α P'(φ)∇φᵀq̇ +
    ///   q̇ᵀ(τ − Cq̇ − g) = −q̇ᵀB(φ)q̇ ≤ 0` (Ṁ − 2C skew): every certificate of
    ///   the law with constant B ([`SecondOrder::certificate`],
    ///   [`SecondOrder::certifying_alpha`]) holds unchanged, and
    ///   `dE/dt = 0` only where `q̇ = 0`, so LaSalle's argument leaves the
    ///   same invariant set (the critical points of φ).
    /// - *The linearisation at the goal is the constant-damping law's*:
    ///   `B(φ) q̇ = B q̇ + O(‖δx‖ ‖q̇‖)` (√φ = O(‖δx‖)), a second-order term, so
    ///   the local frequencies, the critical damping and every law `compare`
    ///   tunes to them are unchanged.
    /// - *Solutions exist and are unique*: √φ is Lipschitz on the safe set
    ///   ([`SecondOrder::with_shaping`]) and √ is Lipschitz on \[1, ∞), so
    ///   the factor, and the torque, are locally Lipschitz in (q, q̇).
    ///
    /// The factor's √ is a motivation (the stiffness away from the goal is
    /// `P'∇²φ + P''∇φ∇φᵀ` and M(q) changes), not part of the proof; measured
    /// on `arm-case1` in docs/compare.md. A torque limit breaks the energy
    /// argument as for the unshaped law (and LaSalle's step, q̇ = 0 only at a
    /// critical point, needs the torque unsaturated); a larger damping makes
    /// saturation likelier.
    ///
    /// A sampled camera holds the torque between frames:
    /// [`SecondOrder::held_at`] is the law whose constant damping is the
    /// frame's `B(φ)`, which the shield checks the held motion with; the
    /// scenario's check that a held damping cannot reverse the velocity in a
    /// frame takes the largest, `B(1) = √(1 + c) B`. A dropped frame's brake
    /// (`Servo::fallback`) damps with B itself: also dissipative.
    pub fn with_shaped_damping(self, on: bool) -> Self {
        Self {
            shaped_damping: on,
            ..self
        }
    }

    /// Whether the damping is shaped with the push.
    pub fn shaped_damping(&self) -> bool {
        self.shaped_damping
    }

    /// The damping's factor at φ: `√(1 + c√φ)` with the shaped damping, else 1.
    pub fn damping_scale(&self, phi: Real) -> Real {
        if self.shaped_damping {
            (1.0 + self.shaping * phi.max(0.0).sqrt()).sqrt()
        } else {
            1.0
        }
    }

    /// The damping at φ: `B(φ) = damping_scale(φ) B`.
    pub fn damping_at(&self, phi: Real) -> MatN<N> {
        // The factor is exactly 1 when off, and B × 1 is B to the bit.
        self.damping * self.damping_scale(phi)
    }

    /// The law with its damping held at `B(φ)` ([`SecondOrder::damping_at`]),
    /// the shaped damping off: what a torque computed at φ and held over a
    /// camera frame applies. Itself when the shaped damping is off.
    pub fn held_at(&self, phi: Real) -> Self {
        Self {
            damping: self.damping_at(phi),
            shaped_damping: false,
            ..*self
        }
    }

    /// The least gain that certifies a start, `α' = max(α, (1 + margin) K / (P(1) − P(φ₀)))`
    /// with `K = ½ q̇ᵀMq̇` the start's kinetic energy and P the potential (φ,
    /// or ψ with the barrier); `None` when `φ₀ ≥ 1` (no gain certifies a
    /// start on or beyond the boundary) or the inputs are not finite.
    ///
    /// # What is proven (the energy argument with a per-start α)
    /// α' is chosen once, before the motion, and then held: the law
    /// `τ = −α'∇P − B'q̇ + g` with any positive definite B' has the energy
    /// `E' = α'P(φ) + ½q̇ᵀMq̇`, and `dE'/dt = −q̇ᵀB'q̇ ≤ 0` (Ṁ − 2C skew), the
    /// same argument as for α. By construction `E'(0) = α'P(φ₀) + K <
    /// α'P(1)` whenever `K > 0` (and `α' = α` already certifies a start with
    /// `E(0) < αP(1)`, in particular every start at rest inside), so
    /// `P(φ(t)) ≤ E'(t)/α' < P(1)` for all t: **every start inside the safe
    /// set with finite speed is certified, in continuous time, without torque
    /// saturation.** A torque limit scales the whole torque and breaks the
    /// argument for any α (the simulator reports exits among certified
    /// starts); a larger α' makes saturation likelier, so under a torque
    /// limit this is a certificate of the unsaturated law only.
    pub fn certifying_alpha(&self, phi: Real, kinetic: Real, margin: Real) -> Option<Real> {
        if !(phi.is_finite() && kinetic.is_finite() && margin.is_finite())
            || phi >= 1.0
            || kinetic < 0.0
            || margin < 0.0
        {
            return None;
        }
        let room = self.potential(1.0) - self.potential(phi);
        if room.is_nan() || room <= 0.0 {
            return None;
        }
        let needed = (1.0 + margin) * kinetic / room;
        needed.is_finite().then(|| self.alpha.max(needed))
    }

    /// The same law with gain `alpha` and the damping scaled by
    /// `sqrt(alpha / α)`, so that a damping critical at the goal (B ∝ √α,
    /// [`SecondOrder`] docs) stays critical.
    ///
    /// # Errors
    /// As [`SecondOrder::new`].
    pub fn with_alpha(&self, alpha: Real) -> Result<Self, Error> {
        error::positive("alpha", alpha)?;
        let scaled = Self::new(
            alpha,
            self.damping * (alpha / self.alpha).sqrt(),
            self.torque_limit,
        )?;
        Ok(Self {
            alpha: scaled.alpha,
            damping: scaled.damping,
            ..*self
        })
    }

    /// The certificate from `φ(q)` and the kinetic energy `½ q̇ᵀ M q̇`.
    pub fn certificate_from(&self, phi: Real, kinetic: Real) -> Certificate {
        Certificate {
            phi,
            energy: self.alpha * self.potential(phi) + kinetic,
            level: self.alpha * self.potential(1.0),
        }
    }
}

/// The law on a mechanism with `N` joints whose feature lives in a task
/// space of dimension `T` (`T = N` for the point masses and the planar arm;
/// `T = 3, N = 7` for the Panda in the stereo rig). Nothing in the energy
/// argument uses `T = N`: `∇_q φ = J_fkᵀ ∇_x φ` is the gradient of the
/// pulled-back function `φ ∘ fk` on joint space whatever the shapes.
impl<const N: usize> SecondOrder<N> {
    /// `∇_q φ(q) = J_fkᵀ ∇_x φ` and `φ(q)`.
    ///
    /// # Errors
    /// As [`Pullback::evaluate`].
    pub fn joint_gradient<const T: usize, F: NavigationFunction<T>, C: CameraMap<T>, M: Mechanism<T, N>>(
        phi: &Pullback<F, C, T>,
        mechanism: &M,
        q: VecN<N>,
    ) -> Result<(Real, VecN<N>), Error> {
        let at = phi.evaluate(mechanism.feature_point(q))?;
        Ok((at.phi, mechanism.feature_jacobian(q).transpose() * at.grad_task))
    }

    /// `τ = −α P'(φ) ∇_q φ − B(φ) q̇ + g(q)` ([`SecondOrder::torque_at`]),
    /// scaled to the torque limits.
    ///
    /// # Errors
    /// As [`Pullback::evaluate`].
    pub fn torque<const T: usize, F: NavigationFunction<T>, C: CameraMap<T>, M: Mechanism<T, N>>(
        &self,
        phi: &Pullback<F, C, T>,
        mechanism: &M,
        q: VecN<N>,
        q_dot: VecN<N>,
    ) -> Result<VecN<N>, Error> {
        let (value, grad_q) = Self::joint_gradient(phi, mechanism, q)?;
        self.torque_at(value, grad_q, q_dot, mechanism.gravity(q))
    }

    /// The energy certificate of a start `(q, q̇)`.
    ///
    /// # Errors
    /// As [`Pullback::evaluate`] (a start outside the safe set has none).
    pub fn certificate<const T: usize, F: NavigationFunction<T>, C: CameraMap<T>, M: Mechanism<T, N>>(
        &self,
        phi: &Pullback<F, C, T>,
        mechanism: &M,
        q: VecN<N>,
        q_dot: VecN<N>,
    ) -> Result<Certificate, Error> {
        let value = phi.value(mechanism.feature_point(q))?;
        let kinetic = 0.5 * q_dot.dot(&(mechanism.mass_matrix(q) * q_dot));
        Ok(self.certificate_from(value, kinetic))
    }

    /// The largest start speed along `direction` for which the certificate
    /// holds: `sqrt(2α(1 − φ)/dᵀMd)` with `d` the unit direction
    /// (`sqrt(2α(ψ(1) − ψ(φ))/dᵀMd)` with the barrier).
    ///
    /// # Errors
    /// As [`Pullback::evaluate`]; [`Error::NotPositive`] for a zero direction.
    pub fn max_safe_speed<const T: usize, F: NavigationFunction<T>, C: CameraMap<T>, M: Mechanism<T, N>>(
        &self,
        phi: &Pullback<F, C, T>,
        mechanism: &M,
        q: VecN<N>,
        direction: VecN<N>,
    ) -> Result<Real, Error> {
        let n = direction.norm();
        error::positive("direction length", n)?;
        let d = direction / n;
        let value = phi.value(mechanism.feature_point(q))?;
        let inertia = d.dot(&(mechanism.mass_matrix(q) * d));
        let room = self.alpha * (self.potential(1.0) - self.potential(value));
        Ok((2.0 * room / inertia).max(0.0).sqrt())
    }
}
