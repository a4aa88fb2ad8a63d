//! Numerical certification of the pulled-back box NF on a general rig
//! (§2.3, Conjecture 2.1).
//!
//! When a rig satisfies the hypotheses (see `fovservo::rig::VisibleSet`), the
//! box NF (eq. 2.21) on `[y_min,y_max]₁ × [y_min,y_max]₂` pulls back to an NF
//! on the visible set. The certificate checks, numerically:
//!
//! 1. `c(V)` is the whole box: the quadrilateral's corners image to the box's
//!    corners;
//! 2. `c` is a diffeomorphism there: `det Dc` keeps one sign and
//!    `c⁻¹(c(x)) = x` on an n × n grid of the box;
//! 3. the only critical point of φ = φ̃ ∘ c is the goal: ‖∇φ‖ > 0 on the grid
//!    away from the goal, and Newton iterations on ∇φ from every grid point
//!    that converge, converge to the goal;
//! 4. descent flows from a grid of starts all reach the goal and never leave
//!    the view (`ẋ = −(DcᵀDc)⁻¹∇φ`, so that the image follows the gradient
//!    flow `ẏ = −∇φ̃`; same critical points as `ẋ = −∇φ`, without its crawl
//!    where depth is weakly observable).

use fovservo::{BoxNf, Mat2, Pullback, Rig, Vec2};

use crate::closed_loop::{CameraModel, ClosedLoop, Law, Outcome, Settings, Start};
use crate::plant::Plant;

/// The numbers behind a certificate.
#[derive(Clone, PartialEq)]
pub struct Certificate {
    /// Largest distance of a corner's image from its box corner.
    pub corner_error: f64,
    /// Smallest and largest `det Dc` on the grid (same sign when it holds).
    pub det_range: (f64, f64),
    /// Largest `‖c⁻¹(c(x)) − x‖` on the grid.
    pub round_trip_error: f64,
    /// Smallest `‖∇φ‖ / ‖y − y*‖` on the grid away from the goal.
    pub min_gradient_ratio: f64,
    /// Newton runs that converged to a critical point, and how many of those
    /// were not the goal.
    pub newton: (usize, usize),
    /// Flows run and flows that reached the goal.
    pub flows: (usize, usize),
    /// Flow trajectories (for plots), one per start.
    pub paths: Vec<Vec<Vec2>>,
}

impl std::fmt::Debug for Certificate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // The paths are for plots; the numbers are what a reader needs.
        f.debug_struct("Certificate")
            .field("corner_error", &self.corner_error)
            .field("det_range", &self.det_range)
            .field("round_trip_error", &self.round_trip_error)
            .field("min_gradient_ratio", &self.min_gradient_ratio)
            .field("newton", &self.newton)
            .field("flows", &self.flows)
            .finish_non_exhaustive()
    }
}

impl Certificate {
    /// Whether every check passed.
    pub fn holds(&self) -> bool {
        self.corner_error < 1e-6
            && self.det_range.0 * self.det_range.1 > 0.0
            && self.round_trip_error < 1e-8
            && self.min_gradient_ratio > 0.0
            && self.newton.1 == 0
            && self.flows.0 == self.flows.1
    }
}

/// Certifies the box NF with gain K and goal `y*` on `rig` (the hypotheses
/// must hold; see [`fovservo::rig::Hypothesis`]). `grid` points a side for
/// the checks, `flows` a side for the flow starts.
///
/// # Errors
/// A message when the NF cannot be built (goal outside the box, K not SPD)
/// or the quadrilateral is missing.
pub fn certify(rig: &Rig, gain: Mat2, goal: Vec2, grid: usize, flows: usize) -> Result<Certificate, String> {
    let [f1, f2] = rig.fovs();
    let nf = BoxNf::new([f1.min(), f2.min()], [f1.max(), f2.max()], gain, goal).map_err(|e| e.to_string())?;
    certify_nf(rig, nf, grid, flows)
}

/// [`certify`] for a given box NF on `rig`, in either form (the paper's
/// eq. 2.21 or the affine-factor form, `fovservo::Form`); its limits must be
/// the rig's FOVs.
///
/// # Errors
/// As [`certify`].
pub fn certify_nf(rig: &Rig, nf: BoxNf, grid: usize, flows: usize) -> Result<Certificate, String> {
    let [f1, f2] = rig.fovs();
    let goal = fovservo::NavigationFunction::goal(&nf);
    let phi = Pullback::new(*rig, nf).map_err(|e| e.to_string())?;
    let quad = rig
        .visible_set()
        .quadrilateral()
        .ok_or("the visible set is not a ray-corner quadrilateral")?;
    let box_corners = [
        Vec2::new(f1.min(), f2.min()),
        Vec2::new(f1.min(), f2.max()),
        Vec2::new(f1.max(), f2.max()),
        Vec2::new(f1.max(), f2.min()),
    ];
    let corner_error = quad
        .iter()
        .zip(box_corners)
        .map(|(x, c)| rig.image(*x).map_or(f64::INFINITY, |y| (y - c).norm()))
        .fold(0.0, f64::max);
    let at = |i: usize, j: usize, n: usize| {
        // Interior points of the box (cell centres).
        Vec2::new(
            f1.min() + f1.width() * (i as f64 + 0.5) / n as f64,
            f2.min() + f2.width() * (j as f64 + 0.5) / n as f64,
        )
    };
    let mut det_range = (f64::INFINITY, f64::NEG_INFINITY);
    let mut round_trip_error: f64 = 0.0;
    let mut min_gradient_ratio = f64::INFINITY;
    let mut newton = (0, 0);
    let x_goal = phi.goal_point();
    for i in 0..grid {
        for j in 0..grid {
            let y = at(i, j, grid);
            let Ok(x) = rig.triangulate(y) else {
                round_trip_error = f64::INFINITY;
                continue;
            };
            let back = rig.image(x).map_or(f64::INFINITY, |yy| (yy - y).norm());
            round_trip_error = round_trip_error.max(back);
            let det = rig.det_jacobian(x).unwrap_or(f64::NAN);
            det_range = (det_range.0.min(det), det_range.1.max(det));
            if let Ok(g) = phi.gradient(x) {
                let d = (y - goal).norm();
                if d > 1e-9 {
                    min_gradient_ratio = min_gradient_ratio.min(g.norm() / d);
                }
            }
            // Newton on ∇φ = 0 from here.
            let mut z = x;
            for _ in 0..50 {
                let (Ok(g), Ok(h)) = (phi.gradient(z), phi.hessian(z)) else {
                    break;
                };
                let Some(step) = fovservo::math::solve2(&h, g) else {
                    break;
                };
                z -= step;
                if step.norm() < 1e-13 * (1.0 + z.norm()) {
                    // A limit within 1e-3 of the boundary is a boundary
                    // point, not an interior critical point: the affine
                    // form's ∇φ̃ vanishes at the box's corners, where φ̃ = 1
                    // (the paper's form excludes the corners). Dropped, as
                    // the stereo certifier does; docs/proofs.md says what
                    // this can miss.
                    if rig.image(z).map_or(true, |y| {
                        fovservo::NavigationFunction::boundary_distance(&nf, &y) < 1e-3
                    }) {
                        break;
                    }
                    newton.0 += 1;
                    if (z - x_goal).norm() > 1e-6 {
                        newton.1 += 1;
                    }
                    break;
                }
            }
        }
    }
    // Descent flows ẋ = −(DcᵀDc)⁻¹∇φ: the image follows ẏ = −∇φ̃, the
    // image-space gradient flow. Any positive definite metric has the same
    // critical points and the same invariance; the task-space gradient flow
    // (M = I) can crawl where depth is weakly observable.
    let lp = ClosedLoop {
        truth: phi,
        controller: phi,
        plant: Plant::Kinematic,
        law: Law::NfFirst(
            fovservo::FirstOrder::new(1.0, fovservo::Metric::Image, None).map_err(|e| e.to_string())?,
        ),
        camera: CameraModel::default(),
        settings: Settings {
            t_end: 60.0,
            sample_dt: 0.1,
            ..Settings::default()
        },
        shield: None,
    };
    let mut reached = 0;
    let mut paths = Vec::new();
    for i in 0..flows {
        for j in 0..flows {
            let y = f1.min() + f1.width() * (0.02 + 0.96 * i as f64 / (flows - 1).max(1) as f64);
            let y2 = f2.min() + f2.width() * (0.02 + 0.96 * j as f64 / (flows - 1).max(1) as f64);
            let Ok(x) = rig.triangulate(Vec2::new(y, y2)) else {
                continue;
            };
            let mut trace: Vec<crate::Sample> = Vec::new();
            let r = lp
                .run(
                    Start {
                        point: x,
                        velocity: Vec2::zeros(),
                    },
                    &mut trace,
                )
                .map_err(|e| e.to_string())?;
            if r.outcome == Outcome::Converged {
                reached += 1;
            }
            paths.push(trace.iter().map(|s| s.x).collect());
        }
    }
    Ok(Certificate {
        corner_error,
        det_range,
        round_trip_error,
        min_gradient_ratio,
        newton,
        flows: (paths.len(), reached),
        paths,
    })
}
