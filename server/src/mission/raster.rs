//! The remaining trash of a mission, per cell of a square raster over its trash regions.

use skimmer_proto::TrashMap;

use crate::plan::geometry::{in_ring, seg_dist};

/// Remaining trash per cell of a square raster over the trash regions.
#[derive(Debug, Clone)]
pub struct Raster {
    /// south-west corner of cell (0, 0) [m]
    pub origin: [f64; 2],
    /// cell side [m]
    pub cell_m: f64,
    /// cells east
    pub nx: usize,
    /// cells north
    pub ny: usize,
    /// remaining mass, row-major from the south-west (index `iy * nx + ix`) [kg]
    pub mass_kg: Vec<f32>,
    /// mass at the start [kg]
    pub initial_kg: f64,
    /// cells with trash at the start
    pub trash_cells: usize,
    /// of those, cells swept
    pub swept_cells: usize,
    had_trash: Vec<bool>,
}

impl Raster {
    /// The raster of `map`: cells of `max(1 m, …)` so that at most `max_cells` cover the trash
    /// regions' bounding box; a cell holds its region's density × cell area when its centre is
    /// inside the region and outside its holes.
    pub fn new(map: &TrashMap, max_cells: usize) -> Raster {
        let regions: Vec<_> = map
            .regions
            .iter()
            .filter(|r| r.density_kg_per_m2 > 0.0 && r.polygon.len() >= 3)
            .collect();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for r in &regions {
            for p in &r.polygon {
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        if regions.is_empty() || !(lo[0].is_finite() && hi[0].is_finite()) {
            return Raster {
                origin: [0.0, 0.0],
                cell_m: 1.0,
                nx: 0,
                ny: 0,
                mass_kg: vec![],
                initial_kg: 0.0,
                trash_cells: 0,
                swept_cells: 0,
                had_trash: vec![],
            };
        }
        let (w, h) = ((hi[0] - lo[0]).max(1e-3), (hi[1] - lo[1]).max(1e-3));
        let cell_m = (w * h / max_cells.max(1) as f64).sqrt().max(1.0);
        let nx = ((w / cell_m).ceil() as usize).max(1);
        let ny = ((h / cell_m).ceil() as usize).max(1);
        let mut mass_kg = vec![0f32; nx * ny];
        let mut had_trash = vec![false; nx * ny];
        let mut initial_kg = 0.0;
        let mut trash_cells = 0;
        for iy in 0..ny {
            for ix in 0..nx {
                let c = [
                    lo[0] + (ix as f64 + 0.5) * cell_m,
                    lo[1] + (iy as f64 + 0.5) * cell_m,
                ];
                for r in &regions {
                    if in_ring(c, &r.polygon) && !r.holes.iter().any(|h| in_ring(c, h)) {
                        let m = r.density_kg_per_m2 * cell_m * cell_m;
                        mass_kg[iy * nx + ix] = m as f32;
                        had_trash[iy * nx + ix] = true;
                        initial_kg += m;
                        trash_cells += 1;
                        break;
                    }
                }
            }
        }
        Raster {
            origin: lo,
            cell_m,
            nx,
            ny,
            mass_kg,
            initial_kg,
            trash_cells,
            swept_cells: 0,
            had_trash,
        }
    }

    /// Sweeps the strip of width `width_m` along `a → b`: cells whose centre lies within half the
    /// width of the segment are emptied. Returns the mass removed [kg].
    pub fn sweep(&mut self, a: [f64; 2], b: [f64; 2], width_m: f64) -> f64 {
        if self.nx == 0 || !(a[0].is_finite() && a[1].is_finite() && b[0].is_finite()) {
            return 0.0;
        }
        let r = width_m / 2.0;
        let cell = |v: f64, o: f64, n: usize| -> usize {
            (((v - o) / self.cell_m).floor().max(0.0) as usize).min(n.saturating_sub(1))
        };
        let (x0, x1) = (a[0].min(b[0]) - r, a[0].max(b[0]) + r);
        let (y0, y1) = (a[1].min(b[1]) - r, a[1].max(b[1]) + r);
        let ox = self.origin[0] + self.nx as f64 * self.cell_m;
        let oy = self.origin[1] + self.ny as f64 * self.cell_m;
        if x1 < self.origin[0] || y1 < self.origin[1] || x0 > ox || y0 > oy {
            return 0.0;
        }
        let (ix0, ix1) = (
            cell(x0, self.origin[0], self.nx),
            cell(x1, self.origin[0], self.nx),
        );
        let (iy0, iy1) = (
            cell(y0, self.origin[1], self.ny),
            cell(y1, self.origin[1], self.ny),
        );
        let mut removed = 0.0;
        for iy in iy0..=iy1 {
            for ix in ix0..=ix1 {
                let i = iy * self.nx + ix;
                if self.mass_kg[i] <= 0.0 && !self.had_trash[i] {
                    continue;
                }
                let c = [
                    self.origin[0] + (ix as f64 + 0.5) * self.cell_m,
                    self.origin[1] + (iy as f64 + 0.5) * self.cell_m,
                ];
                if seg_dist(c, a, b) <= r && self.had_trash[i] && self.mass_kg[i] > 0.0 {
                    removed += self.mass_kg[i] as f64;
                    self.mass_kg[i] = 0.0;
                    self.swept_cells += 1;
                }
            }
        }
        removed
    }

    /// Remaining mass [kg].
    pub fn remaining_kg(&self) -> f64 {
        self.mass_kg.iter().map(|&m| m as f64).sum()
    }

    /// Swept fraction of the cells that held trash, in [0, 1] (1 for a map without trash).
    pub fn covered_fraction(&self) -> f64 {
        if self.trash_cells == 0 {
            1.0
        } else {
            self.swept_cells as f64 / self.trash_cells as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skimmer_proto::Region;

    fn square_map() -> TrashMap {
        TrashMap {
            mothership: [-5.0, 0.0],
            regions: vec![Region {
                polygon: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]],
                holes: vec![],
                density_kg_per_m2: 0.1,
            }],
            ..TrashMap::default()
        }
    }

    #[test]
    fn raster_mass_and_sweep() {
        let mut r = Raster::new(&square_map(), 1000);
        assert_eq!((r.nx, r.ny), (10, 10));
        assert!((r.initial_kg - 10.0).abs() < 1e-6);
        // lanes at y = 1, 3, 5, 7, 9 with a 2 m swath cover everything
        for k in 0..5 {
            let y = 1.0 + 2.0 * k as f64;
            r.sweep([0.0, y], [10.0, y], 2.0);
        }
        assert!(r.remaining_kg() < 1e-6, "{}", r.remaining_kg());
        assert!((r.covered_fraction() - 1.0).abs() < 1e-9);
        // sweeping again removes nothing
        assert_eq!(r.sweep([0.0, 1.0], [10.0, 1.0], 2.0), 0.0);
    }
}
