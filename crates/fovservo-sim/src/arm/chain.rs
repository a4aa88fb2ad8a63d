//! A serial chain of revolute joints: forward kinematics, the geometric
//! Jacobian and joint-space dynamics, on nalgebra's fixed-size types (no
//! allocation per call).
//!
//! # Conventions
//! Everything is expressed in the world frame, with spatial (Plücker)
//! vectors ordered `(angular, linear)` and referred to the world origin O:
//!
//! ```text
//! joint j's twist     s_j = (z_j, p_j × z_j)       z_j axis (world), p_j a point on it
//! body velocity       v_i = Σ_{j ≤ i} s_j q̇_j
//! spatial inertia     I_i = [[Ī_i + m_i [c_i]ₓ[c_i]ₓᵀ, m_i [c_i]ₓ], [m_i [c_i]ₓᵀ, m_i 1]]
//!                     (mass m_i, centre of mass c_i, rotational inertia Ī_i about c_i)
//! ```
//!
//! * **Mass matrix** by the composite-rigid-body algorithm: the composite
//!   inertia of links `k..D` is `I^c_k = Σ_{i ≥ k} I_i`, and
//!   `M_jk = s_jᵀ I^c_k s_k` for `j ≤ k` (Featherstone, *Rigid Body Dynamics
//!   Algorithms*, §6.2, in ground coordinates).
//! * **Inverse dynamics** by the recursive Newton–Euler algorithm: with the
//!   base accelerating at `a_0 = (0, −g)` (gravity enters as a fictitious
//!   upward acceleration),
//!   `a_i = a_{i−1} + s_i q̈_i + (v_i ×ₘ s_i) q̇_i`,
//!   `f_i = I_i a_i + v_i ×* I_i v_i`, and backwards
//!   `F_i = f_i + F_{i+1}`, `τ_i = s_iᵀ F_i`.
//!   `τ(q, q̇, 0) = C(q, q̇) q̇ + g(q)` is the bias force and `τ(q, 0, 0) = g(q)`.
//!
//! The Coriolis vector the RNEA returns is the one of the Christoffel
//! symbols of `M`, so `q̇ᵀ(Ṁ − 2C)q̇ = 0` — the identity the energy argument
//! of the second-order law rests on; the tests check it (and the whole
//! matrix `Ṁ − 2C` skew for the Christoffel `C`) by finite differences.

use fovservo::stereo::{Mat3, Vec3};
use nalgebra::{SMatrix, SVector};

/// A spatial vector `(angular, linear)`.
pub type Vec6 = SVector<f64, 6>;
/// A spatial matrix.
pub type Mat6 = SMatrix<f64, 6, 6>;

/// A rigid transform: `x ↦ R x + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// R.
    pub rotation: Mat3,
    /// t \[m\].
    pub translation: Vec3,
}

impl Transform {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            rotation: Mat3::identity(),
            translation: Vec3::zeros(),
        }
    }

    /// From a translation and URDF roll–pitch–yaw angles (`R = Rz(y) Ry(p) Rx(r)`).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (sy, cy) = rpy[2].sin_cos();
        let rx = Mat3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
        let ry = Mat3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
        let rz = Mat3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
        Self {
            rotation: rz * ry * rx,
            translation: Vec3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// `self ∘ other`.
    #[inline]
    pub fn compose(&self, other: &Transform) -> Transform {
        Transform {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The image of a point.
    #[inline]
    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }
}

/// The rotation by `angle` about the unit `axis` (Rodrigues).
#[inline]
pub fn axis_angle(axis: Vec3, angle: f64) -> Mat3 {
    let (s, c) = angle.sin_cos();
    let k = skew(axis);
    Mat3::identity() + k * s + k * k * (1.0 - c)
}

/// `[a]ₓ`, the matrix of `b ↦ a × b`.
#[inline]
pub fn skew(a: Vec3) -> Mat3 {
    Mat3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// A rigid body's mass properties in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// m \[kg\].
    pub mass: f64,
    /// The centre of mass \[m\].
    pub com: Vec3,
    /// The rotational inertia about the centre of mass \[kg m²\].
    pub inertia: Mat3,
}

impl Inertial {
    /// No mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vec3::zeros(),
            inertia: Mat3::zeros(),
        }
    }

    /// The same body seen from a frame in which its own frame sits at `pose`.
    pub fn transformed(&self, pose: &Transform) -> Self {
        let r = pose.rotation;
        Self {
            mass: self.mass,
            com: pose.apply(self.com),
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// The rigid union of two bodies (parallel-axis theorem).
    pub fn combined(&self, other: &Inertial) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self {
                inertia: self.inertia + other.inertia,
                ..Self::zero()
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Inertial| {
            let d = b.com - com;
            (Mat3::identity() * d.norm_squared() - d * d.transpose()) * b.mass
        };
        Self {
            mass,
            com,
            inertia: self.inertia + shift(self) + other.inertia + shift(other),
        }
    }

    /// The spatial inertia (about the origin of the frame it is expressed in).
    #[inline]
    pub fn spatial(&self) -> Mat6 {
        let cx = skew(self.com);
        let m = self.mass;
        let mut out = Mat6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(self.inertia + cx * cx.transpose() * m));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(cx * m));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(cx.transpose() * m));
        out.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Mat3::identity() * m));
        out
    }
}

/// One revolute joint and the rigid body it moves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// The joint frame in the parent link's frame at `q = 0`.
    pub origin: Transform,
    /// The joint axis (unit) in the joint frame.
    pub axis: Vec3,
    /// The body's mass properties in the joint (= link) frame, everything
    /// rigidly attached to it included.
    pub inertial: Inertial,
}

/// A chain of `D` revolute joints on a fixed base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SerialChain<const D: usize> {
    /// The first link's parent (the base) in the world.
    pub base: Transform,
    /// The links, base to tip.
    pub links: [Link; D],
    /// Gravity acceleration in the world \[m/s²\].
    pub gravity: Vec3,
}

/// Motion cross product `v ×ₘ m`.
#[inline(always)]
fn cross_motion(v: &Vec6, m: &Vec6) -> Vec6 {
    let (w, v0) = (v.fixed_rows::<3>(0), v.fixed_rows::<3>(3));
    let (mw, mv) = (m.fixed_rows::<3>(0), m.fixed_rows::<3>(3));
    let a = w.cross(&mw);
    let b = w.cross(&mv) + v0.cross(&mw);
    Vec6::new(a[0], a[1], a[2], b[0], b[1], b[2])
}

/// Force cross product `v ×* f`.
#[inline(always)]
fn cross_force(v: &Vec6, f: &Vec6) -> Vec6 {
    let (w, v0) = (v.fixed_rows::<3>(0), v.fixed_rows::<3>(3));
    let (n, f0) = (f.fixed_rows::<3>(0), f.fixed_rows::<3>(3));
    let a = w.cross(&n) + v0.cross(&f0);
    let b = w.cross(&f0);
    Vec6::new(a[0], a[1], a[2], b[0], b[1], b[2])
}

/// The world poses, joint twists and spatial inertias at one configuration.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics<const D: usize> {
    /// Each link frame in the world.
    pub frames: [Transform; D],
    /// Each joint's twist `s_j = (z_j, p_j × z_j)`.
    pub twists: [Vec6; D],
    /// Each link's spatial inertia in world coordinates.
    pub inertias: [Mat6; D],
}

impl<const D: usize> SerialChain<D> {
    /// Forward kinematics: the link frames, joint twists and inertias.
    #[inline]
    pub fn kinematics(&self, q: &SVector<f64, D>) -> Kinematics<D> {
        let mut frames = [Transform::identity(); D];
        let mut twists = [Vec6::zeros(); D];
        let mut inertias = [Mat6::zeros(); D];
        let mut parent = self.base;
        for i in 0..D {
            let link = &self.links[i];
            let joint = parent.compose(&link.origin);
            let frame = Transform {
                rotation: joint.rotation * axis_angle(link.axis, q[i]),
                translation: joint.translation,
            };
            let z = joint.rotation * link.axis;
            let p = joint.translation;
            let pz = p.cross(&z);
            twists[i] = Vec6::new(z[0], z[1], z[2], pz[0], pz[1], pz[2]);
            inertias[i] = link.inertial.transformed(&frame).spatial();
            frames[i] = frame;
            parent = frame;
        }
        Kinematics {
            frames,
            twists,
            inertias,
        }
    }

    /// The world position of a point fixed in link `link` (0-based) at
    /// `local` in that link's frame.
    pub fn point(&self, q: &SVector<f64, D>, link: usize, local: Vec3) -> Vec3 {
        self.kinematics(q).frames[link].apply(local)
    }

    /// The linear Jacobian `∂p/∂q` (3 × D) of a point fixed in `link`:
    /// column `j ≤ link` is `z_j × (p − p_j)`, the others zero.
    pub fn point_jacobian_from(kin: &Kinematics<D>, link: usize, p: Vec3) -> SMatrix<f64, 3, D> {
        let mut j = SMatrix::<f64, 3, D>::zeros();
        for c in 0..=link.min(D - 1) {
            let s = &kin.twists[c];
            let z = Vec3::new(s[0], s[1], s[2]);
            // v(p) = v_O + ω × p = p_j × z + z × p = z × (p − p_j).
            let v = Vec3::new(s[3], s[4], s[5]) + z.cross(&p);
            j.set_column(c, &v);
        }
        j
    }

    /// The derivatives `∂J/∂q_k` (each 3 × D, k = 1..D) of the linear
    /// Jacobian `J` ([`SerialChain::point_jacobian_from`]) of a point fixed
    /// in `link`, from its columns `J_j = z_j × (p − p_j)`:
    ///
    /// ```text
    /// ∂J_j/∂q_k = z_k × J_j    (k ≤ j)        ∂J_j/∂q_k = z_j × J_k    (k > j)
    /// ```
    ///
    /// Turning joint k turns everything beyond it rigidly about `z_k`
    /// through `p_k`. For k ≤ j that carries `z_j` and `p − p_j` along,
    /// `∂z_j = z_k × z_j` and `∂(p − p_j) = z_k × (p − p_j)`, so
    /// `∂J_j = (z_k × z_j) × r + z_j × (z_k × r) = z_k × (z_j × r)` with
    /// `r = p − p_j` (the Jacobi identity). For k > j only p moves, by
    /// `J_k`, so `∂J_j = z_j × J_k`. Columns beyond `link` are zero, and so
    /// are their derivatives (both formulas give 0 there).
    pub fn point_jacobian_derivatives(
        kin: &Kinematics<D>,
        jac: &SMatrix<f64, 3, D>,
    ) -> [SMatrix<f64, 3, D>; D] {
        let axis = |c: usize| Vec3::new(kin.twists[c][0], kin.twists[c][1], kin.twists[c][2]);
        let column = |c: usize| Vec3::new(jac[(0, c)], jac[(1, c)], jac[(2, c)]);
        core::array::from_fn(|k| {
            SMatrix::<f64, 3, D>::from_fn(|row, j| {
                let v = if k <= j {
                    axis(k).cross(&column(j))
                } else {
                    axis(j).cross(&column(k))
                };
                v[row]
            })
        })
    }

    /// The geometric Jacobian (6 × D, rows `(angular; linear)`) of the
    /// frame of `link` at the point `local` of it.
    pub fn geometric_jacobian(&self, q: &SVector<f64, D>, link: usize, local: Vec3) -> SMatrix<f64, 6, D> {
        let kin = self.kinematics(q);
        let p = kin.frames[link].apply(local);
        let lin = Self::point_jacobian_from(&kin, link, p);
        let mut j = SMatrix::<f64, 6, D>::zeros();
        for c in 0..=link.min(D - 1) {
            let s = &kin.twists[c];
            j.fixed_view_mut::<3, 1>(0, c)
                .copy_from(&Vec3::new(s[0], s[1], s[2]));
            j.fixed_view_mut::<3, 1>(3, c).copy_from(&lin.column(c));
        }
        j
    }

    /// The mass matrix `M(q)` by the composite-rigid-body algorithm.
    #[inline]
    pub fn mass_matrix(&self, q: &SVector<f64, D>) -> SMatrix<f64, D, D> {
        self.mass_matrix_from(&self.kinematics(q))
    }

    /// The mass matrix from precomputed kinematics.
    #[inline]
    pub fn mass_matrix_from(&self, kin: &Kinematics<D>) -> SMatrix<f64, D, D> {
        let mut m = SMatrix::<f64, D, D>::zeros();
        let mut composite = Mat6::zeros();
        for k in (0..D).rev() {
            composite += kin.inertias[k];
            let f = composite * kin.twists[k];
            for j in 0..=k {
                let v = kin.twists[j].dot(&f);
                m[(j, k)] = v;
                m[(k, j)] = v;
            }
        }
        m
    }

    /// Inverse dynamics `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` by the recursive
    /// Newton–Euler algorithm.
    #[inline]
    pub fn inverse_dynamics(
        &self,
        q: &SVector<f64, D>,
        q_dot: &SVector<f64, D>,
        q_ddot: &SVector<f64, D>,
    ) -> SVector<f64, D> {
        self.inverse_dynamics_from(&self.kinematics(q), q_dot, q_ddot, true)
    }

    /// The RNEA from precomputed kinematics, with or without gravity.
    #[inline]
    pub fn inverse_dynamics_from(
        &self,
        kin: &Kinematics<D>,
        q_dot: &SVector<f64, D>,
        q_ddot: &SVector<f64, D>,
        with_gravity: bool,
    ) -> SVector<f64, D> {
        let mut forces = [Vec6::zeros(); D];
        let mut v = Vec6::zeros();
        let g = if with_gravity {
            -self.gravity
        } else {
            Vec3::zeros()
        };
        let mut a = Vec6::new(0.0, 0.0, 0.0, g[0], g[1], g[2]);
        for i in 0..D {
            let s = &kin.twists[i];
            v += s * q_dot[i];
            a += s * q_ddot[i] + cross_motion(&v, s) * q_dot[i];
            let iv = kin.inertias[i] * v;
            forces[i] = kin.inertias[i] * a + cross_force(&v, &iv);
        }
        let mut tau = SVector::<f64, D>::zeros();
        let mut total = Vec6::zeros();
        for i in (0..D).rev() {
            total += forces[i];
            tau[i] = kin.twists[i].dot(&total);
        }
        tau
    }

    /// The generalised gravity force `g(q) = ∂U/∂q`.
    #[inline]
    pub fn gravity_force(&self, q: &SVector<f64, D>) -> SVector<f64, D> {
        let zero = SVector::<f64, D>::zeros();
        self.inverse_dynamics(q, &zero, &zero)
    }

    /// The bias force `C(q, q̇) q̇ + g(q)`.
    #[inline]
    pub fn bias(&self, q: &SVector<f64, D>, q_dot: &SVector<f64, D>) -> SVector<f64, D> {
        self.inverse_dynamics(q, q_dot, &SVector::<f64, D>::zeros())
    }

    /// The Coriolis and centrifugal vector `C(q, q̇) q̇` alone.
    #[inline]
    pub fn coriolis_vector(&self, q: &SVector<f64, D>, q_dot: &SVector<f64, D>) -> SVector<f64, D> {
        self.inverse_dynamics_from(&self.kinematics(q), q_dot, &SVector::<f64, D>::zeros(), false)
    }

    /// The potential energy `U(q) = −Σ mᵢ g·cᵢ` (zero with every centre of
    /// mass at the world origin's height).
    pub fn potential(&self, q: &SVector<f64, D>) -> f64 {
        let kin = self.kinematics(q);
        (0..D)
            .map(|i| {
                let body = self.links[i].inertial;
                -body.mass * self.gravity.dot(&kin.frames[i].apply(body.com))
            })
            .sum()
    }

    /// The total mass of the moving links \[kg\].
    pub fn moving_mass(&self) -> f64 {
        self.links.iter().map(|l| l.inertial.mass).sum()
    }
}
