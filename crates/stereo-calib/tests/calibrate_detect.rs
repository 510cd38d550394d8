//! Detection tries harder on hard views and says why it gave up.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use opencv::core::{Mat, Rect, Scalar, Size, CV_8UC1};
use opencv::imgcodecs;
use opencv::imgproc;
use opencv::prelude::*;
use stereo_calib::calibrate::detect::{detect, match_order, SubPixWindow};
use stereo_calib::calibrate::{Board, Detector};
use stereo_cv::testdata::require;

const BOARD: Board = Board::chessboard(9, 6, 24.23);

fn grey(path: &std::path::Path) -> Mat {
    imgcodecs::imread(path.to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap()
}

/// The view shrunk by `scale` into a dark canvas of the same size, low contrast.
fn small_dim(img: &Mat, scale: f64, contrast: f64) -> Mat {
    let mut small = Mat::default();
    imgproc::resize(
        img,
        &mut small,
        Size::default(),
        scale,
        scale,
        imgproc::INTER_AREA,
    )
    .unwrap();
    let mut dim = Mat::default();
    small.convert_to(&mut dim, -1, contrast, 20.0).unwrap();
    let mut canvas =
        Mat::new_rows_cols_with_default(img.rows(), img.cols(), CV_8UC1, Scalar::all(20.0)).unwrap();
    let mut roi = Mat::roi_mut(&mut canvas, Rect::new(40, 30, dim.cols(), dim.rows())).unwrap();
    dim.copy_to(&mut roi).unwrap();
    canvas
}

/// Shrink factor that makes the board small (squares of ~6 px) ...
const SMALL: f64 = 0.25;
/// ... placed at this offset in the canvas.
const OFFSET: (f32, f32) = (40.0, 30.0);
/// Fallback corners agree with the full-size corners (mapped down) to this RMS and this
/// maximum, in pixels of the small image.
const CORNER_RMS_TOL_PX: f32 = 0.25;
const CORNER_MAX_TOL_PX: f32 = 0.75;

#[test]
fn small_boards_are_found_by_the_fallbacks_and_stay_accurate() {
    let Some(dir) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let (mut plain_classic, mut found, mut by_fallback) = (0, 0, 0);
    for n in 1..=29 {
        let img = grey(&dir.join(format!("left{n}.jpg")));
        let full = detect(&img, &BOARD, Detector::Classic, SubPixWindow::Auto, None)
            .unwrap()
            .unwrap();
        let hard = small_dim(&img, SMALL, 1.0);
        let d = detect(&hard, &BOARD, Detector::Auto, SubPixWindow::Auto, None).unwrap();
        let Ok(f) = d else { continue };
        found += 1;
        if f.method == "classic" {
            plain_classic += 1;
        } else {
            by_fallback += 1;
        }
        // SB may report the board rotated by 180 degrees (reversed list): compare in one order.
        let corners = match_order(&full.corners, &f.corners);
        let s = SMALL as f32;
        let errors: Vec<f32> = full
            .corners
            .iter()
            .zip(corners.iter())
            .map(|(a, b)| {
                let (ex, ey) = ((a.x + 0.5) * s - 0.5 + OFFSET.0, (a.y + 0.5) * s - 0.5 + OFFSET.1);
                ((ex - b.x).powi(2) + (ey - b.y).powi(2)).sqrt()
            })
            .collect();
        let rms = (errors.iter().map(|e| e * e).sum::<f32>() / errors.len() as f32).sqrt();
        let max = errors.iter().copied().fold(0.0, f32::max);
        assert!(
            rms < CORNER_RMS_TOL_PX,
            "view {n} ({}): corners off by {rms} px RMS",
            f.method
        );
        assert!(
            max < CORNER_MAX_TOL_PX,
            "view {n} ({}): a corner off by {max} px",
            f.method
        );
    }
    assert!(found >= 27, "found {found} of 29");
    assert!(by_fallback >= 10, "only {by_fallback} views needed a fallback");
    assert!(plain_classic < found);
}

#[test]
fn a_view_without_a_board_says_what_was_tried() {
    let blank = Mat::new_rows_cols_with_default(120, 160, CV_8UC1, Scalar::all(128.0)).unwrap();
    let why = detect(&blank, &BOARD, Detector::Auto, SubPixWindow::Auto, None)
        .unwrap()
        .unwrap_err();
    for attempt in [
        "classic",
        "sb",
        "classic+equalised",
        "sb+equalised",
        "classic+scale 2",
        "sb+scale 2",
    ] {
        assert!(why.contains(attempt), "{why}");
    }
    assert!(why.contains("no 9x6 board"), "{why}");
}

#[test]
fn a_pair_without_a_board_is_rejected_with_the_side_file_and_attempts() {
    use stereo_calib::calibrate::{calibrate, Settings, Source};
    let Some(src) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for n in 1..=7 {
        for side in ["left", "right"] {
            let name = format!("{side}{n}.jpg");
            std::fs::copy(src.join(&name), dir.path().join(&name)).unwrap();
        }
    }
    // The right view of pair 7 shows no board (the lens cap was on).
    let blank = Mat::new_rows_cols_with_default(360, 640, CV_8UC1, Scalar::all(90.0)).unwrap();
    let path = dir.path().join("right7.jpg");
    assert!(imgcodecs::imwrite(path.to_str().unwrap(), &blank, &opencv::core::Vector::new()).unwrap());
    let settings = Settings::new(
        Source::Pairs {
            left: dir.path().join("left*.jpg").display().to_string(),
            right: dir.path().join("right*.jpg").display().to_string(),
        },
        BOARD,
    );
    let r = calibrate(&settings).unwrap().report;
    assert_eq!((r.pairs_total, r.pairs_used), (7, 6));
    assert_eq!(r.rejected.len(), 1);
    let why = &r.rejected[0];
    assert_eq!(why.pair, "7");
    assert!(
        why.reason.starts_with("right ") && why.reason.contains("right7.jpg"),
        "{}",
        why.reason
    );
    assert!(why.reason.contains("tried classic, sb"), "{}", why.reason);
    assert!(!why.reason.contains("left"), "{}", why.reason);
}
