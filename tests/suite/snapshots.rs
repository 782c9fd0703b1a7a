//! A labelled regression snapshot of every committed scene's JSON report
//! (the `--json` of `penumbra run SCENE --threads 2`, every timing zeroed):
//! `tests/snapshots/NAME.json`. Any change to an event count, a curve count,
//! an intersected or tested face count, a skip reason or a warning shows up
//! here as a diff. The counts themselves are checked against independent
//! references elsewhere (hand derivations, brute force, ray casting); this
//! test pins them so that a change is a decision, not an accident.
//!
//! After an intended change, `PENUMBRA_BLESS=1 cargo test --test suite
//! snapshots` rewrites the files; review the diff before committing it.

use crate::common::*;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, Report, run};

#[test]
fn every_scene_report_matches_its_snapshot() {
    let bless = std::env::var("PENUMBRA_BLESS").is_ok_and(|v| v == "1");
    let dir = root().join("tests/snapshots");
    let mut names = every_scene_name();
    names.push("interior_two_lights.toml".into());
    let mut stale = Vec::new();
    for name in &names {
        let s = scene(name);
        let tris = s.triangle_positions();
        let accel = penumbra::structures::build(penumbra::structures::DEFAULT, &tris).unwrap();
        let cfg = Config { classes: s.classes.clone(), receivers: s.receivers, threads: Some(2), ..Config::default() };
        let r = run(&s, accel.as_ref(), &cfg, None).unwrap();
        let json = Report::new(&s, accel.as_ref(), 0.0, Mode::Fast, s.receivers, &r).without_timings().to_json();
        let file = dir.join(format!("{}.json", name.trim_end_matches(".toml").replace('/', "_")));
        if bless {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&file, format!("{json}\n")).unwrap();
            continue;
        }
        match std::fs::read_to_string(&file) {
            Ok(want) if want.trim_end() == json => {}
            Ok(_) => stale.push(format!("{name}: the report differs from {}", file.display())),
            Err(e) => stale.push(format!("{name}: {}: {e}", file.display())),
        }
    }
    assert!(
        stale.is_empty(),
        "{}\n(after an intended change: PENUMBRA_BLESS=1 cargo test --test suite snapshots, then review the diff)",
        stale.join("\n")
    );
}
