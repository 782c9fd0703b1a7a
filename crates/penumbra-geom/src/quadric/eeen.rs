//! EEEn surfaces: the ruled quadric of lines meeting three scene edges that
//! also pass through a polygon light (DESIGN §4, Appendix B).
//!
//! The surface is parameterised by a point `q(t) = a₀ + t (b₀ − a₀)` on one
//! scene edge, the *parameter edge* `edges[0]`: the critical line through
//! `q(t)` is `plane(q(t), e₁) ∩ plane(q(t), e₂)`, exactly the EEE line with the
//! parameter edge in the light edge's place (so [`Quadric`](crate::Quadric)
//! serves both, see [`Quadric::eeen`](crate::Quadric::eeen)).
//!
//! **Validity.** A line is valid when it meets the three segments inside, each
//! scene edge is tangent along it (its wings on one side of the plane of the
//! line and the edge), all three hit points are strictly in front of the
//! light plane, and it passes through the light polygon. The first three are
//! signs of affine functions of `t` (Appendix A; for the parameter edge the
//! tangency orientation `orient(a₀, b₀, X₁, w)` times the denominator of the
//! hit point `X₁` on `e₁`). The light condition is the sign of the side
//! product of the line with each light edge, the same sign for all: the line's
//! Plücker coordinates are quadratic in `t`, so each is a **quadratic** whose
//! coefficients are computed exactly from the input.
//!
//! **Decision.** The roots of every condition are located in floating point;
//! between consecutive roots the conditions are evaluated *exactly* at the
//! middle parameter (a double, so every value is a polynomial in the input
//! and that double: interval filter, exact expansion fallback). An event is
//! cast when some middle parameter passes every condition strictly: then a
//! neighbourhood of valid lines exists, so a cast event is certainly real,
//! with positive measure. A valid set narrower than the floating-point
//! separation of the roots can be missed (it would also be below any
//! refinement tolerance). The farthest edge is decided exactly at the same
//! parameter.
//!
//! Degenerate triples (Appendix B): two edges sharing a vertex are not cast
//! (the vertex's EVn event covers the lines); one coplanar pair crossing
//! inside both segments gives the planar fan of the lines through the
//! crossing and the third edge ([`EeenSurface::crossing_fan`]); any other
//! coplanar pair — parallel, or crossing outside a segment — a planar fan
//! through the point where the third edge crosses the pair's plane
//! ([`EeenSurface::fan`]); both decided exactly (all their conditions are
//! affine in the parameter). More than one coplanar pair is not cast
//! (counted).

use crate::eee::{
    EDGE, EeeInput, EeeInterval, End, FanPlane, Quadric, Source, WINGS, at_t, local_light_plane, parallel_in,
    quadratic_roots, values_at_pair,
};
use crate::exact::Lin;
use crate::predicates::{Ball, Expansion, Field, Predicates, Sign, V3, cross, diff, dot, orient3d_in};
pub use crate::quadric::volumes::{beyond_planes, hull_planes};
use glam::DVec3;
use std::cell::OnceCell;

/// The inputs of one EEEn surface.
#[derive(Clone, Copy, Debug)]
pub struct EeenInput<'a> {
    /// The three scene edges `(a_i, b_i)`; `edges[0]` is the parameter edge.
    pub edges: [[DVec3; 2]; 3],
    /// Wing vertices of each scene edge.
    pub wings: [&'a [DVec3]; 3],
    /// The light polygon, in order (strictly convex, planar).
    pub light: &'a [DVec3],
    /// The light plane, positive in front.
    pub light_plane: Lin,
}

impl<'a> EeenInput<'a> {
    /// The EEE input of the same lines: the parameter edge in the light
    /// edge's place, the other two scene edges as its scene edges.
    pub fn as_eee(&self) -> EeeInput<'a> {
        EeeInput {
            light_edge: self.edges[0],
            edges: [self.edges[1], self.edges[2]],
            wings: [self.wings[1], self.wings[2]],
            light_plane: Some(self.light_plane),
        }
    }
}

/// Why a triple of scene edges is not an EEEn event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EeenReject {
    /// Two edges share a vertex (the vertex's EVn event covers the lines).
    SharesVertex,
    /// From [`EeenSurface::decide`]: two edges are coplanar (parallel or
    /// crossing), so the lines form a planar fan, decided by
    /// [`EeenSurface::fan`]. From [`EeenSurface::fan`]: more than one pair is
    /// coplanar, or a pair is collinear — the lines meeting all three then
    /// pass through a point two edges share (the EVn events of a vertex
    /// cover them) or form no one-parameter family (counted, not cast).
    CoplanarSceneEdges,
    /// No parameter interval of positive measure passes every validity test.
    NoValidLines,
}

impl EeenReject {
    /// The `skipped` reason name.
    pub fn reason(self) -> &'static str {
        match self {
            EeenReject::SharesVertex => "shares_vertex",
            EeenReject::CoplanarSceneEdges => "coplanar_scene_edges",
            EeenReject::NoValidLines => "no_valid_lines",
        }
    }
}

/// One maximal valid parameter interval of an EEEn surface: the EEE type,
/// with `t` on the parameter edge and `far` in the numbering of
/// [`Quadric`](crate::Quadric) — 0 for `edges[1]`, 1 for `edges[2]`, 2 for the
/// parameter edge `edges[0]`.
pub type EeenInterval = EeeInterval;

/// A cast EEEn surface: its valid parameter set.
#[derive(Clone, Debug, PartialEq)]
pub struct EeenSurface {
    /// The valid intervals, increasing.
    pub intervals: Vec<EeenInterval>,
    /// A planar fan ([`EeenSurface::fan`]): its apex and plane; `None` for a
    /// regulus.
    pub fan: Option<EeenFan>,
}

/// The planar fan of an EEEn triple with one coplanar pair (Appendix B).
/// Either the parameter edge `edges[0]` and `edges[1]` lie in a plane `P`
/// (parallel, or crossing outside a segment), `edges[2]` crosses `P` at the
/// apex `Y`, and every critical line lies in `P` and passes through `Y`
/// ([`EeenSurface::fan`]); or `edges[1]` and `edges[2]` cross at a point `X`
/// inside both, and the critical lines are those through `X` and the
/// parameter edge ([`EeenSurface::crossing_fan`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EeenFan {
    /// The apex in floating point (for the geometry, never for decisions).
    pub apex: DVec3,
    /// The fan's plane: `P` spanned by the parameter edge's endpoints and an
    /// endpoint of `edges[1]` off its line ([`FanPlane::Points`]), or the
    /// plane through the parameter edge and `X` ([`FanPlane::Through`]).
    pub plane: FanPlane,
}

/// When the coplanar segments `e1`, `e2` cross at a point strictly inside
/// both (exactly), the endpoint of `third` off their plane, which
/// [`EeenSurface::crossing_fan`] takes; `None` when they do not cross so
/// (parallel, collinear, crossing outside a segment or at an endpoint), or
/// when `third` lies in their plane.
pub fn crossing_pair(e1: [DVec3; 2], e2: [DVec3; 2], third: [DVec3; 2], pred: &Predicates) -> Option<DVec3> {
    let [a, b] = e1;
    let on_line = |x: DVec3| pred.decide(|| parallel_in::<Ball>(a, b, a, x), || parallel_in::<Expansion>(a, b, a, x));
    // A point spanning the pair's plane with e1.
    let c = e2.into_iter().find(|&x| !on_line(x))?;
    let off = third.into_iter().find(|&x| !pred.orient3d(a, b, c, x).is_zero())?;
    let apart = |[a, b]: [DVec3; 2], [c, d]: [DVec3; 2]| {
        let (sc, sd) = (pred.orient3d(a, b, off, c), pred.orient3d(a, b, off, d));
        !sc.is_zero() && !sd.is_zero() && sc != sd
    };
    (apart(e1, e2) && apart(e2, e1)).then_some(off)
}

// The affine functions of a crossing fan at its parameter point `q` on
// `edges[0]`, by index: `X = (α a₁ + β b₁) / S` is where `edges[1] = (a₁, b₁)`
// crosses the plane `c` of `edges[2]` and the parameter edge's endpoint
// `off` (off the pair's plane), `α = c(b₁)`, `β = −c(a₁)`, `S = α + β`; `h`
// the light plane.
const XH_Q: usize = 0; // h(q)
const XFAR: usize = 1; // S h(q) − (α h(a₁) + β h(b₁)) = S (h(q) − h(X))
const XLIGHT: usize = 2; // per light edge (lᵢ, lⱼ): S · orient(X, q, lᵢ, lⱼ); then each scene edge's wing orientations

/// The weights `[α, β]` of a crossing fan's apex (see [`XH_Q`]).
fn crossing_weights<T: Field>(inp: &EeenInput, off: DVec3) -> [T; 2] {
    let [a2, b2] = inp.edges[2];
    let [a1, b1] = inp.edges[1];
    [orient3d_in::<T>(a2, b2, off, b1), orient3d_in::<T>(a2, b2, off, a1).neg()]
}

/// A crossing fan's affine functions at the parameter point `q`.
fn crossing_at<T: Field>(inp: &EeenInput, off: DVec3, q: DVec3) -> Vec<T> {
    let [a1, b1] = inp.edges[1];
    let [a2, b2] = inp.edges[2];
    let h = |x: DVec3| inp.light_plane.eval_in::<T>(x);
    let [alpha, beta] = crossing_weights::<T>(inp, off);
    let s = alpha.add(&beta);
    let hx = alpha.mul(&h(a1)).add(&beta.mul(&h(b1)));
    let hq = h(q);
    let mut out = vec![hq.clone(), s.mul(&hq).sub(&hx)];
    let n = inp.light.len();
    for i in 0..n {
        let (li, lj) = (inp.light[i], inp.light[(i + 1) % n]);
        out.push(alpha.mul(&orient3d_in::<T>(a1, q, li, lj)).add(&beta.mul(&orient3d_in::<T>(b1, q, li, lj))));
    }
    // The plane of the line and edges[i] is plane(q, edges[i]) (the line
    // passes through X on it).
    for (k, [a, b]) in [(1, [a1, b1]), (2, [a2, b2])] {
        for &w in inp.wings[k] {
            out.push(orient3d_in::<T>(q, a, b, w));
        }
    }
    out
}

/// The exact values at both ends of the parameter edge of a crossing fan's
/// affine conditions ([`EeenSurface::crossing_fan`], [`End::Root`] indices).
pub(crate) fn crossing_fan_values<T: Field>(inp: &EeenInput, off: DVec3) -> (Vec<T>, Vec<T>) {
    let [ap, bp] = inp.edges[0];
    (crossing_at(inp, off, ap), crossing_at(inp, off, bp))
}

/// The constant conditions of a crossing fan and its valid cells, in the
/// field `T` (`None` when a sign is undecided): `X` in front of the light,
/// the parameter edge tangent along every line (its wings on one side of
/// the fixed plane through it and `X`), then per cell between the roots of
/// [`crossing_at`]'s functions: `q` in front, the line through the open
/// light polygon, `edges[1]` and `edges[2]` tangent, and the farther of `X`
/// (far index 1) and `q` (2).
fn crossing_cells<T: Field>(inp: &EeenInput, off: DVec3) -> Option<Option<Vec<(usize, usize, usize)>>> {
    let [ap, bp] = inp.edges[0];
    let [a1, b1] = inp.edges[1];
    let [alpha, beta] = crossing_weights::<T>(inp, off);
    let ss = alpha.add(&beta).sign()?;
    let h = |x: DVec3| inp.light_plane.eval_in::<T>(x);
    let hx = alpha.mul(&h(a1)).add(&beta.mul(&h(b1)));
    if hx.sign()?.times(ss) != Sign::Positive {
        return Some(None);
    }
    let mut wings = Vec::with_capacity(inp.wings[0].len());
    for &w in inp.wings[0] {
        let o = alpha.mul(&orient3d_in::<T>(ap, bp, a1, w)).add(&beta.mul(&orient3d_in::<T>(ap, bp, b1, w)));
        wings.push(o.sign()?);
    }
    if !crate::eee::tangent(&|k| wings[k], 0..wings.len(), Sign::Positive) {
        return Some(None);
    }
    let (v0, v1) = crossing_fan_values::<T>(inp, off);
    let nl = inp.light.len();
    let w1 = XLIGHT + nl..XLIGHT + nl + inp.wings[1].len();
    let w2 = w1.end..v0.len();
    crate::eee::affine_cells(&v0, &v1, |sign_of, _, _| {
        if sign_of(XH_Q) != Sign::Positive {
            return Some(None);
        }
        let side = sign_of(XLIGHT);
        if side.is_zero() || (XLIGHT..XLIGHT + nl).any(|k| sign_of(k) != side) {
            return Some(None);
        }
        if !crate::eee::tangent(sign_of, w1.clone(), Sign::Positive)
            || !crate::eee::tangent(sign_of, w2.clone(), Sign::Positive)
        {
            return Some(None);
        }
        Some(match sign_of(XFAR).times(ss) {
            Sign::Positive => Some(2),
            Sign::Negative => Some(1),
            Sign::Zero => None,
        })
    })
    .map(Some)
}

/// Which pairs of a triple's edges are coplanar (parallel, crossing or
/// collinear), in the order `(0, 1)`, `(0, 2)`, `(1, 2)`. Exactly one: a planar
/// fan ([`EeenSurface::fan`], the pair first); none: a regulus
/// ([`EeenSurface::decide`]); more: no fan of its own
/// ([`EeenReject::CoplanarSceneEdges`]).
pub fn coplanar_pairs(edges: &[[DVec3; 2]; 3], pred: &Predicates) -> [bool; 3] {
    [(0, 1), (0, 2), (1, 2)].map(|(i, j)| pred.orient3d(edges[i][0], edges[i][1], edges[j][0], edges[j][1]).is_zero())
}

// The affine functions of a fan's parameter point `p = p(t)` on the parameter
// edge, by index. `g(x) = orient(k₀, k₁, p, x)` is the side of `x` of the plane
// through the apex edge and `p`, whose trace in `P` is the line `Y p`; `h` the
// light plane; `X` the line's hit point on `edges[1] = (a, b)`; `Y = (α k₀ +
// β k₁) / S` with `α = P(k₁)`, `β = −P(k₀)`, `S = α + β`, and `H_Y = α h(k₀) +
// β h(k₁) = S h(Y)`.
const FG_A: usize = 0; // g(a)
const FG_B: usize = 1; // g(b)
const FH_P: usize = 2; // h(p)
const FM: usize = 3; // g(b) h(a) − g(a) h(b) = D h(X)
const FD: usize = 4; // D = g(b) − g(a)
const FY: usize = 5; // H_Y − S h(p) = S (h(Y) − h(p))
const FOY: usize = 6; // M S − H_Y D = D S (h(X) − h(Y))
const FLIGHT: usize = 7; // per light edge (lᵢ, lⱼ): S · orient(Y, p, lᵢ, lⱼ); then g(w) per wing w of the apex edge

/// The fan's affine functions at the parameter point `p` (`c` spans `P`
/// with the parameter edge).
fn fan_at<T: Field>(inp: &EeenInput, c: DVec3, p: DVec3) -> Vec<T> {
    let [a, b] = inp.edges[1];
    let [k0, k1] = inp.edges[2];
    let h = |x: DVec3| inp.light_plane.eval_in::<T>(x);
    let g = |x: DVec3| orient3d_in::<T>(k0, k1, p, x);
    let (ga, gb) = (g(a), g(b));
    let hp = h(p);
    let m = gb.mul(&h(a)).sub(&ga.mul(&h(b)));
    let d = gb.sub(&ga);
    let [alpha, beta] = fan_apex_weights::<T>(inp, c);
    let s = alpha.add(&beta);
    let hy = fan_hy::<T>(inp, [&alpha, &beta]);
    let fy = hy.sub(&s.mul(&hp));
    let foy = m.mul(&s).sub(&hy.mul(&d));
    let mut out = vec![ga, gb, hp, m, d, fy, foy];
    let n = inp.light.len();
    for i in 0..n {
        let (li, lj) = (inp.light[i], inp.light[(i + 1) % n]);
        // orient(Y, p, lᵢ, lⱼ) is affine in Y.
        out.push(alpha.mul(&orient3d_in::<T>(k0, p, li, lj)).add(&beta.mul(&orient3d_in::<T>(k1, p, li, lj))));
    }
    for &w in inp.wings[2] {
        out.push(g(w));
    }
    out
}

/// The weights `α = P(k₁)`, `β = −P(k₀)` of a fan's apex `Y = (α k₀ + β k₁) / (α + β)`.
fn fan_apex_weights<T: Field>(inp: &EeenInput, c: DVec3) -> [T; 2] {
    let [ap, bp] = inp.edges[0];
    let [k0, k1] = inp.edges[2];
    [orient3d_in::<T>(ap, bp, c, k1), orient3d_in::<T>(ap, bp, c, k0).neg()]
}

/// `H_Y = S h(Y)` of a fan from its apex weights (see [`fan_at`]).
fn fan_hy<T: Field>(inp: &EeenInput, [alpha, beta]: [&T; 2]) -> T {
    let [k0, k1] = inp.edges[2];
    let h = |x: DVec3| inp.light_plane.eval_in::<T>(x);
    alpha.mul(&h(k0)).add(&beta.mul(&h(k1)))
}

/// Every fan condition at the double `t` (see [`EeenSurface::fan`]), in the
/// field `T`; `s` is the sign of `S`, `nl` the number of light edges.
fn classify_fan<T: Field>(v: &(Vec<T>, Vec<T>), s: Sign, nl: usize, t: f64) -> Option<At> {
    let a = |k: usize| at_t(&v.0[k], &v.1[k], t);
    let strict = |x: Sign| match x {
        Sign::Zero => Some(At::Zero),
        Sign::Negative => Some(At::Invalid),
        Sign::Positive => None,
    };
    // Through the open segment edges[1]: g(a), g(b) of opposite signs; then D has the sign of g(b).
    let (sa, sb) = (a(FG_A).sign()?, a(FG_B).sign()?);
    if sa.is_zero() || sb.is_zero() {
        return Some(At::Zero);
    }
    if sa == sb {
        return Some(At::Invalid);
    }
    let sd = sb;
    // p(t) and X strictly in front of the light (Y is, checked once).
    let (hp, m) = (a(FH_P), a(FM));
    if let Some(r) = strict(hp.sign()?).or(strict(m.sign()?.times(sd))) {
        return Some(r);
    }
    // Through the open light polygon: one strict side of every light edge.
    if let Some(r) = same_strict_side((FLIGHT..FLIGHT + nl).map(|k| a(k).sign()))? {
        return Some(r);
    }
    // The apex edge tangent along the line.
    let wings = (FLIGHT + nl..v.0.len()).map(|k| a(k).sign()).collect::<Option<Vec<Sign>>>()?;
    if !crate::eee::tangent(&|k| wings[k], 0..wings.len(), Sign::Positive) {
        return Some(At::Invalid);
    }
    // The farthest feature: the largest h of the three hit points.
    let c_yp = a(FY).sign()?.times(s); // h(Y) − h(p)
    let c_xp = m.sub(&hp.mul(&a(FD))).sign()?.times(sd); // h(X) − h(p)
    let c_xy = a(FOY).sign()?.times(sd).times(s); // h(X) − h(Y)
    use Sign::{Negative as N, Positive as P};
    Some(match (c_yp, c_xp, c_xy) {
        (_, P, P) => At::Valid(0),
        (P, _, N) => At::Valid(1),
        (N, N, _) => At::Valid(2),
        _ => At::Zero,
    })
}

/// The exact forms of a triple in one number type: the affine functions at
/// `t = 0` and `t = 1`, and the light quadratics' coefficients (computed
/// when first asked for: most triples fail a condition tested before them).
struct Forms<'a, T> {
    v0: Vec<T>,
    v1: Vec<T>,
    inp: &'a EeenInput<'a>,
    quads: OnceCell<Vec<[T; 3]>>,
}

impl<T: Field> Forms<'_, T> {
    /// The light quadratics ([`light_quadratics`]).
    fn quads(&self) -> &[[T; 3]] {
        self.quads.get_or_init(|| light_quadratics(self.inp))
    }
}

/// Index layout of the affine functions: EEE's (for the two scene edges),
/// then `h(q)`, then the parameter edge's wing orientations (times edge 0's `D`).
struct Layout {
    nw: [usize; 3],
}

impl Layout {
    /// The wing orientations of scene edge `i` (1 or 2: the EEE forms'
    /// edges 0 and 1).
    fn wings(&self, i: usize) -> std::ops::Range<usize> {
        let start = WINGS + if i == 1 { 0 } else { self.nw[1] };
        start..start + self.nw[i]
    }

    /// `h(q)`, the light plane at the parameter edge's point.
    fn hq(&self) -> usize {
        self.wings(2).end
    }

    /// The parameter edge's wing orientations.
    fn parameter_wings(&self) -> std::ops::Range<usize> {
        self.hq() + 1..self.hq() + 1 + self.nw[0]
    }
}

/// The affine functions at both ends of the parameter edge (what does not
/// depend on the end computed once: the same operations on the same
/// operands, so the same values).
fn affine_at_ends<T: Field>(inp: &EeenInput, e: &EeeInput, v0: &mut Vec<T>, v1: &mut Vec<T>) {
    let [ap, bp] = inp.edges[0];
    let [aj, bj] = inp.edges[1];
    values_at_pair(e, &inp.light_plane, [ap, bp], v0, v1);
    v0.push(inp.light_plane.eval_in::<T>(ap));
    v1.push(inp.light_plane.eval_in::<T>(bp));
    let e1 = EDGE[0];
    let (d1_0, n1_0) = (v0[e1.d].clone(), v0[e1.n].clone());
    let (d1_1, n1_1) = (v1[e1.d].clone(), v1[e1.n].clone());
    for &w in inp.wings[0] {
        // orient(a₀, b₀, X₁, w) · D with X₁ = a₁ + (N / D)(b₁ − a₁), edge 0's N, D.
        let oa = orient3d_in::<T>(ap, bp, aj, w);
        let ob = orient3d_in::<T>(ap, bp, bj, w);
        let dob = ob.sub(&oa);
        v0.push(d1_0.mul(&oa).add(&n1_0.mul(&dob)));
        v1.push(d1_1.mul(&oa).add(&n1_1.mul(&dob)));
    }
}

/// Per light edge, the side product of the critical line with it, as a
/// quadratic in `t` (coordinates relative to `a₀`).
fn light_quadratics<T: Field>(inp: &EeenInput) -> Vec<[T; 3]> {
    let [q0, q1] = inp.edges[0];
    let dq = diff::<T>(q1, q0);
    // n_i(t) = d_i × (q(t) − a_i) = n_i0 + t n_i1;  δ_i(t) = −n_i(t) · (a_i − q0).
    let plane = |k: usize| {
        let [a, b] = inp.edges[k];
        let d = diff::<T>(b, a);
        let n = [cross(&d, &diff::<T>(q0, a)), cross(&d, &dq)];
        let al = diff::<T>(a, q0);
        let del = [dot(&n[0], &al).neg(), dot(&n[1], &al).neg()];
        (n, del)
    };
    let ((nj, dj), (nk, dk)) = (plane(1), plane(2));
    let add3 = |x: &V3<T>, y: &V3<T>| [x[0].add(&y[0]), x[1].add(&y[1]), x[2].add(&y[2])];
    let sub3 = |x: &V3<T>, y: &V3<T>| [x[0].sub(&y[0]), x[1].sub(&y[1]), x[2].sub(&y[2])];
    let scale = |s: &T, x: &V3<T>| [s.mul(&x[0]), s.mul(&x[1]), s.mul(&x[2])];
    let w = [cross(&nj[0], &nk[0]), add3(&cross(&nj[0], &nk[1]), &cross(&nj[1], &nk[0])), cross(&nj[1], &nk[1])];
    // m = δj nk − δk nj.
    let m = [
        sub3(&scale(&dj[0], &nk[0]), &scale(&dk[0], &nj[0])),
        sub3(
            &add3(&scale(&dj[0], &nk[1]), &scale(&dj[1], &nk[0])),
            &add3(&scale(&dk[0], &nj[1]), &scale(&dk[1], &nj[0])),
        ),
        sub3(&scale(&dj[1], &nk[1]), &scale(&dk[1], &nj[1])),
    ];
    let n = inp.light.len();
    (0..n)
        .map(|i| {
            let (li, lj) = (inp.light[i], inp.light[(i + 1) % n]);
            let we = diff::<T>(lj, li);
            let me = cross(&diff::<T>(li, q0), &diff::<T>(lj, q0));
            [0, 1, 2].map(|c| dot(&w[c], &me).add(&dot(&we, &m[c])))
        })
        .collect()
}

fn forms<'a, T: Field>(inp: &'a EeenInput<'a>, e: &EeeInput) -> Forms<'a, T> {
    let (mut v0, mut v1) = (Vec::new(), Vec::new());
    affine_at_ends(inp, e, &mut v0, &mut v1);
    Forms { v0, v1, inp, quads: OnceCell::new() }
}

/// Whether every sign is the same strict one: `Some(None)` when so,
/// `Some(Some(At::Zero))` at a zero, `Some(Some(At::Invalid))` at two
/// different ones, `None` when a sign is undecided.
fn same_strict_side(signs: impl IntoIterator<Item = Option<Sign>>) -> Option<Option<At>> {
    let mut side = Sign::Zero;
    for s in signs {
        let s = s?;
        if s.is_zero() {
            return Some(Some(At::Zero));
        }
        if side.is_zero() {
            side = s;
        } else if s != side {
            return Some(Some(At::Invalid));
        }
    }
    Some(None)
}

/// Whether two edges of a triple share an endpoint (by position).
fn shares_vertex(e: &[[DVec3; 2]; 3]) -> bool {
    [(0, 1), (0, 2), (1, 2)].iter().any(|&(i, j)| e[i].iter().any(|p| e[j].contains(p)))
}

impl EeenDecision {
    /// A rejection, with the smallest cut gap of the parameter (infinity
    /// when rejected before any cut was computed).
    fn rejected(r: EeenReject, min_gap: f64) -> EeenDecision {
        EeenDecision { surface: Err(r), min_gap, spreads: [0.0; 3] }
    }
}

/// The outcome at one parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
enum At {
    /// Some condition fails.
    Invalid,
    /// A condition function vanishes there: no conclusion from this point.
    Zero,
    /// Every condition holds strictly; the farthest edge.
    Valid(usize),
}

/// Every condition at the double `t`, in the field `T`; `None` when a sign is undecided.
fn classify<T: Field>(f: &Forms<T>, lay: &Layout, t: f64) -> Option<At> {
    let a = |k: usize| at_t(&f.v0[k], &f.v1[k], t);
    let [e1, e2] = EDGE;
    let (d1, d2) = (a(e1.d), a(e2.d));
    let (sd1, sd2) = (d1.sign()?, d2.sign()?);
    if sd1.is_zero() || sd2.is_zero() {
        return Some(At::Zero);
    }
    // Inside both segments (strictly).
    for (k, sd) in [(e1.n, sd1), (e1.r, sd1), (e2.n, sd2), (e2.r, sd2)] {
        let s = a(k).sign()?;
        if s.is_zero() {
            return Some(At::Zero);
        }
        if s != sd {
            return Some(At::Invalid);
        }
    }
    // Strictly in front of the light plane.
    let (m1, m2, hq) = (a(e1.m), a(e2.m), a(lay.hq()));
    for (s, sd) in [(m1.sign()?, sd1), (m2.sign()?, sd2), (hq.sign()?, Sign::Positive)] {
        match s.times(sd) {
            Sign::Zero => return Some(At::Zero),
            Sign::Negative => return Some(At::Invalid),
            Sign::Positive => {}
        }
    }
    // Through the open light polygon: the same strict side for every light edge.
    let tv = T::from_f64(t);
    if let Some(r) = same_strict_side(f.quads().iter().map(|q| q[0].add(&tv.mul(&q[1].add(&tv.mul(&q[2])))).sign()))? {
        return Some(r);
    }
    // Tangency of each edge along the line.
    let tangent = |range: std::ops::Range<usize>, times: Sign| -> Option<bool> {
        let mut seen = Sign::Zero;
        for k in range {
            let s = a(k).sign()?.times(times);
            if s.is_zero() {
                continue;
            }
            if seen.is_zero() {
                seen = s;
            } else if seen != s {
                return Some(false);
            }
        }
        Some(!seen.is_zero())
    };
    if !tangent(lay.wings(1), Sign::Positive)?
        || !tangent(lay.wings(2), Sign::Positive)?
        || !tangent(lay.parameter_wings(), sd1)?
    {
        return Some(At::Invalid);
    }
    // The farthest edge: the largest h over the three hit points
    // (h(Xᵢ) = Mᵢ / Dᵢ of edge i's forms, and h(q)).
    let c1 = m1.sub(&hq.mul(&d1)).sign()?.times(sd1); // h(X₁) − h(q)
    let c2 = m2.sub(&hq.mul(&d2)).sign()?.times(sd2); // h(X₂) − h(q)
    let c12 = m1.mul(&d2).sub(&m2.mul(&d1)).sign()?.times(sd1).times(sd2); // h(X₁) − h(X₂)
    let far = match (c1, c2, c12) {
        (Sign::Positive, _, Sign::Positive) => 0,
        (_, Sign::Positive, Sign::Negative) => 1,
        (Sign::Negative, Sign::Negative, _) => 2,
        _ => return Some(At::Zero),
    };
    Some(At::Valid(far))
}

impl EeenSurface {
    /// The EEEn surface of `inp`, or why there is none.
    pub fn new(inp: &EeenInput, pred: &Predicates) -> Result<EeenSurface, EeenReject> {
        Self::decide(inp, pred).surface
    }

    /// [`EeenSurface::new`] with what tells how well the parameter edge
    /// conditions the decision ([`EeenDecision`]).
    pub fn decide(inp: &EeenInput, pred: &Predicates) -> EeenDecision {
        if shares_vertex(&inp.edges) {
            return EeenDecision::rejected(EeenReject::SharesVertex, f64::INFINITY);
        }
        // (Parallel edges are coplanar: both are planar fans, decided by `fan`.)
        if coplanar_pairs(&inp.edges, pred).contains(&true) {
            return EeenDecision::rejected(EeenReject::CoplanarSceneEdges, f64::INFINITY);
        }
        let eee = inp.as_eee();
        let lay = Layout { nw: inp.wings.map(|w| w.len()) };
        // Floating-point roots of every condition: the candidate cuts.
        let fl: Forms<f64> = forms(inp, &eee);
        let roots = fl.quads().iter().flat_map(|q| quadratic_roots(*q).into_iter().flatten());
        let (cuts, gap) = affine_cuts(&fl.v0, &fl.v1, roots);
        let fi: OnceCell<Forms<Ball>> = OnceCell::new();
        let fe: OnceCell<Forms<Expansion>> = OnceCell::new();
        let at = |t: f64| {
            pred.decide(
                || classify(fi.get_or_init(|| forms(inp, &eee)), &lay, t),
                || classify(fe.get_or_init(|| forms(inp, &eee)), &lay, t),
            )
        };
        let intervals = valid_cells(&cuts, at);
        if intervals.is_empty() {
            return EeenDecision::rejected(EeenReject::NoValidLines, gap);
        }
        let spreads = spreads(&fl, &intervals);
        EeenDecision { surface: Ok(EeenSurface { intervals, fan: None }), min_gap: gap, spreads }
    }
}

/// The valid cells between consecutive candidate cuts (sorted, with 0 and
/// 1), each decided at its middle (or, where a condition vanishes there, at
/// a quarter or three quarters), adjacent cells with the same farthest edge
/// merged.
fn valid_cells(cuts: &[(f64, End)], at: impl Fn(f64) -> At) -> Vec<EeenInterval> {
    let mut intervals: Vec<EeenInterval> = Vec::new();
    for w in cuts.windows(2) {
        let ((lo, e_lo), (hi, e_hi)) = (w[0], w[1]);
        let mut verdict = At::Zero;
        for frac in [0.5, 0.25, 0.75] {
            let t = lo + frac * (hi - lo);
            if t <= lo || t >= hi {
                continue;
            }
            verdict = at(t);
            if verdict != At::Zero {
                break;
            }
        }
        let At::Valid(far) = verdict else { continue };
        match intervals.last_mut() {
            Some(last) if last.far == far && last.t[1] == lo => {
                last.t[1] = hi;
                last.ends[1] = e_hi;
            }
            _ => intervals.push(EeenInterval { t: [lo, hi], far, ends: [e_lo, e_hi] }),
        }
    }
    intervals
}

/// The sorted, de-duplicated candidate cuts in `(0, 1)` of affine functions
/// given by their values at 0 and 1 (each the exact root of its function,
/// [`End::Root`]), and of `extra` (floating-point roots), with 0 and 1; and
/// the smallest gap between two of them. (Of equal doubles the first kept:
/// an affine root before an extra one.)
fn affine_cuts(v0: &[f64], v1: &[f64], extra: impl IntoIterator<Item = f64>) -> (Vec<(f64, End)>, f64) {
    let mut cuts = vec![(0.0, End::At(0.0)), (1.0, End::At(1.0))];
    for (k, (&x0, &x1)) in v0.iter().zip(v1).enumerate() {
        let r = x0 / (x0 - x1);
        if r > 0.0 && r < 1.0 {
            cuts.push((r, End::Root(k as u32)));
        }
    }
    cuts.extend(extra.into_iter().filter(|&r| r > 0.0 && r < 1.0).map(|r| (r, End::At(r))));
    // (Stable: equal doubles keep their order.)
    cuts.sort_by(|a, b| a.0.total_cmp(&b.0));
    cuts.dedup_by(|b, a| a.0 == b.0);
    let gap = cuts.windows(2).map(|w| w[1].0 - w[0].0).fold(f64::INFINITY, f64::min);
    (cuts, gap)
}

/// The exact values at both ends of the parameter edge of the affine
/// conditions [`EeenSurface::decide`] cuts at ([`End::Root`] indices).
pub(crate) fn affine_values<T: Field>(inp: &EeenInput) -> (Vec<T>, Vec<T>) {
    let (mut v0, mut v1) = (Vec::new(), Vec::new());
    affine_at_ends(inp, &inp.as_eee(), &mut v0, &mut v1);
    (v0, v1)
}

/// The exact values at both ends of the parameter edge of a fan's affine
/// conditions ([`EeenSurface::fan_of_pair`]; `c` spans the plane).
pub(crate) fn fan_values<T: Field>(inp: &EeenInput, c: DVec3) -> (Vec<T>, Vec<T>) {
    let [ap, bp] = inp.edges[0];
    (fan_at(inp, c, ap), fan_at(inp, c, bp))
}

impl EeenSurface {
    /// The planar fan of a triple whose parameter edge `edges[0]` and
    /// `edges[1]` are coplanar (parallel or crossing) and whose `edges[2]` is
    /// coplanar with neither (Appendix B; for a triple without that pair, the
    /// same as [`EeenSurface::decide`]). Every line meeting the three lies in
    /// their plane `P` and passes through `Y = edges[2] ∩ P`: it is the trace in
    /// `P` of the plane through `edges[2]` and its point `p(t)` of the
    /// parameter edge, so every condition is a sign of an affine function of
    /// `t` (the farthest feature is decided by signs of products of two): `Y`
    /// strictly inside `edges[2]`, in front of the light, and the edges of the
    /// pair tangent to `P` (once); the line through the open segment
    /// `edges[1]`, its hit points there and at `p(t)` strictly in front of the
    /// light, through the open light polygon, and `edges[2]` tangent along it
    /// (per parameter). The cells between the floating-point roots are decided
    /// exactly at their middles, as in [`EeenSurface::decide`]. Intervals and
    /// far indices are those of a regulus; the surface's [`EeenFan`] has the
    /// apex and the plane.
    pub fn fan(inp: &EeenInput, pred: &Predicates) -> EeenDecision {
        match coplanar_pairs(&inp.edges, pred) {
            [true, false, false] => Self::fan_of_pair(inp, pred),
            [false, false, false] => Self::decide(inp, pred),
            _ if shares_vertex(&inp.edges) => EeenDecision::rejected(EeenReject::SharesVertex, f64::INFINITY),
            _ => EeenDecision::rejected(EeenReject::CoplanarSceneEdges, f64::INFINITY),
        }
    }

    /// [`EeenSurface::fan`] for a triple whose [`coplanar_pairs`] the caller
    /// has found to be `[true, false, false]` (so they are not tested again).
    pub fn fan_of_pair(inp: &EeenInput, pred: &Predicates) -> EeenDecision {
        let reject = |r| EeenDecision::rejected(r, f64::INFINITY);
        if shares_vertex(&inp.edges) {
            return reject(EeenReject::SharesVertex);
        }
        let [[ap, bp], [a, b], [k0, k1]] = inp.edges;
        let collinear =
            |x: DVec3| pred.decide(|| parallel_in::<Ball>(ap, bp, ap, x), || parallel_in::<Expansion>(ap, bp, ap, x));
        let c = match (collinear(a), collinear(b)) {
            (false, _) => a,
            (true, false) => b,
            (true, true) => return reject(EeenReject::CoplanarSceneEdges),
        };
        // Y strictly inside edges[2]; S has the sign of P(k₁) then.
        let (s0, s1) = (pred.orient3d(ap, bp, c, k0), pred.orient3d(ap, bp, c, k1));
        if s0.is_zero() || s1.is_zero() || s0 == s1 {
            return reject(EeenReject::NoValidLines);
        }
        let s = s1;
        fn hy_in<T: Field>(inp: &EeenInput, c: DVec3) -> T {
            let [alpha, beta] = fan_apex_weights::<T>(inp, c);
            fan_hy(inp, [&alpha, &beta])
        }
        let hy = pred.sign_of_expr(|| hy_in(inp, c), || hy_in(inp, c));
        if hy.times(s) != Sign::Positive {
            return reject(EeenReject::NoValidLines);
        }
        // The pair tangent to P: each edge's wings on one side.
        for w in &inp.wings[..2] {
            let signs: Vec<Sign> = w.iter().map(|&x| pred.orient3d(ap, bp, c, x)).collect();
            if !crate::eee::tangent(&|k| signs[k], 0..signs.len(), Sign::Positive) {
                return reject(EeenReject::NoValidLines);
            }
        }
        let fl: (Vec<f64>, Vec<f64>) = (fan_at(inp, c, ap), fan_at(inp, c, bp));
        // h(X) − h(p) changes sign at roots of M − h(p) D (a quadratic).
        let lin = |k: usize| (fl.0[k], fl.1[k] - fl.0[k]);
        let ((m0, m1), (h0, h1), (d0, d1)) = (lin(FM), lin(FH_P), lin(FD));
        let quad = [m0 - h0 * d0, m1 - (h0 * d1 + h1 * d0), -h1 * d1];
        let (cuts, gap) = affine_cuts(&fl.0, &fl.1, quadratic_roots(quad).into_iter().flatten());
        let nl = inp.light.len();
        let fi: OnceCell<(Vec<Ball>, Vec<Ball>)> = OnceCell::new();
        let fe: OnceCell<(Vec<Expansion>, Vec<Expansion>)> = OnceCell::new();
        let at = |t: f64| {
            pred.decide(
                || classify_fan(fi.get_or_init(|| (fan_at(inp, c, ap), fan_at(inp, c, bp))), s, nl, t),
                || classify_fan(fe.get_or_init(|| (fan_at(inp, c, ap), fan_at(inp, c, bp))), s, nl, t),
            )
        };
        let intervals = valid_cells(&cuts, at);
        if intervals.is_empty() {
            return EeenDecision::rejected(EeenReject::NoValidLines, gap);
        }
        // Spreads: along the parameter edge, and of the hit point on edges[1]
        // (its parameter g(a) / (g(a) − g(b)) is linear-fractional in t); Y is fixed.
        let mut spreads = [0.0; 3];
        let u = |t: f64| {
            let (ga, gb) = (at_t(&fl.0[FG_A], &fl.1[FG_A], t), at_t(&fl.0[FG_B], &fl.1[FG_B], t));
            let u = ga / (ga - gb);
            if u.is_nan() { 0.0 } else { u.clamp(0.0, 1.0) }
        };
        for iv in &intervals {
            spreads[0] += iv.t[1] - iv.t[0];
            spreads[1] += (u(iv.t[1]) - u(iv.t[0])).abs();
        }
        let apex = crate::exact::Pt::cross_known(k0, k1, Lin::plane(ap, bp, c), s0, s1).approx();
        let fan = EeenFan { apex, plane: FanPlane::Points([ap, bp, c]) };
        EeenDecision { surface: Ok(EeenSurface { intervals, fan: Some(fan) }), min_gap: gap, spreads }
    }
}

impl EeenSurface {
    /// The planar fan of a triple whose `edges[1]` and `edges[2]` are
    /// coplanar and cross at a point `X` strictly inside both (Appendix B;
    /// the caller has found them so with [`crossing_pair`], `off` being the
    /// endpoint of the parameter edge `edges[0]` off their plane). Every line
    /// through `X` meets both; the critical lines are those through `X` and a
    /// point `q(t)` of the parameter edge that pass through the open light
    /// polygon with `X` and `q(t)` strictly in front of the light and every
    /// edge tangent along them. Each condition is a sign of an affine
    /// function of `t` (or constant), so the valid set is decided exactly
    /// ([`affine_cells`](crate::eee)), its ends exact roots. Far index 1 is
    /// `X` (on `edges[2]`), 2 the parameter edge; [`EeenFan::plane`] is
    /// [`FanPlane::Through`].
    pub fn crossing_fan(inp: &EeenInput, off: DVec3, pred: &Predicates) -> EeenDecision {
        if shares_vertex(&inp.edges) {
            return EeenDecision::rejected(EeenReject::SharesVertex, f64::INFINITY);
        }
        let cells = pred
            .decide(|| crossing_cells::<Ball>(inp, off), || crossing_cells::<Expansion>(inp, off))
            .unwrap_or_default();
        let (f0, f1) = crossing_fan_values::<f64>(inp, off);
        let t_of = |k: usize| match k {
            usize::MAX => 0.0,
            k if k == usize::MAX - 1 => 1.0,
            k => {
                let r = f0[k] / (f0[k] - f1[k]);
                if r.is_finite() { r.clamp(0.0, 1.0) } else { 0.5 }
            }
        };
        let mut intervals: Vec<EeenInterval> = Vec::new();
        for (s, e, far) in cells {
            let t = [t_of(s), t_of(e)];
            let t = [t[0], t[1].max(t[0])];
            let ends = [crate::eee::end_of(s, t[0]), crate::eee::end_of(e, t[1])];
            match intervals.last_mut() {
                Some(last) if last.far == far && last.t[1] == t[0] => {
                    last.t[1] = t[1];
                    last.ends[1] = ends[1];
                }
                _ => intervals.push(EeenInterval { t, far, ends }),
            }
        }
        if intervals.is_empty() {
            return EeenDecision::rejected(EeenReject::NoValidLines, f64::INFINITY);
        }
        let plane =
            FanPlane::Through { edge: inp.edges[0], line: inp.edges[1], cut: [inp.edges[2][0], inp.edges[2][1], off] };
        let spreads = [intervals.iter().map(|iv| iv.t[1] - iv.t[0]).sum(), 0.0, 0.0];
        let fan = EeenFan { apex: plane.crossing(), plane };
        EeenDecision { surface: Ok(EeenSurface { intervals, fan: Some(fan) }), min_gap: f64::INFINITY, spreads }
    }
}

/// One EEEn decision in one parameter edge: the surface, and how well that
/// parameter conditions it.
#[derive(Clone, Debug, PartialEq)]
pub struct EeenDecision {
    /// The surface, or why there is none.
    pub surface: Result<EeenSurface, EeenReject>,
    /// The smallest gap between two distinct candidate cuts in the parameter
    /// (the floating-point roots of the conditions, with 0 and 1; infinity
    /// when the triple was rejected before): only a valid set narrower than
    /// about that gap can be missed, so a small gap marks a parameter in
    /// which the decision may be ill-conditioned.
    pub min_gap: f64,
    /// For a surface, how far the valid lines' hit points spread along each
    /// edge of the input, each in that edge's own parameter `[0, 1]` (zeros
    /// without one). Near-degenerate triples are thin in one parameter and not
    /// in another (nearly parallel edges: along the third edge every line
    /// passes near one point), so the widest parameter is the
    /// well-conditioned one.
    pub spreads: [f64; 3],
}

/// [`EeenDecision::spreads`] of `intervals` from the floating-point forms: the
/// parameter edge's is the total width of the intervals, the others' the
/// ranges of their hit parameters `N/D` (linear-fractional, so monotone on
/// each interval).
fn spreads(f: &Forms<f64>, intervals: &[EeenInterval]) -> [f64; 3] {
    let hit = |n: usize, d: usize, t: f64| {
        let u = at_t(&f.v0[n], &f.v1[n], t) / at_t(&f.v0[d], &f.v1[d], t);
        if u.is_nan() { 0.0 } else { u.clamp(0.0, 1.0) }
    };
    let mut out = [0.0; 3];
    for &EeenInterval { t: [a, b], .. } in intervals {
        out[0] += b - a;
        out[1] += (hit(EDGE[0].n, EDGE[0].d, b) - hit(EDGE[0].n, EDGE[0].d, a)).abs();
        out[2] += (hit(EDGE[1].n, EDGE[1].d, b) - hit(EDGE[1].n, EDGE[1].d, a)).abs();
    }
    out
}

impl Quadric {
    /// The geometry of an EEEn surface: the quadric of its parameter edge
    /// (in the light edge's place) and its two other scene edges, the lines
    /// starting at the light plane. Far index 2 is the parameter edge.
    pub fn eeen(inp: &EeenInput) -> Quadric {
        let mut q = Quadric::new(&inp.as_eee());
        q.source = Source::Plane(local_light_plane(&inp.light_plane, q.o));
        q
    }

    /// The geometry of an EEEn fan ([`crate::EeenFan`] with apex `apex`):
    /// the lines from the light plane through `apex` and the point `q(t)` of
    /// the parameter edge. Far indices as in [`Quadric::eeen`]: 0 for
    /// `edges[1]` (the fan's other edge), 1 for `edges[2]` (the apex), 2 for
    /// the parameter edge.
    pub fn eeen_fan(inp: &EeenInput, apex: DVec3) -> Quadric {
        let [a, b] = inp.edges[0];
        let o = a;
        let dq = b - a;
        let y = apex - o;
        let edges = [inp.edges[1], inp.edges[2]].map(|[a, b]| [a - o, b - o]);
        Quadric {
            o,
            dq,
            edges,
            n: [[DVec3::ZERO; 2]; 2],
            w: [-y, dq, DVec3::ZERO],
            m: [DVec3::ZERO, y.cross(dq), DVec3::ZERO],
            source: Source::PlaneFan(local_light_plane(&inp.light_plane, o), y),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mode;
    use crate::eee::FacePlane;
    use crate::plane::Plane;

    /// Rulings of the hyperboloid x² + y² − z² = 1: family A at angle θ.
    fn ruling_a(theta: f64, s: f64) -> DVec3 {
        DVec3::new(theta.cos() - s * theta.sin(), theta.sin() + s * theta.cos(), s)
    }

    /// Three A-rulings as scene edges; the lines meeting them are the
    /// B-rulings `(cos φ + s sin φ, sin φ − s cos φ, s)`, which meet A(θ) at
    /// height `tan((φ − θ)/2)` and the light plane `z = −2` at radius √5,
    /// angle `φ + atan 2`. The light is a quad whose side edges are radial
    /// at angles β0 < β1 (inner and outer chords off the circle), so the
    /// valid lines are exactly φ ∈ [β0 − atan 2, β1 − atan 2].
    #[test]
    fn hyperboloid_light_range_and_arc() {
        let z = |phi: f64, th: f64| ((phi - th) / 2.0).tan();
        let (th0, th1, th2) = (0.6f64, 0.3f64, 0.0f64);
        let (pa, pb) = (0.5f64, 1.7f64);
        let e0 = [ruling_a(th0, z(pa, th0)), ruling_a(th0, z(pb, th0))];
        let e1 = [ruling_a(th1, z(pa - 0.3, th1)), ruling_a(th1, z(pb + 0.3, th1))];
        let e2 = [ruling_a(th2, z(pa - 0.3, th2)), ruling_a(th2, z(pb + 0.3, th2))];
        let alpha = 2.0f64.atan();
        let (b0, b1) = (0.9 + alpha, 1.2 + alpha);
        let ring = |r: f64, b: f64| DVec3::new(r * b.cos(), r * b.sin(), -2.0);
        let light = [ring(1.5, b0), ring(4.0, b0), ring(4.0, b1), ring(1.5, b1)];
        // Counter-clockwise seen from above: front is +z.
        let lp = Lin::plane(light[0], light[1], light[2]);
        let w = [0.25 * (e0[0] + e0[1]), 0.25 * (e1[0] + e1[1]), 0.25 * (e2[0] + e2[1])];
        let inp =
            EeenInput { edges: [e0, e1, e2], wings: [&w[0..1], &w[1..2], &w[2..3]], light: &light, light_plane: lp };
        // φ ↦ parameter on e0 (linear in the height s along the ruling).
        let (s0, s1) = (z(pa, th0), z(pb, th0));
        let t_of = |phi: f64| (z(phi, th0) - s0) / (s1 - s0);
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            let s = EeenSurface::new(&inp, &pred).expect("an event");
            assert_eq!(s.intervals.len(), 1, "{:?}", s.intervals);
            let iv = s.intervals[0];
            assert!((iv.t[0] - t_of(0.9)).abs() < 1e-12, "{iv:?} vs {}", t_of(0.9));
            assert!((iv.t[1] - t_of(1.2)).abs() < 1e-12, "{iv:?} vs {}", t_of(1.2));
            // Smallest θ is highest on every B-line: e2 (Quadric index 1).
            assert_eq!(iv.far, 1);
            let quad = Quadric::eeen(&inp);
            let arc = quad.arc_on(&quad.local_plane(&FacePlane { n: DVec3::Z, delta: -3.0 }));
            for k in 0..=20 {
                let t = iv.t[0] + (iv.t[1] - iv.t[0]) * k as f64 / 20.0;
                let x = arc.point(t);
                let r = x.x * x.x + x.y * x.y - x.z * x.z;
                assert!((r - 1.0).abs() < 1e-9, "t {t}: {r}");
                let l = quad.light_point(t);
                assert!((l.z + 2.0).abs() < 1e-12 && (l.x * l.x + l.y * l.y - 5.0).abs() < 1e-9, "{l}");
                let (q, d) = quad.line_at(t, iv.far);
                assert!((q - l).length() < 1e-12);
                assert!(((q + d) - quad.edge_point(1, t)).length() < 1e-9);
            }
        }
        // A light off the lines' circle casts nothing.
        let far_light = [ring(0.5, b0), ring(1.0, b0), ring(1.0, b1), ring(0.5, b1)];
        let inp2 =
            EeenInput { light: &far_light, light_plane: Lin::plane(far_light[0], far_light[1], far_light[2]), ..inp };
        assert_eq!(EeenSurface::new(&inp2, &Predicates::new(Mode::Fast)), Err(EeenReject::NoValidLines));
    }

    /// The square [−1, 1]² in z = 0, counter-clockwise from above.
    fn unit_square_light() -> [DVec3; 4] {
        [DVec3::new(-1.0, -1.0, 0.0), DVec3::new(1.0, -1.0, 0.0), DVec3::new(1.0, 1.0, 0.0), DVec3::new(-1.0, 1.0, 0.0)]
    }

    #[test]
    fn degenerate_triples_are_rejected() {
        let p = Predicates::new(Mode::Fast);
        let light = unit_square_light();
        let lp = Lin::plane(light[0], light[1], light[2]);
        let w: [DVec3; 1] = [DVec3::new(0.0, 0.0, 9.0)];
        let e0 = [DVec3::new(0.0, -1.0, 1.0), DVec3::new(0.0, 1.0, 1.0)];
        let mk = |e1: [DVec3; 2], e2: [DVec3; 2]| EeenInput {
            edges: [e0, e1, e2],
            wings: [&w, &w, &w],
            light: &light,
            light_plane: lp,
        };
        let skew = [DVec3::new(-1.0, 0.0, 2.0), DVec3::new(1.0, 0.0, 2.0)];
        let shares = [e0[1], DVec3::new(2.0, 2.0, 3.0)];
        assert_eq!(EeenSurface::new(&mk(skew, shares), &p), Err(EeenReject::SharesVertex));
        let parallel = [DVec3::new(0.5, -1.0, 3.0), DVec3::new(0.5, 1.0, 3.0)];
        // Parallel (or crossing) pairs are coplanar: not a regulus, a fan.
        assert_eq!(EeenSurface::new(&mk(skew, parallel), &p), Err(EeenReject::CoplanarSceneEdges));
        // In the plane z = 2 with `skew`, crossing it.
        let coplanar = [DVec3::new(-1.0, -1.0, 2.0), DVec3::new(1.0, 1.0, 2.0)];
        assert_eq!(EeenSurface::new(&mk(skew, coplanar), &p), Err(EeenReject::CoplanarSceneEdges));
    }

    #[test]
    fn hull_and_beyond_planes_contain_their_sets() {
        let p = Predicates::new(Mode::Fast);
        let light = unit_square_light();
        let e = [DVec3::new(-0.5, 0.2, 2.0), DVec3::new(0.7, 0.4, 3.0)];
        let pts: Vec<DVec3> = light.iter().chain(e.iter()).copied().collect();
        let hull = hull_planes(&pts, &p);
        assert!(hull.len() >= 5, "{}", hull.len());
        let mut beyond = Vec::new();
        beyond_planes(&light, e, &p, &mut beyond);
        assert!(!beyond.is_empty());
        let inside = |pls: &[Plane], x: DVec3| pls.iter().all(|pl| pl.distance(x) <= 0.0);
        let mut far_out = 0;
        for i in 0..=8 {
            for j in 0..=8 {
                for k in 0..=4 {
                    let (a, b) = (i as f64 / 8.0, j as f64 / 8.0);
                    let l = light[0].lerp(light[1], a).lerp(light[3].lerp(light[2], a), b);
                    let q = e[0].lerp(e[1], k as f64 / 4.0);
                    for s in [0.0, 0.3, 1.0] {
                        assert!(inside(&hull, l.lerp(q, s)), "hull misses {}", l.lerp(q, s));
                    }
                    for s in [0.0, 0.5, 3.0, 40.0] {
                        assert!(inside(&beyond, q + s * (q - l)), "beyond misses {}", q + s * (q - l));
                    }
                    // Points behind the edge (towards the light) are cut away.
                    if !inside(&beyond, l.lerp(q, 0.5)) {
                        far_out += 1;
                    }
                }
            }
        }
        assert!(far_out > 300, "the beyond set is not bounding: {far_out}");
        // Points outside the hull are rejected.
        assert!(!inside(&hull, DVec3::new(0.0, 0.0, -0.1)) && !inside(&hull, DVec3::new(3.0, 0.0, 1.0)));
    }

    /// The hull of the general scene's light and a needle edge (endpoints
    /// 4e-16 apart, as the EEEn run on that scene meets): the planes through
    /// a light vertex and the needle are nearly degenerate, and the ones
    /// from the floating-point cross product were off by up to 0.4 rad,
    /// cutting light vertices off the hull by far more than the margin.
    #[test]
    fn hull_planes_of_a_needle_edge_contain_the_hull() {
        let p = Predicates::new(Mode::Fast);
        let light = [DVec3::new(0.1, 6.03, -0.2), DVec3::new(1.07, 5.91, 0.13), DVec3::new(0.31, 6.11, 0.97)];
        let e = [
            DVec3::new(-1.904948599472005, 1.1795318589109776, 0.5205612196419211),
            DVec3::new(-1.9049485994720048, 1.1795318589109776, 0.5205612196419207),
        ];
        let pts: Vec<DVec3> = light.iter().chain(e.iter()).copied().collect();
        let hull = hull_planes(&pts, &p);
        assert!(hull.len() >= 4, "{}", hull.len());
        for pl in &hull {
            for x in &pts {
                assert!(pl.distance(*x) <= 0.0, "{pl:?} cuts {x} off by {}", pl.distance(*x));
            }
        }
        let mut beyond = Vec::new();
        beyond_planes(&light, e, &p, &mut beyond);
        for l in light {
            for q in e {
                for s in [0.0, 0.5, 3.0] {
                    let x = q + s * (q - l);
                    assert!(beyond.iter().all(|pl| pl.distance(x) <= 0.0), "beyond misses {x}");
                }
            }
        }
    }

    #[test]
    fn nearly_parallel_edges_are_generic() {
        // e1 along x at (y, z) = (0.6, 1), e2 at (0.7, 2) turned by 1e-12 rad
        // about z, the parameter edge e0 along y at (x, z) = (0, 0.5). Exactly
        // parallel, the lines would lie in the plane y = 0.5 + 0.1 z of e1 and
        // e2, through Y = (0, 0.55, 0.5) on e0 (a planar fan, not cast); nearly
        // parallel, they form a genuine regulus whose lines reach both
        // segments only from points of e0 within about 1e-12 of Y. The lines
        // through Y cross the light plane z = 0 at y = 0.5, inside the light.
        let v = DVec3::new;
        let light = [v(-3.0, -1.0, 0.0), v(3.0, -1.0, 0.0), v(3.0, 2.0, 0.0), v(-3.0, 2.0, 0.0)];
        let lp = Lin::plane(light[0], light[1], light[2]);
        let (w0, w1, w2) = ([v(-0.3, 0.5, 3.0)], [v(0.5, 1.6, 1.0)], [v(0.5, 1.7, 2.0)]);
        let ang = 1e-12f64;
        let (a1, a2) = (v(-1.0, 0.6, 1.0), v(-1.0, 0.7, 2.0));
        let e0 = [v(0.0, 0.0, 0.5), v(0.0, 1.0, 0.5)];
        let e1 = [a1, a1 + 3.0 * DVec3::X];
        let e2 = [a2, a2 + 3.0 * v(ang.cos(), ang.sin(), 0.0)];
        let inp = EeenInput { edges: [e0, e1, e2], wings: [&w0, &w1, &w2], light: &light, light_plane: lp };
        let fast = EeenSurface::new(&inp, &Predicates::new(Mode::Fast));
        assert_eq!(fast, EeenSurface::new(&inp, &Predicates::new(Mode::Exact)));
        let s = fast.expect("a generic event");
        assert_eq!(s.intervals.len(), 1, "{:?}", s.intervals);
        let iv = s.intervals[0];
        assert!(iv.t[0] > 0.55 - 1e-9 && iv.t[1] < 0.55 + 1e-9 && iv.t[1] > iv.t[0], "{iv:?}");
        // e2 is higher, hence farther.
        assert_eq!(iv.far, 1);
        let e2p = [a2, a2 + 3.0 * DVec3::X];
        let par = EeenInput { edges: [e0, e1, e2p], ..inp };
        assert_eq!(EeenSurface::new(&par, &Predicates::new(Mode::Fast)), Err(EeenReject::CoplanarSceneEdges));
        // Exactly parallel, the fan through Y = (0, 0.55, 0.5) in the plane
        // y = 0.5 + 0.1 z: the line through Y and (x, 0.6, 1) on e1 runs to
        // (3x, 0.7, 2) on e2 and (−x, 0.5, 0) on the light (inside it), so e2
        // (highest) is farthest and the lines are valid while 3x is inside e2,
        // x ∈ (−1/3, 2/3): t = (x + 1) / 3 ∈ (2/9, 5/9). (Each edge has one
        // wing, so each is tangent along every line.)
        let fan_in = EeenInput { edges: [e1, e2p, e0], wings: [&w1, &w2, &w0], ..inp };
        for mode in [Mode::Fast, Mode::Exact] {
            let d = EeenSurface::fan(&fan_in, &Predicates::new(mode));
            let s = d.surface.expect("a planar fan");
            let fan = s.fan.expect("the fan's apex and plane");
            assert!((fan.apex - v(0.0, 0.55, 0.5)).length() < 1e-15, "{fan:?}");
            assert_eq!(fan.plane, FanPlane::Points([e1[0], e1[1], e2p[0]]));
            assert_eq!(s.intervals.len(), 1, "{:?}", s.intervals);
            let iv = s.intervals[0];
            assert!((iv.t[0] - 2.0 / 9.0).abs() < 1e-12 && (iv.t[1] - 5.0 / 9.0).abs() < 1e-12, "{iv:?}");
            // Far index 0: edges[1] = e2.
            assert_eq!(iv.far, 0);
            assert!((d.spreads[0] - (iv.t[1] - iv.t[0])).abs() < 1e-15);
            // The fan's geometry: light point, hit points, arc on z = 4.
            let quad = Quadric::eeen_fan(&fan_in, fan.apex);
            let arc = quad.arc_on(&quad.local_plane(&FacePlane { n: DVec3::Z, delta: -4.0 }));
            for k in 0..=8 {
                let t = iv.t[0] + (iv.t[1] - iv.t[0]) * k as f64 / 8.0;
                let x = 3.0 * t - 1.0;
                let near = |p: DVec3, q: DVec3| (p - q).length() < 1e-12;
                assert!(near(quad.light_point(t), v(-x, 0.5, 0.0)), "{t}: {}", quad.light_point(t));
                assert!(near(quad.edge_point(2, t), v(x, 0.6, 1.0)));
                assert!(near(quad.edge_point(1, t), fan.apex));
                assert!(near(quad.edge_point(0, t), v(3.0 * x, 0.7, 2.0)), "{t}: {}", quad.edge_point(0, t));
                assert!(near(arc.point(t), v(7.0 * x, 0.9, 4.0)), "{t}: {}", arc.point(t));
            }
        }
        // A crossing (not parallel) pair in the plane y = 0.6 of e1: e2c from
        // (−1, 0.6, 1.5) along (3, 0, 1), whose line meets e1's at x = −2.5,
        // outside both; the fan's apex is Y = (0, 0.6, 0.5) on e0. The line
        // through Y and (x, 0.6, 1) meets e2c at its parameter
        // u = (1 + 2x) / (3 − 2x), inside for x ∈ (−1/2, 1/2): t ∈ (1/6, 1/2),
        // e2c (higher) farthest.
        let e2c = [v(-1.0, 0.6, 1.5), v(2.0, 0.6, 2.5)];
        let cross_in = EeenInput { edges: [e1, e2c, e0], ..fan_in };
        assert_eq!(coplanar_pairs(&cross_in.edges, &Predicates::new(Mode::Fast)), [true, false, false]);
        for mode in [Mode::Fast, Mode::Exact] {
            let s = EeenSurface::fan(&cross_in, &Predicates::new(mode)).surface.expect("a crossing-pair fan");
            assert!((s.fan.unwrap().apex - v(0.0, 0.6, 0.5)).length() < 1e-15);
            assert_eq!(s.intervals.len(), 1, "{:?}", s.intervals);
            let iv = s.intervals[0];
            assert!((iv.t[0] - 1.0 / 6.0).abs() < 1e-12 && (iv.t[1] - 0.5).abs() < 1e-12, "{iv:?}");
            assert_eq!(iv.far, 0);
        }
        // Two coplanar pairs (e0c starts on e1's line, e2 is parallel to e1):
        // no fan of its own.
        let e0c = [v(0.5, 0.6, 1.0), v(0.5, 0.0, 3.0)];
        let two = EeenInput { edges: [e1, e2p, e0c], ..fan_in };
        assert_eq!(EeenSurface::fan(&two, &Predicates::new(Mode::Fast)).surface, Err(EeenReject::CoplanarSceneEdges));
    }

    /// Two edges crossing inside both at X = (0, 0, 4): `ea` along x at
    /// y = 0 (wings towards −y in its plane z = 4 and towards −z), `eb` along
    /// y at x = 0 (wings at x = 1, z = 4 ± 1). The parameter edge runs along
    /// q(x) = (x, −0.25 + x / 8, 7), x ∈ [−3, 3], t = (x + 3) / 6, with one
    /// wing off the plane through it and X. The light is the square
    /// [−1, 1]² at z = 10 facing down. The line through X and q(x) reaches the
    /// light at 2 q − X = (2x, −0.5 + x / 4, 10): inside the open square for
    /// x ∈ (−1/2, 1/2), where `ea` is tangent (the light point has y < 0)
    /// and so is `eb` (|z − 4| = 6 > |2x|). X is farther from the light
    /// than q: far index 1. So the valid set is t ∈ [5/12, 7/12], ends at
    /// the light's sides x = ±1.
    #[test]
    fn crossing_edges_cast_the_fan_through_their_crossing() {
        use crate::contact::FanLines;
        let v = DVec3::new;
        let light = [v(-1.0, -1.0, 10.0), v(-1.0, 1.0, 10.0), v(1.0, 1.0, 10.0), v(1.0, -1.0, 10.0)];
        let lp = Lin::plane(light[0], light[1], light[2]);
        let e0 = [v(-3.0, -0.625, 7.0), v(3.0, 0.125, 7.0)];
        let ea = [v(-2.0, 0.0, 4.0), v(2.0, 0.0, 4.0)];
        let eb = [v(0.0, -2.0, 4.0), v(0.0, 2.0, 4.0)];
        let (w0, wa, wb) =
            ([v(0.0, -1.25, 7.0)], [v(0.0, -1.0, 4.0), v(0.0, 0.0, 3.0)], [v(1.0, 0.0, 5.0), v(1.0, 0.0, 3.0)]);
        let inp = EeenInput { edges: [e0, ea, eb], wings: [&w0, &wa, &wb], light: &light, light_plane: lp };
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            // The pair crosses inside both; the parameter edge is off their plane.
            let off = crossing_pair(ea, eb, e0, &pred).expect("a crossing inside both");
            assert_eq!(off, e0[0]);
            assert_eq!(crossing_pair(ea, [v(3.0, -2.0, 4.0), v(3.0, 2.0, 4.0)], e0, &pred), None, "outside ea");
            assert_eq!(crossing_pair(ea, [v(2.0, -2.0, 4.0), v(2.0, 2.0, 4.0)], e0, &pred), None, "at ea's end");
            assert_eq!(crossing_pair(ea, [v(-2.0, 1.0, 4.0), v(2.0, 1.0, 4.0)], e0, &pred), None, "parallel");
            let s = EeenSurface::crossing_fan(&inp, off, &pred).surface.expect("the crossing fan");
            let fan = s.fan.expect("a fan");
            assert_eq!(fan.apex, v(0.0, 0.0, 4.0));
            assert!(matches!(fan.plane, FanPlane::Through { .. }));
            for x in [e0[0], e0[1], fan.apex] {
                assert_eq!(fan.plane.sign(x, &pred), Sign::Zero, "{x}");
            }
            assert_ne!(fan.plane.sign(v(0.0, 0.0, 0.0), &pred), Sign::Zero);
            assert_eq!(s.intervals.len(), 1, "{:?}", s.intervals);
            let iv = s.intervals[0];
            assert!((iv.t[0] - 5.0 / 12.0).abs() < 1e-15 && (iv.t[1] - 7.0 / 12.0).abs() < 1e-15, "{iv:?}");
            assert!(matches!(iv.ends, [End::Root(_), End::Root(_)]), "{iv:?}");
            assert_eq!(iv.far, 1);
            // The geometry: light point, hits, the arc on the floor z = 0 at
            // X + (2/3)(X − L) = (−4x/3, 1/3 − x/6, 0).
            let quad = Quadric::eeen_fan(&inp, fan.apex);
            let arc = quad.arc_on(&quad.local_plane(&FacePlane { n: DVec3::Z, delta: 0.0 }));
            for k in 0..=8 {
                let t = iv.t[0] + (iv.t[1] - iv.t[0]) * k as f64 / 8.0;
                let x = 6.0 * t - 3.0;
                let near = |p: DVec3, q: DVec3| (p - q).length() < 1e-12;
                assert!(near(quad.light_point(t), v(2.0 * x, -0.5 + 0.25 * x, 10.0)), "{t}: {}", quad.light_point(t));
                assert!(near(quad.edge_point(1, t), fan.apex));
                assert!(near(quad.edge_point(2, t), v(x, -0.25 + 0.125 * x, 7.0)));
                assert!(near(arc.point(t), v(-4.0 * x / 3.0, 1.0 / 3.0 - x / 6.0, 0.0)), "{t}: {}", arc.point(t));
            }
            // The exact contact: beyond X only, over the closed interval.
            let lines = FanLines::Eeen { inp, plane: fan.plane };
            let meets = |tri: [DVec3; 3]| lines.meets(iv.ends, iv.far, &tri, &pred);
            assert!(meets([v(-5.0, -5.0, 0.0), v(5.0, -5.0, 0.0), v(0.0, 5.0, 0.0)]), "the floor");
            // At z = 1 the fan's trace runs from (1/2, 5/16) to (−1/2, 3/16)
            // (X + (X − L) / 2 = (−x, 1/4 − x/8, 1)): a piece past the end line
            // x = 1/2, t = 7/12, touching it only there counts.
            let end = v(-0.5, 0.1875, 1.0);
            assert!(meets([end, end + v(-1.0, 0.0, 0.0), end + v(-1.0, -1.0, 0.0)]), "touching the end line");
            assert!(!meets([end + v(-0.01, 0.0, 0.0), end + v(-1.0, 0.0, 0.0), end + v(-1.0, -1.0, 0.0)]));
            // A face through two points of the end line, off the plane.
            let f_end = [v(-0.25, 0.09375, 2.5), v(-0.5, 0.1875, 1.0), v(-1.0, 0.1875, 1.0)];
            assert!(meets(f_end), "along the end line");
            // Between the light and X (z = 5): not beyond the far feature.
            assert!(!meets([v(-5.0, -5.0, 5.0), v(5.0, -5.0, 5.0), v(0.0, 5.0, 5.0)]), "before X");
        }
        // Apart from the crossing rule the triple is the other fan, which has
        // no valid lines here (the parameter edge does not cross z = 4).
        let pair_first = EeenInput { edges: [ea, eb, e0], wings: [&wa, &wb, &w0], ..inp };
        assert_eq!(EeenSurface::fan(&pair_first, &Predicates::new(Mode::Exact)).surface, Err(EeenReject::NoValidLines));
    }

    /// The crossing pair of the test above under a diamond light (|x| + |y|
    /// < 1 at z = 10, facing down). A parameter edge in the plane 6x − 6y −
    /// z = −4 through X and the light edge (1, 0, 10)–(0, −1, 10): every line
    /// through X and it crosses the light plane on that edge's line, never
    /// through the open light: not cast (its lines only graze the edge). The
    /// same edge moved onto the diagonal x = y at z = 7, (a, a, 7) with a =
    /// −1.25 + 2.5 t: the line through X reaches the light at (2a, 2a, 10),
    /// inside for |a| < 1/4, with `ea` tangent for a < 0: t ∈ [2/5, 1/2].
    #[test]
    fn a_crossing_fan_whose_plane_holds_a_light_edge_is_not_cast() {
        let v = DVec3::new;
        let light = [v(1.0, 0.0, 10.0), v(0.0, -1.0, 10.0), v(-1.0, 0.0, 10.0), v(0.0, 1.0, 10.0)];
        let lp = Lin::plane(light[0], light[1], light[2]);
        let ea = [v(-2.0, 0.0, 4.0), v(2.0, 0.0, 4.0)];
        let eb = [v(0.0, -2.0, 4.0), v(0.0, 2.0, 4.0)];
        let (w0, wa, wb) =
            ([v(0.0, 1.0, 7.0)], [v(0.0, -1.0, 4.0), v(0.0, 0.0, 3.0)], [v(1.0, 0.0, 5.0), v(1.0, 0.0, 3.0)]);
        let grazing = [v(-1.0, -1.5, 7.0), v(1.5, 1.0, 7.0)];
        let diagonal = [v(-1.25, -1.25, 7.0), v(1.25, 1.25, 7.0)];
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            let inp = |e0| EeenInput { edges: [e0, ea, eb], wings: [&w0, &wa, &wb], light: &light, light_plane: lp };
            let off = crossing_pair(ea, eb, grazing, &pred).expect("the pair crosses inside both");
            assert_eq!(EeenSurface::crossing_fan(&inp(grazing), off, &pred).surface, Err(EeenReject::NoValidLines));
            let off = crossing_pair(ea, eb, diagonal, &pred).expect("the pair crosses inside both");
            let s = EeenSurface::crossing_fan(&inp(diagonal), off, &pred).surface.expect("a fan off the light edge");
            assert_eq!(s.intervals.len(), 1, "{:?}", s.intervals);
            let t = s.intervals[0].t;
            assert!((t[0] - 0.4).abs() < 1e-15 && (t[1] - 0.5).abs() < 1e-15, "{t:?}");
        }
    }
}
