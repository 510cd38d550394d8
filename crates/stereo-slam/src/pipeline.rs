//! One run over a stereo input: frames from the toolkit's stereo source, rectified by its
//! rectifier, tracked; checks at the door name the frame that is wrong.

use std::path::PathBuf;
use std::time::Instant;

use camera_model::Calibration;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Isometry3;
use stereo_cv::rectify::Rectifier;
use stereo_cv::source::{Color, SourceOptions, StereoInput, StereoSource};

use serde::Serialize;

use crate::check::{CheckReport, DisparityCheck};
use crate::error::SlamError;
use crate::geometry::StereoCamera;
use crate::offset::{estimate_disparity_offset, OffsetEstimate};
use crate::params::{SlamParams, StereoParams};
use crate::tracker::{FrameReport, Measured, Tracker};

/// A frame measured and kept while the disparity offset is estimated, tracked afterwards.
struct Pending {
    index: usize,
    name: String,
    timestamp_s: f64,
    measured: Measured,
}

/// The correction of the disparity offset by the calibration check over the first frames.
#[derive(Debug, Clone, Serialize)]
pub struct Correction {
    /// Frames checked.
    pub frames: usize,
    /// Whether the run used it (`report.correction_px` added to the offset).
    pub applied: bool,
    pub report: CheckReport,
}

/// The depth limit of map points (baselines) and where it came from.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DepthLimit {
    pub max_baselines: f64,
    pub far_baselines: f64,
    /// The disparity noise it was computed from (px), or `None`.
    pub noise_px: Option<f64>,
    /// Whether the calibration check saw far points and found the offset right (then the
    /// floor is `checked_depth_baselines`, else `max_depth_baselines`).
    pub checked: bool,
}

impl DepthLimit {
    /// The parameters' fixed limits (`max_depth_baselines`, `far_baselines`).
    fn fixed(s: &StereoParams) -> Self {
        Self {
            max_baselines: s.max_depth_baselines,
            far_baselines: s.far_baselines,
            noise_px: None,
            checked: false,
        }
    }
}

/// The depth limit from the calibration check's report: a floor of `checked_depth_baselines`
/// when the check saw far points and found the offset right, else of `max_depth_baselines`;
/// beyond it, out to where the relative depth noise `sigma_d / d` reaches
/// `max_depth_rel_noise` (`d = f / baselines`), at most 100 baselines.
fn depth_limit(cam: &StereoCamera, check: &CheckReport, params: &SlamParams) -> DepthLimit {
    let s = &params.stereo;
    let checked = check.reason.is_none() && !check.offset_suspected;
    let floor = if checked {
        s.max_depth_baselines.max(s.checked_depth_baselines)
    } else {
        s.max_depth_baselines
    };
    let noise = check
        .noise
        .map(|n| n.sigma_px)
        .filter(|v| *v > 0.0 && s.max_depth_rel_noise > 0.0);
    if noise.is_none() && floor == s.max_depth_baselines {
        return DepthLimit {
            checked,
            ..DepthLimit::fixed(s)
        };
    }
    // Never below the floor: a noisy measurement must not cut the map short (on the KITTI
    // clip 20-24 baselines is near where tracking fails). A floor set beyond 100 stays.
    let max_baselines = noise.map_or(floor, |sigma| {
        (cam.fx_px * s.max_depth_rel_noise / sigma).clamp(floor, floor.max(100.0))
    });
    let far_baselines = if s.far_baselines >= s.max_depth_baselines {
        max_baselines
    } else {
        s.far_baselines.min(max_baselines)
    };
    DepthLimit {
        max_baselines,
        far_baselines,
        noise_px: noise,
        checked,
    }
}

/// The first frames, measured and kept until the disparity offset is checked (and
/// estimated), and what that found.
struct FirstFrames {
    pending: Vec<Pending>,
    estimate: Option<OffsetEstimate>,
    correction: Option<Correction>,
    limit: DepthLimit,
}

impl FirstFrames {
    /// Correct the disparity offset from the pending frames by the calibration check,
    /// estimate it from their motion when asked, use what is well determined, then track
    /// them.
    fn flush(
        &mut self,
        trk: &mut Tracker,
        frames: &mut Vec<FrameRecord>,
        params: &SlamParams,
    ) -> Result<(), SlamError> {
        let Self {
            pending,
            estimate,
            correction,
            limit,
        } = self;
        if pending.is_empty() {
            return Ok(());
        }
        let t0 = Instant::now();
        // The calibration check's correction first, then the motion estimate from there.
        if trk.check.is_some() {
            let doffs = trk.camera().doffs_px;
            let search = params.stereo.below_zero_search_px;
            let mut c = DisparityCheck::new(search);
            for p in pending.iter() {
                c.add_frame(&p.measured.features, &p.measured.check_px, doffs);
            }
            let r = c.report();
            if r.offset_suspected && params.stereo.below_zero_correction {
                trk.set_doffs_px(doffs + r.correction_px);
            }
            *limit = depth_limit(trk.camera(), &r, params);
            trk.set_depth_limits(limit.max_baselines, limit.far_baselines);
            *correction = Some(Correction {
                frames: pending.len(),
                applied: r.offset_suspected && params.stereo.below_zero_correction,
                report: r,
            });
        }
        if params.stereo.estimate_disparity_offset {
            let measured: Vec<Measured> = pending.iter().map(|p| p.measured.clone()).collect();
            let e = estimate_disparity_offset(trk.camera(), &measured, params)?;
            if let (true, Some(doffs)) = (e.used, e.estimate_px) {
                trk.set_doffs_px(doffs);
            }
            *estimate = Some(e);
        }
        trk.times.offset_ms += t0.elapsed().as_secs_f64() * 1000.0;
        for p in pending.drain(..) {
            let report = trk.process_measured(p.index, &p.measured)?;
            verbose_frame(&p.name, &report);
            frames.push(FrameRecord {
                name: p.name,
                timestamp_s: p.timestamp_s,
                report,
            });
        }
        Ok(())
    }
}

/// `-v`: one line per frame as it is tracked.
fn verbose_frame(name: &str, r: &crate::tracker::FrameReport) {
    stereo_cli::verbose!(
        "frame {} ({name}): {:?}, {} features, {} with depth, {} matches, {} inliers{}",
        r.index,
        r.status,
        r.features,
        r.stereo_points,
        r.matches,
        r.inliers,
        if r.keyframe { ", keyframe" } else { "" }
    );
}

/// What to run on.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub input: StereoInput,
    /// Calibration files (any format the toolkit reads; two for the two-file formats).
    pub calib: Vec<PathBuf>,
    /// Frame rate for timestamps when the names carry none, Hz (default: the video's, else 10).
    pub fps: Option<f64>,
    pub params: SlamParams,
    pub max_frames: Option<usize>,
    /// Draw a progress bar (on a terminal).
    pub progress: bool,
}

/// One frame of the run.
#[derive(Debug, Clone)]
pub struct FrameRecord {
    pub name: String,
    pub timestamp_s: f64,
    pub report: FrameReport,
}

/// The whole run.
#[derive(Debug)]
pub struct RunResult {
    pub frames: Vec<FrameRecord>,
    pub tracker: Tracker,
    pub camera: StereoCamera,
    /// Whether the input was remapped (raw, distorted or unrectified input).
    pub rectified_here: bool,
    pub read_ms: f64,
    pub rectify_ms: f64,
    pub total_s: f64,
    /// The disparity offset estimated from the first frames, when asked for.
    pub offset_estimate: Option<OffsetEstimate>,
    /// The calibration check's correction over the first frames (sparse mode).
    pub offset_correction: Option<Correction>,
    /// The depth limit of map points used.
    pub depth_limit: DepthLimit,
}

impl RunResult {
    /// Camera-to-world poses (mm), one per input frame.
    pub fn poses_mm(&self) -> Vec<Isometry3<f64>> {
        self.frames.iter().map(|f| f.report.t_world_cam).collect()
    }
}

/// The frame's name with its file, for messages.
fn frame_label(name: &str, files: Option<&(PathBuf, PathBuf)>) -> String {
    match files {
        Some((l, r)) => format!("frame {name} ({} / {})", l.display(), r.display()),
        None => format!("frame {name}"),
    }
}

/// Load the calibration for images of `size` (those of the frame `label`).
fn load_calibration(
    paths: &[PathBuf],
    size: camera_model::ImageSize,
    label: &str,
) -> Result<Calibration, SlamError> {
    let options = calib_io::LoadOptions {
        image_size: Some(size),
        ..calib_io::LoadOptions::default()
    };
    calib_io::load_calibration_with(paths, None, &options).map_err(|e| {
        let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        SlamError::input(
            format!("--calib {}", names.join(" ")),
            format!("{e} (the images are {size}, from {label})"),
        )
    })
}

/// Run the tracker over the input.
pub fn run(opts: &RunOptions) -> Result<RunResult, SlamError> {
    let start = Instant::now();
    if opts.calib.is_empty() {
        return Err(SlamError::input("--calib", "a calibration is needed (KITTI calib.txt, EuRoC sensor.yaml pair, ROS, OpenCV YAML/XML or native TOML)"));
    }
    opts.params.validate()?;
    let source_opts = SourceOptions {
        color: Color::Grey,
        frame_rate_hz: opts.fps,
        max_frames: opts.max_frames,
        read_ahead: 2,
        ..SourceOptions::default()
    };
    let mut source = StereoSource::open(&opts.input, &source_opts)?;
    let fps = source.fps().unwrap_or(10.0);
    let bar = if opts.progress {
        let b = ProgressBar::new(source.announced_len().unwrap_or(0) as u64);
        b.set_style(
            ProgressStyle::with_template("{prefix} [{bar:40}] {pos}/{len} frames {per_sec} {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        b.set_prefix("stereo-slam");
        b
    } else {
        ProgressBar::hidden()
    };
    let mut rectifier: Option<Rectifier> = None;
    let mut tracker: Option<Tracker> = None;
    let mut frames: Vec<FrameRecord> = Vec::new();
    let (mut read_ms, mut rectify_ms) = (0.0, 0.0);
    let mut previous_number: Option<(u64, String)> = None;
    let mut t_read = Instant::now();
    // While the disparity offset is checked or estimated, frames are measured and kept, then
    // tracked.
    let st = &opts.params.stereo;
    let mut estimating = st.estimate_disparity_offset
        || (st.calibration_check() && (st.below_zero_correction || st.max_depth_rel_noise > 0.0));
    let mut first = FirstFrames {
        pending: Vec::new(),
        estimate: None,
        correction: None,
        limit: DepthLimit::fixed(st),
    };
    loop {
        let next = source.next_frame();
        let frame = match next {
            Ok(Some(f)) => f,
            Ok(None) => {
                for w in source.warnings() {
                    bar.suspend(|| eprintln!("stereo-slam: warning: {w}"));
                }
                break;
            }
            Err(e) => return Err(SlamError::input(format!("frame {}", frames.len()), e.to_string())),
        };
        read_ms += t_read.elapsed().as_secs_f64() * 1000.0;
        let label = frame_label(&frame.name, frame.files.as_ref());
        // A gap in numbered frames (not nanosecond stamps) is a missing frame.
        if frame.timestamp_ns.is_none() || frame.name.len() < 16 {
            if let Ok(n) = frame.name.parse::<u64>() {
                if let Some((p, pname)) = &previous_number {
                    if n != p + 1 {
                        return Err(SlamError::input(
                            label,
                            format!(
                                "frames are missing: {pname} is followed by {} (expected consecutive numbers; {} missing)",
                                frame.name,
                                n.saturating_sub(p + 1)
                            ),
                        ));
                    }
                }
                previous_number = Some((n, frame.name.clone()));
            }
        }
        let t0 = Instant::now();
        if rectifier.is_none() {
            let size = stereo_cv::mat::mat_size(&frame.left);
            let calib = load_calibration(&opts.calib, size, &label)?;
            let r =
                Rectifier::new(&calib, size).map_err(|e| SlamError::input(label.clone(), e.to_string()))?;
            let p = r.rectification().p_left;
            let p_right = r.rectification().p_right;
            let cam = StereoCamera {
                fx_px: p[(0, 0)],
                fy_px: p[(1, 1)],
                cx_px: p[(0, 2)],
                cy_px: p[(1, 2)],
                baseline_mm: r.baseline_mm(),
                doffs_px: p_right[(0, 2)] - p[(0, 2)],
                width: size.width,
                height: size.height,
            };
            tracker = Some(Tracker::new(cam, &opts.params)?);
            rectifier = Some(r);
        }
        let (Some(rect), Some(trk)) = (rectifier.as_ref(), tracker.as_mut()) else {
            return Err(SlamError::input(label, "internal: no rectifier"));
        };
        let left = rect
            .left(&frame.left)
            .map_err(|e| SlamError::input(label.clone(), e.to_string()))?;
        let right = rect
            .right(&frame.right)
            .map_err(|e| SlamError::input(label.clone(), e.to_string()))?;
        rectify_ms += t0.elapsed().as_secs_f64() * 1000.0;
        let timestamp_s = match frame.timestamp_ns {
            Some(ns) => ns as f64 * 1e-9,
            None => frame.index as f64 / fps,
        };
        let measured = trk.measure(&left, &right)?;
        if estimating {
            first.pending.push(Pending {
                index: frame.index,
                name: frame.name.clone(),
                timestamp_s,
                measured,
            });
            if first.pending.len() >= opts.params.stereo.offset_frames {
                first.flush(trk, &mut frames, &opts.params)?;
                estimating = false;
            }
        } else {
            let report = trk.process_measured(frame.index, &measured)?;
            if report.status == crate::tracker::FrameStatus::Lost {
                bar.set_message(format!("lost at {}", frame.name));
            }
            verbose_frame(&frame.name, &report);
            frames.push(FrameRecord {
                name: frame.name.clone(),
                timestamp_s,
                report,
            });
        }
        bar.inc(1);
        t_read = Instant::now();
    }
    if let Some(trk) = tracker.as_mut() {
        first.flush(trk, &mut frames, &opts.params)?;
    }
    bar.finish_and_clear();
    let (Some(tracker), Some(rect)) = (tracker, rectifier) else {
        return Err(SlamError::input("input", "no frames were read"));
    };
    let camera = *tracker.camera();
    Ok(RunResult {
        offset_estimate: first.estimate,
        offset_correction: first.correction,
        depth_limit: first.limit,
        frames,
        tracker,
        camera,
        rectified_here: rect.remaps(),
        read_ms,
        rectify_ms,
        total_s: start.elapsed().as_secs_f64(),
    })
}
