//! Basin-of-attraction maps: every plotted start coloured by its outcome, or
//! by its time to converge, in task and image space.

use std::error::Error;
use std::path::{Path, PathBuf};

use fovservo::Vec2;
use fovservo_sim::closed_loop::Outcome;
use fovservo_sim::sweep::Row;
use fovservo_sim::Model;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{both, bounds, draw_goal, draw_legend, equal_aspect, geometry, plane_chart};

/// Outcome colours (colour-blind-safe).
fn outcome_color(o: Outcome) -> RGBColor {
    match o {
        Outcome::Converged => RGBColor(0, 114, 178),
        Outcome::LeftFov => RGBColor(213, 94, 0),
        Outcome::BehindCamera => RGBColor(0, 0, 0),
        Outcome::TimeLimit => RGBColor(230, 159, 0),
    }
}

/// A perceptually ordered ramp (dark blue → yellow) for t ∈ [0, 1].
fn ramp(t: f64) -> RGBColor {
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = t.clamp(0.0, 1.0) * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    RGBColor(
        (a.0 + (b.0 - a.0) * f) as u8,
        (a.1 + (b.1 - a.1) * f) as u8,
        (a.2 + (b.2 - a.2) * f) as u8,
    )
}

/// What to colour by.
#[derive(Clone, Copy)]
pub enum ColorBy {
    /// Outcome.
    Outcome,
    /// Time to converge (log scale between the 1st and 99th percentile).
    Time,
}

/// One start of a basin map: where it is drawn, how it ended, when it
/// converged.
#[derive(Debug, Clone, Copy)]
pub struct BasinPoint {
    /// Its position in the map's plane.
    pub at: Vec2,
    /// How it ended.
    pub outcome: Outcome,
    /// First time within the goal tolerance.
    pub time_to_converge: Option<f64>,
}

/// A basin map's plane: the safe set's outline, the goal, the axes, the starts.
pub struct BasinView<'a> {
    /// The safe set's boundary (a closed polygon; empty for none).
    pub boundary: Vec<Vec2>,
    /// The goal.
    pub goal: Option<Vec2>,
    /// Axis labels.
    pub axes: (&'a str, &'a str),
    /// The starts.
    pub points: Vec<BasinPoint>,
}

/// Draws one basin map (SVG and PNG) of planar sweep rows, in task or
/// image space.
pub fn basin(
    dir: &Path,
    stem: &str,
    model: &Model,
    rows: &[Row],
    image_space: bool,
    by: ColorBy,
    title: &str,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let view = BasinView {
        boundary: if image_space {
            geometry::image_domain(model).0
        } else {
            geometry::safe_set(model)
        },
        goal: if image_space {
            model.goal_image()
        } else {
            model.goal_point()
        },
        axes: if image_space {
            ("y1 (camera 1, normalised)", "y2 (camera 2, normalised)")
        } else {
            ("x1 [m]", "x2 [m]")
        },
        points: rows
            .iter()
            .map(|r| BasinPoint {
                at: if image_space { r.image } else { r.start.point },
                outcome: r.outcome,
                time_to_converge: r.time_to_converge,
            })
            .collect(),
    };
    basin_view(dir, stem, &view, by, title)
}

/// Draws one basin map (SVG and PNG) of any plane.
pub fn basin_view(
    dir: &Path,
    stem: &str,
    view: &BasinView,
    by: ColorBy,
    title: &str,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900u32, 780u32);
    both(dir, stem, size, &|r| draw(r, view, by, title, size), &|r| {
        draw(r, view, by, title, size)
    })
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    view: &BasinView,
    by: ColorBy,
    title: &str,
    size: (u32, u32),
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let boundary = &view.boundary;
    let rows = &view.points;
    let (lo, hi) = bounds(boundary.iter().copied().chain(rows.iter().map(|r| r.at)));
    let (lo, hi) = equal_aspect(lo, hi, f64::from(size.0 - 90), f64::from(size.1 - 110));
    let mut chart = plane_chart(&root, title, 20, (lo, hi), view.axes)?;
    let times: Vec<f64> = rows
        .iter()
        .filter_map(|r| r.time_to_converge.filter(|t| *t > 0.0))
        .collect();
    let (tlo, thi) = {
        let mut t = times.clone();
        t.sort_by(f64::total_cmp);
        if t.is_empty() {
            (1.0, 10.0)
        } else {
            let q = |p: f64| t[((t.len() - 1) as f64 * p) as usize];
            (q(0.01).max(1e-6), q(0.99).max(q(0.01).max(1e-6) * 1.0001))
        }
    };
    let color = |r: &BasinPoint| match by {
        ColorBy::Outcome => outcome_color(r.outcome),
        ColorBy::Time => match (r.outcome, r.time_to_converge) {
            (Outcome::Converged, Some(t)) => ramp(((t.max(1e-9)).ln() - tlo.ln()) / (thi.ln() - tlo.ln())),
            _ => outcome_color(r.outcome),
        },
    };
    let radius = if rows.len() > 5000 { 1 } else { 2 };
    chart.draw_series(
        rows.iter()
            .map(|r| Circle::new((r.at[0], r.at[1]), radius, color(r).filled())),
    )?;
    if !boundary.is_empty() {
        let mut ring: Vec<(f64, f64)> = boundary.iter().map(|p| (p[0], p[1])).collect();
        ring.push(ring[0]);
        chart
            .draw_series(LineSeries::new(ring, BLACK.stroke_width(2)))?
            .label("safe set boundary")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    }
    draw_goal(&mut chart, view.goal, "goal", RGBColor(200, 0, 0))?;
    match by {
        ColorBy::Outcome => {
            for o in [
                Outcome::Converged,
                Outcome::LeftFov,
                Outcome::BehindCamera,
                Outcome::TimeLimit,
            ] {
                let n = rows.iter().filter(|r| r.outcome == o).count();
                let c = outcome_color(o);
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                    .label(format!("{} ({n})", o.as_str()))
                    .legend(move |(x, y)| Circle::new((x + 9, y), 5, c.filled()));
            }
        }
        ColorBy::Time => {
            for (k, f) in [0.0, 0.5, 1.0].into_iter().enumerate() {
                let t = (tlo.ln() + f * (thi.ln() - tlo.ln())).exp();
                let c = ramp(f);
                let label = match k {
                    0 => format!("converged in {t:.3} s (1st pct)"),
                    1 => format!("{t:.3} s"),
                    _ => format!("{t:.3} s (99th pct)"),
                };
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                    .label(label)
                    .legend(move |(x, y)| Circle::new((x + 9, y), 5, c.filled()));
            }
        }
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present()?;
    Ok(())
}
