//! Image-based model predictive control (MPC), the second modern baseline
//! (after Allibert, Courtial & Chaumette 2010; Falanga et al. 2018): each
//! frame, a short-horizon QP over the commands, with the image dynamics
//! linearised at the current state, the FOV facets and the collar as linear
//! constraints on the predicted images, and the command limits.
//!
//! ```text
//! first order     y_{k+1} = y_k + Δ Dc u_k                         (Dc frozen at the current x)
//! second order    y_{k+1} = y_k + Δ ẏ_k + ½Δ² (G τ_k + ÿ₀),  ẏ_{k+1} = ẏ_k + Δ (G τ_k + ÿ₀)
//!                 (G, ÿ₀ of [`ImageDynamics`], frozen; exact for a held torque on the frozen model)
//! reference       first:  r_k = y* + (1 − λΔ)^k (y₀ − y*)
//!                 second: r_k = y* + (e₀ + (ė₀ + ω e₀) t_k) e^{−ω t_k},  t_k = kΔ   (critically damped)
//! QP              min  Σ_{k=1..H} ‖y_k − r_k‖² + ε Σ_{k=0..H−1} s² ‖v_k − v̄‖²
//!                 s.t. w_jᵀ y_k + c_j ≥ 0            every facet j, k = 1..H
//!                      ‖u_k‖ ≤ v_max                  (second-order cone)   or   |τ_k,i| ≤ τ_max,i
//! applied         the first command v₀ (receding horizon), held for Δ
//! ```
//!
//! `v_k` is `u_k` or `τ_k`, `v̄` is 0 or the gravity torque `g(q)` (so that the
//! regulariser does not pull the goal off its equilibrium), and `s²` is the
//! mean squared singular value of the first step's input map (`ΔDc` or
//! `½Δ²G`), which makes ε dimensionless.
//!
//! # Tuning: the same local rate as every other law
//! The predicted images are affine in the commands with a block lower
//! triangular map whose diagonal blocks (`ΔDc`, `½Δ²G`) are invertible, so
//! without active constraints and with ε → 0 the minimiser tracks the
//! reference exactly: the first command is `u₀ = −λ Dc⁻¹ (y₀ − y*)`, the
//! classical law with the same λ (first order), and the image follows the
//! critically damped response at ω (second order). λ and ω are set by
//! `fovservo compare` to the NF law's slowest local rate and frequency at the
//! goal, as for the classical laws. With ε = [`INPUT_WEIGHT`] = 10⁻⁴ > 0 the
//! regulariser slows the first command slightly; the tests check that near
//! the goal it is the classical command `−λ Dc⁻¹ e` to within 1 %.
//!
//! Horizon and step: [`DEFAULT_HORIZON`] = 10 steps of the camera period
//! (1/30 s: a third of a second of look-ahead, about the time the nominal
//! law needs to cross a tenth of the image), the step of a continuous camera
//! being [`DEFAULT_STEP`].
//!
//! # Convexity, infeasibility, fallback
//! The objective is a positive definite quadratic (ε > 0) and the
//! constraints are affine or second-order cones, so each frame's problem is
//! a convex conic QP; it is solved by the clarabel interior-point solver.
//! It can be infeasible (momentum or a measured image outside the safe set
//! that no admissible command brings back within the horizon), or the
//! solver can stop without an answer: [`Error::Infeasible`] or
//! [`Error::SolverFailed`], after which the servo issues its **fallback**
//! (zero velocity; damping and gravity compensation `−B q̇ + g(q)`), counted
//! by the simulator.
//!
//! # Cost
//! Unlike everything else in the core, this module **allocates** (the
//! solver's sparse matrices and work space) and iterates to a tolerance: it
//! exists only with the `mpc` feature (which needs `std`) and is a baseline
//! for comparisons, not part of the real-time core. The MPC's guarantees are
//! those of its frozen model over the horizon: the predicted images respect
//! every facet (checked in the tests); the true ones need not.

use std::vec;
use std::vec::Vec;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use crate::control::cbf::ImageDynamics;
use crate::control::saturate;
use crate::control::shield::ImageFacets;
use crate::error::{self, Error};
use crate::math::{MatN, Real, VecN};

/// The longest horizon accepted (steps).
pub const MAX_HORIZON: usize = 60;

/// The default horizon (steps of the camera period).
pub const DEFAULT_HORIZON: usize = 10;

/// The MPC's step \[s\] under a continuous camera (the usual 30 Hz period).
pub const DEFAULT_STEP: Real = 1.0 / 30.0;

/// ε, the dimensionless weight of the command regulariser (module docs).
pub const INPUT_WEIGHT: Real = 1e-4;

/// Which plant the MPC commands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind<const N: usize> {
    Velocity {
        rate: Real,
        speed_limit: Option<Real>,
    },
    Force {
        frequency: Real,
        torque_limit: Option<VecN<N>>,
        damping: MatN<N>,
    },
}

/// The image-based MPC (module docs).
///
/// # Example
/// ```
/// use fovservo::control::mpc::Mpc;
/// use fovservo::control::PolytopeNf;
/// use fovservo::{CameraMap, ChainNf, Fov, NavigationFunction, Rig, Vec2};
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// let nf = ChainNf::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
/// let mpc = Mpc::velocity(nf.goal(), 1.0, 10, 1.0 / 30.0, Some(0.5))?;
/// let x = Vec2::new(0.5, 3.0);
/// let (y, dc) = (rig.image(x)?, rig.jacobian(x)?);
/// let plan = mpc.plan_velocity(y, dc, &nf.facets())?;
/// assert!(plan.command.norm() <= 0.5 + 1e-9);
/// assert_eq!(plan.predicted.len(), 10);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mpc<const N: usize = 2> {
    kind: Kind<N>,
    horizon: usize,
    step: Real,
    goal_image: VecN<N>,
}

/// A solved plan: the command to apply now, and the predicted images.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan<const N: usize> {
    /// The first command (velocity or torque).
    pub command: VecN<N>,
    /// Every command of the horizon.
    pub commands: Vec<VecN<N>>,
    /// The predicted images `y_1 … y_H` on the frozen model.
    pub predicted: Vec<VecN<N>>,
}

fn check_horizon(horizon: usize, step: Real) -> Result<(), Error> {
    if horizon == 0 || horizon > MAX_HORIZON {
        return Err(Error::WrongDimension {
            given: horizon,
            expected: MAX_HORIZON,
        });
    }
    error::positive("MPC step [s]", step)?;
    Ok(())
}

impl<const N: usize> Mpc<N> {
    /// The first-order MPC: reference rate `λ` \[1/s\] (`λΔ < 1`), horizon
    /// `H` steps of `Δ` \[s\], optional speed limit \[m/s\].
    ///
    /// # Errors
    /// [`Error::NotPositive`], [`Error::NonFinite`]; [`Error::WrongDimension`]
    /// for a horizon outside `1..=MAX_HORIZON`; [`Error::EmptyRange`] when
    /// `λΔ ≥ 1` (the reference would overshoot).
    pub fn velocity(
        goal_image: VecN<N>,
        rate: Real,
        horizon: usize,
        step: Real,
        speed_limit: Option<Real>,
    ) -> Result<Self, Error> {
        error::positive("MPC rate λ [1/s]", rate)?;
        check_horizon(horizon, step)?;
        if rate * step >= 1.0 {
            return Err(Error::EmptyRange {
                name: "MPC rate × step (λΔ must be < 1)",
                lower: rate * step,
                upper: 1.0,
            });
        }
        error::positive_if_given("speed limit", speed_limit)?;
        error::each_finite("goal", goal_image.iter())?;
        Ok(Self {
            kind: Kind::Velocity { rate, speed_limit },
            horizon,
            step,
            goal_image,
        })
    }

    /// The second-order MPC: reference frequency `ω` \[rad/s\], horizon,
    /// step, per-axis torque limits, and the damping `B` of the fallback
    /// `−B q̇ + g(q)`.
    ///
    /// # Errors
    /// As [`Mpc::velocity`].
    pub fn force(
        goal_image: VecN<N>,
        frequency: Real,
        horizon: usize,
        step: Real,
        torque_limit: Option<VecN<N>>,
        damping: MatN<N>,
    ) -> Result<Self, Error> {
        error::positive("MPC frequency ω [rad/s]", frequency)?;
        check_horizon(horizon, step)?;
        error::each_positive_if_given("torque limit", torque_limit)?;
        error::each_finite("goal or damping", goal_image.iter().chain(damping.iter()))?;
        Ok(Self {
            kind: Kind::Force {
                frequency,
                torque_limit,
                damping,
            },
            horizon,
            step,
            goal_image,
        })
    }

    /// 1 (velocity) or 2 (torque).
    pub fn order(&self) -> u8 {
        match self.kind {
            Kind::Velocity { .. } => 1,
            Kind::Force { .. } => 2,
        }
    }

    /// The horizon (steps).
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The step Δ \[s\].
    pub fn step(&self) -> Real {
        self.step
    }

    /// λ (first order) or ω (second order).
    pub fn rate(&self) -> Real {
        match self.kind {
            Kind::Velocity { rate, .. } => rate,
            Kind::Force { frequency, .. } => frequency,
        }
    }

    /// The speed limit (first order).
    pub fn speed_limit(&self) -> Option<Real> {
        match self.kind {
            Kind::Velocity { speed_limit, .. } => speed_limit,
            Kind::Force { .. } => None,
        }
    }

    /// The torque limits (second order).
    pub fn torque_limit(&self) -> Option<VecN<N>> {
        match self.kind {
            Kind::Velocity { .. } => None,
            Kind::Force { torque_limit, .. } => torque_limit,
        }
    }

    /// The fallback's damping (second order; zero for first order).
    pub fn damping(&self) -> MatN<N> {
        match self.kind {
            Kind::Velocity { .. } => MatN::<N>::zeros(),
            Kind::Force { damping, .. } => damping,
        }
    }

    /// The goal image.
    pub fn goal_image(&self) -> VecN<N> {
        self.goal_image
    }

    /// The first-order plan at image `y` with image Jacobian `Dc`.
    ///
    /// # Errors
    /// [`Error::Infeasible`], [`Error::SolverFailed`]; [`Error::WrongDimension`]
    /// when called on a second-order MPC.
    pub fn plan_velocity(&self, y: VecN<N>, dc: MatN<N>, facets: &ImageFacets<N>) -> Result<Plan<N>, Error> {
        let Kind::Velocity { rate, speed_limit } = self.kind else {
            return Err(Error::WrongDimension {
                given: 1,
                expected: 2,
            });
        };
        let (h, d) = (self.horizon, self.step);
        let e0 = y - self.goal_image;
        let decay = 1.0 - rate * d;
        let mut reference = Vec::with_capacity(h);
        let mut p = 1.0;
        for _ in 0..h {
            p *= decay;
            reference.push(self.goal_image + e0 * p);
        }
        // y_k = y₀ + Σ_{j<k} Δ Dc u_j.
        let block = dc * d;
        let maps: Vec<Vec<MatN<N>>> = (1..=h).map(|k| vec![block; k]).collect();
        let offsets = vec![y; h];
        let scale = block.norm_squared() / N as Real;
        let cones = Cones::Speed(speed_limit);
        let mut plan = self.solve(
            &maps,
            &offsets,
            &reference,
            VecN::<N>::zeros(),
            scale,
            facets,
            cones,
        )?;
        plan.command = saturate::norm(plan.command, speed_limit);
        Ok(plan)
    }

    /// The second-order plan at image `y` with the image-space model and
    /// the gravity torque `g(q)`.
    ///
    /// # Errors
    /// As [`Mpc::plan_velocity`] (on a first-order MPC).
    pub fn plan_force(
        &self,
        y: VecN<N>,
        model: &ImageDynamics<N>,
        gravity: VecN<N>,
        facets: &ImageFacets<N>,
    ) -> Result<Plan<N>, Error> {
        let Kind::Force {
            frequency: w,
            torque_limit,
            ..
        } = self.kind
        else {
            return Err(Error::WrongDimension {
                given: 2,
                expected: 1,
            });
        };
        let (h, d) = (self.horizon, self.step);
        let e0 = y - self.goal_image;
        let e0_dot = model.velocity;
        let mut reference = Vec::with_capacity(h);
        let mut maps = Vec::with_capacity(h);
        let mut offsets = Vec::with_capacity(h);
        for k in 1..=h {
            let t = k as Real * d;
            reference.push(self.goal_image + (e0 + (e0_dot + e0 * w) * t) * (-w * t).exp());
            // y_k = y₀ + kΔ ẏ₀ + Σ_{j<k} Δ² (k − j − ½) (G τ_j + ÿ₀).
            let mut row = Vec::with_capacity(k);
            let mut offset = y + model.velocity * t;
            for j in 0..k {
                let c = d * d * ((k - j) as Real - 0.5);
                row.push(model.input * c);
                offset += model.drift * c;
            }
            maps.push(row);
            offsets.push(offset);
        }
        let scale = (model.input * (0.5 * d * d)).norm_squared() / N as Real;
        self.solve(
            &maps,
            &offsets,
            &reference,
            gravity,
            scale,
            facets,
            Cones::Torque(torque_limit),
        )
    }

    /// Assembles and solves the conic QP over `z = (v_0, …, v_{H−1})` with
    /// `y_k = offsets[k] + Σ_j maps[k][j] v_j`.
    #[allow(clippy::too_many_arguments)]
    fn solve(
        &self,
        maps: &[Vec<MatN<N>>],
        offsets: &[VecN<N>],
        reference: &[VecN<N>],
        rest: VecN<N>,
        scale: Real,
        facets: &ImageFacets<N>,
        cones: Cones<N>,
    ) -> Result<Plan<N>, Error> {
        let h = self.horizon;
        let n = N * h;
        let weight = INPUT_WEIGHT * scale;
        // Objective ½ zᵀ P z + qᵀ z with P = 2 (Σ L_kᵀ L_k + ε s² I), q = 2 (Σ L_kᵀ d_k − ε s² v̄).
        let mut p = vec![0.0; n * n];
        let mut q = vec![0.0; n];
        for (k, row) in maps.iter().enumerate() {
            let dk = offsets[k] - reference[k];
            for (a, la) in row.iter().enumerate() {
                let g = la.transpose() * dk;
                for r in 0..N {
                    q[a * N + r] += 2.0 * g[r];
                }
                for (b, lb) in row.iter().enumerate() {
                    let blk = la.transpose() * lb;
                    for r in 0..N {
                        for c in 0..N {
                            p[(a * N + r) * n + b * N + c] += 2.0 * blk[(r, c)];
                        }
                    }
                }
            }
        }
        for i in 0..n {
            p[i * n + i] += 2.0 * weight;
            q[i] -= 2.0 * weight * rest[i % N];
        }
        // Constraints A z + s = b, s in the cones.
        let mut a_rows: Vec<Vec<Real>> = Vec::new();
        let mut b: Vec<Real> = Vec::new();
        for (k, row) in maps.iter().enumerate() {
            for f in facets.as_slice() {
                // −wᵀ L_k z ≤ wᵀ offset_k + c
                let mut a = vec![0.0; n];
                for (j, lj) in row.iter().enumerate() {
                    let g = lj.transpose() * f.weights;
                    for r in 0..N {
                        a[j * N + r] = -g[r];
                    }
                }
                a_rows.push(a);
                b.push(f.weights.dot(&offsets[k]) + f.offset);
            }
        }
        let mut cone_list = vec![SupportedConeT::NonnegativeConeT(a_rows.len())];
        match cones {
            Cones::Torque(Some(limit)) => {
                for j in 0..h {
                    for r in 0..N {
                        for sign in [1.0, -1.0] {
                            let mut a = vec![0.0; n];
                            a[j * N + r] = sign;
                            a_rows.push(a);
                            b.push(limit[r]);
                        }
                    }
                }
                cone_list[0] = SupportedConeT::NonnegativeConeT(a_rows.len());
            }
            Cones::Speed(Some(limit)) => {
                for j in 0..h {
                    a_rows.push(vec![0.0; n]);
                    b.push(limit);
                    for r in 0..N {
                        let mut a = vec![0.0; n];
                        a[j * N + r] = -1.0;
                        a_rows.push(a);
                        b.push(0.0);
                    }
                    cone_list.push(SupportedConeT::SecondOrderConeT(N + 1));
                }
            }
            Cones::Torque(None) | Cones::Speed(None) => {}
        }
        if p.iter().chain(q.iter()).chain(b.iter()).any(|v| !v.is_finite()) {
            return Err(Error::NotRepresentable {
                what: "the MPC's problem",
            });
        }
        let p_csc = csc(n, n, |r, c| if r <= c { p[r * n + c] } else { 0.0 });
        let a_csc = csc(a_rows.len(), n, |r, c| a_rows[r][c]);
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .build()
            .map_err(|_| Error::SolverFailed {
                law: "mpc",
                status: "bad settings",
            })?;
        let mut solver = DefaultSolver::new(&p_csc, &q, &a_csc, &b, &cone_list, settings).map_err(|_| {
            Error::SolverFailed {
                law: "mpc",
                status: "bad problem data",
            }
        })?;
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {}
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                return Err(Error::Infeasible { law: "mpc" })
            }
            other => {
                return Err(Error::SolverFailed {
                    law: "mpc",
                    status: status_name(other),
                })
            }
        }
        let x = &solver.solution.x;
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::SolverFailed {
                law: "mpc",
                status: "non-finite solution",
            });
        }
        let commands: Vec<VecN<N>> = (0..h).map(|j| VecN::<N>::from_fn(|r, _| x[j * N + r])).collect();
        let predicted = maps
            .iter()
            .zip(offsets)
            .map(|(row, o)| row.iter().zip(&commands).fold(*o, |acc, (l, v)| acc + l * v))
            .collect();
        Ok(Plan {
            command: commands[0],
            commands,
            predicted,
        })
    }
}

/// The command limits as cones.
#[derive(Debug, Clone, Copy)]
enum Cones<const N: usize> {
    Speed(Option<Real>),
    Torque(Option<VecN<N>>),
}

fn status_name(s: SolverStatus) -> &'static str {
    match s {
        SolverStatus::Unsolved => "unsolved",
        SolverStatus::Solved => "solved",
        SolverStatus::PrimalInfeasible => "primal infeasible",
        SolverStatus::DualInfeasible => "dual infeasible",
        SolverStatus::AlmostSolved => "almost solved",
        SolverStatus::AlmostPrimalInfeasible => "almost primal infeasible",
        SolverStatus::AlmostDualInfeasible => "almost dual infeasible",
        SolverStatus::MaxIterations => "iteration limit",
        SolverStatus::MaxTime => "time limit",
        SolverStatus::NumericalError => "numerical error",
        SolverStatus::InsufficientProgress => "insufficient progress",
        SolverStatus::CallbackTerminated => "terminated",
    }
}

/// A compressed-column matrix from a dense entry function (zeros dropped).
fn csc(rows: usize, cols: usize, entry: impl Fn(usize, usize) -> Real) -> CscMatrix<Real> {
    let mut colptr = Vec::with_capacity(cols + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for c in 0..cols {
        for r in 0..rows {
            let v = entry(r, c);
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}
