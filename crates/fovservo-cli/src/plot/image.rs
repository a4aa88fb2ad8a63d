//! Image space: the image of the visible set, the safe image set inside it,
//! NF level sets, goal and the image paths.

use std::error::Error;
use std::path::{Path, PathBuf};

use fovservo::Vec2;
use fovservo_sim::Model;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::layers;
use super::style::{self, bounds, equal_plane_chart, Glyph, Key, Res, Scale};
use super::{geometry, Trajectory};

const KEY_W: u32 = 290;
const COLLAR: RGBColor = RGBColor(250, 225, 200);
/// The safe image set's fill (opaque: the collar is drawn under it).
const SAFE: RGBColor = RGBColor(221, 233, 245);

/// Image space: `<stem>.svg` and `<stem>.png`.
pub fn image_space(
    dir: &Path,
    stem: &str,
    model: &Model,
    title: &str,
    trajectories: &[Trajectory],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900 + KEY_W, 760u32);
    style::both(dir, stem, size, &|r, s| draw(r, s, model, title, trajectories))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: Scale,
    model: &Model,
    title: &str,
    trajectories: &[Trajectory],
) -> Res
where
    DB::ErrorType: 'static,
{
    let (root, left, right) = style::keyed(&root, s, title, 22, KEY_W)?;
    let (domain, outer) = geometry::image_domain(model);
    let (lo, hi) = bounds(
        domain
            .iter()
            .copied()
            .chain(outer.iter().flatten().copied())
            .chain(
                trajectories
                    .iter()
                    .flat_map(|t| t.drawn().iter().map(|smp| smp.y)),
            ),
    );
    let mut chart = equal_plane_chart(
        &left,
        s,
        22,
        (lo, hi),
        (
            "y1: image of camera 1 (normalised)",
            "y2: image of camera 2 (normalised)",
        ),
    )?;
    let mut keys = Vec::new();
    if let Some(outer) = &outer {
        let ring: Vec<(f64, f64)> = outer.iter().map(|p| (p[0], p[1])).collect();
        chart.draw_series(std::iter::once(Polygon::new(ring, COLLAR.mix(0.6).filled())))?;
        keys.push(Key::new(
            Glyph::Fill(COLLAR.mix(0.6)),
            "seen by both cameras, outside the safe set (the collar)",
        ));
    }
    if !domain.is_empty() {
        let ring: Vec<(f64, f64)> = domain.iter().map(|p| (p[0], p[1])).collect();
        chart.draw_series(std::iter::once(Polygon::new(
            ring.clone(),
            layers::VISIBLE.filled(),
        )))?;
        let mut closed = ring.clone();
        closed.push(ring[0]);
        chart.draw_series(std::iter::once(PathElement::new(closed, s.stroke(BLACK, 2))))?;
        keys.push(Key::new(Glyph::Fill(SAFE.to_rgba()), "safe image set"));
        keys.push(Key::new(Glyph::Line(BLACK, 2, false), "its edge, where φ = 1"));
    }
    let f = |y: Vec2| model.phi_image(y);
    layers::level_sets(&mut chart, s, &f, lo, hi, 240, &[0.1, 0.3, 0.5, 0.7, 0.9, 0.99])?;
    keys.push(Key::new(
        Glyph::Line(style::GUIDE, 1, false),
        "navigation function's level sets φ = 0.1, 0.3, 0.5, 0.7, 0.9, 0.99",
    ));
    let all = layers::runs_and_goal(
        &mut chart,
        s,
        trajectories,
        |smp| smp.y,
        (model.goal_image(), "goal image y*"),
        ("Image plane", keys),
    )?;
    style::present_with_key(&root, &right, s, &all, 40)
}
