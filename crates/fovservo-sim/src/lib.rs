//! # fovservo-sim — scenarios, plants and closed-loop simulation
//!
//! Everything around the allocation-free core that a study needs: scenario
//! files (TOML, validated with errors that name the key, the value and what
//! is allowed) and built-in presets.

pub mod certify;
pub mod closed_loop;
pub mod compare;
mod events;
pub mod files;
pub mod interrupt;
pub mod noise;
pub mod ode;
pub mod plant;
pub mod scenario;
pub mod stereo;
pub mod sweep;
pub mod tuning;

pub use closed_loop::{ClosedLoop, Law, Outcome, RunResult, Sample, Settings, Start};
pub use plant::{Arm2, Plant, PlantModel, StereoPlant};
pub use scenario::{
    presets, AnyLoop, AnyScenario, Model, Scenario, ScenarioError, ScenarioOf, Simulation, StereoScenario,
};

/// Compile-time check: what the parallel sweeps and certifiers share
/// across threads is `Send + Sync` (a type that stops being so fails to
/// build here, not at a distant `par_iter`).
const _: fn() = || {
    fn shared<T: Send + Sync>() {}
    shared::<ClosedLoop<fovservo::ChainNf<2>>>();
    shared::<ClosedLoop<fovservo::BoxNf>>();
    shared::<stereo::closed_loop::StereoLoop>();
    shared::<fovservo::stereo::StereoPullback>();
    shared::<AnyLoop>();
    shared::<AnyScenario>();
    shared::<Simulation>();
};
