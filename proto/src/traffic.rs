//! Robots that share the water: the hull footprint and the hull-to-hull distance, one definition
//! for the mothership's separation monitor and the robot's collision avoidance.
//!
//! A hull is the rectangle of Table 1 (6 m × 2 m) centred on the robot's position `(x, y)`, its
//! long axis along the heading `theta`. The separation of two robots is the shortest distance
//! between their rectangles: 0 when they touch or overlap (a contact).

/// Length of a skimmer's hull, Table 1 [m].
pub const HULL_LENGTH_M: f64 = 6.0;
/// Beam of a skimmer's hull, Table 1 [m].
pub const HULL_BEAM_M: f64 = 2.0;
/// Half the diagonal of the hull: no point of it is farther than this from the robot's position,
/// so two robots whose positions are `d` apart are at least `d − 2 × HULL_RADIUS_M` apart [m].
pub const HULL_RADIUS_M: f64 = 3.162_277_660_168_379_5;
/// The safety distance the fleet keeps between hulls unless told otherwise [m].
pub const DEFAULT_SAFETY_DISTANCE_M: f64 = 2.0;

/// Where a hull is: the robot's position [m] and heading [rad, counter-clockwise from +x].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HullPose {
    /// east [m]
    pub x: f64,
    /// north [m]
    pub y: f64,
    /// heading [rad]
    pub theta: f64,
}

impl HullPose {
    /// The four corners, counter-clockwise from the starboard bow.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.theta.sin_cos();
        let (l, b) = (0.5 * HULL_LENGTH_M, 0.5 * HULL_BEAM_M);
        // along the heading (c, s), to port (−s, c)
        let at = |a: f64, p: f64| [self.x + a * c - p * s, self.y + a * s + p * c];
        [at(l, -b), at(l, b), at(-l, b), at(-l, -b)]
    }
}

/// The shortest distance between the hulls of two robots [m]; 0 when they touch or overlap.
pub fn hull_distance_m(a: &HullPose, b: &HullPose) -> f64 {
    let (ca, cb) = (a.corners(), b.corners());
    if hulls_overlap(&ca, &cb) {
        return 0.0;
    }
    // two disjoint convex polygons are nearest at a corner of one and an edge of the other
    let mut d2 = f64::INFINITY;
    for (p, q) in [(&ca, &cb), (&cb, &ca)] {
        for v in p {
            d2 = d2.min(nearest_d2(q, *v).0);
        }
    }
    d2.sqrt()
}

/// The distance from `p` to the outline of the hull with these corners [m], and the outline's
/// point nearest `p` (for a `p` outside the hull: its nearest point of the hull).
pub fn nearest_on_hull(corners: &[[f64; 2]; 4], p: [f64; 2]) -> (f64, [f64; 2]) {
    let (d2, foot) = nearest_d2(corners, p);
    (d2.sqrt(), foot)
}

fn nearest_d2(corners: &[[f64; 2]; 4], p: [f64; 2]) -> (f64, [f64; 2]) {
    let mut best = (f64::INFINITY, p);
    for i in 0..4 {
        let (d2, foot) = point_segment(p, corners[i], corners[(i + 1) % 4]);
        if d2 < best.0 {
            best = (d2, foot);
        }
    }
    best
}

/// Whether two hulls (their [`HullPose::corners`]) touch or overlap: the separating-axis test of
/// two rectangles (their edges' normals are the only candidate axes).
pub fn hulls_overlap(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> bool {
    for r in [a, b] {
        for i in 0..2 {
            let e = [r[i + 1][0] - r[i][0], r[i + 1][1] - r[i][1]];
            let n = [-e[1], e[0]];
            let span = |p: &[[f64; 2]; 4]| {
                p.iter()
                    .map(|v| v[0] * n[0] + v[1] * n[1])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                        (lo.min(x), hi.max(x))
                    })
            };
            let ((alo, ahi), (blo, bhi)) = (span(a), span(b));
            if ahi < blo || bhi < alo {
                return false;
            }
        }
    }
    true
}

/// The squared distance from `p` to the segment `a`–`b`, and the segment's point nearest `p`.
fn point_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, [f64; 2]) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let foot = [a[0] + t * dx, a[1] + t * dy];
    let (ex, ey) = (foot[0] - p[0], foot[1] - p[1]);
    (ex * ex + ey * ey, foot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn at(x: f64, y: f64, theta: f64) -> HullPose {
        HullPose { x, y, theta }
    }

    #[test]
    fn side_by_side_bow_to_stern_and_crossed_hulls() {
        // abreast, 5 m between centres: 5 − 2 (a beam) apart
        assert!((hull_distance_m(&at(0.0, 0.0, 0.0), &at(0.0, 5.0, 0.0)) - 3.0).abs() < 1e-12);
        // in line, 10 m between centres: 10 − 6 (a length)
        assert!((hull_distance_m(&at(0.0, 0.0, 0.0), &at(10.0, 0.0, 0.0)) - 4.0).abs() < 1e-12);
        // a T: one pointing at the other's side, 6 m off: 6 − 3 − 1
        let d = hull_distance_m(&at(0.0, 0.0, 0.0), &at(0.0, 6.0, FRAC_PI_2));
        assert!((d - 2.0).abs() < 1e-12, "{d}");
        // crossed at the centre, and touching
        assert_eq!(hull_distance_m(&at(0.0, 0.0, 0.0), &at(0.0, 0.0, 1.0)), 0.0);
        assert_eq!(hull_distance_m(&at(0.0, 0.0, 0.0), &at(0.0, 2.0, 0.0)), 0.0);
        // symmetric
        let (a, b) = (at(1.0, 2.0, 0.3), at(7.0, -3.0, 2.0));
        assert!((hull_distance_m(&a, &b) - hull_distance_m(&b, &a)).abs() < 1e-12);
    }

    #[test]
    fn the_distance_is_bounded_by_the_centres_less_two_radii() {
        // corner to corner on the diagonal: exactly d − 2 radii
        let theta = (HULL_BEAM_M / HULL_LENGTH_M).atan();
        let d = 20.0;
        let (a, b) = (
            at(0.0, 0.0, theta),
            at(d, 0.0, theta + std::f64::consts::PI),
        );
        let got = hull_distance_m(&a, &b);
        assert!((got - (d - 2.0 * HULL_RADIUS_M)).abs() < 1e-9, "{got}");
        for k in 0..64 {
            let t = f64::from(k) * 0.1;
            let (p, q) = (at(0.0, 0.0, t), at(9.0 * t.cos(), 9.0 * t.sin(), 2.0 * t));
            let got = hull_distance_m(&p, &q);
            assert!(
                (9.0 - 2.0 * HULL_RADIUS_M - 1e-9..=9.0).contains(&got),
                "{t}: {got}"
            );
        }
    }

    #[test]
    fn the_nearest_point_of_a_hull_is_on_its_outline() {
        let c = at(0.0, 0.0, 0.0).corners();
        let (d, foot) = nearest_on_hull(&c, [5.0, 0.5]);
        assert!(
            (d - 2.0).abs() < 1e-12 && foot == [3.0, 0.5],
            "{d} {foot:?}"
        );
        let (d, foot) = nearest_on_hull(&c, [4.0, 2.0]);
        assert!(
            (d - 2f64.sqrt()).abs() < 1e-12 && foot == [3.0, 1.0],
            "{d} {foot:?}"
        );
        assert!(hulls_overlap(&c, &at(1.0, 0.5, 0.3).corners()));
        assert!(!hulls_overlap(&c, &at(0.0, 2.1, 0.0).corners()));
    }
}
