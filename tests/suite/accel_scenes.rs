//! On every scene in `scenes/`, every structure of `--accel all` gives the same
//! `events`, `curves` and `faces_intersected` as brute force (on the interior,
//! EEE and EEEn through one configuration of each structure crate and plane test).

use crate::common::*;
use penumbra::geom::Mode;
use penumbra::propagate::{Config, invariant_counts, run};
use penumbra::scene::{ClassSpec, Receivers};

#[test]
fn every_structure_agrees_with_brute_force_on_every_scene() {
    let scenes = every_scene_name();
    use penumbra::scene::EventClass::{Eee, Eeen, Ev, Evn, Ve};
    // The interior's EEE and EEEn run through one configuration of every
    // structure crate and plane test (CI time: they cost 4-8 s per structure
    // there); every configuration of `--accel all` runs them on the other scenes.
    let mut runs: Vec<(String, ClassSpec, &[&str])> = Vec::new();
    for name in scenes {
        if name == "interior.toml" {
            runs.push((name.clone(), ClassSpec::List(vec![Ve, Ev, Evn]), penumbra::structures::ALL));
            runs.push((name, ClassSpec::List(vec![Eee, Eeen]), penumbra::structures::PER_CRATE));
        } else {
            runs.push((name, ClassSpec::Auto, penumbra::structures::ALL));
        }
    }
    for (name, classes, specs) in runs {
        let s = scene(&name);
        let tris = s.triangle_positions();
        let cfg =
            Config { classes, mode: Mode::Fast, receivers: Receivers::Facing, threads: Some(2), ..Config::default() };
        let mut base = None;
        for spec in specs {
            let a = penumbra::structures::build(spec, &tris).unwrap();
            let r = run(&s, a.as_ref(), &cfg, None).unwrap();
            let c = invariant_counts(&r);
            match &base {
                None => base = Some((c, r.curves)),
                Some((b, curves)) => {
                    assert_eq!(&c, b, "{name}: {spec} disagrees with brute force");
                    assert_eq!(&r.curves, curves, "{name}: {spec} curves differ from brute force");
                }
            }
        }
    }
}
