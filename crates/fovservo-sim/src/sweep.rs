//! Basin-of-attraction sweeps: many starts over the safe set, each run to
//! its end, summarised without keeping the runs.
//!
//! Starts are a pure function of their index (and the seed), so a sweep can
//! be cut into shards that run anywhere and merge into exactly the result of
//! the whole: the summary is a fold over rows in index order, and rows
//! round-trip through their CSV form bit for bit.
//!
//! * `random:N` — N starts, start i drawn uniformly in the safe set (task or
//!   image space) by rejection from a generator seeded with (seed, i).
//! * `grid:N` — an n × n lattice over the safe set's bounding box with
//!   n = ⌈√N⌉; lattice point i is a start when it lies strictly inside.
//!
//! With `max_speed > 0`, each start gets a velocity of uniform direction and
//! uniform magnitude in [0, max_speed].

use std::sync::atomic::{AtomicBool, Ordering};

use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::{NavigationFunction, Vec2, VecN};
use rayon::prelude::*;

use crate::closed_loop::{FailureKind, Outcome, RunError, RunResult, Start};
use crate::noise::Gaussian;
use crate::scenario::{AnyLoop, Model, StereoLoop};

/// How starts are spread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// A lattice of about N points.
    Grid(usize),
    /// N uniform random points.
    Random(usize),
}

/// Where starts are uniform.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Space {
    /// Uniform in task space over the safe set D.
    Task,
    /// Uniform in image space over the safe image set, triangulated.
    Image,
}

/// A sweep's starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartSpec {
    /// Grid or random.
    pub layout: Layout,
    /// Task or image space.
    pub space: Space,
    /// Seed of the random layout and velocities.
    pub seed: u64,
    /// Largest start speed \[m/s\] (0: at rest).
    pub max_speed: f64,
}

impl StartSpec {
    /// Starts at rest (`max_speed` 0) in `layout` over `space`.
    pub fn at_rest(layout: Layout, space: Space, seed: u64) -> Self {
        Self {
            layout,
            space,
            seed,
            max_speed: 0.0,
        }
    }
}

/// Why a `--starts` layout (`grid:N` or `random:N`) is wrong; each names
/// the argument as given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    /// Not `grid:N` or `random:N`.
    #[error("--starts {0:?}: expected grid:N or random:N")]
    Form(String),
    /// N is not a whole number.
    #[error("--starts {0:?}: N must be a whole number ≥ 1")]
    NotWhole(String),
    /// N exceeds [`MAX_STARTS`].
    #[error("--starts {0:?}: N is too large; at most {MAX_STARTS} starts (10⁹) a sweep")]
    TooMany(String),
    /// N is 0.
    #[error("--starts {0:?}: N must be ≥ 1")]
    Zero(String),
    /// N does not fit this machine's `usize`.
    #[error("--starts {0:?}: N is too large for this machine")]
    TooLargeForMachine(String),
}

impl From<LayoutError> for String {
    fn from(e: LayoutError) -> Self {
        e.to_string()
    }
}

/// Parses a `--starts` layout, `grid:N` or `random:N` with 1 ≤ N ≤
/// [`MAX_STARTS`].
///
/// # Errors
/// A [`LayoutError`] saying what is wrong with `s`.
pub fn parse_layout(s: &str) -> Result<Layout, LayoutError> {
    let form = || LayoutError::Form(s.to_string());
    let (kind, n) = s.split_once(':').ok_or_else(form)?;
    if kind != "grid" && kind != "random" {
        return Err(form());
    }
    let digits = n.trim();
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(LayoutError::NotWhole(s.to_string()));
    }
    // Digits only: a parse failure is an overflow.
    let n = digits
        .parse::<u64>()
        .ok()
        .filter(|&n| n <= MAX_STARTS)
        .ok_or_else(|| LayoutError::TooMany(s.to_string()))?;
    if n == 0 {
        return Err(LayoutError::Zero(s.to_string()));
    }
    // n ≤ 10⁹ fits a usize on every platform with 64-bit or 32-bit words;
    // a grid's side squared (or cubed) stays below 1.01 · 10⁹.
    let n = usize::try_from(n).map_err(|_| LayoutError::TooLargeForMachine(s.to_string()))?;
    Ok(if kind == "grid" {
        Layout::Grid(n)
    } else {
        Layout::Random(n)
    })
}

/// The most starts a sweep takes (`--starts grid:N` or `random:N`): large
/// enough for any basin map, small enough that every index, grid side and
/// shard bound derived from it fits in a `usize` without overflow.
pub const MAX_STARTS: u64 = 1_000_000_000;

/// The safe set a sweep draws its starts from, per rig: its bounding box
/// in task or image space, and which points of the box are starts.
pub trait SweepSpace<const N: usize> {
    /// The box `(lo, hi)` around the safe set in `space`.
    fn bounds(&self, space: Space) -> (VecN<N>, VecN<N>);
    /// The start at a point `p` of the box (in `space`), if it lies
    /// strictly inside the safe set.
    fn start_at(&self, space: Space, p: VecN<N>) -> Option<VecN<N>>;
}

impl SweepSpace<2> for Model {
    fn bounds(&self, space: Space) -> (Vec2, Vec2) {
        let rig = self.rig().expect("sweeps need a rig");
        let corners = image_corners(self);
        match space {
            Space::Image => bbox(corners.iter().copied()),
            Space::Task => {
                // The safe set is the triangulated image polygon; sample its edges.
                let mut pts = Vec::new();
                for i in 0..corners.len() {
                    let (a, b) = (corners[i], corners[(i + 1) % corners.len()]);
                    for k in 0..=64 {
                        if let Ok(x) = rig.triangulate(a + (b - a) * (k as f64 / 64.0)) {
                            pts.push(x);
                        }
                    }
                }
                bbox(pts.into_iter())
            }
        }
    }

    fn start_at(&self, space: Space, p: Vec2) -> Option<Vec2> {
        let rig = self.rig()?;
        let (x, y) = match space {
            Space::Image => (rig.triangulate(p).ok()?, p),
            Space::Task => (p, rig.image(p).ok()?),
        };
        let inside = self.boundary_distance(y)?;
        (inside > 0.0 && rig.visibility(x).is_ok()).then_some(x)
    }
}

impl SweepSpace<3> for StereoPullback {
    fn bounds(&self, space: Space) -> (Vec3, Vec3) {
        let rig = self.rig();
        let (c, r) = (rig.columns(), rig.rows());
        let rho = self.image_nf().collar();
        // The prism's six corners: the column triangle × both row limits.
        let tri = [
            (c.min(), c.min() + rho),
            (c.min(), c.max()),
            (c.max() - rho, c.max()),
        ];
        let corners = tri
            .iter()
            .flat_map(|&(a, b)| [Vec3::new(a, b, r.min()), Vec3::new(a, b, r.max())]);
        match space {
            Space::Image => bbox(corners),
            Space::Task => bbox(corners.filter_map(|y| rig.triangulate(y).ok())),
        }
    }

    fn start_at(&self, space: Space, p: Vec3) -> Option<Vec3> {
        let rig = self.rig();
        let (x, y) = match space {
            Space::Image => (rig.triangulate(p).ok()?, p),
            Space::Task => (p, rig.image(p).ok()?),
        };
        // Strictly inside, and inside as computed: on the prism's flat layer
        // next to the boundary φ̃ rounds to 1 before the point reaches it,
        // and such a start is on the boundary for every law (E(0) = α, and
        // 1 − φ = 0).
        let nf = self.image_nf();
        let interior = nf.boundary_distance(&y) > 0.0 && nf.value(&y).is_ok_and(|v| v < 1.0);
        (interior && rig.visibility(x).is_ok()).then_some(x)
    }
}

fn bbox<const N: usize>(pts: impl Iterator<Item = VecN<N>>) -> (VecN<N>, VecN<N>) {
    pts.fold(
        (
            VecN::<N>::repeat(f64::INFINITY),
            VecN::<N>::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(&p), hi.sup(&p)),
    )
}

/// The corners of the safe image polygon.
pub fn image_corners(model: &Model) -> Vec<Vec2> {
    model.safe_image_polygon()
}

/// A 64-bit mix of the seed and an index (splitmix64 finaliser).
pub(crate) fn mix(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The side n of a lattice of about `count` points in N dimensions,
/// n = ⌈count^(1/N)⌉.
fn lattice_side<const N: usize>(count: usize) -> usize {
    let c = count as f64;
    match N {
        2 => c.sqrt().ceil() as usize,
        3 => c.cbrt().ceil() as usize,
        _ => c.powf(1.0 / N as f64).ceil() as usize,
    }
}

/// A velocity of uniform direction (on the circle, N = 2; on the sphere,
/// N = 3) and uniform magnitude in `[0, max_speed]`.
fn random_velocity<const N: usize>(g: &mut Gaussian, max_speed: f64) -> VecN<N> {
    let mut v = VecN::<N>::zeros();
    match N {
        2 => {
            let a = 2.0 * std::f64::consts::PI * g.uniform();
            v[0] = a.cos();
            v[1] = a.sin();
        }
        _ => {
            let z = 2.0 * g.uniform() - 1.0;
            let a = 2.0 * std::f64::consts::PI * g.uniform();
            let s = (1.0 - z * z).max(0.0).sqrt();
            v[0] = s * a.cos();
            v[1] = s * a.sin();
            v[2] = z;
        }
    }
    v * (max_speed * g.uniform())
}

/// The starts of a sweep, by index: `count()` candidates, each `start(i)`
/// either a start or `None` (a lattice point outside the safe set).
pub struct Starts<'a, S, const N: usize = 2> {
    space: &'a S,
    spec: StartSpec,
    lo: VecN<N>,
    hi: VecN<N>,
    side: usize,
}

impl<'a, S: SweepSpace<N>, const N: usize> Starts<'a, S, N> {
    /// The starts of `spec` over the safe set of `space`.
    pub fn new(space: &'a S, spec: StartSpec) -> Self {
        let side = match spec.layout {
            Layout::Grid(n) => lattice_side::<N>(n),
            Layout::Random(_) => 0,
        };
        let (lo, hi) = space.bounds(spec.space);
        Self {
            space,
            spec,
            lo,
            hi,
            side,
        }
    }

    /// The number of candidate indices.
    pub fn count(&self) -> usize {
        match self.spec.layout {
            Layout::Grid(_) => self.side.pow(N as u32),
            Layout::Random(n) => n,
        }
    }

    /// Start `i`.
    pub fn start(&self, i: usize) -> Option<Start<N>> {
        let mut g = Gaussian::new(mix(self.spec.seed, i as u64));
        let (lo, hi) = (self.lo, self.hi);
        let at = |u: VecN<N>| {
            self.space
                .start_at(self.spec.space, lo + (hi - lo).component_mul(&u))
        };
        let point = match self.spec.layout {
            Layout::Grid(_) => {
                // Lattice point i: its digits in base n, one an axis.
                let n = self.side;
                let mut u = VecN::<N>::zeros();
                let mut rest = i;
                for k in 0..N {
                    u[k] = ((rest % n) as f64 + 0.5) / n as f64;
                    rest /= n;
                }
                at(u)?
            }
            // Rejection; the safe set fills a fair part of its box.
            Layout::Random(_) => (0..100_000).find_map(|_| {
                let mut u = VecN::<N>::zeros();
                for k in 0..N {
                    u[k] = g.uniform();
                }
                at(u)
            })?,
        };
        let velocity = if self.spec.max_speed > 0.0 {
            random_velocity::<N>(&mut g, self.spec.max_speed)
        } else {
            VecN::<N>::zeros()
        };
        Some(Start { point, velocity })
    }
}

/// One start's result: what `starts.csv` holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row<const N: usize = 2> {
    /// Index of the start in the sweep.
    pub index: usize,
    /// The start.
    pub start: Start<N>,
    /// Its image.
    pub image: VecN<N>,
    /// How it ended.
    pub outcome: Outcome,
    /// First time within the goal tolerance.
    pub time_to_converge: Option<f64>,
    /// When it ended \[s\] (the exit time for an exit).
    pub t_end: f64,
    /// Smallest normalised FOV margin along the run.
    pub min_margin: f64,
    /// Smallest 1 − φ (None where φ was undefined).
    pub min_one_minus_phi: Option<f64>,
    /// Path length / straight-line distance between the path's ends (≥ 1).
    pub path_ratio: f64,
    /// Energy certificate at the start (NF second order).
    pub certificate_held: Option<bool>,
    /// The crossed limit, if any.
    pub exit_limit: Option<&'static str>,
    /// ‖y − y*‖ at the end.
    pub final_image_error: f64,
    /// Shield: what it did, when it ran.
    pub shield: Option<ShieldCounts>,
    /// Optimisation-based laws: infeasible or failed solves (the fallback
    /// was applied); see [`crate::closed_loop::Metrics::failed_solves`].
    pub failed_solves: usize,
    /// Largest disagreement of the two measured rows \[px\] (a sampled
    /// stereo camera; empty otherwise).
    pub max_row_disagreement_px: Option<f64>,
    /// The per-start α' when `controller.alpha_per_start` raised the law's
    /// α to certify this start ([`crate::closed_loop::Metrics::raised_alpha`]).
    pub raised_alpha: Option<f64>,
    /// Why the integration failed ([`Outcome::IntegrationFailed`]).
    pub failure: Option<FailureKind>,
}

/// The columns of `starts.csv` after the start, its velocity and its image.
const ROW_COLUMNS: [&str; 16] = [
    "outcome",
    "time_to_converge",
    "t_end",
    "min_margin",
    "min_one_minus_phi",
    "path_ratio",
    "certificate_held",
    "exit_limit",
    "final_image_error",
    "shield_frames",
    "shield_scaled",
    "shield_min_factor",
    "shield_energy_not_kept",
    "shield_no_safe_command",
    "max_row_disagreement_px",
    "failure",
];

impl<const N: usize> Row<N> {
    /// The column names: `index,x1..xN,v1..vN,y1..yN,outcome,…`.
    pub fn columns() -> Vec<String> {
        let mut h = vec![String::from("index")];
        for name in ["x", "v", "y"] {
            for k in 1..=N {
                h.push(format!("{name}{k}"));
            }
        }
        h.extend(ROW_COLUMNS.iter().map(|c| c.to_string()));
        h
    }

    /// The CSV header line (no newline).
    pub fn header() -> String {
        Self::columns().join(",")
    }

    /// The row from a run.
    pub fn from_run(
        index: usize,
        start: Start<N>,
        image: VecN<N>,
        goal_image: VecN<N>,
        r: &RunResult<N>,
    ) -> Self {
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
            shield: r.metrics.shield.map(ShieldCounts::from_report),
            failed_solves: r.metrics.failed_solves,
            max_row_disagreement_px: r.metrics.max_row_disagreement_px,
            raised_alpha: r.metrics.raised_alpha,
            failure: r.failure.map(|f| f.kind()),
        }
    }

    /// The row's fields, in the order of [`Row::columns`]; floats
    /// round-trip exactly, an absent value is empty.
    pub fn record(&self) -> Vec<String> {
        let o = opt_text;
        let mut fields = vec![self.index.to_string()];
        for v in [self.start.point, self.start.velocity, self.image] {
            fields.extend(v.iter().map(f64::to_string));
        }
        fields.extend([
            self.outcome.as_str().to_string(),
            o(self.time_to_converge),
            self.t_end.to_string(),
            self.min_margin.to_string(),
            o(self.min_one_minus_phi),
            self.path_ratio.to_string(),
            self.certificate_held.map(|b| b.to_string()).unwrap_or_default(),
            self.exit_limit.unwrap_or("").to_string(),
            self.final_image_error.to_string(),
        ]);
        fields.extend(shield_text(self.shield));
        fields.push(o(self.max_row_disagreement_px));
        fields.push(self.failure.map(|f| f.as_str()).unwrap_or("").to_string());
        fields
    }

    /// The row as one CSV line (no newline), as [`RowWriter`] writes it.
    pub fn to_csv(&self) -> String {
        let mut w = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::new());
        // Writing to memory cannot fail.
        let _ = w.write_record(self.record());
        let bytes = w.into_inner().unwrap_or_default();
        String::from_utf8_lossy(&bytes).trim_end_matches('\n').to_string()
    }

    /// Parses a line written by [`Row::to_csv`].
    ///
    /// # Errors
    /// A [`RowError`] naming the bad column.
    pub fn from_csv(line: &str) -> Result<Self, RowError> {
        let mut r = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(line.as_bytes());
        let mut record = csv::StringRecord::new();
        match r.read_record(&mut record) {
            Ok(true) => Self::from_record(&record),
            Ok(false) => Err(RowError::FieldCount {
                expected: Self::columns().len(),
                got: 0,
            }),
            Err(e) => Err(RowError::Csv(e.to_string())),
        }
    }

    /// The row of a CSV record of [`Row::columns`].
    ///
    /// # Errors
    /// A [`RowError`] naming the bad column.
    pub fn from_record(record: &csv::StringRecord) -> Result<Self, RowError> {
        let columns = Self::columns();
        if record.len() != columns.len() {
            return Err(RowError::FieldCount {
                expected: columns.len(),
                got: record.len(),
            });
        }
        let f = Fields {
            record,
            columns: &columns,
        };
        let vector = |at: usize| -> Result<VecN<N>, RowError> {
            let mut v = VecN::<N>::zeros();
            for k in 0..N {
                v[k] = f.num(at + k)?;
            }
            Ok(v)
        };
        let t = 1 + 3 * N;
        Ok(Self {
            index: f.count(0)?,
            start: Start {
                point: vector(1)?,
                velocity: vector(1 + N)?,
            },
            image: vector(1 + 2 * N)?,
            outcome: f.outcome(t)?,
            time_to_converge: f.opt(t + 1)?,
            t_end: f.num(t + 2)?,
            min_margin: f.num(t + 3)?,
            min_one_minus_phi: f.opt(t + 4)?,
            path_ratio: f.num(t + 5)?,
            certificate_held: f.flag(t + 6)?,
            exit_limit: f.limit(t + 7)?,
            final_image_error: f.num(t + 8)?,
            shield: f.shield(t + 9)?,
            max_row_disagreement_px: f.opt(t + 14)?,
            failure: f.failure(t + 15)?,
            // Not CSV columns; compare and the sweep summary report them.
            failed_solves: 0,
            raised_alpha: None,
        })
    }
}

/// Why a `starts.csv` row cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RowError {
    /// Not as many fields as columns.
    #[error("expected {expected} fields, got {got}")]
    FieldCount {
        /// Columns of the header.
        expected: usize,
        /// Fields of the row.
        got: usize,
    },
    /// A field that must be a number.
    #[error("column {column}: {value:?} is not a number")]
    NotANumber {
        /// The column's name.
        column: String,
        /// The field.
        value: String,
    },
    /// A field that must be a whole number.
    #[error("column {column}: {value:?} is not a whole number ≥ 0")]
    NotACount {
        /// The column's name.
        column: String,
        /// The field.
        value: String,
    },
    /// A field that must be one of a few names.
    #[error("column {column}: {value:?} is not one of {allowed}")]
    NotAName {
        /// The column's name.
        column: String,
        /// The field.
        value: String,
        /// The names allowed.
        allowed: String,
    },
    /// The CSV itself is malformed (quoting, encoding).
    #[error("{0}")]
    Csv(String),
}

/// Why a `starts.csv` file cannot be read: the line and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// A row that is not a row of this kind of sweep.
    #[error("line {line}: {error}")]
    Row {
        /// 1-based line of the file.
        line: u64,
        /// What is wrong.
        error: RowError,
    },
    /// The header is not the one this kind of row writes.
    #[error("line 1: the header does not match {expected:?}: the file holds another kind of sweep (planar or stereo) or comes from another fovservo version")]
    Header {
        /// The header expected.
        expected: String,
    },
    /// The file could not be read.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl ReadError {
    fn of_csv(e: csv::Error) -> Self {
        let line = e.position().map_or(0, csv::Position::line);
        let message = e.to_string();
        match e.into_kind() {
            csv::ErrorKind::Io(e) => ReadError::Io(e),
            csv::ErrorKind::UnequalLengths {
                expected_len, len, ..
            } => ReadError::Row {
                line,
                error: RowError::FieldCount {
                    expected: expected_len as usize,
                    got: len as usize,
                },
            },
            csv::ErrorKind::Utf8 { .. } => ReadError::Row {
                line,
                error: RowError::Csv("not valid UTF-8".into()),
            },
            _ => ReadError::Row {
                line,
                error: RowError::Csv(message),
            },
        }
    }
}

/// Writes `starts.csv`: the header, then one row at a time.
pub struct RowWriter<W: std::io::Write> {
    out: csv::Writer<W>,
}

impl<W: std::io::Write> RowWriter<W> {
    /// A writer of rows of kind `R` into `w`; writes the header.
    ///
    /// # Errors
    /// The write error.
    pub fn new<R: SweepRow>(w: W) -> std::io::Result<Self> {
        let mut out = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(w);
        out.write_record(R::columns()).map_err(io_error)?;
        Ok(Self { out })
    }

    /// Writes one row.
    ///
    /// # Errors
    /// The write error.
    pub fn write<R: SweepRow>(&mut self, row: &R) -> std::io::Result<()> {
        self.out.write_record(row.record()).map_err(io_error)
    }

    /// Flushes and hands back the inner writer.
    ///
    /// # Errors
    /// The write error.
    pub fn finish(self) -> std::io::Result<W> {
        self.out.into_inner().map_err(|e| e.into_error())
    }
}

fn io_error(e: csv::Error) -> std::io::Error {
    let message = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(e) => e,
        _ => std::io::Error::other(message),
    }
}

/// Reads the rows of a `starts.csv` in file order, each with its line;
/// checks the header first.
///
/// # Errors
/// The first line that is not a row of kind `R`, or a read error.
pub fn read_rows<R: SweepRow>(
    input: impl std::io::Read,
    mut each: impl FnMut(u64, R) -> Result<(), String>,
) -> Result<(), ReadOrCheck> {
    let mut r = csv::ReaderBuilder::new().has_headers(true).from_reader(input);
    let header = r
        .headers()
        .map_err(|e| ReadOrCheck::Read(ReadError::of_csv(e)))?
        .clone();
    let expected = R::columns();
    if header.iter().ne(expected.iter().map(String::as_str)) {
        return Err(ReadOrCheck::Read(ReadError::Header {
            expected: expected.join(","),
        }));
    }
    let mut record = csv::StringRecord::new();
    loop {
        match r.read_record(&mut record) {
            Ok(false) => return Ok(()),
            Ok(true) => {
                let line = record.position().map_or(0, csv::Position::line);
                let row = R::from_record(&record)
                    .map_err(|error| ReadOrCheck::Read(ReadError::Row { line, error }))?;
                each(line, row).map_err(|message| ReadOrCheck::Check { line, message })?;
            }
            Err(e) => return Err(ReadOrCheck::Read(ReadError::of_csv(e))),
        }
    }
}

/// What stopped [`read_rows`]: the file, or the caller's check of a row.
#[derive(Debug, thiserror::Error)]
pub enum ReadOrCheck {
    /// The file is not a `starts.csv` of this kind.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The caller refused the row at `line`.
    #[error("line {line}: {message}")]
    Check {
        /// 1-based line.
        line: u64,
        /// Why.
        message: String,
    },
}

/// The fields of one `starts.csv` record, with readers that name the bad
/// column (shared by the planar, stereo and Panda rows).
pub(crate) struct Fields<'a> {
    pub(crate) record: &'a csv::StringRecord,
    pub(crate) columns: &'a [String],
}

impl Fields<'_> {
    fn get(&self, i: usize) -> &str {
        self.record.get(i).unwrap_or("")
    }

    fn column(&self, i: usize) -> String {
        self.columns
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("{}", i + 1))
    }

    /// A number.
    pub(crate) fn num(&self, i: usize) -> Result<f64, RowError> {
        self.get(i).parse::<f64>().map_err(|_| RowError::NotANumber {
            column: self.column(i),
            value: self.get(i).to_string(),
        })
    }

    /// A number or empty.
    fn opt(&self, i: usize) -> Result<Option<f64>, RowError> {
        if self.get(i).is_empty() {
            Ok(None)
        } else {
            self.num(i).map(Some)
        }
    }

    /// A whole number.
    pub(crate) fn count(&self, i: usize) -> Result<usize, RowError> {
        self.get(i).parse::<usize>().map_err(|_| RowError::NotACount {
            column: self.column(i),
            value: self.get(i).to_string(),
        })
    }

    fn not_a_name(&self, i: usize, allowed: &[&str]) -> RowError {
        RowError::NotAName {
            column: self.column(i),
            value: self.get(i).to_string(),
            allowed: allowed.join(", "),
        }
    }

    /// An outcome name.
    fn outcome(&self, i: usize) -> Result<Outcome, RowError> {
        Outcome::parse(self.get(i)).ok_or_else(|| {
            let all: Vec<&str> = Outcome::ALL.iter().map(Outcome::as_str).collect();
            self.not_a_name(i, &all)
        })
    }

    /// `true`, `false` or empty.
    pub(crate) fn flag(&self, i: usize) -> Result<Option<bool>, RowError> {
        match self.get(i) {
            "" => Ok(None),
            "true" => Ok(Some(true)),
            "false" => Ok(Some(false)),
            _ => Err(self.not_a_name(i, &["true", "false", "empty"])),
        }
    }

    /// A FOV limit's name ([`fovservo::FovLimit::name`]) or empty.
    fn limit(&self, i: usize) -> Result<Option<&'static str>, RowError> {
        match self.get(i) {
            "" => Ok(None),
            l => fovservo::FovLimit::parse(l)
                .map(|limit| Some(limit.name()))
                .ok_or_else(|| self.not_a_name(i, &["a FOV limit (y1<ymin, …)", "empty"])),
        }
    }

    /// A failure's name ([`FailureKind::as_str`]) or empty.
    fn failure(&self, i: usize) -> Result<Option<FailureKind>, RowError> {
        match self.get(i) {
            "" => Ok(None),
            l => FailureKind::parse(l).map(Some).ok_or_else(|| {
                self.not_a_name(
                    i,
                    &[
                        "step_size_underflow",
                        "undefined_dynamics",
                        "too_many_steps",
                        "empty",
                    ],
                )
            }),
        }
    }

    /// The shield's counts from fields i..i+5, or empty.
    fn shield(&self, i: usize) -> Result<Option<ShieldCounts>, RowError> {
        if self.get(i).is_empty() {
            Ok(None)
        } else {
            Ok(Some(ShieldCounts {
                frames: self.count(i)?,
                scaled: self.count(i + 1)?,
                min_factor: self.num(i + 2)?,
                energy_not_kept: self.count(i + 3)?,
                no_safe_command: self.count(i + 4)?,
            }))
        }
    }
}

/// The CSV text of an optional number (empty for none).
pub(crate) fn opt_text(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

/// What the shield did over one run, as a sweep row keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShieldCounts {
    /// Frames the shield saw.
    pub frames: usize,
    /// Frames it scaled (factor < 1).
    pub scaled: usize,
    /// The smallest factor.
    pub min_factor: f64,
    /// Frames whose command kept the position but not the energy bound.
    pub energy_not_kept: usize,
    /// Frames with no command that keeps the position in the shrunk safe set.
    pub no_safe_command: usize,
}

impl ShieldCounts {
    /// The counts of a run's report.
    pub fn from_report(s: crate::closed_loop::ShieldReport) -> Self {
        Self {
            frames: s.frames,
            scaled: s.scaled,
            min_factor: s.min_factor,
            energy_not_kept: s.energy_not_kept,
            no_safe_command: s.no_safe_command,
        }
    }
}

/// The five CSV fields of the shield's report (empty for none).
pub(crate) fn shield_text(s: Option<ShieldCounts>) -> [String; 5] {
    match s {
        Some(c) => [
            c.frames.to_string(),
            c.scaled.to_string(),
            c.min_factor.to_string(),
            c.energy_not_kept.to_string(),
            c.no_safe_command.to_string(),
        ],
        None => Default::default(),
    }
}

/// What the summary and the shard merge need of a row of any rig: its
/// `starts.csv` record and how it folds into a [`Summary`].
pub trait SweepRow: Copy + Send + Sized {
    /// The `starts.csv` column names.
    fn columns() -> Vec<String>;
    /// Index of the start in the sweep.
    fn index(&self) -> usize;
    /// The row's fields; floats round-trip exactly.
    fn record(&self) -> Vec<String>;
    /// Parses a record written from [`SweepRow::record`].
    ///
    /// # Errors
    /// A [`RowError`] naming the bad column.
    fn from_record(record: &csv::StringRecord) -> Result<Self, RowError>;
    /// Folds the row into `summary` ([`Summary::add`]).
    fn add_to(&self, summary: &mut Summary<Self>);
}

impl<const N: usize> SweepRow for Row<N> {
    fn columns() -> Vec<String> {
        Row::<N>::columns()
    }
    fn index(&self) -> usize {
        self.index
    }
    fn record(&self) -> Vec<String> {
        Row::record(self)
    }
    fn from_record(record: &csv::StringRecord) -> Result<Self, RowError> {
        Row::<N>::from_record(record)
    }
    fn add_to(&self, summary: &mut Summary<Self>) {
        summary.add_fields(self, self);
    }
}

/// A log-binned histogram for streaming quantiles: 100 bins a decade over
/// [1e-9, 1e9], so a quantile is exact to within ±1.2% relative; values ≤ 0
/// and below 1e-9 share the lowest bin. Up to [`EXACT_UP_TO`] values are
/// also kept, and while they are, quantiles are exact order statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    counts: Vec<u64>,
    total: u64,
    min: f64,
    max: f64,
    /// Every value while there are at most [`EXACT_UP_TO`].
    values: Option<Vec<f64>>,
}

/// Up to this many values a [`Histogram`]'s quantiles are exact.
pub const EXACT_UP_TO: u64 = 200_000;

const DECADES_LO: f64 = -9.0;
const PER_DECADE: f64 = 100.0;
const BINS: usize = 1800;

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: vec![0; BINS + 1],
            total: 0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            values: Some(Vec::new()),
        }
    }
}

impl Histogram {
    /// Whether the quantiles are exact (all values kept) rather than bin
    /// centres (±1.2%).
    pub fn is_exact(&self) -> bool {
        self.values.is_some()
    }

    /// Adds a value.
    pub fn add(&mut self, v: f64) {
        if !v.is_finite() {
            return;
        }
        let bin = if v <= 0.0 {
            0
        } else {
            ((v.log10() - DECADES_LO) * PER_DECADE)
                .floor()
                .clamp(0.0, BINS as f64) as usize
        };
        self.counts[bin] += 1;
        self.total += 1;
        if self.total > EXACT_UP_TO {
            self.values = None;
        } else if let Some(values) = &mut self.values {
            values.push(v);
        }
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// How many values.
    pub fn len(&self) -> u64 {
        self.total
    }

    /// Whether empty.
    pub fn is_empty(&self) -> bool {
        self.total == 0
    }

    /// The smallest value.
    pub fn min(&self) -> Option<f64> {
        (self.total > 0).then_some(self.min)
    }

    /// The largest value.
    pub fn max(&self) -> Option<f64> {
        (self.total > 0).then_some(self.max)
    }

    /// The q-quantile (0 ≤ q ≤ 1): the value of rank ⌈q·n⌉, exact while
    /// the values are kept ([`Histogram::is_exact`]), else the geometric
    /// centre of its bin, clamped to [min, max].
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.total == 0 {
            return None;
        }
        if q <= 0.0 {
            return Some(self.min);
        }
        if q >= 1.0 {
            return Some(self.max);
        }
        let rank = ((q * self.total as f64).ceil() as u64).clamp(1, self.total);
        if let Some(values) = &self.values {
            let mut sorted = values.clone();
            let k = (rank - 1) as usize;
            let (_, v, _) = sorted.select_nth_unstable_by(k, f64::total_cmp);
            return Some(*v);
        }
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let centre = 10f64.powf(DECADES_LO + (i as f64 + 0.5) / PER_DECADE);
                return Some(centre.clamp(self.min, self.max));
            }
        }
        Some(self.max)
    }
}

/// The worst start of one outcome kind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Worst<R = Row> {
    /// The row.
    pub row: R,
    /// Why it is the worst (the value compared).
    pub value: f64,
}

/// A fold over rows in index order: counts, quantiles, worst starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary<R = Row> {
    /// Rows seen.
    pub total: u64,
    /// Counts by outcome, in the order of [`Outcome::ALL`]: converged,
    /// left_fov, behind_camera, time_limit, integration_failed.
    pub outcomes: [u64; 5],
    /// Time to converge of converged starts.
    pub time_to_converge: Histogram,
    /// Smallest FOV margin of each start.
    pub min_margin: Histogram,
    /// The worst (smallest) FOV margin over all starts that stayed in view.
    pub worst_margin: Option<f64>,
    /// Smallest 1 − φ of each start.
    pub min_one_minus_phi: Histogram,
    /// Path ratio of converged starts.
    pub path_ratio: Histogram,
    /// Final image error ‖y − y*‖ of the starts that stayed in view.
    pub final_image_error: Histogram,
    /// Starts that stayed in view but left the NF's safe set (φ undefined
    /// somewhere on the run: beyond a collar, outside the image domain),
    /// which a classical law may do and an NF law must not.
    pub left_safe_set: u64,
    /// Starts whose energy certificate held / failed.
    pub certified: [u64; 2],
    /// Exits among certified starts (must be 0 for the NF law).
    pub certified_exits: u64,
    /// Starts whose α `controller.alpha_per_start` raised to certify them
    /// (counted among the certified ones).
    pub raised_alpha: u64,
    /// Worst start of each outcome (same order as `outcomes`).
    pub worst: [Option<Worst<R>>; 5],
    /// Shield: frames seen, frames scaled, starts with a scaled frame,
    /// frames with [`fovservo::control::ShieldEvent::EnergyNotKept`], frames
    /// with [`fovservo::control::ShieldEvent::NoSafeCommand`], starts with such a frame.
    pub shield: [u64; 6],
    /// Certified starts that left the NF's safe set (φ undefined somewhere)
    /// while staying in view.
    pub certified_left_safe_set: u64,
    /// Certified starts with a frame that had no safe command.
    pub certified_no_safe_command: u64,
    /// The smallest shield factor of any start.
    pub shield_min_factor: Option<f64>,
}

/// The index of an outcome in [`Summary::outcomes`].
pub fn outcome_index(o: Outcome) -> usize {
    match o {
        Outcome::Converged => 0,
        Outcome::LeftFov => 1,
        Outcome::BehindCamera => 2,
        Outcome::TimeLimit => 3,
        Outcome::IntegrationFailed => 4,
    }
}

impl<R> Default for Summary<R> {
    fn default() -> Self {
        Self {
            total: 0,
            outcomes: [0; 5],
            time_to_converge: Histogram::default(),
            min_margin: Histogram::default(),
            worst_margin: None,
            min_one_minus_phi: Histogram::default(),
            path_ratio: Histogram::default(),
            final_image_error: Histogram::default(),
            left_safe_set: 0,
            certified: [0; 2],
            certified_exits: 0,
            raised_alpha: 0,
            worst: std::array::from_fn(|_| None),
            shield: [0; 6],
            certified_left_safe_set: 0,
            certified_no_safe_command: 0,
            shield_min_factor: None,
        }
    }
}

impl<R: SweepRow> Summary<R> {
    /// Adds a row (rows must come in index order for bit-identical merges).
    pub fn add(&mut self, r: &R) {
        r.add_to(self);
    }

    /// [`Summary::add`] of `whole`, a row of any kind whose shared part
    /// (what the summary folds) is `r`.
    pub(crate) fn add_fields<const N: usize>(&mut self, r: &Row<N>, whole: &R) {
        self.total += 1;
        let outcome = r.outcome;
        let k = outcome_index(outcome);
        self.outcomes[k] += 1;
        if let Some(t) = r.time_to_converge.filter(|_| outcome == Outcome::Converged) {
            self.time_to_converge.add(t);
            self.path_ratio.add(r.path_ratio);
        }
        let exited = matches!(outcome, Outcome::LeftFov | Outcome::BehindCamera);
        let failed = outcome == Outcome::IntegrationFailed;
        let min_margin = r.min_margin;
        // A failed run's end is where the integrator stopped, not a result.
        if !exited && !failed {
            self.final_image_error.add(r.final_image_error);
            self.min_margin.add(min_margin);
            self.worst_margin = Some(self.worst_margin.map_or(min_margin, |w| w.min(min_margin)));
        }
        match r.min_one_minus_phi {
            Some(v) => self.min_one_minus_phi.add(v),
            None if !exited && !failed => self.left_safe_set += 1,
            None => {}
        }
        match r.certificate_held {
            Some(true) => {
                self.certified[0] += 1;
                if exited {
                    self.certified_exits += 1;
                }
            }
            Some(false) => self.certified[1] += 1,
            None => {}
        }
        self.raised_alpha += u64::from(r.raised_alpha.is_some());
        if let Some(c) = r.shield {
            self.shield[0] += c.frames as u64;
            self.shield[1] += c.scaled as u64;
            self.shield[2] += u64::from(c.scaled > 0);
            self.shield[3] += c.energy_not_kept as u64;
            self.shield[4] += c.no_safe_command as u64;
            self.shield[5] += u64::from(c.no_safe_command > 0);
            if r.certificate_held == Some(true) && c.no_safe_command > 0 {
                self.certified_no_safe_command += 1;
            }
            let min = c.min_factor;
            self.shield_min_factor = Some(self.shield_min_factor.map_or(min, |m| m.min(min)));
        }
        if r.certificate_held == Some(true) && !exited && !failed && r.min_one_minus_phi.is_none() {
            self.certified_left_safe_set += 1;
        }
        // Worst: slowest convergence; earliest exit or failure; largest
        // remaining error.
        let value = match outcome {
            Outcome::Converged => r.time_to_converge.unwrap_or(r.t_end),
            Outcome::LeftFov | Outcome::BehindCamera | Outcome::IntegrationFailed => -r.t_end,
            Outcome::TimeLimit => r.final_image_error,
        };
        if self.worst[k].is_none_or(|w| value > w.value) {
            self.worst[k] = Some(Worst { row: *whole, value });
        }
    }
}

/// Why a start of a sweep could not be run (an outcome of a run, such as a
/// FOV exit or a failed integration, is a row, not an error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StartError {
    /// The start is not seen by both cameras of the true rig.
    #[error("start {index}: {error}")]
    Unseen {
        /// The start's index.
        index: usize,
        /// Why it is not seen.
        error: fovservo::Unseen,
    },
    /// The run could not be carried out (a bad start, an interrupt).
    #[error("start {index}: {error}")]
    Run {
        /// The start's index.
        index: usize,
        /// Why.
        error: RunError,
    },
}

impl From<StartError> for String {
    fn from(e: StartError) -> Self {
        e.to_string()
    }
}

/// What a sweep runs a start on: the closed loop of either rig.
pub trait SweepLoop<const N: usize>: Sync {
    /// The start's image on the true rig.
    ///
    /// # Errors
    /// The point is not seen.
    fn image(&self, x: VecN<N>) -> Result<VecN<N>, fovservo::Unseen>;
    /// The goal image y* on the true rig.
    fn goal_image(&self) -> VecN<N>;
    /// Runs one start without a trace.
    ///
    /// # Errors
    /// As [`crate::ClosedLoop::run`].
    fn run_start(&self, start: Start<N>) -> Result<RunResult<N>, RunError>;
}

impl SweepLoop<2> for AnyLoop {
    fn image(&self, x: Vec2) -> Result<Vec2, fovservo::Unseen> {
        self.rig().image(x)
    }
    fn goal_image(&self) -> Vec2 {
        match self {
            AnyLoop::Chain(l) => l.truth.image_nf().goal(),
            AnyLoop::Box(l) => l.truth.image_nf().goal(),
        }
    }
    fn run_start(&self, start: Start) -> Result<RunResult, RunError> {
        self.run(start, &mut ())
    }
}

impl SweepLoop<3> for StereoLoop {
    fn image(&self, x: Vec3) -> Result<Vec3, fovservo::Unseen> {
        self.truth.rig().image(x)
    }
    fn goal_image(&self) -> Vec3 {
        self.truth.image_nf().goal()
    }
    fn run_start(&self, start: Start<3>) -> Result<RunResult<3>, RunError> {
        self.run(start, &mut ())
    }
}

/// Runs starts `range` of a sweep in parallel, in chunks, handing each
/// chunk's rows to `on_rows` in index order. Stops between chunks when
/// `stop` is set; returns whether it was stopped.
///
/// # Errors
/// The first start that cannot be run.
pub fn run<L: SweepLoop<N>, S: SweepSpace<N> + Sync, const N: usize>(
    lp: &L,
    starts: &Starts<'_, S, N>,
    range: std::ops::Range<usize>,
    stop: &AtomicBool,
    on_rows: impl FnMut(&[Row<N>], usize),
) -> Result<bool, StartError> {
    let goal_image = lp.goal_image();
    run_indexed(range, stop, |i| row(lp, starts, i, goal_image), on_rows)
}

/// The row of start `i` (None past the last start of a grid) on `lp`, as
/// [`run`] gives it.
///
/// # Errors
/// As [`start_row`].
pub fn row<L: SweepLoop<N>, S: SweepSpace<N>, const N: usize>(
    lp: &L,
    starts: &Starts<'_, S, N>,
    i: usize,
    goal_image: VecN<N>,
) -> Result<Option<Row<N>>, StartError> {
    let row = start_row(lp, starts, i, goal_image, |s| lp.run_start(s).map(|r| (r, ())))?;
    Ok(row.map(|(row, ())| row))
}

/// The row of start `i` (None past the last start of a grid) on `lp`,
/// the start run by `run`, which gives its result and whatever else the
/// caller keeps of the run.
///
/// # Errors
/// The start is not seen, or `run` fails (both naming the index).
pub fn start_row<L: SweepLoop<N>, S: SweepSpace<N>, T, const N: usize>(
    lp: &L,
    starts: &Starts<'_, S, N>,
    i: usize,
    goal_image: VecN<N>,
    run: impl FnOnce(Start<N>) -> Result<(RunResult<N>, T), RunError>,
) -> Result<Option<(Row<N>, T)>, StartError> {
    let Some(start) = starts.start(i) else {
        return Ok(None);
    };
    let image = lp
        .image(start.point)
        .map_err(|error| StartError::Unseen { index: i, error })?;
    let (r, kept) = run(start).map_err(|error| StartError::Run { index: i, error })?;
    Ok(Some((Row::from_run(i, start, image, goal_image, &r), kept)))
}

/// Runs starts `range` (as [`run`]) and folds their rows into a
/// [`Summary`]; also whether a stop cut it short.
///
/// # Errors
/// The first start that cannot be run.
pub fn summarize<L: SweepLoop<N>, S: SweepSpace<N> + Sync, const N: usize>(
    lp: &L,
    starts: &Starts<'_, S, N>,
    range: std::ops::Range<usize>,
    stop: &AtomicBool,
) -> Result<(Summary<Row<N>>, bool), StartError> {
    let mut summary = Summary::default();
    let stopped = run(lp, starts, range, stop, |rows, _| {
        rows.iter().for_each(|r| summary.add(r))
    })?;
    Ok((summary, stopped))
}

/// The parallel driver behind [`run`], for any kind of row: `run_one(i)`
/// runs start i (`None`: no start at that index).
///
/// # Errors
/// The first error of `run_one`.
pub fn run_indexed<R: Send, E: Send>(
    range: std::ops::Range<usize>,
    stop: &AtomicBool,
    run_one: impl Fn(usize) -> Result<Option<R>, E> + Sync,
    mut on_rows: impl FnMut(&[R], usize),
) -> Result<bool, E> {
    const CHUNK: usize = 2048;
    let mut next = range.start;
    while next < range.end {
        if stop.load(Ordering::Relaxed) {
            return Ok(true);
        }
        let end = (next + CHUNK).min(range.end);
        let results: Vec<Result<Option<R>, E>> = (next..end).into_par_iter().map(&run_one).collect();
        if stop.load(Ordering::Relaxed) {
            // Runs stopped part-way return an error: keep the whole prefix
            // of the chunk, so that the rows written stay contiguous.
            let done: Vec<Option<R>> = results.into_iter().map_while(Result::ok).collect();
            let n = done.len();
            let rows: Vec<R> = done.into_iter().flatten().collect();
            on_rows(&rows, n);
            return Ok(true);
        }
        let rows: Result<Vec<Option<R>>, E> = results.into_iter().collect();
        let rows: Vec<R> = rows?.into_iter().flatten().collect();
        on_rows(&rows, end - next);
        next = end;
    }
    Ok(false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::preset_simulation;
    use crate::Scenario;

    #[test]
    fn rows_round_trip_through_csv() {
        let sim = preset_simulation("case1-paper");
        let lp = sim.closed_loop();
        let starts = Starts::new(
            &sim.model,
            StartSpec {
                layout: Layout::Random(3),
                space: Space::Image,
                seed: 4,
                max_speed: 0.5,
            },
        );
        for i in 0..3 {
            let st = starts.start(i).unwrap();
            let r = lp.run(st, &mut ()).unwrap();
            let row = Row::from_run(i, st, lp.rig().image(st.point).unwrap(), sim.goal_image(), &r);
            let back = Row::from_csv(&row.to_csv()).unwrap();
            assert_eq!(row, back);
        }
    }

    #[test]
    fn a_start_that_fails_to_integrate_is_an_outcome_not_the_end_of_the_sweep() {
        let mut sim = preset_simulation("paper-case1");
        // paper-case1's runs take some 700 steps: 30 cuts every one.
        sim.settings.max_steps = Some(30);
        let lp = sim.closed_loop();
        let starts = Starts::new(&sim.model, StartSpec::at_rest(Layout::Random(5), Space::Task, 2));
        let mut rows = Vec::new();
        let stopped = run(&lp, &starts, 0..5, &AtomicBool::new(false), |r, _| {
            rows.extend_from_slice(r)
        })
        .unwrap();
        assert!(!stopped);
        assert_eq!(rows.len(), 5);
        let mut summary = Summary::default();
        for r in &rows {
            assert_eq!(r.outcome, Outcome::IntegrationFailed);
            assert_eq!(r.failure, Some(FailureKind::TooManySteps));
            assert!(r.t_end > 0.0 && r.t_end < sim.settings.t_end);
            assert_eq!(Row::from_csv(&r.to_csv()).unwrap(), *r);
            summary.add(r);
        }
        assert_eq!(summary.outcomes, [0, 0, 0, 0, 5]);
        assert!(summary.worst[4].is_some());
        // Failed runs are not results: no final error, no margin counted.
        assert!(summary.final_image_error.is_empty() && summary.worst_margin.is_none());
    }

    #[test]
    fn starts_csv_is_read_by_a_csv_reader_that_names_the_line_and_column() {
        let sim = preset_simulation("paper-case2");
        let lp = sim.closed_loop();
        let starts = Starts::new(&sim.model, StartSpec::at_rest(Layout::Random(3), Space::Task, 1));
        let mut rows: Vec<Row> = Vec::new();
        run(&lp, &starts, 0..3, &AtomicBool::new(false), |r, _| {
            rows.extend_from_slice(r)
        })
        .unwrap();
        let mut w = RowWriter::new::<Row>(Vec::new()).unwrap();
        for r in &rows {
            w.write(r).unwrap();
        }
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let mut back = Vec::new();
        read_rows::<Row>(text.as_bytes(), |_, r| {
            back.push(r);
            Ok(())
        })
        .unwrap();
        assert_eq!(back, rows);
        let lines: Vec<&str> = text.lines().collect();
        let spoil = |k: usize, with: String| {
            let mut l = lines.clone();
            l[k] = &with;
            let t = l.join("\n") + "\n";
            read_rows::<Row>(t.as_bytes(), |_, _| Ok(()))
                .unwrap_err()
                .to_string()
        };
        // Field 8 (after index, x, v, y and outcome) is time_to_converge.
        let with_field = |k: usize, value: &str| {
            let mut f: Vec<&str> = lines[k].split(',').collect();
            f[8] = value;
            f.join(",")
        };
        let e = spoil(2, with_field(2, "x"));
        assert!(
            e.starts_with("line 3: column time_to_converge: \"x\" is not a number"),
            "{e}"
        );
        // A quoted field with a comma is one field (the count still
        // matches), and still not a number.
        let e = spoil(1, with_field(1, "\"1,5\""));
        assert!(
            e.starts_with("line 2: column time_to_converge: \"1,5\" is not a number"),
            "{e}"
        );
        // A row cut short.
        let e = spoil(3, lines[3][..lines[3].len() / 2].to_string());
        assert!(e.starts_with("line 4: expected"), "{e}");
        // An unknown outcome, with the names allowed.
        let e = spoil(1, lines[1].replacen(",converged,", ",arrived,", 1));
        assert!(
            e.contains("column outcome: \"arrived\" is not one of converged, left_fov"),
            "{e}"
        );
        // Another kind of sweep's header.
        let e = read_rows::<Row<3>>(text.as_bytes(), |_, _| Ok(()))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("line 1: the header"), "{e}");
        // The caller's check is reported at its line too.
        let e = read_rows::<Row>(text.as_bytes(), |_, r| {
            if r.index == 1 {
                Err("no".into())
            } else {
                Ok(())
            }
        })
        .unwrap_err()
        .to_string();
        assert_eq!(e, "line 3: no");
    }

    #[test]
    fn starts_are_a_function_of_their_index_and_inside() {
        let s = Scenario::load("paper-case2").unwrap();
        for space in [Space::Task, Space::Image] {
            let a = Starts::new(&s.model, StartSpec::at_rest(Layout::Random(50), space, 9));
            let b = Starts::new(&s.model, StartSpec::at_rest(Layout::Random(50), space, 9));
            for i in (0..50).rev() {
                let p = a.start(i).unwrap().point;
                assert_eq!(p, b.start(i).unwrap().point);
                assert!(s.model.rig().unwrap().visibility(p).is_ok());
            }
        }
        let g = Starts::new(&s.model, StartSpec::at_rest(Layout::Grid(100), Space::Task, 0));
        assert_eq!(g.count(), 100);
        assert!((0..100).filter(|&i| g.start(i).is_some()).count() > 20);
    }

    #[test]
    fn start_counts_that_do_not_fit_are_too_large() {
        assert_eq!(parse_layout("grid:100"), Ok(Layout::Grid(100)));
        for s in [
            "grid:18446744073709551615",
            "grid:18446744073709551616",
            "random:1000000001",
        ] {
            assert!(matches!(parse_layout(s), Err(LayoutError::TooMany(_))), "{s}");
        }
        for s in ["grid:x", "grid:-1", "grid:", "grid:1e3"] {
            assert!(matches!(parse_layout(s), Err(LayoutError::NotWhole(_))), "{s}");
        }
        assert_eq!(
            parse_layout("random:0").unwrap_err().to_string(),
            "--starts \"random:0\": N must be ≥ 1"
        );
        assert!(matches!(parse_layout("ring:3"), Err(LayoutError::Form(_))));
        // The largest grid's side squared fits, and so does every index.
        let side = (MAX_STARTS as f64).sqrt().ceil() as u64;
        assert!(side.checked_mul(side).is_some_and(|n| n < 2 * MAX_STARTS));
    }

    #[test]
    fn histogram_quantiles_are_within_a_bin() {
        let mut h = Histogram::default();
        for i in 1..=1000 {
            h.add(i as f64);
        }
        // Small enough to keep: exact order statistics.
        assert!(h.is_exact());
        assert_eq!(h.quantile(0.5), Some(500.0));
        assert_eq!(h.quantile(0.95), Some(950.0));
        assert_eq!(h.quantile(1.0), Some(1000.0));
        assert_eq!(h.quantile(0.0), Some(1.0));
        // Beyond the cap, bin centres within ±1.2%.
        for i in 1001..=EXACT_UP_TO + 1 {
            h.add((i % 1000 + 1) as f64);
        }
        assert!(!h.is_exact());
        let q = h.quantile(0.5).unwrap();
        assert!((q / 500.0 - 1.0).abs() < 0.025, "{q}");
    }
}
