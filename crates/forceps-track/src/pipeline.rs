//! One run of the tool: frames in, track rows out. See `docs/forceps-track.md` for the
//! per-frame algorithm.

use std::path::PathBuf;
use std::time::Instant;

use camera_model::Calibration;
use opencv::core::{Mat, Size};

use crate::annotate::Annotator;
use crate::depth::{DepthModel, Rectifier};
use crate::error::{cv, TrackError};
use crate::geometry::{BoxPx, ScaleMap};
use crate::health::{HealthMonitor, HealthParams, Status};
use crate::matcher::StripMatcher;
use crate::output::{CsvWriter, Row, Summary, Timing};
use crate::session::Session;
use crate::smooth::AlphaBeta;
use crate::source::{mat_size, FrameSource, SourceSpec};
use crate::tip::TipParams;
use crate::tracker::TrackerKind;
use stereo_depth::DepthParams;

/// The tip is looked for in the tracker's box grown by this factor.
pub const MEASURE_GROWTH: f64 = 1.25;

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
    /// Keep the frame-0 offset between the tip rule's point and the centre of the user's box
    /// (the user's box is centred on the tip; see docs/forceps-track.md).
    pub tip_offset: bool,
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
        tip_offset: (0.0, 0.0),
        box_offset: (0.0, 0.0),
        recent_tips: [None, None],
        last_box_size: None,
        parallel_hits: 0,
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
            let (mut row, left) = session.step(&f, initial)?;
            row.time_s = fps.map(|r| index as f64 / r);
            let t = Instant::now();
            csv.push(&row)?;
            if let Some(a) = annot.as_mut() {
                a.push(&left, &row, session.depth.is_metric())?;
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
    // Finished whether or not the run failed: keep the frames written so far, like the CSV.
    let annot_done = annot.map_or(Ok(()), Annotator::finish);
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
