//! The selection and culling volumes of the quadric classes (and of EVn's
//! selection): convex sets, as outward planes inflated by a margin that covers
//! their rounding, that contain every point a family of critical lines can
//! reach — the hull of a light and a scene edge, the tetrahedron of a light
//! edge and a scene edge, the shaft beyond a scene edge, the set beyond a
//! scene edge under a polygon light, a bounding box.

use crate::plane::Plane;
use crate::predicates::{Predicates, PreparedPlane, Sign};
use glam::DVec3;

/// The outward planes of the convex hull of `pts` (a handful of points: the
/// light polygon and a scene edge — the EEEn selection pyramid and occluder
/// volume), inflated by a margin that covers their rounding. Facets are found
/// exactly (every triple whose plane has all points on one side); a flat set
/// gives its inflated bounding box.
pub fn hull_planes(pts: &[DVec3], pred: &Predicates) -> Vec<Plane> {
    let scale = pts.iter().fold(0.0f64, |m, x| m.max(x.abs().max_element()));
    let margin = 1e-9 * scale.max(f64::MIN_POSITIVE);
    let n = pts.len();
    let mut out: Vec<Plane> = Vec::new();
    let mut flat = true;
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                let (mut pos, mut neg) = (false, false);
                // (The plane's normal once, then a dot product per point.)
                let pp = PreparedPlane::new(pts[i], pts[j], pts[k]);
                for (l, &p) in pts.iter().enumerate() {
                    if l != i && l != j && l != k {
                        match pred.orient3d_prepared(&pp, p) {
                            Sign::Positive => pos = true,
                            Sign::Negative => neg = true,
                            Sign::Zero => {}
                        }
                    }
                }
                flat &= !(pos || neg);
                if pos == neg {
                    continue;
                }
                let Some(pl) = Plane::spanning(pts[i], pts[j], pts[k]) else { continue };
                // orient > 0 is the side the normal points to: outward is away from the points.
                let pl = if pos { Plane { n: -pl.n, d: -pl.d } } else { pl };
                let pl = pl.inflated(margin);
                if !out.iter().any(|q| (q.n - pl.n).length() < 1e-12 && (q.d - pl.d).abs() <= 1e-12 * scale) {
                    out.push(pl);
                }
            }
        }
    }
    if flat {
        return box_planes(pts, margin);
    }
    out
}

/// Outward planes of a convex set that contains every point beyond scene edge
/// `e` on the lines from the light polygon through it (`p + s (p − x)`, `p` on
/// `e`, `x` in the light, `s > 0`): every plane through three of the points
/// (at least one an endpoint of `e`) with the light on its inner side and `e`
/// on its outer side bounds that set (`π(p + s(p − x)) = π(p) + s(π(p) − π(x))`).
/// Planes with `e` and the light on one side are left out, which is conservative.
pub fn beyond_planes(light: &[DVec3], e: [DVec3; 2], pred: &Predicates, out: &mut Vec<Plane>) {
    let pts: smallvec::SmallVec<[DVec3; 10]> = e.iter().chain(light.iter()).copied().collect();
    let scale = pts.iter().fold(0.0f64, |m, x| m.max(x.abs().max_element()));
    let margin = 1e-9 * scale.max(f64::MIN_POSITIVE);
    let n = pts.len();
    for i in 0..2 {
        for j in i + 1..n {
            for k in j + 1..n {
                let pp = PreparedPlane::new(pts[i], pts[j], pts[k]);
                let side = |p: DVec3| pred.orient3d_prepared(&pp, p);
                let ls: smallvec::SmallVec<[Sign; 8]> = light.iter().map(|&x| side(x)).collect();
                let es = [side(e[0]), side(e[1])];
                // Light ≤ 0 and edge ≥ 0 in one orientation, some point strictly off.
                let fits = |s: i8| ls.iter().all(|x| x.as_i8() * s <= 0) && es.iter().all(|x| x.as_i8() * s >= 0);
                let any_off = ls.iter().chain(es.iter()).any(|x| !x.is_zero());
                let sgn = if fits(1) {
                    1
                } else if fits(-1) {
                    -1
                } else {
                    continue;
                };
                if !any_off {
                    continue;
                }
                let Some(pl) = Plane::spanning(pts[i], pts[j], pts[k]) else { continue };
                // The set is on the positive side of orient · sgn: the outward normal points the other way.
                let pl = if sgn > 0 { Plane { n: -pl.n, d: -pl.d } } else { pl };
                out.push(pl.inflated(margin));
            }
        }
    }
}

/// The outward planes of the convex hull of four points (a tetrahedron),
/// inflated by a margin that covers the rounding of their computation; for a
/// flat tetrahedron, the bounding box of the points (also inflated). See
/// [`hull_planes`].
pub fn tetrahedron_planes(p: [DVec3; 4], pred: &Predicates) -> Vec<Plane> {
    hull_planes(&p, pred)
}

/// The six planes of the bounding box of `pts`, grown by `margin`.
pub fn box_planes(pts: &[DVec3], margin: f64) -> Vec<Plane> {
    let lo = pts.iter().fold(DVec3::splat(f64::INFINITY), |m, x| m.min(*x));
    let hi = pts.iter().fold(DVec3::splat(f64::NEG_INFINITY), |m, x| m.max(*x));
    let mut out = Vec::with_capacity(6);
    for (k, axis) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
        out.push(Plane { n: axis, d: hi[k] + margin });
        out.push(Plane { n: -axis, d: -lo[k] + margin });
    }
    out
}

/// Outward planes of a convex set that contains every point beyond scene edge
/// `(a, b)` on the lines from the light edge `(q0, q1)` through it
/// (`p + s (p − q)`, `s > 0`; DESIGN §5): the two planes through the light edge
/// and each endpoint, and the two planes through the edge and each light
/// endpoint. Planes that degenerate (coplanar inputs) are left out, which is
/// conservative.
pub fn shaft_planes(q: [DVec3; 2], e: [DVec3; 2], pred: &Predicates, out: &mut Vec<Plane>) {
    let scale = q.iter().chain(e.iter()).fold(0.0f64, |m, x| m.max(x.abs().max_element()));
    let margin = 1e-9 * scale.max(f64::MIN_POSITIVE);
    let [q0, q1] = q;
    let [a, b] = e;
    // (plane through three points, a point that must be inside, or outside).
    let cand: [([DVec3; 3], DVec3, bool); 4] =
        [([q0, q1, a], b, true), ([q0, q1, b], a, true), ([a, b, q0], q1, false), ([a, b, q1], q0, false)];
    for (tri, r, inside) in cand {
        let s = pred.orient3d(tri[0], tri[1], tri[2], r);
        if s.is_zero() {
            continue;
        }
        if let Some(pl) = Plane::spanning(tri[0], tri[1], tri[2]) {
            // Orient so that `r` is below (inside) or above (outside).
            let below = s == Sign::Negative;
            let pl = if below == inside { pl } else { Plane { n: -pl.n, d: -pl.d } };
            out.push(pl.inflated(margin));
        }
    }
}
