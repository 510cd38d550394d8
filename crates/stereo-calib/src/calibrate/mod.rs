//! Chessboard stereo calibration that says how good the result is.
//!
//! The steps, one module each:
//! - [`inputs`]: left/right image sets paired by the number in the file name (never by
//!   listing order), side-by-side images or video frames split by a layout;
//! - [`detect`]: `findChessboardCorners` + `cornerSubPix`, with `findChessboardCornersSB`,
//!   contrast equalisation and a second scale when the first attempt fails, each attempt
//!   with a time budget in a [`worker`] process;
//! - [`solve`]: `calibrateCameraExtended` per camera, `stereoCalibrateExtended`, and the
//!   outlier-view rule (drop, recalibrate);
//! - [`centroids`]: circle grids: the perspective bias of blob centroids, corrected from the
//!   calibrated model, then the calibration again;
//! - [`quality`]: rectified row alignment, coverage, pose diversity, warnings, verdict;
//! - [`report`] and [`preview`]: the JSON report, the terminal summary, the pictures;
//! - [`pipeline`]: all of it in memory ([`pipeline::calibrate`]); [`cli`] writes the outputs.
//!
//! The rules (outliers, coverage, verdict) are documented in their modules and in
//! `docs/stereo-calib.md`.
//!
//! # Conventions
//! See `docs/conventions.md`: pixel origin at the centre of the top-left pixel, u right,
//! v down; millimetres (the board's `square_mm` sets the unit of the translation);
//! `r_right_left` / `t_right_left_mm` are OpenCV's stereoCalibrate `R`, `T`.

pub mod centroids;
pub mod cli;
pub mod detect;
mod error;
pub mod inputs;
pub mod pipeline;
pub mod preview;
pub mod quality;
pub mod report;
pub mod solve;
pub mod worker;

pub use detect::{Board, Detector, Target};
pub use error::CalibError;
pub use pipeline::{calibrate, Outcome, Settings, Source};
pub use solve::SolveOptions;
