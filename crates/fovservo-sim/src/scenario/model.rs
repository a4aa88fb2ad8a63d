//! Validation: from the file's plain values to the core's checked objects.

use fovservo::{
    BoxNf, ChainNf, Fov, Mat2, NavigationFunction, PlanarCamera, Pose2, Pullback, Rig, RigKind, Vec2, VecN,
};

use super::file::{GoalSection, NavSection, RigSection, ScenarioFile};
use super::ScenarioError;

/// The validated geometry and navigation function of a scenario.
#[derive(Debug, Clone, Copy)]
pub enum Model {
    /// A parallel rig with the chain NF of eq. 2.17 (Case 1).
    ParallelChain(Pullback<ChainNf<2>>),
    /// A rig whose visible set is a compact quadrilateral (orthogonal or
    /// general) with the box NF of eq. 2.21.
    RigBox(Pullback<BoxNf>),
    /// A chain NF on image space alone (no rig).
    ImageChain(ChainModel),
}

/// The chain NF without a rig, for n = 1..=6.
#[derive(Debug, Clone, Copy)]
#[allow(missing_docs)]
pub enum ChainModel {
    N1(ChainNf<1>),
    N2(ChainNf<2>),
    N3(ChainNf<3>),
    N4(ChainNf<4>),
    N5(ChainNf<5>),
    N6(ChainNf<6>),
}

/// The largest n of [`ChainModel`].
pub const IMAGE_CHAIN_MAX: usize = 6;

impl ChainModel {
    /// The dimension n.
    pub fn dimension(&self) -> usize {
        match self {
            ChainModel::N1(_) => 1,
            ChainModel::N2(_) => 2,
            ChainModel::N3(_) => 3,
            ChainModel::N4(_) => 4,
            ChainModel::N5(_) => 5,
            ChainModel::N6(_) => 6,
        }
    }
}

impl Model {
    /// The corners of the safe image set: the triangle `I_ρ` (eq. 2.15) of
    /// the parallel rig, the box otherwise (empty without a rig).
    pub fn safe_image_polygon(&self) -> Vec<Vec2> {
        match self {
            Model::ParallelChain(p) => {
                let (lo, hi) = p.image_nf().ends();
                let rho = p.image_nf().collars()[1];
                vec![
                    Vec2::new(lo, lo + rho),
                    Vec2::new(lo, hi),
                    Vec2::new(hi - rho, hi),
                ]
            }
            Model::RigBox(p) => {
                let (lo, hi) = (p.image_nf().lower(), p.image_nf().upper());
                vec![lo, Vec2::new(hi[0], lo[1]), hi, Vec2::new(lo[0], hi[1])]
            }
            Model::ImageChain(_) => Vec::new(),
        }
    }

    /// The goal image y* (rig scenarios).
    pub fn goal_image(&self) -> Option<Vec2> {
        match self {
            Model::ParallelChain(p) => Some(p.image_nf().goal()),
            Model::RigBox(p) => Some(p.image_nf().goal()),
            Model::ImageChain(_) => None,
        }
    }

    /// The goal point x* (rig scenarios).
    pub fn goal_point(&self) -> Option<Vec2> {
        match self {
            Model::ParallelChain(p) => Some(p.goal_point()),
            Model::RigBox(p) => Some(p.goal_point()),
            Model::ImageChain(_) => None,
        }
    }

    /// φ̃(y) on the rig's NF (None outside its domain or without a rig).
    pub fn phi_image(&self, y: Vec2) -> Option<f64> {
        match self {
            Model::ParallelChain(p) => p.image_nf().value(&y).ok(),
            Model::RigBox(p) => p.image_nf().value(&y).ok(),
            Model::ImageChain(_) => None,
        }
    }

    /// The signed distance of y to the boundary of the safe image set.
    pub fn boundary_distance(&self, y: Vec2) -> Option<f64> {
        match self {
            Model::ParallelChain(p) => Some(p.image_nf().boundary_distance(&y)),
            Model::RigBox(p) => Some(p.image_nf().boundary_distance(&y)),
            Model::ImageChain(_) => None,
        }
    }

    /// φ(x) = φ̃(c(x)) (None outside the safe set or without a rig).
    pub fn phi_task(&self, x: Vec2) -> Option<f64> {
        match self {
            Model::ParallelChain(p) => p.value(x).ok(),
            Model::RigBox(p) => p.value(x).ok(),
            Model::ImageChain(_) => None,
        }
    }

    /// The rig, if the scenario has one.
    pub fn rig(&self) -> Option<&Rig> {
        match self {
            Model::ParallelChain(p) => Some(p.rig()),
            Model::RigBox(p) => Some(p.rig()),
            Model::ImageChain(_) => None,
        }
    }

    /// Says in words which constraint of the safe set an
    /// [`fovservo::Error::OutsideDomain`] names; other errors as they are.
    pub fn explain(&self, e: &fovservo::Error) -> String {
        let fovservo::Error::OutsideDomain { constraint, slack } = *e else {
            return e.to_string();
        };
        let what = match (self, constraint) {
            (Model::ParallelChain(_), 0) => "y1 ≥ y_min (inside camera 1's view)",
            (Model::ParallelChain(_), 1) => "y2 − y1 ≥ collar (not farther than baseline/collar)",
            (Model::ParallelChain(_), 2) => "y2 ≤ y_max (inside camera 2's view)",
            (Model::RigBox(_), 0) => "y1 ≥ y_min of camera 1",
            (Model::RigBox(_), 1) => "y1 ≤ y_max of camera 1",
            (Model::RigBox(_), 2) => "y2 ≥ y_min of camera 2",
            (Model::RigBox(_), 3) => "y2 ≤ y_max of camera 2",
            _ => return e.to_string(),
        };
        format!("it violates {what} by {}", -slack)
    }

    /// The rig of a scenario file alone, without the NF's checks (for
    /// `check-rig`, which must explain a rig the box NF would refuse).
    ///
    /// # Errors
    /// As the `[rig]` table's validation.
    pub fn rig_of(file: &ScenarioFile) -> Result<Option<Rig>, ScenarioError> {
        let from_pixels = super::sim::intrinsics(file.camera.as_ref())?.map(|k| Fov::from_intrinsics(&k));
        file.rig.as_ref().map(|r| build_rig(r, from_pixels)).transpose()
    }

    pub(crate) fn build(file: &ScenarioFile) -> Result<Self, ScenarioError> {
        super::check_name(file.name.as_deref())?;
        let from_pixels = super::sim::intrinsics(file.camera.as_ref())?.map(|k| Fov::from_intrinsics(&k));
        let rig = file.rig.as_ref().map(|r| build_rig(r, from_pixels)).transpose()?;
        let goal = goal_image(&file.goal, rig.as_ref())?;
        match rig {
            Some(rig) => {
                let nav = match &file.nav {
                    Some(n) => n.clone(),
                    None => default_nav(file, &rig, &goal)?,
                };
                build_rig_nav(rig, &nav, &goal)
            }
            None => {
                let nav = file.nav.as_ref().ok_or_else(|| {
                    ScenarioError::new(
                        "nav",
                        "is missing: add a [nav] table (kind = \"chain\" with lower, upper, collars, k)",
                    )
                })?;
                build_image_chain(nav, &goal)
            }
        }
    }
}

/// The NF used for metrics when a classical scenario has no `[nav]`: the
/// chain NF with k = 4 and a collar of 5% of the FOV width (at most half the
/// goal's disparity) on a parallel rig, the box NF with K = I otherwise.
fn default_nav(file: &ScenarioFile, rig: &Rig, goal: &[f64]) -> Result<NavSection, ScenarioError> {
    let classical = file.controller.as_ref().is_some_and(|c| c.kind == "classical");
    if !classical {
        return Err(ScenarioError::new(
            "nav",
            "is missing: add a [nav] table (kind = \"chain\" with k and collar for a parallel rig, kind = \"box\" otherwise); \
             only a classical controller may omit it",
        ));
    }
    let empty = NavSection {
        kind: String::new(),
        k: None,
        collar: None,
        lower: None,
        upper: None,
        collars: None,
        gain: None,
        form: None,
    };
    Ok(match rig.kind() {
        RigKind::Parallel { .. } => {
            let f = rig.camera(0).fov;
            let disparity = match goal {
                [a, b] => b - a,
                _ => f.width(),
            };
            NavSection {
                kind: "chain".into(),
                k: Some(4.0),
                collar: Some((0.05 * f.width()).min(0.5 * disparity).max(f64::MIN_POSITIVE)),
                ..empty
            }
        }
        _ => NavSection {
            kind: "box".into(),
            ..empty
        },
    })
}

fn core_err(key: &str, shown: impl std::fmt::Display, e: fovservo::Error) -> ScenarioError {
    ScenarioError::new(key, format!("{shown} is not allowed: {e}"))
}

fn pair(key: &str, v: &[f64], what: &str) -> Result<[f64; 2], ScenarioError> {
    match v {
        [a, b] => Ok([*a, *b]),
        _ => Err(ScenarioError::new(
            key,
            format!("{v:?} has {} numbers; it must be {what}", v.len()),
        )),
    }
}

fn fov(key: &str, v: &[f64]) -> Result<Fov, ScenarioError> {
    let [lo, hi] = pair(key, v, "[y_min, y_max] (two numbers, y_min < y_max)")?;
    Fov::new(lo, hi).map_err(|e| core_err(key, format!("{v:?}"), e))
}

fn required<T: Copy>(key: &str, v: Option<T>, what: &str) -> Result<T, ScenarioError> {
    v.ok_or_else(|| ScenarioError::new(key, format!("is missing: {what}")))
}

fn build_rig(r: &RigSection, from_pixels: Option<Fov>) -> Result<Rig, ScenarioError> {
    let only = |key: &str, present: bool, kind: &str| {
        if present {
            Err(ScenarioError::new(
                key,
                format!("is not used by kind = \"{kind}\"; remove it"),
            ))
        } else {
            Ok(())
        }
    };
    only("rig.rows", r.rows.is_some(), &r.kind)?;
    only("rig.intrinsics", r.intrinsics.is_some(), &r.kind)?;
    only("rig.pose", r.pose.is_some(), &r.kind)?;
    match r.kind.as_str() {
        "parallel" | "orthogonal" => {
            only("rig.camera", r.camera.is_some(), &r.kind)?;
            let baseline = required(
                "rig.baseline",
                r.baseline,
                "the distance δ between the pinholes [m], a number > 0",
            )?;
            let baseline = super::sim::positive("rig.baseline", baseline)?;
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

fn goal_image(g: &GoalSection, rig: Option<&Rig>) -> Result<Vec<f64>, ScenarioError> {
    match (&g.image, &g.point, rig) {
        (Some(_), Some(_), _) => Err(ScenarioError::new(
            "goal.point",
            "give either goal.image or goal.point, not both",
        )),
        (Some(y), None, _) => {
            if let Some(bad) = y.iter().find(|v| !v.is_finite()) {
                return Err(ScenarioError::new(
                    "goal.image",
                    format!("{bad} is not a finite number"),
                ));
            }
            Ok(y.clone())
        }
        (None, Some(_), None) => Err(ScenarioError::new(
            "goal.point",
            "a world point needs a [rig] to be imaged; give goal.image instead",
        )),
        (None, Some(p), Some(rig)) => {
            let [x1, x2] = pair("goal.point", p, "[x1, x2] [m]")?;
            let x = Vec2::new(x1, x2);
            rig.visibility(x)
                .map_err(|u| ScenarioError::new("goal.point", format!("{p:?} is not visible: {u}")))?;
            let y = rig
                .image(x)
                .map_err(|u| ScenarioError::new("goal.point", format!("{p:?}: {u}")))?;
            Ok(vec![y[0], y[1]])
        }
        (None, None, _) => Err(ScenarioError::new(
            "goal.image",
            "is missing: give goal.image = [y1, y2] (normalised image coordinates) or goal.point = [x1, x2]",
        )),
    }
}

fn unused(key: &str, present: bool, why: &str) -> Result<(), ScenarioError> {
    if present {
        Err(ScenarioError::new(key, format!("is not used {why}; remove it")))
    } else {
        Ok(())
    }
}

fn build_rig_nav(rig: Rig, nav: &NavSection, goal: &[f64]) -> Result<Model, ScenarioError> {
    let [g1, g2] = pair("goal.image", goal, "[y1, y2] for a rig")?;
    let goal = Vec2::new(g1, g2);
    unused(
        "nav.lower",
        nav.lower.is_some(),
        "with a [rig] (the FOV gives the limits)",
    )?;
    unused(
        "nav.upper",
        nav.upper.is_some(),
        "with a [rig] (the FOV gives the limits)",
    )?;
    unused(
        "nav.collars",
        nav.collars.is_some(),
        "with a [rig]; use nav.collar",
    )?;
    let goal_err =
        |e: fovservo::Error| ScenarioError::new("goal.image", format!("{:?} is not allowed: {e}", [g1, g2]));
    match (nav.kind.as_str(), rig.kind()) {
        ("chain", RigKind::Parallel { .. }) => {
            unused("nav.gain", nav.gain.is_some(), "by the chain NF")?;
            let form = nav.form()?;
            let k = required(
                "nav.k",
                nav.k,
                "the chain exponent, a number > 3.5 (form = \"affine\": ≥ 1.5)",
            )?;
            let collar = required(
                "nav.collar",
                nav.collar,
                "ρ, the smallest disparity y2 − y1 allowed, a number > 0 (depth ≤ baseline/ρ)",
            )?;
            if !(collar.is_finite() && collar > 0.0) {
                return Err(ScenarioError::new(
                    "nav.collar",
                    format!(
                        "{collar} is not allowed: the collar must be > 0, or the safe set is not compact"
                    ),
                ));
            }
            let f = rig.camera(0).fov;
            let nf = ChainNf::<2>::with_form(f.min(), f.max(), &[0.0, collar, 0.0], k, goal, form).map_err(
                |e| match e {
                    fovservo::Error::ExponentTooSmall { .. }
                    | fovservo::Error::AffineExponentTooSmall { .. }
                    | fovservo::Error::NonFinite { name: "k", .. } => core_err("nav.k", k, e),
                    fovservo::Error::GoalNotInside { .. } => goal_err(e),
                    _ => core_err("nav.collar", collar, e),
                },
            )?;
            Pullback::new(rig, nf).map(Model::ParallelChain).map_err(goal_err)
        }
        ("chain", _) => Err(ScenarioError::new(
            "nav.kind",
            "\"chain\" is for the parallel rig, whose image is the triangle y_min ≤ y1 < y2 ≤ y_max; \
             orthogonal and general rigs image onto a box: use kind = \"box\"",
        )),
        ("box", RigKind::Parallel { .. }) => Err(ScenarioError::new(
            "nav.kind",
            "\"box\" needs a rig whose visible set is a compact quadrilateral; the parallel rig's is an \
             unbounded cone: use kind = \"chain\"",
        )),
        ("box", _) => {
            let form = nav.form()?;
            if form == fovservo::Form::Paper {
                unused(
                    "nav.k",
                    nav.k.is_some(),
                    "by the paper's box NF (eq. 2.21; form = \"affine\" takes k ≥ 2)",
                )?;
            }
            unused("nav.collar", nav.collar.is_some(), "by the box NF")?;
            let hyp = rig.visible_set().hypothesis();
            if !hyp.all() {
                let mut failed = Vec::new();
                if !hyp.compact {
                    failed.push("the visible set is not compact");
                }
                if !hyp.ray_corner_quadrilateral {
                    failed
                        .push("its corners are not the four crossings of a camera-1 ray with a camera-2 ray");
                }
                if !hyp.baseline_misses {
                    failed.push("the line through both pinholes meets it");
                }
                return Err(ScenarioError::new(
                    "rig",
                    format!(
                        "this rig does not satisfy the hypotheses of Conjecture 2.1 ({}), so the box NF \
                         is not a navigation function on its visible set",
                        failed.join("; ")
                    ),
                ));
            }
            let k = nav.gain.unwrap_or([[1.0, 0.0], [0.0, 1.0]]);
            if let Some(v) = k.iter().flatten().find(|v| !v.is_finite() || v.abs() > 1e6) {
                return Err(ScenarioError::new(
                    "nav.gain",
                    format!(
                        "{} is not allowed: every entry must be a finite number of magnitude at most 1e6 \
                         (beyond that, f64 arithmetic loses the NF's other terms)",
                        super::sim::short(*v)
                    ),
                ));
            }
            let gain = Mat2::new(k[0][0], k[0][1], k[1][0], k[1][1]);
            let [f1, f2] = rig.fovs();
            let (lo, hi) = ([f1.min(), f2.min()], [f1.max(), f2.max()]);
            let nf = match form {
                fovservo::Form::Paper => BoxNf::new(lo, hi, gain, goal),
                fovservo::Form::Affine => {
                    let exponent = required("nav.k", nav.k, "the affine box NF's exponent, a number ≥ 2")?;
                    BoxNf::affine(lo, hi, gain, exponent, goal)
                }
            }
            .map_err(|e| match e {
                fovservo::Error::GoalNotInside { .. } => goal_err(e),
                fovservo::Error::AffineExponentTooSmall { k, .. }
                | fovservo::Error::NonFinite { name: "k", value: k } => core_err("nav.k", k, e),
                _ => core_err("nav.gain", format!("{k:?}"), e),
            })?;
            Pullback::new(rig, nf).map(Model::RigBox).map_err(goal_err)
        }
        (other, _) => Err(ScenarioError::new(
            "nav.kind",
            format!("\"{other}\" is not an NF kind; use \"chain\" or \"box\""),
        )),
    }
}

fn build_image_chain(nav: &NavSection, goal: &[f64]) -> Result<Model, ScenarioError> {
    if nav.kind != "chain" {
        return Err(ScenarioError::new(
            "nav.kind",
            format!(
                "\"{}\" without a [rig] is not supported; an image-space NF alone must be kind = \"chain\" \
                 (with lower, upper, collars, k)",
                nav.kind
            ),
        ));
    }
    unused(
        "nav.collar",
        nav.collar.is_some(),
        "without a [rig]; give nav.collars = [ρ_0, ..., ρ_n]",
    )?;
    unused("nav.gain", nav.gain.is_some(), "by the chain NF")?;
    let lower = required("nav.lower", nav.lower, "y_0, the chain's lower end")?;
    let upper = required("nav.upper", nav.upper, "y_{n+1}, the chain's upper end")?;
    let form = nav.form()?;
    let k = required(
        "nav.k",
        nav.k,
        "the chain exponent, a number > (2n + 3)/2 (form = \"affine\": ≥ (n + 1)/2)",
    )?;
    let collars = nav
        .collars
        .as_deref()
        .ok_or_else(|| ScenarioError::new("nav.collars", "is missing: [ρ_0, ..., ρ_n], n + 1 numbers ≥ 0"))?;
    let n = goal.len();
    if n == 0 || n > IMAGE_CHAIN_MAX {
        return Err(ScenarioError::new(
            "goal.image",
            format!("has {n} numbers; the chain dimension n must be 1 to {IMAGE_CHAIN_MAX}"),
        ));
    }
    if collars.len() != n + 1 {
        return Err(ScenarioError::new(
            "nav.collars",
            format!(
                "has {} numbers; with a goal of n = {n} numbers it needs n + 1 = {}",
                collars.len(),
                n + 1
            ),
        ));
    }
    fn make<const N: usize>(
        lower: f64,
        upper: f64,
        collars: &[f64],
        k: f64,
        goal: &[f64],
        form: fovservo::Form,
    ) -> Result<ChainNf<N>, ScenarioError> {
        ChainNf::<N>::with_form(lower, upper, collars, k, VecN::<N>::from_column_slice(goal), form).map_err(
            |e| {
                let key = match e {
                    fovservo::Error::ExponentTooSmall { .. }
                    | fovservo::Error::AffineExponentTooSmall { .. } => "nav.k",
                    fovservo::Error::GoalNotInside { .. } => "goal.image",
                    fovservo::Error::NotPositive { .. } => "nav.collars",
                    fovservo::Error::EmptyRange {
                        name: "[lower, upper]",
                        ..
                    } => "nav.lower",
                    fovservo::Error::EmptyRange { .. } => "nav.collars",
                    _ => "nav",
                };
                ScenarioError::new(key, format!("is not allowed: {e}"))
            },
        )
    }
    let m = match n {
        1 => ChainModel::N1(make(lower, upper, collars, k, goal, form)?),
        2 => ChainModel::N2(make(lower, upper, collars, k, goal, form)?),
        3 => ChainModel::N3(make(lower, upper, collars, k, goal, form)?),
        4 => ChainModel::N4(make(lower, upper, collars, k, goal, form)?),
        5 => ChainModel::N5(make(lower, upper, collars, k, goal, form)?),
        _ => ChainModel::N6(make(lower, upper, collars, k, goal, form)?),
    };
    Ok(Model::ImageChain(m))
}
