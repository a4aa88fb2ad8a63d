//! What every plot shares: the embedded font, the supersampled canvas that
//! gives the SVG sub-pixel coordinates, the PNG rendered from the SVG, the
//! palette, tick labels, legends and markers.

use std::error::Error;
use std::path::{Path, PathBuf};
use std::sync::{Once, OnceLock};

use fovservo::Vec2;
use fovservo_sim::closed_loop::Outcome;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The font family every plot uses (DejaVu Sans, embedded).
pub const FONT: &str = "sans-serif";

/// Result of a drawing step.
pub type Res = Result<(), Box<dyn Error>>;

/// A chart over a plane region (two linear axes).
pub type Plane<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Registers the embedded font once, before any drawing (plotters measures
/// text with it while laying out the SVG).
fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font shipped by the dejavu crate.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// How many canvas units make one pixel of the shown figure. Plotters'
/// backends take whole-number coordinates; the SVG is drawn on a canvas
/// this many times larger and shown at its logical size (its `viewBox`
/// keeps the large canvas), so every coordinate carries a tenth of a pixel.
pub const SUPERSAMPLE: u32 = 10;

/// The canvas scale a drawing function works in: every length in pixels
/// (fonts, strokes, margins, markers) goes through it.
#[derive(Debug, Clone, Copy)]
pub struct Scale(pub u32);

impl Scale {
    /// `v` pixels of the shown figure in canvas units.
    pub fn px(self, v: u32) -> u32 {
        v * self.0
    }

    /// `v` pixels as a signed canvas offset.
    pub fn off(self, v: i32) -> i32 {
        v * self.0 as i32
    }

    /// The plot font at `size` pixels.
    pub fn font(self, size: u32) -> FontDesc<'static> {
        (FONT, f64::from(size * self.0)).into_font()
    }

    /// A solid stroke of `width` pixels.
    pub fn stroke(self, color: RGBColor, width: u32) -> ShapeStyle {
        color.stroke_width(self.px(width))
    }

    /// A solid stroke of `width` pixels, fractions allowed.
    pub fn stroke_f(self, color: RGBColor, width: f64) -> ShapeStyle {
        color.stroke_width((width * f64::from(self.0)).round().max(1.0) as u32)
    }

    /// A stroke of a translucent colour.
    pub fn stroke_rgba(self, color: RGBAColor, width: u32) -> ShapeStyle {
        ShapeStyle::from(color).stroke_width(self.px(width))
    }
}

/// What a figure's drawing function is given.
pub type DrawFn<'a> = &'a dyn Fn(DrawingArea<SVGBackend, Shift>, Scale) -> Res;

/// Draws a figure once, as `<stem>.svg` (sub-pixel coordinates) and as
/// `<stem>.png` rendered from that SVG (anti-aliased, the same picture),
/// into a command's staging folder.
pub fn both(dir: &Path, stem: &str, size: (u32, u32), draw: DrawFn) -> Result<Vec<PathBuf>, Box<dyn Error>> {
    fonts();
    let k = SUPERSAMPLE;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (size.0 * k, size.1 * k)).into_drawing_area();
        draw(root, Scale(k))?;
    }
    // Shown at the logical size; the viewBox keeps the canvas's units.
    let big = format!("width=\"{}\" height=\"{}\"", size.0 * k, size.1 * k);
    let small = format!("width=\"{}\" height=\"{}\"", size.0, size.1);
    let svg = svg.replacen(&big, &small, 1);
    let png = render_png(&svg, size).map_err(|e| format!("{stem}.png: {e}"))?;
    let svg_path = dir.join(format!("{stem}.svg"));
    let png_path = dir.join(format!("{stem}.png"));
    std::fs::write(&svg_path, svg.as_bytes()).map_err(|e| format!("{stem}.svg: {e}"))?;
    std::fs::write(&png_path, png).map_err(|e| format!("{stem}.png: {e}"))?;
    Ok(vec![svg_path, png_path])
}

/// How many PNG pixels per figure pixel (a print-friendly resolution).
pub const PNG_SCALE: f32 = 2.0;

/// Renders an SVG of logical size `size` to PNG bytes, with the embedded
/// font as the only font (no system fonts are read).
fn render_png(svg: &str, size: (u32, u32)) -> Result<Vec<u8>, String> {
    static OPTIONS: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    let options = OPTIONS.get_or_init(|| {
        let mut db = resvg::usvg::fontdb::Database::new();
        db.load_font_data(dejavu::sans::regular().to_vec());
        db.load_font_data(dejavu::sans::bold().to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        resvg::usvg::Options {
            font_family: "DejaVu Sans".into(),
            fontdb: std::sync::Arc::new(db),
            ..Default::default()
        }
    });
    let tree = resvg::usvg::Tree::from_str(svg, options)
        .map_err(|e| format!("the drawn SVG does not parse: {e}"))?;
    let (w, h) = (
        (size.0 as f32 * PNG_SCALE).round() as u32,
        (size.1 as f32 * PNG_SCALE).round() as u32,
    );
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h).ok_or("the figure has no area")?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    let sx = w as f32 / tree.size().width();
    let sy = h as f32 / tree.size().height();
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::from_scale(sx, sy),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(|e| format!("PNG encoding: {e}"))
}

// ----- palette -------------------------------------------------------------

/// Okabe–Ito colours (distinguishable with the common colour-vision
/// deficiencies), in the order runs and controllers take them.
pub const OKABE_ITO: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermilion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(64, 64, 64),    // dark grey (Okabe–Ito's black, lightened to read as a trace; darker than the
                             // level sets' and guides' light grey, GUIDE)
];

/// Wine red for MPC: not a grey, so that it is not read as one of the
/// scene's edges and guides.
pub const MPC: RGBColor = RGBColor(136, 34, 85);

/// One colour per controller, the same in every plot: NF laws blue and
/// green, the classical ones vermilion, purple and sky blue, CBF-QP orange
/// and MPC wine red ([`MPC`]). CBF-QP is not sky blue because it shares compare's
/// first-order plots with the first-order NF law, whose lighter runs tend
/// to sky blue. Names that are not a law's take the remaining colours by
/// `index`.
pub fn color_for(name: &str, index: usize) -> RGBColor {
    match name {
        "nf-first-order" | "nf-first" | "nf" => OKABE_ITO[0],
        "nf-second-order" | "nf-second" => OKABE_ITO[2],
        "classical-velocity" | "classical" => OKABE_ITO[1],
        "classical-pd" => OKABE_ITO[3],
        "classical-ct" => OKABE_ITO[5],
        "cbf-qp" => OKABE_ITO[4],
        "mpc" => MPC,
        _ if name.starts_with("nf") => OKABE_ITO[0],
        _ => OKABE_ITO[5 + index % 2],
    }
}

/// The colour of run `i` of `n` runs of one controller: the controller's
/// colour from full strength (run 1) to a lighter tint (the last run), so
/// that runs are told apart and still read as one controller.
pub fn run_shade(base: RGBColor, i: usize, n: usize) -> RGBColor {
    if n <= 1 {
        return base;
    }
    let f = 0.45 * i as f64 / (n - 1) as f64;
    let mix = |c: u8| (f64::from(c) * (1.0 - f) + 255.0 * f * 0.9 + f64::from(c) * f * 0.1).round() as u8;
    RGBColor(mix(base.0), mix(base.1), mix(base.2))
}

/// The line width of the `k`-th controller drawn (in order of first
/// appearance): later ones thinner, so that a controller whose runs
/// coincide with an earlier one's shows as a core line inside it.
pub fn group_width(k: usize) -> f64 {
    [2.6, 1.7, 1.1, 0.7, 0.5].get(k).copied().unwrap_or(0.5)
}

/// For each controller's runs (in the order drawn), the first earlier
/// controller whose runs they repeat: as many runs, each with as many
/// points, and every point `same` as the earlier run's. Such runs are drawn
/// inside the earlier ones, and the key says so, since a reader would
/// otherwise look for lines that are hidden.
pub fn repeats<P>(groups: &[Vec<&[P]>], same: impl Fn(&P, &P) -> bool) -> Vec<Option<usize>> {
    let equal = |a: &Vec<&[P]>, b: &Vec<&[P]>| {
        !a.is_empty()
            && a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| x.len() == y.len() && x.iter().zip(y.iter()).all(|(p, q)| same(p, q)))
    };
    groups
        .iter()
        .enumerate()
        .map(|(k, g)| (0..k).find(|&j| equal(&groups[j], g)))
        .collect()
}

/// Whether two numbers agree to plotting precision (a millionth, relative).
pub fn same_to_plot(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * (1.0 + a.abs().max(b.abs()))
}

/// The key text of a controller's runs: the label, the run count and, when
/// it repeats an earlier controller's runs, which one.
pub fn runs_key(label: &str, n: usize, order: &str, repeats: Option<&str>) -> String {
    let runs = if n > 1 {
        format!("{n} runs, {order}")
    } else {
        String::new()
    };
    match (repeats, runs.is_empty()) {
        (Some(r), true) => format!("{label} (the same run as {r}'s, drawn inside it)"),
        (Some(r), false) => format!("{label} ({runs}; the same runs as {r}'s, drawn inside them)"),
        (None, false) => format!("{label} ({runs})"),
        (None, true) => label.to_string(),
    }
}

/// Light grey of level sets and guides.
pub const GUIDE: RGBColor = RGBColor(160, 160, 160);

// ----- tick labels ---------------------------------------------------------

/// The tick positions plotters draws on `[lo, hi]` with at most `n` labels.
fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let (lo, hi) = (lo.min(hi), hi.max(lo));
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return Vec::new();
    }
    RangedCoordf64::from(lo..hi).key_points(n)
}

/// Decimals that tell ticks `step` apart: 0 for whole steps, 1 for 0.5 or
/// 0.2, 2 for 0.05, and so on.
pub fn decimals_for(step: f64) -> usize {
    if !(step.is_finite() && step > 0.0) {
        return 2;
    }
    let mut d = 0usize;
    while d < 12 {
        let scaled = step * 10f64.powi(d as i32);
        if scaled.round() >= 1.0 && (scaled - scaled.round()).abs() < 1e-6 * scaled {
            return d;
        }
        d += 1;
    }
    d
}

/// `v` with `d` decimals, never "-0".
pub fn fixed(v: f64, d: usize) -> String {
    let s = format!("{v:.d$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// A formatter for a linear axis on `[lo, hi]` with at most `n` labels: the
/// precision follows the tick spacing ("0", "0.5", "1", not "0.0", "-0.0",
/// "10.0").
pub fn linear_labels(lo: f64, hi: f64, n: usize) -> impl Fn(&f64) -> String {
    let t = ticks(lo, hi, n);
    let step = if t.len() >= 2 {
        t[1] - t[0]
    } else {
        (hi - lo).abs()
    };
    let d = decimals_for(step);
    move |v: &f64| fixed(*v, d)
}

/// Superscript digits for powers of ten.
fn superscript(e: i32) -> String {
    let digits = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if e < 0 {
        s.push('⁻');
    }
    for c in e.unsigned_abs().to_string().chars() {
        s.push(digits[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// A label for a logarithmic axis or bar (three significant digits at
/// most, trailing zeros dropped): plain decimals from 0.001 to 9990, powers
/// of ten ("10⁻⁷", "2×10⁻⁷") beyond.
pub fn log_label(v: &f64) -> String {
    let v = *v;
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let mut e = v.log10().floor() as i32;
    let mut m = (v / 10f64.powi(e) * 100.0).round() / 100.0;
    if m >= 10.0 {
        m /= 10.0;
        e += 1;
    }
    // Decimals of the mantissa once trailing zeros are dropped.
    let dm = (0..=2usize)
        .find(|&d| {
            let scaled = m * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6
        })
        .unwrap_or(2);
    if (-3..=3).contains(&e) {
        let d = (dm as i32 - e).max(0) as usize;
        return fixed(m * 10f64.powi(e), d);
    }
    let mt = fixed(m, dm);
    if mt == "1" {
        format!("10{}", superscript(e))
    } else {
        format!("{mt}×10{}", superscript(e))
    }
}

// ----- charts, legends, markers -------------------------------------------

/// How many tick labels an axis gets.
pub const LABELS: usize = 8;

/// The chart over `[lo, hi]` with a caption, axis labels, tick labels of
/// the spacing's precision and no inner grid.
pub fn plane_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    s: Scale,
    title: &str,
    caption_size: u32,
    (lo, hi): (Vec2, Vec2),
    (x_desc, y_desc): (&str, &str),
) -> Result<Plane<'a, DB>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let mut b = ChartBuilder::on(root);
    if !title.is_empty() {
        b.caption(title, s.font(caption_size));
    }
    let mut chart = b
        .margin(s.px(12))
        .x_label_area_size(s.px(46))
        .y_label_area_size(s.px(62))
        .build_cartesian_2d(lo[0]..hi[0], lo[1]..hi[1])?;
    let fx = linear_labels(lo[0], hi[0], LABELS);
    let fy = linear_labels(lo[1], hi[1], LABELS);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(LABELS)
        .y_labels(LABELS)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(s.font(15))
        .axis_desc_style(s.font(16))
        .axis_style(s.stroke(BLACK, 1))
        .bold_line_style(s.stroke_rgba(BLACK.mix(0.08), 1))
        .light_line_style(WHITE.mix(0.0))
        .set_all_tick_mark_size(s.px(5))
        .draw()?;
    Ok(chart)
}

/// The figure's title above the rest, with a margin above it.
pub fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: Scale,
    title: &str,
    size: u32,
) -> Result<DrawingArea<DB, Shift>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let inner = root.margin(s.px(8), 0, 0, 0);
    Ok(inner.titled(title, s.font(size))?)
}

/// A legend glyph.
#[derive(Debug, Clone, Copy)]
pub enum Glyph {
    /// A line of a colour and width; dashed or not.
    Line(RGBColor, u32, bool),
    /// A filled box (a shaded region).
    Fill(RGBAColor),
    /// A filled dot.
    Dot(RGBColor),
    /// A hollow ring (a start).
    Ring(RGBColor),
    /// A hollow square (time ran out).
    Square(RGBColor),
    /// A cross (left the view).
    Cross(RGBColor),
    /// A hollow triangle (the integration failed).
    Triangle(RGBColor),
    /// The goal.
    Goal(RGBColor),
    /// A camera's pinhole.
    Pinhole,
    /// No glyph: a heading.
    None,
    /// No glyph: a note in plain text.
    Note,
}

/// One legend line: a glyph and plain words.
#[derive(Debug, Clone)]
pub struct Key {
    /// What is drawn.
    pub glyph: Glyph,
    /// What it means.
    pub label: String,
}

impl Key {
    /// A key line.
    pub fn new(glyph: Glyph, label: impl Into<String>) -> Self {
        Key {
            glyph,
            label: label.into(),
        }
    }
}

/// Draws one glyph centred at `(x, y)` in backend coordinates of `area`.
pub fn draw_glyph<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: Scale,
    (x, y): (i32, i32),
    g: Glyph,
) -> Res
where
    DB::ErrorType: 'static,
{
    let h = s.off(11);
    match g {
        Glyph::Line(c, w, dashed) => {
            if dashed {
                for k in 0..3 {
                    let a = x - h + k * s.off(8);
                    area.draw(&PathElement::new(vec![(a, y), (a + s.off(5), y)], s.stroke(c, w)))?;
                }
            } else {
                area.draw(&PathElement::new(vec![(x - h, y), (x + h, y)], s.stroke(c, w)))?;
            }
        }
        Glyph::Fill(c) => area.draw(&Rectangle::new(
            [(x - h, y - s.off(6)), (x + h, y + s.off(6))],
            c.filled(),
        ))?,
        Glyph::Dot(c) => area.draw(&Circle::new((x, y), s.px(4), c.filled()))?,
        Glyph::Ring(c) => area.draw(&Circle::new((x, y), s.px(4), s.stroke(c, 2)))?,
        Glyph::Square(c) => area.draw(&Rectangle::new(
            [(x - s.off(5), y - s.off(5)), (x + s.off(5), y + s.off(5))],
            s.stroke(c, 2),
        ))?,
        Glyph::Cross(c) => area.draw(&Cross::new((x, y), s.px(6), s.stroke(c, 3)))?,
        Glyph::Triangle(c) => area.draw(&TriangleMarker::new((x, y), s.px(7), s.stroke(c, 2)))?,
        Glyph::Goal(c) => {
            area.draw(&Circle::new((x, y), s.px(7), s.stroke(c, 2)))?;
            area.draw(&Circle::new((x, y), s.px(2), c.filled()))?;
        }
        Glyph::Pinhole => area.draw(&TriangleMarker::new((x, y), s.px(7), BLACK.filled()))?,
        Glyph::None | Glyph::Note => {}
    }
    Ok(())
}

/// Draws a key (legend) into `area` (a panel beside the chart, so it never
/// covers data), from its top-left corner down; a label that does not fit
/// the panel's width wraps at spaces.
pub fn draw_key<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, s: Scale, keys: &[Key], top: u32) -> Res
where
    DB::ErrorType: 'static,
{
    let (w, _) = area.dim_in_pixel();
    let font = s.font(14);
    let line = s.off(20);
    let text_x = s.off(38);
    let max_w = w as i32 - text_x - s.off(6);
    let mut y = s.off(top as i32);
    for k in keys {
        let lines = wrap(&k.label, &font, max_w);
        let style = match k.glyph {
            Glyph::None => s.font(14).style(FontStyle::Bold).color(&BLACK),
            _ => font.color(&BLACK),
        };
        draw_glyph(area, s, (s.off(18), y + s.off(8)), k.glyph)?;
        for (i, l) in lines.iter().enumerate() {
            area.draw(&Text::new(
                l.clone(),
                (
                    if matches!(k.glyph, Glyph::None) {
                        s.off(6)
                    } else {
                        text_x
                    },
                    y + i as i32 * s.off(17),
                ),
                style.clone(),
            ))?;
        }
        y += line + (lines.len().max(1) as i32 - 1) * s.off(17) + s.off(4);
    }
    Ok(())
}

/// Splits `text` into lines no wider than `max_w` backend units.
fn wrap(text: &str, font: &FontDesc, max_w: i32) -> Vec<String> {
    let width = |t: &str| font.box_size(t).map_or(0, |(w, _)| w as i32);
    let mut out: Vec<String> = Vec::new();
    let mut cur = String::new();
    for word in text.split(' ') {
        let trial = if cur.is_empty() {
            word.to_string()
        } else {
            format!("{cur} {word}")
        };
        if width(&trial) > max_w && !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
            cur = word.to_string();
        } else {
            cur = trial;
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// A figure with a key: fills `root` white, writes `title` at `title_px`
/// above, and splits the rest into the plot area and a key panel `key_w`
/// wide on the right. Returns (the titled area, the plot area, the key
/// panel).
///
/// # Errors
/// The backend's.
#[allow(clippy::type_complexity)]
pub fn keyed<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: Scale,
    title: &str,
    title_px: u32,
    key_w: u32,
) -> Result<
    (
        DrawingArea<DB, Shift>,
        DrawingArea<DB, Shift>,
        DrawingArea<DB, Shift>,
    ),
    Box<dyn Error>,
>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = titled(root, s, title, title_px)?;
    let (left, right) = with_key_panel(&root, s, key_w);
    Ok((root, left, right))
}

/// The end of a figure with a key: draws `keys` into the key panel `right`
/// from `top` (as [`draw_key`]) and presents `root`.
///
/// # Errors
/// The backend's.
pub fn present_with_key<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    right: &DrawingArea<DB, Shift>,
    s: Scale,
    keys: &[Key],
    top: u32,
) -> Res
where
    DB::ErrorType: 'static,
{
    draw_key(right, s, keys, top)?;
    root.present()?;
    Ok(())
}

/// Splits a figure into the chart (left) and a key panel `key_w` pixels
/// wide (right).
pub fn with_key_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    s: Scale,
    key_w: u32,
) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let (w, _) = root.dim_in_pixel();
    root.split_horizontally(w.saturating_sub(s.px(key_w)))
}

/// The key lines of the outcome markers that occur among `outcomes`, with
/// the start marker first.
pub fn marker_keys(outcomes: &[Outcome], numbered: bool) -> Vec<Key> {
    let ink = RGBColor(60, 60, 60);
    let mut keys = vec![Key::new(
        Glyph::Ring(ink),
        if numbered { "start (numbered)" } else { "start" },
    )];
    if outcomes.contains(&Outcome::Converged) {
        keys.push(Key::new(Glyph::Dot(ink), "end: converged"));
    }
    if outcomes.contains(&Outcome::TimeLimit) {
        keys.push(Key::new(
            Glyph::Square(ink),
            "end: still moving at t_end (time limit)",
        ));
    }
    if outcomes
        .iter()
        .any(|o| matches!(o, Outcome::LeftFov | Outcome::BehindCamera))
    {
        keys.push(Key::new(Glyph::Cross(ink), "end: left the view"));
    }
    if outcomes.contains(&Outcome::IntegrationFailed) {
        keys.push(Key::new(
            Glyph::Triangle(ink),
            "end: the integration failed there",
        ));
    }
    keys
}

/// The goal as a ring with a dot.
pub fn draw_goal<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    s: Scale,
    goal: Option<Vec2>,
    color: RGBColor,
) -> Res
where
    DB::ErrorType: 'static,
{
    if let Some(g) = goal {
        chart.draw_series(std::iter::once(
            EmptyElement::at((g[0], g[1]))
                + Circle::new((0, 0), s.px(7), s.stroke(color, 2))
                + Circle::new((0, 0), s.px(2), color.filled()),
        ))?;
    }
    Ok(())
}

/// The end marker of a run: a filled dot where it converged, a hollow
/// square where the time ran out, a "×" where it left the view.
pub fn end_marker<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    s: Scale,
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
            chart.draw_series(std::iter::once(Circle::new(at, s.px(4), color.filled())))?;
        }
        Outcome::TimeLimit => {
            chart.draw_series(std::iter::once(
                EmptyElement::at(at)
                    + Rectangle::new([(-s.off(5), -s.off(5)), (s.off(5), s.off(5))], s.stroke(color, 2)),
            ))?;
        }
        Outcome::LeftFov | Outcome::BehindCamera => {
            chart.draw_series(std::iter::once(Cross::new(at, s.px(7), s.stroke(color, 3))))?;
        }
        Outcome::IntegrationFailed => {
            chart.draw_series(std::iter::once(TriangleMarker::new(
                at,
                s.px(8),
                s.stroke(color, 2),
            )))?;
        }
    }
    Ok(())
}

/// The start marker of start number `n` (numbered from 0, as in the table and files): a hollow ring with the
/// number beside it.
pub fn start_marker<DB: DrawingBackend>(
    chart: &mut Plane<'_, DB>,
    s: Scale,
    p: Vec2,
    n: Option<usize>,
    color: RGBColor,
) -> Res
where
    DB::ErrorType: 'static,
{
    let at = (p[0], p[1]);
    chart.draw_series(std::iter::once(
        EmptyElement::at(at) + Circle::new((0, 0), s.px(4), s.stroke(color, 2)),
    ))?;
    if let Some(n) = n {
        chart.draw_series(std::iter::once(
            EmptyElement::at(at)
                + Text::new(
                    n.to_string(),
                    (s.off(6), -s.off(18)),
                    s.font(13).color(&RGBColor(30, 30, 30)),
                ),
        ))?;
    }
    Ok(())
}

/// The bounding box of the finite points.
pub fn bounds(points: impl Iterator<Item = Vec2>) -> (Vec2, Vec2) {
    let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for p in points {
        if p.iter().all(|v| v.is_finite()) {
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
    }
    if !(lo.iter().chain(hi.iter()).all(|v| v.is_finite())) {
        return (Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.0));
    }
    (lo, hi)
}

/// A [`plane_chart`] without a title on all of `root`, with `[lo, hi]`
/// padded and widened to equal scales on both axes ([`equal_aspect`], less
/// the label areas).
///
/// # Errors
/// As [`plane_chart`].
pub fn equal_plane_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    s: Scale,
    caption_size: u32,
    (lo, hi): (Vec2, Vec2),
    axes: (&str, &str),
) -> Result<Plane<'a, DB>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let (w, h) = root.dim_in_pixel();
    let (lo, hi) = equal_aspect(
        lo,
        hi,
        f64::from(w) - f64::from(s.px(80)),
        f64::from(h) - f64::from(s.px(70)),
    );
    plane_chart(root, s, "", caption_size, (lo, hi), axes)
}

/// The box a plane chart shows (its axis ranges): what the scene must be
/// clipped to, which an equal-scale chart widens beyond the data's bounds.
pub fn plane_box<DB: DrawingBackend>(chart: &Plane<'_, DB>) -> (Vec2, Vec2) {
    let (x, y) = (chart.x_range(), chart.y_range());
    (
        Vec2::new(x.start.min(x.end), y.start.min(y.end)),
        Vec2::new(x.start.max(x.end), y.start.max(y.end)),
    )
}

/// Pads `[lo, hi]` by 8% and widens it to the aspect ratio `w/h` (equal
/// scales on both axes).
pub fn equal_aspect(lo: Vec2, hi: Vec2, w: f64, h: f64) -> (Vec2, Vec2) {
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

/// Every `step`-th sample of a dense trace, keeping the first and last.
pub fn thin<T: Copy>(v: &[T], max: usize) -> Vec<T> {
    if v.len() <= max || max < 2 {
        return v.to_vec();
    }
    let step = v.len().div_ceil(max);
    let mut out: Vec<T> = v.iter().step_by(step).copied().collect();
    if let Some(last) = v.last() {
        out.push(*last);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_that_repeat_an_earlier_controllers_are_named_in_the_key() {
        let a: [&[f64]; 2] = [&[0.0, 1.0, 2.0], &[5.0, 4.0]];
        let b: [&[f64]; 2] = [&[0.0, 1.0, 2.0], &[5.0, 4.0 + 1e-9]];
        let c: [&[f64]; 2] = [&[0.0, 1.0, 2.0], &[5.0, 4.1]];
        let d: [&[f64]; 1] = [&[0.0, 1.0, 2.0]];
        let groups = vec![a.to_vec(), b.to_vec(), c.to_vec(), d.to_vec()];
        let r = repeats(&groups, |x, y| same_to_plot(*x, *y));
        assert_eq!(r, vec![None, Some(0), None, None]);
        assert_eq!(
            runs_key("cbf-qp", 2, "dark to light", Some("classical-velocity")),
            "cbf-qp (2 runs, dark to light; the same runs as classical-velocity's, drawn inside them)"
        );
        assert_eq!(runs_key("mpc", 1, "dark to light", None), "mpc");
    }

    #[test]
    fn tick_precision_follows_spacing() {
        assert_eq!(decimals_for(0.5), 1);
        assert_eq!(decimals_for(10.0), 0);
        assert_eq!(decimals_for(0.05), 2);
        assert_eq!(decimals_for(0.2), 1);
        assert_eq!(decimals_for(2e-7), 7);
        let f = linear_labels(-1.0, 1.0, 8);
        assert_eq!(f(&-0.0), "0.0");
        assert_eq!(f(&-1e-17), "0.0");
        let f = linear_labels(0.0, 100.0, 8);
        assert_eq!(f(&10.0), "10");
        assert_eq!(fixed(-0.0001, 2), "0.00");
    }

    #[test]
    fn log_labels_are_short() {
        assert_eq!(log_label(&1e-7), "10⁻⁷");
        assert_eq!(log_label(&2e-7), "2×10⁻⁷");
        assert_eq!(log_label(&0.001), "0.001");
        assert_eq!(log_label(&0.01), "0.01");
        assert_eq!(log_label(&100.0), "100");
        assert_eq!(log_label(&1.0), "1");
        assert_eq!(log_label(&0.099_999_999_99), "0.1");
        assert_eq!(log_label(&1e5), "10⁵");
        assert_eq!(log_label(&1.23), "1.23");
        assert_eq!(log_label(&0.3), "0.3");
        assert_eq!(log_label(&250.0), "250");
        assert_eq!(log_label(&2.5e-7), "2.5×10⁻⁷");
    }
}
