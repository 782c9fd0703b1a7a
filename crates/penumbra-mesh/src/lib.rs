//! # penumbra-mesh
//!
//! The discontinuity mesh and its lighting: the curves of a run inserted into
//! a constrained Delaunay triangulation of every receiving face (in the face's
//! own 2D frame, with [`spade`]), watertight across the scene's edges; the
//! irradiance of the exactly visible part of the light at every mesh vertex
//! (the backprojection: the light polygon minus the central projections of
//! the occluders, then Lambert's closed form); a Monte Carlo reference; PLY
//! and OBJ output and a small z-buffered rasteriser for pictures.
//!
//! ```
//! use glam::DVec3;
//! use penumbra_accel::BruteForce;
//! use penumbra_mesh::{MeshOptions, build_mesh, shade::Shader};
//! use penumbra_propagate::{Config, run};
//! use penumbra_scene::{Light, Scene};
//! let v = DVec3::new;
//! let light = Light::new(vec![v(-0.5, 5.0, -0.5), v(0.5, 5.0, -0.5), v(0.5, 5.0, 0.5), v(-0.5, 5.0, 0.5)]).unwrap();
//! let tris = [
//!     [v(-9.0, 0.0, -9.0), v(-9.0, 0.0, 9.0), v(9.0, 0.0, 9.0)],
//!     [v(-1.0, 2.0, -1.0), v(-1.0, 2.0, 1.0), v(1.0, 2.0, 0.0)],
//! ];
//! let scene = Scene::build("example", std::path::Path::new("example"), &tris, light, None).unwrap();
//! let accel = BruteForce::build(&tris);
//! let result = run(&scene, &accel, &Config::default(), None).unwrap();
//! let mesh = build_mesh(&scene, &result.curves, &MeshOptions::default()).unwrap();
//! assert!(mesh.triangles.len() > 2);
//! let shader = Shader::new(&scene, &accel).unwrap();
//! let lit = shader.shade_mesh(&mesh);
//! assert!(lit.irradiance.iter().all(|e| *e >= 0.0));
//! ```
//!
//! Depends on geom, scene, accel (the occluder queries) and propagate (the
//! curves); must not depend on any concrete acceleration structure or on the
//! CLI.

mod d0;

/// The distance from `p` to the segment `a b`.
pub(crate) fn seg_dist(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let d = b - a;
    let t = if d.length_squared() > 0.0 { ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + t * d)
}

/// Union–find root of `i` (with path halving).
pub(crate) fn uf_root(p: &mut [u32], mut i: u32) -> u32 {
    while p[i as usize] != i {
        p[i as usize] = p[p[i as usize] as usize];
        i = p[i as usize];
    }
    i
}

pub mod io;
pub mod render;
pub mod shade;
mod triangulate;

/// The `image` crate the renderer draws with (its `RgbImage` is returned).
pub use image;
pub use triangulate::build_mesh;

use glam::DVec3;
use penumbra_propagate::Curve;

/// Why a mesh could not be built or lit.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// An option out of its range.
    #[error("{name} must be {expected}, got {value}")]
    Option {
        /// The option.
        name: &'static str,
        /// What it must be.
        expected: &'static str,
        /// The value given.
        value: String,
    },
    /// A curve names a face the scene does not have.
    #[error("curve {curve} lies on face {face}, but the scene has {faces} faces")]
    CurveFace {
        /// The curve's index.
        curve: usize,
        /// Its face.
        face: u32,
        /// The scene's face count.
        faces: usize,
    },
    /// A point that is not finite reached the triangulation.
    #[error("face {face}: a curve point is not finite ({point:?})")]
    NonFinite {
        /// The face.
        face: u32,
        /// The point.
        point: [f64; 3],
    },
    /// Shading needs a polygon light or a point light.
    #[error("exact shading needs a polygon or a point light; a segment light has no area to see")]
    SegmentLight,
}

/// How the mesh is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshOptions {
    /// Conic arcs (EEE, EEEn) are flattened to polylines within this distance
    /// of the exact arc, relative to the scene diagonal (default 1e-4).
    pub arc_tolerance: f64,
    /// Points closer than this (relative to the scene diagonal) are one point;
    /// curve points this close to a face's edge or corner are put on it
    /// (default 1e-9: curve ends on a face's border are computed there to
    /// rounding, EEE ends to the visibility tolerance).
    pub snap_tolerance: f64,
    /// Refinement: the longest mesh edge allowed, relative to the scene
    /// diagonal (`None`: no refinement, only what the curves call for).
    pub max_edge: Option<f64>,
    /// Refinement: the smallest angle of a refined triangle, in degrees
    /// (Ruppert refinement as spade implements it; at most 30).
    pub min_angle_deg: f64,
}

impl Default for MeshOptions {
    fn default() -> Self {
        MeshOptions { arc_tolerance: 1e-4, snap_tolerance: 1e-9, max_edge: None, min_angle_deg: 20.0 }
    }
}

impl MeshOptions {
    /// Checks every option's range.
    pub fn check(&self) -> Result<(), MeshError> {
        let bad = |name, expected, value: f64| MeshError::Option { name, expected, value: value.to_string() };
        if !(self.arc_tolerance.is_finite() && self.arc_tolerance > 0.0 && self.arc_tolerance <= 0.1) {
            return Err(bad("arc tolerance", "in (0, 0.1]", self.arc_tolerance));
        }
        if !(self.snap_tolerance.is_finite() && self.snap_tolerance >= 1e-15 && self.snap_tolerance <= 1e-6) {
            return Err(bad("snap tolerance", "in [1e-15, 1e-6]", self.snap_tolerance));
        }
        if let Some(m) = self.max_edge
            && !(m.is_finite() && (1e-4..=1.0).contains(&m))
        {
            return Err(bad("--max-edge", "in [1e-4, 1] (a fraction of the scene diagonal)", m));
        }
        if !(self.min_angle_deg.is_finite() && self.min_angle_deg >= 0.0 && self.min_angle_deg <= 30.0) {
            return Err(bad("--min-angle", "in [0, 30] degrees", self.min_angle_deg));
        }
        Ok(())
    }
}

/// A mesh edge that lies on a discontinuity curve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CurveEdge {
    /// The mesh vertices at its ends (smaller first).
    pub vertices: [u32; 2],
    /// The curve it lies on: an index into [`Mesh::curves`], which names the
    /// class, the event and its generating features.
    pub curve: u32,
}

/// Counts of what building the mesh did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MeshStats {
    /// Faces triangulated with curves on them.
    pub faces_with_curves: usize,
    /// Faces triangulated only for points on their edges (from the curves of
    /// neighbouring faces).
    pub faces_with_edge_points: usize,
    /// Curve segments inserted as constraints.
    pub segments: usize,
    /// Vertices created where constraints cross.
    pub crossings: usize,
    /// Vertices added by refinement.
    pub refinement_vertices: usize,
    /// Curve points merged into a nearby point, edge or corner.
    pub snapped: usize,
    /// Face borders split by a crossing constraint (each a point only one
    /// side of the scene edge has; 0 on every committed scene).
    pub border_splits: usize,
    /// Curve pieces left out of the mesh edges: constraints that still
    /// crossed another after the arrangement was resolved, or pieces whose
    /// chain of mesh edges could not be traced (0 on every committed scene).
    pub untraced: usize,
    /// Faces whose constrained triangulation failed and that were meshed as
    /// a fan of their border points around the centroid, without their
    /// curves (0 on every committed scene).
    pub fallback_faces: usize,
    /// Vertex copies made along D0 curves (one per extra side).
    pub d0_copies: usize,
}

impl MeshStats {
    /// Adds `o`'s counts to these.
    pub fn add(&mut self, o: &MeshStats) {
        self.faces_with_curves += o.faces_with_curves;
        self.faces_with_edge_points += o.faces_with_edge_points;
        self.segments += o.segments;
        self.crossings += o.crossings;
        self.refinement_vertices += o.refinement_vertices;
        self.snapped += o.snapped;
        self.border_splits += o.border_splits;
        self.untraced += o.untraced;
        self.fallback_faces += o.fallback_faces;
        self.d0_copies += o.d0_copies;
    }
}

/// A discontinuity mesh of every face of a scene.
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Vertex positions. A vertex is shared only by triangles of one plane
    /// (a group of edge-connected faces coplanar and facing the same way);
    /// across a crease each side has its own vertex at the same position.
    pub vertices: Vec<DVec3>,
    /// Per vertex: its plane group.
    pub vertex_group: Vec<u32>,
    /// Per vertex: a scene face of its group that holds it.
    pub vertex_face: Vec<u32>,
    /// Per vertex: the centroid of its widest incident triangle, the side its
    /// lighting is the limit from. Along a D0 curve (where the occluder touches the
    /// receiver and the irradiance jumps) each side has its own vertex.
    pub vertex_toward: Vec<DVec3>,
    /// Per group: the unit normal of its faces.
    pub group_normals: Vec<DVec3>,
    /// Triangles (counter-clockwise seen from the front of their face).
    pub triangles: Vec<[u32; 3]>,
    /// Per triangle: the scene face it tiles.
    pub triangle_face: Vec<u32>,
    /// Per triangle: its face's index in the input (see
    /// `Scene::source_faces`).
    pub source_face: Vec<u32>,
    /// Per triangle: its face's `o`/`g` name in the input, an index into
    /// `object_names` (see `Scene::objects`).
    pub source_object: Vec<u32>,
    /// The input's `o`/`g` names.
    pub object_names: Vec<String>,
    /// The mesh edges that lie on curves.
    pub curve_edges: Vec<CurveEdge>,
    /// The curves the mesh was built from, in the run's order.
    pub curves: Vec<Curve>,
    /// Per curve: whether it is D0 (it lies on a scene edge that generates
    /// it: the occluder touches the receiver there).
    pub curve_d0: Vec<bool>,
    /// Mesh edges where other geometry touches the face (a scene edge lying
    /// in its plane, as a box's bottom edges on the floor): D0 lines, where
    /// the irradiance jumps, inserted like curves.
    pub contact_edges: Vec<[u32; 2]>,
    /// The snap distance it was built with (absolute): points this close
    /// were merged, so a vertex may lie this far from where it was computed.
    pub snap: f64,
    /// What building it did.
    pub stats: MeshStats,
}

impl Mesh {
    /// The positions of triangle `t`.
    pub fn triangle(&self, t: usize) -> [DVec3; 3] {
        self.triangles[t].map(|i| self.vertices[i as usize])
    }
}
