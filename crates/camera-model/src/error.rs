use thiserror::Error;

/// Everything that can go wrong when building or using a camera model.
#[derive(Debug, Error)]
pub enum ModelError {
    #[error("distortion must have 0, 4, 5, 8, 12 or 14 coefficients (OpenCV's models), got {count}")]
    DistortionCount { count: usize },
    #[error("invalid intrinsics: {what}")]
    Intrinsics { what: String },
    #[error("invalid image size {width}x{height}: both sides must be positive")]
    ImageSize { width: i64, height: i64 },
    #[error("point is behind the camera (z = {z_mm} mm)")]
    BehindCamera { z_mm: f64 },
    #[error("undistortion did not converge for pixel ({u}, {v}): residual {residual_px} px")]
    NoConvergence { u: f64, v: f64, residual_px: f64 },
    #[error("{path}: {message}")]
    Layout { path: String, message: String },
}
