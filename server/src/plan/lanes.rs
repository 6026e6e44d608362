//! Sweep direction per cell and boustrophedon lanes.
//!
//! A cell gets the lane direction that needs the fewest lanes (hence the fewest turns): lanes
//! parallel to a hull edge of minimum width, among the directions in which the cell is monotone (so
//! that each lane is one straight interval). Lanes are spaced by the swath `w`, centred on the cell
//! so that the first and last lie within `w/2` of its extremes. Lane `k` covers the band
//! `y_k ± w/2`; it spans the x-extent of (cell ∩ band), computed exactly from the cell's vertices in
//! the band and its crossings of the band's edges. Hence every point of the cell is within `w/2` of
//! its lane (coverage 100 % by construction), and every lane point is within `w/2` of the cell
//! (the extent is that of a connected set). A lane that would run over a neighbouring hole is
//! trimmed at the hole; only that trimmed sliver can stay unswept. It is sampled, and a sample
//! counts as unswept only when no lane of the plan (another cell's, say) passes within `w/2` of it
//! ([`unswept_m2`]).

use super::geometry::{
    P, extent_y, from_frame, hull_widths, in_ring, is_monotone, seg_dist2, to_frame,
};

/// Lane direction [rad] for a cell: fewest lanes among monotone directions, then `preferred`
/// (the region's direction), then the smallest width.
///
/// The candidates are ranked first (widths by rotating calipers, [`hull_widths`]) and tested for
/// monotonicity best first, so a convex cell costs one O(n) test, not one per hull edge.
pub fn cell_direction(ring: &[P], preferred: f64, w: f64) -> f64 {
    let (lo, hi) = extent_y(ring, preferred);
    // (lanes, not the preferred, width, direction), in the order of the old search: preferred
    // first, then the hull's directions; a stable sort keeps the first of equals
    let mut cands: Vec<(usize, usize, f64, f64)> =
        vec![(lane_count(hi - lo, w), 0, hi - lo, preferred)];
    for (phi, width) in hull_widths(ring) {
        let pref = usize::from((phi - preferred).abs() > 1e-12);
        // the preferred direction again (a region edge the cell kept), up to rounding: its
        // extent, as the preferred's, so that rounding of the calipers decides no tie
        let width = if pref == 0 {
            let (lo, hi) = extent_y(ring, phi);
            hi - lo
        } else {
            width
        };
        cands.push((lane_count(width, w), pref, width, phi));
    }
    cands.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)).then(a.2.total_cmp(&b.2)));
    cands
        .into_iter()
        .find(|c| is_monotone(ring, c.3))
        .map_or(preferred, |c| c.3)
}

/// Lanes needed for a width [m] at swath `w` [m].
pub fn lane_count(width_m: f64, w: f64) -> usize {
    ((width_m / w - 1e-9).ceil() as usize).max(1)
}

/// The lanes of one cell.
#[derive(Debug, Clone, Default)]
pub struct CellLanes {
    /// lanes in band order, each `[start, end]` in world coordinates [m]
    pub lanes: Vec<[P; 2]>,
    /// samples (world point [m], area [m²]) of the cell farther than `w/2` from its own lanes
    /// (only where hole trimming cut a lane); another cell's lane may still sweep them
    pub unswept: Vec<(P, f64)>,
}

fn crossings(ring: &[P], y: f64, out: &mut Vec<f64>) {
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        if (a[1] > y) != (b[1] > y) {
            out.push(a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]));
        }
    }
}

/// Lanes of a monotone cell along `phi` [rad] at swath `w` [m]; `holes` are the region's holes
/// (world), used to trim lanes.
pub fn cell_lanes(ring: &[P], phi: f64, w: f64, holes: &[&[P]]) -> CellLanes {
    let r: Vec<P> = ring.iter().map(|&p| to_frame(p, phi)).collect();
    let hs: Vec<Vec<P>> = holes
        .iter()
        .map(|h| h.iter().map(|&p| to_frame(p, phi)).collect())
        .collect();
    let (ymin, ymax) = extent_y(&r, 0.0);
    let n = lane_count(ymax - ymin, w);
    let ymid = 0.5 * (ymin + ymax);
    let half = 0.5 * w;
    let mut out = CellLanes::default();
    let mut xs = Vec::new();
    // band k is [b0[k], b1[k]] around lane y[k]; both ends grow with k (exactly: the same
    // expression of a growing k), so the bands that hold a vertex, or whose end an edge crosses,
    // are a run found by binary search: O((m + n) log n) for the cell, not O(m·n)
    let y_of = |k: usize| ymid + (k as f64 - 0.5 * (n as f64 - 1.0)) * w;
    let b0: Vec<f64> = (0..n).map(|k| y_of(k) - half).collect();
    let b1: Vec<f64> = (0..n).map(|k| y_of(k) + half).collect();
    let (lo_k, hi_k) = band_extents(&r, &b0, &b1);
    // with holes: the cell's crossings of each lane line (min and max), by the same search, and
    // the holes' heights, so that a lane looks only at the holes it meets
    let (c0_k, c1_k) = if hs.is_empty() {
        (Vec::new(), Vec::new())
    } else {
        let ys: Vec<f64> = (0..n).map(y_of).collect();
        lane_crossings(&r, &ys)
    };
    let h_span: Vec<(f64, f64)> = hs.iter().map(|h| extent_y(h, 0.0)).collect();
    for k in 0..n {
        let y = y_of(k);
        let (mut lo, mut hi) = (lo_k[k], hi_k[k]);
        if lo > hi || lo.is_nan() {
            continue;
        }
        let (elo, ehi) = (lo, hi);
        if !hs.is_empty() {
            // the cell's own interval on the lane line is hole-free; keep the piece around it
            let (c0, c1) = (c0_k[k], c1_k[k]);
            if c0 <= c1 {
                (lo, hi) = trim_at_holes(&hs, &h_span, y, [c0, c1], [lo, hi], &mut xs);
            }
            trimmed_unswept(&r, y, w, [elo, ehi], [lo, hi], phi, &mut out.unswept);
        }
        out.lanes
            .push([from_frame([lo, y], phi), from_frame([hi, y], phi)]);
    }
    out
}

/// Per band `[b0[k], b1[k]]` [m], the x-extent (min, max) [m] of the cell `r` (lane frame) in it:
/// from the vertices in the band and the edges' crossings of its ends (empty: +∞, −∞).
fn band_extents(r: &[P], b0: &[f64], b1: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = b0.len();
    let m = r.len();
    let mut lo_k = vec![f64::INFINITY; n];
    let mut hi_k = vec![f64::NEG_INFINITY; n];
    for i in 0..m {
        let (a, b) = (r[i], r[(i + 1) % m]);
        // the vertex a in every band that holds it
        let first = b1.partition_point(|&v| v < a[1]);
        let end = b0.partition_point(|&v| v <= a[1]);
        for k in first..end.max(first) {
            lo_k[k] = lo_k[k].min(a[0]);
            hi_k[k] = hi_k[k].max(a[0]);
        }
        // the edge's crossings of the band ends strictly between its end heights
        let (e0, e1) = (a[1].min(b[1]), a[1].max(b[1]));
        for ends in [b0, b1] {
            let first = ends.partition_point(|&v| v <= e0);
            let end = ends.partition_point(|&v| v < e1);
            for k in first..end.max(first) {
                let yl = ends[k];
                if (a[1] - yl) * (b[1] - yl) < 0.0 {
                    let x = a[0] + (yl - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                    lo_k[k] = lo_k[k].min(x);
                    hi_k[k] = hi_k[k].max(x);
                }
            }
        }
    }
    (lo_k, hi_k)
}

/// Per lane line at height `ys[k]` [m], the first and last crossing (min, max) [m] of the cell `r`
/// (lane frame) with it (none: +∞, −∞): the cell's own interval, which no hole enters.
fn lane_crossings(r: &[P], ys: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let m = r.len();
    let mut c0_k = vec![f64::INFINITY; ys.len()];
    let mut c1_k = vec![f64::NEG_INFINITY; c0_k.len()];
    for i in 0..m {
        let (a, b) = (r[i], r[(i + 1) % m]);
        let first = ys.partition_point(|&v| v < a[1].min(b[1]));
        let end = ys.partition_point(|&v| v <= a[1].max(b[1]));
        for k in first..end.max(first) {
            let y = ys[k];
            if (a[1] > y) != (b[1] > y) {
                let x = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                c0_k[k] = c0_k[k].min(x);
                c1_k[k] = c1_k[k].max(x);
            }
        }
    }
    (c0_k, c1_k)
}

/// Trims the lane `[lo, hi]` [m] at height `y` (lane frame) to the piece around the cell's own
/// interval `[c0, c1]`: each hole's inside intervals left of it raise `lo`, right of it lower
/// `hi`. `h_span` are the holes' heights (a hole the lane misses is skipped); `xs` is scratch.
fn trim_at_holes(
    hs: &[Vec<P>],
    h_span: &[(f64, f64)],
    y: f64,
    [c0, c1]: [f64; 2],
    [mut lo, mut hi]: [f64; 2],
    xs: &mut Vec<f64>,
) -> (f64, f64) {
    for (h, &(h0, h1)) in hs.iter().zip(h_span) {
        if y < h0 || y > h1 {
            continue; // no crossing
        }
        xs.clear();
        crossings(h, y, xs);
        xs.sort_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            if pair[1] <= c0 + 1e-9 {
                lo = lo.max(pair[1]);
            } else if pair[0] >= c1 - 1e-9 {
                hi = hi.min(pair[0]);
            }
        }
    }
    (lo, hi)
}

/// Samples of the cell's band around lane `y` within the trimmed-off x ranges that are farther
/// than `w/2` from the trimmed lane, on a grid of about `w/10` [m], pushed to `out` as (world
/// point [m], area [m²]).
fn trimmed_unswept(
    r: &[P],
    y: f64,
    w: f64,
    extent: [f64; 2],
    lane: [f64; 2],
    phi: f64,
    out: &mut Vec<(P, f64)>,
) {
    const NY: usize = 10;
    let sy = w / NY as f64;
    for (a, b) in [(extent[0], lane[0]), (lane[1], extent[1])] {
        if b - a <= 1e-9 {
            continue;
        }
        let nx = ((b - a) / sy).ceil() as usize;
        let sx = (b - a) / nx as f64;
        for i in 0..nx {
            let x = a + (i as f64 + 0.5) * sx;
            let dx = if x < lane[0] {
                lane[0] - x
            } else {
                (x - lane[1]).max(0.0)
            };
            for j in 0..NY {
                let py = y - 0.5 * w + (j as f64 + 0.5) * sy;
                if dx.hypot(py - y) > 0.5 * w && in_ring([x, py], r) {
                    out.push((from_frame([x, py], phi), sx * sy));
                }
            }
        }
    }
}

/// The area [m²] of the `samples` (point [m], area [m²]) farther than `w/2` [m] from every one of
/// `lanes` (world, as swept: with their extensions). Lanes are bucketed on a grid of `2w` cells, so
/// each sample looks at the few lanes near it.
pub fn unswept_m2(samples: &[(P, f64)], lanes: &[[P; 2]], w: f64) -> f64 {
    use std::collections::HashMap;
    if samples.is_empty() {
        return 0.0;
    }
    let cell_m = 2.0 * w;
    let key = |v: f64| (v / cell_m).floor() as i64;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (p, _) in samples {
        (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
    }
    let half = 0.5 * w;
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for (i, l) in lanes.iter().enumerate() {
        // the lane's box grown by w/2, clipped to the samples' box: a long lane far from every
        // sample costs nothing
        let lx0 = l[0][0].min(l[1][0]).max(x0 - half) - half;
        let lx1 = l[0][0].max(l[1][0]).min(x1 + half) + half;
        let ly0 = l[0][1].min(l[1][1]).max(y0 - half) - half;
        let ly1 = l[0][1].max(l[1][1]).min(y1 + half) + half;
        if lx0 > lx1 || ly0 > ly1 {
            continue;
        }
        for gx in key(lx0)..=key(lx1) {
            for gy in key(ly0)..=key(ly1) {
                grid.entry((gx, gy)).or_default().push(i);
            }
        }
    }
    samples
        .iter()
        .filter(|(p, _)| {
            grid.get(&(key(p[0]), key(p[1]))).is_none_or(|ls| {
                ls.iter()
                    .all(|&i| seg_dist2(*p, lanes[i][0], lanes[i][1]) > half * half)
            })
        })
        .map(|(_, a)| a)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_lanes_run_along_the_long_side() {
        let rect = vec![[0.0, 0.0], [70.0, 0.0], [70.0, 20.0], [0.0, 20.0]];
        let phi = cell_direction(&rect, std::f64::consts::FRAC_PI_2, 2.0);
        assert!(phi.abs() < 1e-12, "{phi}");
        let l = cell_lanes(&rect, phi, 2.0, &[]);
        assert_eq!(l.lanes.len(), 10);
        assert!((l.lanes[0][0][1] - 1.0).abs() < 1e-9);
        assert!((l.lanes[0][1][0] - 70.0).abs() < 1e-9);
    }

    #[test]
    fn triangle_lanes_reach_the_band_extent() {
        let tri = vec![[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]];
        let l = cell_lanes(&tri, 0.0, 2.0, &[]);
        assert_eq!(l.lanes.len(), 5);
        // band [0, 2] around y = 1 reaches x = 10 at its bottom edge
        assert!((l.lanes[0][1][0] - 10.0).abs() < 1e-9);
    }
}
