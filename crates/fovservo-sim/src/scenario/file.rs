//! The scenario file as written: plain serde structs, every table strict
//! (`deny_unknown_fields`), every key documented in `docs/scenario.md`.

use serde::{Deserialize, Serialize};

/// A whole scenario file.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// A short name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// One line saying what the scenario shows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The camera rig; absent for a pure image-space NF.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<RigSection>,
    /// The navigation function; may be omitted for a classical controller
    /// (a default NF then serves only the φ metrics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nav: Option<NavSection>,
    /// The goal.
    pub goal: GoalSection,
    /// The plant (simulation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant: Option<PlantSection>,
    /// The controller (simulation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerSection>,
    /// The camera model; absent = continuous and exact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraModelSection>,
    /// The start(s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<StartSection>,
    /// Simulation settings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim: Option<SimSection>,
}

/// A number, a 2×2 matrix, or `"critical"` (for the damping B).
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum ScalarOrMatrix {
    /// `b` meaning `b I`.
    Scalar(f64),
    /// A full matrix.
    Matrix([[f64; 2]; 2]),
    /// `"critical"`: critical damping of the linearisation at the goal.
    Named(String),
}

/// A number for both axes, or one per axis.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum ScalarOrPair {
    /// The same for both axes.
    Scalar(f64),
    /// One per axis.
    Pair([f64; 2]),
}

/// `[plant]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// `"kinematic" | "point-mass" | "arm2"`.
    pub kind: String,
    /// Point mass m \[kg\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Point mass viscous friction \[N s/m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// Gravity acceleration \[m/s²\]: two numbers in the plane, three for stereo.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<Vec<f64>>,
    /// Arm: link lengths \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<[f64; 2]>,
    /// Arm: link masses \[kg\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub masses: Option<[f64; 2]>,
    /// Arm: centre-of-mass distances from each joint \[m\] (default: mid-link).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub com: Option<[f64; 2]>,
    /// Arm: link inertias about their centres of mass \[kg m²\] (default: slender rods).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<[f64; 2]>,
    /// Arm: joint 1 in the world and the base orientation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<BaseSection>,
    /// Arm: `"positive" | "negative"`, the sign of q2 on the branch used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elbow: Option<String>,
    /// Arm: `[[q1_min, q1_max], [q2_min, q2_max]]` \[rad\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_limits: Option<[[f64; 2]; 2]>,
}

/// `base = { x, y, theta }`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BaseSection {
    /// Joint 1, x1 \[m\].
    pub x: f64,
    /// Joint 1, x2 \[m\].
    pub y: f64,
    /// Orientation \[rad\] (default 0).
    #[serde(default)]
    pub theta: f64,
}

/// `[controller]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// `"nf" | "classical" | "cbf-qp" | "mpc"`.
    pub kind: String,
    /// 1 or 2.
    pub order: u8,
    /// First-order gain g, or the classical λ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// Second-order NF gain α.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<f64>,
    /// Second-order damping B.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<ScalarOrMatrix>,
    /// NF first order: `"identity" | "image"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metric: Option<String>,
    /// Classical: `"current" | "goal" | "mean" | "transpose"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jacobian: Option<String>,
    /// NF first order: descend −ln(1 − φ), `u = −g M ∇φ/(1 − φ)` (same
    /// paths, faster off the goal; default false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub barrier: Option<bool>,
    /// NF first order, image metric: the rate floor — scale the command up
    /// wherever the image error would close more slowly than the law's own
    /// slowest local rate at the goal (`fovservo::FirstOrder::with_rate_floor`;
    /// same paths, φ still never rises; default false).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_floor: Option<bool>,
    /// First order: ‖u‖ limit \[m/s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_limit: Option<f64>,
    /// NF second order: raise α for each start its energy certificate fails,
    /// to `(1 + margin) · ½q̇ᵀMq̇ / (P(1) − P(φ₀))`, the value being the
    /// relative margin (`fovservo::SecondOrder::certifying_alpha`); absent:
    /// the same α for every start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha_per_start: Option<f64>,
    /// NF second order: the potential's shaping c ≥ 0, `P'(φ) = (1 + c√φ) w(φ)`
    /// (`fovservo::SecondOrder::with_shaping`); NF first order: the time
    /// scaling `u = −(1 + c√φ) g M∇φ` (`fovservo::FirstOrder::with_shaping`,
    /// the same paths). Default 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaping: Option<f64>,
    /// NF second order with shaping c > 0: the damping shaped with the push,
    /// `B(φ) = √(1 + c√φ) B` (`fovservo::SecondOrder::with_shaped_damping`).
    /// Default false.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shaped_damping: Option<bool>,
    /// CBF-QP: the barrier rate γ \[1/s\] of `ḣ ≥ −γh` (first order) or
    /// `ḧ + 2γḣ + γ²h ≥ 0` (second order); default: the rate of the nominal
    /// law (λ, or √(λ/m) for a force).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cbf_rate: Option<f64>,
    /// MPC: the horizon in camera periods (default
    /// `fovservo::control::mpc::DEFAULT_HORIZON`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<i64>,
    /// Second order: per-axis |τ| limit [N or N m].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<ScalarOrPair>,
    /// The sampled-data shield (first-order laws with a sampled camera;
    /// default on for the NF law, off for the classical one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shield: Option<bool>,
    /// The shield's image-space margin δ (default from the camera's noise and
    /// quantization).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shield_margin: Option<f64>,
}

/// `[camera]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraModelSection {
    /// Frame rate \[Hz\]; absent = continuous.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    /// Latency \[frames\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency: Option<u32>,
    /// Gaussian pixel noise σ \[px\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<f64>,
    /// Round measurements to whole pixels.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quantize: Option<bool>,
    /// Pixel intrinsics of both cameras.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics: Option<IntrinsicsSection>,
    /// What the controller believes, when it differs from the truth.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationSection>,
    /// Stereo: camera 2's rows measured this many pixels below camera 1's
    /// (a residual rectification error; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub row_offset: Option<f64>,
    /// Stereo: drop a frame whose two rows disagree by more than this \[px\]
    /// (default: keep every frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub row_tolerance: Option<f64>,
}

/// `intrinsics = { focal, principal, width }` \[px\].
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IntrinsicsSection {
    /// Focal length \[px\].
    pub focal: f64,
    /// Principal point \[px\] (default width/2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub principal: Option<f64>,
    /// Image width \[px\].
    pub width: f64,
}

/// `[camera.calibration]`: relative and absolute calibration errors.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSection {
    /// Relative baseline error (parallel, orthogonal): believed δ = (1 + e) δ.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline_error: Option<f64>,
    /// Relative focal length error: believed f = (1 + e) f.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub focal_error: Option<f64>,
    /// An error added to camera 2's pose `{ theta, tx, ty }`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_error: Option<PoseSection>,
}

/// `[start]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StartSection {
    /// One start point \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
    /// Several start points \[m\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<Vec<f64>>>,
    /// The feature's start velocity \[m/s\] (every start; default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Vec<f64>>,
    /// Run second-order NF starts whose energy certificate fails.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allow_uncertified: Option<bool>,
}

/// `[sim]`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// End time \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// Trace sampling period \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_dt: Option<f64>,
    /// Stop at the goal (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_on_goal: Option<bool>,
    /// Image error that counts as converged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_tolerance: Option<f64>,
    /// Feature speed that counts as at rest \[m/s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_tolerance: Option<f64>,
    /// Integrator relative tolerance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    /// Integrator absolute tolerance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub atol: Option<f64>,
    /// Largest integration step \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step: Option<f64>,
    /// The most accepted integration steps of a run (default
    /// [`crate::closed_loop::step_budget`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// Noise seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

/// `[rig]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigSection {
    /// `"parallel" | "orthogonal" | "general" | "stereo"`.
    pub kind: String,
    /// δ \[m\] (parallel, orthogonal, stereo).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<f64>,
    /// `[y_min, y_max]` of both cameras (parallel, orthogonal); stereo: the
    /// normalised column limits `[u_min, u_max]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov: Option<Vec<f64>>,
    /// Stereo: the normalised row limits `[v_min, v_max]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rows: Option<Vec<f64>>,
    /// Stereo: pixel intrinsics shared by both cameras (they then set `fov`
    /// and `rows`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics: Option<StereoIntrinsicsSection>,
    /// Stereo: where the rig is in the world (default: the world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<StereoPoseSection>,
    /// Exactly two cameras, camera 1 first (general).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Vec<CameraSection>>,
}

/// `intrinsics = { focal, width, height, principal }` \[px\] of a stereo pair.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StereoIntrinsicsSection {
    /// Focal length \[px\].
    pub focal: f64,
    /// Image width \[px\].
    pub width: f64,
    /// Image height \[px\].
    pub height: f64,
    /// Principal point `[cx, cy]` \[px\] (default the image centre).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub principal: Option<[f64; 2]>,
}

/// `pose = { position = [x, y, z], rotation = [roll, pitch, yaw] }` of a
/// stereo rig in the world: the point midway between the pinholes \[m\] and
/// the orientation R = Rz(yaw) Ry(pitch) Rx(roll) \[rad\] taking rig axes to
/// world axes.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StereoPoseSection {
    /// The rig's origin in the world \[m\].
    pub position: [f64; 3],
    /// Roll, pitch, yaw \[rad\] (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[f64; 3]>,
}

/// `[[rig.camera]]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// World → camera pose.
    pub cam_from_world: PoseSection,
    /// `[y_min, y_max]`.
    pub fov: Vec<f64>,
}

/// `{ theta, tx, ty }`: `(a, b) = R(theta) x + (tx, ty)`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseSection {
    /// θ \[rad\].
    pub theta: f64,
    /// tx \[m\].
    pub tx: f64,
    /// ty \[m\].
    pub ty: f64,
}

/// `[nav]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NavSection {
    /// `"chain" | "box"`.
    pub kind: String,
    /// Chain exponent k.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k: Option<f64>,
    /// Chain on a parallel rig: ρ of the disparity term.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collar: Option<f64>,
    /// Chain without a rig: y_0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    /// Chain without a rig: y_{n+1}.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
    /// Chain without a rig: ρ_0..ρ_n.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub collars: Option<Vec<f64>>,
    /// Box: K.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<[[f64; 2]; 2]>,
    /// `"paper"` (default: the paper's factors) or `"affine"` (β the product
    /// of the facets' slacks, no plateau at the facets; `fovservo::Form`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub form: Option<String>,
}

impl NavSection {
    /// The NF's form from `nav.form` (absent: the paper's).
    ///
    /// # Errors
    /// `nav.form` other than `"paper"` or `"affine"`.
    pub fn form(&self) -> Result<fovservo::Form, super::ScenarioError> {
        match self.form.as_deref() {
            None => Ok(fovservo::Form::Paper),
            Some(name) => fovservo::Form::from_name(name).ok_or_else(|| {
                super::ScenarioError::new(
                    "nav.form",
                    format!(
                        "\"{name}\" is not allowed: use \"paper\" (the paper's factors) or \"affine\" (β the \
                         product of the facets' slacks, k ≥ m/2)"
                    ),
                )
            }),
        }
    }
}

/// `[goal]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GoalSection {
    /// y*, normalised image coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<Vec<f64>>,
    /// A world point whose image is the goal (needs a rig).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
}
