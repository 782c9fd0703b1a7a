//! `events`, `curves` and `faces_intersected` do not depend on the predicate
//! mode, the thread count, or transforms that are exact in floating point; on
//! a general-position scene also not on rotations and scales. (Runs go
//! through the k-DOP tree, which `accel_scenes` shows equal to brute force.)

use crate::common::*;
use glam::{DQuat, DVec3};
use penumbra::geom::{Mode, Predicates};
use penumbra::scene::Scene;

fn run_accel(s: &Scene, mode: Mode, threads: usize) -> penumbra::propagate::RunResult {
    run_with(s, "kdop:k=6", mode, threads)
}

/// Asserts that `f` maps every coordinate of the scene exactly (so every exact
/// predicate must answer the same on the image): `f` is applied coordinate-wise
/// as `x → a·x + b` with the error of the sum checked to be zero.
fn exact_affine(s: &Scene, scale: f64, shift: DVec3) -> Scene {
    let check = |x: f64, b: f64| {
        let p = x * scale;
        assert_eq!(p / scale, x, "scale {scale} is not exact on {x}");
        let r = p + b;
        assert!(r - p == b && r - b == p, "shift {b} is not exact on {p}");
        r
    };
    for v in s.vertices.iter().chain(s.light.vertices()) {
        check(v.x, shift.x);
        check(v.y, shift.y);
        check(v.z, shift.z);
    }
    s.transformed(|v| v * scale + shift, false).unwrap()
}

/// Exact transforms (the translation only when `shift` is given: a scene
/// whose coordinates use every bit of the mantissa has no exact one).
fn exact_transforms(s: &Scene, shift: Option<DVec3>) -> Vec<(String, Scene)> {
    let mut out = vec![
        ("scale 2^-10".into(), exact_affine(s, 2f64.powi(-10), DVec3::ZERO)),
        ("scale 2^10".into(), exact_affine(s, 2f64.powi(10), DVec3::ZERO)),
    ];
    if let Some(shift) = shift {
        out.push((format!("translate {shift}"), exact_affine(s, 1.0, shift)));
    }
    // Permutations and mirrors change the position order of edge endpoints,
    // hence which way EEE and EEEn parameterise their surfaces: the counts
    // must not depend on it (the EEEn parameter edge is chosen by geometry,
    // `EeenEvent::edges`).
    out.extend([
        ("cyclic axis permutation".into(), s.transformed(|v| DVec3::new(v.y, v.z, v.x), false).unwrap()),
        ("swap x and z".into(), s.transformed(|v| DVec3::new(v.z, v.y, v.x), true).unwrap()),
        ("reflect y".into(), s.transformed(|v| DVec3::new(v.x, -v.y, v.z), true).unwrap()),
        ("reflect x and z".into(), s.transformed(|v| DVec3::new(-v.x, v.y, -v.z), false).unwrap()),
    ]);
    out
}

fn check_invariant(
    name: &str,
    shift: Option<DVec3>,
    exact_mode: bool,
    exact_classes: Option<&[penumbra::scene::EventClass]>,
    full: bool,
) {
    let s = scene(name);
    let base = run_accel(&s, Mode::Fast, 2);
    let want = counts(&base);
    // (The Cornell box's EVn surfaces all start at block corners on the floor
    // and run below it: events but no curves; the interior has EVn curves.
    // It has no EEEn event either: of the triples its selection forms, all but
    // 6 hold a parallel pair or share a vertex, and those 6 have no valid line
    // — tests/suite/eeen.rs decides every triple of it by brute force.)
    assert!(
        want.iter().all(|c| c.1 > 0 && (c.2 > 0 || c.0 == "EVn") || c.0 == "EEEn" && name.starts_with("cornell")),
        "{name}: trivial counts {want:?}"
    );
    if exact_mode {
        assert_eq!(counts(&run_accel(&s, Mode::Exact, 2)), want, "{name}: exact mode");
    }
    if let Some(classes) = exact_classes {
        // Exact mode on a subset of the classes (CI time: exact-mode VE alone
        // takes half a minute on the interior; VE's fast = exact is shown on the
        // Cornell box, the general scene, the tiny and hard-case scenes and the
        // big-rational wedge reference).
        let cfg_classes = penumbra::scene::ClassSpec::List(classes.to_vec());
        let fast = counts(&run_classes(&s, "kdop:k=6", Mode::Fast, 2, cfg_classes.clone()));
        assert_eq!(
            counts(&run_classes(&s, "kdop:k=6", Mode::Exact, 2, cfg_classes)),
            fast,
            "{name}: exact mode, {classes:?}"
        );
    }
    for (label, t) in exact_transforms(&s, shift) {
        if !full && (label.starts_with("scale 2^10") || label.starts_with("swap") || label.starts_with("reflect x")) {
            continue; // (CI time: the interior keeps one scale and one mirror)
        }
        assert_eq!(t.silhouette_edges(), s.silhouette_edges(), "{name}: {label}: silhouettes");
        assert_eq!(counts(&run_accel(&t, Mode::Fast, 2)), want, "{name}: {label}");
    }
}

#[test]
fn cornell_box_is_invariant() {
    // Its published coordinates are not dyadic: a translation is exact only while
    // no coordinate changes binade, hence small integers.
    check_invariant("cornell_box.toml", Some(DVec3::new(3.0, -2.0, 1.0)), true, None, true);
}

#[test]
fn interior_is_invariant() {
    // (EEEn's fast = exact is shown on the Cornell box and general scenes
    // here, and on every small scene in tests/suite/eeen.rs; CI time.)
    use penumbra::scene::EventClass::{Eee, Ev, Evn};
    check_invariant("interior.toml", Some(DVec3::new(8192.0, -4096.0, 2048.0)), false, Some(&[Ev, Eee, Evn]), false);
}

#[test]
fn general_position_scenes_are_invariant_under_exact_transforms() {
    // Every class, exact mode included. Its nearly parallel edges (split quads,
    // rotated) make EEEn triples that are thin in one parameter and wide in
    // the others: before the parameter edge was chosen by its spread, a cyclic
    // permutation lost one of 14 events and swapping x and z gave 11 curves
    // instead of 8.
    check_invariant("general.toml", None, true, None, true);
    check_invariant("tetra.toml", None, true, None, true);
}

#[test]
fn curves_are_identical_for_one_and_two_threads() {
    let s = scene("interior.toml");
    let a = run_accel(&s, Mode::Fast, 1);
    let b = run_accel(&s, Mode::Fast, 2);
    assert_eq!(a.curves, b.curves);
}

#[test]
fn general_position_scene_is_invariant_under_rotation_and_scale() {
    let s = scene("general.toml");
    let base = run_accel(&s, Mode::Fast, 2);
    let want = counts(&base);
    assert!(want.iter().all(|c| c.1 > 0 && c.2 > 0));
    assert_eq!(counts(&run_accel(&s, Mode::Exact, 2)), want, "general: exact mode");
    let rot = DQuat::from_axis_angle(DVec3::new(0.3, -0.8, 0.52).normalize(), 1.234);
    // EEE events whose valid set is resolvable (some interval of width ≥ 1e-6):
    // the general scene also has exact events a few ulps wide (critical lines
    // near a vertex–vertex line), which a rotation's rounding can create or
    // remove — those are not in general position. Nor are the planar fans of
    // its exactly parallel edges (the halves of split quads): rotated, the
    // edges are no longer parallel and the fan becomes a regulus a few ulps wide.
    let wide = |sc: &Scene| {
        let tris = sc.triangle_positions();
        let en = penumbra::events::enumerate_eee(
            sc,
            &penumbra::accel::BruteForce::build(&tris),
            &Predicates::new(Mode::Fast),
        );
        en.events
            .iter()
            .filter(|e| e.surface.fan.is_none() && e.surface.intervals.iter().any(|i| i.t[1] - i.t[0] >= 1e-6))
            .count()
    };
    let want_wide = wide(&s);
    // The fans' own events and curves, which a rotation replaces by narrow
    // reguli: allowed on top of the 2 % below.
    let fan_slack = {
        let tris = s.triangle_positions();
        let en = penumbra::events::enumerate_eee(
            &s,
            penumbra::structures::build("kdop:k=6", &tris).unwrap().as_ref(),
            &Predicates::new(Mode::Fast),
        );
        let fan = |i: u32| en.events[i as usize].surface.fan.is_some();
        let curves = base.curves.iter().filter(|c| c.class == penumbra::scene::EventClass::Eee && fan(c.event)).count();
        (en.events.iter().filter(|e| e.surface.fan.is_some()).count() + curves) as f64
    };
    let want_evn = resolvable_evn(&s);
    assert!(want_evn.0 > 20 && want_evn.1 > 20, "{want_evn:?}");
    assert!(want_wide > 100, "{want_wide}");
    for scale in [1e-3, 1.0, 1e3] {
        let t = s.transformed(|v| rot * v * scale, false).unwrap();
        let got = counts(&run_accel(&t, Mode::Fast, 2));
        assert_eq!(got[..2], want[..2], "rotation and scale {scale}");
        assert_eq!(resolvable_evn(&t), want_evn, "rotation and scale {scale}: resolvable EVn events and their curves");
        assert_eq!(wide(&t), want_wide, "rotation and scale {scale}: resolvable EEE events");
        let (g, w) = (&got[2], &want[2]);
        assert_eq!(g.0, "EEE");
        // Events and curves; not EEE `faces_intersected`: it is decided
        // exactly for every event, the near-degenerate ones included (the
        // split quads' nearly parallel edges, valid sets a few ulps wide),
        // whose faces a rotation's rounding legitimately changes (264 → 241
        // at scale 1). It is compared under exact transforms
        // (general_position_scenes_are_invariant_under_exact_transforms) and,
        // under rotations, on the strict general-position `tetra` scene
        // (tests/suite/transform_proptest.rs).
        for (x, y) in [(g.1, w.1), (g.2, w.2)] {
            assert!(
                (x as f64 - y as f64).abs() <= 0.02 * y as f64 + fan_slack,
                "rotation and scale {scale}: {g:?} vs {w:?} (fan slack {fan_slack})"
            );
        }
        // (EEEn is not compared under rotation: its triples with exactly
        // parallel or coplanar edges — the split quads — are planar fans, not
        // cast; rotated, those edges are only nearly so and the triple is a
        // genuine, castable regulus: 14 events / 11 curves became 14 / 10 at
        // scales 1e-3 and 1e3 and 11 / 7 at scale 1. Exact transforms keep
        // EEEn identical: general_position_scenes_are_invariant_under_exact_transforms;
        // the strict general-position `tetra` scene keeps every count under
        // rotations and scales, tests/suite/transform_proptest.rs.)
    }
}

/// EVn events of a general-position scene whose vertex is not within 1e-9
/// (relative) of the plane of a face on the edge, and their curves. The
/// general scene's objects have faces that were coplanar before its rotation
/// (quads split in two): a vertex of one half and an edge of the other give
/// EVn planes that nearly contain a face, where rounding decides tangency.
fn resolvable_evn(sc: &Scene) -> (usize, usize) {
    use penumbra::events::{PlanarEvent, enumerate_evn};
    let tris = sc.triangle_positions();
    let pred = Predicates::new(Mode::Fast);
    let en = enumerate_evn(sc, &penumbra::accel::BruteForce::build(&tris), &pred);
    let (lo, hi) = sc.bounds();
    let size = (hi - lo).length();
    let ok: Vec<bool> = en
        .events
        .iter()
        .map(|e| {
            let PlanarEvent::Evn(e) = e else { unreachable!() };
            let v = sc.vertices[e.vertex as usize];
            sc.adjacency.edges[e.edge as usize].faces.iter().all(|&f| {
                let [a, b, c] = sc.triangle(f);
                let n = (b - a).cross(c - a).normalize();
                n.dot(v - a).abs() > 1e-9 * size
            })
        })
        .collect();
    let evn = penumbra::scene::ClassSpec::List(vec![penumbra::scene::EventClass::Evn]);
    let r = run_classes(sc, "brute", Mode::Fast, 2, evn);
    (ok.iter().filter(|x| **x).count(), r.curves.iter().filter(|c| ok[c.event as usize]).count())
}

#[test]
fn json_report_is_byte_identical_across_runs_and_thread_counts() {
    use penumbra::propagate::{Config, Report, run};
    use penumbra::scene::{ClassSpec, Receivers};
    // (The general scene has every class; the interior's curves are shown
    // bit-identical for 1 and 2 threads above.)
    let s = scene("general.toml");
    let tris = s.triangle_positions();
    let accel = penumbra::structures::build("kdop:k=6,refine=1", &tris).unwrap();
    let json = |threads: usize| {
        let cfg = Config {
            classes: ClassSpec::Auto,
            mode: Mode::Fast,
            receivers: Receivers::Facing,
            threads: Some(threads),
            ..Config::default()
        };
        let r = run(&s, accel.as_ref(), &cfg, None).unwrap();
        let mut rep = Report::new(&s, accel.as_ref(), 0.0, cfg.mode, cfg.receivers, &r).without_timings();
        rep.threads = 0; // the one field that names the thread count
        rep.to_json()
    };
    let a = json(1);
    assert_eq!(a, json(2));
    assert_eq!(a, json(2));
    assert!(a.contains("\"VE\"") && a.contains("\"fallbacks\""));
}
