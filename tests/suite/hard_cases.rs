//! Named hard configurations, each with counts derived by hand (in the
//! comments) and asserted exactly in both predicate modes, through every
//! structure of `--accel all`, and unchanged when the same configuration is
//! built 1e7 from the origin or at 2^-20 (about 1e-6) scale — both exact in
//! floating point, so every degeneracy survives.
//!
//! Common set-up: a point light L = (0, 4, 0) (VE events only) over a floor
//! y = 0, x ∈ [-10, 50], z ∈ [-10, 10], split along the diagonal
//! (-10, -10)–(50, 10), which stays clear of every shadow below. A point light
//! projects a point (x, y, z) to the floor at (x, 0, z)·4/(4 − y). The floor's
//! four boundary edges always cast events with nothing beyond them.

use crate::common::*;
use glam::DVec3;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, EventClass, Light, Receivers, Scene};

fn v(x: f64, y: f64, z: f64) -> DVec3 {
    DVec3::new(x, y, z)
}

/// Orients a triangle to face `up` (+y) or down.
fn facing(t: [DVec3; 3], n: DVec3) -> [DVec3; 3] {
    if (t[1] - t[0]).cross(t[2] - t[0]).dot(n) > 0.0 { t } else { [t[0], t[2], t[1]] }
}

fn floor() -> Vec<[DVec3; 3]> {
    let (a, b, c, d) = (v(-10.0, 0.0, -10.0), v(50.0, 0.0, -10.0), v(50.0, 0.0, 10.0), v(-10.0, 0.0, 10.0));
    vec![facing([a, b, c], DVec3::Y), facing([a, c, d], DVec3::Y)]
}

/// Builds the configuration mapped by `f`, and checks (VE events, curves,
/// faces_intersected) and the silhouette count through every structure and mode.
fn check(name: &str, occluders: Vec<[DVec3; 3]>, want: (u64, u64, u64), silhouettes: usize) {
    type Map = Box<dyn Fn(DVec3) -> DVec3>;
    let maps: [(&str, Map); 3] = [
        ("as built", Box::new(|p| p)),
        ("1e7 from the origin", Box::new(|p| p + DVec3::new(1e7, -1e7, 1e7))),
        ("2^-20 scale", Box::new(|p| p * 2f64.powi(-20))),
    ];
    for (label, f) in &maps {
        let mut tris = floor();
        tris.extend(occluders.iter().copied());
        let tris: Vec<[DVec3; 3]> = tris.iter().map(|t| t.map(f)).collect();
        let light = Light::new(vec![f(v(0.0, 4.0, 0.0))]).unwrap();
        let s = Scene::build(name, std::path::Path::new(name), &tris, light, None).unwrap();
        assert_eq!(s.silhouette_edges(), silhouettes, "{name} ({label}): silhouette edges");
        for mode in [Mode::Fast, Mode::Exact] {
            for spec in penumbra::structures::ALL {
                let a = penumbra::structures::build(spec, &tris).unwrap();
                let cfg = Config {
                    classes: ClassSpec::Auto,
                    mode,
                    receivers: Receivers::Facing,
                    threads: Some(1),
                    ..Config::default()
                };
                let r = run(&s, a.as_ref(), &cfg, None).unwrap();
                assert_eq!(
                    counts(&r),
                    vec![("VE".to_string(), want.0, want.1, want.2)],
                    "{name} ({label}, {mode:?}, {spec}): (class, events, curves, faces_intersected)"
                );
            }
        }
    }
}

/// T1 = (1,2,-1), (1,2,1), (3,2,0), facing up; its shadow is the triangle
/// (2,0,±2), (6,0,0). The VE wedge of its edge ab (x = 1) lies in the plane
/// y = 4 − 2x.
fn t1() -> [DVec3; 3] {
    facing([v(1.0, 2.0, -1.0), v(1.0, 2.0, 1.0), v(3.0, 2.0, 0.0)], DVec3::Y)
}

#[test]
fn wedge_through_a_scene_vertex() {
    // T2 stands on the floor with its apex (1.5, 1, 0) exactly in the wedge of
    // T1's edge ab, on its central critical line, and the rest of T2 below it:
    // T2 touches that surface in one point (intersected, but no curve, and the
    // floor curve is not split). Events: T1 3 + T2 3 + floor 4 = 10.
    // Curves: T1's three edges (floor); T2's two slanted edges (floor, from the
    // feet to (2,0,0)); T2's foot edge lies in the floor: nothing beyond. = 5.
    // Intersected: ab: floor + T2; bc, ca: floor; slanted edges: floor = 6.
    let t2 = [v(1.75, 0.0, -0.2), v(1.75, 0.0, 0.2), v(1.5, 1.0, 0.0)];
    check("wedge through a vertex", vec![t1(), t2], (10, 5, 6), 10);
}

#[test]
fn occluders_touching_along_an_edge() {
    // A quad at y = 2 split along its diagonal: the diagonal's wings lie on both
    // sides of every plane through it and the light, so it casts nothing; the
    // four boundary edges cast the shadow square x ∈ [2, 4], z ∈ [-1, 1].
    // Events 4 + 4 = 8, curves 4, intersected 4.
    let (a, b, c, d) = (v(1.0, 2.0, -0.5), v(2.0, 2.0, -0.5), v(2.0, 2.0, 0.5), v(1.0, 2.0, 0.5));
    check("touching along an edge", vec![facing([a, b, c], DVec3::Y), facing([a, c, d], DVec3::Y)], (8, 4, 4), 8);
}

#[test]
fn occluders_touching_at_a_point() {
    // Two triangles at y = 2 sharing the vertex (2,2,0), in general position
    // otherwise: neither touches the other's wedges beyond the features.
    // Events 6 + 4 = 10, curves 6 (their shadows, which touch at (4,0,0)), intersected 6.
    let p = v(2.0, 2.0, 0.0);
    let a = facing([v(1.0, 2.0, -0.5), p, v(1.0, 2.0, 0.5)], DVec3::Y);
    let b = facing([p, v(3.0, 2.0, -1.0), v(2.5, 2.0, 1.0)], DVec3::Y);
    check("touching at a point", vec![a, b], (10, 6, 6), 10);
}

#[test]
fn t_junction() {
    // T4 hangs from the midpoint (1,2,0) of T1's edge ab towards the light:
    // (1,2,0), (0.5,2.5,±0.5). It meets ab's wedge only at that point of the
    // generating edge (neither occluding nor intersecting); its own wedges pass
    // just outside T1 (x < 1 at y = 2) to the floor. Events 3 + 3 + 4 = 10,
    // curves 3 + 3 = 6, intersected 6.
    let t4 = [v(1.0, 2.0, 0.0), v(0.5, 2.5, -0.5), v(0.5, 2.5, 0.5)];
    check("T-junction", vec![t1(), t4], (10, 6, 6), 10);
}

#[test]
fn non_manifold_edge() {
    // Three faces on edge ab: T1 (horizontal), an up-fin (a, b, (1,3,0)) and a
    // down-fin (a, b, (1,1,0)) in the plane x = 1. Wings on both sides of
    // plane(L, a, b): ab casts nothing (not a silhouette). T1's bc, ca: floor
    // curves. The up-fin's slanted edges: every critical line beyond them hits
    // T1 first (one curve each on T1; the surface also meets the floor). The
    // down-fin's: floor. Events 2 + 2 + 2 + 4 = 10, curves 6,
    // intersected 1 + 1 + 2 + 2 + 1 + 1 = 8.
    let (a, b) = (v(1.0, 2.0, -1.0), v(1.0, 2.0, 1.0));
    let up = [a, b, v(1.0, 3.0, 0.0)];
    let down = [a, b, v(1.0, 1.0, 0.0)];
    check("non-manifold edge", vec![t1(), up, down], (10, 6, 8), 10);
}

#[test]
fn duplicate_and_overlapping_coplanar_triangles() {
    // T1 twice (as in common Cornell-box files) and T1' = (1.5,2,±0.5), (2.5,2,0)
    // inside it in the same plane. The duplicate shares T1's edges, whose two
    // wings coincide (tangent); T1' has its own three edges, whose wedges run
    // below T1's plane to the floor (T1 touches them only at the generating
    // edge, so it does not occlude). Events 3 + 3 + 4 = 10, curves 6, intersected 6.
    let inner = facing([v(1.5, 2.0, -0.5), v(1.5, 2.0, 0.5), v(2.5, 2.0, 0.0)], DVec3::Y);
    check("duplicate and overlapping coplanar triangles", vec![t1(), t1(), inner], (10, 6, 6), 10);
}

#[test]
fn needle_and_sliver_triangles() {
    // A sliver (1,2,±1), (1 + 2^-12, 2, 0) and a needle (3,2,0), (5,2,±2^-12)
    // (thin, yet inside the exactly supported range also at 2^-20 scale):
    // every edge is tangent and casts one floor curve. Events 6 + 4 = 10,
    // curves 6, intersected 6.
    let e = 2f64.powi(-12);
    let sliver = facing([v(1.0, 2.0, -1.0), v(1.0, 2.0, 1.0), v(1.0 + e, 2.0, 0.0)], DVec3::Y);
    let needle = facing([v(3.0, 2.0, 0.0), v(5.0, 2.0, -e), v(5.0, 2.0, e)], DVec3::Y);
    check("needle and sliver", vec![sliver, needle], (10, 6, 6), 10);
}

#[test]
fn open_single_sided_panel_facing_away() {
    // A panel at y = 2 (x ∈ [1,2], z ∈ [-0.5,0.5]) facing down, away from the
    // light, still occludes: its 4 edges cast 4 floor curves. A small triangle T
    // at y = 3 casts its shadow (1.1,0.2), (1.1,0.4), (1.3,0.3) onto the panel's
    // back, inside one of its triangles: 3 curves there, skipped as
    // `receiver_faces_away` with receivers = facing (produced with `all`); T's
    // surfaces meet the panel and then the floor. Events 3 + 4 + 4 = 11,
    // curves 4, intersected 3·2 + 4 = 10.
    let (a, b, c, d) = (v(1.0, 2.0, -0.5), v(2.0, 2.0, -0.5), v(2.0, 2.0, 0.5), v(1.0, 2.0, 0.5));
    let panel = [facing([a, b, c], -DVec3::Y), facing([a, c, d], -DVec3::Y)];
    let t = facing([v(0.55, 3.0, 0.1), v(0.55, 3.0, 0.2), v(0.65, 3.0, 0.15)], DVec3::Y);
    check("open single-sided panel", vec![panel[0], panel[1], t], (11, 4, 10), 11);
    // The same with every face receiving: the 3 curves on the panel's back appear.
    let mut tris = floor();
    tris.extend([panel[0], panel[1], t]);
    let s =
        Scene::build("panel", std::path::Path::new("panel"), &tris, Light::new(vec![v(0.0, 4.0, 0.0)]).unwrap(), None)
            .unwrap();
    let a = penumbra::structures::build("brute", &tris).unwrap();
    for (receivers, curves, skipped) in [(Receivers::Facing, 4, 3), (Receivers::All, 7, 0)] {
        let cfg =
            Config { classes: ClassSpec::Auto, mode: Mode::Exact, receivers, threads: Some(1), ..Config::default() };
        let r = run(&s, a.as_ref(), &cfg, None).unwrap();
        assert_eq!(r.classes[0].1.curves, curves, "{receivers:?}");
        assert_eq!(
            r.classes[0].1.skipped.get(&penumbra::events::SkipReason::ReceiverFacesAway).copied().unwrap_or(0),
            skipped,
            "{receivers:?}"
        );
    }
}

#[test]
fn light_in_the_plane_of_an_occluder_face() {
    // F = (3,1,0), (4,1,0), (3.5,3,0) lies in the plane z = 0, which contains the
    // light: its edges are never tangent (3 non-silhouette), it casts nothing.
    // The VE wedges of T1's edges bc and ca both contain the critical line through
    // c, which runs inside F: F touches each along that side ray (intersected,
    // no curve: one critical line). Events 3 + 4 = 7, curves 3, intersected 3 + 2 = 5.
    let f = [v(3.0, 1.0, 0.0), v(4.0, 1.0, 0.0), v(3.5, 3.0, 0.0)];
    check("light in an occluder's plane", vec![t1(), f], (7, 3, 5), 7);
}

/// A scene file with hand-derived counts (in its manifest), through every
/// structure, both modes and the same three placements.
fn check_file(file: &str, want: &[(&str, u64, u64, u64)]) {
    check_file_classes(file, ClassSpec::Auto, want)
}

/// [`check_file`] for the given classes.
fn check_file_classes(file: &str, classes: ClassSpec, want: &[(&str, u64, u64, u64)]) {
    let base = scene(file);
    type Place = fn(DVec3) -> DVec3;
    let maps: [(&str, Place); 3] = [
        ("as built", |p| p),
        ("1e7 from the origin", |p| p + DVec3::new(1e7, -1e7, 1e7)),
        ("2^-20 scale", |p| p * 2f64.powi(-20)),
    ];
    let want: Vec<(String, u64, u64, u64)> = want.iter().map(|w| (w.0.to_string(), w.1, w.2, w.3)).collect();
    for (label, f) in maps {
        let s = base.transformed(f, false).unwrap();
        let tris: Vec<_> = (0..s.triangles.len() as u32).map(|i| s.triangle(i)).collect();
        for mode in [Mode::Fast, Mode::Exact] {
            for spec in penumbra::structures::ALL {
                let a = penumbra::structures::build(spec, &tris).unwrap();
                let cfg = Config {
                    classes: classes.clone(),
                    mode,
                    receivers: Receivers::Facing,
                    threads: Some(1),
                    ..Config::default()
                };
                assert_eq!(
                    counts(&run(&s, a.as_ref(), &cfg, None).unwrap()),
                    want,
                    "{file} ({label}, {mode:?}, {spec})"
                );
            }
        }
    }
}

#[test]
fn evn_with_the_edge_or_the_vertex_nearer_the_light() {
    // scenes/tiny/evn_near and evn_far (derivations in the manifests): one
    // EVn event each, stable through every structure, mode and placement.
    let evn = || ClassSpec::List(vec![penumbra::scene::EventClass::Evn]);
    check_file_classes("tiny/evn_near.toml", evn(), &[("EVn", 1, 1, 1)]);
    check_file_classes("tiny/evn_far.toml", evn(), &[("EVn", 1, 1, 1)]);
}

#[test]
fn wedge_coplanar_with_a_face() {
    // scenes/tiny/coplanar: the face G lies in the plane of the VE wedge of
    // T1's edge ab beyond ab (derivation in the manifest).
    check_file("tiny/coplanar.toml", &[("VE", 7, 3, 4)]);
}

#[test]
fn occluder_edges_parallel_to_light_edges() {
    // scenes/tiny/box: every top edge of the cube is parallel to two edges of the
    // square light, and the EV planes of those light edges through the top
    // corners contain whole top edges (derivation in the manifest). No EEE
    // event: two edges of one convex polytope that a line grazes both lie on a
    // common face, so they are parallel or share a vertex (both rejected by
    // Appendix B), and every other pair fails tangency. No EEEn event: any
    // three silhouette edges hold a parallel pair.
    check_file(
        "tiny/box.toml",
        &[("VE", 32, 16, 16), ("EV", 32, 16, 16), ("EEE", 0, 0, 0), ("EVn", 0, 0, 0), ("EEEn", 0, 0, 0)],
    );
}

#[test]
fn the_suite_bites_an_unfiltered_f64_baseline() {
    // The "wedge through a scene vertex" configuration made near-degenerate the
    // way real data is: light and edge with full-mantissa coordinates, and T2's
    // apex placed on the central critical line in floating point, so it lies
    // within rounding of the wedge plane — above, on or below it. Which one
    // decides whether T2 is intersected and splits the floor curve. Plain f64
    // signs (no filter, no exact fallback) must disagree with the exact
    // predicates on at least one of these, or the suite would test nothing the
    // exact predicates add; the fast mode must always agree with the exact one.
    let mut wrong = Vec::new();
    let mut modes_agree = 0;
    for k in 0..40 {
        let kf = k as f64;
        let l = v(0.1 + 0.0137 * kf, 4.0 + 0.0291 * kf, -0.07 + 0.0113 * kf);
        let a = v(1.03 + 0.0071 * kf, 2.01 - 0.0043 * kf, -1.1 + 0.0017 * kf);
        let b = v(0.97 - 0.0031 * kf, 1.99 + 0.0059 * kf, 0.9 + 0.0023 * kf);
        let m = 0.5 * (a + b);
        let apex = l + 1.5 * (m - l);
        let down = v(0.0, -1.0, 0.0);
        let t1 = facing([a, b, v(3.0, 2.0, 0.0)], DVec3::Y);
        let t2 = [apex, apex + down + v(0.25, 0.0, -0.2), apex + down + v(0.25, 0.0, 0.2)];
        let mut tris = floor();
        tris.extend([t1, t2]);
        let light = Light::new(vec![l]).unwrap();
        let Ok(s) = Scene::build("bite", std::path::Path::new("bite"), &tris, light, None) else { continue };
        let acc = penumbra::structures::build("brute", &tris).unwrap();
        let go = |mode| {
            let cfg = Config {
                classes: ClassSpec::Auto,
                mode,
                receivers: Receivers::Facing,
                threads: Some(1),
                ..Config::default()
            };
            counts(&run(&s, acc.as_ref(), &cfg, None).unwrap())
        };
        let exact = go(Mode::Exact);
        assert_eq!(go(Mode::Fast), exact, "fast and exact modes must agree (k = {k})");
        modes_agree += 1;
        let plain = go(Mode::UnfilteredF64);
        if plain != exact {
            wrong.push(format!("k = {k}: plain f64 {plain:?}, exact {exact:?}"));
        }
    }
    assert_eq!(modes_agree, 40);
    assert!(!wrong.is_empty(), "plain f64 agreed with the exact predicates everywhere: the suite does not bite");
    eprintln!("unfiltered f64 baseline differs from exact on {} of 40: {wrong:#?}", wrong.len());
}

/// EEE set-up: the segment light L = (-1, 8, 0)–(1, 8, 0) (its one edge casts
/// EEE events) over one floor triangle (-6000,0,-6000), (6000,0,-6000), (0,0,6000),
/// far larger than any shadow here, so that no critical line from L past an
/// occluder reaches a floor edge. Its edge z = -600 is parallel to L: their
/// selection tetrahedron is flat (conservatively it selects every edge), and
/// each of the 6 occluder edges it pairs with crosses their common plane
/// z = -750·(8 − y) outside the segment (|z| ≤ 1024 at y ≥ 2): no line meets all
/// three, `no_valid_lines` 6 in every configuration below. A line from q = (q_x, 8, 0)
/// through (x, 4, z) reaches y = 2 at (1.5·x − 0.5·q_x, 2, 1.5·z). T1 (y = 4)
/// has the edge e1 = (0,4,-10)–(0,4,10) and its apex (-20,4,0) far to the
/// side; every face is a single triangle, so every edge is a silhouette edge.
fn eee_t1() -> [DVec3; 3] {
    facing([v(0.0, 4.0, -10.0), v(0.0, 4.0, 10.0), v(-20.0, 4.0, 0.0)], DVec3::Y)
}

/// Builds the EEE configuration with `occluders` (placed by each of the three
/// exact maps), runs the EEE class through every structure in both modes with
/// tolerance `tol`, and checks (events, curves, faces_intersected) and the
/// skip counts `skips` (reasons not listed must be 0).
fn check_eee(name: &str, occluders: &[[DVec3; 3]], tol: f64, want: (u64, u64, u64), skips: &[(&str, u64)]) {
    type Map = Box<dyn Fn(DVec3) -> DVec3>;
    let maps: [(&str, Map); 3] = [
        ("as built", Box::new(|p| p)),
        ("1e7 from the origin", Box::new(|p| p + DVec3::new(1e7, -1e7, 1e7))),
        ("2^-20 scale", Box::new(|p| p * 2f64.powi(-20))),
    ];
    let reasons =
        ["shares_vertex", "fan_at_light_vertex", "no_line_family", "no_valid_lines", "interval_below_tolerance"];
    for (label, f) in &maps {
        let mut tris = vec![facing([v(-6000.0, 0.0, -6000.0), v(6000.0, 0.0, -6000.0), v(0.0, 0.0, 6000.0)], DVec3::Y)];
        tris.extend(occluders.iter().copied());
        let tris: Vec<[DVec3; 3]> = tris.iter().map(|t| t.map(f)).collect();
        let light = Light::new(vec![f(v(-1.0, 8.0, 0.0)), f(v(1.0, 8.0, 0.0))]).unwrap();
        let s = Scene::build(name, std::path::Path::new(name), &tris, light, None).unwrap();
        let cfg = Config { receivers: Receivers::Facing, eee_tolerance: tol, ..Config::default() };
        eee_runs(&s, &tris, cfg, |mode, spec, r| {
            let ctx = format!("{name} ({label}, {mode:?}, {spec})");
            assert_eq!(counts(&r), vec![("EEE".to_string(), want.0, want.1, want.2)], "{ctx}");
            let st = &r.classes[0].1;
            for reason in reasons {
                let want = skips.iter().find(|s| s.0 == reason).map_or(0, |s| s.1);
                let got = st.skipped.iter().find(|(k, _)| k.name() == reason).map_or(0, |(_, v)| *v);
                assert_eq!(got, want, "{ctx}: {reason}");
            }
            for c in &r.curves {
                assert!(c.points.iter().all(|p| p.is_finite()), "{ctx}: {c:?}");
            }
        });
    }
}

/// Runs the EEE class of `s` (its triangles `tris`) with `cfg` in both
/// predicate modes through every structure, one thread.
fn eee_runs(
    s: &Scene,
    tris: &[[DVec3; 3]],
    cfg: Config,
    mut each: impl FnMut(Mode, &str, penumbra::propagate::RunResult),
) {
    for mode in [Mode::Fast, Mode::Exact] {
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, tris).unwrap();
            let cfg = Config { classes: ClassSpec::List(vec![EventClass::Eee]), mode, threads: Some(1), ..cfg.clone() };
            each(mode, spec, run(s, a.as_ref(), &cfg, None).unwrap());
        }
    }
}

/// Whether two triangles have the same vertices, in any order.
fn same_triangle(a: &[DVec3; 3], b: &[DVec3; 3]) -> bool {
    let key = |t: &[DVec3; 3]| {
        let mut k = t.map(|p| p.to_array());
        k.sort_by(|x, y| x.partial_cmp(y).unwrap());
        k
    };
    key(a) == key(b)
}

#[test]
fn eee_with_parallel_scene_edges() {
    // T2 (y = 2) = (0.25,2,-1), (0.25,2,1), (-0.25,2,0) lies inside the image of
    // e1 at y = 2 (x ∈ [-0.5, 0.5], z ∈ [-15, 15]) and far from the images of
    // T1's other edges (near z = ±15 and x ≤ 0.5 − 4.5·s). Its edge A at
    // x = 0.25 is parallel to e1: (L, e1, A) is the planar fan of Appendix B.
    // Their plane x = (4 − y)/8 meets the light at Y = (−0.5, 8, 0) (t = 1/4);
    // e1 (y = 4) lies between Y and A (y = 2), and the line from Y to A's
    // point (0.25, 2, z) crosses e1 at z·2/3, inside it: the whole of A is
    // valid, and beyond it the lines reach the floor along x = 0.5,
    // z ∈ [−4/3, 4/3]: one event, one curve, one face (tests/eee.rs checks
    // the segment). Its edges B and C span x ∈ [-0.25, 0.25], so for each q
    // with −0.5·q_x in that range exactly one line meets e1 and the edge: 2
    // events, each one arc on the floor (the faces they graze are adjacent to
    // their features). Events 3, curves 3, intersected 3. The selection
    // pairs the three edges of each triangle (shared vertices): shares_vertex
    // 3 · 3 = 9; no other pair meets a selection tetrahedron.
    let t2 = facing([v(0.25, 2.0, -1.0), v(0.25, 2.0, 1.0), v(-0.25, 2.0, 0.0)], DVec3::Y);
    check_eee("EEE parallel edges", &[eee_t1(), t2], 1e-9, (3, 3, 3), &[("shares_vertex", 9), ("no_valid_lines", 6)]);
}

/// The faces the EEE event of light edge 0 and the scene edges `e` (as
/// position pairs) meets, through every structure in both modes (they must
/// agree), as triangles.
fn eee_faces_of(s: &Scene, e: [[DVec3; 2]; 2]) -> Vec<[DVec3; 3]> {
    let tris = s.triangle_positions();
    let edge_of = |p: [DVec3; 2]| {
        let idx = |x: DVec3| s.vertices.iter().position(|&y| y == x).unwrap() as u32;
        let (a, b) = (idx(p[0]), idx(p[1]));
        s.adjacency.edges.iter().position(|ed| ed.v == [a.min(b), a.max(b)]).unwrap() as u32
    };
    let want = [edge_of(e[0]), edge_of(e[1])];
    let en = penumbra::events::enumerate_eee(
        s,
        &penumbra::accel::BruteForce::build(&tris),
        &penumbra::geom::Predicates::new(Mode::Exact),
    );
    let ei = en
        .events
        .iter()
        .position(|ev| ev.light_edge == 0 && (ev.edges == want || ev.edges == [want[1], want[0]]))
        .expect("the event is cast") as u32;
    let mut out: Option<Vec<[DVec3; 3]>> = None;
    eee_runs(s, &tris, Config { record_faces: true, ..Config::default() }, |mode, spec, r| {
        let got: Vec<[DVec3; 3]> =
            r.classes[0].1.faces_met.iter().filter(|(e, _)| *e == ei).map(|&(_, f)| tris[f as usize]).collect();
        match &out {
            None => out = Some(got),
            Some(w) => assert_eq!(&got, w, "{mode:?}, {spec}"),
        }
    });
    out.unwrap()
}

#[test]
fn eee_fan_meets_the_faces_lying_in_its_plane_where_they_overlap() {
    // The planar fan of eee_with_parallel_scene_edges: light edge
    // (−1,8,0)–(1,8,0), e1 = (0,4,±10) and A = (0.25,2,±1), parallel, in the
    // plane P: x = (4 − y)/8, which meets the light edge at Y = (−0.5,8,0).
    // Its lines run from Y through A's points (0.25,2,z), |z| ≤ 1; beyond A
    // (y < 2) the line through (0.25,2,z) is at Y + s((0.25,2,z) − Y) with
    // s = (8 − y)/6, so at y = 1.5 the fan spans |z| ≤ 13/12 and at y = 1,
    // |z| ≤ 7/6. Two faces lying in P (x = 0.3125 at y = 1.5, x = 0.375 at
    // y = 1): F_in = (0.3125,1.5,±0.5), (0.375,1,0) lies inside the fan
    // region, so the closed fan meets it; F_out = (0.3125,1.5,3|4),
    // (0.375,1,3.5) lies in P beyond the fan's side, so it does not.
    let floor = facing([v(-6000.0, 0.0, -6000.0), v(6000.0, 0.0, -6000.0), v(0.0, 0.0, 6000.0)], DVec3::Y);
    let t2 = facing([v(0.25, 2.0, -1.0), v(0.25, 2.0, 1.0), v(-0.25, 2.0, 0.0)], DVec3::Y);
    let f_in = [v(0.3125, 1.5, -0.5), v(0.3125, 1.5, 0.5), v(0.375, 1.0, 0.0)];
    let f_out = [v(0.3125, 1.5, 3.0), v(0.3125, 1.5, 4.0), v(0.375, 1.0, 3.5)];
    let tris = vec![floor, eee_t1(), t2, f_in, f_out];
    let light = Light::new(vec![v(-1.0, 8.0, 0.0), v(1.0, 8.0, 0.0)]).unwrap();
    let s = Scene::build("fan plane", std::path::Path::new("fan plane"), &tris, light, None).unwrap();
    let faces = eee_faces_of(&s, [[v(0.0, 4.0, -10.0), v(0.0, 4.0, 10.0)], [v(0.25, 2.0, -1.0), v(0.25, 2.0, 1.0)]]);
    let has = |t: [DVec3; 3]| faces.iter().any(|f| same_triangle(f, &t));
    assert!(has(f_in), "{faces:?}");
    assert!(!has(f_out), "{faces:?}");
    // And the floor, where the fan's lines land (x = 0.5, |z| ≤ 4/3).
    assert!(has(floor), "{faces:?}");
}

#[test]
fn eee_through_a_crossing_meets_the_faces_lying_in_its_plane_where_they_overlap() {
    // The two interpenetrating boxes of the EEEn crossing fan: `ea` along x at
    // (y, z) = (0, 4) on box A = [−2, 2] × [−1, 0] × [3, 4], `eb` along y at
    // (x, z) = (0, 4) on box B (section |x − 1| + |z − 4| ≤ 1, y ∈ [−2, 2]),
    // crossing at X = (0, 0, 4). The segment light (−1,−1,10)–(1,−1,10): every
    // line of the event through q = (q_x, −1, 10) and X (`ea` tangent, the
    // light point having y < 0; `eb` tangent, |z − 4| = 6 > |q_x|), so the
    // lines lie in the plane z = 4 − 6y and the valid set is the whole light
    // edge. Beyond X the lines run X + s(−q_x, 1, −6), spanning |x| ≤ y at
    // height y. F_in, in that plane at y = 0.5 and 0.25 with |x| ≤ 0.1, lies
    // inside that region: the closed surface meets it. F_out, in the plane
    // with x ≥ 0.75, lies beyond the region's side. The floor receives the
    // lines (z = 0 at y = 2/3).
    let mut tris = vec![facing([v(-20.0, -20.0, 0.0), v(20.0, -20.0, 0.0), v(0.0, 20.0, 0.0)], DVec3::Z)];
    tris.extend(prism(&[(-2.0, 3.0), (2.0, 3.0), (2.0, 4.0), (-2.0, 4.0)], [-1.0, 0.0]));
    tris.extend(prism(&[(0.0, 4.0), (1.0, 3.0), (2.0, 4.0), (1.0, 5.0)], [-2.0, 2.0]));
    let f_in = [v(-0.1, 0.5, 1.0), v(0.1, 0.5, 1.0), v(0.0, 0.25, 2.5)];
    let f_out = [v(0.75, 0.5, 1.0), v(0.875, 0.5, 1.0), v(0.8125, 0.25, 2.5)];
    tris.extend([f_in, f_out]);
    let light = Light::new(vec![v(-1.0, -1.0, 10.0), v(1.0, -1.0, 10.0)]).unwrap();
    let s = Scene::build("crossing plane", std::path::Path::new("crossing plane"), &tris, light, None).unwrap();
    let faces = eee_faces_of(&s, [[v(-2.0, 0.0, 4.0), v(2.0, 0.0, 4.0)], [v(0.0, -2.0, 4.0), v(0.0, 2.0, 4.0)]]);
    let has = |t: [DVec3; 3]| faces.iter().any(|f| same_triangle(f, &t));
    assert!(has(f_in), "{faces:?}");
    assert!(!has(f_out), "{faces:?}");
    assert!(has(tris[0]), "the floor: {faces:?}");
    assert_eq!(faces.len(), 2, "{faces:?}");
}

#[test]
fn eee_with_an_edge_parallel_to_the_light_edge_meets_the_faces_lying_in_its_plane_where_they_overlap() {
    // Segment light (−1,−1,10)–(1,−1,10) and ep = (±2, 0, 7), parallel to it:
    // every line lies in their plane P: z = 7 − 3y and passes through
    // X = (0.25, 1, 4), where ej = (0.25, 1, 2)–(0.25, 1, 6) crosses P. The
    // line from q = (q_x, −1, 10) meets ep at (q_x/2 + 1/8, 0, 7), inside for
    // every q_x ∈ [−1, 1], then X, the farthest; both edges have one wing off
    // the plane through them and the line (tangent), so the whole light edge
    // is valid. Beyond X the lines run X + s(0.25 − q_x, 2, −6): at y = 1.5,
    // x ∈ [1/16, 9/16]; at y = 2, x ∈ [−1/8, 7/8]. F_in, in P with vertices
    // (0.25, 1.5) and (0.25 | 0.5, 2), lies inside that region; F_out, in P
    // at x ≥ 2, beyond its side.
    let floor = facing([v(-20.0, -20.0, 0.0), v(20.0, -20.0, 0.0), v(0.0, 20.0, 0.0)], DVec3::Z);
    let tp = [v(-2.0, 0.0, 7.0), v(2.0, 0.0, 7.0), v(0.0, -0.5, 9.0)];
    let tj = [v(0.25, 1.0, 2.0), v(0.25, 1.0, 6.0), v(1.25, 1.0, 4.0)];
    let f_in = [v(0.25, 1.5, 2.5), v(0.25, 2.0, 1.0), v(0.5, 2.0, 1.0)];
    let f_out = [v(2.0, 1.5, 2.5), v(2.0, 2.0, 1.0), v(2.5, 2.0, 1.0)];
    let tris = vec![floor, tp, tj, f_in, f_out];
    let light = Light::new(vec![v(-1.0, -1.0, 10.0), v(1.0, -1.0, 10.0)]).unwrap();
    let s = Scene::build("light-edge plane", std::path::Path::new("light-edge plane"), &tris, light, None).unwrap();
    let faces = eee_faces_of(&s, [[tp[0], tp[1]], [tj[0], tj[1]]]);
    let has = |t: [DVec3; 3]| faces.iter().any(|f| same_triangle(f, &t));
    assert!(has(f_in), "{faces:?}");
    assert!(!has(f_out), "{faces:?}");
    assert!(has(floor), "{faces:?}");
    assert_eq!(faces.len(), 2, "{faces:?}");
    // ep moved to (±2, 2, 1), in P beyond X: the line from q meets it at
    // (3/8 − q_x/2, 2, 1), the farthest, so the surface is the part of P
    // beyond ep's line (y > 2) between the rays from X through those hits.
    // F_mid, in P between X and ep (y ≤ 1.75), is not beyond it; F_in2 at
    // y ∈ [2.125, 2.25] (x ∈ [−0.17, 0.95] at y = 2.125) is.
    let tp = [v(-2.0, 2.0, 1.0), v(2.0, 2.0, 1.0), v(0.0, 2.5, 3.0)];
    let f_mid = [v(0.25, 1.5, 2.5), v(0.25, 1.75, 1.75), v(0.5, 1.75, 1.75)];
    let f_in2 = [v(0.25, 2.125, 0.625), v(0.25, 2.25, 0.25), v(0.5, 2.25, 0.25)];
    let tris = vec![floor, tp, tj, f_mid, f_in2];
    let light = Light::new(vec![v(-1.0, -1.0, 10.0), v(1.0, -1.0, 10.0)]).unwrap();
    let s = Scene::build("light-edge plane", std::path::Path::new("light-edge plane"), &tris, light, None).unwrap();
    let faces = eee_faces_of(&s, [[tp[0], tp[1]], [tj[0], tj[1]]]);
    let has = |t: [DVec3; 3]| faces.iter().any(|f| same_triangle(f, &t));
    assert!(has(f_in2) && has(floor) && !has(f_mid), "{faces:?}");
    assert_eq!(faces.len(), 2, "{faces:?}");
}

#[test]
fn eee_end_line_alone_meets_a_face_in_the_plane_of_the_light_edge() {
    // Light edge (−1,8,0)–(1,8,0), e1 = (0,4,±0.5), e2 = (−1,2,−2)–(1,2,2).
    // The line from q = (q_x,8,0) through (0,4,z1) reaches y = 2 at
    // (−q_x/2, 2, 1.5 z1), on e2 = (s,2,2s) when z1 = −2q_x/3: valid while
    // |z1| ≤ 0.5, i.e. |q_x| ≤ 0.75 (t ∈ [1/8, 7/8]); the end line at
    // q_x = 0.75 passes through e1's endpoint v = (0,4,−0.5). The plane of
    // the light edge and v is z = (y − 8)/8; every other line meets it only
    // at its light point, and lies above it (z > (y − 8)/8) beyond e2. The end
    // line reaches y = 1 at X = (−0.5625, 1, −0.875). F_end, in that plane
    // with X on its edge (−1,1,−0.875)–(0,1,−0.875) and the line leaving
    // through its interior towards y = 0.5, meets the closed surface along
    // that line alone; F_off, the same face 0.01 below the plane, meets no
    // line.
    let t1 = facing([v(0.0, 4.0, -0.5), v(0.0, 4.0, 0.5), v(-3.0, 4.0, 0.0)], DVec3::Y);
    let t2 = facing([v(-1.0, 2.0, -2.0), v(1.0, 2.0, 2.0), v(3.0, 2.0, -1.0)], DVec3::Y);
    let f_end = [v(-1.0, 1.0, -0.875), v(0.0, 1.0, -0.875), v(-0.5, 0.5, -0.9375)];
    let f_off = f_end.map(|p| p - v(0.0, 0.0, 0.01));
    let tris = vec![t1, t2, f_end, f_off];
    let light = Light::new(vec![v(-1.0, 8.0, 0.0), v(1.0, 8.0, 0.0)]).unwrap();
    let s = Scene::build("end line", std::path::Path::new("end line"), &tris, light, None).unwrap();
    let faces = eee_faces_of(&s, [[v(0.0, 4.0, -0.5), v(0.0, 4.0, 0.5)], [v(-1.0, 2.0, -2.0), v(1.0, 2.0, 2.0)]]);
    let has = |t: [DVec3; 3]| faces.iter().any(|f| same_triangle(f, &t));
    assert!(has(f_end), "{faces:?}");
    assert!(!has(f_off), "{faces:?}");
}

#[test]
fn eee_with_nearly_parallel_scene_edges() {
    // T2' = (0.25,2,-1024), (0.25 + 2^-29, 2, 1024), (30,2,0): its long edge A'
    // turns by 2^-29 / 2048 = 2^-40 ≈ 0.91e-12 rad from e1 (every coordinate
    // stays exact 1e7 from the origin, where doubles are 2^-29 apart). A' is
    // not parallel to e1: a genuine event. The line from q in the plane of q
    // and e1 (x = −0.5·q_x at y = 2) crosses A' at
    // z = (−0.5·q_x − 0.25)·2048/2^-29 − 1024 and reaches e1 only for
    // |z| ≤ 15, so its light points are t = (q_x + 1)/2 ∈ 0.25 − 2^-40·[1009,
    // 1039]: an interval of width 30·2^-40 ≈ 2.7e-11.
    // A' is long enough to pair with T1's side edges S± = (0,4,±10)–(-20,4,0)
    // too: the plane of q and A' crosses y = 4 at x = q_x/3 + 1/6, which meets
    // S± (x ≤ 0) for t ≤ 0.25 up to where the line passes e1's ends: two wide
    // events, each one arc on the floor (A' and S± graze faces adjacent to
    // their features). T2''s other edges reach x ≤ 0.5 only at |z| ≥ 1015,
    // outside every image of T1's edges; the floor is out of reach of all
    // lines. Events 3, shares_vertex 9.
    let d = 2f64.powi(-29);
    let t2 = facing([v(0.25, 2.0, -1024.0), v(0.25 + d, 2.0, 1024.0), v(30.0, 2.0, 0.0)], DVec3::Y);
    // With the default tolerance (resolution 2e-9) the narrow interval is not
    // resolved: no curve from it, counted. The faces it meets are pure
    // geometry, the same as at the fine tolerance below: curves 2,
    // intersected 3.
    check_eee(
        "EEE nearly parallel edges",
        &[eee_t1(), t2],
        1e-9,
        (3, 2, 3),
        &[("shares_vertex", 9), ("no_valid_lines", 6), ("interval_below_tolerance", 1)],
    );
    // With tolerance 1e-13 (resolution 2e-13) it is resolved: one more arc.
    check_eee(
        "EEE nearly parallel edges, fine",
        &[eee_t1(), t2],
        1e-13,
        (3, 3, 3),
        &[("shares_vertex", 9), ("no_valid_lines", 6)],
    );
}

#[test]
fn eee_with_vertex_sharing_edges() {
    // T1' = P, A, B with P = (0,4,0), A = (-3,4,-2), B = (-3,4,-1), and T2 = P,
    // C, D hanging from P: C = (1,2,-1), D = (1,2,-2); both lie on the side
    // z < 0 of the plane z = 0 of the light edge and P, so P is tangent and
    // casts an EV event. Every pair of edges
    // through P (3 in T1', 3 in T2, PA/PB × PC/PD = 4, and the floor's 3) is
    // rejected as shares_vertex = 13: the lines through P and the light edge are
    // the EV event of P, which is counted once, as EV. No other pair meets a
    // selection tetrahedron: tet(L, CD) reaches y = 4 only at x ∈ [1/3, 1],
    // tet(L, PC) and tet(L, PD) only in a triangle at x ≥ 0 touching P, T1' lies
    // at x ≤ 0 touching P, and tet(L, e) for e in T1' lies above y = 4 where T2
    // has only P. Events 0.
    let p = v(0.0, 4.0, 0.0);
    let t1 = facing([p, v(-3.0, 4.0, -2.0), v(-3.0, 4.0, -1.0)], DVec3::Y);
    let t2 = [p, v(1.0, 2.0, -1.0), v(1.0, 2.0, -2.0)];
    check_eee("EEE vertex-sharing edges", &[t1, t2], 1e-9, (0, 0, 0), &[("shares_vertex", 13), ("no_valid_lines", 6)]);
    // P's EV event exists exactly once.
    let tris = vec![facing([v(-6000.0, 0.0, -6000.0), v(6000.0, 0.0, -6000.0), v(0.0, 0.0, 6000.0)], DVec3::Y), t1, t2];
    let light = Light::new(vec![v(-1.0, 8.0, 0.0), v(1.0, 8.0, 0.0)]).unwrap();
    let s = Scene::build("share", std::path::Path::new("share"), &tris, light, None).unwrap();
    let pi = s.vertices.iter().position(|&x| x == p).unwrap() as u32;
    for mode in [Mode::Fast, Mode::Exact] {
        let ev = penumbra::events::enumerate_ev(&s, &penumbra::geom::Predicates::new(mode));
        let at_p = ev.events.iter().filter(|e| matches!(e, penumbra::events::PlanarEvent::Ev(x) if x.vertex == pi));
        assert_eq!(at_p.count(), 1, "{mode:?}");
    }
}
