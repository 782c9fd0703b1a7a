//! Midpoint–radius ("ball") arithmetic: the cheaper sibling of
//! [`Interval`](super::Interval) for the filters of the planar cut, where
//! most operands come with a floating-point value and an error bound
//! already (prepared orientations). A ball `m ± r` holds the exact value;
//! a sign is certain when `|m| > r`, and a ball with `r = 0` is the exact
//! value `m` (exact products and sums of input doubles stay exact, so exact
//! zeros are still recognised).

use super::expansion::{two_product, two_sum};
use super::{Field, PreparedPlane, Sign};
use glam::DVec3;

/// `2⁻⁵²`.
const EPS: f64 = f64::EPSILON;
/// The smallest normal double: covers the rounding of results that
/// underflow, where the relative bound fails.
const TINY: f64 = f64::MIN_POSITIVE;

/// The value `m ± r`: the exact value lies in `[m − r, m + r]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ball {
    /// Centre.
    pub m: f64,
    /// Radius (0: `m` is exact).
    pub r: f64,
}

impl Ball {
    /// The exact value `x`.
    #[inline]
    pub fn point(x: f64) -> Self {
        Ball { m: x, r: 0.0 }
    }

    /// The orientation of a prepared plane's points and `d`, from the
    /// prepared filter's value and bound when they prove a sign; `None`
    /// otherwise (the caller evaluates [`Field::orient3d`], which can also
    /// prove an exact zero).
    #[inline]
    pub fn orient3d_prepared(p: &PreparedPlane, d: DVec3) -> Option<Self> {
        let (v, bound) = p.value_bound(d);
        Self::signed(v, bound)
    }

    /// The sign the ball proves (`|m| > r`, finite), whatever the predicate
    /// mode; `None` when it proves none (exact zeros included).
    #[inline]
    pub fn proven_sign(&self) -> Option<Sign> {
        if !(self.m.is_finite() && self.r.is_finite()) {
            None
        } else if self.m > self.r {
            Some(Sign::Positive)
        } else if -self.m > self.r {
            Some(Sign::Negative)
        } else {
            None
        }
    }

    /// The ball `v ± bound` of a value known within `bound` of `v`, when that
    /// proves its sign; `None` otherwise.
    #[inline]
    pub fn signed(v: f64, bound: f64) -> Option<Self> {
        (v.abs() > bound).then_some(Ball { m: v, r: bound })
    }
}

impl Field for Ball {
    fn from_f64(x: f64) -> Self {
        Ball::point(x)
    }
    #[inline]
    fn add(&self, o: &Self) -> Self {
        if self.r == 0.0 && o.r == 0.0 {
            let (s, e) = two_sum(self.m, o.m);
            return Ball { m: s, r: e.abs() };
        }
        let m = self.m + o.m;
        // |exact − m| ≤ r₁ + r₂ + ½ ulp(m); three roundings in the bound
        // itself are covered by the factor.
        Ball { m, r: (self.r + o.r + m.abs() * EPS) * (1.0 + 2.0 * EPS) + TINY }
    }
    #[inline]
    fn sub(&self, o: &Self) -> Self {
        self.add(&o.neg())
    }
    #[inline]
    fn mul(&self, o: &Self) -> Self {
        if self.r == 0.0 && o.r == 0.0 {
            let (p, e) = two_product(self.m, o.m);
            return Ball { m: p, r: e.abs() };
        }
        if (self.r == 0.0 && self.m == 0.0) || (o.r == 0.0 && o.m == 0.0) {
            return Ball::point(0.0);
        }
        let m = self.m * o.m;
        // |AB − m₁m₂| ≤ |m₁| r₂ + |m₂| r₁ + r₁ r₂, plus the rounding of m.
        let r = self.m.abs() * o.r + o.m.abs() * self.r + self.r * o.r + m.abs() * EPS;
        Ball { m, r: r * (1.0 + 4.0 * EPS) + TINY }
    }
    #[inline]
    fn neg(&self) -> Self {
        Ball { m: -self.m, r: self.r }
    }
    #[inline]
    fn sign(&self) -> Option<Sign> {
        if let Some(s) = self.proven_sign() {
            return Some(s);
        }
        if self.m == 0.0 && self.r == 0.0 {
            return Some(Sign::Zero);
        }
        // Undecided; the unfiltered baseline takes the centre's sign.
        super::unfiltered_sign(self.m)
    }
    fn approx(&self) -> f64 {
        self.m
    }
    #[inline]
    fn orient3d(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Self {
        super::orient3d_filtered(a, b, c, d, |v, err| Ball { m: v, r: err * (1.0 + 4.0 * EPS) + TINY })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predicates::{Expansion, Mode, Predicates};

    /// Every operation's ball holds the exact value (expansion arithmetic),
    /// over random balls around random doubles of many binades, exact points
    /// among them; exact points stay exact; signs are the exact ones.
    #[test]
    fn balls_enclose_the_exact_results() {
        let mut rnd = crate::test_uniform(41);
        let mut decided = 0;
        for i in 0..20000 {
            let mut val = || {
                let m = rnd() * 10f64.powi((rnd() * 30.0) as i32);
                let r = if i % 3 == 0 { 0.0 } else { m.abs() * rnd().abs() * [1e-15, 1e-3, 2.0][i % 5 % 3] };
                (m, r)
            };
            let ((m1, r1), (m2, r2)) = (val(), val());
            let (a, b) = (Ball { m: m1, r: r1 }, Ball { m: m2, r: r2 });
            // Exact values anywhere in the balls: the ends and the centres.
            let picks = |m: f64, r: f64| [m - r, m, m + r].map(|x| if r == 0.0 { m } else { x });
            for x in picks(m1, r1) {
                for y in picks(m2, r2) {
                    // (The ends m ± r are rounded: keep a pick only where it
                    // lies in the ball exactly.)
                    let (ex, ey) = (Expansion::from_f64(x), Expansion::from_f64(y));
                    let inside = |v: &Expansion, m: f64, r: f64| {
                        let d = v.sub(&Expansion::from_f64(m));
                        let r = Expansion::from_f64(r);
                        r.sub(&d).sign() != Some(Sign::Negative) && r.add(&d).sign() != Some(Sign::Negative)
                    };
                    if !inside(&ex, m1, r1) || !inside(&ey, m2, r2) {
                        continue;
                    }
                    for (ball, exact) in [(a.add(&b), ex.add(&ey)), (a.sub(&b), ex.sub(&ey)), (a.mul(&b), ex.mul(&ey))]
                    {
                        // exact ∈ [m − r, m + r] ⟺ exact − (m − r) ≥ 0 and (m + r) − exact ≥ 0,
                        // with m ∓ r taken exactly.
                        let lo = Expansion::from_f64(ball.m).sub(&Expansion::from_f64(ball.r));
                        let hi = Expansion::from_f64(ball.m).add(&Expansion::from_f64(ball.r));
                        assert_ne!(exact.sub(&lo).sign(), Some(Sign::Negative), "{a:?} {b:?} -> {ball:?}");
                        assert_ne!(hi.sub(&exact).sign(), Some(Sign::Negative), "{a:?} {b:?} -> {ball:?}");
                        if let Some(s) = ball.sign() {
                            assert_eq!(Some(s), exact.sign());
                            decided += 1;
                        }
                    }
                }
            }
            if r1 == 0.0 && r2 == 0.0 {
                assert_eq!(a.sub(&a).sign(), Some(Sign::Zero));
                assert_eq!(a.mul(&b).sign(), Expansion::from_f64(m1).mul(&Expansion::from_f64(m2)).sign());
            }
        }
        assert!(decided > 50000, "{decided}");
    }

    /// The ball orientation has the exact sign when it claims one, and proves
    /// exact zeros of coplanar lattice points.
    #[test]
    fn ball_orientation_is_exact_where_decided() {
        let mut rnd = crate::test_uniform(43);
        let exact = Predicates::new(Mode::Exact);
        let (mut zeros, mut decided) = (0, 0);
        for i in 0..5000 {
            let s = [1.0, 0.1, 1e-7][i % 3];
            let mut pt = || DVec3::new((rnd() * 3.0).round(), (rnd() * 3.0).round(), (rnd() * 3.0).round()) * s;
            let (a, b, c, d) = (pt(), pt(), pt(), pt());
            let ball = Ball::orient3d(a, b, c, d);
            let want = exact.orient3d(a, b, c, d);
            if let Some(got) = ball.sign() {
                assert_eq!(got, want, "{a:?} {b:?} {c:?} {d:?}");
                decided += 1;
                zeros += usize::from(got == Sign::Zero);
            }
            let pp = PreparedPlane::new(a, b, c);
            if let Some(p) = Ball::orient3d_prepared(&pp, d) {
                assert_eq!(p.sign(), Some(want));
            }
        }
        assert!(decided > 4500 && zeros > 150, "{decided} {zeros}");
    }
}
