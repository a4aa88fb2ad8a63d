//! The core's rigs, navigation functions and pullback as Python classes:
//! thin wrappers that convert numpy arrays to the core's fixed-size vectors
//! and call the core (no mathematics here).

use fovservo::control::{ImageFacets, PolytopeNf};
use fovservo::stereo::{Mat3, PrismNf, StereoPullback, StereoRig, Vec3};
use fovservo::{
    BoxNf, ChainNf, Error, Form, Fov, IntervalNf, Mat2, MatN, NavigationFunction, PlanarCamera, Pose2,
    Pullback, Rig, RigKind, Unseen, Vec2, VecN,
};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A core error as `ValueError` with the core's message.
pub(crate) fn core_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// `obj` (a sequence or 1-D array of N numbers) as a core vector.
pub(crate) fn vecn<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<VecN<N>> {
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{name} must be a sequence of {N} numbers")))?;
    vec_from(name, &v)
}

/// A list of N numbers as a core vector.
pub(crate) fn vec_from<const N: usize>(name: &str, v: &[f64]) -> PyResult<VecN<N>> {
    if v.len() != N {
        return Err(PyValueError::new_err(format!(
            "{name} must have {N} numbers, got {}",
            v.len()
        )));
    }
    Ok(VecN::<N>::from_column_slice(v))
}

/// `obj` (an N×N nested sequence or 2-D array) as a core matrix.
pub(crate) fn matn<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<MatN<N>> {
    let bad = || PyValueError::new_err(format!("{name} must be a {N}×{N} matrix"));
    let rows: Vec<Vec<f64>> = obj.extract().map_err(|_| bad())?;
    if rows.len() != N || rows.iter().any(|r| r.len() != N) {
        return Err(bad());
    }
    Ok(MatN::<N>::from_fn(|i, j| rows[i][j]))
}

/// A core vector as a numpy array.
pub(crate) fn arr1<'py, const N: usize>(py: Python<'py>, v: &VecN<N>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// A core matrix as an N×N numpy array (row i = row i).
pub(crate) fn arr2<'py, const N: usize>(py: Python<'py>, m: &MatN<N>) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = (0..N).flat_map(|i| (0..N).map(move |j| m[(i, j)])).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([N, N])?.into_any())
}

/// N matrices as an (N, N, N) numpy array.
fn arr3<'py, const N: usize>(py: Python<'py>, ms: &[MatN<N>]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f64> = ms
        .iter()
        .flat_map(|m| (0..N).flat_map(move |i| (0..N).map(move |j| m[(i, j)])))
        .collect();
    Ok(PyArray1::from_vec(py, flat).reshape([ms.len(), N, N])?.into_any())
}

/// The value that `name` stands for among `choices` (name, value), or a
/// `ValueError` naming the argument `what`, what was given and the names
/// allowed: `what "x": expected "a", "b" or "c"`.
pub(crate) fn choose<T: Copy>(what: &str, name: &str, choices: &[(&str, T)]) -> PyResult<T> {
    if let Some((_, v)) = choices.iter().find(|(n, _)| *n == name) {
        return Ok(*v);
    }
    let quoted: Vec<String> = choices.iter().map(|(n, _)| format!("{n:?}")).collect();
    let allowed = match quoted.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    };
    Err(PyValueError::new_err(format!(
        "{what} {name:?}: expected {allowed}"
    )))
}

pub(crate) fn form_of(name: &str) -> PyResult<Form> {
    Form::from_name(name)
        .ok_or_else(|| PyValueError::new_err(format!("form {name:?}: expected \"paper\" or \"affine\"")))
}

fn fov(name: &str, (lo, hi): (f64, f64)) -> PyResult<Fov> {
    Fov::new(lo, hi).map_err(|e| PyValueError::new_err(format!("{name}: {e}")))
}

/// A point a camera cannot image, as `ValueError` with the core's reason.
pub(crate) fn unseen(u: Unseen) -> PyErr {
    core_error(Error::Unseen(u))
}

fn unseen_text(r: Result<(), Unseen>) -> Option<String> {
    r.err().map(|u| Error::Unseen(u).to_string())
}

// ---------------------------------------------------------------- rigs

/// `#[pymethods] impl $class` with the class's own methods `$own` and the
/// camera-map methods both rigs share, for points and images of `$n`
/// numbers (the same text for both: each calls its rig's own method).
macro_rules! camera_map_class {
    ($class:ident, $n:literal; $($own:tt)*) => {
        #[pymethods]
        impl $class {
            $($own)*

            /// The camera map `y = c(x)` (planar: eq. 2.6; stereo: §3). The
            /// FOV is not checked (see `visible`); `ValueError` for a point
            /// on or behind a camera's pinhole plane.
            fn image<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
                let y = self.inner.image(vecn::<$n>("x", x)?).map_err(unseen)?;
                Ok(arr1(py, &y))
            }

            /// The Jacobian `Dc(x)`, row i = image coordinate i (planar:
            /// camera i, eq. 2.13, 2.19 corrected).
            fn jacobian<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
                arr2(py, &self.inner.jacobian(vecn::<$n>("x", x)?).map_err(unseen)?)
            }

            /// `(c(x), Dc(x))` in one projection.
            fn image_and_jacobian<'py>(
                &self,
                py: Python<'py>,
                x: &Bound<'py, PyAny>,
            ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyAny>)> {
                let (y, j) = self.inner.image_and_jacobian(vecn::<$n>("x", x)?).map_err(unseen)?;
                Ok((arr1(py, &y), arr2(py, &j)?))
            }

            /// The Hessians `∇²c_i(x)` of the image coordinates in task
            /// space, an (N, N, N) array (N = 2 planar, 3 stereo).
            fn image_hessians<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
                arr3(py, &self.inner.image_hessians(vecn::<$n>("x", x)?).map_err(unseen)?)
            }

            /// Triangulation `x = c⁻¹(y)`, checked to be in front of both
            /// cameras; `ValueError` where the rays do not meet there
            /// (parallel rays, zero disparity, a point behind a camera).
            /// Planar: the rays `(r₀ − yᵢ r₁)·x = −(t₀ − yᵢ t₁)` intersected
            /// (Cramer's rule); stereo: `c⁻¹(y) = (δ/(y2 − y1)) ((y1 + y2)/2,
            /// y3, 1)` in the rig frame.
            fn triangulate<'py>(&self, py: Python<'py>, y: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
                Ok(arr1(py, &self.inner.triangulate(vecn::<$n>("y", y)?).map_err(core_error)?))
            }

            /// Whether both cameras see the point (`x ∈ V`, eq. 2.8: in
            /// front of both, every image coordinate within its limits).
            fn visible(&self, x: &Bound<'_, PyAny>) -> PyResult<bool> {
                Ok(self.inner.visibility(vecn::<$n>("x", x)?).is_ok())
            }

            /// Why a camera does not see the point (the first reason, camera
            /// 1 first), or None when both do.
            fn visibility(&self, x: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
                Ok(unseen_text(self.inner.visibility(vecn::<$n>("x", x)?)))
            }

            /// Why the image `y` lies outside the FOV limits, or None inside.
            fn check_image(&self, y: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
                Ok(unseen_text(self.inner.check_image(vecn::<$n>("y", y)?)))
            }
        }
    };
}

/// Two planar cameras looking at one feature point: the camera map
/// `c(x) = [π(¹H₀ x), π(²H₀ x)]` (eq. 2.6), camera 1 gives `y1`.
///
/// Build one with `Rig.parallel(baseline, fov)` (Case 1, eq. 2.11–2.12:
/// `c(x) = [(x1 − δ/2)/x2, (x1 + δ/2)/x2]`, `det Dc = −δ/x2³`),
/// `Rig.orthogonal(baseline, fov)` (Case 2, eq. 2.18–2.20) or
/// `Rig.general(pose1, fov1, pose2, fov2)` (§2.3). Points `x` [m] and
/// images `y` (normalised, `y = a/b` in each camera's frame) are sequences
/// or numpy arrays of 2 numbers; `fov` is `(y_min, y_max)`.
///
/// Where a point cannot be imaged (behind a camera) the methods raise
/// `ValueError` with the core's reason.
#[pyclass(module = "fovservo._fovservo", name = "Rig", frozen)]
#[derive(Clone)]
pub struct PyRig {
    pub(crate) inner: Rig,
}

camera_map_class! {
    PyRig, 2;

    /// Case 1 (eq. 2.11–2.12): parallel optical axes, camera 1 (giving
    /// `y1`) at `(+δ/2, 0)`, camera 2 at `(−δ/2, 0)`, both looking along
    /// +x2 with the same `fov = (y_min, y_max)`; `baseline` δ > 0 [m].
    #[staticmethod]
    fn parallel(baseline: f64, fov: (f64, f64)) -> PyResult<Self> {
        let f = self::fov("fov", fov)?;
        Ok(Self {
            inner: Rig::parallel(baseline, f).map_err(core_error)?,
        })
    }

    /// Case 2 (eq. 2.18): camera 1 at the world origin looking along +x2,
    /// camera 2 at `(δ, δ)` looking along −x1; `det Dc = δ (x2 − x1)/(x2²
    /// (x1 − δ)²)` (eq. 2.20).
    #[staticmethod]
    fn orthogonal(baseline: f64, fov: (f64, f64)) -> PyResult<Self> {
        let f = self::fov("fov", fov)?;
        Ok(Self {
            inner: Rig::orthogonal(baseline, f).map_err(core_error)?,
        })
    }

    /// Any two cameras (§2.3): each pose `cam_from_world = (theta, tx, ty)`
    /// maps a world point to the camera frame, `(a, b) = R(θ) x + t`, as the
    /// scenario file's `cam_from_world`; `fov1`, `fov2` as `(y_min, y_max)`.
    #[staticmethod]
    fn general(
        pose1: (f64, f64, f64),
        fov1: (f64, f64),
        pose2: (f64, f64, f64),
        fov2: (f64, f64),
    ) -> PyResult<Self> {
        let c1 = PlanarCamera::new(Pose2::new(pose1.0, pose1.1, pose1.2), fov("fov1", fov1)?);
        let c2 = PlanarCamera::new(Pose2::new(pose2.0, pose2.1, pose2.2), fov("fov2", fov2)?);
        Ok(Self {
            inner: Rig::general(c1, c2).map_err(core_error)?,
        })
    }

    /// `"parallel"`, `"orthogonal"` or `"general"`.
    #[getter]
    fn kind(&self) -> &'static str {
        match self.inner.kind() {
            RigKind::Parallel { .. } => "parallel",
            RigKind::Orthogonal { .. } => "orthogonal",
            RigKind::General => "general",
        }
    }

    /// δ [m] (None for a general rig).
    #[getter]
    fn baseline(&self) -> Option<f64> {
        match self.inner.kind() {
            RigKind::Parallel { baseline } | RigKind::Orthogonal { baseline } => Some(baseline),
            RigKind::General => None,
        }
    }

    /// Both cameras' `(y_min, y_max)`.
    #[getter]
    fn fovs(&self) -> [(f64, f64); 2] {
        self.inner.fovs().map(|f| (f.min(), f.max()))
    }

    /// The pinholes `p_i = −R_iᵀ t_i` in world coordinates, a (2, 2) array
    /// (row i = camera i + 1).
    #[getter]
    fn pinholes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let p = [self.inner.camera(0).pinhole(), self.inner.camera(1).pinhole()];
        arr2(py, &Mat2::new(p[0][0], p[0][1], p[1][0], p[1][1]))
    }

    /// `det Dc(x)`, signed (eq. 2.13: `−δ/x2³` for Case 1; eq. 2.20).
    fn det_jacobian(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        self.inner
            .det_jacobian(vecn::<2>("x", x)?)
            .map_err(unseen)
    }

    /// The depths `(b₁, b₂)` of the point in both cameras [m].
    fn depths<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr1(py, &self.inner.depths(vecn::<2>("x", x)?)))
    }

    /// The image of the line through both pinholes (where `Dc` is
    /// singular), or None.
    fn singular_image<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.inner.singular_image().map(|y| arr1(py, &y))
    }

    fn __repr__(&self) -> String {
        let [f1, f2] = self.fovs();
        match self.baseline() {
            Some(b) => format!("Rig.{}(baseline={b:?}, fov={f1:?})", self.kind()),
            None => format!("Rig.general(fov1={f1:?}, fov2={f2:?})"),
        }
    }
}

/// A rectified stereo pair of identical cameras (§3): in the rig frame,
/// `c(X) = ((X − δ/2)/Z, (X + δ/2)/Z, Y/Z)` — `y1` the right camera's
/// column (camera 1 at +δ/2), `y2` the left one's, `y3` the shared row —
/// and `c⁻¹(y) = (δ/(y2 − y1)) ((y1 + y2)/2, y3, 1)`; `det Dc = δ/Z⁴ > 0`
/// in front of the pair.
///
/// `StereoRig(baseline, columns, rows)`: δ > 0 [m], the normalised column
/// limits `(u_min, u_max)` and row limits `(v_min, v_max)`; place it in the
/// world with `with_pose(orientation, position)`.
#[pyclass(module = "fovservo._fovservo", name = "StereoRig", frozen)]
#[derive(Clone)]
pub struct PyStereoRig {
    pub(crate) inner: StereoRig,
}

camera_map_class! {
    PyStereoRig, 3;

    #[new]
    fn new(baseline: f64, columns: (f64, f64), rows: (f64, f64)) -> PyResult<Self> {
        Ok(Self {
            inner: StereoRig::new(baseline, fov("columns", columns)?, fov("rows", rows)?)
                .map_err(core_error)?,
        })
    }

    /// The same pair placed in the world: `orientation` R (3×3, a rotation:
    /// its columns are the rig's x, y, z axes in the world) and `position` p
    /// (the point midway between the pinholes) [m].
    fn with_pose(&self, orientation: &Bound<'_, PyAny>, position: &Bound<'_, PyAny>) -> PyResult<Self> {
        let r: Mat3 = matn::<3>("orientation", orientation)?;
        let p: Vec3 = vecn::<3>("position", position)?;
        Ok(Self {
            inner: self.inner.with_pose(r, p).map_err(core_error)?,
        })
    }

    /// δ [m].
    #[getter]
    fn baseline(&self) -> f64 {
        self.inner.baseline()
    }

    /// `(u_min, u_max)`.
    #[getter]
    fn columns(&self) -> (f64, f64) {
        let f = self.inner.columns();
        (f.min(), f.max())
    }

    /// `(v_min, v_max)`.
    #[getter]
    fn rows(&self) -> (f64, f64) {
        let f = self.inner.rows();
        (f.min(), f.max())
    }

    /// `det Dc(X)` (`δ/Z⁴` for the pair in its own frame).
    fn det_jacobian(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let j = self
            .inner
            .jacobian(vecn::<3>("x", x)?)
            .map_err(unseen)?;
        Ok(j.determinant())
    }

    /// The six FOV margins `[y1 − u_min, u_max − y1, y2 − u_min, u_max −
    /// y2, y3 − v_min, v_max − y3]` (negative outside).
    fn margins(&self, y: &Bound<'_, PyAny>) -> PyResult<[f64; 6]> {
        Ok(self.inner.margins(vecn::<3>("y", y)?))
    }

    /// A world point in the rig frame, `Rᵀ (X − p)`.
    fn to_rig<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr1(py, &self.inner.to_rig(vecn::<3>("x", x)?)))
    }

    /// A rig-frame point in the world, `R X_rig + p`.
    fn to_world<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr1(py, &self.inner.to_world(vecn::<3>("x_rig", x)?)))
    }

    fn __repr__(&self) -> String {
        format!(
            "StereoRig(baseline={:?}, columns={:?}, rows={:?})",
            self.baseline(),
            self.columns(),
            self.rows()
        )
    }
}

// ---------------------------------------------------------------- NFs

/// Every NF the classes hold.
#[derive(Clone, Copy)]
pub(crate) enum AnyNf {
    C1(ChainNf<1>),
    C2(ChainNf<2>),
    C3(ChainNf<3>),
    C4(ChainNf<4>),
    C5(ChainNf<5>),
    C6(ChainNf<6>),
    Box(BoxNf),
    Prism(PrismNf),
    Interval(IntervalNf),
}

macro_rules! any_nf {
    ($e:expr, $nf:ident => $body:expr) => {
        match $e {
            AnyNf::C1($nf) => $body,
            AnyNf::C2($nf) => $body,
            AnyNf::C3($nf) => $body,
            AnyNf::C4($nf) => $body,
            AnyNf::C5($nf) => $body,
            AnyNf::C6($nf) => $body,
            AnyNf::Box($nf) => $body,
            AnyNf::Prism($nf) => $body,
            AnyNf::Interval($nf) => $body,
        }
    };
}

/// A core error of `nf` as `ValueError`: a point outside the domain with
/// the violated constraint in words (the core's `nav::write_violation`).
pub(crate) fn nf_error<const N: usize, F: NavigationFunction<N>>(nf: &F, e: Error) -> PyErr {
    let mut s = String::new();
    // Writing into a String cannot fail.
    let _ = fovservo::nav::write_violation(nf, &e, &mut s);
    PyValueError::new_err(s)
}

fn nf_dim<const N: usize, F: NavigationFunction<N>>(_: &F) -> usize {
    N
}

fn nf_goal<'py, const N: usize, F: NavigationFunction<N>>(
    py: Python<'py>,
    nf: &F,
) -> Bound<'py, PyArray1<f64>> {
    arr1(py, &nf.goal())
}

fn nf_value<const N: usize, F: NavigationFunction<N>>(nf: &F, y: &Bound<'_, PyAny>) -> PyResult<f64> {
    nf.value(&vecn::<N>("y", y)?).map_err(|e| nf_error(nf, e))
}

fn nf_gradient<'py, const N: usize, F: NavigationFunction<N>>(
    py: Python<'py>,
    nf: &F,
    y: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(arr1(
        py,
        &nf.gradient(&vecn::<N>("y", y)?).map_err(|e| nf_error(nf, e))?,
    ))
}

fn nf_value_and_gradient<'py, const N: usize, F: NavigationFunction<N>>(
    py: Python<'py>,
    nf: &F,
    y: &Bound<'py, PyAny>,
) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
    let (v, g) = nf
        .value_and_gradient(&vecn::<N>("y", y)?)
        .map_err(|e| nf_error(nf, e))?;
    Ok((v, arr1(py, &g)))
}

fn nf_hessian<'py, const N: usize, F: NavigationFunction<N>>(
    py: Python<'py>,
    nf: &F,
    y: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    arr2(py, &nf.hessian(&vecn::<N>("y", y)?).map_err(|e| nf_error(nf, e))?)
}

fn nf_check<const N: usize, F: NavigationFunction<N>>(nf: &F, y: &Bound<'_, PyAny>) -> PyResult<()> {
    nf.check(&vecn::<N>("y", y)?).map_err(|e| nf_error(nf, e))
}

fn nf_contains<const N: usize, F: NavigationFunction<N>>(nf: &F, y: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(nf.contains(&vecn::<N>("y", y)?))
}

fn nf_distance<const N: usize, F: NavigationFunction<N>>(nf: &F, y: &Bound<'_, PyAny>) -> PyResult<f64> {
    Ok(nf.boundary_distance(&vecn::<N>("y", y)?))
}

fn facets_list<'py, const N: usize>(
    py: Python<'py>,
    f: ImageFacets<N>,
) -> Vec<(Bound<'py, PyArray1<f64>>, f64)> {
    f.as_slice()
        .iter()
        .map(|f| (arr1(py, &f.weights), f.offset))
        .collect()
}

/// The base class of the image-space navigation functions: `ChainNf`,
/// `BoxNf`, `PrismNf`, `IntervalNf`.
///
/// An NF on a compact domain is smooth, has a unique minimum (the goal
/// `y*`, value 0), is a Morse function and equals 1 on the whole boundary
/// (Appendix §4.2). Points `y` are sequences or numpy arrays of `dim`
/// numbers (normalised image coordinates). Outside the domain every
/// evaluation raises `ValueError` saying in words which constraint it
/// violates and by how much (the core's `nav::write_violation`, as the
/// command line); inside, none returns NaN or ±∞.
#[pyclass(module = "fovservo._fovservo", name = "NavigationFunction", subclass, frozen)]
pub struct PyNf {
    pub(crate) inner: AnyNf,
}

#[pymethods]
impl PyNf {
    /// The dimension n of the image space.
    #[getter]
    fn dim(&self) -> usize {
        any_nf!(&self.inner, nf => nf_dim(nf))
    }

    /// The goal `y*` (value 0, the unique minimum).
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        any_nf!(&self.inner, nf => nf_goal(py, nf))
    }

    /// `φ̃(y)` ∈ [0, 1].
    fn value(&self, y: &Bound<'_, PyAny>) -> PyResult<f64> {
        any_nf!(&self.inner, nf => nf_value(nf, y))
    }

    /// `∇φ̃(y)` (analytic).
    fn gradient<'py>(&self, py: Python<'py>, y: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        any_nf!(&self.inner, nf => nf_gradient(py, nf, y))
    }

    /// `(φ̃(y), ∇φ̃(y))`, sharing the work.
    fn value_and_gradient<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
    ) -> PyResult<(f64, Bound<'py, PyArray1<f64>>)> {
        any_nf!(&self.inner, nf => nf_value_and_gradient(py, nf, y))
    }

    /// The Hessian `∇²φ̃(y)` (analytic; `ValueError` where it overflows,
    /// within about 1e-100 of the boundary).
    fn hessian<'py>(&self, py: Python<'py>, y: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        any_nf!(&self.inner, nf => nf_hessian(py, nf, y))
    }

    /// Raises `ValueError` (the violated constraint) unless `y` is in the
    /// domain.
    fn check(&self, y: &Bound<'_, PyAny>) -> PyResult<()> {
        any_nf!(&self.inner, nf => nf_check(nf, y))
    }

    /// Whether `y` is in the domain.
    fn contains(&self, y: &Bound<'_, PyAny>) -> PyResult<bool> {
        any_nf!(&self.inner, nf => nf_contains(nf, y))
    }

    /// The signed Euclidean distance from `y` to the nearest facet of the
    /// domain (negative outside).
    fn boundary_distance(&self, y: &Bound<'_, PyAny>) -> PyResult<f64> {
        any_nf!(&self.inner, nf => nf_distance(nf, y))
    }

    /// The facets of the polytope domain: a list of `(w, c)`, slack
    /// `w·y + c ≥ 0` inside (what the shield and the CBF-QP constrain).
    /// `ValueError` for the interval NF.
    fn facets<'py>(&self, py: Python<'py>) -> PyResult<Vec<(Bound<'py, PyArray1<f64>>, f64)>> {
        Ok(match &self.inner {
            AnyNf::C1(nf) => facets_list(py, nf.facets()),
            AnyNf::C2(nf) => facets_list(py, nf.facets()),
            AnyNf::C3(nf) => facets_list(py, nf.facets()),
            AnyNf::C4(nf) => facets_list(py, nf.facets()),
            AnyNf::C5(nf) => facets_list(py, nf.facets()),
            AnyNf::C6(nf) => facets_list(py, nf.facets()),
            AnyNf::Box(nf) => facets_list(py, nf.facets()),
            AnyNf::Prism(nf) => facets_list(py, nf.facets()),
            AnyNf::Interval(_) => {
                return Err(PyValueError::new_err(
                    "the interval NF is not a polytope NF (no facets)",
                ))
            }
        })
    }

    /// `"paper"` or `"affine"` (the β of the polytope NFs; `"paper"` for
    /// the interval NF).
    #[getter]
    fn form(&self) -> &'static str {
        match &self.inner {
            AnyNf::C1(nf) => nf.form().name(),
            AnyNf::C2(nf) => nf.form().name(),
            AnyNf::C3(nf) => nf.form().name(),
            AnyNf::C4(nf) => nf.form().name(),
            AnyNf::C5(nf) => nf.form().name(),
            AnyNf::C6(nf) => nf.form().name(),
            AnyNf::Box(nf) => nf.form().name(),
            AnyNf::Prism(nf) => nf.form().name(),
            AnyNf::Interval(_) => Form::Paper.name(),
        }
    }

    /// The exponent k (None for the paper's box NF, eq. 2.21, and the
    /// interval NF).
    #[getter]
    fn k(&self) -> Option<f64> {
        match &self.inner {
            AnyNf::C1(nf) => Some(nf.k()),
            AnyNf::C2(nf) => Some(nf.k()),
            AnyNf::C3(nf) => Some(nf.k()),
            AnyNf::C4(nf) => Some(nf.k()),
            AnyNf::C5(nf) => Some(nf.k()),
            AnyNf::C6(nf) => Some(nf.k()),
            AnyNf::Box(nf) => nf.k(),
            AnyNf::Prism(nf) => Some(nf.k()),
            AnyNf::Interval(_) => None,
        }
    }

    fn __repr__(&self) -> String {
        let name = match self.inner {
            AnyNf::Box(_) => "BoxNf",
            AnyNf::Prism(_) => "PrismNf",
            AnyNf::Interval(_) => "IntervalNf",
            _ => "ChainNf",
        };
        let goal: Vec<f64> = any_nf!(&self.inner, nf => nf.goal().iter().copied().collect());
        format!(
            "{name}(dim={}, form={:?}, k={:?}, goal={goal:?})",
            self.dim(),
            self.form(),
            self.k()
        )
    }
}

/// The chain NF of Prop. 2.1 on `I = {y ∈ ℝⁿ : y_{i+1} − y_i ≥ ρ_i,
/// i = 0..n}` with `y_0 = lower`, `y_{n+1} = upper` (eq. 2.16–2.17):
///
/// ```text
/// γ = ‖y − y*‖²,   β = Π_i g_i,   φ̃ = γ / (γᵏ + β)^{1/k}
/// paper  (form="paper"):  g_i = (y_{i+1} − y_i)² − ρ_i² = s_i (s_i + 2ρ_i),  k > (2n + 3)/2
/// affine (form="affine"): g_i = s_i (the slack y_{i+1} − y_i − ρ_i),        k ≥ (n + 1)/2
/// ```
///
/// Case 1 (the parallel rig, eq. 2.17) is n = 2 with `lower = y_min`,
/// `upper = y_max`, `collars = [0, ρ, 0]`. The goal is the only critical
/// point for every k the constructor accepts (proven, rustdoc of the core's
/// `nav` module). `ChainNf(lower, upper, collars, k, goal, form="paper")`:
/// `collars` n + 1 numbers ≥ 0, `goal` n numbers (1 ≤ n ≤ 6) strictly
/// inside; a bad parameter raises `ValueError` with the core's message
/// (for example the exponent's bound).
#[pyclass(module = "fovservo._fovservo", name = "ChainNf", extends = PyNf, frozen)]
pub struct PyChainNf;

fn chain<const N: usize>(
    lower: f64,
    upper: f64,
    collars: &[f64],
    k: f64,
    goal: &[f64],
    form: Form,
) -> PyResult<ChainNf<N>> {
    ChainNf::<N>::with_form(lower, upper, collars, k, vec_from::<N>("goal", goal)?, form).map_err(core_error)
}

#[pymethods]
impl PyChainNf {
    #[new]
    #[pyo3(signature = (lower, upper, collars, k, goal, form="paper"))]
    fn new(
        lower: f64,
        upper: f64,
        collars: Vec<f64>,
        k: f64,
        goal: Vec<f64>,
        form: &str,
    ) -> PyResult<PyClassInitializer<Self>> {
        let form = form_of(form)?;
        let c = &collars[..];
        let inner = match goal.len() {
            1 => AnyNf::C1(chain::<1>(lower, upper, c, k, &goal, form)?),
            2 => AnyNf::C2(chain::<2>(lower, upper, c, k, &goal, form)?),
            3 => AnyNf::C3(chain::<3>(lower, upper, c, k, &goal, form)?),
            4 => AnyNf::C4(chain::<4>(lower, upper, c, k, &goal, form)?),
            5 => AnyNf::C5(chain::<5>(lower, upper, c, k, &goal, form)?),
            6 => AnyNf::C6(chain::<6>(lower, upper, c, k, &goal, form)?),
            n => {
                return Err(PyValueError::new_err(format!(
                    "goal must have 1 to 6 numbers (the chain's dimension n), got {n}"
                )))
            }
        };
        Ok(PyClassInitializer::from(PyNf { inner }).add_subclass(Self))
    }

    /// The end values `(y_0, y_{n+1}) = (lower, upper)`.
    #[getter]
    fn ends(slf: PyRef<'_, Self>) -> (f64, f64) {
        any_chain(&slf.as_super().inner, |ends, _| ends)
    }

    /// The collars ρ_0..ρ_n.
    #[getter]
    fn collars(slf: PyRef<'_, Self>) -> Vec<f64> {
        any_chain(&slf.as_super().inner, |_, c| c)
    }
}

/// The chain's ends and collars.
fn any_chain<T>(nf: &AnyNf, f: impl FnOnce((f64, f64), Vec<f64>) -> T) -> T {
    match nf {
        AnyNf::C1(c) => f(c.ends(), c.collars().to_vec()),
        AnyNf::C2(c) => f(c.ends(), c.collars().to_vec()),
        AnyNf::C3(c) => f(c.ends(), c.collars().to_vec()),
        AnyNf::C4(c) => f(c.ends(), c.collars().to_vec()),
        AnyNf::C5(c) => f(c.ends(), c.collars().to_vec()),
        AnyNf::C6(c) => f(c.ends(), c.collars().to_vec()),
        _ => unreachable!("a ChainNf holds a chain"),
    }
}

/// The box NF of eq. 2.21 on `[lo₁, hi₁] × [lo₂, hi₂]` (less its
/// corners), with the per-camera rescale of §2.3, `s_i = (y_i − m_i)/w_i`:
///
/// ```text
/// paper  (form="paper"):  f_i = (s_i − s*_i)/sqrt(¼ − s_i²),  φ̄ = ½ fᵀKf,  φ̃ = φ̄/(1 + φ̄)     (eq. 2.21)
/// affine (form="affine"): β = Π (½ ± s_i),  γ = (s − s*)ᵀK(s − s*),  φ̃ = γ/(γᵏ + β)^{1/k},  k ≥ 2
/// ```
///
/// `BoxNf(lower, upper, goal, gain=None, form="paper", k=None)`: `lower`,
/// `upper` the two cameras' limits `[lo₁, lo₂]`, `[hi₁, hi₂]`; `gain` K
/// symmetric positive definite (2×2, the identity if None); `k` only for
/// the affine form (default 2). Constraints of the errors: 0 `y1 ≥ lo₁`,
/// 1 `y1 ≤ hi₁`, 2 `y2 ≥ lo₂`, 3 `y2 ≤ hi₂`.
#[pyclass(module = "fovservo._fovservo", name = "BoxNf", extends = PyNf, frozen)]
pub struct PyBoxNf;

#[pymethods]
impl PyBoxNf {
    #[new]
    #[pyo3(signature = (lower, upper, goal, gain=None, form="paper", k=None))]
    fn new(
        lower: [f64; 2],
        upper: [f64; 2],
        goal: Vec<f64>,
        gain: Option<&Bound<'_, PyAny>>,
        form: &str,
        k: Option<f64>,
    ) -> PyResult<PyClassInitializer<Self>> {
        let gain = match gain.filter(|g| !g.is_none()) {
            Some(g) => matn::<2>("gain", g)?,
            None => Mat2::identity(),
        };
        let goal: Vec2 = vec_from::<2>("goal", &goal)?;
        let nf = match form_of(form)? {
            Form::Paper => {
                if k.is_some() {
                    return Err(PyValueError::new_err(
                        "k: the paper's box NF (eq. 2.21) has no exponent; give form=\"affine\" to use one",
                    ));
                }
                BoxNf::new(lower, upper, gain, goal)
            }
            Form::Affine => BoxNf::affine(lower, upper, gain, k.unwrap_or(2.0), goal),
        }
        .map_err(core_error)?;
        Ok(PyClassInitializer::from(PyNf {
            inner: AnyNf::Box(nf),
        })
        .add_subclass(Self))
    }

    /// The gain K (2×2).
    #[getter]
    fn gain<'py>(slf: PyRef<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        arr2(py, &the_box(&slf.as_super().inner).gain())
    }

    /// The lower limits `[lo₁, lo₂]`.
    #[getter]
    fn lower<'py>(slf: PyRef<'py, Self>) -> Bound<'py, PyArray1<f64>> {
        arr1(slf.py(), &the_box(&slf.as_super().inner).lower())
    }

    /// The upper limits `[hi₁, hi₂]`.
    #[getter]
    fn upper<'py>(slf: PyRef<'py, Self>) -> Bound<'py, PyArray1<f64>> {
        arr1(slf.py(), &the_box(&slf.as_super().inner).upper())
    }

    /// The rescaled image `s = (y − m)/w` in `[−½, ½]²` (§2.3).
    fn rescale<'py>(slf: PyRef<'py, Self>, y: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(arr1(
            slf.py(),
            &the_box(&slf.as_super().inner).rescale(&vecn::<2>("y", y)?),
        ))
    }
}

fn the_box(nf: &AnyNf) -> &BoxNf {
    match nf {
        AnyNf::Box(b) => b,
        _ => unreachable!("a BoxNf holds a box"),
    }
}

/// The prism NF of 3-D rectified stereo on `I_ρ × [v_min, v_max]`:
/// Case 1's triangle in the columns, an interval in the rows, all five
/// facets as factors:
///
/// ```text
/// d_0 = y1 − u_min,  d_1 = y2 − y1 (collar ρ),  d_2 = u_max − y2,  d_3 = y3 − v_min,  d_4 = v_max − y3
/// paper  (form="paper"):  g_i = d_i² − ρ_i²,   k ≥ 5     (m = 10 affine factors)
/// affine (form="affine"): g_i = d_i − ρ_i,     k ≥ 2.5   (m = 5)
/// β = Π g_i,  γ = ‖y − y*‖²,  φ̃ = γ / (γᵏ + β)^{1/k}
/// ```
///
/// The goal is the only critical point for every k the constructor
/// accepts (proven: convex-over-concave, k ≥ m/2). `PrismNf(columns, rows,
/// collar, k, goal, form="paper")`: `columns = (u_min, u_max)`, `rows =
/// (v_min, v_max)`, ρ > 0. Constraints of the errors: 0 `y1 ≥ u_min`,
/// 1 `y2 − y1 ≥ ρ`, 2 `y2 ≤ u_max`, 3 `y3 ≥ v_min`, 4 `y3 ≤ v_max`.
#[pyclass(module = "fovservo._fovservo", name = "PrismNf", extends = PyNf, frozen)]
pub struct PyPrismNf;

#[pymethods]
impl PyPrismNf {
    #[new]
    #[pyo3(signature = (columns, rows, collar, k, goal, form="paper"))]
    fn new(
        columns: (f64, f64),
        rows: (f64, f64),
        collar: f64,
        k: f64,
        goal: Vec<f64>,
        form: &str,
    ) -> PyResult<PyClassInitializer<Self>> {
        let nf = PrismNf::with_form(
            fov("columns", columns)?,
            fov("rows", rows)?,
            collar,
            k,
            vec_from::<3>("goal", &goal)?,
            form_of(form)?,
        )
        .map_err(core_error)?;
        Ok(PyClassInitializer::from(PyNf {
            inner: AnyNf::Prism(nf),
        })
        .add_subclass(Self))
    }

    /// The collar ρ.
    #[getter]
    fn collar(slf: PyRef<'_, Self>) -> f64 {
        match &slf.as_super().inner {
            AnyNf::Prism(p) => p.collar(),
            _ => unreachable!("a PrismNf holds a prism"),
        }
    }
}

/// The 1-D NF of §4.3, `φ(q) = q²/(1 − ρ)²` on `[−1 + ρ, 1 − ρ]`.
/// `IntervalNf(collar)`, 0 ≤ ρ < 1.
#[pyclass(module = "fovservo._fovservo", name = "IntervalNf", extends = PyNf, frozen)]
pub struct PyIntervalNf;

#[pymethods]
impl PyIntervalNf {
    #[new]
    fn new(collar: f64) -> PyResult<PyClassInitializer<Self>> {
        let nf = IntervalNf::new(collar).map_err(core_error)?;
        Ok(PyClassInitializer::from(PyNf {
            inner: AnyNf::Interval(nf),
        })
        .add_subclass(Self))
    }

    /// The gain α = (κ/2)(1 − ρ)² that turns the NF law into a linear
    /// spring of stiffness κ.
    fn spring_alpha(slf: PyRef<'_, Self>, stiffness: f64) -> f64 {
        match &slf.as_super().inner {
            AnyNf::Interval(i) => i.spring_alpha(stiffness),
            _ => unreachable!("an IntervalNf holds an interval"),
        }
    }
}

// ---------------------------------------------------------------- pullback

/// The pullbacks a Python `Pullback` holds.
#[derive(Clone, Copy)]
pub(crate) enum AnyPullback {
    Chain(Pullback<ChainNf<2>>),
    Box(Pullback<BoxNf>),
    Prism(StereoPullback),
}

/// Runs `$body` with `$p` the core pullback (any of the three).
macro_rules! any_pullback {
    ($e:expr, $p:ident => $body:expr) => {
        match $e {
            $crate::model::AnyPullback::Chain($p) => $body,
            $crate::model::AnyPullback::Box($p) => $body,
            $crate::model::AnyPullback::Prism($p) => $body,
        }
    };
}

/// An image-space NF composed with a camera map: an NF on task space
/// (eq. 2.14, §4.4),
///
/// ```text
/// φ(x) = φ̃(c(x)),   ∇φ(x) = Dc(x)ᵀ ∇φ̃(c(x))                   (2.14)
/// ∇²φ(x) = Dcᵀ ∇²φ̃ Dc + Σ_i ∂φ̃/∂y_i ∇²c_i(x)
/// ```
///
/// `Pullback(rig, nf)`: a planar `Rig` with a 2-D `ChainNf` or a `BoxNf`,
/// or a `StereoRig` with a `PrismNf`; the goal image must triangulate to a
/// point both cameras see (`ValueError` otherwise). Because `c` is a
/// diffeomorphism from the visible set onto the NF's domain, φ has exactly
/// the critical points of φ̃ and equals 1 exactly on the boundary of the
/// safe set.
#[pyclass(module = "fovservo._fovservo", name = "Pullback", frozen)]
pub struct PyPullback {
    pub(crate) inner: AnyPullback,
}

fn pb_dict<'py, const N: usize>(
    py: Python<'py>,
    at: &fovservo::PulledBack<N>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("y", arr1(py, &at.y))?;
    d.set_item("dc", arr2(py, &at.dc)?)?;
    d.set_item("phi", at.phi)?;
    d.set_item("grad_image", arr1(py, &at.grad_image))?;
    d.set_item("grad_task", arr1(py, &at.grad_task))?;
    Ok(d)
}

/// `f(p, x)` at the world point `x`, a point outside the NF's domain an
/// error in words.
fn pb_at<F: NavigationFunction<N>, C: fovservo::CameraMap<N>, T, const N: usize>(
    p: &Pullback<F, C, N>,
    x: &Bound<'_, PyAny>,
    f: impl FnOnce(&Pullback<F, C, N>, VecN<N>) -> Result<T, Error>,
) -> PyResult<T> {
    f(p, vecn::<N>("x", x)?).map_err(|e| nf_error(p.image_nf(), e))
}

#[pymethods]
impl PyPullback {
    #[new]
    fn new(rig: &Bound<'_, PyAny>, nf: &Bound<'_, PyNf>) -> PyResult<Self> {
        let nf = nf.get().inner;
        let inner = if let Ok(r) = rig.cast::<PyRig>() {
            let r = r.get().inner;
            match nf {
                AnyNf::C2(c) => AnyPullback::Chain(Pullback::new(r, c).map_err(core_error)?),
                AnyNf::Box(b) => AnyPullback::Box(Pullback::new(r, b).map_err(core_error)?),
                _ => {
                    return Err(PyValueError::new_err(
                        "a planar Rig takes a 2-D ChainNf or a BoxNf (the StereoRig takes the PrismNf)",
                    ))
                }
            }
        } else if let Ok(r) = rig.cast::<PyStereoRig>() {
            match nf {
                AnyNf::Prism(p) => {
                    AnyPullback::Prism(StereoPullback::new(r.get().inner, p).map_err(core_error)?)
                }
                _ => return Err(PyValueError::new_err("a StereoRig takes a PrismNf")),
            }
        } else {
            return Err(PyValueError::new_err("rig must be a Rig or a StereoRig"));
        };
        Ok(Self { inner })
    }

    /// The dimension N: 2 (planar rig) or 3 (stereo pair).
    #[getter]
    fn dim(&self) -> usize {
        match self.inner {
            AnyPullback::Prism(_) => 3,
            _ => 2,
        }
    }

    /// The goal in task space, `x* = c⁻¹(y*)` [m].
    #[getter]
    fn goal_point<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        any_pullback!(&self.inner, p => arr1(py, &p.goal_point()))
    }

    /// The goal image `y*` (the NF's goal).
    #[getter]
    fn goal_image<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        any_pullback!(&self.inner, p => arr1(py, &p.image_nf().goal()))
    }

    /// The camera map (a copy): a `Rig` or a `StereoRig`.
    #[getter]
    fn rig(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        Ok(match &self.inner {
            AnyPullback::Chain(p) => Py::new(py, PyRig { inner: *p.rig() })?.into_any(),
            AnyPullback::Box(p) => Py::new(py, PyRig { inner: *p.rig() })?.into_any(),
            AnyPullback::Prism(p) => Py::new(py, PyStereoRig { inner: *p.rig() })?.into_any(),
        })
    }

    /// The image-space NF (a copy).
    #[getter]
    fn nf(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        /// The NF `inner` as an object of its class `S`.
        fn object<S: pyo3::PyClass<BaseType = PyNf>>(
            py: Python<'_>,
            inner: AnyNf,
            class: S,
        ) -> PyResult<Py<PyAny>> {
            Ok(Py::new(py, PyClassInitializer::from(PyNf { inner }).add_subclass(class))?.into_any())
        }
        match &self.inner {
            AnyPullback::Chain(p) => object(py, AnyNf::C2(*p.image_nf()), PyChainNf),
            AnyPullback::Box(p) => object(py, AnyNf::Box(*p.image_nf()), PyBoxNf),
            AnyPullback::Prism(p) => object(py, AnyNf::Prism(*p.image_nf()), PyPrismNf),
        }
    }

    /// Everything the controllers need at a world point `x`, computed once:
    /// a dict with `y = c(x)`, `dc = Dc(x)`, `phi = φ(x) = φ̃(y)`,
    /// `grad_image = ∇φ̃(y)` and `grad_task = ∇φ(x) = Dcᵀ∇φ̃` (eq. 2.14).
    /// `ValueError` when a camera has the point behind it or its image is
    /// outside the NF's domain.
    fn evaluate<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        any_pullback!(&self.inner, p => pb_dict(py, &pb_at(p, x, Pullback::evaluate)?))
    }

    /// `φ(x) = φ̃(c(x))`.
    fn value(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        any_pullback!(&self.inner, p => pb_at(p, x, Pullback::value))
    }

    /// `∇φ(x) = Dcᵀ ∇φ̃` (eq. 2.14).
    fn gradient<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        any_pullback!(&self.inner, p => Ok(arr1(py, &pb_at(p, x, Pullback::gradient)?)))
    }

    /// `∇²φ(x) = Dcᵀ ∇²φ̃ Dc + Σ_i ∂φ̃/∂y_i ∇²c_i`.
    fn hessian<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        any_pullback!(&self.inner, p => arr2(py, &pb_at(p, x, Pullback::hessian)?))
    }

    fn __repr__(&self) -> String {
        let nf = match self.inner {
            AnyPullback::Chain(_) => "ChainNf",
            AnyPullback::Box(_) => "BoxNf",
            AnyPullback::Prism(_) => "PrismNf",
        };
        format!("Pullback(dim={}, nf={nf})", self.dim())
    }
}
