//! Stereo plots: top and side views of the safe set (the intersection of
//! both viewing frusta, cut at the collar's depth) with the trajectories,
//! and both camera images with their limits and the image paths.

use std::error::Error;
use std::path::{Path, PathBuf};

use fovservo::stereo::{StereoPullback, Vec3};
use fovservo::{NavigationFunction, Vec2};
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::stereo::StereoSample;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{both, bounds, draw_goal, draw_legend, equal_aspect, marker, plane_chart, Res};

/// One 3-D trajectory to draw.
pub struct StereoTrajectory<'a> {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Samples.
    pub samples: &'a [StereoSample],
    /// How it ended.
    pub outcome: Outcome,
}

/// One panel: a region outline, projected paths, the goal.
struct Panel {
    title: String,
    axes: (&'static str, &'static str),
    region: Vec<Vec2>,
    region_label: &'static str,
    goal: Vec2,
    project: fn(&StereoSample) -> Vec2,
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
    runs: &[StereoTrajectory],
) -> Res
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, (super::FONT, 22))?;
    let areas = root.split_evenly((1, panels.len()));
    for (area, p) in areas.iter().zip(panels) {
        let (w, h) = area.dim_in_pixel();
        let pts = p
            .region
            .iter()
            .copied()
            .chain(runs.iter().flat_map(|r| r.samples.iter().map(p.project)));
        let (lo, hi) = bounds(pts);
        let mut chart = plane_chart(
            area,
            &p.title,
            18,
            equal_aspect(lo, hi, w as f64 - 70.0, h as f64 - 90.0),
            p.axes,
        )?;
        let closed: Vec<(f64, f64)> = p
            .region
            .iter()
            .chain(p.region.first())
            .map(|v| (v[0], v[1]))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            closed.clone(),
            RGBColor(0, 114, 178).mix(0.08),
        )))?;
        chart
            .draw_series(std::iter::once(PathElement::new(closed, BLACK.stroke_width(2))))?
            .label(p.region_label)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
        for (i, r) in runs.iter().enumerate() {
            let path: Vec<(f64, f64)> = r
                .samples
                .iter()
                .map(p.project)
                .filter(|v| v.iter().all(|c| c.is_finite()))
                .map(|v| (v[0], v[1]))
                .collect();
            let color = r.color;
            let series = chart.draw_series(std::iter::once(PathElement::new(
                path.clone(),
                color.stroke_width(2),
            )))?;
            if i == 0 || runs[..i].iter().all(|o| o.label != r.label) {
                series
                    .label(r.label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            }
            if let Some(&(x, y)) = path.first() {
                chart.draw_series(std::iter::once(Circle::new((x, y), 3, color.stroke_width(1))))?;
            }
            if let Some(&(x, y)) = path.last() {
                marker(&mut chart, Vec2::new(x, y), r.outcome, color)?;
            }
        }
        draw_goal(&mut chart, Some(p.goal), "goal", BLACK)?;
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    root.present()?;
    Ok(())
}

/// The safe set's outline in the top (x–z) and side (y–z) views of the rig
/// frame: the column triangle triangulated at row 0, and the depths from
/// the nearest safe point to the collar's between the row limits.
pub fn safe_set_views(phi: &StereoPullback) -> (Vec<Vec2>, Vec<Vec2>) {
    let rig = phi.rig();
    let (c, r) = (rig.columns(), rig.rows());
    let rho = phi.image_nf().collar();
    let tri = [
        (c.min(), c.max()),
        (c.min(), c.min() + rho),
        (c.max() - rho, c.max()),
    ];
    let top: Vec<Vec2> = tri
        .iter()
        .filter_map(|&(a, b)| rig.triangulate(Vec3::new(a, b, 0.0)).ok())
        .map(|x| rig.to_rig(x))
        .map(|x| Vec2::new(x[0], x[2]))
        .collect();
    let (z_near, z_far) = (rig.baseline() / c.width(), rig.baseline() / rho);
    let side = vec![
        Vec2::new(r.min() * z_near, z_near),
        Vec2::new(r.max() * z_near, z_near),
        Vec2::new(r.max() * z_far, z_far),
        Vec2::new(r.min() * z_far, z_far),
    ];
    (top, side)
}

/// Basin maps of stereo sweep rows in the top and side views (rig frame),
/// coloured by outcome and by time to converge: `basin_top`, `basin_side`,
/// `basin_time_top`, `basin_time_side`.
pub fn stereo_basins(
    dir: &Path,
    name: &str,
    phi: &StereoPullback,
    rows: &[fovservo_sim::sweep::Row<3>],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    use super::basin::{basin_view, BasinPoint, BasinView, ColorBy};
    let rig = phi.rig();
    let (top, side) = safe_set_views(phi);
    let goal = rig.to_rig(phi.goal_point());
    let n = rows.len();
    let mut out = Vec::new();
    for (view, outline, project, axes) in [
        ("top", top, (0usize, 2usize), ("rig x [m]", "rig z (depth) [m]")),
        (
            "side",
            side,
            (1, 2),
            ("rig y (down the rows) [m]", "rig z (depth) [m]"),
        ),
    ] {
        let basin = BasinView {
            boundary: outline,
            goal: Some(Vec2::new(goal[project.0], goal[project.1])),
            axes,
            points: rows
                .iter()
                .map(|r| {
                    let x = rig.to_rig(r.start.point);
                    BasinPoint {
                        at: Vec2::new(x[project.0], x[project.1]),
                        outcome: r.outcome,
                        time_to_converge: r.time_to_converge,
                    }
                })
                .collect(),
        };
        out.extend(basin_view(
            dir,
            &format!("basin_{view}"),
            &basin,
            ColorBy::Outcome,
            &format!("{name}: outcome of {n} starts ({view} view)"),
        )?);
        out.extend(basin_view(
            dir,
            &format!("basin_time_{view}"),
            &basin,
            ColorBy::Time,
            &format!("{name}: time to converge ({view} view)"),
        )?);
    }
    Ok(out)
}

/// `<stem>_views` (top x–z, side y–z) and `<stem>_images` (camera 1 and 2).
pub fn stereo_plots(
    dir: &Path,
    stem: &str,
    name: &str,
    phi: &StereoPullback,
    runs: &[StereoTrajectory],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let rig = phi.rig();
    let (c, r) = (rig.columns(), rig.rows());
    // The views are drawn in the rig frame (the world frame when the rig has
    // no pose).
    let goal_x = rig.to_rig(phi.goal_point());
    let in_rig: Vec<Vec<StereoSample>> = runs
        .iter()
        .map(|t| {
            t.samples
                .iter()
                .map(|s| StereoSample {
                    x: rig.to_rig(s.x),
                    ..*s
                })
                .collect()
        })
        .collect();
    let runs_rig: Vec<StereoTrajectory> = runs
        .iter()
        .zip(&in_rig)
        .map(|(t, s)| StereoTrajectory {
            label: t.label.clone(),
            color: t.color,
            samples: s,
            outcome: t.outcome,
        })
        .collect();
    let runs = &runs_rig[..];
    let goal_y = phi.image_nf().goal();
    let (top, side) = safe_set_views(phi);
    let views = [
        Panel {
            title: "top view".into(),
            axes: ("rig x [m]", "rig z (depth) [m]"),
            region: top,
            region_label: "safe set",
            goal: Vec2::new(goal_x[0], goal_x[2]),
            project: |s| Vec2::new(s.x[0], s.x[2]),
        },
        Panel {
            title: "side view".into(),
            axes: ("rig y (down the rows) [m]", "rig z (depth) [m]"),
            region: side,
            region_label: "safe set",
            goal: Vec2::new(goal_x[1], goal_x[2]),
            project: |s| Vec2::new(s.x[1], s.x[2]),
        },
    ];
    let rect = vec![
        Vec2::new(c.min(), r.min()),
        Vec2::new(c.max(), r.min()),
        Vec2::new(c.max(), r.max()),
        Vec2::new(c.min(), r.max()),
    ];
    let images = [
        Panel {
            title: "camera 1 (at +δ/2)".into(),
            axes: ("y1 = column", "y3 = row"),
            region: rect.clone(),
            region_label: "image limits",
            goal: Vec2::new(goal_y[0], goal_y[2]),
            project: |s| Vec2::new(s.y[0], s.y[2]),
        },
        Panel {
            title: "camera 2 (at −δ/2)".into(),
            axes: ("y2 = column", "y3 = row"),
            region: rect,
            region_label: "image limits",
            goal: Vec2::new(goal_y[1], goal_y[2]),
            project: |s| Vec2::new(s.y[1], s.y[2]),
        },
    ];
    let mut out = Vec::new();
    let size = (1400, 700);
    let t1 = format!("{name}: top and side views");
    out.extend(both(
        dir,
        &format!("{stem}_views"),
        size,
        &|root| draw_panels(root, &t1, &views, runs),
        &|root| draw_panels(root, &t1, &views, runs),
    )?);
    let t2 = format!("{name}: both camera images");
    out.extend(both(
        dir,
        &format!("{stem}_images"),
        size,
        &|root| draw_panels(root, &t2, &images, runs),
        &|root| draw_panels(root, &t2, &images, runs),
    )?);
    Ok(out)
}
