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

use super::layers::{self, PathRun};
use super::style::{self, bounds, draw_goal, equal_aspect, marker_keys, plane_chart, Glyph, Key, Res, Scale};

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

/// Both cameras' pixel intrinsics (the same for both: a rectified pair),
/// for image plots in pixels.
#[derive(Debug, Clone, Copy)]
pub struct PixelAxes {
    /// Focal length \[px\].
    pub focal: f64,
    /// Principal point (column, row) \[px\].
    pub principal: [f64; 2],
}

/// The pixel axes of a stereo scenario file (from `rig.intrinsics`), if it
/// gives them.
pub fn pixel_axes(file: &fovservo_sim::scenario::ScenarioFile) -> Option<PixelAxes> {
    let k = file.rig.as_ref()?.intrinsics?;
    Some(PixelAxes {
        focal: k.focal,
        principal: k.principal.unwrap_or([0.5 * k.width, 0.5 * k.height]),
    })
}

/// One panel: a region outline, projected paths, the goal.
struct Panel {
    title: String,
    axes: (String, String),
    region: Vec<Vec2>,
    region_label: &'static str,
    goal: Vec2,
    project: Box<dyn Fn(&StereoSample) -> Vec2>,
    /// The second axis points down (image rows).
    rows_down: bool,
}

/// At most this many runs are drawn; beyond, a representative subset.
const MAX_DRAWN: usize = 40;

const KEY_W: u32 = 270;

/// Which runs to draw: all up to [`MAX_DRAWN`]; beyond, every run that did
/// not converge (up to a quarter of the budget) and evenly spaced others.
fn subset(runs: &[StereoTrajectory]) -> Vec<usize> {
    if runs.len() <= MAX_DRAWN {
        return (0..runs.len()).collect();
    }
    let failed: Vec<usize> = (0..runs.len())
        .filter(|&i| runs[i].outcome != Outcome::Converged)
        .take(MAX_DRAWN / 4)
        .collect();
    let rest: Vec<usize> = (0..runs.len()).filter(|i| !failed.contains(i)).collect();
    let want = MAX_DRAWN - failed.len();
    let mut pick: Vec<usize> = (0..want).map(|k| rest[k * rest.len() / want]).collect();
    pick.extend(failed);
    pick.sort_unstable();
    pick.dedup();
    pick
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: Scale,
    title: &str,
    panels: &[Panel],
    runs: &[StereoTrajectory],
) -> Res
where
    DB::ErrorType: 'static,
{
    let (root, left, right) = style::keyed(&root, s, title, 22, KEY_W)?;
    let areas = left.split_evenly((1, panels.len()));
    let drawn = subset(runs);
    let mut keys = Vec::new();
    for (area, p) in areas.iter().zip(panels) {
        let (w, h) = area.dim_in_pixel();
        let pts = p
            .region
            .iter()
            .copied()
            .chain(drawn.iter().flat_map(|&i| runs[i].samples.iter().map(&p.project)));
        let (lo, hi) = bounds(pts);
        let (mut lo, mut hi) = equal_aspect(
            lo,
            hi,
            f64::from(w) - f64::from(s.px(80)),
            f64::from(h) - f64::from(s.px(100)),
        );
        if p.rows_down {
            std::mem::swap(&mut lo[1], &mut hi[1]);
        }
        let mut chart = plane_chart(area, s, &p.title, 18, (lo, hi), (&p.axes.0, &p.axes.1))?;
        let closed: Vec<(f64, f64)> = p
            .region
            .iter()
            .chain(p.region.first())
            .map(|v| (v[0], v[1]))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            closed.clone(),
            layers::VISIBLE.mix(0.4).filled(),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(closed, s.stroke(BLACK, 2))))?;
        let path_runs: Vec<PathRun> = drawn
            .iter()
            .map(|&i| PathRun {
                label: &runs[i].label,
                color: runs[i].color,
                points: runs[i].samples.iter().map(&p.project).collect(),
                outcome: runs[i].outcome,
            })
            .collect();
        // Numbers only help with a few runs.
        let k = layers::paths(&mut chart, s, &path_runs, drawn.len() <= 12)?;
        draw_goal(&mut chart, s, Some(p.goal), BLACK)?;
        if keys.is_empty() {
            keys.push(Key::new(Glyph::None, "Runs"));
            if drawn.len() < runs.len() {
                keys.push(Key::new(
                    Glyph::Note,
                    format!(
                        "{} of the {} runs simulated are drawn: those that did not converge, and others evenly spread",
                        drawn.len(),
                        runs.len()
                    ),
                ));
            }
            let mut seen: Vec<String> = Vec::new();
            for key in k {
                if !seen.contains(&key.label) {
                    seen.push(key.label.clone());
                    keys.push(key);
                }
            }
            let outcomes: Vec<Outcome> = drawn.iter().map(|&i| runs[i].outcome).collect();
            keys.extend(marker_keys(&outcomes, (2..=12).contains(&drawn.len())));
            keys.push(Key::new(Glyph::Goal(BLACK), "goal"));
            keys.push(Key::new(Glyph::Fill(layers::VISIBLE.mix(0.4)), p.region_label));
        }
    }
    style::present_with_key(&root, &right, s, &keys, 40)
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

/// `<stem>_views` (top x–z, side y–z) and `<stem>_images` (camera 1 and 2),
/// images in normalised coordinates (see [`stereo_plots_px`]).
pub fn stereo_plots(
    dir: &Path,
    stem: &str,
    name: &str,
    phi: &StereoPullback,
    runs: &[StereoTrajectory],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    stereo_plots_px(dir, stem, name, phi, runs, None)
}

/// `<stem>_views` (top x–z, side y–z) and `<stem>_images` (camera 1 and 2,
/// in pixels when `pixels` are given, rows pointing down as in an image).
pub fn stereo_plots_px(
    dir: &Path,
    stem: &str,
    name: &str,
    phi: &StereoPullback,
    runs: &[StereoTrajectory],
    pixels: Option<PixelAxes>,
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
    // Rig coordinate k (x across, y down the rows) against the depth z.
    let view = |title: &str, axis: &str, region: Vec<Vec2>, k: usize| Panel {
        title: title.into(),
        axes: (axis.into(), "rig z (depth) [m]".into()),
        region,
        region_label: "safe set",
        goal: Vec2::new(goal_x[k], goal_x[2]),
        project: Box::new(move |s| Vec2::new(s.x[k], s.x[2])),
        rows_down: false,
    };
    let views = [
        view("top view", "rig x [m]", top, 0),
        view("side view", "rig y (down the rows) [m]", side, 1),
    ];
    // Image coordinates: pixels (u = f·y + c) when known.
    let (f, [cu, cv], unit) = match pixels {
        Some(p) => (p.focal, p.principal, "[px]"),
        None => (1.0, [0.0, 0.0], "(normalised)"),
    };
    let to_px = move |col: f64, row: f64| Vec2::new(f * col + cu, f * row + cv);
    let rect = vec![
        to_px(c.min(), r.min()),
        to_px(c.max(), r.min()),
        to_px(c.max(), r.max()),
        to_px(c.min(), r.max()),
    ];
    let images = [
        Panel {
            title: "camera 1 (at +δ/2)".into(),
            axes: (format!("column u {unit}"), format!("row v {unit}, pointing down")),
            region: rect.clone(),
            region_label: "image (the camera's field of view)",
            goal: to_px(goal_y[0], goal_y[2]),
            project: Box::new(move |s| to_px(s.y[0], s.y[2])),
            rows_down: true,
        },
        Panel {
            title: "camera 2 (at −δ/2)".into(),
            axes: (format!("column u {unit}"), format!("row v {unit}, pointing down")),
            region: rect,
            region_label: "image (the camera's field of view)",
            goal: to_px(goal_y[1], goal_y[2]),
            project: Box::new(move |s| to_px(s.y[1], s.y[2])),
            rows_down: true,
        },
    ];
    let mut out = Vec::new();
    let size = (1400 + KEY_W, 700);
    let t1 = format!("{name}: top and side views");
    out.extend(style::both(dir, &format!("{stem}_views"), size, &|root, s| {
        draw_panels(root, s, &t1, &views, runs)
    })?);
    let t2 = format!("{name}: both camera images");
    out.extend(style::both(dir, &format!("{stem}_images"), size, &|root, s| {
        draw_panels(root, s, &t2, &images, runs)
    })?);
    Ok(out)
}
