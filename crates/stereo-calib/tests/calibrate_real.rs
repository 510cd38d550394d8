//! The two real chessboard sets reach (or beat) the figures of OpenCV's Python bindings,
//! and the binary writes every output format.

// Tests may unwrap, helpers included (the workspace lint is for library code).
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use camera_model::Calibration;
use stereo_calib::calibrate::detect::SubPixWindow;
use stereo_calib::calibrate::{calibrate, Board, Settings, Source};
use stereo_cv::testdata::require;

/// OpenCV 5.1 (Python) on opencv-9x6 with an 11 x 11 cornerSubPix window (data README).
const PEER_9X6_RMS_PX: f64 = 0.447;
const PEER_9X6_BASELINE: f64 = 3.345;
/// "Within 2 % of the peer".
const RMS_REL_TOL: f64 = 0.02;
const DY_MEAN_MAX_PX: f64 = 0.15;
const WEBCAM_BASELINE_MM: f64 = 94.0;
const BASELINE_REL_TOL: f64 = 0.01;
const WEBCAM_RMS_MAX_PX: f64 = 0.26;

fn settings(dir: &Path, square_mm: f64, window: SubPixWindow, reject_outliers: bool) -> Settings {
    let source = Source::Pairs {
        left: dir.join("left*.jpg").display().to_string(),
        right: dir.join("right*.jpg").display().to_string(),
    };
    let board = Board::chessboard(9, 6, square_mm);
    let mut settings = Settings::new(source, board);
    settings.subpix_window = window;
    settings.solve.reject_outliers = reject_outliers;
    settings
}

#[test]
fn opencv_sample_uses_all_pairs_and_beats_the_peer() {
    let Some(dir) = require("calib/opencv-9x6") else {
        return;
    };
    let r = calibrate(&settings(&dir, 1.0, SubPixWindow::Auto, true))
        .unwrap()
        .report;
    assert_eq!(r.pairs_total, 13);
    assert_eq!(r.pairs_used, 13, "rejected: {:?}", r.rejected);
    assert!(r.rejected.is_empty());
    // Not worse than the peer (our window adapts to the square size: it is in fact ~0.20 px).
    assert!(
        r.rms_px <= PEER_9X6_RMS_PX * (1.0 + RMS_REL_TOL),
        "stereo RMS {}",
        r.rms_px
    );
    assert!(
        r.rectified_y_error_mean_px <= DY_MEAN_MAX_PX,
        "dy {}",
        r.rectified_y_error_mean_px
    );
    assert!((r.baseline_mm - PEER_9X6_BASELINE).abs() / PEER_9X6_BASELINE < BASELINE_REL_TOL);
    for c in [&r.left, &r.right] {
        for s in [c.std_fx_px, c.std_fy_px, c.std_cx_px, c.std_cy_px] {
            assert!(s.is_finite() && s > 0.0 && s < 5.0, "std {s}");
        }
    }
    assert_eq!(r.per_view.len(), 13);
}

#[test]
fn opencv_sample_with_the_peers_window_reproduces_the_peer() {
    let Some(dir) = require("calib/opencv-9x6") else {
        return;
    };
    // The peer's 11 x 11 window spans neighbouring corners on this set; pair 02 then fits
    // at 1.2 px, more than 3x the median, and the outlier rule drops it ...
    let peer = |reject_outliers| {
        let mut s = settings(&dir, 1.0, SubPixWindow::Fixed(11), reject_outliers);
        s.solve.refine_intrinsics = false; // the peer keeps the per-camera intrinsics
        calibrate(&s).unwrap().report
    };
    let r = peer(true);
    assert_eq!(r.pairs_used, 12);
    assert_eq!(r.rejected.len(), 1);
    assert_eq!(r.rejected[0].pair, "02");
    assert!(
        r.rejected[0].reason.contains("outlier"),
        "{}",
        r.rejected[0].reason
    );
    assert!(r.rms_px < PEER_9X6_RMS_PX);
    // ... and with every pair kept the peer's figure comes back.
    let r = peer(false);
    assert_eq!(r.pairs_used, 13);
    let rel = (r.rms_px - PEER_9X6_RMS_PX).abs() / PEER_9X6_RMS_PX;
    assert!(
        rel <= RMS_REL_TOL,
        "stereo RMS {} vs peer {PEER_9X6_RMS_PX}",
        r.rms_px
    );
    assert!(
        r.rectified_y_error_mean_px <= DY_MEAN_MAX_PX,
        "dy {}",
        r.rectified_y_error_mean_px
    );
}

#[test]
fn webcam_set_reaches_baseline_and_rms() {
    let Some(dir) = require("calib/webcam-9x6-24mm") else {
        return;
    };
    let r = calibrate(&settings(&dir, 24.23, SubPixWindow::Auto, true))
        .unwrap()
        .report;
    assert_eq!(r.pairs_used, 29, "rejected: {:?}", r.rejected);
    let rel = (r.baseline_mm - WEBCAM_BASELINE_MM).abs() / WEBCAM_BASELINE_MM;
    assert!(rel <= BASELINE_REL_TOL, "baseline {} mm", r.baseline_mm);
    assert!(r.rms_px <= WEBCAM_RMS_MAX_PX, "stereo RMS {}", r.rms_px);
}

#[test]
fn binary_writes_every_output_and_they_agree() {
    let Some(dir) = require("calib/opencv-9x6") else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let o = out.path();
    let status = Command::new(env!("CARGO_BIN_EXE_stereo-calib"))
        .arg("--left")
        .arg(dir.join("left*.jpg"))
        .arg("--right")
        .arg(dir.join("right*.jpg"))
        .args(["--board", "9x6", "--square-mm", "1", "-q"])
        .arg("-o")
        .arg(o.join("calib.toml"))
        .arg("--opencv-yaml")
        .arg(o.join("calib.yml"))
        .arg("--ros-dir")
        .arg(o.join("ros"))
        .arg("--report")
        .arg(o.join("report.json"))
        .arg("--preview")
        .arg(o.join("preview"))
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let calib = Calibration::load(&o.join("calib.toml")).unwrap();
    let rect = calib.rectification.expect("rectification written");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(o.join("report.json")).unwrap()).unwrap();
    for key in [
        "pairs_total",
        "pairs_used",
        "rejected",
        "rms_px",
        "left_rms_px",
        "right_rms_px",
        "per_view",
        "rectified_y_error_mean_px",
        "rectified_y_error_max_px",
        "baseline_mm",
        "verdict",
    ] {
        assert!(report.get(key).is_some(), "report lacks {key}");
    }
    for cam in ["left", "right"] {
        for key in ["std_fx_px", "std_fy_px", "std_cx_px", "std_cy_px"] {
            assert!(report[cam][key].as_f64().is_some(), "report lacks {cam}.{key}");
        }
    }
    let baseline = report["baseline_mm"].as_f64().unwrap();
    assert!((calib.rig.baseline_mm() - baseline).abs() < 1e-9);
    assert!((rect.baseline_mm() - baseline).abs() / baseline < 1e-6);
    let yml = std::fs::read_to_string(o.join("calib.yml")).unwrap();
    assert!(yml.starts_with("%YAML"), "{}", &yml[..40.min(yml.len())]);
    assert!(o.join("ros/left.yaml").is_file() && o.join("ros/right.yaml").is_file());
    for name in [
        "coverage_left.png",
        "coverage_right.png",
        "corners_01.png",
        "rectified_01.png",
    ] {
        assert!(o.join("preview").join(name).is_file(), "missing preview {name}");
    }
    // No temporary file left behind.
    let leftovers: Vec<_> = std::fs::read_dir(o)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(".partial"))
        .collect();
    assert!(leftovers.is_empty());
}
