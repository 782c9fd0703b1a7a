//! The `penumbra` binary: output files, and a clear message and a distinct
//! non-zero exit code for each kind of error.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn penumbra(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_penumbra")).args(args).current_dir(root()).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("penumbra-cli-{}-{name}", std::process::id()))
}

#[test]
fn run_writes_json_and_curves() {
    let (json, curves) = (tmp("r.json"), tmp("c.obj"));
    let (code, out, err) = penumbra(&[
        "run",
        "scenes/tiny/box.toml",
        "--json",
        json.to_str().unwrap(),
        "--curves",
        curves.to_str().unwrap(),
        "--threads",
        "2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("VE") && out.contains("faces_intersected"), "{out}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for k in ["name", "triangles", "dropped_triangles", "light_vertices", "silhouette_edges"] {
        assert!(v["scene"].get(k).is_some(), "scene.{k}");
    }
    for k in ["name", "params", "build_seconds", "memory_bytes"] {
        assert!(v["accel"].get(k).is_some(), "accel.{k}");
    }
    assert_eq!(v["predicates"], "fast");
    assert_eq!(v["threads"], 2);
    for class in ["VE", "EV"] {
        let c = &v["classes"][class];
        for k in ["events", "curves", "faces_intersected", "faces_tested", "pyramid_faces", "seconds", "skipped"] {
            assert!(c.get(k).is_some(), "classes.{class}.{k}");
        }
        assert!(c["pyramid_faces"].is_null());
    }
    assert_eq!(v["classes"]["VE"]["curves"], 16);
    let obj = std::fs::read_to_string(&curves).unwrap();
    assert_eq!(obj.lines().filter(|l| l.starts_with("l ")).count(), 32);
    // Each curve names its event and its receiving face in the input file.
    assert_eq!(obj.lines().filter(|l| l.starts_with("# curve ") && l.contains("source_face")).count(), 32);
    assert_eq!(obj.lines().filter(|l| l.starts_with("v ")).count(), 64);
    // The default structure is the refined 6-DOP BVH, and it gives brute
    // force's counts and curves.
    assert_eq!(v["accel"]["name"], "kdop");
    assert!(v["accel"]["params"].as_str().unwrap().contains("refine=wedge"), "{}", v["accel"]);
    let (bjson, bcurves) = (tmp("b.json"), tmp("b.obj"));
    let (code, _, err) = penumbra(&[
        "run",
        "scenes/tiny/box.toml",
        "--accel",
        "brute",
        "--json",
        bjson.to_str().unwrap(),
        "--curves",
        bcurves.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let b: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&bjson).unwrap()).unwrap();
    assert_eq!(b["accel"]["name"], "brute");
    let classes = v["classes"].as_object().unwrap();
    assert_eq!(classes.len(), b["classes"].as_object().unwrap().len());
    for (class, c) in classes {
        for k in ["events", "curves", "faces_intersected"] {
            assert_eq!(c[k], b["classes"][class][k], "{class}.{k}");
        }
    }
    assert_eq!(std::fs::read_to_string(&bcurves).unwrap(), obj);
    assert!(v["scene"]["warnings"].as_array().unwrap().is_empty());
    assert_eq!(v["reach"], "whole");
    for f in [json, curves, bjson, bcurves] {
        let _ = std::fs::remove_file(f);
    }
}

/// `--reach visible` on the interior, every structure: the report says so,
/// the structures agree on events and curves (their faces met within the
/// shells may differ), and the curves are the whole wedges' to rounding.
#[test]
fn visible_reach_runs_every_structure_and_reports_itself() {
    let (json, curves, whole) = (tmp("reach.json"), tmp("reach.json.curves.json"), tmp("whole.curves.json"));
    let (code, out, err) = penumbra(&[
        "run",
        "scenes/interior.toml",
        "--classes",
        "ve,ev",
        "--accel",
        "all",
        "--reach",
        "visible",
        "--json",
        json.to_str().unwrap(),
        "--curves",
        curves.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.contains("DISAGREEMENT"), "{out}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let first = v.as_array().map_or(&v, |a| &a[0]);
    assert_eq!(first["reach"], "visible", "{first}");
    let (code, _, err) =
        penumbra(&["run", "scenes/interior.toml", "--classes", "ve,ev", "--curves", whole.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let list = |p: &PathBuf| -> Vec<serde_json::Value> {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        v["curves"].as_array().unwrap().clone()
    };
    let (a, b) = (list(&curves), list(&whole));
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 10_000, "{}", a.len());
    for (x, y) in a.iter().zip(&b) {
        for k in ["class", "event", "face", "generators"] {
            assert_eq!(x[k], y[k], "{k}");
        }
    }
    let (code, _, err) = penumbra(&["run", "scenes/tiny/box.toml", "--reach", "far"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--reach") && err.contains("visible"), "{err}");
    for f in [json, curves, whole] {
        let _ = std::fs::remove_file(f);
    }
}

#[test]
fn errors_have_messages_and_distinct_exit_codes() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let w = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let light = "o light\nv 0 5 0\nv 1 5 0\nv 1 5 1\nf 1 2 3\n";
    let cases: Vec<(Vec<String>, i32, &str)> = vec![
        (vec!["run".into(), "/nonexistent/x.obj".into()], 3, "cannot read"),
        (vec!["run".into(), w("p.obj", &format!("{light}f 1 2\n"))], 4, "p.obj:6:"),
        (vec!["run".into(), w("n.obj", "v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n")], 5, "no light"),
        (vec!["run".into(), w("c.obj", &format!("{light}o f\nv nan 0 0\n"))], 6, "non-finite"),
        (vec!["run".into(), w("e.obj", light)], 6, "empty scene"),
        // A light 0.01 off planar: beyond the default tolerance, with how far.
        (
            vec![
                "run".into(),
                w(
                    "t.obj",
                    "o light\nv 0 5 0\nv 1 5 0\nv 1 5.01 1\nv 0 5 1\nf 1 2 3 4\no f\nv 0 0 0\nv 1 0 0\nv 0 0 1\nf 5 7 6\n",
                ),
            ],
            5,
            "t.obj: light `light` (line 1): the light is not planar: vertex",
        ),
        (
            vec!["run".into(), w("v.obj", &format!("{light}vt 0 0\no f\nv 0 0 0\nv 1 0 0\nv 0 0 1\nf 4/2 5/1 6/1\n"))],
            4,
            "v.obj:11: texture index 2 out of range",
        ),
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--predicates".into(), "slow".into()],
            2,
            "invalid value 'slow' for '--predicates <PREDICATES>' [possible values: fast, exact]",
        ),
        (vec!["run".into(), "scenes/tiny/box.toml".into(), "--accel".into(), "kd".into()], 2, "unknown accelerator"),
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--accel".into(), "kdop:refine=volume".into()],
            2,
            "refine must be 0, 1 or wedge, got `volume`",
        ),
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--classes".into(), "vv".into()],
            2,
            "invalid value 'vv' for '--classes",
        ),
        // The library's unfiltered floating-point baseline is not a CLI mode.
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--predicates".into(), "unfiltered-f64".into()],
            2,
            "invalid value 'unfiltered-f64'",
        ),
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--classes".into(), "ve,all".into()],
            2,
            "`auto` and `all` stand alone",
        ),
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--receivers".into(), "some".into()],
            2,
            "[possible values: facing, all, visible]",
        ),
        (vec!["run".into(), "scenes/tiny/box.toml".into(), "--threads".into(), "0".into()], 2, "at least 1"),
        (vec!["run".into(), "scenes/tiny/box.toml".into(), "--max-memory".into(), "4X".into()], 2, "invalid size `4X`"),
        // Below what the process holds at the start: stopped at once, the
        // phase named.
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--max-memory".into(), "1M".into()],
            10,
            "passed --max-memory 1.0 MiB during loading the scene",
        ),
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--json".into(), "/nonexistent/dir/r.json".into()],
            8,
            "cannot write",
        ),
    ];
    for (args, code, needle) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let (c, _, err) = penumbra(&a);
        assert_eq!(c, code, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: `{err}` lacks `{needle}`");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one-line message expected: {err}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// `--curves F.json` lists the curves with their generators, input face and
/// object; the curves OBJ and the mesh OBJ name the objects too.
#[test]
fn curves_and_meshes_name_the_input_faces_and_objects() {
    let (json, obj, mesh) = (tmp("n.json"), tmp("n.obj"), tmp("n-mesh.obj"));
    let (code, _, err) = penumbra(&[
        "run",
        "tests/obj/t_junction.obj",
        "--classes",
        "ve,ev",
        "--curves",
        json.to_str().unwrap(),
        "--mesh",
        mesh.to_str().unwrap(),
        "--shading",
        "none",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let curves = v["curves"].as_array().unwrap();
    // The hand-derived counts of the corpus test: 16 VE and 16 EV curves,
    // all on the floor's pentagon (input triangles 2, 3 or 4: the light's two
    // come first), under the box.
    assert_eq!(curves.len(), 32);
    for c in curves {
        assert_eq!(c["object"], "floor", "{c}");
        assert!((2..=4).contains(&c["source_face"].as_u64().unwrap()), "{c}");
        assert!(c["points"].as_array().unwrap().len() == 2 && c["arc"].is_null(), "{c}");
        let class = c["class"].as_str().unwrap();
        let g = &c["generators"][class.to_ascii_lowercase()];
        assert!(g.is_object(), "{c}");
        // A curve lies on its face: y = 0 at both ends (to rounding: the
        // points are computed in floating point).
        for p in c["points"].as_array().unwrap() {
            assert!(p[1].as_f64().unwrap().abs() < 1e-12, "{c}");
        }
    }
    assert_eq!(curves.iter().filter(|c| c["class"] == "VE").count(), 16);
    let (code, _, err) =
        penumbra(&["run", "tests/obj/t_junction.obj", "--classes", "ve,ev", "--curves", obj.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("# curve ") && l.ends_with("object floor")).count(), 32);
    let m = std::fs::read_to_string(&mesh).unwrap();
    let groups: Vec<&str> = m.lines().filter(|l| l.starts_with("g ")).collect();
    assert_eq!(groups, ["g floor", "g box"], "one group line per run of an object's triangles");
    // The PLY header says which input faces each object holds: the light's two
    // triangles are 0 and 1, the floor's pentagon and quads 2-8, the box 9-20.
    let ply = tmp("n.ply");
    let (code, _, err) =
        penumbra(&["run", "tests/obj/t_junction.obj", "--classes", "ve", "--mesh", ply.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (header, _) = ply_header(&std::fs::read(&ply).unwrap());
    assert!(header.contains(&"comment object floor source_faces 2-8".to_string()), "{header:?}");
    assert!(header.contains(&"comment object box source_faces 9-20".to_string()), "{header:?}");
    for f in [json, obj, mesh, ply] {
        let _ = std::fs::remove_file(f);
    }
}

/// The header of a PLY file and the offset of its body.
fn ply_header(bytes: &[u8]) -> (Vec<String>, usize) {
    let end = bytes.windows(11).position(|w| w == b"end_header\n").expect("a PLY header") + 11;
    (String::from_utf8_lossy(&bytes[..end]).lines().map(String::from).collect(), end)
}

#[test]
fn mesh_and_image_outputs() {
    let (ply, png, obj, ascii) = (tmp("m.ply"), tmp("m.png"), tmp("m.obj"), tmp("a.ply"));
    let (code, out, err) = penumbra(&[
        "run",
        "scenes/cornell_box.toml",
        "--classes",
        "all",
        "--mesh",
        ply.to_str().unwrap(),
        "--image",
        png.to_str().unwrap(),
        "--image-curves",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("mesh:") && out.contains("vertices"), "{out}");
    // Binary PLY: the documented schema, and a body of exactly the declared size.
    let bytes = std::fs::read(&ply).unwrap();
    let (header, body) = ply_header(&bytes);
    assert_eq!(header[1], "format binary_little_endian 1.0");
    let count = |what: &str| {
        header.iter().find_map(|l| l.strip_prefix(&format!("element {what} "))).unwrap().parse::<usize>().unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    for p in ["double x", "double y", "double z", "double irradiance", "uchar red", "uchar green", "uchar blue"] {
        assert!(header.contains(&format!("property {p}")), "{p}");
    }
    assert!(header.contains(&"property list uchar int vertex_indices".to_string()));
    assert!(header.contains(&"property int source_face".to_string()));
    assert!(header.contains(&"property uchar region".to_string()));
    assert_eq!(bytes.len() - body, nv * (4 * 8 + 3) + nf * (1 + 3 * 4 + 4 + 1));
    // Faces: indices in range, source faces in range of the 34-triangle
    // input (light triangles included), regions 0..=2, every input triangle
    // but the light's named at least once.
    let mut sources = std::collections::BTreeSet::new();
    let mut regions = [0usize; 3];
    let mut at = body + nv * 35;
    for _ in 0..nf {
        assert_eq!(bytes[at], 3);
        for k in 0..3 {
            let i = i32::from_le_bytes(bytes[at + 1 + 4 * k..at + 5 + 4 * k].try_into().unwrap());
            assert!((0..nv as i32).contains(&i));
        }
        sources.insert(i32::from_le_bytes(bytes[at + 13..at + 17].try_into().unwrap()));
        regions[bytes[at + 17] as usize] += 1;
        at += 18;
    }
    assert!(regions.iter().all(|&r| r > 0), "umbra, penumbra and lit all present: {regions:?}");
    let obj_tris = std::fs::read_to_string(root().join("scenes/cornell_box.obj"))
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("f "))
        .map(|l| l.split_whitespace().count() - 3)
        .sum::<usize>();
    assert!(sources.len() < obj_tris && sources.len() >= obj_tris - 2, "{} of {obj_tris}", sources.len());
    assert!(*sources.iter().next_back().unwrap() < obj_tris as i32);
    // PNG: the signature and the default 960 × 720 size.
    let img = std::fs::read(&png).unwrap();
    assert_eq!(&img[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(img[16..20].try_into().unwrap()), 960);
    assert_eq!(u32::from_be_bytes(img[20..24].try_into().unwrap()), 720);

    // ASCII PLY and OBJ agree with the binary one on the counts.
    let (code, _, err) = penumbra(&[
        "run",
        "scenes/cornell_box.toml",
        "--classes",
        "all",
        "--mesh",
        ascii.to_str().unwrap(),
        "--mesh-format",
        "ascii",
    ]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&ascii).unwrap();
    let (header, _) = ply_header(text.as_bytes());
    assert_eq!(header[1], "format ascii 1.0");
    assert_eq!(text.lines().count(), header.len() + nv + nf);
    let (code, _, err) =
        penumbra(&["run", "scenes/cornell_box.toml", "--classes", "all", "--mesh", obj.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&obj).unwrap();
    assert_eq!(text.lines().filter(|l| l.starts_with("v ") && l.split_whitespace().count() == 7).count(), nv);
    assert_eq!(text.lines().filter(|l| l.starts_with("f ")).count(), nf);
    for p in [ply, png, obj, ascii] {
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn mesh_flag_errors_leave_no_file() {
    let cases: [(&[&str], i32, &str); 7] = [
        (&["--mesh", "OUT.stl"], 2, "--mesh: expected a .ply or .obj file"),
        (&["--image", "OUT.jpg"], 2, "--image: expected a .png file"),
        (&["--mesh", "OUT.ply", "--shading", "mc:0"], 2, "mc:N"),
        (&["--mesh", "OUT.ply", "--shading", "fast"], 2, "--shading"),
        (&["--mesh", "OUT.ply", "--max-edge=-1"], 2, "--max-edge"),
        (&["--mesh", "OUT.ply", "--min-angle", "45"], 2, "--min-angle"),
        (&["--mesh", "OUT.ply", "--mesh-format", "text"], 2, "text"),
    ];
    for (k, (flags, want, msg)) in cases.iter().enumerate() {
        let out = tmp(&format!("bad{k}"));
        let args: Vec<String> = flags.iter().map(|f| f.replace("OUT", out.to_str().unwrap())).collect();
        let mut all = vec!["run", "scenes/tiny/box.toml"];
        all.extend(args.iter().map(String::as_str));
        let (code, _, err) = penumbra(&all);
        assert_eq!(code, *want, "{flags:?}: {err}");
        assert!(err.contains(msg), "{flags:?}: {err}");
        for ext in ["stl", "jpg", "ply", "png"] {
            assert!(!out.with_extension(ext).exists() && !out.exists(), "{flags:?} left a file");
        }
    }
    // A segment light has no area to shade with: a clear error, no file.
    let dir = tmp("seg");
    std::fs::create_dir_all(&dir).unwrap();
    let manifest = dir.join("seg.toml");
    let obj = root().join("scenes/tiny/touch.obj");
    std::fs::write(&manifest, format!("obj = {:?}\n[light]\nvertices = [[0.0, 4.0, 0.0], [1.0, 4.0, 0.0]]\n", obj))
        .unwrap();
    let ply = dir.join("m.ply");
    let (code, _, err) = penumbra(&["run", manifest.to_str().unwrap(), "--mesh", ply.to_str().unwrap()]);
    assert_eq!(code, 7, "{err}");
    assert!(err.contains("segment"), "{err}");
    assert!(!ply.exists());
    // Unshaded, the same scene meshes.
    let (code, _, err) =
        penumbra(&["run", manifest.to_str().unwrap(), "--mesh", ply.to_str().unwrap(), "--shading", "none"]);
    assert_eq!(code, 0, "{err}");
    assert!(ply.exists());
    let _ = std::fs::remove_dir_all(&dir);
}
