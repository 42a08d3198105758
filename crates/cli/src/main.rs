//! `brickcast`: render CT/MRI volumes to PNG, inspect them, benchmark.
//!
//! Every flag is validated here or by the settings it becomes
//! (`RenderSettings::validate`); errors are one line and exit non-zero.

mod args;
mod bench;
mod commands;
mod input;
mod stats;

use clap::Parser;

fn main() {
    let cli = args::Cli::parse();
    if let Err(e) = commands::run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
