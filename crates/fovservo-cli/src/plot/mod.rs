//! Plots, SVG and PNG, with an embedded font so they render on a machine
//! without system fonts: task space, image space and time series.

pub mod basin;
pub mod geometry;
pub mod stereo;

use std::error::Error;
use std::path::{Path, PathBuf};
use std::sync::Once;

use fovservo::Vec2;
use fovservo_sim::closed_loop::{Outcome, Sample};
use fovservo_sim::{Arm2, Model};
use plotters::coord::Shift;
use plotters::prelude::*;

/// The font family every plot uses (DejaVu Sans, embedded).
const FONT: &str = "sans-serif";

/// Registers the embedded font once, before any drawing.
fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font shipped by the dejavu crate.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// One trajectory to draw.
pub struct Trajectory<'a> {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Samples.
    pub samples: &'a [Sample],
    /// How it ended.
    pub outcome: Outcome,
    /// Goal image (for the error panel).
    pub goal_image: Vec2,
    /// `α` for the energy panel (NF second order).
    pub alpha: Option<f64>,
}

/// Colour for controller `i`: NF blue, classical vermilion, then others
/// (a colour-blind-safe palette).
pub fn color_for(name: &str, index: usize) -> RGBColor {
    if name.starts_with("nf") {
        [RGBColor(0, 114, 178), RGBColor(0, 158, 115)][index % 2]
    } else {
        [RGBColor(213, 94, 0), RGBColor(204, 121, 167)][index % 2]
    }
}

type Res = Result<(), Box<dyn Error>>;

/// A chart over a plane region with equal scales.
type Plane<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The chart over `[lo, hi]` with a caption, axis labels and a light mesh.
fn plane_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    caption_size: u32,
    (lo, hi): (Vec2, Vec2),
    (x_desc, y_desc): (&str, &str),
) -> Result<Plane<'a, DB>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, caption_size))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 15))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    Ok(chart)
}

/// The goal as a ring, with a legend entry.
fn draw_goal<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    goal: Option<Vec2>,
    label: &str,
    color: RGBColor,
) -> Res
where
    DB::ErrorType: 'static,
{
    if let Some(g) = goal {
        chart
            .draw_series(std::iter::once(Circle::new(
                (g[0], g[1]),
                7,
                color.stroke_width(2),
            )))?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 9, y), 5, color.stroke_width(2)));
    }
    Ok(())
}

/// The legend box at `position`.
fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut Plane<'a, DB>, position: SeriesLabelPosition) -> Res
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Draws with both backends: `<stem>.svg` and `<stem>.png` (into a
/// command's staging folder, so no temporary names are needed here).
fn both(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    draw: &dyn Fn(DrawingArea<SVGBackend, Shift>) -> Res,
    draw_png: &dyn Fn(DrawingArea<BitMapBackend, Shift>) -> Res,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    fonts();
    let svg = dir.join(format!("{stem}.svg"));
    let png = dir.join(format!("{stem}.png"));
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw(root)?;
    }
    // The bitmap is drawn in memory and encoded here, so that a failed
    // write is reported as the I/O error it is.
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw_png(root)?;
    }
    let mut bytes = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut bytes),
        &rgb,
        size.0,
        size.1,
        image::ColorType::Rgb8,
    )?;
    std::fs::write(&png, bytes).map_err(|e| format!("{stem}.png: {e}"))?;
    Ok(vec![svg, png])
}

fn bounds(points: impl Iterator<Item = Vec2>) -> (Vec2, Vec2) {
    let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for p in points {
        if p.iter().all(|v| v.is_finite()) {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
    }
    (lo, hi)
}

/// Pads `[lo, hi]` by 8% and widens it to the aspect ratio `w/h` (equal
/// scales on both axes).
fn equal_aspect(lo: Vec2, hi: Vec2, w: f64, h: f64) -> (Vec2, Vec2) {
    let c = (lo + hi) * 0.5;
    let mut half = (hi - lo) * 0.54;
    half = half.sup(&Vec2::new(1e-3, 1e-3));
    let ratio = w / h;
    if half[0] / half[1] < ratio {
        half[0] = half[1] * ratio;
    } else {
        half[1] = half[0] / ratio;
    }
    (c - half, c + half)
}

fn marker<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    p: Vec2,
    outcome: Outcome,
    color: RGBColor,
) -> Res
where
    DB::ErrorType: 'static,
{
    let at = (p[0], p[1]);
    match outcome {
        Outcome::Converged => {
            chart.draw_series(std::iter::once(Circle::new(at, 4, color.filled())))?;
        }
        Outcome::TimeLimit => {
            // Still on its way at t_end: a hollow square.
            chart.draw_series(std::iter::once(
                EmptyElement::at(at)
                    + plotters::element::Rectangle::new([(-5, -5), (5, 5)], color.stroke_width(2)),
            ))?;
        }
        Outcome::LeftFov | Outcome::BehindCamera => {
            chart.draw_series(std::iter::once(Cross::new(at, 7, color.stroke_width(3))))?;
        }
    }
    Ok(())
}

/// Task space: pinholes, FOV wedges, visible set, safe set, NF level sets,
/// goal, trajectories.
pub fn task_space(
    dir: &Path,
    stem: &str,
    model: &Model,
    arm: Option<&Arm2>,
    title: &str,
    trajectories: &[Trajectory],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900u32, 760u32);
    both(
        dir,
        stem,
        size,
        &|r| draw_task(r, model, arm, title, trajectories, size),
        &|r| draw_task(r, model, arm, title, trajectories, size),
    )
}

fn draw_task<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    model: &Model,
    arm: Option<&Arm2>,
    title: &str,
    trajectories: &[Trajectory],
    size: (u32, u32),
) -> Res
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let Some(rig) = model.rig() else { return Ok(()) };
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
                    .map(move |s| {
                        a.base_point()
                            + a.base.rotation()
                                * Vec2::new(a.links[0] * s.q[0].cos(), a.links[0] * s.q[0].sin())
                    })
            }))
            .chain(trajectories.iter().flat_map(|t| t.samples.iter().map(|s| s.x))),
    );
    let (lo, hi) = equal_aspect(lo, hi, f64::from(size.0 - 90), f64::from(size.1 - 110));
    let mut chart = plane_chart(&root, title, 22, (lo, hi), ("x1 [m]", "x2 [m]"))?;
    draw_rig_frame(&mut chart, rig, lo, hi)?;
    // NF level sets in task space.
    let f = |x: Vec2| model.phi_task(x);
    for level in [0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
        let segs = geometry::contour(&f, lo, hi, 160, level);
        chart.draw_series(segs.into_iter().map(|(a, b)| {
            PathElement::new(
                vec![(a[0], a[1]), (b[0], b[1])],
                ShapeStyle::from(RGBColor(150, 150, 150)).stroke_width(1),
            )
        }))?;
    }
    // Safe set boundary.
    if !safe.is_empty() {
        let mut ring: Vec<(f64, f64)> = safe.iter().map(|p| (p[0], p[1])).collect();
        ring.push(ring[0]);
        chart
            .draw_series(LineSeries::new(ring, ShapeStyle::from(BLACK).stroke_width(2)))?
            .label("safe set D (φ = 1)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    }
    if let Some(arm) = arm {
        draw_arm(&mut chart, arm, trajectories, lo, hi)?;
    }
    draw_paths(&mut chart, trajectories, |s| s.x)?;
    draw_goal(&mut chart, model.goal_point(), "goal", BLACK)?;
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    root.present()?;
    Ok(())
}

/// The arm at each start (light grey) and at the end of the first run (dark).
fn draw_arm<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    arm: &Arm2,
    trajectories: &[Trajectory],
    lo: Vec2,
    hi: Vec2,
) -> Res
where
    DB::ErrorType: 'static,
{
    use fovservo::Mechanism;
    let links = |q: Vec2| {
        let r = arm.base.rotation();
        let base = arm.base_point();
        let elbow = base + r * Vec2::new(arm.links[0] * q[0].cos(), arm.links[0] * q[0].sin());
        let tip = arm.feature_point(q);
        vec![(base[0], base[1]), (elbow[0], elbow[1]), (tip[0], tip[1])]
    };
    let light = RGBColor(170, 170, 170);
    let dark = RGBColor(60, 60, 60);
    for t in trajectories {
        if let Some(s0) = t.samples.first() {
            chart.draw_series(LineSeries::new(links(s0.q), light.stroke_width(3)))?;
        }
    }
    if let Some(s1) = trajectories.first().and_then(|t| t.samples.last()) {
        chart
            .draw_series(LineSeries::new(links(s1.q), dark.stroke_width(3)))?
            .label("arm at the starts (light), at the end (dark)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], dark.stroke_width(3)));
    }
    let b = arm.base_point();
    let d = (hi - lo) * 0.012;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(b[0] - d[0], b[1] - d[1]), (b[0] + d[0], b[1] + d[1])],
        BLACK.filled(),
    )))?;
    Ok(())
}

/// The visible set (shaded), both cameras' FOV boundary rays and their
/// pinholes with labels, clipped to the view `[lo, hi]`.
fn draw_rig_frame<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    rig: &fovservo::Rig,
    lo: Vec2,
    hi: Vec2,
) -> Res
where
    DB::ErrorType: 'static,
{
    // Visible set V, lightly shaded.
    let vis = geometry::visible_polygon(rig, lo, hi);
    if !vis.is_empty() {
        chart
            .draw_series(std::iter::once(Polygon::new(
                vis.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(),
                RGBColor(200, 220, 240).mix(0.45).filled(),
            )))?
            .label("visible set V")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], RGBColor(200, 220, 240).filled()));
    }
    // FOV wedges.
    let reach = 3.0 * (hi - lo).norm();
    for (i, cam) in rig.cameras().iter().enumerate() {
        let p = cam.pinhole();
        let color = [RGBColor(80, 80, 80), RGBColor(120, 120, 120)][i];
        for (k, y) in [cam.fov.min(), cam.fov.max()].into_iter().enumerate() {
            let d = cam.ray_direction(y).normalize() * reach;
            let Some((a, b)) = geometry::clip_segment(p, p + d, lo, hi) else {
                continue;
            };
            let s = chart.draw_series(LineSeries::new(
                [(a[0], a[1]), (b[0], b[1])],
                ShapeStyle::from(color.mix(0.8)).stroke_width(1),
            ))?;
            if i == 0 && k == 0 {
                s.label("FOV boundary rays")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
            }
        }
        chart.draw_series(std::iter::once(TriangleMarker::new(
            (p[0], p[1]),
            8,
            BLACK.filled(),
        )))?;
        // Label each pinhole on the side away from the other one.
        let other = rig.camera(1 - i).pinhole();
        let side = if p[0] >= other[0] { 1.0 } else { -1.0 };
        let span = hi - lo;
        let at = (
            p[0] + side * 0.015 * span[0] - if side < 0.0 { 0.09 * span[0] } else { 0.0 },
            p[1] + 0.035 * span[1],
        );
        chart.draw_series(std::iter::once(Text::new(
            format!("camera {}", i + 1),
            at,
            (FONT, 15).into_font().color(&BLACK),
        )))?;
    }
    Ok(())
}

fn draw_paths<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    trajectories: &[Trajectory],
    pick: impl Fn(&Sample) -> Vec2,
) -> Res
where
    DB::ErrorType: 'static,
{
    let mut labelled = std::collections::HashSet::new();
    for t in trajectories {
        let pts: Vec<(f64, f64)> = t
            .samples
            .iter()
            .map(&pick)
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .map(|p| (p[0], p[1]))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let color = t.color;
        let s = chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
        if labelled.insert(t.label.clone()) {
            s.label(t.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        }
        chart.draw_series(std::iter::once(Circle::new(pts[0], 3, color.stroke_width(1))))?;
        let last = *pts.last().expect("non-empty");
        marker(chart, Vec2::new(last.0, last.1), t.outcome, color)?;
    }
    Ok(())
}

/// Image space: J, the safe set with its collar, NF level sets, image paths.
pub fn image_space(
    dir: &Path,
    stem: &str,
    model: &Model,
    title: &str,
    trajectories: &[Trajectory],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (820u32, 760u32);
    both(
        dir,
        stem,
        size,
        &|r| draw_image(r, model, title, trajectories, size),
        &|r| draw_image(r, model, title, trajectories, size),
    )
}

fn draw_image<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    model: &Model,
    title: &str,
    trajectories: &[Trajectory],
    size: (u32, u32),
) -> Res
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (domain, outer) = geometry::image_domain(model);
    let (lo, hi) = bounds(
        domain
            .iter()
            .copied()
            .chain(outer.iter().flatten().copied())
            .chain(trajectories.iter().flat_map(|t| t.samples.iter().map(|s| s.y))),
    );
    let (lo, hi) = equal_aspect(lo, hi, f64::from(size.0 - 90), f64::from(size.1 - 110));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])?;
    chart
        .configure_mesh()
        .x_desc("y1 (camera 1, normalised)")
        .y_desc("y2 (camera 2, normalised)")
        .label_style((FONT, 15))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    if let Some(outer) = &outer {
        let mut ring: Vec<(f64, f64)> = outer.iter().map(|p| (p[0], p[1])).collect();
        ring.push(ring[0]);
        chart
            .draw_series(std::iter::once(Polygon::new(
                ring.clone(),
                RGBColor(250, 225, 200).mix(0.6).filled(),
            )))?
            .label("J = c(V) (collar shaded)")
            .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], RGBColor(250, 225, 200).filled()));
    }
    if !domain.is_empty() {
        let ring: Vec<(f64, f64)> = domain.iter().map(|p| (p[0], p[1])).collect();
        chart.draw_series(std::iter::once(Polygon::new(
            ring.clone(),
            RGBColor(200, 220, 240).mix(0.5).filled(),
        )))?;
        let mut closed = ring.clone();
        closed.push(ring[0]);
        chart
            .draw_series(LineSeries::new(closed, BLACK.stroke_width(2)))?
            .label("safe image set (NF = 1 on its boundary)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2)));
    }
    let f = |y: Vec2| model.phi_image(y);
    for level in [0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
        let segs = geometry::contour(&f, lo, hi, 200, level);
        let s = chart.draw_series(segs.into_iter().map(|(a, b)| {
            PathElement::new(
                vec![(a[0], a[1]), (b[0], b[1])],
                ShapeStyle::from(RGBColor(150, 150, 150)).stroke_width(1),
            )
        }))?;
        if (level - 0.1).abs() < 1e-12 {
            s.label("NF level sets 0.1, 0.3, …, 0.9, 0.99")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RGBColor(150, 150, 150)));
        }
    }
    draw_paths(&mut chart, trajectories, |s| s.y)?;
    draw_goal(&mut chart, model.goal_image(), "goal y*", BLACK)?;
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    root.present()?;
    Ok(())
}

/// One time-series row: what the time plot shows of a sample.
#[derive(Debug, Clone, Copy)]
pub struct TimeRow {
    /// Time \[s\].
    pub t: f64,
    /// ‖y − y*‖.
    pub image_error: f64,
    /// φ (None outside the NF's domain).
    pub phi: Option<f64>,
    /// Smallest normalised FOV margin.
    pub margin: f64,
    /// ‖command‖.
    pub command: f64,
    /// E (NF second order).
    pub energy: Option<f64>,
}

/// One run's time series, planar or stereo.
pub struct TimeSeries {
    /// Legend label.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// α for E/α (NF second order).
    pub alpha: Option<f64>,
    /// The rows.
    pub rows: Vec<TimeRow>,
}

/// Time series of planar trajectories: image error, φ and E/α, FOV margin,
/// command.
pub fn time_series(
    dir: &Path,
    stem: &str,
    title: &str,
    trajectories: &[Trajectory],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let series: Vec<TimeSeries> = trajectories
        .iter()
        .map(|t| TimeSeries {
            label: t.label.clone(),
            color: t.color,
            alpha: t.alpha,
            rows: t
                .samples
                .iter()
                .map(|s| TimeRow {
                    t: s.t,
                    image_error: (s.y - t.goal_image).norm(),
                    phi: s.phi,
                    margin: s.margin,
                    command: s.command.norm(),
                    energy: s.energy,
                })
                .collect(),
        })
        .collect();
    time_series_of(dir, stem, title, &series)
}

/// The time plot of any runs.
pub fn time_series_of(
    dir: &Path,
    stem: &str,
    title: &str,
    series: &[TimeSeries],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900u32, 1000u32);
    both(dir, stem, size, &|r| draw_time(r, title, series), &|r| {
        draw_time(r, title, series)
    })
}

fn draw_time<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    trajectories: &[TimeSeries],
) -> Res
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 22))?;
    let panels = root.split_evenly((4, 1));
    let t_max = trajectories
        .iter()
        .flat_map(|t| t.rows.last().map(|s| s.t))
        .fold(1e-9, f64::max);
    type Series<'a> = (&'a str, fn(&TimeRow) -> Option<f64>, bool);
    let series: [Series; 4] = [
        ("image error ‖y − y*‖", |s| Some(s.image_error), true),
        ("φ (solid), E/α (dashed)", |s| s.phi, false),
        ("smallest FOV margin (normalised)", |s| Some(s.margin), false),
        ("‖command‖ (speed [m/s] or force [N])", |s| Some(s.command), true),
    ];
    for (panel, (name, f, log)) in panels.iter().zip(series.iter()) {
        let values: Vec<f64> = trajectories
            .iter()
            .flat_map(|t| t.rows.iter().filter_map(f))
            .filter(|v| v.is_finite())
            .collect();
        let (mut vmin, mut vmax) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !vmin.is_finite() {
            (vmin, vmax) = (0.0, 1.0);
        }
        let mut builder = ChartBuilder::on(panel);
        builder.margin(10).x_label_area_size(36).y_label_area_size(70);
        if *log {
            let lo = vmin.max(1e-12).max(vmax * 1e-12);
            let hi = vmax.max(lo * 10.0) * 2.0;
            let mut chart = builder.build_cartesian_2d(0.0..t_max, (lo..hi).log_scale())?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(*name)
                .label_style((FONT, 13))
                .draw()?;
            let mut labelled = std::collections::HashSet::new();
            for t in trajectories {
                let color = t.color;
                let pts = t.rows.iter().filter_map(|s| f(s).map(|v| (s.t, v.max(lo))));
                let drawn = chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?;
                if labelled.insert(t.label.clone()) {
                    drawn.label(t.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                    });
                }
            }
            if name.starts_with("image") {
                chart
                    .configure_series_labels()
                    .label_font((FONT, 13))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()?;
            }
        } else {
            let pad = 0.05 * (vmax - vmin).max(1e-9);
            let mut chart = builder.build_cartesian_2d(0.0..t_max, (vmin - pad)..(vmax + pad))?;
            chart
                .configure_mesh()
                .x_desc("t [s]")
                .y_desc(*name)
                .label_style((FONT, 13))
                .draw()?;
            for t in trajectories {
                let pts = t.rows.iter().filter_map(|s| f(s).map(|v| (s.t, v)));
                chart.draw_series(LineSeries::new(pts, t.color.stroke_width(2)))?;
                if name.starts_with('φ') {
                    if let Some(alpha) = t.alpha {
                        let pts: Vec<(f64, f64)> = t
                            .rows
                            .iter()
                            .filter_map(|s| s.energy.map(|e| (s.t, e / alpha)))
                            .collect();
                        chart.draw_series(DashedLineSeries::new(pts, 6, 4, t.color.stroke_width(1)))?;
                    }
                }
            }
            if name.starts_with("smallest") {
                chart.draw_series(LineSeries::new([(0.0, 0.0), (t_max, 0.0)], BLACK.stroke_width(1)))?;
            }
        }
    }
    root.present()?;
    Ok(())
}

/// Outcome against an error size: converged % (solid) and left-the-view %
/// (dashed) for each controller. `points` are (controller, size, converged,
/// left) with fractions in [0, 1].
pub fn robustness(
    dir: &Path,
    stem: &str,
    title: &str,
    x_desc: &str,
    points: &[(String, f64, f64, f64)],
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900u32, 600u32);
    let draw = |root: DrawingArea<SVGBackend, Shift>| draw_robustness(root, title, x_desc, points);
    let draw_png = |root: DrawingArea<BitMapBackend, Shift>| draw_robustness(root, title, x_desc, points);
    both(dir, stem, size, &draw, &draw_png)
}

fn draw_robustness<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    points: &[(String, f64, f64, f64)],
) -> Res
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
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
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d((lo - pad)..(hi + pad), -2.0..102.0)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("% of starts")
        .label_style((FONT, 15))
        .draw()?;
    let mut names: Vec<&str> = Vec::new();
    for p in points {
        if !names.contains(&p.0.as_str()) {
            names.push(&p.0);
        }
    }
    for (k, n) in names.iter().enumerate() {
        let color = color_for(n, k / 2);
        let pts: Vec<&(String, f64, f64, f64)> = points.iter().filter(|p| p.0 == *n).collect();
        chart
            .draw_series(LineSeries::new(
                pts.iter().map(|p| (p.1, 100.0 * p.2)),
                color.stroke_width(2),
            ))?
            .label(format!("{n}: converged"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        chart.draw_series(
            pts.iter()
                .map(|p| Circle::new((p.1, 100.0 * p.2), 4, color.filled())),
        )?;
        chart
            .draw_series(DashedLineSeries::new(
                pts.iter().map(|p| (p.1, 100.0 * p.3)),
                6,
                4,
                color.stroke_width(2),
            ))?
            .label(format!("{n}: left the view"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 6, y)], color.stroke_width(2)));
        chart.draw_series(
            pts.iter()
                .map(|p| Cross::new((p.1, 100.0 * p.3), 4, color.stroke_width(2))),
        )?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)?;
    root.present()?;
    Ok(())
}

/// The rig, its FOV wedges, the visible set and (certified) flow paths.
pub fn rig_check(
    dir: &Path,
    stem: &str,
    rig: &fovservo::Rig,
    paths: &[Vec<Vec2>],
    title: &str,
) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    let size = (900u32, 760u32);
    both(
        dir,
        stem,
        size,
        &|r| draw_rig_check(r, rig, paths, title, size),
        &|r| draw_rig_check(r, rig, paths, title, size),
    )
}

fn draw_rig_check<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    rig: &fovservo::Rig,
    paths: &[Vec<Vec2>],
    title: &str,
    size: (u32, u32),
) -> Res
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let vs = rig.visible_set();
    let pinholes = [rig.camera(0).pinhole(), rig.camera(1).pinhole()];
    let finite: Vec<Vec2> = vs
        .vertices()
        .iter()
        .zip(vs.corners())
        .filter(|(_, c)| !matches!(c, fovservo::rig::Corner::Far))
        .map(|(x, _)| *x)
        .collect();
    let spread = (pinholes[0] - pinholes[1]).norm().max(1.0);
    let mut pts: Vec<Vec2> = finite.iter().copied().chain(pinholes).collect();
    for cam in rig.cameras() {
        for y in [cam.fov.min(), cam.fov.max()] {
            pts.push(cam.pinhole() + cam.ray_direction(y).normalize() * spread);
        }
    }
    let (lo, hi) = bounds(pts.into_iter());
    let (lo, hi) = equal_aspect(lo, hi, f64::from(size.0 - 90), f64::from(size.1 - 110));
    let mut chart = plane_chart(&root, title, 20, (lo, hi), ("x1 [m]", "x2 [m]"))?;
    draw_rig_frame(&mut chart, rig, lo, hi)?;
    // The pinhole line.
    let d = (pinholes[1] - pinholes[0]).normalize() * (3.0 * (hi - lo).norm());
    if let Some((a, b)) = geometry::clip_segment(pinholes[0] - d, pinholes[0] + d, lo, hi) {
        chart
            .draw_series(DashedLineSeries::new(
                [(a[0], a[1]), (b[0], b[1])],
                8,
                6,
                RGBColor(200, 0, 0).stroke_width(1),
            ))?
            .label("line through the pinholes (det Dc = 0)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], RGBColor(200, 0, 0)));
    }
    let blue = RGBColor(0, 114, 178);
    for (k, path) in paths.iter().enumerate() {
        let pts: Vec<(f64, f64)> = path.iter().map(|p| (p[0], p[1])).collect();
        if pts.is_empty() {
            continue;
        }
        let s = chart.draw_series(LineSeries::new(pts.clone(), blue.stroke_width(1)))?;
        if k == 0 {
            s.label("descent flows (image: ẏ = −∇φ̃)")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue));
        }
        chart.draw_series(std::iter::once(Circle::new(pts[0], 2, blue.filled())))?;
    }
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
