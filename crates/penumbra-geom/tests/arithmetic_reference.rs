//! The number types behind the predicates against big rationals: random
//! straight-line programs of sums, differences and products over doubles of
//! mixed magnitudes (with exact cancellations), evaluated in `Expansion`,
//! `Ball` and `Interval` and in `BigRational`. An expansion's components sum
//! exactly to the rational value; a ball and an interval contain it; every
//! sign any of them claims is the rational's sign.

use num_rational::BigRational;
use num_traits::{Signed, Zero};
use penumbra_geom::predicates::Ball;
use penumbra_geom::{Expansion, Field, Interval, Sign};
use proptest::prelude::*;

fn rational(x: f64) -> BigRational {
    BigRational::from_float(x).expect("finite")
}

fn sign_of(q: &BigRational) -> Sign {
    if q.is_zero() {
        Sign::Zero
    } else if q.is_positive() {
        Sign::Positive
    } else {
        Sign::Negative
    }
}

/// A program: the inputs, then ops `(kind, i, j)` each appending
/// `v[i] op v[j]` to the values (indices taken modulo the values so far).
#[derive(Clone, Debug)]
struct Program {
    inputs: Vec<f64>,
    ops: Vec<(u8, usize, usize)>,
}

fn run<T: Field>(p: &Program) -> Vec<T> {
    let mut v: Vec<T> = p.inputs.iter().map(|&x| T::from_f64(x)).collect();
    for &(k, i, j) in &p.ops {
        let (a, b) = (v[i % v.len()].clone(), v[j % v.len()].clone());
        v.push(match k % 3 {
            0 => a.add(&b),
            1 => a.sub(&b),
            _ => a.mul(&b),
        });
    }
    v
}

fn run_rational(p: &Program) -> Vec<BigRational> {
    let mut v: Vec<BigRational> = p.inputs.iter().map(|&x| rational(x)).collect();
    for &(k, i, j) in &p.ops {
        let (a, b) = (v[i % v.len()].clone(), v[j % v.len()].clone());
        v.push(match k % 3 {
            0 => a + b,
            1 => a - b,
            _ => a * b,
        });
    }
    v
}

/// Doubles of mixed magnitudes: a mantissa in [1, 2) times 2^e, e in
/// [-40, 40], either sign, some exactly zero, some the negation or a tiny
/// perturbation of an earlier one (so that sums cancel exactly or nearly).
fn inputs() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec((any::<u64>(), -40i32..40, 0u8..8), 2..7).prop_map(|raw| {
        let mut out: Vec<f64> = Vec::new();
        for (bits, e, kind) in raw {
            let mant = 1.0 + (bits >> 12) as f64 / (1u64 << 52) as f64;
            let x = mant * 2f64.powi(e) * if bits & 1 == 0 { 1.0 } else { -1.0 };
            let y = match (kind, out.last()) {
                (0, _) => 0.0,
                (1, Some(&p)) => -p,
                (2, Some(&p)) => p * (1.0 + f64::EPSILON),
                _ => x,
            };
            out.push(y);
        }
        out
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: penumbra_geom::testing::cases(512), ..ProptestConfig::default() })]

    #[test]
    fn number_types_agree_with_big_rationals(
        inputs in inputs(),
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<usize>()), 1..10),
    ) {
        let p = Program { inputs, ops };
        let exact = run_rational(&p);
        let exp: Vec<Expansion> = run(&p);
        let balls: Vec<Ball> = run(&p);
        let ivs: Vec<Interval> = run(&p);
        for (k, q) in exact.iter().enumerate() {
            // Products of products can leave the double range; the number
            // types are only used where they stay in it.
            let out_of_range = q.abs() > rational(1e200) || (!q.is_zero() && q.abs() < rational(1e-200));
            if out_of_range {
                continue;
            }
            let sum = exp[k].components().iter().fold(BigRational::zero(), |s, &c| s + rational(c));
            prop_assert_eq!(&sum, q, "expansion value {}", k);
            prop_assert_eq!(exp[k].sign(), Some(sign_of(q)), "expansion sign {}", k);
            let b = balls[k];
            if b.m.is_finite() && b.r.is_finite() {
                prop_assert!(rational(b.m) + rational(b.r) >= *q, "ball high {}: {:?}", k, b);
                prop_assert!(rational(b.m) - rational(b.r) <= *q, "ball low {}: {:?}", k, b);
            }
            if let Some(s) = b.sign() {
                prop_assert_eq!(s, sign_of(q), "ball sign {}: {:?}", k, b);
            }
            let iv = ivs[k];
            if iv.lo.is_finite() && iv.hi.is_finite() {
                prop_assert!(rational(iv.lo) <= *q && *q <= rational(iv.hi), "interval {}: {:?}", k, iv);
            }
            if let Some(s) = iv.sign() {
                prop_assert_eq!(s, sign_of(q), "interval sign {}: {:?}", k, iv);
            }
        }
    }
}
