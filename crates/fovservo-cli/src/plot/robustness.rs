//! Outcome against the size of a calibration error: converged % (solid, dots)
//! and left-the-view % (dashed, ×) for each controller.

use std::error::Error;
use std::path::{Path, PathBuf};

use fovservo::Vec2;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{self, color_for, plane_chart, Glyph, Key, Res, Scale};

const KEY_W: u32 = 250;

/// `points` are (controller, size, converged, left) with fractions in [0, 1].
pub fn robustness(
    dir: &Path,
    stem: &str,
    title: &str,
    x_desc: &str,
    points: &[(String, f64, f64, f64)],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900 + KEY_W, 600u32);
    style::both(dir, stem, size, &|r, s| draw(r, s, title, x_desc, points))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: Scale,
    title: &str,
    x_desc: &str,
    points: &[(String, f64, f64, f64)],
) -> Res
where
    DB::ErrorType: 'static,
{
    let (root, left, right) = style::keyed(&root, s, title, 20, KEY_W)?;
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    // No point (an interrupted study) or a non-finite size: plotters would
    // search for tick marks on an infinite range for ever.
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (-1.0, 1.0)
    };
    let pad = 0.05 * (hi - lo).max(1e-6);
    let mut chart = plane_chart(
        &left,
        s,
        "",
        20,
        (Vec2::new(lo - pad, -3.0), Vec2::new(hi + pad, 103.0)),
        (x_desc, "share of starts [%]"),
    )?;
    let mut names: Vec<&str> = Vec::new();
    for p in points {
        if !names.contains(&p.0.as_str()) {
            names.push(&p.0);
        }
    }
    let mut keys = vec![Key::new(Glyph::None, "Controllers")];
    for (k, n) in names.iter().enumerate() {
        let color = color_for(n, k);
        // Later controllers thinner and with smaller marks, so that two
        // controllers with the same numbers (a filter that never acts)
        // both show.
        let width = style::group_width(k) + 0.4;
        let mark = s.px(5u32.saturating_sub(k as u32).max(2));
        let pts: Vec<&(String, f64, f64, f64)> = points.iter().filter(|p| p.0 == *n).collect();
        chart.draw_series(std::iter::once(PathElement::new(
            pts.iter().map(|p| (p.1, 100.0 * p.2)).collect::<Vec<_>>(),
            s.stroke_f(color, width),
        )))?;
        chart.draw_series(
            pts.iter()
                .map(|p| Circle::new((p.1, 100.0 * p.2), mark, color.filled())),
        )?;
        chart.draw_series(DashedLineSeries::new(
            pts.iter().map(|p| (p.1, 100.0 * p.3)),
            s.px(7),
            s.px(5),
            s.stroke_f(color, width),
        ))?;
        chart.draw_series(
            pts.iter()
                .map(|p| Cross::new((p.1, 100.0 * p.3), mark + s.px(1), s.stroke_f(color, width))),
        )?;
        keys.push(Key::new(
            Glyph::Line(color, width.round().max(1.0) as u32, false),
            (*n).to_string(),
        ));
    }
    let ink = RGBColor(60, 60, 60);
    keys.push(Key::new(Glyph::None, "Lines"));
    keys.push(Key::new(Glyph::Dot(ink), "converged (solid line)"));
    keys.push(Key::new(Glyph::Cross(ink), "left the view (dashed line)"));
    keys.push(Key::new(
        Glyph::Note,
        "The rest of the starts reached the time limit still moving.",
    ));
    style::present_with_key(&root, &right, s, &keys, 30)
}
