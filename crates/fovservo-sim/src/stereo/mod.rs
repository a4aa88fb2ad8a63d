//! 3-D rectified stereo: the one closed loop ([`crate::closed_loop`]) on
//! the stereo pair's types, on top of `fovservo::stereo`; its scenarios are
//! [`crate::Scenario`]s with `[rig] kind = "stereo"`, its sweeps the one
//! [`crate::sweep`], its certificate the one [`crate::certify`]. See
//! `docs/stereo.md`.

pub mod closed_loop;

pub use crate::scenario::StereoScenario;
pub use closed_loop::{StereoLaw, StereoLoop, StereoPlant, StereoRun, StereoSample, StereoStart};
