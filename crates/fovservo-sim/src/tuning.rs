//! Local tuning at the goal: the linearisation of each law there, critical
//! damping, and gains that give two laws the same slowest local rate.
//!
//! ```text
//! NF, first order     δẋ = −g M H δx            rates: eig(g M H), H = ∇²φ(x*)
//!                     (image metric: M H = Dc⁻¹ ∇²φ̃ Dc, rates eig(g ∇²φ̃(y*)))
//! classical velocity  δẋ = −λ δx                 rate λ
//! NF, second order    M q̈ + B q̇ + α H_q δq = 0    H_q = J_fkᵀ H J_fk
//! classical PD        M q̈ + B q̇ + λ δq = 0
//! classical CT        q̈ = k_v (−λ δq − q̇)        critical at k_v = 4λ, rate 2λ
//! critical damping    B = 2 M^{1/2} (M^{−1/2} K M^{−1/2})^{1/2} M^{1/2}
//! ```

use fovservo::{Mat2, Metric, NavigationFunction, Pullback, Vec2};

use crate::plant::Plant;

/// The symmetric square root of a symmetric positive semi-definite matrix.
pub fn sqrtm(m: Mat2) -> Mat2 {
    let e = m.symmetric_eigen();
    let d = Mat2::from_diagonal(&e.eigenvalues.map(|v| v.max(0.0).sqrt()));
    e.eigenvectors * d * e.eigenvectors.transpose()
}

/// Critical damping of `M q̈ + B q̇ + K q = 0`: every mode has ζ = 1.
pub fn critical_damping(stiffness: Mat2, mass: Mat2) -> Option<Mat2> {
    let m_half = sqrtm(mass);
    let m_half_inv = m_half.try_inverse()?;
    Some(m_half * sqrtm(m_half_inv * stiffness * m_half_inv) * m_half * 2.0)
}

/// The goal configuration, `H_q = J_fkᵀ ∇²φ(x*) J_fk` and `M(q*)`.
pub fn at_goal<F: NavigationFunction<2>>(
    phi: &Pullback<F>,
    plant: &Plant,
) -> Result<(Vec2, Mat2, Mat2), String> {
    let goal = phi.goal_point();
    let q = plant
        .configuration(goal)
        .ok_or("the plant cannot reach the goal point")?;
    let j = plant.feature_jacobian(q);
    let h = phi.hessian(goal).map_err(|e| e.to_string())?;
    Ok((q, j.transpose() * h * j, plant.mass_matrix(q)))
}

/// The slowest local rate \[1/s\] of the NF first-order law `u = −g M ∇φ`.
pub fn nf_first_order_rate<F: NavigationFunction<2>>(
    phi: &Pullback<F>,
    gain: f64,
    metric: Metric,
) -> Result<f64, String> {
    let goal = phi.goal_point();
    let h = phi.hessian(goal).map_err(|e| e.to_string())?;
    let m = match metric {
        Metric::Identity => Mat2::identity(),
        Metric::Matrix(m) => m,
        Metric::Image => {
            let dc = phi.rig().jacobian(goal).map_err(|e| e.to_string())?;
            (dc.transpose() * dc)
                .try_inverse()
                .ok_or("Dc is singular at the goal")?
        }
    };
    // eig(M H) are real and positive (similar to M^{1/2} H M^{1/2}).
    let s = sqrtm(m);
    Ok((s * h * s).symmetric_eigen().eigenvalues.min() * gain)
}

/// The slowest natural frequency \[rad/s\] of `M q̈ + α H_q δq = 0`.
pub fn nf_second_order_frequency<F: NavigationFunction<2>>(
    phi: &Pullback<F>,
    plant: &Plant,
    alpha: f64,
) -> Result<f64, String> {
    let (_, h, m) = at_goal(phi, plant)?;
    let mi = sqrtm(m).try_inverse().ok_or("singular mass matrix")?;
    Ok((mi * h * mi * alpha)
        .symmetric_eigen()
        .eigenvalues
        .min()
        .max(0.0)
        .sqrt())
}
