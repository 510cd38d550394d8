//! Disparity on a strip of the rectified pair with the depth crate's matcher
//! ([`stereo_depth::Matcher`], parameter sets from `configs/*.toml`; without `--params` the
//! preset named by the `[matcher]` table of the tool's parameter set, [`StripParams`]), and
//! row-major reading of the box's values.
//!
//! `stereo_depth` returns disparity in pixels as `f32` with invalid pixels `+inf`; the tip
//! rule ([`crate::tip`]) counts only finite, positive values.

use std::path::Path;

use opencv::core::Mat;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};
use stereo_cv::io::FloatImage;
use stereo_depth::{DepthParams, Matcher, StageTimes};

use crate::error::{cv, TrackError};

/// The `[matcher]` table of the tool's parameter set: which depth parameter set is used
/// without `--params`, and how the search range follows the tip (see [`StripMatcher`]).
/// `Default` is the shipped set (`configs/forceps-default.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StripParams {
    /// The stereo-depth preset used without `--params`.
    pub preset: String,
    /// `table.key=value` overrides applied to that preset (not to a `--params` file).
    pub overrides: Vec<String>,
    /// First frame: the search range is this share of the view width.
    pub first_range_frac: f64,
    /// Later frames: the range is this many times the tip disparity (at least the set's).
    pub range_per_disparity: f64,
    /// The range grows again when the tip disparity passes this share of it.
    pub regrow_at_frac: f64,
    /// Rows/columns of context around the strip beyond the matcher's own windows, px.
    pub context_px: i32,
}

impl Default for StripParams {
    /// The shipped set's `[matcher]` table.
    fn default() -> Self {
        crate::params::TrackParams::shipped_ref().matcher.clone()
    }
}

impl StripParams {
    /// The depth parameter set: the file given (`--params`, used as is), or
    /// [`StripParams::preset`] with [`StripParams::overrides`].
    pub fn depth_params(&self, path: Option<&Path>) -> Result<DepthParams, TrackError> {
        Ok(match path {
            Some(p) => DepthParams::load(p)?,
            None => DepthParams::preset_with_overrides(&self.preset, &self.overrides)?,
        })
    }
}

/// Load a parameter file as given, or the shipped set's preset with its overrides
/// ([`StripParams::depth_params`] of the shipped set).
pub fn load_params(path: Option<&Path>) -> Result<DepthParams, TrackError> {
    StripParams::default().depth_params(path)
}

/// A matcher built once per run (it keeps OpenCV's buffers between calls), rebuilt only
/// when the search range must change.
///
/// Two settings of the parameter set are changed for strips, and the run's CSV header says
/// so: `prefilter.pad_left` is off (the strip already holds the search range left of the
/// box, padding would double the work; a strip cut at the view's left edge is padded by just
/// the missing columns, [`crate::geometry::Strip`]), and `post.fill_holes` is off (filled holes are not
/// measurements; the tip rule uses valid disparities only).
///
/// The search range adapts ([`StripParams`]; shipped values in brackets): the first frame
/// is matched with a wide range (`first_range_frac` of the view width [a quarter]), then
/// the range is `max(num_disparities of the set, range_per_disparity x the tip disparity
/// [1.5])` rounded up to 16, and it grows again whenever the tip disparity passes
/// `regrow_at_frac` of it [80 %] (an instrument close to the lens has a large disparity).
#[derive(Debug)]
pub struct StripMatcher {
    inner: Matcher,
    /// `num_disparities` of the parameter set as given (the smallest range used).
    base_num: i32,
    rule: StripParams,
}

/// Up to a multiple of 16, at least 16 (OpenCV's rule for `numDisparities`).
fn round_up_16(v: f64) -> i32 {
    ((v.max(16.0) / 16.0).ceil() as i32) * 16
}

impl StripMatcher {
    /// A matcher with the shipped range rule ([`StripParams::default`]).
    pub fn new(params: &DepthParams) -> Result<Self, TrackError> {
        Self::with_rule(params, &StripParams::default())
    }

    /// A matcher whose search range follows `rule`.
    pub fn with_rule(params: &DepthParams, rule: &StripParams) -> Result<Self, TrackError> {
        let mut p = params.clone();
        p.prefilter.pad_left = false;
        p.post.fill_holes = false;
        Ok(Self {
            base_num: p.matcher.num_disparities,
            inner: Matcher::new(&p)?,
            rule: rule.clone(),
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

    fn set_num(&mut self, num: i32) -> Result<(), TrackError> {
        if num != self.inner.params().matcher.num_disparities {
            let mut p = self.inner.params().clone();
            p.matcher.num_disparities = num;
            self.inner = Matcher::new(&p)?;
        }
        Ok(())
    }

    /// A wide first search: `first_range_frac` of the view width (at least the set's range).
    pub fn widen_for_first_frame(&mut self, view_width_px: u32) -> Result<(), TrackError> {
        let wide = f64::from(view_width_px) * self.rule.first_range_frac;
        self.set_num(round_up_16(wide).max(self.base_num))
    }

    /// Fit the range to a measured tip disparity (see the type's docs).
    pub fn fit_to(&mut self, tip_disparity_px: f64, first: bool) -> Result<(), TrackError> {
        let min = f64::from(self.inner.params().matcher.min_disparity);
        let needed = round_up_16(self.rule.range_per_disparity * tip_disparity_px - min).max(self.base_num);
        let range = f64::from(self.search_range_px());
        if first || tip_disparity_px > self.rule.regrow_at_frac * range {
            self.set_num(needed)?;
        }
        Ok(())
    }

    /// Rows/columns of context the matcher needs around the box (half block, the median
    /// and bilateral windows, and `context_px` of smoothing context).
    pub fn margin_px(&self) -> i32 {
        let p = self.inner.params();
        p.matcher.block_size / 2
            + p.post.median_size.max(0) / 2
            + p.prefilter.bilateral_diameter.max(0) / 2
            + self.rule.context_px
    }

    /// Disparity of `left` against `right` (8-bit BGR strips, rectified, same size), px,
    /// row-major; invalid pixels `+inf`; with the time of each stage.
    pub fn compute(&mut self, left: &Mat, right: &Mat) -> Result<(FloatImage, StageTimes), TrackError> {
        Ok(self.inner.compute_timed(left, right)?)
    }
}

/// The values of a float image inside `rect`, row-major (`values[v * width + u]`).
pub fn float_values_in(img: &FloatImage, rect: opencv::core::Rect) -> Result<Vec<f32>, TrackError> {
    let (x0, y0) = (rect.x.max(0) as usize, rect.y.max(0) as usize);
    let (w, h) = (rect.width.max(0) as usize, rect.height.max(0) as usize);
    if x0 + w > img.width || y0 + h > img.height {
        return Err(TrackError::invalid(
            "disparity box",
            format!("{rect:?} outside a {}x{} disparity image", img.width, img.height),
        ));
    }
    let mut out = Vec::with_capacity(w * h);
    for v in y0..y0 + h {
        out.extend_from_slice(&img.data[v * img.width + x0..v * img.width + x0 + w]);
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

/// Chroma `max(B,G,R) - min(B,G,R)` of an 8-bit BGR image inside `rect`, row-major.
pub fn chroma_in(bgr: &Mat, rect: opencv::core::Rect) -> Result<Vec<u8>, TrackError> {
    use opencv::core::Vec3b;
    let mut out = Vec::with_capacity((rect.width * rect.height).max(0) as usize);
    for v in rect.y..rect.y + rect.height {
        let row = cv(bgr.at_row::<Vec3b>(v), || format!("colour row {v}"))?;
        let (a, b) = (rect.x as usize, (rect.x + rect.width) as usize);
        let slice = row.get(a..b).ok_or_else(|| {
            TrackError::invalid(
                "colour box",
                format!("columns {a}..{b} outside a {} wide image", bgr.cols()),
            )
        })?;
        out.extend(slice.iter().map(|p| {
            let (mx, mn) = (p[0].max(p[1]).max(p[2]), p[0].min(p[1]).min(p[2]));
            mx - mn
        }));
    }
    Ok(out)
}

/// The `rect` part of `m` as its own image, with `pad` columns added on its left
/// ([`stereo_depth::matcher::pad_left`]'s copies of its first column): a strip cut at the
/// view's left edge ([`crate::geometry::Strip`]). One copy either way.
pub fn strip_of(m: &Mat, rect: opencv::core::Rect, pad: i32) -> Result<Mat, TrackError> {
    let part = cv(Mat::roi(m, rect), || format!("strip {rect:?}"))?;
    if pad <= 0 {
        return cv(part.try_clone(), || format!("strip {rect:?}"));
    }
    Ok(stereo_depth::matcher::pad_left(&part, pad)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Rect, Scalar, CV_32F};

    #[test]
    fn search_range_grows_with_the_tip_disparity() {
        let p = DepthParams::preset(&StripParams::default().preset).unwrap();
        let base = p.matcher.num_disparities;
        let mut m = StripMatcher::new(&p).unwrap();
        assert!(!m.params().prefilter.pad_left && !m.params().post.fill_holes);
        m.widen_for_first_frame(1200).unwrap();
        assert_eq!(m.search_range_px(), 304.max(base) + p.matcher.min_disparity);
        m.fit_to(90.0, true).unwrap();
        assert_eq!(m.params().matcher.num_disparities, 144.max(base));
        // Small changes keep the matcher; passing 80 % of the range grows it.
        m.fit_to(100.0, false).unwrap();
        assert_eq!(m.params().matcher.num_disparities, 144.max(base));
        m.fit_to(130.0, false).unwrap();
        assert_eq!(m.params().matcher.num_disparities, 208.max(base));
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
        let f = FloatImage::from_mat(&m).unwrap();
        assert_eq!(float_values_in(&f, Rect::new(1, 0, 3, 2)).unwrap(), vals);
    }
}
