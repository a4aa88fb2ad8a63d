//! The Panda's joint-space servo as a Python class (`fovservo.PandaServo`).

use fovservo::servo::{Pixel, StereoPixels};
use fovservo::{Mechanism, NavigationFunction};
use fovservo_sim::arm::law::JointLaw;
use fovservo_sim::arm::panda::Q7;
use fovservo_sim::arm::preset::{PandaPreset, PandaSpace};
use fovservo_sim::arm::servo::sigma_min;
use fovservo_sim::arm::sim::{hold_torque, run_with, Camera, PredictiveShield};
use fovservo_sim::sweep::{Layout, Space, StartSpec, Starts};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The servo of a Panda preset (`panda-stereo` or `panda-stereo-sampled`)
/// in joint space: both cameras' pixels of the marker and the joint state
/// in, torques and diagnostics out.
///
/// `PandaServo(preset="panda-stereo-sampled", law="nf")`; `law` is `"nf"`
/// (the second-order NF law with posture and joint-limit terms),
/// `"classical"` (joint-space IBVS through `(Dc J)⁺`, tuned to the NF's
/// slowest local frequency at the goal) or `"cbf-qp"` (that law through
/// the core's CBF-QP), as `fovservo compare` runs them. With the sampled
/// preset the NF law's command goes through the predictive shield (the
/// command is held for one frame, `hold` seconds) and the damping is the
/// hold-consistent one; the other laws get no shield.
///
/// Each frame, `command(pixels, q, q_dot, q_frame=None)` takes the frame's
/// pixels `[[u_left, v_left], [u_right, v_right]]` (left = camera 2, at
/// −δ/2; `None` when the marker was not found), the joint state now, and
/// the joint angles when the frame was taken (latency compensation by the
/// arm's own kinematics; default: now).
#[pyclass(module = "fovservo._fovservo")]
pub struct PandaServo {
    preset: PandaPreset,
    law: Box<dyn JointLaw>,
}

fn q7(name: &str, v: Vec<f64>) -> PyResult<Q7> {
    if v.len() != 7 {
        return Err(PyValueError::new_err(format!(
            "{name} must have 7 numbers (one a joint), got {}",
            v.len()
        )));
    }
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}[{i}] = {x} is not a finite number"
        )));
    }
    Ok(Q7::from_column_slice(&v))
}

fn frame(pixels: Option<Vec<Vec<f64>>>) -> PyResult<Option<StereoPixels>> {
    let Some(rows) = pixels else {
        return Ok(None);
    };
    match &rows[..] {
        [l, r] if l.len() == 2 && r.len() == 2 && l.iter().chain(r).all(|v| v.is_finite()) => {
            Ok(Some(StereoPixels {
                left: Pixel { u: l[0], v: l[1] },
                right: Pixel { u: r[0], v: r[1] },
            }))
        }
        _ => Err(PyValueError::new_err(
            "pixels must be [[u_left, v_left], [u_right, v_right]] of finite numbers (left = camera 2 at −δ/2), or None",
        )),
    }
}

fn arr<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

/// A joint state `(q, q_dot)` as two numpy arrays.
type JointArrays<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

fn pixel_list(p: &StereoPixels) -> Vec<Vec<f64>> {
    vec![vec![p.left.u, p.left.v], vec![p.right.u, p.right.v]]
}

impl PandaServo {
    fn shield(&self) -> Option<PredictiveShield> {
        match self.preset.settings.camera {
            Camera::Sampled { shield, .. } if self.law.shielded() => Some(shield),
            _ => None,
        }
    }
}

#[pymethods]
impl PandaServo {
    #[new]
    #[pyo3(signature = (preset = "panda-stereo-sampled", law = "nf"))]
    fn new(preset: &str, law: &str) -> PyResult<Self> {
        let p = PandaPreset::get(preset, 1)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "preset {preset:?}: the Panda presets are panda-stereo and panda-stereo-sampled"
                ))
            })?
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let index = crate::model::choose("law", law, &[("nf", 0), ("classical", 1), ("cbf-qp", 2)])?;
        let law = p
            .contenders()
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .into_iter()
            .nth(index)
            .ok_or_else(|| PyValueError::new_err("no such law"))?;
        Ok(Self { preset: p, law })
    }

    /// The preset's name.
    #[getter]
    fn preset(&self) -> &'static str {
        self.preset.name
    }

    /// The law's name in reports (`nf-second-order`, `classical-pd`, `cbf-qp`).
    #[getter]
    fn law(&self) -> &'static str {
        self.law.name()
    }

    /// How the law is tuned.
    #[getter]
    fn tuning(&self) -> String {
        self.law.tuning(&self.preset.servo)
    }

    /// The camera's frame period [s] for the sampled preset, else `None`.
    #[getter]
    fn hold(&self) -> Option<f64> {
        match self.preset.settings.camera {
            Camera::Sampled { rate, .. } => Some(1.0 / rate),
            Camera::Continuous => None,
        }
    }

    /// The rest posture q* (the goal's inverse kinematics nearest "ready").
    #[getter]
    fn rest<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        arr(py, self.preset.servo.rest.as_slice())
    }

    /// The floor on σ_min of the feature Jacobian [m/rad].
    #[getter]
    fn rank_floor(&self) -> f64 {
        self.preset.servo.rank.floor
    }

    /// The goal's pixels `[[u_left, v_left], [u_right, v_right]]`.
    #[getter]
    fn goal_pixels(&self) -> Vec<Vec<f64>> {
        let s = &self.preset.servo;
        pixel_list(&s.pixels_of_image(s.pullback.image_nf().goal()))
    }

    /// The marker's world position [m] at joint angles `q`.
    fn marker<'py>(&self, py: Python<'py>, q: Vec<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = q7("q", q)?;
        Ok(arr(py, self.preset.servo.panda.feature_point(q).as_slice()))
    }

    /// The exact pixels of the marker at `q` (a perfect camera), or `None`
    /// behind the pair.
    fn pixels(&self, q: Vec<f64>) -> PyResult<Option<Vec<Vec<f64>>>> {
        let s = &self.preset.servo;
        let q = q7("q", q)?;
        Ok(s.pixels(s.panda.feature_point(q)).ok().map(|p| pixel_list(&p)))
    }

    /// `n` starts at rest (joint angles), the ones `fovservo compare NAME
    /// --starts random:n --seed SEED --space SPACE` runs (`space`: "task"
    /// or "image").
    #[pyo3(signature = (n, seed = 1, space = "task"))]
    fn starts<'py>(
        &self,
        py: Python<'py>,
        n: usize,
        seed: u64,
        space: &str,
    ) -> PyResult<Vec<Bound<'py, PyArray1<f64>>>> {
        let space = crate::model::choose("space", space, &[("task", Space::Task), ("image", Space::Image)])?;
        let servo = &self.preset.servo;
        let sweep_space = PandaSpace(servo);
        let starts = Starts::new(
            &sweep_space,
            StartSpec {
                layout: Layout::Random(n),
                space,
                seed,
                max_speed: 0.0,
            },
        );
        (0..starts.count())
            .filter_map(|i| starts.start(i))
            .map(|s| {
                fovservo_sim::arm::preset::start_configuration(servo, s.point)
                    .map(|q| arr(py, q.as_slice()))
                    .map_err(|e| PyValueError::new_err(e.to_string()))
            })
            .collect()
    }

    /// The torque for one frame, and what the servo saw and did: a dict
    /// with `torque` (7 numbers [N m]), `used_frame` (the pixels gave a
    /// command), `sigma` (the shield's factor on the law's part, 1 without
    /// a shield, 0 for a stop), `stop` (the stop's time T [s] when the
    /// shield braked, else `None`), `shielded` (the command kept the
    /// shield's check), `failed_solve` (the CBF-QP's solve failed: the
    /// fallback `−B q̇ + g(q)` was taken), `phi` (φ at the measured image,
    /// `None` outside the NF's domain or without a frame), `fov_margin_px`
    /// (the frame's least distance to an image border), `sigma_min`
    /// (σ_min of the feature Jacobian at q [m/rad]) and `below_rank_floor`.
    #[pyo3(signature = (pixels, q, q_dot, q_frame = None))]
    fn command<'py>(
        &self,
        py: Python<'py>,
        pixels: Option<Vec<Vec<f64>>>,
        q: Vec<f64>,
        q_dot: Vec<f64>,
        q_frame: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.preset.servo;
        let p = frame(pixels)?;
        let (q, qd) = (q7("q", q)?, q7("q_dot", q_dot)?);
        let qf = match q_frame {
            Some(v) => q7("q_frame", v)?,
            None => q,
        };
        for i in 0..7 {
            if !(q[i] > s.limits.lower[i] && q[i] < s.limits.upper[i]) {
                return Err(PyValueError::new_err(format!(
                    "q[{i}] = {} rad is outside joint {}'s limits ({}, {}) rad",
                    q[i],
                    i + 1,
                    s.limits.lower[i],
                    s.limits.upper[i]
                )));
            }
        }
        let shield = self.shield();
        let (c, failed) =
            s.sampled_command_with(self.law.as_ref(), p.as_ref(), &qf, &q, &qd, shield.as_ref());
        let phi = p
            .as_ref()
            .and_then(|p| s.normalise(p).ok())
            .and_then(|y| s.pullback.image_nf().value(&y).ok());
        let sigma = sigma_min(&s.panda.feature_jacobian(q));
        let d = PyDict::new(py);
        d.set_item("torque", arr(py, c.torque.as_slice()))?;
        d.set_item("used_frame", c.used_frame)?;
        d.set_item("sigma", c.sigma)?;
        d.set_item("stop", c.stop)?;
        d.set_item("shielded", c.shielded)?;
        d.set_item("failed_solve", failed)?;
        d.set_item("phi", phi)?;
        d.set_item("fov_margin_px", p.as_ref().map(|p| s.fov_margin_px(p)))?;
        d.set_item("sigma_min", sigma)?;
        d.set_item("below_rank_floor", sigma < s.rank.floor)?;
        Ok(d)
    }

    /// The energy certificate of the NF law at `(q, q̇)` on the model:
    /// `{"energy", "level", "holds"}`. Raises `ValueError` naming the
    /// refusal for a start the presets refuse (a joint outside its limits,
    /// σ_min(J) below the floor, the certificate failing).
    #[pyo3(signature = (q, q_dot = None))]
    fn check_start<'py>(
        &self,
        py: Python<'py>,
        q: Vec<f64>,
        q_dot: Option<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let q = q7("q", q)?;
        let qd = match q_dot {
            Some(v) => q7("q_dot", v)?,
            None => Q7::zeros(),
        };
        let c = self
            .preset
            .servo
            .check_start(&q, &qd)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("energy", c.energy)?;
        d.set_item("level", c.level)?;
        d.set_item("holds", c.holds())?;
        Ok(d)
    }

    /// The model's joint state `(q, q_dot)` after holding `torque` for
    /// `h` seconds from `(q, q_dot)` (the simulator's plant between two
    /// frames, with its integrator).
    fn hold_torque<'py>(
        &self,
        py: Python<'py>,
        q: Vec<f64>,
        q_dot: Vec<f64>,
        torque: Vec<f64>,
        h: f64,
    ) -> PyResult<JointArrays<'py>> {
        if !(h.is_finite() && h > 0.0) {
            return Err(PyValueError::new_err(format!(
                "h = {h}: must be a positive number of seconds"
            )));
        }
        let (q, qd, tau) = (q7("q", q)?, q7("q_dot", q_dot)?, q7("torque", torque)?);
        let (q1, qd1) = hold_torque(&self.preset.servo, &q, &qd, &tau, h)
            .map_err(|e| PyValueError::new_err(format!("the model's dynamics: {e:?}")))?;
        Ok((arr(py, q1.as_slice()), arr(py, qd1.as_slice())))
    }

    /// fovservo's own closed loop of the preset under this law from `q0` at
    /// rest: a dict with `outcome` (`converged`, `timeout`, `fov-exit`,
    /// `failed`, `singular`), `time_to_goal`, `min_fov_margin_px`,
    /// `final_pixel_error`, `min_sigma`, and the trace (`t`, `q`, `q_dot`,
    /// `torque`: at the frame times for the sampled preset, every
    /// `trace_dt` seconds for the continuous one). `noise_px` overrides the
    /// sampled camera's pixel noise (0: exact pixels).
    #[pyo3(signature = (q0, noise_px = None, seed = 1, trace_dt = 0.02, t_end = None))]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        q0: Vec<f64>,
        noise_px: Option<f64>,
        seed: u64,
        trace_dt: f64,
        t_end: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let q0 = q7("q0", q0)?;
        let mut settings = self.preset.settings;
        settings.trace_dt = trace_dt.max(1e-9);
        if let Some(t) = t_end {
            if !(t.is_finite() && t > 0.0) {
                return Err(PyValueError::new_err(format!(
                    "t_end = {t}: must be a positive number of seconds"
                )));
            }
            settings.t_end = t;
        }
        if let Camera::Sampled {
            noise_px: n,
            seed: sd,
            ..
        } = &mut settings.camera
        {
            *sd = seed;
            if let Some(v) = noise_px {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(PyValueError::new_err(format!("noise_px = {v}: must be ≥ 0")));
                }
                *n = v;
            }
        }
        let r = py
            .detach(|| run_with(&self.preset.servo, self.law.as_ref(), q0, Q7::zeros(), &settings))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("outcome", r.outcome.name())?;
        d.set_item("time_to_goal", r.time_to_goal)?;
        d.set_item("min_fov_margin_px", r.min_fov_margin_px)?;
        d.set_item("final_pixel_error", r.final_pixel_error)?;
        d.set_item("min_sigma", r.min_sigma)?;
        let col = |f: &dyn Fn(&fovservo_sim::arm::sim::TraceRow) -> Vec<f64>| -> Vec<Vec<f64>> {
            r.trace.iter().map(f).collect()
        };
        d.set_item("t", r.trace.iter().map(|row| row.t).collect::<Vec<_>>())?;
        d.set_item("q", col(&|row| row.q.as_slice().to_vec()))?;
        d.set_item("q_dot", col(&|row| row.q_dot.as_slice().to_vec()))?;
        d.set_item("torque", col(&|row| row.torque.as_slice().to_vec()))?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "PandaServo(preset={:?}, law={:?})",
            self.preset.name,
            self.law.name()
        )
    }
}
