//! `[start]`: the start points and velocity, checked against the rig's
//! view, the NF's safe set and (second-order NF law) the energy
//! certificate.

use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::Vec2;

use super::file::{ControllerSection, ScenarioFile, StartSection};
use super::model::Model;

use super::values::{err, vector};
use super::ScenarioError;
use crate::closed_loop::{Law, Start};
use crate::plant::{Plant, PlantModel, StereoPlant};

/// `[start]`: the table, the key the points came from (`start.point` or
/// `start.points`) and the points, each parsed by `parse` (`shape` names
/// one point in messages, e.g. `[x1, x2]`).
pub(crate) fn start_points<'a, T>(
    file: &'a ScenarioFile,
    shape: &str,
    parse: impl Fn(&str, &[f64]) -> Result<T, ScenarioError>,
) -> Result<(&'a StartSection, &'static str, Vec<T>), ScenarioError> {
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

/// The starts of a planar scenario: visible, inside the NF's safe set for
/// an NF law, reachable by an arm, certified for the second-order NF law
/// (unless `allow_uncertified`).
pub(crate) fn planar_starts(
    file: &ScenarioFile,
    model: &Model,
    controller: &ControllerSection,
    plant: &Plant,
    law: &Law,
) -> Result<Vec<Start>, ScenarioError> {
    let (start, key, points) = start_points(file, "[x1, x2]", vector::<2>)?;
    let velocity = vector::<2>("start.velocity", start.velocity.as_deref().unwrap_or(&[0.0, 0.0]))?;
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
                Model::ParallelChain(p) => l.certificate(p, plant, q, qd),
                Model::RigBox(p) => l.certificate(p, plant, q, qd),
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
                    Model::ParallelChain(p) => l.max_safe_speed(p, plant, q, dir_q),
                    Model::RigBox(p) => l.max_safe_speed(p, plant, q, dir_q),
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
    Ok(points
        .into_iter()
        .map(|point| Start { point, velocity })
        .collect())
}

/// The starts of a stereo scenario, checked as the planar ones.
pub(crate) fn stereo_starts(
    file: &ScenarioFile,
    phi: &StereoPullback,
    plant: &StereoPlant,
    law: &Law<3>,
) -> Result<Vec<Start<3>>, ScenarioError> {
    let (start, key, points) = start_points(file, "[x, y, z]", vector::<3>)?;
    let velocity = vector::<3>(
        "start.velocity",
        start.velocity.as_deref().unwrap_or(&[0.0, 0.0, 0.0]),
    )?;
    if plant.order() == 1 && velocity != Vec3::zeros() {
        return Err(err(
            "start.velocity",
            "a first-order (kinematic) plant has no start velocity; remove it or use order = 2",
        ));
    }
    let allow_uncertified = start.allow_uncertified.unwrap_or(false);
    let nf_law = matches!(law, Law::NfFirst(_) | Law::NfSecond(_));
    for (i, x) in points.iter().enumerate() {
        let which = if points.len() > 1 {
            format!("start {i}: ")
        } else {
            String::new()
        };
        phi.rig().visibility(*x).map_err(|u| {
            err(
                key,
                format!("{which}[{}, {}, {}] is not visible: {u}", x[0], x[1], x[2]),
            )
        })?;
        let value = phi.value(*x);
        if let (Err(e), true) = (&value, nf_law) {
            return Err(err(
                key,
                format!(
                    "{which}[{}, {}, {}] is outside the safe set: {}",
                    x[0],
                    x[1],
                    x[2],
                    super::model::violation(phi.image_nf(), e)
                ),
            ));
        }
        if let (Law::NfSecond(l), Ok(p)) = (law, value) {
            let cert = l.certificate_from(p, 0.5 * plant.mass() * velocity.norm_squared());
            if !cert.holds() && !allow_uncertified {
                let vmax = (2.0 * (cert.level - l.alpha() * l.potential(p)) / plant.mass())
                    .max(0.0)
                    .sqrt();
                return Err(err(
                    "start.velocity",
                    format!(
                        "{which}the energy certificate fails: E(0) = αφ + ½m‖v‖² = {:.6} ≥ α = {:.6}, so the point \
                         is not guaranteed to stay in view. The largest certified start speed there is {vmax:.6} m/s \
                         (given {:.6}); lower the speed, raise alpha, or set start.allow_uncertified = true",
                        cert.energy,
                        cert.level,
                        velocity.norm()
                    ),
                ));
            }
        }
    }
    Ok(points
        .into_iter()
        .map(|point| Start { point, velocity })
        .collect())
}
