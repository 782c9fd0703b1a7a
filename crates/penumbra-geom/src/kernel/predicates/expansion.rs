//! Exact arithmetic on floating-point expansions (Shewchuk, "Adaptive Precision
//! Floating-Point Arithmetic and Fast Robust Geometric Predicates", 1997).
//!
//! An [`Expansion`] is a sum of non-overlapping `f64` components stored in order
//! of increasing magnitude, with no zero components; the empty expansion is 0.
//! Sums, differences and products of expansions are exact as long as no
//! intermediate overflows or underflows, which holds for the coordinate range
//! the loaders accept (see `penumbra-scene`).

use super::{Field, Sign};
use smallvec::SmallVec;

/// Components held inline before an expansion moves to the heap: differences
/// of inputs have 2, their products up to 8; longer ones are the rare tail.
type Parts = SmallVec<[f64; 8]>;

/// An exact real number represented as a sum of non-overlapping doubles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Expansion(Parts);

#[inline]
pub(crate) fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    let av = x - bv;
    let br = b - bv;
    let ar = a - av;
    (x, ar + br)
}

#[inline]
fn fast_two_sum(a: f64, b: f64) -> (f64, f64) {
    let x = a + b;
    let bv = x - a;
    (x, b - bv)
}

/// Appends `x` unless it is zero: the zero elimination of every operation
/// here (an expansion holds no zero components).
#[inline]
fn push_nonzero(h: &mut Parts, x: f64) {
    if x != 0.0 {
        h.push(x);
    }
}

/// Veltkamp's split of a double into two halves of 26 bits.
#[cfg(not(target_feature = "fma"))]
#[inline]
fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a; // 2^27 + 1
    let hi = c - (c - a);
    (hi, a - hi)
}

/// The exact product `a·b = x + y`: with a fused multiply-add, `y` is
/// `fma(a, b, −x)` (one rounding of the exact `a·b − x`, which is
/// representable, so exact); without one (the x86-64 baseline, where
/// `f64::mul_add` would become a slow library call), Dekker's product of
/// Veltkamp halves. Both give the same `y` wherever Dekker's is exact (no
/// overflow or underflow in the halves).
#[inline]
pub(crate) fn two_product(a: f64, b: f64) -> (f64, f64) {
    let x = a * b;
    #[cfg(target_feature = "fma")]
    {
        (x, a.mul_add(b, -x))
    }
    #[cfg(not(target_feature = "fma"))]
    {
        let (ah, al) = split(a);
        let (bh, bl) = split(b);
        let err = x - ah * bh - al * bh - ah * bl;
        (x, al * bl - err)
    }
}

impl Expansion {
    /// The expansion of a single double (exact).
    pub fn from_f64(x: f64) -> Self {
        let mut p = Parts::new();
        push_nonzero(&mut p, x);
        Expansion(p)
    }

    /// The components, smallest magnitude first.
    pub fn components(&self) -> &[f64] {
        &self.0
    }

    /// An approximation of the value (the sum of the components, largest last).
    pub fn estimate(&self) -> f64 {
        self.0.iter().sum()
    }

    /// Multiplies by one double: SCALE-EXPANSION with zero elimination.
    fn scale(&self, b: f64) -> Self {
        if self.0.is_empty() || b == 0.0 {
            return Expansion(Parts::new());
        }
        let mut h = Parts::with_capacity(2 * self.0.len());
        let (mut q, hh) = two_product(self.0[0], b);
        push_nonzero(&mut h, hh);
        for &e in &self.0[1..] {
            let (p1, p0) = two_product(e, b);
            let (sum, hh) = two_sum(q, p0);
            push_nonzero(&mut h, hh);
            let (nq, hh) = fast_two_sum(p1, sum);
            push_nonzero(&mut h, hh);
            q = nq;
        }
        push_nonzero(&mut h, q);
        Expansion(h)
    }

    /// `e + f` (or `e − f` when `negate_f`): Shewchuk's
    /// FAST-EXPANSION-SUM with zero elimination, a merge of the two component
    /// lists by magnitude followed by one pass of exact two-sums (linear in the
    /// lengths). Exact for the strongly nonoverlapping expansions every
    /// operation here produces under round-to-nearest-even; long results are
    /// compressed.
    fn sum(e: &[f64], f: &[f64], negate_f: bool) -> Self {
        let sf = if negate_f { -1.0 } else { 1.0 };
        if f.is_empty() {
            return Expansion(Parts::from_slice(e));
        }
        if e.is_empty() {
            return Expansion(f.iter().map(|x| sf * x).collect());
        }
        if let ([a], [b]) = (e, f) {
            // Two doubles (differences of coordinates, the most common sum):
            // one two-sum.
            let (x, err) = two_sum(*a, sf * b);
            return Expansion(Expansion::pair(err, x));
        }
        let mut h = Parts::with_capacity(e.len() + f.len());
        let (mut i, mut j) = (0, 0);
        // The next component of the merge: the smaller in magnitude first
        // (Shewchuk's `(fnow > enow) == (fnow > -enow)` takes `e`).
        let next = |i: &mut usize, j: &mut usize| -> f64 {
            if *j >= f.len()
                || (*i < e.len() && {
                    let (en, fnow) = (e[*i], sf * f[*j]);
                    (fnow > en) == (fnow > -en)
                })
            {
                *i += 1;
                e[*i - 1]
            } else {
                *j += 1;
                sf * f[*j - 1]
            }
        };
        let mut q = next(&mut i, &mut j);
        let n = e.len() + f.len();
        if n > 1 {
            let x = next(&mut i, &mut j);
            let (qn, hh) = fast_two_sum(x, q);
            push_nonzero(&mut h, hh);
            q = qn;
            for _ in 2..n {
                let x = next(&mut i, &mut j);
                let (qn, hh) = two_sum(q, x);
                push_nonzero(&mut h, hh);
                q = qn;
            }
        }
        push_nonzero(&mut h, q);
        let acc = Expansion(h);
        if acc.0.len() > 16 { acc.compress() } else { acc }
    }

    /// The components of `lo + hi` for an exact pair (`|lo|` below half an
    /// ulp of `hi`, as two-sum and two-product give them), zeros left out.
    #[inline]
    fn pair(lo: f64, hi: f64) -> Parts {
        let mut p = Parts::new();
        push_nonzero(&mut p, lo);
        push_nonzero(&mut p, hi);
        p
    }

    /// Shewchuk's COMPRESS: the same value with (usually far) fewer components.
    fn compress(mut self) -> Self {
        let e = &mut self.0;
        if e.len() < 3 {
            return self;
        }
        let n = e.len();
        let mut h: Parts = smallvec::smallvec![0.0; n];
        let mut bottom = n - 1;
        let mut q = e[n - 1];
        for i in (0..n - 1).rev() {
            let (qn, lo) = fast_two_sum(q, e[i]);
            if lo != 0.0 {
                h[bottom] = qn;
                bottom -= 1;
                q = lo;
            } else {
                q = qn;
            }
        }
        let mut out = Parts::with_capacity(n - bottom);
        for &hv in &h[bottom + 1..] {
            let (qn, lo) = fast_two_sum(hv, q);
            push_nonzero(&mut out, lo);
            q = qn;
        }
        push_nonzero(&mut out, q);
        Expansion(out)
    }
}

impl Field for Expansion {
    fn from_f64(x: f64) -> Self {
        Expansion::from_f64(x)
    }
    fn add(&self, o: &Self) -> Self {
        Expansion::sum(&self.0, &o.0, false)
    }
    fn sub(&self, o: &Self) -> Self {
        Expansion::sum(&self.0, &o.0, true)
    }
    fn mul(&self, o: &Self) -> Self {
        if let ([a], [b]) = (&self.0[..], &o.0[..]) {
            let (x, y) = two_product(*a, *b);
            return Expansion(Expansion::pair(y, x));
        }
        let (big, small) = if self.0.len() >= o.0.len() { (self, o) } else { (o, self) };
        let mut acc = Expansion(Parts::new());
        for &c in &small.0 {
            acc = acc.add(&big.scale(c));
        }
        acc.compress()
    }
    fn neg(&self) -> Self {
        Expansion(self.0.iter().map(|x| -x).collect())
    }
    fn sign(&self) -> Option<Sign> {
        Some(match self.0.last() {
            None => Sign::Zero,
            Some(&x) if x > 0.0 => Sign::Positive,
            Some(_) => Sign::Negative,
        })
    }
    fn approx(&self) -> f64 {
        self.estimate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(x: f64) -> Expansion {
        Expansion::from_f64(x)
    }

    /// Shewchuk's GROW-EXPANSION, the reference for [`Expansion::sum`]: adds
    /// one double at a time (quadratic, independent of the merge).
    fn grow(h: &mut Parts, b: f64) {
        let mut q = b;
        let mut k = 0;
        for i in 0..h.len() {
            let (s, err) = two_sum(q, h[i]);
            if err != 0.0 {
                h[k] = err;
                k += 1;
            }
            q = s;
        }
        h.truncate(k);
        if q != 0.0 {
            h.push(q);
        }
    }

    /// `a − b` by growing `a` with every component of `−b`.
    fn grow_sub(a: &Expansion, b: &Expansion) -> Expansion {
        let mut h = a.0.clone();
        for &c in &b.0 {
            grow(&mut h, -c);
        }
        Expansion(h)
    }

    /// The merge sum is exact: on products and sums of random doubles of
    /// mixed scales (many of them cancelling), `(x + y) − x − y` and
    /// `(x − y) − x + y`, taken apart by the one-double-at-a-time reference,
    /// are zero, and signs of differences agree with the reference.
    #[test]
    fn merge_sum_matches_the_grow_reference() {
        // Mantissas in [−½, ½), exponents in [−30, 30).
        let mut uniform = crate::test_uniform(0x9e37_79b9_7f4a_7c15u64);
        let mut rnd = || {
            let m = 0.5 * uniform();
            let k = ((uniform() + 1.0) * 30.0) as i32 - 30;
            m * 2f64.powi(k)
        };
        let mut checked = 0;
        for _ in 0..3000 {
            let terms: Vec<Expansion> = (0..4).map(|_| e(rnd()).mul(&e(rnd())).add(&e(rnd()))).collect();
            let x = terms[0].mul(&terms[1]).add(&terms[2]);
            // Near-cancelling partner: the same value up to one small term.
            let y = if checked % 3 == 0 { x.neg().add(&e(rnd() * 1e-20)) } else { terms[3].mul(&terms[0]) };
            let s = x.add(&y);
            let d = x.sub(&y);
            assert_eq!(grow_sub(&grow_sub(&s, &x), &y).sign(), Some(Sign::Zero));
            assert_eq!(grow_sub(&grow_sub(&d, &x), &y.neg()).sign(), Some(Sign::Zero));
            assert_eq!(d.sign(), grow_sub(&x, &y).sign());
            for c in s.components().windows(2).chain(d.components().windows(2)) {
                assert!(c[0].abs() < c[1].abs(), "components in increasing magnitude: {c:?}");
            }
            assert!(s.components().iter().chain(d.components()).all(|c| *c != 0.0));
            // Two doubles: the one-two-sum and one-two-product paths.
            let (a, b) = (rnd(), if checked % 5 == 0 { 0.0 } else { rnd() });
            assert_eq!(grow_sub(&grow_sub(&e(a).add(&e(b)), &e(a)), &e(b)).sign(), Some(Sign::Zero));
            assert_eq!(grow_sub(&grow_sub(&e(a).sub(&e(b)), &e(a)), &e(-b)).sign(), Some(Sign::Zero));
            assert_eq!(grow_sub(&e(a).mul(&e(b)), &e(a).scale(b)).sign(), Some(Sign::Zero));
            checked += 1;
        }
        assert_eq!(checked, 3000);
    }

    #[test]
    fn cancellation_is_exact() {
        // (1e16 + 1) - 1e16 = 1, which plain f64 gets wrong.
        let a = e(1e16).add(&e(1.0));
        let b = a.sub(&e(1e16));
        assert_eq!(b.estimate(), 1.0);
        assert_eq!(b.sign(), Some(Sign::Positive));
        assert_eq!(a.sub(&a).sign(), Some(Sign::Zero));
    }

    #[test]
    fn products_are_exact() {
        // (1 + 2^-52)^2 - 1 - 2^-51 = 2^-104.
        let x = e(1.0 + f64::EPSILON);
        let sq = x.mul(&x);
        let r = sq.sub(&e(1.0)).sub(&e(2.0 * f64::EPSILON));
        assert_eq!(r.estimate(), f64::EPSILON * f64::EPSILON);
        let z = sq.sub(&sq);
        assert!(z.components().is_empty());
    }
}
