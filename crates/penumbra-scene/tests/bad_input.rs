//! Every bad input gives its own `Err`, naming the file (and line where there is one).

use penumbra_scene::{LightError, SceneError, load};
use std::path::PathBuf;

mod common;
use common::Dir;

const LIGHT: &str = "o light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nv 0 5 1\nf 1 2 3\nf 1 3 4\n";
const FLOOR: &str = "o floor\nv -5 0 -5\nv -5 0 5\nv 5 0 5\nf 5 6 7\n";

#[test]
fn missing_file() {
    let e = load(&PathBuf::from("/nonexistent/penumbra/scene.obj")).unwrap_err();
    assert!(matches!(e, SceneError::Io { .. }), "{e}");
    assert!(e.to_string().contains("/nonexistent/penumbra/scene.obj"));
}

#[test]
fn unsupported_extension() {
    let d = Dir::new("ext");
    let p = d.file("scene.txt", "hello");
    assert!(matches!(load(&p).unwrap_err(), SceneError::UnsupportedFile { .. }));
}

#[test]
fn obj_parse_error_names_the_line() {
    let d = Dir::new("parse");
    let p = d.file("s.obj", &format!("{LIGHT}{FLOOR}f 1 2 x\n"));
    let e = load(&p).unwrap_err();
    assert!(matches!(e, SceneError::ObjParse { line: 13, .. }), "{e}");
    assert!(e.to_string().contains("s.obj:13:"), "{e}");
}

#[test]
fn non_finite_coordinates() {
    let d = Dir::new("nan");
    for (bad, line) in [("nan", 9), ("inf", 9), ("-inf", 9)] {
        let p = d.file("s.obj", &format!("{LIGHT}o floor\nv {bad} 0 -5\nv -5 0 5\nv 5 0 5\nf 5 6 7\n"));
        let e = load(&p).unwrap_err();
        assert!(matches!(&e, SceneError::NonFinite { line: l, value, .. } if *l == line && value == bad), "{e}");
    }
}

#[test]
fn no_light() {
    let d = Dir::new("nolight");
    let p = d.file("s.obj", "v -5 0 -5\nv -5 0 5\nv 5 0 5\nf 1 2 3\n");
    assert!(matches!(load(&p).unwrap_err(), SceneError::NoLight { .. }));
}

#[test]
fn light_errors() {
    let d = Dir::new("light");
    // Not planar.
    let p = d.file("s.obj", &format!("o light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nv 0 6 1\nf 1 2 3\nf 1 3 4\n{FLOOR}"));
    assert!(matches!(load(&p).unwrap_err(), SceneError::Light { source: LightError::NotPlanar { .. }, .. }));
    // Not convex (an L-shape of three squares).
    let l = "o light\nv 0 5 0\nv 1 5 0\nv 2 5 0\nv 0 5 1\nv 1 5 1\nv 2 5 1\nv 0 5 2\nv 1 5 2\nf 1 4 5\nf 1 5 2\nf 2 5 6\nf 2 6 3\nf 4 7 8\nf 4 8 5\n";
    let floor = "o floor\nv -5 0 -5\nv -5 0 5\nv 5 0 5\nf 9 10 11\n";
    let p = d.file("s.obj", &format!("{l}{floor}"));
    assert!(
        matches!(load(&p).unwrap_err(), SceneError::Light { source: LightError::NotConvex { .. }, .. }),
        "{}",
        load(&p).unwrap_err()
    );
    // Zero area.
    let p = d.file(
        "s.obj",
        &format!("o light\nv 0 5 0\nv 1 5 0\nv 2 5 0\nf 1 2 3\n{}", "o floor\nv -5 0 -5\nv -5 0 5\nv 5 0 5\nf 4 5 6\n"),
    );
    assert!(matches!(load(&p).unwrap_err(), SceneError::Light { source: LightError::Degenerate { .. }, .. }));
    // Degenerate explicit lights in a manifest.
    let obj = d.file("f.obj", "v -5 0 -5\nv -5 0 5\nv 5 0 5\nf 1 2 3\n");
    let _ = obj;
    let m = d.file("m.toml", "obj = \"f.obj\"\n[light]\nvertices = [[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]\n");
    assert!(matches!(load(&m).unwrap_err(), SceneError::Light { source: LightError::Degenerate { .. }, .. }));
    let m = d.file("m.toml", "obj = \"f.obj\"\n[light]\nvertices = []\n");
    assert!(matches!(load(&m).unwrap_err(), SceneError::Light { source: LightError::Empty, .. }));
}

#[test]
fn faces_through_the_light_polygon() {
    let d = Dir::new("pierced");
    // Light: the unit square at y = 5 (emits down); floor at y = 0.
    let light = "o light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nv 0 5 1\nf 1 2 3\nf 1 3 4\n";
    let floor = "o floor\nv -5 0 -5\nv -5 0 5\nv 5 0 5\nf 5 6 7\n";
    let with = |fin: &str| d.file("s.obj", &format!("{light}{floor}o fin\n{fin}f 8 9 10\n"));
    // A vertical fin crossing y = 5 along x = 0.5, inside the square: rejected, naming the triangle.
    let p = with("v 0.5 4 0.2\nv 0.5 6 0.5\nv 0.5 4 0.8\n");
    let e = load(&p).unwrap_err();
    assert!(matches!(e, SceneError::Light { source: LightError::Pierced { face: 1, .. }, .. }), "{e}");
    assert!(e.to_string().contains("passes through the light polygon") && e.to_string().contains("0.5"), "{e}");
    // Crossing the light's plane outside the square, along its edge line x = 1,
    // or through one corner only: accepted.
    for fin in [
        "v 1.5 4 0.2\nv 1.5 6 0.5\nv 1.5 4 0.8\n",
        "v 1 4 0.2\nv 1 6 0.5\nv 1 4 0.8\n",
        "v 0.9 4 -0.1\nv 1.1 6 0.1\nv 1.2 4 0.0\n",
    ] {
        assert!(load(&with(fin)).is_ok(), "{fin}");
    }
    // Touching the inside of the square with one vertex from below: accepted.
    assert!(load(&with("v 0.5 5 0.5\nv 0.4 4 0.5\nv 0.6 4 0.5\n")).is_ok());
}

#[test]
fn empty_scene_and_dropped_triangles() {
    let d = Dir::new("empty");
    let p = d.file("s.obj", LIGHT);
    assert!(matches!(load(&p).unwrap_err(), SceneError::EmptyScene { .. }));
    // Only zero-area triangles besides the light.
    let p = d.file("s.obj", &format!("{LIGHT}o junk\nv 0 0 0\nv 1 0 0\nv 2 0 0\nf 5 6 7\n"));
    assert!(matches!(load(&p).unwrap_err(), SceneError::EmptyScene { .. }));
    // One good, two zero-area (collinear and repeated vertex): dropped and counted.
    let p = d.file("s.obj", &format!("{LIGHT}{FLOOR}v 0 0 0\nv 1 0 0\nv 2 0 0\nf 8 9 10\nf 8 8 9\n"));
    let s = load(&p).unwrap();
    assert_eq!((s.triangles.len(), s.dropped_triangles), (1, 2));
    assert!(s.warnings.iter().any(|w| w.contains("dropped 2")));
}

#[test]
fn manifest_errors() {
    let d = Dir::new("manifest");
    d.file("s.obj", &format!("{LIGHT}{FLOOR}"));
    for (text, needle) in [
        ("obj = \"s.obj\"\ncolour = 3\n", "unknown field"),
        ("obj = \"s.obj\"\nclasses = \"vee\"\n", "unknown event class"),
        ("obj = \"s.obj\"\nreceivers = \"some\"\n", "unknown receivers"),
        ("obj = \"s.obj\"\nweld = -1.0\n", "weld"),
        ("obj = \"s.obj\"\n[light]\nobject = \"light\"\nvertices = [[0.0, 0.0, 0.0]]\n", "not both"),
        ("obj = [\n", "line 1"),
    ] {
        let p = d.file("m.toml", text);
        let e = load(&p).unwrap_err();
        assert!(matches!(e, SceneError::Manifest { .. }), "{text}: {e}");
        assert!(e.to_string().contains(needle), "{text}: `{e}` lacks `{needle}`");
    }
    let p = d.file("m.toml", "obj = \"missing.obj\"\n");
    assert!(matches!(load(&p).unwrap_err(), SceneError::Io { .. }));
}
