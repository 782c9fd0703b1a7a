//! Proptest over transforms that are exact in floating point — power-of-two
//! scales 2^-20 … 2^20, translations that keep every coordinate exactly
//! representable, axis permutations and reflections — and over the order of
//! the vertices within each face and of the faces in the list: `events`,
//! `curves` and `faces_intersected` never change (every exact predicate gives
//! the same answer on the image).

mod common;
use common::*;
use glam::DVec3;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, run};
use penumbra::scene::{ClassSpec, Receivers, Scene};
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

fn counts_with(s: &Scene, spec: &str) -> Vec<(String, u64, u64, u64)> {
    let tris: Vec<_> = (0..s.triangles.len() as u32).map(|f| s.triangle(f)).collect();
    let a = penumbra::structures::build(spec, &tris).unwrap();
    let cfg = Config { classes: ClassSpec::Auto, mode: Mode::Fast, receivers: Receivers::Facing, threads: Some(1) };
    counts(&run(s, a.as_ref(), &cfg, None).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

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
        let p = [[0, 1, 2], [1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]][perm];
        let sign = DVec3::new(if flips.0 { -1.0 } else { 1.0 }, if flips.1 { -1.0 } else { 1.0 }, if flips.2 { -1.0 } else { 1.0 });
        // Orientation reverses for odd permutations and for an odd number of flips.
        let mirror = (perm >= 3) ^ ((flips.0 as u8 + flips.1 as u8 + flips.2 as u8) % 2 == 1);
        let f = |v: DVec3| DVec3::new(v[p[0]], v[p[1]], v[p[2]]) * sign * scale + t;
        // Faces in a shuffled order, vertices rotated within each face.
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
        let light = s.light.mapped(f, mirror).unwrap();
        let img = Scene::build(name, std::path::Path::new(name), &tris, light, None).unwrap();
        prop_assert_eq!(counts_with(&img, "brute"), base.clone(), "{} under scale 2^{} shift {} perm {:?} flips {:?}", name, e, t, p, flips);
        prop_assert_eq!(counts_with(&img, "kdop:k=14"), base, "{} (kdop)", name);
    }
}
