//! Errors of the core: what is wrong, with the numbers.
//!
//! Construction validates every parameter once and returns [`Error`]; after
//! that, evaluation can only fail because a point lies outside the domain
//! ([`Error::OutsideDomain`]) or outside a camera's view ([`Unseen`]).

use core::fmt;
use core::fmt::Write as _;

use crate::math::{Real, VecN};

/// Why a camera does not see a point (eq. 2.8: `x ∉ V`).
///
/// Cameras are numbered from 1, as in the paper (camera 1 gives `y1`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Unseen {
    /// The point is behind the camera or on its pinhole plane: depth `b ≤ 0`.
    BehindCamera {
        /// Camera number (1 or 2).
        camera: usize,
        /// The depth `b` of the point in that camera \[m\].
        depth: Real,
    },
    /// The image coordinate is below the lower FOV limit (`y < y_min`).
    LeftOfFov {
        /// Camera number (1 or 2).
        camera: usize,
        /// The normalised image coordinate.
        y: Real,
        /// The limit `y_min`.
        limit: Real,
    },
    /// The point is not a finite number, or so far that its image or depth
    /// overflows floating point.
    Unrepresentable {
        /// Camera number (1 or 2).
        camera: usize,
    },
    /// The image coordinate is above the upper FOV limit (`y > y_max`).
    RightOfFov {
        /// Camera number (1 or 2).
        camera: usize,
        /// The normalised image coordinate.
        y: Real,
        /// The limit `y_max`.
        limit: Real,
    },
    /// Stereo: the image row is above the top row limit (`y3 < v_min`).
    AboveRows {
        /// The normalised row coordinate y3.
        y: Real,
        /// The limit `v_min`.
        limit: Real,
    },
    /// Stereo: the image row is below the bottom row limit (`y3 > v_max`).
    BelowRows {
        /// The normalised row coordinate y3.
        y: Real,
        /// The limit `v_max`.
        limit: Real,
    },
}

impl fmt::Display for Unseen {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Unseen::BehindCamera { camera, depth } => {
                write!(f, "the point is behind camera {camera} (depth {depth} ≤ 0)")
            }
            Unseen::LeftOfFov { camera, y, limit } => write!(
                f,
                "the point is left of camera {camera}'s field of view (y{camera} = {y} < y_min = {limit})"
            ),
            Unseen::Unrepresentable { camera } => write!(
                f,
                "the point is not a finite number, or too far for its image in camera {camera} to be represented"
            ),
            Unseen::RightOfFov { camera, y, limit } => write!(
                f,
                "the point is right of camera {camera}'s field of view (y{camera} = {y} > y_max = {limit})"
            ),
            Unseen::AboveRows { y, limit } => write!(
                f,
                "the point is above both cameras' field of view (row y3 = {y} < v_min = {limit})"
            ),
            Unseen::BelowRows { y, limit } => write!(
                f,
                "the point is below both cameras' field of view (row y3 = {y} > v_max = {limit})"
            ),
        }
    }
}

/// Everything that can go wrong in the core.
///
/// Field names are `&'static str` so that the error is `Copy` and costs
/// nothing to return from a control loop.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is NaN or infinite.
    NonFinite {
        /// The parameter's name.
        name: &'static str,
        /// Its value.
        value: Real,
    },
    /// A parameter must be strictly positive.
    NotPositive {
        /// The parameter's name.
        name: &'static str,
        /// Its value.
        value: Real,
    },
    /// A range `[lower, upper]` is empty or a single point.
    EmptyRange {
        /// The range's name.
        name: &'static str,
        /// Lower end.
        lower: Real,
        /// Upper end.
        upper: Real,
    },
    /// The chain NF exponent is too small (Prop. 2.1 needs `k > (2n + 3)/2`).
    ExponentTooSmall {
        /// The exponent given.
        k: Real,
        /// The bound it must exceed.
        min: Real,
    },
    /// The prism NF exponent is below 5, where the proof that the goal is
    /// its only critical point starts (see [`crate::stereo::PrismNf`]).
    PrismExponentTooSmall {
        /// The exponent given.
        k: Real,
    },
    /// An affine-factor NF's exponent is below m/2 (m affine factors), where
    /// the proof that the goal is its only critical point starts (see
    /// [`crate::Form`]).
    AffineExponentTooSmall {
        /// The exponent given.
        k: Real,
        /// The number m of affine factors of β.
        factors: usize,
    },
    /// A gain matrix is not symmetric positive definite.
    NotPositiveDefinite {
        /// The matrix's name.
        name: &'static str,
        /// Its smallest eigenvalue (or the asymmetry, when not symmetric).
        value: Real,
    },
    /// A gain matrix is not symmetric.
    NotSymmetric {
        /// The matrix's name.
        name: &'static str,
        /// `|K12 − K21|`.
        asymmetry: Real,
    },
    /// The goal is not strictly inside the navigation function's domain.
    GoalNotInside {
        /// Index of the violated constraint (see the domain's documentation).
        constraint: usize,
        /// Its slack at the goal (≤ 0).
        slack: Real,
    },
    /// A point is outside the domain of the navigation function.
    OutsideDomain {
        /// Index of the violated constraint (see the domain's documentation).
        constraint: usize,
        /// Its slack at the point (< 0, or = 0 on an open boundary).
        slack: Real,
    },
    /// A camera does not see the point.
    Unseen(Unseen),
    /// Triangulation failed: the two rays are parallel (the point is on the
    /// line at infinity, or on the line through both pinholes).
    Singular {
        /// The determinant of the triangulation system.
        det: Real,
    },
    /// A result could not be represented in floating point (overflow), for
    /// instance a Hessian evaluated within 1e-150 of the boundary.
    NotRepresentable {
        /// What was being computed.
        what: &'static str,
    },
    /// The dimension of the input does not match.
    WrongDimension {
        /// What was given.
        given: usize,
        /// What is needed.
        expected: usize,
    },
    /// A matrix meant as a rotation is not orthonormal with determinant +1.
    NotARotation {
        /// `max |RᵀR − I|`, or `1 − det R` when that is larger.
        error: Real,
    },
    /// An optimisation-based law (the CBF-QP filter, the MPC) found no
    /// command that meets its constraints at this state.
    Infeasible {
        /// Which law.
        law: &'static str,
    },
    /// An optimisation-based law's solver stopped without an answer
    /// (iteration limit, numerical trouble).
    SolverFailed {
        /// Which law.
        law: &'static str,
        /// The solver's status.
        status: &'static str,
    },
}

impl From<Unseen> for Error {
    fn from(u: Unseen) -> Self {
        Error::Unseen(u)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::NonFinite { name, value } => write!(f, "{name} = {value} is not a finite number"),
            Error::NotPositive { name, value } => write!(f, "{name} = {value} must be > 0"),
            Error::EmptyRange { name, lower, upper } => write!(
                f,
                "{name} = [{lower}, {upper}] is empty: the lower end must be strictly below the upper end"
            ),
            Error::ExponentTooSmall { k, min } => write!(
                f,
                "k = {k} is too small: Prop. 2.1 needs k > (2n + 3)/2 = {min}"
            ),
            Error::PrismExponentTooSmall { k } => write!(
                f,
                "k = {k} is too small: the prism NF needs k ≥ 5 (β has 10 affine factors, and γ^(k/10) is convex \
                 only for k ≥ 5, which the proof that the goal is the only critical point uses)"
            ),
            Error::AffineExponentTooSmall { k, factors } => write!(
                f,
                "k = {k} is too small: the affine-factor NF needs k ≥ m/2 = {} (β has m = {factors} affine factors, \
                 and γ^(k/m) is convex only for k ≥ m/2, which the proof that the goal is the only critical point uses)",
                factors as Real / 2.0
            ),
            Error::NotPositiveDefinite { name, value } => write!(
                f,
                "{name} is not positive definite (smallest eigenvalue {value}); use a symmetric matrix with positive eigenvalues"
            ),
            Error::NotSymmetric { name, asymmetry } => write!(
                f,
                "{name} is not symmetric (|off-diagonal difference| = {asymmetry})"
            ),
            Error::GoalNotInside { constraint, slack } => write!(
                f,
                "the goal is not strictly inside the safe set (constraint {constraint} has slack {} ≤ 0)",
                Rounded(slack)
            ),
            Error::OutsideDomain { constraint, slack } => write!(
                f,
                "the point is outside the navigation function's domain (constraint {constraint} has slack {})",
                Rounded(slack)
            ),
            Error::Unseen(u) => u.fmt(f),
            Error::Singular { det } => write!(
                f,
                "cannot triangulate: the two rays are parallel (determinant {det})"
            ),
            Error::NotRepresentable { what } => {
                write!(f, "{what} overflows floating point at this point")
            }
            Error::WrongDimension { given, expected } => {
                write!(f, "expected {expected} numbers, got {given}")
            }
            Error::NotARotation { error } => write!(
                f,
                "the matrix is not a rotation (orthonormal, determinant +1): it is off by {error}"
            ),
            Error::Infeasible { law } => write!(
                f,
                "{law}: no command meets the constraints at this state (the fallback command is used)"
            ),
            Error::SolverFailed { law, status } => write!(
                f,
                "{law}: the solver stopped without an answer ({status}; the fallback command is used)"
            ),
        }
    }
}

impl core::error::Error for Error {}
impl core::error::Error for Unseen {}

/// A number shown with four significant digits, trailing zeros dropped
/// (`0.05`, `-0.5`, `1.235e-9`, `0`): for the slacks and amounts of
/// violation messages, which are often a rounding away from a short number
/// (`0.04999999999999999`).
///
/// # Example
/// ```
/// use fovservo::error::Rounded;
/// assert_eq!(Rounded(0.04999999999999999).to_string(), "0.05");
/// assert_eq!(Rounded(-0.5).to_string(), "-0.5");
/// assert_eq!(Rounded(1.23456e-9).to_string(), "1.235e-9");
/// assert_eq!(Rounded(123456.0).to_string(), "1.235e5");
/// assert_eq!(Rounded(0.0).to_string(), "0");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rounded(pub Real);

impl fmt::Display for Rounded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() {
            return write!(f, "{}", if v == 0.0 { 0.0 } else { v });
        }
        let a = v.abs();
        if !(1e-4..1e5).contains(&a) {
            return write!(f, "{v:.3e}");
        }
        // Decimals for four significant digits: 3 − ⌊log10 a⌋.
        let (mut decimals, mut t) = (3usize, a);
        while t >= 10.0 && decimals > 0 {
            t /= 10.0;
            decimals -= 1;
        }
        while t < 1.0 {
            t *= 10.0;
            decimals += 1;
        }
        let mut buf = Buffer::default();
        write!(buf, "{v:.decimals$}")?;
        let text = buf.as_str();
        let text = if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.')
        } else {
            text
        };
        f.write_str(text)
    }
}

/// A small stack buffer for [`Rounded`] (no allocation, so `no_std`).
#[derive(Default)]
struct Buffer {
    bytes: [u8; 32],
    len: usize,
}

impl Buffer {
    fn as_str(&self) -> &str {
        // Only whole `&str`s are written.
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl fmt::Write for Buffer {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        if end > self.bytes.len() {
            return Err(fmt::Error);
        }
        self.bytes[self.len..end].copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: Real) -> Result<Real, Error> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::NonFinite { name, value })
    }
}

/// Checks that every one of `values` is finite (the first that is not is
/// named in the error).
pub(crate) fn each_finite<'a>(
    name: &'static str,
    values: impl IntoIterator<Item = &'a Real>,
) -> Result<(), Error> {
    for &v in values {
        finite(name, v)?;
    }
    Ok(())
}

/// Checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: Real) -> Result<Real, Error> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(Error::NotPositive { name, value })
    }
}

/// Checks an optional limit: absent (no limit), or finite and strictly
/// positive.
pub(crate) fn positive_if_given(name: &'static str, value: Option<Real>) -> Result<Option<Real>, Error> {
    if let Some(v) = value {
        positive(name, v)?;
    }
    Ok(value)
}

/// Checks optional per-axis limits: absent (no limits), or every entry
/// finite and strictly positive.
pub(crate) fn each_positive_if_given<const N: usize>(
    name: &'static str,
    value: Option<VecN<N>>,
) -> Result<Option<VecN<N>>, Error> {
    if let Some(l) = value {
        for &v in l.iter() {
            positive(name, v)?;
        }
    }
    Ok(value)
}

/// Checks that `[lower, upper]` is a finite non-empty range.
pub(crate) fn range(name: &'static str, lower: Real, upper: Real) -> Result<(), Error> {
    finite(name, lower)?;
    finite(name, upper)?;
    if lower < upper {
        Ok(())
    } else {
        Err(Error::EmptyRange { name, lower, upper })
    }
}
