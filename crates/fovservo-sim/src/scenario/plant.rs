//! `[plant]`: what the law drives. Planar rigs take a kinematic point, a
//! point mass or the 2-link arm; the stereo pair a kinematic point or a
//! point mass in 3-D.

use fovservo::stereo::Vec3;
use fovservo::{Pose2, Vec2};

use super::file::{PlantSection, ScenarioFile};
use super::values::{err, non_negative, positive, required, short, unused_any, vector};
use super::ScenarioError;
use crate::plant::{Arm2, Plant, PlantModel, StereoPlant};

pub(crate) fn planar_plant(p: Option<&PlantSection>, order: u8) -> Result<Plant, ScenarioError> {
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
    let arm_only = arm_keys(p);
    let reject = |keys: &[(&str, bool)], kind: &str| unused_any(keys, &format!("by plant kind = \"{kind}\""));
    let plant = match p.kind.as_str() {
        "kinematic" => {
            reject(&arm_only, "kinematic")?;
            reject(&point_mass_keys(p), "kinematic")?;
            Plant::Kinematic
        }
        "point-mass" => {
            reject(&arm_only, "point-mass")?;
            let gravity = p.gravity.clone().unwrap_or(vec![0.0, 0.0]);
            let (mass, friction) = friction_and_mass(p.mass, p.friction)?;
            Plant::PointMass {
                mass,
                friction,
                gravity: vector::<2>("plant.gravity", &gravity)?,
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
            let links = required("plant.links", p.links, "[l1, l2], the link lengths [m]")?;
            let masses = required("plant.masses", p.masses, "[m1, m2], the link masses [kg]")?;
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
                gravity: vector::<2>("plant.gravity", p.gravity.as_deref().unwrap_or(&[0.0, 0.0]))?,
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

pub(crate) fn stereo_plant(file: &ScenarioFile, order: u8) -> Result<StereoPlant, ScenarioError> {
    let Some(p) = &file.plant else {
        return Ok(if order == 1 {
            StereoPlant::Kinematic
        } else {
            StereoPlant::PointMass {
                mass: 1.0,
                friction: 0.0,
                gravity: Vec3::zeros(),
            }
        });
    };
    unused_any(&arm_keys(p), "by a stereo scenario (the arm is planar)")?;
    let plant = match p.kind.as_str() {
        "kinematic" => {
            unused_any(&point_mass_keys(p), "by plant kind = \"kinematic\"")?;
            StereoPlant::Kinematic
        }
        "point-mass" => {
            let (mass, friction) = friction_and_mass(p.mass, p.friction)?;
            StereoPlant::PointMass {
                mass,
                friction,
                gravity: vector::<3>("plant.gravity", p.gravity.as_deref().unwrap_or(&[0.0, 0.0, 0.0]))?,
            }
        }
        "arm2" => {
            return Err(err(
                "plant.kind",
                "\"arm2\" is planar; a stereo scenario takes \"kinematic\" or \"point-mass\"",
            ))
        }
        other => {
            return Err(err(
                "plant.kind",
                format!("\"{other}\" is not a plant kind; use \"kinematic\" or \"point-mass\""),
            ))
        }
    };
    if plant.order() != order {
        return Err(err(
            "controller.order",
            format!(
                "{order} does not fit plant kind = \"{}\": a kinematic plant takes order = 1, a point mass order = 2",
                p.kind
            ),
        ));
    }
    Ok(plant)
}

/// The keys only the 2-link arm takes, and whether each is set.
/// The keys of a point mass (refused for a kinematic plant), and whether each is given.
fn point_mass_keys(p: &PlantSection) -> [(&'static str, bool); 3] {
    [
        ("plant.mass", p.mass.is_some()),
        ("plant.friction", p.friction.is_some()),
        ("plant.gravity", p.gravity.is_some()),
    ]
}

fn arm_keys(p: &PlantSection) -> [(&'static str, bool); 7] {
    [
        ("plant.links", p.links.is_some()),
        ("plant.masses", p.masses.is_some()),
        ("plant.com", p.com.is_some()),
        ("plant.inertia", p.inertia.is_some()),
        ("plant.base", p.base.is_some()),
        ("plant.elbow", p.elbow.is_some()),
        ("plant.joint_limits", p.joint_limits.is_some()),
    ]
}

/// The fastest velocity decay `plant.friction / plant.mass` \[1/s\] a point
/// mass may have: an explicit integrator needs steps shorter than the time
/// constant mass / friction, so beyond this every start would take more
/// steps than a run's budget ([`crate::closed_loop::step_budget`]).
pub(crate) const MAX_FRICTION_RATE: f64 = 1e4;

/// A point mass's mass and friction, each in range, and their ratio too.
///
/// # Errors
/// A [`ScenarioError`] naming `plant.friction`.
fn friction_and_mass(mass: Option<f64>, friction: Option<f64>) -> Result<(f64, f64), ScenarioError> {
    let mass = positive("plant.mass", mass.unwrap_or(1.0))?;
    let friction = non_negative("plant.friction", friction.unwrap_or(0.0))?;
    if friction / mass > MAX_FRICTION_RATE {
        return Err(err(
            "plant.friction",
            format!(
                "{} N s/m with plant.mass = {} kg is not allowed: the velocity would decay at friction / mass = {}/s, \
                 faster than an explicit integrator can follow; friction / mass must be at most {}/s \
                 (raise plant.mass or lower plant.friction)",
                short(friction),
                short(mass),
                short(friction / mass),
                short(MAX_FRICTION_RATE)
            ),
        ));
    }
    Ok((mass, friction))
}
