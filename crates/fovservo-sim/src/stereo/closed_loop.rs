//! The 3-D closed loop: the one closed loop ([`crate::closed_loop`]) on the
//! rectified stereo pair, with a point (kinematic or point mass) as the plant.
//!
//! ```text
//! X ──stereo pair──► pixels (both columns and rows) ──servo──► u or τ ──► plant ──► X
//! ```
//!
//! The camera is continuous and exact, or sampled: at each frame both
//! cameras measure column and row in pixels with Gaussian noise, optional
//! rounding and a residual row offset; the servo fuses the two rows (their
//! mean), refuses a frame whose rows disagree by more than the tolerance,
//! and the largest disagreement is reported.

use fovservo::stereo::{PrismNf, StereoRig};
use fovservo::Intrinsics;

use crate::closed_loop::{CameraModel, ClosedLoop, Exit, Law, RunResult, Sample, Sampling, Start};
pub use crate::plant::StereoPlant;

/// The law of a 3-D run.
pub type StereoLaw = Law<3>;
/// A 3-D closed loop ready to run.
pub type StereoLoop = ClosedLoop<PrismNf, StereoRig, StereoPlant, 3>;
/// A 3-D start.
pub type StereoStart = Start<3>;
/// One 3-D trace sample.
pub type StereoSample = Sample<3>;
/// The located 3-D exit.
pub type StereoExit = Exit<3>;
/// Everything a 3-D run produced but its trace.
pub type StereoRun = RunResult<3>;

/// A sampled stereo camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoCamera {
    /// Frame rate [Hz].
    pub rate: f64,
    /// Latency [frames].
    pub latency: usize,
    /// Gaussian pixel noise σ [px] on each of the four measured numbers.
    pub noise_px: f64,
    /// Round each measurement to whole pixels.
    pub quantize: bool,
    /// Focal length [px] and principal point `[cx, cy]` [px] of both
    /// cameras (needed for noise and rounding).
    pub pixels: Option<(f64, [f64; 2])>,
    /// Camera 2's rows measured this many pixels below camera 1's (a
    /// residual rectification error).
    pub row_offset_px: f64,
    /// Drop a frame whose rows disagree by more than this [px].
    pub row_tolerance_px: Option<f64>,
}

impl StereoCamera {
    /// The loop's camera model for this camera and the controller's focal
    /// length over the true one (`None`: continuous and exact).
    pub fn model(camera: Option<&StereoCamera>, focal_scale: f64) -> CameraModel {
        let Some(c) = camera else {
            return CameraModel {
                focal_scale,
                ..CameraModel::default()
            };
        };
        let axis = |focal: f64, principal: f64| Intrinsics {
            focal,
            principal,
            width: 2.0 * principal,
        };
        CameraModel {
            sampling: Some(Sampling {
                rate: c.rate,
                latency: c.latency,
                noise_px: c.noise_px,
                quantize: c.quantize,
            }),
            intrinsics: c.pixels.map(|(f, [cx, _])| axis(f, cx)),
            rows: c.pixels.map(|(f, [_, cy])| axis(f, cy)),
            focal_scale,
            row_offset_px: c.row_offset_px,
            row_tolerance_px: c.row_tolerance_px,
        }
    }
}
