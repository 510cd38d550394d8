//! The calibration report: the JSON written by `--report` and the terminal summary.

use std::fmt::Write as _;

use camera_model::CameraModel;
use serde::Serialize;

use super::centroids::CentroidCorrection;
use super::detect::Detector;
use super::quality::{Coverage, Verdict};
use super::solve::DistortionModel;

/// A candidate pair (or a file without a partner) that was not used, and why.
#[derive(Debug, Clone, Serialize)]
pub struct Rejected {
    pub pair: String,
    pub reason: String,
}

/// Errors of one used pair from the final stereo calibration.
#[derive(Debug, Clone, Serialize)]
pub struct PerView {
    pub pair: String,
    /// Where the view came from (a side-by-side file or `video#frameN` for both sides).
    pub left_file: String,
    pub right_file: String,
    pub left_rms_px: f64,
    pub right_rms_px: f64,
    /// Which detector attempt found the board (`classic`, `sb+equalised`, ...).
    pub left_detector: String,
    pub right_detector: String,
}

/// One camera's parameters and their uncertainty.
#[derive(Debug, Clone, Serialize)]
pub struct CameraReport {
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    /// OpenCV order (k1, k2, p1, p2, k3, ...).
    pub distortion: Vec<f64>,
    /// Standard deviations from `calibrateCameraExtended`, pixels.
    pub std_fx_px: f64,
    pub std_fy_px: f64,
    pub std_cx_px: f64,
    pub std_cy_px: f64,
    /// RMS reprojection error of the per-camera calibration, pixels.
    pub mono_rms_px: f64,
    /// Share of the 10 x 10 grid cells with at least one corner, %.
    pub coverage_pct: f64,
    pub uncovered_regions: Vec<String>,
    /// Corner count per grid cell, `[row][col]`.
    pub coverage_grid: Vec<Vec<u32>>,
}

impl CameraReport {
    pub fn new(camera: &CameraModel, std: [f64; 4], mono_rms_px: f64, coverage: &Coverage) -> Self {
        let k = &camera.intrinsics;
        Self {
            fx_px: k.fx,
            fy_px: k.fy,
            cx_px: k.cx,
            cy_px: k.cy,
            distortion: camera.distortion.coeffs().to_vec(),
            std_fx_px: std[0],
            std_fy_px: std[1],
            std_cx_px: std[2],
            std_cy_px: std[3],
            mono_rms_px,
            coverage_pct: 100.0 * coverage.fraction,
            uncovered_regions: coverage.uncovered_regions.clone(),
            coverage_grid: coverage.counts.clone(),
        }
    }
}

/// Board description in the report.
#[derive(Debug, Clone, Serialize)]
pub struct BoardReport {
    /// `chessboard`, `circles`, `acircles` or `charuco`.
    pub target: super::detect::Target,
    pub cols: u32,
    pub rows: u32,
    pub square_mm: f64,
    /// ChArUco only: marker side, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub marker_mm: Option<f64>,
    /// ChArUco only: OpenCV's name of the ArUco dictionary (`DICT_5X5_100`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dictionary: Option<String>,
}

impl BoardReport {
    pub fn new(b: &super::detect::Board) -> Self {
        let charuco = b.target == super::detect::Target::Charuco;
        BoardReport {
            target: b.target,
            cols: b.cols,
            rows: b.rows,
            square_mm: b.square_mm,
            marker_mm: charuco.then(|| b.charuco_spec().marker_mm),
            dictionary: charuco.then(|| b.dictionary.to_string()),
        }
    }
}

/// Wall-clock time of the stages, seconds.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub detection_s: f64,
    pub calibration_s: f64,
    pub total_s: f64,
}

/// Version of the report's layout: 2 has `tool`, `version`, `schema`, `board.target` and
/// `coverage_pct` (was `coverage`, a fraction).
pub const REPORT_SCHEMA: u32 = 2;

/// Everything `--report` writes.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Always `stereo-calib`.
    pub tool: &'static str,
    pub version: &'static str,
    /// [`REPORT_SCHEMA`].
    pub schema: u32,
    pub board: BoardReport,
    pub image_width: u32,
    pub image_height: u32,
    pub detector: Detector,
    /// `cornerSubPix` half-window in pixels, or `null` for the automatic rule.
    pub subpix_window_px: Option<u32>,
    pub distortion_model: DistortionModel,
    /// Candidate pairs, counting each file without a partner as one.
    pub pairs_total: usize,
    pub pairs_used: usize,
    pub rejected: Vec<Rejected>,
    /// Stereo RMS reprojection error (both cameras), pixels.
    pub rms_px: f64,
    /// RMS reprojection error of the left and right per-camera calibrations, pixels.
    pub left_rms_px: f64,
    pub right_rms_px: f64,
    pub per_view: Vec<PerView>,
    pub rectified_y_error_mean_px: f64,
    pub rectified_y_error_max_px: f64,
    pub baseline_mm: f64,
    /// Rotation angle between the two cameras, degrees.
    pub rotation_deg: f64,
    /// `stereoRectify` alpha and the resulting rectified focal length.
    pub alpha: f64,
    pub rectified_focal_px: f64,
    pub left: CameraReport,
    pub right: CameraReport,
    /// Largest angle between any two board normals, degrees.
    pub pose_spread_deg: f64,
    pub intrinsics_refined_in_stereo: bool,
    /// Circle grids: the centroid correction applied (absent for the other targets and with
    /// `--no-centroid-correction`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub centroid_correction: Option<CentroidCorrection>,
    pub warnings: Vec<String>,
    pub verdict: Verdict,
    pub timing: Timing,
}

impl Report {
    /// The human summary printed on the terminal.
    pub fn summary(&self) -> String {
        let mut s = String::new();
        let b = &self.board;
        let _ = writeln!(
            s,
            "stereo-calib: {} of {} pairs used (board {}x{} {}, {} mm {}, {}x{} images)",
            self.pairs_used,
            self.pairs_total,
            b.cols,
            b.rows,
            match b.target {
                super::detect::Target::Chessboard => "inner corners",
                super::detect::Target::Circles => "circles",
                super::detect::Target::Acircles => "circles (asymmetric grid)",
                super::detect::Target::Charuco => "inner corners, ChArUco",
            },
            b.square_mm,
            match b.target {
                super::detect::Target::Chessboard | super::detect::Target::Charuco => "squares",
                _ => "spacing",
            },
            self.image_width,
            self.image_height
        );
        let _ = writeln!(
            s,
            "  reprojection RMS: stereo {:.3} px (left {:.3} px, right {:.3} px)",
            self.rms_px, self.left_rms_px, self.right_rms_px
        );
        let _ = writeln!(
            s,
            "  baseline {:.3} mm, rotation between cameras {:.3} deg",
            self.baseline_mm, self.rotation_deg
        );
        for (name, c) in [("left ", &self.left), ("right", &self.right)] {
            let _ = writeln!(
                s,
                "  {name} fx {:.2} +- {:.2}  fy {:.2} +- {:.2}  cx {:.2} +- {:.2}  cy {:.2} +- {:.2} px  (mono RMS {:.3} px, coverage {:.0} %)",
                c.fx_px,
                c.std_fx_px,
                c.fy_px,
                c.std_fy_px,
                c.cx_px,
                c.std_cx_px,
                c.cy_px,
                c.std_cy_px,
                c.mono_rms_px,
                c.coverage_pct
            );
        }
        let _ = writeln!(
            s,
            "  rectified |y_left - y_right|: mean {:.3} px, max {:.3} px (alpha {}, focal {:.2} px)",
            self.rectified_y_error_mean_px,
            self.rectified_y_error_max_px,
            self.alpha,
            self.rectified_focal_px
        );
        let _ = writeln!(s, "  board poses spread {:.1} deg", self.pose_spread_deg);
        if let Some(c) = &self.centroid_correction {
            let _ = writeln!(
                s,
                "  circle centroids corrected for perspective bias (circle diameter {} mm): median {:.3} px, max {:.3} px, {} recalibration(s), last change {:.4} px",
                c.circle_diameter_mm, c.median_px, c.max_px, c.rounds, c.last_change_px
            );
        }
        if !self.rejected.is_empty() {
            let _ = writeln!(s, "  rejected:");
            for r in &self.rejected {
                let _ = writeln!(s, "    {}: {}", r.pair, r.reason);
            }
        }
        for w in &self.warnings {
            let _ = writeln!(s, "  warning: {w}");
        }
        let _ = writeln!(
            s,
            "verdict: {} ({})",
            self.verdict.level.to_string().to_uppercase(),
            self.verdict.reason
        );
        s
    }
}
