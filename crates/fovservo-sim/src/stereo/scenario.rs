//! Stereo scenarios: `[rig] kind = "stereo"`, validated with the same rules
//! and error style as the planar ones (key, value, what is allowed).
//!
//! ```toml
//! [rig]
//! kind = "stereo"
//! baseline = 0.2            # δ [m]
//! fov = [-0.6, 0.6]         # normalised columns [u_min, u_max] of both images
//! rows = [-0.45, 0.45]      # normalised rows [v_min, v_max]
//! # or intrinsics = { focal = 500, width = 640, height = 480 }, which set both
//! [nav]
//! kind = "prism"
//! k = 6.0                   # ≥ 5
//! collar = 0.05             # ρ: the disparity floor, depth ≤ δ/ρ
//! [goal]
//! point = [0.0, 0.05, 1.0]  # or image = [y1, y2, y3]
//! ```
//!
//! Plants `kinematic` and `point-mass` (mass, friction, gravity as a
//! 3-vector); laws `nf` and `classical` of order 1 and 2; `[start]`,
//! `[sim]` as for the planar scenarios. The sampled camera (`[camera]`) and
//! the arm are planar only for now and are refused with that reason.

use fovservo::stereo::{Mat3, PrismNf, StereoPullback, StereoRig, Vec3};
use fovservo::{Classical, Fov, NavigationFunction, SecondOrder};

use super::closed_loop::{StereoCamera, StereoLaw, StereoLoop, StereoPlant, StereoStart};
use crate::closed_loop::Settings;
use crate::plant::PlantModel;
use crate::scenario::locate;
use crate::scenario::sim::{
    build_settings, check_held_damping, classical_jacobian, err, first_order_law, non_negative, positive,
    reject_unused, start_points,
};
use crate::scenario::ScenarioError;
use crate::scenario::{
    ControllerSection, NavSection, RigSection, ScalarOrMatrix, ScalarOrPair, ScenarioFile,
};
use fovservo::control::Shield;

/// A validated stereo scenario: the geometry and NF (enough for `eval`).
#[derive(Debug, Clone)]
pub struct StereoScenario {
    /// The file as parsed.
    pub file: ScenarioFile,
    /// The rig and prism NF.
    pub phi: StereoPullback,
    /// The source text (for locating keys in errors).
    source: String,
}

/// A validated stereo simulation.
#[derive(Debug, Clone)]
pub struct StereoSimulation {
    /// The plant.
    pub plant: StereoPlant,
    /// The law.
    pub law: StereoLaw,
    /// Settings.
    pub settings: Settings,
    /// The starts.
    pub starts: Vec<StereoStart>,
    /// The sampled camera (`None`: continuous and exact).
    pub camera: Option<StereoCamera>,
    /// The sampled-data shield.
    pub shield: Option<Shield>,
    /// The rig the controller believes (calibration errors).
    pub controller: StereoPullback,
    /// Believed focal length over the true one.
    pub focal_scale: f64,
}

fn triple(key: &str, v: &[f64]) -> Result<Vec3, ScenarioError> {
    match v {
        [a, b, c] if a.is_finite() && b.is_finite() && c.is_finite() => {
            crate::scenario::sim::bounded_components(key, v)?;
            Ok(Vec3::new(*a, *b, *c))
        }
        _ => Err(err(
            key,
            format!("{v:?} is not allowed: it must be three finite numbers [x, y, z]"),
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

fn remove(key: &str, present: bool, why: &str) -> Result<(), ScenarioError> {
    if present {
        Err(err(key, format!("is not used {why}; remove it")))
    } else {
        Ok(())
    }
}

/// The rig of a stereo `[rig]` table.
fn build_rig(r: &RigSection) -> Result<StereoRig, ScenarioError> {
    remove(
        "rig.camera",
        r.camera.is_some(),
        "by kind = \"stereo\" (the pair is rectified)",
    )?;
    let baseline = r.baseline.ok_or_else(|| {
        err(
            "rig.baseline",
            "is missing: the distance δ between the pinholes [m], a number > 0",
        )
    })?;
    let baseline = positive("rig.baseline", baseline)?;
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

/// The prism's constraints, in `PrismNf`'s order.
const FACET_NAMES: [&str; 5] = [
    "y1 ≥ u_min (camera 1's left edge)",
    "y2 − y1 ≥ collar (the depth limit δ/ρ)",
    "y2 ≤ u_max (camera 2's right edge)",
    "y3 ≥ v_min (the top row)",
    "y3 ≤ v_max (the bottom row)",
];

/// A core error about the safe set in words.
fn explain(e: &fovservo::Error) -> String {
    match *e {
        fovservo::Error::OutsideDomain { constraint, slack } => {
            format!("it violates {} by {}", FACET_NAMES[constraint.min(4)], -slack)
        }
        e => e.to_string(),
    }
}

fn build_nf(nav: &NavSection, rig: &StereoRig, goal: Vec3) -> Result<PrismNf, ScenarioError> {
    if nav.kind != "prism" {
        return Err(err(
            "nav.kind",
            format!("\"{}\" is not allowed for a stereo rig: use \"prism\"", nav.kind),
        ));
    }
    for (key, present) in [
        ("nav.lower", nav.lower.is_some()),
        ("nav.upper", nav.upper.is_some()),
        ("nav.collars", nav.collars.is_some()),
        ("nav.gain", nav.gain.is_some()),
    ] {
        remove(key, present, "by the prism NF (it takes k and collar)")?;
    }
    let form = nav.form()?;
    let k = nav.k.ok_or_else(|| {
        err(
            "nav.k",
            "is missing: the exponent k, a number ≥ 5 (form = \"affine\": ≥ 2.5; the prism NF's proof needs it)",
        )
    })?;
    if form == fovservo::Form::Affine && !(k.is_finite() && k >= 2.5) {
        return Err(err(
            "nav.k",
            format!(
                "{k} is not allowed: the affine prism NF needs k ≥ 2.5 (β has 5 affine factors; the proof that \
                 the goal is the only critical point needs k ≥ 5/2)"
            ),
        ));
    }
    if form == fovservo::Form::Paper && !(k.is_finite() && k >= 5.0) {
        return Err(err(
            "nav.k",
            format!(
                "{k} is not allowed: it must be ≥ 5 (β has 10 affine factors; the proof that the goal is the \
                 only critical point needs k ≥ 10/2)"
            ),
        ));
    }
    let collar = nav.collar.ok_or_else(|| {
        err(
            "nav.collar",
            "is missing: ρ > 0, the smallest disparity y2 − y1 allowed (depth ≤ δ/ρ)",
        )
    })?;
    let collar = positive("nav.collar", collar)?;
    PrismNf::with_form(rig.columns(), rig.rows(), collar, k, goal, form).map_err(|e| match e {
        fovservo::Error::GoalNotInside { constraint, slack } => {
            let what = FACET_NAMES[constraint.min(4)];
            err(
                "goal",
                format!(
                    "the goal image [{}, {}, {}] is not strictly inside the prism: it violates {what} by {}{}",
                    goal[0],
                    goal[1],
                    goal[2],
                    -slack,
                    if constraint == 1 {
                        format!(
                            " (its depth δ/(y2 − y1) = {} m exceeds δ/collar = {} m)",
                            rig.baseline() / (goal[1] - goal[0]),
                            rig.baseline() / collar
                        )
                    } else {
                        String::new()
                    }
                ),
            )
        }
        e => err("nav.collar", format!("{collar} is not allowed: {e}")),
    })
}

fn goal_image(file: &ScenarioFile, rig: &StereoRig) -> Result<Vec3, ScenarioError> {
    match (&file.goal.image, &file.goal.point) {
        (Some(y), None) => triple("goal.image", y),
        (None, Some(p)) => {
            let x = triple("goal.point", p)?;
            rig.visibility(x)
                .map_err(|u| err("goal.point", format!("{p:?} is not visible: {u}")))?;
            rig.image(x).map_err(|u| err("goal.point", u.to_string()))
        }
        (Some(_), Some(_)) => Err(err(
            "goal.point",
            "give either goal.image or goal.point, not both",
        )),
        (None, None) => Err(err(
            "goal.image",
            "is missing: give image = [y1, y2, y3] or point = [x, y, z]",
        )),
    }
}

impl StereoScenario {
    /// Validates the geometry, NF and goal of a stereo scenario file.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key.
    pub fn from_file(file: ScenarioFile) -> Result<Self, ScenarioError> {
        crate::scenario::check_name(file.name.as_deref())?;
        let r = file.rig.as_ref().ok_or_else(|| err("rig", "is missing"))?;
        let rig = build_rig(r)?;
        let goal = goal_image(&file, &rig)?;
        let classical = file.controller.as_ref().is_some_and(|c| c.kind == "classical");
        let nav = match (&file.nav, classical) {
            (Some(n), _) => n.clone(),
            (None, true) => NavSection {
                kind: "prism".into(),
                k: Some(6.0),
                collar: Some((0.05 * rig.columns().width()).min(0.5 * (goal[1] - goal[0])).max(1e-9)),
                lower: None,
                upper: None,
                collars: None,
                gain: None,
                form: None,
            },
            (None, false) => {
                return Err(err(
                    "nav",
                    "is missing: add [nav] with kind = \"prism\", k (≥ 5) and collar; only a classical controller may omit it",
                ))
            }
        };
        let nf = build_nf(&nav, &rig, goal)?;
        let phi = StereoPullback::new(rig, nf).map_err(|e| err("goal", e.to_string()))?;
        Ok(Self {
            file,
            phi,
            source: String::new(),
        })
    }

    /// As [`StereoScenario::from_file`], with errors located in `source`.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key and its line.
    pub fn from_source(file: ScenarioFile, source: &str) -> Result<Self, ScenarioError> {
        let mut s = Self::from_file(file).map_err(|mut e| {
            e.line = locate(source, &e.key);
            e
        })?;
        s.source = source.to_string();
        Ok(s)
    }

    /// The TOML source (empty when built from a parsed file).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The scenario without its source text, so that errors found later
    /// carry no line number.
    pub fn without_source(self) -> Self {
        Self {
            source: String::new(),
            ..self
        }
    }

    /// The name (`scenario` when the file has none).
    pub fn name(&self) -> String {
        self.file.name.clone().unwrap_or_else(|| "scenario".into())
    }

    /// The simulation tables, validated.
    ///
    /// # Errors
    /// A [`ScenarioError`] naming the key.
    pub fn simulation(&self) -> Result<StereoSimulation, ScenarioError> {
        self.build_simulation().map_err(|mut e| {
            e.line = locate(&self.source, &e.key);
            e
        })
    }

    fn build_simulation(&self) -> Result<StereoSimulation, ScenarioError> {
        let file = &self.file;
        let camera = build_camera(file)?;
        let c = file.controller.as_ref().ok_or_else(|| {
            err(
                "controller",
                "is missing: add a [controller] table with kind = \"nf\" | \"classical\" and order = 1 | 2",
            )
        })?;
        let plant = build_plant(file, c.order)?;
        let law = build_law(c, &self.phi, &plant)?;
        let settings = build_settings(file)?;
        if let Some(cam) = &camera {
            crate::scenario::sim::check_camera_timing(cam.rate, cam.latency, settings.t_end)?;
        }
        let starts = build_starts(file, &self.phi, &plant, &law)?;
        if let (StereoPlant::PointMass { mass, .. }, Some(cam)) = (plant, camera.as_ref()) {
            let damping = match law {
                StereoLaw::NfSecond(l) => Some(l.damping()),
                StereoLaw::ClassicalForce { damping, .. } => Some(damping),
                _ => None,
            };
            if let Some(b) = damping {
                check_held_damping(&b, mass, cam.rate)?;
            }
        }
        let shield = build_shield(c, &law, camera.as_ref())?;
        if matches!(law, StereoLaw::NfSecond(l) if l.barrier()) && camera.is_some() {
            // As for the planar point mass: each hold is checked exactly, the
            // next frame is not (docs/sampled.md).
            return Err(err(
                "controller.barrier",
                "is not allowed for a second-order law with a sampled camera: the shield checks each held force \
                 exactly, but the barrier's energy level (16 α) admits speeds that no force held for a frame can \
                 turn (stereo-point-mass at α = 4, 30 Hz: 6 of 2000 starts left the view); use it with a \
                 continuous camera, or barrier = false",
            ));
        }
        let (controller, focal_scale) = calibrated(file, &self.phi)?;
        Ok(StereoSimulation {
            controller,
            focal_scale,
            plant,
            law,
            settings,
            starts,
            camera,
            shield,
        })
    }

    /// The closed loop of a simulation of this scenario.
    pub fn closed_loop(&self, sim: &StereoSimulation) -> StereoLoop {
        StereoLoop {
            truth: self.phi,
            plant: sim.plant,
            law: sim.law,
            settings: sim.settings,
            camera: StereoCamera::model(sim.camera.as_ref(), sim.focal_scale),
            shield: sim.shield,
            controller: sim.controller,
        }
    }
}

/// What the controller believes: `[camera.calibration] baseline_error`
/// (believed δ = (1 + e) δ) and `focal_error` (believed f = (1 + e) f).
fn calibrated(file: &ScenarioFile, phi: &StereoPullback) -> Result<(StereoPullback, f64), ScenarioError> {
    let Some(cal) = file.camera.as_ref().and_then(|c| c.calibration) else {
        return Ok((*phi, 1.0));
    };
    remove(
        "camera.calibration.pose_error",
        cal.pose_error.is_some(),
        "by a stereo scenario (it is camera 2's planar pose)",
    )?;
    let e = crate::scenario::sim::relative_error("camera.calibration.baseline_error", cal.baseline_error)?;
    let baseline = (1.0 + e) * phi.rig().baseline();
    let focal_scale =
        1.0 + crate::scenario::sim::relative_error("camera.calibration.focal_error", cal.focal_error)?;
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
fn build_camera(file: &ScenarioFile) -> Result<Option<StereoCamera>, ScenarioError> {
    let Some(c) = &file.camera else { return Ok(None) };
    remove(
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

/// The shield of a stereo scenario: first-order laws and the NF law on a
/// point mass, with a sampled camera (default on for the NF laws), error bound ε = (3σ + ½ if rounded)/f per
/// image coordinate, margin ε unless given.
fn build_shield(
    c: &ControllerSection,
    law: &StereoLaw,
    camera: Option<&StereoCamera>,
) -> Result<Option<Shield>, ScenarioError> {
    let nf_second = matches!(law, StereoLaw::NfSecond(_));
    let on = c
        .shield
        .unwrap_or(matches!(law, StereoLaw::NfFirst(_) | StereoLaw::NfSecond(_)) && camera.is_some());
    if !on {
        if c.shield_margin.is_some() {
            return Err(err(
                "controller.shield_margin",
                "is not used without the shield (shield = false, or a continuous camera); remove it",
            ));
        }
        return Ok(None);
    }
    if law.order() != 1 && !nf_second {
        return Err(err(
            "controller.shield",
            "the stereo shield covers first-order laws and the NF law on a point mass; remove it or set shield = false",
        ));
    }
    let Some(cam) = camera else {
        return Err(err(
            "controller.shield",
            "the shield acts on a sampled camera; set camera.rate [Hz], or remove shield (continuous time needs none)",
        ));
    };
    let error = cam.pixels.map_or(0.0, |(focal, _)| {
        (3.0 * cam.noise_px + if cam.quantize { 0.5 } else { 0.0 }) / focal
    });
    let margin = non_negative("controller.shield_margin", c.shield_margin.unwrap_or(error))?;
    Shield::new(1.0 / cam.rate, error, margin).map(Some).map_err(|e| {
        err(
            "controller.shield_margin",
            format!("{margin} is not allowed: {e}"),
        )
    })
}

fn build_plant(file: &ScenarioFile, order: u8) -> Result<StereoPlant, ScenarioError> {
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
    for (key, present) in [
        ("plant.links", p.links.is_some()),
        ("plant.masses", p.masses.is_some()),
        ("plant.com", p.com.is_some()),
        ("plant.inertia", p.inertia.is_some()),
        ("plant.base", p.base.is_some()),
        ("plant.elbow", p.elbow.is_some()),
        ("plant.joint_limits", p.joint_limits.is_some()),
    ] {
        remove(key, present, "by a stereo scenario (the arm is planar)")?;
    }
    let plant = match p.kind.as_str() {
        "kinematic" => {
            remove("plant.mass", p.mass.is_some(), "by plant kind = \"kinematic\"")?;
            remove(
                "plant.friction",
                p.friction.is_some(),
                "by plant kind = \"kinematic\"",
            )?;
            remove(
                "plant.gravity",
                p.gravity.is_some(),
                "by plant kind = \"kinematic\"",
            )?;
            StereoPlant::Kinematic
        }
        "point-mass" => StereoPlant::PointMass {
            mass: positive("plant.mass", p.mass.unwrap_or(1.0))?,
            friction: non_negative("plant.friction", p.friction.unwrap_or(0.0))?,
            gravity: triple("plant.gravity", p.gravity.as_deref().unwrap_or(&[0.0, 0.0, 0.0]))?,
        },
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

/// Critical damping of the linearisation `m ë = −K e` at the goal:
/// `B = 2 √(m K)` (matrix square root), every mode critically damped.
fn critical_damping(mass: f64, stiffness: &Mat3) -> Mat3 {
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

fn build_law(
    c: &ControllerSection,
    phi: &StereoPullback,
    plant: &StereoPlant,
) -> Result<StereoLaw, ScenarioError> {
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
        ("nf", 1) => first_order_law(c).map(StereoLaw::NfFirst),
        ("nf", 2) => {
            let alpha = positive("controller.alpha", c.alpha.unwrap_or(1.0))?;
            let damping = damping_value("controller.damping", c.damping.as_ref(), || {
                critical_damping(mass, &(h_task * alpha))
            })?;
            SecondOrder::<3>::new(alpha, damping, torque_limit)
                .map(|l| StereoLaw::NfSecond(l.with_barrier(c.barrier.unwrap_or(false))))
                .map_err(|e| core("controller.alpha", format!("alpha = {alpha}"), e))
        }
        ("classical", order @ (1 | 2)) => {
            let jacobian = classical_jacobian(c)?;
            let gain = positive("controller.gain", c.gain.unwrap_or(1.0))?;
            let goal_jacobian = phi.rig().jacobian(goal).map_err(|u| err("goal", u.to_string()))?;
            let speed_limit = if order == 1 { c.speed_limit } else { None };
            let law = Classical::<3>::new(gain, jacobian, phi.image_nf().goal(), goal_jacobian, speed_limit)
                .map_err(|e| core("controller.gain", format!("{gain}"), e))?;
            if order == 1 {
                return Ok(StereoLaw::ClassicalVelocity(law));
            }
            // At the goal with J = Dc the force is −λ (x − x*): stiffness λ I.
            let damping = damping_value("controller.damping", c.damping.as_ref(), || {
                critical_damping(mass, &(Mat3::identity() * gain))
            })?;
            Ok(StereoLaw::ClassicalForce {
                law,
                damping,
                torque_limit,
            })
        }
        ("nf" | "classical", o) => Err(err("controller.order", format!("{o} is not allowed: use 1 or 2"))),
        (other, _) => Err(err(
            "controller.kind",
            format!("\"{other}\" is not a controller kind; use \"nf\" or \"classical\""),
        )),
    }
}

fn build_starts(
    file: &ScenarioFile,
    phi: &StereoPullback,
    plant: &StereoPlant,
    law: &StereoLaw,
) -> Result<Vec<StereoStart>, ScenarioError> {
    let (start, key, points) = start_points(file, "[x, y, z]", triple)?;
    let velocity = triple(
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
    let nf_law = matches!(law, StereoLaw::NfFirst(_) | StereoLaw::NfSecond(_));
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
                    explain(e)
                ),
            ));
        }
        if let (StereoLaw::NfSecond(l), Ok(p)) = (law, value) {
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
        .map(|point| StereoStart { point, velocity })
        .collect())
}
