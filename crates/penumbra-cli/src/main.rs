//! The `penumbra` binary.

use clap::Parser;
use penumbra_cli::{Cli, CliError, Command, accel_table, disagreements, run, table};
use std::io::IsTerminal;

/// The exact fallbacks and the visibility sweep allocate many small buffers:
/// mimalloc serves them faster than the system allocator (see ARCHITECTURE).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    // Usage errors as one line (with the accepted values when clap lists
    // them), exit code 2; `--help` and `--version` as clap prints them.
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) if e.use_stderr() => {
            let text = e.to_string();
            let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
            let first = lines.next().unwrap_or("error: bad arguments").to_string();
            let values = lines.find(|l| l.starts_with("[possible values"));
            match values {
                Some(v) => eprintln!("{first} {v}"),
                None => eprintln!("{first}"),
            }
            std::process::exit(2);
        }
        Err(e) => e.exit(),
    };
    match cli.command {
        Command::Run(args) => match run(&args, std::io::stderr().is_terminal()) {
            Ok(penumbra_cli::RunOutput { outcomes, scene, mesh }) => {
                for w in &scene.warnings {
                    eprintln!("warning: {}: {w}", scene.source.display());
                }
                if outcomes.len() == 1 {
                    print!("{}", table(&outcomes[0].report));
                } else {
                    print!("{}", accel_table(&outcomes));
                }
                if let Some(m) = &mesh {
                    print!("\n{}", m.line());
                }
                let bad = disagreements(&outcomes);
                if !bad.is_empty() {
                    let e = CliError::Disagree(bad);
                    eprintln!("error: {e}");
                    std::process::exit(e.exit_code());
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(e.exit_code());
            }
        },
    }
}
