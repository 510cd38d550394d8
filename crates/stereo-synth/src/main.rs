use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let args = stereo_synth::cli::Args::parse();
    match stereo_synth::cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stereo-synth: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
