//! The TOML parameter set of the matcher, its pre-filtering and its post-processing, with
//! validation that names the key, the value and the rule.
//!
//! Every key is documented in `docs/stereo-depth.md`. Presets ship in `configs/` and are
//! compiled into the crate, so `DepthParams::preset("kitti")` works from any folder. Files
//! and `--set` also take OpenCV's names of the keys (`blockSize`, `P1`, `lambda`: see
//! [`names`]); an unknown key is reported with the closest one.

pub mod names;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::DepthError;

/// The presets shipped in `configs/`, by name, compiled in.
pub const PRESETS: &[(&str, &str)] = &[
    ("default", include_str!("../../../configs/default.toml")),
    ("fast", include_str!("../../../configs/fast.toml")),
    ("kitti", include_str!("../../../configs/kitti.toml")),
    ("middlebury", include_str!("../../../configs/middlebury.toml")),
    ("laparoscope", include_str!("../../../configs/laparoscope.toml")),
    ("plain-sgbm", include_str!("../../../configs/plain-sgbm.toml")),
];

/// Which OpenCV matcher computes the raw disparity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    /// `cv::StereoSGBM` (semi-global block matching).
    Sgbm,
    /// `cv::StereoBM` (local block matching; grey input only).
    Bm,
}

/// `cv::StereoSGBM` modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SgbmMode {
    /// 5 directions, one pass (`MODE_SGBM`).
    Sgbm,
    /// 8 directions, full image in memory (`MODE_HH`).
    Hh,
    /// 3 directions (`MODE_SGBM_3WAY`): fastest.
    #[serde(rename = "sgbm_3way")]
    Sgbm3way,
    /// 4 directions (`MODE_HH4`).
    Hh4,
}

impl SgbmMode {
    pub(crate) fn to_cv(self) -> i32 {
        use opencv::calib3d;
        match self {
            SgbmMode::Sgbm => calib3d::StereoSGBM_MODE_SGBM,
            SgbmMode::Hh => calib3d::StereoSGBM_MODE_HH,
            SgbmMode::Sgbm3way => calib3d::StereoSGBM_MODE_SGBM_3WAY,
            SgbmMode::Hh4 => calib3d::StereoSGBM_MODE_HH4,
        }
    }
}

/// `cv::StereoBM` pre-filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BmPreFilter {
    NormalizedResponse,
    Xsobel,
}

/// Image channels given to the matcher.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorInput {
    /// Convert to one grey channel first.
    Grey,
    /// Keep three colour channels (SGBM only; P1/P2 defaults scale with the channels).
    Color,
}

/// The `[matcher]` table: OpenCV's matcher parameters, with OpenCV's names in snake case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MatcherParams {
    pub algorithm: Algorithm,
    /// Smallest disparity searched, px (`minDisparity`).
    pub min_disparity: i32,
    /// Number of disparities searched, a positive multiple of 16 (`numDisparities`).
    pub num_disparities: i32,
    /// Matching window side, odd (`blockSize`; SGBM 1..=11, BM 5..=255).
    pub block_size: i32,
    /// SGBM smoothness penalty for a 1 px disparity change; default `8 * channels * block_size^2`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p1: Option<i32>,
    /// SGBM penalty for larger changes, must exceed `p1`; default `32 * channels * block_size^2`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p2: Option<i32>,
    /// OpenCV's internal left-right check tolerance, px; negative disables (`disp12MaxDiff`).
    pub disp12_max_diff: i32,
    /// Clamp of the pre-filtered image, 1..=63 (`preFilterCap`).
    pub pre_filter_cap: i32,
    /// Margin in percent by which the best cost must win, 0..=100 (`uniquenessRatio`).
    pub uniqueness_ratio: i32,
    /// Largest blob removed as a speckle, px; 0 disables (`speckleWindowSize`).
    pub speckle_window_size: i32,
    /// Disparity variation inside a connected blob, px (`speckleRange`).
    pub speckle_range: i32,
    /// SGBM mode.
    pub mode: SgbmMode,
    /// BM only: pre-filter type.
    #[serde(default = "default_bm_pre_filter")]
    pub bm_pre_filter_type: BmPreFilter,
    /// BM only: pre-filter window, odd 5..=255.
    #[serde(default = "default_bm_pre_filter_size")]
    pub bm_pre_filter_size: i32,
    /// BM only: minimum texture in the window, >= 0.
    #[serde(default = "default_bm_texture_threshold")]
    pub bm_texture_threshold: i32,
}

fn default_bm_pre_filter() -> BmPreFilter {
    BmPreFilter::Xsobel
}
fn default_bm_pre_filter_size() -> i32 {
    9
}
fn default_bm_texture_threshold() -> i32 {
    10
}

/// The `[prefilter]` table: what is done to the images before matching.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrefilterParams {
    /// Grey or colour input.
    pub color: ColorInput,
    /// Bilateral filter window diameter, px; 0 = off (the depth-map paper's smoothing).
    pub bilateral_diameter: i32,
    /// Bilateral filter colour sigma (grey levels).
    pub bilateral_sigma_color: f64,
    /// Bilateral filter space sigma, px.
    pub bilateral_sigma_space: f64,
    /// Pad both images on the left by `min_disparity + num_disparities` replicated columns
    /// before matching, so that the left band (where OpenCV gives no disparity) is matched
    /// against the part of the range that is visible.
    pub pad_left: bool,
    /// Match at this fraction of the input resolution (0.25..=1.0; 1 = full resolution).
    /// The disparity is brought back to the input size and scale.
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

/// The `[post]` table: post-processing switches, applied in the order of the fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PostParams {
    /// Explicit left-right consistency check with a right matcher.
    pub lr_check: bool,
    /// Largest |d_left - d_right| kept by the left-right check, px (> 0).
    pub lr_max_diff_px: f64,
    /// ximgproc weighted-least-squares filter guided by the left image (uses a right matcher).
    pub wls: bool,
    /// WLS smoothness (`lambda`), > 0.
    pub wls_lambda: f64,
    /// WLS edge sensitivity (`sigmaColor`), > 0.
    pub wls_sigma_color: f64,
    /// After WLS, pixels whose WLS confidence (0..=1) is below this are made invalid; 0 keeps all.
    pub wls_min_confidence: f64,
    /// Before the row fill: invalid pixels inside a segment of the left image (OpenCV's
    /// graph-based segmentation) take the plane fitted robustly to the segment's valid
    /// disparities, see [`crate::plane`].
    #[serde(default)]
    pub plane_fill: bool,
    /// The segmentation's `k` (larger: larger segments), > 0.
    #[serde(default = "default_plane_k")]
    pub plane_fill_segment_k: f64,
    /// The segmentation's smallest segment, px (>= 1).
    #[serde(default = "default_plane_min_segment")]
    pub plane_fill_min_segment_px: i32,
    /// Largest distance of a disparity from its segment's plane that counts as an inlier
    /// of the fit, px (> 0).
    #[serde(default = "one")]
    pub plane_fill_inlier_px: f64,
    /// Fill invalid pixels along each row: runs between two neighbours that differ by at
    /// most `fill_interpolate_max_step_px` are interpolated, other runs (occlusions) take the
    /// lower (background) neighbour; the left band takes its right neighbour.
    pub fill_holes: bool,
    /// See `fill_holes`, px (>= 0).
    pub fill_interpolate_max_step_px: f64,
    /// Median filter on the final disparity: 0 (off), 3 or 5.
    pub median_size: i32,
    /// Last step: sub-pixel refinement of every valid disparity against the grey images
    /// (Gauss-Newton on the window SSD), see [`crate::refine`].
    #[serde(default)]
    pub subpixel_refine: bool,
    /// Window half-size of the refinement, px (1..=7).
    #[serde(default = "default_refine_radius")]
    pub subpixel_radius: usize,
    /// Largest change the refinement may make, px (> 0); beyond it a pixel keeps its value.
    #[serde(default = "default_refine_change")]
    pub subpixel_max_change_px: f64,
}

fn default_plane_k() -> f64 {
    100.0
}
fn default_plane_min_segment() -> i32 {
    20
}
fn default_refine_radius() -> usize {
    2
}
fn default_refine_change() -> f64 {
    1.0
}

/// A complete parameter set (one `configs/*.toml` file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthParams {
    /// Short human description of what the set is for.
    #[serde(default)]
    pub description: String,
    pub matcher: MatcherParams,
    pub prefilter: PrefilterParams,
    pub post: PostParams,
}

impl DepthParams {
    /// Read and validate a parameter file.
    pub fn load(path: &Path) -> Result<Self, DepthError> {
        Self::load_with_overrides(path, &[])
    }

    /// A shipped preset by name (see [`PRESETS`]), validated.
    pub fn preset(name: &str) -> Result<Self, DepthError> {
        Self::preset_with_overrides(name, &[])
    }

    /// Read a file, apply `key=value` overrides (`matcher.num_disparities=128`; values in
    /// TOML syntax), then validate.
    pub fn load_with_overrides(path: &Path, overrides: &[String]) -> Result<Self, DepthError> {
        let text = std::fs::read_to_string(path).map_err(|cause| DepthError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_toml(&text, &path.display().to_string(), overrides)
    }

    /// A preset with `key=value` overrides, validated.
    pub fn preset_with_overrides(name: &str, overrides: &[String]) -> Result<Self, DepthError> {
        let text = PRESETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .ok_or_else(|| DepthError::UnknownPreset {
                name: name.to_owned(),
                known: preset_names().join(", "),
            })?;
        Self::from_toml(text, &format!("preset '{name}'"), overrides)
    }

    /// Parse TOML text (`origin` names it in errors), apply overrides, validate.
    pub fn from_toml(text: &str, origin: &str, overrides: &[String]) -> Result<Self, DepthError> {
        let syntax = |message: String| DepthError::ParamsSyntax {
            origin: origin.to_owned(),
            message,
        };
        let mut value: toml::Table = toml::from_str(text).map_err(|e| syntax(e.to_string()))?;
        names::normalise(&mut value, origin)?;
        for ov in overrides {
            apply_override(&mut value, ov)?;
        }
        let params: DepthParams = toml::Value::Table(value)
            .try_into()
            .map_err(|e: toml::de::Error| syntax(e.to_string()))?;
        params.validate_as(origin)?;
        Ok(params)
    }

    /// Check every value against its allowed range.
    pub fn validate(&self) -> Result<(), DepthError> {
        self.validate_as("parameters")
    }

    fn validate_as(&self, origin: &str) -> Result<(), DepthError> {
        let m = &self.matcher;
        let bad = |key: &str, value: String, rule: &str| {
            Err(DepthError::ParamValue {
                origin: origin.to_owned(),
                key: key.to_owned(),
                value,
                rule: rule.to_owned(),
            })
        };
        if m.num_disparities <= 0 || m.num_disparities % 16 != 0 {
            return bad(
                "matcher.num_disparities",
                m.num_disparities.to_string(),
                "must be a positive multiple of 16",
            );
        }
        if m.num_disparities > MAX_NUM_DISPARITIES {
            return bad(
                "matcher.num_disparities",
                m.num_disparities.to_string(),
                &format!("must be at most {MAX_NUM_DISPARITIES} (and less than the image width)"),
            );
        }
        if m.min_disparity.abs() > 4096 {
            return bad(
                "matcher.min_disparity",
                m.min_disparity.to_string(),
                "must lie in -4096..=4096",
            );
        }
        if m.block_size % 2 == 0 {
            return bad("matcher.block_size", m.block_size.to_string(), "must be odd");
        }
        let (lo, hi) = match m.algorithm {
            Algorithm::Sgbm => (1, 11),
            Algorithm::Bm => (5, 255),
        };
        if m.block_size < lo || m.block_size > hi {
            return bad(
                "matcher.block_size",
                m.block_size.to_string(),
                &format!("must lie in {lo}..={hi} for this matcher"),
            );
        }
        let (p1, p2) = self.penalties();
        if p1 < 0 {
            return bad("matcher.p1", p1.to_string(), "must be >= 0");
        }
        if p2 <= p1 {
            return bad(
                "matcher.p2",
                p2.to_string(),
                &format!("must be greater than p1 (= {p1})"),
            );
        }
        if !(1..=63).contains(&m.pre_filter_cap) {
            return bad(
                "matcher.pre_filter_cap",
                m.pre_filter_cap.to_string(),
                "must lie in 1..=63",
            );
        }
        if !(0..=100).contains(&m.uniqueness_ratio) {
            return bad(
                "matcher.uniqueness_ratio",
                m.uniqueness_ratio.to_string(),
                "must lie in 0..=100",
            );
        }
        if m.speckle_window_size < 0 {
            return bad(
                "matcher.speckle_window_size",
                m.speckle_window_size.to_string(),
                "must be >= 0 (0 disables)",
            );
        }
        if m.speckle_range < 0 {
            return bad(
                "matcher.speckle_range",
                m.speckle_range.to_string(),
                "must be >= 0",
            );
        }
        if m.algorithm == Algorithm::Bm {
            if m.bm_pre_filter_size % 2 == 0 || !(5..=255).contains(&m.bm_pre_filter_size) {
                return bad(
                    "matcher.bm_pre_filter_size",
                    m.bm_pre_filter_size.to_string(),
                    "must be odd and in 5..=255",
                );
            }
            if m.bm_texture_threshold < 0 {
                return bad(
                    "matcher.bm_texture_threshold",
                    m.bm_texture_threshold.to_string(),
                    "must be >= 0",
                );
            }
            if self.prefilter.color == ColorInput::Color {
                return bad(
                    "prefilter.color",
                    "\"color\"".into(),
                    "the BM matcher takes grey images only: use \"grey\"",
                );
            }
        }
        let f = &self.prefilter;
        if f.bilateral_diameter < 0 || f.bilateral_diameter > 25 {
            return bad(
                "prefilter.bilateral_diameter",
                f.bilateral_diameter.to_string(),
                "must lie in 0..=25 (0 disables)",
            );
        }
        if f.bilateral_diameter > 0 && !(f.bilateral_sigma_color > 0.0 && f.bilateral_sigma_space > 0.0) {
            return bad(
                "prefilter.bilateral_sigma_color",
                format!("{} (space {})", f.bilateral_sigma_color, f.bilateral_sigma_space),
                "both bilateral sigmas must be > 0 when the filter is on",
            );
        }
        if !(0.25..=1.0).contains(&f.scale) {
            return bad("prefilter.scale", f.scale.to_string(), "must lie in 0.25..=1.0");
        }
        let p = &self.post;
        if !(p.lr_max_diff_px > 0.0 && p.lr_max_diff_px.is_finite()) {
            return bad("post.lr_max_diff_px", p.lr_max_diff_px.to_string(), "must be > 0");
        }
        if !(p.wls_lambda > 0.0 && p.wls_lambda.is_finite()) {
            return bad("post.wls_lambda", p.wls_lambda.to_string(), "must be > 0");
        }
        if !(p.wls_sigma_color > 0.0 && p.wls_sigma_color.is_finite()) {
            return bad(
                "post.wls_sigma_color",
                p.wls_sigma_color.to_string(),
                "must be > 0",
            );
        }
        if !(0.0..=1.0).contains(&p.wls_min_confidence) {
            return bad(
                "post.wls_min_confidence",
                p.wls_min_confidence.to_string(),
                "must lie in 0..=1",
            );
        }
        if !(p.plane_fill_segment_k > 0.0 && p.plane_fill_segment_k.is_finite()) {
            return bad(
                "post.plane_fill_segment_k",
                p.plane_fill_segment_k.to_string(),
                "must be > 0",
            );
        }
        if p.plane_fill_min_segment_px < 1 {
            return bad(
                "post.plane_fill_min_segment_px",
                p.plane_fill_min_segment_px.to_string(),
                "must be >= 1",
            );
        }
        if !(p.plane_fill_inlier_px > 0.0 && p.plane_fill_inlier_px.is_finite()) {
            return bad(
                "post.plane_fill_inlier_px",
                p.plane_fill_inlier_px.to_string(),
                "must be > 0",
            );
        }
        if p.fill_interpolate_max_step_px.is_nan() || p.fill_interpolate_max_step_px < 0.0 {
            return bad(
                "post.fill_interpolate_max_step_px",
                p.fill_interpolate_max_step_px.to_string(),
                "must be >= 0",
            );
        }
        if !(1..=7).contains(&p.subpixel_radius) {
            return bad(
                "post.subpixel_radius",
                p.subpixel_radius.to_string(),
                "must lie in 1..=7",
            );
        }
        if p.subpixel_max_change_px.is_nan() || p.subpixel_max_change_px <= 0.0 {
            return bad(
                "post.subpixel_max_change_px",
                p.subpixel_max_change_px.to_string(),
                "must be > 0",
            );
        }
        if ![0, 3, 5].contains(&p.median_size) {
            return bad(
                "post.median_size",
                p.median_size.to_string(),
                "must be 0 (off), 3 or 5",
            );
        }
        Ok(())
    }

    /// Number of image channels the matcher sees.
    pub fn channels(&self) -> i32 {
        match (self.matcher.algorithm, self.prefilter.color) {
            (Algorithm::Sgbm, ColorInput::Color) => 3,
            _ => 1,
        }
    }

    /// The SGBM penalties `(P1, P2)` actually used (explicit, or OpenCV's usual
    /// `8 * cn * bs^2`, `32 * cn * bs^2`).
    pub fn penalties(&self) -> (i32, i32) {
        let area = self.channels() * self.matcher.block_size * self.matcher.block_size;
        (
            self.matcher.p1.unwrap_or(8 * area),
            self.matcher.p2.unwrap_or(32 * area),
        )
    }

    /// Check the disparity range and the block size against the images they meet (OpenCV
    /// crashes, aborts or allocates without bound otherwise): at the matching resolution,
    /// the search span `max(min + num, 0) - min(min, 0)` must be less than the image width,
    /// and the block must fit in the image. `width_px` x `height_px` is the input size.
    pub fn check_image(&self, width_px: i32, height_px: i32) -> Result<(), DepthError> {
        let m = &self.matcher;
        let s = self.prefilter.scale.min(1.0);
        let (w, h) = if s < 1.0 {
            (
                ((f64::from(width_px) * s).round() as i32).max(1),
                ((f64::from(height_px) * s).round() as i32).max(1),
            )
        } else {
            (width_px, height_px)
        };
        let at_scale = if s < 1.0 {
            format!(" at prefilter.scale {s} ({w}x{h} px)")
        } else {
            String::new()
        };
        let origin = format!("{width_px}x{height_px} image");
        let (min_d, num_d) = self.matching_range();
        let span = i64::from(min_d + num_d).max(0) - i64::from(min_d).min(0);
        if span >= i64::from(w) {
            let key = if min_d < 0 && -i64::from(min_d) >= i64::from(w) / 2 {
                ("matcher.min_disparity", m.min_disparity.to_string())
            } else {
                ("matcher.num_disparities", m.num_disparities.to_string())
            };
            return Err(DepthError::ParamValue {
                origin,
                key: key.0.into(),
                value: key.1,
                rule: format!(
                    "the disparity search from min_disparity {} to min_disparity + num_disparities {} spans {span} px{at_scale}, which must be less than the image width ({w} px)",
                    m.min_disparity,
                    i64::from(m.min_disparity) + i64::from(m.num_disparities),
                ),
            });
        }
        if m.block_size > w.min(h) {
            return Err(DepthError::ParamValue {
                origin,
                key: "matcher.block_size".into(),
                value: m.block_size.to_string(),
                rule: format!("the matching block must fit in the image{at_scale} ({w}x{h} px)"),
            });
        }
        Ok(())
    }

    /// The disparity search range `(min_disparity, num_disparities)` at the matching
    /// resolution: the configured range is in input pixels, and `prefilter.scale` shrinks
    /// it (rounded outwards, the count to a multiple of 16).
    pub fn matching_range(&self) -> (i32, i32) {
        let s = self.prefilter.scale;
        let m = &self.matcher;
        if s >= 1.0 {
            return (m.min_disparity, m.num_disparities);
        }
        let lo = (f64::from(m.min_disparity) * s).floor() as i32;
        let hi = (f64::from(m.min_disparity + m.num_disparities) * s).ceil() as i32;
        let num = (((hi - lo).max(1) + 15) / 16) * 16;
        (lo, num)
    }

    /// As TOML text (the exact set used, for the output folder).
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }
}

/// Largest `matcher.num_disparities` accepted at all (the image width bounds it further).
pub const MAX_NUM_DISPARITIES: i32 = 1 << 16;

/// Names of the shipped presets.
pub fn preset_names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// Apply one `key=value` override to a parsed (and [`names::normalise`]d) TOML table. The
/// key is `table.key` or a bare key, in the toolkit's names or OpenCV's
/// ([`names::resolve_key`]).
fn apply_override(root: &mut toml::Table, ov: &str) -> Result<(), DepthError> {
    let origin = format!("override '{ov}'");
    let syntax = |message: String| DepthError::ParamsSyntax {
        origin: origin.clone(),
        message,
    };
    let (key, raw) = ov.split_once('=').ok_or_else(|| {
        syntax("expected key=value (table.key=value or an OpenCV name: blockSize=7)".to_owned())
    })?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        return Err(syntax("empty key".to_owned()));
    }
    let parsed: toml::Table = toml::from_str(&format!("v = {raw}"))
        .or_else(|_| toml::from_str(&format!("v = \"{raw}\"")))
        .map_err(|e| syntax(format!("value is not TOML: {e}")))?;
    let value = parsed
        .get("v")
        .cloned()
        .ok_or_else(|| syntax("empty value".to_owned()))?;
    let (table, last) = names::resolve_key(key, &origin)?;
    let value = names::normalise_value(last, value);
    let table = match table {
        None => root,
        Some(t) => root
            .entry(t.to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| syntax(format!("`{t}` is not a table")))?,
    };
    table.insert(last.to_owned(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_parses_and_validates() {
        for name in preset_names() {
            DepthParams::preset(name).unwrap();
        }
    }

    #[test]
    fn override_replaces_a_key() {
        let p =
            DepthParams::preset_with_overrides("default", &["matcher.num_disparities=32".into()]).unwrap();
        assert_eq!(p.matcher.num_disparities, 32);
        let p = DepthParams::preset_with_overrides("default", &["matcher.mode=hh".into()]).unwrap();
        assert_eq!(p.matcher.mode, SgbmMode::Hh);
    }
}
