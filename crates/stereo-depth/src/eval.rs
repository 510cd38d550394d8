//! Evaluation of a disparity map against ground truth: Middlebury (PFM, 8-bit x4 PNG) and
//! KITTI (uint16 x256 PNG) files, bad-pixel rates over all pixels with ground truth (an
//! invalid estimate counts as an error) and over the covered ones, density, MAE, RMS.

use std::path::Path;

use opencv::core::{CV_16U, CV_8U};
use opencv::imgcodecs;
use opencv::prelude::*;
use serde::Serialize;
use stereo_cv::io::{read_image, read_pfm, FloatImage};

use crate::error::DepthError;

/// When a pixel counts as an error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorRule {
    /// Bad when `|d - gt| > max_error_px` ...
    pub max_error_px: f64,
    /// ... and, when set, also `> relative * gt` (KITTI D1: 3 px and 0.05).
    pub relative: Option<f64>,
}

impl ErrorRule {
    /// Middlebury bad 1.0.
    pub const BAD1: ErrorRule = ErrorRule {
        max_error_px: 1.0,
        relative: None,
    };
    /// KITTI D1: more than 3 px and more than 5 % off.
    pub const KITTI_D1: ErrorRule = ErrorRule {
        max_error_px: 3.0,
        relative: Some(0.05),
    };

    fn is_bad(&self, err: f64, gt: f64) -> bool {
        err > self.max_error_px && self.relative.is_none_or(|r| err > r * gt)
    }
}

/// The figures `stereo-depth eval` prints (percentages 0..=100, errors in px).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EvalReport {
    pub max_error_px: f64,
    pub relative: Option<f64>,
    /// Pixels that have ground truth.
    pub pixels_with_gt: usize,
    /// Of those, pixels with a valid estimate.
    pub covered_pixels: usize,
    /// Pixels with ground truth that are bad or have no estimate.
    pub bad_pixels_all: usize,
    /// Error rate over all pixels with ground truth, invalid estimates counted as errors, %.
    pub error_all_pct: f64,
    /// Error rate over the pixels the estimate covers, %.
    pub error_covered_pct: f64,
    /// Share of ground-truth pixels with a valid estimate, %.
    pub density_pct: f64,
    /// Mean |d - gt| over covered pixels, px.
    pub mae_px: f64,
    /// Root mean square of d - gt over covered pixels, px.
    pub rms_px: f64,
}

/// Compare `estimate` (invalid = non-finite) with `gt` (unknown = non-finite or <= 0).
pub fn evaluate(estimate: &FloatImage, gt: &FloatImage, rule: ErrorRule) -> Result<EvalReport, DepthError> {
    if (estimate.width, estimate.height) != (gt.width, gt.height) {
        return Err(DepthError::input(
            "eval",
            format!(
                "estimate is {}x{} but ground truth is {}x{}",
                estimate.width, estimate.height, gt.width, gt.height
            ),
        ));
    }
    let (mut n_gt, mut covered, mut bad_all, mut bad_cov) = (0usize, 0usize, 0usize, 0usize);
    let (mut sum_abs, mut sum_sq) = (0.0f64, 0.0f64);
    for (&d, &g) in estimate.data.iter().zip(&gt.data) {
        if !(g.is_finite() && g > 0.0) {
            continue;
        }
        n_gt += 1;
        if !d.is_finite() {
            bad_all += 1;
            continue;
        }
        covered += 1;
        let err = (f64::from(d) - f64::from(g)).abs();
        sum_abs += err;
        sum_sq += err * err;
        if rule.is_bad(err, f64::from(g)) {
            bad_all += 1;
            bad_cov += 1;
        }
    }
    if n_gt == 0 {
        return Err(DepthError::input("eval", "the ground truth has no valid pixel"));
    }
    let pct = |a: usize, b: usize| if b == 0 { 0.0 } else { 100.0 * a as f64 / b as f64 };
    let mean = |s: f64| {
        if covered == 0 {
            f64::NAN
        } else {
            s / covered as f64
        }
    };
    Ok(EvalReport {
        max_error_px: rule.max_error_px,
        relative: rule.relative,
        pixels_with_gt: n_gt,
        covered_pixels: covered,
        bad_pixels_all: bad_all,
        error_all_pct: pct(bad_all, n_gt),
        error_covered_pct: pct(bad_cov, covered),
        density_pct: pct(covered, n_gt),
        mae_px: mean(sum_abs),
        rms_px: mean(sum_sq).sqrt(),
    })
}

/// Read a disparity file: PFM (px; non-finite = none), 16-bit PNG (value / `scale`, default
/// 256, the KITTI convention) or 8-bit PNG (value / `scale`, default 4, Middlebury 2003).
/// A PNG value of 0 means no disparity; it becomes `+inf`.
pub fn read_disparity(path: &Path, scale: Option<f64>) -> Result<FloatImage, DepthError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if ext == "pfm" {
        let mut img = read_pfm(path)?;
        if let Some(s) = scale {
            for x in &mut img.data {
                *x /= s as f32;
            }
        }
        for x in &mut img.data {
            if !x.is_finite() {
                *x = f32::INFINITY;
            }
        }
        return Ok(img);
    }
    let mat = read_image(path, imgcodecs::IMREAD_UNCHANGED)?;
    if mat.channels() != 1 {
        return Err(DepthError::file(
            path,
            format!("a disparity PNG has one channel, this one has {}", mat.channels()),
        ));
    }
    let default_scale = match mat.depth() {
        CV_16U => 256.0,
        CV_8U => 4.0,
        other => {
            return Err(DepthError::file(
                path,
                format!("disparity PNG must be 8- or 16-bit unsigned (OpenCV depth code {other})"),
            ))
        }
    };
    let s = scale.unwrap_or(default_scale);
    if s.is_nan() || s <= 0.0 {
        return Err(DepthError::file(path, format!("scale {s} must be > 0")));
    }
    let mut img = FloatImage::from_mat(&mat)?;
    for x in &mut img.data {
        *x = if *x == 0.0 { f32::INFINITY } else { *x / s as f32 };
    }
    Ok(img)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kitti_rule_needs_both_thresholds() {
        assert!(
            !ErrorRule::KITTI_D1.is_bad(3.5, 100.0),
            "3.5 px is under 5 % of 100"
        );
        assert!(ErrorRule::KITTI_D1.is_bad(3.5, 20.0));
        assert!(!ErrorRule::KITTI_D1.is_bad(2.0, 10.0));
    }
}
