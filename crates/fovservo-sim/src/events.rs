//! Locating the first FOV crossing inside an integration step, for any rig.
//!
//! The rig's event functions ([`CameraMap::limit_values`]) are positive
//! inside every limit and change sign on it. Within an accepted step the
//! dense output is scanned at 16 points for the first time any value is
//! negative, and the crossing is then bisected to the resolution of f64.

use fovservo::camera_map::{FovLimit, LimitValues};

use crate::ode::Step;

/// Scan points per step before bisecting.
const SCAN: usize = 16;

/// Whether any of the first `count` event values is negative.
pub(crate) fn outside(values: &LimitValues, count: usize) -> bool {
    values[..count].iter().any(|&g| g < 0.0)
}

/// The first time in `step` at which a limit is crossed, and which: the
/// most violated limit there. `values_at(t)` gives the event values at the
/// dense output's time `t`; the caller knows that the step ends outside (or
/// crosses out and back, seen at its midpoint).
pub(crate) fn locate_crossing<const D: usize, const C: usize>(
    step: &Step<D, C>,
    limits: &[FovLimit],
    values_at: impl Fn(f64) -> LimitValues,
) -> (f64, FovLimit) {
    let count = limits.len();
    let hi = scan_and_bisect(step.t0, step.t1, SCAN, |t| outside(&values_at(t), count));
    let g = values_at(hi);
    let which = (0..count).min_by(|&a, &b| g[a].total_cmp(&g[b])).unwrap_or(0);
    (hi, limits[which])
}

/// The first time in `[lo, hi]` at which `holds` becomes true, when it is
/// false at `lo` and true at `hi`: scanned at [`SCAN`] points, then bisected
/// to the resolution of f64 (the goal tolerance's crossing, located like
/// the FOV events).
pub(crate) fn bisect_first(lo: f64, hi: f64, holds: impl Fn(f64) -> bool) -> f64 {
    if hi <= lo {
        return hi;
    }
    scan_and_bisect(lo, hi, SCAN - 1, holds)
}

/// The first time in `[t0, t1]` at which `holds` is true, when it is true
/// at `t1`: scanned at `t0 + (t1 − t0) k/SCAN` for k = 1 … `last`, then
/// bisected between the last point where it was false and the first where
/// it was true (`t1` if none) to the resolution of f64.
fn scan_and_bisect(t0: f64, t1: f64, last: usize, holds: impl Fn(f64) -> bool) -> f64 {
    let (mut lo, mut hi) = (t0, t1);
    for k in 1..=last {
        let t = t0 + (t1 - t0) * k as f64 / SCAN as f64;
        if holds(t) {
            hi = t;
            break;
        }
        lo = t;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if holds(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisect_first_finds_the_first_crossing() {
        let t = bisect_first(0.0, 1.0, |t| t >= 0.3141592653589793);
        assert!((t - 0.3141592653589793).abs() < 1e-15, "{t}");
        // Two crossings: the scan finds the first.
        let t = bisect_first(0.0, 1.0, |t| (0.2..0.3).contains(&t) || t > 0.9);
        assert!((t - 0.2).abs() < 1e-15, "{t}");
        assert!((bisect_first(1.0, 1.0, |_| true) - 1.0).abs() < 1e-15);
    }
}
