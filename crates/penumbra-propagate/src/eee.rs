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
//! adjacent to a scene edge of the event, or whose plane holds a whole one
//! (T-junctions), meet every critical line at that edge or hold it in their
//! plane: skipped as `adjacent_to_feature` when exactly no line lies in their
//! plane, else decided by the exact contact alone. Candidates outside both volumes
//! of every valid interval's lines (the occluder tetrahedron of its light
//! sub-segment and far-edge hits, the receiver shaft beyond them) are dropped
//! before any per-face work. For each valid parameter interval, every candidate's
//! hit changes only at roots of its own quadratic and affine functions
//! ([`Quadric::face_breakpoints`]); between consecutive roots of all faces hit,
//! the visible face changes only where two receivers' planes cross on the line
//! ([`Quadric::crossing_breakpoints`]). Each root is located by bisection to
//! `Config::eee_tolerance`; the face first hit beyond the farther edge, with
//! nothing between the light and that edge, receives the curve.

use crate::report::ClassStats;
use crate::{Config, Curve, Generators, Progress, propagate_chunked};
use glam::DVec3;
use penumbra_accel::util::triangle_outside_planes;
use penumbra_accel::{Accelerator, ConvexVolume, QueryStats, Scratch};
use penumbra_events::{
    EeeEvent, EeenEvent, EventClass, SelectionCandidates, SkipReason, edge_by_position, edge_wings, eee_input,
    eee_selection_volume, eeen_input, eeen_selection_volume, enumerate_eee, enumerate_eeen, selection_candidates,
};
use penumbra_geom::contact::{FanLines, FanRegions, LineBalls, PointFan, QuadricLines, RangePolys};
use penumbra_geom::eee::{FanPlane, shaft_planes, tetrahedron_planes};
use penumbra_geom::eeen::{beyond_planes, hull_planes};
use penumbra_geom::{
    EeeInput, EeeInterval, EeenInput, FacePlane, Hit, Plane, Predicates, PreparedPlane, Quadric, Sign, TriangleEdges,
};
use penumbra_scene::{Receivers, Scene};
use rayon::prelude::*;

/// What one surface's propagation found and skipped.
#[derive(Default)]
struct EeeOut {
    tested: u64,
    intersected: u64,
    adjacent: u64,
    in_fan_plane: u64,
    faces_away: u64,
    steps: u64,
    narrow: u64,
    curves: Vec<Curve>,
    /// The faces met, when the run records them.
    faces: Vec<u32>,
}

/// A face's floating-point volume filter: may it receive (no plane of the
/// shaft has it wholly outside), may it occlude per far edge (likewise for
/// that tetrahedron); each part computed when first asked for. `known`: the
/// filter is in force for the face (from the start when it runs eagerly, else
/// from the first interval where the quadric hits it), so that faces it
/// rejects skip the breakpoint search of later intervals.
#[derive(Default)]
struct VolumeFilter {
    known: bool,
    recv: std::cell::OnceCell<bool>,
    occ: [std::cell::OnceCell<bool>; 3],
}

/// Candidate count above which the volume filter runs before the quadric.
const EAGER_FILTER: usize = 256;

/// Which floating-point volumes bound a surface's candidates besides its
/// shaft and occluder volumes: a run uses all of them; the test that shows
/// them conservative runs without, as its reference.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Culling {
    /// The slabs of planar surfaces in the shaft, and each valid interval's
    /// own volumes.
    Tight,
    /// The shaft and the occluder volumes alone.
    #[cfg_attr(not(test), allow(dead_code))]
    ShaftOnly,
}

/// Runs the EEE class: statistics (without the time) and curves.
pub(crate) fn run_eee(
    scene: &Scene,
    accel: &dyn Accelerator,
    pred: &Predicates,
    faces_away: &[bool],
    cfg: &Config,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
    culling: Culling,
) -> (ClassStats, Vec<Curve>) {
    let mut en = enumerate_eee(scene, accel, pred);
    let st = ClassStats {
        events: en.events.len() as u64,
        pyramid_faces: Some(en.pyramid_faces),
        degenerate: en.degenerate,
        skipped: std::mem::take(&mut en.skipped),
        ..ClassStats::default()
    };
    let faces = FaceTable::new(scene, faces_away);
    // Occluder tetrahedra by (light edge, farther scene edge).
    let keys = eee_occluder_keys(&en.events);
    // (The same tetrahedra as the enumeration's selection queries, whose
    // faces it kept: only those of far edges are kept on, the rest freed
    // before the cache is built.)
    let mut sel = std::mem::take(&mut en.selections);
    sel.retain(|(k, _)| keys.binary_search(k).is_ok());
    sel.shrink_to_fit();
    let known = |k: (u32, u32)| sel.binary_search_by_key(&k, |(key, _)| *key).ok().map(|i| &sel[i].1[..]);
    let occ = occluder_cache(scene, keys, accel, |k| eee_occluder_volume(scene, k, pred), known);
    drop(sel);
    let ctx = QuadricRun { scene, accel, pred, faces: &faces, cfg, culling };
    run_events(
        EventClass::Eee,
        st,
        &mut en.events,
        cfg,
        progress,
        |ev, i, buf| propagate_eee_one(&ctx, &occ, i, ev, buf),
        |ev| ev.surface.intervals = Vec::new(),
    )
}

/// The (light edge, far edge) keys of a run's EEE occluder volumes, sorted,
/// each once.
fn eee_occluder_keys(events: &[EeeEvent]) -> Vec<(u32, u32)> {
    let mut keys: Vec<(u32, u32)> =
        events.iter().flat_map(|ev| eee_far_edges(ev).map(move |e| (ev.light_edge, e))).collect();
    keys.par_sort_unstable();
    keys.dedup();
    keys
}

/// The occluder tetrahedron of (light edge, far edge): the same volume as
/// that selection query's.
fn eee_occluder_volume(scene: &Scene, (li, e): (u32, u32), pred: &Predicates) -> ConvexVolume {
    eee_selection_volume(scene.light.edges()[li as usize], edge_by_position(scene, e), pred)
}

/// The EEEn occluder hull of the light and far edge `e` (in position order).
fn eeen_occluder_volume(scene: &Scene, e: u32, pred: &Predicates) -> ConvexVolume {
    eeen_selection_volume(scene.light.vertices(), edge_by_position(scene, e), pred)
}

/// The [`beyond_planes`] of scene edge `e` (in position order) under the light.
fn edge_beyond(scene: &Scene, e: u32, pred: &Predicates) -> Vec<Plane> {
    let mut v = Vec::new();
    beyond_planes(scene.light.vertices(), edge_by_position(scene, e), pred, &mut v);
    v
}

/// The scene edge of an EEEn event with far index `k` (the quadric's
/// numbering: 0, 1 = edges[1], edges[2]; 2 = edges[0]).
fn eeen_far_edge(ev: &EeenEvent, k: usize) -> u32 {
    ev.edges[(k + 1) % 3]
}

/// The scene edges that are the farther edge of some valid interval of an EEE
/// event (the fan's parameter edge for a planar fan).
fn eee_far_edges(ev: &EeeEvent) -> impl Iterator<Item = u32> + '_ {
    far_indices(&ev.surface.intervals, 2).map(|k| ev.edges[k])
}

/// The far-edge indices in `0..n` (the quadric's numbering) that some valid
/// interval has.
fn far_indices(intervals: &[EeeInterval], n: usize) -> impl Iterator<Item = usize> + '_ {
    (0..n).filter(move |&k| intervals.iter().any(|iv| iv.far == k))
}

/// Values computed once per run for a set of keys, in parallel (each worker
/// with its own query scratch), and looked up by key.
struct Keyed<K, V> {
    keys: Vec<K>,
    values: Vec<V>,
}

impl<K: Ord + Copy + Send + Sync, V: Send> Keyed<K, V> {
    fn build(mut keys: Vec<K>, make: impl Fn(K, &mut Scratch) -> V + Sync) -> Self {
        keys.par_sort_unstable();
        keys.dedup();
        let values = keys.par_iter().map_init(Scratch::default, |scratch, &k| make(k, scratch)).collect();
        Keyed { keys, values }
    }

    /// The value of `key`, which must be one of the keys built.
    fn get(&self, key: K) -> &V {
        let i = self.keys.binary_search(&key).expect("every key of the run is cached");
        &self.values[i]
    }
}

/// The occluder volumes of a class's events and the faces the structure
/// returns for each, queried once per volume: the volume depends only on the
/// light (edge) and the farther scene edge, which many events share (on the
/// interior, EEE's occluder queries visited 9.0 M nodes per run against 5.3 M
/// for the shafts). The same volume, built the same way, as each event would
/// build; the same faces.
type OccluderCache = Keyed<(u32, u32), (ConvexVolume, FaceList)>;

/// The [`OccluderCache`] of `keys`: each volume from `make`, its faces from
/// `known` where it has them (the same structure's answer to the same
/// volume, queried before, already so filtered), else from the structure,
/// kept only where no plane of the volume has them wholly outside (the
/// occluder filter every structure gets: a face it rejects occludes no line,
/// and one that receives is in the shaft's answer too), so that a run holds
/// no more of them than it can use.
fn occluder_cache<'k>(
    scene: &Scene,
    keys: Vec<(u32, u32)>,
    accel: &dyn Accelerator,
    make: impl Fn((u32, u32)) -> ConvexVolume + Sync,
    known: impl Fn((u32, u32)) -> Option<&'k [u32]> + Sync,
) -> OccluderCache {
    Keyed::build(keys, |k, scratch| {
        let v = make(k);
        let faces = match known(k) {
            Some(faces) => FaceList::new(faces.to_vec()),
            None => {
                let mut faces = Vec::new();
                accel.query_volume(&v, scratch, &mut faces, &mut QueryStats::default());
                faces.retain(|&f| !triangle_outside_planes(&scene.triangle(f), &v.planes));
                FaceList::new(faces)
            }
        };
        (v, faces)
    })
}

/// A set of face indices held compactly for the whole run: ascending, each
/// as its difference from the one before in LEB128 bytes (the occluder
/// volumes of a dense scene hold tens of millions of faces, mostly numbered
/// close together, so about one byte each instead of four). The order is
/// free: the candidates they join are sorted by position before use.
struct FaceList {
    bytes: Box<[u8]>,
}

impl FaceList {
    /// The list of `faces` (any order, each once).
    fn new(mut faces: Vec<u32>) -> Self {
        faces.sort_unstable();
        let mut bytes = Vec::with_capacity(faces.len() + faces.len() / 4);
        let mut prev = 0u32;
        for f in faces {
            let mut d = f - prev;
            prev = f;
            while d >= 0x80 {
                bytes.push((d as u8 & 0x7f) | 0x80);
                d >>= 7;
            }
            bytes.push(d as u8);
        }
        FaceList { bytes: bytes.into_boxed_slice() }
    }

    /// The faces, ascending.
    fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        let mut it = self.bytes.iter();
        let mut prev = 0u32;
        std::iter::from_fn(move || {
            let (mut d, mut shift) = (0u32, 0);
            loop {
                let b = *it.next()?;
                d |= u32::from(b & 0x7f) << shift;
                if b < 0x80 {
                    break;
                }
                shift += 7;
            }
            prev += d;
            Some(prev)
        })
    }
}

/// Runs the EEEn class (polygon lights): statistics (without the time) and curves.
pub(crate) fn run_eeen(
    scene: &Scene,
    accel: &dyn Accelerator,
    pred: &Predicates,
    faces_away: &[bool],
    cfg: &Config,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
    culling: Culling,
) -> (ClassStats, Vec<Curve>) {
    let mut en = enumerate_eeen(scene, accel, pred);
    let st = ClassStats {
        events: en.events.len() as u64,
        pyramid_faces: Some(en.pyramid_faces),
        degenerate: en.degenerate,
        skipped: std::mem::take(&mut en.skipped),
        ..ClassStats::default()
    };
    let faces = FaceTable::new(scene, faces_away);
    // Occluder hulls by farther scene edge.
    let keys = eeen_far_edges(&en.events).into_iter().map(|e| (0, e)).collect();
    let occ = occluder_cache(scene, keys, accel, |(_, e)| eeen_occluder_volume(scene, e, pred), |_| None);
    let beyond: BeyondCache =
        Keyed::build(en.events.iter().flat_map(|ev| ev.edges).collect(), |e, _| edge_beyond(scene, e, pred));
    let ctx = QuadricRun { scene, accel, pred, faces: &faces, cfg, culling };
    run_events(
        EventClass::Eeen,
        st,
        &mut en.events,
        cfg,
        progress,
        |ev, i, buf| propagate_eeen_one(&ctx, &occ, &beyond, i, ev, buf),
        |ev| ev.surface.intervals = Vec::new(),
    )
}

/// Per scene edge of some EEEn event, its [`beyond_planes`] under the light
/// (a function of the edge alone, as the edge is taken in position order;
/// built once per run instead of three times per event).
type BeyondCache = Keyed<u32, Vec<Plane>>;

/// Propagates every event in parallel (results in event order) and sums the
/// statistics into `st` (which holds the enumeration's skips); `release`
/// frees an event's intervals once its chunk is done.
fn run_events<E: Sync>(
    class: EventClass,
    mut st: ClassStats,
    events: &mut [E],
    cfg: &Config,
    progress: Option<&(dyn Fn(Progress) + Sync)>,
    one: impl Fn(&E, u32, &mut QuadricBuffers) -> EeeOut + Sync,
    release: impl Fn(&mut E),
) -> (ClassStats, Vec<Curve>) {
    if let Some(p) = progress {
        p(Progress::Start(class, events.len() as u64));
    }
    let (mut away, mut adjacent, mut narrow, mut in_plane) = (0, 0, 0, 0);
    let mut curves = Vec::new();
    propagate_chunked(
        events,
        progress,
        QuadricBuffers::default,
        one,
        |ei, r: EeeOut| {
            st.faces_met.extend(r.faces.iter().map(|&f| (ei, f)));
            in_plane += r.in_fan_plane;
            st.faces_tested += r.tested;
            st.faces_intersected += r.intersected;
            st.curves += r.curves.len() as u64;
            st.refinement_steps += r.steps;
            away += r.faces_away;
            adjacent += r.adjacent;
            narrow += r.narrow;
            curves.extend(r.curves);
        },
        release,
    );
    st.skipped.insert(SkipReason::AdjacentToFeature, adjacent);
    st.skipped.insert(SkipReason::IntervalBelowTolerance, narrow);
    st.skipped.insert(SkipReason::InFanPlane, in_plane);
    if cfg.receivers != Receivers::All {
        st.skipped.insert(SkipReason::ReceiverFacesAway, away);
    }
    (st, curves)
}

/// One EEEn event: receivers in the intersection of the sets beyond each of
/// its three edges, occluders in the hull of the light and the farthest edge.
fn propagate_eeen_one(
    ctx: &QuadricRun,
    occ: &OccluderCache,
    beyond: &BeyondCache,
    event_index: u32,
    ev: &EeenEvent,
    buf: &mut QuadricBuffers,
) -> EeeOut {
    let scene = ctx.scene;
    let wings = ev.edges.map(|e| edge_wings(scene, e));
    let inp = eeen_input(scene, ev.edges, &wings);
    let light = scene.light.vertices();
    let scale = ctx.faces.scale;
    let slab = eeen_slab(ev, scale).filter(|_| ctx.culling == Culling::Tight);
    let wedge = WedgeCull::eeen_fan(ev, &inp, slab, scale);
    let shaft = eeen_shaft(ev, slab, |e| beyond.get(e).as_slice());
    // Quadric numbering of the far edge: 0, 1 = edges[1], edges[2]; 2 = edges[0].
    let occluders = occluder_volumes(&ev.surface.intervals, 3, |far| occ.get((0, eeen_far_edge(ev, far))));
    let surface = Surface {
        class: EventClass::Eeen,
        event_index,
        generators: Generators::Eeen { edges: ev.edges },
        quad: match &ev.surface.fan {
            None => Quadric::eeen(&inp),
            Some(fan) => Quadric::eeen_fan(&inp, fan.apex),
        },
        intervals: ev.surface.intervals.clone(),
        shaft,
        occluders,
        edges: ev.edges.to_vec(),
        edge_ends: inp.edges.to_vec(),
        fan_plane: ev.surface.fan.map(|f| f.plane),
        light: Some(light),
        exact: match &ev.surface.fan {
            None => Exact::Lines(QuadricLines::Eeen(inp)),
            Some(fan) => Exact::Fan(FanLines::Eeen { inp, plane: fan.plane }),
        },
        point_fan: None,
        wedge,
        slab,
    };
    propagate_surface(ctx, &surface, buf)
}

/// A candidate face kept for one parameter interval: its place among the
/// surface's candidates, and its triangle and plane in the quadric's local
/// coordinates.
struct Kept {
    cand: usize,
    plane: FacePlane,
    /// The local triangle's edge lines, for the hits at every `t`.
    edges: TriangleEdges,
}

/// The hit of the line at `t` on a face: through its edge in a fan's plane
/// when it touches the plane so (decided on that segment, independent of the
/// face's vertex order), else through the triangle.
fn hit_of(quad: &Quadric, t: f64, far: usize, edges: &TriangleEdges, pl: &FacePlane, seg: &Option<[DVec3; 2]>) -> Hit {
    match seg {
        Some([r, s]) => quad.hit_segment(t, far, *r, *s),
        None => quad.hit_edges(t, far, edges, pl),
    }
}

/// A hit kept only where the face passed the volume filter for its role
/// (each part of the filter asked for only by the role that needs it).
fn filtered(h: Hit, recv: impl FnOnce() -> bool, occ: impl FnOnce() -> bool) -> Hit {
    match h {
        Hit::Beyond(_) if !recv() => Hit::Miss,
        Hit::Near if !occ() => Hit::Miss,
        h => h,
    }
}

fn propagate_eee_one(
    ctx: &QuadricRun,
    occ: &OccluderCache,
    event_index: u32,
    ev: &EeeEvent,
    buf: &mut QuadricBuffers,
) -> EeeOut {
    let (scene, pred) = (ctx.scene, ctx.pred);
    let wings = [edge_wings(scene, ev.edges[0]), edge_wings(scene, ev.edges[1])];
    let inp = eee_input(scene, ev.light_edge, ev.edges, &wings);
    let point_fan = eee_point_fan(ev, inp, pred);
    let tight = ctx.culling == Culling::Tight;
    let wedge = point_fan.as_ref().filter(|_| tight).and_then(|f| WedgeCull::point_fan(f, ctx.faces.scale));
    let slab = eee_slab(ev, &inp, wedge.as_ref(), ctx.faces.scale).filter(|_| tight);
    // Receivers in the shaft beyond both edges; occluders in the tetrahedron
    // of the light edge and the farther edge.
    let shaft = eee_shaft(scene, ev, slab, pred);
    let tetrahedron = |far: usize| occ.get((ev.light_edge, ev.edges[far]));
    let (quad, occluders, intervals) = match ev.surface.fan {
        None => {
            (Quadric::new(&inp), occluder_volumes(&ev.surface.intervals, 2, tetrahedron), ev.surface.intervals.clone())
        }
        // A fan: parameterised on its farther edge (the quadric's far index 2).
        Some(t_apex) => {
            let far = ev.surface.intervals[0].far;
            (
                Quadric::fan(&inp, t_apex, far),
                vec![None, None, Some(tetrahedron(far))],
                ev.surface.intervals.iter().map(|iv| EeeInterval { far: 2, ..*iv }).collect(),
            )
        }
    };
    let surface = Surface {
        class: EventClass::Eee,
        event_index,
        generators: Generators::Eee { light_edge: ev.light_edge, edges: ev.edges },
        quad,
        intervals,
        shaft,
        occluders,
        edges: ev.edges.to_vec(),
        edge_ends: inp.edges.to_vec(),
        fan_plane: ev.surface.fan.map(|_| FanPlane::Points([inp.edges[0][0], inp.edges[0][1], inp.edges[1][0]])),
        light: None,
        exact: match ev.surface.fan {
            None => Exact::Lines(QuadricLines::Eee(inp)),
            Some(_) => Exact::Fan(FanLines::Eee { inp, far: ev.surface.intervals[0].far }),
        },
        point_fan,
        wedge,
        slab,
    };
    propagate_surface(ctx, &surface, buf)
}

/// The receiver shaft of an EEE event: beyond both scene edges, seen from
/// the light edge, and for a regulus through one point within its slab
/// (the volume [`run_eee`] queries for it).
fn eee_shaft(scene: &Scene, ev: &EeeEvent, slab: Option<[Plane; 2]>, pred: &Predicates) -> ConvexVolume {
    let q = scene.light.edges()[ev.light_edge as usize];
    let mut planes = Vec::with_capacity(10);
    for e in ev.edges {
        shaft_planes(q, edge_by_position(scene, e), pred, &mut planes);
    }
    planes.extend(slab.into_iter().flatten());
    ConvexVolume { planes }
}

/// The slab about the plane of an EEE fan ([`fan_slab`] of the input points
/// spanning it) or of a regulus through one point (its [`WedgeCull`]).
fn eee_slab(ev: &EeeEvent, inp: &EeeInput, point: Option<&WedgeCull>, scale: f64) -> Option<[Plane; 2]> {
    match ev.surface.fan {
        Some(_) => fan_slab(&FanPlane::Points([inp.edges[0][0], inp.edges[0][1], inp.edges[1][0]]), scale),
        None => point.map(|p| p.slab),
    }
}

/// An EEE event cast as a regulus whose lines all pass through one point
/// ([`PointFan`]): its plane region; `None` for any other event.
fn eee_point_fan<'a>(ev: &EeeEvent, inp: EeeInput<'a>, pred: &Predicates) -> Option<FanLines<'a>> {
    (ev.surface.fan.is_none() && ev.surface.degenerate)
        .then(|| PointFan::of(&inp, pred))
        .flatten()
        .map(|kind| FanLines::EeePoint { inp, kind })
}

/// [`eee_shaft`] of an event, with its [`WedgeCull`] found as
/// [`propagate_eee_one`] finds it (`scale`: [`scene_scale`]).
fn eee_event_shaft(scene: &Scene, ev: &EeeEvent, scale: f64, pred: &Predicates) -> ConvexVolume {
    let wings = [edge_wings(scene, ev.edges[0]), edge_wings(scene, ev.edges[1])];
    let inp = eee_input(scene, ev.light_edge, ev.edges, &wings);
    let point = eee_point_fan(ev, inp, pred).and_then(|f| WedgeCull::point_fan(&f, scale));
    eee_shaft(scene, ev, eee_slab(ev, &inp, point.as_ref(), scale), pred)
}

/// The slab about an EEEn fan's plane ([`fan_slab`]); `None` for a regulus.
fn eeen_slab(ev: &EeenEvent, scale: f64) -> Option<[Plane; 2]> {
    ev.surface.fan.and_then(|f| fan_slab(&f.plane, scale))
}

/// The far edges of a run's EEEn occluder volumes, ascending, each once.
fn eeen_far_edges(events: &[EeenEvent]) -> Vec<u32> {
    let mut far: Vec<u32> =
        events.iter().flat_map(|ev| far_indices(&ev.surface.intervals, 3).map(|k| eeen_far_edge(ev, k))).collect();
    far.par_sort_unstable();
    far.dedup();
    far
}

/// The receiver shaft of an EEEn event: beyond each of its three edges
/// (`beyond`: an edge's [`beyond_planes`]), and for a fan within the slab
/// about its plane.
fn eeen_shaft<B: AsRef<[Plane]>>(ev: &EeenEvent, slab: Option<[Plane; 2]>, beyond: impl Fn(u32) -> B) -> ConvexVolume {
    let mut planes = Vec::new();
    for e in ev.edges {
        planes.extend_from_slice(beyond(e).as_ref());
    }
    planes.extend(slab.into_iter().flatten());
    ConvexVolume { planes }
}

/// The volume queries [`run_eee`] / [`run_eeen`] send a structure, each with
/// the faces a perfect structure would return: the selection's
/// ([`selection_candidates`]); each event's shaft with the faces its surface
/// meets beyond its far edge (`met`: the class's [`ClassStats::faces_met`],
/// from a run over the scene with any structure), its receivers; and each
/// occluder volume (for EEE the selection tetrahedron of the light edge and
/// the far edge, whose answer the run reuses) with the faces the driver's own
/// occluder filter keeps (no plane of the volume has them wholly outside)
/// that a refined structure's clip of the triangle to the volume keeps too:
/// which of them block a critical line is found only by the visibility
/// search, so no structure can know fewer for that volume. The driver
/// through these gives the same events, curves and faces met as through any
/// structure.
pub(crate) fn volume_candidates(
    scene: &Scene,
    class: EventClass,
    pred: &Predicates,
    met: &ClassStats,
) -> Result<Vec<SelectionCandidates>, crate::PropagateError> {
    let mut out = selection_candidates(scene, class, pred);
    let n = scene.triangles.len() as u32;
    let brute = penumbra_accel::BruteForce::build(&scene.triangle_positions());
    let mut per_event = |events: usize, shaft: &dyn Fn(usize) -> ConvexVolume| {
        if met.events != events as u64
            || met.faces_met.len() as u64 != met.faces_intersected
            || met.faces_met.iter().any(|&(e, f)| e as usize >= events || f >= n)
        {
            return Err(crate::PropagateError::FacesNotRecorded(class));
        }
        let mut faces = vec![Vec::new(); events];
        for &(e, f) in &met.faces_met {
            faces[e as usize].push(f);
        }
        out.extend(faces.into_iter().enumerate().map(|(i, mut faces)| {
            faces.sort_unstable();
            faces.dedup();
            SelectionCandidates { query: shaft(i), faces }
        }));
        Ok(())
    };
    let tris = scene.triangle_positions();
    let eps = penumbra_accel::util::margin(&penumbra_accel::util::Aabb::of_triangles(&tris));
    let occluders = |volumes: Vec<ConvexVolume>| -> Vec<SelectionCandidates> {
        volumes
            .into_par_iter()
            .map(|query| {
                let faces = (0..n)
                    .filter(|&f| {
                        let t = &tris[f as usize];
                        !triangle_outside_planes(t, &query.planes)
                            && penumbra_accel::util::triangle_may_touch_volume(t, &query, eps)
                    })
                    .collect();
                SelectionCandidates { query, faces }
            })
            .collect()
    };
    match class {
        EventClass::Eee => {
            let en = enumerate_eee(scene, &brute, pred);
            let scale = scene_scale(scene);
            per_event(en.events.len(), &|i| eee_event_shaft(scene, &en.events[i], scale, pred))?;
            out.extend(occluders(
                eee_occluder_keys(&en.events).into_iter().map(|k| eee_occluder_volume(scene, k, pred)).collect(),
            ));
        }
        EventClass::Eeen => {
            let en = enumerate_eeen(scene, &brute, pred);
            let scale = scene_scale(scene);
            per_event(en.events.len(), &|i| {
                let ev = &en.events[i];
                eeen_shaft(ev, eeen_slab(ev, scale), |e| edge_beyond(scene, e, pred))
            })?;
            let far = eeen_far_edges(&en.events);
            out.extend(occluders(far.into_iter().map(|e| eeen_occluder_volume(scene, e, pred)).collect()));
        }
        // (EVn's propagation is by wedges: [`crate::exact_candidates`].)
        EventClass::Ve | EventClass::Ev | EventClass::Evn => {}
    }
    Ok(out)
}

/// Per far-edge index `0..n`, the occluder volume `make(far)` when some
/// interval has that far edge.
fn occluder_volumes<'a>(
    intervals: &[EeeInterval],
    n: usize,
    make: impl Fn(usize) -> &'a (ConvexVolume, FaceList),
) -> Vec<Option<&'a (ConvexVolume, FaceList)>> {
    let mut v = vec![None; n];
    for far in far_indices(intervals, n) {
        v[far] = Some(make(far));
    }
    v
}

/// A ruled quadric surface ready for propagation (EEE or EEEn).
struct Surface<'a> {
    class: EventClass,
    event_index: u32,
    generators: Generators,
    quad: Quadric,
    /// Valid parameter intervals with their farthest edge (the quadric's numbering).
    intervals: Vec<EeeInterval>,
    /// Contains the surface beyond the farthest edge (receivers).
    shaft: ConvexVolume,
    /// Per farthest edge, the volume between the light and it (occluders)
    /// and the faces the structure returned for it ([`OccluderCache`]).
    occluders: Vec<Option<&'a (ConvexVolume, FaceList)>>,
    /// The generating scene edges (indices, for adjacency) and their endpoints.
    edges: Vec<u32>,
    edge_ends: Vec<[DVec3; 2]>,
    /// A fan's plane: faces lying in it contain the lines they meet, so they
    /// neither occlude nor receive (decided exactly).
    fan_plane: Option<FanPlane>,
    /// EEEn: the light polygon the lines start from (EEE: `None`, the lines
    /// start on the light edge or at a fan's apex).
    light: Option<&'a [DVec3]>,
    /// The exact lines, for the faces the surface meets.
    exact: Exact<'a>,
    /// A regulus whose lines all pass through one point: its plane region,
    /// which decides the faces lying in its plane.
    point_fan: Option<FanLines<'a>>,
    /// The culling wedges of such a regulus or of an EEEn fan, when they can
    /// be built ([`WedgeCull`]).
    wedge: Option<WedgeCull>,
    /// For a fan (or a regulus through one point), the slab about its plane
    /// ([`fan_slab`]), which bounds its shaft and its intervals' volumes.
    slab: Option<[Plane; 2]>,
}

/// A surface's exact critical lines ([`penumbra_geom::contact`]).
enum Exact<'a> {
    /// A regulus: tested line by line.
    Lines(QuadricLines<'a>),
    /// A planar fan: its region, for every face at once.
    Fan(FanLines<'a>),
}

/// Valid intervals narrower than this are not culled by their own volumes.
const CULL_MIN_WIDTH: f64 = 1e-7;

/// Halvings of an interval's range for the cheap proofs, where undecided.
const RANGE_DEPTH: u32 = 6;

/// Ranges of doubles around a valid interval, for the cheap proofs of the
/// faces' contact: `outer` holds the exact interval, `inner` (when known)
/// lies in it; and the critical line in balls.
#[derive(Clone, Copy)]
struct Ranges<'a> {
    outer: (f64, f64),
    inner: Option<(f64, f64)>,
    line: &'a LineBalls,
}

/// The work lists of [`regulus_meets`], reused from face to face.
#[derive(Default)]
struct RangeBuffers {
    /// Middles of the pieces the ball proofs left open.
    open: Vec<f64>,
    /// Pieces still to decide, with their depth.
    stack: Vec<(f64, f64, u32)>,
}

/// Whether the closed face `tri` meets a regulus over the closed interval
/// `iv` beyond its far edge, exactly.
///
/// Cheap proofs first, when the ranges are known: the outer range and its
/// pieces, each decided at once where every contact sign is constant on it
/// ([`RangePolys::over`]): "no" on every piece is the answer, "yes" on a
/// piece inside the interval is too; a piece left open is tried at its
/// middle (a ball proof, or the exact line, when the middle lies in the
/// interval). Otherwise the exact decision over the whole interval
/// ([`QuadricLines::meets_over`]).
fn regulus_meets(
    lines: &QuadricLines,
    tri: &[DVec3; 3],
    iv: &EeeInterval,
    ranges: Option<Ranges>,
    bufs: &mut RangeBuffers,
    pred: &Predicates,
) -> bool {
    if let Some(Ranges { outer: (lo, hi), inner, line }) = ranges {
        let polys = RangePolys::of(line, tri);
        if let Some(b) = polys.over(lo, hi) {
            return b;
        }
        let inside = |a: f64, b: f64| inner.is_some_and(|(ia, ib)| ia <= a && b <= ib);
        // Pieces halved where undecided, down to `RANGE_DEPTH` halvings.
        let RangeBuffers { open, stack } = bufs;
        open.clear();
        stack.clear();
        stack.push((lo, hi, 0));
        while let Some((a, b, depth)) = stack.pop() {
            match polys.over(a, b) {
                Some(false) => {}
                Some(true) if inside(a, b) => return true,
                _ => {
                    let m = 0.5 * (a + b);
                    if depth < RANGE_DEPTH && m > a && m < b {
                        stack.push((m, b, depth + 1));
                        stack.push((a, m, depth + 1));
                    } else {
                        open.push(m);
                    }
                }
            }
        }
        if open.is_empty() {
            return false;
        }
        for &m in open.iter() {
            let in_interval = inside(m, m) || lines.covers(iv.ends, m, m, pred);
            if in_interval && (polys.over(m, m) == Some(true) || lines.meets_at(m, iv.far, tri, pred)) {
                return true;
            }
        }
    }
    lines.meets_over(iv.ends, iv.far, tri, pred)
}

/// Floating-point volumes that contain every critical line of `sf` over the
/// valid interval `[ta, tb]` with farthest edge `far`: the part between the
/// light and the farthest edge (occluders) and the part beyond it
/// (receivers), each as outward planes inflated by the margin of the
/// volume builders. Inside a valid interval every line meets the farthest
/// edge inside, at a point moving monotonically between its hits at `ta`
/// and `tb` (linear-fractional in `t`); the light points lie on the light
/// edge between those at `ta` and `tb` (EEE), at the fan's apex, or in the
/// light polygon (EEEn). `None` when an end is not finite.
fn interval_volumes(sf: &Surface, (ta, tb): (f64, f64), far: usize, pred: &Predicates) -> Option<[Vec<Plane>; 2]> {
    let fan = match (sf.class, sf.fan_plane) {
        (EventClass::Eee, Some(FanPlane::Points(p))) => Some(p),
        _ => None,
    };
    let (wedge, slab) = (sf.wedge.as_ref(), sf.slab);
    SurfaceLines { quad: &sf.quad, light: sf.light, fan, wedge, slab }.volumes(ta, tb, far, pred, 0.0)
}

/// The volumes of a planar surface whose lines all pass through one point
/// `x` and through the points `p(t) = p0 + t·d` of a line off `x`: an EEE
/// regulus through one point ([`PointFan`]; `p(t)` on the light edge) or an
/// EEEn fan (`x` its apex, `p(t)` on its parameter edge). Over `[ta, tb]`
/// its lines fill, in a slab about their plane, the wedge at `x` spanned by
/// `p(ta)` and `p(tb)` and the opposite wedge. (An EEE regulus through one
/// point hits an edge through `x` at `x` itself for every `t`, so its
/// regulus volumes would be flat; an EEEn fan's light volumes ignore its
/// plane's pencil.)
///
/// `x` is computed in floating point from input lines meeting a plane (or
/// each other) at a sine of at least `1e-2` ([`line_meets_plane`]), so
/// within about `1e-14 × scale` of the exact point (`scale`: the largest
/// coordinate magnitude in the scene, every distance being within twice
/// it). Built only when `x`, `p0`, `p0 + d` and the plane's points lie at
/// least `1e-3 × scale` apart, `x` that far off the line of `p(t)`
/// ([`slab_through`]): the planes' rounding then moves no point of the
/// scene by more than `1e-10 × scale`, a tenth of the margin `1e-9 ×
/// scale`. The two wedges are the two opposite quadrants of the lines
/// `x p(ta)` and `x p(tb)` on whose sides `p(ta)` and `p(tb)` differ; which
/// of them is which is never decided (only their union culls), so no side
/// is taken from a point of a thin piece.
struct WedgeCull {
    x: DVec3,
    /// The slab about the plane; the second plane's normal is the plane's.
    slab: [Plane; 2],
    margin: f64,
}

impl WedgeCull {
    /// The wedges at `x` of the lines through `x` and the line of `[p0, p1]`,
    /// in the slab `slab`.
    fn new(x: DVec3, [p0, p1]: [DVec3; 2], slab: [Plane; 2], scale: f64) -> Option<WedgeCull> {
        slab_through([p0, p1, x], scale)?;
        Some(WedgeCull { x, slab, margin: 1e-9 * scale })
    }

    /// An EEE regulus through one point: `x` and the light edge.
    fn point_fan(fan: &FanLines, scale: f64) -> Option<WedgeCull> {
        let FanLines::EeePoint { inp, kind } = *fan else { return None };
        let [q0, q1] = inp.light_edge;
        let (c, x) = match kind {
            PointFan::InLightPlane { i, c } => (c, line_meets_plane(inp.edges[1 - i], [q0, q1, c])?),
            PointFan::Crossing { .. } => {
                let [[a1, b1], [a2, b2]] = inp.edges;
                let (u, v) = (b1 - a1, b2 - a2);
                let n = u.cross(v);
                if n.length() < 1e-2 * u.length() * v.length() {
                    return None;
                }
                // The point of a1 b1 nearest the line a2 b2: their crossing.
                let m = v.cross(n);
                let x = a1 + u * (m.dot(a2 - a1) / m.dot(u));
                (x, x)
            }
        };
        WedgeCull::new(x, [q0, q1], slab_through([q0, q1, c], scale)?, scale)
    }

    /// An EEEn fan: its apex (where `edges[2]` crosses the plane of the
    /// coplanar pair, or the crossing a [`FanPlane::Through`] holds, found
    /// again from the input and checked against the geometry's apex) and
    /// its parameter edge `edges[0]`, in its plane's `slab` ([`fan_slab`]);
    /// `None` for a regulus or without a slab.
    fn eeen_fan(ev: &EeenEvent, inp: &EeenInput, slab: Option<[Plane; 2]>, scale: f64) -> Option<WedgeCull> {
        let (fan, slab) = ev.surface.fan.zip(slab)?;
        let x = match fan.plane {
            FanPlane::Points(p) => line_meets_plane(inp.edges[2], p)?,
            FanPlane::Through { line, cut, .. } => line_meets_plane(line, cut)?,
        };
        if x.distance(fan.apex) > 1e-6 * scale {
            return None;
        }
        WedgeCull::new(x, inp.edges[0], slab, scale)
    }

    /// The wedge at `x` between the rays through `p[0]` and `p[1]` and its
    /// opposite, in either order.
    fn volumes(&self, p: [DVec3; 2]) -> Option<[Vec<Plane>; 2]> {
        let WedgeCull { x, slab, margin } = *self;
        let n = slab[1].n;
        // Normals of the two lines in the plane, `p[1]` on the side of the
        // first that `p[0]` is on of the second's negation: one quadrant
        // pair of the four is the lines' double wedge.
        let m = [-n.cross(p[0] - x), n.cross(p[1] - x)].map(|m| m.try_normalize());
        let [Some(ma), Some(mb)] = m else { return None };
        let side = |m: DVec3| Plane { n: m, d: m.dot(x) }.inflated(margin);
        let towards = vec![slab[0], slab[1], side(ma), side(mb)];
        let opposite = vec![slab[0], slab[1], side(-ma), side(-mb)];
        Some([towards, opposite])
    }
}

/// Where the line of `seg` crosses the plane of `plane`'s three points, in
/// floating point; only for a line meeting the plane at a sine of at least
/// `1e-2` (then within about `1e-14` of the scene's scale of the exact
/// point), else `None`.
fn line_meets_plane([a, b]: [DVec3; 2], plane: [DVec3; 3]) -> Option<DVec3> {
    let pl = Plane::spanning(plane[0], plane[1], plane[2])?;
    let d = b - a;
    let nd = pl.n.dot(d);
    if nd.abs() < 1e-2 * d.length() {
        return None;
    }
    Some(a + d * ((pl.d - pl.n.dot(a)) / nd)).filter(|x| x.is_finite())
}

/// The slab within `1e-9 × scale` of the plane of `[a, b, c]` (`scale`: the
/// largest coordinate magnitude in the scene, every distance being within
/// twice it), as two outward planes (the second with the normal of
/// [`Plane::spanning`]); built only from points at least `1e-3 × scale`
/// apart, `c` as far off the line `a b`: the normal's rounding then tilts the
/// plane by well under `1e-10`, moving no point of the scene by more than a
/// tenth of the margin. `None` otherwise.
fn slab_through([a, b, c]: [DVec3; 3], scale: f64) -> Option<[Plane; 2]> {
    let far = 1e-3 * scale;
    let (u, v) = (b - a, c - a);
    if !(a.is_finite() && b.is_finite() && c.is_finite())
        || u.length() < far
        || v.length() < far
        || u.normalize().cross(v).length() < far
    {
        return None;
    }
    let pl = Plane::spanning(a, b, c)?;
    let margin = 1e-9 * scale;
    Some([Plane { n: -pl.n, d: -pl.d }.inflated(margin), pl.inflated(margin)])
}

/// The slab about a fan's plane ([`slab_through`] its points, or for a fan
/// through a crossing its edge and the crossing): every line of the fan lies
/// in it. `None` when it cannot be built well.
fn fan_slab(plane: &FanPlane, scale: f64) -> Option<[Plane; 2]> {
    match *plane {
        FanPlane::Points(p) => slab_through(p, scale),
        FanPlane::Through { edge: [e0, e1], line, cut } => slab_through([e0, e1, line_meets_plane(line, cut)?], scale),
    }
}

/// What [`interval_volumes`] needs of a surface: its quadric, EEEn's light
/// polygon, an EEE fan's plane (three input points).
struct SurfaceLines<'a> {
    quad: &'a Quadric,
    light: Option<&'a [DVec3]>,
    fan: Option<[DVec3; 3]>,
    wedge: Option<&'a WedgeCull>,
    /// EEEn: the slab about a fan's plane, bounding both volumes.
    slab: Option<[Plane; 2]>,
}

/// An EEE fan's volumes over an interval: its lines run from the apex `y`
/// (on the light edge) through the far edge's points between `f[0]` and
/// `f[1]`, in the plane of the input points `plane`. Occluders lie in the
/// triangle `y f0 f1`, receivers in the sector beyond `f0 f1`; both in a
/// slab about the plane. Each plane is built in floating point from points
/// well apart (else `None`: no cull), so its tilt from rounding (below
/// 1e-12 of the scene's scale) stays far inside the margin of 1e-9 × scale.
fn fan_volumes(y: DVec3, f: [DVec3; 2], plane: [DVec3; 3]) -> Option<[Vec<Plane>; 2]> {
    let scale = f.iter().chain(&plane).chain([&y]).fold(1.0f64, |m, x| m.max(x.abs().max_element()));
    let margin = 1e-9 * scale;
    let [f0, f1] = f;
    if f0.distance(y) < 1e-3 * scale || f1.distance(y) < 1e-3 * scale || f0.distance(f1) < 1e-6 * scale {
        return None;
    }
    let pl = Plane::spanning(plane[0], plane[1], plane[2])?;
    let n = pl.n;
    // (The three points must span the plane: not nearly collinear.)
    if (f0 - y).normalize().cross((f1 - y).normalize()).length() < 1e-6 {
        return None;
    }
    let slab = [pl.inflated(margin), Plane { n: -n, d: -pl.d }.inflated(margin)];
    // The plane through `a`, `b` and the normal, with `inside` on its inner side.
    let side = |a: DVec3, b: DVec3, inside: DVec3| -> Option<Plane> {
        let m = (b - a).cross(n).try_normalize()?;
        let p = Plane { n: m, d: m.dot(a) };
        let p = if p.distance(inside) > 0.0 { Plane { n: -m, d: -p.d } } else { p };
        Some(p.inflated(margin))
    };
    let (s0, s1, across) = (side(y, f0, f1)?, side(y, f1, f0)?, side(f0, f1, y)?);
    let near = vec![slab[0], slab[1], s0, s1, across];
    // Beyond `f0 f1`: `y` on the outer side of that line.
    let beyond = vec![slab[0], slab[1], s0, s1, Plane { n: -across.n, d: -across.d + 2.0 * margin }];
    Some([near, beyond])
}

impl SurfaceLines<'_> {
    /// [`interval_volumes`], the light hits' hull (EEEn) or a fan's far
    /// sub-segment drawn towards its centre by the fraction `shrink` (0: the
    /// real volumes; positive only in the test that shows a smaller volume
    /// loses lines).
    fn volumes(&self, ta: f64, tb: f64, far: usize, pred: &Predicates, shrink: f64) -> Option<[Vec<Plane>; 2]> {
        let SurfaceLines { quad: q, light, fan, wedge, slab } = *self;
        let f = [q.edge_point(far, ta), q.edge_point(far, tb)];
        if !f.iter().all(|p| p.is_finite()) {
            return None;
        }
        match light {
            Some(_) if let Some(w) = wedge => {
                // (An EEEn fan: its lines through the apex and the parameter edge.)
                let p = [q.edge_point(2, ta), q.edge_point(2, tb)];
                let m = (p[0] + p[1]) / 2.0;
                w.volumes(p.map(|x| x + (m - x) * shrink))
            }
            Some(light) => {
                let mut beyond = Vec::new();
                beyond_planes(light, f, pred, &mut beyond);
                let mut near = eeen_selection_volume(light, f, pred).planes;
                // (Each volume within the light's and within the one of the
                // interval's light hits: planes of both bound it.)
                if let Some(mut hits) = light_hits(q, light, ta, tb, far, f) {
                    let c = (hits[0] + hits[1] + hits[2] + hits[3]) / 4.0;
                    for h in &mut hits {
                        *h += (c - *h) * shrink;
                    }
                    near.extend(hull_planes(&[hits[0], hits[1], hits[2], hits[3], f[0], f[1]], pred));
                    beyond_planes(&hits, f, pred, &mut beyond);
                }
                for planes in [&mut near, &mut beyond] {
                    planes.extend(slab.into_iter().flatten());
                }
                Some([near, beyond])
            }
            None => {
                let l = [q.light_point(ta), q.light_point(tb)];
                if !l.iter().all(|p| p.is_finite()) {
                    return None;
                }
                if let Some(w) = wedge {
                    let m = (l[0] + l[1]) / 2.0;
                    return w.volumes(l.map(|x| x + (m - x) * shrink));
                }
                if let Some(plane) = fan {
                    // (A fan's lines start at its apex: no light sub-segment.)
                    let m = (f[0] + f[1]) / 2.0;
                    return fan_volumes(l[0], f.map(|x| x + (m - x) * shrink), plane);
                }
                let mut beyond = Vec::new();
                shaft_planes(l, f, pred, &mut beyond);
                Some([tetrahedron_planes([l[0], l[1], f[0], f[1]], pred), beyond])
            }
        }
    }
}

/// EEEn: four points of the light plane whose hull holds where the lines of
/// `[ta, tb]` (far edge `far`, far sub-segment `f`) start. A line of the
/// interval passes through `f` and through the sub-segment `o` of another
/// edge (each edge's hit is monotone in `t`), so it meets the light plane
/// where the line from a point of `f` through a point of `o` does; while
/// every such line reaches the plane on the light's side of `o` (the signed
/// height falls from `f` to `o`: bilinear in the two points, so its sign at
/// the four pairs of endpoints holds throughout), those hits fill the hull
/// of the four endpoint pairs' hits (a central projection keeps segments).
/// Of the two other edges the one giving the smaller hull; `None` when
/// neither qualifies (then only the hull of the light bounds them).
fn light_hits(q: &Quadric, light: &[DVec3], ta: f64, tb: f64, far: usize, f: [DVec3; 2]) -> Option<[DVec3; 4]> {
    let lp = Plane::spanning(light[0], light[1], light[2])?;
    (0..3)
        .filter(|&k| k != far)
        .filter_map(|k| {
            let o = [q.edge_point(k, ta), q.edge_point(k, tb)];
            let scale = f.iter().chain(&o).fold(1.0f64, |m, x| m.max(x.abs().max_element()));
            let mut hits = [DVec3::ZERO; 4];
            for (i, (a, b)) in [(f[0], o[0]), (f[0], o[1]), (f[1], o[0]), (f[1], o[1])].into_iter().enumerate() {
                let (ha, hb) = (lp.distance(a), lp.distance(b));
                // Towards the plane from `a` through `b`, strictly, from
                // points well apart and reaching it within a thousand times
                // their distance: the projection's rounding (about 1e-16 ×
                // scale × reach / distance) then stays well inside the hull's
                // margin of 1e-9 × scale. (A fan's apex is the far "edge" and
                // lies on the fan's other edge: no projection from there.)
                let reach = ha / (ha - hb);
                if !(ha.abs() > hb.abs() && ha * hb > 0.0 && a.distance(b) > 1e-3 * scale && reach < 1e3) {
                    return None;
                }
                let p = a + (b - a) * reach;
                if !p.is_finite() {
                    return None;
                }
                hits[i] = p;
            }
            Some(hits)
        })
        .min_by(|a, b| {
            let spread =
                |h: &[DVec3; 4]| (0..4).flat_map(|i| (0..4).map(move |j| h[i].distance(h[j]))).fold(0.0, f64::max);
            spread(a).total_cmp(&spread(b))
        })
}

/// Lexicographic order of positions (x, then y, then z).
fn lex(a: &DVec3, b: &DVec3) -> std::cmp::Ordering {
    a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)).then(a.z.total_cmp(&b.z))
}

/// A triangle's vertices in position order: the floating-point quadric
/// geometry of a face (its plane, hits, breakpoints, arc) then depends on
/// where its vertices are, not on their order in the file nor on the face's
/// number.
fn canonical(mut tri: [DVec3; 3]) -> [DVec3; 3] {
    tri.sort_by(lex);
    tri
}

/// The largest coordinate magnitude of any face of `scene` (at least 1):
/// every distance in the scene is at most twice it.
fn scene_scale(scene: &Scene) -> f64 {
    (0..scene.triangles.len() as u32).flat_map(|f| scene.triangle(f)).fold(1.0f64, |m, x| m.max(x.abs().max_element()))
}

/// Per-face data shared by every surface of a run.
struct FaceTable<'a> {
    /// Whether the face faces away from every light point.
    away: &'a [bool],
    /// The face's place in position order: by [`canonical`] triangle
    /// (lexicographically), then by number (duplicate triangles).
    rank: Vec<u32>,
    /// The inverse of `rank`: the face at each place.
    order: Vec<u32>,
    /// The face's [`canonical`] triangle.
    tri: Vec<[DVec3; 3]>,
    /// Its plane, prepared for orientation tests.
    plane: Vec<PreparedPlane>,
    /// The largest coordinate magnitude of any face: every distance in the
    /// scene is at most twice it.
    scale: f64,
}

impl<'a> FaceTable<'a> {
    fn new(scene: &Scene, away: &'a [bool]) -> Self {
        let tris: Vec<[DVec3; 3]> = (0..scene.triangles.len() as u32).map(|f| canonical(scene.triangle(f))).collect();
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        order.sort_by(|&a, &b| {
            let (ta, tb) = (&tris[a as usize], &tris[b as usize]);
            ta.iter().zip(tb).map(|(x, y)| lex(x, y)).find(|o| o.is_ne()).unwrap_or(a.cmp(&b))
        });
        let mut rank = vec![0; tris.len()];
        for (r, &f) in order.iter().enumerate() {
            rank[f as usize] = r as u32;
        }
        let plane = tris.iter().map(|t| PreparedPlane::new(t[0], t[1], t[2])).collect();
        FaceTable { away, rank, order, tri: tris, plane, scale: scene_scale(scene) }
    }
}

/// A candidate face of one surface.
struct Cand {
    face: u32,
    /// Its vertices in position order ([`canonical`]), global.
    tri: [DVec3; 3],
    /// For a fan: the face's edge in the fan's plane, if it touches it so.
    seg: Option<[DVec3; 2]>,
    /// The volume filter, as far as it was needed.
    filter: VolumeFilter,
    /// Whether the surface meets it is known: found in an earlier interval,
    /// or decided by the plane region of a regulus through one point.
    met: bool,
}

/// What every event of a quadric class is propagated against: the scene and
/// its structure, the predicates, the faces' prepared data, the options.
struct QuadricRun<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accelerator,
    pred: &'a Predicates,
    faces: &'a FaceTable<'a>,
    cfg: &'a Config,
    culling: Culling,
}

/// One worker's query buffers, reused from event to event.
#[derive(Default)]
struct QuadricBuffers {
    scratch: Scratch,
    cands: Vec<u32>,
}

/// Candidates, exact skips, hit intervals and visibility of one quadric
/// surface, in named stages: [`SurfaceRun::candidates`] (the structure's
/// faces, culled by the intervals' volumes, in position order),
/// [`SurfaceRun::screen`] (faces adjacent to an edge or lying in a fan's
/// plane; a fan's faces met), then per valid interval
/// [`SurfaceRun::interval_hits`] (the faces met, the faces hit with their
/// breakpoints), [`SurfaceRun::visible_runs`] (the face first hit between
/// breakpoints) and [`SurfaceRun::curves`].
fn propagate_surface(ctx: &QuadricRun, sf: &Surface, buf: &mut QuadricBuffers) -> EeeOut {
    let mut run = SurfaceRun::new(ctx, sf);
    run.candidates(buf);
    let mut faces = run.screen(&buf.cands);
    run.out.tested += faces.len() as u64;
    run.eager_filter(&mut faces);
    // The critical lines in balls, per far index, for the faces' range proofs.
    let line_balls: [std::cell::OnceCell<LineBalls>; 3] = Default::default();
    let mut work = IntervalBuffers::default();
    for (k, iv) in sf.intervals.iter().enumerate() {
        // Narrower than the refinement can resolve: the faces it meets, but
        // no curves (counted).
        let resolved = iv.t[1] - iv.t[0] >= run.res;
        if !resolved {
            run.out.narrow += 1;
        }
        let ranges = run.ranges(iv, &line_balls);
        let kept = run.interval_hits(k, iv, &mut faces, ranges, resolved, &mut work);
        if !resolved || kept.is_empty() {
            continue;
        }
        let runs = run.visible_runs(iv, &faces, &kept, &mut work);
        run.curves(iv, &runs);
    }
    run.finish()
}

/// How a face touches a fan's plane. A fan's lines lie in its plane: a face
/// in the plane contains the lines it meets, a face touching it at one vertex
/// meets one line — neither occludes nor receives; a face touching it along
/// an edge meets the lines on that edge only (decided exactly; `tri` is in
/// position order, so is the edge).
enum FanContact {
    Crosses,
    Edge([DVec3; 2]),
    /// Lying in the plane.
    InPlane,
    /// Touching the plane at one vertex only.
    AtVertex,
    /// Wholly on one side of the plane, touching it nowhere: it meets no
    /// line of the fan (culled exactly, like a face outside a volume).
    Off,
}

/// One worker's buffers for the intervals of a surface, reused from interval
/// to interval.
#[derive(Default)]
struct IntervalBuffers {
    range: RangeBuffers,
    hits: Vec<Hit>,
    /// One face's breakpoints.
    own: Vec<f64>,
    /// The breakpoints of every face kept over the interval.
    global: Vec<f64>,
    /// A piece's receiver-crossing breakpoints.
    sub: Vec<f64>,
    receivers: Vec<usize>,
}

/// The exact side of a fan's plane.
enum FanSide {
    /// Spanned by three input points.
    Prepared(PreparedPlane),
    /// Through a point that is not an input point.
    Exact(FanPlane),
}

impl FanSide {
    fn side(&self, x: DVec3, pred: &Predicates) -> Sign {
        match self {
            FanSide::Prepared(p) => pred.orient3d_prepared(p, x),
            FanSide::Exact(p) => p.sign(x, pred),
        }
    }
}

/// The state of one surface's propagation ([`propagate_surface`]).
struct SurfaceRun<'r, 'a> {
    ctx: &'r QuadricRun<'a>,
    sf: &'r Surface<'a>,
    /// Parameter ranges narrower than this are not resolved: every root is
    /// placed within `tol / 2`, so only wider ranges have a reliable middle.
    res: f64,
    /// Per interval, its own occluder and receiver volumes. (Not for
    /// intervals narrower than `CULL_MIN_WIDTH`: the volume of lines that
    /// nearly coincide is a sliver whose planes rounding tilts by more than
    /// their margin, so it could cull faces the exact lines meet.)
    culls: Vec<Option<[Vec<Plane>; 2]>>,
    /// A fan's plane, prepared when spanned by input points.
    fan_plane: Option<FanSide>,
    /// The plane of [`Surface::point_fan`].
    point_plane: Option<FanSide>,
    /// A fan's regions over its intervals ([`Exact::Fan`]).
    fan_regions: Option<FanRegions<'a>>,
    /// The plane regions of [`Surface::point_fan`] over its intervals.
    point_regions: Option<FanRegions<'a>>,
    /// The faces the surface meets (unsorted, may repeat).
    intersected: Vec<u32>,
    out: EeeOut,
}

impl<'r, 'a> SurfaceRun<'r, 'a> {
    fn new(ctx: &'r QuadricRun<'a>, sf: &'r Surface<'a>) -> Self {
        let culls = sf
            .intervals
            .iter()
            .map(|iv| {
                (ctx.culling == Culling::Tight && iv.t[1] - iv.t[0] >= CULL_MIN_WIDTH)
                    .then(|| interval_volumes(sf, (iv.t[0], iv.t[1]), iv.far, ctx.pred))
                    .flatten()
            })
            .collect();
        SurfaceRun {
            ctx,
            sf,
            res: 2.0 * ctx.cfg.eee_tolerance,
            culls,
            fan_plane: sf.fan_plane.map(|p| match p {
                FanPlane::Points([a, b, c]) => FanSide::Prepared(PreparedPlane::new(a, b, c)),
                p => FanSide::Exact(p),
            }),
            point_plane: sf.point_fan.as_ref().map(|f| FanSide::Exact(f.fan_plane())),
            fan_regions: match &sf.exact {
                Exact::Fan(fan) => {
                    Some(FanRegions::new(*fan, sf.intervals.iter().map(|iv| (iv.ends, iv.far)), ctx.pred))
                }
                Exact::Lines(_) => None,
            },
            point_regions: sf
                .point_fan
                .map(|fan| FanRegions::new(fan, sf.intervals.iter().map(|iv| (iv.ends, iv.far)), ctx.pred)),
            intersected: Vec::new(),
            out: EeeOut::default(),
        }
    }

    /// Whether interval `k`'s own volumes leave `tri` wholly outside both.
    fn culled_at(&self, k: usize, tri: &[DVec3; 3]) -> bool {
        self.culls[k]
            .as_ref()
            .is_some_and(|[near, beyond]| triangle_outside_planes(tri, near) && triangle_outside_planes(tri, beyond))
    }

    /// The floating-point filter every structure gets, as a receiver: no
    /// plane of the shaft has the face wholly outside.
    fn may_receive(&self, c: &Cand) -> bool {
        *c.filter.recv.get_or_init(|| !triangle_outside_planes(&c.tri, &self.sf.shaft.planes))
    }

    /// The same as an occluder of the lines with far edge `k`: no plane of
    /// that edge's occluder volume has it wholly outside.
    fn may_occlude(&self, c: &Cand, k: usize) -> bool {
        *c.filter.occ[k].get_or_init(|| {
            self.sf
                .occluders
                .get(k)
                .copied()
                .flatten()
                .is_some_and(|(v, _)| !triangle_outside_planes(&c.tri, &v.planes))
        })
    }

    /// The candidates into `buf.cands`: the structure's answer for the shaft
    /// and the occluder volumes, each face once, only faces inside the
    /// occluder or the receiver volume of some interval (the floating-point
    /// filter every structure gets, before any per-face preparation; every
    /// interval, however narrow: the faces a surface meets do not depend on
    /// how finely its visibility is resolved), in position order.
    fn candidates(&mut self, buf: &mut QuadricBuffers) {
        let QuadricRun { scene, accel, faces: table, .. } = *self.ctx;
        let QuadricBuffers { scratch, cands } = buf;
        cands.clear();
        let mut qs = QueryStats::default();
        // (The scene box would cull no face: every face lies in it.)
        accel.query_volume(&self.sf.shaft, scratch, cands, &mut qs);
        for (_, faces) in self.sf.occluders.iter().flatten() {
            cands.extend(faces.iter());
        }
        scratch.begin(scene.triangles.len());
        let n = self.sf.intervals.len();
        cands.retain(|&f| scratch.first_visit(f) && (0..n).any(|k| !self.culled_at(k, &table.tri[f as usize])));
        // In position order, then by number (duplicate triangles): the faces kept
        // per interval, hence receivers, inherit it, so the crossings of receiver
        // pairs and the choice between receivers at equal depth (coplanar
        // overlapping faces) do not depend on face numbering. (Sorted as numbers,
        // before the candidates' triangles are copied in.)
        // (As places: a plain integer sort, then back to faces — `rank` is a
        // permutation.)
        for f in cands.iter_mut() {
            *f = table.rank[*f as usize];
        }
        cands.sort_unstable();
        for r in cands.iter_mut() {
            *r = table.order[*r as usize];
        }
    }

    /// How `tri` touches the fan's plane (a regulus: it crosses).
    fn fan_contact(&self, tri: &[DVec3; 3]) -> FanContact {
        let Some(fp) = &self.fan_plane else { return FanContact::Crosses };
        let sides = tri.map(|x| fp.side(x, self.ctx.pred));
        let on: Vec<usize> = (0..3).filter(|&k| sides[k].is_zero()).collect();
        match on.len() {
            3 => FanContact::InPlane,
            2 => FanContact::Edge([tri[on[0]], tri[on[1]]]),
            1 => {
                let off: Vec<Sign> = (0..3).filter(|&k| k != on[0]).map(|k| sides[k]).collect();
                if off[0] == off[1] { FanContact::AtVertex } else { FanContact::Crosses }
            }
            _ if sides[0] == sides[1] && sides[1] == sides[2] => FanContact::Off,
            _ => FanContact::Crosses,
        }
    }

    /// The exact skips: faces adjacent to a scene edge of the event, or
    /// whose plane holds a whole one (T-junctions: the edge runs along the
    /// face without sharing its vertices), meet every critical line at that
    /// edge or hold it in their plane (then decided here, by the exact
    /// contact alone); faces lying in a fan's plane or touching it at a vertex
    /// neither occlude nor receive. A fan's faces met are decided here, for
    /// every face (those in its plane included). The rest are the faces
    /// tested.
    fn screen(&mut self, cands: &[u32]) -> Vec<Cand> {
        let QuadricRun { scene, pred, faces: table, .. } = *self.ctx;
        let sf = self.sf;
        // The faces on each edge of the event, with the edge's place.
        let mut adjacent: Vec<(u32, usize)> = sf
            .edges
            .iter()
            .enumerate()
            .flat_map(|(i, &e)| scene.adjacency.edges[e as usize].faces.iter().map(move |&f| (f, i)))
            .collect();
        adjacent.sort_unstable();
        let holds = |pl: &PreparedPlane, i: usize| {
            let [a, b] = sf.edge_ends[i];
            pred.orient3d_prepared(pl, a).is_zero() && pred.orient3d_prepared(pl, b).is_zero()
        };
        let mut faces: Vec<Cand> = Vec::with_capacity(cands.len());
        for &f in cands {
            let tri = table.tri[f as usize];
            let contact = self.fan_contact(&tri);
            if matches!(contact, FanContact::Off) {
                continue;
            }
            // (Not a face lying in a fan's plane: it meets the fan where it
            // overlaps the fan's region, which its edges' adjacency does not
            // decide.)
            let in_plane = matches!(contact, FanContact::InPlane);
            // A face lying in the plane of a regulus through one point meets
            // it where it overlaps the plane region of its lines (the line
            // by line test cannot see that region), decided here.
            let in_point_plane =
                self.point_plane.as_ref().is_some_and(|fp| tri.iter().all(|&x| fp.side(x, pred).is_zero()));
            if in_point_plane && self.point_regions.as_ref().is_some_and(|r| r.meets_any(&tri, pred)) {
                self.intersected.push(f);
            }
            // Faces on an edge of the event, or whose plane holds a whole one
            // (T-junctions: the edge runs along the face without sharing its
            // vertices): every critical line meets that plane at the edge, or
            // lies in it. Skipped when exactly none lies in it; otherwise the
            // one that may is decided by the exact contact (it neither
            // occludes nor receives: measure zero).
            if !in_plane {
                let first = adjacent.partition_point(|&(g, _)| g < f);
                let on: Vec<usize> = adjacent[first..].iter().take_while(|&&(g, _)| g == f).map(|&(_, i)| i).collect();
                let pl = &table.plane[f as usize];
                let held: Vec<usize> = (0..sf.edge_ends.len()).filter(|&i| !on.contains(&i) && holds(pl, i)).collect();
                if !on.is_empty() || !held.is_empty() {
                    let may = on.iter().chain(&held).any(|&i| {
                        sf.intervals.iter().any(|iv| match &sf.exact {
                            Exact::Lines(lines) => lines.may_hold_a_line(i, &tri, iv.ends, pred),
                            Exact::Fan(fan) => fan.may_hold_a_line(i, &tri, iv.ends, pred),
                        })
                    });
                    if !may || in_point_plane {
                        self.out.adjacent += 1;
                        continue;
                    }
                    self.out.tested += 1;
                    let met = match (&sf.exact, &self.fan_regions) {
                        (_, Some(regions)) => regions.meets_any(&tri, pred),
                        (Exact::Lines(lines), None) => {
                            sf.intervals.iter().any(|iv| lines.meets_over(iv.ends, iv.far, &tri, pred))
                        }
                        (Exact::Fan(fan), None) => sf.intervals.iter().any(|iv| fan.meets(iv.ends, iv.far, &tri, pred)),
                    };
                    if met {
                        self.intersected.push(f);
                    }
                    continue;
                }
            }
            if self.fan_regions.as_ref().is_some_and(|r| r.meets_any(&tri, pred)) {
                self.intersected.push(f);
            }
            let seg = match contact {
                FanContact::InPlane | FanContact::AtVertex => {
                    self.out.in_fan_plane += 1;
                    continue;
                }
                FanContact::Edge(e) => Some(e),
                FanContact::Crosses => None,
                FanContact::Off => unreachable!("faces off the fan's plane are culled first"),
            };
            faces.push(Cand { face: f, tri, seg, filter: VolumeFilter::default(), met: in_point_plane });
        }
        faces
    }

    /// The same floating-point filter for every structure: a face counts as
    /// a receiver only where no plane of the shaft has it wholly outside, and
    /// as an occluder only where no plane of the farthest edge's occluder
    /// volume does, whatever else a structure returns (so that the
    /// floating-point quadric geometry sees the same faces everywhere). A
    /// function of the face and the volume alone, and conservative: every
    /// face the lines meet passes. (Plane by plane rather than the triangle
    /// clipped to the volume: the hits decide the rest, and the clips cost 4 %
    /// of all five classes.)
    ///
    /// Evaluated lazily (only for faces the quadric hits) when the structure
    /// culled well; here, eagerly, when it returned many faces (brute force,
    /// BSP fragments), where it spares most breakpoint searches. The same
    /// answers either way: a face outside every volume contributes nothing.
    fn eager_filter(&self, faces: &mut Vec<Cand>) {
        if faces.len() > EAGER_FILTER {
            for c in faces.iter_mut() {
                c.filter.known = true;
            }
            faces.retain(|c| self.may_receive(c) || (0..3).any(|k| self.may_occlude(c, k)));
        }
    }

    /// A range holding the exact interval (its ends are roots located in
    /// floating point), for the cheap proofs of the faces' contact.
    fn ranges<'b>(&self, iv: &EeeInterval, line_balls: &'b [std::cell::OnceCell<LineBalls>; 3]) -> Option<Ranges<'b>> {
        let Exact::Lines(lines) = &self.sf.exact else { return None };
        let pred = self.ctx.pred;
        let [ta, tb] = iv.t;
        let pad = 1e-12 * (1.0 + ta.abs().max(tb.abs()));
        let (lo, hi) = (ta - pad, tb + pad);
        let line = line_balls[iv.far].get_or_init(|| lines.line_balls(iv.far));
        let inner = (ta + pad, tb - pad);
        let inner = (inner.0 < inner.1 && lines.covers(iv.ends, inner.0, inner.1, pred)).then_some(inner);
        lines.within(iv.ends, lo, hi, pred).then_some(Ranges { outer: (lo, hi), inner, line })
    }

    /// Interval `k`: records the faces the surface meets over it (pure
    /// geometry, decided before any floating-point screen of the curves: the
    /// regulus's exact lines; a fan's were decided in [`SurfaceRun::screen`]),
    /// and when `resolved`, returns the faces its lines hit somewhere, their
    /// breakpoints gathered in `work.global`. Faces outside both volumes of
    /// the interval's lines are not hit at all.
    fn interval_hits(
        &mut self,
        k: usize,
        iv: &EeeInterval,
        faces: &mut [Cand],
        ranges: Option<Ranges>,
        resolved: bool,
        work: &mut IntervalBuffers,
    ) -> Vec<Kept> {
        let pred = self.ctx.pred;
        let (quad, tol, res) = (&self.sf.quad, self.ctx.cfg.eee_tolerance, self.res);
        let EeeInterval { t: [ta, tb], far, .. } = *iv;
        // (One interval: the candidates' filter was its cull.)
        let single = self.sf.intervals.len() == 1;
        let mut kept: Vec<Kept> = Vec::new();
        work.global.clear();
        work.global.extend([ta, tb]);
        for (ci, c) in faces.iter_mut().enumerate() {
            if c.filter.known && !self.may_receive(c) && !self.may_occlude(c, far) {
                continue;
            }
            if !single && self.culled_at(k, &c.tri) {
                continue;
            }
            if let Exact::Lines(lines) = &self.sf.exact
                && !c.met
                && self.may_receive(c)
                && regulus_meets(lines, &c.tri, iv, ranges, &mut work.range, pred)
            {
                c.met = true;
                self.intersected.push(c.face);
            }
            if !resolved {
                continue;
            }
            let tri = quad.local_triangle(&c.tri);
            if c.seg.is_none() && quad.misses_face(&tri, (ta, tb)) {
                continue;
            }
            let pl = FacePlane::of(&tri);
            let edges = TriangleEdges::of(&tri);
            let own = &mut work.own;
            own.clear();
            self.out.steps += quad.face_breakpoints(&edges, &pl, far, (ta, tb), tol, own);
            own.extend([ta, tb]);
            own.sort_by(f64::total_cmp);
            own.dedup();
            work.hits.clear();
            for w in own.windows(2) {
                if w[1] - w[0] >= res {
                    work.hits.push(hit_of(quad, 0.5 * (w[0] + w[1]), far, &edges, &pl, &c.seg));
                }
            }
            if work.hits.iter().all(|h| *h == Hit::Miss) {
                continue;
            }
            c.filter.known = true;
            let c = &*c;
            let hit = work
                .hits
                .iter()
                .any(|h| filtered(*h, || self.may_receive(c), || self.may_occlude(c, far)) != Hit::Miss);
            if hit {
                work.global.extend_from_slice(own);
                kept.push(Kept { cand: ci, plane: pl, edges });
            }
        }
        kept
    }

    /// The hit of the kept face `k` at `t`, through the volume filter.
    fn kept_hit(&self, faces: &[Cand], k: &Kept, t: f64, far: usize) -> Hit {
        let c = &faces[k.cand];
        filtered(
            hit_of(&self.sf.quad, t, far, &k.edges, &k.plane, &c.seg),
            || self.may_receive(c),
            || self.may_occlude(c, far),
        )
    }

    /// Runs `(t0, t1, visible face)` over the interval: between consecutive
    /// breakpoints, nothing where an occluder hits the line's middle, else
    /// the nearest receiver, splitting where two receivers' planes cross on
    /// the line. (At equal depth the first receiver wins: the first in
    /// position order, see [`SurfaceRun::candidates`].)
    fn visible_runs(
        &mut self,
        iv: &EeeInterval,
        faces: &[Cand],
        kept: &[Kept],
        work: &mut IntervalBuffers,
    ) -> Vec<(f64, f64, Option<u32>)> {
        let (quad, tol, res, far) = (&self.sf.quad, self.ctx.cfg.eee_tolerance, self.res, iv.far);
        let global = &mut work.global;
        global.sort_by(f64::total_cmp);
        global.dedup();
        let mut runs: Vec<(f64, f64, Option<u32>)> = Vec::new();
        let (receivers, sub) = (&mut work.receivers, &mut work.sub);
        for w in global.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b - a < res {
                continue;
            }
            let tm = 0.5 * (a + b);
            receivers.clear();
            let mut blocked = false;
            for (k, c) in kept.iter().enumerate() {
                match self.kept_hit(faces, c, tm, far) {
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
                runs.push((a, b, Some(faces[kept[receivers[0]].cand].face)));
                continue;
            }
            sub.clear();
            sub.extend([a, b]);
            for (i, &x) in receivers.iter().enumerate() {
                for &y in &receivers[i + 1..] {
                    self.out.steps += quad.crossing_breakpoints(&kept[x].plane, &kept[y].plane, (a, b), tol, sub);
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
                for &k in receivers.iter() {
                    if let Hit::Beyond(d) = self.kept_hit(faces, &kept[k], tm, far)
                        && best.is_none_or(|(bd, _)| d < bd)
                    {
                        best = Some((d, faces[kept[k].cand].face));
                    }
                }
                runs.push((s[0], s[1], best.map(|b| b.1)));
            }
        }
        runs
    }

    /// The runs merged into curves: runs of one face join across unresolved
    /// gaps; between different faces the boundary is the middle of the gap.
    fn curves(&mut self, iv: &EeeInterval, runs: &[(f64, f64, Option<u32>)]) {
        let (sf, cfg, table) = (self.sf, self.ctx.cfg, self.ctx.faces);
        let (quad, tol) = (&sf.quad, cfg.eee_tolerance);
        let EeeInterval { t: [ta, tb], far, .. } = *iv;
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
            if cfg.receivers != Receivers::All && table.away[face as usize] {
                self.out.faces_away += 1;
                continue;
            }
            let (_, pl) = quad.local(&table.tri[face as usize]);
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
            self.out.curves.push(Curve {
                class: sf.class,
                event: sf.event_index,
                generators: sf.generators,
                face,
                light: 0,
                u: [t0, t1],
                points: [end(t0, tol), end(t1, -tol)],
                arc: Some(arc),
            });
        }
    }

    /// The outcome, with the faces met counted once.
    fn finish(mut self) -> EeeOut {
        self.intersected.sort_unstable();
        self.intersected.dedup();
        self.out.intersected = self.intersected.len() as u64;
        if self.ctx.cfg.record_faces {
            self.out.faces = self.intersected;
        }
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use penumbra_accel::BruteForce;
    use penumbra_events::eee_input;
    use penumbra_geom::Mode;

    /// A face list gives back its faces, ascending, whatever their order and
    /// gaps (one-byte steps, gaps of every LEB128 length, the largest index),
    /// and a shorter encoding than four bytes a face for faces close together.
    #[test]
    fn face_lists_round_trip() {
        let mut rng = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng
        };
        let mut cases: Vec<Vec<u32>> =
            vec![vec![], vec![0], vec![u32::MAX], vec![0, u32::MAX], vec![127, 128, 16_383, 16_384]];
        for _ in 0..50 {
            let n = (next() % 2000) as usize;
            let spread = [10u64, 1000, 1 << 20, 1 << 32][(next() % 4) as usize];
            let mut v: Vec<u32> = (0..n).map(|_| (next() % spread) as u32).collect();
            v.sort_unstable();
            v.dedup();
            // (Any order in.)
            for i in (1..v.len()).rev() {
                v.swap(i, (next() % (i as u64 + 1)) as usize);
            }
            cases.push(v);
        }
        for v in cases {
            let list = FaceList::new(v.clone());
            let mut want = v.clone();
            want.sort_unstable();
            assert_eq!(list.iter().collect::<Vec<u32>>(), want);
        }
        let close = FaceList::new((1000..101_000).collect());
        assert!(close.bytes.len() < 100_010, "{} bytes", close.bytes.len());
    }

    /// The tight volumes (planar surfaces' slabs and wedges, every interval's
    /// own volumes) cull no face a surface meets and change no curve: a run
    /// with them and one with the shaft and occluder volumes alone (the
    /// reference) meet the same faces per event and give the same curves, on
    /// committed scenes with many fans and reguli through one point, while
    /// the tight run tests fewer faces.
    #[test]
    fn tight_culling_keeps_every_face_met_and_every_curve() {
        let pred = Predicates::new(Mode::Fast);
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let cfg = Config { receivers: Receivers::All, record_faces: true, ..Config::default() };
        // Faces met, over all scenes: EEE, EEEn.
        let mut met = [0u64; 2];
        for name in ["dense_small", "general", "cornell_box", "tetra", "interior"] {
            let scene = penumbra_scene::load(&root.join(format!("scenes/{name}.toml"))).unwrap();
            let brute = BruteForce::build(&scene.triangle_positions());
            let away = vec![false; scene.triangles.len()];
            for (k, class, run) in [(0, EventClass::Eee, run_eee as RunClass), (1, EventClass::Eeen, run_eeen)] {
                let (mut tight, tc) = run(&scene, &brute, &pred, &away, &cfg, None, Culling::Tight);
                let (mut reference, rc) = run(&scene, &brute, &pred, &away, &cfg, None, Culling::ShaftOnly);
                tight.faces_met.sort_unstable();
                reference.faces_met.sort_unstable();
                assert_eq!(tight.events, reference.events, "{name} {class:?}");
                met[k] += tight.faces_intersected;
                assert!(tight.faces_met == reference.faces_met, "{name} {class:?}: faces met differ");
                assert!(tc == rc, "{name} {class:?}: curves differ");
                assert!(
                    tight.faces_tested < reference.faces_tested || tight.events == 0,
                    "{name} {class:?}: {} tested, {} without the tight volumes",
                    tight.faces_tested,
                    reference.faces_tested
                );
            }
        }
        assert!(met[0] > 50_000 && met[1] > 10_000, "faces met: {met:?}");
    }

    /// [`run_eee`] / [`run_eeen`].
    type RunClass = fn(
        &Scene,
        &dyn Accelerator,
        &Predicates,
        &[bool],
        &Config,
        Option<&(dyn Fn(Progress) + Sync)>,
        Culling,
    ) -> (ClassStats, Vec<Curve>);

    /// Points of the critical lines of every EEE and EEEn interval wide
    /// enough to be culled: sampled between the light and the far edge (they
    /// must lie in the occluder volume) and beyond it (in the receiver
    /// volume), on the committed scenes. With the EEEn light hits' hull, or
    /// an EEE fan's far sub-segment, drawn in by a tenth, some sampled point
    /// falls outside: the test sees a volume that is too small.
    #[test]
    fn interval_volumes_hold_their_lines_and_a_shrunk_one_does_not() {
        let pred = Predicates::new(Mode::Fast);
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let outside = |planes: &[Plane], x: DVec3| planes.iter().any(|p| p.distance(x) > 0.0);
        // Sampled points outside the volumes of one interval (`None`: no
        // volumes). Between the light and the far edge they must lie in the
        // near volume, beyond it in the far one; a wedge's two volumes split
        // its lines at the apex, so there in either.
        let lost = |lines: &SurfaceLines, ta: f64, tb: f64, far: usize, shrink: f64| {
            let [near, beyond] = lines.volumes(ta, tb, far, &pred, shrink)?;
            let out = |v: &[Plane], x: DVec3| match lines.wedge {
                Some(_) => outside(&near, x) && outside(&beyond, x),
                None => outside(v, x),
            };
            let mut lost = 0;
            for i in 0..=8 {
                let t = ta + (tb - ta) * i as f64 / 8.0;
                let (q, d) = lines.quad.line_at(t, far);
                for s in [0.01, 0.25, 0.5, 0.75, 0.99] {
                    lost += usize::from(out(&near, q + s * d));
                }
                for s in [1.01, 1.5, 3.0] {
                    lost += usize::from(out(&beyond, q + s * d));
                }
            }
            Some(lost)
        };
        // Intervals checked (of them EEE fans, EEE reguli through one point,
        // EEEn fans with wedges); points lost when shrunk (EEEn reguli, EEE
        // fans, wedges).
        let (mut checked, mut fans, mut points, mut eeen_fans) = (0usize, 0usize, 0usize, 0usize);
        let (mut lost_eeen, mut lost_fans, mut lost_wedges) = (0usize, 0usize, 0usize);
        for name in ["general", "interior", "cornell_box", "tetra", "dense_small"] {
            let scene = penumbra_scene::load(&root.join(format!("scenes/{name}.toml"))).unwrap();
            let scale = scene_scale(&scene);
            let brute = BruteForce::build(&scene.triangle_positions());
            for ev in &enumerate_eee(&scene, &brute, &pred).events {
                let wings = [edge_wings(&scene, ev.edges[0]), edge_wings(&scene, ev.edges[1])];
                let inp = eee_input(&scene, ev.light_edge, ev.edges, &wings);
                let wedge = eee_point_fan(ev, inp, &pred).and_then(|f| WedgeCull::point_fan(&f, scale));
                for iv in &ev.surface.intervals {
                    let [ta, tb] = iv.t;
                    if tb - ta < CULL_MIN_WIDTH {
                        continue;
                    }
                    let (quad, far, fan) = match ev.surface.fan {
                        None => (Quadric::new(&inp), iv.far, None),
                        Some(t_apex) => (
                            Quadric::fan(&inp, t_apex, iv.far),
                            2,
                            Some([inp.edges[0][0], inp.edges[0][1], inp.edges[1][0]]),
                        ),
                    };
                    let lines = SurfaceLines { quad: &quad, light: None, fan, wedge: wedge.as_ref(), slab: None };
                    if let Some(l) = lost(&lines, ta, tb, far, 0.0) {
                        assert_eq!(
                            l, 0,
                            "{name}: EEE {:?} {:?}, interval {ta}..{tb}: {l} points outside",
                            ev.light_edge, ev.edges
                        );
                        checked += 1;
                        if fan.is_some() {
                            fans += 1;
                            lost_fans += lost(&lines, ta, tb, far, 0.1).unwrap_or(0);
                        }
                        if wedge.is_some() {
                            points += 1;
                            lost_wedges += lost(&lines, ta, tb, far, 0.1).unwrap_or(0);
                        }
                    }
                }
            }
            let light = scene.light.vertices();
            for ev in &enumerate_eeen(&scene, &brute, &pred).events {
                let wings = ev.edges.map(|e| edge_wings(&scene, e));
                let inp = eeen_input(&scene, ev.edges, &wings);
                let quad = match &ev.surface.fan {
                    None => Quadric::eeen(&inp),
                    Some(fan) => Quadric::eeen_fan(&inp, fan.apex),
                };
                let slab = eeen_slab(ev, scale);
                let wedge = WedgeCull::eeen_fan(ev, &inp, slab, scale);
                let lines = SurfaceLines { quad: &quad, light: Some(light), fan: None, wedge: wedge.as_ref(), slab };
                for iv in &ev.surface.intervals {
                    let [ta, tb] = iv.t;
                    if tb - ta < CULL_MIN_WIDTH {
                        continue;
                    }
                    if let Some(l) = lost(&lines, ta, tb, iv.far, 0.0) {
                        assert_eq!(l, 0, "{name}: EEEn {:?}, interval {ta}..{tb}: {l} points outside", ev.edges);
                        checked += 1;
                        let shrunk = lost(&lines, ta, tb, iv.far, 0.1).unwrap_or(0);
                        if wedge.is_some() {
                            eeen_fans += 1;
                            lost_wedges += shrunk;
                        } else {
                            lost_eeen += shrunk;
                        }
                    }
                }
            }
        }
        assert!(
            checked > 10_000 && fans > 100 && points > 100 && eeen_fans > 100,
            "{checked} intervals checked, {fans} EEE fans, {points} EEE reguli through a point, {eeen_fans} EEEn fans"
        );
        assert!(
            lost_eeen > 0 && lost_fans > 0 && lost_wedges > 0,
            "shrunk volumes lost no sampled point: {lost_eeen}, {lost_fans}, {lost_wedges}"
        );
    }
}
