//! The command line: every kind runs end to end; bad input fails with a clear message and a
//! non-zero exit, never a panic.
#![allow(clippy::unwrap_used)]

use std::process::{Command, Output};

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-synth"))
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn unknown_kind_is_refused() {
    let o = run(tool().args(["mesh", "--out", "x"]));
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unrecognized subcommand 'mesh'"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn invalid_size_names_the_parameter() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(tool()
        .args(["pair", "--size", "640by480", "--out"])
        .arg(dir.path()));
    assert!(!o.status.success());
    assert!(stderr(&o).contains("WIDTHxHEIGHT"), "{}", stderr(&o));
    let o = run(tool().args(["pair", "--size", "8x8", "--out"]).arg(dir.path()));
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("size") && stderr(&o).contains("8x8"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn an_output_that_is_a_file_is_refused_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, b"x").unwrap();
    let o = run(tool().args(["chessboard", "--out"]).arg(&file));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not-a-dir"), "{}", stderr(&o));
}

#[test]
fn a_config_with_an_unknown_key_names_the_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("scene.toml");
    std::fs::write(&cfg, "width = 320\nwidht = 3\n").unwrap();
    let o = run(tool()
        .args(["pair", "--out"])
        .arg(dir.path().join("out"))
        .arg("--config")
        .arg(&cfg));
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("scene.toml") && e.contains("widht"), "{e}");
}

#[test]
fn pair_with_flat_regions_writes_its_files_and_rerenders_identically_from_scene_toml() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let o = run(tool()
        .args([
            "pair",
            "--size",
            "200x150",
            "--focal-px",
            "160",
            "--flat-regions",
            "--noise-sigma",
            "2",
            "--seed",
            "9",
            "--out",
        ])
        .arg(&a));
    assert!(o.status.success(), "{}", stderr(&o));
    for name in [
        "left.png",
        "right.png",
        "disparity.pfm",
        "depth.pfm",
        "occlusion.png",
        "textured.png",
        "calib.toml",
    ] {
        assert!(a.join(name).is_file(), "{name} missing");
    }
    let tex = opencv::imgcodecs::imread(a.join("textured.png").to_str().unwrap(), 0).unwrap();
    let flat = opencv::core::count_non_zero(&tex).unwrap();
    assert!(flat < 200 * 150, "some pixels are flat");
    // The written scene.toml reproduces the render bit for bit.
    let b = dir.path().join("b");
    let o = run(tool()
        .args(["pair", "--seed", "9", "--config"])
        .arg(a.join("scene.toml"))
        .arg("--out")
        .arg(&b));
    assert!(o.status.success(), "{}", stderr(&o));
    for name in ["left.png", "right.png", "disparity.pfm", "occlusion.png"] {
        assert_eq!(
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
            "{name} differs"
        );
    }
}

#[test]
fn video_and_sequence_run_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let v = dir.path().join("v");
    let o = run(tool()
        .args(["video", "--frames", "2", "--scale", "0.2", "--out"])
        .arg(&v));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(v.join("video.mp4").is_file() && v.join("init_bbox.txt").is_file());
    let s = dir.path().join("s");
    let o = run(tool()
        .args([
            "sequence",
            "--frames",
            "2",
            "--size",
            "160x120",
            "--focal-px",
            "120",
            "--out",
        ])
        .arg(&s));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(s.join("poses.txt"))
            .unwrap()
            .lines()
            .count(),
        2
    );
}
