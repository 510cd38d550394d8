//! The command line: arguments, then the run, then every output file.

use std::path::{Path, PathBuf};

use clap::builder::{OsStringValueParser, TypedValueParser};
use clap::Parser;
use nalgebra::Point3;
use serde::Serialize;
use stereo_cv::source::StereoInput;

use crate::error::SlamError;
use crate::metrics::{evaluate, umeyama_se3, TrajectoryErrors};
use crate::output::{
    associate, read_trajectory, to_metres, write_ply, write_trajectory, StampedPose, TrajectoryFormat,
};
use crate::params::{DepthMode, SlamParams};
use crate::pipeline::{run, RunOptions, RunResult};
use crate::plot::{write_check_plot, write_topdown, PlotPath};
use crate::tracker::{FrameStatus, LossEvent, StageTimes};

/// clap's parser for an input that may be a glob pattern or a video: UTF-8 text, or refused
/// naming the argument ("invalid value ... for '--left <LEFT>': the path is not valid UTF-8;
/// glob patterns and video names must be UTF-8 ...").
pub(crate) fn glob_pattern() -> impl TypedValueParser<Value = String> {
    OsStringValueParser::new().try_map(stereo_cv::files::utf8_input)
}

/// Stereo visual odometry and mapping: one camera-to-world pose per input frame.
#[derive(Debug, Parser)]
#[command(name = "stereo-slam", version, about)]
pub struct Args {
    /// Left images: a folder, a glob ('seq/image_l/*.png') or a video.
    #[arg(long, requires = "right", value_parser = glob_pattern())]
    pub left: Option<String>,
    /// Right images, paired with the left ones by the number in the name.
    #[arg(long, requires = "left", value_parser = glob_pattern())]
    pub right: Option<String>,
    /// A side-by-side video (or side-by-side images), cut by --layout.
    #[arg(long, conflicts_with_all = ["left", "right"], requires = "layout", value_parser = glob_pattern())]
    pub sbs: Option<String>,
    /// Layout TOML of the side-by-side input.
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// A ROS 1 .bag or ROS 2 MCAP file: the image topics --left-topic and --right-topic,
    /// paired by header stamp (the stamps are the trajectory's timestamps).
    #[arg(long, conflicts_with_all = ["left", "right", "sbs"], requires_all = ["left_topic", "right_topic"])]
    pub bag: Option<PathBuf>,
    /// The left image topic of --bag (sensor_msgs/Image or CompressedImage).
    #[arg(long, requires = "bag")]
    pub left_topic: Option<String>,
    /// The right image topic of --bag.
    #[arg(long, requires = "bag")]
    pub right_topic: Option<String>,
    /// Calibration: KITTI calib.txt, EuRoC sensor.yaml (give two), ROS, OpenCV YAML/XML or
    /// native TOML. Unrectified input is rectified.
    #[arg(long, required = true, num_args = 1..=2)]
    pub calib: Vec<PathBuf>,
    /// Trajectory output file.
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Trajectory format (TUM: timestamps; KITTI: 3x4 per line), metres.
    #[arg(long, value_enum, default_value = "tum")]
    pub format: TrajectoryFormat,
    /// Write the keyframe map points as PLY (mm).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Write a top-down picture of the map and the trajectory (PNG).
    #[arg(long)]
    pub topdown: Option<PathBuf>,
    /// Ground-truth poses (KITTI or TUM): ATE, RPE and a plot of both paths.
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Plot of the estimated and true paths (default: trajectory_vs_gt.png next to -o).
    #[arg(long, requires = "gt")]
    pub gt_plot: Option<PathBuf>,
    /// Summary JSON (default: summary.json next to -o).
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Frame rate for TUM timestamps when file names carry none, Hz (default: the video's, else 10).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Parameter file (TOML; see configs/slam-default.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Depth at key points: sparse (row matching, default) or sgbm (dense map sampled).
    #[arg(long, value_parser = ["sparse", "sgbm"])]
    pub depth: Option<String>,
    /// Features per frame (overrides the config).
    #[arg(long)]
    pub features: Option<usize>,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    #[command(flatten)]
    pub verbosity: stereo_cli::Verbosity,
}

/// Version of `summary.json`'s layout.
pub const SUMMARY_SCHEMA: u32 = 1;

/// What `summary.json` holds.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Always `stereo-slam`.
    pub tool: &'static str,
    pub version: &'static str,
    /// [`SUMMARY_SCHEMA`].
    pub schema: u32,
    pub frames: usize,
    pub keyframes: usize,
    pub map_points: usize,
    pub depth_mode: DepthMode,
    pub features_per_frame: usize,
    pub camera: CameraSummary,
    /// Frames whose pose is the constant-velocity bridge (tracking lost).
    pub frames_lost: Vec<usize>,
    /// Runs of lost frames and how each ended.
    pub loss_events: Vec<LossEvent>,
    pub frames_recovered: usize,
    pub status_per_frame: Vec<FrameStatus>,
    pub inliers_per_frame: Vec<usize>,
    pub matches_per_frame: Vec<usize>,
    pub stereo_points_per_frame: Vec<usize>,
    pub time_ms: TimeSummary,
    pub frames_per_s: f64,
    /// The disparity offset estimated from the first frames (`estimate_disparity_offset`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disparity_offset_estimate: Option<crate::offset::OffsetEstimate>,
    /// The calibration check from disparities below zero over the whole run, with the
    /// offset used (sparse mode; `crate::check`).
    pub disparity_check: Option<crate::check::CheckReport>,
    /// Its correction of the offset from the first frames (`below_zero_correction`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub below_zero_correction: Option<crate::pipeline::Correction>,
    /// The depth limit of map points used (from the measured disparity noise, or
    /// `max_depth_baselines`).
    pub depth_limit: crate::pipeline::DepthLimit,
    /// The check's picture, written when it finds the offset wrong.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disparity_check_png: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_truth: Option<TrajectoryErrors>,
    pub params: SlamParams,
}

impl Summary {
    /// The calibration check that finds the offset wrong, if one does, and whether the run
    /// used its correction: the first frames' when it was used, else the whole run's.
    pub fn speaking_check(&self) -> Option<(&crate::check::CheckReport, bool)> {
        match (&self.below_zero_correction, &self.disparity_check) {
            (Some(c), _) if c.applied => Some((&c.report, true)),
            (_, Some(r)) if r.offset_suspected => Some((r, false)),
            _ => None,
        }
    }
}

#[derive(Debug, Serialize)]
pub struct CameraSummary {
    pub width: u32,
    pub height: u32,
    pub focal_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    pub baseline_mm: f64,
    /// The disparity offset used: `Z = f B / (d + doffs_px)`, the calibration's
    /// `cx_right - cx_left` plus `stereo.disparity_offset_px`.
    pub doffs_px: f64,
    /// True when the input was remapped (it was not rectified).
    pub rectified_by_stereo_slam: bool,
}

/// Total time of each stage over the run.
#[derive(Debug, Serialize)]
pub struct TimeSummary {
    pub read_ms: f64,
    pub rectify_ms: f64,
    #[serde(flatten)]
    pub stages: StageTimes,
    pub total_ms: f64,
    pub per_frame_ms: f64,
}

/// Build the run options from the arguments.
pub fn options(args: &Args) -> Result<RunOptions, SlamError> {
    let mut params = match &args.config {
        Some(p) => SlamParams::load(p)?,
        None => SlamParams::default(),
    };
    if let Some(d) = &args.depth {
        params.stereo.mode = if d == "sgbm" {
            DepthMode::Sgbm
        } else {
            DepthMode::Sparse
        };
    }
    if let Some(n) = args.features {
        params.features = n;
    }
    params.validate()?;
    let input = match (&args.left, &args.right, &args.sbs, &args.bag) {
        (.., Some(bag)) => StereoInput::bag(bag, args.left_topic.as_deref(), args.right_topic.as_deref())
            .map_err(|e| SlamError::input("--bag", e.to_string()))?,
        (Some(l), Some(r), None, None) => StereoInput::pair(l, r),
        (None, None, Some(s), None) => {
            let layout_path = args
                .layout
                .as_ref()
                .ok_or_else(|| SlamError::input("--sbs", "needs --layout FILE"))?;
            let layout = camera_model::SbsLayout::load(layout_path).map_err(|e| {
                SlamError::input(format!("--layout {}", layout_path.display()), e.to_string())
            })?;
            StereoInput::SideBySide {
                input: s.clone(),
                layout,
            }
        }
        _ => {
            return Err(SlamError::input(
                "input",
                "give --left and --right, or --sbs with --layout",
            ))
        }
    };
    Ok(RunOptions {
        input,
        calib: args.calib.clone(),
        fps: args.fps,
        params,
        max_frames: args.max_frames,
        // Under -v the per-frame lines take the bar's place.
        progress: args.verbosity.level() == stereo_cli::Level::Normal,
    })
}

fn sibling(output: &Path, name: &str) -> PathBuf {
    output
        .parent()
        .map(|p| p.join(name))
        .unwrap_or_else(|| PathBuf::from(name))
}

/// Run and write every output; returns the summary.
pub fn run_args(args: &Args) -> Result<Summary, SlamError> {
    let opts = options(args)?;
    // Output folders first, so a long run does not end in an unwritable folder.
    for p in [
        Some(&args.output),
        args.map.as_ref(),
        args.topdown.as_ref(),
        args.gt_plot.as_ref(),
        args.summary.as_ref(),
    ]
    .into_iter()
    .flatten()
    {
        ensure_parent(p)?;
    }
    stereo_cli::verbose!(
        "stereo-slam: parameters ({}):\n{}",
        args.config
            .as_ref()
            .map_or_else(|| "the defaults".to_owned(), |p| p.display().to_string()),
        toml::to_string_pretty(&opts.params)
            .unwrap_or_default()
            .trim_end()
    );
    let result = run(&opts)?;
    write_outputs(args, &opts, &result)
}

/// Create the folder an output file goes to.
fn ensure_parent(path: &Path) -> Result<(), SlamError> {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => std::fs::create_dir_all(p)
            .map_err(|e| SlamError::file(p, format!("cannot create the output folder: {e}"))),
        _ => Ok(()),
    }
}

/// Write the trajectory, map, pictures and summary of a run.
pub fn write_outputs(args: &Args, opts: &RunOptions, result: &RunResult) -> Result<Summary, SlamError> {
    let poses: Vec<StampedPose> = result
        .frames
        .iter()
        .map(|f| StampedPose {
            timestamp_s: Some(f.timestamp_s),
            t_world_cam_m: to_metres(&f.report.t_world_cam),
        })
        .collect();
    write_trajectory(&args.output, &poses, args.format)?;
    let map_points: Vec<Point3<f64>> = result
        .tracker
        .map
        .good_points()
        .map(|p| p.position_world_mm)
        .collect();
    if let Some(p) = &args.map {
        write_ply(p, &map_points)?;
    }
    let path_mm: Vec<Point3<f64>> = result
        .frames
        .iter()
        .map(|f| Point3::from(f.report.t_world_cam.translation.vector))
        .collect();
    if let Some(p) = &args.topdown {
        write_topdown(
            p,
            &map_points,
            &[PlotPath {
                points_mm: &path_mm,
                colour: (30, 30, 220),
                label: "estimated trajectory (left camera)",
            }],
            &format!(
                "stereo-slam: {} frames, {} map points",
                result.frames.len(),
                map_points.len()
            ),
        )?;
    }
    let ground_truth = match &args.gt {
        Some(gt_path) => {
            let gt = read_trajectory(gt_path)?;
            let indices: Vec<usize> = result.frames.iter().map(|f| f.report.index).collect();
            let (est, truth) = associate(&poses, &indices, &gt, gt_path, 0.02)?;
            let errors = evaluate(&est, &truth);
            let plot = args
                .gt_plot
                .clone()
                .unwrap_or_else(|| sibling(&args.output, "trajectory_vs_gt.png"));
            let pe: Vec<Point3<f64>> = est.iter().map(|p| Point3::from(p.translation.vector)).collect();
            let pg: Vec<Point3<f64>> = truth.iter().map(|p| Point3::from(p.translation.vector)).collect();
            let align = umeyama_se3(&pe, &pg);
            let aligned_mm: Vec<Point3<f64>> = pe
                .iter()
                .map(|p| Point3::from((align * p).coords * 1000.0))
                .collect();
            let truth_mm: Vec<Point3<f64>> = pg.iter().map(|p| Point3::from(p.coords * 1000.0)).collect();
            write_topdown(
                &plot,
                &[],
                &[
                    PlotPath {
                        points_mm: &truth_mm,
                        colour: (200, 120, 20),
                        label: "ground truth",
                    },
                    PlotPath {
                        points_mm: &aligned_mm,
                        colour: (30, 30, 220),
                        label: "estimate (SE(3)-aligned)",
                    },
                ],
                &format!(
                    "ATE RMSE {:.3} m ({:.2} % of {:.1} m), drift {:.2} %",
                    errors.ate_rmse_m, errors.ate_pct_of_path, errors.path_length_m, errors.drift_trans_pct
                ),
            )?;
            Some(errors)
        }
        None => None,
    };
    let mut summary = summarise(opts, result, ground_truth);
    if let Some((r, _)) = summary.speaking_check() {
        let png = sibling(&args.output, "disparity_check.png");
        write_check_plot(
            &png,
            r,
            "stereo-slam: calibration check (far key points below zero disparity)",
        )?;
        summary.disparity_check_png = Some(png);
    }
    let summary_path = args
        .summary
        .clone()
        .unwrap_or_else(|| sibling(&args.output, "summary.json"));
    let json =
        serde_json::to_string_pretty(&summary).map_err(|e| SlamError::file(&summary_path, e.to_string()))?;
    stereo_cv::io::write_atomic(&summary_path, json.as_bytes())?;
    Ok(summary)
}

/// The summary of a run.
pub fn summarise(opts: &RunOptions, result: &RunResult, ground_truth: Option<TrajectoryErrors>) -> Summary {
    let frames = result.frames.len();
    let t = &result.tracker;
    let total_ms = result.total_s * 1000.0;
    let c = &result.camera;
    Summary {
        tool: "stereo-slam",
        version: env!("CARGO_PKG_VERSION"),
        schema: SUMMARY_SCHEMA,
        frames,
        keyframes: t.map.keyframes.len(),
        map_points: t.map.good_points().count(),
        depth_mode: opts.params.stereo.mode,
        features_per_frame: opts.params.features,
        camera: CameraSummary {
            width: c.width,
            height: c.height,
            focal_px: c.fx_px,
            cx_px: c.cx_px,
            cy_px: c.cy_px,
            baseline_mm: c.baseline_mm,
            doffs_px: c.doffs_px,
            rectified_by_stereo_slam: result.rectified_here,
        },
        frames_lost: result
            .frames
            .iter()
            .filter(|f| f.report.status == FrameStatus::Lost)
            .map(|f| f.report.index)
            .collect(),
        loss_events: t.events.clone(),
        frames_recovered: t.events.iter().filter(|e| e.recovered_at.is_some()).count(),
        status_per_frame: result.frames.iter().map(|f| f.report.status).collect(),
        inliers_per_frame: result.frames.iter().map(|f| f.report.inliers).collect(),
        matches_per_frame: result.frames.iter().map(|f| f.report.matches).collect(),
        stereo_points_per_frame: result.frames.iter().map(|f| f.report.stereo_points).collect(),
        time_ms: TimeSummary {
            read_ms: result.read_ms,
            rectify_ms: result.rectify_ms,
            stages: t.times.clone(),
            total_ms,
            per_frame_ms: if frames > 0 { total_ms / frames as f64 } else { 0.0 },
        },
        frames_per_s: if result.total_s > 0.0 {
            frames as f64 / result.total_s
        } else {
            0.0
        },
        disparity_offset_estimate: result.offset_estimate.clone(),
        disparity_check: result.tracker.check.as_ref().map(|c| c.report()),
        below_zero_correction: result.offset_correction.clone(),
        depth_limit: result.depth_limit,
        disparity_check_png: None,
        ground_truth,
        params: opts.params.clone(),
    }
}
