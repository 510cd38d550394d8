//! Chessboard stereo calibration, and conversion between calibration files.
//!
//! - [`calibrate`]: corner detection, calibration, outlier rejection, reports and previews.
//! - [`board`]: `stereo-calib board`, a printable target (chessboard, circle grids) as SVG.
//! - [`convert`]: `stereo-calib convert`, on the file formats of the `calib-io` crate (which
//!   every tool reads its `--calib FILE` through).
//!
//! # Conventions
//! See `docs/conventions.md`: pixel origin at the centre of the top-left pixel, camera
//! frames x right / y down / z forward, millimetres, `r_right_left` maps left-frame points
//! into the right frame.

pub mod board;
pub mod calibrate;
pub mod convert;
