//! A validated simulation, per rig: the sections built in order into
//! everything a run needs, and the closed loop.

use fovservo::stereo::{PrismNf, StereoPullback, StereoRig};
use fovservo::{Pullback, Rig, Vec2};

use super::camera::{
    calibrated_model, measurement_error_bound, planar_camera, stereo_calibrated, stereo_camera,
    stereo_error_bounds,
};
use super::controller::{check_held_damping, planar_law, stereo_law};
use super::file::{ControllerSection, ScenarioFile};
use super::plant::{planar_plant, stereo_plant};
use super::settings::{build_settings, check_camera_timing};
use super::shield::{build_shield, ShieldWords, PLANAR, STEREO};
use super::start::{planar_starts, stereo_starts};
use super::values::{err, required};
use super::{Model, ScenarioError};
use crate::closed_loop::{CameraModel, ClosedLoop, Law, Settings, Start};
use crate::plant::{Plant, StereoPlant};

/// A validated simulation of either rig: everything a run needs. `M` is the
/// validated geometry and NF ([`Model`] for the planar rigs,
/// [`StereoPullback`] for the stereo pair), `P` the plant, `N` the image
/// dimension; [`Simulation`] alone is the planar one, [`StereoSimulation`]
/// the stereo one.
#[derive(Debug, Clone)]
pub struct Simulation<M = Model, P = Plant, const N: usize = 2> {
    /// The true geometry and NF.
    pub model: M,
    /// The controller's (calibrated) geometry with the same NF.
    pub controller_model: M,
    /// The plant.
    pub plant: P,
    /// The law.
    pub law: Law<N>,
    /// The camera.
    pub camera: CameraModel,
    /// Settings.
    pub settings: Settings,
    /// The starts.
    pub starts: Vec<Start<N>>,
    /// The sampled-data shield, when on.
    pub shield: Option<fovservo::control::Shield>,
}

impl<M, P: Copy, const N: usize> Simulation<M, P, N> {
    /// The closed loop of this simulation on the true NF `truth` and the
    /// controller's `controller` (the models' pullbacks).
    fn loop_on<F, C>(
        &self,
        truth: Pullback<F, C, N>,
        controller: Pullback<F, C, N>,
    ) -> ClosedLoop<F, C, P, N> {
        ClosedLoop {
            truth,
            controller,
            plant: self.plant,
            law: self.law,
            camera: self.camera,
            settings: self.settings,
            shield: self.shield,
        }
    }
}

/// A validated stereo simulation.
pub type StereoSimulation = Simulation<StereoPullback, StereoPlant, 3>;

/// The closed loop of a stereo simulation.
pub type StereoLoop = ClosedLoop<PrismNf, StereoRig, StereoPlant, 3>;

/// A closed loop for either NF kind.
#[derive(Debug, Clone, Copy)]
pub enum AnyLoop {
    /// Parallel rig with the chain NF.
    Chain(ClosedLoop<fovservo::ChainNf<2>>),
    /// Box NF rig.
    Box(ClosedLoop<fovservo::BoxNf>),
}

impl AnyLoop {
    /// Runs one start.
    ///
    /// # Errors
    /// As [`ClosedLoop::run`].
    pub fn run(
        &self,
        start: Start,
        observer: &mut impl crate::closed_loop::Observer,
    ) -> Result<crate::closed_loop::RunResult, crate::closed_loop::RunError> {
        match self {
            AnyLoop::Chain(l) => l.run(start, observer),
            AnyLoop::Box(l) => l.run(start, observer),
        }
    }

    /// The true rig.
    pub fn rig(&self) -> &Rig {
        match self {
            AnyLoop::Chain(l) => l.truth.rig(),
            AnyLoop::Box(l) => l.truth.rig(),
        }
    }
}

impl Simulation {
    /// The goal image y*.
    pub fn goal_image(&self) -> Vec2 {
        self.model.goal_image().expect("simulations have a rig")
    }

    /// The closed loop.
    pub fn closed_loop(&self) -> AnyLoop {
        match (self.model, self.controller_model) {
            (Model::ParallelChain(truth), Model::ParallelChain(controller)) => {
                AnyLoop::Chain(self.loop_on(truth, controller))
            }
            (Model::RigBox(truth), Model::RigBox(controller)) => {
                AnyLoop::Box(self.loop_on(truth, controller))
            }
            _ => unreachable!("the calibrated model is built from the true one"),
        }
    }
}

/// The `[controller]` table, which every simulation needs.
fn controller_section(file: &ScenarioFile) -> Result<&ControllerSection, ScenarioError> {
    required(
        "controller",
        file.controller.as_ref(),
        "add a [controller] table with kind = \"nf\" | \"classical\" and order = 1 | 2",
    )
}

/// The largest damping a force law holds for a frame behind a sampled
/// camera ([`check_held_damping`]): B, or with the shaped damping its value
/// at the view's edge, `B(1) = √(1 + c) B` (φ < 1 inside, and the factor
/// grows with φ); `None` for a law without one.
fn held_damping<const N: usize>(law: &Law<N>) -> Option<fovservo::MatN<N>> {
    match law {
        Law::NfSecond(l) => Some(l.damping_at(1.0)),
        Law::ClassicalForce { damping, .. } => Some(*damping),
        Law::CbfForce(l) => Some(l.damping()),
        _ => None,
    }
}

/// Builds the simulation part of a planar scenario.
pub(crate) fn planar(file: &ScenarioFile, model: &Model) -> Result<Simulation, ScenarioError> {
    let controller = controller_section(file)?;
    let plant = planar_plant(file.plant.as_ref(), controller.order)?;
    let camera = planar_camera(file.camera.as_ref())?;
    let cal = file
        .camera
        .as_ref()
        .and_then(|c| c.calibration)
        .unwrap_or_default();
    let controller_model = calibrated_model(model, &cal, camera.focal_scale)?;
    if let Plant::Arm(arm) = &plant {
        super::arm::check_arm(arm, model)?;
        if camera.sampling.is_some() {
            return Err(err(
                "camera.rate",
                "a sampled camera with an arm is refused: the sampled-data shield covers a point and a point mass \
                 (the held motion of an arm's feature is not a parabola it can check), and without it a held \
                 command can carry the feature out of view; use a continuous camera (remove camera.rate) or \
                 plant.kind = \"point-mass\"",
            ));
        }
    }
    // The law is built from what the controller believes (its goal, its
    // tuning at the goal), as a real controller's would be.
    let law = match &controller_model {
        Model::ParallelChain(p) => planar_law(controller, p, &plant, camera.sampling.map(|s| s.rate))?,
        Model::RigBox(p) => planar_law(controller, p, &plant, camera.sampling.map(|s| s.rate))?,
        Model::ImageChain(_) => {
            return Err(err(
                "rig",
                "is missing: a simulation needs a [rig] (the cameras) as well as the NF",
            ))
        }
    };
    let point_mass = match plant {
        Plant::PointMass { mass, .. } => Some(mass),
        _ => None,
    };
    let error = measurement_error_bound(&camera);
    let built = Built {
        model: *model,
        controller_model,
        plant,
        law,
        camera,
    };
    built.finish(file, controller, point_mass, error, &PLANAR, |plant, law| {
        planar_starts(file, model, controller, plant, law)
    })
}

/// Builds the simulation part of a stereo scenario.
pub(crate) fn stereo(file: &ScenarioFile, phi: &StereoPullback) -> Result<StereoSimulation, ScenarioError> {
    let mut camera = stereo_camera(file)?;
    let c = controller_section(file)?;
    let plant = stereo_plant(file, c.order)?;
    // The law from what the controller believes (goal, tuning at the goal).
    let (controller, focal_scale) = stereo_calibrated(file, phi)?;
    camera.focal_scale = focal_scale;
    let law = stereo_law(c, &controller, &plant)?;
    let point_mass = match plant {
        StereoPlant::PointMass { mass, .. } => Some(mass),
        StereoPlant::Kinematic => None,
    };
    // ε = (3σ + ½ if rounded)/f' per image coordinate (f' believed), the
    // fused row's with half the accepted row disagreement besides.
    let (error, row_error) = stereo_error_bounds(&camera);
    let built = Built {
        model: *phi,
        controller_model: controller,
        plant,
        law,
        camera,
    };
    let mut sim = built.finish(file, c, point_mass, error, &STEREO, |plant, law| {
        stereo_starts(file, phi, plant, law)
    })?;
    sim.shield = sim
        .shield
        .map(|s| s.with_coordinate_error(2, row_error))
        .transpose()
        .map_err(|e| {
            err(
                "camera.row_tolerance",
                format!("gives a row error bound the shield refuses: {e}"),
            )
        })?;
    Ok(sim)
}

/// A simulation's models, plant, law and camera, built (and checked) in
/// each rig's own way.
struct Built<M, P, const N: usize> {
    model: M,
    controller_model: M,
    plant: P,
    law: Law<N>,
    camera: CameraModel,
}

impl<M, P, const N: usize> Built<M, P, N> {
    /// The rest of the simulation, in the order every rig checks it: the
    /// settings and the camera's timing, the starts (`starts` of the plant
    /// and law), a damping force held by a sampled camera on a point mass
    /// of mass `point_mass`, the shield with the measurement error bound
    /// `error` \[normalised\].
    fn finish(
        self,
        file: &ScenarioFile,
        controller: &ControllerSection,
        point_mass: Option<f64>,
        error: f64,
        words: &ShieldWords,
        starts: impl FnOnce(&P, &Law<N>) -> Result<Vec<Start<N>>, ScenarioError>,
    ) -> Result<Simulation<M, P, N>, ScenarioError> {
        let Built {
            model,
            controller_model,
            plant,
            law,
            camera,
        } = self;
        let settings = build_settings(file)?;
        if let Some(s) = camera.sampling {
            check_camera_timing(s.rate, s.latency, settings.t_end)?;
        }
        let starts = starts(&plant, &law)?;
        if let (Some(mass), Some(s)) = (point_mass, camera.sampling) {
            if let Some(b) = held_damping(&law) {
                check_held_damping(&b, mass, s.rate)?;
            }
        }
        let shield = build_shield(
            controller,
            &law,
            point_mass.is_some(),
            camera.sampling.map(|s| s.rate),
            error,
            words,
        )?;
        Ok(Simulation {
            model,
            controller_model,
            plant,
            law,
            camera,
            settings,
            starts,
            shield,
        })
    }
}

impl StereoSimulation {
    /// The goal image y*.
    pub fn goal_image(&self) -> fovservo::stereo::Vec3 {
        fovservo::NavigationFunction::goal(self.model.image_nf())
    }

    /// The closed loop.
    pub fn closed_loop(&self) -> StereoLoop {
        self.loop_on(self.model, self.controller_model)
    }
}
