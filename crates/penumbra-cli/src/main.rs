//! The `penumbra` binary.

use clap::Parser;
use penumbra_cli::{Cli, Command, run, table};
use std::io::IsTerminal;

fn main() {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => match run(&args, std::io::stderr().is_terminal()) {
            Ok((report, _, scene)) => {
                for w in &scene.warnings {
                    eprintln!("warning: {}: {w}", scene.source.display());
                }
                print!("{}", table(&report));
            }
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(e.exit_code());
            }
        },
    }
}
