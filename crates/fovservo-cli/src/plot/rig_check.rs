//! `check-rig`'s figure: the rig, its FOV wedges, the visible set (all of
//! it when bounded; when not, far enough out to show the goal and the way
//! it opens to infinity), the goal, the pinhole line, the corners of V, the
//! certified flows and, in the key, which hypothesis fails and why.

use std::error::Error;
use std::path::{Path, PathBuf};

use fovservo::rig::Corner;
use fovservo::{Rig, Vec2};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::layers;
use super::style::{self, bounds, draw_goal, equal_plane_chart, Glyph, Key, Res, Scale};

const KEY_W: u32 = 300;
const FAIL: RGBColor = RGBColor(213, 94, 0);
const FLOW: RGBColor = RGBColor(0, 114, 178);

/// What the check-rig figure shows.
pub struct RigCheckView<'a> {
    /// The rig.
    pub rig: &'a Rig,
    /// The scenario's safe set (its edge, where φ = 1), empty when the
    /// scenario does not build.
    pub safe: &'a [Vec2],
    /// Certified descent flows (task space), empty when not certified.
    pub paths: &'a [Vec<Vec2>],
    /// The goal point, when the scenario has one.
    pub goal: Option<Vec2>,
    /// How many flows were run (the paths are the first of them).
    pub flows_run: usize,
    /// The figure's title.
    pub title: &'a str,
    /// A closing line of the key (what the failures mean for the scenario).
    pub note: Option<String>,
}

/// The figure without a goal (see [`rig_check_view`]).
pub fn rig_check(
    dir: &Path,
    stem: &str,
    rig: &Rig,
    paths: &[Vec<Vec2>],
    title: &str,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    rig_check_view(
        dir,
        stem,
        &RigCheckView {
            rig,
            safe: &[],
            paths,
            goal: None,
            flows_run: paths.len(),
            title,
            note: None,
        },
    )
}

/// `<stem>.svg` and `<stem>.png`.
pub fn rig_check_view(dir: &Path, stem: &str, view: &RigCheckView) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900 + KEY_W, 760u32);
    style::both(dir, stem, size, &|r, s| draw(r, s, view))
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, s: Scale, view: &RigCheckView) -> Res
where
    DB::ErrorType: 'static,
{
    let rig = view.rig;
    let (root, left, right) = style::keyed(&root, s, view.title, 20, KEY_W)?;
    let vs = rig.visible_set();
    let hyp = vs.hypothesis();
    let pinholes = [rig.camera(0).pinhole(), rig.camera(1).pinhole()];
    let finite: Vec<Vec2> = vs
        .vertices()
        .iter()
        .zip(vs.corners())
        .filter(|(_, c)| !matches!(c, Corner::Far))
        .map(|(x, _)| *x)
        .collect();
    let mut pts: Vec<Vec2> = finite.iter().copied().chain(pinholes).chain(view.goal).collect();
    pts.extend(view.paths.iter().flatten().copied());
    // How far out to draw: the rig's size, the goal's distance, and (for an
    // unbounded V) far enough along its recession cone to see it open.
    let (blo, bhi) = bounds(pts.iter().copied());
    let extent = (bhi - blo)
        .norm()
        .max((pinholes[0] - pinholes[1]).norm())
        .max(1.0);
    if let Some(cone) = vs.recession_cone() {
        let apex = finite
            .first()
            .copied()
            .unwrap_or((pinholes[0] + pinholes[1]) * 0.5);
        for d in [cone.from, cone.to] {
            pts.push(apex + d.normalize() * 1.2 * extent.max(4.0 * (pinholes[0] - pinholes[1]).norm()));
        }
    } else {
        for cam in rig.cameras() {
            for y in [cam.fov.min(), cam.fov.max()] {
                pts.push(cam.pinhole() + cam.ray_direction(y).normalize() * 0.3 * extent);
            }
        }
    }
    let (lo, hi) = bounds(pts.into_iter());
    let mut chart = equal_plane_chart(&left, s, 20, (lo, hi), ("x1 [m]", "x2 [m]"))?;
    // The scene fills the whole frame, not only the data's box.
    let (lo, hi) = style::plane_box(&chart);
    // An unbounded V says so where it leaves the frame.
    if let (Some(cone), Some(apex)) = (vs.recession_cone(), finite.first()) {
        let dir = (cone.from.normalize() + cone.to.normalize()).normalize();
        let span = hi - lo;
        let mut t = 0.0;
        while t < 10.0 * span.norm() {
            let p = apex + dir * t;
            if p[0] < lo[0] || p[0] > hi[0] || p[1] < lo[1] || p[1] > hi[1] {
                break;
            }
            t += 0.01 * span.norm();
        }
        let at = apex + dir * (t - 0.035 * span.norm()).max(0.0);
        chart.draw_series(std::iter::once(
            EmptyElement::at((at[0], at[1]))
                + Text::new(
                    "V continues to infinity",
                    (-s.off(85), 0),
                    s.font(15).color(&RGBColor(40, 40, 40)),
                ),
        ))?;
    }
    let mut keys = vec![Key::new(Glyph::None, "Rig")];
    keys.extend(layers::rig_frame(&mut chart, s, rig, lo, hi)?);
    // The pinhole line (where det Dc = 0).
    let d = (pinholes[1] - pinholes[0]).normalize() * (3.0 * (hi - lo).norm());
    let line_color = if hyp.baseline_misses {
        RGBColor(120, 120, 120)
    } else {
        FAIL
    };
    if let Some((a, b)) = super::geometry::clip_segment(pinholes[0] - d, pinholes[0] + d, lo, hi) {
        chart.draw_series(DashedLineSeries::new(
            [(a[0], a[1]), (b[0], b[1])],
            s.px(8),
            s.px(6),
            s.stroke(line_color, if hyp.baseline_misses { 1 } else { 2 }),
        ))?;
        keys.push(Key::new(
            Glyph::Line(line_color, 2, true),
            "line through the pinholes (the camera map is singular on it)",
        ));
    }
    if !view.safe.is_empty() {
        let mut ring: Vec<(f64, f64)> = view.safe.iter().map(|p| (p[0], p[1])).collect();
        ring.push(ring[0]);
        chart.draw_series(std::iter::once(PathElement::new(ring, s.stroke(BLACK, 2))))?;
        keys.push(Key::new(
            Glyph::Line(BLACK, 2, false),
            "edge of the scenario's safe set (φ = 1), where the flows start",
        ));
    }
    // The corners of V: crossings of a camera-1 and a camera-2 boundary ray
    // (what hypothesis 2 asks for) as dots, other corners as squares.
    let mut other_corner = false;
    for (x, c) in vs.vertices().iter().zip(vs.corners()) {
        if matches!(c, Corner::Far) {
            continue;
        }
        if matches!(c, Corner::RayCrossing { .. }) {
            chart.draw_series(std::iter::once(Circle::new(
                (x[0], x[1]),
                s.px(4),
                BLACK.filled(),
            )))?;
        } else {
            other_corner = true;
            chart.draw_series(std::iter::once(
                EmptyElement::at((x[0], x[1]))
                    + Rectangle::new([(-s.off(6), -s.off(6)), (s.off(6), s.off(6))], s.stroke(FAIL, 2)),
            ))?;
        }
    }
    keys.push(Key::new(
        Glyph::Dot(BLACK),
        "corner of V where two boundary rays cross",
    ));
    if other_corner {
        keys.push(Key::new(Glyph::Square(FAIL), "corner of V of another kind"));
    }
    // Flows.
    let shown = view.paths.iter().filter(|p| !p.is_empty()).count();
    for path in view.paths {
        let pts: Vec<(f64, f64)> = path.iter().map(|p| (p[0], p[1])).collect();
        let Some(&first) = pts.first() else { continue };
        chart.draw_series(std::iter::once(PathElement::new(
            pts,
            s.stroke_rgba(FLOW.mix(0.8), 1),
        )))?;
        chart.draw_series(std::iter::once(Circle::new(first, s.px(2), FLOW.filled())))?;
    }
    if shown > 0 {
        keys.push(Key::new(
            Glyph::Line(FLOW, 1, false),
            if shown == view.flows_run {
                format!("all {shown} gradient-descent flows of the navigation function (start: dot)")
            } else {
                format!(
                    "{shown} of the {} gradient-descent flows of the navigation function (start: dot)",
                    view.flows_run
                )
            },
        ));
    }
    draw_goal(&mut chart, s, view.goal, BLACK)?;
    if view.goal.is_some() {
        keys.push(Key::new(Glyph::Goal(BLACK), "goal"));
    }
    // Which hypothesis fails, in words.
    keys.push(Key::new(Glyph::None, "Conjecture 2.1's hypotheses"));
    let mark = |ok: bool| if ok { "holds" } else { "FAILS" };
    let bounded_text = if hyp.compact {
        "1. V is bounded: holds".to_string()
    } else if vs.recession_cone().is_some() {
        "1. V is bounded: FAILS, it opens to infinity beyond the frame".to_string()
    } else {
        "1. V is bounded with an interior: FAILS".to_string()
    };
    keys.push(Key::new(
        if hyp.compact {
            Glyph::Dot(BLACK)
        } else {
            Glyph::Cross(FAIL)
        },
        bounded_text,
    ));
    let n_cross = vs
        .corners()
        .iter()
        .filter(|c| matches!(c, Corner::RayCrossing { .. }))
        .count();
    keys.push(Key::new(
        if hyp.ray_corner_quadrilateral {
            Glyph::Dot(BLACK)
        } else {
            Glyph::Cross(FAIL)
        },
        format!(
            "2. V has four corners, each two rays crossing: {} ({} corners, {n_cross} ray crossings)",
            mark(hyp.ray_corner_quadrilateral),
            vs.vertices().len()
        ),
    ));
    keys.push(Key::new(
        if hyp.baseline_misses {
            Glyph::Dot(BLACK)
        } else {
            Glyph::Cross(FAIL)
        },
        format!("3. the pinhole line misses V: {}", mark(hyp.baseline_misses)),
    ));
    if let Some(note) = &view.note {
        keys.push(Key::new(Glyph::Note, note.clone()));
    }
    style::present_with_key(&root, &right, s, &keys, 30)
}
