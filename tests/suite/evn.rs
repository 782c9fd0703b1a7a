//! EVn (scene vertex + scene edge, lines through the light polygon): the two
//! hand-derived tiny scenes, selection-based enumeration against brute-force
//! pairing, and every curve checked against independent floating-point ray
//! casting (the critical line at the middle of the curve meets the light, the
//! edge and the vertex in order, nothing blocks it before the farther feature,
//! and the curve's face is the first one it hits beyond).

use crate::common::*;
use glam::DVec3;
use penumbra::events::{EventClass, PlanarEvent, enumerate_evn, enumerate_evn_brute};
use penumbra::geom::{Mode, Predicates};
use penumbra::propagate::RunResult;
use penumbra::scene::{ClassSpec, Scene};

fn run_evn(s: &Scene, spec: &str, mode: Mode) -> RunResult {
    run_classes(s, spec, mode, 2, ClassSpec::List(vec![EventClass::Evn]))
}

fn evn_row(r: &RunResult) -> (u64, u64, u64) {
    let st = &r.classes.iter().find(|(c, _)| *c == EventClass::Evn).expect("an EVn row").1;
    (st.events, st.curves, st.faces_intersected)
}

/// The tiny scene `name` casts one EVn event with one curve, on the floor
/// line `x = x` over `z ∈ [-z, z]`, in both modes.
fn check_tiny(name: &str, x: f64, z: f64) {
    let s = scene(name);
    for mode in [Mode::Fast, Mode::Exact] {
        let r = run_evn(&s, "brute", mode);
        assert_eq!(evn_row(&r), (1, 1, 1), "{mode:?}");
        let c = &r.curves[0];
        let mut zs: Vec<f64> = c.points.iter().map(|p| p.z).collect();
        zs.sort_by(f64::total_cmp);
        for p in c.points {
            assert!(p.y.abs() < 1e-12 && (p.x - x).abs() < 1e-12, "{p}");
        }
        assert!((zs[0] + z).abs() < 1e-12 && (zs[1] - z).abs() < 1e-12, "{zs:?}");
    }
}

#[test]
fn edge_nearer_the_light() {
    // Derivation in scenes/tiny/evn_near.toml.
    check_tiny("tiny/evn_near.toml", -0.2, 0.6);
}

#[test]
fn vertex_nearer_the_light() {
    // Derivation in scenes/tiny/evn_far.toml.
    check_tiny("tiny/evn_far.toml", 0.6, 3.0);
}

/// The floor curves of the base event of `base` (those on the line
/// `x = x_floor`) after adding `extra` triangles, as sorted z ranges.
fn floor_ranges(base: &str, extra: &[[DVec3; 3]], x_floor: f64, mode: Mode) -> Vec<[f64; 2]> {
    let b = scene(base);
    let mut tris = b.triangle_positions();
    tris.extend_from_slice(extra);
    let s = Scene::build("with_occluder", std::path::Path::new("with_occluder"), &tris, b.light.clone(), None).unwrap();
    let r = run_evn(&s, "brute", mode);
    // The other curves are the occluder's own events.
    let mut out: Vec<[f64; 2]> = r
        .curves
        .iter()
        .filter(|c| c.points.iter().all(|p| p.y.abs() < 1e-12 && (p.x - x_floor).abs() < 1e-12))
        .map(|c| {
            let (z0, z1) = (c.points[0].z, c.points[1].z);
            [z0.min(z1), z0.max(z1)]
        })
        .collect();
    out.sort_by(|a, b| a[0].total_cmp(&b[0]));
    out
}

fn assert_ranges(got: &[[f64; 2]], want: &[[f64; 2]]) {
    assert_eq!(got.len(), want.len(), "{got:?}");
    for (g, w) in got.iter().zip(want) {
        assert!((g[0] - w[0]).abs() < 1e-9 && (g[1] - w[1]).abs() < 1e-9, "{got:?} != {want:?}");
    }
}

#[test]
fn an_occluder_between_the_light_and_the_vertex_splits_the_curve() {
    // evn_far with a small horizontal tile at y = 7 between the light and the
    // vertex (0, 6, 0): the critical line through (0.3, 3, z) and the vertex
    // passes y = 7 at (-0.1, 7, -z/3). A tile over z' in [-0.2, 0.2] at
    // x' in [-0.3, 0.1] blocks |z| <= 0.6: the floor curve x = 0.6,
    // z' = 2z in [-3, 3] loses [-1.2, 1.2] and splits in two.
    let v = DVec3::new;
    let (x0, x1, z0, z1) = (-0.3, 0.1, -0.2, 0.2);
    let tile = [[v(x0, 7.0, z0), v(x0, 7.0, z1), v(x1, 7.0, z1)], [v(x0, 7.0, z0), v(x1, 7.0, z1), v(x1, 7.0, z0)]];
    for mode in [Mode::Fast, Mode::Exact] {
        assert_ranges(&floor_ranges("tiny/evn_far.toml", &tile, 0.6, mode), &[[-3.0, -1.2], [1.2, 3.0]]);
    }
}

#[test]
fn occluder_crossing_the_light_plane_beside_the_light_edge_nearer() {
    // evn_near (edge nearer the light; the lines run light -> edge -> vertex
    // (0, 3, 0), in the plane x = (y - 3) / 15, and reach y = 8 at z' = 5 z / 3
    // for the edge point (0.2, 6, z)). Occluder in the plane z = 0.5 y - 2.5,
    // its bottom edge at y = 5.5 (x in [-2, 2]), its top vertex (0, 9, 2): its
    // trace in the wedge plane runs from y = 5.5 up across the light plane at
    // z = 1.5, beside the light (|z| <= 1). The critical line of light point
    // z' passes height y at z = z' (y - 3) / 5; it meets the trace where
    // z' = 2.5 (y - 5) / (y - 3), increasing in y, from 0.5 at y = 5.5. So
    // z' in [0.5, 1] is blocked: z in [0.3, 0.6] on the edge, floor points
    // (-0.2, 0, -z): the floor curve [-0.6, 0.6] keeps [-0.3, 0.6]. The cut of
    // the trace at the light plane lies beside the light, outside the range.
    let v = DVec3::new;
    let occ = [[v(-2.0, 5.5, 0.25), v(2.0, 5.5, 0.25), v(0.0, 9.0, 2.0)]];
    for mode in [Mode::Fast, Mode::Exact] {
        assert_ranges(&floor_ranges("tiny/evn_near.toml", &occ, -0.2, mode), &[[-0.3, 0.6]]);
    }
}

#[test]
fn occluder_crossing_the_light_plane_beside_the_light_vertex_nearer() {
    // evn_far (vertex (0, 6, 0) nearer the light; the lines run light -> vertex
    // -> edge point (0.3, 3, z), in the plane x = 0.6 - 0.1 y, and reach y = 8
    // at z' = -2 z / 3). Occluder in the plane z = y - 6.5, bottom edge at
    // y = 6.8 (x in [-2, 2]), top vertex (0, 9.5, 3): its trace lies between
    // the light and the vertex and crosses the light plane at z = 1.5, beside
    // the light. The critical line of light point z' passes height y at
    // z = z' (y - 6) / 2 and meets the trace where z' = 2 (y - 6.5) / (y - 6),
    // increasing, from 0.75 at y = 6.8: z' in [0.75, 1] is blocked, i.e. floor
    // points (0.6, 0, 2 z) = (0.6, 0, -3 z') in [-3, -2.25]: the floor curve
    // [-3, 3] keeps [-2.25, 3].
    let v = DVec3::new;
    let occ = [[v(-2.0, 6.8, 0.3), v(2.0, 6.8, 0.3), v(0.0, 9.5, 3.0)]];
    for mode in [Mode::Fast, Mode::Exact] {
        assert_ranges(&floor_ranges("tiny/evn_far.toml", &occ, 0.6, mode), &[[-2.25, 3.0]]);
    }
}

fn small_scenes() -> Vec<(String, Scene)> {
    named_scenes(&[
        "tiny/evn_near.toml",
        "tiny/evn_far.toml",
        "tiny/box.toml",
        "tiny/panel.toml",
        "cornell_box.toml",
        "general.toml",
        "tetra.toml",
    ])
}

#[test]
fn selection_enumeration_equals_brute_force_pairing() {
    for (name, s) in small_scenes() {
        let tris = s.triangle_positions();
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            let brute = enumerate_evn_brute(&s, &pred);
            for spec in ["brute", "kdop:k=6", "kdop:k=26", "obb", "voxel:res=20", "octree", "bsp"] {
                let a = penumbra::structures::build(spec, &tris).unwrap();
                let sel = enumerate_evn(&s, a.as_ref(), &pred);
                assert_eq!(sel.events, brute.events, "{name} {spec} {mode:?}");
            }
        }
    }
    // The general scene has events of both kinds.
    let g = enumerate_evn_brute(&scene("general.toml"), &Predicates::new(Mode::Fast));
    let near = g.events.iter().filter(|e| matches!(e, PlanarEvent::Evn(x) if x.edge_nearer)).count();
    assert!(near > 5 && g.events.len() - near > 5, "{near} of {}", g.events.len());
}

/// The first face the line from `l` through `far` hits beyond `far`, if the
/// part from `l` to `far` is free (`Err(())` when blocked). Faces (nearly)
/// containing the line are left out: exactly, a face in the wedge's plane
/// neither occludes nor receives, and a nearly coplanar one is beyond what
/// floating-point casting decides. Hits at the generating features `v`, `p`
/// do not block.
fn cast(s: &Scene, l: DVec3, far: DVec3, v: DVec3, p: DVec3) -> Result<Option<(f64, u32)>, ()> {
    let dir = (far - l).normalize();
    let len = (far - l).length();
    let mut first: Option<(f64, u32)> = None;
    for f in 0..s.triangles.len() as u32 {
        let tri = s.triangle(f);
        let nf = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
        if nf.dot(dir).abs() < 1e-6 {
            continue;
        }
        if let Some(t) = ray_hit(l, dir, tri) {
            let rel = t / len;
            let x = l + dir * t;
            if rel < 1.0 - 1e-7 && rel > 1e-7 && (x - p).length() > 1e-7 * len && (x - v).length() > 1e-7 * len {
                return Err(());
            }
            if rel > 1.0 + 1e-7 && first.is_none_or(|(ft, _)| t < ft) {
                first = Some((t, f));
            }
        }
    }
    Ok(first)
}

/// Every EVn curve of `name` checked by ray casting at its middle critical
/// line (soundness), and every event sampled at `samples` critical lines: where
/// ray casting sees an unoccluded line reaching a receiving face, a curve of
/// that event covers it (completeness).
fn check_curves_by_ray_casting(name: &str, spec: &str, samples: usize, min_sampled: usize) {
    let s = scene(name);
    let r = run_evn(&s, spec, Mode::Fast);
    let pred = Predicates::new(Mode::Fast);
    let tris = s.triangle_positions();
    let en = enumerate_evn(&s, penumbra::structures::build(spec, &tris).unwrap().as_ref(), &pred);
    let away = penumbra::propagate::faces_facing_away(&s, &pred);
    let light = s.light.vertices();
    let ln = (light[1] - light[0]).cross(light[2] - light[0]);
    let scale = (light[1] - light[0]).length();
    let wedges: Vec<_> = en.events.iter().map(|ev| ev.wedge(&s, &pred).unwrap()).collect();
    let mut curves_of = vec![Vec::new(); en.events.len()];
    for c in &r.curves {
        curves_of[c.event as usize].push(c);
    }
    // The critical line of event `ei` at parameter `u` on its edge: its light
    // point, far feature, vertex and edge point.
    let line = |ei: usize, u: f64| {
        let PlanarEvent::Evn(e) = &en.events[ei] else { unreachable!() };
        let w = &wedges[ei];
        let v = s.vertices[e.vertex as usize];
        let [a, b] = w.generator;
        let p = a + (b - a) * u;
        let d = p - v;
        let t_l = ln.dot(light[0] - v) / ln.dot(d);
        let l = v + d * t_l;
        let sides: Vec<f64> =
            (0..light.len()).map(|i| (light[(i + 1) % light.len()] - light[i]).cross(l - light[i]).dot(ln)).collect();
        let tol = 1e-9 * scale * scale * ln.length();
        assert!(
            sides.iter().all(|&x| x >= -tol) || sides.iter().all(|&x| x <= tol),
            "{name}: the critical line at {u} of {e:?} misses the light: {sides:?}"
        );
        assert!(if e.edge_nearer { t_l > 1.0 } else { t_l < 0.0 }, "{name}: order {t_l}");
        (l, if e.edge_nearer { v } else { p }, v, p)
    };
    assert!(!r.curves.is_empty(), "{name}: no EVn curve");
    let (mut exact, mut ties) = (0, 0);
    for c in &r.curves {
        let (l, far, v, p) = line(c.event as usize, 0.5 * (c.u[0] + c.u[1]));
        let hit = cast(&s, l, far, v, p);
        let Ok(Some((ft, ff))) = hit else {
            panic!("{name}: the middle critical line of {c:?} is blocked or hits nothing")
        };
        if ff == c.face {
            exact += 1;
        } else {
            // A tie (another face at the same distance, e.g. a shared edge).
            let dir = (far - l).normalize();
            let t_face = ray_hit(l, dir, s.triangle(c.face)).expect("the line hits the curve's face");
            assert!((t_face - ft).abs() < 1e-7 * ft, "{name}: {c:?} is behind face {ff} ({ft} < {t_face})");
            ties += 1;
        }
    }
    // At most 5 % tied; measured: 2 of 707 on the interior.
    assert!(exact * 20 >= r.curves.len() * 19, "{name}: {exact} exact, {ties} ties");
    let mut sampled = 0;
    for (ei, ev) in en.events.iter().enumerate() {
        let w = &wedges[ei];
        let [a, b] = w.generator;
        let u_of = |x: DVec3| (x - a).dot(b - a) / (b - a).length_squared();
        let (u0, u1) = (u_of(w.start.approx()), u_of(w.end.approx()));
        let curves = &curves_of[ei];
        for k in 0..samples {
            let u = u0 + (u1 - u0) * (k as f64 + 0.5) / samples as f64;
            if curves.iter().any(|c| (c.u[0] - u).abs().min((c.u[1] - u).abs()) < 1e-6) {
                continue;
            }
            let (l, far, v, p) = line(ei, u);
            let Ok(Some((_, f))) = cast(&s, l, far, v, p) else { continue };
            if away[f as usize] {
                continue;
            }
            sampled += 1;
            assert!(
                curves.iter().any(|c| c.u[0].min(c.u[1]) <= u && u <= c.u[0].max(c.u[1])),
                "{name}: event {ei} {ev:?}: the free critical line at u = {u} reaches face {f}, but no curve covers it: {curves:?}"
            );
        }
    }
    assert!(sampled >= min_sampled, "{name}: only {sampled} samples reached a receiver");
    eprintln!("{name}: {} curves ({exact} exact, {ties} ties), {sampled} samples reached a receiver", r.curves.len());
}

#[test]
fn curves_agree_with_ray_casting_general() {
    check_curves_by_ray_casting("general.toml", "kdop:k=6", 32, 200);
}

#[test]
fn curves_agree_with_ray_casting_interior() {
    check_curves_by_ray_casting("interior.toml", "kdop:k=6", 2, 200);
}
