//! Validation of the simulation tables: `[plant]`, `[controller]`,
//! `[camera]`, `[start]`, `[sim]`.

use fovservo::{
    Classical, ClassicalJacobian, FirstOrder, Intrinsics, Mat2, Metric, NavigationFunction, PlanarCamera,
    Pose2, Pullback, Rig, SecondOrder, Vec2,
};

use super::file::{
    CameraModelSection, ControllerSection, PlantSection, ScalarOrMatrix, ScalarOrPair, ScenarioFile,
};
use super::{Model, ScenarioError};
use crate::closed_loop::{CameraModel, ClosedLoop, Law, Sampling, Settings, Start};
use crate::ode::Tolerances;
use crate::plant::{Arm2, Plant};
use crate::tuning;

/// A validated simulation: everything a run needs.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The true geometry and NF.
    pub model: Model,
    /// The controller's (calibrated) geometry with the same NF.
    pub controller_model: Model,
    /// The plant.
    pub plant: Plant,
    /// The law.
    pub law: Law,
    /// The camera.
    pub camera: CameraModel,
    /// Settings.
    pub settings: Settings,
    /// The starts.
    pub starts: Vec<Start>,
    /// The sampled-data shield, when on.
    pub shield: Option<fovservo::control::Shield>,
}

/// A closed loop for either NF kind.
#[derive(Debug, Clone, Copy)]
pub enum AnyLoop {
    /// Parallel rig with the chain NF.
    Chain(ClosedLoop<fovservo::ChainNf<2>>),
    /// Box NF rig.
    Box(ClosedLoop<fovservo::BoxNf>),
}

impl AnyLoop {
    /// Runs one start.
    ///
    /// # Errors
    /// As [`ClosedLoop::run`].
    pub fn run(
        &self,
        start: Start,
        observer: &mut impl crate::closed_loop::Observer,
    ) -> Result<crate::closed_loop::RunResult, crate::closed_loop::RunError> {
        match self {
            AnyLoop::Chain(l) => l.run(start, observer),
            AnyLoop::Box(l) => l.run(start, observer),
        }
    }

    /// The true rig.
    pub fn rig(&self) -> &Rig {
        match self {
            AnyLoop::Chain(l) => l.truth.rig(),
            AnyLoop::Box(l) => l.truth.rig(),
        }
    }
}

impl Simulation {
    /// The goal image y*.
    pub fn goal_image(&self) -> Vec2 {
        self.model.goal_image().expect("simulations have a rig")
    }

    /// The closed loop.
    pub fn closed_loop(&self) -> AnyLoop {
        let (plant, law, camera, settings, shield) =
            (self.plant, self.law, self.camera, self.settings, self.shield);
        match (self.model, self.controller_model) {
            (Model::ParallelChain(truth), Model::ParallelChain(controller)) => AnyLoop::Chain(ClosedLoop {
                truth,
                controller,
                plant,
                law,
                camera,
                settings,
                shield,
            }),
            (Model::RigBox(truth), Model::RigBox(controller)) => AnyLoop::Box(ClosedLoop {
                truth,
                controller,
                plant,
                law,
                camera,
                settings,
                shield,
            }),
            _ => unreachable!("the calibrated model is built from the true one"),
        }
    }
}

pub(crate) fn err(key: &str, m: impl Into<String>) -> ScenarioError {
    ScenarioError::new(key, m)
}

/// A number as messages print it: plain when short, in exponent form when
/// its decimal expansion would be long (`1e308`, not 309 digits).
pub fn short(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && a != 0.0 && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The largest relative calibration error (the controller believes up to
/// 11 times the true baseline or focal length).
const MAX_RELATIVE_ERROR: f64 = 10.0;

/// A relative calibration error `e` (believed = (1 + e) · true): finite,
/// > −1 and at most [`MAX_RELATIVE_ERROR`]; 0 when absent.
///
/// # Errors
/// A [`ScenarioError`] naming `key`.
pub(crate) fn relative_error(key: &str, e: Option<f64>) -> Result<f64, ScenarioError> {
    let e = e.unwrap_or(0.0);
    if e.is_finite() && e > -1.0 && e <= MAX_RELATIVE_ERROR {
        Ok(e)
    } else {
        Err(err(
            key,
            format!(
                "{} is not allowed: a relative error must be a finite number > −1 and at most {MAX_RELATIVE_ERROR}",
                short(e)
            ),
        ))
    }
}

/// A 2×2 matrix as a scenario file writes it, `[[a, b], [c, d]]`.
fn matrix_text(m: &Mat2) -> String {
    format!(
        "[[{}, {}], [{}, {}]]",
        short(m[(0, 0)]),
        short(m[(0, 1)]),
        short(m[(1, 0)]),
        short(m[(1, 1)])
    )
}

/// The range a key's magnitude must lie in, with its unit: where f64
/// arithmetic stays meaningful for this simulation (no term lost in the
/// cancellation of another, no step below the resolution of t), far wider
/// than any physical set-up. Keys not listed take [`DEFAULT_RANGE`].
fn range_of(key: &str) -> (f64, f64, &'static str) {
    // `plant.links[1]` has the range of `plant.links`.
    let base = key.split('[').next().unwrap_or(key);
    match base {
        "rig.baseline" => (1e-6, 1e6, " m"),
        "rig.intrinsics.focal" | "camera.intrinsics.focal" => (1e-3, 1e7, " px"),
        "rig.intrinsics.width" | "rig.intrinsics.height" | "camera.intrinsics.width" => (1.0, 1e7, " px"),
        "plant.mass" | "plant.masses" => (1e-6, 1e6, " kg"),
        "plant.friction" => (0.0, 1e6, " N s/m"),
        "plant.links" => (1e-3, 1e3, " m"),
        "plant.com" => (0.0, 1e3, " m"),
        "plant.inertia" => (0.0, 1e6, " kg m²"),
        "plant.gravity" => (0.0, 1e4, " m/s²"),
        "start.velocity" => (0.0, 1e3, " m/s"),
        "camera.rate" => (1e-3, 1e5, " Hz"),
        "camera.noise" => (0.0, 1e3, " px"),
        "sim.t_end" => (1e-6, 1e6, " s"),
        "controller.alpha" | "controller.gain" | "controller.damping" => (1e-9, 1e6, ""),
        "controller.speed_limit" => (1e-9, 1e3, " m/s"),
        _ => DEFAULT_RANGE,
    }
}

/// The range of a positive or non-negative key not listed in `range_of`.
const DEFAULT_RANGE: (f64, f64, &str) = (1e-15, 1e9, "");

/// A key's value: finite, > 0 and within the key's range.
pub(crate) fn positive(key: &str, v: f64) -> Result<f64, ScenarioError> {
    let (lo, hi, unit) = range_of(key);
    let lo = if lo > 0.0 { lo } else { DEFAULT_RANGE.0 };
    if v.is_finite() && v > 0.0 && (lo..=hi).contains(&v) {
        Ok(v)
    } else if v.is_finite() && v > 0.0 {
        Err(err(
            key,
            format!(
                "{} is not allowed: it must be from {} to {}{unit} (outside that, f64 arithmetic loses the \
                 simulation's other terms)",
                short(v),
                short(lo),
                short(hi)
            ),
        ))
    } else {
        Err(err(
            key,
            format!("{} is not allowed: it must be a number > 0", short(v)),
        ))
    }
}

/// A key's value: finite, ≥ 0 and at most the key's upper bound.
pub(crate) fn non_negative(key: &str, v: f64) -> Result<f64, ScenarioError> {
    let (_, hi, unit) = range_of(key);
    if v.is_finite() && (0.0..=hi).contains(&v) {
        Ok(v)
    } else if v.is_finite() && v > 0.0 {
        Err(err(
            key,
            format!(
                "{} is not allowed: it must be from 0 to {}{unit} (beyond that, f64 arithmetic loses the \
                 simulation's other terms)",
                short(v),
                short(hi)
            ),
        ))
    } else {
        Err(err(
            key,
            format!("{} is not allowed: it must be a number ≥ 0", short(v)),
        ))
    }
}

/// Checks that every component of a vector key is finite and at most the
/// key's bound in magnitude (gravity, start velocity).
pub(crate) fn bounded_components(key: &str, v: &[f64]) -> Result<(), ScenarioError> {
    let (_, hi, unit) = range_of(key);
    match v.iter().find(|c| !c.is_finite() || c.abs() > hi) {
        Some(&c) if c.is_finite() => Err(err(
            key,
            format!(
                "{} is not allowed: each component must be at most {}{unit} in magnitude (beyond that, \
                 f64 arithmetic loses the controller's terms)",
                short(c),
                short(hi)
            ),
        )),
        Some(&c) => Err(err(
            key,
            format!("{} is not allowed: it must be finite", short(c)),
        )),
        None => Ok(()),
    }
}

fn finite_pair(key: &str, v: &[f64]) -> Result<Vec2, ScenarioError> {
    match v {
        [a, b] if a.is_finite() && b.is_finite() => {
            bounded_components(key, v)?;
            Ok(Vec2::new(*a, *b))
        }
        _ => Err(err(
            key,
            format!("{v:?} is not allowed: it must be two finite numbers [x1, x2]"),
        )),
    }
}

/// Refuses the `[controller]` keys the chosen law does not use, naming the
/// key and what to use instead.
pub(crate) fn reject_unused(c: &ControllerSection) -> Result<(), ScenarioError> {
    const FIRST: &str = "by a first-order law";
    let keys: &[(&str, bool, &str)] = match (c.kind.as_str(), c.order) {
        ("nf", 1) => &[
            (
                "controller.jacobian",
                c.jacobian.is_some(),
                "by the NF controller",
            ),
            (
                "controller.alpha",
                c.alpha.is_some(),
                "by a first-order law (use gain)",
            ),
            ("controller.damping", c.damping.is_some(), FIRST),
            (
                "controller.torque_limit",
                c.torque_limit.is_some(),
                "by a first-order law (use speed_limit)",
            ),
        ],
        ("nf", 2) => &[
            (
                "controller.jacobian",
                c.jacobian.is_some(),
                "by the NF controller",
            ),
            ("controller.metric", c.metric.is_some(), "by a second-order law"),
            (
                "controller.gain",
                c.gain.is_some(),
                "by the second-order NF law (use alpha)",
            ),
            (
                "controller.speed_limit",
                c.speed_limit.is_some(),
                "by a second-order law (use torque_limit)",
            ),
        ],
        ("classical", order) => &[
            ("controller.metric", c.metric.is_some(), "by the classical law"),
            ("controller.barrier", c.barrier.is_some(), "by the classical law"),
            (
                "controller.alpha",
                c.alpha.is_some(),
                "by the classical law (use gain, the λ of eq. 1.1)",
            ),
            (
                "controller.speed_limit",
                c.speed_limit.is_some() && order == 2,
                "by a second-order law (use torque_limit)",
            ),
            ("controller.damping", c.damping.is_some() && order == 1, FIRST),
            (
                "controller.torque_limit",
                c.torque_limit.is_some() && order == 1,
                "by a first-order law (use speed_limit)",
            ),
        ],
        _ => &[],
    };
    match keys.iter().find(|(_, present, _)| *present) {
        Some((key, _, why)) => Err(err(key, format!("is not used {why}; remove it"))),
        None => Ok(()),
    }
}

/// `[start]`: the table, the key the points came from (`start.point` or
/// `start.points`) and the points, each parsed by `parse` (`shape` names
/// one point in messages, e.g. `[x1, x2]`).
pub(crate) fn start_points<'a, T>(
    file: &'a ScenarioFile,
    shape: &str,
    parse: impl Fn(&str, &[f64]) -> Result<T, ScenarioError>,
) -> Result<(&'a super::file::StartSection, &'static str, Vec<T>), ScenarioError> {
    let start = file.start.as_ref().ok_or_else(|| {
        err(
            "start",
            format!("is missing: add [start] with point = {shape} or points = [{shape}, ...]"),
        )
    })?;
    let (key, points) = match (&start.point, &start.points) {
        (Some(p), None) => ("start.point", vec![parse("start.point", p)?]),
        (None, Some(ps)) if !ps.is_empty() => (
            "start.points",
            ps.iter()
                .map(|p| parse("start.points", p))
                .collect::<Result<_, _>>()?,
        ),
        (None, Some(_)) => {
            return Err(err(
                "start.points",
                format!("is empty: give at least one {shape}"),
            ))
        }
        (Some(_), Some(_)) => {
            return Err(err(
                "start.points",
                "give either start.point or start.points, not both",
            ))
        }
        (None, None) => {
            return Err(err(
                "start.point",
                format!("is missing: give point = {shape} or points = [{shape}, ...]"),
            ))
        }
    };
    Ok((start, key, points))
}

/// The first-order NF law of `[controller]` (gain, metric, speed limit,
/// barrier), in any dimension.
pub(crate) fn first_order_law<const N: usize>(c: &ControllerSection) -> Result<FirstOrder<N>, ScenarioError> {
    let gain = positive("controller.gain", c.gain.unwrap_or(1.0))?;
    if let Some(v) = c.speed_limit {
        positive("controller.speed_limit", v)?;
    }
    FirstOrder::<N>::new(gain, metric(c)?, c.speed_limit)
        .map(|l| l.with_barrier(c.barrier.unwrap_or(false)))
        .map_err(|e| {
            err(
                "controller.gain",
                format!(
                    "gain = {gain}, speed_limit = {:?} is not allowed: {e}",
                    c.speed_limit
                ),
            )
        })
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
                 diverges; lower alpha or damping, or raise camera.rate above {:.1} Hz",
                b_max / (2.0 * mass)
            ),
        ));
    }
    Ok(())
}

/// `controller.metric` of a first-order NF law (default identity).
pub(crate) fn metric<const N: usize>(c: &ControllerSection) -> Result<Metric<N>, ScenarioError> {
    match c.metric.as_deref().unwrap_or("identity") {
        "identity" => Ok(Metric::Identity),
        "image" => Ok(Metric::Image),
        other => Err(err(
            "controller.metric",
            format!("\"{other}\" is not allowed: use \"identity\" or \"image\""),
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

/// Pixel intrinsics from `[camera]`, if given.
pub(crate) fn intrinsics(c: Option<&CameraModelSection>) -> Result<Option<Intrinsics>, ScenarioError> {
    let Some(i) = c.and_then(|c| c.intrinsics) else {
        return Ok(None);
    };
    positive("camera.intrinsics.focal", i.focal)?;
    positive("camera.intrinsics.width", i.width)?;
    let principal = i.principal.unwrap_or(0.5 * i.width);
    Intrinsics::new(i.focal, principal, i.width)
        .map(Some)
        .map_err(|e| {
            err(
                "camera.intrinsics",
                format!(
                    "{{ focal = {}, principal = {principal}, width = {} }} is not allowed: {e}",
                    i.focal, i.width
                ),
            )
        })
}

fn build_plant(p: Option<&PlantSection>, order: u8) -> Result<Plant, ScenarioError> {
    let Some(p) = p else {
        return Ok(if order == 1 {
            Plant::Kinematic
        } else {
            Plant::PointMass {
                mass: 1.0,
                friction: 0.0,
                gravity: Vec2::zeros(),
            }
        });
    };
    let arm_only = [
        ("plant.links", p.links.is_some()),
        ("plant.masses", p.masses.is_some()),
        ("plant.com", p.com.is_some()),
        ("plant.inertia", p.inertia.is_some()),
        ("plant.base", p.base.is_some()),
        ("plant.elbow", p.elbow.is_some()),
        ("plant.joint_limits", p.joint_limits.is_some()),
    ];
    let reject = |keys: &[(&str, bool)], kind: &str| -> Result<(), ScenarioError> {
        match keys.iter().find(|(_, present)| *present) {
            Some((k, _)) => Err(err(
                k,
                format!("is not used by plant kind = \"{kind}\"; remove it"),
            )),
            None => Ok(()),
        }
    };
    let plant = match p.kind.as_str() {
        "kinematic" => {
            reject(&arm_only, "kinematic")?;
            reject(
                &[
                    ("plant.mass", p.mass.is_some()),
                    ("plant.friction", p.friction.is_some()),
                    ("plant.gravity", p.gravity.is_some()),
                ],
                "kinematic",
            )?;
            Plant::Kinematic
        }
        "point-mass" => {
            reject(&arm_only, "point-mass")?;
            let gravity = p.gravity.clone().unwrap_or(vec![0.0, 0.0]);
            Plant::PointMass {
                mass: positive("plant.mass", p.mass.unwrap_or(1.0))?,
                friction: non_negative("plant.friction", p.friction.unwrap_or(0.0))?,
                gravity: finite_pair("plant.gravity", &gravity)?,
            }
        }
        "arm2" => {
            reject(
                &[
                    ("plant.mass", p.mass.is_some()),
                    ("plant.friction", p.friction.is_some()),
                ],
                "arm2",
            )?;
            let links = p
                .links
                .ok_or_else(|| err("plant.links", "is missing: [l1, l2], the link lengths [m]"))?;
            let masses = p
                .masses
                .ok_or_else(|| err("plant.masses", "is missing: [m1, m2], the link masses [kg]"))?;
            for (i, &l) in links.iter().enumerate() {
                positive(&format!("plant.links[{i}]"), l)?;
            }
            for (i, &m) in masses.iter().enumerate() {
                positive(&format!("plant.masses[{i}]"), m)?;
            }
            let com = p.com.unwrap_or([0.5 * links[0], 0.5 * links[1]]);
            for (i, &c) in com.iter().enumerate() {
                non_negative(&format!("plant.com[{i}]"), c)?;
            }
            let inertia = p.inertia.unwrap_or([
                masses[0] * links[0].powi(2) / 12.0,
                masses[1] * links[1].powi(2) / 12.0,
            ]);
            for (i, &c) in inertia.iter().enumerate() {
                non_negative(&format!("plant.inertia[{i}]"), c)?;
            }
            let base = p
                .base
                .ok_or_else(|| err("plant.base", "is missing: { x, y, theta }, joint 1 in the world"))?;
            for (n, v) in [("x", base.x), ("y", base.y), ("theta", base.theta)] {
                if !v.is_finite() {
                    return Err(err("plant.base", format!("{n} = {v} must be a finite number")));
                }
            }
            let elbow = match p.elbow.as_deref().unwrap_or("positive") {
                "positive" => 1.0,
                "negative" => -1.0,
                other => {
                    return Err(err(
                        "plant.elbow",
                        format!(
                            "\"{other}\" is not allowed: use \"positive\" or \"negative\" (the sign of q2)"
                        ),
                    ))
                }
            };
            if let Some(l) = p.joint_limits {
                for (i, r) in l.iter().enumerate() {
                    if !(r[0].is_finite() && r[1].is_finite() && r[0] < r[1]) {
                        return Err(err(
                            "plant.joint_limits",
                            format!(
                                "joint {}: {r:?} is not allowed: it must be [min, max] with min < max",
                                i + 1
                            ),
                        ));
                    }
                }
            }
            Plant::Arm(Arm2 {
                links,
                masses,
                com,
                inertia,
                gravity: finite_pair("plant.gravity", p.gravity.as_deref().unwrap_or(&[0.0, 0.0]))?,
                base: Pose2::new(base.theta, base.x, base.y),
                elbow,
                joint_limits: p.joint_limits,
            })
        }
        other => {
            return Err(err(
                "plant.kind",
                format!("\"{other}\" is not a plant kind; use \"kinematic\", \"point-mass\" or \"arm2\""),
            ))
        }
    };
    match (order, plant.order()) {
        (1, 2) => Err(err(
            "controller.order",
            format!("1 (a velocity law) cannot drive plant kind = \"{}\"; use order = 2, or plant kind = \"kinematic\"", p.kind),
        )),
        (2, 1) => Err(err(
            "controller.order",
            "2 (a force law) needs a mechanical plant; use plant kind = \"point-mass\" or \"arm2\", or order = 1",
        )),
        _ => Ok(plant),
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

fn build_law<F: NavigationFunction<2>>(
    c: &ControllerSection,
    phi: &Pullback<F>,
    plant: &Plant,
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
        ("nf", 1) => first_order_law(c).map(Law::NfFirst),
        ("nf", 2) => {
            let alpha = positive("controller.alpha", c.alpha.unwrap_or(1.0))?;
            let damping = matrix(
                "controller.damping",
                c.damping.as_ref().unwrap_or(&ScalarOrMatrix::Scalar(1.0)),
                || critical_damping(phi, plant, |h| h * alpha),
            )?;
            SecondOrder::new(alpha, damping, torque_limit)
                .map(|l| Law::NfSecond(l.with_barrier(c.barrier.unwrap_or(false))))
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
                })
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
        ("nf" | "classical", o) => Err(err("controller.order", format!("{o} is not allowed: use 1 or 2"))),
        (other, _) => Err(err(
            "controller.kind",
            format!("\"{other}\" is not a controller kind; use \"nf\" or \"classical\""),
        )),
    }
}

/// The controller's believed rig: translations scaled by `1 + baseline_error`,
/// camera 2's pose offset by `pose_error`.
fn calibrated_rig(rig: &Rig, cal: &super::file::CalibrationSection) -> Result<Rig, ScenarioError> {
    let scale = 1.0 + relative_error("camera.calibration.baseline_error", cal.baseline_error)?;
    let mut cams = *rig.cameras();
    for (i, cam) in cams.iter_mut().enumerate() {
        let p = cam.cam_from_world;
        let mut theta = p.angle();
        let mut t = p.translation() * scale;
        if i == 1 {
            if let Some(e) = cal.pose_error {
                if !(e.theta.is_finite() && e.tx.is_finite() && e.ty.is_finite())
                    || e.theta.abs() > std::f64::consts::PI
                    || e.tx.abs().max(e.ty.abs()) > 1e3
                {
                    return Err(err(
                        "camera.calibration.pose_error",
                        format!(
                            "{{ theta = {}, tx = {}, ty = {} }} is not allowed: theta must be finite and at most π \
                             [rad] in magnitude, tx and ty at most 1000 [m]",
                            short(e.theta),
                            short(e.tx),
                            short(e.ty)
                        ),
                    ));
                }
                theta += e.theta;
                t += Vec2::new(e.tx, e.ty);
            }
        }
        let pose = if i == 1 && cal.pose_error.is_some() {
            Pose2::new(theta, t[0], t[1])
        } else {
            // Keep the exact rotation of the special rigs.
            let r = p.rotation();
            Pose2::from_cos_sin(r[(0, 0)], r[(1, 0)], t[0], t[1])
        };
        *cam = PlanarCamera::new(pose, cam.fov);
    }
    if cal.baseline_error.is_none() && cal.pose_error.is_none() {
        return Ok(*rig);
    }
    Rig::general(cams[0], cams[1]).map_err(|e| err("camera.calibration", e.to_string()))
}

fn calibrated_model(model: &Model, cal: &super::file::CalibrationSection) -> Result<Model, ScenarioError> {
    let wrap = |e: fovservo::Error| {
        err(
            "camera.calibration",
            format!("the believed rig cannot see the goal: {e}"),
        )
    };
    Ok(match model {
        Model::ParallelChain(p) => {
            Model::ParallelChain(Pullback::new(calibrated_rig(p.rig(), cal)?, *p.image_nf()).map_err(wrap)?)
        }
        Model::RigBox(p) => {
            Model::RigBox(Pullback::new(calibrated_rig(p.rig(), cal)?, *p.image_nf()).map_err(wrap)?)
        }
        Model::ImageChain(_) => *model,
    })
}

fn build_camera(c: Option<&CameraModelSection>) -> Result<CameraModel, ScenarioError> {
    let Some(c) = c else {
        return Ok(CameraModel::default());
    };
    for (key, present) in [
        ("camera.row_offset", c.row_offset.is_some()),
        ("camera.row_tolerance", c.row_tolerance.is_some()),
    ] {
        if present {
            return Err(err(
                key,
                "is for a stereo pair's two rows; remove it for a planar rig",
            ));
        }
    }
    let intrinsics = intrinsics(Some(c))?;
    let focal_scale = 1.0
        + relative_error(
            "camera.calibration.focal_error",
            c.calibration.and_then(|k| k.focal_error),
        )?;
    let sampling =
        match c.rate {
            None => {
                for (k, present) in [
                    ("camera.latency", c.latency.is_some()),
                    ("camera.noise", c.noise.is_some()),
                    ("camera.quantize", c.quantize.is_some()),
                ] {
                    if present {
                        return Err(err(k, "needs a sampled camera: set camera.rate [Hz]"));
                    }
                }
                None
            }
            Some(rate) => {
                let rate = positive("camera.rate", rate)?;
                let noise = non_negative("camera.noise", c.noise.unwrap_or(0.0))?;
                let quantize = c.quantize.unwrap_or(false);
                if (noise > 0.0 || quantize) && intrinsics.is_none() {
                    return Err(err(
                    if quantize { "camera.quantize" } else { "camera.noise" },
                    "pixel noise and quantization need camera.intrinsics = { focal, principal, width } [px]",
                ));
                }
                Some(Sampling {
                    rate,
                    latency: c.latency.unwrap_or(0) as usize,
                    noise_px: noise,
                    quantize,
                })
            }
        };
    Ok(CameraModel {
        sampling,
        intrinsics,
        focal_scale,
        ..CameraModel::default()
    })
}

/// The most integration steps `t_end / max_step` allows (a run of 10⁸ steps
/// takes minutes; more would look like a hang).
const MAX_STEPS: f64 = 1e8;
/// The most camera frames a run may take (`t_end · rate`).
const MAX_FRAMES: f64 = 1e8;
/// The most frames of latency (each held in a buffer).
const MAX_LATENCY: usize = 10_000;

/// Checks a sampled camera against the run's length: a bounded number of
/// frames, a bounded latency, and a first measurement before `t_end`.
///
/// # Errors
/// A [`ScenarioError`] naming `camera.rate` or `camera.latency`.
pub(crate) fn check_camera_timing(rate: f64, latency: usize, t_end: f64) -> Result<(), ScenarioError> {
    if t_end * rate > MAX_FRAMES {
        return Err(err(
            "camera.rate",
            format!(
                "{} Hz is not allowed with sim.t_end = {} s: it makes {} frames, more than 10⁸; lower the rate or t_end",
                short(rate),
                short(t_end),
                short((t_end * rate).floor())
            ),
        ));
    }
    if latency > MAX_LATENCY {
        return Err(err(
            "camera.latency",
            format!("{latency} frames is not allowed: at most {MAX_LATENCY}"),
        ));
    }
    if latency > 0 && latency as f64 / rate >= t_end {
        return Err(err(
            "camera.latency",
            format!(
                "{latency} frames at {} Hz delay every measurement by {} s, not less than sim.t_end = {} s: \
                 the controller would never see a frame; lower the latency or raise the rate",
                short(rate),
                short(latency as f64 / rate),
                short(t_end)
            ),
        ));
    }
    Ok(())
}

/// `controller.alpha_per_start`: a relative margin in [0, 10], NF second order only.
fn alpha_per_start(file: &ScenarioFile) -> Result<Option<f64>, ScenarioError> {
    let Some(c) = file.controller.as_ref() else {
        return Ok(None);
    };
    let Some(margin) = c.alpha_per_start else {
        return Ok(None);
    };
    if c.kind != "nf" || c.order != 2 {
        return Err(err(
            "controller.alpha_per_start",
            "is not used by this controller (only the second-order NF law, kind = \"nf\", order = 2, has an \
             energy certificate); remove it",
        ));
    }
    if !(margin.is_finite() && (0.0..=10.0).contains(&margin)) {
        return Err(err(
            "controller.alpha_per_start",
            format!(
                "{} is not allowed: it is the relative margin of the raised α over the least certifying one, \
                 a number from 0 to 10 (for example 0.05)",
                short(margin)
            ),
        ));
    }
    Ok(Some(margin))
}

pub(crate) fn build_settings(file: &ScenarioFile) -> Result<Settings, ScenarioError> {
    let d = Settings {
        alpha_per_start: alpha_per_start(file)?,
        ..Settings::default()
    };
    let Some(s) = file.sim else { return Ok(d) };
    let t_end = positive("sim.t_end", s.t_end.unwrap_or(d.t_end))?;
    let sample_dt = positive("sim.sample_dt", s.sample_dt.unwrap_or(d.sample_dt))?;
    if t_end / sample_dt > 1e7 {
        return Err(err(
            "sim.sample_dt",
            format!("{sample_dt} gives more than 10⁷ trace rows up to t_end = {t_end}; use a larger one"),
        ));
    }
    let max_step = positive("sim.max_step", s.max_step.unwrap_or(d.ode.h_max))?;
    if t_end / max_step > MAX_STEPS {
        return Err(err(
            "sim.max_step",
            format!(
                "{} s is not allowed: it allows more than 10⁸ steps up to t_end = {} s; make it at least {} s",
                short(max_step),
                short(t_end),
                short(t_end / MAX_STEPS)
            ),
        ));
    }
    Ok(Settings {
        t_end,
        sample_dt,
        stop_on_goal: s.stop_on_goal.unwrap_or(d.stop_on_goal),
        goal_tolerance: positive("sim.goal_tolerance", s.goal_tolerance.unwrap_or(d.goal_tolerance))?,
        speed_tolerance: positive(
            "sim.speed_tolerance",
            s.speed_tolerance.unwrap_or(d.speed_tolerance),
        )?,
        ode: Tolerances {
            rtol: positive("sim.rtol", s.rtol.unwrap_or(d.ode.rtol))?,
            atol: positive("sim.atol", s.atol.unwrap_or(d.ode.atol))?,
            h_max: max_step,
        },
        seed: s.seed.unwrap_or(d.seed),
        alpha_per_start: d.alpha_per_start,
    })
}

/// Refuses an arm whose elbow branch does not cover the safe set away from
/// its singularities (q2 = 0, π) and within its joint limits (DESIGN: the
/// forward kinematics must be a diffeomorphism onto the safe set).
/// Builds the simulation part of a scenario.
pub(crate) fn build(file: &ScenarioFile, model: &Model) -> Result<Simulation, ScenarioError> {
    let controller = file.controller.as_ref().ok_or_else(|| {
        err(
            "controller",
            "is missing: add a [controller] table with kind = \"nf\" | \"classical\" and order = 1 | 2",
        )
    })?;
    let plant = build_plant(file.plant.as_ref(), controller.order)?;
    let camera = build_camera(file.camera.as_ref())?;
    let cal = file
        .camera
        .as_ref()
        .and_then(|c| c.calibration)
        .unwrap_or_default();
    let controller_model = calibrated_model(model, &cal)?;
    if let Plant::Arm(arm) = &plant {
        super::arm::check_arm(arm, model)?;
        if camera.sampling.is_some() {
            return Err(err(
                "camera.rate",
                "a sampled camera with an arm is refused: the sampled-data shield covers a point and a point mass \
                 (the held motion of an arm's feature is not a parabola it can check), and without it a held \
                 command can carry the feature out of view; use a continuous camera (remove camera.rate) or \
                 plant.kind = \"point-mass\"",
            ));
        }
    }
    let law = match model {
        Model::ParallelChain(p) => build_law(controller, p, &plant)?,
        Model::RigBox(p) => build_law(controller, p, &plant)?,
        Model::ImageChain(_) => {
            return Err(err(
                "rig",
                "is missing: a simulation needs a [rig] (the cameras) as well as the NF",
            ))
        }
    };
    let settings = build_settings(file)?;
    if let Some(s) = camera.sampling {
        check_camera_timing(s.rate, s.latency, settings.t_end)?;
    }
    let (start, key, points) = start_points(file, "[x1, x2]", finite_pair)?;
    let velocity = finite_pair("start.velocity", start.velocity.as_deref().unwrap_or(&[0.0, 0.0]))?;
    if controller.order == 1 && velocity != Vec2::zeros() {
        return Err(err(
            "start.velocity",
            "a first-order (kinematic) plant has no start velocity; remove it or use order = 2",
        ));
    }
    let allow_uncertified = start.allow_uncertified.unwrap_or(false);
    for (i, x) in points.iter().enumerate() {
        let which = if points.len() > 1 {
            format!("start {i}: ")
        } else {
            String::new()
        };
        let rig = model.rig().expect("simulations have a rig");
        rig.visibility(*x).map_err(|u| {
            err(
                key,
                format!("{which}[{:?}, {:?}] is not visible: {u}", x[0], x[1]),
            )
        })?;
        let nf_ok = match model {
            Model::ParallelChain(p) => p.value(*x).map(|_| ()),
            Model::RigBox(p) => p.value(*x).map(|_| ()),
            Model::ImageChain(_) => Ok(()),
        };
        if let Err(e) = nf_ok {
            if controller.kind == "nf" {
                return Err(err(
                    key,
                    format!(
                        "{which}[{:?}, {:?}] is outside the safe set: {}",
                        x[0],
                        x[1],
                        model.explain(&e)
                    ),
                ));
            }
        }
        if let (Law::NfSecond(l), Some(q)) = (law, plant.configuration(*x)) {
            let qd = plant
                .configuration_velocity(q, velocity)
                .unwrap_or_else(Vec2::zeros);
            let cert = match model {
                Model::ParallelChain(p) => l.certificate(p, &plant, q, qd),
                Model::RigBox(p) => l.certificate(p, &plant, q, qd),
                Model::ImageChain(_) => unreachable!(),
            }
            .map_err(|e| err(key, e.to_string()))?;
            if !cert.holds() && !allow_uncertified {
                if velocity.norm() == 0.0 {
                    return Err(err(
                        key,
                        format!(
                            "{which}[{}, {}] has φ = {:.6}: at rest E(0) = αφ must be < α, so the start must lie \
                             strictly inside the safe set, off its boundary",
                            x[0], x[1], cert.phi
                        ),
                    ));
                }
                let dir_q = plant.configuration_velocity(q, velocity).unwrap_or(velocity);
                let vmax_q = match model {
                    Model::ParallelChain(p) => l.max_safe_speed(p, &plant, q, dir_q),
                    Model::RigBox(p) => l.max_safe_speed(p, &plant, q, dir_q),
                    Model::ImageChain(_) => unreachable!(),
                }
                .unwrap_or(0.0);
                let vmax = vmax_q * (plant.feature_jacobian(q) * dir_q.normalize()).norm();
                return Err(err(
                    "start.velocity",
                    format!(
                        "{which}the energy certificate fails: E(0) = αφ + ½q̇ᵀMq̇ = {:.6} ≥ α = {:.6}, so the point \
                         is not guaranteed to stay in view. In this direction the largest certified start speed \
                         is {vmax:.6} m/s (given {:.6}); lower the speed, raise alpha, or set \
                         start.allow_uncertified = true to run it anyway",
                        cert.energy,
                        cert.level,
                        velocity.norm()
                    ),
                ));
            }
        }
        if let Plant::Arm(_) = plant {
            if plant.configuration(*x).is_none() {
                return Err(err(
                    key,
                    format!("{which}the arm cannot reach [{}, {}]", x[0], x[1]),
                ));
            }
        }
    }
    let starts = points
        .into_iter()
        .map(|point| Start { point, velocity })
        .collect();
    if let (Plant::PointMass { mass, .. }, Some(sampling)) = (&plant, camera.sampling) {
        let damping = match law {
            Law::NfSecond(l) => Some(l.damping()),
            Law::ClassicalForce { damping, .. } => Some(damping),
            _ => None,
        };
        if let Some(b) = damping {
            check_held_damping(&b, *mass, sampling.rate)?;
        }
    }
    let shield = build_shield(controller, &law, &plant, &camera)?;
    Ok(Simulation {
        model: *model,
        controller_model,
        plant,
        law,
        camera,
        settings,
        starts,
        shield,
    })
}

/// The measurement error bound per image coordinate: 3σ/f of noise plus
/// half a pixel of quantization [normalised units].
pub fn measurement_error_bound(camera: &CameraModel) -> f64 {
    match (camera.sampling, camera.intrinsics) {
        (Some(s), Some(k)) => 3.0 * s.noise_px / k.focal + if s.quantize { 0.5 / k.focal } else { 0.0 },
        _ => 0.0,
    }
}

fn build_shield(
    c: &ControllerSection,
    law: &Law,
    plant: &Plant,
    camera: &CameraModel,
) -> Result<Option<fovservo::control::Shield>, ScenarioError> {
    let first_order = matches!(law, Law::NfFirst(_) | Law::ClassicalVelocity(_));
    let point_mass_nf = matches!(law, Law::NfSecond(_)) && matches!(plant, Plant::PointMass { .. });
    let default_on = (matches!(law, Law::NfFirst(_)) || point_mass_nf) && camera.sampling.is_some();
    if matches!(law, Law::NfSecond(l) if l.barrier()) && camera.sampling.is_some() {
        // The shield's exact check covers each held force, but not the next
        // frame: the barrier's level α ψ(1) ≈ 16 α admits speeds that no held
        // force can turn within a frame (docs/sampled.md).
        return Err(err(
            "controller.barrier",
            "is not allowed for a second-order law with a sampled camera: the shield checks each held force \
             exactly, but the barrier's energy level (16 α) admits speeds that no force held for a frame can \
             turn (sampled-point-mass with an exact camera: 76 of 10000 starts at rest left the view, each after \
             a frame with no safe command); use it with a continuous camera, or barrier = false",
        ));
    }
    let on = c.shield.unwrap_or(default_on);
    if !on {
        if c.shield_margin.is_some() {
            // The same rule as for a stereo scenario: a key that cannot
            // apply is refused, whatever its value.
            return Err(err(
                "controller.shield_margin",
                "is not used without the shield (shield = false, or a continuous camera); remove it",
            ));
        }
        return Ok(None);
    }
    if !first_order && !point_mass_nf {
        return Err(err(
            "controller.shield",
            "the sampled-data shield covers first-order laws and the NF law on a point mass; remove it or set shield = false",
        ));
    }
    let Some(sampling) = camera.sampling else {
        return Err(err(
            "controller.shield",
            "the shield acts on a sampled camera; set camera.rate [Hz], or remove shield (continuous time needs none)",
        ));
    };
    let error = measurement_error_bound(camera);
    // Default margin: one error bound (the corners of the error box are
    // checked already; this keeps a little room besides).
    let margin = non_negative("controller.shield_margin", c.shield_margin.unwrap_or(error))?;
    fovservo::control::Shield::new(1.0 / sampling.rate, error, margin)
        .map(Some)
        .map_err(|e| {
            err(
                "controller.shield_margin",
                format!("{margin} is not allowed: {e}"),
            )
        })
}
