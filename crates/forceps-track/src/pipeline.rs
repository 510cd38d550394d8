//! One run of the tool: frames in, track rows out. See `docs/forceps-track.md` for the
//! per-frame algorithm.

use std::path::PathBuf;
use std::time::Instant;

use camera_model::{Calibration, ImageSize};
use opencv::core::{Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::annotate::Annotator;
use crate::depth::{DepthModel, Rectifier};
use crate::error::{cv, TrackError};
use crate::geometry::{BoxPx, ScaleMap, Strip};
use crate::health::{HealthMonitor, HealthParams, Observation, Status, Verdict};
use crate::matcher::{values_in, StripMatcher};
use crate::output::{CsvWriter, Row, Summary, Timing};
use crate::smooth::AlphaBeta;
use crate::source::{mat_size, FrameSource, SourceSpec, StereoFrame};
use crate::tip::{estimate_tip, TipEstimate, TipParams};
use crate::tracker::{appearance_ncc, appearance_patch, search_around, to_grey, Tracker2d, TrackerKind};
use stereo_depth::DepthParams;

/// Where metric depth comes from.
#[derive(Debug, Clone)]
pub enum DepthSource {
    /// A calibration (the file name is kept for messages).
    Calibration {
        calibration: Box<Calibration>,
        path: PathBuf,
    },
    FocalBaseline {
        focal_px: f64,
        baseline_mm: f64,
    },
    /// No metric information: relative depth.
    None,
}

/// The first box: given, or drawn by the user on the first frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitialBox {
    /// Left-view pixels (after the crop, rectified when a calibration is given).
    Given(BoxPx),
    /// Ask the user with OpenCV's `selectROI` (needs a display).
    Select,
}

/// Everything one run needs (validated by the CLI).
#[derive(Debug, Clone)]
pub struct Settings {
    pub source: SourceSpec,
    pub initial_box: InitialBox,
    pub csv: PathBuf,
    pub summary: PathBuf,
    pub plot: Option<PathBuf>,
    pub annotated: Option<PathBuf>,
    pub depth: DepthSource,
    pub tracker: TrackerKind,
    pub matcher: DepthParams,
    /// Width of the image the tracker sees, px (the left view is downscaled to it).
    pub track_width_px: u32,
    pub smooth: bool,
    /// Stop after this many frames; an input that ends before is an error.
    pub max_frames: Option<usize>,
    /// Frame rate when the input does not say (image sequences).
    pub fps: Option<f64>,
    pub progress: bool,
    pub health: HealthParams,
    pub tip: TipParams,
}

/// What a finished run returns.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub summary: Summary,
    pub rows: Vec<Row>,
}

/// An error after some frames were processed: the rows are kept in the CSV.
#[derive(Debug, thiserror::Error)]
#[error("{error} (the {rows} rows computed before it are kept in {csv})")]
pub struct PartialRun {
    pub rows: usize,
    pub csv: String,
    /// What stopped the run (part of the message, not a separate cause).
    pub error: TrackError,
}

/// Either nothing was computed, or the run stopped part way (rows kept).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Setup(Box<TrackError>),
    #[error(transparent)]
    Partial(Box<PartialRun>),
}

impl From<TrackError> for RunError {
    fn from(e: TrackError) -> Self {
        RunError::Setup(Box::new(e))
    }
}

impl From<PartialRun> for RunError {
    fn from(e: PartialRun) -> Self {
        RunError::Partial(Box::new(e))
    }
}

struct Session<'a> {
    s: &'a Settings,
    view: ImageSize,
    map: ScaleMap,
    rectifier: Rectifier,
    depth: DepthModel,
    matcher: StripMatcher,
    tracker: Option<Tracker2d>,
    health: HealthMonitor,
    smoother: Option<AlphaBeta>,
    /// Grey patch (tracking scale) of the last good box, for the search.
    template: Option<Mat>,
    /// 32x32 patch of the last good box, for the appearance check.
    reference_patch: Option<Mat>,
    last_good_small: Option<BoxPx>,
    lost_run: usize,
    timing: Timing,
}

/// Track through the whole input. Errors before the first row are [`RunError::Setup`]
/// (no CSV written); later ones are [`RunError::Partial`] with the CSV renamed into place.
pub fn run(s: &Settings) -> Result<RunReport, RunError> {
    let started = Instant::now();
    let mut source = FrameSource::open(&s.source)?;
    let t = Instant::now();
    let first = source
        .next_frame()?
        .ok_or_else(|| TrackError::invalid("input", "contains no frames"))?;
    let decode0 = t.elapsed().as_secs_f64();
    let view = mat_size(&first.left);
    let (rectifier, depth) = match &s.depth {
        DepthSource::Calibration { calibration, path } => {
            Rectifier::from_calibration(calibration, view, &path.display().to_string())?
        }
        DepthSource::FocalBaseline {
            focal_px,
            baseline_mm,
        } => (
            Rectifier::identity(),
            DepthModel::focal_baseline(*focal_px, *baseline_mm, view)?,
        ),
        DepthSource::None => (Rectifier::identity(), DepthModel::Relative),
    };
    let initial = match s.initial_box {
        InitialBox::Given(b) => b,
        InitialBox::Select => select_box(&*rectifier.left(&first.left)?)?,
    };
    if !initial.fits_in(view) {
        return Err(TrackError::invalid(
            "--bbox",
            format!(
                "box x={} y={} {}x{} is not inside the {view} left image",
                initial.x, initial.y, initial.w, initial.h
            ),
        )
        .into());
    }
    let map = ScaleMap::for_width(view, s.track_width_px)?;
    let fps = source.fps().or(s.fps);
    let announced = source.announced_len();
    let mut source = crate::source::Prefetch::start(source, 3);
    let mut session = Session {
        s,
        view,
        map,
        rectifier,
        matcher: StripMatcher::new(&s.matcher)?,
        depth,
        tracker: None,
        health: HealthMonitor::new(s.health),
        smoother: s.smooth.then(AlphaBeta::default),
        template: None,
        reference_patch: None,
        last_good_small: None,
        lost_run: 0,
        timing: Timing {
            decode: decode0 * 1e3,
            ..Timing::default()
        },
    };
    let comments = header_comments(s, &session, fps);
    let mut csv = CsvWriter::create(&s.csv, &comments)?;
    let mut annot = match &s.annotated {
        Some(p) => Some(Annotator::create(
            p,
            fps.unwrap_or(20.0),
            Size::new(view.width as i32, view.height as i32),
        )?),
        None => None,
    };
    let bar = progress_bar(s.progress, s.max_frames.or(announced));
    let mut rows = Vec::new();
    let mut frame = Some(first);
    let result: Result<(), TrackError> = (|| {
        while let Some(f) = frame.take() {
            let index = f.index;
            let mut row = session.step(&f, initial)?;
            row.time_s = fps.map(|r| index as f64 / r);
            let t = Instant::now();
            csv.push(&row)?;
            if let Some(a) = annot.as_mut() {
                a.push(
                    &*session.rectifier.left(&f.left)?,
                    &row,
                    session.depth.is_metric(),
                )?;
            }
            session.timing.output += t.elapsed().as_secs_f64() * 1e3;
            rows.push(row);
            bar.inc(1);
            if s.max_frames.is_some_and(|n| rows.len() >= n) {
                break;
            }
            let t = Instant::now();
            frame = source.next_frame()?;
            session.timing.decode += t.elapsed().as_secs_f64() * 1e3;
        }
        if let Some(n) = s.max_frames.filter(|n| rows.len() < *n) {
            return Err(TrackError::invalid(
                "input",
                format!("ended after {} frames, {n} were asked for (--frames)", rows.len()),
            ));
        }
        Ok(())
    })();
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let mut summary = session.summary(&rows, seconds, s);
    let finished = csv.finish();
    let annot_done = match annot {
        Some(a) if result.is_ok() => a.finish(),
        Some(a) => a.finish(), // keep the frames written so far, like the CSV
        None => Ok(()),
    };
    if let Err(e) = &result {
        summary.error = Some(format!("{e}"));
    }
    let summary_written = summary.write(&s.summary);
    if let Some(p) = &s.plot {
        let metric = session.depth.is_metric();
        let pts: Vec<_> = rows
            .iter()
            .map(|r| {
                let x = r.time_s.unwrap_or(r.frame as f64);
                let y = if metric { r.depth_mm } else { r.disparity_px };
                (x, y, r.status == Some(Status::Lost))
            })
            .collect();
        let (title, y_label) = if metric {
            ("tip depth over time", "depth (mm)")
        } else {
            ("tip disparity over time (depth is relative)", "disparity (px)")
        };
        let x_label = if fps.is_some() { "time (s)" } else { "frame" };
        crate::plot::write_plot(p, &pts, title, x_label, y_label).map_err(|e| partial(&rows, s, e))?;
    }
    match result {
        Err(e) => Err(partial(&rows, s, e).into()),
        Ok(()) => {
            finished.map_err(|e| partial(&rows, s, e))?;
            annot_done.map_err(|e| partial(&rows, s, e))?;
            summary_written.map_err(|e| partial(&rows, s, e))?;
            Ok(RunReport { summary, rows })
        }
    }
}

fn partial(rows: &[Row], s: &Settings, error: TrackError) -> PartialRun {
    PartialRun {
        rows: rows.len(),
        csv: s.csv.display().to_string(),
        error,
    }
}

fn header_comments(s: &Settings, session: &Session<'_>, fps: Option<f64>) -> Vec<String> {
    vec![
        "forceps-track: one row per frame; box in left-view pixel edges (box_x..box_x+box_w), tip in pixel centres".into(),
        session.depth.describe(),
        format!(
            "tracker {:?} on a {} tracking image; disparity: stereo-depth matcher on the box's strip (pad_left and fill_holes off), at least {} disparities from {} (the range adapts to the tip), block {}; time_s from {}",
            s.tracker,
            session.map.small,
            s.matcher.matcher.num_disparities,
            s.matcher.matcher.min_disparity,
            s.matcher.matcher.block_size,
            fps.map_or("nothing (empty: no frame rate known, give --fps)".into(), |f| format!("{f} frames/s"))
        ),
        if s.smooth {
            "disparity_px and depth are smoothed by an alpha-beta filter (alpha 0.5, beta 1/6)".into()
        } else {
            "disparity_px is the raw per-frame tip disparity (no smoothing)".into()
        },
    ]
}

fn progress_bar(show: bool, len: Option<usize>) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = match len {
        Some(n) => indicatif::ProgressBar::new(n as u64),
        None => indicatif::ProgressBar::new_spinner(),
    };
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames {per_sec} eta {eta}")
    {
        bar.set_style(style);
    }
    bar
}

fn select_box(left: &Mat) -> Result<BoxPx, TrackError> {
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        return Err(TrackError::invalid(
            "--bbox",
            "no box given and no display to draw one on: give --bbox X,Y,W,H",
        ));
    }
    let r = cv(
        opencv::highgui::select_roi_for_window("forceps-track: draw the box, then Enter", left, true, false),
        || "selectROI".into(),
    )?;
    let _ = opencv::highgui::destroy_all_windows();
    if r.width <= 0 || r.height <= 0 {
        return Err(TrackError::invalid("--bbox", "no box was drawn"));
    }
    Ok(BoxPx::from_rect(r))
}

impl Session<'_> {
    /// Process one frame into a row (everything but `time_s`).
    fn step(&mut self, f: &StereoFrame, initial: BoxPx) -> Result<Row, TrackError> {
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

        let t = Instant::now();
        let (mut ok, mut box_small) = (false, None);
        if f.index == 0 {
            let r = self.map.to_small(initial).to_rect_round();
            self.tracker = Some(Tracker2d::start(self.s.tracker, &small, r)?);
            (ok, box_small) = (true, Some(BoxPx::from_rect(r)));
        } else if let Some(tr) = self.tracker.as_mut() {
            let (o, r) = tr.update(&small)?;
            (ok, box_small) = (o, Some(BoxPx::from_rect(r)));
        }
        self.timing.track += t.elapsed().as_secs_f64() * 1e3;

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
        if f.index == 0 {
            self.matcher.widen_for_first_frame(self.view.width)?;
        }
        let mut measured = match box_small.filter(|_| ok) {
            Some(b) => self.measure(&left, &f.right, self.map.to_full(b))?,
            None => None,
        };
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
                        measured = self.measure(&left, &f.right, self.map.to_full(found))?;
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
        if let Some(b) = box_small {
            let full = self.map.to_full(b);
            row.bbox = Some([full.x, full.y, full.w, full.h]);
        }
        if let Some((est, u, v)) = measured {
            let raw = f64::from(est.disparity_px);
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
        Ok(row)
    }

    /// Disparity of the strip around the full-resolution box, then the tip rule: the tip
    /// estimate and the tip in view pixels.
    fn measure(
        &mut self,
        left: &Mat,
        right_raw: &Mat,
        b: BoxPx,
    ) -> Result<Option<(TipEstimate, f64, f64)>, TrackError> {
        let t = Instant::now();
        let Some(strip) = Strip::plan(
            b,
            self.view,
            self.matcher.search_range_px(),
            self.matcher.margin_px(),
        ) else {
            return Ok(None);
        };
        let l = cv(Mat::roi(left, strip.rect).and_then(|m| m.try_clone()), || {
            "left strip".into()
        })?;
        let r = self.rectifier.right_part(right_raw, strip.rect)?;
        let disp = self.matcher.compute(&l, &r)?;
        self.timing.disparity += t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let bis = strip.box_in_strip;
        let values = values_in(&disp, bis)?;
        let est = estimate_tip(&values, bis.width as usize, bis.height as usize, &self.s.tip);
        self.timing.tip_and_health += t.elapsed().as_secs_f64() * 1e3;
        Ok(est.map(|e| {
            let u = f64::from(strip.rect.x + bis.x) + e.tip_u;
            let v = f64::from(strip.rect.y + bis.y) + e.tip_v;
            (e, u, v)
        }))
    }

    fn summary(&self, rows: &[Row], seconds: f64, s: &Settings) -> Summary {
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
            timing_ms_per_frame: Timing {
                decode: t.decode / n,
                rectify_and_resize: t.rectify_and_resize / n,
                track: t.track / n,
                disparity: t.disparity / n,
                tip_and_health: t.tip_and_health / n,
                output: t.output / n,
            },
        }
    }
}
