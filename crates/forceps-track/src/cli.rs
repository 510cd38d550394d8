//! Command-line arguments, their validation into [`Settings`], and the run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::bail;
use camera_model::{CropRect, SbsLayout};
use clap::builder::{OsStringValueParser, TypedValueParser};
use clap::Parser;

use crate::geometry::BoxPx;
use crate::params::TrackParams;
use crate::pipeline::run;
use crate::settings::{DepthSource, InitialBox, Settings};
use crate::source::SourceSpec;
use crate::tracker::TrackerKind;

/// Follow the instrument in stereo laparoscope video and measure the depth of its tip.
/// clap's parser for an input that OpenCV opens by name (a video, or a folder of images read
/// through a glob): UTF-8, or refused naming the argument ("invalid value ... for '--video
/// <FILE>': the path is not valid UTF-8; ..."). Outputs and TOML inputs take any path.
fn video_path() -> impl TypedValueParser<Value = PathBuf> {
    OsStringValueParser::new().try_map(stereo_cv::files::utf8_input_path)
}

#[derive(Parser, Debug, Clone)]
#[command(name = "forceps-track", version, about, long_about = None)]
pub struct Args {
    /// Side-by-side stereo video (both views in one frame; see --layout).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["left", "right"], value_parser = video_path())]
    pub video: Option<PathBuf>,
    /// Layout TOML of the side-by-side frame: [left] and [right] tables with x, y, width, height.
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
    /// Left crop rectangle X,Y,W,H of the side-by-side frame (overrides the layout's).
    #[arg(long, value_name = "X,Y,W,H", value_parser = CropRect::parse)]
    pub left_roi: Option<CropRect>,
    /// Right crop rectangle X,Y,W,H (overrides the layout's).
    #[arg(long, value_name = "X,Y,W,H", value_parser = CropRect::parse)]
    pub right_roi: Option<CropRect>,
    /// Left video, or folder of left images (paired with --right by equal names without
    /// left/right, or by the number in the names).
    #[arg(long, value_name = "PATH", requires = "right", value_parser = video_path())]
    pub left: Option<PathBuf>,
    /// Right video, or folder of right images.
    #[arg(long, value_name = "PATH", requires = "left", value_parser = video_path())]
    pub right: Option<PathBuf>,
    /// A ROS 1 .bag or ROS 2 MCAP recording (a dVRK bag, say): the image topics --left-topic
    /// and --right-topic (sensor_msgs/Image or CompressedImage), paired by header stamp.
    #[arg(long, value_name = "FILE", requires_all = ["left_topic", "right_topic"], conflicts_with_all = ["video", "left", "right"], value_parser = video_path())]
    pub bag: Option<PathBuf>,
    /// The left image topic of --bag.
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    pub left_topic: Option<String>,
    /// The right image topic of --bag.
    #[arg(long, value_name = "TOPIC", requires = "bag")]
    pub right_topic: Option<String>,
    /// Box around the instrument's tip in left-view pixels (after the crop, rectified when
    /// --calib is given). It may reach past the view's edge (X or Y below 0, say, for a tip at
    /// the edge): the tracker gets the part inside the view, and the box's centre, which must
    /// lie in the view, stays the point the user means. Without it the box is drawn on the
    /// first frame (needs a display).
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_box, allow_hyphen_values = true)]
    pub bbox: Option<[i64; 4]>,
    /// Output CSV, one row per frame.
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// JSON summary [default: the CSV name with .json].
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// Also write the tip as a TUM trajectory (`timestamp tx ty tz qx qy qz qw`, metres, in
    /// the left camera frame; timestamp = frame / frame rate), for evo and ROS tools. Needs
    /// metric depth (--calib, or --focal-px and --baseline-mm).
    #[arg(long, value_name = "FILE")]
    pub tum: Option<PathBuf>,
    /// Depth-over-time plot PNG [default: the CSV name with .depth.png].
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Do not write the plot.
    #[arg(long, conflicts_with = "plot")]
    pub no_plot: bool,
    /// Annotated video (mp4v) of the left view with box, tip, depth and status.
    #[arg(long, value_name = "FILE")]
    pub annotated: Option<PathBuf>,
    /// Calibration of the rig (any format stereo-calib reads: native TOML, OpenCV YAML/XML,
    /// KITTI, ...; give it twice for formats with one file per camera); the views are
    /// rectified and depth is in mm.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["focal_px", "baseline_mm"])]
    pub calib: Vec<PathBuf>,
    /// Focal length of the (rectified) views, px; with --baseline-mm gives depth in mm.
    #[arg(long, value_name = "F", requires = "baseline_mm")]
    pub focal_px: Option<f64>,
    /// Baseline of the rig, mm.
    #[arg(long, value_name = "B", requires = "focal_px")]
    pub baseline_mm: Option<f64>,
    /// Without --calib, take the views as rectified without checking: by default feature
    /// matches of the first frame measure their row alignment and, when rows disagree by
    /// more than 1 px, a rectification is estimated from them (findFundamentalMat and
    /// stereoRectifyUncalibrated).
    #[arg(long)]
    pub no_rectify_estimate: bool,
    /// 2D tracker.
    #[arg(long, value_enum, default_value = "csrt")]
    pub tracker: TrackerKind,
    /// Depth-matcher parameter set (stereo-depth TOML, e.g. configs/laparoscope.toml)
    /// [default: the preset named by the tracker's parameter set: laparoscope without the
    /// median filter].
    #[arg(long, value_name = "FILE")]
    pub params: Option<PathBuf>,
    /// The tracker's parameter set: every threshold of the tip rule, the health rules, the
    /// search range and smoothing (TOML, all keys; see configs/forceps-default.toml)
    /// [default: the shipped forceps-default set].
    #[arg(long, value_name = "FILE")]
    pub track_params: Option<PathBuf>,
    /// Width of the downscaled left view the tracker runs on, px [default: track.width_px of
    /// the parameter set, 600].
    #[arg(long, value_name = "PX")]
    pub track_width: Option<u32>,
    /// Smooth the tip disparity over time (alpha-beta filter, no lag at constant speed).
    #[arg(long)]
    pub smooth: bool,
    /// Process this many frames; an input that ends before is an error.
    #[arg(long, value_name = "N")]
    pub frames: Option<usize>,
    /// Frame rate for image sequences (videos give their own).
    #[arg(long, value_name = "FPS")]
    pub fps: Option<f64>,
    /// Report the tip rule's point as is, instead of moving it by the frame-0 offset
    /// between that point and the centre of --bbox.
    #[arg(long)]
    pub no_tip_offset: bool,
    #[command(flatten)]
    pub verbosity: stereo_cli::Verbosity,
    /// Replace an existing file of a stereo-synth set (its ground truth) with an output.
    /// An input is never replaced.
    #[arg(long)]
    pub force: bool,
}

/// The toolkit's rule for outputs (`stereo_cv::outputs`), before any frame is read: no
/// output is an input (video, images, calibration, layout, parameter files), an existing
/// folder, or another output of the run.
fn check_outputs(a: &Args, s: &Settings) -> anyhow::Result<()> {
    use stereo_cv::outputs::{self, Input, Output, Tool};
    let mut inputs = Vec::new();
    let named = [
        ("--video", &a.video),
        ("--left", &a.left),
        ("--right", &a.right),
        ("--bag", &a.bag),
        ("--layout", &a.layout),
        ("--params", &a.params),
        ("--track-params", &a.track_params),
    ];
    for (arg, p) in named {
        if let Some(p) = p {
            inputs.push(Input::new(arg, p));
            if p.is_dir() {
                for entry in std::fs::read_dir(p).into_iter().flatten().flatten() {
                    inputs.push(Input::new(arg, entry.path()));
                }
            }
        }
    }
    inputs.extend(a.calib.iter().map(|p| Input::new("--calib", p)));
    let summary_arg = if a.summary.is_some() {
        "--summary"
    } else {
        "--summary (default)"
    };
    let plot_arg = if a.plot.is_some() {
        "--plot"
    } else {
        "--plot (default)"
    };
    let mut outs = vec![Output::file("-o", &s.csv), Output::file(summary_arg, &s.summary)];
    outs.extend(s.plot.iter().map(|p| Output::file(plot_arg, p)));
    outs.extend(s.tum.iter().map(|p| Output::file("--tum", p)));
    outs.extend(s.annotated.iter().map(|p| Output::file("--annotated", p)));
    outputs::check_outputs(Tool::ForcepsTrack, &inputs, &outs, a.force)?;
    Ok(())
}

fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "track".into());
    path.with_file_name(format!("{stem}{suffix}"))
}

/// Validate the arguments into settings (no frame is read yet).
pub fn settings(a: &Args) -> anyhow::Result<Settings> {
    let source = match (&a.bag, &a.video, &a.left, &a.right) {
        (Some(bag), ..) => SourceSpec::Bag(stereo_cv::source::StereoInput::bag(
            bag,
            a.left_topic.as_deref(),
            a.right_topic.as_deref(),
        )?),
        (None, Some(video), None, None) => {
            let base = match &a.layout {
                Some(p) => Some(SbsLayout::load(p)?),
                None => None,
            };
            let layout = match (base, a.left_roi, a.right_roi) {
                (_, Some(left), Some(right)) => SbsLayout { left, right },
                (Some(l), left, right) => SbsLayout { left: left.unwrap_or(l.left), right: right.unwrap_or(l.right) },
                (None, _, _) => bail!(
                    "--video needs the crop rectangles: --layout FILE (for example configs/layout-laparoscope.toml) or both --left-roi and --right-roi"
                ),
            };
            layout.check_shape().map_err(|m| anyhow::anyhow!("layout: {m}"))?;
            SourceSpec::SideBySide {
                video: video.clone(),
                layout,
            }
        }
        (None, None, Some(left), Some(right)) => {
            if a.layout.is_some() || a.left_roi.is_some() || a.right_roi.is_some() {
                bail!("--layout, --left-roi and --right-roi apply to a side-by-side --video only");
            }
            SourceSpec::Pair {
                left: left.clone(),
                right: right.clone(),
            }
        }
        _ => bail!("give the input: --video FILE (side-by-side), --left PATH --right PATH, or --bag FILE with --left-topic and --right-topic"),
    };
    let depth = match (a.calib.first(), a.focal_px, a.baseline_mm) {
        (Some(p), _, _) => DepthSource::Calibration {
            // The message already holds its cause: printed once, not as a chain.
            calibration: Box::new(
                calib_io::load_calibration(&a.calib, None).map_err(|e| anyhow::anyhow!("{e}"))?,
            ),
            path: p.clone(),
        },
        (None, Some(focal_px), Some(baseline_mm)) => DepthSource::FocalBaseline {
            focal_px,
            baseline_mm,
        },
        _ => DepthSource::None,
    };
    if a.tum.is_some() && matches!(depth, DepthSource::None) {
        bail!("--tum needs metric depth: give --calib FILE, or --focal-px and --baseline-mm");
    }

    let mut params = TrackParams::load_or_shipped(a.track_params.as_deref())?;
    if let Some(w) = a.track_width {
        // The same rule as track.width_px in the parameter set.
        if !(16..=100_000).contains(&w) {
            bail!("--track-width {w} is not allowed: the tracking image must be 16..=100000 px wide");
        }
        params.track.width_px = w;
    }
    let matcher = params.depth_params(a.params.as_deref())?;
    if let Some(f) = a.fps.filter(|f| !(f.is_finite() && *f > 0.0)) {
        bail!("--fps must be positive, got {f}");
    }
    if a.frames == Some(0) {
        bail!("--frames must be at least 1");
    }
    let initial_box = match a.bbox {
        Some([_, _, w, h]) if w <= 0 || h <= 0 => bail!("--bbox {w}x{h} is empty"),
        Some([x, y, w, h]) => InitialBox::Given(BoxPx::new(x as f64, y as f64, w as f64, h as f64)),
        None => InitialBox::Select,
    };
    Ok(Settings {
        source,
        initial_box,
        csv: a.output.clone(),
        summary: a
            .summary
            .clone()
            .unwrap_or_else(|| a.output.with_extension("json")),
        tum: a.tum.clone(),
        plot: if a.no_plot {
            None
        } else {
            Some(
                a.plot
                    .clone()
                    .unwrap_or_else(|| with_suffix(&a.output, ".depth.png")),
            )
        },
        annotated: a.annotated.clone(),
        estimate_rectification: !a.no_rectify_estimate,
        depth,
        tracker: a.tracker,
        matcher,
        params,
        smooth: a.smooth,
        max_frames: a.frames,
        fps: a.fps,
        // Under -v the per-frame lines take the bar's place.
        progress: a.verbosity.level() == stereo_cli::Level::Normal,
        tip_offset: !a.no_tip_offset,
    })
}

/// Parse, validate, run, and print a one-line result.
pub fn main_with(args: Args) -> anyhow::Result<ExitCode> {
    let s = settings(&args)?;
    check_outputs(&args, &s)?;
    if stereo_cli::verbose() {
        let origin = args
            .track_params
            .as_ref()
            .map_or_else(|| "the shipped set".to_owned(), |p| p.display().to_string());
        let depth = args.params.as_ref().map_or_else(
            || format!("[matcher] preset '{}'", s.params.matcher.preset),
            |p| p.display().to_string(),
        );
        eprintln!(
            "forceps-track: parameters ({origin}):\n{}\nforceps-track: depth matcher ({depth}):\n{}",
            toml::to_string_pretty(&s.params).unwrap_or_default().trim_end(),
            s.matcher.to_toml_string().trim_end()
        );
    }
    let report = run(&s)?;
    let m = &report.summary;
    stereo_cli::note!(
        "{} frames ({} tracked, {} suspect, {} reacquired, {} lost) at {:.1} frames/s -> {}",
        m.frames,
        m.tracked,
        m.suspect,
        m.reacquired,
        m.lost,
        m.frames_per_s,
        s.csv.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `X,Y,W,H` of `--bbox`: four integers, X and Y may be negative (a box past the view's left
/// or top edge).
fn parse_box(text: &str) -> Result<[i64; 4], String> {
    camera_model::layout::parse_xywh(text, "an integer")
}
