//! The OBJ corpus of `tests/obj/`: what exporters write in the wild, each file
//! a variant of the tiny box scene (`scenes/tiny/box.obj`, whose counts are
//! derived in `tiny_scenes.rs`) or of one change to it derived below, loaded
//! and run as a bare `.obj` in both predicate modes.
//!
//! The box scene: a cube [-1, 1] × [1, 3] × [-1, 1] under the square light
//! [-0.5, 0.5]² at y = 5 over the floor [-10, 50] × [-10, 10] (two triangles
//! split along (-10, -10)–(50, 10), clear of every shadow). 14 triangles, 8
//! silhouette edges (the cube's top edges, the floor's outline), 4 boundary
//! edges; VE 32 events, 16 curves, 16 faces; EV 32 events, 16 curves, 16 faces.

use crate::common::*;
use penumbra::geom::Mode;
use penumbra::scene::Scene;

fn load(name: &str) -> Scene {
    let path = root().join("tests/obj").join(name);
    penumbra::scene::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn boundary_edges(s: &Scene) -> usize {
    s.adjacency.edges.iter().filter(|e| e.faces.len() == 1).count()
}

/// What a corpus file must load as: triangles, boundary edges, silhouette
/// edges, and (events, curves, faces_intersected) of VE and EV.
struct Want {
    triangles: usize,
    boundary: usize,
    silhouettes: usize,
    ve: (u64, u64, u64),
    ev: (u64, u64, u64),
}

const BOX: Want = Want { triangles: 14, boundary: 4, silhouettes: 8, ve: (32, 16, 16), ev: (32, 16, 16) };

fn check(name: &str, want: &Want) -> Scene {
    let s = load(name);
    assert_eq!(s.triangles.len(), want.triangles, "{name}: triangles");
    assert_eq!(boundary_edges(&s), want.boundary, "{name}: boundary edges");
    assert_eq!(s.silhouette_edges(), want.silhouettes, "{name}: silhouette edges");
    for mode in [Mode::Fast, Mode::Exact] {
        let got = counts(&run_brute(&s, mode, 2));
        for (class, w) in [("VE", want.ve), ("EV", want.ev)] {
            let g = got.iter().find(|c| c.0 == class).unwrap_or_else(|| panic!("{name}: no {class}"));
            assert_eq!((g.1, g.2, g.3), w, "{name} in {mode:?} mode: {class} (events, curves, faces_intersected)");
        }
    }
    s
}

fn warned(s: &Scene, what: &str) -> bool {
    s.warnings.iter().any(|w| w.contains(what))
}

#[test]
fn bare_usemtl_and_mtllib_are_ignored_with_their_lines() {
    let s = check("bare_usemtl.obj", &BOX);
    for line in ["line 4:", "line 24:", "line 28:"] {
        assert!(warned(&s, line), "{line} not reported: {:?}", s.warnings);
    }
}

#[test]
fn a_missing_material_library_is_no_materials() {
    let s = check("missing_mtl.obj", &BOX);
    assert_eq!(s.light.radiance(), 1.0);
}

#[test]
fn smoothing_groups_and_unknown_statements_are_reported_once() {
    let s = check("smoothing.obj", &BOX);
    assert!(warned(&s, "`s`") && warned(&s, "`vp`"), "{:?}", s.warnings);
    assert_eq!(s.warnings.iter().filter(|w| w.contains("`s`")).count(), 1, "once: {:?}", s.warnings);
}

#[test]
fn negative_indices_and_texture_normal_forms() {
    check("negative_indices.obj", &BOX);
    check("vt_vn.obj", &BOX);
}

#[test]
fn float_noise_coordinates_are_set_to_zero() {
    let s = check("tiny_coordinates.obj", &BOX);
    assert!(warned(&s, "set 2 coordinate(s)"), "{:?}", s.warnings);
    assert!(s.vertices.iter().all(|p| p.y == 0.0 || p.y >= 1.0), "the floor is at y = 0 exactly");
}

#[test]
fn line_ends_byte_order_mark_and_tabs() {
    check("crlf.obj", &BOX);
    check("bom_tabs.obj", &BOX);
}

/// The floor of three polygons meeting at a T-junction (`t_junction.obj`): the
/// pentagon (30,10) (30,0) (30,-10) (-10,-10) (-10,10) and the quads beyond
/// x = 30 that share its side vertex (30, 0). Every triangulation of the
/// pentagon without a flat triangle (three of its five fans; ear clipping
/// gives one of them) keeps the box's shadows, inside |x|, |z| <= 3.25, in one
/// triangle, so curves and faces stay 16.
/// * Triangles: 3 + 2 + 2 + 12 = 19. Boundary edges: the floor's outline,
///   split at (30, 0, ±10) and (50, 0, 0): 7 (a dropped flat fan triangle
///   would add (30,10)–(30,-10) against the quads' two halves: 10).
/// * Silhouettes: the cube's 4 top edges and the 7 outline edges: 11; the
///   edges inside the flat floor have both wings in its plane, on either side.
/// * VE: every silhouette edge is tangent from every light vertex: 44 events;
///   only the top edges' wedges meet anything: 16 curves on 16 faces.
/// * EV: the 4 top corners as for the box (16 events, one curve each); the 4
///   floor corners for all 4 light edges (16 events, as for the box: the
///   plane's trace on the floor runs along the outline); the side vertices
///   (30, 0, ±10) for the 2 light edges along x and (50, 0, 0) for the 2 along
///   z, whose traces run along their side (6 events); (30, 0, 0) never, it
///   has floor on every side: 38 events, 16 curves, 16 faces (the floor's
///   wedges point below it).
#[test]
fn a_t_junction_polygon_opens_no_crack() {
    check("t_junction.obj", &Want { triangles: 19, boundary: 7, silhouettes: 11, ve: (44, 16, 16), ev: (38, 16, 16) });
}

/// The box under a light tilted onto y = 5 + a x + b z (a = 0.0123…,
/// b = 0.0234…, centred at (0.13, 0.08)), printed with six decimals: 1e-6 off
/// planar, so loading it fits it onto one exact plane.
/// * Silhouettes and VE as for the box (which cube faces a light point sees
///   does not change): 8 edges, VE (32, 16, 16).
/// * EV, top corner (sx, 3, sz) with a light edge along x (direction
///   (1, a, ~0)): the plane through them has normal n = w × d, w = l − v =
///   (l_x − sx, ≈2, e_z − sz), so n ≈ (−a w_z, w_z, a w_x − 2); it supports
///   the cube at the corner iff (sx n_x, n_y, sz n_z) share a sign (or are
///   0). |e_z| < 1, so n_y = w_z and sz n_z both have the sign of −sz, and
///   sx n_x = −a w_z sx that of a·sz·sx: they agree iff a·sx < 0, i.e.
///   sx = −1: 2 corners per edge along x, and likewise sz = −1 for the 2
///   edges along z: 8 events (the level light, with n_x = 0 exactly, counted
///   all 16), each casting one curve on the floor.
/// * EV, floor corner: the plane's trace on the floor joins the corner to
///   where the light edge's line meets y = 0 (x ≈ −400 for the edges along
///   x, z ≈ −210 for those along z); it misses the floor's open corner angle
///   only at the corners x = −10 (edges along x) and z = −10 (along z): 8
///   events, beyond them nothing. EV: 16 events, 8 curves, 8 faces.
#[test]
fn a_printed_tilted_light_is_fitted_within_the_tolerance() {
    let s = check("tilted_light.obj", &Want { ev: (16, 8, 8), ..BOX });
    let fit = s.light_fits[0];
    assert!(fit.moved > 0.0 && fit.moved <= fit.tolerance, "{fit:?}");
    assert!(warned(&s, "light `light` (line 25): vertices moved"), "{:?}", s.warnings);
    let pred = penumbra::geom::Predicates::new(Mode::Exact);
    let l = s.light.vertices();
    assert!(pred.orient3d(l[0], l[1], l[2], l[3]).is_zero(), "exactly planar after the fit");
    // The same file with a tolerance below its error is refused, naming the
    // file, the vertex and how far off it is.
    let dir = std::env::temp_dir().join(format!("penumbra-corpus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(root().join("tests/obj/tilted_light.obj"), dir.join("tilted_light.obj")).unwrap();
    let m = dir.join("strict.toml");
    std::fs::write(&m, "obj = \"tilted_light.obj\"\nlight_plane_tolerance = 1e-8\n").unwrap();
    let e = penumbra::scene::load(&m).unwrap_err().to_string();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(e.contains("tilted_light.obj") && e.contains("not planar") && e.contains("off the plane"), "{e}");
}

/// Loading and running together: mutated corpus files (bytes inserted,
/// removed or changed, the file cut short) either fail to load with an error
/// naming the file, or load and run every class through brute force and the
/// default structure with the same events, curves and intersected faces —
/// never a panic.
mod load_and_run {
    use crate::common::*;
    use penumbra::geom::Mode;
    use proptest::prelude::*;
    use std::path::Path;

    const FILES: [&str; 5] = ["t_junction.obj", "tilted_light.obj", "two_lights.obj", "vt_vn.obj", "smoothing.obj"];

    proptest! {
        #![proptest_config(ProptestConfig { cases: cases(48), ..ProptestConfig::default() })]
        #[test]
        fn mutated_files_load_and_run_or_fail_cleanly(
            which in 0..FILES.len(),
            muts in prop::collection::vec((0.0f64..1.0, 0u8..4, any::<u8>()), 1..4),
        ) {
            let mut b = std::fs::read(root().join("tests/obj").join(FILES[which])).unwrap();
            for (at, kind, byte) in muts {
                let i = ((b.len() as f64) * at) as usize;
                match kind {
                    0 => b.insert(i.min(b.len()), b" -0123456789.e\nfv/#"[byte as usize % 19]),
                    1 if i < b.len() => { b.remove(i); }
                    2 => b.truncate(i),
                    _ if i < b.len() => b[i] = b" -0123456789.e\nfv/#"[byte as usize % 19],
                    _ => {}
                }
            }
            let outcome = std::panic::catch_unwind(|| {
                let s = match penumbra::scene::load_obj_bytes(Path::new("fuzz.obj"), &b) {
                    Ok(s) => s,
                    Err(e) => return Err(e.to_string()),
                };
                let brute = counts(&run_brute(&s, Mode::Fast, 1));
                let tree = counts(&run_with(&s, penumbra::structures::DEFAULT, Mode::Fast, 1));
                Ok((brute, tree))
            });
            match outcome {
                Err(_) => prop_assert!(false, "panicked on {:?}", String::from_utf8_lossy(&b)),
                Ok(Err(e)) => prop_assert!(e.contains("fuzz.obj"), "message does not name the file: {}", e),
                Ok(Ok((brute, tree))) => prop_assert_eq!(brute, tree),
            }
        }
    }
}
