//! EEE: the closed-form hyperboloid scene, the degenerate rules of Appendix B,
//! selection-based enumeration against brute-force pairing, the shaft and
//! tetrahedron as sound bounds of the quadric geometry, `auto` against
//! computing everything and filtering afterwards, and the planar fans of
//! parallel scene edges (derived ranges, a derived floor segment, and every
//! fan curve of the interior checked by ray casting), and every regulus curve
//! of the general scene and the interior checked by ray casting, with the
//! valid intervals sampled for lines no curve covers.

use crate::common::*;
use glam::DVec3;
use penumbra::accel::util::triangle_may_touch_volume;
use penumbra::accel::{BruteForce, ConvexVolume};
use penumbra::events::{EventClass, edge_wings, eee_input, enumerate_eee, enumerate_eee_brute};
use penumbra::geom::eee::{box_planes, shaft_planes, tetrahedron_planes};
use penumbra::geom::{EeeInput, EeeReject, EeeSurface, Hit, Lin, Mode, Predicates, Quadric};
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, Light, Receivers, Scene};
use std::path::Path;

/// Family A of the rulings of x² + y² − z² = 1.
fn ruling_a(theta: f64, s: f64) -> DVec3 {
    DVec3::new(theta.cos() - s * theta.sin(), theta.sin() + s * theta.cos(), s)
}

/// The height where the B-ruling at angle φ meets the A-ruling at θ.
fn meet(phi: f64, theta: f64) -> f64 {
    ((phi - theta) / 2.0).tan()
}

/// Light edge on A(0.6), occluder edges on A(0.3) and A(0): the lines meeting
/// all three are the B-rulings, so the surface is the hyperboloid itself and
/// its trace on the receiver z = 2 is the circle x² + y² = 5.
fn hyperboloid_scene() -> (Scene, [DVec3; 2], [[DVec3; 2]; 2]) {
    let (pa, pb) = (0.9f64, 1.3f64);
    let l = [ruling_a(0.6, meet(pa, 0.6)), ruling_a(0.6, meet(pb, 0.6))];
    let e1 = [ruling_a(0.3, meet(pa - 0.2, 0.3)), ruling_a(0.3, meet(pb + 0.2, 0.3))];
    let e2 = [ruling_a(0.0, meet(pa - 0.2, 0.0)), ruling_a(0.0, meet(pb + 0.2, 0.0))];
    // The light: a triangle on the light edge whose front holds the B-rulings.
    let phi = 0.5 * (pa + pb);
    let b = DVec3::new(phi.sin(), -phi.cos(), 1.0);
    let a = (l[1] - l[0]).normalize();
    let mid = 0.5 * (l[0] + l[1]);
    let c = mid + 0.3 * a.cross(b).normalize();
    let n = (l[1] - l[0]).cross(c - l[0]);
    let light = if n.dot(b) > 0.0 { vec![l[0], l[1], c] } else { vec![l[1], l[0], c] };
    let light = Light::new(light).unwrap();
    let wing = |e: [DVec3; 2]| 0.25 * (e[0] + e[1]);
    let tris = vec![
        [e1[0], e1[1], wing(e1)],
        [e2[0], e2[1], wing(e2)],
        // The receiver, facing down to the light.
        [DVec3::new(-10.0, -10.0, 2.0), DVec3::new(0.0, 10.0, 2.0), DVec3::new(10.0, -10.0, 2.0)],
    ];
    let s = Scene::build("hyperboloid", Path::new("hyperboloid"), &tris, light, None).unwrap();
    (s, l, [e1, e2])
}

fn edge_index(s: &Scene, e: [DVec3; 2]) -> u32 {
    s.adjacency
        .edges
        .iter()
        .position(|ed| {
            let p = [s.vertices[ed.v[0] as usize], s.vertices[ed.v[1] as usize]];
            p == e || p == [e[1], e[0]]
        })
        .expect("edge in the scene") as u32
}

#[test]
fn hyperboloid_arc_lies_on_the_analytic_conic() {
    let (s, l, [e1, e2]) = hyperboloid_scene();
    let li = s.light.edges().iter().position(|x| *x == l || *x == [l[1], l[0]]).unwrap() as u32;
    let mut ids = [edge_index(&s, e1), edge_index(&s, e2)];
    ids.sort();
    let tris = s.triangle_positions();
    for mode in [Mode::Fast, Mode::Exact] {
        let pred = Predicates::new(mode);
        let en = enumerate_eee(&s, &BruteForce::build(&tris), &pred);
        let k = en.events.iter().position(|e| e.light_edge == li && e.edges == ids).expect("the EEE event") as u32;
        let ev = &en.events[k as usize];
        assert!(!ev.surface.degenerate);
        assert_eq!(ev.surface.intervals.len(), 1);
        // The light edge limits the family: the whole edge is valid.
        let iv = ev.surface.intervals[0];
        assert!(iv.t[0] == 0.0 && iv.t[1] == 1.0, "{iv:?}");
        for spec in penumbra::structures::ALL {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            let cfg = Config { classes: "eee".parse().unwrap(), mode, threads: Some(1), ..Config::default() };
            let r = run(&s, a.as_ref(), &cfg, None).unwrap();
            let curves: Vec<_> = r.curves.iter().filter(|c| c.class == EventClass::Eee && c.event == k).collect();
            assert_eq!(curves.len(), 1, "{spec}: one arc on the receiver");
            let c = curves[0];
            assert_eq!(c.face, 2);
            assert!(c.u[0] < 1e-9 && c.u[1] > 1.0 - 1e-9, "{spec}: {:?}", c.u);
            assert_curve_on_hyperboloid(c, 2.0, spec);
        }
    }
}

fn lp() -> Option<Lin> {
    Some(Lin::plane(DVec3::ZERO, DVec3::X, DVec3::new(0.5, 1.0, 0.0)))
}

/// Both modes must agree; returns the common answer.
fn decide(inp: &EeeInput) -> Result<EeeSurface, EeeReject> {
    let f = EeeSurface::new(inp, &Predicates::new(Mode::Fast));
    let e = EeeSurface::new(inp, &Predicates::new(Mode::Exact));
    assert_eq!(f, e, "fast and exact differ");
    f
}

#[test]
fn degenerate_edges_share_a_vertex() {
    let v = DVec3::new;
    let w = [v(0.0, 5.0, 3.0)];
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(0.0, 1.0, 1.0), v(1.0, 1.0, 2.0)], [v(1.0, 1.0, 2.0), v(0.0, 2.0, 3.0)]],
        wings: [&w, &w],
        light_plane: lp(),
    };
    assert_eq!(decide(&inp), Err(EeeReject::SharesVertex));
}

#[test]
fn degenerate_parallel_scene_edges_meeting_the_light_edge_at_a_vertex() {
    // Both edges run along (1, 0, 1); their plane −x − 2y + z = −1 meets the
    // light edge (the x axis) at x = 1, its endpoint: the fan's lines are
    // those of that light vertex's VE events.
    let v = DVec3::new;
    let w = [v(0.5, 5.0, 3.0)];
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(0.0, 1.0, 1.0), v(1.0, 1.0, 2.0)], [v(0.0, 2.0, 3.0), v(2.0, 2.0, 5.0)]],
        wings: [&w, &w],
        light_plane: lp(),
    };
    assert_eq!(decide(&inp), Err(EeeReject::FanAtLightVertex));
}

#[test]
fn degenerate_parallel_scene_edges_are_a_planar_fan() {
    // e1 along x at (y, z) = (0.6, 1), x ∈ [−1, 2]; e2 along x at (0.7, 2),
    // x ∈ [−3, 5]. Their plane y = 0.5 + 0.1 z meets the light edge (the y
    // axis) at Y = (0, 0.5, 0), t = 0.5. The line from Y to (x2, 0.7, 2) on e2
    // crosses e1 at x = x2 / 2, inside e1 for x2 ∈ [−2, 4]: u = (x2 + 3) / 8 ∈
    // [1/8, 7/8] on e2, the farther edge.
    let v = DVec3::new;
    let (w1, w2) = ([v(0.5, 1.6, 1.0)], [v(0.5, 1.7, 2.0)]);
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, v(0.0, 1.0, 0.0)],
        edges: [[v(-1.0, 0.6, 1.0), v(2.0, 0.6, 1.0)], [v(-3.0, 0.7, 2.0), v(5.0, 0.7, 2.0)]],
        wings: [&w1, &w2],
        light_plane: lp(),
    };
    let s = decide(&inp).expect("a planar fan is cast");
    assert!(s.degenerate);
    assert_eq!(s.fan, Some(0.5));
    assert_eq!(s.intervals.len(), 1);
    let iv = s.intervals[0];
    assert_eq!(iv.far, 1);
    assert!((iv.t[0] - 0.125).abs() < 1e-15 && (iv.t[1] - 0.875).abs() < 1e-15, "{iv:?}");
    // Every line passes through Y and the far edge's point; the arc on z = 4
    // is the segment y = 0.9, x = 2 x2.
    let q = Quadric::fan(&inp, 0.5, 1);
    let arc = q.arc_on(&q.local_plane(&penumbra::geom::FacePlane { n: DVec3::Z, delta: -4.0 }));
    for k in 0..=8 {
        let u = iv.t[0] + (iv.t[1] - iv.t[0]) * k as f64 / 8.0;
        let (l, d) = q.line_at(u, 2);
        assert!((l - v(0.0, 0.5, 0.0)).length() < 1e-15);
        let x2 = -3.0 + 8.0 * u;
        assert!((l + d - v(x2, 0.7, 2.0)).length() < 1e-12);
        assert!((arc.point(u) - v(2.0 * x2, 0.9, 4.0)).length() < 1e-12, "{}", arc.point(u));
    }
    // Moving e2 so that Y lies between the edges: no line has both in front.
    let between = EeeInput { edges: [inp.edges[0], [v(-3.0, 0.4, -1.0), v(5.0, 0.4, -1.0)]], ..inp };
    assert_eq!(decide(&between), Err(EeeReject::NoValidLines));
}

#[test]
fn nearly_parallel_scene_edges_are_generic() {
    // e1 along x at (y, z) = (0.6, 1), e2 at (0.7, 2) turned by 1e-12 rad about
    // z. Exactly parallel, the critical lines would lie in the plane of both,
    // through Y = (0, 0.5, 0) on the light edge (the degenerate fan); nearly
    // parallel, they form a genuine regulus whose lines reach both segments
    // only for light points within about 1e-12 of Y.
    let v = DVec3::new;
    let wings1 = [v(0.5, 1.6, 1.0)];
    let wings2 = [v(0.5, 1.7, 2.0)];
    let d = v(1.0, 0.0, 0.0);
    let ang = 1e-12f64;
    let d2 = v(ang.cos(), ang.sin(), 0.0);
    let (a1, a2) = (v(-1.0, 0.6, 1.0), v(-1.0, 0.7, 2.0));
    let inp = EeeInput {
        light_edge: [v(0.0, 0.0, 0.0), v(0.0, 1.0, 0.0)],
        edges: [[a1, a1 + 3.0 * d], [a2, a2 + 3.0 * d2]],
        wings: [&wings1, &wings2],
        light_plane: Some(Lin::plane(DVec3::ZERO, v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0))),
    };
    let s = decide(&inp).expect("a generic event");
    assert!(!s.degenerate);
    assert_eq!(s.intervals.len(), 1);
    let iv = s.intervals[0];
    assert!(iv.t[0] > 0.5 - 1e-9 && iv.t[1] < 0.5 + 1e-9 && iv.t[1] > iv.t[0], "{iv:?}");
    assert_eq!(iv.far, 1);
    // Exactly parallel, the same configuration is the planar fan through
    // Y = q(0.5), the whole of e2 seeing Y through e1 (x2 / 2 ∈ [−1, 2]).
    let inp_par = EeeInput { edges: [inp.edges[0], [a2, a2 + 3.0 * d]], ..inp };
    let fan = decide(&inp_par).expect("the fan");
    assert_eq!((fan.fan, fan.degenerate, fan.intervals.len()), (Some(0.5), true, 1));
    assert_eq!((fan.intervals[0].t, fan.intervals[0].far), ([0.0, 1.0], 1));
}

#[test]
fn degenerate_edge_parallel_to_the_light_edge_is_a_planar_fan() {
    // e1 ∥ light edge: every critical line lies in the plane y = z / 2 and
    // passes through X = (0.5, 1, 2) on e2 (derivation in the module docs of
    // the test: the lines q(t) → X cross e1 at ((t + 0.5) / 2, 0.5, 1)).
    let v = DVec3::new;
    let w1 = [v(0.5, 2.0, 1.0)];
    let w2 = [v(1.5, 1.0, 2.0)];
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(-1.0, 0.5, 1.0), v(2.0, 0.5, 1.0)], [v(0.5, 0.5, 2.0), v(0.5, 1.5, 2.0)]],
        wings: [&w1, &w2],
        light_plane: lp(),
    };
    let s = decide(&inp).expect("a planar fan is cast");
    assert!(s.degenerate);
    assert_eq!(s.intervals.len(), 1);
    assert_eq!(s.intervals[0].t, [0.0, 1.0]);
    assert_eq!(s.intervals[0].far, 1);
    // Every critical line passes through X.
    let q = Quadric::new(&inp);
    for k in 1..10 {
        let t = k as f64 / 10.0;
        assert!((q.edge_point(1, t) - v(0.5, 1.0, 2.0)).length() < 1e-12);
        assert!((q.edge_point(0, t) - v((t + 0.5) / 2.0, 0.5, 1.0)).length() < 1e-12);
    }
}

#[test]
fn degenerate_coplanar_crossing_edges_are_a_planar_fan() {
    // e1 and e2 in z = 1 cross at X = (0.5, 0.5, 1): the lines q(t) → X.
    let v = DVec3::new;
    let w1 = [v(0.0, 0.3, 1.0)];
    let w2 = [v(0.3, 1.3, 1.0)];
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(0.0, 0.0, 1.0), v(1.0, 1.0, 1.0)], [v(0.0, 1.0, 1.0), v(1.0, 0.0, 1.0)]],
        wings: [&w1, &w2],
        light_plane: lp(),
    };
    let s = decide(&inp).expect("a planar fan is cast");
    assert!(s.degenerate);
    assert_eq!(s.intervals.iter().map(|i| i.t).collect::<Vec<_>>(), vec![[0.0, 1.0]]);
    let q = Quadric::new(&inp);
    for k in 1..10 {
        let t = k as f64 / 10.0;
        for i in 0..2 {
            assert!((q.edge_point(i, t) - v(0.5, 0.5, 1.0)).length() < 1e-12);
        }
    }
}

#[test]
fn degenerate_edge_collinear_with_the_light_edge_is_no_family() {
    // "A line of e_i through the light edge" reads as e_i collinear with it:
    // every plane through a light point and e1 is undefined.
    let v = DVec3::new;
    let w = [v(0.0, 5.0, 3.0)];
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(2.0, 0.0, 0.0), v(3.0, 0.0, 0.0)], [v(0.5, 0.5, 2.0), v(0.5, 1.5, 2.0)]],
        wings: [&w, &w],
        light_plane: lp(),
    };
    assert_eq!(decide(&inp), Err(EeeReject::NoLineFamily));
}

#[test]
fn degenerate_edge_meeting_the_light_edge_line_is_a_planar_fan() {
    // e1 = (−1, 0.5, 1)–(2, 1, 2) lies in the plane y = z / 2 of the light
    // edge (its line meets the x axis at (−4, 0, 0)), not parallel to it:
    // plane(q(t), e1) is that plane for every t, so every line lies in it and
    // passes through X = (0.5, 1, 2), where e2 crosses it. The line from
    // (t, 0, 0) through X meets e1 at u = (t + 2.5) / (t + 5.5) ∈ (0, 1), at
    // s = (1 + u) / 2 < 1 of the way to X: e2 is farther for every t.
    let v = DVec3::new;
    let (w1, w2) = ([v(0.5, 2.0, 1.0)], [v(1.5, 1.0, 2.0)]);
    let e1 = [v(-1.0, 0.5, 1.0), v(2.0, 1.0, 2.0)];
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [e1, [v(0.5, 0.5, 2.0), v(0.5, 1.5, 2.0)]],
        wings: [&w1, &w2],
        light_plane: lp(),
    };
    let s = decide(&inp).expect("a planar fan is cast");
    assert!(s.degenerate && s.fan.is_none());
    assert_eq!(s.intervals.iter().map(|i| (i.t, i.far)).collect::<Vec<_>>(), vec![([0.0, 1.0], 1)]);
    let pred = Predicates::new(Mode::Exact);
    assert!(matches!(
        penumbra::geom::contact::PointFan::of(&inp, &pred),
        Some(penumbra::geom::contact::PointFan::InLightPlane { i: 0, .. })
    ));
    let q = Quadric::new(&inp);
    for k in 1..10 {
        let t = k as f64 / 10.0;
        let u = (t + 2.5) / (t + 5.5);
        assert!((q.edge_point(1, t) - v(0.5, 1.0, 2.0)).length() < 1e-12);
        assert!((q.edge_point(0, t) - (e1[0] + u * (e1[1] - e1[0]))).length() < 1e-12, "{t}");
    }
}

#[test]
fn degenerate_crossing_at_a_scene_vertex_is_not_cast() {
    // e1 ends where it meets the inside of e2 (a T-junction): the fan through
    // that point belongs to the vertex's own events.
    let v = DVec3::new;
    let (w1, w2) = ([v(0.0, 0.3, 1.0)], [v(0.3, 1.3, 1.0)]);
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(0.0, 0.0, 1.0), v(0.5, 0.5, 1.0)], [v(0.0, 1.0, 1.0), v(1.0, 0.0, 1.0)]],
        wings: [&w1, &w2],
        light_plane: lp(),
    };
    assert_eq!(decide(&inp), Err(EeeReject::NoValidLines));
}

#[test]
fn degenerate_crossing_rule_comes_before_the_light_edge_plane_rule() {
    // e1 of the test above (in the plane y = z / 2 of the light edge) and e2
    // along y at (x, z) = (0.5, 1.5), crossing e1 at its middle X = (0.5,
    // 0.75, 1.5): both rules apply; the crossing rule is the one taken (the
    // lines q(t) → X, every edge hit at X).
    let v = DVec3::new;
    let (w1, w2) = ([v(0.5, 2.0, 1.0)], [v(1.5, 0.75, 1.5)]);
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(-1.0, 0.5, 1.0), v(2.0, 1.0, 2.0)], [v(0.5, 0.25, 1.5), v(0.5, 1.25, 1.5)]],
        wings: [&w1, &w2],
        light_plane: lp(),
    };
    let s = decide(&inp).expect("a planar fan is cast");
    assert!(s.degenerate && s.fan.is_none());
    assert_eq!(s.intervals.iter().map(|i| i.t).collect::<Vec<_>>(), vec![[0.0, 1.0]]);
    let pred = Predicates::new(Mode::Exact);
    assert!(matches!(
        penumbra::geom::contact::PointFan::of(&inp, &pred),
        Some(penumbra::geom::contact::PointFan::Crossing { .. })
    ));
    let q = Quadric::new(&inp);
    for k in 1..10 {
        let t = k as f64 / 10.0;
        for i in 0..2 {
            assert!((q.edge_point(i, t) - v(0.5, 0.75, 1.5)).length() < 1e-12, "{t} {i}");
        }
    }
}

#[test]
fn a_generic_triple_whose_valid_set_is_one_line_is_not_cast() {
    // Light edge q = (t, 0, 0); e1 along y at (x, z) = (0.5, 1), e2 along
    // (1, 1, 0) at z = 2 (points (s, 1 + s, 2)): skew to each other and to the
    // light edge. The line from q through (0.5, y1, 1) reaches z = 2 at
    // (1 − t, 2 y1, 2), on e2 when y1 = 1 − t/2 and s = 1 − t. With e1 over
    // y ∈ [0, 0.75] (t ≥ 1/2) and e2 over s ∈ [0.5, 3] (t ≤ 1/2) only the
    // line at t = 1/2 passes both: a valid set of length zero, not cast.
    // With e1 over y ∈ [0, 0.875] the valid set is t ∈ [1/4, 1/2].
    let v = DVec3::new;
    let (w1, w2) = ([v(0.0, 0.3, 1.0)], [v(0.0, 5.0, 2.0)]);
    let e2 = [v(0.5, 1.5, 2.0), v(3.0, 4.0, 2.0)];
    let inp = |y1: f64| EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(0.5, 0.0, 1.0), v(0.5, y1, 1.0)], e2],
        wings: [&w1, &w2],
        light_plane: lp(),
    };
    assert_eq!(decide(&inp(0.75)), Err(EeeReject::NoValidLines));
    let s = decide(&inp(0.875)).expect("a valid set of positive length");
    assert!(!s.degenerate && s.fan.is_none());
    assert_eq!(s.intervals.len(), 1);
    let t = s.intervals[0].t;
    assert!((t[0] - 0.25).abs() < 1e-15 && (t[1] - 0.5).abs() < 1e-15, "{t:?}");
}

#[test]
fn degenerate_all_three_coplanar_is_no_family() {
    let v = DVec3::new;
    let w = [v(0.0, 0.0, 1.0)];
    let inp = EeeInput {
        light_edge: [DVec3::ZERO, DVec3::X],
        edges: [[v(0.0, 1.0, 0.0), v(1.0, 2.0, 0.0)], [v(0.0, 3.0, 0.0), v(2.0, 3.5, 0.0)]],
        wings: [&w, &w],
        light_plane: None,
    };
    assert_eq!(decide(&inp), Err(EeeReject::NoLineFamily));
}

fn small_scenes() -> Vec<(String, Scene)> {
    let mut v = named_scenes(&[
        "tiny/box.toml",
        "tiny/panel.toml",
        "tiny/touch.toml",
        "cornell_box.toml",
        "general.toml",
        "tetra.toml",
    ]);
    v.push(("hyperboloid".into(), hyperboloid_scene().0));
    v
}

#[test]
fn selection_enumeration_equals_brute_force_pairing() {
    for (name, s) in small_scenes() {
        let tris = s.triangle_positions();
        for mode in [Mode::Fast, Mode::Exact] {
            let pred = Predicates::new(mode);
            let brute = enumerate_eee_brute(&s, &pred, true);
            if mode == Mode::Fast {
                // Every pair of every edge, decided exactly (slow in exact mode).
                let all_pairs = enumerate_eee_brute(&s, &pred, false);
                assert_eq!(brute.events, all_pairs.events, "{name}: the skipped edges would have cast events");
            }
            for spec in ["brute", "kdop:k=6", "obb:refine=1", "voxel:res=20", "octree", "bsp"] {
                let a = penumbra::structures::build(spec, &tris).unwrap();
                let sel = enumerate_eee(&s, a.as_ref(), &pred);
                assert_eq!(sel.events, brute.events, "{name} {spec} {mode:?}");
                assert_eq!(sel.degenerate, brute.degenerate);
            }
        }
    }
    // The general scene has events of every kind the tests rely on.
    let g = enumerate_eee_brute(&scene("general.toml"), &Predicates::new(Mode::Fast), true);
    assert!(g.events.len() > 100, "{}", g.events.len());
}

#[test]
fn quadric_hits_lie_in_the_shaft_and_tetrahedron() {
    // The propagation's candidate volumes bound what the floating-point
    // quadric geometry finds: receivers beyond the farther edge in the shaft,
    // occluders in the tetrahedron of the light edge and the farther edge.
    for (name, s) in small_scenes() {
        let pred = Predicates::new(Mode::Fast);
        let en = enumerate_eee_brute(&s, &pred, true);
        let (lo, hi) = s.bounds();
        let bounds = box_planes(&[lo, hi], 1e-9 * lo.abs().max(hi.abs()).max_element());
        let (mut beyond, mut near) = (0, 0);
        for ev in &en.events {
            let wings = [edge_wings(&s, ev.edges[0]), edge_wings(&s, ev.edges[1])];
            let inp = eee_input(&s, ev.light_edge, ev.edges, &wings);
            // A fan (parallel edges) is parameterised on its farther edge.
            let quad = match ev.surface.fan {
                None => Quadric::new(&inp),
                Some(t) => Quadric::fan(&inp, t, ev.surface.intervals[0].far),
            };
            let mut shaft = bounds.clone();
            shaft_planes(inp.light_edge, inp.edges[0], &pred, &mut shaft);
            shaft_planes(inp.light_edge, inp.edges[1], &pred, &mut shaft);
            let shaft = ConvexVolume { planes: shaft };
            for iv in &ev.surface.intervals {
                if iv.t[1] - iv.t[0] < 1e-9 {
                    continue;
                }
                let [q0, q1] = inp.light_edge;
                let [a, b] = inp.edges[iv.far];
                let tet = ConvexVolume { planes: tetrahedron_planes([q0, q1, a, b], &pred) };
                for f in 0..s.triangles.len() as u32 {
                    let tri = s.triangle(f);
                    let (local, pl) = quad.local(&tri);
                    for k in 1..40 {
                        let t = iv.t[0] + (iv.t[1] - iv.t[0]) * k as f64 / 40.0;
                        let qfar = if ev.surface.fan.is_some() { 2 } else { iv.far };
                        match quad.hit(t, qfar, &local, &pl) {
                            Hit::Beyond(_) => {
                                beyond += 1;
                                assert!(
                                    triangle_may_touch_volume(&tri, &shaft, 0.0),
                                    "{name}: face {f} beyond, outside the shaft"
                                );
                            }
                            Hit::Near => {
                                near += 1;
                                assert!(
                                    triangle_may_touch_volume(&tri, &tet, 0.0),
                                    "{name}: face {f} near, outside the tetrahedron"
                                );
                            }
                            Hit::Miss => {}
                        }
                    }
                }
            }
        }
        if name == "general.toml" {
            assert!(beyond > 1000 && near > 100, "{beyond} {near}");
        }
    }
}

#[test]
fn auto_equals_everything_filtered_afterwards() {
    // `facing` skips curves on faces that face away from every light point;
    // computing all receivers and dropping those afterwards gives the same.
    for (name, s) in small_scenes() {
        let bf = BruteForce::build(&s.triangle_positions());
        let pred = Predicates::new(Mode::Fast);
        let away = penumbra::propagate::faces_facing_away(&s, &pred);
        let base = Config { classes: ClassSpec::Auto, threads: Some(1), ..Config::default() };
        let facing = run(&s, &bf, &Config { receivers: Receivers::Facing, ..base.clone() }, None).unwrap();
        let all = run(&s, &bf, &Config { receivers: Receivers::All, ..base }, None).unwrap();
        let filtered: Vec<_> = all.curves.iter().filter(|c| !away[c.face as usize]).cloned().collect();
        assert_eq!(facing.curves, filtered, "{name}");
        for c in &all.curves {
            assert!(c.points.iter().all(|p| p.is_finite()) && c.u.iter().all(|u| u.is_finite()), "{name}: {c:?}");
        }
        if s.light.vertices().len() >= 2 {
            assert!(
                facing.classes.iter().any(|(c, _)| *c == EventClass::Eee),
                "{name}: auto computes EEE for an area light"
            );
        }
    }
}

#[test]
fn a_parallel_edge_fan_lands_on_the_floor_where_derived() {
    // The configuration of hard_cases::eee_with_parallel_scene_edges: the fan of
    // e1 = (0,4,∓10) and the parallel edge A = (0.25,2,∓1) through
    // Y = (−0.5, 8, 0) on the segment light reaches the floor along x = 0.5,
    // z ∈ [−4/3, 4/3] (s = 8/6 from Y along the line to A's points).
    let v = DVec3::new;
    let up = |t: [DVec3; 3]| {
        if (t[1] - t[0]).cross(t[2] - t[0]).y > 0.0 { t } else { [t[0], t[2], t[1]] }
    };
    let tris = vec![
        up([v(-6000.0, 0.0, -6000.0), v(6000.0, 0.0, -6000.0), v(0.0, 0.0, 6000.0)]),
        up([v(0.0, 4.0, -10.0), v(0.0, 4.0, 10.0), v(-20.0, 4.0, 0.0)]),
        up([v(0.25, 2.0, -1.0), v(0.25, 2.0, 1.0), v(-0.25, 2.0, 0.0)]),
    ];
    let light = Light::new(vec![v(-1.0, 8.0, 0.0), v(1.0, 8.0, 0.0)]).unwrap();
    let s = Scene::build("fan", Path::new("fan"), &tris, light, None).unwrap();
    for mode in [Mode::Fast, Mode::Exact] {
        let pred = Predicates::new(mode);
        let en = enumerate_eee(&s, &BruteForce::build(&tris), &pred);
        let fans: Vec<usize> = (0..en.events.len()).filter(|&i| en.events[i].surface.fan.is_some()).collect();
        assert_eq!(fans.len(), 1, "{mode:?}");
        assert_eq!(en.degenerate, 1);
        let r = run_classes(&s, "kdop:k=6", mode, 1, "eee".parse().unwrap());
        let curves: Vec<_> = r.curves.iter().filter(|c| c.event as usize == fans[0]).collect();
        assert_eq!(curves.len(), 1, "{:?}", r.curves);
        let c = curves[0];
        assert_eq!(c.face, 0);
        let mut z = [c.points[0].z, c.points[1].z];
        z.sort_by(f64::total_cmp);
        for p in c.points {
            assert!((p.x - 0.5).abs() < 1e-12 && p.y.abs() < 1e-12, "{p}");
        }
        assert!((z[0] + 4.0 / 3.0).abs() < 1e-9 && (z[1] - 4.0 / 3.0).abs() < 1e-9, "{z:?}");
    }
}

/// Every EEE fan curve of `name` (parallel scene edges) checked by ray
/// casting at its middle line, computed independently in floating point:
/// from the apex Y (the light edge's crossing with the edges' plane) through
/// the farther edge's point, the line crosses the nearer edge, is free up to
/// the farther edge, and first hits the curve's face beyond it.
fn check_fans_by_ray_casting(name: &str, min_curves: usize) {
    let s = scene(name);
    let r = run_classes(&s, "kdop:k=6", Mode::Fast, 2, ClassSpec::List(vec![EventClass::Eee]));
    let tris = s.triangle_positions();
    let acc = penumbra::structures::build("kdop:k=6", &tris).unwrap();
    let en = enumerate_eee(&s, acc.as_ref(), &Predicates::new(Mode::Fast));
    let ends = |e: u32| {
        let ed = &s.adjacency.edges[e as usize];
        let [a, b] = [s.vertices[ed.v[0] as usize], s.vertices[ed.v[1] as usize]];
        if (a.x, a.y, a.z) <= (b.x, b.y, b.z) { [a, b] } else { [b, a] }
    };
    let (lo, hi) = s.bounds();
    let size = (hi - lo).length();
    let (mut checked, mut exact, mut ambiguous) = (0, 0, 0);
    for c in &r.curves {
        let ev = &en.events[c.event as usize];
        if ev.surface.fan.is_none() {
            continue;
        }
        checked += 1;
        let [e1, e2] = [ends(ev.edges[0]), ends(ev.edges[1])];
        let far = ev.surface.intervals[0].far;
        let ([an, bn], [af, bf]) = if far == 1 { (e1, e2) } else { (e2, e1) };
        let [q0, q1] = s.light.edges()[ev.light_edge as usize];
        let n = (e1[1] - e1[0]).cross(e2[0] - e1[0]);
        let y = q0 + (q1 - q0) * (n.dot(e1[0] - q0) / n.dot(q1 - q0));
        let u = 0.5 * (c.u[0] + c.u[1]);
        let p = af + (bf - af) * u;
        // Where the line Y → p passes the nearer edge's line (closest points).
        let (d, dn) = (p - y, bn - an);
        let w = y - an;
        let (aa, bb, cc, dd, ee) = (d.dot(d), d.dot(dn), dn.dot(dn), d.dot(w), dn.dot(w));
        let den = aa * cc - bb * bb;
        let (sl, sn) = ((bb * ee - cc * dd) / den, (aa * ee - bb * dd) / den);
        let (xl, xn) = (y + d * sl, an + dn * sn);
        assert!((xl - xn).length() < 1e-7 * size, "{name}: {c:?}: the line misses the nearer edge's line");
        assert!(sn > -1e-9 && sn < 1.0 + 1e-9 && sl > 0.0 && sl < 1.0, "{name}: {c:?}: {sn} on the nearer edge, {sl}");
        let skip: Vec<u32> =
            ev.edges.iter().flat_map(|&e| s.adjacency.edges[e as usize].faces.iter().copied()).collect();
        match cast(&s, y, &[xn, xn, p], &skip) {
            Cast::Free(Some((ft, ff))) => {
                if ff == c.face {
                    exact += 1;
                } else {
                    let dir = (p - y).normalize();
                    let t_face = ray_hit(y, dir, s.triangle(c.face)).expect("the line hits the curve's face");
                    assert!((t_face - ft).abs() < 1e-7 * ft, "{name}: {c:?} is behind face {ff}");
                }
            }
            Cast::Ambiguous => ambiguous += 1,
            _ => panic!("{name}: the middle line of fan curve {c:?} is blocked or hits nothing"),
        }
    }
    assert!(checked >= min_curves, "{name}: only {checked} fan curves");
    // At most 5 % ambiguous (a ray grazing an edge or passing within the
    // tolerance of a face's boundary); measured: 2 of 896 on the interior.
    assert!(exact * 20 >= checked * 19, "{name}: {exact} of {checked} exact, {ambiguous} ambiguous");
    eprintln!("{name}: {checked} fan curves, {exact} exact, {ambiguous} ambiguous");
}

#[test]
fn fan_curves_agree_with_ray_casting() {
    check_fans_by_ray_casting("interior.toml", 300);
}

/// The critical line of an EEE regulus event at light-edge parameter `t`,
/// computed independently of the library's quadric: the light point `q(t)`,
/// the planes through it and each scene edge, and the line's points on both
/// edges (nearer first); `None` when the line misses an edge's open segment or
/// runs back towards the light.
fn eee_critical_line(s: &Scene, ev: &penumbra::events::EeeEvent, t: f64) -> Option<(DVec3, [DVec3; 2])> {
    let ends = |e: u32| {
        let ed = &s.adjacency.edges[e as usize];
        let [a, b] = [s.vertices[ed.v[0] as usize], s.vertices[ed.v[1] as usize]];
        if (a.x, a.y, a.z) <= (b.x, b.y, b.z) { [a, b] } else { [b, a] }
    };
    let [q0, q1] = s.light.edges()[ev.light_edge as usize];
    let q = q0 + t * (q1 - q0);
    let n = |e: [DVec3; 2]| (e[1] - e[0]).cross(q - e[0]);
    let (e1, e2) = (ends(ev.edges[0]), ends(ev.edges[1]));
    // Where edge `e` crosses the plane of q and the other edge.
    let on = |e: [DVec3; 2], other: [DVec3; 2]| {
        let m = n(other);
        let d = e[1] - e[0];
        let u = -m.dot(e[0] - q) / m.dot(d);
        (u > 1e-9 && u < 1.0 - 1e-9).then(|| e[0] + u * d)
    };
    let (x1, x2) = (on(e1, e2)?, on(e2, e1)?);
    let (d1, d2) = (x1 - q, x2 - q);
    // Both on the same side of q: the line leaves the light through both edges.
    if d1.dot(d2) <= 0.0 {
        return None;
    }
    Some(if d1.length() <= d2.length() { (q, [x1, x2]) } else { (q, [x2, x1]) })
}

/// Every EEE regulus curve of `name` checked by ray casting at its middle
/// critical line (soundness: the line is free from the light edge to the
/// farther edge and first hits the curve's face beyond), and every valid
/// interval sampled at `samples` lines (completeness: where ray casting sees
/// a free line reaching a receiving face, a curve of that event covers it).
/// Fans are checked by `check_fans_by_ray_casting`.
fn check_reguli_by_ray_casting(name: &str, samples: usize, min_curves: usize, min_sampled: usize) {
    let s = scene(name);
    let spec = "kdop:k=6,refine=wedge";
    let r = run_classes(&s, spec, Mode::Fast, 2, ClassSpec::List(vec![EventClass::Eee]));
    let pred = Predicates::new(Mode::Fast);
    let tris = s.triangle_positions();
    let en = enumerate_eee(&s, penumbra::structures::build(spec, &tris).unwrap().as_ref(), &pred);
    let away = penumbra::propagate::faces_facing_away(&s, &pred);
    let events: Vec<Option<CastEvent>> = en
        .events
        .iter()
        .map(|ev| {
            ev.surface.fan.is_none().then(|| CastEvent {
                intervals: ev.surface.intervals.iter().map(|iv| iv.t).collect(),
                skip: ev.edges.iter().flat_map(|&e| s.adjacency.edges[e as usize].faces.iter().copied()).collect(),
                line: Box::new(|t| eee_critical_line(&s, ev, t).map(|(q, [xn, xf])| (q, [xn, xn, xf]))),
            })
        })
        .collect();
    let t = check_quadric_curves(&s, name, &r.curves, &events, samples, &away);
    assert!(t.checked >= min_curves, "{name}: only {} regulus curves", t.checked);
    // At most 5 % ambiguous or tied; measured: 100 of 4583 on the interior
    // (2.2 %), none on the general scene.
    assert!(t.exact * 20 >= t.checked * 19, "{name}: {t:?}");
    assert!(t.sampled >= min_sampled, "{name}: only {} samples reached a receiver", t.sampled);
    eprintln!(
        "{name}: {} regulus curves ({} exact, {} ties, {} ambiguous), {} samples reached a receiver",
        t.checked, t.exact, t.ties, t.ambiguous, t.sampled
    );
}

#[test]
fn regulus_curves_agree_with_ray_casting_general() {
    check_reguli_by_ray_casting("general.toml", 16, 5, 20);
}

#[test]
fn regulus_curves_agree_with_ray_casting_interior() {
    check_reguli_by_ray_casting("interior.toml", 1, 1000, 500);
}

/// Faces on an edge of an EEE event, or whose plane holds one, meet the
/// surface beyond the far edge only along a critical line lying in their
/// plane: the line through the light point where the plane crosses the light
/// edge (the plane's value there is affine in t). An independent floating
/// point reference — that parameter, the line as the meet of the planes
/// through the light point and each scene edge, the part of it beyond the
/// farther hit clipped to the triangle in its plane — finds the same (event,
/// face) pairs as the library counts on the regulus events of three scenes
/// (measured: 2 on the Cornell box, 12 on the general scene, 575 on the
/// interior).
#[test]
fn eee_faces_on_an_event_edge_meet_it_along_the_line_in_their_plane() {
    for (name, want_min) in [("cornell_box.toml", 1), ("general.toml", 5), ("interior.toml", 100)] {
        let s = scene(name);
        let tris = s.triangle_positions();
        let pred = Predicates::new(Mode::Exact);
        let en = enumerate_eee(&s, &BruteForce::build(&tris), &pred);
        let cfg = Config {
            classes: ClassSpec::List(vec![EventClass::Eee]),
            record_faces: true,
            threads: Some(2),
            ..Config::default()
        };
        let r = run(&s, &BruteForce::build(&tris), &cfg, None).unwrap();
        let met: std::collections::BTreeSet<(u32, u32)> = r.classes[0].1.faces_met.iter().copied().collect();
        let (mut library, mut reference) = (Vec::new(), Vec::new());
        for (ei, ev) in en.events.iter().enumerate() {
            // (Fans are decided by their plane region, tested elsewhere.)
            if ev.surface.fan.is_some() {
                continue;
            }
            let ei = ei as u32;
            let wings = [edge_wings(&s, ev.edges[0]), edge_wings(&s, ev.edges[1])];
            let inp = eee_input(&s, ev.light_edge, ev.edges, &wings);
            let [q0, q1] = inp.light_edge;
            for f in 0..tris.len() as u32 {
                let tri = tris[f as usize];
                let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
                let on = |i: usize| {
                    s.adjacency.edges[ev.edges[i] as usize].faces.contains(&f)
                        || inp.edges[i].iter().all(|&x| pred.orient3d(tri[0], tri[1], tri[2], x).is_zero())
                };
                if n.length() == 0.0 || !(on(0) || on(1)) {
                    continue;
                }
                if met.contains(&(ei, f)) {
                    library.push((ei, f));
                }
                let nn = n.normalize();
                let (g0, g1) = (nn.dot(q0 - tri[0]), nn.dot(q1 - tri[0]));
                let scale = 1e-9 * (1.0 + tri[0].abs().max_element());
                if (g0 * g1 > 0.0 && g0.abs() > scale && g1.abs() > scale) || (g0.abs() < scale && g1.abs() < scale) {
                    continue;
                }
                let t0 = g0 / (g0 - g1);
                let q = q0 + t0 * (q1 - q0);
                let normal = |e: [DVec3; 2]| (e[1] - e[0]).cross(q - e[0]);
                let dir = normal(inp.edges[0]).cross(normal(inp.edges[1]));
                // The line's parameter at its hit on edge e: where it crosses
                // the plane of q and the other edge.
                let hit = |e: [DVec3; 2], o: [DVec3; 2]| {
                    let (m, d) = (normal(o), e[1] - e[0]);
                    let x = e[0] - m.dot(e[0] - q) / m.dot(d) * d;
                    (x - q).dot(dir) / dir.length_squared()
                };
                let (s1, s2) = (hit(inp.edges[0], inp.edges[1]), hit(inp.edges[1], inp.edges[0]));
                let away = s1 > 0.0;
                let far = if away { s1.max(s2) } else { s1.min(s2) };
                let meets = ev.surface.intervals.iter().any(|iv| {
                    if t0 < iv.t[0] - 1e-9 || t0 > iv.t[1] + 1e-9 {
                        return false;
                    }
                    // q + s dir beyond the far hit, clipped to the closed triangle.
                    let (mut lo, mut hi) = if away { (far, 1e6) } else { (-1e6, far) };
                    for k in 0..3 {
                        let (a, b, c) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                        let side = |x: DVec3| (b - a).cross(x - a).dot(nn);
                        let sc = side(c);
                        let (v0, v1) = (side(q) * sc.signum(), side(q + dir) * sc.signum());
                        let (dv, tol) = (v1 - v0, 1e-9 * sc.abs());
                        if dv.abs() < 1e-300 {
                            if v0 < -tol {
                                return false;
                            }
                        } else if dv > 0.0 {
                            lo = lo.max((-tol - v0) / dv);
                        } else {
                            hi = hi.min((-tol - v0) / dv);
                        }
                    }
                    let m = 1e-9 * far.abs().max(1e-3);
                    lo <= hi && if away { hi > far + m } else { lo < far - m }
                });
                if meets {
                    reference.push((ei, f));
                }
            }
        }
        assert_eq!(library, reference, "{name}");
        assert!(library.len() >= want_min, "{name}: {} pairs", library.len());
    }
}
