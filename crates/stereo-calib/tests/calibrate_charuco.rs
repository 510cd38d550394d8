//! Issue 14: ChArUco boards (`--target charuco`). Sets rendered by `stereo-synth` with exact
//! truth calibrate to it as well as the chessboard does, and views whose board is cut by the
//! image border are used with the corners they show.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use camera_model::StereoRig;
use opencv::core::{Point2f, Vector};
use stereo_calib::calibrate::detect::{common_charuco, Found, MIN_CHARUCO_CORNERS};
use stereo_calib::calibrate::{calibrate, Board, Settings, Source};
use stereo_cv::charuco::{Dictionary, DEFAULT_MARKER_RATIO};
use stereo_synth::chessboard::{render_chessboard, write_chessboard, ChessboardScene, Pattern};

/// The bounds for a rendered set, as for the chessboard.
const FOCAL_REL_TOL: f64 = 0.0005;
const BASELINE_REL_TOL: f64 = 0.0005;
const ROTATION_TOL_DEG: f64 = 0.02;

fn scene(views: usize, cut_views_pct: Option<f64>, supersample: usize) -> ChessboardScene {
    ChessboardScene {
        pattern: Pattern::Charuco,
        cols: 9,
        rows: 6,
        square_mm: 25.0,
        views,
        cut_views_pct,
        supersample,
        // Close enough for the 5 x 5 markers to decode at 640x480 (at 700 mm a tilted board's
        // marker cells are 2 px).
        min_distance_mm: 250.0,
        max_distance_mm: 450.0,
        ..ChessboardScene::default()
    }
}

fn settings(dir: &Path) -> Settings {
    Settings::new(
        Source::Pairs {
            left: dir.join("left_*.png").display().to_string(),
            right: dir.join("right_*.png").display().to_string(),
        },
        Board::charuco(9, 6, 25.0, DEFAULT_MARKER_RATIO, Dictionary::DEFAULT),
    )
}

/// Worst relative focal error of the four focal lengths, relative baseline error, rotation
/// error (degrees).
fn errors(est: &StereoRig, truth: &StereoRig) -> (f64, f64, f64) {
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    let (el, er, tl, tr) = (
        &est.left.intrinsics,
        &est.right.intrinsics,
        &truth.left.intrinsics,
        &truth.right.intrinsics,
    );
    let focal = [
        rel(el.fx, tl.fx),
        rel(el.fy, tl.fy),
        rel(er.fx, tr.fx),
        rel(er.fy, tr.fy),
    ]
    .into_iter()
    .fold(0.0, f64::max);
    let d = est.r_right_left * truth.r_right_left.transpose();
    let rotation_deg = ((d.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    (focal, rel(est.baseline_mm(), truth.baseline_mm()), rotation_deg)
}

/// 30 views at 4 samples per pixel, as the chessboard's 30-view test (seed 5: focal 0.020 %
/// worst, baseline 0.041 %, rotation 0.012 deg; about 40 s in the dev profile).
#[test]
fn rendered_charuco_set_meets_the_chessboard_bounds() {
    let set = render_chessboard(&scene(30, None, 4), 5).unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_chessboard(dir.path(), &set).unwrap();
    let out = calibrate(&settings(dir.path())).unwrap();
    let r = &out.report;
    assert_eq!(r.pairs_used, 30, "{:?}", r.rejected);
    let json = serde_json::to_value(r).unwrap();
    assert_eq!(json["board"]["target"], "charuco");
    assert_eq!(json["board"]["dictionary"], "DICT_5X5_100");
    assert_eq!(json["board"]["marker_mm"], 15.0);
    assert!(json["per_view"][0]["left_detector"]
        .as_str()
        .unwrap()
        .starts_with("charuco"));
    let (focal, baseline, rotation) = errors(&out.calibration.rig, &set.rig);
    eprintln!(
        "charuco, 30 views: focal {:.4} % worst, baseline {:.4} %, rotation {:.4} deg, RMS {:.3} px",
        100.0 * focal,
        100.0 * baseline,
        rotation,
        r.rms_px
    );
    assert!(focal <= FOCAL_REL_TOL, "focal off by {:.4} %", 100.0 * focal);
    assert!(
        baseline <= BASELINE_REL_TOL,
        "baseline off by {:.4} %",
        100.0 * baseline
    );
    assert!(rotation <= ROTATION_TOL_DEG, "rotation off by {rotation} deg");
    assert!(r.rms_px < 0.1, "a noise-free render fits to {} px", r.rms_px);
}

#[test]
fn a_set_cut_by_the_image_border_in_half_of_the_views_uses_every_view() {
    let views = 12;
    let set = render_chessboard(&scene(views, Some(50.0), 2), 3).unwrap();
    let cut = set.views.iter().filter(|v| v.cut).count();
    assert_eq!(cut, views / 2, "half of the rendered views are cut");
    let dir = tempfile::tempdir().unwrap();
    write_chessboard(dir.path(), &set).unwrap();
    let out = calibrate(&settings(dir.path())).unwrap();
    let r = &out.report;
    assert!(r.rejected.is_empty(), "{:?}", r.rejected);
    assert_eq!(r.pairs_used, views);
    let (focal, baseline, rotation) = errors(&out.calibration.rig, &set.rig);
    eprintln!(
        "charuco, {views} views ({cut} cut): focal {:.4} % worst, baseline {:.4} %, rotation {:.4} deg",
        100.0 * focal,
        100.0 * baseline,
        rotation
    );
    // Twelve views at 2 samples per pixel, half of them showing part of the board (seed 3:
    // focal 0.14 %, baseline 0.09 %): held to 0.2 %; the 0.05 % bound is the 30-view test's.
    assert!(
        focal <= 0.002 && baseline <= 0.002,
        "focal {focal}, baseline {baseline}"
    );
}

fn found(ids: &[i32]) -> Found {
    Found {
        corners: ids
            .iter()
            .map(|&i| Point2f::new(10.0 * i as f32, 5.0))
            .collect::<Vector<Point2f>>(),
        ids: Some(ids.to_vec()),
        method: "charuco".into(),
    }
}

#[test]
fn a_pair_with_too_few_or_collinear_common_corners_is_refused_with_the_reason() {
    let board = Board::charuco(9, 6, 25.0, DEFAULT_MARKER_RATIO, Dictionary::DEFAULT);
    // Common ids 0..=4 only: five, fewer than six.
    let e = common_charuco(&found(&[0, 1, 2, 3, 4, 5]), &found(&[0, 1, 2, 3, 4, 20]), &board).unwrap_err();
    assert!(
        e.contains("5 ChArUco corners seen in both") && e.contains("fewer than 6"),
        "{e}"
    );
    // Seven in both, all on row 0.
    let row: Vec<i32> = (0..7).collect();
    let e = common_charuco(&found(&row), &found(&row), &board).unwrap_err();
    assert!(e.contains("lie on one line"), "{e}");
    // Two rows: kept, right corners matched by id, not by position in the list.
    let (ids, l, r) = common_charuco(
        &found(&[0, 1, 2, 9, 10, 11, 30]),
        &found(&[11, 10, 9, 2, 1, 0]),
        &board,
    )
    .unwrap();
    assert_eq!(ids, vec![0, 1, 2, 9, 10, 11]);
    assert!(ids.len() >= MIN_CHARUCO_CORNERS);
    // `found` puts each corner at a position given by its id: matched by id, they agree.
    use opencv::prelude::*;
    assert_eq!(l.to_vec(), r.to_vec());
}
