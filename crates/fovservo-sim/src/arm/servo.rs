//! The Panda in an eye-to-hand stereo rig: the second-order NF law in joint
//! space, with a posture term and joint limits inside the energy argument.
//!
//! # The law
//! ```text
//! V(q) = α ψ(φ(q)) + P(q) + L(q) + R(q)   φ(q) = φ̃(c(fk(q))), ψ the barrier potential of SecondOrder
//! τ    = −α ψ'(φ) J(q)ᵀ Dcᵀ ∇φ̃ − ∇P(q) − ∇L(q) − ∇R(q) − B q̇ + g(q)
//! P(q) = ½ k_p ‖q − q*‖²                  posture: q* a configuration with fk(q*) = the goal point
//! L(q) = k_l Σ_i [ℓ(q_i − q_i,min) + ℓ(q_i,max − q_i)],   ℓ(s) = (1/s − 1/w)² for s < w, 0 for s ≥ w
//! R(q) = k_σ Σ_i ℓ(σ_i(J(q)) − σ_f)      the rank barrier (RankBarrier; zone w_σ, off when k_σ = 0)
//! E    = V(q) + ½ q̇ᵀ M(q) q̇,              dE/dt = −q̇ᵀ B q̇ ≤ 0       (q̇ᵀ(Ṁ − 2C)q̇ = 0)
//! ```
//!
//! # Why the posture term keeps the energy argument (proven)
//! The usual null-space posture torque `−(I − J⁺J)ᵀ k_p (q − q*)` is not the
//! gradient of any function of q (the projector varies with q), so its power
//! `q̇ᵀτ` has no sign and E could rise: the FOV bound would be lost. Here
//! the posture enters as a **potential** `P(q) = ½ Σ k_i (q_i − q*_i)²`:
//! `−∇P` does work `−dP/dt`, so P joins the energy and `dE/dt = −q̇ᵀBq̇`
//! exactly as for the law without it (the computation of
//! [`fovservo::SecondOrder`]'s docs with `αψ` replaced by V; gravity is
//! cancelled by the model's g(q)). Because `P, L, R ≥ 0`,
//! `α ψ(φ(q(t))) ≤ E(t) ≤ E(0)`: **a start with `E(0) < α ψ(1)` never
//! reaches the FOV boundary** — the certificate of
//! [`PandaServo::certificate`], with P, L and R counted in E(0).
//!
//! The stiffness `k_i` is put only on the joints whose column of `J`
//! vanishes ([`Gains::posture`]; joint 7 for the marker on the flange axis,
//! whose column is zero everywhere): there `∇P` lies in the null space of J
//! at every q, so the posture never pushes the marker, and every equilibrium
//! outside the limit zones with `J` of full rank has `Jᵀ∇_xφ = 0`, i.e.
//! `∇_xφ = 0`: the goal (the prism NF's only critical point). A stiffness
//! on the other joints ([`Gains::posture_task`], 0 by default) would shift
//! the image equilibrium off the goal (measured: 20 px with 0.5 N m/rad).
//! q* (with `fk(q*)` = the goal) is a global minimum of V. Equilibria in the
//! limit zones, where the barrier balances the NF, are not excluded; the
//! sweeps count them as timeouts.
//!
//! # The NF: the affine-factor prism, k = 5/2
//! Both presets pull back [`PrismNf`] in its affine-factor form
//! ([`Form::Affine`], `β = Π s_i` of the five slacks) with k = 2.5, the
//! least k for which the core proves the goal its only critical point
//! (module docs of `fovservo::stereo::prism`). The energy argument below
//! uses only that φ is 0 at the goal and 1 on the boundary, so it holds for
//! either form (proven, as before). The paper-style form with k = 8 (the
//! presets' NF before) has two measured faults on the arm, both in how far
//! its force falls short of moving the marker:
//! - it is flat next to four of its five facets (`∇φ̃` vanishes there), so
//!   a start with φ within 1e-4 of 1 crept for ~10 s before it moved
//!   (starts 1 and 34 of `fovservo compare panda-stereo --starts random:50
//!   --seed 3`; start 34 was still 268 px from the goal at 12 s);
//! - a large k makes the pull weak away from the goal: starts deep in the
//!   prism (the marker 0.6 m behind the goal, start 0) reached φ ≈ 0.01
//!   within 1.5 s and then crawled in depth, the direction the stereo pair
//!   sees least, with the joint damping B holding it back (7.4 px from the
//!   goal at 12 s).
//!
//! Measured on those 50 starts (the classical law retuned to each NF's
//! slowest local frequency, as `compare` does): k = 8 paper 43 converged,
//! 6 time limits, 1 singular; k = 2.5 affine 49 converged, 0 time limits,
//! 1 singular (docs/panda.md has the commands and the medians).
//!
//! # Joint limits (proven)
//! ℓ is C¹ (value and slope 0 at s = w), zero in the interior more than w
//! from a limit, and `ℓ(s) → ∞` as `s → 0⁺`. Since `L(q(t)) ≤ E(0) < ∞`, no
//! joint reaches its limit along the motion of any start strictly inside.
//! A rest posture q* inside the zone-free interior keeps L out of the
//! equilibrium (checked by [`PandaServo::new`]).
//!
//! # Rank of the feature Jacobian (with the rank barrier: proven along the motion)
//! Where `J(q)` (3 × 7) loses rank, `Jᵀ∇_xφ` can vanish with `∇_xφ ≠ 0`: a
//! spurious equilibrium off the goal. [`PandaServo::new`] refuses a goal
//! whose `σ_min(J(q*))` is below the floor σ_f, [`PandaServo::check_start`] a
//! start whose `σ_min(J(q₀))` is, and the closed loop records the smallest
//! `σ_min(J)` met along every run and ends a run that crosses the floor
//! (`singular`).
//!
//! **With the rank barrier** ([`RankBarrier`], `k_σ > 0`) R joins V as the
//! posture and the limits do: it is C¹ with a locally Lipschitz gradient
//! above the floor, so `−∇R` does work `−dR/dt`, `dE/dt = −q̇ᵀBq̇` still,
//! and `R(q(t)) ≤ E(0) < ∞` for a start above the floor. Since `R → ∞` as
//! `σ_min → σ_f`, **no run crosses the floor** (proven, in continuous time
//! with the exact camera, like the joint limits). The goal is refused
//! unless `σ_min(J(q*)) ≥ σ_f + w_σ`, so R and ∇R vanish there and q* stays
//! the minimum of V. As with the limit barrier, equilibria inside the zone,
//! where ∇R balances the NF, are not excluded (the sweeps count them as
//! timeouts), and a sampled camera's held torque makes the bound evidence
//! (the run monitor stays). Without it (k_σ = 0) the monitor's number is
//! evidence, not a certificate over the whole sublevel set `{V ≤ E(0)}`.
//!
//! No certificate over that set can exist without the barrier: the example
//! `panda_rank_witness` finds, for each of 50 starts of either preset, a
//! configuration with `V(q) ≤ E(0)` inside the joint box where
//! `σ_min(J) < 0.0012` m/rad (measured; docs/panda.md, "Rank"). V bounds
//! the marker (through φ) and the distance to the limits (through L), not
//! the arm's self-motion, and that self-motion passes through rank loss. The
//! motion stays in the connected component of the set that holds q(0); that
//! component is not computed, so nothing stronger than the start/goal check
//! and the run monitor is claimed.

use fovservo::servo::{Calibration, PinholeIntrinsics, Pixel, StereoCalibration, StereoPixels};
use fovservo::stereo::{Mat3, PrismNf, StereoPullback, StereoRig, Vec3};
use fovservo::Form;
use fovservo::{Certificate, Error, Intrinsics, Mechanism, NavigationFunction, SecondOrder};

use super::chain::SerialChain;
use super::panda::{Panda, M7, Q7};

/// The joint-limit barrier `L(q)` (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitBarrier {
    /// Lower limits \[rad\].
    pub lower: Q7,
    /// Upper limits \[rad\].
    pub upper: Q7,
    /// Width w of the zone next to each limit where the barrier acts \[rad\].
    pub zone: f64,
    /// k_l \[N m rad²\].
    pub gain: f64,
}

impl LimitBarrier {
    /// `L(q)` and `∇L(q)`; `None` at or beyond a limit.
    #[inline]
    pub fn value_and_gradient(&self, q: &Q7) -> Option<(f64, Q7)> {
        let mut value = 0.0;
        let mut grad = Q7::zeros();
        let w = self.zone;
        for i in 0..7 {
            for (s, sign) in [(q[i] - self.lower[i], 1.0), (self.upper[i] - q[i], -1.0)] {
                if s <= 0.0 {
                    return None;
                }
                if s < w {
                    let r = 1.0 / s - 1.0 / w;
                    value += self.gain * r * r;
                    // d/ds (1/s − 1/w)² = −2 (1/s − 1/w)/s²; ds/dq = sign.
                    grad[i] += self.gain * sign * (-2.0 * r / (s * s));
                }
            }
        }
        Some((value, grad))
    }

    /// Whether `q` is more than the zone away from every limit (L = 0, ∇L = 0).
    pub fn outside_zone(&self, q: &Q7) -> bool {
        (0..7).all(|i| q[i] - self.lower[i] >= self.zone && self.upper[i] - q[i] >= self.zone)
    }
}

/// The rank barrier `R(q)` (module docs, "Rank of the feature Jacobian"):
/// with `σ_i` the singular values of the marker's Jacobian J (3 × 7) and
/// σ_f the floor,
///
/// ```text
/// R(q) = k_σ Σ_i ℓ(σ_i − σ_f),   ℓ(s) = (1/s − 1/w)² for s < w, 0 for s ≥ w   (w the zone)
/// ∇R   = 2 ⟨G J, ∂J/∂q_k⟩_F (k = 1..7),   G = V diag(f'(λ_i)) Vᵀ,   J Jᵀ = V diag(λ_i) Vᵀ
/// f(λ) = k_σ ℓ(√λ − σ_f),   f'(λ) = −k_σ (1/s − 1/w) / (s² √λ),   s = √λ − σ_f
/// ```
///
/// R is `F(J Jᵀ)` for the spectral function `F(A) = Σ f(λ_i(A))` (f is
/// convex: ℓ is convex and non-increasing, `√λ − σ_f` concave). F is
/// differentiable with gradient `G = f'(A)` wherever f is, also where
/// eigenvalues coincide (Lewis, "Derivatives of spectral functions", Math.
/// Oper. Res. 1996), and `A ↦ f'(A)` is Lipschitz in the Frobenius norm
/// with the constant of f′ on an interval holding both spectra (Kittaneh,
/// 1985), so locally Lipschitz here; `∂(J Jᵀ)/∂q_k = J_k' Jᵀ + J J_k'ᵀ`
/// with `J_k' = ∂J/∂q_k` ([`Panda::marker_jacobian_and_derivatives`]), so
/// `∂R/∂q_k = tr(G ∂(J Jᵀ)/∂q_k) = 2 ⟨G J, J_k'⟩_F`. So R is C¹ with a
/// locally Lipschitz gradient where every σ_i > σ_f, 0 (with ∇R = 0)
/// where every σ_i ≥ σ_f + w, and `R → ∞` as σ_min → σ_f.
///
/// **The floor it keeps** (proven, continuous time, exact camera): along a
/// motion with `E(t) ≤ E(0)`, `k_σ ℓ(σ_min − σ_f) ≤ R ≤ E(0)`, so
/// `1/s − 1/w ≤ √(E(0)/k_σ)` with `s = σ_min − σ_f`, i.e.
///
/// ```text
/// σ_min(J(q(t))) ≥ σ_f + 1 / (1/w + √(E(0)/k_σ))        (RankBarrier::floor_kept)
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankBarrier {
    /// The floor σ_f \[m/rad\].
    pub floor: f64,
    /// Width w of the zone above the floor where the barrier acts \[m/rad\].
    pub zone: f64,
    /// k_σ \[J m²/rad²\]; 0 turns the barrier off.
    pub gain: f64,
}

impl RankBarrier {
    /// The least σ_min(J) a motion with energy at most `energy` (the start's
    /// E(0)) can reach: `σ_f + 1/(1/w + √(E/k_σ))` (the type's docs); the
    /// floor itself with the barrier off.
    pub fn floor_kept(&self, energy: f64) -> f64 {
        if self.gain > 0.0 {
            self.floor + 1.0 / (1.0 / self.zone + (energy.max(0.0) / self.gain).sqrt())
        } else {
            self.floor
        }
    }

    /// `R(q)` and `∇R(q)`; `None` at or below the floor (with the barrier on).
    #[inline]
    pub fn value_and_gradient(&self, panda: &Panda, q: &Q7) -> Option<(f64, Q7)> {
        if self.gain == 0.0 {
            return Some((0.0, Q7::zeros()));
        }
        let (kin, _, j) = panda.marker_kinematics(q);
        let eig = (j * j.transpose()).symmetric_eigen();
        let mut value = 0.0;
        let mut slopes = Vec3::zeros();
        for (i, &lambda) in eig.eigenvalues.iter().enumerate() {
            let sigma = lambda.max(0.0).sqrt();
            let s = sigma - self.floor;
            if s <= 0.0 {
                return None;
            }
            if s < self.zone {
                let r = 1.0 / s - 1.0 / self.zone;
                value += self.gain * r * r;
                slopes[i] = -self.gain * r / (s * s * sigma);
            }
        }
        if value == 0.0 {
            return Some((0.0, Q7::zeros()));
        }
        // ∂J/∂q only inside the zone, where R acts.
        let dj = SerialChain::<7>::point_jacobian_derivatives(&kin, &j);
        let v = &eig.eigenvectors;
        let gj = v * Mat3::from_diagonal(&slopes) * v.transpose() * j;
        Some((value, Q7::from_fn(|k, _| 2.0 * gj.dot(&dj[k]))))
    }
}

/// What a start or goal was refused for.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// The feature Jacobian is near rank loss.
    #[error("the feature Jacobian's smallest singular value {sigma:.3e} m/rad is below the floor {floor:.3e} m/rad: the arm is too close to a singularity there")]
    RankLoss {
        /// σ_min(J).
        sigma: f64,
        /// The floor.
        floor: f64,
    },
    /// The goal inside the rank barrier's zone.
    #[error("the goal's smallest singular value of the feature Jacobian {sigma:.3e} m/rad is inside the rank barrier's zone (below rank_floor + rank_zone = {edge:.3e} m/rad): lower rank_zone, or move the goal away from a singularity")]
    GoalInRankZone {
        /// σ_min(J(q*)).
        sigma: f64,
        /// σ_f + w_σ.
        edge: f64,
    },
    /// Outside the joint limits (or inside the barrier zone, for a goal).
    #[error("joint {joint} at {value:.4} rad is outside the allowed range [{lower:.4}, {upper:.4}] rad")]
    JointLimit {
        /// 1-based joint number.
        joint: usize,
        /// q_i.
        value: f64,
        /// The allowed lower bound.
        lower: f64,
        /// The allowed upper bound.
        upper: f64,
    },
    /// The energy certificate does not hold.
    #[error("the energy certificate fails: E(0) = {energy:.4} ≥ α ψ(1) = {level:.4}")]
    Uncertified {
        /// E(0).
        energy: f64,
        /// The level.
        level: f64,
    },
    /// The goal point cannot be reached by the arm (inverse kinematics failed).
    #[error("no configuration inside the limits puts the marker at the goal (inverse kinematics left {residual:.3e} m)")]
    Unreachable {
        /// The residual \[m\].
        residual: f64,
    },
    /// The marker is not in view, or the core refused.
    #[error("{0}")]
    Core(Error),
}

impl From<Error> for Refusal {
    fn from(e: Error) -> Self {
        Refusal::Core(e)
    }
}

/// Tuning of the Panda's law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// α \[J\].
    pub alpha: f64,
    /// Joint damping (diagonal of B) \[N m s/rad\].
    pub damping: f64,
    /// Posture stiffness on the joints that do not move the marker
    /// \[N m/rad\] (joint 7 for a marker on the flange axis).
    pub posture: f64,
    /// Posture stiffness on the joints that move the marker \[N m/rad\]
    /// (0 by default: module docs).
    pub posture_task: f64,
    /// Limit barrier gain k_l.
    pub limit_gain: f64,
    /// Limit barrier zone w \[rad\].
    pub limit_zone: f64,
    /// The floor on σ_min(J) \[m/rad\].
    pub rank_floor: f64,
    /// The rank barrier's gain k_σ \[J m²/rad²\] ([`RankBarrier`]; 0: off;
    /// 0.01 in both presets, where it removes the floor crossings of the
    /// runs without it: docs/panda.md).
    pub rank_gain: f64,
    /// The rank barrier's zone above the floor \[m/rad\].
    pub rank_zone: f64,
    /// Descend the barrier potential ψ(φ) (true) or φ itself.
    pub barrier: bool,
    /// The potential's shaping c ≥ 0 ([`SecondOrder::with_shaping`]:
    /// `dP/dφ = 1 + c√φ`, times the barrier's factor): a push that grows
    /// away from the goal, 1 at the goal (the local rate there is kept).
    /// P∘φ is an NF of the same set, so the energy argument is unchanged
    /// with αP(φ) in place of αψ(φ) (proven: the core's docs).
    pub shaping: f64,
    /// A border \[px\] taken off every image edge of the safe set: a marker
    /// seen as a blob of this radius is measured whole only while its
    /// centre keeps this far from the edges (a clipped blob's centroid is
    /// pulled inwards by several pixels, measured in MuJoCo).
    pub border_px: f64,
    /// The prism NF's exponent k (2.5 in both presets; module docs, "The NF").
    pub nf_k: f64,
    /// The prism NF's form: [`Form::Paper`] (k ≥ 5) or [`Form::Affine`]
    /// (k ≥ 5/2, no plateau at the facets; both presets).
    pub nf_form: Form,
}

impl Gains {
    /// The `panda-stereo-sampled` preset's gains: a 30 Hz camera one frame
    /// late cannot carry the continuous preset's stiffness (α = 400, B = 12
    /// leaves the view in most sampled runs, measured), so α = 80, B = 6
    /// (α = 120 left the view once in 50 `compare` starts, α = 60 was 15 %
    /// slower: docs/panda.md).
    pub fn sampled() -> Self {
        Self {
            alpha: 80.0,
            damping: 6.0,
            border_px: 12.0,
            ..Self::default()
        }
    }
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            alpha: 400.0,
            damping: 12.0,
            posture: 0.5,
            posture_task: 0.0,
            limit_gain: 0.02,
            limit_zone: 0.2,
            rank_floor: 0.05,
            rank_gain: 0.01,
            rank_zone: 0.05,
            barrier: false,
            shaping: 0.0,
            border_px: 0.0,
            nf_k: 2.5,
            nf_form: Form::Affine,
        }
    }
}

/// The whole set-up: arm, rig, NF and law.
#[derive(Debug, Clone, Copy)]
pub struct PandaServo {
    /// The arm (also the controller's model).
    pub panda: Panda,
    /// The prism NF pulled back through the rig placed in the world.
    pub pullback: StereoPullback,
    /// The cameras' pixel calibration.
    pub calibration: StereoCalibration,
    /// α, B and the barrier potential.
    pub law: SecondOrder<7>,
    /// The limit barrier.
    pub limits: LimitBarrier,
    /// The posture stiffness per joint, `K_p = diag(k_p,i)`.
    pub posture_gain: Q7,
    /// q*: the rest posture on the goal's self-motion manifold.
    pub rest: Q7,
    /// The rank barrier `R(q)`; its floor σ_f is also the run monitor's
    /// (a run that falls below it ends as singular), with the barrier on or
    /// off.
    pub rank: RankBarrier,
}

/// The Panda's "ready" posture, the seed of the goal's inverse kinematics.
pub const READY: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

/// The rig of the `panda-stereo` presets: the stereo scenarios' pair
/// (0.2 m baseline, f = 500 px, 640 × 480 px) at `(0.45, −1.0, 0.5)` m,
/// looking along the world's +y with its rows pointing down (−z).
pub fn preset_rig() -> Result<(StereoRig, StereoCalibration), Error> {
    preset_rig_with_border(0.0)
}

/// [`preset_rig`] with `border` \[px\] taken off every edge of the rig's FOV.
///
/// # Errors
/// [`Error`] for a border that leaves no image.
pub fn preset_rig_with_border(border: f64) -> Result<(StereoRig, StereoCalibration), Error> {
    let axis = |principal: f64, size: f64| Intrinsics::new(500.0, principal, size);
    let camera = PinholeIntrinsics {
        columns: axis(320.0, 640.0)?,
        rows: axis(240.0, 480.0)?,
    };
    let calibration = StereoCalibration::new(camera, camera, Some(2.0))?;
    let (cols, rows) = calibration.limits();
    let b = border / 500.0;
    let (cols, rows) = (
        fovservo::Fov::new(cols.min() + b, cols.max() - b)?,
        fovservo::Fov::new(rows.min() + b, rows.max() - b)?,
    );
    // Columns of R: the rig's x (right), y (down), z (optical axis) in the world.
    let r = Mat3::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0);
    let rig = StereoRig::new(0.2, cols, rows)?.with_pose(r, Vec3::new(0.45, -1.0, 0.5))?;
    Ok((rig, calibration))
}

/// The goal of the presets in the world: 1 m in front of the pair, 5 cm
/// below its axis — the stereo scenarios' goal `(0, 0.05, 1)` in the rig.
pub const GOAL: [f64; 3] = [0.45, 0.0, 0.45];

/// σ_min of a 3 × 7 Jacobian (square root of the smallest eigenvalue of J Jᵀ).
pub fn sigma_min(j: &super::panda::J37) -> f64 {
    (j * j.transpose()).symmetric_eigenvalues().min().max(0.0).sqrt()
}

impl PandaServo {
    /// The set-up for an arm, a placed rig, its calibration, a goal point
    /// in the world and the gains. Solves the goal's inverse kinematics
    /// from [`READY`] for the rest posture q*.
    ///
    /// # Errors
    /// [`Refusal`]: the goal out of view or reach, q* in a limit zone,
    /// `σ_min(J(q*))` at or below the floor or (with the rank barrier) inside
    /// its zone ([`Refusal::GoalInRankZone`]), a `rank_floor`, `rank_gain` or
    /// `rank_zone` that is not a positive finite number (`Error::NotPositive`
    /// naming it; `rank_gain = 0` turns the barrier off).
    pub fn new(
        panda: Panda,
        rig: StereoRig,
        calibration: StereoCalibration,
        goal: Vec3,
        gains: Gains,
    ) -> Result<Self, Refusal> {
        let (cols, rows) = (rig.columns(), rig.rows());
        let goal_image = rig.image(goal).map_err(Error::from)?;
        let nf = PrismNf::with_form(cols, rows, 0.05, gains.nf_k, goal_image, gains.nf_form)?;
        let pullback = StereoPullback::new(rig, nf)?;
        let law = SecondOrder::new(gains.alpha, M7::identity() * gains.damping, None)?
            .with_barrier(gains.barrier)
            .with_shaping(gains.shaping)?;
        let limits = LimitBarrier {
            lower: panda.lower(),
            upper: panda.upper(),
            zone: gains.limit_zone,
            gain: gains.limit_gain,
        };
        let rest = inverse_kinematics(&panda, &limits, goal, Q7::from_column_slice(&READY))?;
        if !(gains.rank_floor > 0.0 && gains.rank_floor.is_finite()) {
            return Err(Refusal::Core(Error::NotPositive {
                name: "rank_floor",
                value: gains.rank_floor,
            }));
        }
        let sigma = sigma_min(&panda.feature_jacobian(rest));
        if sigma <= gains.rank_floor {
            return Err(Refusal::RankLoss {
                sigma,
                floor: gains.rank_floor,
            });
        }
        let rank = RankBarrier {
            floor: gains.rank_floor,
            zone: gains.rank_zone,
            gain: gains.rank_gain,
        };
        if rank.gain != 0.0 {
            for (name, value) in [("rank_gain", rank.gain), ("rank_zone", rank.zone)] {
                if !(value > 0.0 && value.is_finite()) {
                    return Err(Refusal::Core(Error::NotPositive { name, value }));
                }
            }
            // The goal outside the zone: R = 0 and ∇R = 0 there.
            if sigma < rank.floor + rank.zone {
                return Err(Refusal::GoalInRankZone {
                    sigma,
                    edge: rank.floor + rank.zone,
                });
            }
        }
        Ok(Self {
            panda,
            pullback,
            calibration,
            law,
            limits,
            posture_gain: posture_gains(&panda, rest, gains),
            rest,
            rank,
        })
    }

    /// The presets' set-up: the vendored Panda, [`preset_rig`], [`GOAL`].
    ///
    /// # Errors
    /// As [`PandaServo::new`].
    pub fn preset(gains: Gains) -> Result<Self, Refusal> {
        let (rig, calibration) = preset_rig_with_border(gains.border_px)?;
        Self::new(Panda::vendored(), rig, calibration, Vec3::from(GOAL), gains)
    }

    /// `V(q)` without the NF (posture, limits and rank), and its gradient.
    #[inline]
    fn shaping(&self, q: &Q7) -> Option<(f64, Q7)> {
        let (l, gl) = self.limits.value_and_gradient(q)?;
        let (r, gr) = self.rank.value_and_gradient(&self.panda, q)?;
        let d = q - self.rest;
        let kd = self.posture_gain.component_mul(&d);
        Some((l + r + 0.5 * kd.dot(&d), gl + gr + kd))
    }

    /// The torque at an image `y` with Jacobian `Dc` (measured or exact).
    ///
    /// # Errors
    /// [`Error`] outside the NF's domain, or at a joint limit.
    #[inline]
    pub fn torque_at_image(&self, y: Vec3, dc: Mat3, q: &Q7, q_dot: &Q7) -> Result<(Q7, f64), Error> {
        let at = self.pullback.evaluate_image(y, dc)?;
        let (_, grad_shape) = self.shaping(q).ok_or(Error::NotRepresentable {
            what: "the joint-limit or rank barrier at its bound",
        })?;
        let j = self.panda.feature_jacobian(*q);
        let grad =
            j.transpose() * at.grad_task * self.law.gradient_scale(at.phi) + grad_shape / self.law.alpha();
        Ok((
            self.law.torque_from(grad, *q_dot, self.panda.gravity(*q))?,
            at.phi,
        ))
    }

    /// The classical IBVS law as a force with damping, in joint space, with
    /// the NF law's posture, limit and rank terms:
    /// `τ = −λ (Dc J)⁺ (y − y*) − ∇P − ∇L − ∇R − B q̇ + g(q)` with `(Dc J)⁺` the
    /// 7 × 3 Moore–Penrose inverse (no FOV guarantee; the baseline of
    /// `fovservo compare` and of the MuJoCo cross-check). The posture acts
    /// on joint 7 only, in the null space of J (module docs), so it does not
    /// move the marker; the limit barrier keeps the joints inside their
    /// limits as for the NF law.
    ///
    /// # Errors
    /// [`Error::NotRepresentable`] when `Dc J` is singular or q is at a limit.
    pub fn classical_torque_at_image(
        &self,
        gain: f64,
        y: Vec3,
        dc: Mat3,
        q: &Q7,
        q_dot: &Q7,
    ) -> Result<Q7, Error> {
        let a = dc * self.panda.feature_jacobian(*q);
        let inv = (a * a.transpose()).try_inverse().ok_or(Error::NotRepresentable {
            what: "the classical law's pseudo-inverse at a singular Dc J",
        })?;
        let (_, grad_shape) = self.shaping(q).ok_or(Error::NotRepresentable {
            what: "the joint-limit or rank barrier at its bound",
        })?;
        let e = y - self.pullback.image_nf().goal();
        Ok(
            -(a.transpose() * (inv * e)) * gain - grad_shape - self.law.damping() * q_dot
                + self.panda.gravity(*q),
        )
    }

    /// What the servo applies when a law has nothing to say (an infeasible
    /// CBF-QP): damping and gravity compensation, `τ = −B q̇ + g(q)`.
    pub fn fallback(&self, q: &Q7, q_dot: &Q7) -> Q7 {
        self.panda.gravity(*q) - self.law.damping() * q_dot
    }

    /// The torque with the exact marker position (a continuous, exact camera).
    ///
    /// # Errors
    /// As [`PandaServo::torque_at_image`], and when the marker is out of view.
    #[inline]
    pub fn torque(&self, q: &Q7, q_dot: &Q7) -> Result<(Q7, f64), Error> {
        let x = self.panda.feature_point(*q);
        let (y, dc) = self.pullback.rig().image_and_jacobian(x).map_err(Error::from)?;
        self.torque_at_image(y, dc, q, q_dot)
    }

    /// The energy certificate: `E = α ψ(φ) + P + L + R + ½ q̇ᵀMq̇` against `α ψ(1)`.
    ///
    /// # Errors
    /// [`Error`] when the marker is out of view or q at a limit.
    pub fn certificate(&self, q: &Q7, q_dot: &Q7) -> Result<Certificate, Error> {
        let phi = self.pullback.value(self.panda.feature_point(*q))?;
        let (shape, _) = self.shaping(q).ok_or(Error::NotRepresentable {
            what: "the joint-limit or rank barrier at its bound",
        })?;
        let kinetic = 0.5 * q_dot.dot(&(self.panda.mass_matrix(*q) * q_dot));
        Ok(self.law.certificate_from(phi, kinetic + shape))
    }

    /// Refuses a start at a limit, near rank loss, or without the certificate.
    ///
    /// # Errors
    /// [`Refusal`].
    pub fn check_start(&self, q: &Q7, q_dot: &Q7) -> Result<Certificate, Refusal> {
        for i in 0..7 {
            if !(q[i] > self.limits.lower[i] && q[i] < self.limits.upper[i]) {
                return Err(Refusal::JointLimit {
                    joint: i + 1,
                    value: q[i],
                    lower: self.limits.lower[i],
                    upper: self.limits.upper[i],
                });
            }
        }
        let sigma = sigma_min(&self.panda.feature_jacobian(*q));
        if sigma <= self.rank.floor {
            return Err(Refusal::RankLoss {
                sigma,
                floor: self.rank.floor,
            });
        }
        let c = self.certificate(q, q_dot)?;
        if !c.holds() {
            return Err(Refusal::Uncertified {
                energy: c.energy,
                level: c.level,
            });
        }
        Ok(c)
    }

    /// The pixels both cameras see of a world point (right = camera 1).
    ///
    /// # Errors
    /// When the point is behind the pair.
    pub fn pixels(&self, x: Vec3) -> Result<StereoPixels, Error> {
        let y = self.pullback.rig().image(x).map_err(Error::from)?;
        Ok(self.pixels_of_image(y))
    }

    /// Pixels from a normalised image.
    pub fn pixels_of_image(&self, y: Vec3) -> StereoPixels {
        let (left, right) = self.calibration.intrinsics();
        StereoPixels {
            left: Pixel {
                u: left.columns.to_pixel(y[1]),
                v: left.rows.to_pixel(y[2]),
            },
            right: Pixel {
                u: right.columns.to_pixel(y[0]),
                v: right.rows.to_pixel(y[2]),
            },
        }
    }

    /// The largest pixel distance between two frames (over the four coordinates).
    pub fn pixel_error(a: &StereoPixels, b: &StereoPixels) -> f64 {
        (a.left.u - b.left.u)
            .abs()
            .max((a.left.v - b.left.v).abs())
            .max((a.right.u - b.right.u).abs())
            .max((a.right.v - b.right.v).abs())
    }

    /// The smallest distance of a frame's pixels to the image borders \[px\]
    /// (negative outside).
    pub fn fov_margin_px(&self, p: &StereoPixels) -> f64 {
        let (left, right) = self.calibration.intrinsics();
        let m = |u: f64, i: &Intrinsics| u.min(i.width - u);
        m(p.left.u, &left.columns)
            .min(m(p.left.v, &left.rows))
            .min(m(p.right.u, &right.columns))
            .min(m(p.right.v, &right.rows))
    }

    /// The normalised image of a pixel frame.
    ///
    /// # Errors
    /// As [`Calibration::normalise`].
    pub fn normalise(&self, p: &StereoPixels) -> Result<Vec3, fovservo::servo::FrameError> {
        Ok(self.calibration.normalise(p)?.image)
    }
}

/// `k_p,i`: `posture` on the joints whose column of `J` vanishes at q*
/// (they do not move the marker; for the Panda with the marker on the
/// flange axis, joint 7 everywhere), `posture_task` on the others.
fn posture_gains(panda: &Panda, rest: Q7, gains: Gains) -> Q7 {
    let j = panda.feature_jacobian(rest);
    Q7::from_fn(|i, _| {
        if j.column(i).norm() < 1e-12 {
            gains.posture
        } else {
            gains.posture_task
        }
    })
}

/// Damped least-squares inverse kinematics for the marker at `goal`, with a
/// pull towards `seed` in the null space; the result must lie outside the
/// limit zones.
pub fn inverse_kinematics(panda: &Panda, limits: &LimitBarrier, goal: Vec3, seed: Q7) -> Result<Q7, Refusal> {
    let mut q = seed;
    let mut residual = f64::INFINITY;
    for iteration in 0..600 {
        let (x, j) = panda.marker_and_jacobian(&q);
        let e = goal - x;
        residual = e.norm();
        if residual < 1e-12 {
            break;
        }
        let jjt = j * j.transpose() + Mat3::identity() * 1e-6;
        let Some(inv) = jjt.try_inverse() else { break };
        let pinv = j.transpose() * inv;
        let null = M7::identity() - pinv * j;
        // The posture pull first, then plain Gauss–Newton to full precision.
        let pull = if iteration < 300 { 0.1 } else { 0.0 };
        q += pinv * e + null * (seed - q) * pull;
        for i in 0..7 {
            q[i] = q[i].clamp(limits.lower[i] + limits.zone, limits.upper[i] - limits.zone);
        }
    }
    if residual > 1e-9 {
        return Err(Refusal::Unreachable { residual });
    }
    if !limits.outside_zone(&q) {
        let i = (0..7)
            .find(|&i| q[i] - limits.lower[i] < limits.zone || limits.upper[i] - q[i] < limits.zone)
            .unwrap_or(0);
        return Err(Refusal::JointLimit {
            joint: i + 1,
            value: q[i],
            lower: limits.lower[i] + limits.zone,
            upper: limits.upper[i] - limits.zone,
        });
    }
    Ok(q)
}
