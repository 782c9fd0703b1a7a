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
    for f in [json, curves, bjson, bcurves] {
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
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--predicates".into(), "slow".into()],
            2,
            "unknown predicate mode",
        ),
        (vec!["run".into(), "scenes/tiny/box.toml".into(), "--accel".into(), "kd".into()], 2, "unknown accelerator"),
        (
            vec!["run".into(), "scenes/tiny/box.toml".into(), "--accel".into(), "kdop:refine=volume".into()],
            2,
            "refine must be 0, 1 or wedge, got `volume`",
        ),
        (vec!["run".into(), "scenes/tiny/box.toml".into(), "--classes".into(), "vv".into()], 2, "unknown event class"),
        (vec!["run".into(), "scenes/tiny/box.toml".into(), "--threads".into(), "0".into()], 2, "at least 1"),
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
