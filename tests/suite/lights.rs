//! Several lights: a run over every light equals the separate single-light
//! runs (statistics bit for bit minus timings, curves with their light), a
//! light that casts nothing is skipped and says why, the mesh is lit by the
//! sum, and a bare OBJ's `light…` groups are one light each.

use crate::common::*;
use glam::DVec3;
use penumbra::geom::Mode;
use penumbra::mesh::shade::{Region, Shader, light_mesh};
use penumbra::mesh::{MeshOptions, build_mesh};
use penumbra::propagate::{ClassStats, Config, RunResult, run};
use penumbra::scene::{ClassSpec, EventClass, Light, Receivers, Scene};
use std::path::Path;

fn v(x: f64, y: f64, z: f64) -> DVec3 {
    DVec3::new(x, y, z)
}

fn untimed(classes: &[(EventClass, ClassStats)]) -> Vec<(EventClass, ClassStats)> {
    classes.iter().map(|(c, s)| (*c, ClassStats { seconds: 0.0, ..s.clone() })).collect()
}

fn run_default(s: &Scene, receivers: Receivers) -> RunResult {
    let tris = s.triangle_positions();
    let a = penumbra::structures::build(penumbra::structures::DEFAULT, &tris).unwrap();
    let cfg = Config { classes: ClassSpec::Auto, receivers, threads: Some(2), ..Config::default() };
    run(s, a.as_ref(), &cfg, None).unwrap()
}

/// `both` against the single-light scenes `one[k]`, light by light.
fn check_union(both: &Scene, one: &[Scene]) {
    let r = run_default(both, Receivers::Facing);
    assert_eq!(r.lights.len(), one.len());
    let mut sum: Vec<(EventClass, ClassStats)> = Vec::new();
    for (k, single) in one.iter().enumerate() {
        let s = run_default(single, Receivers::Facing);
        let l = &r.lights[k];
        assert_eq!(l.skipped, s.lights[0].skipped, "light {k}: skipped");
        assert_eq!(untimed(&l.classes), untimed(&s.classes), "light {k}: statistics");
        let mut want = s.curves.clone();
        for c in &mut want {
            c.light = k as u32;
        }
        assert_eq!(&r.curves[l.curves.clone()], &want[..], "light {k}: curves");
        for (c, st) in &s.classes {
            match sum.iter_mut().find(|(x, _)| x == c) {
                Some((_, t)) => t.add(st),
                None => sum.push((*c, st.clone())),
            }
        }
    }
    assert_eq!(untimed(&r.classes), untimed(&sum), "the classes are the sum over the lights");
    assert_eq!(r.curves.len(), r.lights.iter().map(|l| l.curves.len()).sum::<usize>());
}

#[test]
fn two_lights_are_the_union_of_the_single_light_runs() {
    // The interior with a second ceiling panel against the interior as
    // committed (the first light) and a scene built from the same triangles
    // with only the second panel.
    let both = scene("interior_two_lights.toml");
    assert_eq!(both.lights.len(), 2);
    let first = scene("interior.toml");
    assert_eq!(first.triangle_positions(), both.triangle_positions());
    let second =
        Scene::build("second", Path::new("second"), &both.triangle_positions(), both.lights[1].clone(), None).unwrap();
    check_union(&both, &[first, second]);
}

#[test]
fn a_bare_obj_takes_every_light_group() {
    // Hand-derived in the file's header: each light as the tiny box's.
    let path = root().join("tests/obj/two_lights.obj");
    let s = penumbra::scene::load(&path).unwrap();
    assert_eq!(s.lights.len(), 2);
    assert_eq!(s.light_names, ["light `light_low` (line 28)", "light `light_high` (line 31)"]);
    assert_eq!(s.triangles.len(), 14);
    for mode in [Mode::Fast, Mode::Exact] {
        let r = run_brute(&s, mode, 2);
        let per_light: Vec<Vec<(String, u64, u64, u64)>> = r
            .lights
            .iter()
            .map(|l| {
                l.classes.iter().map(|(c, s)| (c.name().into(), s.events, s.curves, s.faces_intersected)).collect()
            })
            .collect();
        for (k, l) in per_light.iter().enumerate() {
            assert_eq!(&l[..2], [("VE".into(), 32, 16, 16), ("EV".into(), 32, 16, 16)], "light {k} in {mode:?}");
        }
        assert_eq!(&counts(&r)[..2], [("VE".into(), 64, 32, 32), ("EV".into(), 64, 32, 32)]);
    }
    let one = |k: usize| Scene::build("one", Path::new("one"), &s.triangle_positions(), s.lights[k].clone(), None);
    check_union(&s, &[one(0).unwrap(), one(1).unwrap()]);
}

#[test]
fn a_light_that_casts_nothing_is_skipped_with_its_reason() {
    let s = scene("tiny/box.toml");
    let tris = s.triangle_positions();
    // Facing up, above everything: the whole scene is behind it.
    let up = Light::new(vec![v(-0.5, 6.0, -0.5), v(-0.5, 6.0, 0.5), v(0.5, 6.0, 0.5), v(0.5, 6.0, -0.5)]).unwrap();
    let both = Scene::build_lights("two", Path::new("two"), &tris, vec![s.light.clone(), up.clone()], None).unwrap();
    let r = run_default(&both, Receivers::Facing);
    assert_eq!(r.lights[1].skipped, Some("scene_behind_light"));
    assert!(r.lights[1].classes.iter().all(|(_, st)| *st == ClassStats::default()));
    assert!(r.lights[1].curves.is_empty());
    let alone = Scene::build("up", Path::new("up"), &tris, up, None).unwrap();
    check_union(&both, &[s.clone(), alone]);
    // A floor facing down under a light facing down: in front of the light,
    // but no receiver faces it (with `all` receivers it is propagated).
    let floor = [[v(-5.0, 0.0, -5.0), v(5.0, 0.0, 5.0), v(-5.0, 0.0, 5.0)]];
    let f = Scene::build("down", Path::new("down"), &floor, s.light.clone(), None).unwrap();
    assert_eq!(run_default(&f, Receivers::Facing).lights[0].skipped, Some("no_receiver_faces_it"));
    assert_eq!(run_default(&f, Receivers::All).lights[0].skipped, None);
}

#[test]
fn several_lights_light_the_mesh_with_the_sum() {
    let path = root().join("tests/obj/two_lights.obj");
    let s = penumbra::scene::load(&path).unwrap();
    let tris = s.triangle_positions();
    let accel = penumbra::structures::build("brute", &tris).unwrap();
    let r = run_default(&s, Receivers::Facing);
    let mesh = build_mesh(&s, &r.curves, &MeshOptions::default()).unwrap();
    let lit = light_mesh(&s, accel.as_ref(), &mesh, None).unwrap();
    assert_eq!(lit.light_regions.len(), 2);
    let single: Vec<_> = (0..2)
        .map(|k| {
            let one = Scene::build("one", Path::new("one"), &tris, s.lights[k].clone(), None).unwrap();
            Shader::new(&one, accel.as_ref()).unwrap().shade_mesh(&mesh)
        })
        .collect();
    for i in 0..mesh.vertices.len() {
        assert_eq!(lit.irradiance[i], single[0].irradiance[i] + single[1].irradiance[i], "vertex {i}");
    }
    let mut both_lit = 0;
    for t in 0..mesh.triangles.len() {
        let (a, b) = (single[0].region[t], single[1].region[t]);
        assert_eq!((lit.light_regions[0][t], lit.light_regions[1][t]), (a, b));
        let want = if a == b { a } else { Region::Penumbra };
        assert_eq!(lit.region[t], want, "triangle {t}");
        both_lit += usize::from(want == Region::Lit);
    }
    assert!(both_lit > 0);
    // The higher light's shadows are smaller, so some triangle is in the
    // umbra of one light and not of the other.
    assert!((0..mesh.triangles.len()).any(|t| lit.light_regions[0][t] != lit.light_regions[1][t]));
}

/// `--receivers visible`: the faces the camera may see (`visible_faces`)
/// hold every face a ray from the eye through a pixel centre hits first
/// (brute-force ray casting on a 96 × 72 grid), and the run keeps exactly the
/// `facing` run's curves on those faces, with the same events and
/// intersected faces.
#[test]
fn visible_receivers_are_the_facing_ones_the_camera_may_see() {
    use penumbra::mesh::render::{View, visible_faces};
    let s = scene("interior.toml");
    let view = View::auto(&s, 960, 720);
    let seen = visible_faces(&s, &view);
    let n_seen = seen.iter().filter(|&&b| b).count();
    assert!(n_seen > 100 && n_seen < s.triangles.len(), "{n_seen} of {}", s.triangles.len());
    let tris = s.triangle_positions();
    let f = (view.target - view.eye).normalize();
    let r = f.cross(view.up).normalize();
    let u = r.cross(f);
    let tv = (0.5 * view.fov_deg.to_radians()).tan();
    let th = tv * 960.0 / 720.0;
    let (w, h) = (96, 72);
    let mut hit_faces = 0;
    for j in 0..h {
        for i in 0..w {
            let x = (2.0 * (i as f64 + 0.5) / w as f64 - 1.0) * th;
            let y = (1.0 - 2.0 * (j as f64 + 0.5) / h as f64) * tv;
            let d = f + x * r + y * u;
            // The first front face along the ray (back faces are culled, as
            // the picture culls them).
            let first = tris
                .iter()
                .enumerate()
                .filter(|(_, t)| (t[1] - t[0]).cross(t[2] - t[0]).dot(view.eye - t[0]) > 0.0)
                .filter_map(|(k, t)| ray_hit(view.eye, d, *t).map(|t| (t, k)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, k)) = first {
                assert!(seen[k], "face {k} is hit first at pixel ({i}, {j}) but not marked visible");
                hit_faces += 1;
            }
        }
    }
    assert!(hit_faces > 1000);
    let accel = penumbra::structures::build(penumbra::structures::DEFAULT, &tris).unwrap();
    let base = Config { classes: ClassSpec::Auto, threads: Some(2), ..Config::default() };
    let facing = run(&s, accel.as_ref(), &base, None).unwrap();
    let vis = Config {
        receivers: Receivers::Visible,
        visible_faces: Some(std::sync::Arc::new(seen.clone())),
        ..base.clone()
    };
    let visible = run(&s, accel.as_ref(), &vis, None).unwrap();
    let kept: Vec<_> = facing.curves.iter().filter(|c| seen[c.face as usize]).cloned().collect();
    assert_eq!(visible.curves, kept);
    assert!(kept.len() < facing.curves.len() && !kept.is_empty());
    for ((c, a), (_, b)) in facing.classes.iter().zip(&visible.classes) {
        assert_eq!((a.events, a.faces_intersected), (b.events, b.faces_intersected), "{c:?}");
    }
    // Without the faces, `visible` is refused.
    let bad = Config { receivers: Receivers::Visible, ..base };
    assert!(run(&s, accel.as_ref(), &bad, None).is_err());
}

/// A polygon light and a point light in one manifest: each is propagated
/// with the classes it can cast (the point light VE only), and the mesh is
/// lit by both.
#[test]
fn polygon_and_point_lights_together() {
    let dir = std::env::temp_dir().join(format!("penumbra-lights-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(root().join("scenes/tiny/box.obj"), dir.join("box.obj")).unwrap();
    let m = dir.join("two.toml");
    std::fs::write(
        &m,
        "obj = \"box.obj\"\n[[light]]\nobject = \"light\"\n[[light]]\nvertices = [[0.25, 6.0, 0.5]]\nradiance = 2.0\n",
    )
    .unwrap();
    let s = penumbra::scene::load(&m).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(s.lights.len(), 2);
    let r = run_default(&s, Receivers::Facing);
    let classes = |k: usize| r.lights[k].classes.iter().map(|(c, _)| *c).collect::<Vec<_>>();
    assert_eq!(classes(0), EventClass::ALL);
    assert_eq!(classes(1), [EventClass::Ve]);
    // The point light sees the cube's top face only: its 4 top edges and the
    // floor's 4 outline edges are tangent from it, and the top edges' wedges
    // each cast one curve on the floor.
    let ve = &r.lights[1].classes[0].1;
    assert_eq!((ve.events, ve.curves, ve.faces_intersected), (8, 4, 4));
    let tris = s.triangle_positions();
    let accel = penumbra::structures::build("brute", &tris).unwrap();
    let mesh = build_mesh(&s, &r.curves, &MeshOptions::default()).unwrap();
    let lit = light_mesh(&s, accel.as_ref(), &mesh, None).unwrap();
    let point = Shader::of_light(&s, accel.as_ref(), 1).unwrap().shade_mesh(&mesh);
    let square = Shader::of_light(&s, accel.as_ref(), 0).unwrap().shade_mesh(&mesh);
    for i in 0..mesh.vertices.len() {
        assert_eq!(lit.irradiance[i], square.irradiance[i] + point.irradiance[i]);
    }
    // A floor vertex far from the box sees the point light unoccluded: its
    // irradiance is L cos θ / r² of a point source, L = 2 (to 1e-7: the
    // evaluation point is moved 10 snap distances, about 6e-7, into its
    // triangle, at about 40 from the light).
    let i = (0..mesh.vertices.len())
        .find(|&i| mesh.vertices[i].y == 0.0 && mesh.vertices[i].x > 30.0)
        .expect("a far floor vertex");
    let d = v(0.25, 6.0, 0.5) - mesh.vertices[i];
    let want = 2.0 * d.y / d.length().powi(3);
    assert!((point.irradiance[i] - want).abs() <= 1e-7 * want, "{} vs {want}", point.irradiance[i]);
}
