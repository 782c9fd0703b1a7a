//! The workspace tests of the facade crate, in one test binary: each test
//! binary links the whole workspace, and CI builds it from scratch on 2 cores.
//! One module per subject:
//! * `accel_conformance` — every structure returns a superset of the exact
//!   brute-force set for random soups and queries (proptest);
//! * `accel_scenes` — every structure equals brute force on every scene;
//! * `eee`, `evn`, `eeen` — the quadric and non-emitter classes: closed forms,
//!   selection = brute-force pairing, ray-casting soundness and completeness;
//! * `hard_cases` — named degenerate configurations with hand-derived counts;
//! * `inert` — the faces the driver skips as touching only a generating
//!   feature have empty exact cuts;
//! * `lights` — several lights: the union of single-light runs, skipped
//!   lights, the mesh lit by the sum;
//! * `mesh` — the discontinuity mesh (curve coverage, tiling, watertightness)
//!   and its lighting (closed forms, Monte Carlo, continuity, bad input);
//! * `obj_corpus` — the exporter dialects of `tests/obj/`, each loading as
//!   its hand-derived triangle, silhouette and VE/EV counts;
//! * `invariance`, `transform_proptest` — exact transforms, renumbering,
//!   predicate mode, thread count, determinism of the JSON report;
//! * `snapshots` — every committed scene's JSON report against
//!   `tests/snapshots/` (regressions show as diffs);
//! * `tiny_scenes` — the hand-derived tiny scenes, `auto` = all then filtered;
//! * `tolerance` — EEE / EEEn `faces_intersected` at every `eee_tolerance`.

mod common;

mod accel_conformance;
mod accel_scenes;
mod eee;
mod eeen;
mod evn;
mod hard_cases;
mod inert;
mod invariance;
mod lights;
mod mesh;
mod obj_corpus;
mod reach;
mod snapshots;
mod tiny_scenes;
mod tolerance;
mod transform_proptest;
