//! Pure-Rust camera model shared by every tool of the workspace.
//!
//! # Conventions
//! These are written down once in `docs/conventions.md`; the short version:
//! - Pixel coordinates `(u, v)`: origin at the **centre** of the top-left pixel, `u` to the
//!   right (column), `v` down (row). This is OpenCV's convention.
//! - Camera frame: `x` right, `y` down, `z` forward (out of the lens), as in OpenCV.
//! - Transforms are named `r_a_b` / `t_a_b_mm`: they map points given in frame `b` into
//!   frame `a` (`X_a = r_a_b * X_b + t_a_b_mm`). OpenCV's `stereoCalibrate` `R`, `T` are
//!   `r_right_left`, `t_right_left_mm`.
//! - Lengths are millimetres everywhere (`_mm` in the name); angles are radians unless the
//!   name says `_deg`.
//! - Disparity `d = u_left - u_right` in pixels, positive for points in front of a
//!   horizontal rig; OpenCV's SGBM/BM return `16 * d` as `i16`, converted at the OpenCV edge.
//!
//! No OpenCV here: the `stereo-cv` crate checks this model against OpenCV's own functions.

mod calibration;
mod camera;
mod error;
mod geometry;
pub mod layout;
mod rectification;
mod rig;

pub use calibration::{Calibration, CalibrationFileError, FORMAT_NAME, FORMAT_VERSION, MODEL_NAME};
pub use camera::{CameraModel, Distortion, Intrinsics};
pub use error::ModelError;
pub use geometry::{ImageSize, PixelRect};
pub use layout::{CropRect, SbsLayout};
pub use rectification::{depth_mm_from_disparity, disparity_from_depth_mm, reproject_with_q, Rectification};
pub use rig::StereoRig;

/// Re-exported so that users of this crate name the same nalgebra version.
pub use nalgebra;
