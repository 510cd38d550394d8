//! Chessboard stereo calibration. (Being written.)

pub mod cli;
