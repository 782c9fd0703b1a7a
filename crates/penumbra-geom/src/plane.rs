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
}
