//! # fovservo-sim — scenarios, plants and closed-loop simulation
//!
//! Everything around the allocation-free core that a study needs: scenario
//! files (TOML, validated with errors that name the key, the value and what
//! is allowed) and built-in presets.

pub mod scenario;

pub use scenario::{presets, Model, Scenario, ScenarioError};
