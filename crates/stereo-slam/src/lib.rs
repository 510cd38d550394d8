//! Stereo visual odometry and local mapping.
//!
//! ORB features spread over the left image by a grid, depth at them from sparse stereo
//! matching along the rectified rows (or a dense SGBM map), the pose from `solvePnPRansac`
//! against a local map of keyframe points with `solvePnPRefineLM` and a motion-only
//! refinement using left and right reprojection errors, keyframes, a constant-velocity
//! guess for guided matching, and tracking-loss detection with recovery. Outputs: TUM or
//! KITTI trajectories, the map as PLY, a top-down picture, a JSON summary, and trajectory
//! metrics against ground truth (the formulas of `evo`).
//!
//! - [`pipeline::run`]: a whole input; [`tracker::Tracker`]: frame by frame.
//! - [`metrics`]: ATE (Umeyama SE(3) alignment), RPE, drift per 100 m.
//! - Guide and measured figures: `docs/stereo-slam.md`.
//!
//! # Conventions
//! See `docs/conventions.md`. Camera frame x right, y down, z forward; the world frame is
//! the left camera at the first frame. Poses are `Isometry3` named by direction
//! (`t_world_cam` maps camera points into the world: camera-to-world). Millimetres inside,
//! metres in the trajectory files (as TUM and KITTI are). Disparity `d = u_left - u_right`
//! in px.

pub mod ba;
pub mod check;
pub mod cli;
mod error;
pub mod features;
pub mod geometry;
pub mod map;
pub mod metrics;
pub mod offset;
pub mod output;
pub mod params;
pub mod pipeline;
pub mod plot;
pub mod refine;
pub mod stereo;
pub mod tracker;

pub use error::SlamError;
pub use params::SlamParams;
pub use tracker::{FrameReport, FrameStatus, Tracker};
