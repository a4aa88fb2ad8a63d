//! `fovservo merge DIR... --out DIR`: combine sweep shards.
//!
//! Reads each shard's `starts.csv` and `summary.json`, checks that they come
//! from the same sweep and do not overlap, and folds the rows in index order:
//! the result equals the unsharded sweep's, bit for bit (but for timings).

use std::io::{self, BufRead, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use fovservo_sim::stereo::sweep::StereoRow;
use fovservo_sim::sweep::{Row, Summary, SweepRow};
use fovservo_sim::AnyScenario;
use serde_json::{json, Value};

use crate::cmd::sweep::{plots, report, summary_json, WorstJson, PLOT_ROWS};
use crate::output::{fail, write_stdout, EXIT_INVALID};
use crate::report::{temp_path, write_atomic};

/// Arguments of `fovservo merge`.
#[derive(clap::Args)]
pub struct Args {
    /// Shard output folders (each with starts.csv and summary.json).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "fovservo-out/merged")]
    pub out: PathBuf,
    /// Skip the basin maps.
    #[arg(long)]
    pub no_plots: bool,
    /// Print nothing but errors.
    #[arg(long)]
    pub quiet: bool,
}

/// A row of `starts.csv`, planar or stereo, and how its sweep is drawn.
trait CsvRow: SweepRow + WorstJson {
    /// The basin maps of (a sample of) the merged rows, for the scenario
    /// the shards carry.
    fn plots(dir: &Path, scenario_toml: &str, rows: &[Self], name: &str) -> Result<Vec<PathBuf>, String>;
}

/// The shards' scenario.
fn scenario_of(toml: &str) -> Result<AnyScenario, String> {
    AnyScenario::from_toml(toml)
        .map_err(|e| format!("the shards' summary.json holds no valid scenario_toml: {e}"))
}

impl CsvRow for Row {
    fn plots(dir: &Path, scenario_toml: &str, rows: &[Self], name: &str) -> Result<Vec<PathBuf>, String> {
        match scenario_of(scenario_toml)? {
            AnyScenario::Planar(s) => plots(dir, &s, rows, name),
            AnyScenario::Stereo(_) => Err("the shards hold planar rows but a stereo scenario".into()),
        }
    }
}

impl CsvRow for StereoRow {
    fn plots(dir: &Path, scenario_toml: &str, rows: &[Self], name: &str) -> Result<Vec<PathBuf>, String> {
        match scenario_of(scenario_toml)? {
            AnyScenario::Stereo(s) => crate::plot::stereo::stereo_basins(dir, name, &s.phi, rows)
                .map_err(|e| format!("plotting: {e}")),
            AnyScenario::Planar(_) => Err("the shards hold stereo rows but a planar scenario".into()),
        }
    }
}

/// Runs `fovservo merge`: planar or stereo rows, as the first shard's
/// `starts.csv` header says.
pub fn run(args: Args) -> ExitCode {
    let header = args
        .dirs
        .first()
        .and_then(|d| std::fs::File::open(d.join("starts.csv")).ok())
        .and_then(|f| io::BufReader::new(f).lines().next())
        .and_then(Result::ok);
    if header.as_deref() == Some(StereoRow::HEADER) {
        merge::<StereoRow>(args)
    } else {
        merge::<Row>(args)
    }
}

fn merge<R: CsvRow>(args: Args) -> ExitCode {
    let mut metas: Vec<Value> = Vec::new();
    let mut rows: Vec<R> = Vec::new();
    for d in &args.dirs {
        let text = match std::fs::read_to_string(d.join("summary.json")) {
            Ok(t) => t,
            Err(e) => {
                return fail(
                    format!(
                        "{}: {e}; is it a sweep output folder?",
                        d.join("summary.json").display()
                    ),
                    EXIT_INVALID,
                )
            }
        };
        let v: Value = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => return fail(format!("{}: {e}", d.join("summary.json").display()), EXIT_INVALID),
        };
        if v["interrupted"].as_bool() == Some(true) {
            return fail(
                format!(
                    "{} is an interrupted shard; run it again before merging",
                    d.display()
                ),
                EXIT_INVALID,
            );
        }
        metas.push(v["sweep"].clone());
        let f = match std::fs::File::open(d.join("starts.csv")) {
            Ok(f) => f,
            Err(e) => return fail(format!("{}: {e}", d.join("starts.csv").display()), EXIT_INVALID),
        };
        for (n, line) in io::BufReader::new(f).lines().enumerate() {
            let line = match line {
                Ok(l) => l,
                Err(e) => return fail(e, 1),
            };
            if n == 0 && line != R::HEADER {
                return fail(
                    format!(
                        "{}: its header does not match the first shard's: the folders hold different kinds of sweep (planar and stereo), or come from different fovservo versions",
                        d.join("starts.csv").display()
                    ),
                    EXIT_INVALID,
                );
            }
            if n == 0 {
                continue;
            }
            match R::from_csv_line(&line) {
                Ok(r) => rows.push(r),
                Err(e) => {
                    return fail(
                        format!("{} line {}: {e}", d.join("starts.csv").display(), n + 1),
                        EXIT_INVALID,
                    )
                }
            }
        }
    }
    // The same sweep: everything in the meta but the shard.
    let strip = |m: &Value| {
        let mut m = m.clone();
        if let Some(o) = m.as_object_mut() {
            o.remove("shard");
        }
        m
    };
    if metas.iter().any(|m| strip(m) != strip(&metas[0])) {
        return fail(
            "the folders come from different sweeps (scenario, starts, seed, space or speed differ)",
            EXIT_INVALID,
        );
    }
    let mut shards: Vec<(u64, u64)> = metas
        .iter()
        .map(|m| {
            (
                m["shard"]["range"][0].as_u64().unwrap_or(0),
                m["shard"]["range"][1].as_u64().unwrap_or(0),
            )
        })
        .collect();
    shards.sort();
    if shards.windows(2).any(|w| w[1].0 < w[0].1) {
        return fail("the shards overlap; give each shard once", EXIT_INVALID);
    }
    rows.sort_by_key(|r| r.index());
    let candidates = metas[0]["candidates"].as_u64().unwrap_or(0);
    let covered: u64 = shards.iter().map(|(a, b)| b - a).sum();
    let mut summary = Summary::default();
    for r in &rows {
        summary.add(r);
    }
    let mut meta = metas[0].clone();
    meta["shard"] = if covered == candidates && shards.first().map(|s| s.0) == Some(0) {
        json!({ "index": 1, "of": 1, "range": [0, candidates] })
    } else {
        json!({ "merged_ranges": shards })
    };
    let mut out = summary_json(&summary, &meta);
    out["interrupted"] = json!(false);
    if let Err(e) = std::fs::create_dir_all(&args.out) {
        return fail(format!("cannot create {}: {e}", args.out.display()), 1);
    }
    let csv_path = args.out.join("starts.csv");
    let tmp = temp_path(&csv_path);
    let write = || -> io::Result<()> {
        let mut w = BufWriter::new(std::fs::File::create(&tmp)?);
        writeln!(w, "{}", R::HEADER)?;
        for r in &rows {
            writeln!(w, "{}", r.to_csv_line())?;
        }
        w.flush()?;
        std::fs::rename(&tmp, &csv_path)
    };
    if let Err(e) = write() {
        return fail(format!("{}: {e}", csv_path.display()), 1);
    }
    let summary_path = args.out.join("summary.json");
    if let Err(e) = write_atomic(
        &summary_path,
        serde_json::to_string_pretty(&out).unwrap_or_default().as_bytes(),
    ) {
        return fail(format!("{}: {e}", summary_path.display()), 1);
    }
    let mut written = vec![csv_path, summary_path];
    if !args.no_plots {
        let Some(toml) = meta["scenario_toml"].as_str() else {
            return fail("the shards' summary.json holds no scenario_toml", EXIT_INVALID);
        };
        let stride = rows.len().div_ceil(PLOT_ROWS).max(1);
        let kept: Vec<R> = rows.iter().step_by(stride).copied().collect();
        let name = meta["scenario"].as_str().unwrap_or("sweep").to_string();
        match R::plots(&args.out, toml, &kept, &name) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(e, 1),
        }
    }
    if !args.quiet {
        let mut stdout = io::stdout().lock();
        let _ = write_stdout(&mut stdout, &report(&out, &written)).and_then(|_| stdout.flush());
    }
    ExitCode::SUCCESS
}
