//! Calibration files, shared by every tool: the native TOML format (from `camera-model`),
//! OpenCV FileStorage YAML and XML, ROS `camera_info`, KITTI, Middlebury 2014, EuRoC
//! `sensor.yaml` pairs and Kalibr `camchain.yaml`. Every format, its keys, units and conversion rules are described in
//! `docs/calibration-formats.md`. This crate is pure Rust: it does not link OpenCV.
//!
//! Tools read their `--calib FILE` through [`load_calibration`]; exports go through
//! [`save_calibration`], [`opencv_yaml::write`] and [`ros::write_dir`]. Formats that store
//! a rectification (OpenCV, ROS) need one to write: a calibration without one is first
//! completed by the caller (`stereo_cv::rectify::with_rectification` computes OpenCV's
//! `stereoRectify`); the writers refuse rather than guess.
//!
//! # Conventions
//! See `docs/conventions.md`. Whatever a file's units (ROS and KITTI metres, EuRoC metres,
//! Middlebury millimetres), the loaded [`Calibration`] is in millimetres, with
//! `r_right_left`/`t_right_left_mm` mapping left-camera points into the right camera frame
//! (OpenCV's `R`, `T`); each module says how its file's quantities are converted.

pub mod atomic;
mod detect;
mod error;
pub mod euroc;
pub mod filestorage;
pub mod kalibr;
pub mod kitti;
pub mod middlebury;
pub mod opencv_yaml;
pub mod rectified;
pub mod ros;
mod xml;
mod yaml;

use std::path::{Path, PathBuf};

use camera_model::{Calibration, ImageSize};

pub use atomic::write_atomic;
pub use error::FormatError;
pub use kitti::KittiPair;

/// A calibration file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The toolkit's own TOML (`camera_model::Calibration`).
    Native,
    /// OpenCV FileStorage YAML with the `stereo_calib` sample's keys (one or two files).
    OpencvYaml,
    /// OpenCV FileStorage XML with the same keys (one or two files).
    OpencvXml,
    /// ROS `camera_info` YAML, one file per camera (or a folder with left.yaml, right.yaml).
    Ros,
    /// KITTI `calib.txt` (import only).
    Kitti,
    /// Middlebury 2014 `calib.txt` (import only).
    Middlebury,
    /// EuRoC MAV / Kalibr `sensor.yaml` pair (import only).
    Euroc,
    /// Kalibr `camchain.yaml` (`cam0`, `cam1` with `T_cn_cnm1`).
    Kalibr,
}

impl Format {
    /// Every format, in the order of the docs.
    pub const ALL: [Format; 8] = [
        Format::Native,
        Format::OpencvYaml,
        Format::OpencvXml,
        Format::Ros,
        Format::Kitti,
        Format::Middlebury,
        Format::Euroc,
        Format::Kalibr,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Format::Native => "native",
            Format::OpencvYaml => "opencv-yaml",
            Format::OpencvXml => "opencv-xml",
            Format::Ros => "ros",
            Format::Kitti => "kitti",
            Format::Middlebury => "middlebury",
            Format::Euroc => "euroc",
            Format::Kalibr => "kalibr",
        }
    }

    /// A human name for messages.
    pub fn title(self) -> &'static str {
        match self {
            Format::Native => "native TOML",
            Format::OpencvYaml => "OpenCV YAML",
            Format::OpencvXml => "OpenCV XML",
            Format::Ros => "ROS camera_info",
            Format::Kitti => "KITTI",
            Format::Middlebury => "Middlebury 2014",
            Format::Euroc => "EuRoC/Kalibr",
            Format::Kalibr => "Kalibr camchain",
        }
    }

    /// True when this crate can write the format.
    pub fn can_write(self) -> bool {
        matches!(
            self,
            Format::Native | Format::OpencvYaml | Format::OpencvXml | Format::Ros | Format::Kalibr
        )
    }

    /// Tell the format of existing input files (or folders) by name and content: a folder
    /// with `left.yaml`/`right.yaml` is ROS, one with `cam0/sensor.yaml` EuRoC; a file with
    /// `format = "stereo-toolkit-calibration"` or a `.toml` name is native; `cam0=` lines are
    /// Middlebury; `P0:` or 12-number lines KITTI; YAML with `T_BS`/`intrinsics` is EuRoC,
    /// with `camera_matrix`/`projection_matrix` ROS, with `M1`..`Q` OpenCV. All files must
    /// agree.
    pub fn detect(paths: &[PathBuf]) -> Result<Format, FormatError> {
        detect::detect(paths)
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Format {
    type Err = FormatError;
    fn from_str(s: &str) -> Result<Self, FormatError> {
        match s.to_ascii_lowercase().as_str() {
            "native" | "toml" => Ok(Format::Native),
            "opencv" | "opencv-yaml" | "yaml" => Ok(Format::OpencvYaml),
            "opencv-xml" | "xml" => Ok(Format::OpencvXml),
            "ros" => Ok(Format::Ros),
            "kitti" => Ok(Format::Kitti),
            "middlebury" => Ok(Format::Middlebury),
            "euroc" => Ok(Format::Euroc),
            "kalibr" | "camchain" => Ok(Format::Kalibr),
            _ => Err(FormatError::UnknownFormat { name: s.to_owned() }),
        }
    }
}

/// What a caller can add to what the files say.
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadOptions {
    /// Image size for files that have none (OpenCV's sample files, KITTI). When the file has
    /// one, the two must agree.
    pub image_size: Option<ImageSize>,
    /// Which KITTI pair to import (default grey, `P0`/`P1`).
    pub kitti_pair: KittiPair,
}

/// Load a calibration in any supported format: one path for one-file formats, two for the
/// two-file ones (EuRoC pair, ROS pair, OpenCV intrinsics + extrinsics, in either order), or
/// a folder for ROS (`left.yaml`, `right.yaml`) and EuRoC (`cam0/`, `cam1/`). `format`
/// `None` detects it ([`Format::detect`]).
pub fn load_calibration(paths: &[PathBuf], format: Option<Format>) -> Result<Calibration, FormatError> {
    load_calibration_with(paths, format, &LoadOptions::default())
}

/// [`load_calibration`] with an image size and KITTI pair choice.
pub fn load_calibration_with(
    paths: &[PathBuf],
    format: Option<Format>,
    options: &LoadOptions,
) -> Result<Calibration, FormatError> {
    let format = match format {
        Some(f) => f,
        None => Format::detect(paths)?,
    };
    let paths = detect::expand_folders(paths, format)?;
    let count = |allowed: &[usize]| -> Result<(), FormatError> {
        if allowed.contains(&paths.len()) {
            return Ok(());
        }
        let want = allowed
            .iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(" or ");
        let hint = match format {
            Format::Ros => " (left.yaml and right.yaml, or their folder)",
            Format::Euroc => {
                " (cam0/sensor.yaml and cam1/sensor.yaml, or the folder holding cam0/ and cam1/)"
            }
            Format::OpencvYaml | Format::OpencvXml => " (one file, or intrinsics.yml and extrinsics.yml)",
            _ => "",
        };
        Err(FormatError::FileCount {
            format: format.title(),
            message: format!("expected {want} file(s){hint}, got {}", paths.len()),
        })
    };
    let calib = match format {
        Format::Native => {
            count(&[1])?;
            Calibration::load(&paths[0])?
        }
        Format::OpencvYaml | Format::OpencvXml => {
            count(&[1, 2])?;
            if paths.len() == 1 {
                opencv_yaml::read(&paths[0], options.image_size)?
            } else {
                opencv_yaml::read_pair(&paths[0], &paths[1], options.image_size)?
            }
        }
        Format::Ros => {
            count(&[2])?;
            ros::read_pair(&paths[0], &paths[1])?
        }
        Format::Kitti => {
            count(&[1])?;
            kitti::read(&paths[0], options.kitti_pair, options.image_size)?
        }
        Format::Middlebury => {
            count(&[1])?;
            middlebury::read(&paths[0])?
        }
        Format::Euroc => {
            count(&[2])?;
            euroc::read_pair(&paths[0], &paths[1])?
        }
        Format::Kalibr => {
            count(&[1])?;
            kalibr::read(&paths[0])?
        }
    };
    if let Some(given) = options.image_size {
        if given != calib.rig.left.size {
            return Err(FormatError::invalid(
                &paths[0],
                format!(
                    "the file says the image size is {} but {given} was given",
                    calib.rig.left.size
                ),
            ));
        }
        check_principal_points(&paths[0], &calib, given)?;
    }
    Ok(calib)
}

/// A file without an image size of its own (KITTI, some OpenCV files) takes the caller's;
/// a principal point outside those images says the file was made for other images.
fn check_principal_points(path: &Path, calib: &Calibration, size: ImageSize) -> Result<(), FormatError> {
    let (w, h) = (f64::from(size.width), f64::from(size.height));
    for (name, camera) in [("left", &calib.rig.left), ("right", &calib.rig.right)] {
        let (cx, cy) = (camera.intrinsics.cx, camera.intrinsics.cy);
        if !(0.0..=w).contains(&cx) || !(0.0..=h).contains(&cy) {
            return Err(FormatError::invalid(
                path,
                format!(
                    "the {name} camera's principal point ({cx:.1}, {cy:.1}) lies outside the {size} images: \
                     this calibration was made for images of another size"
                ),
            ));
        }
    }
    Ok(())
}

/// Write a calibration (every file atomically). Native and OpenCV YAML/XML take one file,
/// OpenCV also two (intrinsics, extrinsics); ROS takes a folder or two files (left, right).
/// OpenCV and ROS files store the rectification: a calibration without one is refused
/// ([`FormatError::NoRectification`]; `stereo_cv::rectify::with_rectification` adds it).
pub fn save_calibration(paths: &[PathBuf], format: Format, calib: &Calibration) -> Result<(), FormatError> {
    let bad_count = |want: &str| FormatError::FileCount {
        format: format.title(),
        message: format!("expected {want} output path(s), got {}", paths.len()),
    };
    match (format, paths) {
        (Format::Native, [p]) => {
            write_atomic(p, calib.to_toml_string().as_bytes()).map_err(|e| FormatError::write(p, e))
        }
        (Format::Native, _) => Err(bad_count("1")),
        (Format::OpencvYaml | Format::OpencvXml, [p]) => opencv_yaml::write_as(p, calib, dialect(format)),
        (Format::OpencvYaml | Format::OpencvXml, [a, b]) => {
            let d = Some(dialect(format));
            if name_has(a, "extr") || name_has(b, "intr") {
                opencv_yaml::write_pair_as(b, a, calib, d)
            } else {
                opencv_yaml::write_pair_as(a, b, calib, d)
            }
        }
        (Format::OpencvYaml | Format::OpencvXml, _) => Err(bad_count("1 or 2")),
        (Format::Ros, [dir]) => ros::write_dir(dir, calib),
        (Format::Ros, [a, b]) => {
            if name_has(a, "right") || name_has(b, "left") {
                ros::write_files(b, a, calib)
            } else {
                ros::write_files(a, b, calib)
            }
        }
        (Format::Ros, _) => Err(bad_count("1 (a folder) or 2")),
        (Format::Kalibr, [p]) => kalibr::write(p, calib),
        (Format::Kalibr, _) => Err(bad_count("1")),
        (Format::Kitti | Format::Middlebury | Format::Euroc, _) => Err(FormatError::Unsupported {
            format: format.title(),
            message: "this format is import only: write native, opencv-yaml, opencv-xml, ros or kalibr"
                .into(),
        }),
    }
}

fn dialect(format: Format) -> filestorage::Dialect {
    if format == Format::OpencvXml {
        filestorage::Dialect::Xml
    } else {
        filestorage::Dialect::Yaml
    }
}

/// True when the file name, lower-cased, contains `word` (`left`, `intrinsics`, ...).
pub fn name_has(path: &Path, word: &str) -> bool {
    path.file_name()
        .is_some_and(|n| n.to_string_lossy().to_lowercase().contains(word))
}
