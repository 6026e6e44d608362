//! A mission's trash field: the mass floating in each cell of a square raster over its trash
//! regions, taken by intakes that pass over it.

use skimmer_proto::TrashMap;

use crate::plan::geometry::{in_ring, seg_dist2};

/// What one pass of an intake took ([`TrashField::sweep`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Take {
    /// mass taken [kg]
    pub kg: f64,
    /// where along the pass the hopper filled: the point of the pass level with the cell that
    /// filled it (`None`: it did not fill on this pass). The water after it is untouched, so a
    /// remainder flown from here leaves nothing behind.
    pub filled_at: Option<[f64; 2]>,
}

/// The trash of one mission, per cell of a square raster over its trash regions.
///
/// A cell's trash is taken by an intake whose swath — the capsule of half its width around the
/// intake's path — holds the cell's centre; a full hopper takes what fits and leaves the rest in
/// the cell. Masses are `f64` so that the world's conservation identity (initial = remaining +
/// on board + unloaded) holds to rounding, not to `f32`'s 7 digits.
#[derive(Debug, Clone)]
pub struct TrashField {
    /// south-west corner of cell (0, 0) [m]
    pub origin: [f64; 2],
    /// cell side [m]
    pub cell_m: f64,
    /// cells east
    pub nx: usize,
    /// cells north
    pub ny: usize,
    /// remaining mass, row-major from the south-west (index `iy * nx + ix`) [kg]
    pub mass_kg: Vec<f64>,
    /// a cell held trash at the start
    pub had_trash: Vec<bool>,
    /// an intake has passed over the cell's centre
    pub swept: Vec<bool>,
    /// lane passes over the cell's centre (saturating; a pass is one segment of one run)
    pub passes: Vec<u8>,
    /// the last pass's token, so that the states along one pass count once
    last_pass: Vec<u32>,
    /// mass at the start [kg]
    pub initial_kg: f64,
    /// cells with trash at the start
    pub trash_cells: usize,
    /// of those, cells an intake passed over
    pub swept_cells: usize,
    /// the most any cell held at the start [kg]: a pass whose cells cannot hold more than the
    /// hopper's room takes them in any order ([`TrashField::sweep`])
    max_cell_kg: f64,
    /// a pass's cells and their place along it, reused (only a pass that may fill the hopper
    /// sorts them)
    scratch: Vec<(f64, usize)>,
}

impl TrashField {
    /// The field of `map`: cells of `max(1 m, …)` so that at most `max_cells` cover the trash
    /// regions' bounding box; a cell holds its region's density × cell area when its centre is
    /// inside the region and outside its holes.
    pub fn new(map: &TrashMap, max_cells: usize) -> TrashField {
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
            return TrashField {
                origin: [0.0, 0.0],
                cell_m: 1.0,
                nx: 0,
                ny: 0,
                mass_kg: vec![],
                had_trash: vec![],
                swept: vec![],
                passes: vec![],
                last_pass: vec![],
                initial_kg: 0.0,
                trash_cells: 0,
                swept_cells: 0,
                max_cell_kg: 0.0,
                scratch: vec![],
            };
        }
        let (w, h) = ((hi[0] - lo[0]).max(1e-3), (hi[1] - lo[1]).max(1e-3));
        let cell_m = (w * h / max_cells.max(1) as f64).sqrt().max(1.0);
        let nx = ((w / cell_m).ceil() as usize).max(1);
        let ny = ((h / cell_m).ceil() as usize).max(1);
        let mut mass_kg = vec![0.0; nx * ny];
        let mut had_trash = vec![false; nx * ny];
        let mut trash_cells = 0;
        for iy in 0..ny {
            for ix in 0..nx {
                let c = [
                    lo[0] + (ix as f64 + 0.5) * cell_m,
                    lo[1] + (iy as f64 + 0.5) * cell_m,
                ];
                if let Some(r) = regions
                    .iter()
                    .find(|r| in_ring(c, &r.polygon) && !r.holes.iter().any(|h| in_ring(c, h)))
                {
                    mass_kg[iy * nx + ix] = r.density_kg_per_m2 * cell_m * cell_m;
                    had_trash[iy * nx + ix] = true;
                    trash_cells += 1;
                }
            }
        }
        let initial_kg = mass_kg.iter().sum();
        let max_cell_kg = mass_kg.iter().copied().fold(0.0, f64::max);
        TrashField {
            origin: lo,
            cell_m,
            nx,
            ny,
            swept: vec![false; nx * ny],
            passes: vec![0; nx * ny],
            last_pass: vec![u32::MAX; nx * ny],
            mass_kg,
            had_trash,
            initial_kg,
            trash_cells,
            swept_cells: 0,
            max_cell_kg,
            scratch: vec![],
        }
    }

    /// Centre of cell `i` [m].
    pub fn centre(&self, i: usize) -> [f64; 2] {
        let (ix, iy) = (i % self.nx.max(1), i / self.nx.max(1));
        [
            self.origin[0] + (ix as f64 + 0.5) * self.cell_m,
            self.origin[1] + (iy as f64 + 0.5) * self.cell_m,
        ]
    }

    /// Passes an intake of width `width_m` along `a → b`, taking at most `room_kg` from the cells
    /// whose centre lies within half the width of the segment, in the order the intake meets
    /// them (by their place along `a → b`): the cell that fills the hopper keeps its rest, and
    /// the cells after it keep theirs ([`Take::filled_at`]). Taking them in row order instead
    /// left cells behind the point a remainder was flown from: a gap in the state stream (a
    /// mothership restart) is swept as one long pass, and a hopper that filled on it had taken
    /// cells from the whole pass. `pass` names the lane pass it belongs to (for the overlap
    /// figure).
    pub fn sweep(
        &mut self,
        a: [f64; 2],
        b: [f64; 2],
        width_m: f64,
        room_kg: f64,
        pass: u32,
    ) -> Take {
        let mut take = Take::default();
        if self.nx == 0
            || !(a[0].is_finite() && a[1].is_finite() && b[0].is_finite() && b[1].is_finite())
        {
            return take;
        }
        let r = width_m / 2.0;
        let r2 = r * r;
        let (x0, x1) = (a[0].min(b[0]) - r, a[0].max(b[0]) + r);
        let (y0, y1) = (a[1].min(b[1]) - r, a[1].max(b[1]) + r);
        let east = self.origin[0] + self.nx as f64 * self.cell_m;
        let north = self.origin[1] + self.ny as f64 * self.cell_m;
        if x1 < self.origin[0] || y1 < self.origin[1] || x0 > east || y0 > north {
            return take;
        }
        // cells whose centre may be in the capsule: centre in [lo, hi] ⇔ index in
        // [ceil((lo - o)/c - 0.5), floor((hi - o)/c - 0.5)]
        let span = |lo: f64, hi: f64, o: f64, n: usize| {
            let first = ((lo - o) / self.cell_m - 0.5).ceil().max(0.0) as usize;
            let last = ((hi - o) / self.cell_m - 0.5).floor();
            (first, (last.max(-1.0) as isize).min(n as isize - 1))
        };
        let (ix0, ix1) = span(x0, x1, self.origin[0], self.nx);
        let (iy0, iy1) = span(y0, y1, self.origin[1], self.ny);
        let boxed = (ix1 - ix0 as isize + 1).max(0) * (iy1 - iy0 as isize + 1).max(0);
        // the common pass: its cells cannot fill the hopper, so their order does not matter
        // and they are taken as met; one that may fill it collects them to take by their place
        let in_order = room_kg > 0.0 && boxed as f64 * self.max_cell_kg > room_kg;
        let mut cells = if in_order {
            std::mem::take(&mut self.scratch)
        } else {
            Vec::new()
        };
        cells.clear();
        let d = [b[0] - a[0], b[1] - a[1]];
        let l2 = d[0] * d[0] + d[1] * d[1];
        for iy in iy0 as isize..=iy1 {
            for ix in ix0 as isize..=ix1 {
                let i = iy as usize * self.nx + ix as usize;
                let c = self.centre(i);
                if !self.had_trash[i] || seg_dist2(c, a, b) > r2 {
                    continue;
                }
                if !self.swept[i] {
                    self.swept[i] = true;
                    self.swept_cells += 1;
                }
                if self.last_pass[i] != pass {
                    self.last_pass[i] = pass;
                    self.passes[i] = self.passes[i].saturating_add(1);
                }
                if in_order {
                    // its place along a → b, in [0, 1]: the foot of its centre on the pass
                    let along = (c[0] - a[0]) * d[0] + (c[1] - a[1]) * d[1];
                    let t = if l2 > 0.0 { along / l2 } else { 0.0 };
                    cells.push((t.clamp(0.0, 1.0), i));
                } else {
                    take.kg += self.take_from(i, room_kg - take.kg);
                }
            }
        }
        if in_order {
            cells.sort_unstable_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
            for &(t, i) in &cells {
                take.kg += self.take_from(i, room_kg - take.kg);
                // (to rounding: taken + (room − taken) can fall an ulp short of room)
                if take.kg >= room_kg * (1.0 - 1e-12) {
                    take.filled_at = Some([a[0] + t * d[0], a[1] + t * d[1]]);
                    break;
                }
            }
            self.scratch = cells;
        }
        take
    }

    /// Takes up to `room_kg` from cell `i`; returns what it took [kg].
    fn take_from(&mut self, i: usize, room_kg: f64) -> f64 {
        let kg = self.mass_kg[i].min(room_kg);
        if kg > 0.0 {
            self.mass_kg[i] -= kg;
            kg
        } else {
            0.0
        }
    }

    /// Remaining mass [kg], summed over the cells.
    pub fn remaining_kg(&self) -> f64 {
        self.mass_kg.iter().sum()
    }

    /// Of the swept trash cells, the fraction that more than one lane pass swept (0 when none
    /// was swept).
    pub fn overlap_fraction(&self) -> f64 {
        let twice = self.passes.iter().filter(|&&p| p >= 2).count();
        if self.swept_cells == 0 {
            0.0
        } else {
            twice as f64 / self.swept_cells as f64
        }
    }

    /// Fraction of the cells that held trash that an intake has passed over, in [0, 1] (1 for a
    /// map without trash).
    pub fn swept_area_fraction(&self) -> f64 {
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
    fn lanes_one_swath_apart_take_everything_once() {
        let mut f = TrashField::new(&square_map(), 1000);
        assert_eq!((f.nx, f.ny), (10, 10));
        assert!((f.initial_kg - 10.0).abs() < 1e-9);
        let mut taken = 0.0;
        for k in 0..5 {
            let y = 1.0 + 2.0 * k as f64;
            taken += f.sweep([0.0, y], [10.0, y], 2.0, f64::INFINITY, k).kg;
        }
        assert!(f.remaining_kg().abs() < 1e-12, "{}", f.remaining_kg());
        assert!((taken - 10.0).abs() < 1e-9);
        assert_eq!(f.swept_area_fraction(), 1.0);
        assert_eq!(
            f.sweep([0.0, 1.0], [10.0, 1.0], 2.0, f64::INFINITY, 0).kg,
            0.0
        );
    }

    #[test]
    fn a_full_hopper_leaves_the_rest_in_the_cell() {
        let mut f = TrashField::new(&square_map(), 1000);
        // one lane holds 2 rows × 10 cells × 0.1 kg = 2 kg; room for 0.25 kg
        let taken = f.sweep([0.0, 1.0], [10.0, 1.0], 2.0, 0.25, 0).kg;
        assert!((taken - 0.25).abs() < 1e-12);
        assert!((f.remaining_kg() + taken - f.initial_kg).abs() < 1e-12);
        // the same pass with room takes the rest of that lane only
        let rest = f.sweep([0.0, 1.0], [10.0, 1.0], 2.0, f64::INFINITY, 0).kg;
        assert!((rest - 1.75).abs() < 1e-9, "{rest}");
    }

    #[test]
    fn a_full_hopper_takes_the_cells_the_intake_meets_first_and_says_where_it_filled() {
        let mut f = TrashField::new(&square_map(), 1000);
        // westward along y = 1: 2 rows of 0.1 kg cells; room for 7.5 of them, so the cells of
        // x = 9.5, 8.5, 7.5 and part of 6.5 (row order would have taken x = 0.5 … 3.5)
        let take = f.sweep([10.0, 1.0], [0.0, 1.0], 2.0, 0.75, 0);
        assert!((take.kg - 0.75).abs() < 1e-12, "{take:?}");
        let at = take.filled_at.expect("filled");
        assert!(
            (at[0] - 6.5).abs() < 1e-9 && (at[1] - 1.0).abs() < 1e-9,
            "{at:?}"
        );
        for i in 0..f.nx * f.ny {
            let c = f.centre(i);
            if c[1] < 2.0 && c[0] < 6.0 {
                assert_eq!(f.mass_kg[i], 0.1, "cell {c:?} is after the fill");
            }
        }
        // a pass with room to spare fills nothing
        let rest = f.sweep([10.0, 1.0], [0.0, 1.0], 2.0, 10.0, 0);
        assert!(
            (rest.kg - 1.25).abs() < 1e-9 && rest.filled_at.is_none(),
            "{rest:?}"
        );
    }

    #[test]
    fn a_swath_off_the_field_takes_nothing() {
        let mut f = TrashField::new(&square_map(), 1000);
        assert_eq!(
            f.sweep([0.0, 20.0], [10.0, 20.0], 2.0, f64::INFINITY, 0).kg,
            0.0
        );
        assert_eq!(
            f.sweep([-30.0, 5.0], [-20.0, 5.0], 2.0, f64::INFINITY, 0)
                .kg,
            0.0
        );
        assert_eq!(f.swept_cells, 0);
    }
}
