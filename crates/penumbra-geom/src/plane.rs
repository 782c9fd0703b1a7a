//! Floating-point planes and the three-way classification used by the
//! acceleration structures.
//!
//! Convention, stated once: a [`Plane`] `{ n, d }` is the set `n · x = d`; a point
//! is **below** when `n · x < d` and **above** when `n · x > d`. A half-space
//! "inside" a plane always means *below* it (`n · x ≤ d`), so bounding planes
//! point their normals outwards.

use crate::Real;
use glam::DVec3;

/// A plane `n · x = d` with unit normal `n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub n: DVec3,
    /// Offset: `n · x = d` on the plane.
    pub d: Real,
}

/// Where an object lies relative to a plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// Wholly in `n · x < d` (up to the tolerance of the test).
    Below,
    /// Touches both sides, or the plane itself.
    Straddles,
    /// Wholly in `n · x > d`.
    Above,
}

impl Plane {
    /// The plane through `p` with normal direction `n` (normalised). `None` when
    /// `n` is zero or not finite. See also [`Plane::from_points`].
    pub fn try_new(n: DVec3, p: DVec3) -> Option<Plane> {
        let n = n.try_normalize()?;
        Some(Plane { n, d: n.dot(p) })
    }

    /// The plane through three points, normal along `(b − a) × (c − a)`.
    pub fn from_points(a: DVec3, b: DVec3, c: DVec3) -> Option<Plane> {
        Plane::try_new((b - a).cross(c - a), a)
    }

    /// A plane through `a` that holds every point of the plane through `a`,
    /// `b`, `c` to rounding, however nearly collinear the three points are
    /// (the bounds of sliver wedges).
    ///
    /// For nearly collinear points the direction of the floating-point
    /// `(b − a) × (c − a)` is mostly rounding, and [`Plane::from_points`] can
    /// pass far from `c`, or from points of the plane far from the three.
    /// Here that cross product is used only where its error bound proves its
    /// direction to 2⁻⁴⁰; otherwise it is evaluated exactly and then rounded
    /// (a few ulps). A point `x` of the exact plane lies within about
    /// `2⁻⁴⁰ |x − a| + 4 ε |a|` of this one, and the normal is oriented as
    /// `(b − a) × (c − a)` is. Points collinear in exact arithmetic get a
    /// plane through the longer side, which holds all three. `None` only
    /// when the three points coincide.
    pub fn spanning(a: DVec3, b: DVec3, c: DVec3) -> Option<Plane> {
        let (u, v) = (b - a, c - a);
        let n = u.cross(v);
        // Each component: two rounded differences per factor, two products
        // and a difference, at most 5 units of roundoff of its terms' size.
        let terms = DVec3::new(
            (u.y * v.z).abs() + (u.z * v.y).abs(),
            (u.z * v.x).abs() + (u.x * v.z).abs(),
            (u.x * v.y).abs() + (u.y * v.x).abs(),
        );
        if n != DVec3::ZERO && 5.0 * f64::EPSILON * terms.length() <= n.length() * 2f64.powi(-40) {
            return Plane::try_new(n, a);
        }
        // (Exact, each component then rounded.)
        use crate::predicates::{Expansion, Field};
        let n = DVec3::from_array(crate::exact::Lin::plane(a, b, c).normal_in::<Expansion>().map(|x| x.approx()));
        if n != DVec3::ZERO {
            return Plane::try_new(n, a);
        }
        let side = if u.length_squared() >= v.length_squared() { u } else { v };
        let dir = side.try_normalize()?;
        let mut axis = DVec3::ZERO;
        axis[dir.abs().min_position()] = 1.0;
        Plane::try_new(dir.cross(axis), a)
    }

    /// Signed distance `n · x − d`.
    #[inline]
    pub fn distance(&self, x: DVec3) -> Real {
        self.n.dot(x) - self.d
    }

    /// The plane moved outwards (along `n`) by `margin`.
    #[inline]
    pub fn inflated(&self, margin: Real) -> Plane {
        Plane { n: self.n, d: self.d + margin }
    }

    /// Classifies an interval `[lo, hi]` of `n · x` values (the projection of an
    /// object on the normal) with a symmetric tolerance `eps`: `Below` only when
    /// `hi < d − eps`, `Above` only when `lo > d + eps`.
    #[inline]
    pub fn classify_interval(&self, lo: Real, hi: Real, eps: Real) -> Side {
        if hi < self.d - eps {
            Side::Below
        } else if lo > self.d + eps {
            Side::Above
        } else {
            Side::Straddles
        }
    }

    /// Classifies a set of points.
    pub fn classify_points(&self, pts: &[DVec3], eps: Real) -> Side {
        let mut lo = Real::INFINITY;
        let mut hi = Real::NEG_INFINITY;
        for p in pts {
            let v = self.n.dot(*p);
            lo = lo.min(v);
            hi = hi.max(v);
        }
        self.classify_interval(lo, hi, eps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classification_convention() {
        let p = Plane::from_points(DVec3::ZERO, DVec3::X, DVec3::Y).unwrap();
        assert_eq!(p.n, DVec3::Z);
        assert_eq!(p.classify_points(&[DVec3::new(0.0, 0.0, -1.0)], 0.0), Side::Below);
        assert_eq!(p.classify_points(&[DVec3::new(0.0, 0.0, 2.0)], 0.0), Side::Above);
        assert_eq!(p.classify_points(&[-DVec3::Z, DVec3::Z], 0.0), Side::Straddles);
        assert!(Plane::from_points(DVec3::ZERO, DVec3::X, 2.0 * DVec3::X).is_none());
    }

    /// Nearly collinear triples (the third point on the line through the
    /// first two, rounded, or moved off it by a tenth down to a few
    /// ulps): the spanning plane gives every test point the signed distance
    /// from the exact plane through the three (the exact orientation over
    /// the exact normal's length) to rounding, where the plane from the
    /// floating-point cross product can be off by the points' own size.
    #[test]
    fn the_spanning_plane_holds_nearly_collinear_points() {
        use crate::predicates::{Expansion, Field};
        let mut r = crate::test_uniform(0x5eed_cafe);
        let mut v3 = || DVec3::new(r(), r(), r());
        let (mut worst_spanning, mut worst_cross) = (0.0f64, 0.0f64);
        for i in 0..20_000 {
            let a = v3() * 4.0;
            let b = a + v3() * 4.0;
            let t = 3.0 * v3().x;
            let off = v3() * 10f64.powi(-(1 + (i % 16)));
            let c = a + (b - a) * t + if i % 4 == 0 { DVec3::ZERO } else { off };
            let x = a + v3() * 4.0;
            let Some(p) = Plane::spanning(a, b, c) else { continue };
            assert!((p.n.length() - 1.0).abs() < 1e-15);
            let det = <Expansion as Field>::orient3d(a, b, c, x).approx();
            if det == 0.0 {
                continue;
            }
            // The exact normal's length: the exact orientation of a point
            // one unit along the rounded normal.
            let exact_n = <Expansion as Field>::orient3d(a, b, c, a + p.n).approx();
            let dist = det / exact_n;
            let scale = (x - a).length() + a.length();
            let err = |q: &Plane| (q.distance(x) - dist).abs() / scale;
            let m = err(&p);
            assert!(m < 2f64.powi(-39), "{a} {b} {c} at {x}: {m:e}");
            worst_spanning = worst_spanning.max(m);
            if let Some(q) = Plane::from_points(a, b, c) {
                let q = if q.n.dot(p.n) < 0.0 { Plane { n: -q.n, d: -q.d } } else { q };
                worst_cross = worst_cross.max(err(&q));
            }
        }
        assert!(worst_cross > 1e6 * worst_spanning, "cross {worst_cross:e}, spanning {worst_spanning:e}");
        // Exactly collinear and coincident points.
        let p = Plane::spanning(DVec3::ZERO, DVec3::X, 2.0 * DVec3::X).unwrap();
        assert_eq!(p.distance(2.0 * DVec3::X), 0.0);
        assert!(Plane::spanning(DVec3::ONE, DVec3::ONE, DVec3::ONE).is_none());
        // Where the cross product is well conditioned, the same plane.
        let q = Plane::spanning(DVec3::ZERO, DVec3::X, DVec3::Y).unwrap();
        assert_eq!((q.n, q.d), (DVec3::Z, 0.0));
    }
}
