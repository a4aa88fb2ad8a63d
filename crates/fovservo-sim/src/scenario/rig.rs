//! `[rig]`: the cameras. Planar rigs (parallel, orthogonal, general) and
//! the rectified stereo pair; `kind` selects.

use fovservo::stereo::{StereoRig, Vec3};
use fovservo::{Fov, PlanarCamera, Pose2, Rig};

use super::file::RigSection;
use super::values::{core_err, err, pair, positive, required, unused};
use super::ScenarioError;

fn fov(key: &str, v: &[f64]) -> Result<Fov, ScenarioError> {
    let [lo, hi] = pair(key, v, "[y_min, y_max] (two numbers, y_min < y_max)")?;
    Fov::new(lo, hi).map_err(|e| core_err(key, format!("{v:?}"), e))
}

pub(crate) fn planar_rig(r: &RigSection, from_pixels: Option<Fov>) -> Result<Rig, ScenarioError> {
    let only = |key: &str, present: bool, kind: &str| unused(key, present, &format!("by kind = \"{kind}\""));
    only("rig.rows", r.rows.is_some(), &r.kind)?;
    only("rig.intrinsics", r.intrinsics.is_some(), &r.kind)?;
    only("rig.pose", r.pose.is_some(), &r.kind)?;
    match r.kind.as_str() {
        "parallel" | "orthogonal" => {
            only("rig.camera", r.camera.is_some(), &r.kind)?;
            let baseline = baseline(r)?;
            let pixel_fov = from_pixels.map(|f| vec![f.min(), f.max()]);
            let fov_v = r.fov.as_deref().or(pixel_fov.as_deref()).ok_or_else(|| {
                ScenarioError::new(
                    "rig.fov",
                    "is missing: [y_min, y_max] of both cameras (or give camera.intrinsics, from which it follows)",
                )
            })?;
            let f = fov("rig.fov", fov_v)?;
            if let (Some(p), Some(_)) = (from_pixels, &r.fov) {
                if (p.min() - f.min()).abs() > 1e-9 || (p.max() - f.max()).abs() > 1e-9 {
                    return Err(ScenarioError::new(
                        "rig.fov",
                        format!(
                            "{fov_v:?} disagrees with camera.intrinsics, which give [{}, {}]; remove rig.fov or make them agree",
                            p.min(),
                            p.max()
                        ),
                    ));
                }
            }
            let rig = if r.kind == "parallel" {
                Rig::parallel(baseline, f)
            } else {
                if f.min() <= -1.0 || f.max() >= 1.0 {
                    return Err(ScenarioError::new(
                        "rig.fov",
                        format!(
                            "{fov_v:?} is not allowed for the orthogonal rig: both limits must lie in (-1, 1), \
                             or the line through both pinholes (where Dc is singular) is in view (§2.2)"
                        ),
                    ));
                }
                Rig::orthogonal(baseline, f)
            };
            rig.map_err(|e| core_err("rig.baseline", baseline, e))
        }
        "general" => {
            only("rig.baseline", r.baseline.is_some(), "general")?;
            only("rig.fov", r.fov.is_some(), "general")?;
            let cams = r.camera.as_deref().unwrap_or(&[]);
            if cams.len() != 2 {
                return Err(ScenarioError::new(
                    "rig.camera",
                    format!(
                        "has {} [[rig.camera]] tables; kind = \"general\" needs exactly two, camera 1 first",
                        cams.len()
                    ),
                ));
            }
            let mut built = [PlanarCamera::new(Pose2::identity(), Fov::new(-1.0, 1.0).expect("valid")); 2];
            for (i, c) in cams.iter().enumerate() {
                let p = c.cam_from_world;
                for (name, v) in [("theta", p.theta), ("tx", p.tx), ("ty", p.ty)] {
                    if !v.is_finite() {
                        return Err(ScenarioError::new(
                            "rig.camera.cam_from_world",
                            format!("camera {}: {name} = {v} must be a finite number", i + 1),
                        ));
                    }
                }
                let f = fov("rig.camera.fov", &c.fov).map_err(|e| ScenarioError {
                    message: format!("camera {}: {}", i + 1, e.message),
                    ..e
                })?;
                built[i] = PlanarCamera::new(Pose2::new(p.theta, p.tx, p.ty), f);
            }
            Rig::general(built[0], built[1]).map_err(|e| {
                ScenarioError::new("rig.camera", format!("the two cameras do not make a rig: {e}"))
            })
        }
        "stereo" => Err(ScenarioError::new(
            "rig.kind",
            "\"stereo\" is a 3-D scenario: load it with fovservo_sim::AnyScenario (the command line does)",
        )),
        other => Err(ScenarioError::new(
            "rig.kind",
            format!(
                "\"{other}\" is not a rig kind; use \"parallel\", \"orthogonal\", \"general\" or \"stereo\""
            ),
        )),
    }
}

fn limits(key: &str, v: &[f64], what: &str) -> Result<Fov, ScenarioError> {
    match v {
        [lo, hi] => Fov::new(*lo, *hi).map_err(|e| err(key, format!("{v:?} is not allowed: {e}"))),
        _ => Err(err(
            key,
            format!(
                "{v:?} has {} numbers; it must be {what} (two numbers, lower < upper)",
                v.len()
            ),
        )),
    }
}

/// `rig.baseline`: required, > 0 and in range, for either rig.
fn baseline(r: &RigSection) -> Result<f64, ScenarioError> {
    let baseline = required(
        "rig.baseline",
        r.baseline,
        "the distance δ between the pinholes [m], a number > 0",
    )?;
    positive("rig.baseline", baseline)
}

/// The rig of a stereo `[rig]` table.
pub(crate) fn stereo_rig(r: &RigSection) -> Result<StereoRig, ScenarioError> {
    unused(
        "rig.camera",
        r.camera.is_some(),
        "by kind = \"stereo\" (the pair is rectified)",
    )?;
    let baseline = baseline(r)?;
    let from_pixels = match r.intrinsics {
        None => None,
        Some(k) => {
            let f = positive("rig.intrinsics.focal", k.focal)?;
            let w = positive("rig.intrinsics.width", k.width)?;
            let h = positive("rig.intrinsics.height", k.height)?;
            let [cx, cy] = k.principal.unwrap_or([0.5 * w, 0.5 * h]);
            if !(cx.is_finite() && cy.is_finite() && cx > 0.0 && cx < w && cy > 0.0 && cy < h) {
                return Err(err(
                    "rig.intrinsics.principal",
                    format!("[{cx}, {cy}] is not allowed: it must lie inside the {w} × {h} image"),
                ));
            }
            Some((
                Fov::new(-cx / f, (w - cx) / f).map_err(|e| err("rig.intrinsics", e.to_string()))?,
                Fov::new(-cy / f, (h - cy) / f).map_err(|e| err("rig.intrinsics", e.to_string()))?,
            ))
        }
    };
    let pick = |key: &str, given: Option<&Vec<f64>>, pixels: Option<Fov>, what: &str| match (given, pixels) {
        (Some(v), Some(p)) => {
            let f = limits(key, v, what)?;
            if (f.min() - p.min()).abs() > 1e-9 || (f.max() - p.max()).abs() > 1e-9 {
                return Err(err(
                        key,
                        format!(
                            "{v:?} disagrees with rig.intrinsics, which give [{}, {}]; remove {key} or make them agree",
                            p.min(),
                            p.max()
                        ),
                    ));
            }
            Ok(f)
        }
        (Some(v), None) => limits(key, v, what),
        (None, Some(p)) => Ok(p),
        (None, None) => Err(err(
            key,
            format!("is missing: {what} (or give rig.intrinsics, from which it follows)"),
        )),
    };
    let columns = pick(
        "rig.fov",
        r.fov.as_ref(),
        from_pixels.map(|p| p.0),
        "[u_min, u_max], the normalised column limits",
    )?;
    let rows = pick(
        "rig.rows",
        r.rows.as_ref(),
        from_pixels.map(|p| p.1),
        "[v_min, v_max], the normalised row limits",
    )?;
    let rig = StereoRig::new(baseline, columns, rows).map_err(|e| err("rig.baseline", e.to_string()))?;
    match r.pose {
        None => Ok(rig),
        Some(p) => {
            let [roll, pitch, yaw] = p.rotation.unwrap_or([0.0; 3]);
            let all = p
                .position
                .iter()
                .chain(&[roll, pitch, yaw])
                .all(|v| v.is_finite());
            if !all {
                return Err(err(
                    "rig.pose",
                    format!(
                        "{{ position = {:?}, rotation = {:?} }} is not allowed: position and rotation must be finite numbers",
                        p.position,
                        [roll, pitch, yaw]
                    ),
                ));
            }
            let r = nalgebra::Rotation3::from_euler_angles(roll, pitch, yaw).into_inner();
            rig.with_pose(r, Vec3::from(p.position))
                .map_err(|e| err("rig.pose", e.to_string()))
        }
    }
}
