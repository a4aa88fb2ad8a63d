//! The core's controllers as Python classes: thin wrappers that convert
//! numpy arrays to the core's fixed-size vectors and call the core's laws.
//!
//! A law's dimension is fixed by its matrices or goal (2 planar, 3
//! stereo); a law with none (the first-order law with the image or
//! identity metric, the second-order law with a scalar damping) holds both
//! and takes the pullback's.

use fovservo::control::mpc::{Mpc, DEFAULT_HORIZON, DEFAULT_STEP};
use fovservo::control::{CbfForce, CbfVelocity, ImageDynamics, SafeImage};
use fovservo::servo::ServoLaw;
use fovservo::{
    CameraMap, Classical, ClassicalJacobian, FirstOrder, MatN, Mechanism, Metric, NavigationFunction,
    PointMass, Pullback, SecondOrder, VecN,
};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::model::{
    arr1, arr2, core_error, matn, unseen, vecn, AnyNf, AnyPullback, PyNf, PyPullback, PyRig, PyStereoRig,
};

/// The same expression on whichever law a [`ByDim`] holds (the planar one
/// when it holds both): `on_law!(&self.inner, l => l.alpha())`.
macro_rules! on_law {
    ($inner:expr, $l:ident => $e:expr) => {
        match $inner {
            ByDim::Two($l) | ByDim::Both($l, _) => $e,
            ByDim::Three($l) => $e,
        }
    };
}

/// A law of dimension 2, 3, or one valid in both.
#[derive(Clone, Copy)]
pub(crate) enum ByDim<A, B> {
    Two(A),
    Three(B),
    Both(A, B),
}

impl<A, B> ByDim<A, B> {
    pub(crate) fn two(&self) -> PyResult<&A> {
        match self {
            ByDim::Two(a) | ByDim::Both(a, _) => Ok(a),
            ByDim::Three(_) => Err(PyValueError::new_err(
                "this law is 3-D (stereo); the pullback or input is 2-D (planar)",
            )),
        }
    }

    pub(crate) fn three(&self) -> PyResult<&B> {
        match self {
            ByDim::Three(b) | ByDim::Both(_, b) => Ok(b),
            ByDim::Two(_) => Err(PyValueError::new_err(
                "this law is 2-D (planar); the pullback or input is 3-D (stereo)",
            )),
        }
    }

    fn dim(&self) -> Option<usize> {
        match self {
            ByDim::Two(_) => Some(2),
            ByDim::Three(_) => Some(3),
            ByDim::Both(..) => None,
        }
    }
}

/// Runs `$body` with `$p` the core pullback and `$l` the law of its
/// dimension.
macro_rules! on_pullback {
    ($pb:expr, $law:expr, |$p:ident, $l:ident| $body:expr) => {
        match &$pb.inner {
            AnyPullback::Chain($p) => {
                let $l = $law.two()?;
                $body
            }
            AnyPullback::Box($p) => {
                let $l = $law.two()?;
                $body
            }
            AnyPullback::Prism($p) => {
                let $l = $law.three()?;
                $body
            }
        }
    };
}

/// `ByDim::Two($e)` or `ByDim::Three($e)` as the length `$n` of the input
/// `$name` is 2 or 3 (else the error naming both): the same text in both
/// arms, each arm's dimension inferred from the law type it builds.
macro_rules! by_length {
    ($name:expr, $n:expr => $e:expr) => {
        match $n {
            2 => ByDim::Two($e),
            3 => ByDim::Three($e),
            n => return Err(length_error($name, n)),
        }
    };
}

/// `$e` with `$l` the law of `$inner` of the dimension the length `$n` of
/// the input `$name` gives (the same text in both arms).
macro_rules! at_length {
    ($inner:expr, $name:expr, $n:expr, |$l:ident| $e:expr) => {
        match $n {
            2 => {
                let $l = $inner.two()?;
                $e
            }
            3 => {
                let $l = $inner.three()?;
                $e
            }
            n => Err(length_error($name, n)),
        }
    };
}

/// The law `$e` built from each law `$l` that `$inner` holds, of the same
/// dimension (a CBF law from its classical nominal law).
macro_rules! map_law {
    ($inner:expr, $l:ident => $e:expr) => {
        match $inner {
            ByDim::Two($l) => ByDim::Two($e),
            ByDim::Three($l) => ByDim::Three($e),
            ByDim::Both(a, b) => ByDim::Both(
                {
                    let $l = a;
                    $e
                },
                {
                    let $l = b;
                    $e
                },
            ),
        }
    };
}

/// A law class: the `#[pyclass]` `$py` (Python name `$name`) over the
/// core law `$law` of dimension 2, 3 or both (`inner`), with its scalar
/// properties as `#[pyo3(get)]` fields, each read from the core law's
/// method of the same name when the class is built (`$py::from_law`;
/// the class is frozen, so they cannot drift from `inner`), and `dim`:
/// 2 or 3, None when the law holds both.
macro_rules! law_class {
    (
        $(#[$doc:meta])*
        $py:ident = $name:literal, $law:ident {
            $($(#[$field_doc:meta])* $field:ident: $t:ty,)*
        }
        $(#[$dim_doc:meta])*
        dim
    ) => {
        $(#[$doc])*
        #[pyclass(module = "fovservo._fovservo", name = $name, frozen)]
        pub struct $py {
            pub(crate) inner: ByDim<$law<2>, $law<3>>,
            $($(#[$field_doc])* #[pyo3(get)] $field: $t,)*
            $(#[$dim_doc])*
            #[pyo3(get)]
            dim: Option<usize>,
        }

        impl $py {
            /// The class holding `inner`.
            fn from_law(inner: ByDim<$law<2>, $law<3>>) -> Self {
                Self {
                    $($field: on_law!(&inner, l => l.$field()),)*
                    dim: inner.dim(),
                    inner,
                }
            }
        }
    };
}

/// `"True"` or `"False"`, as Python writes a bool.
fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

/// The length of a sequence (the dimension an input gives).
fn length(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    let v: Vec<f64> = obj
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{name} must be a sequence of numbers")))?;
    Ok(v.len())
}

fn length_error(name: &str, n: usize) -> PyErr {
    PyValueError::new_err(format!("{name} must have 2 or 3 numbers, got {n}"))
}

/// The dimension, 2 or 3, that a matrix input `name` (which may also be
/// `alt`) gives by its number of rows.
fn matrix_dim(name: &str, alt: &str, obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    let rows: Vec<Vec<f64>> = obj
        .extract()
        .map_err(|_| PyValueError::new_err(format!("{name} must be {alt} or a matrix")))?;
    match rows.len() {
        n @ (2 | 3) => Ok(n),
        n => Err(PyValueError::new_err(format!(
            "{name} must be a 2×2 or 3×3 matrix, got {n} rows"
        ))),
    }
}

fn optional_vec<const N: usize>(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<VecN<N>>> {
    match obj.filter(|o| !o.is_none()) {
        None => Ok(None),
        Some(o) => {
            if let Ok(v) = o.extract::<f64>() {
                return Ok(Some(VecN::<N>::repeat(v)));
            }
            vecn::<N>(name, o).map(Some)
        }
    }
}

/// An optional vector input, zeros when absent.
fn vec_or_zeros<const N: usize>(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<VecN<N>> {
    Ok(optional_vec::<N>(name, obj)?.unwrap_or_else(VecN::<N>::zeros))
}

/// A damping B given as a number b (B = b I) or an N×N matrix.
fn damping_matrix<const N: usize>(damping: &Bound<'_, PyAny>) -> PyResult<MatN<N>> {
    match damping.extract::<f64>() {
        Ok(b) => Ok(MatN::<N>::identity() * b),
        Err(_) => matn::<N>("damping", damping),
    }
}

fn point_mass<const N: usize>(mass: f64, gravity: Option<&Bound<'_, PyAny>>) -> PyResult<PointMass<N>> {
    PointMass::new(mass, vec_or_zeros::<N>("gravity", gravity)?).map_err(core_error)
}

/// The state of the point mass that the methods taking a pullback model
/// the robot as, as Python gives it: its position (input `"q"`, or `"x"`
/// for the MPC), its rate `q_dot` (zeros if None), `mass` [kg] and the
/// gravity acceleration `gravity` [m/s²] (zeros if None).
struct PointState<'a, 'py> {
    position: (&'static str, &'a Bound<'py, PyAny>),
    q_dot: Option<&'a Bound<'py, PyAny>>,
    mass: f64,
    gravity: Option<&'a Bound<'py, PyAny>>,
}

impl<'a, 'py> PointState<'a, 'py> {
    fn new(
        position: (&'static str, &'a Bound<'py, PyAny>),
        q_dot: Option<&'a Bound<'py, PyAny>>,
        mass: f64,
        gravity: Option<&'a Bound<'py, PyAny>>,
    ) -> Self {
        Self {
            position,
            q_dot,
            mass,
            gravity,
        }
    }

    fn position<const N: usize>(&self) -> PyResult<VecN<N>> {
        vecn::<N>(self.position.0, self.position.1)
    }

    /// The point mass, the rate and the position (checked in that order).
    fn get<const N: usize>(&self) -> PyResult<(PointMass<N>, VecN<N>, VecN<N>)> {
        let m = point_mass::<N>(self.mass, self.gravity)?;
        let qd = vec_or_zeros::<N>("q_dot", self.q_dot)?;
        Ok((m, qd, self.position()?))
    }
}

/// The image and its Jacobian at the world point `x` (input name `"x"`).
fn image_at<F, C, const N: usize>(p: &Pullback<F, C, N>, x: VecN<N>) -> PyResult<(VecN<N>, MatN<N>)>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
{
    p.rig().image_and_jacobian(x).map_err(unseen)
}

// ---------------------------------------------------------------- first order

law_class! {
    /// The first-order NF law for a kinematic plant `ẋ = u` (§4):
    ///
    /// ```text
    /// u = −g M(x) ∇φ(x),   ∇φ = Dcᵀ ∇φ̃                       (eq. 2.14)
    /// M = I                 metric="identity": gradient flow in task space
    /// M = (DcᵀDc)⁻¹         metric="image": u = −g Dc⁻¹∇φ̃, the image follows ẏ = −g ∇φ̃(y)
    /// M                     a constant symmetric positive definite matrix
    /// metric="straight"     u = −s Dc⁻¹ (y − y*), s = g × barrier factor: the image straight to goal_image y*, φ the certificate
    /// barrier=True          u = −g M ∇φ / (1 − φ)   (descends −ln(1 − φ): the same paths, faster)
    /// ```
    ///
    /// `dφ/dt = −g ∇φᵀ M ∇φ ≤ 0` for every positive definite M, so φ never
    /// rises and the point never reaches the FOV boundary φ = 1 (proven, §4);
    /// a speed limit [m/s] scales `u` by a positive factor, which keeps this.
    /// `FirstOrder(gain=1.0, metric=None, speed_limit=None, barrier=False, goal_image=None)`:
    /// `metric` `"image"` (the default, also for None), `"identity"`, a
    /// 2×2 / 3×3 matrix (which fixes the law's dimension), or `"straight"` with
    /// `goal_image` y* (its length fixes the dimension): `u = −g Dc⁻¹ (y − y*)`,
    /// the image straight to the goal, where `(y − y*)ᵀ∇φ̃ > 0` (everywhere off
    /// the goal for every chain and prism NF), the image metric's command
    /// elsewhere; φ never rises either way (proven). `goal_image` must be the
    /// NF's goal image: another point becomes the target (the view still kept),
    /// and `Servo(pullback, law, …)` refuses it (`ValueError`).
    PyFirstOrder = "FirstOrder", FirstOrder {
        /// The gain g.
        gain: f64,
        /// The speed limit [m/s], or None.
        speed_limit: Option<f64>,
        /// Whether the barrier rescaling `1/(1 − φ)` is on.
        barrier: bool,
    }
    /// 2 or 3 when a metric matrix fixes it, None when the law takes the
    /// pullback's.
    dim
}

#[pymethods]
impl PyFirstOrder {
    #[new]
    #[pyo3(signature = (gain=1.0, metric=None, speed_limit=None, barrier=false, goal_image=None))]
    fn new(
        gain: f64,
        metric: Option<&Bound<'_, PyAny>>,
        speed_limit: Option<f64>,
        barrier: bool,
        goal_image: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let named = match metric.filter(|m| !m.is_none()) {
            None => Some(Metric::<2>::Image),
            Some(m) => match m.extract::<String>() {
                Ok(s) if s == "image" => Some(Metric::Image),
                Ok(s) if s == "identity" => Some(Metric::Identity),
                Ok(s) if s == "straight" => {
                    let g = goal_image.ok_or_else(|| {
                        PyValueError::new_err(
                            "metric \"straight\" needs goal_image: the goal image y* (2 numbers planar, 3 stereo)",
                        )
                    })?;
                    let inner = by_length!("goal_image", g.len() => law(
                        gain,
                        Metric::Straight { goal_image: crate::model::vec_from("goal_image", &g)? },
                        speed_limit,
                        barrier,
                    )?);
                    return Ok(Self::from_law(inner));
                }
                Ok(s) => {
                    return Err(PyValueError::new_err(format!(
                    "metric {s:?}: expected \"image\", \"identity\", \"straight\" or a symmetric positive definite matrix"
                )))
                }
                Err(_) => None,
            },
        };
        if goal_image.is_some() {
            return Err(PyValueError::new_err(
                "goal_image is used only with metric=\"straight\"; remove it or set metric=\"straight\"",
            ));
        }
        fn law<const N: usize>(
            gain: f64,
            m: Metric<N>,
            speed_limit: Option<f64>,
            barrier: bool,
        ) -> PyResult<FirstOrder<N>> {
            FirstOrder::new(gain, m, speed_limit)
                .map(|l| l.with_barrier(barrier))
                .map_err(core_error)
        }
        let both = |m2: Metric<2>, m3: Metric<3>| -> PyResult<_> {
            Ok(ByDim::Both(
                law(gain, m2, speed_limit, barrier)?,
                law(gain, m3, speed_limit, barrier)?,
            ))
        };
        let inner = match named {
            Some(Metric::Image) => both(Metric::Image, Metric::Image)?,
            Some(_) => both(Metric::Identity, Metric::Identity)?,
            None => {
                let m = metric.expect("a matrix metric");
                let n = matrix_dim("metric", "\"image\", \"identity\"", m)?;
                by_length!("metric", n => law(gain, Metric::Matrix(matn("metric", m)?), speed_limit, barrier)?)
            }
        };
        Ok(Self::from_law(inner))
    }

    /// `"image"`, `"identity"` or the metric matrix.
    #[getter]
    fn metric(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let m = on_law!(&self.inner, l => match l.metric() {
            Metric::Image => "image".into_pyobject(py)?.into_any(),
            Metric::Identity => "identity".into_pyobject(py)?.into_any(),
            Metric::Matrix(m) => arr2(py, &m)?,
            Metric::Straight { .. } => "straight".into_pyobject(py)?.into_any(),
        });
        Ok(m.unbind())
    }

    /// The goal image y* of `metric="straight"` (None for the other metrics).
    #[getter]
    fn goal_image(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        Ok(on_law!(&self.inner, l => match l.metric() {
            Metric::Straight { goal_image } => Some(arr1(py, &goal_image).into_any().unbind()),
            _ => None,
        }))
    }

    /// `u = −g M(x) ∇φ(x)` at the world point `x` [m] for the pullback φ.
    /// `ValueError` outside the safe set, or where the image metric's `Dc`
    /// is singular.
    fn command<'py>(
        &self,
        py: Python<'py>,
        pullback: &PyPullback,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_pullback!(pullback, self.inner, |p, l| Ok(arr1(
            py,
            &l.command(p, vecn("x", x)?).map_err(core_error)?
        )))
    }

    /// The command from the quantities at the point, as `pullback.evaluate`
    /// returns them (`y`, `dc`, `phi`, `grad_image`; `∇φ = Dcᵀ∇φ̃` is
    /// recomputed).
    fn command_from<'py>(
        &self,
        py: Python<'py>,
        at: &Bound<'py, PyDict>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let get = |k: &str| {
            at.get_item(k)?
                .ok_or_else(|| PyValueError::new_err(format!("at: missing key {k:?}")))
        };
        let y = get("y")?;
        let phi: f64 = get("phi")?.extract()?;
        at_length!(self.inner, "y", length("y", &y)?, |l| {
            let at = fovservo::PulledBack::from_image(
                vecn("y", &y)?,
                matn("dc", &get("dc")?)?,
                phi,
                vecn("grad_image", &get("grad_image")?)?,
            );
            Ok(arr1(py, &l.command_from(&at).map_err(core_error)?))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "FirstOrder(gain={:?}, speed_limit={:?}, barrier={})",
            self.gain,
            self.speed_limit,
            py_bool(self.barrier)
        )
    }
}

// ---------------------------------------------------------------- second order

law_class! {
    /// The second-order NF law for a fully actuated Lagrangian plant, and its
    /// energy certificate (§4, footnote 1):
    ///
    /// ```text
    /// plant   M(q) q̈ + C(q, q̇) q̇ + g(q) = τ
    /// law     τ = −α ∇_q φ(q) − B q̇ + g(q),      ∇_q φ = J_fkᵀ Dcᵀ ∇φ̃
    /// energy  E = α φ(q) + ½ q̇ᵀ M(q) q̇,         dE/dt = −q̇ᵀ B q̇ ≤ 0
    /// barrier ψ = ln((1 + ε)/(1 + ε − φ)), ε = 1e-7: τ = −α ∇ψ − B q̇ + g, E = αψ + ½ q̇ᵀMq̇
    /// ```
    ///
    /// A start with `E(0) < α` (α ψ(1) with the barrier) can never reach the
    /// FOV boundary (proven). The methods taking a pullback model the robot as
    /// a point mass carrying the feature (`q = x`, `J_fk = I`, `M = m I`,
    /// `g(q) = −m a` for the gravity acceleration `a`).
    /// `SecondOrder(alpha, damping, torque_limit=None, barrier=False, shaping=0.0, shaped_damping=False)`:
    /// `damping` B a number (B = b I) or a symmetric positive definite matrix;
    /// `torque_limit` per axis (a number for all axes); `shaping` c ≥ 0 the
    /// potential P with `P' = (1 + c√φ) w(φ)` (w = 1, or the barrier's
    /// `1/(1 + ε − φ)`): the same NF's set, the same local rate; with
    /// `shaped_damping=True` (needs c > 0) the damping `B(φ) = √(1 + c√φ) B`.
    /// Both keep `dE/dt ≤ 0` for `E = αP(φ) + ½q̇ᵀMq̇` (proven).
    PySecondOrder = "SecondOrder", SecondOrder {
        /// α.
        alpha: f64,
        /// Whether the barrier potential ψ is used.
        barrier: bool,
        /// The potential's shaping c (0: none).
        shaping: f64,
        /// Whether the damping is shaped with the push, `B(φ) = √(1 + c√φ) B`.
        shaped_damping: bool,
    }
    /// 2 or 3 when a matrix or the torque limits fix it, else None.
    dim
}

fn so_torque<F: NavigationFunction<N>, C: CameraMap<N>, const N: usize>(
    law: &SecondOrder<N>,
    p: &Pullback<F, C, N>,
    state: &PointState<'_, '_>,
) -> PyResult<VecN<N>> {
    let (m, qd, q) = state.get::<N>()?;
    law.torque(p, &m, q, qd).map_err(core_error)
}

fn so_certificate<'py, F: NavigationFunction<N>, C: CameraMap<N>, const N: usize>(
    py: Python<'py>,
    law: &SecondOrder<N>,
    p: &Pullback<F, C, N>,
    state: &PointState<'_, 'py>,
) -> PyResult<Bound<'py, PyDict>> {
    let (m, qd, q) = state.get::<N>()?;
    let c = law.certificate(p, &m, q, qd).map_err(core_error)?;
    let d = PyDict::new(py);
    d.set_item("phi", c.phi)?;
    d.set_item("energy", c.energy)?;
    d.set_item("level", c.level)?;
    d.set_item("margin", c.margin())?;
    d.set_item("holds", c.holds())?;
    Ok(d)
}

fn so_speed<F: NavigationFunction<N>, C: CameraMap<N>, const N: usize>(
    law: &SecondOrder<N>,
    p: &Pullback<F, C, N>,
    q: &Bound<'_, PyAny>,
    direction: &Bound<'_, PyAny>,
    mass: f64,
) -> PyResult<f64> {
    let m = point_mass::<N>(mass, None)?;
    law.max_safe_speed(p, &m, vecn::<N>("q", q)?, vecn::<N>("direction", direction)?)
        .map_err(core_error)
}

#[pymethods]
impl PySecondOrder {
    #[new]
    #[pyo3(signature = (alpha, damping, torque_limit=None, barrier=false, shaping=0.0, shaped_damping=false))]
    fn new(
        alpha: f64,
        damping: &Bound<'_, PyAny>,
        torque_limit: Option<&Bound<'_, PyAny>>,
        barrier: bool,
        shaping: f64,
        shaped_damping: bool,
    ) -> PyResult<Self> {
        if shaped_damping && shaping == 0.0 {
            return Err(PyValueError::new_err(
                "shaped_damping=True needs shaping > 0 (the damping is scaled by √(1 + c√φ), 1 for c = 0): \
                 give shaping or leave shaped_damping False",
            ));
        }

        let limit_dim = match torque_limit.filter(|t| !t.is_none()) {
            Some(t) if t.extract::<f64>().is_err() => Some(length("torque_limit", t)?),
            _ => None,
        };
        fn law<const N: usize>(
            alpha: f64,
            damping: &Bound<'_, PyAny>,
            torque_limit: Option<&Bound<'_, PyAny>>,
            barrier: bool,
            (shaping, shaped_damping): (f64, bool),
        ) -> PyResult<SecondOrder<N>> {
            let b = damping_matrix(damping)?;
            Ok(
                SecondOrder::new(alpha, b, optional_vec("torque_limit", torque_limit)?)
                    .map_err(core_error)?
                    .with_barrier(barrier)
                    .with_shaping(shaping)
                    .map_err(core_error)?
                    .with_shaped_damping(shaped_damping),
            )
        }
        let shape = (shaping, shaped_damping);
        let n = if damping.extract::<f64>().is_ok() {
            limit_dim
        } else {
            Some(matrix_dim("damping", "a number", damping)?)
        };
        let inner = match n {
            None => ByDim::Both(
                law(alpha, damping, torque_limit, barrier, shape)?,
                law(alpha, damping, torque_limit, barrier, shape)?,
            ),
            Some(n) => by_length!("torque_limit", n => law(alpha, damping, torque_limit, barrier, shape)?),
        };
        Ok(Self::from_law(inner))
    }

    /// `τ = −α ∇_q φ − B q̇ + g(q)` for a point mass `mass` [kg] under the
    /// gravity acceleration `gravity` [m/s²] (zeros if None) at `q` (the
    /// feature's position) with rate `q_dot`, scaled to the torque limits.
    #[pyo3(signature = (pullback, q, q_dot=None, mass=1.0, gravity=None))]
    fn torque<'py>(
        &self,
        py: Python<'py>,
        pullback: &PyPullback,
        q: &Bound<'py, PyAny>,
        q_dot: Option<&Bound<'py, PyAny>>,
        mass: f64,
        gravity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let state = PointState::new(("q", q), q_dot, mass, gravity);
        on_pullback!(pullback, self.inner, |p, l| Ok(arr1(
            py,
            &so_torque(l, p, &state)?
        )))
    }

    /// The torque from a precomputed `∇_q φ`, the rate `q̇` and the gravity
    /// force `g(q)`: `−α ∇_q φ − B q̇ + g(q)` (the barrier's `dψ/dφ` is
    /// the caller's: see `gradient_scale`).
    fn torque_from<'py>(
        &self,
        py: Python<'py>,
        grad_q: &Bound<'py, PyAny>,
        q_dot: &Bound<'py, PyAny>,
        gravity: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        at_length!(self.inner, "grad_q", length("grad_q", grad_q)?, |l| {
            let tau = l.torque_from(
                vecn("grad_q", grad_q)?,
                vecn("q_dot", q_dot)?,
                vecn("gravity", gravity)?,
            );
            Ok(arr1(py, &tau.map_err(core_error)?))
        })
    }

    /// The energy certificate of a start `(q, q̇)` of a point mass `mass`:
    /// a dict with `phi`, `energy` `E = αP(φ) + ½ q̇ᵀMq̇`, `level` `αP(1)`,
    /// `margin` (level − energy) and `holds` (E < level).
    #[pyo3(signature = (pullback, q, q_dot=None, mass=1.0))]
    fn certificate<'py>(
        &self,
        py: Python<'py>,
        pullback: &PyPullback,
        q: &Bound<'py, PyAny>,
        q_dot: Option<&Bound<'py, PyAny>>,
        mass: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let state = PointState::new(("q", q), q_dot, mass, None);
        on_pullback!(pullback, self.inner, |p, l| so_certificate(py, l, p, &state))
    }

    /// The largest start speed along `direction` for which the certificate
    /// holds: `sqrt(2α(1 − φ)/dᵀMd)` (`sqrt(2α(ψ(1) − ψ(φ))/dᵀMd)` with the
    /// barrier), d the unit direction.
    #[pyo3(signature = (pullback, q, direction, mass=1.0))]
    fn max_safe_speed(
        &self,
        pullback: &PyPullback,
        q: &Bound<'_, PyAny>,
        direction: &Bound<'_, PyAny>,
        mass: f64,
    ) -> PyResult<f64> {
        on_pullback!(pullback, self.inner, |p, l| so_speed(l, p, q, direction, mass))
    }

    /// The potential the law descends: φ, or ψ with the barrier.
    fn potential(&self, phi: f64) -> f64 {
        on_law!(&self.inner, l => l.potential(phi))
    }

    /// `dP/dφ = (1 + c√φ) w(φ)`: w = 1, or `1/(1 + ε − φ)` with the barrier.
    fn gradient_scale(&self, phi: f64) -> f64 {
        on_law!(&self.inner, l => l.gradient_scale(phi))
    }

    /// The damping's factor at φ: `√(1 + c√φ)` with the shaped damping, else 1.
    fn damping_scale(&self, phi: f64) -> f64 {
        on_law!(&self.inner, l => l.damping_scale(phi))
    }

    /// The least gain that certifies a start with `phi` and kinetic energy
    /// `kinetic`: `max(α, (1 + margin) K / (P(1) − P(φ₀)))`; None when
    /// φ₀ ≥ 1 or the inputs are not finite.
    #[pyo3(signature = (phi, kinetic, margin=0.0))]
    fn certifying_alpha(&self, phi: f64, kinetic: f64, margin: f64) -> Option<f64> {
        on_law!(&self.inner, l => l.certifying_alpha(phi, kinetic, margin))
    }

    fn __repr__(&self) -> String {
        format!(
            "SecondOrder(alpha={:?}, barrier={}, shaping={:?}, shaped_damping={})",
            self.alpha,
            py_bool(self.barrier),
            self.shaping,
            py_bool(self.shaped_damping)
        )
    }
}

// ---------------------------------------------------------------- classical

/// The classical law's Jacobian named `name`; `what` names the argument
/// in the error.
pub(crate) fn jacobian_kind(what: &str, name: &str) -> PyResult<ClassicalJacobian> {
    crate::model::choose(
        what,
        name,
        &[
            ("current", ClassicalJacobian::Current),
            ("goal", ClassicalJacobian::Goal),
            ("mean", ClassicalJacobian::Mean),
            ("transpose", ClassicalJacobian::Transpose),
        ],
    )
}

fn jacobian_name(j: ClassicalJacobian) -> &'static str {
    match j {
        ClassicalJacobian::Current => "current",
        ClassicalJacobian::Goal => "goal",
        ClassicalJacobian::Mean => "mean",
        ClassicalJacobian::Transpose => "transpose",
    }
}

law_class! {
    /// Classical image-based visual servoing, the baseline (eq. 1.1):
    ///
    /// ```text
    /// first order    u = −λ J⁺ (y − y*)                 J: current, at the goal, or their mean
    /// transpose      u = −λ Jᵀ (y − y*)                 gradient descent on ½‖y − y*‖² (1.2)
    /// second order   τ = −λ J⁺ (y − y*) − B q̇ + g(q)   the same law used as a force
    /// ```
    ///
    /// With the exact current Jacobian the image path is a straight segment
    /// (`ẏ = −λ(y − y*)`); the law has no guarantee near the FOV boundary.
    /// `Classical(goal_image, goal_jacobian, gain=1.0, jacobian="current",
    /// speed_limit=None)`, or `Classical.for_point(rig, goal_image, ...)` (the
    /// point moved directly, `J = Dc`, the goal Jacobian `Dc(c⁻¹(y*))`).
    PyClassical = "Classical", Classical {
        /// λ.
        gain: f64,
        /// The limit on ‖u‖ [m/s], or None.
        speed_limit: Option<f64>,
    }
    /// 2 or 3.
    dim
}

#[pymethods]
impl PyClassical {
    #[new]
    #[pyo3(signature = (goal_image, goal_jacobian, gain=1.0, jacobian="current", speed_limit=None))]
    fn new(
        goal_image: &Bound<'_, PyAny>,
        goal_jacobian: &Bound<'_, PyAny>,
        gain: f64,
        jacobian: &str,
        speed_limit: Option<f64>,
    ) -> PyResult<Self> {
        let j = jacobian_kind("jacobian", jacobian)?;
        let inner = by_length!("goal_image", length("goal_image", goal_image)? => Classical::new(
            gain,
            j,
            vecn("goal_image", goal_image)?,
            matn("goal_jacobian", goal_jacobian)?,
            speed_limit,
        )
        .map_err(core_error)?);
        Ok(Self::from_law(inner))
    }

    /// The law for a point moved directly (`J = Dc`) by the rig `rig` (a
    /// `Rig` or a `StereoRig`), with the goal Jacobian `Dc(c⁻¹(y*))`.
    #[staticmethod]
    #[pyo3(signature = (rig, goal_image, gain=1.0, jacobian="current", speed_limit=None))]
    fn for_point(
        rig: &Bound<'_, PyAny>,
        goal_image: &Bound<'_, PyAny>,
        gain: f64,
        jacobian: &str,
        speed_limit: Option<f64>,
    ) -> PyResult<Self> {
        fn law<C: CameraMap<N>, const N: usize>(
            rig: &C,
            goal_image: &Bound<'_, PyAny>,
            gain: f64,
            j: ClassicalJacobian,
            speed_limit: Option<f64>,
        ) -> PyResult<Classical<N>> {
            Classical::for_point(rig, vecn("goal_image", goal_image)?, gain, j, speed_limit)
                .map_err(core_error)
        }
        let j = jacobian_kind("jacobian", jacobian)?;
        let inner = if let Ok(r) = rig.cast::<PyRig>() {
            ByDim::Two(law(&r.get().inner, goal_image, gain, j, speed_limit)?)
        } else if let Ok(r) = rig.cast::<PyStereoRig>() {
            ByDim::Three(law(&r.get().inner, goal_image, gain, j, speed_limit)?)
        } else {
            return Err(PyValueError::new_err("rig must be a Rig or a StereoRig"));
        };
        Ok(Self::from_law(inner))
    }

    /// `"current"`, `"goal"`, `"mean"` or `"transpose"`.
    #[getter]
    fn jacobian(&self) -> &'static str {
        jacobian_name(on_law!(&self.inner, l => l.jacobian()))
    }

    /// The goal image y*.
    #[getter]
    fn goal_image<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        on_law!(&self.inner, l => arr1(py, &l.goal_image()))
    }

    /// `u = −λ J⁺ (y − y*)` (eq. 1.1) from the measured image `y` and the
    /// current image Jacobian (`Dc` for a point), scaled to the speed limit;
    /// `ValueError` where the Jacobian used is singular.
    fn velocity<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        jacobian: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_law!(&self.inner, l => Ok(arr1(
            py,
            &l.velocity(vecn("y", y)?, matn("jacobian", jacobian)?).map_err(core_error)?,
        )))
    }

    /// `τ = −λ J⁺ (y − y*) − B q̇ + g`, the law used as a force, scaled to
    /// the per-axis `torque_limit`; `damping` B a number or a matrix,
    /// `gravity` the force `g(q)` (zeros if None).
    #[pyo3(signature = (y, jacobian, q_dot, damping, gravity=None, torque_limit=None))]
    #[allow(clippy::too_many_arguments)]
    fn force<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        jacobian: &Bound<'py, PyAny>,
        q_dot: &Bound<'py, PyAny>,
        damping: &Bound<'py, PyAny>,
        gravity: Option<&Bound<'py, PyAny>>,
        torque_limit: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_law!(&self.inner, l => {
            let tau = l.force(
                vecn("y", y)?,
                matn("jacobian", jacobian)?,
                vecn("q_dot", q_dot)?,
                damping_matrix(damping)?,
                vec_or_zeros("gravity", gravity)?,
                optional_vec("torque_limit", torque_limit)?,
            );
            Ok(arr1(py, &tau.map_err(core_error)?))
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Classical(gain={:?}, jacobian={:?}, goal_image={:?})",
            self.gain,
            self.jacobian(),
            on_law!(&self.inner, l => l.goal_image().as_slice().to_vec())
        )
    }
}

// ---------------------------------------------------------------- CBF-QP

fn filtered<'py, const N: usize>(
    py: Python<'py>,
    f: &fovservo::control::cbf::Filtered<N>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("command", arr1(py, &f.command))?;
    d.set_item("nominal", arr1(py, &f.nominal))?;
    d.set_item("active", f.active)?;
    Ok(d)
}

/// The facets of a polytope NF of dimension N.
fn nf_facets2(nf: &PyNf) -> PyResult<fovservo::control::ImageFacets<2>> {
    use fovservo::control::PolytopeNf;
    match &nf.inner {
        AnyNf::C2(c) => Ok(c.facets()),
        AnyNf::Box(b) => Ok(b.facets()),
        _ => Err(PyValueError::new_err("a 2-D law takes a 2-D ChainNf or a BoxNf")),
    }
}

fn nf_facets3(nf: &PyNf) -> PyResult<fovservo::control::ImageFacets<3>> {
    use fovservo::control::PolytopeNf;
    match &nf.inner {
        AnyNf::C3(c) => Ok(c.facets()),
        AnyNf::Prism(p) => Ok(p.facets()),
        _ => Err(PyValueError::new_err(
            "a 3-D law takes a PrismNf or a 3-D ChainNf",
        )),
    }
}

fn cbf_velocity<'py, const N: usize>(
    py: Python<'py>,
    law: &CbfVelocity<N>,
    y: &Bound<'py, PyAny>,
    dc: &Bound<'py, PyAny>,
    facets: impl FnOnce() -> PyResult<fovservo::control::ImageFacets<N>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (y, dc) = (vecn("y", y)?, matn("dc", dc)?);
    filtered(py, &law.velocity(y, dc, &facets()?).map_err(core_error)?)
}

fn cbf_velocity_at<'py, F, C, const N: usize>(
    py: Python<'py>,
    law: &CbfVelocity<N>,
    p: &Pullback<F, C, N>,
    x: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    Pullback<F, C, N>: SafeImage<N>,
{
    let (y, dc) = image_at(p, vecn::<N>("x", x)?)?;
    filtered(py, &law.velocity(y, dc, &p.image_facets()).map_err(core_error)?)
}

law_class! {
    /// The first-order CBF-QP (the modern baseline; the core's `control::cbf`):
    /// the classical velocity law `u_nom = −λ J⁺ e` projected onto the commands
    /// that keep every facet `h_j(y) = w_jᵀ y + c_j ≥ 0` of the safe image set
    /// forward invariant,
    ///
    /// ```text
    /// u = argmin ‖u − u_nom‖²  s.t.  (Dcᵀ w_j)ᵀ u ≥ −γ h_j   ∀j      (ḣ_j ≥ −γ h_j, Ames et al. 2017)
    /// ```
    ///
    /// solved exactly by enumerating the active sets (no iterations), then
    /// scaled to the nominal law's speed limit (which keeps every constraint).
    /// Always feasible inside the safe set (proven); no convergence promise.
    /// `CbfVelocity(nominal, rate)`: `nominal` a `Classical`, γ > 0 [1/s].
    PyCbfVelocity = "CbfVelocity", CbfVelocity {
        /// γ [1/s].
        rate: f64,
    }
    /// 2 or 3.
    dim
}

#[pymethods]
impl PyCbfVelocity {
    #[new]
    fn new(nominal: &PyClassical, rate: f64) -> PyResult<Self> {
        Ok(Self::from_law(
            map_law!(nominal.inner, l => CbfVelocity::new(l, rate).map_err(core_error)?),
        ))
    }

    /// The filtered velocity at image `y` with image Jacobian `dc`, the
    /// facets those of the polytope NF `nf`: a dict with `command`,
    /// `nominal` (the classical command it replaced) and `active` (how many
    /// constraints were active). `ValueError` when the QP is infeasible.
    fn velocity<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        dc: &Bound<'py, PyAny>,
        nf: &PyNf,
    ) -> PyResult<Bound<'py, PyDict>> {
        match &self.inner {
            ByDim::Two(l) | ByDim::Both(l, _) => cbf_velocity(py, l, y, dc, || nf_facets2(nf)),
            ByDim::Three(l) => cbf_velocity(py, l, y, dc, || nf_facets3(nf)),
        }
    }

    /// `velocity` at the world point `x` of the pullback's rig and NF
    /// (`y = c(x)`, `Dc(x)`): what the servo computes for an exact camera.
    fn velocity_at<'py>(
        &self,
        py: Python<'py>,
        pullback: &PyPullback,
        x: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        on_pullback!(pullback, self.inner, |p, l| cbf_velocity_at(py, l, p, x))
    }
}

fn image_dynamics<F, C, const N: usize>(
    p: &Pullback<F, C, N>,
    q: VecN<N>,
    q_dot: VecN<N>,
    m: &PointMass<N>,
) -> PyResult<(VecN<N>, MatN<N>, ImageDynamics<N>)>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
{
    let (y, dc) = p.rig().image_and_jacobian(q).map_err(unseen)?;
    let hessians = p.rig().image_hessians(q).map_err(unseen)?;
    let model = ImageDynamics::new(dc, &hessians, m, q, q_dot).map_err(core_error)?;
    Ok((y, dc, model))
}

fn cbf_force_at<'py, F, C, const N: usize>(
    py: Python<'py>,
    law: &CbfForce<N>,
    p: &Pullback<F, C, N>,
    state: &PointState<'_, 'py>,
) -> PyResult<Bound<'py, PyDict>>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    Pullback<F, C, N>: SafeImage<N>,
{
    let (m, qd, q) = state.get::<N>()?;
    let (y, dc, model) = image_dynamics(p, q, qd, &m)?;
    let j = dc * m.feature_jacobian(q);
    let out = law
        .torque(y, j, qd, m.gravity(q), &model, &p.image_facets())
        .map_err(core_error)?;
    filtered(py, &out)
}

law_class! {
    /// The second-order CBF-QP: the classical PD force `τ_nom = −λ (Dc J)⁺ e −
    /// B q̇ + g(q)` filtered by the exponential CBF with a double pole at −γ on
    /// every facet, and the torque bounds:
    ///
    /// ```text
    /// ÿ = G τ + ÿ₀,  G = Dc J M⁻¹,  ÿ₀ = Dc J q̈(τ = 0) + κ,  κ_i = ẋᵀ ∇²c_i ẋ
    /// τ = argmin ‖τ − τ_nom‖²  s.t.  (Gᵀ w_j)ᵀ τ ≥ −w_jᵀ ÿ₀ − 2γ ḣ_j − γ² h_j  ∀j,   −τ_max ≤ τ ≤ τ_max
    /// ```
    ///
    /// It can be infeasible inside the safe set (momentum the bounded torque
    /// cannot stop), then `ValueError`. `CbfForce(nominal, damping, rate,
    /// torque_limit=None)`: `damping` B a number or a matrix.
    PyCbfForce = "CbfForce", CbfForce {
        /// γ [1/s].
        rate: f64,
    }
    /// 2 or 3.
    dim
}

#[pymethods]
impl PyCbfForce {
    #[new]
    #[pyo3(signature = (nominal, damping, rate, torque_limit=None))]
    fn new(
        nominal: &PyClassical,
        damping: &Bound<'_, PyAny>,
        rate: f64,
        torque_limit: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(Self::from_law(map_law!(nominal.inner, l => {
            let b = damping_matrix(damping)?;
            CbfForce::new(l, b, optional_vec("torque_limit", torque_limit)?, rate).map_err(core_error)?
        })))
    }

    /// The filtered torque for a point mass `mass` [kg] (gravity
    /// acceleration `gravity`) at `q` with rate `q_dot`, the facets those of
    /// the pullback's NF: a dict with `command`, `nominal`, `active`.
    #[pyo3(signature = (pullback, q, q_dot=None, mass=1.0, gravity=None))]
    fn torque<'py>(
        &self,
        py: Python<'py>,
        pullback: &PyPullback,
        q: &Bound<'py, PyAny>,
        q_dot: Option<&Bound<'py, PyAny>>,
        mass: f64,
        gravity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let state = PointState::new(("q", q), q_dot, mass, gravity);
        on_pullback!(pullback, self.inner, |p, l| cbf_force_at(py, l, p, &state))
    }
}

// ---------------------------------------------------------------- MPC

fn plan_dict<'py, const N: usize>(
    py: Python<'py>,
    plan: &fovservo::control::mpc::Plan<N>,
) -> PyResult<Bound<'py, PyDict>> {
    let rows = |v: &[VecN<N>]| -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = v.iter().flat_map(|r| r.iter().copied()).collect();
        Ok(PyArray1::from_vec(py, flat).reshape([v.len(), N])?.into_any())
    };
    use numpy::PyArrayMethods;
    let d = PyDict::new(py);
    d.set_item("command", arr1(py, &plan.command))?;
    d.set_item("commands", rows(&plan.commands)?)?;
    d.set_item("predicted", rows(&plan.predicted)?)?;
    Ok(d)
}

fn mpc_plan<'py, F, C, const N: usize>(
    py: Python<'py>,
    law: &Mpc<N>,
    p: &Pullback<F, C, N>,
    state: &PointState<'_, 'py>,
) -> PyResult<Bound<'py, PyDict>>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
    Pullback<F, C, N>: SafeImage<N>,
{
    let facets = p.image_facets();
    let plan = if law.order() == 1 {
        let (y, dc) = image_at(p, state.position()?)?;
        law.plan_velocity(y, dc, &facets)
    } else {
        let (m, qd, x) = state.get::<N>()?;
        let (y, _, model) = image_dynamics(p, x, qd, &m)?;
        law.plan_force(y, &model, m.gravity(x), &facets)
    }
    .map_err(core_error)?;
    plan_dict(py, &plan)
}

law_class! {
    /// The image-based MPC, the second modern baseline (the core's
    /// `control::mpc`, feature `mpc`, which this package enables: the simulator
    /// it is built with needs it): each frame a short-horizon convex QP over
    /// the commands, the image dynamics frozen at the current state, the FOV
    /// facets and the collar as linear constraints on the predicted images,
    /// solved by the clarabel interior-point solver:
    ///
    /// ```text
    /// first order     y_{k+1} = y_k + Δ Dc u_k,                 r_k = y* + (1 − λΔ)^k (y₀ − y*)
    /// second order    y_{k+1} = y_k + Δ ẏ_k + ½Δ² (G τ_k + ÿ₀),  r_k critically damped at ω
    /// QP              min Σ ‖y_k − r_k‖² + ε Σ s² ‖v_k − v̄‖²  s.t.  w_jᵀ y_k + c_j ≥ 0,  ‖u_k‖ ≤ v_max or |τ_k,i| ≤ τ_max,i
    /// ```
    ///
    /// It allocates and iterates (a baseline, not the real-time core); its
    /// guarantees are those of its frozen model over the horizon.
    /// `Mpc.velocity(goal_image, rate, horizon=10, step=1/30,
    /// speed_limit=None)`, `Mpc.force(goal_image, frequency, damping,
    /// horizon=10, step=1/30, torque_limit=None)`.
    PyMpc = "Mpc", Mpc {
        /// 1 (velocity) or 2 (torque).
        order: u8,
        /// The horizon H (steps).
        horizon: usize,
        /// The step Δ [s].
        step: f64,
    }
    /// 2 or 3.
    dim
}

#[pymethods]
impl PyMpc {
    /// The first-order MPC: reference rate λ [1/s] (λΔ < 1), horizon H
    /// steps of Δ [s], optional speed limit [m/s].
    #[staticmethod]
    #[pyo3(signature = (goal_image, rate, horizon=DEFAULT_HORIZON, step=DEFAULT_STEP, speed_limit=None))]
    fn velocity(
        goal_image: &Bound<'_, PyAny>,
        rate: f64,
        horizon: usize,
        step: f64,
        speed_limit: Option<f64>,
    ) -> PyResult<Self> {
        let inner = by_length!("goal_image", length("goal_image", goal_image)? =>
            Mpc::velocity(vecn("goal_image", goal_image)?, rate, horizon, step, speed_limit)
                .map_err(core_error)?
        );
        Ok(Self::from_law(inner))
    }

    /// The second-order MPC: reference frequency ω [rad/s], the damping B
    /// of the fallback `−B q̇ + g(q)` (a number or a matrix), horizon, step,
    /// per-axis torque limits.
    #[staticmethod]
    #[pyo3(signature = (goal_image, frequency, damping, horizon=DEFAULT_HORIZON, step=DEFAULT_STEP, torque_limit=None))]
    fn force(
        goal_image: &Bound<'_, PyAny>,
        frequency: f64,
        damping: &Bound<'_, PyAny>,
        horizon: usize,
        step: f64,
        torque_limit: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let inner = by_length!("goal_image", length("goal_image", goal_image)? => {
            let b = damping_matrix(damping)?;
            Mpc::force(
                vecn("goal_image", goal_image)?,
                frequency,
                horizon,
                step,
                optional_vec("torque_limit", torque_limit)?,
                b,
            )
            .map_err(core_error)?
        });
        Ok(Self::from_law(inner))
    }

    /// The plan at the world point `x` (first order) or the point mass's
    /// state `(x, q_dot)` of mass `mass` under `gravity` (second order), the
    /// facets those of the pullback's NF: a dict with `command` (apply it,
    /// receding horizon), `commands` (H, N) and `predicted` (H, N), the
    /// images on the frozen model. `ValueError` when infeasible or when
    /// the solver fails.
    #[pyo3(signature = (pullback, x, q_dot=None, mass=1.0, gravity=None))]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        pullback: &PyPullback,
        x: &Bound<'py, PyAny>,
        q_dot: Option<&Bound<'py, PyAny>>,
        mass: f64,
        gravity: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let state = PointState::new(("x", x), q_dot, mass, gravity);
        on_pullback!(pullback, self.inner, |p, l| mpc_plan(py, l, p, &state))
    }
}

// ---------------------------------------------------------------- servo laws

/// The law of the Python law object `$law` as the servo's `ServoLaw`, of
/// the dimension `$pick` (`two` or `three`) selects.
macro_rules! servo_law {
    ($law:expr, $pick:ident) => {{
        let law = $law;
        if let Ok(l) = law.cast::<PyFirstOrder>() {
            Ok(ServoLaw::NfFirst(*l.get().inner.$pick()?))
        } else if let Ok(l) = law.cast::<PySecondOrder>() {
            Ok(ServoLaw::NfSecond(*l.get().inner.$pick()?))
        } else if let Ok(l) = law.cast::<PyClassical>() {
            Ok(ServoLaw::ClassicalVelocity(*l.get().inner.$pick()?))
        } else if let Ok(l) = law.cast::<PyCbfVelocity>() {
            Ok(ServoLaw::CbfVelocity(*l.get().inner.$pick()?))
        } else if let Ok(l) = law.cast::<PyCbfForce>() {
            Ok(ServoLaw::CbfForce(*l.get().inner.$pick()?))
        } else if let Ok(l) = law.cast::<PyMpc>() {
            Ok(ServoLaw::Mpc(*l.get().inner.$pick()?))
        } else {
            Err(law_type_error())
        }
    }};
}

/// The law of a Python law object as the servo's `ServoLaw` (2-D).
pub(crate) fn servo_law2(law: &Bound<'_, PyAny>) -> PyResult<ServoLaw<2>> {
    servo_law!(law, two)
}

/// The law of a Python law object as the servo's `ServoLaw` (3-D).
pub(crate) fn servo_law3(law: &Bound<'_, PyAny>) -> PyResult<ServoLaw<3>> {
    servo_law!(law, three)
}

fn law_type_error() -> PyErr {
    PyValueError::new_err("law must be a FirstOrder, SecondOrder, Classical, CbfVelocity, CbfForce or Mpc")
}
