use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // `stereo-synth completions SHELL` and `stereo-synth man`: for installers.
    if let Some(code) = stereo_cli::intercept(<stereo_synth::cli::Args as clap::CommandFactory>::command) {
        return code;
    }
    let args = stereo_synth::cli::Args::parse();
    args.verbosity.install();
    let t0 = std::time::Instant::now();
    match stereo_synth::cli::run(args) {
        Ok(()) => {
            stereo_cli::verbose!(
                "stereo-synth: {}",
                stereo_cli::stage_times(&[("render and write", t0.elapsed().as_secs_f64())])
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("stereo-synth: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
