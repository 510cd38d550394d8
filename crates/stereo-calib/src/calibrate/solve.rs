//! Per-camera calibration, stereo calibration, and the outlier-view rule.
//!
//! # Outlier rule
//! After each stereo calibration every pair gets an error `e = max(left RMS, right RMS)`
//! (per-view RMS reprojection error from `stereoCalibrateExtended` with the intrinsics
//! fixed at the per-camera fits, even when they are refined jointly afterwards). A pair is an outlier
//! when `e > 3 x median(e)` **and** `e > 1 px`. At most 20 % of the pairs in use are
//! dropped in one round (the worst first), never going below the minimum pair count; then
//! both cameras and the rig are calibrated again. At most two rounds.

use camera_model::{CameraModel, Distortion, ImageSize, Intrinsics, StereoRig};
use nalgebra::{Matrix3, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, Vector};
use stereo_cv::mat::{to_mat, to_smatrix, to_vec};
use stereo_cv::CvContext;

use super::error::CalibError;

/// A pair is an outlier above this many times the median per-view error ...
pub const OUTLIER_MEDIAN_FACTOR: f64 = 3.0;
/// ... and above this absolute error, pixels.
pub const OUTLIER_MIN_PX: f64 = 1.0;
/// At most this fraction of the pairs in use is dropped per round.
pub const OUTLIER_MAX_FRACTION: f64 = 0.2;
/// Number of drop-and-recalibrate rounds.
pub const OUTLIER_MAX_ROUNDS: usize = 2;

/// Levenberg-Marquardt stop of `calibrateCamera`: OpenCV's default is 30 iterations or a
/// relative change below `DBL_EPSILON`, which in practice always runs all 30 (and OpenCV
/// 4.6 takes ~15 ms per iteration for 29 views). A relative change below 1e-6 (the stop
/// `stereoCalibrate` uses by default) moves fx by ~1e-6 px on the real sets, a millionth
/// of its standard deviation, at a third of the time.
pub const MONO_MAX_ITER: i32 = 30;
pub const MONO_EPS: f64 = 1e-6;
/// `stereoCalibrate`'s stop (OpenCV's default criteria).
pub const STEREO_MAX_ITER: i32 = 30;
pub const STEREO_EPS: f64 = 1e-6;

/// Corners of one used pair, and the board points they show (the whole board, or the
/// ChArUco corners seen in both images).
#[derive(Debug, Clone)]
pub struct PairCorners {
    pub name: String,
    pub left: Vector<Point2f>,
    pub right: Vector<Point2f>,
    /// Board-frame points (mm, z = 0) of the corners, in their order.
    pub object: Vector<Point3f>,
    /// ChArUco only: the corner ids, in their order.
    pub ids: Option<Vec<i32>>,
}

/// One calibrated camera and how well it fits.
#[derive(Debug, Clone)]
pub struct MonoFit {
    pub camera: CameraModel,
    pub rms_px: f64,
    /// Standard deviations of fx, fy, cx, cy, pixels.
    pub std_fx_fy_cx_cy_px: [f64; 4],
    /// Board rotation (Rodrigues vector) per view, board frame -> camera frame.
    pub board_rvecs: Vec<Vector3<f64>>,
}

/// The whole fit for one set of pairs.
#[derive(Debug, Clone)]
pub struct StereoFit {
    pub left: MonoFit,
    pub right: MonoFit,
    pub rig: StereoRig,
    /// Stereo RMS reprojection error over both cameras, pixels.
    pub rms_px: f64,
    /// Per-view (left, right) RMS from the stereo calibration, pixels.
    pub per_view_px: Vec<(f64, f64)>,
    /// Per-view (left, right) RMS with the intrinsics fixed at the per-camera fits: what
    /// the outlier rule looks at (a joint refinement lets one bad view bend the intrinsics
    /// and spread its error over every view).
    pub outlier_errors_px: Vec<(f64, f64)>,
}

/// A pair dropped by the outlier rule.
#[derive(Debug, Clone)]
pub struct Dropped {
    pub name: String,
    pub reason: String,
}

/// The final fit, the pairs it uses and the pairs the outlier rule dropped.
#[derive(Debug, Clone)]
pub struct Solution {
    pub fit: StereoFit,
    pub used: Vec<PairCorners>,
    pub dropped: Vec<Dropped>,
}

/// The distortion coefficients estimated (`--distortion`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DistortionModel {
    /// k1 k2 p1 p2 k3 (OpenCV's default).
    Radtan5,
    /// k1 k2 p1 p2, k3 fixed at 0: ordinary lenses, fewer views needed.
    Radtan4,
    /// k1 k2 p1 p2 k3 k4 k5 k6 (OpenCV's rational model): wide-angle lenses.
    Rational8,
}

impl DistortionModel {
    /// The `calib3d::CALIB_*` flags that select it.
    pub fn flags(self) -> i32 {
        match self {
            DistortionModel::Radtan5 => 0,
            DistortionModel::Radtan4 => calib3d::CALIB_FIX_K3,
            DistortionModel::Rational8 => calib3d::CALIB_RATIONAL_MODEL,
        }
    }
}

/// Options of the solver.
#[derive(Debug, Clone, Copy)]
pub struct SolveOptions {
    /// Refine the intrinsics in the stereo step too, starting from the per-camera fits
    /// (`CALIB_USE_INTRINSIC_GUESS`); otherwise they stay fixed at the per-camera results
    /// (`CALIB_FIX_INTRINSIC`, as OpenCV's stereo_calib sample does).
    pub refine_intrinsics: bool,
    /// Which distortion coefficients are estimated.
    pub distortion: DistortionModel,
    /// Never drop views below this count.
    pub min_pairs: usize,
    /// Apply the outlier rule (off: every detected pair is used, `--keep-outliers`).
    pub reject_outliers: bool,
    /// Circle grids: correct the blob centroids by their perspective and distortion bias
    /// and calibrate again ([`super::centroids`]; off: `--no-centroid-correction`).
    pub correct_centroids: bool,
}

fn cv_size(size: ImageSize) -> Size {
    Size::new(size.width as i32, size.height as i32)
}

/// OpenCV termination criteria: at most `count` iterations or a change below `eps`.
pub(super) fn criteria(count: i32, eps: f64) -> Result<TermCriteria, CalibError> {
    Ok(TermCriteria::new(
        opencv::core::TermCriteria_COUNT + opencv::core::TermCriteria_EPS,
        count,
        eps,
    )
    .cv_context(|| "termination criteria".into())?)
}

fn camera_from(k: &Mat, d: &Mat, size: ImageSize, what: &str) -> Result<CameraModel, CalibError> {
    let k: Matrix3<f64> = to_smatrix(k)?;
    let intrinsics =
        Intrinsics::from_matrix(&k).map_err(|e| CalibError::Solve(format!("{what} camera: {e}")))?;
    let distortion =
        Distortion::new(to_vec(d)?).map_err(|e| CalibError::Solve(format!("{what} camera: {e}")))?;
    Ok(CameraModel::new(size, intrinsics, distortion))
}

fn finite_or(what: &str, v: f64) -> Result<f64, CalibError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CalibError::Solve(format!(
            "{what} is not finite: the views do not constrain the model"
        )))
    }
}

/// `calibrateCameraExtended` for one camera.
pub fn calibrate_mono(
    object: &Vector<Vector<Point3f>>,
    image: &Vector<Vector<Point2f>>,
    size: ImageSize,
    model: DistortionModel,
    what: &str,
) -> Result<MonoFit, CalibError> {
    let (mut k, mut d) = (Mat::default(), Mat::default());
    let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
    let (mut std_in, mut std_ex, mut per_view) = (Mat::default(), Mat::default(), Mat::default());
    let flags = model.flags();
    let rms = calib3d::calibrate_camera_extended(
        object,
        image,
        cv_size(size),
        &mut k,
        &mut d,
        &mut rvecs,
        &mut tvecs,
        &mut std_in,
        &mut std_ex,
        &mut per_view,
        flags,
        criteria(MONO_MAX_ITER, MONO_EPS)?,
    )
    .cv_context(|| format!("calibrateCamera ({what})"))?;
    let std = to_vec(&std_in)?;
    let board_rvecs = rvecs
        .iter()
        .map(|r| to_smatrix::<3, 1>(&r))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(MonoFit {
        camera: camera_from(&k, &d, size, what)?,
        rms_px: finite_or(&format!("{what} RMS"), rms)?,
        std_fx_fy_cx_cy_px: [
            std.first().copied().unwrap_or(f64::NAN),
            std.get(1).copied().unwrap_or(f64::NAN),
            std.get(2).copied().unwrap_or(f64::NAN),
            std.get(3).copied().unwrap_or(f64::NAN),
        ],
        board_rvecs,
    })
}

/// Calibrate both cameras, then the rig (`stereoCalibrateExtended`).
pub fn calibrate_stereo(
    pairs: &[PairCorners],
    size: ImageSize,
    opts: &SolveOptions,
) -> Result<StereoFit, CalibError> {
    let object: Vector<Vector<Point3f>> = pairs.iter().map(|p| p.object.clone()).collect();
    let img_l: Vector<Vector<Point2f>> = pairs.iter().map(|p| p.left.clone()).collect();
    let img_r: Vector<Vector<Point2f>> = pairs.iter().map(|p| p.right.clone()).collect();
    // The two cameras are independent: one core each.
    let (left, right) = rayon::join(
        || calibrate_mono(&object, &img_l, size, opts.distortion, "left"),
        || calibrate_mono(&object, &img_r, size, opts.distortion, "right"),
    );
    let (mut left, mut right) = (left?, right?);
    let fixed = stereo_step(
        &object,
        &img_l,
        &img_r,
        &left.camera,
        &right.camera,
        size,
        opts,
        None,
    )?;
    let outlier_errors_px = fixed.per_view_px.clone();
    let step = if opts.refine_intrinsics {
        let joint = stereo_step(
            &object,
            &img_l,
            &img_r,
            &left.camera,
            &right.camera,
            size,
            opts,
            Some((&fixed.r_right_left, &fixed.t_right_left_mm)),
        )?;
        left.camera = joint.left.clone();
        right.camera = joint.right.clone();
        joint
    } else {
        fixed
    };
    let rig = StereoRig {
        left: left.camera.clone(),
        right: right.camera.clone(),
        r_right_left: step.r_right_left,
        t_right_left_mm: step.t_right_left_mm,
    };
    Ok(StereoFit {
        left,
        right,
        rig,
        rms_px: step.rms_px,
        per_view_px: step.per_view_px,
        outlier_errors_px,
    })
}

struct StereoStep {
    left: CameraModel,
    right: CameraModel,
    r_right_left: Matrix3<f64>,
    t_right_left_mm: Vector3<f64>,
    rms_px: f64,
    per_view_px: Vec<(f64, f64)>,
}

/// One `stereoCalibrateExtended` from the given cameras: intrinsics fixed, or refined
/// jointly with the rig starting from the rig `refine_from` (`R`, `T` of a fixed step).
#[allow(clippy::too_many_arguments)]
fn stereo_step(
    object: &Vector<Vector<Point3f>>,
    img_l: &Vector<Vector<Point2f>>,
    img_r: &Vector<Vector<Point2f>>,
    left: &CameraModel,
    right: &CameraModel,
    size: ImageSize,
    opts: &SolveOptions,
    refine_from: Option<(&Matrix3<f64>, &Vector3<f64>)>,
) -> Result<StereoStep, CalibError> {
    let mut k1 = to_mat(&left.intrinsics.matrix())?;
    let mut k2 = to_mat(&right.intrinsics.matrix())?;
    let mut d1 = stereo_cv::mat::row_to_mat(left.distortion.coeffs())?;
    let mut d2 = stereo_cv::mat::row_to_mat(right.distortion.coeffs())?;
    let (mut r, mut t) = match refine_from {
        Some((r, t)) => (to_mat(r)?, to_mat(t)?),
        None => (Mat::default(), Mat::default()),
    };
    let (mut e, mut f, mut per_view) = (Mat::default(), Mat::default(), Mat::default());
    let flags = opts.distortion.flags()
        | if refine_from.is_some() {
            calib3d::CALIB_USE_INTRINSIC_GUESS | calib3d::CALIB_USE_EXTRINSIC_GUESS
        } else {
            calib3d::CALIB_FIX_INTRINSIC
        };
    let rms = calib3d::stereo_calibrate_extended(
        object,
        img_l,
        img_r,
        &mut k1,
        &mut d1,
        &mut k2,
        &mut d2,
        cv_size(size),
        &mut r,
        &mut t,
        &mut e,
        &mut f,
        &mut per_view,
        flags,
        criteria(STEREO_MAX_ITER, STEREO_EPS)?,
    )
    .cv_context(|| "stereoCalibrate".into())?;
    let pv = stereo_cv::mat::to_dmatrix(&per_view)?;
    Ok(StereoStep {
        left: camera_from(&k1, &d1, size, "left")?,
        right: camera_from(&k2, &d2, size, "right")?,
        r_right_left: to_smatrix(&r)?,
        t_right_left_mm: to_smatrix(&t)?,
        rms_px: finite_or("stereo RMS", rms)?,
        per_view_px: (0..pv.nrows()).map(|i| (pv[(i, 0)], pv[(i, 1)])).collect(),
    })
}

pub(super) fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Indices of the pairs the outlier rule drops from these per-view errors, worst first,
/// each with its reason.
pub fn outliers(per_view_px: &[(f64, f64)], min_pairs: usize, round: usize) -> Vec<(usize, String)> {
    let errors: Vec<f64> = per_view_px.iter().map(|&(l, r)| l.max(r)).collect();
    let med = median(&errors);
    let limit = (OUTLIER_MEDIAN_FACTOR * med).max(OUTLIER_MIN_PX);
    let mut bad: Vec<usize> = (0..errors.len())
        .filter(|&i| !errors[i].is_finite() || errors[i] > limit)
        .collect();
    bad.sort_by(|&a, &b| errors[b].total_cmp(&errors[a]));
    let cap = ((errors.len() as f64 * OUTLIER_MAX_FRACTION).floor() as usize)
        .min(errors.len().saturating_sub(min_pairs));
    bad.truncate(cap);
    bad.into_iter()
        .map(|i| {
            let (l, r) = per_view_px[i];
            (
                i,
                format!(
                    "outlier view (round {round}): RMS left {l:.3} px / right {r:.3} px, above \
                     {OUTLIER_MEDIAN_FACTOR} x the median {med:.3} px and above {OUTLIER_MIN_PX} px"
                ),
            )
        })
        .collect()
}

/// Calibrate, apply the outlier rule, recalibrate (see the module docs).
pub fn solve(pairs: Vec<PairCorners>, size: ImageSize, opts: &SolveOptions) -> Result<Solution, CalibError> {
    let mut used = pairs;
    let mut dropped = Vec::new();
    let mut fit = calibrate_stereo(&used, size, opts)?;
    let rounds = if opts.reject_outliers {
        OUTLIER_MAX_ROUNDS
    } else {
        0
    };
    for round in 1..=rounds {
        let out = outliers(&fit.outlier_errors_px, opts.min_pairs, round);
        if out.is_empty() {
            break;
        }
        let mut drop_idx: Vec<usize> = out.iter().map(|(i, _)| *i).collect();
        for (i, reason) in out {
            dropped.push(Dropped {
                name: used[i].name.clone(),
                reason,
            });
        }
        drop_idx.sort_unstable();
        for i in drop_idx.into_iter().rev() {
            used.remove(i);
        }
        fit = calibrate_stereo(&used, size, opts)?;
    }
    Ok(Solution { fit, used, dropped })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outlier_rule_needs_both_relative_and_absolute_excess() {
        // 3x the median but below 1 px: kept.
        let mut pv = vec![(0.2, 0.2); 10];
        pv[3] = (0.9, 0.3);
        assert!(outliers(&pv, 4, 1).is_empty());
        // Far above both: dropped, with its numbers in the reason.
        pv[5] = (4.0, 0.3);
        let out = outliers(&pv, 4, 1);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].0, 5);
        assert!(out[0].1.contains("4.000"), "{}", out[0].1);
    }

    #[test]
    fn outlier_rule_drops_at_most_a_fifth_worst_first() {
        let mut pv = vec![(0.3, 0.3); 10];
        for (i, e) in [(1, 5.0), (2, 9.0), (7, 7.0)] {
            pv[i] = (e, 0.3);
        }
        let out: Vec<usize> = outliers(&pv, 4, 1).into_iter().map(|(i, _)| i).collect();
        assert_eq!(out, vec![2, 7]);
        // Never below the minimum pair count.
        assert_eq!(outliers(&pv, 9, 1).len(), 1);
    }
}
