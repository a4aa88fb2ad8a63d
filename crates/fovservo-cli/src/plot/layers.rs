//! Layers several plots draw: the rig (visible set, FOV rays, pinholes),
//! NF level sets, and runs with numbered starts and outcome markers.

use fovservo::{Rig, Vec2};
use fovservo_sim::closed_loop::Outcome;
use plotters::prelude::*;

use super::geometry;
use super::style::{
    draw_goal, end_marker, marker_keys, run_shade, start_marker, Glyph, Key, Plane, Res, Scale, GUIDE,
};
use super::Trajectory;
use fovservo_sim::Sample;

/// The shade of the visible set V.
pub const VISIBLE: RGBColor = RGBColor(200, 220, 240);

/// The visible set (shaded), both cameras' FOV boundary rays and their
/// pinholes with labels, clipped to the view `[lo, hi]`; returns its key.
pub fn rig_frame<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    s: Scale,
    rig: &Rig,
    lo: Vec2,
    hi: Vec2,
) -> Result<Vec<Key>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let vis = geometry::visible_polygon(rig, lo, hi);
    let mut keys = Vec::new();
    if !vis.is_empty() {
        chart.draw_series(std::iter::once(Polygon::new(
            vis.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(),
            VISIBLE.mix(0.45).filled(),
        )))?;
        keys.push(Key::new(
            Glyph::Fill(VISIBLE.mix(0.45)),
            "seen by both cameras (visible set V)",
        ));
    }
    let reach = 3.0 * (hi - lo).norm();
    let ray = RGBColor(110, 110, 110);
    for (i, cam) in rig.cameras().iter().enumerate() {
        let p = cam.pinhole();
        for y in [cam.fov.min(), cam.fov.max()] {
            let d = cam.ray_direction(y).normalize() * reach;
            if let Some((a, b)) = geometry::clip_segment(p, p + d, lo, hi) {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(a[0], a[1]), (b[0], b[1])],
                    s.stroke(ray, 1),
                )))?;
            }
        }
        if p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1] {
            chart.draw_series(std::iter::once(TriangleMarker::new(
                (p[0], p[1]),
                s.px(8),
                BLACK.filled(),
            )))?;
            // Label each pinhole on the side away from the other one, below it.
            let other = rig.camera(1 - i).pinhole();
            let left = p[0] < other[0];
            let dx = if left { -s.off(70) } else { s.off(8) };
            chart.draw_series(std::iter::once(
                EmptyElement::at((p[0], p[1]))
                    + Text::new(
                        format!("camera {}", i + 1),
                        (dx, s.off(8)),
                        s.font(14).color(&BLACK),
                    ),
            ))?;
        }
    }
    keys.push(Key::new(
        Glyph::Line(ray, 1, false),
        "edges of each camera's field of view",
    ));
    keys.push(Key::new(Glyph::Pinhole, "camera pinholes"));
    Ok(keys)
}

/// Level sets of `f` at `levels` in grey over `[lo, hi]`.
pub fn level_sets<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    s: Scale,
    f: &dyn Fn(Vec2) -> Option<f64>,
    lo: Vec2,
    hi: Vec2,
    n: usize,
    levels: &[f64],
) -> Res
where
    DB::ErrorType: 'static,
{
    for &level in levels {
        let segs = geometry::contour(f, lo, hi, n, level);
        chart.draw_series(segs.into_iter().map(|(a, b)| {
            PathElement::new(vec![(a[0], a[1]), (b[0], b[1])], s.stroke_rgba(GUIDE.mix(0.9), 1))
        }))?;
    }
    Ok(())
}

/// One run as a plane path.
pub struct PathRun<'a> {
    /// The controller (the key's label).
    pub label: &'a str,
    /// The controller's colour.
    pub color: RGBColor,
    /// The path (dense where the trace has it).
    pub points: Vec<Vec2>,
    /// How it ended.
    pub outcome: Outcome,
}

/// Draws runs: each controller in its colour and line width, its runs in
/// shades of it, the starts numbered when `number` (numbers help with a
/// few runs only); returns one key line per controller, naming a
/// controller whose runs repeat an earlier one's.
pub fn paths<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    s: Scale,
    runs: &[PathRun],
    number: bool,
) -> Result<Vec<Key>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut keys: Vec<Key> = Vec::new();
    let mut labels: Vec<&str> = Vec::new();
    for r in runs {
        if !labels.contains(&r.label) {
            labels.push(r.label);
        }
    }
    let point_groups: Vec<Vec<&[Vec2]>> = labels
        .iter()
        .map(|l| {
            runs.iter()
                .filter(|r| r.label == *l)
                .map(|r| r.points.as_slice())
                .collect()
        })
        .collect();
    let repeated = super::style::repeats(&point_groups, |a, b| {
        super::style::same_to_plot(a[0], b[0]) && super::style::same_to_plot(a[1], b[1])
    });
    for (gk, label) in labels.iter().enumerate() {
        let group: Vec<&PathRun> = runs.iter().filter(|r| r.label == *label).collect();
        let n = group.len();
        for (i, r) in group.iter().enumerate() {
            let color = run_shade(r.color, i, n);
            let pts: Vec<(f64, f64)> = r
                .points
                .iter()
                .filter(|p| p.iter().all(|v| v.is_finite()))
                .map(|p| (p[0], p[1]))
                .collect();
            let (Some(first), Some(last)) = (pts.first().copied(), pts.last().copied()) else {
                continue;
            };
            chart.draw_series(std::iter::once(PathElement::new(
                pts,
                s.stroke_f(color, super::style::group_width(gk)),
            )))?;
            // Starts shared by several controllers are numbered once.
            let shown = (number && labels.first() == Some(label) && n > 1).then_some(i);
            start_marker(chart, s, Vec2::new(first.0, first.1), shown, color)?;
            end_marker(chart, s, Vec2::new(last.0, last.1), r.outcome, color)?;
        }
        let base = group.first().map_or(BLACK, |r| r.color);
        let text = super::style::runs_key(label, n, "dark to light", repeated[gk].map(|j| labels[j]));
        keys.push(Key::new(
            Glyph::Line(base, super::style::group_width(gk).round().max(1.0) as u32, false),
            text,
        ));
    }
    Ok(keys)
}

/// The runs in the plane `point` picks from each sample (task point or
/// image), the goal there, and the plot's whole key: a "Runs" heading, one
/// key a controller, the outcome markers and the goal labelled
/// `goal_label`, then the plane's own keys `plane.1` under the heading
/// `plane.0`.
pub fn runs_and_goal<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    s: Scale,
    trajectories: &[Trajectory],
    point: fn(&Sample) -> Vec2,
    (goal, goal_label): (Option<Vec2>, &str),
    plane: (&str, Vec<Key>),
) -> Result<Vec<Key>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let runs: Vec<PathRun> = trajectories
        .iter()
        .map(|t| PathRun {
            label: &t.label,
            color: t.color,
            points: t.drawn().iter().map(point).collect(),
            outcome: t.outcome,
        })
        .collect();
    let mut keys = vec![Key::new(Glyph::None, "Runs")];
    keys.extend(paths(chart, s, &runs, true)?);
    draw_goal(chart, s, goal, BLACK)?;
    let outcomes: Vec<_> = trajectories.iter().map(|t| t.outcome).collect();
    keys.extend(marker_keys(&outcomes, trajectories.len() > 1));
    keys.push(Key::new(Glyph::Goal(BLACK), goal_label));
    keys.push(Key::new(Glyph::None, plane.0));
    keys.extend(plane.1);
    Ok(keys)
}
