//! # penumbra-events
//!
//! Enumeration of visual events (DESIGN §4): which feature combinations cast a
//! discontinuity surface, with every rejected combination counted by reason
//! (DESIGN §7). Implemented: VE (light vertex + scene edge) and EV (light edge
//! + scene vertex), both planar wedges.
//!
//! Depends on `penumbra-geom` and `penumbra-scene`; must not depend on the
//! acceleration structures or the propagation driver.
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

pub use penumbra_scene::EventClass;

use glam::DVec3;
use penumbra_geom::{PlanarWedge, Predicates, Sign, WedgeError};
use penumbra_scene::Scene;
use penumbra_scene::silhouette::{edge_tangent_from, vertex_tangent};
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

/// A planar event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum PlanarEvent {
    /// VE.
    Ve(VeEvent),
    /// EV.
    Ev(EvEvent),
}

impl PlanarEvent {
    /// The class.
    pub fn class(&self) -> EventClass {
        match self {
            PlanarEvent::Ve(_) => EventClass::Ve,
            PlanarEvent::Ev(_) => EventClass::Ev,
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
        }
    }
}

/// Events of one class and the combinations skipped, by reason.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Enumeration {
    /// The cast events, in a deterministic order.
    pub events: Vec<PlanarEvent>,
    /// Skipped combinations by reason.
    pub skipped: BTreeMap<&'static str, u64>,
}

impl Enumeration {
    fn skip(&mut self, reason: &'static str) {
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
                out.skip("behind_light");
            } else if !scene.silhouette[ei] {
                out.skip("non_silhouette");
            } else if !edge_tangent_from(pred, a, b, &wings, l) {
                out.skip("not_tangent");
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
                out.skip("behind_light");
            } else if !vertex_tangent(pred, la, lb, p, &npos) {
                out.skip("not_tangent");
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
