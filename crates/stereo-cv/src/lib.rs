//! The OpenCV edge of the toolkit.
//!
//! Every `Mat` <-> nalgebra conversion lives in [`mat`] (with the one `mat_size` and the one
//! crop of a layout rectangle); image, PFM and output-file helpers in [`io`]; disparity
//! colouring in [`color`]; the one rule for output paths (never an input; a folder of ground
//! truth or of another tool's outputs only with `--force`) in [`outputs`]; OpenCV's
//! rectification of a [`camera_model::StereoRig`] and the one calibration -> maps / `Q` /
//! focal / baseline step ([`rectify::Rectifier`]) in [`rectify`].
//!
//! The stereo input layer every tool reads through: [`source`] (frames from image pairs, two
//! videos or a side-by-side video, decoded ahead on a thread) and [`files`] (expanding globs
//! and folders, and the one left/right pairing rule).
//!
//! ChArUco boards (the layout the printed sheet, the renderer and the detector share, and
//! the marker + corner detection) are in [`charuco`]; the circle size of circle grids in
//! [`circle_grid`].
//!
//! # Conventions
//! See `docs/conventions.md`. OpenCV's `Mat::at_2d(row, col)` takes the row first while
//! `Point { x, y }` takes the column first: pixel access goes through [`mat::pixel`] helpers
//! that always take `(u, v)` = (column, row).

pub mod charuco;
pub mod circle_grid;
pub mod color;
mod error;
pub mod files;
pub mod io;
pub mod mat;
pub mod outputs;
pub mod rectify;
pub mod source;
pub mod testdata;
pub mod uncalibrated;

pub use error::{CvContext, CvError};

/// Re-exported so that dependants use the same OpenCV binding.
pub use opencv;
