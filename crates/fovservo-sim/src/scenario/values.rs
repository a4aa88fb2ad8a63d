//! The value checks every section shares: numbers in range, vectors of the
//! rig's dimension, keys that a choice does not use.

use fovservo::{Mat2, VecN};

use super::ScenarioError;

pub(crate) fn err(key: &str, m: impl Into<String>) -> ScenarioError {
    ScenarioError::new(key, m)
}

/// A number as messages print it: plain when short, in exponent form when
/// its decimal expansion would be long (`1e308`, not 309 digits).
pub fn short(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && a != 0.0 && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The largest relative calibration error (the controller believes up to
/// 11 times the true baseline or focal length).
const MAX_RELATIVE_ERROR: f64 = 10.0;

/// A relative calibration error `e` (believed = (1 + e) · true): finite,
/// > −1 and at most [`MAX_RELATIVE_ERROR`]; 0 when absent.
///
/// # Errors
/// A [`ScenarioError`] naming `key`.
pub(crate) fn relative_error(key: &str, e: Option<f64>) -> Result<f64, ScenarioError> {
    let e = e.unwrap_or(0.0);
    if e.is_finite() && e > -1.0 && e <= MAX_RELATIVE_ERROR {
        Ok(e)
    } else {
        Err(err(
            key,
            format!(
                "{} is not allowed: a relative error must be a finite number > −1 and at most {MAX_RELATIVE_ERROR}",
                short(e)
            ),
        ))
    }
}

/// A 2×2 matrix as a scenario file writes it, `[[a, b], [c, d]]`.
pub(crate) fn matrix_text(m: &Mat2) -> String {
    format!(
        "[[{}, {}], [{}, {}]]",
        short(m[(0, 0)]),
        short(m[(0, 1)]),
        short(m[(1, 0)]),
        short(m[(1, 1)])
    )
}

/// The range a key's magnitude must lie in, with its unit: where f64
/// arithmetic stays meaningful for this simulation (no term lost in the
/// cancellation of another, no step below the resolution of t), far wider
/// than any physical set-up. Keys not listed take [`DEFAULT_RANGE`].
pub(crate) fn range_of(key: &str) -> (f64, f64, &'static str) {
    // `plant.links[1]` has the range of `plant.links`.
    let base = key.split('[').next().unwrap_or(key);
    match base {
        "rig.baseline" => (1e-6, 1e6, " m"),
        "rig.intrinsics.focal" | "camera.intrinsics.focal" => (1e-3, 1e7, " px"),
        "rig.intrinsics.width" | "rig.intrinsics.height" | "camera.intrinsics.width" => (1.0, 1e7, " px"),
        "plant.mass" | "plant.masses" => (1e-6, 1e6, " kg"),
        "plant.friction" => (0.0, 1e6, " N s/m"),
        "plant.links" => (1e-3, 1e3, " m"),
        "plant.com" => (0.0, 1e3, " m"),
        "plant.inertia" => (0.0, 1e6, " kg m²"),
        "plant.gravity" => (0.0, 1e4, " m/s²"),
        "start.velocity" => (0.0, 1e3, " m/s"),
        "camera.rate" => (1e-3, 1e5, " Hz"),
        "camera.noise" => (0.0, 1e3, " px"),
        "sim.t_end" => (1e-6, 1e6, " s"),
        "controller.alpha" | "controller.gain" | "controller.damping" => (1e-9, 1e6, ""),
        "controller.speed_limit" => (1e-9, 1e3, " m/s"),
        _ => DEFAULT_RANGE,
    }
}

/// The range of a positive or non-negative key not listed in `range_of`.
const DEFAULT_RANGE: (f64, f64, &str) = (1e-15, 1e9, "");

/// A key's value: finite, > 0 and within the key's range.
pub(crate) fn positive(key: &str, v: f64) -> Result<f64, ScenarioError> {
    let (lo, hi, unit) = range_of(key);
    let lo = if lo > 0.0 { lo } else { DEFAULT_RANGE.0 };
    within(key, v, (lo, hi, unit), "outside", ">")
}

/// A key's value: finite, ≥ 0 and at most the key's upper bound.
pub(crate) fn non_negative(key: &str, v: f64) -> Result<f64, ScenarioError> {
    let (_, hi, unit) = range_of(key);
    within(key, v, (0.0, hi, unit), "beyond", "≥")
}

/// `v` when finite and in `[lo, hi]`; else the error naming the range (for
/// a finite `v` > 0: it is past a bound, `past` that) or the sign a value
/// needs (a number `sign` 0).
fn within(
    key: &str,
    v: f64,
    (lo, hi, unit): (f64, f64, &str),
    past: &str,
    sign: &str,
) -> Result<f64, ScenarioError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else if v.is_finite() && v > 0.0 {
        Err(err(
            key,
            format!(
                "{} is not allowed: it must be from {} to {}{unit} ({past} that, f64 arithmetic loses the \
                 simulation's other terms)",
                short(v),
                short(lo),
                short(hi)
            ),
        ))
    } else {
        Err(err(
            key,
            format!("{} is not allowed: it must be a number {sign} 0", short(v)),
        ))
    }
}

/// Checks that every component of a vector key is finite and at most the
/// key's bound in magnitude (gravity, start velocity).
pub(crate) fn bounded_components(key: &str, v: &[f64]) -> Result<(), ScenarioError> {
    let (_, hi, unit) = range_of(key);
    match v.iter().find(|c| !c.is_finite() || c.abs() > hi) {
        Some(&c) if c.is_finite() => Err(err(
            key,
            format!(
                "{} is not allowed: each component must be at most {}{unit} in magnitude (beyond that, \
                 f64 arithmetic loses the controller's terms)",
                short(c),
                short(hi)
            ),
        )),
        Some(&c) => Err(err(
            key,
            format!("{} is not allowed: it must be finite", short(c)),
        )),
        None => Ok(()),
    }
}

/// A point or vector key of the rig's dimension: N finite numbers, each
/// within the key's bound.
///
/// # Errors
/// A [`ScenarioError`] naming `key`, saying what a point of this dimension
/// is written as.
pub(crate) fn vector<const N: usize>(key: &str, v: &[f64]) -> Result<VecN<N>, ScenarioError> {
    if v.len() == N && v.iter().all(|c| c.is_finite()) {
        bounded_components(key, v)?;
        Ok(VecN::<N>::from_column_slice(v))
    } else {
        let shape = match N {
            2 => "two finite numbers [x1, x2]",
            3 => "three finite numbers [x, y, z]",
            _ => "finite numbers, one a coordinate",
        };
        Err(err(key, format!("{v:?} is not allowed: it must be {shape}")))
    }
}

pub(crate) fn core_err(key: &str, shown: impl std::fmt::Display, e: fovservo::Error) -> ScenarioError {
    ScenarioError::new(key, format!("{shown} is not allowed: {e}"))
}

pub(crate) fn pair(key: &str, v: &[f64], what: &str) -> Result<[f64; 2], ScenarioError> {
    match v {
        [a, b] => Ok([*a, *b]),
        _ => Err(ScenarioError::new(
            key,
            format!("{v:?} has {} numbers; it must be {what}", v.len()),
        )),
    }
}

pub(crate) fn required<T: Copy>(key: &str, v: Option<T>, what: &str) -> Result<T, ScenarioError> {
    v.ok_or_else(|| ScenarioError::new(key, format!("is missing: {what}")))
}

/// Refuses a key that the choice made elsewhere does not use.
pub(crate) fn unused(key: &str, present: bool, why: &str) -> Result<(), ScenarioError> {
    if present {
        Err(ScenarioError::new(key, format!("is not used {why}; remove it")))
    } else {
        Ok(())
    }
}

/// [`unused`] for the first of `rows` (`(key, refused, why)`) refused.
pub(crate) fn first_unused(rows: &[(&str, bool, &str)]) -> Result<(), ScenarioError> {
    rows.iter()
        .try_for_each(|&(key, refused, why)| unused(key, refused, why))
}

/// Rows `(key, refused, why)` for [`first_unused`] from the optional fields
/// of a section struct: `field if condition => why` is the key
/// `"table.field"`, refused when `section.field` is given and the condition
/// holds (always, without `if`).
macro_rules! unused_rows {
    ($table:literal, $section:ident; $($field:ident $(if $when:expr)? => $why:expr),* $(,)?) => {
        [$((
            concat!($table, ".", stringify!($field)),
            $section.$field.is_some() $(&& $when)?,
            $why,
        )),*]
    };
}
pub(crate) use unused_rows;

/// [`unused`] for the first key given of `keys` (`(key, present)`), which
/// the choice made elsewhere does not use for the same reason.
pub(crate) fn unused_any(keys: &[(&str, bool)], why: &str) -> Result<(), ScenarioError> {
    keys.iter()
        .try_for_each(|&(key, present)| unused(key, present, why))
}
