//! The scenario of either rig as the commands see it: [`CompareRig`], with
//! its planar and stereo implementations, so that `compare`, `sweep` and
//! `robustness` each have one body. Below those commands (it imports
//! `simulate`'s plots only).

use std::path::{Path, PathBuf};

use fovservo::control::Shield;
use fovservo::{CameraMap, ClassicalJacobian};
use fovservo_sim::closed_loop::{DenseTrace, Law, RunError, RunResult, Start};
use fovservo_sim::compare::{contenders, shield_for, with_law, CompareError, Contender};
use fovservo_sim::scenario::{ScenarioFile, StereoSimulation};
use fovservo_sim::stereo::{StereoLoop, StereoSample, StereoScenario};
use fovservo_sim::sweep::{self, Row, SweepLoop, SweepSpace};
use fovservo_sim::{AnyLoop, AnyScenario, Scenario, ScenarioError, Simulation};

use crate::cmd::simulate::{draw, draw_stereo, run_color};
use crate::plot::basin::{self, ColorBy};
use crate::plot::stereo::StereoTrajectory;
use crate::report::Run;

/// The smallest FOV margin of a row's start image on `rig`.
pub fn start_margin<C: CameraMap<N>, const N: usize>(rig: &C, row: &sweep::Row<N>) -> f64 {
    rig.image_margins(row.image)
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// A job on a scenario of either rig, which [`with_rig`] hands the rig:
/// the one place that turns `[rig] kind` into a type.
pub trait RigJob {
    /// What the job gives.
    type Out;
    /// Runs the job on `rig`.
    fn run<R: CompareRig<N>, const N: usize>(self, rig: &R) -> Self::Out;
}

/// Validates the simulation of `scenario` and runs `job` on its rig.
///
/// # Errors
/// The simulation's [`ScenarioError`].
pub fn with_rig<J: RigJob>(scenario: &AnyScenario, job: J) -> Result<J::Out, ScenarioError> {
    Ok(match scenario {
        AnyScenario::Planar(scenario) => job.run(&PlanarCompare {
            scenario,
            sim: scenario.simulation()?,
        }),
        AnyScenario::Stereo(scenario) => job.run(&StereoCompare {
            scenario,
            sim: scenario.simulation()?,
        }),
    })
}

/// What the commands need of a scenario, on either rig (`N`: 2 planar, 3
/// the stereo pair): one body of `compare`, `sweep` and `robustness` serves both.
pub trait CompareRig<const N: usize> {
    /// The simulation's geometry and NF, where the starts are drawn.
    type Space: SweepSpace<N> + Sync;
    /// A contender's closed loop.
    type Loop: SweepLoop<N>;
    /// The simulation's plant.
    type Plant;
    /// The scenario file as parsed.
    fn file(&self) -> &ScenarioFile;
    /// The scenario's simulation.
    fn sim(&self) -> &Simulation<Self::Space, Self::Plant, N>;
    /// The plant's order (1 kinematic, 2 a mass).
    fn order(&self) -> u8;
    /// Whether the camera is sampled.
    fn sampled(&self) -> bool {
        self.sim().camera.sampling.is_some()
    }
    /// The contenders, tuned to the scenario's NF law.
    ///
    /// # Errors
    /// As [`fovservo_sim::compare::contenders`].
    fn contenders(&self, jacobian: ClassicalJacobian) -> Result<Vec<Contender<N>>, CompareError>;
    /// The safe set the starts are drawn from.
    fn space(&self) -> &Self::Space {
        &self.sim().model
    }
    /// The scenario's name (`scenario` when the file has none).
    fn name(&self) -> String {
        self.file().name.clone().unwrap_or_else(|| "scenario".into())
    }
    /// The scenario's law.
    fn law(&self) -> Law<N> {
        self.sim().law
    }
    /// The scenario's sampled-data shield, when on.
    fn shield(&self) -> Option<Shield> {
        self.sim().shield
    }
    /// The scenario's closed loop with `law` behind `shield`.
    fn loop_with(&self, law: Law<N>, shield: Option<Shield>) -> Self::Loop;
    /// The closed loop of `law`, and whether it runs with the shield
    /// ([`fovservo_sim::compare::shield_for`]).
    fn with_law(&self, law: Law<N>, shield_classical: bool) -> (Self::Loop, bool) {
        let shield = shield_for(&law, self.shield(), shield_classical);
        (self.loop_with(law, shield), shield.is_some())
    }
    /// The smallest FOV margin of a row's start on the true rig.
    fn start_margin(&self, row: &sweep::Row<N>) -> Option<f64>;
    /// Runs one start of `lp` with a dense trace.
    ///
    /// # Errors
    /// As the closed loop's run.
    fn traced(&self, lp: &Self::Loop, start: Start<N>) -> Result<(RunResult<N>, DenseTrace<N>), RunError>;
    /// A sweep's plots of its `kept` rows of `total` run on `lp`.
    ///
    /// # Errors
    /// A message when a plot cannot be written.
    fn sweep_plots(
        &self,
        dir: &Path,
        lp: &Self::Loop,
        kept: &[sweep::Row<N>],
        total: u64,
    ) -> Result<Vec<PathBuf>, String>;
    /// The overlay plots of `runs`; `nf` is the NF contender's law.
    ///
    /// # Errors
    /// A message when a plot cannot be written.
    fn draw(
        &self,
        dir: &Path,
        nf: Law<N>,
        shield_classical: bool,
        runs: &[Run<N>],
    ) -> Result<Vec<PathBuf>, String>;
}

/// A planar scenario with its simulation.
pub struct PlanarCompare<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// Its simulation.
    pub sim: Simulation,
}

impl CompareRig<2> for PlanarCompare<'_> {
    type Space = fovservo_sim::Model;
    type Loop = AnyLoop;
    type Plant = fovservo_sim::Plant;
    fn file(&self) -> &ScenarioFile {
        &self.scenario.file
    }
    fn sim(&self) -> &Simulation {
        &self.sim
    }
    fn order(&self) -> u8 {
        self.sim.plant.order()
    }
    fn contenders(&self, jacobian: ClassicalJacobian) -> Result<Vec<Contender<2>>, CompareError> {
        contenders(&self.sim, jacobian)
    }
    fn loop_with(&self, law: Law<2>, shield: Option<Shield>) -> AnyLoop {
        Simulation {
            law,
            shield,
            ..self.sim.clone()
        }
        .closed_loop()
    }
    fn sweep_plots(
        &self,
        dir: &Path,
        _: &AnyLoop,
        kept: &[sweep::Row<2>],
        _: u64,
    ) -> Result<Vec<PathBuf>, String> {
        plots(dir, self.scenario, kept, &self.name())
    }
    fn start_margin(&self, row: &sweep::Row<2>) -> Option<f64> {
        self.sim.model.rig().map(|r| start_margin(r, row))
    }
    fn traced(&self, lp: &AnyLoop, start: Start<2>) -> Result<(RunResult<2>, DenseTrace<2>), RunError> {
        let mut trace = DenseTrace::default();
        lp.run(start, &mut trace).map(|r| (r, trace))
    }
    fn draw(
        &self,
        dir: &Path,
        nf: Law<2>,
        shield_classical: bool,
        runs: &[Run<2>],
    ) -> Result<Vec<PathBuf>, String> {
        draw(
            dir,
            self.scenario,
            &with_law(&self.sim, nf, shield_classical),
            runs,
        )
    }
}

/// A stereo scenario with its simulation.
pub struct StereoCompare<'a> {
    /// The scenario.
    pub scenario: &'a StereoScenario,
    /// Its simulation.
    pub sim: StereoSimulation,
}

impl CompareRig<3> for StereoCompare<'_> {
    type Space = fovservo::stereo::StereoPullback;
    type Loop = StereoLoop;
    type Plant = fovservo_sim::StereoPlant;
    fn file(&self) -> &ScenarioFile {
        &self.scenario.file
    }
    fn sim(&self) -> &StereoSimulation {
        &self.sim
    }
    fn order(&self) -> u8 {
        self.sim.law.order()
    }
    fn contenders(&self, jacobian: ClassicalJacobian) -> Result<Vec<Contender<3>>, CompareError> {
        fovservo_sim::compare::stereo_contenders(&self.sim, jacobian)
    }
    fn loop_with(&self, law: Law<3>, shield: Option<Shield>) -> StereoLoop {
        StereoLoop {
            law,
            shield,
            ..self.sim.closed_loop()
        }
    }
    fn sweep_plots(
        &self,
        dir: &Path,
        lp: &StereoLoop,
        kept: &[sweep::Row<3>],
        total: u64,
    ) -> Result<Vec<PathBuf>, String> {
        stereo_plots(dir, self.scenario, lp, kept, total)
    }
    fn start_margin(&self, row: &sweep::Row<3>) -> Option<f64> {
        Some(start_margin(self.scenario.model.rig(), row))
    }
    fn traced(&self, lp: &StereoLoop, start: Start<3>) -> Result<(RunResult<3>, DenseTrace<3>), RunError> {
        let mut trace = DenseTrace::default();
        lp.run(start, &mut trace).map(|r| (r, trace))
    }
    fn draw(&self, dir: &Path, nf: Law<3>, _: bool, runs: &[Run<3>]) -> Result<Vec<PathBuf>, String> {
        let names: Vec<&str> = runs.iter().map(|r| r.controller.as_str()).collect();
        let trajectories: Vec<StereoTrajectory> = runs
            .iter()
            .map(|r| StereoTrajectory {
                label: r.controller.clone(),
                color: run_color(&names, &r.controller),
                samples: &r.trace,
                outcome: r.result.outcome,
            })
            .collect();
        draw_stereo(dir, self.scenario, &nf, &trajectories)
    }
}

/// The basin maps of a set of rows.
pub fn plots(dir: &Path, scenario: &Scenario, rows: &[Row], name: &str) -> Result<Vec<PathBuf>, String> {
    let e = |e: Box<dyn std::error::Error>| format!("plotting: {e}");
    let mut out = Vec::new();
    let n = rows.len();
    for (image, space) in [(false, "task"), (true, "image")] {
        out.extend(
            basin::basin(
                dir,
                &format!("basin_{space}"),
                &scenario.model,
                rows,
                image,
                ColorBy::Outcome,
                &format!("{name}: outcome of {n} starts ({space} space)"),
            )
            .map_err(e)?,
        );
        out.extend(
            basin::basin(
                dir,
                &format!("basin_time_{space}"),
                &scenario.model,
                rows,
                image,
                ColorBy::Time,
                &format!("{name}: time to converge ({space} space)"),
            )
            .map_err(e)?,
        );
    }
    Ok(out)
}

/// The trajectories of the first 300 plotted starts in both views and both
/// images, and the basin maps of the kept rows (a stereo sweep).
fn stereo_plots(
    dir: &Path,
    sc: &StereoScenario,
    lp: &StereoLoop,
    kept: &[Row<3>],
    total: u64,
) -> Result<Vec<PathBuf>, String> {
    let traces: Vec<(Vec<StereoSample>, fovservo_sim::Outcome)> = kept
        .iter()
        .take(300)
        .filter_map(|r| {
            let mut t = Vec::new();
            lp.run(r.start, &mut t).ok().map(|run| (t, run.outcome))
        })
        .collect();
    let law = lp.law.name();
    let trajectories: Vec<StereoTrajectory> = traces
        .iter()
        .map(|(t, o)| StereoTrajectory {
            label: if traces.len() as u64 == total {
                format!("{law} (all {total} starts)")
            } else {
                format!("{law} (the first {} of the sweep's {total} starts)", traces.len())
            },
            color: crate::plot::color_for(law, 0),
            samples: t,
            outcome: *o,
        })
        .collect();
    let name = sc.name();
    let e = |e: Box<dyn std::error::Error>| format!("plotting: {e}");
    let mut written = crate::plot::stereo::stereo_plots_px(
        dir,
        "sweep",
        &name,
        &sc.model,
        &trajectories,
        crate::plot::stereo::pixel_axes(&sc.file),
    )
    .map_err(e)?;
    written.extend(crate::plot::stereo::stereo_basins(dir, &name, &sc.model, kept).map_err(e)?);
    Ok(written)
}
