//! Planar discontinuity wedges (VE, EV and EVn surfaces) and their exact
//! intersection with triangles.
//!
//! A wedge lies in the plane `W` through three input points and is swept by the
//! critical lines through an *apex* and the points of a *generator* segment:
//!
//! * **VE**: apex the light vertex `l`, generator the scene edge `a b`; the
//!   surface is `{ l + s (q − l) : q ∈ valid part of a b, s > 1 }`.
//! * **EV**: apex the scene vertex `v`, generator the light edge `la lb`; the
//!   surface is `{ v + s (v − q) : q ∈ la lb, s > 0 }`.
//! * **EVn**: apex the scene vertex `v`, generator the scene edge `a b`,
//!   restricted to the critical lines that meet the light polygon; like EV
//!   when the edge lies between the light and `v`, like VE when `v` does
//!   ([`PlanarWedge::evn`]).
//!
//! Along each critical line the *near* part (between the light and the
//! generating feature) must be free for the event to be seen, and the *far*
//! part carries the surface. Both parts are convex regions of `W` bounded by
//! lines through input points, so clipping a triangle's trace in `W` to them is
//! exact (see [`crate::exact`]).

use crate::exact::{Bound, Clip, Constraint, Lin, Pt, Weights, clip_segment, clip_values, lin_at, lin_at_weights};
use crate::plane::Plane;
use crate::predicates::{Ball, Expansion, Field};
use crate::predicates::{FormFilter, Predicates, PreparedBatch, PreparedPlane, Sign};
use glam::DVec3;

/// Which event class a planar wedge belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WedgeKind {
    /// Light vertex + scene edge.
    Ve,
    /// Light edge + scene vertex.
    Ev,
    /// Non-emitter EVn, the scene edge between the light and the vertex: the
    /// critical lines run light → edge → vertex, the surface lies beyond the
    /// vertex (EV-like, the edge takes the light edge's place).
    EvnNear,
    /// Non-emitter EVn, the vertex between the light and the edge: the critical
    /// lines run light → vertex → edge, the surface lies beyond the edge
    /// (VE-like, the vertex takes the light vertex's place).
    EvnFar,
}

/// Why a wedge could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum WedgeError {
    /// The apex and the generator are collinear: no plane.
    Collinear,
    /// The reference point lies in the wedge plane.
    ReferenceInPlane,
    /// No part of the generator is strictly in front of the light.
    BehindLight,
}

/// A planar discontinuity wedge, held exactly.
#[derive(Clone, Debug)]
pub struct PlanarWedge {
    /// VE or EV.
    pub kind: WedgeKind,
    /// Point all critical lines pass through (light vertex for VE, scene vertex for EV).
    pub apex: DVec3,
    /// The segment the critical lines are parameterised along (`u ∈ [0, 1]` from
    /// `generator[0]` to `generator[1]`): the scene edge for VE, the light edge for EV.
    pub generator: [DVec3; 2],
    /// Three input points spanning the wedge plane `W`.
    pub plane_points: [DVec3; 3],
    /// An input point strictly off `W`, the reference for in-plane orientations.
    pub reference: DVec3,
    /// The first critical line is the one through the apex and `start`.
    pub start: Pt,
    /// The last critical line is the one through the apex and `end`.
    pub end: Pt,
    hit: Vec<Constraint>,
    near: Vec<Constraint>,
    far: Vec<Constraint>,
    /// Index in `near` / `far` of the line that separates them (feature or light
    /// line), whose pieces lying on it are not visibility pieces.
    near_border: Option<usize>,
    far_border: Option<usize>,
    /// The far clip decides the hit clip where it is more than a point and
    /// off the far border line: `hit` is `far` with the border constraint
    /// strict, plus constraints that hold strictly on the closed far region
    /// but for its apex (VE whose edge lies wholly in front of the light
    /// plane, or without one; EV: the depth line meets the far cone in its
    /// apex alone), so such a part keeps all but at most one point in `hit`.
    hit_from_far: bool,
    /// EVn: the region behind the apex on the light side (EvnFar) that must be
    /// free as well; empty otherwise.
    back: Vec<Constraint>,
    /// EVn: the light plane (index 2 of `near` for EvnNear, of `back` for
    /// EvnFar), the two constraints bounding the valid lines, and the points
    /// standing for the first and last critical line in the region whose
    /// traces are cut at the light plane (see [`Self::evn`]).
    evn: Option<EvnClip>,
    /// The distinct linear forms of `hit`, `near`, `far` and `back` (the
    /// regions share their bounding lines), and per constraint of each list
    /// (in that order) the index of its form: [`Self::cut_triangle`]
    /// evaluates each form once per triangle.
    forms: Vec<Lin>,
    form_of: [Vec<u8>; 4],
    /// The plane `W` of `plane_points`, prepared.
    w_prepared: PreparedPlane,
    /// Per form of `forms`, its filter for the exclusion test and the filter
    /// values ([`prepare`]).
    forms_prepared: Vec<FormPrep>,
    /// The prepared planes of `forms_prepared` side by side, evaluated
    /// together at each vertex by [`Self::cut_triangle`].
    forms_batch: PreparedBatch,
}

/// A constraint form prepared for the cut's filters ([`prepare`]).
#[derive(Clone, Copy, Debug)]
enum FormPrep {
    /// An orientation of input points, as [`Lin::sign_fast`] reads it:
    /// `orient3d(p, u₁, w₁, ·)`, or `orient3d(p, u₁, w₀, ·)` negated (`true`).
    Orient(PreparedPlane, bool),
    /// Any other form: its floating-point filter (exact signs through
    /// [`Lin::sign_fast`]).
    General(FormFilter),
}

/// A [`PreparedBatch`]'s values and bounds at one point.
type Batch = ([f64; PreparedBatch::LANES], [f64; PreparedBatch::LANES]);

/// The most distinct constraint forms a wedge has (EVn: its VE or EV
/// wedge's four, the two range planes and the light plane, the back
/// region's sides being the VE sides), with room: the cut keeps per-form
/// values in arrays of this length.
const MAX_FORMS: usize = 10;

/// How EVn occluder traces are cut at the light plane (see [`PlanarWedge::evn`]).
#[derive(Clone, Debug)]
struct EvnClip {
    light: Lin,
    /// The constraints bounding the first and last critical line, inside
    /// towards the valid range, as seen in the region whose traces are cut.
    range: [Constraint; 2],
    /// Stand-ins for the first and last critical line: points of those lines in
    /// the region whose traces are cut at the light plane.
    ends: [Pt; 2],
}

/// How a triangle meets a wedge.
#[derive(Clone, Debug, Default)]
pub struct TriangleCut {
    /// The closed triangle meets the surface (beyond the generating features).
    pub intersects: bool,
    /// The triangle lies in the wedge plane.
    pub coplanar: bool,
    /// The trace of the triangle in the near region (a candidate occluder).
    pub near: Option<[Pt; 2]>,
    /// The trace of the triangle in the far region (a candidate receiver).
    pub far: Option<[Pt; 2]>,
    /// EvnFar: the trace in the region between the light and the apex (a
    /// candidate occluder whose critical-line direction is reversed).
    pub back: Option<[Pt; 2]>,
    /// [`PlanarWedge::cut_triangle_near`]: the far trace is not empty; its
    /// points were not built (`far` is `None` there), and
    /// [`PlanarWedge::cut_triangle_far`] builds them from this.
    pub far_pending: Option<PendingFar>,
}

/// A far trace decided but not built: its exact clip of the triangle's trace
/// and how to rebuild the trace's two ends (see [`PlanarWedge::cut_triangle_far`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PendingFar {
    clip: Clip,
    ends: [TraceEnd; 2],
}

/// One end of a triangle's trace in the wedge plane.
#[derive(Clone, Copy, Debug, PartialEq)]
enum TraceEnd {
    /// A vertex of the triangle, or an input point of the wedge on an edge.
    At(DVec3),
    /// The crossing of the edge from vertex `i` to vertex `j` with the wedge
    /// plane, where the plane's signs are `si`, `sj`.
    Edge { i: u8, j: u8, si: Sign, sj: Sign },
}

impl TraceEnd {
    /// The exact point, for triangle `tri` and the wedge plane `w`.
    fn pt(self, tri: &[DVec3; 3], w: Lin) -> Pt {
        match self {
            TraceEnd::At(x) => Pt::At(x),
            TraceEnd::Edge { i, j, si, sj } => Pt::cross_known(tri[i as usize], tri[j as usize], w, si, sj),
        }
    }
}

/// A form prepared for the cut's filters.
fn prepare(l: &Lin) -> FormPrep {
    match l.prepared() {
        Some((pp, negated)) => FormPrep::Orient(pp, negated),
        None => FormPrep::General(FormFilter::new(l.p, l.u, l.w)),
    }
}

/// The sign of the constraint form `lin` (before a constraint's `flip`) at
/// `x`, as [`Constraint::excludes_triangle`] finds it: through the form's prepared
/// orientation when it has one (the same sign: `sign_fast` of an
/// orientation form is that orientation, negated where `negated`), else
/// through its filter where that proves the sign.
#[inline]
fn form_sign(lin: &Lin, prep: &FormPrep, x: DVec3, pred: &Predicates) -> Sign {
    match prep {
        FormPrep::Orient(pp, negated) => {
            let s = pred.orient3d_prepared(pp, x);
            if *negated { s.flip() } else { s }
        }
        FormPrep::General(f) => f.sign(pred, x).unwrap_or_else(|| lin.sign_fast(x, pred)),
    }
}

/// Whether a point where the form of `c` has sign `s` lies outside `c`
/// (strictly, or on the boundary of a strict constraint): a triangle all of
/// whose vertices do is excluded ([`Constraint::excludes_triangle`]).
#[inline]
fn excluded_by(c: &Constraint, s: Sign) -> bool {
    let s = if c.flip { s.flip() } else { s };
    s == Sign::Negative || (c.strict && s == Sign::Zero)
}

/// A triangle's plane as an exact form and prepared (the same exact signs as
/// `orient3d` of its vertices).
fn triangle_planes(tri: &[DVec3; 3]) -> (Lin, PreparedPlane) {
    (Lin::plane(tri[0], tri[1], tri[2]), PreparedPlane::new(tri[0], tri[1], tri[2]))
}

/// The exact point of a clip bound: an end of the segment, or where the
/// segment's plane `tplane` crosses the constraint's line.
fn bound_pt(
    b: Bound,
    e0: &Pt,
    e1: &Pt,
    cons: &[Constraint],
    tplane: Lin,
    tprep: &PreparedPlane,
    pred: &Predicates,
) -> Pt {
    match b {
        Bound::Start => *e0,
        Bound::End => *e1,
        Bound::Cross(i) => {
            let [p, q] = cons[i].line.expect("visibility constraints are lines through input points");
            Pt::cross_line_prepared(p, q, tplane, tprep, pred).expect("a clipped crossing is transversal")
        }
    }
}

/// `h(e0)·L(e1) − h(e1)·L(e0)` (each value scaled by a positive factor of its
/// point): the sign of `h` where the segment `[e0, e1]` crosses `L = 0`, up to
/// the sign of `L(e1) − L(e0)`.
fn cut_value<T: Field>(h: &Lin, light: &Lin, e0: &Pt, e1: &Pt) -> T {
    let (h0, h1) = (lin_at::<T>(h, e0), lin_at::<T>(h, e1));
    let (l0, l1) = (lin_at::<T>(light, e0), lin_at::<T>(light, e1));
    h0.mul(&l1).sub(&h1.mul(&l0))
}

/// Whether `x` lies exactly on the open segment `(p, q)`.
fn on_open_segment(pred: &Predicates, p: DVec3, q: DVec3, x: DVec3) -> bool {
    let (lo, hi) = (p.min(q), p.max(q));
    if x == p || x == q || (x.cmplt(lo) | x.cmpgt(hi)).any() {
        return false;
    }
    let pr = |i: usize, j: usize| pred.orient2d([p[i], p[j]], [q[i], q[j]], [x[i], x[j]]).is_zero();
    pr(0, 1) && pr(1, 2) && pr(0, 2)
}

/// A constraint "same side of line (p, q) as `toward`" (or the opposite side).
fn side(
    p: DVec3,
    q: DVec3,
    z: DVec3,
    toward: DVec3,
    away: bool,
    strict: bool,
    pred: &Predicates,
) -> Result<Constraint, WedgeError> {
    let lin = Lin { p, u: [p, q], w: [p, z] };
    let s = lin.sign(toward, pred);
    if s.is_zero() {
        return Err(WedgeError::Collinear);
    }
    let inside_positive = (s == Sign::Positive) != away;
    Ok(Constraint { lin, flip: !inside_positive, strict, line: Some([p, q]) })
}

impl PlanarWedge {
    /// The VE wedge of light vertex `l` and scene edge `a b`. `z` is an input point
    /// off the plane `(l, a, b)`; `light`, when the light is a polygon, is its plane
    /// (positive in front): the surface keeps only critical lines through points
    /// of `a b` strictly in front of it.
    pub fn ve(
        l: DVec3,
        a: DVec3,
        b: DVec3,
        z: DVec3,
        light: Option<Lin>,
        pred: &Predicates,
    ) -> Result<PlanarWedge, WedgeError> {
        Ok(Self::ve_unindexed(l, a, b, z, light, pred)?.indexed())
    }

    /// [`Self::ve`] before [`Self::indexed`] (EVn builds on it, then indexes
    /// once its own constraints are in).
    fn ve_unindexed(
        l: DVec3,
        a: DVec3,
        b: DVec3,
        z: DVec3,
        light: Option<Lin>,
        pred: &Predicates,
    ) -> Result<PlanarWedge, WedgeError> {
        if pred.orient3d(l, a, b, z).is_zero() {
            return Err(WedgeError::ReferenceInPlane);
        }
        let (mut start, mut end) = (Pt::At(a), Pt::At(b));
        // (The light plane is positive on the whole far region, but for the
        // apex on it, when it is positive at a and b: see `hit_from_far`.)
        let mut edge_in_front = true;
        if let Some(lp) = light {
            let (sa, sb) = (lp.sign(a, pred), lp.sign(b, pred));
            let front = (sa == Sign::Positive, sb == Sign::Positive);
            edge_in_front = front == (true, true);
            match front {
                (false, false) => return Err(WedgeError::BehindLight),
                (true, true) => {}
                (false, true) => start = Pt::cross_known(a, b, lp, sa, sb),
                (true, false) => end = Pt::cross_known(a, b, lp, sa, sb),
            }
        }
        let la = side(l, a, z, b, false, false, pred)?;
        let lb = side(l, b, z, a, false, false, pred)?;
        let ab_far = side(a, b, z, l, true, false, pred)?;
        let ab_near = side(a, b, z, l, false, false, pred)?;
        let mut hit = Vec::with_capacity(4);
        hit.extend([la, lb, Constraint { strict: true, ..ab_far }]);
        if let Some(lp) = light {
            hit.push(Constraint { lin: lp, flip: false, strict: true, line: None });
        }
        Ok(PlanarWedge {
            kind: WedgeKind::Ve,
            apex: l,
            generator: [a, b],
            plane_points: [l, a, b],
            reference: z,
            start,
            end,
            hit,
            near: vec![la, lb, ab_near],
            far: vec![la, lb, ab_far],
            near_border: Some(2),
            far_border: Some(2),
            hit_from_far: edge_in_front,
            back: Vec::new(),
            evn: None,
            forms: Vec::new(),
            form_of: Default::default(),
            w_prepared: PreparedPlane::default(), // (by `indexed`)
            forms_prepared: Vec::new(),
            forms_batch: PreparedBatch::default(),
        })
    }

    /// The EV wedge of light edge `la lb` and scene vertex `v`; `z` is an input
    /// point off the plane `(la, lb, v)`.
    pub fn ev(la: DVec3, lb: DVec3, v: DVec3, z: DVec3, pred: &Predicates) -> Result<PlanarWedge, WedgeError> {
        Ok(Self::ev_unindexed(la, lb, v, z, pred)?.indexed())
    }

    /// [`Self::ev`] before [`Self::indexed`] (as [`Self::ve_unindexed`]).
    fn ev_unindexed(la: DVec3, lb: DVec3, v: DVec3, z: DVec3, pred: &Predicates) -> Result<PlanarWedge, WedgeError> {
        if pred.orient3d(la, lb, v, z).is_zero() {
            return Err(WedgeError::ReferenceInPlane);
        }
        let a_far = side(la, v, z, lb, true, false, pred)?;
        let b_far = side(lb, v, z, la, true, false, pred)?;
        let a_near = side(la, v, z, lb, false, false, pred)?;
        let b_near = side(lb, v, z, la, false, false, pred)?;
        let light_line = side(la, lb, z, v, false, false, pred)?;
        // Depth: the line through v parallel to the light edge; beyond it, away from la.
        let depth = Lin { p: v, u: [la, lb], w: [v, z] };
        let s = depth.sign(la, pred);
        if s.is_zero() {
            return Err(WedgeError::Collinear);
        }
        let depth_c = Constraint { lin: depth, flip: s == Sign::Positive, strict: true, line: None };
        Ok(PlanarWedge {
            kind: WedgeKind::Ev,
            apex: v,
            generator: [la, lb],
            plane_points: [la, lb, v],
            reference: z,
            start: Pt::At(la),
            end: Pt::At(lb),
            hit: vec![a_far, b_far, depth_c],
            near: vec![a_near, b_near, light_line],
            far: vec![a_far, b_far],
            near_border: Some(2),
            far_border: None,
            hit_from_far: true,
            back: Vec::new(),
            evn: None,
            forms: Vec::new(),
            form_of: Default::default(),
            w_prepared: PreparedPlane::default(), // (by `indexed`)
            forms_prepared: Vec::new(),
            forms_batch: PreparedBatch::default(),
        })
    }

    /// The EVn wedge of scene vertex `v` and scene edge `[a, b]` under the convex
    /// polygon light `(light, light_plane)` (vertices in order, the plane positive in
    /// front), on one `kind` of side (`EvnNear`: the edge between the light and
    /// `v`; `EvnFar`: `v` between the light and the edge). `z` is an input point
    /// off the plane `W = (v, a, b)`.
    ///
    /// The critical lines pass through `v` and a point of `a b` and meet the
    /// closed light polygon, with the light, the nearer and the farther feature
    /// in that order; `Ok(None)` when they do not form a family of positive
    /// measure. Their range on `a b` is bounded by the planes through `v` and
    /// a light edge (and, for `EvnNear`, the light plane), so the first and
    /// last critical line are exact points of `a b`.
    ///
    /// The region that must be free runs from the light plane to the farther
    /// feature. An occluder trace in it is cut where it crosses the light
    /// plane; since the cut lies on a critical line only where the face
    /// crosses the open light polygon, which the caller must exclude (the
    /// scene loader rejects such faces), the cut is replaced by the first or
    /// last critical line exactly. Triangles passed to [`Self::cut_triangle`]
    /// must not cross the open light polygon.
    pub fn evn(
        v: DVec3,
        [a, b]: [DVec3; 2],
        z: DVec3,
        (light, light_plane): (&[DVec3], Lin),
        kind: WedgeKind,
        pred: &Predicates,
    ) -> Result<Option<PlanarWedge>, WedgeError> {
        if pred.orient3d(v, a, b, z).is_zero() {
            return Err(WedgeError::ReferenceInPlane);
        }
        let near_side = match kind {
            WedgeKind::EvnNear => true,
            WedgeKind::EvnFar => false,
            _ => panic!("PlanarWedge::evn builds EvnNear or EvnFar wedges"),
        };
        // The valid range on a b: every critical line meets the closed light
        // polygon on the light side of v (EvnNear: the same side as the edge
        // point, which is strictly in front of the light; EvnFar: the other side).
        let n = light.len();
        let mut cons = Vec::with_capacity(n + 1);
        let mut edges = Vec::with_capacity(n + 1);
        for i in 0..n {
            let (li, lj, lk) = (light[i], light[(i + 1) % n], light[(i + 2) % n]);
            let lin = Lin::plane(v, li, lj);
            let inner = lin.sign(lk, pred);
            if inner.is_zero() {
                return Err(WedgeError::Collinear);
            }
            let positive = (inner == Sign::Positive) == near_side;
            cons.push(Constraint { lin, flip: !positive, strict: false, line: None });
            edges.push(Some([li, lj]));
        }
        if near_side {
            cons.push(Constraint { lin: light_plane, flip: false, strict: true, line: None });
            edges.push(None);
        }
        let strict: Vec<Constraint> = cons.iter().map(|c| Constraint { strict: true, ..*c }).collect();
        let (ea, eb) = (Pt::At(a), Pt::At(b));
        if crate::exact::clip(&ea, &eb, &strict, None, pred).is_none() {
            return Ok(None);
        }
        let Some(range) = crate::exact::clip(&ea, &eb, &cons, None, pred) else { return Ok(None) };
        let wl = Lin::plane(v, a, b);
        let cone_a = side(v, a, z, b, false, false, pred)?;
        let cone_b = side(v, b, z, a, false, false, pred)?;
        // Each end of the range: its point on a b, the constraint bounding it
        // (inside towards the range), and a point of its critical line on the
        // light side of v (for EvnFar).
        let end_of = |bd: Bound, at_start: bool| -> Result<(Pt, Constraint, Option<Pt>), WedgeError> {
            match bd {
                Bound::Start | Bound::End => {
                    let (x, c) = if bd == Bound::Start { (a, cone_a) } else { (b, cone_b) };
                    let back = if near_side { None } else { Pt::cross_line(v, x, light_plane, pred) };
                    Ok((Pt::At(x), c, back))
                }
                Bound::Cross(i) => {
                    let c = cons[i];
                    let (sa, sb) = (c.lin.sign(a, pred), c.lin.sign(b, pred));
                    let pt = Pt::cross_known(a, b, c.lin, sa, sb);
                    // Inside towards the range: the lower end keeps what lies towards b.
                    let toward = if at_start { b } else { a };
                    let s = c.lin.sign(toward, pred);
                    let inside = Constraint { lin: c.lin, flip: s == Sign::Negative, strict: false, line: None };
                    let back = match edges[i] {
                        Some([li, lj]) if !near_side => Pt::cross_line(li, lj, wl, pred),
                        _ => None,
                    };
                    Ok((pt, inside, back))
                }
            }
        };
        let (start, lo_c, lo_back) = end_of(range.lo, true)?;
        let (end, hi_c, hi_back) = end_of(range.hi, false)?;
        let light_front = Constraint { lin: light_plane, flip: false, strict: false, line: None };
        let range_cross: Vec<Constraint> = [(range.lo, lo_c), (range.hi, hi_c)]
            .into_iter()
            .filter(|(b, _)| matches!(b, Bound::Cross(_)))
            .map(|(_, c)| c)
            .collect();
        // The EV wedge (edge nearer) or the VE wedge (vertex nearer) of the
        // same points, narrowed to the valid range and with the free region
        // reaching back to the light plane.
        let mut w = if near_side {
            let mut w = Self::ev_unindexed(a, b, v, z, pred)?;
            // Beyond v the range constraints (planes through v) change sign.
            // Ends at a or b are already bounded by the cone's sides (a
            // duplicate constraint would only make ties for the filter).
            w.hit.extend(range_cross.iter().map(|c| Constraint { flip: !c.flip, ..*c }));
            w.near[2] = light_front;
            w.evn = Some(EvnClip { light: light_plane, range: [lo_c, hi_c], ends: [start, end] });
            w
        } else {
            let mut w = Self::ve_unindexed(v, a, b, z, None, pred)?;
            w.hit.extend(range_cross.iter().copied());
            w.back = vec![side(v, a, z, b, true, false, pred)?, side(v, b, z, a, true, false, pred)?, light_front];
            // The first and last critical line meet the light plane on the
            // light's boundary; only a plane W holding a light edge (lines
            // grazing that edge alone, which the enumeration never forms)
            // leaves no crossing: no family then.
            let (Some(lo_back), Some(hi_back)) = (lo_back, hi_back) else { return Ok(None) };
            // Behind v the range constraints change sign.
            let back_range = [lo_c, hi_c].map(|c| Constraint { flip: !c.flip, ..c });
            w.evn = Some(EvnClip { light: light_plane, range: back_range, ends: [lo_back, hi_back] });
            w
        };
        // (Its hit list also holds the range constraints.)
        w.hit_from_far = false;
        w.kind = kind;
        w.plane_points = [v, a, b];
        w.start = start;
        w.end = end;
        Ok(Some(w.indexed()))
    }

    /// Fills [`Self::forms`] and [`Self::form_of`] from the constraint lists,
    /// and prepares `W` and the forms (one by one and as a batch).
    fn indexed(mut self) -> Self {
        // (The cut skips the hit clip where the far clip is empty.)
        debug_assert!(
            self.far
                .iter()
                .all(|f| self.hit.iter().any(|h| h.lin == f.lin && h.flip == f.flip && (h.strict || !f.strict))),
            "a wedge's hit list holds its far list's constraints, as strict or stricter"
        );
        let mut forms: Vec<Lin> = Vec::new();
        let lists = [&self.hit, &self.near, &self.far, &self.back];
        let form_of = lists.map(|cons| {
            cons.iter()
                .map(|c| {
                    let i = forms.iter().position(|f| *f == c.lin).unwrap_or_else(|| {
                        forms.push(c.lin);
                        forms.len() - 1
                    });
                    u8::try_from(i).expect("a wedge has few constraint forms")
                })
                .collect()
        });
        assert!(forms.len() <= MAX_FORMS, "a wedge has at most {MAX_FORMS} constraint forms");
        self.forms = forms;
        self.form_of = form_of;
        // (Here, not in the constructors: EVn indexes after moving `plane_points`.)
        let [w0, w1, w2] = self.plane_points;
        self.w_prepared = PreparedPlane::new(w0, w1, w2);
        self.forms_prepared = self.forms.iter().map(prepare).collect();
        self.forms_batch = PreparedBatch::new(self.forms_prepared.iter().map(|p| match p {
            FormPrep::Orient(pp, _) => pp,
            FormPrep::General(f) => f.plane(),
        }));
        self
    }

    /// Whether the crossing of the segment `t_i t_j` (strictly on both sides
    /// of `W`) with `W` lies in the zero set of the form `l`, decided by one
    /// exact determinant where the form's zero set meets `W` in a known line
    /// (`None` elsewhere): when `l` is `det(u₁ − u₀, r − q, x − p)` with `p`,
    /// `u₀`, `u₁`, `q` among the points spanning `W` and `r` the reference
    /// point (off `W`), that line `L` runs through `p` along `u₁ − u₀`, and
    /// the crossing lies on it exactly when the segment's line and `L` are
    /// coplanar (their plane is not `W`, which the segment crosses, so it
    /// meets `W` in `L`, and it holds the crossing).
    fn crossing_on_line(&self, l: &Lin, ti: DVec3, tj: DVec3) -> Option<bool> {
        let in_w = |x: DVec3| self.plane_points.contains(&x);
        let known = in_w(l.p) && in_w(l.u[0]) && in_w(l.u[1]) && l.u[0] != l.u[1] && in_w(l.w[0]);
        (known && l.w[1] == self.reference).then(|| {
            let coplanar = Lin { p: ti, u: [ti, tj], w: l.u };
            coplanar.eval_orient::<Expansion>(l.p).sign() == Some(Sign::Zero)
        })
    }

    /// The plane `W` as an exact linear form.
    pub fn lin(&self) -> Lin {
        let [a, b, c] = self.plane_points;
        Lin::plane(a, b, c)
    }

    /// Whether points of the near region lie on the light side of the apex, so
    /// their critical-line direction is reversed (EV).
    pub fn near_reversed(&self) -> bool {
        matches!(self.kind, WedgeKind::Ev | WedgeKind::EvnNear)
    }

    /// Exact test of a triangle against the wedge, and its visibility traces.
    pub fn cut_triangle(&self, tri: [DVec3; 3], pred: &Predicates) -> TriangleCut {
        self.cut(tri, pred, true)
    }

    /// [`Self::cut_triangle`] without building the far trace's points:
    /// `intersects`, `coplanar`, `near` and `back` are the same, `far` is
    /// `None`, and `far_pending` is set exactly when the far trace is not
    /// empty (so that a caller can first see whether the occluders alone
    /// already hide every critical line, and then ask
    /// [`Self::cut_triangle_far`] for its points).
    pub fn cut_triangle_near(&self, tri: [DVec3; 3], pred: &Predicates) -> TriangleCut {
        self.cut(tri, pred, false)
    }

    /// The far trace of [`Self::cut_triangle`], from the `far_pending` that
    /// [`Self::cut_triangle_near`] gave for the same triangle.
    pub fn cut_triangle_far(&self, tri: [DVec3; 3], pending: &PendingFar, pred: &Predicates) -> [Pt; 2] {
        let wl = self.lin();
        let [e0, e1] = pending.ends.map(|e| e.pt(&tri, wl));
        let (tplane, tprep) = triangle_planes(&tri);
        self.far_points(&pending.clip, &e0, &e1, tplane, &tprep, pred)
    }

    /// The far trace's points from its clip.
    fn far_points(&self, c: &Clip, e0: &Pt, e1: &Pt, tplane: Lin, tprep: &PreparedPlane, pred: &Predicates) -> [Pt; 2] {
        [c.lo, c.hi].map(|b| bound_pt(b, e0, e1, &self.far, tplane, tprep, pred))
    }

    /// Form `k`'s filter ball at a vertex from the batch's value and bound
    /// there (see [`PreparedBatch`]): where the bound decides the sign, the
    /// prepared ball (negated for a negated orientation), elsewhere the
    /// form's own filter (`eval_orient`: the exact zero where the form
    /// vanishes, which the bound never decides).
    #[inline]
    fn vertex_ball(&self, k: usize, t: DVec3, (v, b): (f64, f64)) -> Ball {
        match Ball::signed(v, b) {
            Some(ball) if matches!(self.forms_prepared[k], FormPrep::Orient(_, true)) => ball.neg(),
            Some(ball) => ball,
            None => self.forms[k].eval_orient::<Ball>(t),
        }
    }

    fn cut(&self, tri: [DVec3; 3], pred: &Predicates, with_far: bool) -> TriangleCut {
        let s = tri.map(|p| pred.orient3d_prepared(&self.w_prepared, p));
        let pos = s.contains(&Sign::Positive);
        let neg = s.contains(&Sign::Negative);
        if s.iter().all(|x| x.is_zero()) {
            if self.hit.iter().any(|c| c.excludes_triangle(&tri, pred)) {
                return TriangleCut { intersects: false, coplanar: true, ..TriangleCut::default() };
            }
            let edges = [(0, 1), (1, 2), (2, 0)];
            let intersects = edges
                .iter()
                .any(|&(i, j)| crate::exact::clip(&Pt::At(tri[i]), &Pt::At(tri[j]), &self.hit, None, pred).is_some());
            return TriangleCut { intersects, coplanar: true, ..TriangleCut::default() };
        }
        if !(s.iter().any(|x| x.is_zero()) || (pos && neg)) {
            return TriangleCut::default();
        }
        self.cut_crossing(tri, s, pred, with_far)
    }

    /// [`Self::cut`] of a triangle that crosses or touches `W` without
    /// lying in it (`s`: its vertices' signs). Out of line, so that the
    /// part above, which brute force runs for every face and most of its
    /// faces end in, stays small.
    #[inline(never)]
    fn cut_crossing(&self, tri: [DVec3; 3], s: [Sign; 3], pred: &Predicates, with_far: bool) -> TriangleCut {
        let [w0, w1, w2] = self.plane_points;
        // The constraint lists share their forms (VE: the two side lines in
        // all three, the edge line in `near` and `far` with opposite sides):
        // each form's sign at each vertex is found once, when first asked
        // (most of the crossing faces brute force tests are excluded here
        // after one or two evaluations).
        let mut form_signs = [[None::<Sign>; 3]; MAX_FORMS];
        let mut excluded = |list: usize, cons: &[Constraint]| {
            cons.iter().zip(&self.form_of[list]).any(|(c, &k)| {
                let signs = &mut form_signs[k as usize];
                (0..3).all(|m| {
                    let s = *signs[m]
                        .get_or_insert_with(|| form_sign(&c.lin, &self.forms_prepared[k as usize], tri[m], pred));
                    excluded_by(c, s)
                })
            })
        };
        let (skip_hit, skip_near, skip_far) = (excluded(0, &self.hit), excluded(1, &self.near), excluded(2, &self.far));
        let skip_back = self.back.is_empty() || excluded(3, &self.back);
        if skip_hit && skip_near && skip_far && skip_back {
            return TriangleCut::default();
        }
        // For the clips' filter values, every constraint form at the three
        // vertices at once, when first asked: the forms' prepared values side
        // by side ([`PreparedBatch`]).
        let batches: std::cell::OnceCell<[Batch; 3]> = std::cell::OnceCell::new();
        // A zero-area triangle (the loader drops them, the API accepts them) has
        // no plane: it is tested for intersection, but gives no visibility pieces
        // (it has no area to occlude or receive) and takes no plane shortcut.
        let degenerate = {
            let pr = |i: usize, j: usize| {
                pred.orient2d([tri[0][i], tri[0][j]], [tri[1][i], tri[1][j]], [tri[2][i], tri[2][j]]).is_zero()
            };
            pr(0, 1) && pr(1, 2) && pr(0, 2)
        };
        // Exact shortcuts for the configurations architectural scenes are full of
        // (T-junctions: vertices of one object lying in the faces of another).
        let (tplane, tprep) = triangle_planes(&tri);
        let on_t = |x: DVec3| !degenerate && pred.orient3d_prepared(&tprep, x).is_zero();
        let [g0, g1] = self.generator;
        let line_in_t = on_t(g0) && on_t(g1);
        if line_in_t {
            // VE: the trace lies on the feature line; EV: on the light line. Either
            // way it is on the near/far border: nothing beyond, nothing in between.
            return TriangleCut::default();
        }
        // A trace through the apex lies on one critical line: no visibility pieces.
        let through_apex = on_t(self.apex);
        // The trace: vertices on W and crossings of edges with a sign change.
        let wl = self.lin();
        // Trace endpoints: how to build each, and its recipe from the
        // triangle's vertices for the filter values.
        let mut recipes = [(TraceEnd::At(DVec3::ZERO), (0usize, 0usize)); 3];
        let mut n_ends = 0;
        for i in 0..3 {
            if s[i].is_zero() {
                recipes[n_ends] = (TraceEnd::At(tri[i]), (i, i));
                n_ends += 1;
            }
        }
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            if s[i].as_i8() * s[j].as_i8() < 0 {
                // An edge through one of the wedge's own points crosses W there:
                // name the crossing by that input point, so every later test on
                // it is structural rather than an exact-arithmetic tie.
                let hit = [self.apex, g0, g1].into_iter().find(|&x| on_open_segment(pred, tri[i], tri[j], x));
                recipes[n_ends] = match hit {
                    Some(x) => (TraceEnd::At(x), (usize::MAX, 0)),
                    None => (TraceEnd::Edge { i: i as u8, j: j as u8, si: s[i], sj: s[j] }, (i, j)),
                };
                n_ends += 1;
            }
        }
        let ((end0, r0), (end1, r1)) = match n_ends {
            1 => (recipes[0], recipes[0]),
            2 => (recipes[0], recipes[1]),
            _ => unreachable!("a non-coplanar triangle meets a plane in at most two trace points"),
        };
        let (e0, e1) = (&end0.pt(&tri, wl), &end1.pt(&tri, wl));
        // Filter values (balls: value and error bound) of W and of every
        // constraint form at the vertices, once. (Through the prepared plane
        // where its bound decides the sign: a narrower or wider ball around
        // the same value, never a different sign.)
        let wv =
            tri.map(|t| Ball::orient3d_prepared(&self.w_prepared, t).unwrap_or_else(|| Ball::orient3d(w0, w1, w2, t)));
        let value = |c: &Constraint, hv: &[Ball; 3], r: (usize, usize), pt: &Pt| -> Ball {
            match r {
                (usize::MAX, _) => c.lin.eval_orient::<Ball>(match pt {
                    Pt::At(x) => *x,
                    _ => unreachable!(),
                }),
                (i, j) if i == j => hv[i],
                (i, j) => {
                    // (W(t_j) h(t_i) − W(t_i) h(t_j)), scaled by sign(W(t_j) − W(t_i)) = sign(s[j]).
                    let v = wv[j].mul(&hv[i]).sub(&wv[i].mul(&hv[j]));
                    // Undecided mostly where the crossing lies on the constraint
                    // line exactly (an edge crossing W where a bounding line does,
                    // as faces at the light's height cross it on the light line).
                    let v = pred.zero_refined(v, || {
                        self.crossing_on_line(&c.lin, tri[i], tri[j]).unwrap_or_else(|| {
                            let w = |k: usize| Expansion::orient3d(w0, w1, w2, tri[k]);
                            let h = |k: usize| c.lin.eval_orient::<Expansion>(tri[k]);
                            w(j).mul(&h(i)).sub(&w(i).mul(&h(j))).sign() == Some(Sign::Zero)
                        })
                    });
                    if s[j] == Sign::Negative { v.neg() } else { v }
                }
            }
        };
        let tie = |x: DVec3| (!degenerate).then(|| tplane.eval_orient::<Ball>(x));
        // And at the two trace ends (the far list repeats the hit list's forms).
        let fe: [std::cell::OnceCell<(Ball, Ball)>; MAX_FORMS] = Default::default();
        let fast_clip = |list: usize, cons: &[Constraint]| -> Option<Option<Clip>> {
            let ab = cons.iter().zip(&self.form_of[list]).map(|(c, &k)| {
                *fe[k as usize].get_or_init(|| {
                    let k = k as usize;
                    let batches = batches.get_or_init(|| tri.map(|t| self.forms_batch.values_bounds(t)));
                    let hv: [Ball; 3] =
                        std::array::from_fn(|m| self.vertex_ball(k, tri[m], (batches[m].0[k], batches[m].1[k])));
                    // A form of one proven sign at all three vertices has it on
                    // the whole triangle (it is affine), the trace's ends
                    // included, and the clip reads no more of a constraint
                    // that neither end violates or meets.
                    if let Some(s) = hv[0].proven_sign().filter(|&s| hv.iter().all(|b| b.proven_sign() == Some(s))) {
                        let one = Ball::point(f64::from(s.as_i8()));
                        return (one, one);
                    }
                    (value(c, &hv, r0, e0), value(c, &hv, r1, e1))
                })
            });
            // Two crossings the filter cannot order (nearly or exactly at one
            // place): their order alone, exactly, rather than the whole clip.
            // (Built on the first such pair only: the ends' exact weights, then
            // each constraint's exact values at the ends as they are asked for.)
            type Exact = (Weights<Expansion>, Weights<Expansion>, Vec<Option<(Expansion, Expansion)>>);
            let exact: std::cell::OnceCell<std::cell::RefCell<Exact>> = std::cell::OnceCell::new();
            let order_exact = |i: usize, j: usize| {
                Some(pred.sign_refined(|| {
                    let cell = exact.get_or_init(|| {
                        std::cell::RefCell::new((Weights::of(e0), Weights::of(e1), vec![None; cons.len()]))
                    });
                    let mut ex = cell.borrow_mut();
                    let (w0, w1, vals) = &mut *ex;
                    for k in [i, j] {
                        if vals[k].is_none() {
                            let h = &cons[k].lin;
                            vals[k] = Some((lin_at_weights(h, e0, w0), lin_at_weights(h, e1, w1)));
                        }
                    }
                    let ((ai, bi), (aj, bj)) = (vals[i].as_ref().unwrap(), vals[j].as_ref().unwrap());
                    aj.mul(bi).sub(&ai.mul(bj))
                }))
            };
            clip_values(ab, cons, tie, order_exact)
        };
        let clip_cut = |list: usize, cons: &[Constraint]| -> Option<Clip> {
            pred.decide(
                || fast_clip(list, cons),
                || clip_segment::<Expansion>(e0, e1, cons, (!degenerate).then_some(&tplane)),
            )
        };
        // Where the far clip is needed anyway (a trace that gives pieces),
        // it comes first: every wedge's hit list is its far list with more
        // constraints, or stricter ones, so an empty far clip (the
        // occluders') leaves the hit clip empty without computing it.
        let traces = n_ends == 2 && !through_apex && !degenerate;
        let far_raw = if skip_far || !traces { None } else { clip_cut(2, &self.far) };
        // A trace on a list's border line (between near and far) is no piece.
        let off_border = |c: &Clip, border: Option<usize>| !matches!(border, Some(b) if c.on_boundary & (1 << b) != 0);
        // (The far part of a trace decides the hit clip where it can.)
        let far_decides =
            self.hit_from_far && far_raw.as_ref().is_some_and(|c| !c.point && off_border(c, self.far_border));
        debug_assert!(!far_decides || clip_cut(0, &self.hit).is_some(), "hit_from_far: the hit clip is not empty");
        let intersects =
            !skip_hit && (!traces || far_raw.is_some()) && (far_decides || clip_cut(0, &self.hit).is_some());
        // EVn: where an occluder trace crosses the light plane (constraint 2 of
        // the region), the stand-in of the first or last critical line.
        let light_cut = |ev: &EvnClip| -> Pt {
            // The sign of a range constraint at the crossing X of the trace
            // with the light plane L: X = (L1·e0 − L0·e1) / (L1 − L0) up to
            // positive factors, so h(X) has the sign of (h0·L1 − h1·L0) times
            // that of L1 − L0, which is the sign of L1 (L0, L1 have opposite signs).
            let side_at = |c: &Constraint| -> Sign {
                let s = pred.sign_of_expr(
                    || cut_value::<Ball>(&c.lin, &ev.light, e0, e1),
                    || cut_value::<Expansion>(&c.lin, &ev.light, e0, e1),
                );
                let s = if ev.light.sign_at(e1, pred) == Sign::Negative { s.flip() } else { s };
                if c.flip { s.flip() } else { s }
            };
            let (lo, hi) = (side_at(&ev.range[0]), side_at(&ev.range[1]));
            if lo == Sign::Negative || (lo.is_zero() && hi != Sign::Negative) {
                ev.ends[0]
            } else if hi != Sign::Positive {
                ev.ends[1]
            } else {
                panic!("a face crosses the open light polygon (excluded by PlanarWedge::evn's contract)")
            }
        };
        // A trace's clip by one list, unless it lies on the list's border line.
        let piece_clip = |list: usize, cons: &[Constraint], border: Option<usize>| -> Option<Clip> {
            clip_cut(list, cons).filter(|c| off_border(c, border))
        };
        let piece = |list: usize, cons: &[Constraint], border: Option<usize>, cut: bool| -> Option<[Pt; 2]> {
            let c = piece_clip(list, cons, border)?;
            Some([c.lo, c.hi].map(|b| match (&self.evn, b) {
                (Some(ev), Bound::Cross(2)) if cut => light_cut(ev),
                _ => bound_pt(b, e0, e1, cons, tplane, &tprep, pred),
            }))
        };
        let near_cut = self.kind == WedgeKind::EvnNear;
        if !traces {
            return TriangleCut { intersects, ..TriangleCut::default() };
        }
        let near = if skip_near { None } else { piece(1, &self.near, self.near_border, near_cut) };
        let back = if skip_back { None } else { piece(3, &self.back, Some(2), true) };
        let far_clip = far_raw.filter(|c| off_border(c, self.far_border));
        let (far, far_pending) = match far_clip {
            Some(c) if with_far => (Some(self.far_points(&c, e0, e1, tplane, &tprep, pred)), None),
            Some(clip) => (None, Some(PendingFar { clip, ends: [end0, end1] })),
            None => (None, None),
        };
        TriangleCut { intersects, coplanar: false, near, far, back, far_pending }
    }

    /// Floating-point bounds for acceleration queries: the wedge plane and a
    /// union of convex regions of it (each a list of planes it lies below) that
    /// contains every point where a face can intersect or occlude the wedge.
    ///
    /// Sliver wedges (apex and generator nearly collinear) are bounded as
    /// tightly as any: the plane is [`Plane::spanning`] the plane points (its
    /// normal is the exact one, rounded, where the floating-point cross
    /// product would be mostly rounding), and each region plane, through a
    /// boundary line of the wedge and perpendicular to the plane, is turned
    /// by the exact orientation of the apex and the generator (the plane
    /// points are that triple or a cyclic shift of it, so `(apex, g0, g1)`
    /// turns positively about the normal) instead of by the side of an
    /// inside point, which for a sliver lies within rounding of the line.
    /// `None` only when the plane points coincide, which no constructor
    /// allows.
    pub fn bounding_regions(&self) -> Option<(Plane, Vec<Vec<Plane>>)> {
        let [w0, w1, w2] = self.plane_points;
        let plane = Plane::spanning(w0, w1, w2)?;
        let nw = plane.n;
        // The plane through p and q perpendicular to W, with the side where
        // (p, q, x) turns positively about nw above it when `positive_out`
        // (the region keeps the other side), below it otherwise.
        let perp = |p: DVec3, q: DVec3, positive_out: bool| -> Option<Plane> {
            let pl = Plane::try_new(nw.cross(q - p), p)?;
            Some(if positive_out { pl } else { Plane { n: -pl.n, d: -pl.d } })
        };
        let [g0, g1] = self.generator;
        let a = self.apex;
        Some(match self.kind {
            // (a, g0, g1) turns positively: the sector keeps g1's side of
            // a g0 and g0's side of a g1.
            WedgeKind::Ve => (plane, vec![vec![perp(a, g0, false)?, perp(a, g1, true)?]]),
            WedgeKind::Ev => {
                // The near triangle (g0, g1, a) and the far cone beyond a,
                // on the side of g0 a away from g1 and of g1 a away from g0.
                let near = vec![perp(g0, a, true)?, perp(g1, a, false)?, perp(g0, g1, false)?];
                let far = vec![perp(g0, a, false)?, perp(g1, a, true)?];
                // (The far cone first: most candidates lie there, and a
                // query keeps a face at the first region it may touch.)
                (plane, vec![far, near])
            }
            WedgeKind::EvnNear | WedgeKind::EvnFar => {
                // The two sectors of the double cone through the apex and the
                // valid range [start, end] of the edge (the visibility sweep
                // ignores everything outside it); the sector on the light's
                // side stops at the light plane. (a, s, e) turns as (a, g0,
                // g1) when s comes before e from g0 to g1.
                let (s, e) = (self.start.approx(), self.end.approx());
                let (s, e) =
                    if (s - e).length() > 1e-6 * (s - a).length().min((e - a).length()) { (s, e) } else { (g0, g1) };
                let forward = (e - s).dot(g1 - g0) > 0.0;
                let mut fwd = vec![perp(a, s, !forward)?, perp(a, e, forward)?];
                let mut back = vec![perp(a, s, forward)?, perp(a, e, !forward)?];
                if let Some(ev) = &self.evn {
                    let l = ev.light;
                    let n = (l.u[1] - l.u[0]).cross(l.w[1] - l.w[0]).try_normalize()?;
                    // Inside: in front of the light (where the form is positive).
                    let front = Plane { n: -n, d: -n.dot(l.p) };
                    if self.kind == WedgeKind::EvnNear { fwd.push(front) } else { back.push(front) }
                }
                (plane, vec![fwd, back])
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predicates::Mode;

    /// Wedge `i` of the lattice tests from eight points `p`: EV, VE (with a
    /// light plane for every other one), EvnNear, EvnFar in turn, the EVn ones
    /// under a light square at height 4 facing down; `None` where the points
    /// make none.
    fn lattice_wedge(i: usize, p: &[DVec3], pred: &Predicates) -> Option<PlanarWedge> {
        let light = i.is_multiple_of(2).then(|| Lin::plane(p[5], p[6], p[7]));
        let sq = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(x, y)| DVec3::new(x, y, 4.0));
        let down = Lin::plane(sq[0], sq[2], sq[1]);
        match i % 4 {
            0 => PlanarWedge::ev(p[0], p[1], p[2], p[3], pred).ok(),
            1 => PlanarWedge::ve(p[0], p[1], p[2], p[3], light, pred).ok(),
            k => {
                let kind = if k == 2 { WedgeKind::EvnNear } else { WedgeKind::EvnFar };
                PlanarWedge::evn(p[0], [p[1], p[2]], p[3], (&sq, down), kind, pred).ok().flatten()
            }
        }
    }

    /// The exclusion test of [`PlanarWedge::cut`] for one constraint.
    fn excludes(c: &Constraint, prep: &FormPrep, tri: &[DVec3; 3], pred: &Predicates) -> bool {
        tri.iter().all(|&x| excluded_by(c, form_sign(&c.lin, prep, x, pred)))
    }

    /// The prepared exclusion test is the constraint's own, and the batched
    /// vertex values of the clips hold the exact values, constraint by
    /// constraint, on VE and EV wedges (with and without a light plane) and
    /// triangles of small lattice points (vertices on the constraint planes
    /// are common), in both predicate modes.
    #[test]
    fn prepared_exclusion_is_the_constraints_own() {
        let mut rnd = crate::test_uniform(5);
        let mut lattice = || DVec3::new((rnd() * 3.5).round(), (rnd() * 3.5).round(), (rnd() * 3.5).round());
        let (mut compared, mut excluded, mut prepared, mut negated, mut filtered) = (0, 0, 0, 0, 0);
        let mut batched = 0;
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            for i in 0..800 {
                let p: Vec<DVec3> = (0..8).map(|_| lattice()).collect();
                let Some(w) = lattice_wedge(i, &p, &pred) else { continue };
                for _ in 0..20 {
                    let tri = [lattice(), lattice(), lattice()];
                    // The batched vertex values: every ball holds the exact
                    // value (so its sign, where it decides one, is the exact one).
                    for (m, &t) in tri.iter().enumerate() {
                        let (v, b) = w.forms_batch.values_bounds(t);
                        for (k, lin) in w.forms.iter().enumerate() {
                            let exact = lin.eval_orient::<Expansion>(t);
                            let ball = w.vertex_ball(k, t, (v[k], b[k]));
                            let (d, r) = (exact.sub(&Expansion::from_f64(ball.m)), Expansion::from_f64(ball.r));
                            assert!(
                                r.sub(&d).sign() != Some(Sign::Negative) && r.add(&d).sign() != Some(Sign::Negative),
                                "{lin:?} at {t:?} (vertex {m}): {ball:?}"
                            );
                            if let Some(s) = ball.sign() {
                                assert_eq!(Some(s), exact.sign(), "{lin:?} at {t:?}");
                            }
                            batched += 1;
                        }
                    }
                    for (list, cons) in [&w.hit, &w.near, &w.far, &w.back].into_iter().enumerate() {
                        for (c, &k) in cons.iter().zip(&w.form_of[list]) {
                            let prep = &w.forms_prepared[k as usize];
                            let own = c.excludes_triangle(&tri, &pred);
                            assert_eq!(excludes(c, prep, &tri, &pred), own, "{c:?} {tri:?}");
                            filtered += usize::from(matches!(prep, FormPrep::General(_)));
                            compared += 1;
                            excluded += usize::from(own);
                            prepared += usize::from(matches!(prep, FormPrep::Orient(..)));
                            negated += usize::from(matches!(prep, FormPrep::Orient(_, true)));
                        }
                    }
                }
            }
        }
        // The wedges' forms are all plain orientations; negated ones (a
        // flipped form) directly.
        let pred = Predicates::new(Mode::Fast);
        for i in 0..4000 {
            let (a, b, c) = (lattice(), lattice(), lattice());
            if a == b || a == c || b == c {
                continue;
            }
            let lin = if i % 2 == 0 { Lin::plane(a, b, c) } else { Lin::plane(a, b, c).flipped() };
            let con = Constraint { lin, flip: i % 3 == 0, strict: i % 5 < 2, line: None };
            let tri = [lattice(), lattice(), lattice()];
            let p = prepare(&lin);
            assert!(matches!(p, FormPrep::Orient(_, n) if n == (i % 2 == 1)));
            let own = con.excludes_triangle(&tri, &pred);
            assert_eq!(excludes(&con, &p, &tri, &pred), own, "{con:?} {tri:?}");
            negated += usize::from(i % 2 == 1 && own);
        }
        assert!(
            compared > 20000
                && excluded > 3000
                && prepared > compared / 2
                && negated > 200
                && filtered > 1000
                && batched > 20000,
            "{compared} {excluded} {prepared} {negated} {filtered} {batched}"
        );
    }

    /// Where a form's zero set meets `W` in a known line, the one-determinant
    /// test of [`PlanarWedge::crossing_on_line`] says whether a crossing of
    /// `W` lies on it exactly as the form's exact value there does, on VE, EV
    /// and EVn wedges and segments of small lattice points (exact zeros are
    /// common there).
    #[test]
    fn crossing_on_a_constraint_line_is_the_exact_zero() {
        let mut rnd = crate::test_uniform(7);
        let mut lattice = || DVec3::new((rnd() * 3.5).round(), (rnd() * 3.5).round(), (rnd() * 3.5).round());
        let pred = Predicates::new(Mode::Exact);
        let (mut known, mut zeros, mut unknown) = (0, 0, 0);
        for i in 0..1500 {
            let p: Vec<DVec3> = (0..8).map(|_| lattice()).collect();
            let Some(w) = lattice_wedge(i, &p, &pred) else { continue };
            let [w0, w1, w2] = w.plane_points;
            for _ in 0..30 {
                let (ti, tj) = (lattice(), lattice());
                let (si, sj) = (pred.orient3d(w0, w1, w2, ti), pred.orient3d(w0, w1, w2, tj));
                if si.as_i8() * sj.as_i8() >= 0 {
                    continue;
                }
                for lin in &w.forms {
                    let ws = |t: DVec3| Expansion::orient3d(w0, w1, w2, t);
                    let h = |t: DVec3| lin.eval_orient::<Expansion>(t);
                    let zero = ws(tj).mul(&h(ti)).sub(&ws(ti).mul(&h(tj))).sign() == Some(Sign::Zero);
                    match w.crossing_on_line(lin, ti, tj) {
                        Some(z) => {
                            assert_eq!(z, zero, "{lin:?} on {ti:?} {tj:?}");
                            known += 1;
                            zeros += usize::from(z);
                        }
                        None => unknown += 1,
                    }
                }
            }
        }
        assert!(known > 20000 && zeros > 500 && unknown > 500, "{known} {zeros} {unknown}");
    }

    /// The sliver EVn wedge CI's conformance test found (its vertex and edge
    /// on one line to rounding): the triangle's exact near trace ends lie in
    /// the query's plane and inside a region, to rounding. The plane from
    /// the floating-point cross product of the plane points missed them by
    /// about 0.1 and a structure refining by it dropped the face.
    #[test]
    fn sliver_wedge_regions_hold_its_traces() {
        let pred = Predicates::new(Mode::Fast);
        let light = [(-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)].map(|(x, z)| DVec3::new(x, 4.5, z));
        let v = DVec3::new(4.0, 0.0, 4.0);
        let l = DVec3::new(1.2604712926080084, 4.5, 0.0);
        let (a, b) = (v + (l - v) * 0.5669810750078286, v + (l - v) * 0.1);
        let lp = Lin::plane(light[0], light[1], light[2]);
        let w = PlanarWedge::evn(v, [a, b], DVec3::ZERO, (&light, lp), WedgeKind::EvnNear, &pred).unwrap().unwrap();
        let tri = [DVec3::new(0.0, 0.0, -1.0), DVec3::ZERO, DVec3::new(4.0, 4.0, 3.0)];
        let ends = w.cut_triangle(tri, &pred).near.expect("a near trace");
        let (plane, regions) = w.bounding_regions().unwrap();
        for x in ends.map(|e| e.approx()).into_iter().chain(w.plane_points) {
            assert!(plane.distance(x).abs() < 1e-13, "{x}: {}", plane.distance(x));
            let inside = |r: &Vec<Plane>| r.iter().all(|p| p.distance(x) < 1e-13);
            assert!(regions.iter().any(inside), "{x} outside every region");
        }
        let [w0, w1, w2] = w.plane_points;
        let cross = Plane::from_points(w0, w1, w2).unwrap();
        assert!(ends.iter().any(|e| cross.distance(e.approx()).abs() > 1e-3), "the cross product's plane holds them");
    }
}
