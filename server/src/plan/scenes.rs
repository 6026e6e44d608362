//! Reproducible scenes for tests, examples and benchmarks (own PRNG, no I/O).

use skimmer_proto::{Frame, Region, TrashMap};

/// SplitMix64: a tiny deterministic generator, enough for synthetic maps.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);

impl Rng {
    /// next 64 random bits
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// uniform in `[lo, hi)`
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Star-shaped polygon around `c` [m]: `n` vertices at radii in `[r_min, r_max]` [m].
pub fn star(rng: &mut Rng, c: [f64; 2], n: usize, r_min: f64, r_max: f64) -> Vec<[f64; 2]> {
    let phase = rng.range(0.0, std::f64::consts::TAU);
    (0..n)
        .map(|k| {
            let a = phase + std::f64::consts::TAU * (k as f64 + rng.range(-0.3, 0.3)) / n as f64;
            let r = rng.range(r_min, r_max);
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect()
}

/// The paper's §4.5 scene: mothership at (−40, 0); trash over the rectangle from (−40, 10) to
/// (30, 30), whose zigzag starts near (−40, 30) and ends near (30, 10).
pub fn paper_4_5() -> TrashMap {
    TrashMap {
        frame: Frame::Local,
        mothership: [-40.0, 0.0],
        regions: vec![Region {
            polygon: vec![[-40.0, 10.0], [30.0, 10.0], [30.0, 30.0], [-40.0, 30.0]],
            holes: vec![],
            density_kg_per_m2: 0.05,
        }],
        geo_origin: None,
    }
}

/// A square map of `side_m` × `side_m` [m] with `n_regions` star-shaped regions on a grid (every
/// third with a hole), densities 0.01–0.2 kg/m², mothership at the south-west corner.
pub fn random_map(seed: u64, n_regions: usize, side_m: f64) -> TrashMap {
    let mut rng = Rng(seed);
    let cols = (n_regions as f64).sqrt().ceil().max(1.0) as usize;
    let rows = n_regions.div_ceil(cols);
    let (cw, ch) = (side_m / cols as f64, side_m / rows as f64);
    let regions = (0..n_regions)
        .map(|i| {
            let c = [
                (i % cols) as f64 * cw + 0.5 * cw,
                (i / cols) as f64 * ch + 0.5 * ch,
            ];
            let r_max = 0.48 * cw.min(ch);
            let polygon = star(&mut rng, c, 7 + (i % 6), 0.55 * r_max, r_max);
            let holes = if i % 3 == 2 {
                vec![star(&mut rng, c, 5, 0.12 * r_max, 0.2 * r_max)]
            } else {
                vec![]
            };
            Region {
                polygon,
                holes,
                density_kg_per_m2: rng.range(0.01, 0.2),
            }
        })
        .collect();
    TrashMap {
        frame: Frame::Local,
        mothership: [0.0, 0.0],
        regions,
        geo_origin: None,
    }
}

/// A regular `n`-gon of radius `r` around `c` [m] (a fine circle: convex, one cell).
pub fn circle(c: [f64; 2], r: f64, n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect()
}

/// A smooth non-convex ring of `n` vertices around `c`: radius `r·(1 + 0.2·sin(lobes·θ))` [m]
/// (a coastline-like outline whose cell count does not grow with `n`).
pub fn wavy(c: [f64; 2], r: f64, n: usize, lobes: u32) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let rr = r * (1.0 + 0.2 * (f64::from(lobes) * a).sin());
            [c[0] + rr * a.cos(), c[1] + rr * a.sin()]
        })
        .collect()
}

/// A map of one region with the given outline, 0.05 kg/m², mothership 50 m west of its
/// bounding box.
pub fn one_region(polygon: Vec<[f64; 2]>) -> TrashMap {
    let x0 = polygon.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
    TrashMap {
        frame: Frame::Local,
        mothership: [x0 - 50.0, 0.0],
        regions: vec![Region {
            polygon,
            holes: vec![],
            density_kg_per_m2: 0.05,
        }],
        geo_origin: None,
    }
}
