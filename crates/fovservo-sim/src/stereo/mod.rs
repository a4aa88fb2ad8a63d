//! 3-D rectified stereo: the closed loop (kinematic point, point mass;
//! continuous or sampled camera with row fusion, the shield, calibration
//! errors), scenarios (`[rig] kind = "stereo"`), sweeps and the prism NF's
//! certification, on top of `fovservo::stereo`. See `docs/stereo.md`.

pub mod certify;
pub mod closed_loop;
pub mod scenario;
pub mod sweep;

pub use closed_loop::{StereoLaw, StereoLoop, StereoPlant, StereoRun, StereoSample, StereoStart};
pub use scenario::StereoScenario;
