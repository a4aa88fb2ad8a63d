//! Task space: pinholes, FOV wedges, visible set, safe set, NF level sets,
//! the arm, goal and runs.

use std::error::Error;
use std::path::{Path, PathBuf};

use fovservo::{Mechanism, Vec2};
use fovservo_sim::{Arm2, Model};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::layers;
use super::style::{self, bounds, equal_plane_chart, Glyph, Key, Res, Scale};
use super::{geometry, Trajectory};

/// Width of the key panel beside the chart.
const KEY_W: u32 = 290;

/// Task space: `<stem>.svg` and `<stem>.png`.
pub fn task_space(
    dir: &Path,
    stem: &str,
    model: &Model,
    arm: Option<&Arm2>,
    title: &str,
    trajectories: &[Trajectory],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900 + KEY_W, 760u32);
    style::both(dir, stem, size, &|r, s| {
        draw(r, s, model, arm, title, trajectories)
    })
}

fn elbow(a: &Arm2, q: Vec2) -> Vec2 {
    a.base_point() + a.base.rotation() * Vec2::new(a.links[0] * q[0].cos(), a.links[0] * q[0].sin())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: Scale,
    model: &Model,
    arm: Option<&Arm2>,
    title: &str,
    trajectories: &[Trajectory],
) -> Res
where
    DB::ErrorType: 'static,
{
    let Some(rig) = model.rig() else {
        root.fill(&WHITE)?;
        return Ok(());
    };
    let (root, left, right) = style::keyed(&root, s, title, 22, KEY_W)?;
    let safe = geometry::safe_set(model);
    let pinholes = [rig.camera(0).pinhole(), rig.camera(1).pinhole()];
    let (lo, hi) = bounds(
        safe.iter()
            .copied()
            .chain(pinholes)
            .chain(arm.map(|a| a.base_point()))
            .chain(arm.into_iter().flat_map(|a| {
                trajectories
                    .iter()
                    .flat_map(|t| t.samples.first().into_iter().chain(t.samples.last()))
                    .map(move |smp| elbow(a, smp.q))
            }))
            .chain(
                trajectories
                    .iter()
                    .flat_map(|t| t.drawn().iter().map(|smp| smp.x)),
            ),
    );
    let mut chart = equal_plane_chart(&left, s, 22, (lo, hi), ("x1 [m]", "x2 [m]"))?;
    // The scene fills the whole frame, not only the data's box.
    let (lo, hi) = style::plane_box(&chart);
    let mut keys = layers::rig_frame(&mut chart, s, rig, lo, hi)?;
    let f = |x: Vec2| model.phi_task(x);
    layers::level_sets(&mut chart, s, &f, lo, hi, 220, &[0.1, 0.3, 0.5, 0.7, 0.9, 0.99])?;
    keys.push(Key::new(
        Glyph::Line(style::GUIDE, 1, false),
        "navigation function's level sets φ = 0.1, 0.3, 0.5, 0.7, 0.9, 0.99",
    ));
    if !safe.is_empty() {
        let mut ring: Vec<(f64, f64)> = safe.iter().map(|p| (p[0], p[1])).collect();
        ring.push(ring[0]);
        chart.draw_series(std::iter::once(PathElement::new(ring, s.stroke(BLACK, 2))))?;
        keys.push(Key::new(
            Glyph::Line(BLACK, 2, false),
            "edge of the safe set (φ = 1)",
        ));
    }
    if let Some(arm) = arm {
        keys.extend(draw_arm(&mut chart, s, arm, trajectories, lo, hi)?);
    }
    let all = layers::runs_and_goal(
        &mut chart,
        s,
        trajectories,
        |smp| smp.x,
        (model.goal_point(), "goal"),
        ("Scene", keys),
    )?;
    style::present_with_key(&root, &right, s, &all, 40)
}

/// The arm at each start (light grey) and at the end of the first run (dark).
fn draw_arm<DB: DrawingBackend>(
    chart: &mut style::Plane<'_, DB>,
    s: Scale,
    arm: &Arm2,
    trajectories: &[Trajectory],
    lo: Vec2,
    hi: Vec2,
) -> Result<Vec<Key>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let links = |q: Vec2| {
        let base = arm.base_point();
        let e = elbow(arm, q);
        let tip = arm.feature_point(q);
        vec![(base[0], base[1]), (e[0], e[1]), (tip[0], tip[1])]
    };
    let light = RGBColor(175, 175, 175);
    let dark = RGBColor(60, 60, 60);
    for t in trajectories {
        if let Some(s0) = t.samples.first() {
            chart.draw_series(std::iter::once(PathElement::new(links(s0.q), s.stroke(light, 3))))?;
        }
    }
    if let Some(s1) = trajectories.first().and_then(|t| t.samples.last()) {
        chart.draw_series(std::iter::once(PathElement::new(links(s1.q), s.stroke(dark, 3))))?;
    }
    let b = arm.base_point();
    let d = (hi - lo) * 0.012;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(b[0] - d[0], b[1] - d[1]), (b[0] + d[0], b[1] + d[1])],
        BLACK.filled(),
    )))?;
    Ok(vec![
        Key::new(Glyph::Line(light, 3, false), "arm at each start"),
        Key::new(Glyph::Line(dark, 3, false), "arm at the end of run 1"),
    ])
}
