//! Curves into constrained Delaunay triangulations, one per face, that agree
//! on every scene edge.
//!
//! Each curve point is first put in its place on its face: a corner (a scene
//! vertex), a point of one of the face's edges (kept once per scene edge, by
//! its parameter along the edge, so both faces on the edge insert the same
//! point), or an interior point (merged with interior points nearer than the
//! snap tolerance). A face is then triangulated in its own 2D frame: the
//! corners and every point of its three edges joined by border constraints,
//! the curve segments added as constraints that split each other where they
//! cross. Triangles outside the border constraints (the slivers between a
//! border point rounded off the triangle's side and the convex hull) are
//! dropped by a flood fill from the outer face. Vertices are keyed by what
//! they are (scene vertex, edge point, face point), never by a float
//! comparison, so the mesh is watertight by construction wherever the input
//! is.

use crate::{CurveEdge, Mesh, MeshError, MeshOptions, MeshStats};
use glam::DVec3;
use penumbra_geom::{Mode, Predicates};
use penumbra_propagate::Curve;
use penumbra_scene::Scene;
use rayon::prelude::*;
use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation};
use std::collections::HashMap;

type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

/// What a mesh vertex is; the key that makes vertices of neighbouring faces
/// the same vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum Key {
    /// A scene vertex.
    Corner(u32),
    /// Point `k` of scene edge `e`'s sorted list.
    EdgePoint(u32, u32),
    /// An interior curve point of one face (its index in the face's list).
    Interior(u32, u32),
    /// A vertex the triangulation created (a crossing, a refinement point).
    Created(u32, u32),
}

/// A curve point placed on its face.
#[derive(Clone, Copy, Debug)]
enum Place {
    Corner(u32),
    /// Scene edge and parameter along it (from `v[0]` to `v[1]`).
    Edge(u32, f64),
    Interior(DVec3),
}

/// One face's triangulation, in local vertex numbers.
struct FaceMesh {
    vertices: Vec<(Key, DVec3)>,
    triangles: Vec<[u32; 3]>,
    curve_edges: Vec<([u32; 2], u32)>,
    stats: MeshStats,
}

/// The points of one scene edge: sorted parameters and their positions.
#[derive(Default, Clone)]
struct EdgePoints {
    t: Vec<f64>,
    p: Vec<DVec3>,
}

impl EdgePoints {
    /// The index of the point nearest parameter `t`.
    fn nearest(&self, t: f64) -> u32 {
        let i = self.t.partition_point(|&x| x < t);
        let best = [i.saturating_sub(1), i.min(self.t.len() - 1)]
            .into_iter()
            .min_by(|&a, &b| (self.t[a] - t).abs().total_cmp(&(self.t[b] - t).abs()))
            .expect("an edge point list is not empty when looked up");
        best as u32
    }
}

/// An orthonormal frame of a face's plane: 2D coordinates counter-clockwise
/// seen from the face's front.
#[derive(Clone, Copy)]
struct Frame {
    o: DVec3,
    u: DVec3,
    w: DVec3,
}

impl Frame {
    fn of(t: [DVec3; 3]) -> Frame {
        let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        let u = (t[1] - t[0]).normalize();
        Frame { o: t[0], u, w: n.cross(u) }
    }
    fn to2d(&self, p: DVec3) -> Point2<f64> {
        let d = p - self.o;
        Point2::new(d.dot(self.u), d.dot(self.w))
    }
    fn to3d(&self, p: Point2<f64>) -> DVec3 {
        self.o + p.x * self.u + p.y * self.w
    }
}

/// Where `x` lies on face `f`: a corner or edge within `snap`, else inside.
fn place(scene: &Scene, f: u32, x: DVec3, snap: f64) -> Place {
    let ids = scene.triangles[f as usize];
    for &v in &ids {
        if scene.vertices[v as usize].distance(x) <= snap {
            return Place::Corner(v);
        }
    }
    for &e in &scene.adjacency.face_edges[f as usize] {
        let ev = scene.adjacency.edges[e as usize].v;
        let (p, q) = (scene.vertices[ev[0] as usize], scene.vertices[ev[1] as usize]);
        let d = q - p;
        let t = (x - p).dot(d) / d.length_squared();
        if t > 0.0 && t < 1.0 && (p + t * d).distance(x) <= snap {
            return Place::Edge(e, t);
        }
    }
    Place::Interior(x)
}

/// The curve as points on its face: segments exactly, conic arcs flattened
/// within `tol`, the ends always the curve's own end points.
fn curve_points(c: &Curve, tol: f64) -> Vec<DVec3> {
    match &c.arc {
        Some(arc) => {
            let mut pts = arc.polyline(c.u[0], c.u[1], tol, 257);
            let n = pts.len();
            pts[0] = c.points[0];
            pts[n - 1] = c.points[1];
            pts
        }
        None => c.points.to_vec(),
    }
}

/// Union–find root.
fn root(p: &mut [u32], mut i: u32) -> u32 {
    while p[i as usize] != i {
        p[i as usize] = p[p[i as usize] as usize];
        i = p[i as usize];
    }
    i
}

/// Groups of faces that share vertices: edge-connected faces that are
/// exactly coplanar and consistently oriented (they traverse their common
/// edge in opposite directions). Returns per face its group, and per group
/// its unit normal.
fn plane_groups(scene: &Scene) -> (Vec<u32>, Vec<DVec3>) {
    let pred = Predicates::new(Mode::Fast);
    let n = scene.triangles.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for e in &scene.adjacency.edges {
        if e.faces.len() != 2 {
            continue;
        }
        let (f, g) = (e.faces[0], e.faces[1]);
        let [a, b, c] = scene.triangle(f);
        if !pred.orient3d(a, b, c, scene.vertices[e.wings[1] as usize]).is_zero() {
            continue;
        }
        // Direction of the edge in each face: opposite when consistently oriented.
        let dir = |t: u32| {
            let ids = scene.triangles[t as usize];
            (0..3).any(|k| ids[k] == e.v[0] && ids[(k + 1) % 3] == e.v[1])
        };
        if dir(f) == dir(g) {
            continue;
        }
        let (rf, rg) = (root(&mut parent, f), root(&mut parent, g));
        if rf != rg {
            parent[rf.max(rg) as usize] = rf.min(rg);
        }
    }
    let mut group = vec![0u32; n];
    let mut normals = Vec::new();
    let mut id_of_root: HashMap<u32, u32> = HashMap::new();
    for f in 0..n as u32 {
        let r = root(&mut parent, f);
        let id = *id_of_root.entry(r).or_insert_with(|| {
            let [a, b, c] = scene.triangle(r);
            normals.push((b - a).cross(c - a).normalize());
            (normals.len() - 1) as u32
        });
        group[f as usize] = id;
    }
    (group, normals)
}

/// Builds the discontinuity mesh of every face of `scene` from `curves` (a
/// run's curves over the same scene).
pub fn build_mesh(scene: &Scene, curves: &[Curve], opt: &MeshOptions) -> Result<Mesh, MeshError> {
    opt.check()?;
    let nf = scene.triangles.len();
    let (lo, hi) = scene.bounds();
    let diag = (hi - lo).length();
    let snap = opt.snap_tolerance * diag;
    let arc_tol = opt.arc_tolerance * diag;

    // Every curve point placed on its face; per face its segments.
    let stats = MeshStats::default();
    let mut edge_params: Vec<Vec<f64>> = vec![Vec::new(); scene.adjacency.edges.len()];
    let mut segments: Vec<Vec<(Place, Place, u32)>> = vec![Vec::new(); nf];
    for (ci, c) in curves.iter().enumerate() {
        if c.face as usize >= nf {
            return Err(MeshError::CurveFace { curve: ci, face: c.face, faces: nf });
        }
        let pts = curve_points(c, arc_tol);
        if let Some(p) = pts.iter().find(|p| !p.is_finite()) {
            return Err(MeshError::NonFinite { face: c.face, point: p.to_array() });
        }
        let places: Vec<Place> = pts
            .iter()
            .map(|&p| {
                let pl = place(scene, c.face, p, snap);
                if let Place::Edge(e, t) = pl {
                    edge_params[e as usize].push(t);
                }
                pl
            })
            .collect();
        for w in places.windows(2) {
            segments[c.face as usize].push((w[0], w[1], ci as u32));
        }
    }
    // Refinement splits every scene edge evenly, once for both its faces.
    if let Some(h) = opt.max_edge.map(|m| m * diag) {
        for (e, list) in edge_params.iter_mut().enumerate() {
            let v = scene.adjacency.edges[e].v;
            let len = scene.vertices[v[0] as usize].distance(scene.vertices[v[1] as usize]);
            let n = (len / h).ceil() as usize;
            list.extend((1..n).map(|k| k as f64 / n as f64));
        }
    }
    // Per scene edge: its points sorted, nearer than `snap` merged.
    let edge_points: Vec<EdgePoints> = edge_params
        .into_iter()
        .enumerate()
        .map(|(e, mut ts)| {
            ts.sort_by(f64::total_cmp);
            let v = scene.adjacency.edges[e].v;
            let (p, q) = (scene.vertices[v[0] as usize], scene.vertices[v[1] as usize]);
            let len = p.distance(q);
            let mut out = EdgePoints::default();
            for t in ts {
                if out.t.last().is_none_or(|&l| (t - l) * len > snap) {
                    out.t.push(t);
                    out.p.push(p + t * (q - p));
                }
            }
            out
        })
        .collect();

    let (group, group_normals) = plane_groups(scene);
    let faces: Vec<Result<FaceMesh, MeshError>> = (0..nf as u32)
        .into_par_iter()
        .map(|f| {
            let on_edges =
                scene.adjacency.face_edges[f as usize].iter().any(|&e| !edge_points[e as usize].t.is_empty());
            if segments[f as usize].is_empty() && !on_edges {
                let ids = scene.triangles[f as usize];
                return Ok(FaceMesh {
                    vertices: ids.iter().map(|&v| (Key::Corner(v), scene.vertices[v as usize])).collect(),
                    triangles: vec![[0, 1, 2]],
                    curve_edges: Vec::new(),
                    stats: MeshStats::default(),
                });
            }
            triangulate_face(scene, f, &segments[f as usize], &edge_points, snap, opt, diag)
        })
        .collect();

    // Global vertices: one per (plane group, key).
    let mut mesh = Mesh {
        vertices: Vec::new(),
        vertex_group: Vec::new(),
        vertex_face: Vec::new(),
        group_normals,
        triangles: Vec::new(),
        triangle_face: Vec::new(),
        source_face: Vec::new(),
        curve_edges: Vec::new(),
        curves: curves.to_vec(),
        stats,
    };
    let mut index: HashMap<(u32, Key), u32> = HashMap::new();
    for (f, fm) in faces.into_iter().enumerate() {
        let fm = fm?;
        let g = group[f];
        let ids: Vec<u32> = fm
            .vertices
            .iter()
            .map(|&(k, p)| {
                *index.entry((g, k)).or_insert_with(|| {
                    mesh.vertices.push(p);
                    mesh.vertex_group.push(g);
                    mesh.vertex_face.push(f as u32);
                    (mesh.vertices.len() - 1) as u32
                })
            })
            .collect();
        for t in fm.triangles {
            mesh.triangles.push(t.map(|i| ids[i as usize]));
            mesh.triangle_face.push(f as u32);
            mesh.source_face.push(scene.source_faces[f]);
        }
        for (e, c) in fm.curve_edges {
            let [a, b] = e.map(|i| ids[i as usize]);
            mesh.curve_edges.push(CurveEdge { vertices: [a.min(b), a.max(b)], curve: c });
        }
        let s = &mut mesh.stats;
        let fs = fm.stats;
        s.faces_with_curves += fs.faces_with_curves;
        s.faces_with_edge_points += fs.faces_with_edge_points;
        s.segments += fs.segments;
        s.crossings += fs.crossings;
        s.refinement_vertices += fs.refinement_vertices;
        s.snapped += fs.snapped;
        s.border_splits += fs.border_splits;
        s.untraced += fs.untraced;
    }
    mesh.curve_edges.sort_unstable_by_key(|c| (c.curve, c.vertices));
    mesh.curve_edges.dedup();
    Ok(mesh)
}

/// The constrained triangulation of one face.
fn triangulate_face(
    scene: &Scene,
    f: u32,
    segments: &[(Place, Place, u32)],
    edge_points: &[EdgePoints],
    snap: f64,
    opt: &MeshOptions,
    diag: f64,
) -> Result<FaceMesh, MeshError> {
    let ids = scene.triangles[f as usize];
    let frame = Frame::of(scene.triangle(f));
    let mut cdt = Cdt::new();
    let mut stats = MeshStats {
        faces_with_curves: usize::from(!segments.is_empty()),
        faces_with_edge_points: usize::from(segments.is_empty()),
        ..MeshStats::default()
    };
    // Per spade vertex index: what it is and where (the first point inserted
    // at a 2D position keeps it).
    let mut keys: Vec<Option<(Key, DVec3)>> = Vec::new();
    let insert = |cdt: &mut Cdt, keys: &mut Vec<Option<(Key, DVec3)>>, key: Key, p: DVec3| {
        let h = cdt.insert(frame.to2d(p)).map_err(|_| MeshError::NonFinite { face: f, point: p.to_array() })?;
        if keys.len() <= h.index() {
            keys.resize(h.index() + 1, None);
        }
        keys[h.index()].get_or_insert((key, p));
        Ok::<FixedVertexHandle, MeshError>(h)
    };
    // The border: each side from its first corner to its second, through
    // the scene edge's points in order.
    let mut corner = HashMap::new();
    for &v in &ids {
        corner.insert(v, insert(&mut cdt, &mut keys, Key::Corner(v), scene.vertices[v as usize])?);
    }
    let mut edge_handles: HashMap<u32, Vec<FixedVertexHandle>> = HashMap::new();
    for (k, &e) in scene.adjacency.face_edges[f as usize].iter().enumerate() {
        let (a, b) = (ids[k], ids[(k + 1) % 3]);
        let pts = &edge_points[e as usize];
        let mut hs = Vec::with_capacity(pts.t.len());
        for (i, p) in pts.p.iter().enumerate() {
            hs.push(insert(&mut cdt, &mut keys, Key::EdgePoint(e, i as u32), *p)?);
        }
        let mut chain = vec![corner[&a]];
        if scene.adjacency.edges[e as usize].v[0] == a {
            chain.extend(hs.iter().copied());
        } else {
            chain.extend(hs.iter().rev().copied());
        }
        chain.push(corner[&b]);
        for w in chain.windows(2) {
            if w[0] != w[1] {
                let made = cdt.add_constraint_and_split(w[0], w[1], |p| p);
                stats.border_splits += made.len().saturating_sub(1);
            }
        }
        edge_handles.insert(e, hs);
    }
    // Interior points, nearer than `snap` merged.
    let mut interior: Vec<DVec3> = Vec::new();
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    let cell = |p: DVec3| (p / snap).floor().as_i64vec3().to_array();
    let mut handle_of = |cdt: &mut Cdt, keys: &mut Vec<Option<(Key, DVec3)>>, pl: Place, stats: &mut MeshStats| {
        Ok::<FixedVertexHandle, MeshError>(match pl {
            Place::Corner(v) => corner[&v],
            Place::Edge(e, t) => edge_handles[&e][edge_points[e as usize].nearest(t) as usize],
            Place::Interior(p) => {
                let c = cell(p);
                let mut found = None;
                'search: for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            if let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                                for &i in list {
                                    if interior[i as usize].distance(p) <= snap {
                                        found = Some(i);
                                        break 'search;
                                    }
                                }
                            }
                        }
                    }
                }
                let i = match found {
                    Some(i) => {
                        stats.snapped += usize::from(interior[i as usize] != p);
                        i
                    }
                    None => {
                        interior.push(p);
                        grid.entry(c).or_default().push((interior.len() - 1) as u32);
                        (interior.len() - 1) as u32
                    }
                };
                insert(cdt, keys, Key::Interior(f, i), interior[i as usize])?
            }
        })
    };
    let mut pieces: Vec<(FixedVertexHandle, FixedVertexHandle, u32)> = Vec::new();
    for &(a, b, c) in segments {
        let ha = handle_of(&mut cdt, &mut keys, a, &mut stats)?;
        let hb = handle_of(&mut cdt, &mut keys, b, &mut stats)?;
        if ha == hb {
            continue;
        }
        stats.segments += 1;
        let n0 = cdt.num_vertices();
        for e in cdt.add_constraint_and_split(ha, hb, |p| p) {
            let e = cdt.directed_edge(e);
            pieces.push((e.from().fix(), e.to().fix(), c));
        }
        stats.crossings += cdt.num_vertices() - n0;
    }
    if let Some(m) = opt.max_edge {
        let h = m * diag;
        let n0 = cdt.num_vertices();
        let params = RefinementParameters::<f64>::new()
            .with_max_allowed_area(0.5 * h * h * 3f64.sqrt() / 2.0)
            .with_angle_limit(spade::AngleLimit::from_deg(opt.min_angle_deg))
            .keep_constraint_edges()
            .exclude_outer_faces(true)
            .with_max_additional_vertices(1 << 20);
        cdt.refine(params);
        stats.refinement_vertices += cdt.num_vertices() - n0;
    }
    // Faces outside the border constraints: reached from the outer face
    // without crossing a constraint.
    let mut outside = vec![false; cdt.num_all_faces()];
    let mut stack = Vec::new();
    for e in cdt.directed_edges() {
        if e.face().is_outer() && !e.is_constraint_edge() {
            let inner = e.rev().face();
            if !inner.is_outer() && !outside[inner.fix().index()] {
                outside[inner.fix().index()] = true;
                stack.push(inner.fix());
            }
        }
    }
    while let Some(fh) = stack.pop() {
        let Some(face) = cdt.face(fh).as_inner() else { continue };
        for e in face.adjacent_edges() {
            if e.is_constraint_edge() {
                continue;
            }
            let nb = e.rev().face();
            if !nb.is_outer() && !outside[nb.fix().index()] {
                outside[nb.fix().index()] = true;
                stack.push(nb.fix());
            }
        }
    }
    // Local vertices: every spade vertex (created ones unprojected).
    keys.resize(cdt.num_vertices(), None);
    let vertices: Vec<(Key, DVec3)> = cdt
        .vertices()
        .map(|v| {
            let i = v.fix().index();
            keys[i].unwrap_or_else(|| (Key::Created(f, i as u32), frame.to3d(v.position())))
        })
        .collect();
    let triangles: Vec<[u32; 3]> = cdt
        .inner_faces()
        .filter(|fc| !outside[fc.fix().index()])
        .map(|fc| fc.vertices().map(|v| v.fix().index() as u32))
        .collect();
    // Each constraint piece as mesh edges: itself, or the chain of
    // constraint edges later crossings split it into.
    let mut curve_edges = Vec::new();
    for (a, b, c) in pieces {
        match trace(&cdt, a, b) {
            Some(chain) => {
                for w in chain.windows(2) {
                    curve_edges.push(([w[0].index() as u32, w[1].index() as u32], c));
                }
            }
            None => stats.untraced += 1,
        }
    }
    Ok(FaceMesh { vertices, triangles, curve_edges, stats })
}

/// The vertices of the constraint edges from `a` to `b` along the segment
/// `ab` (each step the constraint edge out of the current vertex that heads
/// most nearly towards `b`).
fn trace(cdt: &Cdt, a: FixedVertexHandle, b: FixedVertexHandle) -> Option<Vec<FixedVertexHandle>> {
    let pb = cdt.vertex(b).position();
    let mut chain = vec![a];
    let mut cur = a;
    while cur != b {
        let pc = cdt.vertex(cur).position();
        let (dx, dy) = (pb.x - pc.x, pb.y - pc.y);
        let len = dx.hypot(dy);
        let next = cdt
            .vertex(cur)
            .out_edges()
            .filter(|e| e.is_constraint_edge())
            .map(|e| {
                let q = e.to().position();
                let (ex, ey) = (q.x - pc.x, q.y - pc.y);
                let el = ex.hypot(ey);
                ((ex * dx + ey * dy) / (el * len), el, e.to().fix())
            })
            .filter(|&(cos, el, _)| cos > 1.0 - 1e-9 && el <= len * (1.0 + 1e-9))
            .max_by(|x, y| x.0.total_cmp(&y.0))?;
        cur = next.2;
        chain.push(cur);
        if chain.len() > cdt.num_vertices() {
            return None;
        }
    }
    Some(chain)
}
