//! Numerical certification of the prism NF (3-D stereo).
//!
//! The prism NF (`fovservo::stereo::PrismNf`) extends Prop. 2.1's chain form
//! to the product `I_ρ × [v_min, v_max]`; that its only critical point is
//! the goal is checked here rather than proved:
//!
//! 1. the Hessian at the goal is positive definite, in image and in task
//!    space (`∇²φ(X*) = Dcᵀ ∇²φ̃ Dc`, det Dc = δ/Z⁴ > 0);
//! 2. φ̃ = 1 on the boundary: sampled points of all five facets;
//! 3. no other critical point: `‖∇φ̃‖/‖y − y*‖ > 0` on an n³ lattice, and
//!    Newton's method on `∇φ̃ = 0` from every lattice point finds no zero
//!    but the goal at least 1e-3 inside the boundary (on the prism's edges
//!    ∇φ̃ = 0 too, but φ̃ = 1 there: boundary points, not critical points);
//! 4. gradient flows `ẏ = −∇φ̃` (normalised steps no longer than a tenth of
//!    the distance to the boundary) from uniform random starts all reach
//!    the goal without leaving the prism. Since c is a diffeomorphism with
//!    positive Jacobian determinant, these are the task-space flows
//!    `Ẋ = −(DcᵀDc)⁻¹∇φ` of the image-metric controller.

use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::NavigationFunction;
use rayon::prelude::*;

use crate::noise::Gaussian;
use crate::sweep::mix;

/// How much to check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Effort {
    /// Gradient flows from random starts.
    pub flows: usize,
    /// Lattice points per axis for the gradient and Newton searches.
    pub grid: usize,
    /// Seed of the flow starts.
    pub seed: u64,
    /// Flow paths kept for plots.
    pub keep_paths: usize,
}

impl Default for Effort {
    fn default() -> Self {
        Self {
            flows: 10_000,
            grid: 40,
            seed: 1,
            keep_paths: 60,
        }
    }
}

/// The numbers behind the certificate.
#[derive(Clone, PartialEq)]
pub struct PrismCertificate {
    /// Smallest Hessian eigenvalue at the goal, image space.
    pub hessian_image: f64,
    /// Smallest Hessian eigenvalue at the goal, task space.
    pub hessian_task: f64,
    /// Largest |φ̃ − 1| over sampled facet points.
    pub boundary_error: f64,
    /// Facet points sampled.
    pub boundary_points: usize,
    /// Smallest `‖∇φ̃‖/‖y − y*‖` on the lattice.
    pub min_gradient_ratio: f64,
    /// Lattice points inside the prism.
    pub lattice_points: usize,
    /// Newton runs that converged to a critical point, and those not the goal.
    pub newton: (usize, usize),
    /// Flows run and flows that reached the goal.
    pub flows: (usize, usize),
    /// Flows that left the prism (must be 0).
    pub flows_left: usize,
    /// The longest flow \[steps\].
    pub max_flow_steps: usize,
    /// Some flow paths, in task space (for plots).
    pub paths: Vec<Vec<Vec3>>,
}

impl std::fmt::Debug for PrismCertificate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PrismCertificate")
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

impl PrismCertificate {
    /// Whether every check passed.
    pub fn holds(&self) -> bool {
        self.hessian_image > 0.0
            && self.hessian_task > 0.0
            && self.boundary_error < 1e-9
            && self.min_gradient_ratio > 0.0
            && self.newton.1 == 0
            && self.flows.0 > 0
            && self.flows.0 == self.flows.1
            && self.flows_left == 0
    }
}

/// The prism's bounding box in image space.
fn image_box(phi: &StereoPullback) -> (Vec3, Vec3) {
    let (c, r) = (phi.rig().columns(), phi.rig().rows());
    (
        Vec3::new(c.min(), c.min(), r.min()),
        Vec3::new(c.max(), c.max(), r.max()),
    )
}

fn inside(phi: &StereoPullback, y: &Vec3) -> bool {
    let nf = phi.image_nf();
    nf.check(y).is_ok() && nf.boundary_distance(y) > 0.0
}

/// One gradient flow from `y`: (reached, left, steps, path of sampled points).
fn flow(phi: &StereoPullback, mut y: Vec3, keep: bool) -> (bool, bool, usize, Vec<Vec3>) {
    let nf = phi.image_nf();
    let goal = nf.goal();
    let mut path = Vec::new();
    for step in 0..50_000 {
        if keep && step % 10 == 0 {
            if let Ok(x) = phi.rig().triangulate(y) {
                path.push(x);
            }
        }
        if (y - goal).norm() < 1e-4 {
            return (true, false, step, path);
        }
        let Ok(g) = nf.gradient(&y) else {
            return (false, true, step, path);
        };
        let n = g.norm();
        if n == 0.0 {
            return (false, false, step, path);
        }
        let h = (1e-3f64)
            .min(0.1 * nf.boundary_distance(&y).max(1e-12))
            .min((y - goal).norm());
        y -= g * (h / n);
        if !inside(phi, &y) {
            return (false, true, step, path);
        }
    }
    (false, false, 50_000, path)
}

/// Runs the certification.
pub fn certify(phi: &StereoPullback, effort: Effort) -> PrismCertificate {
    let nf = phi.image_nf();
    let goal = nf.goal();
    let min_eig = |m| fovservo::math::min_symmetric_eigenvalue(&m);
    let hessian_image = nf.hessian(&goal).map_or(f64::NAN, min_eig);
    let hessian_task = phi.hessian(phi.goal_point()).map_or(f64::NAN, min_eig);
    let (lo, hi) = image_box(phi);

    // 2. The facets: points of the box faces and the collar plane that lie on
    // the closed prism, nudged onto it exactly by construction.
    let (c, r, rho) = (phi.rig().columns(), phi.rig().rows(), nf.collar());
    let mut boundary_error: f64 = 0.0;
    let mut boundary_points = 0;
    let m = 24;
    for i in 0..=m {
        for j in 0..=m {
            let (s, t) = (i as f64 / m as f64, j as f64 / m as f64);
            let u = c.min() + (c.max() - c.min()) * s;
            let v = r.min() + (r.max() - r.min()) * t;
            let candidates = [
                Vec3::new(c.min(), u, v),
                Vec3::new(u, c.max(), v),
                Vec3::new(u, u + rho, v),
                Vec3::new(
                    u,
                    (u + rho).max(c.min() + rho) + (c.max() - u - rho).max(0.0) * t,
                    r.min(),
                ),
                Vec3::new(
                    u,
                    (u + rho).max(c.min() + rho) + (c.max() - u - rho).max(0.0) * t,
                    r.max(),
                ),
            ];
            for y in candidates {
                if y[0] < c.min() || y[1] > c.max() || y[1] - y[0] < rho - 1e-12 {
                    continue;
                }
                if let Ok(value) = nf.value(&y) {
                    boundary_error = boundary_error.max((value - 1.0).abs());
                    boundary_points += 1;
                }
            }
        }
    }

    // 3. Lattice: gradient ratio and Newton's method from every point.
    let n = effort.grid.max(2);
    let lattice: Vec<Vec3> = (0..n * n * n)
        .map(|i| {
            let f = |k: usize| (k as f64 + 0.5) / n as f64;
            lo + (hi - lo).component_mul(&Vec3::new(f(i % n), f((i / n) % n), f(i / (n * n))))
        })
        .filter(|y| inside(phi, y))
        .collect();
    let per_point: Vec<(f64, Option<bool>)> = lattice
        .par_iter()
        .map(|y| {
            let d = (y - goal).norm();
            let ratio = if d > 1e-9 {
                nf.gradient(y).map_or(f64::NAN, |g| g.norm() / d)
            } else {
                f64::INFINITY
            };
            (ratio, newton(phi, *y).map(|z| (z - goal).norm() > 1e-6))
        })
        .collect();
    let min_gradient_ratio = per_point.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    let converged = per_point.iter().filter(|p| p.1.is_some()).count();
    let not_goal = per_point.iter().filter(|p| p.1 == Some(true)).count();

    // 4. Flows from uniform random starts in the prism.
    let starts: Vec<Vec3> = (0..effort.flows)
        .filter_map(|i| {
            let mut g = Gaussian::new(mix(effort.seed, i as u64));
            (0..10_000).find_map(|_| {
                let y = lo + (hi - lo).component_mul(&Vec3::new(g.uniform(), g.uniform(), g.uniform()));
                inside(phi, &y).then_some(y)
            })
        })
        .collect();
    let results: Vec<(bool, bool, usize, Vec<Vec3>)> = starts
        .par_iter()
        .enumerate()
        .map(|(i, y)| flow(phi, *y, i < effort.keep_paths))
        .collect();
    let reached = results.iter().filter(|r| r.0).count();
    let left = results.iter().filter(|r| r.1).count();
    let max_flow_steps = results.iter().map(|r| r.2).max().unwrap_or(0);
    let paths = results
        .into_iter()
        .filter(|r| !r.3.is_empty())
        .map(|r| r.3)
        .collect();
    PrismCertificate {
        hessian_image,
        hessian_task,
        boundary_error,
        boundary_points,
        min_gradient_ratio,
        lattice_points: lattice.len(),
        newton: (converged, not_goal),
        flows: (starts.len(), reached),
        flows_left: left,
        max_flow_steps,
        paths,
    }
}

/// Newton's method on `∇φ̃ = 0` from `y`, damped to stay inside the prism;
/// the interior zero it converges to, if any. Runs that drift to within
/// [`EDGE`] of the boundary are dropped: on the prism's edges two facets
/// vanish, ∇β = 0 and with it ∇φ̃, but those points are on the boundary
/// (φ̃ = 1), not critical points of the interior.
fn newton(phi: &StereoPullback, mut y: Vec3) -> Option<Vec3> {
    const EDGE: f64 = 1e-3;
    let nf = phi.image_nf();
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
        while !inside(phi, &next) && t > 1e-6 {
            t *= 0.5;
            next = y - step * t;
        }
        if !inside(phi, &next) {
            return None;
        }
        y = next;
    }
    None
}
