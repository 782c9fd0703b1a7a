//! Helpers shared by the workspace tests.
#![allow(dead_code)]

use penumbra::geom::Mode;
use penumbra::propagate::{Config, RunResult, run};
use penumbra::scene::{ClassSpec, Receivers, Scene};
use std::path::PathBuf;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Loads `scenes/NAME`.
pub fn scene(name: &str) -> Scene {
    penumbra::scene::load(&root().join("scenes").join(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the `auto` classes with brute force.
pub fn run_brute(s: &Scene, mode: Mode, threads: usize) -> RunResult {
    run_with(s, "brute", mode, threads)
}

/// Runs the `auto` classes with the structure `spec` (as `--accel`).
pub fn run_with(s: &Scene, spec: &str, mode: Mode, threads: usize) -> RunResult {
    run_classes(s, spec, mode, threads, ClassSpec::Auto)
}

/// Runs `classes` with the structure `spec` (as `--accel`).
pub fn run_classes(s: &Scene, spec: &str, mode: Mode, threads: usize, classes: ClassSpec) -> RunResult {
    let tris: Vec<_> = (0..s.triangles.len() as u32).map(|f| s.triangle(f)).collect();
    let a = penumbra::structures::build(spec, &tris).unwrap();
    let cfg = Config { classes, mode, receivers: Receivers::Facing, threads: Some(threads), ..Config::default() };
    run(s, a.as_ref(), &cfg, None).unwrap()
}

/// The named scenes of `scenes/`, with their names.
pub fn named_scenes(names: &[&str]) -> Vec<(String, Scene)> {
    names.iter().map(|n| (n.to_string(), scene(n))).collect()
}

/// (class, events, curves, faces_intersected) of a run.
pub fn counts(r: &RunResult) -> Vec<(String, u64, u64, u64)> {
    r.classes.iter().map(|(c, s)| (c.name().to_string(), s.events, s.curves, s.faces_intersected)).collect()
}
