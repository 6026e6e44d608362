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

/// Nearest-first boustrophedon tour over all cells, starting from `start`.
pub fn tour(cells: &[SweepCell], start: P) -> Vec<Piece> {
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

/// Cuts the tour into `n ≥ 1` runs of equal mass.
pub fn split(tour: &[Piece], n: usize) -> Vec<Vec<Piece>> {
    let total: f64 = tour.iter().map(|p| p.mass_kg).sum();
    let n = n.max(1);
    let target = total / n as f64;
    let mut runs: Vec<Vec<Piece>> = vec![Vec::new()];
    let mut acc = 0.0; // mass in the current run [kg]
    for &p in tour {
        let mut rest = p; // part of the lane not yet assigned
        loop {
            let room = target - acc;
            if runs.len() == n || rest.mass_kg <= room * (1.0 + 1e-12) {
                acc += rest.mass_kg;
                if let Some(r) = runs.last_mut() {
                    r.push(rest);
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
                    b: cut,
                    mass_kg: room,
                    ..rest
                });
            }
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
        let runs = split(&tour, 4);
        assert_eq!(runs.len(), 4);
        for r in &runs {
            let m: f64 = r.iter().map(|p| p.mass_kg).sum();
            assert!((m - 10.0).abs() < 1e-9);
        }
        // second lane (3 kg/m) cut every 10/3 m
        assert!((runs[1][0].b[0] - (10.0 - 10.0 / 3.0)).abs() < 1e-9);
    }
}
