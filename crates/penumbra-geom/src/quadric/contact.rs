//! Exact contact of a closed face with a quadric or fan surface — what
//! `faces_intersected` counts for EEE and EEEn (DESIGN §9): the closed
//! triangle meets the surface beyond the farthest scene edge, the end lines of
//! a closed parameter interval included, no tolerance taking part.
//!
//! Points are homogeneous (`x / w`) with coordinates that are polynomials in
//! the input and in the parameter (a double, the exact root of one of the
//! surface's affine conditions, [`End`], or the parameter itself, [`Poly`]);
//! every decision is a sign of
//! such a polynomial, evaluated in a [`Field`]: double-double balls
//! ([`DdBall`]) first, and when they cannot tell, exact dyadic numbers
//! ([`Rational`]) — the polynomials reach degree 30 in the input, where
//! floating-point expansions would underflow (their exactness needs every
//! partial product's bits above 2⁻¹⁰⁷⁴). The filter is a double-double one
//! because the signs are often exact zeros of products of input doubles (a
//! face vertex on a fan's side, an edge parallel to it), which a double ball
//! stops recognising after one inexact product, and because it signs values
//! small next to their terms at degree 30.
//!
//! * **One critical line** ([`QuadricLines::meets_at`]; over a whole interval,
//!   [`QuadricLines::meets_over`]): the line through the
//!   far edge's hit `F` and a second point `G` of it meets the closed face
//!   beyond `F` when the three side products with the face's edges agree
//!   (zeros allowed) and the hit `X` satisfies `(h(X) − h(F)) h(F) > 0` for
//!   the light form `h`, which vanishes at the line's light point; a line in
//!   the face's plane meets it when the open ray beyond `F` meets the closed
//!   triangle, decided in the plane ([`feasible`]).
//! * **A planar fan** ([`FanRegion::meets`]): the surface beyond the far
//!   feature is a convex region of the fan's plane (two closed sides through
//!   the apex, and the open side beyond the far edge's line, or the apex
//!   removed when the apex is farthest); a face meets it when its part in the
//!   plane (the whole face, an edge, a chord or a vertex) does. Exact for every
//!   face, with no sampling.

use crate::eee::{EeeInput, FanPlane, FanValues, h_form, parallel_in, values_at_pair};
use crate::eeen::EeenInput;
use crate::exact::Lin;
use crate::predicates::{Ball, DdBall, Expansion, Field, Predicates, Rational, Sign, V3, cross, diff, dot};
use glam::DVec3;
use std::cell::OnceCell;

/// A homogeneous point `x / w` (`w ≠ 0`).
#[derive(Clone, Debug)]
pub(crate) struct H<T> {
    x: V3<T>,
    w: T,
}

fn add3<T: Field>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [a[0].add(&b[0]), a[1].add(&b[1]), a[2].add(&b[2])]
}

fn sub3<T: Field>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [a[0].sub(&b[0]), a[1].sub(&b[1]), a[2].sub(&b[2])]
}

fn scale3<T: Field>(s: &T, a: &V3<T>) -> V3<T> {
    [s.mul(&a[0]), s.mul(&a[1]), s.mul(&a[2])]
}

fn pt<T: Field>(p: DVec3) -> V3<T> {
    [T::from_f64(p.x), T::from_f64(p.y), T::from_f64(p.z)]
}

impl<T: Field> H<T> {
    /// An input point.
    pub(crate) fn at(p: DVec3) -> Self {
        H { x: pt(p), w: T::from_f64(1.0) }
    }

    /// `a + t (b − a)` for the exact parameter `t`.
    fn lerp(a: DVec3, b: DVec3, t: &Ratio<T>) -> Self {
        // (d − n) a + n b over d.
        let dn = t.d.sub(&t.n);
        H { x: add3(&scale3(&dn, &pt(a)), &scale3(&t.n, &pt(b))), w: t.d.clone() }
    }

    /// The point of the line `(p, q)` where a form with values `hp`, `hq`
    /// (each times its point's weight) vanishes: `hq p − hp q`.
    fn cross(p: &H<T>, q: &H<T>, hp: &T, hq: &T) -> Self {
        H { x: sub3(&scale3(hq, &p.x), &scale3(hp, &q.x)), w: hq.mul(&p.w).sub(&hp.mul(&q.w)) }
    }

    /// `x − w d` (the vector to the input point `d`, times `w`).
    fn minus(&self, d: DVec3) -> V3<T> {
        sub3(&self.x, &scale3(&self.w, &pt(d)))
    }
}

/// `orient3d(a, b, c, d) · w_a · w_b` for homogeneous `a`, `b`.
fn orient_hh<T: Field>(a: &H<T>, b: &H<T>, c: DVec3, d: DVec3) -> T {
    // orient3d(a, b, c, d) = −det[a − d, b − d, c − d].
    dot(&a.minus(d), &cross(&b.minus(d), &diff::<T>(c, d))).neg()
}

/// The affine form `l` at a homogeneous point, times its weight.
fn lin_h<T: Field>(l: &Lin, x: &H<T>) -> T {
    let n = l.normal_in::<T>();
    dot(&n, &x.minus(l.p))
}

/// An exact parameter `n / d` with `d > 0`.
#[derive(Clone, Debug)]
pub(crate) struct Ratio<T> {
    n: T,
    d: T,
}

impl<T: Field> Ratio<T> {
    fn of(t: f64) -> Self {
        Ratio { n: T::from_f64(t), d: T::from_f64(1.0) }
    }

    /// The root `f0 / (f0 − f1)` of the affine function with values `f0` at
    /// 0 and `f1` at 1; `None` when undecided or constant.
    fn root(f0: &T, f1: &T) -> Option<Self> {
        let d = f0.sub(f1);
        match d.sign()? {
            Sign::Zero => None,
            Sign::Positive => Some(Ratio { n: f0.clone(), d }),
            Sign::Negative => Some(Ratio { n: f0.neg(), d: d.neg() }),
        }
    }
}

/// An end of a valid parameter interval as [`crate::EeeInterval::ends`]
/// gives it: a double that is the end (0, 1, or an end known only in
/// floating point), or the root of one of the surface's affine conditions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum End {
    /// This double.
    At(f64),
    /// The exact root of affine condition `k` (the surface's numbering).
    Root(u32),
}

/// The exact critical lines of a quadric surface (EEE or EEEn, not a fan).
#[derive(Clone, Copy, Debug)]
pub enum QuadricLines<'a> {
    /// EEE: the parameter on the light edge.
    Eee(EeeInput<'a>),
    /// EEEn: the parameter on `edges[0]`; far index 0, 1 for `edges[1]`,
    /// `edges[2]`, 2 for the parameter edge.
    Eeen(EeenInput<'a>),
}

impl QuadricLines<'_> {
    fn eee(&self) -> EeeInput<'_> {
        match self {
            QuadricLines::Eee(i) => *i,
            QuadricLines::Eeen(i) => i.as_eee(),
        }
    }

    /// The light form: zero at every line's light point.
    fn light_form(&self) -> Lin {
        match self {
            QuadricLines::Eee(i) => h_form(i),
            QuadricLines::Eeen(i) => i.light_plane,
        }
    }

    /// The input point every line at the root of affine condition `k`
    /// passes through, when that condition places a scene edge's hit at one
    /// of its endpoints.
    pub fn end_vertex(&self, k: u32) -> Option<DVec3> {
        let e = self.eee();
        (0..2).find_map(|i| crate::eee::EDGE[i].endpoint(k as usize).map(|end| e.edges[i][end]))
    }

    fn ratio<T: Field>(&self, e: End, values: &(Vec<T>, Vec<T>)) -> Option<Ratio<T>> {
        match e {
            End::At(t) => Some(Ratio::of(t)),
            End::Root(k) => {
                let k = k as usize;
                Ratio::root(values.0.get(k)?, values.1.get(k)?)
            }
        }
    }

    /// The far edge's hit `F` and another point `G` of the line at `t`.
    fn line<T: Field>(&self, t: &Ratio<T>, far: usize) -> (H<T>, H<T>) {
        let e = self.eee();
        let q = H::lerp(e.light_edge[0], e.light_edge[1], t);
        // line(e_i) ∩ plane(q, e_j).
        let hit = |i: usize| {
            let [a, b] = e.edges[i];
            let [aj, bj] = e.edges[1 - i];
            let (pa, pb) = (H::at(a), H::at(b));
            let qa = H::at(aj);
            H::cross(&pa, &pb, &orient_hh(&q, &qa, bj, a), &orient_hh(&q, &qa, bj, b))
        };
        match far {
            2 => {
                let x = hit(0);
                (q, x)
            }
            i => (hit(i), q),
        }
    }

    /// The surface's affine values (at parameters 0 and 1) when an end is
    /// one of their roots.
    fn end_values<T: Field>(&self, ends: [End; 2]) -> (Vec<T>, Vec<T>) {
        match (self, ends) {
            (_, [End::At(_), End::At(_)]) => (Vec::new(), Vec::new()),
            (QuadricLines::Eee(i), _) => {
                let (mut v0, mut v1) = (Vec::new(), Vec::new());
                values_at_pair::<T>(i, &h_form(i), i.light_edge, &mut v0, &mut v1);
                (v0, v1)
            }
            (QuadricLines::Eeen(i), _) => crate::eeen::affine_values::<T>(i),
        }
    }

    /// The exact ends as ratios (`None` when undecided in `T`).
    fn end_ratios<T: Field>(&self, ends: [End; 2]) -> Option<[Ratio<T>; 2]> {
        let values = self.end_values::<T>(ends);
        Some([self.ratio(ends[0], &values)?, self.ratio(ends[1], &values)?])
    }

    /// The polynomials of [`ContactPolys`] for the face `tri`.
    fn contact_polys<T: Field>(&self, far: usize, tri: &[DVec3; 3]) -> Option<ContactPolys<T>> {
        let p = self.line_polys::<T>(far).face(tri);
        let mut deg = [0u8; 10];
        for k in 0..10 {
            deg[k] = trimmed(&p[k])?;
        }
        Some(ContactPolys { p, deg })
    }

    /// The critical line as polynomials in the parameter, for any face.
    fn line_polys<T: Field>(&self, far: usize) -> LinePolys<T> {
        let one = Poly::<T>::from_f64(1.0);
        let (f, g) = self.line::<Poly<T>>(&Ratio { n: Poly::t(), d: one }, far);
        let h = self.light_form();
        let (hf, hg) = (lin_h(&h, &f), lin_h(&h, &g));
        let toward = hf.mul(&g.w).sub(&hg.mul(&f.w));
        // Plücker coordinates: w_F w_G (G − F) and w_F w_G (F × G).
        let u = sub3(&scale3(&f.w, &g.x), &scale3(&g.w, &f.x));
        let v = cross(&f.x, &g.x);
        LinePolys { f, g, hf, toward, u, v }
    }

    /// The critical line in double balls, for [`RangePolys::of`].
    pub fn line_balls(&self, far: usize) -> LineBalls {
        LineBalls(self.line_polys::<Ball>(far))
    }

    /// Whether the closed face meets the surface over the whole closed
    /// interval `ends`, exactly: the contact conditions are signs of
    /// polynomials of degree ≤ 2 in the parameter, constant between their
    /// real roots, so the test at every root in the interval, at its ends,
    /// and just above each of them (the open cells) decides it — at real
    /// algebraic numbers of degree 2, with no sampling at doubles.
    fn interval_meets_in<T: Field>(&self, ends: [End; 2], far: usize, tri: &[DVec3; 3]) -> Option<bool> {
        let r = self.end_ratios::<T>(ends)?;
        let (xa, xb) = (Alg::of_ratio(&r[0]), Alg::of_ratio(&r[1]));
        match xa.cmp_ratio(&r[1])? {
            Sign::Positive => return Some(false),
            Sign::Zero => return self.point_meets(&r[0], far, tri),
            Sign::Negative => {}
        }
        let cp = self.contact_polys::<T>(far, tri)?;
        let zero_at = [0, 1].map(|j| self.structural_zeros(ends[j], far, tri));
        // The critical points: the ends, and the roots inside, each with the
        // polynomials known to vanish there and their signs just above.
        struct Pt<T> {
            x: Alg<T>,
            zero: [Option<Sign>; 10],
        }
        let mut pts: Vec<Pt<T>> = vec![Pt { x: xa, zero: [None; 10] }, Pt { x: xb, zero: [None; 10] }];
        let mut rs = Vec::new();
        for k in 0..10 {
            let (p, deg) = (&cp.p[k].c, cp.deg[k]);
            let z = [zero_at[0][k], zero_at[1][k]];
            if (z[0] || z[1]) && deg >= 1 {
                // A root at an end, known from the structure (the end line
                // passes through a vertex of the face): deflated, the other
                // root is rational.
                let s_lead = p[deg as usize].sign()?;
                if deg == 1 {
                    for j in 0..2 {
                        if z[j] {
                            pts[j].zero[k] = Some(s_lead);
                        }
                    }
                    continue;
                }
                if z[0] && z[1] {
                    // The two roots are the ends: between them, the sign
                    // opposite to p2's.
                    pts[0].zero[k] = Some(s_lead.flip());
                    pts[1].zero[k] = Some(s_lead);
                    continue;
                }
                let j = if z[0] { 0 } else { 1 };
                let (n, d) = (&r[j].n, &r[j].d);
                // Sum of the roots −p1/p2: the other is −(p1 d + p2 n)/(p2 d).
                let num = p[1].mul(d).add(&p[2].mul(n)).neg();
                let den = p[2].mul(d);
                let (num, den) = if den.sign()? == Sign::Negative { (num.neg(), den.neg()) } else { (num, den) };
                let other = Alg { a: num, b: T::from_f64(0.0), c: den, d: T::from_f64(0.0) };
                let order = other.cmp_ratio(&r[j])?;
                // Above the larger root: p2's sign; between: the opposite.
                let (above_end, above_other) = match order {
                    Sign::Positive => (s_lead.flip(), s_lead),
                    Sign::Negative => (s_lead, s_lead.flip()),
                    Sign::Zero => (s_lead, s_lead),
                };
                pts[j].zero[k] = Some(above_end);
                if !order.is_zero()
                    && other.cmp_ratio(&r[0])? == Sign::Positive
                    && other.cmp_ratio(&r[1])? == Sign::Negative
                {
                    let mut zero = [None; 10];
                    zero[k] = Some(above_other);
                    pts.push(Pt { x: other, zero });
                }
                continue;
            }
            rs.clear();
            roots(p, deg, &mut rs)?;
            for (x, above) in rs.drain(..) {
                if x.cmp_ratio(&r[0])? == Sign::Positive && x.cmp_ratio(&r[1])? == Sign::Negative {
                    let mut zero = [None; 10];
                    zero[k] = Some(above);
                    pts.push(Pt { x, zero });
                }
            }
        }
        for (i, Pt { x, zero }) in pts.iter().enumerate() {
            let mut at = [Sign::Zero; 10];
            for k in 0..10 {
                if zero[k].is_none() {
                    at[k] = x.sign_of(&cp.p[k].c, cp.deg[k])?;
                }
            }
            match meets_by_signs(&at) {
                Some(true) => return Some(true),
                Some(false) => {}
                // In the plane: where two affine values vanish, a rational
                // parameter (its copy as a root of the affine value is
                // tested; an irrational copy of it is skipped).
                None => {
                    if x.b.sign()?.is_zero() && self.point_meets(&Ratio { n: x.a.clone(), d: x.c.clone() }, far, tri)? {
                        return Some(true);
                    }
                }
            }
            if i == 1 {
                // The upper end: no cell above it in the interval.
                continue;
            }
            let mut right = [Sign::Zero; 10];
            for k in 0..10 {
                right[k] = match zero[k] {
                    Some(above) => above,
                    // Non-zero here: the same sign just above.
                    None if !at[k].is_zero() => at[k],
                    None => x.sign_right_of(&cp.p[k].c, cp.deg[k])?,
                };
            }
            // (A cell where both affine values vanish identically is a face
            // lying in the surface's plane: only a degenerate EEE surface
            // whose lines all pass through one point — edges crossing, or an
            // edge parallel to the light edge — is planar. Its open cells are
            // not decided here; callers decide such faces by the plane region
            // of its lines instead, `FanLines::EeePoint`.)
            if meets_by_signs(&right) == Some(true) {
                return Some(true);
            }
        }
        Some(false)
    }

    /// The contact polynomials known to vanish at the end `e` from the
    /// structure alone: where the end line passes through an input vertex
    /// `v` of the face (an endpoint of a scene edge), the side products of
    /// the face's edges through `v`, and the far hit's value on the face's
    /// plane when `v` is the far edge's endpoint (then the far hit).
    fn structural_zeros(&self, e: End, far: usize, tri: &[DVec3; 3]) -> [bool; 10] {
        let mut z = [false; 10];
        let End::Root(k) = e else { return z };
        let Some(v) = self.end_vertex(k) else { return z };
        if !tri.contains(&v) {
            return z;
        }
        for j in 0..3 {
            if tri[j] == v || tri[(j + 1) % 3] == v {
                z[SIDE + j] = true;
            }
        }
        let inp = self.eee();
        let far_seg = if far < 2 { inp.edges[far] } else { inp.light_edge };
        if far_seg.contains(&v) {
            z[DF] = true;
        }
        z
    }

    /// [`ray_meets_triangle`] for the line at the exact rational parameter `t`.
    fn point_meets<T: Field>(&self, t: &Ratio<T>, far: usize, tri: &[DVec3; 3]) -> Option<bool> {
        let (f, g) = self.line(t, far);
        ray_meets_triangle(&f, &g, &self.light_form(), tri)
    }

    /// Whether the closed triangle `tri` meets the surface over the closed
    /// interval between the exact ends `ends`, beyond its far edge `far`
    /// (exactly; see `interval_meets_in`).
    pub fn meets_over(&self, ends: [End; 2], far: usize, tri: &[DVec3; 3], pred: &Predicates) -> bool {
        pred.decide(
            || self.interval_meets_in::<DdBall>(ends, far, tri),
            || self.interval_meets_in::<Rational>(ends, far, tri),
        )
    }

    /// Whether the exact interval between `ends` lies in `[lo, hi]`.
    pub fn within(&self, ends: [End; 2], lo: f64, hi: f64, pred: &Predicates) -> bool {
        pred.decide(|| self.within_in::<DdBall>(ends, lo, hi), || self.within_in::<Rational>(ends, lo, hi))
    }

    /// Whether `[lo, hi]` lies in the exact interval between `ends` (with
    /// `lo = hi`: whether a double lies in it; a line sampled at a double near
    /// an end of a narrow interval may lie just outside it, off the surface).
    pub fn covers(&self, ends: [End; 2], lo: f64, hi: f64, pred: &Predicates) -> bool {
        pred.decide(|| self.covers_in::<DdBall>(ends, lo, hi), || self.covers_in::<Rational>(ends, lo, hi))
    }

    fn covers_in<T: Field>(&self, ends: [End; 2], lo: f64, hi: f64) -> Option<bool> {
        let [a, b] = self.end_ratios::<T>(ends)?;
        // n/d ≤ lo ⟺ n − lo d ≤ 0; hi ≤ n/d ⟺ n − hi d ≥ 0.
        let lo_ok = a.n.sub(&T::from_f64(lo).mul(&a.d)).sign()? != Sign::Positive;
        let hi_ok = b.n.sub(&T::from_f64(hi).mul(&b.d)).sign()? != Sign::Negative;
        Some(lo_ok && hi_ok)
    }

    fn within_in<T: Field>(&self, ends: [End; 2], lo: f64, hi: f64) -> Option<bool> {
        let [a, b] = self.end_ratios::<T>(ends)?;
        // lo ≤ n/d ⟺ lo d − n ≤ 0.
        let lo_ok = T::from_f64(lo).mul(&a.d).sub(&a.n).sign()? != Sign::Positive;
        let hi_ok = T::from_f64(hi).mul(&b.d).sub(&b.n).sign()? != Sign::Negative;
        Some(lo_ok && hi_ok)
    }

    /// Whether the closed triangle `tri` meets the critical line at the
    /// double `t` beyond its far edge `far` (exactly; whether `t` lies in a
    /// valid interval is the caller's: [`QuadricLines::covers`]).
    pub fn meets_at(&self, t: f64, far: usize, tri: &[DVec3; 3], pred: &Predicates) -> bool {
        pred.decide(
            || self.point_meets::<DdBall>(&Ratio::of(t), far, tri),
            || self.point_meets::<Rational>(&Ratio::of(t), far, tri),
        )
    }
}

/// A polynomial of degree at most 2 in the parameter `t` (coefficients
/// low degree first): the ring the critical line's homogeneous coordinates
/// live in. Every expression of [`ray_meets_triangle`] is of degree at most
/// 2 in `t` (the line's two points are affine in `t`), so the products the
/// contact test forms never exceed it; a product that would is a logic error.
#[derive(Clone, Debug)]
pub(crate) struct Poly<T> {
    c: [T; 3],
    deg: u8,
}

impl<T: Field> Poly<T> {
    fn t() -> Self {
        Poly { c: [T::from_f64(0.0), T::from_f64(1.0), T::from_f64(0.0)], deg: 1 }
    }
}

impl<T: Field> Field for Poly<T> {
    fn from_f64(x: f64) -> Self {
        Poly { c: [T::from_f64(x), T::from_f64(0.0), T::from_f64(0.0)], deg: 0 }
    }
    fn add(&self, o: &Self) -> Self {
        Poly { c: [0, 1, 2].map(|k| self.c[k].add(&o.c[k])), deg: self.deg.max(o.deg) }
    }
    fn sub(&self, o: &Self) -> Self {
        Poly { c: [0, 1, 2].map(|k| self.c[k].sub(&o.c[k])), deg: self.deg.max(o.deg) }
    }
    fn mul(&self, o: &Self) -> Self {
        let deg = self.deg + o.deg;
        assert!(deg <= 2, "the contact polynomials are of degree at most 2 in the parameter");
        let (a, b) = (&self.c, &o.c);
        let c0 = a[0].mul(&b[0]);
        let c1 = if deg >= 1 { a[0].mul(&b[1]).add(&a[1].mul(&b[0])) } else { T::from_f64(0.0) };
        let c2 = if deg >= 2 { a[0].mul(&b[2]).add(&a[1].mul(&b[1])).add(&a[2].mul(&b[0])) } else { T::from_f64(0.0) };
        Poly { c: [c0, c1, c2], deg }
    }
    fn neg(&self) -> Self {
        Poly { c: [0, 1, 2].map(|k| self.c[k].neg()), deg: self.deg }
    }
    /// Polynomials are not signed as numbers: the callers evaluate them.
    fn sign(&self) -> Option<Sign> {
        None
    }
    fn approx(&self) -> f64 {
        self.c[0].approx()
    }
}

/// The sign of `A + B √d` (`d ≥ 0`).
fn sign_rad<T: Field>(a: &T, b: &T, d: &T) -> Option<Sign> {
    let (sa, sb, sd) = (a.sign()?, b.sign()?, d.sign()?);
    if sb.is_zero() || sd.is_zero() {
        return Some(sa);
    }
    if sa.is_zero() || sa == sb {
        return Some(sb);
    }
    // Opposite signs: the larger of A² and B² d wins.
    Some(match a.mul(a).sub(&b.mul(b).mul(d)).sign()? {
        Sign::Positive => sa,
        Sign::Negative => sb,
        Sign::Zero => Sign::Zero,
    })
}

/// A real algebraic number `(a + b √d) / c` with `c > 0`, `d ≥ 0` (a
/// rational one has `b = 0`).
#[derive(Clone, Debug)]
struct Alg<T> {
    a: T,
    b: T,
    c: T,
    d: T,
}

impl<T: Field> Alg<T> {
    fn of_ratio(r: &Ratio<T>) -> Self {
        Alg { a: r.n.clone(), b: T::from_f64(0.0), c: r.d.clone(), d: T::from_f64(0.0) }
    }

    /// The sign of `self − n / m` (`m > 0`).
    fn cmp_ratio(&self, r: &Ratio<T>) -> Option<Sign> {
        sign_rad(&r.d.mul(&self.a).sub(&self.c.mul(&r.n)), &r.d.mul(&self.b), &self.d)
    }

    /// The sign of the polynomial `p` (trimmed to degree `deg`) here.
    fn sign_of(&self, p: &[T; 3], deg: u8) -> Option<Sign> {
        if deg == 0 {
            return p[0].sign();
        }
        // c² p(x) = [p0 c² + p1 c a + p2 (a² + b² d)] + [p1 c b + 2 p2 a b] √d.
        let (a, b, c, d) = (&self.a, &self.b, &self.c, &self.d);
        let mut big_a = p[0].mul(c).mul(c).add(&p[1].mul(c).mul(a));
        let mut big_b = p[1].mul(c).mul(b);
        if deg == 2 {
            big_a = big_a.add(&p[2].mul(&a.mul(a).add(&b.mul(b).mul(d))));
            big_b = big_b.add(&T::from_f64(2.0).mul(&p[2]).mul(a).mul(b));
        }
        sign_rad(&big_a, &big_b, d)
    }

    /// The sign of `p` just above this number (on the open cell up to the
    /// next root of `p`): the first non-zero of `p`, `p′`, `p″` here.
    fn sign_right_of(&self, p: &[T; 3], deg: u8) -> Option<Sign> {
        let s = self.sign_of(p, deg)?;
        if !s.is_zero() || deg == 0 {
            return Some(s);
        }
        let dp = [p[1].clone(), T::from_f64(2.0).mul(&p[2]), T::from_f64(0.0)];
        let s = self.sign_of(&dp, deg - 1)?;
        if !s.is_zero() || deg == 1 {
            return Some(s);
        }
        p[2].sign()
    }
}

/// A polynomial's exact degree (top coefficients that are exactly zero
/// dropped); `None` when a top coefficient's sign is undecided.
fn trimmed<T: Field>(p: &Poly<T>) -> Option<u8> {
    let mut deg = p.deg;
    while deg > 0 && p.c[deg as usize].sign()?.is_zero() {
        deg -= 1;
    }
    Some(deg)
}

/// The real roots of `p` (of exact degree `deg`), in no order, each with
/// the sign of `p` just above it (known from the degree and the leading
/// coefficient: evaluating `p` at its own root would be an exact zero).
fn roots<T: Field>(p: &[T; 3], deg: u8, out: &mut Vec<(Alg<T>, Sign)>) -> Option<()> {
    let zero = || T::from_f64(0.0);
    match deg {
        1 => {
            // −p0 / p1, with a positive denominator.
            let s1 = p[1].sign()?;
            let (a, c) = if s1 == Sign::Negative { (p[0].clone(), p[1].neg()) } else { (p[0].neg(), p[1].clone()) };
            out.push((Alg { a, b: zero(), c, d: zero() }, s1));
        }
        2 => {
            let d = p[1].mul(&p[1]).sub(&T::from_f64(4.0).mul(&p[0]).mul(&p[2]));
            let sd = d.sign()?;
            if sd == Sign::Negative {
                return Some(());
            }
            // (−p1 ± √d) / (2 p2), with a positive denominator.
            let s2 = p[2].sign()?;
            let two_p2 = T::from_f64(2.0).mul(&p[2]);
            let (a, c) = if s2 == Sign::Negative { (p[1].clone(), two_p2.neg()) } else { (p[1].neg(), two_p2) };
            if sd.is_zero() {
                // A double root: the sign of p2 on both sides.
                out.push((Alg { a, b: zero(), c, d: zero() }, s2));
            } else {
                // (a + √d)/c is the larger root: p has the sign of p2 above
                // it, the opposite between the two.
                out.push((Alg { a: a.clone(), b: T::from_f64(1.0), c: c.clone(), d: d.clone() }, s2));
                out.push((Alg { a, b: T::from_f64(-1.0), c, d }, s2.flip()));
            }
        }
        _ => {}
    }
    Some(())
}

/// The signs [`ray_meets_triangle`] decides by, as functions of `t`: the
/// weights of `F` and `G`, their values on the face's plane and on the light
/// form, the three side products, and `toward`, `sw` as there.
struct ContactPolys<T> {
    p: [Poly<T>; 10],
    deg: [u8; 10],
}

// (Indices 0, 1: the weights of `F` and `G`.)
const DF: usize = 2;
const DG: usize = 3;
const HF: usize = 4;
const TOWARD: usize = 5;
const SIDE: usize = 6;
const SW: usize = 9;

/// A critical line as polynomials in the parameter: its far hit `F` and
/// second point `G`, their light-form values, and its Plücker coordinates
/// `u = w_F w_G (G − F)`, `v = w_F w_G (F × G)` (the side product with a
/// segment `(c, d)` is then `u · (c × d) + v · (d − c)`: the orientation of
/// `F, G, c, d` times `w_F w_G`, up to one sign common to every segment).
pub(crate) struct LinePolys<T> {
    f: H<Poly<T>>,
    g: H<Poly<T>>,
    hf: Poly<T>,
    toward: Poly<T>,
    u: V3<Poly<T>>,
    v: V3<Poly<T>>,
}

impl<T: Field> LinePolys<T> {
    /// The ten contact polynomials of [`ContactPolys`] for the face `tri`.
    fn face(&self, tri: &[DVec3; 3]) -> [Poly<T>; 10] {
        let plane = Lin::plane(tri[0], tri[1], tri[2]);
        let (df, dg) = (lin_h(&plane, &self.f), lin_h(&plane, &self.g));
        let sw = df.mul(&self.g.w).sub(&dg.mul(&self.f.w));
        let konst = |x: T| Poly { c: [x, T::from_f64(0.0), T::from_f64(0.0)], deg: 0 };
        let side = |k: usize| {
            let (c, d) = (tri[k], tri[(k + 1) % 3]);
            let cd = cross(&pt::<T>(c), &pt::<T>(d)).map(konst);
            let dc = diff::<T>(d, c).map(konst);
            dot(&self.u, &cd).add(&dot(&self.v, &dc))
        };
        [
            self.f.w.clone(),
            self.g.w.clone(),
            df,
            dg,
            self.hf.clone(),
            self.toward.clone(),
            side(0),
            side(1),
            side(2),
            sw,
        ]
    }
}

/// A critical line in double balls ([`QuadricLines::line_balls`]), shared by
/// the faces tested against it.
pub struct LineBalls(LinePolys<Ball>);

/// A face's contact polynomials in double balls ([`RangePolys::of`]).
pub struct RangePolys {
    p: [[Ball; 3]; 10],
}

impl RangePolys {
    /// The contact polynomials of the face `tri` against the line `line`.
    pub fn of(line: &LineBalls, tri: &[DVec3; 3]) -> RangePolys {
        RangePolys { p: line.0.face(tri).map(|q| q.c) }
    }

    /// The contact at every parameter of `[lo, hi]` at once, when each
    /// contact sign is constant there (ball arithmetic, no exact step):
    /// `Some(false)` when two side products have opposite signs throughout
    /// or the signs say no, `Some(true)` when they say yes; `None` when some
    /// sign may change in the range.
    pub fn over(&self, lo: f64, hi: f64) -> Option<bool> {
        let m = 0.5 * (lo + hi);
        let t = Ball { m, r: (hi - m).max(m - lo) * (1.0 + 4.0 * f64::EPSILON) };
        let t2 = t.mul(&t);
        let range = |k: usize| -> Option<Sign> {
            let c = &self.p[k];
            c[0].add(&c[1].mul(&t)).add(&c[2].mul(&t2)).proven_sign()
        };
        let sides = [range(SIDE), range(SIDE + 1), range(SIDE + 2)];
        if sides.contains(&Some(Sign::Positive)) && sides.contains(&Some(Sign::Negative)) {
            return Some(false);
        }
        let mut known = [None; 10];
        for k in [DF, DG, HF, TOWARD, SW] {
            known[k] = range(k);
        }
        known[SIDE..SIDE + 3].copy_from_slice(&sides);
        // Every sign the range leaves open may be anything there: the
        // answer is decided when all of their combinations agree (at most
        // 3⁴ of them).
        let open: Vec<usize> =
            [DF, DG, HF, TOWARD, SIDE, SIDE + 1, SIDE + 2, SW].into_iter().filter(|&k| known[k].is_none()).collect();
        if open.len() > 4 {
            return None;
        }
        let mut answer: Option<bool> = None;
        for code in 0..3usize.pow(open.len() as u32) {
            let mut s = [Sign::Zero; 10];
            for k in 0..10 {
                s[k] = known[k].unwrap_or(Sign::Zero);
            }
            let mut c = code;
            for &k in &open {
                s[k] = [Sign::Negative, Sign::Zero, Sign::Positive][c % 3];
                c /= 3;
            }
            // (In the plane: decided apart, so undecided here.)
            let b = meets_by_signs(&s)?;
            match answer {
                None => answer = Some(b),
                Some(a) if a != b => return None,
                Some(_) => {}
            }
        }
        answer
    }
}

/// [`ray_meets_triangle`] on the signs of [`ContactPolys`] at one parameter;
/// `None` when the line lies in the face's plane there (decided apart).
fn meets_by_signs(s: &[Sign; 10]) -> Option<bool> {
    let (sf, sg) = (s[DF], s[DG]);
    if sf.is_zero() && sg.is_zero() {
        return None;
    }
    let (mut pos, mut neg) = (false, false);
    for k in 0..3 {
        match s[SIDE + k] {
            Sign::Positive => pos = true,
            Sign::Negative => neg = true,
            Sign::Zero => {}
        }
    }
    if pos == neg || s[SW].is_zero() {
        return Some(false);
    }
    // a = sign(d_F) · sign(h(G) w_F − h(F) w_G), the latter −toward.
    let a = sf.times(s[TOWARD].flip());
    Some(a.times(s[HF]).times(s[SW]) == Sign::Positive)
}

/// Whether the open ray beyond `f` of the line `(g, f)` meets the closed
/// triangle `tri`, "beyond" read by the light form `h` (zero at the line's
/// light point, so `h(X) / h(F) > 1` there).
fn ray_meets_triangle<T: Field>(f: &H<T>, g: &H<T>, h: &Lin, tri: &[DVec3; 3]) -> Option<bool> {
    let plane = Lin::plane(tri[0], tri[1], tri[2]);
    let (df, dg) = (lin_h(&plane, f), lin_h(&plane, g));
    let (sf, sg) = (df.sign()?, dg.sign()?);
    let (hf, hg) = (lin_h(h, f), lin_h(h, g));
    // Along F + s (F − G), h(P) / h(F) − 1 = s (h(F) − h(G)) / h(F): beyond F
    // is the sign of s equal to sign((h(F) − h(G)) h(F)). With homogeneous
    // values, h(F) − h(G) has the sign of (h_F w_G − h_G w_F) · w_F w_G and
    // h(F) that of h_F w_F: their product, that of (h_F w_G − h_G w_F) h_F w_G.
    let toward = hf.mul(&g.w).sub(&hg.mul(&f.w)).sign()?.times(hf.sign()?).times(g.w.sign()?);
    if sf.is_zero() && sg.is_zero() {
        return in_plane_ray(f, g, toward, tri);
    }
    // Side products of the line with the triangle's edges.
    let (mut pos, mut neg) = (false, false);
    for k in 0..3 {
        match orient_hh(f, g, tri[k], tri[(k + 1) % 3]).sign()? {
            Sign::Positive => pos = true,
            Sign::Negative => neg = true,
            Sign::Zero => {}
        }
    }
    if pos == neg {
        // Opposite sides, or all zero (impossible off the plane).
        return Some(false);
    }
    // The hit X = d_F G − d_G F; w_X = 0: parallel to the plane.
    let sw = df.mul(&g.w).sub(&dg.mul(&f.w)).sign()?;
    if sw.is_zero() {
        return Some(false);
    }
    // (h(X)/w_X − h(F)/w_F) · h(F)/w_F > 0, where h(X) w_F − h(F) w_X
    // (homogeneous values) reduces to d_F (h(G) w_F − h(F) w_G): low degree
    // (expansions of high degree would underflow) and exactly zero at F.
    let a = sf.times(hg.mul(&f.w).sub(&hf.mul(&g.w)).sign()?);
    Some(a.times(hf.sign()?).times(sw) == Sign::Positive)
}

/// The coordinates kept when a plane with normal `n` is projected along its
/// largest component.
fn projection(n: DVec3) -> [usize; 2] {
    let a = n.abs();
    if a.x >= a.y && a.x >= a.z {
        [1, 2]
    } else if a.y >= a.z {
        [2, 0]
    } else {
        [0, 1]
    }
}

/// `orient2d` of three homogeneous points projected on the coordinates
/// `ax`, times their weights.
fn orient2_h<T: Field>(ax: [usize; 2], a: &H<T>, b: &H<T>, c: &H<T>) -> T {
    let [i, j] = ax;
    let m = |p: &H<T>| [p.x[i].clone(), p.x[j].clone(), p.w.clone()];
    let (a, b, c) = (m(a), m(b), m(c));
    a[0].mul(&b[1].mul(&c[2]).sub(&b[2].mul(&c[1])))
        .sub(&a[1].mul(&b[0].mul(&c[2]).sub(&b[2].mul(&c[0]))))
        .add(&a[2].mul(&b[0].mul(&c[1]).sub(&b[1].mul(&c[0]))))
}

/// Whether the open ray `f + s (f − g)`, `s · toward > 0`, lying in the plane
/// of `tri`, meets the closed triangle.
fn in_plane_ray<T: Field>(f: &H<T>, g: &H<T>, toward: Sign, tri: &[DVec3; 3]) -> Option<bool> {
    if toward.is_zero() {
        return Some(false);
    }
    let ax = projection((tri[1] - tri[0]).cross(tri[2] - tri[0]));
    let v = tri.map(H::<T>::at);
    let area = orient2_h(ax, &v[0], &v[1], &v[2]).sign()?;
    if area.is_zero() {
        return Some(false);
    }
    // Along the ray, orient2d(a, b, ·) is α + β s; scaled by w_F² w_G² > 0.
    let (wf, wg) = (&f.w, &g.w);
    let mut cons = vec![(T::from_f64(0.0), T::from_f64(toward.as_i8() as f64), true)];
    for k in 0..3 {
        let (a, b) = (&v[k], &v[(k + 1) % 3]);
        let of = orient2_h(ax, a, b, f);
        let og = orient2_h(ax, a, b, g);
        let s = T::from_f64(area.as_i8() as f64);
        let alpha = of.mul(wf).mul(&wg.mul(wg)).mul(&s);
        let beta = of.mul(wg).sub(&og.mul(wf)).mul(wf).mul(wg).mul(&s);
        cons.push((alpha, beta, false));
    }
    feasible(&cons)
}

/// Whether some `s` satisfies every constraint `α + β s ≥ 0` (`> 0` when
/// strict): half-lines of one line, so pairwise compatibility suffices.
pub(crate) fn feasible<T: Field>(cons: &[(T, T, bool)]) -> Option<bool> {
    // (Lower and upper bounds by index; a stack buffer for the few of a fan
    // region's segment, which is asked about for every face.)
    const STACK: usize = 8;
    let mut buf = [0usize; STACK];
    let mut heap = Vec::new();
    let kinds: &mut [usize] = if cons.len() <= STACK {
        &mut buf[..cons.len()]
    } else {
        heap.resize(cons.len(), 0);
        &mut heap
    };
    // 0: no bound, 1: lower, 2: upper.
    for (k, (a, b, strict)) in cons.iter().enumerate() {
        kinds[k] = match b.sign()? {
            Sign::Positive => 1,
            Sign::Negative => 2,
            Sign::Zero => {
                let sa = a.sign()?;
                if sa == Sign::Negative || *strict && sa.is_zero() {
                    return Some(false);
                }
                0
            }
        };
    }
    for i in (0..cons.len()).filter(|&i| kinds[i] == 1) {
        for j in (0..cons.len()).filter(|&j| kinds[j] == 2) {
            let (ai, bi, si) = &cons[i];
            let (aj, bj, sj) = &cons[j];
            // r_j − r_i has the sign of −(α_i β_j − α_j β_i) (β_i β_j < 0).
            let d = ai.mul(bj).sub(&aj.mul(bi)).sign()?;
            if d == Sign::Positive || d.is_zero() && (*si || *sj) {
                return Some(false);
            }
        }
    }
    Some(true)
}

/// Where a fan's region ends beyond: past the far edge's line, or past the
/// apex itself (the apex farthest).
#[derive(Clone, Copy, Debug)]
pub enum Beyond {
    /// Strictly on the side of the line through these input points away
    /// from the apex.
    Line([DVec3; 2]),
    /// Anywhere but the apex.
    Apex,
}

/// The exact critical lines of a planar fan.
#[derive(Clone, Copy, Debug)]
pub enum FanLines<'a> {
    /// EEE, parallel scene edges: apex where the light edge crosses the
    /// plane, parameter `u` on the far edge `edges[far]`.
    Eee {
        /// The input.
        inp: EeeInput<'a>,
        /// The far edge (the parameter edge).
        far: usize,
    },
    /// EEE cast as a regulus whose lines all pass through one point `X`
    /// (the parameter `t` on the light edge, the interval ends among its
    /// affine forms): its plane region, for the faces lying in its plane.
    EeePoint {
        /// The input.
        inp: EeeInput<'a>,
        /// Which point.
        kind: PointFan,
    },
    /// EEEn, parameter on `edges[0]`, far indices of
    /// [`crate::Quadric::eeen_fan`]: with a coplanar pair `edges[0]`,
    /// `edges[1]` ([`FanPlane::Points`]), apex where `edges[2]` crosses their
    /// plane; with `edges[1]`, `edges[2]` crossing ([`FanPlane::Through`]),
    /// apex at their crossing.
    Eeen {
        /// The input.
        inp: EeenInput<'a>,
        /// The fan's plane ([`crate::EeenFan::plane`]).
        plane: FanPlane,
    },
}

/// Whether an affine function of the parameter with the exact values `g`
/// at 0 and 1 keeps one strict sign over the closed interval between the
/// exact ends `ends` (`None` when undecided): its values there, `g(n / d) d
/// = g₀ d + n (g₁ − g₀)` with `d > 0`, have one strict sign.
fn one_strict_sign<T: Field>(g: [T; 2], ends: &[Ratio<T>; 2]) -> Option<bool> {
    let at = |r: &Ratio<T>| g[0].mul(&r.d).add(&r.n.mul(&g[1].sub(&g[0]))).sign();
    let (s0, s1) = (at(&ends[0])?, at(&ends[1])?);
    Some(!s0.is_zero() && s0 == s1)
}

/// The plane of the triangle `tri` at the two ends `q` of a parameter edge:
/// zero at `t` exactly where the critical line through `q(t)` and a point of
/// the plane off `q(t)` lies in it.
fn plane_at_ends<T: Field>(tri: &[DVec3; 3], q: [DVec3; 2]) -> [T; 2] {
    q.map(|x| crate::predicates::orient3d_in::<T>(tri[0], tri[1], tri[2], x))
}

impl QuadricLines<'_> {
    /// Whether some critical line of the closed interval between `ends` may
    /// lie in the plane of `tri`, which holds scene edge `edge` of the event
    /// (its index in the input's edges): `false` only when exactly none
    /// does. Each line meets the edge, so it lies in that plane exactly when
    /// one more of its points does: its light point (EEE) or its point on the
    /// parameter edge (EEEn, the edge another), or its hit on `edges[1]`
    /// (EEEn, the edge the parameter edge: `D h(X) = h(a) R + h(b) N` is
    /// affine). A face whose plane holds an edge of the event meets the
    /// surface beyond the far edge only along such a line.
    pub fn may_hold_a_line(&self, edge: usize, tri: &[DVec3; 3], ends: [End; 2], pred: &Predicates) -> bool {
        fn one_sign<T: Field>(l: &QuadricLines, edge: usize, tri: &[DVec3; 3], ends: [End; 2]) -> Option<bool> {
            let r = l.end_ratios::<T>(ends)?;
            let g = match *l {
                QuadricLines::Eee(inp) => plane_at_ends::<T>(tri, inp.light_edge),
                QuadricLines::Eeen(inp) if edge != 0 => plane_at_ends::<T>(tri, inp.edges[0]),
                QuadricLines::Eeen(inp) => {
                    let (v0, v1) = crate::eeen::affine_values::<T>(&inp);
                    let [ha, hb] = plane_at_ends::<T>(tri, inp.edges[1]);
                    let e = crate::eee::EDGE[0];
                    let g = |v: &[T]| ha.mul(&v[e.r]).add(&hb.mul(&v[e.n]));
                    [g(&v0), g(&v1)]
                }
            };
            one_strict_sign(g, &r)
        }
        !pred.decide(|| one_sign::<Ball>(self, edge, tri, ends), || one_sign::<Expansion>(self, edge, tri, ends))
    }
}

impl FanLines<'_> {
    /// [`QuadricLines::may_hold_a_line`] for a fan: its lines all pass
    /// through the apex, so a plane holding an edge through which they do
    /// not pass at the apex holds one only when it is the fan's plane (faces
    /// lying in it are decided by the fan's region); one through the apex's
    /// edge holds the line through each point of the parameter edge it
    /// contains.
    pub fn may_hold_a_line(&self, edge: usize, tri: &[DVec3; 3], ends: [End; 2], pred: &Predicates) -> bool {
        let param = match (*self, edge) {
            // The Y-fan of parallel edges: the apex on the light edge.
            (FanLines::Eee { .. }, _) => return false,
            (FanLines::EeePoint { inp, .. }, _) => inp.light_edge,
            // Apex on edges[2] (a point of the pair's plane) or at the
            // crossing of edges[1] and edges[2].
            (FanLines::Eeen { inp, plane: FanPlane::Points(_) }, 2) => inp.edges[0],
            (FanLines::Eeen { inp, plane: FanPlane::Through { .. } }, 1 | 2) => inp.edges[0],
            (FanLines::Eeen { .. }, _) => return false,
        };
        fn one_sign<T: Field>(f: &FanLines, tri: &[DVec3; 3], param: [DVec3; 2], ends: [End; 2]) -> Option<bool> {
            let values = match ends {
                [End::At(_), End::At(_)] => (Vec::new(), Vec::new()),
                _ => f.values::<T>(),
            };
            let ratio = |e: End| match e {
                End::At(t) => Some(Ratio::of(t)),
                End::Root(k) => Ratio::root(values.0.get(k as usize)?, values.1.get(k as usize)?),
            };
            one_strict_sign(plane_at_ends::<T>(tri, param), &[ratio(ends[0])?, ratio(ends[1])?])
        }
        !pred.decide(|| one_sign::<Ball>(self, tri, param, ends), || one_sign::<Expansion>(self, tri, param, ends))
    }
}

/// Which point every critical line of a degenerate EEE regulus passes
/// through ([`FanLines::EeePoint`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PointFan {
    /// The scene edges cross at `X` inside both; `off` is the light edge's
    /// endpoint off their plane.
    Crossing {
        /// The light-edge endpoint off the edges' plane.
        off: DVec3,
    },
    /// Scene edge `i` lies in one plane with the light edge (parallel to it,
    /// or its line meeting the light edge's): every line lies in that plane
    /// and passes through `X`, where the other edge crosses it.
    InLightPlane {
        /// The edge in the plane of the light edge.
        i: usize,
        /// Its endpoint off the light edge's line (spanning the plane with it).
        c: DVec3,
    },
}

impl PointFan {
    /// The point fan of a cast, degenerate EEE regulus (no planar fan of its
    /// own: [`crate::EeeSurface::fan`] is `None`), exactly; `None` when its
    /// lines do not all pass through one point. The crossing rule first.
    pub fn of(inp: &EeeInput, pred: &Predicates) -> Option<PointFan> {
        let [[a1, b1], [a2, b2]] = inp.edges;
        let [q0, q1] = inp.light_edge;
        if pred.orient3d(a1, b1, a2, b2).is_zero() {
            let off = [q0, q1].into_iter().find(|&q| !pred.orient3d(a1, b1, a2, q).is_zero())?;
            return Some(PointFan::Crossing { off });
        }
        let i = (0..2).find(|&i| pred.orient3d(q0, q1, inp.edges[i][0], inp.edges[i][1]).is_zero())?;
        let on_line =
            |x: DVec3| pred.decide(|| parallel_in::<Ball>(q0, q1, q0, x), || parallel_in::<Expansion>(q0, q1, q0, x));
        let c = inp.edges[i].into_iter().find(|&x| !on_line(x))?;
        Some(PointFan::InLightPlane { i, c })
    }
}

impl FanLines<'_> {
    /// The fan's plane.
    pub fn fan_plane(&self) -> FanPlane {
        self.plane()
    }

    fn plane(&self) -> FanPlane {
        match *self {
            FanLines::EeePoint { inp, kind: PointFan::Crossing { off } } => {
                let [[a1, b1], [a2, b2]] = inp.edges;
                FanPlane::Through { edge: inp.light_edge, line: [a1, b1], cut: [a2, b2, off] }
            }
            FanLines::EeePoint { inp, kind: PointFan::InLightPlane { c, .. } } => {
                let [q0, q1] = inp.light_edge;
                FanPlane::Points([q0, q1, c])
            }
            FanLines::Eee { inp, .. } => {
                let [[a1, b1], [a2, _]] = inp.edges;
                FanPlane::Points([a1, b1, a2])
            }
            FanLines::Eeen { plane, .. } => plane,
        }
    }

    fn values<T: Field>(&self) -> (Vec<T>, Vec<T>) {
        match *self {
            FanLines::Eee { inp, far } => {
                let [af, bf] = inp.edges[far];
                let v = |p| FanValues { q: inp.light_edge, near: inp.edges[1 - far], h: h_form(&inp), p };
                (v(af).eval(), v(bf).eval())
            }
            FanLines::EeePoint { inp, .. } => {
                let (mut v0, mut v1) = (Vec::new(), Vec::new());
                values_at_pair(&inp, &h_form(&inp), inp.light_edge, &mut v0, &mut v1);
                (v0, v1)
            }
            FanLines::Eeen { inp, plane: FanPlane::Points([_, _, c]) } => crate::eeen::fan_values::<T>(&inp, c),
            FanLines::Eeen { inp, plane: FanPlane::Through { cut: [_, _, off], .. } } => {
                crate::eeen::crossing_fan_values::<T>(&inp, off)
            }
        }
    }

    /// The apex, and the region's beyond part and the points of its two
    /// boundary rays (beyond the apex) at the interval's ends.
    fn region<T: Field>(&self, ends: [End; 2], far: usize) -> Option<FanRegion<T>> {
        let values = match ends {
            [End::At(_), End::At(_)] => (Vec::new(), Vec::new()),
            _ => self.values::<T>(),
        };
        let ratio = |e: End| match e {
            End::At(t) => Some(Ratio::of(t)),
            End::Root(k) => Ratio::root(values.0.get(k as usize)?, values.1.get(k as usize)?),
        };
        let (ra, rb) = (ratio(ends[0])?, ratio(ends[1])?);
        match *self {
            FanLines::Eee { inp, far: f } => {
                let [q0, q1] = inp.light_edge;
                let p = self.plane();
                let (h0, h1) = (p.value::<T>(q0), p.value::<T>(q1));
                let apex = H::cross(&H::at(q0), &H::at(q1), &h0, &h1);
                let [af, bf] = inp.edges[f];
                FanRegion::new(apex, [H::lerp(af, bf, &ra), H::lerp(af, bf, &rb)], Beyond::Line([af, bf]), p)
            }
            FanLines::EeePoint { inp, kind } => {
                let p = self.plane();
                let [[a1, b1], [a2, b2]] = inp.edges;
                let [q0, q1] = inp.light_edge;
                let apex = match kind {
                    PointFan::Crossing { off } => {
                        let hc = Lin::plane(a2, b2, off);
                        H::cross(&H::at(a1), &H::at(b1), &hc.eval_in::<T>(a1), &hc.eval_in::<T>(b1))
                    }
                    PointFan::InLightPlane { i, .. } => {
                        let [k0, k1] = inp.edges[1 - i];
                        H::cross(&H::at(k0), &H::at(k1), &p.value::<T>(k0), &p.value::<T>(k1))
                    }
                };
                // The far edge's hit is the apex unless it is the edge in
                // the light edge's plane.
                let (beyond, hit) = match kind {
                    PointFan::InLightPlane { i, .. } if far == i => (Beyond::Line(inp.edges[i]), Some(i)),
                    _ => (Beyond::Apex, None),
                };
                let at = |r: &Ratio<T>| -> H<T> {
                    let q = H::lerp(q0, q1, r);
                    match hit {
                        // Beyond the apex: 2X − q.
                        None => {
                            let two = T::from_f64(2.0);
                            H { x: sub3(&scale3(&two.mul(&q.w), &apex.x), &scale3(&apex.w, &q.x)), w: apex.w.mul(&q.w) }
                        }
                        // line(X, q) ∩ line(edges[i]), through a plane holding
                        // edges[i] and an endpoint of the other edge (off
                        // the fan's plane: X is inside that edge).
                        Some(i) => {
                            let [a, b] = inp.edges[i];
                            let off = Lin::plane(a, b, inp.edges[1 - i][0]);
                            H::cross(&apex, &q, &lin_h(&off, &apex), &lin_h(&off, &q))
                        }
                    }
                };
                let rays = [at(&ra), at(&rb)];
                FanRegion::new(apex, rays, beyond, p)
            }
            FanLines::Eeen { inp, plane: p } => {
                let apex = match p {
                    FanPlane::Points(_) => {
                        let [k0, k1] = inp.edges[2];
                        H::cross(&H::at(k0), &H::at(k1), &p.value::<T>(k0), &p.value::<T>(k1))
                    }
                    FanPlane::Through { line: [a, b], cut: [c0, c1, c2], .. } => {
                        let hc = Lin::plane(c0, c1, c2);
                        H::cross(&H::at(a), &H::at(b), &hc.eval_in::<T>(a), &hc.eval_in::<T>(b))
                    }
                };
                let [ap, bp] = inp.edges[0];
                let at = |r: &Ratio<T>| -> H<T> {
                    let q = H::lerp(ap, bp, r);
                    match far {
                        2 => q,
                        // Beyond the apex: 2Y − q.
                        1 => {
                            let two = T::from_f64(2.0);
                            H { x: sub3(&scale3(&two.mul(&q.w), &apex.x), &scale3(&apex.w, &q.x)), w: apex.w.mul(&q.w) }
                        }
                        // line(Y, q) ∩ line(edges[1]), through a plane holding
                        // edges[1] and k0 (off the fan's plane).
                        _ => {
                            let [a, b] = inp.edges[1];
                            let off = Lin::plane(a, b, inp.edges[2][0]);
                            H::cross(&apex, &q, &lin_h(&off, &apex), &lin_h(&off, &q))
                        }
                    }
                };
                let beyond = match far {
                    2 => Beyond::Line(inp.edges[0]),
                    1 => Beyond::Apex,
                    _ => Beyond::Line(inp.edges[1]),
                };
                let rays = [at(&ra), at(&rb)];
                FanRegion::new(apex, rays, beyond, p)
            }
        }
    }

    /// Whether the closed triangle `tri` meets the fan over the closed
    /// interval `ends` (far index `far`) beyond its far feature (exactly).
    pub fn meets(&self, ends: [End; 2], far: usize, tri: &[DVec3; 3], pred: &Predicates) -> bool {
        FanRegions::new(*self, [(ends, far)], pred).meets(0, tri, pred)
    }
}

/// A fan's regions over its valid intervals, for the faces a surface is
/// asked about ([`FanLines::meets`] asks for one face): per interval, in
/// balls of doubles, then of double-doubles (fast mode; the first settles
/// most faces, the second most of the rest), then in exact numbers, each
/// built when first needed.
pub struct FanRegions<'a> {
    lines: FanLines<'a>,
    plane: FanPlane,
    /// Whether the filters run (fast mode).
    fast: bool,
    cells: Vec<FanCell>,
}

/// One interval of [`FanRegions`]; a region is `None` when the arithmetic
/// leaves a sign of its construction open.
struct FanCell {
    ends: [End; 2],
    far: usize,
    ball: OnceCell<Option<FanRegion<Ball>>>,
    dd: OnceCell<Option<FanRegion<DdBall>>>,
    exact: OnceCell<Option<FanRegion<Rational>>>,
}

impl<'a> FanRegions<'a> {
    /// The regions of `lines` over the intervals `(ends, far)`.
    pub fn new(lines: FanLines<'a>, intervals: impl IntoIterator<Item = ([End; 2], usize)>, pred: &Predicates) -> Self {
        let cells = intervals
            .into_iter()
            .map(|(ends, far)| FanCell {
                ends,
                far,
                ball: OnceCell::new(),
                dd: OnceCell::new(),
                exact: OnceCell::new(),
            })
            .collect();
        FanRegions { lines, plane: lines.plane(), fast: pred.mode() == crate::predicates::Mode::Fast, cells }
    }

    /// Whether interval `k`'s region meets the closed triangle `tri`
    /// ([`FanLines::meets`]).
    pub fn meets(&self, k: usize, tri: &[DVec3; 3], pred: &Predicates) -> bool {
        // A face strictly on one side of the plane misses it (the common
        // case, decided before any region is built).
        let sides = tri.map(|x| self.plane.sign(x, pred));
        if sides.iter().all(|&s| s == Sign::Positive) || sides.iter().all(|&s| s == Sign::Negative) {
            return false;
        }
        let FanCell { ends, far, ball, dd, exact } = &self.cells[k];
        pred.decide(
            || {
                if !self.fast {
                    return None;
                }
                region_in(ball, &self.lines, *ends, *far)
                    .and_then(|r| r.meets(tri, Some(sides)))
                    .or_else(|| region_in(dd, &self.lines, *ends, *far)?.meets(tri, Some(sides)))
            },
            || region_in(exact, &self.lines, *ends, *far)?.meets(tri, Some(sides)),
        )
    }

    /// Whether interval `k`'s region, or any, meets `tri`.
    pub fn meets_any(&self, tri: &[DVec3; 3], pred: &Predicates) -> bool {
        (0..self.cells.len()).any(|k| self.meets(k, tri, pred))
    }
}

/// The region of `lines` over `(ends, far)` in `T`, built into `tier` when
/// first asked for.
fn region_in<'c, T: Field>(
    tier: &'c OnceCell<Option<FanRegion<T>>>,
    lines: &FanLines,
    ends: [End; 2],
    far: usize,
) -> Option<&'c FanRegion<T>> {
    tier.get_or_init(|| lines.region(ends, far)).as_ref()
}

/// A fan's surface beyond its far feature over a closed interval: the
/// convex region of its plane between the rays from the apex through
/// `rays[0]` and `rays[1]` (closed), beyond the far edge's line (open) or
/// without the apex; with its constraints prepared (signs that depend on the
/// region alone, found once).
pub(crate) struct FanRegion<T> {
    apex: H<T>,
    rays: [H<T>; 2],
    plane: FanPlane,
    /// The projection of the plane's points.
    ax: [usize; 2],
    /// `n[i]`: the sign (±1) that makes `orient2(apex, rays[i], x)` non-negative
    /// on the region's side of ray `i`.
    n: [T; 2],
    /// Beyond the far edge's line: its points and the sign (±1) that makes
    /// `orient2(a, b, x)` positive beyond it; `None`: beyond the apex.
    line: Option<([H<T>; 2], T)>,
}

impl<T: Field> FanRegion<T> {
    /// The region, or `None` when the arithmetic leaves one of its signs open.
    fn new(apex: H<T>, rays: [H<T>; 2], beyond: Beyond, plane: FanPlane) -> Option<Self> {
        let ax = projection(plane.normal());
        // Side of the ray through r_i, normalised to the other ray's side:
        // orient(Y, r_i, x) · sign(orient(Y, r_i, r_j) / (w_Y w_ri w_rj)) · sign(w_Y w_ri).
        let side = |ri: &H<T>, rj: &H<T>| -> Option<T> {
            let o = orient2_h(ax, &apex, ri, rj).sign()?;
            Some(T::from_f64((o.times(rj.w.sign()?)).as_i8() as f64))
        };
        let n = [side(&rays[0], &rays[1])?, side(&rays[1], &rays[0])?];
        let line = match beyond {
            Beyond::Line([la, lb]) => {
                let (pa, pb) = (H::at(la), H::at(lb));
                let sy = orient2_h(ax, &pa, &pb, &apex).sign()?.times(apex.w.sign()?);
                if sy.is_zero() {
                    return None;
                }
                Some(([pa, pb], T::from_f64(-(sy.as_i8() as f64))))
            }
            Beyond::Apex => None,
        };
        Some(FanRegion { apex, rays, plane, ax, n, line })
    }

    /// Whether the closed triangle meets the region: some closed segment of
    /// its part in the plane does (the region is unbounded along every one
    /// of its rays, so it meets a triangle only through the triangle's
    /// boundary when the triangle lies in the plane).
    ///
    /// `sides`: the exact sides of the vertices, when known (a vertex in the
    /// plane then has the exact value 0, which keeps later values exact).
    fn meets(&self, tri: &[DVec3; 3], sides: Option<[Sign; 3]>) -> Option<bool> {
        let side: [T; 3] = std::array::from_fn(|k| match sides {
            Some(s) if s[k].is_zero() => T::from_f64(0.0),
            _ => self.plane.value::<T>(tri[k]),
        });
        let s: [Sign; 3] = match sides {
            Some(s) => s,
            None => [side[0].sign()?, side[1].sign()?, side[2].sign()?],
        };
        let v: [H<T>; 3] = tri.map(H::at);
        let zero = |k: usize| s[k].is_zero();
        let seg = |a: &H<T>, b: &H<T>| self.segment_meets(a, b);
        if (0..3).all(zero) {
            for k in 0..3 {
                if seg(&v[k], &v[(k + 1) % 3])? {
                    return Some(true);
                }
            }
            return Some(false);
        }
        // The face's trace: its vertices in the plane and the crossings of
        // its edges that change side (two points at most).
        let crossing = |k: usize| {
            let j = (k + 1) % 3;
            (s[k].times(s[j]) == Sign::Negative).then(|| H::cross(&v[k], &v[j], &side[k], &side[j]))
        };
        let mut pts = (0..3).filter(|&k| zero(k)).map(|k| v[k].clone()).chain((0..3).filter_map(crossing));
        match (pts.next(), pts.next()) {
            (None, _) => Some(false),
            (Some(a), None) => seg(&a, &a),
            (Some(a), Some(b)) => seg(&a, &b),
        }
    }

    /// Whether the closed segment `a b` of the plane meets the region.
    fn segment_meets(&self, a: &H<T>, b: &H<T>) -> Option<bool> {
        // Along a + s (b − a), s ∈ [0, 1]: each constraint c(x) = c_h(x)/w_x
        // is α + β s scaled by w_a² w_b².
        let (ca, cb) = (self.constraints_at(a), self.constraints_at(b));
        let ww = a.w.mul(&b.w);
        let bb = b.w.mul(&b.w);
        let lin = |fa: &T, fb: &T| {
            let alpha = fa.mul(&a.w).mul(&bb);
            let beta = fb.mul(&a.w).sub(&fa.mul(&b.w)).mul(&ww);
            (alpha, beta)
        };
        let [beyond, c0, c1] = std::array::from_fn(|i| lin(&ca[i], &cb[i]));
        let one = |a: f64, b: f64| (T::from_f64(a), T::from_f64(b), false);
        // s ∈ [0, 1]; beyond the far feature (strict); inside both rays.
        feasible(&[one(0.0, 1.0), one(1.0, -1.0), (beyond.0, beyond.1, true), (c0.0, c0.1, false), (c1.0, c1.1, false)])
    }

    /// At `x`: the value whose positive sign is beyond the far feature (the
    /// strict constraint), then those of the two rays' sides (non-negative
    /// inside), each as a homogeneous linear function `c_h` with `c_h(x) / w_x`
    /// of the sign the constraint needs.
    fn constraints_at(&self, x: &H<T>) -> [T; 3] {
        let ax = self.ax;
        let c0 = orient2_h(ax, &self.apex, &self.rays[0], x).mul(&self.n[0]);
        let c1 = orient2_h(ax, &self.apex, &self.rays[1], x).mul(&self.n[1]);
        let beyond = match &self.line {
            Some(([pa, pb], k)) => orient2_h(ax, pa, pb, x).mul(k),
            None => c0.add(&c1),
        };
        [beyond, c0, c1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn homogeneous_orientation_matches_orient3d() {
        let (a, b, c, d) = (
            DVec3::new(0.3, 1.0, 2.0),
            DVec3::new(-1.0, 0.5, 0.25),
            DVec3::new(2.0, -0.5, 1.0),
            DVec3::new(0.1, 0.2, 3.0),
        );
        let e: f64 = crate::predicates::orient3d_in(a, b, c, d);
        let h: f64 = orient_hh(&H::at(a), &H::at(b), c, d);
        assert!((e - h).abs() < 1e-12 * e.abs().max(1.0), "{e} vs {h}");
        // Weights scale it.
        let a2 = H { x: pt::<f64>(a * 2.0), w: 2.0 };
        let h2: f64 = orient_hh(&a2, &H::at(b), c, d);
        assert!((h2 - 2.0 * e).abs() < 1e-12 * e.abs().max(1.0));
    }

    #[test]
    fn feasibility_of_half_lines() {
        let c = |a: f64, b: f64, s: bool| (a, b, s);
        // s ≥ 1 and s ≤ 1: the point 1.
        assert_eq!(feasible(&[c(-1.0, 1.0, false), c(1.0, -1.0, false)]), Some(true));
        // s > 1 and s ≤ 1: empty.
        assert_eq!(feasible(&[c(-1.0, 1.0, true), c(1.0, -1.0, false)]), Some(false));
        // s ≥ 2 and s ≤ 1.
        assert_eq!(feasible(&[c(-2.0, 1.0, false), c(1.0, -1.0, false)]), Some(false));
        // A constant constraint.
        assert_eq!(feasible(&[c(0.0, 0.0, true)]), Some(false));
        assert_eq!(feasible(&[c(0.0, 0.0, false), c(3.0, 1.0, false)]), Some(true));
    }
}
