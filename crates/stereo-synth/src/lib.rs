//! Synthetic stereo scenes with exact ground truth, rendered by ray casting through the
//! `camera-model` crate so that every image is exactly what OpenCV's camera model predicts.
//!
//! Kinds: [`pair`] (textured pairs with dense disparity, depth and occlusion truth, rectified
//! or raw), [`chessboard`] (stereo calibration sets with every camera parameter and board
//! pose), [`video`] (a side-by-side laparoscope video of a moving forceps with per-frame tip
//! truth) and [`sequence`] (a stereo pair moving through a textured room, with KITTI and TUM
//! pose files). Every kind is drawn from a seed and is reproducible bit for bit. See
//! `docs/stereo-synth.md`.
//!
//! # Conventions
//! See `docs/conventions.md`: pixel origin at the centre of the top-left pixel, `u` right,
//! `v` down; camera `x` right, `y` down, `z` forward; millimetres everywhere (KITTI/TUM pose
//! files are in metres, as those formats are); `r_a_b` / `t_a_b_mm` map frame-`b` points into
//! frame `a`; disparity `d = u_left - u_right > 0`. A scene's world frame is the left camera
//! frame unless the module says otherwise. Truth is evaluated at pixel centres; images are
//! the mean of an `n x n` grid of samples per pixel.

pub mod chessboard;
pub mod cli;
mod error;
pub mod forceps;
pub mod geom;
pub mod noise;
pub mod pair;
pub mod render;
pub mod rig;
pub mod scene;
pub mod sequence;
pub mod tissue;
pub mod video;

pub use error::SynthError;
