//! # fovservo — binocular visual servoing that keeps the feature in view
//!
//! The core of fovservo: camera maps, navigation functions and controllers
//! for moving a feature point to a goal given only as an image, while the
//! point provably stays inside both cameras' fields of view.
//!
//! The paper: N. J. Cowan, *Binocular Visual Servoing with a Limited Field of
//! View* (cited below as "the paper"; equation numbers in brackets).
//!
//! ```text
//! image measurement y ──► NF gradient ∇φ̃(y) ──► pulled back ∇φ = Dcᵀ∇φ̃ ──► command u / τ
//!        ▲                                                                         │
//!        └──────────────────── camera c(x) ◄──── plant (point, mass, arm) ◄───────┘
//! ```
//!
//! | module | what | paper |
//! |---|---|---|
//! | [`math`] | `Real`, `Vec2`, `Mat2`, `Pose2` | |
//! | [`camera`] | planar pinhole camera, FOV, intrinsics | §2, (2.3) |
//! | [`rig`] | camera map `c`, `Dc`, triangulation, visible set | (2.6)–(2.20), §2.3 |
//! | [`nav`] | navigation functions: chain, box, 1-D; pullback | Prop. 2.1, (2.14)–(2.21), §4 |
//! | [`control`] | first order, second order + energy certificate (both with an optional barrier), classical IBVS, sampled-data shield; generic in the dimension (2 planar, 3 stereo) | §4, (1.1) |
//! | [`stereo`] | 3-D rectified stereo: camera map, triangulation, pose in the world, prism NF, pullback | §3 (future work) |
//! | [`camera_map`] | the camera-map trait every layer above is written against (N = 2 planar, 3 stereo) | (2.6) |
//! | [`servo`] | the measurement-first servo: pixels of both cameras in, command and diagnostics out | |
//!
//! Nothing in this crate allocates or does I/O: every type is fixed-size and
//! `Copy`, so it can run inside a real-time control loop.
//!
//! # Example
//! ```
//! use fovservo::{ChainNf, FirstOrder, Fov, Metric, Pullback, Rig, Vec2};
//! /* Rig */
//! let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
//! /* Goal */
//! let nf = ChainNf::<2>::new(-0.5, 0.5, &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
//! let phi = Pullback::new(rig, nf)?;
//! /* Controller */
//! let law = FirstOrder::new(1.0, Metric::Identity, None)?;
//! let u = law.command(&phi, Vec2::new(0.3, 3.0))?;
//! assert!(u.norm() > 0.0);
//! # Ok::<(), fovservo::Error>(())
//! ```
//!
//! # From pixels, in a robot's loop
//! [`Servo`] takes what the cameras give each frame — pixel coordinates and
//! the time the frame was taken — and does normalisation, triangulation,
//! latency compensation, the law and (optionally) the shield:
//!
//! ```
//! use fovservo::{ChainNf, FirstOrder, Fov, Intrinsics, Joints, Metric, PlanarCalibration, PlanarPixels};
//! use fovservo::{PointMass, Pullback, Rig, Servo, ServoLaw, Vec2};
//! /* Rig: two 640 px cameras, f = 500 px, 1 m apart */
//! let k = Intrinsics::new(500.0, 320.0, 640.0)?;
//! let calibration = PlanarCalibration { camera1: k, camera2: k };
//! let fov = Fov::from_intrinsics(&k);
//! let rig = Rig::parallel(1.0, fov)?;
//! /* Goal: the image where the point should appear */
//! let nf = ChainNf::<2>::new(fov.min(), fov.max(), &[0.0, 0.1, 0.0], 4.0, Vec2::new(-0.1, 0.15))?;
//! /* Controller */
//! let law = ServoLaw::NfFirst(FirstOrder::new(1.0, Metric::Image, Some(1.0))?);
//! let mut servo = Servo::new(Pullback::new(rig, nf)?, calibration, law, PointMass::new(1.0, Vec2::zeros())?);
//! /* Each frame: pixels \[px\], when they were taken and now \[s\] */
//! let frame = PlanarPixels { camera1: 270.0, camera2: 420.0 };
//! let out = servo.frame(&frame, 0.000, 0.033, Joints::default())?;
//! assert!(out.command.norm() > 0.0 && out.diagnostics.fov_margin > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Features
//! - `std` (default): the standard library. Without it the crate is
//!   `#![no_std]` and takes its float functions from `libm`.

#![cfg_attr(not(feature = "std"), no_std)]

pub mod camera;
pub mod camera_map;
pub mod control;
pub mod error;
pub mod math;
pub mod nav;
pub mod rig;
pub mod servo;
pub mod stereo;

pub use camera::{Fov, Intrinsics, PlanarCamera};
pub use camera_map::{CameraMap, FovLimit};
pub use control::{
    saturate, Certificate, Classical, ClassicalJacobian, FirstOrder, Mechanism, Metric, PointMass,
    SecondOrder,
};
pub use error::{Error, Unseen};
pub use math::{Mat2, MatN, Pose2, Real, Vec2, VecN};
pub use nav::{BoxNf, ChainNf, Form, IntervalNf, NavigationFunction, Pullback, PulledBack};
pub use rig::{Rig, RigKind, VisibleSet};
pub use servo::{
    Calibration, Diagnostics, Dropped, FrameError, Joints, Normalised, PinholeIntrinsics, Pixel,
    PlanarCalibration, PlanarPixels, Servo, ServoCommand, ServoLaw, StereoCalibration, StereoPixels,
};
