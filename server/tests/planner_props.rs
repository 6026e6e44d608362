//! Property tests of the coverage planner on random polygons (convex, non-convex, with holes).
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use skimmer_proto::{Fleet, Frame, Plan, PlannerParams, Region, RobotSpec, TrashMap};
use skimmer_server::plan::geometry::{
    clean_ring, first_meeting, in_ring, ring_boundary_dist, rings_meet, seg_dist,
    self_intersection, self_intersection_naive,
};
use skimmer_server::plan::scenes::{Rng, star};
use skimmer_server::plan::{plan_map, validate};

#[derive(Debug, Clone, Copy)]
enum Kind {
    Convex,
    NonConvex,
    WithHole,
}

fn region(rng: &mut Rng, kind: Kind, c: [f64; 2], r: f64, density: f64) -> Region {
    let n = 7 + (rng.next_u64() % 6) as usize;
    let (polygon, holes) = match kind {
        Kind::Convex => (star(rng, c, n, r, r), vec![]),
        Kind::NonConvex => (star(rng, c, n, 0.35 * r, r), vec![]),
        Kind::WithHole => {
            let hc = [
                c[0] + rng.range(-0.1, 0.1) * r,
                c[1] + rng.range(-0.1, 0.1) * r,
            ];
            (
                star(rng, c, n, 0.6 * r, r),
                vec![star(rng, hc, 5, 0.1 * r, 0.25 * r)],
            )
        }
    };
    Region {
        polygon,
        holes,
        density_kg_per_m2: density,
    }
}

/// Distance from `p` to the trash area of region `r` (0 inside it, holes excluded) [m].
fn dist_to_area(p: [f64; 2], r: &Region) -> f64 {
    let in_hole = r.holes.iter().any(|h| in_ring(p, h));
    if in_ring(p, &r.polygon) && !in_hole {
        return 0.0;
    }
    r.holes
        .iter()
        .map(|h| ring_boundary_dist(p, h))
        .fold(ring_boundary_dist(p, &r.polygon), f64::min)
}

fn lanes(plan: &Plan) -> Vec<([f64; 2], [f64; 2])> {
    plan.robots
        .iter()
        .flat_map(|r| r.runs.iter())
        .flat_map(|run| {
            run.lanes
                .iter()
                .map(move |&k| (run.waypoints[k], run.waypoints[k + 1]))
        })
        .collect()
}

/// Fraction of 0.5 m raster cells of the trash area within `w/2` of a lane.
fn raster_coverage(map: &TrashMap, lanes: &[([f64; 2], [f64; 2])], w: f64) -> f64 {
    let (mut inside, mut covered) = (0usize, 0usize);
    for r in map.regions.iter().filter(|r| r.density_kg_per_m2 > 0.0) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &r.polygon {
            (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
        }
        let mut y = y0 + 0.25;
        while y < y1 {
            let near: Vec<_> = lanes
                .iter()
                .filter(|(a, b)| a[1].min(b[1]) - w <= y && a[1].max(b[1]) + w >= y)
                .collect();
            let mut x = x0 + 0.25;
            while x < x1 {
                if dist_to_area([x, y], r) == 0.0 {
                    inside += 1;
                    if near
                        .iter()
                        .any(|(a, b)| seg_dist([x, y], *a, *b) <= 0.5 * w + 1e-6)
                    {
                        covered += 1;
                    }
                }
                x += 0.5;
            }
            y += 0.5;
        }
    }
    if inside == 0 {
        1.0
    } else {
        covered as f64 / inside as f64
    }
}

fn scene(seed: u64, kinds: &[Kind], w: f64, cap: f64) -> (TrashMap, Fleet) {
    let mut rng = Rng(seed);
    let regions = kinds
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            let r = rng.range(6.0, 25.0);
            let d = rng.range(0.0, 0.5);
            let c = [60.0 * i as f64, rng.range(-10.0, 10.0)];
            region(&mut rng, k, c, r, d)
        })
        .collect();
    let map = TrashMap {
        frame: Frame::Local,
        mothership: [-30.0, -30.0],
        regions,
        geo_origin: None,
    };
    let fleet = Fleet {
        robots: (0..3)
            .map(|i| RobotSpec {
                id: format!("r{i}"),
                capacity_kg: cap * (1.0 + i as f64 * 0.5),
                intake_width_m: w * (1.0 + i as f64 * 0.25),
                v_d: 1.0 + i as f64,
            })
            .collect(),
    };
    (map, fleet)
}

fn kind() -> impl Strategy<Value = Kind> {
    prop_oneof![
        Just(Kind::Convex),
        Just(Kind::NonConvex),
        Just(Kind::WithHole)
    ]
}

/// The planner's promises on one random scene: runs fit the smallest hold and start and end at
/// the mothership, mass is conserved, lanes stay near the trash, the raster coverage is at least
/// 0.995 and within 0.01 of the reported one, and planning repeats exactly.
fn check_plan(seed: u64, kinds: &[Kind], w: f64, cap: f64) -> Result<(), TestCaseError> {
    let (map, fleet) = scene(seed, kinds, w, cap);
    let plan = plan_map(&map, &fleet, PlannerParams::default()).unwrap();
    // capacity: the layout uses the smallest hold, so each run fits every robot
    for run in plan.robots.iter().flat_map(|r| r.runs.iter()) {
        prop_assert!(
            run.trash_kg <= cap * (1.0 + 1e-9),
            "run {} kg > {cap}",
            run.trash_kg
        );
        prop_assert_eq!(run.waypoints.first(), Some(&map.mothership));
        prop_assert_eq!(run.waypoints.last(), Some(&map.mothership));
    }
    // mass: Σ runs = Σ area × density
    let t = &plan.totals;
    prop_assert!((t.planned_trash_kg - t.trash_kg).abs() <= 1e-9 * t.trash_kg.max(1.0));
    // lanes inside the polygon grown by half a swath and the lane extension past its edge
    // (sampled every 0.2 m)
    let ext = PlannerParams::default().lane_extension_m();
    let ls = lanes(&plan);
    for (a, b) in &ls {
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = (len / 0.2).ceil() as usize + 1;
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
            let d = map
                .regions
                .iter()
                .map(|r| dist_to_area(p, r))
                .fold(f64::INFINITY, f64::min);
            prop_assert!(
                d <= 0.5 * w + ext + 1e-6,
                "lane point {p:?} is {d} m from the trash"
            );
        }
    }
    // coverage of the trash area on a 0.5 m raster
    let cov = raster_coverage(&map, &ls, w);
    prop_assert!(cov >= 0.995, "coverage {cov}");
    prop_assert!(
        (cov - t.covered_fraction).abs() < 0.01,
        "raster {cov} vs reported {}",
        t.covered_fraction
    );
    // determinism
    let again = plan_map(&map, &fleet, PlannerParams::default()).unwrap();
    prop_assert_eq!(
        serde_json::to_string(&plan).unwrap(),
        serde_json::to_string(&again).unwrap()
    );
    Ok(())
}

/// Cases CI found: a hole's trimmed sliver that another lane sweeps was reported unswept
/// (raster 1 vs reported 0.9882 and 0.9897).
#[test]
fn a_sliver_another_lane_sweeps_is_reported_covered() {
    for (seed, w) in [
        (8862946330260577520u64, 3.68),
        (11175136759954332562, 3.655406681507732),
    ] {
        check_plan(seed, &[Kind::WithHole], w, 5.0).unwrap();
    }
}

proptest! {
    // ~0.1 s a case in a debug build: the whole file stays within a few seconds on 2 cores
    #![proptest_config(ProptestConfig { cases: 40, ..ProptestConfig::default() })]

    #[test]
    fn plans_cover_fit_stay_inside_and_repeat(
        seed in any::<u64>(),
        kinds in prop::collection::vec(kind(), 1..4),
        w in 1.0..4.0f64,
        cap in 5.0..300.0f64,
    ) {
        check_plan(seed, &kinds, w, cap)?;
    }
}

#[test]
fn split_follows_mass_not_area() {
    let sq = |x: f64| vec![[x, 0.0], [x + 20.0, 0.0], [x + 20.0, 20.0], [x, 20.0]];
    let map = TrashMap {
        frame: Frame::Local,
        mothership: [0.0, -10.0],
        regions: vec![
            Region {
                polygon: sq(0.0),
                holes: vec![],
                density_kg_per_m2: 0.1,
            },
            Region {
                polygon: sq(100.0),
                holes: vec![],
                density_kg_per_m2: 0.4,
            },
        ],
        geo_origin: None,
    };
    let fleet = Fleet {
        robots: vec![RobotSpec {
            capacity_kg: 40.0,
            ..RobotSpec::default()
        }],
    };
    let plan = plan_map(&map, &fleet, PlannerParams::default()).unwrap();
    // 40 + 160 kg in runs of at most 40 kg, all of equal mass; the dense square needs ≥ 4 of them
    // although both squares have the same area
    let runs = &plan.robots[0].runs;
    let n = runs.len();
    assert!(n >= 5, "{n}");
    for r in runs {
        assert!(r.trash_kg <= 40.0 + 1e-9);
        assert!(
            (r.trash_kg - 200.0 / n as f64).abs() < 1e-6,
            "{}",
            r.trash_kg
        );
    }
    let touching = |ri: usize| runs.iter().filter(|r| r.regions.contains(&ri)).count();
    assert!(
        touching(1) >= 4 && touching(0) <= 2,
        "{} {}",
        touching(0),
        touching(1)
    );
}

#[test]
fn validation_names_the_feature() {
    let ok = vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
    let bowtie = vec![[4.0, 4.0], [6.0, 6.0], [6.0, 4.0], [4.0, 6.0]];
    let region = |polygon: Vec<[f64; 2]>, holes: Vec<Vec<[f64; 2]>>, d: f64| Region {
        polygon,
        holes,
        density_kg_per_m2: d,
    };
    let map = |regions| TrashMap {
        frame: Frame::Local,
        mothership: [0.0, 0.0],
        regions,
        geo_origin: None,
    };
    let err = |m: &TrashMap| {
        plan_map(m, &Fleet::default(), PlannerParams::default())
            .unwrap_err()
            .to_string()
    };

    let m = map(vec![
        region(ok.clone(), vec![], 1.0),
        region(ok.clone(), vec![], 1.0),
        region(ok.clone(), vec![bowtie], 1.0),
    ]);
    assert_eq!(
        err(&m),
        "regions[2].holes[0]: is self-intersecting: edge 0 meets edge 2"
    );
    let m = map(vec![region(
        vec![[0.0, 0.0], [1.0, 1.0], [0.0, 0.0], [1.0, 1.0]],
        vec![],
        1.0,
    )]);
    assert_eq!(
        err(&m),
        "regions[0]: has 2 distinct points, at least 3 are needed"
    );
    let m = map(vec![region(
        vec![[0.0, 0.0], [f64::NAN, 1.0], [1.0, 0.0]],
        vec![],
        1.0,
    )]);
    assert_eq!(err(&m), "regions[0]: point 1 has a non-finite coordinate");
    let m = map(vec![region(ok.clone(), vec![], -0.1)]);
    assert!(err(&m).starts_with("regions[0]: density -0.1"));
    let m = map(vec![region(
        vec![[0.0, 0.0], [11e3, 0.0], [11e3, 11e3], [0.0, 11e3]],
        vec![],
        1.0,
    )]);
    assert!(
        err(&m).starts_with("regions[0]: area 121000000 m² exceeds"),
        "{}",
        err(&m)
    );
    let m = map(vec![region(
        ok.clone(),
        vec![vec![[20.0, 20.0], [21.0, 20.0], [21.0, 21.0]]],
        1.0,
    )]);
    assert_eq!(err(&m), "regions[0].holes[0]: is not inside its polygon");
    let m = map(vec![region(
        vec![[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],
        vec![],
        1.0,
    )]);
    assert_eq!(
        err(&m),
        "regions[0]: has zero area (its points are collinear)"
    );

    let good = map(vec![region(ok.clone(), vec![], 1.0)]);
    let fleet = |cap: f64, w: f64| Fleet {
        robots: vec![RobotSpec {
            capacity_kg: cap,
            intake_width_m: w,
            ..RobotSpec::default()
        }],
    };
    let e = plan_map(&good, &fleet(0.0, 2.0), PlannerParams::default())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "fleet.robots[0]: capacity_kg must be positive and finite, got 0"
    );
    let e = plan_map(&good, &fleet(10.0, -1.0), PlannerParams::default())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "fleet.robots[0]: intake_width_m must be positive and finite, got -1"
    );
    // 10 km × 1 km at a 0.9 mm swath needs 1 111 112 lanes, over the limit of 10⁶
    let big = map(vec![region(
        vec![[0.0, 0.0], [1e4, 0.0], [1e4, 1e3], [0.0, 1e3]],
        vec![],
        1.0,
    )]);
    let no_overlap = PlannerParams {
        lane_overlap_m: 0.0,
        ..PlannerParams::default()
    };
    let e = plan_map(&big, &fleet(10.0, 0.9e-3), no_overlap)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with(
            "the map needs 1111112 lanes at intake width 0.0009 m, more than the limit of 1000000"
        ),
        "{e}"
    );
    assert!(validate::map(&good, &|i| format!("regions[{i}]")).is_ok());
}

#[test]
fn unknown_fields_are_rejected() {
    use skimmer_server::plan::load::{fleet_from_str, map_from_str};
    let e = map_from_str(r#"{"frame": "local", "mothership": [0, 0], "regions": [], "colour": 1}"#)
        .unwrap_err();
    assert!(e.to_string().contains("unknown field `colour`"), "{e}");
    let e = map_from_str(
        r#"{"frame": "local", "mothership": [0, 0], "regions": [{"polygon": [], "density": 1}]}"#,
    )
    .unwrap_err();
    assert!(e.to_string().contains("unknown field `density`"), "{e}");
    let e = fleet_from_str(r#"{"robots": [{"id": "r1", "capacity": 3}]}"#).unwrap_err();
    assert!(e.to_string().contains("unknown field `capacity`"), "{e}");
    let f = fleet_from_str(r#"{"robots": [{"id": "r1"}]}"#).unwrap();
    assert_eq!(f.robots[0].intake_width_m, 2.0);
    assert_eq!(f.robots[0].v_d, 2.0);
}

/// Points on a 7 × 7 integer grid: collinear edges, shared vertices, touching and overlapping
/// edges are common, and every orientation is computed exactly.
fn grid_ring() -> impl Strategy<Value = Vec<[f64; 2]>> {
    prop::collection::vec((0..7i32, 0..7i32), 3..12).prop_map(|v| {
        let pts: Vec<[f64; 2]> = v
            .into_iter()
            .map(|(x, y)| [f64::from(x), f64::from(y)])
            .collect();
        clean_ring(&pts)
    })
}

/// A star-shaped ring (often simple) with the radii of `scenes::star`, or a random point list.
fn float_ring() -> impl Strategy<Value = Vec<[f64; 2]>> {
    (any::<u64>(), 3..40usize, any::<bool>()).prop_map(|(seed, n, starlike)| {
        let mut rng = Rng(seed);
        if starlike {
            star(&mut rng, [0.0, 0.0], n, 20.0, 100.0)
        } else {
            (0..n)
                .map(|_| [rng.range(0.0, 100.0), rng.range(0.0, 100.0)])
                .collect()
        }
    })
}

/// A simple ring: a triangle or a rectangle on the 7 × 7 grid (touching and overlapping edges
/// between two of them are common), or a star-shaped ring anywhere in 100 m × 100 m.
fn simple_ring() -> impl Strategy<Value = Vec<[f64; 2]>> {
    let g = || (0..7i32).prop_map(f64::from);
    prop_oneof![
        (g(), g(), g(), g(), g(), g())
            .prop_filter("collinear", |&(a, b, c, d, e, f)| (c - a) * (f - b)
                != (d - b) * (e - a))
            .prop_map(|(a, b, c, d, e, f)| vec![[a, b], [c, d], [e, f]]),
        (g(), g(), 1..4i32, 1..4i32).prop_map(|(x, y, w, h)| {
            let (w, h) = (f64::from(w), f64::from(h));
            vec![[x, y], [x + w, y], [x + w, y + h], [x, y + h]]
        }),
        (any::<u64>(), 3..30usize).prop_map(|(seed, n)| {
            let mut rng = Rng(seed);
            let c = [rng.range(0.0, 100.0), rng.range(0.0, 100.0)];
            star(&mut rng, c, n, 5.0, 40.0)
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// The sweep-line self-intersection check agrees with the all-pairs one, and the pair it
    /// reports does meet.
    #[test]
    fn sweep_self_intersection_agrees_with_all_pairs(r in prop_oneof![grid_ring(), float_ring()]) {
        prop_assume!(r.len() >= 3);
        let naive = self_intersection_naive(&r);
        let sweep = self_intersection(&r);
        prop_assert_eq!(naive.is_some(), sweep.is_some(), "naive {:?}, sweep {:?} on {:?}", naive, sweep, r);
        if let Some((i, j)) = sweep {
            prop_assert!(i < j && j < r.len());
            // the reported pair meets: it is the first meeting pair of the ring without the
            // edges before i
            prop_assert!(self_intersection_naive(&r).is_some_and(|(a, _)| a <= i));
        }
    }

    /// Between two simple rings, the sweep finds a meeting pair exactly when the all-pairs check
    /// does.
    #[test]
    fn sweep_ring_crossing_agrees_with_all_pairs(a in simple_ring(), b in simple_ring()) {
        prop_assume!(self_intersection_naive(&a).is_none() && self_intersection_naive(&b).is_none());
        let sweep = first_meeting(&[&a, &b]);
        prop_assert_eq!(rings_meet(&a, &b), sweep.is_some(), "sweep {:?} on {:?} and {:?}", sweep, a, b);
        if let Some(((ra, _), (rb, _))) = sweep {
            prop_assert_eq!((ra, rb), (0, 1));
        }
    }
}

#[test]
fn sweep_finds_touching_and_pinched_rings() {
    // a figure eight pinched at (1, 1): non-adjacent edges share only a vertex
    let eight = [
        [0.0, 0.0],
        [1.0, 1.0],
        [2.0, 0.0],
        [2.0, 2.0],
        [1.0, 1.0],
        [0.0, 2.0],
    ];
    assert!(self_intersection_naive(&eight).is_some());
    assert!(self_intersection(&eight).is_some());
    // a vertex on another edge (a T), with vertical edges
    let t = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [2.0, 0.0], [0.0, 4.0]];
    assert!(self_intersection(&t).is_some());
    // a fold-back of adjacent edges
    let fold = [[0.0, 0.0], [4.0, 0.0], [2.0, 0.0], [2.0, 3.0]];
    assert!(self_intersection(&fold).is_some());
    let sq = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
    assert_eq!(self_intersection(&sq), None);
    // a hole touching its outline at one vertex meets it
    let hole = [[2.0, 0.0], [3.0, 1.0], [1.0, 1.0]];
    assert!(first_meeting(&[&sq, &hole]).is_some());
    let inner = [[1.0, 1.0], [3.0, 1.0], [2.0, 3.0]];
    assert_eq!(first_meeting(&[&sq, &inner]), None);
}

#[test]
fn vertex_limits_name_the_limit_and_the_count() {
    use skimmer_server::plan::scenes::{circle, one_region};
    use skimmer_server::plan::validate::{
        MAX_MAP_VERTICES, MAX_REGION_VERTICES, MAX_RING_VERTICES,
    };
    let err = |m: &TrashMap| {
        plan_map(m, &Fleet::default(), PlannerParams::default())
            .unwrap_err()
            .to_string()
    };
    // at the ring limit: planned
    let m = one_region(circle([0.0, 0.0], 100.0, MAX_RING_VERTICES));
    assert!(plan_map(&m, &Fleet::default(), PlannerParams::default()).is_ok());
    let n = MAX_RING_VERTICES + 1;
    let m = one_region(circle([0.0, 0.0], 100.0, n));
    assert_eq!(
        err(&m),
        format!(
            "regions[0]: has {n} vertices, more than the limit of {MAX_RING_VERTICES} per ring"
        )
    );
    // a hole over the ring limit is named
    let mut m = one_region(circle([0.0, 0.0], 100.0, 8));
    m.regions[0].holes = vec![circle([0.0, 0.0], 10.0, 3), circle([0.0, 0.0], 10.0, n)];
    assert_eq!(
        err(&m),
        format!(
            "regions[0].holes[1]: has {n} vertices, more than the limit of {MAX_RING_VERTICES} per ring"
        )
    );
    // outline and holes within the ring limit, over the region's
    let mut m = one_region(circle([0.0, 0.0], 100.0, MAX_REGION_VERTICES / 2 + 1));
    m.regions[0].holes = vec![circle([0.0, 0.0], 10.0, MAX_REGION_VERTICES / 2)];
    let total = MAX_REGION_VERTICES + 1;
    assert_eq!(
        err(&m),
        format!(
            "regions[0]: has {total} vertices, more than the limit of {MAX_REGION_VERTICES} per region (outline and holes)"
        )
    );
    // regions within their limits, the map over its own
    let per = MAX_REGION_VERTICES;
    let k = MAX_MAP_VERTICES / per + 1;
    let mut m = one_region(circle([0.0, 0.0], 100.0, per));
    m.regions = (0..k)
        .map(|i| Region {
            polygon: circle([300.0 * i as f64, 0.0], 100.0, per),
            holes: vec![],
            density_kg_per_m2: 0.05,
        })
        .collect();
    assert_eq!(
        err(&m),
        format!(
            "regions: has {} vertices, more than the limit of {MAX_MAP_VERTICES} per map",
            k * per
        )
    );
}
