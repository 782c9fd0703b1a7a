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

/// Each structure crate checks its own parameters: `try_build` names the
/// parameter, its range and the value; the facade's `name:params` errors
/// carry the same text.
#[test]
fn structures_validate_their_own_parameters() {
    use penumbra::accel::ParamError;
    use penumbra::kdop::{KdopBvh, KdopParams};
    use penumbra::octree::{Octree, OctreeParams};
    use penumbra::voxel::{VoxelGrid, VoxelParams};
    let tris = scene("tiny/box.toml").triangle_positions();
    let e = KdopBvh::try_build(&tris, KdopParams { k: 7, ..KdopParams::default() }).unwrap_err();
    assert_eq!(e, ParamError::Range { param: "k", expected: "6, 14, 18 or 26", value: "7".into() });
    assert_eq!(e.to_string(), "k must be 6, 14, 18 or 26, got 7");
    assert!(VoxelGrid::try_build(&tris, VoxelParams { resolution: 0 }).is_err());
    assert!(VoxelGrid::try_build(&tris, VoxelParams { resolution: 513 }).is_err());
    assert!(Octree::try_build(&tris, OctreeParams { min_size: 0.0, ..OctreeParams::default() }).is_err());
    assert!(Octree::try_build(&tris, OctreeParams { min_size: f64::NAN, ..OctreeParams::default() }).is_err());
    for (spec, want) in [
        ("kdop:k=7", "`kdop:k=7`: k must be 6, 14, 18 or 26, got 7"),
        ("voxel:res=0", "`voxel:res=0`: res must be in 1..=512, got 0"),
        ("octree:min_size=2", "`octree:min_size=2`: min_size must be in (0, 1], got 2"),
    ] {
        assert_eq!(penumbra::structures::build(spec, &tris).err().as_deref(), Some(want), "{spec}");
    }
    // Valid parameters build.
    assert!(KdopBvh::try_build(&tris, KdopParams { k: 26, ..KdopParams::default() }).is_ok());
    // Each structure's spelling round-trips through Display and FromStr, and
    // is what the structure reports as its parameters.
    let p: KdopParams = "k=18,test=wrap".parse().unwrap();
    assert_eq!(p.to_string(), "k=18,leaf=1,test=wrap");
    assert_eq!(p.to_string().parse::<KdopParams>().unwrap(), p);
    assert_eq!(
        penumbra::accel::Accelerator::params(&KdopBvh::build(&tris, p)),
        p.to_string(),
        "the structure reports its parameters in the same spelling"
    );
    let o: OctreeParams = "max_faces=4,min_size=0.125,test=tight".parse().unwrap();
    assert_eq!(o.to_string().parse::<OctreeParams>().unwrap(), o);
    assert_eq!("res=7".parse::<VoxelParams>().unwrap(), VoxelParams { resolution: 7 });
    assert_eq!("leaf=3".parse::<penumbra::obb::ObbParams>().unwrap().leaf_size, 3);
    assert_eq!("k=6,size=2".parse::<KdopParams>(), Err(ParamError::Unknown("size".into())));
    assert_eq!("k".parse::<KdopParams>(), Err(ParamError::Syntax("k".into())));
    assert_eq!("k=six".parse::<KdopParams>(), Err(ParamError::Invalid { param: "k".into(), value: "six".into() }));
    assert_eq!(
        penumbra::structures::build("kdop:k=6,size=2", &tris).err().as_deref(),
        Some("`kdop:k=6,size=2`: unknown parameter `size`")
    );
}
