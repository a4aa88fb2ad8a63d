//! Whether a 2-link arm covers the safe set, checked exactly.
//!
//! The second-order law in joint space needs forward kinematics to be a
//! diffeomorphism from one elbow branch onto the safe set: every safe point
//! reachable, away from the singular configurations `q2 = 0, π` (straight
//! or folded elbow), inside the joint limits.
//!
//! # The safe set is a convex polygon
//! Each constraint of the NF's domain is a half-plane in task space: a
//! camera's image limit `y_i ≥ y_min` is `(r₀ − y_min r₁)·x + (t₀ − y_min t₁) ≥ 0`
//! in front of that camera (a line through its pinhole), and the collar of
//! the parallel rig `y2 − y1 ≥ ρ` is the line `x2 ≤ δ/ρ`. The safe set is
//! their intersection: a convex polygon whose vertices are the triangulated
//! corners of the image domain (the triangle `I_ρ` of eq. 2.15, or the box
//! of the box NF).
//!
//! # Reach, exactly
//! The distance `r = |x − p₀|` from the base is convex, so over the polygon
//! its maximum is at a vertex and its minimum is the point–polygon distance
//! (zero when the base is inside). The elbow angle depends on `r` alone and
//! monotonically, `cos q2 = (r² − l₁² − l₂²)/(2 l₁ l₂)`, so
//!
//! ```text
//! |sin q2| ≥ s  on the whole safe set  ⇔  r_lo ≤ d_min  and  d_max ≤ r_hi
//! r_lo = √(l₁² + l₂² − 2 l₁ l₂ cos a),  r_hi = √(l₁² + l₂² + 2 l₁ l₂ cos a),  a = asin s
//! ```
//!
//! and the range of q2 over the safe set is exact. The shoulder angle
//! `q1 = θ − elbow · β(q2)` (θ the bearing from the base, β the elbow's
//! offset) is bounded soundly: θ over the polygon spans the bearings of its
//! vertices (the base is outside it), β over the q2 range is bounded at the
//! ends and at its one interior extremum; the limits are checked against
//! that interval (sufficient; a polygon refused by it is said to be so).

use fovservo::Vec2;

use super::values::err;
use super::{Model, ScenarioError};
use crate::plant::Arm2;

/// The margin from the singular configurations: `|sin q2| ≥ SINGULAR_MARGIN`.
pub(crate) const SINGULAR_MARGIN: f64 = 0.05;

/// The safe set's vertices in task space, counter-clockwise or clockwise.
fn safe_polygon(model: &Model) -> Result<Vec<Vec2>, ScenarioError> {
    let (rig, corners): (_, Vec<Vec2>) = match model {
        Model::ParallelChain(p) => {
            let nf = p.image_nf();
            let (lo, hi) = nf.ends();
            let c = nf.collars();
            let (a, b) = (lo + c[0], hi - c[2]);
            (
                p.rig(),
                vec![Vec2::new(a, a + c[1]), Vec2::new(b - c[1], b), Vec2::new(a, b)],
            )
        }
        Model::RigBox(p) => {
            let (lo, hi) = (p.image_nf().lower(), p.image_nf().upper());
            (
                p.rig(),
                vec![
                    Vec2::new(lo[0], lo[1]),
                    Vec2::new(hi[0], lo[1]),
                    Vec2::new(hi[0], hi[1]),
                    Vec2::new(lo[0], hi[1]),
                ],
            )
        }
        Model::ImageChain(_) => return Ok(Vec::new()),
    };
    corners
        .iter()
        .map(|y| {
            rig.triangulate(*y).map_err(|e| {
                err(
                    "rig",
                    format!(
                        "the safe set's corner at image ({}, {}) does not triangulate: {e}",
                        y[0], y[1]
                    ),
                )
            })
        })
        .collect()
}

/// The distance from `p` to the segment `[a, b]`.
fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let ab = b - a;
    let t = if ab.norm_squared() > 0.0 {
        ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// The smallest and largest distance from `p` to the convex polygon (0 when
/// `p` is inside).
pub(crate) fn distance_range(p: Vec2, vertices: &[Vec2]) -> (f64, f64) {
    let n = vertices.len();
    let cross = |a: Vec2, b: Vec2| a[0] * b[1] - a[1] * b[0];
    let sides: Vec<f64> = (0..n)
        .map(|i| cross(vertices[(i + 1) % n] - vertices[i], p - vertices[i]))
        .collect();
    let inside = sides.iter().all(|&s| s >= 0.0) || sides.iter().all(|&s| s <= 0.0);
    let d_min = if inside {
        0.0
    } else {
        (0..n)
            .map(|i| segment_distance(p, vertices[i], vertices[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    };
    let d_max = vertices.iter().map(|v| (v - p).norm()).fold(0.0, f64::max);
    (d_min, d_max)
}

/// `r(q2) = |fk − p₀|` for the elbow angle's cosine `c`.
fn reach(l1: f64, l2: f64, c: f64) -> f64 {
    (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * c).max(0.0).sqrt()
}

/// The elbow's offset `β(q2) = atan2(l₂ sin q2, l₁ + l₂ cos q2)` for
/// `q2 ∈ [0, π]`.
fn elbow_offset(l1: f64, l2: f64, q2: f64) -> f64 {
    (l2 * q2.sin()).atan2(l1 + l2 * q2.cos())
}

/// Checks that the arm covers the safe set on one elbow branch, away from
/// its singularities and inside its joint limits (see the module docs).
pub(crate) fn check_arm(arm: &Arm2, model: &Model) -> Result<(), ScenarioError> {
    let vertices = safe_polygon(model)?;
    if vertices.is_empty() {
        return Ok(());
    }
    let [l1, l2] = arm.links;
    let base = arm.base_point();
    let (d_min, d_max) = distance_range(base, &vertices);
    let cos_a = (1.0 - SINGULAR_MARGIN * SINGULAR_MARGIN).sqrt();
    let (r_lo, r_hi) = (reach(l1, l2, -cos_a), reach(l1, l2, cos_a));
    let (inner, outer) = ((l1 - l2).abs(), l1 + l2);
    if d_min < r_lo || d_max > r_hi {
        let where_base = if d_min == 0.0 {
            format!("the base ({:.3}, {:.3}) is inside the safe set", base[0], base[1])
        } else {
            format!(
                "the safe set lies {d_min:.3} to {d_max:.3} m from the base ({:.3}, {:.3})",
                base[0], base[1]
            )
        };
        return Err(err(
            if d_min < r_lo { "plant.base" } else { "plant.links" },
            format!(
                "the arm does not cover the safe set away from its singularities: {where_base}, but the arm \
                 (links {l1} and {l2} m) reaches {inner:.3} to {outer:.3} m, and {r_lo:.3} to {r_hi:.3} m with \
                 |sin q2| ≥ {SINGULAR_MARGIN} (elbow neither straight nor folded); move plant.base or change \
                 plant.links so that every safe point is {r_lo:.3} to {r_hi:.3} m from the base"
            ),
        ));
    }
    let Some(limits) = arm.joint_limits else {
        return Ok(());
    };
    // q2: exact, monotone in r.
    let q2_of = |r: f64| {
        ((r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2))
            .clamp(-1.0, 1.0)
            .acos()
    };
    let (q2_near, q2_far) = (q2_of(d_min), q2_of(d_max));
    let s = arm.elbow.signum();
    let (q2_lo, q2_hi) = if s > 0.0 {
        (q2_far, q2_near)
    } else {
        (-q2_near, -q2_far)
    };
    if q2_lo < limits[1][0] || q2_hi > limits[1][1] {
        return Err(err(
            "plant.joint_limits",
            format!(
                "the safe set needs the elbow q2 over [{q2_lo:.4}, {q2_hi:.4}] rad, outside its limits [{}, {}]",
                limits[1][0], limits[1][1]
            ),
        ));
    }
    // q1: a sound bound from the vertices' bearings and the elbow offset's range.
    let rotation = arm.base.rotation().transpose();
    let bearing = |v: &Vec2| {
        let d = rotation * (v - base);
        d[1].atan2(d[0])
    };
    let first = bearing(&vertices[0]);
    let unwrap = |t: f64| {
        first + (t - first + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    let (theta_lo, theta_hi) = vertices
        .iter()
        .map(|v| unwrap(bearing(v)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), t| {
            (a.min(t), b.max(t))
        });
    let (e_lo, e_hi) = (q2_far.min(q2_near), q2_far.max(q2_near));
    let mut betas = vec![elbow_offset(l1, l2, e_lo), elbow_offset(l1, l2, e_hi)];
    if l1 > l2 {
        let peak = (-l2 / l1).acos();
        if e_lo < peak && peak < e_hi {
            betas.push(elbow_offset(l1, l2, peak));
        }
    }
    let (beta_lo, beta_hi) = betas
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &t| {
            (a.min(t), b.max(t))
        });
    let (mut q1_lo, mut q1_hi) = if s > 0.0 {
        (theta_lo - beta_hi, theta_hi - beta_lo)
    } else {
        (theta_lo + beta_lo, theta_hi + beta_hi)
    };
    // Into (−π, π] as the arm reports q1.
    let shift = ((q1_lo + q1_hi) * 0.5 / std::f64::consts::TAU).round() * std::f64::consts::TAU;
    q1_lo -= shift;
    q1_hi -= shift;
    if q1_lo < limits[0][0] || q1_hi > limits[0][1] {
        return Err(err(
            "plant.joint_limits",
            format!(
                "the safe set may need the shoulder q1 over [{q1_lo:.4}, {q1_hi:.4}] rad (a sound bound from \
                 the safe set's corners), outside its limits [{}, {}]; widen the limits or move plant.base",
                limits[0][0], limits[0][1]
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distances from hand-computed geometry (exact up to rounding).
    const TIGHT: f64 = 1e-12;

    #[test]
    fn distance_to_a_square_is_exact() {
        let square = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        let (d_min, d_max) = distance_range(Vec2::new(0.5, 0.5), &square);
        assert!(d_min.abs() < TIGHT && (d_max - 0.5f64.hypot(0.5)).abs() < TIGHT);
        let (d_min, d_max) = distance_range(Vec2::new(2.0, 0.5), &square);
        assert!((d_min - 1.0).abs() < TIGHT && (d_max - 2.0f64.hypot(0.5)).abs() < TIGHT);
        let (d_min, _) = distance_range(Vec2::new(-3.0, -4.0), &square);
        assert!((d_min - 5.0).abs() < TIGHT);
    }
}
