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
    dist(p, nearest_on_segment(p, a, b))
}

/// The shortest distance between segments `a0 → a1` and `b0 → b1` [m]: 0 when they cross, else
/// the least of each end's distance to the other segment.
pub fn seg_seg_dist(a0: [f64; 2], a1: [f64; 2], b0: [f64; 2], b1: [f64; 2]) -> f64 {
    let crosses = orient(a0, a1, b0) * orient(a0, a1, b1) < 0.0
        && orient(b0, b1, a0) * orient(b0, b1, a1) < 0.0;
    if crosses {
        return 0.0;
    }
    seg_dist(a0, b0, b1)
        .min(seg_dist(a1, b0, b1))
        .min(seg_dist(b0, a0, a1))
        .min(seg_dist(b1, a0, a1))
}

/// Squared distance from `p` to the segment `a`–`b` [m²] (no square root, for hot loops).
#[inline]
pub fn seg_dist2(p: P, a: P, b: P) -> f64 {
    let q = nearest_on_segment(p, a, b);
    (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)
}

/// The point of the segment `a`–`b` nearest `p` (`a` for a segment of length 0).
#[inline]
pub fn nearest_on_segment(p: P, a: P, b: P) -> P {
    let d = sub(b, a);
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * d[0], a[1] + t * d[1]]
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

/// Whether edges `i < j` of a ring of `n` points meet in a way that makes the ring invalid:
/// non-adjacent edges that share any point, or adjacent edges that fold back onto each other
/// (collinear and overlapping beyond their shared vertex).
fn ring_edges_meet(ring: &[P], i: usize, j: usize) -> bool {
    let n = ring.len();
    let (a, b) = (ring[i], ring[(i + 1) % n]);
    let (c, d) = (ring[j], ring[(j + 1) % n]);
    if j == i + 1 || (i == 0 && j == n - 1) {
        // shared vertex: only a fold-back (collinear, opposite) is an intersection
        let (u, v) = if j == i + 1 {
            (sub(a, b), sub(d, b))
        } else {
            (sub(b, a), sub(c, a))
        };
        cross(u, v) == 0.0 && u[0] * v[0] + u[1] * v[1] > 0.0
    } else {
        segments_meet(a, b, c, d)
    }
}

/// First pair of edges `(i, j)` of a ring that meet other than at a shared vertex
/// (adjacent edges count when they fold back onto each other), comparing every pair: O(n²).
/// The reference for [`self_intersection`] (tests compare the two).
pub fn self_intersection_naive(ring: &[P]) -> Option<(usize, usize)> {
    let n = ring.len();
    (0..n).find_map(|i| {
        (i + 1..n)
            .find(|&j| ring_edges_meet(ring, i, j))
            .map(|j| (i, j))
    })
}

/// A pair of edges `(i, j)`, `i < j`, of a ring that meet other than at a shared vertex (adjacent
/// edges count when they fold back onto each other), or `None` for a simple ring. A sweep line
/// (Shamos–Hoey): O(n log n) comparisons. Finds one when [`self_intersection_naive`] does, not
/// necessarily the same pair.
pub fn self_intersection(ring: &[P]) -> Option<(usize, usize)> {
    first_meeting(&[ring]).map(|((_, i), (_, j))| (i.min(j), i.max(j)))
}

/// Whether any edge of ring `r` meets any edge of ring `s` (every pair: O(n·m); the reference for
/// [`first_meeting`]).
pub fn rings_meet(r: &[P], s: &[P]) -> bool {
    let (n, m) = (r.len(), s.len());
    (0..n).any(|i| {
        let (a, b) = (r[i], r[(i + 1) % n]);
        (0..m).any(|j| segments_meet(a, b, s[j], s[(j + 1) % m]))
    })
}

/// An edge: (ring index, edge index in its ring).
pub type Edge = (usize, usize);

/// One pair of edges of `rings` that meet, each as (ring, edge): two edges of different rings
/// that share any point, or two edges of one ring as in [`self_intersection`]; `None` if no two
/// edges meet. The pair is ordered by ring, then edge.
///
/// Shamos–Hoey: the edges' endpoints are swept left to right (lexicographic x, y); the edges
/// crossing the sweep line are kept in their order along it, and an edge is tested against its
/// neighbours when it enters and the two edges around it are tested when it leaves. Before the
/// leftmost meeting point, two edges that meet there become neighbours, so the first meeting is
/// found, after O(n log n) comparisons (the order is a sorted vector: an insertion moves the ids
/// of the edges crossing the sweep line, a memmove).
pub fn first_meeting(rings: &[&[P]]) -> Option<(Edge, Edge)> {
    struct Seg {
        l: P,
        r: P,
        id: Edge,
    }
    let lex = |a: &P, b: &P| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1]));
    let mut segs: Vec<Seg> = Vec::new();
    for (k, ring) in rings.iter().enumerate() {
        let n = ring.len();
        for i in 0..n {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            let (l, r) = if lex(&a, &b).is_le() { (a, b) } else { (b, a) };
            segs.push(Seg { l, r, id: (k, i) });
        }
    }
    let meet = |s: usize, t: usize| -> Option<(Edge, Edge)> {
        let (x, y) = (segs[s].id.min(segs[t].id), segs[s].id.max(segs[t].id));
        let hit = if x.0 == y.0 {
            ring_edges_meet(rings[x.0], x.1, y.1)
        } else {
            segments_meet(segs[s].l, segs[s].r, segs[t].l, segs[t].r)
        };
        hit.then_some((x, y))
    };
    // events: (segment, entering); at one point, entries before exits, so that edges that only
    // touch there (one ending, one starting) are neighbours once
    let mut events: Vec<(usize, bool)> = (0..segs.len())
        .flat_map(|s| [(s, true), (s, false)])
        .collect();
    let at = |e: &(usize, bool)| if e.1 { segs[e.0].l } else { segs[e.0].r };
    events.sort_by(|a, b| lex(&at(a), &at(b)).then(b.1.cmp(&a.1)));
    // `s` below `t` where `s` enters (at its left end `p`): by the side of `p` from `t`'s line,
    // then by the side of `s`'s other end
    let below = |s: usize, t: usize| -> bool {
        let (tl, tr) = (segs[t].l, segs[t].r);
        let o = orient(tl, tr, segs[s].l);
        if o != 0.0 {
            return o < 0.0;
        }
        orient(tl, tr, segs[s].r) < 0.0
    };
    let mut status: Vec<usize> = Vec::new();
    for (s, entering) in events {
        if entering {
            let pos = status.partition_point(|&t| !below(s, t));
            status.insert(pos, s);
            for q in [pos.checked_sub(1), Some(pos + 1)].into_iter().flatten() {
                if let Some(&t) = status.get(q)
                    && let Some(hit) = meet(s, t)
                {
                    return Some(hit);
                }
            }
        } else {
            // found near where its right end falls in the order; else anywhere
            let p = segs[s].r;
            let start = status
                .partition_point(|&t| t != s && orient(segs[t].l, segs[t].r, p) > 0.0)
                .saturating_sub(1);
            let pos = status[start..]
                .iter()
                .position(|&t| t == s)
                .map(|q| q + start)
                .or_else(|| status.iter().position(|&t| t == s));
            let Some(pos) = pos else { continue };
            status.remove(pos);
            if pos > 0
                && let (Some(&a), Some(&b)) = (status.get(pos - 1), status.get(pos))
                && let Some(hit) = meet(a, b)
            {
                return Some(hit);
            }
        }
    }
    None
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

/// The candidate lane directions of a point set with its width across each: `(phi, width)` for
/// the directions of [`hull_directions`], in the same order [rad, m]. Rotating calipers over the
/// hull: O(n log n) for the hull, O(h) for the widths (the extent of every point along every
/// direction would be O(h·n)).
pub fn hull_widths(points: &[P]) -> Vec<(f64, f64)> {
    let hull = convex_hull(points);
    let m = hull.len();
    if m < 3 {
        return hull_directions(points)
            .into_iter()
            .map(|phi| {
                let (lo, hi) = extent_y(points, phi);
                (phi, hi - lo)
            })
            .collect();
    }
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(m);
    let mut k = 1;
    for i in 0..m {
        let (a, b) = (hull[i], hull[(i + 1) % m]);
        let d = sub(b, a);
        // the vertex farthest left of the edge (the hull is counter-clockwise); it only moves on
        let h = |q: usize| cross(d, sub(hull[q % m], a));
        let mut steps = 0;
        while steps < m && h(k + 1) > h(k) {
            k = (k + 1) % m;
            steps += 1;
        }
        let width = h(k) / d[0].hypot(d[1]);
        out.push((d[1].atan2(d[0]).rem_euclid(std::f64::consts::PI), width));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12);
    out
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
    fn segment_distances() {
        let d = seg_seg_dist([0.0, 0.0], [10.0, 0.0], [5.0, -1.0], [5.0, 1.0]);
        assert_eq!(d, 0.0, "crossing");
        let d = seg_seg_dist([0.0, 0.0], [10.0, 0.0], [12.0, 3.0], [20.0, 3.0]);
        assert!((d - 13f64.sqrt()).abs() < 1e-12, "{d}");
        let d = seg_seg_dist([0.0, 0.0], [10.0, 0.0], [3.0, 4.0], [7.0, 4.0]);
        assert!((d - 4.0).abs() < 1e-12, "{d}");
    }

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
