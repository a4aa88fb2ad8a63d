//! 3-D rectified stereo: the closed loop, scenarios, sweeps and the prism
//! NF's certification, on top of `fovservo::stereo`.

pub mod certify;
pub mod closed_loop;
pub mod scenario;
pub mod sweep;

pub use closed_loop::{StereoLaw, StereoLoop, StereoPlant, StereoRun, StereoSample, StereoStart};
pub use scenario::StereoScenario;
