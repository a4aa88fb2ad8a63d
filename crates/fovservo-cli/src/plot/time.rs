//! Time series of runs: image error, φ (and E/α for the second-order NF
//! law), the smallest FOV margin and the command, one panel each, with a
//! shared key beside them.

use std::error::Error;
use std::path::{Path, PathBuf};

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::style::{self, linear_labels, log_label, run_shade, Glyph, Key, Res, Scale, LABELS};
use super::Trajectory;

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

impl TimeRow {
    /// What the time plot shows of a sample of a run to `goal_image`
    /// (either rig).
    pub fn of<const N: usize>(
        s: &fovservo_sim::closed_loop::Sample<N>,
        goal_image: fovservo::VecN<N>,
    ) -> Self {
        TimeRow {
            t: s.t,
            image_error: (s.y - goal_image).norm(),
            phi: s.phi,
            margin: s.margin,
            command: s.command.norm(),
            energy: s.energy,
        }
    }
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

const KEY_W: u32 = 270;

/// Time series of planar trajectories (dense where they have it).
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
            rows: t.drawn().iter().map(|s| TimeRow::of(s, t.goal_image)).collect(),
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
    let size = (900 + KEY_W, 1040u32);
    style::both(dir, stem, size, &|r, s| draw(r, s, title, series))
}

/// What a panel plots of a row.
struct PanelDef {
    name: &'static str,
    value: fn(&TimeRow) -> Option<f64>,
    log: bool,
}

/// The runs of each controller in shades of its colour (run 1 darkest).
fn shades(series: &[TimeSeries]) -> Vec<RGBColor> {
    series
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let same: Vec<usize> = (0..series.len())
                .filter(|&j| series[j].label == t.label)
                .collect();
            let k = same.iter().position(|&j| j == i).unwrap_or(0);
            run_shade(t.color, k, same.len())
        })
        .collect()
}

/// Splits a run into the stretches where the panel's value is drawable
/// (finite, and positive on a log axis): a zero command at the end is not
/// a drop to the axis floor.
fn stretches(rows: &[TimeRow], f: impl Fn(&TimeRow) -> Option<f64>, log: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for r in rows {
        match f(r).filter(|v| v.is_finite() && (!log || *v > 0.0)) {
            Some(v) => out.last_mut().expect("one stretch").push((r.t, v)),
            None => {
                if !out.last().expect("one stretch").is_empty() {
                    out.push(Vec::new());
                }
            }
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// A log axis from `lo` to `hi` widened to the powers of ten around it
/// when fewer than two lie inside, so that the axis has at least two
/// labelled ticks (plotters labels the powers of ten only).
fn two_decades(lo: f64, hi: f64) -> (f64, f64) {
    let (a, b) = (lo.log10().ceil(), hi.log10().floor());
    if b - a >= 1.0 {
        (lo, hi)
    } else {
        (
            lo.min(10f64.powf(lo.log10().floor())),
            hi.max(10f64.powf(hi.log10().ceil())),
        )
    }
}

/// Where a run that left the view (its last margin is not positive) ends
/// on a panel: the last drawable point.
fn exit_point(t: &TimeSeries, f: fn(&TimeRow) -> Option<f64>, log: bool) -> Option<(f64, f64)> {
    let last = t.rows.last()?;
    if last.margin > 1e-9 {
        return None;
    }
    stretches(&t.rows, f, log).last()?.last().copied()
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, s: Scale, title: &str, series: &[TimeSeries]) -> Res
where
    DB::ErrorType: 'static,
{
    let (root, left, right) = style::keyed(&root, s, title, 22, KEY_W)?;
    let has_energy = series
        .iter()
        .any(|t| t.alpha.is_some() && t.rows.iter().any(|r| r.energy.is_some()));
    let t_max = series
        .iter()
        .flat_map(|t| t.rows.last().map(|r| r.t))
        .fold(1e-9, f64::max);
    let colors = shades(series);
    let mut groups: Vec<&str> = Vec::new();
    for t in series {
        if !groups.contains(&t.label.as_str()) {
            groups.push(&t.label);
        }
    }
    let widths: Vec<f64> = series
        .iter()
        .map(|t| style::group_width(groups.iter().position(|g| *g == t.label).unwrap_or(0)))
        .collect();
    let panels = [
        PanelDef {
            name: "image error ‖y − y*‖",
            value: |r| Some(r.image_error),
            log: true,
        },
        PanelDef {
            name: if has_energy {
                "φ (solid), E/α (dashed)"
            } else {
                "navigation function φ"
            },
            value: |r| r.phi,
            log: true,
        },
        PanelDef {
            name: "smallest FOV margin",
            value: |r| Some(r.margin),
            log: false,
        },
        PanelDef {
            name: "‖command‖ [m/s or N]",
            value: |r| Some(r.command),
            log: true,
        },
    ];
    let areas = left.split_evenly((panels.len(), 1));
    for (k, (area, p)) in areas.iter().zip(&panels).enumerate() {
        let energy_of = |t: &TimeSeries, r: &TimeRow| match (k == 1, t.alpha, r.energy) {
            (true, Some(a), Some(e)) => Some(e / a),
            _ => None,
        };
        let values: Vec<f64> = series
            .iter()
            .flat_map(|t| {
                t.rows
                    .iter()
                    .flat_map(move |r| [(p.value)(r), energy_of(t, r)])
                    .flatten()
            })
            .filter(|v| v.is_finite() && (!p.log || *v > 0.0))
            .collect();
        let (mut vmin, mut vmax) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !vmin.is_finite() {
            (vmin, vmax) = if p.log { (1e-3, 1.0) } else { (0.0, 1.0) };
        }
        let mut b = ChartBuilder::on(area);
        b.margin(s.px(10))
            .margin_left(s.px(14))
            .x_label_area_size(s.px(if k + 1 == panels.len() { 44 } else { 26 }))
            .y_label_area_size(s.px(78));
        let fx = linear_labels(0.0, t_max, LABELS);
        let x_desc = if k + 1 == panels.len() { "time t [s]" } else { "" };
        if p.log {
            // At most twelve decades, so that a tiny final value does not
            // flatten the rest.
            let lo = vmin.max(vmax * 1e-12);
            let hi = vmax.max(lo * 10.0) * 1.6;
            let lo = lo / 1.6;
            let (lo, hi) = two_decades(lo, hi);
            let mut chart = b.build_cartesian_2d(0.0..t_max, (lo..hi).log_scale())?;
            panel_mesh(&mut chart, s, (x_desc, p.name), &fx, &log_label)?;
            for ((t, &c), &line_w) in series.iter().zip(&colors).zip(&widths) {
                for st in stretches(&t.rows, p.value, true) {
                    chart.draw_series(std::iter::once(PathElement::new(st, s.stroke_f(c, line_w))))?;
                }
                if let Some(end) = exit_point(t, p.value, true) {
                    chart.draw_series(std::iter::once(Cross::new(end, s.px(6), s.stroke(c, 3))))?;
                }
                if k == 1 {
                    for st in stretches(&t.rows, |r| energy_of(t, r), true) {
                        chart.draw_series(DashedLineSeries::new(
                            st,
                            s.px(7),
                            s.px(5),
                            s.stroke_f(c, line_w),
                        ))?;
                    }
                }
            }
        } else {
            let pad = 0.06 * (vmax - vmin).max(1e-9);
            let (ylo, yhi) = ((vmin - pad).min(0.0 - pad), vmax + pad);
            let fy = linear_labels(ylo, yhi, 6);
            let mut chart = b.build_cartesian_2d(0.0..t_max, ylo..yhi)?;
            panel_mesh(&mut chart, s, (x_desc, p.name), &fx, &fy)?;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(0.0, 0.0), (t_max, 0.0)],
                s.stroke(BLACK, 1),
            )))?;
            for ((t, &c), &line_w) in series.iter().zip(&colors).zip(&widths) {
                for st in stretches(&t.rows, p.value, false) {
                    chart.draw_series(std::iter::once(PathElement::new(st, s.stroke_f(c, line_w))))?;
                }
                if let Some(end) = exit_point(t, p.value, false) {
                    chart.draw_series(std::iter::once(Cross::new(end, s.px(6), s.stroke(c, 3))))?;
                }
            }
        }
    }
    // The key: one line per controller, then what the line styles mean.
    let mut keys = vec![Key::new(Glyph::None, "Runs")];
    let row_groups: Vec<Vec<&[TimeRow]>> = groups
        .iter()
        .map(|g| {
            series
                .iter()
                .filter(|t| t.label == *g)
                .map(|t| t.rows.as_slice())
                .collect()
        })
        .collect();
    let repeated = style::repeats(&row_groups, |a, b| {
        style::same_to_plot(a.t, b.t)
            && style::same_to_plot(a.image_error, b.image_error)
            && style::same_to_plot(a.margin, b.margin)
            && style::same_to_plot(a.command, b.command)
    });
    let mut seen: Vec<&str> = Vec::new();
    for t in series {
        if seen.contains(&t.label.as_str()) {
            continue;
        }
        seen.push(&t.label);
        let n = series.iter().filter(|u| u.label == t.label).count();
        let k = groups.iter().position(|g| *g == t.label).unwrap_or(0);
        let order = format!("dark to light = start 0 to {}", n.saturating_sub(1));
        let text = style::runs_key(&t.label, n, &order, repeated[k].map(|j| groups[j]));
        keys.push(Key::new(
            Glyph::Line(t.color, style::group_width(k).round().max(1.0) as u32, false),
            text,
        ));
    }
    if series
        .iter()
        .any(|t| t.rows.last().is_some_and(|r| r.margin <= 1e-9))
    {
        keys.push(Key::new(Glyph::Cross(RGBColor(60, 60, 60)), "end: left the view"));
    }
    keys.push(Key::new(Glyph::None, "Panels"));
    if has_energy {
        keys.push(Key::new(
            Glyph::Line(RGBColor(60, 60, 60), 2, false),
            "φ: navigation function",
        ));
        keys.push(Key::new(
            Glyph::Line(RGBColor(60, 60, 60), 2, true),
            "E/α: the second-order law's energy over α",
        ));
    }
    keys.push(Key::new(
        Glyph::Line(BLACK, 1, false),
        "FOV margin 0: the edge of a camera's view (normalised image units)",
    ));
    keys.push(Key::new(Glyph::Note, "Log scales: error, φ and command."));
    style::present_with_key(&root, &right, s, &keys, 40)
}

/// A panel's mesh, linear or logarithmic in y: the axes described by
/// `desc` (x, y), `LABELS` time labels by `fx`, six value labels by `fy`.
fn panel_mesh<DB, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, Y>>,
    s: Scale,
    desc: (&str, &str),
    fx: &dyn Fn(&f64) -> String,
    fy: &dyn Fn(&f64) -> String,
) -> Res
where
    DB: DrawingBackend,
    DB::ErrorType: 'static,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(desc.0)
        .y_desc(desc.1)
        .x_labels(LABELS)
        .y_labels(6)
        .x_label_formatter(fx)
        .y_label_formatter(fy)
        .label_style(s.font(13))
        .axis_desc_style(s.font(14))
        .bold_line_style(s.stroke_rgba(BLACK.mix(0.08), 1))
        .light_line_style(WHITE.mix(0.0))
        .set_all_tick_mark_size(s.px(4))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The text elements of an SVG.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| t.split_once('>').map(|(_, rest)| rest))
            .filter_map(|rest| rest.split_once("</text>").map(|(t, _)| t.trim().to_string()))
            .collect()
    }

    #[test]
    fn time_plot_has_sub_pixel_coordinates_and_clean_ticks() {
        let dir = tempfile::tempdir().unwrap();
        let rows: Vec<TimeRow> = (0..=400)
            .map(|k| {
                let t = k as f64 * 0.025;
                TimeRow {
                    t,
                    image_error: 0.3 * (-1.3 * t).exp(),
                    phi: Some(0.9 * (-2.0 * t).exp()),
                    margin: 0.2 - 0.25 * (-t).exp(),
                    // The command is zero at the end (a drop to the log floor
                    // would be drawn as a vertical line).
                    command: if k == 400 { 0.0 } else { 2.0 * (-t).exp() },
                    energy: Some(90.0 * (-2.0 * t).exp()),
                }
            })
            .collect();
        let series = [TimeSeries {
            label: "nf-second-order".into(),
            color: RGBColor(0, 158, 115),
            alpha: Some(100.0),
            rows,
        }];
        let files = time_series_of(dir.path(), "time", "test", &series).unwrap();
        assert_eq!(files.len(), 2);
        let svg = std::fs::read_to_string(dir.path().join("time.svg")).unwrap();
        // Shown at the figure's size, drawn on a ten times finer canvas.
        assert!(
            svg.starts_with("<svg width=\"1170\" height=\"1040\" viewBox=\"0 0 11700 10400\""),
            "{}",
            &svg[..120]
        );
        let labels = texts(&svg);
        assert!(
            labels.iter().any(|l| l.starts_with("E/α: the second-order law")),
            "{labels:?}"
        );
        for l in &labels {
            assert!(
                !l.starts_with("-0") || l.parse::<f64>().map_or(true, |v| v != 0.0 && v.abs() >= 1e-12),
                "negative zero tick {l:?}"
            );
            if l.parse::<f64>().is_ok() {
                assert!(l.len() <= 6, "a raw float tick {l:?}");
            }
        }
        // The PNG is the SVG rendered at twice the size, with dark text in the title band.
        let png = std::fs::read(dir.path().join("time.png")).unwrap();
        let img = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap();
        assert_eq!((img.width(), img.height()), (2340, 2080));
        let dark = img.pixels()[..(img.width() * 60) as usize]
            .iter()
            .filter(|p| p.red() < 100 && p.green() < 100 && p.blue() < 100)
            .count();
        assert!(dark > 200, "only {dark} dark pixels in the title band");
    }

    #[test]
    fn a_log_axis_spans_at_least_two_labelled_powers_of_ten() {
        // 0.03 to 0.5 holds only 0.1: widened to 0.01 to 1.
        let (lo, hi) = two_decades(0.03, 0.5);
        assert!((lo - 0.01).abs() < 1e-15 && (hi - 1.0).abs() < 1e-15, "{lo} {hi}");
        // 0.03 to 2 holds 0.1 and 1: kept.
        assert_eq!(two_decades(0.03, 2.0), (0.03, 2.0));
        assert_eq!(two_decades(1e-6, 1.6), (1e-6, 1.6));
    }
}
