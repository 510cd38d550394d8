//! The tracker's parameters: a TOML file (`--config`, unknown keys refused) over the defaults
//! below, validated key by key. `configs/slam-default.toml` holds the defaults with comments.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::SlamError;

/// How depth at the left key points is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthMode {
    /// ORB on the right image too, matched along the rectified row, refined to sub-pixel by
    /// SAD over a window and a parabola (ORB-SLAM's stereo matching). The default.
    Sparse,
    /// A dense SGBM disparity map (stereo-depth's matcher) sampled at the key points.
    Sgbm,
}

/// ORB and bucketing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FeatureParams {
    /// Pyramid scale step (ORB `scaleFactor`).
    pub scale_factor: f64,
    /// Pyramid levels (ORB `nlevels`).
    pub levels: i32,
    /// Border without features, px (ORB `edgeThreshold`).
    pub edge_threshold_px: i32,
    /// FAST threshold (grey levels).
    pub fast_threshold: i32,
    /// ORB detects this many times the wanted number before bucketing.
    pub candidate_factor: f64,
    /// Bucketing grid cell side, px.
    pub cell_px: f64,
    /// Spread features over the image with the grid (else: strongest overall).
    pub bucket: bool,
}

impl Default for FeatureParams {
    fn default() -> Self {
        Self {
            scale_factor: 1.2,
            levels: 8,
            edge_threshold_px: 19,
            fast_threshold: 12,
            candidate_factor: 2.0,
            cell_px: 40.0,
            bucket: true,
        }
    }
}

/// Stereo matching of key points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StereoParams {
    pub mode: DepthMode,
    /// stereo-depth preset used in `sgbm` mode.
    pub sgbm_preset: String,
    /// Largest disparity searched (sparse mode), px, of `d + doffs` (the search runs from 0
    /// to this in `d + doffs`, whatever the calibration's offset).
    pub max_disparity_px: f64,
    /// Largest row difference of a right candidate at level 0, px (scaled by the level).
    pub row_tolerance_px: f64,
    /// Largest Hamming distance of a left-right match.
    pub max_hamming: u32,
    /// SAD window half side, px (sub-pixel refinement).
    pub sad_radius_px: i32,
    /// SAD search half range around the descriptor match, px.
    pub sad_search_px: i32,
    /// Points farther than this many baselines are "far": their depth is too uncertain to
    /// constrain translation, so the refinement uses only their left-image position (which
    /// mostly constrains rotation), not their right-image column.
    pub far_baselines: f64,
    /// Points farther than this many baselines make no map points; used when the disparity
    /// noise is not measured (see `max_depth_rel_noise`).
    pub max_depth_baselines: f64,
    /// The depth limit from the measured disparity noise: points make map points while
    /// their relative depth noise `sigma_d / d` is at most this (`f * this / sigma_d`
    /// baselines, at least `max_depth_baselines`, at most 100), with `sigma_d` measured by the
    /// calibration check over the first `offset_frames` frames. It replaces
    /// `max_depth_baselines` (and `far_baselines` when that is not below it) when the noise is
    /// measured. 0 keeps `max_depth_baselines`.
    pub max_depth_rel_noise: f64,
    /// The depth limit's floor, in baselines, when the calibration check saw far points and
    /// found the offset right (none below zero beyond noise): then far depths carry no offset
    /// bias that the images show, and points out to this make map points (the noise rule of
    /// `max_depth_rel_noise` may take it further). When the check found the offset wrong (its
    /// correction is a lower bound), had no far points to look at, or did not run, the floor
    /// is `max_depth_baselines`. 0: `max_depth_baselines` always.
    pub checked_depth_baselines: f64,
    /// A correction added to the calibration's disparity offset, px: depth is
    /// `Z = f B / (d + doffs + disparity_offset_px)` with `doffs = cx_right - cx_left` of the
    /// rectified pair (docs/conventions.md). 0 trusts the calibration.
    pub disparity_offset_px: f64,
    /// Estimate the offset from the motion over the first `offset_frames` frames, without
    /// ground truth ([`crate::offset`]); used instead of the calibration's (plus
    /// `disparity_offset_px`) when its standard error is at most `offset_max_sigma_px`.
    pub estimate_disparity_offset: bool,
    /// Frames the estimate uses (their consecutive pairs).
    pub offset_frames: usize,
    /// Offsets tried: the calibration's (plus `disparity_offset_px`) +- this, px.
    pub offset_search_px: f64,
    /// Largest standard error of an estimate that is used, px.
    pub offset_max_sigma_px: f64,
    /// The calibration check (sparse mode): right key points are also searched this far
    /// beyond zero disparity (`d + doffs` down to minus this, px), where no point in front of
    /// the cameras can be; those matches make no depth, they are counted ([`crate::check`]).
    /// 0 turns the check off.
    pub below_zero_search_px: f64,
    /// When the check over the first `offset_frames` frames shows far key points below zero,
    /// raise the offset by the smallest correction that puts their lower edge at zero (a
    /// lower bound of the error), and track every frame with it.
    pub below_zero_correction: bool,
}

impl Default for StereoParams {
    fn default() -> Self {
        Self {
            mode: DepthMode::Sparse,
            sgbm_preset: "kitti".into(),
            max_disparity_px: 192.0,
            row_tolerance_px: 2.0,
            max_hamming: 75,
            sad_radius_px: 5,
            sad_search_px: 5,
            far_baselines: 30.0,
            max_depth_baselines: 30.0,
            max_depth_rel_noise: 0.01,
            checked_depth_baselines: 60.0,
            disparity_offset_px: 0.0,
            estimate_disparity_offset: false,
            offset_frames: 20,
            offset_search_px: 3.0,
            offset_max_sigma_px: 0.25,
            below_zero_search_px: 4.0,
            below_zero_correction: true,
        }
    }
}

impl StereoParams {
    /// Whether the calibration check runs: sparse mode with a search below zero.
    pub fn calibration_check(&self) -> bool {
        self.mode == DepthMode::Sparse && self.below_zero_search_px > 0.0
    }
}

/// Tracking, keyframes and the local map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingParams {
    /// Search radius around a map point's predicted position, px (times the level scale).
    pub match_radius_px: f64,
    /// Search radius after the pose is refined, px.
    pub refine_radius_px: f64,
    /// Largest Hamming distance of a map-point match.
    pub max_hamming: u32,
    /// Best / second-best distance ratio of a guided match.
    pub ratio: f64,
    /// Ratio test of the brute-force matcher (relocalisation, frame to frame).
    pub bf_ratio: f64,
    /// RANSAC inlier threshold, px.
    pub ransac_threshold_px: f64,
    pub ransac_iterations: i32,
    /// RANSAC iterations of a relocalisation: its brute-force matches have no pose to
    /// start from and many outliers, and it runs only when guided matching failed.
    pub reloc_ransac_iterations: i32,
    /// Fewer refined inliers than this: the frame is lost.
    pub min_inliers: usize,
    /// A relocalisation needs this many inliers.
    pub reloc_min_inliers: usize,
    /// Keyframes whose points make the local map.
    pub local_keyframes: usize,
    /// A keyframe at least every this many frames.
    pub keyframe_max_interval: usize,
    /// A keyframe when fewer map points than this fraction of the last keyframe's are tracked.
    pub keyframe_track_ratio: f64,
    /// A keyframe when fewer inliers than this are tracked.
    pub keyframe_min_inliers: usize,
    /// After this many lost frames in a row the map is started again at the bridged pose.
    pub max_lost_frames: usize,
    /// The windowed bundle adjustment at each keyframe: the last this many keyframes (0: off)
    /// and the points they share, in up to `ba_iterations` Levenberg-Marquardt steps
    /// ([`crate::ba`]).
    pub ba_keyframes: usize,
    pub ba_iterations: usize,
}

impl Default for TrackingParams {
    fn default() -> Self {
        Self {
            match_radius_px: 15.0,
            refine_radius_px: 4.0,
            max_hamming: 80,
            ratio: 0.9,
            bf_ratio: 0.8,
            ransac_threshold_px: 2.0,
            ransac_iterations: 200,
            reloc_ransac_iterations: 2000,
            min_inliers: 25,
            reloc_min_inliers: 40,
            local_keyframes: 6,
            keyframe_max_interval: 6,
            keyframe_track_ratio: 0.8,
            keyframe_min_inliers: 150,
            max_lost_frames: 30,
            ba_keyframes: 0,
            ba_iterations: 5,
        }
    }
}

/// Every parameter of the tracker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlamParams {
    /// Features kept per left image.
    pub features: usize,
    pub feature: FeatureParams,
    pub stereo: StereoParams,
    pub tracking: TrackingParams,
}

impl Default for SlamParams {
    fn default() -> Self {
        Self {
            features: 2000,
            feature: FeatureParams::default(),
            stereo: StereoParams::default(),
            tracking: TrackingParams::default(),
        }
    }
}

impl SlamParams {
    /// Read a TOML file over the defaults.
    pub fn load(path: &Path) -> Result<Self, SlamError> {
        let text = std::fs::read_to_string(path).map_err(|e| SlamError::file(path, e.to_string()))?;
        // An unknown key gets the closest key named ("did you mean ...?").
        let p: SlamParams = toml::from_str(&text)
            .map_err(|e| SlamError::file(path, stereo_cli::suggest::with_field_hint(&e.to_string())))?;
        p.validate()?;
        Ok(p)
    }

    /// Check every value against its allowed range.
    pub fn validate(&self) -> Result<(), SlamError> {
        let pos = |key: &str, v: f64| -> Result<(), SlamError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SlamError::param(key, v, "must be a finite number > 0"))
            }
        };
        if !(50..=20_000).contains(&self.features) {
            return Err(SlamError::param(
                "features",
                self.features,
                "must be in 50..=20000",
            ));
        }
        let f = &self.feature;
        if !(f.scale_factor > 1.0 && f.scale_factor <= 2.0) {
            return Err(SlamError::param(
                "feature.scale_factor",
                f.scale_factor,
                "must be in (1, 2]",
            ));
        }
        if !(1..=12).contains(&f.levels) {
            return Err(SlamError::param("feature.levels", f.levels, "must be in 1..=12"));
        }
        if !(1..=64).contains(&f.edge_threshold_px) {
            return Err(SlamError::param(
                "feature.edge_threshold_px",
                f.edge_threshold_px,
                "must be in 1..=64",
            ));
        }
        if !(1..=100).contains(&f.fast_threshold) {
            return Err(SlamError::param(
                "feature.fast_threshold",
                f.fast_threshold,
                "must be in 1..=100",
            ));
        }
        if !(f.candidate_factor >= 1.0 && f.candidate_factor <= 10.0) {
            return Err(SlamError::param(
                "feature.candidate_factor",
                f.candidate_factor,
                "must be in 1..=10",
            ));
        }
        pos("feature.cell_px", f.cell_px)?;
        let s = &self.stereo;
        if stereo_depth::params::PRESETS
            .iter()
            .all(|(n, _)| *n != s.sgbm_preset)
        {
            return Err(SlamError::param(
                "stereo.sgbm_preset",
                &s.sgbm_preset,
                "must name a stereo-depth preset (default, fast, kitti, middlebury, laparoscope, plain-sgbm)",
            ));
        }
        pos("stereo.max_disparity_px", s.max_disparity_px)?;
        pos("stereo.row_tolerance_px", s.row_tolerance_px)?;
        pos("stereo.far_baselines", s.far_baselines)?;
        pos("stereo.max_depth_baselines", s.max_depth_baselines)?;
        if !(s.checked_depth_baselines.is_finite() && (0.0..=100.0).contains(&s.checked_depth_baselines)) {
            return Err(SlamError::param(
                "stereo.checked_depth_baselines",
                s.checked_depth_baselines,
                "must be in 0..=100 (0: max_depth_baselines always)",
            ));
        }
        if !(s.max_depth_rel_noise.is_finite() && (0.0..=0.5).contains(&s.max_depth_rel_noise)) {
            return Err(SlamError::param(
                "stereo.max_depth_rel_noise",
                s.max_depth_rel_noise,
                "must be in 0..=0.5 (0: max_depth_baselines always)",
            ));
        }
        if !(s.disparity_offset_px.is_finite() && s.disparity_offset_px.abs() <= 20.0) {
            return Err(SlamError::param(
                "stereo.disparity_offset_px",
                s.disparity_offset_px,
                "must be a finite number in -20..=20 px",
            ));
        }
        if !(3..=1000).contains(&s.offset_frames) {
            return Err(SlamError::param(
                "stereo.offset_frames",
                s.offset_frames,
                "must be in 3..=1000",
            ));
        }
        if !(s.offset_search_px > 0.0 && s.offset_search_px <= 20.0) {
            return Err(SlamError::param(
                "stereo.offset_search_px",
                s.offset_search_px,
                "must be in (0, 20] px",
            ));
        }
        pos("stereo.offset_max_sigma_px", s.offset_max_sigma_px)?;
        let b = s.below_zero_search_px;
        if !(b == 0.0 || (2.0..=20.0).contains(&b)) {
            return Err(SlamError::param(
                "stereo.below_zero_search_px",
                b,
                "must be 0 (no calibration check) or in 2..=20 px",
            ));
        }
        if !(1..=256).contains(&s.max_hamming) {
            return Err(SlamError::param(
                "stereo.max_hamming",
                s.max_hamming,
                "must be in 1..=256",
            ));
        }
        if !(1..=10).contains(&s.sad_radius_px) || !(1..=20).contains(&s.sad_search_px) {
            return Err(SlamError::param(
                "stereo.sad_radius_px/sad_search_px",
                format!("{}/{}", s.sad_radius_px, s.sad_search_px),
                "must be in 1..=10 and 1..=20",
            ));
        }
        let t = &self.tracking;
        pos("tracking.match_radius_px", t.match_radius_px)?;
        pos("tracking.refine_radius_px", t.refine_radius_px)?;
        pos("tracking.ransac_threshold_px", t.ransac_threshold_px)?;
        if !(1..=256).contains(&t.max_hamming) {
            return Err(SlamError::param(
                "tracking.max_hamming",
                t.max_hamming,
                "must be in 1..=256",
            ));
        }
        for (key, v) in [
            ("tracking.ratio", t.ratio),
            ("tracking.bf_ratio", t.bf_ratio),
            ("tracking.keyframe_track_ratio", t.keyframe_track_ratio),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(SlamError::param(key, v, "must be in (0, 1]"));
            }
        }
        if t.ransac_iterations < 10 {
            return Err(SlamError::param(
                "tracking.ransac_iterations",
                t.ransac_iterations,
                "must be >= 10",
            ));
        }
        if t.reloc_ransac_iterations < 10 {
            return Err(SlamError::param(
                "tracking.reloc_ransac_iterations",
                t.reloc_ransac_iterations,
                "must be >= 10",
            ));
        }
        if t.min_inliers < 6 || t.reloc_min_inliers < t.min_inliers {
            return Err(SlamError::param(
                "tracking.min_inliers/reloc_min_inliers",
                format!("{}/{}", t.min_inliers, t.reloc_min_inliers),
                "need 6 <= min_inliers <= reloc_min_inliers",
            ));
        }
        if t.local_keyframes == 0 || t.keyframe_max_interval == 0 {
            return Err(SlamError::param(
                "tracking.local_keyframes/keyframe_max_interval",
                format!("{}/{}", t.local_keyframes, t.keyframe_max_interval),
                "must be >= 1",
            ));
        }
        // The adjustment solves a dense system of 6 unknowns a keyframe at every keyframe.
        if t.ba_keyframes > 30 || t.ba_keyframes == 1 || t.ba_iterations > 100 {
            return Err(SlamError::param(
                "tracking.ba_keyframes/ba_iterations",
                format!("{}/{}", t.ba_keyframes, t.ba_iterations),
                "ba_keyframes must be 0 (off) or 2..=30, ba_iterations at most 100",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped file is the defaults, key for key.
    #[test]
    fn shipped_default_file_equals_the_built_in_defaults() {
        let text = include_str!("../../../configs/slam-default.toml");
        let p: SlamParams = toml::from_str(text).expect("configs/slam-default.toml parses");
        assert_eq!(p, SlamParams::default());
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused_by_name() {
        assert!(toml::from_str::<SlamParams>("[tracking]\nmin_inlier = 3\n").is_err());
        let e = toml::from_str::<SlamParams>("[tracking]\nmin_inlier = 3\n").unwrap_err();
        let hinted = stereo_cli::suggest::with_field_hint(&e.to_string());
        assert!(hinted.ends_with("did you mean `min_inliers`?"), "{hinted}");
        let p: SlamParams = toml::from_str("[tracking]\nmin_inliers = 3\n").expect("parses");
        let e = p.validate().expect_err("too few").to_string();
        assert!(e.contains("min_inliers"), "{e}");
        for bad in [
            "[tracking]\nba_keyframes = 1\n",
            "[tracking]\nba_keyframes = 31\n",
            "[stereo]\nchecked_depth_baselines = 101\n",
        ] {
            let p: SlamParams = toml::from_str(bad).expect("parses");
            let e = p.validate().expect_err(bad).to_string();
            assert!(
                e.contains("ba_keyframes") || e.contains("checked_depth_baselines"),
                "{e}"
            );
        }
        let p: SlamParams = toml::from_str("[tracking]\nba_keyframes = 3\n").expect("parses");
        p.validate().expect("3 keyframes");
    }
}
