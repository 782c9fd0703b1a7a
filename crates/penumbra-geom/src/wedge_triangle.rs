//! Planar discontinuity wedges (VE and EV surfaces) and their exact intersection
//! with triangles.
//!
//! A wedge lies in the plane `W` through three input points and is swept by the
//! critical lines through an *apex* and the points of a *generator* segment:
//!
//! * **VE**: apex the light vertex `l`, generator the scene edge `a b`; the
//!   surface is `{ l + s (q − l) : q ∈ valid part of a b, s > 1 }`.
//! * **EV**: apex the scene vertex `v`, generator the light edge `la lb`; the
//!   surface is `{ v + s (v − q) : q ∈ la lb, s > 0 }`.
//!
//! Along each critical line the *near* part (between the light and the
//! generating feature) must be free for the event to be seen, and the *far*
//! part carries the surface. Both parts are convex regions of `W` bounded by
//! lines through input points, so clipping a triangle's trace in `W` to them is
//! exact (see [`crate::exact`]).

use crate::exact::{Bound, Clip, Constraint, Lin, Pt, clip_segment, clip_values};
use crate::plane::Plane;
use crate::predicates::{Expansion, Field, Interval};
use crate::predicates::{Predicates, Sign};
use glam::DVec3;

/// Which event class a planar wedge belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WedgeKind {
    /// Light vertex + scene edge.
    Ve,
    /// Light edge + scene vertex.
    Ev,
}

/// Why a wedge could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
}

/// The exact point of a clip bound: an end of the segment, or where the
/// segment's plane `tplane` crosses the constraint's line.
fn bound_pt(b: Bound, e0: &Pt, e1: &Pt, cons: &[Constraint], tplane: Lin, pred: &Predicates) -> Pt {
    match b {
        Bound::Start => *e0,
        Bound::End => *e1,
        Bound::Cross(i) => {
            let [p, q] = cons[i].line.expect("visibility constraints are lines through input points");
            Pt::cross_line(p, q, tplane, pred).expect("a clipped crossing is transversal")
        }
    }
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
        if pred.orient3d(l, a, b, z).is_zero() {
            return Err(WedgeError::ReferenceInPlane);
        }
        let (mut start, mut end) = (Pt::At(a), Pt::At(b));
        if let Some(lp) = light {
            let (sa, sb) = (lp.sign(a, pred), lp.sign(b, pred));
            match (sa == Sign::Positive, sb == Sign::Positive) {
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
        let mut hit = vec![la, lb, Constraint { strict: true, ..ab_far }];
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
        })
    }

    /// The EV wedge of light edge `la lb` and scene vertex `v`; `z` is an input
    /// point off the plane `(la, lb, v)`.
    pub fn ev(la: DVec3, lb: DVec3, v: DVec3, z: DVec3, pred: &Predicates) -> Result<PlanarWedge, WedgeError> {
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
        self.kind == WedgeKind::Ev
    }

    /// Exact test of a triangle against the wedge, and its visibility traces.
    pub fn cut_triangle(&self, tri: [DVec3; 3], pred: &Predicates) -> TriangleCut {
        let [w0, w1, w2] = self.plane_points;
        let s = tri.map(|p| pred.orient3d(w0, w1, w2, p));
        let pos = s.contains(&Sign::Positive);
        let neg = s.contains(&Sign::Negative);
        let excluded = |cons: &[Constraint]| cons.iter().any(|c| c.excludes_triangle(&tri, pred));
        if s.iter().all(|x| x.is_zero()) {
            if excluded(&self.hit) {
                return TriangleCut { intersects: false, coplanar: true, near: None, far: None };
            }
            let edges = [(0, 1), (1, 2), (2, 0)];
            let intersects = edges
                .iter()
                .any(|&(i, j)| crate::exact::clip(&Pt::At(tri[i]), &Pt::At(tri[j]), &self.hit, None, pred).is_some());
            return TriangleCut { intersects, coplanar: true, near: None, far: None };
        }
        if !(s.iter().any(|x| x.is_zero()) || (pos && neg)) {
            return TriangleCut::default();
        }
        let (skip_hit, skip_near, skip_far) = (excluded(&self.hit), excluded(&self.near), excluded(&self.far));
        if skip_hit && skip_near && skip_far {
            return TriangleCut::default();
        }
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
        let on_t = |x: DVec3| !degenerate && pred.orient3d(tri[0], tri[1], tri[2], x).is_zero();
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
        // Trace endpoints, with their recipe from the triangle's vertices.
        let mut ends: Vec<(Pt, (usize, usize))> = Vec::with_capacity(2);
        for i in 0..3 {
            if s[i].is_zero() {
                ends.push((Pt::At(tri[i]), (i, i)));
            }
        }
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            if s[i].as_i8() * s[j].as_i8() < 0 {
                // An edge through one of the wedge's own points crosses W there:
                // name the crossing by that input point, so every later test on
                // it is structural rather than an exact-arithmetic tie.
                let hit = [self.apex, g0, g1].into_iter().find(|&x| on_open_segment(pred, tri[i], tri[j], x));
                ends.push(match hit {
                    Some(x) => (Pt::At(x), (usize::MAX, 0)),
                    None => (Pt::cross_known(tri[i], tri[j], wl, s[i], s[j]), (i, j)),
                });
            }
        }
        let ((e0, r0), (e1, r1)) = match ends.len() {
            1 => (ends[0], ends[0]),
            2 => (ends[0], ends[1]),
            _ => unreachable!("a non-coplanar triangle meets a plane in at most two trace points"),
        };
        let tplane = Lin::plane(tri[0], tri[1], tri[2]);
        // Interval values of W and of every constraint form at the vertices, once.
        let wv = tri.map(|t| Interval::orient3d(w0, w1, w2, t));
        let value = |c: &Constraint, hv: &[Interval; 3], r: (usize, usize), pt: &Pt| -> Interval {
            match r {
                (usize::MAX, _) => c.lin.eval_orient::<Interval>(match pt {
                    Pt::At(x) => *x,
                    _ => unreachable!(),
                }),
                (i, j) if i == j => hv[i],
                (i, j) => {
                    // (W(t_j) h(t_i) − W(t_i) h(t_j)), scaled by sign(W(t_j) − W(t_i)) = sign(s[j]).
                    let v = wv[j].mul(&hv[i]).sub(&wv[i].mul(&hv[j]));
                    if s[j] == Sign::Negative { v.neg() } else { v }
                }
            }
        };
        let tie = |x: DVec3| (!degenerate).then(|| tplane.eval_orient::<Interval>(x));
        let fast_clip = |cons: &[Constraint]| -> Option<Option<Clip>> {
            let ab: Vec<(Interval, Interval)> = cons
                .iter()
                .map(|c| {
                    let hv = tri.map(|t| c.lin.eval_orient::<Interval>(t));
                    (value(c, &hv, r0, &e0), value(c, &hv, r1, &e1))
                })
                .collect();
            clip_values(ab, cons, tie)
        };
        let clip_cut = |cons: &[Constraint]| -> Option<Clip> {
            pred.decide(
                || fast_clip(cons),
                || clip_segment::<Expansion>(&e0, &e1, cons, (!degenerate).then_some(&tplane)),
            )
        };
        let intersects = !skip_hit && clip_cut(&self.hit).is_some();
        let piece = |cons: &[Constraint], border: Option<usize>| -> Option<[Pt; 2]> {
            let c = clip_cut(cons)?;
            if let Some(b) = border
                && c.on_boundary & (1 << b) != 0
            {
                return None;
            }
            Some([c.lo, c.hi].map(|b| bound_pt(b, &e0, &e1, cons, tplane, pred)))
        };
        let (near, far) = if ends.len() == 2 && !through_apex && !degenerate {
            (
                if skip_near { None } else { piece(&self.near, self.near_border) },
                if skip_far { None } else { piece(&self.far, self.far_border) },
            )
        } else {
            (None, None)
        };
        TriangleCut { intersects, coplanar: false, near, far }
    }

    /// Floating-point bounds for acceleration queries: the wedge plane and a
    /// union of convex regions of it (each a list of planes it lies below) that
    /// contains every point where a face can intersect or occlude the wedge.
    pub fn bounding_regions(&self) -> Option<(Plane, Vec<Vec<Plane>>)> {
        let [w0, w1, w2] = self.plane_points;
        let nw = (w1 - w0).cross(w2 - w0).try_normalize()?;
        let plane = Plane { n: nw, d: nw.dot(w0) };
        let perp = |p: DVec3, q: DVec3, inside: DVec3| -> Option<Plane> {
            let pl = Plane::try_new(nw.cross(q - p), p)?;
            Some(if pl.distance(inside) > 0.0 { Plane { n: -pl.n, d: -pl.d } } else { pl })
        };
        let [g0, g1] = self.generator;
        let a = self.apex;
        Some(match self.kind {
            WedgeKind::Ve => (plane, vec![vec![perp(a, g0, g1)?, perp(a, g1, g0)?]]),
            WedgeKind::Ev => {
                let far_in = a + (a - g0) + (a - g1);
                let near = vec![perp(g0, a, g1)?, perp(g1, a, g0)?, perp(g0, g1, a)?];
                let far = vec![perp(g0, a, far_in)?, perp(g1, a, far_in)?];
                (plane, vec![near, far])
            }
        })
    }
}
