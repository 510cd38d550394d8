use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong while building or writing a synthetic scene; each variant
/// names the parameter, file or view concerned.
#[derive(Debug, Error)]
pub enum SynthError {
    /// A scene parameter is out of its allowed range.
    #[error("invalid parameter `{key}`: {message}")]
    Param { key: String, message: String },
    /// A scene configuration file could not be read or parsed.
    #[error("{}: {message}", path.display())]
    Config { path: PathBuf, message: String },
    /// A file or folder could not be created or written.
    #[error("{}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// No valid random placement was found (for example a board that never fits in both views).
    #[error("could not place {what} after {attempts} attempts: {hint}")]
    Placement {
        what: String,
        attempts: usize,
        hint: String,
    },
    /// OpenCV or an output helper failed.
    #[error(transparent)]
    Cv(#[from] stereo_cv::CvError),
    /// A calibration file could not be written.
    #[error(transparent)]
    Format(#[from] calib_io::FormatError),
    /// The camera model refused a value.
    #[error("camera model: {0}")]
    Model(#[from] camera_model::ModelError),
}

impl SynthError {
    pub(crate) fn param(key: &str, message: impl Into<String>) -> Self {
        SynthError::Param {
            key: key.to_string(),
            message: message.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SynthError::Io {
            path: path.into(),
            source,
        }
    }
}

impl From<opencv::Error> for SynthError {
    fn from(source: opencv::Error) -> Self {
        SynthError::Cv(stereo_cv::CvError::OpenCv {
            context: "rendering or writing a synthetic scene".into(),
            source,
        })
    }
}
