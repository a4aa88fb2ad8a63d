//! First-order NF controller for a kinematic plant `ẋ = u` (§4).
//!
//! ```text
//! u = −g M(x) ∇φ(x),   ∇φ = Dcᵀ ∇φ̃          M positive (semi)definite
//! M = I                 gradient flow in task space
//! M = (Dcᵀ Dc)⁻¹        u = −g Dc⁻¹ ∇φ̃: the image follows ẏ = −g ∇φ̃(y)
//! ```
//!
//! `dφ/dt = −g ∇φᵀ M ∇φ ≤ 0` for every positive definite M, so φ never rises
//! and the point never reaches the level set φ = 1, the FOV boundary. A speed
//! limit scales `u` by a positive factor, which keeps this.
//!
//! **Barrier rescaling.** Near the boundary the chain NF is flat
//! (`φ̃ ≈ 1 − β/(kγᵏ)`, within 1e-8 of 1 on parts of the 3-D prism) and the
//! plain law crawls. With `barrier`, the law descends `−ln(1 − φ)` instead:
//!
//! ```text
//! u = −g M ∇φ / (1 − φ)
//! ```
//!
//! a positive rescaling of the same field — the same paths, φ still never
//! rises — that equals the plain law at the goal (φ = 0) and is faster
//! everywhere else; pair it with a speed limit.
//!
//! **Rate floor** ([`FirstOrder::with_rate_floor`]). The same field, scaled
//! up where it would close the image error more slowly than a rate λ:
//!
//! ```text
//! e = y − y*,   p = eᵀ Dc M ∇φ   (= eᵀ∇φ̃ with the image metric)
//! u = −s M ∇φ,   s = max(s₀, λ‖e‖²/p) where p > 0, else s₀
//! ```
//!
//! with `s₀` the plain (`g`) or barrier (`g/(1 − φ)`) scale. What is proven:
//!
//! - *Invariance is kept*: s > 0 everywhere, so `dφ/dt = −s ∇φᵀM∇φ ≤ 0`
//!   and every sublevel set of φ (the safe set among them) stays invariant,
//!   as for the plain law; the direction, hence the path, is the NF's.
//! - *The error closes at least at rate λ*: wherever p > 0,
//!   `d‖e‖²/dt = 2eᵀDc u = −2sp ≤ −2λ‖e‖²`. So along any path on which
//!   p > 0, `‖e(t)‖ ≤ ‖e(0)‖ e^{−λt}` — and the classical law with the exact
//!   current Jacobian has `‖e(t)‖ = ‖e(0)‖ e^{−λt}` exactly: at the same
//!   λ, the NF reaches any image tolerance no later than the classical law
//!   from the same start (continuous time, no speed limit).
//! - *p > 0 off the goal for the affine-factor chain NF (m = N + 1 slacks)
//!   and the affine prism NF (m = 5) with the image metric*: there
//!   `∇φ̃ = c (2βe − γ∇β/k)` with c > 0, γ = ‖e‖²,
//!   β = Π sᵢ the m affine slacks, and `eᵀ∇β = β Σ aᵢᵀe/sᵢ =
//!   β Σ (1 − sᵢ(y*)/sᵢ(y))`, each term < 1 since sᵢ(y*) > 0; so
//!   `eᵀ∇φ̃ = cγβ (2 − Σ(1 − sᵢ*/sᵢ)/k) > cγβ (2 − m/k) ≥ 0` for the
//!   admitted k ≥ m/2. For other NFs and metrics the floor acts where p > 0
//!   only (checked at every step).
//! - *The local rate at the goal is unchanged* when λ is at most the plain
//!   law's slowest local rate `g λ_min(H)`, `H = ∇²φ̃(y*)` (image metric):
//!   there `p = eᵀ∇φ̃ = eᵀHe + O(‖e‖³) ≥ λ_min(H)‖e‖² (1 + O(‖e‖))`, so
//!   `λ‖e‖²/p ≤ g (1 + O(‖e‖))`, `s = g (1 + O(‖e‖))`, `u = −g M∇φ + O(‖e‖²)`:
//!   the linearisation is the plain law's.
//!
//! A speed limit or the sampled-data shield scale the command down after
//! the floor: invariance still holds, the rate is then evidence only.
//!
//! **Straight image path** ([`Metric::Straight`]). With `e = y − y*` and
//! `p = eᵀ∇φ̃(y)`, the metric
//!
//! ```text
//! M = Dc⁻¹ P Dc⁻ᵀ,   P = e eᵀ / p          where p > 0
//! u = −s M ∇φ = −s Dc⁻¹ P ∇φ̃ = −s Dc⁻¹ e,   ẏ = Dc u = −s e
//! ```
//!
//! (s the law's positive scale: gain, barrier, time scaling) makes the image
//! run straight to the goal image, the path of classical IBVS with the exact
//! current Jacobian. Where `p ≤ 0` (not off the goal for the NFs below) the
//! command is the image metric's, `u = −s Dc⁻¹∇φ̃`. What is proven:
//!
//! - *φ never rises, for every NF*: where p > 0, `dφ/dt = ∇φ̃ᵀẏ = −s p < 0`;
//!   elsewhere `dφ/dt = −s ‖∇φ̃‖² ≤ 0`. So every sublevel set of φ, the safe
//!   set among them, stays invariant: the point never reaches the FOV
//!   boundary φ = 1. φ is the certificate; the NF's landscape no longer sets
//!   the path.
//! - *p > 0 off the goal for every chain and prism NF the constructors
//!   admit*: the argument of the rate floor above,
//!   `eᵀ∇φ̃ = cγβ (2 − Σ(1 − fⱼ*/fⱼ)/k) > cγβ (2 − m/k)`, needs only that β
//!   is a product of m positive affine factors fⱼ of y and k ≥ m/2. The
//!   affine form has one factor a facet (`g = s`: m = N + 1 for the chain,
//!   5 for the prism, k ≥ m/2 required); the paper form has two
//!   (`g = s (s + 2ρ)`, both positive inside: m = 2(N + 1) and 10), and its
//!   constructors require k > N + 3/2 and k ≥ 5, both ≥ m/2. There the law is
//!   `ẏ = −s e` everywhere, so `d‖e‖²/dt = −2s‖e‖² < 0`: the image error
//!   falls monotonically along the segment to the goal from **every** start
//!   in the safe set — no saddles, no measure-zero exceptions — and without
//!   a speed limit (s ≥ g) at least as `e^{−gt}`. The straight segment from y to y* stays in the safe image
//!   set because that set, an intersection of the half-spaces `sᵢ > 0`, is
//!   convex; φ's descent says the same without convexity.
//! - *The local rate at the goal is g in every direction*: near y*, p > 0
//!   and `ẏ = −g e (1 + O(‖e‖))` (the barrier and time scaling are
//!   `1 + O(‖e‖)`), so `δẋ = −g δx`: the classical law's linearisation at
//!   λ = g.
//! - *No later than classical IBVS*: the classical law `u = −λ Dc⁻¹ e` at
//!   λ = g follows the same image segment, hence the same task path, at
//!   speed `min(v_max, g‖Dc⁻¹e‖)`; this law's speed at each point of that
//!   path is `min(v_max, s‖Dc⁻¹e‖)` with `s ≥ g`. Parametrised by arc length
//!   σ, the time to reach σ is `∫dσ/speed`, so this law reaches every point
//!   of the path, the goal tolerance among them, no later (continuous time,
//!   exact camera, the same speed limit).
//!
//! For those NFs the field is `u = −s Dc⁻¹ e` on the whole safe set (at the
//! goal both branches give 0), locally Lipschitz (s as in
//! [`FirstOrder::with_shaping`]), so solutions exist and are unique. For
//! other NFs the field can jump where p changes sign; each branch descends
//! φ, and so does any convex combination of them on the switching surface
//! (there p = 0), so φ still never rises. A sampled camera's shield scales
//! the command down like any other: invariance is then the shield's (it
//! checks every held command exactly), the time gain evidence only.
//!
//! `M` here is positive semidefinite (rank one), not definite, and depends
//! on ∇φ̃; the argument above does not need more. `goal_image` must be the
//! NF's goal image y*: another point y′ of the safe set would become the
//! target wherever `(y − y′)ᵀ∇φ̃ > 0` — φ still never rises, so the point
//! stays in view, but it may stop at y′, away from the goal.

use crate::camera_map::CameraMap;
use crate::control::saturate;
use crate::error::{self, Error};
use crate::math::{all_finite_values, determinant, solve, MatN, Real, VecN};
use crate::nav::{NavigationFunction, Pullback, PulledBack};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The metric `M(x)` of the first-order law (N = 2 planar, 3 stereo).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Metric<const N: usize = 2> {
    /// `M = I`: task-space gradient flow.
    Identity,
    /// `M = (Dcᵀ Dc)⁻¹`: the image follows the image-space gradient flow.
    Image,
    /// A constant symmetric positive definite matrix.
    Matrix(MatN<N>),
    /// `M = Dc⁻¹ (e eᵀ/eᵀ∇φ̃) Dc⁻ᵀ` (positive semidefinite), `e = y − y*`:
    /// the image runs straight to the goal image, `ẏ = −s e` (s the gain
    /// times the barrier and time-scaling factors), with φ as certificate
    /// (module docs: *Straight image path*); the image metric's command where
    /// `eᵀ∇φ̃ ≤ 0`.
    Straight {
        /// The goal image y*: the minimum of the image NF φ̃
        /// ([`NavigationFunction::goal`]); another point becomes the target
        /// (module docs).
        goal_image: VecN<N>,
    },
}

/// `u = −g M(x) ∇φ(x)`, with an optional speed limit.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{ChainNf, FirstOrder, Fov, Metric, Pullback, Rig, Vec2};
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// let nf = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
/// let phi = Pullback::new(rig, nf)?;
/// let x = Vec2::new(0.3, 3.0);
/// let image_law = FirstOrder::new(2.0, Metric::Image, None)?;
/// let u = image_law.command(&phi, x)?;
/// let at = phi.evaluate(x)?;
/// assert_relative_eq!(at.dc * u, -2.0 * at.grad_image, epsilon = 1e-12);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrder<const N: usize = 2> {
    gain: Real,
    metric: Metric<N>,
    speed_limit: Option<Real>,
    barrier: bool,
    rate_floor: Option<RateFloor<N>>,
    shaping: Real,
}

/// The rate floor of [`FirstOrder::with_rate_floor`]: the rate λ \[1/s\] and
/// the goal image y*.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateFloor<const N: usize = 2> {
    /// λ \[1/s\].
    pub rate: Real,
    /// The goal image y*.
    pub goal_image: VecN<N>,
}

impl<const N: usize> FirstOrder<N> {
    /// The law with gain `g > 0` [1/s in image units], a metric and an
    /// optional speed limit \[m/s\].
    ///
    /// # Errors
    /// [`Error::NotPositive`] for a gain or limit ≤ 0,
    /// [`Error::NotPositiveDefinite`] for a metric matrix that is not SPD.
    pub fn new(gain: Real, metric: Metric<N>, speed_limit: Option<Real>) -> Result<Self, Error> {
        error::positive("gain", gain)?;
        if let Some(l) = speed_limit {
            error::positive("speed limit", l)?;
        }
        match metric {
            Metric::Matrix(m) => super::symmetric_positive_definite("metric", &m)?,
            Metric::Straight { goal_image } => {
                error::each_finite("straight metric goal image", goal_image.iter())?
            }
            Metric::Identity | Metric::Image => {}
        }
        Ok(Self {
            gain,
            metric,
            speed_limit,
            barrier: false,
            rate_floor: None,
            shaping: 0.0,
        })
    }

    /// The gain g.
    pub fn gain(&self) -> Real {
        self.gain
    }

    /// The metric.
    pub fn metric(&self) -> Metric<N> {
        self.metric
    }

    /// The speed limit.
    pub fn speed_limit(&self) -> Option<Real> {
        self.speed_limit
    }

    /// The same law with the barrier rescaling `1/(1 − φ)` on or off.
    pub fn with_barrier(self, barrier: bool) -> Self {
        Self { barrier, ..self }
    }

    /// Whether the barrier rescaling is on.
    pub fn barrier(&self) -> bool {
        self.barrier
    }

    /// The same law with the rate floor λ towards the goal image `y*`
    /// (module docs: the image error then closes at least as `e^{−λt}`
    /// wherever `eᵀDcM∇φ > 0`).
    ///
    /// # Errors
    /// [`Error::NotPositive`] for λ ≤ 0, [`Error::NonFinite`] for a
    /// non-finite goal image.
    pub fn with_rate_floor(self, rate: Real, goal_image: VecN<N>) -> Result<Self, Error> {
        error::positive("rate floor", rate)?;
        error::each_finite("rate floor goal image", goal_image.iter())?;
        Ok(Self {
            rate_floor: Some(RateFloor { rate, goal_image }),
            ..self
        })
    }

    /// The rate floor, if any.
    pub fn rate_floor(&self) -> Option<RateFloor<N>> {
        self.rate_floor
    }

    /// The same law without a rate floor.
    pub fn without_rate_floor(self) -> Self {
        Self {
            rate_floor: None,
            ..self
        }
    }

    shaping_methods! {
        /// The same law with the time scaling `s(φ) = 1 + c√φ`, `c ≥ 0` (0,
        /// the default, is the unscaled law):
        ///
        /// ```text
        /// u = −s(φ) g M ∇φ            (× 1/(1 − φ) with the barrier; the rate floor after)
        /// ```
        ///
        /// the first-order analogue of [`crate::SecondOrder::with_shaping`]: near
        /// the goal φ ≈ ½δxᵀ∇²φ δx, so √φ grows like the distance to the goal
        /// and the command like its square, while the factor is 1 at the goal.
        /// Measured on `sampled-case1` (docs/compare.md): the sampled loop
        /// spends most of a run in the last factor of 30 of the image error,
        /// at the local rate; the scaling shortens exactly that part.
        ///
        /// # What is proven
        /// - *The paths are the unscaled law's*: `s ≥ 1 > 0`, so the field is a
        ///   positive multiple of the unscaled one at every point; an orbit of
        ///   `ẋ = s(x) f(x)` is an orbit of `ẋ = f(x)` run with the clock
        ///   `dτ = s dt`, the same curve, traversed faster (s ≥ 1: no later at
        ///   any point of it).
        /// - *Invariance is kept*: `dφ/dt = −s g ∇φᵀM∇φ ≤ 0` (times the
        ///   barrier's positive factor), so every sublevel set of φ, the safe
        ///   set among them, stays invariant, and φ never reaches 1.
        /// - *The local rate at the goal is unchanged*: `s − 1 = c√φ = O(‖δx‖)`
        ///   (φ is C² with a minimum 0 at the goal) and `∇φ = O(‖δx‖)`, so
        ///   `u = −g M∇φ + O(‖δx‖²)`: the same linearisation, the same slowest
        ///   local rate, so every law `compare` tunes to it is unchanged; the
        ///   rate floor's argument (module docs) holds as before, with the
        ///   larger scale `s₀ s(φ)`.
        /// - *Solutions exist and are unique*: where φ > 0, √φ is as smooth as
        ///   φ; φ = 0 only at the goal, where on a ball B inside the domain
        ///   `‖∇φ‖² ≤ 2φ L` (L = sup over B of ‖∇²φ‖, φ ≥ 0 and C²) gives
        ///   `‖∇√φ‖ = ‖∇φ‖/(2√φ) ≤ (L/2)^{1/2}`: √φ is Lipschitz there, so
        ///   the field stays locally Lipschitz.
        ///
        /// A speed limit or the sampled-data shield scale the command down
        /// afterwards, as for the unscaled law: invariance still holds (the
        /// shield checks every held command exactly), the time gain is then
        /// evidence only.
        ;
        /// The time scaling's c (0: none).
    }

    /// The time scaling `s(φ) = 1 + c√φ` of [`FirstOrder::with_shaping`]
    /// (1 for c = 0; φ < 0, a rounding below the goal, counts as 0).
    pub fn time_scale(&self, phi: Real) -> Real {
        1.0 + self.shaping * phi.max(0.0).sqrt()
    }

    /// The command from quantities already evaluated at the point.
    ///
    /// # Errors
    /// [`Error::Singular`] for the image and straight metrics where `Dc` is
    /// singular.
    #[inline(always)]
    pub fn command_from(&self, at: &PulledBack<N>) -> Result<VecN<N>, Error> {
        let direction = match self.metric {
            Metric::Identity => at.grad_task,
            Metric::Matrix(m) => m * at.grad_task,
            Metric::Image => image_direction(at, at.grad_image)?,
            Metric::Straight { goal_image } => {
                let e = at.y - goal_image;
                let p = e.dot(&at.grad_image);
                if p.is_nan() {
                    return Err(Error::NonFinite {
                        name: "(y − y*)ᵀ∇φ̃ of the straight metric",
                        value: p,
                    });
                }
                // p = eᵀ∇φ̃ > 0: P∇φ̃ = e; otherwise the image metric's ∇φ̃.
                let toward = if p > 0.0 { e } else { at.grad_image };
                image_direction(at, toward)?
            }
        };
        let scale = if self.barrier {
            let gap = 1.0 - at.phi;
            if gap <= 0.0 {
                return Err(Error::OutsideDomain {
                    constraint: 0,
                    slack: gap,
                });
            }
            self.gain / gap
        } else {
            self.gain
        };
        // The time scaling only when on: with c = 0 it is exactly 1, and the
        // square root would sit on the step's dependency chain.
        let scale = if self.shaping > 0.0 {
            scale * self.time_scale(at.phi)
        } else {
            scale
        };
        let scale = match self.rate_floor {
            Some(f) => {
                let e = at.y - f.goal_image;
                let p = e.dot(&(at.dc * direction));
                let floor = f.rate * e.norm_squared() / p;
                if p > 0.0 && floor.is_finite() {
                    scale.max(floor)
                } else {
                    scale
                }
            }
            None => scale,
        };
        let u = saturate::norm(-direction * scale, self.speed_limit);
        if all_finite_values(u.iter().copied()) {
            Ok(u)
        } else {
            Err(Error::NotRepresentable {
                what: "the velocity command",
            })
        }
    }
}

/// `Dc⁻¹ v`: the task velocity that moves the image along `v`.
#[inline(always)]
fn image_direction<const N: usize>(at: &PulledBack<N>, v: VecN<N>) -> Result<VecN<N>, Error> {
    solve(&at.dc, v).ok_or(Error::Singular {
        det: determinant(&at.dc),
    })
}

impl<const N: usize> FirstOrder<N> {
    /// `u = −g M(x) ∇φ(x)` at the world point `x`.
    ///
    /// # Errors
    /// As [`Pullback::evaluate`] and [`FirstOrder::command_from`].
    #[inline(always)]
    pub fn command<F: NavigationFunction<N>, C: CameraMap<N>>(
        &self,
        phi: &Pullback<F, C, N>,
        point_in_world: VecN<N>,
    ) -> Result<VecN<N>, Error> {
        self.command_from(&phi.evaluate(point_in_world)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::min_symmetric_eigenvalue;
    use crate::{ChainNf, Form, Fov, Rig, Vec2};

    /// Case 1's affine chain NF (k = 1.5) on its rig, and its goal image.
    fn affine_case1() -> (Pullback<ChainNf<2>>, Vec2) {
        let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
        let goal = Vec2::new(-0.1, 0.15);
        let nf = ChainNf::<2>::with_form(-0.5, 0.5, &[0.0, 0.1, 0.0], 1.5, goal, Form::Affine).unwrap();
        (Pullback::new(rig, nf).unwrap(), goal)
    }

    /// Calls `f(x, record, u_a, u_b)` at the n × n grid of world points over
    /// [−4, 4] × [0.5, 9.9] m where φ is defined and both laws give a command.
    fn on_grid(
        phi: &Pullback<ChainNf<2>>,
        n: usize,
        a: &FirstOrder,
        b: &FirstOrder,
        mut f: impl FnMut(Vec2, &PulledBack, Vec2, Vec2),
    ) {
        let last = (n - 1) as f64;
        for i in 0..n {
            for j in 0..n {
                let x = Vec2::new(-4.0 + 8.0 * i as f64 / last, 0.5 + 9.4 * j as f64 / last);
                let Ok(at) = phi.evaluate(x) else { continue };
                let (Ok(u0), Ok(u1)) = (a.command_from(&at), b.command_from(&at)) else {
                    continue;
                };
                f(x, &at, u0, u1);
            }
        }
    }

    /// `u1` along `u0` (the same path) and at least as fast.
    fn assert_same_direction_not_slower(x: Vec2, u0: Vec2, u1: Vec2) {
        let cross = u0[0] * u1[1] - u0[1] * u1[0];
        assert!(cross.abs() <= 1e-9 * u0.norm() * u1.norm(), "{x:?}");
        assert!(u1.dot(&u0) >= u0.norm_squared() * (1.0 - 1e-12), "{x:?}");
    }

    /// The rate floor on the affine chain NF with the image metric: the
    /// command is a positive multiple of the plain law's (same path), the
    /// image error closes at least at the floor's rate, and the law is the
    /// plain one near the goal.
    #[test]
    fn rate_floor_keeps_the_direction_and_closes_the_error_at_its_rate() {
        let (phi, goal) = affine_case1();
        let g = 1.0;
        let plain = FirstOrder::new(g, Metric::Image, None)
            .unwrap()
            .with_barrier(true);
        let h = phi.image_nf().hessian(&goal).unwrap();
        let rate = g * min_symmetric_eigenvalue(&h);
        let floored = plain.with_rate_floor(rate, goal).unwrap();
        let mut n_raised = 0;
        on_grid(&phi, 40, &plain, &floored, |x, at, u0, u1| {
            assert_same_direction_not_slower(x, u0, u1);
            n_raised += usize::from(u1.norm() > u0.norm() * (1.0 + 1e-9));
            // d‖e‖²/dt / 2 = eᵀ Dc u ≤ −λ ‖e‖².
            let e = at.y - goal;
            assert!(
                e.dot(&(at.dc * u1)) <= -rate * e.norm_squared() * (1.0 - 1e-9),
                "{x:?}"
            );
        });
        assert!(n_raised > 0, "the floor never acted");
        // Near the goal the floor does not act beyond first order.
        for d in [Vec2::new(1e-4, 0.0), Vec2::new(0.0, 1e-4), Vec2::new(7e-5, -7e-5)] {
            let at = phi.evaluate(phi.goal_point() + d).unwrap();
            let (u0, u1) = (
                plain.command_from(&at).unwrap(),
                floored.command_from(&at).unwrap(),
            );
            assert!((u1 - u0).norm() <= 1e-3 * u0.norm(), "{d:?}");
        }
        assert!(plain.with_rate_floor(0.0, goal).is_err());
    }

    /// The time scaling of [`FirstOrder::with_shaping`]: at every point the
    /// command is the unscaled law's times `1 + c√φ` exactly (same
    /// direction, never slower, φ still decreasing), it is the unscaled law
    /// to first order at the goal (same local rate), and a bad c is refused.
    #[test]
    fn time_scaling_is_a_positive_rescaling_equal_to_the_plain_law_at_the_goal() {
        let (phi, goal) = affine_case1();
        let h = phi.image_nf().hessian(&goal).unwrap();
        let rate = min_symmetric_eigenvalue(&h);
        let c = 10.0;
        for floor in [false, true] {
            let plain = FirstOrder::new(1.0, Metric::Image, None)
                .unwrap()
                .with_barrier(true);
            let plain = if floor {
                plain.with_rate_floor(rate, goal).unwrap()
            } else {
                plain
            };
            let scaled = plain.with_shaping(c).unwrap();
            assert_eq!(scaled.shaping().to_bits(), c.to_bits());
            let mut n_checked = 0;
            on_grid(&phi, 30, &plain, &scaled, |x, at, u0, u1| {
                let s = 1.0 + c * at.phi.max(0.0).sqrt();
                assert_eq!(scaled.time_scale(at.phi).to_bits(), s.to_bits());
                if floor {
                    // The floor acts after the scaling: the scaled law is
                    // the larger of s·(barrier scale) and the floor, still
                    // along the same direction and never slower.
                    assert_same_direction_not_slower(x, u0, u1);
                    assert!(u1.norm() <= s * u0.norm() * (1.0 + 1e-12), "{x:?}");
                } else {
                    assert!((u1 - u0 * s).norm() <= 1e-12 * u1.norm(), "{x:?}");
                }
                // φ still decreases along the scaled command.
                assert!(at.grad_task.dot(&u1) <= 0.0, "{x:?}");
                n_checked += 1;
            });
            assert!(n_checked > 100, "only {n_checked} points");
            // At the goal the factor is 1 to first order: the difference of
            // the commands is o(‖u‖), shrinking with the distance.
            let mut last = f64::INFINITY;
            for r in [1e-2, 1e-3, 1e-4] {
                let at = phi
                    .evaluate(phi.goal_point() + Vec2::new(0.7 * r, -0.7 * r))
                    .unwrap();
                let (u0, u1) = (
                    plain.command_from(&at).unwrap(),
                    scaled.command_from(&at).unwrap(),
                );
                let rel = (u1 - u0).norm() / u0.norm();
                assert!(rel < last, "{r}: {rel} ≥ {last}");
                last = rel;
            }
            assert!(last < 1e-2, "{last}");
        }
        let law = FirstOrder::<2>::new(1.0, Metric::Image, None).unwrap();
        assert_eq!(law.time_scale(0.5).to_bits(), 1.0f64.to_bits());
        for bad in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(law.with_shaping(bad).is_err(), "{bad}");
        }
    }

    /// The straight metric on Case 1's affine chain NF (k = 3/2 = m/2): on a
    /// grid of the safe set the image moves exactly along `−g e` and φ
    /// falls; with a goal image that is not the NF's minimum, `eᵀ∇φ̃ ≤ 0`
    /// somewhere, and there the command is the image metric's, which still
    /// descends φ.
    #[test]
    fn the_straight_metric_moves_the_image_along_the_error_or_falls_back_to_the_image_gradient() {
        let (phi, goal) = affine_case1();
        let g = 2.0;
        let straight = FirstOrder::new(g, Metric::Straight { goal_image: goal }, None).unwrap();
        let image = FirstOrder::new(g, Metric::Image, None).unwrap();
        let mut n = 0;
        on_grid(&phi, 40, &image, &straight, |x, at, _, u| {
            let e = at.y - goal;
            assert!(
                (at.dc * u + e * g).norm() <= 1e-9 * g * e.norm().max(1e-300),
                "{x:?}"
            );
            assert!(at.grad_task.dot(&u) < 0.0 || e.norm() == 0.0, "{x:?}");
            n += 1;
        });
        assert!(n > 300, "{n}");
        // A goal image off the NF's minimum: the fallback branch.
        // y* + (0.1, 0.1) is inside Case 1's set (the collar y2 − y1 ≥ 0.1 holds).
        let off = goal + Vec2::new(0.1, 0.1);
        assert!(
            phi.image_nf().value(&off).is_ok_and(|v| v < 1.0),
            "{off:?} not inside"
        );
        let wrong = FirstOrder::new(g, Metric::Straight { goal_image: off }, None).unwrap();
        let (mut fell_back, mut straight_on) = (0, 0);
        on_grid(&phi, 40, &image, &wrong, |x, at, u_image, u| {
            if (at.y - off).dot(&at.grad_image) > 0.0 {
                assert!(
                    (at.dc * u + (at.y - off) * g).norm() <= 1e-9 * g * (at.y - off).norm(),
                    "{x:?}"
                );
                straight_on += 1;
            } else {
                assert_eq!(u, u_image, "{x:?}");
                fell_back += 1;
            }
            assert!(at.grad_task.dot(&u) <= 0.0, "φ rises at {x:?}");
        });
        assert!(fell_back > 0 && straight_on > 0, "{fell_back} {straight_on}");
        // A non-finite image is refused, not sent down the fallback branch.
        let mut at = phi.evaluate(phi.goal_point() + Vec2::new(0.2, 0.3)).unwrap();
        at.y[0] = f64::NAN;
        assert!(matches!(straight.command_from(&at), Err(Error::NonFinite { .. })));
    }
}
