//! Semi-global matching on a strip of the rectified pair (OpenCV `StereoSGBM`), returning
//! disparity in pixels as `f32` with invalid pixels as NaN.
//!
//! The parameter file is a small TOML table (`--params`), every key optional:
//! ```toml
//! num_disparities = 128   # multiple of 16
//! block_size = 5          # odd
//! uniqueness_ratio = 10
//! speckle_window_size = 100
//! speckle_range = 2
//! disp12_max_diff = 1
//! mode = "sgbm-3way"      # "sgbm", "sgbm-3way", "hh", "hh4"
//! ```
//! `P1 = 8 * block_size^2`, `P2 = 32 * block_size^2` unless given.

use std::path::Path;

use opencv::calib3d;
use opencv::core::{Mat, Ptr, CV_16S, CV_32F};
use opencv::prelude::*;
use serde::Deserialize;

use crate::error::{cv, TrackError};

/// SGBM settings. Units: pixels.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MatchParams {
    pub min_disparity: i32,
    pub num_disparities: i32,
    pub block_size: i32,
    pub p1: Option<i32>,
    pub p2: Option<i32>,
    pub uniqueness_ratio: i32,
    pub speckle_window_size: i32,
    pub speckle_range: i32,
    pub disp12_max_diff: i32,
    pub pre_filter_cap: i32,
    pub mode: String,
}

impl Default for MatchParams {
    /// The settings of the shared data README's SGBM peer, with 128 disparities (a
    /// laparoscope at 50-250 mm with a 4-5 mm baseline and ~1000 px focal length spans
    /// 20-100 px).
    fn default() -> Self {
        Self {
            min_disparity: 0,
            num_disparities: 128,
            block_size: 5,
            p1: None,
            p2: None,
            uniqueness_ratio: 10,
            speckle_window_size: 100,
            speckle_range: 2,
            disp12_max_diff: 1,
            pre_filter_cap: 63,
            mode: "sgbm-3way".into(),
        }
    }
}

impl MatchParams {
    /// Read a parameter file; the error names the file and the key.
    pub fn load(path: &Path) -> Result<Self, TrackError> {
        let text = std::fs::read_to_string(path).map_err(|source| TrackError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let p: Self = toml::from_str(&text)
            .map_err(|e| TrackError::input(path, format!("bad matcher parameters: {e}")))?;
        p.check().map_err(|m| TrackError::input(path, m))?;
        Ok(p)
    }

    /// Values OpenCV accepts.
    pub fn check(&self) -> Result<(), String> {
        if self.num_disparities < 16 || self.num_disparities % 16 != 0 {
            return Err(format!(
                "num_disparities must be a positive multiple of 16, got {}",
                self.num_disparities
            ));
        }
        if self.block_size < 1 || self.block_size % 2 == 0 || self.block_size > 31 {
            return Err(format!("block_size must be odd, 1..=31, got {}", self.block_size));
        }
        self.mode_flag().map(|_| ())
    }

    fn mode_flag(&self) -> Result<i32, String> {
        Ok(match self.mode.as_str() {
            "sgbm" => calib3d::StereoSGBM_MODE_SGBM,
            "sgbm-3way" => calib3d::StereoSGBM_MODE_SGBM_3WAY,
            "hh" => calib3d::StereoSGBM_MODE_HH,
            "hh4" => calib3d::StereoSGBM_MODE_HH4,
            m => return Err(format!("mode must be sgbm, sgbm-3way, hh or hh4, got '{m}'")),
        })
    }

    /// Rows/columns of context the matcher needs around a pixel (half block + smoothing).
    pub fn margin_px(&self) -> i32 {
        self.block_size / 2 + 8
    }
}

/// A configured SGBM matcher (one per run; it keeps its buffers between calls).
#[derive(Debug)]
pub struct StripMatcher {
    params: MatchParams,
    sgbm: Ptr<calib3d::StereoSGBM>,
}

impl StripMatcher {
    pub fn new(params: &MatchParams) -> Result<Self, TrackError> {
        params
            .check()
            .map_err(|m| TrackError::invalid("matcher parameters", m))?;
        let area = params.block_size * params.block_size;
        let sgbm = cv(
            calib3d::StereoSGBM::create(
                params.min_disparity,
                params.num_disparities,
                params.block_size,
                params.p1.unwrap_or(8 * area),
                params.p2.unwrap_or(32 * area),
                params.disp12_max_diff,
                params.pre_filter_cap,
                params.uniqueness_ratio,
                params.speckle_window_size,
                params.speckle_range,
                params
                    .mode_flag()
                    .map_err(|m| TrackError::invalid("matcher parameters", m))?,
            ),
            || "StereoSGBM::create".into(),
        )?;
        Ok(Self {
            params: params.clone(),
            sgbm,
        })
    }

    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// Disparity of `left` against `right` (8-bit, rectified, same size), px, `CV_32F`;
    /// pixels without a disparity are NaN.
    pub fn compute(&mut self, left: &Mat, right: &Mat) -> Result<Mat, TrackError> {
        let mut raw = Mat::default();
        cv(self.sgbm.compute(left, right, &mut raw), || {
            "StereoSGBM::compute".into()
        })?;
        if raw.typ() != CV_16S {
            return Err(TrackError::invalid(
                "StereoSGBM output",
                format!("unexpected type {}", raw.typ()),
            ));
        }
        fixed_point_to_px(&raw, self.params.min_disparity)
    }
}

/// OpenCV's `16 * d` fixed point to f32 pixels; values below `min_disparity` (OpenCV marks
/// invalid pixels with `(min_disparity - 1) * 16`) become NaN.
pub fn fixed_point_to_px(raw: &Mat, min_disparity: i32) -> Result<Mat, TrackError> {
    let mut out = Mat::default();
    cv(raw.convert_to(&mut out, CV_32F, 1.0 / 16.0, 0.0), || {
        "disparity to f32".into()
    })?;
    let invalid_below = min_disparity as f32;
    let data = cv(out.data_typed_mut::<f32>(), || "disparity data".into())?;
    for d in data.iter_mut() {
        if *d < invalid_below {
            *d = f32::NAN;
        }
    }
    Ok(out)
}

/// The values of a `CV_32F` image inside `rect`, row-major (`values[v * width + u]`).
pub fn values_in(mat: &Mat, rect: opencv::core::Rect) -> Result<Vec<f32>, TrackError> {
    let mut out = Vec::with_capacity((rect.width * rect.height).max(0) as usize);
    for v in rect.y..rect.y + rect.height {
        let row = cv(mat.at_row::<f32>(v), || format!("disparity row {v}"))?;
        let (a, b) = (rect.x as usize, (rect.x + rect.width) as usize);
        let slice = row.get(a..b).ok_or_else(|| {
            TrackError::invalid(
                "disparity box",
                format!("columns {a}..{b} outside a {} wide image", mat.cols()),
            )
        })?;
        out.extend_from_slice(slice);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Rect, Scalar};

    #[test]
    fn fixed_point_is_divided_by_16_and_negative_is_invalid() {
        let mut raw = Mat::new_rows_cols_with_default(2, 3, CV_16S, Scalar::all(0.0)).unwrap();
        *raw.at_2d_mut::<i16>(0, 1).unwrap() = 16 * 12 + 8; // 12.5 px
        *raw.at_2d_mut::<i16>(1, 2).unwrap() = -16; // OpenCV's invalid for min_disparity 0
        let d = fixed_point_to_px(&raw, 0).unwrap();
        assert_eq!(*d.at_2d::<f32>(0, 1).unwrap(), 12.5);
        assert!(d.at_2d::<f32>(1, 2).unwrap().is_nan());
        assert_eq!(*d.at_2d::<f32>(1, 0).unwrap(), 0.0);
    }

    #[test]
    fn values_are_read_row_by_row_not_as_x_y() {
        // 4 columns x 3 rows with value 10 * v + u: [x, y] indexing would give 10 * u + v.
        let mut m = Mat::new_rows_cols_with_default(3, 4, CV_32F, Scalar::all(0.0)).unwrap();
        for v in 0..3 {
            for u in 0..4 {
                stereo_cv::mat::pixel::set::<f32>(&mut m, u, v, (10 * v + u) as f32).unwrap();
            }
        }
        let vals = values_in(&m, Rect::new(1, 0, 3, 2)).unwrap();
        assert_eq!(vals, vec![1.0, 2.0, 3.0, 11.0, 12.0, 13.0]);
    }
}
