//! How a run ended: the outcome, the located exit, the metrics, and why an
//! integration stopped early or a run could not start.

use fovservo::{FovLimit, VecN};

use super::{Metrics, Sample};
use crate::ode::OdeError;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Image error (and speed) below tolerance.
    Converged,
    /// A FOV limit was crossed.
    LeftFov,
    /// The point went behind a camera.
    BehindCamera,
    /// `t_end` reached first.
    TimeLimit,
    /// The integrator could not go on ([`RunResult::failure`] says why):
    /// an outcome of this start, not the end of a sweep.
    IntegrationFailed,
}

impl Outcome {
    /// The name used in reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Converged => "converged",
            Outcome::LeftFov => "left_fov",
            Outcome::BehindCamera => "behind_camera",
            Outcome::TimeLimit => "time_limit",
            Outcome::IntegrationFailed => "integration_failed",
        }
    }

    /// Every outcome, in the order of the summaries.
    pub const ALL: [Outcome; 5] = [
        Outcome::Converged,
        Outcome::LeftFov,
        Outcome::BehindCamera,
        Outcome::TimeLimit,
        Outcome::IntegrationFailed,
    ];

    /// The outcome of a name written by [`Outcome::as_str`].
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.as_str() == name)
    }
}

/// The located FOV exit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit<const N: usize = 2> {
    /// Time \[s\].
    pub t: f64,
    /// Feature point.
    pub x: VecN<N>,
    /// Image (normalised); NaN behind a camera.
    pub y: VecN<N>,
    /// Which limit (`y1<ymin`, …, `behind camera 1|2` as text).
    pub limit: FovLimit,
}

/// Everything a run produced but its trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunResult<const N: usize = 2> {
    /// How it ended.
    pub outcome: Outcome,
    /// The located exit, if any.
    pub exit: Option<Exit<N>>,
    /// The final sample.
    pub last: Sample<N>,
    /// The goal point x* on the true rig.
    pub goal_point: VecN<N>,
    /// Metrics.
    pub metrics: Metrics,
    /// Why the integration stopped early ([`Outcome::IntegrationFailed`]).
    pub failure: Option<Failure>,
}

/// Why a run's integration stopped before its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Failure {
    /// The integrator failed (step size underflow, dynamics undefined).
    Ode(OdeError),
    /// The run took more than [`step_budget`](super::step_budget) accepted steps: the dynamics
    /// are too stiff (or too fast) for an explicit integrator.
    TooManySteps {
        /// Time reached \[s\].
        t: f64,
        /// Steps taken.
        steps: usize,
    },
}

/// A time for a message: three significant digits (`3.70e-7`, `12.5`).
fn seconds(t: f64) -> String {
    if t == 0.0 || (1e-3..1e6).contains(&t.abs()) {
        format!("{}", (t * 1e3).round() / 1e3)
    } else {
        format!("{t:.2e}")
    }
}

/// What kind of [`Failure`], as `starts.csv` names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// [`OdeError::StepSizeUnderflow`].
    StepSizeUnderflow,
    /// [`OdeError::UndefinedAtState`].
    UndefinedDynamics,
    /// [`Failure::TooManySteps`].
    TooManySteps,
}

impl FailureKind {
    const ALL: [FailureKind; 3] = [
        FailureKind::StepSizeUnderflow,
        FailureKind::UndefinedDynamics,
        FailureKind::TooManySteps,
    ];

    /// The name in `starts.csv`.
    pub fn as_str(&self) -> &'static str {
        match self {
            FailureKind::StepSizeUnderflow => "step_size_underflow",
            FailureKind::UndefinedDynamics => "undefined_dynamics",
            FailureKind::TooManySteps => "too_many_steps",
        }
    }

    /// The kind of a name written by [`FailureKind::as_str`].
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.as_str() == name)
    }

    /// What it means, in a sentence.
    pub fn describe(&self) -> &'static str {
        match self {
            FailureKind::StepSizeUnderflow => {
                "the step size shrank below what f64 resolves (the dynamics are too stiff or too fast for the tolerances)"
            }
            FailureKind::UndefinedDynamics => "the dynamics are undefined at the state reached",
            FailureKind::TooManySteps => {
                "the run needed more integration steps than sim.max_steps allows (the dynamics are too stiff for an explicit integrator, or sim.max_steps is too small)"
            }
        }
    }
}

impl Failure {
    /// Its kind.
    pub fn kind(&self) -> FailureKind {
        match self {
            Failure::Ode(OdeError::StepSizeUnderflow { .. }) => FailureKind::StepSizeUnderflow,
            Failure::Ode(OdeError::UndefinedAtState { .. }) => FailureKind::UndefinedDynamics,
            Failure::TooManySteps { .. } => FailureKind::TooManySteps,
        }
    }

    /// The time the integration stopped at \[s\].
    pub fn t(&self) -> f64 {
        match *self {
            Failure::Ode(OdeError::StepSizeUnderflow { t } | OdeError::UndefinedAtState { t }) => t,
            Failure::TooManySteps { t, .. } => t,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Failure::Ode(OdeError::StepSizeUnderflow { t }) => write!(
                f,
                "integration failed at t = {} s: the step size shrank below what f64 resolves \
                 (the dynamics are too stiff or too fast for the tolerances)",
                seconds(t)
            ),
            Failure::Ode(OdeError::UndefinedAtState { t }) => write!(
                f,
                "integration failed at t = {} s: the dynamics are undefined at the current state",
                seconds(t)
            ),
            Failure::TooManySteps { t, steps } => write!(
                f,
                "integration stopped at t = {} s after {steps} steps, the most sim.max_steps allows: \
                 the dynamics are too stiff for an explicit integrator, or sim.max_steps is too small",
                seconds(t)
            ),
        }
    }
}

/// Why a run could not be carried out at all.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// The start is not a valid state.
    BadStart(String),
    /// A stop was requested ([`crate::interrupt`]) while the run was going.
    Interrupted {
        /// Simulated time reached \[s\].
        t: f64,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::BadStart(m) => write!(f, "invalid start: {m}"),
            RunError::Interrupted { t } => write!(f, "interrupted at t = {t} s"),
        }
    }
}

impl std::error::Error for RunError {}
