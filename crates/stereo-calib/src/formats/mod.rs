//! Calibration file formats: the native TOML format (from `camera-model`), OpenCV
//! FileStorage YAML, ROS `camera_info`, KITTI, Middlebury 2014 and EuRoC/Kalibr files, and
//! `stereo-calib convert`. See `docs/calibration-formats.md`.

pub mod cli;
mod error;
pub mod opencv_yaml;
pub mod rectified;
pub mod ros;
mod yaml;

pub use error::FormatError;
