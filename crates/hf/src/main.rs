//! `porefrac`: command-line entry point for long runs. Parsing and reporting only; the commands
//! are in `hf::cli`.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = hf::cli::Cli::parse();
    match hf::cli::execute(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("porefrac: error: {e}");
            ExitCode::from(2)
        }
    }
}
