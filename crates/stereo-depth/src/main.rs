//! `stereo-depth`: disparity and depth maps from rectified or calibrated stereo pairs.

use std::process::ExitCode;

fn main() -> ExitCode {
    eprintln!("stereo-depth: the command line is not wired yet");
    ExitCode::FAILURE
}
