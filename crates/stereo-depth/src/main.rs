//! `stereo-depth`: disparity and depth maps from rectified or calibrated stereo pairs.

use std::process::ExitCode;

use stereo_depth::cli::{self, Command};

fn main() -> ExitCode {
    // A child that checks a video for concealed damage runs here and exits.
    stereo_cv::source::decode_check_entry();
    // `stereo-depth completions SHELL` and `stereo-depth man`: for installers.
    if let Some(code) = stereo_cli::intercept(<cli::Cli as clap::CommandFactory>::command) {
        return code;
    }
    let cli = cli::parse();
    cli.verbosity.install();
    let result = match &cli.command {
        Command::Compute(a) => cli::run_compute(a),
        Command::Eval(a) => cli::run_eval(a),
        Command::Tune(a) => cli::run_tune(a),
        Command::Merge(a) => cli::run_merge(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stereo-depth: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
