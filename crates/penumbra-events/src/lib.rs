//! # penumbra-events
//!
//! Enumeration of visual events (DESIGN §4): which feature combinations cast a
//! discontinuity surface, with every rejected combination counted by reason
//! (DESIGN §7): all five classes. VE (light vertex + scene edge) and EV
//! (light edge + scene vertex) are planar wedges, enumerated directly.
//!
//! EEE (light edge + two scene edges, a ruled quadric) is enumerated with the
//! constrained feature selection of DESIGN §5 through the [`Accelerator`]
//! trait ([`enumerate_eee`]); [`enumerate_eee_brute`] is the quadratic
//! reference pairing.
//!
//! EVn (scene vertex + scene edge, lines through the light polygon) is
//! enumerated with the selection of DESIGN §5 — per vertex, the pyramid of
//! the light and the vertex and its extension behind the vertex
//! ([`evn_selection_volumes`]) — in [`enumerate_evn`]; [`enumerate_evn_brute`]
//! decides every (vertex, edge) pair.
//!
//! EEEn (three scene edges whose common transversals pass through the light
//! polygon) is enumerated per farthest edge with the hull of the light and
//! that edge ([`eeen_selection_volume`]) in [`enumerate_eeen`];
//! [`enumerate_eeen_brute`] forms every triple.
//!
//! Depends on `penumbra-geom`, `penumbra-scene` and the `penumbra-accel`
//! trait; must not depend on a concrete acceleration structure or the
//! propagation driver.
//!
//! # Skip reasons
//! Every candidate combination is either an event or counted under exactly one
//! reason, checked in this order:
//! * VE (each light vertex × each scene edge): `behind_light` (no endpoint
//!   strictly in front of a polygon light), `non_silhouette` (the edge is not a
//!   silhouette edge w.r.t. the light), `not_tangent` (not tangent from this
//!   light vertex).
//! * EV (each light edge × each scene vertex): `behind_light`, `not_tangent`
//!   (the vertex is not tangent for the plane of the light edge and the vertex).
//! * EEE: per light edge × scene edge, `behind_light` and `non_silhouette`
//!   (such edges take part in no pair); per selected unordered pair,
//!   `shares_vertex`, `fan_at_light_vertex`, `no_line_family`,
//!   `no_valid_lines` ([`EeeReject`]).
//! * EVn (polygon lights only): per scene feature, `behind_light` (a vertex
//!   not strictly in front, an edge with no endpoint strictly in front) and
//!   `non_silhouette` (edges) — such features take part in no pair; per
//!   selected (vertex, edge) pair, `shares_face` (the vertex is a wing of the
//!   edge: the lines lie in that face), `not_tangent` (the edge from the
//!   vertex, or the vertex for their plane), `misses_light` (their plane does
//!   not cut the open light polygon), `no_valid_lines` (no family of lines of
//!   positive measure meets the light, the edge and the vertex in order).
//!   A pair may cast two events, one with the edge nearer the light and one
//!   with the vertex nearer.
//! * EEEn (polygon lights only): per scene edge, `behind_light` and
//!   `non_silhouette` (counted once; such edges take part in no triple); per
//!   selected unordered triple, `shares_vertex`, `coplanar_scene_edges`
//!   (more than one coplanar pair, or a collinear pair: no fan of its own),
//!   `no_valid_lines` ([`EeenReject`]). A triple with exactly one coplanar
//!   (parallel or crossing) pair is decided as a planar fan
//!   ([`EeenSurface::fan`]) and counted in `degenerate` when cast.

pub use penumbra_scene::EventClass;

use glam::DVec3;
use penumbra_accel::util::triangle_outside_planes;
use penumbra_accel::{Accelerator, ConvexVolume, QueryStats, Scratch};
use penumbra_geom::eee::tetrahedron_planes;
use penumbra_geom::eeen::hull_planes;
use penumbra_geom::{
    EeeInput, EeeReject, EeeSurface, EeenInput, EeenReject, EeenSurface, PlanarWedge, Plane, Predicates, Sign,
    WedgeError, WedgeKind,
};
use penumbra_scene::Scene;
use penumbra_scene::silhouette::{edge_tangent_from, vertex_tangent};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// A VE event: light vertex `light_vertex` and scene edge `edge` (index into
/// `scene.adjacency.edges`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct VeEvent {
    /// Index of the light vertex.
    pub light_vertex: u32,
    /// Index of the scene edge.
    pub edge: u32,
    /// A wing vertex off the wedge plane (the in-plane orientation reference).
    pub reference: u32,
}

/// An EV event: light edge `light_edge` (from vertex i to i+1) and scene vertex `vertex`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct EvEvent {
    /// Index of the light edge.
    pub light_edge: u32,
    /// Index of the scene vertex.
    pub vertex: u32,
    /// A neighbour of the vertex off the wedge plane.
    pub reference: u32,
}

/// An EVn event (non-emitter): scene vertex `vertex` and scene edge `edge`,
/// whose critical lines also meet the light polygon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct EvnEvent {
    /// Index of the scene vertex.
    pub vertex: u32,
    /// Index of the scene edge.
    pub edge: u32,
    /// Whether the edge lies between the light and the vertex
    /// ([`WedgeKind::EvnNear`]) rather than beyond it ([`WedgeKind::EvnFar`]).
    pub edge_nearer: bool,
    /// A wing of the edge off the wedge plane.
    pub reference: u32,
}

impl EvnEvent {
    /// The wedge kind.
    pub fn kind(&self) -> WedgeKind {
        if self.edge_nearer { WedgeKind::EvnNear } else { WedgeKind::EvnFar }
    }
}

/// A planar event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum PlanarEvent {
    /// VE.
    Ve(VeEvent),
    /// EV.
    Ev(EvEvent),
    /// EVn.
    Evn(EvnEvent),
}

impl PlanarEvent {
    /// The class.
    pub fn class(&self) -> EventClass {
        match self {
            PlanarEvent::Ve(_) => EventClass::Ve,
            PlanarEvent::Ev(_) => EventClass::Ev,
            PlanarEvent::Evn(_) => EventClass::Evn,
        }
    }

    /// The exact wedge of the event.
    pub fn wedge(&self, scene: &Scene, pred: &Predicates) -> Result<PlanarWedge, WedgeError> {
        let v = |i: u32| scene.vertices[i as usize];
        match *self {
            PlanarEvent::Ve(e) => {
                let edge = &scene.adjacency.edges[e.edge as usize];
                let l = scene.light.vertices()[e.light_vertex as usize];
                PlanarWedge::ve(l, v(edge.v[0]), v(edge.v[1]), v(e.reference), scene.light.plane(), pred)
            }
            PlanarEvent::Ev(e) => {
                let [la, lb] = scene.light.edges()[e.light_edge as usize];
                PlanarWedge::ev(la, lb, v(e.vertex), v(e.reference), pred)
            }
            PlanarEvent::Evn(e) => {
                let [a, b] = edge_by_position(scene, e.edge);
                let lp = scene.light.plane().ok_or(WedgeError::Collinear)?;
                PlanarWedge::evn(v(e.vertex), [a, b], v(e.reference), (scene.light.vertices(), lp), e.kind(), pred)?
                    .ok_or(WedgeError::BehindLight)
            }
        }
    }
}

/// Why a feature combination (or an (event, face) pair, or a curve) was not
/// counted as an event (or tested, or produced). Ordered by name, as reports
/// list them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[non_exhaustive]
pub enum SkipReason {
    /// An (event, face) pair whose face lies on a generating feature (it meets the surface only there).
    AdjacentToFeature,
    /// A feature not strictly in front of the light.
    BehindLight,
    /// EEEn: more than one coplanar pair of scene edges.
    CoplanarSceneEdges,
    /// EEE: a planar fan whose apex is a light or scene vertex (that vertex's VE/EV events cover it).
    FanAtLightVertex,
    /// EEE/EEEn: a face lying in a planar fan's plane.
    InFanPlane,
    /// EEE/EEEn: a valid parameter interval narrower than the refinement resolves.
    IntervalBelowTolerance,
    /// EVn: the lines through the vertex and the edge miss the light.
    MissesLight,
    /// EEE: the critical lines do not form a one-parameter family.
    NoLineFamily,
    /// No parameter interval of positive length passes every validity test.
    NoValidLines,
    /// A scene edge that is not a silhouette edge.
    NonSilhouette,
    /// A feature not tangent where the event needs it.
    NotTangent,
    /// A curve not produced on a face that does not receive (it faces away, or the camera cannot see it).
    ReceiverFacesAway,
    /// EVn: the vertex and the edge lie on a common face.
    SharesFace,
    /// EEE/EEEn: scene edges sharing a vertex.
    SharesVertex,
}

impl SkipReason {
    /// The report name (`behind_light`, …).
    pub fn name(self) -> &'static str {
        match self {
            SkipReason::AdjacentToFeature => "adjacent_to_feature",
            SkipReason::BehindLight => "behind_light",
            SkipReason::CoplanarSceneEdges => "coplanar_scene_edges",
            SkipReason::FanAtLightVertex => "fan_at_light_vertex",
            SkipReason::InFanPlane => "in_fan_plane",
            SkipReason::IntervalBelowTolerance => "interval_below_tolerance",
            SkipReason::MissesLight => "misses_light",
            SkipReason::NoLineFamily => "no_line_family",
            SkipReason::NoValidLines => "no_valid_lines",
            SkipReason::NonSilhouette => "non_silhouette",
            SkipReason::NotTangent => "not_tangent",
            SkipReason::ReceiverFacesAway => "receiver_faces_away",
            SkipReason::SharesFace => "shares_face",
            SkipReason::SharesVertex => "shares_vertex",
        }
    }
}

impl std::fmt::Display for SkipReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl From<EeeReject> for SkipReason {
    fn from(r: EeeReject) -> Self {
        match r {
            EeeReject::SharesVertex => SkipReason::SharesVertex,
            EeeReject::FanAtLightVertex => SkipReason::FanAtLightVertex,
            EeeReject::NoLineFamily => SkipReason::NoLineFamily,
            EeeReject::NoValidLines => SkipReason::NoValidLines,
        }
    }
}

impl From<EeenReject> for SkipReason {
    fn from(r: EeenReject) -> Self {
        match r {
            EeenReject::SharesVertex => SkipReason::SharesVertex,
            EeenReject::CoplanarSceneEdges => SkipReason::CoplanarSceneEdges,
            EeenReject::NoValidLines => SkipReason::NoValidLines,
        }
    }
}

/// Events of one class and the combinations skipped, by reason.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Enumeration {
    /// The cast events, in a deterministic order.
    pub events: Vec<PlanarEvent>,
    /// Skipped combinations by reason.
    pub skipped: BTreeMap<SkipReason, u64>,
    /// Faces returned by the selection queries (EVn; 0 for VE and EV).
    pub pyramid_faces: u64,
}

impl Enumeration {
    fn skip(&mut self, reason: SkipReason) {
        *self.skipped.entry(reason).or_default() += 1;
    }
}

/// Enumerates VE events (see the crate docs for the skip reasons).
pub fn enumerate_ve(scene: &Scene, pred: &Predicates) -> Enumeration {
    let mut out = Enumeration::default();
    let v = |i: u32| scene.vertices[i as usize];
    for (ei, edge) in scene.adjacency.edges.iter().enumerate() {
        let (a, b) = (v(edge.v[0]), v(edge.v[1]));
        let wings: Vec<DVec3> = edge.wings.iter().map(|&w| v(w)).collect();
        let front = scene.light.in_front(a, pred) || scene.light.in_front(b, pred);
        for (li, &l) in scene.light.vertices().iter().enumerate() {
            if !front {
                out.skip(SkipReason::BehindLight);
            } else if !scene.silhouette[ei] {
                out.skip(SkipReason::NonSilhouette);
            } else if !edge_tangent_from(pred, a, b, &wings, l) {
                out.skip(SkipReason::NotTangent);
            } else {
                let reference = edge
                    .wings
                    .iter()
                    .copied()
                    .find(|&w| pred.orient3d(l, a, b, v(w)) != Sign::Zero)
                    .expect("a tangent edge has a wing off the plane");
                out.events.push(PlanarEvent::Ve(VeEvent { light_vertex: li as u32, edge: ei as u32, reference }));
            }
        }
    }
    out
}

/// Enumerates EV events (see the crate docs for the skip reasons).
pub fn enumerate_ev(scene: &Scene, pred: &Predicates) -> Enumeration {
    let mut out = Enumeration::default();
    let edges = scene.light.edges();
    for (vi, &p) in scene.vertices.iter().enumerate() {
        let nb = &scene.adjacency.neighbors[vi];
        if nb.is_empty() {
            continue;
        }
        let npos: Vec<DVec3> = nb.iter().map(|&n| scene.vertices[n as usize]).collect();
        let front = scene.light.in_front(p, pred);
        for (li, &[la, lb]) in edges.iter().enumerate() {
            if !front {
                out.skip(SkipReason::BehindLight);
            } else if !vertex_tangent(pred, la, lb, p, &npos) {
                out.skip(SkipReason::NotTangent);
            } else {
                let reference = nb
                    .iter()
                    .copied()
                    .find(|&n| pred.orient3d(la, lb, p, scene.vertices[n as usize]) != Sign::Zero)
                    .expect("a tangent vertex has a neighbour off the plane");
                out.events.push(PlanarEvent::Ev(EvEvent { light_edge: li as u32, vertex: vi as u32, reference }));
            }
        }
    }
    out
}

/// An EEE event: light edge `light_edge` and scene edges `edges` (indices into
/// `scene.adjacency.edges`, smaller first), with its exact valid parameter set.
#[derive(Clone, Debug, PartialEq)]
pub struct EeeEvent {
    /// Index of the light edge.
    pub light_edge: u32,
    /// The two scene edges, in lexicographic order of their endpoints'
    /// positions (so the floating-point geometry does not depend on numbering).
    pub edges: [u32; 2],
    /// The exact surface.
    pub surface: EeeSurface,
}

/// EEE events, the combinations skipped by reason, and the selection cost.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EeeEnumeration {
    /// The cast events, ordered by (light edge, edges).
    pub events: Vec<EeeEvent>,
    /// Skipped combinations by reason.
    pub skipped: BTreeMap<SkipReason, u64>,
    /// Faces returned by the selection queries.
    pub pyramid_faces: u64,
    /// Events cast under a degenerate rule (planar fans).
    pub degenerate: u64,
    /// The faces each selection query returned that may lie in its volume
    /// (no plane of it has them wholly outside), by (light edge, scene
    /// edge), in key order; the query is [`eee_selection_volume`] of the
    /// light edge and the scene edge in position order
    /// ([`edge_by_position`]), so a caller that needs the same volume can
    /// reuse its faces. Empty from the brute-force pairing.
    pub selections: Vec<((u32, u32), Vec<u32>)>,
}

/// The wings (third vertices) of a scene edge, as positions.
pub fn edge_wings(scene: &Scene, edge: u32) -> Vec<DVec3> {
    scene.adjacency.edges[edge as usize].wings.iter().map(|&w| scene.vertices[w as usize]).collect()
}

/// Lexicographic order of points (x, then y, then z).
fn lex(a: DVec3, b: DVec3) -> std::cmp::Ordering {
    a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)).then(a.z.total_cmp(&b.z))
}

/// The endpoints of scene edge `e`, lexicographically smaller first: the EEE
/// geometry (floating point) then depends on positions only, not on the order
/// of the vertices in the file.
pub fn edge_by_position(scene: &Scene, e: u32) -> [DVec3; 2] {
    let ed = &scene.adjacency.edges[e as usize];
    let [a, b] = [scene.vertices[ed.v[0] as usize], scene.vertices[ed.v[1] as usize]];
    if lex(a, b).is_le() { [a, b] } else { [b, a] }
}

/// The [`EeeInput`] of light edge `li` and scene edges `e` (wings in `wings`).
pub fn eee_input<'a>(scene: &Scene, li: u32, e: [u32; 2], wings: &'a [Vec<DVec3>; 2]) -> EeeInput<'a> {
    let edge = |k: usize| edge_by_position(scene, e[k]);
    EeeInput {
        light_edge: scene.light.edges()[li as usize],
        edges: [edge(0), edge(1)],
        wings: [&wings[0], &wings[1]],
        light_plane: scene.light.plane(),
    }
}

/// Decides one EEE combination exactly (Appendix A and B).
pub fn eee_event(scene: &Scene, li: u32, e: [u32; 2], pred: &Predicates) -> Result<EeeEvent, EeeReject> {
    let [ea, eb] = [&scene.adjacency.edges[e[0] as usize], &scene.adjacency.edges[e[1] as usize]];
    if ea.v.iter().any(|x| eb.v.contains(x)) {
        return Err(EeeReject::SharesVertex);
    }
    // The two scene edges in position order (independent of edge numbering).
    let [pa, pb] = [edge_by_position(scene, e[0]), edge_by_position(scene, e[1])];
    let e = if lex(pa[0], pb[0]).then(lex(pa[1], pb[1])).is_le() { e } else { [e[1], e[0]] };
    let wings = [edge_wings(scene, e[0]), edge_wings(scene, e[1])];
    let inp = eee_input(scene, li, e, &wings);
    let surface = EeeSurface::new(&inp, pred)?;
    Ok(EeeEvent { light_edge: li, edges: e, surface })
}

/// Whether a scene edge can take part in an EEE event of light edge `li`:
/// `None` when it can, else the skip reason.
fn eee_edge_skip(scene: &Scene, ei: usize, pred: &Predicates) -> Option<SkipReason> {
    let edge = &scene.adjacency.edges[ei];
    let (a, b) = (scene.vertices[edge.v[0] as usize], scene.vertices[edge.v[1] as usize]);
    if !(scene.light.in_front(a, pred) || scene.light.in_front(b, pred)) {
        Some(SkipReason::BehindLight)
    } else if !scene.silhouette[ei] {
        Some(SkipReason::NonSilhouette)
    } else {
        None
    }
}

/// The selection query of light edge `(q0, q1)` and scene edge `(a, b)`: the
/// tetrahedron of the four points (DESIGN §5). A scene edge nearer to the light
/// than `(a, b)` along a critical line crosses it.
pub fn eee_selection_volume(q: [DVec3; 2], e: [DVec3; 2], pred: &Predicates) -> ConvexVolume {
    ConvexVolume { planes: tetrahedron_planes([q[0], q[1], e[0], e[1]], pred) }
}

/// Conservative: whether segment `(a, b)` may meet the convex volume (its part
/// inside every inflated plane is non-empty, clipped in floating point).
pub fn segment_may_meet(a: DVec3, b: DVec3, vol: &ConvexVolume) -> bool {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for pl in &vol.planes {
        let (da, db) = (pl.distance(a), pl.distance(b));
        if da > 0.0 && db > 0.0 {
            return false;
        }
        if da > 0.0 {
            lo = lo.max(da / (da - db));
        } else if db > 0.0 {
            hi = hi.min(da / (da - db));
        }
        if lo > hi {
            return false;
        }
    }
    true
}

fn face_edges(scene: &Scene, f: u32) -> [u32; 3] {
    scene.adjacency.face_edges[f as usize]
}

/// A candidate EEE combination: (light edge, scene edge, scene edge), smaller edge first.
type Pair = (u32, u32, u32);

/// Candidate combinations decided at once (in parallel) before their
/// results are folded into the enumeration: a decided candidate is held at
/// the size of an event, so holding them all would cost memory in the
/// number of candidates rather than of events.
const DECIDE_CHUNK: usize = 1 << 14;

fn finish_eee(scene: &Scene, pairs: &mut Vec<Pair>, pred: &Predicates, out: &mut EeeEnumeration) {
    pairs.par_sort_unstable();
    pairs.dedup();
    // Decided in parallel, kept in pair order (deterministic output), a
    // chunk at a time: only the events and the reject counts are kept.
    for chunk in pairs.chunks(DECIDE_CHUNK) {
        let decided: Vec<Result<EeeEvent, EeeReject>> =
            chunk.par_iter().map(|&(li, a, b)| eee_event(scene, li, [a, b], pred)).collect();
        for d in decided {
            match d {
                Ok(ev) => {
                    if ev.surface.degenerate {
                        out.degenerate += 1;
                    }
                    out.events.push(ev);
                }
                Err(r) => *out.skipped.entry(r.into()).or_default() += 1,
            }
        }
    }
}

/// Selection jobs (queries) run at once before their candidates are
/// decided: the candidates of a bounded number of queries are held, never
/// all of them (on dense scenes they outnumber the events by orders of
/// magnitude).
const JOB_CHUNK: usize = 512;

/// Faces of selection queries kept for the occluder volumes, at most: past
/// this many the kept lists are dropped and the propagation asks the
/// structure again ([`EeeEnumeration::selections`] is then empty).
const KEEP_SELECTION_FACES: usize = 1 << 23;

/// Enumerates EEE events with constrained feature selection: for each light
/// edge and each candidate scene edge `e1` (in front, silhouette), the scene
/// edges of the faces `accel` returns for the tetrahedron of the light edge and
/// `e1` are the candidates `e2`; each unordered pair is decided once — by the
/// query of its smaller edge when that query finds it, else by the other's —
/// so the queries run a chunk at a time and only their pairs are held.
/// `accel` must have been built over `scene.triangle(0..)` in order.
pub fn enumerate_eee(scene: &Scene, accel: &dyn Accelerator, pred: &Predicates) -> EeeEnumeration {
    let mut out = EeeEnumeration::default();
    // (Decided in parallel, counted in order.)
    let skips: Vec<Option<SkipReason>> =
        (0..scene.adjacency.edges.len()).into_par_iter().map(|ei| eee_edge_skip(scene, ei, pred)).collect();
    let ok: Vec<bool> = skips
        .into_iter()
        .map(|r| match r {
            None => true,
            Some(r) => {
                *out.skipped.entry(r).or_default() += scene.light.edges().len() as u64;
                false
            }
        })
        .collect();
    let v = |i: u32| scene.vertices[i as usize];
    let ends: Vec<[DVec3; 2]> = scene.adjacency.edges.iter().map(|e| [v(e.v[0]), v(e.v[1])]).collect();
    let lights = scene.light.edges();
    let jobs: Vec<(u32, u32)> = (0..lights.len() as u32)
        .flat_map(|li| (0..ok.len() as u32).filter(|&e| ok[e as usize]).map(move |e| (li, e)))
        .collect();
    // Every query's volume, by job (a pair's other query is asked about it).
    let vols: Vec<ConvexVolume> = jobs
        .par_iter()
        .map(|&(li, e)| eee_selection_volume(lights[li as usize], edge_by_position(scene, e), pred))
        .collect();
    // (Jobs are light-edge major over the selectable edges: a job's index
    // from its edge's rank among them.)
    let mut rank = vec![u32::MAX; ok.len()];
    for (r, e) in (0..ok.len()).filter(|&e| ok[e]).enumerate() {
        rank[e] = r as u32;
    }
    let selectable = jobs.len() / lights.len().max(1);
    let job_of = |li: u32, e: u32| li as usize * selectable + rank[e as usize] as usize;
    let mut kept = 0usize;
    let mut keep = true;
    for (c, chunk) in jobs.chunks(JOB_CHUNK).enumerate() {
        let per_job: Vec<(u64, Vec<u32>, Vec<Pair>)> = chunk
            .par_iter()
            .enumerate()
            .map_init(
                || (Scratch::default(), Scratch::default()),
                |(scratch, seen), (k, &(li, e1))| {
                    let vol = &vols[c * JOB_CHUNK + k];
                    let mut faces = Vec::new();
                    let mut qs = QueryStats::default();
                    accel.query_volume(vol, scratch, &mut faces, &mut qs);
                    let mut pairs = Vec::new();
                    seen.begin(ends.len()); // (edges each tested once per query: faces share them)
                    for &f in faces.iter() {
                        for e2 in face_edges(scene, f) {
                            let [a, b] = ends[e2 as usize];
                            if e2 != e1 && ok[e2 as usize] && seen.first_visit(e2) && segment_may_meet(a, b, vol) {
                                // (The smaller edge's query decides the pair
                                // when it finds it: the other is left out.)
                                let [p, q] = ends[e1 as usize];
                                if e1 < e2 || !segment_may_meet(p, q, &vols[job_of(li, e2)]) {
                                    pairs.push((li, e1.min(e2), e1.max(e2)));
                                }
                            }
                        }
                    }
                    let returned = faces.len() as u64;
                    // (Kept for the occluder volumes, while they are kept at
                    // all: only the faces that may lie in the tetrahedron — a
                    // face wholly outside one of its planes can occlude none
                    // of its lines.)
                    if keep {
                        faces.retain(|&f| !triangle_outside_planes(&scene.triangle(f), &vol.planes));
                        faces.shrink_to_fit();
                    } else {
                        faces = Vec::new();
                    }
                    (returned, faces, pairs)
                },
            )
            .collect();
        let mut pairs: Vec<Pair> = Vec::new();
        for (&key, (returned, faces, p)) in chunk.iter().zip(per_job) {
            out.pyramid_faces += returned;
            pairs.extend(p);
            if keep {
                kept += faces.len();
                out.selections.push((key, faces));
            }
        }
        if kept > KEEP_SELECTION_FACES {
            keep = false;
            out.selections = Vec::new();
        }
        finish_eee(scene, &mut pairs, pred, &mut out);
    }
    // In pair order, as if every pair had been decided in one sorted pass.
    // (Unstable: each pair is one event, so the keys differ; and no buffer
    // of half the events beside them.)
    out.events
        .par_sort_unstable_by_key(|ev| (ev.light_edge, ev.edges[0].min(ev.edges[1]), ev.edges[0].max(ev.edges[1])));
    out.events.shrink_to_fit();
    out
}

/// The reference enumeration: every unordered pair of scene edges for every
/// light edge (quadratic; for tests on small scenes). With `prefilter`, only
/// edges in front and silhouette take part (as in [`enumerate_eee`]); without,
/// every edge does, which shows that the skips lose no event.
pub fn enumerate_eee_brute(scene: &Scene, pred: &Predicates, prefilter: bool) -> EeeEnumeration {
    let mut out = EeeEnumeration::default();
    let ok: Vec<usize> =
        (0..scene.adjacency.edges.len()).filter(|&ei| !prefilter || eee_edge_skip(scene, ei, pred).is_none()).collect();
    let mut pairs = Vec::new();
    for li in 0..scene.light.edges().len() as u32 {
        for (i, &a) in ok.iter().enumerate() {
            for &b in &ok[i + 1..] {
                pairs.push((li, a as u32, b as u32));
            }
        }
    }
    // Same per-edge filter as the selection (either edge may be the nearer),
    // so that the two enumerations decide the same pairs; without `prefilter`
    // every pair is decided exactly.
    let v = |i: u32| scene.vertices[i as usize];
    let ends = |e: u32| {
        let ed = &scene.adjacency.edges[e as usize];
        [v(ed.v[0]), v(ed.v[1])]
    };
    let lights = scene.light.edges();
    pairs.retain(|&(li, a, b)| {
        if !prefilter {
            return true;
        }
        let q = lights[li as usize];
        let [pa, pb] = [ends(a), ends(b)];
        segment_may_meet(pb[0], pb[1], &eee_selection_volume(q, pa, pred))
            || segment_may_meet(pa[0], pa[1], &eee_selection_volume(q, pb, pred))
    });
    finish_eee(scene, &mut pairs, pred, &mut out);
    out
}

/// The selection volumes of EVn for scene vertex `v` strictly in front of the
/// polygon light `light`: the pyramid (convex hull of the light and `v`) and
/// its extension behind `v` (the cone of the lines from the light through `v`,
/// beyond `v`), each as outward planes inflated by a margin covering their
/// rounding. An edge point on a critical line of an EVn event of `v` lies in
/// one of the two.
pub fn evn_selection_volumes(light: &[DVec3], v: DVec3) -> [ConvexVolume; 2] {
    let scale = light.iter().fold(v.abs().max_element(), |m, x| m.max(x.abs().max_element()));
    let margin = 1e-9 * scale.max(f64::MIN_POSITIVE);
    let n = light.len();
    let (mut pyramid, mut back) = (Vec::with_capacity(n + 1), Vec::with_capacity(n));
    for i in 0..n {
        let (li, lj, lk) = (light[i], light[(i + 1) % n], light[(i + 2) % n]);
        if let Some(pl) = Plane::spanning(v, li, lj) {
            let out = if pl.distance(lk) > 0.0 { Plane { n: -pl.n, d: -pl.d } } else { pl };
            pyramid.push(out.inflated(margin));
            back.push(Plane { n: -out.n, d: -out.d }.inflated(margin));
        }
    }
    if let Some(pl) = Plane::spanning(light[0], light[1], light[2]) {
        let out = if pl.distance(v) > 0.0 { Plane { n: -pl.n, d: -pl.d } } else { pl };
        pyramid.push(out.inflated(margin));
    }
    [ConvexVolume { planes: pyramid }, ConvexVolume { planes: back }]
}

/// Decides one EVn pair exactly: the events it casts (edge nearer first), or
/// the skip reason.
pub fn evn_events(scene: &Scene, vi: u32, ei: u32, pred: &Predicates) -> Result<Vec<EvnEvent>, SkipReason> {
    let edge = &scene.adjacency.edges[ei as usize];
    if edge.wings.contains(&vi) {
        return Err(SkipReason::SharesFace);
    }
    let [a, b] = edge_by_position(scene, ei);
    let p = scene.vertices[vi as usize];
    let wings = edge_wings(scene, ei);
    let npos: Vec<DVec3> = scene.adjacency.neighbors[vi as usize].iter().map(|&n| scene.vertices[n as usize]).collect();
    if !edge_tangent_from(pred, a, b, &wings, p) || !vertex_tangent(pred, a, b, p, &npos) {
        return Err(SkipReason::NotTangent);
    }
    let light = scene.light.vertices();
    let sides: Vec<Sign> = light.iter().map(|&l| pred.orient3d(p, a, b, l)).collect();
    if !(sides.contains(&Sign::Positive) && sides.contains(&Sign::Negative)) {
        return Err(SkipReason::MissesLight);
    }
    let lp = scene.light.plane().expect("EVn needs a polygon light");
    let reference = edge
        .wings
        .iter()
        .copied()
        .find(|&w| !pred.orient3d(p, a, b, scene.vertices[w as usize]).is_zero())
        .expect("a tangent edge has a wing off the plane");
    let mut out = Vec::new();
    for edge_nearer in [true, false] {
        let kind = if edge_nearer { WedgeKind::EvnNear } else { WedgeKind::EvnFar };
        match PlanarWedge::evn(p, [a, b], scene.vertices[reference as usize], (light, lp), kind, pred) {
            Ok(Some(_)) => out.push(EvnEvent { vertex: vi, edge: ei, edge_nearer, reference }),
            Ok(None) => {}
            Err(e) => unreachable!("a tangent EVn pair has a plane and a reference off it: {e:?}"),
        }
    }
    if out.is_empty() { Err(SkipReason::NoValidLines) } else { Ok(out) }
}

fn finish_evn(scene: &Scene, pairs: &mut Vec<(u32, u32)>, pred: &Predicates, out: &mut Enumeration) {
    pairs.par_sort_unstable();
    pairs.dedup();
    for chunk in pairs.chunks(DECIDE_CHUNK) {
        let decided: Vec<Result<Vec<EvnEvent>, SkipReason>> =
            chunk.par_iter().map(|&(v, e)| evn_events(scene, v, e, pred)).collect();
        for d in decided {
            match d {
                Ok(evs) => out.events.extend(evs.into_iter().map(PlanarEvent::Evn)),
                Err(r) => out.skip(r),
            }
        }
    }
}

/// Which scene features can take part in EVn (per vertex, per edge); the
/// others are counted under their skip reason. Vertices on no edge are not
/// features.
fn evn_prefilter(scene: &Scene, pred: &Predicates, out: &mut Enumeration) -> (Vec<bool>, Vec<bool>) {
    // (Decided in parallel, counted in order. Vertices on no edge are no
    // feature, not a skip.)
    let vs: Vec<Result<bool, SkipReason>> = (0..scene.vertices.len())
        .into_par_iter()
        .map(|vi| {
            if scene.adjacency.neighbors[vi].is_empty() {
                Ok(false)
            } else if !scene.light.in_front(scene.vertices[vi], pred) {
                Err(SkipReason::BehindLight)
            } else {
                Ok(true)
            }
        })
        .collect();
    let es: Vec<Option<SkipReason>> =
        (0..scene.adjacency.edges.len()).into_par_iter().map(|ei| eee_edge_skip(scene, ei, pred)).collect();
    let vk = vs
        .into_iter()
        .map(|r| {
            r.unwrap_or_else(|reason| {
                out.skip(reason);
                false
            })
        })
        .collect();
    let ek = es
        .into_iter()
        .map(|r| match r {
            None => true,
            Some(r) => {
                out.skip(r);
                false
            }
        })
        .collect();
    (vk, ek)
}

/// Enumerates EVn events with constrained feature selection: for each scene
/// vertex in front of a polygon light, the edges of the faces `accel` returns
/// for the pyramid of the light and the vertex and for its extension behind
/// the vertex ([`evn_selection_volumes`]) are the candidates; each pair is
/// decided once, exactly. Empty for point and segment lights. `accel` must
/// have been built over `scene.triangle(0..)` in order.
pub fn enumerate_evn(scene: &Scene, accel: &dyn Accelerator, pred: &Predicates) -> Enumeration {
    let mut out = Enumeration::default();
    if scene.light.plane().is_none() {
        return out;
    }
    let (vk, ek) = evn_prefilter(scene, pred, &mut out);
    let v = |i: u32| scene.vertices[i as usize];
    let ends: Vec<[DVec3; 2]> = scene.adjacency.edges.iter().map(|e| [v(e.v[0]), v(e.v[1])]).collect();
    let light = scene.light.vertices();
    let jobs: Vec<u32> = (0..vk.len() as u32).filter(|&i| vk[i as usize]).collect();
    // (A chunk of vertices at a time: each pair is formed by its vertex's
    // queries only, so the chunks' sorted pairs follow one another in order.)
    for chunk in jobs.chunks(JOB_CHUNK) {
        let per_job: Vec<(u64, Vec<(u32, u32)>)> = chunk
            .par_iter()
            .map_init(
                || (Scratch::default(), Vec::<u32>::new(), Scratch::default()),
                |(scratch, faces, seen), &vi| {
                    let mut n = 0u64;
                    let mut pairs = Vec::new();
                    for vol in evn_selection_volumes(light, v(vi)) {
                        faces.clear();
                        let mut qs = QueryStats::default();
                        accel.query_volume(&vol, scratch, faces, &mut qs);
                        n += faces.len() as u64;
                        seen.begin(ends.len()); // (edges each tested once per query: faces share them)
                        for &f in faces.iter() {
                            for e in face_edges(scene, f) {
                                let [a, b] = ends[e as usize];
                                let ed = &scene.adjacency.edges[e as usize];
                                if ek[e as usize]
                                    && !ed.v.contains(&vi)
                                    && seen.first_visit(e)
                                    && segment_may_meet(a, b, &vol)
                                {
                                    pairs.push((vi, e));
                                }
                            }
                        }
                    }
                    (n, pairs)
                },
            )
            .collect();
        let mut pairs = gathered(per_job, &mut out.pyramid_faces);
        finish_evn(scene, &mut pairs, pred, &mut out);
    }
    out
}

/// The reference EVn enumeration: every (vertex, edge) pair of features in
/// front (and silhouette edges), decided exactly (for tests on small
/// scenes). Gives the same events as [`enumerate_evn`]; its pair skip counts
/// are larger (it decides pairs the selection never forms).
pub fn enumerate_evn_brute(scene: &Scene, pred: &Predicates) -> Enumeration {
    let mut out = Enumeration::default();
    if scene.light.plane().is_none() {
        return out;
    }
    let (vk, ek) = evn_prefilter(scene, pred, &mut out);
    let mut pairs = Vec::new();
    for vi in (0..vk.len() as u32).filter(|&i| vk[i as usize]) {
        for (ei, ed) in scene.adjacency.edges.iter().enumerate() {
            if ek[ei] && !ed.v.contains(&vi) {
                pairs.push((vi, ei as u32));
            }
        }
    }
    finish_evn(scene, &mut pairs, pred, &mut out);
    out
}

/// An EEEn event: three scene edges whose common transversals pass through
/// the polygon light, with its valid parameter set.
#[derive(Clone, Debug, PartialEq)]
pub struct EeenEvent {
    /// The scene edges: `edges[0]` is the parameter edge, the one along which
    /// the valid lines' hit points spread widest
    /// ([`EeenDecision::spreads`](penumbra_geom::EeenDecision::spreads); at a tie the parameter tried first stays),
    /// the other two in lexicographic order of their endpoints' positions (so
    /// the floating-point geometry depends neither on numbering nor, except
    /// at ties, on the order of the axes). For a planar fan
    /// ([`EeenSurface::fan`]): the parameter edge and the other edge of the
    /// coplanar pair, then the apex edge.
    pub edges: [u32; 3],
    /// The surface.
    pub surface: EeenSurface,
}

/// EEEn events, the combinations skipped by reason, and the selection cost.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EeenEnumeration {
    /// The cast events, ordered by their edge indices (smallest first).
    pub events: Vec<EeenEvent>,
    /// Skipped combinations by reason.
    pub skipped: BTreeMap<SkipReason, u64>,
    /// Faces returned by the selection queries.
    pub pyramid_faces: u64,
    /// Events cast under a degenerate rule (planar fans).
    pub degenerate: u64,
}

/// What the EEEn decisions read of a scene edge, many times per edge:
/// its ends in position order ([`edge_by_position`]) and its wings.
trait EdgeSource: Sync {
    fn pos(&self, e: u32) -> [DVec3; 2];
    fn wings(&self, e: u32) -> &[DVec3];
}

/// Every scene edge's [`EdgeSource`] data, built once per enumeration (its
/// triples outnumber the edges by orders of magnitude).
struct EdgeTable {
    pos: Vec<[DVec3; 2]>,
    wings: Vec<Vec<DVec3>>,
}

impl EdgeTable {
    fn new(scene: &Scene) -> Self {
        let n = scene.adjacency.edges.len() as u32;
        EdgeTable {
            pos: (0..n).into_par_iter().map(|e| edge_by_position(scene, e)).collect(),
            wings: (0..n).into_par_iter().map(|e| edge_wings(scene, e)).collect(),
        }
    }
}

impl EdgeSource for EdgeTable {
    fn pos(&self, e: u32) -> [DVec3; 2] {
        self.pos[e as usize]
    }
    fn wings(&self, e: u32) -> &[DVec3] {
        &self.wings[e as usize]
    }
}

/// The [`EdgeSource`] data of a few edges only (one triple decided alone).
struct FewEdges(Vec<(u32, [DVec3; 2], Vec<DVec3>)>);

impl FewEdges {
    fn new(scene: &Scene, edges: &[u32]) -> Self {
        FewEdges(edges.iter().map(|&e| (e, edge_by_position(scene, e), edge_wings(scene, e))).collect())
    }
    fn get(&self, e: u32) -> &(u32, [DVec3; 2], Vec<DVec3>) {
        self.0.iter().find(|x| x.0 == e).expect("one of the edges it was built for")
    }
}

impl EdgeSource for FewEdges {
    fn pos(&self, e: u32) -> [DVec3; 2] {
        self.get(e).1
    }
    fn wings(&self, e: u32) -> &[DVec3] {
        &self.get(e).2
    }
}

/// The three edges of a triple in position order (see [`EeenEvent::edges`]).
fn eeen_order(src: &impl EdgeSource, e: [u32; 3]) -> [u32; 3] {
    let mut e = e.map(|x| (src.pos(x), x));
    e.sort_by(|(p, x), (q, y)| lex(p[0], q[0]).then(lex(p[1], q[1])).then(x.cmp(y)));
    e.map(|(_, x)| x)
}

/// The [`EeenInput`] of scene edges `e` (already in [`EeenEvent::edges`]
/// order; wings in `wings`). Needs a polygon light.
pub fn eeen_input<'a>(scene: &'a Scene, e: [u32; 3], wings: &'a [Vec<DVec3>; 3]) -> EeenInput<'a> {
    EeenInput {
        edges: e.map(|x| edge_by_position(scene, x)),
        wings: [&wings[0], &wings[1], &wings[2]],
        light: scene.light.vertices(),
        light_plane: scene.light.plane().expect("EEEn needs a polygon light"),
    }
}

/// The light polygon and its plane, which every EEEn decision reads.
#[derive(Clone, Copy)]
struct EeenLight<'a> {
    vertices: &'a [DVec3],
    plane: penumbra_geom::Lin,
}

impl<'a> EeenLight<'a> {
    fn of(scene: &'a Scene) -> Self {
        EeenLight { vertices: scene.light.vertices(), plane: scene.light.plane().expect("EEEn needs a polygon light") }
    }

    /// [`eeen_input`] from `src`.
    fn input<'s>(&self, src: &'s impl EdgeSource, e: [u32; 3]) -> EeenInput<'s>
    where
        'a: 's,
    {
        EeenInput {
            edges: e.map(|x| src.pos(x)),
            wings: e.map(|x| src.wings(x)),
            light: self.vertices,
            light_plane: self.plane,
        }
    }
}

/// A gap between an EEEn parameter's candidate cuts below which a rejection
/// there is retried in the other parameters ([`EeenDecision::min_gap`](penumbra_geom::EeenDecision::min_gap)).
const ILL_CONDITIONED_GAP: f64 = 1e-9;

/// Decides one EEEn triple (any order) exactly.
pub fn eeen_event(scene: &Scene, e: [u32; 3], pred: &Predicates) -> Result<EeenEvent, EeenReject> {
    eeen_event_in(scene, &FewEdges::new(scene, &e), EeenLight::of(scene), e, pred)
}

/// [`eeen_event`] reading the edges from `src`.
fn eeen_event_in(
    scene: &Scene,
    src: &impl EdgeSource,
    light: EeenLight,
    e: [u32; 3],
    pred: &Predicates,
) -> Result<EeenEvent, EeenReject> {
    let ed = |k: usize| &scene.adjacency.edges[e[k] as usize];
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        if ed(i).v.iter().any(|x| ed(j).v.contains(x)) {
            return Err(EeenReject::SharesVertex);
        }
    }
    let order = eeen_order(src, e);
    let ends = order.map(|x| src.pos(x));
    match penumbra_geom::eeen::coplanar_pairs(&ends, pred) {
        [false, false, false] => {}
        [true, false, false] => return eeen_pair_event(src, light, [order[0], order[1]], order[2], pred),
        [false, true, false] => return eeen_pair_event(src, light, [order[0], order[2]], order[1], pred),
        [false, false, true] => return eeen_pair_event(src, light, [order[1], order[2]], order[0], pred),
        _ => return Err(EeenReject::CoplanarSceneEdges),
    }
    // Parameter edge `order[k]`, the other two in position order.
    let with_param = |k: usize| match k {
        0 => order,
        1 => [order[1], order[0], order[2]],
        _ => [order[2], order[0], order[1]],
    };
    // The surface with parameter edge `order[k]` and its spreads by position
    // index, or why not and the parameter's smallest cut gap.
    let build = |k: usize| -> Result<(EeenEvent, [f64; 3]), (EeenReject, f64)> {
        let e = with_param(k);
        let d = EeenSurface::decide(&light.input(src, e), pred);
        let surface = d.surface.map_err(|r| (r, d.min_gap))?;
        let mut by_pos = [0.0; 3];
        for (j, &x) in e.iter().enumerate() {
            by_pos[order.iter().position(|&y| y == x).expect("a permutation")] = d.spreads[j];
        }
        Ok((EeenEvent { edges: e, surface }, by_pos))
    };
    // The decision of a valid set only a few ulps wide in one parameter (a
    // near-degenerate triple: its cuts nearly coincide there) can miss it:
    // a rejection there is not final, the next parameter is tried, until one
    // whose cuts are apart decides. (The other rejections do not depend on
    // the parameter.)
    let mut found = None;
    for k in 0..3 {
        match build(k) {
            Ok(r) => {
                found = Some((k, r));
                break;
            }
            Err((EeenReject::NoValidLines, gap)) if gap < ILL_CONDITIONED_GAP => {}
            Err((r, _)) => return Err(r),
        }
    }
    let Some((mut k, (mut ev, mut spread))) = found else { return Err(EeenReject::NoValidLines) };
    // Then the parameter along which the valid lines spread widest (so the
    // result does not depend on which edge comes first in position order, which
    // an axis permutation or a mirror changes), re-chosen from the better
    // surface until it settles (at most every edge once).
    let mut tried = [false; 3];
    tried[k] = true;
    loop {
        let best = (0..3).fold(k, |b, j| if spread[j] > spread[b] { j } else { b });
        if best == k || tried[best] {
            return Ok(ev);
        }
        tried[best] = true;
        match build(best) {
            Ok((e, s)) => (k, ev, spread) = (best, e, s),
            Err(_) => return Ok(ev),
        }
    }
}

/// The event of a triple with exactly one coplanar pair: the fan through
/// the pair's crossing when it lies inside both segments (the crossing rule
/// first), else the fan in the pair's plane through the third edge's
/// crossing with it.
fn eeen_pair_event(
    src: &impl EdgeSource,
    light: EeenLight,
    pair: [u32; 2],
    third: u32,
    pred: &Predicates,
) -> Result<EeenEvent, EeenReject> {
    let [p, q] = pair.map(|e| src.pos(e));
    if let Some(off) = penumbra_geom::eeen::crossing_pair(p, q, src.pos(third), pred) {
        let e = [third, pair[0], pair[1]];
        let d = EeenSurface::crossing_fan(&light.input(src, e), off, pred);
        return d.surface.map(|surface| EeenEvent { edges: e, surface });
    }
    eeen_fan_event(src, light, pair, third, pred)
}

/// The EEEn planar fan of the coplanar pair `pair` (in position order) and
/// the apex edge `apex` ([`EeenSurface::fan`]): the parameter edge is the
/// edge of the pair along which the valid lines' hit points spread wider (at
/// a tie the first in position order), as for a regulus; the first is also
/// kept when the second rejects the triple.
fn eeen_fan_event(
    src: &impl EdgeSource,
    light: EeenLight,
    pair: [u32; 2],
    apex: u32,
    pred: &Predicates,
) -> Result<EeenEvent, EeenReject> {
    let build = |p: u32, o: u32| {
        let e = [p, o, apex];
        // (The caller found exactly this pair coplanar.)
        (e, EeenSurface::fan_of_pair(&light.input(src, e), pred))
    };
    let (e, first) = build(pair[0], pair[1]);
    let surface = match first.surface {
        Ok(s) => s,
        // A valid set only a few ulps wide in this parameter: try the other.
        Err(EeenReject::NoValidLines) if first.min_gap < ILL_CONDITIONED_GAP => {
            let (e, second) = build(pair[1], pair[0]);
            return second.surface.map(|surface| EeenEvent { edges: e, surface });
        }
        Err(r) => return Err(r),
    };
    if first.spreads[1] > first.spreads[0] {
        let (e2, second) = build(pair[1], pair[0]);
        if let Ok(s2) = second.surface {
            return Ok(EeenEvent { edges: e2, surface: s2 });
        }
    }
    Ok(EeenEvent { edges: e, surface })
}

/// The EEEn selection query of scene edge `e`: the convex hull of the light
/// polygon and the edge (DESIGN §5, not extended). Edges nearer to the light
/// along a critical line whose farthest edge is `e` meet it.
pub fn eeen_selection_volume(light: &[DVec3], e: [DVec3; 2], pred: &Predicates) -> ConvexVolume {
    let pts: Vec<DVec3> = light.iter().chain(e.iter()).copied().collect();
    ConvexVolume { planes: hull_planes(&pts, pred) }
}

/// Whether the nearer of two edges may lie in the other's pyramid (either
/// order): on a critical line, the nearest edge's point lies between the light
/// and the middle edge's point.
fn eeen_pair_may_nest(ends: &[[DVec3; 2]], pyr: &[Option<ConvexVolume>], a: u32, b: u32) -> bool {
    eeen_meets(ends, pyr, a, b) || eeen_meets(ends, pyr, b, a)
}

/// Whether scene edge `x` may meet the pyramid of edge `g` (none when `g`
/// takes no part).
fn eeen_meets(ends: &[[DVec3; 2]], pyr: &[Option<ConvexVolume>], x: u32, g: u32) -> bool {
    let [p, q] = ends[x as usize];
    pyr[g as usize].as_ref().is_some_and(|v| segment_may_meet(p, q, v))
}

/// Whether the selection query of edge `g` forms the triple of `g`, `x` and
/// `y`: both meet its pyramid and one may lie in the other's.
fn eeen_query_forms(ends: &[[DVec3; 2]], pyr: &[Option<ConvexVolume>], g: u32, x: u32, y: u32) -> bool {
    eeen_meets(ends, pyr, x, g) && eeen_meets(ends, pyr, y, g) && eeen_pair_may_nest(ends, pyr, x, y)
}

fn finish_eeen(
    scene: &Scene,
    edges: &EdgeTable,
    triples: &mut Vec<[u32; 3]>,
    pred: &Predicates,
    out: &mut EeenEnumeration,
) {
    triples.par_sort_unstable();
    triples.dedup();
    let light = EeenLight::of(scene);
    for chunk in triples.chunks(DECIDE_CHUNK) {
        let decided: Vec<Result<EeenEvent, EeenReject>> =
            chunk.par_iter().map(|&t| eeen_event_in(scene, edges, light, t, pred)).collect();
        for d in decided {
            match d {
                Ok(ev) => {
                    out.degenerate += u64::from(ev.surface.fan.is_some());
                    out.events.push(ev);
                }
                Err(r) => *out.skipped.entry(r.into()).or_default() += 1,
            }
        }
    }
}

/// Which scene edges can take part in EEEn (in front, silhouette); the
/// others are counted once under their reason. Also the pyramids of those
/// that can.
fn eeen_prefilter(
    scene: &Scene,
    pred: &Predicates,
    out: &mut EeenEnumeration,
) -> (Vec<[DVec3; 2]>, Vec<Option<ConvexVolume>>) {
    let v = |i: u32| scene.vertices[i as usize];
    let ends: Vec<[DVec3; 2]> = scene.adjacency.edges.iter().map(|e| [v(e.v[0]), v(e.v[1])]).collect();
    let light = scene.light.vertices();
    let skips: Vec<Option<SkipReason>> =
        (0..ends.len()).into_par_iter().map(|ei| eee_edge_skip(scene, ei, pred)).collect();
    let ok: Vec<bool> = skips
        .into_iter()
        .map(|r| match r {
            None => true,
            Some(r) => {
                *out.skipped.entry(r).or_default() += 1;
                false
            }
        })
        .collect();
    let pyr: Vec<Option<ConvexVolume>> = (0..ends.len())
        .into_par_iter()
        .map(|ei| ok[ei].then(|| eeen_selection_volume(light, ends[ei], pred)))
        .collect();
    (ends, pyr)
}

/// Enumerates EEEn events with constrained feature selection: for each scene
/// edge `e` in front of a polygon light (silhouette), the edges of the faces
/// `accel` returns for the pyramid of the light and `e` that meet it are the
/// candidates; every pair of candidates of which one may lie in the other's
/// pyramid forms a triple with `e`; each unordered triple is decided once,
/// exactly. Empty for point and segment lights. `accel` must have been built
/// over `scene.triangle(0..)` in order.
pub fn enumerate_eeen(scene: &Scene, accel: &dyn Accelerator, pred: &Predicates) -> EeenEnumeration {
    let mut out = EeenEnumeration::default();
    if scene.light.plane().is_none() {
        return out;
    }
    let (ends, pyr) = eeen_prefilter(scene, pred, &mut out);
    let edges = EdgeTable::new(scene);
    let jobs: Vec<u32> = (0..ends.len() as u32).filter(|&e| pyr[e as usize].is_some()).collect();
    // (A chunk of queries at a time; each triple is formed only by the
    // first of its edges whose query forms it.)
    for chunk in jobs.chunks(JOB_CHUNK) {
        let per_job: Vec<(u64, Vec<[u32; 3]>)> = chunk
            .par_iter()
            .map_init(
                || (Scratch::default(), Vec::<u32>::new(), Vec::<u32>::new(), Scratch::default()),
                |(scratch, faces, cands, seen), &e3| {
                    let vol = pyr[e3 as usize].as_ref().expect("jobs have pyramids");
                    faces.clear();
                    let mut qs = QueryStats::default();
                    accel.query_volume(vol, scratch, faces, &mut qs);
                    cands.clear();
                    seen.begin(ends.len()); // (edges each tested once per query: faces share them)
                    for &f in faces.iter() {
                        for e in face_edges(scene, f) {
                            let [a, b] = ends[e as usize];
                            if e != e3
                                && pyr[e as usize].is_some()
                                && seen.first_visit(e)
                                && segment_may_meet(a, b, vol)
                            {
                                cands.push(e);
                            }
                        }
                    }
                    cands.sort_unstable();
                    cands.dedup();
                    let mut triples = Vec::new();
                    for (i, &a) in cands.iter().enumerate() {
                        for &b in &cands[i + 1..] {
                            if eeen_pair_may_nest(&ends, &pyr, a, b) {
                                let mut t = [a, b, e3];
                                t.sort_unstable();
                                let first = t.iter().copied().find(|&g| {
                                    let mut o = t.iter().copied().filter(|&x| x != g);
                                    let (x, y) = (o.next().unwrap_or(g), o.next().unwrap_or(g));
                                    g == e3 || eeen_query_forms(&ends, &pyr, g, x, y)
                                });
                                if first == Some(e3) {
                                    triples.push(t);
                                }
                            }
                        }
                    }
                    (faces.len() as u64, triples)
                },
            )
            .collect();
        let mut triples = gathered(per_job, &mut out.pyramid_faces);
        finish_eeen(scene, &edges, &mut triples, pred, &mut out);
    }
    // In triple order, as if every triple had been decided in one sorted pass.
    // (Unstable: each triple is one event, so the keys differ.)
    out.events.par_sort_unstable_by_key(|ev| {
        let mut t = ev.edges;
        t.sort_unstable();
        t
    });
    out.events.shrink_to_fit();
    out
}

/// What a chunk of selection queries formed (per query: the faces it
/// returned, the candidates it formed), the candidates in query order; the
/// faces returned are added to `pyramid_faces`.
fn gathered<T>(per_job: Vec<(u64, Vec<T>)>, pyramid_faces: &mut u64) -> Vec<T> {
    let mut all = Vec::with_capacity(per_job.iter().map(|(_, v)| v.len()).sum());
    for (n, v) in per_job {
        *pyramid_faces += n;
        all.extend(v);
    }
    all
}

/// The reference EEEn enumeration: unordered triples of scene edges, for
/// tests on small scenes. With `prefilter`, only triples of edges in front
/// (silhouette) that pass the selection's floating-point nesting tests (some
/// edge's pyramid holds the other two, one of which may lie in the other's
/// pyramid) are decided, so it must give the same events as [`enumerate_eeen`];
/// without, every triple of scene edges (behind the light and non-silhouette
/// ones too) is decided exactly, which shows that neither the feature skips
/// nor the selection lose an event.
pub fn enumerate_eeen_brute(scene: &Scene, pred: &Predicates, prefilter: bool) -> EeenEnumeration {
    let mut out = EeenEnumeration::default();
    if scene.light.plane().is_none() {
        return out;
    }
    let (ends, pyr) = eeen_prefilter(scene, pred, &mut out);
    let ok: Vec<u32> = (0..ends.len() as u32).filter(|&e| !prefilter || pyr[e as usize].is_some()).collect();
    let mut triples: Vec<[u32; 3]> = ok
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, &a)| {
            let (ok, ends, pyr) = (&ok, &ends, &pyr);
            ok[i + 1..].iter().enumerate().flat_map(move |(j, &b)| {
                ok[i + 1 + j + 1..].iter().filter_map(move |&c| {
                    let t = [a, b, c];
                    let selected = !prefilter
                        || [(c, a, b), (b, a, c), (a, b, c)]
                            .into_iter()
                            .any(|(f, m, n)| eeen_query_forms(ends, pyr, f, m, n));
                    selected.then_some(t)
                })
            })
        })
        .collect();
    finish_eeen(scene, &EdgeTable::new(scene), &mut triples, pred, &mut out);
    out
}

/// A selection query and the faces a perfect structure would return for it
/// ([`selection_candidates`]).
#[derive(Clone, Debug)]
pub struct SelectionCandidates {
    /// The volume the enumeration sends the structure, bit for bit.
    pub query: ConvexVolume,
    /// Ascending: one face holding each edge that the enumeration must find
    /// through this query to form its events (empty for a query that forms
    /// none).
    pub faces: Vec<u32>,
}

/// For every selection query the enumeration of `class` (EEE, EVn, EEEn)
/// sends a structure, the fewest faces with which it still forms every event:
/// per event, one face of each edge the event needs from one query that
/// finds it (the first, in the enumeration's order, whose floating-point
/// filters the edge passes). An enumeration through a structure that answers
/// each query with exactly these faces gives the same events in the same
/// order as through any other (its reject counts are smaller: it forms fewer
/// candidates), which bounds what culling can save in the selection.
/// Empty for VE and EV (they use no structure) and for lights without a
/// polygon (EVn, EEEn).
pub fn selection_candidates(scene: &Scene, class: EventClass, pred: &Predicates) -> Vec<SelectionCandidates> {
    let brute = penumbra_accel::BruteForce::build(&scene.triangle_positions());
    let v = |i: u32| scene.vertices[i as usize];
    let ends: Vec<[DVec3; 2]> = scene.adjacency.edges.iter().map(|e| [v(e.v[0]), v(e.v[1])]).collect();
    let face_of = |e: u32| scene.adjacency.edges[e as usize].faces[0];
    let done = |mut out: Vec<SelectionCandidates>| {
        for c in &mut out {
            c.faces.sort_unstable();
            c.faces.dedup();
        }
        out
    };
    match class {
        EventClass::Ve | EventClass::Ev => Vec::new(),
        EventClass::Eee => {
            let lights = scene.light.edges();
            let ok: Vec<bool> = (0..ends.len()).map(|e| eee_edge_skip(scene, e, pred).is_none()).collect();
            // Every query, in the enumeration's job order.
            let jobs: Vec<(u32, u32)> = (0..lights.len() as u32)
                .flat_map(|li| (0..ok.len() as u32).filter(|&e| ok[e as usize]).map(move |e| (li, e)))
                .collect();
            let mut out: Vec<SelectionCandidates> = jobs
                .iter()
                .map(|&(li, e)| SelectionCandidates {
                    query: eee_selection_volume(lights[li as usize], edge_by_position(scene, e), pred),
                    faces: Vec::new(),
                })
                .collect();
            for ev in enumerate_eee(scene, &brute, pred).events {
                let [lo, hi] = [ev.edges[0].min(ev.edges[1]), ev.edges[0].max(ev.edges[1])];
                let found = [(lo, hi), (hi, lo)].into_iter().find_map(|(e1, e2)| {
                    let j = jobs.binary_search(&(ev.light_edge, e1)).expect("event edges are selectable");
                    let [a, b] = ends[e2 as usize];
                    segment_may_meet(a, b, &out[j].query).then_some((j, e2))
                });
                let (j, e2) = found.expect("the enumeration found the event through one of its two queries");
                out[j].faces.push(face_of(e2));
            }
            done(out)
        }
        EventClass::Evn => {
            if scene.light.plane().is_none() {
                return Vec::new();
            }
            let (vk, _) = evn_prefilter(scene, pred, &mut Enumeration::default());
            let light = scene.light.vertices();
            let jobs: Vec<u32> = (0..vk.len() as u32).filter(|&i| vk[i as usize]).collect();
            let mut out: Vec<SelectionCandidates> = jobs
                .iter()
                .flat_map(|&vi| evn_selection_volumes(light, v(vi)))
                .map(|query| SelectionCandidates { query, faces: Vec::new() })
                .collect();
            for ev in enumerate_evn(scene, &brute, pred).events {
                let PlanarEvent::Evn(ev) = ev else { unreachable!("EVn enumeration gives EVn events") };
                let j = jobs.binary_search(&ev.vertex).expect("event vertices are selectable");
                let [a, b] = ends[ev.edge as usize];
                let k = (2 * j..2 * j + 2)
                    .find(|&k| segment_may_meet(a, b, &out[k].query))
                    .expect("the enumeration found the event through one of the vertex's volumes");
                out[k].faces.push(face_of(ev.edge));
            }
            done(out)
        }
        EventClass::Eeen => {
            if scene.light.plane().is_none() {
                return Vec::new();
            }
            let (ends, pyr) = eeen_prefilter(scene, pred, &mut EeenEnumeration::default());
            let jobs: Vec<u32> = (0..ends.len() as u32).filter(|&e| pyr[e as usize].is_some()).collect();
            let mut out: Vec<SelectionCandidates> = jobs
                .iter()
                .map(|&e| SelectionCandidates {
                    query: pyr[e as usize].clone().expect("jobs have pyramids"),
                    faces: Vec::new(),
                })
                .collect();
            for ev in enumerate_eeen(scene, &brute, pred).events {
                let mut t = ev.edges;
                t.sort_unstable();
                let [a, b, c] = t;
                // (The enumeration forms the triple by the first of its
                // edges, in index order, whose query forms it.)
                let (f, m, n) = [(a, b, c), (b, a, c), (c, a, b)]
                    .into_iter()
                    .find(|&(f, m, n)| eeen_query_forms(&ends, &pyr, f, m, n))
                    .expect("the enumeration found the event through one of its edges' pyramids");
                let j = jobs.binary_search(&f).expect("event edges are selectable");
                out[j].faces.extend([face_of(m), face_of(n)]);
            }
            done(out)
        }
    }
}
