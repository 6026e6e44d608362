//! From cells to runs: the sweep tour over all cells and its capacity split.
//!
//! Mass model: a cell of area `A` and density `ρ` holds `A·ρ` kg. Its lanes together carry exactly
//! that mass, shared in proportion to lane length: lane mass = length × w × ρ × (A / Σ length × w).
//! The factor corrects the boundary effects (a lane's swath sticks out of a slanted cell edge, lanes
//! of neighbouring cells overlap at the shared edge, the outermost lanes' swaths overhang), so the
//! runs' trash adds up to the map's Σ area × density to floating-point rounding (< 1e-9 relative),
//! and mass follows density, never area.
//!
//! The tour visits cells nearest-first from the mothership, entering each at whichever of its four
//! corners (first or last lane, either end) is closest, and sweeping it in boustrophedon order. The
//! split cuts this tour into `n` runs of equal mass `M / n ≤ capacity`: a lane is cut at the point
//! where the swept mass reaches the target (density is uniform along a lane, so the cut point is
//! linear in the mass). Equal shares mean no run is needlessly small; `n` is chosen by the planner.

use super::geometry::{P, dist};

/// The lanes of one cell with their masses.
#[derive(Debug, Clone)]
pub struct SweepCell {
    /// region index in the map
    pub region: usize,
    /// lanes in band order, `[start, end]` [m]
    pub lanes: Vec<[P; 2]>,
    /// trash per lane [kg]
    pub lane_mass_kg: Vec<f64>,
}

/// One (possibly partial) lane in sweep direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    /// start [m]
    pub a: P,
    /// end [m]
    pub b: P,
    /// trash swept [kg]
    pub mass_kg: f64,
    /// region index
    pub region: usize,
}

fn variant(cell: &SweepCell, v: usize) -> impl Iterator<Item = Piece> + '_ {
    let n = cell.lanes.len();
    (0..n).map(move |q| {
        let i = if v & 1 == 1 { n - 1 - q } else { q };
        let forward = (q % 2 == 0) != (v & 2 == 2);
        let l = cell.lanes[i];
        let (a, b) = if forward { (l[0], l[1]) } else { (l[1], l[0]) };
        Piece {
            a,
            b,
            mass_kg: cell.lane_mass_kg[i],
            region: cell.region,
        }
    })
}

/// The cells' entry corners in a uniform grid of buckets (about two a bucket), for the tour's
/// nearest-corner queries: a query looks at rings of buckets around the query point until no
/// unseen bucket can hold a nearer corner, so a tour of C cells costs about O(C) queries of a few
/// buckets each, not O(C²) distances.
struct Corners {
    origin: P,
    size: f64,
    nx: i64,
    ny: i64,
    buckets: Vec<Vec<(usize, usize, P)>>, // (cell, variant, corner)
}

impl Corners {
    fn new(pts: Vec<(usize, usize, P)>) -> Corners {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for &(_, _, p) in &pts {
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
        let (w, h) = ((hi[0] - lo[0]).max(0.0), (hi[1] - lo[1]).max(0.0));
        let target = (pts.len() / 2).max(1) as f64;
        let mut size = if w > 0.0 && h > 0.0 {
            (w * h / target).sqrt()
        } else {
            w.max(h) / target
        };
        if !(size.is_finite() && size > 0.0) {
            size = 1.0;
        }
        // at most 2048 buckets a side
        size = size.max(w / 2048.0).max(h / 2048.0);
        let nx = ((w / size).floor() as i64 + 1).clamp(1, 2049);
        let ny = ((h / size).floor() as i64 + 1).clamp(1, 2049);
        let mut buckets = vec![Vec::new(); (nx * ny) as usize];
        let mut g = Corners {
            origin: lo,
            size,
            nx,
            ny,
            buckets: Vec::new(),
        };
        for (c, v, p) in pts {
            let (ix, iy) = g.cell_of(p);
            let (ix, iy) = (ix.clamp(0, nx - 1), iy.clamp(0, ny - 1));
            buckets[(iy * nx + ix) as usize].push((c, v, p));
        }
        g.buckets = buckets;
        g
    }

    fn cell_of(&self, p: P) -> (i64, i64) {
        let f = |v: f64, o: f64| {
            let x = ((v - o) / self.size).floor();
            if x.is_finite() {
                x.clamp(-1e15, 1e15) as i64
            } else {
                0
            }
        };
        (f(p[0], self.origin[0]), f(p[1], self.origin[1]))
    }

    /// The nearest corner of a cell not done, ties to the smallest (cell, variant), as the scan of
    /// every corner in that order would find it.
    fn nearest(&mut self, at: P, done: &[bool]) -> Option<(f64, usize, usize)> {
        let (qx, qy) = self.cell_of(at);
        let (nx, ny) = (self.nx, self.ny);
        // rings nearer than the grid hold no bucket; past the farthest bucket there is nothing
        let r0 = [-qx, qx - (nx - 1), -qy, qy - (ny - 1), 0]
            .into_iter()
            .max()
            .unwrap_or(0);
        let r_max = [qx, nx - 1 - qx, qy, ny - 1 - qy]
            .into_iter()
            .map(i64::abs)
            .max()
            .unwrap_or(0)
            .max(r0);
        let mut best: Option<(f64, usize, usize)> = None;
        let visit = |b: &mut Vec<(usize, usize, P)>, best: &mut Option<(f64, usize, usize)>| {
            b.retain(|&(c, _, _)| !done[c]);
            for &(c, v, p) in b.iter() {
                let d = dist(at, p);
                if best.is_none_or(|(bd, bc, bv)| d < bd || (d == bd && (c, v) < (bc, bv))) {
                    *best = Some((d, c, v));
                }
            }
        };
        for r in r0..=r_max {
            // every corner in a ring beyond r is at least r·size away
            if let Some((bd, _, _)) = best
                && bd < (r - 1) as f64 * self.size * (1.0 - 1e-9)
            {
                break;
            }
            let (x0, x1) = ((qx - r).max(0), (qx + r).min(nx - 1));
            let (y0, y1) = ((qy - r).max(0), (qy + r).min(ny - 1));
            for iy in y0..=y1 {
                let edge_row = iy == qy - r || iy == qy + r;
                let mut ix = x0;
                while ix <= x1 {
                    if edge_row || ix == qx - r || ix == qx + r {
                        visit(&mut self.buckets[(iy * nx + ix) as usize], &mut best);
                        ix += 1;
                    } else {
                        // inside the ring: jump to its right side
                        ix = ix.max(qx + r);
                    }
                }
            }
        }
        best
    }
}

/// Nearest-first boustrophedon tour over all cells, starting from `start`.
pub fn tour(cells: &[SweepCell], start: P) -> Vec<Piece> {
    let mut done = vec![false; cells.len()];
    let mut at = start;
    let mut out = Vec::new();
    let mut corners = Corners::new(
        cells
            .iter()
            .enumerate()
            .filter(|(_, cell)| !cell.lanes.is_empty())
            .flat_map(|(c, cell)| {
                (0..4).filter_map(move |v| variant(cell, v).next().map(|first| (c, v, first.a)))
            })
            .collect(),
    );
    for _ in 0..cells.len() {
        let Some((_, c, v)) = corners.nearest(at, &done) else {
            break;
        };
        done[c] = true;
        out.extend(variant(&cells[c], v));
        if let Some(last) = out.last() {
            at = last.b;
        }
    }
    out
}

/// Cuts the tour into `n ≥ 1` runs of equal mass. At a cut inside a lane the two runs overlap by
/// `overlap_m` [m] each way (within the lane): the robot ending there turns `l_min` short of the
/// cut, and the one starting there joins the lane from its transit with a lateral error, so
/// without it the water around a cut would be left. The masses are split at the cut itself.
pub fn split(tour: &[Piece], n: usize, overlap_m: f64) -> Vec<Vec<Piece>> {
    let total: f64 = tour.iter().map(|p| p.mass_kg).sum();
    let n = n.max(1);
    let target = total / n as f64;
    let mut runs: Vec<Vec<Piece>> = vec![Vec::new()];
    let mut acc = 0.0; // mass in the current run [kg]
    // moves `p` by `d` [m] along the lane a → b, within [a, b]
    let along = |p: Piece, from: P, d: f64| -> P {
        let len = ((p.b[0] - p.a[0]).powi(2) + (p.b[1] - p.a[1]).powi(2)).sqrt();
        if len == 0.0 {
            return from;
        }
        let s =
            ((from[0] - p.a[0]) * (p.b[0] - p.a[0]) + (from[1] - p.a[1]) * (p.b[1] - p.a[1])) / len;
        let t = (s + d).clamp(0.0, len) / len;
        [
            p.a[0] + t * (p.b[0] - p.a[0]),
            p.a[1] + t * (p.b[1] - p.a[1]),
        ]
    };
    for &p in tour {
        let mut rest = p; // part of the lane not yet assigned
        // where the part after a cut starts: before the cut, by the overlap
        let mut start: Option<P> = None;
        loop {
            let room = target - acc;
            if runs.len() == n || rest.mass_kg <= room * (1.0 + 1e-12) {
                acc += rest.mass_kg;
                if let Some(r) = runs.last_mut() {
                    r.push(Piece {
                        a: start.take().unwrap_or(rest.a),
                        ..rest
                    });
                }
                break;
            }
            // cut where the run reaches its target
            let f = (room / rest.mass_kg).clamp(0.0, 1.0);
            let cut = [
                rest.a[0] + f * (rest.b[0] - rest.a[0]),
                rest.a[1] + f * (rest.b[1] - rest.a[1]),
            ];
            if f > 0.0
                && let Some(r) = runs.last_mut()
            {
                r.push(Piece {
                    a: start.take().unwrap_or(rest.a),
                    b: along(p, cut, overlap_m),
                    mass_kg: room,
                    ..rest
                });
            }
            start = Some(along(p, cut, -overlap_m));
            runs.push(Vec::new());
            acc = 0.0;
            rest = Piece {
                a: cut,
                mass_kg: rest.mass_kg - room,
                ..rest
            };
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::scenes::Rng;

    /// The tour as it was: every remaining corner compared at every step, O(C²).
    fn tour_all_pairs(cells: &[SweepCell], start: P) -> Vec<Piece> {
        let mut done = vec![false; cells.len()];
        let mut at = start;
        let mut out = Vec::new();
        for _ in 0..cells.len() {
            let mut best: Option<(f64, usize, usize)> = None;
            for (c, cell) in cells.iter().enumerate() {
                if done[c] || cell.lanes.is_empty() {
                    continue;
                }
                for v in 0..4 {
                    if let Some(first) = variant(cell, v).next() {
                        let d = dist(at, first.a);
                        if best.is_none_or(|b| d < b.0) {
                            best = Some((d, c, v));
                        }
                    }
                }
            }
            let Some((_, c, v)) = best else { break };
            done[c] = true;
            out.extend(variant(&cells[c], v));
            if let Some(last) = out.last() {
                at = last.b;
            }
        }
        out
    }

    #[test]
    fn grid_tour_equals_the_all_pairs_tour() {
        for seed in 0..200u64 {
            let mut rng = Rng(seed);
            let n = 1 + (rng.next_u64() % 60) as usize;
            // some scenes on a coarse grid, where equal distances (ties) are common
            let coarse = seed % 3 == 0;
            let pt = |rng: &mut Rng| {
                if coarse {
                    [(rng.next_u64() % 5) as f64, (rng.next_u64() % 5) as f64]
                } else {
                    [rng.range(-100.0, 100.0), rng.range(-100.0, 100.0)]
                }
            };
            let cells: Vec<SweepCell> = (0..n)
                .map(|c| {
                    let k = (rng.next_u64() % 4) as usize; // 0: a cell without lanes
                    let lanes: Vec<[P; 2]> = (0..k).map(|_| [pt(&mut rng), pt(&mut rng)]).collect();
                    SweepCell {
                        region: c % 3,
                        lane_mass_kg: vec![1.0; lanes.len()],
                        lanes,
                    }
                })
                .collect();
            let start = if seed % 2 == 0 {
                [-500.0, 30.0]
            } else {
                pt(&mut rng)
            };
            assert_eq!(
                tour(&cells, start),
                tour_all_pairs(&cells, start),
                "seed {seed}"
            );
        }
    }

    #[test]
    fn split_cuts_inside_lanes_by_mass() {
        let tour = vec![
            Piece {
                a: [0.0, 0.0],
                b: [10.0, 0.0],
                mass_kg: 10.0,
                region: 0,
            },
            Piece {
                a: [10.0, 2.0],
                b: [0.0, 2.0],
                mass_kg: 30.0,
                region: 1,
            },
        ];
        let runs = split(&tour, 4, 0.0);
        assert_eq!(runs.len(), 4);
        for r in &runs {
            let m: f64 = r.iter().map(|p| p.mass_kg).sum();
            assert!((m - 10.0).abs() < 1e-9);
        }
        // second lane (3 kg/m) cut every 10/3 m
        assert!((runs[1][0].b[0] - (10.0 - 10.0 / 3.0)).abs() < 1e-9);
    }
}
