//! # penumbra-scene
//!
//! Scenes for discontinuity meshing: OBJ files (read with `tobj`, after a
//! pre-scan that reports malformed lines by number), TOML manifests, the area
//! light (a strictly convex planar polygon, a segment or a point), the
//! adjacency of the triangles (edges, wings, vertex neighbours) and the
//! silhouette tags of DESIGN §3.
//!
//! Depends on `penumbra-geom` for the exact predicates; must not depend on the
//! event, acceleration or propagation crates.
//!
//! ```
//! use penumbra_scene::{Light, Scene};
//! use glam::DVec3;
//! let v = |x, y, z| DVec3::new(x, y, z);
//! let light = Light::new(vec![v(0.0, 2.0, 0.0), v(1.0, 2.0, 0.0), v(1.0, 2.0, 1.0)]).unwrap();
//! let floor = [[v(-5.0, 0.0, -5.0), v(-5.0, 0.0, 5.0), v(5.0, 0.0, 5.0)]];
//! let scene = Scene::from_triangles("doc", &floor, vec![light]).unwrap();
//! assert_eq!(scene.triangles.len(), 1);
//! ```

pub mod adjacency;
pub mod error;
pub mod light;
pub mod manifest;
pub mod obj;
pub mod silhouette;

pub use adjacency::{Adjacency, Edge};
pub use error::{LightError, SceneError};
pub use light::{DEFAULT_LIGHT_PLANE_TOLERANCE, Light, LightFit, LightKind};
pub use manifest::{Camera, ClassSpec, EventClass, Receivers};

use glam::DVec3;
use penumbra_geom::{Mode, Predicates};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A loaded scene: shared vertices, non-light triangles, the light, adjacency
/// and silhouette tags, and the options of its manifest.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Display name.
    pub name: String,
    /// The file it came from (for messages).
    pub source: PathBuf,
    /// Vertex positions, merged by exact position (and by the weld tolerance).
    pub vertices: Vec<DVec3>,
    /// Non-light triangles (counter-clockwise = front), indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
    /// Per triangle: its index in the input (for an OBJ file, among all the
    /// file's triangles in file order after fan triangulation, light triangles
    /// counted; for [`Scene::build`], in the list given), so outputs can name
    /// the input face.
    pub source_faces: Vec<u32>,
    /// The light the silhouettes (and every single-light computation) are
    /// for: `lights[0]`, or the one [`Scene::for_light`] picked.
    pub light: Light,
    /// Every light of the scene, in input order (manifest order; for an OBJ,
    /// light groups then emissive faces, each in file order).
    pub lights: Vec<Light>,
    /// Per light: where it came from, for messages and reports
    /// ("`ceiling` (line 12)", "manifest light 2").
    pub light_names: Vec<String>,
    /// Edges, wings, neighbours.
    pub adjacency: Adjacency,
    /// Per edge of `adjacency.edges`: whether it is a silhouette edge w.r.t. the light.
    pub silhouette: Vec<bool>,
    /// Triangles dropped at load (zero area after merging).
    pub dropped_triangles: usize,
    /// Human-readable load warnings (each dropped triangle is counted, not listed).
    pub warnings: Vec<String>,
    /// Event classes requested by the manifest.
    pub classes: ClassSpec,
    /// Receivers requested by the manifest.
    pub receivers: Receivers,
    /// The manifest's camera for pictures, if any.
    pub camera: Option<Camera>,
    /// Per light: what was changed to make it exactly planar and strictly convex.
    pub light_fits: Vec<LightFit>,
    /// Per triangle: its `o`/`g` name in the input, an index into
    /// `object_names` (all 0 for [`Scene::build`], whose one name is empty).
    pub objects: Vec<u32>,
    /// The `o`/`g` names `objects` indexes.
    pub object_names: Vec<String>,
}

fn key(p: DVec3) -> [u64; 3] {
    // +0.0 and −0.0 are the same point.
    let k = |x: f64| if x == 0.0 { 0u64 } else { x.to_bits() };
    [k(p.x), k(p.y), k(p.z)]
}

impl Scene {
    /// Builds a scene from triangles given by positions. Vertices are merged by
    /// exact position and, with `weld = Some(w)`, by distance `w × diagonal`;
    /// triangles that are then zero-area (exactly collinear) are dropped and
    /// counted. Errors when no triangle is left or a coordinate is unusable.
    pub fn build(
        name: &str,
        source: &Path,
        tris: &[[DVec3; 3]],
        light: Light,
        weld: Option<f64>,
    ) -> Result<Scene, SceneError> {
        Scene::build_lights(name, source, tris, vec![light], weld)
    }

    /// A scene of triangles and lights made in memory (no file; messages name
    /// it by `name`): [`Scene::build_lights`] without welding.
    pub fn from_triangles(name: &str, tris: &[[DVec3; 3]], lights: Vec<Light>) -> Result<Scene, SceneError> {
        Scene::build_lights(name, Path::new(name), tris, lights, None)
    }

    /// [`Scene::build`] with several lights (at least one): each is checked
    /// against the triangles; the silhouettes are those of the first.
    pub fn build_lights(
        name: &str,
        source: &Path,
        tris: &[[DVec3; 3]],
        lights: Vec<Light>,
        weld: Option<f64>,
    ) -> Result<Scene, SceneError> {
        let names = (0..lights.len()).map(|k| format!("light {k}")).collect();
        Scene::build_named(name, source, tris, lights, names, weld)
    }

    /// [`Scene::build_lights`] with the lights' names (for messages and reports).
    fn build_named(
        name: &str,
        source: &Path,
        tris: &[[DVec3; 3]],
        lights: Vec<Light>,
        light_names: Vec<String>,
        weld: Option<f64>,
    ) -> Result<Scene, SceneError> {
        let Some(light) = lights.first().cloned() else {
            return Err(SceneError::NoLight { path: source.into(), message: "no light was given".into() });
        };
        for t in tris {
            for p in t {
                for x in p.to_array() {
                    if !x.is_finite() {
                        return Err(SceneError::NonFinite { path: source.into(), line: 0, value: x.to_string() });
                    }
                    if !obj::coordinate_ok(x) {
                        return Err(SceneError::OutOfRange { path: source.into(), line: 0, value: x.to_string() });
                    }
                }
            }
        }
        for p in lights.iter().flat_map(|l| l.vertices()) {
            for x in p.to_array() {
                if !obj::coordinate_ok(x) {
                    return Err(SceneError::OutOfRange { path: source.into(), line: 0, value: x.to_string() });
                }
            }
        }
        let pred = Predicates::new(Mode::Fast);
        let mut vertices: Vec<DVec3> = Vec::new();
        let mut index: HashMap<[u64; 3], u32> = HashMap::new();
        let mut raw: Vec<[u32; 3]> = Vec::with_capacity(tris.len());
        for t in tris {
            raw.push(t.map(|p| {
                *index.entry(key(p)).or_insert_with(|| {
                    vertices.push(p);
                    (vertices.len() - 1) as u32
                })
            }));
        }
        let mut warnings = Vec::new();
        if let Some(w) = weld
            && w > 0.0
            && !vertices.is_empty()
        {
            let (lo, hi) = bounds(&vertices);
            let tol = w * (hi - lo).length();
            let remap = weld_vertices(&vertices, tol);
            let merged = remap.iter().enumerate().filter(|(i, r)| *i as u32 != **r).count();
            if merged > 0 {
                warnings.push(format!("weld merged {merged} vertices within {tol:e}"));
            }
            for t in &mut raw {
                *t = t.map(|i| remap[i as usize]);
            }
        }
        let mut triangles = Vec::with_capacity(raw.len());
        let mut source_faces = Vec::with_capacity(raw.len());
        let mut dropped = 0usize;
        for (k, t) in raw.into_iter().enumerate() {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || light::collinear(&pred, a, b, c) {
                dropped += 1;
            } else {
                triangles.push(t);
                source_faces.push(k as u32);
            }
        }
        if dropped > 0 {
            warnings.push(format!("dropped {dropped} zero-area triangle(s)"));
        }
        if triangles.is_empty() {
            return Err(SceneError::EmptyScene {
                path: source.into(),
                message: format!("no non-light triangle with non-zero area ({dropped} dropped)"),
            });
        }
        for (k, l) in lights.iter().enumerate() {
            if let Some(face) = triangles.iter().position(|t| l.pierced_by(t.map(|i| vertices[i as usize]), &pred)) {
                let vs = triangles[face].map(|i| vertices[i as usize]);
                return Err(SceneError::Light {
                    path: source.into(),
                    light: light_names[k].clone(),
                    source: LightError::Pierced { face, vertices: format!("{:?}", vs.map(|p| p.to_array())) },
                });
            }
        }
        let n_tris = triangles.len();
        let adjacency = Adjacency::build(vertices.len(), &triangles);
        let silhouette = silhouettes(&vertices, &adjacency, &light, &pred);
        let n_lights = lights.len();
        Ok(Scene {
            name: name.to_string(),
            source: source.to_path_buf(),
            vertices,
            triangles,
            source_faces,
            light,
            lights,
            light_names,
            adjacency,
            silhouette,
            dropped_triangles: dropped,
            warnings,
            classes: ClassSpec::Auto,
            receivers: Receivers::Facing,
            camera: None,
            light_fits: vec![LightFit::default(); n_lights],
            objects: vec![0; n_tris],
            object_names: vec![String::new()],
        })
    }

    /// The positions of triangle `f`.
    #[inline]
    pub fn triangle(&self, f: u32) -> [DVec3; 3] {
        self.triangles[f as usize].map(|i| self.vertices[i as usize])
    }

    /// The positions of every triangle, in order (what the acceleration
    /// structures are built from).
    pub fn triangle_positions(&self) -> Vec<[DVec3; 3]> {
        (0..self.triangles.len() as u32).map(|f| self.triangle(f)).collect()
    }

    /// The number of silhouette edges.
    pub fn silhouette_edges(&self) -> usize {
        self.silhouette.iter().filter(|s| **s).count()
    }

    /// Axis-aligned bounds of the scene's triangles and the light.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let mut all = self.vertices.clone();
        all.extend_from_slice(self.light.vertices());
        bounds(&all)
    }

    /// The scene as seen by light `k` alone: the same triangles (the other
    /// lights' faces stay out of it), `light` and `lights` that one light,
    /// its silhouettes. Every single-light computation runs on it.
    pub fn for_light(&self, k: usize) -> Scene {
        let mut s = self.clone();
        s.light = self.lights[k].clone();
        s.lights = vec![s.light.clone()];
        s.light_names = vec![self.light_names[k].clone()];
        s.light_fits = vec![self.light_fits[k]];
        s.silhouette = silhouettes(&s.vertices, &s.adjacency, &s.light, &Predicates::new(Mode::Fast));
        s
    }

    /// The scene with every position mapped by `f`. Set `mirror` when `f`
    /// reverses orientation (a reflection): windings are then reversed so that
    /// fronts stay fronts. Used by the invariance tests.
    pub fn transformed(&self, f: impl Fn(DVec3) -> DVec3, mirror: bool) -> Result<Scene, SceneError> {
        let tris: Vec<[DVec3; 3]> = self
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| f(self.vertices[i as usize]));
                if mirror { [a, c, b] } else { [a, b, c] }
            })
            .collect();
        let mut lights = Vec::with_capacity(self.lights.len());
        for (k, l) in self.lights.iter().enumerate() {
            lights.push(l.mapped(&f, mirror).map_err(|source| SceneError::Light {
                path: self.source.clone(),
                light: self.light_names[k].clone(),
                source,
            })?);
        }
        let mut s = Scene::build_named(&self.name, &self.source, &tris, lights, self.light_names.clone(), None)?;
        s.objects = s.source_faces.iter().map(|&k| self.objects[k as usize]).collect();
        s.object_names = self.object_names.clone();
        s.source_faces = s.source_faces.iter().map(|&k| self.source_faces[k as usize]).collect();
        s.classes = self.classes.clone();
        s.receivers = self.receivers;
        s.camera = self.camera;
        Ok(s)
    }
}

/// The silhouette tags of every edge for `light`.
fn silhouettes(vertices: &[DVec3], adjacency: &Adjacency, light: &Light, pred: &Predicates) -> Vec<bool> {
    adjacency
        .edges
        .iter()
        .map(|e| {
            let wings: Vec<DVec3> = e.wings.iter().map(|&w| vertices[w as usize]).collect();
            silhouette::edge_silhouette(pred, light, vertices[e.v[0] as usize], vertices[e.v[1] as usize], &wings)
        })
        .collect()
}

/// Axis-aligned bounds of `pts` (empty: infinite, inverted).
pub fn bounds(pts: &[DVec3]) -> (DVec3, DVec3) {
    pts.iter()
        .fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)))
}

/// Maps each vertex to the smallest index within `tol` of it (transitively).
fn weld_vertices(v: &[DVec3], tol: f64) -> Vec<u32> {
    let mut parent: Vec<u32> = (0..v.len() as u32).collect();
    fn find(p: &mut [u32], mut i: u32) -> u32 {
        while p[i as usize] != i {
            p[i as usize] = p[p[i as usize] as usize];
            i = p[i as usize];
        }
        i
    }
    let cell = |p: DVec3| -> [i64; 3] { (p / tol).floor().as_i64vec3().to_array() };
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, p) in v.iter().enumerate() {
        grid.entry(cell(*p)).or_default().push(i as u32);
    }
    for (i, p) in v.iter().enumerate() {
        let c = cell(*p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        for &j in list {
                            if (j as usize) != i && v[j as usize].distance(*p) <= tol {
                                let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j));
                                if a != b {
                                    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                                    parent[hi as usize] = lo;
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    (0..v.len() as u32).map(|i| find(&mut parent, i)).collect()
}

/// Builds the light polygon from light triangles: vertices merged by exact
/// position, the boundary loop of their union in their winding order, exactly
/// collinear boundary vertices dropped; then validated and fitted by
/// [`Light::fitted`] with `relative_tolerance`.
pub fn light_from_triangles(tris: &[[DVec3; 3]], relative_tolerance: f64) -> Result<(Light, LightFit), LightError> {
    let mut verts: Vec<DVec3> = Vec::new();
    let mut index: HashMap<[u64; 3], usize> = HashMap::new();
    let mut directed: Vec<(usize, usize)> = Vec::new();
    for t in tris {
        let ids = t.map(|p| {
            *index.entry(key(p)).or_insert_with(|| {
                verts.push(p);
                verts.len() - 1
            })
        });
        for k in 0..3 {
            directed.push((ids[k], ids[(k + 1) % 3]));
        }
    }
    if verts.is_empty() {
        return Err(LightError::Empty);
    }
    let mut count: HashMap<(usize, usize), i32> = HashMap::new();
    for &(a, b) in &directed {
        *count.entry((a.min(b), a.max(b))).or_default() += 1;
    }
    let boundary: Vec<(usize, usize)> =
        directed.iter().copied().filter(|&(a, b)| count[&(a.min(b), a.max(b))] == 1).collect();
    if boundary.is_empty() {
        return Err(LightError::Degenerate { reason: "the light triangles have no boundary".into() });
    }
    let mut next: HashMap<usize, usize> = HashMap::new();
    for &(a, b) in &boundary {
        if next.insert(a, b).is_some() {
            return Err(LightError::NotConvex { reason: "the light's boundary is not a single simple loop".into() });
        }
    }
    let start = boundary.iter().map(|e| e.0).min().unwrap();
    let mut loop_ = vec![start];
    let mut cur = start;
    loop {
        let n = *next
            .get(&cur)
            .ok_or_else(|| LightError::NotConvex { reason: "the light's boundary is not closed".into() })?;
        if n == start {
            break;
        }
        if loop_.len() > boundary.len() {
            return Err(LightError::NotConvex { reason: "the light's boundary is not a single simple loop".into() });
        }
        loop_.push(n);
        cur = n;
    }
    if loop_.len() != boundary.len() {
        return Err(LightError::NotConvex { reason: "the light's boundary has more than one loop".into() });
    }
    Light::fitted(loop_.into_iter().map(|i| verts[i]).collect(), relative_tolerance)
}

/// The load warnings of a light fit (none when nothing was changed).
fn fit_warnings(name: &str, fit: &LightFit) -> Vec<String> {
    let mut w = Vec::new();
    if fit.dropped > 0 {
        w.push(format!(
            "{name}: dropped {} nearly collinear boundary vertex(es), at most {:e} off their neighbours' chord (tolerance {:e})",
            fit.dropped, fit.dropped_distance, fit.tolerance
        ));
    }
    if fit.moved > 0.0 {
        w.push(format!(
            "{name}: vertices moved onto one exactly representable plane, by at most {:e} (tolerance {:e})",
            fit.moved, fit.tolerance
        ));
    }
    w
}

/// One light a manifest asks for.
enum LightEntry {
    /// The faces of an `o`/`g` of this name (one light per connected set).
    Object { name: String, radiance: Option<f64> },
    /// Explicit vertices; `index` is the entry's place in the manifest.
    Vertices { vertices: Vec<DVec3>, radiance: Option<f64>, index: usize },
}

/// How an OBJ is turned into a scene: the manifest's options, or the
/// defaults for a bare `.obj` (no entries: every `o`/`g` whose name starts
/// with `light`, and every face of an emissive material).
struct ObjOptions {
    entries: Vec<LightEntry>,
    weld: Option<f64>,
    light_plane_tolerance: f64,
}

impl Default for ObjOptions {
    fn default() -> Self {
        ObjOptions { entries: Vec::new(), weld: None, light_plane_tolerance: DEFAULT_LIGHT_PLANE_TOLERANCE }
    }
}

impl ObjOptions {
    /// The `o`/`g` names whose faces are light faces.
    fn names(&self) -> obj::LightNames {
        if self.entries.is_empty() {
            return obj::LightNames::Prefix("light".into());
        }
        obj::LightNames::Exact(
            self.entries
                .iter()
                .filter_map(|e| match e {
                    LightEntry::Object { name, .. } => Some(name.clone()),
                    LightEntry::Vertices { .. } => None,
                })
                .collect(),
        )
    }
}

/// Loads a scene from a `.toml` manifest or a bare `.obj` with an object or group
/// named `light`.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()) {
        Some(e) if e == "toml" => load_manifest(path),
        Some(e) if e == "obj" => load_obj_scene(path, None, &ObjOptions::default()),
        _ => Err(SceneError::UnsupportedFile { path: path.to_path_buf() }),
    }
}

/// Loads a scene from OBJ bytes as [`load`] does for a bare `.obj`; `label`
/// names the source in messages.
pub fn load_obj_bytes(label: &Path, bytes: &[u8]) -> Result<Scene, SceneError> {
    let o = ObjOptions::default();
    let mesh = obj::parse_obj(label, bytes, &o.names())?;
    scene_of_mesh(label, stem(label), mesh, &o)
}

/// Copies the OBJ's per-triangle bookkeeping (input index, `o`/`g` name)
/// onto the scene built from its triangles.
fn map_back(scene: &mut Scene, mesh: &obj::ObjMesh) {
    scene.objects = scene.source_faces.iter().map(|&k| mesh.model[k as usize]).collect();
    scene.object_names = mesh.model_names.clone();
    scene.source_faces = scene.source_faces.iter().map(|&k| mesh.file_index[k as usize]).collect();
}

/// The connected sets of `tris` (sharing a vertex position), each as the
/// indices of its triangles in order, ordered by their first triangle.
fn connected_sets(tris: &[[DVec3; 3]], of: &[usize]) -> Vec<Vec<usize>> {
    let mut parent: Vec<usize> = (0..of.len()).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut first: HashMap<[u64; 3], usize> = HashMap::new();
    for (k, &t) in of.iter().enumerate() {
        for p in tris[t] {
            let j = *first.entry(key(p)).or_insert(k);
            let (a, b) = (find(&mut parent, j), find(&mut parent, k));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut sets: Vec<Vec<usize>> = Vec::new();
    let mut slot: HashMap<usize, usize> = HashMap::new();
    for (k, &t) in of.iter().enumerate() {
        let r = find(&mut parent, k);
        let s = *slot.entry(r).or_insert_with(|| {
            sets.push(Vec::new());
            sets.len() - 1
        });
        sets[s].push(t);
    }
    sets
}

/// A light, where it came from, and what fitting it changed.
type LoadedLight = (Light, String, LightFit);

/// The lights made of the OBJ's light triangles `of` (indices into
/// `mesh.light_triangles`): one per connected set, each named by its
/// objects and lines; `radiance` (the manifest's) wins over the material's.
fn lights_of_triangles(
    path: &Path,
    mesh: &obj::ObjMesh,
    of: &[usize],
    radiance: Option<f64>,
    tolerance: f64,
) -> Result<Vec<LoadedLight>, SceneError> {
    let mut out = Vec::new();
    let sets = connected_sets(&mesh.light_triangles, of);
    let names: Vec<String> = sets
        .iter()
        .map(|set| {
            let mut models: Vec<u32> = set.iter().map(|&t| mesh.light_model[t]).collect();
            models.sort_unstable();
            models.dedup();
            format!("light {}", models.iter().map(|&m| mesh.describe_model(m)).collect::<Vec<_>>().join(" and "))
        })
        .collect();
    for (k, set) in sets.iter().enumerate() {
        // Several separate polygons under one name: each says which it is.
        let same: Vec<usize> = (0..sets.len()).filter(|&j| names[j] == names[k]).collect();
        let name = if same.len() > 1 {
            let i = same.iter().position(|&j| j == k).unwrap_or(0);
            format!("{}, polygon {} of {}", names[k], i + 1, same.len())
        } else {
            names[k].clone()
        };
        let err = |source| SceneError::Light { path: path.into(), light: name.clone(), source };
        let tris: Vec<[DVec3; 3]> = set.iter().map(|&t| mesh.light_triangles[t]).collect();
        let (light, fit) = light_from_triangles(&tris, tolerance).map_err(err)?;
        let emitted = set.iter().find_map(|&t| mesh.light_emission[t]);
        let light = light.with_radiance(radiance.or(emitted).unwrap_or(1.0)).map_err(err)?;
        out.push((light, name, fit));
    }
    Ok(out)
}

/// The scene of a parsed OBJ and the lights `o` asks for (by default every
/// light group, then every emissive face, one light per connected set).
/// Source faces are the file's triangle indices.
fn scene_of_mesh(path: &Path, name: String, mut mesh: obj::ObjMesh, o: &ObjOptions) -> Result<Scene, SceneError> {
    let tol = o.light_plane_tolerance;
    let mut lights: Vec<LoadedLight> = Vec::new();
    if o.entries.is_empty() {
        mesh.take_emissive_lights();
        let all: Vec<usize> = (0..mesh.light_triangles.len()).collect();
        lights = lights_of_triangles(path, &mesh, &all, None, tol)?;
        if lights.is_empty() {
            return Err(SceneError::NoLight {
                path: path.to_path_buf(),
                message: format!("no {} with faces, and no emissive (`Ke`) material", o.names().describe()),
            });
        }
    }
    for e in &o.entries {
        match e {
            LightEntry::Object { name: obj_name, radiance } => {
                let of: Vec<usize> = (0..mesh.light_triangles.len())
                    .filter(|&t| mesh.model_names[mesh.light_model[t] as usize] == *obj_name)
                    .collect();
                if of.is_empty() {
                    return Err(SceneError::NoLight {
                        path: path.to_path_buf(),
                        message: format!("no object or group named `{obj_name}` with faces"),
                    });
                }
                lights.extend(lights_of_triangles(path, &mesh, &of, *radiance, tol)?);
            }
            LightEntry::Vertices { vertices, radiance, index } => {
                let name = format!("manifest light {index}");
                let err = |source| SceneError::Light { path: path.into(), light: name.clone(), source };
                let (light, fit) = Light::fitted(vertices.clone(), tol).map_err(err)?;
                let light = light.with_radiance(radiance.unwrap_or(1.0)).map_err(err)?;
                lights.push((light, name, fit));
            }
        }
    }
    let (ls, rest): (Vec<Light>, Vec<(String, LightFit)>) = lights.into_iter().map(|(l, n, f)| (l, (n, f))).unzip();
    let names = rest.iter().map(|r| r.0.clone()).collect();
    let mut scene = Scene::build_named(&name, path, &mesh.triangles, ls, names, o.weld)?;
    map_back(&mut scene, &mesh);
    let warnings: Vec<String> = rest.iter().flat_map(|(n, f)| fit_warnings(n, f)).collect();
    scene.light_fits = rest.into_iter().map(|r| r.1).collect();
    scene.warnings.splice(0..0, mesh.warnings.into_iter().chain(warnings));
    Ok(scene)
}

/// Parses manifest text (as [`load`] does for a `.toml`) without loading its OBJ:
/// checks the schema and every value. `label` names the source in messages.
pub fn check_manifest(label: &Path, text: &str) -> Result<(), SceneError> {
    let merr = |m: String| SceneError::Manifest { path: label.into(), message: m };
    let raw: manifest::RawManifest = toml::from_str(text).map_err(|e| merr(e.to_string().trim_end().to_string()))?;
    check_raw(label, &raw)
}

/// Checks every value of a parsed manifest that does not need its OBJ.
fn check_raw(label: &Path, raw: &manifest::RawManifest) -> Result<(), SceneError> {
    let merr = |m: String| SceneError::Manifest { path: label.into(), message: m };
    if let Some(c) = &raw.classes {
        c.parse().map_err(|e| merr(format!("`classes`: {e}")))?;
    }
    if let Some(r) = &raw.receivers {
        r.parse::<Receivers>().map_err(|e| merr(format!("`receivers`: {e}")))?;
    }
    if let Some(w) = raw.weld
        && !(w.is_finite() && w >= 0.0)
    {
        return Err(merr(format!("`weld` must be a finite non-negative number, got {w}")));
    }
    if let Some(t) = raw.light_plane_tolerance
        && !(t.is_finite() && t >= 0.0)
    {
        return Err(merr(format!("`light_plane_tolerance` must be a finite non-negative number, got {t}")));
    }
    let tolerance = raw.light_plane_tolerance.unwrap_or(DEFAULT_LIGHT_PLANE_TOLERANCE);
    for (index, l) in raw.lights().iter().enumerate() {
        match (&l.object, &l.vertices) {
            (Some(_), Some(_)) => return Err(merr("`light` takes either `object` or `vertices`, not both".into())),
            (None, None) => return Err(merr("`light` needs `object` or `vertices`".into())),
            (None, Some(vs)) => {
                Light::fitted(vs.iter().map(|v| DVec3::from_array(*v)).collect(), tolerance).map_err(|source| {
                    SceneError::Light { path: label.into(), light: format!("manifest light {index}"), source }
                })?;
            }
            _ => {}
        }
        if let Some(r) = l.radiance {
            Light::new(vec![DVec3::ZERO]).and_then(|p| p.with_radiance(r)).map_err(|source| SceneError::Light {
                path: label.into(),
                light: format!("manifest light {index}"),
                source,
            })?;
        }
    }
    if let Some(c) = &raw.camera {
        c.check().map_err(merr)?;
    }
    Ok(())
}

fn stem(path: &Path) -> String {
    path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string()
}

fn load_obj_scene(path: &Path, name: Option<String>, o: &ObjOptions) -> Result<Scene, SceneError> {
    let mesh = obj::read_obj(path, &o.names())?;
    scene_of_mesh(path, name.unwrap_or_else(|| stem(path)), mesh, o)
}

fn load_manifest(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io { path: path.into(), source })?;
    let merr = |m: String| SceneError::Manifest { path: path.into(), message: m };
    let raw: manifest::RawManifest = toml::from_str(&text).map_err(|e| merr(e.to_string().trim_end().to_string()))?;
    check_raw(path, &raw)?;
    let classes = match &raw.classes {
        None => ClassSpec::Auto,
        Some(c) => c.parse().map_err(|e| merr(format!("`classes`: {e}")))?,
    };
    let receivers = match &raw.receivers {
        None => Receivers::Facing,
        Some(r) => r.parse().map_err(|e| merr(format!("`receivers`: {e}")))?,
    };
    let obj_path = path.parent().unwrap_or(Path::new(".")).join(&raw.obj);
    let name = Some(raw.name.clone().unwrap_or_else(|| stem(path)));
    let entries = raw
        .lights()
        .iter()
        .enumerate()
        .map(|(index, l)| match (&l.object, &l.vertices) {
            (Some(n), _) => LightEntry::Object { name: n.clone(), radiance: l.radiance },
            (None, vs) => LightEntry::Vertices {
                vertices: vs.iter().flatten().map(|v| DVec3::from_array(*v)).collect(),
                radiance: l.radiance,
                index,
            },
        })
        .collect();
    let o = ObjOptions {
        entries,
        weld: raw.weld,
        light_plane_tolerance: raw.light_plane_tolerance.unwrap_or(DEFAULT_LIGHT_PLANE_TOLERANCE),
    };
    let mut scene = load_obj_scene(&obj_path, name, &o)?;
    scene.classes = classes;
    scene.receivers = receivers;
    scene.camera = raw.camera;
    scene.source = path.to_path_buf();
    Ok(scene)
}
