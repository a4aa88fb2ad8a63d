//! Binocular rigs: the camera map `c`, its Jacobian and its inverse
//! (paper §2, eq. 2.6–2.13, 2.18–2.20).
//!
//! ```text
//! c(x)  = [π(¹H₀ x), π(²H₀ x)]            (2.6)  camera 1 gives y1
//! Dc(x) = [∇y1ᵀ; ∇y2ᵀ]                          row i is camera i
//! det Dc = ((x − p₁) × (x − p₂)) / (b₁² b₂²)    zero on the line through the pinholes
//! c⁻¹(y): (r₀ − yᵢ r₁)ᵢ · x = −(t₀ − yᵢ t₁)ᵢ,  i = 1, 2  (two rays, Cramer's rule)
//! ```
//!
//! Case 1, parallel axes, baseline δ (2.11–2.13), camera 1 at (+δ/2, 0):
//! `c(x) = [(x1 − δ/2)/x2, (x1 + δ/2)/x2]`, `det Dc = −δ/x2³`.
//!
//! Case 2, orthogonal axes (2.18–2.20), camera 1 at the origin looking along
//! +x2, camera 2 at (δ, δ) looking along −x1:
//! `c(x) = [x1/x2, (x2 − δ)/(δ − x1)]`, `det Dc = δ (x2 − x1)/(x2² (x1 − δ)²)`.
//!
//! # Note
//! The paper's eq. 2.11 labels the Case 1 cameras the other way round, which
//! with (2.6) would give `y1 > y2` in front of the rig and contradict
//! `J = {y_min ≤ y1 < y2 ≤ y_max}`; (2.12) is used. Eq. 2.13 prints
//! `|det Dc| = δ/x2³`; the signed value `−δ/x2³` is used. Eq. 2.19 is
//! garbled in print; the map above is the one implied by the poses (2.18)
//! and agrees with (2.20).

mod visible;

pub use visible::{Corner, Hypothesis, RecessionCone, VisibleSet, MAX_VERTICES};

use crate::camera::{renumber, Fov, PlanarCamera};
use crate::camera_map::{CameraMap, FovLimit, LimitValues, MAX_LIMITS};
use crate::error::{self, Error, Unseen};
use crate::math::{cross, Mat2, Pose2, Real, Vec2};

/// Which construction a rig came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RigKind {
    /// Case 1: parallel optical axes, baseline δ (§2.1).
    Parallel {
        /// δ \[m\].
        baseline: Real,
    },
    /// Case 2: orthogonal optical axes (§2.2).
    Orthogonal {
        /// δ \[m\].
        baseline: Real,
    },
    /// Any two poses (§2.3).
    General,
}

/// Two planar cameras looking at one feature point.
///
/// # Example
/// ```
/// use approx::assert_relative_eq;
/// use fovservo::{Fov, Rig, Vec2};
/// let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?;
/// let x = Vec2::new(0.1, 4.0);
/// let y = rig.image(x)?;
/// assert_relative_eq!(y, Vec2::new(-0.1, 0.15), epsilon = 1e-15);
/// assert_relative_eq!(rig.det_jacobian(x)?, -1.0 / 64.0, epsilon = 1e-15);
/// assert_relative_eq!(rig.triangulate(y)?, x, epsilon = 1e-14);
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig {
    cameras: [PlanarCamera; 2],
    kind: RigKind,
}

impl Rig {
    /// Case 1 (eq. 2.11–2.12): camera 1 (giving `y1`) at `(+δ/2, 0)`, camera 2
    /// at `(−δ/2, 0)`, both looking along +x2 with the same FOV.
    ///
    /// # Errors
    /// [`Error::NotPositive`] for `baseline ≤ 0`, [`Error::NonFinite`].
    pub fn parallel(baseline: Real, fov: Fov) -> Result<Self, Error> {
        error::positive("baseline", baseline)?;
        let half = 0.5 * baseline;
        Ok(Self {
            cameras: [
                PlanarCamera::new(Pose2::from_cos_sin(1.0, 0.0, -half, 0.0), fov),
                PlanarCamera::new(Pose2::from_cos_sin(1.0, 0.0, half, 0.0), fov),
            ],
            kind: RigKind::Parallel { baseline },
        })
    }

    /// Case 2 (eq. 2.18): camera 1 at the world origin looking along +x2,
    /// camera 2 at `(δ, δ)` looking along −x1 (pose θ = −π/2, t = (−δ, δ)).
    ///
    /// # Errors
    /// [`Error::NotPositive`] for `baseline ≤ 0`, [`Error::NonFinite`].
    pub fn orthogonal(baseline: Real, fov: Fov) -> Result<Self, Error> {
        error::positive("baseline", baseline)?;
        Ok(Self {
            cameras: [
                PlanarCamera::new(Pose2::identity(), fov),
                PlanarCamera::new(Pose2::from_cos_sin(0.0, -1.0, -baseline, baseline), fov),
            ],
            kind: RigKind::Orthogonal { baseline },
        })
    }

    /// Any two cameras (§2.3); camera 1 gives `y1`.
    ///
    /// # Errors
    /// [`Error::NonFinite`] for a non-finite pose, [`Error::NotPositive`] when
    /// both pinholes coincide.
    pub fn general(camera1: PlanarCamera, camera2: PlanarCamera) -> Result<Self, Error> {
        for cam in [&camera1, &camera2] {
            if !cam.cam_from_world.is_finite() {
                return Err(Error::NonFinite {
                    name: "cam_from_world",
                    value: Real::NAN,
                });
            }
        }
        let separation = (camera1.pinhole() - camera2.pinhole()).norm();
        error::positive("distance between the pinholes", separation)?;
        Ok(Self {
            cameras: [camera1, camera2],
            kind: RigKind::General,
        })
    }

    /// Which construction the rig came from.
    pub fn kind(&self) -> RigKind {
        self.kind
    }

    /// Camera `i` (0 gives `y1`, 1 gives `y2`).
    pub fn camera(&self, i: usize) -> &PlanarCamera {
        &self.cameras[i]
    }

    /// Both cameras.
    pub fn cameras(&self) -> &[PlanarCamera; 2] {
        &self.cameras
    }

    /// The camera map `c(x)` (eq. 2.6). The FOV is not checked; see
    /// [`Rig::visibility`].
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when either depth is ≤ 0.
    pub fn image(&self, point_in_world: Vec2) -> Result<Vec2, Unseen> {
        let [y1, y2] = self.per_camera(|cam| cam.image(point_in_world))?;
        Ok(Vec2::new(y1, y2))
    }

    /// `f` of camera 1, then camera 2; the first [`Unseen`] reason, with
    /// the rig's camera number.
    #[inline]
    fn per_camera<T>(&self, f: impl Fn(&PlanarCamera) -> Result<T, Unseen>) -> Result<[T; 2], Unseen> {
        Ok([
            f(&self.cameras[0]).map_err(|u| renumber(u, 1))?,
            f(&self.cameras[1]).map_err(|u| renumber(u, 2))?,
        ])
    }

    /// The depths `(b₁, b₂)` of the point in both cameras.
    pub fn depths(&self, point_in_world: Vec2) -> Vec2 {
        Vec2::new(
            self.cameras[0].depth(point_in_world),
            self.cameras[1].depth(point_in_world),
        )
    }

    /// The Jacobian `Dc(x)`; row i is camera i (eq. 2.13, 2.19 corrected).
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when either depth is ≤ 0.
    pub fn jacobian(&self, point_in_world: Vec2) -> Result<Mat2, Unseen> {
        let [r1, r2] = self.per_camera(|cam| cam.jacobian(point_in_world))?;
        Ok(Mat2::new(r1[0], r1[1], r2[0], r2[1]))
    }

    /// `c(x)` and `Dc(x)` together, sharing the camera-frame transform.
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when either depth is ≤ 0.
    #[inline(always)]
    pub fn image_and_jacobian(&self, point_in_world: Vec2) -> Result<(Vec2, Mat2), Unseen> {
        let mut y = Vec2::zeros();
        let mut dc = Mat2::zeros();
        for (i, cam) in self.cameras.iter().enumerate() {
            let r = cam.cam_from_world.rotation();
            let p = r * point_in_world + cam.cam_from_world.translation();
            if p[1] <= 0.0 {
                return Err(Unseen::BehindCamera {
                    camera: i + 1,
                    depth: p[1],
                });
            }
            let yi = p[0] / p[1];
            y[i] = yi;
            dc[(i, 0)] = (r[(0, 0)] - yi * r[(1, 0)]) / p[1];
            dc[(i, 1)] = (r[(0, 1)] - yi * r[(1, 1)]) / p[1];
        }
        if y.iter().chain(dc.iter()).all(|v| v.is_finite()) {
            Ok((y, dc))
        } else {
            // NaN or overflow: the per-camera path names the camera.
            Ok((self.image(point_in_world)?, self.jacobian(point_in_world)?))
        }
    }

    /// The Hessians `∇²y1, ∇²y2` of both image coordinates in task space.
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when either depth is ≤ 0.
    pub fn image_hessians(&self, point_in_world: Vec2) -> Result<[Mat2; 2], Unseen> {
        self.per_camera(|cam| cam.hessian(point_in_world))
    }

    /// `det Dc(x)`, signed (eq. 2.13, 2.20).
    ///
    /// # Errors
    /// [`Unseen::BehindCamera`] when either depth is ≤ 0.
    pub fn det_jacobian(&self, point_in_world: Vec2) -> Result<Real, Unseen> {
        Ok(self.jacobian(point_in_world)?.determinant())
    }

    /// Whether both cameras see the point (`x ∈ V`, eq. 2.8), and if not, why.
    ///
    /// # Errors
    /// The first [`Unseen`] reason found (camera 1 before camera 2).
    pub fn visibility(&self, point_in_world: Vec2) -> Result<(), Unseen> {
        for (i, cam) in self.cameras.iter().enumerate() {
            cam.visibility(point_in_world).map_err(|u| renumber(u, i + 1))?;
        }
        Ok(())
    }

    /// Whether the image `y` lies in both FOVs (`y ∈ [y_min,y_max]₁ × [y_min,y_max]₂`).
    ///
    /// # Errors
    /// The first [`Unseen`] reason found.
    pub fn check_image(&self, y: Vec2) -> Result<(), Unseen> {
        for (i, cam) in self.cameras.iter().enumerate() {
            cam.check_image(y[i]).map_err(|u| renumber(u, i + 1))?;
        }
        Ok(())
    }

    /// Triangulation `c⁻¹(y)`: the intersection of the two rays, checked to be
    /// in front of both cameras.
    ///
    /// # Errors
    /// [`Error::Singular`] for parallel rays, [`Error::Unseen`] with
    /// [`Unseen::BehindCamera`] when the rays meet behind a camera,
    /// [`Error::NonFinite`] for a non-finite `y`.
    pub fn triangulate(&self, y: Vec2) -> Result<Vec2, Error> {
        error::finite("y1", y[0])?;
        error::finite("y2", y[1])?;
        let (n1, c1) = self.cameras[0].ray_equation(y[0]);
        let (n2, c2) = self.cameras[1].ray_equation(y[1]);
        let det = cross(n1, n2);
        let scale = n1.norm() * n2.norm();
        if det.abs() <= Real::EPSILON * scale || !det.is_finite() {
            return Err(Error::Singular { det });
        }
        let x = Vec2::new(c1 * n2[1] - c2 * n1[1], n1[0] * c2 - n2[0] * c1) / det;
        if !x.iter().all(|v| v.is_finite()) {
            return Err(Error::Singular { det });
        }
        for (i, cam) in self.cameras.iter().enumerate() {
            let depth = cam.depth(x);
            if depth <= 0.0 {
                return Err(Error::Unseen(Unseen::BehindCamera { camera: i + 1, depth }));
            }
        }
        Ok(x)
    }

    /// The image point of the line through both pinholes (where `Dc` is
    /// singular): camera 1 sees pinhole 2 and camera 2 sees pinhole 1 there.
    /// `None` when a pinhole is on the other camera's pinhole plane.
    pub fn singular_image(&self) -> Option<Vec2> {
        let p1 = self.cameras[0].pinhole();
        let p2 = self.cameras[1].pinhole();
        let a = self.cameras[0].point_in_cam(p2);
        let b = self.cameras[1].point_in_cam(p1);
        if a[1] == 0.0 || b[1] == 0.0 {
            return None;
        }
        Some(Vec2::new(a[0] / a[1], b[0] / b[1]))
    }

    /// The visible set `V` (eq. 2.8) as a convex polygon, and the hypotheses
    /// of Conjecture 2.1.
    pub fn visible_set(&self) -> VisibleSet {
        VisibleSet::of(self)
    }

    /// The image box `[y_min,y_max]₁ × [y_min,y_max]₂`.
    pub fn fovs(&self) -> [Fov; 2] {
        [self.cameras[0].fov, self.cameras[1].fov]
    }
}

pub(crate) const PLANAR_LIMITS: [FovLimit; 6] = [
    FovLimit::Left { camera: 1 },
    FovLimit::Right { camera: 1 },
    FovLimit::Left { camera: 2 },
    FovLimit::Right { camera: 2 },
    FovLimit::Behind { camera: 1 },
    FovLimit::Behind { camera: 2 },
];

impl CameraMap<2> for Rig {
    // Inline across crates, as the inherent method is: through an
    // out-of-line shim the planar NF steps take 6–8 % more instructions.
    #[inline(always)]
    fn image_and_jacobian(&self, point_in_world: Vec2) -> Result<(Vec2, Mat2), Unseen> {
        Rig::image_and_jacobian(self, point_in_world)
    }

    #[inline]
    fn triangulate(&self, image: Vec2) -> Result<Vec2, Error> {
        Rig::triangulate(self, image)
    }

    #[inline]
    fn image_hessians(&self, point_in_world: Vec2) -> Result<[Mat2; 2], Unseen> {
        Rig::image_hessians(self, point_in_world)
    }

    #[inline]
    fn check_image(&self, image: Vec2) -> Result<(), Unseen> {
        Rig::check_image(self, image)
    }

    #[inline]
    fn limits(&self) -> &'static [FovLimit] {
        &PLANAR_LIMITS
    }

    /// Per camera `a − y_min b`, `y_max b − a` (camera 1, then 2), then the
    /// depths `b₁`, `b₂`.
    #[inline]
    fn limit_values(&self, point_in_world: Vec2) -> LimitValues {
        let mut g = [Real::INFINITY; MAX_LIMITS];
        for (i, cam) in self.cameras.iter().enumerate() {
            let p = cam.point_in_cam(point_in_world);
            g[2 * i] = p[0] - cam.fov.min() * p[1];
            g[2 * i + 1] = cam.fov.max() * p[1] - p[0];
            g[4 + i] = p[1];
        }
        g
    }

    #[inline]
    fn image_margins(&self, image: Vec2) -> LimitValues {
        let [f1, f2] = self.fovs();
        let mut m = [Real::INFINITY; MAX_LIMITS];
        m[..4].copy_from_slice(&[
            image[0] - f1.min(),
            f1.max() - image[0],
            image[1] - f2.min(),
            f2.max() - image[1],
        ]);
        m
    }

    #[inline]
    fn image(&self, point_in_world: Vec2) -> Result<Vec2, Unseen> {
        Rig::image(self, point_in_world)
    }

    #[inline]
    fn jacobian(&self, point_in_world: Vec2) -> Result<Mat2, Unseen> {
        Rig::jacobian(self, point_in_world)
    }

    #[inline]
    fn visibility(&self, point_in_world: Vec2) -> Result<(), Unseen> {
        Rig::visibility(self, point_in_world)
    }
}
