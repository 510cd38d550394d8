//! `forceps-track`: follow the instrument in stereo video and measure its depth.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // A child that checks a video for concealed damage runs here and exits.
    stereo_cv::source::decode_check_entry();
    // `forceps-track completions SHELL` and `forceps-track man`: for installers.
    if let Some(code) = stereo_cli::intercept(<forceps_track::cli::Args as clap::CommandFactory>::command) {
        return code;
    }
    let args = forceps_track::cli::Args::parse();
    args.verbosity.install();
    // Ctrl-C ends the run after the frame in progress, with every completed row kept and no
    // temporary file left behind (a second Ctrl-C is not needed: the loop checks per frame).
    if let Err(e) = ctrlc::set_handler(forceps_track::pipeline::request_stop) {
        eprintln!(
            "forceps-track: warning: cannot catch Ctrl-C ({e}): an interrupted run may leave temporary files"
        );
    }
    match forceps_track::cli::main_with(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("forceps-track: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
