//! Proptest over transforms that are exact in floating point — power-of-two
//! scales 2^-20 … 2^20, translations that keep every coordinate exactly
//! representable, axis permutations and reflections — and over the order of
//! the vertices within each face and of the faces in the list: `events`,
//! `curves` and `faces_intersected` never change (every exact predicate gives
//! the same answer on the image); and, on the general-position scene, random
//! rotations with scales 1e-6 … 1e6.
//!
//! The small scenes, the general scene and the strict general-position
//! `tetra` scene (under rotations and scales) run every `auto` class; the
//! interior runs VE + EV here (CI time: its EEE, EVn and EEEn under exact
//! scales, a translation, a cyclic permutation and a mirror are in
//! tests/suite/invariance.rs).

use crate::common::*;
use glam::DVec3;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, EventClass, Receivers, Scene};
use proptest::prelude::*;

fn scenes() -> Vec<(String, Scene)> {
    ["tiny/box.toml", "tiny/panel.toml", "tiny/touch.toml", "tiny/coplanar.toml", "cornell_box.toml"]
        .iter()
        .map(|n| (n.to_string(), scene(n)))
        .collect()
}

/// Whether `x · s + t` is exact for every coordinate of the scene.
fn exact_on(s: &Scene, scale: f64, t: DVec3) -> bool {
    s.vertices.iter().chain(s.light.vertices()).all(|v| {
        (0..3).all(|k| {
            let p = v[k] * scale;
            let r = p + t[k];
            p / scale == v[k] && r - p == t[k] && r - t[k] == p
        })
    })
}

/// A scene and its VE + EV counts, computed once for all cases.
type Base = std::sync::OnceLock<(Scene, Vec<(String, u64, u64, u64)>)>;
static INTERIOR: Base = std::sync::OnceLock::new();
static GENERAL: Base = std::sync::OnceLock::new();
/// The tetra scene and its counts for every `auto` class.
static TETRA: Base = std::sync::OnceLock::new();
/// The general scene and its counts for every `auto` class.
static GENERAL_ALL: Base = std::sync::OnceLock::new();

/// An axis permutation (one of the six) with sign flips: `v → (v[p₀], v[p₁], v[p₂]) · sign`.
struct AxisMap {
    p: [usize; 3],
    sign: DVec3,
    /// Whether it reverses orientation: an odd permutation or an odd number of flips.
    mirror: bool,
}

impl AxisMap {
    fn new(perm: usize, flips: (bool, bool, bool)) -> AxisMap {
        let p = [[0, 1, 2], [1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]][perm];
        let f = |b: bool| if b { -1.0 } else { 1.0 };
        let mirror = (perm >= 3) ^ ((flips.0 as u8 + flips.1 as u8 + flips.2 as u8) % 2 == 1);
        AxisMap { p, sign: DVec3::new(f(flips.0), f(flips.1), f(flips.2)), mirror }
    }

    fn apply(&self, v: DVec3) -> DVec3 {
        DVec3::new(v[self.p[0]], v[self.p[1]], v[self.p[2]]) * self.sign
    }
}

fn counts_with(s: &Scene, spec: &str) -> Vec<(String, u64, u64, u64)> {
    counts_of(s, spec, ClassSpec::Auto)
}

/// VE + EV only.
fn planar_counts(s: &Scene, spec: &str) -> Vec<(String, u64, u64, u64)> {
    counts_of(s, spec, ClassSpec::List(vec![EventClass::Ve, EventClass::Ev]))
}

fn counts_of(s: &Scene, spec: &str, classes: ClassSpec) -> Vec<(String, u64, u64, u64)> {
    let tris = s.triangle_positions();
    let a = penumbra::structures::build(spec, &tris).unwrap();
    let cfg = Config { classes, mode: Mode::Fast, receivers: Receivers::Facing, threads: Some(1), ..Config::default() };
    counts(&run(s, a.as_ref(), &cfg, None).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::common::cases(36), ..ProptestConfig::default() })]

    #[test]
    fn counts_are_invariant(
        which in 0usize..5,
        e in -20i32..=20,
        shift in (-64i32..=64, -64i32..=64, -64i32..=64),
        perm in 0usize..6,
        flips in (any::<bool>(), any::<bool>(), any::<bool>()),
        rot in 0usize..3,
        seed in any::<u64>(),
    ) {
        let all = scenes();
        let (name, s) = &all[which];
        let base = counts_with(s, "brute");
        let scale = 2f64.powi(e);
        let t = DVec3::new(shift.0 as f64, shift.1 as f64, shift.2 as f64) * 0.25;
        prop_assume!(exact_on(s, scale, t));
        let m = AxisMap::new(perm, flips);
        let f = |v: DVec3| m.apply(v) * scale + t;
        // Faces in a shuffled order, vertices rotated within each face.
        let img = rebuilt(s, f, m.mirror, seed, rot);
        prop_assert_eq!(counts_with(&img, "brute"), base.clone(), "{} under scale 2^{} shift {} perm {:?} flips {:?}", name, e, t, m.p, flips);
        prop_assert_eq!(counts_with(&img, "kdop:k=14"), base, "{} (kdop)", name);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::common::cases(6), ..ProptestConfig::default() })]

    /// The generated interior (coordinates multiples of 2^-12) under random exact
    /// transforms: power-of-two scales, translations by multiples of 2^-12 up to
    /// 2^13, axis permutations and reflections.
    #[test]
    fn interior_counts_are_invariant(
        e in -20i32..=20,
        shift in (-(1i64 << 25)..(1i64 << 25), -(1i64 << 25)..(1i64 << 25), -(1i64 << 25)..(1i64 << 25)),
        perm in 0usize..6,
        flips in (any::<bool>(), any::<bool>(), any::<bool>()),
    ) {
        let (s, base) = INTERIOR.get_or_init(|| {
            let s = scene("interior.toml");
            let base = planar_counts(&s, "kdop:k=6,refine=1");
            (s, base)
        });
        let scale = 2f64.powi(e);
        let t = DVec3::new(shift.0 as f64, shift.1 as f64, shift.2 as f64) * 2f64.powi(-12) * scale;
        prop_assert!(exact_on(s, scale, t));
        let m = AxisMap::new(perm, flips);
        let img = s.transformed(|v| m.apply(v) * scale + t, m.mirror).unwrap();
        prop_assert_eq!(&planar_counts(&img, "kdop:k=6,refine=1"), base);
    }

    /// The general-position scene under random rotations and scales 1e-6 … 1e6
    /// (rounding cannot create or break a tie there).
    #[test]
    fn general_scene_counts_are_invariant_under_rotation_and_scale(
        axis in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        angle in -3.1f64..3.1,
        log_scale in -6.0f64..6.0,
    ) {
        let a = DVec3::new(axis.0, axis.1, axis.2);
        prop_assume!(a.length() > 0.1);
        let (s, base) = GENERAL.get_or_init(|| {
            let s = scene("general.toml");
            let base = planar_counts(&s, "kdop:k=6,refine=1");
            (s, base)
        });
        let rot = glam::DQuat::from_axis_angle(a.normalize(), angle);
        let k = 10f64.powf(log_scale);
        // A rotated coordinate can land within 2^-33 of zero, which the loader
        // rejects (its conservative exactness range): such draws are skipped.
        let img = s.transformed(|v| rot * v * k, false);
        prop_assume!(img.is_ok());
        prop_assert_eq!(&planar_counts(&img.unwrap(), "kdop:k=6,refine=1"), base);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::common::cases(32), ..ProptestConfig::default() })]

    /// The general-position scene, every `auto` class, under random exact
    /// transforms: power-of-two scales, axis permutations and reflections (its
    /// coordinates use the whole mantissa, so no translation is exact), with
    /// its faces shuffled and their vertices rotated. (EEE and EEEn take edge
    /// endpoints in position order, which these transforms change: the counts
    /// must not depend on it.)
    #[test]
    fn general_scene_counts_are_invariant_under_exact_transforms(
        e in -20i32..=20,
        perm in 0usize..6,
        flips in (any::<bool>(), any::<bool>(), any::<bool>()),
        rot in 0usize..3,
        seed in any::<u64>(),
    ) {
        let (s, base) = GENERAL_ALL.get_or_init(|| {
            let s = scene("general.toml");
            let base = counts_with(&s, "kdop:k=6");
            (s, base)
        });
        let scale = 2f64.powi(e);
        let m = AxisMap::new(perm, flips);
        let img = rebuilt(s, |v| m.apply(v) * scale, m.mirror, seed, rot);
        prop_assert_eq!(&counts_with(&img, "kdop:k=6"), base, "scale 2^{} perm {:?} flips {:?}", e, m.p, flips);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: crate::common::cases(48), ..ProptestConfig::default() })]

    /// The strict general-position scene (`tetra`: no parallel edges, no
    /// coplanar faces), every class, under random rotations with scales
    /// 1e-6 … 1e6, its faces shuffled and their vertices rotated: every count
    /// unchanged (rounding cannot create or break a tie there).
    #[test]
    fn tetra_scene_counts_are_invariant_under_rotation_and_scale(
        axis in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0),
        angle in -3.1f64..3.1,
        log_scale in -6.0f64..6.0,
        rot in 0usize..3,
        seed in any::<u64>(),
    ) {
        let a = DVec3::new(axis.0, axis.1, axis.2);
        prop_assume!(a.length() > 0.1);
        let (s, base) = TETRA.get_or_init(|| {
            let s = scene("tetra.toml");
            let base = counts_with(&s, "kdop:k=6");
            assert!(base.len() == 5 && base.iter().all(|c| c.1 > 0 && c.2 > 0 && c.3 > 0), "{base:?}");
            (s, base)
        });
        let q = glam::DQuat::from_axis_angle(a.normalize(), angle);
        let k = 10f64.powf(log_scale);
        let img = try_rebuilt(s, |v| q * v * k, false, seed, rot);
        prop_assume!(img.is_some());
        prop_assert_eq!(&counts_with(&img.unwrap(), "kdop:k=6"), base, "rotation {:?} scale {}", q, k);
    }
}

/// The scene mapped by `f` (`mirror`: windings and the light reversed), its
/// faces in a seeded random order and the vertices of each face rotated by
/// `rot` (windings kept), through `Scene::build` as a loader would.
fn rebuilt(s: &Scene, f: impl Fn(DVec3) -> DVec3, mirror: bool, seed: u64, rot: usize) -> Scene {
    try_rebuilt(s, f, mirror, seed, rot).unwrap()
}

/// [`rebuilt`], or `None` when the loader rejects the image (a rotated
/// coordinate within 2^-33 of zero: the loader's conservative exactness range).
fn try_rebuilt(s: &Scene, f: impl Fn(DVec3) -> DVec3, mirror: bool, seed: u64, rot: usize) -> Option<Scene> {
    let mut order: Vec<usize> = (0..s.triangles.len()).collect();
    let mut x = seed | 1;
    for i in (1..order.len()).rev() {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        order.swap(i, (x % (i as u64 + 1)) as usize);
    }
    let tris: Vec<[DVec3; 3]> = order
        .iter()
        .map(|&i| {
            let [a, b, c] = s.triangles[i].map(|k| f(s.vertices[k as usize]));
            let t = if mirror { [a, c, b] } else { [a, b, c] };
            [t[rot], t[(rot + 1) % 3], t[(rot + 2) % 3]]
        })
        .collect();
    let light = s.light.mapped(&f, mirror).ok()?;
    Scene::build(&s.name, std::path::Path::new(&s.name), &tris, light, None).ok()
}

/// Every EEE and EEEn curve of a run as (class, the receiving face's vertices
/// in position order, parameters, endpoints), bit for bit, sorted: what must
/// not depend on numbering. (The planar classes' curves are exact trace
/// points, rounded to f64 from the triangle's edges in vertex order: their
/// counts are compared, not their bits.)
fn curve_set(s: &Scene, r: &penumbra::propagate::RunResult) -> Vec<String> {
    let mut out: Vec<String> = r
        .curves
        .iter()
        .filter(|c| matches!(c.class, EventClass::Eee | EventClass::Eeen))
        .map(|c| {
            let mut v = s.triangle(c.face).map(|p| p.to_array().map(f64::to_bits));
            v.sort();
            let bits = |x: [f64; 2]| x.map(f64::to_bits);
            format!("{:?} {v:?} {:?} {:?}", c.class, bits(c.u), c.points.map(|p| p.to_array().map(f64::to_bits)))
        })
        .collect();
    out.sort();
    out
}

#[test]
fn large_scenes_are_invariant_under_face_and_vertex_order() {
    // Every auto class. EEE and EEEn take each edge's endpoints, the scene
    // edges and each face's vertices in position order, so numbering changes
    // none of their curves, bit for bit.
    for name in ["interior.toml", "general.toml"] {
        let s = scene(name);
        let run = run_with(&s, "kdop:k=6", Mode::Fast, 2);
        let (base, curves) = (counts(&run), curve_set(&s, &run));
        for (seed, rot) in [(0x9e37_79b9_7f4a_7c15u64, 1usize), (12345, 2)] {
            let img = rebuilt(&s, |v| v, false, seed, rot);
            let r = run_with(&img, "kdop:k=6", Mode::Fast, 2);
            assert_eq!(counts(&r), base, "{name}: seed {seed}, rotation {rot}");
            let got = curve_set(&img, &r);
            let differ = got.iter().zip(&curves).filter(|(a, b)| a != b).count();
            assert!(got == curves, "{name}: seed {seed}, rotation {rot}: {differ} curves differ");
        }
    }
}
