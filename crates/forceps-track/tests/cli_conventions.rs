//! The command-line conventions (docs/conventions.md, "The command line"): `--version` on
//! the tool and every subcommand, shell completions and man pages generated from the clap
//! definitions (what scripts/install.sh installs).

mod common;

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

/// `-q` prints nothing on success; `-v` prints the parameter sets, a line per frame and the
/// stage times (docs/conventions.md, "The command line").
#[test]
fn quiet_prints_nothing_and_verbose_prints_a_line_per_frame() {
    let dir = tempfile::tempdir().expect("temp dir");
    let v = common::draw_video(dir.path(), 3, 0.5);
    let run = |flag: &str, name: &str| {
        std::process::Command::new(EXE)
            .arg("--video")
            .arg(&v.video)
            .arg("--layout")
            .arg(&v.layout)
            .args(["--bbox", &v.bbox, "--no-plot", flag, "-o"])
            .arg(dir.path().join(name))
            .output()
            .expect("run forceps-track")
    };
    let o = run("-q", "q.csv");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.stdout.is_empty() && o.stderr.is_empty(), "-q printed: {o:?}");
    let o = run("-v", "v.csv");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("forceps-track: parameters (the shipped set):") && err.contains("width_px = 600"),
        "{err}"
    );
    assert!(
        err.contains("forceps-track: depth matcher ([matcher] preset 'laparoscope')"),
        "{err}"
    );
    for f in 0..3 {
        assert!(
            err.contains(&format!("frame {f}: ")),
            "no line for frame {f}: {err}"
        );
    }
    assert!(err.contains("forceps-track: times: decode"), "{err}");
    assert!(err.contains("3 frames ("), "the result line: {err}");
}
