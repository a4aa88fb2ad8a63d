//! `[controller]`: the law. The NF laws of order 1 and 2 and the classical
//! law as a velocity or a force, for every rig; the keys a law does not
//! use are refused.

use fovservo::stereo::{Mat3, StereoPullback, Vec3};
use fovservo::{
    Classical, ClassicalJacobian, FirstOrder, Mat2, Metric, NavigationFunction, Pullback, SecondOrder, Vec2,
};

use super::file::{ControllerSection, ScalarOrMatrix, ScalarOrPair};
use super::values::{err, first_unused, matrix_text, positive, range_of, short, unused_rows};
use super::ScenarioError;
use crate::closed_loop::Law;
use crate::plant::{Plant, StereoPlant};
use crate::tuning;

/// Refuses the `[controller]` keys the chosen law does not use, naming the
/// key and what to use instead.
pub(crate) fn reject_unused(c: &ControllerSection) -> Result<(), ScenarioError> {
    const FIRST: &str = "by a first-order law";
    let baseline = matches!(c.kind.as_str(), "cbf-qp" | "mpc");
    first_unused(&unused_rows!["controller", c;
        cbf_rate if c.kind != "cbf-qp" => "but by a cbf-qp controller",
        horizon if c.kind != "mpc" => "but by an mpc controller",
        metric if baseline => "by a baseline law",
        barrier if baseline => "by a baseline law",
        rate_floor if baseline => "by a baseline law",
        shaping if baseline => "by a baseline law",
        shaped_damping if baseline => "by a baseline law",
        alpha if baseline => "by a baseline law (use gain, the rate of its nominal law)",
        jacobian if c.kind == "mpc" => "by the MPC (it linearises the image at the current state)",
        speed_limit if baseline && c.order == 2 => "by a second-order law (use torque_limit)",
        damping if baseline && c.order == 1 => FIRST,
        torque_limit if baseline && c.order == 1 => "by a first-order law (use speed_limit)",
    ])?;
    match (c.kind.as_str(), c.order) {
        ("nf", 1) => first_unused(&unused_rows!["controller", c;
            jacobian => "by the NF controller",
            alpha => "by a first-order law (use gain)",
            damping => FIRST,
            shaped_damping => FIRST,
            torque_limit => "by a first-order law (use speed_limit)",
        ]),
        ("nf", 2) => first_unused(&unused_rows!["controller", c;
            rate_floor => "by a second-order law",
            jacobian => "by the NF controller",
            metric => "by a second-order law",
            gain => "by the second-order NF law (use alpha)",
            speed_limit => "by a second-order law (use torque_limit)",
        ]),
        ("classical", order) => first_unused(&unused_rows!["controller", c;
            metric => "by the classical law",
            shaping => "by the classical law",
            shaped_damping => "by the classical law",
            barrier => "by the classical law",
            rate_floor => "by the classical law",
            alpha => "by the classical law (use gain, the λ of eq. 1.1)",
            speed_limit if order == 2 => "by a second-order law (use torque_limit)",
            damping if order == 1 => FIRST,
            torque_limit if order == 1 => "by a first-order law (use speed_limit)",
        ]),
        _ => Ok(()),
    }
}

/// The first-order NF law of `[controller]` (gain, metric, speed limit,
/// barrier), in any dimension.
pub(crate) fn first_order_law<const N: usize>(
    c: &ControllerSection,
    goal_image: fovservo::VecN<N>,
) -> Result<FirstOrder<N>, ScenarioError> {
    let gain = positive("controller.gain", c.gain.unwrap_or(1.0))?;
    if let Some(v) = c.speed_limit {
        positive("controller.speed_limit", v)?;
    }
    let law = FirstOrder::<N>::new(gain, metric(c, goal_image)?, c.speed_limit)
        .map(|l| l.with_barrier(c.barrier.unwrap_or(false)))
        .map_err(|e| {
            err(
                "controller.gain",
                format!(
                    "gain = {gain}, speed_limit = {:?} is not allowed: {e}",
                    c.speed_limit
                ),
            )
        })?;
    match shaping_value(c)? {
        Some(v) => law
            .with_shaping(v)
            .map_err(|e| err("controller.shaping", e.to_string())),
        None => Ok(law),
    }
}

/// The first-order NF law of `[controller]` on the pulled-back NF `phi`
/// (either rig), with the rate floor at the plain law's slowest local rate
/// when `rate_floor = true` (`fovservo::FirstOrder::with_rate_floor`: its
/// argument holds for the affine-factor chain and prism NFs with the image
/// metric, whose k ≥ m/2 for m slacks).
fn nf_first_order<F, C, const N: usize>(
    c: &ControllerSection,
    phi: &Pullback<F, C, N>,
) -> Result<FirstOrder<N>, ScenarioError>
where
    F: NavigationFunction<N>,
    C: fovservo::CameraMap<N>,
    fovservo::MatN<N>: tuning::Symmetric,
{
    let law = first_order_law(c, phi.image_nf().goal())?;
    if c.rate_floor != Some(true) {
        return Ok(law);
    }
    match law.metric() {
        Metric::Image => {}
        Metric::Straight { .. } => {
            return Err(err(
                "controller.rate_floor",
                "is not used with metric = \"straight\": that law closes the image error at the gain's \
                 rate already (fovservo::FirstOrder, straight image path); remove rate_floor",
            ))
        }
        Metric::Identity | Metric::Matrix(_) => {
            return Err(err(
                "controller.rate_floor",
                "needs metric = \"image\" (the floor's rate argument is proven for the image metric); \
                 set controller.metric = \"image\" or remove rate_floor",
            ))
        }
    }
    let rate = tuning::nf_first_order_rate(phi, law.gain(), law.metric())
        .map_err(|e| err("controller.rate_floor", e))?;
    law.with_rate_floor(rate, phi.image_nf().goal())
        .map_err(|e| err("controller.rate_floor", e.to_string()))
}

/// A damping force held for a frame of period h: `v_{k+1} = (1 − B h/m) v_k`
/// along each eigenvector of B, which diverges once an eigenvalue of
/// `B h/m` exceeds 2 (latency only makes it worse). Refused with the numbers.
pub(crate) fn check_held_damping<const N: usize>(
    damping: &fovservo::MatN<N>,
    mass: f64,
    rate: f64,
) -> Result<(), ScenarioError> {
    let b_max = -fovservo::math::min_symmetric_eigenvalue(&(-damping));
    let ratio = b_max / (mass * rate);
    if ratio >= 2.0 {
        return Err(err(
            "controller.damping",
            format!(
                "the largest damping {b_max:.4} N s/m held for a frame (1/{rate} s) on {mass} kg gives B h/m = \
                 {ratio:.3} ≥ 2: each held damping force reverses and grows the velocity, so every start \
                 diverges; lower alpha or damping, or raise camera.rate above {:.1} Hz (with \
                 controller.shaped_damping, the damping at the view's edge, √(1 + c) B, counts: lower \
                 controller.shaping or remove controller.shaped_damping)",
                b_max / (2.0 * mass)
            ),
        ));
    }
    Ok(())
}

/// `controller.metric` of a first-order NF law (default identity);
/// `"straight"` runs the image straight to `goal_image`, the NF's goal image.
pub(crate) fn metric<const N: usize>(
    c: &ControllerSection,
    goal_image: fovservo::VecN<N>,
) -> Result<Metric<N>, ScenarioError> {
    match c.metric.as_deref().unwrap_or("identity") {
        "identity" => Ok(Metric::Identity),
        "image" => Ok(Metric::Image),
        "straight" => Ok(Metric::Straight { goal_image }),
        other => Err(err(
            "controller.metric",
            format!("\"{other}\" is not allowed: use \"identity\", \"image\" or \"straight\""),
        )),
    }
}

/// `controller.jacobian` of a classical law (default current).
pub(crate) fn classical_jacobian(c: &ControllerSection) -> Result<ClassicalJacobian, ScenarioError> {
    match c.jacobian.as_deref().unwrap_or("current") {
        "current" => Ok(ClassicalJacobian::Current),
        "goal" => Ok(ClassicalJacobian::Goal),
        "mean" => Ok(ClassicalJacobian::Mean),
        "transpose" => Ok(ClassicalJacobian::Transpose),
        other => Err(err(
            "controller.jacobian",
            format!("\"{other}\" is not allowed: use \"current\", \"goal\", \"mean\" or \"transpose\""),
        )),
    }
}

/// Critical damping of a law's linearisation at the goal, `M q̈ + B q̇ + K q = 0`,
/// with `K = stiffness(H_q)`: `α H_q` for the NF law, `λ I` for the classical
/// law used as a force (`J⁺ (y − y*) ≈ δq` near the goal).
fn critical_damping<F: NavigationFunction<2>>(
    phi: &Pullback<F>,
    plant: &Plant,
    stiffness: impl FnOnce(Mat2) -> Mat2,
) -> Result<Mat2, ScenarioError> {
    let (_, h, m) =
        tuning::at_goal(phi, plant).map_err(|e| err("controller.damping", format!("\"critical\": {e}")))?;
    tuning::critical_damping(stiffness(h), m)
        .ok_or_else(|| err("plant", "the mass matrix is singular at the goal"))
}

fn matrix(
    key: &str,
    v: &ScalarOrMatrix,
    critical: impl FnOnce() -> Result<Mat2, ScenarioError>,
) -> Result<Mat2, ScenarioError> {
    let m = match v {
        ScalarOrMatrix::Scalar(b) => Mat2::identity() * *b,
        ScalarOrMatrix::Matrix(m) => Mat2::new(m[0][0], m[0][1], m[1][0], m[1][1]),
        ScalarOrMatrix::Named(n) if n == "critical" => critical()?,
        ScalarOrMatrix::Named(n) => {
            return Err(err(
                key,
                format!("\"{n}\" is not allowed: give a number, a 2×2 matrix, or \"critical\""),
            ))
        }
    };
    if !m.iter().all(|v| v.is_finite()) {
        return Err(err(key, "must contain only finite numbers"));
    }
    let (_, hi, _) = range_of(key);
    if let Some(v) = m.iter().find(|v| v.abs() > hi) {
        return Err(err(
            key,
            format!(
                "{} is not allowed: every entry must be at most {} in magnitude (beyond that, f64 arithmetic \
                 loses the controller's other terms)",
                short(*v),
                short(hi)
            ),
        ));
    }
    Ok(m)
}

/// `controller.shaping` of a second-order NF law (a number from 0 to
/// [`MAX_SHAPING`], default 0) and `controller.shaped_damping` (which
/// needs a shaping c > 0).
fn shaped<const N: usize>(
    c: &ControllerSection,
    law: SecondOrder<N>,
) -> Result<SecondOrder<N>, ScenarioError> {
    let shaping = shaping_value(c)?.unwrap_or(0.0);
    let on = c.shaped_damping.unwrap_or(false);
    if on && shaping == 0.0 {
        return Err(err(
            "controller.shaped_damping",
            "is true but needs controller.shaping > 0 (the damping is scaled by √(1 + c√φ), 1 for c = 0); \
             set controller.shaping or remove controller.shaped_damping"
                .to_string(),
        ));
    }
    law.with_shaping(shaping)
        .map(|l| l.with_shaped_damping(on))
        .map_err(|e| err("controller.shaping", e.to_string()))
}

/// `controller.shaping`, checked to lie in `[0, MAX_SHAPING]`: the
/// potential's shaping of a second-order NF law, the time scaling
/// `1 + c√φ` of a first-order one.
fn shaping_value(c: &ControllerSection) -> Result<Option<f64>, ScenarioError> {
    let Some(v) = c.shaping else { return Ok(None) };
    if !(v.is_finite() && (0.0..=MAX_SHAPING).contains(&v)) {
        return Err(err(
            "controller.shaping",
            format!(
                "{} is not allowed: give a number from 0 to {}",
                short(v),
                short(MAX_SHAPING)
            ),
        ));
    }
    Ok(Some(v))
}

/// The largest `controller.shaping`: beyond it the push near the boundary
/// makes the motion needlessly stiff to integrate.
const MAX_SHAPING: f64 = 1e3;

pub(crate) fn planar_law<F: NavigationFunction<2>>(
    c: &ControllerSection,
    phi: &Pullback<F>,
    plant: &Plant,
    frame_rate: Option<f64>,
) -> Result<Law, ScenarioError> {
    reject_unused(c)?;
    let torque_limit = match c.torque_limit {
        None => None,
        Some(ScalarOrPair::Scalar(v)) => Some(Vec2::new(positive("controller.torque_limit", v)?, v)),
        Some(ScalarOrPair::Pair([a, b])) => Some(Vec2::new(
            positive("controller.torque_limit", a)?,
            positive("controller.torque_limit", b)?,
        )),
    };
    let core =
        |key: &str, shown: String, e: fovservo::Error| err(key, format!("{shown} is not allowed: {e}"));
    match (c.kind.as_str(), c.order) {
        ("nf", 1) => nf_first_order(c, phi).map(Law::NfFirst),
        ("nf", 2) => {
            let alpha = positive("controller.alpha", c.alpha.unwrap_or(1.0))?;
            let damping = matrix(
                "controller.damping",
                c.damping.as_ref().unwrap_or(&ScalarOrMatrix::Scalar(1.0)),
                || critical_damping(phi, plant, |h| h * alpha),
            )?;
            let law = SecondOrder::new(alpha, damping, torque_limit)
                .map(|l| l.with_barrier(c.barrier.unwrap_or(false)))
                .map_err(|e| {
                    let key = if matches!(e, fovservo::Error::NotPositive { name: "alpha", .. }) {
                        "controller.alpha"
                    } else {
                        "controller.damping"
                    };
                    core(
                        key,
                        format!("alpha = {}, damping = {}", short(alpha), matrix_text(&damping)),
                        e,
                    )
                })?;
            shaped(c, law).map(Law::NfSecond)
        }
        ("classical", order @ (1 | 2)) => {
            let jacobian = classical_jacobian(c)?;
            let gain = positive("controller.gain", c.gain.unwrap_or(1.0))?;
            let goal_point = phi.goal_point();
            let q_goal = plant
                .configuration(goal_point)
                .ok_or_else(|| err("goal.image", "the arm cannot reach the goal point"))?;
            let goal_jacobian = phi
                .rig()
                .jacobian(goal_point)
                .map_err(|u| err("goal.image", u.to_string()))?
                * plant.feature_jacobian(q_goal);
            let speed_limit = if order == 1 { c.speed_limit } else { None };
            let law = Classical::new(gain, jacobian, phi.image_nf().goal(), goal_jacobian, speed_limit)
                .map_err(|e| core("controller.gain", format!("{gain}"), e))?;
            if order == 1 {
                Ok(Law::ClassicalVelocity(law))
            } else {
                let damping = matrix(
                    "controller.damping",
                    c.damping.as_ref().unwrap_or(&ScalarOrMatrix::Scalar(1.0)),
                    || critical_damping(phi, plant, |_| Mat2::identity() * gain),
                )?;
                // Reuse the core's validation of B.
                SecondOrder::new(1.0, damping, None)
                    .map_err(|e| core("controller.damping", matrix_text(&damping), e))?;
                Ok(Law::ClassicalForce {
                    law,
                    damping,
                    torque_limit,
                })
            }
        }
        (kind @ ("cbf-qp" | "mpc"), order @ (1 | 2)) => {
            baseline_law(c, phi, plant, kind, order, torque_limit, frame_rate)
        }
        ("nf" | "classical" | "cbf-qp" | "mpc", o) => {
            Err(err("controller.order", format!("{o} is not allowed: use 1 or 2")))
        }
        (other, _) => Err(err(
            "controller.kind",
            format!(
                "\"{other}\" is not a controller kind; use \"nf\", \"classical\", \"cbf-qp\" or \"mpc\" \
                 (the last two planar only)"
            ),
        )),
    }
}

/// The baselines of `compare` from a scenario file: `cbf-qp` (the classical
/// law, velocity or PD force, filtered by the CBF on every facet) and `mpc`
/// (image MPC at the camera rate), with the keys and defaults of
/// docs/scenario.md. `gain` is the nominal law's λ (first order, 1/s), or the
/// PD stiffness λ (second order); the CBF's γ defaults to that law's rate, the
/// MPC's reference rate is λ (first order) or √(λ/m) (second order), as
/// `compare` tunes them.
fn baseline_law<F: NavigationFunction<2>>(
    c: &ControllerSection,
    phi: &Pullback<F>,
    plant: &Plant,
    kind: &str,
    order: u8,
    torque_limit: Option<Vec2>,
    frame_rate: Option<f64>,
) -> Result<Law, ScenarioError> {
    use fovservo::control::mpc::{self, Mpc};
    use fovservo::control::{CbfForce, CbfVelocity};
    let gain = positive("controller.gain", c.gain.unwrap_or(1.0))?;
    let (q_goal, _, mass) = tuning::at_goal(phi, plant)
        .map_err(|e| err("goal.image", format!("the law cannot be tuned: {e}")))?;
    // The rate of the nominal law: λ (velocity), √(λ / m_max) for a PD force
    // on the largest mass (compare's tuning rule, read backwards).
    let m_max = mass.symmetric_eigen().eigenvalues.max();
    let rate = if order == 1 { gain } else { (gain / m_max).sqrt() };
    let speed_limit = if order == 1 {
        c.speed_limit
            .map(|v| positive("controller.speed_limit", v))
            .transpose()?
    } else {
        None
    };
    let damping = || {
        matrix(
            "controller.damping",
            c.damping
                .as_ref()
                .unwrap_or(&ScalarOrMatrix::Named("critical".into())),
            || critical_damping(phi, plant, |_| Mat2::identity() * gain),
        )
        .and_then(|d| {
            SecondOrder::new(1.0, d, None).map_err(|e| {
                err(
                    "controller.damping",
                    format!("{} is not allowed: {e}", matrix_text(&d)),
                )
            })?;
            Ok(d)
        })
    };
    let core = |key: &str, e: fovservo::Error| err(key, format!("is not allowed: {e}"));
    if kind == "cbf-qp" {
        let gamma = positive("controller.cbf_rate", c.cbf_rate.unwrap_or(rate))?;
        let goal_point = phi.goal_point();
        let goal_jacobian = phi
            .rig()
            .jacobian(goal_point)
            .map_err(|u| err("goal.image", u.to_string()))?
            * plant.feature_jacobian(q_goal);
        let nominal = Classical::new(
            gain,
            classical_jacobian(c)?,
            phi.image_nf().goal(),
            goal_jacobian,
            speed_limit,
        )
        .map_err(|e| core("controller.gain", e))?;
        return if order == 1 {
            CbfVelocity::new(nominal, gamma)
                .map(Law::CbfVelocity)
                .map_err(|e| core("controller.cbf_rate", e))
        } else {
            CbfForce::new(nominal, damping()?, torque_limit, gamma)
                .map(Law::CbfForce)
                .map_err(|e| core("controller.cbf_rate", e))
        };
    }
    let horizon = match c.horizon {
        None => mpc::DEFAULT_HORIZON,
        Some(h) if (1..=mpc::MAX_HORIZON as i64).contains(&h) => h as usize,
        Some(h) => {
            return Err(err(
                "controller.horizon",
                format!(
                    "{h} is not allowed: give a whole number of camera periods from 1 to {}",
                    mpc::MAX_HORIZON
                ),
            ))
        }
    };
    let step = crate::compare::mpc_step(frame_rate);
    let goal = phi.image_nf().goal();
    let built = if order == 1 {
        Mpc::velocity(goal, rate, horizon, step, speed_limit)
    } else {
        Mpc::force(goal, rate, horizon, step, torque_limit, damping()?)
    };
    built.map(Law::Mpc).map_err(|e| {
        err(
            "controller.gain",
            format!(
                "{} is not allowed for the MPC with steps of {} s: {e}",
                short(gain),
                short(step)
            ),
        )
    })
}

/// Critical damping of the linearisation `m ë = −K e` at the goal:
/// `B = 2 √(m K)` (matrix square root), every mode critically damped.
fn stereo_critical_damping(mass: f64, stiffness: &Mat3) -> Mat3 {
    let e = stiffness.symmetric_eigen();
    let roots = e.eigenvalues.map(|l| 2.0 * (mass * l.max(0.0)).sqrt());
    e.eigenvectors * Mat3::from_diagonal(&roots) * e.eigenvectors.transpose()
}

fn damping_value(
    key: &str,
    d: Option<&ScalarOrMatrix>,
    critical: impl Fn() -> Mat3,
) -> Result<Mat3, ScenarioError> {
    match d {
        None => Ok(Mat3::identity()),
        Some(ScalarOrMatrix::Scalar(b)) => Ok(Mat3::identity() * positive(key, *b)?),
        Some(ScalarOrMatrix::Named(n)) if n == "critical" => Ok(critical()),
        Some(ScalarOrMatrix::Matrix(m)) => Err(err(
            key,
            format!(
                "{m:?} is not allowed for a stereo scenario: give a number b > 0 (B = b I) or \"critical\""
            ),
        )),
        Some(ScalarOrMatrix::Named(n)) => Err(err(
            key,
            format!("\"{n}\" is not allowed: give a number b > 0 (B = b I) or \"critical\""),
        )),
    }
}

pub(crate) fn stereo_law(
    c: &ControllerSection,
    phi: &StereoPullback,
    plant: &StereoPlant,
) -> Result<Law<3>, ScenarioError> {
    reject_unused(c)?;
    let torque_limit = match c.torque_limit {
        None => None,
        Some(ScalarOrPair::Scalar(v)) => Some(Vec3::repeat(positive("controller.torque_limit", v)?)),
        Some(ScalarOrPair::Pair(p)) => {
            return Err(err(
                "controller.torque_limit",
                format!(
                "{p:?} is not allowed for a stereo scenario: give one number, the limit of every axis [N]"
            ),
            ))
        }
    };
    let core =
        |key: &str, shown: String, e: fovservo::Error| err(key, format!("{shown} is not allowed: {e}"));
    let goal = phi.goal_point();
    let h_task = phi.hessian(goal).map_err(|e| err("goal", e.to_string()))?;
    let mass = plant.mass();
    match (c.kind.as_str(), c.order) {
        ("nf", 1) => nf_first_order(c, phi).map(Law::NfFirst),
        ("nf", 2) => {
            let alpha = positive("controller.alpha", c.alpha.unwrap_or(1.0))?;
            let damping = damping_value("controller.damping", c.damping.as_ref(), || {
                stereo_critical_damping(mass, &(h_task * alpha))
            })?;
            let law = SecondOrder::<3>::new(alpha, damping, torque_limit)
                .map(|l| l.with_barrier(c.barrier.unwrap_or(false)))
                .map_err(|e| core("controller.alpha", format!("alpha = {alpha}"), e))?;
            shaped(c, law).map(Law::NfSecond)
        }
        ("classical", order @ (1 | 2)) => {
            let jacobian = classical_jacobian(c)?;
            let gain = positive("controller.gain", c.gain.unwrap_or(1.0))?;
            let goal_jacobian = phi.rig().jacobian(goal).map_err(|u| err("goal", u.to_string()))?;
            let speed_limit = if order == 1 { c.speed_limit } else { None };
            let law = Classical::<3>::new(gain, jacobian, phi.image_nf().goal(), goal_jacobian, speed_limit)
                .map_err(|e| core("controller.gain", format!("{gain}"), e))?;
            if order == 1 {
                return Ok(Law::ClassicalVelocity(law));
            }
            // At the goal with J = Dc the force is −λ (x − x*): stiffness λ I.
            let damping = damping_value("controller.damping", c.damping.as_ref(), || {
                stereo_critical_damping(mass, &(Mat3::identity() * gain))
            })?;
            Ok(Law::ClassicalForce {
                law,
                damping,
                torque_limit,
            })
        }
        ("cbf-qp" | "mpc", _) => Err(err(
            "controller.kind",
            format!(
                "\"{}\" is for planar scenarios only (a stereo comparison runs it: fovservo compare); use \"nf\" \
                 or \"classical\"",
                c.kind
            ),
        )),
        ("nf" | "classical", o) => Err(err("controller.order", format!("{o} is not allowed: use 1 or 2"))),
        (other, _) => Err(err(
            "controller.kind",
            format!("\"{other}\" is not a controller kind; use \"nf\" or \"classical\""),
        )),
    }
}
