//! Plots, SVG and PNG, with an embedded font so they render on a machine
//! without system fonts. One plot a file; what they share (canvas, palette,
//! ticks, keys, markers) is in `style`, the layers several plots draw (the
//! rig, level sets, runs) in `layers`.
//!
//! | file | figure |
//! |---|---|
//! | `task` | task space: rig, safe set, NF level sets, runs |
//! | `image` | image space: the safe image set, NF level sets, image paths |
//! | `time` | time series: image error, φ and E/α, FOV margin, command |
//! | `robustness` | outcome against the size of a calibration error |
//! | `rig_check` | a rig, its visible set and certified flows |
//! | `basin` | basin maps by outcome and by time to converge |
//! | `stereo` | stereo top/side views and both camera images |

pub mod basin;
pub mod geometry;
pub mod image;
pub mod layers;
pub mod rig_check;
pub mod robustness;
pub mod stereo;
pub mod style;
pub mod task;
pub mod time;

use fovservo::Vec2;
use fovservo_sim::closed_loop::{Outcome, Sample};
use plotters::style::RGBColor;

pub use image::image_space;
pub use rig_check::{rig_check, RigCheckView};
pub use robustness::robustness;
pub use style::color_for;
pub use task::task_space;
pub use time::{time_series, time_series_of, TimeRow, TimeSeries};

/// One trajectory to draw.
pub struct Trajectory<'a> {
    /// Legend label (the controller).
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Samples on the trace grid (what the CSV holds).
    pub samples: &'a [Sample],
    /// Dense samples (the integrator's steps and points inside them), drawn
    /// instead of `samples` when not empty so that curves are smooth.
    pub dense: &'a [Sample],
    /// How it ended.
    pub outcome: Outcome,
    /// Goal image (for the error panel).
    pub goal_image: Vec2,
    /// `α` for the energy panel (NF second order).
    pub alpha: Option<f64>,
}

impl Trajectory<'_> {
    /// The samples to draw: dense when there are.
    pub fn drawn(&self) -> &[Sample] {
        if self.dense.is_empty() {
            self.samples
        } else {
            self.dense
        }
    }
}
