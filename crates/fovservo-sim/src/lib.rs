//! # fovservo-sim — scenarios, plants and closed-loop simulation
//!
//! Everything around the allocation-free core that a study needs: scenario
//! files (TOML, validated with errors that name the key, the value and what
//! is allowed) and built-in presets.

pub mod certify;
pub mod closed_loop;
pub mod compare;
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
pub use plant::{Arm2, Plant};
pub use scenario::{presets, AnyLoop, AnyScenario, Model, Scenario, ScenarioError, Simulation};
