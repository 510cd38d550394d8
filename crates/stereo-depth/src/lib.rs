//! Rectified stereo depth: OpenCV's StereoSGBM / StereoBM driven by TOML parameter sets,
//! post-processing that beats plain SGBM (left padding, left-right check, WLS, hole
//! filling, median), depth by triangulation, point clouds through `Q`, and evaluation
//! against Middlebury / KITTI ground truth.
//!
//! - [`params`]: [`DepthParams`], the TOML parameter set, its presets and validation.
//! - [`matcher`]: [`Matcher`], built once, `compute(left, right)` per frame.
//! - [`post`]: the post-processing steps on float disparity images.
//! - [`plane`]: the slanted-plane fill of holes, per segment of the left image.
//! - [`tune`]: parameter tuning, by hand in a window or by a seeded search.
//!
//! # Conventions
//! See `docs/conventions.md`. Pixel origin at the centre of the top-left pixel, `u` right,
//! `v` down. Disparity `d = u_left - u_right` in pixels, as `f32`; OpenCV's `16 * d` fixed
//! point is converted at once. Invalid disparity is `+inf` (the Middlebury PFM convention),
//! never NaN. Depth is `Z = f * B / d` in millimetres; 3D points are in the rectified left
//! camera frame (x right, y down, z forward), millimetres.

pub mod cli;
mod error;
pub mod eval;
pub mod geometry;
pub mod matcher;
pub mod output;
pub mod params;
pub mod plane;
pub mod post;
pub mod refine;
pub mod segment;
pub mod tune;

pub use error::DepthError;
pub use matcher::{Matcher, StageTimes};
pub use params::DepthParams;
