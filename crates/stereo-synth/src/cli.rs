//! The `stereo-synth` command line: raw clap arguments, then a validated scene (TOML file
//! from `--config` if given, overridden by flags), then the library's render + write.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args as ClapArgs, Parser, Subcommand};
use serde::de::DeserializeOwned;

use crate::chessboard::{render_chessboard, write_chessboard, ChessboardScene};
use crate::pair::{render_pair, write_pair, PairScene};
use crate::sequence::{write_sequence, SequenceScene};
use crate::video::{write_video, VideoScene};

/// Render synthetic stereo scenes with exact ground truth.
#[derive(Debug, Parser)]
#[command(name = "stereo-synth", version, propagate_version = true, about)]
pub struct Args {
    #[command(subcommand)]
    pub kind: Kind,
    #[command(flatten)]
    pub verbosity: stereo_cli::Verbosity,
}

/// Options every kind takes.
#[derive(Debug, ClapArgs)]
pub struct Common {
    /// Output folder (created if missing). A folder that holds a set already (its
    /// `scene.toml`) or another tool's outputs is refused unless --force.
    #[arg(long)]
    pub out: PathBuf,
    /// Write into --out even when it holds a set or another tool's outputs.
    #[arg(long)]
    pub force: bool,
    /// Random seed: the same seed and parameters give the same files, bit for bit.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scene parameters as a TOML file (keys as in the scene.toml a render writes); flags
    /// given on the command line override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Gaussian blur sigma, px.
    #[arg(long)]
    pub blur_px: Option<f64>,
    /// Additive Gaussian noise sigma, grey levels.
    #[arg(long)]
    pub noise_sigma: Option<f64>,
}

#[derive(Debug, Subcommand)]
pub enum Kind {
    /// A textured stereo pair with dense disparity, depth and occlusion truth.
    Pair {
        #[command(flatten)]
        common: Common,
        /// Image size WxH.
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Focal length of both cameras, px [default: 500].
        #[arg(long)]
        focal_px: Option<f64>,
        /// Baseline, mm [default: 60].
        #[arg(long)]
        baseline_mm: Option<f64>,
        /// Disparity of the far background, px [default: 5].
        #[arg(long)]
        min_disparity_px: Option<f64>,
        /// Disparity of the nearest surface, px [default: 100].
        #[arg(long)]
        max_disparity_px: Option<f64>,
        /// Number of foreground objects.
        #[arg(long)]
        objects: Option<usize>,
        /// Samples per pixel side (n x n supersampling).
        #[arg(long)]
        supersample: Option<usize>,
        /// Make some objects textureless and write textured.png.
        #[arg(long)]
        flat_regions: bool,
        /// Render a raw pair through a distorted, slightly rotated rig (no disparity.pfm).
        #[arg(long)]
        unrectified: bool,
        /// Render a raw pair through this rig (a calibration file in the native TOML format,
        /// e.g. a calibration set's truth.toml); its size, focal length and baseline are used.
        #[arg(long, value_name = "FILE")]
        rig: Option<std::path::PathBuf>,
    },

    /// A stereo chessboard calibration set (cameras and extrinsics via --config TOML).
    Chessboard {
        #[command(flatten)]
        common: Common,
        /// Inner corners per row.
        #[arg(long)]
        cols: Option<u32>,
        /// Inner corners per column.
        #[arg(long)]
        rows: Option<u32>,
        /// Square size, mm (the centre spacing of a circle grid).
        #[arg(long)]
        square_mm: Option<f64>,
        /// What is printed on the board: chessboard, circles (symmetric grid), acircles
        /// (OpenCV's asymmetric grid; --cols/--rows then count circles) or charuco (ArUco
        /// markers in the white squares; --cols/--rows count inner corners).
        #[arg(long, value_enum)]
        pattern: Option<crate::chessboard::Pattern>,
        /// ChArUco: marker side as a fraction of the square side (default 0.6).
        #[arg(long)]
        marker_ratio: Option<f64>,
        /// ChArUco: OpenCV's name of the ArUco dictionary (default DICT_5X5_100).
        #[arg(long)]
        dict: Option<String>,
        /// Share of the views (%) whose board is cut by an image border, spread over the
        /// set; the others show the whole board.
        #[arg(long)]
        cut_views_pct: Option<f64>,
        /// Number of views (stereo pairs).
        #[arg(long)]
        views: Option<usize>,
        /// Image size WxH.
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Keep views where part of the board leaves an image.
        #[arg(long)]
        keep_partial: bool,
        /// Largest board tilt, degrees.
        #[arg(long)]
        max_tilt_deg: Option<f64>,
        /// Samples per pixel side.
        #[arg(long)]
        supersample: Option<usize>,
    },
    /// A side-by-side laparoscope video of a moving forceps over tissue, with tip truth.
    Video {
        #[command(flatten)]
        common: Common,
        /// Number of frames.
        #[arg(long)]
        frames: Option<usize>,
        /// Frames per second.
        #[arg(long)]
        fps: Option<f64>,
        /// Scale of the frame, layout and focal length (0.5 renders a 1300x500 frame).
        #[arg(long)]
        scale: Option<f64>,
        /// Side-by-side layout file ([left] and [right] tables with x, y, width, height), at
        /// scale 1 (default: the forceps paper's crop table, configs/layout-laparoscope.toml).
        #[arg(long)]
        layout: Option<PathBuf>,
        /// Frame size WxH at scale 1 (default 2600x1000).
        #[arg(long, value_parser = parse_size)]
        frame_size: Option<(u32, u32)>,
        /// Largest jaw opening, degrees.
        #[arg(long)]
        max_jaw_opening_deg: Option<f64>,
        /// Samples per pixel side.
        #[arg(long)]
        supersample: Option<usize>,
        /// Instrument kind: bipolar-forceps, grasper, scissors, needle-driver, hook
        /// [default: the scene file's, else bipolar-forceps]. Nuisances (smoke, blood tint,
        /// exposure swings, highlights, motion range) are keys of the scene file's
        /// [nuisances] table (--config).
        #[arg(long, value_parser = crate::forceps::InstrumentKind::parse)]
        instrument: Option<crate::forceps::InstrumentKind>,
        /// Shaft finish: marked, bright-metal, black-coated [default: marked].
        #[arg(long, value_parser = crate::forceps::ShaftFinish::parse)]
        finish: Option<crate::forceps::ShaftFinish>,
    },
    /// A stereo sequence through a textured room, with KITTI and TUM pose files.
    Sequence {
        #[command(flatten)]
        common: Common,
        /// Number of frames.
        #[arg(long)]
        frames: Option<usize>,
        /// Image size WxH.
        #[arg(long, value_parser = parse_size)]
        size: Option<(u32, u32)>,
        /// Focal length of both cameras, px [default: 500].
        #[arg(long)]
        focal_px: Option<f64>,
        /// Baseline, mm [default: 150].
        #[arg(long)]
        baseline_mm: Option<f64>,
        /// Frame rate, Hz.
        #[arg(long)]
        fps: Option<f64>,
        /// Camera speed, mm/s.
        #[arg(long)]
        speed_mm_s: Option<f64>,
        /// Number of boxes in the room.
        #[arg(long)]
        boxes: Option<usize>,
        /// An open scene: walls this far away (mm) and no ceiling, so far points are nearly
        /// at infinity, as outdoors [default: 0, a closed room].
        #[arg(long)]
        far_walls_mm: Option<f64>,
        /// Samples per pixel side.
        #[arg(long)]
        supersample: Option<usize>,
        /// Also write depth_l/NNNNNN.pfm (Z in mm of each left pixel).
        #[arg(long)]
        depth: bool,
    },
}

/// Parse `WxH`.
pub fn parse_size(text: &str) -> Result<(u32, u32), String> {
    let (w, h) = text
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT such as 640x480, got '{text}'"))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<u32>()
            .map_err(|_| format!("expected WIDTHxHEIGHT such as 640x480, got '{text}'"))
    };
    Ok((parse(w)?, parse(h)?))
}

/// Load a scene from TOML, or the defaults.
pub fn load_config<T: DeserializeOwned + Default>(path: Option<&Path>) -> Result<T> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read scene file", path.display()))?;
    toml::from_str(&text).with_context(|| format!("{}: not a valid scene file", path.display()))
}

fn set<T>(slot: &mut T, value: Option<T>) {
    if let Some(v) = value {
        *slot = v;
    }
}

fn apply_sensor(sensor: &mut crate::render::Sensor, common: &Common) {
    set(&mut sensor.blur_px, common.blur_px);
    set(&mut sensor.noise_sigma, common.noise_sigma);
}

/// The toolkit's rule for output folders (`stereo_cv::outputs`), before any rendering:
/// `--out` never replaces an input (`--config`, `--rig`, `--layout`), and a folder holding a
/// set or another tool's outputs needs `--force`.
fn check_out(common: &Common, writes: &[&str], inputs: &[(&str, Option<&Path>)]) -> Result<()> {
    use stereo_cv::outputs::{check_outputs, Input, Output, Tool};
    let mut all: Vec<Input> = inputs
        .iter()
        .filter_map(|(arg, p)| p.map(|p| Input::new(*arg, p)))
        .collect();
    if let Some(c) = &common.config {
        all.push(Input::new("--config", c));
    }
    check_outputs(
        Tool::StereoSynth,
        &all,
        &[Output::folder("--out", &common.out, writes.iter().copied())],
        common.force,
    )?;
    Ok(())
}

/// `-v`: the scene parameters used (as the `scene.toml` the render writes).
fn verbose_scene<T: serde::Serialize>(scene: &T) {
    stereo_cli::verbose!(
        "stereo-synth: scene:\n{}",
        toml::to_string_pretty(scene).unwrap_or_default().trim_end()
    );
}

/// Run one command.
pub fn run(args: Args) -> Result<()> {
    match args.kind {
        Kind::Pair {
            common,
            size,
            focal_px,
            baseline_mm,
            min_disparity_px,
            max_disparity_px,
            objects,
            supersample,
            flat_regions,
            unrectified,
            rig,
        } => {
            let mut s: PairScene = load_config(common.config.as_deref())?;
            if let Some((w, h)) = size {
                s.width = w;
                s.height = h;
            }
            set(&mut s.focal_px, focal_px);
            set(&mut s.baseline_mm, baseline_mm);
            set(&mut s.min_disparity_px, min_disparity_px);
            set(&mut s.max_disparity_px, max_disparity_px);
            set(&mut s.objects, objects);
            set(&mut s.supersample, supersample);
            s.flat_regions |= flat_regions;
            s.unrectified |= unrectified;
            apply_sensor(&mut s.sensor, &common);
            s.check()?;
            verbose_scene(&s);
            check_out(
                &common,
                &[
                    "left.png",
                    "right.png",
                    "disparity.pfm",
                    "depth.pfm",
                    "occlusion.png",
                    "textured.png",
                    "calib.toml",
                    "scene.toml",
                ],
                &[("--rig", rig.as_deref())],
            )?;
            crate::render::ensure_dir(&common.out)?;
            let pair = match &rig {
                Some(path) => {
                    let calib = camera_model::Calibration::load(path)?;
                    crate::pair::render_pair_with_rig(&s, common.seed, &calib.rig)?
                }
                None => render_pair(&s, common.seed)?,
            };
            write_pair(&common.out, &s, &pair)?;
            stereo_cli::note!("pair written to {}", common.out.display());
        }
        Kind::Chessboard {
            common,
            cols,
            rows,
            square_mm,
            pattern,
            marker_ratio,
            dict,
            cut_views_pct,
            views,
            size,
            keep_partial,
            max_tilt_deg,
            supersample,
        } => {
            let mut s: ChessboardScene = load_config(common.config.as_deref())?;
            set(&mut s.cols, cols);
            set(&mut s.rows, rows);
            set(&mut s.square_mm, square_mm);
            set(&mut s.pattern, pattern);
            set(&mut s.marker_ratio, marker_ratio);
            set(&mut s.dictionary, dict);
            if cut_views_pct.is_some() {
                s.cut_views_pct = cut_views_pct;
            }
            set(&mut s.views, views);
            if let Some((w, h)) = size {
                s.width = w;
                s.height = h;
            }
            s.keep_partial |= keep_partial;
            set(&mut s.max_tilt_deg, max_tilt_deg);
            set(&mut s.supersample, supersample);
            apply_sensor(&mut s.sensor, &common);
            s.check()?;
            verbose_scene(&s);
            check_out(
                &common,
                &[
                    "truth.toml",
                    "truth.yml",
                    "board_poses.csv",
                    "corners.csv",
                    "scene.toml",
                ],
                &[],
            )?;
            crate::render::ensure_dir(&common.out)?;
            let set_ = render_chessboard(&s, common.seed)?;
            write_chessboard(&common.out, &set_)?;
            stereo_cli::note!(
                "{} chessboard views written to {}",
                set_.views.len(),
                common.out.display()
            );
        }
        Kind::Video {
            common,
            frames,
            fps,
            scale,
            layout,
            frame_size,
            max_jaw_opening_deg,
            supersample,
            instrument,
            finish,
        } => {
            let mut s: VideoScene = load_config(common.config.as_deref())?;
            set(&mut s.frames, frames);
            set(&mut s.fps, fps);
            set(&mut s.scale, scale);
            if let Some(path) = &layout {
                s.layout = camera_model::SbsLayout::load(path)?;
            }
            if let Some((w, h)) = frame_size {
                s.frame_width = w;
                s.frame_height = h;
            }
            set(&mut s.max_jaw_opening_deg, max_jaw_opening_deg);
            set(&mut s.supersample, supersample);
            set(&mut s.instrument, instrument);
            set(&mut s.finish, finish);
            apply_sensor(&mut s.sensor, &common);
            s.check()?;
            verbose_scene(&s);
            check_out(
                &common,
                &[
                    "video.mp4",
                    "layout.toml",
                    "calib.toml",
                    "ground_truth.csv",
                    "init_bbox.txt",
                    "scene.toml",
                    "mask",
                ],
                &[("--layout", layout.as_deref())],
            )?;
            crate::render::ensure_dir(&common.out)?;
            let truth = write_video(&common.out, &s, common.seed)?;
            stereo_cli::note!("{} frames written to {}", truth.len(), common.out.display());
        }
        Kind::Sequence {
            common,
            frames,
            size,
            focal_px,
            baseline_mm,
            fps,
            speed_mm_s,
            boxes,
            far_walls_mm,
            supersample,
            depth,
        } => {
            let mut s: SequenceScene = load_config(common.config.as_deref())?;
            set(&mut s.frames, frames);
            if let Some((w, h)) = size {
                s.width = w;
                s.height = h;
            }
            set(&mut s.focal_px, focal_px);
            set(&mut s.baseline_mm, baseline_mm);
            set(&mut s.fps, fps);
            set(&mut s.speed_mm_s, speed_mm_s);
            set(&mut s.boxes, boxes);
            set(&mut s.far_walls_mm, far_walls_mm);
            set(&mut s.supersample, supersample);
            s.write_depth |= depth;
            apply_sensor(&mut s.sensor, &common);
            s.check()?;
            verbose_scene(&s);
            check_out(
                &common,
                &[
                    "image_l",
                    "image_r",
                    "depth_l",
                    "calib.txt",
                    "poses.txt",
                    "poses_tum.txt",
                    "times.txt",
                    "calib.toml",
                    "scene.toml",
                ],
                &[],
            )?;
            crate::render::ensure_dir(&common.out)?;
            let poses = write_sequence(&common.out, &s, common.seed)?;
            stereo_cli::note!("{} frames written to {}", poses.len(), common.out.display());
        }
    }
    Ok(())
}
