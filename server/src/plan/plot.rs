//! SVG plot of a plan: regions shaded by density (holes blank), every robot's runs in its colour
//! (lanes bold, turns and transits thin), the mothership as a black dot.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use skimmer_proto::{Plan, TrashMap};

/// Why a plot failed (file or backend error).
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// output file
    pub path: String,
    /// backend message
    pub message: String,
}

/// One colour per robot: the project's palette, as in the experiments' plots.
fn robot_colour(i: usize) -> RGBColor {
    let [r, g, b] = skimmer_proto::PALETTE_RGB[i % skimmer_proto::PALETTE_RGB.len()];
    RGBColor(r, g, b)
}

/// The chart the plot draws on.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Writes the SVG plot of `plan` over `map` to `path`.
pub fn plot_svg(map: &TrashMap, plan: &Plan, path: &str) -> Result<(), PlotError> {
    let err = |message: String| PlotError {
        path: path.to_string(),
        message,
    };
    let (x0, x1, y0, y1) = bounds(map);
    // equal scale on both axes: plot area ≈ 900 px wide, height to match (plus margins)
    let width = 1000u32;
    let height = ((900.0 * (y1 - y0) / (x1 - x0)) as u32).clamp(200, 1600) + 110;
    let root = SVGBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let t = &plan.totals;
    let caption = format!(
        "{} runs, {:.0} kg, makespan {:.0} s, covered {:.2} %",
        t.run_count,
        t.planned_trash_kg,
        t.makespan_s,
        100.0 * t.covered_fraction
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("x east [m]")
        .y_desc("y north [m]")
        .light_line_style(WHITE)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    draw_regions(&mut chart, map).map_err(err)?;
    draw_runs(&mut chart, plan).map_err(err)?;
    chart
        .draw_series(std::iter::once(Circle::new(
            (map.mothership[0], map.mothership[1]),
            5,
            BLACK.filled(),
        )))
        .map_err(|e| err(e.to_string()))?
        .label("mothership")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, BLACK.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// The map's extent (regions and mothership) with a 5 % margin: (x0, x1, y0, y1) [m].
fn bounds(map: &TrashMap) -> (f64, f64, f64, f64) {
    let pts = map
        .regions
        .iter()
        .flat_map(|r| r.polygon.iter())
        .chain(std::iter::once(&map.mothership));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in pts {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(1.0);
    (x0 - pad, x1 + pad, y0 - pad, y1 + pad)
}

/// The regions, shaded from light sand (low density) to dark brown (the map's highest), holes
/// blank.
fn draw_regions(chart: &mut Chart<'_, '_>, map: &TrashMap) -> Result<(), String> {
    let dmax = map
        .regions
        .iter()
        .map(|r| r.density_kg_per_m2)
        .fold(0.0, f64::max)
        .max(1e-12);
    let xy = |ring: &[[f64; 2]]| -> Vec<(f64, f64)> { ring.iter().map(|p| (p[0], p[1])).collect() };
    for r in &map.regions {
        let f = (r.density_kg_per_m2 / dmax).clamp(0.0, 1.0);
        let mix = |lo: f64, hi: f64| (lo + f * (hi - lo)) as u8;
        let c = RGBColor(mix(250.0, 150.0), mix(235.0, 90.0), mix(200.0, 40.0));
        chart
            .draw_series(std::iter::once(Polygon::new(xy(&r.polygon), c.filled())))
            .map_err(|e| e.to_string())?;
        for h in &r.holes {
            chart
                .draw_series(std::iter::once(Polygon::new(xy(h), WHITE.filled())))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// Every robot's runs in its colour: the whole path thin, the lanes bold; one legend entry each.
fn draw_runs(chart: &mut Chart<'_, '_>, plan: &Plan) -> Result<(), String> {
    for (i, rp) in plan.robots.iter().enumerate() {
        let colour = robot_colour(i);
        let mut labelled = false;
        for run in &rp.runs {
            let path: Vec<(f64, f64)> = run.waypoints.iter().map(|p| (p[0], p[1])).collect();
            chart
                .draw_series(std::iter::once(PathElement::new(
                    path,
                    colour.mix(0.6).stroke_width(1),
                )))
                .map_err(|e| e.to_string())?;
            let lanes = run.lanes.iter().filter_map(|&k| {
                let (a, b) = (run.waypoints.get(k)?, run.waypoints.get(k + 1)?);
                Some(PathElement::new(
                    vec![(a[0], a[1]), (b[0], b[1])],
                    colour.stroke_width(2),
                ))
            });
            let series = chart.draw_series(lanes).map_err(|e| e.to_string())?;
            if !labelled {
                labelled = true;
                series
                    .label(format!(
                        "{} ({} runs, {:.0} s)",
                        rp.robot_id,
                        rp.runs.len(),
                        rp.time_s
                    ))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
            }
        }
    }
    Ok(())
}
