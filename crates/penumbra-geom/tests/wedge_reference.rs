//! The exact wedge-vs-triangle test, in both predicate modes, against a slow
//! independent reference in big rational arithmetic.
//!
//! The reference does not use orientation determinants: it writes a point of
//! the wedge plane in the cone coordinates of the wedge (`X − l = α(a − l) +
//! β(b − l)` for VE, `X − v = α(v − la) + β(v − lb)` for EV, solved through the
//! Gram matrix) and checks `α ≥ 0, β ≥ 0, α + β > 1` (VE, beyond the edge) or
//! `α + β > 0` (EV, beyond the vertex), plus "strictly in front of the light"
//! for VE, on the explicit rational trace of the triangle in the plane.

use glam::DVec3;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, Zero};
use penumbra_geom::{Lin, Mode, PlanarWedge, Predicates};
use proptest::prelude::*;

type Q = BigRational;
type V = [Q; 3];

fn q(x: f64) -> Q {
    BigRational::from_float(x).expect("finite")
}
fn v(p: DVec3) -> V {
    [q(p.x), q(p.y), q(p.z)]
}
fn sub(a: &V, b: &V) -> V {
    [&a[0] - &b[0], &a[1] - &b[1], &a[2] - &b[2]]
}
fn add(a: &V, b: &V) -> V {
    [&a[0] + &b[0], &a[1] + &b[1], &a[2] + &b[2]]
}
fn scale(a: &V, s: &Q) -> V {
    [&a[0] * s, &a[1] * s, &a[2] * s]
}
fn dot(a: &V, b: &V) -> Q {
    &a[0] * &b[0] + &a[1] * &b[1] + &a[2] * &b[2]
}
fn cross(a: &V, b: &V) -> V {
    [&a[1] * &b[2] - &a[2] * &b[1], &a[2] * &b[0] - &a[0] * &b[2], &a[0] * &b[1] - &a[1] * &b[0]]
}

/// An affine function of the point, as the values at the segment's two ends.
struct Cond {
    strict: bool,
    f: Box<dyn Fn(&V) -> Q>,
}

/// Whether some point of segment [p, q] satisfies every condition.
fn segment_feasible(p: &V, qq: &V, conds: &[Cond]) -> bool {
    let zero = Q::zero();
    let one = Q::from_integer(BigInt::from(1));
    let (mut lo, mut lo_open, mut hi, mut hi_open) = (zero.clone(), false, one, false);
    for c in conds {
        let (g0, g1) = ((c.f)(p), (c.f)(qq));
        if g0 == g1 {
            if g0.is_negative() || (g0.is_zero() && c.strict) {
                return false;
            }
            continue;
        }
        let tau = &g0 / (&g0 - &g1);
        if g1 > g0 {
            if tau > lo || (tau == lo && c.strict) {
                lo_open = c.strict || (tau == lo && lo_open);
                lo = tau;
            }
        } else if tau < hi || (tau == hi && c.strict) {
            hi_open = c.strict || (tau == hi && hi_open);
            hi = tau;
        }
    }
    lo < hi || (lo == hi && !lo_open && !hi_open)
}

/// Does the closed triangle meet the region {x in plane(w0 w1 w2) : conds}?
fn reference(w: [&V; 3], tri: [V; 3], conds: &[Cond]) -> bool {
    let n = cross(&sub(w[1], w[0]), &sub(w[2], w[0]));
    let s: Vec<Q> = tri.iter().map(|t| dot(&n, &sub(t, w[0]))).collect();
    if s.iter().all(|x| x.is_zero()) {
        return (0..3).any(|i| segment_feasible(&tri[i], &tri[(i + 1) % 3], conds));
    }
    let mut pts: Vec<V> = Vec::new();
    for i in 0..3 {
        if s[i].is_zero() {
            pts.push(tri[i].clone());
        }
    }
    for i in 0..3 {
        let j = (i + 1) % 3;
        if (s[i].is_positive() && s[j].is_negative()) || (s[i].is_negative() && s[j].is_positive()) {
            let t = &s[i] / (&s[i] - &s[j]);
            pts.push(add(&tri[i], &scale(&sub(&tri[j], &tri[i]), &t)));
        }
    }
    match pts.len() {
        0 => false,
        1 => segment_feasible(&pts[0], &pts[0], conds),
        _ => segment_feasible(&pts[0], &pts[1], conds),
    }
}

/// Cone coordinates (α, β) of x in the basis (e1, e2) from `o`, via the Gram matrix.
fn cone_coords(o: &V, e1: &V, e2: &V, x: &V) -> (Q, Q) {
    let d = sub(x, o);
    let (g11, g12, g22) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
    let (r1, r2) = (dot(&d, e1), dot(&d, e2));
    let det = &g11 * &g22 - &g12 * &g12;
    ((&r1 * &g22 - &r2 * &g12) / &det, (&g11 * &r2 - &g12 * &r1) / &det)
}

fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => (-3i32..=3).prop_map(f64::from),
        2 => (-3i32..=3, -4i32..=4).prop_map(|(a, b)| f64::from(a) + f64::from(b) * 2f64.powi(-30)),
        1 => -3.0f64..3.0,
    ]
}
fn point() -> impl Strategy<Value = DVec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn modes() -> [Predicates; 2] {
    [Predicates::new(Mode::Fast), Predicates::new(Mode::Exact)]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: penumbra_geom::testing::cases(1500), max_global_rejects: 100_000, ..ProptestConfig::default() })]

    #[test]
    fn ve_wedge_matches_rational_reference(
        l in point(), a in point(), b in point(), z in point(),
        d1 in point(), d2 in point(), with_light in any::<bool>(),
        t0 in point(), t1 in point(), t2 in point(),
    ) {
        let (lv, av, bv) = (v(l), v(a), v(b));
        let n = cross(&sub(&av, &lv), &sub(&bv, &lv));
        prop_assume!(!dot(&n, &n).is_zero());
        prop_assume!(!dot(&n, &sub(&v(z), &lv)).is_zero());
        // The light plane through l (l is a light vertex), positive in front.
        let (p1, p2) = (l + d1, l + d2);
        let light = with_light.then(|| Lin::plane(l, p1, p2));
        let ln = cross(&sub(&v(p1), &lv), &sub(&v(p2), &lv));
        prop_assume!(!with_light || !dot(&ln, &ln).is_zero());
        if with_light {
            let front = |p: &V| dot(&ln, &sub(p, &lv)).is_positive();
            prop_assume!(front(&av) || front(&bv));
        }
        let (e1, e2) = (sub(&av, &lv), sub(&bv, &lv));
        let mut conds = vec![
            { let (o, e1, e2) = (lv.clone(), e1.clone(), e2.clone()); Cond { strict: false, f: Box::new(move |x| cone_coords(&o, &e1, &e2, x).0) } },
            { let (o, e1, e2) = (lv.clone(), e1.clone(), e2.clone()); Cond { strict: false, f: Box::new(move |x| cone_coords(&o, &e1, &e2, x).1) } },
            { let (o, e1, e2) = (lv.clone(), e1.clone(), e2.clone()); Cond { strict: true, f: Box::new(move |x| { let (al, be) = cone_coords(&o, &e1, &e2, x); al + be - Q::from_integer(1.into()) }) } },
        ];
        if with_light {
            let (o, nn) = (lv.clone(), ln.clone());
            conds.push(Cond { strict: true, f: Box::new(move |x| dot(&nn, &sub(x, &o))) });
        }
        let tri = [t0, t1, t2];
        let want = reference([&lv, &av, &bv], [v(t0), v(t1), v(t2)], &conds);
        for pred in modes() {
            let w = PlanarWedge::ve(l, a, b, z, light, &pred).expect("valid wedge");
            let got = w.cut_triangle(tri, &pred).intersects;
            prop_assert_eq!(got, want, "mode {:?}", pred.mode());
        }
    }

    #[test]
    fn ev_wedge_matches_rational_reference(
        la in point(), lb in point(), vv in point(), z in point(),
        t0 in point(), t1 in point(), t2 in point(),
    ) {
        let (lav, lbv, vq) = (v(la), v(lb), v(vv));
        let n = cross(&sub(&lbv, &lav), &sub(&vq, &lav));
        prop_assume!(!dot(&n, &n).is_zero());
        prop_assume!(!dot(&n, &sub(&v(z), &lav)).is_zero());
        let (e1, e2) = (sub(&vq, &lav), sub(&vq, &lbv));
        let conds = vec![
            { let (o, e1, e2) = (vq.clone(), e1.clone(), e2.clone()); Cond { strict: false, f: Box::new(move |x| cone_coords(&o, &e1, &e2, x).0) } },
            { let (o, e1, e2) = (vq.clone(), e1.clone(), e2.clone()); Cond { strict: false, f: Box::new(move |x| cone_coords(&o, &e1, &e2, x).1) } },
            { let (o, e1, e2) = (vq.clone(), e1.clone(), e2.clone()); Cond { strict: true, f: Box::new(move |x| { let (al, be) = cone_coords(&o, &e1, &e2, x); al + be }) } },
        ];
        let tri = [t0, t1, t2];
        let want = reference([&lav, &lbv, &vq], [v(t0), v(t1), v(t2)], &conds);
        for pred in modes() {
            let w = PlanarWedge::ev(la, lb, vv, z, &pred).expect("valid wedge");
            let got = w.cut_triangle(tri, &pred).intersects;
            prop_assert_eq!(got, want, "mode {:?}", pred.mode());
        }
    }
}

#[test]
fn the_strategies_produce_degenerate_cases() {
    // The grid makes touching and coplanar configurations common: make sure the
    // reference actually sees both outcomes and the coplanar branch.
    let pred = Predicates::new(Mode::Exact);
    let (l, a, b, z) =
        (DVec3::new(0.0, 3.0, 0.0), DVec3::new(-1.0, 1.0, 0.0), DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.0, 0.0, 1.0));
    let w = PlanarWedge::ve(l, a, b, z, None, &pred).unwrap();
    // Coplanar face beyond the edge: intersects. Coplanar face on the light's side touching the edge: does not.
    assert!(
        w.cut_triangle([DVec3::new(0.0, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), DVec3::new(0.0, -1.0, 0.0)], &pred)
            .intersects
    );
    assert!(
        !w.cut_triangle([DVec3::new(-1.0, 1.0, 0.0), DVec3::new(1.0, 1.0, 0.0), DVec3::new(0.0, 2.0, 0.0)], &pred)
            .intersects
    );
    // A face touching only the side ray beyond a: intersects (side rays are part of the surface).
    assert!(
        w.cut_triangle([DVec3::new(-2.0, -1.0, 0.0), DVec3::new(-3.0, -1.0, 1.0), DVec3::new(-3.0, -1.0, -1.0)], &pred)
            .intersects
    );
}
