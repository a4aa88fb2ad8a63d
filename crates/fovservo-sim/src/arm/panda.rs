//! The Franka Emika Panda: 7 revolute joints, from the URDF vendored in
//! `crates/fovservo-sim/data/franka_panda/` (Apache-2.0, see the LICENSE
//! there), with a marker on the flange.
//!
//! The URDF's inertias are the placeholder values its publisher ships
//! (0.1 kg m² on every axis); they are what MuJoCo loads from the same
//! file, so the comparison is like for like. The gripper and its fingers
//! are rigidly attached to link 7, fingers closed.

use fovservo::stereo::{Mat3, Vec3};
use fovservo::Mechanism;
use nalgebra::{SMatrix, SVector};

use super::chain::{Kinematics, SerialChain};
use super::urdf::{chain_from_urdf, JointLimits, UrdfError};

/// The vendored URDF's text.
pub const PANDA_URDF: &str = include_str!("../../data/franka_panda/panda.urdf");

/// The flange (URDF `panda_link8`'s origin) in link 7's frame \[m\].
pub const FLANGE: [f64; 3] = [0.0, 0.0, 0.107];

/// The joint vector.
pub type Q7 = SVector<f64, 7>;
/// A 7 × 7 matrix.
pub type M7 = SMatrix<f64, 7, 7>;
/// The marker's Jacobian (3 × 7).
pub type J37 = SMatrix<f64, 3, 7>;

/// A Panda whose marker is a point fixed in link 7.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Panda {
    /// The chain.
    pub chain: SerialChain<7>,
    /// Joint limits from the URDF.
    pub limits: [JointLimits; 7],
    /// The marker in link 7's frame \[m\].
    pub marker: Vec3,
}

impl Panda {
    /// The vendored Panda, base at the world origin, gravity `−9.81 ẑ`,
    /// marker on the flange.
    pub fn vendored() -> Self {
        // The vendored text is checked by the tests; its parse cannot fail.
        Self::from_urdf(PANDA_URDF, Vec3::new(0.0, 0.0, -9.81)).expect("the vendored Panda URDF parses")
    }

    /// A Panda from URDF text (`panda_link0` → `panda_link8`).
    ///
    /// # Errors
    /// [`UrdfError`].
    pub fn from_urdf(text: &str, gravity: Vec3) -> Result<Self, UrdfError> {
        let parsed = chain_from_urdf::<7>(text, "panda_link0", "panda_link8", gravity)?;
        Ok(Self {
            chain: parsed.chain,
            limits: parsed.limits,
            marker: Vec3::new(FLANGE[0], FLANGE[1], FLANGE[2]),
        })
    }

    /// The lower joint limits \[rad\].
    pub fn lower(&self) -> Q7 {
        Q7::from_fn(|i, _| self.limits[i].lower)
    }

    /// The upper joint limits \[rad\].
    pub fn upper(&self) -> Q7 {
        Q7::from_fn(|i, _| self.limits[i].upper)
    }

    /// The torque limits \[N m\].
    pub fn effort(&self) -> Q7 {
        Q7::from_fn(|i, _| self.limits[i].effort)
    }

    /// The link kinematics, the marker's world position and its Jacobian at once.
    #[inline]
    pub fn marker_kinematics(&self, q: &Q7) -> (Kinematics<7>, Vec3, J37) {
        let kin = self.chain.kinematics(q);
        let p = kin.frames[6].apply(self.marker);
        let j = SerialChain::<7>::point_jacobian_from(&kin, 6, p);
        (kin, p, j)
    }

    /// The marker's world position and Jacobian at once.
    #[inline]
    pub fn marker_and_jacobian(&self, q: &Q7) -> (Vec3, J37) {
        let (_, p, j) = self.marker_kinematics(q);
        (p, j)
    }

    /// The marker's Jacobian and its derivatives `∂J/∂q_k`
    /// ([`SerialChain::point_jacobian_derivatives`]).
    pub fn marker_jacobian_and_derivatives(&self, q: &Q7) -> (J37, [J37; 7]) {
        let (kin, _, j) = self.marker_kinematics(q);
        (j, SerialChain::<7>::point_jacobian_derivatives(&kin, &j))
    }

    /// A lower bound of `λ_min(M(q))` that holds at every q (proven):
    /// `μ / 4` with μ the least eigenvalue of the links' rotational inertias
    /// about their centres of mass.
    ///
    /// ```text
    /// q̇ᵀ M q̇ = Σ_i m_i |v_ci|² + ω_iᵀ I_i ω_i ≥ μ Σ_i |ω_i|²      (kinetic energy of the links)
    /// ω_i = Σ_{k ≤ i} z_k q̇_k  ⇒  z_i q̇_i = ω_i − ω_{i−1}  (ω_0 = 0, |z_i| = 1)
    /// |q̇|² = Σ_i |ω_i − ω_{i−1}|² ≤ ‖D‖² Σ_i |ω_i|²,   ‖D‖ ≤ 2     (D the difference operator)
    /// ⇒ q̇ᵀ M q̇ ≥ (μ / 4) |q̇|²
    /// ```
    ///
    /// For the vendored URDF (0.1 kg m² on every axis of every link) it is
    /// 0.025 kg m². It is the floor a sound bound of the joint
    /// accelerations under a held torque would divide by (docs/panda.md,
    /// "Why the sampled shield is not proven").
    pub fn mass_matrix_floor(&self) -> f64 {
        let mu = self
            .chain
            .links
            .iter()
            .map(|l| l.inertial.inertia.symmetric_eigenvalues().min())
            .fold(f64::INFINITY, f64::min);
        mu.max(0.0) / 4.0
    }

    /// Link 7's orientation in the world.
    pub fn hand_rotation(&self, q: &Q7) -> Mat3 {
        self.chain.kinematics(q).frames[6].rotation
    }
}

/// The Panda as the controller's model: `q ∈ ℝ⁷`, the marker `x ∈ ℝ³`.
impl Mechanism<3, 7> for Panda {
    #[inline]
    fn feature_point(&self, q: Q7) -> Vec3 {
        self.chain.point(&q, 6, self.marker)
    }
    #[inline]
    fn feature_jacobian(&self, q: Q7) -> J37 {
        self.marker_and_jacobian(&q).1
    }
    #[inline]
    fn mass_matrix(&self, q: Q7) -> M7 {
        self.chain.mass_matrix(&q)
    }
    #[inline]
    fn gravity(&self, q: Q7) -> Q7 {
        self.chain.gravity_force(&q)
    }
    #[inline]
    fn bias_force(&self, q: Q7, q_dot: Q7) -> Q7 {
        self.chain.coriolis_vector(&q, &q_dot)
    }
    /// `q̈ = M⁻¹ (τ − C q̇ − g)` by a Cholesky solve (zero if M is not
    /// positive definite, which the tests show it is).
    fn acceleration(&self, q: Q7, q_dot: Q7, tau: Q7) -> Q7 {
        let kin = self.chain.kinematics(&q);
        let m = self.chain.mass_matrix_from(&kin);
        let bias = self.chain.inverse_dynamics_from(&kin, &q_dot, &Q7::zeros(), true);
        m.cholesky()
            .map(|c| c.solve(&(tau - bias)))
            .unwrap_or_else(Q7::zeros)
    }
}
