//! The faces the driver skips as inert (`penumbra_propagate::inert_faces`)
//! change nothing: on every scene, for every VE, EV and EVn event, each of
//! them has an empty exact cut with the event's wedge (no intersection, no
//! near, back or far trace), in both predicate modes.

use crate::common::*;
use penumbra::accel::BruteForce;
use penumbra::events::{PlanarEvent, enumerate_ev, enumerate_evn, enumerate_ve};
use penumbra::geom::{Mode, Predicates};
use penumbra::propagate::inert_faces;

#[test]
fn inert_faces_have_empty_cuts_on_every_scene() {
    let names = every_scene_name();
    // Inert faces that hold no generating edge (found at a vertex) over all
    // scenes, per class: the vertex rule must have been exercised.
    let mut at_vertices = [0u64; 3];
    for name in &names {
        let s = scene(name);
        let tris = s.triangle_positions();
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            let classes =
                [enumerate_ve(&s, &pred), enumerate_ev(&s, &pred), enumerate_evn(&s, &BruteForce::build(&tris), &pred)];
            for (k, en) in classes.iter().enumerate() {
                for ev in &en.events {
                    let wedge = ev.wedge(&s, &pred).unwrap();
                    let edge = match ev {
                        PlanarEvent::Ve(e) => Some(e.edge),
                        PlanarEvent::Evn(e) => Some(e.edge),
                        PlanarEvent::Ev(_) => None,
                    };
                    for f in inert_faces(&s, ev, &wedge, &pred) {
                        let cut = wedge.cut_triangle(s.triangle(f), &pred);
                        assert!(
                            !cut.intersects && cut.near.is_none() && cut.far.is_none() && cut.back.is_none(),
                            "{name} ({mode:?}): inert face {f} of {ev:?} meets the wedge: {cut:?}"
                        );
                        let holds_edge = edge.is_some_and(|e| {
                            let ends = s.adjacency.edges[e as usize].v;
                            ends.iter().all(|v| s.triangles[f as usize].contains(v))
                        });
                        if !holds_edge {
                            at_vertices[k] += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(at_vertices.iter().all(|&n| n > 0), "inert faces found at a vertex per class: {at_vertices:?}");
}
