//! The command-line conventions (docs/conventions.md, "The command line"): `--version` on
//! the tool and every subcommand, shell completions and man pages generated from the clap
//! definitions (what scripts/install.sh installs).

use std::path::Path;

const EXE: &str = env!("CARGO_BIN_EXE_stereo-slam");
const SUBCOMMANDS: &[&str] = &[];

#[test]
fn version_on_the_tool_and_every_subcommand() {
    stereo_cli::selftest::check_versions(
        Path::new(EXE),
        "stereo-slam",
        env!("CARGO_PKG_VERSION"),
        SUBCOMMANDS,
    );
}

#[test]
fn completions_for_bash_zsh_and_fish() {
    stereo_cli::selftest::check_completions(Path::new(EXE), "stereo-slam", "--calib");
}

#[test]
fn man_pages_that_man_reads() {
    stereo_cli::selftest::check_man_pages(Path::new(EXE), "stereo-slam", SUBCOMMANDS);
}

/// `-q` prints nothing on success; `-v` prints the parameters, a line per frame and the
/// stage times (docs/conventions.md, "The command line"), on a short rendered sequence.
#[test]
fn quiet_prints_nothing_and_verbose_prints_a_line_per_frame() {
    use stereo_synth::sequence::{write_sequence, SequenceScene};
    let dir = tempfile::tempdir().expect("temp dir");
    let seq = dir.path().join("seq");
    let scene = SequenceScene {
        width: 320,
        height: 240,
        focal_px: 250.0,
        frames: 4,
        supersample: 1,
        ..SequenceScene::default()
    };
    write_sequence(&seq, &scene, 3).expect("render");
    let run = |flag: &str, name: &str| {
        std::process::Command::new(EXE)
            .arg(flag)
            .arg("--left")
            .arg(seq.join("image_l"))
            .arg("--right")
            .arg(seq.join("image_r"))
            .arg("--calib")
            .arg(seq.join("calib.toml"))
            .arg("-o")
            .arg(dir.path().join(name))
            .output()
            .expect("run stereo-slam")
    };
    let o = run("-q", "q.txt");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.stdout.is_empty() && o.stderr.is_empty(), "-q printed: {o:?}");
    let o = run("-v", "v.txt");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("stereo-slam: parameters (the defaults):") && err.contains("features = 2000"),
        "{err}"
    );
    for f in 0..4 {
        assert!(
            err.contains(&format!("frame {f} (")),
            "no line for frame {f}: {err}"
        );
    }
    assert!(err.contains("stereo-slam: times: read"), "{err}");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("4 frames"),
        "the result line: {o:?}"
    );
}
