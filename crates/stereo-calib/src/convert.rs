//! `stereo-calib convert`: read a calibration in one format, write it in another.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context as _};
use camera_model::ImageSize;

use calib_io::{load_calibration_with, name_has, ros, save_calibration, Format, KittiPair, LoadOptions};

/// Arguments of `stereo-calib convert`.
#[derive(clap::Args, Debug)]
#[command(after_help = "Examples:\n  \
    stereo-calib convert --from calib.txt --to rig.toml            (KITTI -> native)\n  \
    stereo-calib convert --from rig.toml --to rig.yml              (native -> OpenCV YAML)\n  \
    stereo-calib convert --from rig.toml --to rig.xml              (native -> OpenCV XML)\n  \
    stereo-calib convert --from rig.toml --to camchain.yaml        (native -> Kalibr camchain)\n  \
    stereo-calib convert --from intrinsics.yml --from extrinsics.yml --image-size 640x480 --to rig.toml\n  \
    stereo-calib convert --from rig.toml --to ros/ --to-format ros  (left.yaml, right.yaml)\n\
    Formats: native|toml, opencv|opencv-yaml, opencv-xml, ros, kitti, middlebury, euroc, kalibr (see docs/calibration-formats.md).")]
pub struct ConvertArgs {
    /// Input file, twice for two-file formats (OpenCV intrinsics + extrinsics, ROS left +
    /// right, EuRoC cam0 + cam1), or a folder (ROS left.yaml/right.yaml, EuRoC cam0/cam1).
    #[arg(long = "from", required = true, num_args = 1)]
    pub from: Vec<PathBuf>,
    /// Output file, twice for OpenCV intrinsics + extrinsics or ROS left + right, or a
    /// folder for ROS (gets left.yaml and right.yaml).
    #[arg(long = "to", required = true, num_args = 1)]
    pub to: Vec<PathBuf>,
    /// Input format (default: detected from the file names and contents).
    #[arg(long, value_parser = parse_format)]
    pub format: Option<Format>,
    /// Output format (default: from the output name: .toml native, .yml/.yaml OpenCV, a
    /// .xml OpenCV XML, a .yaml named camchain Kalibr, a folder ROS, two names with
    /// left/right ROS).
    #[arg(long = "to-format", value_parser = parse_format)]
    pub to_format: Option<Format>,
    /// Image size WxH for inputs that have none (OpenCV's sample files, KITTI).
    #[arg(long = "image-size", value_parser = parse_size)]
    pub image_size: Option<ImageSize>,
    /// KITTI pair to import: grey (P0/P1) or colour (P2/P3).
    #[arg(long = "kitti-pair", default_value = "grey", value_parser = parse_pair)]
    pub kitti_pair: KittiPair,
    /// Write a ROS folder even when it is a stereo-synth set or another tool's output folder
    /// (an input file is never replaced).
    #[arg(long)]
    pub force: bool,
}

/// The toolkit's rule for outputs (`stereo_cv::outputs`), before reading: `--to` is never a
/// `--from` file (a folder input counts with every file in it).
fn check_outputs(args: &ConvertArgs, out_format: Format) -> anyhow::Result<()> {
    use stereo_cv::outputs::{self, Input, Output, Tool};
    let mut inputs = Vec::new();
    for p in &args.from {
        inputs.push(Input::new("--from", p));
        if p.is_dir() {
            for entry in std::fs::read_dir(p).into_iter().flatten().flatten() {
                inputs.push(Input::new("--from", entry.path()));
            }
        }
    }
    let outs: Vec<Output> = match (out_format, args.to.as_slice()) {
        (Format::Ros, [dir]) => vec![Output::folder("--to", dir, [ros::LEFT_FILE, ros::RIGHT_FILE])],
        (_, to) => to.iter().map(|p| Output::file("--to", p)).collect(),
    };
    outputs::check_outputs(Tool::StereoCalib, &inputs, &outs, args.force)?;
    Ok(())
}

fn parse_format(s: &str) -> Result<Format, String> {
    s.parse::<Format>().map_err(|e| e.to_string())
}

fn parse_pair(s: &str) -> Result<KittiPair, String> {
    s.parse()
}

/// Parse `WxH` (e.g. `640x480`).
pub fn parse_size(s: &str) -> Result<ImageSize, String> {
    let bad = || format!("'{s}': expected WIDTHxHEIGHT, e.g. 640x480");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    ImageSize::new(w, h).map_err(|e| e.to_string())
}

fn ext_of(p: &Path) -> String {
    p.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// The output format named by the output paths.
fn output_format(to: &[PathBuf]) -> anyhow::Result<Format> {
    let yaml = |p: &PathBuf| matches!(ext_of(p).as_str(), "yml" | "yaml");
    let xml = |p: &PathBuf| ext_of(p) == "xml";
    match to {
        [p] if ext_of(p) == "toml" => Ok(Format::Native),
        [p] if yaml(p) && name_has(p, "camchain") => Ok(Format::Kalibr),
        [p] if yaml(p) => Ok(Format::OpencvYaml),
        [p] if xml(p) => Ok(Format::OpencvXml),
        [p] if p.is_dir() || p.extension().is_none() => Ok(Format::Ros),
        [a, b] if yaml(a) && yaml(b) && (name_has(a, "left") || name_has(a, "right")) => Ok(Format::Ros),
        [a, b] if yaml(a) && yaml(b) => Ok(Format::OpencvYaml),
        [a, b] if xml(a) && xml(b) => Ok(Format::OpencvXml),
        _ => bail!(
            "cannot tell the output format of {}: give --to-format (native, opencv-yaml, opencv-xml, ros or kalibr)",
            to.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn list(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Run `convert`: load, write, print a one-paragraph summary.
pub fn run(args: ConvertArgs) -> anyhow::Result<ExitCode> {
    if args.from.len() > 2 || args.to.len() > 2 {
        bail!("--from and --to take at most two files each");
    }
    let in_format = match args.format {
        Some(f) => f,
        None => Format::detect(&args.from)?,
    };
    let out_format = match args.to_format {
        Some(f) => f,
        None => output_format(&args.to)?,
    };
    if !out_format.can_write() {
        bail!(
            "{} is import only: write native, opencv-yaml, opencv-xml, ros or kalibr",
            out_format.title()
        );
    }
    check_outputs(&args, out_format)?;
    let options = LoadOptions {
        image_size: args.image_size,
        kitti_pair: args.kitti_pair,
    };
    let calib = load_calibration_with(&args.from, Some(in_format), &options)
        .with_context(|| format!("reading {} calibration", in_format.title()))?;
    let stores_rectification = matches!(out_format, Format::OpencvYaml | Format::OpencvXml | Format::Ros);
    let to_save = if calib.rectification.is_none() && stores_rectification {
        stereo_cli::note!(
            "stereo-calib: note: the input has no rectification; computing it with OpenCV stereoRectify (alpha 0) for the {} output",
            out_format.title()
        );
        stereo_cv::rectify::with_rectification(&calib)
            .context("computing the rectification (stereoRectify)")?
    } else {
        calib.clone()
    };
    save_calibration(&args.to, out_format, &to_save)
        .with_context(|| format!("writing {} calibration", out_format.title()))?;
    let written = match (out_format, args.to.as_slice()) {
        (Format::Ros, [dir]) => vec![dir.join(ros::LEFT_FILE), dir.join(ros::RIGHT_FILE)],
        _ => args.to.clone(),
    };
    let rig = &calib.rig;
    let pair = if in_format == Format::Kitti {
        match args.kitti_pair {
            KittiPair::Grey => " (grey pair P0/P1)",
            KittiPair::Colour => " (colour pair P2/P3)",
        }
    } else {
        ""
    };
    if !stereo_cli::quiet() {
        println!(
            "Read {} calibration{pair} from {}: image {}, left fx {:.3} px, right fx {:.3} px, baseline {:.3} mm, rotation {:.3} deg, {}. Wrote {} to {}.",
            in_format.title(),
            list(&args.from),
            rig.left.size,
            rig.left.intrinsics.fx,
            rig.right.intrinsics.fx,
            rig.baseline_mm(),
            rig.rotation_angle_deg(),
            if calib.rectification.is_some() { "with rectification" } else { "no rectification" },
            out_format.title(),
            list(&written),
        );
    }
    Ok(ExitCode::SUCCESS)
}
