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
    /// The navigation function.
    pub nav: NavSection,
    /// The goal.
    pub goal: GoalSection,
}

/// `[rig]`.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigSection {
    /// `"parallel" | "orthogonal" | "general"`.
    pub kind: String,
    /// δ [m] (parallel, orthogonal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<f64>,
    /// `[y_min, y_max]` of both cameras (parallel, orthogonal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov: Option<Vec<f64>>,
    /// Exactly two cameras, camera 1 first (general).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<Vec<CameraSection>>,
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
    /// θ [rad].
    pub theta: f64,
    /// tx [m].
    pub tx: f64,
    /// ty [m].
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
