//! Disparity on a strip of the rectified pair with the depth crate's matcher
//! ([`stereo_depth::Matcher`], parameter sets from `configs/*.toml`; default the
//! `laparoscope` preset), and row-major reading of the box's values.
//!
//! `stereo_depth` returns disparity in pixels as `f32` with invalid pixels `+inf`; the tip
//! rule ([`crate::tip`]) counts only finite, positive values.

use std::path::Path;

use opencv::core::Mat;
use opencv::prelude::*;
use stereo_depth::{DepthParams, Matcher};

use crate::error::{cv, TrackError};

/// The preset used without `--params`.
pub const DEFAULT_PRESET: &str = "laparoscope";

/// Load a parameter file, or the default preset.
pub fn load_params(path: Option<&Path>) -> Result<DepthParams, TrackError> {
    Ok(match path {
        Some(p) => DepthParams::load(p)?,
        None => DepthParams::preset(DEFAULT_PRESET)?,
    })
}

/// A matcher built once per run (it keeps OpenCV's buffers between calls).
#[derive(Debug)]
pub struct StripMatcher {
    inner: Matcher,
}

impl StripMatcher {
    pub fn new(params: &DepthParams) -> Result<Self, TrackError> {
        Ok(Self {
            inner: Matcher::new(params)?,
        })
    }

    pub fn params(&self) -> &DepthParams {
        self.inner.params()
    }

    /// Disparities searched to the left of a pixel: `min_disparity + num_disparities`.
    pub fn search_range_px(&self) -> i32 {
        let m = &self.inner.params().matcher;
        (m.min_disparity + m.num_disparities).max(0)
    }

    /// Rows/columns of context the matcher needs around the box (half block, the median
    /// and bilateral windows, and some smoothing context).
    pub fn margin_px(&self) -> i32 {
        let p = self.inner.params();
        p.matcher.block_size / 2
            + p.post.median_size.max(0) / 2
            + p.prefilter.bilateral_diameter.max(0) / 2
            + 8
    }

    /// Disparity of `left` against `right` (8-bit BGR strips, rectified, same size), px,
    /// `CV_32F`; invalid pixels `+inf`.
    pub fn compute(&mut self, left: &Mat, right: &Mat) -> Result<Mat, TrackError> {
        Ok(self.inner.compute(left, right)?)
    }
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
    use opencv::core::{Rect, Scalar, CV_32F};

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
