//! Exact dyadic rationals `m · 2ᵉ` (a big integer and an unbounded
//! exponent) as a [`Field`]: exact at any degree (no exponent range to
//! leave, unlike [`super::Expansion`]), the last resort of predicates whose
//! polynomials are of too high a degree for expansions. Every double is
//! dyadic and the field has no division, so every value is; no greatest
//! common divisor is ever taken (what makes general big rationals slow).

use super::{Field, Sign};
use num_bigint::BigInt;
use num_traits::{Signed, ToPrimitive, Zero};

/// An exact number `m · 2ᵉ`.
#[derive(Clone, Debug)]
pub struct Rational {
    m: BigInt,
    e: i64,
}

impl Rational {
    /// The two operands as integers times one power of two (the smaller
    /// exponent).
    fn aligned(&self, o: &Self) -> (BigInt, BigInt, i64) {
        if self.m.is_zero() {
            return (BigInt::zero(), o.m.clone(), o.e);
        }
        if o.m.is_zero() {
            return (self.m.clone(), BigInt::zero(), self.e);
        }
        match self.e.cmp(&o.e) {
            std::cmp::Ordering::Equal => (self.m.clone(), o.m.clone(), self.e),
            std::cmp::Ordering::Greater => (&self.m << (self.e - o.e) as usize, o.m.clone(), o.e),
            std::cmp::Ordering::Less => (self.m.clone(), &o.m << (o.e - self.e) as usize, self.e),
        }
    }
}

impl PartialEq for Rational {
    fn eq(&self, o: &Self) -> bool {
        self.sub(o).m.is_zero()
    }
}

impl Field for Rational {
    fn from_f64(x: f64) -> Self {
        if x == 0.0 || !x.is_finite() {
            return Rational { m: BigInt::zero(), e: 0 };
        }
        let bits = x.to_bits();
        let exp = ((bits >> 52) & 0x7ff) as i64;
        let frac = bits & ((1u64 << 52) - 1);
        // Normal: (2⁵² + frac) · 2^(exp − 1075); subnormal: frac · 2^(−1074).
        let (mant, e) = if exp == 0 { (frac, -1074) } else { (frac | (1u64 << 52), exp - 1075) };
        let m = BigInt::from(mant);
        Rational { m: if x < 0.0 { -m } else { m }, e }
    }
    fn add(&self, o: &Self) -> Self {
        let (a, b, e) = self.aligned(o);
        Rational { m: a + b, e }
    }
    fn sub(&self, o: &Self) -> Self {
        let (a, b, e) = self.aligned(o);
        Rational { m: a - b, e }
    }
    fn mul(&self, o: &Self) -> Self {
        Rational { m: &self.m * &o.m, e: self.e + o.e }
    }
    fn neg(&self) -> Self {
        Rational { m: -&self.m, e: self.e }
    }
    fn sign(&self) -> Option<Sign> {
        Some(if self.m.is_zero() {
            Sign::Zero
        } else if self.m.is_positive() {
            Sign::Positive
        } else {
            Sign::Negative
        })
    }
    fn approx(&self) -> f64 {
        // The leading 64 bits, scaled (a rough value for diagnostics).
        let bits = self.m.bits() as i64;
        let shift = (bits - 64).max(0);
        let lead = (&self.m >> shift as usize).to_f64().unwrap_or(f64::NAN);
        let e = (self.e + shift).clamp(-4000, 4000) as i32;
        // In two halves: each power stays a normal double.
        lead * 2f64.powi(e / 2) * 2f64.powi(e - e / 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_rational::BigRational;

    fn big(x: &Rational) -> BigRational {
        let two = BigRational::from_integer(BigInt::from(2));
        let m = BigRational::from_integer(x.m.clone());
        if x.e >= 0 { m * num_traits::pow(two, x.e as usize) } else { m / num_traits::pow(two, (-x.e) as usize) }
    }

    #[test]
    fn products_of_high_degree_stay_exact() {
        // (1 + 2⁻⁵²)³⁰ − (1 + 2⁻⁵²)³⁰ · 1 = 0 and a tiny difference stays signed.
        let x = Rational::from_f64(1.0 + f64::EPSILON);
        let mut p = Rational::from_f64(1.0);
        for _ in 0..30 {
            p = p.mul(&x);
        }
        assert_eq!(p.sub(&p).sign(), Some(Sign::Zero));
        let q = p.mul(&x);
        assert_eq!(q.sub(&p).sign(), Some(Sign::Positive));
        assert_eq!(Rational::from_f64(-0.5).sign(), Some(Sign::Negative));
    }

    /// Every operation agrees with general big rationals (an independent
    /// implementation), over doubles of every binade, subnormals included.
    #[test]
    fn agrees_with_big_rationals() {
        let mut rnd = crate::test_uniform(5);
        let mut vals: Vec<f64> = vec![0.0, -0.0, 5e-324, -3e-310, 1.0, 1e300, -2.5e-200];
        for _ in 0..60 {
            vals.push(rnd() * 10f64.powi((rnd() * 300.0) as i32));
        }
        for &x in &vals {
            let r = Rational::from_f64(x);
            assert_eq!(big(&r), BigRational::from_float(x).unwrap(), "{x:e}");
            if x.is_normal() {
                assert!((r.approx() - x).abs() <= x.abs() * 1e-15, "{x:e}");
            }
            for &y in &vals {
                let s = Rational::from_f64(y);
                let (bx, by) = (big(&r), big(&s));
                assert_eq!(big(&r.add(&s)), &bx + &by);
                assert_eq!(big(&r.sub(&s)), &bx - &by);
                assert_eq!(big(&r.mul(&s)), &bx * &by);
                assert_eq!(r.sub(&s).sign() == Some(Sign::Zero), bx == by);
            }
        }
    }
}
