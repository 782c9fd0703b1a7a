//! Input hardening: mutated OBJ and manifest bytes never panic the loader; they
//! give `Ok` or a clear `Err`. Plus the named nasty inputs.

use penumbra_scene::{SceneError, check_manifest, load_obj_bytes};
use proptest::prelude::*;
use std::path::Path;

const GOOD: &str = "# a box over a floor under a light\no light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nv 0 5 1\nf 1 3 2\nf 1 4 3\n\
o floor\nv -5 0 -5\nv -5 0 5\nv 5 0 5\nv 5 0 -5\nf 5 6 7\nf 5 7 8\n\
o box\nv 0 1 0\nv 1 1 0\nv 1 2 0\nv 0 2 0\nf 9 10 11 12\nf -4 -1 -2\n";

const MANIFEST: &str = "obj = \"s.obj\"\nname = \"x\"\nclasses = [\"ve\", \"ev\"]\nreceivers = \"facing\"\nweld = 1e-9\nlight_plane_tolerance = 1e-5\n[light]\nvertices = [[-0.369858, 4.985501, -0.423457], [0.630143, 4.997847, -0.423457], [0.630143, 5.021303, 0.576543], [-0.369858, 5.008958, 0.576543]]\n";

/// The exporter dialects of the repository's OBJ corpus (`tests/obj/`): bare
/// `usemtl`, smoothing groups, negative indices, `v/vt/vn` forms, float
/// noise, CRLF, a byte-order mark and tabs, a T-junction polygon, a tilted
/// light printed with six decimals.
const CORPUS: &[&str] = &[
    include_str!("../../../tests/obj/bare_usemtl.obj"),
    include_str!("../../../tests/obj/smoothing.obj"),
    include_str!("../../../tests/obj/negative_indices.obj"),
    include_str!("../../../tests/obj/vt_vn.obj"),
    include_str!("../../../tests/obj/tiny_coordinates.obj"),
    include_str!("../../../tests/obj/crlf.obj"),
    include_str!("../../../tests/obj/bom_tabs.obj"),
    include_str!("../../../tests/obj/t_junction.obj"),
    include_str!("../../../tests/obj/tilted_light.obj"),
];

const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "0",
    "-1",
    "-99",
    "99999999999999999999",
    "1e308",
    "1e-320",
    "f",
    "v",
    "o",
    "g",
    "light",
    "/",
    "//",
    "1/2/3",
    "\n",
    " ",
    "#",
    "\u{0}",
    "é",
    "\r\n",
    "-0",
    "0x10",
    "1e400",
];

/// A mutation: (position fraction, kind, token index).
fn mutate(base: &str, muts: &[(f64, u8, usize)]) -> Vec<u8> {
    let mut b = base.as_bytes().to_vec();
    for &(at, kind, tok) in muts {
        let i = ((b.len() as f64) * at) as usize;
        let i = i.min(b.len());
        match kind % 4 {
            0 => b.splice(i..i, TOKENS[tok % TOKENS.len()].bytes()).for_each(drop),
            1 => {
                if i < b.len() {
                    b.remove(i);
                }
            }
            2 => b.truncate(i),
            _ => {
                if i < b.len() {
                    b[i] = b[i].wrapping_add(tok as u8 | 1);
                }
            }
        }
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: penumbra_geom::testing::cases(3000), ..ProptestConfig::default() })]

    #[test]
    fn mutated_obj_never_panics(muts in prop::collection::vec((0.0f64..1.0, any::<u8>(), any::<usize>()), 1..6)) {
        let bytes = mutate(GOOD, &muts);
        let r = std::panic::catch_unwind(|| load_obj_bytes(Path::new("fuzz.obj"), &bytes).map(|s| s.triangles.len()));
        prop_assert!(r.is_ok(), "the loader panicked on {:?}", String::from_utf8_lossy(&bytes));
        if let Ok(Err(e)) = r {
            prop_assert!(e.to_string().contains("fuzz.obj"), "message does not name the file: {e}");
        }
    }

    #[test]
    fn mutated_corpus_never_panics(
        which in 0..CORPUS.len(),
        muts in prop::collection::vec((0.0f64..1.0, any::<u8>(), any::<usize>()), 1..6),
    ) {
        let bytes = mutate(CORPUS[which], &muts);
        let r = std::panic::catch_unwind(|| load_obj_bytes(Path::new("fuzz.obj"), &bytes).map(|s| s.triangles.len()));
        prop_assert!(r.is_ok(), "the loader panicked on {:?}", String::from_utf8_lossy(&bytes));
        if let Ok(Err(e)) = r {
            prop_assert!(e.to_string().contains("fuzz.obj"), "message does not name the file: {e}");
        }
    }

    #[test]
    fn mutated_manifest_never_panics(muts in prop::collection::vec((0.0f64..1.0, any::<u8>(), any::<usize>()), 1..6)) {
        let bytes = mutate(MANIFEST, &muts);
        let text = String::from_utf8_lossy(&bytes).to_string();
        let r = std::panic::catch_unwind(|| check_manifest(Path::new("fuzz.toml"), &text));
        prop_assert!(r.is_ok(), "the manifest parser panicked on {text:?}");
        if let Ok(Err(e)) = r {
            prop_assert!(e.to_string().contains("fuzz.toml"), "message does not name the file: {e}");
        }
    }
}

#[test]
fn the_unmutated_inputs_load() {
    let s = load_obj_bytes(Path::new("good.obj"), GOOD.as_bytes()).unwrap();
    assert_eq!(s.triangles.len(), 5);
    check_manifest(Path::new("m.toml"), MANIFEST).unwrap();
    for (k, text) in CORPUS.iter().enumerate() {
        load_obj_bytes(Path::new("corpus.obj"), text.as_bytes()).unwrap_or_else(|e| panic!("corpus file {k}: {e}"));
    }
}

#[test]
fn huge_and_negative_indices() {
    let e = load_obj_bytes(Path::new("h.obj"), b"o light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nf 1 2 4294967297\n").unwrap_err();
    assert!(matches!(e, SceneError::ObjParse { line: 5, .. }), "{e}");
    let e = load_obj_bytes(Path::new("h.obj"), b"o light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nf -1 -2 -4\n").unwrap_err();
    assert!(matches!(e, SceneError::ObjParse { line: 5, .. }), "{e}");
    // Texture and normal indices are checked as vertex indices are (a relative
    // one beyond the list made tobj overflow).
    for face in ["f 1/-2 2/1 3/1", "f 1//3 2//1 3//1", "f 1/1/x 2 3"] {
        let text = format!("o light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nvt 0 0\nvn 0 1 0\n{face}\n");
        let e = load_obj_bytes(Path::new("h.obj"), text.as_bytes()).unwrap_err();
        assert!(matches!(e, SceneError::ObjParse { line: 7, .. }), "{face}: {e}");
        assert!(e.to_string().contains("h.obj:7:") && e.to_string().contains("index"), "{e}");
    }
}

#[test]
fn empty_groups_and_empty_files() {
    let e = load_obj_bytes(Path::new("e.obj"), b"o light\no floor\nv 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n").unwrap_err();
    assert!(matches!(e, SceneError::NoLight { .. }), "{e}");
    let e = load_obj_bytes(Path::new("e.obj"), b"").unwrap_err();
    assert!(matches!(e, SceneError::NoLight { .. }), "{e}");
}

#[test]
fn light_with_zero_area() {
    let e = load_obj_bytes(
        Path::new("z.obj"),
        b"o light\nv 0 5 0\nv 1 5 0\nv 2 5 0\nf 1 2 3\no f\nv 0 0 0\nv 1 0 0\nv 0 0 1\nf 4 5 6\n",
    )
    .unwrap_err();
    assert!(matches!(e, SceneError::Light { .. }), "{e}");
}

#[test]
fn ten_million_face_header_with_a_truncated_body() {
    let mut text = String::from("# 10000000 faces follow\no light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nf 1 2 3\no big\n");
    for i in 0..1000 {
        text.push_str(&format!("v {i} 0 0\n"));
    }
    text.push_str("f 5 6 7\nf 8 9 1");
    text.push_str("0\nf 11 12"); // the body stops in the middle of a face
    let e = load_obj_bytes(Path::new("t.obj"), text.as_bytes()).unwrap_err();
    assert!(matches!(e, SceneError::ObjParse { .. }), "{e}");
    assert!(e.to_string().contains("t.obj:1010:"), "{e}");
}
