//! Edges with their adjacent triangles, wings, and vertex neighbours.

use std::collections::HashMap;

/// An undirected edge and the triangles that use it (1: boundary, 2: manifold,
/// more: non-manifold — all legal).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Edge {
    /// The two vertex indices, smaller first.
    pub v: [u32; 2],
    /// Adjacent triangles, in increasing order.
    pub faces: Vec<u32>,
    /// For each adjacent triangle, its third vertex (the "wing"), same order.
    pub wings: Vec<u32>,
}

/// Adjacency of a triangle soup over shared vertex indices.
#[derive(Clone, Debug, Default)]
pub struct Adjacency {
    /// All edges, sorted by vertex pair.
    pub edges: Vec<Edge>,
    /// Per vertex, the vertices joined to it by an edge (sorted).
    pub neighbors: Vec<Vec<u32>>,
    /// Per vertex, the triangles using it (sorted).
    pub vertex_faces: Vec<Vec<u32>>,
    /// Per triangle `[a, b, c]`, the indices into `edges` of its edges
    /// `ab`, `bc`, `ca`.
    pub face_edges: Vec<[u32; 3]>,
}

impl Adjacency {
    /// Builds the adjacency of `triangles` over `nverts` vertices.
    pub fn build(nverts: usize, triangles: &[[u32; 3]]) -> Adjacency {
        let mut map: HashMap<[u32; 2], usize> = HashMap::new();
        let mut edges: Vec<Edge> = Vec::new();
        let mut neighbors = vec![Vec::new(); nverts];
        let mut vertex_faces = vec![Vec::new(); nverts];
        for (f, t) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b, w) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                let key = if a < b { [a, b] } else { [b, a] };
                let idx = *map.entry(key).or_insert_with(|| {
                    edges.push(Edge { v: key, faces: Vec::new(), wings: Vec::new() });
                    edges.len() - 1
                });
                edges[idx].faces.push(f as u32);
                edges[idx].wings.push(w);
                neighbors[a as usize].push(b);
                neighbors[b as usize].push(a);
                vertex_faces[a as usize].push(f as u32);
            }
        }
        for n in &mut neighbors {
            n.sort_unstable();
            n.dedup();
        }
        for n in &mut vertex_faces {
            n.sort_unstable();
            n.dedup();
        }
        edges.sort_by_key(|e| e.v);
        let face_edges = triangles
            .iter()
            .map(|t| {
                [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])].map(|(x, y)| {
                    let key = [x.min(y), x.max(y)];
                    edges.binary_search_by(|e| e.v.cmp(&key)).expect("every face edge is an edge") as u32
                })
            })
            .collect();
        Adjacency { edges, neighbors, vertex_faces, face_edges }
    }
}
