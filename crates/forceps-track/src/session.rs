//! One frame of the run: track, measure the tip, judge the health, fill the row.

use std::borrow::Cow;
use std::time::Instant;

use camera_model::ImageSize;
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::depth::{DepthModel, Rectifier};
use crate::error::{cv, TrackError};
use crate::geometry::{BoxPx, ScaleMap, Strip};
use crate::health::{HealthMonitor, Observation, Status, Verdict};
use crate::matcher::{chroma_in, float_values_in, StripMatcher};
use crate::output::{Row, Summary, Timing};
use crate::pipeline::{Settings, MEASURE_GROWTH};
use crate::smooth::AlphaBeta;
use crate::source::StereoFrame;
use crate::tip::{estimate_tip, TipEstimate, TipParams};
use crate::tracker::{appearance_ncc, appearance_patch, search_around, to_grey, Tracker2d};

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
    /// 32x32 patch of the last good box, for the appearance check.
    pub(crate) reference_patch: Option<Mat>,
    pub(crate) last_good_small: Option<BoxPx>,
    pub(crate) lost_run: usize,
    /// Frame-0 offset from the rule's tip to the user's box centre, (along, across) the shaft.
    pub(crate) tip_offset: (f64, f64),
    /// Last offset from the tracker's box centre to the reported tip, px.
    pub(crate) box_offset: (f64, f64),
    /// The last two reported tips (newest first), view pixels; cleared by a loss.
    pub(crate) recent_tips: [Option<(f64, f64)>; 2],
    /// Size of the last tracker box at full resolution, px.
    pub(crate) last_box_size: Option<(f64, f64)>,
    /// Frames whose tip came from the measurement made in parallel with the tracker.
    pub(crate) parallel_hits: usize,
    pub(crate) timing: Timing,
}

impl Session<'_> {
    /// Process one frame into a row (everything but `time_s`); also returns the frame's
    /// (rectified) left view, so that the annotated video does not remap it again.
    pub(crate) fn step<'f>(
        &mut self,
        f: &'f StereoFrame,
        initial: BoxPx,
    ) -> Result<(Row, Cow<'f, Mat>), TrackError> {
        let t = Instant::now();
        let left = self.rectifier.left(&f.left)?;
        let mut small = Mat::default();
        let (sw, sh) = (self.map.small.width as i32, self.map.small.height as i32);
        cv(
            imgproc::resize(
                &*left,
                &mut small,
                Size::new(sw, sh),
                0.0,
                0.0,
                imgproc::INTER_AREA,
            ),
            || format!("frame {}: downscaling for the tracker", f.index),
        )?;
        let grey = to_grey(&small)?;
        self.timing.rectify_and_resize += t.elapsed().as_secs_f64() * 1e3;

        if f.index == 0 {
            self.matcher.widen_for_first_frame(self.view.width)?;
        }
        // Track, and at the same time (second thread) measure the tip where it is expected
        // from the last two frames; the two take about the same time.
        let predicted = self.predicted_window();
        let (tracked, pre) = {
            let (matcher, rectifier, view, tip) =
                (&mut self.matcher, &self.rectifier, self.view, &self.s.tip);
            let (tracker, map, kind) = (&mut self.tracker, self.map, self.s.tracker);
            let (left_ref, right_ref): (&Mat, &Mat) = (&left, &f.right);
            std::thread::scope(|sc| {
                let handle = predicted.map(|w| {
                    sc.spawn(move || measure_window(matcher, rectifier, view, tip, left_ref, right_ref, w))
                });
                let t = Instant::now();
                let tracked: Result<(bool, Option<BoxPx>), TrackError> = (|| {
                    if f.index == 0 {
                        let r = map.to_small(initial).to_rect_round();
                        *tracker = Some(Tracker2d::start(kind, &small, r)?);
                        Ok((true, Some(BoxPx::from_rect(r))))
                    } else if let Some(tr) = tracker.as_mut() {
                        let (o, r) = tr.update(&small)?;
                        Ok((o, Some(BoxPx::from_rect(r))))
                    } else {
                        Ok((false, None))
                    }
                })();
                let track_ms = t.elapsed().as_secs_f64() * 1e3;
                let pre = handle.map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(TrackError::frame(
                            f.index,
                            "the disparity thread stopped unexpectedly",
                        ))
                    })
                });
                (
                    tracked.map(|r| (r, track_ms)),
                    pre.transpose().map(|p| p.map(|m| (m, predicted))),
                )
            })
        };
        let ((ok, mut box_small), track_ms) = tracked?;
        self.timing.track += track_ms;

        let t = Instant::now();
        let patch = match box_small.filter(|_| ok) {
            Some(b) => appearance_patch(&grey, b)?,
            None => None,
        };
        let ncc = match (&patch, &self.reference_patch) {
            (Some(a), Some(b)) => Some(appearance_ncc(a, b)?),
            _ => None,
        };
        self.timing.tip_and_health += t.elapsed().as_secs_f64() * 1e3;
        // Keep the parallel measurement when its window agrees with the tracker's; else
        // measure again in the tracker's window.
        let mut measured = None;
        if let Some(b) = box_small.filter(|_| ok) {
            let window = self.measure_box(b);
            let reuse = match pre? {
                Some((m, Some(w))) if window_agrees(&w, &window) => Some(m),
                _ => None,
            };
            measured = match reuse {
                Some(m) => {
                    self.parallel_hits += 1;
                    self.account(m)
                }
                None => self.measure(&left, &f.right, window)?,
            };
        }
        if let Some((est, _, _)) = &measured {
            self.matcher.fit_to(f64::from(est.disparity_px), f.index == 0)?;
        }
        let t = Instant::now();
        let obs = Observation {
            tracker_ok: ok,
            appearance_ncc: ncc,
            disparity_px: measured.map(|m| f64::from(m.0.disparity_px)),
        };
        let mut status = match self.health.judge(&obs) {
            Verdict::Good if f.index == 0 => Status::Init,
            Verdict::Good => Status::Tracked,
            Verdict::Suspect => Status::Suspect,
            Verdict::Lost => Status::Lost,
        };
        if status == Status::Lost {
            box_small = None;
            measured = None;
            self.tracker = None;
            self.lost_run += 1;
            if let (Some(tpl), Some(last)) = (&self.template, self.last_good_small) {
                let factor = self.s.health.search_factor * (1.0 + 0.5 * (self.lost_run - 1) as f64).min(2.0);
                if let Some((found, score)) = search_around(&grey, tpl, last, factor)? {
                    if score >= self.s.health.reacquire_min_score {
                        self.tracker = Some(Tracker2d::start(self.s.tracker, &small, found.to_rect_round())?);
                        self.health.reset();
                        if let Some(sm) = self.smoother.as_mut() {
                            sm.reset();
                        }
                        status = Status::Reacquired;
                        box_small = Some(found);
                        self.timing.tip_and_health += t.elapsed().as_secs_f64() * 1e3;
                        measured = self.measure(&left, &f.right, self.measure_box(found))?;
                    }
                }
            }
        }
        let t = Instant::now();
        if matches!(status, Status::Init | Status::Tracked | Status::Reacquired) {
            if let Some(b) = box_small {
                self.lost_run = 0;
                self.last_good_small = Some(b);
                self.reference_patch = appearance_patch(&grey, b)?;
                let r = b.clipped(self.map.small).to_rect_round();
                self.template = Some(cv(Mat::roi(&grey, r).and_then(|m| m.try_clone()), || {
                    "search template".into()
                })?);
            }
        }
        let mut row = Row {
            frame: f.index,
            status: Some(status),
            ..Row::default()
        };
        // The tip as the user placed it: the rule's point moved by the frame-0 offset (in the
        // shaft's frame), and the reported box centred on it.
        let measured = measured.map(|(est, u, v)| {
            if status == Status::Init && self.s.tip_offset {
                let (cu, cv) = initial.centre_uv();
                let (du, dv) = (cu - u, cv - v);
                let (a, p) = (est.axis, (-est.axis.1, est.axis.0));
                self.tip_offset = (du * a.0 + dv * a.1, du * p.0 + dv * p.1);
            }
            let (along, across) = self.tip_offset;
            let (a, p) = (est.axis, (-est.axis.1, est.axis.0));
            let (du, dv) = (along * a.0 + across * p.0, along * a.1 + across * p.1);
            // Depth stays the one measured at the rule's point (the visible jaw ends).
            (est, u + du, v + dv, f64::from(est.disparity_px))
        });
        if let Some(b) = box_small {
            let full = self.map.to_full(b);
            let (tc_u, tc_v) = full.centre_uv();
            let reported = match &measured {
                Some((_, u, v, _)) => {
                    self.box_offset = (u - tc_u, v - tc_v);
                    full.centred_at(*u, *v)
                }
                None => full.centred_at(tc_u + self.box_offset.0, tc_v + self.box_offset.1),
            };
            row.bbox = Some([reported.x, reported.y, reported.w, reported.h]);
            self.last_box_size = Some((full.w, full.h));
        }
        // Remember the reported tips for the next frame's prediction.
        self.recent_tips = match (&measured, status) {
            (_, Status::Lost | Status::Reacquired) | (None, _) => [None, None],
            (Some((_, u, v, _)), _) => [Some((*u, *v)), self.recent_tips[0]],
        };
        if let Some((_, u, v, raw)) = measured {
            let d = match (self.smoother.as_mut(), status) {
                (Some(sm), Status::Suspect) => {
                    sm.predict();
                    raw
                }
                (Some(sm), _) => sm.update(raw),
                (None, _) => raw,
            };
            row.tip = Some([u, v]);
            row.disparity_px = Some(d);
            if let Some(p) = self.depth.point_mm(u, v, d) {
                row.depth_mm = Some(p.z);
                row.xyz_mm = Some([p.x, p.y, p.z]);
            }
        } else if status == Status::Lost {
            if let Some(sm) = self.smoother.as_mut() {
                sm.reset();
            }
        }
        self.timing.tip_and_health += t.elapsed().as_secs_f64() * 1e3;
        Ok((row, left))
    }

    /// Where the tip is looked for: the tracker's box (tracking-image pixels) moved by the
    /// last offset from its centre to the tip and grown by [`MEASURE_GROWTH`], at full
    /// resolution (the tracker follows the instrument's motion, the tip rule its position).
    pub(crate) fn measure_box(&self, tracker_small: BoxPx) -> BoxPx {
        let full = self.map.to_full(tracker_small);
        let (u, v) = full.centre_uv();
        full.centred_at(u + self.box_offset.0, v + self.box_offset.1)
            .grown(MEASURE_GROWTH)
    }

    /// Measure the tip in `window` (full-resolution view pixels) on this thread.
    fn measure(
        &mut self,
        left: &Mat,
        right_raw: &Mat,
        window: BoxPx,
    ) -> Result<Option<Measured>, TrackError> {
        let m = measure_window(
            &mut self.matcher,
            &self.rectifier,
            self.view,
            &self.s.tip,
            left,
            right_raw,
            window,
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
        m.tip
    }

    /// Where the tip should be in this frame: the last reported tip moved by its last
    /// motion, in a window of the last box's size grown by [`MEASURE_GROWTH`] (`None`
    /// without two recent tips).
    fn predicted_window(&self) -> Option<BoxPx> {
        let (last, prev, size) = (self.recent_tips[0]?, self.recent_tips[1]?, self.last_box_size?);
        let (u, v) = (2.0 * last.0 - prev.0, 2.0 * last.1 - prev.1);
        Some(
            BoxPx::new(0.0, 0.0, size.0, size.1)
                .centred_at(u, v)
                .grown(MEASURE_GROWTH),
        )
    }

    pub(crate) fn summary(&self, rows: &[Row], seconds: f64, s: &Settings) -> Summary {
        let count = |st: Status| rows.iter().filter(|r| r.status == Some(st)).count();
        let n = rows.len().max(1) as f64;
        let t = &self.timing;
        Summary {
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
            smoothing: s
                .smooth
                .then(|| "alpha-beta (alpha 0.5, beta 1/6) on the tip disparity".into()),
            csv: s.csv.display().to_string(),
            error: None,
            parallel_measurements: self.parallel_hits,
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

/// The tip found in one window, view pixels: estimate, `u`, `v`.
pub(crate) type Measured = (TipEstimate, f64, f64);

/// A measurement and its stage times, ms: disparity total, its prefilter, match and post
/// parts, and the tip rule.
pub(crate) struct Measurement {
    tip: Option<Measured>,
    times: [f64; 5],
}

/// Two windows agree when their centres are within a fifth of the window's smaller side.
fn window_agrees(a: &BoxPx, b: &BoxPx) -> bool {
    let (au, av) = a.centre_uv();
    let (bu, bv) = b.centre_uv();
    (au - bu).hypot(av - bv) <= 0.2 * b.w.min(b.h)
}

/// Disparity of the strip around `window` (full-resolution view pixels), then the tip rule.
fn measure_window(
    matcher: &mut StripMatcher,
    rectifier: &Rectifier,
    view: ImageSize,
    tip: &TipParams,
    left: &Mat,
    right_raw: &Mat,
    window: BoxPx,
) -> Result<Measurement, TrackError> {
    let t = Instant::now();
    let mut times = [0.0; 5];
    let Some(strip) = Strip::plan(window, view, matcher.search_range_px(), matcher.margin_px()) else {
        return Ok(Measurement { tip: None, times });
    };
    let l = cv(Mat::roi(left, strip.rect).and_then(|m| m.try_clone()), || {
        "left strip".into()
    })?;
    let r = rectifier.right_part(right_raw, strip.rect)?;
    let (disp, stages) = matcher.compute(&l, &r)?;
    times[0] = t.elapsed().as_secs_f64() * 1e3;
    times[1] = stages.prefilter_ms;
    times[2] = stages.match_ms;
    times[3] = stages.post_ms;
    let t = Instant::now();
    let bis = strip.box_in_strip;
    let values = float_values_in(&disp, bis)?;
    let chroma = if l.channels() == 3 {
        Some(chroma_in(&l, bis)?)
    } else {
        None
    };
    let est = estimate_tip(
        &values,
        chroma.as_deref(),
        bis.width as usize,
        bis.height as usize,
        tip,
    );
    times[4] = t.elapsed().as_secs_f64() * 1e3;
    let tip = est.map(|e| {
        let u = f64::from(strip.rect.x + bis.x) + e.tip_u;
        let v = f64::from(strip.rect.y + bis.y) + e.tip_v;
        (e, u, v)
    });
    Ok(Measurement { tip, times })
}
