//! Tracking health: is this frame's box still on the instrument?
//!
//! A frame is judged from three signals:
//! - the tracker's own flag (`update` returned false) → **lost**;
//! - the appearance: normalised cross-correlation between the box's patch and the patch of
//!   the last good frame (both resized to [`HealthParams::patch_px`] square, grey) below
//!   [`HealthParams::min_appearance_ncc`] → **suspect** on the first such frame (a single
//!   odd frame is common: jaws snapping, a specular flash), **lost** when
//!   [`HealthParams::appearance_lost_after`] such frames come in a row;
//! - a disparity jump: the tip disparity differs from the last accepted one by more than
//!   `max(jump_px, jump_frac * last)` → **suspect** (box kept, the jump is reported but
//!   not used as the new reference); after [`HealthParams::accept_after`] suspect frames in
//!   a row the new level is accepted (the tip really moved that fast).
//!
//! A lost frame triggers a re-acquisition: the last good patch is searched (template
//! matching, normalised correlation) in a window [`HealthParams::search_factor`] times the
//! box around the last good position (see [`HealthParams::search_factor_after`] for how it
//! grows while the loss lasts). The best [`HealthParams::reacquire_candidates`] matches
//! above [`HealthParams::reacquire_min_score`] are tried, best first: the tip is measured in
//! each, and the first whose tip disparity is within the jump bound of the last good frame's
//! (while the loss is at most [`HealthParams::reacquire_depth_frames`] frames old; a
//! candidate without a disparity is not refused) restarts the tracker there and the frame
//! is **reacquired**; otherwise it stays **lost** (no box, no depth) and the search is
//! repeated on the next frame. The depth check is what tells the lost instrument from a
//! second one that crossed in front of it, or from anything else that looks like the
//! template at another depth.

use serde::{Deserialize, Serialize};

/// Per-frame status written to the CSV.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// First frame: the box the user gave.
    Init,
    Tracked,
    /// Tracked, but the tip disparity jumped (see the module docs).
    Suspect,
    /// The tracker lost the instrument and the search did not find it.
    Lost,
    /// Lost, then found again by the search around the last position.
    Reacquired,
}

impl Status {
    pub fn as_str(&self) -> &'static str {
        match self {
            Status::Init => "init",
            Status::Tracked => "tracked",
            Status::Suspect => "suspect",
            Status::Lost => "lost",
            Status::Reacquired => "reacquired",
        }
    }

    /// The box is on the instrument (everything but lost).
    pub fn has_box(&self) -> bool {
        !matches!(self, Status::Lost)
    }
}

/// Thresholds of the health rules: the `[health]` table of the parameter set (documented key
/// by key in `docs/forceps-track.md`; ranges checked by
/// [`crate::params::TrackParams::validate`]). `Default` is the shipped set
/// (`configs/forceps-default.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HealthParams {
    /// Patch correlation with the last good patch below this: suspect (-1..1).
    pub min_appearance_ncc: f64,
    /// This many low-correlation frames in a row: lost.
    pub appearance_lost_after: usize,
    /// Side of the square grey patches compared, px (tracking image).
    pub patch_px: i32,
    /// A tip disparity jump above `max(jump_px, jump_frac * last)` is suspect, px.
    pub jump_px: f64,
    /// See `jump_px` (share of the last accepted disparity).
    pub jump_frac: f64,
    /// A jump that lasts this many frames is accepted as the new level.
    pub accept_after: usize,
    /// The re-acquisition window is this many times the last good box.
    pub search_factor: f64,
    /// The window's factor grows by this share of `search_factor` for each further lost frame...
    pub search_growth_per_frame: f64,
    /// ...up to this multiple of `search_factor`.
    pub search_max_growth: f64,
    /// Normalised template score (-1..1) at which the tracker is restarted.
    pub reacquire_min_score: f64,
    /// The best this many matches of the search (each a template's size from the others)
    /// are candidates, tried best first.
    pub reacquire_candidates: usize,
    /// While the loss has lasted at most this many frames, a candidate whose tip disparity
    /// differs from the last good frame's by more than `max(jump_px, jump_frac * last)` is
    /// refused: another instrument, or tissue, at another depth (0: never refused).
    pub reacquire_depth_frames: usize,
    /// When no template candidate is taken, also look for the instrument by its depth: the
    /// tip of the search window's pixels within the jump bound of the last good disparity,
    /// taken when it keeps that disparity, its shaft axis turned by at most
    /// `reacquire_max_turn_deg` from the last good frame's, and nothing nearer fills more
    /// than `reacquire_max_nearer_frac` of its window.
    pub reacquire_by_depth: bool,
    /// See `reacquire_by_depth`, degrees (0..=180).
    pub reacquire_max_turn_deg: f64,
    /// A candidate found by depth is refused when more than this share of its window's
    /// valid pixels are nearer than its tip ([`crate::tip::TipEstimate::nearer_share`]):
    /// something in front may hide the instrument's end, and the end found would be the
    /// edge of what hides it.
    pub reacquire_max_nearer_frac: f64,
}

impl Default for HealthParams {
    /// The shipped set's `[health]` table.
    fn default() -> Self {
        crate::params::TrackParams::shipped_ref().health
    }
}

impl HealthParams {
    /// The largest change from the disparity `r` that is not a jump:
    /// `max(jump_px, jump_frac * r)`.
    pub fn jump_bound(&self, r: f64) -> f64 {
        self.jump_px.max(self.jump_frac * r)
    }

    /// Whether a re-acquisition candidate with tip disparity `d` fits the last good frame's
    /// `last` on the `lost_run`-th lost frame in a row (see
    /// [`HealthParams::reacquire_depth_frames`]).
    pub fn reacquire_depth_fits(&self, last: Option<f64>, d: Option<f64>, lost_run: usize) -> bool {
        match (last, d) {
            (Some(r), Some(d)) if lost_run <= self.reacquire_depth_frames => {
                (d - r).abs() <= self.jump_bound(r)
            }
            _ => true,
        }
    }

    /// Whether a re-acquisition by depth whose shaft axis is `axis` keeps the last good
    /// frame's axis `last` (unit vectors pointing towards the tip) within
    /// [`HealthParams::reacquire_max_turn_deg`]; never without both axes.
    pub fn axis_fits(&self, last: Option<(f64, f64)>, axis: Option<(f64, f64)>) -> bool {
        match (last, axis) {
            (Some(a), Some(b)) => a.0 * b.0 + a.1 * b.1 >= self.reacquire_max_turn_deg.to_radians().cos(),
            _ => false,
        }
    }

    /// The search window's factor on the `lost_run`-th lost frame in a row (1, 2, ...):
    /// `search_factor * min(1 + search_growth_per_frame * (lost_run - 1), search_max_growth)`.
    pub fn search_factor_after(&self, lost_run: usize) -> f64 {
        let grown = 1.0 + self.search_growth_per_frame * lost_run.saturating_sub(1) as f64;
        self.search_factor * grown.min(self.search_max_growth)
    }
}

/// What the tracker and the box's content say about one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub tracker_ok: bool,
    /// Correlation with the last good patch (`None`: not computable, e.g. box at the border).
    pub appearance_ncc: Option<f64>,
    /// Tip disparity (`None`: no valid disparity in the box).
    pub disparity_px: Option<f64>,
}

/// The verdict before re-acquisition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Good,
    Suspect,
    Lost,
}

/// Keeps the reference disparity and the count of suspect frames.
#[derive(Debug, Clone, Default)]
pub struct HealthMonitor {
    pub params: HealthParams,
    reference_px: Option<f64>,
    suspect_run: usize,
    appearance_run: usize,
}

impl HealthMonitor {
    pub fn new(params: HealthParams) -> Self {
        Self {
            params,
            reference_px: None,
            suspect_run: 0,
            appearance_run: 0,
        }
    }

    /// Judge one frame and update the reference.
    pub fn judge(&mut self, obs: &Observation) -> Verdict {
        let p = &self.params;
        if !obs.tracker_ok {
            self.suspect_run = 0;
            self.appearance_run = 0;
            return Verdict::Lost;
        }
        if obs.appearance_ncc.is_some_and(|c| c < p.min_appearance_ncc) {
            self.appearance_run += 1;
            return if self.appearance_run >= p.appearance_lost_after {
                Verdict::Lost
            } else {
                Verdict::Suspect
            };
        }
        self.appearance_run = 0;
        let Some(d) = obs.disparity_px else {
            return Verdict::Good;
        };
        match self.reference_px {
            Some(r) if (d - r).abs() > p.jump_bound(r) => {
                self.suspect_run += 1;
                if self.suspect_run >= p.accept_after {
                    self.reference_px = Some(d);
                    self.suspect_run = 0;
                    Verdict::Good
                } else {
                    Verdict::Suspect
                }
            }
            _ => {
                self.reference_px = Some(d);
                self.suspect_run = 0;
                Verdict::Good
            }
        }
    }

    /// Forget the reference (after a loss the tip may be anywhere in depth).
    pub fn reset(&mut self) {
        self.reference_px = None;
        self.suspect_run = 0;
        self.appearance_run = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(ok: bool, ncc: f64, d: f64) -> Observation {
        Observation {
            tracker_ok: ok,
            appearance_ncc: Some(ncc),
            disparity_px: Some(d),
        }
    }

    #[test]
    fn tracker_flag_or_appearance_change_means_lost() {
        let mut h = HealthMonitor::new(HealthParams::default());
        assert_eq!(h.judge(&obs(true, 0.9, 30.0)), Verdict::Good);
        assert_eq!(h.judge(&obs(false, 0.9, 30.0)), Verdict::Lost);
        // One odd frame is suspect, two in a row are a loss.
        assert_eq!(h.judge(&obs(true, 0.1, 30.0)), Verdict::Suspect);
        assert_eq!(h.judge(&obs(true, 0.8, 30.5)), Verdict::Good);
        assert_eq!(h.judge(&obs(true, 0.1, 30.0)), Verdict::Suspect);
        assert_eq!(h.judge(&obs(true, 0.15, 30.0)), Verdict::Lost);
    }

    #[test]
    fn disparity_jump_is_suspect_until_it_persists() {
        let mut h = HealthMonitor::new(HealthParams::default());
        for d in [30.0, 30.4, 30.9, 31.2] {
            assert_eq!(h.judge(&obs(true, 0.9, d)), Verdict::Good, "smooth motion at {d}");
        }
        // A single wild value (the box slid onto tissue at 18 px) is suspect...
        assert_eq!(h.judge(&obs(true, 0.9, 18.0)), Verdict::Suspect);
        // ...and does not become the reference: the next normal value is good.
        assert_eq!(h.judge(&obs(true, 0.9, 31.5)), Verdict::Good);
        // A lasting change is accepted after `accept_after` frames.
        assert_eq!(h.judge(&obs(true, 0.9, 45.0)), Verdict::Suspect);
        assert_eq!(h.judge(&obs(true, 0.9, 45.2)), Verdict::Suspect);
        assert_eq!(h.judge(&obs(true, 0.9, 45.1)), Verdict::Good);
        assert_eq!(h.judge(&obs(true, 0.9, 45.3)), Verdict::Good);
    }

    #[test]
    fn search_window_grows_while_the_loss_lasts_up_to_its_bound() {
        let p = HealthParams {
            search_factor: 3.0,
            search_growth_per_frame: 0.5,
            search_max_growth: 2.0,
            ..HealthParams::default()
        };
        let factors: Vec<f64> = (1..=5).map(|n| p.search_factor_after(n)).collect();
        assert_eq!(factors, vec![3.0, 4.5, 6.0, 6.0, 6.0]);
    }

    #[test]
    fn reacquisition_refuses_another_depth_while_the_loss_is_recent() {
        let p = HealthParams {
            jump_px: 4.0,
            jump_frac: 0.25,
            reacquire_depth_frames: 20,
            ..HealthParams::default()
        };
        // Last good at 70 px: the bound is 17.5 px.
        assert!(p.reacquire_depth_fits(Some(70.0), Some(80.0), 1));
        assert!(
            !p.reacquire_depth_fits(Some(70.0), Some(97.0), 1),
            "a crossing instrument"
        );
        assert!(
            !p.reacquire_depth_fits(Some(70.0), Some(50.0), 20),
            "the tissue behind"
        );
        // A longer loss, no reference or no measured tip: not refused.
        assert!(p.reacquire_depth_fits(Some(70.0), Some(97.0), 21));
        assert!(p.reacquire_depth_fits(None, Some(97.0), 1));
        assert!(p.reacquire_depth_fits(Some(70.0), None, 1));
        // Small disparities: at least jump_px.
        assert!(p.reacquire_depth_fits(Some(8.0), Some(11.5), 1));
        let off = HealthParams {
            reacquire_depth_frames: 0,
            ..p
        };
        assert!(
            off.reacquire_depth_fits(Some(70.0), Some(97.0), 1),
            "0: never refused"
        );
    }

    #[test]
    fn missing_disparity_does_not_mark_loss() {
        let mut h = HealthMonitor::new(HealthParams::default());
        let o = Observation {
            tracker_ok: true,
            appearance_ncc: None,
            disparity_px: None,
        };
        assert_eq!(h.judge(&o), Verdict::Good);
    }

    #[test]
    fn a_depth_candidate_must_keep_the_shaft_direction() {
        let p = HealthParams::default();
        assert_eq!(p.reacquire_max_turn_deg, 25.0);
        let at = |deg: f64| Some((deg.to_radians().cos(), deg.to_radians().sin()));
        assert!(p.axis_fits(at(40.0), at(40.0)));
        assert!(p.axis_fits(at(40.0), at(64.0)), "24 degrees");
        assert!(!p.axis_fits(at(40.0), at(66.0)), "26 degrees");
        assert!(!p.axis_fits(at(40.0), at(220.0)), "the other way");
        // Without both axes nothing says it is the same shaft.
        assert!(!p.axis_fits(None, at(40.0)));
        assert!(!p.axis_fits(at(40.0), None));
    }
}
