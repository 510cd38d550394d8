//! Circle grids: the true size of the printed circles, written once.
//!
//! The printed sheet (`stereo-calib board --kind circles|acircles`), the renderer
//! (`stereo-synth chessboard --pattern circles|acircles`) and the centroid correction of
//! `stereo-calib --target circles|acircles` (which needs the circles' true radius to predict
//! where a blob's centroid falls) all take the diameter from here. `s` is the grid's spacing
//! (`--square-mm`): symmetric centres at `(c s, r s)`; asymmetric (OpenCV's convention) at
//! `((2c + r mod 2) s, r s)`, nearest neighbours `s sqrt 2` apart.

/// Symmetric grid: circle diameter over the centre spacing `s` (OpenCV's `gen_pattern.py`
/// default, radius `s / 5`).
pub const SYMMETRIC_DIAMETER_RATIO: f64 = 0.4;

/// Asymmetric grid: circle diameter over `s` (neighbours in a row are `2 s` apart, diagonal
/// neighbours `s sqrt 2`).
pub const ASYMMETRIC_DIAMETER_RATIO: f64 = 0.8;

/// The diameter of the circles this toolkit prints and renders, in the unit of `spacing`.
pub fn diameter(asymmetric: bool, spacing: f64) -> f64 {
    spacing
        * if asymmetric {
            ASYMMETRIC_DIAMETER_RATIO
        } else {
            SYMMETRIC_DIAMETER_RATIO
        }
}

/// The largest diameter a grid of this kind can have (circles touching their nearest
/// neighbour), in the unit of `spacing`.
pub fn max_diameter(asymmetric: bool, spacing: f64) -> f64 {
    spacing * if asymmetric { std::f64::consts::SQRT_2 } else { 1.0 }
}
