//! Numerical certification of a pulled-back NF, one for every rig: the
//! chain NF on a parallel rig (eq. 2.17), the box NF on a rig whose visible
//! set is a ray-corner quadrilateral (eq. 2.21, §2.3, Conjecture 2.1), the
//! prism NF on the rectified stereo pair.
//!
//! What is checked, on the NF's image domain (c is a diffeomorphism from
//! the visible set onto it, so critical points and flows carry over to task
//! space):
//!
//! 1. the Hessian at the goal is positive definite, in image and in task
//!    space (`∇²φ(x*) = Dcᵀ ∇²φ̃(y*) Dc`, Dc non-singular);
//! 2. φ̃ = 1 on the boundary: along rays from the goal to a lattice of
//!    points on the faces of the image box, the boundary is located by
//!    bisection and φ̃ is evaluated just inside it;
//! 3. no critical point but the goal: `‖∇φ̃‖/‖y − y*‖ > 0` on an n^N
//!    lattice, and Newton's method on `∇φ̃ = 0` from every lattice point
//!    finds no zero but the goal at least 1e-3 inside the boundary (on the
//!    edges of the domain ∇φ̃ may vanish too, where φ̃ = 1: boundary points,
//!    not critical points);
//! 4. gradient flows `ẏ = −∇φ̃` (normalised steps no longer than a tenth of
//!    the distance to the boundary) from uniform random starts all reach
//!    the goal without leaving the domain. These are the task-space flows
//!    `ẋ = −(DcᵀDc)⁻¹∇φ` of the image-metric controller.
//!
//! For a planar rig whose NF is the box NF, the hypotheses of Conjecture
//! 2.1 add the rig's own checks ([`RigChecks`]): the quadrilateral's corners
//! image to the box's corners, `det Dc` keeps one sign and `c⁻¹(c(x)) = x`
//! on the lattice.
//!
//! All of this is **evidence**, not proof: a lattice and finitely many
//! flows cannot exclude a critical point between lattice points whose basin
//! of Newton's method no lattice point enters, nor a saddle (flows avoid
//! saddles). The proofs are in docs/proofs.md; this is the numerical
//! cross-check of them and of rigs they do not cover.

use fovservo::stereo::StereoRig;
use fovservo::{BoxNf, CameraMap, NavigationFunction, Pullback, Rig, Vec2, VecN};
use rayon::prelude::*;

use crate::noise::Gaussian;
use crate::sweep::mix;

/// The largest |φ̃ − 1| accepted just inside the boundary. The point is
/// within 1e-15 of the ray's length of the boundary, so φ̃ differs from 1
/// there by up to that distance times ‖∇φ̃‖: ‖∇φ̃‖ is O(1) at a facet for
/// the affine-factor form and large where γ is small (1.5e-9 measured on
/// the prism with k = 4); an NF that is not 1 on its boundary misses by
/// O(1).
pub const BOUNDARY_TOLERANCE: f64 = 1e-6;

/// How much to check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Effort {
    /// Gradient flows from uniform random starts.
    pub flows: usize,
    /// Lattice points per axis for the gradient and Newton searches (and
    /// the rig's checks).
    pub grid: usize,
    /// Seed of the flow starts.
    pub seed: u64,
    /// Flow paths kept for plots (the first ones).
    pub keep_paths: usize,
}

impl Effort {
    /// The default effort for an N-dimensional domain: a 60² lattice in the
    /// plane, 40³ in space; 10 000 flows; 60 paths kept.
    pub fn default_for(n: usize) -> Self {
        Self {
            flows: 10_000,
            grid: if n <= 2 { 60 } else { 40 },
            seed: 1,
            keep_paths: 60,
        }
    }
}

/// Why a certificate could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CertifyError {
    /// The NF or its pullback could not be built.
    #[error("{0}")]
    Nf(#[from] fovservo::Error),
    /// The rig's visible set is not the quadrilateral the box NF needs.
    #[error("the visible set is not a ray-corner quadrilateral (Conjecture 2.1's hypotheses fail)")]
    NotQuadrilateral,
}

/// A rig's image box: the product of the cameras' limits, which contains
/// the NF's domain and whose faces hold its field-of-view facets.
pub trait ImageBox<const N: usize> {
    /// The box's lower and upper corners.
    fn image_box(&self) -> (VecN<N>, VecN<N>);
}

impl ImageBox<2> for Rig {
    fn image_box(&self) -> (Vec2, Vec2) {
        let [f1, f2] = self.fovs();
        (Vec2::new(f1.min(), f2.min()), Vec2::new(f1.max(), f2.max()))
    }
}

impl ImageBox<3> for StereoRig {
    fn image_box(&self) -> (VecN<3>, VecN<3>) {
        let (c, r) = (self.columns(), self.rows());
        (
            VecN::<3>::new(c.min(), c.min(), r.min()),
            VecN::<3>::new(c.max(), c.max(), r.max()),
        )
    }
}

/// Conjecture 2.1's checks of a planar rig under the box NF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigChecks {
    /// Largest distance of a corner's image from its box corner.
    pub corner_error: f64,
    /// Smallest and largest `det Dc` on the lattice (same sign when it
    /// holds).
    pub det_range: (f64, f64),
    /// Largest `‖c⁻¹(c(x)) − x‖` on the lattice.
    pub round_trip_error: f64,
}

impl RigChecks {
    /// Whether every check passed.
    pub fn holds(&self) -> bool {
        self.corner_error < 1e-6 && self.det_range.0 * self.det_range.1 > 0.0 && self.round_trip_error < 1e-8
    }
}

/// The numbers behind a certificate.
#[derive(Clone, PartialEq)]
pub struct NfCertificate<const N: usize> {
    /// Conjecture 2.1's checks (a planar rig under the box NF).
    pub rig: Option<RigChecks>,
    /// Smallest Hessian eigenvalue at the goal, image space.
    pub hessian_image: f64,
    /// Smallest Hessian eigenvalue at the goal, task space.
    pub hessian_task: f64,
    /// Largest |φ̃ − 1| just inside the located boundary.
    pub boundary_error: f64,
    /// Boundary points located.
    pub boundary_points: usize,
    /// Smallest `‖∇φ̃‖/‖y − y*‖` on the lattice.
    pub min_gradient_ratio: f64,
    /// Lattice points inside the domain.
    pub lattice_points: usize,
    /// Newton runs that converged to a critical point, and those not the
    /// goal.
    pub newton: (usize, usize),
    /// Flows run and flows that reached the goal.
    pub flows: (usize, usize),
    /// Flows that left the domain (must be 0).
    pub flows_left: usize,
    /// The longest flow \[steps\].
    pub max_flow_steps: usize,
    /// The first flows' paths in task space (for plots).
    pub paths: Vec<Vec<VecN<N>>>,
}

impl<const N: usize> std::fmt::Debug for NfCertificate<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The paths are for plots; the numbers are what a reader needs.
        f.debug_struct("NfCertificate")
            .field("rig", &self.rig)
            .field("hessian_image", &self.hessian_image)
            .field("hessian_task", &self.hessian_task)
            .field("boundary_error", &self.boundary_error)
            .field("min_gradient_ratio", &self.min_gradient_ratio)
            .field("newton", &self.newton)
            .field("flows", &self.flows)
            .field("flows_left", &self.flows_left)
            .finish_non_exhaustive()
    }
}

impl<const N: usize> NfCertificate<N> {
    /// Check 1: the Hessian at the goal is positive definite.
    pub fn hessian_holds(&self) -> bool {
        self.hessian_image > 0.0 && self.hessian_task > 0.0
    }

    /// Check 2: φ̃ = 1 on the boundary, to [`BOUNDARY_TOLERANCE`].
    pub fn boundary_holds(&self) -> bool {
        self.boundary_points > 0 && self.boundary_error < BOUNDARY_TOLERANCE
    }

    /// Check 3: no critical point but the goal was found.
    pub fn critical_points_hold(&self) -> bool {
        self.min_gradient_ratio > 0.0 && self.newton.1 == 0
    }

    /// Check 4: every flow reached the goal inside the domain.
    pub fn flows_hold(&self) -> bool {
        self.flows.0 > 0 && self.flows.0 == self.flows.1 && self.flows_left == 0
    }

    /// Whether every check passed.
    pub fn holds(&self) -> bool {
        self.rig.is_none_or(|r| r.holds())
            && self.hessian_holds()
            && self.boundary_holds()
            && self.critical_points_hold()
            && self.flows_hold()
    }
}

/// Certifies the box NF on a planar rig: Conjecture 2.1's checks
/// ([`RigChecks`]) and the NF's ([`certify`]). The NF may be in either form
/// (the paper's eq. 2.21 or the affine-factor form); its limits must be the
/// rig's FOVs.
///
/// # Errors
/// [`CertifyError::NotQuadrilateral`] when the hypotheses fail, or the
/// pullback's error (goal not seen).
pub fn certify_box(rig: &Rig, nf: BoxNf, effort: Effort) -> Result<NfCertificate<2>, CertifyError> {
    let phi = Pullback::new(*rig, nf)?;
    let checks = rig_checks(rig, effort.grid)?;
    let mut c = certify(&phi, effort);
    c.rig = Some(checks);
    Ok(c)
}

/// Conjecture 2.1's checks of a planar rig on a `grid`² lattice of its
/// image box.
///
/// # Errors
/// [`CertifyError::NotQuadrilateral`] when the visible set is not a
/// ray-corner quadrilateral.
pub fn rig_checks(rig: &Rig, grid: usize) -> Result<RigChecks, CertifyError> {
    let quad = rig
        .visible_set()
        .quadrilateral()
        .ok_or(CertifyError::NotQuadrilateral)?;
    let (lo, hi) = rig.image_box();
    let box_corners = [lo, Vec2::new(lo[0], hi[1]), hi, Vec2::new(hi[0], lo[1])];
    let corner_error = quad
        .iter()
        .zip(box_corners)
        .map(|(x, c)| rig.image(*x).map_or(f64::INFINITY, |y| (y - c).norm()))
        .fold(0.0, f64::max);
    let mut det_range = (f64::INFINITY, f64::NEG_INFINITY);
    let mut round_trip_error: f64 = 0.0;
    for y in lattice(lo, hi, grid) {
        let Ok(x) = rig.triangulate(y) else {
            round_trip_error = f64::INFINITY;
            continue;
        };
        let back = rig.image(x).map_or(f64::INFINITY, |yy| (yy - y).norm());
        round_trip_error = round_trip_error.max(back);
        let det = rig.det_jacobian(x).unwrap_or(f64::NAN);
        det_range = (det_range.0.min(det), det_range.1.max(det));
    }
    Ok(RigChecks {
        corner_error,
        det_range,
        round_trip_error,
    })
}

/// The cell centres of an n^N lattice of the box `[lo, hi]`.
fn lattice<const N: usize>(lo: VecN<N>, hi: VecN<N>, grid: usize) -> impl Iterator<Item = VecN<N>> {
    let n = grid.max(2);
    let count = (0..N).fold(1usize, |a, _| a.saturating_mul(n));
    (0..count).map(move |i| {
        let mut rest = i;
        VecN::<N>::from_fn(|d, _| {
            let k = rest % n;
            rest /= n;
            lo[d] + (hi[d] - lo[d]) * (k as f64 + 0.5) / n as f64
        })
    })
}

/// The cell centres of an m^(N−1) lattice of the box's face where
/// coordinate `axis` equals `value`.
fn face<const N: usize>(
    lo: VecN<N>,
    hi: VecN<N>,
    m: usize,
    axis: usize,
    value: f64,
) -> impl Iterator<Item = VecN<N>> {
    let count = (1..N).fold(1usize, |a, _| a.saturating_mul(m));
    (0..count).map(move |i| {
        let mut rest = i;
        VecN::<N>::from_fn(|d, _| {
            if d == axis {
                return value;
            }
            let k = rest % m;
            rest /= m;
            lo[d] + (hi[d] - lo[d]) * (k as f64 + 0.5) / m as f64
        })
    })
}

/// Whether `y` is strictly inside the NF's domain.
fn inside<const N: usize, F: NavigationFunction<N>>(nf: &F, y: &VecN<N>) -> bool {
    nf.check(y).is_ok() && nf.boundary_distance(y) > 0.0
}

/// Runs checks 1–4 of the module's list on any pulled-back NF. `rig` of
/// the result is `None` (see [`certify_box`]).
pub fn certify<const N: usize, F, C>(phi: &Pullback<F, C, N>, effort: Effort) -> NfCertificate<N>
where
    F: NavigationFunction<N> + Sync,
    C: CameraMap<N> + ImageBox<N> + Sync,
{
    let nf = phi.image_nf();
    let goal = nf.goal();
    let min_eig = |m| fovservo::math::min_symmetric_eigenvalue(&m);
    let hessian_image = nf.hessian(&goal).map_or(f64::NAN, min_eig);
    let hessian_task = phi.hessian(phi.goal_point()).map_or(f64::NAN, min_eig);
    let (lo, hi) = phi.rig().image_box();

    // 2. The boundary, along rays from the goal to the box's faces.
    let m = if N <= 2 { 2000 } else { 48 };
    let mut boundary_error: f64 = 0.0;
    let mut boundary_points = 0;
    for side_index in 0..2 * N {
        let (axis, upper) = (side_index / 2, side_index % 2 == 1);
        let side = if upper { hi[axis] } else { lo[axis] };
        for b in face(lo, hi, m, axis, side) {
            if let Some(y) = just_inside(nf, goal, b) {
                if let Ok(value) = nf.value(&y) {
                    boundary_error = boundary_error.max((value - 1.0).abs());
                    boundary_points += 1;
                }
            }
        }
    }

    // 3. The lattice: gradient ratio and Newton's method from every point.
    let points: Vec<VecN<N>> = lattice(lo, hi, effort.grid).filter(|y| inside(nf, y)).collect();
    let per_point: Vec<(f64, Option<bool>)> = points
        .par_iter()
        .map(|y| {
            let d = (y - goal).norm();
            let ratio = if d > 1e-9 {
                nf.gradient(y).map_or(f64::NAN, |g| g.norm() / d)
            } else {
                f64::INFINITY
            };
            (ratio, newton(nf, *y).map(|z| (z - goal).norm() > 1e-6))
        })
        .collect();
    let min_gradient_ratio = per_point.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let converged = per_point.iter().filter(|p| p.1.is_some()).count();
    let not_goal = per_point.iter().filter(|p| p.1 == Some(true)).count();

    // 4. Flows from uniform random starts in the domain.
    let starts: Vec<VecN<N>> = (0..effort.flows)
        .filter_map(|i| {
            let mut g = Gaussian::new(mix(effort.seed, i as u64));
            (0..10_000).find_map(|_| {
                let y = lo + (hi - lo).component_mul(&VecN::<N>::from_fn(|_, _| g.uniform()));
                inside(nf, &y).then_some(y)
            })
        })
        .collect();
    let results: Vec<Flow<N>> = starts
        .par_iter()
        .enumerate()
        .map(|(i, y)| flow(phi, *y, i < effort.keep_paths))
        .collect();
    let reached = results.iter().filter(|r| r.reached).count();
    let left = results.iter().filter(|r| r.left).count();
    let max_flow_steps = results.iter().map(|r| r.steps).max().unwrap_or(0);
    let paths = results
        .into_iter()
        .filter(|r| !r.path.is_empty())
        .map(|r| r.path)
        .collect();
    NfCertificate {
        rig: None,
        hessian_image,
        hessian_task,
        boundary_error,
        boundary_points,
        min_gradient_ratio,
        lattice_points: points.len(),
        newton: (converged, not_goal),
        flows: (starts.len(), reached),
        flows_left: left,
        max_flow_steps,
        paths,
    }
}

/// The point just inside the domain's boundary on the segment from the
/// goal (inside) to `b` (outside or on the boundary), by bisection to
/// within 1e-15 of the segment's length; `None` if `b` is inside.
fn just_inside<const N: usize, F: NavigationFunction<N>>(
    nf: &F,
    goal: VecN<N>,
    b: VecN<N>,
) -> Option<VecN<N>> {
    if inside(nf, &b) {
        return None;
    }
    let (mut t_in, mut t_out) = (0.0f64, 1.0f64);
    while t_out - t_in > 1e-15 {
        let t = 0.5 * (t_in + t_out);
        if inside(nf, &(goal + (b - goal) * t)) {
            t_in = t;
        } else {
            t_out = t;
        }
    }
    Some(goal + (b - goal) * t_in)
}

/// One gradient flow's result.
struct Flow<const N: usize> {
    reached: bool,
    left: bool,
    steps: usize,
    /// Every tenth point, in task space (when kept).
    path: Vec<VecN<N>>,
}

/// One gradient flow `ẏ = −∇φ̃` from `y`, in normalised steps no longer
/// than a tenth of the distance to the boundary nor than the distance to
/// the goal.
fn flow<const N: usize, F, C>(phi: &Pullback<F, C, N>, mut y: VecN<N>, keep: bool) -> Flow<N>
where
    F: NavigationFunction<N>,
    C: CameraMap<N>,
{
    const MAX_STEPS: usize = 50_000;
    let nf = phi.image_nf();
    let goal = nf.goal();
    let mut path = Vec::new();
    let end = |reached, left, steps, path| Flow {
        reached,
        left,
        steps,
        path,
    };
    for step in 0..MAX_STEPS {
        if keep && step % 10 == 0 {
            if let Ok(x) = phi.rig().triangulate(y) {
                path.push(x);
            }
        }
        if (y - goal).norm() < 1e-4 {
            if keep {
                path.push(phi.goal_point());
            }
            return end(true, false, step, path);
        }
        let Ok(g) = nf.gradient(&y) else {
            return end(false, true, step, path);
        };
        let n = g.norm();
        if n == 0.0 {
            return end(false, false, step, path);
        }
        let h = (1e-3f64)
            .min(0.1 * nf.boundary_distance(&y).max(1e-12))
            .min((y - goal).norm());
        y -= g * (h / n);
        if !inside(nf, &y) {
            return end(false, true, step, path);
        }
    }
    end(false, false, MAX_STEPS, path)
}

/// Newton's method on `∇φ̃ = 0` from `y`, damped to stay inside the
/// domain; the interior zero it converges to, if any. Runs that drift to
/// within [`EDGE`] of the boundary are dropped: where two facets meet,
/// ∇φ̃ may vanish, but those points are on the boundary (φ̃ = 1), not
/// critical points of the interior (docs/proofs.md says what this can
/// miss).
fn newton<const N: usize, F: NavigationFunction<N>>(nf: &F, mut y: VecN<N>) -> Option<VecN<N>> {
    const EDGE: f64 = 1e-3;
    for _ in 0..60 {
        if nf.boundary_distance(&y) < EDGE {
            return None;
        }
        let g = nf.gradient(&y).ok()?;
        if g.norm() == 0.0 {
            return Some(y);
        }
        let h = nf.hessian(&y).ok()?;
        let step = fovservo::math::solve(&h, g)?;
        // Converged: the Newton step (the distance to the zero it predicts)
        // is negligible. ‖∇φ̃‖ itself is no test: on the flat part near the
        // boundary it is below 1e-12 without being a zero.
        if step.norm() < 1e-10 {
            return Some(y);
        }
        let mut t = 1.0;
        let mut next = y - step * t;
        while !inside(nf, &next) && t > 1e-6 {
            t *= 0.5;
            next = y - step * t;
        }
        if !inside(nf, &next) {
            return None;
        }
        y = next;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_face_holds_its_side_and_m_to_the_n_minus_1_points() {
        let pts: Vec<VecN<3>> = face(VecN::<3>::zeros(), VecN::<3>::repeat(2.0), 5, 1, 2.0).collect();
        assert_eq!(pts.len(), 25);
        assert!(pts.iter().all(|p| p[1].to_bits() == 2.0f64.to_bits()
            && p[0] > 0.0
            && p[0] < 2.0
            && p[2] > 0.0
            && p[2] < 2.0));
    }

    #[test]
    fn the_lattice_visits_every_cell_centre_once() {
        let pts: Vec<VecN<3>> = lattice(VecN::<3>::zeros(), VecN::<3>::repeat(1.0), 4).collect();
        assert_eq!(pts.len(), 64);
        let mut keys: Vec<[i64; 3]> = pts
            .iter()
            .map(|p| [0, 1, 2].map(|d| (p[d] * 8.0).round() as i64))
            .collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), 64);
        assert!(keys
            .iter()
            .all(|k| k.iter().all(|&c| c % 2 == 1 && (1..8).contains(&c))));
    }
}
