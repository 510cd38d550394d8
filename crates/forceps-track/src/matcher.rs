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
    /// A window whose longer side exceeds this many px is matched at a lower resolution, so
    /// that its longer side is at most this there (the scale a power of 2^(1/4), on top of
    /// the set's `prefilter.scale`); its disparity is brought back to full resolution for the
    /// tip rule (0: always at the set's own resolution).
    pub max_window_px: u32,
    /// ... but never below this share of the set's resolution (0.25..=1), so that a thin
    /// jaw keeps a few matcher blocks across.
    pub min_window_scale: f64,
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
    /// `prefilter.scale` of the parameter set as given (the finest resolution used).
    base_scale: f64,
    rule: StripParams,
    /// Match every window at the set's own resolution ([`StripMatcher::set_full_resolution`]).
    full_resolution: bool,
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
            base_scale: p.prefilter.scale.min(1.0),
            inner: Matcher::new(&p)?,
            rule: rule.clone(),
            full_resolution: false,
        })
    }

    /// The resolution a window of `w x h` full-resolution px is matched at, as a share of
    /// the set's own: 1, or the largest power of 2^(1/4) that brings the longer side to at
    /// most [`StripParams::max_window_px`], but not below [`StripParams::min_window_scale`].
    pub fn window_level(&self, w: f64, h: f64) -> f64 {
        if self.full_resolution {
            return 1.0;
        }
        let max = f64::from(self.rule.max_window_px);
        let longer = w.max(h) * self.base_scale;
        if max <= 0.0 || longer <= max {
            return 1.0;
        }
        let quarters = (4.0 * (longer / max).log2()).ceil();
        (-quarters / 4.0).exp2().max(self.rule.min_window_scale).min(1.0)
    }

    /// With `on`, windows of any size are matched at the set's own resolution (level 1), as
    /// for a first frame measured again (`measure.first_frame_full_res_frac`).
    pub fn set_full_resolution(&mut self, on: bool) {
        self.full_resolution = on;
    }

    /// Match the next strips at the resolution [`StripMatcher::window_level`] gives for a
    /// window of `w x h` px (the matcher is rebuilt only when that resolution changes);
    /// returns that level.
    pub fn fit_scale_to(&mut self, w: f64, h: f64) -> Result<f64, TrackError> {
        let level = self.window_level(w, h);
        // (stereo-depth matches at a quarter of the resolution at the least)
        let scale = (self.base_scale * level).max(self.base_scale.min(0.25));
        if scale != self.inner.params().prefilter.scale.min(1.0) {
            let mut p = self.inner.params().clone();
            p.prefilter.scale = scale;
            self.inner = Matcher::new(&p)?;
        }
        Ok(level)
    }

    pub fn params(&self) -> &DepthParams {
        self.inner.params()
    }

    /// The whole factor the strips are downscaled by (`1 / prefilter.scale` when that is
    /// one, else 1): [`crate::geometry::Strip::plan_aligned`] makes the strips multiples of it.
    pub fn downscale_factor(&self) -> i32 {
        let inverse = 1.0 / self.inner.params().prefilter.scale.min(1.0);
        let whole = inverse.round();
        if whole > 1.0 && (inverse - whole).abs() < 1e-9 {
            whole as i32
        } else {
            1
        }
    }

    /// Disparities searched to the left of a pixel, full-resolution px: `min_disparity +
    /// num_disparities`, or with `prefilter.scale` below 1 the range OpenCV searches at that
    /// scale (rounded up to 16 there) brought back to full resolution.
    pub fn search_range_px(&self) -> i32 {
        let p = self.inner.params();
        let (lo, num) = p.matching_range();
        let scale = p.prefilter.scale.min(1.0);
        (f64::from(lo + num) / scale).ceil().max(0.0) as i32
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
        // The block and the median work at the matching scale: their reach grows by 1 / scale.
        let scaled = f64::from(p.matcher.block_size / 2 + p.post.median_size.max(0) / 2);
        (scaled / p.prefilter.scale.min(1.0)).ceil() as i32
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

    /// A textured colour view `w x h` and its right view: the same shifted `shift` px left
    /// (disparity `shift` everywhere).
    fn shifted_pair(w: i32, h: i32, shift: f64) -> (Mat, Mat) {
        use opencv::core::{Size, BORDER_REPLICATE};
        use opencv::imgproc;
        opencv::core::set_rng_seed(11).unwrap();
        let mut noise =
            Mat::new_rows_cols_with_default(h, w, opencv::core::CV_8UC1, Scalar::all(0.0)).unwrap();
        opencv::core::randu(&mut noise, &Scalar::all(0.0), &Scalar::all(255.0)).unwrap();
        let mut grey = Mat::default();
        imgproc::gaussian_blur(&noise, &mut grey, Size::new(5, 5), 1.2, 0.0, BORDER_REPLICATE).unwrap();
        let mut left = Mat::default();
        imgproc::cvt_color_def(&grey, &mut left, imgproc::COLOR_GRAY2BGR).unwrap();
        let m = Mat::from_slice_2d(&[[1.0f64, 0.0, -shift], [0.0, 1.0, 0.0]]).unwrap();
        let mut right = Mat::default();
        imgproc::warp_affine(
            &left,
            &mut right,
            &m,
            Size::new(w, h),
            imgproc::INTER_LINEAR,
            BORDER_REPLICATE,
            Scalar::default(),
        )
        .unwrap();
        (left, right)
    }

    #[test]
    fn a_large_window_is_matched_at_a_lower_resolution() {
        let p = StripParams::default().depth_params(None).unwrap();
        let rule = StripParams {
            max_window_px: 128,
            min_window_scale: 0.25,
            ..StripParams::default()
        };
        let m = StripMatcher::with_rule(&p, &rule).unwrap();
        assert_eq!(m.window_level(128.0, 90.0), 1.0);
        assert_eq!(m.window_level(100.0, 256.0), 0.5);
        for side in [129.0, 200.0, 300.0, 500.0] {
            let level = m.window_level(side, side);
            // At most max_window_px there, and within a quarter octave of it.
            assert!(
                level * side <= 128.0 + 1e-9 && level * side > 128.0 * (-0.25f64).exp2(),
                "{side}: {level}"
            );
        }
        assert_eq!(m.window_level(5000.0, 5000.0), 0.25);
        let floored = StripParams {
            min_window_scale: 0.5,
            ..rule
        };
        assert_eq!(
            StripMatcher::with_rule(&p, &floored)
                .unwrap()
                .window_level(300.0, 300.0),
            0.5
        );
        let never = StripParams {
            max_window_px: 0,
            ..StripParams::default()
        };
        assert_eq!(
            StripMatcher::with_rule(&p, &never)
                .unwrap()
                .window_level(5000.0, 5000.0),
            1.0
        );
    }

    #[test]
    fn a_window_matched_at_a_lower_resolution_keeps_its_left_columns_and_its_disparity() {
        // The strip must hold the range OpenCV searches at the lower resolution (rounded up
        // to 16 there, so more than the full-resolution range / 2 at half size): else the
        // box's first columns have no disparity.
        let (left, right) = shifted_pair(480, 400, 70.0);
        let p = StripParams::default().depth_params(None).unwrap();
        let rule = StripParams {
            max_window_px: 128,
            min_window_scale: 0.25,
            ..StripParams::default()
        };
        let mut m = StripMatcher::with_rule(&p, &rule).unwrap();
        m.fit_to(70.0, true).unwrap();
        assert_eq!(m.params().matcher.num_disparities, 112);
        let window = crate::geometry::BoxPx::new(150.0, 60.0, 256.0, 256.0);
        m.fit_scale_to(window.w, window.h).unwrap();
        assert_eq!(m.params().prefilter.scale, 0.5);
        assert_eq!(m.search_range_px(), 128, "64 disparities searched at half size");
        let size = camera_model::ImageSize {
            width: 480,
            height: 400,
        };
        let strip = crate::geometry::Strip::plan(window, size, m.search_range_px(), m.margin_px()).unwrap();
        assert_eq!(strip.pad_left, 0);
        let l = strip_of(&left, strip.rect, strip.pad_left).unwrap();
        let r = strip_of(&right, strip.rect, strip.pad_left).unwrap();
        let (disp, _) = m.compute(&l, &r).unwrap();
        let bis = strip.box_in_strip;
        let values = float_values_in(&disp, bis).unwrap();
        let (w, h) = (bis.width as usize, bis.height as usize);
        for u in 0..4 {
            let valid = (0..h).filter(|v| values[v * w + u].is_finite()).count();
            assert!(valid as f64 >= 0.8 * h as f64, "column {u}: {valid} of {h} valid");
        }
        let mut good: Vec<f32> = values.iter().copied().filter(|d| d.is_finite()).collect();
        assert!(
            good.len() as f64 >= 0.9 * (w * h) as f64,
            "{} of {}",
            good.len(),
            w * h
        );
        good.sort_by(f32::total_cmp);
        let median = good[good.len() / 2];
        assert!((median - 70.0).abs() <= 1.0, "median disparity {median}");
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
