//! The command-line conventions (docs/conventions.md, "The command line"): `--version` on
//! the tool and every subcommand, shell completions and man pages generated from the clap
//! definitions (what scripts/install.sh installs).

use std::path::Path;

const EXE: &str = env!("CARGO_BIN_EXE_stereo-calib");
const SUBCOMMANDS: &[&str] = &["calibrate", "convert", "board"];

#[test]
fn version_on_the_tool_and_every_subcommand() {
    stereo_cli::selftest::check_versions(
        Path::new(EXE),
        "stereo-calib",
        env!("CARGO_PKG_VERSION"),
        SUBCOMMANDS,
    );
}

#[test]
fn completions_for_bash_zsh_and_fish() {
    stereo_cli::selftest::check_completions(Path::new(EXE), "stereo-calib", "--square-mm");
}

#[test]
fn man_pages_that_man_reads() {
    stereo_cli::selftest::check_man_pages(Path::new(EXE), "stereo-calib", SUBCOMMANDS);
}
