//! The matcher: OpenCV's SGBM or BM built once from a [`DepthParams`], plus the configured
//! pre-filtering and post-processing, reused for every frame.

use std::time::Instant;

use opencv::calib3d::{self, StereoBM, StereoMatcher, StereoMatcherTrait, StereoSGBM};
use opencv::core::{self, Mat, Ptr, Rect, Size, CV_32F, CV_8U};
use opencv::imgproc;
use opencv::prelude::*;
use opencv::ximgproc::{self, DisparityWLSFilterTrait};
use serde::Serialize;
use stereo_cv::io::FloatImage;

use crate::error::{CvResultExt, DepthError};
use crate::params::{Algorithm, BmPreFilter, DepthParams};
use crate::plane::{plane_fill, PlaneFillOptions};
use crate::post;
use crate::refine::{refine_subpixel, RefineOptions};
use crate::segment::segment_labels;

/// Milliseconds spent in each stage of one [`Matcher::compute_timed`] call.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StageTimes {
    pub prefilter_ms: f64,
    pub match_ms: f64,
    pub right_match_ms: f64,
    pub wls_ms: f64,
    pub post_ms: f64,
    pub total_ms: f64,
}

/// OpenCV matcher(s) and the parameter set, built once and reused per frame.
pub struct Matcher {
    params: DepthParams,
    left: Ptr<StereoMatcher>,
    /// Right matcher, present when the left-right check or WLS needs it.
    right: Option<Ptr<StereoMatcher>>,
    wls: Option<Ptr<ximgproc::DisparityWLSFilter>>,
}

impl std::fmt::Debug for Matcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Matcher")
            .field("params", &self.params)
            .field("right_matcher", &self.right.is_some())
            .field("wls", &self.wls.is_some())
            .finish()
    }
}

impl Matcher {
    /// Validate `params` and build the OpenCV objects.
    pub fn new(params: &DepthParams) -> Result<Self, DepthError> {
        params.validate()?;
        let left = build_matcher(params)?;
        let need_right = params.post.lr_check || params.post.wls;
        let right = if need_right {
            Some(ximgproc::create_right_matcher(build_matcher(params)?).ctx("createRightMatcher")?)
        } else {
            None
        };
        let wls = if params.post.wls {
            let mut f = ximgproc::create_disparity_wls_filter(build_matcher(params)?)
                .ctx("createDisparityWLSFilter")?;
            f.set_lambda(params.post.wls_lambda).ctx("WLS setLambda")?;
            f.set_sigma_color(params.post.wls_sigma_color)
                .ctx("WLS setSigmaColor")?;
            Some(f)
        } else {
            None
        };
        Ok(Self {
            params: params.clone(),
            left,
            right,
            wls,
        })
    }

    /// The parameter set this matcher was built from.
    pub fn params(&self) -> &DepthParams {
        &self.params
    }

    /// Disparity of the left image in pixels (`CV_32F`, same size as the inputs; invalid
    /// pixels are `+inf`, never NaN). Inputs: 8-bit grey or BGR, rectified, same size.
    pub fn compute(&mut self, left: &Mat, right: &Mat) -> Result<Mat, DepthError> {
        let (d, _) = self.compute_timed(left, right)?;
        Ok(d.to_mat()?)
    }

    /// As [`Matcher::compute`], as a [`FloatImage`] (`+inf` invalid) with stage times.
    pub fn compute_timed(&mut self, left: &Mat, right: &Mat) -> Result<(FloatImage, StageTimes), DepthError> {
        let t0 = Instant::now();
        let raw = self.raw_match(left, right)?;
        self.finish(left, right, &raw, t0)
    }

    /// As [`Matcher::compute_timed`], with the matcher's raw output taken from `cache` when
    /// a set with the same pre-filtering and matcher parameters has already matched this
    /// pair (the automatic search, where many sets differ only in their post-processing).
    /// `cache` must belong to this one pair; the result is the same as without it, bit for
    /// bit.
    pub fn compute_cached(
        &mut self,
        left: &Mat,
        right: &Mat,
        cache: &mut RawCache,
    ) -> Result<(FloatImage, StageTimes), DepthError> {
        let t0 = Instant::now();
        let key = raw_key(&self.params);
        // The entry used moves to the end (least recently used first).
        let hit = match cache.raw.iter().position(|(k, _)| *k == key) {
            Some(i) => {
                let entry = cache.raw.remove(i);
                cache.raw.push(entry);
                cache.hits += 1;
                true
            }
            None => {
                let raw = self.raw_match(left, right)?;
                if cache.raw.len() >= RawCache::ENTRIES {
                    cache.raw.remove(0);
                }
                cache.raw.push((key, raw));
                false
            }
        };
        // Either branch leaves the entry last.
        let raw = &cache.raw[cache.raw.len() - 1].1;
        let (d, mut times) = self.finish(left, right, raw, t0)?;
        if hit {
            // The set's own cost, as if it had matched: the cached stages' times are added.
            times.total_ms += raw.times.prefilter_ms + raw.times.match_ms + raw.times.right_match_ms;
        }
        Ok((d, times))
    }

    /// Pre-filtering and matching: the stages that depend only on `prefilter` and `matcher`.
    fn raw_match(&mut self, left: &Mat, right: &Mat) -> Result<Raw, DepthError> {
        let t0 = Instant::now();
        check_pair(left, right)?;
        let p = &self.params;
        let (w, h) = (left.cols(), left.rows());
        p.check_image(w, h)?;
        let mut times = StageTimes::default();

        // Pre-filtering: channels, scale, bilateral (at the matching resolution: its window
        // is in matched pixels, and it costs less there), left padding.
        let mut l = channels(left, p)?;
        let mut r = channels(right, p)?;
        let scaled = p.prefilter.scale < 1.0;
        if scaled {
            let sw = ((f64::from(w) * p.prefilter.scale).round() as i32).max(1);
            let sh = ((f64::from(h) * p.prefilter.scale).round() as i32).max(1);
            l = resize(&l, sw, sh, imgproc::INTER_AREA)?;
            r = resize(&r, sw, sh, imgproc::INTER_AREA)?;
        }
        l = bilateral(l, p)?;
        r = bilateral(r, p)?;
        let (min_d, num_d) = p.matching_range();
        let pad = if p.prefilter.pad_left {
            (min_d + num_d).max(0)
        } else {
            0
        };
        if pad > 0 {
            l = pad_left(&l, pad)?;
            r = pad_left(&r, pad)?;
        }
        // The WLS filter is guided by the left image in colour when there is colour.
        let guide = match (&self.wls, left.channels()) {
            (Some(_), 3) if l.channels() == 1 => {
                let mut g = left.try_clone().ctx("cloning the WLS guide")?;
                if scaled {
                    g = resize(&g, l.cols() - pad, l.rows(), imgproc::INTER_AREA)?;
                }
                if pad > 0 {
                    g = pad_left(&g, pad)?;
                }
                Some(g)
            }
            _ => None,
        };
        let t1 = Instant::now();
        times.prefilter_ms = ms(t1 - t0);

        // Matching.
        // StereoBM leaves some pixels of its output unwritten (OpenCV 4.6): start from
        // OpenCV's own "invalid" value so that no pixel carries stale memory.
        let mut raw_left = invalid_fixed(&l, (min_d - 1) * 16)?;
        self.left
            .compute(&l, &r, &mut raw_left)
            .ctx("StereoMatcher::compute (left)")?;
        let t2 = Instant::now();
        times.match_ms = ms(t2 - t1);
        let raw_right = match self.right.as_mut() {
            Some(rm) => {
                let mut out = invalid_fixed(&l, -(min_d + num_d) * 16)?;
                rm.compute(&r, &l, &mut out)
                    .ctx("StereoMatcher::compute (right)")?;
                Some(out)
            }
            None => None,
        };
        let t3 = Instant::now();
        times.right_match_ms = ms(t3 - t2);

        Ok(Raw {
            l,
            guide,
            raw_left,
            raw_right,
            pad,
            times,
        })
    }

    /// The post-processing of `raw` (WLS, left-right check, planes, fills, median, scale,
    /// refinement; the plane fill's segmentation is memoised by `segment_labels`).
    fn finish(
        &mut self,
        left: &Mat,
        right: &Mat,
        raw: &Raw,
        t0: Instant,
    ) -> Result<(FloatImage, StageTimes), DepthError> {
        let t3 = Instant::now();
        let p = &self.params;
        let (w, h) = (left.cols(), left.rows());
        let (min_d, num_d) = p.matching_range();
        let scaled = p.prefilter.scale < 1.0;
        let (l, guide, raw_left, raw_right, pad) =
            (&raw.l, &raw.guide, &raw.raw_left, &raw.raw_right, raw.pad);
        let mut times = raw.times.clone();
        let mut disp = match (self.wls.as_mut(), raw_right.as_ref()) {
            (Some(wls), Some(rr)) => {
                let mut filtered = Mat::default();
                wls.filter(
                    raw_left,
                    guide.as_ref().unwrap_or(l),
                    &mut filtered,
                    rr,
                    Rect::default(),
                    &Mat::default(),
                )
                .ctx("DisparityWLSFilter::filter")?;
                let mut d = fixed_to_px(&filtered, min_d)?;
                if p.post.wls_min_confidence > 0.0 {
                    let conf = FloatImage::from_mat(&wls.get_confidence_map().ctx("WLS confidence map")?)?;
                    let threshold = (p.post.wls_min_confidence * 255.0) as f32;
                    for (x, c) in d.data.iter_mut().zip(&conf.data) {
                        if *c < threshold {
                            *x = f32::INFINITY;
                        }
                    }
                }
                d
            }
            _ => fixed_to_px(raw_left, min_d)?,
        };
        let t4 = Instant::now();
        times.wls_ms = ms(t4 - t3);

        if p.post.lr_check && !p.post.wls {
            if let Some(rr) = raw_right.as_ref() {
                let right_px = right_fixed_to_px(rr, min_d, num_d)?;
                post::left_right_check(&mut disp, &right_px, p.post.lr_max_diff_px as f32);
            }
        }
        if pad > 0 {
            disp = crop_left(&disp, pad as usize);
        }
        if p.post.plane_fill {
            let labels = segment_labels(
                left,
                disp.width as i32,
                disp.height as i32,
                p.post.plane_fill_segment_k,
                p.post.plane_fill_min_segment_px,
            )?;
            let opts = PlaneFillOptions {
                inlier_px: p.post.plane_fill_inlier_px as f32,
                min_support_px: PLANE_MIN_SUPPORT_PX,
                min_inlier_share: PLANE_MIN_INLIER_SHARE,
                iterations: PLANE_ITERATIONS,
                range_px: (min_d as f32, (min_d + num_d) as f32),
            };
            plane_fill(&mut disp, &labels, opts);
        }
        if p.post.fill_holes {
            post::fill_holes(&mut disp, p.post.fill_interpolate_max_step_px as f32);
        }
        if p.post.median_size > 0 {
            disp = median(&disp, p.post.median_size)?;
        }
        if scaled {
            disp = upscale(&disp, w, h, p.prefilter.scale)?;
        }
        if p.post.subpixel_refine {
            let opts = RefineOptions {
                radius: p.post.subpixel_radius,
                iterations: 4,
                max_change_px: p.post.subpixel_max_change_px as f32,
                min_gradient_sq: 4.0,
            };
            disp = refine_subpixel(&disp, &grey_f32(left)?, &grey_f32(right)?, opts);
        }
        times.post_ms = ms(t4.elapsed());
        times.total_ms = ms(t0.elapsed());
        Ok((disp, times))
    }
}

/// The matcher's output before post-processing, with the pre-filtered left view and the
/// WLS guide it was made from.
struct Raw {
    l: Mat,
    guide: Option<Mat>,
    raw_left: Mat,
    raw_right: Option<Mat>,
    pad: i32,
    times: StageTimes,
}

/// What [`Matcher::compute_cached`] keeps of one pair between parameter sets: the last few
/// raw matches, by their pre-filtering and matcher parameters.
#[derive(Default)]
pub struct RawCache {
    raw: Vec<(String, Raw)>,
    /// Sets that took their raw match from the cache.
    pub hits: usize,
}

impl RawCache {
    /// Raw matches kept (least recently used out first).
    const ENTRIES: usize = 4;
}

impl std::fmt::Debug for RawCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RawCache")
            .field("raw", &self.raw.len())
            .field("hits", &self.hits)
            .finish()
    }
}

/// What the raw match depends on: the pre-filtering, the matcher, whether the right view is
/// matched too (left-right check or WLS) and whether a WLS guide is made.
fn raw_key(p: &DepthParams) -> String {
    format!(
        "{:?} {:?} right {} guide {}",
        p.prefilter,
        p.matcher,
        p.post.lr_check || p.post.wls,
        p.post.wls
    )
}

/// Fewest valid pixels a segment needs for its plane (`post.plane_fill`).
const PLANE_MIN_SUPPORT_PX: usize = 30;
/// Smallest share of a segment's valid pixels its plane must explain.
const PLANE_MIN_INLIER_SHARE: f32 = 0.5;
/// RANSAC hypotheses per segment.
const PLANE_ITERATIONS: usize = 100;

/// A `CV_16S` image of `like`'s size filled with `value` (OpenCV's x16 fixed point).
fn invalid_fixed(like: &Mat, value: i32) -> Result<Mat, DepthError> {
    Mat::new_rows_cols_with_default(
        like.rows(),
        like.cols(),
        core::CV_16S,
        core::Scalar::all(f64::from(value)),
    )
    .ctx("allocating the disparity")
}

fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn build_matcher(p: &DepthParams) -> Result<Ptr<StereoMatcher>, DepthError> {
    let m = &p.matcher;
    let (min_disparity, num_disparities) = p.matching_range();
    match m.algorithm {
        Algorithm::Sgbm => {
            let (p1, p2) = p.penalties();
            let s = StereoSGBM::create(
                min_disparity,
                num_disparities,
                m.block_size,
                p1,
                p2,
                m.disp12_max_diff,
                m.pre_filter_cap,
                m.uniqueness_ratio,
                m.speckle_window_size,
                m.speckle_range,
                m.mode.to_cv(),
            )
            .ctx("StereoSGBM::create")?;
            Ok(s.into())
        }
        Algorithm::Bm => {
            use opencv::calib3d::StereoBMTrait;
            let mut b = StereoBM::create(num_disparities, m.block_size).ctx("StereoBM::create")?;
            b.set_min_disparity(min_disparity)
                .ctx("StereoBM setMinDisparity")?;
            b.set_pre_filter_type(match m.bm_pre_filter_type {
                BmPreFilter::NormalizedResponse => calib3d::StereoBM_PREFILTER_NORMALIZED_RESPONSE,
                BmPreFilter::Xsobel => calib3d::StereoBM_PREFILTER_XSOBEL,
            })
            .ctx("StereoBM setPreFilterType")?;
            b.set_pre_filter_size(m.bm_pre_filter_size)
                .ctx("StereoBM setPreFilterSize")?;
            b.set_pre_filter_cap(m.pre_filter_cap)
                .ctx("StereoBM setPreFilterCap")?;
            b.set_texture_threshold(m.bm_texture_threshold)
                .ctx("StereoBM setTextureThreshold")?;
            b.set_uniqueness_ratio(m.uniqueness_ratio)
                .ctx("StereoBM setUniquenessRatio")?;
            b.set_speckle_window_size(m.speckle_window_size)
                .ctx("StereoBM setSpeckleWindowSize")?;
            b.set_speckle_range(m.speckle_range)
                .ctx("StereoBM setSpeckleRange")?;
            b.set_disp12_max_diff(m.disp12_max_diff)
                .ctx("StereoBM setDisp12MaxDiff")?;
            Ok(b.into())
        }
    }
}

fn check_pair(left: &Mat, right: &Mat) -> Result<(), DepthError> {
    for (name, m) in [("left image", left), ("right image", right)] {
        if m.empty() {
            return Err(DepthError::input(name, "is empty"));
        }
        if m.depth() != CV_8U || !(m.channels() == 1 || m.channels() == 3) {
            return Err(DepthError::input(
                name,
                format!(
                    "must be 8-bit grey or BGR, got depth code {} with {} channels",
                    m.depth(),
                    m.channels()
                ),
            ));
        }
    }
    if left.size().ok() != right.size().ok() {
        return Err(DepthError::input(
            "image pair",
            format!(
                "left is {}x{} but right is {}x{}: a rectified pair has one size",
                left.cols(),
                left.rows(),
                right.cols(),
                right.rows()
            ),
        ));
    }
    Ok(())
}

/// Convert to the channels the matcher wants.
fn channels(image: &Mat, p: &DepthParams) -> Result<Mat, DepthError> {
    let want = p.channels();
    let mut out = Mat::default();
    match (image.channels(), want) {
        (3, 1) => {
            imgproc::cvt_color_def(image, &mut out, imgproc::COLOR_BGR2GRAY).ctx("cvtColor BGR2GRAY")?
        }
        (1, 3) => {
            imgproc::cvt_color_def(image, &mut out, imgproc::COLOR_GRAY2BGR).ctx("cvtColor GRAY2BGR")?
        }
        _ => out = image.try_clone().ctx("cloning input")?,
    }
    Ok(out)
}

/// The bilateral pre-filter (`prefilter.bilateral_*`; `image` itself when it is off).
fn bilateral(image: Mat, p: &DepthParams) -> Result<Mat, DepthError> {
    let f = &p.prefilter;
    if f.bilateral_diameter <= 0 {
        return Ok(image);
    }
    let mut smooth = Mat::default();
    imgproc::bilateral_filter(
        &image,
        &mut smooth,
        f.bilateral_diameter,
        f.bilateral_sigma_color,
        f.bilateral_sigma_space,
        core::BORDER_DEFAULT,
    )
    .ctx("bilateralFilter")?;
    Ok(smooth)
}

/// An 8-bit image as one grey float channel (grey levels 0..=255).
fn grey_f32(m: &Mat) -> Result<FloatImage, DepthError> {
    if m.channels() == 3 {
        let mut g = Mat::default();
        imgproc::cvt_color_def(m, &mut g, imgproc::COLOR_BGR2GRAY).ctx("cvtColor BGR2GRAY")?;
        Ok(FloatImage::from_mat(&g)?)
    } else {
        Ok(FloatImage::from_mat(m)?)
    }
}

pub(crate) fn resize(m: &Mat, w: i32, h: i32, interpolation: i32) -> Result<Mat, DepthError> {
    let mut out = Mat::default();
    imgproc::resize(m, &mut out, Size::new(w, h), 0.0, 0.0, interpolation).ctx("resize")?;
    Ok(out)
}

/// `m` with `pad` columns added on its left, copies of its first column (`prefilter.pad_left`;
/// also used by callers that match strips cut at the image's left edge).
pub fn pad_left(m: &impl core::ToInputArray, pad: i32) -> Result<Mat, DepthError> {
    let mut out = Mat::default();
    core::copy_make_border_def(m, &mut out, 0, 0, pad, 0, core::BORDER_REPLICATE).ctx("copyMakeBorder")?;
    Ok(out)
}

/// OpenCV's `16 * d` (`CV_16S`) or already-float disparity to px; values below
/// `min_disparity` (OpenCV writes `(min_disparity - 1) * 16`) become `+inf`.
fn fixed_to_px(raw: &Mat, min_disparity: i32) -> Result<FloatImage, DepthError> {
    let mut f = Mat::default();
    raw.convert_to(&mut f, CV_32F, 1.0 / 16.0, 0.0)
        .ctx("converting disparity to px")?;
    let mut img = FloatImage::from_mat(&f)?;
    let lo = min_disparity as f32;
    for x in &mut img.data {
        if x.is_nan() || *x < lo {
            *x = f32::INFINITY;
        }
    }
    Ok(img)
}

/// The right matcher's output (negative disparities, `16 * -d`) as positive px.
fn right_fixed_to_px(raw: &Mat, min_disparity: i32, num: i32) -> Result<FloatImage, DepthError> {
    let mut f = Mat::default();
    raw.convert_to(&mut f, CV_32F, -1.0 / 16.0, 0.0)
        .ctx("converting right disparity to px")?;
    let mut img = FloatImage::from_mat(&f)?;
    let (lo, hi) = (min_disparity as f32, (min_disparity + num - 1) as f32);
    for x in &mut img.data {
        if !(*x >= lo && *x <= hi) {
            *x = f32::INFINITY;
        }
    }
    Ok(img)
}

fn crop_left(d: &FloatImage, pad: usize) -> FloatImage {
    let w = d.width.saturating_sub(pad);
    let mut out = FloatImage::new(w, d.height, f32::INFINITY);
    for v in 0..d.height {
        let src = &d.data[v * d.width + pad..(v + 1) * d.width];
        out.data[v * w..(v + 1) * w].copy_from_slice(src);
    }
    out
}

fn median(d: &FloatImage, size: i32) -> Result<FloatImage, DepthError> {
    if d.data.iter().all(|x| x.is_finite()) {
        let mut out = Mat::default();
        imgproc::median_blur(&d.to_mat()?, &mut out, size).ctx("medianBlur")?;
        Ok(FloatImage::from_mat(&out)?)
    } else {
        Ok(post::masked_median(d, size as usize))
    }
}

/// Back to the input size; disparities scale by `1 / scale`. Bilinear when dense, nearest
/// otherwise (so that invalid pixels stay invalid and never blend).
fn upscale(d: &FloatImage, w: i32, h: i32, scale: f64) -> Result<FloatImage, DepthError> {
    let dense = d.data.iter().all(|x| x.is_finite());
    let interp = if dense {
        imgproc::INTER_LINEAR
    } else {
        imgproc::INTER_NEAREST
    };
    let big = resize(&d.to_mat()?, w, h, interp)?;
    let mut out = FloatImage::from_mat(&big)?;
    let k = (1.0 / scale) as f32;
    for x in &mut out.data {
        *x *= k;
    }
    Ok(out)
}
