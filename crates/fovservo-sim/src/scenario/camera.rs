//! `[camera]`: continuous or sampled, pixels, noise, rounding, the stereo
//! pair's rows, and what the controller believes (`[camera.calibration]`).

use fovservo::stereo::{PrismNf, StereoPullback};
use fovservo::{
    BoxNf, ChainNf, Fov, Intrinsics, NavigationFunction, PlanarCamera, Pose2, Pullback, Rig, Vec2,
};

use super::file::{CalibrationSection, CameraModelSection, ScenarioFile};
use super::model::Model;
use super::values::{err, non_negative, positive, relative_error, short, unused};
use super::ScenarioError;
use crate::closed_loop::{CameraModel, Sampling};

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

/// What a controller believes of its own image space (issue 11 §6): it
/// normalises every pixel quantity with the focal length it believes,
/// `f' = (1 + e) f` — the measurements, and equally the view's pixel bounds,
/// the goal's pixels and the collar's pixel disparity. The simulator's
/// scenario gives these in true normalised units (pixels over the true f), so
/// the controller's are the same numbers over `s = f'/f`: its NF is the true
/// NF's image set and goal scaled by `1/s`, and a measured image ŷ = y/s is
/// inside the believed set exactly when y is inside the true one. A stereo
/// pair whose rows disagree by a residual `|o|` px also shrinks its fused-row
/// interval by `|o|/2` px at each end (`row_shrink`, normalised with the
/// believed row focal length): the fused row is the mean of both cameras'
/// rows, so a fused row inside the shrunk interval puts both rows inside the
/// view, whatever the sign of the offset. This is the one place the belief
/// is built, for every NF kind.
pub(crate) trait Believed: Sized {
    /// The NF as a controller with focal scale `s` (and, for a stereo pair,
    /// the fused-row shrink `row_shrink` in true normalised units) builds it.
    fn believed(&self, s: f64, row_shrink: f64) -> Result<Self, fovservo::Error>;
}

impl Believed for ChainNf<2> {
    fn believed(&self, s: f64, _row_shrink: f64) -> Result<Self, fovservo::Error> {
        let (lo, hi) = self.ends();
        let collars: Vec<f64> = self.collars().iter().map(|r| r / s).collect();
        ChainNf::with_form(lo / s, hi / s, &collars, self.k(), self.goal() / s, self.form())
    }
}

impl Believed for BoxNf {
    fn believed(&self, s: f64, _row_shrink: f64) -> Result<Self, fovservo::Error> {
        let (lo, hi) = (self.lower() / s, self.upper() / s);
        let (lo, hi, goal) = ([lo[0], lo[1]], [hi[0], hi[1]], self.goal() / s);
        match self.k() {
            None => BoxNf::new(lo, hi, self.gain(), goal),
            Some(k) => BoxNf::affine(lo, hi, self.gain(), k, goal),
        }
    }
}

impl Believed for PrismNf {
    fn believed(&self, s: f64, row_shrink: f64) -> Result<Self, fovservo::Error> {
        // Facets 0, 2: the column limits (b = −u_min, u_max); 3, 4: the rows.
        let columns = Fov::new(-self.facet(0).1 / s, self.facet(2).1 / s)?;
        let rows = Fov::new(
            (-self.facet(3).1 + row_shrink) / s,
            (self.facet(4).1 - row_shrink) / s,
        )?;
        PrismNf::with_form(
            columns,
            rows,
            self.collar() / s,
            self.k(),
            self.goal() / s,
            self.form(),
        )
    }
}

/// The controller's model: the believed rig (baseline and pose errors) with
/// the believed NF (focal scale `s`, [`Believed`]).
pub(crate) fn calibrated_model(
    model: &Model,
    cal: &CalibrationSection,
    s: f64,
) -> Result<Model, ScenarioError> {
    let wrap = |e: fovservo::Error| {
        err(
            "camera.calibration",
            format!("the believed rig cannot see the goal: {e}"),
        )
    };
    let nf = |e: fovservo::Error| {
        err(
            "camera.calibration.focal_error",
            format!(
                "{} is not allowed here: the NF the controller builds with the believed focal length fails: {e}",
                short(s - 1.0)
            ),
        )
    };
    Ok(match model {
        Model::ParallelChain(p) => Model::ParallelChain(
            Pullback::new(
                calibrated_rig(p.rig(), cal)?,
                p.image_nf().believed(s, 0.0).map_err(nf)?,
            )
            .map_err(wrap)?,
        ),
        Model::RigBox(p) => Model::RigBox(
            Pullback::new(
                calibrated_rig(p.rig(), cal)?,
                p.image_nf().believed(s, 0.0).map_err(nf)?,
            )
            .map_err(wrap)?,
        ),
        Model::ImageChain(_) => *model,
    })
}

/// The measurement error bound per image coordinate: 3σ/f' of noise plus
/// half a pixel of quantization, in the controller's normalised units (its
/// believed focal length f' = `focal_scale` · f, `Believed`).
pub fn measurement_error_bound(camera: &CameraModel) -> f64 {
    match (camera.sampling, camera.intrinsics) {
        (Some(s), Some(k)) => pixel_error(s.noise_px, s.quantize) / (k.focal * camera.focal_scale),
        _ => 0.0,
    }
}

/// 3σ plus half a pixel when rounded \[px\].
fn pixel_error(noise_px: f64, quantize: bool) -> f64 {
    3.0 * noise_px + if quantize { 0.5 } else { 0.0 }
}

/// The stereo shield's measurement error bounds \[normalised, believed\]: the
/// columns' `(3σ + ½)/f'`, and the fused row's, which adds half the row
/// disagreement the servo accepts (`row_tolerance/2f'`): a frame is used
/// when its rows differ by at most the tolerance, and then each camera's row
/// is within half of it (and its noise) of the fused row, so the error box
/// holds both cameras' rows.
pub(crate) fn stereo_error_bounds(camera: &CameraModel) -> (f64, f64) {
    let columns = measurement_error_bound(camera);
    let Some(k) = camera.intrinsics.filter(|_| camera.sampling.is_some()) else {
        return (columns, columns);
    };
    (
        columns,
        columns + camera.row_tolerance_px.unwrap_or(0.0) / (2.0 * (k.focal * camera.focal_scale)),
    )
}

/// What the controller believes: `[camera.calibration] baseline_error`
/// (believed δ = (1 + e) δ) and `focal_error` (believed f = (1 + e) f, the
/// NF built with it, [`Believed`]), and the rows shrunk by half the
/// residual `[camera] row_offset`.
pub(crate) fn stereo_calibrated(
    file: &ScenarioFile,
    phi: &StereoPullback,
) -> Result<(StereoPullback, f64), ScenarioError> {
    let cal = file
        .camera
        .as_ref()
        .and_then(|c| c.calibration)
        .unwrap_or_default();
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
    // The residual row offset: the fused row is the rows' mean, so the
    // controller keeps it |o|/2 px inside each end (in true normalised units
    // here; `believed` divides by the focal scale).
    let row_shrink = file
        .camera
        .as_ref()
        .and_then(|c| c.row_offset)
        .zip(file.rig.as_ref().and_then(|r| r.intrinsics))
        .map_or(0.0, |(o, k)| 0.5 * o.abs() / k.focal);
    let nf = phi.image_nf().believed(focal_scale, row_shrink).map_err(|e| {
        err(
            "camera.calibration",
            format!(
                "the NF the controller builds with the believed focal length (× {}) and the row offset's \
                 shrink ({} at each end of the rows) fails: {e}",
                short(focal_scale),
                short(row_shrink)
            ),
        )
    })?;
    let controller = StereoPullback::new(believed, nf).map_err(|e| {
        err(
            "camera.calibration",
            format!("the believed rig does not see the goal: {e}"),
        )
    })?;
    Ok((controller, focal_scale))
}

/// The camera of a stereo scenario: `[camera]` with rate, latency, noise
/// and quantize (none: continuous and exact); pixels come from
/// `rig.intrinsics`, both cameras alike. The focal scale is the true one
/// (1); the calibration sets the believed one.
pub(crate) fn stereo_camera(file: &ScenarioFile) -> Result<CameraModel, ScenarioError> {
    let Some(c) = &file.camera else {
        return Ok(CameraModel::default());
    };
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
        return Ok(CameraModel::default());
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
    let axis = |focal: f64, principal: f64| Intrinsics {
        focal,
        principal,
        width: 2.0 * principal,
    };
    Ok(CameraModel {
        sampling: Some(Sampling {
            rate,
            latency: c.latency.unwrap_or(0) as usize,
            noise_px: noise,
            quantize,
        }),
        intrinsics: pixels.map(|(f, [cx, _])| axis(f, cx)),
        rows: pixels.map(|(f, [_, cy])| axis(f, cy)),
        focal_scale: 1.0,
        row_offset_px: row_offset,
        row_tolerance_px: row_tolerance,
    })
}
