//! `stereo-calib calibrate`: arguments, validation, and writing the outputs once the whole
//! calibration has succeeded (every file through a temporary file and a rename).

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context as _};
use clap::builder::{OsStringValueParser, TypedValueParser};
use opencv::core::Vector;
use opencv::imgcodecs;
use stereo_cv::io::write_atomic;

use super::detect::{Board, Detector, SubPixWindow, Target};
use super::pipeline::{self, Outcome, Settings, Source};
use super::quality::Level;
use super::solve::{DistortionModel, SolveOptions};
use super::worker::Budget;
use calib_io::filestorage::Dialect;
use calib_io::{opencv_yaml, ros};
use stereo_cv::charuco::{self, Dictionary};

/// Arguments of `stereo-calib calibrate`.
#[derive(clap::Args, Debug)]
#[command(
    about = "Calibrate a stereo rig from chessboard views",
    after_help = "Examples:\n  stereo-calib --left 'calib/left*.jpg' --right 'calib/right*.jpg' --board 9x6 --square-mm 24.23 -o calib.toml --report report.json --preview preview/\n  stereo-calib --sbs-video scope.mp4 --layout configs/scope.toml --every 15 --board 9x6 --square-mm 5 -o calib.toml"
)]
pub struct CalibrateArgs {
    #[command(flatten)]
    pub input: Box<InputArgs>,
    /// Chessboard inner corners, COLSxROWS (a board of 10x7 squares has 9x6 inner corners);
    /// for circle grids, circles per row x rows.
    #[arg(long)]
    pub board: String,
    /// Side of one chessboard square in millimetres (no default: measure it); for circle
    /// grids the spacing s (see --target).
    #[arg(long)]
    pub square_mm: f64,
    /// Calibration target: chessboard, circles (symmetric grid, centres s apart), acircles
    /// (OpenCV's asymmetric grid, centre (c, r) at ((2c + r mod 2) s, r s)) or charuco (a
    /// chessboard with ArUco markers in its white squares, --board counting inner corners as
    /// for a chessboard; found when partly hidden or cut by the border), as `stereo-calib
    /// board` prints them. --detector applies to chessboards only.
    #[arg(long, value_enum, default_value_t = Target::Chessboard)]
    pub target: Target,
    /// ChArUco: the ArUco dictionary of the markers, OpenCV's name (DICT_5X5_100, or
    /// 5x5_100; DICT_4X4_50 ... DICT_7X7_1000, DICT_ARUCO_ORIGINAL).
    #[arg(long, default_value_t = Dictionary::DEFAULT, value_parser = str::parse::<Dictionary>)]
    pub dict: Dictionary,
    /// ChArUco: marker side as a fraction of the square side (OpenCV's markerLength /
    /// squareLength).
    #[arg(long, default_value_t = charuco::DEFAULT_MARKER_RATIO)]
    pub marker_ratio: f64,
    /// Circle grids: the printed circles' diameter in millimetres, which the centroid
    /// correction needs (default: what `stereo-calib board` prints, 0.4 s for circles, 0.8 s
    /// for acircles).
    #[arg(long)]
    pub circle_diameter_mm: Option<f64>,
    /// Circle grids: use the blob centroids as they are, without correcting their
    /// perspective bias (focal lengths come out ~0.1 % off on rendered sets).
    #[arg(long)]
    pub no_centroid_correction: bool,
    /// Corner detector: auto (classic, SB as fallback), classic, or sb.
    #[arg(long, value_enum, default_value_t = Detector::Auto)]
    pub detector: Detector,
    /// cornerSubPix window half-size in pixels; 0 = a quarter of the corner spacing (2..11).
    #[arg(long, default_value_t = 0)]
    pub subpix_window: u32,
    /// stereoRectify alpha: 0 keeps only valid pixels, 1 keeps all, -1 lets OpenCV choose.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub alpha: f64,
    /// Fewest usable pairs to calibrate from (never dropped below by the outlier rule).
    #[arg(long, default_value_t = 5)]
    pub min_pairs: usize,
    /// Use every detected pair: no outlier rejection.
    #[arg(long)]
    pub keep_outliers: bool,
    /// Keep the intrinsics at the per-camera fits in the stereo step (OpenCV's stereo_calib
    /// sample). By default they are refined jointly with the rig, which recovers the rig
    /// rotation about 3x more accurately on rendered sets with known truth.
    #[arg(long)]
    pub fix_intrinsics: bool,
    /// Distortion coefficients to estimate: radtan5 (k1 k2 p1 p2 k3), radtan4 (k3 = 0),
    /// rational8 (wide-angle lenses).
    #[arg(long, value_enum, default_value_t = DistortionModel::Radtan5)]
    pub distortion: DistortionModel,
    #[command(flatten)]
    pub output: Box<OutputArgs>,
    /// How many pairs get corner and rectified previews.
    #[arg(long, default_value_t = 3)]
    pub preview_pairs: usize,
    /// Detection threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Time budget of each detection attempt on one image, seconds (0: no budget, detect in
    /// this process). A board running out of the view can keep findChessboardCorners busy
    /// for minutes; an attempt over budget is stopped and the view's rejection says so.
    #[arg(long, default_value_t = 5.0)]
    pub detect_budget_s: f64,
    /// Exit with code 2 when the verdict is "poor" (outputs are still written).
    #[arg(long)]
    pub strict: bool,
    /// Write the outputs even when the fit is meaningless (stereo RMS above
    /// 3 px, usually a wrong --board), or into the folder of the input images, a stereo-synth
    /// set or another tool's output folder; by default those are errors and nothing is
    /// written. An input file itself is never replaced.
    #[arg(long)]
    pub force: bool,
}

/// clap's parser for `--left`, `--right` and `--sbs` (glob patterns or folders): UTF-8, or
/// refused naming the argument ("invalid value ... for '--left <LEFT>': the path is not valid
/// UTF-8; ...").
fn glob_pattern() -> impl TypedValueParser<Value = String> {
    OsStringValueParser::new().try_map(stereo_cv::files::utf8_input)
}

/// [`glob_pattern`] for `--sbs-video`: OpenCV opens a video by a UTF-8 name only.
fn video_path() -> impl TypedValueParser<Value = PathBuf> {
    OsStringValueParser::new().try_map(stereo_cv::files::utf8_input_path)
}

/// Where the views come from (one of three forms).
#[derive(clap::Args, Debug)]
pub struct InputArgs {
    /// Left images: a glob ('DIR/left*.jpg') or a folder, paired with --right by equal names
    /// without left/right or by the number in the names; or a left video (with a right
    /// video as --right, read frame by frame in step; see --every).
    #[arg(long, requires = "right", value_parser = glob_pattern())]
    pub left: Option<String>,
    /// Right images: a glob or a folder.
    #[arg(long, requires = "left", value_parser = glob_pattern())]
    pub right: Option<String>,
    /// Side-by-side images (glob or folder), split by --layout.
    #[arg(long, requires = "layout", conflicts_with_all = ["left", "right", "sbs_video"], value_parser = glob_pattern())]
    pub sbs: Option<String>,
    /// A side-by-side video, split by --layout; see --every.
    #[arg(long, requires = "layout", conflicts_with_all = ["left", "right"], value_parser = video_path())]
    pub sbs_video: Option<PathBuf>,
    /// Side-by-side layout file (TOML with [left] and [right] crop rectangles).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// A ROS 1 .bag or ROS 2 MCAP file: the image topics --left-topic and --right-topic
    /// (sensor_msgs/Image or CompressedImage), paired by header stamp; see --every.
    #[arg(long, requires_all = ["left_topic", "right_topic"], conflicts_with_all = ["left", "right", "sbs", "sbs_video"], value_parser = video_path())]
    pub bag: Option<PathBuf>,
    /// The left image topic of --bag.
    #[arg(long, requires = "bag")]
    pub left_topic: Option<String>,
    /// The right image topic of --bag.
    #[arg(long, requires = "bag")]
    pub right_topic: Option<String>,
    /// Use every N-th frame of --sbs-video, of --left/--right videos, or of --bag.
    #[arg(long, default_value_t = 1)]
    pub every: usize,
}

/// The files to write.
#[derive(clap::Args, Debug)]
pub struct OutputArgs {
    /// Native TOML calibration file to write.
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// OpenCV FileStorage YAML file to write (stereo_calib sample keys).
    #[arg(long)]
    pub opencv_yaml: Option<PathBuf>,
    /// Folder to write ROS camera_info files into (left.yaml, right.yaml).
    #[arg(long)]
    pub ros_dir: Option<PathBuf>,
    /// JSON report to write.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Folder to write preview pictures into (corners, rectified pairs, coverage maps).
    #[arg(long)]
    pub preview: Option<PathBuf>,
}

/// Step two of argument parsing: validated settings.
pub fn settings(args: &CalibrateArgs) -> anyhow::Result<Settings> {
    let (cols, rows) = Board::parse_size(&args.board).map_err(|m| anyhow::anyhow!("--board: {m}"))?;
    if !(args.square_mm.is_finite() && args.square_mm > 0.0) {
        bail!(
            "--square-mm must be a positive length in millimetres, got {}",
            args.square_mm
        );
    }
    if args.target == Target::Charuco {
        Board::charuco(cols, rows, args.square_mm, args.marker_ratio, args.dict)
            .charuco_spec()
            .check()
            .map_err(|m| anyhow::anyhow!("--board/--marker-ratio/--dict: {m}"))?;
    }
    if let Some(d) = args.circle_diameter_mm {
        let asymmetric = match args.target {
            Target::Circles => false,
            Target::Acircles => true,
            Target::Chessboard | Target::Charuco => {
                bail!("--circle-diameter-mm is for circle grids (--target circles|acircles)")
            }
        };
        let max = stereo_cv::circle_grid::max_diameter(asymmetric, args.square_mm);
        if !(d.is_finite() && d > 0.0 && d < max) {
            bail!(
                "--circle-diameter-mm must be a positive diameter in millimetres below the distance between neighbouring centres ({max:.3} mm), got {d}"
            );
        }
    }
    if !(args.alpha.is_finite() && (args.alpha == -1.0 || (0.0..=1.0).contains(&args.alpha))) {
        bail!("--alpha must be -1 or between 0 and 1, got {}", args.alpha);
    }
    let layout = || {
        args.input
            .layout
            .clone()
            .ok_or_else(|| anyhow::anyhow!("--layout is needed with --sbs and --sbs-video"))
    };
    let source = match (
        &args.input.bag,
        &args.input.left,
        &args.input.right,
        &args.input.sbs,
        &args.input.sbs_video,
    ) {
        (Some(bag), ..) => Source::Bag {
            input: stereo_cv::source::StereoInput::bag(
                bag,
                args.input.left_topic.as_deref(),
                args.input.right_topic.as_deref(),
            )?,
            every: args.input.every,
        },
        (None, Some(l), Some(r), None, None) => match stereo_cv::source::StereoInput::pair(l, r) {
            stereo_cv::source::StereoInput::Videos { left, right } => Source::Videos {
                left,
                right,
                every: args.input.every,
            },
            _ => Source::Pairs {
                left: l.clone(),
                right: r.clone(),
            },
        },
        (None, None, None, Some(p), None) => Source::SbsImages {
            pattern: p.clone(),
            layout: layout()?,
        },
        (None, None, None, None, Some(v)) => Source::SbsVideo {
            video: v.clone(),
            layout: layout()?,
            every: args.input.every,
        },
        _ => bail!(
            "give the views as --left and --right, or --sbs, or --sbs-video, or --bag (exactly one of them)"
        ),
    };
    if args.output.output.is_none()
        && args.output.opencv_yaml.is_none()
        && args.output.ros_dir.is_none()
        && args.output.report.is_none()
        && args.output.preview.is_none()
    {
        bail!("nothing to write: give -o FILE (and/or --opencv-yaml, --ros-dir, --report, --preview)");
    }
    Ok(Settings {
        source,
        board: Board {
            cols,
            rows,
            square_mm: args.square_mm,
            target: args.target,
            marker_ratio: args.marker_ratio,
            dictionary: args.dict,
            circle_diameter_mm: args.circle_diameter_mm,
        },
        detector: args.detector,
        subpix_window: if args.subpix_window == 0 {
            SubPixWindow::Auto
        } else {
            SubPixWindow::Fixed(args.subpix_window)
        },
        alpha: args.alpha,
        solve: SolveOptions {
            refine_intrinsics: !args.fix_intrinsics,
            distortion: args.distortion,
            min_pairs: args.min_pairs,
            reject_outliers: !args.keep_outliers,
            correct_centroids: !args.no_centroid_correction,
        },
        preview_pairs: if args.output.preview.is_some() {
            args.preview_pairs
        } else {
            0
        },
        threads: args.threads,
        budget: budget(args.detect_budget_s)?,
    })
}

fn budget(seconds: f64) -> anyhow::Result<Option<Budget>> {
    if !seconds.is_finite() || seconds < 0.0 {
        bail!("invalid setting --detect-budget-s: {seconds} must be a number of seconds, 0 or more (0: no budget)");
    }
    if seconds == 0.0 {
        return Ok(None);
    }
    Ok(Some(Budget::current_exe(std::time::Duration::from_secs_f64(
        seconds,
    ))?))
}

/// Render every output in memory first, then write them all; returns the files written.
pub fn write_outputs(args: &CalibrateArgs, outcome: &Outcome) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    if let Some(p) = &args.output.output {
        files.push((p.clone(), outcome.calibration.to_toml_string().into_bytes()));
    }
    if let Some(p) = &args.output.opencv_yaml {
        let text = opencv_yaml::to_string_as(&outcome.calibration, Dialect::of_path(p))
            .context("rendering the OpenCV YAML/XML")?;
        files.push((p.clone(), text.into_bytes()));
    }
    if let Some(dir) = &args.output.ros_dir {
        let [l, r] = ros::to_strings(&outcome.calibration).context("rendering the ROS camera_info files")?;
        files.push((dir.join(ros::LEFT_FILE), l.into_bytes()));
        files.push((dir.join(ros::RIGHT_FILE), r.into_bytes()));
    }
    if let Some(p) = &args.output.report {
        let json = serde_json::to_string_pretty(&outcome.report).context("serialising the report")?;
        files.push((p.clone(), json.into_bytes()));
    }
    if let Some(dir) = &args.output.preview {
        for (name, image) in &outcome.previews {
            let mut buf = Vector::<u8>::new();
            let ok = imgcodecs::imencode(".png", image, &mut buf, &Vector::new())
                .with_context(|| format!("encoding preview {name}"))?;
            if !ok {
                bail!("OpenCV could not encode preview {name}");
            }
            files.push((dir.join(name), buf.as_slice().to_vec()));
        }
    }
    let mut written = Vec::new();
    for (path, bytes) in files {
        write_atomic(&path, &bytes)?;
        written.push(path);
    }
    Ok(written)
}

/// Above this stereo RMS the fit is not a calibration but a wrong model (typically a
/// `--board` that matches a sub-pattern of the real board): refused unless `--force`.
pub const MEANINGLESS_RMS_PX: f64 = 3.0;

/// The toolkit's rule for outputs (`stereo_cv::outputs`), before any detection: no output
/// replaces an input image, video or layout; a folder output (`--ros-dir`, `--preview`) is
/// not the images' folder, a stereo-synth set or another tool's output folder unless
/// `--force`.
pub fn check_outputs(args: &CalibrateArgs) -> anyhow::Result<()> {
    use stereo_cv::outputs::{self, Input, Output, Tool};
    let mut inputs = Vec::new();
    let specs = [
        ("--left", args.input.left.as_deref()),
        ("--right", args.input.right.as_deref()),
        ("--sbs", args.input.sbs.as_deref()),
    ];
    for (arg, spec) in specs {
        if let Some(spec) = spec {
            // A spec that matches nothing is reported by the pipeline with its own message.
            for f in stereo_cv::files::expand(spec, None).unwrap_or_default() {
                inputs.push(Input::new(arg, f));
            }
            // A video given as --left/--right.
            if Path::new(spec).is_file() {
                inputs.push(Input::new(arg, spec));
            }
        }
    }
    inputs.extend(args.input.sbs_video.iter().map(|p| Input::new("--sbs-video", p)));
    inputs.extend(args.input.bag.iter().map(|p| Input::new("--bag", p)));
    inputs.extend(args.input.layout.iter().map(|p| Input::new("--layout", p)));
    let o = &args.output;
    let mut outs = Vec::new();
    outs.extend(o.output.iter().map(|p| Output::file("-o", p)));
    outs.extend(o.opencv_yaml.iter().map(|p| Output::file("--opencv-yaml", p)));
    outs.extend(o.report.iter().map(|p| Output::file("--report", p)));
    outs.extend(
        o.ros_dir
            .iter()
            .map(|p| Output::folder("--ros-dir", p, [ros::LEFT_FILE, ros::RIGHT_FILE])),
    );
    outs.extend(
        o.preview
            .iter()
            .map(|p| Output::folder("--preview", p, Vec::<PathBuf>::new())),
    );
    outputs::check_outputs(Tool::StereoCalib, &inputs, &outs, args.force)?;
    Ok(())
}

/// `-v` (on stderr): the settings used, one line per pair (used, with its RMS and the
/// detectors that found the target, or rejected, with the reason), the time of each stage.
fn verbose_report(args: &CalibrateArgs, r: &super::report::Report) {
    if !stereo_cli::verbose() {
        return;
    }
    let settings = serde_json::json!({
        "board": r.board,
        "detector": r.detector,
        "subpix_window_px": r.subpix_window_px,
        "distortion_model": r.distortion_model,
        "alpha": r.alpha,
        "min_pairs": args.min_pairs,
        "reject_outliers": !args.keep_outliers,
        "refine_intrinsics": !args.fix_intrinsics,
        "correct_centroids": !args.no_centroid_correction,
        "detect_budget_s": args.detect_budget_s,
    });
    eprintln!("stereo-calib: settings: {settings}");
    for v in &r.per_view {
        eprintln!(
            "pair {}: used, RMS left {:.3} px, right {:.3} px ({} / {})",
            v.pair, v.left_rms_px, v.right_rms_px, v.left_detector, v.right_detector
        );
    }
    for v in &r.rejected {
        eprintln!("pair {}: rejected: {}", v.pair, v.reason);
    }
    let t = &r.timing;
    eprintln!(
        "stereo-calib: {}",
        stereo_cli::stage_times(&[
            ("detection", t.detection_s),
            ("calibration", t.calibration_s),
            ("total", t.total_s),
        ])
    );
}

/// Run `stereo-calib calibrate`.
pub fn run(args: CalibrateArgs) -> anyhow::Result<ExitCode> {
    let settings = settings(&args)?;
    check_outputs(&args)?;
    let outcome = pipeline::calibrate(&settings)?;
    let r = &outcome.report;
    if r.rms_px > MEANINGLESS_RMS_PX && !args.force {
        verbose_report(&args, r);
        if !stereo_cli::quiet() {
            let _ = write!(std::io::stdout().lock(), "{}", r.summary());
        }
        bail!(
            "the calibration does not fit the corners (stereo RMS {:.2} px > {MEANINGLESS_RMS_PX} px, board found in {} of {} pairs): \
             check --board, which counts inner corners (a board of 10 x 7 squares is 9x6); nothing was written (--force writes it anyway)",
            r.rms_px,
            r.pairs_used,
            r.pairs_total
        );
    }
    let written = write_outputs(&args, &outcome)?;
    verbose_report(&args, &outcome.report);
    if !stereo_cli::quiet() {
        // A closed stdout (e.g. `| head`) must not turn into a panic: the files are written.
        let mut out = std::io::stdout().lock();
        let _ = write!(out, "{}", outcome.report.summary());
        for p in &written {
            let _ = writeln!(out, "  wrote {}", p.display());
        }
    }
    if args.strict && outcome.report.verdict.level == Level::Poor {
        return Ok(ExitCode::from(2));
    }
    Ok(ExitCode::SUCCESS)
}
