//! Boustrophedon cell decomposition (Choset & Pignon) of a polygon with holes.
//!
//! In the frame where the region's lanes run along +x, the region is cut into horizontal strips at
//! every vertex height; inside a strip no vertex lies, so the region meets the strip in trapezoids,
//! found by pairing the crossing edges left to right. Trapezoids of consecutive strips are joined
//! into one cell as long as each has exactly one neighbour across the shared line; a split or a merge
//! (the critical points of the sweep: a hole starting or ending, a notch) starts a new cell. Every
//! cell is therefore monotone along the lanes (each lane line meets it in one interval), holds no
//! hole, and the cells tile the region exactly (their areas add up to the region's area).

use super::geometry::{P, from_frame, to_frame};

/// A monotone, hole-free piece of a region.
#[derive(Debug, Clone)]
pub struct Cell {
    /// boundary ring in world coordinates [m], counter-clockwise
    pub ring: Vec<P>,
    /// exact area [m²]
    pub area_m2: f64,
}

#[derive(Debug, Clone, Copy)]
struct Trap {
    y0: f64,
    y1: f64,
    xl0: f64,
    xl1: f64,
    xr0: f64,
    xr1: f64,
}

impl Trap {
    fn area(&self) -> f64 {
        0.5 * (self.y1 - self.y0) * ((self.xr0 - self.xl0) + (self.xr1 - self.xl1))
    }
}

fn x_at(a: P, b: P, y: f64) -> f64 {
    if b[1] == a[1] {
        a[0]
    } else {
        a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
    }
}

/// Decomposes `outer` minus `holes` (validated rings, world frame) into cells monotone along the
/// lane direction `phi` [rad].
pub fn decompose(outer: &[P], holes: &[Vec<P>], phi: f64) -> Vec<Cell> {
    let rings = rings_in_frame(outer, holes, phi);
    let tol = tolerance_m(&rings);
    let (edges, ys) = edges_and_heights(&rings, tol);

    // cells as lists of trapezoids; `prev` = (trapezoid, cell index) of the strip below
    let mut cells: Vec<Vec<Trap>> = Vec::new();
    let mut prev: Vec<(Trap, usize)> = Vec::new();
    let mut active: Vec<(P, P)> = Vec::new();
    let mut next_edge = 0;
    for w in ys.windows(2) {
        let (y0, y1) = (w[0], w[1]);
        let ym = 0.5 * (y0 + y1);
        while next_edge < edges.len() && edges[next_edge].0[1] <= ym {
            active.push(edges[next_edge]);
            next_edge += 1;
        }
        active.retain(|e| e.1[1] > ym);
        let traps = strip_traps(&active, y0, y1, ym);
        prev = join_strip(&prev, &traps, &mut cells, tol);
    }

    cells
        .into_iter()
        .filter_map(|traps| cell_of(&traps, phi, tol))
        .collect()
}

/// Every ring (outer first, then the holes) in the lane frame, where lanes run along +x.
fn rings_in_frame(outer: &[P], holes: &[Vec<P>], phi: f64) -> Vec<Vec<P>> {
    std::iter::once(outer)
        .chain(holes.iter().map(|h| h.as_slice()))
        .map(|r| r.iter().map(|&p| to_frame(p, phi)).collect())
        .collect()
}

/// Length tolerance [m]: 1e-9 of the largest coordinate (at least 1 m), so that it scales with
/// the map.
fn tolerance_m(rings: &[Vec<P>]) -> f64 {
    let scale = rings
        .iter()
        .flatten()
        .fold(1.0_f64, |m, p| m.max(p[0].abs()).max(p[1].abs()));
    1e-9 * scale
}

/// The non-horizontal edges as (bottom, top), sorted by their bottom, and the strip boundaries:
/// every vertex height [m], sorted, heights within `tol` merged.
fn edges_and_heights(rings: &[Vec<P>], tol: f64) -> (Vec<(P, P)>, Vec<f64>) {
    let mut edges: Vec<(P, P)> = Vec::new();
    let mut ys: Vec<f64> = Vec::new();
    for r in rings {
        let n = r.len();
        for i in 0..n {
            let (a, b) = (r[i], r[(i + 1) % n]);
            ys.push(a[1]);
            if (a[1] - b[1]).abs() > 0.0 {
                edges.push(if a[1] < b[1] { (a, b) } else { (b, a) });
            }
        }
    }
    ys.sort_by(f64::total_cmp);
    ys.dedup_by(|a, b| (*a - *b).abs() <= tol);
    edges.sort_by(|a, b| a.0[1].total_cmp(&b.0[1]));
    (edges, ys)
}

/// The trapezoids of the strip `y0..y1`: the `active` edges, which all cross its middle height
/// `ym`, paired left to right (inside, outside alternate along the line).
fn strip_traps(active: &[(P, P)], y0: f64, y1: f64, ym: f64) -> Vec<Trap> {
    let mut xs: Vec<(f64, P, P)> = active
        .iter()
        .map(|&(a, b)| (x_at(a, b, ym), a, b))
        .collect();
    xs.sort_by(|a, b| a.0.total_cmp(&b.0));
    xs.chunks_exact(2)
        .map(|c| Trap {
            y0,
            y1,
            xl0: x_at(c[0].1, c[0].2, y0),
            xl1: x_at(c[0].1, c[0].2, y1),
            xr0: x_at(c[1].1, c[1].2, y0),
            xr1: x_at(c[1].1, c[1].2, y1),
        })
        .collect()
}

/// Whether `t` (strip below) and `u` (strip above) share a stretch of the line between them
/// (only if `t` ends exactly where `u` starts).
fn touching(t: &Trap, u: &Trap, tol: f64) -> bool {
    (t.y1 - u.y0).abs() <= tol && t.xr1.min(u.xr0) - t.xl1.max(u.xl0) > tol
}

/// The run of the other strip's trapezoids (`left(j)`, `right(j)` their ends on the shared line,
/// `len` of them) that may overlap `lo..hi`. The trapezoids of a strip are disjoint and sorted left
/// to right, so the run is found by binary search: O(k log k) a strip instead of all pairs (a margin
/// of 2·tol past the overlap test keeps rounding in the order harmless).
fn neighbours(
    lo: f64,
    hi: f64,
    left: &dyn Fn(usize) -> f64,
    right: &dyn Fn(usize) -> f64,
    len: usize,
    tol: f64,
) -> std::ops::Range<usize> {
    let (mut a, mut b) = (0, len);
    while a < b {
        let m = a + (b - a) / 2;
        if right(m) <= lo - tol {
            a = m + 1;
        } else {
            b = m;
        }
    }
    let mut end = a;
    while end < len && left(end) < hi + tol {
        end += 1;
    }
    a..end
}

/// Adds the strip's `traps` to `cells`: a trapezoid continues the cell of its one neighbour
/// below if that neighbour has only it above; otherwise (a split, a merge, a start) it opens a new
/// cell. Returns the strip's (trapezoid, cell index), the `prev` of the next strip.
fn join_strip(
    prev: &[(Trap, usize)],
    traps: &[Trap],
    cells: &mut Vec<Vec<Trap>>,
    tol: f64,
) -> Vec<(Trap, usize)> {
    let up: Vec<usize> = prev
        .iter()
        .map(|(t, _)| {
            neighbours(
                t.xl1,
                t.xr1,
                &|j| traps[j].xl0,
                &|j| traps[j].xr0,
                traps.len(),
                tol,
            )
            .filter(|&j| touching(t, &traps[j], tol))
            .count()
        })
        .collect();
    let mut now = Vec::with_capacity(traps.len());
    for u in traps.iter().copied() {
        let below: Vec<usize> = neighbours(
            u.xl0,
            u.xr0,
            &|i| prev[i].0.xl1,
            &|i| prev[i].0.xr1,
            prev.len(),
            tol,
        )
        .filter(|&i| touching(&prev[i].0, &u, tol))
        .collect();
        let cell = match below.as_slice() {
            [i] if up[*i] == 1 => prev[*i].1,
            _ => {
                cells.push(Vec::new());
                cells.len() - 1
            }
        };
        cells[cell].push(u);
        now.push((u, cell));
    }
    now
}

/// The cell of a stack of trapezoids, its ring back in the world frame: up the right side, down
/// the left, points within `tol` merged; `None` if degenerate (under 3 points or no area).
fn cell_of(traps: &[Trap], phi: f64, tol: f64) -> Option<Cell> {
    let area_m2: f64 = traps.iter().map(Trap::area).sum();
    let mut ring: Vec<P> = Vec::with_capacity(4 * traps.len());
    for t in traps {
        ring.push([t.xr0, t.y0]);
        ring.push([t.xr1, t.y1]);
    }
    for t in traps.iter().rev() {
        ring.push([t.xl1, t.y1]);
        ring.push([t.xl0, t.y0]);
    }
    ring.dedup_by(|a, b| (a[0] - b[0]).abs() <= tol && (a[1] - b[1]).abs() <= tol);
    while ring.len() > 1 {
        let (f, l) = (ring[0], ring[ring.len() - 1]);
        if (f[0] - l[0]).abs() <= tol && (f[1] - l[1]).abs() <= tol {
            ring.pop();
        } else {
            break;
        }
    }
    (ring.len() >= 3 && area_m2 > 0.0).then(|| Cell {
        ring: ring.into_iter().map(|p| from_frame(p, phi)).collect(),
        area_m2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::geometry::signed_area;

    #[test]
    fn square_with_hole_gives_four_cells() {
        let outer = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let hole = vec![[4.0, 4.0], [6.0, 4.0], [6.0, 6.0], [4.0, 6.0]];
        let cells = decompose(&outer, &[hole], 0.0);
        assert_eq!(cells.len(), 4);
        let a: f64 = cells.iter().map(|c| c.area_m2).sum();
        assert!((a - 96.0).abs() < 1e-9);
        for c in &cells {
            assert!((signed_area(&c.ring) - c.area_m2).abs() < 1e-9);
        }
    }

    #[test]
    fn convex_is_one_cell_in_any_direction() {
        let tri = vec![[0.0, 0.0], [10.0, 1.0], [3.0, 8.0]];
        for k in 0..8 {
            let cells = decompose(&tri, &[], k as f64 * 0.4);
            assert_eq!(cells.len(), 1);
            assert!((cells[0].area_m2 - signed_area(&tri)).abs() < 1e-9);
        }
    }
}
