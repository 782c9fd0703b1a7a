//! Vertices split along D0 curves, where the irradiance itself jumps.
//!
//! D0 lines are where other geometry touches the receiver: the contact
//! edges the mesher inserts (a scene edge lying in the face's plane), and the
//! curves that lie on
//! one of the scene edges that generate their event. The
//! irradiance jumps there (umbra under the box, light beside it), so a mesh
//! vertex on such a curve cannot carry one value for both sides: each fan of
//! its triangles between D0 edges gets its own copy, lit as the limit from
//! inside that fan; where a D0 line ends or a curve meets it, the fans are
//! also split at the curves (the wedges between the curves have different
//! limits: umbra in one, light in the next). Elsewhere the irradiance is continuous and vertices stay shared
//! (within one plane group).

use crate::{Mesh, seg_dist, uf_root};
use penumbra_propagate::{Curve, Generators};
use penumbra_scene::Scene;
use std::collections::{HashMap, HashSet};

/// The scene edges that generate `c`'s event.
fn generator_edges(c: &Curve) -> Vec<u32> {
    match c.generators {
        Generators::Ve { edge, .. } | Generators::Evn { edge, .. } => vec![edge],
        Generators::Eee { edges, .. } => edges.to_vec(),
        Generators::Eeen { edges } => edges.to_vec(),
        _ => Vec::new(),
    }
}

/// Per curve: whether it is D0 (both its end points within `snap` of one of
/// its generating scene edges).
pub(crate) fn d0_curves(scene: &Scene, curves: &[Curve], snap: f64) -> Vec<bool> {
    curves
        .iter()
        .map(|c| {
            generator_edges(c).into_iter().any(|e| {
                let Some(edge) = scene.adjacency.edges.get(e as usize) else { return false };
                let (a, b) = (scene.vertices[edge.v[0] as usize], scene.vertices[edge.v[1] as usize]);
                c.points.iter().all(|&p| seg_dist(p, a, b) <= snap)
            })
        })
        .collect()
}

/// Splits the vertices of `mesh` along its D0 edges; sets every vertex's
/// `vertex_toward` to the centroid of its widest incident triangle.
pub(crate) fn split(mesh: &mut Mesh, d0: &[bool]) {
    let nt = mesh.triangles.len();
    let d0_edges: HashSet<[u32; 2]> = mesh
        .curve_edges
        .iter()
        .filter(|e| d0[e.curve as usize])
        .map(|e| e.vertices)
        .chain(mesh.contact_edges.iter().copied())
        .collect();
    // Corner slots 3t + k, joined across every shared edge that is not D0.
    let mut parent: Vec<u32> = (0..3 * nt as u32).collect();
    let mut by_edge: HashMap<[u32; 2], Vec<(u32, usize)>> = HashMap::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            by_edge.entry([a.min(b), a.max(b)]).or_default().push((t as u32, k));
        }
    }
    let slot = |t: u32, v: u32, tris: &[[u32; 3]]| {
        3 * t + tris[t as usize].iter().position(|&x| x == v).expect("the vertex is a corner") as u32
    };
    let mut keys: Vec<[u32; 2]> = by_edge.keys().copied().collect();
    keys.sort_unstable();
    // Where a D0 line ends or meets a curve, the limits differ between the
    // wedges the curves cut around the vertex (under a box's corner: umbra
    // in one wedge, light in the next): there every triangle keeps its own
    // corner.
    let mut d0_degree: HashMap<u32, u32> = HashMap::new();
    for e in &d0_edges {
        for v in e {
            *d0_degree.entry(*v).or_insert(0) += 1;
        }
    }
    let on_curve: HashSet<u32> = mesh.curve_edges.iter().flat_map(|e| e.vertices).collect();
    let curve_edge: HashSet<[u32; 2]> = mesh.curve_edges.iter().map(|e| e.vertices).collect();
    let apart = |v: u32| d0_degree.get(&v).is_some_and(|&d| d != 2 || on_curve.contains(&v));
    for key in keys {
        if d0_edges.contains(&key) {
            continue;
        }
        let users = &by_edge[&key];
        for w in users.windows(2) {
            for v in key {
                // Around such a vertex the limit changes across its curves:
                // its wedges between curve and D0 edges each get a copy.
                if apart(v) && curve_edge.contains(&key) {
                    continue;
                }
                let (s, r) = (slot(w[0].0, v, &mesh.triangles), slot(w[1].0, v, &mesh.triangles));
                let (rs, rr) = (uf_root(&mut parent, s), uf_root(&mut parent, r));
                if rs != rr {
                    parent[rs.max(rr) as usize] = rs.min(rr);
                }
            }
        }
    }
    // One vertex per (old vertex, slot class), in order of first use.
    let mut new_id: HashMap<(u32, u32), u32> = HashMap::new();
    let (mut vertices, mut group, mut face, mut toward) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut triangles = mesh.triangles.clone();
    // Per new vertex: the centroid of its incident triangle with the widest
    // angle there (the direction to it lies inside that triangle, so inside
    // the vertex's side of any D0 line) and that angle.
    let mut widest: Vec<f64> = Vec::new();
    for (t, out) in triangles.iter_mut().enumerate() {
        let corners = mesh.triangle(t);
        let centroid = (corners[0] + corners[1] + corners[2]) / 3.0;
        for k in 0..3 {
            let v = mesh.triangles[t][k];
            let r = uf_root(&mut parent, 3 * t as u32 + k as u32);
            let id = *new_id.entry((v, r)).or_insert_with(|| {
                vertices.push(mesh.vertices[v as usize]);
                group.push(mesh.vertex_group[v as usize]);
                face.push(mesh.triangle_face[t]);
                toward.push(centroid);
                widest.push(-1.0);
                (vertices.len() - 1) as u32
            });
            let (p, a, b) = (corners[k], corners[(k + 1) % 3], corners[(k + 2) % 3]);
            let angle = (a - p).angle_between(b - p);
            if angle > widest[id as usize] {
                widest[id as usize] = angle;
                toward[id as usize] = centroid;
                face[id as usize] = mesh.triangle_face[t];
            }
            out[k] = id;
        }
    }
    // Curve edges: each triangle edge on a curve, in its new numbering.
    let mut on_curve: HashMap<[u32; 2], Vec<u32>> = HashMap::new();
    for e in &mesh.curve_edges {
        on_curve.entry(e.vertices).or_default().push(e.curve);
    }
    let mut curve_edges = Vec::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if let Some(cs) = on_curve.get(&[a.min(b), a.max(b)]) {
                let (na, nb) = (triangles[t][k], triangles[t][(k + 1) % 3]);
                for &c in cs {
                    curve_edges.push(crate::CurveEdge { vertices: [na.min(nb), na.max(nb)], curve: c });
                }
            }
        }
    }
    curve_edges.sort_unstable_by_key(|c| (c.curve, c.vertices));
    curve_edges.dedup();
    let contact: HashSet<[u32; 2]> = mesh.contact_edges.iter().copied().collect();
    let mut contact_edges = Vec::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if contact.contains(&[a.min(b), a.max(b)]) {
                let (na, nb) = (triangles[t][k], triangles[t][(k + 1) % 3]);
                contact_edges.push([na.min(nb), na.max(nb)]);
            }
        }
    }
    contact_edges.sort_unstable();
    contact_edges.dedup();
    mesh.contact_edges = contact_edges;
    mesh.stats.d0_copies = vertices.len() - mesh.vertices.len().min(vertices.len());
    mesh.vertices = vertices;
    mesh.vertex_group = group;
    mesh.vertex_face = face;
    mesh.vertex_toward = toward;
    mesh.triangles = triangles;
    mesh.curve_edges = curve_edges;
    mesh.curve_d0 = d0.to_vec();
}
