//! Rendered chessboards checked against their own truth with OpenCV's detector.
#![allow(clippy::unwrap_used)]

use nalgebra::Point2;
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_COUNT, TermCriteria_EPS, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use stereo_synth::chessboard::{render_chessboard, write_chessboard, ChessboardScene};

/// Mean distance between detected (cornerSubPix) and projected true corners must stay below.
const MEAN_TOL_PX: f64 = 0.1;

fn detect(img: &Mat, cols: i32, rows: i32) -> Option<Vec<Point2<f64>>> {
    let mut corners = Vector::<Point2f>::new();
    let found = calib3d::find_chessboard_corners(
        img,
        Size::new(cols, rows),
        &mut corners,
        calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_NORMALIZE_IMAGE,
    )
    .unwrap();
    if !found {
        return None;
    }
    imgproc::corner_sub_pix(
        img,
        &mut corners,
        Size::new(5, 5),
        Size::new(-1, -1),
        TermCriteria::new(TermCriteria_COUNT + TermCriteria_EPS, 100, 1e-4).unwrap(),
    )
    .unwrap();
    Some(
        corners
            .iter()
            .map(|p| Point2::new(f64::from(p.x), f64::from(p.y)))
            .collect(),
    )
}

/// Errors between detected and true corners, allowing the detector's reversed order.
fn errors(found: &[Point2<f64>], truth: &[Option<Point2<f64>>]) -> Vec<f64> {
    let truth: Vec<Point2<f64>> = truth.iter().map(|p| p.unwrap()).collect();
    let forward: Vec<f64> = found.iter().zip(&truth).map(|(a, b)| (a - b).norm()).collect();
    let backward: Vec<f64> = found
        .iter()
        .zip(truth.iter().rev())
        .map(|(a, b)| (a - b).norm())
        .collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    if mean(&forward) <= mean(&backward) {
        forward
    } else {
        backward
    }
}

#[test]
fn detected_corners_match_the_projected_truth() {
    let scene = ChessboardScene {
        views: 4,
        ..ChessboardScene::default()
    };
    let set = render_chessboard(&scene, 5).unwrap();
    let mut all = Vec::new();
    for (i, v) in set.views.iter().enumerate() {
        assert!(!v.partial);
        for (img, truth) in [(&v.left, &v.corners_left), (&v.right, &v.corners_right)] {
            let found = detect(img, scene.cols as i32, scene.rows as i32)
                .unwrap_or_else(|| panic!("board not found in view {}", i + 1));
            let e = errors(&found, truth);
            let m = e.iter().sum::<f64>() / e.len() as f64;
            let sq = (truth[0].unwrap() - truth[1].unwrap()).norm();
            let tilt = (v.r_left_board * nalgebra::Vector3::z()).z.acos().to_degrees();
            eprintln!(
                "view {}: mean {m:.4} max {:.4}  z {:.0} mm tilt {tilt:.0} deg square {sq:.1} px",
                i + 1,
                e.iter().cloned().fold(0.0, f64::max),
                v.t_left_board_mm.z
            );
            all.extend(e);
        }
    }
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    let max = all.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "corner error over {} corners: mean {mean:.4} px, max {max:.4} px",
        all.len()
    );
    assert!(mean < MEAN_TOL_PX, "mean corner error {mean} px");
}

#[test]
fn partial_views_are_kept_on_request_and_files_are_written() {
    let scene = ChessboardScene {
        views: 6,
        keep_partial: true,
        width: 320,
        height: 240,
        left: stereo_synth::chessboard::CameraParams {
            fx: 260.0,
            fy: 259.0,
            cx: 161.0,
            cy: 121.0,
            distortion: vec![-0.2, 0.05, 0.0, 0.0, 0.0],
        },
        right: stereo_synth::chessboard::CameraParams {
            fx: 258.0,
            fy: 258.0,
            cx: 158.0,
            cy: 119.0,
            distortion: vec![-0.15, 0.03, 0.0, 0.0, 0.0],
        },
        supersample: 2,
        ..ChessboardScene::default()
    };
    let set = render_chessboard(&scene, 2).unwrap();
    assert!(
        set.views.iter().any(|v| v.partial),
        "with keep_partial some views should be partial"
    );
    // Partial views really lose corners, and full views keep them all.
    let missing = |v: &stereo_synth::chessboard::BoardView| {
        v.corners_left
            .iter()
            .chain(&v.corners_right)
            .filter(|c| c.is_none())
            .count()
    };
    assert!(set.views.iter().filter(|v| v.partial).any(|v| missing(v) > 0));
    assert!(set.views.iter().filter(|v| !v.partial).all(|v| missing(v) == 0));
    let dir = tempfile::tempdir().unwrap();
    write_chessboard(dir.path(), &set).unwrap();
    for name in [
        "left_01.png",
        "right_06.png",
        "truth.toml",
        "truth.yml",
        "board_poses.csv",
        "corners.csv",
    ] {
        assert!(dir.path().join(name).is_file(), "{name} missing");
    }
    let cal = camera_model::Calibration::load(&dir.path().join("truth.toml")).unwrap();
    assert_eq!(cal.rig, set.rig);
    // truth.yml reads back through OpenCV with the same numbers.
    let fs = opencv::core::FileStorage::new(
        dir.path().join("truth.yml").to_str().unwrap(),
        opencv::core::FileStorage_READ,
        "",
    )
    .unwrap();
    let m1 = fs.get("M1").unwrap().mat().unwrap();
    let back: nalgebra::Matrix3<f64> = stereo_cv::mat::to_smatrix(&m1).unwrap();
    assert_eq!(back, set.rig.left.intrinsics.matrix());
    let poses = fs.get("board_poses").unwrap().mat().unwrap();
    assert_eq!((poses.rows(), poses.cols()), (6, 6));
    assert_eq!(fs.get("board_cols").unwrap().to_i32().unwrap(), 9);
}
