//! `fovservo eval SCENARIO|PRESET [--hessian]`: a scriptable interface.
//!
//! Reads JSON Lines on stdin, one object a line — `{"x": [x1, x2]}` (a world
//! point) or `{"y": [y1, ...]}` (an image point) — and writes one JSON object
//! a line with the camera map, the NF and its gradients there. Numbers are
//! printed round-trip exact. Fields that do not apply are `null` and `error`
//! says why. A line that is not valid input gets an `error` object and the
//! run goes on; the exit code is 1 if any line was not valid input.

use std::io::{self, BufRead, Read, Write};
use std::process::ExitCode;

use fovservo::stereo::StereoPullback;
use fovservo::{CameraMap, MatN, NavigationFunction, Pullback, Real, VecN};
use fovservo_sim::scenario::ChainModel;
use fovservo_sim::{AnyScenario, Model};
use serde::Serialize;
use serde_json::Value;

use crate::output::{fail, write_stdout, EXIT_INVALID};

/// Arguments of `fovservo eval`.
#[derive(clap::Args)]
#[command(after_help = "Input, one JSON object a line on stdin:\n  \
    {\"x\": [x1, x2]}     a world point [m] ([x, y, z] for a stereo rig)\n  \
    {\"y\": [y1, y2]}     an image point (normalised; [y1, y2, y3] for stereo; n numbers for a chain NF without a rig)\n\
Output fields: x, y, visible, dc, det_dc, triangulated, depths, phi, grad_phi_image,\n\
grad_phi_task, boundary_distance, [hess_phi_image, hess_phi_task], error.\n\
Exit code: 0, or 1 if any line was not valid input, 2 for an invalid scenario.\n\
Example:\n  echo '{\"x\": [0.3, 3.0]}' | fovservo eval paper-case1")]
pub struct Args {
    /// A scenario file or a built-in preset (see `fovservo scenarios`).
    scenario: String,
    /// Also print the Hessians of φ̃ (image) and φ (task).
    #[arg(long)]
    hessian: bool,
}

/// One output line.
#[derive(Serialize, Default)]
struct EvalOut {
    x: Option<Vec<Real>>,
    y: Option<Vec<Real>>,
    visible: Option<bool>,
    dc: Option<Vec<Vec<Real>>>,
    det_dc: Option<Real>,
    triangulated: Option<Vec<Real>>,
    depths: Option<Vec<Real>>,
    phi: Option<Real>,
    grad_phi_image: Option<Vec<Real>>,
    grad_phi_task: Option<Vec<Real>>,
    boundary_distance: Option<Real>,
    #[serde(skip_serializing_if = "Option::is_none")]
    hess_phi_image: Option<Option<Vec<Vec<Real>>>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    hess_phi_task: Option<Option<Vec<Vec<Real>>>>,
    error: Option<String>,
    /// The line is not valid input for this scenario (a vector of the
    /// wrong length): exit 1, and the error names the line.
    #[serde(skip)]
    invalid: bool,
}

impl EvalOut {
    fn note(&mut self, message: impl std::fmt::Display) {
        let m = message.to_string();
        self.error = Some(match self.error.take() {
            Some(prev) => format!("{prev}; {m}"),
            None => m,
        });
    }
}

enum Input {
    Point(Vec<Real>),
    Image(Vec<Real>),
}

/// What a scenario evaluates with.
enum Evaluator<'a> {
    Planar(&'a Model),
    Stereo(&'a StereoPullback),
}

fn finite(v: Real) -> Option<Real> {
    v.is_finite().then_some(v)
}

fn vec_out(v: &[Real]) -> Option<Vec<Real>> {
    v.iter().all(|c| c.is_finite()).then(|| v.to_vec())
}

fn mat_out<const N: usize>(m: &MatN<N>) -> Option<Vec<Vec<Real>>> {
    m.iter()
        .all(|c| c.is_finite())
        .then(|| (0..N).map(|r| (0..N).map(|c| m[(r, c)]).collect()).collect())
}

/// Evaluates one input line against a scenario's model: the JSON output
/// line (no newline) and whether the line was valid input.
pub fn evaluate_line(model: &Model, line: &str, hessian: bool) -> (String, bool) {
    evaluate_line_with(&Evaluator::Planar(model), line, hessian)
}

/// As [`evaluate_line`], for a stereo scenario's pullback.
pub fn evaluate_stereo_line(phi: &StereoPullback, line: &str, hessian: bool) -> (String, bool) {
    evaluate_line_with(&Evaluator::Stereo(phi), line, hessian)
}

fn evaluate_line_with(with: &Evaluator, line: &str, hessian: bool) -> (String, bool) {
    let (out, valid) = match parse(line) {
        Ok(input) => {
            let out = evaluate_any(with, input, hessian);
            let valid = !out.invalid;
            (out, valid)
        }
        Err(message) => (
            EvalOut {
                error: Some(message),
                ..EvalOut::default()
            },
            false,
        ),
    };
    (
        serde_json::to_string(&out).expect("EvalOut has only finite numbers and strings"),
        valid,
    )
}

/// Parses one input line.
fn parse(line: &str) -> Result<Input, String> {
    let v: Value = serde_json::from_str(line).map_err(|e| format!("not valid JSON: {e}"))?;
    let obj = v
        .as_object()
        .ok_or("expected a JSON object such as {\"x\": [x1, x2]} or {\"y\": [y1, y2]}")?;
    let numbers = |key: &str, arr: &Value| -> Result<Vec<Real>, String> {
        let a = arr
            .as_array()
            .ok_or(format!("\"{key}\" must be an array of numbers"))?;
        a.iter()
            .map(|n| {
                n.as_f64()
                    .ok_or(format!("\"{key}\" must contain only numbers, got {n}"))
            })
            .collect()
    };
    if let Some(unknown) = obj.keys().find(|k| *k != "x" && *k != "y") {
        return Err(format!(
            "unknown key \"{unknown}\"; give \"x\" (world point) or \"y\" (image point)"
        ));
    }
    match (obj.get("x"), obj.get("y")) {
        (Some(x), None) => {
            let x = numbers("x", x)?;
            if x.len() == 2 || x.len() == 3 {
                Ok(Input::Point(x))
            } else {
                Err(format!(
                    "\"x\" must have 2 numbers [x1, x2] (3, [x, y, z], for a stereo rig), got {}",
                    x.len()
                ))
            }
        }
        (None, Some(y)) => Ok(Input::Image(numbers("y", y)?)),
        (Some(_), Some(_)) => Err("give either \"x\" or \"y\", not both".into()),
        (None, None) => Err("expected {\"x\": [x1, x2]} or {\"y\": [y1, y2]}".into()),
    }
}

/// A point and an image of an `n`-dimensional rig, as the messages name
/// them.
fn shape(n: usize) -> (&'static str, &'static str) {
    if n == 3 {
        ("[x, y, z]", "[y1, y2, y3]")
    } else {
        ("[x1, x2]", "[y1, y2]")
    }
}

/// The depth of `x` in each camera: the values of the camera map's
/// behind-camera limits (a planar rig's one per camera; a rectified stereo
/// pair's one, the depth Z both cameras see the point at).
fn depths<C: CameraMap<N>, const N: usize>(rig: &C, x: VecN<N>) -> [Real; 2] {
    let values = rig.limit_values(x);
    let behind: Vec<Real> = rig
        .limits()
        .iter()
        .zip(values)
        .filter_map(|(l, v)| l.is_behind().then_some(v))
        .collect();
    match behind[..] {
        [z] => [z, z],
        [b1, b2] => [b1, b2],
        _ => [Real::NAN; 2],
    }
}

/// Evaluates a rig scenario (planar or stereo) at a world point or an image
/// point.
fn eval_rig<const N: usize, C: CameraMap<N>, F: NavigationFunction<N>>(
    phi: &Pullback<F, C, N>,
    input: Input,
    hessian: bool,
) -> EvalOut {
    let rig = phi.rig();
    let mut out = EvalOut::default();
    if hessian {
        out.hess_phi_image = Some(None);
        out.hess_phi_task = Some(None);
    }
    let (point_shape, image_shape) = shape(N);
    // An input vector of this rig's dimension, or a note naming the key.
    let of_rig = |out: &mut EvalOut, key: &str, shape: &str, v: &[Real]| {
        if v.len() == N {
            return Some(VecN::<N>::from_column_slice(v));
        }
        out.note(format!(
            "\"{key}\" must have {N} numbers {shape} for this rig, got {}",
            v.len()
        ));
        out.invalid = true;
        None
    };
    let (x, mut y) = match input {
        Input::Point(x) => {
            let Some(x) = of_rig(&mut out, "x", point_shape, &x) else {
                return out;
            };
            (Some(x), None)
        }
        Input::Image(y) => {
            let Some(y) = of_rig(&mut out, "y", image_shape, &y) else {
                return out;
            };
            out.y = vec_out(y.as_slice());
            match rig.triangulate(y) {
                Ok(x) => {
                    out.triangulated = vec_out(x.as_slice());
                    (Some(x), Some(y))
                }
                Err(e) => {
                    out.note(e);
                    (None, Some(y))
                }
            }
        }
    };
    if let Some(x) = x {
        out.x = vec_out(x.as_slice());
        out.depths = vec_out(&depths(rig, x));
        out.visible = Some(rig.visibility(x).is_ok());
        if let Err(u) = rig.visibility(x) {
            out.note(u);
        }
        // Behind a camera the image is undefined; visibility has said so.
        if let (None, Ok(yx)) = (y, rig.image(x)) {
            y = Some(yx);
            out.y = vec_out(yx.as_slice());
            out.triangulated = rig.triangulate(yx).ok().and_then(|t| vec_out(t.as_slice()));
        }
        if let Ok(dc) = rig.jacobian(x) {
            out.dc = mat_out(&dc);
            out.det_dc = finite(fovservo::math::determinant(&dc));
        }
    } else if let Some(yv) = y {
        out.visible = Some(rig.check_image(yv).is_ok());
    }
    let Some(y) = y else { return out };
    let nf = phi.image_nf();
    out.boundary_distance = finite(nf.boundary_distance(&y));
    match nf.value_and_gradient(&y) {
        Ok((v, g)) => {
            out.phi = finite(v);
            out.grad_phi_image = vec_out(g.as_slice());
            if let Some(dc) = x.and_then(|x| rig.jacobian(x).ok()) {
                out.grad_phi_task = vec_out((dc.transpose() * g).as_slice());
            }
        }
        Err(e) => out.note(e),
    }
    if hessian {
        match nf.hessian(&y) {
            Ok(h) => out.hess_phi_image = Some(hessian_out(&mut out, "hess_phi_image", &h)),
            Err(e) => out.note(format!("hess_phi_image: {e}")),
        }
        match x.map(|x| phi.hessian(x)) {
            Some(Ok(h)) => out.hess_phi_task = Some(hessian_out(&mut out, "hess_phi_task", &h)),
            Some(Err(e)) => out.note(format!("hess_phi_task: {e}")),
            None => out.note("hess_phi_task: the image point has no world point"),
        }
    }
    out
}

/// A Hessian as rows, or `None` with a note when it has no finite value
/// (on the boundary, where φ = 1, its terms blow up).
fn hessian_out<const N: usize>(out: &mut EvalOut, name: &str, h: &MatN<N>) -> Option<Vec<Vec<Real>>> {
    let m = mat_out(h);
    if m.is_none() {
        out.note(format!(
            "{name}: not finite here (on or next to the boundary, where φ reaches 1)"
        ));
    }
    m
}

/// Evaluates an image-space chain NF.
fn eval_chain<const N: usize, F: NavigationFunction<N>>(nf: &F, input: Input, hessian: bool) -> EvalOut {
    let mut out = EvalOut::default();
    if hessian {
        out.hess_phi_image = Some(None);
        out.hess_phi_task = Some(None);
    }
    let y = match input {
        Input::Point(x) => {
            out.x = vec_out(&x);
            out.note("this scenario has no [rig], so world points cannot be imaged; give \"y\"");
            out.invalid = true;
            return out;
        }
        Input::Image(y) => y,
    };
    if y.len() != N {
        out.note(format!(
            "\"y\" must have {N} number{} for this chain NF, got {}",
            if N == 1 { "" } else { "s" },
            y.len()
        ));
        out.invalid = true;
        return out;
    }
    let y = VecN::<N>::from_column_slice(&y);
    out.y = vec_out(y.as_slice());
    out.boundary_distance = finite(nf.boundary_distance(&y));
    match nf.value_and_gradient(&y) {
        Ok((v, g)) => {
            out.phi = finite(v);
            out.grad_phi_image = vec_out(g.as_slice());
        }
        Err(e) => out.note(e),
    }
    if hessian {
        match nf.hessian(&y) {
            Ok(h) => out.hess_phi_image = Some(hessian_out(&mut out, "hess_phi_image", &h)),
            Err(e) => out.note(format!("hess_phi_image: {e}")),
        }
    }
    out
}

fn evaluate_any(with: &Evaluator, input: Input, hessian: bool) -> EvalOut {
    match with {
        Evaluator::Planar(model) => evaluate(model, input, hessian),
        Evaluator::Stereo(phi) => eval_rig(*phi, input, hessian),
    }
}

fn evaluate(model: &Model, input: Input, hessian: bool) -> EvalOut {
    match model {
        Model::ParallelChain(p) => eval_rig(p, input, hessian),
        Model::RigBox(p) => eval_rig(p, input, hessian),
        Model::ImageChain(c) => match c {
            ChainModel::N1(nf) => eval_chain(nf, input, hessian),
            ChainModel::N2(nf) => eval_chain(nf, input, hessian),
            ChainModel::N3(nf) => eval_chain(nf, input, hessian),
            ChainModel::N4(nf) => eval_chain(nf, input, hessian),
            ChainModel::N5(nf) => eval_chain(nf, input, hessian),
            ChainModel::N6(nf) => eval_chain(nf, input, hessian),
        },
    }
}

/// The longest input line read \[bytes\]; a longer one is an error line.
const MAX_LINE: usize = 1 << 20;

/// Runs `fovservo eval`.
///
/// Answers are flushed whenever no more input is waiting, so that a
/// program driving `eval` as a co-process (write a line, read the answer)
/// gets each answer at once, while a file piped in is still written in
/// large blocks.
pub fn run(args: Args) -> ExitCode {
    if crate::cmd::panda::is_preset(&args.scenario) && !std::path::Path::new(&args.scenario).exists() {
        return fail(crate::cmd::panda::not_a_scenario(&args.scenario), EXIT_INVALID);
    }
    if crate::output::stdout_was_closed() {
        return fail(
            "stdout is closed, so the answers would be lost; redirect it (>/dev/null to discard them)",
            1,
        );
    }
    let scenario = match AnyScenario::load(&args.scenario) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let with = match &scenario {
        AnyScenario::Planar(s) => Evaluator::Planar(&s.model),
        AnyScenario::Stereo(s) => Evaluator::Stereo(&s.model),
    };
    let mut input = io::BufReader::with_capacity(1 << 16, io::stdin().lock());
    let mut out = io::BufWriter::new(io::stdout().lock());
    let mut any_invalid = false;
    let mut buf = Vec::new();
    let mut number = 0usize;
    loop {
        if input.buffer().is_empty() {
            // The next read may wait for the writer: answer what we have.
            match out.flush() {
                Ok(()) => {}
                Err(e) if e.kind() == io::ErrorKind::BrokenPipe => return ExitCode::SUCCESS,
                Err(e) => return fail(format!("cannot write to stdout: {e}"), 1),
            }
        }
        buf.clear();
        let n = match (&mut input).take(MAX_LINE as u64 + 1).read_until(b'\n', &mut buf) {
            Ok(n) => n,
            Err(e) => return fail(format!("reading stdin: {e}"), 1),
        };
        if n == 0 {
            break;
        }
        number += 1;
        let too_long = buf.len() > MAX_LINE && buf.last() != Some(&b'\n');
        if too_long {
            // Skip the rest of the line.
            loop {
                buf.clear();
                match (&mut input).take(MAX_LINE as u64).read_until(b'\n', &mut buf) {
                    Ok(0) => break,
                    Ok(_) if buf.last() == Some(&b'\n') => break,
                    Ok(_) => {}
                    Err(e) => return fail(format!("reading stdin: {e}"), 1),
                }
            }
        }
        let line = if too_long {
            Err(format!("longer than {MAX_LINE} bytes"))
        } else {
            std::str::from_utf8(&buf)
                .map(|l| l.trim_end_matches(['\n', '\r']).to_string())
                .map_err(|e| format!("not valid UTF-8 (invalid byte at column {})", e.valid_up_to() + 1))
        };
        let result = match line {
            Ok(l) if l.trim().is_empty() => continue,
            Ok(l) => match parse(&l) {
                Ok(input) => evaluate_any(&with, input, args.hessian),
                Err(message) => EvalOut {
                    error: Some(message),
                    invalid: true,
                    ..EvalOut::default()
                },
            },
            Err(message) => EvalOut {
                error: Some(message),
                invalid: true,
                ..EvalOut::default()
            },
        };
        let result = if result.invalid {
            any_invalid = true;
            EvalOut {
                error: result.error.map(|m| format!("line {number}: {m}")),
                ..result
            }
        } else {
            result
        };
        let mut text = serde_json::to_string(&result).expect("EvalOut has only finite numbers and strings");
        text.push('\n');
        match write_stdout(&mut out, &text) {
            Ok(true) => {}
            Ok(false) => return ExitCode::SUCCESS,
            Err(e) => return fail(format!("cannot write to stdout: {e}"), 1),
        }
    }
    match out.flush() {
        Err(e) if e.kind() != io::ErrorKind::BrokenPipe => {
            return fail(format!("cannot write to stdout: {e}"), 1)
        }
        _ => {}
    }
    if any_invalid {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
