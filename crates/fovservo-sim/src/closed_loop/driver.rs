//! The integrator driver of one run: steps the ODE from frame to frame,
//! locates FOV events and the goal on the dense output, hands samples to
//! the observer and the metrics, and decides how the run ended.
//!
//! One accepted step ([`Driver::advance`]) does, in order:
//! 1. the step itself (the held command, or the continuous law inside the
//!    right-hand side), counted against the step budget;
//! 2. the FOV event check at the step's end and midpoint, and the crossing
//!    located by bisection ([`events::locate_crossing`]);
//! 3. the dense samples (plots), the samples on the `sample_dt` grid, and
//!    the first time within the goal tolerance, located like the events;
//! 4. the exit (the run ends), or the step-end sample and the goal test;
//! 5. the next camera frame, when its time has come (the integrator restarts:
//!    the held command jumps).

use fovservo::control::SafeImage;
use fovservo::{Certificate, FovLimit, Joints, NavigationFunction, Pullback, VecN};

use super::frames::{FrameOf, Frames, Shot};
use super::metrics::Recorder;
use super::{
    split, step_budget, ClosedLoop, Exit, Failure, LoopServo, Metrics, Observer, Outcome, RunError,
    RunResult, Sample, SimulatedPair, Start, State, DENSE_PER_STEP,
};
use crate::events;
use crate::ode::{Dopri5, Step};
use crate::plant::PlantModel;

/// The mutable state of one run (see the module docs).
pub(super) struct Driver<'a, F, C: SimulatedPair<N>, P, O, const N: usize> {
    lp: &'a ClosedLoop<F, C, P, N>,
    observer: &'a mut O,
    /// What both cameras truly see (a stereo pair's row offset narrows it).
    seen: C,
    ode: Dopri5<N, 2>,
    frames: Frames<N, C>,
    servo: LoopServo<F, C, P, N>,
    /// The camera's frame period (`None`: a continuous camera).
    period: Option<f64>,
    /// The command held since the last frame (sampled camera).
    held: Option<VecN<N>>,
    next_frame: f64,
    metrics: Metrics,
    recorder: Recorder,
    /// The last sample handed to the observer.
    last: Sample<N>,
    /// The feature point of the last recorded sample (path length).
    prev_x: VecN<N>,
    next_sample_index: u64,
    dense: bool,
    budget: usize,
    goal_image: VecN<N>,
    exit: Option<Exit<N>>,
    outcome: Option<Outcome>,
    failure: Option<Failure>,
}

impl<'a, F, C, P, O, const N: usize> Driver<'a, F, C, P, O, N>
where
    F: NavigationFunction<N> + Copy,
    C: SimulatedPair<N>,
    P: PlantModel<N>,
    O: Observer<N>,
    Pullback<F, C, N>: SafeImage<N>,
    FrameOf<N, C>: Copy,
{
    /// A run at `t = 0` in `(q0, q̇0)`: the first frame taken (sampled
    /// camera), the first sample recorded.
    pub(super) fn new(
        lp: &'a ClosedLoop<F, C, P, N>,
        observer: &'a mut O,
        q0: VecN<N>,
        qd0: VecN<N>,
        certificate: Option<Certificate>,
    ) -> Self {
        let settings = lp.settings;
        let seen = lp.truth.rig().seen(&lp.camera);
        let state = State::<N>::from_columns(&[q0, qd0]);
        let image_margin_count = seen.limits().iter().filter(|l| !l.is_behind()).count();
        let sampling = lp.camera.sampling;
        let dense = observer.wants_dense();
        let mut d = Self {
            lp,
            observer,
            seen,
            ode: Dopri5::new(0.0, state, settings.ode),
            frames: Frames::<N, C>::new(settings.seed),
            servo: lp.servo(),
            period: sampling.map(|s| 1.0 / s.rate),
            held: None,
            next_frame: f64::INFINITY,
            metrics: Metrics::new(image_margin_count, certificate),
            recorder: Recorder::new(),
            // Replaced by the first sample below, once the first frame is held.
            last: lp.sample_at(0.0, &state, VecN::<N>::zeros()).0,
            prev_x: VecN::<N>::zeros(),
            next_sample_index: 1,
            dense,
            budget: settings
                .max_steps
                .unwrap_or_else(|| step_budget(&settings, sampling.map(|s| s.rate))),
            goal_image: lp.truth.image_nf().goal(),
            exit: None,
            outcome: None,
            failure: None,
        };
        if let Some(p) = d.period {
            d.held = Some(d.take_frame(0.0, &state));
            d.next_frame = p;
        }
        let (first, m) = d.sample(0.0, &state);
        d.observer.sample(&first);
        if d.dense {
            d.observer.dense(&first);
        }
        d.recorder.record(&mut d.metrics, &first, &m, true);
        if d.converged(&first) {
            d.metrics.time_to_converge = Some(0.0);
        }
        d.prev_x = first.x;
        d.last = first;
        d
    }

    /// Runs to the end: steps until an event, the goal, `t_end` or a failure.
    pub(super) fn run(mut self, start: Start<N>) -> Result<RunResult<N>, RunError> {
        while self.ode.t() < self.lp.settings.t_end && self.advance()? {}
        Ok(self.finish(start))
    }

    /// Image error (and speed) within tolerance.
    fn converged(&self, s: &Sample<N>) -> bool {
        let settings = &self.lp.settings;
        (s.y - self.goal_image).norm() <= settings.goal_tolerance
            && (self.lp.plant.order() == 1 || s.v.norm() <= settings.speed_tolerance)
    }

    /// The sample at a state, with the command in force there.
    fn sample(&self, t: f64, s: &State<N>) -> (Sample<N>, fovservo::camera_map::LimitValues) {
        self.lp
            .sample_at(t, s, self.lp.command_at(&self.servo, s, self.held))
    }

    /// A camera frame at `t` of the state `state`; the command to hold.
    fn take_frame(&mut self, t: f64, state: &State<N>) -> VecN<N> {
        let (q, qd) = split(state);
        let y = self.seen.image(self.lp.plant.feature_point(q)).ok();
        let s = self
            .lp
            .camera
            .sampling
            .expect("frames are taken with a sampled camera");
        self.frames.frame(
            Shot {
                t,
                y,
                joints: Joints { q, q_dot: qd },
            },
            &self.lp.camera,
            &s,
            &mut self.servo,
        )
    }

    /// One accepted step (see the module docs); `false` when the run ends.
    fn advance(&mut self) -> Result<bool, RunError> {
        let settings = self.lp.settings;
        let stop = self.next_frame.min(settings.t_end);
        let (lp, servo, held) = (self.lp, &self.servo, self.held);
        // Outside the NF's domain (or behind a camera) the law has nothing to
        // say; the loop applies the same fallback as for an unusable frame.
        // The right-hand side is then defined everywhere, so a start whose
        // energy certificate fails integrates through its FOV exit, where
        // the event is located. A held command (sampled camera) is not
        // recomputed from the state.
        let rhs = |_t: f64, s: &State<N>| {
            let (q, qd) = split(s);
            let command = match held {
                Some(c) => c,
                None => lp.continuous_command(servo, q, qd),
            };
            Some(lp.derivative(q, qd, command))
        };
        let step: Step<N, 2> = match self.ode.step(&rhs, stop) {
            Ok(step) => step,
            Err(e) => {
                self.failure = Some(Failure::Ode(e));
                return Ok(false);
            }
        };
        self.metrics.steps += 1;
        if self.metrics.steps > self.budget {
            self.failure = Some(Failure::TooManySteps {
                t: step.t1,
                steps: self.metrics.steps,
            });
        }
        if crate::interrupt::requested() {
            return Err(RunError::Interrupted { t: self.ode.t() });
        }
        let crossing = self.crossing(&step);
        let t_hi = crossing.map_or(step.t1, |(t, _)| t);
        if self.dense {
            self.dense_samples(&step, t_hi);
        }
        let checked = self.grid_samples(&step, t_hi);
        if let Some((t_event, which)) = crossing {
            self.end_at_exit(&step, t_event, which);
            return Ok(false);
        }
        if self.end_of_step(&step, checked) {
            return Ok(false);
        }
        if self.failure.is_some() {
            return Ok(false);
        }
        if let Some(p) = self.period {
            if self.ode.t() >= self.next_frame - 1e-12 && self.ode.t() < settings.t_end {
                let state = step.y1;
                self.held = Some(self.take_frame(self.next_frame, &state));
                self.ode.reset(state);
                self.next_frame += p;
            }
        }
        Ok(true)
    }

    /// The first FOV or pinhole crossing inside the step, when the step
    /// ends outside (or crosses out and back, seen at its midpoint).
    fn crossing(&self, step: &Step<N, 2>) -> Option<(f64, FovLimit)> {
        let limits = self.seen.limits();
        let values_at = |t: f64| {
            let s = step.at(t);
            self.seen
                .limit_values(self.lp.plant.feature_point(s.column(0).into_owned()))
        };
        let crossed = events::outside(&values_at(step.t1), limits.len())
            || events::outside(&values_at(0.5 * (step.t0 + step.t1)), limits.len());
        crossed.then(|| events::locate_crossing(step, limits, values_at))
    }

    /// [`DENSE_PER_STEP`] samples evenly spaced in `(t0, t_hi]`.
    fn dense_samples(&mut self, step: &Step<N, 2>, t_hi: f64) {
        for j in 1..=DENSE_PER_STEP {
            let t = step.t0 + (t_hi - step.t0) * (j as f64 / DENSE_PER_STEP as f64);
            let t = if j == DENSE_PER_STEP { t_hi } else { t };
            let sample = self.sample(t, &step.at(t)).0;
            self.observer.dense(&sample);
        }
    }

    /// The first time within tolerance in `[lo, hi]`, located on the dense
    /// output between the last time checked (not converged) and `hi` (like
    /// the FOV events), rather than read off the sample grid.
    fn locate_goal(&self, step: &Step<N, 2>, lo: f64, hi: f64) -> f64 {
        events::bisect_first(lo, hi, |t| self.converged(&self.sample(t, &step.at(t)).0))
    }

    /// The samples on the `sample_dt` grid inside `(t0, t_hi]`; returns the
    /// last time checked and found not converged.
    fn grid_samples(&mut self, step: &Step<N, 2>, t_hi: f64) -> f64 {
        let settings = self.lp.settings;
        let mut checked = step.t0;
        loop {
            let ts = self.next_sample_index as f64 * settings.sample_dt;
            if ts > t_hi + 1e-12 || ts > settings.t_end + 1e-12 {
                break;
            }
            let ts = ts.min(t_hi);
            let (smp, m) = self.sample(ts, &step.at(ts));
            self.metrics.path_length += (smp.x - self.prev_x).norm();
            self.prev_x = smp.x;
            self.observer.sample(&smp);
            self.recorder.record(&mut self.metrics, &smp, &m, true);
            if self.metrics.time_to_converge.is_none() {
                if self.converged(&smp) {
                    self.metrics.time_to_converge = Some(self.locate_goal(step, checked, ts));
                } else {
                    checked = ts;
                }
            }
            self.last = smp;
            self.next_sample_index += 1;
        }
        checked
    }

    /// The run ends at a located exit.
    fn end_at_exit(&mut self, step: &Step<N, 2>, t_event: f64, which: FovLimit) {
        let (smp, m) = self.sample(t_event, &step.at(t_event));
        self.metrics.path_length += (smp.x - self.prev_x).norm();
        if (smp.t - self.last.t).abs() > 1e-12 {
            self.observer.sample(&smp);
        }
        self.recorder.record(&mut self.metrics, &smp, &m, true);
        self.last = smp;
        self.exit = Some(Exit {
            t: t_event,
            x: smp.x,
            y: smp.y,
            limit: which,
        });
        self.outcome = Some(if which.is_behind() {
            Outcome::BehindCamera
        } else {
            Outcome::LeftFov
        });
    }

    /// The step's end: failed solves, the step-end sample, the goal test;
    /// `true` when the run ends at the goal.
    fn end_of_step(&mut self, step: &Step<N, 2>, checked: f64) -> bool {
        let lp = self.lp;
        let plant = lp.plant;
        let state = step.y1;
        if self.period.is_none() && lp.law.is_optimising() && lp.continuous_solve_failed(&self.servo, &state)
        {
            self.metrics.failed_solves += 1;
        }
        // Convergence at the step end. The command there is only needed as
        // the kinematic plant's velocity, which the integrator already has
        // (first same as last); a second-order torque is left to the samples.
        let end_command = match (plant.order(), self.ode.derivative()) {
            (1, Some(d)) => d.column(0).into_owned(),
            (1, None) => lp.command_at(&self.servo, &state, self.held),
            _ => VecN::<N>::zeros(),
        };
        let (end, m) = lp.sample_at(step.t1, &state, end_command);
        self.metrics.path_length += (end.x - self.prev_x).norm();
        self.prev_x = end.x;
        self.recorder
            .record(&mut self.metrics, &end, &m, plant.order() == 1);
        let done = self.converged(&end);
        if done && self.metrics.time_to_converge.is_none() {
            self.metrics.time_to_converge = Some(self.locate_goal(step, checked, step.t1));
        }
        if done && lp.settings.stop_on_goal {
            // The closing row carries the command in force there (the
            // step-end sample of a second-order plant left it out).
            let end = if plant.order() == 1 {
                end
            } else {
                self.sample(step.t1, &state).0
            };
            if (end.t - self.last.t).abs() > 1e-12 {
                self.observer.sample(&end);
            }
            self.last = end;
            self.outcome = Some(Outcome::Converged);
            return true;
        }
        if (end.t - self.last.t).abs() > 1e-12 {
            self.last = end;
        }
        false
    }

    /// The outcome, the closing sample and the run's metrics.
    fn finish(mut self, start: Start<N>) -> RunResult<N> {
        if self.outcome.is_some() {
            // The step over the budget ended the run at an event or the goal.
            self.failure = None;
        }
        if self.failure.is_some() {
            // The state where the integrator stopped closes the trace.
            let (end, m) = self.sample(self.ode.t(), &self.ode.y());
            if (end.t - self.last.t).abs() > 1e-12 && end.y.iter().all(|v| v.is_finite()) {
                self.observer.sample(&end);
                self.recorder.record(&mut self.metrics, &end, &m, true);
                self.last = end;
            }
            self.outcome = Some(Outcome::IntegrationFailed);
        }
        // The final time as a trace row, when it is not a sample time.
        if self.outcome.is_none() {
            let (end, _) = self.sample(self.ode.t(), &self.ode.y());
            if (end.t - self.last.t).abs() > 1e-12 {
                self.observer.sample(&end);
            }
            self.last = end;
            self.outcome = Some(if self.converged(&self.last) {
                Outcome::Converged
            } else {
                Outcome::TimeLimit
            });
        }
        let mut metrics = self.metrics;
        metrics.dropped_frames = self.frames.dropped;
        metrics.failed_solves += self.frames.failed_solves;
        metrics.max_row_disagreement_px = self.frames.max_row_disagreement;
        metrics.shield = self.frames.shield.finish();
        let goal_point = self.lp.truth.goal_point();
        // Between the path's own ends: a run stops within the goal
        // tolerance, short of the goal point, so a ratio to the goal's
        // distance could fall below 1 for a straight path.
        let straight = (self.last.x - start.point).norm();
        metrics.path_ratio = if straight > 0.0 {
            metrics.path_length / straight
        } else {
            1.0
        };
        RunResult {
            outcome: self.outcome.unwrap_or(Outcome::TimeLimit),
            exit: self.exit,
            last: self.last,
            goal_point,
            metrics,
            failure: self.failure,
        }
    }
}
