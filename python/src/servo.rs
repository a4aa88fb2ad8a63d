//! The measurement-first servo as a Python class.

use fovservo::servo::{
    Dropped, Joints, Normalised, PinholeIntrinsics, Pixel, PlanarCalibration, PlanarPixels,
    Servo as CoreServo, ServoCommand, ServoLaw, StereoCalibration, StereoPixels,
};
use fovservo::stereo::{PrismNf, StereoPullback, StereoRig, Vec3};
use fovservo::{
    BoxNf, CameraMap, ChainNf, FirstOrder, Form, Fov, Intrinsics, Mat2, Metric, NavigationFunction,
    PointMass, Pullback, Rig, Vec2, VecN,
};
use fovservo_sim::closed_loop::LoopServo;
use fovservo_sim::{AnyLoop, AnyScenario, Plant, StereoPlant};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::Scenario;

/// The servos a Python `Servo` can hold.
#[derive(Clone, Copy)]
enum Inner {
    /// A scenario's parallel rig with the chain NF (the simulator's servo).
    Chain(LoopServo<ChainNf<2>, Rig, Plant, 2>),
    /// A scenario's rig with the box NF (the simulator's servo).
    Box(LoopServo<BoxNf, Rig, Plant, 2>),
    /// A scenario's stereo pair (the simulator's servo).
    Stereo(LoopServo<PrismNf, StereoRig, StereoPlant, 3>),
    /// A planar rig with the chain NF, built from its parts.
    PlanarChain(CoreServo<ChainNf<2>, Rig, PlanarCalibration, PointMass<2>, 2>),
    /// A planar rig with the box NF, built from its parts.
    PlanarBox(CoreServo<BoxNf, Rig, PlanarCalibration, PointMass<2>, 2>),
    /// A stereo pair built from its parts.
    StereoDirect(CoreServo<PrismNf, StereoRig, StereoCalibration, PointMass<3>, 3>),
}

macro_rules! each {
    ($self:expr, $s:ident => $body:expr) => {
        match $self {
            Inner::Chain($s) => $body,
            Inner::Box($s) => $body,
            Inner::Stereo($s) => $body,
            Inner::PlanarChain($s) => $body,
            Inner::PlanarBox($s) => $body,
            Inner::StereoDirect($s) => $body,
        }
    };
}

/// The measurement-first servo: pixels from both cameras in, command out.
///
/// Each frame: `pixels → ŷ` (normalised with the intrinsics, `y = (u − c)/f`;
/// stereo rows fused and checked), `x̂ = c⁻¹(ŷ)` (triangulation), the
/// position now predicted from the commands issued since the frame was
/// taken (latency compensation: `x̂_now = x̂ + Σ ∫ ẋ ds` over
/// `[t_frame, t_now]`), then the law at `c(x̂_now)`, `Dc(x̂_now)`:
///
/// * NF first order (§4): `u = −g M(x) ∇φ(x)`, with `∇φ = Dcᵀ ∇φ̃` the
///   pullback of the image-space NF φ̃ (eq. 2.14); `M = (DcᵀDc)⁻¹` with the
///   image metric, `M = I` with the identity;
/// * NF second order (§4, the Lagrangian plant):
///   `τ = −α J_fkᵀ ∇φ − B q̇ + g(q)`, with its energy certificate (§4,
///   footnote 1);
/// * classical IBVS: `u = −λ J⁺ (y − y*)` (eq. 1.1), and as a force;
/// * CBF-QP: the classical law filtered so that every facet of the safe
///   image set stays forward invariant; MPC: a short-horizon QP each frame;
///
/// and, when on, the sampled-data shield scales the command by σ* ∈ [0, 1].
/// Build one with `Servo.from_scenario(scenario)` (the exact servo the
/// simulator's closed loop calls), `Servo.planar(...)` or
/// `Servo.stereo(...)` (a first-order NF servo from pixel intrinsics), or
/// `Servo(pullback, law, intrinsics)` from the core classes. Camera 1
/// gives `y1` (the right camera of a parallel or stereo rig, at +δ/2),
/// camera 2 gives `y2` (the left one).
///
/// `Servo(pullback, law, intrinsics, mass=1.0, gravity=None,
/// row_tolerance_px=2.0, latency_compensation=True)`: a `Pullback` (rig and
/// NF; the goal is the NF's), a law (`FirstOrder`, `SecondOrder`,
/// `Classical` as the velocity law of eq. 1.1, `CbfVelocity`, `CbfForce`
/// or `Mpc`), the pixel intrinsics — planar `(focal, principal, width)`
/// [px] for both cameras or a pair of such triples (camera 1, camera 2);
/// stereo `(focal, width, height)` or `(focal, width, height, cx, cy)` —
/// and the controller's model of the robot, a point mass `mass` [kg] under
/// the gravity acceleration `gravity` [m/s²]; no shield. A `FirstOrder`
/// law with `metric="straight"` must have the pullback's goal image as its
/// `goal_image` (else `ValueError`).
#[pyclass(module = "fovservo._fovservo")]
pub struct Servo {
    inner: Inner,
}

fn vec<const N: usize>(name: &str, v: Option<Vec<f64>>) -> PyResult<VecN<N>> {
    match v {
        None => Ok(VecN::<N>::zeros()),
        Some(v) if v.len() == N => Ok(VecN::<N>::from_column_slice(&v)),
        Some(v) => Err(PyValueError::new_err(format!(
            "{name} must have {N} numbers, got {}",
            v.len()
        ))),
    }
}

fn joints<const N: usize>(q: Option<Vec<f64>>, q_dot: Option<Vec<f64>>) -> PyResult<Joints<N>> {
    Ok(Joints {
        q: vec::<N>("q", q)?,
        q_dot: vec::<N>("q_dot", q_dot)?,
    })
}

fn arr<'py, const N: usize>(py: Python<'py>, v: &VecN<N>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

use crate::model::core_error;

/// Both cameras' intrinsics of a rectified pair (alike; principal point at
/// the centre unless given).
fn stereo_calibration(
    focal: f64,
    width: f64,
    height: f64,
    principal: Option<(f64, f64)>,
    row_tolerance_px: Option<f64>,
) -> PyResult<StereoCalibration> {
    let (cx, cy) = principal.unwrap_or((width / 2.0, height / 2.0));
    let camera = PinholeIntrinsics {
        columns: Intrinsics::new(focal, cx, width).map_err(core_error)?,
        rows: Intrinsics::new(focal, cy, height).map_err(core_error)?,
    };
    StereoCalibration::new(camera, camera, row_tolerance_px).map_err(core_error)
}

/// The first-order NF law of `Servo.stereo` and `Servo.planar`.
/// `metric = "straight"` runs the image straight to `goal_image`.
fn first_order<const N: usize>(
    gain: f64,
    metric: &str,
    speed_limit: Option<f64>,
    barrier: bool,
    goal_image: VecN<N>,
) -> PyResult<FirstOrder<N>> {
    let metric = crate::model::choose(
        "metric",
        metric,
        &[
            ("image", Metric::Image),
            ("identity", Metric::Identity),
            ("straight", Metric::Straight { goal_image }),
        ],
    )?;
    Ok(FirstOrder::new(gain, metric, speed_limit)
        .map_err(core_error)?
        .with_barrier(barrier))
}

/// How far apart, relative to `max(1, |y*_i|)` in each coordinate, a
/// first-order law's `goal_image` and the pullback's goal image may lie for
/// `Servo(pullback, law, …)` to take them as the same point: rounding
/// only (normalised image coordinates, where a pixel is `1/f`: 2e-3 at
/// f = 500 px).
const STRAIGHT_GOAL_TOLERANCE: f64 = 1e-12;

/// Refuses a first-order law with `metric="straight"` whose `goal_image`
/// is not the pullback's goal image `y*` (the NF's goal): that law would
/// steer the image straight to another point, so the point stays in view
/// but may stop away from the goal. Equal within
/// [`STRAIGHT_GOAL_TOLERANCE`] relative to `max(1, |y*_i|)` per coordinate.
fn straight_goal_is_the_nfs<F, C, const N: usize>(law: &ServoLaw<N>, p: &Pullback<F, C, N>) -> PyResult<()>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
{
    let ServoLaw::NfFirst(l) = law else {
        return Ok(());
    };
    let Metric::Straight { goal_image } = l.metric() else {
        return Ok(());
    };
    let goal = p.image_nf().goal();
    let same = goal_image
        .iter()
        .zip(goal.iter())
        .all(|(a, b)| (a - b).abs() <= STRAIGHT_GOAL_TOLERANCE * b.abs().max(1.0));
    if same {
        return Ok(());
    }
    Err(PyValueError::new_err(format!(
        "law.goal_image ({:?}) is not the pullback's goal image ({:?}): build the law with \
         goal_image=pullback.goal_image or use metric=\"image\"",
        goal_image.as_slice(),
        goal.as_slice()
    )))
}

/// The dict of a frame's outcome.
fn outcome<'py, const N: usize>(
    py: Python<'py>,
    r: Result<ServoCommand<N>, Dropped<N>>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    match r {
        Ok(out) => {
            let g = out.diagnostics;
            d.set_item("command", arr(py, &out.command))?;
            d.set_item("dropped", py.None())?;
            let diag = PyDict::new(py);
            diag.set_item("image", arr(py, &g.image))?;
            diag.set_item("measured_point", arr(py, &g.measured_point))?;
            diag.set_item("predicted_point", arr(py, &g.predicted_point))?;
            diag.set_item("phi", g.phi)?;
            diag.set_item("fov_margin", g.fov_margin)?;
            diag.set_item("certificate_room", g.certificate_room)?;
            diag.set_item("shield_factor", g.shield_factor)?;
            diag.set_item("row_disagreement_px", g.row_disagreement_px)?;
            d.set_item("diagnostics", diag)?;
        }
        Err(dropped) => {
            d.set_item("command", arr(py, &dropped.fallback))?;
            d.set_item("dropped", dropped.reason.to_string())?;
            d.set_item("diagnostics", py.None())?;
        }
    }
    Ok(d)
}

fn planar_pixels(pixels: Vec<f64>) -> PyResult<PlanarPixels> {
    match pixels[..] {
        [camera1, camera2] => Ok(PlanarPixels { camera1, camera2 }),
        _ => Err(PyValueError::new_err(format!(
            "a planar frame is 2 pixel coordinates [camera1, camera2], got {}",
            pixels.len()
        ))),
    }
}

/// A frame's pixels of the kind a servo takes, from the Python object.
trait Pixels: Sized {
    fn from_py(pixels: &Bound<'_, PyAny>) -> PyResult<Self>;
}

impl Pixels for PlanarPixels {
    fn from_py(pixels: &Bound<'_, PyAny>) -> PyResult<Self> {
        planar_pixels(pixels.extract()?)
    }
}

impl Pixels for StereoPixels {
    fn from_py(pixels: &Bound<'_, PyAny>) -> PyResult<Self> {
        stereo_pixels(pixels)
    }
}

fn stereo_pixels(pixels: &Bound<'_, PyAny>) -> PyResult<StereoPixels> {
    let bad = || {
        PyValueError::new_err(
            "a stereo frame is [[u_left, v_left], [u_right, v_right]] (left = camera 2 at −δ/2) or a dict {\"left\": (u, v), \"right\": (u, v)}",
        )
    };
    let (left, right): ([f64; 2], [f64; 2]) = if let Ok(d) = pixels.cast::<PyDict>() {
        let get = |k: &str| -> PyResult<[f64; 2]> {
            d.get_item(k)?
                .ok_or_else(bad)?
                .extract::<Vec<f64>>()?
                .try_into()
                .map_err(|_| bad())
        };
        (get("left")?, get("right")?)
    } else {
        let rows: Vec<Vec<f64>> = pixels
            .call_method0("tolist")
            .unwrap_or_else(|_| pixels.clone())
            .extract()
            .map_err(|_| bad())?;
        match &rows[..] {
            [l, r] if l.len() == 2 && r.len() == 2 => ([l[0], l[1]], [r[0], r[1]]),
            _ => return Err(bad()),
        }
    };
    Ok(StereoPixels {
        left: Pixel {
            u: left[0],
            v: left[1],
        },
        right: Pixel {
            u: right[0],
            v: right[1],
        },
    })
}

#[pymethods]
impl Servo {
    /// The servo the simulator's closed loop runs for `scenario`: the
    /// controller's calibrated pullback and pixel calibration, the law, the
    /// plant as the controller's model of the robot, the shield (latency
    /// compensation on where the shield runs, as in the simulator).
    ///
    /// Raises `ValueError` for a scenario without a rig or with invalid
    /// simulation tables.
    #[staticmethod]
    fn from_scenario(scenario: &Scenario) -> PyResult<Self> {
        let inner = match &scenario.inner {
            AnyScenario::Planar(s) => {
                if s.model.goal_image().is_none() {
                    return Err(PyValueError::new_err(
                        "this scenario has no [rig]: a servo needs a camera map",
                    ));
                }
                let sim = s.simulation().map_err(core_error)?;
                match sim.closed_loop() {
                    AnyLoop::Chain(l) => Inner::Chain(l.servo()),
                    AnyLoop::Box(l) => Inner::Box(l.servo()),
                }
            }
            AnyScenario::Stereo(s) => {
                let sim = s.simulation().map_err(core_error)?;
                Inner::Stereo(sim.closed_loop().servo())
            }
        };
        Ok(Self { inner })
    }

    /// A servo for a rectified stereo pair of identical pinhole cameras
    /// (`focal` [px], image `width` × `height` [px], principal point at the
    /// centre unless given), `baseline` δ [m], the goal image
    /// `goal = (y1, y2, y3)` (normalised: `y1`, `y2` the right and left
    /// columns, `y3` the fused row) of the prism NF with `collar`, exponent
    /// `k` and `form` (`"paper"`: `g_i = d_i² − ρ_i²`, k ≥ 5; `"affine"`:
    /// `g_i = d_i − ρ_i`, k ≥ 2.5), and the first-order NF law
    /// `u = −g (DcᵀDc)⁻¹ ∇φ` (`metric="image"`), `u = −g ∇φ`
    /// (`metric="identity"`) or `u = −g Dc⁻¹ (y − goal)` (`metric="straight"`:
    /// the image straight to the goal, φ the certificate), with an optional speed limit [m/s] and the
    /// barrier rescaling `1/(1 − φ)`. Rows may disagree by
    /// `row_tolerance_px`.
    #[staticmethod]
    #[pyo3(signature = (focal, width, height, baseline, goal, gain=1.0, metric="image", speed_limit=None,
                        collar=0.05, k=6.0, row_tolerance_px=Some(2.0), principal=None, form="paper",
                        barrier=false))]
    #[allow(clippy::too_many_arguments)]
    fn stereo(
        focal: f64,
        width: f64,
        height: f64,
        baseline: f64,
        goal: Vec<f64>,
        gain: f64,
        metric: &str,
        speed_limit: Option<f64>,
        collar: f64,
        k: f64,
        row_tolerance_px: Option<f64>,
        principal: Option<(f64, f64)>,
        form: &str,
        barrier: bool,
    ) -> PyResult<Self> {
        let calibration = stereo_calibration(focal, width, height, principal, row_tolerance_px)?;
        let (columns, rows) = calibration.limits();
        let rig = StereoRig::new(baseline, columns, rows).map_err(core_error)?;
        let goal: Vec3 = vec::<3>("goal", Some(goal))?;
        let nf = PrismNf::with_form(columns, rows, collar, k, goal, crate::model::form_of(form)?)
            .map_err(core_error)?;
        let law = ServoLaw::NfFirst(first_order(gain, metric, speed_limit, barrier, goal)?);
        let phi = StereoPullback::new(rig, nf).map_err(core_error)?;
        let mechanism = PointMass::new(1.0, Vec3::zeros()).map_err(core_error)?;
        Ok(Self {
            inner: Inner::StereoDirect(CoreServo::new(phi, calibration, law, mechanism)),
        })
    }

    /// A servo for a planar rig of two identical cameras (`focal` [px],
    /// image `width` [px], principal point at the centre unless given; the
    /// FOV `y ∈ [−c/f, (w − c)/f]` follows from them), `rig` `"parallel"`
    /// (Case 1, eq. 2.11–2.12) or `"orthogonal"` (Case 2, eq. 2.18) with
    /// `baseline` δ [m], the goal image `goal = (y1, y2)`, the NF `nf`:
    /// `"chain"` (Prop. 2.1, eq. 2.17, collars `[0, collar, 0]`; `form`
    /// `"paper"` needs k > 3.5, default 4; `"affine"` k ≥ 1.5, default 1.5)
    /// or `"box"` (eq. 2.21, K = I; `"affine"` needs k ≥ 2, default 2), and
    /// the first-order NF law `u = −g M ∇φ` (`metric` `"image"`:
    /// `M = (DcᵀDc)⁻¹`, `"identity"`: `M = I`, `"straight"`: the image
    /// straight to the goal), with an optional speed limit
    /// [m/s] and the barrier rescaling. Camera 1 (`pixels[0]`) gives `y1`.
    #[staticmethod]
    #[pyo3(signature = (focal, width, baseline, goal, rig="parallel", nf="chain", form="paper", collar=0.1,
                        k=None, gain=1.0, metric="image", speed_limit=None, barrier=false, principal=None))]
    #[allow(clippy::too_many_arguments)]
    fn planar(
        focal: f64,
        width: f64,
        baseline: f64,
        goal: Vec<f64>,
        rig: &str,
        nf: &str,
        form: &str,
        collar: f64,
        k: Option<f64>,
        gain: f64,
        metric: &str,
        speed_limit: Option<f64>,
        barrier: bool,
        principal: Option<f64>,
    ) -> PyResult<Self> {
        let camera = Intrinsics::new(focal, principal.unwrap_or(width / 2.0), width).map_err(core_error)?;
        let calibration = PlanarCalibration {
            camera1: camera,
            camera2: camera,
        };
        let fov = Fov::from_intrinsics(&camera);
        let rig = match rig {
            "parallel" => Rig::parallel(baseline, fov),
            "orthogonal" => Rig::orthogonal(baseline, fov),
            other => {
                return Err(PyValueError::new_err(format!(
                    "rig {other:?}: expected \"parallel\" or \"orthogonal\" (for Rig.general build Servo(pullback, law, intrinsics))"
                )))
            }
        }
        .map_err(core_error)?;
        let goal: Vec2 = vec::<2>("goal", Some(goal))?;
        let form = crate::model::form_of(form)?;
        let law = ServoLaw::NfFirst(first_order(gain, metric, speed_limit, barrier, goal)?);
        let mechanism = PointMass::new(1.0, Vec2::zeros()).map_err(core_error)?;
        let inner = match nf {
            "chain" => {
                let k = k.unwrap_or(if form == Form::Affine { 1.5 } else { 4.0 });
                let nf = ChainNf::<2>::with_form(fov.min(), fov.max(), &[0.0, collar, 0.0], k, goal, form)
                    .map_err(core_error)?;
                let phi = Pullback::new(rig, nf).map_err(core_error)?;
                Inner::PlanarChain(CoreServo::new(phi, calibration, law, mechanism))
            }
            "box" => {
                let (lo, hi) = ([fov.min(); 2], [fov.max(); 2]);
                let nf = match form {
                    Form::Paper if k.is_some() => return Err(PyValueError::new_err(
                        "k: the paper's box NF (eq. 2.21) has no exponent; give form=\"affine\" to use one",
                    )),
                    Form::Paper => BoxNf::new(lo, hi, Mat2::identity(), goal),
                    Form::Affine => BoxNf::affine(lo, hi, Mat2::identity(), k.unwrap_or(2.0), goal),
                }
                .map_err(core_error)?;
                let phi = Pullback::new(rig, nf).map_err(core_error)?;
                Inner::PlanarBox(CoreServo::new(phi, calibration, law, mechanism))
            }
            other => {
                return Err(PyValueError::new_err(format!(
                    "nf {other:?}: expected \"chain\" or \"box\""
                )))
            }
        };
        Ok(Self { inner })
    }

    /// A servo from the core classes: a `Pullback` (rig and NF; the goal is
    /// the NF's), a law (`FirstOrder`, `SecondOrder`, `Classical` as the
    /// velocity law of eq. 1.1, `CbfVelocity`, `CbfForce` or `Mpc`), the
    /// pixel intrinsics and the controller's model of the robot, a point
    /// mass `mass` [kg] under the gravity acceleration `gravity` [m/s²].
    ///
    /// Planar: `intrinsics = (focal, principal, width)` [px] for both
    /// cameras, or a pair of such triples (camera 1, camera 2). Stereo:
    /// `intrinsics = (focal, width, height)` (principal point at the
    /// centre) or `(focal, width, height, cx, cy)`, both cameras alike, and
    /// `row_tolerance_px`. Latency compensation is on unless
    /// `latency_compensation=False`; no shield.
    ///
    /// A `FirstOrder` law with `metric="straight"` steers the image straight
    /// to its own `goal_image`: unless that is the pullback's goal image
    /// (equal in each coordinate within 1e-12 × max(1, |y*_i|), a relative
    /// tolerance for rounding only), the point would stay in view but could
    /// stop away from the goal, so that raises `ValueError` (build the law
    /// with `goal_image=pullback.goal_image`, or use `metric="image"`).
    #[new]
    #[pyo3(signature = (pullback, law, intrinsics, mass=1.0, gravity=None, row_tolerance_px=Some(2.0),
                        latency_compensation=true))]
    fn new(
        pullback: &crate::model::PyPullback,
        law: &Bound<'_, PyAny>,
        intrinsics: &Bound<'_, PyAny>,
        mass: f64,
        gravity: Option<Vec<f64>>,
        row_tolerance_px: Option<f64>,
        latency_compensation: bool,
    ) -> PyResult<Self> {
        use crate::model::AnyPullback;
        let planar = || -> PyResult<PlanarCalibration> {
            let one = |t: (f64, f64, f64)| Intrinsics::new(t.0, t.1, t.2).map_err(core_error);
            if let Ok(t) = intrinsics.extract::<(f64, f64, f64)>() {
                let k = one(t)?;
                return Ok(PlanarCalibration {
                    camera1: k,
                    camera2: k,
                });
            }
            let pair: ((f64, f64, f64), (f64, f64, f64)) = intrinsics.extract().map_err(|_| {
                PyValueError::new_err(
                    "intrinsics of a planar rig: (focal, principal, width) [px], or a pair of them (camera 1, camera 2)",
                )
            })?;
            Ok(PlanarCalibration {
                camera1: one(pair.0)?,
                camera2: one(pair.1)?,
            })
        };
        // The servo of the pullback `$p` (its dimension inferred from it).
        macro_rules! servo {
            ($p:expr, $calibration:expr, $law:expr) => {{
                let (calibration, law) = ($calibration, $law);
                straight_goal_is_the_nfs(&law, $p)?;
                let model = PointMass::new(mass, vec("gravity", gravity)?).map_err(core_error)?;
                CoreServo::new(*$p, calibration, law, model).with_latency_compensation(latency_compensation)
            }};
        }
        let inner = match &pullback.inner {
            AnyPullback::Chain(p) => Inner::PlanarChain(servo!(p, planar()?, crate::laws::servo_law2(law)?)),
            AnyPullback::Box(p) => Inner::PlanarBox(servo!(p, planar()?, crate::laws::servo_law2(law)?)),
            AnyPullback::Prism(p) => {
                let v: Vec<f64> = intrinsics.extract().map_err(|_| {
                    PyValueError::new_err(
                        "intrinsics of a stereo pair: (focal, width, height) or (focal, width, height, cx, cy) [px]",
                    )
                })?;
                let (focal, width, height, principal) = match v[..] {
                    [f, w, h] => (f, w, h, None),
                    [f, w, h, cx, cy] => (f, w, h, Some((cx, cy))),
                    _ => {
                        return Err(PyValueError::new_err(format!(
                            "intrinsics of a stereo pair: (focal, width, height) or (focal, width, height, cx, cy) [px], got {} numbers",
                            v.len()
                        )))
                    }
                };
                let calibration = stereo_calibration(focal, width, height, principal, row_tolerance_px)?;
                Inner::StereoDirect(servo!(p, calibration, crate::laws::servo_law3(law)?))
            }
        };
        Ok(Self { inner })
    }

    /// The dimension N: 2 (planar rig) or 3 (stereo pair).
    #[getter]
    fn dim(&self) -> usize {
        match self.inner {
            Inner::Chain(_) | Inner::Box(_) | Inner::PlanarChain(_) | Inner::PlanarBox(_) => 2,
            Inner::Stereo(_) | Inner::StereoDirect(_) => 3,
        }
    }

    /// The law's name: `nf-first-order`, `nf-second-order`,
    /// `classical-velocity`, `classical-pd`, `classical-ct`, `cbf-qp`, `mpc`.
    #[getter]
    fn law(&self) -> &'static str {
        each!(&self.inner, s => s.law().name())
    }

    /// The law's order: 1 (a velocity command) or 2 (a torque or force).
    #[getter]
    fn order(&self) -> u8 {
        each!(&self.inner, s => s.law().order())
    }

    /// The goal image y* (normalised).
    #[getter]
    fn goal_image<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        each!(&self.inner, s => arr(py, &s.pullback().image_nf().goal()))
    }

    /// The per-frame call: the frame's `pixels`, taken at `t_frame` [s] and
    /// used now at `t_now` [s], and the robot's own state now (`q`, `q_dot`;
    /// zeros if omitted — a first-order law on a kinematic point reads
    /// neither). Planar: `pixels = [u_camera1, u_camera2]`; stereo:
    /// `[[u_left, v_left], [u_right, v_right]]` or
    /// `{"left": (u, v), "right": (u, v)}`.
    ///
    /// Returns a dict: `command` (numpy array: a velocity [m/s] for a
    /// first-order law, a torque or force for a second-order one — hold it
    /// until the next frame), `dropped` (None, or why the frame could not be
    /// used: then `command` is the safe fallback, zero velocity or `−B q̇ +
    /// g(q)`), and `diagnostics` (None when dropped): `image` ŷ,
    /// `measured_point` x̂ = c⁻¹(ŷ), `predicted_point` (latency
    /// compensated), `phi`, `fov_margin`, `certificate_room` (α ψ(1) − E),
    /// `shield_factor` σ*, `row_disagreement_px`. The servo remembers the
    /// command it issued.
    #[pyo3(signature = (pixels, t_frame, t_now, q=None, q_dot=None))]
    fn command<'py>(
        &mut self,
        py: Python<'py>,
        pixels: &Bound<'py, PyAny>,
        t_frame: f64,
        t_now: f64,
        q: Option<Vec<f64>>,
        q_dot: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        each!(&mut self.inner, s => {
            let f = Pixels::from_py(pixels)?;
            outcome(py, s.frame(&f, t_frame, t_now, joints(q, q_dot)?))
        })
    }

    /// As `command`, from an already normalised image `y` (N numbers).
    #[pyo3(signature = (y, t_frame, t_now, q=None, q_dot=None))]
    fn command_normalised<'py>(
        &mut self,
        py: Python<'py>,
        y: Vec<f64>,
        t_frame: f64,
        t_now: f64,
        q: Option<Vec<f64>>,
        q_dot: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        macro_rules! go {
            ($s:expr, $n:literal) => {{
                let m = Normalised {
                    image: vec::<$n>("y", Some(y))?,
                    row_disagreement_px: None,
                };
                outcome(
                    py,
                    $s.frame_normalised(m, t_frame, t_now, joints(q, q_dot)?),
                )
            }};
        }
        match &mut self.inner {
            Inner::Chain(s) => go!(s, 2),
            Inner::Box(s) => go!(s, 2),
            Inner::PlanarChain(s) => go!(s, 2),
            Inner::PlanarBox(s) => go!(s, 2),
            Inner::Stereo(s) => go!(s, 3),
            Inner::StereoDirect(s) => go!(s, 3),
        }
    }

    /// A frame without a measurement (feature not found, frame lost):
    /// issues and remembers the fallback; returns it with the reason.
    #[pyo3(signature = (t_now, q=None, q_dot=None))]
    fn unusable<'py>(
        &mut self,
        py: Python<'py>,
        t_now: f64,
        q: Option<Vec<f64>>,
        q_dot: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        each!(&mut self.inner, s => outcome(py, Err(s.unusable(t_now, joints(q, q_dot)?))))
    }

    /// The law at a normalised image `y` with no history, latency or
    /// shield: what a continuous, exact camera gives (the simulator's
    /// continuous-camera command). Raises `ValueError` where `y` does not
    /// triangulate or lies outside the NF's domain.
    #[pyo3(signature = (y, q=None, q_dot=None))]
    fn command_at_image<'py>(
        &self,
        py: Python<'py>,
        y: Vec<f64>,
        q: Option<Vec<f64>>,
        q_dot: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        each!(&self.inner, s => {
            let u = s.command_at_image(vec("y", Some(y))?, joints(q, q_dot)?);
            Ok(arr(py, &u.map_err(core_error)?))
        })
    }

    /// The fallback command: zero velocity (first order), `−B q̇ + g(q)`
    /// (second order).
    #[pyo3(signature = (q=None, q_dot=None))]
    fn fallback<'py>(
        &self,
        py: Python<'py>,
        q: Option<Vec<f64>>,
        q_dot: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        each!(&self.inner, s => Ok(arr(py, &s.fallback(joints(q, q_dot)?))))
    }

    /// Forgets every issued command (a new run).
    fn reset(&mut self) {
        each!(&mut self.inner, s => s.reset())
    }

    fn __repr__(&self) -> String {
        format!("Servo(dim={}, law={:?})", self.dim(), self.law())
    }
}
