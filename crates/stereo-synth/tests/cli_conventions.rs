//! The command-line conventions (docs/conventions.md, "The command line"): `--version` on
//! the tool and every subcommand, shell completions and man pages generated from the clap
//! definitions (what scripts/install.sh installs).

use std::path::Path;

const EXE: &str = env!("CARGO_BIN_EXE_stereo-synth");
const SUBCOMMANDS: &[&str] = &["pair", "chessboard", "video", "sequence"];

#[test]
fn version_on_the_tool_and_every_subcommand() {
    stereo_cli::selftest::check_versions(
        Path::new(EXE),
        "stereo-synth",
        env!("CARGO_PKG_VERSION"),
        SUBCOMMANDS,
    );
}

#[test]
fn completions_for_bash_zsh_and_fish() {
    stereo_cli::selftest::check_completions(Path::new(EXE), "stereo-synth", "--seed");
}

#[test]
fn man_pages_that_man_reads() {
    stereo_cli::selftest::check_man_pages(Path::new(EXE), "stereo-synth", SUBCOMMANDS);
}

/// `-q` prints nothing on success; `-v` prints the scene and the time.
#[test]
fn quiet_prints_nothing_and_verbose_prints_the_scene() {
    let dir = tempfile::tempdir().expect("temp dir");
    let run = |flag: &str, out: &str| {
        std::process::Command::new(EXE)
            .args([
                flag,
                "pair",
                "--size",
                "64x48",
                "--objects",
                "1",
                "--supersample",
                "1",
                "--out",
            ])
            .arg(dir.path().join(out))
            .output()
            .expect("run stereo-synth")
    };
    let o = run("-q", "q");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.stdout.is_empty() && o.stderr.is_empty(), "-q printed: {o:?}");
    let o = run("-v", "v");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("stereo-synth: scene:") && err.contains("width = 64"),
        "{err}"
    );
    assert!(
        err.contains("stereo-synth: times:") && err.contains("pair written to"),
        "{err}"
    );
}
