//! The one error type of the calibration file formats.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// Why a calibration file could not be read, detected or written. Every message names the
/// file and, where it applies, the line or key and what was expected.
#[derive(Debug, Error)]
pub enum FormatError {
    /// The file could not be read at all.
    #[error("{}: cannot read", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    /// The file was read but its content is wrong; `message` says where (line or key) and
    /// what was expected.
    #[error("{}: {message}", path.display())]
    Invalid { path: PathBuf, message: String },
    /// The file has no image size and the caller gave none.
    #[error(
        "{}: no image size in the file ({looked_for}); give it explicitly (convert: --image-size WxH)",
        path.display()
    )]
    MissingImageSize { path: PathBuf, looked_for: String },
    /// A native TOML file failed to load (the message names the file and key).
    #[error(transparent)]
    Native(#[from] camera_model::CalibrationFileError),
    /// Writing an output file failed.
    #[error("cannot write {}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    /// An export that stores a rectification was given a calibration without one.
    #[error("{format} files store the rectification (R1 R2 P1 P2 Q), and this calibration has none: compute it first (stereoRectify; stereo_cv::rectify::with_rectification)")]
    NoRectification { format: &'static str },
    /// A format name that is not one of the known ones.
    #[error("unknown calibration format '{name}': expected one of native|toml, opencv|opencv-yaml, opencv-xml, ros, kitti, middlebury, euroc, kalibr")]
    UnknownFormat { name: String },
    /// The format of the input could not be told from the file names and contents.
    #[error("{}: cannot tell the calibration format: {reason} (give it with --format)", path.display())]
    Undetected { path: PathBuf, reason: String },
    /// The wrong number of files for a format.
    #[error("{format}: {message}")]
    FileCount { format: &'static str, message: String },
    /// The format cannot hold this calibration, or this direction is not supported.
    #[error("{format}: {message}")]
    Unsupported { format: &'static str, message: String },
}

impl FormatError {
    /// Content error in `path`.
    pub fn invalid(path: &Path, message: impl Into<String>) -> Self {
        FormatError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn read(path: &Path, source: std::io::Error) -> Self {
        FormatError::Read {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn write(path: &Path, source: std::io::Error) -> Self {
        FormatError::Write {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Read a whole text file, naming it on error.
pub(crate) fn read_text(path: &Path) -> Result<String, FormatError> {
    if path.is_dir() {
        return Err(FormatError::invalid(path, "is a directory, expected a file"));
    }
    std::fs::read_to_string(path).map_err(|e| FormatError::read(path, e))
}
