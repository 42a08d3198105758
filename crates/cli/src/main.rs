//! `brickcast`: render CT/MRI volumes to PNG or movies, inspect them, benchmark.
//!
//! Every flag is validated here or by the settings it becomes
//! (`RenderSettings::validate`); errors are one line and exit non-zero.

mod args;
mod bench;
mod commands;
#[cfg(feature = "mpi")]
mod distributed;
mod encoder;
mod input;
mod labels;
mod orbit;
mod output;
mod stats;

use clap::Parser;

fn main() {
    let cli = args::Cli::parse();
    // `brickcast info x | head -3`: end quietly when the reader goes away, as
    // Unix tools do, instead of panicking in `println!`. The viewer keeps
    // Rust's default (SIGPIPE ignored): a closed socket is an error there;
    // so does `orbit`, whose encoder's pipe closes when ffmpeg fails.
    if !matches!(cli.command, args::Command::View(_) | args::Command::Orbit(_)) {
        default_sigpipe();
    }
    if let Err(e) = commands::run(cli) {
        output::eprint_line(&format!("error: {e:#}"));
        std::process::exit(1);
    }
}

#[cfg(unix)]
fn default_sigpipe() {
    // SAFETY: called once on the main thread before any other thread exists;
    // SIG_DFL is a valid disposition for SIGPIPE and no handler is installed.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn default_sigpipe() {}
