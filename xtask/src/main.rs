//! Project tasks. `cargo xtask compare [--quick] [--scene S] [--out DIR]` and
//! `cargo xtask scenes [--check]`. One module per subcommand, few dependencies.

mod compare;
mod rng;
mod scenes;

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
