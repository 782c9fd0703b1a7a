//! EEE surfaces: the ruled quadric of lines meeting a light edge and two
//! scene edges (DESIGN §4, Appendices A and B).
//!
//! The surface is parameterised by a point `q(t) = q0 + t (q1 − q0)`,
//! `t ∈ [0, 1]`, on the light edge: the critical line through `q(t)` is
//! `plane(q(t), e1) ∩ plane(q(t), e2)`.
//!
//! **Exact part.** Every validity condition (the line meets both segments, both
//! edges are tangent from `q(t)`, both hit points are in front of the light) is
//! the sign of an affine function of `q`, hence of `t`. The valid parameter set
//! is computed exactly: the values of each function at `t = 0` and `t = 1` are
//! evaluated with the interval filter and the exact fallback of
//! [`Predicates::decide`], their roots are sorted by exact comparisons, and each
//! elementary interval between consecutive roots is valid or not by the exact
//! signs. Whether a combination is an event is therefore decided exactly, and
//! is invariant under exact transforms. The order of the two edges along the
//! lines (which one is farther) is decided exactly at one parameter inside each
//! interval.
//!
//! **Floating-point part.** Which faces a quadric hits, where, and what is
//! visible are computed in f64 from the Plücker coordinates of the line, which
//! are quadratic in `t` (see [`Quadric`]): every change of the visible face is
//! a root of a quadratic or affine function of `t`, located by bisection on a
//! sign change to a parameter tolerance (`--eee-tolerance`). The curves are kept
//! as exact-form rational quadratic arcs ([`RationalArc`]); polylines are made
//! only at output.

pub use crate::contact::End;
use crate::exact::{Lin, Pt};
use crate::predicates::{Ball, Expansion, Field, Predicates, Sign, V3, cross, diff, dot, orient3d_in};
use glam::DVec3;

/// The inputs of one EEE surface.
#[derive(Clone, Copy, Debug)]
pub struct EeeInput<'a> {
    /// The light edge `q0, q1`.
    pub light_edge: [DVec3; 2],
    /// The two scene edges `(a_i, b_i)`.
    pub edges: [[DVec3; 2]; 2],
    /// Wing vertices of each scene edge (third vertices of its triangles).
    pub wings: [&'a [DVec3]; 2],
    /// The plane of a polygon light, positive in front; `None` for a segment light.
    pub light_plane: Option<Lin>,
}

/// Why a combination is not an EEE event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EeeReject {
    /// The scene edges share a vertex (the vertex's EV event covers it).
    SharesVertex,
    /// The scene edges are parallel and their plane meets the light edge at
    /// one of its endpoints: the fan's lines are those of that light
    /// vertex's VE events (counted, not cast twice).
    FanAtLightVertex,
    /// The critical lines do not form a one-parameter family (all three lines
    /// coplanar, or a scene edge's line meets every plane through the other).
    NoLineFamily,
    /// No parameter interval of positive length passes every validity test.
    NoValidLines,
}

impl EeeReject {
    /// The `skipped` reason name.
    pub fn reason(self) -> &'static str {
        match self {
            EeeReject::SharesVertex => "shares_vertex",
            EeeReject::FanAtLightVertex => "fan_at_light_vertex",
            EeeReject::NoLineFamily => "no_line_family",
            EeeReject::NoValidLines => "no_valid_lines",
        }
    }
}

/// One maximal valid parameter interval of an EEE surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EeeInterval {
    /// Parameter range on the light edge (f64 approximations of the exact ends;
    /// equal when the exact interval is narrower than f64 can separate).
    pub t: [f64; 2],
    /// Which scene edge (0 or 1) is farther from the light along the lines.
    pub far: usize,
    /// The exact ends: the roots of the affine conditions that bound the
    /// interval (the surface's numbering), or doubles where the end is 0 or 1
    /// or known only in floating point ([`crate::contact`]).
    pub ends: [End; 2],
}

/// A cast EEE surface: its exact valid parameter set.
#[derive(Clone, Debug, PartialEq)]
pub struct EeeSurface {
    /// The valid intervals, increasing.
    pub intervals: Vec<EeeInterval>,
    /// Cast under a degenerate rule of Appendix B (a planar fan: a scene edge
    /// coplanar with the light edge, the two scene edges coplanar, or parallel).
    pub degenerate: bool,
    /// Parallel scene edges (Appendix B): the critical lines form a planar fan
    /// with apex `Y = q(t)` at this parameter of the light edge, and the
    /// intervals are parameters `u ∈ [0, 1]` on the farther scene edge
    /// (from its first endpoint in position order).
    pub fan: Option<f64>,
}

pub use super::volumes::{box_planes, shaft_planes, tetrahedron_planes};

/// Where one scene edge's affine forms sit among the values
/// [`values_at_pair`] computes, functions of the light point `q`: the edge's
/// line crosses the plane through `q` and the other edge at `u = N / D`
/// along the edge (from its first endpoint).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct EdgeForms {
    /// `D`: zero where the edge's line is parallel to that plane.
    pub(crate) d: usize,
    /// `N`: zero where the crossing is the edge's first endpoint.
    pub(crate) n: usize,
    /// `R = D − N`: zero where it is the edge's second endpoint.
    pub(crate) r: usize,
    /// `M = h(p) D`: the light form at the crossing `p`, times `D`.
    pub(crate) m: usize,
}

impl EdgeForms {
    /// The endpoint (0 or 1) of the edge every line passes through where form
    /// `k` vanishes, when `k` is this edge's `N` or `R`.
    pub(crate) fn endpoint(&self, k: usize) -> Option<usize> {
        if k == self.n {
            Some(0)
        } else if k == self.r {
            Some(1)
        } else {
            None
        }
    }
}

/// The two scene edges' forms, in the order [`values_at_pair`] writes them.
pub(crate) const EDGE: [EdgeForms; 2] = [EdgeForms { d: 0, n: 1, r: 2, m: 6 }, EdgeForms { d: 3, n: 4, r: 5, m: 7 }];

/// Where the wing orientations start: first edge 0's (`orient(q, a, b, w)`
/// for each wing point `w` of the edge `a b`), then edge 1's.
pub(crate) const WINGS: usize = 8;

/// The place of each edge's wing orientations among the values.
pub(crate) fn wing_range(inp: &EeeInput, i: usize) -> std::ops::Range<usize> {
    let start = WINGS + if i == 0 { 0 } else { inp.wings[0].len() };
    start..start + inp.wings[i].len()
}

/// The light-side form `h`: the light plane, or for a segment light a plane
/// through the segment (the sign then only has to agree between the edges).
pub(crate) fn h_form(inp: &EeeInput) -> Lin {
    match inp.light_plane {
        Some(l) => l,
        None => {
            let [q0, q1] = inp.light_edge;
            let d = (q1 - q0).abs();
            let axis = if d.x <= d.y && d.x <= d.z {
                DVec3::X
            } else if d.y <= d.z {
                DVec3::Y
            } else {
                DVec3::Z
            };
            Lin { p: q0, u: [q0, q1], w: [DVec3::ZERO, axis] }
        }
    }
}

/// The values of every affine function at two points `q` (the ends of the
/// light edge, or of EEEn's parameter edge), with the parts that do not
/// depend on the point computed once: the same operations on the same
/// operands, so the same values.
pub(crate) fn values_at_pair<T: Field>(inp: &EeeInput, h: &Lin, q: [DVec3; 2], v0: &mut Vec<T>, v1: &mut Vec<T>) {
    let fixed = Fixed::new(inp, h);
    fixed.at(inp, q[0], v0);
    fixed.at(inp, q[1], v1);
}

/// The parts of [`values_at_pair`] that do not depend on the point `q`.
struct Fixed<T> {
    c12: V3<T>,
    x1: V3<T>,
    x2: V3<T>,
    ha: [T; 2],
    dh: [T; 2],
}

impl<T: Field> Fixed<T> {
    fn new(inp: &EeeInput, h: &Lin) -> Self {
        let [[a1, b1], [a2, b2]] = inp.edges;
        let d1 = diff::<T>(b1, a1);
        let d2 = diff::<T>(b2, a2);
        let hn = h.normal_in::<T>();
        let (ha1, hb1) = (h.eval_with(&hn, a1), h.eval_with(&hn, b1));
        let (ha2, hb2) = (h.eval_with(&hn, a2), h.eval_with(&hn, b2));
        Fixed {
            c12: cross(&d1, &d2),
            x1: cross(&diff::<T>(a1, a2), &d2),
            x2: cross(&diff::<T>(a2, a1), &d1),
            dh: [hb1.sub(&ha1), hb2.sub(&ha2)],
            ha: [ha1, ha2],
        }
    }

    fn at(&self, inp: &EeeInput, q: DVec3, out: &mut Vec<T>) {
        let [[a1, _], [a2, _]] = inp.edges;
        let qa1 = diff::<T>(q, a1);
        let qa2 = diff::<T>(q, a2);
        // u = N / D of each edge (see `EdgeForms`), in `EDGE`'s order.
        let dd1 = dot(&self.c12, &qa2);
        let nn1 = dot(&self.x1, &qa2).neg();
        let dd2 = dot(&self.c12, &qa1).neg();
        let nn2 = dot(&self.x2, &qa1).neg();
        // h(p_i) · D_i = h(a_i) D_i + (h(b_i) − h(a_i)) N_i.
        let mm1 = self.ha[0].mul(&dd1).add(&self.dh[0].mul(&nn1));
        let mm2 = self.ha[1].mul(&dd2).add(&self.dh[1].mul(&nn2));
        out.clear();
        // (Callers append a few more: room for them, so one allocation serves.)
        out.reserve(WINGS + 8 + inp.wings.iter().map(|w| w.len()).sum::<usize>());
        out.push(dd1.clone());
        out.push(nn1.clone());
        out.push(dd1.sub(&nn1));
        out.push(dd2.clone());
        out.push(nn2.clone());
        out.push(dd2.sub(&nn2));
        out.push(mm1);
        out.push(mm2);
        debug_assert_eq!(out.len(), WINGS);
        for (i, w) in inp.wings.iter().enumerate() {
            let [a, b] = inp.edges[i];
            for &x in w.iter() {
                out.push(orient3d_in::<T>(q, a, b, x));
            }
        }
    }
}

/// The exact end of an elementary interval bounded by `k` (an affine
/// function's index, or `usize::MAX` / `usize::MAX - 1` for 0 and 1) at the
/// double `t`.
pub(crate) fn end_of(k: usize, t: f64) -> End {
    if k >= usize::MAX - 1 { End::At(t) } else { End::Root(k as u32) }
}

fn sgn<T: Field>(x: &T) -> Option<Sign> {
    x.sign()
}

/// `f(t) = f0 + t (f1 − f0)`.
pub(crate) fn at_t<T: Field>(f0: &T, f1: &T, t: f64) -> T {
    T::from_f64(t).mul(&f1.sub(f0)).add(f0)
}

/// The elementary intervals of a family of affine functions of a parameter
/// `u ∈ [0, 1]`, given their exact values `v0` at 0 and `v1` at 1: roots
/// `f0 / (f0 − f1)` sorted by exact cross-multiplied comparisons and grouped
/// when equal. `cell(sign_of, start, end)` decides each interval from the
/// signs inside it (`start`, `end`: the function whose root bounds it, or
/// `usize::MAX` for 0 and `usize::MAX - 1` for 1) and returns its payload
/// when valid (`Some(None)` when not). `None` when some sign is undecided.
pub(crate) fn affine_cells<T: Field, R>(
    v0: &[T],
    v1: &[T],
    mut cell: impl FnMut(&dyn Fn(usize) -> Sign, usize, usize) -> Option<Option<R>>,
) -> Option<Vec<(usize, usize, R)>> {
    let n = v0.len();
    let mut s0 = Vec::with_capacity(n);
    let mut s1 = Vec::with_capacity(n);
    for k in 0..n {
        s0.push(sgn(&v0[k])?);
        s1.push(sgn(&v1[k])?);
    }
    // Functions with a root strictly inside (0, 1).
    let mut roots: Vec<usize> = (0..n).filter(|&k| s0[k].as_i8() * s1[k].as_i8() < 0).collect();
    // Exact comparison of roots r = f0 / (f0 − f1).
    let cmp = |a: usize, b: usize| -> Option<Sign> {
        let da = v0[a].sub(&v1[a]);
        let db = v0[b].sub(&v1[b]);
        let x = v0[a].mul(&db).sub(&v0[b].mul(&da));
        Some(sgn(&x)?.times(sgn(&da)?).times(sgn(&db)?))
    };
    // Insertion sort with a fallible comparator (a handful of roots).
    for i in 1..roots.len() {
        let mut j = i;
        while j > 0 {
            if cmp(roots[j - 1], roots[j])? == Sign::Positive {
                roots.swap(j - 1, j);
                j -= 1;
            } else {
                break;
            }
        }
    }
    // Group equal roots: rank[k] = index of the distinct root of function k.
    let mut distinct: Vec<usize> = Vec::new(); // representative function per distinct root
    let mut rank = vec![usize::MAX; n];
    for &r in &roots {
        if let Some(&last) = distinct.last()
            && cmp(last, r)? == Sign::Zero
        {
            rank[r] = distinct.len() - 1;
            continue;
        }
        distinct.push(r);
        rank[r] = distinct.len() - 1;
    }
    let mut out = Vec::new();
    // Elementary interval i lies between distinct root i − 1 and distinct root i.
    for i in 0..=distinct.len() {
        let sign_of = |k: usize| -> Sign {
            if rank[k] != usize::MAX {
                if i <= rank[k] { s0[k] } else { s1[k] }
            } else if s0[k] != Sign::Zero {
                s0[k]
            } else {
                s1[k]
            }
        };
        let start = if i == 0 { usize::MAX } else { distinct[i - 1] };
        let end = if i == distinct.len() { usize::MAX - 1 } else { distinct[i] };
        if let Some(r) = cell(&sign_of, start, end)? {
            out.push((start, end, r));
        }
    }
    Some(out)
}

/// A valid elementary interval of [`analyze`]: its end roots and far edge.
type Cell = (usize, usize, usize);

/// The exact analysis in the field `T`; `None` when some sign is undecided.
/// Returns, per valid elementary interval, the indices of its end roots in
/// `roots` (`usize::MAX` for 0 and `usize::MAX - 1` for 1) and the far edge.
fn analyze<T: Field>(inp: &EeeInput, h: &Lin, approx_roots: &[f64]) -> Option<Result<Vec<Cell>, EeeReject>> {
    let mut v0: Vec<T> = Vec::new();
    let mut v1: Vec<T> = Vec::new();
    values_at_pair(inp, h, inp.light_edge, &mut v0, &mut v1);
    // Identically vanishing D: no one-parameter family.
    for k in EDGE.map(|e| e.d) {
        if v0[k].sign()?.is_zero() && v1[k].sign()?.is_zero() {
            return Some(Err(EeeReject::NoLineFamily));
        }
    }
    let polygon = inp.light_plane.is_some();
    affine_cells(&v0, &v1, |sign_of, start, end| {
        let [e1, e2] = EDGE;
        let sd1 = sign_of(e1.d);
        let sd2 = sign_of(e2.d);
        if sd1.is_zero() || sd2.is_zero() {
            return Some(None);
        }
        if sign_of(e1.n) != sd1 || sign_of(e1.r) != sd1 || sign_of(e2.n) != sd2 || sign_of(e2.r) != sd2 {
            return Some(None);
        }
        let hs1 = sign_of(e1.m).times(sd1);
        let hs2 = sign_of(e2.m).times(sd2);
        if polygon {
            if hs1 != Sign::Positive || hs2 != Sign::Positive {
                return Some(None);
            }
        } else if hs1.is_zero() || hs1 != hs2 {
            return Some(None);
        }
        if !tangent(sign_of, wing_range(inp, 0), Sign::Positive)
            || !tangent(sign_of, wing_range(inp, 1), Sign::Positive)
        {
            return Some(None);
        }
        // The far edge: sign of h(p1) − h(p2) = (M1 D2 − M2 D1) / (D1 D2), times
        // the side σ of the lines (σ = +1 for a polygon light), at one inside
        // parameter.
        let lo = if start == usize::MAX { 0.0 } else { approx_roots[start] };
        let hi = if end == usize::MAX - 1 { 1.0 } else { approx_roots[end] };
        let tm = 0.5 * (lo + hi);
        let q = at_t(&v0[e1.m], &v1[e1.m], tm)
            .mul(&at_t(&v0[e2.d], &v1[e2.d], tm))
            .sub(&at_t(&v0[e2.m], &v1[e2.m], tm).mul(&at_t(&v0[e1.d], &v1[e1.d], tm)));
        let s = sgn(&q)?.times(sd1).times(sd2).times(hs1);
        Some(Some(if s == Sign::Negative { 1 } else { 0 }))
    })
    .map(Ok)
}

/// Whether the non-zero signs of the wing functions `range` (times `times`)
/// all agree and at least one is non-zero: the edge is tangent along the line.
pub(crate) fn tangent(sign_of: &dyn Fn(usize) -> Sign, range: std::ops::Range<usize>, times: Sign) -> bool {
    let mut seen = Sign::Zero;
    for k in range {
        let s = sign_of(k).times(times);
        if s.is_zero() {
            continue;
        }
        if seen.is_zero() {
            seen = s;
        } else if seen != s {
            return false;
        }
    }
    !seen.is_zero()
}

impl EeeSurface {
    /// The exact EEE surface of `inp`, or why there is none (Appendix B rules).
    pub fn new(inp: &EeeInput, pred: &Predicates) -> Result<EeeSurface, EeeReject> {
        let [[a1, b1], [a2, b2]] = inp.edges;
        if a1 == a2 || a1 == b2 || b1 == a2 || b1 == b2 {
            return Err(EeeReject::SharesVertex);
        }
        let parallel = pred.decide(|| parallel_in::<Ball>(a1, b1, a2, b2), || parallel_in::<Expansion>(a1, b1, a2, b2));
        if parallel {
            return fan_surface(inp, pred);
        }
        let h = h_form(inp);
        // f64 values for the parameter approximations (mode independent).
        let mut f0: Vec<f64> = Vec::new();
        let mut f1: Vec<f64> = Vec::new();
        values_at_pair(inp, &h, inp.light_edge, &mut f0, &mut f1);
        let approx: Vec<f64> = f0
            .iter()
            .zip(&f1)
            .map(|(&x0, &x1)| {
                let r = x0 / (x0 - x1);
                if r.is_finite() { r.clamp(0.0, 1.0) } else { 0.5 }
            })
            .collect();
        let raw = pred.decide(|| analyze::<Ball>(inp, &h, &approx), || analyze::<Expansion>(inp, &h, &approx))?;
        let t_of = |k: usize| match k {
            usize::MAX => 0.0,
            k if k == usize::MAX - 1 => 1.0,
            k => approx[k],
        };
        let mut intervals: Vec<EeeInterval> = Vec::new();
        for (s, e, far) in raw {
            let t = [t_of(s), t_of(e)];
            let t = [t[0], t[1].max(t[0])];
            let ends = [end_of(s, t[0]), end_of(e, t[1])];
            match intervals.last_mut() {
                // Adjacent elementary intervals (sharing a root) with the same order merge.
                Some(last) if last.far == far && last.t[1] == t[0] => {
                    last.t[1] = t[1];
                    last.ends[1] = ends[1];
                }
                _ => intervals.push(EeeInterval { t, far, ends }),
            }
        }
        if intervals.is_empty() {
            return Err(EeeReject::NoValidLines);
        }
        let [q0, q1] = inp.light_edge;
        let degenerate = pred.orient3d(q0, q1, a1, b1).is_zero()
            || pred.orient3d(q0, q1, a2, b2).is_zero()
            || pred.orient3d(a1, b1, a2, b2).is_zero();
        Ok(EeeSurface { intervals, degenerate, fan: None })
    }
}

/// The plane of a planar fan, as an exact affine function of a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FanPlane {
    /// The plane of three input points (`orient3d(a, b, c, ·)`).
    Points([DVec3; 3]),
    /// The plane through the input segment `edge` and the point `X` where
    /// the line of `line` crosses the plane of the three input points `cut`
    /// (an EEEn fan through the crossing of two scene edges: `X` is not an
    /// input point).
    Through {
        /// The segment the plane holds.
        edge: [DVec3; 2],
        /// The line whose crossing `X` the plane holds.
        line: [DVec3; 2],
        /// Three input points spanning a plane that `line` crosses at `X`.
        cut: [DVec3; 3],
    },
}

impl FanPlane {
    /// An affine function of `x` vanishing exactly on the plane (a fixed
    /// non-zero multiple of `orient3d` of the plane's points and `x`).
    pub(crate) fn value<T: Field>(&self, x: DVec3) -> T {
        match *self {
            FanPlane::Points([a, b, c]) => Lin::plane(a, b, c).eval_in::<T>(x),
            FanPlane::Through { edge: [e0, e1], line: [a, b], cut } => {
                // (hc(b) − hc(a)) · orient(e0, e1, X, x) with X = (hc(b) a − hc(a) b) / (hc(b) − hc(a)):
                // orient3d is affine in its third point.
                let hc = Lin::plane(cut[0], cut[1], cut[2]);
                let (ha, hb) = (hc.eval_in::<T>(a), hc.eval_in::<T>(b));
                hb.mul(&orient3d_in::<T>(e0, e1, a, x)).sub(&ha.mul(&orient3d_in::<T>(e0, e1, b, x)))
            }
        }
    }

    /// The exact side of `x` (up to one fixed sign for the plane).
    pub fn sign(&self, x: DVec3, pred: &Predicates) -> Sign {
        match *self {
            FanPlane::Points([a, b, c]) => Lin::plane(a, b, c).sign(x, pred),
            FanPlane::Through { .. } => pred.sign_of_expr(|| self.value::<Ball>(x), || self.value::<Expansion>(x)),
        }
    }

    /// A floating-point normal (for projections only).
    pub fn normal(&self) -> DVec3 {
        match *self {
            FanPlane::Points([a, b, c]) => (b - a).cross(c - a),
            FanPlane::Through { edge: [e0, e1], .. } => (e1 - e0).cross(self.crossing() - e0),
        }
    }

    /// `X` of [`FanPlane::Through`] in floating point (for [`FanPlane::Points`],
    /// its third point).
    pub fn crossing(&self) -> DVec3 {
        match *self {
            FanPlane::Points([_, _, c]) => c,
            FanPlane::Through { line: [a, b], cut, .. } => {
                let hc = Lin::plane(cut[0], cut[1], cut[2]);
                let (ha, hb): (f64, f64) = (hc.eval_in(a), hc.eval_in(b));
                (a * hb - b * ha) / (hb - ha)
            }
        }
    }
}

/// The affine functions of a fan at one point `p` of its far edge.
pub(crate) struct FanValues {
    pub(crate) q: [DVec3; 2],
    pub(crate) near: [DVec3; 2],
    pub(crate) h: Lin,
    pub(crate) p: DVec3,
}

impl FanValues {
    pub(crate) fn eval<T: Field>(&self) -> Vec<T> {
        let [q0, q1] = self.q;
        vec![
            orient3d_in::<T>(q0, q1, self.p, self.near[0]),
            orient3d_in::<T>(q0, q1, self.p, self.near[1]),
            self.h.eval_in::<T>(self.p),
        ]
    }
}

/// The valid cells of a fan: the line from the apex through `p(u)` passes
/// strictly inside the near edge, `p(u)` in front.
fn fan_cells<T: Field>(v0: &[T], v1: &[T], polygon: bool) -> Option<Vec<(usize, usize, ())>> {
    affine_cells(v0, v1, |sign_of, _, _| {
        let hs = sign_of(2);
        let ok = sign_of(0).times(sign_of(1)) == Sign::Negative
            && if polygon { hs == Sign::Positive } else { !hs.is_zero() };
        Some(ok.then_some(()))
    })
}

/// The planar fan of parallel scene edges (Appendix B): every critical line
/// lies in their common plane `P` and passes through `Y`, the crossing of the
/// light edge with `P` (an exact [`Pt`]). It is cast when `Y` is strictly
/// inside the light edge, both edges are tangent for `P` (their wings on one
/// side), one edge lies between `Y` and the other, and a set of positive
/// length of points `p(u)` of the farther edge sees `Y` through the nearer
/// edge (`orient(q0, q1, p(u), a_near)` and `… b_near` of opposite signs —
/// `plane(q0, q1, p(u))` cuts `P` along the line `Y p(u)`), in front of the
/// light (`h(p(u)) > 0`; on a ray from `Y` the nearer point is in front with
/// it). All are signs of affine functions of `u`, decided exactly.
fn fan_surface(inp: &EeeInput, pred: &Predicates) -> Result<EeeSurface, EeeReject> {
    let [[a1, b1], [a2, _]] = inp.edges;
    let [q0, q1] = inp.light_edge;
    // Both edges on one line: no one-parameter family.
    if pred.decide(|| parallel_in::<Ball>(a1, b1, a1, a2), || parallel_in::<Expansion>(a1, b1, a1, a2)) {
        return Err(EeeReject::NoLineFamily);
    }
    let pl = Lin::plane(a1, b1, a2);
    let (h0, h1) = (pred.orient3d(a1, b1, a2, q0), pred.orient3d(a1, b1, a2, q1));
    match (h0.is_zero(), h1.is_zero()) {
        (true, true) => return Err(EeeReject::NoLineFamily),
        (true, false) | (false, true) => return Err(EeeReject::FanAtLightVertex),
        _ if h0 == h1 => return Err(EeeReject::NoValidLines),
        _ => {}
    }
    // Tangency: every line's plane with either edge is P.
    for w in inp.wings {
        let signs: Vec<Sign> = w.iter().map(|&x| pred.orient3d(a1, b1, a2, x)).collect();
        if !tangent(&|k| signs[k], 0..signs.len(), Sign::Positive) {
            return Err(EeeReject::NoValidLines);
        }
    }
    // Which edge lies between Y and the other (sides within P, through a
    // plane that holds the edge and a light endpoint off P).
    let y = Pt::cross_known(q0, q1, pl, h0, h1);
    let off = if h0.is_zero() { q1 } else { q0 };
    let between = |[a, b]: [DVec3; 2], other: DVec3| {
        let l = Lin::plane(a, b, off);
        l.sign_at(&y, pred).times(pred.orient3d(a, b, off, other)) == Sign::Negative
    };
    let far = if between(inp.edges[0], a2) {
        1
    } else if between(inp.edges[1], a1) {
        0
    } else {
        return Err(EeeReject::NoValidLines);
    };
    let [an, bn] = inp.edges[1 - far];
    let [af, bf] = inp.edges[far];
    let h = h_form(inp);
    // Per point p of the far edge: the sides of the near endpoints of
    // plane(q0, q1, p), and h(p).
    let values = |p: DVec3| FanValues { q: inp.light_edge, near: [an, bn], h, p };
    let polygon = inp.light_plane.is_some();
    let raw = pred.decide(
        || fan_cells::<Ball>(&values(af).eval(), &values(bf).eval(), polygon),
        || fan_cells::<Expansion>(&values(af).eval(), &values(bf).eval(), polygon),
    );
    let (f0, f1) = (values(af).eval::<f64>(), values(bf).eval::<f64>());
    let u_of = |k: usize| match k {
        usize::MAX => 0.0,
        k if k == usize::MAX - 1 => 1.0,
        k => {
            let r = f0[k] / (f0[k] - f1[k]);
            if r.is_finite() { r.clamp(0.0, 1.0) } else { 0.5 }
        }
    };
    let mut intervals: Vec<EeeInterval> = Vec::new();
    for (s, e, ()) in raw {
        let t = [u_of(s), u_of(e).max(u_of(s))];
        let ends = [end_of(s, t[0]), end_of(e, t[1])];
        match intervals.last_mut() {
            Some(last) if last.t[1] == t[0] => {
                last.t[1] = t[1];
                last.ends[1] = ends[1];
            }
            _ => intervals.push(EeeInterval { t, far, ends }),
        }
    }
    if intervals.is_empty() {
        return Err(EeeReject::NoValidLines);
    }
    let (o0, o1) = (orient3d_in::<f64>(a1, b1, a2, q0), orient3d_in::<f64>(a1, b1, a2, q1));
    Ok(EeeSurface { intervals, degenerate: true, fan: Some((o0 / (o0 - o1)).clamp(0.0, 1.0)) })
}

pub(crate) fn parallel_in<T: Field>(a1: DVec3, b1: DVec3, a2: DVec3, b2: DVec3) -> Option<bool> {
    let c = cross(&diff::<T>(b1, a1), &diff::<T>(b2, a2));
    let mut all = true;
    for x in &c {
        all &= x.sign()?.is_zero();
    }
    Some(all)
}

/// `c0 + c1 t + c2 t²`.
#[inline]
pub fn poly2(c: [f64; 3], t: f64) -> f64 {
    c[0] + t * (c[1] + t * c[2])
}

#[inline]
pub(crate) fn poly2v(c: &[DVec3; 3], t: f64) -> DVec3 {
    c[0] + t * (c[1] + t * c[2])
}

/// Appends the roots of `c0 + c1 t + c2 t²` with a sign change inside
/// `(a, b)`, each located by bisection to a bracket narrower than `tol`;
/// returns the bisection steps taken (the cost of the tolerance).
pub fn roots_in(c: [f64; 3], a: f64, b: f64, tol: f64, out: &mut Vec<f64>) -> u64 {
    let mut steps = 0;
    let mut cuts = [a, b, b];
    let mut nc = 2;
    if c[2] != 0.0 {
        let tc = -c[1] / (2.0 * c[2]);
        if tc > a && tc < b {
            cuts = [a, tc, b];
            nc = 3;
        }
    }
    // Closed-form roots (the cancellation-free formulas), used to narrow each
    // bracket to `tol` at once when the sign change is confirmed there.
    let closed = quadratic_roots(c);
    for w in cuts[..nc].windows(2) {
        let (mut lo, mut hi) = (w[0], w[1]);
        let (flo, fhi) = (poly2(c, lo), poly2(c, hi));
        if !(flo < 0.0 && fhi > 0.0 || flo > 0.0 && fhi < 0.0) {
            continue;
        }
        let up = fhi > 0.0;
        let side = |t: f64| poly2(c, t) > 0.0;
        for r in closed.into_iter().flatten() {
            let (a, b) = ((r - 0.5 * tol).max(lo), (r + 0.5 * tol).min(hi));
            if a < b && a >= lo && b <= hi && side(a) != up && side(b) == up {
                lo = a;
                hi = b;
                break;
            }
        }
        while hi - lo > tol {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            steps += 1;
            if (poly2(c, mid) > 0.0) == up {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        out.push(0.5 * (lo + hi));
    }
    steps
}

/// The real roots of `c0 + c1 t + c2 t²` in floating point, by the formulas
/// that avoid cancellation (`None` where there is none).
pub(crate) fn quadratic_roots(c: [f64; 3]) -> [Option<f64>; 2] {
    let [c0, c1, c2] = c;
    if c2 == 0.0 {
        return [(c1 != 0.0).then(|| -c0 / c1), None];
    }
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc.is_nan() || disc < 0.0 {
        return [None, None];
    }
    let q = -0.5 * (c1 + c1.signum() * disc.sqrt());
    if q == 0.0 {
        return [Some(0.0), None];
    }
    [Some(q / c2), Some(c0 / q)]
}

/// A rational quadratic arc `X(t) = (A0 + A1 t + A2 t²) / (B0 + B1 t + B2 t²)`
/// over a parameter range: the exact form of an EEE curve on a face plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RationalArc {
    /// Numerator coefficients.
    pub num: [DVec3; 3],
    /// Denominator coefficients.
    pub den: [f64; 3],
}

impl RationalArc {
    /// The point at parameter `t`.
    pub fn point(&self, t: f64) -> DVec3 {
        poly2v(&self.num, t) / poly2(self.den, t)
    }

    /// A polyline through the arc over `[t0, t1]` whose chords deviate from the
    /// arc by at most about `tol` (absolute, measured at chord midpoints), with
    /// at most `max_points` points.
    pub fn polyline(&self, t0: f64, t1: f64, tol: f64, max_points: usize) -> Vec<DVec3> {
        let mut ts = vec![t0, t1];
        let mut i = 0;
        while i + 1 < ts.len() && ts.len() < max_points {
            let (a, b) = (ts[i], ts[i + 1]);
            let m = 0.5 * (a + b);
            let (pa, pb, pm) = (self.point(a), self.point(b), self.point(m));
            if (pm - 0.5 * (pa + pb)).length() > tol && m > a && m < b {
                ts.insert(i + 1, m);
            } else {
                i += 1;
            }
        }
        ts.into_iter().map(|t| self.point(t)).collect()
    }
}

/// The f64 dot product of the quadric geometry, summed `(x + y) + z`. (It
/// was summed in magnitude order, which keeps the rounded value under axis
/// permutations; that cost 12 % of the instructions of EEE + EVn + EEEn on
/// the interior and bought no count invariance: a permutation changes the
/// position order of edge endpoints, which re-parameterises the surfaces
/// anyway, and the counts are shown invariant either way,
/// `tests/suite/invariance.rs`.)
#[inline]
fn dot3(a: DVec3, b: DVec3) -> f64 {
    (a.x * b.x + a.y * b.y) + a.z * b.z
}

#[inline]
fn clen(a: DVec3) -> f64 {
    dot3(a, a).sqrt()
}

/// The f64 geometry of a cast EEE surface: the critical line `L(t)` in Plücker
/// coordinates `(w(t), m(t))`, both quadratic in `t`, as the intersection of
/// `plane(q(t), e1)` and `plane(q(t), e2)`.
///
/// Everything is computed relative to a local origin, the light edge's first
/// endpoint (exact translations then change no rounding; reflections change
/// no product of a dot product). Faces enter through [`Quadric::local`].
#[derive(Clone, Debug)]
pub struct Quadric {
    /// The local origin (global coordinates).
    pub(crate) o: DVec3,
    /// The parameter edge's direction (`q(t) = o + t dq`).
    pub(crate) dq: DVec3,
    /// The scene edges, local.
    pub(crate) edges: [[DVec3; 2]; 2],
    /// Plane normals `n_i(t) = d_i × (q(t) − a_i)`: `[n_i(0), slope]`.
    pub(crate) n: [[DVec3; 2]; 2],
    /// Direction coefficients.
    pub w: [DVec3; 3],
    /// Moment coefficients (local origin).
    pub m: [DVec3; 3],
    /// Where the critical lines start.
    pub(crate) source: Source,
}

/// The light plane in the local coordinates of origin `o`.
pub(crate) fn local_light_plane(lp: &Lin, o: DVec3) -> FacePlane {
    let n = (lp.u[1] - lp.u[0]).cross(lp.w[1] - lp.w[0]);
    FacePlane { n, delta: -dot3(n, lp.p - o) }
}

/// Where the critical lines of a [`Quadric`] start (their light point).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Source {
    /// EEE: at the parameter point `q(t)` on the light edge.
    Edge,
    /// EEEn: at their hit point on the light plane (local); `q(t)` is a point
    /// of the parameter scene edge.
    Plane(FacePlane),
    /// An EEE fan (parallel scene edges): at the fixed apex (local); `q(t)`
    /// is a point of the farther scene edge.
    Apex(DVec3),
    /// An EEEn fan ([`crate::EeenFan`]): at their hit point on the light
    /// plane (local), through the apex `Y` (local) on the third edge; `q(t)`
    /// is a point of the parameter edge.
    PlaneFan(FacePlane, DVec3),
}

/// A plane `n · x + δ = 0` in f64 (for the quadric geometry; local
/// coordinates of a [`Quadric`] when it comes from [`Quadric::local`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FacePlane {
    /// Normal `(b − a) × (c − a)`.
    pub n: DVec3,
    /// Offset `−n · a`.
    pub delta: f64,
}

impl FacePlane {
    /// The plane of a triangle.
    pub fn of(t: &[DVec3; 3]) -> FacePlane {
        let n = (t[1] - t[0]).cross(t[2] - t[0]);
        FacePlane { n, delta: -dot3(n, t[0]) }
    }
}

/// The edge lines of a local triangle as [`Quadric::hit`] reads them: per
/// edge `(r, s)` its moment `r × s`, its direction `s − r`, and their lengths.
#[derive(Clone, Copy, Debug)]
pub struct TriangleEdges {
    rs: [DVec3; 3],
    sr: [DVec3; 3],
    len: [[f64; 2]; 3],
}

impl TriangleEdges {
    /// The edges `(tri[k], tri[k + 1])`, `k = 0, 1, 2` (cyclically).
    pub fn of(tri: &[DVec3; 3]) -> TriangleEdges {
        let rs = [0, 1, 2].map(|k| tri[k].cross(tri[(k + 1) % 3]));
        let sr = [0, 1, 2].map(|k| tri[(k + 1) % 3] - tri[k]);
        let len = [0, 1, 2].map(|k| [clen(rs[k]), clen(sr[k])]);
        TriangleEdges { rs, sr, len }
    }
}

/// Where a critical line meets a face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hit {
    /// Not at all (or only at infinity).
    Miss,
    /// Between the light and the farther scene edge: occludes.
    Near,
    /// Beyond the farther scene edge, at this depth (increasing away from the light).
    Beyond(f64),
}

impl Hit {
    /// The hit at depth `s` along the critical line (0 at the light point,
    /// 1 at the farther scene edge): none at or before the light, at the far
    /// edge itself, or at infinity (or NaN).
    fn at_depth(s: f64) -> Hit {
        if s.is_nan() || s <= 0.0 || s.is_infinite() {
            Hit::Miss
        } else if s < 1.0 {
            Hit::Near
        } else if s > 1.0 {
            Hit::Beyond(s)
        } else {
            Hit::Miss
        }
    }
}

impl Quadric {
    /// The geometry of the surface of `inp`.
    pub fn new(inp: &EeeInput) -> Quadric {
        let [q0, q1] = inp.light_edge;
        let o = q0;
        let dq = q1 - q0;
        let edges = inp.edges.map(|[a, b]| [a - o, b - o]);
        let n = edges.map(|[a, b]| {
            let d = b - a;
            [d.cross(-a), d.cross(dq)]
        });
        // δ_i(t) = −n_i(t) · a_i.
        let del = [0, 1].map(|i| [-dot3(n[i][0], edges[i][0]), -dot3(n[i][1], edges[i][0])]);
        let (n1, n2) = (n[0], n[1]);
        let w = [n1[0].cross(n2[0]), n1[0].cross(n2[1]) + n1[1].cross(n2[0]), n1[1].cross(n2[1])];
        // m = δ1 n2 − δ2 n1.
        let (d1, d2) = (del[0], del[1]);
        let m = [
            d1[0] * n2[0] - d2[0] * n1[0],
            d1[0] * n2[1] + d1[1] * n2[0] - d2[0] * n1[1] - d2[1] * n1[0],
            d1[1] * n2[1] - d2[1] * n1[1],
        ];
        Quadric { o, dq, edges, n, w, m, source: Source::Edge }
    }

    /// The geometry of an EEE fan (parallel scene edges, [`EeeSurface::fan`]):
    /// the lines from the apex `q(t_apex)` on the light edge through the
    /// point `p(u)` of the farther edge `far`, parameterised by `u`; far index
    /// 2 (the parameter point) is that edge. The local origin is its first
    /// endpoint.
    pub fn fan(inp: &EeeInput, t_apex: f64, far: usize) -> Quadric {
        let [q0, q1] = inp.light_edge;
        let [a, b] = inp.edges[far];
        let o = a;
        let dq = b - a;
        let y = q0 + t_apex * (q1 - q0) - o;
        // L(u) = line(Y, p(u)), p(u) = u dq: w = p − Y, m = Y × p.
        let w = [-y, dq, DVec3::ZERO];
        let m = [DVec3::ZERO, y.cross(dq), DVec3::ZERO];
        let edges = inp.edges.map(|[a, b]| [a - o, b - o]);
        Quadric { o, dq, edges, n: [[DVec3::ZERO; 2]; 2], w, m, source: Source::Apex(y) }
    }

    /// A triangle (global coordinates) in local coordinates, with its plane.
    pub fn local(&self, tri: &[DVec3; 3]) -> ([DVec3; 3], FacePlane) {
        let t = self.local_triangle(tri);
        let pl = FacePlane::of(&t);
        (t, pl)
    }

    /// A triangle in local coordinates (the first half of [`Quadric::local`]).
    pub fn local_triangle(&self, tri: &[DVec3; 3]) -> [DVec3; 3] {
        tri.map(|p| p - self.o)
    }

    /// A plane given in global coordinates, in local coordinates.
    pub fn local_plane(&self, p: &FacePlane) -> FacePlane {
        FacePlane { n: p.n, delta: p.delta + dot3(p.n, self.o) }
    }

    /// The light point of the critical line at `t` (global): `q(t)` on the
    /// light edge, or for EEEn its hit point on the light plane.
    pub fn light_point(&self, t: f64) -> DVec3 {
        self.light_local(t) + self.o
    }

    fn light_local(&self, t: f64) -> DVec3 {
        let p = t * self.dq;
        match &self.source {
            Source::Edge => p,
            Source::Plane(lp) | Source::PlaneFan(lp, _) => {
                let w = poly2v(&self.w, t);
                p - (dot3(lp.n, p) + lp.delta) / dot3(lp.n, w) * w
            }
            Source::Apex(y) => *y,
        }
    }

    fn edge_point_local(&self, i: usize, t: f64) -> DVec3 {
        let j = 1 - i;
        let [a, b] = self.edges[i];
        let nj = self.n[j][0] + t * self.n[j][1];
        let aj = self.edges[j][0];
        let d = b - a;
        let u = -dot3(nj, a - aj) / dot3(nj, d);
        a + u * d
    }

    /// Where the critical line at `t` meets scene edge `i` (global); for EEEn,
    /// `i = 2` is the parameter edge (the point `q(t)`).
    pub fn edge_point(&self, i: usize, t: f64) -> DVec3 {
        self.far_local(i, t) + self.o
    }

    fn far_local(&self, i: usize, t: f64) -> DVec3 {
        match (&self.source, i) {
            (_, 2) => t * self.dq,
            (Source::PlaneFan(_, y), 1) => *y,
            (Source::PlaneFan(_, y), _) => {
                // Y + λ (q(t) − Y) on the line a + μ d of the fan's other edge.
                let [a, b] = self.edges[0];
                let (w, d) = (t * self.dq - *y, b - a);
                let wd = w.cross(d);
                *y + dot3((a - *y).cross(d), wd) / dot3(wd, wd) * w
            }
            _ => self.edge_point_local(i, t),
        }
    }

    /// Whether `L(t)` misses the local triangle `tri` for every `t` in
    /// `[a, b]`, shown with a wide margin: the side products of two of its
    /// edges keep strictly opposite signs over the whole range, each away
    /// from zero by 10⁻⁹ of a bound on its terms (so [`Quadric::hit`], whose
    /// side products are these times one common factor and whose noise
    /// threshold is 10⁻¹² of the same terms, finds a miss at every `t`).
    /// `false` decides nothing. A cheap screen before
    /// [`Quadric::face_breakpoints`], for faces outside a fan's plane.
    pub fn misses_face(&self, tri: &[DVec3; 3], (a, b): (f64, f64)) -> bool {
        // (L1 norms: upper bounds of the Euclidean ones, without roots.)
        let l1 = |v: DVec3| v.x.abs() + v.y.abs() + v.z.abs();
        let big = a.abs().max(b.abs());
        let bound = |c: &[DVec3; 3]| l1(c[0]) + big * (l1(c[1]) + big * l1(c[2]));
        let (bw, bm) = (bound(&self.w), bound(&self.m));
        // Per edge: +1 / −1 when the side product keeps that sign with the
        // margin over [a, b], 0 otherwise.
        let side = |k: usize| -> i8 {
            let (r, s) = (tri[k], tri[(k + 1) % 3]);
            let (me, we) = (r.cross(s), s - r);
            let c = self.side_poly(we, me);
            let margin = 1e-9 * (bw * l1(me) + l1(we) * bm);
            let (fa, fb) = (poly2(c, a), poly2(c, b));
            let (mut lo, mut hi) = (fa.min(fb), fa.max(fb));
            if c[2] != 0.0 {
                let tc = -c[1] / (2.0 * c[2]);
                if tc > a && tc < b {
                    let fc = poly2(c, tc);
                    lo = lo.min(fc);
                    hi = hi.max(fc);
                }
            }
            if lo > margin {
                1
            } else if hi < -margin {
                -1
            } else {
                0
            }
        };
        let (s0, s1) = (side(0), side(1));
        if s0 * s1 < 0 {
            return true;
        }
        // The third edge must take the sign opposite to a strict one.
        let strict = s0 + s1;
        strict != 0 && side(2) * strict < 0
    }

    /// The side product of `L(t)` with the line `(wE, mE)` (local), as a quadratic in `t`.
    pub fn side_poly(&self, we: DVec3, me: DVec3) -> [f64; 3] {
        [0, 1, 2].map(|k| dot3(self.w[k], me) + dot3(we, self.m[k]))
    }

    /// The hit point of `L(t)` on a plane (local), as a rational quadratic arc
    /// in global coordinates.
    pub fn arc_on(&self, p: &FacePlane) -> RationalArc {
        let den = [0, 1, 2].map(|k| dot3(p.n, self.w[k]));
        RationalArc { num: [0, 1, 2].map(|k| p.n.cross(self.m[k]) - p.delta * self.w[k] + den[k] * self.o), den }
    }

    fn line_local(&self, t: f64, far: usize) -> (DVec3, DVec3) {
        let q = self.light_local(t);
        (q, self.far_local(far, t) - q)
    }

    /// The critical line at `t` as the light point and the direction to the
    /// farther edge's hit point (so that the line parameter is 1 there), global.
    pub fn line_at(&self, t: f64, far: usize) -> (DVec3, DVec3) {
        let (q, d) = self.line_local(t, far);
        (q + self.o, d)
    }

    /// Where the critical line at `t` meets the plane of a local triangle (global).
    pub fn point_on(&self, t: f64, far: usize, pl: &FacePlane) -> DVec3 {
        let (q, dir) = self.line_local(t, far);
        q - (dot3(pl.n, q) + pl.delta) / dot3(pl.n, dir) * dir + self.o
    }

    /// Classifies the hit of the critical line at `t` on the local triangle
    /// `tri` (plane `pl`), with `far` the farther scene edge. The depth of a
    /// hit is its line parameter: 0 at the light point, 1 at the farther edge.
    pub fn hit(&self, t: f64, far: usize, tri: &[DVec3; 3], pl: &FacePlane) -> Hit {
        self.hit_edges(t, far, &TriangleEdges::of(tri), pl)
    }

    /// [`Quadric::hit`] with the triangle's edge lines computed beforehand
    /// (the same values: for one face tested at many `t`).
    pub fn hit_edges(&self, t: f64, far: usize, edges: &TriangleEdges, pl: &FacePlane) -> Hit {
        let (q, dir) = self.line_local(t, far);
        let m = q.cross(dir);
        let (ldir, lm) = (clen(dir), clen(m));
        // Side products with the edges; those within rounding noise of zero
        // count as zero. The line passes through the triangle when the others
        // agree and at least two are non-zero (a line in the plane, or through
        // a vertex only, does not hit).
        let (mut pos, mut neg) = (0, 0);
        for k in 0..3 {
            let (rs, sr) = (edges.rs[k], edges.sr[k]);
            let v = dot3(dir, rs) + dot3(sr, m);
            let noise = 1e-12 * (ldir * edges.len[k][0] + edges.len[k][1] * lm);
            if v > noise {
                pos += 1;
            } else if v < -noise {
                neg += 1;
            }
        }
        if pos > 0 && neg > 0 || pos + neg < 2 {
            return Hit::Miss;
        }
        let den = dot3(pl.n, dir);
        Hit::at_depth(-(dot3(pl.n, q) + pl.delta) / den)
    }

    /// Classifies the hit of the critical line at `t` on the segment `(r, s)`
    /// (global) that lies in a fan's plane: a face touching the plane along
    /// that edge meets the fan's lines only there. Depth as in [`Quadric::hit`].
    pub fn hit_segment(&self, t: f64, far: usize, r: DVec3, s: DVec3) -> Hit {
        let (q, dir) = self.line_local(t, far);
        let (r, e) = (r - self.o, s - r);
        // q + λ dir = r + μ e, both lines in one plane (least squares).
        let w0 = q - r;
        let (a, b, c) = (dot3(dir, dir), dot3(dir, e), dot3(e, e));
        let (d, f) = (dot3(dir, w0), dot3(e, w0));
        let den = a * c - b * b;
        if den.is_nan() || den <= 0.0 {
            return Hit::Miss;
        }
        let mu = (a * f - b * d) / den;
        if !(mu > 0.0 && mu < 1.0) {
            return Hit::Miss;
        }
        Hit::at_depth((b * f - c * d) / den)
    }

    /// The parameters in `(a, b)` where the hit of a local face may change: the
    /// line crosses a triangle edge, becomes parallel to the plane, passes
    /// through the far edge's crossing with the plane, or through the plane at
    /// the light. The face is given by its edge lines ([`TriangleEdges`]) and
    /// plane.
    pub fn face_breakpoints(
        &self,
        edges: &TriangleEdges,
        pl: &FacePlane,
        far: usize,
        (a, b): (f64, f64),
        tol: f64,
        out: &mut Vec<f64>,
    ) -> u64 {
        let mut steps = 0;
        for k in 0..3 {
            steps += roots_in(self.side_poly(edges.sr[k], edges.rs[k]), a, b, tol, out);
        }
        steps += roots_in([0, 1, 2].map(|k| dot3(pl.n, self.w[k])), a, b, tol, out);
        // q(t) on the plane (q(0) is the local origin).
        let l0 = pl.delta;
        let l1 = dot3(pl.n, self.dq) + pl.delta;
        steps += roots_in([l0, l1 - l0, 0.0], a, b, tol, out);
        // EEEn: the light point on the plane (the line meets the line where
        // the light plane crosses the face plane). A fan's apex is fixed.
        if let Source::Plane(lp) | Source::PlaneFan(lp, _) = &self.source {
            steps += self.crossing_breakpoints(lp, pl, (a, b), tol, out);
        }
        if far == 2 {
            // The far point is q(t) itself: its crossing is the root above.
            return steps;
        }
        if let Source::PlaneFan(_, y) = self.source {
            // The apex is fixed; the other edge's hit point crosses the plane
            // where the line passes through Z = line(e) ∩ plane: (Z − Y) ×
            // (q(t) − Y) = 0, along the fan plane's normal Y × dq.
            let [ae, be] = self.edges[0];
            let de = be - ae;
            let den = dot3(pl.n, de);
            if far == 0 && den != 0.0 {
                let z = ae - (dot3(pl.n, ae) + pl.delta) / den * de;
                let np = y.cross(self.dq);
                let f = |q: DVec3| dot3((z - y).cross(q - y), np);
                let (f0, f1) = (f(DVec3::ZERO), f(self.dq));
                steps += roots_in([f0, f1 - f0, 0.0], a, b, tol, out);
            }
            return steps;
        }
        // Through Z = line(e_far) ∩ plane: orient(q(t), a_near, b_near, Z) = 0.
        let [af, bf] = self.edges[far];
        let df = bf - af;
        let den = dot3(pl.n, df);
        if den != 0.0 {
            let z = af - (dot3(pl.n, af) + pl.delta) / den * df;
            let [an, bn] = self.edges[1 - far];
            let o = |q: DVec3| dot3((an - q).cross(bn - q), z - q);
            let (o0, o1) = (o(DVec3::ZERO), o(self.dq));
            steps += roots_in([o0, o1 - o0, 0.0], a, b, tol, out);
        }
        steps
    }

    /// Parameters in `(a, b)` where the hits on two (local) planes may change
    /// depth order: `L(t)` meets the line where the planes cross.
    pub fn crossing_breakpoints(
        &self,
        p: &FacePlane,
        q: &FacePlane,
        (a, b): (f64, f64),
        tol: f64,
        out: &mut Vec<f64>,
    ) -> u64 {
        let we = p.n.cross(q.n);
        if we == DVec3::ZERO {
            return 0;
        }
        let me = p.delta * q.n - q.delta * p.n;
        roots_in(self.side_poly(we, me), a, b, tol, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Mode;

    /// Rulings of the hyperboloid x² + y² − z² = 1: family A at angle θ.
    fn ruling_a(theta: f64, s: f64) -> DVec3 {
        DVec3::new(theta.cos() - s * theta.sin(), theta.sin() + s * theta.cos(), s)
    }

    #[test]
    fn hyperboloid_intervals_and_arc() {
        // B-line φ meets A(θ) at height tan((φ − θ)/2).
        let (t0, t1, t2) = (0.6f64, 0.3f64, 0.0f64);
        let z = |phi: f64, th: f64| ((phi - th) / 2.0).tan();
        let (pa, pb) = (0.9f64, 1.3f64);
        let light = [ruling_a(t0, z(pa, t0)), ruling_a(t0, z(pb, t0))];
        let e1 = [ruling_a(t1, z(pa - 0.2, t1)), ruling_a(t1, z(pb + 0.2, t1))];
        let e2 = [ruling_a(t2, z(pa - 0.2, t2)), ruling_a(t2, z(pb + 0.2, t2))];
        // A wing far off each edge's plane family (below the surface).
        let w1 = [0.5 * (e1[0] + e1[1]) * 0.5];
        let w2 = [0.5 * (e2[0] + e2[1]) * 0.5];
        let inp = EeeInput { light_edge: light, edges: [e1, e2], wings: [&w1, &w2], light_plane: None };
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            let s = EeeSurface::new(&inp, &pred).expect("an event");
            assert!(!s.degenerate);
            assert_eq!(s.intervals.len(), 1, "{:?}", s.intervals);
            let iv = s.intervals[0];
            assert!(iv.t[0] < 1e-12 && iv.t[1] > 1.0 - 1e-12, "{iv:?}");
            assert_eq!(iv.far, 1, "e2 is higher, hence farther");
            let quad = Quadric::new(&inp);
            let plane = quad.local_plane(&FacePlane { n: DVec3::Z, delta: -2.0 });
            let arc = quad.arc_on(&plane);
            for k in 0..=20 {
                let t = k as f64 / 20.0;
                let x = arc.point(t);
                let r = x.x * x.x + x.y * x.y - x.z * x.z;
                assert!((r - 1.0).abs() < 1e-9, "t {t}: {r}");
                assert!((x.z - 2.0).abs() < 1e-12);
            }
            for k in 0..=10 {
                let t = k as f64 / 10.0;
                let p1 = quad.edge_point(0, t);
                let p2 = quad.edge_point(1, t);
                let q = quad.light_point(t);
                // Collinear with the light point and on the hyperboloid.
                assert!((p1 - q).cross(p2 - q).length() < 1e-12);
                for p in [p1, p2] {
                    assert!((p.x * p.x + p.y * p.y - p.z * p.z - 1.0).abs() < 1e-12);
                }
            }
        }
    }

    /// The screen before the breakpoint search: wherever it says a face is
    /// missed, the hit test misses it at every sampled parameter (random
    /// quadrics of random edges, random triangles and ranges); it does
    /// screen out faces, and never one that some line hits.
    #[test]
    fn missed_faces_are_missed_by_every_line() {
        let mut rnd = crate::test_uniform(0x9e37_79b9_7f4a_7c15u64);
        let mut p = move |s: f64| DVec3::new(s * rnd(), s * rnd(), s * rnd());
        let (mut screened, mut hit_somewhere) = (0, 0);
        for case in 0..3000 {
            let (light, e1, e2) = ([p(1.0), p(1.0)], [p(2.0), p(2.0)], [p(3.0), p(3.0)]);
            let inp = EeeInput { light_edge: light, edges: [e1, e2], wings: [&[], &[]], light_plane: None };
            let quad = Quadric::new(&inp);
            let (tri, pl) = quad.local(&[p(4.0), p(4.0), p(4.0)]);
            let (x, y) = ((1.0 + p(1.0).x) / 2.0, (1.0 + p(1.0).y) / 2.0);
            let (a, b) = (x.min(y), x.max(y));
            let missed = quad.misses_face(&tri, (a, b));
            let mut hit = false;
            for k in 0..=200 {
                let t = a + (b - a) * k as f64 / 200.0;
                for far in [0, 1] {
                    hit |= quad.hit(t, far, &tri, &pl) != Hit::Miss;
                }
            }
            assert!(!(missed && hit), "case {case}: a screened face is hit");
            screened += usize::from(missed);
            hit_somewhere += usize::from(hit);
        }
        assert!(screened > 500 && hit_somewhere > 100, "{screened} screened, {hit_somewhere} hit");
    }

    #[test]
    fn roots_are_bracketed() {
        let mut out = Vec::new();
        // (t − 0.25)(t − 0.75)
        roots_in([0.1875, -1.0, 1.0], 0.0, 1.0, 1e-12, &mut out);
        assert_eq!(out.len(), 2);
        assert!((out[0] - 0.25).abs() < 1e-11 && (out[1] - 0.75).abs() < 1e-11);
    }
}
