//! Local tuning at the goal: the linearisation of each law there, critical
//! damping, and gains that give two laws the same slowest local rate — for
//! every rig dimension N (planar rigs N = 2, the stereo pair N = 3).
//!
//! ```text
//! NF, first order     δẋ = −g M H δx            rates: eig(g M H), H = ∇²φ(x*)
//!                     (image metric: M H = Dc⁻¹ ∇²φ̃ Dc, rates eig(g ∇²φ̃(y*)))
//!                     (straight metric: δẋ = −g δx, rate g)
//! classical velocity  δẋ = −λ δx                 rate λ
//! NF, second order    M q̈ + B q̇ + α H_q δq = 0    H_q = J_fkᵀ H J_fk
//! classical PD        M q̈ + B q̇ + λ δq = 0
//! classical CT        q̈ = k_v (−λ δq − q̇)        critical at k_v = 4λ, rate 2λ
//! critical damping    B = 2 M^{1/2} (M^{−1/2} K M^{−1/2})^{1/2} M^{1/2}
//! ```

use fovservo::{CameraMap, Mat2, MatN, Metric, NavigationFunction, Pullback, VecN};

use crate::plant::PlantModel;

/// Why a law cannot be tuned at the goal.
#[derive(Debug, Clone, PartialEq)]
pub enum TuningError {
    /// The plant cannot put the feature point on the goal point.
    Unreachable,
    /// The NF or the camera map is not defined at the goal (the core's
    /// error says which).
    AtGoal(fovservo::Error),
    /// The camera map's Jacobian Dc is singular at the goal.
    SingularDc,
    /// The plant's mass matrix is singular at the goal.
    SingularMass,
}

impl std::fmt::Display for TuningError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TuningError::Unreachable => f.write_str("the plant cannot reach the goal point"),
            TuningError::AtGoal(e) => write!(f, "{e}"),
            TuningError::SingularDc => f.write_str("Dc is singular at the goal"),
            TuningError::SingularMass => f.write_str("singular mass matrix"),
        }
    }
}

impl std::error::Error for TuningError {}

impl From<fovservo::Error> for TuningError {
    fn from(e: fovservo::Error) -> Self {
        TuningError::AtGoal(e)
    }
}

impl From<fovservo::Unseen> for TuningError {
    fn from(e: fovservo::Unseen) -> Self {
        TuningError::AtGoal(e.into())
    }
}

impl From<TuningError> for String {
    fn from(e: TuningError) -> Self {
        e.to_string()
    }
}

/// The symmetric matrices of the rig dimensions, with nalgebra's symmetric
/// eigendecomposition of their fixed size.
pub trait Symmetric: Copy {
    /// The symmetric square root of a symmetric positive semi-definite
    /// matrix (negative eigenvalues, round-off, clamped to 0).
    fn sqrt_psd(&self) -> Self;
    /// The smallest and the largest eigenvalue.
    fn eigen_range(&self) -> (f64, f64);
}

macro_rules! symmetric {
    ($($m:ty),*) => {$(
        impl Symmetric for $m {
            fn sqrt_psd(&self) -> Self {
                let e = self.symmetric_eigen();
                let d = <$m>::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()));
                e.eigenvectors * d * e.eigenvectors.transpose()
            }
            fn eigen_range(&self) -> (f64, f64) {
                let e = self.symmetric_eigen().eigenvalues;
                (e.min(), e.max())
            }
        }
    )*};
}
symmetric!(Mat2, fovservo::stereo::Mat3);

/// The symmetric square root of a symmetric positive semi-definite matrix.
pub fn sqrtm<const N: usize>(m: MatN<N>) -> MatN<N>
where
    MatN<N>: Symmetric,
{
    m.sqrt_psd()
}

/// Critical damping of `M q̈ + B q̇ + K q = 0`: every mode has ζ = 1.
pub fn critical_damping<const N: usize>(stiffness: MatN<N>, mass: MatN<N>) -> Option<MatN<N>>
where
    MatN<N>: Symmetric,
{
    let m_half = sqrtm(mass);
    let m_half_inv = m_half.try_inverse()?;
    Some(m_half * sqrtm(m_half_inv * stiffness * m_half_inv) * m_half * 2.0)
}

/// The goal configuration, `H_q = J_fkᵀ ∇²φ(x*) J_fk` and `M(q*)`.
///
/// # Errors
/// [`TuningError::Unreachable`], or the NF's Hessian undefined at the goal.
pub fn at_goal<F, C, P, const N: usize>(
    phi: &Pullback<F, C, N>,
    plant: &P,
) -> Result<(VecN<N>, MatN<N>, MatN<N>), TuningError>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    P: PlantModel<N>,
{
    let goal = phi.goal_point();
    let q = plant.configuration(goal).ok_or(TuningError::Unreachable)?;
    let j = plant.feature_jacobian(q);
    let h = phi.hessian(goal)?;
    Ok((q, j.transpose() * h * j, plant.mass_matrix(q)))
}

/// The slowest local rate \[1/s\] of the NF first-order law `u = −g M ∇φ`.
///
/// # Errors
/// The NF's Hessian or the camera map's Jacobian undefined at the goal, or
/// [`TuningError::SingularDc`] (image metric).
pub fn nf_first_order_rate<F, C, const N: usize>(
    phi: &Pullback<F, C, N>,
    gain: f64,
    metric: Metric<N>,
) -> Result<f64, TuningError>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    MatN<N>: Symmetric,
{
    let goal = phi.goal_point();
    let m = match metric {
        // The straight image path: δẋ = −g δx (fovservo::FirstOrder).
        Metric::Straight { .. } => return Ok(gain),
        Metric::Identity => MatN::<N>::identity(),
        Metric::Matrix(m) => m,
        Metric::Image => {
            let dc = phi.rig().jacobian(goal)?;
            (dc.transpose() * dc)
                .try_inverse()
                .ok_or(TuningError::SingularDc)?
        }
    };
    let h = phi.hessian(goal)?;
    // eig(M H) are real and positive (similar to M^{1/2} H M^{1/2}).
    let s = sqrtm(m);
    Ok((s * h * s).eigen_range().0 * gain)
}

/// The slowest natural frequency \[rad/s\] of `M q̈ + α H_q δq = 0`.
///
/// # Errors
/// As [`at_goal`], or [`TuningError::SingularMass`].
pub fn nf_second_order_frequency<F, C, P, const N: usize>(
    phi: &Pullback<F, C, N>,
    plant: &P,
    alpha: f64,
) -> Result<f64, TuningError>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    P: PlantModel<N>,
    MatN<N>: Symmetric,
{
    let (_, h, m) = at_goal(phi, plant)?;
    let mi = sqrtm(m).try_inverse().ok_or(TuningError::SingularMass)?;
    Ok((mi * h * mi * alpha).eigen_range().0.max(0.0).sqrt())
}
