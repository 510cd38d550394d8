//! The one calibration -> rectification step: what it computes, and what it refuses.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use camera_model::{Calibration, CameraModel, Distortion, ImageSize, Intrinsics, StereoRig};
use nalgebra::{Matrix3, Vector3};
use stereo_cv::mat::{crop_rect, mat_size};
use stereo_cv::opencv::core::{Mat, Rect, Scalar, CV_8UC3};
use stereo_cv::opencv::imgproc;
use stereo_cv::opencv::prelude::*;
use stereo_cv::rectify::Rectifier;

const SIZE: ImageSize = ImageSize {
    width: 320,
    height: 240,
};

/// A rig `baseline_mm` apart along `direction` (unit), right camera turned by `angle_rad`
/// about y, with radial distortion `k1`.
fn calibration(direction: Vector3<f64>, baseline_mm: f64, angle_rad: f64, k1: f64) -> Calibration {
    let k = Intrinsics::new(300.0, 300.0, 159.5, 119.5).unwrap();
    let d = Distortion::new(vec![k1, 0.0, 0.0, 0.0, 0.0]).unwrap();
    let cam = CameraModel::new(SIZE, k, d);
    let (c, s) = (angle_rad.cos(), angle_rad.sin());
    Calibration {
        rig: StereoRig {
            left: cam.clone(),
            right: cam,
            r_right_left: Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            t_right_left_mm: -direction * baseline_mm,
        },
        rectification: None,
    }
}

fn dots() -> Mat {
    let mut raw = Mat::new_rows_cols_with_default(240, 320, CV_8UC3, Scalar::all(0.0)).unwrap();
    for i in 0..40 {
        let p = stereo_cv::opencv::core::Point::new(37 * i % 320, 53 * i % 240);
        let c = Scalar::new(f64::from(i * 6), f64::from(255 - i * 6), 128.0, 0.0);
        imgproc::circle(&mut raw, p, 12, c, -1, imgproc::LINE_8, 0).unwrap();
    }
    raw
}

#[test]
fn a_raw_rig_gives_maps_q_focal_and_baseline() {
    const BASELINE_TOL_MM: f64 = 1e-9;
    let cal = calibration(Vector3::x(), 5.0, 0.02, -0.1);
    let r = Rectifier::new(&cal, SIZE).unwrap();
    assert!(r.remaps());
    assert!(
        (r.baseline_mm() - 5.0).abs() < BASELINE_TOL_MM,
        "{}",
        r.baseline_mm()
    );
    assert!(r.focal_px() > 0.0);
    // Q gives Z = f B / d at the rectified principal point.
    let q = r.q();
    let d = 10.0;
    let w = q[(3, 2)] * d + q[(3, 3)];
    let z = q[(2, 3)] / w;
    assert!((z - r.focal_px() * 5.0 / d).abs() < 1e-6, "{z}");
    // The strip of the right view is the strip of the full remap, pixel for pixel.
    let raw = dots();
    let rect = Rect::new(40, 100, 150, 50);
    let part = r.right_part(&raw, rect).unwrap();
    let full = r.right(&raw).unwrap().into_owned();
    let full_part = Mat::roi(&full, rect).unwrap().try_clone().unwrap();
    let mut diff = Mat::default();
    stereo_cv::opencv::core::absdiff(&part, &full_part, &mut diff).unwrap();
    assert_eq!(diff.data_bytes().unwrap().iter().copied().max(), Some(0));
    assert_eq!(mat_size(&r.left(&raw).unwrap()), SIZE);
}

#[test]
fn a_rectified_pair_passes_through_untouched() {
    let cal = calibration(Vector3::x(), 5.0, 0.0, 0.0);
    let r = Rectifier::new(&cal, SIZE).unwrap();
    assert!(!r.remaps());
    let raw = dots();
    assert!(matches!(r.left(&raw).unwrap(), std::borrow::Cow::Borrowed(_)));
    let c = camera_model::CropRect {
        x: 10,
        y: 20,
        width: 30,
        height: 40,
    };
    let part = r.right_part(&raw, crop_rect(c)).unwrap();
    let want = stereo_cv::mat::crop(&raw, c).unwrap();
    assert_eq!(part.data_bytes().unwrap(), want.data_bytes().unwrap());
}

#[test]
fn wrong_size_vertical_rig_and_zero_baseline_are_refused() {
    let cal = calibration(Vector3::x(), 5.0, 0.0, 0.0);
    let e = Rectifier::new(
        &cal,
        ImageSize {
            width: 640,
            height: 480,
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("320x240") && e.contains("640x480"), "{e}");
    let r = Rectifier::new(&cal, SIZE).unwrap();
    let small = Mat::new_rows_cols_with_default(24, 32, CV_8UC3, Scalar::all(0.0)).unwrap();
    let e = r.left(&small).unwrap_err().to_string();
    assert!(e.contains("32x24") && e.contains("left"), "{e}");

    let vertical = calibration(Vector3::y(), 5.0, 0.0, 0.0);
    let e = Rectifier::new(&vertical, SIZE).unwrap_err().to_string();
    assert!(e.contains("vertical"), "{e}");

    let mut zero = calibration(Vector3::x(), 5.0, 0.0, 0.0);
    let mut rect = Rectifier::new(&zero, SIZE).unwrap().rectification().clone();
    rect.p_right[(0, 3)] = 0.0;
    zero.rectification = Some(rect);
    let e = Rectifier::new(&zero, SIZE).unwrap_err().to_string();
    assert!(e.contains("baseline") && e.contains("0 mm"), "{e}");
}
