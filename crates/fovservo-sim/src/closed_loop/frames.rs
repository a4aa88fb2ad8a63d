//! The sampled camera's frame scheduler: at each frame `t_k = k/rate` the
//! pair measures, the frame waits out the latency, and the servo turns the
//! delivered frame into the command held until the next frame.

use std::collections::VecDeque;

use fovservo::{Calibration, Joints, Normalised, Servo, VecN};

use super::camera::{CameraModel, Measured, Sampling, SimulatedPair};
use super::metrics::ShieldStats;
use crate::noise::Gaussian;

/// The frame type of a rig's calibration.
pub(crate) type FrameOf<const N: usize, C> = <<C as SimulatedPair<N>>::Calibration as Calibration<N>>::Frame;

/// What the truth is at a frame: the time, the true image (`None` when a
/// camera does not see the point) and the plant's joints.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shot<const N: usize> {
    /// Frame time \[s\].
    pub(crate) t: f64,
    /// The true image.
    pub(crate) y: Option<VecN<N>>,
    /// The plant's configuration and velocity.
    pub(crate) joints: Joints<N>,
}

/// The camera's memory: frames waiting out the latency (when each was
/// taken, and what it measured), the noise source, and what the frames did.
pub(crate) struct Frames<const N: usize, C: SimulatedPair<N>> {
    waiting: VecDeque<(f64, Option<Measured<N, FrameOf<N, C>>>)>,
    rng: Gaussian,
    pub(crate) dropped: usize,
    pub(crate) max_row_disagreement: Option<f64>,
    pub(crate) shield: ShieldStats,
}

impl<const N: usize, C: SimulatedPair<N>> Frames<N, C>
where
    FrameOf<N, C>: Copy,
{
    pub(crate) fn new(seed: u64) -> Self {
        Self {
            waiting: VecDeque::new(),
            rng: Gaussian::new(seed),
            dropped: 0,
            max_row_disagreement: None,
            shield: ShieldStats::default(),
        }
    }

    /// One frame: the pair measures the true image of the [`Shot`], the
    /// frame delivered now (taken `latency` frames ago) goes to the servo,
    /// and the command to hold is returned (the fallback when the frame was
    /// dropped).
    pub(crate) fn frame<F, P>(
        &mut self,
        shot: Shot<N>,
        camera: &CameraModel,
        sampling: &Sampling,
        servo: &mut Servo<F, C, C::Calibration, P, N>,
    ) -> VecN<N>
    where
        F: fovservo::NavigationFunction<N>,
        P: fovservo::Mechanism<N>,
        fovservo::Pullback<F, C, N>: fovservo::control::SafeImage<N>,
    {
        let Shot { t, y, joints } = shot;
        let measured = y.map(|y| C::pixels(y, camera, sampling, &mut self.rng));
        if let Some(Measured::Pixels(_, Some(d))) = measured {
            self.max_row_disagreement = Some(self.max_row_disagreement.unwrap_or(0.0).max(d));
        }
        self.waiting.push_back((t, measured));
        let delivered = if self.waiting.len() > sampling.latency {
            self.waiting.pop_front()
        } else {
            None
        };
        let decided = match delivered {
            Some((taken, Some(Measured::Pixels(px, _)))) => servo.frame(&px, taken, t, joints),
            Some((taken, Some(Measured::Normalised(image)))) => servo.frame_normalised(
                Normalised {
                    image,
                    row_disagreement_px: None,
                },
                taken,
                t,
                joints,
            ),
            _ => Err(servo.unusable(t, joints)),
        };
        match decided {
            Ok(out) => {
                self.shield
                    .add(t, out.diagnostics.shield_factor, out.diagnostics.shield_event);
                out.command
            }
            Err(d) => {
                self.dropped += 1;
                d.fallback
            }
        }
    }
}
