//! EEE and EEEn propagation: selection-based enumeration, shaft queries,
//! per-face hit intervals of the quadric and visibility along its critical
//! lines. Both classes share one path ([`Quadric`] covers both); EEEn differs
//! in its volumes (receivers beyond all three edges, occluders in the hull of
//! the light and the farthest edge) and in where the lines start (their hit
//! point on the light plane).
//!
//! For each event: the receivers lie in the shaft beyond both scene edges
//! (DESIGN §5), the occluders between the light edge and the farther edge in
//! their tetrahedron; both are volume queries of the [`Accelerator`]. Faces
//! adjacent to either scene edge meet every critical line only on that edge
//! (the edge is tangent from the line's light point) and are skipped as
//! `adjacent_to_feature`, as are faces whose plane holds a whole scene edge of
//! the event (T-junctions, decided exactly). For each valid parameter interval, every candidate's
//! hit changes only at roots of its own quadratic and affine functions
//! ([`Quadric::face_breakpoints`]); between consecutive roots of all faces hit,
//! the visible face changes only where two receivers' planes cross on the line
//! ([`Quadric::crossing_breakpoints`]). Each root is located by bisection to
//! `Config::eee_tolerance`; the face first hit beyond the farther edge, with
//! nothing between the light and that edge, receives the curve.

use crate::report::ClassStats;
use crate::{Config, Curve, Progress};
use glam::DVec3;
use penumbra_accel::util::triangle_may_touch_volume;
use penumbra_accel::{Accelerator, ConvexVolume, QueryStats, Scratch};
use penumbra_events::{
    EeeEvent, EeenEvent, EventClass, edge_wings, eee_input, eeen_input, eeen_selection_volume, enumerate_eee,
    enumerate_eeen,
};
use penumbra_geom::eee::{shaft_planes, tetrahedron_planes};
use penumbra_geom::eeen::beyond_planes;
use penumbra_geom::{EeeInterval, FacePlane, Hit, Predicates, Quadric};
use penumbra_scene::{Receivers, Scene};
use rayon::prelude::*;

struct EeeOut {
    tested: u64,
    intersected: u64,
    adjacent: u64,
    faces_away: u64,
    steps: u64,
    narrow: u64,
    curves: Vec<Curve>,
}

/// A face's floating-point volume filter: (may receive: touches the shaft,
/// may occlude per far edge: touches that tetrahedron).
type VolumeFilter = (bool, [bool; 3]);

/// Candidate count above which the volume filter runs before the quadric.
const EAGER_FILTER: usize = 256;

/// Runs the EEE class: statistics (without the time) and curves.
pub(crate) fn run_eee(
    scene: &Scene,
    accel: &dyn Accelerator,
    pred: &Predicates,
    faces_away: &[bool],
    cfg: &Config,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
) -> (ClassStats, Vec<Curve>) {
    let en = enumerate_eee(scene, accel, pred);
    let st = ClassStats {
        events: en.events.len() as u64,
        pyramid_faces: Some(en.pyramid_faces),
        degenerate: en.degenerate,
        ..ClassStats::default()
    };
    run_events(EventClass::Eee, st, &en.skipped, &en.events, cfg, progress, |ev, i, scratch, cands| {
        propagate_eee_one(scene, accel, pred, faces_away, cfg, i, ev, scratch, cands)
    })
}

/// Runs the EEEn class (polygon lights): statistics (without the time) and curves.
pub(crate) fn run_eeen(
    scene: &Scene,
    accel: &dyn Accelerator,
    pred: &Predicates,
    faces_away: &[bool],
    cfg: &Config,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
) -> (ClassStats, Vec<Curve>) {
    let en = enumerate_eeen(scene, accel, pred);
    let st =
        ClassStats { events: en.events.len() as u64, pyramid_faces: Some(en.pyramid_faces), ..ClassStats::default() };
    run_events(EventClass::Eeen, st, &en.skipped, &en.events, cfg, progress, |ev, i, scratch, cands| {
        propagate_eeen_one(scene, accel, pred, faces_away, cfg, i, ev, scratch, cands)
    })
}

/// Propagates every event in parallel (results in event order) and sums the statistics.
fn run_events<E: Sync>(
    class: EventClass,
    mut st: ClassStats,
    skipped: &std::collections::BTreeMap<&'static str, u64>,
    events: &[E],
    cfg: &Config,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
    one: impl Fn(&E, u32, &mut Scratch, &mut Vec<u32>) -> EeeOut + Sync,
) -> (ClassStats, Vec<Curve>) {
    if let Some(p) = progress {
        p(Progress::Start(class, events.len() as u64));
    }
    let results: Vec<EeeOut> = events
        .par_iter()
        .enumerate()
        .map_init(
            || (Scratch::default(), Vec::<u32>::new()),
            |(scratch, cands), (ei, ev)| {
                let r = one(ev, ei as u32, scratch, cands);
                if let Some(p) = progress {
                    p(Progress::Tick);
                }
                r
            },
        )
        .collect();
    for (k, v) in skipped {
        st.skipped.insert(k.to_string(), *v);
    }
    let (mut away, mut adjacent, mut narrow) = (0, 0, 0);
    let mut curves = Vec::new();
    for r in results {
        st.faces_tested += r.tested;
        st.faces_intersected += r.intersected;
        st.curves += r.curves.len() as u64;
        st.refinement_steps += r.steps;
        away += r.faces_away;
        adjacent += r.adjacent;
        narrow += r.narrow;
        curves.extend(r.curves);
    }
    st.skipped.insert("adjacent_to_feature".into(), adjacent);
    st.skipped.insert("interval_below_tolerance".into(), narrow);
    if cfg.receivers == Receivers::Facing {
        st.skipped.insert("receiver_faces_away".into(), away);
    }
    (st, curves)
}

/// One EEEn event: receivers in the intersection of the sets beyond each of
/// its three edges, occluders in the hull of the light and the farthest edge.
#[allow(clippy::too_many_arguments)]
fn propagate_eeen_one(
    scene: &Scene,
    accel: &dyn Accelerator,
    pred: &Predicates,
    faces_away: &[bool],
    cfg: &Config,
    event_index: u32,
    ev: &EeenEvent,
    scratch: &mut Scratch,
    cands: &mut Vec<u32>,
) -> EeeOut {
    let wings = ev.edges.map(|e| edge_wings(scene, e));
    let inp = eeen_input(scene, ev.edges, &wings);
    let light = scene.light.vertices();
    let mut shaft = Vec::new();
    for e in inp.edges {
        beyond_planes(light, e, pred, &mut shaft);
    }
    // Quadric numbering of the far edge: 0, 1 = edges[1], edges[2]; 2 = edges[0].
    let occluders =
        occluder_volumes(&ev.surface.intervals, 3, |far| eeen_selection_volume(light, inp.edges[(far + 1) % 3], pred));
    let surface = Surface {
        class: EventClass::Eeen,
        event_index,
        quad: Quadric::eeen(&inp),
        intervals: ev.surface.intervals.clone(),
        shaft: ConvexVolume { planes: shaft },
        occluders,
        edges: ev.edges.to_vec(),
        edge_ends: inp.edges.to_vec(),
    };
    propagate_surface(scene, accel, pred, faces_away, cfg, &surface, scratch, cands)
}

/// A candidate face kept for one parameter interval.
struct Kept {
    face: u32,
    tri: [DVec3; 3],
    plane: FacePlane,
    recv: bool,
    occ: bool,
}

impl Kept {
    fn hit(&self, quad: &Quadric, t: f64, far: usize) -> Hit {
        filtered(quad.hit(t, far, &self.tri, &self.plane), self.recv, self.occ)
    }
}

/// A hit kept only where the face passed the volume filter for its role.
fn filtered(h: Hit, recv: bool, occ: bool) -> Hit {
    match h {
        Hit::Beyond(_) if !recv => Hit::Miss,
        Hit::Near if !occ => Hit::Miss,
        h => h,
    }
}

#[allow(clippy::too_many_arguments)]
fn propagate_eee_one(
    scene: &Scene,
    accel: &dyn Accelerator,
    pred: &Predicates,
    faces_away: &[bool],
    cfg: &Config,
    event_index: u32,
    ev: &EeeEvent,
    scratch: &mut Scratch,
    cands: &mut Vec<u32>,
) -> EeeOut {
    let wings = [edge_wings(scene, ev.edges[0]), edge_wings(scene, ev.edges[1])];
    let inp = eee_input(scene, ev.light_edge, ev.edges, &wings);
    // Receivers in the shaft beyond both edges; occluders in the tetrahedron
    // of the light edge and the farther edge.
    let mut shaft = Vec::with_capacity(8);
    shaft_planes(inp.light_edge, inp.edges[0], pred, &mut shaft);
    shaft_planes(inp.light_edge, inp.edges[1], pred, &mut shaft);
    let occluders = occluder_volumes(&ev.surface.intervals, 2, |far| {
        let [q0, q1] = inp.light_edge;
        let [a, b] = inp.edges[far];
        ConvexVolume { planes: tetrahedron_planes([q0, q1, a, b], pred) }
    });
    let surface = Surface {
        class: EventClass::Eee,
        event_index,
        quad: Quadric::new(&inp),
        intervals: ev.surface.intervals.clone(),
        shaft: ConvexVolume { planes: shaft },
        occluders,
        edges: ev.edges.to_vec(),
        edge_ends: inp.edges.to_vec(),
    };
    propagate_surface(scene, accel, pred, faces_away, cfg, &surface, scratch, cands)
}

/// Per far-edge index `0..n`, the occluder volume `make(far)` when some
/// interval has that far edge.
fn occluder_volumes(
    intervals: &[EeeInterval],
    n: usize,
    make: impl Fn(usize) -> ConvexVolume,
) -> Vec<Option<ConvexVolume>> {
    (0..n).map(|far| intervals.iter().any(|iv| iv.far == far).then(|| make(far))).collect()
}

/// A ruled quadric surface ready for propagation (EEE or EEEn).
struct Surface {
    class: EventClass,
    event_index: u32,
    quad: Quadric,
    /// Valid parameter intervals with their farthest edge (the quadric's numbering).
    intervals: Vec<EeeInterval>,
    /// Contains the surface beyond the farthest edge (receivers).
    shaft: ConvexVolume,
    /// Per farthest edge, the volume between the light and it (occluders).
    occluders: Vec<Option<ConvexVolume>>,
    /// The generating scene edges (indices, for adjacency) and their endpoints.
    edges: Vec<u32>,
    edge_ends: Vec<[DVec3; 2]>,
}

/// Candidates, exact skips, hit intervals and visibility of one quadric surface.
#[allow(clippy::too_many_arguments)]
fn propagate_surface(
    scene: &Scene,
    accel: &dyn Accelerator,
    pred: &Predicates,
    faces_away: &[bool],
    cfg: &Config,
    sf: &Surface,
    scratch: &mut Scratch,
    cands: &mut Vec<u32>,
) -> EeeOut {
    let mut out =
        EeeOut { tested: 0, intersected: 0, adjacent: 0, faces_away: 0, steps: 0, narrow: 0, curves: Vec::new() };
    let quad = &sf.quad;
    let tol = cfg.eee_tolerance;
    // Parameter ranges narrower than this are not resolved: every root is
    // placed within `tol / 2`, so only wider ranges have a reliable middle.
    let res = 2.0 * tol;
    cands.clear();
    let mut qs = QueryStats::default();
    // (The scene box would cull no face: every face lies in it.)
    let shaft = &sf.shaft;
    accel.query_volume(shaft, scratch, cands, &mut qs);
    let tets = &sf.occluders;
    for vol in tets.iter().flatten() {
        accel.query_volume(vol, scratch, cands, &mut qs);
    }
    cands.sort_unstable();
    cands.dedup();
    let mut adjacent: Vec<u32> =
        sf.edges.iter().flat_map(|&e| scene.adjacency.edges[e as usize].faces.iter().copied()).collect();
    adjacent.sort_unstable();
    // The candidates; per face, the volume filter once it is needed.
    let mut faces: Vec<(u32, Option<VolumeFilter>)> = Vec::with_capacity(cands.len());
    // Faces whose plane holds a whole scene edge of the event (T-junctions: the
    // edge runs along the face without sharing its vertices) meet every
    // critical line only at that edge, like the faces on it: decided exactly.
    let edge_ends = &sf.edge_ends;
    let holds_an_edge = |tri: &[DVec3; 3]| {
        edge_ends.iter().any(|[a, b]| {
            pred.orient3d(tri[0], tri[1], tri[2], *a).is_zero() && pred.orient3d(tri[0], tri[1], tri[2], *b).is_zero()
        })
    };
    for &f in cands.iter() {
        if adjacent.binary_search(&f).is_ok() || holds_an_edge(&scene.triangle(f)) {
            out.adjacent += 1;
        } else {
            faces.push((f, None));
        }
    }
    out.tested = faces.len() as u64;
    // The same floating-point filter for every structure: a face counts as a
    // receiver only inside the shaft and as an occluder only inside the
    // occluder volume of the farthest edge, whatever else a structure returns
    // (so that the floating-point quadric geometry sees the same faces everywhere).
    let filter = |tri: &[DVec3; 3]| {
        let recv = triangle_may_touch_volume(tri, shaft, 0.0);
        let occ = [0, 1, 2]
            .map(|k| tets.get(k).and_then(|v| v.as_ref()).is_some_and(|v| triangle_may_touch_volume(tri, v, 0.0)));
        (recv, occ)
    };
    // Evaluated lazily (only for faces the quadric hits) when the structure
    // culled well; eagerly when it returned many faces (brute force, BSP
    // fragments), where it spares most breakpoint searches. The same answers
    // either way: a face outside every volume contributes nothing.
    if faces.len() > EAGER_FILTER {
        for (f, flt) in faces.iter_mut() {
            *flt = Some(filter(&scene.triangle(*f)));
        }
    }
    let mut hits: Vec<Hit> = Vec::new();
    let mut intersected: Vec<u32> = Vec::new();
    let mut own: Vec<f64> = Vec::new();
    let mut global: Vec<f64> = Vec::new();
    let mut sub: Vec<f64> = Vec::new();
    for &EeeInterval { t: [ta, tb], far } in &sf.intervals {
        if tb - ta < res {
            // Narrower than the refinement can resolve: no curves (counted).
            out.narrow += 1;
            continue;
        }
        // Per face: its own breakpoints; keep the faces hit somewhere.
        let mut kept: Vec<Kept> = Vec::new();
        global.clear();
        global.extend([ta, tb]);
        for (f, flt) in faces.iter_mut() {
            let f = *f;
            if let Some((recv, occ)) = *flt
                && !recv
                && !occ[far]
            {
                continue;
            }
            let (tri, pl) = quad.local(&scene.triangle(f));
            own.clear();
            out.steps += quad.face_breakpoints(&tri, &pl, far, (ta, tb), tol, &mut own);
            own.extend([ta, tb]);
            own.sort_by(f64::total_cmp);
            own.dedup();
            hits.clear();
            for w in own.windows(2) {
                if w[1] - w[0] >= res {
                    hits.push(quad.hit(0.5 * (w[0] + w[1]), far, &tri, &pl));
                }
            }
            if hits.iter().all(|h| *h == Hit::Miss) {
                continue;
            }
            let (recv, occ) = *flt.get_or_insert_with(|| filter(&scene.triangle(f)));
            let mut hit = false;
            let mut beyond = false;
            for h in &hits {
                match filtered(*h, recv, occ[far]) {
                    Hit::Miss => {}
                    Hit::Near => hit = true,
                    Hit::Beyond(_) => {
                        hit = true;
                        beyond = true;
                    }
                }
            }
            if beyond {
                intersected.push(f);
            }
            if hit {
                global.extend_from_slice(&own);
                kept.push(Kept { face: f, tri, plane: pl, recv, occ: occ[far] });
            }
        }
        if kept.is_empty() {
            continue;
        }
        global.sort_by(f64::total_cmp);
        global.dedup();
        // Runs of (t0, t1, visible face).
        let mut runs: Vec<(f64, f64, Option<u32>)> = Vec::new();
        let mut receivers: Vec<usize> = Vec::new();
        for w in global.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b - a < res {
                continue;
            }
            let tm = 0.5 * (a + b);
            receivers.clear();
            let mut blocked = false;
            for (k, c) in kept.iter().enumerate() {
                match c.hit(quad, tm, far) {
                    Hit::Miss => {}
                    Hit::Near => {
                        blocked = true;
                        break;
                    }
                    Hit::Beyond(_) => receivers.push(k),
                }
            }
            if blocked || receivers.is_empty() {
                runs.push((a, b, None));
                continue;
            }
            if receivers.len() == 1 {
                runs.push((a, b, Some(kept[receivers[0]].face)));
                continue;
            }
            sub.clear();
            sub.extend([a, b]);
            for (i, &x) in receivers.iter().enumerate() {
                for &y in &receivers[i + 1..] {
                    out.steps += quad.crossing_breakpoints(&kept[x].plane, &kept[y].plane, (a, b), tol, &mut sub);
                }
            }
            sub.sort_by(f64::total_cmp);
            sub.dedup();
            for s in sub.windows(2) {
                if s[1] - s[0] < res {
                    continue;
                }
                let tm = 0.5 * (s[0] + s[1]);
                let mut best: Option<(f64, u32)> = None;
                for &k in &receivers {
                    if let Hit::Beyond(d) = kept[k].hit(quad, tm, far) {
                        let cand = (d, kept[k].face);
                        if best.is_none_or(|b| cand.0 < b.0 || cand.0 == b.0 && cand.1 < b.1) {
                            best = Some(cand);
                        }
                    }
                }
                runs.push((s[0], s[1], best.map(|b| b.1)));
            }
        }
        // Merge into curves: runs of one face join across unresolved gaps;
        // between different faces the boundary is the middle of the gap.
        let mut i = 0;
        let mut start = ta;
        while i < runs.len() {
            let (_, mut t1, face) = runs[i];
            let t0 = start;
            let mut j = i + 1;
            while j < runs.len() && runs[j].2 == face {
                t1 = runs[j].1;
                j += 1;
            }
            if j < runs.len() {
                t1 = 0.5 * (t1 + runs[j].0);
            } else {
                t1 = tb;
            }
            start = t1;
            i = j;
            let Some(face) = face else { continue };
            if cfg.receivers == Receivers::Facing && faces_away[face as usize] {
                out.faces_away += 1;
                continue;
            }
            let (_, pl) = quad.local(&scene.triangle(face));
            let arc = quad.arc_on(&pl);
            // An end of a valid interval can be singular (the far edge's hit
            // point at infinity): fall back to the arc, then to a parameter
            // one tolerance inside.
            let end = |t: f64, inward: f64| {
                [quad.point_on(t, far, &pl), arc.point(t), quad.point_on(t + inward, far, &pl)]
                    .into_iter()
                    .find(|p| p.is_finite())
                    .unwrap_or_else(|| arc.point(t + inward))
            };
            out.curves.push(Curve {
                class: sf.class,
                event: sf.event_index,
                face,
                u: [t0, t1],
                points: [end(t0, tol), end(t1, -tol)],
                arc: Some(arc),
            });
        }
    }
    intersected.sort_unstable();
    intersected.dedup();
    out.intersected = intersected.len() as u64;
    out
}
