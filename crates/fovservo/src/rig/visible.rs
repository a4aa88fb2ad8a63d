//! The visible set `V` of a rig (eq. 2.8) and the hypotheses of
//! Conjecture 2.1 (§2.3).
//!
//! Each camera sees the wedge `{a − y_min b ≥ 0, y_max b − a ≥ 0}` (which
//! implies `b ≥ 0`): two half-planes bounded by its two boundary rays. `V` is
//! the intersection of the four half-planes, a convex polygon, possibly
//! unbounded. It is computed by intersecting the four boundary lines pairwise
//! and with a large bounding square (10⁶ times the rig's size), keeping the
//! points that satisfy every constraint. Vertices on the bounding square mean
//! `V` is unbounded; its directions to infinity then form the
//! [`RecessionCone`], the intersection of the two cameras' cones of ray
//! directions.
//!
//! Conjecture 2.1 asks for:
//! 1. `V` compact ([`Hypothesis::compact`]);
//! 2. a quadrilateral whose every corner is one boundary ray of camera 1
//!    crossing one boundary ray of camera 2, all four combinations present
//!    ([`Hypothesis::ray_corner_quadrilateral`]);
//! 3. the line through both pinholes missing `V`
//!    ([`Hypothesis::baseline_misses`]); since
//!    `det Dc = ((x − p₁) × (x − p₂)) / (b₁² b₂²)`, this is exactly
//!    `det Dc ≠ 0` on `V`, and `c` is then injective there (two distinct rays
//!    of one camera meet a ray of the other at most once off that line).
//!
//! When all three hold, `c(V) = [y_min,y_max]₁ × [y_min,y_max]₂` and the box
//! NF (eq. 2.21) pulls back to an NF on `V` — **proven**, so for a rig that
//! passes these (exact) checks Conjecture 2.1 is a theorem: c is a local
//! diffeomorphism on `V` (det Dc ≠ 0) and injective (above); each side of `V`
//! lies on one boundary ray, along which the other camera's coordinate is a
//! Möbius function of the arc length with positive denominator, hence
//! monotone between its corner values `y_min` and `y_max`, so `∂V` maps onto
//! the box's boundary; `c(int V)` is then open and closed in the (connected)
//! open box, hence all of it. The full argument is in `docs/proofs.md`.

use crate::math::{cross, Real, Vec2};
use crate::rig::Rig;
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The most vertices the polygon can have (four FOV lines and the four sides
/// of the bounding square).
pub const MAX_VERTICES: usize = 8;

/// Which line a vertex lies on: `Ray { camera, limit }` is the boundary ray of
/// camera `camera` (1 or 2) at `y_min` (`limit = 0`) or `y_max` (`limit = 1`);
/// `Far` is the bounding square (a vertex "at infinity").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    /// A crossing of one boundary ray of camera 1 with one of camera 2:
    /// `limits = [camera-1 limit, camera-2 limit]`, 0 = `y_min`, 1 = `y_max`.
    RayCrossing {
        /// The FOV limit of each camera, 0 = `y_min`, 1 = `y_max`.
        limits: [usize; 2],
    },
    /// The apex of one camera's wedge: its pinhole (`camera` 1 or 2).
    Pinhole {
        /// Camera number.
        camera: usize,
    },
    /// A vertex on the bounding square: `V` is unbounded there.
    Far,
    /// Anything else (degenerate: several lines through one point).
    Degenerate,
}

/// The hypotheses of Conjecture 2.1, each `true` when it holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hypothesis {
    /// `V` is bounded and has non-empty interior.
    pub compact: bool,
    /// `V` is a quadrilateral whose corners are the four crossings of a
    /// camera-1 boundary ray with a camera-2 boundary ray.
    pub ray_corner_quadrilateral: bool,
    /// The line through both pinholes misses `V` (so `det Dc ≠ 0` on `V`).
    pub baseline_misses: bool,
}

impl Hypothesis {
    /// Whether all hypotheses hold.
    pub fn all(&self) -> bool {
        self.compact && self.ray_corner_quadrilateral && self.baseline_misses
    }
}

/// The directions in which an unbounded `V` goes to infinity: all directions
/// between `from` and `to` (counter-clockwise, unit vectors).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecessionCone {
    /// First bounding direction.
    pub from: Vec2,
    /// Second bounding direction (counter-clockwise from `from`).
    pub to: Vec2,
}

/// The visible set `V` of a rig as a convex polygon (vertices
/// counter-clockwise), with the Conjecture 2.1 hypotheses.
///
/// # Example
/// ```
/// use fovservo::{Fov, Rig};
/// let rig = Rig::orthogonal(1.0, Fov::new(-0.5, 0.5)?)?;
/// let v = rig.visible_set();
/// assert!(v.hypothesis().all());
/// assert_eq!(v.vertices().len(), 4);
/// let parallel = Rig::parallel(1.0, Fov::new(-0.5, 0.5)?)?.visible_set();
/// assert!(!parallel.hypothesis().compact);
/// assert!(parallel.recession_cone().is_some());
/// # Ok::<(), fovservo::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisibleSet {
    vertices: [Vec2; MAX_VERTICES],
    corners: [Corner; MAX_VERTICES],
    count: usize,
    recession: Option<RecessionCone>,
    hypothesis: Hypothesis,
    pinholes: [Vec2; 2],
}

/// A line `n·x + c = 0`; the constraint side is `n·x + c ≥ 0`. Lines 0..4 are
/// camera 1 (y_min, y_max) and camera 2 (y_min, y_max); 4..8 the far square.
#[derive(Clone, Copy)]
struct Line {
    n: Vec2,
    c: Real,
}

impl VisibleSet {
    pub(crate) fn of(rig: &Rig) -> Self {
        let pinholes = [rig.camera(0).pinhole(), rig.camera(1).pinhole()];
        let size = 1.0 + pinholes[0].norm() + pinholes[1].norm() + (pinholes[0] - pinholes[1]).norm();
        let far = 1e6 * size;
        let mut lines = [Line {
            n: Vec2::zeros(),
            c: 0.0,
        }; 8];
        for camera in 0..2 {
            for limit in 0..2 {
                let (n, c) = rig.camera(camera).fov_half_plane(limit);
                let norm = n.norm();
                lines[2 * camera + limit] = Line {
                    n: n / norm,
                    c: c / norm,
                };
            }
        }
        for (i, (nx, ny)) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
            .into_iter()
            .enumerate()
        {
            lines[4 + i] = Line {
                n: Vec2::new(nx, ny),
                c: far,
            };
        }
        let tol = 1e-9 * size;
        let inside = |x: Vec2| lines.iter().all(|l| l.n.dot(&x) + l.c >= -tol);

        // Candidate vertices: pairwise intersections that satisfy every constraint.
        let mut vertices = [Vec2::zeros(); MAX_VERTICES];
        let mut count = 0;
        for i in 0..lines.len() {
            for j in (i + 1)..lines.len() {
                let det = cross(lines[i].n, lines[j].n);
                if det.abs() < 1e-12 {
                    continue;
                }
                let x = Vec2::new(
                    -lines[i].c * lines[j].n[1] + lines[j].c * lines[i].n[1],
                    -lines[i].n[0] * lines[j].c + lines[j].n[0] * lines[i].c,
                ) / det;
                if !inside(x) || vertices[..count].iter().any(|v| (v - x).norm() <= 10.0 * tol) {
                    continue;
                }
                if count < MAX_VERTICES {
                    vertices[count] = x;
                    count += 1;
                }
            }
        }
        // Counter-clockwise order around the centroid.
        let centroid = vertices[..count].iter().fold(Vec2::zeros(), |a, v| a + v) / (count.max(1) as Real);
        vertices[..count].sort_unstable_by(|a, b| {
            let ta = (a - centroid)[1].atan2((a - centroid)[0]);
            let tb = (b - centroid)[1].atan2((b - centroid)[0]);
            ta.total_cmp(&tb)
        });
        let mut corners = [Corner::Degenerate; MAX_VERTICES];
        for k in 0..count {
            let x = vertices[k];
            let on: [bool; 8] =
                core::array::from_fn(|i| (lines[i].n.dot(&x) + lines[i].c).abs() <= 10.0 * tol);
            corners[k] = if on[4..].iter().any(|&b| b) {
                Corner::Far
            } else {
                let cam1: [bool; 2] = [on[0], on[1]];
                let cam2: [bool; 2] = [on[2], on[3]];
                match (cam1, cam2) {
                    ([true, true], [false, false]) => Corner::Pinhole { camera: 1 },
                    ([false, false], [true, true]) => Corner::Pinhole { camera: 2 },
                    ([a, b], [c, d]) if (a ^ b) && (c ^ d) => Corner::RayCrossing {
                        limits: [usize::from(b), usize::from(d)],
                    },
                    _ => Corner::Degenerate,
                }
            };
        }
        let area = polygon_area(&vertices[..count]);
        let bounded = count >= 3 && corners[..count].iter().all(|c| *c != Corner::Far);
        let compact = bounded && area > 1e-12 * size * size;
        let mut seen = [[false; 2]; 2];
        let mut all_crossings = count == 4;
        for c in &corners[..count] {
            match c {
                Corner::RayCrossing { limits } => seen[limits[0]][limits[1]] = true,
                _ => all_crossings = false,
            }
        }
        // Each crossing must be of the rays (in front of both cameras), not of
        // their backward extensions; a vertex in V has depth ≥ 0 in both, and
        // depth 0 only at a pinhole, which is not a ray crossing.
        let ray_corner_quadrilateral = compact && all_crossings && seen.iter().flatten().all(|&s| s);
        let axis = pinholes[1] - pinholes[0];
        let side = |x: &Vec2| cross(axis, x - pinholes[0]);
        let baseline_misses = count >= 3 && {
            let s0 = side(&vertices[0]);
            s0.abs() > tol
                && vertices[..count]
                    .iter()
                    .all(|v| side(v) * s0 > 0.0 && side(v).abs() > tol)
        };
        let recession = if bounded || count == 0 {
            None
        } else {
            recession_cone(rig)
        };
        Self {
            vertices,
            corners,
            count,
            recession,
            hypothesis: Hypothesis {
                compact,
                ray_corner_quadrilateral,
                baseline_misses,
            },
            pinholes,
        }
    }

    /// The vertices, counter-clockwise. For an unbounded set, the vertices
    /// marked [`Corner::Far`] lie on a square 10⁶ times the rig's size.
    pub fn vertices(&self) -> &[Vec2] {
        &self.vertices[..self.count]
    }

    /// What each vertex is (same order as [`VisibleSet::vertices`]).
    pub fn corners(&self) -> &[Corner] {
        &self.corners[..self.count]
    }

    /// Whether `V` is empty (the two wedges do not meet).
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Whether `V` is bounded.
    pub fn is_bounded(&self) -> bool {
        self.count > 0 && self.corners().iter().all(|c| *c != Corner::Far)
    }

    /// The area of the polygon (for an unbounded set, of its part inside the
    /// bounding square).
    pub fn area(&self) -> Real {
        polygon_area(self.vertices())
    }

    /// The directions to infinity, when `V` is unbounded.
    pub fn recession_cone(&self) -> Option<RecessionCone> {
        self.recession
    }

    /// The hypotheses of Conjecture 2.1.
    pub fn hypothesis(&self) -> Hypothesis {
        self.hypothesis
    }

    /// The two pinholes (camera 1 first).
    pub fn pinholes(&self) -> [Vec2; 2] {
        self.pinholes
    }

    /// The ray-crossing corners in the order (y_min, y_min), (y_min, y_max),
    /// (y_max, y_max), (y_max, y_min) of (camera 1, camera 2) limits, when
    /// [`Hypothesis::ray_corner_quadrilateral`] holds.
    pub fn quadrilateral(&self) -> Option<[Vec2; 4]> {
        if !self.hypothesis.ray_corner_quadrilateral {
            return None;
        }
        let order = [[0, 0], [0, 1], [1, 1], [1, 0]];
        let mut out = [Vec2::zeros(); 4];
        for (slot, want) in out.iter_mut().zip(order) {
            let k = self
                .corners()
                .iter()
                .position(|c| *c == Corner::RayCrossing { limits: want })?;
            *slot = self.vertices[k];
        }
        Some(out)
    }
}

fn polygon_area(v: &[Vec2]) -> Real {
    let n = v.len();
    if n < 3 {
        return 0.0;
    }
    0.5 * (0..n).map(|i| cross(v[i], v[(i + 1) % n])).sum::<Real>()
}

/// The intersection of the two cameras' cones of ray directions (each the
/// directions between its two boundary rays, less than a half-turn wide).
fn recession_cone(rig: &Rig) -> Option<RecessionCone> {
    let dirs: [[Vec2; 2]; 2] = core::array::from_fn(|i| {
        let cam = rig.camera(i);
        [
            cam.ray_direction(cam.fov.min()).normalize(),
            cam.ray_direction(cam.fov.max()).normalize(),
        ]
    });
    // A direction d lies in camera i's cone when it is between its two rays.
    let in_cone = |i: usize, d: Vec2| {
        let [a, b] = dirs[i];
        let (lo, hi) = if cross(a, b) >= 0.0 { (a, b) } else { (b, a) };
        cross(lo, d) >= -1e-12 && cross(d, hi) >= -1e-12
    };
    let mut found = [Vec2::zeros(); 4];
    let mut count = 0;
    for (i, cam_dirs) in dirs.iter().enumerate() {
        for &d in cam_dirs {
            if in_cone(1 - i, d) && !found[..count].iter().any(|f| (f - d).norm() < 1e-12) {
                found[count] = d;
                count += 1;
            }
        }
    }
    match count {
        0 => None,
        1 => Some(RecessionCone {
            from: found[0],
            to: found[0],
        }),
        _ => {
            let (a, b) = (found[0], found[1]);
            if cross(a, b) >= 0.0 {
                Some(RecessionCone { from: a, to: b })
            } else {
                Some(RecessionCone { from: b, to: a })
            }
        }
    }
}
