//! Runs a Panda preset's three laws (NF, classical-pd, CBF-QP) under other
//! NF gains on the same starts as `fovservo compare`, the others retuned by
//! compare's rule (matched to the NF law's slowest local frequency at the
//! goal), and prints each law's outcomes and median time to goal: a way to
//! try a tuning before it goes into a preset (the presets have no `--set`).
//!
//! ```text
//! cargo run --release -p fovservo-sim --example panda_gains -- PRESET N SEED [KEY=VALUE ...]
//! ```
//!
//! The starts are compare's task-space ones; `SPACE=image` draws them in
//! the image (`compare --space image`).
//!
//! Keys: `k` (the prism NF's exponent), `form` (`affine` or `paper`),
//! `alpha`, `damping`, `shaping`, `barrier` (`true`/`false`), `border_px`,
//! `rank_gain`, `rank_zone` (the rank barrier, `RankBarrier`).
use fovservo::nav::Form;
use fovservo_sim::arm::preset::{PandaLoop, PandaPreset, PandaSpace};
use fovservo_sim::arm::servo::{Gains, PandaServo};
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::sweep::{parse_layout, Space, StartSpec, Starts};
use rayon::prelude::*;

fn gains_with(mut g: Gains, key: &str, value: &str) -> Result<Gains, String> {
    let number = || {
        value
            .parse::<f64>()
            .map_err(|_| format!("{key}={value}: not a number"))
    };
    match key {
        "k" => g.nf_k = number()?,
        "alpha" => g.alpha = number()?,
        "damping" => g.damping = number()?,
        "shaping" => g.shaping = number()?,
        "border_px" => g.border_px = number()?,
        "rank_gain" => g.rank_gain = number()?,
        "rank_zone" => g.rank_zone = number()?,
        "barrier" => {
            g.barrier = value
                .parse()
                .map_err(|_| format!("{key}={value}: true or false"))?
        }
        "form" => {
            g.nf_form = match value {
                "affine" => Form::Affine,
                "paper" => Form::Paper,
                _ => return Err(format!("form={value}: affine or paper")),
            }
        }
        _ => {
            return Err(format!(
            "{key}: not a key (k, form, alpha, damping, shaping, barrier, border_px, rank_gain, rank_zone)"
        ))
        }
    }
    Ok(g)
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map_or("panda-stereo", String::as_str);
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(50);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(3);
    let mut preset = PandaPreset::get(name, seed)
        .ok_or_else(|| format!("{name}: not a Panda preset"))?
        .map_err(|e| format!("{e:?}"))?;
    let mut gains = if name.ends_with("sampled") {
        Gains::sampled()
    } else {
        Gains::default()
    };
    for kv in args.iter().skip(3) {
        let (k, v) = kv.split_once('=').ok_or_else(|| format!("{kv}: KEY=VALUE"))?;
        gains = gains_with(gains, k, v)?;
    }
    preset.servo = PandaServo::preset(gains).map_err(|e| format!("{e:?}"))?;
    let laws = preset.contenders().map_err(|e| e.to_string())?;
    let space = PandaSpace(&preset.servo);
    let spec = StartSpec {
        layout: parse_layout(&format!("random:{n}"))?,
        space: if std::env::var("SPACE").is_ok_and(|v| v == "image") {
            Space::Image
        } else {
            Space::Task
        },
        seed,
        max_speed: 0.0,
    };
    let starts = Starts::new(&space, spec);
    println!("{name}, {n} starts, seed {seed}, {gains:?}");
    for law in &laws {
        let lp = PandaLoop {
            servo: &preset.servo,
            law: law.as_ref(),
            settings: preset.settings,
        };
        let runs: Vec<_> = (0..starts.count())
            .into_par_iter()
            .filter_map(|i| starts.start(i))
            .filter_map(|s| lp.run_traced(s, 0.0).ok())
            .map(|(r, _, p)| {
                (
                    r.outcome,
                    r.metrics.time_to_converge,
                    r.metrics.path_ratio,
                    p.outcome,
                )
            })
            .collect();
        let mut times: Vec<f64> = runs
            .iter()
            .filter(|r| r.0 == Outcome::Converged)
            .filter_map(|r| r.1)
            .collect();
        times.sort_by(f64::total_cmp);
        let mut ratios: Vec<f64> = runs.iter().map(|r| r.2).collect();
        ratios.sort_by(f64::total_cmp);
        let mut outcomes = std::collections::BTreeMap::new();
        for r in &runs {
            *outcomes.entry(format!("{:?}", r.3)).or_insert(0usize) += 1;
        }
        let median = |v: &[f64]| v.get(v.len().saturating_sub(1) / 2).copied().unwrap_or(f64::NAN);
        println!(
            "  {:<14} runs {:>3}  converged {:>3}  median time {:.3} s  median path ratio {:.3}  {:?}  ({})",
            law.name(),
            runs.len(),
            times.len(),
            median(&times),
            median(&ratios),
            outcomes,
            law.tuning(&preset.servo)
        );
    }
    Ok(())
}
