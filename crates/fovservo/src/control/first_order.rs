//! First-order NF controller for a kinematic plant `ẋ = u` (§4).
//!
//! ```text
//! u = −g M(x) ∇φ(x),   ∇φ = Dcᵀ ∇φ̃          M positive definite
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

use crate::camera_map::CameraMap;
use crate::control::saturate;
use crate::error::{self, Error};
use crate::math::{determinant, min_symmetric_eigenvalue, solve, MatN, Real, VecN};
use crate::nav::{NavigationFunction, Pullback, PulledBack};

/// The metric `M(x)` of the first-order law (N = 2 planar, 3 stereo).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Metric<const N: usize = 2> {
    /// `M = I`: task-space gradient flow.
    Identity,
    /// `M = (Dcᵀ Dc)⁻¹`: the image follows the image-space gradient flow.
    Image,
    /// A constant symmetric positive definite matrix.
    Matrix(MatN<N>),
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
        if let Metric::Matrix(m) = metric {
            for &v in m.iter() {
                error::finite("metric", v)?;
            }
            let asymmetry = (m - m.transpose()).amax();
            if asymmetry > 1e-12 * m.norm() {
                return Err(Error::NotSymmetric {
                    name: "metric",
                    asymmetry,
                });
            }
            let e = min_symmetric_eigenvalue(&m);
            if e <= 0.0 {
                return Err(Error::NotPositiveDefinite {
                    name: "metric",
                    value: e,
                });
            }
        }
        Ok(Self {
            gain,
            metric,
            speed_limit,
            barrier: false,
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

    /// The command from quantities already evaluated at the point.
    ///
    /// # Errors
    /// [`Error::Singular`] for the image metric where `Dc` is singular.
    pub fn command_from(&self, at: &PulledBack<N>) -> Result<VecN<N>, Error> {
        let direction = match self.metric {
            Metric::Identity => at.grad_task,
            Metric::Matrix(m) => m * at.grad_task,
            Metric::Image => solve(&at.dc, at.grad_image).ok_or(Error::Singular {
                det: determinant(&at.dc),
            })?,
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
        let u = saturate::norm(-direction * scale, self.speed_limit);
        if u.iter().all(|v| v.is_finite()) {
            Ok(u)
        } else {
            Err(Error::NotRepresentable {
                what: "the velocity command",
            })
        }
    }
}

impl<const N: usize> FirstOrder<N> {
    /// `u = −g M(x) ∇φ(x)` at the world point `x`.
    ///
    /// # Errors
    /// As [`Pullback::evaluate`] and [`FirstOrder::command_from`].
    #[inline]
    pub fn command<F: NavigationFunction<N>, C: CameraMap<N>>(
        &self,
        phi: &Pullback<F, C, N>,
        point_in_world: VecN<N>,
    ) -> Result<VecN<N>, Error> {
        self.command_from(&phi.evaluate(point_in_world)?)
    }
}
