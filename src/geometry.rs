//! Small vector helpers and the closest point on a triangle with its feature (paper IV.C).

/// A point or vector in double precision.
pub type V3 = [f64; 3];

/// a − b.
#[inline]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// a + b.
#[inline]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// s·a.
#[inline]
pub fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// a · b.
#[inline]
pub fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b.
#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// |a|².
#[inline]
pub fn norm2(a: V3) -> f64 {
    dot(a, a)
}
/// |a|.
#[inline]
pub fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
/// |a − b|².
#[inline]
pub fn dist2(a: V3, b: V3) -> f64 {
    norm2(sub(a, b))
}
/// `a` scaled to unit length, or zero if it has none.
#[inline]
pub fn normalize(a: V3) -> V3 {
    let n = norm(a);
    if n > 0.0 {
        scale(a, 1.0 / n)
    } else {
        [0.0; 3]
    }
}
/// Widens an `f32` point.
#[inline]
pub fn widen(p: [f32; 3]) -> V3 {
    [p[0] as f64, p[1] as f64, p[2] as f64]
}

/// Where on a triangle `(a, b, c)` a closest point lies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// The interior of the face.
    Face,
    /// The edge opposite corner `k` (0: edge b–c, 1: edge c–a, 2: edge a–b).
    Edge(u8),
    /// Corner `k` (0: a, 1: b, 2: c).
    Vertex(u8),
}

/// The point of triangle `(a, b, c)` closest to `p`, and the feature it lies on.
///
/// Works by Voronoi regions of the corners, then the edges, then the face; a degenerate
/// triangle falls back to its closest edge or corner.
pub fn closest_point_triangle(p: V3, a: V3, b: V3, c: V3) -> (V3, Feature) {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    // An edge whose corners coincide (zero length) would give t = 0 / 0 below: such a
    // triangle is degenerate and handled as one.
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        if d1 - d3 <= 0.0 {
            return closest_point_degenerate(p, a, b, c);
        }
        let t = d1 / (d1 - d3);
        return (add(a, scale(ab, t)), Feature::Edge(2));
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        if d2 - d6 <= 0.0 {
            return closest_point_degenerate(p, a, b, c);
        }
        let t = d2 / (d2 - d6);
        return (add(a, scale(ac, t)), Feature::Edge(1));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        if (d4 - d3) + (d5 - d6) <= 0.0 {
            return closest_point_degenerate(p, a, b, c);
        }
        let t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (add(b, scale(sub(c, b), t)), Feature::Edge(0));
    }
    let sum = va + vb + vc;
    if !sum.is_finite() || sum <= 0.0 {
        return closest_point_degenerate(p, a, b, c);
    }
    let v = vb / sum;
    let w = vc / sum;
    (add(a, add(scale(ab, v), scale(ac, w))), Feature::Face)
}

/// Closest point on the three edges of a degenerate (zero-area) triangle.
fn closest_point_degenerate(p: V3, a: V3, b: V3, c: V3) -> (V3, Feature) {
    let mut best = (a, Feature::Vertex(0));
    let mut best_d = dist2(p, a);
    for (k, (u, w)) in [(b, c), (c, a), (a, b)].into_iter().enumerate() {
        let (q, t) = closest_point_segment(p, u, w);
        let d = dist2(p, q);
        if d < best_d {
            best_d = d;
            best = if t <= 0.0 {
                (u, Feature::Vertex(((k + 1) % 3) as u8))
            } else if t >= 1.0 {
                (w, Feature::Vertex(((k + 2) % 3) as u8))
            } else {
                (q, Feature::Edge(k as u8))
            };
        }
    }
    best
}

/// Closest point on segment `u`–`w` to `p`, and its parameter in `[0, 1]`.
pub fn closest_point_segment(p: V3, u: V3, w: V3) -> (V3, f64) {
    let e = sub(w, u);
    let l = norm2(e);
    if l <= 0.0 {
        return (u, 0.0);
    }
    let t = (dot(sub(p, u), e) / l).clamp(0.0, 1.0);
    (add(u, scale(e, t)), t)
}

/// Unnormalised normal of triangle `(a, b, c)`: twice its area, counter-clockwise positive.
#[inline]
pub fn triangle_normal(a: V3, b: V3, c: V3) -> V3 {
    cross(sub(b, a), sub(c, a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_with_coincident_corners_gives_a_finite_closest_point() {
        // Each pair of corners coincides in turn; 0 / 0 used to give NaN here.
        let (o, x, p) = ([0.0; 3], [1.0, 0.0, 0.0], [0.5, 1.0, 0.0]);
        for (a, b, c) in [(o, o, x), (o, x, o), (x, o, o)] {
            let (q, _) = closest_point_triangle(p, a, b, c);
            assert!(
                (dist2(p, q) - 1.0).abs() < 1e-12,
                "{a:?} {b:?} {c:?}: {q:?}"
            );
        }
    }

    fn brute(p: V3, a: V3, b: V3, c: V3) -> f64 {
        // Dense barycentric sampling: an upper bound on the true distance.
        let n = 400;
        let mut best = f64::MAX;
        for i in 0..=n {
            for j in 0..=(n - i) {
                let u = i as f64 / n as f64;
                let v = j as f64 / n as f64;
                let q = add(a, add(scale(sub(b, a), u), scale(sub(c, a), v)));
                best = best.min(dist2(p, q));
            }
        }
        best.sqrt()
    }

    #[test]
    fn closest_point_matches_dense_sampling() {
        let a = [0.0, 0.0, 0.0];
        let b = [1.0, 0.1, 0.0];
        let c = [0.2, 0.9, 0.3];
        let pts = [
            [0.3, 0.3, 0.5],
            [-1.0, -1.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 1.0],
            [0.6, 0.6, -0.2],
            [0.5, -0.5, 0.1],
        ];
        for p in pts {
            let (q, _) = closest_point_triangle(p, a, b, c);
            let d = dist2(p, q).sqrt();
            let bd = brute(p, a, b, c);
            assert!(d <= bd + 1e-9 && bd - d < 5e-3, "{p:?}: {d} vs {bd}");
        }
    }

    #[test]
    fn features_are_reported() {
        let a = [0.0, 0.0, 0.0];
        let b = [1.0, 0.0, 0.0];
        let c = [0.0, 1.0, 0.0];
        assert_eq!(
            closest_point_triangle([0.2, 0.2, 1.0], a, b, c).1,
            Feature::Face
        );
        assert_eq!(
            closest_point_triangle([-1.0, -1.0, 0.0], a, b, c).1,
            Feature::Vertex(0)
        );
        assert_eq!(
            closest_point_triangle([0.5, -1.0, 0.0], a, b, c).1,
            Feature::Edge(2)
        );
        assert_eq!(
            closest_point_triangle([1.0, 1.0, 0.0], a, b, c).1,
            Feature::Edge(0)
        );
        // A degenerate triangle still gives a closest point.
        let (q, _) = closest_point_triangle([0.5, 1.0, 0.0], a, b, [2.0, 0.0, 0.0]);
        assert!(dist2(q, [0.5, 0.0, 0.0]) < 1e-18);
    }
}
