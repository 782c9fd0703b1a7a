//! Lights from emissive MTL materials (`Ke`), their radiance, and the
//! errors around them.

use glam::DVec3;
use penumbra_scene::load;

mod common;
use common::Dir;

const MTL: &str = "newmtl white\nKd 0.8 0.8 0.8\nnewmtl lamp\nKd 1 1 1\nKe 2 3 4\nnewmtl lamp2\nKe 1 1 1\n";
/// A floor, a panel above it, and a square lamp (facing down) by material.
const OBJ: &str = "mtllib room.mtl\n\
o floor\nusemtl white\nv -5 0 -5\nv -5 0 5\nv 5 0 5\nv 5 0 -5\nf 1 2 3\nf 1 3 4\n\
o panel\nv -1 2 -1\nv -1 2 1\nv 1 2 1\nf 5 6 7\n\
o ceiling_lamp\nusemtl lamp\nv -0.5 4 -0.5\nv 0.5 4 -0.5\nv 0.5 4 0.5\nv -0.5 4 0.5\nf 8 9 10\nf 8 10 11\n";

fn sorted(vs: &[DVec3]) -> Vec<[f64; 3]> {
    let mut v: Vec<[f64; 3]> = vs.iter().map(|p| p.to_array()).collect();
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v
}

#[test]
fn an_emissive_material_is_the_light_with_its_radiance() {
    let d = Dir::new("ke");
    d.file("room.mtl", MTL);
    let obj = d.file("room.obj", OBJ);
    let s = load(&obj).unwrap();
    assert_eq!(s.light.vertices().len(), 4);
    assert_eq!(s.light.radiance(), 3.0, "the mean of Ke 2 3 4");
    assert_eq!(s.triangles.len(), 3, "the lamp's two triangles are not scene faces");
    // Input indices: the lamp's triangles (4 and 5 in the file) are counted.
    assert_eq!(s.source_faces, vec![0, 1, 2]);
    // The same light given by its vertices in a manifest: the same light and scene.
    let m = d.file(
        "room.toml",
        "obj = \"room.obj\"\n[light]\nvertices = [[-0.5, 4.0, -0.5], [0.5, 4.0, -0.5], [0.5, 4.0, 0.5], [-0.5, 4.0, 0.5]]\n",
    );
    let t = load(&m).unwrap();
    assert_eq!(sorted(t.light.vertices()), sorted(s.light.vertices()));
    // Given by vertices, the lamp's own faces stay in the scene, unless the
    // manifest names the object; named, they are the light again.
    let named = d.file("named.toml", "obj = \"room.obj\"\n[light]\nobject = \"ceiling_lamp\"\nradiance = 7.5\n");
    let u = load(&named).unwrap();
    assert_eq!(sorted(u.light.vertices()), sorted(s.light.vertices()));
    assert_eq!(u.triangles.len(), 3);
    assert_eq!(u.light.radiance(), 7.5, "the manifest's radiance wins over Ke");
}

#[test]
fn each_emissive_object_is_a_light_as_a_manifest_gives_it() {
    let d = Dir::new("two");
    d.file("room.mtl", MTL);
    // A second lamp (a triangle facing down, Ke 1 1 1), and a third made of
    // two separate triangles in one object: two lights.
    let two = format!(
        "{OBJ}o second_lamp\nusemtl lamp2\nv 3 4 3\nv 4 4 3\nv 4 4 4\nf 12 13 14\n\
         o strip\nusemtl lamp2\nv -3 4 -3\nv -2 4 -3\nv -2 4 -2\nv -3 4.5 3\nv -2 4.5 3\nv -2 4.5 4\nf 15 16 17\nf 18 19 20\n"
    );
    let obj = d.file("room.obj", &two);
    let s = load(&obj).unwrap();
    assert_eq!(s.lights.len(), 4);
    assert_eq!(s.light_names[0], "light `ceiling_lamp` (line 15)");
    assert_eq!(s.light_names[1], "light `second_lamp` (line 23)");
    // Two separate polygons under one name: each says which it is.
    assert_eq!(s.light_names[2], "light `strip` (line 29), polygon 1 of 2");
    assert_eq!(s.light_names[3], "light `strip` (line 29), polygon 2 of 2");
    assert_eq!(s.lights.iter().map(|l| l.radiance()).collect::<Vec<_>>(), [3.0, 1.0, 1.0, 1.0]);
    assert_eq!(s.lights.iter().map(|l| l.vertices().len()).collect::<Vec<_>>(), [4, 3, 3, 3]);
    assert_eq!(s.light, s.lights[0]);
    assert_eq!(s.triangles.len(), 3, "no emissive face is scene geometry");
    // The same lights from a manifest, by vertices and radiance.
    let verts = |l: &penumbra_scene::Light| {
        l.vertices().iter().map(|p| format!("[{:?}, {:?}, {:?}]", p.x, p.y, p.z)).collect::<Vec<_>>().join(", ")
    };
    let mut m = String::from("obj = \"room.obj\"\n");
    for l in &s.lights {
        m.push_str(&format!("[[light]]\nvertices = [{}]\nradiance = {:?}\n", verts(l), l.radiance()));
    }
    let t = load(&d.file("m.toml", &m)).unwrap();
    assert_eq!(t.lights, s.lights);
    assert_eq!(t.light_names[1], "manifest light 1");
    // And by object: the same lights, in the manifest's order.
    let named = d.file(
        "n.toml",
        "obj = \"room.obj\"\n[[light]]\nobject = \"second_lamp\"\n[[light]]\nobject = \"ceiling_lamp\"\nradiance = 3\n",
    );
    let u = load(&named).unwrap();
    assert_eq!(u.lights, vec![s.lights[1].clone(), s.lights[0].clone()]);
    assert_eq!(u.triangles.len(), 5, "the strip, not named, stays geometry");
    // A light object that is not one convex polygon names itself and its line.
    let bent = format!("{OBJ}o light_bent\nv 6 4 6\nv 7 4 6\nv 7 5 7\nv 6 4 7\nf 12 13 14\nf 12 14 15\n");
    let e = load(&d.file("bent.obj", &bent)).unwrap_err().to_string();
    assert!(e.contains("bent.obj: light `light_bent` (line 23): the light is not planar"), "{e}");
}

#[test]
fn a_missing_material_library_is_no_materials() {
    let d = Dir::new("missing");
    let text =
        format!("mtllib nowhere.mtl\n{}", OBJ.replace("o ceiling_lamp", "o light").replace("mtllib room.mtl\n", ""));
    let obj = d.file("room.obj", &text);
    let s = load(&obj).unwrap();
    assert_eq!(s.light.vertices().len(), 4);
    assert_eq!(s.light.radiance(), 1.0);
}

#[test]
fn a_bad_radiance_is_refused() {
    let d = Dir::new("rad");
    d.file("room.mtl", MTL);
    d.file("room.obj", OBJ);
    for bad in ["-1.0", "0.0", "nan"] {
        let m =
            d.file("r.toml", &format!("obj = \"room.obj\"\n[light]\nobject = \"ceiling_lamp\"\nradiance = {bad}\n"));
        let e = load(&m);
        assert!(e.is_err(), "radiance {bad} accepted");
    }
}

/// Exporters write a bare `usemtl` (no name): it carries no geometry, so the
/// file loads, with a warning naming the line; so do unknown statements,
/// smoothing groups, unnamed groups and a missing material library.
#[test]
fn a_bare_usemtl_and_unknown_statements_do_not_stop_a_load() {
    let d = Dir::new("bare");
    let obj =
        d.file("bare.obj", "v 0 0 0\nv 1 0 0\nv 0 0 1\nusemtl\nf 1 3 2\no light\nv 0 2 0\nv 0 2 1\nv 1 2 0\nf 4 5 6\n");
    let s = load(&obj).unwrap();
    assert_eq!((s.triangles.len(), s.light.vertices().len()), (1, 3));
    assert!(s.warnings.iter().any(|w| w.contains("line 4") && w.contains("usemtl")), "{:?}", s.warnings);
    let obj = d.file(
        "misc.obj",
        "mtllib nothere.mtl\nmtllib\ns off\nvp 0.1 0.2\ng\nv 0 0 0\nv 1 0 0\nv 0 0 1\ns 1\nf 1 3 2\ncurv 0 1 1 2\n\
         usemtl \t \no light\nv 0 2 0\nv 0 2 1\nv 1 2 0\nf 4 5 6\n",
    );
    let s = load(&obj).unwrap();
    assert_eq!((s.triangles.len(), s.light.vertices().len()), (1, 3));
    assert_eq!(s.warnings.iter().filter(|w| w.contains("line without a name")).count(), 2, "{:?}", s.warnings);
    // Statements penumbra does not use: one warning each, naming the first line.
    for (kw, line) in [("`s`", "line 3"), ("`vp`", "line 4"), ("`g (without a name)`", "line 5"), ("`curv`", "line 11")]
    {
        let w: Vec<&String> = s.warnings.iter().filter(|w| w.contains(kw)).collect();
        assert!(w.len() == 1 && w[0].contains(line), "{kw}: {:?}", s.warnings);
    }
}

/// Float noise far below a scene's resolution (`1e-17` in a unit-scale file)
/// is set to 0 with a warning; a scene whose scale itself is below the exact
/// range is still refused, naming the line.
#[test]
fn coordinates_far_below_the_resolution_become_zero() {
    let d = Dir::new("tiny");
    let obj = d.file(
        "noise.obj",
        "v -5 0 -5\nv -5 1e-17 5\nv 5 0 5\nf 1 2 3\no light\nv 0 2 0\nv 0 2 1\nv 1 2.0000000000000000001e0 -3e-20\nf 4 5 6\n",
    );
    let s = load(&obj).unwrap();
    assert_eq!(s.triangles.len(), 1);
    assert!(s.vertices.iter().all(|p| p.y == 0.0 || p.y == 2.0), "{:?}", s.vertices);
    assert!(s.vertices.iter().all(|p| p.z.abs() == 0.0 || p.z.abs() >= 1.0));
    let w: Vec<&String> = s.warnings.iter().filter(|w| w.contains("below 2^-33")).collect();
    assert!(w.len() == 1 && w[0].contains("2 coordinate") && w[0].contains("line 2"), "{:?}", s.warnings);
    // A whole scene at 1e-12 scale: out of range, with the line.
    let obj = d.file(
        "small.obj",
        "v 0 0 0\nv 1e-12 0 0\nv 0 0 1e-12\nf 1 3 2\no light\nv 0 2e-12 0\nv 0 2e-12 1e-12\nv 1e-12 2e-12 0\nf 4 5 6\n",
    );
    let e = load(&obj).unwrap_err().to_string();
    assert!(e.contains("small.obj") && e.contains(":2"), "{e}");
}

/// A polygon with a vertex on one of its sides (a T-junction vertex, common
/// in architectural models) is triangulated without flat triangles, so the
/// faces beside it stay connected: no crack, no extra boundary edges.
#[test]
fn polygons_with_collinear_vertices_keep_their_connectivity() {
    let d = Dir::new("tjunction");
    // A 2 × 1 floor pentagon with a vertex at (1, 1) on its top side, listed
    // from (0, 1) so that the fan from its first vertex would have the flat
    // triangle (0,1)-(2,1)-(1,1); two unit quads on top share (1, 1).
    let obj = d.file(
        "floor.obj",
        "v 0 0 1\nv 0 0 0\nv 2 0 0\nv 2 0 1\nv 1 0 1\nv 0 0 2\nv 1 0 2\nv 2 0 2\n\
         f 1 2 3 4 5\nf 1 5 7 6\nf 5 4 8 7\n\
         o light\nv 0 3 0\nv 0 3 1\nv 1 3 0\nf 9 10 11\n",
    );
    let s = load(&obj).unwrap();
    assert_eq!(s.triangles.len(), 3 + 2 + 2, "the pentagon keeps three triangles");
    for t in 0..s.triangles.len() as u32 {
        let [a, b, c] = s.triangle(t);
        assert!((b - a).cross(c - a).length() > 0.0, "flat triangle {t}");
    }
    let boundary = s.adjacency.edges.iter().filter(|e| e.faces.len() == 1).count();
    assert_eq!(boundary, 7, "only the outline of the floor is open");
    // The same floor as triangles already split at (1, 1) gives the same count.
    let tri = d.file(
        "tri.obj",
        "v 0 0 1\nv 0 0 0\nv 2 0 0\nv 2 0 1\nv 1 0 1\nv 0 0 2\nv 1 0 2\nv 2 0 2\n\
         f 1 2 5\nf 2 3 5\nf 3 4 5\nf 1 5 7 6\nf 5 4 8 7\n\
         o light\nv 0 3 0\nv 0 3 1\nv 1 3 0\nf 9 10 11\n",
    );
    let t = load(&tri).unwrap();
    assert_eq!(t.adjacency.edges.iter().filter(|e| e.faces.len() == 1).count(), 7);
    assert_eq!(
        s.silhouette.iter().filter(|x| **x).count(),
        t.silhouette.iter().filter(|x| **x).count(),
        "the same silhouette edges"
    );
}

/// Line ends, a byte-order mark, tabs and the `v/vt/vn` face forms as
/// exporters write them.
#[test]
fn crlf_bom_tabs_and_face_forms_load() {
    let d = Dir::new("forms");
    let text = "\u{FEFF}v\t-5 0 -5\r\nv -5 0 5\r\nv 5 0 5\r\nvt 0 0\r\nvt 1 0\r\nvt 1 1\r\nvn 0 1 0\r\n\
                f 1/1/1 2/2/1 3/3/1\r\nf -3//1 -1//1 -2//1\r\no light\r\nv 0 2 0\r\nv 0 2 1\r\nv 1 2 0\r\nf 4 5 6\r\n";
    let obj = d.file("forms.obj", text);
    let s = load(&obj).unwrap();
    assert_eq!(s.triangles.len(), 2, "both faces, the second by negative indices");
    assert_eq!(s.light.vertices().len(), 3);
    assert_eq!(s.vertices.len(), 3, "the two faces share their vertices");
}
