//! Project tasks. `cargo xtask compare [--quick] [--scene S] [--out DIR]`,
//! `cargo xtask scenes [--check]` and `cargo xtask long [--scale N]` (the
//! property tests with more cases). One module per subcommand, few
//! dependencies.

mod compare;
mod large;
mod long;
mod mesh_accuracy;
mod perfect;
mod rng;
mod scenes;
mod sweeps;

use std::path::PathBuf;

/// The allocator of the `penumbra` binary, so that the timings here are its.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace").to_path_buf()
}

/// The project's tasks.
#[derive(clap::Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask", about = "penumbra's project tasks")]
enum Task {
    /// The paper's tables on a scene: every structure against brute force,
    /// the perfect-culling bound, sweeps, scaling, the mesh, threads.
    Compare(compare::Options),
    /// Regenerate the generated scenes (scenes/*.obj), or check they are current.
    Scenes {
        /// Only check; exit 1 when a generated scene is stale.
        #[arg(long)]
        check: bool,
    },
    /// The property tests with more cases.
    Long(long::Options),
}

fn main() {
    // (Usage errors exit with 2, `--help` with 0, both from clap.)
    let code = match <Task as clap::Parser>::parse() {
        Task::Scenes { check } => match scenes::run(&root(), check) {
            Ok(stale) if check && !stale.is_empty() => {
                eprintln!("stale generated scenes (run `cargo xtask scenes`): {}", stale.join(", "));
                1
            }
            Ok(stale) => {
                if !check {
                    for s in &stale {
                        println!("wrote {s}");
                    }
                }
                println!("generated scenes are current");
                0
            }
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        },
        Task::Compare(opts) => compare::run(&root(), &opts),
        Task::Long(opts) => long::run(&root(), &opts),
    };
    std::process::exit(code);
}

/// Parses a task's arguments (those after its name) as `cargo xtask` does.
#[cfg(test)]
fn parse_task_args<O: clap::Args>(task: &str, args: &[String]) -> Result<O, String> {
    #[derive(clap::Parser)]
    struct One<O: clap::Args> {
        #[command(flatten)]
        o: O,
    }
    <One<O> as clap::Parser>::try_parse_from(std::iter::once(task.to_string()).chain(args.iter().cloned()))
        .map(|w| w.o)
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    #[test]
    fn quick_compare_runs_agrees_and_writes_a_parseable_report() {
        let out = std::env::temp_dir().join(format!("penumbra-compare-{}", std::process::id()));
        let args: Vec<String> = ["--quick", "--threads", "2", "--repeats", "2", "--out", out.to_str().unwrap()]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let opts = crate::compare::Options::parse(&args).unwrap();
        assert_eq!(crate::compare::run(&super::root(), &opts), 0);
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        assert_eq!(json["agreement"], true);
        assert_eq!(json["runs"].as_array().unwrap().len(), penumbra::structures::ALL.len());
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("Table 1") && md.contains("Table 2") && md.contains("all structures agree"));
        assert!(md.contains("ran 2 times (brute force's too)"), "{md}");
        // The perfect-culling row agrees (it is in the agreement above),
        // covers every class, and tests no more faces than any structure.
        assert!(md.contains("Perfect culling") && md.contains("| perfect culling |"), "{md}");
        assert!(md.contains("## Gap to perfect culling"), "{md}");
        let classes: Vec<String> = json["perfect"]["classes"].as_object().unwrap().keys().cloned().collect();
        assert_eq!(classes.len(), 5, "{classes:?}");
        for class in &classes {
            let class = class.as_str();
            let tested = |report: &serde_json::Value| report["classes"][class]["faces_tested"].as_u64().unwrap();
            let perfect = tested(&json["perfect"]);
            assert!(perfect >= json["perfect"]["classes"][class]["faces_intersected"].as_u64().unwrap());
            for run in json["runs"].as_array().unwrap() {
                if run["report"]["classes"].get(class).is_none() {
                    continue;
                }
                assert!(perfect <= tested(&run["report"]), "{class}: {}", run["spec"]);
            }
        }
        let _ = std::fs::remove_dir_all(out);
    }

    #[test]
    fn sweeps_reuse_planar_runs_only_for_the_same_structure_and_parameters() {
        use penumbra::propagate::{Config, invariant_counts, run};
        use penumbra::scene::{ClassSpec, EventClass};
        let scene = penumbra::scene::load(&super::root().join("scenes/cornell_box.toml")).unwrap();
        let key = |spec: &str| crate::compare::key(penumbra_cli::build_accel(spec, &scene).unwrap().0.as_ref());
        assert_eq!(key("kdop:k=6"), key("kdop:k=6,leaf=1,test=exact"));
        assert_eq!(key("octree"), key("octree:max_faces=8"));
        assert_ne!(key("kdop:k=6"), key("kdop:k=6,refine=1"));
        assert_ne!(key("kdop:k=6,refine=1"), key("kdop:k=6,refine=wedge"));
        assert_ne!(key("voxel:res=20"), key("voxel:res=30"));
        // The planar classes computed alone (as compare caches them) give the
        // same counts and tested faces as inside a run of every class.
        let (a, _) = penumbra_cli::build_accel("kdop:k=6", &scene).unwrap();
        let planar = ClassSpec::List(vec![EventClass::Ve, EventClass::Ev]);
        let alone =
            run(&scene, a.as_ref(), &Config { classes: planar, threads: Some(2), ..Config::default() }, None).unwrap();
        let all = Config { classes: ClassSpec::List(EventClass::ALL.to_vec()), threads: Some(2), ..Config::default() };
        let every = run(&scene, a.as_ref(), &all, None).unwrap();
        let tested = |r: &penumbra::propagate::RunResult| {
            r.classes
                .iter()
                .filter(|(c, _)| matches!(c, EventClass::Ve | EventClass::Ev))
                .map(|(_, s)| s.faces_tested)
                .collect::<Vec<_>>()
        };
        assert_eq!(tested(&alone), tested(&every));
        let counts = invariant_counts(&every);
        assert!(invariant_counts(&alone).iter().all(|(c, v)| counts.get(c) == Some(v)));
        assert_eq!(alone.curves[..], every.curves[..alone.curves.len()]);
    }
}
