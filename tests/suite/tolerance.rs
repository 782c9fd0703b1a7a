//! `faces_intersected` of EEE and EEEn is pure geometry: the same at every
//! `eee_tolerance` (which only decides how finely visibility is located), on
//! every committed scene and on a generated scene of boxes and prisms under
//! general rotations — whose face diagonals split each rectangle into two
//! triangles coplanar in the reals but not in floating point, so that many
//! events have valid parameter sets of 1e-16 … 1e-14 — in both predicate
//! modes and through every structure. And the faces it counts hold every
//! (event, face) pair found by an independent big-rational reference that
//! samples each event's critical lines.

use crate::common::*;
use glam::{DQuat, DVec3};
use penumbra::events::EventClass;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, Light, Receivers, Scene};

const TOLERANCES: [f64; 4] = [1e-6, 1e-9, 1e-12, 1e-16];

/// (events, faces_intersected) per quadric class, and the number of events
/// whose whole valid set was narrower than the refinement resolves.
fn quadric_faces(s: &Scene, spec: &str, mode: Mode, tol: f64) -> (Vec<(String, u64, u64)>, u64) {
    let tris = s.triangle_positions();
    let a = penumbra::structures::build(spec, &tris).unwrap();
    let cfg = Config {
        classes: ClassSpec::List(vec![EventClass::Eee, EventClass::Eeen]),
        mode,
        receivers: Receivers::Facing,
        threads: Some(2),
        eee_tolerance: tol,
        ..Config::default()
    };
    let r = run(s, a.as_ref(), &cfg, None).unwrap();
    let narrow = r
        .classes
        .iter()
        .flat_map(|(_, st)| st.skipped.iter())
        .filter(|(k, _)| k.name() == "interval_below_tolerance")
        .map(|(_, v)| *v)
        .sum();
    (r.classes.iter().map(|(c, st)| (c.name().to_string(), st.events, st.faces_intersected)).collect(), narrow)
}

/// A deterministic generator in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Boxes and triangular prisms, each under a general rotation, over a floor,
/// under a quad light: 294 triangles (15 boxes, 14 prisms, the floor).
fn rotated_solids() -> Scene {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let mut tris: Vec<[DVec3; 3]> = vec![
        [DVec3::new(-8.0, 0.0, -8.0), DVec3::new(-8.0, 0.0, 8.0), DVec3::new(8.0, 0.0, 8.0)],
        [DVec3::new(-8.0, 0.0, -8.0), DVec3::new(8.0, 0.0, 8.0), DVec3::new(8.0, 0.0, -8.0)],
    ];
    // Outward-facing triangles of a convex solid from its vertices and
    // faces (each face a fan of its vertex loop).
    let solid = |verts: &[DVec3], faces: &[&[usize]], tris: &mut Vec<[DVec3; 3]>| {
        let c = verts.iter().copied().sum::<DVec3>() / verts.len() as f64;
        for f in faces {
            for k in 1..f.len() - 1 {
                let mut t = [verts[f[0]], verts[f[k]], verts[f[k + 1]]];
                if (t[1] - t[0]).cross(t[2] - t[0]).dot(t[0] - c) < 0.0 {
                    t.swap(1, 2);
                }
                tris.push(t);
            }
        }
    };
    for i in 0..29 {
        let axis = DVec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5).normalize();
        let rot = DQuat::from_axis_angle(axis, rng.next() * 6.0);
        let centre = DVec3::new(rng.next() * 10.0 - 5.0, 0.8 + rng.next() * 2.5, rng.next() * 10.0 - 5.0);
        let size = DVec3::new(0.2 + rng.next() * 0.6, 0.2 + rng.next() * 0.6, 0.2 + rng.next() * 0.6);
        let place = |p: DVec3| centre + rot * (p * size);
        if i % 2 == 0 {
            let v: Vec<DVec3> = (0..8)
                .map(|k| place(DVec3::new([-1.0, 1.0][k & 1], [-1.0, 1.0][(k >> 1) & 1], [-1.0, 1.0][k >> 2])))
                .collect();
            let faces: [&[usize]; 6] =
                [&[0, 1, 3, 2], &[4, 5, 7, 6], &[0, 1, 5, 4], &[2, 3, 7, 6], &[0, 2, 6, 4], &[1, 3, 7, 5]];
            solid(&v, &faces, &mut tris);
        } else {
            let foot = [DVec3::new(-1.0, 0.0, -1.0), DVec3::new(1.0, 0.0, -1.0), DVec3::new(0.0, 0.0, 1.0)];
            let v: Vec<DVec3> =
                foot.iter().map(|&p| place(p - DVec3::Y)).chain(foot.iter().map(|&p| place(p + DVec3::Y))).collect();
            let faces: [&[usize]; 5] = [&[0, 1, 2], &[3, 4, 5], &[0, 1, 4, 3], &[1, 2, 5, 4], &[2, 0, 3, 5]];
            solid(&v, &faces, &mut tris);
        }
    }
    assert_eq!(tris.len(), 294);
    let light = Light::new(vec![
        DVec3::new(-1.0, 6.0, -0.5),
        DVec3::new(1.0, 6.0, -0.5),
        DVec3::new(1.0, 6.0, 0.5),
        DVec3::new(-1.0, 6.0, 0.5),
    ])
    .unwrap();
    Scene::build("rotated_solids", std::path::Path::new("rotated_solids"), &tris, light, None).unwrap()
}

#[test]
fn faces_intersected_is_the_same_at_every_tolerance_on_every_scene() {
    for name in every_scene_name() {
        let s = scene(&name);
        let counts: Vec<_> =
            TOLERANCES.iter().map(|&t| quadric_faces(&s, penumbra::structures::DEFAULT, Mode::Fast, t).0).collect();
        for (t, c) in TOLERANCES.iter().zip(&counts) {
            assert_eq!(c, &counts[0], "{name}: tolerance {t:e} against {:e}", TOLERANCES[0]);
        }
    }
}

#[test]
fn faces_intersected_of_rotated_solids_depends_on_no_option() {
    let s = rotated_solids();
    let (want, _) = quadric_faces(&s, "brute", Mode::Exact, 1e-16);
    // The scene has quadric events and intervals the coarse tolerances cannot
    // resolve (what makes the comparison bite).
    assert!(want.iter().all(|(_, events, faces)| *events > 0 && *faces > 0), "{want:?}");
    let (_, narrow) = quadric_faces(&s, "brute", Mode::Fast, 1e-6);
    assert!(narrow > 0, "no interval below the tolerance at 1e-6");
    for &t in &TOLERANCES {
        for mode in [Mode::Fast, Mode::Exact] {
            let (got, _) = quadric_faces(&s, "brute", mode, t);
            assert_eq!(got, want, "brute, {mode:?}, tolerance {t:e}");
        }
    }
    for spec in penumbra::structures::ALL {
        for t in [1e-6, 1e-16] {
            let (got, _) = quadric_faces(&s, spec, Mode::Fast, t);
            assert_eq!(got, want, "{spec}, tolerance {t:e}");
        }
    }
}

type Q = num_rational::BigRational;

fn q(x: f64) -> Q {
    Q::from_float(x).unwrap()
}

fn qv(p: DVec3) -> [Q; 3] {
    [q(p.x), q(p.y), q(p.z)]
}

fn qsub(a: &[Q; 3], b: &[Q; 3]) -> [Q; 3] {
    [&a[0] - &b[0], &a[1] - &b[1], &a[2] - &b[2]]
}

fn qcross(a: &[Q; 3], b: &[Q; 3]) -> [Q; 3] {
    [&a[1] * &b[2] - &a[2] * &b[1], &a[2] * &b[0] - &a[0] * &b[2], &a[0] * &b[1] - &a[1] * &b[0]]
}

fn qdot(a: &[Q; 3], b: &[Q; 3]) -> Q {
    &a[0] * &b[0] + &a[1] * &b[1] + &a[2] * &b[2]
}

/// The reference, in big rationals, for the EEE line at the light point
/// `l`: the line through `l` meeting the lines of `e1` and `e2` (the
/// intersection of the planes through `l` and each edge), when it meets both
/// segments on one side of `l`: its direction, oriented away from the light,
/// and the parameter of its farther edge hit.
fn reference_line(l: &[Q; 3], e: &[[[Q; 3]; 2]; 2]) -> Option<([Q; 3], Q)> {
    use num_traits::{Signed, Zero};
    let n = |k: usize| qcross(&qsub(&e[k][0], l), &qsub(&e[k][1], l));
    let mut d = qcross(&n(0), &n(1));
    if d.iter().all(|x| x.is_zero()) {
        return None;
    }
    // Where the line l + s d meets the line a + u (b − a): s and u.
    let hit = |d: &[Q; 3], k: usize| -> Option<(Q, Q)> {
        let (a, b) = (&e[k][0], &e[k][1]);
        let ab = qsub(b, a);
        let dxab = qcross(d, &ab);
        let den = qdot(&dxab, &dxab);
        if den.is_zero() {
            return None;
        }
        let al = qsub(a, l);
        let s = qdot(&qcross(&al, &ab), &dxab) / &den;
        let u = qdot(&qcross(&al, d), &dxab) / &den;
        Some((s, u))
    };
    let (s1, u1) = hit(&d, 0)?;
    let (s2, u2) = hit(&d, 1)?;
    let unit = |u: &Q| !u.is_negative() && *u <= Q::from_integer(1.into());
    if !unit(&u1) || !unit(&u2) || s1.is_zero() || s2.is_zero() || s1.is_positive() != s2.is_positive() {
        return None;
    }
    let far = if s1.is_negative() {
        d = d.map(|x| -x);
        -(if s1 < s2 { s1 } else { s2 })
    } else if s1 > s2 {
        s1
    } else {
        s2
    };
    Some((d, far))
}

/// Whether the line `l + s d` meets the closed triangle at some `s > far`
/// (a line parallel to the plane, or in it, is not decided: `false`).
fn reference_meets(l: &[Q; 3], d: &[Q; 3], far: &Q, tri: &[[Q; 3]; 3]) -> bool {
    use num_traits::{Signed, Zero};
    let n = qcross(&qsub(&tri[1], &tri[0]), &qsub(&tri[2], &tri[0]));
    let den = qdot(&n, d);
    if den.is_zero() {
        return false;
    }
    let s = qdot(&n, &qsub(&tri[0], l)) / &den;
    if s <= *far {
        return false;
    }
    let x = [&l[0] + &s * &d[0], &l[1] + &s * &d[1], &l[2] + &s * &d[2]];
    (0..3).all(|k| !qdot(&qcross(&qsub(&tri[(k + 1) % 3], &tri[k]), &qsub(&x, &tri[k])), &n).is_negative())
}

/// (event, face) pairs of the EEE reguli of `s` found by the reference at 64
/// lines per valid interval: a floating-point screen picks the candidates,
/// each confirmed exactly. Faces on an event's edges, or whose plane holds
/// one, are left out, as the definition says.
fn reference_eee_pairs(s: &Scene) -> (std::collections::BTreeSet<(u32, u32)>, usize) {
    let tris = s.triangle_positions();
    let exact = penumbra::geom::Predicates::new(Mode::Exact);
    let en = penumbra::events::enumerate_eee(s, &penumbra::accel::BruteForce::build(&tris), &exact);
    let light = s.light.edges();
    let (mut pairs, mut fans) = (std::collections::BTreeSet::new(), 0);
    for (ei, ev) in en.events.iter().enumerate() {
        if ev.surface.fan.is_some() {
            fans += 1;
            continue;
        }
        let ends = ev.edges.map(|e| penumbra::events::edge_by_position(s, e));
        let qe = ends.map(|[a, b]| [qv(a), qv(b)]);
        let on_edge: Vec<u32> =
            ev.edges.iter().flat_map(|&e| s.adjacency.edges[e as usize].faces.iter().copied()).collect();
        let [l0, l1] = light[ev.light_edge as usize];
        let mut met = vec![false; tris.len()];
        for iv in &ev.surface.intervals {
            let [ta, tb] = iv.t;
            for k in 0..64 {
                let t = ta + (tb - ta) * (k as f64 + 0.5) / 64.0;
                let lp = l0 + (l1 - l0) * t;
                // Floating-point screen: the same construction in doubles.
                let n = |e: [DVec3; 2]| (e[0] - lp).cross(e[1] - lp);
                let d = n(ends[0]).cross(n(ends[1]));
                if !d.is_finite() || d.length_squared() == 0.0 {
                    continue;
                }
                let mut line: Option<([Q; 3], [Q; 3], Q)> = None;
                for (f, tri) in tris.iter().enumerate() {
                    if met[f] || on_edge.contains(&(f as u32)) {
                        continue;
                    }
                    let fn_ = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
                    let den = fn_.dot(d);
                    if den == 0.0 {
                        continue;
                    }
                    let sx = fn_.dot(tri[0] - lp) / den;
                    let x = lp + d * sx;
                    let inside = (0..3).all(|j| {
                        (tri[(j + 1) % 3] - tri[j]).cross(x - tri[j]).dot(fn_) >= -1e-9 * fn_.length_squared()
                    });
                    if !inside {
                        continue;
                    }
                    let holds = ends.iter().any(|[a, b]| {
                        let o = |p: DVec3| exact.orient3d(tri[0], tri[1], tri[2], p);
                        o(*a).is_zero() && o(*b).is_zero()
                    });
                    if holds {
                        continue;
                    }
                    let l = line.get_or_insert_with(|| {
                        let ql = qv(lp);
                        match reference_line(&ql, &qe) {
                            Some((d, far)) => (ql, d, far),
                            None => (ql, [q(0.0), q(0.0), q(0.0)], q(0.0)),
                        }
                    });
                    if l.1.iter().all(num_traits::Zero::is_zero) {
                        break;
                    }
                    if reference_meets(&l.0, &l.1, &l.2, &tri.map(qv)) {
                        met[f] = true;
                    }
                }
            }
        }
        pairs.extend((0..met.len()).filter(|&f| met[f]).map(|f| (ei as u32, f as u32)));
    }
    (pairs, fans)
}

#[test]
fn faces_intersected_holds_every_pair_of_the_sampling_reference() {
    let scenes = [
        ("tetra.toml".to_string(), scene("tetra.toml")),
        ("general.toml".into(), scene("general.toml")),
        ("rotated solids".into(), rotated_solids()),
    ];
    for (name, s) in scenes {
        let (pairs, fans) = reference_eee_pairs(&s);
        let tris = s.triangle_positions();
        let a = penumbra::structures::build("brute", &tris).unwrap();
        let cfg = Config {
            classes: ClassSpec::List(vec![EventClass::Eee]),
            record_faces: true,
            threads: Some(2),
            ..Config::default()
        };
        let r = run(&s, a.as_ref(), &cfg, None).unwrap();
        let st = &r.classes[0].1;
        let counted: std::collections::BTreeSet<(u32, u32)> = st.faces_met.iter().copied().collect();
        assert_eq!(counted.len() as u64, st.faces_intersected, "{name}: the recorded pairs are the count");
        // Every pair the reference finds is counted; in strict general
        // position (`tetra`: no fan, no narrow interval) it finds them all.
        let missing: Vec<_> = pairs.difference(&counted).collect();
        assert!(
            !pairs.is_empty() && missing.is_empty(),
            "{name}: {} reference pairs not counted: {missing:?}",
            missing.len()
        );
        if name == "tetra.toml" {
            assert_eq!((pairs.len(), fans), (counted.len(), 0), "{name}");
        }
    }
}
