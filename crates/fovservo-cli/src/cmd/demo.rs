//! `fovservo demo`: the paper's Case 1 rig (the `paper-case1` preset, its
//! fastest NF law: affine-factor chain NF, k = 1.5, barrier potential), NF
//! against classical IBVS and the CBF-QP safety filter on it.
//!
//! Both second-order laws drive the same point mass from the same moving
//! starts. The classical law (`τ = −λ Dc⁻¹ (y − y*) − B ẋ`) is tuned to the
//! NF's slowest local rate at the goal (`λ = α λ_min(∇²φ(x*))`, both
//! critically damped), so both settle on the same time scale; the NF's
//! energy certificate keeps its point in view, the classical law's point is
//! carried out of view by its own momentum. The third contender, `cbf-qp`,
//! is `fovservo compare`'s: the classical PD force filtered by an
//! exponential CBF on every facet with the same torque limits
//! ([`fovservo::control::cbf`]), both poles at the NF's slowest frequency.

use std::path::PathBuf;
use std::process::ExitCode;

use fovservo_sim::{Law, Model};

use crate::cmd::simulate::{draw, interrupted_or, load_with_overrides, run_all};
use crate::output::{fail, finish, signals, OutDir, EXIT_INVALID};
use crate::report::{self, Run};

/// The demo's start velocity \[m/s\] (every start; within the NF certificate).
const START_VELOCITY: &str = "[1.5, 0.0]";

/// Arguments of `fovservo demo`.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  fovservo demo\n  fovservo demo --out my-demo")]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "fovservo-out/demo")]
    out: PathBuf,
}

/// Runs the demo.
pub fn run(args: Args) -> ExitCode {
    let velocity = format!("start.velocity={START_VELOCITY}");
    let nf = match load_with_overrides("paper-case1", std::slice::from_ref(&velocity)) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let nf_sim = match nf.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    // λ = α λ_min(∇²φ(x*)): the NF's slowest local stiffness.
    let (alpha, stiffness) = match (&nf_sim.law, &nf_sim.model) {
        (Law::NfSecond(l), Model::ParallelChain(p)) => match p.hessian(p.goal_point()) {
            Ok(h) => (l.alpha(), l.alpha() * h.symmetric_eigen().eigenvalues.min()),
            Err(e) => return fail(e, 1),
        },
        _ => {
            return fail(
                "the paper-case1 preset must be a parallel rig with a second-order NF law",
                1,
            )
        }
    };
    let classical = match load_with_overrides(
        "paper-case1",
        &[
            velocity,
            "controller.kind=\"classical\"".into(),
            "controller.alpha=".into(),
            "controller.barrier=".into(),
            "controller.shaping=".into(),
            format!("controller.gain={stiffness}"),
            "controller.jacobian=\"current\"".into(),
            format!("controller.damping={}", 2.0 * stiffness.sqrt()),
        ],
    ) {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let classical_sim = match classical.simulation() {
        Ok(s) => s,
        Err(e) => return fail(e, EXIT_INVALID),
    };
    let cbf_sim = match fovservo_sim::compare::contenders(&nf_sim, fovservo::ClassicalJacobian::Current) {
        Ok(list) => match list.into_iter().find(|c| c.law.name() == "cbf-qp") {
            Some(c) => fovservo_sim::compare::with_law(&nf_sim, c.law, false),
            None => return fail("the comparison has no cbf-qp contender for paper-case1", 1),
        },
        Err(e) => return fail(e, 1),
    };
    let out = match OutDir::create(&args.out) {
        Ok(o) => o,
        Err(e) => return fail(e, 1),
    };
    signals::stop_on_interrupt();
    let mut runs: Vec<Run> = Vec::new();
    for sim in [&nf_sim, &classical_sim, &cbf_sim] {
        match run_all(sim, false) {
            Ok(r) => runs.extend(r),
            Err(e) => return interrupted_or(e),
        }
    }
    let summary = serde_json::json!({
        "fovservo": env!("CARGO_PKG_VERSION"),
        "what": "paper-case1: NF second order against classical IBVS used as a force and the CBF-QP filter on it, same moving starts",
        "tuning": { "alpha": alpha, "classical_gain": stiffness, "classical_damping": 2.0 * stiffness.sqrt() },
        "runs": runs.iter().map(|r| {
            let sim = [&nf_sim, &classical_sim, &cbf_sim]
                .into_iter()
                .find(|s| s.law.name() == r.controller)
                .unwrap_or(&classical_sim);
            report::run_json(r, &report::Header::of(&nf, sim))
        }).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    let files = || -> Result<Vec<PathBuf>, String> {
        let mut written = vec![out.write("trace.csv", report::trace_csv(&runs).as_bytes())?];
        written.push(out.write("summary.json", text.as_bytes())?);
        written.extend(draw(out.path(), &nf, &nf_sim, &runs)?);
        Ok(written)
    };
    let written = match files().and_then(|w| out.commit(&w)) {
        Ok(w) => w,
        Err(e) => return fail(e, 1),
    };
    // A controller's runs that converged, and those that left the view.
    let converged = |law: &str| {
        runs.iter()
            .filter(|r| r.controller == law && r.result.outcome.as_str() == "converged")
            .count()
    };
    let left = |law: &str| {
        runs.iter()
            .filter(|r| r.controller == law && r.result.exit.is_some())
            .count()
    };
    let (nf_ok, nf_out) = (converged("nf-second-order"), left("nf-second-order"));
    let cl_out = left("classical-pd");
    let (cbf_ok, cbf_out) = (converged("cbf-qp"), left("cbf-qp"));
    let nf_view = match nf_out {
        0 => "none left the view".to_string(),
        k => format!("{k} LEFT THE VIEW"),
    };
    // Where the filter never acts, a CBF-QP run is its nominal classical
    // run up to rounding (and its lines hide the classical ones in the
    // plots): say so rather than leave two identical rows unexplained.
    let same_as_classical = {
        let cbf: Vec<&Run> = runs.iter().filter(|r| r.controller == "cbf-qp").collect();
        let classical: Vec<&Run> = runs.iter().filter(|r| r.controller == "classical-pd").collect();
        !cbf.is_empty()
            && cbf.len() == classical.len()
            && cbf.iter().zip(&classical).all(|(c, p)| {
                c.start == p.start && c.result.outcome == p.result.outcome && same_path(&c.trace, &p.trace)
            })
    };
    let cbf_note = if same_as_classical {
        ";\nits runs coincide with classical-pd's (positions within 1e-9 m), so they hide them in the plots"
    } else {
        ""
    };
    let n = nf_sim.starts.len();
    let mut text = format!(
        "fovservo demo — the paper's Case 1 (parallel cameras 1 m apart, FOV y ∈ [−0.5, 0.5]), point mass,\n\
         {n} starts moving at {START_VELOCITY} m/s. NF: α = {alpha}, critically damped. Classical: λ = {stiffness:.4}\n\
         (the NF's slowest local stiffness), critically damped. CBF-QP: that law filtered by\n\
         ḧ + 2γḣ + γ²h ≥ 0 on every FOV facet and the collar, γ = the NF's slowest frequency.\n\n"
    );
    text.push_str(&report::table(&runs, &nf_sim));
    text.push_str(&format!(
        "\nNF: {nf_ok} of {n} converged, {nf_view}. Classical: {cl_out} of {n} left the view. \
         CBF-QP: {cbf_ok} of {n} converged, {cbf_out} left the view{cbf_note}.\n\nwrote:\n"
    ));
    for w in &written {
        text.push_str(&format!("  {}\n", w.display()));
    }
    text.push_str(
        "\nnext: `fovservo scenarios` lists the presets (planar rigs, an arm, sampled cameras, 3-D stereo);\n\
         `fovservo simulate stereo-basic` servos a point in 3-D with a stereo pair.\n",
    );
    finish(&text, ExitCode::SUCCESS)
}

/// Whether two traces are one path up to rounding: sample times within
/// 1e-6 s (the last sample is a located event) and positions within 1e-9 m.
fn same_path(a: &[fovservo_sim::Sample], b: &[fovservo_sim::Sample]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| (p.t - q.t).abs() <= 1e-6 && (p.x - q.x).norm() <= 1e-9)
}
