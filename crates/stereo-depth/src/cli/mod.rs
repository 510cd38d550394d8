//! The `stereo-depth` command line: `compute` (the default), `eval` and `tune`.

mod compute;
mod eval;
pub mod inputs;
mod merge;
mod tune;

use std::path::PathBuf;

use clap::builder::{OsStringValueParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};

pub use compute::run as run_compute;
pub use eval::run as run_eval;
pub use merge::{run as run_merge, MergeArgs};
pub use tune::{run as run_tune, TuneArgs};

#[derive(Parser, Debug)]
#[command(
    name = "stereo-depth",
    version,
    propagate_version = true,
    about = "Disparity, depth and point clouds from stereo pairs (SGBM/BM with post-processing), and their evaluation"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    #[command(flatten)]
    pub verbosity: stereo_cli::Verbosity,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Disparity and depth maps of one pair, a batch, or side-by-side frames (the default).
    Compute(Box<ComputeArgs>),
    /// Compare a disparity map with ground truth; prints JSON.
    Eval(EvalArgs),
    /// Find matcher parameters: a window with a trackbar per parameter, or `--auto`.
    Tune(Box<TuneArgs>),
    /// Join the summaries of a batch run in shards (`--shard K/N`) into summary.csv/json.
    Merge(MergeArgs),
}

/// Subcommand names (and help flags) that must not get `compute` inserted before them.
pub const SUBCOMMANDS: &[&str] = &[
    "compute",
    "eval",
    "tune",
    "merge",
    "help",
    "-h",
    "--help",
    "-V",
    "--version",
];

/// clap's parser for an input that may be a glob pattern or a video: UTF-8 text, or refused
/// naming the argument ("invalid value ... for '--left <LEFT>': the path is not valid UTF-8;
/// glob patterns and video names must be UTF-8 ...").
pub(crate) fn glob_pattern() -> impl TypedValueParser<Value = String> {
    OsStringValueParser::new().try_map(stereo_cv::files::utf8_input)
}

/// [`glob_pattern`] for an input held as a path (an image or a video).
pub(crate) fn video_path() -> impl TypedValueParser<Value = PathBuf> {
    OsStringValueParser::new().try_map(stereo_cv::files::utf8_input_path)
}

#[derive(Args, Debug, Clone)]
pub struct ComputeArgs {
    /// Left image: a file, a folder of images or a glob (a batch is paired by equal names
    /// without left/right, or by the number in the names); or a left video, with a right
    /// video as --right (read in step, one output folder per frame).
    #[arg(long, requires = "right", conflicts_with = "sbs", value_parser = glob_pattern())]
    pub left: Option<String>,
    /// Right image(s), as for --left.
    #[arg(long, requires = "left", value_parser = glob_pattern())]
    pub right: Option<String>,
    /// Side-by-side image or video; needs --layout.
    #[arg(long, requires = "layout", value_parser = video_path())]
    pub sbs: Option<PathBuf>,
    /// Side-by-side layout TOML ([left] and [right] crop tables).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// A ROS 1 .bag or ROS 2 MCAP file: the image topics --left-topic and --right-topic
    /// (sensor_msgs/Image or CompressedImage), paired by header stamp; outputs per frame.
    #[arg(long, requires_all = ["left_topic", "right_topic"], conflicts_with_all = ["left", "sbs"], value_parser = video_path())]
    pub bag: Option<PathBuf>,
    /// The left image topic of --bag.
    #[arg(long, requires = "bag")]
    pub left_topic: Option<String>,
    /// The right image topic of --bag.
    #[arg(long, requires = "bag")]
    pub right_topic: Option<String>,
    /// Calibration file(s) in any supported format (two for two-file formats); the pair is
    /// rectified first unless --rectified is given.
    #[arg(long, num_args = 1..=2)]
    pub calib: Vec<PathBuf>,
    /// Format of --calib (native, opencv-yaml, ros, kitti, middlebury, euroc); detected when left out.
    #[arg(long)]
    pub calib_format: Option<String>,
    /// Which pair of a KITTI calib.txt: grey (P0/P1, default) or colour (P2/P3).
    #[arg(long, default_value = "grey")]
    pub kitti_pair: String,
    /// The pair is already rectified (focal length and baseline from --calib or the flags below).
    #[arg(long)]
    pub rectified: bool,
    /// Focal length of the rectified pair, px (with --rectified and no --calib).
    #[arg(long, requires = "baseline_mm")]
    pub focal_px: Option<f64>,
    /// Baseline of the rectified pair, mm (with --rectified and no --calib).
    #[arg(long, requires = "focal_px")]
    pub baseline_mm: Option<f64>,
    /// stereoRectify alpha when rectifying: 0 keeps valid pixels only, 1 keeps all.
    #[arg(long, default_value_t = 0.0)]
    pub alpha: f64,
    /// Parameter file (TOML, see configs/).
    #[arg(long, conflicts_with = "preset")]
    pub params: Option<PathBuf>,
    /// A shipped preset: default, fast, kitti, middlebury, laparoscope, plain-sgbm.
    #[arg(long)]
    pub preset: Option<String>,
    /// Override matcher.num_disparities (a positive multiple of 16).
    #[arg(long)]
    pub num_disparities: Option<i32>,
    /// Override matcher.min_disparity.
    #[arg(long, allow_hyphen_values = true)]
    pub min_disparity: Option<i32>,
    /// Override matcher.block_size (odd).
    #[arg(long)]
    pub block_size: Option<i32>,
    /// Override any key: --set post.median_size=3 (repeatable; values in TOML syntax).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output folder (per pair; a batch gets one sub-folder per left image). Never the
    /// folder of an input, a stereo-synth set or another tool's output folder (unless --force).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
    /// Write into -o even when it is the inputs' folder, a stereo-synth set or another tool's
    /// output folder (an input file itself is never replaced).
    #[arg(long)]
    pub force: bool,
    /// Also write cloud.ply (needs depth: --calib, or --focal-px and --baseline-mm).
    #[arg(long)]
    pub ply: bool,
    /// Write cloud.ply organised: one vertex per pixel in row order (width x height, as PCL's
    /// obj_info num_cols/num_rows), NaN where there is no depth. Implies --ply.
    #[arg(long)]
    pub organised: bool,
    /// Drop pixels deeper than this, mm (near-zero disparities give depths far beyond the
    /// scene): they become invalid in every output. Needs depth.
    #[arg(long)]
    pub max_depth_mm: Option<f64>,
    /// Also write the rectified views (rectified_left.png, rectified_right.png) of each pair.
    #[arg(long)]
    pub rectified_out: bool,
    /// Worker threads for a batch (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Process a batch one pair after the other (OpenCV keeps its own threads).
    #[arg(long)]
    pub sequential: bool,
    /// Stop a side-by-side video after this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Process only shard K of N of a batch (1 <= K <= N): the K-th of N equal contiguous
    /// blocks of the pairs sorted by name, so that N jobs (a Slurm array, GNU parallel)
    /// cover the batch exactly once. Summaries go to summary-K-of-N.*; `stereo-depth merge`
    /// joins them.
    #[arg(long, value_parser = parse_shard)]
    pub shard: Option<Shard>,
}

/// `--shard K/N`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The part of `len` sorted items this shard takes: `[(K-1) len / N, K len / N)`.
    pub fn range(&self, len: usize) -> std::ops::Range<usize> {
        ((self.index - 1) * len / self.count)..(self.index * len / self.count)
    }

    /// The stem of this shard's summary files, `summary-K-of-N`.
    pub fn summary_stem(&self) -> String {
        format!("summary-{}-of-{}", self.index, self.count)
    }
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| format!("expected K/N (shard K of N, e.g. 3/8), got '{text}'"))?;
    let (k, n) = (
        k.trim()
            .parse::<usize>()
            .map_err(|_| format!("K in '{text}' is not a whole number"))?,
        n.trim()
            .parse::<usize>()
            .map_err(|_| format!("N in '{text}' is not a whole number"))?,
    );
    if n == 0 || k == 0 || k > n {
        return Err(format!(
            "'{text}': shards are numbered 1 to N (1 <= K <= N, N >= 1)"
        ));
    }
    Ok(Shard { index: k, count: n })
}

#[derive(Args, Debug, Clone)]
pub struct EvalArgs {
    /// Estimated disparity: PFM (px), 16-bit PNG (/256) or 8-bit PNG (/4).
    #[arg(long)]
    pub disparity: PathBuf,
    /// Ground truth: PFM, 8-bit PNG (x4, Middlebury 2003) or 16-bit PNG (x256, KITTI).
    #[arg(long)]
    pub gt: PathBuf,
    /// Divide ground-truth PNG values by this (default: 4 for 8-bit, 256 for 16-bit).
    #[arg(long)]
    pub gt_scale: Option<f64>,
    /// Divide estimate PNG values by this (default as for --gt-scale).
    #[arg(long)]
    pub disparity_scale: Option<f64>,
    /// A pixel is bad when |d - gt| exceeds this, px.
    #[arg(long, default_value_t = 1.0)]
    pub max_error: f64,
    /// ... and also exceeds this fraction of gt (KITTI D1: --max-error 3 --relative 0.05).
    #[arg(long)]
    pub relative: Option<f64>,
}

/// Parse the process arguments, inserting `compute` when no subcommand is named.
pub fn parse() -> Cli {
    Cli::parse_from(stereo_cli::with_default_subcommand(
        std::env::args_os().collect(),
        SUBCOMMANDS,
        "compute",
    ))
}
