//! The NF controllers against classical IBVS on equal terms: the same plant,
//! starts, camera model and command limits, each classical law tuned to the
//! NF law's slowest local rate at the goal ([`crate::tuning`]).
//!
//! | plant | contenders |
//! |---|---|
//! | kinematic | `nf-first-order`, `classical-velocity` (`u = −λ J⁺ e`, λ = the NF's slowest rate), `cbf-qp` (that law filtered by `ḣ ≥ −γh`, γ = λ), `mpc` (reference rate λ) |
//! | point mass, arm | `nf-second-order`, `classical-pd` (`τ = −λ J⁺ e − B q̇ + g`, critically damped), `classical-ct` (computed torque tracking `−λ J⁺ e`, `k_v = 4λ`), `cbf-qp` (the PD law filtered by the exponential CBF, double pole at −ω), `mpc` (critically damped reference at ω) |
//!
//! The CBF-QP's barrier rate is the same local rate (first order: γ = λ, so
//! a facet's slack decays no faster than the law converges; second order:
//! both poles at the NF's slowest frequency ω), and the MPC's reference is
//! the classical law's image path at the same rate, over
//! [`fovservo::control::mpc::DEFAULT_HORIZON`] steps of the camera period
//! (1/30 s for a continuous camera): near the goal neither filter is active
//! and both are the classical law, with the same local rate as the NF law.

use fovservo::control::mpc::{self, Mpc};
use fovservo::control::{CbfForce, CbfVelocity};
use fovservo::{
    CameraMap, Classical, ClassicalJacobian, FirstOrder, MatN, Metric, NavigationFunction, Pullback,
    SecondOrder, VecN,
};

use crate::closed_loop::Law;
use crate::plant::PlantModel;
use crate::scenario::{Model, Simulation, StereoSimulation};
use crate::tuning::{self, Symmetric, TuningError};

/// One controller of a comparison.
#[derive(Debug, Clone)]
pub struct Contender<const N: usize = 2> {
    /// The law.
    pub law: Law<N>,
    /// How it was tuned, in words and numbers.
    pub tuning: String,
    /// What the servo applies when the law's solve is infeasible or fails
    /// (optimisation-based laws only).
    pub fallback: Option<&'static str>,
}

/// The fallback of an optimisation-based law of a plant's order.
fn fallback(order: u8) -> Option<&'static str> {
    Some(if order == 1 {
        "zero velocity"
    } else {
        "damping and gravity compensation, τ = −B q̇ + g(q)"
    })
}

/// `v` to four significant digits, without trailing zeros (tuning reports).
fn sig(v: f64) -> String {
    if v.abs() < f64::MIN_POSITIVE || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    crate::text::trim_decimals(format!("{v:.digits$}"))
}

/// `, {name} (1 + s√φ)` for an NF law's shaping s > 0; nothing for none.
fn shaping_words(name: &str, s: f64) -> String {
    if s > 0.0 {
        format!(", {name} (1 + {}√φ)", sig(s))
    } else {
        String::new()
    }
}

/// Which Jacobian a classical law uses, in words.
fn jacobian_words(j: ClassicalJacobian) -> &'static str {
    match j {
        ClassicalJacobian::Current => "Jacobian at the current point",
        ClassicalJacobian::Goal => "Jacobian at the goal",
        ClassicalJacobian::Mean => "mean of the current and the goal Jacobian",
        ClassicalJacobian::Transpose => "Jacobian transpose",
    }
}

/// A first-order NF law's metric, in words.
fn metric_words<const N: usize>(m: &Metric<N>) -> &'static str {
    match m {
        Metric::Identity => "task-space gradient (metric I)",
        Metric::Image => "image-space gradient (metric (DcᵀDc)⁻¹)",
        Metric::Matrix(_) => "a constant metric matrix",
        Metric::Straight { .. } => "straight image path to the goal, φ the certificate",
    }
}

fn limits<const N: usize>(law: &Law<N>) -> (Option<f64>, Option<VecN<N>>) {
    match law {
        Law::NfFirst(l) => (l.speed_limit(), None),
        Law::NfSecond(l) => (None, l.torque_limit()),
        Law::ClassicalVelocity(l) => (l.speed_limit(), None),
        Law::ClassicalForce { torque_limit, .. } | Law::ClassicalTracking { torque_limit, .. } => {
            (None, *torque_limit)
        }
        Law::CbfVelocity(l) => (l.nominal().speed_limit(), None),
        Law::CbfForce(l) => (None, l.torque_limit()),
        Law::Mpc(l) => (l.speed_limit(), l.torque_limit()),
    }
}

/// A matrix as `[[a, b], [c, d]]`, each entry to four significant digits.
fn matrix_words<const N: usize>(m: &MatN<N>) -> String {
    let rows: Vec<String> = (0..N)
        .map(|i| {
            let row: Vec<String> = (0..N).map(|j| sig(m[(i, j)])).collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

/// The default second-order NF law's time scaling c when the scenario's law
/// is not an NF law: `paper-case1`'s (docs/compare.md).
const DEFAULT_SECOND_ORDER_SHAPING: f64 = 8.0;

/// The contenders of one plant, tuned to the scenario's NF law (or to a
/// default NF law when the scenario's law is not an NF law: first order
/// `g = 1` with the image metric; second order `paper-case1`'s law, α = 100
/// critically damped at the goal with the time scaling c = 8, and the
/// barrier potential for a continuous camera — behind a sampled camera the
/// barrier needs the shield, which a non-NF scenario need not have).
fn build<F, C, P, const N: usize>(
    phi: &Pullback<F, C, N>,
    plant: &P,
    scenario_law: &Law<N>,
    jacobian: ClassicalJacobian,
    step: f64,
    sampled: bool,
) -> Result<Vec<Contender<N>>, TuningError>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    P: PlantModel<N>,
    MatN<N>: Symmetric,
{
    let horizon = mpc::DEFAULT_HORIZON;
    let (speed_limit, torque_limit) = limits(scenario_law);
    let goal_image = phi.image_nf().goal();
    let (q_goal, _, mass) = tuning::at_goal(phi, plant)?;
    let goal_jacobian = phi.rig().jacobian(phi.goal_point())? * plant.feature_jacobian(q_goal);
    let classical =
        |gain: f64, limit: Option<f64>| Classical::new(gain, jacobian, goal_image, goal_jacobian, limit);
    let e = TuningError::AtGoal;
    if plant.order() == 1 {
        let nf = match scenario_law {
            Law::NfFirst(l) => *l,
            _ => FirstOrder::new(1.0, Metric::Image, speed_limit).map_err(e)?,
        };
        let rate = tuning::nf_first_order_rate(phi, nf.gain(), nf.metric())?;
        Ok(vec![
            Contender {
                law: Law::NfFirst(nf),
                tuning: format!(
                    "g = {}, {}{}{}{}; slowest local rate {} 1/s",
                    sig(nf.gain()),
                    metric_words(&nf.metric()),
                    if nf.barrier() { ", barrier 1/(1 − φ)" } else { "" },
                    shaping_words("time scaling", nf.shaping()),
                    nf.rate_floor()
                        .map_or(String::new(), |f| format!(", rate floor λ = {} 1/s", sig(f.rate))),
                    sig(rate)
                ),
                fallback: None,
            },
            Contender {
                law: Law::ClassicalVelocity(classical(rate, speed_limit)?),
                tuning: format!(
                    "λ = {} 1/s (the NF's slowest local rate), {}",
                    sig(rate),
                    jacobian_words(jacobian)
                ),
                fallback: None,
            },
            Contender {
                law: Law::CbfVelocity(CbfVelocity::new(classical(rate, speed_limit)?, rate).map_err(e)?),
                tuning: format!(
                    "classical-velocity (λ = {} 1/s) filtered by ḣ ≥ −γh on every facet, γ = {} 1/s; exact active-set QP",
                    sig(rate),
                    sig(rate)
                ),
                fallback: fallback(1),
            },
            Contender {
                law: Law::Mpc(Mpc::velocity(goal_image, rate, horizon, step, speed_limit).map_err(e)?),
                tuning: format!(
                    "reference rate λ = {} 1/s, horizon {horizon} × {} s, ε = {}; clarabel",
                    sig(rate),
                    sig(step),
                    mpc::INPUT_WEIGHT
                ),
                fallback: fallback(1),
            },
        ])
    } else {
        let nf = match scenario_law {
            Law::NfSecond(l) => *l,
            _ => {
                let alpha = 100.0;
                let (_, h, m) = tuning::at_goal(phi, plant)?;
                let b = tuning::critical_damping(h * alpha, m).ok_or(TuningError::SingularMass)?;
                SecondOrder::new(alpha, b, torque_limit)
                    .map_err(e)?
                    .with_barrier(!sampled)
                    .with_shaping(DEFAULT_SECOND_ORDER_SHAPING)
                    .map_err(e)?
            }
        };
        let omega = tuning::nf_second_order_frequency(phi, plant, nf.alpha())?;
        let m_max = mass.eigen_range().1;
        let lambda_pd = omega * omega * m_max;
        let damping = tuning::critical_damping(MatN::<N>::identity() * lambda_pd, mass)
            .ok_or(TuningError::SingularMass)?;
        let lambda_ct = 0.5 * omega;
        Ok(vec![
            Contender {
                law: Law::NfSecond(nf),
                tuning: format!(
                    "α = {}, B = {}{}{}{}; slowest local frequency {} rad/s",
                    sig(nf.alpha()),
                    matrix_words(&nf.damping()),
                    if nf.barrier() { ", barrier ψ" } else { "" },
                    shaping_words("shaping", nf.shaping()),
                    if nf.shaped_damping() {
                        format!(", damping × √(1 + {}√φ)", sig(nf.shaping()))
                    } else {
                        String::new()
                    },
                    sig(omega)
                ),
                fallback: None,
            },
            Contender {
                law: Law::ClassicalForce {
                    law: classical(lambda_pd, None)?,
                    damping,
                    torque_limit,
                },
                tuning: format!(
                    "λ = {} (same slowest frequency), critically damped, {}",
                    sig(lambda_pd),
                    jacobian_words(jacobian)
                ),
                fallback: None,
            },
            Contender {
                law: Law::ClassicalTracking {
                    law: classical(lambda_ct, None)?,
                    tracking_gain: 4.0 * lambda_ct,
                    torque_limit,
                },
                tuning: format!(
                    "λ = {} 1/s, k_v = {} 1/s (critically damped, rate {} 1/s), {}",
                    sig(lambda_ct),
                    sig(4.0 * lambda_ct),
                    sig(omega),
                    jacobian_words(jacobian)
                ),
                fallback: None,
            },
            Contender {
                law: Law::CbfForce(
                    CbfForce::new(classical(lambda_pd, None)?, damping, torque_limit, omega).map_err(e)?,
                ),
                tuning: format!(
                    "classical-pd (λ = {lambda_pd:.4}) filtered by ḧ + 2γḣ + γ²h ≥ 0 on every facet and the torque limits, γ = {omega:.4}; exact active-set QP"
                ),
                fallback: fallback(2),
            },
            Contender {
                law: Law::Mpc(Mpc::force(goal_image, omega, horizon, step, torque_limit, damping).map_err(e)?),
                tuning: format!(
                    "critically damped reference at ω = {omega:.4} rad/s, horizon {horizon} × {step:.4} s, ε = {}; clarabel",
                    mpc::INPUT_WEIGHT
                ),
                fallback: fallback(2),
            },
        ])
    }
}

/// Why the contenders of a scenario cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompareError {
    /// The scenario is an image-space NF without a rig.
    #[error("a comparison needs a rig")]
    NoRig,
    /// The laws cannot be tuned at the goal.
    #[error(transparent)]
    Tuning(#[from] TuningError),
}

impl From<CompareError> for String {
    fn from(e: CompareError) -> Self {
        e.to_string()
    }
}

/// The contenders for a simulation's plant, tuned to its NF law (or to a
/// default NF law when the scenario's controller is classical).
///
/// # Errors
/// [`CompareError::NoRig`] without a rig; [`CompareError::Tuning`] when
/// the goal is singular for the plant.
pub fn contenders(sim: &Simulation, jacobian: ClassicalJacobian) -> Result<Vec<Contender>, CompareError> {
    let step = mpc_step(sim.camera.sampling.map(|s| s.rate));
    let sampled = sim.camera.sampling.is_some();
    // The contenders are built from the controller's belief (calibration
    // errors), as the scenario's law is.
    match &sim.controller_model {
        Model::ParallelChain(p) => Ok(build(p, &sim.plant, &sim.law, jacobian, step, sampled)?),
        Model::RigBox(p) => Ok(build(p, &sim.plant, &sim.law, jacobian, step, sampled)?),
        Model::ImageChain(_) => Err(CompareError::NoRig),
    }
}

/// The contenders of a stereo scenario, on the same tuning rule as the
/// planar ones ([`contenders`]), built from the controller's belief.
///
/// # Errors
/// [`CompareError::Tuning`] when the goal is singular for the plant.
pub fn stereo_contenders(
    sim: &StereoSimulation,
    jacobian: ClassicalJacobian,
) -> Result<Vec<Contender<3>>, CompareError> {
    let step = mpc_step(sim.camera.sampling.map(|s| s.rate));
    Ok(build(
        &sim.controller_model,
        &sim.plant,
        &sim.law,
        jacobian,
        step,
        sim.camera.sampling.is_some(),
    )?)
}

/// The MPC's step \[s\]: the camera period, or
/// [`fovservo::control::mpc::DEFAULT_STEP`] for a continuous camera.
pub fn mpc_step(frame_rate: Option<f64>) -> f64 {
    frame_rate.map_or(mpc::DEFAULT_STEP, |r| 1.0 / r)
}

/// The simulation with another law. The scenario's shield goes with the
/// NF laws only (it is a feature of the NF controller here); pass
/// `shield_classical` to give the classical velocity law the same shield.
pub fn with_law(sim: &Simulation, law: Law, shield_classical: bool) -> Simulation {
    Simulation {
        law,
        shield: shield_for(&law, sim.shield, shield_classical),
        ..sim.clone()
    }
}

/// The shield a contender runs with, on either rig: the scenario's
/// `shield` for the NF law of either order (the kinematic shield for the
/// first-order law, the point-mass shield for the second-order one), and
/// for the classical velocity law when `shield_classical`; none for the
/// others (see [`with_law`]).
pub fn shield_for<const N: usize>(
    law: &Law<N>,
    shield: Option<fovservo::control::Shield>,
    shield_classical: bool,
) -> Option<fovservo::control::Shield> {
    match law {
        Law::NfFirst(_) | Law::NfSecond(_) => shield,
        Law::ClassicalVelocity(_) if shield_classical => shield,
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::preset_simulation;

    /// A classical scenario's NF row is paper-case1's law: α = 100
    /// critically damped, shaping c = 8, and the barrier potential for a
    /// continuous camera only (a sampled one needs the shield for it).
    #[test]
    fn a_classical_scenarios_nf_row_is_paper_case1s_law() {
        let second = |sim: &Simulation| match contenders(sim, ClassicalJacobian::Current).unwrap()[0].law {
            Law::NfSecond(l) => l,
            other => panic!("{}", other.name()),
        };
        let nf = second(&preset_simulation("classical-escape"));
        assert!(nf.barrier());
        assert_eq!(nf.shaping().to_bits(), DEFAULT_SECOND_ORDER_SHAPING.to_bits());
        assert_eq!(nf.alpha().to_bits(), 100.0f64.to_bits());
        let sampled = crate::presets::get("classical-escape")
            .unwrap()
            .replace("[start]", "[camera]\nrate = 30.0\n\n[start]");
        let sim = crate::Scenario::from_toml(&sampled)
            .unwrap()
            .simulation()
            .unwrap();
        let nf = second(&sim);
        assert!(!nf.barrier());
        assert_eq!(nf.shaping().to_bits(), DEFAULT_SECOND_ORDER_SHAPING.to_bits());
    }

    #[test]
    fn classical_is_tuned_to_the_nf_slowest_rate() {
        let sim = preset_simulation("case1-kinematic");
        let c = contenders(&sim, ClassicalJacobian::Current).unwrap();
        assert_eq!(c.len(), 4);
        let names: Vec<&str> = c.iter().map(|c| c.law.name()).collect();
        assert_eq!(names, ["nf-first-order", "classical-velocity", "cbf-qp", "mpc"]);
        let (Law::NfFirst(nf), Law::ClassicalVelocity(cl)) = (c[0].law, c[1].law) else {
            panic!()
        };
        // Image metric: rates are g eig(∇²φ̃(y*)) = g · 2 β(y*)^(−1/k) (chain NF).
        let Model::ParallelChain(p) = &sim.model else {
            panic!()
        };
        let h = p.image_nf().hessian(&p.image_nf().goal()).unwrap();
        assert!((cl.gain() - nf.gain() * h[(0, 0)]).abs() < 1e-9 * h[(0, 0)]);
        let s2 = preset_simulation("paper-case1");
        assert_eq!(contenders(&s2, ClassicalJacobian::Current).unwrap().len(), 5);
    }

    #[test]
    fn stereo_gets_the_planar_contenders_on_the_same_rule() {
        let names = |c: &[Contender<3>]| c.iter().map(|c| c.law.name()).collect::<Vec<_>>();
        let first = crate::scenario::StereoScenario::load("stereo-basic").unwrap();
        let c = stereo_contenders(&first.simulation().unwrap(), ClassicalJacobian::Current).unwrap();
        assert_eq!(
            names(&c),
            ["nf-first-order", "classical-velocity", "cbf-qp", "mpc"]
        );
        let second = crate::scenario::StereoScenario::load("stereo-point-mass").unwrap();
        let sim = second.simulation().unwrap();
        let c = stereo_contenders(&sim, ClassicalJacobian::Current).unwrap();
        assert_eq!(
            names(&c),
            ["nf-second-order", "classical-pd", "classical-ct", "cbf-qp", "mpc"]
        );
        // Classical PD stiffness λ = ω² m: the NF's slowest frequency at the goal.
        let (Law::NfSecond(nf), Law::ClassicalForce { law, .. }) = (c[0].law, c[1].law) else {
            panic!()
        };
        let omega = tuning::nf_second_order_frequency(&sim.controller_model, &sim.plant, nf.alpha()).unwrap();
        let (_, _, m) = tuning::at_goal(&sim.controller_model, &sim.plant).unwrap();
        assert!((law.gain() - omega * omega * m[(0, 0)]).abs() < 1e-9 * law.gain());
    }

    #[test]
    fn the_scenarios_shield_goes_with_the_nf_law_of_either_order() {
        for (name, nf) in [
            ("sampled-case1", "nf-first-order"),
            ("sampled-point-mass", "nf-second-order"),
        ] {
            let sim = preset_simulation(name);
            assert!(sim.shield.is_some(), "{name} has a shield");
            for c in contenders(&sim, ClassicalJacobian::Current).unwrap() {
                let shielded = with_law(&sim, c.law, false).shield.is_some();
                assert_eq!(shielded, c.law.name() == nf, "{name}: {}", c.law.name());
                let classical = c.law.name() == "classical-velocity";
                assert_eq!(
                    with_law(&sim, c.law, true).shield.is_some(),
                    c.law.name() == nf || classical
                );
            }
        }
    }
}
