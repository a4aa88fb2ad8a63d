//! The Panda's laws in joint space, side by side on the same set-up
//! ([`PandaServo`]): the NF law of [`super::servo`], classical IBVS through
//! the pseudo-inverse of the feature Jacobian, and that classical law
//! filtered by the core's CBF-QP. Each is an implementor of [`JointLaw`];
//! the closed loops of [`super::sim`] run any of them.
//!
//! ```text
//! nf         τ = −α ψ'(φ) Jᵀ Dcᵀ ∇φ̃ − ∇P − ∇L − ∇R − B q̇ + g(q)                 (super::servo)
//! classical  τ = −λ (Dc J)⁺ (y − y*) − ∇P − ∇L − ∇R − B q̇ + g(q)               (Dc J: 3 × 7, (Dc J)⁺ its Moore–Penrose inverse)
//! cbf-qp     τ = argmin ‖τ − τ_classical‖²  s.t.  (Gᵀ w_j)ᵀ τ ≥ −w_jᵀ ÿ₀ − 2γ ḣ_j − γ² h_j  on every facet j
//!            G = Dc J M⁻¹ (3 × 7), ÿ₀ the image acceleration at τ = 0          (fovservo::control::cbf, exact QP in ℝ⁷)
//! ```
//!
//! # Tuning: the same slowest local frequency at the goal
//! At the goal `q*` (at rest) both laws are linear in `δq` with the same
//! damping `B` and posture: `M δq̈ + B δq̇ + Jᵀ K_x J δq = 0` with the
//! task-space stiffness `K_x = α ∇²φ(x*)` (NF) or `λ (J Jᵀ)⁻¹` (classical:
//! `(Dc J)⁺ Dc = Jᵀ (J Jᵀ)⁻¹`). The nonzero generalised eigenvalues of
//! `(Jᵀ K_x J, M)` are those of `Λ⁻¹ K_x` with `Λ⁻¹ = J M⁻¹ Jᵀ` (the inverse
//! of the marker's operational-space inertia): the squared natural
//! frequencies of the three modes that move the marker. The classical gain
//! is set so that its slowest one equals the NF's,
//!
//! ```text
//! ω² = α λ_min(Λ⁻¹ ∇²φ(x*)),    λ = ω² / λ_min(Λ⁻¹ (J Jᵀ)⁻¹)          (at q*)
//! ```
//!
//! as the planar arm's classical PD is set to the NF's slowest frequency
//! ([`crate::tuning`]). The CBF's double pole is at the same ω, as the planar
//! and stereo `cbf-qp` controllers. No law has a torque limit (the NF law
//! has none: docs/panda.md).
//!
//! # What the CBF-QP guarantees here
//! With D = 7 torques and 5 facets the QP is feasible whenever `G` has full
//! row rank (it then reaches any ḧ), which holds wherever the feature
//! Jacobian does; without a torque box nothing else constrains it. In
//! continuous time with an exact camera a start with every `h_j ≥ 0` and
//! `ḣ_j + γ h_j ≥ 0` keeps every `h_j ≥ 0` (the core's argument, module
//! docs of `fovservo::control::cbf`); at rest inside the safe set both hold.
//! It promises no convergence. An infeasible or failed solve applies the
//! fallback `−B q̇ + g(q)` and is counted.

use fovservo::control::cbf::{exponential_barrier_rows, project};
use fovservo::control::{ImageDynamics, PolytopeNf};
use fovservo::stereo::{Mat3, Vec3};
use fovservo::{Error, Mechanism};

use super::panda::{J37, Q7};
use super::servo::PandaServo;

/// A torque law of the Panda servo, evaluated at a measured image.
pub trait JointLaw: Send + Sync {
    /// The controller's name in reports (`nf-second-order`, `classical-pd`,
    /// `cbf-qp`, as the other rigs' second-order controllers).
    fn name(&self) -> &'static str;
    /// How it is tuned, in words and numbers.
    fn tuning(&self, servo: &PandaServo) -> String;
    /// The torque at image `y` (with its Jacobian `Dc`) and joint state.
    ///
    /// # Errors
    /// [`Error`] where the law is undefined (outside the NF's domain, a
    /// singular `Dc J`, at a joint limit), [`Error::Infeasible`] for a QP
    /// with no solution.
    fn torque(&self, servo: &PandaServo, y: Vec3, dc: Mat3, q: &Q7, q_dot: &Q7) -> Result<Q7, Error>;
    /// Whether it solves an optimisation (its failed solves are counted and
    /// replaced by [`PandaServo::fallback`]).
    fn is_optimising(&self) -> bool {
        false
    }
    /// Whether the energy certificate of the NF law is this law's.
    fn has_certificate(&self) -> bool {
        false
    }
    /// Whether the sampled loop's predictive shield is this law's (the NF
    /// controller's, as the scenario shields go with the NF law in
    /// `fovservo compare`).
    fn shielded(&self) -> bool {
        false
    }
}

/// The NF law of [`PandaServo::torque_at_image`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NfLaw;

impl JointLaw for NfLaw {
    fn name(&self) -> &'static str {
        "nf-second-order"
    }
    fn tuning(&self, servo: &PandaServo) -> String {
        format!(
            "α = {} J, B = {} N m s/rad, posture {} N m/rad on joint 7, limit barrier k_l = {} in {} rad, rank barrier k_σ = {} in {} m/rad above σ_f = {} m/rad; slowest local frequency {:.4} rad/s",
            servo.law.alpha(),
            servo.law.damping()[(0, 0)],
            servo.posture_gain.max(),
            servo.limits.gain,
            servo.limits.zone,
            servo.rank.gain,
            servo.rank.zone,
            servo.rank.floor,
            goal_frequency(servo).unwrap_or(f64::NAN)
        )
    }
    #[inline]
    fn torque(&self, servo: &PandaServo, y: Vec3, dc: Mat3, q: &Q7, q_dot: &Q7) -> Result<Q7, Error> {
        servo.torque_at_image(y, dc, q, q_dot).map(|(t, _)| t)
    }
    fn has_certificate(&self) -> bool {
        true
    }
    fn shielded(&self) -> bool {
        true
    }
}

/// Classical IBVS in joint space with the NF law's posture, limit and rank
/// barriers, damping and gravity compensation ([`PandaServo::classical_torque_at_image`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassicalLaw {
    /// λ \[N m per unit of normalised image error\].
    pub gain: f64,
}

impl ClassicalLaw {
    /// The gain with the NF law's slowest local frequency at the goal
    /// (module docs).
    ///
    /// # Errors
    /// When the NF's Hessian or the mass matrix at the goal is not usable.
    pub fn tuned(servo: &PandaServo) -> Result<Self, Error> {
        let omega = goal_frequency(servo)?;
        let j = servo.panda.feature_jacobian(servo.rest);
        let jjt_inv = (j * j.transpose()).try_inverse().ok_or(Error::NotRepresentable {
            what: "(J Jᵀ)⁻¹ at the goal",
        })?;
        let per_gain = slowest_product(servo, &j, &jjt_inv)?;
        Ok(Self {
            gain: omega * omega / per_gain,
        })
    }
}

impl JointLaw for ClassicalLaw {
    fn name(&self) -> &'static str {
        "classical-pd"
    }
    fn tuning(&self, servo: &PandaServo) -> String {
        format!(
            "λ = {:.4} (the NF's slowest local frequency {:.4} rad/s), (Dc J)⁺ at the current point, the NF's B, posture, limit and rank barriers and g(q)",
            self.gain,
            goal_frequency(servo).unwrap_or(f64::NAN)
        )
    }
    #[inline]
    fn torque(&self, servo: &PandaServo, y: Vec3, dc: Mat3, q: &Q7, q_dot: &Q7) -> Result<Q7, Error> {
        servo.classical_torque_at_image(self.gain, y, dc, q, q_dot)
    }
}

/// The classical law filtered by the core's exponential CBF-QP (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CbfLaw {
    /// The nominal law.
    pub nominal: ClassicalLaw,
    /// γ \[1/s\]: the double pole of every facet's slack.
    pub rate: f64,
}

impl CbfLaw {
    /// The filter on the tuned classical law, γ = the NF's slowest local
    /// frequency.
    ///
    /// # Errors
    /// As [`ClassicalLaw::tuned`].
    pub fn tuned(servo: &PandaServo) -> Result<Self, Error> {
        Ok(Self {
            nominal: ClassicalLaw::tuned(servo)?,
            rate: goal_frequency(servo)?,
        })
    }
}

impl JointLaw for CbfLaw {
    fn name(&self) -> &'static str {
        "cbf-qp"
    }
    fn tuning(&self, _servo: &PandaServo) -> String {
        format!(
            "classical-pd (λ = {:.4}) filtered by ḧ + 2γḣ + γ²h ≥ 0 on every facet, γ = {:.4}; exact active-set QP in joint space",
            self.nominal.gain, self.rate
        )
    }
    fn torque(&self, servo: &PandaServo, y: Vec3, dc: Mat3, q: &Q7, q_dot: &Q7) -> Result<Q7, Error> {
        let nominal = self.nominal.torque(servo, y, dc, q, q_dot)?;
        let rig = servo.pullback.rig();
        let hessians = rig.image_hessians(rig.triangulate(y)?)?;
        let model = ImageDynamics::<3, 7>::new(dc, &hessians, &servo.panda, *q, *q_dot)?;
        let facets = servo.pullback.image_nf().facets();
        let rows = exponential_barrier_rows(self.rate, y, &model, &facets)?;
        Ok(project(nominal, &rows, "cbf-qp")?.point)
    }
    fn is_optimising(&self) -> bool {
        true
    }
}

/// The NF law's slowest local frequency at the goal \[rad/s\]:
/// `sqrt(α ψ'(0) λ_min(J M⁻¹ Jᵀ ∇²φ(x*)))` at q* (module docs).
///
/// # Errors
/// When the NF has no Hessian at the goal or `M(q*)` is singular.
pub fn goal_frequency(servo: &PandaServo) -> Result<f64, Error> {
    let goal = servo.pullback.goal_point();
    let h = servo.pullback.hessian(goal)?;
    let j = servo.panda.feature_jacobian(servo.rest);
    let stiffness = servo.law.alpha() * servo.law.gradient_scale(0.0);
    Ok((stiffness * slowest_product(servo, &j, &h)?).max(0.0).sqrt())
}

/// `λ_min(J M⁻¹ Jᵀ K)` for a symmetric positive definite `K`, at q*: with
/// `J M⁻¹ Jᵀ = L Lᵀ` it is `λ_min(Lᵀ K L)` (a similar symmetric matrix).
fn slowest_product(servo: &PandaServo, j: &J37, k: &Mat3) -> Result<f64, Error> {
    let m = servo.panda.mass_matrix(servo.rest);
    let m_inv = m.try_inverse().ok_or(Error::NotPositiveDefinite {
        name: "mass matrix at the goal",
        value: 0.0,
    })?;
    let a = j * m_inv * j.transpose();
    let l = a
        .cholesky()
        .ok_or(Error::NotPositiveDefinite {
            name: "J M⁻¹ Jᵀ at the goal",
            value: 0.0,
        })?
        .l();
    Ok((l.transpose() * k * l).symmetric_eigenvalues().min())
}
