//! What a run measures: margins, 1 − φ, path, speed, commands, energy, the
//! frames the law could not use, the shield's factors.

use fovservo::camera_map::{LimitValues, MAX_LIMITS};
use fovservo::control::ShieldEvent;
use fovservo::Certificate;

use super::Sample;

/// Per-run metrics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// First time the goal tolerance was met.
    pub time_to_converge: Option<f64>,
    /// Minimum of each image margin, in the order of the rig's image limits
    /// (`y1 − ymin, ymax − y1, y2 − ymin, ymax − y2` planar, then the rows
    /// for stereo); see [`Metrics::margins`].
    pub min_margins: LimitValues,
    /// How many of `min_margins` the rig has.
    pub margin_count: usize,
    /// Minimum of `1 − φ` (`None` if φ was ever undefined).
    pub min_one_minus_phi: Option<f64>,
    /// Feature path length \[m\].
    pub path_length: f64,
    /// Path length over the straight-line distance between the path's ends
    /// (start → where the run ended: within the goal tolerance when it
    /// converged); ≥ 1, and 1 for a straight path.
    pub path_ratio: f64,
    /// Peak feature speed \[m/s\].
    pub peak_speed: f64,
    /// Peak ‖command‖ (torque for second order).
    pub peak_command: f64,
    /// The energy certificate at the start (NF second order).
    pub certificate: Option<Certificate>,
    /// Largest rise of E between two checks (≤ integration error when the law is exact).
    pub max_energy_rise: Option<f64>,
    /// Frames whose measurement the law could not use (sampled camera).
    pub dropped_frames: usize,
    /// Stereo with pixels: the largest disagreement of the two measured rows \[px\].
    pub max_row_disagreement_px: Option<f64>,
    /// What the sampled-data shield did, when it ran.
    pub shield: Option<ShieldReport>,
    /// Accepted integration steps.
    pub steps: usize,
    /// Optimisation-based laws (CBF-QP, MPC): solves that were infeasible or
    /// failed, after which the servo's fallback was applied (per frame with
    /// a sampled camera; per accepted integration step, at its end, with a
    /// continuous one).
    pub failed_solves: usize,
    /// The per-start gain α' the run used when [`crate::Settings::alpha_per_start`]
    /// raised the law's α to certify the start (`None`: the law's own α).
    pub raised_alpha: Option<f64>,
}

impl Metrics {
    pub(crate) fn new(margin_count: usize, certificate: Option<Certificate>) -> Self {
        Self {
            time_to_converge: None,
            min_margins: [f64::INFINITY; MAX_LIMITS],
            margin_count,
            min_one_minus_phi: Some(f64::INFINITY),
            path_length: 0.0,
            path_ratio: 1.0,
            peak_speed: 0.0,
            peak_command: 0.0,
            certificate,
            max_energy_rise: None,
            dropped_frames: 0,
            max_row_disagreement_px: None,
            shield: None,
            steps: 0,
            failed_solves: 0,
            raised_alpha: None,
        }
    }

    /// The minimum of each image margin of the rig.
    pub fn margins(&self) -> &[f64] {
        &self.min_margins[..self.margin_count]
    }

    /// The smallest image margin over the run.
    pub fn min_margin(&self) -> f64 {
        self.margins().iter().copied().fold(f64::INFINITY, f64::min)
    }
}

/// Folds samples into the metrics.
pub(crate) struct Recorder {
    min_energy: f64,
}

impl Recorder {
    pub(crate) fn new() -> Self {
        Self {
            min_energy: f64::INFINITY,
        }
    }

    /// Records a sample whose image margins are `margins`; `with_command`:
    /// whether its command is the one in force (and counts for the peak).
    pub(crate) fn record<const N: usize>(
        &mut self,
        metrics: &mut Metrics,
        s: &Sample<N>,
        margins: &LimitValues,
        with_command: bool,
    ) {
        for (best, mi) in metrics.min_margins.iter_mut().zip(margins) {
            if mi.is_finite() {
                *best = best.min(*mi);
            }
        }
        metrics.min_one_minus_phi = match (metrics.min_one_minus_phi, s.phi) {
            (Some(a), Some(p)) => Some(a.min(1.0 - p)),
            _ => None,
        };
        metrics.peak_speed = metrics.peak_speed.max(s.v.norm());
        if with_command {
            metrics.peak_command = metrics.peak_command.max(s.command.norm());
        }
        if let Some(e) = s.energy {
            if self.min_energy.is_finite() {
                metrics.max_energy_rise = Some(
                    metrics
                        .max_energy_rise
                        .unwrap_or(f64::NEG_INFINITY)
                        .max(e - self.min_energy),
                );
            }
            self.min_energy = self.min_energy.min(e);
        }
    }
}

/// What the sampled-data shield did over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShieldReport {
    /// Frames the shield saw.
    pub frames: usize,
    /// Frames it scaled (factor < 1).
    pub scaled: usize,
    /// The smallest factor.
    pub min_factor: f64,
    /// The mean factor.
    pub mean_factor: f64,
    /// Frames whose command kept every position in the shrunk safe set but
    /// not the energy bound below the certified level
    /// ([`fovservo::control::ShieldEvent::EnergyNotKept`]).
    pub energy_not_kept: usize,
    /// Frames with no command that keeps every position in the shrunk safe
    /// set ([`fovservo::control::ShieldEvent::NoSafeCommand`]); the shield
    /// braked, without a guarantee.
    pub no_safe_command: usize,
    /// The time of the first frame with no safe command \[s\].
    pub first_no_safe_command: Option<f64>,
}

/// Running statistics of the shield's factors and events.
#[derive(Default)]
pub(crate) struct ShieldStats {
    frames: usize,
    scaled: usize,
    min: f64,
    sum: f64,
    energy_not_kept: usize,
    no_safe_command: usize,
    first_no_safe_command: Option<f64>,
}

impl ShieldStats {
    /// Records one frame at time `t`: the factor when the shield ran, and its event.
    pub(crate) fn add(&mut self, t: f64, factor: Option<f64>, event: Option<ShieldEvent>) {
        match event {
            Some(ShieldEvent::EnergyNotKept { .. }) => self.energy_not_kept += 1,
            Some(ShieldEvent::NoSafeCommand { .. }) => {
                self.no_safe_command += 1;
                self.first_no_safe_command.get_or_insert(t);
            }
            _ => {}
        }
        if let Some(f) = factor {
            if self.frames == 0 {
                self.min = f;
            }
            self.frames += 1;
            self.scaled += usize::from(f < 1.0);
            self.min = self.min.min(f);
            self.sum += f;
        }
    }

    pub(crate) fn finish(&self) -> Option<ShieldReport> {
        (self.frames > 0).then(|| ShieldReport {
            frames: self.frames,
            scaled: self.scaled,
            min_factor: self.min,
            mean_factor: self.sum / self.frames as f64,
            energy_not_kept: self.energy_not_kept,
            no_safe_command: self.no_safe_command,
            first_no_safe_command: self.first_no_safe_command,
        })
    }
}
