//! SVG plots of the experiments, laid out like the paper's figures (plotters, SVG backend).

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Palette for series and robots, in order: the project's one palette
/// ([`skimmer_proto::PALETTE_RGB`], which the planner's plots use too).
pub const COLORS: [RGBColor; 8] = {
    let p = skimmer_proto::PALETTE_RGB;
    let mut c = [RGBColor(0, 0, 0); 8];
    let mut i = 0;
    while i < 8 {
        c[i] = RGBColor(p[i][0], p[i][1], p[i][2]);
        i += 1;
    }
    c
};

/// A plotting failure, with the file it concerns.
#[derive(Debug, thiserror::Error)]
#[error("plot {file}: {message}")]
pub struct PlotError {
    file: String,
    message: String,
}

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Line {
    /// legend text
    pub label: String,
    /// (x, y) points
    pub points: Vec<(f64, f64)>,
    /// dashed (references) or solid (measurements)
    pub dashed: bool,
    /// index into the palette
    pub color: usize,
}

impl Line {
    /// A solid line.
    pub fn solid(label: impl Into<String>, color: usize, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            dashed: false,
            color,
        }
    }

    /// A dashed line.
    pub fn dashed(label: impl Into<String>, color: usize, points: Vec<(f64, f64)>) -> Self {
        Self {
            dashed: true,
            ..Self::solid(label, color, points)
        }
    }
}

/// A chart: lines over shared axes.
#[derive(Debug, Clone, Default)]
pub struct Chart {
    /// title above the chart
    pub title: String,
    /// x-axis label
    pub x_label: String,
    /// y-axis label
    pub y_label: String,
    /// the lines
    pub lines: Vec<Line>,
    /// waypoints drawn as labelled markers (path charts)
    pub waypoints: Vec<[f64; 2]>,
    /// fixed ranges (x0, x1, y0, y1); otherwise fitted to the data
    pub bounds: Option<[f64; 4]>,
    /// keep 1 m = 1 m on both axes (path charts)
    pub equal_aspect: bool,
}

/// How charts are arranged on the page.
#[derive(Debug, Clone, Copy)]
pub enum Layout {
    /// one chart above the other
    Column,
    /// the first chart on the left half, the others stacked on the right
    PathAndSeries,
    /// charts side by side
    Row,
}

/// Writes `charts` into one SVG file.
pub fn write_svg(
    file: &Path,
    size: (u32, u32),
    layout: Layout,
    charts: &[Chart],
) -> Result<(), PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        file: file.display().to_string(),
        message: e.to_string(),
    };
    let root = SVGBackend::new(file, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let areas: Vec<DrawingArea<SVGBackend, Shift>> = match layout {
        Layout::Column => root.split_evenly((charts.len(), 1)),
        Layout::Row => root.split_evenly((1, charts.len())),
        Layout::PathAndSeries => {
            let (left, right) = root.split_horizontally((size.0 as f64 * 0.45) as u32);
            let mut v = vec![left];
            if charts.len() > 1 {
                v.extend(right.split_evenly((charts.len() - 1, 1)));
            }
            v
        }
    };
    for (area, chart) in areas.iter().zip(charts) {
        draw_chart(area, chart).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

fn fitted_bounds(chart: &Chart, area: (u32, u32)) -> [f64; 4] {
    if let Some(b) = chart.bounds {
        return b;
    }
    let pts = chart
        .lines
        .iter()
        .flat_map(|l| l.points.iter().copied())
        .chain(chart.waypoints.iter().map(|w| (w[0], w[1])));
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in pts.filter(|p| p.0.is_finite() && p.1.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return [0.0, 1.0, 0.0, 1.0];
    }
    let pad = |a: f64, b: f64| {
        let d = (b - a).abs().max(1e-3) * 0.05;
        (a - d, b + d)
    };
    let (mut x0, mut x1) = pad(x0, x1);
    let (mut y0, mut y1) = pad(y0, y1);
    if chart.equal_aspect {
        // widen the narrower axis so that a metre is as long on both
        let (w, h) = (f64::from(area.0.max(1)), f64::from(area.1.max(1)));
        let (sx, sy) = ((x1 - x0) / w, (y1 - y0) / h);
        if sx > sy {
            let extra = (sx * h - (y1 - y0)) / 2.0;
            y0 -= extra;
            y1 += extra;
        } else {
            let extra = (sy * w - (x1 - x0)) / 2.0;
            x0 -= extra;
            x1 += extra;
        }
    }
    [x0, x1, y0, y1]
}

fn draw_chart(
    area: &DrawingArea<SVGBackend, Shift>,
    chart: &Chart,
) -> Result<(), Box<dyn std::error::Error>> {
    let dims = area.dim_in_pixel();
    let b = fitted_bounds(
        chart,
        (dims.0.saturating_sub(70), dims.1.saturating_sub(70)),
    );
    let mut ctx = ChartBuilder::on(area)
        .caption(&chart.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(52)
        .build_cartesian_2d(b[0]..b[1], b[2]..b[3])?;
    ctx.configure_mesh()
        .x_desc(chart.x_label.as_str())
        .y_desc(chart.y_label.as_str())
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let inside = |p: &(f64, f64)| p.0 >= b[0] && p.0 <= b[1] && p.1 >= b[2] && p.1 <= b[3];
    for line in &chart.lines {
        let color = COLORS[line.color % COLORS.len()];
        let style = color.stroke_width(if line.dashed { 1 } else { 2 });
        // plotters clamps points outside the ranges onto the frame: clip to the ranges instead
        let mut labelled = line.label.is_empty();
        for run in clip_polyline(&line.points, b) {
            let pts = run.iter().copied();
            let drawn = if line.dashed {
                ctx.draw_series(DashedLineSeries::new(pts, 6, 4, style))?
            } else {
                ctx.draw_series(LineSeries::new(pts, style))?
            };
            if !labelled {
                labelled = true;
                drawn.label(line.label.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                });
            }
        }
    }
    if !chart.waypoints.is_empty() {
        let shown = chart
            .waypoints
            .iter()
            .enumerate()
            .filter(|(_, w)| inside(&(w[0], w[1])));
        ctx.draw_series(shown.map(|(i, w)| {
            EmptyElement::at((w[0], w[1]))
                + Circle::new((0, 0), 4, BLACK.filled())
                + Text::new(format!("W{i}"), (6, -14), ("sans-serif", 12))
        }))?;
    }
    if chart.lines.iter().any(|l| !l.label.is_empty()) {
        ctx.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 12))
            .draw()?;
    }
    Ok(())
}

/// Splits a polyline into the runs that lie inside the rectangle `b` = (x0, x1, y0, y1),
/// cutting each segment at the border (Liang–Barsky).
fn clip_polyline(points: &[(f64, f64)], b: [f64; 4]) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for w in points.windows(2) {
        let (p, q) = (w[0], w[1]);
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (den, num) in [
            (-dx, p.0 - b[0]),
            (dx, b[1] - p.0),
            (-dy, p.1 - b[2]),
            (dy, b[3] - p.1),
        ] {
            if den == 0.0 {
                if num < 0.0 {
                    visible = false;
                }
            } else {
                let t = num / den;
                if den < 0.0 {
                    t0 = t0.max(t);
                } else {
                    t1 = t1.min(t);
                }
            }
        }
        if !visible || t0 > t1 {
            if !current.is_empty() {
                runs.push(std::mem::take(&mut current));
            }
            continue;
        }
        let a = (p.0 + t0 * dx, p.1 + t0 * dy);
        let c = (p.0 + t1 * dx, p.1 + t1 * dy);
        if current.last() != Some(&a) {
            if !current.is_empty() {
                runs.push(std::mem::take(&mut current));
            }
            current.push(a);
        }
        current.push(c);
        if t1 < 1.0 {
            runs.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// Every `k`-th point (k ≥ 1), always keeping the last: plots need no 5 ms resolution.
pub fn decimate<T: Copy>(points: &[T], k: usize) -> Vec<T> {
    let k = k.max(1);
    let mut v: Vec<T> = points.iter().step_by(k).copied().collect();
    if let Some(&last) = points.last()
        && k > 1
        && points.len() % k != 1
    {
        v.push(last);
    }
    v
}
