//! Chessboard stereo calibration and the calibration file formats every tool reads.
//!
//! - [`formats`]: the native TOML format (from `camera-model`), OpenCV FileStorage YAML,
//!   ROS `camera_info`, KITTI, Middlebury 2014 and EuRoC/Kalibr files, and `convert`.
//! - [`calibrate`]: corner detection, calibration, outlier rejection, reports and previews.
//!
//! # Conventions
//! See `docs/conventions.md`: pixel origin at the centre of the top-left pixel, camera
//! frames x right / y down / z forward, millimetres, `r_right_left` maps left-frame points
//! into the right frame.

pub mod calibrate;
pub mod formats;
