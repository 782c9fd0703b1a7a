//! Casting a VE or EV wedge in shells outwards from its feature
//! ([`Reach::Visible`]), so that an event costs what decides its visible
//! part rather than every face its plane crosses.
//!
//! A wedge has two parts on either side of its feature: the near region
//! (between the light and the feature, where traces occlude) and the far
//! region (beyond the feature, where the first trace a critical line hits
//! receives). Along every critical line `dir · x` falls through the near
//! region towards the light and grows through the far region, so both are
//! explored in shells of `dir · x` from the feature, each reach a fixed
//! factor of the last:
//!
//! 1. near: shell by shell, each queried only over the lines no near trace
//!    found so far covers (the sub-wedges of their parameter ranges, widened
//!    by [`GAP_MARGIN`]), until the near traces cover every line (the event
//!    has no curves) or the shells reach the light;
//! 2. far: shell by shell over the lines left free, until every free line
//!    first hits a far trace inside the reach explored (a face beyond the
//!    reach cannot come before the hit) or the shells cover the scene.
//!
//! The sweep over the faces found then gives the whole wedge's spans: the
//! same faces, events and order, the endpoints the same but for the last
//! bits (coincident sweep events are represented by whichever trace
//! endpoint comes first, and hidden faces bring other endpoints).

use crate::{Cast, Outcome};
use glam::DVec3;
use penumbra_accel::WedgeQuery;
use penumbra_geom::visibility::Visibility;
use penumbra_geom::{PlanarWedge, Plane, WedgeKind};
use penumbra_scene::Scene;

/// How far beyond its feature a planar event's wedge is explored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reach {
    /// The whole wedge at once: every face it meets is tested, so
    /// `faces_intersected` counts them all (DESIGN §9).
    #[default]
    Whole,
    /// VE and EV wedges are explored in shells outwards from their feature,
    /// stopping once the faces found settle every critical line (see the
    /// module docs). The curves are those of `Whole`; `faces_tested` counts
    /// the faces tested, and `faces_intersected` only those met within the
    /// shells explored, which depends on the structure. EVn and the quadric
    /// classes are cast whole.
    Visible,
}

impl Reach {
    /// The name in the report and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Reach::Whole => "whole",
            Reach::Visible => "visible",
        }
    }
}

/// The factor from one far reach to the next.
const GROWTH: f64 = 2.0;
/// The factor from one near reach to the next (a near shell is queried only
/// over the lines still free, so fewer, thicker shells cost less).
const NEAR_GROWTH: f64 = 4.0;
/// The first reach, in mean edge lengths of the scene: the scale at which
/// its faces occlude one another.
const FIRST_EDGES: f64 = 4.0;
/// The first reach at most, as a fraction of the scene's diagonal.
const FIRST_MAX: f64 = 1.0 / 8.0;
/// The fraction of a far reach within which a span must lie to settle its
/// lines: the margin covers the rounding of the spans' points.
const INSIDE: f64 = 0.999;
/// How much (in the generator parameter, `u ∈ [0, 1]`) a free range of
/// lines is widened before its sub-wedge is queried: the margin covers the
/// rounding of the ranges' ends.
const GAP_MARGIN: f64 = 1e-6;
/// Free ranges beyond this many are queried as the one range that spans them.
const MAX_GAPS: usize = 8;

/// What a scene's wedges are explored against: its bounding box and the
/// first reach.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scale {
    bounds: [DVec3; 2],
    first: f64,
}

impl Scale {
    /// `scene`'s box, and [`FIRST_EDGES`] mean edge lengths (at most
    /// [`FIRST_MAX`] of the diagonal) as the first reach.
    pub(crate) fn of(scene: &Scene) -> Scale {
        let (lo, hi) = penumbra_scene::bounds(&scene.vertices);
        let bounds = [lo, hi];
        let diag = (bounds[1] - bounds[0]).length();
        let edges = &scene.adjacency.edges;
        let length: f64 =
            edges.iter().map(|e| scene.vertices[e.v[0] as usize].distance(scene.vertices[e.v[1] as usize])).sum();
        let mean = length / edges.len().max(1) as f64;
        let first = (FIRST_EDGES * mean).min(FIRST_MAX * diag);
        Scale { bounds, first: if first > 0.0 { first } else { FIRST_MAX * diag } }
    }
}

/// A VE or EV wedge's shells: the slabs of `dir · x` on either side of the
/// feature.
#[derive(Clone, Debug)]
pub(crate) struct WedgeReach {
    /// Unit direction in the wedge's plane, away from the light.
    dir: DVec3,
    /// `dir ·` the feature (the EV apex, a point of the VE edge).
    base: f64,
    /// The first reach.
    first: f64,
    /// The far reach beyond which the scene has no point.
    far_extent: f64,
    /// The near reach at which the near region ends (the light's feature).
    near_extent: f64,
    /// The far region's half-spaces.
    far: Vec<Plane>,
    /// The near region's half-spaces.
    near: Vec<Plane>,
    /// The apex and generator of the wedge's critical lines, and its plane's
    /// normal (for the sub-wedges of free ranges).
    apex: DVec3,
    generator: [DVec3; 2],
    normal: DVec3,
    /// Whether the far part lies beyond the apex from the generator (EV).
    beyond_apex: bool,
}

impl WedgeReach {
    /// The shells of `wedge`, whose whole query is `q`, in a scene of
    /// `scale`; `None` for EVn wedges, or when the scene lies within the
    /// first reach (the whole wedge is cast at once).
    pub(crate) fn new(wedge: &PlanarWedge, q: &WedgeQuery, scale: &Scale) -> Option<WedgeReach> {
        let bounds = scale.bounds;
        let [g0, g1] = wedge.generator;
        let a = wedge.apex;
        let regions = q.regions.clone();
        let (dir, feature, far, near, light) = match wedge.kind {
            WedgeKind::Ev => {
                let dir = ((a - g0).try_normalize()? + (a - g1).try_normalize()?).try_normalize()?;
                let [far, near] = <[Vec<Plane>; 2]>::try_from(regions).ok()?;
                // (The light edge ends the near region: its farthest end.)
                (dir, a, far, near, if dir.dot(g0) < dir.dot(g1) { g0 } else { g1 })
            }
            WedgeKind::Ve => {
                let m = (g0 - a).cross(g1 - a).cross(g1 - g0).try_normalize()?;
                let dir = if m.dot(g0 - a) > 0.0 { m } else { -m };
                let [sector] = <[Vec<Plane>; 1]>::try_from(regions).ok()?;
                let edge = Plane { n: dir, d: dir.dot(g0) };
                let mut far = sector.clone();
                far.push(Plane { n: -edge.n, d: -edge.d });
                let mut near = sector;
                near.push(edge);
                (dir, g0, far, near, a)
            }
            WedgeKind::EvnNear | WedgeKind::EvnFar => return None,
        };
        let base = dir.dot(feature);
        let diag = (bounds[1] - bounds[0]).length();
        let corners = (0..8).map(|k| DVec3::new(bounds[k & 1].x, bounds[(k >> 1) & 1].y, bounds[k >> 2].z));
        let far_extent = corners.map(|c| dir.dot(c) - base).fold(f64::NEG_INFINITY, f64::max);
        let near_extent = base - dir.dot(light);
        let first = scale.first;
        let finite = [first, far_extent, near_extent].iter().all(|x| x.is_finite());
        (finite && (far_extent > first || near_extent > first)).then(|| WedgeReach {
            dir,
            base,
            first,
            far_extent: far_extent + diag * 1e-6,
            near_extent: near_extent + diag * 1e-6,
            far,
            near,
            apex: a,
            generator: wedge.generator,
            normal: q.plane.n,
            beyond_apex: wedge.kind == WedgeKind::Ev,
        })
    }

    /// The query regions of the shell of the far (or near) part from reach
    /// `r` to `to`, over the `free` ranges of lines: where `±dir · x` lies
    /// between `r` and `to` past the feature (no bound at 0, none past the
    /// part's extent).
    fn shell(&self, far: bool, free: &[[f64; 2]], [r, to]: [f64; 2], regions: &mut Vec<Vec<Plane>>) {
        let (part, extent, s) =
            if far { (&self.far, self.far_extent, 1.0) } else { (&self.near, self.near_extent, -1.0) };
        regions.clear();
        for &range in free {
            let mut reg = part.clone();
            reg.extend(self.lines_between(range, far));
            if r > 0.0 {
                reg.push(Plane { n: -s * self.dir, d: -(s * self.base + r) });
            }
            if to < extent {
                reg.push(Plane { n: s * self.dir, d: s * self.base + to });
            }
            regions.push(reg);
        }
    }

    /// The half-spaces bounding the critical lines of parameters in `[u0,
    /// u1]`, on their near or `far` part (none where the range reaches an
    /// end of the generator, which the regions bound already): the lines
    /// through the apex and the generator points at `u0` and `u1`,
    /// perpendicular to the wedge's plane.
    fn lines_between(&self, [u0, u1]: [f64; 2], far: bool) -> impl Iterator<Item = Plane> + '_ {
        let [g0, g1] = self.generator;
        let at = move |u: f64| g0 + (g1 - g0) * u;
        let mid = at(0.5 * (u0 + u1));
        // (An EV wedge's far part lies beyond its apex, on the other side
        // from the light edge.)
        let inside = if far && self.beyond_apex { 2.0 * self.apex - mid } else { mid };
        [(u0 > 0.0).then_some(u0), (u1 < 1.0).then_some(u1)].into_iter().flatten().filter_map(move |u| {
            let p = Plane::try_new(self.normal.cross(at(u) - self.apex), self.apex)?;
            Some(if p.distance(inside) > 0.0 { Plane { n: -p.n, d: -p.d } } else { p })
        })
    }

    /// Whether the sweep over the faces found within far reach `r` settles
    /// the far region: no free critical line misses every far trace, and
    /// every span lies well inside the reach (a span is a segment, so its
    /// ends decide).
    fn far_settles(&self, vis: &Visibility, r: f64) -> bool {
        if r >= self.far_extent {
            return true;
        }
        let inside = r * INSIDE;
        !vis.unreceived && vis.spans.iter().all(|s| s.points.iter().all(|p| self.dir.dot(*p) - self.base < inside))
    }
}

/// The ranges of the generator parameter that `occluded` leaves free,
/// widened by [`GAP_MARGIN`] and merged; at most [`MAX_GAPS`] of them (more
/// become the one range spanning them), all of `[0, 1]` when a bound is not
/// a number or when none is left (the exact sweep found a free line that
/// rounding closed).
fn free_ranges(occluded: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let all = vec![[0.0, 1.0]];
    let mut occ: Vec<[f64; 2]> = occluded.iter().map(|r| [r[0].min(r[1]), r[0].max(r[1])]).collect();
    if occ.iter().flatten().any(|x| !x.is_finite()) {
        return all;
    }
    occ.sort_by(|x, y| x[0].total_cmp(&y[0]));
    let mut free: Vec<[f64; 2]> = Vec::new();
    let mut push = |lo: f64, hi: f64| {
        let (lo, hi) = ((lo - GAP_MARGIN).max(0.0), (hi + GAP_MARGIN).min(1.0));
        match free.last_mut() {
            Some(last) if lo <= last[1] => last[1] = last[1].max(hi),
            _ => free.push([lo, hi]),
        }
    };
    let mut reach = 0.0f64;
    for &[lo, hi] in &occ {
        if lo > reach {
            push(reach, lo);
        }
        reach = reach.max(hi);
    }
    if reach < 1.0 {
        push(reach, 1.0);
    }
    match free.len() {
        0 => all,
        n if n > MAX_GAPS => vec![[free[0][0], free[n - 1][1]]],
        _ => free,
    }
}

/// [`Cast`]s `q`'s wedge in shells: first the near region, shell by shell
/// over the lines still free, until it covers every line (no curves) or
/// ends at the light; then the far region, shell by shell over the lines
/// left free, until the sweep settles; the last sweep gives the curves.
pub(crate) fn cast_in_reaches(cast: &mut Cast, q: &mut WedgeQuery, reach: &WedgeReach) -> Outcome {
    let next = |r: f64, growth: f64| if r == 0.0 { reach.first } else { r * growth };
    let mut free = vec![[0.0, 1.0]];
    let mut r = 0.0f64;
    while r < reach.near_extent {
        let to = next(r, NEAR_GROWTH);
        reach.shell(false, &free, [r, to], &mut q.regions);
        // (Far traces are cut once the near region is settled: a wholly
        // occluded event needs none.)
        let (near_found, _) = cast.add(q, r == 0.0);
        r = to;
        if near_found {
            let (all, occluded) = cast.near_occlusion();
            if all {
                return Outcome::Occluded;
            }
            free = free_ranges(&occluded);
        }
    }
    cast.cut_far();
    let mut vis = cast.sweep();
    let mut r = 0.0f64;
    while !reach.far_settles(&vis, r) {
        let to = next(r, GROWTH);
        reach.shell(true, &free, [r, to], &mut q.regions);
        if cast.add(q, false) != (false, false) {
            cast.cut_far();
            vis = cast.sweep();
        }
        r = to;
    }
    Outcome::Solved(vis)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_ranges_are_the_widened_complement() {
        let m = GAP_MARGIN;
        // Nothing occluded: everything free.
        assert_eq!(free_ranges(&[]), vec![[0.0, 1.0]]);
        // Reversed ranges, out of order, touching ones merged.
        let f = free_ranges(&[[0.6, 0.4], [0.1, 0.2], [0.2, 0.3]]);
        assert_eq!(f, vec![[0.0, 0.1 + m], [0.3 - m, 0.4 + m], [0.6 - m, 1.0]]);
        // Everything occluded in floating point: all of [0, 1] (the exact
        // sweep said some line is free).
        assert_eq!(free_ranges(&[[0.0, 0.5], [0.5, 1.0]]), vec![[0.0, 1.0]]);
        // A NaN bound: all of [0, 1].
        assert_eq!(free_ranges(&[[0.2, f64::NAN]]), vec![[0.0, 1.0]]);
        // Gaps closer than the margin merge.
        assert_eq!(free_ranges(&[[0.0, 0.5], [0.5 + m / 2.0, 1.0]]), vec![[0.5 - m, 0.5 + 1.5 * m]]);
        // More than MAX_GAPS gaps: the one range spanning them.
        let many: Vec<[f64; 2]> = (0..20).map(|k| [k as f64 / 20.0, (k as f64 + 0.5) / 20.0]).collect();
        let f = free_ranges(&many);
        assert_eq!(f.len(), 1);
        assert!((f[0][0] - (0.025 - m)).abs() < 1e-12 && f[0][1] == 1.0, "{f:?}");
    }
}
