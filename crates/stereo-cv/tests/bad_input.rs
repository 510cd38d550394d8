//! Bad input at the OpenCV edge (issue 10): each case fails with a message that names the
//! value and the rule, never an OpenCV assertion, a panic or a signal.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions
use std::path::{Path, PathBuf};

use camera_model::ImageSize;
use stereo_cv::rectify::Rectifier;

fn repo_file(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

/// The shipped truth calibration with `edit` applied to its text.
fn calibration_with(edit: impl Fn(&str) -> String) -> Result<camera_model::Calibration, String> {
    let text = std::fs::read_to_string(repo_file("calib-data/synthetic-9x6/truth.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rig.toml");
    std::fs::write(&path, edit(&text)).unwrap();
    calib_io::load_calibration(&[path], None).map_err(|e| e.to_string())
}

fn without_rectification(text: &str) -> String {
    let start = text
        .find("[rectification]")
        .expect("truth.toml has a rectification");
    text[..start].to_string()
}

fn rectifier_error(calib: &camera_model::Calibration) -> String {
    let e = Rectifier::new(calib, ImageSize::new(640, 480).unwrap()).unwrap_err();
    format!("{e}")
}

#[test]
fn the_shipped_calibration_rectifies() {
    let calib = calibration_with(without_rectification).unwrap();
    assert!(Rectifier::new(&calib, ImageSize::new(640, 480).unwrap()).is_ok());
}

/// Issue 10, item 5: a zero baseline without a rectification section reached OpenCV's
/// `Assertion failed nt > 0.0 in cvStereoRectify`; with one, depth came out 0 mm everywhere.
#[test]
fn issue_10_zero_baseline_is_refused_with_the_rule() {
    let zero = |t: &str| {
        t.replace(
            "translation_right_from_left_mm = [-60.0, 0.6, 0.9]",
            "translation_right_from_left_mm = [0.0, 0.0, 0.0]",
        )
    };
    for calib in [
        calibration_with(|t| without_rectification(&zero(t))),
        calibration_with(zero),
    ] {
        match calib {
            // Refused at load is as good as refused by the rectifier.
            Err(e) => assert!(e.contains("baseline") || e.contains("translation"), "{e}"),
            Ok(calib) => {
                let e = rectifier_error(&calib);
                assert!(e.contains("baseline is 0 mm"), "{e}");
                assert!(!e.contains("Assertion"), "{e}");
            }
        }
    }
}

#[test]
fn non_finite_rig_values_are_refused() {
    for (from, to) in [
        (
            "translation_right_from_left_mm = [-60.0, 0.6, 0.9]",
            "translation_right_from_left_mm = [nan, 0.6, 0.9]",
        ),
        (
            "translation_right_from_left_mm = [-60.0, 0.6, 0.9]",
            "translation_right_from_left_mm = [inf, 0.6, 0.9]",
        ),
        ("[[520.0, 0.0, 322.3]", "[[0.0, 0.0, 322.3]"),
    ] {
        match calibration_with(|t| without_rectification(&t.replace(from, to))) {
            Err(e) => assert!(!e.is_empty()),
            Ok(calib) => {
                let e = rectifier_error(&calib);
                assert!(!e.contains("Assertion"), "{to}: {e}");
                assert!(e.contains("finite") || e.contains("positive"), "{to}: {e}");
            }
        }
    }
}

/// Issue 10, item 8: an image at a non-UTF-8 path (which OpenCV cannot open by name) is read
/// like any other, and the checks on its bytes still run (a PFM is refused naming it).
#[cfg(unix)]
#[test]
fn issue_10_an_image_at_a_non_utf8_path_is_read() {
    use std::ffi::OsStr;
    use std::os::unix::ffi::OsStrExt;
    use stereo_cv::opencv::imgcodecs;
    use stereo_cv::opencv::prelude::*;
    let dir = tempfile::tempdir().unwrap();
    let src = repo_file("calib-data/synthetic-9x6/left_01.png");
    let odd = dir.path().join(OsStr::from_bytes(b"left-\xff.png"));
    std::fs::copy(&src, &odd).unwrap();
    let a = stereo_cv::io::read_image(&src, imgcodecs::IMREAD_GRAYSCALE).unwrap();
    let b = stereo_cv::io::read_image(&odd, imgcodecs::IMREAD_GRAYSCALE).unwrap();
    assert_eq!((a.cols(), a.rows()), (b.cols(), b.rows()));
    assert_eq!(a.data_bytes().unwrap(), b.data_bytes().unwrap());
    let pfm = dir.path().join(OsStr::from_bytes(b"d-\xff.pfm"));
    stereo_cv::io::write_pfm(&pfm, &stereo_cv::io::FloatImage::new(4, 4, 1.0)).unwrap();
    let e = stereo_cv::io::read_image(&pfm, imgcodecs::IMREAD_GRAYSCALE)
        .unwrap_err()
        .to_string();
    assert!(e.contains("d-") && e.contains("PFM float map"), "{e}");
}
