//! Exact 2D visibility inside a planar wedge (DESIGN §6).
//!
//! Input: the wedge and, for each face crossing its plane, the face's traces in
//! the near region (candidate occluders) and the far region (candidate
//! receivers). Output: the first-hit pieces beyond the generating feature over
//! the unoccluded critical lines, and the occluded parameter ranges.
//!
//! The sweep is over the critical-line parameter. Its *events* — trace
//! endpoints and the first and last critical line — are sorted by an exact
//! angular comparison about the apex ([`orient_pts`]), so coincident endpoints
//! (shared edges, T-junctions) are merged exactly and a trace that covers only
//! one critical line is recognised exactly. Between consecutive events the set
//! of traces crossing each critical line is constant; an interval is occluded
//! when a near trace covers it, which is exact. Among the far traces the
//! nearest one is found by sampling the middle of each interval in floating
//! point, after splitting the interval where two far traces properly cross
//! (the *existence* of a crossing is decided exactly, its *position* in
//! floating point); traces on one common line are tied exactly, and all tied
//! faces receive the piece.
//!
//! A set of parameters of measure zero never creates or splits a curve: a
//! curve is a maximal run of parameter intervals with the same face first hit.

use crate::exact::{Lin, Pt, Weights, lin_at, orient_pts, orient_weights};
use crate::predicates::{Ball, Expansion, Interval};
use crate::predicates::{Field, Predicates, PreparedPlane, Sign};
use crate::wedge_triangle::PlanarWedge;
use glam::{DVec2, DVec3};
use std::cmp::Ordering;
use std::collections::BTreeMap;

/// One trace of a face in the wedge plane.
#[derive(Clone, Copy, Debug)]
pub struct Piece {
    /// The face.
    pub face: u32,
    /// The face's plane (positive in front).
    pub plane: Lin,
    /// Near region (occluder) or far region (receiver).
    pub near: bool,
    /// An occluder on the other side of the apex than the wedge's other near
    /// traces (EVn with the vertex nearer the light: between the light and the
    /// vertex), whose critical-line direction is therefore reversed.
    pub back: bool,
    /// The endpoints.
    pub ends: [Pt; 2],
}

/// A maximal piece of one face's first-hit set: a discontinuity segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// The face that receives it.
    pub face: u32,
    /// Generator parameters of its first and last critical line (floating point).
    pub u: [f64; 2],
    /// Its endpoints on the face (floating point).
    pub points: [DVec3; 2],
}

/// The result of [`solve`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Visibility {
    /// First-hit pieces beyond the generating feature, in parameter order.
    pub spans: Vec<Span>,
    /// Occluded ranges of the generator parameter, in order.
    pub occluded: Vec<[f64; 2]>,
    /// Whether near traces cover every critical line (exact: every elementary
    /// interval between the first and the last critical line is covered), so
    /// that no far trace can receive a span, whatever the far traces are.
    pub all_occluded: bool,
    /// Whether some critical line that no near trace covers meets no far
    /// trace either (exact: an elementary interval neither covered nor
    /// crossed by a far trace), so that light passing the feature there
    /// reaches none of the pieces' faces.
    pub unreceived: bool,
}

struct Entry {
    pt: Pt,
    rev: bool,
    /// The point's interval weights, for the rare decisions its ball leaves
    /// open (computed on first use).
    w: std::cell::OnceCell<Weights<Interval>>,
    /// A ball around the exact point: centre and radius ([`point_ball`], or
    /// [`point_box`]'s box; the radius grown by the rounding of the centre's
    /// coordinates, which the box's midpoint does not cover).
    c: DVec3,
    r: f64,
    /// Whether `theta` is also the output angle of the point (`c` is the
    /// point's [`Pt::approx`] and the direction is not reversed), so that
    /// the sweep need not compute it again.
    theta_out: bool,
    /// Angle of the critical line in the floating-point frame of the wedge,
    /// and a rigorous bound on its error (infinite when unknown).
    theta: f64,
    delta: f64,
}

/// The interval box of an exact point (from its interval weights).
fn point_box(pt: &Pt, w: &Weights<Interval>) -> (DVec3, f64) {
    match pt {
        Pt::At(x) => (*x, 0.0),
        Pt::Cross { .. } => {
            let ([(a, p), (b, q)], sign) = w.parts();
            let den = a.add(b);
            let den = if sign == Sign::Negative { den.neg() } else { den };
            if den.lo.is_nan() || den.lo <= 0.0 || !den.hi.is_finite() {
                return (pt.approx(), f64::INFINITY);
            }
            let mut c = DVec3::ZERO;
            let mut r2 = 0.0;
            for k in 0..3 {
                let n = a.mul(&Interval::point(p[k])).add(&b.mul(&Interval::point(q[k])));
                let n = if sign == Sign::Negative { n.neg() } else { n };
                // n / den with den > 0.
                let qs = [n.lo / den.lo, n.lo / den.hi, n.hi / den.lo, n.hi / den.hi];
                let lo = crate::predicates::interval::down(qs.iter().copied().fold(f64::INFINITY, f64::min));
                let hi = crate::predicates::interval::up(qs.iter().copied().fold(f64::NEG_INFINITY, f64::max));
                c[k] = 0.5 * (lo + hi);
                let h = 0.5 * (hi - lo) * (1.0 + 1e-12);
                r2 += h * h;
            }
            (c, r2.sqrt() * (1.0 + 1e-12))
        }
    }
}

impl Entry {
    fn weights(&self) -> &Weights<Interval> {
        self.w.get_or_init(|| Weights::of(&self.pt))
    }
}

/// A ball around an exact point: the point itself for an input point; for
/// the crossing of a line `p q` with an orientation plane (the usual case),
/// `c = p + (q − p) t` with `t = h(p) / (h(p) − h(q))` from the plane's
/// prepared values and a radius from their error bounds (`c` is then the
/// point's [`Pt::approx`], the same operations on the same values);
/// otherwise `None`.
///
/// With `|h(p) − ĥp| ≤ ep`, `|h(q) − ĥq| ≤ eq` and `d = ĥp − ĥq`, the exact
/// parameter differs from `ĥp / d` by at most `(|ĥp| (ep + eq) + ep |d|) /
/// (|d| (|d| − ep − eq))`; the rounding of `t` (two operations) and of `c`
/// (three per coordinate) add `2.5 ε |t|` and `2 ε (|p| + |q − p| |t|)`.
fn point_ball(pt: &Pt) -> Option<(DVec3, f64)> {
    match *pt {
        Pt::At(x) => Some((x, 0.0)),
        Pt::Cross { p, q, plane, .. } => {
            let (pp, false) = plane.prepared()? else { return None };
            let (t, dt) = crossing_parameter(&pp, p, q)?;
            let pq = q - p;
            let c = p + pq * t;
            let l1 = |v: DVec3| v.x.abs() + v.y.abs() + v.z.abs();
            let r = (pq.length() * dt + 2.0 * f64::EPSILON * (l1(p) + l1(pq) * t.abs())) * (1.0 + 1e-10);
            r.is_finite().then_some((c, r))
        }
    }
}

/// The parameter `t` of the crossing of the line `p + (q − p) t` with the
/// prepared plane, and a bound on its error (see [`point_ball`]); `None` when
/// the bounds cannot separate `h(p)` from `h(q)`.
fn crossing_parameter(pp: &PreparedPlane, p: DVec3, q: DVec3) -> Option<(f64, f64)> {
    let ((hp, ep), (hq, eq)) = (pp.value_bound(p), pp.value_bound(q));
    let d = hp - hq;
    let t = hp / d;
    let (dl, du) = (d.abs() * (1.0 - 2.0 * f64::EPSILON), d.abs() * (1.0 + 2.0 * f64::EPSILON));
    if !(t.is_finite() && dl > ep + eq) {
        return None;
    }
    let dt = (hp.abs() * (ep + eq) + ep * du) / (dl * (dl - ep - eq)) + 2.5 * f64::EPSILON * t.abs();
    dt.is_finite().then_some((t, dt))
}

/// Whether a piece's critical-line direction is reversed about the apex:
/// near traces of EV-like wedges and EvnFar's back traces.
fn reversed(wedge: &PlanarWedge, p: &Piece) -> bool {
    (p.near && wedge.near_reversed()) || p.back
}

/// The direction from the apex to `x`, reversed (through the apex) when `rev`.
fn apex_dir(wedge: &PlanarWedge, x: DVec3, rev: bool) -> DVec3 {
    let d = x - wedge.apex;
    if rev { -d } else { d }
}

/// The floating-point frame of the wedge plane: `e1` along the first critical
/// line, `e2` in the plane towards the last one (the generator endpoints lie
/// on the reversed side for EV-like wedges).
fn plane_frame(wedge: &PlanarWedge) -> (DVec3, DVec3) {
    let [w0, w1, w2] = wedge.plane_points;
    let nw = (w1 - w0).cross(w2 - w0).normalize_or_zero();
    let rev = wedge.near_reversed();
    let e1 = apex_dir(wedge, wedge.start.approx(), rev).normalize_or_zero();
    let mut e2 = nw.cross(e1);
    if apex_dir(wedge, wedge.end.approx(), rev).dot(e2) < 0.0 {
        e2 = -e2;
    }
    (e1, e2)
}

/// A floating-point screen for [`Visibility::all_occluded`]: `false` when the
/// near traces among `pieces` visibly leave a gap between the first and the
/// last critical line (wider than 1e-6 radians about the apex, far beyond
/// rounding), `true` otherwise.
///
/// It decides nothing by itself: `false` only tells a caller that running
/// [`solve`] on the occluders alone, to learn whether they hide every critical
/// line, would almost certainly answer no, so it can go straight to the full
/// solve. A wrong `false` costs time, never a result.
pub fn occluders_may_cover(wedge: &PlanarWedge, pieces: &[Piece]) -> bool {
    const GAP: f64 = 1e-6;
    let (e1, e2) = plane_frame(wedge);
    let theta = |x: DVec3, rev: bool| {
        let d = apex_dir(wedge, x, rev);
        d.dot(e2).atan2(d.dot(e1))
    };
    let t_end = theta(wedge.end.approx(), wedge.near_reversed());
    if !(t_end.is_finite() && t_end > GAP) {
        return true;
    }
    let mut spans: smallvec::SmallVec<[(f64, f64); 16]> = smallvec::SmallVec::new();
    for p in pieces.iter().filter(|p| p.near) {
        let [t0, t1] = p.ends.map(|e| theta(e.approx(), reversed(wedge, p)));
        if !(t0.is_finite() && t1.is_finite()) {
            return true;
        }
        spans.push((t0.min(t1), t0.max(t1)));
    }
    spans.sort_unstable_by(|x, y| x.0.total_cmp(&y.0));
    let mut reach = 0.0f64;
    for &(lo, hi) in &spans {
        if lo > reach + GAP {
            return false;
        }
        reach = reach.max(hi);
        if reach >= t_end {
            return true;
        }
    }
    reach + GAP >= t_end
}

/// Solves visibility inside `wedge` for the given traces.
pub fn solve(wedge: &PlanarWedge, pieces: &[Piece], pred: &Predicates) -> Visibility {
    let sweep = Sweep::new(wedge, pieces, pred);
    let order = sweep.order();
    let occluded = sweep.occlusion(&order);
    let all_occluded = occluded.iter().all(|&o| o);
    let theta = sweep.angles(&order);
    let lines = Lines2d::new(&sweep);
    let subs = sweep.winners(&order, &occluded, &theta, &lines);
    Visibility {
        spans: sweep.spans(&subs, &lines, theta[order.end]),
        occluded: sweep.occluded_ranges(&order, &occluded, &theta),
        all_occluded,
        unreceived: subs.unreceived,
    }
}

/// [`Visibility::all_occluded`] of [`solve`] for the same traces, without the
/// spans and occluded ranges (the same exact ordering and coverage; the
/// floating-point angles, sub-intervals and outputs are not computed).
pub fn all_occluded(wedge: &PlanarWedge, pieces: &[Piece], pred: &Predicates) -> bool {
    let sweep = Sweep::new(wedge, pieces, pred);
    sweep.occlusion(&sweep.order()).iter().all(|&o| o)
}

/// [`Visibility::all_occluded`] and [`Visibility::occluded`] of [`solve`]
/// for the same traces (the ranges empty when every line is occluded),
/// without the far traces' winners and spans.
pub fn occlusion(wedge: &PlanarWedge, pieces: &[Piece], pred: &Predicates) -> (bool, Vec<[f64; 2]>) {
    let sweep = Sweep::new(wedge, pieces, pred);
    let order = sweep.order();
    let occluded = sweep.occlusion(&order);
    if occluded.iter().all(|&o| o) {
        return (true, Vec::new());
    }
    let theta = sweep.angles(&order);
    (false, sweep.occluded_ranges(&order, &occluded, &theta))
}

/// One wedge's sweep over the critical-line parameter: the traces' endpoints
/// as [`Entry`]s in the wedge's floating-point frame, and the exact angular
/// comparison that orders them. Its phases, in order: [`Sweep::order`] (the
/// exact order and the elementary intervals), [`Sweep::occlusion`] (which
/// intervals a near trace covers), [`Sweep::winners`] (the nearest far trace
/// over each sub-interval), then the outputs ([`Sweep::spans`],
/// [`Sweep::occluded_ranges`]).
struct Sweep<'a> {
    wedge: &'a PlanarWedge,
    pieces: &'a [Piece],
    pred: &'a Predicates,
    /// The floating-point frame of the wedge plane: `e1` along the first
    /// critical line, `e2` in the plane towards the last one. Used for the
    /// angular keys (with rigorous error bounds), sampling and output, never
    /// alone for a decision.
    e1: DVec3,
    e2: DVec3,
    /// The exact orientation from the first critical line to the last.
    reference: Sign,
    /// 0 = start, 1 = end, then the two ends of every piece (`2 + 2 i + k`
    /// for end `k` of piece `i`), built once.
    entries: Vec<Entry>,
}

/// The exact order of the entries ([`Sweep::order`]).
struct Order {
    /// The pieces covering more than one critical line.
    live: Vec<usize>,
    /// Per entry, the rank of its group of equal entries.
    rank: Vec<usize>,
    /// Per group, its first entry.
    group_first: Vec<usize>,
    /// The ranks of the first and the last critical line: the elementary
    /// intervals are `k ∈ [start, end)`.
    start: usize,
    end: usize,
}

impl Order {
    /// The number of elementary intervals between the first and the last
    /// critical line.
    fn intervals(&self) -> usize {
        self.end.saturating_sub(self.start)
    }

    /// The intervals (a range of `0..intervals()`) live piece `i` covers.
    fn span_of(&self, i: usize) -> Option<(usize, usize)> {
        let (x, y) = (self.rank[2 + 2 * i], self.rank[3 + 2 * i]);
        let (lo, hi) = (x.min(y).max(self.start), x.max(y).min(self.end));
        (lo < hi).then(|| (lo - self.start, hi - self.start))
    }
}

/// Sub-intervals in parameter order with their winners
/// (`faces[w0..w1]`, ascending and distinct), as `(θ0, θ1, w0, w1)`.
struct Winners {
    subs: Vec<(f64, f64, usize, usize)>,
    faces: Vec<u32>,
    /// Some elementary interval is neither occluded nor crossed by a far trace.
    unreceived: bool,
}

/// The far pieces' traces as 2D segments in the wedge frame (origin at the
/// apex), each found once.
struct Lines2d {
    segs: Vec<Option<(DVec2, DVec2)>>,
}

impl Lines2d {
    fn new(sweep: &Sweep) -> Lines2d {
        let segs = sweep
            .pieces
            .iter()
            .map(|p| (!p.near).then(|| (sweep.to2(p.ends[0].approx()), sweep.to2(p.ends[1].approx()))))
            .collect();
        Lines2d { segs }
    }

    fn seg(&self, i: usize) -> (DVec2, DVec2) {
        self.segs[i].expect("far pieces have 2D lines")
    }

    /// The distance from the apex along the unit direction `m` to far piece
    /// `i`'s line.
    fn depth(&self, i: usize, m: DVec2) -> f64 {
        let (p0, p1) = self.seg(i);
        let d = p1 - p0;
        let den = m.perp_dot(d);
        if den == 0.0 { f64::INFINITY } else { p0.perp_dot(d) / den }
    }
}

/// The exact relation of two far pieces.
#[derive(Clone, Copy)]
struct Rel {
    /// On one common line.
    collinear: bool,
    /// Crossing properly.
    crossing: bool,
}

/// The pair relations asked for, computed on demand: a dense table over the
/// pieces when there are few (the usual case), a map otherwise; and each
/// piece's plane prepared once, on demand.
struct Relations {
    n: usize,
    dense: Vec<Option<Rel>>,
    sparse: BTreeMap<(usize, usize), Rel>,
    prepared: Vec<std::cell::OnceCell<Option<(PreparedPlane, bool)>>>,
}

impl Relations {
    const DENSE: usize = 96;

    fn new(n: usize) -> Relations {
        let dense = if n <= Self::DENSE { vec![None; n * n] } else { Vec::new() };
        let prepared = (0..n).map(|_| std::cell::OnceCell::new()).collect();
        Relations { n, dense, sparse: BTreeMap::new(), prepared }
    }

    fn get(&mut self, sweep: &Sweep, i: usize, j: usize) -> Rel {
        let key = (i.min(j), i.max(j));
        if let Some(r) =
            if self.n <= Self::DENSE { self.dense[key.0 * self.n + key.1] } else { self.sparse.get(&key).copied() }
        {
            return r;
        }
        let r = self.compute(sweep, key.0, key.1);
        if self.n <= Self::DENSE {
            self.dense[key.0 * self.n + key.1] = Some(r);
        } else {
            self.sparse.insert(key, r);
        }
        r
    }

    fn compute(&self, sweep: &Sweep, i: usize, j: usize) -> Rel {
        let si = self.ends_side(sweep, i, j);
        if si[0].is_zero() && si[1].is_zero() {
            return Rel { collinear: true, crossing: false };
        }
        let proper_i = si[0].as_i8() * si[1].as_i8() < 0;
        let crossing = proper_i && {
            let sj = self.ends_side(sweep, j, i);
            sj[0].as_i8() * sj[1].as_i8() < 0
        };
        Rel { collinear: false, crossing }
    }

    /// The sign of piece `j`'s plane at the ends of piece `i`: from the plane
    /// prepared and the end's ball where that proves it, else from the ends'
    /// interval weights (computed once with their entries), else exactly.
    fn ends_side(&self, sweep: &Sweep, i: usize, j: usize) -> [Sign; 2] {
        let h = &sweep.pieces[j].plane;
        let pp = self.prepared[j].get_or_init(|| h.prepared());
        [0, 1].map(|k| {
            let pt = &sweep.pieces[i].ends[k];
            let e = &sweep.entries[2 + 2 * i + k];
            if let Some((pp, negated)) = pp
                && let Some(s) = sweep.pred.orient3d_prepared_ball(pp, e.c, e.r)
            {
                return if *negated { s.flip() } else { s };
            }
            sweep.pred.sign_of_expr(|| lin_at::<Ball>(h, pt), || lin_at::<Expansion>(h, pt))
        })
    }
}

impl<'a> Sweep<'a> {
    fn new(wedge: &'a PlanarWedge, pieces: &'a [Piece], pred: &'a Predicates) -> Sweep<'a> {
        let (e1, e2) = plane_frame(wedge);
        let mut sweep = Sweep { wedge, pieces, pred, e1, e2, reference: Sign::Zero, entries: Vec::new() };
        // The generator endpoints lie on the light side for EV (reversed direction).
        let rev_ends = wedge.near_reversed();
        sweep.reference = sweep.orient(&wedge.start, rev_ends, &wedge.end, rev_ends);
        debug_assert!(!sweep.reference.is_zero());
        let mut entries = Vec::with_capacity(2 + 2 * pieces.len());
        entries.extend([sweep.entry(wedge.start, rev_ends), sweep.entry(wedge.end, rev_ends)]);
        for p in pieces {
            let rev = reversed(wedge, p);
            entries.extend([sweep.entry(p.ends[0], rev), sweep.entry(p.ends[1], rev)]);
        }
        sweep.entries = entries;
        sweep
    }

    /// The exact orientation of the critical lines through `x` and `y`
    /// (each reversed through the apex when `rx`, `ry`).
    fn orient(&self, x: &Pt, rx: bool, y: &Pt, ry: bool) -> Sign {
        let (a, z) = (self.wedge.apex, self.wedge.reference);
        let s = self.pred.sign_of_expr(|| orient_pts(a, x, y, z), || orient_pts(a, x, y, z));
        if rx != ry { s.flip() } else { s }
    }

    /// [`Sweep::orient`] of two entries, through their interval weights first.
    fn orient_entries(&self, x: &Entry, y: &Entry) -> Sign {
        let (a, z) = (self.wedge.apex, self.wedge.reference);
        let s = self.pred.decide(
            || orient_weights(a, x.weights(), y.weights(), z).sign(),
            || orient_pts::<Expansion>(a, &x.pt, &y.pt, z).sign(),
        );
        if x.rev != y.rev { s.flip() } else { s }
    }

    /// An input point known symbolically to lie on the line through the
    /// apex and `p` (`p` itself, or the other end of a crossing's line).
    fn ray_of(&self, p: &Pt) -> Option<DVec3> {
        let a = self.wedge.apex;
        match *p {
            Pt::At(x) if x != a => Some(x),
            Pt::Cross { p, q, .. } if p == a => Some(q),
            Pt::Cross { p, q, .. } if q == a => Some(p),
            _ => None,
        }
    }

    fn entry(&self, pt: Pt, rev: bool) -> Entry {
        let a = self.wedge.apex;
        let w = std::cell::OnceCell::new();
        let ball = point_ball(&pt);
        let theta_out = ball.is_some() && !rev;
        let (c, r) = ball.unwrap_or_else(|| point_box(&pt, w.get_or_init(|| Weights::of(&pt))));
        let d = if rev { a - c } else { c - a };
        let (x, y) = (d.dot(self.e1), d.dot(self.e2));
        let theta = y.atan2(x);
        let dist = d.length() - r;
        let delta = if dist > 0.0 && r < 0.5 * dist && theta.is_finite() {
            (r / dist) * 1.6 + 1e-12 + 8.0 * f64::EPSILON * theta.abs()
        } else {
            f64::INFINITY
        };
        let r = (r + 2.0 * f64::EPSILON * (c.x.abs() + c.y.abs() + c.z.abs())) * (1.0 + 1e-12);
        Entry { pt, rev, w, c, r, theta_out, theta, delta }
    }

    /// The exact angular order of two entries about the apex.
    fn cmp(&self, x: &Entry, y: &Entry) -> Ordering {
        // (The angles first: they are a function of the point and the
        // direction, so equal entries never pass this test, and comparing
        // two exact points costs more.)
        let gap = x.theta - y.theta;
        if gap.abs() > x.delta + y.delta {
            return if gap < 0.0 { Ordering::Less } else { Ordering::Greater };
        }
        if x.pt == y.pt && x.rev == y.rev {
            return Ordering::Equal;
        }
        if let (Some(rx), Some(ry)) = (self.ray_of(&x.pt), self.ray_of(&y.pt))
            && rx == ry
        {
            // Both on the line through the apex and one input point: the same
            // critical line (every point compared lies in the closed wedge).
            return Ordering::Equal;
        }
        let s = self.orient_entries(x, y);
        if s.is_zero() {
            Ordering::Equal
        } else if s == self.reference {
            Ordering::Less
        } else {
            Ordering::Greater
        }
    }

    /// The exact order: the live pieces (traces covering a single critical
    /// line are dropped, measure zero), the entries sorted and grouped.
    fn order(&self) -> Order {
        let (pieces, entries) = (self.pieces, &self.entries);
        let mut live: Vec<usize> = Vec::with_capacity(pieces.len());
        live.extend((0..pieces.len()).filter(|&i| {
            let p = &pieces[i];
            let (k0, k1) = (&entries[2 + 2 * i], &entries[3 + 2 * i]);
            if let (Some(r0), Some(r1)) = (self.ray_of(&p.ends[0]), self.ray_of(&p.ends[1]))
                && r0 == r1
            {
                return false;
            }
            if (k0.theta - k1.theta).abs() > k0.delta + k1.delta {
                return true;
            }
            let rev = reversed(self.wedge, p);
            !self.orient(&p.ends[0], rev, &p.ends[1], rev).is_zero()
        }));
        // The ends and the live pieces' entries, in that order, sorted.
        let mut order: Vec<usize> = Vec::with_capacity(2 + 2 * live.len());
        order.extend([0, 1].into_iter().chain(live.iter().flat_map(|&i| [2 + 2 * i, 3 + 2 * i])));
        order.sort_by(|&i, &j| self.cmp(&entries[i], &entries[j]));
        let mut rank = vec![0usize; entries.len()];
        let mut group_first: Vec<usize> = Vec::with_capacity(entries.len());
        for (k, &e) in order.iter().enumerate() {
            if k == 0 || self.cmp(&entries[order[k - 1]], &entries[e]) != Ordering::Equal {
                group_first.push(e);
            }
            rank[e] = group_first.len() - 1;
        }
        let (start, end) = (rank[0], rank[1]);
        Order { live, rank, group_first, start, end }
    }

    /// Per elementary interval, whether a near trace covers it (exact).
    fn occlusion(&self, ord: &Order) -> Vec<bool> {
        let n_int = ord.intervals();
        let mut near_cover = vec![0i32; n_int + 1];
        for (lo, hi) in ord.live.iter().filter(|&&i| self.pieces[i].near).filter_map(|&i| ord.span_of(i)) {
            near_cover[lo] += 1;
            near_cover[hi] -= 1;
        }
        let mut occluded: Vec<bool> = Vec::with_capacity(n_int);
        occluded.extend(near_cover[..n_int].iter().scan(0, |cover, &d| {
            *cover += d;
            Some(*cover > 0)
        }));
        occluded
    }

    /// The angle of each group in the frame, made non-decreasing (floating
    /// point, for sampling and output).
    fn angles(&self, ord: &Order) -> Vec<f64> {
        let mut theta: Vec<f64> = ord
            .group_first
            .iter()
            .map(|&e| {
                let e = &self.entries[e];
                if e.theta_out { e.theta } else { self.theta_of(apex_dir(self.wedge, e.pt.approx(), e.rev)) }
            })
            .collect();
        for k in 1..theta.len() {
            if theta[k] < theta[k - 1] {
                theta[k] = theta[k - 1];
            }
        }
        theta
    }

    fn theta_of(&self, d: DVec3) -> f64 {
        d.dot(self.e2).atan2(d.dot(self.e1))
    }

    fn to2(&self, x: DVec3) -> DVec2 {
        let a = self.wedge.apex;
        DVec2::new((x - a).dot(self.e1), (x - a).dot(self.e2))
    }

    /// The far traces over each interval, in piece order, flat:
    /// `ids[start[k]..start[k + 1]]` for interval `k`.
    fn far_lists(&self, ord: &Order) -> (Vec<usize>, Vec<usize>) {
        let n_int = ord.intervals();
        let mut far_spans: Vec<(usize, usize, usize)> = Vec::with_capacity(ord.live.len());
        far_spans.extend(
            ord.live
                .iter()
                .filter(|&&i| !self.pieces[i].near)
                .filter_map(|&i| ord.span_of(i).map(|(lo, hi)| (i, lo, hi))),
        );
        let mut start = vec![0usize; n_int + 1];
        for &(_, lo, hi) in &far_spans {
            for n in &mut start[lo + 1..=hi] {
                *n += 1;
            }
        }
        for k in 0..n_int {
            start[k + 1] += start[k];
        }
        let mut ids = vec![0usize; start[n_int]];
        let mut fill = start.clone();
        for &(i, lo, hi) in &far_spans {
            for f in &mut fill[lo..hi] {
                ids[*f] = i;
                *f += 1;
            }
        }
        (start, ids)
    }

    /// The nearest far traces over every unoccluded interval, after
    /// splitting it where two of them properly cross (the existence of a
    /// crossing exact, its position and the depths at each sub-interval's
    /// middle floating point; traces on one line tie exactly).
    fn winners(&self, ord: &Order, occluded: &[bool], theta: &[f64], lines: &Lines2d) -> Winners {
        let n_int = ord.intervals();
        let (far_start, far_ids) = self.far_lists(ord);
        let mut rel = Relations::new(self.pieces.len());
        let mut out = Winners { subs: Vec::with_capacity(n_int), faces: Vec::with_capacity(n_int), unreceived: false };
        let (mut cuts, mut ds, mut win): (Vec<f64>, Vec<f64>, Vec<u32>) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..n_int {
            let (t0, t1) = (theta[ord.start + k], theta[ord.start + k + 1]);
            let act = &far_ids[far_start[k]..far_start[k + 1]];
            if occluded[k] || act.is_empty() {
                out.unreceived |= !occluded[k];
                out.subs.push((t0, t1, out.faces.len(), out.faces.len()));
                continue;
            }
            cuts.clear();
            cuts.extend([t0, t1]);
            for x in 0..act.len() {
                for y in x + 1..act.len() {
                    if rel.get(self, act[x], act[y]).crossing {
                        let (p0, p1) = lines.seg(act[x]);
                        let (q0, q1) = lines.seg(act[y]);
                        let (d, e) = (p1 - p0, q1 - q0);
                        let den = d.perp_dot(e);
                        if den != 0.0 {
                            let t = (q0 - p0).perp_dot(e) / den;
                            let c = p0 + d * t;
                            let th = c.y.atan2(c.x);
                            if t0 < th && th < t1 {
                                cuts.push(th);
                            }
                        }
                    }
                }
            }
            cuts.sort_by(f64::total_cmp);
            for w in cuts.windows(2) {
                let mid = 0.5 * (w[0] + w[1]);
                let m = DVec2::new(mid.cos(), mid.sin());
                ds.clear();
                ds.extend(act.iter().map(|&i| lines.depth(i, m)));
                let mut best = 0;
                for x in 1..act.len() {
                    if ds[x] < ds[best] {
                        best = x;
                    }
                }
                win.clear();
                for x in 0..act.len() {
                    if x == best || ds[x] == ds[best] || rel.get(self, act[x], act[best]).collinear {
                        win.push(self.pieces[act[x]].face);
                    }
                }
                win.sort_unstable();
                win.dedup();
                let first = out.faces.len();
                out.faces.extend_from_slice(&win);
                out.subs.push((w[0], w[1], first, out.faces.len()));
            }
        }
        out
    }

    /// The generator parameter of the critical line at angle `th`.
    fn u_of(&self, th: f64) -> f64 {
        let g0 = self.to2(self.wedge.generator[0]);
        let g1 = self.to2(self.wedge.generator[1]);
        let m = DVec2::new(th.cos(), th.sin());
        let d = g1 - g0;
        let den = d.perp_dot(m);
        if den == 0.0 { f64::NAN } else { -g0.perp_dot(m) / den }
    }

    /// Runs of the same face over consecutive sub-intervals, as spans in
    /// parameter order (`t_end`: the last critical line's angle).
    fn spans(&self, w: &Winners, lines: &Lines2d, t_end: f64) -> Vec<Span> {
        // (Each face's far piece, by face; of repeats the last, as a map built
        // in piece order would keep.)
        let mut face_piece: Vec<(u32, usize)> =
            self.pieces.iter().enumerate().filter(|(_, p)| !p.near).map(|(i, p)| (p.face, i)).collect();
        face_piece.sort_by_key(|&(f, _)| f);
        let point_on = |face: u32, th: f64| -> DVec3 {
            let m = DVec2::new(th.cos(), th.sin());
            let n = face_piece.partition_point(|&(f, _)| f <= face);
            let t = match n.checked_sub(1).map(|n| face_piece[n]) {
                Some((f, i)) if f == face => lines.depth(i, m),
                _ => f64::NAN,
            };
            self.wedge.apex + (self.e1 * m.x + self.e2 * m.y) * t
        };
        let mut spans: Vec<(f64, u32, f64)> = Vec::new();
        // The faces of the runs open so far, ascending, with their starts.
        let mut open: Vec<(u32, f64)> = Vec::new();
        for &(lo, _hi, w0, w1) in &w.subs {
            let win = &w.faces[w0..w1];
            open.retain(|&(f, s)| {
                let keep = win.binary_search(&f).is_ok();
                if !keep {
                    spans.push((s, f, lo));
                }
                keep
            });
            for &f in win {
                if let Err(n) = open.binary_search_by_key(&f, |&(g, _)| g) {
                    open.insert(n, (f, lo));
                }
            }
        }
        for (f, s) in open {
            spans.push((s, f, t_end));
        }
        spans.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        spans
            .into_iter()
            .map(|(s, f, e)| Span {
                face: f,
                u: [self.u_of(s), self.u_of(e)],
                points: [point_on(f, s), point_on(f, e)],
            })
            .collect()
    }

    /// The maximal runs of occluded intervals, as generator parameters.
    fn occluded_ranges(&self, ord: &Order, occluded: &[bool], theta: &[f64]) -> Vec<[f64; 2]> {
        let n_int = ord.intervals();
        let mut out = Vec::new();
        let mut k = 0;
        while k < n_int {
            if occluded[k] {
                let s = k;
                while k < n_int && occluded[k] {
                    k += 1;
                }
                out.push([self.u_of(theta[ord.start + s]), self.u_of(theta[ord.start + k])]);
            } else {
                k += 1;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predicates::Mode;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    /// The crossing parameter's bound holds exactly: `t − dt ≤ t* ≤ t + dt`
    /// for the exact `t* = h(p) / (h(p) − h(q))`, checked in expansion
    /// arithmetic, for lines crossing the plane inside and outside `[p, q]`,
    /// nearly parallel ones and rounded coordinates at several scales; and
    /// the ball holds [`point_box`]'s box centre within the two radii.
    #[test]
    fn crossing_parameter_bound_holds_exactly() {
        let mut rnd = crate::test_uniform(31);
        let (mut checked, mut outside, mut refused) = (0, 0, 0);
        for i in 0..20000 {
            let scale = [1.0, 1e-4, 1e5][i % 3];
            let mut pt = || DVec3::new(rnd(), rnd(), rnd()) * scale + DVec3::splat(0.3 * scale);
            let (a, b, c) = (pt(), pt(), pt());
            let (p, mut q) = (pt(), pt());
            if i % 4 == 0 {
                // Nearly parallel to the plane.
                let n = (b - a).cross(c - a).normalize_or_zero();
                q = p + ((q - p) - n * n.dot(q - p)) + n * (scale * 1e-9 * rnd());
            }
            let pp = PreparedPlane::new(a, b, c);
            let Some((t, dt)) = crossing_parameter(&pp, p, q) else {
                refused += 1;
                continue;
            };
            let (hp, hq) = (Expansion::orient3d(a, b, c, p), Expansion::orient3d(a, b, c, q));
            let d = hp.sub(&hq);
            // sign(h(p) − τ d) · sign(d) is the sign of t* − τ.
            let side = |tau: f64| {
                let s = hp.sub(&Expansion::from_f64(tau).mul(&d)).sign().unwrap();
                if d.sign() == Some(Sign::Negative) { s.flip() } else { s }
            };
            assert_ne!(side(t - dt), Sign::Negative, "{a:?} {b:?} {c:?} {p:?} {q:?}: {t} {dt:e}");
            assert_ne!(side(t + dt), Sign::Positive, "{a:?} {b:?} {c:?} {p:?} {q:?}: {t} {dt:e}");
            checked += 1;
            outside += usize::from(!(0.0..=1.0).contains(&t));
            // Against the interval box of the same point.
            let lin = Lin::plane(a, b, c);
            if let Some(pt) = Pt::cross_line(p, q, lin, &Predicates::new(Mode::Fast))
                && let (Some((bc, br)), (xc, xr)) = (point_ball(&pt), point_box(&pt, &Weights::of(&pt)))
            {
                assert!(bc.distance(xc) <= br + xr, "{pt:?}: {bc:?} {br:e} vs {xc:?} {xr:e}");
                // The centre is the point's approximation, bit for bit (the
                // sweep reuses its angle as the output angle).
                assert_eq!(bc.to_array().map(f64::to_bits), pt.approx().to_array().map(f64::to_bits), "{pt:?}");
            }
        }
        assert!(checked > 15000 && outside > 5000 && refused < 2000, "{checked} {outside} {refused}");
    }

    /// Wedge in the plane z = 0: light vertex (0,3,0), edge (-1,1,0)-(1,1,0).
    /// Faces are thin triangles crossing z = 0, given by their trace (x0, y0)-(x1, y1).
    fn run(traces: &[(f64, f64, f64, f64)]) -> Visibility {
        let (w, pieces, pred) = pieces_of(traces);
        // The floating-point screen never rules out occluders that hide every
        // critical line.
        let near: Vec<Piece> = pieces.iter().filter(|p| p.near).copied().collect();
        let near_covered = solve(&w, &near, &pred).all_occluded;
        if near_covered {
            assert!(occluders_may_cover(&w, &pieces), "{traces:?}");
        }
        // The occlusion-only sweep answers as the whole one, on the
        // occluders and on every trace.
        let vis = solve(&w, &pieces, &pred);
        assert_eq!(all_occluded(&w, &near, &pred), near_covered, "{traces:?}");
        assert_eq!(all_occluded(&w, &pieces, &pred), vis.all_occluded, "{traces:?}");
        vis
    }

    /// The wedge of [`run`] and the pieces of the traces.
    fn pieces_of(traces: &[(f64, f64, f64, f64)]) -> (PlanarWedge, Vec<Piece>, Predicates) {
        let pred = Predicates::new(Mode::Exact);
        let w = PlanarWedge::ve(v(0.0, 3.0, 0.0), v(-1.0, 1.0, 0.0), v(1.0, 1.0, 0.0), v(0.0, 0.0, 1.0), None, &pred)
            .unwrap();
        let mut pieces = Vec::new();
        for (i, &(x0, y0, x1, y1)) in traces.iter().enumerate() {
            // A triangle whose trace in z = 0 is the given segment, facing up.
            let t = [v(x0, y0, -1.0), v(x1, y1, -1.0), v(x0, y0, 1.0)];
            let t2 = [v(x1, y1, -1.0), v(x1, y1, 1.0), v(x0, y0, 1.0)];
            for (k, tri) in [t, t2].into_iter().enumerate() {
                let cut = w.cut_triangle(tri, &pred);
                let plane = Lin::plane(tri[0], tri[1], tri[2]);
                let face = (2 * i + k) as u32;
                if let Some(ends) = cut.near {
                    pieces.push(Piece { face, plane, near: true, back: false, ends });
                }
                if let Some(ends) = cut.far {
                    pieces.push(Piece { face, plane, near: false, back: false, ends });
                }
            }
        }
        (w, pieces, pred)
    }

    #[test]
    fn floor_alone_receives_one_span() {
        let r = run(&[(-10.0, 0.0, 10.0, 0.0)]);
        // The floor quad is two triangles sharing the diagonal from (10,0,-1) to (-10,0,1),
        // which crosses z = 0 at x = 0: two spans meeting at u = 0.5.
        assert_eq!(r.spans.len(), 2, "{r:?}");
        assert!((r.spans[0].u[1] - 0.5).abs() < 1e-12 && (r.spans[1].u[0] - 0.5).abs() < 1e-12);
        assert!(r.occluded.is_empty());
        assert!((r.spans[0].points[0] - v(-1.5, 0.0, 0.0)).length() < 1e-12, "{:?}", r.spans[0]);
    }

    #[test]
    fn occluders_covering_every_critical_line_leave_no_span() {
        // Rays hit y = 2 at x = x_e / 2, x_e ∈ [−1, 1]: two occluders meeting at
        // x = 0.1 cover x ∈ [−0.6, 0.6] ⊇ [−0.5, 0.5], every critical line.
        let r = run(&[(-10.0, 0.0, 10.0, 0.0), (-0.6, 2.0, 0.1, 2.0), (0.1, 2.0, 0.6, 2.0)]);
        assert!(r.all_occluded && r.spans.is_empty(), "{r:?}");
        // A gap at the end of the range leaves it visible.
        let r = run(&[(-10.0, 0.0, 10.0, 0.0), (-0.6, 2.0, 0.45, 2.0)]);
        assert!(!r.all_occluded && !r.spans.is_empty(), "{r:?}");
        // The screen sees that gap (and a gap between two occluders), and
        // lets the covering pair through.
        for (traces, covers) in [
            (&[(-10.0, 0.0, 10.0, 0.0), (-0.6, 2.0, 0.45, 2.0)][..], false),
            (&[(-10.0, 0.0, 10.0, 0.0), (-0.6, 2.0, 0.0, 2.0), (0.1, 2.0, 0.6, 2.0)][..], false),
            (&[(-10.0, 0.0, 10.0, 0.0), (-0.6, 2.0, 0.1, 2.0), (0.1, 2.0, 0.6, 2.0)][..], true),
        ] {
            let (w, pieces, _) = pieces_of(traces);
            assert_eq!(occluders_may_cover(&w, &pieces), covers, "{traces:?}");
        }
    }

    #[test]
    fn near_occluder_splits_and_nearer_receiver_takes_over() {
        // Rays hit y = 2 at x = x_e / 2 and y = 0 at x = 1.5 x_e (x_e on the edge, u = (x_e + 1) / 2).
        // Occluder at y = 2 over x in [-0.2, 0.1]: blocks u in [0.3, 0.6].
        // A nearer receiver at y = 0.5 over x in [0.75, 1.5]: x_e in [0.6, 1.2], u in [0.8, 1].
        let r = run(&[(-10.0, 0.0, 10.0, 0.0), (-0.2, 2.0, 0.1, 2.0), (0.75, 0.5, 1.5, 0.5)]);
        assert!(!r.all_occluded);
        assert_eq!(r.occluded.len(), 1, "{r:?}");
        let [o0, o1] = r.occluded[0];
        assert!((o0 - 0.3).abs() < 1e-12 && (o1 - 0.6).abs() < 1e-12, "{o0} {o1}");
        let faces: Vec<u32> = r.spans.iter().map(|s| s.face).collect();
        assert!(faces.contains(&4) || faces.contains(&5), "{r:?}");
        let near_spans: Vec<&Span> = r.spans.iter().filter(|s| s.face >= 4).collect();
        let u0 = near_spans.iter().map(|s| s.u[0]).fold(f64::INFINITY, f64::min);
        assert!((u0 - 0.8).abs() < 1e-12, "{u0}");
        // Floor: [0, 0.3] on one triangle, [0.6, 0.8] on the other (its diagonal, at u = 0.5, is occluded).
        let floor: Vec<[f64; 2]> = r.spans.iter().filter(|s| s.face < 2).map(|s| s.u).collect();
        assert_eq!(floor.len(), 2, "{floor:?}");
        assert!(
            (floor[0][1] - 0.3).abs() < 1e-12 && (floor[1][0] - 0.6).abs() < 1e-12 && (floor[1][1] - 0.8).abs() < 1e-12
        );
    }
}
