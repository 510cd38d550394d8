//! `forceps-track`: follow the instrument in stereo video and measure its depth.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = forceps_track::cli::Args::parse();
    match forceps_track::cli::main_with(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("forceps-track: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
