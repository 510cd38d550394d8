//! Bad input: a clear message naming the files, a non-zero exit code, and nothing written
//! (an existing output file is left as it was).

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use stereo_cv::testdata::require;

const OLD: &str = "previous calibration, must survive a failed run\n";

fn copy_pairs(src: &Path, dst: &Path, numbers: &[u32]) {
    for n in numbers {
        for side in ["left", "right"] {
            std::fs::copy(
                src.join(format!("{side}{n}.jpg")),
                dst.join(format!("{side}{n}.jpg")),
            )
            .unwrap();
        }
    }
}

/// Run the binary on `dir/left*` + `dir/right*` with an existing `calib.toml` and report.
fn run(dir: &Path, extra: &[&str]) -> (Output, PathBuf) {
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("calib.toml"), OLD).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.join("left*"))
        .arg("--right")
        .arg(dir.join("right*"))
        .args(["--square-mm", "24.23", "-q"])
        .arg("-o")
        .arg(out.join("calib.toml"))
        .arg("--report")
        .arg(out.join("report.json"))
        .arg("--preview")
        .arg(out.join("preview"))
        .args(extra)
        .output()
        .unwrap();
    (o, out)
}

fn assert_failed_cleanly(o: &Output, out: &Path, must_contain: &[&str]) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "should fail; stderr: {err}");
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for m in must_contain {
        assert!(err.contains(m), "stderr lacks {m:?}: {err}");
    }
    assert_eq!(std::fs::read_to_string(out.join("calib.toml")).unwrap(), OLD);
    assert!(!out.join("report.json").exists());
    assert!(!out.join("preview").exists());
    let names: Vec<String> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["calib.toml".to_owned()], "stray files");
    err
}

#[test]
fn no_board_anywhere_names_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for n in 1..=3 {
        for side in ["left", "right"] {
            let bytes: Vec<u8> = (0..160 * 120).map(|_| rng.gen::<u8>()).collect();
            let img = Mat::from_slice(&bytes)
                .unwrap()
                .reshape(1, 120)
                .unwrap()
                .try_clone()
                .unwrap();
            let path = dir.path().join(format!("{side}{n}.png"));
            assert!(imgcodecs::imwrite(path.to_str().unwrap(), &img, &Vector::new()).unwrap());
        }
    }
    let (o, out) = run(dir.path(), &["--board", "9x6"]);
    assert_failed_cleanly(&o, &out, &["no 9x6 chessboard", "left1.png", "right3.png"]);
}

#[test]
fn a_board_size_that_never_matches_suggests_the_inner_corner_count() {
    let Some(src) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    copy_pairs(&src, dir.path(), &[1, 2]);
    // 10x7 is the square count of the 9x6 board.
    let (o, out) = run(dir.path(), &["--board", "10x7", "--detector", "classic"]);
    assert_failed_cleanly(&o, &out, &["no 10x7 chessboard", "left1.jpg", "--board 9x6"]);
}

#[test]
fn a_board_size_that_matches_a_sub_pattern_is_refused_not_written() {
    // 7x5 inner corners fit inside the real 9x6 board in some views; the resulting fit is
    // meaningless (stereo RMS of tens of pixels) and must not be written.
    let Some(src) = require("calib/opencv-9x6") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(&src).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "jpg") {
            std::fs::copy(&p, dir.path().join(p.file_name().unwrap())).unwrap();
        }
    }
    let (o, out) = run(dir.path(), &["--board", "7x5"]);
    assert_failed_cleanly(&o, &out, &["does not fit the corners", "check --board"]);
}

#[test]
fn images_of_different_sizes_are_refused_by_name() {
    let (Some(web), Some(cv)) = (require("calib/webcam-9x6-24mm"), require("calib/opencv-9x6")) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    copy_pairs(&web, dir.path(), &[1, 2, 3, 4, 5]);
    // A 640x480 pair among 640x360 ones.
    for side in ["left", "right"] {
        std::fs::copy(
            cv.join(format!("{side}01.jpg")),
            dir.path().join(format!("{side}6.jpg")),
        )
        .unwrap();
    }
    let (o, out) = run(dir.path(), &["--board", "9x6"]);
    assert_failed_cleanly(
        &o,
        &out,
        &["image sizes differ", "left6.jpg", "640x480", "640x360"],
    );
}

#[test]
fn an_unreadable_image_is_named() {
    let Some(web) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    copy_pairs(&web, dir.path(), &[1, 2, 3, 4, 5]);
    std::fs::write(dir.path().join("right4.jpg"), b"this is not a JPEG").unwrap();
    let (o, out) = run(dir.path(), &["--board", "9x6"]);
    assert_failed_cleanly(&o, &out, &["right4.jpg", "not a readable image"]);
}

#[test]
fn too_few_usable_pairs_lists_every_rejection() {
    let Some(web) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    copy_pairs(&web, dir.path(), &[1, 2, 3]);
    std::fs::copy(web.join("left9.jpg"), dir.path().join("left9.jpg")).unwrap();
    let (o, out) = run(dir.path(), &["--board", "9x6", "--min-pairs", "5"]);
    assert_failed_cleanly(
        &o,
        &out,
        &["only 3 usable pair(s), at least 5", "left9.jpg", "no right image"],
    );
}

#[test]
fn a_missing_square_size_is_a_usage_error() {
    let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .args(["--left", "a*", "--right", "b*", "--board", "9x6", "-o", "x.toml"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--square-mm"));
    for bad in ["--square-mm=0", "--square-mm=-3"] {
        let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
            .args(["--left", "a*", "--right", "b*", "--board", "9x6", "-o", "x.toml"])
            .arg(bad)
            .output()
            .unwrap();
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains("square"), "{e}");
    }
}

#[test]
fn strict_mode_fails_a_poor_calibration_but_still_writes_it() {
    let Some(web) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // Five pairs: below the six a "usable" verdict needs.
    copy_pairs(&web, dir.path(), &[1, 2, 3, 4, 5]);
    let (o, out) = run(dir.path(), &["--board", "9x6", "--strict"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["verdict"]["level"], "poor");
    assert!(report["verdict"]["reason"]
        .as_str()
        .unwrap()
        .contains("5 pairs used < 6"));
    assert_ne!(std::fs::read_to_string(out.join("calib.toml")).unwrap(), OLD);
}

/// Two pairs of the shipped synthetic set, copied into `dir`.
fn synthetic_pairs(dir: &Path) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/synthetic-9x6");
    for n in ["01", "02"] {
        for side in ["left", "right"] {
            let name = format!("{side}_{n}.png");
            std::fs::copy(src.join(&name), dir.join(&name)).unwrap();
        }
    }
}

fn calibrate_with(dir: &Path, outputs: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.join("left_*.png"))
        .arg("--right")
        .arg(dir.join("right_*.png"))
        .args(["--board", "9x6", "--square-mm", "25", "-q"])
        .args(outputs)
        .output()
        .unwrap()
}

/// Issue 10, item 2: `-o` equal to an input image replaced it.
#[test]
fn issue_10_an_output_never_replaces_an_input_image() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_pairs(dir.path());
    let image = dir.path().join("left_02.png");
    let before = std::fs::read(&image).unwrap();
    for flag in ["-o", "--report", "--opencv-yaml"] {
        let o = calibrate_with(dir.path(), &[flag.as_ref(), image.as_os_str()]);
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(&format!("{flag} ")) && err.contains("is the input --left"),
            "{err}"
        );
        assert_eq!(std::fs::read(&image).unwrap(), before);
    }
    // Previews into the images' folder would mix with the views.
    let o = calibrate_with(dir.path(), &["--preview".as_ref(), dir.path().as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--preview") && err.contains("folder of the input"),
        "{err}"
    );
}

/// Issue 10, item 8: "File exists (os error 17)" for an output folder that is a file, and a
/// file output that is a folder.
#[test]
fn issue_10_file_and_folder_outputs_of_the_wrong_kind_are_named() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_pairs(dir.path());
    let out = tempfile::tempdir().unwrap();
    let file = out.path().join("ros");
    std::fs::write(&file, "x").unwrap();
    let o = calibrate_with(dir.path(), &["--ros-dir".as_ref(), file.as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("is a file; --ros-dir takes a folder"), "{err}");
    let o = calibrate_with(dir.path(), &["-o".as_ref(), out.path().as_os_str()]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("is a folder; -o takes a file name"), "{err}");
}

/// Issue 10, item 2: `convert` onto its own input replaced it.
#[test]
fn issue_10_convert_onto_its_own_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../calib-data/synthetic-9x6/truth.toml");
    let rig = dir.path().join("rig.toml");
    std::fs::copy(&src, &rig).unwrap();
    let before = std::fs::read(&rig).unwrap();
    let convert = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
            .arg("convert")
            .args(args)
            .output()
            .unwrap()
    };
    let o = convert(&[
        "--from".as_ref(),
        rig.as_os_str(),
        "--to".as_ref(),
        rig.as_os_str(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--to") && err.contains("is the input --from"),
        "{err}"
    );
    assert_eq!(std::fs::read(&rig).unwrap(), before);
    // A ROS folder converted into itself.
    let ros = dir.path().join("ros");
    assert!(convert(&[
        "--from".as_ref(),
        rig.as_os_str(),
        "--to".as_ref(),
        ros.as_os_str(),
        "--to-format".as_ref(),
        "ros".as_ref()
    ])
    .status
    .success());
    let left = std::fs::read(ros.join("left.yaml")).unwrap();
    let o = convert(&[
        "--from".as_ref(),
        ros.as_os_str(),
        "--to".as_ref(),
        ros.as_os_str(),
        "--to-format".as_ref(),
        "ros".as_ref(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("would replace the input --from"), "{err}");
    assert_eq!(std::fs::read(ros.join("left.yaml")).unwrap(), left);
}

/// Issue 10, item 8: `--subpix-window 1000` reached the user as cornerSubPix's assertion.
#[test]
fn issue_10_a_subpix_window_wider_than_the_corner_spacing_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_pairs(dir.path());
    let out = dir.path().join("out.toml");
    let o = calibrate_with(
        dir.path(),
        &[
            "--subpix-window".as_ref(),
            "1000".as_ref(),
            "-o".as_ref(),
            out.as_os_str(),
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--subpix-window") && err.contains("1000 px") && err.contains("apart"),
        "{err}"
    );
    assert!(!err.contains("Assertion"), "{err}");
    assert!(!out.exists());
}

/// Issue 10, item 10: a 100x100 board failed only after every detector had searched every
/// view (43 s); it cannot appear whole in a 640x480 image at all.
#[test]
fn issue_10_a_board_too_large_for_the_images_fails_before_detection() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_pairs(dir.path());
    let out = dir.path().join("out.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.path().join("left_*.png"))
        .arg("--right")
        .arg(dir.path().join("right_*.png"))
        .args(["--board", "100x100", "--square-mm", "25", "-q", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--board") && err.contains("cannot appear whole in the 640x480 images"),
        "{err}"
    );
    assert!(!out.exists());
}

/// Issue 10, item 9: a 1280x960 view where a 10x7 board runs out of the frame kept
/// findChessboardCorners busy for more than six minutes. Every attempt now has a time
/// budget; the attempt that ran out of it is stopped and named in the rejection.
#[test]
fn issue_10_a_board_running_out_of_the_view_is_rejected_within_the_budget() {
    use stereo_synth::chessboard::{render_chessboard, write_chessboard, ChessboardScene};
    let dir = tempfile::tempdir().unwrap();
    let scene = ChessboardScene {
        cols: 10,
        rows: 7,
        views: 1,
        width: 1280,
        height: 960,
        min_distance_mm: 150.0,
        max_distance_mm: 350.0,
        keep_partial: true,
        // One sample per pixel: rendering stays quick, the search is as slow.
        supersample: 1,
        sensor: stereo_synth::render::Sensor {
            blur_px: 0.0,
            noise_sigma: 4.0,
        },
        ..ChessboardScene::default()
    };
    // Seed 1's first view: the board leaves the top and right edges of both images, and
    // the classic detector searches it for minutes without a budget.
    let set = render_chessboard(&scene, 1).unwrap();
    assert!(set.views[0].partial, "the test view must run out of the image");
    write_chessboard(dir.path(), &set).unwrap();
    let out = dir.path().join("out.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.path().join("left_*.png"))
        .arg("--right")
        .arg(dir.path().join("right_*.png"))
        .args([
            "--board",
            "10x7",
            "--square-mm",
            "25",
            "-q",
            "--detect-budget-s",
            "1",
        ])
        .args(["--detector", "classic", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // Which copy of the image runs out first (half size or full size) depends on the
    // machine; after it, the detector is skipped on the remaining copies.
    assert!(
        err.contains("left_01.png") && err.contains("out of its 1 s time budget"),
        "{err}"
    );
    assert!(err.contains("classic+equalised skipped"), "{err}");
    assert!(!out.exists());
}

#[test]
fn issue_10_a_negative_detection_budget_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_pairs(dir.path());
    let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.path().join("left_*.png"))
        .arg("--right")
        .arg(dir.path().join("right_*.png"))
        .args([
            "--board",
            "9x6",
            "--square-mm",
            "25",
            "-q",
            "--detect-budget-s=-1",
            "-o",
        ])
        .arg(dir.path().join("out.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--detect-budget-s") && err.contains("0 or more"),
        "{err}"
    );
}

/// Issue 14: `--circle-diameter-mm` belongs to circle grids, and a diameter the grid cannot
/// have (circles touching or overlapping their neighbours) is refused before detection.
#[test]
fn issue_14_a_circle_diameter_the_grid_cannot_have_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    synthetic_pairs(dir.path());
    for (target, diameter, expected) in [
        ("chessboard", "5", "is for circle grids"),
        (
            "circles",
            "25",
            "below the distance between neighbouring centres (25.000 mm)",
        ),
        (
            "acircles",
            "0",
            "below the distance between neighbouring centres (35.355 mm)",
        ),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
            .arg("--left")
            .arg(dir.path().join("left_*.png"))
            .arg("--right")
            .arg(dir.path().join("right_*.png"))
            .args(["--board", "9x6", "--square-mm", "25", "-q", "--target", target])
            .args(["--circle-diameter-mm", diameter, "-o"])
            .arg(dir.path().join("out.toml"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(1), "{target}: {err}");
        assert!(
            err.contains("--circle-diameter-mm") && err.contains(expected),
            "{target}: {err}"
        );
        assert!(!dir.path().join("out.toml").exists());
    }
}
