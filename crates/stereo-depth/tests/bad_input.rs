//! Bad input for `stereo-depth` (issue 10): every case ends with a one-line error naming the
//! parameter or the file and the rule, a non-zero exit, no signal, no panic and no input
//! changed.

// Test helpers unwrap like the tests themselves (clippy only exempts `#[test]` bodies).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use opencv::core::{Mat, Scalar, CV_8UC1};
use opencv::prelude::*;
use stereo_cv::io::{write_image, write_pfm, FloatImage};

fn tool() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereo-depth"))
}

/// A textured 320x240 grey pair (the right view shifted by 4 px), written into `dir`.
fn pair(dir: &Path) -> (PathBuf, PathBuf) {
    let mut noise = Mat::new_rows_cols_with_default(240, 324, CV_8UC1, Scalar::all(0.0)).unwrap();
    let mut rng = opencv::core::RNG::new(7).unwrap();
    rng.fill(
        &mut noise,
        opencv::core::RNG_UNIFORM,
        &Scalar::all(0.0),
        &Scalar::all(255.0),
        false,
    )
    .unwrap();
    let left = Mat::roi(&noise, opencv::core::Rect::new(4, 0, 320, 240))
        .unwrap()
        .try_clone()
        .unwrap();
    let right = Mat::roi(&noise, opencv::core::Rect::new(0, 0, 320, 240))
        .unwrap()
        .try_clone()
        .unwrap();
    let (l, r) = (dir.join("left.png"), dir.join("right.png"));
    write_image(&l, &left).unwrap();
    write_image(&r, &right).unwrap();
    (l, r)
}

/// Run on the pair with extra arguments; the output folder is `dir/out`.
fn run_on_pair(extra: &[&str]) -> (Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let out = tool()
        .arg("--left")
        .arg(&l)
        .arg("--right")
        .arg(&r)
        .args(["--rectified", "--preset", "default", "-o"])
        .arg(dir.path().join("out"))
        .args(extra)
        .output()
        .unwrap();
    (out, dir)
}

/// A clean refusal: exit status 1 (not a signal, not a panic's 101), a message containing
/// every one of `needles`, no OpenCV assertion text.
fn assert_refused(out: &Output, needles: &[&str]) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(1),
        "status {:?}, stderr: {err}",
        out.status
    );
    for n in needles {
        assert!(err.contains(n), "missing '{n}' in: {err}");
    }
    assert!(!err.contains("Assertion") && !err.contains("panicked"), "{err}");
    err
}

#[test]
fn a_good_pair_runs() {
    let (out, _dir) = run_on_pair(&[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // A wide negative range that still fits the width is legal and runs.
    let (out, _dir) = run_on_pair(&["--min-disparity=-288", "--num-disparities", "16"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Issue 10, item 1: -321 was a SIGSEGV, -400 and -1000 an uncaught cv::Exception.
#[test]
fn issue_10_min_disparity_beyond_the_width_is_refused() {
    for min in ["-321", "-400", "-1000"] {
        let (out, _dir) = run_on_pair(&[&format!("--min-disparity={min}"), "--num-disparities", "16"]);
        assert_refused(&out, &["matcher.min_disparity", min, "image width (320 px)"]);
    }
}

/// Issue 10, item 4: 100000 disparities ran for minutes allocating gigabytes.
#[test]
fn issue_10_num_disparities_beyond_the_width_is_refused() {
    for num in ["100000", "320", "1024"] {
        let (out, _dir) = run_on_pair(&["--num-disparities", num]);
        assert_refused(&out, &["matcher.num_disparities", num]);
    }
    let (out, _dir) = run_on_pair(&["--num-disparities", "320"]);
    assert_refused(&out, &["spans 320 px", "image width (320 px)"]);
}

#[test]
fn a_block_larger_than_the_image_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let small = Mat::new_rows_cols_with_default(8, 64, CV_8UC1, Scalar::all(90.0)).unwrap();
    let (l, r) = (dir.path().join("l.png"), dir.path().join("r.png"));
    write_image(&l, &small).unwrap();
    write_image(&r, &small).unwrap();
    let out = tool()
        .arg("--left")
        .arg(&l)
        .arg("--right")
        .arg(&r)
        .args([
            "--rectified",
            "--preset",
            "fast",
            "--num-disparities",
            "16",
            "--block-size",
            "11",
            "-o",
        ])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_refused(&out, &["matcher.block_size", "11", "64x8"]);
}

/// Issue 10, item 3: a header whose byte count wraps was a panic in `eval`.
#[test]
fn issue_10_eval_on_a_wrapping_pfm_header_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("huge.pfm");
    std::fs::write(&bad, b"Pf\n2147483648 2147483648\n-1\n\0\0\0\0").unwrap();
    let good = dir.path().join("gt.pfm");
    write_pfm(&good, &FloatImage::new(4, 4, 2.0)).unwrap();
    let out = tool()
        .args(["eval", "--disparity"])
        .arg(&bad)
        .arg("--gt")
        .arg(&good)
        .output()
        .unwrap();
    assert_refused(&out, &["huge.pfm", "out of range"]);
}

/// Issue 10, item 10: a PFM with scale 0 / NaN or trailing bytes was read as data.
#[test]
fn issue_10_eval_on_a_damaged_pfm_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("gt.pfm");
    write_pfm(&good, &FloatImage::new(2, 2, 2.0)).unwrap();
    let body = [0u8; 16];
    for (name, header, extra) in [
        ("scale0.pfm", "Pf\n2 2\n0\n", 0),
        ("nan.pfm", "Pf\n2 2\nnan\n", 0),
        ("trailing.pfm", "Pf\n2 2\n-1\n", 5),
    ] {
        let path = dir.path().join(name);
        let mut bytes = header.as_bytes().to_vec();
        bytes.extend_from_slice(&body);
        bytes.extend(std::iter::repeat_n(0u8, extra));
        std::fs::write(&path, bytes).unwrap();
        let out = tool()
            .args(["eval", "--disparity"])
            .arg(&path)
            .arg("--gt")
            .arg(&good)
            .output()
            .unwrap();
        assert_refused(&out, &[name]);
    }
}

/// Issue 10, items 8 and 10: a folder given as a PFM said "pfm: no such file"; disparity PFMs
/// given as --left/--right ran with exit 0.
#[test]
fn issue_10_pfm_inputs_in_the_wrong_place() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("gt.pfm");
    write_pfm(&good, &FloatImage::new(8, 8, 2.0)).unwrap();
    let folder = dir.path().join("estimates.pfm");
    std::fs::create_dir(&folder).unwrap();
    let out = tool()
        .args(["eval", "--disparity"])
        .arg(&folder)
        .arg("--gt")
        .arg(&good)
        .output()
        .unwrap();
    assert_refused(&out, &["estimates.pfm", "is a folder"]);

    let out = tool()
        .arg("--left")
        .arg(&good)
        .arg("--right")
        .arg(&good)
        .args(["--rectified", "-o"])
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_refused(&out, &["gt.pfm", "not a camera image"]);
}

fn depth_into(l: &Path, r: &Path, out: &Path, extra: &[&str]) -> Output {
    tool()
        .arg("--left")
        .arg(l)
        .arg("--right")
        .arg(r)
        .args(["--rectified", "--preset", "default", "-o"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Issue 10, item 2: `-o` on the folder of the inputs, or of a stereo-synth pair, replaced
/// `disparity.png` or the truth `disparity.pfm` with exit 0.
#[test]
fn issue_10_output_folder_of_the_inputs_or_of_a_truth_set_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let truth = dir.path().join("disparity.pfm");
    write_pfm(&truth, &FloatImage::new(320, 240, 4.0)).unwrap();
    std::fs::write(dir.path().join("scene.toml"), "seed = 1\n").unwrap();
    let before = std::fs::read(&truth).unwrap();
    let out = depth_into(&l, &r, dir.path(), &[]);
    assert_refused(&out, &["-o", "is the folder of the input --left", "--force"]);
    assert_eq!(std::fs::read(&truth).unwrap(), before);
    assert!(!dir.path().join("disparity.png").exists());

    // Inputs copied elsewhere: the set's ground truth still stops it.
    let other = tempfile::tempdir().unwrap();
    let (l2, r2) = pair(other.path());
    let out = depth_into(&l2, &r2, dir.path(), &[]);
    assert_refused(&out, &["ground truth", "scene.toml"]);
    assert_eq!(std::fs::read(&truth).unwrap(), before);
}

#[test]
fn issue_10_an_input_inside_the_output_folder_is_never_replaced() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let named = dir.path().join("disparity.png");
    std::fs::copy(&l, &named).unwrap();
    let before = std::fs::read(&named).unwrap();
    let out = depth_into(&named, &r, dir.path(), &["--force"]);
    assert_refused(&out, &["would replace the input --left"]);
    assert_eq!(std::fs::read(&named).unwrap(), before);
    // An input file given as -o says that -o takes a folder.
    let out = depth_into(&l, &r, &l, &[]);
    assert_refused(&out, &["is a file; -o takes a folder"]);
}

#[test]
fn a_tools_own_output_folder_can_be_written_again() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let out_dir = dir.path().join("out");
    assert!(depth_into(&l, &r, &out_dir, &[]).status.success());
    let again = depth_into(&l, &r, &out_dir, &[]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}

/// Issue 10, item 8: a non-UTF-8 path. `-o` (a path only opened) takes it; `--left`/`--right`
/// and `--sbs` (files, folders, glob patterns or videos, which must be UTF-8) refuse it naming
/// the argument.
#[cfg(unix)]
#[test]
fn issue_10_non_utf8_paths_are_taken_or_refused_by_name() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let out_dir = dir.path().join(OsStr::from_bytes(b"out-\xff"));
    let out = depth_into(&l, &r, &out_dir, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(out_dir.join("disparity.pfm").is_file());

    let odd = dir.path().join(OsStr::from_bytes(b"\xff.png"));
    std::fs::copy(&l, &odd).unwrap();
    for (flag, left, right) in [("--left", &odd, &r), ("--right", &l, &odd)] {
        let out = depth_into(left, right, &dir.path().join("o2"), &[]);
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(&format!("'{flag} <"))
                && err.contains("not valid UTF-8; glob patterns and video names must be UTF-8"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = tool()
        .arg("--sbs")
        .arg(&odd)
        .args(["--layout", "layout.toml", "--rectified", "-o"])
        .arg(dir.path().join("o3"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("'--sbs <") && err.contains("not valid UTF-8"),
        "{err}"
    );
}

/// Issue 10, item 10: a JPEG cut to a third ran with exit 0 (libjpeg fills the missing rows
/// with grey, with one line on stderr at most).
#[test]
fn issue_10_a_jpeg_cut_to_a_third_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let image = opencv::imgcodecs::imread(l.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap();
    let (jl, jr) = (dir.path().join("left.jpg"), dir.path().join("right.jpg"));
    write_image(&jl, &image).unwrap();
    write_image(
        &jr,
        &opencv::imgcodecs::imread(r.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR).unwrap(),
    )
    .unwrap();
    // The whole JPEGs run.
    let out = depth_into(&jl, &jr, &dir.path().join("whole"), &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&jr).unwrap();
    std::fs::write(&jr, &bytes[..bytes.len() / 3]).unwrap();
    let out = depth_into(&jl, &jr, &dir.path().join("cut"), &[]);
    assert_refused(&out, &["right.jpg", "truncated JPEG", "cut short"]);
    assert!(!dir.path().join("cut").join("disparity.pfm").exists());
}

/// A 20-frame side-by-side MP4 from stereo-synth, `dir/video.mp4`, with its `layout.toml`
/// and `calib.toml`.
fn synth_video(dir: &Path) -> PathBuf {
    let scene = stereo_synth::video::VideoScene {
        frames: 20,
        scale: 0.25,
        supersample: 1,
        ..Default::default()
    };
    stereo_synth::video::write_video(dir, &scene, 1).unwrap();
    dir.join("video.mp4")
}

/// [`synth_video`] and a copy `flipped.mp4` with every 7th byte of its middle 80 % flipped:
/// OpenCV's decoder gives up after a frame or two.
fn bit_flipped_video(dir: &Path) -> PathBuf {
    let mut bytes = std::fs::read(synth_video(dir)).unwrap();
    let n = bytes.len();
    for i in (n / 10..n * 9 / 10).step_by(7) {
        bytes[i] ^= 0x5A;
    }
    let flipped = dir.join("flipped.mp4");
    std::fs::write(&flipped, bytes).unwrap();
    flipped
}

/// Issue 10, item 10: damage that the decoder conceals (4 bytes flipped in the middle of a
/// 20-frame MP4: every frame still decodes, FFmpeg repairs the macroblocks and only its own
/// log says so) was taken as data without a word. The run completes, warns naming the file
/// and the damaged frames, and `summary.json` lists the warning; the undamaged video gives
/// no warning.
#[test]
fn issue_10_concealed_video_damage_is_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(synth_video(dir.path())).unwrap();
    let middle = bytes.len() / 2;
    for b in &mut bytes[middle..middle + 4] {
        *b ^= 0x5A;
    }
    let damaged = dir.path().join("damaged.mp4");
    std::fs::write(&damaged, bytes).unwrap();
    let run = |video: &Path, out: &str| {
        tool()
            .arg("--sbs")
            .arg(video)
            .arg("--layout")
            .arg(dir.path().join("layout.toml"))
            .arg("--calib")
            .arg(dir.path().join("calib.toml"))
            .args(["--preset", "fast", "-o"])
            .arg(dir.path().join(out))
            .output()
            .unwrap()
    };
    let out = run(&damaged, "damaged");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("stereo-depth: warning: ") && err.contains("damaged.mp4: the video is damaged"),
        "{err}"
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("damaged/summary.json")).unwrap()).unwrap();
    let warnings = summary["warnings"].as_array().unwrap();
    assert_eq!(warnings.len(), 1, "{summary}");
    assert!(warnings[0].as_str().unwrap().contains("frame(s)"), "{summary}");

    let out = run(&dir.path().join("video.mp4"), "clean");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("warning"), "{err}");
}

/// Issue 10, item 10: a bit-flipped MP4 was taken as data. The frames that decode are
/// computed; the frame the decoder cannot read ends the run with an error naming the file
/// and the frame count the file announces.
#[test]
fn issue_10_a_bit_flipped_video_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let flipped = bit_flipped_video(dir.path());
    let out = tool()
        .arg("--sbs")
        .arg(&flipped)
        .arg("--layout")
        .arg(dir.path().join("layout.toml"))
        .arg("--calib")
        .arg(dir.path().join("calib.toml"))
        .arg("-o")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert_refused(&out, &["flipped.mp4", "video ended early", "announces 20 frames"]);
}
