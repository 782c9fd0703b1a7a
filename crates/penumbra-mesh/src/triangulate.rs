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

use crate::{CurveEdge, Mesh, MeshError, MeshOptions, MeshStats, seg_dist, uf_root};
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

/// The tag of a contact segment among a face's curve segments.
const CONTACT: u32 = u32::MAX;

/// Every (face, segment) where other geometry touches the face: a scene edge
/// lying in the face's plane (within `snap`) and crossing its interior, the
/// edge not lying wholly among faces of that plane (a box's bottom edges on
/// the floor count; the diagonal of its bottom face, between two faces in
/// the floor's plane, does not); and the segment where another face passes
/// through it. Faces are looked up through a uniform grid of their bounding
/// boxes.
fn contacts(scene: &Scene, snap: f64) -> Vec<(u32, DVec3, DVec3)> {
    let nf = scene.triangles.len();
    if nf == 0 {
        return Vec::new();
    }
    let (lo, hi) = scene.bounds();
    let res = ((nf as f64).cbrt() * 2.0).clamp(1.0, 128.0) as i64;
    let size = (hi - lo).max(DVec3::splat(1e-300)) / res as f64;
    let cell =
        |p: DVec3| ((p - lo) / size).floor().as_i64vec3().clamp(glam::I64Vec3::ZERO, glam::I64Vec3::splat(res - 1));
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for f in 0..nf as u32 {
        let [a, b, c] = scene.triangle(f);
        let (l, h) = (cell(a.min(b).min(c) - snap), cell(a.max(b).max(c) + snap));
        for x in l.x..=h.x {
            for y in l.y..=h.y {
                for z in l.z..=h.z {
                    grid.entry([x, y, z]).or_default().push(f);
                }
            }
        }
    }
    let in_plane = |f: u32, p: DVec3| {
        let [a, b, c] = scene.triangle(f);
        (b - a).cross(c - a).normalize().dot(p - a).abs() <= snap
    };
    // Only faces that can be lit (some light vertex in front) get D0 lines:
    // the others are dark on their front anyway, and stay unsubdivided.
    let lit = |f: u32| {
        let [a, b, c] = scene.triangle(f);
        let n = (b - a).cross(c - a);
        scene.light.vertices().iter().any(|&l| n.dot(l - a) > 0.0)
    };
    let mut out: Vec<(u32, DVec3, DVec3)> = scene
        .adjacency
        .edges
        .par_iter()
        .flat_map_iter(|e| {
            let (p, q) = (scene.vertices[e.v[0] as usize], scene.vertices[e.v[1] as usize]);
            let (l, h) = (cell(p.min(q) - snap), cell(p.max(q) + snap));
            let mut cands = Vec::new();
            for x in l.x..=h.x {
                for y in l.y..=h.y {
                    for z in l.z..=h.z {
                        cands.extend(grid.get(&[x, y, z]).into_iter().flatten().copied());
                    }
                }
            }
            cands.sort_unstable();
            cands.dedup();
            let mut found = Vec::new();
            for f in cands {
                if e.faces.contains(&f) || !in_plane(f, p) || !in_plane(f, q) || !lit(f) {
                    continue;
                }
                if e.wings.iter().all(|&w| in_plane(f, scene.vertices[w as usize])) {
                    continue;
                }
                let tri = scene.triangle(f);
                for piece in clip_to_face(&[p, q], tri, snap) {
                    let (a, b) = (piece[0], piece[piece.len() - 1]);
                    // Not along the face's own border.
                    let mid = 0.5 * (a + b);
                    let on_border = (0..3).any(|k| seg_dist(mid, tri[k], tri[(k + 1) % 3]) <= snap);
                    if a.distance(b) > 2.0 * snap && !on_border {
                        found.push((f, a, b));
                    }
                }
            }
            found
        })
        .collect();
    // Faces that pass through each other (interpenetrating objects): the
    // segment where they cross, in both.
    let crossings: Vec<(u32, DVec3, DVec3)> = (0..nf as u32)
        .into_par_iter()
        .flat_map_iter(|f| {
            let [a, b, c] = scene.triangle(f);
            let (l, h) = (cell(a.min(b).min(c) - snap), cell(a.max(b).max(c) + snap));
            let mut cands = Vec::new();
            for x in l.x..=h.x {
                for y in l.y..=h.y {
                    for z in l.z..=h.z {
                        cands.extend(grid.get(&[x, y, z]).into_iter().flatten().copied().filter(|&g| g > f));
                    }
                }
            }
            cands.sort_unstable();
            cands.dedup();
            let mut found = Vec::new();
            for g in cands {
                if let Some((p, q)) = triangles_cross(scene.triangle(f), scene.triangle(g), snap) {
                    for h in [f, g] {
                        if lit(h) {
                            found.push((h, p, q));
                        }
                    }
                }
            }
            found
        })
        .collect();
    out.extend(crossings);
    out.sort_by(|x, y| {
        x.0.cmp(&y.0).then(x.1.to_array().partial_cmp(&y.1.to_array()).unwrap_or(std::cmp::Ordering::Equal))
    });
    out
}

/// The segment where triangles `t` and `u` pass through each other: each
/// has vertices strictly on both sides (beyond `snap`) of the other's plane,
/// and the two cuts overlap along the planes' common line by more than
/// `2 snap`.
fn triangles_cross(t: [DVec3; 3], u: [DVec3; 3], snap: f64) -> Option<(DVec3, DVec3)> {
    // The part of triangle `a` on the plane of `b`: the segment between the
    // points where its edges cross it.
    let cut = |a: [DVec3; 3], b: [DVec3; 3]| -> Option<(DVec3, DVec3)> {
        let n = (b[1] - b[0]).cross(b[2] - b[0]).normalize();
        let d = a.map(|p| n.dot(p - b[0]));
        if !(d.iter().any(|&x| x > snap) && d.iter().any(|&x| x < -snap)) {
            return None;
        }
        let mut pts = Vec::with_capacity(2);
        for k in 0..3 {
            let (p, q, dp, dq) = (a[k], a[(k + 1) % 3], d[k], d[(k + 1) % 3]);
            if dp.abs() <= snap && !pts.iter().any(|x: &DVec3| x.distance(p) <= snap) {
                pts.push(p);
            } else if (dp > snap && dq < -snap) || (dp < -snap && dq > snap) {
                pts.push(p + (q - p) * (dp / (dp - dq)));
            }
        }
        (pts.len() == 2).then(|| (pts[0], pts[1]))
    };
    let (p0, p1) = cut(t, u)?;
    let (q0, q1) = cut(u, t)?;
    // Overlap along the common line.
    let dir = (p1 - p0).try_normalize()?;
    let s = |x: DVec3| dir.dot(x - p0);
    let (a0, a1) = (0.0f64, s(p1));
    let (b0, b1) = (s(q0).min(s(q1)), s(q0).max(s(q1)));
    let (lo, hi) = (a0.max(b0), a1.min(b1));
    (hi - lo > 2.0 * snap).then(|| (p0 + dir * lo, p0 + dir * hi))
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

/// The parts of polyline `pts` (in the plane of triangle `t`) within `snap / 2`
/// of the triangle: a curve computed a little past the edge it ends on (an
/// EEE end located to its parameter tolerance) is cut at that edge.
fn clip_to_face(pts: &[DVec3], t: [DVec3; 3], snap: f64) -> Vec<Vec<DVec3>> {
    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
    // Signed distance inside each side, in the face's plane.
    let side = |k: usize, x: DVec3| {
        let (p, q) = (t[k], t[(k + 1) % 3]);
        n.cross(q - p).normalize().dot(x - p) + 0.5 * snap
    };
    let mut pieces: Vec<Vec<DVec3>> = Vec::new();
    let mut cur: Vec<DVec3> = Vec::new();
    for w in pts.windows(2) {
        let (p, q) = (w[0], w[1]);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for k in 0..3 {
            let (dp, dq) = (side(k, p), side(k, q));
            if dp < 0.0 && dq < 0.0 {
                t0 = 1.0;
                t1 = 0.0;
                break;
            }
            if dp < 0.0 {
                t0 = t0.max(dp / (dp - dq));
            } else if dq < 0.0 {
                t1 = t1.min(dp / (dp - dq));
            }
        }
        if t0 > t1 {
            if cur.len() >= 2 {
                pieces.push(std::mem::take(&mut cur));
            }
            cur.clear();
            continue;
        }
        let (a, b) = (if t0 > 0.0 { p.lerp(q, t0) } else { p }, if t1 < 1.0 { p.lerp(q, t1) } else { q });
        if cur.last() != Some(&a) {
            if cur.len() >= 2 {
                pieces.push(std::mem::take(&mut cur));
            }
            cur = vec![a];
        }
        cur.push(b);
        if t1 < 1.0 {
            pieces.push(std::mem::take(&mut cur));
        }
    }
    if cur.len() >= 2 {
        pieces.push(cur);
    }
    pieces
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
        let (rf, rg) = (uf_root(&mut parent, f), uf_root(&mut parent, g));
        if rf != rg {
            parent[rf.max(rg) as usize] = rf.min(rg);
        }
    }
    let mut group = vec![0u32; n];
    let mut normals = Vec::new();
    let mut id_of_root: HashMap<u32, u32> = HashMap::new();
    for f in 0..n as u32 {
        let r = uf_root(&mut parent, f);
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
    // A polyline on face `f`, cut to the face, as placed segments tagged
    // `tag`; its points on scene edges join those edges' lists.
    let add_polyline = |f: u32,
                        pts: &[DVec3],
                        tag: u32,
                        edge_params: &mut Vec<Vec<f64>>,
                        segments: &mut Vec<Vec<(Place, Place, u32)>>| {
        for piece in clip_to_face(pts, scene.triangle(f), snap) {
            let places: Vec<Place> = piece
                .iter()
                .map(|&p| {
                    let pl = place(scene, f, p, snap);
                    if let Place::Edge(e, t) = pl {
                        edge_params[e as usize].push(t);
                    }
                    pl
                })
                .collect();
            segments[f as usize].extend(places.windows(2).map(|w| (w[0], w[1], tag)));
        }
    };
    for (ci, c) in curves.iter().enumerate() {
        if c.face as usize >= nf {
            return Err(MeshError::CurveFace { curve: ci, face: c.face, faces: nf });
        }
        let pts = curve_points(c, arc_tol);
        if let Some(p) = pts.iter().find(|p| !p.is_finite()) {
            return Err(MeshError::NonFinite { face: c.face, point: p.to_array() });
        }
        add_polyline(c.face, &pts, ci as u32, &mut edge_params, &mut segments);
    }
    // Where other geometry touches a face (an edge of it lying in the face's
    // plane and crossing its interior, as a box's bottom edges on the floor),
    // the irradiance jumps: those lines are D0 constraints too.
    for (f, a, b) in contacts(scene, snap) {
        add_polyline(f, &[a, b], CONTACT, &mut edge_params, &mut segments);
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
        vertex_toward: Vec::new(),
        group_normals,
        triangles: Vec::new(),
        triangle_face: Vec::new(),
        source_face: Vec::new(),
        source_object: Vec::new(),
        object_names: scene.object_names.clone(),
        curve_edges: Vec::new(),
        curves: curves.to_vec(),
        curve_d0: Vec::new(),
        contact_edges: Vec::new(),
        snap,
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
            mesh.source_object.push(scene.objects[f]);
        }
        for (e, c) in fm.curve_edges {
            let [a, b] = e.map(|i| ids[i as usize]);
            if c == CONTACT {
                mesh.contact_edges.push([a.min(b), a.max(b)]);
            } else {
                mesh.curve_edges.push(CurveEdge { vertices: [a.min(b), a.max(b)], curve: c });
            }
        }
        mesh.stats.add(&fm.stats);
    }
    mesh.curve_edges.sort_unstable_by_key(|c| (c.curve, c.vertices));
    mesh.curve_edges.dedup();
    mesh.contact_edges.sort_unstable();
    mesh.contact_edges.dedup();
    let d0 = crate::d0::d0_curves(scene, curves, snap);
    crate::d0::split(&mut mesh, &d0);
    Ok(mesh)
}

/// A point of one face's arrangement: what it is (`None` for a crossing the
/// arrangement created), where in 3D, and where in the face's frame.
#[derive(Clone, Copy)]
struct Pt {
    key: Option<Key>,
    p3: DVec3,
    p2: [f64; 2],
}

/// A segment of one face's arrangement between two of its points: a piece
/// of the border, or of one or more curves.
#[derive(Clone)]
struct Seg {
    a: u32,
    b: u32,
    border: bool,
    curves: Vec<u32>,
}

/// The points of a face, merged closer than `snap` through a grid of cells
/// of that size.
struct Points {
    pts: Vec<Pt>,
    grid: HashMap<[i64; 2], Vec<u32>>,
    cell: f64,
    snap: f64,
}

impl Points {
    fn cell_of(&self, q: [f64; 2]) -> [i64; 2] {
        [(q[0] / self.cell).floor() as i64, (q[1] / self.cell).floor() as i64]
    }
    /// A point at `q`: an existing one within `snap` if `merge`, else new.
    fn add(&mut self, pt: Pt, merge: bool) -> (u32, bool) {
        let c = self.cell_of(pt.p2);
        if merge {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for &i in self.grid.get(&[c[0] + dx, c[1] + dy]).into_iter().flatten() {
                        let o = self.pts[i as usize].p2;
                        if (o[0] - pt.p2[0]).hypot(o[1] - pt.p2[1]) <= self.snap {
                            return (i, false);
                        }
                    }
                }
            }
        }
        self.pts.push(pt);
        let i = (self.pts.len() - 1) as u32;
        self.grid.entry(c).or_default().push(i);
        (i, true)
    }
}

/// The length of `b − a`: `orient(a, b, c)` over it is `c`'s distance from the line.
fn orient_len(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let co = |p: [f64; 2]| robust::Coord { x: p[0], y: p[1] };
    robust::orient2d(co(a), co(b), co(c))
}

/// Resolves the arrangement of `segs`: splits segments where they cross
/// (creating the crossing point, merged with any point within `snap`) and
/// where a point lies within `snap` of a segment's interior, until no two
/// segments cross properly and no point lies on a segment's interior (or a
/// round limit is reached; what still crosses is left to the triangulation's
/// check). Returns the segments, deduplicated, and counts.
fn resolve_arrangement(points: &mut Points, mut segs: Vec<Seg>, stats: &mut MeshStats) -> Vec<Seg> {
    let snap = points.snap;

    for _round in 0..8 {
        let mut splits: Vec<Vec<(f64, u32)>> = vec![Vec::new(); segs.len()];
        // Proper crossings, by a sweep over the segments' x ranges.
        let bbox = |s: &Seg, pts: &[Pt]| {
            let (p, q) = (pts[s.a as usize].p2, pts[s.b as usize].p2);
            [p[0].min(q[0]), p[0].max(q[0]), p[1].min(q[1]), p[1].max(q[1])]
        };
        let boxes: Vec<[f64; 4]> = segs.iter().map(|s| bbox(s, &points.pts)).collect();
        let mut order: Vec<usize> = (0..segs.len()).collect();
        order.sort_by(|&i, &j| boxes[i][0].total_cmp(&boxes[j][0]));
        for (k, &i) in order.iter().enumerate() {
            for &j in &order[k + 1..] {
                if boxes[j][0] > boxes[i][1] {
                    break;
                }
                if boxes[j][2] > boxes[i][3] || boxes[j][3] < boxes[i][2] {
                    continue;
                }
                let (si, sj) = (&segs[i], &segs[j]);
                if si.a == sj.a || si.a == sj.b || si.b == sj.a || si.b == sj.b {
                    continue;
                }
                let p = |v: u32| points.pts[v as usize].p2;
                let (a, b, c, d) = (p(si.a), p(si.b), p(sj.a), p(sj.b));
                let (o1, o2) = (orient(a, b, c), orient(a, b, d));
                let (o3, o4) = (orient(c, d, a), orient(c, d, b));
                if !(o1 * o2 < 0.0 && o3 * o4 < 0.0) {
                    continue;
                }
                // Collinear overlapping segments (both ends of one within the
                // snap distance of the other's line; computed points are
                // rarely exactly collinear, so the signs can look like a
                // crossing) do not cross: their overlap is resolved by the
                // end points lying on each other, below. A "crossing" found
                // here would sit at an arbitrary point of one of them.
                let (lab, lcd) = (orient_len(a, b), orient_len(c, d));
                let near = |o: f64, l: f64| o.abs() <= snap * l;
                if (near(o1, lab) && near(o2, lab)) || (near(o3, lcd) && near(o4, lcd)) {
                    continue;
                }
                let ti = o3 / (o3 - o4);
                let tj = o1 / (o1 - o2);
                let q = [a[0] + ti * (b[0] - a[0]), a[1] + ti * (b[1] - a[1])];
                let p3 = |v: u32| points.pts[v as usize].p3;
                let x3 = p3(si.a).lerp(p3(si.b), ti);
                let (id, created) = points.add(Pt { key: None, p3: x3, p2: q }, true);
                stats.crossings += usize::from(created);
                splits[i].push((ti, id));
                splits[j].push((tj, id));
            }
        }
        // Points on (within `snap` of) a segment's interior.
        let mut by_x: Vec<u32> = (0..points.pts.len() as u32).collect();
        by_x.sort_by(|&i, &j| points.pts[i as usize].p2[0].total_cmp(&points.pts[j as usize].p2[0]));
        let xs: Vec<f64> = by_x.iter().map(|&i| points.pts[i as usize].p2[0]).collect();
        for (i, s) in segs.iter().enumerate() {
            let bx = boxes[i];
            let (a, b) = (points.pts[s.a as usize].p2, points.pts[s.b as usize].p2);
            let d = [b[0] - a[0], b[1] - a[1]];
            let l2 = d[0] * d[0] + d[1] * d[1];
            if l2 == 0.0 {
                continue;
            }
            let lo = xs.partition_point(|&x| x < bx[0] - snap);
            let hi = xs.partition_point(|&x| x <= bx[1] + snap);
            for &v in &by_x[lo..hi] {
                if v == s.a || v == s.b {
                    continue;
                }
                let q = points.pts[v as usize].p2;
                if q[1] < bx[2] - snap || q[1] > bx[3] + snap {
                    continue;
                }
                let t = ((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / l2;
                if t <= 0.0 || t >= 1.0 {
                    continue;
                }
                let f = [a[0] + t * d[0] - q[0], a[1] + t * d[1] - q[1]];
                if f[0].hypot(f[1]) <= snap {
                    splits[i].push((t, v));
                }
            }
        }
        if splits.iter().all(Vec::is_empty) {
            break;
        }
        let mut out: Vec<Seg> = Vec::with_capacity(segs.len());
        for (s, mut sp) in segs.into_iter().zip(splits) {
            if sp.is_empty() {
                out.push(s);
                continue;
            }
            sp.sort_by(|x, y| x.0.total_cmp(&y.0));
            if s.border {
                stats.border_splits += sp
                    .iter()
                    .filter(|&&(_, v)| points.pts[v as usize].key.is_none_or(|k| matches!(k, Key::Interior(..))))
                    .count();
            }
            let mut prev = s.a;
            for v in sp.into_iter().map(|x| x.1).chain([s.b]) {
                if v != prev && v != s.a {
                    out.push(Seg { a: prev, b: v, border: s.border, curves: s.curves.clone() });
                    prev = v;
                }
            }
        }
        segs = dedup_segments(out);
    }
    segs
}

/// Segments with the same two end points merged into one (border if either
/// is, carrying every curve on either).
fn dedup_segments(mut segs: Vec<Seg>) -> Vec<Seg> {
    segs.sort_by_key(|s| (s.a.min(s.b), s.a.max(s.b), !s.border));
    let mut out: Vec<Seg> = Vec::with_capacity(segs.len());
    for s in segs {
        if s.a == s.b {
            continue;
        }
        match out.last_mut() {
            Some(l) if (l.a.min(l.b), l.a.max(l.b)) == (s.a.min(s.b), s.a.max(s.b)) => {
                l.border |= s.border;
                l.curves.extend(s.curves);
            }
            _ => out.push(s),
        }
    }
    for s in &mut out {
        s.curves.sort_unstable();
        s.curves.dedup();
    }
    out
}

/// The constrained triangulation of one face; a fan around the centroid of
/// its border points (its curves left out, counted) if the triangulation
/// cannot be built.
fn triangulate_face(
    scene: &Scene,
    f: u32,
    segments: &[(Place, Place, u32)],
    edge_points: &[EdgePoints],
    snap: f64,
    opt: &MeshOptions,
    diag: f64,
) -> Result<FaceMesh, MeshError> {
    let attempt = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        constrained_face(scene, f, segments, edge_points, snap, opt, diag)
    }));
    match attempt {
        Ok(Ok(Some(m))) => Ok(m),
        Ok(Err(e)) => Err(e),
        Ok(Ok(None)) | Err(_) => Ok(fan_face(scene, f, segments, edge_points)),
    }
}

/// The border of face `f` as keyed points in order (counter-clockwise seen
/// from its front): each corner followed by its side's edge points.
fn border_chain(scene: &Scene, f: u32, edge_points: &[EdgePoints]) -> Vec<(Key, DVec3)> {
    let ids = scene.triangles[f as usize];
    let mut chain = Vec::new();
    for (k, &e) in scene.adjacency.face_edges[f as usize].iter().enumerate() {
        let a = ids[k];
        chain.push((Key::Corner(a), scene.vertices[a as usize]));
        let pts = &edge_points[e as usize];
        let side: Vec<(Key, DVec3)> =
            pts.p.iter().enumerate().map(|(i, &p)| (Key::EdgePoint(e, i as u32), p)).collect();
        if scene.adjacency.edges[e as usize].v[0] == a {
            chain.extend(side);
        } else {
            chain.extend(side.into_iter().rev());
        }
    }
    chain
}

/// A face meshed as triangles from each border piece to the centroid.
fn fan_face(scene: &Scene, f: u32, segments: &[(Place, Place, u32)], edge_points: &[EdgePoints]) -> FaceMesh {
    let mut vertices = border_chain(scene, f, edge_points);
    let [a, b, c] = scene.triangle(f);
    vertices.push((Key::Created(f, 0), (a + b + c) / 3.0));
    let g = (vertices.len() - 1) as u32;
    let triangles = (0..g).map(|i| [i, (i + 1) % g, g]).collect();
    let stats = MeshStats {
        faces_with_curves: usize::from(!segments.is_empty()),
        faces_with_edge_points: usize::from(segments.is_empty()),
        untraced: segments.len(),
        fallback_faces: 1,
        ..MeshStats::default()
    };
    FaceMesh { vertices, triangles, curve_edges: Vec::new(), stats }
}

/// The constrained Delaunay triangulation of one face; `None` if a border
/// constraint could not be inserted (a sliver whose sides cross in floating
/// point).
fn constrained_face(
    scene: &Scene,
    f: u32,
    segments: &[(Place, Place, u32)],
    edge_points: &[EdgePoints],
    snap: f64,
    opt: &MeshOptions,
    diag: f64,
) -> Result<Option<FaceMesh>, MeshError> {
    let frame = Frame::of(scene.triangle(f));
    let mut stats = MeshStats {
        faces_with_curves: usize::from(!segments.is_empty()),
        faces_with_edge_points: usize::from(segments.is_empty()),
        ..MeshStats::default()
    };
    let mut points = Points { pts: Vec::new(), grid: HashMap::new(), cell: snap.max(diag * 1e-15), snap };
    let add_keyed = |points: &mut Points, key: Key, p: DVec3| {
        let q = frame.to2d(p);
        points.add(Pt { key: Some(key), p3: p, p2: [q.x, q.y] }, false).0
    };
    // The border chain, and the id of each corner and edge point.
    let chain = border_chain(scene, f, edge_points);
    let mut id_of: HashMap<Key, u32> = HashMap::new();
    let chain_ids: Vec<u32> = chain
        .iter()
        .map(|&(k, p)| {
            let id = add_keyed(&mut points, k, p);
            id_of.insert(k, id);
            id
        })
        .collect();
    let mut segs: Vec<Seg> = (0..chain_ids.len())
        .map(|i| Seg { a: chain_ids[i], b: chain_ids[(i + 1) % chain_ids.len()], border: true, curves: Vec::new() })
        .collect();
    // Curve points: corners and edge points by key; interior points merged
    // closer than `snap`.
    let mut n_interior = 0u32;
    let mut id_of_place = |points: &mut Points, pl: Place, stats: &mut MeshStats| match pl {
        Place::Corner(v) => id_of[&Key::Corner(v)],
        Place::Edge(e, t) => id_of[&Key::EdgePoint(e, edge_points[e as usize].nearest(t))],
        Place::Interior(p) => {
            let q = frame.to2d(p);
            let (id, created) = points.add(Pt { key: Some(Key::Interior(f, n_interior)), p3: p, p2: [q.x, q.y] }, true);
            if created {
                n_interior += 1;
            } else {
                stats.snapped += usize::from(points.pts[id as usize].p3 != p);
            }
            id
        }
    };
    for &(a, b, c) in segments {
        let (ia, ib) = (id_of_place(&mut points, a, &mut stats), id_of_place(&mut points, b, &mut stats));
        if ia != ib {
            stats.segments += 1;
            segs.push(Seg { a: ia, b: ib, border: false, curves: vec![c] });
        }
    }
    let segs = resolve_arrangement(&mut points, dedup_segments(segs), &mut stats);
    // Refinement: a triangular lattice of spacing `h` over the face, its
    // points kept half a spacing from the border and a third from every
    // curve (the border's own points are spaced by `h` already).
    if let Some(m) = opt.max_edge {
        let h = m * diag;
        let corners = scene.triangle(f).map(|p| frame.to2d(p));
        let c2 = corners.map(|p| [p.x, p.y]);
        let (lo, hi) = (
            [c2[0][0].min(c2[1][0]).min(c2[2][0]), c2[0][1].min(c2[1][1]).min(c2[2][1])],
            [c2[0][0].max(c2[1][0]).max(c2[2][0]), c2[0][1].max(c2[1][1]).max(c2[2][1])],
        );
        let seg_dist = |q: [f64; 2], a: [f64; 2], b: [f64; 2]| {
            let d = [b[0] - a[0], b[1] - a[1]];
            let l2 = d[0] * d[0] + d[1] * d[1];
            let t = if l2 > 0.0 { (((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0) } else { 0.0 };
            (a[0] + t * d[0] - q[0]).hypot(a[1] + t * d[1] - q[1])
        };
        let inside = |q: [f64; 2]| (0..3).all(|k| orient(c2[k], c2[(k + 1) % 3], q) > 0.0);
        let curve_segs: Vec<([f64; 2], [f64; 2])> = segs
            .iter()
            .filter(|s| !s.border)
            .map(|s| (points.pts[s.a as usize].p2, points.pts[s.b as usize].p2))
            .collect();
        let dy = h * 3f64.sqrt() / 2.0;
        let rows = ((hi[1] - lo[1]) / dy).floor() as i64;
        for r in 1..=rows {
            let y = lo[1] + r as f64 * dy;
            let shift = if r % 2 == 0 { 0.0 } else { 0.5 * h };
            let cols = ((hi[0] - lo[0]) / h).ceil() as i64;
            for c in 0..=cols {
                let q = [lo[0] + shift + c as f64 * h, y];
                if !inside(q) || (0..3).any(|k| seg_dist(q, c2[k], c2[(k + 1) % 3]) < 0.5 * h) {
                    continue;
                }
                if curve_segs.iter().any(|&(a, b)| seg_dist(q, a, b) < h / 3.0) {
                    continue;
                }
                points.add(Pt { key: None, p3: frame.to3d(Point2::new(q[0], q[1])), p2: q }, false);
                stats.refinement_vertices += 1;
            }
        }
    }

    // The triangulation: every point, then the border constraints, then the
    // curve constraints that do not cross one already in.
    let mut cdt = Cdt::new();
    let mut keys: Vec<Option<(Key, DVec3)>> = Vec::new();
    let mut handle = Vec::with_capacity(points.pts.len());
    for pt in &points.pts {
        let h = cdt
            .insert(Point2::new(pt.p2[0], pt.p2[1]))
            .map_err(|_| MeshError::NonFinite { face: f, point: pt.p3.to_array() })?;
        if keys.len() <= h.index() {
            keys.resize(h.index() + 1, None);
        }
        if let Some(k) = pt.key {
            keys[h.index()].get_or_insert((k, pt.p3));
        }
        handle.push(h);
    }
    let mut added: Vec<(FixedVertexHandle, FixedVertexHandle, &[u32])> = Vec::new();
    for s in segs.iter().filter(|s| s.border).chain(segs.iter().filter(|s| !s.border)) {
        let (ha, hb) = (handle[s.a as usize], handle[s.b as usize]);
        if ha == hb {
            continue;
        }
        if !cdt.can_add_constraint(ha, hb) {
            if s.border {
                return Ok(None);
            }
            stats.untraced += s.curves.len();
            continue;
        }
        cdt.add_constraint(ha, hb);
        if !s.curves.is_empty() {
            added.push((ha, hb, &s.curves));
        }
    }
    if opt.max_edge.is_some() && opt.min_angle_deg > 0.0 {
        // Then spade's refinement for the minimum angle, at most doubling
        // the vertex count (a small angle between two curves cannot be
        // refined away).
        let n0 = cdt.num_vertices();
        let params = RefinementParameters::<f64>::new()
            .with_angle_limit(spade::AngleLimit::from_deg(opt.min_angle_deg))
            .keep_constraint_edges()
            .exclude_outer_faces(true)
            .with_max_additional_vertices(n0);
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
    // The kept triangles must tile the face (a border that leaked in the
    // flood fill, on a sliver narrower than the snap distance, would not).
    let area2 =
        |p: [Point2<f64>; 3]| 0.5 * ((p[1].x - p[0].x) * (p[2].y - p[0].y) - (p[2].x - p[0].x) * (p[1].y - p[0].y));
    let face_area = area2(scene.triangle(f).map(|p| frame.to2d(p)));
    let tiled: f64 = triangles
        .iter()
        .map(|t| area2(t.map(|i| cdt.vertex(FixedVertexHandle::from_index(i as usize)).position())))
        .sum();
    if (tiled - face_area).abs().partial_cmp(&(1e-9 * face_area)) != Some(std::cmp::Ordering::Less) {
        return Ok(None);
    }
    // Each constraint piece as mesh edges: itself, or the chain of
    // constraint edges later crossings split it into.
    let mut curve_edges = Vec::new();
    for (a, b, cs) in added {
        match trace(&cdt, a, b) {
            Some(chain) => {
                for w in chain.windows(2) {
                    for &c in cs {
                        curve_edges.push(([w[0].index() as u32, w[1].index() as u32], c));
                    }
                }
            }
            None => stats.untraced += cs.len(),
        }
    }
    Ok(Some(FaceMesh { vertices, triangles, curve_edges, stats }))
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
