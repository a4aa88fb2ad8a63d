//! The validated geometry and NF of a planar scenario (the stereo pair's is
//! a [`fovservo::stereo::StereoPullback`]); `rig.rs` and `nav.rs` build them.

use fovservo::stereo::StereoPullback;
use fovservo::{BoxNf, ChainNf, Fov, NavigationFunction, Pullback, Rig, Vec2};

use super::file::ScenarioFile;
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
    /// [`fovservo::Error::OutsideDomain`] names (each NF names its own,
    /// [`NavigationFunction::write_constraint`]); other errors as they are.
    pub fn explain(&self, e: &fovservo::Error) -> String {
        match self {
            Model::ParallelChain(p) => violation(p.image_nf(), e),
            Model::RigBox(p) => violation(p.image_nf(), e),
            Model::ImageChain(m) => match m {
                ChainModel::N1(nf) => violation(nf, e),
                ChainModel::N2(nf) => violation(nf, e),
                ChainModel::N3(nf) => violation(nf, e),
                ChainModel::N4(nf) => violation(nf, e),
                ChainModel::N5(nf) => violation(nf, e),
                ChainModel::N6(nf) => violation(nf, e),
            },
        }
    }

    /// The rig of a scenario file alone, without the NF's checks (for
    /// `check-rig`, which must explain a rig the box NF would refuse).
    ///
    /// # Errors
    /// As the `[rig]` table's validation.
    pub fn rig_of(file: &ScenarioFile) -> Result<Option<Rig>, ScenarioError> {
        let from_pixels = super::camera::intrinsics(file.camera.as_ref())?.map(|k| Fov::from_intrinsics(&k));
        file.rig
            .as_ref()
            .map(|r| super::rig::planar_rig(r, from_pixels))
            .transpose()
    }

    pub(crate) fn build(file: &ScenarioFile) -> Result<Self, ScenarioError> {
        super::check_name(file.name.as_deref())?;
        let from_pixels = super::camera::intrinsics(file.camera.as_ref())?.map(|k| Fov::from_intrinsics(&k));
        let rig = file
            .rig
            .as_ref()
            .map(|r| super::rig::planar_rig(r, from_pixels))
            .transpose()?;
        let goal = super::nav::planar_goal(&file.goal, rig.as_ref())?;
        match rig {
            Some(rig) => {
                let nav = match &file.nav {
                    Some(n) => n.clone(),
                    None => super::nav::default_nav(file, &rig, &goal)?,
                };
                super::nav::rig_nav(rig, &nav, &goal)
            }
            None => {
                let nav = file.nav.as_ref().ok_or_else(|| {
                    ScenarioError::new(
                        "nav",
                        "is missing: add a [nav] table (kind = \"chain\" with lower, upper, collars, k)",
                    )
                })?;
                super::nav::image_chain(nav, &goal)
            }
        }
    }
}

/// "it violates CONSTRAINT by AMOUNT" for a point outside `nf`'s domain
/// ([`fovservo::nav::write_violation`]); other errors as they are.
pub(crate) fn violation<const N: usize, F: NavigationFunction<N>>(nf: &F, e: &fovservo::Error) -> String {
    let mut s = String::new();
    // Writing into a String cannot fail.
    let _ = fovservo::nav::write_violation(nf, e, &mut s);
    s
}

/// The stereo pair's rig, prism NF and goal, validated.
pub(crate) fn stereo(file: &ScenarioFile) -> Result<StereoPullback, ScenarioError> {
    super::check_name(file.name.as_deref())?;
    let r = file
        .rig
        .as_ref()
        .ok_or_else(|| ScenarioError::new("rig", "is missing"))?;
    let rig = super::rig::stereo_rig(r)?;
    let goal = super::nav::stereo_goal(file, &rig)?;
    let nav = super::nav::stereo_nav(file, &rig, goal)?;
    let nf = super::nav::prism_nf(&nav, &rig, goal)?;
    StereoPullback::new(rig, nf).map_err(|e| ScenarioError::new("goal", e.to_string()))
}
