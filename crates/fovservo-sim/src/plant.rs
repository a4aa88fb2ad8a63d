//! Plants: what the controller moves.
//!
//! | plant | configuration q | dynamics |
//! |---|---|---|
//! | [`Plant::Kinematic`] | the feature point x | `ẋ = u` |
//! | [`Plant::PointMass`] | the feature point x | `m ẍ = τ − c ẋ + m a` |
//! | [`Plant::Arm`] | joint angles (q1, q2) | `M(q) q̈ + C(q, q̇) q̇ + g(q) = τ` |
//!
//! The 2-link arm ([`Arm2`]) is revolute–revolute; its end effector carries
//! the feature. With `s_i = sin q_i`, `c_i = cos q_i`, `s₁₂ = sin(q1 + q2)`:
//!
//! ```text
//! fk(q)  = p₀ + R(θ₀) (l₁ (c₁, s₁) + l₂ (c₁₂, s₁₂))
//! M₁₁ = m₁lc₁² + I₁ + m₂(l₁² + lc₂² + 2 l₁ lc₂ c₂) + I₂
//! M₁₂ = m₂(lc₂² + l₁ lc₂ c₂) + I₂,   M₂₂ = m₂ lc₂² + I₂
//! h   = −m₂ l₁ lc₂ s₂,   C = [[h q̇₂, h (q̇₁ + q̇₂)], [−h q̇₁, 0]]      (Ṁ − 2C skew)
//! g(q) = −(m₁ J_c₁ᵀ + m₂ J_c₂ᵀ) a                                  a: gravity [m/s²]
//! ```

use fovservo::stereo::{Mat3, Vec3};
use fovservo::{Mat2, Mechanism, Pose2, Vec2, VecN};

/// What the closed loop needs of a plant beyond the controller's model
/// ([`Mechanism`]): its order, and the map between the feature's world
/// state and the plant's configuration (inverse kinematics for an arm).
pub trait PlantModel<const N: usize>: Mechanism<N> + Copy {
    /// 1 (kinematic, `q̇ = u`) or 2 (mechanical, driven by a torque).
    fn order(&self) -> u8;
    /// The configuration that puts the feature at a world point (`None`
    /// where none does).
    fn configuration(&self, point_in_world: VecN<N>) -> Option<VecN<N>>;
    /// `q̇` for a feature velocity (`J_fk⁻¹ v`; `None` where singular).
    fn configuration_velocity(&self, q: VecN<N>, feature_velocity: VecN<N>) -> Option<VecN<N>>;
    /// The feature's world velocity `J_fk q̇`.
    fn feature_velocity(&self, q: VecN<N>, q_dot: VecN<N>) -> VecN<N>;
}

/// A planar revolute–revolute arm carrying the feature at its tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arm2 {
    /// Link lengths l₁, l₂ [m].
    pub links: [f64; 2],
    /// Link masses m₁, m₂ [kg].
    pub masses: [f64; 2],
    /// Distance of each link's centre of mass from its joint, lc₁, lc₂ [m].
    pub com: [f64; 2],
    /// Each link's moment of inertia about its centre of mass [kg m²].
    pub inertia: [f64; 2],
    /// Gravity acceleration in the world plane [m/s²].
    pub gravity: Vec2,
    /// The base: position of joint 1 and orientation θ₀ in the world.
    pub base: Pose2,
    /// The elbow branch: the sign of q2 (+1 or −1).
    pub elbow: f64,
    /// Joint limits [rad], `[[q1_min, q1_max], [q2_min, q2_max]]`.
    pub joint_limits: Option<[[f64; 2]; 2]>,
}

impl Arm2 {
    fn base_rotation(&self) -> Mat2 {
        self.base.rotation()
    }

    /// The base position p₀ in the world.
    pub fn base_point(&self) -> Vec2 {
        self.base.translation()
    }

    /// Inverse kinematics on the arm's elbow branch; `None` when out of reach.
    pub fn inverse(&self, point_in_world: Vec2) -> Option<Vec2> {
        let [l1, l2] = self.links;
        let d = self.base_rotation().transpose() * (point_in_world - self.base_point());
        let c2 = (d.norm_squared() - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(-1.0..=1.0).contains(&c2) {
            return None;
        }
        let q2 = self.elbow.signum() * c2.acos();
        let q1 = d[1].atan2(d[0]) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        Some(Vec2::new(wrap(q1), q2))
    }

    /// The Coriolis and centrifugal matrix `C(q, q̇)`.
    pub fn coriolis(&self, q: Vec2, q_dot: Vec2) -> Mat2 {
        let h = -self.masses[1] * self.links[0] * self.com[1] * q[1].sin();
        Mat2::new(h * q_dot[1], h * (q_dot[0] + q_dot[1]), -h * q_dot[0], 0.0)
    }

    /// The time derivative of the mass matrix, `Ṁ(q, q̇)`.
    pub fn mass_matrix_rate(&self, q: Vec2, q_dot: Vec2) -> Mat2 {
        let d = -self.masses[1] * self.links[0] * self.com[1] * q[1].sin() * q_dot[1];
        Mat2::new(2.0 * d, d, d, 0.0)
    }

    /// Whether `q` is inside the joint limits.
    pub fn within_limits(&self, q: Vec2) -> bool {
        match self.joint_limits {
            Some(l) => (0..2).all(|i| l[i][0] <= q[i] && q[i] <= l[i][1]),
            None => true,
        }
    }

    /// Joint accelerations `q̈ = M⁻¹ (τ − C q̇ − g)`.
    pub fn acceleration(&self, q: Vec2, q_dot: Vec2, tau: Vec2) -> Vec2 {
        let m = self.mass_matrix(q);
        let rhs = tau - self.coriolis(q, q_dot) * q_dot - self.gravity(q);
        m.cholesky().map(|c| c.solve(&rhs)).unwrap_or_else(Vec2::zeros)
    }

    /// `J_c1`, `J_c2`: the Jacobians of the links' centres of mass (world).
    fn com_jacobians(&self, q: Vec2) -> [Mat2; 2] {
        let [l1, _] = self.links;
        let [lc1, lc2] = self.com;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let r = self.base_rotation();
        [
            r * Mat2::new(-lc1 * s1, 0.0, lc1 * c1, 0.0),
            r * Mat2::new(-l1 * s1 - lc2 * s12, -lc2 * s12, l1 * c1 + lc2 * c12, lc2 * c12),
        ]
    }

    /// Potential energy `U(q) = −Σ mᵢ a·p_cᵢ` (zero at the base).
    pub fn potential(&self, q: Vec2) -> f64 {
        let [l1, _] = self.links;
        let [lc1, lc2] = self.com;
        let r = self.base_rotation();
        let u = |a: f64| Vec2::new(a.cos(), a.sin());
        let p1 = r * (u(q[0]) * lc1);
        let p2 = r * (u(q[0]) * l1 + u(q[0] + q[1]) * lc2);
        -(self.masses[0] * self.gravity.dot(&p1) + self.masses[1] * self.gravity.dot(&p2))
    }
}

fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    let w = a.rem_euclid(two_pi);
    if w > core::f64::consts::PI {
        w - two_pi
    } else {
        w
    }
}

impl Mechanism for Arm2 {
    fn feature_point(&self, q: Vec2) -> Vec2 {
        let [l1, l2] = self.links;
        let local = Vec2::new(
            l1 * q[0].cos() + l2 * (q[0] + q[1]).cos(),
            l1 * q[0].sin() + l2 * (q[0] + q[1]).sin(),
        );
        self.base_point() + self.base_rotation() * local
    }

    fn feature_jacobian(&self, q: Vec2) -> Mat2 {
        let [l1, l2] = self.links;
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        self.base_rotation() * Mat2::new(-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)
    }

    fn mass_matrix(&self, q: Vec2) -> Mat2 {
        let [l1, _] = self.links;
        let [m1, m2] = self.masses;
        let [lc1, lc2] = self.com;
        let [i1, i2] = self.inertia;
        let c2 = q[1].cos();
        let m11 = m1 * lc1 * lc1 + i1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i2;
        let m12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
        let m22 = m2 * lc2 * lc2 + i2;
        Mat2::new(m11, m12, m12, m22)
    }

    fn gravity(&self, q: Vec2) -> Vec2 {
        let [j1, j2] = self.com_jacobians(q);
        -(j1.transpose() * self.gravity * self.masses[0] + j2.transpose() * self.gravity * self.masses[1])
    }

    fn bias_force(&self, q: Vec2, q_dot: Vec2) -> Vec2 {
        self.coriolis(q, q_dot) * q_dot
    }

    fn acceleration(&self, q: Vec2, q_dot: Vec2, tau: Vec2) -> Vec2 {
        Arm2::acceleration(self, q, q_dot, tau)
    }
}

/// The plant of a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plant {
    /// `ẋ = u`.
    Kinematic,
    /// `m ẍ = τ − c ẋ + m a`.
    PointMass {
        /// m [kg].
        mass: f64,
        /// Viscous friction c [N s/m].
        friction: f64,
        /// Gravity acceleration a [m/s²].
        gravity: Vec2,
    },
    /// The 2-link arm.
    Arm(Arm2),
}

impl Plant {
    /// 1 for the kinematic plant, 2 for the mechanical ones.
    pub fn order(&self) -> u8 {
        match self {
            Plant::Kinematic => 1,
            _ => 2,
        }
    }

    /// The feature point for configuration q.
    pub fn feature_point(&self, q: Vec2) -> Vec2 {
        match self {
            Plant::Arm(a) => a.feature_point(q),
            _ => q,
        }
    }

    /// The feature's world velocity.
    pub fn feature_velocity(&self, q: Vec2, q_dot: Vec2) -> Vec2 {
        match self {
            Plant::Arm(a) => a.feature_jacobian(q) * q_dot,
            _ => q_dot,
        }
    }

    /// The configuration that puts the feature at a world point.
    pub fn configuration(&self, point_in_world: Vec2) -> Option<Vec2> {
        match self {
            Plant::Arm(a) => a.inverse(point_in_world),
            _ => Some(point_in_world),
        }
    }

    /// Configuration velocity for a feature velocity (`J_fk⁻¹ v` for the arm).
    pub fn configuration_velocity(&self, q: Vec2, feature_velocity: Vec2) -> Option<Vec2> {
        match self {
            Plant::Arm(a) => a.feature_jacobian(q).lu().solve(&feature_velocity),
            _ => Some(feature_velocity),
        }
    }

    /// `M(q)` (identity·m for the point mass; identity for the kinematic plant).
    pub fn mass_matrix(&self, q: Vec2) -> Mat2 {
        match self {
            Plant::Kinematic => Mat2::identity(),
            Plant::PointMass { mass, .. } => Mat2::identity() * *mass,
            Plant::Arm(a) => a.mass_matrix(q),
        }
    }

    /// `g(q)`, the generalised gravity force (zero for the kinematic plant).
    pub fn gravity(&self, q: Vec2) -> Vec2 {
        match self {
            Plant::Kinematic => Vec2::zeros(),
            Plant::PointMass { mass, gravity, .. } => -gravity * *mass,
            Plant::Arm(a) => Mechanism::gravity(a, q),
        }
    }

    /// `J_fk(q)`.
    pub fn feature_jacobian(&self, q: Vec2) -> Mat2 {
        match self {
            Plant::Arm(a) => a.feature_jacobian(q),
            _ => Mat2::identity(),
        }
    }

    /// The velocity-dependent forces the model knows: `C(q, q̇) q̇` for the
    /// arm, viscous friction `c q̇` for the point mass (computed torque
    /// cancels them).
    pub fn bias_force(&self, q: Vec2, q_dot: Vec2) -> Vec2 {
        match self {
            Plant::Kinematic => Vec2::zeros(),
            Plant::PointMass { friction, .. } => q_dot * *friction,
            Plant::Arm(a) => a.coriolis(q, q_dot) * q_dot,
        }
    }

    /// Configuration acceleration under torque τ (second-order plants).
    pub fn acceleration(&self, q: Vec2, q_dot: Vec2, tau: Vec2) -> Vec2 {
        match self {
            Plant::Kinematic => Vec2::zeros(),
            Plant::PointMass {
                mass,
                friction,
                gravity,
            } => (tau - q_dot * *friction) / *mass + gravity,
            Plant::Arm(a) => a.acceleration(q, q_dot, tau),
        }
    }
}

/// The plant as a core [`Mechanism`] (for the second-order law).
impl Mechanism for Plant {
    fn feature_point(&self, q: Vec2) -> Vec2 {
        Plant::feature_point(self, q)
    }
    fn feature_jacobian(&self, q: Vec2) -> Mat2 {
        Plant::feature_jacobian(self, q)
    }
    fn mass_matrix(&self, q: Vec2) -> Mat2 {
        Plant::mass_matrix(self, q)
    }
    fn gravity(&self, q: Vec2) -> Vec2 {
        Plant::gravity(self, q)
    }
    fn bias_force(&self, q: Vec2, q_dot: Vec2) -> Vec2 {
        Plant::bias_force(self, q, q_dot)
    }
    fn acceleration(&self, q: Vec2, q_dot: Vec2, tau: Vec2) -> Vec2 {
        Plant::acceleration(self, q, q_dot, tau)
    }
}

impl PlantModel<2> for Plant {
    fn order(&self) -> u8 {
        Plant::order(self)
    }
    fn configuration(&self, point_in_world: Vec2) -> Option<Vec2> {
        Plant::configuration(self, point_in_world)
    }
    fn configuration_velocity(&self, q: Vec2, feature_velocity: Vec2) -> Option<Vec2> {
        Plant::configuration_velocity(self, q, feature_velocity)
    }
    fn feature_velocity(&self, q: Vec2, q_dot: Vec2) -> Vec2 {
        Plant::feature_velocity(self, q, q_dot)
    }
}

/// The plant of a 3-D scenario: the feature point itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StereoPlant {
    /// `Ẋ = u`.
    Kinematic,
    /// `m Ẍ = τ − c Ẋ + m a`.
    PointMass {
        /// m [kg].
        mass: f64,
        /// Viscous friction c [N s/m].
        friction: f64,
        /// Gravity acceleration a [m/s²], in the world.
        gravity: Vec3,
    },
}

impl StereoPlant {
    /// The mass (1 for the kinematic plant).
    pub fn mass(&self) -> f64 {
        match self {
            StereoPlant::Kinematic => 1.0,
            StereoPlant::PointMass { mass, .. } => *mass,
        }
    }

    /// The force that cancels gravity, `−m a`.
    pub fn gravity_force(&self) -> Vec3 {
        match self {
            StereoPlant::Kinematic => Vec3::zeros(),
            StereoPlant::PointMass { mass, gravity, .. } => -gravity * *mass,
        }
    }
}

/// The plant as the controller's model (`q = X`, `J_fk = I`).
impl Mechanism<3> for StereoPlant {
    fn feature_point(&self, q: Vec3) -> Vec3 {
        q
    }
    fn feature_jacobian(&self, _q: Vec3) -> Mat3 {
        Mat3::identity()
    }
    fn mass_matrix(&self, _q: Vec3) -> Mat3 {
        Mat3::identity() * self.mass()
    }
    fn gravity(&self, _q: Vec3) -> Vec3 {
        self.gravity_force()
    }
    fn bias_force(&self, _q: Vec3, q_dot: Vec3) -> Vec3 {
        match self {
            StereoPlant::Kinematic => Vec3::zeros(),
            StereoPlant::PointMass { friction, .. } => q_dot * *friction,
        }
    }
    /// `Ẍ = (τ − c Ẋ)/m + a` (0 for the kinematic plant).
    fn acceleration(&self, _q: Vec3, q_dot: Vec3, tau: Vec3) -> Vec3 {
        match self {
            StereoPlant::Kinematic => Vec3::zeros(),
            StereoPlant::PointMass {
                mass,
                friction,
                gravity,
            } => (tau - q_dot * *friction) / *mass + gravity,
        }
    }
}

impl PlantModel<3> for StereoPlant {
    fn order(&self) -> u8 {
        match self {
            StereoPlant::Kinematic => 1,
            StereoPlant::PointMass { .. } => 2,
        }
    }
    fn configuration(&self, point_in_world: Vec3) -> Option<Vec3> {
        Some(point_in_world)
    }
    fn configuration_velocity(&self, _q: Vec3, feature_velocity: Vec3) -> Option<Vec3> {
        Some(feature_velocity)
    }
    fn feature_velocity(&self, _q: Vec3, q_dot: Vec3) -> Vec3 {
        q_dot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> Arm2 {
        Arm2 {
            links: [1.6, 1.4],
            masses: [2.0, 1.0],
            com: [0.8, 0.7],
            inertia: [2.0 * 1.6 * 1.6 / 12.0, 1.4 * 1.4 / 12.0],
            gravity: Vec2::new(-9.81, 0.0),
            base: Pose2::new(0.3, 1.6, 1.0),
            elbow: 1.0,
            joint_limits: None,
        }
    }

    /// Central-difference step [rad].
    const STEP: f64 = 1e-6;

    #[test]
    fn mass_matrix_is_spd_and_mdot_minus_2c_is_skew() {
        let a = arm();
        for (q1, q2, v1, v2) in [
            (0.1, 0.5, 1.0, -2.0),
            (2.0, -1.0, 0.3, 0.7),
            (-1.0, 2.5, -1.0, 0.2),
        ] {
            let q = Vec2::new(q1, q2);
            let qd = Vec2::new(v1, v2);
            let m = a.mass_matrix(q);
            assert!((m - m.transpose()).norm() < 1e-15);
            assert!(m.symmetric_eigen().eigenvalues.min() > 0.0);
            let n = a.mass_matrix_rate(q, qd) - a.coriolis(q, qd) * 2.0;
            assert!((n + n.transpose()).norm() < 1e-12, "{n}");
            // Ṁ against central differences along q̇.
            let fd = (a.mass_matrix(q + qd * STEP) - a.mass_matrix(q - qd * STEP)) / (2.0 * STEP);
            assert!((fd - a.mass_matrix_rate(q, qd)).norm() < 1e-7);
        }
    }

    #[test]
    fn hand_derived_values_at_a_pose() {
        // Base at the origin, θ₀ = 0, q = (0, π/2): the tip at (l1, l2).
        let a = Arm2 {
            base: Pose2::identity(),
            ..arm()
        };
        let q = Vec2::new(0.0, core::f64::consts::FRAC_PI_2);
        let tip = a.feature_point(q);
        assert!((tip - Vec2::new(1.6, 1.4)).norm() < 1e-12);
        // M11 = m1 lc1² + I1 + m2 (l1² + lc2²) + I2 at c2 = 0.
        let m = a.mass_matrix(q);
        let m11 = 2.0 * 0.64 + a.inertia[0] + 1.0 * (2.56 + 0.49) + a.inertia[1];
        assert!((m[(0, 0)] - m11).abs() < 1e-12);
        assert!((m[(0, 1)] - (0.49 + a.inertia[1])).abs() < 1e-12);
        // Gravity along −x1 (x1 up): g = ∂U/∂q, checked by central differences.
        for q in [q, Vec2::new(0.4, -1.1)] {
            let e0 = Vec2::new(STEP, 0.0);
            let e1 = Vec2::new(0.0, STEP);
            let fd = Vec2::new(
                (a.potential(q + e0) - a.potential(q - e0)) / (2.0 * STEP),
                (a.potential(q + e1) - a.potential(q - e1)) / (2.0 * STEP),
            );
            assert!((fd - Mechanism::gravity(&a, q)).norm() < 1e-6, "{fd}");
        }
    }

    #[test]
    fn inverse_kinematics_round_trips_on_the_branch() {
        let a = arm();
        for q in [Vec2::new(0.3, 0.8), Vec2::new(-2.0, 2.5), Vec2::new(2.9, 0.1)] {
            let back = a.inverse(a.feature_point(q)).unwrap();
            assert!((back - q).norm() < 1e-9, "{q} {back}");
        }
        assert!(a.inverse(Vec2::new(100.0, 0.0)).is_none());
    }
}
