//! Every structure and parameter set is conservative: for random triangle soups
//! and random wedge and volume queries, the returned set contains every face the
//! exact test needs (brute force is the oracle), without duplicates; and every
//! build passes its `validate()`.

use glam::DVec3;
use penumbra::accel::util::{Aabb, clip_polygon};
use penumbra::accel::{Accelerator, BruteForce, ConvexVolume, QueryStats, Refined, Scratch, WedgeQuery};
use penumbra::bsp::BspTree;
use penumbra::geom::visibility::{Piece, all_occluded, occluders_may_cover, solve};
use penumbra::geom::{Lin, Mode, PlanarWedge, Plane, Predicates, Pt, WedgeKind};
use penumbra::kdop::{KdopBvh, KdopParams, PlaneTest};
use penumbra::obb::{ObbParams, ObbTree};
use penumbra::octree::{NodeTest, Octree, OctreeParams};
use penumbra::voxel::{VoxelGrid, VoxelParams};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// Every structure, built and validated.
fn all_structures(tris: &[[DVec3; 3]]) -> Vec<Box<dyn Accelerator>> {
    let mut v: Vec<Box<dyn Accelerator>> = vec![Box::new(BruteForce::build(tris))];
    for res in [1, 3, 7] {
        let g = VoxelGrid::build(tris, VoxelParams { resolution: res });
        g.validate(tris).unwrap();
        v.push(Box::new(g));
    }
    for (max_faces, min_size, test) in
        [(1, 1.0 / 64.0, NodeTest::Conservative), (3, 1.0 / 8.0, NodeTest::Tight), (2, 1.0 / 32.0, NodeTest::Tight)]
    {
        let o = Octree::build(tris, OctreeParams { max_faces, min_size, test });
        o.validate(tris).unwrap();
        v.push(Box::new(o));
    }
    for k in [6, 14, 18, 26] {
        for (leaf, test) in [(1, PlaneTest::Exact), (3, PlaneTest::Exact), (1, PlaneTest::Wrap)] {
            let b = KdopBvh::build(tris, KdopParams { k, leaf_size: leaf, test });
            b.validate(tris).unwrap();
            v.push(Box::new(b));
        }
    }
    for leaf in [1, 4] {
        let o = ObbTree::build(tris, ObbParams { leaf_size: leaf });
        o.validate(tris).unwrap();
        v.push(Box::new(o));
    }
    let bsp = BspTree::build(tris);
    bsp.validate(tris).unwrap();
    v.push(Box::new(bsp));
    v.push(Box::new(Refined::new(BruteForce::build(tris), tris)));
    v.push(Box::new(Refined::new(KdopBvh::build(tris, KdopParams::default()), tris)));
    v.push(Box::new(Refined::new(VoxelGrid::build(tris, VoxelParams { resolution: 5 }), tris)));
    v.push(Box::new(Refined::wedges_only(KdopBvh::build(tris, KdopParams::default()), tris)));
    v
}

fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![3 => (-4i32..=4).prop_map(f64::from), 1 => -4.0f64..4.0]
}
fn point() -> impl Strategy<Value = DVec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}
fn soup() -> impl Strategy<Value = Vec<[DVec3; 3]>> {
    prop::collection::vec((point(), point(), point()), 4..40).prop_map(|v| {
        v.into_iter()
            .filter(|(a, b, c)| (*b - *a).cross(*c - *a).length_squared() > 0.0)
            .map(|(a, b, c)| [a, b, c])
            .collect()
    })
}

/// A point of the soup or a free point (queries through vertices and along faces).
fn pick(tris: &[[DVec3; 3]], sel: (usize, usize, bool), free: DVec3) -> DVec3 {
    if sel.2 && !tris.is_empty() { tris[sel.0 % tris.len()][sel.1 % 3] } else { free }
}

fn query(a: &dyn Accelerator, q: &WedgeQuery) -> Vec<u32> {
    let (mut out, mut s, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
    a.query_wedge(q, &mut s, &mut out, &mut st);
    out
}

/// The square light at y = 4.5 (|x|, |z| <= 3, emitting down) of the EVn cases.
fn square_light() -> penumbra::scene::Light {
    penumbra::scene::Light::new(vec![
        DVec3::new(-3.0, 4.5, -3.0),
        DVec3::new(3.0, 4.5, -3.0),
        DVec3::new(3.0, 4.5, 3.0),
        DVec3::new(-3.0, 4.5, 3.0),
    ])
    .unwrap()
}

/// The faces the exact test of `w` needs: those it intersects and those with a
/// visibility trace. EVn traces are cut to the whole cone of the vertex and the
/// edge; the visibility sweep only looks at those within the valid lines,
/// between the first and the last critical line (checked here in floating
/// point with a margin, independently of the query's planes). Near traces lie
/// on the edge's side of the vertex, EvnNear's far and EvnFar's back traces on
/// the other side.
fn needed_faces(w: &PlanarWedge, tris: &[[DVec3; 3]], pred: &Predicates) -> Vec<u32> {
    let evn = matches!(w.kind, WedgeKind::EvnNear | WedgeKind::EvnFar);
    let apex = w.apex;
    // (The spanning plane's normal: for a sliver wedge the floating-point
    // cross product of the plane points is mostly rounding.)
    let [w0, w1, w2] = w.plane_points;
    let n = Plane::spanning(w0, w1, w2).expect("a wedge's plane points do not coincide").n;
    let e1 = (w.start.approx() - apex).normalize();
    let mut e2 = n.cross(e1).normalize();
    if (w.end.approx() - apex).dot(e2) < 0.0 {
        e2 = -e2;
    }
    let theta = |x: DVec3, reversed: bool| {
        let d = if reversed { apex - x } else { x - apex };
        d.dot(e2).atan2(d.dot(e1))
    };
    let te = theta(w.end.approx(), false);
    let in_range = |ends: [Pt; 2], reversed: bool| {
        if !evn {
            return true;
        }
        let (t0, t1) = (theta(ends[0].approx(), reversed), theta(ends[1].approx(), reversed));
        t0.max(t1) >= -1e-9 && t0.min(t1) <= te + 1e-9
    };
    // The occluder pieces, for the driver's floating-point screen.
    let mut occluders: Vec<Piece> = Vec::new();
    let need = (0..tris.len() as u32)
        .filter(|&f| {
            let t = tris[f as usize];
            let cut = w.cut_triangle(t, pred);
            let plane = Lin::plane(t[0], t[1], t[2]);
            for (ends, back) in [(cut.near, false), (cut.back, true)] {
                if let Some(ends) = ends {
                    occluders.push(Piece { face: f, plane, near: true, back, ends });
                }
            }
            // The two halves the driver computes separately make the whole.
            let near = w.cut_triangle_near(t, pred);
            assert_eq!(
                (near.intersects, near.coplanar, near.near, near.back),
                (cut.intersects, cut.coplanar, cut.near, cut.back)
            );
            assert!(near.far.is_none());
            assert_eq!(near.far_pending.map(|p| w.cut_triangle_far(t, &p, pred)), cut.far);
            cut.intersects
                || cut.near.is_some_and(|e| in_range(e, false))
                || cut.far.is_some_and(|e| in_range(e, w.kind == WedgeKind::EvnNear))
                || cut.back.is_some_and(|e| in_range(e, true))
        })
        .collect();
    // The screen never rules out occluders that hide every critical line, and
    // the occlusion-only sweep answers as the whole one.
    let covered = solve(w, &occluders, pred).all_occluded;
    assert_eq!(all_occluded(w, &occluders, pred), covered);
    if !occluders.is_empty() && covered {
        assert!(occluders_may_cover(w, &occluders));
    }
    need
}

/// Every structure returns every face of `need` for the wedge's query, once.
fn assert_wedge_conservative(w: &PlanarWedge, tris: &[[DVec3; 3]], need: &[u32]) -> Result<(), TestCaseError> {
    let Some((plane, regions)) = w.bounding_regions() else { return Ok(()) };
    let q = WedgeQuery { plane, regions };
    for s in all_structures(tris) {
        let mut got = query(s.as_ref(), &q);
        let n = got.len();
        got.sort_unstable();
        got.dedup();
        prop_assert_eq!(n, got.len(), "{} {} returned duplicates", s.name(), s.params());
        for f in need {
            prop_assert!(got.binary_search(f).is_ok(), "{} {} dropped face {}", s.name(), s.params(), f);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::common::cases(160), ..ProptestConfig::default() })]

    #[test]
    fn wedge_queries_are_conservative(
        tris in soup(),
        kind in 0u8..4,
        s0 in (0usize..64, 0usize..3, any::<bool>()), s1 in (0usize..64, 0usize..3, any::<bool>()), s2 in (0usize..64, 0usize..3, any::<bool>()),
        p0 in point(), p1 in point(), p2 in point(), z in point(),
    ) {
        prop_assume!(!tris.is_empty());
        let pred = Predicates::new(Mode::Fast);
        let (a, b, c) = (pick(&tris, s0, p0), pick(&tris, s1, p1), pick(&tris, s2, p2));
        // EVn under a square light (faces through it are left out: the loader
        // rejects them).
        let light = square_light();
        let tris: Vec<[DVec3; 3]> = if kind >= 2 {
            tris.into_iter().filter(|t| !light.pierced_by(*t, &pred)).collect()
        } else {
            tris
        };
        prop_assume!(!tris.is_empty());
        let w = match kind {
            0 => PlanarWedge::ve(a, b, c, z, None, &pred),
            1 => PlanarWedge::ev(a, b, c, z, &pred),
            _ => {
                let k = if kind == 2 { WedgeKind::EvnNear } else { WedgeKind::EvnFar };
                match PlanarWedge::evn(a, [b, c], z, (light.vertices(), light.plane().unwrap()), k, &pred) {
                    Ok(Some(w)) if light.in_front(a, &pred) => Ok(w),
                    _ => return Ok(()),
                }
            }
        };
        let Ok(w) = w else { return Ok(()) };
        let need = needed_faces(&w, &tris, &pred);
        assert_wedge_conservative(&w, &tris, &need)?;
    }

    #[test]
    fn evn_wedge_queries_are_conservative(
        tris in soup(),
        near in any::<bool>(),
        v in point(),
        s1 in (-3.0f64..3.0, -3.0f64..3.0), s2 in (-3.0f64..3.0, -3.0f64..3.0),
        ta in 0.1f64..0.9, tb in 0.1f64..0.9,
        z in point(),
        snap in any::<bool>(),
        sliver in prop::bool::weighted(0.25),
    ) {
        // EVn wedges whose lines do meet the light: the edge between two
        // points on the lines from v to two light points (nearer), or on
        // their continuations beyond v (farther); snapped to a quarter grid
        // half of the time (degenerate contacts with the soup). A quarter of
        // them take both points on one line (the vertex and the edge nearly
        // collinear: a sliver wedge, whose query regions are slabs of about
        // zero width — a case CI found).
        let pred = Predicates::new(Mode::Fast);
        let light = square_light();
        prop_assume!(light.in_front(v, &pred));
        let s2 = if sliver { s1 } else { s2 };
        let (l1, l2) = (DVec3::new(s1.0, 4.5, s1.1), DVec3::new(s2.0, 4.5, s2.1));
        let q = |x: DVec3| if snap { (x * 4.0).round() / 4.0 } else { x };
        let (a, b) = if near {
            (q(v + (l1 - v) * ta), q(v + (l2 - v) * tb))
        } else {
            (q(v + (v - l1) * ta * 2.0), q(v + (v - l2) * tb * 2.0))
        };
        let kind = if near { WedgeKind::EvnNear } else { WedgeKind::EvnFar };
        let tris: Vec<[DVec3; 3]> = tris.into_iter().filter(|t| !light.pierced_by(*t, &pred)).collect();
        prop_assume!(!tris.is_empty());
        let Ok(Some(w)) = PlanarWedge::evn(v, [a, b], z, (light.vertices(), light.plane().unwrap()), kind, &pred) else {
            return Ok(());
        };
        let need = needed_faces(&w, &tris, &pred);
        assert_wedge_conservative(&w, &tris, &need)?;
    }

    #[test]
    fn sliver_wedge_queries_are_conservative(
        tris in soup(),
        ev in any::<bool>(),
        s0 in (0usize..64, 0usize..3, any::<bool>()), s1 in (0usize..64, 0usize..3, any::<bool>()),
        p0 in point(), p1 in point(), z in point(),
        t in prop_oneof![0.05f64..0.95, 1.05f64..3.0],
        off in (point(), 4i32..16),
    ) {
        // VE and EV wedges whose three plane points are nearly collinear: the
        // third on the line through the first two, rounded, or moved off it
        // by 10^-4 to 10^-15 (the direction of their cross product is then
        // mostly rounding; the query's plane must still hold the wedge).
        let pred = Predicates::new(Mode::Fast);
        let (a, b) = (pick(&tris, s0, p0), pick(&tris, s1, p1));
        prop_assume!(a != b);
        let c = a + (b - a) * t + off.0 * 10f64.powi(-off.1);
        let w = if ev { PlanarWedge::ev(a, b, c, z, &pred) } else { PlanarWedge::ve(a, b, c, z, None, &pred) };
        let Ok(w) = w else { return Ok(()) };
        let need = needed_faces(&w, &tris, &pred);
        assert_wedge_conservative(&w, &tris, &need)?;
    }

    #[test]
    fn volume_queries_are_conservative(tris in soup(), v in (point(), point(), point(), point())) {
        prop_assume!(!tris.is_empty());
        let pts = [v.0, v.1, v.2, v.3];
        let vol = (pts[1] - pts[0]).dot((pts[2] - pts[0]).cross(pts[3] - pts[0]));
        prop_assume!(vol.abs() > 1e-3);
        let mut planes = Vec::new();
        for (i, j, k, o) in [(0, 1, 2, 3), (0, 1, 3, 2), (0, 2, 3, 1), (1, 2, 3, 0)] {
            let mut p = Plane::from_points(pts[i], pts[j], pts[k]).unwrap();
            if p.distance(pts[o]) > 0.0 {
                p = Plane { n: -p.n, d: -p.d };
            }
            planes.push(p);
        }
        let cv = ConvexVolume { planes: planes.clone() };
        // Faces that certainly meet the tetrahedron: something is left after
        // clipping the triangle by the planes moved inwards by a small margin.
        let delta = 1e-7 * Aabb::of_triangles(&tris).diagonal();
        let need: Vec<u32> = (0..tris.len() as u32)
            .filter(|&f| {
                let mut poly = tris[f as usize].to_vec();
                for p in &planes {
                    poly = clip_polygon(&poly, p, -delta);
                }
                !poly.is_empty()
            })
            .collect();
        for s in all_structures(&tris) {
            let (mut out, mut sc, mut st) = (Vec::new(), Scratch::default(), QueryStats::default());
            s.query_volume(&cv, &mut sc, &mut out, &mut st);
            prop_assert_eq!(st.faces_returned, out.len() as u64);
            // A query appends: what the vector already held stays (the driver
            // unions several queries in one vector).
            let held: Vec<u32> = (0..tris.len() as u32).collect();
            let mut again = held.clone();
            s.query_volume(&cv, &mut sc, &mut again, &mut QueryStats::default());
            prop_assert_eq!(&again[..held.len()], &held[..], "{} {} dropped held faces", s.name(), s.params());
            prop_assert_eq!(&again[held.len()..], &out[..]);
            out.sort_unstable();
            for f in &need {
                prop_assert!(out.binary_search(f).is_ok(), "{} {} dropped face {}", s.name(), s.params(), f);
            }
        }
    }
}
