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

fn calib(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(EXE)
        .args(args)
        .output()
        .expect("run stereo-calib")
}

/// `-q` prints nothing on success; `-v` prints the settings, a line per pair and the stage
/// times (docs/conventions.md, "The command line"), on the shipped rendered set.
#[test]
fn quiet_prints_nothing_and_verbose_prints_settings_pairs_and_times() {
    let set = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/synthetic-9x6");
    let dir = tempfile::tempdir().expect("temp dir");
    let yml = dir.path().join("rig.yml");
    let truth = set.join("truth.toml");
    let o = calib(&[
        "-q".as_ref(),
        "convert".as_ref(),
        "--from".as_ref(),
        truth.as_os_str(),
        "--to".as_ref(),
        yml.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        o.stdout.is_empty() && o.stderr.is_empty(),
        "convert -q printed: {o:?}"
    );
    let (l, r) = (set.join("left_*.png"), set.join("right_*.png"));
    let out = dir.path().join("calib.toml");
    let o = calib(&[
        "-v".as_ref(),
        "--left".as_ref(),
        l.as_os_str(),
        "--right".as_ref(),
        r.as_os_str(),
        "--board".as_ref(),
        "9x6".as_ref(),
        "--square-mm".as_ref(),
        "25".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("stereo-calib: settings: {"), "{err}");
    assert!(err.contains("pair ") && err.contains(": used, RMS left"), "{err}");
    assert!(err.contains("stereo-calib: times: detection"), "{err}");
    assert!(!o.stdout.is_empty(), "the summary is still printed");
}
