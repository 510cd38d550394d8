//! One run of the tool: frames in, track rows out. See `docs/forceps-track.md` for the
//! per-frame algorithm.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use camera_model::ImageSize;
use opencv::core::{Mat, Size};

use crate::annotate::Annotator;
use crate::depth::{DepthModel, Rectifier};
use crate::error::{cv, TrackError};
use crate::geometry::{BoxPx, ScaleMap};
use crate::health::Status;
use crate::output::{CsvWriter, Row, Summary};
use crate::session::Session;
use crate::settings::{DepthSource, InitialBox, Settings};
use crate::source::{mat_size, FrameSource, StereoFrame};

/// Set (by the binary's Ctrl-C handler, [`request_stop`]) to end the run after the frame in
/// progress: the rows computed so far are kept and every output is finished, as for an
/// input that fails part way.
static STOP: AtomicBool = AtomicBool::new(false);

/// Ask the running [`run`] to stop after the current frame (safe from a signal handler).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// The smallest box side, in tracking-image pixels, a tracker is started on: OpenCV's CSRT
/// asserts on a 1x1 box and MIL's feature sampling never ends on a 4x4 one (5x5 starts);
/// 8 px keeps a margin.
pub const MIN_TRACK_BOX_PX: f64 = 8.0;

/// The tracking image's width: `track.width_px`, narrower when the first box's longer side
/// would exceed `track.max_box_px` there (the box's shorter side kept at 16 px or more).
pub fn tracking_width(view: ImageSize, initial: BoxPx, t: &crate::params::TrackTable) -> u32 {
    let longer = initial.w.max(initial.h);
    let shorter = initial.w.min(initial.h);
    if t.max_box_px == 0 || longer <= 0.0 || shorter <= 0.0 {
        return t.width_px;
    }
    let vw = f64::from(view.width);
    let cap = vw * f64::from(t.max_box_px) / longer;
    let floor = vw * 2.0 * MIN_TRACK_BOX_PX / shorter;
    let cap = cap.max(floor).ceil();
    if cap < f64::from(t.width_px) {
        cap as u32
    } else {
        t.width_px
    }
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
    let mut source = FrameSource::open(&s.source, s.max_frames)?;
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
            uncalibrated(s, &first)?,
            DepthModel::focal_baseline(*focal_px, *baseline_mm, view)?,
        ),
        DepthSource::None => (uncalibrated(s, &first)?, DepthModel::Relative),
    };
    let initial = match s.initial_box {
        InitialBox::Given(b) => b,
        InitialBox::Select => select_box(&*rectifier.left(&first.left)?)?,
    };
    // A box may reach past the view's edge; its centre, the user's point, may not. The
    // tracker starts on the part inside the view, and the user's point is kept as an offset
    // from that part's centre, in shares of its size.
    let (cu, cv) = initial.centre_uv();
    if !(cu >= 0.0 && cv >= 0.0 && cu <= f64::from(view.width) - 1.0 && cv <= f64::from(view.height) - 1.0) {
        return Err(TrackError::invalid(
            "--bbox",
            format!(
                "box x={} y={} {}x{}: its centre ({cu:.1}, {cv:.1}) is not inside the {view} left image (a box may reach past the view's edge, its centre may not)",
                initial.x, initial.y, initial.w, initial.h
            ),
        )
        .into());
    }
    let (initial, point_rel) = if initial.fits_in(view) {
        (initial, (0.0, 0.0))
    } else {
        let inside = initial.clipped(view);
        let (iu, iv) = inside.centre_uv();
        (inside, ((cu - iu) / inside.w, (cv - iv) / inside.h))
    };
    // The depth matcher's range and block against the view, before any OpenCV call.
    s.matcher
        .check_image(view.width as i32, view.height as i32)
        .map_err(TrackError::from)?;
    let map = ScaleMap::for_width(view, tracking_width(view, initial, &s.params.track))?;
    let small = map.to_small(initial);
    if small.w < MIN_TRACK_BOX_PX || small.h < MIN_TRACK_BOX_PX {
        return Err(TrackError::invalid(
            "--bbox",
            format!(
                "the {:.0}x{:.0} px box is {:.1}x{:.1} px in the {} tracking image (track width {} px): a tracker needs at least {MIN_TRACK_BOX_PX}x{MIN_TRACK_BOX_PX} px there; draw a larger box or raise --track-width",
                initial.w, initial.h, small.w, small.h, map.small, map.small.width
            ),
        )
        .into());
    }
    let fps = source.fps().or(s.fps);
    if let (Some(p), None) = (&s.tum, fps) {
        return Err(TrackError::invalid(
            "--tum",
            format!(
                "{}: a TUM trajectory needs timestamps, and the input gives no frame rate: give --fps",
                p.display()
            ),
        )
        .into());
    }
    let announced = source.announced_len();
    let mut source = crate::source::Prefetch::start(source, 3);
    let mut session = Session::new(s, view, map, rectifier, depth, decode0 * 1e3)?;
    session.point_rel = point_rel;
    let notes = column_notes(s, &session, fps);
    // Frame 0 before any output: a tracker that cannot start on the box, or a matcher that
    // refuses the view, is a setup error and writes nothing.
    let (row0, left0) = session.step(&first, initial)?;
    let left0 = left0.into_owned();
    let mut csv = CsvWriter::create(&s.csv)?;
    let mut annot = match &s.annotated {
        Some(p) => match Annotator::create(
            p,
            fps.unwrap_or(20.0),
            Size::new(view.width as i32, view.height as i32),
        ) {
            Ok(a) => Some(a),
            Err(e) => {
                csv.discard();
                return Err(e.into());
            }
        },
        None => None,
    };
    let bar = progress_bar(s.progress, s.max_frames.or(announced));
    let mut rows = Vec::new();
    let mut frame = Some(first);
    let mut stepped = Some((row0, left0));
    let result: Result<(), TrackError> = (|| {
        while let Some(f) = frame.take() {
            let index = f.index;
            let (mut row, left) = match stepped.take() {
                Some((row, left)) => (row, std::borrow::Cow::Owned(left)),
                None => session.step(&f, initial)?,
            };
            row.time_s = fps.map(|r| index as f64 / r);
            let t = Instant::now();
            csv.push(&row)?;
            if let Some(a) = annot.as_mut() {
                a.push(&left, &row, session.depth.is_metric())?;
            }
            session.timing.output += t.elapsed().as_secs_f64() * 1e3;
            verbose_row(&row);
            rows.push(row);
            bar.inc(1);
            if s.max_frames.is_some_and(|n| rows.len() >= n) {
                break;
            }
            if STOP.load(Ordering::SeqCst) {
                return Err(TrackError::invalid(
                    "interrupted",
                    format!("stopped by Ctrl-C after frame {index}"),
                ));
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
    verbose_times(&session.timing);
    let seconds = started.elapsed().as_secs_f64();
    let mut summary = session.summary(&rows, seconds, s);
    summary.frame_rate_fps = fps;
    summary.notes = notes;
    if result.is_ok() {
        summary.warnings = source.warnings();
        for w in &summary.warnings {
            eprintln!("forceps-track: warning: {w}");
        }
    }
    // Written whether or not the run failed, like the CSV: the rows computed so far.
    let tum_written = match &s.tum {
        Some(p) => {
            summary.tum = Some(p.display().to_string());
            crate::output::write_tum(p, &rows)
        }
        None => Ok(()),
    };
    let finished = csv.finish();
    // Finished whether or not the run failed: keep the frames written so far, like the CSV.
    let annot_done = annot.map_or(Ok(()), Annotator::finish);
    // The summary states the first thing that went wrong, the outputs' own failures included.
    let first_error = [&result, &finished, &annot_done, &tum_written]
        .into_iter()
        .find_map(|r| r.as_ref().err());
    if let Some(e) = first_error {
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
            tum_written.map_err(|e| partial(&rows, s, e))?;
            Ok(RunReport { summary, rows })
        }
    }
}

/// The rectifier without a calibration: the views' alignment checked on the first frame
/// and a rectification estimated when they need one, unless `--no-rectify-estimate`.
fn uncalibrated(s: &Settings, first: &StereoFrame) -> Result<Rectifier, TrackError> {
    if !s.estimate_rectification {
        return Ok(Rectifier::identity());
    }
    Rectifier::estimated_from(&first.left, &first.right, "input (first frame, no --calib)")
}

fn partial(rows: &[Row], s: &Settings, error: TrackError) -> PartialRun {
    PartialRun {
        rows: rows.len(),
        csv: s.csv.display().to_string(),
        error,
    }
}

/// What the CSV's columns mean in this run, for the summary's `notes`.
fn column_notes(s: &Settings, session: &Session<'_>, fps: Option<f64>) -> Vec<String> {
    vec![
        "forceps-track: one row per frame; box in left-view pixel edges (box_x..box_x+box_w), tip in pixel centres".into(),
        "tip_confidence: share of the window with a valid disparity times the share of the instrument's pixels on the tip's affine disparity fit (0..1)".into(),
        "point_x, point_y: the point the user chose (the first box's centre) as the tracker follows it (the tracker's box centre, pixel centres; empty when lost)".into(),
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
            format!(
                "disparity_px and depth are smoothed by an alpha-beta filter ({})",
                session.smoothing_gains()
            )
        } else {
            "disparity_px is the raw per-frame tip disparity (no smoothing)".into()
        },
    ]
}

/// `-v`: one line per frame as it is done.
fn verbose_row(row: &crate::output::Row) {
    if !stereo_cli::verbose() {
        return;
    }
    let opt = |v: Option<f64>, unit: &str| v.map_or("-".to_owned(), |x| format!("{x:.2} {unit}"));
    eprintln!(
        "frame {}: {}, tip {}, disparity {}, depth {}",
        row.frame,
        row.status.map_or("-", |s| s.as_str()),
        row.tip
            .map_or("-".to_owned(), |[u, v]| format!("({u:.1}, {v:.1})")),
        opt(row.disparity_px, "px"),
        opt(row.depth_mm, "mm"),
    );
}

/// `-v`: the time of each stage over the run.
fn verbose_times(t: &crate::output::Timing) {
    stereo_cli::verbose!(
        "forceps-track: {}",
        stereo_cli::stage_times(&[
            ("decode", t.decode / 1e3),
            ("rectify and resize", t.rectify_and_resize / 1e3),
            ("track", t.track / 1e3),
            ("disparity", t.disparity / 1e3),
            ("tip and health", t.tip_and_health / 1e3),
            ("output", t.output / 1e3),
        ])
    );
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::TrackTable;

    #[test]
    fn a_large_first_box_narrows_the_tracking_image_and_a_small_one_does_not() {
        let view = ImageSize {
            width: 1200,
            height: 750,
        };
        let t = TrackTable {
            width_px: 600,
            max_box_px: 96,
            csrt_template_px: 200.0,
        };
        // 150 px is 75 px in the 600 px image: kept.
        assert_eq!(tracking_width(view, BoxPx::new(0.0, 0.0, 150.0, 120.0), &t), 600);
        // 300 px would be 150 px there: the image narrows until it is 96.
        let w = tracking_width(view, BoxPx::new(0.0, 0.0, 300.0, 300.0), &t);
        assert_eq!(w, 384);
        assert!((300.0 * f64::from(w) / 1200.0 - 96.0).abs() < 1.0);
        // A long thin box keeps its shorter side at 16 px or more.
        let w = tracking_width(view, BoxPx::new(0.0, 0.0, 600.0, 40.0), &t);
        assert!(40.0 * f64::from(w) / 1200.0 >= 16.0 - 1e-9, "{w}");
        // 0: never.
        let off = TrackTable { max_box_px: 0, ..t };
        assert_eq!(
            tracking_width(view, BoxPx::new(0.0, 0.0, 900.0, 700.0), &off),
            600
        );
    }
}
