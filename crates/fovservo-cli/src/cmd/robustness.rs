//! `fovservo robustness`: sweeps over a calibration error of growing size,
//! for the NF law and the classical law (tuned as in `compare`), and a plot
//! of the outcome against the error size.
//!
//! The error is what the controller believes wrongly: the baseline (relative),
//! the focal length (relative), or camera 2's orientation \[rad\] (planar
//! rigs; a stereo pair takes the first two). The camera
//! model (continuous or sampled, with the shield as the scenario says) is
//! otherwise the scenario's.

use std::fmt::Write as _;
use std::process::ExitCode;

use fovservo::ClassicalJacobian;
use fovservo_sim::sweep::{self, Space, StartSpec, Starts, Summary};
use fovservo_sim::AnyScenario;
use serde_json::json;

use crate::cmd::args::{LayoutArgs, RunArgs};
use crate::cmd::rig::{with_rig, CompareRig, RigJob};
use crate::cmd::simulate::load_any;
use crate::output::{fail, finish, EXIT_INVALID};
use crate::plot;

/// Arguments of `fovservo robustness`.
#[derive(clap::Args)]
#[command(
    after_help = "Example:\n  fovservo robustness sampled-case1 --error baseline --sizes=-0.5,-0.3,-0.1,0,0.1,0.3,0.5,1 --starts random:2000",
    mut_arg("out", |a| a.help("Output folder [default: fovservo-out/<scenario>-robustness-<error>]"))
)]
pub struct Args {
    /// A scenario file or a built-in preset.
    pub scenario: String,
    /// `baseline` (relative), `focal` (relative) or `rotation` (camera 2, rad).
    #[arg(long, value_parser = ["baseline", "focal", "rotation"])]
    pub error: String,
    /// Error sizes, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "-0.3,-0.2,-0.1,0,0.1,0.2,0.3"
    )]
    pub sizes: Vec<f64>,
    /// The layout and the seed of the starts.
    #[command(flatten)]
    pub layout: LayoutArgs,
    /// The output folder and the overrides.
    #[command(flatten)]
    pub run: RunArgs,
    /// Skip the plot.
    #[arg(long)]
    pub no_plots: bool,
}

/// One point of the study.
pub struct Point {
    /// The law's name.
    pub controller: String,
    /// The error size.
    pub size: f64,
    /// Fraction converged.
    pub converged: f64,
    /// Fraction that left the view.
    pub left: f64,
    /// Fraction whose integration failed.
    pub failed: f64,
    /// Median final image error of the starts that stayed in view.
    pub median_error: Option<f64>,
}

impl Point {
    /// The point of one law's sweep at one error size.
    pub fn of<R>(controller: &str, size: f64, s: &Summary<R>) -> Self {
        let total = s.total.max(1) as f64;
        Self {
            controller: controller.to_string(),
            size,
            converged: s.outcomes[0] as f64 / total,
            left: (s.outcomes[1] + s.outcomes[2]) as f64 / total,
            failed: s.outcomes[4] as f64 / total,
            median_error: s.final_image_error.quantile(0.5),
        }
    }
}

/// The `--set` key that puts an error of `size` into the scenario.
pub fn error_key(error: &str, size: f64) -> String {
    match error {
        // `{:?}` keeps a decimal point or an exponent (1e19, 0.0), so that
        // TOML reads a float, never an integer that may overflow.
        "baseline" => format!("camera.calibration.baseline_error={size:?}"),
        "focal" => format!("camera.calibration.focal_error={size:?}"),
        _ => format!("camera.calibration.pose_error={{theta = {size:?}, tx = 0.0, ty = 0.0}}"),
    }
}

/// The study: both laws' sweeps at every error size, on either rig.
fn study(args: &Args, layout: sweep::Layout) -> Result<Vec<Point>, (String, u8)> {
    let mut points = Vec::new();
    for &size in &args.sizes {
        let mut sets = args.run.set.clone();
        sets.push(error_key(&args.error, size));
        let bad = |e: String| {
            (
                format!("error size {}: {e}", fovservo_sim::scenario::short(size)),
                EXIT_INVALID,
            )
        };
        let scenario = load_any(&args.scenario, &sets).map_err(bad)?;
        let job = AtSize {
            args,
            layout,
            size,
            points: &mut points,
        };
        let stopped = with_rig(&scenario, job).map_err(|e| bad(e.to_string()))??;
        if stopped {
            break;
        }
    }
    Ok(points)
}

/// The sweeps of every law at one error size, appended to `points`;
/// whether an interrupt stopped them. On every rig the shield goes as in
/// `compare` ([`fovservo_sim::compare::shield_for`]): with the NF law only,
/// the classical law and the CBF-QP without it (docs/calibration.md).
struct AtSize<'a> {
    args: &'a Args,
    layout: sweep::Layout,
    size: f64,
    points: &'a mut Vec<Point>,
}

impl RigJob for AtSize<'_> {
    type Out = Result<bool, (String, u8)>;
    fn run<R: CompareRig<N>, const N: usize>(self, rig: &R) -> Self::Out {
        let list = rig
            .contenders(ClassicalJacobian::Current)
            .map_err(|e| (e.to_string(), 1))?;
        let starts = Starts::new(
            rig.space(),
            StartSpec {
                layout: self.layout,
                space: Space::Task,
                seed: self.args.layout.seed,
                max_speed: 0.0,
            },
        );
        let stop = crate::cmd::sweep::stop_on_interrupt();
        for law in list
            .into_iter()
            .map(|c| c.law)
            .filter(|l| in_robustness(l.name()))
        {
            let lp = rig.with_law(law, false).0;
            let (s, stopped) =
                sweep::summarize(&lp, &starts, 0..starts.count(), stop).map_err(|e| (e.to_string(), 1))?;
            if stopped {
                return Ok(true);
            }
            self.points.push(Point::of(law.name(), self.size, &s));
        }
        Ok(false)
    }
}

/// Whether `robustness` sweeps a contender of `compare`: every one but the
/// MPC, whose solve per frame (about 3 ms, BENCHMARKS.md) would make a sweep
/// over error sizes take tens of minutes; `compare` runs it.
fn in_robustness(name: &str) -> bool {
    name != "mpc"
}

/// Runs `fovservo robustness`.
pub fn run(args: Args) -> ExitCode {
    let layout = match sweep::parse_layout(&args.layout.starts) {
        Ok(l) => l,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    if args.sizes.is_empty() || args.sizes.iter().any(|s| !s.is_finite()) {
        return fail("--sizes: give finite numbers, comma separated", EXIT_INVALID);
    }
    let (name, stereo) = match load_any(&args.scenario, &args.run.set) {
        Ok(AnyScenario::Planar(base)) => (base.file.name.clone().unwrap_or_else(|| "scenario".into()), false),
        Ok(AnyScenario::Stereo(base)) => (base.name(), true),
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let outdir = match args.run.out_dir(&format!("{name}-robustness-{}", args.error)) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    if stereo && args.error == "rotation" {
        return fail(
            "--error rotation is camera 2's planar orientation; a stereo pair takes baseline or focal",
            EXIT_INVALID,
        );
    }
    let points = match study(&args, layout) {
        Ok(p) => p,
        Err((e, code)) => return fail(e, code),
    };
    let interrupted = fovservo_sim::interrupt::requested();
    let unit = if args.error == "rotation" {
        "rad"
    } else {
        "relative"
    };
    let mut md = format!(
        "# {name}: {} calibration error\n\nCommand: `fovservo robustness {} --error {} --sizes={} --starts {} --seed {}{}`\n\n\
         | {} error [{unit}] | controller | converged % | left the view % | integration failed % | median final image error |\n|---|---|---|---|---|---|\n",
        args.error,
        args.scenario,
        args.error,
        args.sizes.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(","),
        args.layout.starts,
        args.layout.seed,
        args.run.set.iter().map(|s| format!(" --set {s}")).collect::<String>(),
        args.error
    );
    let mut csv =
        String::from("error,controller,converged_fraction,left_fraction,integration_failed_fraction,median_final_image_error\n");
    for p in &points {
        let e = p.median_error.map_or("–".into(), |v| format!("{v:.2e}"));
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {e} |",
            p.size,
            p.controller,
            100.0 * p.converged,
            100.0 * p.left,
            100.0 * p.failed
        );
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{}",
            p.size,
            p.controller,
            p.converged,
            p.left,
            p.failed,
            p.median_error.map(|v| v.to_string()).unwrap_or_default()
        );
    }
    if interrupted {
        md.push_str("\nINTERRUPTED: the table holds the error sizes done so far.\n");
    }
    let mut written = Vec::new();
    let summary = json!({ "scenario": name, "error": args.error, "sizes": args.sizes, "interrupted": interrupted,
        "points": points.iter().map(|p| json!({"controller": p.controller, "size": p.size, "converged": p.converged, "left": p.left, "integration_failed": p.failed, "median_final_image_error": p.median_error})).collect::<Vec<_>>() });
    if let Err(e) = outdir.write_all(
        [
            ("robustness.md", md.clone()),
            ("robustness.csv", csv),
            (
                "robustness.json",
                serde_json::to_string_pretty(&summary).unwrap_or_default(),
            ),
        ],
        &mut written,
    ) {
        return fail(e, 1);
    }
    if !args.no_plots {
        let title = format!("{name}: outcome against {} calibration error", args.error);
        let xdesc = format!("{} error [{unit}]", args.error);
        match plot::robustness(
            outdir.path(),
            "robustness",
            &title,
            &xdesc,
            &points
                .iter()
                .map(|p| (p.controller.clone(), p.size, p.converged, p.left))
                .collect::<Vec<_>>(),
        ) {
            Ok(w) => written.extend(w),
            Err(e) => return fail(format!("plotting: {e}"), 1),
        }
    }
    if let Err(e) = outdir.commit_listed(&written, &mut md) {
        return fail(e, 1);
    }
    finish(
        &md,
        if interrupted {
            crate::cmd::sweep::interrupted_code()
        } else {
            ExitCode::SUCCESS
        },
    )
}
