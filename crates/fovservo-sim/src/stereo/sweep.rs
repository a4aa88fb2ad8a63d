//! Stereo sweeps: starts over the 3-D safe set, one row a start, the same
//! summary as the planar sweeps ([`crate::sweep::Summary`]).
//!
//! * `random:N` — N starts uniform in the safe set (task space: rejection
//!   in the box around the triangulated prism; image space: uniform in the
//!   prism, triangulated), start i drawn from a generator seeded with
//!   (seed, i).
//! * `grid:N` — an n × n × n lattice over that box with n = ⌈∛N⌉; lattice
//!   point i is a start when it lies strictly inside.
//!
//! "Inside" also asks φ < 1 as computed: within ~1e-9 of a facet on the
//! prism's flat layer φ̃ rounds to 1, which no law can descend from.

use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::NavigationFunction;

use super::closed_loop::{StereoLoop, StereoRun, StereoStart};
use crate::closed_loop::Outcome;
use crate::noise::Gaussian;
use crate::sweep::{mix, opt_text, shield_text, Fields, Layout, Space, StartSpec};

/// The starts of a stereo sweep, by index.
pub struct StereoStarts {
    phi: StereoPullback,
    spec: StartSpec,
    lo: Vec3,
    hi: Vec3,
    side: usize,
}

impl StereoStarts {
    /// The starts of `spec` over the safe set of `phi`.
    pub fn new(phi: &StereoPullback, spec: StartSpec) -> Self {
        let nf = phi.image_nf();
        let rig = phi.rig();
        let (c, r) = (rig.columns(), rig.rows());
        let rho = nf.collar();
        // The prism's six corners: the column triangle × both row limits.
        let tri = [
            (c.min(), c.min() + rho),
            (c.min(), c.max()),
            (c.max() - rho, c.max()),
        ];
        let corners: Vec<Vec3> = tri
            .iter()
            .flat_map(|&(a, b)| [Vec3::new(a, b, r.min()), Vec3::new(a, b, r.max())])
            .collect();
        let pts: Vec<Vec3> = match spec.space {
            Space::Image => corners,
            Space::Task => corners.iter().filter_map(|y| rig.triangulate(*y).ok()).collect(),
        };
        let lo = pts.iter().fold(Vec3::repeat(f64::INFINITY), |a, p| a.inf(p));
        let hi = pts.iter().fold(Vec3::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
        let side = match spec.layout {
            Layout::Grid(n) => (n as f64).cbrt().ceil() as usize,
            Layout::Random(_) => 0,
        };
        Self {
            phi: *phi,
            spec,
            lo,
            hi,
            side,
        }
    }

    /// The number of candidate indices.
    pub fn count(&self) -> usize {
        match self.spec.layout {
            Layout::Grid(_) => self.side.pow(3),
            Layout::Random(n) => n,
        }
    }

    /// The start at a point of the box, if it is strictly inside.
    fn at(&self, p: Vec3) -> Option<Vec3> {
        let rig = self.phi.rig();
        let (x, y) = match self.spec.space {
            Space::Image => (rig.triangulate(p).ok()?, p),
            Space::Task => (p, rig.image(p).ok()?),
        };
        // Strictly inside, and inside as computed: on the flat layer next to
        // the boundary φ̃ rounds to 1 before the point reaches it, and such a
        // start is on the boundary for every law (E(0) = α, and 1 − φ = 0).
        let nf = self.phi.image_nf();
        let interior = nf.boundary_distance(&y) > 0.0 && nf.value(&y).is_ok_and(|v| v < 1.0);
        (interior && rig.visibility(x).is_ok()).then_some(x)
    }

    /// Start `i`.
    pub fn start(&self, i: usize) -> Option<StereoStart> {
        let mut g = Gaussian::new(mix(self.spec.seed, i as u64));
        let (lo, hi) = (self.lo, self.hi);
        let point = match self.spec.layout {
            Layout::Grid(_) => {
                let n = self.side;
                let u = Vec3::new(
                    ((i % n) as f64 + 0.5) / n as f64,
                    (((i / n) % n) as f64 + 0.5) / n as f64,
                    ((i / (n * n)) as f64 + 0.5) / n as f64,
                );
                self.at(lo + (hi - lo).component_mul(&u))?
            }
            Layout::Random(_) => (0..100_000).find_map(|_| {
                let u = Vec3::new(g.uniform(), g.uniform(), g.uniform());
                self.at(lo + (hi - lo).component_mul(&u))
            })?,
        };
        let velocity = if self.spec.max_speed > 0.0 {
            // Uniform direction on the sphere, uniform magnitude.
            let z = 2.0 * g.uniform() - 1.0;
            let a = 2.0 * std::f64::consts::PI * g.uniform();
            let s = (1.0 - z * z).max(0.0).sqrt();
            Vec3::new(s * a.cos(), s * a.sin(), z) * (self.spec.max_speed * g.uniform())
        } else {
            Vec3::zeros()
        };
        Some(StereoStart { point, velocity })
    }
}

/// One stereo start's result: a row of `starts.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoRow {
    /// Index of the start.
    pub index: usize,
    /// The start.
    pub start: StereoStart,
    /// Its image.
    pub image: Vec3,
    /// How it ended.
    pub outcome: Outcome,
    /// First time within the goal tolerance.
    pub time_to_converge: Option<f64>,
    /// When it ended \[s\].
    pub t_end: f64,
    /// Smallest image margin along the run.
    pub min_margin: f64,
    /// Smallest 1 − φ.
    pub min_one_minus_phi: Option<f64>,
    /// Path ratio.
    pub path_ratio: f64,
    /// Energy certificate at the start (NF second order).
    pub certificate_held: Option<bool>,
    /// The crossed limit.
    pub exit_limit: Option<&'static str>,
    /// ‖y − y*‖ at the end.
    pub final_image_error: f64,
    /// Shield: (frames, frames scaled, smallest factor), when it ran.
    pub shield: Option<crate::sweep::ShieldCounts>,
    /// Largest disagreement of the two measured rows \[px\] (sampled camera).
    pub max_row_disagreement_px: Option<f64>,
    /// Optimisation-based laws: infeasible or failed solves (not a CSV
    /// column; `fovservo compare` reports it per controller).
    pub failed_solves: usize,
}

impl StereoRow {
    /// The CSV header.
    pub const HEADER: &'static str = "index,x,y,z,vx,vy,vz,y1,y2,y3,outcome,time_to_converge,t_end,min_margin,min_one_minus_phi,path_ratio,certificate_held,exit_limit,final_image_error,shield_frames,shield_scaled,shield_min_factor,shield_energy_not_kept,shield_no_safe_command,max_row_disagreement_px";

    /// The row of a run.
    pub fn from_run(index: usize, start: StereoStart, image: Vec3, goal_image: Vec3, r: &StereoRun) -> Self {
        Self {
            index,
            start,
            image,
            outcome: r.outcome,
            time_to_converge: r.metrics.time_to_converge,
            t_end: r.last.t,
            min_margin: r
                .metrics
                .min_margins
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
            min_one_minus_phi: r.metrics.min_one_minus_phi,
            path_ratio: r.metrics.path_ratio,
            certificate_held: r.metrics.certificate.map(|c| c.holds()),
            exit_limit: r.exit.map(|e| e.limit.name()),
            final_image_error: (r.last.y - goal_image).norm(),
            shield: r.metrics.shield.map(crate::sweep::ShieldCounts::from_report),
            max_row_disagreement_px: r.metrics.max_row_disagreement_px,
            failed_solves: r.metrics.failed_solves,
        }
    }

    /// The row as one CSV line; floats round-trip exactly.
    pub fn to_csv(&self) -> String {
        let o = opt_text;
        let [sf, ss, sm, se, sn] = shield_text(self.shield);
        let (p, v, y) = (self.start.point, self.start.velocity, self.image);
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.index,
            p[0],
            p[1],
            p[2],
            v[0],
            v[1],
            v[2],
            y[0],
            y[1],
            y[2],
            self.outcome.as_str(),
            o(self.time_to_converge),
            self.t_end,
            self.min_margin,
            o(self.min_one_minus_phi),
            self.path_ratio,
            self.certificate_held.map(|b| b.to_string()).unwrap_or_default(),
            self.exit_limit.unwrap_or(""),
            self.final_image_error,
            sf,
            ss,
            sm,
            se,
            sn,
            o(self.max_row_disagreement_px),
        )
    }

    /// Parses a line written by [`StereoRow::to_csv`].
    ///
    /// # Errors
    /// A message naming the bad field.
    pub fn from_csv(line: &str) -> Result<Self, String> {
        let f = Fields::split(line, 25)?;
        let v3 =
            |i: usize| -> Result<Vec3, String> { Ok(Vec3::new(f.num(i)?, f.num(i + 1)?, f.num(i + 2)?)) };
        Ok(Self {
            index: f.count(0)?,
            start: StereoStart {
                point: v3(1)?,
                velocity: v3(4)?,
            },
            image: v3(7)?,
            outcome: f.outcome(10)?,
            time_to_converge: f.opt(11)?,
            t_end: f.num(12)?,
            min_margin: f.num(13)?,
            min_one_minus_phi: f.opt(14)?,
            path_ratio: f.num(15)?,
            certificate_held: f.flag(16)?,
            exit_limit: f.limit(17)?,
            final_image_error: f.num(18)?,
            shield: f.shield(19)?,
            max_row_disagreement_px: f.opt(24)?,
            failed_solves: 0,
        })
    }
}

crate::sweep::sweep_row_from_fields!(StereoRow);

/// Runs starts `range` of a stereo sweep in parallel (see
/// [`crate::sweep::run_indexed`]).
///
/// # Errors
/// The first start that cannot be run.
pub fn run(
    lp: &StereoLoop,
    starts: &StereoStarts,
    range: std::ops::Range<usize>,
    stop: &std::sync::atomic::AtomicBool,
    on_rows: impl FnMut(&[StereoRow], usize),
) -> Result<bool, String> {
    let goal_image = lp.truth.image_nf().goal();
    crate::sweep::run_indexed(
        range,
        stop,
        |i| {
            let Some(start) = starts.start(i) else {
                return Ok(None);
            };
            let image = lp.truth.rig().image(start.point).map_err(|e| e.to_string())?;
            let r = lp.run(start, &mut ()).map_err(|e| format!("start {i}: {e}"))?;
            Ok(Some(StereoRow::from_run(i, start, image, goal_image, &r)))
        },
        on_rows,
    )
}
