//! Project tasks. `cargo xtask compare [--quick] [--scene S] [--out DIR]` and
//! `cargo xtask scenes [--check]`. One module per subcommand, few dependencies.

mod compare;
mod rng;
mod scenes;
mod sweeps;

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("xtask lives in the workspace").to_path_buf()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let code = match args.first().map(String::as_str) {
        Some("scenes") => {
            let check = args.iter().any(|a| a == "--check");
            match scenes::run(&root(), check) {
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
            }
        }
        Some("compare") => match compare::Options::parse(&args[1..]) {
            Ok(opts) => compare::run(&root(), &opts),
            Err(e) => {
                eprintln!("error: {e}\n{}", compare::USAGE);
                2
            }
        },
        _ => {
            eprintln!("usage: cargo xtask <compare|scenes> [options]\n{}", compare::USAGE);
            2
        }
    };
    std::process::exit(code);
}

#[cfg(test)]
mod tests {
    #[test]
    fn quick_compare_runs_agrees_and_writes_a_parseable_report() {
        let out = std::env::temp_dir().join(format!("penumbra-compare-{}", std::process::id()));
        let args: Vec<String> =
            ["--quick", "--threads", "2", "--out", out.to_str().unwrap()].iter().map(|s| s.to_string()).collect();
        let opts = crate::compare::Options::parse(&args).unwrap();
        assert_eq!(crate::compare::run(&super::root(), &opts), 0);
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
        assert_eq!(json["agreement"], true);
        assert_eq!(json["runs"].as_array().unwrap().len(), penumbra::structures::ALL.len());
        let md = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(md.contains("Table 1") && md.contains("Table 2") && md.contains("all structures agree"));
        let _ = std::fs::remove_dir_all(out);
    }
}
