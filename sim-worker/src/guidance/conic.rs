//! Circles and lines in homogeneous coordinates (paper §3.1, §3.3; ref. [7]).
//!
//! A point p = (x, y, 1)ᵀ, a line l = (a, b, c)ᵀ with lᵀp = 0, and a conic Q ∈ R³ˣ³ with
//! pᵀQp = 0. The look-ahead circle of radius r around the robot at (c_x, c_y) is written with
//! the sign convention of eq 23, positive inside:
//!
//! ```text
//!       ⎡ −1   0    c_x           ⎤
//! Q_R = ⎢  0  −1    c_y           ⎥      pᵀ Q_R p = r² − |p − c|²
//!       ⎣ c_x  c_y  r² − c_x² − c_y²⎦
//! ```

use nalgebra::{Matrix3, Vector3};

/// The conic matrix of a circle, positive inside (eq 23's convention).
#[inline]
pub fn circle(center_x: f64, center_y: f64, radius: f64) -> Matrix3<f64> {
    Matrix3::new(
        -1.0,
        0.0,
        center_x,
        0.0,
        -1.0,
        center_y,
        center_x,
        center_y,
        radius * radius - center_x * center_x - center_y * center_y,
    )
}

/// A point in homogeneous coordinates.
#[inline]
pub fn point(x: f64, y: f64) -> Vector3<f64> {
    Vector3::new(x, y, 1.0)
}

/// The line through two points: l = p × q.
#[inline]
pub fn line_through(p: &Vector3<f64>, q: &Vector3<f64>) -> Vector3<f64> {
    p.cross(q)
}

/// pᵀ Q p: positive when p lies inside a circle built by [`circle`] (eq 23).
#[inline]
pub fn conic_value(q: &Matrix3<f64>, p: &Vector3<f64>) -> f64 {
    p.dot(&(q * p))
}

/// Relative margin of the arrival test, as a fraction of r².
///
/// With ε = 0 the adaptive look-ahead makes l_d equal the distance to W_k whenever
/// l_min < d_b < l_max (eq 20), so W_k lies exactly *on* the circle and the sign of
/// W_kᵀ Q_R W_k is decided by rounding: the plain test of eq 23 then fires at random points of
/// the segment. Requiring the value to exceed this fraction of r² removes the tie without
/// moving the real arrival (at d_b < l_min) by more than nanometres.
pub const INSIDE_MARGIN: f64 = 1e-9;

/// Eq 23's arrival test: the waypoint lies strictly inside the look-ahead circle of radius
/// `radius` (see [`INSIDE_MARGIN`] for the tie on the circle).
#[inline]
pub fn is_inside(q: &Matrix3<f64>, p: &Vector3<f64>, radius: f64) -> bool {
    conic_value(q, p) > INSIDE_MARGIN * radius * radius
}

/// The intersections of a line with a conic, as Euclidean points, in the order of the line's
/// direction (a, b) ↦ (b, −a); `None` when they do not meet (or the line is degenerate).
///
/// The line is parametrised as p(t) = p₀ + t·d with p₀ its point nearest the origin,
/// p₀ = (−a c, −b c, a² + b²), and d = (b, −a, 0) its point at infinity; pᵀQp = 0 becomes
/// the quadratic (dᵀQd) t² + 2 (dᵀQp₀) t + p₀ᵀQp₀ = 0. A tangent line gives the double point
/// twice.
pub fn intersect_line_conic(l: &Vector3<f64>, q: &Matrix3<f64>) -> Option<([f64; 2], [f64; 2])> {
    let (a, b, c) = (l.x, l.y, l.z);
    let n2 = a * a + b * b;
    if n2 == 0.0 || !n2.is_finite() {
        return None;
    }
    let p0 = Vector3::new(-a * c, -b * c, n2);
    let d = Vector3::new(b, -a, 0.0);
    let qd = q * d;
    let qa = d.dot(&qd);
    let qb = p0.dot(&qd);
    let qc = conic_value(q, &p0);
    if qa == 0.0 {
        return None; // the line meets this conic at most once (not a circle); unused here
    }
    let disc = qb * qb - qa * qc;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    // the two parameters, ordered so that t1 ≤ t2 along d
    let (mut t1, mut t2) = ((-qb - root) / qa, (-qb + root) / qa);
    if t1 > t2 {
        std::mem::swap(&mut t1, &mut t2);
    }
    let at = |t: f64| {
        let p = p0 + d * t;
        [p.x / p.z, p.y / p.z]
    };
    Some((at(t1), at(t2)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn circle_sign_convention() {
        let q = circle(1.0, 2.0, 3.0);
        assert!((conic_value(&q, &point(1.0, 2.0)) - 9.0).abs() < 1e-12);
        assert!(conic_value(&q, &point(4.0, 2.0)).abs() < 1e-12);
        assert!((conic_value(&q, &point(6.0, 2.0)) + 16.0).abs() < 1e-12);
        assert!(is_inside(&q, &point(2.0, 3.0), 3.0));
        assert!(
            !is_inside(&q, &point(4.0, 2.0), 3.0),
            "on the circle is not inside"
        );
    }

    #[test]
    fn hand_worked_intersection() {
        // unit circle at the origin, line y = 0.6 from (−5, 0.6) to (5, 0.6): x = ±0.8
        let l = line_through(&point(-5.0, 0.6), &point(5.0, 0.6));
        let (p1, p2) = intersect_line_conic(&l, &circle(0.0, 0.0, 1.0)).unwrap();
        let (lo, hi) = if p1[0] < p2[0] { (p1, p2) } else { (p2, p1) };
        assert!((lo[0] + 0.8).abs() < 1e-12 && (lo[1] - 0.6).abs() < 1e-12);
        assert!((hi[0] - 0.8).abs() < 1e-12 && (hi[1] - 0.6).abs() < 1e-12);
        // y = 1.5 misses it
        let far = line_through(&point(-5.0, 1.5), &point(5.0, 1.5));
        assert!(intersect_line_conic(&far, &circle(0.0, 0.0, 1.0)).is_none());
        // a degenerate line (two equal points) has no intersections
        let none = line_through(&point(1.0, 1.0), &point(1.0, 1.0));
        assert!(intersect_line_conic(&none, &circle(0.0, 0.0, 1.0)).is_none());
    }

    proptest! {
        /// Every intersection lies on both the line and the circle.
        #[test]
        fn intersections_lie_on_both(cx in -100.0f64..100.0, cy in -100.0f64..100.0,
                                     r in 0.05f64..20.0,
                                     ax in -100.0f64..100.0, ay in -100.0f64..100.0,
                                     bx in -100.0f64..100.0, by in -100.0f64..100.0) {
            prop_assume!((ax - bx).hypot(ay - by) > 1e-3);
            let l = line_through(&point(ax, ay), &point(bx, by));
            let q = circle(cx, cy, r);
            // distance from the centre to the line decides whether they meet
            let dist = (l.x * cx + l.y * cy + l.z).abs() / l.x.hypot(l.y);
            match intersect_line_conic(&l, &q) {
                Some((p1, p2)) => {
                    for p in [p1, p2] {
                        let on_line = (l.x * p[0] + l.y * p[1] + l.z).abs() / l.x.hypot(l.y);
                        prop_assert!(on_line < 1e-6 * (1.0 + r), "line residual {on_line}");
                        let on_circle = ((p[0] - cx).hypot(p[1] - cy) - r).abs();
                        prop_assert!(on_circle < 1e-6 * (1.0 + r), "circle residual {on_circle}");
                    }
                }
                None => prop_assert!(dist > r * (1.0 - 1e-9), "missed: dist {dist} r {r}"),
            }
        }
    }
}
