//! The one error type of `stereo-calib calibrate`: every variant names the file, pattern,
//! pair or setting that went wrong.

use std::path::PathBuf;

use stereo_cv::CvError;

/// Why a calibration could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// A setting given on the command line (or to the library) is out of range.
    #[error("invalid setting {name}: {message}")]
    Setting { name: String, message: String },
    /// An input pattern or folder that yields no usable images.
    #[error("{pattern}: {message}")]
    Input { pattern: String, message: String },
    /// Two images (or an image and the first one) differ in size.
    #[error(
        "image sizes differ: {} is {size}, but {} is {first_size}; every view must have the same size",
        path.display(),
        first.display()
    )]
    SizeMismatch {
        path: PathBuf,
        size: String,
        first: PathBuf,
        first_size: String,
    },
    /// A side-by-side frame or layout problem.
    #[error("{}: {message}", path.display())]
    Layout { path: PathBuf, message: String },
    /// No chessboard of the given size in any view.
    #[error("no {board} chessboard (inner corners) found in any of the {count} images: {files}{hint}")]
    NoBoard {
        board: String,
        count: usize,
        files: String,
        hint: String,
    },
    /// Too few pairs survive detection and outlier rejection.
    #[error("only {used} usable pair(s), at least {min} needed (--min-pairs):\n{details}")]
    TooFewPairs {
        used: usize,
        min: usize,
        details: String,
    },
    /// OpenCV or file errors (they name the file or the operation).
    #[error(transparent)]
    Cv(#[from] CvError),
    /// A calibration step produced something unusable.
    #[error("calibration failed: {0}")]
    Solve(String),
}

impl CalibError {
    pub(crate) fn setting(name: &str, message: impl Into<String>) -> Self {
        CalibError::Setting {
            name: name.into(),
            message: message.into(),
        }
    }
}
