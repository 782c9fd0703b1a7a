//! Hand-derived counts of the tiny scenes (the derivations are in each
//! scene's manifest), asserted exactly in both predicate modes.

use crate::common::*;
use penumbra::geom::Mode;

fn check(name: &str, silhouettes: usize, want: &[(&str, u64, u64, u64)]) {
    let s = scene(name);
    assert_eq!(s.silhouette_edges(), silhouettes, "{name}: silhouette edges");
    for mode in [Mode::Fast, Mode::Exact] {
        let r = run_brute(&s, mode, 2);
        let got = counts(&r);
        let want: Vec<(String, u64, u64, u64)> = want.iter().map(|w| (w.0.to_string(), w.1, w.2, w.3)).collect();
        assert_eq!(got, want, "{name} in {mode:?} mode: (class, events, curves, faces_intersected)");
    }
}

#[test]
fn box_under_square_light() {
    // No EEE event: two edges of one convex polytope that a line grazes both
    // lie on a common face, so they are parallel or share a vertex.
    // No EVn event: the pyramid of the light and each vertex, and its
    // extension behind the vertex, hold no point of a silhouette edge that is
    // not on the vertex (top corners: nothing above y = 3 but the light, and
    // the cone below passes the floor at 1.75 <= |x|, |z| <= 3.25, away from
    // the floor's boundary; bottom corners: the pyramid meets the top face
    // inside 0.25 <= |x|, |z| <= 0.75, away from its edges but the diagonal,
    // which is not a silhouette edge), so no pair is even formed.
    // No EEEn event: the 8 silhouette edges (top square, floor boundary) run
    // along x or z, so any three of them hold a parallel pair.
    check(
        "tiny/box.toml",
        8,
        &[("VE", 32, 16, 16), ("EV", 32, 16, 16), ("EEE", 0, 0, 0), ("EVn", 0, 0, 0), ("EEEn", 0, 0, 0)],
    );
    let r = run_brute(&scene("tiny/box.toml"), Mode::Fast, 1);
    let ve = &r.classes[0].1;
    // 23 edges x 4 light vertices: 32 events, 15 non-silhouette edges x 4.
    assert_eq!(ve.skipped.get(&penumbra::events::SkipReason::NonSilhouette), Some(&60));
    // 12 vertices x 4 light edges: the 4 bottom corners are never tangent.
    assert_eq!(r.classes[1].1.skipped.get(&penumbra::events::SkipReason::NotTangent), Some(&16));
}

#[test]
fn double_sided_panel() {
    // No EEE event: all edges lie in the panel's plane, which holds no light
    // point, so the lines meeting two of them pass through the crossing point
    // of their lines — inside both only where they share a vertex; opposite
    // sides are parallel.
    // No EVn event: as for the box, no vertex's pyramid or cone holds a point
    // of another silhouette edge (the panel's own edges lie in its plane, at
    // the vertex's height; the floor's boundary is far outside the cones).
    // No EEEn event: the silhouette edges (panel and floor boundaries) all run
    // along x or z, so any three of them hold a parallel pair.
    check(
        "tiny/panel.toml",
        8,
        &[("VE", 32, 16, 16), ("EV", 32, 16, 16), ("EEE", 0, 0, 0), ("EVn", 0, 0, 0), ("EEEn", 0, 0, 0)],
    );
}

#[test]
fn evn_scenes_in_auto() {
    // Derivations in scenes/tiny/evn_near.toml and evn_far.toml (tests/suite/evn.rs
    // checks the curves); here `auto` computes the class for the area light.
    for name in ["tiny/evn_near.toml", "tiny/evn_far.toml"] {
        let r = run_brute(&scene(name), Mode::Exact, 2);
        let evn = counts(&r).into_iter().find(|c| c.0 == "EVn").expect("auto computes EVn for a polygon light");
        assert_eq!((evn.1, evn.2, evn.3), (1, 1, 1), "{name}");
    }
}

#[test]
fn face_touching_a_wedge_only_at_its_generating_edge() {
    check("tiny/touch.toml", 7, &[("VE", 7, 3, 3)]);
}

#[test]
fn face_coplanar_with_a_wedge() {
    check("tiny/coplanar.toml", 7, &[("VE", 7, 3, 4)]);
}

#[test]
fn curves_of_the_box_lie_on_the_floor_where_derived() {
    // VE from top edge x = 1 and light vertex (lx, 5, lz): the floor curve is at x = 2.5 - 1.5 lx.
    let s = scene("tiny/box.toml");
    let r = run_brute(&s, Mode::Fast, 2);
    for c in &r.curves {
        for p in c.points {
            assert!(p.y.abs() < 1e-12, "curve point {p} off the floor");
            let on = |v: f64| [1.75, 3.25].iter().any(|w| (v.abs() - w).abs() < 1e-9);
            assert!(on(p.x) || on(p.z), "curve point {p} not on a derived shadow line");
        }
    }
}

#[test]
fn light_facing_away_from_every_face() {
    use glam::DVec3;
    use penumbra::scene::{Light, Scene};
    let v = DVec3::new;
    // A square light at y = 5 emitting upwards; everything lies below it.
    let light = Light::new(vec![v(0.0, 5.0, 0.0), v(0.0, 5.0, 1.0), v(1.0, 5.0, 1.0), v(1.0, 5.0, 0.0)]).unwrap();
    let tris = [
        [v(-5.0, 0.0, -5.0), v(-5.0, 0.0, 5.0), v(5.0, 0.0, 5.0)],
        [v(0.0, 1.0, 0.0), v(0.0, 1.0, 1.0), v(1.0, 2.0, 0.0)],
    ];
    let s = Scene::build("away", std::path::Path::new("away"), &tris, light, None).unwrap();
    assert_eq!(s.silhouette_edges(), 0);
    for mode in [Mode::Fast, Mode::Exact] {
        let r = run_brute(&s, mode, 2);
        assert_eq!(
            counts(&r),
            vec![
                ("VE".into(), 0, 0, 0),
                ("EV".into(), 0, 0, 0),
                ("EEE".into(), 0, 0, 0),
                ("EVn".into(), 0, 0, 0),
                ("EEEn".into(), 0, 0, 0)
            ]
        );
        // The run does not propagate the light at all, and says why.
        assert_eq!(r.lights[0].skipped, Some("scene_behind_light"));
        // Had it enumerated, every combination would be accounted for as
        // behind the light: 6 edges x 4 light vertices, 6 vertices x 4 light
        // edges, 6 edges x 4 light edges; EVn each of the 6 vertices and 6
        // edges once; EEEn each of the 6 edges once.
        let pred = penumbra::geom::Predicates::new(mode);
        let accel = penumbra::accel::BruteForce::build(&s.triangle_positions());
        use penumbra::events::{enumerate_eee, enumerate_eeen, enumerate_ev, enumerate_evn, enumerate_ve};
        assert_eq!(enumerate_ve(&s, &pred).skipped.get(&penumbra::events::SkipReason::BehindLight), Some(&24));
        assert_eq!(enumerate_ev(&s, &pred).skipped.get(&penumbra::events::SkipReason::BehindLight), Some(&24));
        assert_eq!(enumerate_eee(&s, &accel, &pred).skipped.get(&penumbra::events::SkipReason::BehindLight), Some(&24));
        assert_eq!(enumerate_evn(&s, &accel, &pred).skipped.get(&penumbra::events::SkipReason::BehindLight), Some(&12));
        assert_eq!(enumerate_eeen(&s, &accel, &pred).skipped.get(&penumbra::events::SkipReason::BehindLight), Some(&6));
    }
}

#[test]
fn the_library_validates_its_config() {
    use penumbra::propagate::{Config, PropagateError, run};
    use penumbra::scene::EventClass;
    let s = scene("tiny/box.toml");
    let accel = penumbra::accel::BruteForce::build(&s.triangle_positions());
    for t in [f64::NAN, 0.0, -1e-9, 0.6, f64::INFINITY] {
        let cfg = Config { eee_tolerance: t, ..Config::default() };
        assert!(matches!(run(&s, &accel, &cfg, None), Err(PropagateError::EeeTolerance(_))), "{t}");
    }
    let cfg = Config { threads: Some(0), ..Config::default() };
    assert!(matches!(run(&s, &accel, &cfg, None), Err(PropagateError::ZeroThreads)));
    // A structure built over other triangles is refused, not silently wrong.
    let other = penumbra::accel::BruteForce::build(&s.triangle_positions()[1..]);
    assert!(matches!(
        run(&s, &other, &Config::default(), None),
        Err(PropagateError::AccelFaces { accel: 13, scene: 14 })
    ));
    // As many faces, but not these: every structure's invariants name the
    // failure (a face outside the bounds that should hold it), and the
    // refinement's copy of the triangles is checked too.
    let moved: Vec<[glam::DVec3; 3]> =
        s.triangle_positions().iter().map(|t| t.map(|p| p + glam::DVec3::splat(10.0))).collect();
    let structures: Vec<Box<dyn penumbra::accel::Accelerator>> = vec![
        Box::new(penumbra::voxel::VoxelGrid::build(&moved, Default::default())),
        Box::new(penumbra::octree::Octree::build(&moved, Default::default())),
        Box::new(penumbra::bsp::BspTree::build(&moved)),
        Box::new(penumbra::kdop::KdopBvh::build(&moved, Default::default())),
        Box::new(penumbra::obb::ObbTree::build(&moved, Default::default())),
        Box::new(penumbra::accel::Refined::new(penumbra::accel::BruteForce::build(&moved), &moved)),
    ];
    for a in &structures {
        assert!(a.validate(&moved).is_ok(), "{}", a.name());
        match run(&s, a.as_ref(), &Config::default(), None) {
            Err(PropagateError::InvalidStructure(e)) => assert_eq!(e.structure, a.name()),
            r => panic!("{}: {:?}", a.name(), r.map(|r| r.curves.len())),
        }
    }
    // The per-class lookup.
    let r = run(&s, &accel, &Config::default(), None).unwrap();
    assert_eq!(r.class(EventClass::Ve).map(|c| c.curves), Some(16));
    assert_eq!(r.class(EventClass::Ve), Some(&r.classes[0].1));
}
