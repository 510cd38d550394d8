//! Telling a calibration file's format from its name and content.

use std::path::{Path, PathBuf};

use super::error::read_text;
use super::{euroc, kalibr, kitti, middlebury, opencv_yaml, ros, yaml, Format, FormatError};

/// Replace a folder by the files of its format: ROS `left.yaml`, `right.yaml`; EuRoC
/// `cam0/sensor.yaml`, `cam1/sensor.yaml`.
pub(crate) fn expand_folders(paths: &[PathBuf], format: Format) -> Result<Vec<PathBuf>, FormatError> {
    match (paths, format) {
        ([dir], Format::Ros) if dir.is_dir() => Ok(vec![dir.join(ros::LEFT_FILE), dir.join(ros::RIGHT_FILE)]),
        ([dir], Format::Euroc) if dir.is_dir() => Ok(vec![
            dir.join("cam0").join("sensor.yaml"),
            dir.join("cam1").join("sensor.yaml"),
        ]),
        _ => {
            if let Some(dir) = paths.iter().find(|p| p.is_dir()) {
                return Err(FormatError::invalid(
                    dir,
                    format!("is a folder: {} takes files", format.title()),
                ));
            }
            Ok(paths.to_vec())
        }
    }
}

fn detect_one(path: &Path) -> Result<Format, FormatError> {
    if path.is_dir() {
        if path.join(ros::LEFT_FILE).is_file() && path.join(ros::RIGHT_FILE).is_file() {
            return Ok(Format::Ros);
        }
        if path.join("cam0").join("sensor.yaml").is_file() {
            return Ok(Format::Euroc);
        }
        return Err(FormatError::Undetected {
            path: path.to_path_buf(),
            reason: "a folder without left.yaml/right.yaml (ROS) or cam0/sensor.yaml (EuRoC)".into(),
        });
    }
    let text = read_text(path)?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if ext == "toml" || text.contains(camera_model::FORMAT_NAME) {
        return Ok(Format::Native);
    }
    if middlebury::looks_like(&text) {
        return Ok(Format::Middlebury);
    }
    if kitti::looks_like(&text) {
        return Ok(Format::Kitti);
    }
    // YAML formats: judged by their keys (a file that does not parse is reported by name).
    let yaml_name = ext == "yaml" || ext == "yml";
    match yaml::parse(path, &text) {
        Ok(doc) => {
            if kalibr::looks_like(&doc) {
                return Ok(Format::Kalibr);
            }
            if euroc::looks_like(&doc) {
                return Ok(Format::Euroc);
            }
            if ros::looks_like(&doc) {
                return Ok(Format::Ros);
            }
            if opencv_yaml::looks_like(&doc) {
                return Ok(if doc.xml { Format::OpencvXml } else { Format::OpencvYaml });
            }
            Err(FormatError::Undetected {
                path: path.to_path_buf(),
                reason: format!(
                    "{} without the keys of OpenCV (M1, R, T ...), ROS (camera_matrix, projection_matrix), EuRoC (T_BS, intrinsics) or Kalibr (cam0, cam1)",
                    if doc.xml { "XML" } else { "YAML" }
                ),
            })
        }
        Err(e) if yaml_name || ext == "xml" || text.trim_start().starts_with("%YAML") => Err(e),
        Err(_) => Err(FormatError::Undetected {
            path: path.to_path_buf(),
            reason: "not native TOML (format = \"stereo-toolkit-calibration\"), Middlebury (cam0=...), KITTI (P0: ...) nor YAML".into(),
        }),
    }
}

pub(crate) fn detect(paths: &[PathBuf]) -> Result<Format, FormatError> {
    let Some(first) = paths.first() else {
        return Err(FormatError::FileCount {
            format: "calibration",
            message: "no input file given".into(),
        });
    };
    let format = detect_one(first)?;
    for p in &paths[1..] {
        let other = detect_one(p)?;
        if other != format {
            return Err(FormatError::invalid(
                p,
                format!(
                    "is {} but {} is {}: expected files of one format",
                    other.title(),
                    first.display(),
                    format.title()
                ),
            ));
        }
    }
    Ok(format)
}
