//! Calibration file formats. (Being written: native TOML via `camera_model::Calibration`,
//! OpenCV YAML, ROS, KITTI, Middlebury, EuRoC.)

pub mod cli;
