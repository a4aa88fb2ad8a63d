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

use super::geometry;
use super::style::{self, bounds, draw_goal, draw_key, equal_plane_chart, log_label, Glyph, Key, Scale};

/// Outcome colours (Okabe–Ito: told apart with the common colour-vision
/// deficiencies, and none of them on the time map's ramp).
pub fn outcome_color(o: Outcome) -> RGBColor {
    match o {
        Outcome::Converged => RGBColor(0, 114, 178),
        Outcome::LeftFov => RGBColor(213, 94, 0),
        Outcome::BehindCamera => RGBColor(0, 0, 0),
        Outcome::TimeLimit => RGBColor(204, 121, 167),
        Outcome::IntegrationFailed => RGBColor(86, 180, 233),
    }
}

/// What an outcome means, in plain words.
pub fn outcome_words(o: Outcome) -> &'static str {
    match o {
        Outcome::Converged => "converged",
        Outcome::LeftFov => "left a camera's view",
        Outcome::BehindCamera => "went behind a camera",
        Outcome::TimeLimit => "time limit: still moving at t_end",
        Outcome::IntegrationFailed => "integration failed (see starts.csv's failure column)",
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

const KEY_W: u32 = 270;

/// Draws one basin map (SVG and PNG) of any plane.
pub fn basin_view(
    dir: &Path,
    stem: &str,
    view: &BasinView,
    by: ColorBy,
    title: &str,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900 + KEY_W, 780u32);
    style::both(dir, stem, size, &|r, s| draw(r, s, view, by, title))
}

/// Tick values of a logarithmic colour bar on `[lo, hi]`: 1, 2, 5 times the
/// decades, or every digit when that gives fewer than three.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let pick = |ms: &[f64]| {
        let mut out = Vec::new();
        let (e0, e1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
        for e in e0..=e1 {
            for m in ms {
                let v = m * 10f64.powi(e);
                if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                    out.push(v);
                }
            }
        }
        out
    };
    let t = pick(&[1.0, 2.0, 5.0]);
    if t.len() >= 3 {
        t
    } else {
        pick(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: Scale,
    view: &BasinView,
    by: ColorBy,
    title: &str,
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let (root, left, right) = style::keyed(&root, s, title, 20, KEY_W)?;
    let boundary = &view.boundary;
    let rows = &view.points;
    let (lo, hi) = bounds(boundary.iter().copied().chain(rows.iter().map(|r| r.at)));
    let mut chart = equal_plane_chart(&left, s, 20, (lo, hi), view.axes)?;
    let mut times: Vec<f64> = rows
        .iter()
        .filter(|r| r.outcome == Outcome::Converged)
        .filter_map(|r| r.time_to_converge.filter(|t| *t > 0.0))
        .collect();
    times.sort_by(f64::total_cmp);
    // The bar spans the 1st to the 99th percentile (exact order statistics
    // of the plotted starts); faster and slower starts take its end colours.
    let (tlo, thi) = if times.is_empty() {
        (1.0, 10.0)
    } else {
        let q = |p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
        let a = q(0.01).max(1e-6);
        (a, q(0.99).max(a * 1.01))
    };
    let frac = |t: f64| (t.max(1e-12).ln() - tlo.ln()) / (thi.ln() - tlo.ln());
    let color = |r: &BasinPoint| match by {
        ColorBy::Outcome => outcome_color(r.outcome),
        ColorBy::Time => match (r.outcome, r.time_to_converge) {
            (Outcome::Converged, Some(t)) => ramp(frac(t)),
            _ => outcome_color(r.outcome),
        },
    };
    let radius = if rows.len() > 5000 { 15 } else { 22 } * s.0 / 10;
    chart.draw_series(
        rows.iter()
            .map(|r| Circle::new((r.at[0], r.at[1]), radius, color(r).filled())),
    )?;
    let mut keys = Vec::new();
    let n = rows.len();
    let outcomes = Outcome::ALL;
    match by {
        ColorBy::Outcome => {
            keys.push(Key::new(Glyph::None, format!("Outcome of {n} starts")));
            for o in outcomes {
                let k = rows.iter().filter(|r| r.outcome == o).count();
                if k > 0 || !matches!(o, Outcome::BehindCamera | Outcome::IntegrationFailed) {
                    keys.push(Key::new(
                        Glyph::Dot(outcome_color(o)),
                        format!("{} ({k})", outcome_words(o)),
                    ));
                }
            }
        }
        ColorBy::Time => {
            keys.push(Key::new(Glyph::None, format!("{n} starts")));
            for o in outcomes.into_iter().skip(1) {
                let k = rows.iter().filter(|r| r.outcome == o).count();
                if k > 0 || o == Outcome::TimeLimit {
                    keys.push(Key::new(
                        Glyph::Dot(outcome_color(o)),
                        format!("{} ({k})", outcome_words(o)),
                    ));
                }
            }
        }
    }
    if !boundary.is_empty() {
        let mut ring: Vec<(f64, f64)> = boundary.iter().map(|p| (p[0], p[1])).collect();
        ring.push(ring[0]);
        chart.draw_series(std::iter::once(PathElement::new(ring, s.stroke(BLACK, 2))))?;
        keys.push(Key::new(Glyph::Line(BLACK, 2, false), "edge of the safe set"));
    }
    let goal_color = RGBColor(0, 0, 0);
    draw_goal(&mut chart, s, view.goal, goal_color)?;
    if view.goal.is_some() {
        keys.push(Key::new(Glyph::Goal(goal_color), "goal"));
    }
    draw_key(&right, s, &keys, 30)?;
    if let ColorBy::Time = by {
        // The colour bar, below the key: log scale, labelled in seconds.
        let top = s.off(60 + 26 * keys.len() as i32);
        let bar_h = s.off(300);
        let (x0, x1) = (s.off(20), s.off(44));
        right.draw(&Text::new(
            format!("converged: time to converge [s], {} starts", times.len()),
            (s.off(6), top - s.off(30)),
            s.font(14).color(&BLACK),
        ))?;
        let steps = 200;
        for i in 0..steps {
            let f0 = i as f64 / steps as f64;
            let y_hi = top + bar_h - (f64::from(bar_h) * (i + 1) as f64 / steps as f64) as i32;
            let y_lo = top + bar_h - (f64::from(bar_h) * f0) as i32;
            right.draw(&Rectangle::new(
                [(x0, y_hi), (x1, y_lo)],
                ramp(f0 + 0.5 / steps as f64).filled(),
            ))?;
        }
        right.draw(&Rectangle::new(
            [(x0, top), (x1, top + bar_h)],
            s.stroke(BLACK, 1),
        ))?;
        for t in log_ticks(tlo, thi) {
            let y = top + bar_h - (f64::from(bar_h) * frac(t)) as i32;
            right.draw(&PathElement::new(
                vec![(x1, y), (x1 + s.off(6), y)],
                s.stroke(BLACK, 1),
            ))?;
            right.draw(&Text::new(
                log_label(&t),
                (x1 + s.off(10), y - s.off(8)),
                s.font(13).color(&BLACK),
            ))?;
        }
        for (y, text) in [
            (
                top - s.off(14),
                format!("≥ {} (99th percentile)", log_label(&round3(thi))),
            ),
            (
                top + bar_h + s.off(4),
                format!("≤ {} (1st percentile)", log_label(&round3(tlo))),
            ),
        ] {
            right.draw(&Text::new(
                text,
                (s.off(6), y),
                s.font(12).color(&RGBColor(60, 60, 60)),
            ))?;
        }
        right.draw(&Text::new(
            "log scale",
            (s.off(6), top + bar_h + s.off(22)),
            s.font(12).color(&RGBColor(60, 60, 60)),
        ))?;
    }
    root.present()?;
    Ok(())
}

/// `v` to three significant digits (for labels).
fn round3(v: f64) -> f64 {
    if !(v.is_finite() && v > 0.0) {
        return v;
    }
    let e = v.log10().floor() as i32 - 2;
    (v / 10f64.powi(e)).round() * 10f64.powi(e)
}
