//! EEEn: the closed-form hyperboloid scene through the whole pipeline, the
//! selection-based enumeration against brute-force triples, and every curve
//! of the general and interior scenes checked by independent ray casting
//! (soundness), with sampled critical lines of every event (completeness).

use crate::common::*;
use glam::DVec3;
use penumbra::events::{EeenEvent, EventClass, enumerate_eeen, enumerate_eeen_brute};
use penumbra::geom::{Mode, Predicates};
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, Light, Scene};
use std::path::Path;

/// Family A of the rulings of x² + y² − z² = 1.
fn ruling_a(theta: f64, s: f64) -> DVec3 {
    DVec3::new(theta.cos() - s * theta.sin(), theta.sin() + s * theta.cos(), s)
}

/// The height where the B-ruling at angle φ meets the A-ruling at θ.
fn meet(phi: f64, theta: f64) -> f64 {
    ((phi - theta) / 2.0).tan()
}

/// Scene edges on A(0.6), A(0.3), A(0) (each with one wing triangle): the
/// lines meeting all three are the B-rulings `(cos φ + s sin φ, sin φ − s cos φ, s)`,
/// which cross the light plane z = −2 on the circle of radius √5 at angle
/// φ + atan 2. The light quad has radial sides at angles β0 < β1 (inner and
/// outer chords off that circle), so the valid lines are exactly
/// φ ∈ [β0 − atan 2, β1 − atan 2] = [0.9, 1.2]; their trace on the receiver
/// z = 3 is the arc of x² + y² = 10.
fn hyperboloid_scene() -> (Scene, [[DVec3; 2]; 3]) {
    let (pa, pb) = (0.5f64, 1.7f64);
    let edge = |th: f64, pad: f64| [ruling_a(th, meet(pa - pad, th)), ruling_a(th, meet(pb + pad, th))];
    let edges = [edge(0.6, 0.0), edge(0.3, 0.3), edge(0.0, 0.3)];
    let alpha = 2.0f64.atan();
    let ring = |r: f64, b: f64| DVec3::new(r * b.cos(), r * b.sin(), -2.0);
    let (b0, b1) = (0.9 + alpha, 1.2 + alpha);
    let light = Light::new(vec![ring(1.5, b0), ring(4.0, b0), ring(4.0, b1), ring(1.5, b1)]).unwrap();
    // Wings towards the axis, below the surface.
    let wing = |e: [DVec3; 2]| {
        let m = 0.5 * (e[0] + e[1]);
        DVec3::new(0.25 * m.x, 0.25 * m.y, m.z)
    };
    let mut tris: Vec<[DVec3; 3]> = edges.iter().map(|&e| [e[0], e[1], wing(e)]).collect();
    // The receiver, facing down to the light.
    tris.push([DVec3::new(-20.0, -20.0, 3.0), DVec3::new(0.0, 20.0, 3.0), DVec3::new(20.0, -20.0, 3.0)]);
    let s = Scene::build("hyperboloid_eeen", Path::new("hyperboloid_eeen"), &tris, light, None).unwrap();
    (s, edges)
}

#[test]
fn hyperboloid_arc_lies_on_the_analytic_conic_and_the_light_limits_it() {
    let (s, edges) = hyperboloid_scene();
    let tris = s.triangle_positions();
    for mode in [Mode::Fast, Mode::Exact] {
        let pred = Predicates::new(mode);
        let en = enumerate_eeen(&s, &penumbra::accel::BruteForce::build(&tris), &pred);
        assert_eq!(en.events.len(), 1, "{mode:?}: {:?}", en.skipped);
        let ev = &en.events[0];
        // The parameter edge is the first in position order; φ maps to t
        // through the height along its ruling.
        let pe = ev.edges[0];
        let ed = &s.adjacency.edges[pe as usize];
        let [a, b] = [s.vertices[ed.v[0] as usize], s.vertices[ed.v[1] as usize]];
        let [a, b] = if (a.x, a.y, a.z) <= (b.x, b.y, b.z) { [a, b] } else { [b, a] };
        let th = edges.iter().position(|e| (e[0] == a || e[0] == b) && (e[1] == a || e[1] == b)).unwrap();
        let theta = [0.6, 0.3, 0.0][th];
        let t_of = |phi: f64| (meet(phi, theta) - a.z) / (b.z - a.z);
        let want = [t_of(0.9).min(t_of(1.2)), t_of(0.9).max(t_of(1.2))];
        assert_eq!(ev.surface.intervals.len(), 1);
        let iv = ev.surface.intervals[0];
        assert!((iv.t[0] - want[0]).abs() < 1e-12 && (iv.t[1] - want[1]).abs() < 1e-12, "{iv:?} vs {want:?}");
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            let cfg = Config { classes: "eeen".parse().unwrap(), mode, threads: Some(1), ..Config::default() };
            let r = run(&s, a.as_ref(), &cfg, None).unwrap();
            assert_eq!(r.curves.len(), 1, "{spec}: one arc on the receiver: {:?}", r.curves);
            let c = r.curves[0];
            assert_eq!((c.class, c.face), (EventClass::Eeen, 3));
            assert!((c.u[0] - want[0]).abs() < 1e-9 && (c.u[1] - want[1]).abs() < 1e-9, "{spec}: {:?}", c.u);
            assert_curve_on_hyperboloid(&c, 3.0, spec);
        }
    }
}

#[test]
fn an_occluder_in_front_of_the_light_splits_the_arc() {
    // A triangle in z = −1.9 (just in front of the light) with its apex on the
    // axis and radial sides at angles 1.0 + atan 1.9 and 1.1 + atan 1.9: the
    // lines cross that plane at angle φ + atan 1.9, radius √(1 + 1.9²), so it
    // blocks exactly φ ∈ (1.0, 1.1) and the arc splits into [0.9, 1.0] and
    // [1.1, 1.2] (angles on the receiver z = 3: φ − atan 3).
    let (s0, edges) = hyperboloid_scene();
    let z = -1.9f64;
    let r = 2.0 * (1.0 + z * z).sqrt();
    let at = |phi: f64| {
        let b = phi + (-z).atan();
        DVec3::new(r * b.cos(), r * b.sin(), z)
    };
    let mut tris = s0.triangle_positions();
    tris.push([DVec3::new(0.0, 0.0, z), at(1.0), at(1.1)]);
    let s = Scene::build("hyperboloid_occ", Path::new("hyperboloid_occ"), &tris, s0.light.clone(), None).unwrap();
    let tris = s.triangle_positions();
    let pred = Predicates::new(Mode::Fast);
    let en = enumerate_eeen(&s, &penumbra::accel::BruteForce::build(&tris), &pred);
    let is_edge = |e: u32| {
        let ed = &s.adjacency.edges[e as usize];
        let p = [s.vertices[ed.v[0] as usize], s.vertices[ed.v[1] as usize]];
        edges.iter().any(|x| *x == p || *x == [p[1], p[0]])
    };
    let k = en.events.iter().position(|ev| ev.edges.iter().all(|&e| is_edge(e))).expect("the hyperboloid event");
    let r = run_classes(&s, "kdop:k=6", Mode::Fast, 1, "eeen".parse().unwrap());
    let arcs: Vec<_> = r.curves.iter().filter(|c| c.event == k as u32).collect();
    assert_eq!(arcs.len(), 2, "{:?}", r.curves);
    let phi = |x: DVec3| x.y.atan2(x.x) + 3.0f64.atan();
    let mut ends: Vec<[f64; 2]> = arcs
        .iter()
        .map(|c| {
            assert_eq!(c.face, 3);
            let (a, b) = (phi(c.points[0]), phi(c.points[1]));
            [a.min(b), a.max(b)]
        })
        .collect();
    ends.sort_by(|x, y| x[0].total_cmp(&y[0]));
    let want = [[0.9, 1.0], [1.1, 1.2]];
    for (g, w) in ends.iter().zip(want) {
        assert!((g[0] - w[0]).abs() < 1e-6 && (g[1] - w[1]).abs() < 1e-6, "{ends:?} vs {want:?}");
    }
}

/// Two parallel edges e_p = (∓3, 0, 4) and e_o = (∓3, 0, 2) in the plane
/// y = 0, the apex edge e_k = (0, ∓1, 6) crossing it at Y = (0, 0, 6), each
/// with one wing triangle off the plane (boundary edges: silhouettes), under
/// the square light [−1, 1]² at z = 10 facing down, over a floor at z = 0. The
/// line from the light point (x, 0, 10) through Y reaches e_p at x' = −x/2,
/// e_o at −x and the floor at −1.5 x: every light point of the open segment
/// x ∈ (−1, 1) gives a valid line (e_o farthest), so the fan's curve on the
/// floor is the segment y = 0, x ∈ [−1.5, 1.5].
#[test]
fn a_parallel_edge_fan_lands_on_the_floor_where_derived() {
    let v = DVec3::new;
    let tris = vec![
        [v(-20.0, -20.0, 0.0), v(20.0, -20.0, 0.0), v(0.0, 20.0, 0.0)],
        [v(-3.0, 0.0, 4.0), v(3.0, 0.0, 4.0), v(0.0, 1.0, 4.0)],
        [v(-3.0, 0.0, 2.0), v(3.0, 0.0, 2.0), v(0.0, 1.0, 2.0)],
        [v(0.0, -1.0, 6.0), v(0.0, 1.0, 6.0), v(1.0, 0.0, 6.0)],
    ];
    // Clockwise seen from above: the light faces down.
    let light =
        Light::new(vec![v(-1.0, -1.0, 10.0), v(-1.0, 1.0, 10.0), v(1.0, 1.0, 10.0), v(1.0, -1.0, 10.0)]).unwrap();
    let s = Scene::build("eeen_fan", Path::new("eeen_fan"), &tris, light, None).unwrap();
    let edge = |a: DVec3, b: DVec3| edge_index(&s, a, b);
    let (ep, eo, ek) = (
        edge(v(-3.0, 0.0, 4.0), v(3.0, 0.0, 4.0)),
        edge(v(-3.0, 0.0, 2.0), v(3.0, 0.0, 2.0)),
        edge(v(0.0, -1.0, 6.0), v(0.0, 1.0, 6.0)),
    );
    for mode in [Mode::Fast, Mode::Exact] {
        let pred = Predicates::new(mode);
        let en = enumerate_eeen(&s, &penumbra::accel::BruteForce::build(&tris), &pred);
        let fans: Vec<usize> = (0..en.events.len()).filter(|&i| en.events[i].surface.fan.is_some()).collect();
        assert_eq!(en.degenerate, fans.len() as u64);
        let i = *fans
            .iter()
            .find(|&&i| {
                let mut e = en.events[i].edges;
                e.sort_unstable();
                let mut want = [ep, eo, ek];
                want.sort_unstable();
                e == want
            })
            .unwrap_or_else(|| panic!("{mode:?}: the fan of e_p, e_o, e_k is cast: {:?} {:?}", en.events, en.skipped));
        // Every triple decided exactly finds the same events, fans included,
        // and so does the selection through every structure.
        assert_eq!(enumerate_eeen_brute(&s, &pred, false).events, en.events, "{mode:?}");
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            assert_eq!(enumerate_eeen(&s, a.as_ref(), &pred).events, en.events, "{spec} {mode:?}");
        }
        let ev = &en.events[i];
        assert_eq!(ev.edges[2], ek, "the apex edge is last");
        let fan = ev.surface.fan.unwrap();
        assert!((fan.apex - v(0.0, 0.0, 6.0)).length() < 1e-15, "{fan:?}");
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            let cfg = Config { classes: "eeen".parse().unwrap(), mode, threads: Some(1), ..Config::default() };
            let r = run(&s, a.as_ref(), &cfg, None).unwrap();
            let st = &r.classes.iter().find(|(c, _)| *c == EventClass::Eeen).unwrap().1;
            assert_eq!(st.degenerate, fans.len() as u64, "{spec}");
            let curves: Vec<_> = r.curves.iter().filter(|c| c.event as usize == i).collect();
            assert_eq!(curves.len(), 1, "{spec}: one segment on the floor: {:?}", r.curves);
            let c = curves[0];
            assert_eq!(c.face, 0);
            let mut x = [c.points[0].x, c.points[1].x];
            x.sort_by(f64::total_cmp);
            for p in c.points {
                assert!(p.y.abs() < 1e-12 && p.z.abs() < 1e-12, "{spec}: {p}");
            }
            assert!((x[0] + 1.5).abs() < 1e-9 && (x[1] - 1.5).abs() < 1e-9, "{spec}: {x:?}");
            // The arc is the segment: its middle lies on it too.
            let m = c.arc.unwrap().point(0.5 * (c.u[0] + c.u[1]));
            assert!(m.y.abs() < 1e-12 && m.z.abs() < 1e-12 && m.x.abs() < 1.5, "{spec}: {m}");
        }
    }
}

/// Two interpenetrating boxes whose edges cross inside both, and a third
/// edge: the planar fan through the crossing point. Box A = [−2, 2] ×
/// [−1, 0] × [3, 4] has the edge `ea` along x at (y, z) = (0, 4); box B, a
/// square prism along y ∈ [−2, 2] turned 45° (section |x − 1| + |z − 4| ≤ 1),
/// has the edge `eb` along y at (x, z) = (0, 4): they cross at X = (0, 0, 4)
/// inside both. The triangle above has the edge `ep`: q(x) = (x, −1/4 + x/8,
/// 7), x ∈ [−3, 3]. The light is [−1, 1]² at z = 10, facing down. The line
/// through X and q(x) meets the light at (2x, −1/2 + x/4, 10): inside for
/// x ∈ (−1/2, 1/2), where `ea` is tangent (the light point has y < 0: box
/// A's top and front faces on one side) and so is `eb` (|z − 4| = 6 > |2x|:
/// B's two faces at the edge on one side); X is the farthest. Beyond X the
/// lines leave both boxes (y > 0 moves off A, and B's section is not
/// reached) and land on the floor z = 0 at X + (2/3)(X − L) = (−4x/3,
/// 1/3 − x/6, 0): one segment from (2/3, 5/12, 0) to (−2/3, 1/4, 0), and the
/// floor is the one face the fan meets beyond X (the boxes' faces at X are
/// adjacent to its edges).
#[test]
fn crossing_edges_of_interpenetrating_boxes_cast_the_fan_through_their_crossing() {
    let v = DVec3::new;
    let tris = crossing_boxes();
    let s = Scene::build("crossing_fan", Path::new("crossing_fan"), &tris, light_down(), None).unwrap();
    let edge = |a: DVec3, b: DVec3| edge_index(&s, a, b);
    let (ep, ea, eb) = (
        edge(v(-3.0, -0.625, 7.0), v(3.0, 0.125, 7.0)),
        edge(v(-2.0, 0.0, 4.0), v(2.0, 0.0, 4.0)),
        edge(v(0.0, -2.0, 4.0), v(0.0, 2.0, 4.0)),
    );
    for mode in [Mode::Fast, Mode::Exact] {
        let pred = Predicates::new(mode);
        let en = enumerate_eeen(&s, &penumbra::accel::BruteForce::build(&tris), &pred);
        let i = en
            .events
            .iter()
            .position(|ev| {
                let mut e = ev.edges;
                e.sort_unstable();
                let mut want = [ep, ea, eb];
                want.sort_unstable();
                e == want
            })
            .unwrap_or_else(|| panic!("{mode:?}: the crossing fan is cast: {:?}", en.skipped));
        // Every triple decided exactly finds the same events, and so does
        // the selection through every structure.
        assert_eq!(enumerate_eeen_brute(&s, &pred, false).events, en.events, "{mode:?}");
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            assert_eq!(enumerate_eeen(&s, a.as_ref(), &pred).events, en.events, "{spec} {mode:?}");
        }
        let ev = &en.events[i];
        assert_eq!(ev.edges[0], ep, "the parameter edge first");
        let fan = ev.surface.fan.expect("a fan");
        assert_eq!(fan.apex, v(0.0, 0.0, 4.0));
        assert_eq!(ev.surface.intervals.len(), 1);
        let iv = ev.surface.intervals[0];
        // t = (x + 3) / 6 along ep from (−3, …) (its first endpoint in position order).
        assert!((iv.t[0] - 5.0 / 12.0).abs() < 1e-15 && (iv.t[1] - 7.0 / 12.0).abs() < 1e-15, "{iv:?}");
        assert_eq!(iv.far, 1, "X farthest");
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            let cfg = Config {
                classes: "eeen".parse().unwrap(),
                mode,
                threads: Some(1),
                record_faces: true,
                ..Config::default()
            };
            let r = run(&s, a.as_ref(), &cfg, None).unwrap();
            let st = &r.classes.iter().find(|(c, _)| *c == EventClass::Eeen).unwrap().1;
            let met: Vec<u32> = st.faces_met.iter().filter(|(e, _)| *e as usize == i).map(|&(_, f)| f).collect();
            assert_eq!(met, vec![0], "{spec}: the floor alone");
            let curves: Vec<_> = r.curves.iter().filter(|c| c.event as usize == i).collect();
            assert_eq!(curves.len(), 1, "{spec}: one segment on the floor: {curves:?}");
            let c = curves[0];
            assert_eq!(c.face, 0);
            let mut p = c.points;
            p.sort_by(|a, b| a.x.total_cmp(&b.x));
            let want = [v(-2.0 / 3.0, 0.25, 0.0), v(2.0 / 3.0, 5.0 / 12.0, 0.0)];
            for k in 0..2 {
                assert!((p[k] - want[k]).length() < 1e-9, "{spec}: {p:?}");
            }
        }
    }
}

/// The triangles of the crossing-fan scene above: the floor, boxes A and B,
/// and the triangle of the parameter edge.
fn crossing_boxes() -> Vec<[DVec3; 3]> {
    let v = DVec3::new;
    let mut tris = vec![[v(-20.0, -20.0, 0.0), v(20.0, -20.0, 0.0), v(0.0, 20.0, 0.0)]];
    tris.extend(prism(&[(-2.0, 3.0), (2.0, 3.0), (2.0, 4.0), (-2.0, 4.0)], [-1.0, 0.0]));
    tris.extend(prism(&[(0.0, 4.0), (1.0, 3.0), (2.0, 4.0), (1.0, 5.0)], [-2.0, 2.0]));
    tris.push([v(-3.0, -0.625, 7.0), v(3.0, 0.125, 7.0), v(0.0, -1.25, 7.0)]);
    tris
}

/// The square light [−1, 1]² at z = 10, facing down.
fn light_down() -> Light {
    let v = DVec3::new;
    Light::new(vec![v(-1.0, -1.0, 10.0), v(-1.0, 1.0, 10.0), v(1.0, 1.0, 10.0), v(1.0, -1.0, 10.0)]).unwrap()
}

/// The faces the EEEn event of the scene edges `e` (position pairs, any
/// order) meets, through every structure in both modes at `tol` (they must
/// agree), as triangles; and the run's `interval_below_tolerance`.
fn eeen_faces_of(s: &Scene, e: [[DVec3; 2]; 3], tol: f64) -> (Vec<[DVec3; 3]>, u64) {
    let tris = s.triangle_positions();
    let edge_of = |p: [DVec3; 2]| {
        let idx = |x: DVec3| s.vertices.iter().position(|&y| y == x).unwrap() as u32;
        let (a, b) = (idx(p[0]), idx(p[1]));
        s.adjacency.edges.iter().position(|ed| ed.v == [a.min(b), a.max(b)]).unwrap() as u32
    };
    let mut want = e.map(edge_of);
    want.sort_unstable();
    let en = enumerate_eeen(s, &penumbra::accel::BruteForce::build(&tris), &Predicates::new(Mode::Exact));
    let ei = en
        .events
        .iter()
        .position(|ev| {
            let mut e = ev.edges;
            e.sort_unstable();
            e == want
        })
        .expect("the event is cast") as u32;
    let mut out: Option<(Vec<[DVec3; 3]>, u64)> = None;
    for mode in [Mode::Fast, Mode::Exact] {
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            let cfg = Config {
                classes: ClassSpec::List(vec![EventClass::Eeen]),
                mode,
                threads: Some(1),
                eee_tolerance: tol,
                record_faces: true,
                ..Config::default()
            };
            let r = run(s, a.as_ref(), &cfg, None).unwrap();
            let st = &r.classes[0].1;
            let got: Vec<[DVec3; 3]> =
                st.faces_met.iter().filter(|(e, _)| *e == ei).map(|&(_, f)| tris[f as usize]).collect();
            let narrow = st.skipped.get(&penumbra::events::SkipReason::IntervalBelowTolerance).copied().unwrap_or(0);
            match &out {
                None => out = Some((got, narrow)),
                Some(w) => assert_eq!((&got, narrow), (&w.0, w.1), "{mode:?}, {spec}"),
            }
        }
    }
    out.unwrap()
}

/// EEEn fans meet the faces lying in their plane where the closed regions
/// overlap, and a face touching the surface only along an end line. The
/// crossing fan of the boxes lies in the plane z = 4 + 1.5x − 12y through X
/// and the parameter edge; beyond X its lines run X + s(X − L) with L =
/// (2x, −1/2 + x/4, 10), |x| ≤ 1/2: at z = 2.5 the region spans |x| ≤ 1/4,
/// at z = 1 |x| ≤ 1/2. F_in (in the plane, |x| ≤ 1/8) is inside it, F_out
/// (x ≥ 1) beside it. The end line x = 1/2 passes (−1/4, 3/32, 2.5) and
/// (−1/2, 3/16, 1); F_end, through both and (0, 11/16, 1) off the plane
/// (its plane holds no edge of the event), meets the fan along that line
/// alone; F_off, the same moved 1/16 along −x, lies on one side of the
/// fan's plane. F_held, through the same two points and (−1, 3/16, 1), lies
/// in a plane holding `ea` (through X along x), which every other line meets
/// at X only: it meets the surface along the end line too, and F_held_off,
/// the same moved 1/16 along −x in that plane, does not.
/// The parallel-edge fan of `a_parallel_edge_fan_lands_on_the_floor_where_derived`
/// lies in y = 0, its lines from Y = (0, 0, 6) beyond e_o spanning |x| ≤
/// 1.25 at z = 1: F_in2 inside, F_out2 beside.
#[test]
fn eeen_fans_meet_the_faces_in_their_plane_and_along_their_end_lines() {
    let v = DVec3::new;
    let f_in = [v(-0.125, 0.109375, 2.5), v(0.125, 0.140625, 2.5), v(0.0, 0.25, 1.0)];
    let f_out = [v(1.0, 0.25, 2.5), v(1.25, 0.28125, 2.5), v(1.5, 0.4375, 1.0)];
    let f_end = [v(-0.25, 0.09375, 2.5), v(-0.5, 0.1875, 1.0), v(0.0, 0.6875, 1.0)];
    let f_off = f_end.map(|p| p - v(0.0625, 0.0, 0.0));
    let f_held = [v(-0.25, 0.09375, 2.5), v(-0.5, 0.1875, 1.0), v(-1.0, 0.1875, 1.0)];
    let f_held_off = f_held.map(|p| p - v(0.0625, 0.0, 0.0));
    let mut tris = crossing_boxes();
    tris.extend([f_in, f_out, f_end, f_off, f_held, f_held_off]);
    let s = Scene::build("crossing plane", Path::new("crossing plane"), &tris, light_down(), None).unwrap();
    let edges = [
        [v(-3.0, -0.625, 7.0), v(3.0, 0.125, 7.0)],
        [v(-2.0, 0.0, 4.0), v(2.0, 0.0, 4.0)],
        [v(0.0, -2.0, 4.0), v(0.0, 2.0, 4.0)],
    ];
    let (faces, _) = eeen_faces_of(&s, edges, 1e-9);
    let has = |t: [DVec3; 3]| faces.iter().any(|f| same_tri(f, &t));
    assert!(has(tris[0]) && has(f_in) && has(f_end) && has(f_held), "{faces:?}");
    assert!(!has(f_out) && !has(f_off) && !has(f_held_off), "{faces:?}");
    assert_eq!(faces.len(), 4, "{faces:?}");

    let mut tris = vec![
        [v(-20.0, -20.0, 0.0), v(20.0, -20.0, 0.0), v(0.0, 20.0, 0.0)],
        [v(-3.0, 0.0, 4.0), v(3.0, 0.0, 4.0), v(0.0, 1.0, 4.0)],
        [v(-3.0, 0.0, 2.0), v(3.0, 0.0, 2.0), v(0.0, 1.0, 2.0)],
        [v(0.0, -1.0, 6.0), v(0.0, 1.0, 6.0), v(1.0, 0.0, 6.0)],
    ];
    let f_in2 = [v(-0.5, 0.0, 1.0), v(0.5, 0.0, 1.0), v(0.0, 0.0, 0.5)];
    let f_out2 = [v(3.0, 0.0, 1.0), v(4.0, 0.0, 1.0), v(3.5, 0.0, 0.5)];
    tris.extend([f_in2, f_out2]);
    let s = Scene::build("fan plane", Path::new("fan plane"), &tris, light_down(), None).unwrap();
    let edges = [
        [v(-3.0, 0.0, 4.0), v(3.0, 0.0, 4.0)],
        [v(-3.0, 0.0, 2.0), v(3.0, 0.0, 2.0)],
        [v(0.0, -1.0, 6.0), v(0.0, 1.0, 6.0)],
    ];
    let (faces, _) = eeen_faces_of(&s, edges, 1e-9);
    let has = |t: [DVec3; 3]| faces.iter().any(|f| same_tri(f, &t));
    assert!(has(tris[0]) && has(f_in2) && !has(f_out2), "{faces:?}");
    assert_eq!(faces.len(), 2, "{faces:?}");
}

/// The nearly parallel triple of the geometry tests as a scene: e1 along x
/// at (y, z) = (0.6, 1), e2 at (0.7, 2) turned by 1e-12 rad, the parameter
/// edge along y at (x, z) = (0, 0.5), the light z = 0 facing up. Its valid
/// set is about 2e-12 long around the point Y = (0, 0.55, 0.5) of the
/// parameter edge, and its lines, nearly those of the fan through Y, reach
/// the ceiling z = 4 around y = 0.9. Below every tolerance tried here but
/// the last, its curves are skipped; the faces it meets (the ceiling) are the
/// same at every tolerance.
#[test]
fn eeen_faces_of_a_valid_set_shorter_than_the_tolerance_are_counted() {
    let v = DVec3::new;
    let ang = 1e-12f64;
    let (a1, a2) = (v(-1.0, 0.6, 1.0), v(-1.0, 0.7, 2.0));
    let e0 = [v(0.0, 0.0, 0.5), v(0.0, 1.0, 0.5)];
    let e1 = [a1, a1 + 3.0 * DVec3::X];
    let e2 = [a2, a2 + 3.0 * v(ang.cos(), ang.sin(), 0.0)];
    let ceiling = [v(-20.0, -20.0, 4.0), v(0.0, 20.0, 4.0), v(20.0, -20.0, 4.0)];
    let tris = vec![
        ceiling,
        [e0[0], e0[1], v(-0.3, 0.5, 3.0)],
        [e1[0], e1[1], v(0.5, 1.6, 1.0)],
        [e2[0], e2[1], v(0.5, 1.7, 2.0)],
    ];
    let light = Light::new(vec![v(-3.0, -1.0, 0.0), v(3.0, -1.0, 0.0), v(3.0, 2.0, 0.0), v(-3.0, 2.0, 0.0)]).unwrap();
    let s = Scene::build("thin", Path::new("thin"), &tris, light, None).unwrap();
    let mut first: Option<Vec<[DVec3; 3]>> = None;
    for tol in [1e-6, 1e-9, 1e-12, 1e-16] {
        let (faces, narrow) = eeen_faces_of(&s, [e0, e1, e2], tol);
        assert_eq!(faces, vec![ceiling], "{tol}");
        if tol >= 1e-9 {
            assert!(narrow >= 1, "{tol}: the interval is below the tolerance");
        }
        match &first {
            None => first = Some(faces),
            Some(f) => assert_eq!(&faces, f, "{tol}"),
        }
    }
}

/// Whether two triangles have the same vertices, in any order.
fn same_tri(a: &[DVec3; 3], b: &[DVec3; 3]) -> bool {
    let key = |t: &[DVec3; 3]| {
        let mut k = t.map(|p| p.to_array());
        k.sort_by(|x, y| x.partial_cmp(y).unwrap());
        k
    };
    key(a) == key(b)
}

fn small_scenes() -> Vec<(String, Scene)> {
    named_scenes(&["tiny/evn_near.toml", "tiny/evn_far.toml", "tiny/box.toml", "cornell_box.toml", "general.toml"])
}

#[test]
fn selection_enumeration_equals_brute_force_triples() {
    let mut total = 0;
    for (name, s) in small_scenes() {
        let tris = s.triangle_positions();
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            let brute = enumerate_eeen_brute(&s, &pred, true);
            for spec in ["brute", "kdop:k=6", "kdop:k=26", "obb", "voxel:res=20", "octree", "bsp"] {
                let a = penumbra::structures::build(spec, &tris).unwrap();
                let sel = enumerate_eeen(&s, a.as_ref(), &pred);
                assert_eq!(sel.events, brute.events, "{name} {spec} {mode:?}");
            }
            // Every triple decided exactly: the selection loses no event.
            if s.adjacency.edges.len() <= 400 {
                let all = enumerate_eeen_brute(&s, &pred, false);
                assert_eq!(all.events, brute.events, "{name} {mode:?}: the selection's filters lose events");
            }
            total += brute.events.len();
        }
    }
    assert!(total >= 20, "the small scenes must have EEEn events: {total}");
}

/// The critical line of an event at parameter `t`, computed independently of
/// the library's quadric: the point on the parameter edge, the planes through
/// it and the other two edges, their hit points; returns the light point and
/// the three edge points ordered by distance from the light, or `None` when
/// the line misses a segment, the light polygon, or an edge is not in front.
fn critical_line(s: &Scene, ev: &EeenEvent, t: f64) -> Option<(DVec3, [DVec3; 3])> {
    let ends = |e: u32| {
        let ed = &s.adjacency.edges[e as usize];
        let [a, b] = [s.vertices[ed.v[0] as usize], s.vertices[ed.v[1] as usize]];
        if (a.x, a.y, a.z) <= (b.x, b.y, b.z) { [a, b] } else { [b, a] }
    };
    let [p0, p1] = ends(ev.edges[0]);
    let p = p0 + t * (p1 - p0);
    let n = |e: [DVec3; 2]| (e[1] - e[0]).cross(p - e[0]);
    let (e1, e2) = (ends(ev.edges[1]), ends(ev.edges[2]));
    let dir = n(e1).cross(n(e2));
    // Hit of the line p + s dir on segment e: where it crosses the plane of p and the other edge.
    let on = |e: [DVec3; 2], other: [DVec3; 2]| {
        let m = n(other);
        let d = e[1] - e[0];
        let u = -m.dot(e[0] - p) / m.dot(d);
        (u > 1e-9 && u < 1.0 - 1e-9).then(|| e[0] + u * d)
    };
    let (x1, x2) = (on(e1, e2)?, on(e2, e1)?);
    let light = s.light.vertices();
    let ln = (light[1] - light[0]).cross(light[2] - light[0]);
    let h = |x: DVec3| ln.dot(x - light[0]);
    let scale = (light[1] - light[0]).length();
    if [p, x1, x2].iter().any(|&x| h(x) <= 1e-9 * scale * ln.length()) {
        return None;
    }
    let sl = -h(p) / ln.dot(dir);
    let l = p + sl * dir;
    let sides: Vec<f64> =
        (0..light.len()).map(|i| (light[(i + 1) % light.len()] - light[i]).cross(l - light[i]).dot(ln)).collect();
    let tol = 1e-9 * scale * scale * ln.length();
    if !(sides.iter().all(|&x| x >= -tol) || sides.iter().all(|&x| x <= tol)) {
        return None;
    }
    let mut pts = [p, x1, x2];
    pts.sort_by(|a, b| (*a - l).length().total_cmp(&(*b - l).length()));
    Some((l, pts))
}

/// Every EEEn curve of `name` checked by ray casting at its middle critical
/// line (soundness), and every valid interval sampled at `samples` lines:
/// where ray casting sees a free line reaching a receiving face, a curve of
/// that event covers it (completeness).
fn check_curves_by_ray_casting(name: &str, samples: usize, min_curves: usize, min_sampled: usize) {
    let s = scene(name);
    let spec = "kdop:k=6";
    let r = run_classes(&s, spec, Mode::Fast, 2, ClassSpec::List(vec![EventClass::Eeen]));
    let pred = Predicates::new(Mode::Fast);
    let tris = s.triangle_positions();
    let en = enumerate_eeen(&s, penumbra::structures::build(spec, &tris).unwrap().as_ref(), &pred);
    let away = penumbra::propagate::faces_facing_away(&s, &pred);
    assert!(r.curves.len() >= min_curves, "{name}: {} EEEn curves", r.curves.len());
    let events: Vec<Option<CastEvent>> = en
        .events
        .iter()
        .map(|ev| {
            Some(CastEvent {
                intervals: ev.surface.intervals.iter().map(|iv| iv.t).collect(),
                skip: ev.edges.iter().flat_map(|&e| s.adjacency.edges[e as usize].faces.iter().copied()).collect(),
                line: Box::new(|t| critical_line(&s, ev, t)),
            })
        })
        .collect();
    let t = check_quadric_curves(&s, name, &r.curves, &events, samples, &away);
    // At most 5 % ambiguous or tied; measured: 4 of 950 on the interior.
    assert!(t.exact * 20 >= r.curves.len() * 19, "{name}: {t:?}");
    assert!(t.sampled >= min_sampled, "{name}: only {} samples reached a receiver", t.sampled);
    eprintln!(
        "{name}: {} curves ({} exact, {} ties, {} ambiguous), {} samples reached a receiver",
        r.curves.len(),
        t.exact,
        t.ties,
        t.ambiguous,
        t.sampled
    );
}

#[test]
fn curves_agree_with_ray_casting_general() {
    check_curves_by_ray_casting("general.toml", 32, 5, 20);
}

#[test]
fn curves_agree_with_ray_casting_interior() {
    check_curves_by_ray_casting("interior.toml", 2, 400, 200);
}
