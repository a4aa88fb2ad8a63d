//! `fovservo merge DIR... --out DIR`: combine sweep shards.
//!
//! Reads each shard's `starts.csv` and `summary.json`, checks that they come
//! from the same sweep and do not overlap, and folds the rows in index order:
//! the result equals the unsharded sweep's, bit for bit (but for timings).

use std::io::{self, BufRead, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use fovservo_sim::sweep::{Row, RowWriter, Summary, SweepRow};
use fovservo_sim::AnyScenario;
use serde_json::{json, Value};

use crate::cmd::sweep::{plots, report, summary_json, WorstJson, PLOT_ROWS};
use crate::output::{fail, finish, OutDir, EXIT_INVALID};

/// Arguments of `fovservo merge`.
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  fovservo sweep paper-case2 --starts random:2000 --shard 1/2 --out shard1\n  fovservo sweep paper-case2 --starts random:2000 --shard 2/2 --out shard2\n  fovservo merge shard1 shard2 --out merged"
)]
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
    /// Merge even when shards are missing (the summary then says
    /// `"partial": true` and which starts are missing).
    #[arg(long)]
    pub partial: bool,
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

impl CsvRow for Row<3> {
    fn plots(dir: &Path, scenario_toml: &str, rows: &[Self], name: &str) -> Result<Vec<PathBuf>, String> {
        match scenario_of(scenario_toml)? {
            AnyScenario::Stereo(s) => crate::plot::stereo::stereo_basins(dir, name, &s.model, rows)
                .map_err(|e| format!("plotting: {e}")),
            AnyScenario::Planar(_) => Err("the shards hold stereo rows but a planar scenario".into()),
        }
    }
}

/// The largest `summary.json` read from a shard \[bytes\] (a summary is a few
/// KiB; the cap keeps a wrong path from filling memory).
const MAX_SUMMARY_BYTES: u64 = 64 << 20;

/// Runs `fovservo merge`: planar or stereo rows, as the first shard's
/// `starts.csv` header says.
pub fn run(args: Args) -> ExitCode {
    let header = args
        .dirs
        .first()
        .map(|d| d.join("starts.csv"))
        .filter(|p| p.is_file())
        .and_then(|p| std::fs::File::open(p).ok())
        .and_then(|f| io::BufReader::new(f.take(1 << 16)).lines().next())
        .and_then(Result::ok);
    if header.as_deref() == Some(Row::<3>::header().as_str()) {
        merge::<Row<3>>(args)
    } else {
        merge::<Row>(args)
    }
}

/// One shard as read: its sweep description, its range and its rows.
struct Shard {
    meta: Value,
    range: (u64, u64),
    of: (u64, u64),
}

/// Reads one shard folder, checking that its rows are exactly what its
/// summary says: indices inside its range, strictly increasing, as many
/// as its total.
fn read_shard<R: CsvRow>(d: &Path, rows: &mut Vec<R>) -> Result<Shard, String> {
    let summary_path = d.join("summary.json");
    let text = fovservo_sim::files::read_bounded(&summary_path, MAX_SUMMARY_BYTES)
        .map_err(|e| format!("{e}; is {} a sweep output folder?", d.display()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", summary_path.display()))?;
    match v["interrupted"].as_bool() {
        Some(false) => {}
        Some(true) => {
            return Err(format!(
                "{} is an interrupted shard; run it again before merging",
                d.display()
            ))
        }
        None => {
            return Err(format!(
                "{}: no \"interrupted\": false; only the summary of a finished sweep shard can be merged",
                summary_path.display()
            ))
        }
    }
    let meta = v["sweep"].clone();
    let num = |p: &Value, what: &str| {
        p.as_u64().ok_or_else(|| {
            format!(
                "{}: sweep.{what} is missing or not a count",
                summary_path.display()
            )
        })
    };
    let range = (
        num(&meta["shard"]["range"][0], "shard.range")?,
        num(&meta["shard"]["range"][1], "shard.range")?,
    );
    let of = (
        num(&meta["shard"]["index"], "shard.index")?,
        num(&meta["shard"]["of"], "shard.of")?,
    );
    let total = v["total"]
        .as_u64()
        .ok_or_else(|| format!("{}: total is missing or not a count", summary_path.display()))?;
    if range.0 > range.1 {
        return Err(format!(
            "{}: shard range {range:?} is reversed",
            summary_path.display()
        ));
    }
    let csv_path = d.join("starts.csv");
    let meta_csv = std::fs::metadata(&csv_path).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    if !meta_csv.is_file() {
        return Err(format!("{}: not a regular file", csv_path.display()));
    }
    let f = std::fs::File::open(&csv_path).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let mut last: Option<usize> = None;
    let mut count = 0u64;
    fovservo_sim::sweep::read_rows(io::BufReader::new(f), |_, r: R| {
        let i = r.index();
        if (i as u64) < range.0 || (i as u64) >= range.1 {
            return Err(format!(
                "start {i} is outside this shard's range {}..{} (rows of another shard?)",
                range.0, range.1
            ));
        }
        if let Some(l) = last.filter(|&l| i <= l) {
            return Err(format!(
                "start {i} after start {l}: rows must be in increasing order, each once"
            ));
        }
        last = Some(i);
        count += 1;
        rows.push(r);
        Ok(())
    })
    .map_err(|e| format!("{}: {e}", csv_path.display()))?;
    if count != total {
        return Err(format!(
            "{}: {count} rows, but its summary.json counts {total} starts: the file was cut or edited",
            csv_path.display()
        ));
    }
    Ok(Shard { meta, range, of })
}

fn merge<R: CsvRow>(args: Args) -> ExitCode {
    let mut shards: Vec<Shard> = Vec::new();
    let mut rows: Vec<R> = Vec::new();
    for d in &args.dirs {
        match read_shard(d, &mut rows) {
            Ok(s) => shards.push(s),
            Err(e) => return fail(e, EXIT_INVALID),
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
    if shards.iter().any(|s| strip(&s.meta) != strip(&shards[0].meta)) {
        return fail(
            "the folders come from different sweeps (scenario, starts, seed, space or speed differ)",
            EXIT_INVALID,
        );
    }
    let candidates = shards[0].meta["candidates"].as_u64().unwrap_or(0);
    let mut ranges: Vec<(u64, u64)> = shards.iter().map(|s| s.range).collect();
    ranges.sort_unstable();
    if ranges.windows(2).any(|w| w[1].0 < w[0].1) {
        return fail("the shards overlap; give each shard once", EXIT_INVALID);
    }
    let mut missing: Vec<(u64, u64)> = Vec::new();
    let mut at = 0;
    for &(a, b) in &ranges {
        if a > at {
            missing.push((at, a));
        }
        at = at.max(b);
    }
    if at < candidates {
        missing.push((at, candidates));
    }
    let complete = missing.is_empty();
    if !complete && !args.partial {
        let of = shards[0].of.1;
        let have: Vec<String> = {
            let mut v: Vec<u64> = shards.iter().map(|s| s.of.0).collect();
            v.sort_unstable();
            v.iter().map(|i| format!("{i}/{of}")).collect()
        };
        return fail(
            format!(
                "the shards do not cover the sweep: starts {} are missing (have shards {}); give every shard, or --partial to merge what is here",
                missing.iter().map(|(a, b)| format!("{a}..{b}")).collect::<Vec<_>>().join(", "),
                have.join(", ")
            ),
            EXIT_INVALID,
        );
    }
    rows.sort_by_key(|r| r.index());
    let mut summary = Summary::default();
    for r in &rows {
        summary.add(r);
    }
    let mut meta = shards[0].meta.clone();
    meta["shard"] = if complete {
        json!({ "index": 1, "of": 1, "range": [0, candidates] })
    } else {
        json!({ "merged_ranges": ranges, "missing_ranges": missing })
    };
    let mut out = summary_json(&summary, &meta);
    out["interrupted"] = json!(false);
    if !complete {
        out["partial"] = json!(true);
    }
    let outdir = match OutDir::create(&args.out) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    let write_csv = || -> Result<PathBuf, String> {
        let file = outdir.create_file("starts.csv")?;
        let shown = |e: io::Error| format!("{}: {e}", args.out.join("starts.csv").display());
        let mut w = RowWriter::new::<R>(BufWriter::new(file)).map_err(shown)?;
        for r in &rows {
            w.write(r).map_err(shown)?;
        }
        let mut w = w.finish().map_err(shown)?;
        w.flush().map_err(shown)?;
        w.get_ref().sync_all().map_err(shown)?;
        Ok(outdir.path().join("starts.csv"))
    };
    let mut written = match write_csv() {
        Ok(p) => vec![p],
        Err(e) => return fail(e, 1),
    };
    match outdir.write(
        "summary.json",
        serde_json::to_string_pretty(&out).unwrap_or_default().as_bytes(),
    ) {
        Ok(p) => written.push(p),
        Err(e) => return fail(e, 1),
    }
    if !args.no_plots {
        let Some(toml) = meta["scenario_toml"].as_str() else {
            return fail("the shards' summary.json holds no scenario_toml", EXIT_INVALID);
        };
        let stride = rows.len().div_ceil(PLOT_ROWS).max(1);
        let kept: Vec<R> = rows.iter().step_by(stride).copied().collect();
        let name = meta["scenario"].as_str().unwrap_or("sweep").to_string();
        match R::plots(outdir.path(), toml, &kept, &name) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(e, 1),
        }
    }
    let written = match outdir.commit(&written) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    if args.quiet {
        return ExitCode::SUCCESS;
    }
    let mut text = report(&out, &written);
    if !complete {
        text.push_str("PARTIAL: some shards are missing; summary.json says which starts.\n");
    }
    finish(&text, ExitCode::SUCCESS)
}
