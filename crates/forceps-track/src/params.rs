//! The tool's parameter set: every number that tunes a rule of the tracker to the data, one
//! TOML file with a table per stage (`[track]`, `[measure]`, `[matcher]`, `[tip]`,
//! `[health]`, `[smooth]`), validated key by key.
//!
//! The shipped set is `configs/forceps-default.toml`, compiled into the binary so that it
//! works from any folder; `--track-params FILE` gives another one (every key required,
//! unknown keys refused). Every key is explained in `docs/forceps-track.md`. What stays in
//! the code are definitions, not tunings: OpenCV's rules (disparity ranges in multiples of
//! 16), the pixel grid (1 px bins of positions, 256 grey levels) and numerical tolerances.

use std::path::Path;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use stereo_depth::DepthParams;

use crate::health::HealthParams;
use crate::matcher::StripParams;
use crate::tip::TipParams;

/// Name of the shipped set.
pub const SHIPPED_NAME: &str = "forceps-default";

/// The shipped set's text (`configs/forceps-default.toml`), compiled in.
pub const SHIPPED_TOML: &str = include_str!("../../../configs/forceps-default.toml");

/// What can be wrong with a parameter file; each names the file (or the shipped set), and
/// the key, its value and the rule where one is at fault.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    #[error("{}: cannot read the parameter file: {cause}", path.display())]
    Io {
        path: std::path::PathBuf,
        cause: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Syntax { origin: String, message: String },
    #[error("{origin}: `{key}` = {value} is not allowed: {rule}")]
    Value {
        origin: String,
        key: String,
        value: String,
        rule: String,
    },
}

/// The `[track]` table: the 2D tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackTable {
    /// Width of the downscaled left view the tracker runs on, px (`--track-width` overrides).
    pub width_px: u32,
    /// The tracking image is made narrower than `width_px` when the first box's longer side
    /// would be longer than this there, so that the tracker's cost does not grow with the
    /// box (never so narrow that the box's shorter side falls below 16 px; 0: never).
    pub max_box_px: u32,
    /// CSRT scales its patch (the box padded 3x, tracking-image pixels) down to this side
    /// when it is larger, which bounds its cost (OpenCV's default: 200).
    pub csrt_template_px: f32,
}

/// The `[measure]` table: where the tip is measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasureParams {
    /// The tip window is the tracker's box (moved by the last box-to-tip offset), or the
    /// predicted window, grown by this factor.
    pub growth: f64,
    /// The measurement made in parallel with the tracker (in the predicted window) is kept
    /// when its window's centre is within this share of the tracker window's smaller side.
    pub agree_frac: f64,
    /// When the tip rule found one jaw and the instrument leaves the window through a second
    /// stretch of its border (a jaw opened past it, `TipEstimate::border_runs`), the tip is
    /// measured again in the window grown by this factor about its centre, and that
    /// measurement is kept when it finds two jaws and the end found first lies nearer to one
    /// of their ends than a quarter of the distance between them (1: never).
    pub regrow: f64,
    /// A tip that moves, against both the tracker's motion and its own last motion, by more
    /// than this share of the tracker's box (the square root of its area) is held: the frame
    /// reports the last tip moved with the tracker, marked suspect, and the window does not
    /// follow the jump (0: never held); not when the tracker's own step lies that far from
    /// the tip's last step (the tracker leapt).
    pub max_tip_jump_frac: f64,
    /// ... for at most this many frames in a row; then the measured tip is taken.
    pub hold_max_frames: usize,
    /// On the first frame, a window matched below full resolution whose tip lies farther
    /// than this share of the box's side (the square root of its area) from the box's centre
    /// is measured again at full resolution, and the tip nearer the centre is kept: the user
    /// boxed the tip, and a coarse match can leave a thin, blurred instrument without a
    /// disparity (0: never).
    pub first_frame_full_res_frac: f64,
    /// A box smaller than the instrument: when, on the first frame, the window grown to this
    /// share of the view's shorter side (about its centre) holds more instrument pixels than
    /// `small_box_ratio` times the box's area, the box lies inside the instrument's outline,
    /// and every later tip window is grown to that size too, so that it still holds the tip
    /// as the instrument moves and enough of the instrument to find its end (0: never).
    pub min_window_frac: f64,
    /// ... the ratio of those instrument pixels to the box's area.
    pub small_box_ratio: f64,
}

/// The `[smooth]` table: the `--smooth` filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmoothParams {
    /// Alpha-beta filter gain, `0 < alpha <= 1`; `beta = alpha^2 / (2 - alpha)`.
    pub alpha: f64,
}

/// A complete parameter set (one TOML file like `configs/forceps-default.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackParams {
    /// Short human description of what the set is for.
    #[serde(default)]
    pub description: String,
    pub track: TrackTable,
    pub measure: MeasureParams,
    pub matcher: StripParams,
    pub tip: TipParams,
    pub health: HealthParams,
    pub smooth: SmoothParams,
}

impl Default for TrackParams {
    /// The shipped set.
    fn default() -> Self {
        Self::shipped_ref().clone()
    }
}

impl TrackParams {
    /// The shipped set, parsed and validated.
    pub fn shipped() -> Result<Self, ParamsError> {
        Self::from_toml(
            SHIPPED_TOML,
            &format!("the shipped parameter set '{SHIPPED_NAME}'"),
        )
    }

    /// The shipped set, parsed once. It is compiled in and checked by the unit test
    /// `shipped_set_loads_and_equals_the_old_defaults`, so it cannot fail at run time.
    pub(crate) fn shipped_ref() -> &'static Self {
        static SHIPPED: OnceLock<TrackParams> = OnceLock::new();
        SHIPPED.get_or_init(|| {
            #[allow(clippy::expect_used)]
            Self::shipped().expect("the compiled-in configs/forceps-default.toml is valid")
        })
    }

    /// Read and validate a parameter file.
    pub fn load(path: &Path) -> Result<Self, ParamsError> {
        let text = std::fs::read_to_string(path).map_err(|cause| ParamsError::Io {
            path: path.to_path_buf(),
            cause,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The file given, or the shipped set.
    pub fn load_or_shipped(path: Option<&Path>) -> Result<Self, ParamsError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::shipped(),
        }
    }

    /// Parse TOML text (`origin` names it in errors) and validate it.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ParamsError> {
        let params: TrackParams = toml::from_str(text).map_err(|e| ParamsError::Syntax {
            origin: origin.to_owned(),
            // An unknown key gets the closest key named ("did you mean ...?").
            message: stereo_cli::suggest::with_field_hint(e.to_string().trim_end()),
        })?;
        params.validate_as(origin)?;
        Ok(params)
    }

    /// Check every value against its allowed range.
    pub fn validate(&self) -> Result<(), ParamsError> {
        self.validate_as("parameters")
    }

    fn validate_as(&self, origin: &str) -> Result<(), ParamsError> {
        let check = Check { origin };
        let (t, m, p, h) = (&self.track, &self.measure, &self.tip, &self.health);
        check.int("track.width_px", t.width_px, 16, 100_000)?;
        check.int("track.max_box_px", t.max_box_px, 0, 100_000)?;
        check.real(
            "track.csrt_template_px",
            f64::from(t.csrt_template_px),
            32.0,
            1000.0,
        )?;
        if (1..16).contains(&t.max_box_px) {
            return check.bad(
                "track.max_box_px",
                t.max_box_px.to_string(),
                "0 (never) or at least 16 px: a tracker needs a box of a few cells",
            );
        }
        check.real("measure.growth", m.growth, 1.0, 4.0)?;
        check.share_open("measure.agree_frac", m.agree_frac)?;
        check.real("measure.regrow", m.regrow, 1.0, 4.0)?;
        check.real("measure.max_tip_jump_frac", m.max_tip_jump_frac, 0.0, 10.0)?;
        check.int("measure.hold_max_frames", m.hold_max_frames, 0, 1000)?;
        check.real(
            "measure.first_frame_full_res_frac",
            m.first_frame_full_res_frac,
            0.0,
            10.0,
        )?;
        check.real("measure.min_window_frac", m.min_window_frac, 0.0, 1.0)?;
        check.real("measure.small_box_ratio", m.small_box_ratio, 0.0, 100.0)?;
        self.validate_matcher(&check)?;
        check.int("tip.min_valid_px", p.min_valid_px, 1, 1_000_000)?;
        check.real("tip.min_valid_frac", f64::from(p.min_valid_frac), 0.0, 1.0)?;
        check.positive("tip.hist_bin_px", f64::from(p.hist_bin_px), 16.0)?;
        check.real("tip.min_gap_px", f64::from(p.min_gap_px), 0.0, 1000.0)?;
        check.real("tip.min_chroma_gap", p.min_chroma_gap, 0.0, 255.0)?;
        check.int("tip.min_grey_px", p.min_grey_px, 1, 1_000_000)?;
        check.real("tip.min_grey_frac", p.min_grey_frac, 0.0, 1.0)?;
        check.positive("tip.min_jaw_gap_px", p.min_jaw_gap_px, 1000.0)?;
        if !(0.0..0.5).contains(&p.jaw_gap_trim_frac) {
            return check.bad("tip.jaw_gap_trim_frac", p.jaw_gap_trim_frac, "must lie in 0..0.5");
        }
        check.int("tip.jaw_split_min_px", p.jaw_split_min_px, 1, 1_000_000)?;
        check.int("tip.jaw_min_px", p.jaw_min_px, 1, 1_000_000)?;
        check.real("tip.jaw_min_frac", p.jaw_min_frac, 0.0, 0.5)?;
        check.share_open("tip.tip_quantile", f64::from(p.tip_quantile))?;
        check.int("tip.end_min_px", p.end_min_px, 1, 1_000_000)?;
        check.real("tip.jaw_end_inner_quantile", p.jaw_end_inner_quantile, 0.0, 0.5)?;
        // Three unknowns: fewer points than that cannot fit a plane.
        check.int("tip.plane_min_px", p.plane_min_px, 3, 1_000_000)?;
        check.positive("tip.plane_outlier_px", p.plane_outlier_px, 1000.0)?;
        check.positive("tip.tip_radius_frac", f64::from(p.tip_radius_frac), 2.0)?;
        check.int("tip.tip_radius_min_px", p.tip_radius_min_px, 1, 1_000_000)?;
        check.real(
            "tip.first_frame_parts_radius_frac",
            p.first_frame_parts_radius_frac,
            0.0,
            2.0,
        )?;
        check.real("tip.band_frac", p.band_frac, 0.0, 1.0)?;
        check.int("tip.end_inset_px", p.end_inset_px, 0, 64)?;
        check.real("health.min_appearance_ncc", h.min_appearance_ncc, -1.0, 1.0)?;
        check.int("health.appearance_lost_after", h.appearance_lost_after, 1, 1000)?;
        check.int("health.patch_px", h.patch_px, 4, 256)?;
        check.real("health.jump_px", h.jump_px, 0.0, 10_000.0)?;
        check.real("health.jump_frac", h.jump_frac, 0.0, 100.0)?;
        check.int("health.accept_after", h.accept_after, 1, 1000)?;
        check.real("health.search_factor", h.search_factor, 1.0, 100.0)?;
        check.real(
            "health.search_growth_per_frame",
            h.search_growth_per_frame,
            0.0,
            100.0,
        )?;
        check.real("health.search_max_growth", h.search_max_growth, 1.0, 100.0)?;
        check.real("health.reacquire_min_score", h.reacquire_min_score, -1.0, 1.0)?;
        check.int("health.reacquire_candidates", h.reacquire_candidates, 1, 100)?;
        check.int(
            "health.reacquire_depth_frames",
            h.reacquire_depth_frames,
            0,
            1_000_000,
        )?;
        check.real(
            "health.reacquire_max_turn_deg",
            h.reacquire_max_turn_deg,
            0.0,
            180.0,
        )?;
        check.real(
            "health.reacquire_max_nearer_frac",
            h.reacquire_max_nearer_frac,
            0.0,
            1.0,
        )?;
        check.share_open("smooth.alpha", self.smooth.alpha)?;
        Ok(())
    }

    fn validate_matcher(&self, check: &Check<'_>) -> Result<(), ParamsError> {
        let m = &self.matcher;
        // The preset and its overrides must make a valid depth set (stereo-depth checks it).
        if let Err(e) = DepthParams::preset_with_overrides(&m.preset, &m.overrides) {
            let key = if stereo_depth::params::preset_names().contains(&m.preset.as_str()) {
                "matcher.overrides"
            } else {
                "matcher.preset"
            };
            let value = if key == "matcher.preset" {
                format!("\"{}\"", m.preset)
            } else {
                format!("{:?}", m.overrides)
            };
            return check.bad(key, value, &e.to_string());
        }
        check.share_open("matcher.first_range_frac", m.first_range_frac)?;
        check.real("matcher.range_per_disparity", m.range_per_disparity, 1.0, 10.0)?;
        check.share_open("matcher.regrow_at_frac", m.regrow_at_frac)?;
        check.int("matcher.context_px", m.context_px, 0, 256)?;
        check.int("matcher.max_window_px", m.max_window_px, 0, 100_000)?;
        check.real("matcher.min_window_scale", m.min_window_scale, 0.25, 1.0)?;
        if (1..32).contains(&m.max_window_px) {
            return check.bad(
                "matcher.max_window_px",
                m.max_window_px.to_string(),
                "0 (never downscale) or at least 32 px: a smaller window leaves the matcher too few pixels",
            );
        }
        Ok(())
    }

    /// The depth parameter set of the run: `--params FILE` as given, or the `[matcher]`
    /// table's preset with its overrides.
    pub fn depth_params(&self, path: Option<&Path>) -> Result<DepthParams, crate::TrackError> {
        self.matcher.depth_params(path)
    }
}

/// Range checks that name the origin, the key, the value and the rule.
struct Check<'a> {
    origin: &'a str,
}

impl Check<'_> {
    fn bad(&self, key: &str, value: impl ToString, rule: &str) -> Result<(), ParamsError> {
        Err(ParamsError::Value {
            origin: self.origin.to_owned(),
            key: key.to_owned(),
            value: value.to_string(),
            rule: rule.to_owned(),
        })
    }

    /// A finite number in `lo..=hi`.
    fn real(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<(), ParamsError> {
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            self.bad(key, v, &format!("must lie in {lo}..={hi}"))
        }
    }

    /// A number in `0 < v <= hi`.
    fn positive(&self, key: &str, v: f64, hi: f64) -> Result<(), ParamsError> {
        if v > 0.0 && v <= hi {
            Ok(())
        } else {
            self.bad(key, v, &format!("must be > 0 and at most {hi}"))
        }
    }

    /// A share in `0 < v <= 1`.
    fn share_open(&self, key: &str, v: f64) -> Result<(), ParamsError> {
        if v > 0.0 && v <= 1.0 {
            Ok(())
        } else {
            self.bad(key, v, "must be > 0 and at most 1")
        }
    }

    /// An integer in `lo..=hi`.
    fn int<T: PartialOrd + Copy + ToString>(&self, key: &str, v: T, lo: T, hi: T) -> Result<(), ParamsError> {
        if v >= lo && v <= hi {
            Ok(())
        } else {
            self.bad(
                key,
                v,
                &format!("must lie in {}..={}", lo.to_string(), hi.to_string()),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The values the code held before they moved to `configs/forceps-default.toml`.
    fn old_defaults() -> TrackParams {
        TrackParams {
            description: String::new(),
            track: TrackTable {
                width_px: 600,
                max_box_px: 96,
                csrt_template_px: 200.0,
            },
            measure: MeasureParams {
                growth: 1.25,
                agree_frac: 0.2,
                regrow: 1.5,
                max_tip_jump_frac: 0.15,
                hold_max_frames: 5,
                first_frame_full_res_frac: 0.3,
                min_window_frac: 0.3,
                small_box_ratio: 1.0,
            },
            matcher: StripParams {
                preset: "laparoscope".into(),
                overrides: vec!["post.median_size=0".into()],
                first_range_frac: 0.25,
                range_per_disparity: 1.5,
                regrow_at_frac: 0.8,
                context_px: 8,
                max_window_px: 192,
                min_window_scale: 0.5,
            },
            tip: TipParams {
                min_valid_px: 16,
                min_valid_frac: 0.05,
                hist_bin_px: 0.25,
                min_gap_px: 1.5,
                min_chroma_gap: 25.0,
                min_grey_px: 16,
                min_grey_frac: 0.2,
                min_jaw_gap_px: 2.0,
                jaw_gap_trim_frac: 0.05,
                jaw_split_min_px: 10,
                jaw_min_px: 5,
                jaw_min_frac: 0.1,
                tip_quantile: 0.03,
                end_min_px: 3,
                jaw_end_inner_quantile: 0.1,
                plane_min_px: 30,
                plane_outlier_px: 1.5,
                tip_radius_frac: 0.2,
                tip_radius_min_px: 8,
                first_frame_parts_radius_frac: 0.35,
                band_frac: 0.05,
                end_inset_px: 3,
                depth_on_axis: true,
            },
            health: HealthParams {
                min_appearance_ncc: 0.3,
                appearance_lost_after: 2,
                patch_px: 32,
                jump_px: 4.0,
                jump_frac: 0.25,
                accept_after: 3,
                search_factor: 3.0,
                search_growth_per_frame: 0.5,
                search_max_growth: 2.0,
                reacquire_min_score: 0.5,
                reacquire_candidates: 3,
                reacquire_depth_frames: 20,
                reacquire_by_depth: true,
                reacquire_max_turn_deg: 25.0,
                reacquire_max_nearer_frac: 0.2,
            },
            smooth: SmoothParams { alpha: 0.5 },
        }
    }

    #[test]
    fn shipped_set_loads_and_equals_the_old_defaults() {
        let shipped = TrackParams::shipped().unwrap();
        let mut expected = old_defaults();
        expected.description = shipped.description.clone();
        assert!(!shipped.description.is_empty());
        assert_eq!(shipped, expected);
        // The file in configs/ is the one compiled in.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/forceps-default.toml");
        assert_eq!(TrackParams::load(&path).unwrap(), shipped);
        // The shipped depth set is the laparoscope preset without the median filter.
        let depth = shipped.depth_params(None).unwrap();
        assert_eq!(depth.post.median_size, 0);
        assert_eq!(depth.matcher, DepthParams::preset("laparoscope").unwrap().matcher);
    }

    /// The shipped text with `key = ...` of `[table]` replaced by `key = value`.
    fn with(table: &str, key: &str, value: &str) -> String {
        let mut out = String::new();
        let mut current = String::new();
        let mut replaced = false;
        for line in SHIPPED_TOML.lines() {
            if let Some(t) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                current = t.to_owned();
            }
            if current == table && line.split('=').next().map(str::trim) == Some(key) {
                out.push_str(&format!("{key} = {value}\n"));
                replaced = true;
            } else {
                out.push_str(line);
                out.push('\n');
            }
        }
        assert!(replaced, "no {table}.{key} in the shipped set");
        out
    }

    fn error_of(text: &str) -> String {
        TrackParams::from_toml(text, "my-set.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_value_out_of_range_names_the_file_the_key_the_value_and_the_range() {
        let e = error_of(&with("health", "jump_px", "-1.0"));
        assert_eq!(
            e,
            "my-set.toml: `health.jump_px` = -1 is not allowed: must lie in 0..=10000"
        );
        let e = error_of(&with("tip", "tip_quantile", "0.0"));
        assert!(
            e.contains("`tip.tip_quantile` = 0") && e.contains("must be > 0 and at most 1"),
            "{e}"
        );
        let e = error_of(&with("health", "min_appearance_ncc", "1.5"));
        assert!(
            e.contains("`health.min_appearance_ncc` = 1.5") && e.contains("-1..=1"),
            "{e}"
        );
        let e = error_of(&with("tip", "plane_min_px", "2"));
        assert!(e.contains("`tip.plane_min_px` = 2") && e.contains("3..="), "{e}");
        let e = error_of(&with("smooth", "alpha", "nan"));
        assert!(e.contains("`smooth.alpha` = NaN"), "{e}");
        let e = error_of(&with("matcher", "preset", "\"lapa\""));
        assert!(
            e.contains("`matcher.preset` = \"lapa\"") && e.contains("laparoscope"),
            "{e}"
        );
        let e = error_of(&with("matcher", "overrides", "[\"post.median_size=4\"]"));
        assert!(
            e.contains("`matcher.overrides`") && e.contains("median_size"),
            "{e}"
        );
    }

    #[test]
    fn an_unknown_or_missing_key_or_a_wrong_type_is_named() {
        let unknown = SHIPPED_TOML.replace("jump_frac = 0.25", "jump_frac = 0.25\njumpp_px = 3.0");
        let e = error_of(&unknown);
        assert!(
            e.starts_with("my-set.toml: ") && e.contains("unknown field `jumpp_px`"),
            "{e}"
        );
        let missing = with("health", "accept_after", "3").replace("accept_after = 3\n", "");
        let e = error_of(&missing);
        assert!(e.contains("missing field `accept_after`"), "{e}");
        let e = error_of(&with("track", "width_px", "\"wide\""));
        assert!(e.contains("width_px") || e.contains("wide"), "{e}");
        let e = TrackParams::load(Path::new("no-such-dir/set.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("no-such-dir/set.toml: cannot read"), "{e}");
    }
}
