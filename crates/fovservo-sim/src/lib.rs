//! # fovservo-sim — scenarios, plants and closed-loop simulation
//!
//! Everything around the allocation-free core that a study needs: scenario
//! files (TOML, validated with errors that name the key, the value and what
//! is allowed) and built-in presets.

pub mod arm;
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
pub mod sweep;
pub mod text;
pub mod tuning;

pub use closed_loop::{ClosedLoop, Law, Outcome, RunResult, Sample, Settings, Start};
pub use plant::{Arm2, Plant, PlantModel, StereoPlant};
pub use scenario::{
    presets, AnyLoop, AnyScenario, Model, Scenario, ScenarioError, ScenarioOf, Simulation, StereoLoop,
    StereoScenario, StereoSimulation,
};

/// The stereo pair's names for the one closed loop's and scenario's types
/// at N = 3 (`[rig] kind = "stereo"`); nothing here is stereo's own code.
/// See `docs/stereo.md`.
pub mod stereo {
    pub use crate::plant::StereoPlant;
    pub use crate::scenario::{StereoLoop, StereoScenario, StereoSimulation};

    /// The law of a 3-D run.
    pub type StereoLaw = crate::closed_loop::Law<3>;
    /// A 3-D start.
    pub type StereoStart = crate::closed_loop::Start<3>;
    /// One 3-D trace sample.
    pub type StereoSample = crate::closed_loop::Sample<3>;
    /// The located 3-D exit.
    pub type StereoExit = crate::closed_loop::Exit<3>;
    /// Everything a 3-D run produced but its trace.
    pub type StereoRun = crate::closed_loop::RunResult<3>;
}

/// Compile-time check: what the parallel sweeps and certifiers share
/// across threads is `Send + Sync` (a type that stops being so fails to
/// build here, not at a distant `par_iter`).
const _: fn() = || {
    fn shared<T: Send + Sync>() {}
    shared::<ClosedLoop<fovservo::ChainNf<2>>>();
    shared::<ClosedLoop<fovservo::BoxNf>>();
    shared::<StereoLoop>();
    shared::<StereoSimulation>();
    shared::<fovservo::stereo::StereoPullback>();
    shared::<AnyLoop>();
    shared::<AnyScenario>();
    shared::<Simulation>();
};
