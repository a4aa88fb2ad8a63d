//! The simulated cameras: what the pair measures of the true image, and the
//! pixel calibration the controller believes.
//!
//! ```text
//! planar   u_i = f y_i + c + n_i                 i = 1, 2 (one column per camera)
//! stereo   u_r = f y1 + c_x + n,  u_l = f y2 + c_x + n      (camera 1 right, 2 left)
//!          v_r = f y3 + c_y + n,  v_l = f y3 + c_y + o + n  (o: residual row offset:
//!          camera 2 sees the point o px lower, and the view is where both rows are in it)
//! noise    n ~ N(0, σ_px²) per number, then optional rounding to whole pixels
//! belief   the controller normalises with f · focal_scale (a focal-length error)
//! ```

use fovservo::servo::{PinholeIntrinsics, Pixel};
use fovservo::stereo::{Mat3, StereoRig, Vec3};
use fovservo::{
    Calibration, CameraMap, Fov, Intrinsics, PlanarCalibration, PlanarPixels, Rig, StereoCalibration,
    StereoPixels, Vec2, VecN,
};

use crate::noise::Gaussian;

/// A sampled camera: frame rate, latency, noise and quantization.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Frame rate \[Hz\].
    pub rate: f64,
    /// Latency \[frames\].
    pub latency: usize,
    /// Gaussian pixel noise σ \[px\] on each measured number.
    pub noise_px: f64,
    /// Round each measurement to the pixel grid.
    pub quantize: bool,
}

/// How the cameras measure and how the controller interprets it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// `None`: continuous and exact (up to calibration).
    pub sampling: Option<Sampling>,
    /// Pixel intrinsics of the image columns, both cameras (focal length,
    /// principal point, width); `None`: no pixels (normalised coordinates).
    pub intrinsics: Option<Intrinsics>,
    /// Stereo: the intrinsics of the image rows.
    pub rows: Option<Intrinsics>,
    /// The controller's focal length over the true one (1 = exact).
    pub focal_scale: f64,
    /// Stereo: camera 2's rows measured this many pixels below camera 1's
    /// (a residual rectification error).
    pub row_offset_px: f64,
    /// Stereo: drop a frame whose rows disagree by more than this \[px\].
    pub row_tolerance_px: Option<f64>,
}

impl Default for CameraModel {
    fn default() -> Self {
        Self {
            sampling: None,
            intrinsics: None,
            rows: None,
            focal_scale: 1.0,
            row_offset_px: 0.0,
            row_tolerance_px: None,
        }
    }
}

/// What a simulated pair delivers in one frame.
#[derive(Debug, Clone, Copy)]
pub enum Measured<const N: usize, P> {
    /// Pixels of both cameras, and their row disagreement \[px\] (stereo).
    Pixels(P, Option<f64>),
    /// Without intrinsics: the normalised image the controller reads.
    Normalised(VecN<N>),
}

/// A rig the simulator can take pictures with: the camera map, the pixels it
/// measures, and the calibration the controller normalises them with.
pub trait SimulatedPair<const N: usize>: CameraMap<N> + Copy {
    /// The controller's pixel calibration.
    type Calibration: Calibration<N> + Copy;

    /// The calibration the controller believes (the focal length scaled by
    /// `focal_scale`); unit intrinsics without pixels.
    fn calibration(camera: &CameraModel) -> Self::Calibration;

    /// What both cameras truly see: the rig whose FOV limits are the view
    /// (the run's exits and margins). The rig itself, but for a stereo pair
    /// with a residual row offset (below).
    fn seen(&self, _camera: &CameraModel) -> Self {
        *self
    }

    /// The pixels both cameras measure of the true image `y` (noise and
    /// rounding of `sampling`).
    fn pixels(
        y: VecN<N>,
        camera: &CameraModel,
        sampling: &Sampling,
        rng: &mut Gaussian,
    ) -> Measured<N, <Self::Calibration as Calibration<N>>::Frame>;
}

/// Unit intrinsics: pixels are normalised coordinates.
const UNIT: Intrinsics = Intrinsics {
    focal: 1.0,
    principal: 0.0,
    width: 1.0,
};

fn believed(k: Option<Intrinsics>, focal_scale: f64) -> Intrinsics {
    let k = k.unwrap_or(UNIT);
    Intrinsics {
        focal: k.focal * focal_scale,
        ..k
    }
}

fn noisy(u: f64, sampling: &Sampling, rng: &mut Gaussian) -> f64 {
    let u = u + sampling.noise_px * rng.normal();
    if sampling.quantize {
        u.round()
    } else {
        u
    }
}

impl SimulatedPair<2> for Rig {
    type Calibration = PlanarCalibration;

    fn calibration(camera: &CameraModel) -> PlanarCalibration {
        let k = believed(camera.intrinsics, camera.focal_scale);
        PlanarCalibration {
            camera1: k,
            camera2: k,
        }
    }

    fn pixels(
        y: Vec2,
        camera: &CameraModel,
        sampling: &Sampling,
        rng: &mut Gaussian,
    ) -> Measured<2, PlanarPixels> {
        let Some(k) = camera.intrinsics else {
            return Measured::Normalised(y / camera.focal_scale);
        };
        let camera1 = noisy(k.to_pixel(y[0]), sampling, rng);
        let camera2 = noisy(k.to_pixel(y[1]), sampling, rng);
        Measured::Pixels(PlanarPixels { camera1, camera2 }, None)
    }
}

impl SimulatedPair<3> for StereoRig {
    type Calibration = StereoCalibration;

    fn calibration(camera: &CameraModel) -> StereoCalibration {
        let one = PinholeIntrinsics {
            columns: believed(camera.intrinsics, camera.focal_scale),
            rows: believed(camera.rows.or(camera.intrinsics), camera.focal_scale),
        };
        let tolerance = camera.row_tolerance_px.filter(|t| *t > 0.0);
        StereoCalibration::new(one, one, tolerance).expect("the row tolerance is positive (filtered above)")
    }

    /// Camera 2's rows lie `o` px below camera 1's (`row_offset_px`): it sees
    /// the point at row `y3 + o/f` (f the true row focal length), where y3
    /// is camera 1's row `Y/Z`. Both rows are in view exactly when
    /// `y3 ∈ [v_min + max(0, −o/f), v_max − max(0, o/f)]`: the pair with
    /// those row limits is what both cameras see (an exit through camera 2's
    /// row edge reads as camera 1's `y3` limit of the narrowed pair). An
    /// offset that leaves no row in view of both keeps the pair as it is (the
    /// scenario refuses it first).
    fn seen(&self, camera: &CameraModel) -> Self {
        let Some(rows) = camera.rows.or(camera.intrinsics) else {
            return *self;
        };
        let o = camera.row_offset_px / rows.focal;
        if o == 0.0 {
            return *self;
        }
        let r = self.rows();
        let narrowed = Fov::new(r.min() + (-o).max(0.0), r.max() - o.max(0.0)).ok();
        // The pose, read back: R's columns are the rig axes in the world.
        let p = self.to_world(Vec3::zeros());
        let orientation = Mat3::from_columns(&[
            self.to_world(Vec3::x()) - p,
            self.to_world(Vec3::y()) - p,
            self.to_world(Vec3::z()) - p,
        ]);
        narrowed
            .and_then(|rows| StereoRig::new(self.baseline(), self.columns(), rows).ok())
            .and_then(|rig| rig.with_pose(orientation, p).ok())
            .unwrap_or(*self)
    }

    /// The numbers are drawn in the order camera 1 column, camera 2 column,
    /// camera 1 row, camera 2 row.
    fn pixels(
        y: Vec3,
        camera: &CameraModel,
        sampling: &Sampling,
        rng: &mut Gaussian,
    ) -> Measured<3, StereoPixels> {
        let (Some(columns), rows) = (camera.intrinsics, camera.rows.or(camera.intrinsics)) else {
            return Measured::Normalised(y / camera.focal_scale);
        };
        let rows = rows.unwrap_or(columns);
        let right_u = noisy(columns.to_pixel(y[0]), sampling, rng);
        let left_u = noisy(columns.to_pixel(y[1]), sampling, rng);
        let right_v = noisy(rows.to_pixel(y[2]), sampling, rng);
        let left_v = noisy(rows.to_pixel(y[2]) + camera.row_offset_px, sampling, rng);
        Measured::Pixels(
            StereoPixels {
                right: Pixel {
                    u: right_u,
                    v: right_v,
                },
                left: Pixel { u: left_u, v: left_v },
            },
            Some((right_v - left_v).abs()),
        )
    }
}
