//! One frame of the run, in four stages: **track** (the tracker, with the tip measured in
//! the predicted window at the same time), **measure** (the tip in the tracker's window),
//! **judge** (health verdict, re-acquisition after a loss) and **report** (the tip as the
//! user placed it, the box, smoothing and depth: the CSV row). Every number of the rules is
//! a key of the parameter set ([`crate::params`]).

use std::borrow::Cow;
use std::time::Instant;

use camera_model::ImageSize;
use nalgebra::Point3;
use opencv::core::Mat;
use opencv::prelude::*;

use crate::depth::{DepthModel, Rectifier};
use crate::error::{cv, TrackError};
use crate::geometry::{BoxPx, ScaleMap};
use crate::health::{HealthMonitor, Observation, Status, Verdict};
use crate::hold::{held_tip, LastTips};
use crate::matcher::StripMatcher;
use crate::measure::{measure_window, window_agrees, Measured, Measurement};
use crate::output::{Row, Summary, Timing};
use crate::settings::Settings;
use crate::smooth::AlphaBeta;
use crate::source::StereoFrame;
use crate::tip::ExpectedPlane;
use crate::tracker::{
    appearance_ncc, appearance_patch, downscale, search_around, to_grey, Tracker2d, TrackerKind,
};

/// The state carried from frame to frame.
pub(crate) struct Session<'a> {
    pub(crate) s: &'a Settings,
    pub(crate) view: ImageSize,
    pub(crate) map: ScaleMap,
    pub(crate) rectifier: Rectifier,
    pub(crate) depth: DepthModel,
    pub(crate) matcher: StripMatcher,
    pub(crate) tracker: Option<Tracker2d>,
    pub(crate) health: HealthMonitor,
    pub(crate) smoother: Option<AlphaBeta>,
    /// Grey patch (tracking scale) of the last good box, for the search.
    pub(crate) template: Option<Mat>,
    /// Square patch (`health.patch_px`) of the last good box, for the appearance check.
    pub(crate) reference_patch: Option<Mat>,
    pub(crate) last_good_small: Option<BoxPx>,
    pub(crate) lost_run: usize,
    /// The user's point (the centre of `--bbox`) from the centre of the box the tracker
    /// started on, in shares of its width and height: (0, 0) unless `--bbox` reached past the
    /// view's edge and was cut to it.
    pub(crate) point_rel: (f64, f64),
    /// Frame-0 offset from the rule's tip to the user's box centre, (along, across) the shaft.
    pub(crate) tip_offset: (f64, f64),
    /// Last offset from the tracker's box centre to the reported tip, px.
    pub(crate) box_offset: (f64, f64),
    /// The last two reported tips (newest first), view pixels; cleared by a loss.
    pub(crate) recent_tips: [Option<(f64, f64)>; 2],
    /// The tracker's box centre (full resolution) and the raw tip disparity of the last
    /// reported frame; cleared by a loss.
    pub(crate) last_point: Option<(f64, f64)>,
    pub(crate) last_disparity: Option<f64>,
    /// The tip disparity of the last good (init, tracked or reacquired) measured frame; kept
    /// through a loss, for the re-acquisition's depth check.
    pub(crate) last_good_disparity: Option<f64>,
    /// The shaft axis (unit, towards the tip) of that frame's measurement.
    last_good_axis: Option<(f64, f64)>,
    /// The last reported tip's [`TipEstimate::half_width_px`], for a held tip.
    last_half_width_px: Option<f64>,
    /// Frames in a row whose tip was held (`measure.max_tip_jump_frac`), and all of them.
    pub(crate) held_run: usize,
    pub(crate) held: usize,
    /// The last measured affine disparity fit, in view pixels (around the rule's tip there),
    /// and that tip; cleared by a loss.
    pub(crate) last_plane: Option<ExpectedPlane>,
    /// Size of the last tracker box at full resolution, px.
    pub(crate) last_box_size: Option<(f64, f64)>,
    /// Frames whose tip came from the measurement made in parallel with the tracker.
    pub(crate) parallel_hits: usize,
    /// Frames whose tip came from a grown window (`measure.regrow`).
    pub(crate) regrown: usize,
    /// Re-acquisition candidates refused for their depth (`health.reacquire_depth_frames`).
    pub(crate) refused: usize,
    /// Re-acquisitions by depth (`health.reacquire_by_depth`), and its candidates refused.
    depth_found: usize,
    depth_refused: usize,
    /// Measurements matched below the set's resolution (`matcher.max_window_px`), and the
    /// lowest resolution used (share of the set's).
    pub(crate) coarse: usize,
    pub(crate) lowest_scale: f64,
    /// The first frame's tip came from a full-resolution match (`measure.first_frame_full_res_frac`).
    first_frame_full_res: bool,
    /// The user's box lies inside the instrument's outline (`measure.min_window_frac`).
    small_box: bool,
    pub(crate) timing: Timing,
}

/// One frame's images: the (rectified) left view, its downscaled copy the tracker sees, and
/// that copy in grey.
struct Views<'f> {
    left: Cow<'f, Mat>,
    small: Mat,
    grey: Mat,
}

/// What the tracker gives: its own success flag and its box (tracking-image pixels).
#[derive(Debug, Clone, Copy)]
struct Tracked {
    ok: bool,
    box_small: Option<BoxPx>,
}

/// The tip measured in the predicted window while the tracker ran, with that window (`None`
/// without a prediction). Its error is kept: it matters only when the tracker's box is used.
type Predicted = Result<Option<(Measurement, BoxPx)>, TrackError>;

/// The tip measured in the tracker's window, or, when that one jumped, `None` and the tip
/// held instead ([`crate::hold`]; view pixels).
type MeasuredOrHeld = (Option<Measured>, Option<(f64, f64)>);

impl Tracked {
    /// The tracker's box when the tracker says it is on the instrument.
    fn good_box(&self) -> Option<BoxPx> {
        self.box_small.filter(|_| self.ok)
    }
}

/// The verdict on a frame: its status, the box kept (tracking-image pixels) and the tip
/// measured in it (view pixels), or the tip held where the tracker moved the last one (the
/// measured one jumped, `measure.max_tip_jump_frac`).
struct Judged {
    status: Status,
    box_small: Option<BoxPx>,
    measured: Option<Measured>,
    held: Option<(f64, f64)>,
}

/// The tip to report: the point as the user placed it `(u, v)` (view pixels) and the
/// disparity measured at the rule's point, px.
struct Reported {
    u: f64,
    v: f64,
    disparity_px: f64,
    confidence: f64,
    half_width_px: Option<f64>,
}

fn ms_since(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl<'a> Session<'a> {
    /// The state before the first frame: the view's size, the tracking-image scale, the
    /// rectification and depth model of the run, and the time spent decoding frame 0, ms.
    pub(crate) fn new(
        s: &'a Settings,
        view: ImageSize,
        map: ScaleMap,
        rectifier: Rectifier,
        depth: DepthModel,
        decode0_ms: f64,
    ) -> Result<Self, TrackError> {
        let p = &s.params;
        Ok(Self {
            s,
            view,
            map,
            rectifier,
            matcher: StripMatcher::with_rule(&s.matcher, &p.matcher)?,
            depth,
            tracker: None,
            health: HealthMonitor::new(p.health),
            smoother: s.smooth.then(|| AlphaBeta::new(p.smooth.alpha)),
            template: None,
            reference_patch: None,
            last_good_small: None,
            lost_run: 0,
            point_rel: (0.0, 0.0),
            tip_offset: (0.0, 0.0),
            box_offset: (0.0, 0.0),
            recent_tips: [None, None],
            last_point: None,
            last_disparity: None,
            last_good_disparity: None,
            last_good_axis: None,
            last_half_width_px: None,
            held_run: 0,
            held: 0,
            last_plane: None,
            last_box_size: None,
            parallel_hits: 0,
            regrown: 0,
            refused: 0,
            depth_found: 0,
            depth_refused: 0,
            coarse: 0,
            lowest_scale: 1.0,
            first_frame_full_res: false,
            small_box: false,
            timing: Timing {
                decode: decode0_ms,
                ..Timing::default()
            },
        })
    }

    /// The smoothing filter's gains, for the CSV header and the summary.
    pub(crate) fn smoothing_gains(&self) -> String {
        AlphaBeta::new(self.s.params.smooth.alpha).describe()
    }

    /// Process one frame into a row (everything but `time_s`); also returns the frame's
    /// (rectified) left view, so that the annotated video does not remap it again.
    pub(crate) fn step<'f>(
        &mut self,
        f: &'f StereoFrame,
        initial: BoxPx,
    ) -> Result<(Row, Cow<'f, Mat>), TrackError> {
        let views = self.views(f)?;
        let (tracked, predicted) = self.track(f, &views, initial)?;
        let t = Instant::now();
        let appearance_ncc = self.appearance(&views.grey, tracked.good_box())?;
        self.timing.tip_and_health += ms_since(t);
        let (measured, held) = self.measure_tracked(f, &views, tracked, predicted)?;
        let mut judged = self.judge(f, &views, tracked, appearance_ncc, measured)?;
        if matches!(judged.status, Status::Tracked | Status::Suspect) && held.is_some() {
            judged.status = Status::Suspect;
            judged.held = held;
            self.held += 1;
        }
        let t = Instant::now();
        self.remember_good(&views.grey, &judged)?;
        let row = self.report(f.index, initial, judged);
        self.timing.tip_and_health += ms_since(t);
        Ok((row, views.left))
    }

    /// The (rectified) left view and its downscaled grey copy for the tracker.
    fn views<'f>(&mut self, f: &'f StereoFrame) -> Result<Views<'f>, TrackError> {
        let t = Instant::now();
        let left = self.rectifier.left(&f.left)?;
        let small = cv(downscale(&left, self.map.small), || {
            format!("frame {}: downscaling for the tracker", f.index)
        })?;
        let grey = to_grey(&small)?;
        self.timing.rectify_and_resize += ms_since(t);
        Ok(Views { left, small, grey })
    }

    /// Track: start the tracker on the user's box (frame 0) or follow the box, and at the
    /// same time, on a second thread, measure the tip where it is expected from the last two
    /// frames (the two take about the same time).
    fn track(
        &mut self,
        f: &StereoFrame,
        views: &Views<'_>,
        initial: BoxPx,
    ) -> Result<(Tracked, Predicted), TrackError> {
        if f.index == 0 {
            self.matcher.widen_for_first_frame(self.view.width)?;
        }
        let predicted = self.predicted_window();
        let expected = self.expected_plane();
        let (matcher, rectifier, view, tip) =
            (&mut self.matcher, &self.rectifier, self.view, &self.s.params.tip);
        let (tracker, map) = (&mut self.tracker, self.map);
        let kind = (self.s.tracker, self.s.params.track.csrt_template_px);
        let (left, right): (&Mat, &Mat) = (&views.left, &f.right);
        let start = (f.index == 0).then(|| map.to_small(initial));
        let (tracked, track_ms, pre) = std::thread::scope(|sc| {
            let handle = predicted.map(|w| {
                sc.spawn(move || {
                    measure_window(matcher, rectifier, view, tip, (left, right), w, (false, expected))
                })
            });
            let t = Instant::now();
            let tracked = follow(tracker, kind, &views.small, start);
            let track_ms = ms_since(t);
            let pre = handle.map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(TrackError::frame(
                        f.index,
                        "the disparity thread stopped unexpectedly",
                    ))
                })
            });
            (tracked, track_ms, pre)
        });
        let tracked = tracked?;
        self.timing.track += track_ms;
        let predicted = pre.transpose().map(|m| m.and_then(|m| predicted.map(|w| (m, w))));
        Ok((tracked, predicted))
    }

    /// Correlation of the tracker's box with the last good patch (`None` without a box, a
    /// reference, or when the box leaves the image).
    fn appearance(&self, grey: &Mat, good_box: Option<BoxPx>) -> Result<Option<f64>, TrackError> {
        let side = self.s.params.health.patch_px;
        let patch = match good_box {
            Some(b) => appearance_patch(grey, b, side)?,
            None => None,
        };
        Ok(match (&patch, &self.reference_patch) {
            (Some(a), Some(b)) => Some(appearance_ncc(a, b)?),
            _ => None,
        })
    }

    /// Measure: the tip in the tracker's window. The measurement made in parallel is kept
    /// when its window agrees with the tracker's; else the strip is matched again in the
    /// tracker's window. The search range then follows the tip's disparity. A tip that
    /// jumped is not kept: the last tip moved with the tracker comes back instead.
    fn measure_tracked(
        &mut self,
        f: &StereoFrame,
        views: &Views<'_>,
        tracked: Tracked,
        predicted: Predicted,
    ) -> Result<MeasuredOrHeld, TrackError> {
        let Some(b) = tracked.good_box() else {
            return Ok((None, None));
        };
        let small_first = match f.index {
            0 => self.check_small_box(f, views, self.map.to_full(b), self.measure_box(b))?,
            _ => None,
        };
        let window = self.measure_box(b);
        let agree_frac = self.s.params.measure.agree_frac;
        let reuse = match predicted? {
            Some((m, w)) if window_agrees(&w, &window, agree_frac) => Some(m),
            _ => None,
        };
        let measured = match (small_first, reuse) {
            (Some(m), _) => m,
            (None, Some(m)) => {
                self.parallel_hits += 1;
                self.account(m)
            }
            (None, None) => self.measure(&views.left, &f.right, window, f.index == 0, true)?,
        };
        let measured = match measured {
            Some(m) if f.index == 0 => Some(self.first_frame_at_full_resolution(f, views, b, window, m)?),
            m => m,
        };
        // One jaw seen and the instrument leaving the window a second time: the other jaw may
        // lie past the window, so measure in a larger one and keep it when it sees two jaws
        // of which the first is one.
        let regrow = self.s.params.measure.regrow;
        let measured = match measured {
            Some((est, u, v)) if f.index > 0 && regrow > 1.0 && !est.two_jaws() && est.border_runs >= 2 => {
                let again = self.measure(&views.left, &f.right, window.grown(regrow), false, true)?;
                // The jaw end seen first must be one of the two: the end found alone lies
                // nearer to one of them than a quarter of the distance between them (not
                // another instrument, or tissue, taken for a second jaw).
                let holds_first = |m: &Measured| {
                    m.0.jaw_ends.is_some_and(|[a, b]| {
                        let d = |p: (f64, f64)| (p.0 - u).hypot(p.1 - v);
                        d(a).min(d(b)) <= 0.25 * (a.0 - b.0).hypot(a.1 - b.1)
                    })
                };
                match again {
                    Some(m) if holds_first(&m) => {
                        self.regrown += 1;
                        Some(m)
                    }
                    _ => measured,
                }
            }
            m => m,
        };
        if let Some(held) = measured
            .as_ref()
            .and_then(|m| self.held_tip(self.map.to_full(b), m))
        {
            return Ok((None, Some(held)));
        }
        if let Some((est, _, _)) = &measured {
            self.matcher.fit_to(f64::from(est.disparity_px), f.index == 0)?;
        }
        Ok((measured, None))
    }

    /// The first frame's tip `m`, or, when its window was matched below full resolution and
    /// `m` lies farther than `measure.first_frame_full_res_frac` of the box's side from the
    /// box's centre (the tip the user boxed), the tip measured again at full resolution if
    /// that one lies nearer. The frame-0 offset carries a first frame's miss into every
    /// frame; a coarse match can leave thin, blurred blades almost without a disparity.
    fn first_frame_at_full_resolution(
        &mut self,
        f: &StereoFrame,
        views: &Views<'_>,
        tracker_small: BoxPx,
        window: BoxPx,
        m: Measured,
    ) -> Result<Measured, TrackError> {
        let frac = self.s.params.measure.first_frame_full_res_frac;
        let user = self.map.to_full(tracker_small);
        let (u0, v0) = user.centre_uv();
        let off = |m: &Measured| (m.1 - u0).hypot(m.2 - v0);
        let matched_coarse = self.matcher.window_level(window.w, window.h) < 1.0;
        if frac <= 0.0 || !matched_coarse || off(&m) <= frac * (user.w * user.h).sqrt() {
            return Ok(m);
        }
        self.matcher.set_full_resolution(true);
        let again = self.measure(&views.left, &f.right, window, true, true);
        self.matcher.set_full_resolution(false);
        Ok(match again? {
            Some(a) if off(&a) < off(&m) => {
                self.first_frame_full_res = true;
                a
            }
            _ => m,
        })
    }

    /// The tip to hold instead of the measured one `m` when `m` jumped
    /// ([`crate::hold::held_tip`]; `tracker`: the tracker's box at full resolution), for at
    /// most `measure.hold_max_frames` frames in a row.
    fn held_tip(&mut self, tracker: BoxPx, m: &Measured) -> Option<(f64, f64)> {
        let p = &self.s.params.measure;
        let last = match (self.recent_tips[0], self.last_point) {
            (Some(last), Some(point)) => LastTips {
                last,
                before: self.recent_tips[1],
                point,
            },
            _ => {
                self.held_run = 0;
                return None;
            }
        };
        let side = (tracker.w * tracker.h).sqrt();
        let held = held_tip(
            &last,
            tracker.centre_uv(),
            side,
            self.placed(m),
            p.max_tip_jump_frac,
        )
        .filter(|_| self.held_run < p.hold_max_frames);
        self.held_run = if held.is_some() { self.held_run + 1 } else { 0 };
        held
    }

    /// Judge: the health verdict from the tracker's flag, the appearance and the tip
    /// disparity; after a loss, the search for the instrument around its last good place.
    fn judge(
        &mut self,
        f: &StereoFrame,
        views: &Views<'_>,
        tracked: Tracked,
        appearance_ncc: Option<f64>,
        measured: Option<Measured>,
    ) -> Result<Judged, TrackError> {
        let t = Instant::now();
        let obs = Observation {
            tracker_ok: tracked.ok,
            appearance_ncc,
            disparity_px: measured.map(|m| f64::from(m.0.disparity_px)),
        };
        let status = match self.health.judge(&obs) {
            Verdict::Good if f.index == 0 => Status::Init,
            Verdict::Good => Status::Tracked,
            Verdict::Suspect => Status::Suspect,
            Verdict::Lost => Status::Lost,
        };
        let judged = if status == Status::Lost {
            self.tracker = None;
            self.lost_run += 1;
            let candidates = self.reacquire_candidates(&views.grey)?;
            self.timing.tip_and_health += ms_since(t);
            match self.reacquire(f, views, candidates)? {
                Some((b, measured)) => Judged {
                    status: Status::Reacquired,
                    box_small: Some(b),
                    measured,
                    held: None,
                },
                None => Judged {
                    status: Status::Lost,
                    box_small: None,
                    measured: None,
                    held: None,
                },
            }
        } else {
            self.timing.tip_and_health += ms_since(t);
            Judged {
                status,
                box_small: tracked.box_small,
                measured,
                held: None,
            }
        };
        Ok(judged)
    }

    /// Search the last good patch around the last good box (the window grows while the loss
    /// lasts): the best `health.reacquire_candidates` matches scoring at least
    /// `health.reacquire_min_score`, best first.
    fn reacquire_candidates(&self, grey: &Mat) -> Result<Vec<BoxPx>, TrackError> {
        let (Some(tpl), Some(last)) = (&self.template, self.last_good_small) else {
            return Ok(Vec::new());
        };
        let h = &self.s.params.health;
        let factor = h.search_factor_after(self.lost_run);
        let found = search_around(grey, tpl, last, factor, h.reacquire_candidates)?;
        Ok(found
            .into_iter()
            .filter(|&(_, score)| score >= h.reacquire_min_score)
            .map(|(b, _)| b)
            .collect())
    }

    /// The first of the `candidates` whose tip, measured there, keeps the last good frame's
    /// depth ([`crate::health::HealthParams::reacquire_depth_fits`]), with that measurement;
    /// the tracker is restarted on it.
    fn reacquire(
        &mut self,
        f: &StereoFrame,
        views: &Views<'_>,
        candidates: Vec<BoxPx>,
    ) -> Result<Option<(BoxPx, Option<Measured>)>, TrackError> {
        let h = self.s.params.health;
        for b in candidates {
            let m = self.measure(&views.left, &f.right, self.measure_box(b), false, false)?;
            let d = m.as_ref().map(|m| f64::from(m.0.disparity_px));
            if h.reacquire_depth_fits(self.last_good_disparity, d, self.lost_run) {
                if self.restart(&views.small, b) {
                    return Ok(Some((b, m)));
                }
                continue;
            }
            self.refused += 1;
        }
        if h.reacquire_by_depth {
            if let Some(b) = self.depth_candidate(f, views)? {
                let m = self.measure(&views.left, &f.right, self.measure_box(b), false, false)?;
                // Nothing but the depth, the shaft's direction and an end that nothing nearer
                // hides says this is the instrument: all three are checked, however long the
                // loss has lasted.
                let taken = m.as_ref().is_some_and(|(e, _, _)| {
                    e.nearer_share <= h.reacquire_max_nearer_frac
                        && h.axis_fits(self.last_good_axis, Some(e.axis))
                        && h.reacquire_depth_fits(
                            self.last_good_disparity,
                            Some(f64::from(e.disparity_px)),
                            0,
                        )
                });
                if taken && self.restart(&views.small, b) {
                    self.depth_found += 1;
                    return Ok(Some((b, m)));
                }
                self.depth_refused += 1;
            }
        }
        Ok(None)
    }

    /// A re-acquisition candidate found by depth, not appearance: the tip of the pixels
    /// within the jump bound of the last good disparity in a window `search_factor` times the
    /// last good box around it, as a tracker
    /// box of the last good size placed so that its measuring window centres on that tip.
    fn depth_candidate(&mut self, f: &StereoFrame, views: &Views<'_>) -> Result<Option<BoxPx>, TrackError> {
        let (Some(last), Some(d)) = (
            self.last_good_small,
            self.last_good_disparity.filter(|d| *d > 0.0),
        ) else {
            return Ok(None);
        };
        let h = self.s.params.health;
        // The window stays `search_factor` times the box: the template search's growing one
        // found nothing more on the sweeps and cost a third more (the strip over it).
        let window = self
            .map
            .to_full(last.grown(h.search_factor).clipped(self.map.small));
        let mut tip = self.s.params.tip;
        tip.band_frac = h.jump_bound(d) / d;
        let plane = ExpectedPlane {
            u0: 0.0,
            v0: 0.0,
            abc: [d, 0.0, 0.0],
            min_px: tip.min_valid_px,
        };
        let m = measure_window(
            &mut self.matcher,
            &self.rectifier,
            self.view,
            &tip,
            (&views.left, &f.right),
            window,
            (false, Some(plane)),
        )?;
        let Some((_, u, v)) = self.account(m) else {
            return Ok(None);
        };
        let full = self.map.to_full(last);
        let b = full.centred_at(u - self.box_offset.0, v - self.box_offset.1);
        Ok(Some(self.map.to_small(b)))
    }

    /// Restart the tracker on the re-acquired box `found` (its part inside the tracking
    /// image) and forget the disparity reference and the smoother's state. `false`, and
    /// nothing changed, when the tracker refuses the box (too little of it in the image, or
    /// too little texture): the candidate is then not taken, and the frame stays lost.
    fn restart(&mut self, small: &Mat, found: BoxPx) -> bool {
        let inside = found.clipped(self.map.small).to_rect_round();
        let template_px = self.s.params.track.csrt_template_px;
        let Ok(tracker) = Tracker2d::start(self.s.tracker, template_px, small, inside) else {
            return false;
        };
        self.tracker = Some(tracker);
        self.health.reset();
        if let Some(sm) = self.smoother.as_mut() {
            sm.reset();
        }
        true
    }

    /// After a good frame: its box becomes the reference for the appearance check and the
    /// template of the search.
    fn remember_good(&mut self, grey: &Mat, judged: &Judged) -> Result<(), TrackError> {
        if !matches!(judged.status, Status::Init | Status::Tracked | Status::Reacquired) {
            return Ok(());
        }
        let Some(b) = judged.box_small else {
            return Ok(());
        };
        self.lost_run = 0;
        self.last_good_small = Some(b);
        self.reference_patch = appearance_patch(grey, b, self.s.params.health.patch_px)?;
        let r = b.clipped(self.map.small).to_rect_round();
        self.template = Some(cv(Mat::roi(grey, r).and_then(|m| m.try_clone()), || {
            "search template".into()
        })?);
        Ok(())
    }

    /// Report: the row of the frame. The tip as the user placed it, the box centred on it,
    /// the (smoothed) disparity and the 3D point.
    fn report(&mut self, frame: usize, initial: BoxPx, judged: Judged) -> Row {
        let Judged {
            status,
            box_small,
            measured,
            held,
        } = judged;
        let mut row = Row {
            frame,
            status: Some(status),
            ..Row::default()
        };
        row.instrument_end = measured.map(|(e, _, _)| [e.end_u, e.end_v]);
        let axis = measured.map(|(e, _, _)| e.axis);
        self.last_plane = match (&measured, status, held, self.recent_tips[0]) {
            // A held tip keeps the last fit, moved as the tip was.
            (_, _, Some(h), Some(last)) => self.last_plane.map(|e| e.moved(h.0 - last.0, h.1 - last.1)),
            (Some((e, u, v)), s, _, _) if s != Status::Lost => e.plane.map(|abc| ExpectedPlane {
                u0: *u,
                v0: *v,
                abc,
                min_px: e.instrument_px / 2,
            }),
            _ => None,
        };
        let tip = match (measured, held, self.last_disparity) {
            (Some(m), _, _) => Some(self.place_tip(m, status, initial)),
            (None, Some((u, v)), Some(d)) => Some(Reported {
                u,
                v,
                disparity_px: d,
                confidence: 0.0,
                half_width_px: self.last_half_width_px,
            }),
            _ => None,
        };
        if let Some(b) = box_small {
            let full = self.map.to_full(b);
            // The tracker was started on the user's box, so it carries the user's point.
            let (u, v) = self.user_point(full);
            row.chosen_point = Some([u, v]);
            row.bbox = Some(self.report_box(full, tip.as_ref()));
        }
        self.last_point = match (box_small, status) {
            (Some(b), s) if s != Status::Lost => Some(self.map.to_full(b).centre_uv()),
            _ => None,
        };
        self.last_disparity = match (&tip, status) {
            (_, Status::Lost) | (None, _) => None,
            (Some(t), _) => Some(t.disparity_px),
        };
        if let (Some(t), Status::Init | Status::Tracked | Status::Reacquired, None) = (&tip, status, held) {
            self.last_good_disparity = Some(t.disparity_px);
            self.last_good_axis = axis;
        }
        // Remember the reported tips for the next frame's prediction.
        self.recent_tips = match (&tip, status) {
            (_, Status::Lost | Status::Reacquired) | (None, _) => [None, None],
            (Some(t), _) => [Some((t.u, t.v)), self.recent_tips[0]],
        };
        match tip {
            Some(t) => {
                let d = self.smoothed(t.disparity_px, status);
                row.tip = Some([t.u, t.v]);
                row.tip_confidence = Some(t.confidence);
                row.disparity_px = Some(d);
                if let Some(p) = self.depth.point_mm(t.u, t.v, d) {
                    let hw = t.half_width_px.filter(|_| self.s.params.tip.depth_on_axis);
                    let p = self.on_axis(p, t.u, t.v, d, hw);
                    row.depth_mm = Some(p.z);
                    row.xyz_mm = Some([p.x, p.y, p.z]);
                }
                self.last_half_width_px = t.half_width_px;
            }
            None if status == Status::Lost => {
                if let Some(sm) = self.smoother.as_mut() {
                    sm.reset();
                }
            }
            None => {}
        }
        row
    }

    /// The instrument's axis behind the visible surface point `p` (mm) of view pixel `(u, v)`
    /// at disparity `d`: `p` moved away along its ray by the instrument's half width, `hw`
    /// px at that depth in mm (a round cross-section is as deep as it is wide).
    fn on_axis(&self, p: Point3<f64>, u: f64, v: f64, d: f64, hw: Option<f64>) -> Point3<f64> {
        let Some(q) = hw.and_then(|hw| self.depth.point_mm(u + hw, v, d)) else {
            return p;
        };
        // `point_mm` gives only points in front of the camera: `p` is never the origin.
        p * (1.0 + (q - p).norm() / p.coords.norm())
    }

    /// The tip as the user placed it: the rule's point moved by the frame-0 offset (kept in
    /// the shaft's frame, measured on the first frame from the centre of the user's box).
    /// Depth stays the one measured at the rule's point (the visible jaw ends).
    fn place_tip(&mut self, m: Measured, status: Status, initial: BoxPx) -> Reported {
        let (est, u, v) = m;
        let (a, p) = (est.axis, (-est.axis.1, est.axis.0));
        if status == Status::Init && self.s.tip_offset {
            let (cu, cv) = self.user_point(initial);
            let (du, dv) = (cu - u, cv - v);
            self.tip_offset = (du * a.0 + dv * a.1, du * p.0 + dv * p.1);
        }
        let (tip_u, tip_v) = self.placed(&m);
        Reported {
            u: tip_u,
            v: tip_v,
            disparity_px: f64::from(est.disparity_px),
            confidence: est.confidence,
            half_width_px: est.half_width_px,
        }
    }

    /// The user's point in a box of the tracker (full resolution): its centre, moved by
    /// `point_rel` when `--bbox` was cut to the view.
    fn user_point(&self, b: BoxPx) -> (f64, f64) {
        let (u, v) = b.centre_uv();
        (u + self.point_rel.0 * b.w, v + self.point_rel.1 * b.h)
    }

    /// The rule's point `m` moved by the frame-0 offset, turned with the shaft's axis.
    fn placed(&self, (est, u, v): &Measured) -> (f64, f64) {
        let (a, p) = (est.axis, (-est.axis.1, est.axis.0));
        let (along, across) = self.tip_offset;
        (u + along * a.0 + across * p.0, v + along * a.1 + across * p.1)
    }

    /// The reported box, `[x, y, w, h]` in view pixel edges: the tracker's box (`full`, at
    /// full resolution) centred on the tip (or, without a tip this frame, moved by the last
    /// box-to-tip offset).
    fn report_box(&mut self, full: BoxPx, tip: Option<&Reported>) -> [f64; 4] {
        let (tc_u, tc_v) = full.centre_uv();
        let reported = match tip {
            Some(t) => {
                self.box_offset = (t.u - tc_u, t.v - tc_v);
                full.centred_at(t.u, t.v)
            }
            None => full.centred_at(tc_u + self.box_offset.0, tc_v + self.box_offset.1),
        };
        self.last_box_size = Some((full.w, full.h));
        [reported.x, reported.y, reported.w, reported.h]
    }

    /// The disparity through the smoother (with `--smooth`): a suspect frame advances the
    /// filter without feeding it and reports its raw value.
    fn smoothed(&mut self, raw_px: f64, status: Status) -> f64 {
        match (self.smoother.as_mut(), status) {
            (Some(sm), Status::Suspect) => {
                sm.predict();
                raw_px
            }
            (Some(sm), _) => sm.update(raw_px),
            (None, _) => raw_px,
        }
    }
    /// Where the tip is looked for: the tracker's box (tracking-image pixels) moved by the
    /// last offset from its centre to the tip and grown by `measure.growth`, at full
    /// resolution (the tracker follows the instrument's motion, the tip rule its position).
    pub(crate) fn measure_box(&self, tracker_small: BoxPx) -> BoxPx {
        let full = self.map.to_full(tracker_small);
        let (u, v) = full.centre_uv();
        self.with_floor(
            full.centred_at(u + self.box_offset.0, v + self.box_offset.1)
                .grown(self.s.params.measure.growth),
        )
    }

    /// `window`, or for a box inside the instrument's outline (`small_box`, decided on the
    /// first frame) the window [`Self::floored`].
    fn with_floor(&self, window: BoxPx) -> BoxPx {
        if self.small_box {
            self.floored(window)
        } else {
            window
        }
    }

    /// `window` grown about its centre so that each side is at least
    /// `measure.min_window_frac` of the view's shorter side.
    fn floored(&self, window: BoxPx) -> BoxPx {
        let shorter = f64::from(self.view.width.min(self.view.height));
        window.at_least(self.s.params.measure.min_window_frac * shorter)
    }

    /// First frame: is the user's box (`user`, full resolution) inside the instrument's
    /// outline? The first `window` grown to `measure.min_window_frac` of the view is
    /// measured once; more instrument pixels there than `measure.small_box_ratio` times the
    /// box's area say so, and every window from this frame's on gets that size. Returns that
    /// measurement, this frame's, when it does (`None`: the box's own window stands).
    fn check_small_box(
        &mut self,
        f: &StereoFrame,
        views: &Views<'_>,
        user: BoxPx,
        window: BoxPx,
    ) -> Result<Option<Option<Measured>>, TrackError> {
        let m = &self.s.params.measure;
        if m.min_window_frac <= 0.0 || m.small_box_ratio <= 0.0 {
            return Ok(None);
        }
        let (ratio, big) = (m.small_box_ratio, self.floored(window));
        if big == window {
            return Ok(None);
        }
        let measured = self.measure(&views.left, &f.right, big, true, false)?;
        self.small_box = measured
            .as_ref()
            .is_some_and(|(est, _, _)| est.instrument_px as f64 >= ratio * user.w * user.h);
        Ok(self.small_box.then_some(measured))
    }

    /// Measure the tip in `window` (full-resolution view pixels) on this thread (`near_last`:
    /// the instrument's pixels are looked for near the last frame's disparity fit).
    fn measure(
        &mut self,
        left: &Mat,
        right_raw: &Mat,
        window: BoxPx,
        first_frame: bool,
        near_last: bool,
    ) -> Result<Option<Measured>, TrackError> {
        let expected = if near_last { self.expected_plane() } else { None };
        let m = measure_window(
            &mut self.matcher,
            &self.rectifier,
            self.view,
            &self.s.params.tip,
            (left, right_raw),
            window,
            (first_frame, expected),
        )?;
        Ok(self.account(m))
    }

    /// Add a measurement's stage times to the totals.
    fn account(&mut self, m: Measurement) -> Option<Measured> {
        let t = &mut self.timing;
        t.disparity += m.times[0];
        t.disparity_prefilter += m.times[1];
        t.disparity_match += m.times[2];
        t.disparity_post += m.times[3];
        t.tip_and_health += m.times[4];
        if m.scale < 1.0 {
            self.coarse += 1;
            self.lowest_scale = self.lowest_scale.min(m.scale);
        }
        m.tip
    }

    /// The instrument's disparity expected in this frame: the last frame's affine fit moved
    /// by the tip's last motion (`None` without a fit).
    fn expected_plane(&self) -> Option<ExpectedPlane> {
        let e = self.last_plane?;
        let (du, dv) = match self.recent_tips {
            [Some(a), Some(b)] => (a.0 - b.0, a.1 - b.1),
            _ => (0.0, 0.0),
        };
        Some(e.moved(du, dv))
    }

    /// Where the tip should be in this frame: the last reported tip moved by its last
    /// motion, in a window of the last box's size grown by `measure.growth` (`None`
    /// without two recent tips).
    fn predicted_window(&self) -> Option<BoxPx> {
        let (last, prev, size) = (self.recent_tips[0]?, self.recent_tips[1]?, self.last_box_size?);
        let (u, v) = (2.0 * last.0 - prev.0, 2.0 * last.1 - prev.1);
        Some(
            self.with_floor(
                BoxPx::new(0.0, 0.0, size.0, size.1)
                    .centred_at(u, v)
                    .grown(self.s.params.measure.growth),
            ),
        )
    }

    pub(crate) fn summary(&self, rows: &[Row], seconds: f64, s: &Settings) -> Summary {
        let count = |st: Status| rows.iter().filter(|r| r.status == Some(st)).count();
        let n = rows.len().max(1) as f64;
        let t = &self.timing;
        Summary {
            tool: "forceps-track",
            version: env!("CARGO_PKG_VERSION"),
            schema: crate::output::SUMMARY_SCHEMA,
            frames: rows.len(),
            tracked: count(Status::Tracked) + count(Status::Init),
            suspect: count(Status::Suspect),
            reacquired: count(Status::Reacquired),
            lost: count(Status::Lost),
            frames_per_s: if seconds > 0.0 {
                rows.len() as f64 / seconds
            } else {
                0.0
            },
            seconds,
            depth_units: if self.depth.is_metric() {
                "mm".into()
            } else {
                "relative".into()
            },
            tracker: format!("{:?}", s.tracker).to_lowercase(),
            track_width_px: self.map.small.width,
            rectified_by_tool: self.rectifier.remaps(),
            rectification: match (&s.depth, self.rectifier.remaps()) {
                (crate::settings::DepthSource::Calibration { .. }, true) => "calibration".into(),
                (crate::settings::DepthSource::Calibration { .. }, false) => {
                    "calibration (already rectified: not remapped)".into()
                }
                _ => match self.rectifier.estimate() {
                    Some(e) => e.describe(),
                    None => {
                        "none (the views are taken as rectified, unchecked: --no-rectify-estimate)".into()
                    }
                },
            },
            smoothing: s
                .smooth
                .then(|| format!("alpha-beta ({}) on the tip disparity", self.smoothing_gains())),
            csv: s.csv.display().to_string(),
            tum: None,
            frame_rate_fps: None,
            notes: Vec::new(),
            warnings: Vec::new(),
            error: None,
            parallel_measurements: self.parallel_hits,
            regrown_measurements: self.regrown,
            refused_reacquisitions: self.refused,
            depth_reacquisitions: self.depth_found,
            refused_depth_candidates: self.depth_refused,
            held_tips: self.held,
            coarse_measurements: self.coarse,
            lowest_match_scale: self.lowest_scale,
            first_frame_full_resolution: self.first_frame_full_res,
            small_box: self.small_box,
            timing_ms_per_frame: Timing {
                decode: t.decode / n,
                rectify_and_resize: t.rectify_and_resize / n,
                track: t.track / n,
                disparity: t.disparity / n,
                disparity_prefilter: t.disparity_prefilter / n,
                disparity_match: t.disparity_match / n,
                disparity_post: t.disparity_post / n,
                tip_and_health: t.tip_and_health / n,
                output: t.output / n,
            },
        }
    }
}

/// Start the tracker on `start` (the user's box in tracking-image pixels, frame 0) or follow
/// its box into `small` (`ok: false` and no box without a tracker, after a loss).
fn follow(
    tracker: &mut Option<Tracker2d>,
    (kind, csrt_template_px): (TrackerKind, f32),
    small: &Mat,
    start: Option<BoxPx>,
) -> Result<Tracked, TrackError> {
    if let Some(b) = start {
        let r = b.to_rect_round();
        *tracker = Some(Tracker2d::start(kind, csrt_template_px, small, r)?);
        return Ok(Tracked {
            ok: true,
            box_small: Some(BoxPx::from_rect(r)),
        });
    }
    Ok(match tracker.as_mut() {
        Some(tr) => {
            let (ok, r) = tr.update(small)?;
            Tracked {
                ok,
                box_small: Some(BoxPx::from_rect(r)),
            }
        }
        None => Tracked {
            ok: false,
            box_small: None,
        },
    })
}
