//! Control-barrier-function safety filters on the classical laws (CBF-QP),
//! the modern baseline of FOV-constrained servoing: a nominal IBVS command
//! projected onto the commands that keep every FOV facet (and the collar)
//! of the safe image set forward invariant.
//!
//! ```text
//! facet j          h_j(y) = w_jᵀ y + c_j ≥ 0                 (the safe image set, collar included)
//! first order      ẏ = Dc u                                   (kinematic point)
//!   CBF            ḣ_j = w_jᵀ Dc u ≥ −γ h_j                   (Ames et al. 2017)
//!   QP             u = argmin ‖u − u_nom‖²  s.t.  (Dcᵀ w_j)ᵀ u ≥ −γ h_j   ∀j
//!   speed limit    u ← u · min(1, v_max/‖u‖)                 (keeps every constraint, see below)
//! second order     ÿ = G τ + ÿ₀,  G = Dc J M⁻¹,  ÿ₀ = Dc J q̈(τ = 0) + κ
//!                  κ_i = ẋᵀ ∇²c_i ẋ + (Dc J̇ q̇)_i              (curvature of the camera map, of the arm)
//!   exponential / higher-order CBF with a double pole at −γ:
//!   ψ_j = ḧ_j + 2γ ḣ_j + γ² h_j ≥ 0,   ḣ_j = w_jᵀ ẏ,  ḧ_j = w_jᵀ (G τ + ÿ₀)
//!   QP             τ = argmin ‖τ − τ_nom‖²  s.t.  (Gᵀ w_j)ᵀ τ ≥ −w_jᵀ ÿ₀ − 2γ ḣ_j − γ² h_j   ∀j,
//!                  −τ_max ≤ τ ≤ τ_max
//! ```
//!
//! | symbol | code | meaning |
//! |---|---|---|
//! | `w_j, c_j` | [`ImageFacet`](crate::control::ImageFacet) | facet j of the NF's image domain (FOV edge or collar) |
//! | γ | `rate` | barrier rate \[1/s\]: `h_j` may decay no faster than `e^{−γt}` (first order), or than the critically damped `(1 + γt) e^{−γt}` (second order) |
//! | `u_nom`, `τ_nom` | `nominal` | the classical law [`Classical`] (velocity, or PD force) |
//!
//! # Why the QP is convex, and why it is solved exactly
//! The objective is the squared distance to the nominal command (Hessian 2I,
//! strictly convex) and every constraint is affine in the command, so the
//! feasible set is a polyhedron and the QP has exactly one minimiser when it
//! is feasible. In task dimension N ≤ 3 with at most [`MAX_ROWS`]
//! constraints, [`project`] solves it **exactly**, without allocation and
//! without iterations, by enumerating the candidate active sets:
//!
//! ```text
//! KKT:  z − z₀ = Σ_{i∈A} λ_i a_i,  λ_i ≥ 0,  a_iᵀ z = b_i (i ∈ A),  a_jᵀ z ≥ b_j (all j)
//! for every A with |A| ≤ N and {a_i}_{i∈A} linearly independent:
//!     (A_A A_Aᵀ) λ = b_A − A_A z₀,   z = z₀ + A_Aᵀ λ,   accept when λ ≥ 0 and z is feasible
//! ```
//!
//! Proof that this finds the minimiser whenever the QP is feasible: the
//! constraints are affine, so KKT is necessary and sufficient; at the
//! minimiser z*, `z* − z₀` lies in the cone of the active normals, and by
//! Carathéodory's theorem for cones in ℝᴺ it lies in the cone of a linearly
//! independent subset A of at most N of them; that subset's equality-
//! constrained projection is unique (its Gram matrix is invertible) and z*
//! satisfies it, so enumeration meets z*. Conversely any accepted candidate
//! satisfies KKT, hence is z*. When no candidate is accepted the QP is
//! infeasible ([`Error::Infeasible`]). The enumeration costs at most
//! `Σ_{k≤N} C(m, k)` solves of k×k systems (m = 3 facets in the plane: 7;
//! the stereo prism with 6 torque bounds, m = 11: 232); an interior-point
//! crate would allocate and iterate to a tolerance, which is why the filter
//! does not use one and can run in the core, `no_std`, in a real control
//! loop.
//!
//! # Feasibility and the fallback
//! * **First order, inside the safe set**: every `h_j ≥ 0`, so every bound
//!   `−γ h_j ≤ 0` and `u = 0` is feasible: the QP is always feasible
//!   (proven). Scaling a feasible `u` by `s ∈ (0, 1]` keeps
//!   `s a_jᵀ u ≥ −s γ h_j ≥ −γ h_j`, so the speed limit applied by scaling
//!   keeps every constraint (proven): the filtered, saturated command is the
//!   QP's minimiser shrunk onto the speed ball, never a command violating a
//!   barrier condition.
//! * **First order, measured outside** (noise, latency, calibration error):
//!   a violated facet asks `ḣ_j ≥ γ|h_j|` and several may conflict.
//! * **Second order**: the torque bounds may conflict with the barrier
//!   conditions (momentum towards a facet that the limited torque cannot stop
//!   in time), so the QP can be infeasible inside the safe set.
//!
//! Infeasibility is reported as [`Error::Infeasible`]; the servo then issues
//! its **fallback** (zero velocity; damping and gravity compensation
//! `−B q̇ + g(q)`), as for an unusable frame, and the simulator counts it.
//!
//! # Guarantee
//! In continuous time with an exact camera, `h_j(0) ≥ 0` and (second order)
//! `ḣ_j(0) + γ h_j(0) ≥ 0` for every j, and a feasible QP along the way, every
//! `h_j` stays ≥ 0 (Nagumo; Ames et al. 2017, Xiao & Belta 2019 for the
//! higher-order form): proven for the model; the torque-limited second-order
//! filter is safe only while it stays feasible, which is evidence per run.
//! Unlike the NF laws, the CBF filter promises no convergence: the nominal
//! law's minimiser may stall on a facet.

use crate::control::saturate;
use crate::control::shield::ImageFacets;
use crate::control::Classical;
use crate::error::{self, Error};
use crate::math::{MatN, Real, VecN};
use nalgebra::SMatrix;
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The most constraints [`project`] takes (facets and torque bounds).
pub const MAX_ROWS: usize = 16;

/// Relative tolerance of a constraint's feasibility test, `a_jᵀ z ≥ b_j −
/// FEASIBILITY · (‖a_j‖ ‖z‖ + |b_j| + 1)`: a few hundred round-offs of the
/// k×k solve, far below any physical margin.
const FEASIBILITY: Real = 1e-10;

/// Two or more rows are taken as linearly dependent when their Gram
/// determinant is below this fraction of the product of its diagonal
/// (Hadamard's bound; 1 for orthogonal rows).
const DEPENDENT: Real = 1e-12;

/// Affine constraints `a_jᵀ z ≥ b_j` on a command `z ∈ ℝᴺ` (at most
/// [`MAX_ROWS`], no allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constraints<const N: usize> {
    rows: [VecN<N>; MAX_ROWS],
    bounds: [Real; MAX_ROWS],
    count: usize,
}

impl<const N: usize> Default for Constraints<N> {
    fn default() -> Self {
        Self {
            rows: [VecN::<N>::zeros(); MAX_ROWS],
            bounds: [0.0; MAX_ROWS],
            count: 0,
        }
    }
}

impl<const N: usize> Constraints<N> {
    /// No constraints.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `aᵀ z ≥ b`.
    ///
    /// # Errors
    /// [`Error::WrongDimension`] past [`MAX_ROWS`], [`Error::NonFinite`].
    pub fn push(&mut self, a: VecN<N>, b: Real) -> Result<(), Error> {
        if self.count == MAX_ROWS {
            return Err(Error::WrongDimension {
                given: MAX_ROWS + 1,
                expected: MAX_ROWS,
            });
        }
        error::each_finite("constraint row", a.iter())?;
        error::finite("constraint bound", b)?;
        self.rows[self.count] = a;
        self.bounds[self.count] = b;
        self.count += 1;
        Ok(())
    }

    /// The number of constraints.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Row j and its bound.
    pub fn row(&self, j: usize) -> (VecN<N>, Real) {
        (self.rows[j], self.bounds[j])
    }

    /// The least scaled slack `(a_jᵀ z − b_j) / (‖a_j‖ ‖z‖ + |b_j| + 1)`
    /// over the constraints (+∞ without any): ≥ 0 when z is feasible.
    pub fn least_slack(&self, z: VecN<N>) -> Real {
        (0..self.count)
            .map(|j| {
                let (a, b) = self.row(j);
                (a.dot(&z) - b) / (a.norm() * z.norm() + b.abs() + 1.0)
            })
            .fold(Real::INFINITY, Real::min)
    }

    /// The box `−limit ≤ z ≤ limit` (per component) as 2N constraints.
    ///
    /// # Errors
    /// As [`Constraints::push`].
    pub fn push_box(&mut self, limit: VecN<N>) -> Result<(), Error> {
        for i in 0..N {
            let mut e = VecN::<N>::zeros();
            e[i] = 1.0;
            self.push(e, -limit[i])?;
            self.push(-e, -limit[i])?;
        }
        Ok(())
    }
}

/// The exact minimiser of [`project`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection<const N: usize> {
    /// `z = argmin ‖z − z₀‖²` subject to the constraints.
    pub point: VecN<N>,
    /// The KKT multipliers λ_j ≥ 0 (0 off the active set), in the order of
    /// the constraints: `z − z₀ = Σ_j λ_j a_j`.
    pub multipliers: [Real; MAX_ROWS],
    /// How many constraints are active (λ_j > 0 or in the accepted set).
    pub active: usize,
}

/// `argmin ‖z − z₀‖²` subject to `a_jᵀ z ≥ b_j`, exactly, by enumerating
/// the active sets of size ≤ N (module docs: why this is exact).
///
/// # Errors
/// [`Error::Infeasible`] (named `law`) when no command meets every
/// constraint.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::control::cbf::{project, Constraints};
/// use fovservo::Vec2;
/// let mut c = Constraints::new();
/// c.push(Vec2::new(-1.0, 0.0), -1.0)?; // z1 ≤ 1
/// c.push(Vec2::new(0.0, -1.0), -1.0)?; // z2 ≤ 1
/// let p = project(Vec2::new(3.0, 0.5), &c, "example")?;
/// assert_relative_eq!(p.point, Vec2::new(1.0, 0.5), epsilon = 1e-14);
/// assert_relative_eq!(p.multipliers[0], 2.0, epsilon = 1e-14);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[inline]
pub fn project<const N: usize>(
    target: VecN<N>,
    constraints: &Constraints<N>,
    law: &'static str,
) -> Result<Projection<N>, Error> {
    let m = constraints.count;
    let feasible = |z: VecN<N>| {
        (0..m).all(|j| {
            let (a, b) = constraints.row(j);
            a.dot(&z) - b >= -FEASIBILITY * (a.norm() * z.norm() + b.abs() + 1.0)
        })
    };
    let mut best: Option<(Real, Projection<N>)> = None;
    if feasible(target) {
        return Ok(Projection {
            point: target,
            multipliers: [0.0; MAX_ROWS],
            active: 0,
        });
    }
    // Combinations of k = 1..=N indices in lexicographic order.
    let mut idx = [0usize; MAX_ROWS];
    for k in 1..=N.min(m) {
        for (i, v) in idx.iter_mut().enumerate().take(k) {
            *v = i;
        }
        loop {
            if let Some(candidate) = candidate(target, constraints, &idx[..k]) {
                if feasible(candidate.point) {
                    let cost = (candidate.point - target).norm_squared();
                    if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                        best = Some((cost, candidate));
                    }
                }
            }
            // Next combination.
            let mut i = k;
            while i > 0 && idx[i - 1] == m - k + i - 1 {
                i -= 1;
            }
            if i == 0 {
                break;
            }
            idx[i - 1] += 1;
            for j in i..k {
                idx[j] = idx[j - 1] + 1;
            }
        }
    }
    best.map(|(_, p)| p).ok_or(Error::Infeasible { law })
}

/// The equality-constrained projection onto the rows `set` (all active), if
/// they are independent and its multipliers are ≥ 0.
#[inline]
fn candidate<const N: usize>(target: VecN<N>, c: &Constraints<N>, set: &[usize]) -> Option<Projection<N>> {
    let k = set.len();
    // The Gram matrix, padded with the identity to N×N.
    let mut gram = MatN::<N>::identity();
    let mut rhs = VecN::<N>::zeros();
    let mut diagonal = 1.0;
    for (p, &i) in set.iter().enumerate() {
        let (a, b) = c.row(i);
        for (r, &j) in set.iter().enumerate() {
            gram[(p, r)] = a.dot(&c.rows[j]);
        }
        if gram[(p, p)] <= 0.0 {
            return None;
        }
        diagonal *= gram[(p, p)];
        rhs[p] = b - a.dot(&target);
    }
    if k >= 2 && crate::math::determinant(&gram).abs() <= DEPENDENT * diagonal {
        return None;
    }
    let lambda = crate::math::solve(&gram, rhs)?;
    let mut point = target;
    let mut multipliers = [0.0; MAX_ROWS];
    for (p, &i) in set.iter().enumerate() {
        if lambda[p].is_nan() || lambda[p] < 0.0 {
            return None;
        }
        multipliers[i] = lambda[p];
        point += c.rows[i] * lambda[p];
    }
    Some(Projection {
        point,
        multipliers,
        active: k,
    })
}

/// The filtered command and what the filter did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered<const N: usize> {
    /// The command to apply.
    pub command: VecN<N>,
    /// The nominal command it replaced.
    pub nominal: VecN<N>,
    /// How many barrier or torque constraints were active.
    pub active: usize,
}

/// Validates a barrier rate.
fn rate_checked(rate: Real) -> Result<Real, Error> {
    error::positive("barrier rate γ [1/s]", rate)
}

/// The first-order CBF-QP: the classical velocity law `u_nom = −λ J⁺ e`
/// filtered by `ḣ_j ≥ −γ h_j` on every facet (module docs).
///
/// # Example
/// ```
/// use fovservo::control::cbf::CbfVelocity;
/// use fovservo::control::PolytopeNf;
/// use fovservo::{CameraMap, ChainNf, Classical, ClassicalJacobian, Fov, NavigationFunction, Rig, Vec2};
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// let nf = ChainNf::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
/// let nominal = Classical::for_point(&rig, nf.goal(), 1.0, ClassicalJacobian::Current, None)?;
/// let law = CbfVelocity::new(nominal, 1.0)?;
/// let x = Vec2::new(-1.0, 2.5); // near the edge y1 = −0.5
/// let (y, dc) = (rig.image(x)?, rig.jacobian(x)?);
/// let out = law.velocity(y, dc, &nf.facets())?;
/// for f in nf.facets().as_slice() {
///     // ḣ ≥ −γ h on every facet
///     assert!(f.weights.dot(&(dc * out.command)) >= -1.0 * (f.weights.dot(&y) + f.offset) - 1e-12);
/// }
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CbfVelocity<const N: usize = 2> {
    nominal: Classical<N>,
    rate: Real,
}

impl<const N: usize> CbfVelocity<N> {
    /// The filter with barrier rate `γ > 0` \[1/s\] on the nominal law (whose
    /// speed limit is the filter's). Typical γ: the nominal law's gain λ
    /// (the same time scale); larger γ lets the point approach a facet
    /// faster, smaller keeps it further away.
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`] for γ.
    pub fn new(nominal: Classical<N>, rate: Real) -> Result<Self, Error> {
        Ok(Self {
            nominal,
            rate: rate_checked(rate)?,
        })
    }

    /// The nominal law.
    pub fn nominal(&self) -> &Classical<N> {
        &self.nominal
    }

    /// γ \[1/s\].
    pub fn rate(&self) -> Real {
        self.rate
    }

    /// The barrier constraints `(Dcᵀ w_j)ᵀ u ≥ −γ h_j(y)` at image `y`.
    ///
    /// # Errors
    /// As [`Constraints::push`].
    pub fn constraints(
        &self,
        y: VecN<N>,
        dc: MatN<N>,
        facets: &ImageFacets<N>,
    ) -> Result<Constraints<N>, Error> {
        let mut c = Constraints::new();
        for f in facets.as_slice() {
            let h = f.weights.dot(&y) + f.offset;
            c.push(dc.transpose() * f.weights, -self.rate * h)?;
        }
        Ok(c)
    }

    /// The filtered velocity at image `y` with image Jacobian `Dc`, scaled to
    /// the speed limit.
    ///
    /// # Errors
    /// [`Error::Infeasible`]; the nominal law's errors.
    #[inline]
    pub fn velocity(&self, y: VecN<N>, dc: MatN<N>, facets: &ImageFacets<N>) -> Result<Filtered<N>, Error> {
        let nominal = self.nominal.velocity(y, dc)?;
        let c = self.constraints(y, dc, facets)?;
        let p = project(nominal, &c, "cbf-qp")?;
        Ok(Filtered {
            command: saturate::norm(p.point, self.nominal.speed_limit()),
            nominal,
            active: p.active,
        })
    }
}

/// The image-space model of a second-order plant at one state: what the
/// second-order filter and the MPC need.
///
/// ```text
/// ẏ = velocity,   ÿ = input · τ + drift
/// ```
///
/// `D` is the joint dimension (the task dimension N for the point masses
/// and the planar arm, 7 for the Panda): `input` is `N × D`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageDynamics<const N: usize, const D: usize = N> {
    /// `ẏ = Dc J q̇`.
    pub velocity: VecN<N>,
    /// `G = Dc J M⁻¹` (N × D).
    pub input: SMatrix<Real, N, D>,
    /// `ÿ₀ = Dc J q̈(τ = 0) + κ` (gravity, Coriolis and the maps' curvature).
    pub drift: VecN<N>,
}

impl<const N: usize, const D: usize> ImageDynamics<N, D> {
    /// The model at joint state `(q, q̇)` with the image Jacobian `Dc` and
    /// the image Hessians `∇²c_i` at the feature point:
    ///
    /// ```text
    /// ẋ = J q̇,   ẏ = Dc ẋ,   ÿ = Dc (J q̈ + J̇ q̇) + κ_c,   κ_c,i = ẋᵀ ∇²c_i ẋ
    /// q̈ = M⁻¹ τ + q̈(τ = 0)       (M⁻¹ and q̈(0) from the mechanism's model)
    /// ```
    ///
    /// `J̇ q̇` is the central difference of `J` along `q̇` (step
    /// [`JACOBIAN_RATE_STEP`] relative to `1 + ‖q‖`); it is exactly 0 for a
    /// point mass, whose `J` is constant.
    ///
    /// # Errors
    /// [`Error::NotPositiveDefinite`] when the mass matrix is singular.
    pub fn new<M: crate::control::Mechanism<N, D>>(
        dc: MatN<N>,
        hessians: &[MatN<N>; N],
        mechanism: &M,
        q: VecN<D>,
        q_dot: VecN<D>,
    ) -> Result<Self, Error> {
        let j = mechanism.feature_jacobian(q);
        let x_dot = j * q_dot;
        let mass = mechanism.mass_matrix(q);
        let m_inv = mass.try_inverse().ok_or(Error::NotPositiveDefinite {
            name: "mass matrix",
            value: 0.0,
        })?;
        let speed = q_dot.norm();
        let j_dot_q_dot = if speed > 0.0 {
            let s = JACOBIAN_RATE_STEP * (1.0 + q.norm()) / speed;
            (mechanism.feature_jacobian(q + q_dot * s) - mechanism.feature_jacobian(q - q_dot * s)) * q_dot
                / (2.0 * s)
        } else {
            VecN::<N>::zeros()
        };
        let curvature = VecN::<N>::from_fn(|i, _| x_dot.dot(&(hessians[i] * x_dot)));
        let a0 = mechanism.acceleration(q, q_dot, VecN::<D>::zeros());
        Ok(Self {
            velocity: dc * x_dot,
            input: dc * j * m_inv,
            drift: dc * (j * a0 + j_dot_q_dot) + curvature,
        })
    }
}

/// The exponential-CBF rows of the second-order filter, one per facet, on a
/// command of any dimension D (the joint torques):
/// `(Gᵀ w_j)ᵀ τ ≥ −w_jᵀ ÿ₀ − 2γ ḣ_j − γ² h_j` (module docs). [`CbfForce`]
/// adds its torque box to these; a redundant arm (D > N) filters its
/// torque with them through [`project`] in ℝᴰ.
///
/// # Errors
/// As [`Constraints::push`] (more facets than [`MAX_ROWS`], a row that is
/// not finite).
pub fn exponential_barrier_rows<const N: usize, const D: usize>(
    rate: Real,
    y: VecN<N>,
    model: &ImageDynamics<N, D>,
    facets: &ImageFacets<N>,
) -> Result<Constraints<D>, Error> {
    let g = rate;
    let mut c = Constraints::new();
    for f in facets.as_slice() {
        let h = f.weights.dot(&y) + f.offset;
        let h_dot = f.weights.dot(&model.velocity);
        c.push(
            model.input.transpose() * f.weights,
            -f.weights.dot(&model.drift) - 2.0 * g * h_dot - g * g * h,
        )?;
    }
    Ok(c)
}

/// The relative step of the central difference for `J̇ q̇` in
/// [`ImageDynamics::new`]: about the cube root of the machine epsilon, where
/// truncation and round-off errors of a central difference balance.
pub const JACOBIAN_RATE_STEP: Real = 6e-6;

/// The second-order CBF-QP: the classical PD force
/// `τ_nom = −λ (Dc J)⁺ e − B q̇ + g(q)` filtered by the exponential CBF
/// `ḧ_j + 2γ ḣ_j + γ² h_j ≥ 0` on every facet and the torque bounds
/// (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CbfForce<const N: usize = 2> {
    nominal: Classical<N>,
    damping: MatN<N>,
    torque_limit: Option<VecN<N>>,
    rate: Real,
}

impl<const N: usize> CbfForce<N> {
    /// The filter with barrier rate `γ > 0` \[1/s\] (a double pole of the
    /// facet dynamics at −γ: typical γ is the nominal law's natural
    /// frequency), the nominal PD law (gain in the law, damping `B`) and
    /// per-axis torque limits.
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`].
    pub fn new(
        nominal: Classical<N>,
        damping: MatN<N>,
        torque_limit: Option<VecN<N>>,
        rate: Real,
    ) -> Result<Self, Error> {
        error::each_finite("damping", damping.iter())?;
        error::each_positive_if_given("torque limit", torque_limit)?;
        Ok(Self {
            nominal,
            damping,
            torque_limit,
            rate: rate_checked(rate)?,
        })
    }

    /// The nominal law.
    pub fn nominal(&self) -> &Classical<N> {
        &self.nominal
    }

    /// The nominal law's damping `B`.
    pub fn damping(&self) -> MatN<N> {
        self.damping
    }

    /// The per-axis torque limits.
    pub fn torque_limit(&self) -> Option<VecN<N>> {
        self.torque_limit
    }

    /// γ \[1/s\].
    pub fn rate(&self) -> Real {
        self.rate
    }

    /// The constraints: `(Gᵀ w_j)ᵀ τ ≥ −w_jᵀ ÿ₀ − 2γ ḣ_j − γ² h_j` per facet,
    /// then the torque box.
    ///
    /// # Errors
    /// As [`Constraints::push`].
    pub fn constraints(
        &self,
        y: VecN<N>,
        model: &ImageDynamics<N>,
        facets: &ImageFacets<N>,
    ) -> Result<Constraints<N>, Error> {
        let mut c = exponential_barrier_rows(self.rate, y, model, facets)?;
        if let Some(l) = self.torque_limit {
            c.push_box(l)?;
        }
        Ok(c)
    }

    /// The filtered torque at image `y`, with the image Jacobian of the
    /// controlled coordinates `Dc J`, the joint rate, gravity `g(q)` and
    /// the image-space model.
    ///
    /// # Errors
    /// [`Error::Infeasible`]; the nominal law's errors.
    #[inline]
    pub fn torque(
        &self,
        y: VecN<N>,
        jacobian: MatN<N>,
        q_dot: VecN<N>,
        gravity: VecN<N>,
        model: &ImageDynamics<N>,
        facets: &ImageFacets<N>,
    ) -> Result<Filtered<N>, Error> {
        let nominal = self
            .nominal
            .force(y, jacobian, q_dot, self.damping, gravity, None)?;
        let c = self.constraints(y, model, facets)?;
        let p = project(nominal, &c, "cbf-qp")?;
        Ok(Filtered {
            command: p.point,
            nominal,
            active: p.active,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec2;

    /// Round-off of a few operations on numbers of order 1.
    const TIGHT: Real = 1e-12;

    #[test]
    fn unconstrained_target_is_returned() {
        let mut c = Constraints::<2>::new();
        c.push(Vec2::new(1.0, 0.0), -1.0).unwrap();
        let p = project(Vec2::new(0.3, 7.0), &c, "t").unwrap();
        assert_eq!(p.active, 0);
        assert!((p.point - Vec2::new(0.3, 7.0)).norm() < TIGHT);
    }

    #[test]
    fn corner_of_two_constraints() {
        // z1 ≥ 1, z2 ≥ 1 from the origin: the corner (1, 1), λ = (1, 1).
        let mut c = Constraints::<2>::new();
        c.push(Vec2::new(1.0, 0.0), 1.0).unwrap();
        c.push(Vec2::new(0.0, 1.0), 1.0).unwrap();
        let p = project(Vec2::zeros(), &c, "t").unwrap();
        assert!((p.point - Vec2::new(1.0, 1.0)).norm() < TIGHT);
        assert_eq!(p.active, 2);
        assert!((p.multipliers[0] - 1.0).abs() < TIGHT && (p.multipliers[1] - 1.0).abs() < TIGHT);
    }

    #[test]
    fn contradictory_constraints_are_infeasible() {
        let mut c = Constraints::<2>::new();
        c.push(Vec2::new(1.0, 0.0), 1.0).unwrap(); // z1 ≥ 1
        c.push(Vec2::new(-1.0, 0.0), 0.0).unwrap(); // z1 ≤ 0
        assert_eq!(
            project(Vec2::zeros(), &c, "t"),
            Err(Error::Infeasible { law: "t" })
        );
    }

    #[test]
    fn too_many_rows_is_an_error() {
        let mut c = Constraints::<2>::new();
        for _ in 0..MAX_ROWS {
            c.push(Vec2::new(1.0, 0.0), 0.0).unwrap();
        }
        assert!(matches!(
            c.push(Vec2::new(1.0, 0.0), 0.0),
            Err(Error::WrongDimension { .. })
        ));
    }
}
