//! `fovservo sweep`: basin-of-attraction sweeps, sharded if need be.
//!
//! Rows stream to `starts.csv` (a temporary file renamed at the end, so an
//! interrupted sweep leaves a whole file of what was done); the summary is a
//! fold over the rows; only a bounded sample of rows is kept for the plots,
//! so memory stays flat in the number of starts.

use std::io::{self, BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use fovservo_sim::scenario::ScenarioFile;
use fovservo_sim::sweep::{self, Layout, Row, StartError, Starts, Summary, SweepLoop, SweepRow};
use serde_json::{json, Value};

pub use crate::cmd::args::StartArgs;
use crate::cmd::args::{ReportArgs, RunArgs};
pub use crate::cmd::rig::plots;
use crate::cmd::rig::{with_rig, CompareRig, RigJob};
use crate::output::{fail, finish, push_wrote, signals, OutDir, EXIT_INVALID};

/// Rows kept for the basin plots at most.
pub const PLOT_ROWS: usize = 20_000;
/// Exit code of an interrupted sweep.
const EXIT_INTERRUPTED: u8 = 130;

/// Arguments of `fovservo sweep`.
#[derive(clap::Args)]
#[command(
    after_help = "Writes starts.csv (one row a start), summary.json and basin maps to DIR.\n\
Starts: random:N (N uniform starts) or grid:N (a ⌈√N⌉² lattice over the safe set's box, outside points dropped).\n\
Shards: --shard I/N runs the I-th of N contiguous slices (I from 1); `fovservo merge DIR...` combines them.\n\
Examples:\n  fovservo sweep paper-case2 --starts random:10000\n  fovservo sweep paper-case1 --starts grid:2500 --space image --max-speed 0.5",
    mut_arg("out", |a| a.help("Output folder [default: fovservo-out/<scenario>-sweep]")),
    mut_arg("json", |a| a.help("Print summary.json on stdout")),
    mut_arg("no_plots", |a| a.help("Skip the basin maps"))
)]
pub struct Args {
    /// A scenario file or a built-in preset.
    pub scenario: String,
    /// The starts.
    #[command(flatten)]
    pub start: StartArgs,
    /// Run the I-th of N slices, `I/N` with 1 ≤ I ≤ N.
    #[arg(long)]
    pub shard: Option<String>,
    /// The output folder and the overrides.
    #[command(flatten)]
    pub run: RunArgs,
    /// What it prints and plots.
    #[command(flatten)]
    pub report: ReportArgs,
}

/// `starts.csv` while a sweep writes it, in the run's staging folder: it
/// appears in the output folder only with the rest of the run's files.
pub struct RowsFile {
    path: PathBuf,
    shown: PathBuf,
    out: sweep::RowWriter<BufWriter<std::fs::File>>,
}

impl RowsFile {
    /// Creates the staged `starts.csv` for rows of kind `R` and writes the
    /// header.
    ///
    /// # Errors
    /// The file that could not be written.
    pub fn create<R: sweep::SweepRow>(dir: &OutDir) -> Result<Self, String> {
        let file = dir.create_file("starts.csv")?;
        let path = dir.path().join("starts.csv");
        let shown = dir.final_dir().join("starts.csv");
        let out = sweep::RowWriter::new::<R>(BufWriter::new(file))
            .map_err(|e| format!("{}: {e}", shown.display()))?;
        Ok(Self { path, shown, out })
    }

    /// Writes one row.
    ///
    /// # Errors
    /// The write error.
    pub fn write<R: sweep::SweepRow>(&mut self, row: &R) -> io::Result<()> {
        self.out.write(row)
    }

    /// Flushes and syncs; the staged path.
    ///
    /// # Errors
    /// The file that could not be written.
    pub fn finish(self) -> Result<PathBuf, String> {
        let shown = self.shown;
        self.out
            .finish()
            .and_then(|mut w| {
                w.flush()?;
                w.get_ref().sync_all()
            })
            .map_err(|e| format!("{}: {e}", shown.display()))?;
        Ok(self.path)
    }
}

/// The stop flag of a sweep: set by Ctrl-C or SIGTERM (handlers installed
/// here, once a process), and checked inside every run.
pub fn stop_on_interrupt() -> &'static AtomicBool {
    signals::stop_on_interrupt();
    fovservo_sim::interrupt::flag()
}

/// The exit code of an interrupted sweep (130 for Ctrl-C, 143 for SIGTERM).
pub fn interrupted_code() -> ExitCode {
    ExitCode::from(signals::exit_code().unwrap_or(EXIT_INTERRUPTED))
}

/// The progress bar of `n` starts, on a terminal unless quiet.
pub fn progress(quiet: bool, n: usize) -> Option<indicatif::ProgressBar> {
    (!quiet && io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(n as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} starts  {rate}  ETA {eta}")
                .map(|st| {
                    st.with_key(
                        "rate",
                        |state: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                            let _ = w.write_str(&crate::human::rate(state.per_sec(), "starts"));
                        },
                    )
                })
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    })
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--shard {s:?}: expected I/N with 1 ≤ I ≤ N, e.g. --shard 3/8");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let whole = |t: &str| !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit());
    if !whole(i) || !whole(n) {
        return Err(bad());
    }
    let too_large = || format!("--shard {s:?}: too large; at most {} shards", sweep::MAX_STARTS);
    let (i, n): (usize, usize) = (
        i.parse().map_err(|_| too_large())?,
        n.parse().map_err(|_| too_large())?,
    );
    if n as u64 > sweep::MAX_STARTS {
        return Err(too_large());
    }
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

/// The index range of shard `i` of `n` over `count` candidates.
///
/// In 128-bit arithmetic: `count · i` overflows a `usize` for large sweeps;
/// the bounds themselves are at most `count`.
pub fn shard_range(count: usize, i: usize, n: usize) -> std::ops::Range<usize> {
    let bound = |k: usize| {
        let b = count as u128 * k as u128 / n.max(1) as u128;
        usize::try_from(b).unwrap_or(count)
    };
    bound(i.saturating_sub(1))..bound(i)
}

/// How a row shows as a worst start in `summary.json`.
pub trait WorstJson {
    /// The row's start, velocity, image and end.
    fn worst_json(&self) -> Value;
}

impl<const N: usize> WorstJson for Row<N> {
    fn worst_json(&self) -> Value {
        let r = self;
        json!({
            "index": r.index, "start": r.start.point.as_slice(),
            "velocity": r.start.velocity.as_slice(), "image": r.image.as_slice(),
            "t_end": r.t_end, "time_to_converge": r.time_to_converge, "exit_limit": r.exit_limit,
            "final_image_error": r.final_image_error, "min_margin": r.min_margin,
            "failure": r.failure.map(|f| f.as_str()),
        })
    }
}

/// What a kind of row adds to a sweep's `summary.json` and report beyond
/// the shared fold: nothing for the planar and stereo rigs' [`Row`], the
/// arm's own totals for a Panda preset.
pub trait SweepExtra<R> {
    /// Folds one row in.
    fn add(&mut self, row: &R);
    /// Appends its keys to `summary.json`.
    fn annotate(&self, summary: &mut Value);
    /// Its lines of the short report.
    fn report(&self) -> String;
}

impl<const N: usize> SweepExtra<Row<N>> for () {
    fn add(&mut self, _: &Row<N>) {}
    fn annotate(&self, _: &mut Value) {}
    fn report(&self) -> String {
        String::new()
    }
}

/// How the summary's quantiles are computed.
pub const QUANTILE_NOTE: &str = "quantiles are exact order statistics (rank ceil(q n)) up to 200000 values (\"exact\": true); beyond, the centre of a log-histogram bin, 100 bins a decade (within 1.2%)";

/// `summary.json` from a fold over rows (planar or stereo).
pub fn summary_json<R: WorstJson>(s: &Summary<R>, meta: &Value) -> Value {
    let names = fovservo_sim::Outcome::ALL.map(|o| o.as_str());
    let total = s.total.max(1) as f64;
    let q = |h: &sweep::Histogram| {
        json!({
            "min": h.min(), "p50": h.quantile(0.5), "p90": h.quantile(0.9),
            "p95": h.quantile(0.95), "p99": h.quantile(0.99), "max": h.max(), "count": h.len(),
            "exact": h.is_exact(),
        })
    };
    let mut outcomes = serde_json::Map::new();
    let mut fractions = serde_json::Map::new();
    let mut worst = serde_json::Map::new();
    for (k, name) in names.iter().enumerate() {
        outcomes.insert(name.to_string(), json!(s.outcomes[k]));
        fractions.insert(name.to_string(), json!(s.outcomes[k] as f64 / total));
        worst.insert(
            name.to_string(),
            s.worst[k].as_ref().map_or(Value::Null, |w| w.row.worst_json()),
        );
    }
    json!({
        "fovservo": env!("CARGO_PKG_VERSION"),
        "sweep": meta,
        "total": s.total,
        "outcomes": outcomes,
        "fractions": fractions,
        "time_to_converge": q(&s.time_to_converge),
        "min_fov_margin": q(&s.min_margin),
        "worst_fov_margin": s.worst_margin,
        "left_safe_set_in_view": s.left_safe_set,
        "min_one_minus_phi": q(&s.min_one_minus_phi),
        "path_ratio": q(&s.path_ratio),
        "final_image_error": q(&s.final_image_error),
        "certificate": { "held": s.certified[0], "failed": s.certified[1], "exits_among_certified": s.certified_exits,
                         "raised_alpha": s.raised_alpha,
                         "left_safe_set_among_certified": s.certified_left_safe_set,
                         "no_safe_command_among_certified": s.certified_no_safe_command },
        "shield": if s.shield[0] > 0 {
            json!({ "frames": s.shield[0], "frames_scaled": s.shield[1], "fraction_scaled": s.shield[1] as f64 / s.shield[0] as f64,
                    "starts_with_a_scaled_frame": s.shield[2], "min_factor": s.shield_min_factor,
                    "frames_energy_not_kept": s.shield[3], "frames_no_safe_command": s.shield[4],
                    "starts_with_no_safe_command": s.shield[5] })
        } else { Value::Null },
        "worst": worst,
        "note": QUANTILE_NOTE,
    })
}

/// Prints the short report of a summary.
pub fn report(summary: &Value, written: &[PathBuf]) -> String {
    report_with(summary, "", written)
}

/// [`report`] with `extra` lines (a kind of row's own, [`SweepExtra`])
/// before the files written.
fn report_with(summary: &Value, extra: &str, written: &[PathBuf]) -> String {
    let mut s = String::new();
    let total = summary["total"].as_u64().unwrap_or(0);
    s.push_str(&format!("{total} starts:"));
    for o in fovservo_sim::Outcome::ALL {
        let k = o.as_str();
        let n = summary["outcomes"][k].as_u64().unwrap_or(0);
        if n == 0 && o == fovservo_sim::Outcome::IntegrationFailed {
            continue;
        }
        s.push_str(&format!(
            "  {k} {n} ({:.2}%)",
            100.0 * n as f64 / total.max(1) as f64
        ));
    }
    s.push('\n');
    if let (Some(n), Some(range)) = (
        summary["sweep"]["layout"]["grid"].as_u64(),
        summary["sweep"]["shard"]["range"].as_array(),
    ) {
        // A lattice point outside the safe set is no start: say so, or
        // `grid:9` that runs 5 starts looks like a lost 4.
        let points = range[1].as_u64().unwrap_or(0) - range[0].as_u64().unwrap_or(0);
        if points != total {
            s.push_str(&format!(
                "grid:{n}: the starts are the {total} of the lattice's {points} points that lie inside the safe set\n"
            ));
        }
    }
    let t = &summary["time_to_converge"];
    if let (Some(p50), Some(p95)) = (t["p50"].as_f64(), t["p95"].as_f64()) {
        // Exact quantiles to the millisecond; binned ones (±1.2%) to the
        // three digits they have.
        let exact = t["exact"].as_bool().unwrap_or(false);
        let q = |v: f64| {
            if exact {
                format!("{v:.3}")
            } else {
                format!("≈{}", crate::human::sig(v, 3))
            }
        };
        s.push_str(&format!(
            "time to converge (converged starts): median {} s, 95th percentile {} s, max {:.3} s\n",
            q(p50),
            q(p95),
            t["max"].as_f64().unwrap_or(0.0)
        ));
    }
    if let Some(m) = summary["worst_fov_margin"].as_f64() {
        s.push_str(&format!(
            "worst FOV margin of the starts that stayed in view: {} (normalised image units; 0 = on the edge)\n",
            crate::human::sig(m, 3)
        ));
    }
    let cert = &summary["certificate"];
    if let (Some(held), Some(failed)) = (cert["held"].as_u64(), cert["failed"].as_u64()) {
        if held + failed > 0 {
            let raised = cert["raised_alpha"].as_u64().unwrap_or(0);
            s.push_str(&format!(
                "energy certificate: held for {held} starts{}, failed for {failed}; exits among certified: {}\n",
                if raised > 0 {
                    format!(" ({raised} of them with α raised for the start, controller.alpha_per_start)")
                } else {
                    String::new()
                },
                cert["exits_among_certified"].as_u64().unwrap_or(0)
            ));
        }
    }
    if summary["outcomes"]["time_limit"].as_u64().is_some_and(|n| n > 0) {
        s.push_str(
            "time_limit: still on its way to the goal when the simulation's end time (sim.t_end) came.\n",
        );
    }
    let worst = &summary["worst"]["integration_failed"];
    // A failure of a kind the integrator names (a Panda run stopped at the
    // rank floor has none: its own report line says so).
    let why = worst["failure"]
        .as_str()
        .and_then(fovservo_sim::closed_loop::FailureKind::parse)
        .map(|k| k.describe());
    if let (Some(n), Some(why)) = (
        summary["outcomes"]["integration_failed"]
            .as_u64()
            .filter(|n| *n > 0),
        why,
    ) {
        s.push_str(&format!(
            "integration_failed: for {n} starts the integrator could not go on (starts.csv's failure column says why; \
             the earliest, start {} at t = {} s: {why}); their other columns hold the run up to there.\n",
            worst["index"],
            worst["t_end"].as_f64().map_or("?".into(), |t| crate::human::sig(t, 3)),
        ));
    }
    if let Some(n) = summary["left_safe_set_in_view"].as_u64().filter(|n| *n > 0) {
        s.push_str(&format!(
            "{n} starts left the NF's safe set (beyond a collar) while staying in view\n"
        ));
    }
    if summary["interrupted"].as_bool() == Some(true) {
        s.push_str("INTERRUPTED: the files hold the starts done so far.\n");
    }
    s.push_str(extra);
    push_wrote(&mut s, written);
    s
}

/// Runs `fovservo sweep` on a scenario of either rig.
pub fn run(args: Args) -> ExitCode {
    if crate::cmd::panda::is_preset(&args.scenario) {
        return crate::cmd::panda::run_sweep(&args);
    }
    if let Err(e) = sweep::parse_layout(&args.start.layout.starts) {
        return fail(e, EXIT_INVALID);
    }
    let shard = match args.shard.as_deref().map(parse_shard).transpose() {
        Ok(s) => s.unwrap_or((1, 1)),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    struct Job<'a>(&'a Args, (usize, usize));
    impl RigJob for Job<'_> {
        type Out = ExitCode;
        fn run<R: CompareRig<N>, const N: usize>(self, rig: &R) -> ExitCode {
            sweep_rig(self.0, self.1, rig)
        }
    }
    match crate::cmd::simulate::load_any(&args.scenario, &args.run.set)
        .map(|s| with_rig(&s, Job(&args, shard)))
    {
        Ok(Ok(code)) => code,
        Ok(Err(e)) => fail(e, EXIT_INVALID),
        Err(e) => fail(e, EXIT_INVALID),
    }
}

/// The sweep of a scenario's own law (behind its shield) on either rig.
fn sweep_rig<R: CompareRig<N>, const N: usize>(args: &Args, shard: (usize, usize), rig: &R) -> ExitCode {
    let law = rig.law();
    let spec = match args.start.spec(law.order()) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let lp = rig.loop_with(law, rig.shield());
    let job = Job {
        args,
        shard,
        name: rig.name(),
        file: Some(rig.file()),
        law: law.name(),
    };
    let starts = Starts::new(rig.space(), spec);
    let goal_image = lp.goal_image();
    job.run(
        starts.count(),
        |i| sweep::row(&lp, &starts, i, goal_image),
        &mut (),
        |dir, kept, total| rig.sweep_plots(dir, &lp, kept, total),
    )
}

/// One sweep as the command runs it: its arguments, shard and scenario
/// (its file, `None` for a preset built in code).
pub struct Job<'a> {
    /// The command's arguments.
    pub args: &'a Args,
    /// Shard `I` of `N`.
    pub shard: (usize, usize),
    /// The scenario's name.
    pub name: String,
    /// The scenario file.
    pub file: Option<&'a ScenarioFile>,
    /// The law's name.
    pub law: &'static str,
}

impl Job<'_> {
    /// Runs the shard of `count` candidates, start i by `one(i)`, and
    /// writes `starts.csv`, `summary.json` (with `extra`'s keys) and
    /// (`draw(dir, kept rows, total)`) the plots; prints the report.
    pub fn run<R: SweepRow + WorstJson>(
        &self,
        count: usize,
        one: impl Fn(usize) -> Result<Option<R>, StartError> + Sync,
        extra: &mut impl SweepExtra<R>,
        draw: impl FnOnce(&Path, &[R], u64) -> Result<Vec<PathBuf>, String>,
    ) -> ExitCode {
        let args = self.args;
        let (si, sn) = self.shard;
        let range = shard_range(count, si, sn);
        let outdir = match args.run.out_dir(&format!("{}-sweep", self.name)) {
            Ok(o) => o,
            Err(e) => return fail(e, 1),
        };
        let layout = match sweep::parse_layout(&args.start.layout.starts) {
            Ok(Layout::Grid(n)) => json!({"grid": n}),
            Ok(Layout::Random(n)) => json!({"random": n}),
            Err(e) => return fail(e, EXIT_INVALID),
        };
        let meta = json!({
            "scenario": self.name,
            "scenario_toml": self.file.map(|f| toml::to_string(f).unwrap_or_default()),
            "controller": self.law,
            "starts": args.start.layout.starts,
            "layout": layout,
            "space": args.start.space,
            "seed": args.start.layout.seed,
            "max_speed": args.start.max_speed,
            "candidates": count,
            "shard": { "index": si, "of": sn, "range": [range.start, range.end] },
        });

        let stop = stop_on_interrupt();
        let mut csv = match RowsFile::create::<R>(&outdir) {
            Ok(f) => f,
            Err(e) => return fail(e, 1),
        };
        let bar = progress(args.report.quiet, range.end - range.start);
        let stride = (range.end - range.start).div_ceil(PLOT_ROWS).max(1);
        let mut summary = Summary::default();
        let mut kept: Vec<R> = Vec::new();
        let mut write_error: Option<io::Error> = None;
        let started = Instant::now();
        let result = sweep::run_indexed(range.clone(), stop, one, |rows, done| {
            for r in rows {
                summary.add(r);
                extra.add(r);
                if (r.index() - range.start) % stride == 0 {
                    kept.push(*r);
                }
                if write_error.is_none() {
                    if let Err(e) = csv.write(r) {
                        write_error = Some(e);
                    }
                }
            }
            if let Some(b) = &bar {
                b.inc(done as u64);
            }
        });
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let interrupted = match (result, write_error) {
            (Ok(i), None) => i,
            (Err(e), _) => return fail(e, 1),
            (_, Some(e)) => return fail(format!("starts.csv: {e}"), 1),
        };
        let csv_path = match csv.finish() {
            Ok(p) => p,
            Err(e) => return fail(e, 1),
        };
        let elapsed = started.elapsed().as_secs_f64();
        let mut out = summary_json(&summary, &meta);
        out["interrupted"] = json!(interrupted);
        out["elapsed_s"] = json!(elapsed);
        out["starts_per_second"] = json!(summary.total as f64 / elapsed.max(1e-9));
        extra.annotate(&mut out);
        let text = serde_json::to_string_pretty(&out).unwrap_or_default();
        let files = || -> Result<Vec<PathBuf>, String> {
            let mut written = vec![csv_path, outdir.write("summary.json", text.as_bytes())?];
            if !args.report.no_plots {
                written.extend(draw(outdir.path(), &kept, summary.total)?);
            }
            Ok(written)
        };
        let written = match files().and_then(|w| outdir.commit(&w)) {
            Ok(w) => w,
            Err(e) => return fail(e, 1),
        };
        let extra = extra.report();
        let text = args
            .report
            .text(|| format!("{text}\n"), || report_with(&out, &extra, &written));
        finish(
            &text,
            if interrupted {
                interrupted_code()
            } else {
                ExitCode::SUCCESS
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_ranges_tile_any_count_without_overflow() {
        for count in [0, 1, 7, 1000, usize::MAX / 2, usize::MAX] {
            for n in [1, 2, 3, 8] {
                let mut at = 0;
                for i in 1..=n {
                    let r = shard_range(count, i, n);
                    assert_eq!(r.start, at, "count {count}, shard {i}/{n}");
                    assert!(r.end >= r.start);
                    at = r.end;
                }
                assert_eq!(at, count, "count {count} in {n} shards");
            }
        }
        assert_eq!(shard_range(1_000_000_000, 2, 2), 500_000_000..1_000_000_000);
    }

    #[test]
    fn shards_that_do_not_fit_are_refused_as_too_large() {
        assert_eq!(parse_shard("3/8"), Ok((3, 8)));
        assert!(parse_shard("1/18446744073709551616")
            .unwrap_err()
            .contains("too large"));
        assert!(parse_shard("0/2").unwrap_err().contains("expected I/N"));
        assert!(parse_shard("-1/2").unwrap_err().contains("expected I/N"));
    }
}
