//! An adaptive Dormand–Prince 5(4) integrator with dense output, written for
//! this project because its right-hand sides are *partial*: a navigation
//! function is undefined outside its domain, and an adaptive method's trial
//! stages can step there even when the true solution never does. A trial
//! stage that lands outside (the system returns `None`) rejects the step and
//! halves it, instead of clamping silently; general-purpose crates offer no
//! such hook.
//!
//! ```text
//! tableau    Dormand & Prince (1980), FSAL, 7 stages
//! error      err = ‖(y₅ − y₄) / (atol + rtol · max(|y₀|, |y₁|))‖_rms
//! step       h ← h · clamp(0.9 · err^(−1/5), 0.2, 5),  h ≤ h_max
//! dense      Hairer's 4th-order continuous extension (contd5)
//! ```
//!
//! `h_max` bounds how long an excursion out of the FOV and back can hide
//! inside one step; events are found on the dense output (see `closed_loop`).

use nalgebra::SMatrix;

/// The integrated state: an `N × C` matrix (a column vector by default; the
/// closed loop uses the columns `q` and `q̇`).
pub type OdeState<const N: usize, const C: usize = 1> = SMatrix<f64, N, C>;

/// Integration tolerances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
    /// Largest step \[s\].
    pub h_max: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            rtol: 1e-10,
            atol: 1e-12,
            h_max: 0.05,
        }
    }
}

/// A right-hand side `ẏ = f(t, y)`, `None` where it is undefined.
pub trait System<const N: usize, const C: usize = 1> {
    /// `f(t, y)`, or `None` outside its domain.
    fn rhs(&self, t: f64, y: &OdeState<N, C>) -> Option<OdeState<N, C>>;
}

/// A closure `|t, y| f(t, y)` is a right-hand side.
impl<const N: usize, const C: usize, T> System<N, C> for T
where
    T: Fn(f64, &OdeState<N, C>) -> Option<OdeState<N, C>>,
{
    fn rhs(&self, t: f64, y: &OdeState<N, C>) -> Option<OdeState<N, C>> {
        self(t, y)
    }
}

/// Why integration stopped early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OdeError {
    /// The right-hand side is undefined at the current state itself.
    UndefinedAtState {
        /// Time \[s\].
        t: f64,
    },
    /// The step shrank below the floating-point resolution of t.
    StepSizeUnderflow {
        /// Time \[s\].
        t: f64,
    },
}

/// One accepted step with its continuous extension.
#[derive(Debug, Clone, Copy)]
pub struct Step<const N: usize, const C: usize = 1> {
    /// Start time.
    pub t0: f64,
    /// End time.
    pub t1: f64,
    /// State at `t0`.
    pub y0: OdeState<N, C>,
    /// State at `t1`.
    pub y1: OdeState<N, C>,
    rcont: [OdeState<N, C>; 5],
}

impl<const N: usize, const C: usize> Step<N, C> {
    /// The interpolated state at `t ∈ [t0, t1]` (4th order).
    pub fn at(&self, t: f64) -> OdeState<N, C> {
        let h = self.t1 - self.t0;
        if h <= 0.0 {
            return self.y1;
        }
        let th = ((t - self.t0) / h).clamp(0.0, 1.0);
        let th1 = 1.0 - th;
        let r = &self.rcont;
        r[0] + (r[1] + (r[2] + (r[3] + r[4] * th1) * th) * th1) * th
    }
}

// Dormand–Prince coefficients.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The integrator's state: time, solution, next step size and the FSAL stage.
#[derive(Debug, Clone, Copy)]
pub struct Dopri5<const N: usize, const C: usize = 1> {
    tol: Tolerances,
    t: f64,
    y: OdeState<N, C>,
    h: f64,
    k1: Option<OdeState<N, C>>,
}

impl<const N: usize, const C: usize> Dopri5<N, C> {
    /// Starts at `(t, y)`.
    pub fn new(t: f64, y: OdeState<N, C>, tol: Tolerances) -> Self {
        Self {
            tol,
            t,
            y,
            h: (tol.h_max).min(1e-3),
            k1: None,
        }
    }

    /// The current time.
    pub fn t(&self) -> f64 {
        self.t
    }

    /// The current state.
    pub fn y(&self) -> OdeState<N, C> {
        self.y
    }

    /// `f(t, y)` at the current state, when the last step computed it (FSAL).
    pub fn derivative(&self) -> Option<OdeState<N, C>> {
        self.k1
    }

    /// Restarts from a new state (after a discontinuity in the input).
    pub fn reset(&mut self, y: OdeState<N, C>) {
        self.y = y;
        self.k1 = None;
    }

    fn error_norm(&self, y0: &OdeState<N, C>, y1: &OdeState<N, C>, e: &OdeState<N, C>) -> f64 {
        let mut sum = 0.0;
        for i in 0..N * C {
            let sc = self.tol.atol + self.tol.rtol * y0[i].abs().max(y1[i].abs());
            sum += (e[i] / sc).powi(2);
        }
        (sum / (N * C) as f64).sqrt()
    }

    /// Takes one accepted step, ending no later than `t_stop`.
    ///
    /// # Errors
    /// [`OdeError`] when the right-hand side is undefined at the current
    /// state, or the step size underflows.
    pub fn step(&mut self, sys: &impl System<N, C>, t_stop: f64) -> Result<Step<N, C>, OdeError> {
        let (t, y) = (self.t, self.y);
        let k1 = match self.k1 {
            Some(k) => k,
            None => sys.rhs(t, &y).ok_or(OdeError::UndefinedAtState { t })?,
        };
        loop {
            let h = self.h.min(self.tol.h_max).min(t_stop - t);
            if h <= 4.0 * f64::EPSILON * t.abs().max(1.0) {
                if t_stop - t <= 4.0 * f64::EPSILON * t.abs().max(1.0) {
                    // At t_stop already: a zero-length step.
                    self.t = t_stop;
                    return Ok(Step {
                        t0: t,
                        t1: t_stop,
                        y0: y,
                        y1: y,
                        rcont: [
                            y,
                            OdeState::zeros(),
                            OdeState::zeros(),
                            OdeState::zeros(),
                            OdeState::zeros(),
                        ],
                    });
                }
                return Err(OdeError::StepSizeUnderflow { t });
            }
            let trial = (|| {
                let k2 = sys.rhs(t + C2 * h, &(y + k1 * (h * A21)))?;
                let k3 = sys.rhs(t + C3 * h, &(y + (k1 * A31 + k2 * A32) * h))?;
                let k4 = sys.rhs(t + C4 * h, &(y + (k1 * A41 + k2 * A42 + k3 * A43) * h))?;
                let k5 = sys.rhs(t + C5 * h, &(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h))?;
                let k6 = sys.rhs(
                    t + h,
                    &(y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h),
                )?;
                let y1 = y + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * h;
                let k7 = sys.rhs(t + h, &y1)?;
                Some((k2, k3, k4, k5, k6, k7, y1))
            })();
            let Some((_k2, k3, k4, k5, k6, k7, y1)) = trial else {
                // A trial stage left the domain: reject and halve.
                self.h = 0.5 * h;
                continue;
            };
            let e = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h;
            let err = self.error_norm(&y, &y1, &e);
            if !err.is_finite() {
                self.h = 0.5 * h;
                continue;
            }
            let factor = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            if err <= 1.0 {
                let r2 = y1 - y;
                let r3 = k1 * h - r2;
                let r4 = r2 - k7 * h - r3;
                let r5 = (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * h;
                let t1 = if t_stop - (t + h) <= 4.0 * f64::EPSILON * t_stop.abs().max(1.0) {
                    t_stop
                } else {
                    t + h
                };
                self.t = t1;
                self.y = y1;
                self.k1 = Some(k7);
                self.h = h * factor;
                return Ok(Step {
                    t0: t,
                    t1,
                    y0: y,
                    y1,
                    rcont: [y, r2, r3, r4, r5],
                });
            }
            self.h = h * factor.min(1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SVector;

    struct Oscillator;
    impl System<2> for Oscillator {
        fn rhs(&self, _t: f64, y: &SVector<f64, 2>) -> Option<SVector<f64, 2>> {
            Some(SVector::<f64, 2>::new(y[1], -y[0]))
        }
    }

    /// ẏ = −y defined only for y > 0.5: the exact solution stays there until
    /// t = ln 2, so stepping to 0.69 must succeed via rejections only.
    struct Partial;
    impl System<1> for Partial {
        fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> Option<SVector<f64, 1>> {
            (y[0] > 0.5).then(|| -*y)
        }
    }

    #[test]
    fn harmonic_oscillator_and_dense_output_are_accurate() {
        let tol = Tolerances {
            rtol: 1e-10,
            atol: 1e-12,
            h_max: 0.5,
        };
        let mut ode = Dopri5::new(0.0, SVector::<f64, 2>::new(1.0, 0.0), tol);
        let mut worst_dense: f64 = 0.0;
        while ode.t() < 10.0 {
            let s = ode.step(&Oscillator, 10.0).unwrap();
            let tm = 0.5 * (s.t0 + s.t1);
            worst_dense = worst_dense.max((s.at(tm)[0] - tm.cos()).abs());
        }
        assert!((ode.y()[0] - 10f64.cos()).abs() < 1e-8);
        assert!(worst_dense < 1e-7, "{worst_dense}");
        assert!((ode.t() - 10.0).abs() < 1e-15);
    }

    #[test]
    fn trial_stages_outside_the_domain_are_rejected() {
        let tol = Tolerances {
            rtol: 1e-8,
            atol: 1e-10,
            h_max: 1.0,
        };
        let mut ode = Dopri5::new(0.0, SVector::<f64, 1>::new(1.0), tol);
        while ode.t() < 0.69 {
            ode.step(&Partial, 0.69).unwrap();
        }
        assert!((ode.y()[0] - (-0.69f64).exp()).abs() < 1e-7);
    }
}
