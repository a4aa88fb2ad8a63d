//! What a run streams: samples on the `sample_dt` grid and dense samples
//! for plots, and the observers that receive them.

use fovservo::VecN;

/// One trace sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const N: usize = 2> {
    /// Time \[s\].
    pub t: f64,
    /// Configuration q (= x for point plants).
    pub q: VecN<N>,
    /// Feature point x.
    pub x: VecN<N>,
    /// Feature velocity.
    pub v: VecN<N>,
    /// True image y (NaN behind a camera).
    pub y: VecN<N>,
    /// φ(x) on the true rig (`None` outside the NF's domain).
    pub phi: Option<f64>,
    /// Smallest normalised FOV margin (negative outside).
    pub margin: f64,
    /// The command (velocity or torque) in force.
    pub command: VecN<N>,
    /// `E = αψ(φ) + ½q̇ᵀMq̇` for the NF second-order law.
    pub energy: Option<f64>,
}

/// Receives the trace; `()` ignores it.
pub trait Observer<const N: usize = 2> {
    /// A sample at a multiple of `sample_dt` (and the final time).
    fn sample(&mut self, _sample: &Sample<N>) {}

    /// Whether the run also reports dense samples ([`Observer::dense`]);
    /// they cost a command evaluation each, so only plots ask for them.
    fn wants_dense(&self) -> bool {
        false
    }

    /// A dense sample, in time order: the start, then
    /// [`DENSE_PER_STEP`] points evenly spaced inside every accepted
    /// integrator step (the last at its end or at the located event), read
    /// off the step's dense output — curves drawn through them are smooth
    /// where the motion is fast, whatever `sample_dt` is.
    fn dense(&mut self, _sample: &Sample<N>) {}
}

/// Dense samples per accepted integrator step (see [`Observer::dense`]).
pub const DENSE_PER_STEP: usize = 4;

/// A trace on the `sample_dt` grid (for files) and the dense trace (for
/// plots).
#[derive(Debug, Clone, Default)]
pub struct DenseTrace<const N: usize = 2> {
    /// Samples at multiples of `sample_dt` (and the final time).
    pub samples: Vec<Sample<N>>,
    /// Dense samples ([`Observer::dense`]).
    pub dense: Vec<Sample<N>>,
}

impl<const N: usize> Observer<N> for DenseTrace<N> {
    fn sample(&mut self, s: &Sample<N>) {
        self.samples.push(*s);
    }

    fn wants_dense(&self) -> bool {
        true
    }

    fn dense(&mut self, s: &Sample<N>) {
        self.dense.push(*s);
    }
}

impl<const N: usize> Observer<N> for () {}

impl<const N: usize> Observer<N> for Vec<Sample<N>> {
    fn sample(&mut self, s: &Sample<N>) {
        self.push(*s);
    }
}
