//! The `penumbra` binary.

use clap::Parser;
use penumbra_cli::{Cli, CliError, Command, accel_table, disagreements, run, table};
use std::io::IsTerminal;

/// The exact fallbacks and the visibility sweep allocate many small buffers:
/// mimalloc serves them faster than the system allocator (see ARCHITECTURE).
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() {
    let cli = Cli::parse();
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
