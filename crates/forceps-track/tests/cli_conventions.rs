//! The command-line conventions (docs/conventions.md, "The command line"): `--version` on
//! the tool and every subcommand, shell completions and man pages generated from the clap
//! definitions (what scripts/install.sh installs).

use std::path::Path;

const EXE: &str = env!("CARGO_BIN_EXE_forceps-track");
const SUBCOMMANDS: &[&str] = &[];

#[test]
fn version_on_the_tool_and_every_subcommand() {
    stereo_cli::selftest::check_versions(
        Path::new(EXE),
        "forceps-track",
        env!("CARGO_PKG_VERSION"),
        SUBCOMMANDS,
    );
}

#[test]
fn completions_for_bash_zsh_and_fish() {
    stereo_cli::selftest::check_completions(Path::new(EXE), "forceps-track", "--bbox");
}

#[test]
fn man_pages_that_man_reads() {
    stereo_cli::selftest::check_man_pages(Path::new(EXE), "forceps-track", SUBCOMMANDS);
}

const SHIPPED: &str = include_str!("../../../configs/forceps-default.toml");

/// A mistyped key of the tracker's parameter set names the closest key; the depth matcher's
/// overrides take OpenCV's names (docs/conventions.md, "The command line").
#[test]
fn parameter_set_typos_are_named_and_overrides_take_opencv_names() {
    use forceps_track::TrackParams;
    let typo = SHIPPED.replacen("width_px =", "widht_px =", 1);
    let e = TrackParams::from_toml(&typo, "mine.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("did you mean `width_px`?"), "{e}");
    let mut p = TrackParams::from_toml(SHIPPED, "shipped").expect("shipped set");
    p.matcher.overrides = vec!["blockSize=7".into()];
    let depth = p.depth_params(None).expect("OpenCV's name in an override");
    assert_eq!(depth.matcher.block_size, 7);
    p.matcher.overrides = vec!["blockSze=7".into()];
    let e = p.validate().unwrap_err().to_string();
    assert!(e.contains("did you mean `matcher.block_size`?"), "{e}");
}
