//! `[camera]`: continuous or sampled, pixels, noise, rounding, the stereo
//! pair's rows, and what the controller believes (`[camera.calibration]`).

use fovservo::stereo::StereoPullback;
use fovservo::{Intrinsics, PlanarCamera, Pose2, Pullback, Rig, Vec2};

use super::file::{CalibrationSection, CameraModelSection, ScenarioFile};
use super::model::Model;
use super::values::{err, non_negative, positive, relative_error, short, unused};
use super::ScenarioError;
use crate::closed_loop::{CameraModel, Sampling};
use crate::stereo::closed_loop::StereoCamera;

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

pub(crate) fn planar_camera(c: Option<&CameraModelSection>) -> Result<CameraModel, ScenarioError> {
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

/// The controller's believed rig: translations scaled by `1 + baseline_error`,
/// camera 2's pose offset by `pose_error`.
fn calibrated_rig(rig: &Rig, cal: &CalibrationSection) -> Result<Rig, ScenarioError> {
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

pub(crate) fn calibrated_model(model: &Model, cal: &CalibrationSection) -> Result<Model, ScenarioError> {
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

/// The measurement error bound per image coordinate: 3σ/f of noise plus
/// half a pixel of quantization [normalised units].
pub fn measurement_error_bound(camera: &CameraModel) -> f64 {
    match (camera.sampling, camera.intrinsics) {
        (Some(s), Some(k)) => 3.0 * s.noise_px / k.focal + if s.quantize { 0.5 / k.focal } else { 0.0 },
        _ => 0.0,
    }
}

/// What the controller believes: `[camera.calibration] baseline_error`
/// (believed δ = (1 + e) δ) and `focal_error` (believed f = (1 + e) f).
pub(crate) fn stereo_calibrated(
    file: &ScenarioFile,
    phi: &StereoPullback,
) -> Result<(StereoPullback, f64), ScenarioError> {
    let Some(cal) = file.camera.as_ref().and_then(|c| c.calibration) else {
        return Ok((*phi, 1.0));
    };
    unused(
        "camera.calibration.pose_error",
        cal.pose_error.is_some(),
        "by a stereo scenario (it is camera 2's planar pose)",
    )?;
    let e = relative_error("camera.calibration.baseline_error", cal.baseline_error)?;
    let baseline = (1.0 + e) * phi.rig().baseline();
    let focal_scale = 1.0 + relative_error("camera.calibration.focal_error", cal.focal_error)?;
    let believed = phi
        .rig()
        .with_baseline(baseline)
        .map_err(|e| err("camera.calibration.baseline_error", e.to_string()))?;
    let controller = StereoPullback::new(believed, *phi.image_nf()).map_err(|e| {
        err(
            "camera.calibration",
            format!("the believed rig does not see the goal: {e}"),
        )
    })?;
    Ok((controller, focal_scale))
}

/// The sampled camera of a stereo scenario: `[camera]` with rate, latency,
/// noise and quantize; pixels come from `rig.intrinsics`.
pub(crate) fn stereo_camera(file: &ScenarioFile) -> Result<Option<StereoCamera>, ScenarioError> {
    let Some(c) = &file.camera else { return Ok(None) };
    unused(
        "camera.intrinsics",
        c.intrinsics.is_some(),
        "by a stereo scenario (give both cameras' pixels as rig.intrinsics = { focal, width, height })",
    )?;
    let Some(rate) = c.rate else {
        for (k, present) in [
            ("camera.latency", c.latency.is_some()),
            ("camera.row_offset", c.row_offset.is_some()),
            ("camera.row_tolerance", c.row_tolerance.is_some()),
            ("camera.noise", c.noise.is_some()),
            ("camera.quantize", c.quantize.is_some()),
        ] {
            if present {
                return Err(err(k, "needs a sampled camera: set camera.rate [Hz]"));
            }
        }
        return Ok(None);
    };
    let rate = positive("camera.rate", rate)?;
    let noise = non_negative("camera.noise", c.noise.unwrap_or(0.0))?;
    let quantize = c.quantize.unwrap_or(false);
    let pixels = file
        .rig
        .as_ref()
        .and_then(|r| r.intrinsics)
        .map(|k| (k.focal, k.principal.unwrap_or([0.5 * k.width, 0.5 * k.height])));
    if (noise > 0.0 || quantize) && pixels.is_none() {
        return Err(err(
            if quantize {
                "camera.quantize"
            } else {
                "camera.noise"
            },
            "pixel noise and quantization need rig.intrinsics = { focal, width, height } [px]",
        ));
    }
    let row_offset = c.row_offset.unwrap_or(0.0);
    if !row_offset.is_finite() {
        return Err(err(
            "camera.row_offset",
            format!("{row_offset} is not allowed: it must be a finite number of pixels"),
        ));
    }
    let row_tolerance = c
        .row_tolerance
        .map(|t| non_negative("camera.row_tolerance", t))
        .transpose()?;
    for (key, given) in [
        ("camera.row_offset", row_offset != 0.0),
        ("camera.row_tolerance", row_tolerance.is_some()),
    ] {
        if given && pixels.is_none() {
            return Err(err(
                key,
                "works in pixels and needs rig.intrinsics = { focal, width, height } [px]",
            ));
        }
    }
    Ok(Some(StereoCamera {
        rate,
        latency: c.latency.unwrap_or(0) as usize,
        noise_px: noise,
        quantize,
        pixels,
        row_offset_px: row_offset,
        row_tolerance_px: row_tolerance,
    }))
}
