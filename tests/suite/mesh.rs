//! The discontinuity mesh and its lighting, against references built here:
//! closed-form form factors, Monte Carlo, and geometric checks of the mesh
//! (curve coverage, tiling, watertightness) that do not use the mesher's own
//! bookkeeping.

use crate::common::scene;
use glam::DVec3;
use penumbra::accel::{Accelerator, BruteForce};
use penumbra::events::EventClass;
use penumbra::geom::Mode;
use penumbra::mesh::shade::{Region, Shader};
use penumbra::mesh::{Mesh, MeshOptions, build_mesh};
use penumbra::propagate::{Config, Curve, Generators, run};
use penumbra::scene::{Light, Receivers, Scene};
use proptest::prelude::*;
use std::collections::HashMap;
use std::path::Path;

fn v(x: f64, y: f64, z: f64) -> DVec3 {
    DVec3::new(x, y, z)
}

/// A run with every class on `s` (brute force), its mesh and the structure.
fn mesh_of(s: &Scene, opt: &MeshOptions) -> (Mesh, Box<dyn Accelerator>) {
    let tris = s.triangle_positions();
    let accel = penumbra::structures::build("kdop", &tris).unwrap();
    let cfg = Config {
        classes: "all".parse().unwrap(),
        mode: Mode::Fast,
        receivers: Receivers::Facing,
        threads: Some(2),
        ..Config::default()
    };
    let r = run(s, accel.as_ref(), &cfg, None).unwrap();
    (build_mesh(s, &r.curves, opt).unwrap(), accel)
}

/// A box with corners `lo`, `hi`, each side split into `k × k` squares (two
/// triangles each), normals outward (or inward if `inward`).
fn boxed(lo: DVec3, hi: DVec3, k: usize, inward: bool) -> Vec<[DVec3; 3]> {
    let mut out = Vec::new();
    let c = 0.5 * (lo + hi);
    for axis in 0..3 {
        for side in [0.0, 1.0] {
            let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
            let at = |i: usize, j: usize| {
                let mut p = [0.0; 3];
                p[axis] = lo[axis] + side * (hi[axis] - lo[axis]);
                p[a1] = lo[a1] + (hi[a1] - lo[a1]) * i as f64 / k as f64;
                p[a2] = lo[a2] + (hi[a2] - lo[a2]) * j as f64 / k as f64;
                DVec3::from_array(p)
            };
            for i in 0..k {
                for j in 0..k {
                    for mut t in
                        [[at(i, j), at(i + 1, j), at(i + 1, j + 1)], [at(i, j), at(i + 1, j + 1), at(i, j + 1)]]
                    {
                        let n = (t[1] - t[0]).cross(t[2] - t[0]);
                        let outward = n.dot(t[0] - c) > 0.0;
                        if outward == inward {
                            t.swap(1, 2);
                        }
                        out.push(t);
                    }
                }
            }
        }
    }
    out
}

/// A closed room (normals inward) with a closed box in it, lit by a square
/// light under its ceiling: every face of the input is on a closed manifold.
fn room_with_box(b_lo: DVec3, b_hi: DVec3) -> Scene {
    let mut tris = boxed(v(-4.0, 0.0, -4.0), v(4.0, 4.0, 4.0), 3, true);
    tris.extend(boxed(b_lo, b_hi, 1, false));
    let light = Light::new(vec![v(-0.5, 3.9, -0.5), v(0.5, 3.9, -0.5), v(0.5, 3.9, 0.5), v(-0.5, 3.9, 0.5)]).unwrap();
    Scene::build("room", Path::new("room"), &tris, light, None).unwrap()
}

fn seg_dist(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let d = b - a;
    let t = if d.length_squared() == 0.0 { 0.0 } else { ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0) };
    p.distance(a + t * d)
}

/// How far `p` is from curve `c` (its segment, or its exact arc sampled
/// densely).
fn curve_dist(c: &Curve, p: DVec3) -> f64 {
    match &c.arc {
        None => seg_dist(p, c.points[0], c.points[1]),
        Some(arc) => {
            let n = 4000;
            let pts: Vec<DVec3> =
                (0..=n).map(|i| arc.point(c.u[0] + (c.u[1] - c.u[0]) * i as f64 / n as f64)).collect();
            pts.windows(2).map(|w| seg_dist(p, w[0], w[1])).fold(f64::INFINITY, f64::min)
        }
    }
}

/// (i) every curve is a connected chain of mesh edges from a vertex at its
/// first end point to one at its second, every edge on the curve.
fn check_curves_covered(s: &Scene, mesh: &Mesh, opt: &MeshOptions) {
    let (lo, hi) = s.bounds();
    let diag = (hi - lo).length();
    let tol = (opt.arc_tolerance + 10.0 * opt.snap_tolerance) * diag;
    assert_eq!(mesh.stats.untraced, 0, "{:?}", mesh.stats);
    assert_eq!(mesh.stats.fallback_faces, 0, "{:?}", mesh.stats);
    assert_eq!(mesh.stats.border_splits, 0, "{:?}", mesh.stats);
    let mut by_curve: HashMap<u32, Vec<[u32; 2]>> = HashMap::new();
    for e in &mesh.curve_edges {
        by_curve.entry(e.curve).or_default().push(e.vertices);
    }
    let mut checked = 0;
    for (ci, c) in mesh.curves.iter().enumerate() {
        if c.points[0].distance(c.points[1]) <= 2.0 * opt.snap_tolerance * diag && c.arc.is_none() {
            continue;
        }
        let edges = by_curve.get(&(ci as u32)).unwrap_or_else(|| panic!("curve {ci} has no mesh edges: {c:?}"));
        for e in edges {
            for &i in e {
                let d = curve_dist(c, mesh.vertices[i as usize]);
                assert!(d <= tol, "curve {ci}: mesh vertex {i} is {d} off the curve");
            }
        }
        // The ends are vertices of the chain, and the chain connects them;
        // an end computed past its face's border (an EEE end located to its
        // parameter tolerance) is cut at the border, by less than 1e-5 of
        // the diagonal.
        let [p, q, r] = s.triangle(c.face);
        let nrm = (q - p).cross(r - p).normalize();
        let outside = |x: DVec3| {
            (0..3)
                .map(|k| {
                    let (u, w) = ([p, q, r][k], [p, q, r][(k + 1) % 3]);
                    -nrm.cross(w - u).normalize().dot(x - u)
                })
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let near = |x: DVec3| {
            let out = outside(x);
            assert!(out <= 1e-5 * diag, "curve {ci}: end {x} is {out} outside its face");
            let at = |i: u32| mesh.vertices[i as usize].distance(x);
            let best = edges.iter().flatten().copied().min_by(|&i, &j| at(i).total_cmp(&at(j))).unwrap();
            if out <= 0.5 * opt.snap_tolerance * diag {
                assert!(at(best) <= 2.0 * opt.snap_tolerance * diag, "curve {ci}: no vertex at its end {x}");
            }
            best
        };
        let (a, b) = (near(c.points[0]), near(c.points[1]));
        // Joined by position: a vertex on a D0 line has a copy per side.
        let at = |i: u32| mesh.vertices[i as usize].to_array().map(f64::to_bits);
        let (a, b) = (at(a), at(b));
        let mut seen = vec![a];
        let mut stack = vec![a];
        while let Some(x) = stack.pop() {
            for e in edges {
                for (p, q) in [(at(e[0]), at(e[1])), (at(e[1]), at(e[0]))] {
                    if p == x && !seen.contains(&q) {
                        seen.push(q);
                        stack.push(q);
                    }
                }
            }
        }
        assert!(seen.contains(&b), "curve {ci}: its mesh edges do not join its ends");
        checked += 1;
    }
    assert!(checked > 0);
}

/// (ii) the triangles of each face tile it: areas sum to the face's, every
/// triangle counter-clockwise seen from the face's front.
fn check_tiling(s: &Scene, mesh: &Mesh) {
    let mut area = vec![0.0; s.triangles.len()];
    for (t, &f) in mesh.triangle_face.iter().enumerate() {
        let [a, b, c] = mesh.triangle(t);
        let [p, q, r] = s.triangle(f);
        let n = (q - p).cross(r - p).normalize();
        let cr = (b - a).cross(c - a);
        assert!(cr.dot(n) > 0.0, "triangle {t} of face {f} is not counter-clockwise");
        area[f as usize] += 0.5 * cr.length();
    }
    for (f, got) in area.iter().enumerate() {
        let [p, q, r] = s.triangle(f as u32);
        let want = 0.5 * (q - p).cross(r - p).length();
        assert!((got - want).abs() <= 1e-9 * want, "face {f}: mesh area {got} vs {want}");
    }
}

/// (iii) on a closed manifold input, every mesh edge (by its end points'
/// positions) is shared by exactly two triangles, traversed in opposite
/// directions.
fn check_watertight(mesh: &Mesh) {
    let key = |p: DVec3| p.to_array().map(f64::to_bits);
    let mut count: HashMap<([u64; 3], [u64; 3]), i32> = HashMap::new();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (key(mesh.vertices[t[k] as usize]), key(mesh.vertices[t[(k + 1) % 3] as usize]));
            *count.entry((a, b)).or_insert(0) += 1;
        }
    }
    for (&(a, b), &n) in &count {
        assert_eq!(n, 1, "directed edge used {n} times");
        assert_eq!(count.get(&(b, a)), Some(&1), "edge {a:?}-{b:?} has no opposite (a T-junction or a hole)");
    }
}

#[test]
fn room_mesh_is_watertight_tiled_and_covers_its_curves() {
    let s = room_with_box(v(-1.3, 1.0, -0.7), v(0.9, 1.6, 1.1));
    for e in &s.adjacency.edges {
        assert_eq!(e.faces.len(), 2, "the test scene must be a closed manifold");
    }
    let opt = MeshOptions::default();
    let (mesh, _) = mesh_of(&s, &opt);
    assert!(mesh.stats.faces_with_curves > 5, "{:?}", mesh.stats);
    check_curves_covered(&s, &mesh, &opt);
    check_tiling(&s, &mesh);
    check_watertight(&mesh);
    // Refined, the same holds.
    let opt = MeshOptions { max_edge: Some(0.05), ..MeshOptions::default() };
    let (mesh, _) = mesh_of(&s, &opt);
    assert!(mesh.stats.refinement_vertices > 0);
    check_tiling(&s, &mesh);
    check_watertight(&mesh);
    check_curves_covered(&s, &mesh, &opt);
}

#[test]
fn committed_scenes_mesh_cover_and_tile() {
    for name in ["cornell_box.toml", "general.toml", "interior.toml"] {
        let s = scene(name);
        let opt = MeshOptions::default();
        let (mesh, _) = mesh_of(&s, &opt);
        check_curves_covered(&s, &mesh, &opt);
        check_tiling(&s, &mesh);
        // Each output triangle names its input triangle.
        for (t, &f) in mesh.triangle_face.iter().enumerate() {
            assert_eq!(mesh.source_face[t], s.source_faces[f as usize]);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(crate::common::cases(6)))]
    #[test]
    fn random_box_rooms_are_watertight(x in -2.5f64..1.5, y in 0.3f64..2.5, z in -2.5f64..1.5,
                                       w in 0.3f64..1.5, h in 0.1f64..1.0, d in 0.3f64..1.5) {
        check_box_room(x, y, z, w, h, d);
    }
}

/// The room with a `w × h × d` box at `(x, y, z)`: watertight, tiled, every
/// curve covered.
fn check_box_room(x: f64, y: f64, z: f64, w: f64, h: f64, d: f64) {
    let s = room_with_box(v(x, y, z), v(x + w, y + h, z + d));
    let opt = MeshOptions::default();
    let (mesh, _) = mesh_of(&s, &opt);
    check_watertight(&mesh);
    check_tiling(&s, &mesh);
    check_curves_covered(&s, &mesh, &opt);
}

/// The form factor of an `x × y` rectangle at height 1 seen from below one
/// of its corners, with the receiver facing it.
fn corner_ff(x: f64, y: f64) -> f64 {
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f64::consts::PI)
}

/// The irradiance (radiance 1) at the origin, facing +y, of the rectangle
/// `[x0, x1] × [z0, z1]` at height `h` (the corner decomposition).
fn rect_irradiance(x0: f64, x1: f64, z0: f64, z1: f64, h: f64) -> f64 {
    let f = |x: f64, z: f64| x.signum() * z.signum() * corner_ff(x.abs() / h, z.abs() / h);
    std::f64::consts::PI * (f(x1, z1) - f(x0, z1) - f(x1, z0) + f(x0, z0))
}

/// A floor and `extra` triangles under a square light `[-a, a]²` at height
/// `h`, radiance `l`.
fn lit_floor(a: f64, h: f64, l: f64, extra: &[[DVec3; 3]]) -> Scene {
    let mut tris = vec![[v(-50.0, 0.0, -50.0), v(-50.0, 0.0, 50.0), v(50.0, 0.0, 50.0)]];
    tris.push([v(-50.0, 0.0, -50.0), v(50.0, 0.0, 50.0), v(50.0, 0.0, -50.0)]);
    tris.extend_from_slice(extra);
    let light = Light::new(vec![v(-a, h, -a), v(a, h, -a), v(a, h, a), v(-a, h, a)]).unwrap().with_radiance(l).unwrap();
    Scene::build("floor", Path::new("floor"), &tris, light, None).unwrap()
}

#[test]
fn unoccluded_square_light_is_the_closed_form() {
    let (a, h, l) = (0.75, 2.5, 3.0);
    let s = lit_floor(a, h, l, &[]);
    let accel = BruteForce::build(&s.triangle_positions());
    let sh = Shader::new(&s, &accel).unwrap();
    let mut scratch = Default::default();
    for (px, pz) in [(0.0, 0.0), (0.3, -0.2), (1.7, 0.4), (-3.0, -2.0)] {
        let got = sh.at(v(px, 0.0, pz), DVec3::Y, Some(0), None, &mut scratch);
        let want = l * rect_irradiance(-a - px, a - px, -a - pz, a - pz, h);
        assert!((got.irradiance - want).abs() <= 1e-12 * want, "({px}, {pz}): {} vs {want}", got.irradiance);
        assert_eq!(got.region, Region::Lit);
    }
}

#[test]
fn half_plane_occluder_and_full_cover_are_analytic() {
    let (a, h) = (1.0, 3.0);
    // An occluder at height 1.2 covering x ≥ 0.1 (a large quad).
    let ho = 1.2;
    let occ = [
        [v(0.1, ho, -40.0), v(0.1, ho, 40.0), v(40.0, ho, 40.0)],
        [v(0.1, ho, -40.0), v(40.0, ho, 40.0), v(40.0, ho, -40.0)],
    ];
    let s = lit_floor(a, h, 1.0, &occ);
    let accel = BruteForce::build(&s.triangle_positions());
    let sh = Shader::new(&s, &accel).unwrap();
    let mut scratch = Default::default();
    for (px, pz) in [(0.0, 0.0), (-0.2, 0.3), (0.05, -0.4)] {
        // The occluder's edge x = 0.1 projects from the point to the light
        // plane at x = px + (0.1 - px) h / ho: the light left of it is seen.
        let cut = px + (0.1 - px) * h / ho;
        let got = sh.at(v(px, 0.0, pz), DVec3::Y, Some(0), None, &mut scratch);
        let want = rect_irradiance(-a - px, cut.min(a) - px, -a - pz, a - pz, h);
        assert!((got.irradiance - want).abs() <= 1e-8 * want, "({px}, {pz}): {} vs {want}", got.irradiance);
        assert_eq!(got.region, Region::Penumbra);
    }
    // Far under the occluder: fully covered.
    let got = sh.at(v(5.0, 0.0, 0.0), DVec3::Y, Some(0), None, &mut scratch);
    assert_eq!((got.irradiance, got.region), (0.0, Region::Umbra));
    // Two occluders that cover the light only together (no single one does).
    let occ2 = [
        [v(-9.0, 1.0, -9.0), v(-9.0, 1.0, 9.0), v(9.0, 1.0, 9.0)],
        [v(-9.0, 1.0, -9.0), v(9.0, 1.0, 9.0), v(9.0, 1.0, -9.0)],
    ];
    let s = lit_floor(a, h, 1.0, &occ2);
    let accel = BruteForce::build(&s.triangle_positions());
    let sh = Shader::new(&s, &accel).unwrap();
    let got = sh.at(v(0.0, 0.0, 0.0), DVec3::Y, Some(0), None, &mut scratch);
    assert_eq!((got.irradiance, got.region), (0.0, Region::Umbra));
}

/// The centroids' region shortcut (`Shader::region_at`) against the full
/// evaluation, on the configurations where it decides differently: a gap
/// between two occluders that misses every witness point (the fallback must
/// find the penumbra), a gap through the light's centre (a witness sees it),
/// two occluders covering the light only together (umbra by the fallback),
/// and nothing in the way.
#[test]
fn the_region_shortcut_agrees_with_the_full_evaluation() {
    let (a, h, ho) = (1.0, 3.0, 1.5);
    // Two slabs at height `ho` leaving the strip z0 < z < z1 open; seen from
    // the origin, the light plane is 2× farther, so the gap projects to
    // 2 z0 < z < 2 z1 on the light.
    let slabs = |z0: f64, z1: f64| {
        let q = |za: f64, zb: f64| {
            [[v(-9.0, ho, za), v(-9.0, ho, zb), v(9.0, ho, zb)], [v(-9.0, ho, za), v(9.0, ho, zb), v(9.0, ho, za)]]
        };
        let mut t = q(-9.0, z0).to_vec();
        t.extend(q(z1, 9.0));
        t
    };
    let mut scratch = Default::default();
    // The gap -0.5 < z < -0.45 on the light: away from the centre (0, 0) and
    // from the witnesses moved a tenth in from the vertices and midpoints
    // (z = ±0.9, 0). Then the gap through the centre, and no gap.
    for (z0, z1, want) in
        [(-0.25, -0.225, Region::Penumbra), (-0.02, 0.02, Region::Penumbra), (0.0, 0.0, Region::Umbra)]
    {
        let s = lit_floor(a, h, 1.0, &slabs(z0, z1));
        let accel = BruteForce::build(&s.triangle_positions());
        let sh = Shader::new(&s, &accel).unwrap();
        let full = sh.at(v(0.0, 0.0, 0.0), DVec3::Y, Some(0), None, &mut scratch);
        let quick = sh.region_at(v(0.0, 0.0, 0.0), DVec3::Y, Some(0), &mut scratch);
        assert_eq!((full.region, quick.region), (want, want), "gap {z0} … {z1}");
    }
    let s = lit_floor(a, h, 1.0, &[]);
    let accel = BruteForce::build(&s.triangle_positions());
    let sh = Shader::new(&s, &accel).unwrap();
    assert_eq!(sh.region_at(v(0.3, 0.0, 0.0), DVec3::Y, Some(0), &mut scratch).region, Region::Lit);
    // Every centroid of the committed scenes' meshes (a sample).
    for name in ["interior.toml", "cornell_box.toml", "general.toml"] {
        let s = scene(name);
        let (mesh, accel) = mesh_of(&s, &MeshOptions::default());
        let sh = Shader::new(&s, accel.as_ref()).unwrap().for_mesh(&mesh);
        let mut seen = [0usize; 3];
        for t in (0..mesh.triangles.len()).step_by((mesh.triangles.len() / 4000).max(1)) {
            let [p, q, r] = mesh.triangle(t);
            let (c, f) = ((p + q + r) / 3.0, mesh.triangle_face[t]);
            let n = mesh.group_normals[mesh.vertex_group[mesh.triangles[t][0] as usize] as usize];
            let full = sh.at(c, n, Some(f), None, &mut scratch);
            let quick = sh.region_at(c, n, Some(f), &mut scratch);
            assert_eq!(quick.region, full.region, "{name} triangle {t}");
            seen[full.region as usize] += 1;
        }
        if name == "interior.toml" {
            assert!(seen.iter().all(|&k| k > 100), "{name}: every region occurs: {seen:?}");
        }
    }
}

/// (v) exact shading equals Monte Carlo within 4 standard errors (floored at
/// one sample's worth of the unoccluded irradiance, E₀ / N, where every
/// sample agreed) at 500 vertices spread over the mesh.
fn check_against_monte_carlo(name: &str) {
    let s = scene(name);
    let (mut mesh, mut accel) = mesh_of(&s, &MeshOptions::default());
    if mesh.vertices.len() < 1000 {
        // A small mesh (the Cornell box has ~200 vertices): refined, so the
        // 500 vertices are spread over every kind of place.
        (mesh, accel) = mesh_of(&s, &MeshOptions { max_edge: Some(0.03), ..MeshOptions::default() });
    }
    let sh = Shader::new(&s, accel.as_ref()).unwrap();
    let sh = sh.for_mesh(&mesh);
    // Enough samples that the sample variance is a fair estimate where only
    // a sliver of the light is seen (at 4,096 one vertex of the interior,
    // seeing 0.3 % of its light, came out 4.8 estimated errors off while
    // 20,000 samples agree with the exact value).
    let n = 16384;
    let stride = (mesh.vertices.len() / 500).max(1);
    let mut scratch = Default::default();
    let (mut checked, mut partial) = (0, 0);
    for i in (0..mesh.vertices.len()).step_by(stride).take(500) {
        let f = mesh.vertex_face[i];
        let nrm = mesh.group_normals[mesh.vertex_group[i] as usize];
        let inward = Some(mesh.vertex_toward[i]);
        let exact = sh.at(mesh.vertices[i], nrm, Some(f), inward, &mut scratch);
        let mc = sh.monte_carlo(mesh.vertices[i], nrm, Some(f), inward, n, 0x5eed + i as u64);
        let floor = sh.unoccluded(mesh.vertices[i], nrm, inward) / n as f64;
        let se = mc.std_error.max(floor);
        // Plus 1e-9 of the largest irradiance any light of this radiance
        // gives (L π): the exact value is taken at the vertex, the samples
        // at the point nudged off it, which differ by that much where the
        // light grazes the receiver.
        let eps = 1e-9 * s.light.radiance() * std::f64::consts::PI;
        assert!(
            (exact.irradiance - mc.mean).abs() <= 4.0 * se + eps,
            "{name} vertex {i}: exact {} vs Monte Carlo {} ± {}",
            exact.irradiance,
            mc.mean,
            mc.std_error
        );
        partial += usize::from(exact.region == Region::Penumbra);
        checked += 1;
    }
    assert!(checked >= 400 && partial >= 20, "{name}: {checked} vertices, {partial} in penumbra");
}

#[test]
fn exact_shading_matches_monte_carlo_on_the_interior() {
    check_against_monte_carlo("interior.toml");
}

#[test]
fn exact_shading_matches_monte_carlo_in_the_cornell_box() {
    check_against_monte_carlo("cornell_box.toml");
}

/// (vi) across a curve that is not a D0 discontinuity (no generating
/// feature on the receiver's plane), the irradiance just either side agrees
/// to within the step times a bound on its gradient.
#[test]
fn irradiance_is_continuous_across_non_d0_curves() {
    let s = room_with_box(v(-1.3, 1.0, -0.7), v(0.9, 1.6, 1.1));
    let (mesh, accel) = mesh_of(&s, &MeshOptions::default());
    let sh = Shader::new(&s, accel.as_ref()).unwrap();
    let mut scratch = Default::default();
    let emax = mesh
        .vertices
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let f = mesh.vertex_face[i];
            sh.at(p, mesh.group_normals[mesh.vertex_group[i] as usize], Some(f), None, &mut scratch).irradiance
        })
        .fold(0.0, f64::max);
    let delta = 1e-7;
    let mut checked = 0;
    for e in mesh.curve_edges.iter().step_by(3) {
        let c = &mesh.curves[e.curve as usize];
        let f = c.face;
        let [p, q, r] = s.triangle(f);
        let n = (q - p).cross(r - p).normalize();
        // D0: the box rests on nothing, so only curves on the box's own
        // faces can touch their generators; skip faces that share a plane
        // with any face of the box.
        let on_box = (12 * 9..s.triangles.len()).any(|g| {
            let [a, b, cc] = s.triangle(g as u32);
            let m = (b - a).cross(cc - a).normalize();
            (m.dot(p - a)).abs() < 1e-12 && m.cross(n).length() < 1e-12
        });
        if on_box {
            continue;
        }
        let (a, b) = (mesh.vertices[e.vertices[0] as usize], mesh.vertices[e.vertices[1] as usize]);
        let mid = 0.5 * (a + b);
        let side = n.cross(b - a).normalize();
        let [pa, pb] = [mid + delta * side, mid - delta * side];
        let inside = |x: DVec3| {
            (0..3).all(|k| {
                let (u, w) = ([p, q, r][k], [p, q, r][(k + 1) % 3]);
                (w - u).cross(x - u).dot(n) > 0.0
            })
        };
        if !inside(pa) || !inside(pb) {
            continue;
        }
        let ea = sh.at(pa, n, Some(f), None, &mut scratch).irradiance;
        let eb = sh.at(pb, n, Some(f), None, &mut scratch).irradiance;
        // The gradient of E is bounded by E_max times a few over the
        // distance to the light (≥ 2 here), so a jump above 1e-4 E_max
        // across 2e-7 is a discontinuity.
        assert!((ea - eb).abs() <= 1e-4 * emax, "curve {} ({:?}): {ea} vs {eb}", e.curve, c.class);
        checked += 1;
    }
    assert!(checked > 20, "{checked} curve edges checked");
}

#[test]
fn many_crossings_on_one_face_complete_with_the_exact_count() {
    // Floor face 0 is the triangle x ≤ z. 317 curves along x at z ∈ (0, 10)
    // for x ∈ [-20, -10], and 317 along z at x ∈ (-20, -10) for z ∈ [-1, 11]:
    // each pair crosses once inside the face, 317² = 100,489 crossings.
    let s = lit_floor(0.5, 3.0, 1.0, &[]);
    let k = 317;
    let curve = |i: usize, points: [DVec3; 2]| Curve {
        class: EventClass::Ve,
        event: i as u32,
        generators: Generators::Ve { light_vertex: 0, edge: 0 },
        face: 0,
        light: 0,
        u: [0.0, 1.0],
        points,
        arc: None,
    };
    let mut curves = Vec::new();
    for i in 0..k {
        let z = 10.0 * (i as f64 + 0.5) / k as f64;
        curves.push(curve(2 * i, [v(-20.0, 0.0, z), v(-10.0, 0.0, z)]));
        let x = -20.0 + 10.0 * (i as f64 + 0.5) / k as f64;
        curves.push(curve(2 * i + 1, [v(x, 0.0, -1.0), v(x, 0.0, 11.0)]));
    }
    let mesh = build_mesh(&s, &curves, &MeshOptions::default()).unwrap();
    assert_eq!(mesh.stats.crossings, k * k);
    assert_eq!((mesh.stats.untraced, mesh.stats.fallback_faces), (0, 0));
    check_tiling(&s, &mesh);
    // Every crossing point is a vertex.
    let at: std::collections::HashSet<[u64; 3]> =
        mesh.vertices.iter().map(|p| (*p * 1e6).round().to_array().map(|x| x as i64 as u64)).collect();
    for i in (0..k).step_by(29) {
        for j in (0..k).step_by(31) {
            let p = v(-20.0 + 10.0 * (j as f64 + 0.5) / k as f64, 0.0, 10.0 * (i as f64 + 0.5) / k as f64);
            assert!(at.contains(&(p * 1e6).round().to_array().map(|x| x as i64 as u64)), "no vertex at {p}");
        }
    }
}

#[test]
fn sliver_faces_and_awkward_lights_complete() {
    // A sliver (angle ~1e-13) standing in the light, with curves on it.
    let sliver = [v(-1.0, 1.0, 0.5), v(1.0, 1.0, 0.5 + 2e-12), v(1.0, 1.0, 0.5)];
    let occ = [v(-0.3, 2.0, -0.3), v(0.3, 2.0, -0.3), v(0.0, 2.0, 0.3)];
    let s = lit_floor(0.5, 3.0, 1.0, &[sliver, occ]);
    let (mesh, accel) = mesh_of(&s, &MeshOptions::default());
    check_tiling(&s, &mesh);
    let lit = Shader::new(&s, accel.as_ref()).unwrap().shade_mesh(&mesh);
    assert!(lit.irradiance.iter().all(|e| e.is_finite() && *e >= 0.0));

    // No receiver faces the light: the light shines up at a floor below it.
    let tris = [[v(-5.0, 0.0, -5.0), v(-5.0, 0.0, 5.0), v(5.0, 0.0, 5.0)]];
    let light = Light::new(vec![v(-0.5, 3.0, -0.5), v(-0.5, 3.0, 0.5), v(0.5, 3.0, 0.5), v(0.5, 3.0, -0.5)]).unwrap();
    let s = Scene::build("away", Path::new("away"), &tris, light, None).unwrap();
    let (mesh, accel) = mesh_of(&s, &MeshOptions::default());
    assert_eq!(mesh.triangles.len(), 1);
    let lit = Shader::new(&s, accel.as_ref()).unwrap().shade_mesh(&mesh);
    assert_eq!(lit.irradiance, vec![0.0; 3]);

    // A light larger than the room, cutting through its walls: refused,
    // naming a wall it pierces.
    let mut tris = boxed(v(-2.0, 0.0, -2.0), v(2.0, 3.0, 2.0), 2, true);
    tris.extend(boxed(v(-0.5, 0.5, -0.5), v(0.5, 1.0, 0.5), 1, false));
    let light = Light::new(vec![v(-5.0, 2.5, -5.0), v(5.0, 2.5, -5.0), v(5.0, 2.5, 5.0), v(-5.0, 2.5, 5.0)]).unwrap();
    let err = Scene::build("big", Path::new("big"), &tris, light, None).unwrap_err().to_string();
    assert!(err.contains("big: light 0: scene triangle") && err.contains("passes through the light"), "{err}");
    // The same light above the room's ceiling, larger than the room: lit
    // through nothing, dark everywhere inside, and completes.
    let light = Light::new(vec![v(-5.0, 3.5, -5.0), v(5.0, 3.5, -5.0), v(5.0, 3.5, 5.0), v(-5.0, 3.5, 5.0)]).unwrap();
    let s = Scene::build("big", Path::new("big"), &tris, light, None).unwrap();
    let (mesh, accel) = mesh_of(&s, &MeshOptions::default());
    check_tiling(&s, &mesh);
    let lit = Shader::new(&s, accel.as_ref()).unwrap().shade_mesh(&mesh);
    for (i, e) in lit.irradiance.iter().enumerate() {
        // Only the ceiling's outside (facing up) sees the light.
        let up = mesh.group_normals[mesh.vertex_group[i] as usize].y > 0.5 && mesh.vertices[i].y == 3.0;
        assert!(e.is_finite() && (*e > 0.0) == up, "vertex {i} at {}: {e}", mesh.vertices[i]);
    }
}

/// D0 lines: a box standing on the floor, and one sunk into it. The lines
/// where they meet the floor are in the mesh, each vertex there has a copy
/// per side, and each copy's value is the limit from its side (checked
/// against Monte Carlo from the same side): 0 under the box, light beside.
#[test]
fn boxes_touching_or_piercing_the_floor_split_vertices_by_side() {
    for bottom in [0.0, -0.25] {
        // Beside the light: the floor at its foot is lit on the light's side.
        let (lo, hi) = (v(2.0, bottom, -0.4), v(2.8, 0.6, 0.4));
        let s = room_with_box(lo, hi);
        let (mesh, accel) = mesh_of(&s, &MeshOptions::default());
        assert!(mesh.contact_edges.len() >= 4, "bottom {bottom}: {} contact edges", mesh.contact_edges.len());
        assert!(mesh.stats.d0_copies >= 4, "{:?}", mesh.stats);
        let sh = Shader::new(&s, accel.as_ref()).unwrap().for_mesh(&mesh);
        let lit = sh.shade_mesh(&mesh);
        let on_floor = |p: DVec3| p.y == 0.0;
        // (Within the snap distance of the line counts as on it.)
        let tol = 10.0 * mesh.snap;
        let in_foot = |p: DVec3| p.x > lo.x + tol && p.x < hi.x - tol && p.z > lo.z + tol && p.z < hi.z - tol;
        let on_line = |p: DVec3| {
            let near = p.x >= lo.x - tol && p.x <= hi.x + tol && p.z >= lo.z - tol && p.z <= hi.z + tol;
            near && !in_foot(p)
        };
        let (mut dark, mut light) = (0, 0);
        for i in 0..mesh.vertices.len() {
            let p = mesh.vertices[i];
            if !on_floor(p) || mesh.group_normals[mesh.vertex_group[i] as usize].y < 0.5 {
                continue;
            }
            let e = lit.irradiance[i];
            if in_foot(p) {
                assert_eq!(e, 0.0, "under the box at {p}");
            } else if on_line(p) {
                let t = mesh.vertex_toward[i];
                let mc = sh.monte_carlo(p, DVec3::Y, Some(mesh.vertex_face[i]), Some(t), 2048, i as u64);
                let se = mc.std_error.max(sh.unoccluded(p, DVec3::Y, Some(t)) / 2048.0);
                assert!((e - mc.mean).abs() <= 4.0 * se + 1e-12, "at {p} toward {t}: {e} vs {mc:?}");
                if in_foot(t) {
                    assert_eq!(e, 0.0, "the inside copy at {p}");
                    dark += 1;
                } else if e > 0.0 {
                    light += 1;
                }
            }
        }
        assert!(dark >= 4 && light >= 4, "bottom {bottom}: {dark} dark and {light} lit copies on the foot line");
    }
}

/// Faces of closed surfaces turned away from the point are not projected
/// (their shadow is that of the faces turned towards it), and a point inside
/// such a surface is dark: the same values as projecting every occluder.
#[test]
fn closed_surface_shortcut_changes_no_value() {
    for name in ["interior.toml", "cornell_box.toml", "general.toml"] {
        let s = scene(name);
        let (mesh, accel) = mesh_of(&s, &MeshOptions::default());
        let sh = Shader::new(&s, accel.as_ref()).unwrap().for_mesh(&mesh);
        let all = sh.exhaustive();
        assert_eq!(all.closed_faces(), 0);
        if name == "interior.toml" {
            // The furniture and clutter are closed boxes; the room is not
            // used (it holds the light).
            assert!(sh.closed_faces() > 2000, "{}", sh.closed_faces());
        }
        let mut scratch = Default::default();
        let mut checked = 0;
        for i in (0..mesh.vertices.len()).step_by((mesh.vertices.len() / 3000).max(1)) {
            let f = mesh.vertex_face[i];
            let n = mesh.group_normals[mesh.vertex_group[i] as usize];
            let t = Some(mesh.vertex_toward[i]);
            let (a, b) = (
                sh.at(mesh.vertices[i], n, Some(f), t, &mut scratch),
                all.at(mesh.vertices[i], n, Some(f), t, &mut scratch),
            );
            let tol = 1e-8 * sh.unoccluded(mesh.vertices[i], n, t).max(1e-300);
            assert!((a.irradiance - b.irradiance).abs() <= tol, "{name} vertex {i}: {a:?} vs {b:?}");
            assert_eq!(a.region, b.region, "{name} vertex {i}");
            checked += 1;
        }
        assert!(checked > 100);
    }
}

/// Three collinear curves on one wall (a VE curve, and two more of other
/// events overlapping it and each other), computed in floating point so
/// not exactly collinear: the overlap must not be taken for a crossing,
/// which put one curve's label on a piece beyond its end.
#[test]
fn collinear_overlapping_curves_keep_their_own_pieces() {
    check_box_room(
        -2.437612859313854,
        1.6075923180956426,
        -1.8589503729878243,
        0.3,
        0.16280655720439932,
        0.9248965261817059,
    );
}
