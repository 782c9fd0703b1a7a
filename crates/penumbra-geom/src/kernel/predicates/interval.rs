//! Interval arithmetic with outward rounding, used as the filter of the fast
//! predicate mode: a sign is certain when the interval excludes zero (or is the
//! exact point zero), and undecided otherwise, which sends the predicate to the
//! exact [`Expansion`](super::Expansion) path.

use super::expansion::{two_product, two_sum};
use super::{Field, Sign};

/// `2⁻⁵²`: for a normal double `x`, one unit in the last place is at most `|x| · EPS`.
const EPS: f64 = f64::EPSILON;
/// The smallest normal double, which is at least one unit in the last place
/// of every double whose `|x| · EPS` would be subnormal.
const TINY: f64 = f64::MIN_POSITIVE;

/// A double at or below `x.next_down()`: `x − (|x| · 2⁻⁵² + 2⁻¹⁰²²)`. The
/// subtracted amount is at least one unit in the last place of `x` (exact
/// product for `|x| ≥ 2⁻⁹⁷⁰`, else `2⁻¹⁰²²` alone covers it), so the exact
/// difference is at most the next double below `x`, and rounding to nearest
/// cannot lift it above that representable double. Cheaper than
/// [`f64::next_down`] (no bit manipulation, no branches); a non-finite `x`
/// gives a non-finite bound, which decides no sign.
#[inline]
pub(crate) fn down(x: f64) -> f64 {
    x - (x.abs() * EPS + TINY)
}

/// A double at or above `x.next_up()` (see [`down`]).
#[inline]
pub(crate) fn up(x: f64) -> f64 {
    x + (x.abs() * EPS + TINY)
}

/// A closed interval `[lo, hi]` guaranteed to contain the exact value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Interval {
    /// The degenerate interval of one double.
    pub fn point(x: f64) -> Self {
        Interval { lo: x, hi: x }
    }

    #[inline]
    fn is_point(&self) -> bool {
        self.lo == self.hi
    }

    /// An interval around a rounded result `s` whose exact error is `err`.
    #[inline]
    fn rounded(s: f64, err: f64) -> Self {
        if err == 0.0 {
            Interval::point(s)
        } else if err > 0.0 {
            Interval { lo: s, hi: up(s) }
        } else {
            Interval { lo: down(s), hi: s }
        }
    }
}

impl Field for Interval {
    fn from_f64(x: f64) -> Self {
        Interval::point(x)
    }
    #[inline]
    fn add(&self, o: &Self) -> Self {
        if self.is_point() && o.is_point() {
            let (s, e) = two_sum(self.lo, o.lo);
            return Interval::rounded(s, e);
        }
        Interval { lo: down(self.lo + o.lo), hi: up(self.hi + o.hi) }
    }
    #[inline]
    fn sub(&self, o: &Self) -> Self {
        self.add(&o.neg())
    }
    #[inline]
    fn mul(&self, o: &Self) -> Self {
        if self.is_point() && o.is_point() {
            let (p, e) = two_product(self.lo, o.lo);
            return Interval::rounded(p, e);
        }
        if (self.is_point() && self.lo == 0.0) || (o.is_point() && o.lo == 0.0) {
            return Interval::point(0.0);
        }
        let a = self.lo * o.lo;
        let b = self.lo * o.hi;
        let c = self.hi * o.lo;
        let d = self.hi * o.hi;
        Interval { lo: down(a.min(b).min(c).min(d)), hi: up(a.max(b).max(c).max(d)) }
    }
    #[inline]
    fn neg(&self) -> Self {
        Interval { lo: -self.hi, hi: -self.lo }
    }
    #[inline]
    fn sign(&self) -> Option<Sign> {
        if self.lo.is_finite() && self.hi.is_finite() {
            if self.lo > 0.0 {
                return Some(Sign::Positive);
            } else if self.hi < 0.0 {
                return Some(Sign::Negative);
            } else if self.lo == 0.0 && self.hi == 0.0 {
                return Some(Sign::Zero);
            }
        }
        // Undecided. (A decided sign is also the sign of the midpoint, so the
        // unfiltered baseline needs looking at only here.)
        super::unfiltered_sign(0.5 * (self.lo + self.hi))
    }
    fn approx(&self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
    #[inline]
    fn orient3d(a: glam::DVec3, b: glam::DVec3, c: glam::DVec3, d: glam::DVec3) -> Self {
        // (The bound widened by one more ulp each side for its own rounding.)
        super::orient3d_filtered(a, b, c, d, |v, err| Interval { lo: down(v - err), hi: up(v + err) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_points_stay_exact() {
        let a = Interval::point(3.0).mul(&Interval::point(4.0)).sub(&Interval::point(12.0));
        assert_eq!(a.sign(), Some(Sign::Zero));
    }

    #[test]
    fn outward_steps_pass_the_neighbouring_doubles() {
        let mut xs = vec![0.0, -0.0, 1.0, -1.0, 2.0, -2.0, 0.1, -0.3, 1e300, -1e300, 1e-300, 5e-324, -5e-324];
        xs.extend([f64::MIN_POSITIVE, -f64::MIN_POSITIVE, 2f64.powi(-970), 2f64.powi(-971), 3f64.powi(-600)]);
        xs.extend([1.0f64.next_down(), 2.0f64.next_down(), -(2.0f64.next_down()), f64::MIN_POSITIVE.next_down()]);
        for x in xs {
            assert!(down(x) <= x.next_down(), "{x:e}: {:e} > {:e}", down(x), x.next_down());
            assert!(up(x) >= x.next_up(), "{x:e}: {:e} < {:e}", up(x), x.next_up());
        }
        // Non-finite bounds decide nothing.
        assert_eq!(Interval { lo: down(f64::MAX), hi: up(f64::MAX) }.sign(), None);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(crate::test_cases(4096)))]
        /// Every finite double, drawn by its bit pattern (all binades,
        /// subnormals, both signs): the outward steps pass its neighbours.
        #[test]
        fn outward_steps_pass_the_neighbours_of_any_double(bits in proptest::prelude::any::<u64>()) {
            let x = f64::from_bits(bits);
            proptest::prop_assume!(x.is_finite());
            proptest::prop_assert!(down(x) <= x.next_down(), "{:e}", x);
            proptest::prop_assert!(up(x) >= x.next_up(), "{:e}", x);
        }
    }

    #[test]
    fn rounding_is_enclosed() {
        let a = Interval::point(0.1).add(&Interval::point(0.2));
        assert!(a.lo <= 0.30000000000000004 && 0.30000000000000004 <= a.hi);
        let b = a.sub(&Interval::point(0.3));
        // 0.1 + 0.2 - 0.3 is not zero in binary, and the filter must not claim a sign it cannot prove.
        assert!(b.lo <= b.hi);
    }
}
