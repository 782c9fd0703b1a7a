//! Lighting at a point: the irradiance of the part of the light it sees.
//!
//! For a polygon light the visible part is found by **backprojection**: the
//! light polygon, clipped to the receiver's front half-space, minus the
//! central projections from the point onto the light plane of every occluder
//! between the point and the light. Candidate occluders come from the
//! acceleration structure through one convex-volume query (the pyramid of
//! the point and the light); each is clipped to the pyramid in floating
//! point and projected. The difference is a polygon boolean done by
//! `i_overlay` on a 64-bit integer grid fitted to the light (relative
//! precision about 2⁻⁵⁰ of the light's size). The irradiance is then
//! Lambert's closed form over the visible polygons:
//!
//! `E(x) = L ∫ V(x, y) cos θx cos θy / |x − y|² dA_y = (L / 2) Σ_i β_i (γ_i · n)`
//!
//! summed over each visible contour (holes subtracted), with `β_i` the angle
//! the contour's edge `i` subtends at `x` and `γ_i` the unit normal of the
//! plane through `x` and that edge.
//!
//! A mesh vertex is lit as the limit from inside one of its triangles: it is
//! moved by 10⁻¹⁰ of the scene diagonal towards that triangle's centroid
//! (and 10⁻¹³ along the normal), so a wall standing on a floor shadows the
//! floor's vertices at its foot as it shadows the floor next to them, and a
//! vertex on a D0 line gets the value of its side.
//!
//! [`Shader::monte_carlo`] estimates the same integral by sampling the light
//! and casting shadow segments against the same candidate occluders: the
//! independent reference of the tests and of `cargo xtask compare`.

use crate::{Mesh, MeshError, uf_root};
use glam::DVec3;
use i_overlay::core::fill_rule::FillRule;
use i_overlay::core::overlay_rule::OverlayRule;
use i_overlay::core::solver::{Precision, Solver, Strategy};
use i_overlay::float::overlay::{FloatOverlay, OverlayOptions};
use penumbra_accel::util::clip_polygon;
use penumbra_accel::{Accelerator, ConvexVolume, QueryStats, Scratch};
use penumbra_geom::Plane;
use penumbra_scene::{Light, LightKind, Scene};
use rayon::prelude::*;

/// Which part of the light a point sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum Region {
    /// None of it (including a light wholly behind the receiver).
    Umbra = 0,
    /// Part of it.
    Penumbra = 1,
    /// All of it that lies in front of the receiver.
    Lit = 2,
}

/// The lighting at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shade {
    /// Irradiance on the receiver's front side.
    pub irradiance: f64,
    /// Umbra, penumbra or lit.
    pub region: Region,
    /// Occluder candidates the structure returned.
    pub candidates: u32,
}

/// A Monte Carlo estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The mean of the samples.
    pub mean: f64,
    /// The standard error of the mean.
    pub std_error: f64,
}

/// The lighting of a mesh.
#[derive(Clone, Debug, Default)]
pub struct Lighting {
    /// Per mesh vertex: irradiance.
    pub irradiance: Vec<f64>,
    /// Per mesh triangle: the region at its centroid.
    pub region: Vec<Region>,
    /// Occluder candidates over all evaluations (vertices and centroids).
    pub candidates: u64,
    /// Evaluations (vertices and centroids).
    pub evaluations: u64,
    /// With several lights: per light, per mesh triangle, its region for
    /// that light (`region` is then umbra where every light's is, lit where
    /// every light's is, else penumbra). Empty for one light.
    pub light_regions: Vec<Vec<Region>>,
}

/// The region of several lights' regions: umbra where each is umbra, lit
/// where each is lit, else penumbra.
fn combined(a: Region, b: Region) -> Region {
    if a == b { a } else { Region::Penumbra }
}

/// The lighting of `mesh` by every light of `scene`: per light `light` is
/// [`Shader::shade_mesh`] (`exact`) or [`Shader::monte_carlo_lighting`] with
/// that many samples; irradiance is the sum over the lights, the region
/// their combination, and each light's region is kept when there are several.
pub fn light_mesh(
    scene: &Scene,
    accel: &dyn Accelerator,
    mesh: &Mesh,
    samples: Option<usize>,
) -> Result<Lighting, MeshError> {
    let mut total: Option<Lighting> = None;
    let mut regions = Vec::new();
    for k in 0..scene.lights.len().max(1) {
        let sh = Shader::of_light(scene, accel, k)?;
        let l = match samples {
            None => sh.shade_mesh(mesh),
            Some(n) => sh.monte_carlo_lighting(mesh, n),
        };
        regions.push(l.region.clone());
        match &mut total {
            None => total = Some(l),
            Some(t) => {
                for (e, x) in t.irradiance.iter_mut().zip(&l.irradiance) {
                    *e += x;
                }
                for (r, x) in t.region.iter_mut().zip(&l.region) {
                    *r = combined(*r, *x);
                }
                t.candidates += l.candidates;
                t.evaluations += l.evaluations;
            }
        }
    }
    let mut total = total.expect("a scene has a light");
    if regions.len() > 1 {
        total.light_regions = regions;
    }
    Ok(total)
}

#[derive(Clone)]
enum LightGeom {
    Polygon {
        vertices: Vec<DVec3>,
        /// Unit normal towards the emitting side; the plane is `n · y = d`.
        n: DVec3,
        d: f64,
        /// In-plane frame, counter-clockwise seen from the emitting side.
        e1: DVec3,
        e2: DVec3,
        area: f64,
    },
    Point(DVec3),
}

/// Per-thread buffers of a shader.
#[derive(Default)]
pub struct ShadeScratch {
    scratch: Scratch,
    cands: Vec<u32>,
    clip: [Vec<DVec3>; 2],
    occluders: Vec<Vec<[f64; 2]>>,
    parity: Vec<u32>,
}

/// Lights points of a scene; occluders through `accel` (built over the
/// scene's triangles in order).
#[derive(Clone)]
pub struct Shader<'a> {
    scene: &'a Scene,
    accel: &'a dyn Accelerator,
    light: LightGeom,
    radiance: f64,
    nudge: f64,
    margin: f64,
    /// Per face: its closed component, when it lies on a closed,
    /// consistently oriented surface that does not enclose the light.
    closed: std::sync::Arc<Vec<Option<u32>>>,
}

/// Where the segment `p → q` crosses triangle `t`: `Some(true)` through its
/// interior, `Some(false)` not at all, `None` too near its border or an end
/// of the segment to tell (relative 1e-9).
fn crossing(p: DVec3, q: DVec3, t: &[DVec3; 3]) -> Option<bool> {
    let (a, u, v, tt) = moller_trumbore(p, q, t);
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let d = q - p;
    if a.abs() <= 1e-12 * d.length() * e1.length() * e2.length() {
        // Parallel: crossing only if in its plane, which parity cannot use.
        let n = e1.cross(e2);
        return if n.dot(p - t[0]).abs() <= 1e-12 * n.length() * d.length() { None } else { Some(false) };
    }
    let eps = 1e-9;
    let clear = |x: f64| x < -eps || x > eps;
    if !(clear(u) && clear(v) && clear(1.0 - u - v) && clear(tt) && clear(1.0 - tt)) {
        // Near an edge or an end: decided only when clearly outside.
        let out = u < -eps || v < -eps || u + v > 1.0 + eps || tt < -eps || tt > 1.0 + eps;
        return if out { Some(false) } else { None };
    }
    Some(u > 0.0 && v > 0.0 && u + v < 1.0 && tt > 0.0 && tt < 1.0)
}

/// Per face, its component if that component is a closed surface (every
/// edge shared by exactly two of its faces, traversed in opposite
/// directions) whose bounded region does not hold `outside` (a point of
/// the light: a face through the light is refused at load, so the light is
/// wholly inside or wholly outside each such region).
fn closed_components(scene: &Scene, outside: DVec3) -> Vec<Option<u32>> {
    let n = scene.triangles.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let mut open = vec![false; n];
    for e in &scene.adjacency.edges {
        let forward = |t: u32| {
            let ids = scene.triangles[t as usize];
            (0..3).any(|k| ids[k] == e.v[0] && ids[(k + 1) % 3] == e.v[1])
        };
        if e.faces.len() != 2 || forward(e.faces[0]) == forward(e.faces[1]) {
            for &f in &e.faces {
                open[f as usize] = true;
            }
        }
        for w in e.faces.windows(2) {
            let (a, b) = (uf_root(&mut parent, w[0]), uf_root(&mut parent, w[1]));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    let roots: Vec<u32> = (0..n as u32).map(|f| uf_root(&mut parent, f)).collect();
    let mut bad = vec![false; n];
    for f in 0..n {
        if open[f] {
            bad[roots[f] as usize] = true;
        }
    }
    // Parity of a ray from the light point to far away, per component; a
    // component whose parity cannot be told (the ray grazes it) is not used.
    let (lo, hi) = scene.bounds();
    let far = outside + DVec3::new(0.5377, 0.8123, 0.2257).normalize() * 4.0 * (hi - lo).length().max(1.0);
    let mut parity = vec![0u32; n];
    for (f, &r) in roots.iter().enumerate() {
        let r = r as usize;
        if bad[r] {
            continue;
        }
        match crossing(outside, far, &scene.triangle(f as u32)) {
            Some(true) => parity[r] += 1,
            Some(false) => {}
            None => bad[r] = true,
        }
    }
    roots.iter().map(|&r| (!bad[r as usize] && parity[r as usize].is_multiple_of(2)).then_some(r)).collect()
}

/// Lambert's form for one closed contour seen from `x` with normal `n`:
/// `½ |Σ β_i (γ_i · n)|` (the contour lies in front of `x`'s plane).
fn contour_factor(x: DVec3, n: DVec3, pts: &[DVec3]) -> f64 {
    let m = pts.len();
    let mut s = 0.0;
    for i in 0..m {
        let (a, b) = (pts[i] - x, pts[(i + 1) % m] - x);
        let c = a.cross(b);
        let cl = c.length();
        if cl == 0.0 {
            continue;
        }
        let beta = cl.atan2(a.dot(b));
        s += beta * c.dot(n) / cl;
    }
    0.5 * s.abs()
}

fn signed_area(p: &[[f64; 2]]) -> f64 {
    let m = p.len();
    (0..m).map(|i| p[i][0] * p[(i + 1) % m][1] - p[(i + 1) % m][0] * p[i][1]).sum::<f64>() * 0.5
}

/// Whether the segment `p → q` passes through triangle `t`
/// (Möller–Trumbore), hits within a relative 1e-13 of `p` (nearer than an
/// evaluation point's nudge) or 1e-9 of `q` (geometry in the light's plane,
/// as the exact pyramid's light cap) not counted.
fn segment_hits(p: DVec3, q: DVec3, t: &[DVec3; 3]) -> bool {
    let (det, u, v, tt) = moller_trumbore(p, q, t);
    det.abs() >= 1e-300 && (0.0..=1.0).contains(&u) && v >= 0.0 && u + v <= 1.0 && tt > 1e-13 && tt < 1.0 - 1e-9
}

/// Möller–Trumbore for the segment `p → q` and triangle `t`: the
/// determinant, the barycentrics `u`, `v` of the hit and its parameter along
/// the segment (the last three meaningless when the determinant is 0).
fn moller_trumbore(p: DVec3, q: DVec3, t: &[DVec3; 3]) -> (f64, f64, f64, f64) {
    let d = q - p;
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let h = d.cross(e2);
    let a = e1.dot(h);
    let f = 1.0 / a;
    let s = p - t[0];
    let qv = s.cross(e1);
    (a, f * s.dot(h), f * d.dot(qv), f * e2.dot(qv))
}

/// Triangle `tri` clipped to the inside of every plane of `planes` (see
/// [`clip_shared`]) in the buffers `buf`; empty when less than a polygon
/// is left.
fn clip_chain<'b>(tri: &[DVec3; 3], planes: &[Plane], buf: &'b mut [Vec<DVec3>; 2]) -> &'b [DVec3] {
    buf[0].clear();
    buf[0].extend_from_slice(tri);
    let mut cur = 0;
    for p in planes {
        if buf[cur].iter().all(|&v| p.distance(v) <= 0.0) {
            continue;
        }
        let [a, b] = buf;
        let (src, dst) = if cur == 0 { (&*a, b) } else { (&*b, a) };
        clip_shared(src, p, dst);
        cur = 1 - cur;
        if buf[cur].len() < 3 {
            return &[];
        }
    }
    &buf[cur]
}

/// `poly` clipped to `p`'s inside (`n · x ≤ d`) into `out`, each cut point computed
/// from its edge's end points in a fixed order, so two occluders that share
/// an edge cut it at bit-identical points (and their outlines cancel there).
fn clip_shared(poly: &[DVec3], p: &Plane, out: &mut Vec<DVec3>) {
    out.clear();
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        let (da, db) = (p.distance(a), p.distance(b));
        if da <= 0.0 {
            out.push(a);
        }
        if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
            let (a, b, da, db) = if a.to_array().map(f64::to_bits) < b.to_array().map(f64::to_bits) {
                (a, b, da, db)
            } else {
                (b, a, db, da)
            };
            out.push(a + (b - a) * (da / (da - db)));
        }
    }
}

/// Closed contour `c` clipped to the box `lo..hi` (Sutherland–Hodgman,
/// which keeps the winding number of every point inside the box); `None`
/// when nothing is left.
fn clip_box(mut c: Vec<[f64; 2]>, lo: [f64; 2], hi: [f64; 2]) -> Option<Vec<[f64; 2]>> {
    for (k, bound, keep_below) in [(0, hi[0], true), (0, lo[0], false), (1, hi[1], true), (1, lo[1], false)] {
        let dist = |p: &[f64; 2]| if keep_below { p[k] - bound } else { bound - p[k] };
        let mut out = Vec::with_capacity(c.len() + 4);
        for i in 0..c.len() {
            let (a, b) = (c[i], c[(i + 1) % c.len()]);
            let (da, db) = (dist(&a), dist(&b));
            if da <= 0.0 {
                out.push(a);
            }
            if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
                let t = da / (da - db);
                let mut q = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                q[k] = bound;
                out.push(q);
            }
        }
        if out.len() < 3 {
            return None;
        }
        c = out;
    }
    Some(c)
}

/// The counter-clockwise polygons `polys` as closed contours with the same
/// winding number everywhere: each directed edge that some other polygon
/// traverses exactly backwards (a scene edge shared by two occluders whose
/// projections lie on either side of it) is cancelled with that edge, and
/// what remains is chained into cycles. The union under the non-zero rule
/// is unchanged; a connected patch of occluders becomes its outline, which
/// is what keeps the boolean small.
fn outlines(polys: &[Vec<[f64; 2]>]) -> Vec<Vec<[f64; 2]>> {
    /// A point by its bits.
    type Key = [u64; 2];
    /// An edge's end points (by key, then by position) and its direction.
    type Edge = (Key, Key, i32, [f64; 2], [f64; 2]);
    let key = |p: [f64; 2]| [p[0].to_bits(), p[1].to_bits()];
    // Each edge once, by its end points in key order, with +1 or -1 for its
    // direction; sums per edge are the edges that remain.
    let mut edges: Vec<Edge> = Vec::new();
    for poly in polys {
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let (ka, kb) = (key(a), key(b));
            match ka.cmp(&kb) {
                std::cmp::Ordering::Less => edges.push((ka, kb, 1, a, b)),
                std::cmp::Ordering::Greater => edges.push((kb, ka, -1, b, a)),
                std::cmp::Ordering::Equal => {}
            }
        }
    }
    edges.sort_unstable_by_key(|e| (e.0, e.1));
    // Remaining directed edges (from, to), sorted by their start.
    let mut directed: Vec<(Key, Key, [f64; 2], [f64; 2])> = Vec::new();
    let mut i = 0;
    while i < edges.len() {
        let mut j = i;
        let mut sum = 0;
        while j < edges.len() && (edges[j].0, edges[j].1) == (edges[i].0, edges[i].1) {
            sum += edges[j].2;
            j += 1;
        }
        let (ka, kb, _, a, b) = edges[i];
        for _ in 0..sum.unsigned_abs() {
            directed.push(if sum > 0 { (ka, kb, a, b) } else { (kb, ka, b, a) });
        }
        i = j;
    }
    directed.sort_unstable_by_key(|e| (e.0, e.1));
    let mut used = vec![false; directed.len()];
    // The first unused edge out of `k`.
    let next_out = |k: [u64; 2], used: &[bool]| {
        let lo = directed.partition_point(|e| e.0 < k);
        (lo..directed.len()).take_while(|&i| directed[i].0 == k).find(|&i| !used[i])
    };
    let mut contours = Vec::new();
    for s0 in 0..directed.len() {
        if used[s0] {
            continue;
        }
        used[s0] = true;
        let start = directed[s0].0;
        let mut contour = vec![directed[s0].2];
        let mut cur = s0;
        // Every vertex has as many edges in as out, so the walk returns.
        while directed[cur].1 != start {
            contour.push(directed[cur].3);
            match next_out(directed[cur].1, &used) {
                Some(n) => {
                    used[n] = true;
                    cur = n;
                }
                None => break,
            }
        }
        if contour.len() >= 3 {
            contours.push(contour);
        }
    }
    contours
}

/// Whether some witness point of the convex polygon `light` (counter-
/// clockwise) lies farther than 1e-6 of its size outside every convex
/// polygon of `covers` (counter-clockwise too, as the occluder parts are
/// turned before they are kept), and inside `light` by as much:
/// then a disc around it is visible. The witnesses: the centroid, and each
/// vertex and edge midpoint moved a tenth of the way to the centroid.
fn uncovered_witness(light: &[[f64; 2]], covers: &[Vec<[f64; 2]>]) -> bool {
    let m = light.len() as f64;
    let c = light.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / m, a[1] + p[1] / m]);
    let size = light.iter().map(|p| (p[0] - c[0]).abs().max((p[1] - c[1]).abs())).fold(0.0, f64::max);
    let delta = 1e-6 * size;
    // Signed distance of `w` inside the counter-clockwise convex polygon
    // `poly` (negative outside).
    let depth = |poly: &[[f64; 2]], w: [f64; 2]| -> f64 {
        let n = poly.len();
        let mut d = f64::INFINITY;
        for i in 0..n {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len = ex.hypot(ey);
            if len > 0.0 {
                d = d.min((ex * (w[1] - a[1]) - ey * (w[0] - a[0])) / len);
            }
        }
        d
    };
    let toward = |p: [f64; 2]| [p[0] + 0.1 * (c[0] - p[0]), p[1] + 0.1 * (c[1] - p[1])];
    let n = light.len();
    std::iter::once(c)
        .chain((0..n).map(|i| toward(light[i])))
        .chain((0..n).map(|i| {
            let (a, b) = (light[i], light[(i + 1) % n]);
            toward([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])])
        }))
        .any(|w| depth(light, w) > delta && covers.iter().all(|p| depth(p, w) < -delta))
}

/// A small deterministic generator (SplitMix64) for the Monte Carlo samples.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

impl<'a> Shader<'a> {
    /// A shader of `scene`'s light (`scene.light`). Segment lights have no
    /// area and are refused.
    pub fn new(scene: &'a Scene, accel: &'a dyn Accelerator) -> Result<Shader<'a>, MeshError> {
        Shader::with_light(scene, accel, &scene.light)
    }

    /// A shader of light `k` of `scene.lights`.
    pub fn of_light(scene: &'a Scene, accel: &'a dyn Accelerator, k: usize) -> Result<Shader<'a>, MeshError> {
        Shader::with_light(scene, accel, scene.lights.get(k).unwrap_or(&scene.light))
    }

    fn with_light(scene: &'a Scene, accel: &'a dyn Accelerator, l: &Light) -> Result<Shader<'a>, MeshError> {
        let vs = l.vertices();
        let light = match l.kind() {
            LightKind::Segment => return Err(MeshError::SegmentLight),
            LightKind::Point => LightGeom::Point(vs[0]),
            LightKind::Polygon => {
                let mut nrm = DVec3::ZERO;
                for i in 1..vs.len() - 1 {
                    nrm += (vs[i] - vs[0]).cross(vs[i + 1] - vs[0]);
                }
                let area = 0.5 * nrm.length();
                let n = nrm.normalize();
                let e1 = (vs[1] - vs[0]).normalize();
                LightGeom::Polygon { vertices: vs.to_vec(), n, d: n.dot(vs[0]), e1, e2: n.cross(e1), area }
            }
        };
        let (lo, hi) = scene.bounds();
        let diag = (hi - lo).length();
        let c = vs.iter().copied().sum::<DVec3>() / vs.len() as f64;
        let closed = std::sync::Arc::new(closed_components(scene, c));
        Ok(Shader { scene, accel, light, radiance: l.radiance(), nudge: 1e-10 * diag, margin: 1e-9 * diag, closed })
    }

    /// How many faces lie on closed surfaces that do not enclose the light
    /// (those the closed-surface shortcut can leave out when turned away).
    pub fn closed_faces(&self) -> usize {
        self.closed.iter().filter(|c| c.is_some()).count()
    }

    /// This shader without the closed-surface shortcut: every candidate
    /// occluder is projected (slower, the same values; for checking it).
    pub fn exhaustive(&self) -> Shader<'a> {
        Shader { closed: std::sync::Arc::new(vec![None; self.scene.triangles.len()]), ..self.clone() }
    }

    /// This shader for the vertices of `mesh`: its evaluation points moved
    /// ten times the mesh's snap distance (a snapped vertex may lie that far
    /// off the line it stands for, and must still be lit from its side).
    pub fn for_mesh(&self, mesh: &Mesh) -> Shader<'a> {
        Shader { nudge: self.nudge.max(10.0 * mesh.snap), ..self.clone() }
    }

    /// The evaluation point for `x` on a receiver with normal `n`: moved
    /// towards `inward` (a point inside the receiving triangle) and, a
    /// thousand times less, off the surface. The limit from inside comes
    /// first: moved off the surface as far as along it, a vertex at the foot
    /// of an occluder sloping at less than 45° would leave the occluder.
    fn evaluation_point(&self, x: DVec3, n: DVec3, inward: Option<DVec3>) -> DVec3 {
        match inward.and_then(|c| (c - x).try_normalize()) {
            Some(towards) => x + self.nudge * (towards + 1e-3 * n),
            None => x + self.nudge * n,
        }
    }

    /// The pyramid of `x` and `poly` (counter-clockwise seen from `x`),
    /// capped just in front of the light plane and just in front of `x`.
    fn pyramid(&self, x: DVec3, poly: &[DVec3], ln: DVec3, ld: f64) -> Vec<Plane> {
        let c = poly.iter().copied().sum::<DVec3>() / poly.len() as f64;
        let mut planes = Vec::with_capacity(poly.len() + 2);
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let mut nn = (a - x).cross(b - x);
            if nn.dot(c - x) > 0.0 {
                nn = -nn;
            }
            if let Some(p) = Plane::try_new(nn, x) {
                planes.push(p);
            }
        }
        // The light cap a relative 1e-9 of the height inside: what lies in
        // the light's plane (a ceiling around a light set into it) does not
        // occlude, as a segment from the point to the light meets it only at
        // its end. The near cap a relative 1e-12 from `x`, far nearer than
        // the nudge of an evaluation point (1e-10 of the diagonal or more).
        let h = ln.dot(x) - ld;
        planes.push(Plane { n: -ln, d: -ld - h * 1e-9 });
        planes.push(Plane { n: ln, d: ld + h * (1.0 - 1e-12) });
        planes
    }

    fn candidates(&self, planes: &[Plane], s: &mut ShadeScratch) {
        let q = ConvexVolume { planes: planes.iter().map(|p| Plane { n: p.n, d: p.d + self.margin }).collect() };
        s.cands.clear();
        let mut qs = QueryStats::default();
        self.accel.query_volume(&q, &mut s.scratch, &mut s.cands, &mut qs);
        s.cands.sort_unstable();
        s.cands.dedup();
    }

    /// The lighting at `x` on the front of a receiver with unit normal `n`:
    /// `face`, when given, is the receiving scene face (it does not occlude
    /// its own points) and `inward` a point inside it.
    pub fn at(&self, x: DVec3, n: DVec3, face: Option<u32>, inward: Option<DVec3>, s: &mut ShadeScratch) -> Shade {
        self.evaluate(x, n, face, inward, false, s).expect("a full evaluation always decides")
    }

    /// The region at `x` (as [`Shader::at`] gives it; the irradiance of the
    /// result is 0 unless the point is lit), decided without the polygon
    /// difference when it can be: lit when no occluder's part in the pyramid
    /// has area, umbra when one covers the light, penumbra when a witness
    /// point of the light lies farther than 1e-6 of the light's size outside
    /// every occluder's projected part (a disc of that radius is then
    /// visible, far above the 1e-12 relative area below which [`Shader::at`]
    /// calls a point umbra); otherwise as [`Shader::at`].
    pub fn region_at(&self, x: DVec3, n: DVec3, face: Option<u32>, s: &mut ShadeScratch) -> Shade {
        match self.evaluate(x, n, face, None, true, s) {
            Some(sh) => sh,
            None => self.at(x, n, face, None, s),
        }
    }

    /// [`Shader::at`], or with `region_only` [`Shader::region_at`]'s cheap
    /// decision (`None`: undecided).
    fn evaluate(
        &self,
        x: DVec3,
        n: DVec3,
        face: Option<u32>,
        inward: Option<DVec3>,
        region_only: bool,
        s: &mut ShadeScratch,
    ) -> Option<Shade> {
        let xe = self.evaluation_point(x, n, inward);
        let dark = Shade { irradiance: 0.0, region: Region::Umbra, candidates: 0 };
        match &self.light {
            LightGeom::Point(p) => {
                let d = *p - xe;
                let cos = n.dot(d);
                if cos <= 0.0 {
                    return Some(dark);
                }
                let r = d.length();
                // A thin box around the shadow segment.
                let mut planes = Vec::new();
                let dir = d / r;
                let side = dir.any_orthonormal_pair();
                for a in [side.0, -side.0, side.1, -side.1] {
                    planes.push(Plane { n: a, d: a.dot(xe) + self.margin });
                }
                planes.push(Plane { n: dir, d: dir.dot(*p) });
                planes.push(Plane { n: -dir, d: -dir.dot(xe) });
                self.candidates(&planes, s);
                let blocked = s.cands.iter().any(|&g| Some(g) != face && segment_hits(xe, *p, &self.scene.triangle(g)));
                let candidates = s.cands.len() as u32;
                if blocked {
                    return Some(Shade { candidates, ..dark });
                }
                Some(Shade { irradiance: self.radiance * cos / (r * r * r), region: Region::Lit, candidates })
            }
            LightGeom::Polygon { vertices, n: ln, d: ld, e1, e2, area } => {
                if ln.dot(xe) <= *ld {
                    return Some(dark);
                }
                // The light in front of the receiver.
                let front = Plane { n: -n, d: -n.dot(xe) };
                let poly = clip_polygon(vertices, &front, 0.0);
                if poly.len() < 3 {
                    return Some(dark);
                }
                let origin = vertices[0];
                let to2d = |y: DVec3| [(y - origin).dot(*e1), (y - origin).dot(*e2)];
                let to3d = |p: &[f64; 2]| origin + p[0] * *e1 + p[1] * *e2;
                let poly2: Vec<[f64; 2]> = poly.iter().map(|&y| to2d(y)).collect();
                let parea = signed_area(&poly2);
                if parea <= 1e-14 * area {
                    return Some(dark);
                }
                let planes = self.pyramid(xe, &poly, *ln, *ld);
                self.candidates(&planes, s);
                let candidates = s.cands.len() as u32;
                // Each occluder that meets the pyramid, projected whole (up to
                // the wide pyramid below): neighbouring occluders then share
                // their projected edges exactly and cancel there.
                let project = |y: DVec3| {
                    let t = (*ld - ln.dot(xe)) / ln.dot(y - xe);
                    to2d(xe + (y - xe) * t)
                };
                // A box around the light, 25% larger each way; occluders are
                // clipped to the wide pyramid of `xe` and that box (so their
                // projections are bounded and the box's sides lie off the
                // light), and to the light's side of `xe`.
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for p in &poly2 {
                    for k in 0..2 {
                        lo[k] = lo[k].min(p[k]);
                        hi[k] = hi[k].max(p[k]);
                    }
                }
                let m = 0.25 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
                let (lo, hi) = ([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
                let corners = [[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]].map(|p| to3d(&p));
                let wide = self.pyramid(xe, &corners, *ln, *ld);
                let mut k = 0;
                // Closed surfaces not enclosing the light: if the point is
                // outside one too (even parity along the segment to the
                // light's centre), every line to the light that meets it
                // meets a face turned towards the point first, so its faces
                // turned away need not be projected; if inside, it is dark.
                let centre = poly.iter().copied().sum::<DVec3>() / poly.len() as f64;
                let mut cull: Vec<(u32, bool)> = Vec::new();
                for &g in s.cands.iter() {
                    let Some(c) = self.closed[g as usize] else { continue };
                    let at = match cull.iter().position(|e| e.0 == c) {
                        Some(i) => i,
                        None => {
                            cull.push((c, true));
                            s.parity.push(0);
                            cull.len() - 1
                        }
                    };
                    if !cull[at].1 {
                        continue;
                    }
                    match crossing(xe, centre, &self.scene.triangle(g)) {
                        Some(true) => s.parity[at] += 1,
                        Some(false) => {}
                        None => cull[at].1 = false,
                    }
                }
                for (i, e) in cull.iter().enumerate() {
                    if e.1 && s.parity[i] % 2 == 1 {
                        s.parity.clear();
                        return Some(Shade { candidates, ..dark });
                    }
                }
                s.parity.clear();
                let ShadeScratch { cands, clip, occluders, .. } = s;
                for &g in cands.iter() {
                    if Some(g) == face {
                        continue;
                    }
                    let tri = self.scene.triangle(g);
                    if let Some(c) = self.closed[g as usize]
                        && cull.iter().any(|e| e.0 == c && e.1)
                        && (tri[1] - tri[0]).cross(tri[2] - tri[0]).dot(xe - tri[0]) < 0.0
                    {
                        continue;
                    }
                    // Wholly outside one plane of the pyramid: not an occluder.
                    if planes.iter().any(|p| tri.iter().all(|&v| p.distance(v) > 0.0)) {
                        continue;
                    }
                    // The part in the pyramid: none, negligible, or all of
                    // the light; else the wide part is the occluder.
                    let inside = clip_chain(&tri, &planes, clip);
                    if inside.is_empty() {
                        continue;
                    }
                    let m = inside.len();
                    let a = 0.5
                        * (0..m)
                            .map(|i| {
                                let (p, q) = (project(inside[i]), project(inside[(i + 1) % m]));
                                p[0] * q[1] - q[0] * p[1]
                            })
                            .sum::<f64>();
                    if a.abs() <= 1e-14 * parea {
                        continue;
                    }
                    if a.abs() >= parea * (1.0 - 1e-12) {
                        return Some(Shade { candidates, ..dark });
                    }
                    // (For the region alone, the part in the pyramid: it is
                    // convex, and only tested against witness points.)
                    let part = if region_only { inside } else { clip_chain(&tri, &wide, clip) };
                    if part.is_empty() {
                        continue;
                    }
                    if k == occluders.len() {
                        occluders.push(Vec::new());
                    }
                    let proj = &mut occluders[k];
                    proj.clear();
                    proj.extend(part.iter().map(|&y| project(y)));
                    if signed_area(proj) < 0.0 {
                        proj.reverse();
                    }
                    k += 1;
                }
                if k == 0 {
                    let e = self.radiance * contour_factor(x, n, &poly);
                    return Some(Shade { irradiance: e, region: Region::Lit, candidates });
                }
                if region_only {
                    let region =
                        if uncovered_witness(&poly2, &occluders[..k]) { Region::Penumbra } else { return None };
                    return Some(Shade { irradiance: 0.0, region, candidates });
                }
                let occluders: Vec<Vec<[f64; 2]>> =
                    outlines(&occluders[..k]).into_iter().filter_map(|c| clip_box(c, lo, hi)).collect();
                let solver = Solver { strategy: Strategy::List, precision: Precision::HIGH, multithreading: None };
                let shapes = FloatOverlay::<[f64; 2], i32>::from_subj_and_clip_custom(
                    &poly2,
                    &occluders,
                    OverlayOptions::default(),
                    solver,
                )
                .overlay(OverlayRule::Difference, FillRule::NonZero);
                let (mut total, mut visible) = (0.0, 0.0);
                for shape in &shapes {
                    for (k, contour) in shape.iter().enumerate() {
                        let pts: Vec<DVec3> = contour.iter().map(to3d).collect();
                        let (f, a) = (contour_factor(x, n, &pts), signed_area(contour).abs());
                        let sign = if k == 0 { 1.0 } else { -1.0 };
                        total += sign * f;
                        visible += sign * a;
                    }
                }
                let region = if visible <= 1e-12 * parea { Region::Umbra } else { Region::Penumbra };
                let irradiance = if region == Region::Umbra { 0.0 } else { (self.radiance * total).max(0.0) };
                Some(Shade { irradiance, region, candidates })
            }
        }
    }

    /// The irradiance at `x` (normal `n`) with nothing in the way: the whole
    /// light in front of the receiver (the upper bound of [`Shader::at`]).
    pub fn unoccluded(&self, x: DVec3, n: DVec3, inward: Option<DVec3>) -> f64 {
        let xe = self.evaluation_point(x, n, inward);
        match &self.light {
            LightGeom::Point(p) => {
                let d = *p - xe;
                let cos = n.dot(d);
                if cos <= 0.0 { 0.0 } else { self.radiance * cos / d.length().powi(3) }
            }
            LightGeom::Polygon { vertices, n: ln, d: ld, .. } => {
                if ln.dot(xe) <= *ld {
                    return 0.0;
                }
                let poly = clip_polygon(vertices, &Plane { n: -n, d: -n.dot(xe) }, 0.0);
                if poly.len() < 3 { 0.0 } else { self.radiance * contour_factor(x, n, &poly) }
            }
        }
    }

    /// A Monte Carlo estimate of [`Shader::at`]'s irradiance from `samples`
    /// uniform points of the light (a point light: its one visibility test),
    /// each tested for a shadow against the same candidate occluders.
    pub fn monte_carlo(
        &self,
        x: DVec3,
        n: DVec3,
        face: Option<u32>,
        inward: Option<DVec3>,
        samples: usize,
        seed: u64,
    ) -> Estimate {
        let LightGeom::Polygon { vertices, n: ln, d: ld, area, .. } = &self.light else {
            let e = self.at(x, n, face, inward, &mut ShadeScratch::default()).irradiance;
            return Estimate { mean: e, std_error: 0.0 };
        };
        let xe = self.evaluation_point(x, n, inward);
        if ln.dot(xe) <= *ld || samples == 0 {
            return Estimate { mean: 0.0, std_error: 0.0 };
        }
        let mut s = ShadeScratch::default();
        let planes = self.pyramid(xe, vertices, *ln, *ld);
        self.candidates(&planes, &mut s);
        // The light's fan triangles, chosen by area.
        let fan: Vec<[DVec3; 3]> =
            (1..vertices.len() - 1).map(|i| [vertices[0], vertices[i], vertices[i + 1]]).collect();
        let mut cum = Vec::with_capacity(fan.len());
        let mut acc = 0.0;
        for t in &fan {
            acc += 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
            cum.push(acc);
        }
        let mut rng = SplitMix(seed);
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..samples {
            let pick = rng.next_f64() * acc;
            let t = &fan[cum.partition_point(|&c| c < pick).min(fan.len() - 1)];
            let (r1, r2) = (rng.next_f64().sqrt(), rng.next_f64());
            let y = t[0] * (1.0 - r1) + t[1] * (r1 * (1.0 - r2)) + t[2] * (r1 * r2);
            // In front of the receiver and the light as seen from the
            // evaluation point (as the exact path clips the light), the
            // integrand at the point itself (where Lambert's form is taken).
            let de = y - xe;
            if n.dot(de) <= 0.0 || -ln.dot(de) <= 0.0 {
                continue;
            }
            let d = y - x;
            let r2len = d.length_squared();
            let (cx, cy) = (n.dot(d).max(0.0), (-ln.dot(d)).max(0.0));
            if s.cands.iter().any(|&g| Some(g) != face && segment_hits(xe, y, &self.scene.triangle(g))) {
                continue;
            }
            let v = self.radiance * area * cx * cy / (r2len * r2len);
            sum += v;
            sum2 += v * v;
        }
        let m = samples as f64;
        let mean = sum / m;
        let var = (sum2 / m - mean * mean).max(0.0);
        Estimate { mean, std_error: (var / m).sqrt() }
    }

    /// Per vertex, the Monte Carlo estimate of its irradiance with `samples`
    /// light samples (seeded by the vertex index), in parallel.
    pub fn monte_carlo_mesh(&self, mesh: &Mesh, samples: usize) -> Vec<f64> {
        let sh = self.for_mesh(mesh);
        (0..mesh.vertices.len())
            .into_par_iter()
            .map(|i| {
                let f = mesh.vertex_face[i];
                let n = mesh.group_normals[mesh.vertex_group[i] as usize];
                sh.monte_carlo(mesh.vertices[i], n, Some(f), Some(mesh.vertex_toward[i]), samples, i as u64).mean
            })
            .collect()
    }

    /// The lighting of every vertex (as the limit from inside its
    /// triangles, [`Mesh::vertex_toward`]) and the region of every triangle
    /// (at its centroid), in parallel.
    pub fn shade_mesh(&self, mesh: &Mesh) -> Lighting {
        let sh = self.for_mesh(mesh);
        let verts: Vec<Shade> = (0..mesh.vertices.len())
            .into_par_iter()
            .map_init(ShadeScratch::default, |s, i| {
                let f = mesh.vertex_face[i];
                let n = mesh.group_normals[mesh.vertex_group[i] as usize];
                sh.at(mesh.vertices[i], n, Some(f), Some(mesh.vertex_toward[i]), s)
            })
            .collect();
        let tris = self.centroid_shades(mesh);
        Lighting {
            irradiance: verts.iter().map(|s| s.irradiance).collect(),
            region: tris.iter().map(|s| s.region).collect(),
            candidates: verts.iter().chain(&tris).map(|s| s.candidates as u64).sum(),
            evaluations: (verts.len() + tris.len()) as u64,
            light_regions: Vec::new(),
        }
    }

    /// The lighting of every triangle's centroid, in parallel.
    fn centroid_shades(&self, mesh: &Mesh) -> Vec<Shade> {
        (0..mesh.triangles.len())
            .into_par_iter()
            .map_init(ShadeScratch::default, |s, t| {
                let [a, b, c] = mesh.triangle(t);
                let f = mesh.triangle_face[t];
                let n = mesh.group_normals[mesh.vertex_group[mesh.triangles[t][0] as usize] as usize];
                self.region_at((a + b + c) / 3.0, n, Some(f), s)
            })
            .collect()
    }

    /// The Monte Carlo lighting of a mesh: per vertex the estimate of
    /// [`Shader::monte_carlo_mesh`], per triangle the exact region at its
    /// centroid (the counts are those of the centroid evaluations).
    pub fn monte_carlo_lighting(&self, mesh: &Mesh, samples: usize) -> Lighting {
        let tris = self.centroid_shades(mesh);
        Lighting {
            irradiance: self.monte_carlo_mesh(mesh, samples),
            region: tris.iter().map(|s| s.region).collect(),
            candidates: tris.iter().map(|s| s.candidates as u64).sum(),
            evaluations: tris.len() as u64,
            light_regions: Vec::new(),
        }
    }
}
