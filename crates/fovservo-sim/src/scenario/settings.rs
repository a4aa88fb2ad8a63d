//! `[sim]`: the run's length, trace sampling, integrator tolerances and
//! seed; the bounds that keep a run finite.

use super::file::ScenarioFile;
use super::values::{err, positive, short};
use super::ScenarioError;
use crate::closed_loop::Settings;
use crate::ode::Tolerances;

/// The most integration steps `t_end / max_step` allows (a run of 10⁸ steps
/// takes minutes; more would look like a hang).
const MAX_STEPS: f64 = 1e8;

/// The most camera frames a run may take (`t_end · rate`).
const MAX_FRAMES: f64 = 1e8;

/// The most frames of latency (each held in a buffer).
const MAX_LATENCY: usize = 10_000;

/// Checks a sampled camera against the run's length: a bounded number of
/// frames, a bounded latency, and a first measurement before `t_end`.
///
/// # Errors
/// A [`ScenarioError`] naming `camera.rate` or `camera.latency`.
pub(crate) fn check_camera_timing(rate: f64, latency: usize, t_end: f64) -> Result<(), ScenarioError> {
    if t_end * rate > MAX_FRAMES {
        return Err(err(
            "camera.rate",
            format!(
                "{} Hz is not allowed with sim.t_end = {} s: it makes {} frames, more than 10⁸; lower the rate or t_end",
                short(rate),
                short(t_end),
                short((t_end * rate).floor())
            ),
        ));
    }
    if latency > MAX_LATENCY {
        return Err(err(
            "camera.latency",
            format!("{latency} frames is not allowed: at most {MAX_LATENCY}"),
        ));
    }
    if latency > 0 && latency as f64 / rate >= t_end {
        return Err(err(
            "camera.latency",
            format!(
                "{latency} frames at {} Hz delay every measurement by {} s, not less than sim.t_end = {} s: \
                 the controller would never see a frame; lower the latency or raise the rate",
                short(rate),
                short(latency as f64 / rate),
                short(t_end)
            ),
        ));
    }
    Ok(())
}

/// `controller.alpha_per_start`: a relative margin in [0, 10], NF second order only.
fn alpha_per_start(file: &ScenarioFile) -> Result<Option<f64>, ScenarioError> {
    let Some(c) = file.controller.as_ref() else {
        return Ok(None);
    };
    let Some(margin) = c.alpha_per_start else {
        return Ok(None);
    };
    if c.kind != "nf" || c.order != 2 {
        return Err(err(
            "controller.alpha_per_start",
            "is not used by this controller (only the second-order NF law, kind = \"nf\", order = 2, has an \
             energy certificate); remove it",
        ));
    }
    if !(margin.is_finite() && (0.0..=10.0).contains(&margin)) {
        return Err(err(
            "controller.alpha_per_start",
            format!(
                "{} is not allowed: it is the relative margin of the raised α over the least certifying one, \
                 a number from 0 to 10 (for example 0.05)",
                short(margin)
            ),
        ));
    }
    Ok(Some(margin))
}

pub(crate) fn build_settings(file: &ScenarioFile) -> Result<Settings, ScenarioError> {
    let d = Settings {
        alpha_per_start: alpha_per_start(file)?,
        ..Settings::default()
    };
    let Some(s) = file.sim else { return Ok(d) };
    let t_end = positive("sim.t_end", s.t_end.unwrap_or(d.t_end))?;
    let sample_dt = positive("sim.sample_dt", s.sample_dt.unwrap_or(d.sample_dt))?;
    if t_end / sample_dt > 1e7 {
        return Err(err(
            "sim.sample_dt",
            format!("{sample_dt} gives more than 10⁷ trace rows up to t_end = {t_end}; use a larger one"),
        ));
    }
    let max_step = positive("sim.max_step", s.max_step.unwrap_or(d.ode.h_max))?;
    if t_end / max_step > MAX_STEPS {
        return Err(err(
            "sim.max_step",
            format!(
                "{} s is not allowed: it allows more than 10⁸ steps up to t_end = {} s; make it at least {} s",
                short(max_step),
                short(t_end),
                short(t_end / MAX_STEPS)
            ),
        ));
    }
    Ok(Settings {
        t_end,
        sample_dt,
        stop_on_goal: s.stop_on_goal.unwrap_or(d.stop_on_goal),
        goal_tolerance: positive("sim.goal_tolerance", s.goal_tolerance.unwrap_or(d.goal_tolerance))?,
        speed_tolerance: positive(
            "sim.speed_tolerance",
            s.speed_tolerance.unwrap_or(d.speed_tolerance),
        )?,
        ode: Tolerances {
            rtol: positive("sim.rtol", s.rtol.unwrap_or(d.ode.rtol))?,
            atol: positive("sim.atol", s.atol.unwrap_or(d.ode.atol))?,
            h_max: max_step,
        },
        seed: s.seed.unwrap_or(d.seed),
        alpha_per_start: d.alpha_per_start,
        max_steps: match s.max_steps {
            None => None,
            Some(0) => {
                return Err(err(
                    "sim.max_steps",
                    "0 is not allowed: a run needs at least one step",
                ))
            }
            Some(n) => Some(usize::try_from(n).unwrap_or(usize::MAX)),
        },
    })
}
