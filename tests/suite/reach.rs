//! `Reach::Visible` (VE and EV wedges explored in shells outwards from their
//! feature) gives the curves and events of `Reach::Whole`, the whole-wedge
//! cast that every other test checks, on every committed scene and on random
//! lattices of boxes, through brute force and through the default structure:
//! the same curves, faces and order, endpoints equal to within 1e-9 of the
//! scene's size; and it does stop short of the whole wedge (fewer faces met).

use crate::common::*;
use glam::DVec3;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, Curve, Reach, RunResult, run};
use penumbra::scene::{ClassSpec, EventClass, Light, Receivers, Scene};
use proptest::prelude::*;

fn run_reach(s: &Scene, spec: &str, reach: Reach) -> RunResult {
    let tris = s.triangle_positions();
    let a = penumbra::structures::build(spec, &tris).unwrap();
    let cfg = Config {
        classes: ClassSpec::List(vec![EventClass::Ve, EventClass::Ev]),
        mode: Mode::Fast,
        receivers: Receivers::Facing,
        threads: Some(2),
        reach,
        ..Config::default()
    };
    run(s, a.as_ref(), &cfg, None).unwrap()
}

/// Per class: (events, curves, faces_intersected).
fn stats(r: &RunResult) -> Vec<(u64, u64, u64)> {
    r.classes.iter().map(|(_, s)| (s.events, s.curves, s.faces_intersected)).collect()
}

/// The same curves but for rounding: every field equal, the parameters and
/// points within 1e-9 of the scene's size.
fn assert_same_curves(name: &str, spec: &str, s: &Scene, got: &[Curve], want: &[Curve]) {
    assert_eq!(got.len(), want.len(), "{name}: {spec}: curves");
    let (lo, hi) = penumbra::scene::bounds(&s.vertices);
    let tol = 1e-9 * (hi - lo).length();
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        let key = |c: &Curve| (c.class, c.event, c.generators, c.face, c.light, c.arc.is_some());
        assert_eq!(key(g), key(w), "{name}: {spec}: curve {k}");
        let close = (0..2).all(|i| (g.u[i] - w.u[i]).abs() <= 1e-9 && g.points[i].distance(w.points[i]) <= tol);
        assert!(close, "{name}: {spec}: curve {k} ends {:?} {:?}, whole wedge {:?} {:?}", g.u, g.points, w.u, w.points);
    }
}

/// Checks `Visible` against `Whole` on `s`; returns (faces met counted by
/// `Whole`, by `Visible` through the default structure).
fn check(name: &str, s: &Scene) -> (u64, u64) {
    let whole = run_reach(s, "brute", Reach::Whole);
    let mut met = (0, 0);
    for spec in ["brute", penumbra::structures::DEFAULT] {
        let vis = run_reach(s, spec, Reach::Visible);
        assert_same_curves(name, spec, s, &vis.curves, &whole.curves);
        for (v, w) in stats(&vis).iter().zip(stats(&whole)) {
            assert_eq!((v.0, v.1), (w.0, w.1), "{name}: {spec}: events and curves");
            assert!(v.2 <= w.2, "{name}: {spec}: a reach counts no face the whole wedge does not meet");
        }
        assert_eq!(vis.reach, Reach::Visible);
        // (Brute force returns every face to the first query.)
        if spec != "brute" {
            met = (stats(&whole).iter().map(|c| c.2).sum(), stats(&vis).iter().map(|c| c.2).sum());
        }
    }
    met
}

#[test]
fn visible_reach_gives_the_whole_curves_on_every_scene() {
    let mut names = every_scene_name();
    names.push("dense_small.toml".into());
    for name in names {
        let (whole, vis) = check(&name, &scene(&name));
        // The reaches stop wedges early: on the interior, the room is wide
        // against its furniture (about a third of the faces met, measured);
        // the lattice of boxes is small (about three quarters).
        let bound = match name.as_str() {
            "interior.toml" => 0.5,
            "dense_small.toml" => 0.9,
            _ => 1.0,
        };
        assert!(vis as f64 <= bound * whole as f64, "{name}: faces met within the reaches {vis}, whole wedges {whole}");
    }
}

/// An axis-aligned box's 12 triangles, outward.
fn cuboid(lo: DVec3, hi: DVec3) -> Vec<[DVec3; 3]> {
    let c = |i: usize| DVec3::new([lo.x, hi.x][i & 1], [lo.y, hi.y][(i >> 1) & 1], [lo.z, hi.z][i >> 2]);
    // (Faces as corner quadruples, counter-clockwise seen from outside.)
    let quads = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    quads.iter().flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]]).collect()
}

/// Boxes on cells of a 6 × 6 lattice over a floor (quarter units, so faces
/// and vertices of different boxes line up), under a square light.
fn lattice() -> impl Strategy<Value = Vec<(i32, i32, i32, i32, i32)>> {
    prop::collection::vec((0i32..6, 0i32..6, 1i32..4, 1i32..4, 1i32..8), 2..9)
}

fn lattice_scene(boxes: &[(i32, i32, i32, i32, i32)], light_side: f64) -> Option<Scene> {
    let q = 0.25;
    let mut tris = vec![
        [DVec3::new(-1.0, 0.0, -1.0), DVec3::new(-1.0, 0.0, 7.0), DVec3::new(7.0, 0.0, 7.0)],
        [DVec3::new(-1.0, 0.0, -1.0), DVec3::new(7.0, 0.0, 7.0), DVec3::new(7.0, 0.0, -1.0)],
    ];
    let mut used = std::collections::BTreeSet::new();
    for &(x, z, w, d, h) in boxes {
        if !used.insert((x, z)) {
            continue;
        }
        let lo = DVec3::new(f64::from(x), 0.0, f64::from(z));
        tris.extend(cuboid(lo, lo + DVec3::new(f64::from(w) * q, f64::from(h) * q, f64::from(d) * q)));
    }
    let (c, r) = (3.0, light_side / 2.0);
    let light = Light::new(vec![
        DVec3::new(c - r, 5.0, c - r),
        DVec3::new(c + r, 5.0, c - r),
        DVec3::new(c + r, 5.0, c + r),
        DVec3::new(c - r, 5.0, c + r),
    ])
    .ok()?;
    Scene::from_triangles("lattice", &tris, vec![light]).ok()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(24), ..ProptestConfig::default() })]

    /// Random lattices of boxes, small and large lights: the visible reach
    /// gives the whole wedge's curves.
    #[test]
    fn visible_reach_gives_the_whole_curves_on_box_lattices(boxes in lattice(), side in prop_oneof![Just(0.5), Just(4.0), Just(9.0)]) {
        if let Some(s) = lattice_scene(&boxes, side) {
            check("lattice", &s);
        }
    }
}
