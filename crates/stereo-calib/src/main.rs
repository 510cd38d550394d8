//! `stereo-calib`: calibrate a stereo rig from chessboard views, or convert calibration files.

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "stereo-calib",
    version,
    propagate_version = true,
    about = "Chessboard and circle-grid stereo calibration, calibration file conversion, printable targets"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    verbosity: stereo_cli::Verbosity,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Calibrate from chessboard image pairs or side-by-side frames (the default command).
    Calibrate(stereo_calib::calibrate::cli::CalibrateArgs),
    /// Convert a calibration between file formats.
    Convert(stereo_calib::convert::ConvertArgs),
    /// Write a printable calibration target (chessboard or circle grid) as SVG, at true scale.
    Board(stereo_calib::board::BoardArgs),
}

const SUBCOMMANDS: &[&str] = &[
    "calibrate",
    "convert",
    "board",
    "help",
    "-h",
    "--help",
    "-V",
    "--version",
];

fn main() -> ExitCode {
    // A child that checks a video for concealed damage runs here and exits.
    stereo_cv::source::decode_check_entry();
    // The detection worker that `calibrate` starts for its time budget (not a user command).
    if std::env::args_os()
        .nth(1)
        .is_some_and(|a| a == stereo_calib::calibrate::worker::WORKER_COMMAND)
    {
        if std::io::IsTerminal::is_terminal(&std::io::stdin()) {
            eprintln!("stereo-calib: error: detect-worker is started by `stereo-calib calibrate` for its detection time budget; it is not a command to run by hand");
            return ExitCode::from(2);
        }
        return match stereo_calib::calibrate::worker::serve() {
            Ok(()) => ExitCode::SUCCESS,
            Err(_) => ExitCode::FAILURE,
        };
    }
    // `stereo-calib completions SHELL` and `stereo-calib man`: for installers.
    if let Some(code) = stereo_cli::intercept(Cli::command) {
        return code;
    }
    // `calibrate` is the default: insert it when the first argument is not a subcommand.
    let cli = Cli::parse_from(stereo_cli::with_default_subcommand(
        std::env::args_os().collect(),
        SUBCOMMANDS,
        "calibrate",
    ));
    cli.verbosity.install();
    let result = match cli.command {
        Command::Calibrate(a) => stereo_calib::calibrate::cli::run(a),
        Command::Convert(a) => stereo_calib::convert::run(a),
        Command::Board(a) => stereo_calib::board::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("stereo-calib: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
