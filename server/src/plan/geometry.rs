//! Plane geometry on `[x, y]` points in metres: rings, orientation, intersection, rotation, hulls.

/// A point `[x, y]` [m].
pub type P = [f64; 2];

/// `a - b`
#[inline]
pub fn sub(a: P, b: P) -> P {
    [a[0] - b[0], a[1] - b[1]]
}

/// z of the cross product `a × b`
#[inline]
pub fn cross(a: P, b: P) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Euclidean distance [m]
#[inline]
pub fn dist(a: P, b: P) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Orientation of `c` relative to the directed line `a → b` (> 0: left).
#[inline]
pub fn orient(a: P, b: P, c: P) -> f64 {
    cross(sub(b, a), sub(c, a))
}

/// Distance from `p` to the segment `a`–`b` [m].
pub fn seg_dist(p: P, a: P, b: P) -> f64 {
    let d = sub(b, a);
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, [a[0] + t * d[0], a[1] + t * d[1]])
}

/// Rotates by `-phi`: the direction `phi` becomes the +x axis (lane frame).
#[inline]
pub fn to_frame(p: P, phi: f64) -> P {
    let (s, c) = phi.sin_cos();
    [p[0] * c + p[1] * s, -p[0] * s + p[1] * c]
}

/// Inverse of [`to_frame`].
#[inline]
pub fn from_frame(p: P, phi: f64) -> P {
    let (s, c) = phi.sin_cos();
    [p[0] * c - p[1] * s, p[0] * s + p[1] * c]
}

/// Removes consecutive duplicates and a closing point equal to the first.
pub fn clean_ring(ring: &[P]) -> Vec<P> {
    let mut out: Vec<P> = Vec::with_capacity(ring.len());
    for &p in ring {
        if out.last() != Some(&p) {
            out.push(p);
        }
    }
    while out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
    out
}

/// Signed area (shoelace; > 0 counter-clockwise) [m²].
pub fn signed_area(ring: &[P]) -> f64 {
    let n = ring.len();
    let mut a = 0.0;
    for i in 0..n {
        a += cross(ring[i], ring[(i + 1) % n]);
    }
    0.5 * a
}

/// Even-odd point-in-ring test.
pub fn in_ring(p: P, ring: &[P]) -> bool {
    let n = ring.len();
    let mut inside = false;
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (ring[i], ring[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Distance from `p` to the ring's boundary [m].
pub fn ring_boundary_dist(p: P, ring: &[P]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|i| seg_dist(p, ring[i], ring[(i + 1) % n]))
        .fold(f64::INFINITY, f64::min)
}

fn on_segment(a: P, b: P, c: P) -> bool {
    c[0] >= a[0].min(b[0])
        && c[0] <= a[0].max(b[0])
        && c[1] >= a[1].min(b[1])
        && c[1] <= a[1].max(b[1])
}

/// Whether the closed segments `a`–`b` and `c`–`d` share a point.
pub fn segments_meet(a: P, b: P, c: P, d: P) -> bool {
    if a[0].max(b[0]) < c[0].min(d[0])
        || c[0].max(d[0]) < a[0].min(b[0])
        || a[1].max(b[1]) < c[1].min(d[1])
        || c[1].max(d[1]) < a[1].min(b[1])
    {
        return false;
    }
    let o1 = orient(a, b, c);
    let o2 = orient(a, b, d);
    let o3 = orient(c, d, a);
    let o4 = orient(c, d, b);
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    (o1 == 0.0 && on_segment(a, b, c))
        || (o2 == 0.0 && on_segment(a, b, d))
        || (o3 == 0.0 && on_segment(c, d, a))
        || (o4 == 0.0 && on_segment(c, d, b))
}

/// First pair of edges `(i, j)` of a ring that meet other than at a shared vertex
/// (adjacent edges count when they fold back onto each other). O(n²) with a bounding-box filter.
pub fn self_intersection(ring: &[P]) -> Option<(usize, usize)> {
    let n = ring.len();
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        for j in i + 1..n {
            let (c, d) = (ring[j], ring[(j + 1) % n]);
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                // shared vertex: only a fold-back (collinear, opposite) is an intersection
                let (u, v) = if j == i + 1 {
                    (sub(a, b), sub(d, b))
                } else {
                    (sub(b, a), sub(c, a))
                };
                if cross(u, v) == 0.0 && u[0] * v[0] + u[1] * v[1] > 0.0 {
                    return Some((i, j));
                }
            } else if segments_meet(a, b, c, d) {
                return Some((i, j));
            }
        }
    }
    None
}

/// Whether any edge of ring `r` meets any edge of ring `s`.
pub fn rings_meet(r: &[P], s: &[P]) -> bool {
    let (n, m) = (r.len(), s.len());
    (0..n).any(|i| {
        let (a, b) = (r[i], r[(i + 1) % n]);
        (0..m).any(|j| segments_meet(a, b, s[j], s[(j + 1) % m]))
    })
}

/// Convex hull (Andrew's monotone chain), counter-clockwise, no collinear points.
pub fn convex_hull(points: &[P]) -> Vec<P> {
    let mut pts: Vec<P> = points.to_vec();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut hull: Vec<P> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &P>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && orient(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Extent `(min, max)` of the points' y in the frame of lane direction `phi` [m].
pub fn extent_y(points: &[P], phi: f64) -> (f64, f64) {
    points
        .iter()
        .map(|&p| to_frame(p, phi)[1])
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
            (lo.min(y), hi.max(y))
        })
}

/// Candidate lane directions of a point set: its hull's edge directions, in `[0, π)` [rad].
pub fn hull_directions(points: &[P]) -> Vec<f64> {
    let hull = convex_hull(points);
    let n = hull.len();
    let mut dirs: Vec<f64> = (0..n)
        .map(|i| {
            let d = sub(hull[(i + 1) % n], hull[i]);
            d[1].atan2(d[0]).rem_euclid(std::f64::consts::PI)
        })
        .collect();
    dirs.sort_by(f64::total_cmp);
    dirs.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    if dirs.is_empty() {
        dirs.push(0.0);
    }
    dirs
}

/// Whether every line of direction `phi` meets the ring in at most one interval, i.e. the ring's
/// frame-y has one local minimum and one local maximum along the ring.
pub fn is_monotone(ring: &[P], phi: f64) -> bool {
    let ys: Vec<f64> = ring.iter().map(|&p| to_frame(p, phi)[1]).collect();
    let n = ys.len();
    let tol = 1e-9 * ys.iter().fold(1.0_f64, |m, y| m.max(y.abs()));
    let signs: Vec<i8> = (0..n)
        .filter_map(|i| {
            let d = ys[(i + 1) % n] - ys[i];
            if d > tol {
                Some(1)
            } else if d < -tol {
                Some(-1)
            } else {
                None
            }
        })
        .collect();
    let m = signs.len();
    let changes = (0..m).filter(|&i| signs[i] != signs[(i + 1) % m]).count();
    changes <= 2
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bowtie_is_self_intersecting() {
        let r = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(self_intersection(&r).is_some());
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(self_intersection(&sq), None);
        assert!((signed_area(&sq) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn monotone_and_hull() {
        // a U shape: monotone along y-lanes? horizontal lines cut it twice near the top
        let u = [
            [0.0, 0.0],
            [3.0, 0.0],
            [3.0, 3.0],
            [2.0, 3.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 3.0],
            [0.0, 3.0],
        ];
        assert!(!is_monotone(&u, 0.0));
        assert!(is_monotone(&u, std::f64::consts::FRAC_PI_2));
        assert_eq!(convex_hull(&u).len(), 4);
    }

    #[test]
    fn rotation_round_trip() {
        let p = [3.0, -4.0];
        let q = from_frame(to_frame(p, 0.7), 0.7);
        assert!(dist(p, q) < 1e-12);
    }
}
