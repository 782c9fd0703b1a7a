//! Double-double balls: [`Ball`](super::Ball) arithmetic with a centre of
//! about 106 bits (`hi + lo`, unevaluated). The second filter of predicates
//! whose polynomials are of high degree: where the double ball cannot prove
//! a sign because the value is small next to its terms (a line passing
//! 10⁻¹⁰ from a vertex, a degree-30 sign), this one usually can, at a small
//! fraction of the cost of big rationals ([`Rational`](super::Rational)),
//! which remain the last resort (exact zeros of inexact operations).
//!
//! Every rounding error of the centre is either captured exactly by an
//! error-free transformation (`two_sum`, `two_product`) and added to the
//! radius, or bounded; a ball whose radius is zero is the exact value, so
//! exact zeros of short computations on input doubles are still recognised.

use super::expansion::{two_product, two_sum};
use super::{Field, Sign, sign_of};

/// `2⁻⁵²`.
const EPS: f64 = f64::EPSILON;
/// The smallest normal double: covers errors of results that underflow.
const TINY: f64 = f64::MIN_POSITIVE;
/// Products at least this large (in magnitude) have an exactly representable
/// rounding error (`two_product` is error-free above the underflow range).
const SAFE_PRODUCT: f64 = 1.0e-288;

/// The value `hi + lo ± r` (the exact value lies within `r` of the exact sum
/// `hi + lo`; `r = 0`: it is that sum).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DdBall {
    /// Leading part of the centre.
    pub hi: f64,
    /// Trailing part of the centre (`|lo| ≤ ½ ulp(hi)`).
    pub lo: f64,
    /// Radius.
    pub r: f64,
}

/// The error bound of a product that may have underflowed: `TINY` when the
/// error-free transformation is not guaranteed.
#[inline]
fn underflow_guard(x: f64, a: f64, b: f64) -> f64 {
    if x.abs() >= SAFE_PRODUCT || a == 0.0 || b == 0.0 { 0.0 } else { TINY }
}

impl DdBall {
    /// The sign the ball proves (`|hi + lo| > r`, finite); `None` when it
    /// proves none.
    #[inline]
    pub fn proven_sign(&self) -> Option<Sign> {
        if !(self.hi.is_finite() && self.lo.is_finite() && self.r.is_finite()) {
            return None;
        }
        if self.r == 0.0 {
            // (After renormalisation `hi = 0` implies `lo = 0`.)
            return Some(sign_of(self.hi));
        }
        // |hi + lo| ≥ |hi| − |lo|, computed with a margin for its rounding.
        let low = (self.hi.abs() - self.lo.abs()) * (1.0 - 2.0 * EPS);
        (low > self.r * (1.0 + 2.0 * EPS)).then(|| sign_of(self.hi))
    }
}

impl Field for DdBall {
    fn from_f64(x: f64) -> Self {
        DdBall { hi: x, lo: 0.0, r: 0.0 }
    }
    #[inline]
    fn add(&self, o: &Self) -> Self {
        let (s, e) = two_sum(self.hi, o.hi);
        let (t1, e1) = two_sum(self.lo, o.lo);
        let (t, e2) = two_sum(t1, e);
        let (hi, lo) = two_sum(s, t);
        // Dropped exactly: e1, e2; the radii add.
        let r = self.r + o.r + e1.abs() + e2.abs();
        DdBall { hi, lo, r: if r == 0.0 { 0.0 } else { r * (1.0 + 4.0 * EPS) } }
    }
    #[inline]
    fn sub(&self, o: &Self) -> Self {
        self.add(&o.neg())
    }
    #[inline]
    fn mul(&self, o: &Self) -> Self {
        let (ah, al, bh, bl) = (self.hi, self.lo, o.hi, o.lo);
        if al == 0.0 && bl == 0.0 {
            // Two doubles (with radii): one error-free product, already
            // normalised (|pe| ≤ ½ ulp(p)).
            let (p, pe) = two_product(ah, bh);
            let guard = underflow_guard(p, ah, bh);
            let r = ah.abs() * o.r + bh.abs() * self.r + self.r * o.r;
            return DdBall {
                hi: p,
                lo: pe,
                r: if r == 0.0 && guard == 0.0 { 0.0 } else { r * (1.0 + 4.0 * EPS) + guard + TINY },
            };
        }
        let (p, pe) = two_product(ah, bh);
        let (c1, f1) = two_product(ah, bl);
        let (c2, f2) = two_product(al, bh);
        // al·bl is about 2⁻¹⁰⁶ of the product: rounded, bounded.
        let c3 = al * bl;
        let c3_err = if c3 == 0.0 && (al == 0.0 || bl == 0.0) { 0.0 } else { c3.abs() * EPS + TINY };
        let (s1, g1) = two_sum(c1, c2);
        let (s2, g2) = two_sum(s1, c3);
        let (t, g3) = two_sum(pe, s2);
        let (hi, lo) = two_sum(p, t);
        let guard = underflow_guard(p, ah, bh) + underflow_guard(c1, ah, bl) + underflow_guard(c2, al, bh);
        // |AB − ÃB̃| ≤ |Ã| r_B + |B̃| r_A + r_A r_B around the centres Ã, B̃.
        let prop = (ah.abs() + al.abs()) * o.r + (bh.abs() + bl.abs()) * self.r + self.r * o.r;
        let dropped = f1.abs() + f2.abs() + g1.abs() + g2.abs() + g3.abs() + c3_err;
        let r = prop + dropped;
        DdBall { hi, lo, r: if r == 0.0 && guard == 0.0 { 0.0 } else { r * (1.0 + 8.0 * EPS) + guard + TINY } }
    }
    #[inline]
    fn neg(&self) -> Self {
        DdBall { hi: -self.hi, lo: -self.lo, r: self.r }
    }
    #[inline]
    fn sign(&self) -> Option<Sign> {
        if let Some(s) = self.proven_sign() {
            return Some(s);
        }
        super::unfiltered_sign(self.hi)
    }
    fn approx(&self) -> f64 {
        self.hi + self.lo
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predicates::Rational;

    /// `hi + lo ± r` as exact rationals: the lower and upper ends.
    fn ends(b: &DdBall) -> (Rational, Rational) {
        let c = Rational::from_f64(b.hi).add(&Rational::from_f64(b.lo));
        let r = Rational::from_f64(b.r);
        (c.sub(&r), c.add(&r))
    }

    /// Random expressions of degree up to 32 over doubles of many binades,
    /// evaluated as balls and as big rationals: every ball holds the exact
    /// value, every sign it proves is the exact one, exact zeros of
    /// exact-radius balls are recognised, and the ball decides far more than
    /// a double ball would near cancellation.
    #[test]
    fn balls_enclose_high_degree_expressions() {
        let mut rnd = crate::test_uniform(97);
        let (mut decided, mut cancelling_decided) = (0, 0);
        for i in 0..400 {
            let scale = 10f64.powi((rnd() * 12.0) as i32 - 6);
            let leaves: Vec<f64> = (0..6).map(|_| (rnd() * 1e6).round() / 1e6 * scale).collect();
            let mut balls: Vec<DdBall> = leaves.iter().map(|&x| DdBall::from_f64(x)).collect();
            let mut exact: Vec<Rational> = leaves.iter().map(|&x| Rational::from_f64(x)).collect();
            for step in 0..24 {
                let (j, k) = ((rnd().abs() * 1e3) as usize % balls.len(), (rnd().abs() * 1e3) as usize % balls.len());
                let op = (i + step) % 3;
                let (b, e) = match op {
                    0 => (balls[j].add(&balls[k]), exact[j].add(&exact[k])),
                    1 => (balls[j].sub(&balls[k]), exact[j].sub(&exact[k])),
                    _ => (balls[j].mul(&balls[k]), exact[j].mul(&exact[k])),
                };
                let (lo, hi) = ends(&b);
                if b.hi.is_finite() && b.r.is_finite() {
                    assert_ne!(e.sub(&lo).sign(), Some(Sign::Negative), "below {b:?}");
                    assert_ne!(hi.sub(&e).sign(), Some(Sign::Negative), "above {b:?}");
                }
                if let Some(s) = b.proven_sign() {
                    assert_eq!(Some(s), e.sign(), "{b:?}");
                    decided += 1;
                }
                balls.push(b);
                exact.push(e);
            }
            // A product of degree 16 minus itself perturbed in its last bit:
            // a relative difference of 2⁻⁵² that a double ball cannot sign.
            let n = (rnd().abs() * 1e3).round();
            let x = DdBall::from_f64(1.0 + n * EPS);
            let y = DdBall::from_f64(1.0 + (n + 1.0) * EPS);
            let (mut px, mut py) = (DdBall::from_f64(scale), DdBall::from_f64(scale));
            for _ in 0..16 {
                px = px.mul(&x);
                py = py.mul(&y);
            }
            let d = py.sub(&px);
            assert_eq!(d.proven_sign(), Some(Sign::Positive), "{d:?}");
            cancelling_decided += 1;
        }
        assert!(decided > 4000, "{decided}");
        assert_eq!(cancelling_decided, 400);
        // Exact arithmetic on input doubles keeps a zero radius.
        let (a, b) = (DdBall::from_f64(3.0), DdBall::from_f64(0.1));
        let z = a.mul(&b).sub(&b.mul(&a));
        assert_eq!(z.r, 0.0);
        assert_eq!(z.proven_sign(), Some(Sign::Zero));
    }
}
